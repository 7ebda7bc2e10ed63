//! A run's reduction: the files of a run, analysed anywhere and in any grouping, merge into one
//! run with its strike records and its [`RunSummary`].
//!
//! * [`FilePartial`]: what one file gives: its strikes (numbered within the file), the abnormal
//!   strikes' hammer-pressure windows that the `E|L_int` bound needs, and the counts.
//! * [`RunPartial`]: files in run order. [`RunPartial::merge`] appends, so it is associative:
//!   `(a + b) + c` and `a + (b + c)` are the same run, and analysing the files separately (on
//!   other threads or machines) and merging gives exactly the result of one invocation (tested).
//! * [`RunPartial::finish`]: the run-level steps. The abnormal `E|L_int` bound needs the mean
//!   `L_int` of the whole run's normal strikes (`eq:AbnormalStrikeLintaveCond`), so it can only
//!   be computed once every file is in.
//!
//! Summary statistics are over the strikes that have the value: `pv_t0_psig`, `t_close_s`,
//! `e_lint_j` and `e_lmax_j` over every strike; `e_p_j`, `t_hp_s` and `l_int_m` over the normal
//! ones (an abnormal strike has no `E_p` or `L_int`, and its `t_hp`, if any, is not a strike
//! time). `std` is the sample standard deviation (n − 1, MATLAB's `std`), absent below two
//! values. MSE (`eq:MSE`) needs the bit OD and the drilled depth; the penetration per impact is
//! `H_d / N_total` (`E / (MSE A)` with the run's mean energy) and the ROP is that times the
//! observed strike rate (`N_total` over the logs' duration).

use std::path::PathBuf;

use serde::{Deserialize, Serialize};
use wip_telemetry::ReadReport;

use crate::condition::ConditionReport;
use crate::record::{fill_lint_bounds, mean_l_int_m, Class, StrikeRecord, Strikes, Totals};
use crate::shoot::Hammer;
use crate::totals::{mse_mj_m3, rop_m_per_h};
use crate::{AnalyzeError, FileError};

/// What one file of a run gives.
#[derive(Debug)]
pub struct FilePartial {
    pub path: PathBuf,
    pub strikes: Strikes,
    pub rate_hz: f64,
    /// Samples analysed (gap fill included).
    pub samples: u64,
    /// Time from the first to the last sample, s (long gaps included).
    pub span_s: f64,
    pub has_load_cell: bool,
    pub read: ReadReport,
    pub conditioning: ConditionReport,
    /// Reading stopped here; everything before it was analysed.
    pub error: Option<FileError>,
    /// Times the file was read: 1 for a single pass, 2 with a first pass, more when a pass had
    /// to be repeated ([`crate::analyze_file`]); the self-calibration's read of the calibration
    /// stretch not counted.
    pub reads: u32,
    /// The self-calibration ([`crate::config::SelfCalibration`]), when it was asked for.
    pub calibration: Option<crate::selfcal::FileCalibration>,
}

/// What describes a run beyond its logs (from a manifest or the command line).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct RunInfo {
    pub id: String,
    pub simulant: Option<String>,
    pub ucs_mpa: Option<f64>,
    pub bit_od_m: Option<f64>,
    /// Drilled depth `H_d`.
    pub depth_m: Option<f64>,
    pub target_po_psig: Option<f64>,
}

impl RunInfo {
    /// A run known by its id only (no MSE without bit OD and depth).
    pub fn named(id: &str) -> Self {
        Self {
            id: id.to_string(),
            ..Default::default()
        }
    }

    /// True when the run has what its MSE needs.
    pub fn has_mse_inputs(&self) -> bool {
        self.bit_od_m.is_some() && self.depth_m.is_some()
    }
}

/// The files of a run, in run order, not yet finished.
#[derive(Debug, Default)]
pub struct RunPartial {
    pub files: Vec<FilePartial>,
}

impl From<FilePartial> for RunPartial {
    fn from(f: FilePartial) -> Self {
        Self { files: vec![f] }
    }
}

