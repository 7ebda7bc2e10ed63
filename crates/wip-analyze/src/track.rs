//! Hammer tracking: the hammer's motion reconstructed from the measured hammer pressure over the
//! strike and the time before it, with the stroke's two walls (our method, beside the paper's
//! per-strike shooting of [`crate::shoot`]).
//!
//! The paper's `alg:y0_iterative` starts every strike from rest at an unknown `y0` and finds
//! `y0` from the impact time `t_hp` read off the `p_h` trace. Both assumptions fail for a strike
//! that follows a partial (degraded) opening within a fraction of a second: the hammer has not
//! returned and may still be moving, and its short travel ends at or before the `p_h` peak, where
//! `eq:t_hfind` cannot see it (at 1 kHz the kink is a sample or two from the peak). Tracking needs
//! neither: it integrates `eq:HammerFBDImplemented` driven by the measured `p_h`, as the shooting
//! does, but continuously, through the return between strikes, with the walls at both ends of the
//! stroke:
//!
//! * free flight, `0 < y < L_max`: `M_h y'' = (p_h,gauge - p_e,gauge) A_h + F_sh - c_2 y' - k y`,
//!   by classical Runge–Kutta with steps of at most 1 ms, the input linear between samples. The
//!   exhaust chamber's back-pressure `p_e` is not measured; tracking takes it from the drill
//!   model ([`Exhaust::MODEL`]): the chamber under the hammer is compressed by the stroke and fed
//!   by the clearance leak (`eq:leakage`), and vents through its orifice, so on the model's cycles
//!   `p_e,gauge = alpha v|v| + beta p_h,gauge` to within 1 % of its work on the hammer. Left out
//!   (the shooting's `p_e = p_atm`), it makes the tracked energies 3 % high;
//! * at the top (`y = 0`) or the bit (`y = L_max`) the hammer rests while the net force presses
//!   it into the wall, and leaves it where that force changes sign (found exactly: it is linear
//!   between samples). Reaching the bit is an impact of energy `M_h v^2 / 2` (the paper's `E_p`)
//!   and ends the motion there: the model's walls (`F_BC`, `k_w` 1e6 N/m, `c_w` 1000 N s/m) are
//!   over-damped for the hammer's mass (damping ratio 1.3), so an impact does not rebound.
//!
//! A track starts at rest against the top wall a fixed look-back before the strike (1 s by
//! default, [`crate::config::Kinematics::Tracking`]). The hammer is damped (`c_2`, the walls), and
//! every impact sets its state to rest at the bit, so the start is forgotten well within that: on
//! the generated rock logs a look-back of 1 s and of 2 s give the same energies to the printed
//! digit. Because a strike's result depends only on the samples from its look-back to its window's
//! end, every execution path (whole log, pieces, live) computes it identically.

use crate::shoot::Hammer;

/// Where the hammer is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Wall {
    Top,
    Free,
    Bit,
}

/// The first impact at the bit at or after the strike's `t0`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Impact {
    /// After `t0`, s.
    pub t_s: f64,
    pub v_mps: f64,
    /// `M_h v^2 / 2`.
    pub e_j: f64,
    /// `∫ v^2 dt` from `t0` to the impact, m^2/s: the friction's work per unit of `c_2`, so
    /// `-dE/dc_2` to first order.
    pub v2_dt_m2_s: f64,
}

/// The tracked hammer at a strike.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Tracked {
    /// Position and speed at `t0`.
    pub y0_m: f64,
    pub v0_mps: f64,
    /// The highest position (smallest `y`) from `t0` to the impact: where the stroke that ends
    /// in the impact starts. `L_max - y_min` is its travel, `L_int`.
    pub y_min_m: f64,
    pub impact: Option<Impact>,
    /// How long the hammer had been still (no faster than [`STILL_MPS`]) at `t0`, s: a hammer
    /// still moving from the strike before starts from a state the tracking knows less well.
    pub still_s: f64,
}

/// A hammer slower than this, m/s, is still.
pub const STILL_MPS: f64 = 0.05;

