//! `--sweep NAME=START:STOP:STEP`: one strike per point of a parameter grid (the first axis
//! varies slowest), run in parallel on `--threads` workers; the rows do not depend on the thread
//! count. A one-parameter sweep also fits power laws `t_h ~ x^b` and `E ~ x^b` through its points
//! (as the paper does against `p_o` in `sec:idealModelResults`).
//!
//! Each point sets its parameters with [`set`], straight into the field of [`Params`] that
//! [`SWEEPABLE`] names.

use std::fmt;
use std::process::ExitCode;

use anyhow::{bail, Context, Result};
use rayon::prelude::*;
use serde_json::json;
use wip_model::reproduce::power_law_fit;
use wip_model::{simulate_strike, Drill, ParamError, Params, Preset, StrikeOptions, PA_PER_PSI};

use super::telemetry::DEFAULT_SEED;
use super::trace::DEFAULT_RATE_HZ;
use super::{header_comments, param_name, psig, DrillArgs, OutputArgs};
use crate::out::table::{Cell, Kind, TableWriter};
use wip_telemetry::atomic::AtomicFile;

/// The sweep mode's flags. clap refuses `--sweep` with `--rate`, `--wob-n` and `--channels` (a
/// sweep writes a table of results, not a trace), and `--threads` without `--sweep`. (`requires`
/// alone would let `--threads` through beside another mode: clap waives a requirement on an arg
/// that conflicts with one present, as the `mode` group makes `--sweep` do; hence the explicit
/// conflicts.)
#[derive(Debug, clap::Args)]
#[command(next_help_heading = "Parameter sweep (--sweep)")]
pub(super) struct SweepArgs {
    /// Sweep a parameter, NAME=START:STOP:STEP (inclusive). Repeat for a grid. NAME is a numeric
    /// field of the parameters (`p_o_pa`, `c2_kg_s`, `gas.gamma`, ...) or a unit alias of one
    /// (`po`, `p_o_psig`, `y0_mm`, `t_close_ms`).
    #[arg(
        long,
        value_name = "NAME=START:STOP:STEP",
        conflicts_with_all = ["rate", "wob_n", "channels"]
    )]
    pub(super) sweep: Vec<String>,
    /// Worker threads (default: all cores).
    #[arg(long, requires = "sweep", conflicts_with_all = ["reproduce", "strikes"])]
    threads: Option<usize>,
}

/// A parameter's field, for reading and writing.
type Field = fn(&mut Params) -> &mut f64;

/// Every number of [`Params`] (and of its `gas`) by its field name, in SI units.
pub(super) const SWEEPABLE: [(&str, Field); 32] = [
    ("g_m_s2", |p| &mut p.g_m_s2),
    ("v_v_m3", |p| &mut p.v_v_m3),
    ("eta_v", |p| &mut p.eta_v),
    ("d_v1_m", |p| &mut p.d_v1_m),
    ("t_close_s", |p| &mut p.t_close_s),
    ("t_open_frac", |p| &mut p.t_open_frac),
    ("c_v1", |p| &mut p.c_v1),
    ("mdot_in_kg_s", |p| &mut p.mdot_in_kg_s),
    ("p_o_pa", |p| &mut p.p_o_pa),
    ("d_v2_m", |p| &mut p.d_v2_m),
    ("c_v2", |p| &mut p.c_v2),
    ("c1_n", |p| &mut p.c1_n),
    ("c2_kg_s", |p| &mut p.c2_kg_s),
    ("v_0e_m3", |p| &mut p.v_0e_m3),
    ("v_0h_m3", |p| &mut p.v_0h_m3),
    ("m_h_kg", |p| &mut p.m_h_kg),
    ("k_n_m", |p| &mut p.k_n_m),
    ("l_s_m", |p| &mut p.l_s_m),
    ("d_h_m", |p| &mut p.d_h_m),
    ("d_ch_m", |p| &mut p.d_ch_m),
    ("l_h_m", |p| &mut p.l_h_m),
    ("l_ch_m", |p| &mut p.l_ch_m),
    ("y0_m", |p| &mut p.y0_m),
    ("h_gap_m", |p| &mut p.h_gap_m),
    ("t_0atm_k", |p| &mut p.t_0atm_k),
    ("p_atm_pa", |p| &mut p.p_atm_pa),
    ("k_w_n_m", |p| &mut p.k_w_n_m),
    ("c_w_n_s_m", |p| &mut p.c_w_n_s_m),
    ("orifice_r_lam", |p| &mut p.orifice_r_lam),
    ("gas.gamma", |p| &mut p.gas.gamma),
    ("gas.r_j_kgk", |p| &mut p.gas.r_j_kgk),
    ("gas.mu_pa_s", |p| &mut p.gas.mu_pa_s),
];

