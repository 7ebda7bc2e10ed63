//! Strikes analysed per second (issue 4): the whole chain (detection, events, shooting,
//! classification, abnormal bounds) on the committed 50 kHz load-cell and 1 kHz rock logs.

use std::path::Path;
use std::time::Instant;

use criterion::{criterion_group, criterion_main, Criterion};
use wip_analyze::config::AnalysisConfig;
use wip_analyze::record::analyze_log;
use wip_analyze::shoot::Hammer;
use wip_model::{LcCase, Preset};

fn load(name: &str) -> (f64, Vec<f64>, Vec<f64>) {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../testdata");
    let text = std::fs::read_to_string(dir.join(format!("{name}.csv"))).unwrap();
    let rows: Vec<Vec<f64>> = text
        .lines()
        .filter(|l| !l.starts_with('#'))
        .skip(1)
        .map(|l| {
            l.split(',')
                .map(|c| c.parse().unwrap_or(f64::NAN))
                .collect()
        })
        .collect();
    (
        rows[1][0] - rows[0][0],
        rows.iter().map(|r| r[1]).collect(),
        rows.iter().map(|r| r[2]).collect(),
    )
}

fn bench(c: &mut Criterion) {
    let hammer = Hammer::from_params(&Preset::Calibrated(LcCase::A1).params()).unwrap();
    let cfg = AnalysisConfig::default();
    let mut g = c.benchmark_group("analyze_log");
    g.sample_size(10);
    for name in ["lc50k", "rock1k"] {
        let (dt, pv, ph) = load(name);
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
