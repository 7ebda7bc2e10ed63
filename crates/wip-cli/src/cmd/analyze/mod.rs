//! `wip analyze`: the main job. Telemetry files (or a campaign manifest) in; per-strike tables
//! and per-run summaries out. A thin shell over `wip_analyze`:
//!
//! * Each file goes through `wip_analyze::analyze_file` on the thread pool: read streaming, once
//!   where the normalisation settles (pieces analysed in parallel, each normalised by the vent
//!   derivatives' magnitudes seen so far and settled at the end), else again with the magnitudes
//!   found or after a first pass. Memory is bounded by the pieces in flight, not by the log's
//!   length (plus 8 bytes per window sample of each abnormal strike, kept for the run's
//!   `E|L_int` bound, and a few hundred bytes per strike held until the end).
//! * Files are analysed concurrently (`ceil(threads / 2)` at once), pieces on a pool of
//!   `--threads` workers, which also work out the runs' abnormal `E|L_int` bounds (with one
//!   thread, everything runs on one thread at a time: the file's reader analyses its pieces
//!   between reads, and the strike tables are written one after the other); results are
//!   merged in file and piece order, so every output is byte-identical for any `--threads`
//!   (tested). A finished file's abnormal windows move to its spill file while later files run.
//! * A file that cannot be read or analysed is reported and left out; the other files and runs
//!   are complete; the exit code is then 1. Usage errors exit with 2.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{Context, Result};
use wip_analyze::batch::RunFiles;
use wip_analyze::config::{AnalysisConfig, Norm};
use wip_analyze::run::{RunInfo, RunSummary};
use wip_telemetry::units::parse_length_m;

use super::manifest::{self, RunSpec};
use super::options::{
    parse_norm, parse_po_psig, print_diagnostics, settings_json, CalibrationArgs, ChannelArgs,
    Method,
};
use super::progress::Progress;
use crate::out::summary::markdown;
use crate::out::write_outputs;

/// Find every strike in drill telemetry, reconstruct its energy, classify it, and total the
/// runs (MSE under both abnormal-strike bounds).
#[derive(Debug, clap::Args)]
#[command(after_help = AFTER_HELP)]
pub struct Args {
    /// Telemetry files of one run (CSV, MCAP, TDMS or LVM), analysed in the order given.
    files: Vec<PathBuf>,
    /// Campaign manifest (TOML): runs with their files, bit, depth and channels.
    #[arg(long, value_name = "TOML", conflicts_with_all = ["run_id", "bit_od", "depth", "po"])]
    manifest: Option<PathBuf>,
    /// Output directory (created if missing).
    #[arg(long, short, value_name = "DIR")]
    out: PathBuf,
    /// Run id for the files given on the command line (default: the first file's stem).
    #[arg(long, value_name = "ID")]
    run_id: Option<String>,
    /// Bit outer diameter, with its unit (1.41in, 35.8mm); needed for MSE.
    #[arg(long, value_parser = parse_length_m, value_name = "LENGTH")]
    bit_od: Option<f64>,
    /// Drilled depth H_d of the run, with its unit (58.3mm); needed for MSE.
    #[arg(long, value_parser = parse_length_m, value_name = "LENGTH")]
    depth: Option<f64>,
    /// Target valve-opening pressure p_o of the run, psig (recorded in the summary).
    #[arg(long, value_name = "PSIG", value_parser = parse_po_psig)]
    po: Option<f64>,
    /// Threads (default: the machine's cores). With 1, reading, decoding, analysis and output
    /// share one thread; with more, that many analyse while each file's reader (and MCAP
    /// decoder) runs beside them. Outputs do not depend on it.
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u16).range(1..))]
    threads: Option<u16>,
    /// Normalisation of the vent derivatives: `global` (whole log, the paper) or
    /// `window:30s` (the trailing 30 s, as a live system would).
    #[arg(long, default_value = "global", value_parser = parse_norm, value_name = "global|window:DUR")]
    norm: Norm,
    /// How each strike's impact, start position and energy are found: `tracking` (the default:
    /// the hammer followed through the hammer-pressure trace, strikes in quick succession
    /// split, the gauge and friction fitted from the log) or `paper` (the published method:
    /// the hammer shot from rest, strikes called abnormal when they do not fit). Measured
    /// against known truth in docs/fidelity.md.
    #[arg(long, value_enum, default_value_t = Method::Tracking)]
    method: Method,
    #[command(flatten)]
    channels: ChannelArgs,
    #[command(flatten)]
    calibration: CalibrationArgs,
    /// Also draw the figures into DIR/plots (PNG and SVG; see `wip plot`).
    #[arg(long)]
    plots: bool,
    /// No progress bar and no summary table on stdout.
    #[arg(long, short)]
    quiet: bool,
    /// Then compare the outputs with this earlier output directory (e.g. testdata/golden), as
    /// `wip compare DIR OUT` does; exit 3 when something moved beyond its tolerance.
    #[arg(long, value_name = "DIR")]
    baseline: Option<PathBuf>,
    #[command(flatten, next_help_heading = "Comparison (with --baseline)")]
    compare: crate::compare::CompareOpts,
}

