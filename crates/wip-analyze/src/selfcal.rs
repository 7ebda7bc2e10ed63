//! Self-calibration from the log alone: the hammer gauge's zero and the hammer's friction `c_2`,
//! fitted to the hammer's return after each strike (our method; the paper calibrates `c_2` on
//! the load-cell rig, `sec:LCExperimentsandModelComp`, and assumes perfect gauges).
//!
//! After a strike the hammer rests on the bit while the hammer chamber leaks down through the
//! hammer's clearance (`eq:leakage`). It leaves the bit where the spring overcomes the pressure,
//! `p_h A_h + F_sh = k L_max` (about 2.2 psig for the paper's drill), and rises on its spring,
//! compressing the chamber: `p_h` dips, rises by a few tenths of a psi and rings down. From the
//! lift-off on, nothing of the strike is left in the state (the hammer at rest at `L_max`, the
//! chamber at the lift-off pressure), so this return is the same curve after every strike, up to
//! its time. Its ringing is damped by `c_2` (on the model, the first swing is 0.42 psi at
//! `c_2 = 1` kg/s and 0.29 psi at 3 kg/s), and its level is fixed by the statics.
//!
//! The analysis runs the drill model ([`wip_model::simulate_cycles_states`], with the analysis's
//! assumed drill, not the log's) once for each `c_2` of [`C2_GRID_KG_S`] and keeps each return
//! curve as a template. For every strike of the calibration stretch (the first
//! [`PREFIX_S`] of a file) whose return is not cut by the next strike, it finds the time shift and
//! the pressure offset that fit each template best (least squares, on the log averaged to
//! about 2 kHz; the shift searched over 300 ms for the grid's middle template and a few ms
//! around its best for the others). The offset is the gauge's zero error; the template that fits
//! best (a parabola through the grid's costs) gives `c_2`. Uncertainties are the jackknife's over
//! the strikes.
//!
//! What it does not see: a gain error of the hammer gauge moves the fitted zero by
//! `(gain - 1) x 2.2 psi` and the fitted `c_2` a little (a 3 % gain: 0.07 psi, about 0.2 kg/s);
//! gain and friction both change the swing, and the log alone does not tell them apart. A zero
//! so fitted still puts the gauge right at the lift-off, which is what the tracked return needs.
//! The vent gauge's zero is not fixed by anything inside a run (the valve's set pressure is a
//! setting, not physics) and is not estimated. A zero that drifts during the file is fitted as
//! its value over the calibration stretch.

use std::sync::OnceLock;

use rayon::prelude::*;

use wip_model::{simulate_cycles_states, CycleConfig, CycleInputs, Drill, Params, PA_PER_PSI};

use crate::AnalyzeError;

/// The friction values the templates are made for, kg/s. The fit interpolates between them and
/// reports a value at an end of the grid as a bound.
pub const C2_GRID_KG_S: [f64; 13] = [
    0.25, 0.5, 0.75, 1.0, 1.25, 1.5, 1.75, 2.0, 2.5, 3.0, 3.5, 4.0, 5.0,
];

/// The calibration stretch: the first 120 s of a file (at most [`PREFIX_MAX_SAMPLES`]).
pub const PREFIX_S: f64 = 120.0;

/// At most this many samples of a file are held for the calibration (2^21: 42 s at 50 kHz, about
/// 70 strike returns, 34 MB for the two pressures; the whole 120 s up to 17 kHz).
pub const PREFIX_MAX_SAMPLES: usize = 1 << 21;

/// A return whose mean square residual is more than this many times the median return's is
/// left out of the fit.
const OUTLIER_RATIO: f64 = 3.0;

/// Where the stacked returns' lift-off is put (inside the shifts [`fit_return`] searches) and
/// how far the stack reaches beyond the fitted window on either side, s.
const STACK_LIFT_OFF_S: f64 = 0.2;
const STACK_MARGIN_S: f64 = 0.01;

/// The gains a return's fit may take.
const GAIN_RANGE: (f64, f64) = (0.8, 1.25);

/// Fewest returns a fit needs.
pub const MIN_RETURNS: usize = 8;

/// Template rate, Hz, and the log's rate after averaging for the fit (about).
const TEMPLATE_RATE_HZ: f64 = 10_000.0;
const FIT_RATE_HZ: f64 = 2_000.0;

/// The fitted window: from 40 ms before the lift-off to 250 ms after it.
const PRE_S: f64 = 0.04;
const POST_S: f64 = 0.25;

