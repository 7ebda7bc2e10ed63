//! Strike detection, `alg:HammerStrikeDetection` with the `tab:PressureStrikeDetection`
//! thresholds, on whole arrays and on stretches ([`Part`]s) of a log, exactly alike.
//!
//! 1. `dp_v/dt` and `d2p_v/dt2` by [`crate::deriv::df5`] of the vent pressure smoothed by the
//!    paper's zero-phase 1.6 ms moving mean ([`crate::filter`]). The smoothing is our choice: the
//!    paper's vent gauge is a 1 kHz sample-and-hold, and on its stair steps the raw 5-point
//!    derivative is a train of spikes at the stair edges, which puts `t0` on whichever edge is
//!    steepest. The vent pressure *drops* at opening, so the peaks sought are those of `-dp_v/dt`
//!    and `-d2p_v/dt2`.
//! 2. Peaks of `p_h` with prominence >= `mt1thr` (4 psi) and width >= `wthr` (0.4 ms); of
//!    `-dp_v/dt` with prominence >= `mt2thr` times the normalising magnitude; of `-d2p_v/dt2`
//!    with prominence >= `mt3thr` times its magnitude. The magnitude is the largest `|dp_v/dt|` (`|d2p_v/dt2|`)
//!    over the whole log ([`Norm::Global`], the paper) or over the trailing window
//!    ([`Norm::Trailing`]). Comparing the prominence with the threshold times the magnitude is
//!    the paper's "normalise, then threshold", without rewriting the signal.
//! 3. Each `p_h` peak is paired with the closest earlier `-dp_v/dt` peak (or one at most
//!    [`AnalysisConfig::pair_slack_s`] later, our addition for coarse sampling); the pair is a
//!    strike if the `p_h` peak is at most `tthr` after it. A `-dp_v/dt` peak makes at most one
//!    strike (the first `p_h` peak paired with it).
//! 4. `t0` is the closest `-d2p_v/dt2` peak at or before the `-dp_v/dt` peak (no further back
//!    than `tthr`; else the `-dp_v/dt` peak itself), then moved back to the leading edge of the
//!    drop (see [`AnalysisConfig::leading_edge_frac`]), again no further than `tthr` before the
//!    `-dp_v/dt` peak; `t_se = t0 + 0.18 s`.
//! 5. Strikes in quick succession ([`Overlap`]): with [`Overlap::Split`] (the default) a
//!    candidate whose `t0` is after the previous candidate's `p_h` peak starts a new strike; one
//!    whose `t0` is not is the same vent drop seen twice and is dropped. A strike's window ends
//!    at the leading edge of a follow-up vent drop inside it ([`Candidate::i_se`]), found from
//!    `-dp_v/dt` alone so that it needs no more look-ahead: where the follow-up's `t0` begins, to
//!    the sample in the usual case (both are the same leading-edge rule). With [`Overlap::Drop`]
//!    strike windows do not overlap: a candidate whose `t0` falls inside the previous strike's
//!    window is dropped.
//!
//! **Locality, and why the stream equals the whole array.** Every quantity above is a function of
//! the samples within a bounded distance of the strike: the smoothing re-sums at fixed sample
//! indices of the log ([`crate::filter::zero_phase_mean_part`]), the derivative stencils are five
//! samples, the prominence search is bounded ([`AnalysisConfig::prominence_half_window_s`], a named
//! deviation from MATLAB's unbounded search) and the `t0` searches are capped at `tthr`. So a
//! [`Part`] of the log that reaches [`Detector::look_back`] samples before and
//! [`Detector::look_ahead`] after the `p_h` peaks it owns finds exactly the candidates the whole
//! log does. The last rule (5) is sequential; [`Detector::accept`] applies it to the candidates of
//! consecutive parts in order. A window's end is part of its candidate, found within the strike
//! window plus `tthr` (inside the look-ahead), so the record made from it in the part is final: no
//! later candidate changes it.

use std::collections::VecDeque;
use std::ops::Range;

use crate::config::{AnalysisConfig, Kinematics, Norm, Overlap};
use crate::deriv::{df5, Boundary};
use crate::filter::{part_margin, window_len, zero_phase_mean_part};
use crate::peaks::{find_peaks, Peak, PeakOptions};
use crate::AnalyzeError;

/// Block length of the per-block derivative magnitudes behind [`Norm`], s.
pub const NORM_BLOCK_S: f64 = 0.1;

/// A follow-up vent drop ([`Overlap::Split`]) starts where `-dp_v/dt` reaches this fraction of
/// the `mt2thr` threshold (times the normalising magnitude). On the value rather than the
/// prominence, so that the search needs no prominence window: a half, as the value of a peak
/// just above the prominence threshold sits on the negative base of the recharge.
pub const FOLLOW_UP_FRAC: f64 = 0.5;

/// A strike found in the pressures.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Detected {
    /// Sample of `t0` (valve opening) and of the end of the strike window.
    pub i0: usize,
    pub i_se: usize,
    /// Samples of the `-dp_v/dt` peak and of the paired `p_h` peak.
    pub i_dpv: usize,
    pub i_ph: usize,
}

/// A strike before rule (5); sample indices of the log.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Candidate {
    pub i0: usize,
    pub i_dpv: usize,
    pub i_ph: usize,
    /// Last sample of the strike window (not capped at the log's end): `t0 + Delta t_L`, or
    /// under [`Overlap::Split`] the leading edge of a follow-up vent drop inside it
    /// ([`Detector::follow_up`]).
    pub i_se: usize,
}

/// What [`Detector::accept`] carries from one candidate to the next.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct AcceptState {
    /// `t0` of the last accepted strike.
    last_i0: Option<usize>,
    /// The previous candidate, kept or not.
    last: Option<Candidate>,
}

/// A stretch of a log: its samples `g0 .. g0 + len` (psig; load-cell force in N if any).
/// `at_start` / `at_end` say whether it begins / ends the log.
#[derive(Debug, Clone, Copy)]
pub struct Part<'a> {
    pub pv: &'a [f64],
    pub ph: &'a [f64],
    pub lc: Option<&'a [f64]>,
    pub g0: usize,
    pub at_start: bool,
    pub at_end: bool,
}

impl<'a> Part<'a> {
    /// The whole log as one part.
    pub fn whole(pv: &'a [f64], ph: &'a [f64], lc: Option<&'a [f64]>) -> Self {
        Self {
            pv,
            ph,
            lc,
            g0: 0,
            at_start: true,
            at_end: true,
        }
    }

