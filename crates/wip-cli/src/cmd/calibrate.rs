//! `wip calibrate LOGS...`: fit the hammer's viscous friction `c2`, from the load cell (paper
//! `sec:LCExperimentsandModelComp`, with the comparison statistics laid out like
//! `tab:ErrorStatistics`) or from the hammer's returns after its strikes (the self-calibration of
//! `wip analyze`, which fits the hammer gauge's zero and gain too and needs no load cell).
//!
//! From the load cell:
//! * Calibration strikes: the normal strikes (classified with the paper's `c2 = 1.75`, or
//!   `--c2`) that the load cell also saw (`wip_analyze::calibrate::calibration_strikes`).
//! * Fit: the `c2 >= 0` that zeroes the mean of `ydot_LC(t_hLC) - ydot_p(t_hp)`, with
//!   `p_e = p_atm` (the paper's practice; see docs/fidelity.md on the exhaust back-pressure bias).
//! * Statistics at the fitted `c2`, over the strikes normal at that `c2` with a load-cell strike:
//!   `Δt_h = t_hLC - t_hp`, `Δẏ = ydot_LC - ydot_p`, `ΔE = E_LC - E_p`. The paper's `Δy` column
//!   needs the load-cell displacement integral, which `wip` does not compute; it is left out.
//! * The logs are read whole into memory (load-cell runs are minutes long) and must share one
//!   sample rate.
//! * A `c2` at an end of the search range is a bound, not a fit: exit 1 with the reason.
//!
//! From the returns: each file's first 120 s, as `wip analyze` fits them
//! (`wip_analyze::file::calibrate_file`); a file with too few returns, or a `c2` at an end of
//! the fitted grid, is reported as such (exit 1).

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{bail, Context, Result};
use wip_analyze::calibrate::{calibrate_c2, calibration_strikes, C2_SEARCH_KG_S};
use wip_analyze::config::AnalysisConfig;
use wip_analyze::record::{analyze_log, Class};

use wip_analyze::condition::{Conditioner, Log};
use wip_analyze::file::calibrate_file;
use wip_analyze::run::Stats;
use wip_analyze::selfcal::{MIN_RETURNS, PREFIX_S};

use super::options::ChannelArgs;
use super::options::{analysis_hammer, PAPER_C2_KG_S};
use super::progress::{Bar, Count};

/// Fit the hammer's viscous friction c2 (from the load cell, or from the hammer's returns after
/// its strikes) and print the fit.
#[derive(Debug, clap::Args)]
#[command(
    after_help = "Examples:\n  wip calibrate testdata/lc50k.mcap\n  wip calibrate lc/1a_*.csv --load LC --json\n  wip calibrate rock.csv --from returns"
)]
pub struct Args {
    /// Logs (CSV, MCAP, TDMS or LVM) with vent and hammer channels, and a load-cell channel for
    /// `--from load-cell`.
    #[arg(required = true)]
    files: Vec<PathBuf>,
    /// What c2 is fitted from: `load-cell` (the load cell's strike velocity against the pressure
    /// method's; needs a load cell and a fast log, 10 kHz or more), `returns` (the hammer's return
    /// after each strike against the drill model's, from each file's first 120 s; fits the hammer
    /// gauge's zero and gain too; no load cell needed), or `auto` (the load cell when every file
    /// has one and is sampled at 10 kHz or more, else the returns).
    #[arg(long, value_enum, default_value_t = Source::Auto)]
    from: Source,
    /// c2 used to pick the normal strikes (`load-cell`), or to start from (`returns`), kg/s.
    #[arg(long, default_value_t = PAPER_C2_KG_S, value_name = "KG_S")]
    c2: f64,
    #[command(flatten)]
    channels: ChannelArgs,
    /// Print JSON.
    #[arg(long)]
    json: bool,
}

/// What `wip calibrate` fits `c2` from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Source {
    Auto,
    LoadCell,
    Returns,
}

/// The slowest log whose load-cell strike times constrain `c2`, Hz: at 1 kHz the strike time is
/// known to a sample (1 ms), longer than the friction's effect on the impact (measured: the fit
/// runs to the end of its range on the committed 1 kHz rock log).
const LOAD_CELL_MIN_RATE_HZ: f64 = 10_000.0;

