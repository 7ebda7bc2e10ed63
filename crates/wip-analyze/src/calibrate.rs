//! `c2` calibration from load-cell runs (paper `sec:LCExperimentsandModelComp`,
//! which found 1.75 kg/s): the `c2 >= 0` that zeroes the mean of `ydot_LC(t_hLC) - ydot_p(t_hp)`
//! over the strikes. `ydot_p` falls as friction grows, so the mean difference rises strictly in
//! `c2` and the root is found by Brent's method on `[0, 20] kg/s`.

use crate::config::AnalysisConfig;
use crate::record::{analyze_log, Class};
use crate::shoot::{shoot_with_exhaust, Hammer};
use crate::AnalyzeError;

/// The calibration strikes of one load-cell log: its **normal** strikes that the load
/// cell also saw, with `ydot_LC = sqrt(2 E_LC / M_h)`. Abnormal strikes are left out: their `t_hp`
/// is not a strike time (a slow or partial opening), and one of them drives the fit to nonsense
/// (measured: `c2 = 0` with a mean difference of 6e53 m/s on a 40-strike log with 15 % degraded
/// cycles). Pressures in psig, force in N; `pe_psig` is the exhaust pressure if the rig has one.
pub fn calibration_strikes(
    pv_psig: &[f64],
    ph_psig: &[f64],
    f_lc_n: &[f64],
    pe_psig: Option<&[f64]>,
    dt_s: f64,
    hammer: &Hammer,
    cfg: &AnalysisConfig,
) -> Result<Vec<CalStrike>, AnalyzeError> {
    let (records, _) = analyze_log(pv_psig, ph_psig, Some(f_lc_n), dt_s, 0.0, hammer, cfg)?;
    let window = (cfg.strike_window_s / dt_s).round() as usize;
    let n = ph_psig.len();
    Ok(records
        .iter()
        .filter(|r| r.class == Class::Normal)
        .filter_map(|r| {
            let (t_hp, e_lc) = (r.t_hp_s?, r.e_lc_j?);
            let i0 = (r.t0_s / dt_s).round() as usize;
            let b = (i0 + window).min(n - 1);
            let to_pa = |x: &[f64]| {
                x[i0..=b]
                    .iter()
                    .map(|p| p * wip_model::PA_PER_PSI)
                    .collect::<Vec<f64>>()
            };
            Some(CalStrike {
                ph_pa: to_pa(ph_psig),
                pe_pa: pe_psig.map(to_pa),
                t_hp_s: t_hp,
                ydot_lc_mps: (2.0 * e_lc / hammer.m_h_kg).sqrt(),
            })
        })
        .collect())
}

/// One load-cell strike for the calibration: the gauge hammer pressure from `t0`, its `t_hp`
/// after `t0`, and the load-cell speed at `t_hLC`.
#[derive(Debug, Clone)]
pub struct CalStrike {
    pub ph_pa: Vec<f64>,
    /// Measured gauge exhaust pressure, if the rig has the sensor (else `p_e = p_atm`).
    pub pe_pa: Option<Vec<f64>>,
    pub t_hp_s: f64,
    pub ydot_lc_mps: f64,
}

/// Result of the calibration: `c2` and the statistics of `ydot_LC - ydot_p` there.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct C2Fit {
    pub c2_kg_s: f64,
    /// `c2_kg_s` is an end of [`C2_SEARCH_KG_S`]: the data did not bracket a root, so it is a
    /// bound, not a fit.
    pub at_bound: bool,
    pub n: usize,
    pub mean_dv_mps: f64,
    pub std_dv_mps: f64,
    pub min_dv_mps: f64,
    pub max_dv_mps: f64,
}

fn differences(
    h: &Hammer,
    strikes: &[CalStrike],
    dt_s: f64,
    c2: f64,
) -> Result<Vec<f64>, AnalyzeError> {
    let hc = Hammer { c2_kg_s: c2, ..*h };
    strikes
        .iter()
        .map(|s| {
            Ok(s.ydot_lc_mps
                - shoot_with_exhaust(&hc, &s.ph_pa, s.pe_pa.as_deref(), dt_s, s.t_hp_s)?.v_mps)
        })
        .collect()
}

/// The range [`calibrate_c2`] searches, kg/s.
pub const C2_SEARCH_KG_S: (f64, f64) = (0.0, 20.0);

/// Calibrate `c2` on the strikes (sampled every `dt_s`).
pub fn calibrate_c2(h: &Hammer, strikes: &[CalStrike], dt_s: f64) -> Result<C2Fit, AnalyzeError> {
    if strikes.is_empty() {
        return Err(AnalyzeError::TooShort { needed: 1, got: 0 });
    }
    let mean_at =
        |c2: f64| differences(h, strikes, dt_s, c2).map(|d| d.iter().sum::<f64>() / d.len() as f64);
    let (lo, hi) = C2_SEARCH_KG_S;
    let (f_lo, f_hi) = (mean_at(lo)?, mean_at(hi)?);
    let c2 = if f_lo >= 0.0 {
        // Even without friction the pressure method is slower than the load cell: c2 = 0.
        0.0
    } else if f_hi <= 0.0 {
        hi
    } else {
        let mut err = None;
        let root = wip_model::brent(
            |c| match mean_at(c) {
                Ok(v) => v,
                Err(e) => {
                    err = Some(e);
                    f64::NAN
                }
            },
            lo,
            hi,
            1e-6,
            100,
        );
        if let Some(e) = err {
            return Err(e);
        }
        root.ok_or(AnalyzeError::BadSignal(
            "c2 calibration did not bracket a root",
        ))?
    };
    let d = differences(h, strikes, dt_s, c2)?;
    let n = d.len() as f64;
    let mean = d.iter().sum::<f64>() / n;
    let std = if d.len() > 1 {
        (d.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt()
    } else {
        0.0
    };
    Ok(C2Fit {
        c2_kg_s: c2,
        at_bound: c2 == lo || c2 == hi,
        n: d.len(),
        mean_dv_mps: mean,
        std_dv_mps: std,
        min_dv_mps: d.iter().copied().fold(f64::INFINITY, f64::min),
        max_dv_mps: d.iter().copied().fold(f64::NEG_INFINITY, f64::max),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Velocities made with a known c2 are calibrated back to it.
    #[test]
    fn recovers_a_known_c2() {
        let h = Hammer::from_params(&wip_model::Preset::Calibrated(wip_model::LcCase::A1).params())
            .unwrap();
        let dt = 2e-5;
        let strikes: Vec<CalStrike> = [2.5e5, 3.0e5, 3.5e5]
            .iter()
            .map(|&p| {
                let ph: Vec<f64> = (0..900)
                    .map(|i| p * (1.0 - (-(i as f64) / 60.0).exp()))
                    .collect();
                let truth =
                    crate::shoot::shoot(&Hammer { c2_kg_s: 1.75, ..h }, &ph, dt, 0.014).unwrap();
                CalStrike {
                    ph_pa: ph,
                    pe_pa: None,
                    t_hp_s: 0.014,
                    ydot_lc_mps: truth.v_mps,
                }
            })
            .collect();
        let fit = calibrate_c2(&h, &strikes, dt).unwrap();
        assert!((fit.c2_kg_s - 1.75).abs() < 1e-4, "{fit:?}");
        assert!(fit.mean_dv_mps.abs() < 1e-6 && fit.n == 3);
        assert!(calibrate_c2(&h, &[], dt).is_err());
    }
}
