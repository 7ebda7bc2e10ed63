//! Peak finding with MATLAB `findpeaks` semantics (used by
//! `alg:HammerStrikeDetection` and `alg:hammerStrikeTimeLC`).
//!
//! * A peak is a sample higher than both neighbours; a plateau (`x[i-1] < x[i] = … = x[j] >
//!   x[j+1]`) is one peak at its first sample. The ends of the signal are never peaks, and NaN
//!   is a border like an end: the signal is cut into NaN-free stretches.
//! * Prominence: extend a horizontal line left and right from the peak until the signal rises
//!   strictly above it or the stretch ends; on each side take the minimum; the prominence is the
//!   peak height above the higher of the two minima (the same definition as SciPy's). Computed
//!   for all peaks in O(n) with monotone stacks.
//! * Width at half prominence: the reference level is `x[p] - prominence / 2`; on each side the
//!   width ends where the signal crosses the level, by linear interpolation between samples.
//!   MATLAB's clamp: it never extends past the lowest point (the saddle) between the peak and the
//!   nearest sample at least as high as the peak. So next to an equal-height peak the width stops
//!   at the valley between them (`[0 3 2 3 0]` gives widths 1.5, not SciPy's 3). Where a valley
//!   bottom is flat, the bound is the bottom sample nearest the peak.
//! * Widths are in samples; multiply by the sample period for time.
//! * Optional bounded search ([`PeakOptions::half_window`], SciPy's `wlen / 2`): the bases are
//!   sought no further than `W` samples either side of the peak. The detector uses it so that a
//!   peak's prominence depends only on the signal within `W` of it, which is what lets a streaming
//!   or chunked detector give exactly the whole-array answer (a named deviation from MATLAB, whose
//!   search is unbounded; see [`crate::detect`]).

use crate::AnalyzeError;

/// A peak of a signal.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Peak {
    pub index: usize,
    pub value: f64,
    pub prominence: f64,
    /// Width at half prominence, samples.
    pub width: f64,
    /// Left and right ends of the width, fractional sample positions.
    pub left_ip: f64,
    pub right_ip: f64,
}

/// Selection like MATLAB's `MinPeakProminence` and `MinPeakWidth` (in samples); 0 keeps all.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PeakOptions {
    pub min_prominence: f64,
    pub min_width: f64,
    /// Search the bases at most this many samples either side of the peak (`None`: unbounded,
    /// MATLAB's rule).
    pub half_window: Option<usize>,
}

/// Per candidate (ascending), scanning `x` forward (`forward`) or backward: the nearest index on
/// the side scanned from whose value is strictly greater (`strict`) or at least as great, and the
/// minimum (value, index nearest to the candidate) of the samples strictly between that index and
/// the candidate, the candidate included. One monotone stack over all samples, O(n); outputs only
/// at the candidates.
fn bases(
    x: &[f64],
    strict: bool,
    forward: bool,
    cands: &[usize],
) -> Vec<(Option<usize>, f64, usize)> {
    let n = x.len();
    let mut out = vec![(None, 0.0, 0); cands.len()];
    // Stack of (index, min value of its region, index of that min).
    let mut stack: Vec<(usize, f64, usize)> = Vec::new();
    let mut ci: isize = if forward { 0 } else { cands.len() as isize - 1 };
    for step in 0..n {
        let i = if forward { step } else { n - 1 - step };
        let v = x[i];
        let (mut mv, mut mi) = (v, i);
        while let Some(&(j, jm, jmi)) = stack.last() {
            let pop = if strict { x[j] <= v } else { x[j] < v };
            if !pop {
                break;
            }
            // Ties in the min go to the sample nearer to i: keep (mv, mi) on equality.
            if jm < mv {
                mv = jm;
                mi = jmi;
            }
            stack.pop();
        }
        if ci >= 0 && (ci as usize) < cands.len() && cands[ci as usize] == i {
            out[ci as usize] = (stack.last().map(|e| e.0), mv, mi);
            ci += if forward { 1 } else { -1 };
        }
        stack.push((i, mv, mi));
    }
    out
}

/// Range minima by blocks: per block of [`BlockMin::B`] samples, its minimum and the first and
/// last index where it occurs. A query scans the partial blocks at its ends and the block
/// minima between: O(B + range / B).
struct BlockMin<'a> {
    x: &'a [f64],
    mins: Vec<(f64, usize, usize)>,
}

impl<'a> BlockMin<'a> {
    const B: usize = 128;

    fn new(x: &'a [f64]) -> Self {
        let mins = x
            .chunks(Self::B)
            .enumerate()
            .map(|(b, c)| {
                let m = c.iter().copied().fold(f64::INFINITY, f64::min);
                let first = c.iter().position(|&v| v == m).unwrap_or(0);
                let last = c.iter().rposition(|&v| v == m).unwrap_or(0);
                (m, b * Self::B + first, b * Self::B + last)
            })
            .collect();
        Self { x, mins }
    }

    /// Minimum of `x[a..=b]` and its largest index (nearest to `b`).
    fn min_nearest_end(&self, a: usize, b: usize) -> (f64, usize) {
        let (mut best, mut at) = (f64::INFINITY, b);
        let mut k = b as isize;
        // Backward from b: strictly smaller replaces, so ties stay nearest to b.
        while k >= a as isize {
            let i = k as usize;
            if i % Self::B == Self::B - 1 && i + 1 >= Self::B && (i + 1 - Self::B) >= a {
                let (m, _, last) = self.mins[i / Self::B];
                if m < best {
                    (best, at) = (m, last);
                }
                k -= Self::B as isize;
                continue;
            }
            if self.x[i] < best {
                (best, at) = (self.x[i], i);
            }
            k -= 1;
        }
        (best, at)
    }

    /// Minimum of `x[a..=b]` and its smallest index (nearest to `a`).
    fn min_nearest_start(&self, a: usize, b: usize) -> (f64, usize) {
        let (mut best, mut at) = (f64::INFINITY, a);
        let mut i = a;
        while i <= b {
            if i.is_multiple_of(Self::B) && i + Self::B - 1 <= b {
                let (m, first, _) = self.mins[i / Self::B];
                if m < best {
                    (best, at) = (m, first);
                }
                i += Self::B;
                continue;
            }
            if self.x[i] < best {
                (best, at) = (self.x[i], i);
            }
            i += 1;
        }
        (best, at)
    }
}

