//! Hammer kinematics from the measured hammer pressure (paper
//! `alg:y0_iterative`, `eq:AbnormalStrikeLmaxCond`, `eq:AbnormalStrikeLintaveCond`).
//!
//! The hammer ODE `eq:HammerFBDImplemented` without walls, driven by the measured `p_h`
//! (linearly interpolated between samples) and `p_e`. `alg:y0_iterative` takes `p_e(t)`; without
//! an exhaust sensor it is `p_atm`, as in the paper's analyses ([`shoot`]), else
//! [`shoot_with_exhaust`]. With `p_e = p_atm`:
//! `M_h s'' = p_h,gauge A_h + F_sh - c_2 s' - k (y0 + s)`, where `s` is the travel from `y0`.
//!
//! The equation is linear with constant coefficients and its force `F = Δp A_h + F_sh - k y0` is
//! linear in time between samples, so it is solved exactly, interval by interval: a time `τ` into
//! an interval whose force starts at `F0` with slope `F'`, the state `x = (s, v)` is
//! `Φ(τ) x0 + Γ0(τ) F0 + Γ1(τ) F'`, where `[[Φ, Γ0, Γ1], [0, 1, τ], [0, 0, 1]] = exp(Z τ)` and
//! `Z` is the 4×4 matrix of the state augmented with the force and its slope. The exponential is
//! the Taylor series after scaling `Z τ` to a 1-norm of at most 1/2, then squared back: one
//! formula for the under-, over- and critically damped hammer. The whole-interval propagator is
//! computed once per (hammer, sample period) and kept per thread (every strike of a file shares
//! it); the last, partial interval up to `t_hp` gets its own exponential.
//!
//! * [`shoot`]: the start position `y0` such that the hammer arrives at `L_max` exactly at `t_hp`,
//!   iterated as the paper does (`y0 <- 0.95 y0_new + 0.05 y0`, `y0_new = L_max - s(t_hp)`),
//!   until `|y0 - y0_new| < 1e-7 m` (at most 200 iterations). Because `k y0` enters as a constant
//!   force, `s(t_hp)` and `v(t_hp)` are affine in `y0`; one pass over the samples gives both
//!   affine maps, and the paper's iteration runs on them (same iterates, same count, same
//!   convergence test as integrating the hammer anew for each iterate).
//! * [`energy_at_travel`]: the energy when the travel from a given `y0` first reaches a given
//!   length, the abnormal-strike bounds (`L_max` from `y0 = 0`, or the normal strikes' mean
//!   `L_int` from `y0 = L_max - mean L_int`): the interval where it is reached, then a bracketed
//!   Newton iteration on the exact solution inside it.
//! * [`reference`]: the same three by numerical integration (the `wip-model` Dormand–Prince RK45
//!   at `rtol 1e-8`, steps no longer than one sample), the reference the tests hold the exact
//!   solution to.

use std::cell::Cell;

#[cfg(test)]
use nalgebra::Matrix4;
use nalgebra::{Matrix2, Vector2};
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

    /// The force on the hammer at rest at the start position (`y0 = 0`) for a gauge pressure
    /// difference `dp_pa` across it: `Δp A_h + F_sh`.
    fn force_n(&self, dp_pa: f64) -> f64 {
        dp_pa * self.a_h_m2 + self.f_sh_n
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

/// `exp(z)` of a 4×4 matrix: Taylor series of `z / 2^s` with `|z / 2^s|_1 <= 1/2`, summed until
/// every term is below the rounding of its entry, then squared `s` times. NaN entries for a
/// non-finite `z`. The reference [`Flow::new`] is held to, bit for bit.
#[cfg(test)]
fn expm(z: &Matrix4<f64>) -> Matrix4<f64> {
    let norm = z
        .column_iter()
        .map(|c| c.iter().map(|v| v.abs()).sum::<f64>())
        .fold(0.0, f64::max);
    if !norm.is_finite() {
        return Matrix4::from_element(f64::NAN);
    }
    // 2^-1100 underflows every finite norm: the cap only bounds the loop.
    let s = if norm > 0.5 {
        ((norm / 0.5).log2().ceil() as i32).min(1100)
    } else {
        0
    };
    let y = z * 0.5f64.powi(s);
    let mut e = Matrix4::identity();
    let mut term = Matrix4::identity();
    // |y|_1 <= 1/2: term j is below 2^-j / j!, under 1e-35 by j = 30.
    for j in 1..=30 {
        term = term * y / j as f64;
        e += term;
        if term
            .iter()
            .zip(e.iter())
            .all(|(t, v): (&f64, &f64)| t.abs() <= f64::EPSILON * v.abs())
        {
            break;
        }
    }
    for _ in 0..s {
        e = e * e;
    }
    e
}

/// The exact flow of the hammer ODE for a time `τ` under a force linear in time:
/// `x(τ) = phi x(0) + g0 F(0) + g1 F'`.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Flow {
    phi: Matrix2<f64>,
    g0: Vector2<f64>,
    g1: Vector2<f64>,
}

