//! Run summaries (SPEC §5; issue 5): one flat record per run, written as JSON, CSV and a
//! Markdown table laid out like `tab:rockExperiment_results_mean` (runs as columns).
//!
//! Statistics are over the strikes that have the value: `pv_t0_psig`, `t_close_s`, `e_lint_j`
//! and `e_lmax_j` over every strike; `e_p_j`, `t_hp_s` and `l_int_m` over the normal ones (an
//! abnormal strike has no `E_p` or `L_int`, and its `t_hp`, if any, is not a strike time). `std`
//! is the sample standard deviation (n − 1, MATLAB's `std`), absent below two values.
//!
//! MSE needs the bit OD and the drilled depth; the penetration per impact is `H_d / N_total`
//! (`E / (MSE A)` with the run's mean energy) and the ROP is that times the observed strike rate
//! (`N_total` over the logs' duration).

use wip_analyze::record::{Class, StrikeRecord, Totals};
use wip_analyze::totals::{mse_mj_m3, rop_m_per_h};

use super::manifest::RunSpec;

/// A value of the summary.
#[derive(Debug, Clone, PartialEq)]
pub enum Val {
    Int(i64),
    Num(Option<f64>),
    Text(Option<String>),
}

/// One run's summary, keys in output order.
#[derive(Debug, Clone, PartialEq)]
pub struct Summary {
    pub fields: Vec<(String, Val)>,
}

/// The quantities with mean/min/max/std, and whether they are over normal strikes only.
pub const STATS: [(&str, bool); 7] = [
    ("pv_t0_psig", false),
    ("e_p_j", true),
    ("e_lint_j", false),
    ("e_lmax_j", false),
    ("t_hp_s", true),
    ("t_close_s", false),
    ("l_int_m", true),
];

fn value(r: &StrikeRecord, key: &str) -> Option<f64> {
    match key {
        "pv_t0_psig" => Some(r.pv_t0_psig),
        "e_p_j" => r.e_p_j,
        "e_lint_j" => r.e_lint_j,
        "e_lmax_j" => r.e_lmax_j,
        "t_hp_s" => r.t_hp_s,
        "t_close_s" => Some(r.t_close_s),
        "l_int_m" => r.l_int_m,
        _ => None,
    }
}

