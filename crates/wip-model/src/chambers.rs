//! Flow and thermodynamics of the vent, hammer and exhaust chambers (paper
//! `sec:SubFlowThermoDynamics`). Each function is one equation; signs follow `docs/model.md`
//! convention C3 (mass flows taken from the higher-pressure side; valve 1 positive into the
//! hammer chamber, valve 2 positive out of the exhaust chamber, leakage positive from the hammer
//! chamber into the exhaust chamber).

use crate::gas::Gas;

/// Orifice mass flow magnitude from upstream `(p_u, rho_u)` to downstream `p_d`,
/// `eq:massfloworificeunchoked` when `p_d/p_u > r*` (`eq:chokedcondition`), else
/// `eq:massfloworificechoked`. Requires `p_u >= p_d`; returns 0 for no pressure difference.
///
/// **Deviation, named (laminar transition).** For `p_d/p_u > r_lam` the flow is taken linear in
/// the pressure difference, matched to the published law at `r_lam` (continuous, monotone), as
/// in the laminar-transition treatment of Simscape's gas orifice blocks. The published law's
/// slope `d mdot/d dp ~ dp^-1/2` is infinite at zero difference, which makes a nearly balanced
/// chamber arbitrarily stiff for an explicit integrator. With `r_lam = 0.999` only flows with
/// `dp < 0.1 % p_u` change; `r_lam >= 1` is the published law exactly.
pub fn orifice_flow(
    gas: &Gas,
    cd: f64,
    area_m2: f64,
    p_u: f64,
    rho_u: f64,
    p_d: f64,
    r_lam: f64,
) -> f64 {
    if area_m2 <= 0.0 || p_u <= p_d || p_u <= 0.0 || rho_u <= 0.0 {
        return 0.0;
    }
    let g = gas.gamma;
    let r = (p_d / p_u).max(0.0);
    if r > gas.critical_pressure_ratio() {
        let unchoked = |r: f64| {
            let bracket = r.powf(2.0 / g) - r.powf((g + 1.0) / g);
            cd * area_m2 * (2.0 * rho_u * p_u * (g / (g - 1.0)) * bracket.max(0.0)).sqrt()
        };
        if r > r_lam && r_lam < 1.0 {
            unchoked(r_lam) * (1.0 - r) / (1.0 - r_lam)
        } else {
            unchoked(r)
        }
    } else {
        cd * area_m2 * (g * rho_u * p_u * (2.0 / (g + 1.0)).powf((g + 1.0) / (g - 1.0))).sqrt()
    }
}

/// Signed flow between two chambers `a -> b` (positive from `a` to `b`), taken from the
/// higher-pressure side (`eq:upstreamcondition`).
#[allow(clippy::too_many_arguments)]
pub fn signed_orifice_flow(
    gas: &Gas,
    cd: f64,
    area_m2: f64,
    p_a: f64,
    rho_a: f64,
    p_b: f64,
    rho_b: f64,
    r_lam: f64,
) -> f64 {
    if p_a >= p_b {
        orifice_flow(gas, cd, area_m2, p_a, rho_a, p_b, r_lam)
    } else {
        -orifice_flow(gas, cd, area_m2, p_b, rho_b, p_a, r_lam)
    }
}

/// Gap leakage `eq:leakage`: Couette plus Poiseuille flow in the annulus of width `h`
/// over the hammer length `L_h`, span `pi D_h`, at the hammer-chamber density (as published,
/// whatever the flow direction). Positive from the hammer chamber into the exhaust chamber.
#[allow(clippy::too_many_arguments)] // one argument per symbol of the equation
pub fn leakage(
    gas: &Gas,
    rho_h: f64,
    ydot: f64,
    p_h: f64,
    p_e: f64,
    h_gap_m: f64,
    l_h_m: f64,
    d_h_m: f64,
) -> f64 {
    let q = 0.5 * ydot * h_gap_m + (p_h - p_e) / l_h_m * h_gap_m.powi(3) / (12.0 * gas.mu_pa_s);
    rho_h * q * std::f64::consts::PI * d_h_m
}