/// Unit aliases: a name ending in the first suffix sets the field ending in the second, the value
/// times the factor (the same aliases as `Params::set`).
const UNIT_ALIASES: [(&str, &str, f64); 4] = [
    ("_psig", "_pa", PA_PER_PSI),
    ("_psi", "_pa", PA_PER_PSI),
    ("_mm", "_m", 1e-3),
    ("_ms", "_s", 1e-3),
];

/// A sweep point that cannot be set.
#[derive(Debug, Clone, PartialEq)]
pub(super) enum SetError {
    /// No entry of [`SWEEPABLE`] has this name, nor does it after its unit alias.
    Unknown(String),
    /// The value leaves parameters that [`Params::validate`] refuses.
    Invalid(ParamError),
}

impl fmt::Display for SetError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            SetError::Unknown(name) => {
                let known: Vec<&str> = SWEEPABLE.iter().map(|(n, _)| *n).collect();
                write!(
                    f,
                    "unknown parameter `{name}`; a sweep sets one of {} (or, with a unit alias, \
                     *_psig or *_psi for *_pa, *_mm for *_m, *_ms for *_s, po for p_o_psig)",
                    known.join(", ")
                )
            }
            SetError::Invalid(e) => e.fmt(f),
        }
    }
}

impl std::error::Error for SetError {}

/// Set the parameter `name` to `value`, given in the unit its name carries: an entry of
/// [`SWEEPABLE`] in SI units, or a unit alias of one (`p_o_psig` in psig, `y0_mm` in mm,
/// `t_close_ms` in ms; `po` stands for `p_o_psig`). The parameters are validated afterwards; if
/// they fail, `p` is left as it was.
pub(super) fn set(p: &mut Params, name: &str, value: f64) -> Result<(), SetError> {
    let name_si = param_name(name);
    let (field, factor) = UNIT_ALIASES
        .iter()
        .find_map(|(suffix, si, factor)| {
            name_si
                .strip_suffix(suffix)
                .map(|stem| (format!("{stem}{si}"), *factor))
        })
        .unwrap_or_else(|| (name_si.to_string(), 1.0));
    let Some((_, field)) = SWEEPABLE.iter().find(|(n, _)| *n == field) else {
        return Err(SetError::Unknown(name.to_string()));
    };
    let old = std::mem::replace(field(p), value * factor);
    if let Err(e) = p.validate() {
        *field(p) = old;
        return Err(SetError::Invalid(e));
    }
    Ok(())
}

/// Most points of a sweep's grid, all axes together: 10^5 strikes, about 15 min on two cores.
pub(super) const MAX_GRID_POINTS: u64 = 100_000;

/// One axis of a sweep: `count` values from `start` by `step`.
#[derive(Debug, Clone, PartialEq)]
struct Axis {
    name: String,
    start: f64,
    step: f64,
    /// How many values, as a float: a hostile range can ask for more than `u64` holds.
    count: f64,
}

impl Axis {
    fn values(&self) -> Vec<f64> {
        (0..self.count as u64)
            .map(|i| self.start + self.step * i as f64)
            .collect()
    }
}

