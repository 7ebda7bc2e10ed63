//! Scoring a whole-log analysis against the model's truth table (shared by `accuracy.rs` and
//! `fidelity.rs`): recall and precision for strikes above 1 J, the share of the generator's
//! nominal strikes classified normal, the timing and energy errors of the strikes classified
//! normal, and the run energy of both abnormal bounds against the true total strike energy.

use std::path::Path;

use wip_analyze::condition::Log;
use wip_analyze::config::AnalysisConfig;
use wip_analyze::record::{analyze_log, Class, StrikeRecord, Totals};
use wip_analyze::shoot::Hammer;
use wip_model::{LcCase, Preset};
use wip_telemetry::table::CsvTable;
use wip_telemetry::Channels;

/// A detection belongs to a true strike when its `t0` is within 15 ms of the valve opening
/// (see `accuracy.rs`, `MATCH_S`).
pub const MATCH_S: f64 = 15e-3;

/// One row of a truth table (the columns the scoring needs).
#[derive(Debug, Clone, Copy)]
pub struct T {
    pub t0: f64,
    /// After `t0`, s: the valve's closing (NaN when not given) and the strike instant.
    pub t_close: f64,
    pub t_h: f64,
    pub e: f64,
    pub abnormal: bool,
}

pub fn truth(path: &Path) -> Vec<T> {
    let t = CsvTable::read(path).unwrap();
    let num = |c: &str| t.f64s(c).unwrap();
    let (t0, t_h, e) = (num("t0_s"), num("t_h_s"), num("e_strike_j"));
    let t_close = t
        .f64s("t_close_s")
        .unwrap_or_else(|_| vec![None; t.rows.len()]);
    let abnormal = t.strs("abnormal").unwrap();
    (0..t.rows.len())
        .map(|i| T {
            t0: t0[i].unwrap(),
            t_close: t_close[i].unwrap_or(f64::NAN),
            t_h: t_h[i].unwrap_or(f64::NAN),
            e: e[i].unwrap(),
            abnormal: abnormal[i] == "true",
        })
        .collect()
}

/// The scores of one log.
#[derive(Debug, Clone, Default)]
pub struct Score {
    pub wanted: usize,
    pub hits: usize,
    pub found: usize,
    pub true_pos: usize,
    /// True strikes (> 1 J) that follow the previous opening by less than the 0.18 s window, and
    /// how many of them were found.
    pub follow_ups: usize,
    pub follow_ups_found: usize,
    pub nominal: usize,
    pub nominal_normal: usize,
    /// |t_hp - t_h| (s) and |E_p - E|/E of the strikes classified normal that are nominal in
    /// the truth.
    pub dt: Vec<f64>,
    pub de: Vec<f64>,
    pub totals: Option<Totals>,
    pub e_true_j: f64,
    pub reasons: std::collections::BTreeMap<String, usize>,
}

fn q(v: &[f64], f: f64) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    let mut v = v.to_vec();
    v.sort_by(f64::total_cmp);
    v[((v.len() - 1) as f64 * f).round() as usize]
}

impl Score {
    #[allow(dead_code)] // the fidelity test scores one log at a time
    pub fn merge(&mut self, o: &Score) {
        self.wanted += o.wanted;
        self.hits += o.hits;
        self.found += o.found;
        self.true_pos += o.true_pos;
        self.follow_ups += o.follow_ups;
        self.follow_ups_found += o.follow_ups_found;
        self.nominal += o.nominal;
        self.nominal_normal += o.nominal_normal;
        self.dt.extend(&o.dt);
        self.de.extend(&o.de);
        self.e_true_j += o.e_true_j;
        if let Some(b) = o.totals {
            let a = self.totals.get_or_insert(Totals {
                n_total: 0,
                n_norm: 0,
                n_abn: 0,
                n_missed: 0,
                sum_norm_j: 0.0,
                sum_all_lint_j: 0.0,
                sum_all_lmax_j: 0.0,
                mean_l_int_m: None,
            });
            a.n_total += b.n_total;
            a.n_norm += b.n_norm;
            a.n_abn += b.n_abn;
            a.n_missed += b.n_missed;
            a.sum_norm_j += b.sum_norm_j;
            a.sum_all_lint_j += b.sum_all_lint_j;
            a.sum_all_lmax_j += b.sum_all_lmax_j;
        }
        for (k, v) in &o.reasons {
            *self.reasons.entry(k.clone()).or_default() += v;
        }
    }
    pub fn recall(&self) -> f64 {
        self.hits as f64 / self.wanted.max(1) as f64
    }
    pub fn precision(&self) -> f64 {
        self.true_pos as f64 / self.found.max(1) as f64
    }
    pub fn nominal_normal_share(&self) -> f64 {
        self.nominal_normal as f64 / self.nominal.max(1) as f64
    }
    pub fn dt_median(&self) -> f64 {
        q(&self.dt, 0.5)
    }
    pub fn dt_p95(&self) -> f64 {
        q(&self.dt, 0.95)
    }
    pub fn de_median(&self) -> f64 {
        q(&self.de, 0.5)
    }
    /// `sum_all_lint_j / E_true - 1` and the same for `sum_all_lmax_j`.
    pub fn run_energy_errors(&self) -> (f64, f64) {
        let t = self.totals.unwrap();
        (
            t.sum_all_lint_j / self.e_true_j - 1.0,
            t.sum_all_lmax_j / self.e_true_j - 1.0,
        )
    }
    pub fn line(&self) -> String {
        let (el, em) = self.run_energy_errors();
        format!(
            "recall {}/{} ({:.3}), precision {}/{} ({:.3}), follow-ups found {}/{}, nominal classified normal {}/{} ({:.3}), |dt_h| median {:.3} ms p95 {:.3} ms, |dE|/E median {:.2} %, run energy E|L_int {:+.1} % E|L_max {:+.1} %",
            self.hits,
            self.wanted,
            self.recall(),
            self.true_pos,
            self.found,
            self.precision(),
            self.follow_ups_found,
            self.follow_ups,
            self.nominal_normal,
            self.nominal,
            self.nominal_normal_share(),
            self.dt_median() * 1e3,
            self.dt_p95() * 1e3,
            self.de_median() * 100.0,
            el * 100.0,
            em * 100.0
        )
    }
}

