//! Per-strike records of a log: detection, events, shooting, classification and the abnormal
//! bounds (SPEC §4.4–4.9, §4.11), on whole arrays.
//!
//! * Normal (SPEC §4.8): events in order `t0 < t_pkh < t_hp < t_close <= t_se`, and the shooting
//!   converges with `0 <= y0` and `L_int <= L_max`. Otherwise abnormal, with the first failed
//!   condition as the reason.
//! * Normal strikes: `E|L_int = E|L_max = E_p`.
//! * Abnormal strikes (`eq:AbnormalStrikeLmaxCond`, `eq:AbnormalStrikeLintaveCond`): `E|L_max` is
//!   the energy after a travel `L_max` from `y0 = 0`; `E|L_int` after a travel of the normal
//!   strikes' mean `L_int` from `y0 = L_max - mean L_int`. Both integrate the strike's own `p_h`
//!   from `t0` to `t_se`; a hammer that never gets that far contributes 0 J. Without any normal
//!   strike in the log, `E|L_int` is undefined (`None`).

use crate::config::AnalysisConfig;
use crate::detect::detect_strikes;
use crate::events::strike_events;
use crate::filter::window_len;
use crate::loadcell::{load_cell_strike, tare_n, F_THR};
use crate::shoot::{energy_at_travel, shoot, Hammer};
use crate::AnalyzeError;

/// Pascal per psi.
const PA_PER_PSI: f64 = wip_model::PA_PER_PSI;

/// Normal or abnormal (SPEC §4.8).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Class {
    Normal,
    Abnormal,
}

/// One analysed strike. Times after `t0` unless named otherwise.
#[derive(Debug, Clone, PartialEq)]
pub struct StrikeRecord {
    pub strike: usize,
    /// `t0` and `t_se` on the log's clock.
    pub t0_s: f64,
    pub t_se_s: f64,
    pub pv_t0_psig: f64,
    pub t_pkh_s: f64,
    pub ph_peak_psig: f64,
    pub t_hp_s: Option<f64>,
    pub t_close_s: f64,
    pub t_hlc_s: Option<f64>,
    pub class: Class,
    /// Why a strike is abnormal.
    pub reason: Option<&'static str>,
    pub y0_m: Option<f64>,
    pub l_int_m: Option<f64>,
    pub e_p_j: Option<f64>,
    pub e_lint_j: Option<f64>,
    pub e_lmax_j: Option<f64>,
    pub e_lc_j: Option<f64>,
    pub shoot_iters: Option<usize>,
}

/// Run totals of `eq:MSE`'s numerators (SPEC §4.11).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Totals {
    pub n_total: usize,
    pub n_norm: usize,
    pub n_abn: usize,
    pub sum_norm_j: f64,
    pub sum_all_lint_j: f64,
    pub sum_all_lmax_j: f64,
    /// Mean `L_int` of the normal strikes, the abnormal `E|L_int` bound's travel.
    pub mean_l_int_m: Option<f64>,
}