/// Vent chamber density rate `eq:rhodotPlenum` with the effective volume `eq:Vveff`.
pub fn vent_density_rate(mdot_in: f64, mdot_v1: f64, v_v_eff_m3: f64) -> f64 {
    (mdot_in - mdot_v1) / v_v_eff_m3
}

/// Vent chamber pressure rate `eq:dotpv` (isentropic vent, `eq:isentrope`).
pub fn vent_pressure_rate(gas: &Gas, p_v: f64, rho_v: f64, rho_v_dot: f64) -> f64 {
    gas.gamma * (p_v / rho_v) * rho_v_dot
}

/// Hammer chamber stagnation density rate `eq:PistonDensityRate`.
pub fn hammer_density_rate(
    mdot_v1: f64,
    mdot_leak: f64,
    v_h: f64,
    v_h_dot: f64,
    rho_0h: f64,
) -> f64 {
    (mdot_v1 - mdot_leak) / v_h - (v_h_dot / v_h) * rho_0h
}

/// Exhaust chamber stagnation density rate `eq:ExhaustDensityRate`, divided by `V_e`
/// (the printed `V_h` is a typo, `docs/model.md` convention C5).
pub fn exhaust_density_rate(
    mdot_v2: f64,
    mdot_leak: f64,
    v_e: f64,
    v_e_dot: f64,
    rho_0e: f64,
) -> f64 {
    (-mdot_v2 + mdot_leak) / v_e - (v_e_dot / v_e) * rho_0e
}

/// Exhaust chamber static state from its stagnation density (`eq:T0e`, `eq:Te`, `eq:rhoe`,
/// `eq:pe`): returns `(T_0e, T_e, rho_e, p_e)`.
pub fn exhaust_state(
    gas: &Gas,
    rho_0e: f64,
    ydot: f64,
    rho_atm: f64,
    t_0atm_k: f64,
) -> (f64, f64, f64, f64) {
    let g = gas.gamma;
    let t0e = (rho_0e / rho_atm).powf(g - 1.0) * t_0atm_k;
    let te = t0e - (g - 1.0) / 2.0 * (ydot * ydot / (g * gas.r_j_kgk));
    let rho_e = (te / t0e).powf(1.0 / (g - 1.0)) * rho_0e;
    let p_e = rho_e * gas.r_j_kgk * te;
    (t0e, te, rho_e, p_e)
}

/// Hammer-chamber temperature rate, published closure `eq:Th` with `v = |ydot|`:
/// `rho_h C_v dT_h/dt = ((mdot_v1 - mdot_leak)/V_h) p_h/rho_h - rho_h d/dt(v^2/2)`,
/// where `d/dt(v^2/2) = ydot * yddot`.
#[allow(clippy::too_many_arguments)] // one argument per symbol of the equation
pub fn hammer_temperature_rate_paper(
    gas: &Gas,
    rho_h: f64,
    p_h: f64,
    v_h: f64,
    mdot_v1: f64,
    mdot_leak: f64,
    ydot: f64,
    yddot: f64,
) -> f64 {
    (((mdot_v1 - mdot_leak) / v_h) * p_h / rho_h - rho_h * ydot * yddot) / (rho_h * gas.cv())
}

/// Hammer-chamber temperature rate, open-system first law with boundary work
/// (`docs/model.md` convention C6): `m C_v dT/dt = sum_in mdot (c_p T_in - C_v T) - sum_out mdot R T - p dV/dt`.
/// Inflow through the valve arrives at the vent temperature `T_v`; a reversed leak arrives at
/// the exhaust temperature `T_e`.
#[allow(clippy::too_many_arguments)]
pub fn hammer_temperature_rate_first_law(
    gas: &Gas,
    mass_h: f64,
    t_h: f64,
    p_h: f64,
    v_h_dot: f64,
    mdot_v1: f64,
    t_v: f64,
    mdot_leak: f64,
    t_e: f64,
) -> f64 {
    let (cv, cp, r) = (gas.cv(), gas.cp(), gas.r_j_kgk);
    let valve = if mdot_v1 >= 0.0 {
        mdot_v1 * (cp * t_v - cv * t_h)
    } else {
        mdot_v1 * r * t_h
    };
    let leak = if mdot_leak >= 0.0 {
        -mdot_leak * r * t_h
    } else {
        -mdot_leak * (cp * t_e - cv * t_h)
    };
    (valve + leak - p_h * v_h_dot) / (mass_h * cv)
}

