//! One file through the analysis: its self-calibration, then a single pass under the global
//! normalisation where that settles ([`Pass::Settled`]), else the pass again with the whole
//! log's magnitudes or with a first pass ([`analyze_file_with_first_pass`]); the first pass's
//! scan of the vent channel.

use std::collections::BTreeMap;
use std::path::Path;
use std::sync::{mpsc, Arc};

use wip_telemetry::Channels;

use crate::condition::{Conditioned, Conditioner};
use crate::config::{AnalysisConfig, Norm};
use crate::detect::{Detector, Scales};
use crate::driver::{drive, Driver, Exec, Observer, Pass, POOL_BLOCK_SAMPLES};
use crate::run::FilePartial;
use crate::scan::{ScaleScan, ScanPart};
use crate::selfcal;
use crate::shoot::Hammer;
use crate::{AnalyzeError, FileError};

/// Where a read ended: the samples it delivered, and whether a read error ended it. Two reads of
/// a file that end alike delivered the same vent samples, so a first pass's scales are the
/// analysing pass's.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct ReadEnd {
    samples: u64,
    by_error: bool,
}

/// Pass 1: the per-segment magnitudes of the vent derivatives, read from the vent channel alone
/// ([`Conditioner::open_vent`]) or with every channel, and where the read ended.
fn scan(
    path: &Path,
    channels: &Channels,
    cfg: &AnalysisConfig,
    observer: &dyn Observer,
    vent_only: bool,
    exec: Exec<'_>,
) -> Result<(Vec<Scales>, ReadEnd), FileError> {
    let mut c = if vent_only {
        Conditioner::open_vent(path, channels)?
    } else {
        Conditioner::open(path, channels)?
    };
    read_for(&mut c, exec);
    let mut parts = ScanParts::new(exec);
    let dt = c.dt_s();
    let analysis = |error| FileError::Analysis {
        path: path.to_path_buf(),
        error,
    };
    let mut out = Vec::new();
    let mut scan: Option<ScaleScan> = None;
    let mut last_bytes = 0;
    // A read error ends the pass; the second pass stops at the same place.
    let mut samples = 0u64;
    let by_error = loop {
        let item = match c.next() {
            Ok(Some(item)) => item,
            Ok(None) => break false,
            Err(_) => break true,
        };
        match item {
            Conditioned::Segment { .. } => {
                if let Some(s) = scan.take() {
                    out.push(parts.finish(s).map_err(analysis)?);
                }
                scan = Some(ScaleScan::new(dt, cfg).map_err(analysis)?);
            }
            Conditioned::Samples { pv_psig, .. } => {
                samples += pv_psig.len() as u64;
                if let Some(s) = scan.as_mut() {
                    if let Some(part) = s.push_part(&pv_psig) {
                        parts.submit(s, part).map_err(analysis)?;
                    }
                }
            }
        }
        let b = c.bytes_read();
        observer.bytes(b.saturating_sub(last_bytes));
        last_bytes = b;
    };
    if let Some(s) = scan.take() {
        out.push(parts.finish(s).map_err(analysis)?);
    }
    Ok((out, ReadEnd { samples, by_error }))
}

type ScanResult = (usize, Result<Scales, AnalyzeError>);

/// The first pass's parts ([`ScanPart`]), scanned on the caller's thread or on a pool (at most
/// `threads + 1` in flight) and merged in the order they were cut, so the scales are the same
/// either way.
struct ScanParts<'p> {
    pool: Option<&'p rayon::ThreadPool>,
    tx: mpsc::Sender<ScanResult>,
    rx: mpsc::Receiver<ScanResult>,
    /// The segment's detector, shared by its parts on the pool.
    det: Option<Arc<Detector>>,
    next_seq: usize,
    next_merge: usize,
    done: BTreeMap<usize, Result<Scales, AnalyzeError>>,
    max_in_flight: usize,
}

impl<'p> ScanParts<'p> {
    fn new(exec: Exec<'p>) -> Self {
        let pool = match exec {
            // A pool of one scans on the caller's thread, as it analyses.
            Exec::Pool(pool) if pool.current_num_threads() > 1 => Some(pool),
            Exec::Pool(_) | Exec::Serial | Exec::Live => None,
        };
        let (tx, rx) = mpsc::channel();
        Self {
            pool,
            tx,
            rx,
            det: None,
            next_seq: 0,
            next_merge: 0,
            done: BTreeMap::new(),
            max_in_flight: pool.map_or(1, |p| p.current_num_threads() + 1),
        }
    }

