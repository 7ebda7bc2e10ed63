//! `--strikes N`: N drill cycles of synthetic telemetry (`--out`, a .csv, .mcap or .parquet file)
//! with the true strike time, energy and inputs of every cycle (`--truth`).
//!
//! Per-cycle scatter (`--po-scatter-psi`, `--t-close-scatter-ms`) is Gaussian, drawn from a
//! SplitMix64 generator seeded by `--seed` (Box–Muller), so a seed reproduces a run exactly on any
//! machine. Scatter is truncated at ±3 sigma and at physical bounds (opening pressure >= 1 psig,
//! `t_close` >= 1 ms). `--scenario` sets a look of the paper's experiments (drill, scatter,
//! abnormal share, rate, sensors); explicit flags still win.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{bail, Result};
use clap::ValueEnum;
use serde_json::json;
use wip_model::rng::Rng;
use wip_model::sensors::{Instruments, SensorConfig};
use wip_model::{
    simulate_cycles, CycleConfig, CycleInputs, Drill, LcCase, Preset, StrikeTruth, PA_PER_PSI,
};
use wip_telemetry::atomic::AtomicFile;

use super::trace::{n_trace_channels, TraceArgs, TraceSink, DEFAULT_RATE_HZ, MAX_TRACE_SAMPLES};
use super::{header_comments, DrillArgs, OutputArgs};
use crate::cmd::progress::{Bar, Count};
use crate::out::table::{Cell, Kind, TableWriter};

/// Seed of the scatter when `--seed` is not given; every file `wip simulate` writes records it.
pub(super) const DEFAULT_SEED: u64 = 1;

/// Sample rate of `--scenario rock`, the rock tests' 1 kHz logs.
const ROCK_RATE_HZ: f64 = 1000.0;

/// Drill inflow of the telemetry scenarios (README: strike rate and hammer return).
const SCENARIO_MDOT_IN_KG_S: f64 = 3e-4;

/// The telemetry mode's flags. clap refuses `--strikes` with `--plot`, and `--truth` or `--seed`
/// without `--strikes` (the explicit conflicts with the other modes are needed as for
/// `--threads`, see `sweep::SweepArgs`); [`TelemetryArgs::check_needs_strikes`] refuses the
/// other telemetry flags without `--strikes`.
#[derive(Debug, clap::Args)]
#[command(next_help_heading = "Synthetic telemetry (--strikes)")]
pub(super) struct TelemetryArgs {
    /// Run N cycles (at most 1000000) and write telemetry (--out) and per-strike truth (--truth).
    #[arg(long, value_name = "N", conflicts_with = "plot", value_parser = parse_strikes)]
    pub(super) strikes: Option<usize>,
    /// Per-strike truth table for --strikes (.csv or .parquet; optional). Folders are made.
    #[arg(
        long,
        value_name = "FILE",
        requires = "strikes",
        conflicts_with_all = ["sweep", "reproduce"]
    )]
    truth: Option<PathBuf>,
    /// Seed of the per-cycle scatter and of the lab sensors' noise.
    #[arg(
        long,
        default_value_t = DEFAULT_SEED,
        requires = "strikes",
        conflicts_with_all = ["sweep", "reproduce"]
    )]
    seed: u64,
    /// Telemetry look for --strikes: sets the drill, scatter, abnormal share, rate and sensors
    /// (explicit flags still win). The drill is calibrated-1a with mdot_in = 3e-4 kg/s, which gives
    /// 1.6 strikes/s and a hammer return to y0 = 17 mm like the testbed (see README).
    #[arg(long, value_enum)]
    scenario: Option<Scenario>,
    /// Sensor models for --strikes telemetry [default: ideal; lab with --scenario].
    #[arg(long, value_enum)]
    sensors: Option<Sensors>,
    /// Share of cycles with a degraded (slow, partial) valve opening, 0..1 [default: 0; rock 0.3].
    #[arg(long, value_name = "F")]
    abnormal: Option<f64>,
    /// Open area of a degraded valve opening as a share of the bore, drawn uniformly from
    /// LO:HI [default: 0.15:0.45]. Smaller openings drain less of the vent chamber, which then
    /// re-charges to p_o sooner: 0.03:0.45 gives follow-up strikes 0.1-0.3 s after a degraded one.
    #[arg(long, value_name = "LO:HI", value_parser = parse_share_range)]
    degraded_area: Option<(f64, f64)>,
    /// Standard deviation of the per-cycle opening pressure, psi [default: 0, or the scenario's].
    #[arg(long, value_name = "PSI")]
    po_scatter_psi: Option<f64>,
    /// Standard deviation of the per-cycle valve close time, ms [default: 0, or the scenario's].
    #[arg(long, value_name = "MS")]
    t_close_scatter_ms: Option<f64>,
    /// A pressure gauge's errors on top of the lab sensors, as GAUGE:KEY=VALUE,... with GAUGE
    /// `hammer` or `vent` and keys `zero` (psi), `gain`, `drift` (psi per hour, linear),
    /// `bandwidth` (Hz, first order) and `noise` (psi rms); repeatable. Example:
    /// `--gauge hammer:zero=0.5,gain=1.03 --gauge vent:bandwidth=250,noise=0.4`. Implies
    /// `--sensors lab`. The truth table stays the drill's.
    #[arg(long, value_name = "GAUGE:KEY=VALUE,...", value_parser = parse_gauge)]
    gauge: Vec<GaugeSpec>,
}

