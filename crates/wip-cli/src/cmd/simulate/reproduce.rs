//! `--reproduce`: the paper's model results as a table of targets (`wip_model::reproduce`): the
//! ideal strike times and energies with their power-law exponents (`sec:idealModelResults`), the
//! calibrated load-cell cases (`tab:experimental_results_mean`) and the Mars cases, each against
//! its tolerance. The parameters are the tabulated ones; only `--energy` changes the model.

use std::process::ExitCode;

use anyhow::Result;
use serde_json::json;
use wip_model::reproduce::reproduce;
use wip_model::EnergyClosure;

use super::EnergyArg;

/// The reproduction mode's flag. clap refuses it with any drill-parameter, trace or file flag:
/// the table runs the tabulated parameters and writes nothing but its report.
#[derive(Debug, clap::Args)]
#[command(next_help_heading = "Paper reproduction (--reproduce)")]
pub(super) struct ReproduceArgs {
    /// Print the table of the paper's model results against their tolerances (ideal, calibrated
    /// and Mars cases, parameters as tabulated); exits 1 if a row misses its tolerance.
    #[arg(long, conflicts_with_all = [
        "po", "preset", "params", "set", "rtol", "out", "plot", "rate", "wob_n", "channels",
    ])]
    pub(super) reproduce: bool,
}

pub(super) fn run(energy: Option<EnergyArg>, json: bool) -> Result<ExitCode> {
    let energy = energy.map(EnergyClosure::from);
    let rows = reproduce(energy)?;
    let all = rows.iter().all(|r| r.within);
    if json {
        let v: Vec<_> = rows
            .iter()
            .map(|r| json!({"case": r.case, "quantity": r.quantity, "po_psig": r.po_psig, "paper": r.paper, "ours": r.ours, "tolerance_pct": r.tolerance_pct, "within": r.within}))
            .collect();
        println!("{}", serde_json::to_string_pretty(&v)?);
    } else {
        println!("Reproduction of the paper's model results, parameters as tabulated, energy closure {:?}", energy.unwrap_or(EnergyClosure::Paper));
        println!(
            "{:<26} {:<13} {:>8} {:>10} {:>10} {:>8} {:>7}  ",
            "case", "quantity", "p_o psig", "paper", "ours", "diff", "tol"
        );
        for r in &rows {
            let (paper, ours) = match r.quantity {
                "t_h_s" => (
                    format!("{:.2} ms", r.paper * 1e3),
                    format!("{:.2} ms", r.ours * 1e3),
                ),
                "e_strike_j" => (format!("{:.2} J", r.paper), format!("{:.2} J", r.ours)),
                _ => (format!("{:.3}", r.paper), format!("{:.3}", r.ours)),
            };
            let diff = if r.quantity.ends_with("exponent") {
                format!("{:+.3}", r.ours - r.paper)
            } else {
                format!("{:+.1} %", 100.0 * (r.ours - r.paper) / r.paper)
            };
            let tol = if r.quantity.ends_with("exponent") {
                format!("±{:.2}", r.tolerance_pct * r.paper.abs() / 100.0)
            } else {
                format!("±{:.0} %", r.tolerance_pct)
            };
            let po = r
                .po_psig
                .map_or("30..100".to_string(), |p| format!("{p:.2}"));
            println!(
                "{:<26} {:<13} {:>8} {:>10} {:>10} {:>8} {:>7}  {}",
                r.case,
                r.quantity,
                po,
                paper,
                ours,
                diff,
                tol,
                if r.within { "ok" } else { "MISS" }
            );
        }
        println!(
            "{} of {} rows within tolerance",
            rows.iter().filter(|r| r.within).count(),
            rows.len()
        );
    }
    Ok(if all {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(1)
    })
}
