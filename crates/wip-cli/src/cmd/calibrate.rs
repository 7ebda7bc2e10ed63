//! `wip calibrate LOAD_CELL_LOGS...`: fit the hammer's viscous friction `c2` from load-cell runs
//! (paper `sec:LCExperimentsandModelComp`) and print the comparison statistics laid
//! out like `tab:ErrorStatistics`.
//!
//! * Calibration strikes: the normal strikes (classified with the paper's `c2 = 1.75`, or
//!   `--c2`) that the load cell also saw (`wip_analyze::calibrate::calibration_strikes`).
//! * Fit: the `c2 >= 0` that zeroes the mean of `ydot_LC(t_hLC) - ydot_p(t_hp)`, with
//!   `p_e = p_atm` (the paper's practice; see docs/fidelity.md on the exhaust back-pressure bias).
//! * Statistics at the fitted `c2`, over the strikes normal at that `c2` with a load-cell strike:
//!   `Δt_h = t_hLC - t_hp`, `Δẏ = ydot_LC - ydot_p`, `ΔE = E_LC - E_p`. The paper's `Δy` column
//!   needs the load-cell displacement integral, which `wip` does not compute; it is left out.
//! * The logs are read whole into memory (load-cell runs are minutes long) and must share one
//!   sample rate.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{bail, Context, Result};
use wip_analyze::calibrate::{calibrate_c2, calibration_strikes};
use wip_analyze::config::AnalysisConfig;
use wip_analyze::record::{analyze_log, Class};

use wip_analyze::condition::Log;
use wip_analyze::run::Stats;

use super::analyze::analysis_hammer;
use super::analyze::manifest::ChannelArgs;

/// Fit the hammer's viscous friction c2 from load-cell logs and print the error statistics.
#[derive(Debug, clap::Args)]
#[command(
    after_help = "Example:\n  wip calibrate testdata/lc50k.mcap\n  wip calibrate lc/1a_*.csv --load LC --json"
)]
pub struct Args {
    /// Load-cell logs (CSV, MCAP, TDMS or LVM) with vent, hammer and load-cell channels.
    #[arg(required = true)]
    files: Vec<PathBuf>,
    /// c2 used to pick the normal strikes, kg/s.
    #[arg(long, default_value_t = 1.75, value_name = "KG_S")]
    c2: f64,
    #[command(flatten)]
    channels: ChannelArgs,
    /// Print JSON.
    #[arg(long)]
    json: bool,
}

pub fn run(a: Args) -> Result<ExitCode> {
    let ch = a.channels.channels();
    let cfg = AnalysisConfig::default();
    let select = analysis_hammer(a.c2)?;
    let mut logs = Vec::new();
    let mut strikes = Vec::new();
    for f in &a.files {
        let Log {
            dt_s: dt,
            pv_psig: pv,
            ph_psig: ph,
            f_lc_n: lc,
            ..
        } = Log::read(f, &ch)?;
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
    let dt = logs[0].0;
    if strikes.is_empty() {
        bail!("no normal strike seen by the load cell in these files: nothing to calibrate on");
    }
    let fit = calibrate_c2(&select, &strikes, dt)?;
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
            "c2_kg_s": fit.c2_kg_s, "n_fit": fit.n, "n_compared": d_t.len(),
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
