//! The analysis chain (detection, events, shooting) on the committed synthetic logs, measured
//! against the model's truth . Normal strikes only.

use wip_analyze::config::AnalysisConfig;
use wip_analyze::detect::detect_strikes;
use wip_analyze::events::strike_events;
use wip_analyze::filter::window_len;
use wip_analyze::shoot::{shoot, Hammer};
use wip_model::{LcCase, Preset, PA_PER_PSI};

mod common;
use common::{read_log, read_truth, Truth};

fn load(name: &str) -> (f64, Vec<f64>, Vec<f64>, Vec<Truth>) {
    let (dt, pv, ph, _) = read_log(name);
    (dt, pv, ph, read_truth(name))
}

/// A detection matches a true strike when its `t0` is within 15 ms of the true valve opening: the
/// paper valve law opens quadratically, so the vent drop becomes visible 2-8 ms after the area
/// function starts, and up to 11 ms for a degraded (slow) opening. Strikes are 0.5 s apart.
const MATCH_S: f64 = 15e-3;

/// Every strike above 1 J is found once and nothing else is found.
#[test]
fn detection_recall_and_precision() {
    let tol_s = MATCH_S;
    for name in ["lc50k", "rock1k"] {
        let (dt, pv, ph, truth) = load(name);
        let found = detect_strikes(&pv, &ph, dt, &AnalysisConfig::default()).unwrap();
        let t_found: Vec<f64> = found.iter().map(|d| d.i0 as f64 * dt).collect();
        let wanted: Vec<f64> = truth.iter().filter(|t| t.e > 1.0).map(|t| t.t0).collect();
        // A true strike is found when a detection's t0 is within the tolerance of its valve
        // opening, or its strike instant falls in a detection's window (a degraded opening that
        // closed and reopened within a few ms is one vent drop to the detector).
        let window = AnalysisConfig::default().strike_window_s;
        let covers = |f: f64, t: &Truth| {
            (f - t.t0).abs() <= tol_s || (t.e > 0.0 && (f..=f + window).contains(&(t.t0 + t.t_h)))
        };
        let hits = truth
            .iter()
            .filter(|t| t.e > 1.0 && t_found.iter().any(|&f| covers(f, t)))
            .count();
        let true_pos = t_found
            .iter()
            .filter(|&&f| truth.iter().any(|t| covers(f, t)))
            .count();
        let lag: Vec<f64> = t_found
            .iter()
            .filter_map(|f| truth.iter().map(|t| f - t.t0).find(|d| d.abs() <= tol_s))
            .collect();
        let (median, _, max) = stats(lag.clone());
        let min = lag.iter().copied().fold(f64::INFINITY, f64::min);
        eprintln!(
            "{name}: {} strikes > 1 J, found {}, recall {hits}/{}, precision {true_pos}/{}; t0 found - true: min {:.2} ms, median {:.2} ms, max {:.2} ms",
            wanted.len(),
            found.len(),
            wanted.len(),
            found.len(),
            min * 1e3,
            median * 1e3,
            max * 1e3
        );
        // Target: recall and precision >= 0.99 for strikes above 1 J.
        assert!(
            hits as f64 >= 0.99 * wanted.len() as f64,
            "{name}: missed strikes; found at {t_found:?}"
        );
        assert!(
            true_pos as f64 >= 0.99 * found.len() as f64,
            "{name}: false strikes"
        );
    }
}

/// The load-cell column (`f_load_n`) of a committed log.
fn load_f_lc(name: &str) -> Vec<f64> {
    read_log(name).3
}

/// The true strike whose valve opening is within [`MATCH_S`] of a detected `t0`.
fn truth_at(truth: &[Truth], t0: f64) -> Option<&Truth> {
    truth.iter().find(|t| (t0 - t.t0).abs() < MATCH_S)
}

/// The events of a detected strike's window.
fn events_of(
    pv: &[f64],
    ph: &[f64],
    dt: f64,
    d: &wip_analyze::detect::Detected,
) -> wip_analyze::events::Events {
    strike_events(
        &pv[d.i0..=d.i_se],
        &ph[d.i0..=d.i_se],
        dt,
        window_len(1.0 / dt),
    )
    .unwrap()
}

fn stats(mut v: Vec<f64>) -> (f64, f64, f64) {
    v.sort_by(f64::total_cmp);
    let q = |f: f64| v[((v.len() - 1) as f64 * f).round() as usize];
    (q(0.5), q(0.95), v[v.len() - 1])
}

