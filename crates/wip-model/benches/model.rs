//! Model benchmarks: one ideal strike (target <= 1 ms) and 100 cycles of the ideal and
//! calibrated drills, reported by criterion as time per iteration; `cycles_*` also print the
//! simulated seconds per wall second (target >= 20 on one core).

use std::time::Instant;

use criterion::{criterion_group, criterion_main, Criterion};
use wip_model::{
    simulate_cycles, simulate_strike, CycleConfig, CycleInputs, Drill, LcCase, Preset,
    StrikeOptions,
};

fn one_strike(c: &mut Criterion) {
    let d = Drill::new(Preset::Ideal.params()).unwrap();
    c.bench_function("strike_ideal_100psi", |b| {
        b.iter(|| simulate_strike(&d, &StrikeOptions::default(), &mut |_| {}).unwrap())
    });
}

fn cycles(c: &mut Criterion) {
    let mut g = c.benchmark_group("cycles_100");
    g.sample_size(10);
    for (name, preset) in [
        ("ideal", Preset::Ideal),
        ("calibrated_1a", Preset::Calibrated(LcCase::A1)),
    ] {
        let d = Drill::new(preset.params()).unwrap();
        let nominal = CycleInputs::nominal(&d);
        let cfg = CycleConfig {
            n_cycles: 100,
            ..Default::default()
        };
        // One timed run for the simulated-seconds-per-wall-second figure.
        let t = Instant::now();
        let r = simulate_cycles(&d, &cfg, &mut |_| nominal, &mut |_| {}).unwrap();
        let wall = t.elapsed().as_secs_f64();
        println!("cycles_100/{name}: {:.2} simulated s in {:.3} wall s = {:.1} simulated s per wall s ({} rhs evals)", r.t_end_s, wall, r.t_end_s / wall, r.stats.rhs_evals);
        g.bench_function(name, |b| {
            b.iter(|| simulate_cycles(&d, &cfg, &mut |_| nominal, &mut |_| {}).unwrap())
        });
    }
    g.finish();
}

criterion_group!(benches, one_strike, cycles);
criterion_main!(benches);