/// The loose base of candidate `p` towards one side by a direct walk: the minimum (nearest to `p`
/// on ties) of the samples before the first one at least as high as `x[p]`, no further than
/// `limit` (inclusive).
fn loose_walk(x: &[f64], p: usize, limit: usize, forward: bool) -> usize {
    let v = x[p];
    let (mut best, mut k) = (p, p);
    loop {
        if k == limit {
            return best;
        }
        k = if forward { k + 1 } else { k - 1 };
        if x[k] >= v {
            return best;
        }
        if x[k] < x[best] {
            best = k;
        }
    }
}

/// Blocks past a candidate's own that the pre-filter's block test looks at on each side.
const BLOCK_STEPS: usize = 4;

/// Visits of the pre-filter's first, short walk on each side of a candidate.
const SHORT_WALK: usize = 8;

/// The pre-filter's walks visit at most this many samples and blocks per sample of the
/// stretch in all, else the stacks take over (a visit costs a fraction of a sample's work in
/// the two stack passes; the cap bounds signals where many candidates walk far, such as a slow
/// sine without noise).
const WALK_BUDGET_PER_SAMPLE: usize = 16;

/// Per block of [`BLOCK`] samples of a stretch: its minimum and maximum, for walks that skip
/// whole blocks and for ruling out a block's candidates at once.
struct Blocks {
    mins: Vec<f64>,
    maxs: Vec<f64>,
}

const BLOCK: usize = 64;

/// The minimum and maximum of a non-empty NaN-free slice, by four running pairs (branch-free, so
/// the compiler can keep them in vector registers).
fn min_max(c: &[f64]) -> (f64, f64) {
    let (mut lo, mut hi) = ([c[0]; 4], [c[0]; 4]);
    let mut chunks = c.chunks_exact(4);
    for q in &mut chunks {
        for k in 0..4 {
            lo[k] = if q[k] < lo[k] { q[k] } else { lo[k] };
            hi[k] = if q[k] > hi[k] { q[k] } else { hi[k] };
        }
    }
    for (k, &u) in chunks.remainder().iter().enumerate() {
        lo[k] = if u < lo[k] { u } else { lo[k] };
        hi[k] = if u > hi[k] { u } else { hi[k] };
    }
    let pick = |a: f64, b: f64, lower: bool| if (b < a) == lower { b } else { a };
    (
        pick(pick(lo[0], lo[1], true), pick(lo[2], lo[3], true), true),
        pick(pick(hi[0], hi[1], false), pick(hi[2], hi[3], false), false),
    )
}

impl Blocks {
    fn new(x: &[f64]) -> Self {
        let (mins, maxs) = x.chunks(BLOCK).map(min_max).unzip();
        Self { mins, maxs }
    }

    /// Whether, judged from the block minima and maxima alone, the base region of candidate `p`
    /// towards `limit` (inclusive; up to the first sample strictly higher than `x[p]`, or
    /// `limit`) holds only samples less than `thr` below `x[p]`: `p`'s block and the blocks
    /// after it in that direction all have their minima less than `thr` below it, until one
    /// whose maximum is higher than `x[p]` or that reaches `limit`. `false` means not shown
    /// within `steps` blocks past `p`'s own.
    fn shallow(
        &self,
        x: &[f64],
        p: usize,
        limit: usize,
        forward: bool,
        thr: f64,
        steps: usize,
    ) -> bool {
        let v = x[p];
        // Not `>=`: with infinite samples the difference may be NaN, which shows nothing.
        let shallow_block = |b: usize| v - self.mins[b] < thr;
        let mut b = p / BLOCK;
        if !shallow_block(b) {
            return false;
        }
        for _ in 0..steps {
            if forward {
                if limit < (b + 1) * BLOCK {
                    return true;
                }
                b += 1;
            } else {
                if limit >= b * BLOCK {
                    return true;
                }
                b -= 1;
            }
            if !shallow_block(b) {
                return false;
            }
            if self.maxs[b] > v {
                return true;
            }
        }
        false
    }

    /// From candidate `p` towards `limit` (inclusive): the minimum of the samples before the
    /// first one higher than `x[p]` (`strict`) or at least as high, `p` included, and its index
    /// nearest to `p` on ties; with the number of samples and blocks visited. With `depth`, the
    /// walk also ends (returning that sample) at the first sample at least `depth` below `x[p]`.
    /// `None` if it has not ended after `max_visits` visits.
    #[allow(clippy::too_many_arguments)]
    fn walk(
        &self,
        x: &[f64],
        p: usize,
        limit: usize,
        forward: bool,
        strict: bool,
        depth: Option<f64>,
        max_visits: usize,
    ) -> Option<(f64, usize, usize)> {
        let v = x[p];
        let stops = |u: f64| if strict { u > v } else { u >= v };
        let deep = |u: f64| depth.is_some_and(|d| v - u >= d);
        // The minimum so far: at a sample, or in a skipped block (its index found at the end).
        let (mut best, mut at, mut k, mut visits) = (v, p, p, 0);
        let mut in_block = None;
        while k != limit {
            if visits == max_visits {
                return None;
            }
            visits += 1;
            // The next whole block between k and limit, skipped if nothing in it stops the walk.
            let (next, block) = if forward {
                let nk = k + 1;
                (
                    nk,
                    (nk % BLOCK == 0 && nk + BLOCK - 1 <= limit).then_some(nk / BLOCK),
                )
            } else {
                let nk = k - 1;
                (
                    nk,
                    (nk % BLOCK == BLOCK - 1 && nk + 1 >= limit + BLOCK).then_some(nk / BLOCK),
                )
            };
            if let Some(b) = block {
                if !stops(self.maxs[b]) && !deep(self.mins[b]) {
                    let m = self.mins[b];
                    if m < best {
                        (best, in_block) = (m, Some(b));
                    }
                    k = if forward {
                        next + BLOCK - 1
                    } else {
                        next + 1 - BLOCK
                    };
                    continue;
                }
            }
            k = next;
            if stops(x[k]) {
                break;
            }
            if x[k] < best {
                (best, at, in_block) = (x[k], k, None);
            }
            if deep(x[k]) {
                break;
            }
        }
        if let Some(b) = in_block {
            // The block's sample equal to its minimum that is nearest to `p`.
            let block = &x[b * BLOCK..(b + 1) * BLOCK];
            let i = if forward {
                block.iter().position(|&u| u == best)
            } else {
                block.iter().rposition(|&u| u == best)
            };
            at = b * BLOCK + i.expect("a block holds its minimum");
        }
        Some((best, at, visits))
    }
}