#[test]
fn accuracy_against_model_truth() {
    let hammer = Hammer::from_params(&Preset::Calibrated(LcCase::A1).params()).unwrap();
    // (log, median |t_hp - t_h| target s, median |dE|/E target)
    for (name, t_target, e_target) in [("lc50k", 0.1e-3, 0.05), ("rock1k", 0.5e-3, 0.10)] {
        let (dt, pv, ph, truth) = load(name);
        let found = detect_strikes(&pv, &ph, dt, &AnalysisConfig::default()).unwrap();
        let (mut dts, mut des) = (vec![], vec![]);
        let mut classified_normal = 0;
        for d in &found {
            let Some(tr) = truth_at(&truth, d.i0 as f64 * dt) else {
                continue;
            };
            let ev = events_of(&pv, &ph, dt, d);
            let Some(t_hp) = ev.t_hp else { continue };
            if tr.abnormal {
                continue;
            }
            let ph_pa: Vec<f64> = ph[d.i0..=d.i_se].iter().map(|p| p * PA_PER_PSI).collect();
            let shot = shoot(&hammer, &ph_pa, dt, t_hp * dt).unwrap();
            if !shot.converged || shot.y0_m < 0.0 || shot.l_int_m > hammer.l_max_m {
                continue;
            }
            classified_normal += 1;
            dts.push(((d.i0 as f64 + t_hp) * dt - (tr.t0 + tr.t_h)).abs());
            des.push((shot.e_p_j - tr.e).abs() / tr.e);
        }
        let normal_truth = truth.iter().filter(|t| !t.abnormal).count();
        let (tm, t95, tmax) = stats(dts.clone());
        let (em, e95, emax) = stats(des.clone());
        eprintln!(
            "{name}: {} of {normal_truth} normal strikes analysed; |t_hp - t_h| median {:.3} ms, p95 {:.3} ms, max {:.3} ms; |E_p - E|/E median {:.1} %, p95 {:.1} %, max {:.1} %",
            classified_normal,
            tm * 1e3,
            t95 * 1e3,
            tmax * 1e3,
            em * 100.0,
            e95 * 100.0,
            emax * 100.0
        );
        assert!(tm <= t_target, "{name}: median |t_hp - t_h| {tm}");
        assert!(em <= e_target, "{name}: median |E_p - E|/E {em}");
    }
}

/// The load-cell method (alg:hammerStrikeTimeLC, eq:ydotLC) on the 50 kHz load-cell log with the
/// lab load cell (5 N rms noise), against the model's truth.
#[test]
fn load_cell_against_model_truth() {
    use wip_analyze::loadcell::{load_cell_strike, tare_n, F_THR};
    let f_lc = load_f_lc("lc50k");
    let (dt, pv, ph, truth) = load("lc50k");
    let found = detect_strikes(&pv, &ph, dt, &AnalysisConfig::default()).unwrap();
    let (mut dts, mut des) = (vec![], vec![]);
    for d in &found {
        let Some(tr) = truth_at(&truth, d.i0 as f64 * dt) else {
            continue;
        };
        // t0 of the integration: the model's valve opening is not observable; the load-cell
        // integral starts at the detected leading edge, where the hammer force is still ~0.
        let pre = (0.010 / dt) as usize;
        let tare = tare_n(&f_lc[d.i0.saturating_sub(pre)..d.i0]).unwrap_or(37.0);
        let Some(s) = load_cell_strike(&f_lc[d.i0..=d.i_se], dt, tare, 0.143, F_THR).unwrap()
        else {
            continue;
        };
        dts.push(((d.i0 + s.i_hlc) as f64 * dt - (tr.t0 + tr.t_h)).abs());
        des.push((s.e_lc_j - tr.e).abs() / tr.e);
    }
    let (tm, _, tmax) = stats(dts.clone());
    let (em, _, emax) = stats(des.clone());
    eprintln!(
        "lc50k load cell: {} of {} strikes; |t_hLC - t_h| median {:.3} ms, max {:.3} ms; |E_LC - E|/E median {:.1} %, max {:.1} %",
        dts.len(),
        found.len(),
        tm * 1e3,
        tmax * 1e3,
        em * 100.0,
        emax * 100.0
    );
    // The pressure method's 50 kHz targets (0.1 ms, 5 %); measured 0.027 ms and 0.6 %.
    assert_eq!(dts.len(), found.len(), "every strike seen by the load cell");
    assert!(tm <= 0.1e-3 && em <= 0.05, "median {tm} s, {em}");
}

