//! Strike events inside a strike window `[t0, t_se]` (paper `eq:t_phfind`,
//! `eq:t_hfind`, `eq:t_closefind`).
//!
//! * `t_pkh = argmax p_h` over `(t0, t_se)`.
//! * `t_hp`: the largest peak of `d2p_h/dt2`, smoothed by the zero-phase 1.6 ms moving mean,
//!   after `t_pkh` and before `t_se`; refined to sub-sample time by the vertex of the parabola
//!   through the peak sample and its neighbours. `None` when there is no such peak (an abnormal
//!   strike).
//! * `t_close = argmin p_v` over `(t0, t_se)`, on the vent pressure smoothed by the same filter
//!   (the paper's gauge is a 1 kHz sample-and-hold; on its stair steps the raw minimum is a flat
//!   stair whose first sample is arbitrary).
//!
//! Times are returned in samples from the start of the given window (fractional for `t_hp`).

use crate::deriv::{df5, Boundary};
use crate::filter::zero_phase_mean;
use crate::peaks::highest_peak;
use crate::AnalyzeError;

/// Events of one strike, in samples from the window start.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Events {
    pub i_pkh: usize,
    pub ph_peak_psig: f64,
    pub t_hp: Option<f64>,
    pub i_close: usize,
}

/// Argmax / argmin ignoring NaN (first on ties); `None` for an all-NaN slice.
fn arg_best(x: &[f64], better: impl Fn(f64, f64) -> bool) -> Option<usize> {
    let mut best: Option<usize> = None;
    for (i, &v) in x.iter().enumerate() {
        if v.is_nan() {
            continue;
        }
        if best.is_none_or(|b| better(v, x[b])) {
            best = Some(i);
        }
    }
    best
}

/// Events of the window `p_v[..]`, `p_h[..]` (psig), sampled every `dt_s`, filter window `n_filter`.
pub fn strike_events(
    p_vent_psig: &[f64],
    p_hammer_psig: &[f64],
    dt_s: f64,
    n_filter: usize,
) -> Result<Events, AnalyzeError> {
    let n = p_hammer_psig.len();
    if p_vent_psig.len() != n {
        return Err(AnalyzeError::LengthMismatch {
            expected: n,
            got: p_vent_psig.len(),
        });
    }
    if n < 5 {
        return Err(AnalyzeError::TooShort { needed: 5, got: n });
    }
    let i_pkh = arg_best(p_hammer_psig, |a, b| a > b)
        .ok_or(AnalyzeError::TooShort { needed: 1, got: 0 })?;
    let pv_smooth = zero_phase_mean(p_vent_psig, n_filter)?;
    let i_close = arg_best(&pv_smooth, |a, b| a < b).unwrap_or(0);
    let d1 = df5(p_hammer_psig, dt_s, Boundary::Corrected)?;
    let d2 = df5(&d1, dt_s, Boundary::Corrected)?;
    let d2f = zero_phase_mean(&d2, n_filter)?;
    let after = &d2f[i_pkh..];
    let t_hp = highest_peak(after).map(|pk| {
        let k = i_pkh + pk.index;
        // Parabolic vertex through (k-1, k, k+1); the peak is interior, so both neighbours exist.
        let (a, b, c) = (d2f[k - 1], d2f[k], d2f[k + 1]);
        let den = a - 2.0 * b + c;
        let off = if den != 0.0 {
            (0.5 * (a - c) / den).clamp(-0.5, 0.5)
        } else {
            0.0
        };
        k as f64 + off
    });
    Ok(Events {
        i_pkh,
        ph_peak_psig: p_hammer_psig[i_pkh],
        t_hp,
        i_close,
    })
}

