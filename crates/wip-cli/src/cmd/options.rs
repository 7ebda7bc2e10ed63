//! The options several commands share: channel names, the method and its calibration, the
//! normalisation, and the settings as the provenance records them.

use anyhow::{bail, Result};
use wip_analyze::config::{AnalysisConfig, Norm, SelfCalibration};
use wip_analyze::run::Run;
use wip_analyze::shoot::Hammer;
use wip_telemetry::{ChannelMap, Channels};

/// Channel names (and units) from the command line, for logs that do not use the standard
/// names: `NAME`, or `NAME:UNIT` where the file does not say the unit.
#[derive(Debug, Clone, Default, clap::Args)]
pub struct ChannelArgs {
    /// Vent-pressure channel (column or topic) when it is not `p_vent_psig`, with its unit when
    /// the file does not give it: `PV`, `"Vent Pressure:psi"`, `PV:kPa`.
    #[arg(long, value_name = "NAME[:UNIT]", value_parser = parse_channel)]
    pub vent: Option<ChannelMap>,
    /// Hammer-pressure channel when it is not `p_hammer_psig` (`NAME` or `NAME:UNIT`).
    #[arg(long, value_name = "NAME[:UNIT]", value_parser = parse_channel)]
    pub hammer: Option<ChannelMap>,
    /// Load-cell channel when it is not `f_load_n` (optional; used when present; `NAME` or
    /// `NAME:UNIT`, N or lbf).
    #[arg(long, value_name = "NAME[:UNIT]", value_parser = parse_channel)]
    pub load: Option<ChannelMap>,
}

impl ChannelArgs {
    /// As a mapping (the units given, else the files').
    pub fn channels(&self) -> Channels {
        Channels {
            vent: self.vent.clone(),
            hammer: self.hammer.clone(),
            load: self.load.clone(),
        }
    }
}

/// `NAME` or `NAME:UNIT`: a suffix after the last `:` that is a unit (psig, psia, psi, kPa, bar,
/// Pa, N, lbf) is the unit; a short word there that is not one is an error (a misspelt unit
/// would otherwise become part of the name); anything else is the name.
pub fn parse_channel(s: &str) -> Result<ChannelMap, String> {
    if let Some((name, unit)) = s.rsplit_once(':') {
        let unit = unit.trim();
        if !name.trim().is_empty() {
            if wip_telemetry::units::si_factor(unit).is_ok() {
                return Ok(ChannelMap {
                    name: Some(name.trim().to_string()),
                    unit: Some(unit.to_string()),
                });
            }
            if !unit.is_empty() && unit.len() <= 5 && unit.chars().all(|c| c.is_ascii_alphabetic())
            {
                return Err(format!(
                    "`{s}`: unknown unit `{unit}` (pressure: psig, psia, psi, kPa, bar, Pa; force: N, lbf)"
                ));
            }
        }
    }
    Ok(ChannelMap {
        name: Some(s.to_string()),
        unit: None,
    })
}

/// The friction and the gauge zero: given, or fitted from each file.
#[derive(Debug, Clone, clap::Args)]
pub struct CalibrationArgs {
    /// Viscous friction of the hammer, kg/s. Given, it is used as is; without it `tracking`
    /// fits it from each file (self-calibration) and `paper` uses the load-cell calibration,
    /// 1.75 (`wip calibrate` fits it on a load-cell log).
    #[arg(long, value_name = "KG_S")]
    pub c2: Option<f64>,
    /// The hammer gauge's zero error, psi: what it reads at atmosphere, subtracted from every
    /// hammer sample (`--zero hammer=0.4`). Given (with or without `--gain`), the gauge is
    /// corrected as given; without both `tracking` fits zero and gain from each file.
    #[arg(long, value_name = "hammer=PSI", value_parser = parse_zero)]
    pub zero: Option<f64>,
    /// A gauge's gain error: its reading over the true value, divided out after the zero,
    /// repeatable. `hammer=GAIN` (`--gain hammer=1.02`; as for `--zero`); `load=-1` reads a load
    /// cell wired the other way round (its force falls during the strikes).
    #[arg(long, value_name = "hammer|load=GAIN", value_parser = parse_gain)]
    pub gain: Vec<(Gauge, f64)>,
    /// Fit the hammer gauge's zero and gain and the friction c2 from each file's first 120 s
    /// (the hammer's return after each strike against the drill model's), `on` (default) or
    /// `off`. Only `--method tracking` fits; `--c2`, `--zero` and `--gain` fix their values.
    #[arg(long, value_enum, default_value_t = OnOff::On, value_name = "on|off")]
    pub self_calibration: OnOff,
}

