//! Per-strike records of a log: detection, events, shooting, classification and the abnormal
//! bounds, on whole arrays ([`analyze_log`]) and on parts of a log ([`analyze_part`]).
//!
//! * Normal: events in order `t0 < t_pkh < t_hp < t_close <= t_se`, and the shooting
//!   converges with `0 <= y0` and `L_int <= L_max`. Otherwise abnormal, with the first failed
//!   condition as the reason.
//! * Normal strikes: `E|L_int = E|L_max = E_p`.
//! * Abnormal strikes (`eq:AbnormalStrikeLmaxCond`, `eq:AbnormalStrikeLintaveCond`): `E|L_max` is
//!   the energy after a travel `L_max` from `y0 = 0`; `E|L_int` after a travel of the normal
//!   strikes' mean `L_int` from `y0 = L_max - mean L_int`. Both integrate the strike's own `p_h`
//!   from `t0` to `t_se`; a hammer that never gets that far contributes 0 J. Without any normal
//!   strike in the log, `E|L_int` is undefined (`None`).

use wip_model::PA_PER_PSI;

use crate::config::{
    AnalysisConfig, Classification, Kinematics, Norm, ThpMethod, THP_FIT_BELOW_HZ,
};
use crate::detect::{AcceptState, Candidate, Detector, Part};
use crate::events::{kink_fit, strike_events};
use crate::loadcell::{load_cell_strike, tare_n, F_THR};
use crate::shoot::{energy_at_travel, shoot, Hammer};
use crate::track::track;
use crate::windows::{AbnormalWindow, PhWindow, Spill};
use crate::AnalyzeError;

/// Normal or abnormal.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Class {
    Normal,
    Abnormal,
}

impl Class {
    /// As written in the strike table.
    pub fn as_str(self) -> &'static str {
        match self {
            Class::Normal => "normal",
            Class::Abnormal => "abnormal",
        }
    }
}

/// The first condition of a normal strike that an abnormal one fails.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[non_exhaustive]
pub enum AbnormalReason {
    /// The filtered `d2p_h/dt2` has no decisive peak after the `p_h` peak: no `t_hp`.
    NoImpactPeak,
    /// `t_pkh < t_hp < t_close` fails.
    EventsOutOfOrder,
    /// The hammer pressure cannot drive the shooting (a dropout, too short).
    UnusablePressure,
    /// `alg:y0_iterative` did not converge.
    NotConverged,
    NegativeY0,
    TravelBeyondLmax,
    /// [`Kinematics::Tracking`]: the tracked hammer does not reach the bit in the window.
    NoTrackedImpact,
}

impl AbnormalReason {
    pub const ALL: [AbnormalReason; 7] = [
        AbnormalReason::NoImpactPeak,
        AbnormalReason::EventsOutOfOrder,
        AbnormalReason::UnusablePressure,
        AbnormalReason::NotConverged,
        AbnormalReason::NegativeY0,
        AbnormalReason::TravelBeyondLmax,
        AbnormalReason::NoTrackedImpact,
    ];

    /// As written in the strike table's `reason` column.
    pub fn as_str(self) -> &'static str {
        match self {
            AbnormalReason::NoImpactPeak => "no decisive d2p_h/dt2 peak after the p_h peak",
            AbnormalReason::EventsOutOfOrder => {
                "events out of order (t_pkh < t_hp < t_close fails)"
            }
            AbnormalReason::UnusablePressure => "hammer pressure unusable for the shooting",
            AbnormalReason::NotConverged => "shooting did not converge",
            AbnormalReason::NegativeY0 => "shooting gives y0 < 0",
            AbnormalReason::TravelBeyondLmax => "shooting gives L_int > L_max",
            AbnormalReason::NoTrackedImpact => "the tracked hammer does not reach the bit",
        }
    }

    /// The reason written as `text`, if it is one.
    pub fn parse(text: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|r| r.as_str() == text)
    }
}

