//! The paper's model results as executable targets (`docs/model.md`), parameters exactly as tabulated.
//!
//! Readings, named:
//! * Ideal and sweep cases: `p_o` is the gauge opening pressure (`sec:idealModelResults`).
//! * Calibrated cases: `p_o = p_v(t0)`, `t_close` and `y0 = L_max - L_int` from
//!   `tab:experimental_results_mean` ("model inputs are taken from Table ... for `t_close`,
//!   `L_int`, and `p_v(t_0)`", `sec:ModelComp`), `eta_v = 0.75`, `c2 = 1.75`, paper valve law.
//! * Mars cases: the paper's `p_v0 = 174/149/130 psi` are read as absolute vent pressures, since
//!   the paper chooses them against the CO2 triple point (75 psi, an absolute pressure); the
//!   valve therefore opens at 159.3/134.3/115.3 psig. Read as gauge pressures the energies are
//!   6-7 % higher (27.8/25.0/22.6 J), also within tolerance; the README lists both.

use crate::drill::Drill;
use crate::params::{LcCase, Params, Preset, PA_PER_PSI};
use crate::strike::{simulate_strike, ModelError, StrikeOptions};

/// One row of the reproduction table.
#[derive(Debug, Clone, PartialEq)]
pub struct Target {
    pub case: String,
    /// `t_h_s`, `e_strike_j`, `t_h_exponent` or `e_exponent`.
    pub quantity: &'static str,
    /// Gauge opening pressure simulated (`None` for sweep exponents).
    pub po_psig: Option<f64>,
    pub paper: f64,
    pub ours: f64,
    /// Tolerance in percent of the paper value (exponents: their absolute tolerance expressed as
    /// a percentage).
    pub tolerance_pct: f64,
    pub within: bool,
}

fn target(
    case: String,
    quantity: &'static str,
    po_psig: Option<f64>,
    paper: f64,
    ours: f64,
    tol_abs: f64,
) -> Target {
    Target {
        case,
        quantity,
        po_psig,
        paper,
        ours,
        tolerance_pct: 100.0 * tol_abs / paper.abs(),
        within: (ours - paper).abs() <= tol_abs,
    }
}

/// Least-squares power law `y = a x^b` through `(x, y)` pairs with positive values: returns
/// `(b, a, r2)` of the log-log fit, or `None` with fewer than two usable points.
pub fn power_law_fit(points: &[(f64, f64)]) -> Option<(f64, f64, f64)> {
    let pts: Vec<(f64, f64)> = points
        .iter()
        .filter(|(x, y)| *x > 0.0 && *y > 0.0 && x.is_finite() && y.is_finite())
        .map(|(x, y)| (x.ln(), y.ln()))
        .collect();
    if pts.len() < 2 {
        return None;
    }
    let n = pts.len() as f64;
    let mx = pts.iter().map(|p| p.0).sum::<f64>() / n;
    let my = pts.iter().map(|p| p.1).sum::<f64>() / n;
    let sxx: f64 = pts.iter().map(|p| (p.0 - mx).powi(2)).sum();
    let sxy: f64 = pts.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum();
    let syy: f64 = pts.iter().map(|p| (p.1 - my).powi(2)).sum();
    if sxx == 0.0 {
        return None;
    }
    let b = sxy / sxx;
    let a = (my - b * mx).exp();
    let r2 = if syy == 0.0 {
        1.0
    } else {
        (sxy * sxy) / (sxx * syy)
    };
    Some((b, a, r2))
}

fn run(
    mut p: Params,
    po_psig: f64,
    energy_override: Option<crate::params::EnergyClosure>,
) -> Result<(f64, f64), ModelError> {
    p.p_o_pa = po_psig * PA_PER_PSI;
    if let Some(e) = energy_override {
        p.energy = e;
    }
    let d = Drill::new(p)?;
    let s = simulate_strike(&d, &StrikeOptions::default(), &mut |_| {})?;
    Ok((s.t_h_s.unwrap_or(f64::NAN), s.e_strike_j))
}

