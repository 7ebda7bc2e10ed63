//! `wip inspect FILE...`: read telemetry end to end and report what is in it. Channels and units,
//! sample rate, span, gaps, dropouts, lost MCAP blocks, the format's own facts (a CSV's dialect,
//! a TDMS file's groups, channel types, scales and segments, an LVM file's segments), whether the
//! drill's channels are present for analysis, and the read throughput and peak memory (the
//! reader benchmark uses this).
//!
//! A bad file is reported (`path: error`) and the others are still read; the exit code is 1 if
//! any file failed.

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

use anyhow::Result;

use wip_telemetry::{open as open_telemetry, TimeRange};

/// Read telemetry files and report their contents, gaps and dropouts.
///
/// Example:
///   wip inspect testdata/rock1k.mcap testdata/lc50k.csv rig.tdms rig.lvm
#[derive(Debug, clap::Args)]
#[command(verbatim_doc_comment)]
pub struct Args {
    /// CSV, MCAP, TDMS or LVM files (recognised by content).
    #[arg(required = true)]
    files: Vec<PathBuf>,
    /// Print one JSON object per file.
    #[arg(long)]
    json: bool,
    /// Where the drill's channels are when they do not use the standard names (as for
    /// `wip analyze`): the analysis lines say whether the mapping finds them.
    #[command(flatten)]
    channels: super::options::ChannelArgs,
}

/// Peak resident set size of this process in bytes (Linux `VmHWM`; `None` elsewhere).
pub fn peak_rss_bytes() -> Option<u64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kb: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb * 1024)
}

pub fn run(a: Args) -> Result<ExitCode> {
    let mut failed = false;
    for path in &a.files {
        let started = Instant::now();
        let bytes = std::fs::metadata(path).map(|m| m.len()).unwrap_or(0);
        let mut src = match open_telemetry(path, TimeRange::ALL) {
            Ok(s) => s,
            Err(e) => {
                eprintln!("wip: error: {}", super::error_text(&e.into()));
                failed = true;
                continue;
            }
        };
        let (mut first, mut last) = (None, None);
        let mut error = None;
        loop {
            match src.next_block() {
                Ok(Some(b)) => {
                    first.get_or_insert(b.t0_ns);
                    last = Some(b.t0_ns + (b.len() as i64 - 1) * src.header().period_ns as i64);
                }
                Ok(None) => break,
                Err(e) => {
                    error = Some(e);
                    break;
                }
            }
        }
        let secs = started.elapsed().as_secs_f64().max(1e-9);
        let h = src.header();
        let r = src.report();
        let span = match (first, last) {
            (Some(f), Some(l)) => (l - f) as f64 * 1e-9,
            _ => 0.0,
        };
        let checks = super::convert::analysability(h, &a.channels.channels());
        let facts = src.describe();
        if a.json {
            let v = serde_json::json!({
                "file": path.display().to_string(), "bytes": bytes, "rate_hz": h.rate_hz(),
                "channels": h.channels.iter().map(|c| serde_json::json!({"name": c.name, "topic": c.topic, "unit": c.unit, "sensor": c.sensor})).collect::<Vec<_>>(),
                "samples": r.samples, "blocks": r.blocks, "span_s": span, "dropouts": r.dropouts, "gaps": r.gaps.len(),
                "lost_blocks": r.lost_blocks, "format": facts, "analysis": checks, "read_s": secs, "samples_per_s": r.samples as f64 / secs,
                "mb_per_s": bytes as f64 / 1e6 / secs, "peak_rss_bytes": peak_rss_bytes(), "error": error.as_ref().map(|e| e.to_string()),
            });
            println!("{v}");
        } else {
            println!(
                "{}: {} bytes, {} Hz, {} samples over {:.3} s in {} blocks",
                path.display(),
                bytes,
                h.rate_hz(),
                r.samples,
                span,
                r.blocks
            );
            for c in &h.channels {
                println!(
                    "  channel {} [{}] {} {}",
                    c.name,
                    if c.unit.is_empty() { "?" } else { &c.unit },
                    c.topic,
                    c.sensor
                );
            }
            println!(
                "  {} dropouts, {} gaps, {} lost blocks",
                r.dropouts,
                r.gaps.len(),
                r.lost_blocks
            );
            for line in &facts {
                println!("  {line}");
            }
            for g in r.gaps.iter().take(10) {
                println!(
                    "  gap after t = {:.6} s: {:.6} s missing",
                    g.after_s, g.missing_s
                );
            }
            for line in checks {
                println!("  {line}");
            }
            let rss =
                peak_rss_bytes().map_or("n/a".to_string(), |b| format!("{:.1} MB", b as f64 / 1e6));
            println!(
                "  read in {secs:.3} s: {:.2e} samples/s, {:.1} MB/s, peak RSS {rss}",
                r.samples as f64 / secs,
                bytes as f64 / 1e6 / secs
            );
        }
        if let Some(e) = error {
            eprintln!("wip: error: {}", super::error_text(&e.into()));
            failed = true;
        }
    }
    Ok(if failed {
        ExitCode::from(1)
    } else {
        ExitCode::SUCCESS
    })
}