impl std::fmt::Display for AbnormalReason {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

/// One analysed strike. Times after `t0` unless named otherwise.
#[derive(Debug, Clone, PartialEq)]
pub struct StrikeRecord {
    pub strike: usize,
    /// `t0` and `t_se` on the log's clock.
    pub t0_s: f64,
    pub t_se_s: f64,
    pub pv_t0_psig: f64,
    pub t_pkh_s: f64,
    pub ph_peak_psig: f64,
    pub t_hp_s: Option<f64>,
    pub t_close_s: f64,
    pub t_hlc_s: Option<f64>,
    pub class: Class,
    /// Why a strike is abnormal.
    pub reason: Option<AbnormalReason>,
    pub y0_m: Option<f64>,
    pub l_int_m: Option<f64>,
    pub e_p_j: Option<f64>,
    pub e_lint_j: Option<f64>,
    pub e_lmax_j: Option<f64>,
    pub e_lc_j: Option<f64>,
    pub shoot_iters: Option<usize>,
    /// Standard uncertainty of `e_p_j` ([`Kinematics::Tracking`]): the fitted gauge zero's,
    /// gain's and `c_2`'s uncertainties carried through the strike to first order, the method's
    /// own error ([`TRACKING_MODEL_SD`]) and that of a hammer still moving at `t0`
    /// ([`UNSETTLED_SD`]).
    pub e_p_sd_j: Option<f64>,
}

/// The tracking method's own relative error on a settled strike's energy: on the robustness
/// matrix's logs (`docs/fidelity.md`) the median error of the strikes after a normal one is
/// 0.6-2.0 % with gauges of up to 0.15 psi noise and 2.9-4.4 % with 0.4 psi: 3 %.
pub const TRACKING_MODEL_SD: f64 = 0.03;

/// The relative uncertainty of a tracked energy whose hammer was still moving at `t0` (decaying
/// with the time it had been still): set on two generated logs outside the robustness matrix
/// (300 cycles, 25 % and 60 % degraded openings, seeds 525 and 560), where it brings the 95 %
/// intervals' coverage from 90.5 % and 78.8 % to 97.3 % and 96.2 %.
pub const UNSETTLED_SD: f64 = 0.10;

/// `e_p_j`'s standard uncertainty for a tracked impact of energy `e_j` over a stroke of
/// `travel_m`, with friction work `v2_dt_m2_s` per unit of `c_2`, of a hammer that had been still
/// for `still_s` at `t0`.
fn tracked_energy_sd(
    cfg: &AnalysisConfig,
    hammer: &Hammer,
    e_j: f64,
    travel_m: f64,
    v2_dt_m2_s: f64,
    still_s: f64,
) -> f64 {
    let from_c2 = v2_dt_m2_s * cfg.c2_sd_kg_s;
    let from_zero = hammer.a_h_m2 * travel_m * cfg.hammer_zero_sd_psi * PA_PER_PSI;
    // The driving work scales with the gain: E moves by about its relative error.
    let from_gain = e_j * cfg.hammer_gain_sd / cfg.hammer_gain;
    let own = TRACKING_MODEL_SD * e_j;
    // The hammer's motion from the strike before decays as exp(-t c_2 / 2 M_h).
    let tau = 2.0 * hammer.m_h_kg / hammer.c2_kg_s;
    let unsettled = UNSETTLED_SD * e_j * (-still_s / tau).exp();
    (from_c2 * from_c2
        + from_zero * from_zero
        + from_gain * from_gain
        + own * own
        + unsettled * unsettled)
        .sqrt()
}

/// Run totals of `eq:MSE`'s numerators.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Totals {
    pub n_total: usize,
    pub n_norm: usize,
    pub n_abn: usize,
    /// Detections that could not be processed (the paper's `N_missed`): the strike window has a
    /// dropout in `p_h` or is too short for the events. They are not in the records.
    pub n_missed: usize,
    pub sum_norm_j: f64,
    pub sum_all_lint_j: f64,
    pub sum_all_lmax_j: f64,
    /// Mean `L_int` of the normal strikes, the abnormal `E|L_int` bound's travel.
    pub mean_l_int_m: Option<f64>,
}

