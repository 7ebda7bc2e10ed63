//! The coupled equations of motion, `alg:PressureHammerEOM`: state
//! `x = [p_v, rho_v, rho_0h, rho_0e, y, ydot, T_h]` and its derivative.
//!
//! ## The stiff rest phase and its remedy
//! Once the hammer rests on the bit the exhaust chamber is its dead volume `V_0e = 3.967e-7 m^3`
//! behind a 1.5e-4 m^2 orifice. Linearised, `rho_0e` relaxes with the time constant
//! `tau_e = V_e / (R T dmdot_v2/dp_e)`, about 10 us while the leak is large and going to zero as
//! the leak dies (the orifice law has an infinite slope at zero pressure difference): an explicit
//! method would need ever smaller steps for the whole second-long rest phase.
//!
//! The remedy is a singular-perturbation (quasi-steady) closure, [`ExhaustMode::QuasiSteady`]:
//! `rho_0e` is the root of `eq:ExhaustDensityRate` = 0 for the current hammer and hammer-chamber
//! state (a strictly decreasing function of `rho_0e`, solved by Brent's method) instead of an
//! integrated state. The cycle driver ([`crate::cycles`]) integrates the exhaust dynamically from
//! each valve opening until the strike has settled and the valve has closed, and quasi-steadily
//! from then to the next opening, so every strike (`t_h`, `E`) is computed with the full model of
//! the paper. Tests in `cycles` show the first strike of a run equal to [`crate::strike`]'s single
//! strike and later strikes equal to a fully dynamic run within 0.1 %.

use std::cell::Cell;

use nalgebra::SVector;

use crate::chambers::{
    exhaust_density_rate, exhaust_state, hammer_density_rate, hammer_temperature_rate_first_law,
    hammer_temperature_rate_paper, leakage, signed_orifice_flow, vent_density_rate,
    vent_pressure_rate,
};
use crate::hammer::{constant_force, net_force, volumes, wall_force, Contact};
use crate::params::{EnergyClosure, ParamError, Params};
use crate::roots::brent;
use crate::valve::area_fraction;

/// Model state, `alg:PressureHammerEOM`.
pub type State = SVector<f64, 7>;

/// Indices into [`State`].
pub mod ix {
    pub const P_V: usize = 0;
    pub const RHO_V: usize = 1;
    pub const RHO_0H: usize = 2;
    pub const RHO_0E: usize = 3;
    pub const Y: usize = 4;
    pub const YDOT: usize = 5;
    pub const T_H: usize = 6;
}

/// How the exhaust chamber is closed (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ExhaustMode {
    /// `rho_0e` integrated with `eq:ExhaustDensityRate`.
    Dynamic,
    /// `rho_0e` slaved to the zero of `eq:ExhaustDensityRate`.
    QuasiSteady,
}

/// One valve opening: when, for how long, and how it opens.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Opening {
    /// Opening time on the model clock.
    pub t0_s: f64,
    /// Close time after opening.
    pub t_close_s: f64,
    /// `t_open / t_close` for the paper law.
    pub t_open_frac: f64,
    /// Multiplier on the open area (1 = full bore; < 1 a partial opening).
    pub area_scale: f64,
}

/// The piecewise regime a segment is integrated in: valve, exhaust closure and wall contact.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Regime {
    pub opening: Option<Opening>,
    pub exhaust: ExhaustMode,
    pub contact: Contact,
}

impl Regime {
    /// The paper's piecewise regime at a state (contact from the position).
    pub fn at(drill: &Drill, x: &State, opening: Option<Opening>, exhaust: ExhaustMode) -> Self {
        Self {
            opening,
            exhaust,
            contact: Contact::at(x[ix::Y], drill.l_max_m),
        }
    }
}