/// Which pressure gauge a `--gauge` option sets.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum GaugeName {
    Hammer,
    Vent,
}

/// One `--gauge` option: the gauge and its settings in the order given.
#[derive(Debug, Clone, PartialEq)]
pub(super) struct GaugeSpec {
    gauge: GaugeName,
    settings: Vec<(GaugeKey, f64)>,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum GaugeKey {
    Zero,
    Gain,
    Drift,
    Bandwidth,
    Noise,
}

/// `hammer:zero=0.5,gain=1.03`.
fn parse_gauge(s: &str) -> Result<GaugeSpec, String> {
    let (name, rest) = s
        .split_once(':')
        .ok_or_else(|| format!("`{s}`: expected GAUGE:KEY=VALUE,... (GAUGE hammer or vent)"))?;
    let gauge = match name.trim() {
        "hammer" => GaugeName::Hammer,
        "vent" => GaugeName::Vent,
        other => return Err(format!("`{other}`: the gauge is `hammer` or `vent`")),
    };
    let mut settings = vec![];
    for kv in rest.split(',') {
        let (k, v) = kv
            .split_once('=')
            .ok_or_else(|| format!("`{kv}`: expected KEY=VALUE"))?;
        let key = match k.trim() {
            "zero" => GaugeKey::Zero,
            "gain" => GaugeKey::Gain,
            "drift" => GaugeKey::Drift,
            "bandwidth" => GaugeKey::Bandwidth,
            "noise" => GaugeKey::Noise,
            other => {
                return Err(format!(
                    "`{other}`: the keys are zero (psi), gain, drift (psi/h), bandwidth (Hz), noise (psi)"
                ))
            }
        };
        let v: f64 = v
            .trim()
            .parse()
            .map_err(|_| format!("`{kv}`: `{v}` is not a number"))?;
        let ok = match key {
            GaugeKey::Zero | GaugeKey::Drift => v.is_finite(),
            GaugeKey::Gain | GaugeKey::Bandwidth => v.is_finite() && v > 0.0,
            GaugeKey::Noise => v.is_finite() && v >= 0.0,
        };
        if !ok {
            return Err(format!(
                "`{kv}`: out of range (gain and bandwidth > 0, noise >= 0, all finite)"
            ));
        }
        settings.push((key, v));
    }
    Ok(GaugeSpec { gauge, settings })
}

/// The lab sensors with the `--gauge` options applied in order.
fn lab_sensors(gauges: &[GaugeSpec]) -> SensorConfig {
    let mut c = SensorConfig::default();
    for g in gauges {
        for &(key, v) in &g.settings {
            match (g.gauge, key) {
                (GaugeName::Hammer, GaugeKey::Zero) => c.hammer_error.zero_psi = v,
                (GaugeName::Hammer, GaugeKey::Gain) => c.hammer_error.gain = v,
                (GaugeName::Hammer, GaugeKey::Drift) => c.hammer_error.drift_psi_per_h = v,
                (GaugeName::Hammer, GaugeKey::Bandwidth) => c.hammer_bandwidth_hz = v,
                (GaugeName::Hammer, GaugeKey::Noise) => c.hammer_noise_psi = v,
                (GaugeName::Vent, GaugeKey::Zero) => c.vent_error.zero_psi = v,
                (GaugeName::Vent, GaugeKey::Gain) => c.vent_error.gain = v,
                (GaugeName::Vent, GaugeKey::Drift) => c.vent_error.drift_psi_per_h = v,
                (GaugeName::Vent, GaugeKey::Bandwidth) => c.vent_bandwidth_hz = v,
                (GaugeName::Vent, GaugeKey::Noise) => c.vent_noise_psi = v,
            }
        }
    }
    c
}

impl TelemetryArgs {
    /// Refuse `--scenario`, `--sensors`, `--abnormal` and the scatter flags without `--strikes`.
    /// This rule is checked here rather than by clap, so that it fails with exit status 1 and
    /// one message for the whole family.
    pub(super) fn check_needs_strikes(&self) -> Result<()> {
        let telemetry_only = self.scenario.is_some()
            || self.sensors.is_some()
            || self.abnormal.is_some()
            || self.degraded_area.is_some()
            || self.po_scatter_psi.is_some()
            || self.t_close_scatter_ms.is_some()
            || !self.gauge.is_empty();
        if self.strikes.is_none() && telemetry_only {
            bail!(
                "--scenario, --sensors, --abnormal, --degraded-area, --gauge and the scatter options go with --strikes"
            );
        }
        if self.sensors == Some(Sensors::Ideal) && !self.gauge.is_empty() {
            bail!("--gauge sets a lab gauge's errors: it does not go with --sensors ideal");
        }
        Ok(())
    }
}

/// Most cycles one `--strikes` run simulates: 10^6, about a week of drilling at 1.6 strikes/s,
/// whose truth table (kept in memory until the end) takes about 100 MB.
pub(super) const MAX_STRIKES: usize = 1_000_000;

/// `--strikes N` with `N <= MAX_STRIKES`.
fn parse_strikes(s: &str) -> Result<usize, String> {
    let n: usize = s
        .trim()
        .parse()
        .map_err(|_| format!("`{s}`: not a whole number of cycles"))?;
    if n > MAX_STRIKES {
        return Err(format!("`{s}`: at most {MAX_STRIKES} cycles in one run"));
    }
    Ok(n)
}

/// `LO:HI` with `0 < LO <= HI <= 1`.
fn parse_share_range(s: &str) -> Result<(f64, f64), String> {
    let (lo, hi) = s
        .split_once(':')
        .ok_or_else(|| format!("{s}: expected LO:HI"))?;
    let num = |v: &str| v.trim().parse::<f64>().map_err(|e| format!("{v}: {e}"));
    let (lo, hi) = (num(lo)?, num(hi)?);
    if !(lo > 0.0 && lo <= hi && hi <= 1.0) {
        return Err(format!("{s}: needs 0 < LO <= HI <= 1"));
    }
    Ok((lo, hi))
}

/// Synthetic-telemetry looks.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum Scenario {
    /// Load-cell characterisation (tab:experimental_results_mean, 1a): calibrated drill,
    /// p_o scatter 3.9 psi, t_close scatter 3.4 ms, no abnormal strikes, 50 kHz, lab sensors.
    Lc,
    /// Rock tests (tab:rockExperiment_results_mean): p_o scatter 8 psi, t_close scatter 4.4 ms,
    /// 30 % abnormal strikes, 1 kHz, lab sensors.
    Rock,
}

