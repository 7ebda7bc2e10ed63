//! Strikes analysed per second: the whole chain (detection, events, shooting,
//! classification, abnormal bounds) on the committed 50 kHz load-cell and 1 kHz rock logs.

use std::time::Instant;

use criterion::{criterion_group, criterion_main, Criterion};
use wip_analyze::config::AnalysisConfig;
use wip_analyze::record::analyze_log;
use wip_analyze::shoot::Hammer;
use wip_model::{LcCase, Preset};

#[path = "../tests/common/mod.rs"]
mod common;

fn bench(c: &mut Criterion) {
    let hammer = Hammer::from_params(&Preset::Calibrated(LcCase::A1).params()).unwrap();
    let cfg = AnalysisConfig::default();
    let mut g = c.benchmark_group("analyze_log");
    g.sample_size(10);
    for name in ["lc50k", "rock1k"] {
        let (dt, pv, ph, _) = common::read_log(name);
        let t = Instant::now();
        let (recs, _) = analyze_log(&pv, &ph, None, dt, 0.0, &hammer, &cfg).unwrap();
        let s = t.elapsed().as_secs_f64();
        println!(
            "analyze_log/{name}: {} strikes, {} samples in {:.4} s = {:.0} strikes/s, {:.3e} samples/s",
            recs.len(),
            pv.len(),
            s,
            recs.len() as f64 / s,
            pv.len() as f64 / s
        );
        g.bench_function(name, |b| {
            b.iter(|| analyze_log(&pv, &ph, None, dt, 0.0, &hammer, &cfg).unwrap())
        });
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