/// `t_hp` by a two-segment fit, for coarse sampling (our estimator, a deviation from `eq:t_hfind`):
/// the impact ends the hammer chamber's expansion, so the slope of `p_h` increases there (the
/// filling then raises, or the leak lowers, the pressure of a fixed volume). For breakpoints `tb`
/// from `lo` to `hi` (samples, in tenths of a sample) the continuous two-line model
/// `p = a + b1 min(t - tb, 0) + b2 max(t - tb, 0)` is fitted by least squares to the samples within
/// `half` of `tb`; the estimate is the breakpoint of the largest slope increase `b2 - b1` (a
/// sub-sample intersection of the two lines), with that increase in psi per sample. `None` if
/// no breakpoint has an increase or the range is empty.
pub fn kink_fit(ph: &[f64], lo: f64, hi: f64, half: f64) -> Option<(f64, f64)> {
    let n = ph.len();
    if n < 5 || hi.is_nan() || lo.is_nan() || hi < lo {
        return None;
    }
    let mut best: Option<(f64, f64)> = None;
    let steps = ((hi - lo) * 10.0).round() as usize;
    for s in 0..=steps {
        let tb = lo + s as f64 * 0.1;
        let i_lo = (tb - half).ceil().max(0.0) as usize;
        let i_hi = ((tb + half).floor() as usize).min(n - 1);
        if i_hi < i_lo + 3 {
            continue;
        }
        // Normal equations of the basis (1, min(x, 0), max(x, 0)), x = i - tb.
        let (mut m, mut r) = ([[0.0f64; 3]; 3], [0.0f64; 3]);
        let (mut n_left, mut n_right) = (0, 0);
        for (i, &y) in ph.iter().enumerate().take(i_hi + 1).skip(i_lo) {
            if !y.is_finite() {
                return None;
            }
            let x = i as f64 - tb;
            n_left += (x < 0.0) as usize;
            n_right += (x > 0.0) as usize;
            let f = [1.0, x.min(0.0), x.max(0.0)];
            for a in 0..3 {
                r[a] += f[a] * y;
                for b in 0..3 {
                    m[a][b] += f[a] * f[b];
                }
            }
        }
        if n_left < 2 || n_right < 2 {
            continue;
        }
        let Some(c) = solve3(m, r) else { continue };
        let kink = c[2] - c[1];
        if kink > 0.0 && best.is_none_or(|(_, k)| kink > k) {
            best = Some((tb, kink));
        }
    }
    best
}

/// Solve a 3x3 system by Cramer's rule; `None` if singular.
fn solve3(m: [[f64; 3]; 3], r: [f64; 3]) -> Option<[f64; 3]> {
    let det = |a: [[f64; 3]; 3]| {
        a[0][0] * (a[1][1] * a[2][2] - a[1][2] * a[2][1])
            - a[0][1] * (a[1][0] * a[2][2] - a[1][2] * a[2][0])
            + a[0][2] * (a[1][0] * a[2][1] - a[1][1] * a[2][0])
    };
    let d = det(m);
    if d.abs() < 1e-12 {
        return None;
    }
    let mut out = [0.0; 3];
    for (k, o) in out.iter_mut().enumerate() {
        let mut a = m;
        for i in 0..3 {
            a[i][k] = r[i];
        }
        *o = det(a) / d;
    }
    Some(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A synthetic strike by hand: p_h rises to a peak near sample 22, decays, and has a kink (a
    /// sudden change of slope, the hammer hitting the bit) at sample 60.0; p_v has its minimum at
    /// sample 80. The d2 peak sits at the kink within a fraction of a sample.
    #[test]
    fn events_of_a_hand_made_strike() {
        let n = 200;
        let ph: Vec<f64> = (0..n)
            .map(|i| {
                let t = i as f64;
                let rise = 50.0 * (1.0 - (-t / 8.0).exp()) - 0.4 * t;
                // After the kink the decay slows: the slope goes from -0.4 to -0.1 psi per sample.
                rise + if t > 60.0 { 0.3 * (t - 60.0) } else { 0.0 }
            })
            .collect();
        let pv: Vec<f64> = (0..n)
            .map(|i| 100.0 - 60.0 * (1.0 - ((i as f64 - 80.0) / 40.0).powi(2)).max(0.0))
            .collect();
        let e = strike_events(&pv, &ph, 1e-4, 5).unwrap();
        let expected_pkh = arg_best(&ph[..100], |a, b| a > b).unwrap();
        assert_eq!(e.i_pkh, expected_pkh);
        assert!((e.i_close as i64 - 80).abs() <= 1, "{}", e.i_close);
        let t_hp = e.t_hp.unwrap();
        assert!((t_hp - 60.0).abs() < 1.0, "t_hp {t_hp}");
    }

    #[test]
    fn no_kink_means_no_t_hp_and_errors_are_typed() {
        // p_h rising monotonically to the window end: no peak after t_pkh.
        let ph: Vec<f64> = (0..50).map(|i| i as f64).collect();
        let pv = vec![10.0; 50];
        assert_eq!(strike_events(&pv, &ph, 1e-3, 3).unwrap().t_hp, None);
        assert!(matches!(
            strike_events(&pv[..4], &ph[..4], 1e-3, 3),
            Err(AnalyzeError::TooShort { .. })
        ));
        assert!(matches!(
            strike_events(&pv, &ph[..10], 1e-3, 3),
            Err(AnalyzeError::LengthMismatch { .. })
        ));
    }
}