/// `on` or `off`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum OnOff {
    On,
    Off,
}

/// The friction `c2` the paper calibrated on the load-cell rig, kg/s.
pub const PAPER_C2_KG_S: f64 = 1.75;

/// `hammer=PSI`, finite.
pub fn parse_zero(s: &str) -> Result<f64, String> {
    parse_gauge_value(s, "zero", "PSI", "0.4")
}

/// A gauge whose gain `--gain` sets.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Gauge {
    Hammer,
    Load,
}

/// `hammer=GAIN` (0.5 to 2) or `load=GAIN` (0.5 to 2 in size, either sign).
pub fn parse_gain(s: &str) -> Result<(Gauge, f64), String> {
    if let Some(v) = s.strip_prefix("load=") {
        let g: f64 = v
            .trim()
            .parse()
            .map_err(|_| format!("`{v}`: not a number"))?;
        if !(0.5..=2.0).contains(&g.abs()) {
            return Err(format!(
                "`{s}`: a gain is the reading over the true force, between 0.5 and 2 in size (-1 for a cell wired the other way round)"
            ));
        }
        return Ok((Gauge::Load, g));
    }
    let g = parse_gauge_value(s, "gain", "GAIN", "1.02")?;
    if !(0.5..=2.0).contains(&g) {
        return Err(format!(
            "`{s}`: a gain is the reading over the true pressure, between 0.5 and 2"
        ));
    }
    Ok((Gauge::Hammer, g))
}

/// `hammer=VALUE` of `--zero` or `--gain`, finite.
fn parse_gauge_value(s: &str, what: &str, unit: &str, example: &str) -> Result<f64, String> {
    let (gauge, v) = s
        .split_once('=')
        .ok_or_else(|| format!("`{s}`: expected hammer={unit}, e.g. --{what} hammer={example}"))?;
    if gauge.trim() != "hammer" {
        let also = if what == "gain" {
            " and the load cell's (`load=-1`)"
        } else {
            ""
        };
        return Err(format!(
            "`{gauge}`: only the hammer gauge's {what}{also} is applied (the vent gauge's does not enter the energies)"
        ));
    }
    let x: f64 = v
        .trim()
        .parse()
        .map_err(|_| format!("`{v}`: not a number"))?;
    if !x.is_finite() {
        return Err(format!("`{v}`: the {what} must be finite"));
    }
    Ok(x)
}

impl CalibrationArgs {
    /// The gain `--gain` gives `gauge` (the last one given).
    fn gain_of(&self, gauge: Gauge) -> Option<f64> {
        self.gain
            .iter()
            .rev()
            .find(|(g, _)| *g == gauge)
            .map(|(_, v)| *v)
    }

    /// The friction the analysis starts from, kg/s (`--c2`, else the paper's).
    pub fn c2_kg_s(&self) -> f64 {
        self.c2.unwrap_or(PAPER_C2_KG_S)
    }

    /// The settings of `method` with `norm`, and the hammer the analysis starts from.
    pub fn settings(&self, method: Method, norm: Norm) -> Result<(AnalysisConfig, Hammer)> {
        let mut cfg = method.config(norm);
        let fits = method == Method::Tracking && self.self_calibration == OnOff::On;
        cfg.self_calibration = SelfCalibration {
            fit_gauge: fits && self.zero.is_none() && self.gain_of(Gauge::Hammer).is_none(),
            fit_c2: fits && self.c2.is_none(),
        };
        cfg.hammer_zero_psi = self.zero.unwrap_or(0.0);
        cfg.hammer_gain = self.gain_of(Gauge::Hammer).unwrap_or(1.0);
        cfg.load_gain = self.gain_of(Gauge::Load).unwrap_or(1.0);
        Ok((cfg, analysis_hammer(self.c2.unwrap_or(PAPER_C2_KG_S))?))
    }
}