/// A strike analysed within a part, before the run-level steps.
#[derive(Debug, Clone, PartialEq)]
pub struct Analysed {
    pub cand: Candidate,
    /// Complete except `strike` (numbered when accepted) and, for an abnormal strike, `e_lint_j`
    /// (it needs the run's mean `L_int`). `None`: the detection could not be processed (a
    /// "missed" strike, counted in [`Totals::n_missed`]).
    pub record: Option<StrikeRecord>,
    /// An abnormal strike's hammer pressure from `t0` to `t_se`, gauge Pa, for `E|L_int`.
    pub ph_window_pa: Option<Vec<f64>>,
    /// When speculating, the strike its alternative candidate makes
    /// ([`crate::detect::CandidateCheck::alternative`]).
    pub alternative: Option<Box<Analysed>>,
}

/// Analyse candidate `c` over its window `c.i0 ..= c.i_se` (capped at the part's end).
fn analyze_strike(
    det: &Detector,
    hammer: &Hammer,
    part: &Part,
    c: &Candidate,
    t_start_s: f64,
) -> Result<Analysed, AnalyzeError> {
    let dt_s = det.dt_s;
    let g0 = part.g0;
    let a = c.i0 - g0;
    let b = c.i_se.min(part.end() - 1) - g0;
    let (pv, ph) = (part.pv, part.ph);
    let missed = Analysed {
        cand: *c,
        record: None,
        ph_window_pa: None,
        alternative: None,
    };
    // A dropout, or a value that is not finite once in pascals (1e308 psi), in the window.
    if ph[a..=b].iter().any(|v| !(v * PA_PER_PSI).is_finite()) {
        return Ok(missed);
    }
    let Ok(mut ev) = strike_events(&pv[a..=b], &ph[a..=b], dt_s, det.n_filter()) else {
        return Ok(missed);
    };
    let cfg = &det.cfg;
    let ms = |s: f64| s * 1e-3 / dt_s;
    // The fit's half-width: 2 ms, and at least 3 samples.
    let half = ms(2.0).max(3.0);
    let fit =
        |lo: f64, hi: f64| kink_fit(&ph[a..=b], lo.max(1.0), hi.min((b - a) as f64 - 1.0), half);
    let use_fit = match cfg.t_hp_method {
        ThpMethod::Derivative => false,
        ThpMethod::Fit => true,
        ThpMethod::Auto => 1.0 / dt_s < THP_FIT_BELOW_HZ,
    };
    // The impact comes once the hammer chamber is filled: not before p_h first reaches
    // 70 % of its peak (the filling's own start is a slope increase too).
    let filled = ph[a..=ev.i_pkh + a]
        .iter()
        .position(|&p| p - ph[a] >= 0.7 * (ev.ph_peak_psig - ph[a]))
        .unwrap_or(ev.i_pkh) as f64;
    if use_fit {
        let close = ev.i_close as f64;
        ev.t_hp = fit(filled, close + ms(15.0)).map(|f| f.0);
    }
    // The paper's order, or (physics) a re-timed impact at or before the p_h peak.
    let in_order = |t: f64| ev.i_pkh > 0 && (ev.i_pkh as f64) < t && t < ev.i_close as f64;
    if cfg.classification == Classification::Physics && !ev.t_hp.is_some_and(in_order) {
        let pk = ev.i_pkh as f64;
        if let Some((t, _)) = fit(filled, pk + ms(3.0).max(2.0)) {
            if t > 0.0 && t < ev.i_close as f64 {
                ev.t_hp = Some(t);
            }
        }
    }
    let ok_order = |t: f64| match cfg.classification {
        Classification::Paper => in_order(t),
        Classification::Physics => in_order(t) || (t > 0.0 && t < ev.i_close as f64),
    };
    let ph_pa: Vec<f64> = ph[a..=b].iter().map(|p| p * PA_PER_PSI).collect();
    let mut rec = StrikeRecord {
        strike: 0,
        t0_s: t_start_s + c.i0 as f64 * dt_s,
        t_se_s: t_start_s + (b + g0) as f64 * dt_s,
        pv_t0_psig: pv[a],
        t_pkh_s: ev.i_pkh as f64 * dt_s,
        ph_peak_psig: ev.ph_peak_psig,
        t_hp_s: ev.t_hp.map(|t| t * dt_s),
        t_close_s: ev.i_close as f64 * dt_s,
        t_hlc_s: None,
        class: Class::Abnormal,
        reason: None,
        y0_m: None,
        l_int_m: None,
        e_p_j: None,
        e_lint_j: None,
        e_lmax_j: None,
        e_lc_j: None,
        shoot_iters: None,
        e_p_sd_j: None,
    };
    if let Some(f) = part.lc {
        let tare = tare_n(&f[a.saturating_sub(det.tare_len())..a]).unwrap_or(f[a]);
        if let Ok(Some(s)) = load_cell_strike(&f[a..=b], dt_s, tare, hammer.m_h_kg, F_THR) {
            rec.t_hlc_s = Some(s.i_hlc as f64 * dt_s);
            rec.e_lc_j = Some(s.e_lc_j);
        }
    }
    rec.reason = match (cfg.kinematics, ev.t_hp) {
        (Kinematics::Tracking { exhaust, .. }, _) => {
            // From the look-back, or from the last sample the tracking cannot use.
            let lb = a.saturating_sub(det.track_len());
            debug_assert!(
                part.at_start || a >= det.track_len(),
                "part too short for tracking"
            );
            let start = ph[lb..a]
                .iter()
                .rposition(|v| !(v * PA_PER_PSI).is_finite())
                .map_or(lb, |i| lb + i + 1);
            let history: Vec<f64> = ph[start..=b].iter().map(|p| p * PA_PER_PSI).collect();
            let tr = track(hammer, exhaust, &history, dt_s, a - start);
            rec.y0_m = Some(tr.y0_m);
            match tr.impact {
                None => {
                    rec.t_hp_s = None; // no impact to time
                    Some(AbnormalReason::NoTrackedImpact)
                }
                Some(imp) => {
                    rec.class = Class::Normal;
                    rec.t_hp_s = Some(imp.t_s);
                    let travel = hammer.l_max_m - tr.y_min_m;
                    (rec.l_int_m, rec.e_p_j) = (Some(travel), Some(imp.e_j));
                    rec.e_p_sd_j = Some(tracked_energy_sd(
                        cfg,
                        hammer,
                        imp.e_j,
                        travel,
                        imp.v2_dt_m2_s,
                        tr.still_s,
                    ));
                    (rec.e_lint_j, rec.e_lmax_j) = (Some(imp.e_j), Some(imp.e_j));
                    None
                }
            }
        }
        (_, None) => Some(AbnormalReason::NoImpactPeak),
        (_, Some(t_hp)) if !ok_order(t_hp) => Some(AbnormalReason::EventsOutOfOrder),
        (_, Some(t_hp)) => match shoot(hammer, &ph_pa, dt_s, t_hp * dt_s) {
            Err(_) => Some(AbnormalReason::UnusablePressure),
            Ok(s) if !s.converged => Some(AbnormalReason::NotConverged),
            Ok(s) if s.y0_m < 0.0 => Some(AbnormalReason::NegativeY0),
            Ok(s) if s.l_int_m > hammer.l_max_m => Some(AbnormalReason::TravelBeyondLmax),
            Ok(s) => {
                rec.class = Class::Normal;
                (rec.y0_m, rec.l_int_m, rec.e_p_j, rec.shoot_iters) = (
                    Some(s.y0_m),
                    Some(s.l_int_m),
                    Some(s.e_p_j),
                    Some(s.iterations),
                );
                (rec.e_lint_j, rec.e_lmax_j) = (Some(s.e_p_j), Some(s.e_p_j));
                None
            }
        },
    };
    let mut window = None;
    if rec.class == Class::Abnormal {
        // `eq:AbnormalStrikeLmaxCond` needs nothing from the rest of the run.
        rec.e_lmax_j = energy_at_travel(hammer, &ph_pa, dt_s, 0.0, hammer.l_max_m)
            .ok()
            .map(|e| e.unwrap_or(0.0));
        window = Some(ph_pa);
    }
    Ok(Analysed {
        cand: *c,
        record: Some(rec),
        ph_window_pa: window,
        alternative: None,
    })
}

