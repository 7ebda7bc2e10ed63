//! Load-cell strike time and energy (paper `alg:hammerStrikeTimeLC`, `eq:ydotLC`,
//! `eq:FLCdef`).
//!
//! * `t_hLC`: the first sample after `t0` and before the largest `F_LC` peak where the second
//!   derivative of `F_LC`, normalised by its largest magnitude in the window, exceeds
//!   `F_thr = 0.05`.
//! * `ydot_LC(t) = integral from t0 to t of F_h / M_h`, with `F_h = -(F_LC - tare)`. The tare is
//!   the weight on bit, here the median load reading in the 10 ms before `t0` (the hammer is at
//!   rest before the valve opens). The integral is taken with the trapezoidal rule.
//! * `E_LC = M_h ydot_LC(t_hLC)^2 / 2`.

use crate::deriv::{df5, Boundary};
use crate::peaks::highest_peak;
use crate::AnalyzeError;

/// `F_thr` of `tab:PressureStrikeDetection`.
pub const F_THR: f64 = 0.05;

/// A strike seen by the load cell; `i_hlc` counts samples from the window start.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LoadCellStrike {
    pub i_hlc: usize,
    pub ydot_lc_mps: f64,
    pub e_lc_j: f64,
}

/// The tare: median of the readings before `t0`.
pub fn tare_n(before_t0: &[f64]) -> Option<f64> {
    let mut v: Vec<f64> = before_t0
        .iter()
        .copied()
        .filter(|x| x.is_finite())
        .collect();
    if v.is_empty() {
        return None;
    }
    v.sort_by(f64::total_cmp);
    Some(v[v.len() / 2])
}

/// `alg:hammerStrikeTimeLC` and `eq:ydotLC` on a strike window of `F_LC` (N) starting at `t0`.
/// `None` when the window has no load peak or no threshold crossing before it.
pub fn load_cell_strike(
    f_lc_n: &[f64],
    dt_s: f64,
    tare_n: f64,
    m_h_kg: f64,
    f_thr: f64,
) -> Result<Option<LoadCellStrike>, AnalyzeError> {
    if f_lc_n.len() < 5 {
        return Err(AnalyzeError::TooShort {
            needed: 5,
            got: f_lc_n.len(),
        });
    }
    if f_lc_n.iter().any(|v| !v.is_finite()) {
        return Err(AnalyzeError::BadSignal(
            "load-cell force has a dropout in the strike window",
        ));
    }
    let Some(lc_max) = highest_peak(f_lc_n) else {
        return Ok(None);
    };
    let d1 = df5(f_lc_n, dt_s, Boundary::Corrected)?;
    let d2 = df5(&d1, dt_s, Boundary::Corrected)?;
    let m = d2.iter().fold(0.0f64, |a, v| a.max(v.abs()));
    if m == 0.0 {
        return Ok(None);
    }
    let Some(i_hlc) = (1..lc_max.index).find(|&i| d2[i] / m > f_thr) else {
        return Ok(None);
    };
    // ydot(t_hLC) by the trapezoidal rule on F_h / M_h.
    let a = |i: usize| -(f_lc_n[i] - tare_n) / m_h_kg;
    let v: f64 = (0..i_hlc).map(|i| 0.5 * (a(i) + a(i + 1)) * dt_s).sum();
    Ok(Some(LoadCellStrike {
        i_hlc,
        ydot_lc_mps: v,
        e_lc_j: 0.5 * m_h_kg * v * v,
    }))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A hand-made load trace: tare 37 N; from t0 the hammer pulls the reading down by 100 N for
    /// 10 ms (F_h = +100 N), then it hits at sample 500 and the force spikes. With M = 0.143 kg
    /// the speed at impact is 100 N * 0.01 s / 0.143 kg = 6.993 m/s, E = 3.497 J.
    #[test]
    fn hand_made_trace() {
        let dt = 2e-5;
        let f: Vec<f64> = (0..800)
            .map(|i| match i {
                0..500 => 37.0 - 100.0,
                500..520 => 37.0 + 500.0 * (i - 499) as f64,
                _ => 37.0 + 10_000.0 * (-((i - 520) as f64) / 30.0).exp(),
            })
            .collect();
        let s = load_cell_strike(&f, dt, 37.0, 0.143, F_THR)
            .unwrap()
            .unwrap();
        assert!((s.i_hlc as i64 - 499).abs() <= 2, "{}", s.i_hlc);
        let v = 100.0 * s.i_hlc as f64 * dt / 0.143;
        assert!((s.ydot_lc_mps - v).abs() < 1e-9, "{} vs {v}", s.ydot_lc_mps);
        assert!((s.e_lc_j - 0.5 * 0.143 * v * v).abs() < 1e-9);
        assert_eq!(tare_n(&[37.0, 36.0, 38.0, f64::NAN]), Some(37.0));
        assert_eq!(tare_n(&[]), None);
        assert_eq!(
            load_cell_strike(&[37.0; 100], dt, 37.0, 0.143, F_THR).unwrap(),
            None,
            "no peak"
        );
        assert!(load_cell_strike(&[f64::NAN; 10], dt, 37.0, 0.143, F_THR).is_err());
    }
}
