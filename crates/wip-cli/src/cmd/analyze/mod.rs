//! `wip analyze`: the main job. Telemetry files (or a campaign manifest) in; per-strike tables
//! and per-run summaries out (SPEC §4, §5; issue 5).
//!
//! * Each file is read twice, streaming (`file`): the first pass finds the vent derivatives'
//!   magnitudes for the normalisation, the second cuts the samples into pieces analysed in
//!   parallel. Memory is bounded by the pieces in flight, not by the log's length (plus 8 bytes per
//!   window sample of each abnormal strike, kept for the run's `E|L_int` bound).
//! * Files are analysed concurrently (up to `--threads` at once), pieces on a pool of
//!   `--threads` workers; results are merged in file and piece order, so every output is
//!   byte-identical for any `--threads` (tested).
//! * A file that cannot be read or analysed is reported and left out; the other files and runs
//!   are complete; the exit code is then 1. Usage errors exit with 2.

pub mod file;
pub mod manifest;
pub mod progress;
pub mod summary;

use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;

use anyhow::{bail, Context, Result};
use wip_analyze::config::{AnalysisConfig, Norm};
use wip_analyze::record::{Run, StrikeRecord};
use wip_analyze::shoot::Hammer;
use wip_model::{LcCase, Preset};

use crate::io::atomic::AtomicFile;
use crate::io::table::{Cell, Kind, TableWriter};
use crate::io::units::parse_length_m;
use file::{analyse_file, FileOut};
use manifest::{ChannelArgs, Channels, RunSpec};
use progress::Progress;
use summary::{markdown, summarise, Summary, Val};

/// Find every strike in drill telemetry, reconstruct its energy, classify it, and total the
/// runs (MSE under both abnormal-strike bounds).
#[derive(Debug, clap::Args)]
#[command(after_help = AFTER_HELP)]
pub struct Args {
    /// Telemetry files of one run (CSV or MCAP), analysed in the order given.
    files: Vec<PathBuf>,
    /// Campaign manifest (TOML, SPEC §3.4): runs with their files, bit, depth and channels.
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
    #[arg(long, value_name = "PSIG")]
    po: Option<f64>,
    /// Analysis threads (default: the machine's cores). Outputs do not depend on it.
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u16).range(1..))]
    threads: Option<u16>,
    /// Normalisation of the vent derivatives: `global` (whole log, the paper) or
    /// `window:30s` (the trailing 30 s, as a live system would).
    #[arg(long, default_value = "global", value_parser = parse_norm, value_name = "global|window:DUR")]
    norm: Norm,
    #[command(flatten)]
    channels: ChannelArgs,
    /// Viscous friction of the hammer, kg/s (paper calibration 1.75; `wip calibrate` fits it).
    #[arg(long, default_value_t = 1.75, value_name = "KG_S")]
    c2: f64,
    /// Also draw the figures into DIR/plots (PNG and SVG; see `wip plot`).
    #[arg(long)]
    plots: bool,
    /// No progress bar and no summary table on stdout.
    #[arg(long, short)]
    quiet: bool,
}

const AFTER_HELP: &str = "\
Files are CSV or MCAP (recognised by content). Either list files (one run) or give a campaign
manifest (several runs; see testdata/campaign.toml).

Outputs in DIR, each written atomically: strikes.csv and strikes.parquet (one row per strike),
summary.json, summary.csv and summary.md (one record per run). The Markdown table is also
printed. Exit code 0, or 1 if a file could not be analysed (the others are complete), 2 for a
usage error.

Examples:
  wip analyze --manifest testdata/campaign.toml --out results
  wip analyze logs/2a_*.mcap --out results --run-id 2a --bit-od 1.41in --depth 58.3mm --po 100
  wip analyze run.csv --out results --norm window:30s --threads 2 --quiet
  wip analyze rig.csv --out results --vent PV --hammer PH --load LC
  wip analyze --manifest testdata/campaign.toml --out results --plots";

/// `global` or `window:<seconds>` (`window:30s`, `window:30`).
fn parse_norm(s: &str) -> Result<Norm, String> {
    if s == "global" {
        return Ok(Norm::Global);
    }
    let w = s
        .strip_prefix("window:")
        .ok_or_else(|| format!("`{s}`: use `global` or `window:30s`"))?;
    let secs: f64 = w
        .trim_end_matches('s')
        .parse()
        .map_err(|_| format!("`{s}`: the window is a duration in seconds, e.g. window:30s"))?;
    if !(secs.is_finite() && secs > 0.0) {
        return Err(format!("`{s}`: the window must be positive"));
    }
    Ok(Norm::Trailing { window_s: secs })
}