/// Samples either side of a candidate that [`near_higher_no_dip`] looks at.
const NEAR: usize = 8;

/// Whether the samples within [`NEAR`] of `p` (and within `lo ..= hi`) hold one higher than
/// `x[p]` and none at least `thr` below it. Then the side of that higher sample has its base
/// region's minimum less than `thr` below the peak, so the prominence is below `thr`: the
/// candidate is ruled out with one branch-free pass over 2 [`NEAR`] + 1 samples (most
/// candidates of a noisy signal are).
fn near_higher_no_dip(x: &[f64], p: usize, lo: usize, hi: usize, thr: f64, w: usize) -> bool {
    let near = &x[p.saturating_sub(w).max(lo)..=(p + w).min(hi)];
    // Four running maxima and minima, so that the comparisons do not wait on each other.
    let (mut hi4, mut lo4) = ([f64::NEG_INFINITY; 4], [f64::INFINITY; 4]);
    let mut chunks = near.chunks_exact(4);
    for c in &mut chunks {
        for k in 0..4 {
            hi4[k] = if c[k] > hi4[k] { c[k] } else { hi4[k] };
            lo4[k] = if c[k] < lo4[k] { c[k] } else { lo4[k] };
        }
    }
    for (k, &u) in chunks.remainder().iter().enumerate() {
        hi4[k] = if u > hi4[k] { u } else { hi4[k] };
        lo4[k] = if u < lo4[k] { u } else { lo4[k] };
    }
    let v = x[p];
    let higher = hi4.iter().any(|&m| m > v);
    let deep = lo4.iter().any(|&m| v - m >= thr);
    higher && !deep
}

/// With a prominence threshold, the peaks of a stretch by direct walks that skip whole blocks.
///
/// A candidate is ruled out as soon as one side's base region (up to the first sample strictly
/// higher, or the window's edge) is found to hold only samples less than the threshold below
/// the peak: the higher of the two sides' minima is then less than the threshold below the peak.
/// On a noisy signal (a local maximum every few samples, a higher sample a few samples away):
/// - A candidate below its block's maximum and less than the threshold above its block's
///   minimum is ruled out at once: the side towards the block's maximum reaches a higher
///   sample (or the window's edge) without leaving the block. So in a block whose range is
///   below the threshold only the samples equal to its maximum are looked at.
/// - A side can be shown shallow from the block minima and maxima alone ([`Blocks::shallow`]);
///   that rules out most blocks' maxima.
/// - Most of the rest are ruled out by [`near_higher_no_dip`] over [`NEAR`] and then 8 [`NEAR`]
///   samples either side, and most others by a few steps of the walks.
/// - The few that remain get the full walks for their prominence and saddles.
///
/// The same peaks, figures and order as the monotone stacks over [`candidates`] (the
/// definitions are the same); `None` (use the stacks) when the threshold is not positive or
/// when the walks would visit more than `n` samples and blocks in all.
fn prefiltered(x: &[f64], offset: usize, opts: &PeakOptions) -> Option<Vec<Peak>> {
    let n = x.len();
    let thr = opts.min_prominence;
    if thr.is_nan() || thr <= 0.0 || n < 3 {
        return None;
    }
    let bounds = |p: usize| match opts.half_window {
        Some(w) => (p.saturating_sub(w), (p + w).min(n - 1)),
        None => (0, n - 1),
    };
    let blocks = Blocks::new(x);
    let mut budget = WALK_BUDGET_PER_SAMPLE * n;
    let mut spend = |visits: usize| -> Option<()> {
        budget = budget.checked_sub(visits)?;
        Some(())
    };
    let mut out = Vec::new();
    let mut cands = Vec::with_capacity(BLOCK / 2 + 1);
    for (b, (&lowest, &highest)) in blocks.mins.iter().zip(&blocks.maxs).enumerate() {
        // Candidates lie in 1 .. n - 1.
        let (from, to) = ((b * BLOCK).max(1), ((b + 1) * BLOCK).min(n - 1));
        cands.clear();
        if highest - lowest < thr {
            // Only the samples equal to the maximum can pass (see above).
            for i in from..to {
                if x[i] == highest && is_candidate(x, i) {
                    cands.push(i);
                }
            }
        } else {
            candidates_in(x, from, to, &mut cands);
        }
        for &p in &cands {
            let (lo, hi) = bounds(p);
            let v = x[p];
            if v < highest && v - lowest < thr
                || blocks.shallow(x, p, lo, false, thr, BLOCK_STEPS)
                || blocks.shallow(x, p, hi, true, thr, BLOCK_STEPS)
                || near_higher_no_dip(x, p, lo, hi, thr, NEAR)
                || near_higher_no_dip(x, p, lo, hi, thr, 8 * NEAR)
            {
                continue;
            }
            // Whether one side is shallower than the threshold (which rules the candidate out),
            // or `None` if its walk has not ended within `max_visits`.
            let mut shallow =
                |limit: usize, forward: bool, max_visits: usize| -> Option<Option<bool>> {
                    let r = blocks.walk(x, p, limit, forward, true, Some(thr), max_visits);
                    spend(r.map_or(max_visits, |r| r.2))?;
                    Some(r.map(|(m, _, _)| v - m < thr))
                };
            // Each side first gets a short walk (the nearer higher sample is usually a few
            // samples away on one side, while the other side may run far along a slope), then
            // an unlimited one.
            let left = shallow(lo, false, SHORT_WALK)?;
            if left == Some(true) {
                continue;
            }
            let right = shallow(hi, true, SHORT_WALK)?;
            if right == Some(true) {
                continue;
            }
            let quick = [left, right];
            if quick[0].is_none() && shallow(lo, false, usize::MAX)? == Some(true)
                || quick[1].is_none() && shallow(hi, true, usize::MAX)? == Some(true)
            {
                continue;
            }
            let mut full = |limit: usize, forward: bool, strict: bool| -> Option<(f64, usize)> {
                let (m, at, visits) = blocks
                    .walk(x, p, limit, forward, strict, None, usize::MAX)
                    .unwrap_or((v, p, 0));
                spend(visits)?;
                Some((m, at))
            };
            let (lmin, rmin) = (full(lo, false, true)?.0, full(hi, true, true)?.0);
            let prominence = v - lmin.max(rmin);
            if prominence >= thr {
                let (lb, rb) = (full(lo, false, false)?.1, full(hi, true, false)?.1);
                out.push(with_width(x, p, prominence, lb, rb, offset));
            }
        }
    }
    Some(out)
}