/// Load-cell telemetry straight from the model (calibrated-1a drill at the telemetry scenarios'
/// `mdot_in = 3e-4 kg/s`, 20 cycles at 50 kHz, lab sensors on p_v, p_h and F_LC), with the model's
/// exhaust pressure as an ideal exhaust sensor: (dt, p_v, p_h, F_LC, p_e), pressures in psig.
fn model_load_cell_run() -> (f64, Vec<f64>, Vec<f64>, Vec<f64>, Vec<f64>) {
    use wip_model::sensors::{Instruments, SensorConfig};
    use wip_model::{simulate_cycles, CycleConfig, CycleInputs, Drill};
    let rate = 50_000.0;
    let mut params = Preset::Calibrated(LcCase::A1).params();
    params.mdot_in_kg_s = 3e-4;
    let p_atm = params.p_atm_pa;
    let drill = Drill::new(params).unwrap();
    let nominal = CycleInputs::nominal(&drill);
    let cfg = CycleConfig {
        n_cycles: 20,
        sample_rate_hz: Some(rate),
        ..Default::default()
    };
    let mut ins = Instruments::new(SensorConfig::default(), rate, 21);
    let (mut pv, mut ph, mut fl, mut pe) = (vec![], vec![], vec![], vec![]);
    simulate_cycles(&drill, &cfg, &mut |_| nominal, &mut |s| {
        let g = |p: f64| (p - p_atm) / PA_PER_PSI;
        let r = ins.read(s.t_s, g(s.p_v_pa), g(s.p_h_pa), 37.0 - s.f_h_n);
        pv.push(r.p_vent_psig);
        ph.push(r.p_hammer_psig);
        fl.push(r.f_load_n);
        pe.push(g(s.p_e_pa));
    })
    .unwrap();
    (1.0 / rate, pv, ph, fl, pe)
}

/// Calibration strikes of a run (its normal strikes), with or without p_e.
fn cal_strikes(
    dt: f64,
    pv: &[f64],
    ph: &[f64],
    f_lc: &[f64],
    pe: Option<&[f64]>,
    hammer: &Hammer,
) -> Vec<wip_analyze::calibrate::CalStrike> {
    wip_analyze::calibrate::calibration_strikes(
        pv,
        ph,
        f_lc,
        pe,
        dt,
        hammer,
        // Calibration on the paper's normal strikes (the physics rule also admits degraded
        // openings with a consistent strike, whose slow filling biases c2 upwards).
        &AnalysisConfig {
            classification: wip_analyze::config::Classification::Paper,
            ..AnalysisConfig::default()
        },
    )
    .unwrap()
}

/// `c2` calibration recovers the `c2` that generated the load-cell telemetry (1.75 kg/s)
/// within 10 % when the exhaust pressure is measured: 1.664 kg/s on 20 strikes (the scatter of
/// `ydot_LC - ydot_p`, 0.14 m/s, gives about ±0.09 kg/s standard error). With `p_e = p_atm` (no
/// exhaust sensor, the paper's practice) the model's exhaust back-pressure (up to 1.6 psig during
/// the stroke, 1.8 % of the hammer-pressure impulse) is absorbed into c2: 2.23 kg/s on the same
/// strikes, 2.28 kg/s on the committed 6-strike log.
#[test]
fn c2_calibration_recovers_the_generating_c2() {
    use wip_analyze::calibrate::calibrate_c2;
    let hammer = Hammer::from_params(&Preset::Calibrated(LcCase::A1).params()).unwrap();
    let (dt, pv, ph, fl, pe) = model_load_cell_run();
    let with_pe = calibrate_c2(
        &hammer,
        &cal_strikes(dt, &pv, &ph, &fl, Some(&pe), &hammer),
        dt,
    )
    .unwrap();
    let without =
        calibrate_c2(&hammer, &cal_strikes(dt, &pv, &ph, &fl, None, &hammer), dt).unwrap();
    eprintln!("c2 with a measured exhaust pressure: {with_pe:?}");
    eprintln!("c2 with p_e = p_atm: {without:?}");
    assert_eq!(with_pe.n, 20);
    assert!(
        (with_pe.c2_kg_s - 1.75).abs() <= 0.175,
        "c2 {} kg/s",
        with_pe.c2_kg_s
    );
    assert!(
        without.c2_kg_s > with_pe.c2_kg_s,
        "back-pressure read as friction"
    );
    // The committed log (no exhaust channel) gives the same biased value.
    let f_lc = load_f_lc("lc50k");
    let (dt, pv, ph, _) = load("lc50k");
    let committed = calibrate_c2(
        &hammer,
        &cal_strikes(dt, &pv, &ph, &f_lc, None, &hammer),
        dt,
    )
    .unwrap();
    eprintln!("c2 on testdata/lc50k with p_e = p_atm: {committed:?}");
    assert!(
        committed.c2_kg_s > 1.75 && committed.c2_kg_s < 2.8,
        "{}",
        committed.c2_kg_s
    );
}

