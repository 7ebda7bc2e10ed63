//! Signal conditioning: the steps between a telemetry file's blocks and the detector, in this
//! order, each counted in the [`ConditionReport`]:
//!
//! 1. **Channels and units.** The vent, hammer and (if present) load-cell channels, found by
//!    their standard names or a [`Channels`] mapping, converted to psig and N (the units the
//!    analysis takes, the paper's). The sample rate must lie in [`RATE_RANGE_HZ`].
//! 2. **Implausible values.** A pressure or force beyond ±[`IMPLAUSIBLE`] (psig or N) is no
//!    reading but a glitch and becomes a dropout: one 1e308 sample would otherwise swamp the
//!    running sums of the smoothing.
//! 3. **Gaps.** A gap up to [`MAX_FILL_S`] (and at most [`MAX_FILL_SAMPLES`]) is filled with
//!    dropouts, so that sample indices stay on the time grid; a strike touching it is "missed" or
//!    abnormal. A longer gap ends a *segment*: the samples after it are analysed as a new
//!    stretch with its own clock origin. [`RATE_CHANGE_GAPS`] gaps in a row, each after at most
//!    two samples, are a change of the sample rate, and an error.
//! 4. **Isolated dropouts.** A run of at most [`BRIDGE_MAX`] dropouts in one channel with valid
//!    samples on both sides is bridged by linear interpolation.
//! 5. **Saturation.** Flat tops at the hammer pressure's maximum (runs of at least 3 equal
//!    samples, in 3 places or more) are reported: the gauge looks saturated.
//!
//! A read error ends the stream: the samples before it are delivered first, then the error.

use std::path::{Path, PathBuf};

use wip_telemetry::units::PA_PER_PSI;
use wip_telemetry::{Block, BlockSource, Channels, ReadReport, Role, TimeRange};

use crate::FileError;

/// Longest gap filled with dropouts, s; a longer one starts a new segment.
pub const MAX_FILL_S: f64 = 10.0;

/// And never more dropout samples than this for one gap (a hostile period cannot make the fill
/// allocate without bound).
pub const MAX_FILL_SAMPLES: usize = 1 << 20;

/// Sample rates the analysis accepts, Hz (the drill is logged at 1 to 50 kHz; a margin either
/// side).
pub const RATE_RANGE_HZ: (f64, f64) = (10.0, 1.0e6);

/// Longest run of dropouts in one channel that is bridged by linear interpolation.
pub const BRIDGE_MAX: usize = 2;

/// A pressure (psig) or force (N) beyond this is read as a dropout.
pub const IMPLAUSIBLE: f64 = 1e7;

/// A vent-pressure excursion of at most [`GLITCH_MAX`] samples that leaves the line between its
/// two neighbours by more than this, psi, all on one side, while the neighbours differ by less
/// than half of it, is a glitch of the instrument, read as dropouts. The vent chamber's pressure
/// changes smoothly (it falls over about 10 ms when the valve opens, and recharges over a
/// second), so such a step out and back is no pressure; left in, one glitch would set the whole
/// log's derivative normalisation and hide strikes a minute away.
pub const GLITCH_PSI: f64 = 25.0;
pub const GLITCH_MAX: usize = 2;

/// Most glitch times a report keeps.
const GLITCH_TIMES: usize = 5;

/// A gauge's reading with its zero error `zero` subtracted and its gain error `gain` divided out
/// (each skipped when it is exact, so that an uncorrected gauge's samples stay bit for bit).
pub fn gauge_corrected(reading: f64, zero: f64, gain: f64) -> f64 {
    let u = if zero != 0.0 { reading - zero } else { reading };
    if gain != 1.0 {
        u / gain
    } else {
        u
    }
}

/// This many gaps in a row, each after at most two samples, are a change of the sample rate.
pub const RATE_CHANGE_GAPS: usize = 8;