/// Detect and analyse the strikes whose `p_h` peak lies in `own` (see [`Detector::candidates`]
/// for how far the part must reach around it). `t_start_s` is the time of the log's sample 0.
pub fn analyze_part(
    det: &mut Detector,
    hammer: &Hammer,
    part: &Part,
    own: std::ops::Range<usize>,
    t_start_s: f64,
) -> Result<Vec<Analysed>, AnalyzeError> {
    let cands = det.candidates(part, own)?;
    let alternatives: Vec<Option<Candidate>> = match det.speculation() {
        Some(s) => s
            .checks
            .iter()
            .map(|c| c.alternative.as_deref().map(|a| a.0))
            .collect(),
        None => vec![None; cands.len()],
    };
    cands
        .iter()
        .zip(alternatives)
        .map(|(c, alt)| {
            let mut a = analyze_strike(det, hammer, part, c, t_start_s)?;
            if let Some(alt) = alt {
                a.alternative = Some(Box::new(analyze_strike(
                    det, hammer, part, &alt, t_start_s,
                )?));
            }
            Ok(a)
        })
        .collect()
}

/// The strikes of one file, in order: rule (5) of [`crate::detect`] applied and the strikes numbered
/// from 0; the abnormal strikes' `E|L_int` is still missing (it needs the whole run's mean
/// `L_int`: [`fill_lint_bounds`]).
///
/// Memory: the abnormal strikes' hammer-pressure windows, 8 bytes per sample of the 0.18 s
/// window (1.4 kB at 1 kHz, 72 kB at 50 kHz per abnormal strike), up to
/// [`WINDOWS_IN_MEMORY_BYTES`]; the rest wait in a temporary file.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Strikes {
    pub records: Vec<StrikeRecord>,
    pub windows: Vec<AbnormalWindow>,
    /// Detections that could not be processed (see [`Totals::n_missed`]).
    pub n_missed: usize,
    state: AcceptState,
    /// Strikes accepted and then forgotten ([`Self::forget`]); numbering goes on after them.
    forgotten: usize,
    /// Sum and count of the normal strikes' `L_int`, forgotten ones included.
    l_int_sum_m: f64,
    l_int_n: usize,
    spill: Spill,
}