/// Which signals the telemetry carries.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum Sensors {
    /// The model's exact signals.
    Ideal,
    /// Through the instrument models (noise, quantisation, a 1 kHz vent gauge).
    Lab,
}

const TRUTH_SCHEMA: [(&str, Kind); 9] = [
    ("strike", Kind::I64),
    ("t0_s", Kind::F64),
    ("t_h_s", Kind::OptF64),
    ("e_strike_j", Kind::F64),
    ("y0_m", Kind::F64),
    ("l_int_m", Kind::F64),
    ("t_close_s", Kind::F64),
    ("pv_t0_psig", Kind::F64),
    ("abnormal", Kind::Bool),
];

fn truth_row(s: &StrikeTruth) -> [Cell; 9] {
    [
        Cell::I(s.strike as i64),
        Cell::F(s.t0_s),
        Cell::OptF(s.t_h_s),
        Cell::F(s.e_strike_j),
        Cell::F(s.y0_m),
        Cell::F(s.l_int_m),
        Cell::F(s.t_close_s),
        Cell::F(s.pv_t0_pa / PA_PER_PSI),
        Cell::B(s.abnormal),
    ]
}

/// Whether `n` cycles at `rate_hz` would overflow [`MAX_TRACE_SAMPLES`], judged from two nominal
/// cycles run beforehand (without a trace); the message for the usage error, if so. Runs that
/// cannot reach the cap even with cycles of the longest closed phase skip the trial.
fn too_many_samples(
    model: &Drill,
    nominal: CycleInputs,
    n: usize,
    rate_hz: f64,
    rtol: f64,
) -> Result<Option<String>> {
    let trial = CycleConfig {
        n_cycles: 2,
        rtol,
        ..Default::default()
    };
    let longest_cycle_s = trial.max_closed_s + nominal.t_close_s;
    if n as f64 * longest_cycle_s * rate_hz <= MAX_TRACE_SAMPLES as f64 {
        return Ok(None);
    }
    let r = simulate_cycles(model, &trial, &mut |_| nominal, &mut |_| {})?;
    let cycle_s = r.t_end_s / trial.n_cycles as f64;
    let samples = n as f64 * cycle_s * rate_hz;
    Ok((samples > MAX_TRACE_SAMPLES as f64).then(|| {
        format!(
            "--strikes {n} at --rate {rate_hz} Hz makes about {samples:.2e} samples ({cycle_s:.3} s \
             per cycle); one file holds at most {MAX_TRACE_SAMPLES} samples: lower --rate or --strikes"
        )
    }))
}