/// The hammer the analysis integrates: `tab:parametersTable` geometry, the given `c2`.
pub fn analysis_hammer(c2_kg_s: f64) -> Result<Hammer> {
    if !(c2_kg_s.is_finite() && c2_kg_s >= 0.0) {
        bail!("--c2 must be finite and >= 0, got {c2_kg_s}");
    }
    let mut p = Preset::Calibrated(LcCase::A1).params();
    p.c2_kg_s = c2_kg_s;
    Ok(Hammer::from_params(&p)?)
}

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
        id,
        files: a.files.clone(),
        unmatched: vec![],
        simulant: None,
        ucs_mpa: None,
        bit_od_m: a.bit_od,
        depth_m: a.depth,
        target_po_psig: a.po,
        channels: a.channels.channels(),
    }])
}

/// A run's outcome.
pub struct RunResult {
    pub spec: RunSpec,
    pub files: Vec<String>,
    /// Records with the index of their file in `files`.
    pub records: Vec<(usize, StrikeRecord)>,
    pub summary: Summary,
}

/// Analyse every file of every run; `None` for a file that failed (its error is reported).
fn analyse_all(
    runs: &[RunSpec],
    cfg: &AnalysisConfig,
    hammer: &Hammer,
    threads: usize,
    progress: &Progress,
) -> Result<Vec<Vec<Result<FileOut>>>> {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .context("cannot start the thread pool")?;
    let jobs: Vec<(usize, usize, &Path, &Channels)> = runs
        .iter()
        .enumerate()
        .flat_map(|(r, spec)| {
            spec.files
                .iter()
                .enumerate()
                .map(move |(f, p)| (r, f, p.as_path(), &spec.channels))
        })
        .collect();
    let slots: Vec<Mutex<Option<Result<FileOut>>>> =
        jobs.iter().map(|_| Mutex::new(None)).collect();
    let next = AtomicUsize::new(0);
    let readers = threads.min(jobs.len()).max(1);
    std::thread::scope(|s| {
        for _ in 0..readers {
            s.spawn(|| loop {
                let k = next.fetch_add(1, Ordering::Relaxed);
                let Some(&(_, _, path, ch)) = jobs.get(k) else {
                    break;
                };
                let res = analyse_file(path, ch, cfg, hammer, &pool, progress);
                if let Ok(out) = &res {
                    let n: usize = out.segments.iter().map(|s| s.analysed.len()).sum();
                    progress.strikes(n as u64);
                }
                if let Ok(mut slot) = slots[k].lock() {
                    *slot = Some(res);
                }
            });
        }
    });
    let mut out: Vec<Vec<Result<FileOut>>> = runs.iter().map(|_| Vec::new()).collect();
    for (slot, &(r, _, path, _)) in slots.into_iter().zip(&jobs) {
        let res = slot
            .into_inner()
            .ok()
            .flatten()
            .unwrap_or_else(|| Err(anyhow::anyhow!("{}: not analysed", path.display())));
        out[r].push(res);
    }
    Ok(out)
}

/// Merge a run's files in order: non-overlap rule, strike numbers, `E|L_int`, totals.
fn finish_run(
    spec: &RunSpec,
    outs: Vec<Result<FileOut>>,
    hammer: &Hammer,
    progress: &Progress,
    failed: &mut bool,
) -> Result<RunResult> {
    let mut run = Run::default();
    let mut files = Vec::new();
    let mut file_of = Vec::new();
    let mut duration_s = 0.0;
    let mut samples = 0u64;
    let mut rates = Vec::new();
    for pattern in &spec.unmatched {
        progress.println(&format!(
            "wip: error: run `{}`: no file matches `{pattern}`",
            spec.id
        ));
        *failed = true;
    }
    for (path, res) in spec.files.iter().zip(outs) {
        match res {
            Ok(out) => {
                for w in &out.warnings {
                    progress.println(&format!("wip: warning: {w}"));
                }
                if let Some(e) = &out.error {
                    progress.println(&format!(
                        "wip: error: {e:#} (the {} samples before it are analysed)",
                        out.samples
                    ));
                    *failed = true;
                }
                let fi = files.len();
                files.push(path.display().to_string());
                run.next_file();
                for (k, seg) in out.segments.into_iter().enumerate() {
                    if k > 0 {
                        run.next_segment();
                    }
                    let kept = run.extend(&seg.det, seg.analysed);
                    file_of.extend(std::iter::repeat_n(fi, kept));
                }
                duration_s += out.span_s;
                samples += out.samples;
                rates.push(out.rate_hz);
                if !out.has_load && spec.channels.load.is_some() {
                    progress.println(&format!(
                        "wip: {}: no load-cell channel; E_LC left empty",
                        path.display()
                    ));
                }
                let r = &out.report;
                if r.dropouts > 0 || !r.gaps.is_empty() || r.lost_blocks > 0 {
                    progress.println(&format!(
                        "wip: {}: {} dropouts, {} gaps, {} lost blocks",
                        path.display(),
                        r.dropouts,
                        r.gaps.len(),
                        r.lost_blocks
                    ));
                }
            }
            Err(e) => {
                progress.println(&format!("wip: error: {e:#} (file skipped)"));
                *failed = true;
            }
        }
    }
    let (records, totals) = run.finish(hammer)?;
    let mut summary = summarise(spec, &files, &records, &totals, duration_s);
    summary.insert_after(
        "duration_s",
        [
            ("samples", Val::Int(samples as i64)),
            (
                "rate_hz",
                Val::Num(
                    rates
                        .iter()
                        .copied()
                        .reduce(f64::max)
                        .filter(|_| rates.windows(2).all(|w| w[0] == w[1])),
                ),
            ),
        ],
    );
    Ok(RunResult {
        spec: spec.clone(),
        files,
        records: file_of.into_iter().zip(records).collect(),
        summary,
    })
}