/// An analysed strike waiting to be accepted, its window already kept within the strikes'
/// memory budget ([`Strikes::hold`]).
#[derive(Debug, Clone, PartialEq)]
pub struct Pending {
    pub cand: Candidate,
    pub record: Option<StrikeRecord>,
    pub window: Option<PhWindow>,
    /// [`Analysed::alternative`], held too.
    pub alternative: Option<Box<Pending>>,
}

/// An abnormal strike's window as it comes to [`Strikes::accept_each`]: as analysed, or kept
/// already ([`Strikes::hold`]).
enum Window {
    Raw(Vec<f64>),
    Kept(PhWindow),
}

impl Strikes {
    /// Take the analysed strikes of the next part of the file, in order; returns how many were
    /// kept.
    pub fn accept(&mut self, det: &Detector, analysed: Vec<Analysed>) -> usize {
        // A window is kept only for a strike the non-overlap rule accepts.
        let items = analysed
            .into_iter()
            .map(|a| (a.cand, a.record, a.ph_window_pa.map(Window::Raw)));
        self.accept_each(det, items)
    }

    /// Keep analysed strikes' windows (in memory within the budget, else in the temporary file)
    /// for a later [`Self::accept_held`].
    pub fn hold(&mut self, analysed: Vec<Analysed>) -> Vec<Pending> {
        analysed.into_iter().map(|a| self.hold_one(a)).collect()
    }

