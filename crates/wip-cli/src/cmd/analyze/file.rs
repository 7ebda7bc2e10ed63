//! One telemetry file through the analysis: two streaming passes, the second split into pieces
//! analysed in parallel.
//!
//! * Reading: the vent, hammer and (if present) load-cell channels, converted to psig and N.
//!   Gaps up to [`MAX_FILL_S`] are filled with NaN samples (dropouts; a strike touching one is
//!   "missed" or abnormal), so sample indices stay on the time grid. A longer gap ends a
//!   *segment*: the samples after it are analysed as a new stretch with its own clock origin.
//! * Pass 1 ([`ScaleScan`]): the vent derivatives' magnitudes for the normalisation.
//! * Pass 2: the samples are cut into pieces of a fixed length (a function of the sample rate
//!   only), each with the detector's look-back and look-ahead around it, and analysed on the
//!   thread pool. Results are put back in piece order, so the output does not depend on the
//!   number of threads; the pieces give exactly the whole-array result (`wip-analyze`'s tests).
//!   At most `threads + 1` pieces are in flight, so memory is bounded.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::mpsc;

use anyhow::{bail, Context, Result};
use wip_analyze::config::AnalysisConfig;
use wip_analyze::detect::{Detector, Held, Scales};
use wip_analyze::record::{analyse_part, Analysed, ScaleScan};
use wip_analyze::shoot::Hammer;

use super::manifest::{ChannelMap, Channels};
use super::progress::Progress;
use crate::io::open_telemetry;
use crate::io::telemetry::{BlockSource, ReadReport, Role};
use crate::io::units::{si_factor, Quantity, PA_PER_PSI};

/// Longest gap filled with NaN samples; a longer one starts a new segment.
pub const MAX_FILL_S: f64 = 10.0;

/// And never more NaN samples than this for one gap (a hostile period cannot make the fill
/// allocate without bound).
pub const MAX_FILL_SAMPLES: usize = 1 << 20;

/// Sample rates the analysis accepts, Hz (SPEC: 1 to 50 kHz; a margin either side).
pub const RATE_RANGE_HZ: (f64, f64) = (10.0, 1.0e6);

/// Longest run of dropouts in one channel that is bridged by linear interpolation.
pub const BRIDGE_MAX: usize = 2;

/// Bridge the short NaN runs of `x` that have a valid sample on each side (`before`: the last
/// sample already handed out, if valid); the last [`BRIDGE_MAX`] samples are left for later.
/// Returns how many samples were filled.
fn bridge(x: &mut [f64], before: &mut Option<f64>) -> u64 {
    let n = x.len();
    let mut filled = 0;
    let mut i = 0;
    while i < n {
        if !x[i].is_nan() {
            i += 1;
            continue;
        }
        let start = i;
        while i < n && x[i].is_nan() {
            i += 1;
        }
        let len = i - start;
        let left = if start == 0 {
            *before
        } else {
            Some(x[start - 1])
        };
        if let (Some(a), true) = (left, i < n && len <= BRIDGE_MAX) {
            let b = x[i];
            for k in 0..len {
                x[start + k] = a + (b - a) * (k + 1) as f64 / (len + 1) as f64;
            }
            filled += len as u64;
        }
    }
    filled
}

/// A pressure (psig) or force (N) beyond this is no reading but a glitch, and is read as a
/// dropout: one 1e308 sample would otherwise swamp the running sums of the smoothing.
pub const IMPLAUSIBLE: f64 = 1e7;

/// This many gaps in a row, each after at most two samples, are a change of the sample rate.
const RATE_CHANGE_GAPS: usize = 8;

/// Samples per piece of pass 2 (own range): about 2^17, and at least 4 times the overlap.
fn piece_len(det: &Detector) -> usize {
    (1usize << 17).max(4 * (det.look_back() + det.look_ahead()))
}