fn peaks_in_stretch(x: &[f64], offset: usize, opts: &PeakOptions, out: &mut Vec<Peak>) {
    if x.len() < 3 {
        return;
    }
    if let Some(peaks) = prefiltered(x, offset, opts) {
        out.extend(peaks);
        return;
    }
    let cands = candidates(x);
    if !cands.is_empty() {
        stacked(x, &cands, offset, opts, out);
    }
}

/// Whether `1 <= i < n - 1` is a candidate peak: higher than the sample before it and than the
/// one after, or the start of a plateau that ends with a drop.
fn is_candidate(x: &[f64], i: usize) -> bool {
    x[i] > x[i - 1] && drops_after(x, plateau_end(x, i))
}

/// The last sample of the run of samples equal to `x[i]` that starts at `i`.
fn plateau_end(x: &[f64], i: usize) -> usize {
    let mut j = i;
    while j + 1 < x.len() && x[j + 1] == x[i] {
        j += 1;
    }
    j
}

/// Whether the sample after `j` is lower than `x[j]` (an end is not).
fn drops_after(x: &[f64], j: usize) -> bool {
    j + 1 < x.len() && x[j + 1] < x[j]
}

/// Candidate peaks of a stretch of 3 samples or more (plateaus at their first sample).
fn candidates(x: &[f64]) -> Vec<usize> {
    let mut cands = Vec::with_capacity(x.len() / 2 + 1);
    candidates_in(x, 1, x.len() - 1, &mut cands);
    cands
}

/// Appends the candidate peaks `from <= i < to` of a stretch (`1 <= from`, `to <= n - 1`) to
/// `out`, ascending.
///
/// A sample higher than both neighbours is written at the next place and kept by advancing
/// the count by the comparison's outcome, without a branch (on a noisy signal a branch on it
/// is mispredicted about every other sample); only the start of a plateau, a sample higher
/// than the one before and equal to the one after, is followed to the plateau's end (the
/// samples inside a plateau are not candidates). Two candidates are at least two samples
/// apart, so `(to - from) / 2 + 1` places hold them all.
fn candidates_in(x: &[f64], from: usize, to: usize, out: &mut Vec<usize>) {
    if from >= to {
        return;
    }
    let start = out.len();
    out.resize(start + (to - from) / 2 + 1, 0);
    let cands = &mut out[start..];
    let mut k = 0;
    let mut i = from;
    while i < to {
        let (a, b, c) = (x[i - 1], x[i], x[i + 1]);
        if b > a && b == c {
            let j = plateau_end(x, i);
            if drops_after(x, j) {
                cands[k] = i;
                k += 1;
            }
            i = j + 1;
            continue;
        }
        cands[k] = i;
        k += usize::from(b > a && b > c);
        i += 1;
    }
    out.truncate(start + k);
}

/// The peaks among the candidates `cands` of a stretch by monotone stacks over all its samples.
fn stacked(x: &[f64], cands: &[usize], offset: usize, opts: &PeakOptions, out: &mut Vec<Peak>) {
    let n = x.len();
    let half_window = opts.half_window;
    // A side whose higher sample lies beyond the window takes the minimum of the window instead
    // (the region `(max(higher, p - W - 1), p]`).
    let beyond = |higher: Option<usize>, p: usize, w: usize| match higher {
        None => true,
        Some(h) => h.abs_diff(p) > w,
    };
    let (ls, rs) = (bases(x, true, true, cands), bases(x, true, false, cands));
    // Window minima per candidate and side, where a bounded search needs them (only the
    // candidates with no higher sample within the window): range-minimum queries over blocks.
    let windowed = half_window.map(|w| {
        let blocks = BlockMin::new(x);
        let mins = |left: bool| -> Vec<(f64, usize)> {
            let side = if left { &ls } else { &rs };
            cands
                .iter()
                .enumerate()
                .map(|(c, &p)| {
                    if !beyond(side[c].0, p, w) {
                        return (f64::NAN, p);
                    }
                    if left {
                        blocks.min_nearest_end(p.saturating_sub(w), p)
                    } else {
                        blocks.min_nearest_start(p, (p + w).min(n - 1))
                    }
                })
                .collect()
        };
        (w, mins(true), mins(false))
    });
    let prominence: Vec<f64> = cands
        .iter()
        .enumerate()
        .map(|(c, &p)| {
            let (mut lmin, mut rmin) = (ls[c].1, rs[c].1);
            if let Some((w, lw, rw)) = &windowed {
                if beyond(ls[c].0, p, *w) {
                    lmin = lw[c].0;
                }
                if beyond(rs[c].0, p, *w) {
                    rmin = rw[c].0;
                }
            }
            x[p] - lmin.max(rmin)
        })
        .collect();
    // Only the peaks passing the prominence need their widths.
    let keep: Vec<usize> = (0..cands.len())
        .filter(|&c| prominence[c] >= opts.min_prominence)
        .collect();
    // Width bounds: the saddle towards the nearest sample >= v on each side (or the border, or
    // the window's edge). Few survivors: a direct walk each; else the O(n) stacks.
    let saddles: Vec<(usize, usize)> = if keep.len() * 8 < cands.len() {
        keep.iter()
            .map(|&c| {
                let p = cands[c];
                let (lo, hi) = match half_window {
                    Some(w) => (p.saturating_sub(w), (p + w).min(n - 1)),
                    None => (0, n - 1),
                };
                (loose_walk(x, p, lo, false), loose_walk(x, p, hi, true))
            })
            .collect()
    } else {
        let (ll, rl) = (bases(x, false, true, cands), bases(x, false, false, cands));
        keep.iter()
            .map(|&c| {
                let p = cands[c];
                let (mut lb, mut rb) = (ll[c].2, rl[c].2);
                if let Some((w, lw, rw)) = &windowed {
                    if beyond(ll[c].0, p, *w) {
                        lb = lw[c].1;
                    }
                    if beyond(rl[c].0, p, *w) {
                        rb = rw[c].1;
                    }
                }
                (lb, rb)
            })
            .collect()
    };
    for (&c, &(lb, rb)) in keep.iter().zip(&saddles) {
        out.push(with_width(x, cands[c], prominence[c], lb, rb, offset));
    }
}