    fn hold_one(&mut self, a: Analysed) -> Pending {
        Pending {
            cand: a.cand,
            record: a.record,
            window: a.ph_window_pa.map(|w| self.spill.keep(w)),
            alternative: a.alternative.map(|b| Box::new(self.hold_one(*b))),
        }
    }

    /// [`Self::accept`] of strikes held already.
    pub fn accept_held(&mut self, det: &Detector, pending: Vec<Pending>) -> usize {
        let items = pending
            .into_iter()
            .map(|p| (p.cand, p.record, p.window.map(Window::Kept)));
        self.accept_each(det, items)
    }

    /// The non-overlap rule, the numbering and the running `L_int` over strikes in order.
    fn accept_each(
        &mut self,
        det: &Detector,
        items: impl Iterator<Item = (Candidate, Option<StrikeRecord>, Option<Window>)>,
    ) -> usize {
        let before = self.records.len();
        for (cand, record, window) in items {
            if !det.accept(&cand, &mut self.state) {
                continue;
            }
            let Some(mut rec) = record else {
                self.n_missed += 1;
                continue;
            };
            rec.strike = self.forgotten + self.records.len();
            if let Some(l) = rec.l_int_m {
                self.l_int_sum_m += l;
                self.l_int_n += 1;
            }
            if let Some(w) = window {
                let ph = match w {
                    Window::Raw(ph) => self.spill.keep(ph),
                    Window::Kept(ph) => ph,
                };
                self.windows.push(AbnormalWindow {
                    record: self.records.len(),
                    dt_s: det.dt_s,
                    ph,
                    y0_m: rec.y0_m,
                });
            }
            self.records.push(rec);
        }
        self.records.len() - before
    }

    /// The next parts start a new segment (after a long gap): new sample indices, so the
    /// non-overlap rule starts afresh.
    pub fn next_segment(&mut self) {
        self.state = AcceptState::default();
    }

    /// Drop the strikes held so far and their windows (a live consumer that has used them):
    /// memory then stays bounded however long the input. Numbering, the counts and the running
    /// mean `L_int` go on.
    pub fn forget(&mut self) {
        self.forgotten += self.records.len();
        self.records.clear();
        self.windows.clear();
        self.spill.in_memory_bytes = 0;
    }

    /// Move the abnormal windows held in memory to the spill file (where one can be made), and
    /// the later ones with them: a finished file's windows then wait for the run's mean `L_int`
    /// without holding memory, so a run of many files holds at most one file's budget.
    pub fn spill_windows(&mut self) {
        self.spill.budget = 0;
        for w in &mut self.windows {
            if let PhWindow::Memory(ph) = &mut w.ph {
                let ph = std::mem::take(ph);
                self.spill.in_memory_bytes =
                    self.spill.in_memory_bytes.saturating_sub(ph.len() * 8);
                w.ph = self.spill.keep(ph);
            }
        }
    }

    /// The mean `L_int` of every normal strike accepted so far, forgotten ones included (the
    /// travel of a provisional `E|L_int` bound).
    pub fn running_mean_l_int_m(&self) -> Option<f64> {
        (self.l_int_n > 0).then(|| self.l_int_sum_m / self.l_int_n as f64)
    }
}

/// The mean `L_int` of the normal strikes among `records`, the abnormal `E|L_int` bound's travel.
pub fn mean_l_int_m<'a>(records: impl IntoIterator<Item = &'a StrikeRecord>) -> Option<f64> {
    let normals: Vec<f64> = records.into_iter().filter_map(|r| r.l_int_m).collect();
    (!normals.is_empty()).then(|| normals.iter().sum::<f64>() / normals.len() as f64)
}

