//! Per-strike records of a log: detection, events, shooting, classification and the abnormal
//! bounds (SPEC §4.4–4.9, §4.11), on whole arrays.
//!
//! * Normal (SPEC §4.8): events in order `t0 < t_pkh < t_hp < t_close <= t_se`, and the shooting
//!   converges with `0 <= y0` and `L_int <= L_max`. Otherwise abnormal, with the first failed
//!   condition as the reason.
//! * Normal strikes: `E|L_int = E|L_max = E_p`.
//! * Abnormal strikes (`eq:AbnormalStrikeLmaxCond`, `eq:AbnormalStrikeLintaveCond`): `E|L_max` is
//!   the energy after a travel `L_max` from `y0 = 0`; `E|L_int` after a travel of the normal
//!   strikes' mean `L_int` from `y0 = L_max - mean L_int`. Both integrate the strike's own `p_h`
//!   from `t0` to `t_se`; a hammer that never gets that far contributes 0 J. Without any normal
//!   strike in the log, `E|L_int` is undefined (`None`).

use crate::config::{AnalysisConfig, Norm};
use crate::detect::{Candidate, Detector, Held, Part, Scales};
use crate::events::strike_events;
use crate::loadcell::{load_cell_strike, tare_n, F_THR};
use crate::shoot::{energy_at_travel, shoot, Hammer};
use crate::AnalyzeError;

/// Pascal per psi.
const PA_PER_PSI: f64 = wip_model::PA_PER_PSI;

/// Normal or abnormal (SPEC §4.8).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Class {
    Normal,
    Abnormal,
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
    pub reason: Option<&'static str>,
    pub y0_m: Option<f64>,
    pub l_int_m: Option<f64>,
    pub e_p_j: Option<f64>,
    pub e_lint_j: Option<f64>,
    pub e_lmax_j: Option<f64>,
    pub e_lc_j: Option<f64>,
    pub shoot_iters: Option<usize>,
}

/// Run totals of `eq:MSE`'s numerators (SPEC §4.11).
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
}

fn analyse_one(
    det: &Detector,
    hammer: &Hammer,
    part: &Part,
    c: &Candidate,
    t_start_s: f64,
) -> Result<Analysed, AnalyzeError> {
    let dt_s = det.dt_s;
    let g0 = part.g0;
    let a = c.i0 - g0;
    let b = (c.i0 + det.window()).min(part.end() - 1) - g0;
    let (pv, ph) = (part.pv, part.ph);
    let missed = Analysed {
        cand: *c,
        record: None,
        ph_window_pa: None,
    };
    // A dropout, or a value that is not finite once in pascals (1e308 psi), in the window.
    if ph[a..=b].iter().any(|v| !(v * PA_PER_PSI).is_finite()) {
        return Ok(missed);
    }
    let Ok(ev) = strike_events(&pv[a..=b], &ph[a..=b], dt_s, det.n_filter()) else {
        return Ok(missed);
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
    };
    if let Some(f) = part.lc {
        let tare = tare_n(&f[a.saturating_sub(det.tare_len())..a]).unwrap_or(f[a]);
        if let Ok(Some(s)) = load_cell_strike(&f[a..=b], dt_s, tare, hammer.m_h_kg, F_THR) {
            rec.t_hlc_s = Some(s.i_hlc as f64 * dt_s);
            rec.e_lc_j = Some(s.e_lc_j);
        }
    }
    rec.reason = match ev.t_hp {
        None => Some("no decisive d2p_h/dt2 peak after the p_h peak"),
        Some(t_hp) if !(ev.i_pkh > 0 && (ev.i_pkh as f64) < t_hp && t_hp < ev.i_close as f64) => {
            Some("events out of order (t_pkh < t_hp < t_close fails)")
        }
        Some(t_hp) => match shoot(hammer, &ph_pa, dt_s, t_hp * dt_s) {
            Err(_) => Some("hammer pressure unusable for the shooting"),
            Ok(s) if !s.converged => Some("shooting did not converge"),
            Ok(s) if s.y0_m < 0.0 => Some("shooting gives y0 < 0"),
            Ok(s) if s.l_int_m > hammer.l_max_m => Some("shooting gives L_int > L_max"),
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
    })
}

/// Detect and analyse the strikes whose `p_h` peak lies in `own` (see [`Detector::candidates`]
/// for how far the part must reach around it). `t_start_s` is the time of the log's sample 0.
pub fn analyse_part(
    det: &mut Detector,
    hammer: &Hammer,
    part: &Part,
    own: std::ops::Range<usize>,
    t_start_s: f64,
) -> Result<Vec<Analysed>, AnalyzeError> {
    det.candidates(part, own)?
        .iter()
        .map(|c| analyse_one(det, hammer, part, c, t_start_s))
        .collect()
}

