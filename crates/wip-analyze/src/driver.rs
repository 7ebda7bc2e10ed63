//! The streaming driver: conditioned samples in, finished strikes out, with bounded memory.
//!
//! Words: a **segment** is a stretch of samples on one clock (a long gap starts a new one, see
//! [`crate::condition`]); a **piece** is a unit of work: the samples whose `p_h` peaks it owns,
//! with the detector's look-back before and look-ahead after them. Pieces are cut at fixed
//! sample indices (a function of the sample rate and [`Exec`] only), so the output does not
//! depend on how the samples arrive.
//!
//! [`Exec::Serial`] analyses each piece as soon as it is complete, on the caller's thread, with
//! one detector that carries its trailing normalisation along (a live source needs nothing
//! more). [`Exec::Pool`] sends the pieces to a thread pool, at most `threads` in flight, and
//! takes the results back in piece order; every piece's detector then needs the first pass's
//! magnitudes ([`Driver::new`]'s `scales`). Both give exactly [`crate::record::analyze_log`]'s
//! records (tested), and the same records for any number of threads.
//!
//! [`crate::file::analyze_file`] runs a file through the driver: once under the global
//! normalisation where that settles, else with a first pass.

use std::collections::BTreeMap;
use std::sync::mpsc;

use crate::condition::{Conditioned, Conditioner};
use crate::config::{AnalysisConfig, Norm};
use crate::detect::{Detector, Held, Scales, Speculation, Verdict};
use crate::record::{analyze_part, Analysed, Pending, StrikeRecord, Strikes};
use crate::run::FilePartial;
use crate::shoot::Hammer;
use crate::{AnalyzeError, FileError};

/// Where the pieces are analysed.
#[derive(Clone, Copy)]
pub enum Exec<'p> {
    /// On the caller's thread, each piece as soon as its samples are in.
    Serial,
    /// Serial, with the smallest pieces ([`LIVE_PIECE_S`] of log): a strike comes out once the
    /// samples up to its `p_h` peak plus the detector's look-ahead (about 0.6 s) and at most one
    /// piece more have arrived, under 1 s of log after its `t0`. Each piece re-reads the
    /// look-back and look-ahead, so this costs more computation than [`Exec::Serial`]; for a
    /// live source that is a few percent of one core.
    Live,
    /// On a thread pool, pieces of about 2^17 samples. A pool of one thread analyses them on
    /// the caller's thread, between reads: one thread at work, as `--threads 1` asks.
    Pool(&'p rayon::ThreadPool),
}

/// Told about the driver's progress; every method has an empty default. `()` ignores all.
pub trait Observer: Sync {
    /// Bytes of a file read.
    fn bytes(&self, _n: u64) {}
    /// `n` more bytes are to be read than announced: a pass had to be repeated.
    fn more(&self, _n: u64) {}
    /// Samples analysed.
    fn samples(&self, _n: u64) {}
}

impl Observer for () {}

/// How a single pass under [`Norm::Global`] ended: settled, with its result, or to be run again.
///
/// A single pass ([`Driver::new`] without scales) normalises each piece by the magnitudes of the
/// pieces before it and its own; at the end every piece is checked against the whole log's
/// magnitudes. When some piece's detections could differ, the pass does not settle.
#[derive(Debug, Clone, PartialEq)]
pub enum Pass<T> {
    /// Every piece's detections are the whole log's: the result.
    Settled(T),
    /// `pieces` of `of` pieces were normalised by magnitudes that the whole log's could change.
    /// At the end of the log, `magnitudes` are the whole log's (what a first pass would give,
    /// [`crate::detect::Scales::from_global`]): the log is to be analysed again with them.
    /// Before the end (`None`) the pass gave up early, as the magnitudes seen already changed a
    /// piece ([`Driver::give_up_early`]): the log needs a first pass.
    Rerun {
        pieces: usize,
        of: usize,
        magnitudes: Option<(f64, f64)>,
    },
}