/// `NAME=START:STOP:STEP` -> its axis.
fn parse_sweep(s: &str) -> Result<Axis> {
    let (name, range) = s
        .split_once('=')
        .with_context(|| format!("--sweep {s}: expected NAME=START:STOP:STEP"))?;
    let parts: Vec<&str> = range.split(':').collect();
    let [a, b, c] = parts.as_slice() else {
        bail!("--sweep {s}: expected START:STOP:STEP")
    };
    let num = |x: &str| {
        x.trim()
            .parse::<f64>()
            .with_context(|| format!("--sweep {s}: `{x}` is not a number"))
    };
    let (start, stop, step) = (num(a)?, num(b)?, num(c)?);
    let steps = (stop - start) / step;
    if !(step.is_finite() && step != 0.0 && start.is_finite() && stop.is_finite())
        || steps.is_nan()
        || steps < 0.0
    {
        bail!("--sweep {s}: STEP must be non-zero and lead from START to STOP");
    }
    Ok(Axis {
        name: name.trim().to_string(),
        start,
        step,
        count: (steps + 1e-9).floor() + 1.0,
    })
}

/// The usage error for a grid of more than [`MAX_GRID_POINTS`] points, naming every axis's
/// count and their product.
fn grid_too_big(sweeps: &[String], axes: &[Axis]) -> Option<String> {
    let product: f64 = axes.iter().map(|a| a.count).product();
    if product <= MAX_GRID_POINTS as f64 {
        return None;
    }
    let flags: Vec<String> = sweeps.iter().map(|s| format!("--sweep {s}")).collect();
    let counts: Vec<String> = axes.iter().map(|a| format!("{}", a.count)).collect();
    let product = if product < 1e15 {
        format!("{product}")
    } else {
        format!("{product:.3e}")
    };
    let of = if axes.len() > 1 {
        format!(" ({})", counts.join(" × "))
    } else {
        String::new()
    };
    Some(format!(
        "{}: the grid has {product} points{of}; a sweep runs at most {MAX_GRID_POINTS} points in all",
        flags.join(" ")
    ))
}