/// The run-level steps over the analysed strikes of a run's logs, fed in order: the non-overlap
/// rule, strike numbers (per file), then ([`Self::finish`]) the abnormal `E|L_int` bound (it needs
/// the mean `L_int` of the whole run's normal strikes) and the totals.
///
/// Memory: the abnormal strikes' hammer-pressure windows are held until [`Self::finish`], 8 bytes
/// per sample of the 0.18 s window (1.4 kB at 1 kHz, 72 kB at 50 kHz per abnormal strike).
#[derive(Debug, Clone, Default)]
pub struct Run {
    records: Vec<StrikeRecord>,
    /// Record index, sample period and hammer-pressure window of the abnormal strikes.
    pending: Vec<(usize, f64, Vec<f64>)>,
    last_i0: Option<usize>,
    file_start: usize,
    n_missed: usize,
}

impl Run {
    /// Take the analysed strikes of the next part of the current file; returns how many were
    /// kept.
    pub fn extend(&mut self, det: &Detector, analysed: Vec<Analysed>) -> usize {
        let before = self.records.len();
        for a in analysed {
            if !det.accept(&a.cand, &mut self.last_i0) {
                continue;
            }
            let Some(mut rec) = a.record else {
                self.n_missed += 1;
                continue;
            };
            rec.strike = self.records.len() - self.file_start;
            if let Some(w) = a.ph_window_pa {
                self.pending.push((self.records.len(), det.dt_s, w));
            }
            self.records.push(rec);
        }
        self.records.len() - before
    }

    /// The next parts start a new stretch of samples (after a long gap): new sample indices.
    pub fn next_segment(&mut self) {
        self.last_i0 = None;
    }

    /// The next parts belong to the run's next file: strike numbers start again at 0.
    pub fn next_file(&mut self) {
        self.last_i0 = None;
        self.file_start = self.records.len();
    }

    /// Strikes kept so far (abnormal ones still without `E|L_int`).
    pub fn records(&self) -> &[StrikeRecord] {
        &self.records
    }

    /// The abnormal `E|L_int` bound (it needs the normal strikes' mean `L_int`) and the totals.
    pub fn finish(mut self, hammer: &Hammer) -> Result<(Vec<StrikeRecord>, Totals), AnalyzeError> {
        let normals: Vec<f64> = self.records.iter().filter_map(|r| r.l_int_m).collect();
        let mean_l_int =
            (!normals.is_empty()).then(|| normals.iter().sum::<f64>() / normals.len() as f64);
        if let Some(m) = mean_l_int {
            for (k, dt_s, w) in &self.pending {
                self.records[*k].e_lint_j =
                    Some(energy_at_travel(hammer, w, *dt_s, hammer.l_max_m - m, m)?.unwrap_or(0.0));
            }
        }
        let records = self.records;
        let n_norm = normals.len();
        let totals = Totals {
            n_total: records.len(),
            n_norm,
            n_abn: records.len() - n_norm,
            n_missed: self.n_missed,
            sum_norm_j: records.iter().filter_map(|r| r.e_p_j).sum(),
            sum_all_lint_j: records.iter().filter_map(|r| r.e_lint_j).sum(),
            sum_all_lmax_j: records.iter().filter_map(|r| r.e_lmax_j).sum(),
            mean_l_int_m: mean_l_int,
        };
        Ok((records, totals))
    }
}

/// Analyse a log: vent and hammer pressures in psig, optional load-cell force in N, sampled every
/// `dt_s` starting at `t_start_s`.
pub fn analyze_log(
    pv: &[f64],
    ph: &[f64],
    f_lc: Option<&[f64]>,
    dt_s: f64,
    t_start_s: f64,
    hammer: &Hammer,
    cfg: &AnalysisConfig,
) -> Result<(Vec<StrikeRecord>, Totals), AnalyzeError> {
    let part = Part::whole(pv, ph, f_lc);
    let mut det = Detector::new(dt_s, cfg)?;
    if cfg.norm == Norm::Global {
        let mut s = det.new_scales();
        det.scan(&part, &mut s)?;
        det.set_global(&s);
    }
    let mut run = Run::default();
    let analysed = analyse_part(&mut det, hammer, &part, 0..pv.len(), t_start_s)?;
    run.extend(&det, analysed);
    run.finish(hammer)
}

/// The streaming analysis: feed sample blocks of any size; strikes come out once the samples
/// they depend on have arrived, and the memory held is bounded by the detector's look-back and
/// look-ahead plus the abnormal strikes' windows (kept for the run's `E|L_int` bound). The records
/// equal [`analyze_log`]'s exactly, whatever the block sizes (tested).
///
/// [`Norm::Global`] needs the whole log's magnitudes first: a first pass with [`ScaleScan`].
#[derive(Debug, Clone)]
pub struct StrikeStream {
    det: Detector,
    hammer: Hammer,
    t_start_s: f64,
    held: Held,
    /// Index in the log of the first `p_h` peak not yet owned.
    next_own: usize,
    run: Run,
}

/// Samples accumulated beyond the look-ahead before a part is analysed: twice the overlap the
/// parts share, so at most a third of the work is repeated, and at least 4096.
fn stream_chunk(det: &Detector) -> usize {
    (2 * (det.look_back() + det.look_ahead())).max(4096)
}