impl Flow {
    /// Rows 0 and 1 of `exp(Z τ)`, `d/dt (s, v, F, F') = Z (s, v, F, F')`, by the scaling,
    /// Taylor series and squaring of [`expm`] with the same floating-point operations on the
    /// same values in the same order, on half the rows: the same bits (tested) as long as the
    /// result is finite (once a squaring overflows, the full product's rows 2 and 3 take NaN
    /// where these keep their 0 and 1, and the two can differ in which entries are infinite
    /// and which NaN; the drill's hammer over a sample is far from that). Rows 2 and 3
    /// of `Z τ` are `(0, 0, 0, τ)` and zero, so from the second term on the series' rows 2 and 3
    /// are zero, the sum's are `(0, 0, 1, w)` and `(0, 0, 0, 1)`, and each squaring doubles `w`.
    /// Rows 0 and 1 of a product need only rows 0 and 1 of its left factor: the series and the
    /// squarings run on those and on `w`. The products with the known zeros of rows 2 and 3 are
    /// still formed, so that a zero keeps the sign the whole product gives it. Step
    /// convergence is [`expm`]'s, rows 2 and 3 included: their one nonzero term entry is `τ`'s,
    /// in the first term.
    fn new(h: &Hammer, tau_s: f64) -> Self {
        let (m, k, c) = (h.m_h_kg, h.k_n_m, h.c2_kg_s);
        // Z τ, formed entry by entry as `Matrix4 * f64` forms it.
        #[rustfmt::skip]
        let z: [[f64; 4]; 4] = [
            [0.0 * tau_s, 1.0 * tau_s, 0.0 * tau_s, 0.0 * tau_s],
            [(-k / m) * tau_s, (-c / m) * tau_s, (1.0 / m) * tau_s, 0.0 * tau_s],
            [0.0 * tau_s, 0.0 * tau_s, 0.0 * tau_s, 1.0 * tau_s],
            [0.0 * tau_s; 4],
        ];
        let norm = (0..4)
            .map(|j| (0..4).map(|i| z[i][j].abs()).sum::<f64>())
            .fold(0.0, f64::max);
        if !norm.is_finite() {
            return Self {
                phi: Matrix2::from_element(f64::NAN),
                g0: Vector2::from_element(f64::NAN),
                g1: Vector2::from_element(f64::NAN),
            };
        }
        // 2^-1100 underflows every finite norm: the cap only bounds the loop.
        let s = if norm > 0.5 {
            ((norm / 0.5).log2().ceil() as i32).min(1100)
        } else {
            0
        };
        let scale = 0.5f64.powi(s);
        let y = z.map(|row| row.map(|v| v * scale));
        // Rows 0 and 1 of the term and of the sum (the identity to start).
        let mut e = [[1.0, 0.0, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0]];
        let mut term = e;
        let mut w = 0.0 + y[2][3];
        // |y|_1 <= 1/2: term j is below 2^-j / j!, under 1e-35 by j = 30.
        for j in 1..=30 {
            let d = j as f64;
            term = term.map(|t| {
                std::array::from_fn(|col| {
                    (((t[0] * y[0][col] + t[1] * y[1][col]) + t[2] * y[2][col]) + t[3] * y[3][col])
                        / d
                })
            });
            for (er, tr) in e.iter_mut().zip(&term) {
                for (v, t) in er.iter_mut().zip(tr) {
                    *v += *t;
                }
            }
            let rows23 = j > 1 || y[2][3].abs() <= f64::EPSILON * w.abs();
            if rows23
                && term
                    .iter()
                    .flatten()
                    .zip(e.iter().flatten())
                    .all(|(t, v)| t.abs() <= f64::EPSILON * v.abs())
            {
                break;
            }
        }
        for _ in 0..s {
            let (a, r2, r3) = (e, [0.0, 0.0, 1.0, w], [0.0, 0.0, 0.0, 1.0]);
            e = a.map(|r| {
                std::array::from_fn(|col| {
                    ((r[0] * a[0][col] + r[1] * a[1][col]) + r[2] * r2[col]) + r[3] * r3[col]
                })
            });
            w = ((0.0 * a[0][3] + 0.0 * a[1][3]) + 1.0 * w) + w * 1.0;
        }
        Self {
            phi: Matrix2::new(e[0][0], e[0][1], e[1][0], e[1][1]),
            g0: Vector2::new(e[0][2], e[1][2]),
            g1: Vector2::new(e[0][3], e[1][3]),
        }
    }

