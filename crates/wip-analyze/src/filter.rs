//! Zero-phase moving mean (paper `eq:t_hfind`: "a moving-mean low-pass filter,
//! applied both forward and backward to account for any phase lag, with a moving window of
//! 0.0016 s").
//!
//! This is MATLAB's `filtfilt(ones(1,N)/N, 1, x)`:
//! 1. pad both ends by odd reflection, `3(N-1)` samples (`2 x[0] - x[k]`, `2 x[n-1] - x[n-1-k]`),
//!    fewer when the signal is shorter (then `n - 1`, as SciPy's `padlen` rule);
//! 2. run the causal N-tap mean forward from the steady state of the first padded sample;
//! 3. run it again over the reversed result, from the steady state of its first sample;
//! 4. reverse and drop the padding.
//!
//! The window is `N = round(0.0016 s * rate)`, at least 1 ([`window_len`]); N = 1 is the identity.
//! NaN spreads over the samples whose windows reach it, as in MATLAB.

use crate::AnalyzeError;

/// The paper's filter window (`eq:t_hfind`): 1.6 ms.
pub const WINDOW_S: f64 = 0.0016;

/// `N = round(0.0016 s * rate)`, at least 1.
pub fn window_len(sample_rate_hz: f64) -> usize {
    ((WINDOW_S * sample_rate_hz).round() as usize).max(1)
}

/// Period, in samples of the log, of the exact re-summation of the running sums of an `n`-tap
/// mean: `4 n`, at least 8. Short, so that a stretch of the log needs few samples beyond its
/// end to be exact ([`part_margin`]: 13 ms at 1 kHz, 8 ms at 50 kHz), which is what a live
/// detector waits for; each re-summation costs `n` additions, a quarter of an addition per sample.
pub fn resync_period(n: usize) -> usize {
    (4 * n).max(8)
}

/// The phase of log index `g` on the re-summation grid of `period`, and the step to the next
/// (or previous) index: a counter instead of a division per sample.
#[derive(Clone, Copy)]
struct Grid {
    phase: i64,
    period: i64,
}

impl Grid {
    fn at(g: i64, period: i64) -> Self {
        Self {
            phase: g.rem_euclid(period),
            period,
        }
    }

    fn on(&self) -> bool {
        self.phase == 0
    }

    fn next(&mut self) {
        self.phase += 1;
        if self.phase == self.period {
            self.phase = 0;
        }
    }

    fn prev(&mut self) {
        self.phase = if self.phase == 0 {
            self.period - 1
        } else {
            self.phase - 1
        };
    }
}

/// Causal N-tap mean of `y` into `out` (same length), starting from the steady state of input
/// `y[0]` (as if the input had been `y[0]` forever). A running sum, re-summed exactly (oldest
/// input first) where `grid` (the log index of `y[0]`, stepped forward) is on the grid and
/// wherever it stops being finite, which bounds rounding and, because the grid is tied to the
/// sample's index in the log, makes each output a function of the log alone, not of where this
/// stretch of it began.
fn causal_mean_forward(y: &[f64], out: &mut [f64], n: usize, mut grid: Grid) {
    let x0 = y[0];
    let mut sum = x0 * n as f64;
    let inv = 1.0 / n as f64;
    for (i, (&yi, o)) in y.iter().zip(out.iter_mut()).enumerate() {
        let old = if i >= n { y[i - n] } else { x0 };
        sum += yi - old;
        if grid.on() || !sum.is_finite() {
            sum = if i + 1 >= n {
                y[i + 1 - n..=i].iter().sum()
            } else {
                std::iter::repeat_n(x0, n - 1 - i)
                    .chain(y[..=i].iter().copied())
                    .sum()
            };
        }
        *o = sum * inv;
        grid.next();
    }
}

/// The same causal mean run over `f` from its last sample to sample `from` (the time-reversed
/// signal), `grid` being the log index of `f`'s last sample stepped backward; the output for
/// sample `j` goes to `out[j - from]`.
fn causal_mean_backward(f: &[f64], from: usize, out: &mut [f64], n: usize, mut grid: Grid) {
    let total = f.len();
    let x0 = f[total - 1];
    let mut sum = x0 * n as f64;
    let inv = 1.0 / n as f64;
    for j in (from..total).rev() {
        let old = if j + n < total { f[j + n] } else { x0 };
        sum += f[j] - old;
        if grid.on() || !sum.is_finite() {
            sum = if j + n <= total {
                f[j..j + n].iter().rev().sum()
            } else {
                std::iter::repeat_n(x0, j + n - total)
                    .chain(f[j..].iter().rev().copied())
                    .sum()
            };
        }
        out[j - from] = sum * inv;
        grid.prev();
    }
}

/// Zero-phase N-sample moving mean of `x`.
pub fn zero_phase_mean(x: &[f64], n: usize) -> Result<Vec<f64>, AnalyzeError> {
    zero_phase_mean_part(x, n, 0, true, true)
}

/// Samples at each cut end of a [`zero_phase_mean_part`] whose values are not exact.
pub fn part_margin(n: usize) -> usize {
    if n <= 1 {
        0
    } else {
        n + resync_period(n) + 1
    }
}