/// One interval of the input: `p(tau) = p0 + slope tau` for `tau` in `[0, dt]`, gauge Pa.
#[derive(Clone, Copy)]
struct Input {
    p0_pa: f64,
    slope_pa_s: f64,
}

impl Input {
    fn at(&self, tau_s: f64) -> f64 {
        self.p0_pa + self.slope_pa_s * tau_s
    }
}

/// The exhaust chamber's gauge pressure on the hammer's underside, as the tracking takes it:
/// `alpha v|v| + beta p_h,gauge` (`v` towards the bit).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Exhaust {
    pub alpha_pa_s2_m2: f64,
    pub beta: f64,
}

impl Exhaust {
    /// The exhaust at atmosphere (the shooting's assumption).
    pub const NONE: Exhaust = Exhaust {
        alpha_pa_s2_m2: 0.0,
        beta: 0.0,
    };
    /// Least squares of the model's `p_e` over the downward strokes of its cycles (the paper's
    /// drill, calibrated 1a, `c_2` from 1 to 3 kg/s: `alpha` 67.2 to 68.5, `beta` 0.00585;
    /// the test `the_exhaust_law_is_the_models` refits it).
    pub const MODEL: Exhaust = Exhaust {
        alpha_pa_s2_m2: 67.6,
        beta: 0.00585,
    };
}

/// The hammer with the exhaust the tracking assumes.
#[derive(Clone, Copy)]
struct Dynamics<'a> {
    hammer: &'a Hammer,
    exhaust: Exhaust,
}

impl Dynamics<'_> {
    fn accel(&self, p_pa: f64, y_m: f64, v_mps: f64) -> f64 {
        let h = self.hammer;
        let p_e = self.exhaust.alpha_pa_s2_m2 * v_mps * v_mps.abs() + self.exhaust.beta * p_pa;
        ((p_pa - p_e) * h.a_h_m2 + h.f_sh_n - h.c2_kg_s * v_mps - h.k_n_m * y_m) / h.m_h_kg
    }

    /// Net force on a hammer at rest at `y_m` (positive towards the bit).
    fn rest_force(&self, p_pa: f64, y_m: f64) -> f64 {
        let h = self.hammer;
        (1.0 - self.exhaust.beta) * p_pa * h.a_h_m2 + h.f_sh_n - h.k_n_m * y_m
    }

    /// One classical Runge–Kutta step of free flight from `(y, v)` at `tau` over `h`.
    fn rk4(&self, u: Input, tau_s: f64, y: f64, v: f64, h: f64) -> (f64, f64) {
        let a = |t: f64, y: f64, v: f64| self.accel(u.at(t), y, v);
        let (k1y, k1v) = (v, a(tau_s, y, v));
        let (k2y, k2v) = (
            v + 0.5 * h * k1v,
            a(tau_s + 0.5 * h, y + 0.5 * h * k1y, v + 0.5 * h * k1v),
        );
        let (k3y, k3v) = (
            v + 0.5 * h * k2v,
            a(tau_s + 0.5 * h, y + 0.5 * h * k2y, v + 0.5 * h * k2v),
        );
        let (k4y, k4v) = (v + h * k3v, a(tau_s + h, y + h * k3y, v + h * k3v));
        (
            y + h / 6.0 * (k1y + 2.0 * k2y + 2.0 * k3y + k4y),
            v + h / 6.0 * (k1v + 2.0 * k2v + 2.0 * k3v + k4v),
        )
    }
}

/// The tracking state through one log window.
struct Tracker<'a> {
    dynamics: Dynamics<'a>,
    wall: Wall,
    y_m: f64,
    v_mps: f64,
    /// Steps per sample interval, so that a step is at most 1 ms (at most [`MAX_STEPS`]).
    steps: usize,
    /// The smallest position reached since it was last reset.
    y_min_m: f64,
    /// `∫ v^2 dt` of the free flight since it was last reset (trapezoidal over the steps).
    v2_dt: f64,
}