    fn apply(&self, x: &Vector2<f64>, f0_n: f64, slope_n_s: f64) -> Vector2<f64> {
        self.phi * x + self.g0 * f0_n + self.g1 * slope_n_s
    }
}

/// One whole sample interval: `x(t + dt) = phi x(t) + p F(t) + q F(t + dt)`.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Propagator {
    hammer: Hammer,
    dt_s: f64,
    phi: Matrix2<f64>,
    p: Vector2<f64>,
    q: Vector2<f64>,
}

impl Propagator {
    fn new(h: &Hammer, dt_s: f64) -> Self {
        let f = Flow::new(h, dt_s);
        let q = f.g1 / dt_s;
        Self {
            hammer: *h,
            dt_s,
            phi: f.phi,
            p: f.g0 - q,
            q,
        }
    }

    /// The propagator of `(h, dt_s)`: the one last used on this thread, or a new one.
    fn of(h: &Hammer, dt_s: f64) -> Self {
        thread_local! {
            static LAST: Cell<Option<Propagator>> = const { Cell::new(None) };
        }
        LAST.with(|last| match last.get() {
            Some(p) if p.hammer == *h && p.dt_s.to_bits() == dt_s.to_bits() => p,
            _ => {
                let p = Self::new(h, dt_s);
                last.set(Some(p));
                p
            }
        })
    }

    fn step(&self, x: &Vector2<f64>, f0_n: f64, f1_n: f64) -> Vector2<f64> {
        self.phi * x + self.p * f0_n + self.q * f1_n
    }
}

fn check_inputs(
    ph_pa: &[f64],
    pe_pa: Option<&[f64]>,
    dt_s: f64,
    t_hp_s: f64,
) -> Result<(), AnalyzeError> {
    if pe_pa.is_some_and(|pe| pe.len() != ph_pa.len() || pe.iter().any(|v| !v.is_finite())) {
        return Err(AnalyzeError::BadSignal(
            "exhaust pressure must be finite and as long as the hammer pressure",
        ));
    }
    check_pressure(ph_pa)?;
    if !(t_hp_s > 0.0 && t_hp_s <= (ph_pa.len() - 1) as f64 * dt_s) {
        return Err(AnalyzeError::NotPositive {
            name: "t_hp_s",
            value: t_hp_s,
        });
    }
    Ok(())
}

fn check_pressure(ph_pa: &[f64]) -> Result<(), AnalyzeError> {
    if ph_pa.len() < 2 || ph_pa.iter().any(|v| !v.is_finite()) {
        return Err(AnalyzeError::BadSignal(
            "hammer pressure has a dropout or is too short during the stroke",
        ));
    }
    Ok(())
}