/// Where a return is sought: the lift-off between 50 and 350 ms after the strike's `t0`; the
/// samples from 60 ms after `t0` (the valve closed, the hammer on the bit) to 650 ms after it,
/// or to `BEFORE_NEXT_S` before the next strike's `t0` if that comes first.
const LIFT_OFF_FROM_S: f64 = 0.05;
const LIFT_OFF_TO_S: f64 = 0.35;
const RETURN_FROM_S: f64 = 0.06;
const RETURN_TO_S: f64 = 0.65;
const BEFORE_NEXT_S: f64 = 0.005;

/// One estimate with its standard uncertainty.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Estimate {
    pub value: f64,
    pub sd: f64,
}

/// What [`crate::analyze_file`] fitted for a file and what it applied.
#[derive(Debug, Clone, PartialEq)]
pub struct FileCalibration {
    /// The fit, when the calibration stretch had enough strike returns.
    pub fit: Option<Calibration>,
    /// The hammer gauge's zero and gain corrected for and the `c_2` tracked with, with the
    /// uncertainties the strikes' energy uncertainties use.
    pub hammer_zero_psi: Estimate,
    pub hammer_gain: Estimate,
    pub c2_kg_s: Estimate,
    /// Strikes detected in the calibration stretch.
    pub strikes_seen: usize,
}

/// What the fit found.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Calibration {
    /// The hammer gauge's zero error (what it reads at atmosphere), psi.
    pub hammer_zero_psi: Estimate,
    /// The hammer gauge's gain error (reading over true gauge pressure).
    pub hammer_gain: Estimate,
    pub c2_kg_s: Estimate,
    /// `c_2` is at an end of [`C2_GRID_KG_S`]: a bound, not a fit.
    pub c2_at_bound: bool,
    /// Strike returns the fit used.
    pub returns: usize,
    /// Returns left out as ones the model does not describe.
    pub rejected: usize,
    /// Root mean square of the residuals at the fit, psi (on the log averaged to about 2 kHz).
    pub rms_residual_psi: f64,
    /// What the gauge's noise alone would leave there, psi.
    pub rms_noise_psi: f64,
}

impl Calibration {
    /// Whether the returns disagree with the model's beyond the gauge's noise (a residual more
    /// than twice the noise and above 0.05 psi).
    pub fn misfit(&self) -> bool {
        self.rms_residual_psi > 2.0 * self.rms_noise_psi && self.rms_residual_psi > 0.05
    }
}

/// The model's return curve for one `c_2`: `p_h` (psig) every `dt_s` from `PRE_S` before the
/// lift-off.
#[derive(Debug, Clone, PartialEq)]
struct Template {
    dt_s: f64,
    p_psig: Vec<f64>,
}

impl Template {
    /// `p_h` at `tau_s` after the lift-off (linear between samples, held at the ends).
    fn at(&self, tau_s: f64) -> f64 {
        let x = (tau_s + PRE_S) / self.dt_s;
        let n = self.p_psig.len();
        if x <= 0.0 {
            return self.p_psig[0];
        }
        // `x > 0`: the truncation is the floor (and not a call to libm's).
        let i = x as usize;
        if i + 1 >= n {
            return self.p_psig[n - 1];
        }
        let f = x - i as f64;
        self.p_psig[i] + f * (self.p_psig[i + 1] - self.p_psig[i])
    }
}

/// The return curves of [`C2_GRID_KG_S`] for one drill.
#[derive(Debug, Clone, PartialEq)]
pub struct Templates {
    curves: Vec<Template>,
}

impl Templates {
    /// Run the model for each `c_2` of the grid (two cycles each, recharging slowly enough that
    /// each return is complete before the next opening) and cut each return curve at its
    /// lift-off.
    pub fn from_params(params: &Params) -> Result<Self, AnalyzeError> {
        let curves: Result<Vec<Template>, AnalyzeError> = C2_GRID_KG_S
            .par_iter()
            .map(|&c2| {
                let mut p = params.clone();
                p.c2_kg_s = c2;
                p.mdot_in_kg_s = 1.5e-4;
                return_curve(p)
            })
            .collect();
        Ok(Self { curves: curves? })
    }

    /// The templates of the drill [`crate::shoot::Hammer::paper`] describes (calibrated preset,
    /// case 1a), made once per process.
    pub fn paper() -> Result<&'static Self, AnalyzeError> {
        static PAPER: OnceLock<Result<Templates, AnalyzeError>> = OnceLock::new();
        PAPER
            .get_or_init(|| {
                Self::from_params(&wip_model::Preset::Calibrated(wip_model::LcCase::A1).params())
            })
            .as_ref()
            .map_err(Clone::clone)
    }
}

