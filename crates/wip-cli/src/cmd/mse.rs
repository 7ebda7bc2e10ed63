//! `wip mse`: the mechanical specific energy calculator (`eq:MSE`), and the penetration per
//! impact and rate of penetration it implies for a strike energy and strike rate.

use std::process::ExitCode;

use anyhow::Result;
use wip_analyze::totals::{mse_mj_m3, penetration_per_impact_m, rop_m_per_h};

use wip_telemetry::units::parse_length_m;

/// Mechanical specific energy of a drilled hole: E / (pi/4 OD^2 H_d), in MJ/m^3.
///
/// Example (paper run 3a, L_max bound):
///   wip mse --energy-j 13700 --depth 38mm --bit-od 1.41in
///   wip mse --energy-j 13700 --depth 38mm --bit-od 1.41in --strike-j 26.2 --strike-rate-hz 0.5
#[derive(Debug, clap::Args)]
#[command(verbatim_doc_comment)]
pub struct Args {
    /// Total energy delivered to the rock, J.
    #[arg(long, value_name = "J")]
    energy_j: f64,
    /// Drilled depth H_d, with its unit (58.3mm, 2.3in, 0.0583m).
    #[arg(long, value_parser = parse_length_m, value_name = "LENGTH")]
    depth: f64,
    /// Bit outer diameter, with its unit (1.41in, 35.8mm).
    #[arg(long, value_parser = parse_length_m, value_name = "LENGTH")]
    bit_od: f64,
    /// Also predict the penetration per impact of strikes of this energy, J.
    #[arg(long, value_name = "J")]
    strike_j: Option<f64>,
    /// With --strike-j: the strike rate for the rate of penetration, Hz.
    #[arg(long, value_name = "HZ")]
    strike_rate_hz: Option<f64>,
    /// Print JSON.
    #[arg(long)]
    json: bool,
}

pub fn run(a: Args) -> Result<ExitCode> {
    let mse = mse_mj_m3(a.energy_j, a.depth, a.bit_od)?;
    let per_impact = a
        .strike_j
        .map(|e| penetration_per_impact_m(e, mse, a.bit_od))
        .transpose()?;
    let rop = match (a.strike_j, a.strike_rate_hz) {
        (Some(e), Some(f)) => Some(rop_m_per_h(e, mse, a.bit_od, f)?),
        _ => None,
    };
    if a.json {
        let v = serde_json::json!({"mse_mj_m3": mse, "penetration_per_impact_m": per_impact, "rop_m_per_h": rop});
        println!("{v}");
    } else {
        println!(
            "MSE {mse:.1} MJ/m^3  ({} J into {:.4} m of a {:.4} m hole)",
            a.energy_j, a.depth, a.bit_od
        );
        if let Some(p) = per_impact {
            println!("penetration per impact {:.3} mm", p * 1e3);
        }
        if let Some(r) = rop {
            println!("rate of penetration {:.1} cm/h", r * 100.0);
        }
    }
    Ok(ExitCode::SUCCESS)
}