/// The hammer of the telemetry scenarios (calibrated 1a).
pub fn hammer() -> Hammer {
    Hammer::from_params(&Preset::Calibrated(LcCase::A1).params()).unwrap()
}

/// Analyse `dir/name.csv` with `cfg` and score it against `dir/name_truth.csv`.
pub fn score(dir: &Path, name: &str, cfg: &AnalysisConfig) -> (Score, Vec<StrikeRecord>) {
    let log = Log::read(&dir.join(format!("{name}.csv")), &Channels::default()).unwrap();
    let truth = truth(&dir.join(format!("{name}_truth.csv")));
    let (recs, tot) = analyze_log(
        &log.pv_psig,
        &log.ph_psig,
        None,
        log.dt_s,
        0.0,
        &hammer(),
        cfg,
    )
    .unwrap();
    (score_records(&recs, tot, &truth), recs)
}

pub fn score_records(recs: &[StrikeRecord], tot: Totals, truth: &[T]) -> Score {
    // A true strike is found when a record's t0 is within MATCH_S of its valve opening or
    // while the valve is open (a slow, partial opening seen through a slow or noisy vent gauge
    // is found late), or its strike instant falls in a record's (possibly truncated) window: a
    // degraded opening that closed and reopened within a few ms is one vent drop to the
    // detector.
    let covers = |r: &StrikeRecord, t: &T| {
        (r.t0_s - t.t0).abs() <= MATCH_S
            || (t.t0..=t.t0 + t.t_close).contains(&r.t0_s)
            || (t.e > 0.0 && (r.t0_s..=r.t_se_s).contains(&(t.t0 + t.t_h)))
    };
    let mut s = Score {
        totals: Some(tot),
        e_true_j: truth.iter().map(|t| t.e).sum(),
        ..Default::default()
    };
    for (i, t) in truth.iter().enumerate() {
        if t.e <= 1.0 {
            continue;
        }
        s.wanted += 1;
        let hit = recs.iter().any(|r| covers(r, t));
        s.hits += hit as usize;
        if i > 0 && t.t0 - truth[i - 1].t0 < 0.18 {
            s.follow_ups += 1;
            s.follow_ups_found += recs.iter().any(|r| (r.t0_s - t.t0).abs() <= MATCH_S) as usize;
        }
    }
    s.found = recs.len();
    s.true_pos = recs
        .iter()
        .filter(|r| truth.iter().any(|t| covers(r, t)))
        .count();
    for r in recs {
        let Some(t) = truth.iter().find(|t| (r.t0_s - t.t0).abs() <= MATCH_S) else {
            continue;
        };
        if t.abnormal {
            continue;
        }
        s.nominal += 1;
        if r.class == Class::Normal {
            s.nominal_normal += 1;
            if let (Some(t_hp), Some(e)) = (r.t_hp_s, r.e_p_j) {
                s.dt.push((r.t0_s + t_hp - (t.t0 + t.t_h)).abs());
                s.de.push((e - t.e).abs() / t.e);
            }
        } else if let Some(why) = r.reason {
            *s.reasons.entry(why.as_str().to_string()).or_default() += 1;
        }
    }
    s
}