/// Samples of one segment as they arrive.
enum Chunk {
    Data {
        pv: Vec<f64>,
        ph: Vec<f64>,
        lc: Option<Vec<f64>>,
    },
    /// A new segment starts at this time (s on the log's clock).
    Segment { t_start_s: f64 },
}

/// Channel indices and unit conversions of a file.
struct Reader {
    path: PathBuf,
    src: Box<dyn BlockSource>,
    /// Consecutive gaps, each after a short block (a rate change).
    short_gaps: usize,
    /// Samples beyond [`IMPLAUSIBLE`], read as dropouts.
    implausible: u64,
    /// Bridging: samples held back per channel, the last valid one handed out, the count.
    held: [Vec<f64>; 3],
    last_valid: [Option<f64>; 3],
    bridged: u64,
    deferred_err: Option<anyhow::Error>,
    deferred_seg: Option<Chunk>,
    idx: [Option<usize>; 3],
    conv: [(f64, f64); 3],
    period_ns: i64,
    next_ns: Option<i64>,
    pending: Option<crate::io::telemetry::Block>,
}

fn channel(
    src: &dyn BlockSource,
    role: Role,
    map: Option<&ChannelMap>,
    optional: bool,
) -> Result<(Option<usize>, (f64, f64))> {
    let h = src.header();
    let i = match h.role_index(role, map.and_then(|m| m.name.as_deref())) {
        Ok(i) => i,
        Err(_) if optional && map.is_none() => return Ok((None, (1.0, 0.0))),
        Err(e) => return Err(e),
    };
    let unit = map
        .and_then(|m| m.unit.as_deref())
        .unwrap_or(h.channels[i].unit.as_str());
    let (q, scale, offset) = si_factor(unit)
        .with_context(|| format!("{} channel `{}`", role.label(), h.channels[i].name))?;
    let want = if role == Role::Load {
        Quantity::Force
    } else {
        Quantity::Pressure
    };
    if q != want {
        bail!(
            "{} channel `{}` has unit `{unit}`, not a {}",
            role.label(),
            h.channels[i].name,
            if want == Quantity::Force {
                "force"
            } else {
                "pressure"
            }
        );
    }
    // To psig (pressures) or N (force): (x + offset) * scale [/ Pa per psi].
    let to_user = if want == Quantity::Pressure {
        scale / PA_PER_PSI
    } else {
        scale
    };
    Ok((Some(i), (to_user, offset)))
}

impl Reader {
    fn open(path: &Path, ch: &Channels) -> Result<Self> {
        Self::open_range(path, ch, (None, None))
    }

    fn open_range(path: &Path, ch: &Channels, range_s: (Option<f64>, Option<f64>)) -> Result<Self> {
        let src = open_telemetry(path, range_s)?;
        let at = || path.display().to_string();
        let (v, cv) =
            channel(src.as_ref(), Role::Vent, ch.vent.as_ref(), false).with_context(at)?;
        let (h, chh) =
            channel(src.as_ref(), Role::Hammer, ch.hammer.as_ref(), false).with_context(at)?;
        let (l, cl) = channel(src.as_ref(), Role::Load, ch.load.as_ref(), true).with_context(at)?;
        let period_ns = src.header().period_ns as i64;
        let rate = 1e9 / period_ns.max(1) as f64;
        if !(RATE_RANGE_HZ.0..=RATE_RANGE_HZ.1).contains(&rate) {
            bail!(
                "{}: sample rate {rate} Hz is outside what the analysis accepts ({} Hz to {} Hz)",
                path.display(),
                RATE_RANGE_HZ.0,
                RATE_RANGE_HZ.1
            );
        }
        Ok(Self {
            path: path.to_path_buf(),
            short_gaps: 0,
            implausible: 0,
            held: [Vec::new(), Vec::new(), Vec::new()],
            last_valid: [None; 3],
            bridged: 0,
            deferred_err: None,
            deferred_seg: None,
            src,
            idx: [v, h, l],
            conv: [cv, chh, cl],
            period_ns,
            next_ns: None,
            pending: None,
        })
    }