/// The `E|L_int` bound (`eq:AbnormalStrikeLintaveCond`) of one abnormal strike: the energy after
/// a travel of `mean_l_int_m` from `y0 = L_max - mean_l_int_m`; 0 J if the hammer never gets
/// that far.
///
/// Where the hammer's position at `t0` is known (tracking), the travel is at most its distance
/// to the bit, `L_max - y0` (a named deviation: the paper's bound places the hammer at the mean
/// start, which a tracked hammer resting on the bit contradicts; such a strike's bound is 0 J).
pub fn lint_bound_j(
    hammer: &Hammer,
    w: &AbnormalWindow,
    mean_l_int_m: f64,
) -> Result<f64, AnalyzeError> {
    let room_m = w
        .y0_m
        .map_or(f64::INFINITY, |y| (hammer.l_max_m - y).max(0.0));
    let m = mean_l_int_m.min(room_m);
    if m <= 0.0 {
        return Ok(0.0);
    }
    let ph_pa = w.ph.samples()?;
    Ok(energy_at_travel(hammer, &ph_pa, w.dt_s, hammer.l_max_m - m, m)?.unwrap_or(0.0))
}

/// The abnormal `E|L_int` bound of a file's strikes, given the run's mean `L_int` (without a
/// normal strike in the run it stays undefined). With a pool the bounds (one shooting each,
/// independent of the others) are worked out on it; the records get the same values either
/// way, and the first error in window order is returned.
pub fn fill_lint_bounds(
    records: &mut [StrikeRecord],
    windows: &[AbnormalWindow],
    mean_l_int_m: Option<f64>,
    hammer: &Hammer,
    pool: Option<&rayon::ThreadPool>,
) -> Result<(), AnalyzeError> {
    let Some(m) = mean_l_int_m else {
        return Ok(());
    };
    let bounds: Vec<Result<f64, AnalyzeError>> = match pool {
        Some(pool) => {
            use rayon::prelude::*;
            pool.install(|| {
                windows
                    .par_iter()
                    .map(|w| lint_bound_j(hammer, w, m))
                    .collect()
            })
        }
        None => windows.iter().map(|w| lint_bound_j(hammer, w, m)).collect(),
    };
    for (w, e) in windows.iter().zip(bounds) {
        let e = e?;
        if let Some(r) = records.get_mut(w.record) {
            r.e_lint_j = Some(e);
        }
    }
    Ok(())
}

impl Totals {
    /// The totals of a run's finished records (`n_missed` counted by the caller).
    pub fn of<'a>(
        records: impl IntoIterator<Item = &'a StrikeRecord> + Clone,
        n_missed: usize,
    ) -> Self {
        let n_total = records.clone().into_iter().count();
        let n_norm = records
            .clone()
            .into_iter()
            .filter(|r| r.l_int_m.is_some())
            .count();
        // An empty sum is -0.0 in Rust; `+ 0.0` makes it 0 (no `-0` is ever written).
        let sum = |e: fn(&StrikeRecord) -> Option<f64>| {
            records.clone().into_iter().filter_map(e).sum::<f64>() + 0.0
        };
        Totals {
            n_total,
            n_norm,
            n_abn: n_total - n_norm,
            n_missed,
            sum_norm_j: sum(|r| r.e_p_j),
            sum_all_lint_j: sum(|r| r.e_lint_j),
            sum_all_lmax_j: sum(|r| r.e_lmax_j),
            mean_l_int_m: mean_l_int_m(records),
        }
    }
}

