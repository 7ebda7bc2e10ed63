//! Analyse one telemetry file (CSV, MCAP, TDMS or LVM) with the library alone and print its strike table:
//! exactly the `strikes.csv` that `wip analyze FILE --out DIR` writes.
//!
//! ```sh
//! cargo run --release --example analyze_file -- testdata/rock1k.mcap
//! ```

use std::io::Write;
use std::path::PathBuf;

use wip_analyze::batch::RunFiles;
use wip_analyze::config::AnalysisConfig;
use wip_analyze::run::RunInfo;
use wip_analyze::shoot::Hammer;
use wip_analyze::strikes::{strike_row, STRIKE_COLUMNS};
use wip_telemetry::table::CsvTableWriter;
use wip_telemetry::Channels;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let path = PathBuf::from(std::env::args().nth(1).ok_or("usage: analyze_file FILE")?);
    // `wip analyze`'s defaults: the hammer tracked, the hammer gauge's zero and gain and c2
    // fitted from the file's first 120 s (starting from c2 = 1.75 kg/s), the run named after the
    // file. `AnalysisConfig::default()` would be the paper's method (`--method paper`).
    let cfg = AnalysisConfig::calibrated_tracking();
    let hammer = Hammer::paper(1.75)?;
    let info = RunInfo::named(&path.file_stem().unwrap_or_default().to_string_lossy());
    let pool = rayon::ThreadPoolBuilder::new().build()?;
    // One run of one file, analysed as `wip analyze` analyses a campaign: calibrate, open,
    // condition and analyse (pieces on the pool), then the run's E|L_int bound, totals and
    // summary; `()` observes nothing.
    let runs = [RunFiles {
        info,
        files: vec![path.clone()],
        channels: Channels::default(),
    }];
    let batch = wip_analyze::analyze_batch(&runs, &cfg, &hammer, &pool, &());
    if batch.failed {
        eprintln!("{}: not wholly analysed", path.display());
    }
    let run = batch.runs.into_iter().next().ok_or("no run")??;
    let columns = STRIKE_COLUMNS.map(|(name, _)| name);
    let mut table = CsvTableWriter::new(std::io::stdout().lock(), &columns, &path)?;
    for (f, record) in &run.records {
        table.write_row(&strike_row(&run.info.id, &run.files[*f], record))?;
    }
    table.into_inner()?.flush()?;
    match run.summary.sum_all_lint_j {
        Some(e) => eprintln!("{} strikes, E|L_int total {e:.1} J", run.summary.n_total),
        None => eprintln!("{} strikes, all abnormal", run.summary.n_total),
    }
    Ok(())
}