/// Most Runge–Kutta steps in one sample interval (100 covers the slowest rate the readers take,
/// 10 Hz).
const MAX_STEPS: f64 = 100.0;
/// Most regime changes (rest, flight) followed within one sample interval; a return from the bit
/// to the top takes about 85 ms, so at 10 Hz no more than a few happen.
const MAX_REGIMES: usize = 16;

/// What happened in an interval.
enum Event {
    None,
    /// The state overflowed; the hammer is back at rest at the top.
    Restart,
    /// Reached the bit `tau_s` into the interval at `v_mps`.
    Impact {
        tau_s: f64,
        v_mps: f64,
    },
}

impl<'a> Tracker<'a> {
    fn at_rest(dynamics: Dynamics<'a>, dt_s: f64, p0_pa: f64) -> Self {
        let free = dynamics.rest_force(p0_pa, 0.0) > 0.0;
        Self {
            dynamics,
            wall: if free { Wall::Free } else { Wall::Top },
            y_m: 0.0,
            v_mps: 0.0,
            steps: (dt_s / 1e-3).ceil().clamp(1.0, MAX_STEPS) as usize,
            y_min_m: 0.0,
            v2_dt: 0.0,
        }
    }

    /// Advance over one interval of length `dt_s`.
    fn advance(&mut self, u: Input, dt_s: f64) -> Event {
        let d = self.dynamics;
        let h = d.hammer;
        let mut tau = 0.0;
        let mut event = Event::None;
        // Each pass either ends the interval or changes the regime (a hammer that has just left
        // a wall flies before it can reach one again).
        for _ in 0..MAX_REGIMES {
            if tau >= dt_s {
                break;
            }
            match self.wall {
                Wall::Top | Wall::Bit => {
                    let y = if self.wall == Wall::Top {
                        0.0
                    } else {
                        h.l_max_m
                    };
                    let sign = if self.wall == Wall::Top { 1.0 } else { -1.0 };
                    // Leaves where the net force, linear in time, turns away from the wall.
                    let f_now = sign * d.rest_force(u.at(tau), y);
                    let f_end = sign * d.rest_force(u.at(dt_s), y);
                    if f_now > 0.0 {
                        self.wall = Wall::Free;
                    } else if f_end > 0.0 {
                        tau += (dt_s - tau) * (-f_now / (f_end - f_now));
                        self.wall = Wall::Free;
                    } else {
                        tau = dt_s;
                    }
                    self.y_m = y;
                    self.v_mps = 0.0;
                    self.y_min_m = self.y_min_m.min(y);
                }
                Wall::Free => {
                    let n = self.steps;
                    let step = dt_s / n as f64;
                    // Steps on the interval's fixed grid, the first shortened to start at `tau`.
                    let mut k = ((tau / step).floor() as usize).min(n - 1);
                    while tau < dt_s && self.wall == Wall::Free {
                        let end = ((k + 1) as f64 * step).min(dt_s);
                        let hs = end - tau;
                        if hs <= 0.0 {
                            k += 1;
                            continue;
                        }
                        let (y0, v0) = (self.y_m, self.v_mps);
                        let (y1, v1) = d.rk4(u, tau, y0, v0, hs);
                        if !(y1.is_finite() && v1.is_finite()) {
                            // An input too large for the arithmetic (finite in pascals, not
                            // in the state): the track starts again at rest at the top.
                            (self.wall, self.y_m, self.v_mps) = (Wall::Top, 0.0, 0.0);
                            return Event::Restart;
                        }
                        self.y_min_m = self.y_min_m.min(y1.max(0.0));
                        if y1 >= h.l_max_m || y1 <= 0.0 {
                            let bit = y1 >= h.l_max_m;
                            let target = if bit { h.l_max_m } else { 0.0 };
                            let crossed = |s: f64| {
                                let y = d.rk4(u, tau, y0, v0, s).0;
                                if bit {
                                    y >= target
                                } else {
                                    y <= target
                                }
                            };
                            let (mut lo, mut hi) = (0.0, hs);
                            for _ in 0..60 {
                                let mid = 0.5 * (lo + hi);
                                if crossed(mid) {
                                    hi = mid;
                                } else {
                                    lo = mid;
                                }
                            }
                            let v_hit = d.rk4(u, tau, y0, v0, hi).1;
                            self.v2_dt += 0.5 * (v0 * v0 + v_hit * v_hit) * hi;
                            tau += hi;
                            self.y_m = target;
                            self.v_mps = 0.0;
                            if bit {
                                self.wall = Wall::Bit;
                                if matches!(event, Event::None) && v_hit > 0.0 {
                                    event = Event::Impact {
                                        tau_s: tau,
                                        v_mps: v_hit,
                                    };
                                }
                            } else {
                                self.wall = Wall::Top;
                            }
                        } else {
                            self.v2_dt += 0.5 * (v0 * v0 + v1 * v1) * hs;
                            (self.y_m, self.v_mps) = (y1, v1);
                            tau = end;
                            k += 1;
                        }
                    }
                }
            }
        }
        event
    }
}

