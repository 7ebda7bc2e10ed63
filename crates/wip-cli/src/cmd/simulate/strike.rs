//! One strike (the default mode): the valve opens at `p_o` and the hammer runs to the bit. Prints
//! the strike time, energy, speed and peak hammer pressure; `--out` writes the sampled trace and
//! `--plot` draws it.

use std::process::ExitCode;

use anyhow::{Context, Result};
use serde_json::json;
use wip_model::{simulate_strike, Drill, Preset, StrikeOptions, PA_PER_PSI};

use super::telemetry::DEFAULT_SEED;
use super::trace::{n_trace_channels, TraceArgs, TraceSink, DEFAULT_RATE_HZ};
use super::{header_comments, psig, DrillArgs, OutputArgs};

pub(super) fn run(drill: &DrillArgs, trace: &TraceArgs, out: &OutputArgs) -> Result<ExitCode> {
    let rate = trace.rate_hz(DEFAULT_RATE_HZ);
    let preset = drill.preset_or(Preset::Ideal);
    let params = drill.apply(preset.params())?;
    let p_atm = params.p_atm_pa;
    let model = Drill::new(params.clone())?;
    let opts = StrikeOptions {
        rtol: drill.rtol,
        sample_rate_hz: (out.out.is_some() || out.plot.is_some()).then_some(rate),
        ..Default::default()
    };
    let mut sink = TraceSink::new(
        out.out.as_ref(),
        &header_comments(preset, &params, rate, DEFAULT_SEED, "single strike"),
        p_atm,
        trace.wob_n,
        rate,
        None,
        n_trace_channels(trace.channels),
    )?;
    let mut kept = Vec::new();
    let r = simulate_strike(&model, &opts, &mut |s| {
        sink.push(s);
        if out.plot.is_some() {
            kept.push(*s);
        }
    })?;
    let rows = sink.finish()?;
    if let Some(dir) = &out.plot {
        std::fs::create_dir_all(dir)
            .with_context(|| format!("{}: cannot create", dir.display()))?;
        let fig = crate::plot::model::StrikeTraces {
            title: format!(
                "{}, p_o {:.1} psig",
                preset.name(),
                params.p_o_pa / PA_PER_PSI
            ),
            samples: kept,
            p_atm_pa: p_atm,
            wob_n: trace.wob_n,
            m_h_kg: params.m_h_kg,
            t_h_s: r.t_h_s,
        };
        let files = crate::plot::save(&fig, &dir.join("strike_traces"))?;
        if !out.json {
            eprintln!("wip simulate: figure -> {}", files[0].display());
        }
    }
    let po = params.p_o_pa / PA_PER_PSI;
    if out.json {
        let v = json!({
            "preset": preset.name(),
            "energy": params.energy,
            "po_psig": po,
            "t_h_s": r.t_h_s,
            "e_strike_j": r.e_strike_j,
            "v_strike_mps": r.v_strike_m_s,
            "p_h_peak_psig": psig(r.p_h_peak_pa, p_atm),
            "t_pkh_s": r.t_pkh_s,
            "rhs_evals": r.stats.rhs_evals,
            "steps": r.stats.accepted,
            "rejected_steps": r.stats.rejected,
        });
        println!("{}", serde_json::to_string_pretty(&v)?);
    } else {
        println!(
            "wip simulate: preset {}, p_o {po:.2} psig, energy closure {:?}",
            preset.name(),
            params.energy
        );
        match r.t_h_s {
            Some(t) => {
                println!("  strike time t_h       {:>10.4} ms", t * 1e3);
                println!("  strike energy E       {:>10.3} J", r.e_strike_j);
                println!("  strike speed          {:>10.3} m/s", r.v_strike_m_s);
            }
            None => println!("  no strike: the hammer did not reach the bit"),
        }
        println!(
            "  peak p_h              {:>10.2} psig at {:.3} ms",
            psig(r.p_h_peak_pa, p_atm),
            r.t_pkh_s * 1e3
        );
        println!("  rhs evaluations       {:>10}", r.stats.rhs_evals);
        if let Some(path) = &out.out {
            println!(
                "  trace: {rows} samples at {} Hz -> {}",
                rate,
                path.display()
            );
        }
    }
    Ok(ExitCode::SUCCESS)
}