pub fn run(a: Args) -> Result<ExitCode> {
    let ch = a.channels.channels();
    let from = match a.from {
        Source::Auto => {
            let mut all = true;
            for f in &a.files {
                let c = Conditioner::open(f, &ch)?;
                all &= c.has_load_cell() && c.rate_hz() >= LOAD_CELL_MIN_RATE_HZ;
            }
            if all {
                Source::LoadCell
            } else {
                Source::Returns
            }
        }
        s => s,
    };
    if from == Source::Returns {
        return from_returns(&a, &ch);
    }
    from_load_cell(&a, &ch)
}

/// The self-calibration of each file, printed (exit 1 when a file gives no fit or a bound).
fn from_returns(a: &Args, ch: &wip_telemetry::Channels) -> Result<ExitCode> {
    let cfg = AnalysisConfig::calibrated_tracking();
    let hammer = analysis_hammer(a.c2)?;
    let mut code = ExitCode::SUCCESS;
    let mut rows = Vec::new();
    let bar = Bar::new(a.files.len() as u64, Count::Items("files"), false);
    for f in &a.files {
        let cal = calibrate_file(f, ch, &cfg, &hammer)?;
        bar.inc(1);
        let name = f.display().to_string();
        let Some(fit) = cal.fit else {
            bar.line(&format!(
                "wip calibrate: {name}: no fit: {} strikes in its first {PREFIX_S} s, and {MIN_RETURNS} returns of at least 0.3 s are needed (a longer log, or one with fewer strikes in quick succession)",
                cal.strikes_seen
            ));
            code = ExitCode::from(1);
            rows.push(
                serde_json::json!({"file": name, "fit": null, "strikes_seen": cal.strikes_seen}),
            );
            continue;
        };
        // What the fit says about the data (a bound, a misfit, a gain or zero that points to a
        // unit error), as `wip analyze` reports it.
        for note in wip_analyze::selfcal::diagnostics(&[(name.clone(), cal.clone())], 0, 0) {
            bar.line(&format!("wip calibrate: warning: {note}"));
        }
        if fit.c2_at_bound {
            code = ExitCode::from(1);
        }
        if !a.json {
            bar.suspend(|| println!(
                "{name}: c2 = {:.3} ± {:.3} kg/s{}, hammer gauge zero {:+.3} ± {:.3} psi, gain {:.4} ± {:.4}, from {} strike returns in the first {PREFIX_S} s ({} left out; residual {:.3} psi rms, the gauge's noise {:.3})",
                fit.c2_kg_s.value,
                fit.c2_kg_s.sd,
                if fit.c2_at_bound { " (a bound)" } else { "" },
                fit.hammer_zero_psi.value,
                fit.hammer_zero_psi.sd,
                fit.hammer_gain.value,
                fit.hammer_gain.sd,
                fit.returns,
                fit.rejected,
                fit.rms_residual_psi,
                fit.rms_noise_psi
            ));
        }
        let est =
            |e: wip_analyze::selfcal::Estimate| serde_json::json!({"value": e.value, "sd": e.sd});
        rows.push(serde_json::json!({
            "file": name,
            "fit": {
                "c2_kg_s": est(fit.c2_kg_s), "c2_at_bound": fit.c2_at_bound,
                "hammer_zero_psi": est(fit.hammer_zero_psi), "hammer_gain": est(fit.hammer_gain),
                "returns": fit.returns, "rejected": fit.rejected,
                "rms_residual_psi": fit.rms_residual_psi, "rms_noise_psi": fit.rms_noise_psi,
            },
            "strikes_seen": cal.strikes_seen,
        }));
    }
    if a.json {
        let v = serde_json::json!({"from": "returns", "files": rows});
        println!("{}", serde_json::to_string_pretty(&v)?);
    }
    Ok(code)
}