pub(super) fn run(args: &SweepArgs, drill: &DrillArgs, out: &OutputArgs) -> Result<ExitCode> {
    let preset = drill.preset_or(Preset::Ideal);
    let base = drill.apply(preset.params())?;
    let parsed: Vec<Axis> = args
        .sweep
        .iter()
        .map(|s| parse_sweep(s))
        .collect::<Result<_>>()?;
    if let Some(msg) = grid_too_big(&args.sweep, &parsed) {
        return super::usage(&msg);
    }
    let axes: Vec<(String, Vec<f64>)> = parsed
        .into_iter()
        .map(|a| (a.name.clone(), a.values()))
        .collect();
    // Cartesian grid, first axis slowest.
    let mut grid: Vec<Vec<f64>> = vec![vec![]];
    for (_, vals) in &axes {
        grid = grid
            .into_iter()
            .flat_map(|pt| vals.iter().map(move |v| [pt.clone(), vec![*v]].concat()))
            .collect();
    }
    // Validate every point's parameters before any work.
    let points: Vec<Params> = grid
        .iter()
        .map(|pt| {
            let mut p = base.clone();
            for ((name, _), v) in axes.iter().zip(pt) {
                set(&mut p, name, *v).with_context(|| format!("--sweep {name}={v}"))?;
            }
            Ok(p)
        })
        .collect::<Result<_>>()?;
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(args.threads.unwrap_or(0))
        .build()
        .context("thread pool")?;
    let opts = StrikeOptions {
        rtol: drill.rtol,
        ..Default::default()
    };
    let results: Vec<_> = pool.install(|| {
        points
            .par_iter()
            .map(|p| -> Result<_> {
                let d = Drill::new(p.clone())?;
                Ok(simulate_strike(&d, &opts, &mut |_| {})?)
            })
            .collect::<Vec<_>>()
    });
    let p_atm = base.p_atm_pa;
    let mut rows = Vec::with_capacity(results.len());
    for (pt, r) in grid.iter().zip(results) {
        let r = r?;
        rows.push((pt.clone(), r));
    }
    let (t_exp, e_exp) = if axes.len() == 1 {
        let th: Vec<(f64, f64)> = rows
            .iter()
            .filter_map(|(pt, r)| r.t_h_s.map(|t| (pt[0], t)))
            .collect();
        let e: Vec<(f64, f64)> = rows.iter().map(|(pt, r)| (pt[0], r.e_strike_j)).collect();
        (
            power_law_fit(&th).map(|f| f.0),
            power_law_fit(&e).map(|f| f.0),
        )
    } else {
        (None, None)
    };
    let names: Vec<&str> = axes.iter().map(|(n, _)| n.as_str()).collect();
    if let Some(dir) = &out.plot {
        if axes.len() != 1 {
            bail!(
                "--plot draws one-parameter sweeps (this one has {} axes)",
                axes.len()
            );
        }
        std::fs::create_dir_all(dir)
            .with_context(|| format!("{}: cannot create", dir.display()))?;
        let th: Vec<(f64, f64)> = rows
            .iter()
            .filter_map(|(pt, r)| r.t_h_s.map(|t| (pt[0], t)))
            .collect();
        let e: Vec<(f64, f64)> = rows.iter().map(|(pt, r)| (pt[0], r.e_strike_j)).collect();
        let fig = crate::plot::model::SweepFits {
            name: names[0].to_string(),
            t_fit: power_law_fit(&th).map(|f| (f.0, f.1)),
            e_fit: power_law_fit(&e).map(|f| (f.0, f.1)),
            t_h: th,
            e,
        };
        let files = crate::plot::save(&fig, &dir.join("sweep_fits"))?;
        if !out.json {
            eprintln!("wip simulate: figure -> {}", files[0].display());
        }
    }
    if let Some(path) = &out.out {
        AtomicFile::remove_stale(path);
        let mut schema: Vec<(&str, Kind)> = names.iter().map(|n| (*n, Kind::F64)).collect();
        schema.extend([
            ("t_h_s", Kind::OptF64),
            ("e_strike_j", Kind::F64),
            ("v_strike_mps", Kind::F64),
            ("p_h_peak_psig", Kind::F64),
            ("rhs_evals", Kind::I64),
        ]);
        let mut t = TableWriter::create(
            path,
            &schema,
            &header_comments(
                preset,
                &base,
                DEFAULT_RATE_HZ,
                DEFAULT_SEED,
                &format!("sweep {}", args.sweep.join(" ")),
            ),
            &[],
        )?;
        for (pt, r) in &rows {
            let mut cells: Vec<Cell> = pt.iter().map(|v| Cell::F(*v)).collect();
            cells.extend([
                Cell::OptF(r.t_h_s),
                Cell::F(r.e_strike_j),
                Cell::F(r.v_strike_m_s),
                Cell::F(psig(r.p_h_peak_pa, p_atm)),
                Cell::I(r.stats.rhs_evals as i64),
            ]);
            t.write_row(&cells)?;
        }
        t.finish()?;
    }
    if out.json {
        let jrows: Vec<_> = rows
            .iter()
            .map(|(pt, r)| {
                let mut m = serde_json::Map::new();
                for (n, v) in names.iter().zip(pt) {
                    m.insert(n.to_string(), json!(v));
                }
                m.insert("t_h_s".into(), json!(r.t_h_s));
                m.insert("e_strike_j".into(), json!(r.e_strike_j));
                m.insert("v_strike_mps".into(), json!(r.v_strike_m_s));
                m.insert("p_h_peak_psig".into(), json!(psig(r.p_h_peak_pa, p_atm)));
                serde_json::Value::Object(m)
            })
            .collect();
        println!(
            "{}",
            serde_json::to_string_pretty(
                &json!({"rows": jrows, "t_h_exponent": t_exp, "e_exponent": e_exp})
            )?
        );
    } else {
        println!(
            "wip simulate --sweep: preset {}, {} points",
            preset.name(),
            rows.len()
        );
        let head: Vec<String> = names.iter().map(|n| format!("{n:>12}")).collect();
        println!(
            "{} {:>10} {:>9} {:>9} {:>12}",
            head.join(" "),
            "t_h ms",
            "E J",
            "v m/s",
            "p_h pk psig"
        );
        for (pt, r) in &rows {
            let vals: Vec<String> = pt.iter().map(|v| format!("{v:>12.6}")).collect();
            let th = r
                .t_h_s
                .map_or("-".to_string(), |t| format!("{:.4}", t * 1e3));
            println!(
                "{} {:>10} {:>9.3} {:>9.3} {:>12.2}",
                vals.join(" "),
                th,
                r.e_strike_j,
                r.v_strike_m_s,
                psig(r.p_h_peak_pa, p_atm)
            );
        }
        if axes.len() == 1 {
            let f = |x: Option<f64>| x.map_or("n/a".to_string(), |b| format!("{b:+.3}"));
            println!(
                "power-law fits against {}: t_h ~ x^{}, E ~ x^{}",
                names[0],
                f(t_exp),
                f(e_exp)
            );
        }
    }
    Ok(ExitCode::SUCCESS)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sweep_parsing() {
        let a = parse_sweep("p_o_psig=30:100:5").unwrap();
        assert_eq!(a.name, "p_o_psig");
        let v = a.values();
        assert_eq!(v.len(), 15);
        assert_eq!((v[0], v[14]), (30.0, 100.0));
        assert_eq!(
            parse_sweep("x=1:0.5:-0.25").unwrap().values(),
            vec![1.0, 0.75, 0.5]
        );
        for bad in [
            "x=1:2",
            "x1:2:3",
            "x=1:2:0",
            "x=1:2:-1",
            "x=a:2:1",
            "x=nan:1:1",
        ] {
            assert!(parse_sweep(bad).is_err(), "{bad}");
        }
    }

    /// The grid's size is the product of its axes' counts, checked before any value is made,
    /// however large (a count beyond `u64` included).
    #[test]
    fn grid_cap_is_on_the_product() {
        let sweeps = |s: &[&str]| -> (Vec<String>, Vec<Axis>) {
            let s: Vec<String> = s.iter().map(|x| x.to_string()).collect();
            let axes = s.iter().map(|x| parse_sweep(x).unwrap()).collect();
            (s, axes)
        };
        let (s, a) = sweeps(&["po=30:100:5", "c2_kg_s=0:2:0.5"]);
        assert_eq!(grid_too_big(&s, &a), None, "15 × 5 points");
        let (s, a) = sweeps(&["po=1:100000:1"]);
        assert_eq!(grid_too_big(&s, &a), None, "exactly the cap");
        let (s, a) = sweeps(&["po=1:7000:1", "c2_kg_s=0:99999:1"]);
        assert_eq!(
            grid_too_big(&s, &a).unwrap(),
            "--sweep po=1:7000:1 --sweep c2_kg_s=0:99999:1: the grid has 700000000 points \
             (7000 × 100000); a sweep runs at most 100000 points in all"
        );
        let (s, a) = sweeps(&["po=0:1e300:1e-300"]);
        assert_eq!(
            grid_too_big(&s, &a).unwrap(),
            "--sweep po=0:1e300:1e-300: the grid has inf points; a sweep runs at most 100000 \
             points in all"
        );
        let (s, a) = sweeps(&["po=0:1e30:1e-10"]);
        assert_eq!(
            grid_too_big(&s, &a).unwrap(),
            "--sweep po=0:1e30:1e-10: the grid has 1.000e40 points; a sweep runs at most 100000 \
             points in all"
        );
    }

    const PRESETS: [&str; 5] = [
        "ideal",
        "calibrated-1a",
        "calibrated-1b",
        "calibrated-1c",
        "mars",
    ];

    /// A value near `x` that every preset accepts for any parameter.
    fn nearby(x: f64) -> f64 {
        if x == 0.0 {
            1e-3
        } else {
            0.95 * x
        }
    }

    #[test]
    fn every_sweepable_name_round_trips() {
        for preset in PRESETS {
            let base = preset.parse::<Preset>().unwrap().params();
            for (name, field) in SWEEPABLE {
                let mut p = base.clone();
                let v = nearby(*field(&mut p));
                set(&mut p, name, v).unwrap_or_else(|e| panic!("{preset} {name}: {e}"));
                assert_eq!(*field(&mut p), v, "{preset} {name}");
                // Only that field moved, exactly as setting it by name through TOML does.
                let mut by_name = base.clone();
                by_name.set(name, &v.to_string()).unwrap();
                assert_eq!(p, by_name, "{preset} {name}");
            }
        }
    }

    #[test]
    fn unit_aliases_match_params_set() {
        let base = Params::default();
        for (name, v, si, want) in [
            ("po", 80.0, "p_o_pa", 80.0 * PA_PER_PSI),
            ("po_psig", 80.0, "p_o_pa", 80.0 * PA_PER_PSI),
            ("p_o_psig", 80.0, "p_o_pa", 80.0 * PA_PER_PSI),
            ("p_atm_psi", 14.0, "p_atm_pa", 14.0 * PA_PER_PSI),
            ("y0_mm", 13.5, "y0_m", 13.5e-3),
            ("t_close_ms", 25.0, "t_close_s", 25.0e-3),
            ("d_v1_mm", 12.0, "d_v1_m", 12.0e-3),
        ] {
            let mut p = base.clone();
            set(&mut p, name, v).unwrap();
            let (_, field) = SWEEPABLE.iter().find(|(n, _)| *n == si).unwrap();
            assert_eq!(*field(&mut p), want, "{name}");
            let mut by_name = base.clone();
            by_name.set(param_name(name), &v.to_string()).unwrap();
            assert_eq!(p, by_name, "{name}");
        }
    }

    #[test]
    fn sweepable_is_every_number_of_params() {
        fn numbers(prefix: &str, t: &toml::Table, out: &mut Vec<String>) {
            for (k, v) in t {
                match v {
                    toml::Value::Float(_) => out.push(format!("{prefix}{k}")),
                    toml::Value::Table(sub) => numbers(&format!("{prefix}{k}."), sub, out),
                    _ => {}
                }
            }
        }
        let mut fields = Vec::new();
        numbers(
            "",
            &toml::Table::try_from(Params::default()).unwrap(),
            &mut fields,
        );
        let mut names: Vec<String> = SWEEPABLE.iter().map(|(n, _)| n.to_string()).collect();
        fields.sort();
        names.sort();
        assert_eq!(names, fields);
    }

    #[test]
    fn unknown_names_and_bad_values_are_errors() {
        let base = Params::default();
        for bad in ["bogus", "valve", "energy", "gas", "gas.bogus", "p_o"] {
            let mut p = base.clone();
            let e = set(&mut p, bad, 1.0).unwrap_err();
            assert_eq!(e, SetError::Unknown(bad.to_string()));
            let msg = e.to_string();
            assert!(
                msg.starts_with(&format!("unknown parameter `{bad}`")),
                "{msg}"
            );
            for (name, _) in SWEEPABLE {
                assert!(msg.contains(name), "{msg} lacks {name}");
            }
            assert_eq!(p, base);
        }
        let mut p = base.clone();
        let e = set(&mut p, "m_h_kg", -1.0).unwrap_err();
        assert!(
            matches!(
                e,
                SetError::Invalid(ParamError::Invalid { name: "m_h_kg", .. })
            ),
            "{e}"
        );
        assert_eq!(
            p, base,
            "a refused value leaves the parameters as they were"
        );
    }
}
