//! `wip simulate`: the drill model from the command line, in one of four modes:
//!
//! * one strike, when no mode flag is given ([`strike`]);
//! * `--sweep NAME=START:STOP:STEP`, repeatable for a grid, run in parallel ([`sweep`]);
//! * `--reproduce`, the paper's model results against their tolerances ([`reproduce`]);
//! * `--strikes N`, N cycles of synthetic telemetry with a per-strike truth table
//!   ([`telemetry`]).
//!
//! One clap [`Args`] takes every flag. The flags that build the drill ([`DrillArgs`]) and choose
//! the outputs ([`OutputArgs`]) are declared here; each mode's own flags are declared in its module
//! and flattened in, and [`trace`] holds the trace flags and writer that the single strike and
//! `--strikes` share. clap rejects a command line that names two modes, and the flags a mode
//! would ignore (the rules are listed on [`Args`]).
//!
//! Parameters are built in this order: `--preset`, then `--params FILE` (a partial TOML file whose
//! keys replace the preset's), then `--energy`, `--po`, and every `--set NAME=VALUE` in order.

mod reproduce;
mod strike;
mod sweep;
mod telemetry;
mod trace;

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{bail, Context, Result};
use clap::{ArgGroup, ValueEnum};
use wip_model::{EnergyClosure, Params, Preset, PA_PER_PSI};

/// Run the drill model.
///
/// Examples:
///   wip simulate --po 100
///   wip simulate --preset calibrated-1b --json
///   wip simulate --sweep p_o_psig=30:100:5 --json
///   wip simulate --reproduce
///   wip simulate --preset calibrated --strikes 20 --rate 50000 --truth truth.csv --out run.csv
///
const AFTER_HELP: &str = "\
Examples:
  wip simulate --po 100                                  one strike at 100 psig, a readable summary
  wip simulate --preset calibrated-1b --json             one strike of the calibrated drill as JSON
  wip simulate --set c2_kg_s=3 --po 90                   any parameter, one at a time
  wip simulate --sweep p_o_psig=30:100:5                 a sweep: table and power-law exponents
  wip simulate --reproduce                               the paper's model results (exit 1 if a row misses)
  wip simulate --scenario rock --strikes 100 --out rock.csv --truth rock_truth.csv
                                                         a synthetic rock-test log and its truth
  wip simulate --scenario rock --strikes 100 --gauge hammer:zero=0.5 --out z.csv
                                                         the same through a hammer gauge 0.5 psi off";

/// Rules clap enforces (usage error, exit status 2), each declared on the flag it restricts:
/// * `--sweep`, `--reproduce` and `--strikes` exclude each other (group `mode`);
/// * `--reproduce` runs the tabulated parameters and writes no file: besides `--json` it takes
///   only `--energy`;
/// * `--sweep` writes a table, not a trace: no `--rate`, `--wob-n` or `--channels`;
/// * `--strikes` draws no figures: no `--plot`;
/// * `--threads` needs `--sweep`; `--truth` and `--seed` need `--strikes`.
///
/// `--scenario`, `--sensors`, `--abnormal` and the scatter flags without `--strikes` are refused
/// by [`telemetry::TelemetryArgs::check_needs_strikes`] (exit status 1).
#[derive(Debug, clap::Args)]
#[command(verbatim_doc_comment)]
#[command(group(ArgGroup::new("mode").args(["sweep", "reproduce", "strikes"]).multiple(false)))]
#[command(after_help = AFTER_HELP)]
pub struct Args {
    #[command(flatten)]
    drill: DrillArgs,
    #[command(flatten)]
    output: OutputArgs,
    #[command(flatten)]
    sweep: sweep::SweepArgs,
    #[command(flatten)]
    reproduce: reproduce::ReproduceArgs,
    #[command(flatten)]
    telemetry: telemetry::TelemetryArgs,
    #[command(flatten)]
    trace: trace::TraceArgs,
}