const NON_FINITE: AnalyzeError =
    AnalyzeError::BadSignal("hammer pressure drives the hammer to a non-finite state");

/// The paper's relaxation of `alg:y0_iterative` on `travel(y0) = (s, v)` at `t_hp`.
fn relax(
    h: &Hammer,
    mut travel: impl FnMut(f64) -> Result<Vector2<f64>, AnalyzeError>,
) -> Result<Shot, AnalyzeError> {
    const RELAX: f64 = 0.95;
    const TOL_M: f64 = 1e-7;
    const MAX_ITERATIONS: usize = 200;
    let mut y0 = 0.0;
    for it in 1..=MAX_ITERATIONS {
        let x = travel(y0)?;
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
    let x = travel(y0)?;
    Ok(Shot {
        y0_m: y0,
        l_int_m: x[0],
        v_mps: x[1],
        e_p_j: 0.5 * h.m_h_kg * x[1] * x[1],
        iterations: MAX_ITERATIONS,
        converged: false,
    })
}

/// The state at `t_s` from rest as an affine function of `y0`: `(s, v) = a + b y0`. One pass
/// over the samples from rest at `y0 = 0` under the pressure force gives `a`; the response to a
/// unit constant force times `-k` gives `b`. Needs `0 <= t_s <= (len - 1) dt`.
fn affine_at(
    h: &Hammer,
    ph_pa: &[f64],
    pe_pa: Option<&[f64]>,
    dt_s: f64,
    t_s: f64,
) -> Result<(Vector2<f64>, Vector2<f64>), AnalyzeError> {
    let force = |i: usize| h.force_n(ph_pa[i] - pe_pa.map_or(0.0, |pe| pe[i]));
    let prop = Propagator::of(h, dt_s);
    // The interval holding t (the last one if t is the last sample) and the time into it.
    let j = ((t_s / dt_s).floor() as usize).min(ph_pa.len() - 2);
    let tau_s = t_s - j as f64 * dt_s;
    let (mut x, mut u) = (Vector2::zeros(), Vector2::zeros());
    let unit = prop.p + prop.q;
    let mut f0 = force(0);
    for i in 0..j {
        let f1 = force(i + 1);
        x = prop.step(&x, f0, f1);
        u = prop.phi * u + unit;
        f0 = f1;
    }
    let last = Flow::new(h, tau_s);
    let a = last.apply(&x, f0, (force(j + 1) - f0) / dt_s);
    let b = last.apply(&u, 1.0, 0.0) * -h.k_n_m;
    if !(a.iter().chain(b.iter()).all(|v| v.is_finite())) {
        return Err(NON_FINITE);
    }
    Ok((a, b))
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
    check_inputs(ph_pa, pe_pa, dt_s, t_hp_s)?;
    let (a, b) = affine_at(h, ph_pa, pe_pa, dt_s, t_hp_s)?;
    relax(h, |y0| Ok(a + b * y0))
}

/// A root of `f` (value and slope) in `[lo, hi]` with `f(lo) < 0 <= f(hi)`: Newton steps kept
/// inside the shrinking bracket, a bisection when one would leave it; ends when the step is
/// below the rounding of the bracket.
fn bracketed_root(mut lo: f64, mut hi: f64, f: impl Fn(f64) -> (f64, f64)) -> f64 {
    let mut t = 0.5 * (lo + hi);
    for _ in 0..200 {
        let (y, dy) = f(t);
        if y < 0.0 {
            lo = t;
        } else {
            hi = t;
        }
        let newton = t - y / dy;
        let next = if newton > lo && newton < hi {
            newton
        } else {
            0.5 * (lo + hi)
        };
        let tol = 4.0 * f64::EPSILON * hi.abs();
        if (next - t).abs() <= tol || hi - lo <= tol {
            return next;
        }
        t = next;
    }
    hi
}

/// Energy when the travel from rest at `y0` first reaches `travel_m` within the samples given;
/// `None` if it never does. "Reaches" is an upward crossing: below `travel_m`, then at or above
/// it (a travel of 0 from the start is not reached at the start).
pub fn energy_at_travel(
    h: &Hammer,
    ph_pa: &[f64],
    dt_s: f64,
    y0_m: f64,
    travel_m: f64,
) -> Result<Option<f64>, AnalyzeError> {
    check_pressure(ph_pa)?;
    let force = |i: usize| h.force_n(ph_pa[i]) - h.k_n_m * y0_m;
    let prop = Propagator::of(h, dt_s);
    let acc = |x: &Vector2<f64>, f: f64| (f - h.c2_kg_s * x[1] - h.k_n_m * x[0]) / h.m_h_kg;
    let mut x = Vector2::zeros();
    let mut f0 = force(0);
    for i in 0..ph_pa.len() - 1 {
        let f1 = force(i + 1);
        let x1 = prop.step(&x, f0, f1);
        if !x1.iter().all(|v| v.is_finite()) {
            return Err(NON_FINITE);
        }
        let slope = (f1 - f0) / dt_s;
        let at = |tau: f64| Flow::new(h, tau).apply(&x, f0, slope);
        if x[0] < travel_m {
            // The end of the interval, or an interior turning point, at or above the travel.
            let top = if x1[0] >= travel_m {
                Some(dt_s)
            } else if x[1] > 0.0 && x1[1] < 0.0 {
                let t_top = bracketed_root(0.0, dt_s, |tau| {
                    let y = at(tau);
                    (-y[1], -acc(&y, f0 + slope * tau))
                });
                (at(t_top)[0] >= travel_m).then_some(t_top)
            } else {
                None
            };
            if let Some(hi) = top {
                let tau = bracketed_root(0.0, hi, |tau| {
                    let y = at(tau);
                    (y[0] - travel_m, y[1])
                });
                let v = at(tau)[1];
                return Ok(Some(0.5 * h.m_h_kg * v * v));
            }
        }
        x = x1;
        f0 = f1;
    }
    Ok(None)
}

/// [`shoot_with_exhaust`] and [`energy_at_travel`] by numerical integration of the same ODE
/// with the `wip-model` Dormand–Prince RK45, the travel's crossing located by the integrator's
/// event search: the references the tests hold the exact solution to. Slower by orders of
/// magnitude.
pub mod reference {
    use nalgebra::Vector2;
    use wip_model::rk45::{Direction, Event, Rk45, StopReason};

    use super::{check_inputs, check_pressure, relax, Hammer, Shot};
    use crate::AnalyzeError;

    /// How the ODE is integrated.
    #[derive(Debug, Clone, Copy, PartialEq, Eq)]
    pub enum Integration {
        /// One solve over the whole flight at `rtol 1e-8` (`atol` 1e-10 m, 1e-8 m/s), steps no
        /// longer than one sample but not aligned with the samples, so a step can straddle a
        /// kink of the piecewise-linear input (local error then first order in the kink): a few
        /// 1e-6 relative in the energy at 1 kHz.
        Coarse,
        /// One solve per sample interval at `rtol 1e-12` (`atol` 1e-15 m, 1e-13 m/s): smooth
        /// within every solve, accurate to about 1e-11 relative.
        Tight,
    }

    impl Integration {
        fn solver(self, dt_s: f64) -> Rk45 {
            let b = match self {
                Integration::Coarse => Rk45::builder()
                    .rtol(1e-8)
                    .atol_vec(&[1e-10, 1e-8])
                    .max_step(dt_s),
                Integration::Tight => Rk45::builder().rtol(1e-12).atol_vec(&[1e-15, 1e-13]),
            };
            b.build().expect("constant, valid tolerances")
        }
    }

    /// Pressure (gauge Pa) at time `t` from the start sample, linear between samples.
    fn p_at(ph_pa: &[f64], dt_s: f64, t: f64) -> f64 {
        let x = (t / dt_s).max(0.0);
        let i = (x.floor() as usize).min(ph_pa.len().saturating_sub(2));
        let f = x - i as f64;
        ph_pa[i] * (1.0 - f) + ph_pa[(i + 1).min(ph_pa.len() - 1)] * f
    }

    /// Integrate the travel from rest at `y0` for `t_end` seconds; returns (s, v) at the end or
    /// at the first time the travel reaches `stop_at` (with `true`).
    #[allow(clippy::too_many_arguments)]
    pub fn fly(
        how: Integration,
        h: &Hammer,
        ph_pa: &[f64],
        pe_pa: Option<&[f64]>,
        dt_s: f64,
        y0: f64,
        t_end: f64,
        stop_at: Option<f64>,
    ) -> Result<(Vector2<f64>, bool), AnalyzeError> {
        let target = stop_at.unwrap_or(f64::INFINITY);
        let g = move |_t: f64, x: &Vector2<f64>| x[0] - target;
        let events = [Event::new(&g, Direction::Rising)];
        let evs: &[Event<'_, 2>] = if stop_at.is_some() { &events } else { &[] };
        let solver = how.solver(dt_s);
        // The pressure within sample interval `i` (its own linear piece; for the coarse
        // integration, whichever piece `t` falls in).
        let solve = |t0: f64, x0: Vector2<f64>, t1: f64, piece: Option<usize>| {
            let rhs = |t: f64, x: &Vector2<f64>| {
                let p = |v: &[f64]| match piece {
                    None => p_at(v, dt_s, t),
                    Some(i) => {
                        let f = (t - i as f64 * dt_s) / dt_s;
                        v[i] * (1.0 - f) + v[i + 1] * f
                    }
                };
                let dp = p(ph_pa) - pe_pa.map_or(0.0, p);
                let f = dp * h.a_h_m2 + h.f_sh_n - h.c2_kg_s * x[1] - h.k_n_m * (y0 + x[0]);
                Vector2::new(x[1], f / h.m_h_kg)
            };
            solver
                .solve(rhs, t0, x0, t1, evs, &mut |_| {})
                .map_err(AnalyzeError::Integrator)
        };
        match how {
            Integration::Coarse => {
                let sol = solve(0.0, Vector2::zeros(), t_end, None)?;
                Ok((sol.y, matches!(sol.stop, StopReason::Event { .. })))
            }
            Integration::Tight => {
                let mut x = Vector2::zeros();
                let mut i = 0;
                while (i as f64) * dt_s < t_end && i + 1 < ph_pa.len() {
                    let (t0, t1) = (i as f64 * dt_s, ((i + 1) as f64 * dt_s).min(t_end));
                    let sol = solve(t0, x, t1, Some(i))?;
                    if matches!(sol.stop, StopReason::Event { .. }) {
                        return Ok((sol.y, true));
                    }
                    x = sol.y;
                    i += 1;
                }
                Ok((x, false))
            }
        }
    }

    /// [`super::shoot_with_exhaust`], integrating the hammer anew for every iterate.
    pub fn shoot_with_exhaust(
        how: Integration,
        h: &Hammer,
        ph_pa: &[f64],
        pe_pa: Option<&[f64]>,
        dt_s: f64,
        t_hp_s: f64,
    ) -> Result<Shot, AnalyzeError> {
        check_inputs(ph_pa, pe_pa, dt_s, t_hp_s)?;
        relax(h, |y0| {
            Ok(fly(how, h, ph_pa, pe_pa, dt_s, y0, t_hp_s, None)?.0)
        })
    }

    /// [`super::energy_at_travel`] with the integrator's event search.
    pub fn energy_at_travel(
        how: Integration,
        h: &Hammer,
        ph_pa: &[f64],
        dt_s: f64,
        y0_m: f64,
        travel_m: f64,
    ) -> Result<Option<f64>, AnalyzeError> {
        check_pressure(ph_pa)?;
        let t_end = (ph_pa.len() - 1) as f64 * dt_s;
        let (x, hit) = fly(how, h, ph_pa, None, dt_s, y0_m, t_end, Some(travel_m))?;
        Ok(hit.then(|| 0.5 * h.m_h_kg * x[1] * x[1]))
    }
}

#[cfg(test)]
mod tests {
    use super::reference::Integration;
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

    /// [`Flow::new`] gives the bits of the general 4×4 [`expm`] for 20,000 random hammers and
    /// times: masses 0.02–2 kg, springs and friction zero or up to 2e4, critically damped,
    /// times from 1e-9 to 30 s (no squaring to 40 squarings), zero, negative and non-finite
    /// inputs; NaN equals NaN.
    #[test]
    fn flow_has_the_bits_of_the_full_exponential() {
        let bits = |f: &Flow| -> Vec<u64> {
            f.phi
                .iter()
                .chain(f.g0.iter())
                .chain(f.g1.iter())
                .map(|v| if v.is_nan() { u64::MAX } else { v.to_bits() })
                .collect()
        };
        let by_expm = |h: &Hammer, tau: f64| {
            let (m, k, c) = (h.m_h_kg, h.k_n_m, h.c2_kg_s);
            #[rustfmt::skip]
            let z = Matrix4::new(
                0.0, 1.0, 0.0, 0.0,
                -k / m, -c / m, 1.0 / m, 0.0,
                0.0, 0.0, 0.0, 1.0,
                0.0, 0.0, 0.0, 0.0,
            );
            let e = expm(&(z * tau));
            Flow {
                phi: e.fixed_view::<2, 2>(0, 0).into_owned(),
                g0: e.fixed_view::<2, 1>(0, 2).into_owned(),
                g1: e.fixed_view::<2, 1>(0, 3).into_owned(),
            }
        };
        let mut rng = wip_model::rng::Rng::new(11);
        let mut squarings = 0;
        for case in 0..20_000 {
            let mut u = || rng.uniform();
            let m = match case % 97 {
                0 => 0.0,
                1 => f64::NAN,
                _ => 0.02 * 100f64.powf(u()),
            };
            let k = match case % 5 {
                0 => 0.0,
                1 if case % 89 == 1 => f64::INFINITY,
                _ => 2e4 * u() * u(),
            };
            let c = match case % 3 {
                0 => 0.0,
                1 => 2.0 * (k * m).sqrt(),
                _ => 2e4 * u() * u(),
            };
            let tau = match case % 11 {
                0 => 0.0,
                1 => -1e-12 * u(),
                2 => -0.0,
                _ => 1e-9 * 3e10f64.powf(u()),
            };
            let h = Hammer {
                m_h_kg: m,
                k_n_m: k,
                c2_kg_s: c,
                ..hammer()
            };
            let (fast, full) = (Flow::new(&h, tau), by_expm(&h, tau));
            assert_eq!(
                bits(&fast),
                bits(&full),
                "case {case}: m {m} k {k} c {c} tau {tau}: {fast:?} vs {full:?}"
            );
            squarings += (fast.phi[(0, 0)].is_finite() && (k / m + c / m) * tau > 1.0) as u32;
        }
        assert!(squarings > 5000, "{squarings} cases with squarings");
    }

    /// The exponential against the closed form of an undamped oscillator (`k = 1e4`, `M = 0.1`,
    /// so `ω = 316 rad/s`) over up to 20 periods: the scaling and squaring keeps the flow within
    /// 1e-11 of `cos`/`sin` (and of `(1 - cos) / k` for a unit force), including many squarings.
    #[test]
    fn flow_is_the_oscillator_closed_form() {
        let h = Hammer {
            m_h_kg: 0.1,
            k_n_m: 1e4,
            c2_kg_s: 0.0,
            ..hammer()
        };
        let w = (h.k_n_m / h.m_h_kg).sqrt();
        for tau in [1e-6, 2e-5, 1e-3, 0.0123, 0.4] {
            let f = Flow::new(&h, tau);
            let (c, s) = ((w * tau).cos(), (w * tau).sin());
            let want = [c, s / w, -w * s, c];
            let got = [f.phi[(0, 0)], f.phi[(0, 1)], f.phi[(1, 0)], f.phi[(1, 1)]];
            for (g, e) in got.iter().zip(want) {
                assert!(
                    (g - e).abs() <= 1e-11 * (1.0 + e.abs()),
                    "tau {tau}: {got:?} vs {want:?}"
                );
            }
            let step = (1.0 - c) / h.k_n_m;
            assert!(
                (f.g0[0] - step).abs() <= 1e-11 * (1.0 / h.k_n_m),
                "tau {tau}: {}",
                f.g0[0]
            );
        }
        // Non-finite coefficients give a non-finite flow, never a hang or a panic.
        let bad = Flow::new(&Hammer { m_h_kg: 0.0, ..h }, 1e-3);
        assert!(bad.phi[(0, 0)].is_nan());
    }

    /// The exact state equals the tight RK45 integration ([`Integration::Tight`]) for 300 random hammers
    /// (mass 0.02–2 kg, spring 0–20 kN/m, friction 0–200 kg/s: underdamped, overdamped and,
    /// every fifth, critically damped, `c² = 4 k M`), sample periods from 10 µs to 5 ms,
    /// random-walk pressures and exhaust pressures, an end time between samples and a random
    /// `y0`: within 1e-10 of the larger magnitude plus 1e-14 (measured: 2e-12). The analysis'
    /// coarse integration ([`Integration::Coarse`], `rtol 1e-8`, steps across the input's kinks) is within
    /// 1e-3 relative on these harsher hammers, where `c dt / M` reaches 3 (measured: 4.8e-4); on
    /// the drill's hammer it agrees to 1e-8 (`tests/shoot_exact.rs`). The worst figures are
    /// printed.
    #[test]
    fn exact_flow_matches_rk45_on_random_hammers() {
        let mut rng = wip_model::rng::Rng::new(7);
        let (mut worst, mut worst_rk): (f64, f64) = (0.0, 0.0);
        for case in 0..300 {
            let mut u = || rng.uniform();
            let m = 0.02 * 100f64.powf(u());
            let k = if case % 7 == 0 { 0.0 } else { 2e4 * u() * u() };
            let c = if case % 5 == 0 {
                2.0 * (k * m).sqrt()
            } else {
                200.0 * u() * u()
            };
            let h = Hammer {
                m_h_kg: m,
                k_n_m: k,
                c2_kg_s: c,
                ..hammer()
            };
            let dt = 1e-5 * 500f64.powf(u());
            let n = 3 + (200.0 * u()) as usize;
            let mut p = 1e5 * u();
            let ph: Vec<f64> = (0..n)
                .map(|_| {
                    p += 3e4 * (u() - 0.45);
                    p
                })
                .collect();
            let pe: Vec<f64> = (0..n).map(|_| 1e4 * u()).collect();
            let pe = (case % 2 == 0).then_some(&pe[..]);
            let t_end = dt * (n - 1) as f64 * (0.02 + 0.98 * u());
            let y0 = 0.1 * (u() - 0.5);
            let (a, b) = affine_at(&h, &ph, pe, dt, t_end).unwrap();
            let exact = a + b * y0;
            let fly = |how| {
                reference::fly(how, &h, &ph, pe, dt, y0, t_end, None)
                    .unwrap()
                    .0
            };
            let (tight, rk) = (fly(Integration::Tight), fly(Integration::Coarse));
            for i in 0..2 {
                let scale = exact[i].abs().max(tight[i].abs());
                let d = (exact[i] - tight[i]).abs();
                let tol = 1e-10 * scale + 1e-14;
                worst = worst.max(d / tol);
                assert!(
                    d <= tol,
                    "case {case}: m {m} k {k} c {c} dt {dt} n {n}: {exact:?} vs {tight:?}"
                );
                let rel = (exact[i] - rk[i]).abs() / (scale + [1e-10, 1e-8][i]);
                worst_rk = worst_rk.max(rel);
                assert!(rel <= 1e-3, "case {case}: {exact:?} vs reference {rk:?}");
            }
        }
        eprintln!("worst |exact - tight| / tolerance: {worst:.3}; |exact - reference| relative: {worst_rk:.3e}");
    }
}