/// The peak at `p` with its width at half prominence, the crossings sought no further than the
/// saddles `lb <= p <= rb`.
fn with_width(x: &[f64], p: usize, prominence: f64, lb: usize, rb: usize, offset: usize) -> Peak {
    let v = x[p];
    let reference = v - prominence / 2.0;
    let mut k = p;
    while k > lb && x[k] > reference {
        k -= 1;
    }
    let left_ip = if x[k] > reference {
        lb as f64
    } else {
        k as f64 + (reference - x[k]) / (x[k + 1] - x[k])
    };
    let mut k = p;
    while k < rb && x[k] > reference {
        k += 1;
    }
    let right_ip = if x[k] > reference {
        rb as f64
    } else {
        k as f64 - (reference - x[k]) / (x[k - 1] - x[k])
    };
    Peak {
        index: p + offset,
        value: v,
        prominence,
        width: right_ip - left_ip,
        left_ip: left_ip + offset as f64,
        right_ip: right_ip + offset as f64,
    }
}

/// All peaks of `x` passing `opts`, in order.
pub fn find_peaks(x: &[f64], opts: &PeakOptions) -> Result<Vec<Peak>, AnalyzeError> {
    if opts.min_prominence.is_nan() || opts.min_width.is_nan() {
        return Err(AnalyzeError::NotPositive {
            name: "peak options",
            value: f64::NAN,
        });
    }
    let mut out = Vec::new();
    for (start, end) in stretches(x) {
        peaks_in_stretch(&x[start..end], start, opts, &mut out);
    }
    out.retain(|p| p.prominence >= opts.min_prominence && p.width >= opts.min_width);
    Ok(out)
}

/// The NaN-free stretches of `x` (half-open index ranges), in order.
fn stretches(x: &[f64]) -> impl Iterator<Item = (usize, usize)> + '_ {
    let mut start = 0;
    std::iter::from_fn(move || {
        while start < x.len() && x[start].is_nan() {
            start += 1;
        }
        if start == x.len() {
            return None;
        }
        let end = first_nan(&x[start..]).map_or(x.len(), |k| start + k);
        let s = (start, end);
        start = end;
        Some(s)
    })
}

/// The index of the first NaN of `x`: blocks of 64 tested without a branch per sample (so the
/// test can run in vector registers), then the block holding one searched.
fn first_nan(x: &[f64]) -> Option<usize> {
    let mut base = 0;
    for c in x.chunks(64) {
        if c.iter().fold(false, |any, v| any | v.is_nan()) {
            return c.iter().position(|v| v.is_nan()).map(|k| base + k);
        }
        base += c.len();
    }
    None
}

