//! One strike from a valve opening (paper `sec:idealModelResults`, `sec:ModelComp`): the valve
//! opens at `t0 = 0` with the vent at `p_atm + p_o`; the strike is the first crossing of
//! `y = L_max`, located as an event, with `E = M_h ydot^2 / 2` there
//! (`eq:HammerKineticEnergy`, `docs/model.md` convention C9). The exhaust chamber is integrated
//! dynamically throughout: this is the paper's model exactly.

use thiserror::Error;

use crate::drill::{ix, Drill, ExhaustMode, Regime};
use crate::hammer::Contact;
use crate::params::ParamError;
use crate::rk45::{IntegratorError, Rk45, Stats};
use crate::segment::{Segment, SegmentEnd};
pub use crate::trace::Sample;
use crate::trace::Sampler;

/// Default relative tolerance of model runs. At 1e-8 the strike time is converged to 1e-6 and the
/// energy to 1e-5 relative (against 1e-11, see `tolerance_convergence` below; measured 4e-8 and
/// 2.4e-6) at well under a millisecond per strike.
pub const DEFAULT_RTOL: f64 = 1e-8;

/// Model-run failures, each naming where it happened.
#[derive(Debug, Error, Clone, PartialEq)]
#[non_exhaustive]
pub enum ModelError {
    #[error(transparent)]
    Params(#[from] ParamError),
    /// The integrator's error is part of the message (not a separate cause, which a chain
    /// printer would print a second time).
    #[error("integrator failed in cycle {cycle} ({phase}): {error}")]
    Integrator {
        cycle: usize,
        phase: &'static str,
        error: IntegratorError,
    },
    #[error("cycle {cycle}: the vent did not reach the opening pressure {p_open_pa:.0} Pa within {waited_s} s after t = {t_s} s (mdot_in too small?)")]
    NoOpening {
        cycle: usize,
        t_s: f64,
        p_open_pa: f64,
        waited_s: f64,
    },
    #[error("invalid option `{name}` = {value}: {why}")]
    Option {
        name: &'static str,
        value: f64,
        why: &'static str,
    },
}

/// The configured integrator for a model run: `rtol`, and `atol_i = rtol * scale_i` with the
/// natural scales `[p_atm, rho_atm, rho_atm, rho_atm, L_max, 1 m/s, T_0atm]`.
pub fn model_solver(drill: &Drill, rtol: f64, max_step_s: f64) -> Result<Rk45, ModelError> {
    let p = &drill.params;
    let scales = [
        p.p_atm_pa,
        drill.rho_atm,
        drill.rho_atm,
        drill.rho_atm,
        drill.l_max_m,
        1.0,
        p.t_0atm_k,
    ];
    let atol: Vec<f64> = scales.iter().map(|s| rtol * s).collect();
    Rk45::builder()
        .rtol(rtol)
        .atol_vec(&atol)
        .max_step(max_step_s)
        .min_step(1e-15)
        .build()
        .map_err(|e| ModelError::Integrator {
            cycle: 0,
            phase: "setup",
            error: e,
        })
}

/// Options of a single-strike run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StrikeOptions {
    pub rtol: f64,
    /// Trace sample rate; `None` for no trace.
    pub sample_rate_hz: Option<f64>,
    /// Keep integrating after the strike until this time (for traces); default
    /// `max(t_close, t_h) + 10 ms`.
    pub t_end_s: Option<f64>,
    /// Give up looking for a strike this long after the valve closes.
    pub late_window_s: f64,
}

impl Default for StrikeOptions {
    fn default() -> Self {
        Self {
            rtol: DEFAULT_RTOL,
            sample_rate_hz: None,
            t_end_s: None,
            late_window_s: 0.1,
        }
    }
}