    /// One past the last sample, as an index of the log.
    pub fn end(&self) -> usize {
        self.g0 + self.pv.len()
    }

    fn check(&self) -> Result<(), AnalyzeError> {
        let n = self.pv.len();
        for got in [Some(self.ph.len()), self.lc.map(<[f64]>::len)]
            .into_iter()
            .flatten()
        {
            if got != n {
                return Err(AnalyzeError::LengthMismatch { expected: n, got });
            }
        }
        Ok(())
    }
}

/// The samples of a log held by a streaming reader: a stretch starting at log index `g0`,
/// growing at its end and forgotten from its start. The one buffer behind
/// [`crate::record::StrikeStream`] and `wip analyze`'s piece cutter.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Held {
    pub pv: Vec<f64>,
    pub ph: Vec<f64>,
    pub lc: Option<Vec<f64>>,
    /// Log index of the first held sample.
    pub g0: usize,
}

impl Held {
    pub fn new(with_load_cell: bool) -> Self {
        Self::with_capacity(with_load_cell, 0)
    }

    /// Room for `cap` samples in each channel.
    pub fn with_capacity(with_load_cell: bool, cap: usize) -> Self {
        Self {
            pv: Vec::with_capacity(cap),
            ph: Vec::with_capacity(cap),
            lc: with_load_cell.then(|| Vec::with_capacity(cap)),
            g0: 0,
        }
    }

    /// One past the last held sample, as an index of the log.
    pub fn end(&self) -> usize {
        self.g0 + self.pv.len()
    }

    /// Append samples (the load cell only if this buffer holds one).
    pub fn push(&mut self, pv: &[f64], ph: &[f64], lc: Option<&[f64]>) {
        self.pv.extend_from_slice(pv);
        self.ph.extend_from_slice(ph);
        if let (Some(b), Some(l)) = (self.lc.as_mut(), lc) {
            b.extend_from_slice(l);
        }
    }

    /// Forget the samples before log index `g` (nothing if `g` is at or before the start).
    pub fn forget_before(&mut self, g: usize) {
        let k = g.saturating_sub(self.g0).min(self.pv.len());
        self.pv.drain(..k);
        self.ph.drain(..k);
        if let Some(l) = self.lc.as_mut() {
            l.drain(..k);
        }
        self.g0 += k;
    }

    /// The held samples up to log index `end`, moved out, keeping those from log index `keep`
    /// on (copied into a buffer of capacity `cap`, or as many as are kept): what
    /// [`Self::forget_before`] after a copy of the first samples does, with only the kept
    /// samples copied.
    pub fn split(&mut self, end: usize, keep: usize, cap: usize) -> Held {
        let n = end.saturating_sub(self.g0).min(self.pv.len());
        let k = keep.saturating_sub(self.g0).min(self.pv.len());
        let split = |v: &mut Vec<f64>| {
            let mut rest = Vec::with_capacity(cap.max(v.len().saturating_sub(k)));
            rest.extend_from_slice(&v[k..]);
            let mut out = std::mem::replace(v, rest);
            out.truncate(n);
            out
        };
        let out = Held {
            pv: split(&mut self.pv),
            ph: split(&mut self.ph),
            lc: self.lc.as_mut().map(split),
            g0: self.g0,
        };
        self.g0 += k;
        out
    }

    /// The held samples up to log index `end` as a [`Part`].
    pub fn part(&self, end: usize, at_end: bool) -> Part<'_> {
        let n = end.saturating_sub(self.g0).min(self.pv.len());
        Part {
            pv: &self.pv[..n],
            ph: &self.ph[..n],
            lc: self.lc.as_deref().map(|l| &l[..n]),
            g0: self.g0,
            at_start: self.g0 == 0,
            at_end,
        }
    }
}

/// The largest `|v|` of the finite values of `d`, 0 if none: four running maxima, so that the
/// comparisons do not wait on each other (a maximum is exact in any order).
fn finite_abs_max(d: &[f64]) -> f64 {
    let mut m = [0.0f64; 4];
    let step = |m: &mut f64, v: f64| {
        let a = v.abs();
        // `a <= f64::MAX` is false for infinities and NaN.
        if a > *m && a <= f64::MAX {
            *m = a;
        }
    };
    let mut chunks = d.chunks_exact(4);
    for c in &mut chunks {
        for k in 0..4 {
            step(&mut m[k], c[k]);
        }
    }
    for (k, &v) in chunks.remainder().iter().enumerate() {
        step(&mut m[k], v);
    }
    m.iter().fold(0.0f64, |a, &b| a.max(b))
}

/// Largest finite `|dp_v/dt|` and `|d2p_v/dt2|` per block of samples (blocks aligned at the first
/// sample of the log). Maxima are exact, so blocks seen by several parts merge exactly.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Scales {
    block: usize,
    first: usize,
    d1: VecDeque<f64>,
    d2: VecDeque<f64>,
}

impl Scales {
    pub fn new(block: usize) -> Self {
        Self {
            block: block.max(1),
            ..Default::default()
        }
    }

    fn slot(&mut self, b: usize) -> Option<usize> {
        if self.d1.is_empty() {
            self.first = b;
        }
        if b < self.first {
            return None;
        }
        while self.d1.len() <= b - self.first {
            self.d1.push_back(0.0);
            self.d2.push_back(0.0);
        }
        Some(b - self.first)
    }

    /// Fold in the magnitudes of the log samples `g0 .. g0 + d1.len()` restricted to `valid`.
    fn update(&mut self, g0: usize, d1: &[f64], d2: &[f64], valid: Range<usize>) {
        let mut g = valid.start;
        while g < valid.end {
            let b = g / self.block;
            let stop = ((b + 1) * self.block).min(valid.end);
            let fold = |d: &[f64]| finite_abs_max(&d[g - g0..stop - g0]);
            let (m1, m2) = (fold(d1), fold(d2));
            if let Some(k) = self.slot(b) {
                self.d1[k] = self.d1[k].max(m1);
                self.d2[k] = self.d2[k].max(m2);
            }
            g = stop;
        }
    }

