//! Multi-strike cycles: the same equations through many cycles. Valve closed, the
//! vent recharges at `mdot_in`; the valve opens when `p_v` reaches `p_atm + p_open` (an event);
//! it closes `t_close` later; the hammer strikes (an event at `y = L_max`), rests on the bit,
//! the chamber leaks down and the spring pushes the hammer back, and the next cycle opens wherever
//! the hammer then is (so later strikes start from `y0 > 0`).
//!
//! Each cycle's inputs come from a hook ([`CycleInputs`]), so telemetry generators can scatter the
//! opening pressure and `t_close` or degrade the valve opening (abnormal strikes).
//!
//! The exhaust chamber is integrated dynamically from the opening until the later of valve
//! closing and strike + `settle_s` (or `late_window_s` after closing when there is no strike),
//! then quasi-steadily until the next opening ([`ExhaustPolicy::QuasiSteadyAtRest`], see
//! [`crate::drill`] for why). [`ExhaustPolicy::Dynamic`] keeps it dynamic throughout (slow;
//! for validating the remedy).

use crate::drill::{ix, Drill, ExhaustMode, Opening, Regime, State};
use crate::hammer::Contact;
use crate::rk45::Stats;
use crate::segment::{Segment, SegmentEnd};
use crate::strike::{model_solver, ModelError, PeakTracker, DEFAULT_RTOL};
use crate::trace::{Sample, Sampler};

/// Inputs of one cycle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CycleInputs {
    /// Gauge opening pressure of this cycle's valve opening.
    pub p_open_pa: f64,
    /// Valve close time after opening.
    pub t_close_s: f64,
    /// `t_open / t_close` (paper valve law).
    pub t_open_frac: f64,
    /// Open-area multiplier (1 = full bore).
    pub area_scale: f64,
    /// The generator's label: this cycle's valve was degraded on purpose.
    pub abnormal: bool,
}

impl CycleInputs {
    /// The drill's nominal inputs.
    pub fn nominal(drill: &Drill) -> Self {
        let p = &drill.params;
        Self {
            p_open_pa: p.p_o_pa,
            t_close_s: p.t_close_s,
            t_open_frac: p.t_open_frac,
            area_scale: 1.0,
            abnormal: false,
        }
    }
}

/// How the exhaust chamber is closed between strikes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ExhaustPolicy {
    /// Dynamic around each strike, quasi-steady at rest (the default).
    QuasiSteadyAtRest { settle_s: f64, late_window_s: f64 },
    /// Dynamic throughout (reference; the rest phase is very stiff).
    Dynamic,
}

impl Default for ExhaustPolicy {
    fn default() -> Self {
        ExhaustPolicy::QuasiSteadyAtRest {
            settle_s: 2e-3,
            late_window_s: 0.02,
        }
    }
}

/// Options of a cycle run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CycleConfig {
    pub n_cycles: usize,
    pub rtol: f64,
    pub exhaust: ExhaustPolicy,
    /// Trace sample rate; `None` for no trace.
    pub sample_rate_hz: Option<f64>,
    /// Longest closed phase before the run is declared stuck.
    pub max_closed_s: f64,
    /// Largest step while the valve is closed (keeps the slow phase responsive to the return
    /// stroke and the opening event).
    pub max_step_closed_s: f64,
}

impl Default for CycleConfig {
    fn default() -> Self {
        Self {
            n_cycles: 1,
            rtol: DEFAULT_RTOL,
            exhaust: ExhaustPolicy::default(),
            sample_rate_hz: None,
            max_closed_s: 60.0,
            max_step_closed_s: 2e-3,
        }
    }
}

/// The truth of one cycle's strike.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StrikeTruth {
    /// Cycle index from 0.
    pub strike: usize,
    /// Valve opening time on the run clock.
    pub t0_s: f64,
    /// Strike time after `t0`; `None` if the hammer never reached the bit this cycle.
    pub t_h_s: Option<f64>,
    pub e_strike_j: f64,
    pub v_strike_m_s: f64,
    /// Hammer position at `t0`.
    pub y0_m: f64,
    /// Travel to the strike `L_max - y0` (0 without a strike).
    pub l_int_m: f64,
    pub t_close_s: f64,
    /// Vent gauge pressure at `t0`.
    pub pv_t0_pa: f64,
    pub p_h_peak_pa: f64,
    /// Degraded on purpose by the input hook, or no strike.
    pub abnormal: bool,
}