/// The analysis method of `--method`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Method {
    /// the published method: the hammer shot from rest to each impact
    Paper,
    /// the hammer followed through the pressure trace, with self-calibration
    Tracking,
}

impl Method {
    /// The analysis settings of this method with the given normalisation.
    pub fn config(self, norm: Norm) -> AnalysisConfig {
        let base = match self {
            Method::Paper => AnalysisConfig::default(),
            Method::Tracking => AnalysisConfig::tracking(),
        };
        AnalysisConfig { norm, ..base }
    }

    /// As written on the command line and in the provenance.
    pub fn as_str(self) -> &'static str {
        match self {
            Method::Paper => "paper",
            Method::Tracking => "tracking",
        }
    }
}

/// `global` or `window:<seconds>` (`window:30s`, `window:30`).
pub fn parse_norm(s: &str) -> Result<Norm, String> {
    if s == "global" {
        return Ok(Norm::Global);
    }
    let w = s
        .strip_prefix("window:")
        .ok_or_else(|| format!("`{s}`: use `global` or `window:30s`"))?;
    let secs: f64 = w
        .trim_end_matches('s')
        .parse()
        .map_err(|_| format!("`{s}`: the window is a duration in seconds, e.g. window:30s"))?;
    if !(secs.is_finite() && secs > 0.0) {
        return Err(format!("`{s}`: the window must be positive"));
    }
    Ok(Norm::Trailing { window_s: secs })
}

/// A valve opening pressure in psig: finite and above zero.
pub fn parse_po_psig(s: &str) -> Result<f64, String> {
    let po: f64 = s
        .trim()
        .parse()
        .map_err(|_| format!("`{s}`: not a number of psig"))?;
    if !(po.is_finite() && po > 0.0) {
        return Err(format!(
            "`{s}`: the valve opening pressure must be finite and > 0 psig"
        ));
    }
    Ok(po)
}

/// The hammer the analysis integrates: `tab:parametersTable` geometry, the given `c2`.
pub fn analysis_hammer(c2_kg_s: f64) -> Result<Hammer> {
    if !(c2_kg_s.is_finite() && c2_kg_s >= 0.0) {
        bail!("--c2 must be finite and >= 0, got {c2_kg_s}");
    }
    Ok(Hammer::paper(c2_kg_s)?)
}

/// A normalisation as written on the command line.
pub fn norm_text(norm: &Norm) -> String {
    match norm {
        Norm::Global => "global".to_string(),
        Norm::Trailing { window_s } => format!("window:{window_s}s"),
    }
}

/// The settings that change results, for the provenance.
pub fn settings_json(method: Method, cfg: &AnalysisConfig, c2_kg_s: f64) -> serde_json::Value {
    let sc = cfg.self_calibration;
    let fitted = match (sc.fit_gauge, sc.fit_c2) {
        (true, true) => "gauge and c2",
        (true, false) => "gauge",
        (false, true) => "c2",
        (false, false) => "off",
    };
    let mut v = serde_json::json!({
        "method": method.as_str(),
        "norm": norm_text(&cfg.norm),
        "c2_kg_s": c2_kg_s,
        "self_calibration": fitted,
    });
    if cfg.load_gain != 1.0 {
        v["load_gain"] = cfg.load_gain.into();
    }
    v
}

/// The runs' diagnostics ([`wip_analyze::run::RunSummary`]'s `diagnostics`) on stderr, one line
/// each, but for those `printed` already.
pub fn print_diagnostics(runs: &[Run], printed: &[String]) {
    for r in runs {
        for note in r.summary.diagnostics.iter().flat_map(|d| d.split("; ")) {
            if !printed.iter().any(|p| p == note) {
                eprintln!("wip: warning: run `{}`: {note}", r.info.id);
            }
        }
    }
}
