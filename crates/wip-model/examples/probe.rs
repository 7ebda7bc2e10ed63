use wip_model::*;
fn main() {
    let base = Preset::Ideal.params();
    let variants: Vec<(&str, Box<dyn Fn(&mut Params)>)> = vec![
        ("as tabulated", Box::new(|_p: &mut Params| {})),
        ("h = 9.5e-5 (eq:hgapsize)", Box::new(|p: &mut Params| p.h_gap_m = 9.5e-5)),
        ("first-law energy", Box::new(|p: &mut Params| p.energy = EnergyClosure::FirstLaw)),
        ("no leakage (h=0)", Box::new(|p: &mut Params| p.h_gap_m = 0.0)),
        ("exhaust huge (V0e x100)", Box::new(|p: &mut Params| p.v_0e_m3 *= 100.0)),
        ("eta_v 0.9", Box::new(|p: &mut Params| p.eta_v = 0.9)),
    ];
    for (name, f) in &variants {
        let mut out = vec![];
        for po in [100.0, 80.0, 60.0] {
            let mut p = base.clone();
            p.p_o_pa = po * PA_PER_PSI;
            f(&mut p);
            let d = Drill::new(p).unwrap();
            let s = simulate_strike(&d, &StrikeOptions::default(), &mut |_| {}).unwrap();
            out.push(format!("{:.2}ms {:.2}J", s.t_h_s.unwrap_or(f64::NAN) * 1e3, s.e_strike_j));
        }
        println!("{name:28} {}", out.join(" | "));
    }
}