    fn rate_hz(&self) -> f64 {
        1e9 / self.period_ns as f64
    }

    fn has_load(&self) -> bool {
        self.idx[2].is_some()
    }

    /// To psig / N; a value beyond [`IMPLAUSIBLE`] becomes a dropout (counted).
    fn convert(&mut self, k: usize, x: &[f64]) -> Vec<f64> {
        let (s, o) = self.conv[k];
        x.iter()
            .map(|v| {
                let u = (v + o) * s;
                if u.abs() > IMPLAUSIBLE {
                    self.implausible += 1;
                    f64::NAN
                } else {
                    u
                }
            })
            .collect()
    }

    /// The next chunk with isolated dropouts bridged: a run of at most [`BRIDGE_MAX`] NaN
    /// samples in one channel, with valid samples on both sides, is filled by linear
    /// interpolation (counted in `bridged`). The last [`BRIDGE_MAX`] samples of each chunk are
    /// held back until the next one shows what follows them.
    fn next(&mut self) -> Result<Option<Chunk>> {
        loop {
            let raw = match self.next_raw() {
                Ok(r) => r,
                Err(e) => {
                    // Deliver what is held first; the error comes on the next call.
                    if let Some(c) = self.flush_held() {
                        self.deferred_err = Some(e);
                        return Ok(Some(c));
                    }
                    return Err(e);
                }
            };
            match raw {
                Some(Chunk::Data { pv, ph, lc }) => {
                    let h = &mut self.held;
                    h[0].extend(pv);
                    h[1].extend(ph);
                    if let (Some(l), true) = (lc, self.idx[2].is_some()) {
                        h[2].extend(l);
                    }
                    let n = h[0].len();
                    if n <= BRIDGE_MAX {
                        continue;
                    }
                    for (ch, last) in h.iter_mut().zip(self.last_valid.iter_mut()) {
                        if !ch.is_empty() {
                            self.bridged += bridge(ch, last);
                        }
                    }
                    let keep = n - BRIDGE_MAX;
                    let mut take = |k: usize| -> Vec<f64> {
                        let rest = self.held[k].split_off(keep.min(self.held[k].len()));
                        let out = std::mem::replace(&mut self.held[k], rest);
                        if let Some(&v) = out.last() {
                            self.last_valid[k] = v.is_finite().then_some(v);
                        }
                        out
                    };
                    let (pv, ph) = (take(0), take(1));
                    let lc = self.idx[2].is_some().then(|| take(2));
                    return Ok(Some(Chunk::Data { pv, ph, lc }));
                }
                Some(seg @ Chunk::Segment { .. }) => {
                    if let Some(c) = self.flush_held() {
                        self.deferred_seg = Some(seg);
                        return Ok(Some(c));
                    }
                    self.last_valid = [None; 3];
                    return Ok(Some(seg));
                }
                None => return Ok(self.flush_held()),
            }
        }
    }

    /// The held samples, unbridged at their end (nothing follows them).
    fn flush_held(&mut self) -> Option<Chunk> {
        if self.held[0].is_empty() {
            return None;
        }
        let mut take = |k: usize| std::mem::take(&mut self.held[k]);
        let (pv, ph) = (take(0), take(1));
        let lc = take(2);
        let lc = self.idx[2].is_some().then_some(lc);
        Some(Chunk::Data { pv, ph, lc })
    }