/// The highest peak of `x` with no selection: `find_peaks(x, &PeakOptions::default())`'s
/// peak of greatest value, the last one of equal values (by [`f64::total_cmp`], as
/// `Iterator::max_by` takes it). Only the candidate of greatest value gets its prominence and
/// width, by direct walks (the definitions of the monotone stacks); should it fail the selection
/// (a figure that is not a number, from infinite samples), every peak is computed.
pub fn highest_peak(x: &[f64]) -> Option<Peak> {
    let by_value = |a: &Peak, b: &Peak| a.value.total_cmp(&b.value);
    let mut best: Option<(usize, usize, usize)> = None;
    for (start, end) in stretches(x) {
        if end - start < 3 {
            continue;
        }
        for c in candidates(&x[start..end]) {
            let i = start + c;
            if best.is_none_or(|(_, _, b)| x[i].total_cmp(&x[b]).is_ge()) {
                best = Some((start, end, i));
            }
        }
    }
    let (start, end, i) = best?;
    let s = &x[start..end];
    let (p, n) = (i - start, s.len());
    let v = s[p];
    // The minimum of each side up to the first strictly higher sample or the stretch's end.
    let side_min = |m: f64, &u: &f64| if u < m { u } else { m };
    let lmin = s[..p]
        .iter()
        .rev()
        .take_while(|&&u| u <= v)
        .fold(v, side_min);
    let rmin = s[p + 1..].iter().take_while(|&&u| u <= v).fold(v, side_min);
    let (lb, rb) = (loose_walk(s, p, 0, false), loose_walk(s, p, n - 1, true));
    let peak = with_width(s, p, v - lmin.max(rmin), lb, rb, start);
    if peak.prominence >= 0.0 && peak.width >= 0.0 {
        return Some(peak);
    }
    find_peaks(x, &PeakOptions::default())
        .ok()?
        .into_iter()
        .max_by(by_value)
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn all(x: &[f64]) -> Vec<Peak> {
        find_peaks(x, &PeakOptions::default()).unwrap()
    }

    /// Hand-checked cases (MATLAB `findpeaks` with 'WidthReference','halfprom').
    #[test]
    fn hand_cases() {
        // Two equal peaks: prominence 3 each, widths clamped at the saddle: 1.5 each.
        let p = all(&[0.0, 3.0, 2.0, 3.0, 0.0]);
        assert_eq!(p.iter().map(|p| p.index).collect::<Vec<_>>(), vec![1, 3]);
        for pk in &p {
            assert_eq!(pk.prominence, 3.0);
            assert!((pk.width - 1.5).abs() < 1e-12, "{pk:?}");
        }
        assert!((p[0].left_ip - 0.5).abs() < 1e-12 && (p[0].right_ip - 2.0).abs() < 1e-12);
        assert!((p[1].left_ip - 2.0).abs() < 1e-12 && (p[1].right_ip - 3.5).abs() < 1e-12);
        // A lower peak beside a higher one: [0 2 1 3 0]: peak 1 prominence 2 - max(0, 1) = 1,
        // reference 1.5, left crossing at 0.75, right at 1.5 (the signal reaches 1 at index 2).
        let p = all(&[0.0, 2.0, 1.0, 3.0, 0.0]);
        assert_eq!((p[0].index, p[0].prominence), (1, 1.0));
        assert!(
            (p[0].left_ip - 0.75).abs() < 1e-12 && (p[0].right_ip - 1.5).abs() < 1e-12,
            "{:?}",
            p[0]
        );
        assert_eq!((p[1].index, p[1].prominence), (3, 3.0));
        // Plateau at its first sample; ends are never peaks; flat and monotone signals have none.
        let p = all(&[1.0, 4.0, 4.0, 4.0, 1.0]);
        assert_eq!((p.len(), p[0].index), (1, 1));
        assert!(all(&[1.0, 5.0, 1.0]).len() == 1 && all(&[5.0, 1.0, 5.0]).is_empty());
        assert!(all(&[2.0; 10]).is_empty() && all(&[1.0, 2.0, 3.0]).is_empty());
        assert!(all(&[]).is_empty() && all(&[1.0]).is_empty());
        // A plateau that runs into the end is not a peak.
        assert!(all(&[0.0, 2.0, 2.0]).is_empty());
    }

    #[test]
    fn nan_is_a_border() {
        // The sample next to a NaN cannot be a peak, and prominence does not look across it.
        let p = all(&[0.0, 5.0, f64::NAN, 1.0, 3.0, 2.0, 9.0, 0.0]);
        let idx: Vec<usize> = p.iter().map(|p| p.index).collect();
        assert_eq!(idx, vec![4, 6]);
        // Peak 3: left minimum 1 (the 5 is behind the NaN), right minimum 2 (before the 9):
        // 3 - max(1, 2) = 1. Peak 9: 9 - max(1, 0) = 8.
        assert_eq!((p[0].prominence, p[1].prominence), (1.0, 8.0));
    }

    #[test]
    fn options_filter() {
        let x = [0.0, 1.0, 0.8, 4.0, 0.0, 0.5, 0.0];
        let p = find_peaks(
            &x,
            &PeakOptions {
                min_prominence: 0.6,
                ..Default::default()
            },
        )
        .unwrap();
        assert_eq!(p.iter().map(|p| p.index).collect::<Vec<_>>(), vec![3]);
        let wide = find_peaks(
            &x,
            &PeakOptions {
                min_width: 1.2,
                ..Default::default()
            },
        )
        .unwrap();
        assert!(wide.iter().all(|p| p.width >= 1.2));
    }

    /// Brute-force definitions of prominence and of the width interval, for the property tests.
    fn brute(x: &[f64], p: usize) -> (f64, f64, f64) {
        brute_w(x, p, usize::MAX)
    }

    /// The same with the bases sought at most `w` samples away.
    fn brute_w(x: &[f64], p: usize, w: usize) -> (f64, f64, f64) {
        let v = x[p];
        let (lo, hi) = (p.saturating_sub(w), p.saturating_add(w).min(x.len() - 1));
        let mut lmin = v;
        let mut i = p;
        while i > lo && x[i - 1] <= v {
            i -= 1;
            lmin = lmin.min(x[i]);
        }
        let mut rmin = v;
        let mut j = p;
        while j < hi && x[j + 1] <= v {
            j += 1;
            rmin = rmin.min(x[j]);
        }
        let prom = v - lmin.max(rmin);
        let reference = v - prom / 2.0;
        // Saddles toward the nearest sample >= v (nearest-to-peak minimum).
        let mut a = p;
        while a > lo && x[a - 1] < v {
            a -= 1;
        }
        let lb = (a..p)
            .rev()
            .fold(p, |best, k| if x[k] < x[best] { k } else { best });
        let mut b = p;
        while b < hi && x[b + 1] < v {
            b += 1;
        }
        let rb = (p + 1..=b).fold(p, |best, k| if x[k] < x[best] { k } else { best });
        let mut l = lb as f64;
        for k in (lb..p).rev() {
            if x[k] <= reference {
                l = k as f64 + (reference - x[k]) / (x[k + 1] - x[k]);
                break;
            }
        }
        let mut r = rb as f64;
        for k in p + 1..=rb {
            if x[k] <= reference {
                r = k as f64 - (reference - x[k]) / (x[k - 1] - x[k]);
                break;
            }
        }
        (prom, l, r)
    }

    proptest! {
        /// Prominence and width equal their brute-force definitions on random signals, with
        /// many ties (values on a coarse grid, like a quantised DAQ or stair steps).
        #[test]
        fn matches_brute_force(v in proptest::collection::vec(0u8..6, 0..120), stairs in 1usize..4) {
            let x: Vec<f64> = v.iter().flat_map(|&k| std::iter::repeat_n(k as f64, stairs)).collect();
            for pk in all(&x) {
                let (prom, l, r) = brute(&x, pk.index);
                prop_assert_eq!(pk.prominence, prom);
                prop_assert!((pk.left_ip - l).abs() < 1e-12 && (pk.right_ip - r).abs() < 1e-12, "{:?} vs {} {}", pk, l, r);
                prop_assert!(pk.width >= 0.0);
            }
            // With a bounded search, the brute force bounded the same way.
            for w in [1usize, 3, 10] {
                let o = PeakOptions { half_window: Some(w), ..Default::default() };
                for pk in find_peaks(&x, &o).unwrap() {
                    let (prom, l, r) = brute_w(&x, pk.index, w);
                    prop_assert_eq!(pk.prominence, prom, "w {} {:?}", w, pk);
                    prop_assert!((pk.left_ip - l).abs() < 1e-12 && (pk.right_ip - r).abs() < 1e-12, "w {} {:?} vs {} {}", w, pk, l, r);
                }
            }
            // A prominence threshold (the walk for the saddles of the few survivors) keeps exactly
            // the peaks of the unfiltered result (the stacks) at or above it.
            for (thr, w) in [(1.5, None), (3.0, None), (2.0, Some(4usize)), (0.5, Some(2))] {
                let o = PeakOptions { min_prominence: thr, half_window: w, ..Default::default() };
                let base = PeakOptions { half_window: w, ..Default::default() };
                let want: Vec<Peak> = find_peaks(&x, &base).unwrap().into_iter().filter(|p| p.prominence >= thr).collect();
                prop_assert_eq!(find_peaks(&x, &o).unwrap(), want);
            }
            // Every strict local maximum (not at an end) is reported.
            for i in 1..x.len().saturating_sub(1) {
                if x[i] > x[i - 1] && x[i] > x[i + 1] {
                    prop_assert!(all(&x).iter().any(|p| p.index == i));
                }
            }
        }
    }

    proptest! {
        /// The highest peak is `find_peaks`' peak of greatest value (the last of equal values),
        /// every figure bit for bit, on signals of few levels (plateaus, equal heights) with NaN
        /// stretches, signed zeros and infinities, and on noisy pulses.
        #[test]
        fn highest_peak_is_the_greatest_of_all(
            v in proptest::collection::vec(0u8..9, 0..200),
            seed in 0u64..1_000_000,
            n in 0usize..3000,
        ) {
            let levels = [0.0, -0.0, 1.0, 2.0, 3.0, f64::NAN, f64::INFINITY, f64::NEG_INFINITY, 2.5];
            let few: Vec<f64> = v.iter().map(|&k| levels[k as usize]).collect();
            let mut pulses = noisy(seed, n, 1.5, 4);
            for i in (0..n).step_by(997) {
                pulses[i] = f64::NAN;
            }
            for x in [few, pulses] {
                let want = all(&x).into_iter().max_by(|a, b| a.value.total_cmp(&b.value));
                let got = highest_peak(&x);
                prop_assert_eq!(got.map(|p| p.index), want.map(|p| p.index));
                let bits = |p: Option<Peak>| p.map(|p| [p.value, p.prominence, p.width, p.left_ip, p.right_ip].map(f64::to_bits));
                prop_assert_eq!(bits(got), bits(want));
            }
        }
    }

    /// By hand: the last of two equal highest peaks; NaN cuts the signal; an infinite peak
    /// (whose width is not a number, so `find_peaks` drops it) gives way to the next highest.
    #[test]
    fn highest_peak_by_hand() {
        let p = highest_peak(&[0.0, 3.0, 1.0, 3.0, 0.0, 2.0, 0.0]).unwrap();
        assert_eq!((p.index, p.prominence), (3, 3.0));
        assert_eq!(
            highest_peak(&[0.0, 5.0, f64::NAN, 1.0, 2.0, 0.0])
                .unwrap()
                .index,
            4
        );
        let inf = [0.0, f64::INFINITY, 0.0, 2.0, 1.0];
        assert_eq!(highest_peak(&inf).unwrap().index, 3);
        assert_eq!(highest_peak(&[1.0, 2.0, 3.0]), None);
        assert_eq!(highest_peak(&[]), None);
    }

    proptest! {
        /// Block range minima equal a scan, with ties to the end asked for.
        #[test]
        fn block_minima(v in proptest::collection::vec(0u8..4, 1..700), a in 0usize..700, len in 0usize..700) {
            let x: Vec<f64> = v.iter().map(|&k| k as f64).collect();
            let a = a % x.len();
            let b = (a + len).min(x.len() - 1);
            let bm = BlockMin::new(&x);
            let m = x[a..=b].iter().copied().fold(f64::INFINITY, f64::min);
            let last = (a..=b).rev().find(|&i| x[i] == m).unwrap();
            let first = (a..=b).find(|&i| x[i] == m).unwrap();
            prop_assert_eq!(bm.min_nearest_end(a, b), (m, last));
            prop_assert_eq!(bm.min_nearest_start(a, b), (m, first));
        }
    }

    proptest! {
        /// A side the block test shows shallow holds, by brute force, only samples less than the
        /// threshold below the candidate (up to the first strictly higher sample or the
        /// window's edge); the block summaries are the slices' minima and maxima; the candidate
        /// scan over consecutive ranges is the whole stretch's.
        #[test]
        fn block_test_and_ranges_agree_with_brute_force(
            steps in proptest::collection::vec(-2i8..=2, 3..700),
            thr in 0.5f64..6.0,
            w in 1usize..700,
            cut in 1usize..700,
        ) {
            // A random walk on a grid of 0.5: blocks of small range, plateaus and equal heights.
            let x: Vec<f64> = steps
                .iter()
                .scan(0.0, |y, &d| {
                    *y += 0.5 * f64::from(d);
                    Some(*y)
                })
                .collect();
            let n = x.len();
            let blocks = Blocks::new(&x);
            for (b, c) in x.chunks(BLOCK).enumerate() {
                let lo = c.iter().copied().fold(f64::INFINITY, f64::min);
                let hi = c.iter().copied().fold(f64::NEG_INFINITY, f64::max);
                prop_assert_eq!((blocks.mins[b], blocks.maxs[b]), (lo, hi));
            }
            let cands = candidates(&x);
            for &p in &cands {
                let (lo, hi) = (p.saturating_sub(w), (p + w).min(n - 1));
                for forward in [false, true] {
                    if !blocks.shallow(&x, p, if forward { hi } else { lo }, forward, thr, BLOCK_STEPS) {
                        continue;
                    }
                    let mut side_min = x[p];
                    let mut i = p;
                    while i != if forward { hi } else { lo } {
                        i = if forward { i + 1 } else { i - 1 };
                        if x[i] > x[p] {
                            break;
                        }
                        side_min = side_min.min(x[i]);
                    }
                    prop_assert!(x[p] - side_min < thr, "p {} forward {} {:?}", p, forward, x);
                }
            }
            let cut = cut.min(n - 1).max(1);
            let mut split = Vec::new();
            candidates_in(&x, 1, cut, &mut split);
            candidates_in(&x, cut, n - 1, &mut split);
            prop_assert_eq!(split, cands);
        }
    }

    /// The pre-filter's peaks, when it applies, and the stacks' (thresholded) on one stretch.
    fn both_paths(x: &[f64], opts: &PeakOptions) -> (Option<Vec<Peak>>, Vec<Peak>) {
        let cands = if x.len() < 3 { vec![] } else { candidates(x) };
        let mut stacks = Vec::new();
        if !cands.is_empty() {
            stacked(x, &cands, 0, opts, &mut stacks);
        }
        stacks.retain(|p| p.prominence >= opts.min_prominence);
        (prefiltered(x, 0, opts), stacks)
    }

    /// A noisy pressure-like signal: pulses on a slow baseline, noise quantised to 0.25 (ties).
    fn noisy(seed: u64, n: usize, noise: f64, pulses: usize) -> Vec<f64> {
        let mut rng = wip_model::rng::Rng::new(seed);
        let centres: Vec<(f64, f64, f64)> = (0..pulses)
            .map(|_| {
                (
                    rng.uniform() * n as f64,
                    5.0 + 30.0 * rng.uniform(),
                    3.0 + 0.05 * n as f64 * rng.uniform(),
                )
            })
            .collect();
        (0..n)
            .map(|i| {
                let t = i as f64;
                let base = 2.0 * (t / 300.0).sin();
                let pulse: f64 = centres
                    .iter()
                    .map(|&(c, h, w)| h * (-((t - c) / w).powi(2)).exp())
                    .sum();
                ((base + pulse + noise * (rng.uniform() - 0.5)) * 4.0).round() / 4.0
            })
            .collect()
    }

    proptest! {
        /// On noisy signals with pulses (the pre-filter's case: a local maximum every few
        /// samples), the pre-filter gives exactly the stacks' peaks above the threshold
        /// (index, prominence, width bounds, bit for bit), bounded window or not.
        #[test]
        fn prefilter_equals_stacks(
            seed in 0u64..1_000_000,
            n in 3usize..3000,
            noise in 0.0f64..3.0,
            pulses in 0usize..8,
            thr in 0.25f64..12.0,
            w in proptest::option::of(1usize..600),
        ) {
            let x = noisy(seed, n, noise, pulses);
            let opts = PeakOptions { min_prominence: thr, half_window: w, ..Default::default() };
            let (pre, stacks) = both_paths(&x, &opts);
            if let Some(pre) = pre {
                prop_assert_eq!(pre, stacks);
            }
        }
    }

    proptest! {
        /// With a threshold (the pre-filter and its near-sample test), `find_peaks` keeps exactly
        /// the peaks of the unthresholded search (the stacks) at or above it, bit for bit, on noisy
        /// pulses cut by NaN stretches, with plateaus and equal heights (a coarse grid).
        #[test]
        fn threshold_equals_stacks_with_nan_and_plateaus(
            seed in 0u64..1_000_000,
            n in 3usize..4000,
            noise in 0.0f64..3.0,
            grid in prop_oneof![Just(0.25f64), Just(2.0)],
            pulses in 0usize..8,
            thr in 0.25f64..12.0,
            w in proptest::option::of(1usize..600),
            nans in proptest::collection::vec((0usize..4000, 1usize..40), 0..4),
        ) {
            let mut x: Vec<f64> = noisy(seed, n, noise, pulses)
                .into_iter()
                .map(|v| (v / grid).round() * grid)
                .collect();
            for (at, len) in nans {
                for v in x.iter_mut().skip(at).take(len) {
                    *v = f64::NAN;
                }
            }
            let o = PeakOptions { min_prominence: thr, half_window: w, ..Default::default() };
            let base = PeakOptions { half_window: w, ..Default::default() };
            let want: Vec<Peak> = find_peaks(&x, &base).unwrap().into_iter().filter(|p| p.prominence >= thr).collect();
            prop_assert_eq!(find_peaks(&x, &o).unwrap(), want);
        }

        /// A candidate the near-sample test rules out has a prominence below the threshold (the
        /// brute-force definition), for every window.
        #[test]
        fn near_test_rules_out_only_low_peaks(
            v in proptest::collection::vec(0u8..8, 3..300),
            thr in 0.5f64..6.0,
            w in 1usize..300,
            near in 1usize..80,
        ) {
            let x: Vec<f64> = v.iter().map(|&k| k as f64).collect();
            for p in candidates(&x) {
                let (lo, hi) = (p.saturating_sub(w), (p + w).min(x.len() - 1));
                if near_higher_no_dip(&x, p, lo, hi, thr, near) {
                    prop_assert!(brute_w(&x, p, w).0 < thr, "p {} {:?}", p, x);
                }
            }
        }
    }

    /// The pre-filter applies where it is meant to and agrees: 20 noisy signals of 20 000
    /// samples (4 psi threshold as the detector's `p_h` search, windows of 5000 samples and
    /// unbounded) all take the pre-filter and give the stacks' peaks; a threshold of 0 and a
    /// signal whose walks are long (10 000 equal peaks over shallow dips, each walking to both
    /// ends) fall back to the stacks.
    #[test]
    fn prefilter_applies_on_noise_and_agrees() {
        for seed in 0..20 {
            let x = noisy(seed, 20_000, 1.5, 30);
            for w in [Some(5000), None] {
                let opts = PeakOptions {
                    min_prominence: 4.0,
                    half_window: w,
                    ..Default::default()
                };
                let (pre, stacks) = both_paths(&x, &opts);
                assert!(!stacks.is_empty());
                assert_eq!(pre, Some(stacks), "seed {seed}, window {w:?}");
            }
        }
        // Equal peaks over shallow dips: every candidate's walks run to the stretch's ends.
        let comb: Vec<f64> = (0..=20_000)
            .map(|i| {
                if i % 20_000 == 0 {
                    0.0
                } else {
                    [0.5, 1.0][i % 2]
                }
            })
            .collect();
        let opts = PeakOptions {
            min_prominence: 1.0,
            ..Default::default()
        };
        let (pre, stacks) = both_paths(&comb, &opts);
        assert_eq!((pre, stacks.len()), (None, 10_000), "walks over the budget");
        let zero = PeakOptions::default();
        assert_eq!(both_paths(&noisy(1, 2000, 1.5, 3), &zero).0, None);
    }

    /// The committed 50 kHz log's `p_h` with the detector's search (4 psi, 0.5 s window): the
    /// pre-filter applies and finds the stacks' peaks.
    #[test]
    fn prefilter_equals_stacks_on_the_50khz_log() {
        let path =
            std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../testdata/lc50k.csv");
        let log = crate::condition::Log::read(&path, &wip_telemetry::Channels::default()).unwrap();
        let opts = PeakOptions {
            min_prominence: 4.0,
            half_window: Some((0.5 / log.dt_s).round() as usize),
            ..Default::default()
        };
        let (pre, stacks) = both_paths(&log.ph_psig, &opts);
        assert!(stacks.len() >= 6, "{}", stacks.len());
        assert_eq!(pre, Some(stacks));
    }

    /// The candidate scan as a plain loop with a branch per sample: the reference of the
    /// branch-free one.
    fn candidates_by_branches(x: &[f64]) -> Vec<usize> {
        let n = x.len();
        let mut cands = Vec::new();
        let mut i = 1;
        while i < n - 1 {
            if x[i] > x[i - 1] {
                let mut j = i;
                while j + 1 < n && x[j + 1] == x[i] {
                    j += 1;
                }
                if j + 1 < n && x[j + 1] < x[i] {
                    cands.push(i);
                }
                i = j + 1;
            } else {
                i += 1;
            }
        }
        cands
    }

    proptest! {
        #[test]
        fn candidate_scan_equals_the_branching_scan(
            levels in proptest::collection::vec(0u8..5, 3..400),
            inf in proptest::bool::ANY,
        ) {
            // Few levels: plateaus at every height, rises and drops onto them, equal peaks.
            let x: Vec<f64> = levels
                .iter()
                .map(|&l| if inf && l == 4 { f64::INFINITY } else { l as f64 * 0.5 - 1.0 })
                .collect();
            prop_assert_eq!(candidates(&x), candidates_by_branches(&x));
        }
    }
}
