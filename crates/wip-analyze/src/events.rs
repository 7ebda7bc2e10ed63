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
use crate::peaks::{find_peaks, PeakOptions};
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
    let t_hp = find_peaks(after, &PeakOptions::default())?
        .into_iter()
        .max_by(|a, b| a.value.total_cmp(&b.value))
        .map(|pk| {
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