/// Mars vent pressures of the paper (`sec: Representative Mars drilling case`), psi absolute.
pub const MARS_PV0_PSIA: [f64; 3] = [174.0, 149.0, 130.0];
/// Atmospheric pressure of `tab:parametersTable` in psi.
pub const P_ATM_PSI: f64 = 14.7;

/// Compute every row of the reproduction table. `energy` overrides the closure (`None`: the paper's).
pub fn reproduce(energy: Option<crate::params::EnergyClosure>) -> Result<Vec<Target>, ModelError> {
    let mut rows = Vec::new();
    let ideal = Preset::Ideal.params();
    for (po, th, e) in [
        (100.0, 8.8e-3, 18.6),
        (80.0, 9.8e-3, 14.6),
        (60.0, 11.3e-3, 10.6),
    ] {
        let (t, en) = run(ideal.clone(), po, energy)?;
        rows.push(target(
            format!("ideal {po} psi"),
            "t_h_s",
            Some(po),
            th,
            t,
            0.03 * th,
        ));
        rows.push(target(
            format!("ideal {po} psi"),
            "e_strike_j",
            Some(po),
            e,
            en,
            0.20 * e,
        ));
    }
    let mut th_pts = vec![];
    let mut e_pts = vec![];
    for i in 0..15 {
        let po = 30.0 + 5.0 * i as f64;
        let (t, en) = run(ideal.clone(), po, energy)?;
        th_pts.push((po, t));
        e_pts.push((po, en));
    }
    let b_t = power_law_fit(&th_pts).map_or(f64::NAN, |f| f.0);
    let b_e = power_law_fit(&e_pts).map_or(f64::NAN, |f| f.0);
    rows.push(target(
        "ideal sweep 30..100 psi".into(),
        "t_h_exponent",
        None,
        -0.51,
        b_t,
        0.05,
    ));
    rows.push(target(
        "ideal sweep 30..100 psi".into(),
        "e_exponent",
        None,
        1.17,
        b_e,
        0.15,
    ));
    for (case, th, e) in [
        (LcCase::A1, 16.7e-3, 11.22),
        (LcCase::B1, 17.7e-3, 9.31),
        (LcCase::C1, 19.9e-3, 7.10),
    ] {
        let p = Preset::Calibrated(case).params();
        let po = p.p_o_pa / PA_PER_PSI;
        let (t, en) = run(p, po, energy)?;
        rows.push(target(
            format!("calibrated {}", case.id()),
            "t_h_s",
            Some(po),
            th,
            t,
            0.05 * th,
        ));
        rows.push(target(
            format!("calibrated {}", case.id()),
            "e_strike_j",
            Some(po),
            e,
            en,
            0.25 * e,
        ));
    }
    for (pv0, e) in MARS_PV0_PSIA.iter().zip([26.2, 23.5, 21.1]) {
        let po = pv0 - P_ATM_PSI;
        let (_, en) = run(Preset::Mars.params(), po, energy)?;
        rows.push(target(
            format!("mars p_v0 {pv0} psia"),
            "e_strike_j",
            Some(po),
            e,
            en,
            0.15 * e,
        ));
    }
    Ok(rows)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn power_law_fit_recovers_exponent() {
        let pts: Vec<(f64, f64)> = (1..10)
            .map(|i| (i as f64, 3.0 * (i as f64).powf(-0.51)))
            .collect();
        let (b, a, r2) = power_law_fit(&pts).unwrap();
        assert!((b + 0.51).abs() < 1e-12 && (a - 3.0).abs() < 1e-12 && (r2 - 1.0).abs() < 1e-12);
        assert!(power_law_fit(&[(1.0, 1.0)]).is_none());
        assert!(power_law_fit(&[(1.0, 1.0), (1.0, 2.0)]).is_none());
    }

    /// Every row within its tolerance, parameters as tabulated.
    #[test]
    fn paper_targets_hold() {
        let rows = reproduce(None).unwrap();
        assert_eq!(rows.len(), 6 + 2 + 6 + 3);
        for r in &rows {
            assert!(
                r.within,
                "{} {}: paper {} ours {} (tol {:.1} %)",
                r.case, r.quantity, r.paper, r.ours, r.tolerance_pct
            );
        }
    }
}
