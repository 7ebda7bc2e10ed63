//! A campaign in one call: every file of every run analysed on a thread pool, each run's files
//! merged in order into its [`Run`], and what each file met on the way told to an observer.
//!
//! `wip analyze` is this call with a progress bar for an observer and the outputs written after
//! it; a library user gets the same runs, byte for byte, with any observer.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;

use wip_telemetry::Channels;

use crate::config::AnalysisConfig;
use crate::driver::{Exec, Observer};
use crate::file::analyze_file;
use crate::run::{FilePartial, Run, RunInfo, RunPartial};
use crate::shoot::Hammer;
use crate::{AnalyzeError, FileError};

/// One run of a batch: its identity and metadata, its files in order, and where its channels are.
#[derive(Debug, Clone)]
pub struct RunFiles {
    pub info: RunInfo,
    pub files: Vec<PathBuf>,
    pub channels: Channels,
}

/// What a file of a batch met, in the order its run reports it.
#[derive(Debug)]
pub enum Notice {
    /// A warning about the data (conditioning, the reader), its text naming the file.
    Warning(String),
    /// A fact about the file worth a line (no load-cell channel, dropouts and gaps).
    Note(String),
    /// The file could be read only up to `error`; the `samples` before it are analysed.
    Truncated { error: FileError, samples: u64 },
    /// The file could not be analysed and is left out of its run.
    Skipped(FileError),
}

impl Notice {
    /// Whether the notice makes the batch's outcome a failure (a file not wholly analysed).
    pub fn is_failure(&self) -> bool {
        matches!(self, Notice::Truncated { .. } | Notice::Skipped(_))
    }
}

/// Observes a batch: the progress of [`Observer`], each file's notices, and each file's end.
pub trait BatchObserver: Observer {
    /// What a file of `run` met.
    fn notice(&self, _run: &RunInfo, _notice: Notice) {}
    /// A file has been analysed with `strikes` strikes (`last`: the batch's last file). Called
    /// from the thread that analysed it, as soon as it is done.
    fn file_done(&self, _strikes: u64, _last: bool) {}
}

impl BatchObserver for () {}

/// The batch's result: each run (or why it could not be finished), in the order given, and
/// whether some file was not wholly analysed.
#[derive(Debug)]
pub struct Batch {
    pub runs: Vec<Result<Run, AnalyzeError>>,
    pub failed: bool,
}

/// Analyse every file of `runs` with `cfg` and `hammer`: their pieces on `pool`, with
/// `ceil(threads / 2)` files read at once (each file's reading, conditioning and cutting takes a
/// core of its own besides the workers, so more files at once would only add their pieces'
/// memory). Each run is the merge of its files in order, whatever finished first; a file that
/// cannot be analysed is reported ([`Notice::Skipped`]) and left out.
pub fn analyze_batch<O: BatchObserver>(
    runs: &[RunFiles],
    cfg: &AnalysisConfig,
    hammer: &Hammer,
    pool: &rayon::ThreadPool,
    observer: &O,
) -> Batch {
    let files = analyze_files(runs, cfg, hammer, pool, observer);
    let mut failed = false;
    let runs = runs
        .iter()
        .zip(files)
        .map(|(spec, outs)| finish_run(spec, outs, hammer, pool, observer, &mut failed))
        .collect();
    Batch { runs, failed }
}

/// Every file of every run, analysed; grouped by run, in file order.
fn analyze_files<O: BatchObserver>(
    runs: &[RunFiles],
    cfg: &AnalysisConfig,
    hammer: &Hammer,
    pool: &rayon::ThreadPool,
    observer: &O,
) -> Vec<Vec<Result<FilePartial, FileError>>> {
    let threads = pool.current_num_threads();
    let jobs: Vec<(usize, &Path, &Channels)> = runs
        .iter()
        .enumerate()
        .flat_map(|(r, spec)| {
            spec.files
                .iter()
                .map(move |p| (r, p.as_path(), &spec.channels))
        })
        .collect();
    let slots: Vec<Mutex<Option<Result<FilePartial, FileError>>>> =
        jobs.iter().map(|_| Mutex::new(None)).collect();
    let next = AtomicUsize::new(0);
    let readers = threads.div_ceil(2).min(jobs.len()).max(1);
    let progress: &dyn Observer = observer;
    std::thread::scope(|s| {
        for _ in 0..readers {
            s.spawn(|| loop {
                let k = next.fetch_add(1, Ordering::Relaxed);
                let Some(&(_, path, ch)) = jobs.get(k) else {
                    break;
                };
                let mut res = analyze_file(path, ch, cfg, hammer, Exec::Pool(pool), progress);
                let last = k + 1 == jobs.len();
                let strikes = res.as_ref().map_or(0, |o| o.strikes.records.len() as u64);
                if let Ok(out) = &mut res {
                    // The windows wait for the run's mean L_int on disk while later files run.
                    if !last {
                        out.strikes.spill_windows();
                    }
                }
                observer.file_done(strikes, last);
                if let Ok(mut slot) = slots[k].lock() {
                    *slot = Some(res);
                }
            });
        }
    });
    let mut out: Vec<Vec<Result<FilePartial, FileError>>> =
        runs.iter().map(|_| Vec::new()).collect();
    for (slot, &(r, _, _)) in slots.into_iter().zip(&jobs) {
        if let Some(res) = slot.into_inner().ok().flatten() {
            out[r].push(res);
        }
    }
    out
}

/// Report what each file of a run met, and merge the files that could be analysed.
fn finish_run<O: BatchObserver>(
    spec: &RunFiles,
    outs: Vec<Result<FilePartial, FileError>>,
    hammer: &Hammer,
    pool: &rayon::ThreadPool,
    observer: &O,
    failed: &mut bool,
) -> Result<Run, AnalyzeError> {
    let mut tell = |n: Notice| {
        *failed |= n.is_failure();
        observer.notice(&spec.info, n);
    };
    let mut run = RunPartial::default();
    let mut rates: Vec<(f64, String)> = Vec::new();
    for res in outs {
        match res {
            Ok(mut out) => {
                let path = out.path.display().to_string();
                rates.push((out.rate_hz, path.clone()));
                for w in out.conditioning.warnings(&out.path) {
                    tell(Notice::Warning(w));
                }
                if let Some(e) = out.error.take() {
                    tell(Notice::Truncated {
                        error: e,
                        samples: out.samples,
                    });
                }
                if !out.has_load_cell && spec.channels.load.is_some() {
                    tell(Notice::Note(format!(
                        "{path}: no load-cell channel; E_LC left empty"
                    )));
                }
                let r = &out.read;
                if r.dropouts > 0 || !r.gaps.is_empty() || r.lost_blocks > 0 {
                    tell(Notice::Note(format!(
                        "{path}: {} dropouts, {} gaps, {} lost blocks",
                        r.dropouts,
                        r.gaps.len(),
                        r.lost_blocks
                    )));
                }
                for w in r.warnings() {
                    tell(Notice::Warning(format!("{path}: {w}")));
                }
                run = run.merge(out.into());
            }
            Err(e) => tell(Notice::Skipped(e)),
        }
    }
    if rates.iter().any(|(r, _)| *r != rates[0].0) {
        let list: Vec<String> = rates
            .iter()
            .map(|(r, p)| format!("{p} at {r} Hz"))
            .collect();
        tell(Notice::Warning(format!(
            "run `{}`: its files have different sample rates ({}), so the run has no one rate_hz; were they meant to be one run?",
            spec.info.id,
            list.join(", ")
        )));
    }
    run.finish_on(&spec.info, hammer, pool)
}