/// Everything derived from the state that the outputs need.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Diagnostics {
    pub p_h_pa: f64,
    pub p_e_pa: f64,
    pub rho_0e: f64,
    pub t_e_k: f64,
    pub mdot_v1_kg_s: f64,
    pub mdot_leak_kg_s: f64,
    pub mdot_v2_kg_s: f64,
    /// Net hammer force `F_h = M_h yddot` (the load cell reads `-F_h`, `eq:FLCdef`).
    pub f_h_n: f64,
    pub a_v1_m2: f64,
}

struct ExhaustSide {
    t_e: f64,
    p_e: f64,
    mdot_leak: f64,
    mdot_v2: f64,
}

/// A drill: validated parameters and the constants derived from them.
#[derive(Debug, Clone)]
pub struct Drill {
    pub params: Params,
    /// `pi D_v1^2 / 4`.
    pub a_v1_m2: f64,
    /// `pi D_v2^2 / 4`.
    pub a_v2_m2: f64,
    /// `eq:area`.
    pub a_h_m2: f64,
    /// `p_atm / (R T_0atm)`.
    pub rho_atm: f64,
    pub l_max_m: f64,
    /// `eq:Fsh`.
    pub f_sh_n: f64,
    /// `eq:Vveff`.
    pub v_v_eff_m3: f64,
    qs_guess: Cell<f64>,
}

impl Drill {
    pub fn new(params: Params) -> Result<Self, ParamError> {
        params.validate()?;
        let quarter_pi = std::f64::consts::PI / 4.0;
        let l_max = params.l_max_m();
        let rho_atm = params.p_atm_pa / (params.gas.r_j_kgk * params.t_0atm_k);
        Ok(Self {
            a_v1_m2: quarter_pi * params.d_v1_m.powi(2),
            a_v2_m2: quarter_pi * params.d_v2_m.powi(2),
            a_h_m2: quarter_pi * params.d_h_m.powi(2),
            rho_atm,
            l_max_m: l_max,
            f_sh_n: constant_force(
                params.k_n_m,
                params.l_s_m,
                l_max,
                params.c1_n,
                params.m_h_kg,
                params.g_m_s2,
            ),
            v_v_eff_m3: params.v_v_m3 * params.eta_v,
            qs_guess: Cell::new(rho_atm),
            params,
        })
    }

    /// State at the first opening (`docs/model.md` conventions C1–C2): vent at `p_atm + p_open` and
    /// `T_0atm`, hammer and exhaust chambers at atmosphere, hammer at rest at `y0`.
    pub fn initial_state(&self, p_open_gauge_pa: f64, y0_m: f64) -> State {
        let p = &self.params;
        let p_v = p.p_atm_pa + p_open_gauge_pa;
        State::from([
            p_v,
            p_v / (p.gas.r_j_kgk * p.t_0atm_k),
            self.rho_atm,
            self.rho_atm,
            y0_m,
            0.0,
            p.t_0atm_k,
        ])
    }

    /// Nominal opening at `t0` from the parameters.
    pub fn nominal_opening(&self, t0_s: f64) -> Opening {
        Opening {
            t0_s,
            t_close_s: self.params.t_close_s,
            t_open_frac: self.params.t_open_frac,
            area_scale: 1.0,
        }
    }

    /// Valve-1 flow area at `t` (0 when the valve is closed).
    pub fn valve_area(&self, t: f64, opening: Option<&Opening>) -> f64 {
        match opening {
            None => 0.0,
            Some(o) => {
                self.a_v1_m2
                    * o.area_scale
                    * area_fraction(&self.params.valve, t - o.t0_s, o.t_close_s, o.t_open_frac)
            }
        }
    }

    /// Derivative and diagnostics. In quasi-steady mode the root of the exhaust closure is
    /// cached as the next call's starting bracket.
    pub fn evaluate(&self, t: f64, x: &State, r: &Regime) -> (State, Diagnostics) {
        let out = self.evaluate_from(t, x, r, self.qs_guess.get());
        if r.exhaust == ExhaustMode::QuasiSteady {
            self.qs_guess.set(out.1.rho_0e);
        }
        out
    }