/// The second strike's return in a two-cycle run of `params`.
fn return_curve(params: Params) -> Result<Template, AnalyzeError> {
    let p_atm_pa = params.p_atm_pa;
    let drill = Drill::new(params).map_err(AnalyzeError::Model)?;
    let nominal = CycleInputs::nominal(&drill);
    let cfg = CycleConfig {
        n_cycles: 2,
        sample_rate_hz: Some(TEMPLATE_RATE_HZ),
        ..Default::default()
    };
    let (mut t, mut p, mut y) = (vec![], vec![], vec![]);
    // The state alone is sampled: `p_h` and `y` are in it, and the diagnostics of a full sample
    // would cost a root search each in the rest phase.
    let run = simulate_cycles_states(&drill, &cfg, &mut |_| nominal, &mut |t_s, x| {
        t.push(t_s);
        p.push((drill.p_h_pa(x) - p_atm_pa) / PA_PER_PSI);
        y.push(x[wip_model::drill::ix::Y]);
    })
    .map_err(|_| AnalyzeError::BadSignal("the drill model did not run for the templates"))?;
    let bad = AnalyzeError::BadSignal("the drill model's strike has no return to fit");
    let strike = run.strikes.get(1).ok_or(bad.clone())?;
    let t_h = strike.t0_s + strike.t_h_s.ok_or(bad.clone())?;
    let next = run.strikes.get(2).map_or(f64::INFINITY, |s| s.t0_s);
    let i_h = t.partition_point(|&x| x < t_h);
    // Resting on the bit 30 ms after the impact (the wall's spring settled); the lift-off is
    // where the hammer has moved 0.2 mm off that rest.
    let i_rest = i_h + (0.03 * TEMPLATE_RATE_HZ) as usize;
    let rest = *y.get(i_rest).ok_or(bad.clone())?;
    let lift = (i_rest..y.len())
        .find(|&i| y[i] < rest - 2e-4)
        .ok_or(bad.clone())?;
    let from = lift - (PRE_S * TEMPLATE_RATE_HZ) as usize;
    let to = lift + ((POST_S + LIFT_OFF_TO_S) * TEMPLATE_RATE_HZ) as usize;
    if to >= t.len() || t[to] >= next {
        return Err(bad);
    }
    Ok(Template {
        dt_s: 1.0 / TEMPLATE_RATE_HZ,
        p_psig: p[from..=to].to_vec(),
    })
}

/// One strike's return, averaged to the fit's rate: `p[i]` at `t_s[i]` (s after its `t0`).
struct Return {
    t_s: Vec<f64>,
    p_psig: Vec<f64>,
}

/// The returns of the strikes starting at samples `t0` of `ph_psig` (sampled every `dt_s`).
fn returns(ph_psig: &[f64], dt_s: f64, t0: &[usize]) -> Vec<Return> {
    let q = ((1.0 / dt_s) / FIT_RATE_HZ).round().max(1.0) as usize;
    let n = |s: f64| (s / dt_s).round() as usize;
    let mut out = vec![];
    for (k, &i0) in t0.iter().enumerate() {
        let from = i0 + n(RETURN_FROM_S);
        let mut to = (i0 + n(RETURN_TO_S)).min(ph_psig.len());
        if let Some(&next) = t0.get(k + 1) {
            to = to.min(next.saturating_sub(n(BEFORE_NEXT_S)));
        }
        // The window must fit around the earliest and the latest lift-off sought.
        if to <= from || (to - from) as f64 * dt_s < (LIFT_OFF_FROM_S - RETURN_FROM_S) + 0.2 {
            continue;
        }
        let seg = &ph_psig[from..to];
        if seg.iter().any(|v| !v.is_finite()) {
            continue;
        }
        let (mut t_s, mut p_psig) = (vec![], vec![]);
        for (j, c) in seg.chunks_exact(q).enumerate() {
            t_s.push((from - i0 + j * q) as f64 * dt_s + 0.5 * (q - 1) as f64 * dt_s);
            p_psig.push(c.iter().sum::<f64>() / q as f64);
        }
        out.push(Return { t_s, p_psig });
    }
    out
}

/// Coarse and fine steps of the shift search, s, and how many fine steps it takes either side
/// of the best coarse shift.
const COARSE_STEP_S: f64 = 1e-3;
const FINE_STEP_S: f64 = 1e-4;
const FINE_STEPS: i32 = 10;

/// The lift-offs whose whole fitted window lies in the return `r`: `(lo, hi)`, s after its `t0`.
fn shift_range(r: &Return) -> Option<(f64, f64)> {
    let t_first = r.t_s[0];
    let t_last = *r.t_s.last()?;
    let lo = LIFT_OFF_FROM_S.max(t_first + PRE_S);
    let hi = LIFT_OFF_TO_S.min(t_last - POST_S);
    (hi >= lo).then_some((lo, hi))
}

