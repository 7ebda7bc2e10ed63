//! `wip convert IN OUT`: telemetry from CSV, MCAP, TDMS or LVM to CSV or MCAP (`wip.telemetry`).
//!
//! Values are copied in their file unit, so a round trip is bit-exact; times sit on the integer
//! nanosecond grid of the sample period. Channel units, sensors and free-text comments carry
//! over. A damaged input (a CSV row that does not parse, an MCAP cut short or with a bad CRC)
//! still gives the complete prefix before the damage: it is written, the error is reported with
//! its location, and the command exits 1.
//!
//! Rows of a CSV or LVM file are placed on the sample grid: one within `GRID_TOLERANCE` of a
//! period of its place moves by at most that (the largest move is said); beyond it the reader
//! restarts the grid at the row, which a CSV output keeps (with a warning saying how far) and
//! an MCAP output, one grid per file, cannot: the conversion is refused there.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Result;

use super::options::ChannelArgs;
use super::progress::{Bar, Count};

use wip_telemetry::units::si_factor;
use wip_telemetry::{
    open as open_telemetry, Channels, Format, Header, Role, Sink, TimeRange, GRID_TOLERANCE,
};

/// One line per drill channel under the mapping `channels`: which column carries it and whether
/// its unit (the mapping's, else the file's) converts to SI. The load cell is optional.
pub fn analysability(h: &Header, channels: &Channels) -> Vec<String> {
    Role::ALL
        .iter()
        .map(|&role| {
            let m = channels.get(role);
            (
                role,
                m,
                h.role_index(role, m.and_then(|m| m.name.as_deref())),
            )
        })
        .map(|(role, m, found)| match found {
            Ok(i) => {
                let c = &h.channels[i];
                let unit = m.and_then(|m| m.unit.as_deref()).unwrap_or(&c.unit);
                match si_factor(unit) {
                    Ok(_) => format!("{}: `{}` [{unit}]", role.label(), c.name),
                    Err(e) => format!("{}: `{}`: {e}", role.label(), c.name),
                }
            }
            Err(e) if role == Role::Load => format!("{} (optional): {e}", role.label()),
            Err(e) => e.to_string(),
        })
        .collect()
}

/// Convert telemetry (CSV, MCAP, TDMS or LVM) to CSV or MCAP.
///
/// Examples:
///   wip convert run.csv run.mcap
///   wip convert run.mcap back.csv --from 10 --to 70
///   wip convert run.csv run-json.mcap --encoding json
#[derive(Debug, clap::Args)]
#[command(verbatim_doc_comment)]
pub struct Args {
    /// Input file (CSV, MCAP, TDMS or LVM, recognised by content).
    input: PathBuf,
    /// A drill channel's unit where the input does not give it (`--vent "Untitled:psig"`):
    /// written into the output's channel metadata. The name must be the input's.
    #[command(flatten)]
    channels: ChannelArgs,
    /// Output file; the format follows the extension (.csv or .mcap).
    output: PathBuf,
    /// Keep samples from this time on (s, on the log's clock).
    #[arg(long, value_name = "S")]
    from: Option<f64>,
    /// Keep samples up to this time (s).
    #[arg(long, value_name = "S")]
    to: Option<f64>,
    /// Message encoding of an MCAP output: `protobuf` (packed doubles, the default) or `json`
    /// (for readers without protobuf).
    #[arg(long, value_enum, default_value_t = McapEncoding::Protobuf)]
    encoding: McapEncoding,
    /// Print nothing on success.
    #[arg(long)]
    quiet: bool,
}

/// `--encoding`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum McapEncoding {
    Protobuf,
    Json,
}

impl From<McapEncoding> for wip_telemetry::mcap::Encoding {
    fn from(e: McapEncoding) -> Self {
        match e {
            McapEncoding::Protobuf => Self::Protobuf,
            McapEncoding::Json => Self::Json,
        }
    }
}

/// Largest time a range may name, s: the sample clock is in nanoseconds in an `i64`.
const MAX_TIME_S: f64 = 9.0e9;

fn usage(msg: &str) -> Result<ExitCode> {
    eprintln!("wip convert: {msg}");
    eprintln!("Try `wip convert --help`.");
    Ok(ExitCode::from(2))
}