impl<T> Pass<T> {
    /// The result of a pass that cannot be unsettled (scales given, or a trailing window).
    pub fn settled(self) -> Option<T> {
        match self {
            Pass::Settled(t) => Some(t),
            Pass::Rerun { .. } => None,
        }
    }
}

/// Samples per block the reader cuts for a pool ([`wip_telemetry::BlockSource::set_block_len`]):
/// at 1 kHz the profile's 50-sample blocks cost about a tenth of the CPU time of a 1-hour CSV in
/// hand-offs through the conditioning. The serial path keeps the profile's blocks (at least 3
/// samples), so the tests that hold the pool to the serial path also hold the results to the
/// block length. (An MCAP file's blocks are cut at the profile's length either way.)
pub(crate) const POOL_BLOCK_SAMPLES: usize = 4096;

/// Log a live piece owns, s.
pub const LIVE_PIECE_S: f64 = 0.1;

/// Samples a serial piece owns: twice the overlap that consecutive pieces share, so at most a
/// third of the work is repeated, and at least 4096.
fn serial_piece_len(det: &Detector) -> usize {
    (2 * (det.look_back() + det.look_ahead())).max(4096)
}

/// Samples a pool piece owns: about 2^17, and at least 6 times the overlap.
fn pool_piece_len(det: &Detector) -> usize {
    (1usize << 17).max(6 * (det.look_back() + det.look_ahead()))
}

/// One piece, owning its samples.
struct Piece {
    seq: usize,
    segment: usize,
    t_start_s: f64,
    data: Held,
    at_end: bool,
    own: std::ops::Range<usize>,
}

/// A piece's strikes, and what its detector speculated ([`Detector::speculation`]).
type PieceOut = (Result<Vec<Analysed>, AnalyzeError>, Option<Speculation>);
type PieceResult = (usize, PieceOut);

/// The current segment: its samples not yet handed out, and its detector.
struct Segment {
    index: usize,
    t_start_s: f64,
    det: Detector,
    held: Held,
    next_own: usize,
}

/// Pieces out on a pool and their results, put back in order.
struct InFlight<'p> {
    pool: &'p rayon::ThreadPool,
    tx: mpsc::Sender<PieceResult>,
    rx: mpsc::Receiver<PieceResult>,
    /// Finished pieces not yet taken, with their segment.
    done: BTreeMap<usize, PieceOut>,
    segment_of: BTreeMap<usize, usize>,
    count: usize,
    max: usize,
}

impl InFlight<'_> {
    /// Wait for the next piece to finish and keep its result; `false` if no worker is left to
    /// send one.
    fn receive(&mut self) -> bool {
        match self.rx.recv() {
            Ok((k, r)) => {
                self.count -= 1;
                self.done.insert(k, r);
                true
            }
            Err(_) => false,
        }
    }
}

/// The streaming analysis of one file (or live source): push conditioned items, read the
/// strikes as they are finished, [`Driver::finish`] at the end.
pub struct Driver<'p> {
    cfg: AnalysisConfig,
    hammer: Hammer,
    dt_s: f64,
    with_load_cell: bool,
    /// Per segment, the first pass's magnitudes (needed by [`Norm::Global`], and by [`Exec::Pool`]).
    scales: Option<Vec<Scales>>,
    global: Option<Scales>,
    /// A detector for the non-overlap rule (it depends on the rate and the settings only).
    rules: Detector,
    piece_len: usize,
    segment: Option<Segment>,
    segments: usize,
    next_seq: usize,
    /// Next piece whose result is to be taken.
    next_take: usize,
    last_segment_taken: Option<usize>,
    pool: Option<InFlight<'p>>,
    strikes: Strikes,
    first_err: Option<AnalyzeError>,
    samples: u64,
    keep: bool,
    /// [`Norm::Global`] without a first pass: the largest magnitudes of the pieces taken so
    /// far, and what each piece speculated.
    speculative: bool,
    seen: (f64, f64),
    /// Per piece taken, in order: its segment, its strikes (windows kept) and what it
    /// speculated; accepted at [`Self::finish`].
    pending: Vec<(usize, Vec<Pending>, Option<Speculation>)>,
    /// The smallest [`Speculation::bounds`] of the pieces taken.
    bounds: (f64, f64),
    /// The single pass gave up ([`Self::give_up_early`]).
    gave_up: bool,
    give_up_early: bool,
    /// The magnitudes seen when the pending pieces were last checked exactly.
    checked: Option<(f64, f64)>,
}