/// The fit `p = gain x template + zero` by least squares with the template's lift-off at
/// `shift_s` after the return's `t0`.
fn fit_at(r: &Return, tpl: &Template, shift_s: f64) -> Option<Fit> {
    let s = shift_s;
    let a = r.t_s.partition_point(|&t| t < s - PRE_S);
    let b = r.t_s.partition_point(|&t| t <= s + POST_S);
    if b < a + 10 {
        return None;
    }
    let n = (b - a) as f64;
    let (mut sx, mut sxx, mut sy, mut sxy, mut syy) = (0.0, 0.0, 0.0, 0.0, 0.0);
    for i in a..b {
        let (x, y) = (tpl.at(r.t_s[i] - s), r.p_psig[i]);
        sx += x;
        sxx += x * x;
        sy += y;
        sxy += x * y;
        syy += y * y;
    }
    let det = n * sxx - sx * sx;
    let gain = if det > 1e-12 * n * sxx {
        ((n * sxy - sx * sy) / det).clamp(GAIN_RANGE.0, GAIN_RANGE.1)
    } else {
        1.0
    };
    let zero = (sy - gain * sx) / n;
    let cost = syy - 2.0 * gain * sxy - 2.0 * zero * sy
        + gain * gain * sxx
        + 2.0 * gain * zero * sx
        + n * zero * zero;
    Some(Fit {
        cost,
        samples: b - a,
        zero,
        gain,
        shift_s: s,
        coarse_step: 0,
    })
}

/// The best fit of one template to one return over the shifts of the return's
/// [`shift_range`]: the coarse steps `lo + k COARSE_STEP_S` for the `k` of `coarse` (all of
/// them when `None`), then the fine steps around the best. Fits are compared by mean square, as
/// the window's sample count can differ by one between shifts.
fn fit_return(
    r: &Return,
    tpl: &Template,
    coarse: Option<std::ops::RangeInclusive<usize>>,
) -> Option<Fit> {
    let (lo, hi) = shift_range(r)?;
    let better = |a: &Option<Fit>, e: &Fit| match a {
        None => true,
        Some(b) => e.cost / (e.samples as f64) < b.cost / (b.samples as f64),
    };
    let mut best: Option<Fit> = None;
    let steps = ((hi - lo) / COARSE_STEP_S).floor() as usize;
    let (k_from, k_to) = coarse.map_or((0, steps), |c| (*c.start(), (*c.end()).min(steps)));
    for k in k_from..=k_to {
        let s = lo + k as f64 * COARSE_STEP_S;
        if let Some(e) = fit_at(r, tpl, s) {
            if better(&best, &e) {
                best = Some(Fit {
                    coarse_step: k,
                    ..e
                });
            }
        }
    }
    let (s0, k0) = best.map(|b| (b.shift_s, b.coarse_step))?;
    for k in -FINE_STEPS..=FINE_STEPS {
        let s = (s0 + k as f64 * FINE_STEP_S).clamp(lo, hi);
        if let Some(e) = fit_at(r, tpl, s) {
            if better(&best, &e) {
                best = Some(Fit {
                    coarse_step: k0,
                    ..e
                });
            }
        }
    }
    best
}

/// How many coarse steps either side of the middle template's best shift the other templates'
/// coarse searches span, and either side of the whole stack's best shift a jackknife
/// replicate's (which leaving out one of the returns moves by far less than a step). On the
/// bench's logs and the robustness matrix's with 0.15 psi of gauge noise, the templates' best
/// shifts over all the shifts lie within 8 ms of the middle one's (mostly 3 to 5 ms, the c2
/// grid's ends furthest); on returns with 0.4 psi a far template's best can lie beyond, which
/// only raises that template's cost a little (the template the stack is aligned with is searched
/// over all the shifts again).
const NEAR_STEPS: usize = 8;
const JACK_STEPS: usize = 2;

/// Every template's fit to one return. Without `near`: the middle template's over all the shifts,
/// the others' over [`NEAR_STEPS`] coarse steps either side of its best (the templates are all
/// cut at their lift-off, so their best shifts are close); with `near` (fits of each template to
/// a return much like this one), each template's over [`JACK_STEPS`] either side of its fit's.
fn fit_templates(r: &Return, templates: &Templates, near: Option<&[Fit]>) -> Option<Vec<Fit>> {
    let window = |k: usize, w: usize| Some(k.saturating_sub(w)..=k + w);
    match near {
        Some(near) => templates
            .curves
            .iter()
            .zip(near)
            .map(|(t, f)| fit_return(r, t, window(f.coarse_step, JACK_STEPS)))
            .collect(),
        None => {
            let mid = templates.curves.len() / 2;
            let m = fit_return(r, &templates.curves[mid], None)?;
            (0..templates.curves.len())
                .map(|j| {
                    if j == mid {
                        Some(m)
                    } else {
                        fit_return(r, &templates.curves[j], window(m.coarse_step, NEAR_STEPS))
                    }
                })
                .collect()
        }
    }
}