    fn submit(&mut self, scan: &mut ScaleScan, part: ScanPart) -> Result<(), AnalyzeError> {
        let Some(pool) = self.pool else {
            let s = part.scan(scan.detector())?;
            scan.merge(&s);
            return Ok(());
        };
        let det = self
            .det
            .get_or_insert_with(|| Arc::new(scan.detector().clone()))
            .clone();
        let (seq, tx) = (self.next_seq, self.tx.clone());
        self.next_seq += 1;
        pool.spawn(move || {
            let _ = tx.send((seq, part.scan(&det)));
        });
        while self.next_seq - self.next_merge > self.max_in_flight {
            self.merge_next(scan)?;
        }
        Ok(())
    }

    /// Wait for the next part in order and merge it.
    fn merge_next(&mut self, scan: &mut ScaleScan) -> Result<(), AnalyzeError> {
        loop {
            if let Some(r) = self.done.remove(&self.next_merge) {
                self.next_merge += 1;
                scan.merge(&r?);
                return Ok(());
            }
            let (seq, r) = self
                .rx
                .recv()
                .map_err(|_| AnalyzeError::Misuse("a first-pass part was lost"))?;
            self.done.insert(seq, r);
        }
    }

    /// Every part of `scan`'s segment merged, and the last one: its scales.
    fn finish(&mut self, mut scan: ScaleScan) -> Result<Scales, AnalyzeError> {
        if let Some(part) = scan.finish_part() {
            self.submit(&mut scan, part)?;
        }
        while self.next_merge < self.next_seq {
            self.merge_next(&mut scan)?;
        }
        self.det = None;
        Ok(scan.into_scales())
    }
}

/// Analyse one telemetry file: conditioning, then the detector. A read error after some samples
/// is kept in the result ([`FilePartial::error`]): everything before it is analysed.
///
/// Under [`Norm::Global`] (the paper's normalisation by the whole log's largest vent
/// derivatives) the file is read once, normalised speculatively ([`Driver::new`] without
/// scales). Only when that leaves a piece unsettled ([`AnalyzeError::Unsettled`]) is it read
/// again, normalised by the whole log's magnitudes the first read found; if the single pass gave
/// up early ([`Driver::give_up_early`]), the file is analysed with a first pass. Either way the
/// result is the one of a first pass and a second ([`analyze_file_with_first_pass`]): the reads
/// end alike (at the end, or at the same read error), so the magnitudes are the first pass's.
/// [`Norm::Trailing`] needs no first pass serially; on a pool its pieces need the first pass's
/// per-block magnitudes, so the file is read twice.
///
/// With [`crate::config::SelfCalibration`] on, the file's first [`selfcal::PREFIX_S`] are read
/// and analysed first, the hammer gauge's zero and `c_2` fitted to the strikes' returns there
/// ([`selfcal::fit`]), and the file is then analysed with them ([`FilePartial::calibration`]
/// says what was fitted and applied).
pub fn analyze_file(
    path: &Path,
    channels: &Channels,
    cfg: &AnalysisConfig,
    hammer: &Hammer,
    exec: Exec<'_>,
    observer: &dyn Observer,
) -> Result<FilePartial, FileError> {
    if !cfg.self_calibration.any() {
        return analyze_file_as_set(path, channels, cfg, hammer, exec, observer);
    }
    // On the analysis pool when there is one, so that the fit's parallel parts use its threads
    // (one with `--threads 1`), not rayon's global pool.
    let cal = match exec {
        Exec::Pool(pool) => pool.install(|| calibrate_file(path, channels, cfg, hammer)),
        _ => calibrate_file(path, channels, cfg, hammer),
    }?;
    let (cfg, hammer) = calibrated(cfg, hammer, &cal);
    let p = analyze_file_as_set(path, channels, &cfg, &hammer, exec, observer)?;
    Ok(FilePartial {
        calibration: Some(cal),
        ..p
    })
}

/// The self-calibration of a file ([`selfcal`]): its calibration stretch read and analysed as
/// `cfg` says (without a zero), the fit, and what the analysis is to apply. Without a fit (too
/// few strike returns) the zero and `c_2` stay as given, taken as exact.
pub fn calibrate_file(
    path: &Path,
    channels: &Channels,
    cfg: &AnalysisConfig,
    hammer: &Hammer,
) -> Result<selfcal::FileCalibration, FileError> {
    let c = Conditioner::open(path, channels)?;
    let max = calibration_samples(c.rate_hz());
    calibrate_log(crate::condition::Log::prefix(c, max), path, cfg, hammer)
}

/// The samples of the calibration stretch at `rate_hz`.
fn calibration_samples(rate_hz: f64) -> usize {
    ((selfcal::PREFIX_S * rate_hz).ceil() as usize).min(selfcal::PREFIX_MAX_SAMPLES)
}