    /// The hammer chamber's pressure in state `x`, `eq:ppiston`.
    pub fn p_h_pa(&self, x: &State) -> f64 {
        x[ix::RHO_0H] * self.params.gas.r_j_kgk * x[ix::T_H]
    }

    /// Diagnostics without touching the cached quasi-steady guess, so that sampling a run
    /// cannot change its integration by a single bit.
    pub fn diagnose(&self, t: f64, x: &State, r: &Regime) -> Diagnostics {
        self.evaluate_from(t, x, r, self.qs_guess.get()).1
    }

    /// The quasi-steady exhaust density for a state (used when switching modes).
    pub fn quasi_steady_exhaust(&self, x: &State, contact: Contact) -> f64 {
        let p = &self.params;
        let rho_h = x[ix::RHO_0H];
        let p_h = rho_h * p.gas.r_j_kgk * x[ix::T_H];
        let (_, _, v_e, v_e_dot) = volumes(
            contact,
            x[ix::Y],
            x[ix::YDOT],
            self.l_max_m,
            self.a_h_m2,
            p.v_0h_m3,
            p.v_0e_m3,
        );
        let guess = if x[ix::RHO_0E] > 0.0 {
            x[ix::RHO_0E]
        } else {
            self.rho_atm
        };
        let r = self.quasi_steady_rho_0e(rho_h, p_h, x[ix::YDOT], v_e, v_e_dot, guess);
        self.qs_guess.set(r);
        r
    }

    fn evaluate_from(&self, t: f64, x: &State, r: &Regime, guess: f64) -> (State, Diagnostics) {
        let (opening, mode) = (r.opening.as_ref(), r.exhaust);
        let p = &self.params;
        let gas = &p.gas;
        let (p_v, rho_v, rho_h, y, ydot, t_h) = (
            x[ix::P_V],
            x[ix::RHO_V],
            x[ix::RHO_0H],
            x[ix::Y],
            x[ix::YDOT],
            x[ix::T_H],
        );
        // Hammer chamber thermodynamics: rho_h = rho_0h, eq:ppiston.
        let p_h = self.p_h_pa(x);
        let (v_h, v_h_dot, v_e, v_e_dot) = volumes(
            r.contact,
            y,
            ydot,
            self.l_max_m,
            self.a_h_m2,
            p.v_0h_m3,
            p.v_0e_m3,
        );
        let rho_0e = match mode {
            ExhaustMode::Dynamic => x[ix::RHO_0E],
            ExhaustMode::QuasiSteady => {
                self.quasi_steady_rho_0e(rho_h, p_h, ydot, v_e, v_e_dot, guess)
            }
        };
        let ex = self.exhaust_side(rho_h, p_h, ydot, rho_0e);
        let (t_e, p_e, mdot_leak, mdot_v2) = (ex.t_e, ex.p_e, ex.mdot_leak, ex.mdot_v2);
        // Mass flows.
        let a_v1 = self.valve_area(t, opening);
        let mdot_v1 =
            signed_orifice_flow(gas, p.c_v1, a_v1, p_v, rho_v, p_h, rho_h, p.orifice_r_lam);
        // Densities and pressures.
        let rho_v_dot = vent_density_rate(p.mdot_in_kg_s, mdot_v1, self.v_v_eff_m3);
        let p_v_dot = vent_pressure_rate(gas, p_v, rho_v, rho_v_dot);
        let rho_h_dot = hammer_density_rate(mdot_v1, mdot_leak, v_h, v_h_dot, rho_h);
        let rho_e_dot = match mode {
            ExhaustMode::Dynamic => exhaust_density_rate(mdot_v2, mdot_leak, v_e, v_e_dot, rho_0e),
            ExhaustMode::QuasiSteady => 0.0,
        };
        // Hammer dynamics.
        let f_bc = wall_force(r.contact, y, ydot, self.l_max_m, p.k_w_n_m, p.c_w_n_s_m);
        let f_h = net_force(
            p_h,
            p_e,
            self.a_h_m2,
            self.f_sh_n,
            p.c2_kg_s,
            p.k_n_m,
            y,
            ydot,
            f_bc,
        );
        let yddot = f_h / p.m_h_kg;
        // Hammer temperature.
        let t_h_dot = match p.energy {
            EnergyClosure::Paper => {
                hammer_temperature_rate_paper(gas, rho_h, p_h, v_h, mdot_v1, mdot_leak, ydot, yddot)
            }
            EnergyClosure::FirstLaw => {
                let t_v = p_v / (rho_v * gas.r_j_kgk);
                hammer_temperature_rate_first_law(
                    gas,
                    rho_h * v_h,
                    t_h,
                    p_h,
                    v_h_dot,
                    mdot_v1,
                    t_v,
                    mdot_leak,
                    t_e,
                )
            }
        };
        let dx = State::from([
            p_v_dot, rho_v_dot, rho_h_dot, rho_e_dot, ydot, yddot, t_h_dot,
        ]);
        let diag = Diagnostics {
            p_h_pa: p_h,
            p_e_pa: p_e,
            rho_0e,
            t_e_k: t_e,
            mdot_v1_kg_s: mdot_v1,
            mdot_leak_kg_s: mdot_leak,
            mdot_v2_kg_s: mdot_v2,
            f_h_n: f_h,
            a_v1_m2: a_v1,
        };
        (dx, diag)
    }

