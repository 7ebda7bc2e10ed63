//! The streaming driver equals the whole-array analysis exactly, whatever the block sizes, in
//! its serial and its thread-pool form, and the bounded prominence search changes no detection
//! on the committed logs.

mod common;

use common::read_log;
use proptest::prelude::*;
use wip_analyze::config::{AnalysisConfig, Norm};
use wip_analyze::detect::{detect_strikes, Detector, Part, Scales};
use wip_analyze::driver::{Driver, Exec, Pass};
use wip_analyze::record::{
    analyze_log, fill_lint_bounds, mean_l_int_m, Class, StrikeRecord, Strikes, Totals,
};
use wip_analyze::scan::ScaleScan;
use wip_analyze::shoot::Hammer;
use wip_analyze::AnalyzeError;
use wip_model::{LcCase, Preset};

fn hammer() -> Hammer {
    Hammer::from_params(&Preset::Calibrated(LcCase::A1).params()).unwrap()
}

struct Log {
    dt: f64,
    pv: Vec<f64>,
    ph: Vec<f64>,
    lc: Option<Vec<f64>>,
}

fn log(name: &str, with_lc: bool) -> Log {
    let (dt, pv, ph, lc) = read_log(name);
    Log {
        dt,
        pv,
        ph,
        lc: with_lc.then_some(lc),
    }
}

/// The blocks of a log of `n` samples whose sizes cycle through `sizes`, as index ranges.
fn blocks(n: usize, sizes: &[usize]) -> impl Iterator<Item = std::ops::Range<usize>> + '_ {
    let mut i = 0;
    sizes.iter().cycle().map_while(move |&s| {
        (i < n).then(|| {
            let j = (i + s).min(n);
            let r = i..j;
            i = j;
            r
        })
    })
}

/// Stream `log` in blocks whose sizes cycle through `sizes`; also checks every record emitted
/// early is the final one (except the abnormal `E|L_int`, which needs the run's mean).
fn stream(log: &Log, cfg: &AnalysisConfig, sizes: &[usize]) -> (Vec<StrikeRecord>, Totals) {
    let scales = (cfg.norm == Norm::Global).then(|| {
        let mut scan = ScaleScan::new(log.dt, cfg).unwrap();
        for r in blocks(log.pv.len(), sizes) {
            scan.push(&log.pv[r]).unwrap();
        }
        let streamed = scan.finish().unwrap();
        // The first pass's magnitudes equal the whole log's, bit for bit.
        let det = Detector::new(log.dt, cfg).unwrap();
        let mut whole = det.new_scales();
        let part = Part::whole(&log.pv, &log.ph, None);
        det.scan(&part, &mut whole).unwrap();
        assert_eq!(streamed.global(), whole.global());
        streamed
    });
    let mut st = Driver::new(
        log.dt,
        cfg,
        &hammer(),
        log.lc.is_some(),
        Exec::Serial,
        scales.map(|s| vec![s]),
    )
    .unwrap();
    st.start_segment(0.0).unwrap();
    let mut early = Vec::new();
    let mut max_buffered = 0;
    for r in blocks(log.pv.len(), sizes) {
        let lc = log.lc.as_ref().map(|l| &l[r.clone()]);
        let before = st.records().len();
        st.push_samples(&log.pv[r.clone()], &log.ph[r], lc).unwrap();
        early.extend_from_slice(&st.records()[before..]);
        max_buffered = max_buffered.max(st.buffered());
    }
    let (recs, totals) = finish(settled(st.finish()));
    // Early emission needs a log of several pieces (the tracking's look-back makes them longer
    // than the 50 kHz test log).
    let det = Detector::new(log.dt, cfg).unwrap();
    let pieces = log.pv.len() / (2 * (det.look_back() + det.look_ahead())).max(4096);
    if sizes.iter().all(|&s| s < log.pv.len() / 4) && pieces >= 4 {
        assert!(
            2 * early.len() > recs.len(),
            "strikes are emitted as they finish"
        );
    }
    for e in &early {
        let mut r = recs[e.strike].clone();
        if e.e_lint_j.is_none() {
            r.e_lint_j = None;
        }
        assert_eq!(&r, e);
    }
    // Bounded state: look-back, look-ahead and a piece of twice both (at least 4096 samples),
    // plus the largest block (independent of the log's length).
    let largest = (*sizes.iter().max().unwrap()).min(log.pv.len());
    let overlap = det.look_back() + det.look_ahead();
    assert!(
        max_buffered <= overlap + (2 * overlap).max(4096) + largest,
        "{max_buffered} vs {overlap}"
    );
    (recs, totals)
}