/// One template's fit to one return.
#[derive(Debug, Clone, Copy)]
struct Fit {
    cost: f64,
    samples: usize,
    zero: f64,
    gain: f64,
    /// The lift-off's time after the strike's `t0`, s.
    shift_s: f64,
    /// The coarse step of [`fit_return`] the fine search started from.
    coarse_step: usize,
}

/// The vertex of the parabola through three points, if it opens upwards and lies between the
/// outer two.
fn vertex(x: [f64; 3], y: [f64; 3]) -> Option<f64> {
    let d1 = (y[1] - y[0]) / (x[1] - x[0]);
    let d2 = (y[2] - y[1]) / (x[2] - x[1]);
    let a = (d2 - d1) / (x[2] - x[0]);
    // Not upwards, or not a number (three points with equal x).
    if a.is_nan() || a <= 0.0 {
        return None;
    }
    // y = y0 + d1 (x - x0) + a (x - x0)(x - x1): y' = 0 at ...
    let v = 0.5 * (x[0] + x[1]) - d1 / (2.0 * a);
    (x[0]..=x[2]).contains(&v).then_some(v)
}

/// The `c_2` of the least total cost, and whether it is at an end of the grid.
fn best_c2(cost: &[f64]) -> (f64, bool) {
    let g = &C2_GRID_KG_S;
    let j = (0..cost.len())
        .min_by(|&a, &b| cost[a].total_cmp(&cost[b]))
        .unwrap_or(0);
    if j == 0 || j + 1 == cost.len() {
        return (g[j], true);
    }
    // On ln c2, where the grid is about even and the costs about symmetric.
    let x = [g[j - 1].ln(), g[j].ln(), g[j + 1].ln()];
    let v = vertex(x, [cost[j - 1], cost[j], cost[j + 1]]);
    (v.map_or(g[j], f64::exp), false)
}

/// `v[j]` interpolated linearly at `c2` on the grid.
fn on_grid(v: &[f64], c2: f64) -> f64 {
    let g = &C2_GRID_KG_S;
    let j = g.partition_point(|&x| x <= c2).clamp(1, g.len() - 1);
    let f = (c2 - g[j - 1]) / (g[j] - g[j - 1]);
    v[j - 1] + f * (v[j] - v[j - 1])
}

/// The gauge noise's rms, psi, from the first differences of the returns' raw samples (0.3 to
/// 0.45 s after each strike's `t0`, before the next strike's).
fn noise_psi(ph_psig: &[f64], dt_s: f64, t0: &[usize]) -> f64 {
    let n = |s: f64| (s / dt_s).round() as usize;
    let (mut s2, mut m) = (0.0, 0usize);
    for (k, &i0) in t0.iter().enumerate() {
        let next = t0
            .get(k + 1)
            .map_or(usize::MAX, |&j| j.saturating_sub(n(BEFORE_NEXT_S)));
        let (a, b) = (i0 + n(0.3), (i0 + n(0.45)).min(ph_psig.len()).min(next));
        for w in ph_psig.get(a..b).unwrap_or(&[]).windows(2) {
            let d = w[1] - w[0];
            if d.is_finite() {
                s2 += d * d;
                m += 1;
            }
        }
    }
    if m == 0 {
        return 0.0;
    }
    (s2 / m as f64 / 2.0).sqrt()
}