    /// Derivative only (the integrator's right-hand side).
    pub fn rhs(&self, t: f64, x: &State, r: &Regime) -> State {
        self.evaluate(t, x, r).0
    }

    /// The exhaust chamber's state and flows for a stagnation density (`eq:T0e`..`eq:pe`,
    /// `eq:leakage`, exhaust orifice): shared by the right-hand side and the quasi-steady closure.
    fn exhaust_side(&self, rho_h: f64, p_h: f64, ydot: f64, rho_0e: f64) -> ExhaustSide {
        let p = &self.params;
        let gas = &p.gas;
        let (_, t_e, rho_e, p_e) = exhaust_state(gas, rho_0e, ydot, self.rho_atm, p.t_0atm_k);
        let mdot_leak = leakage(gas, rho_h, ydot, p_h, p_e, p.h_gap_m, p.l_h_m, p.d_h_m);
        let mdot_v2 = signed_orifice_flow(
            gas,
            p.c_v2,
            self.a_v2_m2,
            p_e,
            rho_e,
            p.p_atm_pa,
            self.rho_atm,
            p.orifice_r_lam,
        );
        ExhaustSide {
            t_e,
            p_e,
            mdot_leak,
            mdot_v2,
        }
    }

    /// The `rho_0e` at which `eq:ExhaustDensityRate` vanishes for the given hammer-side state.
    #[allow(clippy::too_many_arguments)]
    pub fn quasi_steady_rho_0e(
        &self,
        rho_h: f64,
        p_h: f64,
        ydot: f64,
        v_e: f64,
        v_e_dot: f64,
        guess: f64,
    ) -> f64 {
        let f = |rho_0e: f64| {
            let ex = self.exhaust_side(rho_h, p_h, ydot, rho_0e);
            exhaust_density_rate(ex.mdot_v2, ex.mdot_leak, v_e, v_e_dot, rho_0e)
        };
        // f decreases strictly in rho_0e; bracket around the last root, widening geometrically.
        let guess = if guess.is_finite() && guess > 0.0 {
            guess
        } else {
            self.rho_atm
        };
        let (mut lo, mut hi) = (guess * 0.98, guess * 1.02);
        let mut tries = 0;
        while f(lo) <= 0.0 && tries < 60 {
            lo *= 0.5;
            tries += 1;
        }
        tries = 0;
        while f(hi) >= 0.0 && tries < 60 {
            hi *= 2.0;
            tries += 1;
        }
        brent(f, lo, hi, 1e-13 * guess, 100).unwrap_or(guess)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::params::Preset;

    #[test]
    fn quiescent_drill_is_at_rest() {
        // Valve closed, chambers at atmosphere, hammer on the top wall at its equilibrium
        // penetration F_sh / (k_w + k): nothing moves except the vent filling at mdot_in.
        let d = Drill::new(Preset::Ideal.params()).unwrap();
        let mut x = d.initial_state(0.0, 0.0);
        x[ix::Y] = d.f_sh_n / (d.params.k_w_n_m + d.params.k_n_m);
        let (dx, diag) = d.evaluate(0.0, &x, &Regime::at(&d, &x, None, ExhaustMode::Dynamic));
        assert!((diag.p_h_pa - d.params.p_atm_pa).abs() < 1e-6);
        assert!(dx[ix::YDOT].abs() < 1e-9, "yddot {}", dx[ix::YDOT]);
        // Rounding only (p - p_atm ~ 1e-10 Pa); during a strike these rates are ~1e4. The exhaust
        // rate is the largest: the orifice law's sqrt(dp) turns a 1e-10 Pa rounding error into
        // 1e-5 kg/m^3/s, the infinite slope at dp = 0 that makes the rest phase stiff.
        assert!(
            dx[ix::RHO_0H].abs() < 1e-8 && dx[ix::RHO_0E].abs() < 1e-4 && dx[ix::T_H].abs() < 1e-6,
            "{dx:?}"
        );
        assert!((dx[ix::RHO_V] - 7.14e-4 / 7.25e-5).abs() < 1e-9);
    }

    #[test]
    fn opening_accelerates_hammer_and_fills_chamber() {
        let d = Drill::new(Preset::Ideal.params()).unwrap();
        let x = d.initial_state(d.params.p_o_pa, 0.0);
        let o = d.nominal_opening(0.0);
        let (dx, diag) = d.evaluate(0.0, &x, &Regime::at(&d, &x, Some(o), ExhaustMode::Dynamic));
        assert!(
            diag.mdot_v1_kg_s > 0.06,
            "choked inflow {}",
            diag.mdot_v1_kg_s
        );
        assert!(dx[ix::P_V] < 0.0 && dx[ix::RHO_0H] > 0.0 && dx[ix::T_H] > 0.0);
    }

    #[test]
    fn quasi_steady_exhaust_zeroes_its_rate() {
        let d = Drill::new(Preset::Ideal.params()).unwrap();
        // Hammer resting on the bit, 50 psig in the hammer chamber.
        let rho_h = (d.params.p_atm_pa + 50.0 * crate::params::PA_PER_PSI) / (287.04 * 300.0);
        let p_h = rho_h * 287.04 * 300.0;
        let v_e = d.params.v_0e_m3;
        let rho = d.quasi_steady_rho_0e(rho_h, p_h, 0.0, v_e, 0.0, d.rho_atm);
        let mut x = d.initial_state(0.0, d.l_max_m);
        x[ix::RHO_0H] = rho_h;
        x[ix::RHO_0E] = rho;
        let (dx, diag) = d.evaluate(1.0, &x, &Regime::at(&d, &x, None, ExhaustMode::Dynamic));
        assert!(
            dx[ix::RHO_0E].abs() * v_e < 1e-9 * diag.mdot_leak_kg_s,
            "residual {}",
            dx[ix::RHO_0E]
        );
        assert!(diag.p_e_pa > d.params.p_atm_pa && diag.p_e_pa < p_h);
        assert!(
            (diag.mdot_v2_kg_s - diag.mdot_leak_kg_s).abs() < 1e-9 * diag.mdot_leak_kg_s,
            "outflow balances leak"
        );
    }
}