/// The result of a single strike.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StrikeResult {
    /// Strike time after opening; `None` when the hammer never reached the bit.
    pub t_h_s: Option<f64>,
    /// `E = M_h ydot^2/2` at the strike (0 without a strike).
    pub e_strike_j: f64,
    pub v_strike_m_s: f64,
    /// Peak hammer-chamber pressure (absolute) over the stroke, opening to strike (to the end
    /// of the search window without a strike).
    pub p_h_peak_pa: f64,
    pub t_pkh_s: f64,
    pub stats: Stats,
}

/// Tracks the hammer-chamber pressure peak over accepted steps (ends and three interior points).
#[derive(Debug, Clone, Copy)]
pub(crate) struct PeakTracker {
    pub p_pa: f64,
    pub t_s: f64,
}

impl PeakTracker {
    pub fn new() -> Self {
        Self {
            p_pa: f64::NEG_INFINITY,
            t_s: 0.0,
        }
    }
    pub fn step(&mut self, drill: &Drill, st: &crate::rk45::DenseStep<'_, 7>) {
        let r = drill.params.gas.r_j_kgk;
        for i in 1..=4 {
            let t = st.t_old + (st.t_new - st.t_old) * i as f64 / 4.0;
            let x = st.eval(t);
            let p_h = x[ix::RHO_0H] * r * x[ix::T_H];
            if p_h > self.p_pa {
                self.p_pa = p_h;
                self.t_s = t;
            }
        }
    }
}