impl<'p> Driver<'p> {
    /// A driver for samples every `dt_s`. `scales`: the first pass's magnitudes per segment
    /// ([`ScaleScan`]), required for [`Norm::Trailing`] on [`Exec::Pool`].
    ///
    /// [`Norm::Global`] without `scales` is a single pass: each piece is normalised by the
    /// largest magnitudes of the pieces before it and its own ([`Detector::speculate`]), and
    /// [`Self::finish`] checks every piece against the whole log's magnitudes (the first pass's
    /// scales exactly, since the pieces cover every sample). If one piece's candidates could
    /// differ, `finish` says [`Pass::Rerun`] with those magnitudes: the caller analyses the log
    /// again with them ([`crate::file::analyze_file`] does). The pieces' strikes
    /// are accepted (rule 5, numbering) at `finish`, once settled: a candidate that the whole
    /// log's magnitudes remove is dropped then ([`crate::detect::Verdict::Gone`]). So
    /// [`Self::records`] stays empty until then.
    pub fn new(
        dt_s: f64,
        cfg: &AnalysisConfig,
        hammer: &Hammer,
        with_load_cell: bool,
        exec: Exec<'p>,
        scales: Option<Vec<Scales>>,
    ) -> Result<Self, AnalyzeError> {
        if cfg.prominence_half_window_s.is_none() {
            return Err(AnalyzeError::Misuse(
                "streaming needs a bounded prominence search (prominence_half_window_s)",
            ));
        }
        let speculative = cfg.norm == Norm::Global && scales.is_none();
        let trailing = matches!(cfg.norm, Norm::Trailing { .. });
        if trailing && matches!(exec, Exec::Pool(_)) && scales.is_none() {
            return Err(AnalyzeError::Misuse(
                "the trailing normalisation on a thread pool needs the first pass's scales",
            ));
        }
        let rules = Detector::new(dt_s, cfg)?;
        let global = scales.as_ref().map(|all| {
            let mut g = Scales::default();
            for s in all {
                g.merge(s);
            }
            g
        });
        let (piece_len, pool) = match exec {
            Exec::Serial => (serial_piece_len(&rules), None),
            Exec::Live => (((LIVE_PIECE_S / dt_s).round() as usize).max(16), None),
            Exec::Pool(pool) => {
                let (tx, rx) = mpsc::channel();
                (
                    pool_piece_len(&rules),
                    Some(InFlight {
                        pool,
                        tx,
                        rx,
                        done: BTreeMap::new(),
                        segment_of: BTreeMap::new(),
                        count: 0,
                        // One per worker: the next piece's samples wait held meanwhile, and
                        // are cut as soon as a worker finishes (a piece queued on the pool as
                        // well would only cost its memory, some 10 MB at 50 kHz).
                        max: pool.current_num_threads(),
                    }),
                )
            }
        };
        Ok(Self {
            cfg: *cfg,
            hammer: *hammer,
            dt_s,
            with_load_cell,
            scales,
            global,
            rules,
            piece_len,
            segment: None,
            segments: 0,
            next_seq: 0,
            next_take: 0,
            last_segment_taken: None,
            pool,
            strikes: Strikes::default(),
            first_err: None,
            samples: 0,
            keep: true,
            speculative,
            seen: (0.0, 0.0),
            pending: Vec::new(),
            bounds: (f64::INFINITY, f64::INFINITY),
            gave_up: false,
            give_up_early: true,
            checked: None,
        })
    }