/// The self-calibration of a live source ([`calibrate_file`] on its first stretch, read ahead
/// and held): the fit, and the source to analyse, from its start. The fit is the one
/// [`calibrate_file`] makes of the same file.
pub fn calibrate_source(
    src: Box<dyn wip_telemetry::BlockSource>,
    channels: &Channels,
    cfg: &AnalysisConfig,
    hammer: &Hammer,
) -> Result<
    (
        Box<dyn wip_telemetry::BlockSource>,
        selfcal::FileCalibration,
    ),
    FileError,
> {
    let max = calibration_samples(src.header().rate_hz());
    let path = src.path().to_path_buf();
    let (first, whole) = crate::replay::Replay::hold(src, max);
    let c = Conditioner::new(Box::new(first), channels)?;
    let cal = calibrate_log(crate::condition::Log::prefix(c, max), &path, cfg, hammer)?;
    Ok((Box::new(whole), cal))
}

/// The settings and the hammer a calibration gives: the gauge's zero and gain and `c_2` with
/// their uncertainties.
pub fn calibrated(
    cfg: &AnalysisConfig,
    hammer: &Hammer,
    cal: &selfcal::FileCalibration,
) -> (AnalysisConfig, Hammer) {
    (
        AnalysisConfig {
            hammer_zero_psi: cal.hammer_zero_psi.value,
            hammer_zero_sd_psi: cal.hammer_zero_psi.sd,
            hammer_gain: cal.hammer_gain.value,
            hammer_gain_sd: cal.hammer_gain.sd,
            c2_sd_kg_s: cal.c2_kg_s.sd,
            ..*cfg
        },
        Hammer {
            c2_kg_s: cal.c2_kg_s.value,
            ..*hammer
        },
    )
}

/// The self-calibration of a file's calibration stretch `log`.
fn calibrate_log(
    log: crate::condition::Log,
    path: &Path,
    cfg: &AnalysisConfig,
    hammer: &Hammer,
) -> Result<selfcal::FileCalibration, FileError> {
    let analysis = |error| FileError::Analysis {
        path: path.to_path_buf(),
        error,
    };
    let raw = AnalysisConfig {
        hammer_zero_psi: 0.0,
        hammer_gain: 1.0,
        ..*cfg
    };
    // The strikes' starts are all the fit needs: the detection alone, not the strikes' analysis.
    let t0: Vec<usize> = crate::detect::detect_strikes(&log.pv_psig, &log.ph_psig, log.dt_s, &raw)
        .map_err(analysis)?
        .iter()
        .map(|d| d.i0)
        .collect();
    let templates = selfcal::Templates::paper().map_err(analysis)?;
    let sc = cfg.self_calibration;
    let c2_known = (!sc.fit_c2).then_some(hammer.c2_kg_s);
    let fit = selfcal::fit(&log.ph_psig, log.dt_s, &t0, templates, c2_known);
    let exact = |value| selfcal::Estimate { value, sd: 0.0 };
    let (zero, gain, c2) = match &fit {
        Some(f) => (
            if sc.fit_gauge {
                f.hammer_zero_psi
            } else {
                exact(cfg.hammer_zero_psi)
            },
            if sc.fit_gauge {
                f.hammer_gain
            } else {
                exact(cfg.hammer_gain)
            },
            if !sc.fit_c2 {
                exact(hammer.c2_kg_s)
            } else if f.c2_at_bound {
                // A bound, not a fit: its value, with half of it as the uncertainty.
                selfcal::Estimate {
                    value: f.c2_kg_s.value,
                    sd: 0.5 * f.c2_kg_s.value,
                }
            } else {
                f.c2_kg_s
            },
        ),
        None => (
            exact(cfg.hammer_zero_psi),
            exact(cfg.hammer_gain),
            exact(hammer.c2_kg_s),
        ),
    };
    Ok(selfcal::FileCalibration {
        fit,
        hammer_zero_psi: zero,
        hammer_gain: gain,
        c2_kg_s: c2,
        strikes_seen: t0.len(),
    })
}

/// [`analyze_file`] with the zero and `c_2` as given.
fn analyze_file_as_set(
    path: &Path,
    channels: &Channels,
    cfg: &AnalysisConfig,
    hammer: &Hammer,
    exec: Exec<'_>,
    observer: &dyn Observer,
) -> Result<FilePartial, FileError> {
    match (cfg.norm, exec) {
        (Norm::Global, _) => {
            let magnitudes = match second_pass(path, channels, cfg, hammer, exec, observer, None)? {
                Pass::Settled(p) => return Ok(p),
                Pass::Rerun { magnitudes, .. } => magnitudes,
            };
            let size = std::fs::metadata(path).map_or(0, |m| m.len());
            let Some(magnitudes) = magnitudes else {
                observer.more(2 * size);
                let p = analyze_file_with_first_pass(path, channels, cfg, hammer, exec, observer)?;
                return Ok(FilePartial {
                    reads: p.reads + 1,
                    ..p
                });
            };
            observer.more(size);
            let scales = vec![Scales::from_global(magnitudes)];
            let p = second_pass(path, channels, cfg, hammer, exec, observer, Some(scales))?;
            Ok(FilePartial {
                reads: 2,
                ..settled(path, p)?
            })
        }
        (Norm::Trailing { .. }, Exec::Pool(_)) => {
            analyze_file_with_first_pass(path, channels, cfg, hammer, exec, observer)
        }
        (Norm::Trailing { .. }, _) => settled(
            path,
            second_pass(path, channels, cfg, hammer, exec, observer, None)?,
        ),
    }
}