/// Whole-log records on the rock log: classification against the generator's labels, and the
/// run totals' order (sum_norm <= sum_all|L_int, and the L_max bound the largest).
#[test]
fn records_and_totals_of_the_rock_log() {
    use wip_analyze::record::{analyze_log, Class};
    let (dt, pv, ph, truth) = load("rock1k");
    let hammer = Hammer::from_params(&Preset::Calibrated(LcCase::A1).params()).unwrap();
    let (recs, tot) =
        analyze_log(&pv, &ph, None, dt, 0.0, &hammer, &AnalysisConfig::default()).unwrap();
    let mut confusion = [[0usize; 2]; 2]; // [truth abnormal][classified abnormal]
    let mut rejected = std::collections::BTreeMap::<&str, Vec<f64>>::new();
    for r in &recs {
        if let (Some(t), Some(why)) = (truth_at(&truth, r.t0_s), r.reason) {
            if !t.abnormal {
                rejected.entry(why.as_str()).or_default().push(t.e);
                eprintln!(
                    "  {why}: t_pkh {:.1} ms, t_hp {:.1?} ms, t_close {:.1} ms; true t_h {:.1} ms, t_close {:.1} ms",
                    r.t_pkh_s * 1e3,
                    r.t_hp_s.map(|t| t * 1e3),
                    r.t_close_s * 1e3,
                    (t.t0 + t.t_h - r.t0_s) * 1e3,
                    (t.t0 + t.t_close - r.t0_s) * 1e3
                );
            }
        }
        let Some(t) = truth_at(&truth, r.t0_s) else {
            continue;
        };
        confusion[t.abnormal as usize][(r.class == Class::Abnormal) as usize] += 1;
    }
    eprintln!("rock1k records: {tot:?}");
    for (why, e) in &rejected {
        eprintln!(
            "nominal cycles classified abnormal: {} x {why} (true E {e:.1?} J)",
            e.len()
        );
    }
    eprintln!(
        "classification vs generator labels: normal->normal {}, normal->abnormal {}, abnormal->normal {}, abnormal->abnormal {}",
        confusion[0][0], confusion[0][1], confusion[1][0], confusion[1][1]
    );
    let above_1j = truth.iter().filter(|t| t.e > 1.0).count();
    // With strikes in quick succession split (Overlap::Split) a degraded opening's strike of
    // under 1 J before a follow-up is a record of its own: every record is a true opening.
    let opening = recs
        .iter()
        .filter(|r| truth_at(&truth, r.t0_s).is_some())
        .count();
    assert!(tot.n_total as f64 >= 0.99 * above_1j as f64 && tot.n_total <= truth.len());
    assert!(
        opening as f64 >= 0.99 * recs.len() as f64,
        "{opening} of {}",
        recs.len()
    );
    assert_eq!(tot.n_norm + tot.n_abn, tot.n_total);
    assert!(
        tot.sum_norm_j <= tot.sum_all_lint_j && tot.sum_all_lint_j <= tot.sum_all_lmax_j,
        "{tot:?}"
    );
    for r in &recs {
        assert!(
            r.e_lmax_j.is_some() && r.e_lint_j.is_some(),
            "strike {}: both bounds",
            r.strike
        );
        assert_eq!(r.class == Class::Normal, r.reason.is_none());
    }
    // Agreement with the generator's degraded-valve labels: measured 87 of 100 (53 + 34); a
    // mildly degraded opening (up to 45 % of the bore) can still give a strike with all events in
    // order, and some nominal cycles fail the shooting conditions. Asserted with a margin: 80 %.
    // The physics classification (`Classification::Physics`) calls a degraded opening normal when its strike
    // is physically consistent (measured: 16 of the 36 labelled abnormal; their E_p is then the
    // strike's energy), so the agreement with the labels is checked with the paper's rule, and
    // the default must keep at least as many nominal strikes normal (measured 55 vs 51).
    let paper = AnalysisConfig {
        classification: wip_analyze::config::Classification::Paper,
        ..AnalysisConfig::default()
    };
    let (precs, _) = analyze_log(&pv, &ph, None, dt, 0.0, &hammer, &paper).unwrap();
    let mut pc = [[0usize; 2]; 2];
    for r in &precs {
        if let Some(t) = truth_at(&truth, r.t0_s) {
            pc[t.abnormal as usize][(r.class == Class::Abnormal) as usize] += 1;
        }
    }
    eprintln!("paper classification vs generator labels: {pc:?}");
    let agree = pc[0][0] + pc[1][1];
    assert!(agree * 100 >= 80 * precs.len(), "{pc:?}");
    assert!(confusion[0][0] >= pc[0][0], "{confusion:?} vs {pc:?}");
}

