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
use std::path::Path;
use std::sync::mpsc;

use anyhow::{bail, Context, Result};
use wip_analyze::config::AnalysisConfig;
use wip_analyze::detect::{Detector, Part, Scales};
use wip_analyze::record::{analyse_part, Analysed, ScaleScan};
use wip_analyze::shoot::Hammer;

use super::manifest::{ChannelMap, Channels};
use super::progress::Progress;
use crate::io::open_telemetry;
use crate::io::telemetry::{BlockSource, ReadReport, Role};
use crate::io::units::{si_factor, Quantity, PA_PER_PSI};

/// Longest gap filled with NaN samples; a longer one starts a new segment.
pub const MAX_FILL_S: f64 = 10.0;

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
    src: Box<dyn BlockSource>,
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
        let src = open_telemetry(path, (None, None))?;
        let (v, cv) = channel(src.as_ref(), Role::Vent, ch.vent.as_ref(), false)?;
        let (h, chh) = channel(src.as_ref(), Role::Hammer, ch.hammer.as_ref(), false)?;
        let (l, cl) = channel(src.as_ref(), Role::Load, ch.load.as_ref(), true)?;
        let period_ns = src.header().period_ns as i64;
        Ok(Self {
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

    fn convert(&self, k: usize, x: &[f64]) -> Vec<f64> {
        let (s, o) = self.conv[k];
        x.iter().map(|v| (v + o) * s).collect()
    }

    fn next(&mut self) -> Result<Option<Chunk>> {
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
                self.pending = Some(b);
                if missing as f64 > MAX_FILL_S * self.rate_hz() {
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
        let col = |k: usize| self.idx[k].map(|i| self.convert(k, &b.values[i]));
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

/// A log in memory: sample period, vent and hammer pressure (psig), load-cell force (N).
pub type WholeLog = (f64, Vec<f64>, Vec<f64>, Option<Vec<f64>>);

/// A whole (short) log in memory, for the load-cell calibration: sample period and the vent,
/// hammer and load-cell samples (psig, N). A gap longer than [`MAX_FILL_S`] is an error here.
pub fn read_whole(path: &Path, ch: &Channels) -> Result<WholeLog> {
    let mut r = Reader::open(path, ch)?;
    let dt = 1.0 / r.rate_hz();
    let (mut pv, mut ph, mut lc) = (Vec::new(), Vec::new(), r.has_load().then(Vec::new));
    let mut segments = 0;
    while let Some(c) = r.next()? {
        match c {
            Chunk::Segment { t_start_s } => {
                segments += 1;
                if segments > 1 {
                    bail!(
                        "{}: a gap longer than {MAX_FILL_S} s before t = {t_start_s} s; split the file",
                        path.display()
                    );
                }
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
    Ok((dt, pv, ph, lc))
}

/// A segment's analysed strikes, in order, and its detector (for the non-overlap rule).
pub struct SegmentOut {
    pub det: Detector,
    pub analysed: Vec<Analysed>,
}

/// What one file gives.
pub struct FileOut {
    pub segments: Vec<SegmentOut>,
    pub rate_hz: f64,
    pub samples: u64,
    pub span_s: f64,
    pub report: ReadReport,
    pub has_load: bool,
}

/// Pass 1: the per-segment magnitudes.
fn scan(
    path: &Path,
    ch: &Channels,
    cfg: &AnalysisConfig,
    progress: &Progress,
) -> Result<Vec<Scales>> {
    let mut r = Reader::open(path, ch)?;
    let dt = 1.0 / r.rate_hz();
    let mut out = Vec::new();
    let mut scan: Option<ScaleScan> = None;
    let mut last_bytes = 0;
    while let Some(c) = r.next()? {
        match c {
            Chunk::Segment { .. } => {
                if let Some(s) = scan.take() {
                    out.push(s.finish()?);
                }
                scan = Some(ScaleScan::new(dt, cfg)?);
            }
            Chunk::Data { pv, .. } => {
                if let Some(s) = scan.as_mut() {
                    s.push(&pv)?;
                }
            }
        }
        let b = r.bytes_read();
        progress.bytes(b.saturating_sub(last_bytes));
        last_bytes = b;
    }
    if let Some(s) = scan.take() {
        out.push(s.finish()?);
    }
    Ok(out)
}

/// One piece of pass 2, owning its samples.
struct Piece {
    seq: usize,
    g0: usize,
    at_start: bool,
    at_end: bool,
    own: std::ops::Range<usize>,
    pv: Vec<f64>,
    ph: Vec<f64>,
    lc: Option<Vec<f64>>,
}

/// The samples of the current segment not yet handed out, and the pieces in flight.
struct Cutter {
    det: Detector,
    pv: Vec<f64>,
    ph: Vec<f64>,
    lc: Option<Vec<f64>>,
    g_base: usize,
    next_own: usize,
    seq: usize,
}

impl Cutter {
    fn new(det: Detector, with_lc: bool) -> Self {
        Self {
            det,
            pv: Vec::new(),
            ph: Vec::new(),
            lc: with_lc.then(Vec::new),
            g_base: 0,
            next_own: 0,
            seq: 0,
        }
    }

    fn end(&self) -> usize {
        self.g_base + self.pv.len()
    }

    fn push(&mut self, pv: Vec<f64>, ph: Vec<f64>, lc: Option<Vec<f64>>) {
        self.pv.extend(pv);
        self.ph.extend(ph);
        if let (Some(b), Some(l)) = (self.lc.as_mut(), lc) {
            b.extend(l);
        }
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
        let data_end = if at_end { end } else { own_end + la };
        let (a, b) = (self.g_base, data_end);
        let piece = Piece {
            seq: self.seq,
            g0: a,
            at_start: a == 0,
            at_end,
            own: self.next_own..own_end,
            pv: self.pv[..b - a].to_vec(),
            ph: self.ph[..b - a].to_vec(),
            lc: self.lc.as_ref().map(|l| l[..b - a].to_vec()),
        };
        self.seq += 1;
        self.next_own = own_end;
        let keep_from = self.next_own.saturating_sub(lb).max(self.g_base);
        let k = keep_from - self.g_base;
        self.pv.drain(..k);
        self.ph.drain(..k);
        if let Some(l) = self.lc.as_mut() {
            l.drain(..k);
        }
        self.g_base = keep_from;
        Some(piece)
    }
}

fn analyse_piece(
    mut det: Detector,
    hammer: &Hammer,
    p: &Piece,
    t_start_s: f64,
) -> Result<Vec<Analysed>, wip_analyze::AnalyzeError> {
    let part = Part {
        pv: &p.pv,
        ph: &p.ph,
        lc: p.lc.as_deref(),
        g0: p.g0,
        at_start: p.at_start,
        at_end: p.at_end,
    };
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
    let scales = scan(path, ch, cfg, progress)?;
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
                let chunk = r.next()?;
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
                        let seg_scales = scales
                            .get(seg_pieces.len())
                            .cloned()
                            .unwrap_or_else(|| det.new_scales());
                        det.set_global(&global);
                        det.set_scales(seg_scales);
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
                        c.push(pv, ph, lc);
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
            return Err(anyhow::Error::new(e).context("analysis"));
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
        segments,
        rate_hz,
        samples,
        span_s,
        report: r.report().clone(),
        has_load,
    })
}