/// A finished run: its strikes (with the index of their file in `files`) and its summary.
#[derive(Debug, Clone, PartialEq)]
pub struct Run {
    pub info: RunInfo,
    /// The files analysed, as given, and each one's sample rate, Hz.
    pub files: Vec<String>,
    pub rates_hz: Vec<f64>,
    pub records: Vec<(usize, StrikeRecord)>,
    pub totals: Totals,
    pub summary: RunSummary,
}

impl RunPartial {
    /// The files of `self`, then those of `other`.
    pub fn merge(mut self, other: RunPartial) -> RunPartial {
        self.files.extend(other.files);
        self
    }

    /// The run-level steps: the abnormal `E|L_int` bounds, the totals and the summary.
    pub fn finish(self, info: &RunInfo, hammer: &Hammer) -> Result<Run, AnalyzeError> {
        self.finish_with(info, hammer, None)
    }

    /// [`Self::finish`] with the abnormal `E|L_int` bounds worked out on `pool`: exactly the
    /// same run. The bounds are one shooting per abnormal strike (a third of the strikes of the
    /// 1 kHz bench log), which would otherwise hold the end of a run on one thread.
    pub fn finish_on(
        self,
        info: &RunInfo,
        hammer: &Hammer,
        pool: &rayon::ThreadPool,
    ) -> Result<Run, AnalyzeError> {
        self.finish_with(info, hammer, Some(pool))
    }

    fn finish_with(
        self,
        info: &RunInfo,
        hammer: &Hammer,
        pool: Option<&rayon::ThreadPool>,
    ) -> Result<Run, AnalyzeError> {
        let mut files = self.files;
        let mean = mean_l_int_m(files.iter().flat_map(|f| &f.strikes.records));
        for f in &mut files {
            // Each file's bounds with the friction its strikes were tracked with.
            let h = match &f.calibration {
                Some(c) => Hammer {
                    c2_kg_s: c.c2_kg_s.value,
                    ..*hammer
                },
                None => *hammer,
            };
            fill_lint_bounds(&mut f.strikes.records, &f.strikes.windows, mean, &h, pool)?;
        }
        let n_missed = files.iter().map(|f| f.strikes.n_missed).sum();
        let calibrations: Vec<(String, crate::selfcal::FileCalibration)> = files
            .iter()
            .filter_map(|f| {
                f.calibration
                    .clone()
                    .map(|c| (f.path.display().to_string(), c))
            })
            .collect();
        let names: Vec<String> = files.iter().map(|f| f.path.display().to_string()).collect();
        // `+ 0.0`: an empty sum is -0.0.
        let duration_s = files.iter().map(|f| f.span_s).sum::<f64>() + 0.0;
        let samples = files.iter().map(|f| f.samples).sum();
        let rates: Vec<f64> = files.iter().map(|f| f.rate_hz).collect();
        let rate_hz = rates
            .iter()
            .copied()
            .reduce(f64::max)
            .filter(|_| rates.windows(2).all(|w| w[0] == w[1]));
        let records: Vec<(usize, StrikeRecord)> = files
            .into_iter()
            .enumerate()
            .flat_map(|(i, f)| f.strikes.records.into_iter().map(move |r| (i, r)))
            .collect();
        let totals = Totals::of(records.iter().map(|(_, r)| r), n_missed);
        let mut summary = RunSummary::new(
            info,
            &names,
            records.iter().map(|(_, r)| r),
            &totals,
            Span {
                duration_s,
                samples,
                rate_hz,
            },
        );
        summary.add_calibration(info, &calibrations, records.iter().map(|(_, r)| r));
        summary.add_undefined_note();
        Ok(Run {
            info: info.clone(),
            files: names,
            rates_hz: rates,
            records,
            totals,
            summary,
        })
    }
}

/// A summary value, for writing the fields generically.
#[derive(Debug, Clone, PartialEq)]
pub enum Value {
    Int(u64),
    Num(Option<f64>),
    Text(Option<String>),
}