#[cfg(test)]
mod tests {
    use super::*;

    const AIR: Gas = Gas::AIR;

    #[test]
    fn choked_orifice_by_hand() {
        // p_u = 790828.6 Pa (100 psig), rho_u = p/(R*300) = 9.18372, p_d = atm -> choked.
        // mdot = 0.45 * 8.10732e-5 * sqrt(1.4 * 9.18372 * 790828.6 * 0.334898) = 3.64829e-5 * 1845.32
        //      = 0.067323 kg/s
        let p_u = 101_352.9 + 689_475.73;
        let rho_u = p_u / (287.04 * 300.0);
        let a = std::f64::consts::PI / 4.0 * 0.01016f64.powi(2);
        let m = orifice_flow(&AIR, 0.45, a, p_u, rho_u, 101_352.9, 0.999);
        let hand = 0.45 * a * (1.4 * rho_u * p_u * (2.0f64 / 2.4).powi(6)).sqrt();
        assert!((m - hand).abs() < 1e-15);
        assert!((m - 0.067_323).abs() < 2e-6, "{m}");
    }

    #[test]
    fn unchoked_orifice_by_hand() {
        // p_u = 2e5, rho_u = 2.0, p_d = 1.5e5: r = 0.75 > 0.5283
        // bracket = 0.75^(2/1.4) - 0.75^(2.4/1.4) = 0.663004 - 0.610700 = 0.052304
        // mdot = 0.6e-4 * sqrt(2*2*2e5*3.5*0.052304) = 0.6e-4 * 382.73 = 0.022964
        let m = orifice_flow(&AIR, 0.6, 1e-4, 2e5, 2.0, 1.5e5, 0.999);
        assert!((m - 0.022_964).abs() < 2e-6, "{m}");
        // Continuous at the critical ratio.
        let rc = AIR.critical_pressure_ratio();
        let below = orifice_flow(&AIR, 0.6, 1e-4, 2e5, 2.0, 2e5 * rc * (1.0 - 1e-9), 0.999);
        let above = orifice_flow(&AIR, 0.6, 1e-4, 2e5, 2.0, 2e5 * rc * (1.0 + 1e-9), 0.999);
        assert!((below - above).abs() / below < 1e-6);
        // No difference, no flow; reversed flow takes the other side's density.
        assert_eq!(orifice_flow(&AIR, 0.6, 1e-4, 2e5, 2.0, 2e5, 0.999), 0.0);
        let rev = signed_orifice_flow(&AIR, 0.6, 1e-4, 1.5e5, 1.0, 2e5, 2.0, 0.999);
        assert!((rev + m).abs() < 1e-15);
    }

    /// The laminar transition: continuous at r_lam, linear below it, and the published law
    /// unchanged outside (and everywhere with r_lam = 1).
    #[test]
    fn laminar_transition() {
        let f = |pd: f64, rl: f64| orifice_flow(&AIR, 0.6, 1e-4, 2e5, 2.0, pd, rl);
        let at = f(2e5 * 0.999, 1.0);
        assert!(
            (f(2e5 * 0.999 * (1.0 + 1e-12), 0.999) - at).abs() < 1e-9 * at,
            "continuous"
        );
        // Half way into the linear band the flow is half the matched value.
        assert!((f(2e5 * 0.9995, 0.999) - 0.5 * at).abs() < 1e-12);
        assert_eq!(f(1.5e5, 0.999), f(1.5e5, 1.0));
        // The published law's slope is unbounded near dp = 0, the regularised one is not.
        let slope =
            |rl: f64| (f(2e5 * (1.0 - 1e-9), rl) - f(2e5 * (1.0 - 2e-9), rl)).abs() / (2e5 * 1e-9);
        assert!(
            slope(1.0) > 50.0 * slope(0.999),
            "{} vs {}",
            slope(1.0),
            slope(0.999)
        );
    }

