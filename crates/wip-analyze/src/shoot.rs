//! Hammer kinematics from the measured hammer pressure (paper
//! `alg:y0_iterative`, `eq:AbnormalStrikeLmaxCond`, `eq:AbnormalStrikeLintaveCond`).
//!
//! The hammer ODE `eq:HammerFBDImplemented` without walls, driven by the measured `p_h`
//! (linearly interpolated between samples) and `p_e`. `alg:y0_iterative` takes `p_e(t)`; without
//! an exhaust sensor it is `p_atm`, as in the paper's analyses ([`shoot`]), else
//! [`shoot_with_exhaust`]. With `p_e = p_atm`:
//! `M_h s'' = p_h,gauge A_h + F_sh - c_2 s' - k (y0 + s)`, where `s` is the travel from `y0`.
//! It is integrated with the `wip-model` Dormand–Prince RK45, at `rtol 1e-8`, with steps no
//! longer than one sample so that the piecewise-linear input is followed.
//!
//! * [`shoot`]: the start position `y0` such that the hammer arrives at `L_max` exactly at `t_hp`,
//!   iterated as the paper does (`y0 <- 0.95 y0_new + 0.05 y0`, `y0_new = L_max - s(t_hp)`),
//!   until `|y0 - y0_new| < 1e-7 m` (at most 200 iterations).
//! * [`energy_at_travel`]: the energy when the travel from a given `y0` first reaches a given
//!   length, the abnormal-strike bounds (`L_max` from `y0 = 0`, or the normal strikes' mean
//!   `L_int` from `y0 = L_max - mean L_int`).

use nalgebra::Vector2;
use wip_model::rk45::{Direction, Event, Rk45, StopReason};
use wip_model::{Drill, Params};

use crate::AnalyzeError;

/// The hammer as the analysis sees it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Hammer {
    pub m_h_kg: f64,
    pub a_h_m2: f64,
    pub k_n_m: f64,
    /// `eq:Fsh`.
    pub f_sh_n: f64,
    pub c2_kg_s: f64,
    pub l_max_m: f64,
}

impl Hammer {
    /// The hammer `wip analyze` integrates: the `tab:parametersTable` geometry (calibrated
    /// preset, case 1a) with viscous friction `c2_kg_s` (the paper's calibration is 1.75 kg/s).
    pub fn paper(c2_kg_s: f64) -> Result<Self, AnalyzeError> {
        if !(c2_kg_s.is_finite() && c2_kg_s >= 0.0) {
            return Err(AnalyzeError::NotPositive {
                name: "c2_kg_s",
                value: c2_kg_s,
            });
        }
        let mut p = wip_model::Preset::Calibrated(wip_model::LcCase::A1).params();
        p.c2_kg_s = c2_kg_s;
        Self::from_params(&p)
    }

    /// From model parameters (geometry of `tab:parametersTable`, `c2` as given).
    pub fn from_params(p: &Params) -> Result<Self, AnalyzeError> {
        let d = Drill::new(p.clone()).map_err(AnalyzeError::Model)?;
        Ok(Self {
            m_h_kg: p.m_h_kg,
            a_h_m2: d.a_h_m2,
            k_n_m: p.k_n_m,
            f_sh_n: d.f_sh_n,
            c2_kg_s: p.c2_kg_s,
            l_max_m: d.l_max_m,
        })
    }
}

/// The result of the shooting.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Shot {
    pub y0_m: f64,
    /// Travel from `y0` to `t_hp`, `L_int`.
    pub l_int_m: f64,
    pub v_mps: f64,
    /// `E_p = M_h v^2 / 2` at `t_hp`.
    pub e_p_j: f64,
    pub iterations: usize,
    pub converged: bool,
}

fn solver(dt_s: f64) -> Rk45 {
    Rk45::builder()
        .rtol(1e-8)
        .atol_vec(&[1e-10, 1e-8])
        .max_step(dt_s)
        .build()
        .expect("constant, valid tolerances")
}