/// The run-level steps of a one-file run.
fn finish(s: Strikes) -> (Vec<StrikeRecord>, Totals) {
    let Strikes {
        mut records,
        windows,
        n_missed,
        ..
    } = s;
    let mean = mean_l_int_m(&records);
    fill_lint_bounds(&mut records, &windows, mean, &hammer(), None).unwrap();
    let totals = Totals::of(&records, n_missed);
    (records, totals)
}

/// The pool form: pass-1 scales, pieces on `threads` workers.
fn pooled(log: &Log, cfg: &AnalysisConfig, threads: usize) -> (Vec<StrikeRecord>, Totals) {
    let mut scan = ScaleScan::new(log.dt, cfg).unwrap();
    scan.push(&log.pv).unwrap();
    let scales = scan.finish().unwrap();
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap();
    let mut d = Driver::new(
        log.dt,
        cfg,
        &hammer(),
        log.lc.is_some(),
        Exec::Pool(&pool),
        Some(vec![scales]),
    )
    .unwrap();
    d.start_segment(0.0).unwrap();
    for (k, c) in log.pv.chunks(777).enumerate() {
        let r = k * 777..k * 777 + c.len();
        let lc = log.lc.as_ref().map(|l| &l[r.clone()]);
        d.push_samples(c, &log.ph[r], lc).unwrap();
    }
    finish(settled(d.finish()))
}

/// The single pass ([`Norm::Global`] without a first pass) in blocks cycling through `sizes`:
/// its records when it settles (`true`), else (`false`) those of the log analysed again under
/// the magnitudes it reports, which are the whole log's.
fn single(
    log: &Log,
    cfg: &AnalysisConfig,
    exec: Exec<'_>,
    sizes: &[usize],
) -> ((Vec<StrikeRecord>, Totals), bool) {
    let run = |scales: Option<Vec<Scales>>| -> Result<Pass<Strikes>, AnalyzeError> {
        let mut d = Driver::new(log.dt, cfg, &hammer(), log.lc.is_some(), exec, scales)?;
        // To the end: whether the magnitudes seen settle every piece.
        d.give_up_early(false);
        d.start_segment(0.0)?;
        for r in blocks(log.pv.len(), sizes) {
            let lc = log.lc.as_ref().map(|l| &l[r.clone()]);
            d.push_samples(&log.pv[r.clone()], &log.ph[r], lc)?;
        }
        d.finish()
    };
    let det = Detector::new(log.dt, cfg).unwrap();
    let mut whole = det.new_scales();
    det.scan(&Part::whole(&log.pv, &log.ph, None), &mut whole)
        .unwrap();
    // What a pass that does not settle falls back to: the log again, normalised by the
    // magnitudes found.
    let fallback = finish(settled(run(Some(vec![Scales::from_global(
        whole.global(),
    )]))));
    match run(None).unwrap() {
        Pass::Settled(s) => {
            let s = finish(s);
            assert_eq!(s, fallback, "the single pass and its fallback");
            (s, true)
        }
        Pass::Rerun { magnitudes, .. } => {
            // At the end: the whole log's magnitudes.
            assert_eq!(magnitudes, Some(whole.global()));
            let again = settled(run(Some(vec![Scales::from_global(whole.global())])));
            (finish(again), false)
        }
    }
}