    /// Take one conditioned item; returns how many strikes it finished (read them with
    /// [`Self::records`]).
    pub fn push(&mut self, item: Conditioned) -> Result<usize, AnalyzeError> {
        let before = self.strikes.records.len();
        match item {
            Conditioned::Segment { t_start_s } => self.start_segment(t_start_s)?,
            Conditioned::Samples {
                pv_psig,
                ph_psig,
                f_lc_n,
            } => self.push_samples(&pv_psig, &ph_psig, f_lc_n.as_deref())?,
        }
        self.error()?;
        Ok(self.strikes.records.len() - before)
    }

    /// Whether the single pass has given up ([`Self::give_up_early`]): the rest of the input
    /// changes nothing, and [`Self::finish`] says [`Pass::Rerun`] without magnitudes.
    pub fn gave_up(&self) -> bool {
        self.gave_up
    }

    /// Start a new segment at `t_start_s` (the first samples need one too).
    pub fn start_segment(&mut self, t_start_s: f64) -> Result<(), AnalyzeError> {
        self.close_segment();
        let mut det = Detector::new(self.dt_s, &self.cfg)?;
        if let Some(g) = &self.global {
            det.set_global(g);
        }
        // Only the trailing window reads the per-block magnitudes; without them each piece's
        // detector clone stays small.
        if matches!(self.cfg.norm, Norm::Trailing { .. }) {
            if let Some(s) = self.scales.as_ref().and_then(|s| s.get(self.segments)) {
                det.set_scales(s.clone());
            }
        }
        // The held samples grow to a piece and its overlap: reserved at once, so that every
        // segment's buffers are of the sizes the pieces then reuse (buffers grown by doubling
        // leave free blocks of every size behind them in the heap).
        let held = Held::with_capacity(self.with_load_cell, self.held_cap(&det));
        self.segment = Some(Segment {
            index: self.segments,
            t_start_s,
            det,
            held,
            next_own: 0,
        });
        self.segments += 1;
        Ok(())
    }

    /// Append samples to the current segment (same length in every channel; `lc` iff the
    /// driver was built with a load cell).
    pub fn push_samples(
        &mut self,
        pv: &[f64],
        ph: &[f64],
        lc: Option<&[f64]>,
    ) -> Result<(), AnalyzeError> {
        let n = pv.len();
        if ph.len() != n || lc.is_some_and(|l| l.len() != n) || lc.is_some() != self.with_load_cell
        {
            return Err(AnalyzeError::LengthMismatch {
                expected: n,
                got: ph.len(),
            });
        }
        if self.segment.is_none() {
            self.start_segment(0.0)?;
        }
        if let Some(seg) = self.segment.as_mut() {
            seg.held.push(pv, ph, lc);
        }
        self.samples += n as u64;
        while let Some(p) = self.cut(false) {
            self.dispatch(p);
        }
        Ok(())
    }

    /// The next piece of the current segment if enough samples have arrived (or all that remain
    /// at the end).
    fn cut(&mut self, at_end: bool) -> Option<Piece> {
        let seg = self.segment.as_ref()?;
        let (la, lb) = (seg.det.look_ahead(), seg.det.look_back());
        let end = seg.held.end();
        let next_own = seg.next_own;
        let own_end = if at_end {
            if end <= next_own {
                return None;
            }
            end
        } else if end >= next_own + self.piece_len + la {
            next_own + self.piece_len
        } else {
            return None;
        };
        // A pool's piece is cut once a worker is free for it: until then its samples stay
        // held, and the memory of a piece waiting is the memory of a worker's piece finished.
        self.wait_for_worker();
        // The piece takes the held samples; the look-back of the next piece and what follows
        // stay held, in a buffer large enough for the next piece (the last piece leaves none).
        let cap = if at_end {
            0
        } else {
            self.held_cap(&self.segment.as_ref()?.det)
        };
        let seg = self.segment.as_mut()?;
        let data = seg.held.split(
            if at_end { end } else { own_end + la },
            own_end.saturating_sub(lb),
            cap,
        );
        let piece = Piece {
            seq: self.next_seq,
            segment: seg.index,
            t_start_s: seg.t_start_s,
            data,
            at_end,
            own: next_own..own_end,
        };
        self.next_seq += 1;
        seg.next_own = own_end;
        Some(piece)
    }