/// The shortest block the conditioning asks its reader for: one longer than the stretches the
/// rate-change rule counts, so that it sees each such stretch whole in one block (readers end a
/// block at every gap). The profile's 50 ms blocks are 1 or 2 samples below 60 Hz.
pub(crate) const MIN_BLOCK: usize = 3;

/// What the conditioning hands to the detector.
#[derive(Debug, Clone, PartialEq)]
pub enum Conditioned {
    /// A new segment starts at this time (s on the log's clock); the samples that follow are
    /// its samples 0, 1, ...
    Segment { t_start_s: f64 },
    /// The next samples of the current segment: vent and hammer pressure in psig, load-cell
    /// force in N (present iff the file has a load cell), all of one length.
    Samples {
        pv_psig: Vec<f64>,
        ph_psig: Vec<f64>,
        f_lc_n: Option<Vec<f64>>,
    },
}

/// What the conditioning did to a file's samples.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ConditionReport {
    /// Samples beyond [`IMPLAUSIBLE`], read as dropouts.
    pub implausible: u64,
    /// Dropouts bridged by linear interpolation.
    pub bridged: u64,
    /// Samples of dropouts inserted for gaps.
    pub gap_fill: u64,
    /// The hammer pressure's maximum, psig, and how many flat runs of at least 3 samples sit on it.
    pub ph_max_psig: f64,
    pub ph_flat_tops: usize,
    /// Sums and counts of the finite samples of the vent, hammer and load-cell channels (psig,
    /// psig, N), for their means.
    pub sums: [(f64, u64); 3],
    /// Vent-pressure glitches read as dropouts ([`GLITCH_PSI`]), and the times of the first
    /// few, s.
    pub glitches: u64,
    pub glitch_times_s: Vec<f64>,
}

impl ConditionReport {
    /// The mean of channel `k` (0 vent, 1 hammer, 2 load cell), if it has finite samples.
    pub fn mean(&self, k: usize) -> Option<f64> {
        let (s, n) = self.sums[k];
        (n > 0).then(|| s / n as f64)
    }

    /// The load cell's mean force, N, when it says the cell is wired the other way round: the
    /// weight on bit presses the cell, so its force is positive between strikes.
    pub fn inverted_load_n(&self) -> Option<f64> {
        self.mean(2).filter(|f| *f < -LOAD_SIGN_MARGIN_N)
    }

    /// True when the hammer gauge looks saturated.
    pub fn saturated(&self) -> bool {
        self.ph_flat_tops >= 3
    }

    /// What the engineer should know, one line each (`path` names the file).
    pub fn warnings(&self, path: &Path) -> Vec<String> {
        let p = path.display();
        let mut w = Vec::new();
        if self.bridged > 0 {
            w.push(format!(
                "{p}: {} isolated dropouts (runs of at most {BRIDGE_MAX} samples) bridged by linear interpolation",
                self.bridged
            ));
        }
        if self.implausible > 0 {
            w.push(format!(
                "{p}: {} values beyond ±{IMPLAUSIBLE:e} (psig or N) read as dropouts",
                self.implausible
            ));
        }
        if self.glitches > 0 {
            let times: Vec<String> = self
                .glitch_times_s
                .iter()
                .map(|t| format!("{t:.3} s"))
                .collect();
            let more = if self.glitches as usize > times.len() {
                ", …"
            } else {
                ""
            };
            w.push(format!(
                "{p}: {} glitches of the vent pressure (a step of more than {GLITCH_PSI} psi out and back within {GLITCH_MAX} samples, at t = {}{more}) read as dropouts",
                self.glitches,
                times.join(", ")
            ));
        }
        if self.saturated() {
            w.push(format!(
                "{p}: the hammer pressure is flat at its maximum, {} psig, in {} places: the gauge looks saturated, and the strikes there are unreliable",
                self.ph_max_psig, self.ph_flat_tops
            ));
        }
        // The vent chamber is charged to near the opening pressure between strikes and the
        // hammer chamber vented to near 0 psig: on average the vent reads far above the hammer.
        if let (Some(v), Some(h)) = (self.mean(0), self.mean(1)) {
            if h > v + SWAP_MARGIN_PSI {
                w.push(format!(
                    "{p}: the vent pressure averages {v:.1} psig and the hammer pressure {h:.1} psig, but the vent chamber rests near the opening pressure and the hammer chamber near 0 psig: the two channels look swapped (name them with --vent and --hammer, or the manifest's [run.channels])"
                ));
            }
        }
        if let Some(f) = self.inverted_load_n() {
            w.push(format!(
                "{p}: the load cell averages {f:.1} N, but the weight on bit presses it (a positive force): its sign looks inverted, and its strike energies are wrong (--gain load=-1 reads it the other way round)"
            ));
        }
        w
    }
}

