//! Dormand–Prince 5(4) explicit Runge–Kutta integrator ("RK45").
//!
//! * Tableau: Dormand & Prince (1980), the coefficients of Hairer, Nørsett & Wanner,
//!   *Solving ODEs I*, table II.5.2; 5th-order solution propagated (local extrapolation), FSAL.
//! * Step control: PI controller of Hairer & Wanner (`DOPRI5`, II.4 eq. 4.13) with
//!   `beta = 0.04`, safety 0.9, step ratio clamped to `[0.2, 10]`, no growth right after a rejection.
//! * Error norm: RMS over components of `err_i / (atol_i + rtol * max(|y_old_i|, |y_new_i|))`.
//! * Dense output: Shampine's free 4th-order interpolant (the coefficients SciPy's `RK45` uses).
//! * Events: a sign change of `g(t, y)` over an accepted step is located on the dense output by
//!   Brent's method to `event_tol` (default 1e-12 s); every event is terminal (the caller restarts,
//!   which is also the right thing to do at the discontinuities our events mark).
//! * A stage with a non-finite component rejects the step and quarters `h`.
//!
//! ```
//! use nalgebra::SVector;
//! use wip_model::rk45::{Rk45, StopReason};
//! // y' = -y, y(0) = 1 -> y(1) = e^-1
//! let solver = Rk45::builder().rtol(1e-10).atol(1e-12).build().unwrap();
//! let sol = solver
//!     .solve(|_t, y: &SVector<f64, 1>| -y, 0.0, SVector::from([1.0]), 1.0, &[], &mut |_| {})
//!     .unwrap();
//! assert!(matches!(sol.stop, StopReason::EndReached));
//! assert!((sol.y[0] - (-1.0f64).exp()).abs() < 1e-9);
//! ```

use nalgebra::SVector;
use thiserror::Error;

use crate::roots::brent;

// Dormand–Prince 5(4) tableau (Hairer–Nørsett–Wanner table II.5.2).
const C2: f64 = 1.0 / 5.0;
const C3: f64 = 3.0 / 10.0;
const C4: f64 = 4.0 / 5.0;
const C5: f64 = 8.0 / 9.0;
const A21: f64 = 1.0 / 5.0;
const A31: f64 = 3.0 / 40.0;
const A32: f64 = 9.0 / 40.0;
const A41: f64 = 44.0 / 45.0;
const A42: f64 = -56.0 / 15.0;
const A43: f64 = 32.0 / 9.0;
const A51: f64 = 19372.0 / 6561.0;
const A52: f64 = -25360.0 / 2187.0;
const A53: f64 = 64448.0 / 6561.0;
const A54: f64 = -212.0 / 729.0;
const A61: f64 = 9017.0 / 3168.0;
const A62: f64 = -355.0 / 33.0;
const A63: f64 = 46732.0 / 5247.0;
const A64: f64 = 49.0 / 176.0;
const A65: f64 = -5103.0 / 18656.0;
// 5th-order weights (also row 7 of A: FSAL).
const B1: f64 = 35.0 / 384.0;
const B3: f64 = 500.0 / 1113.0;
const B4: f64 = 125.0 / 192.0;
const B5: f64 = -2187.0 / 6784.0;
const B6: f64 = 11.0 / 84.0;
// Error weights: b (5th) - b* (4th), seven stages.
const E1: f64 = 71.0 / 57600.0;
const E3: f64 = -71.0 / 16695.0;
const E4: f64 = 71.0 / 1920.0;
const E5: f64 = -17253.0 / 339200.0;
const E6: f64 = 22.0 / 525.0;
const E7: f64 = -1.0 / 40.0;