    /// What a segment's held samples grow to before a piece is cut: the piece, its overlap and
    /// one block of up to [`POOL_BLOCK_SAMPLES`] (a longer push, a gap's fill, grows the buffer).
    fn held_cap(&self, det: &Detector) -> usize {
        det.look_back() + self.piece_len + det.look_ahead() + POOL_BLOCK_SAMPLES
    }

    /// With a pool: wait until fewer pieces than workers are out.
    fn wait_for_worker(&mut self) {
        let Some(fl) = self.pool.as_mut() else {
            return;
        };
        while fl.count >= fl.max && fl.receive() {}
    }

    /// Analyse a piece now (serial) or send it to the pool.
    fn dispatch(&mut self, p: Piece) {
        let Some(seg) = self.segment.as_mut() else {
            return;
        };
        match self.pool.as_mut() {
            None => {
                if self.speculative {
                    seg.det.speculate(self.seen);
                }
                let part = p.data.part(p.data.end(), p.at_end);
                let res = analyze_part(&mut seg.det, &self.hammer, &part, p.own, p.t_start_s);
                seg.det.forget_before(seg.held.g0);
                let spec = seg.det.take_speculation();
                self.take(p.seq, p.segment, (res, spec));
            }
            Some(fl) => {
                fl.count += 1;
                fl.segment_of.insert(p.seq, p.segment);
                let tx = fl.tx.clone();
                let mut det = seg.det.clone();
                if self.speculative {
                    det.speculate(self.seen);
                }
                let hammer = self.hammer;
                let job = move || {
                    let part = p.data.part(p.data.end(), p.at_end);
                    let res = analyze_part(&mut det, &hammer, &part, p.own, p.t_start_s);
                    // The samples are freed before the driver hears of the result, so the next
                    // piece it cuts can take their memory.
                    drop(p.data);
                    let _ = tx.send((p.seq, (res, det.take_speculation())));
                };
                // A pool of one analyses on this thread: the same pieces, one thread at work.
                if fl.pool.current_num_threads() == 1 {
                    job();
                } else {
                    fl.pool.spawn(job);
                }
                self.drain(false);
            }
        }
    }

    /// Take the pool's finished pieces that are next in order; with `all`, wait for every piece.
    fn drain(&mut self, all: bool) {
        loop {
            let Some(fl) = self.pool.as_mut() else {
                return;
            };
            while let Ok((k, r)) = fl.rx.try_recv() {
                fl.count -= 1;
                fl.done.insert(k, r);
            }
            if all && fl.count > 0 && !fl.done.contains_key(&self.next_take) {
                if !fl.receive() {
                    return;
                }
                continue;
            }
            let Some(res) = fl.done.remove(&self.next_take) else {
                return;
            };
            let segment = fl.segment_of.remove(&self.next_take).unwrap_or(0);
            let seq = self.next_take;
            self.take(seq, segment, res);
        }
    }