pub(super) fn run(
    args: &TelemetryArgs,
    n: usize,
    drill: &DrillArgs,
    trace: &TraceArgs,
    out: &OutputArgs,
) -> Result<ExitCode> {
    let rate = trace.rate_hz(if args.scenario == Some(Scenario::Rock) {
        ROCK_RATE_HZ
    } else {
        DEFAULT_RATE_HZ
    });
    let preset = drill.preset_or(if args.scenario.is_some() {
        Preset::Calibrated(LcCase::A1)
    } else {
        Preset::Ideal
    });
    let mut params = preset.params();
    if args.scenario.is_some() {
        params.mdot_in_kg_s = SCENARIO_MDOT_IN_KG_S;
    }
    let params = drill.apply(params)?;
    let truth_path = args.truth.as_ref();
    if truth_path.is_none() && out.out.is_none() {
        bail!("--strikes writes telemetry (--out FILE), a truth table (--truth FILE) or both: give at least one");
    }
    if n == 0 {
        bail!("--strikes 0: nothing to simulate");
    }
    let (po_default, tc_default, abn_default) = match args.scenario {
        Some(Scenario::Lc) => (3.9, 3.4, 0.0),
        Some(Scenario::Rock) => (8.0, 4.4, 0.3),
        None => (0.0, 0.0, 0.0),
    };
    let po_scatter = args.po_scatter_psi.unwrap_or(po_default);
    let tc_scatter = args.t_close_scatter_ms.unwrap_or(tc_default);
    let abnormal = args.abnormal.unwrap_or(abn_default);
    // The default as (start, width) exactly: 0.45 - 0.15 is not 0.30 in binary, and the
    // committed logs were drawn with 0.30.
    let (area_lo, area_hi) = args.degraded_area.unwrap_or((0.15, 0.45));
    let area_span = args.degraded_area.map_or(0.30, |(lo, hi)| hi - lo);
    for (flag, v) in [
        ("--po-scatter-psi", po_scatter),
        ("--t-close-scatter-ms", tc_scatter),
    ] {
        if !(v.is_finite() && v >= 0.0) {
            bail!("{flag} {v}: a standard deviation must be finite and >= 0");
        }
    }
    if !(0.0..=1.0).contains(&abnormal) {
        bail!("--abnormal {abnormal}: a share between 0 and 1");
    }
    let sensors = args
        .sensors
        .unwrap_or(if args.scenario.is_some() || !args.gauge.is_empty() {
            Sensors::Lab
        } else {
            Sensors::Ideal
        });
    let p_atm = params.p_atm_pa;
    let model = Drill::new(params.clone())?;
    let nominal = CycleInputs::nominal(&model);
    if out.out.is_some() {
        if let Some(msg) = too_many_samples(&model, nominal, n, rate, drill.rtol)? {
            return super::usage(&msg);
        }
    }
    let mut rng = Rng::new(args.seed);
    let (po_sd, tc_sd) = (po_scatter * PA_PER_PSI, tc_scatter * 1e-3);
    // Abnormal cycles (paper sec:RockExperiments: partial, slow openings from a shifted control
    // magnet): open area 15-45 % of the bore (or `--degraded-area`), opening stretched to 95 %
    // of the open time, and the valve held open 1-1.5x longer.
    let mut inputs = move |_k: usize| {
        let dp = po_sd * rng.normal3();
        let dt = tc_sd * rng.normal3();
        let mut c = CycleInputs {
            p_open_pa: (nominal.p_open_pa + dp).max(PA_PER_PSI),
            t_close_s: (nominal.t_close_s + dt).max(1e-3),
            ..nominal
        };
        if rng.uniform() <= abnormal {
            c.area_scale = area_lo + area_span * rng.uniform();
            c.t_open_frac = 0.95;
            c.t_close_s *= 1.0 + 0.5 * rng.uniform();
            c.abnormal = true;
        }
        c
    };
    let cfg = CycleConfig {
        n_cycles: n,
        rtol: drill.rtol,
        sample_rate_hz: out.out.as_ref().map(|_| rate),
        ..Default::default()
    };
    let mut comments = header_comments(preset, &params, rate, args.seed, &format!("{n} cycles"));
    // Options by the names they are given on the command line.
    let name = |v: Option<clap::builder::PossibleValue>| {
        v.map_or("none".into(), |v| v.get_name().to_string())
    };
    comments.push(format!(
        "scenario {}, sensors {}; per-cycle scatter: p_o sd {po_scatter} psi, t_close sd {tc_scatter} ms (truncated at 3 sd); abnormal share {abnormal}",
        name(args.scenario.and_then(|s| s.to_possible_value())),
        name(sensors.to_possible_value()),
    ));
    if args.degraded_area.is_some() {
        comments.push(format!(
            "degraded openings: open area {area_lo}-{area_hi} of the bore"
        ));
    }
    let instruments = match sensors {
        Sensors::Ideal => None,
        Sensors::Lab => {
            let c = lab_sensors(&args.gauge);
            comments.push(format!(
                "lab sensors: p_h {} psi rms, {} psi steps; p_v gauge {} Hz bandwidth, {} Hz updates, {} psi rms, {} psi steps; load cell {} N rms, {} N steps",
                c.hammer_noise_psi, c.hammer_step_psi, c.vent_bandwidth_hz, c.vent_update_hz, c.vent_noise_psi, c.vent_step_psi, c.load_noise_n, c.load_step_n
            ));
            if !args.gauge.is_empty() {
                let e = |g: &wip_model::sensors::GaugeError| {
                    format!(
                        "zero {} psi, gain {}, drift {} psi/h",
                        g.zero_psi, g.gain, g.drift_psi_per_h
                    )
                };
                comments.push(format!(
                    "gauge errors: p_h {}, {} Hz bandwidth; p_v {}",
                    e(&c.hammer_error),
                    c.hammer_bandwidth_hz,
                    e(&c.vent_error)
                ));
            }
            Some(Instruments::new(c, rate, args.seed))
        }
    };
    // Both files are created (in their temporary form, stale ones of a killed run removed)
    // before the run, so that a path that cannot be written fails at once; the truth is staged
    // complete before the telemetry is renamed into place, and renamed right after it.
    // The outputs' folders are made, as `wip analyze` makes its `--out`.
    for p in [truth_path, out.out.as_ref()].into_iter().flatten() {
        if let Some(dir) = p.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir)
                .map_err(|e| anyhow::anyhow!("{}: cannot create the folder: {e}", dir.display()))?;
        }
    }
    let mut truth = match truth_path {
        Some(t) => {
            AtomicFile::remove_stale(t);
            Some(TableWriter::create(t, &TRUTH_SCHEMA, &comments, &[])?)
        }
        None => None,
    };
    let mut sink = TraceSink::new(
        out.out.as_ref(),
        &comments,
        p_atm,
        trace.wob_n,
        rate,
        instruments,
        n_trace_channels(trace.channels),
    )?;
    let started = std::time::Instant::now();
    let bar = Bar::new(n as u64, Count::Items("cycles"), false);
    let mut counted = |k: usize| {
        bar.set(k as u64);
        inputs(k)
    };
    let run = simulate_cycles(&model, &cfg, &mut counted, &mut |s| sink.push(s))?;
    bar.finish();
    let wall = started.elapsed().as_secs_f64();
    let truth = match truth.as_mut() {
        Some(t) => {
            for s in &run.strikes {
                t.write_row(&truth_row(s))?;
            }
            truth.map(|t| t.finish_staged()).transpose()?
        }
        None => None,
    };
    let rows = sink.finish()?;
    if let Some(t) = truth {
        t.commit()?;
    }
    let struck: Vec<&StrikeTruth> = run.strikes.iter().filter(|s| s.t_h_s.is_some()).collect();
    let mean_e = struck.iter().map(|s| s.e_strike_j).sum::<f64>() / struck.len().max(1) as f64;
    if out.json {
        let v = json!({
            "preset": preset.name(), "cycles": n, "strikes": struck.len(), "t_end_s": run.t_end_s,
            "mean_e_strike_j": mean_e, "rhs_evals": run.stats.rhs_evals, "samples": rows, "wall_s": wall,
        });
        println!("{}", serde_json::to_string_pretty(&v)?);
    } else {
        println!("wip simulate: preset {}, {n} cycles in {:.3} simulated s ({:.1} simulated s per wall s)", preset.name(), run.t_end_s, run.t_end_s / wall.max(1e-9));
        println!(
            "  strikes {} (mean E {:.3} J, mean strike rate {:.2} Hz), abnormal {}",
            struck.len(),
            mean_e,
            n as f64 / run.t_end_s,
            run.strikes.iter().filter(|s| s.abnormal).count()
        );
        if let Some(t) = truth_path {
            println!("  truth -> {}", t.display());
        }
        if let Some(path) = &out.out {
            println!(
                "  telemetry: {rows} samples at {} Hz -> {}",
                rate,
                path.display()
            );
        }
    }
    Ok(ExitCode::SUCCESS)
}