    #[test]
    fn leakage_by_hand() {
        // rho 9, ydot 10, dp = 5e5 Pa, h 7.5e-5, L_h 0.03, D_h 0.02845, mu 1.846e-5:
        // q = 0.5*10*7.5e-5 + 5e5/0.03 * 4.21875e-13/(12*1.846e-5) = 3.75e-4 + 0.0317417 = 0.0321167
        // mdot = 9 * 0.0321167 * pi * 0.02845 = 0.0258350
        let m = leakage(&AIR, 9.0, 10.0, 6e5, 1e5, 7.5e-5, 0.03, 0.02845);
        assert!((m - 0.025_835).abs() < 2e-6, "{m}");
        assert!(
            leakage(&AIR, 1.0, 0.0, 1e5, 2e5, 7.5e-5, 0.03, 0.02845) < 0.0,
            "reverses with dp"
        );
    }

    #[test]
    fn exhaust_closure_by_hand() {
        // At rest and at atmospheric density the exhaust is at atmosphere.
        let rho_atm = 101_352.9 / (287.04 * 300.0);
        let (t0e, te, rho_e, p_e) = exhaust_state(&AIR, rho_atm, 0.0, rho_atm, 300.0);
        assert!(
            (t0e - 300.0).abs() < 1e-12
                && (te - 300.0).abs() < 1e-12
                && (rho_e - rho_atm).abs() < 1e-15
        );
        assert!((p_e - 101_352.9).abs() < 1e-8);
        // Doubling the density: T_0e = 2^0.4 * 300 = 395.85; moving at 20 m/s:
        // T_e = 395.85 - 0.2 * 400/(1.4*287.04) = 395.85 - 0.19907 = 395.65
        let (t0e, te, rho_e, p_e) = exhaust_state(&AIR, 2.0 * rho_atm, 20.0, rho_atm, 300.0);
        assert!((t0e - 300.0 * 2f64.powf(0.4)).abs() < 1e-9);
        assert!((t0e - te - 0.199_07).abs() < 1e-5);
        assert!((p_e - rho_e * 287.04 * te).abs() < 1e-6);
    }

    #[test]
    fn vent_rates_by_hand() {
        // mdot_in 7.14e-4, no valve flow, V 7.25e-5: rho_dot = 9.8483 kg/m3/s
        let rd = vent_density_rate(7.14e-4, 0.0, 7.25e-5);
        assert!((rd - 9.848_28).abs() < 1e-4);
        // p_dot = 1.4 * (R T) * rho_dot at 300 K = 1.4 * 86112 * 9.84828 = 1.18728e6 Pa/s
        let pd = vent_pressure_rate(&AIR, 287.04 * 300.0, 1.0, rd);
        assert!((pd - 1.187_28e6).abs() < 5.0, "{pd}");
    }

    #[test]
    fn temperature_closures() {
        // Closed chamber expanding: paper closure keeps T (no p dV), first law cools it.
        let paper = hammer_temperature_rate_paper(
            &AIR,
            5.0,
            5.0 * 287.04 * 300.0,
            2e-5,
            0.0,
            0.0,
            0.0,
            0.0,
        );
        assert_eq!(paper, 0.0);
        let m = 5.0 * 2e-5;
        let p = 5.0 * 287.04 * 300.0;
        let fl = hammer_temperature_rate_first_law(&AIR, m, 300.0, p, 1e-3, 0.0, 300.0, 0.0, 300.0);
        // dT/dt = -p dV / (m C_v) = -430560 * 1e-3 / (1e-4 * 717.6) = -6000 K/s
        assert!((fl + 6000.0).abs() < 1e-6, "{fl}");
        // Filling at equal temperature: paper and first law agree (both (gamma-1) T mdot / m).
        let a = hammer_temperature_rate_paper(&AIR, 5.0, p, 2e-5, 0.01, 0.0, 0.0, 0.0);
        let b = hammer_temperature_rate_first_law(&AIR, m, 300.0, p, 0.0, 0.01, 300.0, 0.0, 300.0);
        assert!((a - b).abs() < 1e-9 * a.abs(), "{a} {b}");
    }
}