/// Fit the hammer gauge's zero and `c_2` to the returns after the strikes starting at samples
/// `t0` of `ph_psig` (psig as read, sampled every `dt_s`); with `c2_known`, the zero at that
/// `c_2` (reported as the `c_2` estimate, uncertainty 0). `None` when fewer than
/// [`MIN_RETURNS`] returns can be fitted.
pub fn fit(
    ph_psig: &[f64],
    dt_s: f64,
    t0: &[usize],
    templates: &Templates,
    c2_known: Option<f64>,
) -> Option<Calibration> {
    let g = C2_GRID_KG_S.len();
    let best = |cost: &[f64]| match c2_known {
        Some(c) => (c, false),
        None => best_c2(cost),
    };
    let nearest = |c2: f64| {
        (0..g)
            .min_by(|&a, &b| {
                (C2_GRID_KG_S[a] - c2)
                    .abs()
                    .total_cmp(&(C2_GRID_KG_S[b] - c2).abs())
            })
            .unwrap_or(0)
    };
    // Each return on its own, every template.
    let (rs, mut fits): (Vec<Return>, Vec<Vec<Fit>>) = returns(ph_psig, dt_s, t0)
        .into_par_iter()
        .filter_map(|r| fit_templates(&r, templates, None).map(|f| (r, f)))
        .unzip();
    if fits.len() < MIN_RETURNS {
        return None;
    }
    let totals = |fits: &[Vec<Fit>]| -> Vec<f64> {
        (0..g)
            .map(|j| fits.iter().map(|f| f[j].cost).sum())
            .collect()
    };
    // Returns the model does not describe (a strike that left the hammer short of the bit, a
    // disturbance) are dropped: those whose mean square residual at this first fit exceeds
    // OUTLIER_RATIO times the median's.
    let j0 = nearest(best(&totals(&fits)).0);
    // The shifts and residuals at j0 from a search over all the shifts (which the middle
    // template's fits have already).
    if j0 != g / 2 {
        fits.par_iter_mut().zip(&rs).for_each(|(f, r)| {
            if let Some(e) = fit_return(r, &templates.curves[j0], None) {
                f[j0] = e;
            }
        });
    }
    let ms = |f: &[Fit]| f[j0].cost / f[j0].samples.max(1) as f64;
    let mut sorted: Vec<f64> = fits.iter().map(|f| ms(f)).collect();
    sorted.sort_by(f64::total_cmp);
    // (At least 0.01 psi rms: returns alike to the last digit are all kept.)
    let limit = (OUTLIER_RATIO * sorted[sorted.len() / 2]).max(1e-4);
    let all = fits.len();
    let kept: Vec<(Return, f64)> = rs
        .into_iter()
        .zip(&fits)
        .filter(|(_, f)| ms(f) <= limit)
        .map(|(r, f)| (r, f[j0].shift_s))
        .collect();
    let n = kept.len();
    if n < MIN_RETURNS {
        return None;
    }
    // The returns stacked on their lift-offs (from the first fit) and averaged: the templates
    // are fitted to the mean return, whose noise is the gauge's over sqrt(n). A noisy gauge
    // fitted return by return pulls c2 up (0.4 psi rms at 1 kHz: +30 %).
    let dt_f = 1.0 / FIT_RATE_HZ;
    let span = PRE_S + POST_S + 2.0 * STACK_MARGIN_S;
    let m = (span / dt_f).floor() as usize + 1;
    let grid: Vec<f64> = (0..m)
        .map(|i| STACK_LIFT_OFF_S - PRE_S - STACK_MARGIN_S + i as f64 * dt_f)
        .collect();
    let on_stack: Vec<Vec<f64>> = kept
        .iter()
        .map(|(r, shift)| {
            grid.iter()
                .map(|&t| interpolate(&r.t_s, &r.p_psig, t - STACK_LIFT_OFF_S + shift))
                .collect()
        })
        .collect();
    // Returns too short for the whole stack window are left out of it.
    let full: Vec<&Vec<f64>> = on_stack
        .iter()
        .filter(|v| v.iter().all(|x| x.is_finite()))
        .collect();
    let n = full.len();
    if n < MIN_RETURNS {
        return None;
    }
    let sum: Vec<f64> = (0..m).map(|i| full.iter().map(|v| v[i]).sum()).collect();
    let stack_fit = |skip: Option<usize>, near: Option<&[Fit]>| -> Option<(Vec<Fit>, f64, bool)> {
        let k = if skip.is_some() { n - 1 } else { n } as f64;
        let p: Vec<f64> = (0..m)
            .map(|i| (sum[i] - skip.map_or(0.0, |s| full[s][i])) / k)
            .collect();
        let r = Return {
            t_s: grid.clone(),
            p_psig: p,
        };
        let f = fit_templates(&r, templates, near)?;
        let (c2, at_bound) = best(&f.iter().map(|e| e.cost).collect::<Vec<_>>());
        Some((f, c2, at_bound))
    };
    let (f, c2, at_bound) = stack_fit(None, None)?;
    let at =
        |f: &[Fit], c2: f64, v: fn(&Fit) -> f64| on_grid(&f.iter().map(v).collect::<Vec<_>>(), c2);
    let zero_of: fn(&Fit) -> f64 = |f| f.zero;
    let gain_of: fn(&Fit) -> f64 = |f| f.gain;
    // Jackknife over the returns.
    let jack: Vec<(f64, f64, f64)> = (0..n)
        .into_par_iter()
        .filter_map(|k| {
            let (f, c, _) = stack_fit(Some(k), Some(&f))?;
            Some((c, at(&f, c, zero_of), at(&f, c, gain_of)))
        })
        .collect();
    let jack_sd = |v: &dyn Fn(&(f64, f64, f64)) -> f64| {
        let nj = jack.len() as f64;
        let mean = jack.iter().map(v).sum::<f64>() / nj;
        ((nj - 1.0) / nj * jack.iter().map(|x| (v(x) - mean).powi(2)).sum::<f64>()).sqrt()
    };
    let j = nearest(c2);
    // The residual of one return about the stack's fit, against the gauge's noise there.
    let tpl = &templates.curves[j];
    let (mut rr, mut rn) = (0.0, 0usize);
    for (r, shift) in &kept {
        let lift = shift - STACK_LIFT_OFF_S + f[j].shift_s;
        for (t, p) in r.t_s.iter().zip(&r.p_psig) {
            let tau = t - lift;
            if (-PRE_S..=POST_S).contains(&tau) {
                let d = p - (f[j].gain * tpl.at(tau) + f[j].zero);
                rr += d * d;
                rn += 1;
            }
        }
    }
    let q = ((1.0 / dt_s) / FIT_RATE_HZ).round().max(1.0);
    Some(Calibration {
        hammer_zero_psi: Estimate {
            value: at(&f, c2, zero_of),
            sd: jack_sd(&|x| x.1),
        },
        hammer_gain: Estimate {
            value: at(&f, c2, gain_of),
            sd: jack_sd(&|x| x.2),
        },
        c2_kg_s: Estimate {
            value: c2,
            sd: jack_sd(&|x| x.0),
        },
        c2_at_bound: at_bound,
        returns: n,
        rejected: all - n,
        rms_residual_psi: (rr / rn.max(1) as f64).sqrt(),
        rms_noise_psi: noise_psi(ph_psig, dt_s, t0) / q.sqrt(),
    })
}