/// How long before `t0` an impact may be that still belongs to the strike, s: a slow or noisy
/// vent gauge can show a weak opening's drop late, after the hammer has already struck. An
/// impact that recent, with the hammer still on the bit at `t0`, is the strike's.
pub const EARLY_IMPACT_S: f64 = 0.02;

/// Track the hammer over `ph_pa` (gauge Pa, samples `dt_s` apart, all finite) from rest against
/// the top wall at sample 0: its state at sample `i0` (the strike's `t0`) and its first impact at
/// the bit at or after `i0` (or up to [`EARLY_IMPACT_S`] before it), up to the last sample, with
/// the exhaust's back-pressure `exhaust`.
pub fn track(hammer: &Hammer, exhaust: Exhaust, ph_pa: &[f64], dt_s: f64, i0: usize) -> Tracked {
    let mut out = Tracked {
        y0_m: 0.0,
        v0_mps: 0.0,
        y_min_m: 0.0,
        impact: None,
        still_s: 0.0,
    };
    let mut moved = 0usize;
    let Some(&p0) = ph_pa.first() else {
        return out;
    };
    let mut t = Tracker::at_rest(Dynamics { hammer, exhaust }, dt_s, p0);
    // The stroke in progress before `t0`: its highest point since the hammer was last still off
    // the bit, its friction integral from there, and an impact that ended it.
    let (mut stroke_y_min, mut stroke_v2_from) = (0.0f64, 0.0);
    let mut early: Option<(f64, Impact, f64)> = None;
    let early_n = (EARLY_IMPACT_S / dt_s).ceil() as usize;
    for (i, w) in ph_pa.windows(2).enumerate() {
        if i == i0 {
            out.still_s = (i0 - moved) as f64 * dt_s;
            (out.y0_m, out.v0_mps) = (t.y_m, t.v_mps);
            if let Some((t_s, imp, y_min)) =
                early.filter(|e| e.0 >= ((i0 - early_n.min(i0)) as f64 * dt_s))
            {
                out.impact = Some(Impact {
                    t_s: t_s - i0 as f64 * dt_s,
                    ..imp
                });
                out.y_min_m = y_min;
                return out;
            }
            t.y_min_m = t.y_m;
            t.v2_dt = 0.0;
        }
        let u = Input {
            p0_pa: w[0],
            slope_pa_s: (w[1] - w[0]) / dt_s,
        };
        let event = t.advance(u, dt_s);
        if i < i0 {
            if t.v_mps.abs() > STILL_MPS {
                moved = i + 1;
            }
            if let Event::Impact { tau_s, v_mps } = event {
                let imp = Impact {
                    t_s: 0.0,
                    v_mps,
                    e_j: 0.5 * hammer.m_h_kg * v_mps * v_mps,
                    v2_dt_m2_s: t.v2_dt - stroke_v2_from,
                };
                early = Some((i as f64 * dt_s + tau_s, imp, stroke_y_min));
            }
            if t.wall != Wall::Bit {
                early = None;
            }
            if t.v_mps.abs() <= STILL_MPS && t.wall != Wall::Bit {
                (stroke_y_min, stroke_v2_from) = (t.y_m, t.v2_dt);
            } else {
                stroke_y_min = stroke_y_min.min(t.y_m);
            }
        }
        match event {
            Event::Impact { tau_s, v_mps } if i >= i0 => {
                out.impact = Some(Impact {
                    t_s: (i - i0) as f64 * dt_s + tau_s,
                    v_mps,
                    e_j: 0.5 * hammer.m_h_kg * v_mps * v_mps,
                    v2_dt_m2_s: t.v2_dt,
                });
                out.y_min_m = t.y_min_m;
                return out;
            }
            // Before `t0`, an impact or a restart only sets the state; after it, a restart
            // makes `y0` unknown: the track from rest is what remains.
            Event::Restart if i >= i0 => t.y_min_m = 0.0,
            _ => {}
        }
    }
    if i0 + 1 >= ph_pa.len() {
        out.still_s = (ph_pa.len().saturating_sub(1).min(i0) - moved.min(i0)) as f64 * dt_s;
        (out.y0_m, out.v0_mps) = (t.y_m, t.v_mps);
    }
    out.y_min_m = t.y_min_m.min(out.y0_m);
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn hammer() -> Hammer {
        Hammer::paper(1.75).unwrap()
    }

    #[test]
    fn at_rest_without_pressure() {
        let h = hammer();
        let tr = track(&h, Exhaust::NONE, &vec![0.0; 2000], 1e-3, 1000);
        assert_eq!((tr.y0_m, tr.v0_mps, tr.impact), (0.0, 0.0, None));
    }

    /// A pressure too large for the arithmetic (finite in pascals) restarts the track at rest:
    /// a clean pulse after it still strikes as from rest.
    #[test]
    fn an_overflowing_input_restarts_the_track() {
        let h = hammer();
        let p = 40.0 * wip_model::PA_PER_PSI;
        let mut ph = vec![0.0; 400];
        ph[50] = 1.7e308;
        ph[300..350].fill(p);
        let tr = track(&h, Exhaust::NONE, &ph, 1e-3, 290);
        assert_eq!((tr.y0_m, tr.v0_mps), (0.0, 0.0));
        let clean = track(&h, Exhaust::NONE, &ph[200..], 1e-3, 90);
        assert_eq!(tr.impact, clean.impact);
        assert!(tr.impact.is_some());
        // A sample interval far beyond any reader's still returns (the steps are capped).
        let _ = track(&h, Exhaust::NONE, &[3e5; 10], 1e300, 0);
    }

    /// A constant pressure step: free flight from rest at the top, `y(t)` of the damped
    /// oscillator in closed form; the impact where it reaches `L_max`, at its speed there.
    #[test]
    fn constant_pressure_impact_matches_closed_form() {
        let h = hammer();
        let p = 40.0 * wip_model::PA_PER_PSI;
        let dt = 1e-3;
        let ph = vec![p; 200];
        let tr = track(&h, Exhaust::NONE, &ph, dt, 0);
        let imp = tr
            .impact
            .expect("a 40 psig step drives the hammer to the bit");
        // y'' + 2 z w y' + w^2 y = F/M from rest at 0: under-damped here.
        let w = (h.k_n_m / h.m_h_kg).sqrt();
        let z = h.c2_kg_s / (2.0 * (h.k_n_m * h.m_h_kg).sqrt());
        assert!(z < 1.0);
        let wd = w * (1.0 - z * z).sqrt();
        let ys = (p * h.a_h_m2 + h.f_sh_n) / h.k_n_m;
        let y = |t: f64| {
            ys * (1.0 - (-z * w * t).exp() * ((wd * t).cos() + z * w / wd * (wd * t).sin()))
        };
        let v = |t: f64| ys * (-z * w * t).exp() * (w * w / wd) * (wd * t).sin();
        let (mut lo, mut hi) = (0.0, 0.2);
        for _ in 0..100 {
            let m = 0.5 * (lo + hi);
            if y(m) >= h.l_max_m {
                hi = m
            } else {
                lo = m
            }
        }
        assert!((imp.t_s - hi).abs() < 1e-9, "{} vs {hi}", imp.t_s);
        assert!(
            (imp.v_mps - v(hi)).abs() < 1e-6 * v(hi),
            "{} vs {}",
            imp.v_mps,
            v(hi)
        );
        assert!((imp.e_j - 0.5 * h.m_h_kg * v(hi) * v(hi)).abs() < 1e-5);
    }

    /// Pressed to the bit, then released: the hammer returns to the top and rests there; a
    /// second pulse gives a second impact, reported from its own `t0`.
    #[test]
    fn state_at_t0_and_first_impact_after_it() {
        let h = hammer();
        let p = 40.0 * wip_model::PA_PER_PSI;
        let mut ph = vec![0.0; 3000];
        ph[100..300].fill(p);
        ph[2000..2200].fill(p);
        let tr = track(&h, Exhaust::NONE, &ph, 1e-3, 1990);
        assert_eq!((tr.y0_m, tr.v0_mps), (0.0, 0.0), "back at rest at the top");
        // The same pulse from the same rest: the same impact, to the last bit.
        let first = track(&h, Exhaust::NONE, &ph[90..], 1e-3, 0).impact.unwrap();
        let second = tr.impact.unwrap();
        assert_eq!(second.e_j, first.e_j);
        assert!(
            (second.t_s - first.t_s).abs() < 1e-12,
            "{second:?} {first:?}"
        );
        // Still at the bit when the strike starts: no impact.
        let pressed = track(&h, Exhaust::NONE, &ph, 1e-3, 250);
        assert!(pressed.impact.is_some_and(|i| i.t_s > 1.7), "{pressed:?}");
        assert_eq!(pressed.y0_m, h.l_max_m);
    }

    /// [`Exhaust::MODEL`] is the drill model's: refitted from the model's cycles (100 kHz, the
    /// downward strokes), `alpha` and `beta` within 2 % and the law's work on the hammer within
    /// 2 % of the model's `p_e`'s.
    #[test]
    fn the_exhaust_law_is_the_models() {
        use wip_model::{simulate_cycles, CycleConfig, CycleInputs, Drill, LcCase, Preset};
        let params = Preset::Calibrated(LcCase::A1).params();
        let p_atm = params.p_atm_pa;
        let drill = Drill::new(params).unwrap();
        let nominal = CycleInputs::nominal(&drill);
        let cfg = CycleConfig {
            n_cycles: 3,
            sample_rate_hz: Some(100_000.0),
            ..Default::default()
        };
        let mut rows = vec![];
        simulate_cycles(&drill, &cfg, &mut |_| nominal, &mut |s| {
            if s.ydot_m_s > 0.01 {
                rows.push((s.ydot_m_s, s.p_h_pa - p_atm, s.p_e_pa - p_atm));
            }
        })
        .unwrap();
        let (mut s11, mut s12, mut s22, mut b1, mut b2) = (0.0, 0.0, 0.0, 0.0, 0.0);
        for &(v, p, pe) in &rows {
            let x1 = v * v;
            s11 += x1 * x1;
            s12 += x1 * p;
            s22 += p * p;
            b1 += x1 * pe;
            b2 += p * pe;
        }
        let det = s11 * s22 - s12 * s12;
        let alpha = (b1 * s22 - b2 * s12) / det;
        let beta = (s11 * b2 - s12 * b1) / det;
        let m = Exhaust::MODEL;
        assert!(
            (alpha / m.alpha_pa_s2_m2 - 1.0).abs() < 0.02,
            "alpha {alpha}"
        );
        assert!((beta / m.beta - 1.0).abs() < 0.02, "beta {beta}");
        let work = |f: &dyn Fn(f64, f64, f64) -> f64| {
            rows.iter().map(|&(v, p, pe)| f(v, p, pe) * v).sum::<f64>()
        };
        let w_model = work(&|_, _, pe| pe);
        let w_law = work(&|v, p, _| m.alpha_pa_s2_m2 * v * v + m.beta * p);
        assert!((w_law / w_model - 1.0).abs() < 0.02, "{w_law} vs {w_model}");
    }
}
