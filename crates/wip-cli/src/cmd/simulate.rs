//! `wip simulate`: the model from the command line.
//!
//! Modes (one per call): a single strike (default), `--sweep` (grid, in parallel),
//! `--reproduce` (SPEC §2.4 table), `--strikes N` (multi-cycle telemetry with truth).
//!
//! Parameters are built in this order: `--preset`, then `--params FILE` (a partial TOML file whose
//! keys replace the preset's), then `--energy`, `--po`, and every `--set NAME=VALUE` in order.
//!
//! Per-cycle scatter for `--strikes` (`--po-scatter-psi`, `--t-close-scatter-ms`) is Gaussian,
//! drawn from a SplitMix64 generator seeded by `--seed` (Box–Muller), so a seed reproduces a run
//! exactly on any machine. Scatter is truncated at ±3 sigma and at physical bounds
//! (opening pressure >= 1 psig, `t_close` >= 1 ms).

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{bail, Context, Result};
use clap::ValueEnum;
use rayon::prelude::*;
use serde_json::json;
use wip_model::reproduce::{power_law_fit, reproduce};
use wip_model::rng::Rng;
use wip_model::sensors::{Instruments, SensorConfig};
use wip_model::{
    simulate_cycles, simulate_strike, CycleConfig, CycleInputs, Drill, EnergyClosure, Params,
    Preset, Sample, StrikeOptions, StrikeTruth, PA_PER_PSI,
};

use crate::out::table::{Cell, Format as TableFormat, Kind, TableWriter};
use wip_telemetry::{block_len, Block, Channel, Header, Sink as TelemetrySink};

/// Synthetic-telemetry looks (`--strikes`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Scenario {
    /// Load-cell characterisation (tab:experimental_results_mean, 1a): calibrated drill,
    /// p_o scatter 3.9 psi, t_close scatter 3.4 ms, no abnormal strikes, 50 kHz, lab sensors.
    Lc,
    /// Rock tests (tab:rockExperiment_results_mean): p_o scatter 8 psi, t_close scatter 4.4 ms,
    /// 30 % abnormal strikes, 1 kHz, lab sensors.
    Rock,
}

/// Which channels telemetry files carry.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Channels {
    /// Every column, model-only ones included.
    All,
    /// Only the SPEC §3.1 channels t_s, p_vent_psig, p_hammer_psig, f_load_n (what a rig logs).
    Spec,
}