/// How far, psi, the hammer's mean pressure must lie above the vent's for the two channels to be
/// called swapped (on the paper's drill the vent averages about 90 psig, the hammer a few).
const SWAP_MARGIN_PSI: f64 = 10.0;

/// How far below 0 N the load cell's mean force must lie for its sign to be called inverted.
const LOAD_SIGN_MARGIN_N: f64 = 5.0;

/// Flat tops at the hammer pressure's maximum.
#[derive(Debug, Clone)]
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

/// Bridge the short NaN runs of `x` that have a valid sample on each side (`before`: the last
/// sample already handed out, if valid). Returns how many samples were filled.
fn bridge(x: &mut [f64], before: &Option<f64>) -> u64 {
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

/// Replace the glitches ([`GLITCH_PSI`]) of the vent samples `x` by NaN, `before` the sample
/// handed out before them (if valid): excursions starting at every sample but the last
/// [`GLITCH_MAX`] (those wait for their neighbours). Returns where each glitch starts.
fn unglitch(x: &mut [f64], before: Option<f64>) -> Vec<usize> {
    let n = x.len();
    let mut found = Vec::new();
    let mut i = 0;
    while i + GLITCH_MAX < n {
        let left = if i == 0 { before } else { Some(x[i - 1]) };
        let Some(a) = left.filter(|v| v.is_finite()) else {
            i += 1;
            continue;
        };
        let len = (1..=GLITCH_MAX).find(|&len| {
            let b = x[i + len];
            if !b.is_finite() || (b - a).abs() >= 0.5 * GLITCH_PSI {
                return false;
            }
            let dev = |k: usize| x[i + k] - (a + (b - a) * (k + 1) as f64 / (len + 1) as f64);
            let up = (0..len).all(|k| dev(k) > GLITCH_PSI);
            let down = (0..len).all(|k| dev(k) < -GLITCH_PSI);
            up || down
        });
        match len {
            Some(len) => {
                x[i..i + len].fill(f64::NAN);
                found.push(i);
                i += len;
            }
            None => i += 1,
        }
    }
    found
}

/// Conditioned samples of a telemetry source, streamed ([`Conditioner::next`]).
pub struct Conditioner {
    path: PathBuf,
    src: Box<dyn BlockSource>,
    /// Consecutive gaps, each after a short block (a rate change).
    short_gaps: usize,
    report: ConditionReport,
    saturation: Saturation,
    /// Bridging: samples held back per channel (vent, hammer, load), the last valid one
    /// handed out.
    held: [Vec<f64>; 3],
    last_valid: [Option<f64>; 3],
    /// The current segment's start, s, and the samples of it handed out (for glitch times).
    segment_t0_s: f64,
    handed_out: u64,
    deferred_err: Option<FileError>,
    deferred_seg: Option<Conditioned>,
    /// Block channel of vent, hammer, load cell (`None` when absent or not read), and each
    /// one's `(scale, offset)` to psig / N.
    idx: [Option<usize>; 3],
    /// The file has a load-cell channel.
    load_cell: bool,
    conv: [(f64, f64); 3],
    /// Gauge zero errors subtracted after the conversion, psig / N, and the gains then divided
    /// out.
    zero: [f64; 3],
    gain: [f64; 3],
    period_ns: i64,
    next_ns: Option<i64>,
    pending: Option<Block>,
}

impl Conditioner {
    /// Open a file (CSV, MCAP, TDMS or LVM).
    pub fn open(path: &Path, channels: &Channels) -> Result<Self, FileError> {
        Self::open_range(path, channels, (None, None))
    }

    /// Open a file, keeping the samples with `from <= t <= to` (s).
    pub fn open_range(
        path: &Path,
        channels: &Channels,
        range_s: (Option<f64>, Option<f64>),
    ) -> Result<Self, FileError> {
        Self::new(
            wip_telemetry::open(path, TimeRange::from(range_s))?,
            channels,
        )
    }

    /// Open a file for its vent pressure only: the other channels are found and checked as
    /// [`Conditioner::open`] does, but not decoded where the reader can skip them
    /// ([`wip_telemetry::select`]); [`Conditioned::Samples`] then has `ph_psig` empty and
    /// `f_lc_n` `None`. The vent samples and segments are those of [`Conditioner::open`], as
    /// far as the read goes: a read error that only decoding the other channels finds (a bad
    /// cell in the hammer column) is not met. [`Conditioner::read_report`] counts dropouts and
    /// notes of the vent channel only; the conditioning report counts it alone too.
    pub fn open_vent(path: &Path, channels: &Channels) -> Result<Self, FileError> {
        Self::with_roles(
            wip_telemetry::open(path, TimeRange::ALL)?,
            channels,
            &[Role::Vent],
        )
    }

    /// Condition any block source (a file being written, a pipe).
    pub fn new(src: Box<dyn BlockSource>, channels: &Channels) -> Result<Self, FileError> {
        Self::with_roles(src, channels, &Role::ALL)
    }

    /// Condition the channels of `roles` (the vent among them) of `src`, the others resolved
    /// and checked but not read.
    fn with_roles(
        src: Box<dyn BlockSource>,
        channels: &Channels,
        roles: &[Role],
    ) -> Result<Self, FileError> {
        let path = src.path().to_path_buf();
        let h = src.header();
        let mut idx = [None; 3];
        let mut conv = [(1.0, 0.0); 3];
        for (k, role) in Role::ALL.into_iter().enumerate() {
            let m = channels
                .resolve(h, role)
                .map_err(|error| FileError::Channel {
                    path: path.clone(),
                    error,
                })?;
            if let Some(m) = m {
                idx[k] = Some(m.index);
                // To psig (pressures) or N (force): (x + offset) * scale [/ Pa per psi].
                let to_user = if role == Role::Load {
                    m.scale
                } else {
                    m.scale / PA_PER_PSI
                };
                conv[k] = (to_user, m.offset);
            }
        }
        let period_ns = h.period_ns as i64;
        // From the period as read (a period beyond i64 nanoseconds is a rate far below the range).
        let rate_hz = 1e9 / h.period_ns.max(1) as f64;
        if !(RATE_RANGE_HZ.0..=RATE_RANGE_HZ.1).contains(&rate_hz) {
            return Err(FileError::RateOutOfRange { path, rate_hz });
        }
        let load_cell = idx[2].is_some();
        let n = h.channels.len();
        let mut src = src;
        if roles.len() < Role::ALL.len() {
            for (k, role) in Role::ALL.into_iter().enumerate() {
                if !roles.contains(&role) {
                    idx[k] = None;
                }
            }
            let keep: Vec<bool> = (0..n).map(|c| idx.contains(&Some(c))).collect();
            // A block holds the kept channels in header order.
            for i in idx.iter_mut().flatten() {
                *i = keep[..*i].iter().filter(|&&k| k).count();
            }
            src = wip_telemetry::select(src, &keep);
        }
        // Blocks of at least 3 samples, so that a block of at most two after a gap is the
        // whole stretch before the next gap (the rate-change rule below).
        src.set_block_len(wip_telemetry::block_len(period_ns.max(1) as u64).max(MIN_BLOCK));
        Ok(Self {
            path,
            src,
            short_gaps: 0,
            report: ConditionReport::default(),
            saturation: Saturation {
                max: f64::NEG_INFINITY,
                runs: 0,
                run: 0,
            },
            held: [Vec::new(), Vec::new(), Vec::new()],
            last_valid: [None; 3],
            segment_t0_s: 0.0,
            handed_out: 0,
            deferred_err: None,
            deferred_seg: None,
            idx,
            load_cell,
            conv,
            zero: [0.0; 3],
            gain: [1.0; 3],
            period_ns,
            next_ns: None,
            pending: None,
        })
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    pub fn rate_hz(&self) -> f64 {
        1e9 / self.period_ns as f64
    }

    /// The sample period, s.
    pub fn dt_s(&self) -> f64 {
        1.0 / self.rate_hz()
    }

    /// Let the reader decode ahead on up to `threads` threads of its own
    /// ([`wip_telemetry::BlockSource::set_decode_threads`]; the samples are the same for any
    /// number). Call it before the first [`Conditioner::next`].
    pub fn set_decode_threads(&mut self, threads: usize) {
        self.src.set_decode_threads(threads);
    }

    /// Let the reader cut blocks of up to `samples` samples, at least 3
    /// ([`wip_telemetry::BlockSource::set_block_len`]): the conditioned samples, segments,
    /// counts and errors are the same for any length. Call it before the first
    /// [`Conditioner::next`].
    pub fn set_block_len(&mut self, samples: usize) {
        self.src.set_block_len(samples.max(MIN_BLOCK));
    }

    /// Correct every sample (after the unit conversion) for the gauge errors of `cfg`: the
    /// hammer gauge's zero and gain, `(p - zero) / gain`, and the load cell's gain (`-1` for a
    /// cell wired the other way round). Call it before the first [`Conditioner::next`].
    pub fn set_gauges(&mut self, cfg: &crate::config::AnalysisConfig) {
        self.zero[1] = cfg.hammer_zero_psi;
        self.gain[1] = cfg.hammer_gain;
        self.gain[2] = cfg.load_gain;
    }

    /// The file has a load-cell channel (read unless [`Conditioner::open_vent`]).
    pub fn has_load_cell(&self) -> bool {
        self.load_cell
    }

    /// What the conditioning did so far.
    pub fn report(&self) -> ConditionReport {
        ConditionReport {
            ph_max_psig: self.saturation.max,
            ph_flat_tops: self.saturation.runs,
            ..self.report.clone()
        }
    }

    /// What the reader saw so far (samples, gaps, dropouts, lost MCAP blocks).
    pub fn read_report(&self) -> &ReadReport {
        self.src.report()
    }

    /// Bytes of the file consumed (for progress).
    pub fn bytes_read(&self) -> u64 {
        self.src.bytes_read()
    }

    /// To psig / N; a value beyond [`IMPLAUSIBLE`] becomes a dropout (counted).
    fn convert(&mut self, k: usize, x: &[f64]) -> Vec<f64> {
        let (s, o) = self.conv[k];
        let (z, g) = (self.zero[k], self.gain[k]);
        x.iter()
            .map(|v| {
                let u = gauge_corrected((v + o) * s, z, g);
                if u.abs() > IMPLAUSIBLE {
                    self.report.implausible += 1;
                    f64::NAN
                } else {
                    u
                }
            })
            .collect()
    }

    /// The next conditioned item; `Ok(None)` at the end. A block's trailing run of at most
    /// [`BRIDGE_MAX`] dropouts is held back until the next one shows what follows it.
    #[allow(clippy::should_implement_trait)] // fallible, and the error ends the stream
    pub fn next(&mut self) -> Result<Option<Conditioned>, FileError> {
        let out = self.next_bridged()?;
        match &out {
            Some(Conditioned::Segment { t_start_s }) => {
                (self.segment_t0_s, self.handed_out) = (*t_start_s, 0);
            }
            Some(Conditioned::Samples { pv_psig, .. }) => self.handed_out += pv_psig.len() as u64,
            None => {}
        }
        if let Some(Conditioned::Samples {
            pv_psig,
            ph_psig,
            f_lc_n,
        }) = &out
        {
            self.saturation.push(ph_psig);
            for (k, v) in [Some(pv_psig), Some(ph_psig), f_lc_n.as_ref()]
                .into_iter()
                .enumerate()
            {
                for x in v.into_iter().flatten().filter(|x| x.is_finite()) {
                    self.report.sums[k].0 += x;
                    self.report.sums[k].1 += 1;
                }
            }
        }
        Ok(out)
    }

    fn next_bridged(&mut self) -> Result<Option<Conditioned>, FileError> {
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
                Some(Conditioned::Samples {
                    pv_psig,
                    ph_psig,
                    f_lc_n,
                }) => {
                    let h = &mut self.held;
                    for (k, v) in [Some(pv_psig), Some(ph_psig), f_lc_n]
                        .into_iter()
                        .enumerate()
                    {
                        match v {
                            // Nothing held: the block's own buffer, not a copy.
                            Some(v) if h[k].is_empty() => h[k] = v,
                            Some(v) => h[k].extend(v),
                            None => {}
                        }
                    }
                    // Glitches first: each sample but the last GLITCH_MAX, whose right-hand
                    // neighbours the next block brings (they are held back below).
                    let found = unglitch(&mut h[0], self.last_valid[0]);
                    let dt_s = self.period_ns as f64 * 1e-9;
                    for i in found {
                        self.report.glitches += 1;
                        if self.report.glitch_times_s.len() < GLITCH_TIMES {
                            let t = self.segment_t0_s + (self.handed_out + i as u64) as f64 * dt_s;
                            self.report.glitch_times_s.push(t);
                        }
                    }
                    for (ch, last) in h.iter_mut().zip(self.last_valid.iter()) {
                        if !ch.is_empty() {
                            self.report.bridged += bridge(ch, last);
                        }
                    }
                    // Held back: a trailing dropout run short enough to be bridged once the
                    // next sample shows whether it is valid (the longest such run of the
                    // channels, so that they stay aligned).
                    let n = h[0].len();
                    let hold = h
                        .iter()
                        .filter(|ch| !ch.is_empty())
                        .map(|ch| match ch.iter().rev().position(|v| !v.is_nan()) {
                            Some(run) if run <= BRIDGE_MAX => run,
                            Some(_) => 0,
                            None if n <= BRIDGE_MAX => n,
                            None => 0,
                        })
                        .max()
                        .unwrap_or(0)
                        .max(GLITCH_MAX.min(n));
                    if hold == n {
                        continue;
                    }
                    let keep = n - hold;
                    let mut take = |k: usize| -> Vec<f64> {
                        // With nothing held back the rest is empty and the buffer goes on
                        // whole, uncopied.
                        let rest = self.held[k].split_off(keep.min(self.held[k].len()));
                        let out = std::mem::replace(&mut self.held[k], rest);
                        if let Some(&v) = out.last() {
                            self.last_valid[k] = v.is_finite().then_some(v);
                        }
                        out
                    };
                    let (pv_psig, ph_psig) = (take(0), take(1));
                    let f_lc_n = self.idx[2].is_some().then(|| take(2));
                    return Ok(Some(Conditioned::Samples {
                        pv_psig,
                        ph_psig,
                        f_lc_n,
                    }));
                }
                Some(seg @ Conditioned::Segment { .. }) => {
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
    fn flush_held(&mut self) -> Option<Conditioned> {
        if self.held[0].is_empty() {
            return None;
        }
        let mut take = |k: usize| std::mem::take(&mut self.held[k]);
        let (pv_psig, ph_psig, lc) = (take(0), take(1), take(2));
        Some(Conditioned::Samples {
            pv_psig,
            ph_psig,
            f_lc_n: self.idx[2].is_some().then_some(lc),
        })
    }

    /// The next block in psig / N, or a segment start, with gaps filled.
    fn next_raw(&mut self) -> Result<Option<Conditioned>, FileError> {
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
                let t0 = b.t0_ns;
                self.next_ns = Some(t0);
                self.pending = Some(b);
                return Ok(Some(Conditioned::Segment {
                    t_start_s: t0 as f64 * 1e-9,
                }));
            }
            Some(next) if b.t0_ns > next => {
                let missing = ((b.t0_ns - next) as f64 / self.period_ns as f64).round() as usize;
                let t0 = b.t0_ns;
                self.short_gaps = if b.len() <= 2 { self.short_gaps + 1 } else { 0 };
                if self.short_gaps >= RATE_CHANGE_GAPS {
                    return Err(FileError::RateChange {
                        path: self.path.clone(),
                        t_s: t0 as f64 * 1e-9,
                        from_hz: self.rate_hz(),
                        to_hz: self.rate_hz() / (missing + 1) as f64,
                    });
                }
                self.pending = Some(b);
                self.next_ns = Some(t0);
                if missing as f64 > MAX_FILL_S * self.rate_hz() || missing > MAX_FILL_SAMPLES {
                    return Ok(Some(Conditioned::Segment {
                        t_start_s: t0 as f64 * 1e-9,
                    }));
                }
                self.report.gap_fill += missing as u64;
                let nan = vec![f64::NAN; missing];
                return Ok(Some(Conditioned::Samples {
                    pv_psig: nan.clone(),
                    ph_psig: if self.idx[1].is_some() {
                        nan.clone()
                    } else {
                        Vec::new()
                    },
                    f_lc_n: self.idx[2].is_some().then_some(nan),
                }));
            }
            Some(_) => {}
        }
        let n = b.len();
        self.next_ns = Some(b.t0_ns + n as i64 * self.period_ns);
        let mut col = |k: usize| self.idx[k].map(|i| self.convert(k, &b.values[i]));
        Ok(Some(Conditioned::Samples {
            pv_psig: col(0).unwrap_or_default(),
            ph_psig: col(1).unwrap_or_default(),
            f_lc_n: col(2),
        }))
    }
}

/// A stretch of a log in memory: its first sample's time, the sample period, vent and hammer
/// pressure (psig), load-cell force (N).
#[derive(Debug, Clone, PartialEq)]
pub struct Log {
    pub t_start_s: f64,
    pub dt_s: f64,
    pub pv_psig: Vec<f64>,
    pub ph_psig: Vec<f64>,
    pub f_lc_n: Option<Vec<f64>>,
    /// What the conditioning did and saw (dropouts bridged, the channels' means).
    pub report: ConditionReport,
}

impl Log {
    /// The first segment of a conditioned stream, and the start of the next segment if any.
    fn collect(mut c: Conditioner) -> Result<(Self, Option<f64>), FileError> {
        let mut log = Log {
            t_start_s: f64::NAN,
            dt_s: c.dt_s(),
            pv_psig: Vec::new(),
            ph_psig: Vec::new(),
            f_lc_n: c.has_load_cell().then(Vec::new),
            report: ConditionReport::default(),
        };
        let mut started = false;
        while let Some(item) = c.next()? {
            match item {
                Conditioned::Segment { t_start_s } => {
                    if started {
                        log.report = c.report();
                        return Ok((log, Some(t_start_s)));
                    }
                    log.t_start_s = t_start_s;
                    started = true;
                }
                Conditioned::Samples {
                    pv_psig,
                    ph_psig,
                    f_lc_n,
                } => {
                    log.pv_psig.extend(pv_psig);
                    log.ph_psig.extend(ph_psig);
                    if let (Some(a), Some(b)) = (log.f_lc_n.as_mut(), f_lc_n) {
                        a.extend(b);
                    }
                }
            }
        }
        log.report = c.report();
        Ok((log, None))
    }

    /// The first `max_samples` samples of the first segment of `c`, as far as it reads
    /// without an error (the file's analysis reports the errors).
    pub fn prefix(mut c: Conditioner, max_samples: usize) -> Self {
        let mut log = Log {
            t_start_s: f64::NAN,
            dt_s: c.dt_s(),
            pv_psig: Vec::new(),
            ph_psig: Vec::new(),
            f_lc_n: None,
            report: ConditionReport::default(),
        };
        while let Ok(Some(item)) = c.next() {
            match item {
                Conditioned::Segment { t_start_s } => {
                    if !log.t_start_s.is_nan() {
                        break;
                    }
                    log.t_start_s = t_start_s;
                }
                Conditioned::Samples {
                    pv_psig, ph_psig, ..
                } => {
                    let room = max_samples - log.pv_psig.len();
                    log.pv_psig.extend(pv_psig.into_iter().take(room));
                    log.ph_psig.extend(ph_psig.into_iter().take(room));
                    if log.pv_psig.len() >= max_samples {
                        break;
                    }
                }
            }
        }
        log.report = c.report();
        log
    }

    /// A whole (short) log in memory, conditioned. A gap longer than [`MAX_FILL_S`] is an
    /// error here.
    pub fn read(path: &Path, channels: &Channels) -> Result<Self, FileError> {
        let (log, next) = Self::collect(Conditioner::open(path, channels)?)?;
        match next {
            Some(t_s) => Err(FileError::LongGap {
                path: path.to_path_buf(),
                t_s,
            }),
            None => Ok(log),
        }
    }

    /// The conditioned samples with `from_s <= t <= to_s`, up to the first long gap (for
    /// drawing a strike).
    pub fn read_window(
        path: &Path,
        channels: &Channels,
        from_s: f64,
        to_s: f64,
    ) -> Result<Self, FileError> {
        let c = Conditioner::open_range(path, channels, (Some(from_s), Some(to_s)))?;
        let (mut log, _) = Self::collect(c)?;
        if log.t_start_s.is_nan() {
            log.t_start_s = from_s;
        }
        Ok(log)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bridging_fills_short_inner_runs_only() {
        let nan = f64::NAN;
        let mut x = [1.0, nan, 3.0, nan, nan, 6.0, nan, nan, nan, 10.0, nan];
        let n = bridge(&mut x, &None);
        assert_eq!(n, 3);
        assert_eq!(&x[..6], &[1.0, 2.0, 3.0, 4.0, 5.0, 6.0]);
        assert!(
            x[6..9].iter().all(|v| v.is_nan()),
            "three in a row stay dropouts"
        );
        assert!(x[10].is_nan(), "nothing after it yet");
        let mut y = [nan, 4.0];
        assert_eq!(bridge(&mut y, &Some(2.0)), 1);
        assert_eq!(y, [3.0, 4.0]);
        let mut z = [nan, 4.0];
        assert_eq!(bridge(&mut z, &None), 0, "no valid sample before it");
    }

    #[test]
    fn saturation_counts_flat_tops_at_the_maximum() {
        let mut s = Saturation {
            max: f64::NEG_INFINITY,
            runs: 0,
            run: 0,
        };
        s.push(&[1.0, 5.0, 5.0, 5.0, 2.0, 5.0, 5.0, 5.0, 5.0, 1.0, 5.0, 5.0]);
        assert_eq!((s.max, s.runs), (5.0, 2), "the third run is only two long");
        s.push(&[6.0]);
        assert_eq!(
            (s.max, s.runs),
            (6.0, 0),
            "a new maximum starts the count again"
        );
    }
}