    fn next_raw(&mut self) -> Result<Option<Chunk>> {
        if let Some(e) = self.deferred_err.take() {
            return Err(e);
        }
        if let Some(s) = self.deferred_seg.take() {
            self.last_valid = [None; 3];
            return Ok(Some(s));
        }
        let b = match self.pending.take() {
            Some(b) => b,
            None => match self.src.next_block()? {
                Some(b) => b,
                None => return Ok(None),
            },
        };
        match self.next_ns {
            None => {
                self.next_ns = Some(b.t0_ns);
                self.pending = Some(b);
                return Ok(Some(Chunk::Segment {
                    t_start_s: self.next_ns.unwrap_or(0) as f64 * 1e-9,
                }));
            }
            Some(next) if b.t0_ns > next => {
                let missing = ((b.t0_ns - next) as f64 / self.period_ns as f64).round() as usize;
                let t0 = b.t0_ns;
                self.short_gaps = if b.len() <= 2 { self.short_gaps + 1 } else { 0 };
                if self.short_gaps >= RATE_CHANGE_GAPS {
                    bail!(
                        "{}: the sample rate changes near t = {} s (from {} Hz to about {:.0} Hz): split the file at the change",
                        self.path.display(),
                        t0 as f64 * 1e-9,
                        self.rate_hz(),
                        self.rate_hz() / (missing + 1) as f64
                    );
                }
                self.pending = Some(b);
                if missing as f64 > MAX_FILL_S * self.rate_hz() || missing > MAX_FILL_SAMPLES {
                    self.next_ns = Some(t0);
                    return Ok(Some(Chunk::Segment {
                        t_start_s: t0 as f64 * 1e-9,
                    }));
                }
                self.next_ns = Some(t0);
                let nan = vec![f64::NAN; missing];
                return Ok(Some(Chunk::Data {
                    pv: nan.clone(),
                    ph: nan.clone(),
                    lc: self.has_load().then_some(nan),
                }));
            }
            Some(_) => {}
        }
        let n = b.len();
        self.next_ns = Some(b.t0_ns + n as i64 * self.period_ns);
        let mut col = |k: usize| self.idx[k].map(|i| self.convert(k, &b.values[i]));
        Ok(Some(Chunk::Data {
            pv: col(0).unwrap_or_default(),
            ph: col(1).unwrap_or_default(),
            lc: col(2),
        }))
    }

    fn report(&self) -> &ReadReport {
        self.src.report()
    }

    fn bytes_read(&self) -> u64 {
        self.src.bytes_read()
    }
}

/// A stretch of a log for drawing: time of its first sample, sample period, vent and hammer
/// pressure (psig), load-cell force (N). Gaps inside it are dropouts, as in the analysis; it
/// stops at a long gap.
pub fn read_range(path: &Path, ch: &Channels, from_s: f64, to_s: f64) -> Result<(f64, WholeLog)> {
    let r = Reader::open_range(path, ch, (Some(from_s), Some(to_s)))?;
    let (t0, log, _) = collect(r)?;
    Ok((t0.unwrap_or(from_s), log))
}

/// A log in memory: sample period, vent and hammer pressure (psig), load-cell force (N).
pub type WholeLog = (f64, Vec<f64>, Vec<f64>, Option<Vec<f64>>);

/// A whole (short) log in memory, for the load-cell calibration. A gap longer than
/// [`MAX_FILL_S`] is an error here.
pub fn read_whole(path: &Path, ch: &Channels) -> Result<WholeLog> {
    let (_, log, next) = collect(Reader::open(path, ch)?)?;
    if let Some(t) = next {
        bail!(
            "{}: a gap longer than {MAX_FILL_S} s before t = {t} s; split the file",
            path.display()
        );
    }
    Ok(log)
}

/// The first segment of a reader's samples: its start time, the samples, and the start of the
/// next segment if there is one.
fn collect(mut r: Reader) -> Result<(Option<f64>, WholeLog, Option<f64>)> {
    let dt = 1.0 / r.rate_hz();
    let (mut pv, mut ph, mut lc) = (Vec::new(), Vec::new(), r.has_load().then(Vec::new));
    let mut t0 = None;
    while let Some(c) = r.next()? {
        match c {
            Chunk::Segment { t_start_s } => {
                if t0.is_some() {
                    return Ok((t0, (dt, pv, ph, lc), Some(t_start_s)));
                }
                t0 = Some(t_start_s);
            }
            Chunk::Data {
                pv: v,
                ph: h,
                lc: l,
            } => {
                pv.extend(v);
                ph.extend(h);
                if let (Some(a), Some(b)) = (lc.as_mut(), l) {
                    a.extend(b);
                }
            }
        }
    }
    Ok((t0, (dt, pv, ph, lc), None))
}