mod eval;

/// The hard-case logs of `scripts/accuracy` (only in `WIP_ACCURACY_DIR`): each seed's score, then
/// the scores pooled over seeds.
type HardCases = (Vec<(String, eval::Score)>, Vec<(&'static str, eval::Score)>);

fn hard_cases() -> Option<HardCases> {
    let dir = std::path::PathBuf::from(std::env::var_os("WIP_ACCURACY_DIR")?);
    let cfg = AnalysisConfig::tracking();
    let (mut seeds, mut out) = (vec![], vec![]);
    for (label, names) in [
        (
            "1 kHz, 25 % degraded",
            &["hard1k_a25_s1", "hard1k_a25_s2", "hard1k_a25_s3"][..],
        ),
        (
            "1 kHz, 60 % degraded",
            &["hard1k_a60_s1", "hard1k_a60_s2", "hard1k_a60_s3"][..],
        ),
        ("50 kHz, 25 % degraded", &["hard50k_a25"][..]),
    ] {
        let mut pooled = eval::Score::default();
        for n in names {
            if !dir.join(format!("{n}.csv")).exists() {
                return None;
            }
            let (s, _) = eval::score(&dir, n, &cfg);
            eprintln!("{n}: {}", s.line());
            pooled.merge(&s);
            seeds.push((n.to_string(), s));
        }
        eprintln!("{label}: {}", pooled.line());
        out.push((label, pooled));
    }
    Some((seeds, out))
}

/// With [`AnalysisConfig::tracking`], strikes in quick succession are found: recall and
/// precision >= 0.99 for strikes above 1 J, follow-ups included, on the hard cases (pooled over
/// seeds; the follow-ups are 18 to 27 a seed); at 50 kHz the
/// timing and energy targets hold with it too.
#[test]
fn hard_cases_detection_and_50k_targets() {
    let Some((_, scores)) = hard_cases() else {
        return;
    };
    for (label, s) in &scores {
        assert!(s.recall() >= 0.99, "{label}: recall {}", s.recall());
        assert!(
            s.precision() >= 0.99,
            "{label}: precision {}",
            s.precision()
        );
        assert!(
            s.follow_ups_found * 100 >= 95 * s.follow_ups,
            "{label}: follow-ups {}/{}",
            s.follow_ups_found,
            s.follow_ups
        );
        if label.starts_with("50 kHz") {
            assert!(s.dt_median() <= 0.1e-3, "{label}: {}", s.dt_median());
            assert!(s.de_median() <= 0.05, "{label}: {}", s.de_median());
        }
    }
}

/// The classification and run-energy targets on the hard cases, with
/// [`AnalysisConfig::tracking`], on every seed: >= 95 % of the nominal strikes classified normal
/// and `sum_all_lint_j` within ±5 % of the true total strike energy.
#[test]
fn hard_cases_classification_and_run_energy_targets() {
    let Some((seeds, _)) = hard_cases() else {
        return;
    };
    for (label, s) in &seeds {
        let (e_lint, _) = s.run_energy_errors();
        assert!(
            s.nominal_normal_share() >= 0.95,
            "{label}: {}",
            s.nominal_normal_share()
        );
        assert!(e_lint.abs() <= 0.05, "{label}: run energy {e_lint}");
    }
}