/// Zero-phase mean of a stretch `x` of a log, its first sample being sample `g0` of the log.
/// `at_start` / `at_end`: the stretch begins / ends the log, and that end is padded as filtfilt
/// does. A cut end (not an end of the log) is not padded, and the [`part_margin`] samples nearest
/// to it are not exact; every other value equals, bit for bit, the whole log's
/// [`zero_phase_mean`] at the same sample.
pub fn zero_phase_mean_part(
    x: &[f64],
    n: usize,
    g0: usize,
    at_start: bool,
    at_end: bool,
) -> Result<Vec<f64>, AnalyzeError> {
    if n == 0 {
        return Err(AnalyzeError::NotPositive {
            name: "window",
            value: 0.0,
        });
    }
    let len = x.len();
    if n == 1 || len <= 1 {
        return Ok(x.to_vec());
    }
    let pad = (3 * (n - 1)).min(len - 1);
    let (pl, pr) = (if at_start { pad } else { 0 }, if at_end { pad } else { 0 });
    let mut y = Vec::with_capacity(len + pl + pr);
    let (first, last) = (x[0], x[len - 1]);
    y.extend((1..=pl).rev().map(|k| 2.0 * first - x[k]));
    y.extend_from_slice(x);
    y.extend((1..=pr).map(|k| 2.0 * last - x[len - 1 - k]));
    // Index in the log of y[i]: g0 - pl + i (negative inside the start padding).
    let total = y.len();
    let period = resync_period(n) as i64;
    let first = g0 as i64 - pl as i64;
    let mut forward = vec![0.0; total];
    causal_mean_forward(&y, &mut forward, n, Grid::at(first, period));
    // The backward pass, from the end to the first sample of the stretch, into `y` (no longer
    // needed) at the stretch's indices.
    let last = Grid::at(first + total as i64 - 1, period);
    causal_mean_backward(&forward, pl, &mut y, n, last);
    y.truncate(len);
    Ok(y)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// An independent implementation by the definition (explicit convolution on the padded,
    /// pre-extended signal) to compare against.
    fn reference(x: &[f64], n: usize) -> Vec<f64> {
        let len = x.len();
        let pad = (3 * (n - 1)).min(len - 1);
        let mut y: Vec<f64> = (1..=pad).rev().map(|k| 2.0 * x[0] - x[k]).collect();
        y.extend_from_slice(x);
        y.extend((1..=pad).map(|k| 2.0 * x[len - 1] - x[len - 1 - k]));
        let pass = |v: &[f64]| -> Vec<f64> {
            (0..v.len())
                .map(|i| {
                    (0..n)
                        .map(|j| if i >= j { v[i - j] } else { v[0] })
                        .sum::<f64>()
                        / n as f64
                })
                .collect()
        };
        let mut f = pass(&y);
        f.reverse();
        let mut b = pass(&f);
        b.reverse();
        b[pad..pad + len].to_vec()
    }

    /// The running-sum filter written the direct way (a window of the last `n` inputs, the
    /// signal reversed between the passes), the reference for the bit-for-bit test.
    fn direct_part(x: &[f64], n: usize, g0: usize, at_start: bool, at_end: bool) -> Vec<f64> {
        fn causal(x: &mut [f64], n: usize, resync: impl Fn(usize) -> bool) {
            let x0 = x[0];
            let mut window: std::collections::VecDeque<f64> = std::iter::repeat_n(x0, n).collect();
            let mut sum = x0 * n as f64;
            let inv = 1.0 / n as f64;
            for (i, xi) in x.iter_mut().enumerate() {
                let old = window.pop_front().unwrap_or(x0);
                window.push_back(*xi);
                sum += *xi - old;
                if resync(i) || !sum.is_finite() {
                    sum = window.iter().sum();
                }
                *xi = sum * inv;
            }
        }
        let len = x.len();
        if n == 1 || len <= 1 {
            return x.to_vec();
        }
        let pad = (3 * (n - 1)).min(len - 1);
        let (pl, pr) = (if at_start { pad } else { 0 }, if at_end { pad } else { 0 });
        let mut y: Vec<f64> = (1..=pl).rev().map(|k| 2.0 * x[0] - x[k]).collect();
        y.extend_from_slice(x);
        y.extend((1..=pr).map(|k| 2.0 * x[len - 1] - x[len - 1 - k]));
        let total = y.len();
        let log_index = |i: usize| g0 as i64 - pl as i64 + i as i64;
        let period = resync_period(n) as i64;
        causal(&mut y, n, |i| log_index(i).rem_euclid(period) == 0);
        y.reverse();
        causal(&mut y, n, |i| {
            log_index(total - 1 - i).rem_euclid(period) == 0
        });
        y.reverse();
        y[pl..pl + len].to_vec()
    }

    proptest::proptest! {
        /// Bit for bit the direct running-sum filter, on random signals with NaN, infinities and
        /// huge values (the re-summation when the sum stops being finite), for windows from 1 to
        /// 90, any start in the log and either end padded or cut.
        #[test]
        fn equals_the_direct_running_sum(
            v in proptest::collection::vec((0u8..40, -1.0e3f64..1.0e3), 0..700),
            n in 1usize..90,
            g0 in 0usize..5000,
            at_start: bool,
            at_end: bool,
        ) {
            let x: Vec<f64> = v
                .iter()
                .map(|&(k, u)| match k {
                    0 => f64::NAN,
                    1 => f64::INFINITY,
                    2 => f64::NEG_INFINITY,
                    3 => 1.7e308,
                    4..=9 => u.round(),
                    _ => u,
                })
                .collect();
            let got = zero_phase_mean_part(&x, n, g0, at_start, at_end).unwrap();
            let want = direct_part(&x, n, g0, at_start, at_end);
            proptest::prop_assert_eq!(
                got.iter().map(|v| v.to_bits()).collect::<Vec<_>>(),
                want.iter().map(|v| v.to_bits()).collect::<Vec<_>>()
            );
        }
    }

    #[test]
    fn window_lengths() {
        assert_eq!(window_len(50_000.0), 80);
        assert_eq!(window_len(1000.0), 2, "1.6 rounds to 2");
        assert_eq!(window_len(100.0), 1, "0.16 rounds to 0, at least 1");
    }

    /// Matches the definition on a random-ish signal for several windows, including one whose
    /// padding is cut by a short signal (1e-12 relative: running sums against direct sums).
    #[test]
    fn matches_definition() {
        let x: Vec<f64> = (0..300)
            .map(|i| ((i * 7919) % 101) as f64 - 50.0 + (i as f64 * 0.1).sin() * 20.0)
            .collect();
        for n in [2, 3, 5, 8, 80] {
            let a = zero_phase_mean(&x, n).unwrap();
            let b = reference(&x, n);
            for (i, (p, q)) in a.iter().zip(&b).enumerate() {
                assert!(
                    (p - q).abs() <= 1e-12 * q.abs().max(1.0),
                    "n {n} i {i}: {p} vs {q}"
                );
            }
        }
        let short = &x[..10];
        assert_eq!(zero_phase_mean(short, 8).unwrap().len(), 10);
        for (p, q) in zero_phase_mean(short, 8)
            .unwrap()
            .iter()
            .zip(reference(short, 8))
        {
            assert!((p - q).abs() < 1e-12);
        }
    }

    /// Edge samples by hand: odd reflection makes a straight line pass unchanged (the symmetric
    /// filter has zero phase, and a line continues itself through the padding), and a constant
    /// stays constant.
    #[test]
    fn edges_by_hand() {
        let line: Vec<f64> = (0..50).map(|i| 3.0 + 0.5 * i as f64).collect();
        for (a, b) in zero_phase_mean(&line, 5).unwrap().iter().zip(&line) {
            assert!((a - b).abs() < 1e-12, "{a} vs {b}");
        }
        assert_eq!(zero_phase_mean(&[4.0; 20], 7).unwrap(), vec![4.0; 20]);
        // N = 2 on [0, 0, 3, 0, 0] (pad 3 -> limited to 3): forward-backward 2-tap mean is the
        // [1/4, 1/2, 1/4] kernel in the interior: [0, 0.75, 1.5, 0.75, 0].
        let y = zero_phase_mean(&[0.0, 0.0, 3.0, 0.0, 0.0], 2).unwrap();
        for (a, b) in y.iter().zip([0.0, 0.75, 1.5, 0.75, 0.0]) {
            assert!((a - b).abs() < 1e-12, "{y:?}");
        }
        assert_eq!(zero_phase_mean(&[], 5).unwrap(), Vec::<f64>::new());
        assert_eq!(zero_phase_mean(&[2.5], 5).unwrap(), vec![2.5]);
        assert!(zero_phase_mean(&[1.0], 0).is_err());
        assert_eq!(zero_phase_mean(&[1.0, 2.0], 1).unwrap(), vec![1.0, 2.0]);
    }

    /// A stretch cut out of a log gives, away from its cut ends, exactly the whole log's values.
    #[test]
    fn parts_equal_the_whole_bit_for_bit() {
        let x: Vec<f64> = (0..9000)
            .map(|i| (i as f64 * 0.013).sin() * 40.0 + ((i * 7919) % 101) as f64 * 0.01)
            .collect();
        for n in [2usize, 5, 80] {
            let whole = zero_phase_mean(&x, n).unwrap();
            let m = part_margin(n);
            for (a, b) in [(0usize, 4000usize), (1234, 7777), (3000, 9000), (0, 9000)] {
                let part = zero_phase_mean_part(&x[a..b], n, a, a == 0, b == x.len()).unwrap();
                let lo = if a == 0 { 0 } else { a + m };
                let hi = if b == x.len() { b } else { b - m };
                for g in lo..hi {
                    assert_eq!(
                        part[g - a].to_bits(),
                        whole[g].to_bits(),
                        "n {n} part {a}..{b} at {g}"
                    );
                }
            }
        }
    }
}