/// A segment's analysed strikes, in order, and its detector (for the non-overlap rule).
pub struct SegmentOut {
    pub det: Detector,
    pub analysed: Vec<Analysed>,
}

/// What one file gives. `error`: reading stopped there; everything before it was analysed.
pub struct FileOut {
    pub error: Option<anyhow::Error>,
    /// Things the engineer should know (implausible values, a saturated gauge).
    pub warnings: Vec<String>,
    pub segments: Vec<SegmentOut>,
    pub rate_hz: f64,
    pub samples: u64,
    pub span_s: f64,
    pub report: ReadReport,
    pub has_load: bool,
}

/// Flat tops at the hammer pressure's maximum: runs of at least 3 equal samples at it.
#[derive(Default)]
struct Saturation {
    max: f64,
    runs: usize,
    run: usize,
}

impl Saturation {
    fn push(&mut self, ph: &[f64]) {
        for &v in ph {
            if v.is_nan() || v < self.max {
                self.run = 0;
                continue;
            }
            if v > self.max {
                (self.max, self.runs, self.run) = (v, 0, 1);
                continue;
            }
            self.run += 1;
            if self.run == 3 {
                self.runs += 1;
            }
        }
    }
}

/// Pass 1: the per-segment magnitudes, and warnings (implausible values, a saturated gauge).
fn scan(
    path: &Path,
    ch: &Channels,
    cfg: &AnalysisConfig,
    progress: &Progress,
) -> Result<(Vec<Scales>, Vec<String>)> {
    let mut r = Reader::open(path, ch)?;
    let dt = 1.0 / r.rate_hz();
    let mut out = Vec::new();
    let mut scan: Option<ScaleScan> = None;
    let mut last_bytes = 0;
    let mut sat = Saturation {
        max: f64::NEG_INFINITY,
        ..Default::default()
    };
    // A read error ends the pass; the second pass stops at the same place.
    while let Ok(Some(c)) = r.next() {
        match c {
            Chunk::Segment { .. } => {
                if let Some(s) = scan.take() {
                    out.push(s.finish()?);
                }
                scan = Some(ScaleScan::new(dt, cfg)?);
            }
            Chunk::Data { pv, ph, .. } => {
                if let Some(s) = scan.as_mut() {
                    s.push(&pv)?;
                }
                sat.push(&ph);
            }
        }
        let b = r.bytes_read();
        progress.bytes(b.saturating_sub(last_bytes));
        last_bytes = b;
    }
    if let Some(s) = scan.take() {
        out.push(s.finish()?);
    }
    let mut warnings = Vec::new();
    if r.bridged > 0 {
        warnings.push(format!(
            "{}: {} isolated dropouts (runs of at most {BRIDGE_MAX} samples) bridged by linear interpolation",
            path.display(),
            r.bridged
        ));
    }
    if r.implausible > 0 {
        warnings.push(format!(
            "{}: {} values beyond ±{IMPLAUSIBLE:e} (psig or N) read as dropouts",
            path.display(),
            r.implausible
        ));
    }
    if sat.runs >= 3 {
        warnings.push(format!(
            "{}: the hammer pressure is flat at its maximum, {} psig, in {} places: the gauge looks saturated, and the strikes there are unreliable",
            path.display(),
            sat.max,
            sat.runs
        ));
    }
    Ok((out, warnings))
}

/// One piece of pass 2, owning its samples.
struct Piece {
    seq: usize,
    data: Held,
    at_end: bool,
    own: std::ops::Range<usize>,
}

/// The samples of the current segment not yet handed out.
struct Cutter {
    det: Detector,
    held: Held,
    next_own: usize,
    seq: usize,
}