    /// Magnitudes known only as the whole log's largest ([`Self::global`]): those of a single
    /// pass ([`crate::driver::Driver::seen_magnitudes`]), for [`Norm::Global`].
    pub fn from_global(magnitudes: (f64, f64)) -> Self {
        Self {
            block: 1,
            first: 0,
            d1: [magnitudes.0].into(),
            d2: [magnitudes.1].into(),
        }
    }

    /// Merge another set of maxima (from another part of the same log).
    pub fn merge(&mut self, other: &Scales) {
        for (i, (&a, &b)) in other.d1.iter().zip(&other.d2).enumerate() {
            if let Some(k) = self.slot(other.first + i) {
                self.d1[k] = self.d1[k].max(a);
                self.d2[k] = self.d2[k].max(b);
            }
        }
    }

    /// The largest magnitudes over everything seen.
    pub fn global(&self) -> (f64, f64) {
        let m = |d: &VecDeque<f64>| d.iter().fold(0.0f64, |a, &v| a.max(v));
        (m(&self.d1), m(&self.d2))
    }

    /// The largest magnitudes over the `k` blocks before sample `g`'s block and that block.
    fn trailing(&self, g: usize, k: usize) -> (f64, f64) {
        let b = g / self.block;
        let lo = b.saturating_sub(k).max(self.first);
        let (mut a1, mut a2) = (0.0f64, 0.0f64);
        for bb in lo..=b {
            if let Some(i) = bb.checked_sub(self.first).filter(|&i| i < self.d1.len()) {
                a1 = a1.max(self.d1[i]);
                a2 = a2.max(self.d2[i]);
            }
        }
        (a1, a2)
    }

    /// Drop the blocks wholly before sample `g` (bounded memory when streaming).
    pub fn forget_before(&mut self, g: usize) {
        let b = g / self.block;
        while self.first < b && !self.d1.is_empty() {
            self.d1.pop_front();
            self.d2.pop_front();
            self.first += 1;
        }
    }
}

/// Longest tracking look-back accepted, s ([`Kinematics::Tracking`]): parts hold it in memory.
pub const MAX_TRACK_LOOK_BACK_S: f64 = 10.0;

/// The detection at one sample rate with one configuration.
#[derive(Debug, Clone)]
pub struct Detector {
    pub cfg: AnalysisConfig,
    pub dt_s: f64,
    n_filter: usize,
    half_window: Option<usize>,
    max_gap: usize,
    slack: usize,
    window: usize,
    norm_blocks: usize,
    scales: Scales,
    global: Option<(f64, f64)>,
    /// [`Norm::Global`] without a first pass: the largest magnitudes seen elsewhere in the log
    /// so far ([`Self::speculate`]).
    hint: Option<(f64, f64)>,
    /// What the last [`Self::candidates`] call speculated.
    speculation: Option<Speculation>,
}

/// A part's detection under [`Norm::Global`] without a first pass ([`Detector::speculate`]):
/// normalised by the largest magnitudes known when it was analysed (those of the log so far,
/// its own included), with what it needs to tell, per candidate, what the whole log's
/// magnitudes make of it ([`Self::verdicts`]).
///
/// The argument: the whole log's magnitudes `G` are at least the ones `used`, so every
/// threshold under `G` (`mt2thr * G.0`, `mt3thr * G.1`, the follow-up's
/// `FOLLOW_UP_FRAC * mt2thr * G.0`; each a product of positive numbers, which rounds
/// monotonically) is at least the one used, and the peaks kept under `G` are a subset of those
/// kept.
/// * A candidate is built on the closest kept `-dp_v/dt` peak before its `p_h` peak: while that
///   one is kept, removing other peaks does not change the choice. Without it, the `p_h` peak
///   pairs with an earlier one or none; if the next earlier kept one makes no candidate (too far
///   before the `p_h` peak, or not after the `p_h` peak before), no earlier one does, and the
///   candidate is gone ([`CandidateCheck::vanishes`]).
/// * A `p_h` peak without a candidate stays without one, by the same argument.
/// * The candidate's `t0` comes from the closest kept `-d2p_v/dt2` peak before that, within
///   `tthr`; [`Onset`] lists the others, so that the `t0` a higher threshold gives is known.
/// * A sample the follow-up search passed over stays below its higher threshold; the crossing
///   it stopped at must clear it.
///
/// So under `G` each candidate is the same, gone, replaced by its worked-out alternative (a
/// weak vent peak's, [`CandidateCheck::alternative`]), or changed; only the last needs the
/// samples again.
#[derive(Debug, Clone, PartialEq)]
pub struct Speculation {
    /// The largest finite `|dp_v/dt|`, `|d2p_v/dt2|` over the part's exact samples (what the
    /// first pass would fold in from them).
    pub own: (f64, f64),
    /// The magnitudes the thresholds used.
    pub used: (f64, f64),
    /// One per candidate, in the candidates' order.
    pub checks: Vec<CandidateCheck>,
    /// No `p_h` peak lies in the part's owned range: it has no candidates under any magnitude.
    pub scale_free: bool,
}

/// What one speculating candidate rests on ([`Speculation`]).
#[derive(Debug, Clone, PartialEq)]
pub struct CandidateCheck {
    /// Prominence of the `-dp_v/dt` peak it paired.
    pub dpv_prominence: f64,
    /// Without that peak, the `p_h` peak would make no candidate.
    pub vanishes: bool,
    pub onset: Onset,
    /// `-dp_v/dt` at the follow-up vent drop's crossing, if one cut the window.
    pub follow_up: Option<f64>,
    /// When the `-dp_v/dt` peak is weak (below [`ALTERNATIVE_BELOW`] times the threshold used)
    /// and the candidate would not vanish without it: the candidate the next earlier kept peak
    /// makes instead, with what that one rests on (its own alternative is not sought).
    pub alternative: Option<Box<(Candidate, CandidateCheck)>>,
}

/// A speculating candidate whose `-dp_v/dt` peak has less than this many times the prominence
/// threshold it was found under has its alternative worked out ([`CandidateCheck::alternative`]).
pub const ALTERNATIVE_BELOW: f64 = 1.5;

/// What the whole log's magnitudes make of a speculating candidate.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Verdict {
    Same,
    Gone,
    /// Its alternative ([`CandidateCheck::alternative`]), which is the same under them.
    Alternative,
    Changed,
}