impl From<&u64> for Value {
    fn from(v: &u64) -> Self {
        Value::Int(*v)
    }
}
impl From<&f64> for Value {
    fn from(v: &f64) -> Self {
        Value::Num(Some(*v))
    }
}
impl From<&Option<f64>> for Value {
    fn from(v: &Option<f64>) -> Self {
        Value::Num(*v)
    }
}
impl From<&String> for Value {
    fn from(v: &String) -> Self {
        Value::Text(Some(v.clone()))
    }
}
impl From<&Option<String>> for Value {
    fn from(v: &Option<String>) -> Self {
        Value::Text(v.clone())
    }
}

/// The summary struct with named fields, and the same fields listed in output order.
macro_rules! run_summary {
    ($( $(#[$doc:meta])* $name:ident : $ty:ty ),* $(,)?) => {
        /// One run's summary: one flat record, units in the field names. Written as
        /// `summary.json`, `summary.csv` and `summary.md` by `wip analyze`.
        #[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
        pub struct RunSummary {
            $( $(#[$doc])* pub $name: $ty, )*
        }

        impl RunSummary {
            /// The field names, in output order.
            pub const FIELDS: &'static [&'static str] = &[$(stringify!($name)),*];

            /// The fields with their values, in output order.
            pub fn fields(&self) -> Vec<(&'static str, Value)> {
                vec![$((stringify!($name), Value::from(&self.$name))),*]
            }
        }
    };
}

run_summary! {
    run_id: String,
    /// The files analysed, joined with `;`.
    files: String,
    simulant: Option<String>,
    ucs_mpa: Option<f64>,
    target_po_psig: Option<f64>,
    /// The logs' total span, s.
    duration_s: f64,
    samples: u64,
    /// The sample rate, when every file has the same.
    rate_hz: Option<f64>,
    n_total: u64,
    n_norm: u64,
    n_abn: u64,
    /// Detections that could not be processed (a dropout in the window, a window too short).
    n_missed: u64,
    pv_t0_psig_mean: Option<f64>,
    pv_t0_psig_min: Option<f64>,
    pv_t0_psig_max: Option<f64>,
    pv_t0_psig_std: Option<f64>,
    e_p_j_mean: Option<f64>,
    e_p_j_min: Option<f64>,
    e_p_j_max: Option<f64>,
    e_p_j_std: Option<f64>,
    e_lint_j_mean: Option<f64>,
    e_lint_j_min: Option<f64>,
    e_lint_j_max: Option<f64>,
    e_lint_j_std: Option<f64>,
    e_lmax_j_mean: Option<f64>,
    e_lmax_j_min: Option<f64>,
    e_lmax_j_max: Option<f64>,
    e_lmax_j_std: Option<f64>,
    t_hp_s_mean: Option<f64>,
    t_hp_s_min: Option<f64>,
    t_hp_s_max: Option<f64>,
    t_hp_s_std: Option<f64>,
    t_close_s_mean: Option<f64>,
    t_close_s_min: Option<f64>,
    t_close_s_max: Option<f64>,
    t_close_s_std: Option<f64>,
    l_int_m_mean: Option<f64>,
    l_int_m_min: Option<f64>,
    l_int_m_max: Option<f64>,
    l_int_m_std: Option<f64>,
    sum_norm_j: f64,
    /// Undefined (null) when every strike is abnormal: their bound needs the normal strikes'
    /// mean travel.
    sum_all_lint_j: Option<f64>,
    sum_all_lmax_j: f64,
    /// Drilled depth `H_d`, m.
    h_d_m: Option<f64>,
    bit_od_m: Option<f64>,
    mse_lint_mj_m3: Option<f64>,
    mse_lmax_mj_m3: Option<f64>,
    strike_rate_hz: Option<f64>,
    penetration_per_impact_m: Option<f64>,
    rop_m_per_h: Option<f64>,
    /// The hammer gauge zero subtracted (self-calibration; the mean over the files), psi, and
    /// its standard uncertainty.
    hammer_zero_psi: Option<f64>,
    hammer_zero_sd_psi: Option<f64>,
    /// The hammer gauge gain divided out (self-calibration; the mean over the files) and its
    /// standard uncertainty.
    hammer_gain: Option<f64>,
    hammer_gain_sd: Option<f64>,
    /// The friction `c_2` the strikes were tracked with (self-calibration; the mean over the
    /// files), kg/s, and its standard uncertainty.
    c2_kg_s: Option<f64>,
    c2_sd_kg_s: Option<f64>,
    /// Standard uncertainty of `sum_all_lint_j` from the normal strikes' `e_p_sd_j` (added
    /// linearly: their errors are shared), J.
    sum_all_lint_sd_j: Option<f64>,
    /// `mse_lint_mj_m3`'s 95 % interval, `sum_all_lint_j ± 1.96 sum_all_lint_sd_j`.
    mse_lint_lo_mj_m3: Option<f64>,
    mse_lint_hi_mj_m3: Option<f64>,
    /// What the self-calibration and the run's strikes say about the data, `; `-separated (no
    /// note holds a `; ` of its own).
    diagnostics: Option<String>,
}

/// How long a run's logs are.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Span {
    pub duration_s: f64,
    pub samples: u64,
    pub rate_hz: Option<f64>,
}

/// Mean, min, max and sample standard deviation of the finite values.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Stats {
    pub mean: Option<f64>,
    pub min: Option<f64>,
    pub max: Option<f64>,
    pub std: Option<f64>,
}

impl Stats {
    pub fn of(v: &[f64]) -> Self {
        let v: Vec<f64> = v.iter().copied().filter(|x| x.is_finite()).collect();
        if v.is_empty() {
            return Self::default();
        }
        let n = v.len() as f64;
        let mean = v.iter().sum::<f64>() / n;
        let min = v.iter().copied().fold(f64::INFINITY, f64::min);
        let max = v.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        let std = (v.len() > 1)
            .then(|| (v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt());
        Self {
            mean: Some(mean),
            min: Some(min),
            max: Some(max),
            std,
        }
    }
}

impl RunSummary {
    /// A run whose strikes are all abnormal has no `E|L_int` bound: said in the diagnostics.
    fn add_undefined_note(&mut self) {
        if self.n_norm == 0 && self.n_abn > 0 {
            let note = format!(
                "all {} strikes are abnormal: E|L_int and mse_lint_mj_m3 are undefined (the abnormal strikes' bound needs the normal strikes' mean travel). Check the channels' units and the sample rate (wip inspect), or read E|L_max",
                self.n_abn
            );
            self.diagnostics = Some(match self.diagnostics.take() {
                Some(d) => format!("{d}; {note}"),
                None => note,
            });
        }
    }

    /// The self-calibration's fields: the files' applied zeros and `c_2` (means weighted by
    /// their strikes), the run energy's uncertainty and the MSE interval, and the diagnostics.
    fn add_calibration<'a>(
        &mut self,
        info: &RunInfo,
        files: &[(String, crate::selfcal::FileCalibration)],
        records: impl Iterator<Item = &'a StrikeRecord>,
    ) {
        if files.is_empty() {
            return;
        }
        let w: Vec<f64> = files
            .iter()
            .map(|(_, c)| c.strikes_seen.max(1) as f64)
            .collect();
        let wsum: f64 = w.iter().sum();
        let mean = |f: fn(&crate::selfcal::FileCalibration) -> f64| {
            files
                .iter()
                .zip(&w)
                .map(|((_, c), w)| w * f(c))
                .sum::<f64>()
                / wsum
        };
        self.hammer_zero_psi = Some(mean(|c| c.hammer_zero_psi.value));
        self.hammer_zero_sd_psi = Some(mean(|c| c.hammer_zero_psi.sd));
        self.hammer_gain = Some(mean(|c| c.hammer_gain.value));
        self.hammer_gain_sd = Some(mean(|c| c.hammer_gain.sd));
        self.c2_kg_s = Some(mean(|c| c.c2_kg_s.value));
        self.c2_sd_kg_s = Some(mean(|c| c.c2_kg_s.sd));
        let mut sd = 0.0;
        let (mut normal, mut unreached) = (0usize, 0usize);
        for r in records {
            match r.class {
                Class::Normal => {
                    normal += 1;
                    sd += r.e_p_sd_j.unwrap_or(0.0);
                }
                Class::Abnormal => {
                    unreached +=
                        (r.reason == Some(crate::record::AbnormalReason::NoTrackedImpact)) as usize
                }
            }
        }
        self.sum_all_lint_sd_j = Some(sd);
        if let (Some(h), Some(od)) = (info.depth_m, info.bit_od_m) {
            let m = |e: f64| mse_mj_m3(e, h, od).ok();
            if self.n_norm > 0 {
                let e = self.sum_all_lint_j.unwrap_or(0.0);
                self.mse_lint_lo_mj_m3 = m((e - 1.96 * sd).max(0.0));
                self.mse_lint_hi_mj_m3 = m(e + 1.96 * sd);
            }
        }
        let notes = crate::selfcal::diagnostics(files, normal, unreached);
        self.diagnostics = (!notes.is_empty()).then(|| notes.join("; "));
    }

    /// The summary of a run from its records (in run order) and totals.
    pub fn new<'a>(
        info: &RunInfo,
        files: &[String],
        records: impl Iterator<Item = &'a StrikeRecord> + Clone,
        t: &Totals,
        span: Span,
    ) -> Self {
        let stats = |normal_only: bool, value: fn(&StrikeRecord) -> Option<f64>| {
            let v: Vec<f64> = records
                .clone()
                .filter(|r| !normal_only || r.class == Class::Normal)
                .filter_map(value)
                .collect();
            Stats::of(&v)
        };
        let pv = stats(false, |r| Some(r.pv_t0_psig));
        let ep = stats(true, |r| r.e_p_j);
        let elint = stats(false, |r| r.e_lint_j);
        let elmax = stats(false, |r| r.e_lmax_j);
        let thp = stats(true, |r| r.t_hp_s);
        let tclose = stats(false, |r| Some(r.t_close_s));
        let lint = stats(true, |r| r.l_int_m);
        let mse = |sum: f64| match (info.depth_m, info.bit_od_m) {
            (Some(h), Some(od)) => mse_mj_m3(sum, h, od).ok(),
            _ => None,
        };
        // Without a normal strike the abnormal strikes' E|L_int bound is undefined (it needs the
        // normal strikes' mean travel), and so is the MSE under it.
        let lint_defined = t.n_norm > 0 || t.n_abn == 0;
        let mse_lint = mse(t.sum_all_lint_j).filter(|_| lint_defined);
        let mse_lmax = mse(t.sum_all_lmax_j);
        let duration_s = span.duration_s;
        let rate = (duration_s > 0.0 && t.n_total > 0).then(|| t.n_total as f64 / duration_s);
        let mean_e = (t.n_total > 0).then(|| t.sum_all_lint_j / t.n_total as f64);
        let pen = match (info.depth_m, t.n_total) {
            (Some(h), n) if n > 0 && mse_lint.is_some() => Some(h / n as f64),
            _ => None,
        };
        let rop = match (mean_e, mse_lint, info.bit_od_m, rate) {
            (Some(e), Some(m), Some(od), Some(r)) => rop_m_per_h(e, m, od, r).ok(),
            _ => None,
        };
        RunSummary {
            run_id: info.id.clone(),
            files: files.join(";"),
            simulant: info.simulant.clone(),
            ucs_mpa: info.ucs_mpa,
            target_po_psig: info.target_po_psig,
            duration_s,
            samples: span.samples,
            rate_hz: span.rate_hz,
            n_total: t.n_total as u64,
            n_norm: t.n_norm as u64,
            n_abn: t.n_abn as u64,
            n_missed: t.n_missed as u64,
            pv_t0_psig_mean: pv.mean,
            pv_t0_psig_min: pv.min,
            pv_t0_psig_max: pv.max,
            pv_t0_psig_std: pv.std,
            e_p_j_mean: ep.mean,
            e_p_j_min: ep.min,
            e_p_j_max: ep.max,
            e_p_j_std: ep.std,
            e_lint_j_mean: elint.mean,
            e_lint_j_min: elint.min,
            e_lint_j_max: elint.max,
            e_lint_j_std: elint.std,
            e_lmax_j_mean: elmax.mean,
            e_lmax_j_min: elmax.min,
            e_lmax_j_max: elmax.max,
            e_lmax_j_std: elmax.std,
            t_hp_s_mean: thp.mean,
            t_hp_s_min: thp.min,
            t_hp_s_max: thp.max,
            t_hp_s_std: thp.std,
            t_close_s_mean: tclose.mean,
            t_close_s_min: tclose.min,
            t_close_s_max: tclose.max,
            t_close_s_std: tclose.std,
            l_int_m_mean: lint.mean,
            l_int_m_min: lint.min,
            l_int_m_max: lint.max,
            l_int_m_std: lint.std,
            sum_norm_j: t.sum_norm_j,
            sum_all_lint_j: lint_defined.then_some(t.sum_all_lint_j),
            sum_all_lmax_j: t.sum_all_lmax_j,
            h_d_m: info.depth_m,
            bit_od_m: info.bit_od_m,
            mse_lint_mj_m3: mse_lint,
            mse_lmax_mj_m3: mse_lmax,
            strike_rate_hz: rate,
            penetration_per_impact_m: pen,
            rop_m_per_h: rop,
            hammer_zero_psi: None,
            hammer_zero_sd_psi: None,
            hammer_gain: None,
            hammer_gain_sd: None,
            c2_kg_s: None,
            c2_sd_kg_s: None,
            sum_all_lint_sd_j: None,
            mse_lint_lo_mj_m3: None,
            mse_lint_hi_mj_m3: None,
            diagnostics: None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn statistics_by_hand() {
        let s = Stats::of(&[1.0, 2.0, 3.0, f64::NAN]);
        assert_eq!((s.mean, s.min, s.max), (Some(2.0), Some(1.0), Some(3.0)));
        assert!((s.std.unwrap() - 1.0).abs() < 1e-15, "n - 1 convention");
        assert_eq!(Stats::of(&[5.0]).std, None);
        assert_eq!(Stats::of(&[]), Stats::default());
    }

    /// A run whose strikes sum to the paper's totals gives its MSE values
    /// (`tab:rockExperiment_results_mean`, with the measured bit ODs of `tab:drillbits`).
    #[test]
    fn paper_mse_through_the_summary() {
        let runs = [
            ("2a", 5560.0, 7360.0, 0.0583, 1.41, 94.7, 125.3),
            ("2b", 2460.0, 2790.0, 0.0232, 1.68, 74.1, 84.1),
            ("3a", 8520.0, 13700.0, 0.0380, 1.41, 222.6, 357.9),
            ("3b", 6290.0, 8010.0, 0.0383, 1.68, 114.8, 146.2),
        ];
        for (id, lint, lmax, depth_m, od_in, want_lint, want_lmax) in runs {
            let info = RunInfo {
                bit_od_m: Some(od_in * 0.0254),
                depth_m: Some(depth_m),
                ..RunInfo::named(id)
            };
            let t = Totals {
                n_total: 100,
                n_norm: 60,
                n_abn: 40,
                n_missed: 0,
                sum_norm_j: 0.5 * lint,
                sum_all_lint_j: lint,
                sum_all_lmax_j: lmax,
                mean_l_int_m: None,
            };
            let span = Span {
                duration_s: 200.0,
                samples: 0,
                rate_hz: None,
            };
            let s = RunSummary::new(&info, &[], [].iter(), &t, span);
            assert!((s.mse_lint_mj_m3.unwrap() - want_lint).abs() <= 0.1, "{id}");
            assert!((s.mse_lmax_mj_m3.unwrap() - want_lmax).abs() <= 0.1, "{id}");
            assert!((s.penetration_per_impact_m.unwrap() - depth_m / 100.0).abs() < 1e-15);
            assert!((s.strike_rate_hz.unwrap() - 0.5).abs() < 1e-15);
            assert_eq!(s.fields().len(), RunSummary::FIELDS.len());
            assert_eq!(s.fields()[0], ("run_id", Value::Text(Some(id.into()))));
        }
    }
}