/// Samples the scale scan accumulates before scanning.
const SCAN_CHUNK: usize = 1 << 14;

impl StrikeStream {
    /// `global`: the first pass's scales, required for [`Norm::Global`].
    pub fn new(
        dt_s: f64,
        t_start_s: f64,
        hammer: &Hammer,
        cfg: &AnalysisConfig,
        with_load_cell: bool,
        global: Option<&Scales>,
    ) -> Result<Self, AnalyzeError> {
        if cfg.prominence_half_window_s.is_none() {
            return Err(AnalyzeError::BadSignal(
                "streaming needs a bounded prominence search (prominence_half_window_s)",
            ));
        }
        let mut det = Detector::new(dt_s, cfg)?;
        if cfg.norm == Norm::Global {
            det.set_global(global.ok_or(AnalyzeError::BadSignal(
                "global normalisation needs the first pass's scales",
            ))?);
        }
        Ok(Self {
            det,
            hammer: *hammer,
            t_start_s,
            held: Held::new(with_load_cell),
            next_own: 0,
            run: Run::default(),
        })
    }

    fn end(&self) -> usize {
        self.held.end()
    }

    /// Append a block (same length in every channel; `lc` iff built with a load cell) and
    /// return the strikes finished by it.
    pub fn push(
        &mut self,
        pv: &[f64],
        ph: &[f64],
        lc: Option<&[f64]>,
    ) -> Result<&[StrikeRecord], AnalyzeError> {
        let n = pv.len();
        if ph.len() != n
            || lc.is_some_and(|l| l.len() != n)
            || lc.is_some() != self.held.lc.is_some()
        {
            return Err(AnalyzeError::LengthMismatch {
                expected: n,
                got: ph.len(),
            });
        }
        self.held.push(pv, ph, lc);
        let before = self.run.records.len();
        let (ahead, chunk) = (self.det.look_ahead(), stream_chunk(&self.det));
        while self.end().saturating_sub(ahead) >= self.next_own + chunk {
            let own_end = self.end() - ahead;
            self.process(own_end, false)?;
        }
        Ok(&self.run.records[before..])
    }

    fn process(&mut self, own_end: usize, at_end: bool) -> Result<(), AnalyzeError> {
        let part = self.held.part(self.held.end(), at_end);
        let analysed = analyse_part(
            &mut self.det,
            &self.hammer,
            &part,
            self.next_own..own_end,
            self.t_start_s,
        )?;
        self.run.extend(&self.det, analysed);
        self.next_own = own_end;
        // Keep only the look-back before the next owned sample.
        self.held
            .forget_before(self.next_own.saturating_sub(self.det.look_back()));
        self.det.forget_before(self.held.g0);
        Ok(())
    }

    /// Samples held in the buffers now (the bounded state).
    pub fn buffered(&self) -> usize {
        self.held.pv.len()
    }

    /// The end of the log: the last strikes, the `E|L_int` bounds and the totals.
    pub fn finish(mut self) -> Result<(Vec<StrikeRecord>, Totals), AnalyzeError> {
        let end = self.end();
        if end > self.next_own || end == 0 {
            self.process(end, true)?;
        }
        self.run.finish(&self.hammer)
    }
}

/// The first pass for [`Norm::Global`]: the vent derivatives' magnitudes, block by block, with
/// the same arithmetic as the detection (so the scales equal [`analyze_log`]'s exactly).
#[derive(Debug, Clone)]
pub struct ScaleScan {
    det: Detector,
    pv: Vec<f64>,
    g_base: usize,
    scales: Scales,
}

impl ScaleScan {
    pub fn new(dt_s: f64, cfg: &AnalysisConfig) -> Result<Self, AnalyzeError> {
        let det = Detector::new(dt_s, cfg)?;
        let scales = det.new_scales();
        Ok(Self {
            det,
            pv: Vec::new(),
            g_base: 0,
            scales,
        })
    }

    pub fn push(&mut self, pv: &[f64]) -> Result<(), AnalyzeError> {
        self.pv.extend_from_slice(pv);
        let m = self.det.margin();
        if self.pv.len() >= SCAN_CHUNK + 4 * m {
            self.scan(false)?;
        }
        Ok(())
    }

    fn scan(&mut self, at_end: bool) -> Result<(), AnalyzeError> {
        let part = Part {
            pv: &self.pv,
            ph: &self.pv,
            lc: None,
            g0: self.g_base,
            at_start: self.g_base == 0,
            at_end,
        };
        self.det.scan(&part, &mut self.scales)?;
        // The next part starts 2 margins before this one's end, so their exact regions meet.
        let m = self.det.margin();
        let end = part.end();
        let keep_from = end.saturating_sub(2 * m + 1).max(self.g_base);
        self.pv.drain(..keep_from - self.g_base);
        self.g_base = keep_from;
        Ok(())
    }

    pub fn finish(mut self) -> Result<Scales, AnalyzeError> {
        // Rescanning the overlap with the last part is harmless: maxima are idempotent.
        if !self.pv.is_empty() {
            self.scan(true)?;
        }
        Ok(self.scales)
    }
}