/// Shampine's dense-output matrix: row = stage (1..7), column = power of theta (1..4).
/// Source: SciPy `scipy/integrate/_ivp/rk.py`, class `RK45`, attribute `P`.
const P: [[f64; 4]; 7] = [
    [
        1.0,
        -8048581381.0 / 2820520608.0,
        8663915743.0 / 2820520608.0,
        -12715105075.0 / 11282082432.0,
    ],
    [0.0, 0.0, 0.0, 0.0],
    [
        0.0,
        131558114200.0 / 32700410799.0,
        -68118460800.0 / 10900136933.0,
        87487479700.0 / 32700410799.0,
    ],
    [
        0.0,
        -1754552775.0 / 470086768.0,
        14199869525.0 / 1410260304.0,
        -10690763975.0 / 1880347072.0,
    ],
    [
        0.0,
        127303824393.0 / 49829197408.0,
        -318862633887.0 / 49829197408.0,
        701980252875.0 / 199316789632.0,
    ],
    [
        0.0,
        -282668133.0 / 205662961.0,
        2019193451.0 / 616988883.0,
        -1453857185.0 / 822651844.0,
    ],
    [
        0.0,
        40617522.0 / 29380423.0,
        -110615467.0 / 29380423.0,
        69997945.0 / 29380423.0,
    ],
];

const SAFETY: f64 = 0.9;
const FAC_MIN: f64 = 0.2;
const FAC_MAX: f64 = 10.0;
const BETA: f64 = 0.04;
const EXPO1: f64 = 0.2 - BETA * 0.75;

/// Integrator failures. Every variant carries the time where it happened.
#[derive(Debug, Error, Clone, PartialEq)]
#[non_exhaustive]
pub enum IntegratorError {
    #[error(
        "invalid tolerance: rtol {rtol}, atol {atol} (both must be finite, rtol > 0, atol >= 0)"
    )]
    InvalidTolerance { rtol: f64, atol: f64 },
    #[error("atol has {got} components, the state has {expected}")]
    AtolLength { got: usize, expected: usize },
    #[error("invalid interval: t0 = {t0}, t_end = {t_end} (need finite t_end >= t0)")]
    InvalidInterval { t0: f64, t_end: f64 },
    #[error("initial state is not finite at t = {t}")]
    NonFiniteInitialState { t: f64 },
    #[error("step size underflow at t = {t} s (h = {h:e} s)")]
    StepSizeUnderflow { t: f64, h: f64 },
    #[error("right-hand side is not finite at t = {t} s even for tiny steps")]
    NonFiniteRhs { t: f64 },
    #[error("more than {max_steps} steps before t_end (stopped at t = {t} s)")]
    TooManySteps { t: f64, max_steps: usize },
}

/// Why [`Rk45::solve`] returned.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum StopReason {
    /// `t_end` was reached.
    EndReached,
    /// Event `index` (position in the `events` slice) fired at the returned `t`.
    Event { index: usize },
}

/// Which sign changes of an event function count.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Direction {
    Rising,
    Falling,
    Either,
}

/// A terminal event: integration stops at the first root of `g` crossed in `direction`.
/// A root exactly at the initial time does not fire (so a solve can restart at an event).
pub struct Event<'a, const N: usize> {
    pub g: &'a dyn Fn(f64, &SVector<f64, N>) -> f64,
    pub direction: Direction,
}

impl<'a, const N: usize> Event<'a, N> {
    pub fn new(g: &'a dyn Fn(f64, &SVector<f64, N>) -> f64, direction: Direction) -> Self {
        Self { g, direction }
    }
}

/// Work counters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Stats {
    pub rhs_evals: usize,
    pub accepted: usize,
    pub rejected: usize,
    /// Smallest accepted step that was not shortened to land on `t_end` or an event.
    pub min_step: f64,
}

impl Default for Stats {
    fn default() -> Self {
        Self {
            rhs_evals: 0,
            accepted: 0,
            rejected: 0,
            min_step: f64::INFINITY,
        }
    }
}

impl std::ops::AddAssign for Stats {
    fn add_assign(&mut self, o: Self) {
        self.rhs_evals += o.rhs_evals;
        self.accepted += o.accepted;
        self.rejected += o.rejected;
        self.min_step = self.min_step.min(o.min_step);
    }
}

/// One accepted step with its dense-output polynomial, handed to the observer.
pub struct DenseStep<'a, const N: usize> {
    pub t_old: f64,
    pub t_new: f64,
    pub y_old: &'a SVector<f64, N>,
    pub y_new: &'a SVector<f64, N>,
    q: &'a [SVector<f64, N>; 4],
}