/// The strike table's columns (issue 5, exactly).
pub const STRIKE_COLUMNS: [(&str, Kind); 20] = [
    ("run_id", Kind::Str),
    ("file", Kind::Str),
    ("strike", Kind::I64),
    ("t0_s", Kind::F64),
    ("t_se_s", Kind::F64),
    ("pv_t0_psig", Kind::F64),
    ("t_pkh_s", Kind::F64),
    ("ph_peak_psig", Kind::F64),
    ("t_hp_s", Kind::OptF64),
    ("t_close_s", Kind::F64),
    ("t_hlc_s", Kind::OptF64),
    ("class", Kind::Str),
    ("reason", Kind::OptStr),
    ("y0_m", Kind::OptF64),
    ("l_int_m", Kind::OptF64),
    ("e_p_j", Kind::OptF64),
    ("e_lint_j", Kind::OptF64),
    ("e_lmax_j", Kind::OptF64),
    ("e_lc_j", Kind::OptF64),
    ("shoot_iters", Kind::OptI64),
];

fn strike_row(run: &RunResult, file: usize, r: &StrikeRecord) -> Vec<Cell> {
    use wip_analyze::record::Class;
    vec![
        Cell::S(run.spec.id.clone()),
        Cell::S(run.files[file].clone()),
        Cell::I(r.strike as i64),
        Cell::F(r.t0_s),
        Cell::F(r.t_se_s),
        Cell::F(r.pv_t0_psig),
        Cell::F(r.t_pkh_s),
        Cell::F(r.ph_peak_psig),
        Cell::OptF(r.t_hp_s),
        Cell::F(r.t_close_s),
        Cell::OptF(r.t_hlc_s),
        Cell::S(
            if r.class == Class::Normal {
                "normal"
            } else {
                "abnormal"
            }
            .into(),
        ),
        Cell::OptS(r.reason.map(str::to_string)),
        Cell::OptF(r.y0_m),
        Cell::OptF(r.l_int_m),
        Cell::OptF(r.e_p_j),
        Cell::OptF(r.e_lint_j),
        Cell::OptF(r.e_lmax_j),
        Cell::OptF(r.e_lc_j),
        Cell::OptI(r.shoot_iters.map(|n| n as i64)),
    ]
}