/// Pressure (gauge Pa) at time `t` from the start sample, linear between samples.
fn p_at(ph_pa: &[f64], dt_s: f64, t: f64) -> f64 {
    let x = (t / dt_s).max(0.0);
    let i = (x.floor() as usize).min(ph_pa.len().saturating_sub(2));
    let f = x - i as f64;
    ph_pa[i] * (1.0 - f) + ph_pa[(i + 1).min(ph_pa.len() - 1)] * f
}

/// Integrate the travel from rest at `y0` for `t_end` seconds; returns (s, v) at the end or at
/// the first time the travel reaches `stop_at` (with `true`).
fn fly(
    h: &Hammer,
    ph_pa: &[f64],
    pe_pa: Option<&[f64]>,
    dt_s: f64,
    y0: f64,
    t_end: f64,
    stop_at: Option<f64>,
) -> Result<(Vector2<f64>, bool), AnalyzeError> {
    let rhs = |t: f64, x: &Vector2<f64>| {
        let dp = p_at(ph_pa, dt_s, t) - pe_pa.map_or(0.0, |pe| p_at(pe, dt_s, t));
        let f = dp * h.a_h_m2 + h.f_sh_n - h.c2_kg_s * x[1] - h.k_n_m * (y0 + x[0]);
        Vector2::new(x[1], f / h.m_h_kg)
    };
    let target = stop_at.unwrap_or(f64::INFINITY);
    let g = move |_t: f64, x: &Vector2<f64>| x[0] - target;
    let events = [Event::new(&g, Direction::Rising)];
    let evs: &[Event<'_, 2>] = if stop_at.is_some() { &events } else { &[] };
    let sol = solver(dt_s)
        .solve(rhs, 0.0, Vector2::zeros(), t_end, evs, &mut |_| {})
        .map_err(AnalyzeError::Integrator)?;
    Ok((sol.y, matches!(sol.stop, StopReason::Event { .. })))
}

/// `alg:y0_iterative`. `ph_pa` is the gauge hammer pressure from `t0` on; `t_hp_s` the strike
/// time after `t0`.
pub fn shoot(h: &Hammer, ph_pa: &[f64], dt_s: f64, t_hp_s: f64) -> Result<Shot, AnalyzeError> {
    shoot_with_exhaust(h, ph_pa, None, dt_s, t_hp_s)
}

/// `alg:y0_iterative` with a measured gauge exhaust pressure `pe_pa` (same samples as `ph_pa`).
pub fn shoot_with_exhaust(
    h: &Hammer,
    ph_pa: &[f64],
    pe_pa: Option<&[f64]>,
    dt_s: f64,
    t_hp_s: f64,
) -> Result<Shot, AnalyzeError> {
    if pe_pa.is_some_and(|pe| pe.len() != ph_pa.len() || pe.iter().any(|v| !v.is_finite())) {
        return Err(AnalyzeError::BadSignal(
            "exhaust pressure must be finite and as long as the hammer pressure",
        ));
    }
    if ph_pa.len() < 2 || ph_pa.iter().any(|v| !v.is_finite()) {
        return Err(AnalyzeError::BadSignal(
            "hammer pressure has a dropout or is too short during the stroke",
        ));
    }
    if !(t_hp_s > 0.0 && t_hp_s <= (ph_pa.len() - 1) as f64 * dt_s) {
        return Err(AnalyzeError::NotPositive {
            name: "t_hp_s",
            value: t_hp_s,
        });
    }
    const RELAX: f64 = 0.95;
    const TOL_M: f64 = 1e-7;
    let mut y0 = 0.0;
    for it in 1..=200 {
        let (x, _) = fly(h, ph_pa, pe_pa, dt_s, y0, t_hp_s, None)?;
        let y0_new = h.l_max_m - x[0];
        let err = (y0 - y0_new).abs();
        if err < TOL_M {
            let v = x[1];
            return Ok(Shot {
                y0_m: y0_new,
                l_int_m: x[0],
                v_mps: v,
                e_p_j: 0.5 * h.m_h_kg * v * v,
                iterations: it,
                converged: true,
            });
        }
        y0 = RELAX * y0_new + (1.0 - RELAX) * y0;
    }
    let (x, _) = fly(h, ph_pa, pe_pa, dt_s, y0, t_hp_s, None)?;
    Ok(Shot {
        y0_m: y0,
        l_int_m: x[0],
        v_mps: x[1],
        e_p_j: 0.5 * h.m_h_kg * x[1] * x[1],
        iterations: 200,
        converged: false,
    })
}

/// Energy when the travel from rest at `y0` first reaches `travel_m` within the samples given;
/// `None` if it never does.
pub fn energy_at_travel(
    h: &Hammer,
    ph_pa: &[f64],
    dt_s: f64,
    y0_m: f64,
    travel_m: f64,
) -> Result<Option<f64>, AnalyzeError> {
    if ph_pa.len() < 2 || ph_pa.iter().any(|v| !v.is_finite()) {
        return Err(AnalyzeError::BadSignal(
            "hammer pressure has a dropout or is too short during the stroke",
        ));
    }
    let t_end = (ph_pa.len() - 1) as f64 * dt_s;
    let (x, hit) = fly(h, ph_pa, None, dt_s, y0_m, t_end, Some(travel_m))?;
    Ok(hit.then(|| 0.5 * h.m_h_kg * x[1] * x[1]))
}

#[cfg(test)]
mod tests {
    use super::*;
    use wip_model::{LcCase, Preset};

    fn hammer() -> Hammer {
        Hammer::from_params(&Preset::Calibrated(LcCase::A1).params()).unwrap()
    }

    /// Constant pressure, no friction, no spring: the motion is uniform acceleration
    /// `a = (p A + F_sh)/M`, so a hammer that strikes at `T` started at
    /// `y0 = L_max - a T^2 / 2` and arrives with `E = M (a T)^2 / 2`.
    #[test]
    fn constant_pressure_is_analytic() {
        let h = Hammer {
            k_n_m: 0.0,
            c2_kg_s: 0.0,
            ..hammer()
        };
        let p = 2.0e5;
        let dt = 1e-4;
        let ph = vec![p; 400];
        let t_hp = 0.0123;
        let a = (p * h.a_h_m2 + h.f_sh_n) / h.m_h_kg;
        let s = shoot(&h, &ph, dt, t_hp).unwrap();
        assert!(s.converged);
        assert!((s.l_int_m - 0.5 * a * t_hp * t_hp).abs() < 1e-9, "{s:?}");
        assert!((s.y0_m - (h.l_max_m - 0.5 * a * t_hp * t_hp)).abs() < 1e-7);
        assert!((s.e_p_j - 0.5 * h.m_h_kg * (a * t_hp).powi(2)).abs() < 1e-6 * s.e_p_j);
        // The same hammer reaches a travel d at sqrt(2 d / a) with E = M a d.
        let e = energy_at_travel(&h, &ph, dt, 0.0, 0.05).unwrap().unwrap();
        assert!((e - h.m_h_kg * a * 0.05).abs() < 1e-6 * e, "{e}");
        assert_eq!(
            energy_at_travel(&h, &[0.0; 10], dt, 0.0, 0.05).unwrap(),
            None,
            "no pressure, no travel"
        );
    }

    /// With the spring the shooting needs a few relaxed iterations and still lands on L_max.
    #[test]
    fn spring_and_friction_converge() {
        let h = hammer();
        let ph: Vec<f64> = (0..800)
            .map(|i| 3.0e5 * (1.0 - (-(i as f64) / 40.0).exp()))
            .collect();
        let s = shoot(&h, &ph, 2e-5, 0.012).unwrap();
        assert!(
            s.converged && s.iterations > 1 && s.iterations < 50,
            "{s:?}"
        );
        assert!((s.y0_m + s.l_int_m - h.l_max_m).abs() < 1e-6);
        assert!(shoot(&h, &[f64::NAN; 10], 1e-3, 0.005).is_err());
        assert!(
            shoot(&h, &ph, 2e-5, 1.0).is_err(),
            "t_hp beyond the samples"
        );
    }
}