fn check_all_sizes(name: &str, with_lc: bool, cfg: &AnalysisConfig) {
    let l = log(name, with_lc);
    let whole = analyze_log(&l.pv, &l.ph, l.lc.as_deref(), l.dt, 0.0, &hammer(), cfg).unwrap();
    assert!(whole.0.len() >= 6, "{name}: {} strikes", whole.0.len());
    for sizes in [
        &[1usize][..],
        &[7],
        &[1000],
        &[l.pv.len()],
        &[3, 1, 4096, 59],
    ] {
        let s = stream(&l, cfg, sizes);
        assert_eq!(s.0, whole.0, "{name} blocks {sizes:?}");
        assert_eq!(s.1, whole.1, "{name} blocks {sizes:?}");
    }
    for threads in [1, 2, 3] {
        let p = pooled(&l, cfg, threads);
        assert_eq!(p.0, whole.0, "{name} pool of {threads}");
        assert_eq!(p.1, whole.1, "{name} pool of {threads}");
    }
    if cfg.norm != Norm::Global {
        return;
    }
    let mut settled = Vec::new();
    for sizes in [&[1000usize][..], &[l.pv.len()], &[3, 1, 4096, 59]] {
        let (s, ok) = single(&l, cfg, Exec::Serial, sizes);
        assert_eq!(s, whole, "{name} single pass, blocks {sizes:?}");
        settled.push(ok);
    }
    for threads in [1, 2, 3] {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        let (s, ok) = single(&l, cfg, Exec::Pool(&pool), &[777]);
        assert_eq!(s, whole, "{name} single pass, pool of {threads}");
        settled.push(ok);
    }
    eprintln!("{name}: single pass settled {settled:?}");
}

#[test]
fn stream_equals_whole_array_rock1k() {
    check_all_sizes("rock1k", false, &AnalysisConfig::default());
}

#[test]
fn stream_equals_whole_array_lc50k_with_load_cell() {
    check_all_sizes("lc50k", true, &AnalysisConfig::default());
}

/// Tracking reaches a second before each strike: pieces and pools that start inside that
/// look-back must give the same records as the whole array.
#[test]
fn stream_equals_whole_array_with_tracking() {
    let cfg = AnalysisConfig::tracking();
    check_all_sizes("rock1k", false, &cfg);
    check_all_sizes("lc50k", true, &cfg);
    // With a calibration's uncertainties, as `analyze_file` sets them: the per-strike energy
    // uncertainties too.
    let calibrated = AnalysisConfig {
        hammer_zero_sd_psi: 0.02,
        hammer_gain_sd: 0.01,
        c2_sd_kg_s: 0.05,
        ..cfg
    };
    check_all_sizes("rock1k", false, &calibrated);
    let l = log("rock1k", false);
    let (recs, _) = analyze_log(&l.pv, &l.ph, None, l.dt, 0.0, &hammer(), &cfg).unwrap();
    assert!(recs.iter().filter(|r| r.class == Class::Normal).count() * 10 >= recs.len() * 9);
}

#[test]
fn stream_equals_whole_array_trailing_norm() {
    let cfg = AnalysisConfig {
        norm: Norm::Trailing { window_s: 30.0 },
        ..Default::default()
    };
    check_all_sizes("rock1k", false, &cfg);
    // The trailing window finds the same strikes as the global one on this log.
    let l = log("rock1k", false);
    let g = detect_strikes(&l.pv, &l.ph, l.dt, &AnalysisConfig::default()).unwrap();
    let t = detect_strikes(&l.pv, &l.ph, l.dt, &cfg).unwrap();
    assert_eq!(g, t);
}