/// Analyse a log: vent and hammer pressures in psig, optional load-cell force in N, sampled every
/// `dt_s` starting at `t_start_s`. The whole-array reference the streaming and parallel paths
/// ([`crate::driver`]) are tested against.
pub fn analyze_log(
    pv: &[f64],
    ph: &[f64],
    f_lc: Option<&[f64]>,
    dt_s: f64,
    t_start_s: f64,
    hammer: &Hammer,
    cfg: &AnalysisConfig,
) -> Result<(Vec<StrikeRecord>, Totals), AnalyzeError> {
    // The hammer gauge's zero and gain, as the conditioning corrects a file.
    let zeroed: Vec<f64>;
    let (z, g) = (cfg.hammer_zero_psi, cfg.hammer_gain);
    let ph = if z != 0.0 || g != 1.0 {
        zeroed = ph
            .iter()
            .map(|&p| crate::condition::gauge_corrected(p, z, g))
            .collect();
        &zeroed
    } else {
        ph
    };
    let part = Part::whole(pv, ph, f_lc);
    let mut det = Detector::new(dt_s, cfg)?;
    if cfg.norm == Norm::Global {
        let mut s = det.new_scales();
        det.scan(&part, &mut s)?;
        det.set_global(&s);
    }
    let mut strikes = Strikes::default();
    let analysed = analyze_part(&mut det, hammer, &part, 0..pv.len(), t_start_s)?;
    strikes.accept(&det, analysed);
    let Strikes {
        mut records,
        windows,
        n_missed,
        ..
    } = strikes;
    let mean = mean_l_int_m(&records);
    fill_lint_bounds(&mut records, &windows, mean, hammer, None)?;
    let totals = Totals::of(&records, n_missed);
    Ok((records, totals))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn windows_beyond_the_budget_are_spilled_and_read_back_bit_for_bit() {
        let mut spill = Spill {
            budget: 3 * 8,
            ..Spill::default()
        };
        let windows: Vec<Vec<f64>> = vec![
            vec![1.5, -0.0, 2.25],
            vec![f64::NAN, f64::INFINITY, -1e300, 5e-324],
            (0..9000).map(|i| i as f64 * 0.1 - 17.0).collect(),
            vec![],
            vec![42.0],
        ];
        let kept: Vec<PhWindow> = windows.iter().map(|w| spill.keep(w.clone())).collect();
        assert!(matches!(kept[0], PhWindow::Memory(_)), "within the budget");
        for (k, w) in kept.iter().zip(&windows).skip(1) {
            if cfg!(unix) && !w.is_empty() {
                assert!(matches!(k, PhWindow::Spilled { .. }), "beyond the budget");
            }
            let back = k.samples().unwrap();
            assert_eq!(back.len(), w.len());
            assert!(back.iter().zip(w).all(|(a, b)| a.to_bits() == b.to_bits()));
            assert_eq!(k, &PhWindow::Memory(w.clone()));
        }
        // A copy writes to a file of its own; both read their windows back.
        let mut copy = spill.clone();
        let a = spill.keep(vec![7.0; 10]);
        let b = copy.keep(vec![8.0; 10]);
        assert_eq!(a.samples().unwrap().as_ref(), &[7.0; 10]);
        assert_eq!(b.samples().unwrap().as_ref(), &[8.0; 10]);
        assert_eq!(kept[2].samples().unwrap().len(), 9000);
    }

    #[test]
    fn a_finished_files_windows_move_to_its_spill_file() {
        let mut strikes = Strikes::default();
        let windows: Vec<Vec<f64>> = vec![
            (0..9000).map(|i| (i as f64).sin()).collect(),
            vec![-0.0, f64::NAN, 3.5],
        ];
        for (k, w) in windows.iter().enumerate() {
            let ph = strikes.spill.keep(w.clone());
            assert!(matches!(ph, PhWindow::Memory(_)), "within the budget");
            strikes.windows.push(AbnormalWindow {
                record: k,
                dt_s: 2e-5,
                ph,
                y0_m: None,
            });
        }
        strikes.spill_windows();
        let later = strikes.spill.keep(vec![1.0; 4]);
        for (w, want) in strikes.windows.iter().zip(&windows) {
            if cfg!(unix) {
                assert!(matches!(w.ph, PhWindow::Spilled { .. }));
            }
            let back = w.ph.samples().unwrap();
            assert!(
                back.len() == want.len()
                    && back
                        .iter()
                        .zip(want)
                        .all(|(a, b)| a.to_bits() == b.to_bits())
            );
        }
        if cfg!(unix) {
            assert_eq!(strikes.spill.in_memory_bytes, 0);
            assert!(
                matches!(later, PhWindow::Spilled { .. }),
                "later windows spill too"
            );
        }
        assert_eq!(later.samples().unwrap().as_ref(), &[1.0; 4]);
    }
}