impl CandidateCheck {
    /// The candidate under the magnitudes `global` (at least those used).
    pub fn under(&self, cfg: &AnalysisConfig, global: (f64, f64)) -> Verdict {
        let (t1, t2) = (cfg.min_dpv_prominence, cfg.min_d2pv_prominence);
        // A kept peak's prominence is a number (it cleared a threshold).
        if self.dpv_prominence < t1 * global.0 {
            if self.vanishes {
                return Verdict::Gone;
            }
            return match self
                .alternative
                .as_deref()
                .map(|(_, c)| c.under(cfg, global))
            {
                Some(Verdict::Same) => Verdict::Alternative,
                Some(Verdict::Gone) => Verdict::Gone,
                _ => Verdict::Changed,
            };
        }
        let follow_up = self
            .follow_up
            .is_none_or(|v| v >= FOLLOW_UP_FRAC * t1 * global.0);
        if follow_up && self.onset.holds(t2 * global.1) {
            Verdict::Same
        } else {
            Verdict::Changed
        }
    }

    /// About the largest magnitudes under which the candidate does not change, or is replaced by
    /// what is known (to within rounding; [`Self::under`] is the exact test).
    fn bounds(&self, cfg: &AnalysisConfig) -> (f64, f64) {
        let (t1, t2) = (cfg.min_dpv_prominence, cfg.min_d2pv_prominence);
        let fu = self
            .follow_up
            .map_or(f64::INFINITY, |v| v / (FOLLOW_UP_FRAC * t1));
        let own = (fu, self.onset.bound() / t2);
        let dpv = self.dpv_prominence / t1;
        if self.vanishes {
            return own;
        }
        match self.alternative.as_deref() {
            // Beyond `dpv` the alternative's bounds take over.
            Some((_, alt)) => {
                let b = alt.bounds(cfg);
                (own.0.min(b.0.max(dpv)), own.1.min(b.1))
            }
            None => (own.0.min(dpv), own.1),
        }
    }
}

impl Speculation {
    /// Per candidate, what the whole log's magnitudes `global` make of it; `None` if one would
    /// change beyond what is known ([`Verdict::Changed`], which is never in the list).
    pub fn verdicts(&self, cfg: &AnalysisConfig, global: (f64, f64)) -> Option<Vec<Verdict>> {
        if self.scale_free || self.used == global {
            return Some(vec![Verdict::Same; self.checks.len()]);
        }
        // Under a zero magnitude no peak was kept at all, and the follow-up search takes no
        // crossing under a threshold that rounds to zero: neither is monotone. Nor is anything
        // under a negative threshold.
        let (t1, t2) = (cfg.min_dpv_prominence, cfg.min_d2pv_prominence);
        if !(self.used.0 > 0.0
            && self.used.1 > 0.0
            && FOLLOW_UP_FRAC * t1 * self.used.0 > 0.0
            && t2 >= 0.0
            && self.used.0 <= global.0
            && self.used.1 <= global.1)
        {
            return None;
        }
        self.checks
            .iter()
            .map(|c| Some(c.under(cfg, global)).filter(|v| *v != Verdict::Changed))
            .collect()
    }

    /// About the largest magnitudes under which no candidate changes beyond what is known (to
    /// within rounding; [`Self::verdicts`] is the exact test).
    pub fn bounds(&self, cfg: &AnalysisConfig) -> (f64, f64) {
        if self.scale_free {
            return (f64::INFINITY, f64::INFINITY);
        }
        self.checks
            .iter()
            .map(|c| c.bounds(cfg))
            .fold((f64::INFINITY, f64::INFINITY), |a, b| {
                (a.0.min(b.0), a.1.min(b.1))
            })
    }
}

/// The `-d2p_v/dt2` peaks a [`Speculation`] lists per candidate.
pub const ONSET_OPTIONS: usize = 16;

/// How a speculating candidate's `t0` was chosen (rule 4), to tell whether a higher
/// `-d2p_v/dt2` threshold would choose another: the closest `-d2p_v/dt2` peak within `tthr`
/// at or before the `-dp_v/dt` peak that clears the threshold, moved to the leading edge.
#[derive(Debug, Clone, PartialEq)]
pub struct Onset {
    /// The kept peaks within `tthr`, closest first (at most [`ONSET_OPTIONS`]): prominence,
    /// and the `t0` (log index) the leading-edge rule gives from it.
    pub options: Vec<(f64, usize)>,
    /// There are more such peaks than listed.
    pub more: bool,
    /// The `t0` from the `-dp_v/dt` peak itself (no `-d2p_v/dt2` peak within `tthr`).
    pub fallback: usize,
    pub chosen: usize,
}

impl Onset {
    /// The largest threshold (from the one used on) that chooses the same `t0`: a peak is
    /// chosen under `thr` when it clears `thr` and none closer does, so once `thr` is above the
    /// closer ones' prominences; the fallback once it is above all.
    pub fn bound(&self) -> f64 {
        let mut closer = 0.0f64;
        for &(prominence, i0) in &self.options {
            if i0 != self.chosen && prominence > closer {
                return closer;
            }
            closer = closer.max(prominence);
        }
        if self.more || self.fallback != self.chosen {
            closer
        } else {
            f64::INFINITY
        }
    }

    /// Whether the threshold `thr` (at least the one used) chooses the same `t0`.
    pub fn holds(&self, thr: f64) -> bool {
        match self.options.iter().find(|o| o.0 >= thr) {
            Some(&(_, i0)) => i0 == self.chosen,
            None => !self.more && self.fallback == self.chosen,
        }
    }
}