/// Simulate one strike from the drill's parameters (`p_o`, `y0`, `t_close`, valve law).
pub fn simulate_strike(
    drill: &Drill,
    opts: &StrikeOptions,
    sink: &mut dyn FnMut(&Sample),
) -> Result<StrikeResult, ModelError> {
    let p = &drill.params;
    let opening = drill.nominal_opening(0.0);
    let x0 = drill.initial_state(p.p_o_pa, p.y0_m);
    let solver = model_solver(drill, opts.rtol, f64::INFINITY)?;
    let mut sampler = opts.sample_rate_hz.map(|r| Sampler::new(r, sink));
    if let Some(s) = sampler.as_mut() {
        s.start(
            drill,
            0.0,
            &x0,
            &Regime::at(drill, &x0, Some(opening), ExhaustMode::Dynamic),
        );
    }
    let mut peak = PeakTracker::new();
    let mut stats = Stats::default();
    let fail = |error| ModelError::Integrator {
        cycle: 0,
        phase: "strike",
        error,
    };
    let (mut t, mut x, mut h) = (0.0, x0, 0.0);
    let mut contact = Contact::at(x0[ix::Y], drill.l_max_m);
    let mut strike: Option<(f64, f64)> = None;

    // Opening to the strike; then (traces only) on to t_end. Segments split at t_close, the
    // valve law's discontinuity; a strike later than `late_window_s` after closing is not looked for.
    let search_end = opening.t_close_s + opts.late_window_s;
    let mut t_end = search_end;
    while t < t_end {
        let valve_open = t < opening.t_close_s;
        let seg = Segment {
            drill,
            solver: &solver,
            opening: valve_open.then_some(opening),
            exhaust: ExhaustMode::Dynamic,
            t_end: if valve_open {
                opening.t_close_s.min(t_end)
            } else {
                t_end
            },
            await_strike: strike.is_none(),
            open_at_pa: None,
        };
        let track_peak = strike.is_none();
        let r = seg
            .run(t, x, h, contact, &mut |st, regime| {
                if track_peak {
                    peak.step(drill, st);
                }
                if let Some(s) = sampler.as_mut() {
                    s.step(drill, st, regime);
                }
            })
            .map_err(fail)?;
        stats += r.stats;
        (t, x, h, contact) = (r.t, r.x, r.h, r.contact);
        if r.end == SegmentEnd::Strike {
            strike = Some((t, x[ix::YDOT]));
            // Without a trace the run ends at the strike: the reported p_h peak is the stroke's
            // (event B precedes the strike C in the paper's normal sequence).
            t_end = if sampler.is_some() {
                opts.t_end_s.unwrap_or(opening.t_close_s.max(t) + 0.01)
            } else {
                t
            };
        }
    }

    let (t_h, v) = match strike {
        Some((t, v)) => (Some(t), v),
        None => (None, 0.0),
    };
    Ok(StrikeResult {
        t_h_s: t_h,
        e_strike_j: 0.5 * p.m_h_kg * v * v,
        v_strike_m_s: v,
        p_h_peak_pa: peak.p_pa,
        t_pkh_s: peak.t_s,
        stats,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::params::{Preset, PA_PER_PSI};

    fn strike(p: crate::params::Params, rtol: f64) -> StrikeResult {
        let d = Drill::new(p).unwrap();
        simulate_strike(
            &d,
            &StrikeOptions {
                rtol,
                ..Default::default()
            },
            &mut |_| {},
        )
        .unwrap()
    }

    /// The strike at rtol 1e-8 agrees with rtol 1e-11 to 1e-6 relative in t_h and 1e-5 in E
    /// (E is quadratic in the velocity at an event located on the 4th-order dense output).
    #[test]
    fn tolerance_convergence() {
        let a = strike(Preset::Ideal.params(), DEFAULT_RTOL);
        let b = strike(Preset::Ideal.params(), 1e-11);
        let (ta, tb) = (a.t_h_s.unwrap(), b.t_h_s.unwrap());
        assert!(((ta - tb) / tb).abs() < 1e-6, "{ta} vs {tb}");
        assert!(((a.e_strike_j - b.e_strike_j) / b.e_strike_j).abs() < 1e-5);
    }

    /// Energy bookkeeping: E equals M v^2 / 2 at the event, and more opening pressure means a
    /// faster, harder strike.
    #[test]
    fn monotone_in_opening_pressure() {
        let mut lo = Preset::Ideal.params();
        lo.p_o_pa = 60.0 * PA_PER_PSI;
        let lo = strike(lo, DEFAULT_RTOL);
        let hi = strike(Preset::Ideal.params(), DEFAULT_RTOL);
        assert!(hi.e_strike_j > lo.e_strike_j && hi.t_h_s.unwrap() < lo.t_h_s.unwrap());
        assert!((hi.e_strike_j - 0.5 * 0.143 * hi.v_strike_m_s.powi(2)).abs() < 1e-12);
        assert!(hi.p_h_peak_pa > lo.p_h_peak_pa && hi.t_pkh_s < hi.t_h_s.unwrap());
    }

    /// The laminar-transition regularisation of the orifice law (the stiffness remedy of the
    /// pre-strike phase) leaves single strikes unchanged: against the published law
    /// (`orifice_r_lam = 1`) t_h and E agree to 1e-4 relative for every preset.
    #[test]
    fn laminar_transition_leaves_strikes_unchanged() {
        for preset in [
            Preset::Ideal,
            Preset::Mars,
            Preset::Calibrated(crate::params::LcCase::A1),
            Preset::Calibrated(crate::params::LcCase::C1),
        ] {
            let reg = strike(preset.params(), DEFAULT_RTOL);
            let mut exact = preset.params();
            exact.orifice_r_lam = 1.0;
            let exact = strike(exact, DEFAULT_RTOL);
            let rel = |a: f64, b: f64| ((a - b) / b).abs();
            assert!(
                rel(reg.t_h_s.unwrap(), exact.t_h_s.unwrap()) < 1e-4,
                "{preset:?}"
            );
            assert!(
                rel(reg.e_strike_j, exact.e_strike_j) < 1e-4,
                "{preset:?}: {} vs {}",
                reg.e_strike_j,
                exact.e_strike_j
            );
        }
    }

    /// A valve that barely opens gives no strike, reported as such.
    #[test]
    fn no_strike_is_reported() {
        let mut p = Preset::Ideal.params();
        p.p_o_pa = 0.5 * PA_PER_PSI;
        let r = strike(p, 1e-6);
        assert_eq!(r.t_h_s, None);
        assert_eq!(r.e_strike_j, 0.0);
    }
}