/// The drill's parameters: every mode but `--reproduce`, which runs the tabulated ones.
#[derive(Debug, clap::Args)]
#[command(next_help_heading = "Drill parameters")]
struct DrillArgs {
    /// Valve opening pressure p_o in psig (overrides the preset's).
    #[arg(long, value_name = "PSIG")]
    po: Option<f64>,
    /// Parameter preset: ideal (default; calibrated-1a with --scenario), calibrated[-1a|-1b|-1c], mars.
    #[arg(long, value_parser = parse_preset)]
    preset: Option<Preset>,
    /// TOML parameter file; its keys replace the preset's (field names as in `tab:parametersTable`, SI units).
    #[arg(long, value_name = "FILE")]
    params: Option<PathBuf>,
    /// Set one parameter, e.g. `c2_kg_s=1.75`, `gas.gamma=1.3`, `valve=paper`, `p_o_psig=80`,
    /// `y0_mm=13.5` (unit suffixes _psig/_psi/_mm/_ms convert). Repeatable.
    #[arg(long = "set", value_name = "NAME=VALUE")]
    set: Vec<String>,
    /// Hammer-chamber energy closure (also for --reproduce).
    #[arg(long, value_enum)]
    energy: Option<EnergyArg>,
    /// Integrator relative tolerance.
    #[arg(long, default_value_t = wip_model::DEFAULT_RTOL)]
    rtol: f64,
}

/// Where results go.
#[derive(Debug, clap::Args)]
#[command(next_help_heading = "Output")]
struct OutputArgs {
    /// Write the strike trace (single strike) or the telemetry (--strikes) to a .csv, .mcap or
    /// .parquet file, or the sweep table (--sweep) to .csv or .parquet.
    #[arg(long, value_name = "FILE")]
    out: Option<PathBuf>,
    /// Draw figures into this directory (PNG and SVG): the strike's traces (single strike:
    /// pressures and F_LC; speed and energy) or, for a one-parameter sweep, t_h and E on log-log
    /// axes with their power-law fits.
    #[arg(long, value_name = "DIR")]
    plot: Option<PathBuf>,
    /// Print one JSON document instead of the readable summary.
    #[arg(long)]
    json: bool,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum EnergyArg {
    /// `eq:Th` as published (no boundary work).
    Paper,
    /// Open-system first law with p dV work.
    FirstLaw,
}

impl From<EnergyArg> for EnergyClosure {
    fn from(e: EnergyArg) -> Self {
        match e {
            EnergyArg::Paper => EnergyClosure::Paper,
            EnergyArg::FirstLaw => EnergyClosure::FirstLaw,
        }
    }
}

fn parse_preset(s: &str) -> Result<Preset, String> {
    s.parse()
}

/// Gauge pressure in psi of an absolute pressure in Pa.
fn psig(p_abs_pa: f64, p_atm_pa: f64) -> f64 {
    (p_abs_pa - p_atm_pa) / PA_PER_PSI
}

/// Resolve `po` as an alias of `p_o_psig` for --set/--sweep.
fn param_name(name: &str) -> &str {
    match name {
        "po" | "po_psig" => "p_o_psig",
        other => other,
    }
}

impl DrillArgs {
    /// `--preset`, or the mode's default.
    fn preset_or(&self, default: Preset) -> Preset {
        self.preset.unwrap_or(default)
    }