    /// The analysed strikes of piece `seq`, in order: the non-overlap rule and the numbering.
    fn take(&mut self, seq: usize, segment: usize, (res, spec): PieceOut) {
        debug_assert_eq!(seq, self.next_take);
        if let Some(s) = &spec {
            self.seen = (self.seen.0.max(s.own.0), self.seen.1.max(s.own.1));
            let b = s.bounds(&self.cfg);
            self.bounds = (self.bounds.0.min(b.0), self.bounds.1.min(b.1));
        }
        self.next_take = seq + 1;
        let a = match res {
            Ok(a) => a,
            Err(e) => {
                self.first_err.get_or_insert(e);
                return;
            }
        };
        if !self.speculative {
            self.segment_taken(segment);
            self.strikes.accept(&self.rules, a);
            return;
        }
        // Accepted at the end, once the whole log's magnitudes have settled the candidates.
        let held = self.strikes.hold(a);
        self.pending.push((segment, held, spec));
        // The bounds are about right; when the magnitudes seen pass them, the exact verdicts
        // under those magnitudes decide (once per new magnitude).
        let seen = self.seen;
        if self.give_up_early
            && (seen.0 > self.bounds.0 || seen.1 > self.bounds.1)
            && self.checked != Some(seen)
        {
            self.checked = Some(seen);
            let cfg = self.cfg;
            self.gave_up = self
                .pending
                .iter()
                .filter_map(|(_, _, s)| s.as_ref())
                .any(|s| s.verdicts(&cfg, seen).is_none());
        }
    }

    /// Piece order crossed into `segment`: the non-overlap rule starts afresh at a new one.
    fn segment_taken(&mut self, segment: usize) {
        if self.last_segment_taken.is_some_and(|s| s != segment) {
            self.strikes.next_segment();
        }
        self.last_segment_taken = Some(segment);
    }

    fn close_segment(&mut self) {
        while let Some(p) = self.cut(true) {
            self.dispatch(p);
        }
        self.segment = None;
    }

    fn error(&mut self) -> Result<(), AnalyzeError> {
        match self.first_err.take() {
            Some(e) => Err(e),
            None => Ok(()),
        }
    }

    /// The strikes finished so far, in order (abnormal ones without `E|L_int`, which needs the
    /// whole run's mean `L_int`).
    pub fn records(&self) -> &[StrikeRecord] {
        &self.strikes.records
    }

    /// Samples pushed so far.
    pub fn samples(&self) -> u64 {
        self.samples
    }

    /// The strikes so far with the abnormal strikes' windows (for a provisional `E|L_int`).
    pub fn strikes(&self) -> &Strikes {
        &self.strikes
    }

    /// Whether finished strikes are kept for [`Self::finish`] (the default), or dropped by
    /// [`drive`] once its callback has seen them, for a live consumer that needs bounded memory.
    pub fn keep_strikes(&mut self, keep: bool) {
        self.keep = keep;
    }

    /// Whether a single pass gives up as soon as the magnitudes seen change a piece taken
    /// earlier beyond what it knows (the default): the whole log's magnitudes, at least as
    /// large, are likely to as well, and the first pass is cheaper than a pass that cannot
    /// settle. Without, it runs to the end (and [`Self::finish`] says whether it settled).
    pub fn give_up_early(&mut self, yes: bool) {
        self.give_up_early = yes;
    }

    /// Samples held now (the bounded state of the serial driver).
    pub fn buffered(&self) -> usize {
        self.segment.as_ref().map_or(0, |s| s.held.pv.len())
    }

    /// The end of the input: the last strikes, or why the pass is to be run again.
    pub fn finish(mut self) -> Result<Pass<Strikes>, AnalyzeError> {
        if self.gave_up {
            return Ok(Pass::Rerun {
                pieces: 1,
                of: self.pending.len(),
                magnitudes: None,
            });
        }
        self.close_segment();
        self.drain(true);
        self.error()?;
        if self.speculative {
            let pending = std::mem::take(&mut self.pending);
            let of = pending.len();
            let mut settled = Vec::with_capacity(of);
            let mut unsettled = 0;
            for (segment, held, spec) in pending {
                let verdicts = match &spec {
                    Some(s) => s.verdicts(&self.cfg, self.seen),
                    None => Some(vec![Verdict::Same; held.len()]),
                };
                let kept: Option<Vec<Pending>> = match verdicts {
                    Some(v) if v.len() == held.len() => held
                        .into_iter()
                        .zip(v)
                        .filter_map(|(p, v)| match v {
                            Verdict::Same => Some(Some(p)),
                            Verdict::Gone => None,
                            Verdict::Alternative => Some(p.alternative.map(|a| *a)),
                            // Not in a list of verdicts; the piece is unsettled.
                            Verdict::Changed => Some(None),
                        })
                        .collect(),
                    _ => None,
                };
                match kept {
                    Some(kept) => settled.push((segment, kept)),
                    None => unsettled += 1,
                }
            }
            if unsettled > 0 {
                return Ok(Pass::Rerun {
                    pieces: unsettled,
                    of,
                    magnitudes: Some(self.seen),
                });
            }
            for (segment, held) in settled {
                self.segment_taken(segment);
                self.strikes.accept_held(&self.rules, held);
            }
        }
        Ok(Pass::Settled(std::mem::take(&mut self.strikes)))
    }
}

