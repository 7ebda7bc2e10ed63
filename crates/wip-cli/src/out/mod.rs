//! What `wip analyze` writes: the strike table (CSV and Parquet) and the run summaries (JSON, CSV,
//! Markdown), all staged complete and then renamed into place together.

pub mod summary;
pub mod table;

use std::path::Path;

use anyhow::{Context, Result};
use wip_analyze::run::{Run, RunSummary};
use wip_analyze::strikes::{strike_row, STRIKE_COLUMNS};
use wip_telemetry::atomic::{AtomicFile, Staged};

use table::TableWriter;

/// The files `wip analyze` writes.
pub const OUTPUTS: [&str; 5] = [
    "strikes.csv",
    "strikes.parquet",
    "summary.json",
    "summary.csv",
    "summary.md",
];

/// The file in an output folder that the commit of [`write_outputs`] holds locked.
pub const LOCK: &str = ".wip-outputs.lock";

fn write_text(path: &Path, text: &str) -> Result<Staged> {
    use std::io::Write;
    let mut f = AtomicFile::create(path)?;
    let mut w = f.take();
    w.write_all(text.as_bytes())
        .with_context(|| format!("{}: write failed", path.display()))?;
    Ok(f.stage_file(w)?)
}

/// Write the five output files: each complete in a temporary file first, then all renamed
/// into place one after the other. A kill or Ctrl-C before the renames leaves the previous
/// outputs; no file is ever half-written. (A kill between two of the five renames, a window of
/// microseconds, would leave some files from each run.) Stale temporary files of a killed run
/// are removed first. `provenance` (version, inputs, settings) goes into `summary.json` and the
/// Parquet file's key-value metadata (key `wip`). With `side_by_side` the two strike tables are
/// written on two threads (each formats every value; the files do not depend on the order).
/// The provenance with `folder`: the absolute folder the files' relative names are relative to
/// (the working folder), so that `wip plot` finds the logs from any folder. Only the Parquet
/// file's copy has it: `summary.json` stays the same on every machine.
fn with_folder(provenance: &serde_json::Value) -> serde_json::Value {
    let mut p = provenance.clone();
    if let (Some(m), Ok(cwd)) = (p.as_object_mut(), std::env::current_dir()) {
        m.insert("folder".into(), cwd.display().to_string().into());
    }
    p
}

pub fn write_outputs(
    dir: &Path,
    runs: &[Run],
    provenance: &serde_json::Value,
    side_by_side: bool,
) -> Result<()> {
    std::fs::create_dir_all(dir).with_context(|| format!("{}: cannot create", dir.display()))?;
    for name in OUTPUTS {
        AtomicFile::remove_stale(&dir.join(name));
    }
    let meta = [("wip".to_string(), with_folder(provenance).to_string())];
    let table = |name: &str| {
        let mut t = TableWriter::create(&dir.join(name), &STRIKE_COLUMNS, &[], &meta)?;
        for run in runs {
            for (f, r) in &run.records {
                t.write_row(&strike_row(&run.info.id, &run.files[*f], r))?;
            }
        }
        t.finish_staged()
    };
    let (csv, parquet) = if side_by_side {
        let (csv, parquet) = std::thread::scope(|s| {
            let parquet = s.spawn(|| table("strikes.parquet"));
            (table("strikes.csv"), parquet.join())
        });
        let parquet = parquet.map_err(|_| anyhow::anyhow!("writing strikes.parquet failed"))?;
        (csv, parquet)
    } else {
        (table("strikes.csv"), table("strikes.parquet"))
    };
    let mut staged = vec![csv?, parquet?];
    let summaries: Vec<RunSummary> = runs.iter().map(|r| r.summary.clone()).collect();
    staged.push(write_text(
        &dir.join("summary.json"),
        &summary::json(provenance, &summaries)?,
    )?);
    staged.push(write_text(
        &dir.join("summary.csv"),
        &summary::csv(&summaries)?,
    )?);
    staged.push(write_text(
        &dir.join("summary.md"),
        &summary::markdown(&summaries),
    )?);
    // Two runs into one folder: one's renames wait for the other's, so that the folder holds
    // the five files of one run, never a mix.
    let lock_path = dir.join(LOCK);
    let lock = std::fs::OpenOptions::new()
        .create(true)
        .truncate(false)
        .write(true)
        .open(&lock_path)
        .with_context(|| format!("{}: cannot create", lock_path.display()))?;
    lock.lock()
        .with_context(|| format!("{}: cannot lock", lock_path.display()))?;
    for s in staged {
        s.commit()?;
    }
    drop(lock);
    Ok(())
}
