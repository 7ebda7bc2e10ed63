//! Prints the reproduction rows and a short cycle run (a developer's quick look).
use wip_model::*;
fn main() {
    for r in reproduce::reproduce(None).unwrap() {
        println!("{:28} {:14} paper {:>9.4} ours {:>9.4} {}", r.case, r.quantity, r.paper, r.ours, if r.within { "ok" } else { "MISS" });
    }
    let d = Drill::new(Preset::Calibrated(LcCase::A1).params()).unwrap();
    let nominal = CycleInputs::nominal(&d);
    let t = std::time::Instant::now();
    let r = simulate_cycles(&d, &CycleConfig { n_cycles: 5, ..Default::default() }, &mut |_| nominal, &mut |_| {}).unwrap();
    for s in &r.strikes {
        println!("{} t0={:.4} th={:?} E={:.3} y0={:.4}", s.strike, s.t0_s, s.t_h_s, s.e_strike_j, s.y0_m);
    }
    println!("{:?} in {:?}", r.stats, t.elapsed());
}