    /// `--params`, `--energy`, `--po` and each `--set`, in this order, applied to `p` (the
    /// preset's parameters, as the mode adjusted them).
    fn apply(&self, mut p: Params) -> Result<Params> {
        if let Some(path) = &self.params {
            let text = std::fs::read_to_string(path)
                .with_context(|| format!("{}: cannot read", path.display()))?;
            p.overlay_toml(&text)
                .with_context(|| format!("{}", path.display()))?;
        }
        if let Some(e) = self.energy {
            p.energy = e.into();
        }
        if let Some(po) = self.po {
            p.set("p_o_psig", &po.to_string())
                .with_context(|| format!("--po {po}"))?;
        }
        for kv in &self.set {
            let (k, v) = kv
                .split_once('=')
                .with_context(|| format!("--set {kv}: expected NAME=VALUE"))?;
            p.set(param_name(k.trim()), v)
                .with_context(|| format!("--set {kv}"))?;
        }
        Ok(p)
    }
}

/// The `#` lines that head every file `wip simulate` writes. The single strike and the sweep
/// record the default seed: they draw nothing.
fn header_comments(preset: Preset, p: &Params, rate_hz: f64, seed: u64, what: &str) -> Vec<String> {
    vec![
        format!("wip {} simulate: {what}", env!("CARGO_PKG_VERSION")),
        format!(
            "preset {}, energy {:?}, p_o {:.3} psig, mdot_in {:e} kg/s, rate {} Hz, seed {}",
            preset.name(),
            p.energy,
            p.p_o_pa / PA_PER_PSI,
            p.mdot_in_kg_s,
            rate_hz,
            seed
        ),
        "units: time s, pressure psig (gauge on p_atm), force N, position m, speed m/s, temperature K, area m^2".to_string(),
        "f_load_n = WOB - F_h (eq:FLCdef with the weight-on-bit tare); model-only columns: y_m ydot_mps p_exhaust_psig t_h_k a_v1_m2".to_string(),
    ]
}

/// A usage error found after clap: the message, a pointer to `--help`, exit status 2.
fn usage(msg: &str) -> Result<ExitCode> {
    eprintln!("wip simulate: {msg}");
    eprintln!("Try `wip simulate --help`.");
    Ok(ExitCode::from(2))
}

pub fn run(a: Args) -> Result<ExitCode> {
    a.telemetry.check_needs_strikes()?;
    if !(a.drill.rtol > 0.0 && a.drill.rtol < 1e-2) {
        bail!("--rtol {}: must be in (0, 1e-2)", a.drill.rtol);
    }
    // clap's `mode` group lets at most one of these through.
    if a.reproduce.reproduce {
        return reproduce::run(a.drill.energy, a.output.json);
    }
    if !a.sweep.sweep.is_empty() {
        return sweep::run(&a.sweep, &a.drill, &a.output);
    }
    if let Some(n) = a.telemetry.strikes {
        return telemetry::run(&a.telemetry, n, &a.drill, &a.trace, &a.output);
    }
    strike::run(&a.drill, &a.trace, &a.output)
}

#[cfg(test)]
mod tests {
    use clap::{Args as _, Command};

    /// clap checks, when a command is built, that every id a group, conflict or requirement
    /// names is a flag, and that no two flags share an id or a name.
    #[test]
    fn simulate_flags_and_rules_are_well_formed() {
        super::Args::augment_args(Command::new("simulate")).debug_assert();
    }

    #[test]
    fn simulate_mode_rules() {
        let parse = |args: &[&str]| {
            super::Args::augment_args(Command::new("simulate"))
                .try_get_matches_from(std::iter::once("simulate").chain(args.iter().copied()))
        };
        for ok in [
            &[
                "--po", "80", "--rate", "1000", "--wob-n", "40", "--out", "s.csv",
            ][..],
            &[
                "--sweep",
                "po=30:100:5",
                "--threads",
                "2",
                "--plot",
                "d",
                "--out",
                "g.csv",
            ],
            &["--reproduce", "--energy", "first-law", "--json"],
            &[
                "--strikes",
                "3",
                "--truth",
                "t.csv",
                "--seed",
                "5",
                "--rate",
                "1000",
            ],
        ] {
            assert!(parse(ok).is_ok(), "{ok:?}");
        }
        for bad in [
            &["--sweep", "po=30:100:5", "--reproduce"][..],
            &["--sweep", "po=30:100:5", "--strikes", "3"],
            &["--reproduce", "--strikes", "3"],
            &["--reproduce", "--po", "80"],
            &["--reproduce", "--set", "c2_kg_s=1"],
            &["--reproduce", "--out", "r.csv"],
            &["--sweep", "po=30:100:5", "--rate", "1000"],
            &["--sweep", "po=30:100:5", "--wob-n", "40"],
            &["--strikes", "3", "--truth", "t.csv", "--plot", "d"],
            &["--threads", "2"],
            &["--threads", "2", "--strikes", "3", "--truth", "t.csv"],
            &["--truth", "t.csv"],
            &["--seed", "5", "--sweep", "po=30:100:5"],
        ] {
            let e = parse(bad).expect_err(&format!("{bad:?}"));
            assert_eq!(e.exit_code(), 2, "{bad:?}");
        }
    }
}