impl Drop for Driver<'_> {
    /// Pieces still on the pool hold nothing of the driver's, but wait for them so that a
    /// dropped driver leaves no work behind.
    fn drop(&mut self) {
        if let Some(fl) = self.pool.as_mut() {
            while fl.count > 0 {
                if fl.rx.recv().is_err() {
                    break;
                }
                fl.count -= 1;
            }
        }
    }
}

/// Feed a conditioned source through a driver to its end; `on_strikes` sees each batch of newly
/// finished strikes as it comes (the last ones at the end of the input), with all the strikes so
/// far and the conditioner (for its reports). A read error after some samples ends the input and
/// is kept in the result. A single pass that gives up stops reading ([`Pass::Rerun`]).
pub fn drive(
    mut c: Conditioner,
    mut d: Driver<'_>,
    observer: &dyn Observer,
    mut on_strikes: impl FnMut(&[StrikeRecord], &Strikes, &Conditioner),
) -> Result<Pass<FilePartial>, FileError> {
    let path = c.path().to_path_buf();
    let analysis = |error| FileError::Analysis {
        path: path.clone(),
        error,
    };
    let rate_hz = c.rate_hz();
    let dt = c.dt_s();
    let (mut first_t, mut last_t) = (None::<f64>, 0.0f64);
    let mut seg_t0 = 0.0;
    let mut seg_len = 0usize;
    let mut last_bytes = 0;
    let mut read_error = None;
    loop {
        let item = match c.next() {
            Ok(Some(item)) => item,
            Ok(None) => break,
            Err(e) => {
                read_error = Some(e);
                break;
            }
        };
        let b = c.bytes_read();
        observer.bytes(b.saturating_sub(last_bytes));
        last_bytes = b;
        match &item {
            Conditioned::Segment { t_start_s } => {
                seg_t0 = *t_start_s;
                seg_len = 0;
                first_t.get_or_insert(*t_start_s);
            }
            Conditioned::Samples { pv_psig, .. } => {
                let n = pv_psig.len();
                if n > 0 {
                    last_t = seg_t0 + (seg_len + n - 1) as f64 * dt;
                }
                seg_len += n;
                observer.samples(n as u64);
            }
        }
        let before = d.records().len();
        if d.push(item).map_err(analysis)? > 0 {
            on_strikes(&d.records()[before..], d.strikes(), &c);
            if !d.keep {
                d.strikes.forget();
            }
        }
        if d.gave_up() {
            break;
        }
    }
    let samples = d.samples();
    let before = d.records().len();
    let strikes = match d.finish().map_err(analysis)? {
        Pass::Settled(s) => s,
        Pass::Rerun {
            pieces,
            of,
            magnitudes,
        } => {
            return Ok(Pass::Rerun {
                pieces,
                of,
                magnitudes,
            })
        }
    };
    if strikes.records.len() > before {
        on_strikes(&strikes.records[before..], &strikes, &c);
    }
    Ok(Pass::Settled(FilePartial {
        path,
        strikes,
        rate_hz,
        samples,
        span_s: first_t.map_or(0.0, |f| (last_t - f).max(0.0)),
        has_load_cell: c.has_load_cell(),
        read: c.read_report().clone(),
        conditioning: c.report(),
        error: read_error,
        reads: 1,
        calibration: None,
    }))
}