impl Cutter {
    fn new(det: Detector, with_lc: bool) -> Self {
        Self {
            det,
            held: Held::new(with_lc),
            next_own: 0,
            seq: 0,
        }
    }

    fn end(&self) -> usize {
        self.held.end()
    }

    /// The next piece if enough samples have arrived (or all remaining at the end).
    fn cut(&mut self, at_end: bool) -> Option<Piece> {
        let (la, lb, len) = (
            self.det.look_ahead(),
            self.det.look_back(),
            piece_len(&self.det),
        );
        let end = self.end();
        let own_end = if at_end {
            if end <= self.next_own {
                return None;
            }
            end
        } else if end >= self.next_own + len + la {
            self.next_own + len
        } else {
            return None;
        };
        let part = self
            .held
            .part(if at_end { end } else { own_end + la }, at_end);
        let piece = Piece {
            seq: self.seq,
            data: Held {
                pv: part.pv.to_vec(),
                ph: part.ph.to_vec(),
                lc: part.lc.map(<[f64]>::to_vec),
                g0: part.g0,
            },
            at_end,
            own: self.next_own..own_end,
        };
        self.seq += 1;
        self.next_own = own_end;
        self.held.forget_before(self.next_own.saturating_sub(lb));
        Some(piece)
    }
}

fn analyse_piece(
    mut det: Detector,
    hammer: &Hammer,
    p: &Piece,
    t_start_s: f64,
) -> Result<Vec<Analysed>, wip_analyze::AnalyzeError> {
    let part = p.data.part(p.data.end(), p.at_end);
    analyse_part(&mut det, hammer, &part, p.own.clone(), t_start_s)
}

type PieceResult = (usize, Result<Vec<Analysed>, wip_analyze::AnalyzeError>);

/// Pieces out on the pool and the results back, in order.
struct Dispatcher<'a, 's> {
    scope: &'a rayon::Scope<'s>,
    hammer: &'s Hammer,
    tx: mpsc::Sender<PieceResult>,
    rx: mpsc::Receiver<PieceResult>,
    results: BTreeMap<usize, Vec<Analysed>>,
    in_flight: usize,
    max_in_flight: usize,
    first_err: Option<wip_analyze::AnalyzeError>,
}

impl<'s> Dispatcher<'_, 's> {
    fn take(&mut self, (k, res): PieceResult) {
        self.in_flight -= 1;
        match res {
            Ok(v) => {
                self.results.insert(k, v);
            }
            Err(e) => {
                self.first_err.get_or_insert(e);
            }
        }
    }

    fn send(&mut self, piece: Piece, det: &Detector, t_start_s: f64) {
        while self.in_flight >= self.max_in_flight {
            match self.rx.recv() {
                Ok(r) => self.take(r),
                Err(_) => break,
            }
        }
        self.in_flight += 1;
        let tx = self.tx.clone();
        let det = det.clone();
        let hammer = self.hammer;
        self.scope.spawn(move |_| {
            let res = analyse_piece(det, hammer, &piece, t_start_s);
            let _ = tx.send((piece.seq, res));
        });
    }

    fn wait_all(&mut self) {
        while self.in_flight > 0 {
            match self.rx.recv() {
                Ok(r) => self.take(r),
                Err(_) => break,
            }
        }
    }
}