impl Detector {
    pub fn new(dt_s: f64, cfg: &AnalysisConfig) -> Result<Self, AnalyzeError> {
        if !(dt_s.is_finite() && dt_s > 0.0) {
            return Err(AnalyzeError::BadSpacing { h: dt_s });
        }
        let samples = |name: &'static str, s: f64| {
            if s.is_finite() && s >= 0.0 {
                Ok((s / dt_s).round() as usize)
            } else {
                Err(AnalyzeError::NotPositive { name, value: s })
            }
        };
        let half_window = cfg
            .prominence_half_window_s
            .map(|s| samples("prominence_half_window_s", s))
            .transpose()?;
        let block = samples("NORM_BLOCK_S", NORM_BLOCK_S)?.max(1);
        let norm_blocks = match cfg.norm {
            Norm::Global => 0,
            Norm::Trailing { window_s } => samples("norm window_s", window_s)?.div_ceil(block),
        };
        if let Kinematics::Tracking { look_back_s, .. } = cfg.kinematics {
            if !(look_back_s > 0.0 && look_back_s <= MAX_TRACK_LOOK_BACK_S) {
                return Err(AnalyzeError::BadSignal(
                    "the tracking look-back must be more than 0 s and at most 10 s",
                ));
            }
        }
        Ok(Self {
            cfg: *cfg,
            dt_s,
            n_filter: window_len(1.0 / dt_s),
            half_window,
            max_gap: samples("max_pair_gap_s", cfg.max_pair_gap_s)?,
            slack: samples("pair_slack_s", cfg.pair_slack_s)?,
            window: samples("strike_window_s", cfg.strike_window_s)?,
            norm_blocks,
            scales: Scales::new(block),
            global: None,
            hint: None,
            speculation: None,
        })
    }

    /// Samples of the strike window (`t_se - t0`).
    pub fn window(&self) -> usize {
        self.window
    }

    /// The smoothing filter's window, samples.
    pub fn n_filter(&self) -> usize {
        self.n_filter
    }

    /// Samples at a cut end of a part whose derivatives are not exact.
    pub fn margin(&self) -> usize {
        part_margin(self.n_filter) + 8
    }

    /// Samples a part needs before the first `p_h` peak it owns: the `tthr` searches twice, the
    /// prominence window, the cut-end margin, and before `t0` the longer of the 10 ms load-cell
    /// tare and the tracking's look-back ([`Self::track_len`]).
    pub fn look_back(&self) -> usize {
        2 * self.max_gap
            + self.half_window.unwrap_or(0)
            + self.margin()
            + self.tare_len().max(self.track_len())
            + 2
    }

    /// Samples before `t0` from which the hammer is tracked ([`Kinematics::Tracking`]), 0 for
    /// the shooting.
    pub fn track_len(&self) -> usize {
        match self.cfg.kinematics {
            Kinematics::Shooting => 0,
            Kinematics::Tracking { look_back_s, .. } => (look_back_s / self.dt_s).ceil() as usize,
        }
    }

    /// Samples a part needs after the last `p_h` peak it owns: the prominence window or the
    /// strike window, the cut-end margin and a normalisation block (which also covers the
    /// search for a follow-up vent drop, [`Candidate::i_se`]).
    pub fn look_ahead(&self) -> usize {
        self.half_window.unwrap_or(0).max(self.window)
            + self.slack
            + self.margin()
            + self.scales.block
            + 2
    }

    /// Samples before `t0` over which the load-cell tare is taken (10 ms).
    pub fn tare_len(&self) -> usize {
        (0.010 / self.dt_s) as usize
    }

    /// Set the whole log's magnitudes for [`Norm::Global`] (from a first pass, [`Self::scan`]).
    pub fn set_global(&mut self, scales: &Scales) {
        self.global = Some(scales.global());
    }

    /// Normalise [`Norm::Global`] speculatively, without a first pass: each part by the larger of
    /// `seen` (the largest magnitudes known from the rest of the log, 0 if none) and its own,
    /// reporting what it assumed ([`Self::speculation`]). Ignored once [`Self::set_global`] is.
    pub fn speculate(&mut self, seen: (f64, f64)) {
        self.hint = Some(seen);
    }

    /// What the last [`Self::candidates`] call assumed, when speculating ([`Self::speculate`]).
    pub fn speculation(&self) -> Option<&Speculation> {
        self.speculation.as_ref()
    }

    /// [`Self::speculation`], taken out.
    pub fn take_speculation(&mut self) -> Option<Speculation> {
        self.speculation.take()
    }

    /// Preload the per-block magnitudes (from a first pass) for [`Norm::Trailing`].
    pub fn set_scales(&mut self, scales: Scales) {
        self.scales = scales;
    }

    /// A fresh, empty set of per-block magnitudes for this rate.
    pub fn new_scales(&self) -> Scales {
        Scales::new(self.scales.block)
    }

    fn valid(&self, part: &Part) -> Range<usize> {
        let m = self.margin();
        let lo = if part.at_start { part.g0 } else { part.g0 + m };
        let hi = if part.at_end {
            part.end()
        } else {
            part.end().saturating_sub(m)
        };
        lo..hi.max(lo)
    }

    fn derivs(&self, part: &Part) -> Result<(Vec<f64>, Vec<f64>), AnalyzeError> {
        let smooth =
            zero_phase_mean_part(part.pv, self.n_filter, part.g0, part.at_start, part.at_end)?;
        let d1 = df5(&smooth, self.dt_s, Boundary::Corrected)?;
        drop(smooth);
        let d2 = df5(&d1, self.dt_s, Boundary::Corrected)?;
        Ok((d1, d2))
    }

    /// First pass: fold the part's exact derivative magnitudes into `scales`.
    pub fn scan(&self, part: &Part, scales: &mut Scales) -> Result<(), AnalyzeError> {
        part.check()?;
        if part.pv.len() < 5 {
            return Ok(());
        }
        let (d1, d2) = self.derivs(part)?;
        scales.update(part.g0, &d1, &d2, self.valid(part));
        Ok(())
    }

    /// The candidates whose `p_h` peak lies in `own` (indices of the log). Exact when the part
    /// reaches [`Self::look_back`] before `own` and [`Self::look_ahead`] after it (or the log's
    /// ends).
    pub fn candidates(
        &mut self,
        part: &Part,
        own: Range<usize>,
    ) -> Result<Vec<Candidate>, AnalyzeError> {
        part.check()?;
        let speculating = self.cfg.norm == Norm::Global && self.global.is_none();
        let hint = self.hint.filter(|_| speculating);
        // A part of fewer than 5 samples has neither derivatives nor candidates (nor anything
        // for the first pass).
        self.speculation = None;
        // A speculating part still reports its own magnitudes, as the first pass would.
        if part.pv.len() < 5 || (own.is_empty() && hint.is_none()) {
            return Ok(vec![]);
        }
        let (mut d1, mut d2) = self.derivs(part)?;
        let mut spec = None;
        if let Some(h) = hint {
            let valid = self.valid(part);
            let v = valid.start - part.g0..valid.end - part.g0;
            let mine = (finite_abs_max(&d1[v.clone()]), finite_abs_max(&d2[v]));
            spec = Some(Speculation {
                own: mine,
                used: (h.0.max(mine.0), h.1.max(mine.1)),
                checks: Vec::new(),
                scale_free: true,
            });
            if own.is_empty() {
                self.speculation = spec;
                return Ok(vec![]);
            }
        }
        // Only the trailing window reads the per-block magnitudes; the global one was fixed by
        // the first pass.
        if matches!(self.cfg.norm, Norm::Trailing { .. }) {
            self.scales.update(part.g0, &d1, &d2, self.valid(part));
        }
        // The peaks sought are those of `-dp_v/dt` and `-d2p_v/dt2`: negated in place.
        for v in d1.iter_mut().chain(d2.iter_mut()) {
            *v = -*v;
        }
        let (n1, n2) = (d1, d2);
        let global = match self.cfg.norm {
            Norm::Global => Some(self.global.or(spec.as_ref().map(|s| s.used)).ok_or(
                AnalyzeError::Misuse(
                    "global normalisation needs the first pass (Detector::set_global) or \
                     speculation (Detector::speculate)",
                ),
            )?),
            Norm::Trailing { .. } => None,
        };
        let g0 = part.g0;
        let scale_at =
            |i: usize| global.unwrap_or_else(|| self.scales.trailing(g0 + i, self.norm_blocks));
        let hw = self.half_window;
        let ph = find_peaks(
            part.ph,
            &PeakOptions {
                min_prominence: self.cfg.min_ph_prominence_psi,
                min_width: self.cfg.min_ph_width_s / self.dt_s,
                half_window: hw,
            },
        )?;
        // With a global magnitude the threshold is known before the search, which then skips the
        // widths of the peaks below it; the trailing magnitude varies and is applied after.
        let opts = |thr: f64, pick: fn((f64, f64)) -> f64| PeakOptions {
            half_window: hw,
            min_prominence: global.map_or(0.0, |g| thr * pick(g)),
            ..Default::default()
        };
        let above = |peaks: Vec<Peak>, thr: f64, pick: fn((f64, f64)) -> f64| -> Vec<Peak> {
            peaks
                .into_iter()
                .filter(|p| {
                    let m = pick(scale_at(p.index));
                    m > 0.0 && p.prominence >= thr * m
                })
                .collect()
        };
        let (t1, t2) = (self.cfg.min_dpv_prominence, self.cfg.min_d2pv_prominence);
        let p1 = above(find_peaks(&n1, &opts(t1, |s| s.0))?, t1, |s| s.0);
        let p2 = above(find_peaks(&n2, &opts(t2, |s| s.1))?, t2, |s| s.1);
        if let Some(s) = spec.as_mut() {
            s.scale_free = !ph.iter().any(|p| own.contains(&(g0 + p.index)));
        }
        let speculating = spec.is_some();
        // The candidate of `p_h` peak `q` paired with the `-dp_v/dt` peak `p1[jd]`, if they make
        // one, and (when speculating) what it rests on.
        let build = |q: usize, jd: usize| -> Option<(Candidate, Option<CandidateCheck>)> {
            let k = ph[q].index;
            let dpv = p1[jd].index;
            // Within tthr, and the first p_h peak paired with that -dp_v/dt peak.
            if k + self.slack < dpv
                || k > dpv + self.max_gap
                || (q > 0 && ph[q - 1].index + self.slack >= dpv)
            {
                return None;
            }
            let lim = dpv.saturating_sub(self.max_gap);
            // Closest -d2p_v/dt2 peak at or before it, within tthr, else the -dp_v/dt peak.
            let m = p2.partition_point(|p| p.index <= dpv);
            let i0 = match m.checked_sub(1).map(|m| p2[m].index) {
                Some(i) if i >= lim => i,
                _ => dpv,
            };
            // Leading edge: back while the drop rate is still a fraction of its peak.
            let edge = self.cfg.leading_edge_frac * n1[dpv];
            let leading_edge = |mut i: usize| {
                while i > lim && n1[i - 1] > edge {
                    i -= 1;
                }
                i
            };
            let i0 = leading_edge(i0);
            let full = i0 + self.window;
            let mut crossing = None;
            let i_se = match self.cfg.overlap {
                Overlap::Split => {
                    let thr = |i: usize| FOLLOW_UP_FRAC * t1 * scale_at(i).0;
                    match self.follow_up(&n1, k, dpv, full, thr) {
                        Some((e, c)) => {
                            crossing = Some(n1[c]);
                            e
                        }
                        None => full,
                    }
                }
                Overlap::Drop => full,
            };
            let cand = Candidate {
                i0: g0 + i0,
                i_dpv: g0 + dpv,
                i_ph: g0 + k,
                i_se: g0 + i_se,
            };
            let check = speculating.then(|| {
                // Without its -dp_v/dt peak, the p_h peak pairs with the next earlier one (or
                // an earlier still): none makes a candidate if that one does not.
                let vanishes = jd == 0 || {
                    let before = p1[jd - 1].index;
                    k > before + self.max_gap || (q > 0 && ph[q - 1].index + self.slack >= before)
                };
                // The t0 each -d2p_v/dt2 peak within tthr would give, closest first.
                let within = p2[..m].iter().rev().take_while(|p| p.index >= lim);
                let options: Vec<(f64, usize)> = within
                    .clone()
                    .take(ONSET_OPTIONS)
                    .map(|p| (p.prominence, g0 + leading_edge(p.index)))
                    .collect();
                CandidateCheck {
                    dpv_prominence: p1[jd].prominence,
                    vanishes,
                    onset: Onset {
                        more: within.count() > options.len(),
                        options,
                        fallback: g0 + leading_edge(dpv),
                        chosen: cand.i0,
                    },
                    follow_up: crossing,
                    alternative: None,
                }
            });
            Some((cand, check))
        };
        let mut out = Vec::new();
        for (q, pk) in ph.iter().enumerate() {
            if !own.contains(&(g0 + pk.index)) {
                continue;
            }
            // Closest -dp_v/dt peak before the p_h peak (or at most `slack` after it).
            let j = p1.partition_point(|p| p.index <= pk.index + self.slack);
            if j == 0 {
                continue;
            }
            let Some((cand, check)) = build(q, j - 1) else {
                continue;
            };
            if let (Some(s), Some(mut check)) = (spec.as_mut(), check) {
                // A weak -dp_v/dt peak that a higher threshold could remove: the candidate the
                // next earlier one makes instead (it makes one, as the candidate does not vanish).
                if !check.vanishes && check.dpv_prominence < ALTERNATIVE_BELOW * t1 * s.used.0 {
                    if let Some((alt, Some(alt_check))) = build(q, j - 2) {
                        check.alternative = Some(Box::new((alt, alt_check)));
                    }
                }
                s.checks.push(check);
            }
            out.push(cand);
        }
        self.speculation = spec;
        Ok(out)
    }

    /// The leading edge of a follow-up vent drop inside a strike's window, indices of `n1`
    /// (`-dp_v/dt`): after the strike's `p_h` peak `k`, once its own drop has slowed below the
    /// leading-edge fraction of its peak rate at `dpv`, the first sample where `-dp_v/dt` reaches
    /// `thr`, moved back along the leading edge like `t0` (rule 4, from the steepest point of the
    /// new drop found within `tthr`), with that first sample; `None` if no drop starts before
    /// `full`. Reads `n1` up to `full + tthr`, inside the part's look-ahead.
    fn follow_up(
        &self,
        n1: &[f64],
        k: usize,
        dpv: usize,
        full: usize,
        thr: impl Fn(usize) -> f64,
    ) -> Option<(usize, usize)> {
        let end = full.min(n1.len());
        let slowed = self.cfg.leading_edge_frac * n1[dpv];
        let mut j = k + 1;
        while j < end && n1[j] > slowed {
            j += 1;
        }
        while j < end && !(n1[j] >= thr(j) && thr(j) > 0.0) {
            j += 1;
        }
        if j >= end {
            return None;
        }
        let mut p = j;
        while p + 1 < n1.len() && p < j + self.max_gap && n1[p + 1] >= n1[p] {
            p += 1;
        }
        let edge = self.cfg.leading_edge_frac * n1[p];
        let mut e = j;
        while e > k + 1 && n1[e - 1] > edge {
            e -= 1;
        }
        Some((e, j))
    }

    /// Whether `c` may follow the candidate `prev` just before it under [`Overlap::Split`]: its
    /// `t0` is after `prev`'s `p_h` peak.
    fn follows(prev: Option<&Candidate>, c: &Candidate) -> bool {
        prev.is_none_or(|p| c.i0 > p.i_ph)
    }

    /// Rule (5) over candidates in order; `state` carries the previous candidate and the last
    /// accepted strike from one call to the next.
    pub fn accept(&self, c: &Candidate, state: &mut AcceptState) -> bool {
        let keep = match self.cfg.overlap {
            Overlap::Split => Self::follows(state.last.as_ref(), c),
            Overlap::Drop => state.last_i0.is_none_or(|l| c.i0 > l + self.window),
        };
        state.last = Some(*c);
        if keep {
            state.last_i0 = Some(c.i0);
        }
        keep
    }

    /// Drop the normalisation blocks no longer needed before sample `g` (streaming).
    pub fn forget_before(&mut self, g: usize) {
        let keep = self.norm_blocks * self.scales.block + self.look_back();
        self.scales.forget_before(g.saturating_sub(keep));
    }
}