/// (mean, min, max, std) of the finite values.
pub fn stats(v: &[f64]) -> [Option<f64>; 4] {
    let v: Vec<f64> = v.iter().copied().filter(|x| x.is_finite()).collect();
    if v.is_empty() {
        return [None; 4];
    }
    let n = v.len() as f64;
    let mean = v.iter().sum::<f64>() / n;
    let min = v.iter().copied().fold(f64::INFINITY, f64::min);
    let max = v.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let std = (v.len() > 1)
        .then(|| (v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt());
    [Some(mean), Some(min), Some(max), std]
}

/// The summary of a run from its records and totals; `duration_s` is the logs' total span.
pub fn summarise(
    spec: &RunSpec,
    files: &[String],
    records: &[StrikeRecord],
    t: &Totals,
    duration_s: f64,
) -> Summary {
    let mut f: Vec<(String, Val)> = Vec::new();
    let mut put = |k: &str, v: Val| f.push((k.to_string(), v));
    put("run_id", Val::Text(Some(spec.id.clone())));
    put("files", Val::Text(Some(files.join(";"))));
    put("simulant", Val::Text(spec.simulant.clone()));
    put("ucs_mpa", Val::Num(spec.ucs_mpa));
    put("target_po_psig", Val::Num(spec.target_po_psig));
    put("duration_s", Val::Num(Some(duration_s)));
    put("n_total", Val::Int(t.n_total as i64));
    put("n_norm", Val::Int(t.n_norm as i64));
    put("n_abn", Val::Int(t.n_abn as i64));
    put("n_missed", Val::Int(t.n_missed as i64));
    for (key, normal_only) in STATS {
        let v: Vec<f64> = records
            .iter()
            .filter(|r| !normal_only || r.class == Class::Normal)
            .filter_map(|r| value(r, key))
            .collect();
        let [mean, min, max, std] = stats(&v);
        put(&format!("{key}_mean"), Val::Num(mean));
        put(&format!("{key}_min"), Val::Num(min));
        put(&format!("{key}_max"), Val::Num(max));
        put(&format!("{key}_std"), Val::Num(std));
    }
    put("sum_norm_j", Val::Num(Some(t.sum_norm_j)));
    put("sum_all_lint_j", Val::Num(Some(t.sum_all_lint_j)));
    put("sum_all_lmax_j", Val::Num(Some(t.sum_all_lmax_j)));
    put("h_d_m", Val::Num(spec.depth_m));
    put("bit_od_m", Val::Num(spec.bit_od_m));
    let mse = |sum: f64| match (spec.depth_m, spec.bit_od_m) {
        (Some(h), Some(od)) => mse_mj_m3(sum, h, od).ok(),
        _ => None,
    };
    let (mse_lint, mse_lmax) = (mse(t.sum_all_lint_j), mse(t.sum_all_lmax_j));
    put("mse_lint_mj_m3", Val::Num(mse_lint));
    put("mse_lmax_mj_m3", Val::Num(mse_lmax));
    let rate = (duration_s > 0.0 && t.n_total > 0).then(|| t.n_total as f64 / duration_s);
    put("strike_rate_hz", Val::Num(rate));
    let mean_e = (t.n_total > 0).then(|| t.sum_all_lint_j / t.n_total as f64);
    let pen = match (spec.depth_m, t.n_total) {
        (Some(h), n) if n > 0 && mse_lint.is_some() => Some(h / n as f64),
        _ => None,
    };
    put("penetration_per_impact_m", Val::Num(pen));
    let rop = match (mean_e, mse_lint, spec.bit_od_m, rate) {
        (Some(e), Some(m), Some(od), Some(r)) => rop_m_per_h(e, m, od, r).ok(),
        _ => None,
    };
    put("rop_m_per_h", Val::Num(rop));
    Summary { fields: f }
}

impl Summary {
    /// Insert fields after `key` (at the end if it is absent).
    pub fn insert_after<const N: usize>(&mut self, key: &str, fields: [(&str, Val); N]) {
        let at = self
            .fields
            .iter()
            .position(|(k, _)| k == key)
            .map_or(self.fields.len(), |i| i + 1);
        for (k, (name, v)) in fields.into_iter().enumerate() {
            self.fields.insert(at + k, (name.to_string(), v));
        }
    }

    pub fn get(&self, key: &str) -> Option<&Val> {
        self.fields.iter().find(|(k, _)| k == key).map(|(_, v)| v)
    }

    pub fn to_json(&self) -> serde_json::Value {
        let mut m = serde_json::Map::new();
        for (k, v) in &self.fields {
            let j = match v {
                Val::Int(i) => serde_json::json!(i),
                Val::Num(Some(x)) if x.is_finite() => serde_json::json!(x),
                Val::Num(_) => serde_json::Value::Null,
                Val::Text(Some(s)) => serde_json::json!(s),
                Val::Text(None) => serde_json::Value::Null,
            };
            m.insert(k.clone(), j);
        }
        serde_json::Value::Object(m)
    }
}

/// A number for people: 4 significant digits, scientific below 1e-3.
pub fn human(x: f64) -> String {
    if x == 0.0 || !x.is_finite() {
        return format!("{x}");
    }
    let a = x.abs();
    if a < 1e-3 {
        return format!("{x:.3e}");
    }
    let digits = (3 - a.log10().floor() as i32).max(0) as usize;
    format!("{x:.digits$}")
}

/// The Markdown table: one column per run.
pub fn markdown(runs: &[Summary]) -> String {
    let mut out = String::new();
    out.push_str("| quantity |");
    for r in runs {
        let id = match r.get("run_id") {
            Some(Val::Text(Some(s))) => s.clone(),
            _ => String::new(),
        };
        out.push_str(&format!(" {id} |"));
    }
    out.push_str("\n|---|");
    out.push_str(&"---:|".repeat(runs.len()));
    out.push('\n');
    let Some(first) = runs.first() else {
        return out;
    };
    for (key, _) in first.fields.iter().skip(1) {
        out.push_str(&format!("| `{key}` |"));
        for r in runs {
            let cell = match r.get(key) {
                Some(Val::Int(i)) => i.to_string(),
                Some(Val::Num(Some(x))) => human(*x),
                Some(Val::Text(Some(s))) => s.clone(),
                _ => "–".to_string(),
            };
            out.push_str(&format!(" {cell} |"));
        }
        out.push('\n');
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn statistics_by_hand() {
        let [mean, min, max, std] = stats(&[1.0, 2.0, 3.0, f64::NAN]);
        assert_eq!((mean, min, max), (Some(2.0), Some(1.0), Some(3.0)));
        assert!((std.unwrap() - 1.0).abs() < 1e-15, "n - 1 convention");
        assert_eq!(stats(&[5.0])[3], None);
        assert_eq!(stats(&[]), [None; 4]);
        assert_eq!(human(94.71234), "94.71");
        assert_eq!(human(0.0583), "0.05830");
        assert_eq!(human(13700.0), "13700");
        assert_eq!(human(2.3e-4), "2.300e-4");
    }

    /// Issue 5: a manifest run whose strikes sum to the paper's totals gives its MSE values
    /// (`tab:rockExperiment_results_mean`, measured ODs of `tab:drillbits`), through the manifest
    /// and summary path.
    #[test]
    fn paper_mse_through_the_manifest_and_summary() {
        let d = tempfile::tempdir().unwrap();
        let m = d.path().join("paper.toml");
        let runs = [
            ("2a", 5560.0, 7360.0, "58.3mm", "1.41in", 94.7, 125.3),
            ("2b", 2460.0, 2790.0, "23.2mm", "1.68in", 74.1, 84.1),
            ("3a", 8520.0, 13700.0, "38.0mm", "1.41in", 222.6, 357.9),
            ("3b", 6290.0, 8010.0, "38.3mm", "1.68in", 114.8, 146.2),
        ];
        let mut toml = String::new();
        for (id, _, _, depth, od, _, _) in runs {
            toml += &format!(
                "[[run]]\nid = \"{id}\"\nfiles = []\nbit_od = \"{od}\"\ndepth = \"{depth}\"\n\n"
            );
        }
        std::fs::write(&m, toml).unwrap();
        let specs = super::super::manifest::read(&m).unwrap();
        for (spec, (id, lint, lmax, _, _, want_lint, want_lmax)) in specs.iter().zip(runs) {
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
            let s = summarise(spec, &[], &[], &t, 200.0);
            let num = |k: &str| match s.get(k) {
                Some(Val::Num(Some(x))) => *x,
                v => panic!("{k}: {v:?}"),
            };
            assert!((num("mse_lint_mj_m3") - want_lint).abs() <= 0.1, "{id}");
            assert!((num("mse_lmax_mj_m3") - want_lmax).abs() <= 0.1, "{id}");
            assert!(
                (num("penetration_per_impact_m") - spec.depth_m.unwrap() / 100.0).abs() < 1e-15
            );
            assert!((num("strike_rate_hz") - 0.5).abs() < 1e-15);
        }
    }
}
