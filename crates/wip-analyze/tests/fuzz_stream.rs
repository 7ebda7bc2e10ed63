//! Fuzzing the streaming driver: hostile sample streams (NaN runs, infinities, huge
//! values, constant stretches, spikes, steps, real strikes cut anywhere) in random block sizes.
//! Checks: no panic, and the stream equals the whole-array analysis (compared through their
//! `Debug` text, since NaN fields are not `==`). `WIP_FUZZ_SECONDS` sets the time (default 3 s).

mod common;

use std::time::Instant;

use wip_analyze::config::AnalysisConfig;
use wip_analyze::driver::{Driver, Exec};
use wip_analyze::record::{analyze_log, fill_lint_bounds, mean_l_int_m, Totals};
use wip_analyze::scan::ScaleScan;
use wip_analyze::shoot::Hammer;
use wip_model::rng::Rng;
use wip_model::{LcCase, Preset};

fn pick(rng: &mut Rng, n: usize) -> usize {
    (rng.next_u64() % n.max(1) as u64) as usize
}

fn hostile(rng: &mut Rng, base: &[f64]) -> Vec<f64> {
    let n = 200 + pick(rng, base.len() - 200);
    let start = pick(rng, base.len() - n);
    let mut x = base[start..start + n].to_vec();
    for _ in 0..pick(rng, 6) {
        let i = pick(rng, x.len());
        let len = (pick(rng, 400) + 1).min(x.len() - i);
        let v = match pick(rng, 8) {
            0 => f64::NAN,
            1 => f64::INFINITY,
            2 => -1e300,
            3 => 1e300,
            4 => 0.0,
            5 => x[i],
            6 => f64::from_bits(rng.next_u64()),
            _ => x[i] + 50.0 * (rng.uniform() - 0.5),
        };
        for s in &mut x[i..i + len] {
            *s = v;
        }
    }
    x
}

#[test]
fn fuzz_streaming_detector() {
    let secs: f64 = std::env::var("WIP_FUZZ_SECONDS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(3.0);
    let (dt, pv, ph, _) = common::read_log("rock1k");
    let hammer = Hammer::from_params(&Preset::Calibrated(LcCase::A1).params()).unwrap();
    let cfg = AnalysisConfig::default();
    let mut rng = Rng::new(11);
    let (start, mut execs, mut strikes) = (Instant::now(), 0u64, 0usize);
    while start.elapsed().as_secs_f64() < secs {
        let a = hostile(&mut rng, &pv);
        let mut b = hostile(&mut rng, &ph);
        b.resize(a.len(), 0.0);
        let whole = analyze_log(&a, &b, None, dt, 0.0, &hammer, &cfg);
        let block = 1 + pick(&mut rng, 3000);
        let mut scan = ScaleScan::new(dt, &cfg).unwrap();
        for c in a.chunks(block) {
            scan.push(c).unwrap();
        }
        let scales = scan.finish().unwrap();
        let mut st =
            Driver::new(dt, &cfg, &hammer, false, Exec::Serial, Some(vec![scales])).unwrap();
        let mut res = st.start_segment(0.0);
        for (ca, cb) in a.chunks(block).zip(b.chunks(block)) {
            if let Err(e) = res.and_then(|_| st.push_samples(ca, cb, None)) {
                res = Err(e);
                break;
            }
            res = Ok(());
        }
        let streamed = res.and_then(|_| st.finish()).and_then(|p| {
            let s = p.settled().expect("a pass with its scales settles");
            let mut records = s.records;
            let mean = mean_l_int_m(&records);
            fill_lint_bounds(&mut records, &s.windows, mean, &hammer, None)?;
            let totals = Totals::of(&records, s.n_missed);
            Ok((records, totals))
        });
        assert_eq!(
            format!("{whole:?}"),
            format!("{streamed:?}"),
            "execution {execs}, block {block}"
        );
        if let Ok((r, _)) = &whole {
            strikes += r.len();
        }
        execs += 1;
    }
    let t = start.elapsed().as_secs_f64();
    eprintln!(
        "fuzz stream: {execs} executions in {t:.1} s ({:.0}/s), {strikes} strikes analysed",
        execs as f64 / t
    );
    assert!(execs > 0);
}