/// A first pass for the magnitudes, then the analysing pass: what [`analyze_file`] does when a
/// single pass cannot settle the normalisation, and its reference in the tests.
///
/// The first pass reads the vent channel alone. Its vent samples are those of the full read, so
/// its scales are too, wherever both reads end alike (at the end, or at the same read error).
/// When the second pass ends otherwise (an error in another channel, which the first pass did
/// not decode) or fails, or the first pass fails, the file is analysed again with a first pass
/// over every channel: the result is always that of two full reads. Passes repeated after a
/// second pass are not shown to `observer`.
pub fn analyze_file_with_first_pass(
    path: &Path,
    channels: &Channels,
    cfg: &AnalysisConfig,
    hammer: &Hammer,
    exec: Exec<'_>,
    observer: &dyn Observer,
) -> Result<FilePartial, FileError> {
    let mut quiet: &dyn Observer = observer;
    let mut reads = 1;
    if let Ok((scales, end)) = scan(path, channels, cfg, observer, true, exec) {
        reads += 1;
        let partial = second_pass(path, channels, cfg, hammer, exec, observer, Some(scales))
            .and_then(|p| settled(path, p));
        if let Ok(p) = partial {
            let ended = ReadEnd {
                samples: p.samples,
                by_error: p.error.is_some(),
            };
            if ended == end {
                return Ok(FilePartial { reads, ..p });
            }
        }
        quiet = &();
    }
    let (scales, _) = scan(path, channels, cfg, quiet, false, exec)?;
    let p = second_pass(path, channels, cfg, hammer, exec, quiet, Some(scales))?;
    Ok(FilePartial {
        reads: reads + 2,
        ..settled(path, p)?
    })
}

/// The result of a pass given the scales (or with a trailing window), which always settles.
fn settled(path: &Path, p: Pass<FilePartial>) -> Result<FilePartial, FileError> {
    p.settled().ok_or_else(|| FileError::Analysis {
        path: path.to_path_buf(),
        error: AnalyzeError::Misuse("a pass with its scales given did not settle"),
    })
}

/// Set `c` reading for `exec`: decoding threads and block length.
fn read_for(c: &mut Conditioner, exec: Exec<'_>) {
    match exec {
        Exec::Pool(pool) => {
            c.set_decode_threads(pool.current_num_threads());
            c.set_block_len(POOL_BLOCK_SAMPLES);
        }
        Exec::Serial | Exec::Live => c.set_decode_threads(1),
    }
}

/// The analysing pass of [`analyze_file`], with the first pass's scales if there is one.
fn second_pass(
    path: &Path,
    channels: &Channels,
    cfg: &AnalysisConfig,
    hammer: &Hammer,
    exec: Exec<'_>,
    observer: &dyn Observer,
    scales: Option<Vec<Scales>>,
) -> Result<Pass<FilePartial>, FileError> {
    let mut c = Conditioner::open(path, channels)?;
    c.set_gauges(cfg);
    read_for(&mut c, exec);
    let d =
        Driver::new(c.dt_s(), cfg, hammer, c.has_load_cell(), exec, scales).map_err(|error| {
            FileError::Analysis {
                path: path.to_path_buf(),
                error,
            }
        })?;
    drive(c, d, observer, |_, _, _| {})
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The first pass on a pool (parts scanned out of order on 1–3 threads) gives the serial
    /// pass's scales exactly, on the committed 50 kHz log with its many parts.
    #[test]
    fn first_pass_scales_are_the_same_on_a_pool() {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../testdata/lc50k.mcap");
        let ch = Channels::default();
        let cfg = AnalysisConfig::default();
        let serial = scan(&path, &ch, &cfg, &(), true, Exec::Serial).unwrap();
        assert!(!serial.0.is_empty() && !serial.1.by_error);
        for threads in 1..=3 {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            let pooled = scan(&path, &ch, &cfg, &(), true, Exec::Pool(&pool)).unwrap();
            assert_eq!(pooled, serial, "{threads} threads");
        }
        // And on the full read.
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(2)
            .build()
            .unwrap();
        let full = scan(&path, &ch, &cfg, &(), false, Exec::Pool(&pool)).unwrap();
        assert_eq!(full, serial);
    }
}
