//! The fidelity table of `docs/fidelity.md`: every log `NAME.csv` with a `NAME_truth.csv` in
//! `WIP_FIDELITY_DIR`, scored with each analysis option. Prints only; `scripts/accuracy` and the
//! accuracy tests assert. Without `WIP_FIDELITY_DIR` the test does nothing.

use std::path::PathBuf;

use wip_analyze::config::AnalysisConfig;

mod eval;

#[test]
fn fidelity_table() {
    let Some(dir) = std::env::var_os("WIP_FIDELITY_DIR").map(PathBuf::from) else {
        return;
    };
    let mut names: Vec<String> = std::fs::read_dir(&dir)
        .unwrap()
        .filter_map(|e| {
            let n = e.ok()?.file_name().into_string().ok()?;
            let stem = n.strip_suffix("_truth.csv")?.to_string();
            dir.join(format!("{stem}.csv")).exists().then_some(stem)
        })
        .collect();
    names.sort();
    use wip_analyze::config::{Classification, Kinematics, Overlap, ThpMethod};
    let paper = AnalysisConfig::default();
    let quick = AnalysisConfig::quick_succession();
    let cfgs: Vec<(&str, AnalysisConfig)> = vec![
        ("paper", paper),
        (
            "paper+fit",
            AnalysisConfig {
                t_hp_method: ThpMethod::Fit,
                ..paper
            },
        ),
        ("quick succession", quick),
        (
            "quick succession, deriv",
            AnalysisConfig {
                t_hp_method: ThpMethod::Derivative,
                ..quick
            },
        ),
        (
            "quick succession, fit",
            AnalysisConfig {
                t_hp_method: ThpMethod::Fit,
                classification: Classification::Physics,
                ..quick
            },
        ),
        ("tracking", AnalysisConfig::tracking()),
        (
            "tracking, drop",
            AnalysisConfig {
                overlap: Overlap::Drop,
                kinematics: Kinematics::TRACKING,
                ..paper
            },
        ),
    ];
    for name in &names {
        for (label, cfg) in &cfgs {
            let (s, _) = eval::score(&dir, name, cfg);
            eprintln!("{name} [{label}]: {}", s.line());
            eprintln!("    abnormal reasons of nominal strikes: {:?}", s.reasons);
        }
    }
}

#[test]
fn dump_out_of_order() {
    let Some(dir) = std::env::var_os("WIP_DUMP").map(PathBuf::from) else {
        return;
    };
    let truth = eval::truth(&dir.join("hard1k_a25_s1_truth.csv"));
    let (_, recs) = eval::score(&dir, "hard1k_a25_s1", &AnalysisConfig::default());
    for r in recs.iter().filter(|r| r.reason.is_some()).take(25) {
        let Some(t) = truth
            .iter()
            .find(|t| (r.t0_s - t.t0).abs() <= eval::MATCH_S)
        else {
            continue;
        };
        if t.abnormal {
            continue;
        }
        eprintln!(
            "{:?} t0 {:.3} t_se-t0 {:.1} ms pkh {:.1} hp {:?} close {:.1} | true t_h {:.1} E {:.2}",
            r.reason.map(|x| x.as_str()),
            r.t0_s,
            (r.t_se_s - r.t0_s) * 1e3,
            r.t_pkh_s * 1e3,
            r.t_hp_s.map(|x| (x * 1e4).round() / 10.0),
            r.t_close_s * 1e3,
            (t.t0 + t.t_h - r.t0_s) * 1e3,
            t.e
        );
    }
}