#[test]
fn bounded_prominence_changes_nothing() {
    for name in ["rock1k", "lc50k"] {
        let l = log(name, false);
        let bounded = detect_strikes(&l.pv, &l.ph, l.dt, &AnalysisConfig::default()).unwrap();
        let unbounded = AnalysisConfig {
            prominence_half_window_s: None,
            ..Default::default()
        };
        let matlab = detect_strikes(&l.pv, &l.ph, l.dt, &unbounded).unwrap();
        assert_eq!(bounded, matlab, "{name}");
        assert!(Driver::new(l.dt, &unbounded, &hammer(), false, Exec::Serial, None).is_err());
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(12))]
    /// Any sequence of block sizes.
    #[test]
    fn any_block_sizes(sizes in proptest::collection::vec(1usize..5000, 1..8)) {
        let l = log("rock1k", false);
        let cfg = AnalysisConfig::default();
        let whole = analyze_log(&l.pv, &l.ph, None, l.dt, 0.0, &hammer(), &cfg).unwrap();
        let s = stream(&l, &cfg, &sizes);
        prop_assert_eq!(s.0, whole.0);
        prop_assert_eq!(s.1, whole.1);
    }
}

/// The live form ([`Exec::Live`], trailing normalisation, no first pass): the same records as
/// the whole array, and every strike out as soon as the detector can know it: once the samples
/// up to its `p_h` peak (at most `2 tthr` after `t0`) plus the look-ahead and one live piece have
/// been pushed. The lag is counted in samples pushed, so it does not depend on the machine.
#[test]
fn live_driver_equals_whole_array_and_emits_as_soon_as_it_can() {
    let trailing = Norm::Trailing { window_s: 30.0 };
    for (name, with_lc, cfg) in [
        (
            "rock1k",
            false,
            AnalysisConfig {
                norm: trailing,
                ..Default::default()
            },
        ),
        (
            "lc50k",
            true,
            AnalysisConfig {
                norm: trailing,
                ..Default::default()
            },
        ),
        (
            "rock1k",
            false,
            AnalysisConfig {
                norm: trailing,
                ..AnalysisConfig::tracking()
            },
        ),
    ] {
        let l = log(name, with_lc);
        let whole = analyze_log(&l.pv, &l.ph, l.lc.as_deref(), l.dt, 0.0, &hammer(), &cfg).unwrap();
        let mut d = Driver::new(l.dt, &cfg, &hammer(), with_lc, Exec::Live, None).unwrap();
        d.start_segment(0.0).unwrap();
        let block = (0.01 / l.dt) as usize; // a DAQ bridge's 10 ms packets
        let mut lags = Vec::new();
        let mut i = 0;
        while i < l.pv.len() {
            let j = (i + block).min(l.pv.len());
            let lc = l.lc.as_ref().map(|x| &x[i..j]);
            let before = d.records().len();
            d.push_samples(&l.pv[i..j], &l.ph[i..j], lc).unwrap();
            for r in &d.records()[before..] {
                lags.push(j as f64 * l.dt - r.t0_s);
            }
            i = j;
        }
        let (recs, totals) = finish(settled(d.finish()));
        assert_eq!(recs, whole.0, "{name}");
        assert_eq!(totals, whole.1, "{name}");
        // Strikes finished only by the end of the log have no live lag.
        assert!(
            lags.len() + 2 >= recs.len(),
            "{name}: {} of {}",
            lags.len(),
            recs.len()
        );
        let det = Detector::new(l.dt, &cfg).unwrap();
        let piece = (wip_analyze::driver::LIVE_PIECE_S / l.dt).round();
        let bound = 2.0 * cfg.max_pair_gap_s
            + cfg.pair_slack_s
            + (det.look_ahead() as f64 + piece + block as f64) * l.dt;
        lags.sort_by(f64::total_cmp);
        let (median, max) = (lags[lags.len() / 2], lags[lags.len() - 1]);
        eprintln!(
            "{name}: live lag after t0, median {median:.3} s, max {max:.3} s (bound {bound:.3} s; look-ahead {:.3} s)",
            det.look_ahead() as f64 * l.dt
        );
        assert!(
            max <= bound,
            "{name}: a strike came {max} s of log after its t0"
        );
    }
}

/// The strikes of a pass that must settle (its scales given, or a trailing window).
fn settled(p: Result<Pass<Strikes>, AnalyzeError>) -> Strikes {
    p.unwrap().settled().expect("the pass settles")
}