/// Analyse a log: vent and hammer pressures in psig, optional load-cell force in N, sampled every
/// `dt_s` starting at `t_start_s`.
pub fn analyze_log(
    pv: &[f64],
    ph: &[f64],
    f_lc: Option<&[f64]>,
    dt_s: f64,
    t_start_s: f64,
    hammer: &Hammer,
    cfg: &AnalysisConfig,
) -> Result<(Vec<StrikeRecord>, Totals), AnalyzeError> {
    let n_filter = window_len(1.0 / dt_s);
    let mut records = Vec::new();
    // Sample windows of the records, for the second pass.
    let mut windows = Vec::new();
    for (k, d) in detect_strikes(pv, ph, dt_s, cfg)?.into_iter().enumerate() {
        let (a, b) = (d.i0, d.i_se);
        let ev = strike_events(&pv[a..=b], &ph[a..=b], dt_s, n_filter)?;
        let ph_pa: Vec<f64> = ph[a..=b].iter().map(|p| p * PA_PER_PSI).collect();
        let mut rec = StrikeRecord {
            strike: k,
            t0_s: t_start_s + a as f64 * dt_s,
            t_se_s: t_start_s + b as f64 * dt_s,
            pv_t0_psig: pv[a],
            t_pkh_s: ev.i_pkh as f64 * dt_s,
            ph_peak_psig: ev.ph_peak_psig,
            t_hp_s: ev.t_hp.map(|t| t * dt_s),
            t_close_s: ev.i_close as f64 * dt_s,
            t_hlc_s: None,
            class: Class::Abnormal,
            reason: None,
            y0_m: None,
            l_int_m: None,
            e_p_j: None,
            e_lint_j: None,
            e_lmax_j: None,
            e_lc_j: None,
            shoot_iters: None,
        };
        if let Some(f) = f_lc {
            let pre = (0.010 / dt_s) as usize;
            let tare = tare_n(&f[a.saturating_sub(pre)..a]).unwrap_or(f[a]);
            if let Ok(Some(s)) = load_cell_strike(&f[a..=b], dt_s, tare, hammer.m_h_kg, F_THR) {
                rec.t_hlc_s = Some(s.i_hlc as f64 * dt_s);
                rec.e_lc_j = Some(s.e_lc_j);
            }
        }
        rec.reason = match ev.t_hp {
            None => Some("no decisive d2p_h/dt2 peak after the p_h peak"),
            Some(t_hp)
                if !(ev.i_pkh > 0 && (ev.i_pkh as f64) < t_hp && t_hp < ev.i_close as f64) =>
            {
                Some("events out of order (t_pkh < t_hp < t_close fails)")
            }
            Some(t_hp) => match shoot(hammer, &ph_pa, dt_s, t_hp * dt_s) {
                Err(_) => Some("hammer pressure unusable for the shooting"),
                Ok(s) if !s.converged => Some("shooting did not converge"),
                Ok(s) if s.y0_m < 0.0 => Some("shooting gives y0 < 0"),
                Ok(s) if s.l_int_m > hammer.l_max_m => Some("shooting gives L_int > L_max"),
                Ok(s) => {
                    rec.class = Class::Normal;
                    (rec.y0_m, rec.l_int_m, rec.e_p_j, rec.shoot_iters) = (
                        Some(s.y0_m),
                        Some(s.l_int_m),
                        Some(s.e_p_j),
                        Some(s.iterations),
                    );
                    (rec.e_lint_j, rec.e_lmax_j) = (Some(s.e_p_j), Some(s.e_p_j));
                    None
                }
            },
        };
        records.push(rec);
        windows.push((a, b));
    }
    // Second pass: the abnormal bounds need the normal strikes' mean L_int.
    let normals: Vec<f64> = records.iter().filter_map(|r| r.l_int_m).collect();
    let mean_l_int =
        (!normals.is_empty()).then(|| normals.iter().sum::<f64>() / normals.len() as f64);
    for (r, &(a, b)) in records
        .iter_mut()
        .zip(&windows)
        .filter(|(r, _)| r.class == Class::Abnormal)
    {
        let ph_pa: Vec<f64> = ph[a..=b].iter().map(|p| p * PA_PER_PSI).collect();
        if ph_pa.iter().any(|v| !v.is_finite()) {
            continue;
        }
        r.e_lmax_j =
            Some(energy_at_travel(hammer, &ph_pa, dt_s, 0.0, hammer.l_max_m)?.unwrap_or(0.0));
        if let Some(m) = mean_l_int {
            r.e_lint_j =
                Some(energy_at_travel(hammer, &ph_pa, dt_s, hammer.l_max_m - m, m)?.unwrap_or(0.0));
        }
    }
    let n_norm = normals.len();
    let totals = Totals {
        n_total: records.len(),
        n_norm,
        n_abn: records.len() - n_norm,
        sum_norm_j: records.iter().filter_map(|r| r.e_p_j).sum(),
        sum_all_lint_j: records.iter().filter_map(|r| r.e_lint_j).sum(),
        sum_all_lmax_j: records.iter().filter_map(|r| r.e_lmax_j).sum(),
        mean_l_int_m: mean_l_int,
    };
    Ok((records, totals))
}