/// The load-cell calibration of the files together, with the `tab:ErrorStatistics` table.
fn from_load_cell(a: &Args, ch: &wip_telemetry::Channels) -> Result<ExitCode> {
    let cfg = AnalysisConfig::default();
    let select = analysis_hammer(a.c2)?;
    let mut logs = Vec::new();
    let mut strikes = Vec::new();
    let mut inverted = None;
    let bar = Bar::new(a.files.len() as u64, Count::Items("files"), false);
    for f in &a.files {
        bar.inc(1);
        let Log {
            dt_s: dt,
            pv_psig: pv,
            ph_psig: ph,
            f_lc_n: lc,
            report,
            ..
        } = Log::read(f, ch)?;
        inverted = inverted.or(report.inverted_load_n());
        let Some(lc) = lc else {
            bail!(
                "{}: no load-cell channel (`f_load_n`, or --load NAME)",
                f.display()
            );
        };
        if logs
            .first()
            .is_some_and(|(d, ..): &(f64, _, _, _)| *d != dt)
        {
            bail!(
                "{}: another sample rate than the first file; calibrate each rate on its own",
                f.display()
            );
        }
        strikes.extend(
            calibration_strikes(&pv, &ph, &lc, None, dt, &select, &cfg)
                .with_context(|| f.display().to_string())?,
        );
        logs.push((dt, pv, ph, lc));
    }
    bar.finish();
    let dt = logs[0].0;
    if strikes.is_empty() {
        // A cell wired the other way round reads the weight on bit as a negative force.
        let sign = inverted.map_or(String::new(), |f| {
            format!(
                " (the load cell averages {f:.1} N: the weight on bit presses it, a positive force, so its sign looks inverted; turn its polarity around, or multiply the column by -1)"
            )
        });
        bail!(
            "no normal strike seen by the load cell in these files: nothing to calibrate on{sign}"
        );
    }
    let fit = calibrate_c2(&select, &strikes, dt)?;
    if fit.at_bound {
        let (lo, hi) = C2_SEARCH_KG_S;
        eprintln!(
            "wip calibrate: c2 = {} kg/s is an end of the range searched ({lo}–{hi} kg/s): a bound, not a fit. The load cell's strike velocities at {:.0} Hz do not constrain c2 (a log of {} kHz or more does); `--from returns` fits c2 from the hammer's returns instead",
            fit.c2_kg_s,
            1.0 / dt,
            LOAD_CELL_MIN_RATE_HZ / 1e3
        );
        return Ok(ExitCode::from(1));
    }
    let fitted = analysis_hammer(fit.c2_kg_s)?;
    let (mut d_t, mut d_e) = (Vec::new(), Vec::new());
    for (dt, pv, ph, lc) in &logs {
        let (recs, _) = analyze_log(pv, ph, Some(lc), *dt, 0.0, &fitted, &cfg)?;
        for r in recs.iter().filter(|r| r.class == Class::Normal) {
            if let (Some(t_lc), Some(t_p), Some(e_lc), Some(e_p)) =
                (r.t_hlc_s, r.t_hp_s, r.e_lc_j, r.e_p_j)
            {
                d_t.push(t_lc - t_p);
                d_e.push(e_lc - e_p);
            }
        }
    }
    let arr = |s: Stats| [s.mean, s.min, s.max, s.std];
    let (st, se) = (arr(Stats::of(&d_t)), arr(Stats::of(&d_e)));
    let sv = [
        Some(fit.mean_dv_mps),
        Some(fit.std_dv_mps),
        Some(fit.min_dv_mps),
        Some(fit.max_dv_mps),
    ];
    if a.json {
        let col = |s: [Option<f64>; 4]| serde_json::json!({"mean": s[0], "std": s[3], "min": s[1], "max": s[2]});
        let v = serde_json::json!({
            "from": "load-cell", "c2_kg_s": fit.c2_kg_s, "n_fit": fit.n, "n_compared": d_t.len(),
            "files": a.files.iter().map(|f| f.display().to_string()).collect::<Vec<_>>(),
            "delta_t_h_s": col(st), "delta_e_j": col(se),
            "delta_ydot_mps": {"mean": sv[0], "std": sv[1], "min": sv[2], "max": sv[3]},
        });
        println!("{}", serde_json::to_string_pretty(&v)?);
        return Ok(ExitCode::SUCCESS);
    }
    println!(
        "c2 = {:.4} kg/s from {} normal strikes in {} file(s) (p_e = p_atm; the paper found 1.75)",
        fit.c2_kg_s,
        fit.n,
        a.files.len()
    );
    println!();
    println!(
        "Error statistics ({} strikes)   Δt_h [s]     Δẏ [m/s]     ΔE [J]",
        d_t.len()
    );
    let f = |x: Option<f64>| x.map_or("–".to_string(), |v| format!("{v:.5}"));
    // `arr` is (mean, min, max, std); the paper's rows are mean, std, min, max.
    for (name, k_stats, k_dv) in [("mean", 0, 0), ("std", 3, 1), ("min", 1, 2), ("max", 2, 3)] {
        println!(
            "{name:<30} {:>10} {:>12} {:>10}",
            f(st[k_stats]),
            f(sv[k_dv]),
            f(se[k_stats])
        );
    }
    Ok(ExitCode::SUCCESS)
}