impl<const N: usize> DenseStep<'_, N> {
    /// State at `t` in `[t_old, t_new]` from the 4th-order interpolant (exact at both ends).
    pub fn eval(&self, t: f64) -> SVector<f64, N> {
        dense_eval(self.t_old, self.t_new, self.y_old, self.q, t)
    }
}

fn dense_eval<const N: usize>(
    t_old: f64,
    t_new: f64,
    y_old: &SVector<f64, N>,
    q: &[SVector<f64, N>; 4],
    t: f64,
) -> SVector<f64, N> {
    let h = t_new - t_old;
    if h == 0.0 {
        return *y_old;
    }
    let x = (t - t_old) / h;
    // Horner in theta: y_old + h * x * (q0 + x (q1 + x (q2 + x q3)))
    let mut acc = q[3];
    acc = q[2] + acc * x;
    acc = q[1] + acc * x;
    acc = q[0] + acc * x;
    y_old + acc * (h * x)
}

/// The result of a solve.
#[derive(Debug, Clone)]
pub struct Solution<const N: usize> {
    /// Final time (`t_end` or the event time).
    pub t: f64,
    /// State at `t`.
    pub y: SVector<f64, N>,
    pub stop: StopReason,
    pub stats: Stats,
    /// Size of the last accepted step: a good first step for a restart.
    pub last_h: f64,
}

/// Builder for [`Rk45`]. Defaults: `rtol 1e-6`, `atol 1e-9` (every component),
/// `max_step = inf`, `first_step = auto` (Hairer's estimate), `min_step = 1e-14 s` (relative to
/// `|t|` as well), `max_steps = 10_000_000`, `event_tol = 1e-12` (in the time unit).
#[derive(Debug, Clone)]
pub struct Rk45Builder {
    rtol: f64,
    atol: Vec<f64>,
    max_step: f64,
    first_step: Option<f64>,
    min_step: f64,
    max_steps: usize,
    event_tol: f64,
}

impl Default for Rk45Builder {
    fn default() -> Self {
        Self {
            rtol: 1e-6,
            atol: vec![1e-9],
            max_step: f64::INFINITY,
            first_step: None,
            min_step: 1e-14,
            max_steps: 10_000_000,
            event_tol: 1e-12,
        }
    }
}

impl Rk45Builder {
    pub fn rtol(mut self, rtol: f64) -> Self {
        self.rtol = rtol;
        self
    }
    /// One absolute tolerance for every component.
    pub fn atol(mut self, atol: f64) -> Self {
        self.atol = vec![atol];
        self
    }
    /// One absolute tolerance per component (length must equal the state size).
    pub fn atol_vec(mut self, atol: &[f64]) -> Self {
        self.atol = atol.to_vec();
        self
    }
    pub fn max_step(mut self, h: f64) -> Self {
        self.max_step = h;
        self
    }
    pub fn first_step(mut self, h: f64) -> Self {
        self.first_step = Some(h);
        self
    }
    pub fn min_step(mut self, h: f64) -> Self {
        self.min_step = h;
        self
    }
    pub fn max_steps(mut self, n: usize) -> Self {
        self.max_steps = n;
        self
    }
    pub fn event_tol(mut self, tol: f64) -> Self {
        self.event_tol = tol;
        self
    }
    pub fn build(self) -> Result<Rk45, IntegratorError> {
        let bad_atol = self.atol.iter().any(|a| !a.is_finite() || *a < 0.0) || self.atol.is_empty();
        if !self.rtol.is_finite() || self.rtol <= 0.0 || bad_atol {
            return Err(IntegratorError::InvalidTolerance {
                rtol: self.rtol,
                atol: self.atol.first().copied().unwrap_or(f64::NAN),
            });
        }
        Ok(Rk45 { cfg: self })
    }
}

/// The configured integrator; cheap to clone and reusable across solves.
#[derive(Debug, Clone)]
pub struct Rk45 {
    cfg: Rk45Builder,
}

impl Rk45 {
    pub fn builder() -> Rk45Builder {
        Rk45Builder::default()
    }