/// Analyse one file (both passes) on `pool`.
pub fn analyse_file(
    path: &Path,
    ch: &Channels,
    cfg: &AnalysisConfig,
    hammer: &Hammer,
    pool: &rayon::ThreadPool,
    progress: &Progress,
) -> Result<FileOut> {
    let (scales, warnings) = scan(path, ch, cfg, progress)?;
    let mut global = Scales::default();
    for s in &scales {
        global.merge(s);
    }
    let mut r = Reader::open(path, ch)?;
    let rate_hz = r.rate_hz();
    let dt = 1.0 / rate_hz;
    let has_load = r.has_load();
    let max_in_flight = pool.current_num_threads() + 1;
    // Per segment: its detector and the range of piece numbers it produced.
    let mut seg_pieces: Vec<(Detector, std::ops::Range<usize>)> = Vec::new();
    let mut samples = 0u64;
    let mut last_bytes = 0;
    let (mut first_t, mut last_t) = (None::<f64>, 0.0f64);
    let mut results = BTreeMap::new();
    let mut read_error = None;
    pool.in_place_scope(|scope| -> Result<()> {
        let (tx, rx) = mpsc::channel::<PieceResult>();
        let mut d = Dispatcher {
            scope,
            hammer,
            tx,
            rx,
            results: BTreeMap::new(),
            in_flight: 0,
            max_in_flight,
            first_err: None,
        };
        let mut cutter: Option<Cutter> = None;
        let mut t_start_s = 0.0;
        let mut next_seq = 0usize;
        let mut seg_start = 0usize;
        let close = |c: &mut Cutter, d: &mut Dispatcher, t0: f64, next_seq: &mut usize| {
            while let Some(p) = c.cut(true) {
                let det = c.det.clone();
                d.send(p, &det, t0);
            }
            *next_seq = c.seq;
        };
        let read = (|| -> Result<()> {
            loop {
                let chunk = match r.next() {
                    Ok(c) => c,
                    Err(e) => {
                        read_error = Some(e);
                        None
                    }
                };
                let b = r.bytes_read();
                progress.bytes(b.saturating_sub(last_bytes));
                last_bytes = b;
                match chunk {
                    Some(Chunk::Segment { t_start_s: t }) => {
                        if let Some(mut c) = cutter.take() {
                            close(&mut c, &mut d, t_start_s, &mut next_seq);
                            seg_pieces.push((c.det, seg_start..next_seq));
                        }
                        let mut det = Detector::new(dt, cfg)?;
                        det.set_global(&global);
                        // Only the trailing window reads the per-block magnitudes; without
                        // them each piece's detector clone stays small.
                        if matches!(cfg.norm, wip_analyze::config::Norm::Trailing { .. }) {
                            if let Some(s) = scales.get(seg_pieces.len()) {
                                det.set_scales(s.clone());
                            }
                        }
                        t_start_s = t;
                        first_t.get_or_insert(t);
                        let mut c = Cutter::new(det, has_load);
                        c.seq = next_seq;
                        seg_start = next_seq;
                        cutter = Some(c);
                    }
                    Some(Chunk::Data { pv, ph, lc }) => {
                        let Some(c) = cutter.as_mut() else { continue };
                        samples += pv.len() as u64;
                        last_t = t_start_s + (c.end() + pv.len() - 1) as f64 * dt;
                        progress.samples(pv.len() as u64);
                        c.held.push(&pv, &ph, lc.as_deref());
                        while let Some(p) = c.cut(false) {
                            let det = c.det.clone();
                            d.send(p, &det, t_start_s);
                        }
                    }
                    None => break,
                }
            }
            if let Some(mut c) = cutter.take() {
                close(&mut c, &mut d, t_start_s, &mut next_seq);
                seg_pieces.push((c.det, seg_start..next_seq));
            }
            Ok(())
        })();
        // Whatever happened, wait for the pieces out on the pool before leaving the scope.
        d.wait_all();
        read?;
        if let Some(e) = d.first_err.take() {
            return Err(anyhow::Error::new(e).context(format!("{}: analysis", path.display())));
        }
        results = std::mem::take(&mut d.results);
        Ok(())
    })?;
    let segments = seg_pieces
        .into_iter()
        .map(|(det, seqs)| SegmentOut {
            det,
            analysed: seqs
                .flat_map(|k| results.remove(&k).unwrap_or_default())
                .collect(),
        })
        .collect();
    let span_s = first_t.map_or(0.0, |f| (last_t - f).max(0.0));
    Ok(FileOut {
        warnings,
        error: read_error,
        segments,
        rate_hz,
        samples,
        span_s,
        report: r.report().clone(),
        has_load,
    })
}