/// `y` at `x` by linear interpolation of the samples `(xs, ys)` (`xs` increasing); NaN outside.
fn interpolate(xs: &[f64], ys: &[f64], x: f64) -> f64 {
    let i = xs.partition_point(|&v| v <= x);
    if i == 0 || i >= xs.len() {
        return f64::NAN;
    }
    let f = (x - xs[i - 1]) / (xs[i] - xs[i - 1]);
    ys[i - 1] + f * (ys[i] - ys[i - 1])
}

/// A zero error this large (psi) is reported.
pub const ZERO_NOTE_PSI: f64 = 0.1;

/// A gain error this large is reported.
pub const GAIN_NOTE: f64 = 0.01;

/// `c_2` outside this range (kg/s) is reported as far from the load-cell calibration's 1.75.
pub const C2_PLAUSIBLE_KG_S: (f64, f64) = (1.0, 3.0);

/// What the self-calibration of a run's `files` (path, calibration) and its strikes (`normal`,
/// and `unreached` abnormal ones whose tracked hammer does not reach the bit) say about the
/// data, each with its likely cause.
pub fn diagnostics(
    files: &[(String, FileCalibration)],
    normal: usize,
    unreached: usize,
) -> Vec<String> {
    let mut out = vec![];
    for (path, c) in files {
        let Some(f) = &c.fit else {
            out.push(format!(
                "{path}: too few strike returns in its first {PREFIX_S} s to fit the hammer gauge's zero and c2 ({} strikes seen, {MIN_RETURNS} returns of at least 0.3 s needed): analysed with a zero of {} psi and c2 {} kg/s as given",
                c.strikes_seen, c.hammer_zero_psi.value, c.c2_kg_s.value
            ));
            continue;
        };
        if c.hammer_zero_psi.sd > 0.0 && c.hammer_zero_psi.value.abs() >= ZERO_NOTE_PSI {
            out.push(format!(
                "{path}: the hammer gauge reads {:+.3} ± {:.3} psi at atmosphere (fitted to {} strike returns) and this zero was subtracted (`--zero hammer=0` analyses without it)",
                c.hammer_zero_psi.value, c.hammer_zero_psi.sd, f.returns
            ));
        }
        if f.hammer_gain.value <= GAIN_RANGE.0 || f.hammer_gain.value >= GAIN_RANGE.1 {
            out.push(format!(
                "{path}: the hammer gauge's fitted gain is at the end of the range fitted ({:.2}): a bound, not a fit. A gain this far from 1 is likely a unit error (kPa read as psi reads 6.9 times the pressure, bar 0.069 times): give the unit (`--hammer NAME:kPa`, or `unit` in the manifest)",
                f.hammer_gain.value
            ));
        }
        let p_atm_psi = wip_telemetry::units::P_ATM_PA / PA_PER_PSI;
        if (f.hammer_zero_psi.value - p_atm_psi).abs() < 1.5 {
            out.push(format!(
                "{path}: the hammer gauge reads {:+.2} psi at atmosphere, about one atmosphere: absolute pressures in a gauge (psig) column? Give the unit psia (`--hammer NAME:psia`, or `unit` in the manifest)",
                f.hammer_zero_psi.value
            ));
        }
        if c.hammer_gain.sd > 0.0 && (c.hammer_gain.value - 1.0).abs() >= GAIN_NOTE {
            out.push(format!(
                "{path}: the hammer gauge reads {:.3} ± {:.3} times the pressure (fitted to {} strike returns) and this gain was divided out (`--gain hammer=1` analyses without it)",
                c.hammer_gain.value, c.hammer_gain.sd, f.returns
            ));
        }
        if c.c2_kg_s.sd > 0.0 {
            if f.c2_at_bound {
                out.push(format!(
                    "{path}: the fitted friction c2 is at the end of the range fitted ({:.2} kg/s): a bound, not a fit: the hammer's returns do not ring down like the model's (another drill, or a slow hammer gauge)",
                    c.c2_kg_s.value
                ));
            } else if !(C2_PLAUSIBLE_KG_S.0..=C2_PLAUSIBLE_KG_S.1).contains(&c.c2_kg_s.value) {
                out.push(format!(
                    "{path}: the fitted friction c2 = {:.2} ± {:.2} kg/s is far from the load-cell calibration's 1.75 kg/s: a drill with other friction (wear, lubrication) or a hammer gauge with a gain error",
                    c.c2_kg_s.value, c.c2_kg_s.sd
                ));
            }
        }
        if f.rejected * 5 > f.returns + f.rejected {
            out.push(format!(
                "{path}: {} of {} strike returns were left out of the fit as unlike the model's (a hammer short of the bit, a disturbed gauge)",
                f.rejected,
                f.returns + f.rejected
            ));
        }
        if f.misfit() {
            out.push(format!(
                "{path}: the hammer's returns after the strikes disagree with the model's ({:.3} psi rms against {:.3} psi of gauge noise): a drill unlike the paper's (spring, clearance, volumes) or a slow or clipped hammer gauge, and the energies are less certain than stated",
                f.rms_residual_psi, f.rms_noise_psi
            ));
        }
    }
    let tracked = normal + unreached;
    if tracked >= 10 && unreached * 10 > tracked {
        out.push(format!(
            "{unreached} of {tracked} strikes have a tracked hammer that does not reach the bit: a hammer gauge reading high (a zero error), or more friction than assumed"
        ));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_vertex_of_a_parabola() {
        let f = |x: f64| 3.0 * (x - 1.3).powi(2) + 2.0;
        let v = vertex([0.75, 1.25, 1.75], [f(0.75), f(1.25), f(1.75)]).unwrap();
        assert!((v - 1.3).abs() < 1e-12, "{v}");
        assert_eq!(vertex([0.0, 1.0, 2.0], [0.0, 1.0, 0.0]), None);
    }

    /// The templates' returns fitted to one of themselves, shifted and offset, give back the
    /// template's `c_2` and the offset.
    #[test]
    fn a_template_fits_itself() {
        let tpl = Templates::paper().unwrap();
        let j = 6;
        let dt = 1e-3;
        let (zero, gain, lift_s) = (0.37, 1.02, 0.16);
        // Ten strikes 0.6 s apart: the model's return around each lift-off, flat before.
        let n = 6000;
        let mut ph = vec![0.0; n];
        let t0: Vec<usize> = (0..10).map(|k| k * 600).collect();
        for &i0 in &t0 {
            for (k, p) in ph.iter_mut().enumerate().skip(i0).take(600) {
                let tau = (k - i0) as f64 * dt - lift_s;
                *p = gain * tpl.curves[j].at(tau) + zero;
            }
        }
        let cal = fit(&ph, dt, &t0, tpl, None).unwrap();
        assert!(
            (cal.c2_kg_s.value - C2_GRID_KG_S[j]).abs() < 0.05,
            "{cal:?}"
        );
        assert!((cal.hammer_zero_psi.value - zero).abs() < 0.005, "{cal:?}");
        assert!((cal.hammer_gain.value - gain).abs() < 0.002, "{cal:?}");
        assert!(!cal.c2_at_bound);
        // With c2 known, the zero at it.
        let known = fit(&ph, dt, &t0, tpl, Some(C2_GRID_KG_S[j])).unwrap();
        assert_eq!(known.c2_kg_s.value, C2_GRID_KG_S[j]);
        assert!(
            (known.hammer_zero_psi.value - zero).abs() < 1e-3,
            "{known:?}"
        );
        assert!((known.hammer_gain.value - gain).abs() < 1e-3, "{known:?}");
        // Too few returns: no fit.
        assert_eq!(fit(&ph, dt, &t0[..5], tpl, None), None);
    }
}