    /// A copy with a different first step (used to restart after an event without re-estimating).
    pub fn with_first_step(&self, h: f64) -> Self {
        let mut cfg = self.cfg.clone();
        cfg.first_step = if h.is_finite() && h > 0.0 {
            Some(h)
        } else {
            None
        };
        Self { cfg }
    }

    pub fn max_step(&self) -> f64 {
        self.cfg.max_step
    }

    /// Integrate `y' = rhs(t, y)` from `(t0, y0)` to `t_end` or the first event.
    /// `observer` sees every accepted step (for sampling on the dense output).
    pub fn solve<const N: usize, F>(
        &self,
        mut rhs: F,
        t0: f64,
        y0: SVector<f64, N>,
        t_end: f64,
        events: &[Event<'_, N>],
        observer: &mut dyn FnMut(&DenseStep<'_, N>),
    ) -> Result<Solution<N>, IntegratorError>
    where
        F: FnMut(f64, &SVector<f64, N>) -> SVector<f64, N>,
    {
        let cfg = &self.cfg;
        if !t0.is_finite() || !t_end.is_finite() || t_end < t0 {
            return Err(IntegratorError::InvalidInterval { t0, t_end });
        }
        let atol: SVector<f64, N> = match cfg.atol.len() {
            1 => SVector::from_element(cfg.atol[0]),
            n if n == N => SVector::from_iterator(cfg.atol.iter().copied()),
            n => {
                return Err(IntegratorError::AtolLength {
                    got: n,
                    expected: N,
                })
            }
        };
        if y0.iter().any(|v| !v.is_finite()) {
            return Err(IntegratorError::NonFiniteInitialState { t: t0 });
        }
        let mut stats = Stats::default();
        let mut t = t0;
        let mut y = y0;
        if t_end == t0 {
            return Ok(Solution {
                t,
                y,
                stop: StopReason::EndReached,
                stats,
                last_h: 0.0,
            });
        }
        let mut k1 = rhs(t, &y);
        stats.rhs_evals += 1;
        if k1.iter().any(|v| !v.is_finite()) {
            return Err(IntegratorError::NonFiniteRhs { t });
        }
        let rtol = cfg.rtol;
        let scale_of = |a: &SVector<f64, N>, b: &SVector<f64, N>| -> SVector<f64, N> {
            SVector::from_fn(|i, _| atol[i] + rtol * a[i].abs().max(b[i].abs()))
        };
        let span = t_end - t0;
        let mut h = match cfg.first_step {
            Some(h) => h,
            None => {
                let h = initial_step(&mut rhs, t, &y, &k1, &scale_of(&y, &y), &mut stats);
                h.min(span)
            }
        }
        .min(cfg.max_step)
        .min(span);
        let mut g_old: Vec<f64> = events.iter().map(|e| (e.g)(t, &y)).collect();
        let mut err_old: f64 = 1e-4;
        let mut rejected_last = false;
        let mut last_h;

        loop {
            if stats.accepted + stats.rejected >= cfg.max_steps {
                return Err(IntegratorError::TooManySteps {
                    t,
                    max_steps: cfg.max_steps,
                });
            }
            let h_min = cfg.min_step.max(16.0 * f64::EPSILON * t.abs());
            if h < h_min {
                return Err(IntegratorError::StepSizeUnderflow { t, h });
            }
            // Land exactly on t_end; avoid a sliver of a last step.
            let remaining = t_end - t;
            let last = h >= remaining || remaining - h < h_min;
            let h_try = if last { remaining } else { h };

            let k2 = rhs(t + C2 * h_try, &(y + k1 * (h_try * A21)));
            let k3 = rhs(t + C3 * h_try, &(y + (k1 * A31 + k2 * A32) * h_try));
            let k4 = rhs(
                t + C4 * h_try,
                &(y + (k1 * A41 + k2 * A42 + k3 * A43) * h_try),
            );
            let k5 = rhs(
                t + C5 * h_try,
                &(y + (k1 * A51 + k2 * A52 + k3 * A53 + k4 * A54) * h_try),
            );
            let k6 = rhs(
                t + h_try,
                &(y + (k1 * A61 + k2 * A62 + k3 * A63 + k4 * A64 + k5 * A65) * h_try),
            );
            let y_new = y + (k1 * B1 + k3 * B3 + k4 * B4 + k5 * B5 + k6 * B6) * h_try;
            let t_new = if last { t_end } else { t + h_try };
            let k7 = rhs(t_new, &y_new);
            stats.rhs_evals += 6;

            let finite = [&k2, &k3, &k4, &k5, &k6, &k7, &y_new]
                .iter()
                .all(|v| v.iter().all(|c| c.is_finite()));
            if !finite {
                stats.rejected += 1;
                rejected_last = true;
                h = h_try * 0.25;
                if h < h_min {
                    return Err(IntegratorError::NonFiniteRhs { t });
                }
                continue;
            }

            let err_vec = (k1 * E1 + k3 * E3 + k4 * E4 + k5 * E5 + k6 * E6 + k7 * E7) * h_try;
            let sc = scale_of(&y, &y_new);
            let err = (err_vec.component_div(&sc).norm_squared() / N as f64).sqrt();

            if err <= 1.0 {
                // Accept.
                stats.accepted += 1;
                if !last {
                    stats.min_step = stats.min_step.min(h_try);
                }
                let ks = [k1, k2, k3, k4, k5, k6, k7];
                let q: [SVector<f64, N>; 4] = std::array::from_fn(|j| {
                    let mut acc = SVector::<f64, N>::zeros();
                    for (s, k) in ks.iter().enumerate() {
                        if P[s][j] != 0.0 {
                            acc += k * P[s][j];
                        }
                    }
                    acc
                });

                // Events: earliest sign change in the wanted direction.
                let mut fired: Option<(usize, f64)> = None;
                for (i, ev) in events.iter().enumerate() {
                    let g_new = (ev.g)(t_new, &y_new);
                    let mut g0 = g_old[i];
                    let mut t_lo = t;
                    if g0 == 0.0 {
                        // A root at the start of the step (a restart at an event): judge the
                        // crossing from just after it so that leaving and re-crossing in one
                        // step is still seen, and never report the start itself.
                        t_lo = t + 1e-6 * h_try;
                        g0 = (ev.g)(t_lo, &dense_eval(t, t_new, &y, &q, t_lo));
                    }
                    let crosses = match ev.direction {
                        Direction::Rising => g0 < 0.0 && g_new >= 0.0,
                        Direction::Falling => g0 > 0.0 && g_new <= 0.0,
                        Direction::Either => {
                            (g0 < 0.0 && g_new >= 0.0) || (g0 > 0.0 && g_new <= 0.0)
                        }
                    };
                    if crosses {
                        let gfun = |tt: f64| (ev.g)(tt, &dense_eval(t, t_new, &y, &q, tt));
                        let root = brent(gfun, t_lo, t_new, cfg.event_tol, 200).unwrap_or(t_new);
                        // A root within a few tolerances of the solve's start is the event this
                        // solve restarted from, located a hair early: never fire it twice.
                        let echo =
                            root - t0 <= 4.0 * cfg.event_tol.max(4.0 * f64::EPSILON * t0.abs());
                        if !echo && fired.is_none_or(|(_, tr)| root < tr) {
                            fired = Some((i, root));
                        }
                    }
                    g_old[i] = g_new;
                }

                if let Some((index, t_ev)) = fired {
                    let y_ev = dense_eval(t, t_new, &y, &q, t_ev);
                    let step = DenseStep {
                        t_old: t,
                        t_new: t_ev,
                        y_old: &y,
                        y_new: &y_ev,
                        q: &q,
                    };
                    // The observer sees the truncated step; eval() stays valid on [t, t_ev].
                    observer(&step);
                    return Ok(Solution {
                        t: t_ev,
                        y: y_ev,
                        stop: StopReason::Event { index },
                        stats,
                        last_h: h_try,
                    });
                }

                observer(&DenseStep {
                    t_old: t,
                    t_new,
                    y_old: &y,
                    y_new: &y_new,
                    q: &q,
                });
                last_h = h_try;
                t = t_new;
                y = y_new;
                k1 = k7;
                if last {
                    return Ok(Solution {
                        t,
                        y,
                        stop: StopReason::EndReached,
                        stats,
                        last_h,
                    });
                }
                let mut fac = err.max(1e-10).powf(EXPO1) / err_old.powf(BETA);
                fac = (fac / SAFETY).clamp(1.0 / FAC_MAX, 1.0 / FAC_MIN);
                let mut h_next = h_try / fac;
                if rejected_last {
                    h_next = h_next.min(h_try);
                }
                err_old = err.max(1e-4);
                rejected_last = false;
                h = h_next.min(cfg.max_step);
            } else {
                stats.rejected += 1;
                rejected_last = true;
                let fac = (err.powf(EXPO1) / SAFETY).min(1.0 / FAC_MIN);
                h = h_try / fac;
            }
        }
    }
}

/// Hairer–Nørsett–Wanner's starting step (II.4, "Starting step size").
fn initial_step<const N: usize, F>(
    rhs: &mut F,
    t: f64,
    y: &SVector<f64, N>,
    f0: &SVector<f64, N>,
    scale: &SVector<f64, N>,
    stats: &mut Stats,
) -> f64
where
    F: FnMut(f64, &SVector<f64, N>) -> SVector<f64, N>,
{
    let n = N as f64;
    let d0 = (y.component_div(scale).norm_squared() / n).sqrt();
    let d1 = (f0.component_div(scale).norm_squared() / n).sqrt();
    let h0 = if d0 < 1e-5 || d1 < 1e-5 {
        1e-6
    } else {
        0.01 * d0 / d1
    };
    let y1 = y + f0 * h0;
    let f1 = rhs(t + h0, &y1);
    stats.rhs_evals += 1;
    if f1.iter().any(|v| !v.is_finite()) {
        return h0 * 1e-3;
    }
    let d2 = ((f1 - f0).component_div(scale).norm_squared() / n).sqrt() / h0;
    let h1 = if d1 <= 1e-15 && d2 <= 1e-15 {
        (h0 * 1e-3).max(1e-6)
    } else {
        (0.01 / d1.max(d2)).powf(1.0 / 5.0)
    };
    (100.0 * h0).min(h1)
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{SVector, Vector2};

    fn solver(rtol: f64, atol: f64) -> Rk45 {
        Rk45::builder().rtol(rtol).atol(atol).build().unwrap()
    }

    /// Harmonic oscillator x'' = -w^2 x over ten periods: error stays within 100*rtol of the
    /// analytic solution (global error grows roughly linearly with the number of periods).
    #[test]
    fn harmonic_oscillator_ten_periods() {
        let w = 2.0 * std::f64::consts::PI;
        let s = solver(1e-10, 1e-12);
        let sol = s
            .solve(
                |_t, y: &Vector2<f64>| Vector2::new(y[1], -w * w * y[0]),
                0.0,
                Vector2::new(1.0, 0.0),
                10.0,
                &[],
                &mut |_| {},
            )
            .unwrap();
        assert!((sol.y[0] - 1.0).abs() < 1e-8, "x(10) = {}", sol.y[0]);
        assert!(sol.y[1].abs() < 1e-7 * w, "v(10) = {}", sol.y[1]);
    }

    /// Exponential decay, and the dense output between steps agrees with exp(-t) to 1e-7
    /// (4th-order interpolant at rtol 1e-8).
    #[test]
    fn decay_and_dense_output() {
        let s = solver(1e-8, 1e-12);
        let mut worst: f64 = 0.0;
        let sol = s
            .solve(
                |_t, y: &SVector<f64, 1>| -y,
                0.0,
                SVector::from([1.0]),
                5.0,
                &[],
                &mut |st: &DenseStep<1>| {
                    for i in 1..10 {
                        let tt = st.t_old + (st.t_new - st.t_old) * i as f64 / 10.0;
                        worst = worst.max((st.eval(tt)[0] - (-tt).exp()).abs());
                    }
                },
            )
            .unwrap();
        assert!((sol.y[0] - (-5.0f64).exp()).abs() < 1e-9);
        assert!(worst < 1e-7, "dense error {worst}");
        assert!(sol.stats.accepted > 5 && sol.stats.rejected < sol.stats.accepted);
    }

    /// Ball dropped from 10 m under g = 9.81: hits the floor at sqrt(2*10/9.81) s; the event is
    /// located to 1e-10 s (the dense output is 4th order; the event tolerance is 1e-12).
    #[test]
    fn bouncing_ball_event() {
        let g = 9.81;
        let s = solver(1e-10, 1e-12);
        let floor = |_t: f64, y: &Vector2<f64>| y[0];
        let ev = [Event::new(&floor, Direction::Falling)];
        let sol = s
            .solve(
                |_t, y: &Vector2<f64>| Vector2::new(y[1], -g),
                0.0,
                Vector2::new(10.0, 0.0),
                5.0,
                &ev,
                &mut |_| {},
            )
            .unwrap();
        let t_hit = (2.0 * 10.0 / g).sqrt();
        assert_eq!(sol.stop, StopReason::Event { index: 0 });
        assert!((sol.t - t_hit).abs() < 1e-10, "t = {}, want {t_hit}", sol.t);
        assert!((sol.y[1] + g * t_hit).abs() < 1e-8);
        // Restart from the event with the velocity reversed: the root at t0 must not re-fire.
        let y1 = Vector2::new(0.0, -sol.y[1]);
        let sol2 = s
            .with_first_step(sol.last_h)
            .solve(
                |_t, y: &Vector2<f64>| Vector2::new(y[1], -g),
                sol.t,
                y1,
                10.0,
                &ev,
                &mut |_| {},
            )
            .unwrap();
        assert!(
            (sol2.t - 3.0 * t_hit).abs() < 1e-9,
            "second bounce at {}",
            sol2.t
        );
    }

    #[test]
    fn max_step_is_respected() {
        let s = Rk45::builder().max_step(0.01).build().unwrap();
        let mut worst: f64 = 0.0;
        s.solve(
            |_t, _y: &SVector<f64, 1>| SVector::from([1.0]),
            0.0,
            SVector::from([0.0]),
            1.0,
            &[],
            &mut |st| worst = worst.max(st.t_new - st.t_old),
        )
        .unwrap();
        assert!(worst <= 0.01 + 1e-15);
    }

    #[test]
    fn non_finite_rhs_is_an_error_not_a_hang() {
        let s = solver(1e-6, 1e-9);
        // Blows up (1/(1-t)) before t_end = 2: non-finite or underflow, never Ok.
        let r = s.solve(
            |t, _y: &SVector<f64, 1>| SVector::from([1.0 / (1.0 - t)]),
            0.0,
            SVector::from([0.0]),
            2.0,
            &[],
            &mut |_| {},
        );
        assert!(r.is_err(), "{r:?}");
        // y' = sqrt(-1) is NaN at once.
        let r = s.solve(
            |_t, _y: &SVector<f64, 1>| SVector::from([(-1.0f64).sqrt()]),
            0.0,
            SVector::from([0.0]),
            1.0,
            &[],
            &mut |_| {},
        );
        assert_eq!(r.unwrap_err(), IntegratorError::NonFiniteRhs { t: 0.0 });
    }

    #[test]
    fn bad_configuration_is_rejected() {
        assert!(Rk45::builder().rtol(0.0).build().is_err());
        assert!(Rk45::builder().atol(f64::NAN).build().is_err());
        let s = Rk45::builder()
            .atol_vec(&[1e-9, 1e-9, 1e-9])
            .build()
            .unwrap();
        let r = s.solve(
            |_t, y: &Vector2<f64>| *y,
            0.0,
            Vector2::zeros(),
            1.0,
            &[],
            &mut |_| {},
        );
        assert_eq!(
            r.unwrap_err(),
            IntegratorError::AtolLength {
                got: 3,
                expected: 2
            }
        );
        let r = s.solve(
            |_t, y: &Vector2<f64>| *y,
            1.0,
            Vector2::zeros(),
            0.0,
            &[],
            &mut |_| {},
        );
        assert!(matches!(r, Err(IntegratorError::InvalidInterval { .. })));
    }
}