pub fn run(a: Args) -> Result<ExitCode> {
    for (name, v) in [("--from", a.from), ("--to", a.to)] {
        if v.is_some_and(|t| !(t.is_finite() && t.abs() <= MAX_TIME_S)) {
            return usage(&format!(
                "{name} must be a finite time in seconds within ±{MAX_TIME_S:e}"
            ));
        }
    }
    if let (Some(f), Some(t)) = (a.from, a.to) {
        if f > t {
            return usage(&format!("--from {f} is after --to {t}"));
        }
    }
    let ranged = a.from.is_some() || a.to.is_some();
    let mut src = match open_telemetry(&a.input, TimeRange::new(a.from, a.to)) {
        Ok(s) => s,
        Err(e) if ranged && matches!(*e.kind, wip_telemetry::ErrorKind::HeaderOnly) => {
            eprintln!(
                "wip: error: {}: no samples between --from and --to",
                a.input.display()
            );
            return Ok(ExitCode::from(1));
        }
        Err(e) => return Err(e.into()),
    };
    let mut header = src.header().clone();
    let mapping = a.channels.channels();
    for role in Role::ALL {
        let Some(m) = mapping.get(role) else {
            continue;
        };
        let i = header
            .role_index(role, m.name.as_deref())
            .map_err(|e| anyhow::anyhow!("{}: {e}", a.input.display()))?;
        if let Some(u) = &m.unit {
            header.channels[i].unit.clone_from(u);
        }
    }
    let to_mcap = Format::for_output(&a.output)? == Format::Mcap;
    let mut sink = Sink::create_with(&a.output, &header, a.encoding.into())?;
    let mut failure = None;
    let size = std::fs::metadata(&a.input).map_or(0, |m| m.len());
    let bar = Bar::new(size, Count::Bytes, a.quiet || size == 0);
    loop {
        bar.set(src.bytes_read());
        match src.next_block() {
            Ok(Some(_)) if to_mcap && src.report().first_resync.is_some() => {
                let r = src.report().first_resync.unwrap_or_else(|| unreachable!());
                drop(sink);
                bar.finish();
                eprintln!(
                    "wip: error: {}:{}: the row at t = {} s is {} s off the sample grid (more than {} % of the {} ns period): an MCAP file has one sample grid, so converting would move it; nothing was written (convert to CSV, which keeps the time, or fix the time column)",
                    a.input.display(),
                    r.line,
                    r.t_s,
                    r.offset_s,
                    GRID_TOLERANCE * 100.0,
                    header.period_ns
                );
                return Ok(ExitCode::from(1));
            }
            Ok(Some(b)) => sink.write_block(&b)?,
            Ok(None) => {
                bar.finish();
                break;
            }
            Err(e) => {
                bar.finish();
                failure = Some(e);
                break;
            }
        }
    }
    if ranged && src.report().samples == 0 && failure.is_none() {
        // Nothing is written: the output would hold no sample.
        drop(sink);
        eprintln!(
            "wip: error: {}: no samples between --from and --to",
            a.input.display()
        );
        return Ok(ExitCode::from(1));
    }
    sink.finish()?;
    let r = src.report();
    for w in r.warnings() {
        eprintln!("wip: warning: {}: {w}", a.input.display());
    }
    if !a.quiet || failure.is_some() {
        let names: Vec<String> = header
            .channels
            .iter()
            .map(|c| {
                format!(
                    "{} [{}]",
                    c.name,
                    if c.unit.is_empty() { "?" } else { &c.unit }
                )
            })
            .collect();
        eprintln!(
            "{} -> {}: {} samples at {} Hz in {} blocks; channels {}; {} dropouts, {} gaps, {} lost blocks",
            a.input.display(),
            a.output.display(),
            r.samples,
            header.rate_hz(),
            r.blocks,
            names.join(", "),
            r.dropouts,
            r.gaps.len(),
            r.lost_blocks
        );
    }
    if !a.quiet {
        if r.max_grid_offset_s > 0.0 {
            eprintln!(
                "  rows placed on the sample grid: moved by at most {:.9} s ({:.3} % of the period; the tolerance is {} %)",
                r.max_grid_offset_s,
                r.max_grid_offset_s / (header.period_ns as f64 * 1e-9) * 100.0,
                GRID_TOLERANCE * 100.0
            );
        }
        for line in analysability(&header, &mapping) {
            eprintln!("  {line}");
        }
    }
    match failure {
        None => Ok(ExitCode::SUCCESS),
        Some(e) => {
            eprintln!("wip: error: {e:#}");
            eprintln!(
                "wip: the {} complete samples before the error were written to {}",
                r.samples,
                a.output.display()
            );
            Ok(ExitCode::from(1))
        }
    }
}