const AFTER_HELP: &str = "\
Files are CSV, MCAP, TDMS or LVM (recognised by content). Either list files (one run) or give a
campaign manifest (several runs; see testdata/campaign.toml).

Outputs in DIR, each written atomically: strikes.csv and strikes.parquet (one row per strike),
summary.json, summary.csv and summary.md (one record per run). The Markdown table is also
printed. Exit code 0, or 1 if a file could not be analysed (the others are complete), 2 for a
usage error; with --baseline, 3 when the outputs moved beyond tolerance (`wip compare`).

Examples:
  wip analyze --manifest testdata/campaign.toml --out results
  wip analyze logs/2a_*.mcap --out results --run-id 2a --bit-od 1.41in --depth 58.3mm --po 100
  wip analyze run.csv --out results --norm window:30s --threads 2 --quiet
  wip analyze rig.csv --out results --vent PV --hammer PH --load LC
  wip analyze --manifest testdata/campaign.toml --out results --plots";

fn usage(msg: &str) -> Result<ExitCode> {
    eprintln!("wip analyze: {msg}");
    eprintln!("Try `wip analyze --help`.");
    Ok(ExitCode::from(2))
}

/// The runs to analyse.
fn runs_of(a: &Args) -> Result<Vec<RunSpec>> {
    if let Some(m) = &a.manifest {
        return manifest::read(m);
    }
    let id = a.run_id.clone().unwrap_or_else(|| {
        a.files[0]
            .file_stem()
            .map_or("run".into(), |s| s.to_string_lossy().into_owned())
    });
    Ok(vec![RunSpec {
        info: RunInfo {
            bit_od_m: a.bit_od,
            depth_m: a.depth,
            target_po_psig: a.po,
            ..RunInfo::named(&id)
        },
        files: a.files.clone(),
        unmatched: vec![],
        channels: a.channels.channels(),
    }])
}

/// A file listed twice in a run (by two globs, twice on the command line, or as two names of it:
/// a symbolic or a hard link) would count its strikes twice and double the run's energy and MSE:
/// keep its first place only, and say so. Files are compared by their device and inode on Unix
/// (their canonical path elsewhere); a file that cannot be read is kept as given, and opening it
/// reports the error.
fn dedupe_files(spec: &mut RunSpec) -> Vec<String> {
    let mut seen: Vec<(PathBuf, FileId)> = Vec::new();
    let mut warnings = Vec::new();
    spec.files.retain(|p| {
        let Some(id) = file_id(p) else {
            return true;
        };
        if let Some((first, _)) = seen.iter().find(|(_, c)| *c == id) {
            warnings.push(format!(
                "run `{}`: `{}` is the same file as `{}`; it is analysed once",
                spec.info.id,
                p.display(),
                first.display()
            ));
            return false;
        }
        seen.push((p.clone(), id));
        true
    });
    warnings
}

/// What makes two paths one file.
#[cfg(unix)]
type FileId = (u64, u64);
#[cfg(not(unix))]
type FileId = PathBuf;

#[cfg(unix)]
fn file_id(p: &std::path::Path) -> Option<FileId> {
    use std::os::unix::fs::MetadataExt;
    std::fs::metadata(p).ok().map(|m| (m.dev(), m.ino()))
}

#[cfg(not(unix))]
fn file_id(p: &std::path::Path) -> Option<FileId> {
    std::fs::canonicalize(p).ok()
}

/// What produced the outputs: the version, the runs with their files and channel mappings, the
/// settings that change results. Nothing that differs between machines or thread counts, so that
/// the outputs stay byte-identical (the Parquet file's copy adds the folder, [`crate::out`]).
fn provenance(
    runs: &[RunSpec],
    results: &[wip_analyze::run::Run],
    cfg: &AnalysisConfig,
    method: Method,
    c2_kg_s: f64,
) -> serde_json::Value {
    // Each analysed file's sample rate, by its name as given.
    let rates = |id: &str| -> serde_json::Map<String, serde_json::Value> {
        results
            .iter()
            .filter(|r| r.info.id == id)
            .flat_map(|r| r.files.iter().zip(&r.rates_hz))
            .map(|(f, &hz)| (f.clone(), hz.into()))
            .collect()
    };
    serde_json::json!({
        "wip_version": env!("CARGO_PKG_VERSION"),
        "command": "analyze",
        "runs": runs.iter().map(|r| serde_json::json!({
            "run_id": r.info.id,
            "files": r.files.iter().map(|p| p.display().to_string()).collect::<Vec<_>>(),
            "rate_hz": rates(&r.info.id),
            "channels": r.channels,
        })).collect::<Vec<_>>(),
        "settings": settings_json(method, cfg, c2_kg_s),
    })
}