/// Find the strikes of a log sampled every `dt_s` (psig in, sample indices out).
pub fn detect_strikes(
    p_vent_psig: &[f64],
    p_hammer_psig: &[f64],
    dt_s: f64,
    cfg: &AnalysisConfig,
) -> Result<Vec<Detected>, AnalyzeError> {
    let n = p_vent_psig.len();
    let part = Part::whole(p_vent_psig, p_hammer_psig, None);
    part.check()?;
    if n < 5 {
        return Ok(vec![]);
    }
    let mut det = Detector::new(dt_s, cfg)?;
    if cfg.norm == Norm::Global {
        let mut s = det.new_scales();
        det.scan(&part, &mut s)?;
        det.set_global(&s);
    }
    let mut state = AcceptState::default();
    Ok(det
        .candidates(&part, 0..n)?
        .into_iter()
        .filter(|c| det.accept(c, &mut state))
        .map(|c| Detected {
            i0: c.i0,
            i_se: c.i_se.min(n - 1),
            i_dpv: c.i_dpv,
            i_ph: c.i_ph,
        })
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    proptest::proptest! {
        /// The largest finite magnitude equals the filtered fold, with NaN, infinities and
        /// signed zeros among the values.
        #[test]
        fn finite_abs_max_is_the_fold(v in proptest::collection::vec((0u8..12, -1.0e6f64..1.0e6), 0..40)) {
            let d: Vec<f64> = v
                .iter()
                .map(|&(k, u)| match k {
                    0 => f64::NAN,
                    1 => f64::INFINITY,
                    2 => f64::NEG_INFINITY,
                    3 => -0.0,
                    _ => u,
                })
                .collect();
            let want = d.iter().filter(|v| v.is_finite()).fold(0.0f64, |a, v| a.max(v.abs()));
            proptest::prop_assert_eq!(finite_abs_max(&d).to_bits(), want.to_bits());
        }
    }

    /// Splitting the held samples moves out those up to the end and keeps the tail, as a copy
    /// followed by forgetting would.
    #[test]
    fn held_split_equals_copy_and_forget() {
        let mut h = Held::new(true);
        h.push(&[1.0, 2.0], &[3.0, 4.0], Some(&[5.0, 6.0]));
        h.forget_before(1);
        h.push(
            &[7.0, 8.0, 9.0],
            &[10.0, 11.0, 12.0],
            Some(&[13.0, 14.0, 15.0]),
        );
        let mut copy = h.clone();
        let part = copy.part(3, false);
        let want = Held {
            pv: part.pv.to_vec(),
            ph: part.ph.to_vec(),
            lc: part.lc.map(<[f64]>::to_vec),
            g0: part.g0,
        };
        copy.forget_before(2);
        assert_eq!(h.split(3, 2, 0), want);
        assert_eq!(h, copy);
        assert_eq!((h.g0, h.pv.as_slice()), (2, &[7.0, 8.0, 9.0][..]));
    }

    fn onset(options: &[(f64, usize)], fallback: usize) -> Onset {
        Onset {
            options: options.to_vec(),
            more: false,
            fallback,
            chosen: options.first().map_or(fallback, |o| o.1),
        }
    }

    /// The `t0` choice under a higher `-d2p_v/dt2` threshold: the closest option that clears
    /// it, else the fallback; the bound is where the choice first changes.
    #[test]
    fn onset_choice_under_higher_thresholds() {
        // Closest first: prominence 5 gives t0 100, 9 gives 100 too, 20 gives 90.
        let o = onset(&[(5.0, 100), (9.0, 100), (20.0, 90)], 100);
        assert!(o.holds(5.0) && o.holds(9.0));
        assert!(!o.holds(9.5), "20 is chosen: t0 90");
        assert!(o.holds(25.0), "none clears: the fallback, 100");
        assert_eq!(o.bound(), 9.0);
        // All choices give the same t0, and so does the fallback: no threshold changes it.
        let same = onset(&[(5.0, 100), (8.0, 100)], 100);
        assert!(same.holds(1e9));
        assert_eq!(same.bound(), f64::INFINITY);
        // A fallback elsewhere: changed once the threshold passes every option.
        let fb = onset(&[(5.0, 100), (8.0, 100)], 104);
        assert!(fb.holds(8.0) && !fb.holds(8.5));
        assert_eq!(fb.bound(), 8.0);
        // More options than listed: unknown past the listed ones.
        let more = Onset { more: true, ..same };
        assert!(!more.holds(9.0));
    }

    /// A candidate under the whole log's magnitudes: the same, gone, its alternative or
    /// changed; and a piece's verdicts.
    #[test]
    fn candidate_verdicts() {
        let cfg = AnalysisConfig::default();
        let (t1, t2) = (cfg.min_dpv_prominence, cfg.min_d2pv_prominence);
        let check = |dpv: f64, vanishes: bool| CandidateCheck {
            dpv_prominence: dpv,
            vanishes,
            onset: onset(&[(t2 * 100.0, 7)], 8),
            follow_up: Some(FOLLOW_UP_FRAC * t1 * 100.0),
            alternative: None,
        };
        // Found under magnitudes (50, 50): the dpv peak at 1.2 times the threshold then.
        let c = check(1.2 * t1 * 50.0, false);
        assert_eq!(c.under(&cfg, (50.0, 50.0)), Verdict::Same);
        assert_eq!(c.under(&cfg, (59.0, 50.0)), Verdict::Same);
        assert_eq!(c.under(&cfg, (61.0, 50.0)), Verdict::Changed);
        assert_eq!(
            check(1.2 * t1 * 50.0, true).under(&cfg, (61.0, 50.0)),
            Verdict::Gone
        );
        let alt = CandidateCheck {
            alternative: Some(Box::new((
                Candidate {
                    i0: 1,
                    i_dpv: 2,
                    i_ph: 3,
                    i_se: 4,
                },
                check(2.0 * t1 * 50.0, true),
            ))),
            ..c.clone()
        };
        assert_eq!(alt.under(&cfg, (61.0, 50.0)), Verdict::Alternative);
        // The alternative's own peak goes too, and without it nothing is left.
        assert_eq!(alt.under(&cfg, (101.0, 50.0)), Verdict::Gone);
        // The onset's -d2p_v/dt2 peak clears the threshold of magnitude 100, not beyond (the
        // fallback gives another t0); the follow-up crossing likewise for the vent magnitude.
        assert_eq!(c.under(&cfg, (50.0, 100.0)), Verdict::Same);
        assert_eq!(c.under(&cfg, (50.0, 101.0)), Verdict::Changed);
        let strong = CandidateCheck {
            dpv_prominence: 1e9,
            ..c.clone()
        };
        assert_eq!(strong.under(&cfg, (100.0, 50.0)), Verdict::Same);
        assert_eq!(strong.under(&cfg, (101.0, 50.0)), Verdict::Changed);
        let no_fu = CandidateCheck {
            follow_up: None,
            ..check(1e9, false)
        };
        assert_eq!(no_fu.under(&cfg, (51.0, 50.0)), Verdict::Same);
        let bounds = c.bounds(&cfg);
        assert!((bounds.0 - 60.0).abs() < 1e-9 && (bounds.1 - 100.0).abs() < 1e-9);
        let spec = |used: (f64, f64), checks: Vec<CandidateCheck>| Speculation {
            own: used,
            used,
            checks,
            scale_free: false,
        };
        let s = spec(
            (50.0, 50.0),
            vec![c.clone(), check(1.2 * t1 * 50.0, true), alt],
        );
        assert_eq!(
            s.verdicts(&cfg, (50.0, 50.0)),
            Some(vec![Verdict::Same; 3]),
            "under the magnitudes used"
        );
        let higher = (55.0, 50.0);
        assert_eq!(s.verdicts(&cfg, higher), Some(vec![Verdict::Same; 3]));
        let higher = (61.0, 50.0);
        assert_eq!(s.verdicts(&cfg, higher), None, "the first one changes");
        let s2 = spec((50.0, 50.0), s.checks[1..].to_vec());
        assert_eq!(
            s2.verdicts(&cfg, higher),
            Some(vec![Verdict::Gone, Verdict::Alternative])
        );
        // A zero magnitude kept no peak: nothing can be said under a larger one.
        assert_eq!(spec((0.0, 50.0), vec![]).verdicts(&cfg, higher), None);
        // Nor under a magnitude whose follow-up threshold rounds to zero (a denormal): the
        // search took no crossing there, and would under a larger one.
        let tiny = 8.0 * f64::from_bits(1);
        assert_eq!(FOLLOW_UP_FRAC * t1 * tiny, 0.0);
        assert_eq!(
            spec((tiny, 50.0), vec![]).verdicts(&cfg, (2.0 * tiny, 50.0)),
            None
        );
        let free = Speculation {
            scale_free: true,
            ..spec((0.0, 0.0), vec![])
        };
        assert_eq!(free.verdicts(&cfg, higher), Some(vec![]));
    }

    #[test]
    fn edge_cases() {
        let c = AnalysisConfig::default();
        assert!(detect_strikes(&[], &[], 1e-3, &c).unwrap().is_empty());
        assert!(detect_strikes(&[1.0; 3], &[1.0; 3], 1e-3, &c)
            .unwrap()
            .is_empty());
        assert!(
            detect_strikes(&[50.0; 1000], &[0.0; 1000], 1e-3, &c)
                .unwrap()
                .is_empty(),
            "flat log"
        );
        assert!(matches!(
            detect_strikes(&[1.0; 10], &[1.0; 9], 1e-3, &c),
            Err(AnalyzeError::LengthMismatch { .. })
        ));
    }
}