/// A finished cycle run.
#[derive(Debug, Clone)]
pub struct CycleRun {
    pub strikes: Vec<StrikeTruth>,
    pub stats: Stats,
    /// End of the run: the opening time of the cycle after the last one.
    pub t_end_s: f64,
    pub final_state: State,
}

/// Run `cfg.n_cycles` cycles. `inputs(k)` gives cycle `k`'s inputs (asked once per cycle, in
/// order, including `k = n_cycles` for the opening that ends the run); `sink` receives the trace.
pub fn simulate_cycles(
    drill: &Drill,
    cfg: &CycleConfig,
    inputs: &mut dyn FnMut(usize) -> CycleInputs,
    sink: &mut dyn FnMut(&Sample),
) -> Result<CycleRun, ModelError> {
    let sampler = cfg.sample_rate_hz.map(|r| Sampler::new(r, sink));
    run_cycles(drill, cfg, inputs, sampler)
}

/// [`simulate_cycles`] with a trace of the state alone, `sink(t, x)` on the same grid: the same
/// run and the same states as [`simulate_cycles`]'s samples, without their diagnostics.
pub fn simulate_cycles_states(
    drill: &Drill,
    cfg: &CycleConfig,
    inputs: &mut dyn FnMut(usize) -> CycleInputs,
    sink: &mut dyn FnMut(f64, &State),
) -> Result<CycleRun, ModelError> {
    let sampler = cfg.sample_rate_hz.map(|r| Sampler::states(r, sink));
    run_cycles(drill, cfg, inputs, sampler)
}