/// Write the five output files: each complete in a temporary file first, then all renamed
/// into place one after the other. A kill or Ctrl-C before the renames leaves the previous
/// outputs; no file is ever half-written. (A kill between two of the five renames, a window of
/// microseconds, would leave some files from each run.) Stale temporary files of a killed run
/// are removed first.
pub fn write_outputs(dir: &Path, runs: &[RunResult]) -> Result<()> {
    std::fs::create_dir_all(dir).with_context(|| format!("{}: cannot create", dir.display()))?;
    for name in OUTPUTS {
        AtomicFile::remove_stale(&dir.join(name));
    }
    let comments = [format!("wip {} analyze", env!("CARGO_PKG_VERSION"))];
    let mut staged = Vec::new();
    for name in ["strikes.csv", "strikes.parquet"] {
        let mut t = TableWriter::create(&dir.join(name), &STRIKE_COLUMNS, &comments)?;
        for run in runs {
            for (f, r) in &run.records {
                t.write_row(&strike_row(run, *f, r))?;
            }
        }
        staged.push(t.finish_staged()?);
    }
    let summaries: Vec<&Summary> = runs.iter().map(|r| &r.summary).collect();
    let json =
        serde_json::json!({ "runs": summaries.iter().map(|s| s.to_json()).collect::<Vec<_>>() });
    staged.push(write_text(
        &dir.join("summary.json"),
        &(serde_json::to_string_pretty(&json)? + "\n"),
    )?);
    let mut csv_text = String::new();
    if let Some(first) = summaries.first() {
        let keys: Vec<&str> = first.fields.iter().map(|(k, _)| k.as_str()).collect();
        csv_text.push_str(&keys.join(","));
        csv_text.push('\n');
        for s in &summaries {
            let cells: Vec<String> = s
                .fields
                .iter()
                .map(|(_, v)| match v {
                    Val::Int(i) => i.to_string(),
                    Val::Num(Some(x)) => format!("{x:?}"),
                    Val::Num(None) => String::new(),
                    Val::Text(Some(t)) => csv_field(t),
                    Val::Text(None) => String::new(),
                })
                .collect();
            csv_text.push_str(&cells.join(","));
            csv_text.push('\n');
        }
    }
    staged.push(write_text(&dir.join("summary.csv"), &csv_text)?);
    let owned: Vec<Summary> = summaries.into_iter().cloned().collect();
    staged.push(write_text(&dir.join("summary.md"), &markdown(&owned))?);
    for s in staged {
        s.commit()?;
    }
    Ok(())
}

/// The files `wip analyze` writes.
pub const OUTPUTS: [&str; 5] = [
    "strikes.csv",
    "strikes.parquet",
    "summary.json",
    "summary.csv",
    "summary.md",
];

fn csv_field(t: &str) -> String {
    if t.contains([',', '"', '\n']) {
        format!("\"{}\"", t.replace('"', "\"\""))
    } else {
        t.to_string()
    }
}

fn write_text(path: &Path, text: &str) -> Result<crate::io::atomic::Staged> {
    use std::io::Write;
    let mut f = AtomicFile::create(path)?;
    let mut w = f.take();
    w.write_all(text.as_bytes())
        .with_context(|| format!("{}: write failed", path.display()))?;
    f.stage_file(w)
}

pub fn run(a: Args) -> Result<ExitCode> {
    if a.files.is_empty() && a.manifest.is_none() {
        return usage("give telemetry files or --manifest");
    }
    if !a.files.is_empty() && a.manifest.is_some() {
        return usage("give either telemetry files or --manifest, not both");
    }
    let runs = runs_of(&a)?;
    let hammer = analysis_hammer(a.c2)?;
    let cfg = AnalysisConfig {
        norm: a.norm,
        ..Default::default()
    };
    let threads = a.threads.map_or_else(
        || std::thread::available_parallelism().map_or(1, |n| n.get()),
        usize::from,
    );
    let total_bytes: u64 = runs
        .iter()
        .flat_map(|r| &r.files)
        .map(|p| std::fs::metadata(p).map_or(0, |m| m.len()))
        .sum();
    let progress = Progress::new(total_bytes, a.quiet);
    let outs = analyse_all(&runs, &cfg, &hammer, threads, &progress)?;
    let mut failed = false;
    let mut results = Vec::new();
    for (spec, o) in runs.iter().zip(outs) {
        match finish_run(spec, o, &hammer, &progress, &mut failed) {
            Ok(r) => results.push(r),
            Err(e) => {
                progress.println(&format!("wip: error: run `{}`: {e:#}", spec.id));
                failed = true;
            }
        }
    }
    progress.finish();
    write_outputs(&a.out, &results)?;
    if a.plots {
        let specs = runs.clone();
        let files = crate::plot::analysis::plot_dir(&a.out, &|id| {
            specs
                .iter()
                .find(|r| r.id == id)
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
        if r.spec.bit_od_m.is_none() || r.spec.depth_m.is_none() {
            eprintln!(
                "wip: run `{}`: MSE needs the bit OD and the drilled depth (--bit-od, --depth, or bit_od/depth in the manifest)",
                r.spec.id
            );
        }
    }
    if !a.quiet {
        let owned: Vec<Summary> = results.iter().map(|r| r.summary.clone()).collect();
        print!("{}", markdown(&owned));
        eprintln!(
            "wip analyze: {} runs, {} strikes -> {}",
            results.len(),
            results.iter().map(|r| r.records.len()).sum::<usize>(),
            a.out.display()
        );
    }
    Ok(if failed {
        ExitCode::from(1)
    } else {
        ExitCode::SUCCESS
    })
}