pub fn run(a: Args) -> Result<ExitCode> {
    if a.files.is_empty() && a.manifest.is_none() {
        return usage("give telemetry files or --manifest");
    }
    if !a.files.is_empty() && a.manifest.is_some() {
        return usage("give either telemetry files or --manifest, not both");
    }
    if a.baseline.is_none() && a.compare.any() {
        return usage(
            "--tol, --pair, --junit and --markdown belong to the comparison: give --baseline DIR",
        );
    }
    if let Some(b) = &a.baseline {
        use crate::compare::file_key;
        if file_key(b) == file_key(&a.out) {
            return usage(
                "--baseline is the --out directory: the analysis would overwrite it and compare its outputs with themselves",
            );
        }
        if let Some(msg) = crate::compare::report_clash(&a.compare, &[b, &a.out]) {
            return usage(&msg);
        }
    }
    let mut runs = runs_of(&a)?;
    for spec in &mut runs {
        for w in dedupe_files(spec) {
            eprintln!("wip: warning: {w}");
        }
    }
    let (cfg, hammer) = a.calibration.settings(a.method, a.norm)?;
    let threads = a.threads.map_or_else(
        || std::thread::available_parallelism().map_or(1, |n| n.get()),
        usize::from,
    );
    let total_bytes: u64 = runs
        .iter()
        .flat_map(|r| &r.files)
        .map(|p| std::fs::metadata(p).map_or(0, |m| m.len()))
        .sum();
    // The paper's global normalisation is a single pass; the trailing one on the pool has a
    // first pass for its per-block magnitudes (see `wip_analyze::analyze_file`).
    let passes = match cfg.norm {
        wip_analyze::config::Norm::Global => 1,
        wip_analyze::config::Norm::Trailing { .. } => 2,
    };
    let progress = Progress::new(total_bytes, passes, a.quiet);
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .context("cannot start the thread pool")?;
    let mut failed = false;
    for spec in &runs {
        for pattern in &spec.unmatched {
            progress.println(&format!(
                "wip: error: run `{}`: no file matches `{pattern}`",
                spec.info.id
            ));
            failed = true;
        }
    }
    let batch: Vec<RunFiles> = runs
        .iter()
        .map(|r| RunFiles {
            info: r.info.clone(),
            files: r.files.clone(),
            channels: r.channels.clone(),
        })
        .collect();
    let done = wip_analyze::analyze_batch(&batch, &cfg, &hammer, &pool, &progress);
    failed |= done.failed;
    let mut results = Vec::new();
    for (spec, r) in runs.iter().zip(done.runs) {
        match r {
            Ok(r) => results.push(r),
            Err(e) => {
                progress.println(&format!(
                    "wip: error: run `{}`: {}",
                    spec.info.id,
                    super::error_text(&e.into())
                ));
                failed = true;
            }
        }
    }
    progress.finish();
    if results.iter().all(|r| r.files.is_empty()) {
        // Outputs of nothing would replace those of an earlier run with empty tables.
        eprintln!(
            "wip analyze: no file could be analysed (see above); the outputs in {} are left as they were",
            a.out.display()
        );
        return Ok(ExitCode::from(1));
    }
    print_diagnostics(&results, &[]);
    write_outputs(
        &a.out,
        &results,
        &provenance(&runs, &results, &cfg, a.method, hammer.c2_kg_s),
        pool.current_num_threads() > 1,
    )?;
    if a.plots {
        let specs = runs.clone();
        let files = crate::plot::analysis::plot_runs(&a.out, &results, &|id| {
            specs
                .iter()
                .find(|r| r.info.id == id)
                .map(|r| r.channels.clone())
                .unwrap_or_default()
        })?;
        if !a.quiet {
            eprintln!(
                "wip analyze: {} figures -> {}",
                files.len(),
                a.out.join("plots").display()
            );
        }
    }
    for r in &results {
        if !r.info.has_mse_inputs() {
            eprintln!(
                "wip: run `{}`: MSE needs the bit OD and the drilled depth (--bit-od, --depth, or bit_od/depth in the manifest)",
                r.info.id
            );
        }
    }
    if !a.quiet {
        let owned: Vec<RunSummary> = results.iter().map(|r| r.summary.clone()).collect();
        print!("{}", markdown(&owned));
        eprintln!(
            "wip analyze: {} runs, {} strikes -> {}",
            results.len(),
            results.iter().map(|r| r.records.len()).sum::<usize>(),
            a.out.display()
        );
    }
    let beyond = match &a.baseline {
        Some(b) => crate::compare::compare_dirs(b, &a.out, &a.compare, a.quiet)?,
        None => false,
    };
    Ok(if failed {
        ExitCode::from(1)
    } else {
        crate::compare::exit_code(beyond)
    })
}