fn run_cycles(
    drill: &Drill,
    cfg: &CycleConfig,
    inputs: &mut dyn FnMut(usize) -> CycleInputs,
    mut sampler: Option<Sampler<'_>>,
) -> Result<CycleRun, ModelError> {
    if let Some(r) = cfg.sample_rate_hz {
        if !(r.is_finite() && r > 0.0) {
            return Err(ModelError::Option {
                name: "sample_rate_hz",
                value: r,
                why: "must be finite and > 0",
            });
        }
    }
    let p = &drill.params;
    let open_solver = model_solver(drill, cfg.rtol, f64::INFINITY)?;
    let closed_solver = model_solver(drill, cfg.rtol, cfg.max_step_closed_s)?;
    let mut stats = Stats::default();
    let mut truths = Vec::with_capacity(cfg.n_cycles);
    let l_max = drill.l_max_m;

    let mut inp = inputs(0);
    let mut x = drill.initial_state(inp.p_open_pa, p.y0_m);
    let (mut t, mut h) = (0.0, 0.0);
    let mut contact = Contact::at(x[ix::Y], l_max);
    let mut mode = ExhaustMode::Dynamic;

    for k in 0..cfg.n_cycles {
        let t0 = t;
        let opening = Opening {
            t0_s: t0,
            t_close_s: inp.t_close_s,
            t_open_frac: inp.t_open_frac,
            area_scale: inp.area_scale,
        };
        if k == 0 {
            if let Some(s) = sampler.as_mut() {
                s.start(
                    drill,
                    t,
                    &x,
                    &Regime {
                        opening: Some(opening),
                        exhaust: mode,
                        contact,
                    },
                );
            }
        }
        let t_close_abs = t0 + inp.t_close_s;
        let (pv0, y0) = (x[ix::P_V] - p.p_atm_pa, x[ix::Y]);
        let next = inputs(k + 1);
        let mut dyn_end = match cfg.exhaust {
            ExhaustPolicy::Dynamic => f64::INFINITY,
            ExhaustPolicy::QuasiSteadyAtRest { late_window_s, .. } => t_close_abs + late_window_s,
        };
        let mut strike: Option<(f64, f64)> = None;
        let mut peak = PeakTracker::new();
        mode = ExhaustMode::Dynamic;

        loop {
            let valve_open = t < t_close_abs;
            let want = if t < dyn_end {
                ExhaustMode::Dynamic
            } else {
                ExhaustMode::QuasiSteady
            };
            if want != mode {
                if want == ExhaustMode::QuasiSteady {
                    x[ix::RHO_0E] = drill.quasi_steady_exhaust(&x, contact);
                }
                mode = want;
            }
            let seg_end = if valve_open {
                t_close_abs
            } else if t < dyn_end {
                dyn_end.min(t + cfg.max_closed_s)
            } else {
                t + cfg.max_closed_s
            };
            let open_ended = seg_end == t + cfg.max_closed_s;
            let phase = match (valve_open, mode) {
                (true, _) => "valve open",
                (false, ExhaustMode::Dynamic) => "after close",
                (false, ExhaustMode::QuasiSteady) => "closed, at rest",
            };
            let seg = Segment {
                drill,
                solver: if valve_open || mode == ExhaustMode::Dynamic {
                    &open_solver
                } else {
                    &closed_solver
                },
                opening: valve_open.then_some(opening),
                exhaust: mode,
                t_end: seg_end,
                await_strike: strike.is_none(),
                open_at_pa: (!valve_open).then_some(p.p_atm_pa + next.p_open_pa),
            };
            let track_peak = mode == ExhaustMode::Dynamic;
            let r = seg
                .run(t, x, h, contact, &mut |st, regime| {
                    if track_peak {
                        peak.step(drill, st);
                    }
                    if let Some(s) = sampler.as_mut() {
                        s.step(drill, st, regime);
                    }
                })
                .map_err(|error| ModelError::Integrator {
                    cycle: k,
                    phase,
                    error,
                })?;
            stats += r.stats;
            (t, x, h, contact) = (r.t, r.x, r.h, r.contact);
            match r.end {
                SegmentEnd::Strike => {
                    strike = Some((t - t0, x[ix::YDOT]));
                    if let ExhaustPolicy::QuasiSteadyAtRest { settle_s, .. } = cfg.exhaust {
                        dyn_end = t_close_abs.max(t + settle_s);
                    }
                }
                SegmentEnd::Opening => break,
                SegmentEnd::EndReached => {
                    if !valve_open && open_ended {
                        return Err(ModelError::NoOpening {
                            cycle: k + 1,
                            t_s: t - cfg.max_closed_s,
                            p_open_pa: p.p_atm_pa + next.p_open_pa,
                            waited_s: cfg.max_closed_s,
                        });
                    }
                }
            }
        }

        let (t_h, v) = match strike {
            Some((th, v)) => (Some(th), v),
            None => (None, 0.0),
        };
        truths.push(StrikeTruth {
            strike: k,
            t0_s: t0,
            t_h_s: t_h,
            e_strike_j: 0.5 * p.m_h_kg * v * v,
            v_strike_m_s: v,
            y0_m: y0,
            l_int_m: if t_h.is_some() { l_max - y0 } else { 0.0 },
            t_close_s: inp.t_close_s,
            pv_t0_pa: pv0,
            p_h_peak_pa: peak.p_pa,
            abnormal: inp.abnormal || t_h.is_none(),
        });
        inp = next;
    }
    Ok(CycleRun {
        strikes: truths,
        stats,
        t_end_s: t,
        final_state: x,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::params::{LcCase, Preset};
    use crate::strike::{simulate_strike, StrikeOptions};

    fn run(preset: Preset, n: usize, exhaust: ExhaustPolicy) -> CycleRun {
        let d = Drill::new(preset.params()).unwrap();
        let nominal = CycleInputs::nominal(&d);
        let cfg = CycleConfig {
            n_cycles: n,
            exhaust,
            ..Default::default()
        };
        simulate_cycles(&d, &cfg, &mut |_| nominal, &mut |_| {}).unwrap()
    }

    /// The quasi-steady rest phase starts after the strike, so the first strike of a run is the
    /// single strike bit for bit.
    #[test]
    fn first_cycle_is_the_single_strike() {
        for preset in [Preset::Ideal, Preset::Calibrated(LcCase::A1)] {
            let d = Drill::new(preset.params()).unwrap();
            let single = simulate_strike(&d, &StrikeOptions::default(), &mut |_| {}).unwrap();
            let r = run(preset, 1, ExhaustPolicy::default());
            assert_eq!(r.strikes[0].t_h_s, single.t_h_s);
            assert_eq!(r.strikes[0].e_strike_j, single.e_strike_j);
        }
    }

    /// The remedy against a fully dynamic exhaust over three cycles: strike energies and
    /// times agree within 0.1 %, opening times within 0.1 %.
    #[test]
    fn quasi_steady_rest_matches_dynamic_exhaust() {
        let qs = run(Preset::Ideal, 3, ExhaustPolicy::default());
        let dy = run(Preset::Ideal, 3, ExhaustPolicy::Dynamic);
        for (a, b) in qs.strikes.iter().zip(&dy.strikes) {
            let rel = |x: f64, y: f64| ((x - y) / y).abs();
            assert!(
                rel(a.e_strike_j, b.e_strike_j) < 1e-3,
                "E {} vs {}",
                a.e_strike_j,
                b.e_strike_j
            );
            assert!(rel(a.t_h_s.unwrap(), b.t_h_s.unwrap()) < 1e-3);
            if a.strike > 0 {
                assert!(rel(a.t0_s, b.t0_s) < 1e-3, "t0 {} vs {}", a.t0_s, b.t0_s);
            }
        }
        assert!(
            qs.stats.rhs_evals * 5 < dy.stats.rhs_evals,
            "the remedy should be much cheaper: {} vs {}",
            qs.stats.rhs_evals,
            dy.stats.rhs_evals
        );
    }

    #[test]
    fn cycles_repeat_and_hooks_apply() {
        let d = Drill::new(Preset::Ideal.params()).unwrap();
        let nominal = CycleInputs::nominal(&d);
        let cfg = CycleConfig {
            n_cycles: 6,
            ..Default::default()
        };
        let mut asked = vec![];
        let r = simulate_cycles(
            &d,
            &cfg,
            &mut |k| {
                asked.push(k);
                if k == 3 {
                    CycleInputs {
                        area_scale: 0.15,
                        abnormal: true,
                        ..nominal
                    }
                } else {
                    nominal
                }
            },
            &mut |_| {},
        )
        .unwrap();
        assert_eq!(asked, (0..=6).collect::<Vec<_>>());
        assert_eq!(r.strikes.len(), 6);
        let e: Vec<f64> = r.strikes.iter().map(|s| s.e_strike_j).collect();
        assert!(r.strikes[3].abnormal && !r.strikes[2].abnormal);
        assert!(e[3] < 0.7 * e[2], "a 15 % valve strikes softer: {e:?}");
        // Openings are separated by the recharge time and happen at the opening pressure.
        for w in r.strikes.windows(2) {
            assert!(w[1].t0_s - w[0].t0_s > 0.05);
            assert!(
                (w[1].pv_t0_pa - nominal.p_open_pa).abs() < 1.0,
                "pv(t0) {}",
                w[1].pv_t0_pa
            );
        }
    }

    /// The state trace is the samples' states, bit for bit, and the run the same.
    #[test]
    fn state_trace_is_the_samples_state() {
        let d = Drill::new(Preset::Calibrated(LcCase::A1).params()).unwrap();
        let nominal = CycleInputs::nominal(&d);
        let cfg = CycleConfig {
            n_cycles: 2,
            sample_rate_hz: Some(5000.0),
            ..Default::default()
        };
        let mut samples = vec![];
        let a = simulate_cycles(&d, &cfg, &mut |_| nominal, &mut |s| samples.push(*s)).unwrap();
        let mut states = vec![];
        let b = simulate_cycles_states(&d, &cfg, &mut |_| nominal, &mut |t, x| {
            states.push((t, d.p_h_pa(x), x[ix::Y], x[ix::P_V]))
        })
        .unwrap();
        assert_eq!(a.strikes, b.strikes);
        assert_eq!(samples.len(), states.len());
        for (s, x) in samples.iter().zip(&states) {
            assert_eq!((s.t_s, s.p_h_pa, s.y_m, s.p_v_pa), *x);
        }
    }

    #[test]
    fn sampled_trace_is_on_the_grid() {
        let d = Drill::new(Preset::Ideal.params()).unwrap();
        let nominal = CycleInputs::nominal(&d);
        let cfg = CycleConfig {
            n_cycles: 2,
            sample_rate_hz: Some(1000.0),
            ..Default::default()
        };
        let mut ts = vec![];
        let r = simulate_cycles(&d, &cfg, &mut |_| nominal, &mut |s| ts.push(s.t_s)).unwrap();
        assert_eq!(ts[0], 0.0);
        for (n, t) in ts.iter().enumerate() {
            assert_eq!(*t, n as f64 / 1000.0);
        }
        assert!((ts.last().unwrap() - r.t_end_s).abs() <= 1e-3);
        // Sampling does not change the run.
        let quiet = simulate_cycles(&d, &cfg, &mut |_| nominal, &mut |_| {}).unwrap();
        let cfg_none = CycleConfig {
            sample_rate_hz: None,
            ..cfg
        };
        let none = simulate_cycles(&d, &cfg_none, &mut |_| nominal, &mut |_| {}).unwrap();
        assert_eq!(quiet.strikes, r.strikes);
        assert_eq!(none.strikes, r.strikes);
    }
}