/// Which signals `--strikes` writes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Sensors {
    /// The model's exact signals.
    Ideal,
    /// Through the instrument models (noise, quantisation, a 1 kHz vent gauge).
    Lab,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum EnergyArg {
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

/// Run the drill model.
///
/// Examples:
///   wip simulate --po 100
///   wip simulate --preset calibrated-1b --json
///   wip simulate --sweep p_o_psig=30:100:5 --json
///   wip simulate --reproduce
///   wip simulate --preset calibrated --strikes 20 --rate 50000 --truth truth.csv --out run.csv
#[derive(Debug, clap::Args)]
#[command(verbatim_doc_comment)]
pub struct Args {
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
    /// Hammer-chamber energy closure.
    #[arg(long, value_enum)]
    energy: Option<EnergyArg>,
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
    /// Sweep a parameter, NAME=START:STOP:STEP (inclusive). Repeat for a grid.
    #[arg(long, value_name = "NAME=START:STOP:STEP")]
    sweep: Vec<String>,
    /// Print the paper-reproduction table (SPEC §2.4); exits 1 if a row misses its tolerance.
    #[arg(long)]
    reproduce: bool,
    /// Run N cycles and write telemetry (--out) and per-strike truth (--truth).
    #[arg(long, value_name = "N")]
    strikes: Option<usize>,
    /// Sample rate of written traces and telemetry, Hz [default: 50000; 1000 with --scenario rock].
    #[arg(long, value_name = "HZ")]
    rate: Option<f64>,
    /// Seed of the per-cycle scatter.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Per-strike truth table for --strikes (.csv or .parquet).
    #[arg(long, value_name = "FILE")]
    truth: Option<PathBuf>,
    /// Weight on bit for the load-cell channel f_load_n = WOB - F_h, N.
    #[arg(long, default_value_t = 37.0, value_name = "N")]
    wob_n: f64,
    /// Standard deviation of the per-cycle opening pressure, psi [default: 0, or the scenario's].
    #[arg(long, value_name = "PSI")]
    po_scatter_psi: Option<f64>,
    /// Standard deviation of the per-cycle valve close time, ms [default: 0, or the scenario's].
    #[arg(long, value_name = "MS")]
    t_close_scatter_ms: Option<f64>,
    /// Telemetry look for --strikes: sets the drill, scatter, abnormal share, rate and sensors
    /// (explicit flags still win). The drill is calibrated-1a with mdot_in = 3e-4 kg/s, which gives
    /// 1.6 strikes/s and a hammer return to y0 = 17 mm like the testbed (see README).
    #[arg(long, value_enum)]
    scenario: Option<Scenario>,
    /// Sensor models for --strikes telemetry [default: ideal; lab with --scenario].
    #[arg(long, value_enum)]
    sensors: Option<Sensors>,
    /// Channels of .csv/.mcap telemetry: all (default), or spec (what a rig logs).
    #[arg(long, value_enum, default_value = "all")]
    channels: Channels,
    /// Share of cycles with a degraded (slow, partial) valve opening, 0..1 [default: 0; rock 0.3].
    #[arg(long, value_name = "F")]
    abnormal: Option<f64>,
    /// Worker threads for --sweep (default: all cores).
    #[arg(long)]
    threads: Option<usize>,
    /// Integrator relative tolerance.
    #[arg(long, default_value_t = wip_model::DEFAULT_RTOL)]
    rtol: f64,
}

fn parse_preset(s: &str) -> Result<Preset, String> {
    s.parse()
}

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

/// Drill inflow of the telemetry scenarios (README: strike rate and hammer return).
const SCENARIO_MDOT_IN_KG_S: f64 = 3e-4;

fn preset(a: &Args) -> Preset {
    a.preset.unwrap_or(if a.scenario.is_some() {
        Preset::Calibrated(wip_model::LcCase::A1)
    } else {
        Preset::Ideal
    })
}

fn rate_hz(a: &Args) -> f64 {
    a.rate.unwrap_or(if a.scenario == Some(Scenario::Rock) {
        1000.0
    } else {
        50_000.0
    })
}

fn build_params(a: &Args) -> Result<Params> {
    let mut p = preset(a).params();
    if a.scenario.is_some() {
        p.mdot_in_kg_s = SCENARIO_MDOT_IN_KG_S;
    }
    if let Some(path) = &a.params {
        let text = std::fs::read_to_string(path)
            .with_context(|| format!("{}: cannot read", path.display()))?;
        p.overlay_toml(&text)
            .with_context(|| format!("{}", path.display()))?;
    }
    if let Some(e) = a.energy {
        p.energy = e.into();
    }
    if let Some(po) = a.po {
        p.set("p_o_psig", &po.to_string()).context("--po")?;
    }
    for kv in &a.set {
        let (k, v) = kv
            .split_once('=')
            .with_context(|| format!("--set {kv}: expected NAME=VALUE"))?;
        p.set(param_name(k.trim()), v)
            .with_context(|| format!("--set {kv}"))?;
    }
    Ok(p)
}

pub fn run(a: Args) -> Result<ExitCode> {
    let modes = [a.reproduce, !a.sweep.is_empty(), a.strikes.is_some()]
        .iter()
        .filter(|m| **m)
        .count();
    if modes > 1 {
        bail!("--reproduce, --sweep and --strikes are separate modes; give one");
    }
    let rate = rate_hz(&a);
    if !(rate.is_finite() && rate > 0.0) {
        bail!("--rate {rate}: must be a positive number of Hz");
    }
    let telemetry_only = a.scenario.is_some()
        || a.sensors.is_some()
        || a.abnormal.is_some()
        || a.po_scatter_psi.is_some()
        || a.t_close_scatter_ms.is_some();
    if a.strikes.is_none() && telemetry_only {
        bail!("--scenario, --sensors, --abnormal and the scatter options go with --strikes");
    }
    if !(a.rtol > 0.0 && a.rtol < 1e-2) {
        bail!("--rtol {}: must be in (0, 1e-2)", a.rtol);
    }
    if a.reproduce {
        return run_reproduce(&a);
    }
    let params = build_params(&a)?;
    if !a.sweep.is_empty() {
        return run_sweep(&a, params);
    }
    if let Some(n) = a.strikes {
        return run_cycles(&a, params, n);
    }
    run_single(&a, params)
}

const TRACE_SCHEMA: [(&str, Kind); 9] = [
    ("t_s", Kind::F64),
    ("p_vent_psig", Kind::F64),
    ("p_hammer_psig", Kind::F64),
    ("f_load_n", Kind::F64),
    ("y_m", Kind::F64),
    ("ydot_mps", Kind::F64),
    ("p_exhaust_psig", Kind::F64),
    ("t_h_k", Kind::F64),
    ("a_v1_m2", Kind::F64),
];

fn trace_row(s: &Sample, p_atm: f64, wob_n: f64) -> [Cell; 9] {
    [
        Cell::F(s.t_s),
        Cell::F(psig(s.p_v_pa, p_atm)),
        Cell::F(psig(s.p_h_pa, p_atm)),
        Cell::F(wob_n - s.f_h_n),
        Cell::F(s.y_m),
        Cell::F(s.ydot_m_s),
        Cell::F(psig(s.p_e_pa, p_atm)),
        Cell::F(s.t_h_k),
        Cell::F(s.a_v1_m2),
    ]
}

fn header_comments(a: &Args, p: &Params, what: &str) -> Vec<String> {
    vec![
        format!("wip {} simulate: {what}", env!("CARGO_PKG_VERSION")),
        format!(
            "preset {}, energy {:?}, p_o {:.3} psig, mdot_in {:e} kg/s, rate {} Hz, seed {}",
            preset(a).name(),
            p.energy,
            p.p_o_pa / PA_PER_PSI,
            p.mdot_in_kg_s,
            rate_hz(a),
            a.seed
        ),
        "units: time s, pressure psig (gauge on p_atm), force N, position m, speed m/s, temperature K, area m^2".to_string(),
        "f_load_n = WOB - F_h (eq:FLCdef with the weight-on-bit tare); model-only columns: y_m ydot_mps p_exhaust_psig t_h_k a_v1_m2".to_string(),
    ]
}

/// Writes samples into a table (.parquet) or a telemetry file (.csv, .mcap), keeping the first
/// error (the model's sink cannot fail).
struct TraceSink {
    out: TraceOut,
    err: Option<anyhow::Error>,
    p_atm: f64,
    wob_n: f64,
    rows: u64,
    instruments: Option<Instruments>,
}

enum TraceOut {
    None,
    Table(TableWriter),
    Telemetry {
        sink: TelemetrySink,
        block: Block,
        period_ns: i64,
        next_n: i64,
        len: usize,
    },
}

/// How many trace columns after `t_s` a telemetry file carries.
fn n_trace_channels(c: Channels) -> usize {
    match c {
        Channels::All => TRACE_UNITS.len(),
        Channels::Spec => 3,
    }
}

/// Units of the trace columns after `t_s`.
const TRACE_UNITS: [&str; 8] = ["psig", "psig", "N", "m", "m/s", "psig", "K", "m^2"];
const TRACE_SENSORS: [&str; 8] = [
    "model vent chamber pressure",
    "model hammer chamber pressure",
    "model load cell, WOB - F_h",
    "model hammer position",
    "model hammer velocity",
    "model exhaust chamber pressure",
    "model hammer chamber temperature",
    "model valve-1 open area",
];

impl TraceSink {
    fn new(
        path: Option<&PathBuf>,
        comments: &[String],
        p_atm: f64,
        wob_n: f64,
        rate_hz: f64,
        instruments: Option<Instruments>,
        n_channels: usize,
    ) -> Result<Self> {
        let out = match path {
            None => TraceOut::None,
            Some(p) if TableFormat::of(p).ok() == Some(TableFormat::Parquet) => {
                TraceOut::Table(TableWriter::create(p, &TRACE_SCHEMA, comments, &[])?)
            }
            Some(p) => {
                if wip_telemetry::Format::for_output(p).is_err() {
                    bail!(
                        "{}: unknown output format (use .csv, .mcap or .parquet)",
                        p.display()
                    );
                }
                let period = 1e9 / rate_hz;
                if (period - period.round()).abs() > 1e-6 {
                    bail!("--rate {rate_hz}: telemetry needs a sample period of whole nanoseconds");
                }
                let period_ns = period.round() as i64;
                let channels = TRACE_SCHEMA[1..]
                    .iter()
                    .take(n_channels)
                    .zip(TRACE_UNITS.iter().zip(TRACE_SENSORS))
                    .map(|((name, _), (unit, sensor))| {
                        let mut c = Channel::from_column(name);
                        c.unit = unit.to_string();
                        c.sensor = sensor.to_string();
                        c
                    })
                    .collect();
                let header = Header {
                    channels,
                    period_ns: period_ns as u64,
                    comments: comments.to_vec(),
                };
                let len = block_len(period_ns as u64);
                TraceOut::Telemetry {
                    sink: TelemetrySink::create(p, &header)?,
                    block: Block {
                        t0_ns: 0,
                        values: (0..n_channels).map(|_| Vec::with_capacity(len)).collect(),
                    },
                    period_ns,
                    next_n: 0,
                    len,
                }
            }
        };
        Ok(Self {
            out,
            err: None,
            p_atm,
            wob_n,
            rows: 0,
            instruments,
        })
    }

    fn push(&mut self, s: &Sample) {
        if self.err.is_some() {
            return;
        }
        let mut row = trace_row(s, self.p_atm, self.wob_n);
        if let (Some(ins), [_, Cell::F(pv), Cell::F(ph), Cell::F(fl), ..]) =
            (self.instruments.as_mut(), &mut row)
        {
            let r = ins.read(s.t_s, *pv, *ph, *fl);
            (*pv, *ph, *fl) = (r.p_vent_psig, r.p_hammer_psig, r.f_load_n);
        }
        let res = match &mut self.out {
            TraceOut::None => Ok(()),
            TraceOut::Table(t) => t.write_row(&row),
            TraceOut::Telemetry {
                sink,
                block,
                period_ns,
                next_n,
                len,
            } => {
                if block.len() == 0 {
                    block.t0_ns = *next_n * *period_ns;
                }
                for (v, c) in block.values.iter_mut().zip(&row[1..]) {
                    if let Cell::F(x) = c {
                        v.push(*x);
                    }
                }
                *next_n += 1;
                if block.len() == *len {
                    let r = sink.write_block(block).map_err(anyhow::Error::from);
                    block.values.iter_mut().for_each(Vec::clear);
                    r
                } else {
                    Ok(())
                }
            }
        };
        self.rows += 1;
        if let Err(e) = res {
            self.err = Some(e);
        }
    }

    fn finish(self) -> Result<u64> {
        if let Some(e) = self.err {
            return Err(e);
        }
        match self.out {
            TraceOut::None => {}
            TraceOut::Table(t) => t.finish()?,
            TraceOut::Telemetry {
                mut sink, block, ..
            } => {
                if block.len() > 0 {
                    sink.write_block(&block)?;
                }
                sink.finish()?;
            }
        }
        Ok(self.rows)
    }
}

fn run_single(a: &Args, params: Params) -> Result<ExitCode> {
    let p_atm = params.p_atm_pa;
    let drill = Drill::new(params.clone())?;
    let opts = StrikeOptions {
        rtol: a.rtol,
        sample_rate_hz: (a.out.is_some() || a.plot.is_some()).then(|| rate_hz(a)),
        ..Default::default()
    };
    let mut sink = TraceSink::new(
        a.out.as_ref(),
        &header_comments(a, &params, "single strike"),
        p_atm,
        a.wob_n,
        rate_hz(a),
        None,
        n_trace_channels(a.channels),
    )?;
    let mut kept = Vec::new();
    let r = simulate_strike(&drill, &opts, &mut |s| {
        sink.push(s);
        if a.plot.is_some() {
            kept.push(*s);
        }
    })?;
    let rows = sink.finish()?;
    if let Some(dir) = &a.plot {
        std::fs::create_dir_all(dir)
            .with_context(|| format!("{}: cannot create", dir.display()))?;
        let fig = crate::plot::model::StrikeTraces {
            title: format!(
                "{}, p_o {:.1} psig",
                preset(a).name(),
                params.p_o_pa / PA_PER_PSI
            ),
            samples: kept,
            p_atm_pa: p_atm,
            wob_n: a.wob_n,
            m_h_kg: params.m_h_kg,
            t_h_s: r.t_h_s,
        };
        let files = crate::plot::save(&fig, &dir.join("strike_traces"))?;
        if !a.json {
            eprintln!("wip simulate: figure -> {}", files[0].display());
        }
    }
    let po = params.p_o_pa / PA_PER_PSI;
    if a.json {
        let v = json!({
            "preset": preset(a).name(),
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
            preset(a).name(),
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
        if let Some(out) = &a.out {
            println!(
                "  trace: {rows} samples at {} Hz -> {}",
                rate_hz(a),
                out.display()
            );
        }
    }
    Ok(ExitCode::SUCCESS)
}

fn run_reproduce(a: &Args) -> Result<ExitCode> {
    let energy = a.energy.map(EnergyClosure::from);
    let rows = reproduce(energy)?;
    let all = rows.iter().all(|r| r.within);
    if a.json {
        let v: Vec<_> = rows
            .iter()
            .map(|r| json!({"case": r.case, "quantity": r.quantity, "po_psig": r.po_psig, "paper": r.paper, "ours": r.ours, "tolerance_pct": r.tolerance_pct, "within": r.within}))
            .collect();
        println!("{}", serde_json::to_string_pretty(&v)?);
    } else {
        println!("Reproduction of the paper's model results (SPEC §2.4), parameters as tabulated, energy closure {:?}", energy.unwrap_or(EnergyClosure::Paper));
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

/// `NAME=START:STOP:STEP` -> (name, values).
fn parse_sweep(s: &str) -> Result<(String, Vec<f64>)> {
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
    if !(step.is_finite() && step != 0.0 && start.is_finite() && stop.is_finite())
        || (stop - start) / step < 0.0
    {
        bail!("--sweep {s}: STEP must be non-zero and lead from START to STOP");
    }
    let n = ((stop - start) / step + 1e-9).floor() as usize + 1;
    if n > 100_000 {
        bail!("--sweep {s}: {n} points is too many (at most 100000)");
    }
    Ok((
        name.trim().to_string(),
        (0..n).map(|i| start + step * i as f64).collect(),
    ))
}

fn run_sweep(a: &Args, base: Params) -> Result<ExitCode> {
    let axes: Vec<(String, Vec<f64>)> = a
        .sweep
        .iter()
        .map(|s| parse_sweep(s))
        .collect::<Result<_>>()?;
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
                p.set(param_name(name), &v.to_string())
                    .with_context(|| format!("--sweep {name}={v}"))?;
            }
            Ok(p)
        })
        .collect::<Result<_>>()?;
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(a.threads.unwrap_or(0))
        .build()
        .context("thread pool")?;
    let opts = StrikeOptions {
        rtol: a.rtol,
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
    if let Some(dir) = &a.plot {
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
        if !a.json {
            eprintln!("wip simulate: figure -> {}", files[0].display());
        }
    }
    if let Some(out) = &a.out {
        let mut schema: Vec<(&str, Kind)> = names.iter().map(|n| (*n, Kind::F64)).collect();
        schema.extend([
            ("t_h_s", Kind::OptF64),
            ("e_strike_j", Kind::F64),
            ("v_strike_mps", Kind::F64),
            ("p_h_peak_psig", Kind::F64),
            ("rhs_evals", Kind::I64),
        ]);
        let mut t = TableWriter::create(
            out,
            &schema,
            &header_comments(a, &base, &format!("sweep {}", a.sweep.join(" "))),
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
    if a.json {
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
            preset(a).name(),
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

fn run_cycles(a: &Args, params: Params, n: usize) -> Result<ExitCode> {
    let Some(truth_path) = &a.truth else {
        bail!("--strikes needs --truth FILE for the per-strike truth table")
    };
    if n == 0 {
        bail!("--strikes 0: nothing to simulate");
    }
    let (po_default, tc_default, abn_default) = match a.scenario {
        Some(Scenario::Lc) => (3.9, 3.4, 0.0),
        Some(Scenario::Rock) => (8.0, 4.4, 0.3),
        None => (0.0, 0.0, 0.0),
    };
    let po_scatter = a.po_scatter_psi.unwrap_or(po_default);
    let tc_scatter = a.t_close_scatter_ms.unwrap_or(tc_default);
    let abnormal = a.abnormal.unwrap_or(abn_default);
    if !(po_scatter.is_finite() && po_scatter >= 0.0 && tc_scatter.is_finite() && tc_scatter >= 0.0)
    {
        bail!("scatter must be finite and >= 0");
    }
    if !(0.0..=1.0).contains(&abnormal) {
        bail!("--abnormal {abnormal}: a share between 0 and 1");
    }
    let sensors = a.sensors.unwrap_or(if a.scenario.is_some() {
        Sensors::Lab
    } else {
        Sensors::Ideal
    });
    let rate = rate_hz(a);
    let p_atm = params.p_atm_pa;
    let drill = Drill::new(params.clone())?;
    let nominal = CycleInputs::nominal(&drill);
    let mut rng = Rng::new(a.seed);
    let (po_sd, tc_sd) = (po_scatter * PA_PER_PSI, tc_scatter * 1e-3);
    // Abnormal cycles (paper sec:RockExperiments: partial, slow openings from a shifted control
    // magnet): open area 15-45 % of the bore, opening stretched to 95 % of the open time, and
    // the valve held open 1-1.5x longer.
    let mut inputs = move |_k: usize| {
        let dp = po_sd * rng.normal3();
        let dt = tc_sd * rng.normal3();
        let mut c = CycleInputs {
            p_open_pa: (nominal.p_open_pa + dp).max(PA_PER_PSI),
            t_close_s: (nominal.t_close_s + dt).max(1e-3),
            ..nominal
        };
        if rng.uniform() <= abnormal {
            c.area_scale = 0.15 + 0.30 * rng.uniform();
            c.t_open_frac = 0.95;
            c.t_close_s *= 1.0 + 0.5 * rng.uniform();
            c.abnormal = true;
        }
        c
    };
    let cfg = CycleConfig {
        n_cycles: n,
        rtol: a.rtol,
        sample_rate_hz: a.out.as_ref().map(|_| rate),
        ..Default::default()
    };
    let mut comments = header_comments(a, &params, &format!("{n} cycles"));
    comments.push(format!(
        "scenario {:?}, sensors {sensors:?}; per-cycle scatter: p_o sd {po_scatter} psi, t_close sd {tc_scatter} ms (truncated at 3 sd); abnormal share {abnormal}",
        a.scenario
    ));
    let instruments = match sensors {
        Sensors::Ideal => None,
        Sensors::Lab => {
            let c = SensorConfig::default();
            comments.push(format!(
                "lab sensors: p_h {} psi rms, {} psi steps; p_v gauge {} Hz bandwidth, {} Hz updates, {} psi rms, {} psi steps; load cell {} N rms, {} N steps",
                c.hammer_noise_psi, c.hammer_step_psi, c.vent_bandwidth_hz, c.vent_update_hz, c.vent_noise_psi, c.vent_step_psi, c.load_noise_n, c.load_step_n
            ));
            Some(Instruments::new(c, rate, a.seed))
        }
    };
    let mut sink = TraceSink::new(
        a.out.as_ref(),
        &comments,
        p_atm,
        a.wob_n,
        rate,
        instruments,
        n_trace_channels(a.channels),
    )?;
    let started = std::time::Instant::now();
    let run = simulate_cycles(&drill, &cfg, &mut inputs, &mut |s| sink.push(s))?;
    let wall = started.elapsed().as_secs_f64();
    let rows = sink.finish()?;
    let mut truth = TableWriter::create(truth_path, &TRUTH_SCHEMA, &comments, &[])?;
    for s in &run.strikes {
        truth.write_row(&truth_row(s))?;
    }
    truth.finish()?;
    let struck: Vec<&StrikeTruth> = run.strikes.iter().filter(|s| s.t_h_s.is_some()).collect();
    let mean_e = struck.iter().map(|s| s.e_strike_j).sum::<f64>() / struck.len().max(1) as f64;
    if a.json {
        let v = json!({
            "preset": preset(a).name(), "cycles": n, "strikes": struck.len(), "t_end_s": run.t_end_s,
            "mean_e_strike_j": mean_e, "rhs_evals": run.stats.rhs_evals, "samples": rows, "wall_s": wall,
        });
        println!("{}", serde_json::to_string_pretty(&v)?);
    } else {
        println!("wip simulate: preset {}, {n} cycles in {:.3} simulated s ({:.1} simulated s per wall s)", preset(a).name(), run.t_end_s, run.t_end_s / wall.max(1e-9));
        println!(
            "  strikes {} (mean E {:.3} J, mean strike rate {:.2} Hz), abnormal {}",
            struck.len(),
            mean_e,
            n as f64 / run.t_end_s,
            run.strikes.iter().filter(|s| s.abnormal).count()
        );
        println!("  truth -> {}", truth_path.display());
        if let Some(out) = &a.out {
            println!(
                "  telemetry: {rows} samples at {} Hz -> {}",
                rate,
                out.display()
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
        let (n, v) = parse_sweep("p_o_psig=30:100:5").unwrap();
        assert_eq!(n, "p_o_psig");
        assert_eq!(v.len(), 15);
        assert_eq!((v[0], v[14]), (30.0, 100.0));
        assert_eq!(
            parse_sweep("x=1:0.5:-0.25").unwrap().1,
            vec![1.0, 0.75, 0.5]
        );
        for bad in ["x=1:2", "x1:2:3", "x=1:2:0", "x=1:2:-1", "x=a:2:1"] {
            assert!(parse_sweep(bad).is_err(), "{bad}");
        }
    }
}
