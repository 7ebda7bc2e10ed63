//! Analyse one telemetry file (CSV, MCAP, TDMS or LVM) with the library alone and print its strike table:
//! exactly the `strikes.csv` that `wip analyze FILE --out DIR` writes.
//!
//! ```sh
//! cargo run --release --example analyze_file -- testdata/rock1k.mcap
//! ```

use std::io::Write;
use std::path::PathBuf;

use wip_analyze::config::AnalysisConfig;
use wip_analyze::driver::Exec;
use wip_analyze::run::{RunInfo, RunPartial};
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
    // Calibrate, open, condition and analyse (one pass, pieces on the pool; a first pass only if
    // the single pass cannot settle the normalisation); `()` observes nothing.
    let file = wip_analyze::analyze_file(
        &path,
        &Channels::default(),
        &cfg,
        &hammer,
        Exec::Pool(&pool),
        &(),
    )?;
    if let Some(e) = &file.error {
        eprintln!("{e} (the samples before it are analysed)");
    }
    let reads = file.reads;
    // Merge the run's files (one here): the abnormal strikes' E|L_int bound, totals, summary.
    let run = RunPartial::from(file).finish(&info, &hammer)?;
    let columns = STRIKE_COLUMNS.map(|(name, _)| name);
    let mut table = CsvTableWriter::new(std::io::stdout().lock(), &columns, &path)?;
    for (f, record) in &run.records {
        table.write_row(&strike_row(&run.info.id, &run.files[*f], record))?;
    }
    table.into_inner()?.flush()?;
    eprintln!(
        "{} strikes, E|L_int total {:.1} J; the file was read {reads} time(s)",
        run.summary.n_total, run.summary.sum_all_lint_j
    );
    Ok(())
}
