//! The exact (closed-form) shooting and travel bounds of `wip_analyze::shoot` equal the RK45
//! integrations of [`wip_analyze::shoot::reference`] on every strike of the committed logs
//! (1 kHz and 50 kHz), on model runs with a measured exhaust pressure, and on abnormal
//! shootings (no convergence, `y0 < 0`): identical iteration counts and convergence, figures
//! within [`TIGHT`] of the tight integration and within [`COARSE`] of the coarse one.

mod common;

use common::read_log;
use wip_analyze::config::AnalysisConfig;
use wip_analyze::record::{analyze_log, StrikeRecord};
use wip_analyze::shoot::reference::{self, Integration};
use wip_analyze::shoot::{energy_at_travel, shoot, shoot_with_exhaust, Hammer, Shot};
use wip_model::{LcCase, Preset, PA_PER_PSI};

fn hammer() -> Hammer {
    Hammer::from_params(&Preset::Calibrated(LcCase::A1).params()).unwrap()
}

/// One strike's shooting input: the gauge pressures from `t0` to `t_se` and `t_hp` after `t0`.
struct Window {
    dt: f64,
    ph_pa: Vec<f64>,
    pe_pa: Option<Vec<f64>>,
    t_hp_s: Option<f64>,
}

/// The analysis' strike records of a log and each strike's window as the analysis cut it.
fn windows(
    dt: f64,
    pv: &[f64],
    ph: &[f64],
    lc: Option<&[f64]>,
    pe: Option<&[f64]>,
) -> (Vec<StrikeRecord>, Vec<Window>) {
    let (records, _) =
        analyze_log(pv, ph, lc, dt, 0.0, &hammer(), &AnalysisConfig::default()).unwrap();
    let pa = |x: &[f64], a: usize, b: usize| x[a..=b].iter().map(|p| p * PA_PER_PSI).collect();
    let w = records
        .iter()
        .map(|r| {
            let (a, b) = (
                (r.t0_s / dt).round() as usize,
                (r.t_se_s / dt).round() as usize,
            );
            Window {
                dt,
                ph_pa: pa(ph, a, b),
                pe_pa: pe.map(|pe| pa(pe, a, b)),
                t_hp_s: r.t_hp_s,
            }
        })
        .collect();
    (records, w)
}

/// Tolerances of the exact solution against one reference integration: `y0` (m), energy
/// (relative), a diverging shooting's `y0` (relative, after 200 iterations of a map whose slope
/// is beyond -1, so the iterate grows geometrically and so does any difference).
#[derive(Debug, Clone, Copy)]
struct Tol {
    y0_m: f64,
    e_rel: f64,
    /// Absolute energy allowance, J (for the hammer that barely moves).
    e_j: f64,
    diverged_rel: f64,
}

/// Against the tight integration, on every shooting: its own accuracy, about 1e-11.
const TIGHT: Tol = Tol {
    y0_m: 1e-9,
    e_rel: 1e-8,
    e_j: 0.0,
    diverged_rel: 1e-6,
};

/// Against the coarse integration (the analysis' former one), on the shootings that give a
/// strike's figures (converged, `0 <= y0`, `L_int <= L_max`): the coarse integration's error at
/// 1 kHz (its steps straddle the input's kinks; about 1e-13 at 50 kHz), in `y0` up to 1.03e-7 m
/// on the committed log, twice the shooting's own 1e-7 m tolerance allowed; in the energy up to
/// 5e-6 relative, 2e-5 allowed, plus 1e-8 J for a hammer that barely moves (6e-5 J, 4e-5
/// relative). Its error grows with the flight, so on the abnormal flights (travels up to 7 m)
/// the differences are only tallied.
const COARSE: Tol = Tol {
    y0_m: 2e-7,
    e_rel: 2e-5,
    e_j: 1e-8,
    diverged_rel: f64::INFINITY,
};

/// The coarse integration's travel is affine in `y0` only to its error, a few 1e-8 m at 1 kHz
/// and different for every iterate (its step sequence follows `y0`): comparable to the 1e-7 m
/// stopping tolerance, so on a strike's shooting its count differs from the exact map's by up
/// to this many iterations.
const COARSE_ITERATIONS: i64 = 3;

/// Largest differences seen and the shootings' outcomes.
#[derive(Debug, Default)]
struct Tally {
    shots: usize,
    /// Converged with `0 <= y0` and `L_int <= L_max`: a normal strike's shooting.
    strike_figures: usize,
    not_converged: usize,
    negative_y0: usize,
    /// Largest `y0` (m) and relative energy differences to the tight integration, over all
    /// converged shootings.
    tight: (f64, f64),
    /// The same to the coarse integration, over the strikes' shootings, and over the others.
    coarse: (f64, f64),
    coarse_abnormal: (f64, f64),
    /// Exact minus coarse iteration counts: how many shootings each, strikes' shootings and
    /// the others.
    coarse_iterations: std::collections::BTreeMap<i64, usize>,
    coarse_iterations_abnormal: std::collections::BTreeMap<i64, usize>,
    bounds: usize,
    bounds_none: usize,
    /// Largest relative bound differences, tight and coarse.
    bound_de_rel: (f64, f64),
}

fn rel(a: f64, b: f64) -> f64 {
    if a == b {
        0.0
    } else {
        (a - b).abs() / a.abs().max(b.abs())
    }
}

fn max2(m: &mut (f64, f64), a: f64, b: f64) {
    *m = (m.0.max(a), m.1.max(b));
}

impl Tally {
    /// The exact shot against both integrations: convergence alike; against the tight one the
    /// same iteration count and the figures within [`TIGHT`]; against the coarse one, on a
    /// strike's shooting, the count within [`COARSE_ITERATIONS`] and the figures within
    /// [`COARSE`].
    fn shot(&mut self, what: &str, h: &Hammer, exact: &Shot, refs: impl Fn(Integration) -> Shot) {
        self.shots += 1;
        let figures = exact.converged && exact.y0_m >= 0.0 && exact.l_int_m <= h.l_max_m;
        self.strike_figures += usize::from(figures);
        self.not_converged += usize::from(!exact.converged);
        self.negative_y0 += usize::from(exact.converged && exact.y0_m < 0.0);
        let dy0_de = |rk: &Shot| ((exact.y0_m - rk.y0_m).abs(), rel(exact.e_p_j, rk.e_p_j));
        let e_ok = |rk: &Shot, tol: Tol| {
            (exact.e_p_j - rk.e_p_j).abs() < tol.e_rel * exact.e_p_j.abs() + tol.e_j
        };

        let rk = refs(Integration::Tight);
        assert_eq!(
            (exact.iterations, exact.converged),
            (rk.iterations, rk.converged),
            "{what}, tight: {exact:?} vs {rk:?}"
        );
        if exact.converged {
            let (dy0, de) = dy0_de(&rk);
            assert!(
                dy0 < TIGHT.y0_m && de < TIGHT.e_rel,
                "{what}, tight: {exact:?} vs {rk:?}"
            );
            max2(&mut self.tight, dy0, de);
        } else {
            assert!(
                rel(exact.y0_m, rk.y0_m) < TIGHT.diverged_rel,
                "{what}, tight: {exact:?} vs {rk:?}"
            );
        }

        let rk = refs(Integration::Coarse);
        assert_eq!(
            exact.converged, rk.converged,
            "{what}, coarse: {exact:?} vs {rk:?}"
        );
        let d_it = exact.iterations as i64 - rk.iterations as i64;
        let hist = if figures {
            &mut self.coarse_iterations
        } else {
            &mut self.coarse_iterations_abnormal
        };
        *hist.entry(d_it).or_default() += 1;
        let (dy0, de) = dy0_de(&rk);
        if figures {
            assert!(
                d_it.abs() <= COARSE_ITERATIONS && dy0 < COARSE.y0_m && e_ok(&rk, COARSE),
                "{what}, coarse: {exact:?} vs {rk:?}"
            );
            max2(&mut self.coarse, dy0, de);
        } else if exact.converged {
            max2(&mut self.coarse_abnormal, dy0, de);
        }
    }

    /// `energy_at_travel` against both integrations: reached or not alike, energies within the
    /// tolerances' `e_rel` (the travels are at most `L_max`, flights as short as a strike's).
    fn bound(&mut self, what: &str, h: &Hammer, w: &Window, y0: f64, travel: f64) {
        let exact = energy_at_travel(h, &w.ph_pa, w.dt, y0, travel).unwrap();
        self.bounds += 1;
        self.bounds_none += usize::from(exact.is_none());
        for (how, tol) in [(Integration::Tight, TIGHT), (Integration::Coarse, COARSE)] {
            let rk = reference::energy_at_travel(how, h, &w.ph_pa, w.dt, y0, travel).unwrap();
            let max = match how {
                Integration::Tight => &mut self.bound_de_rel.0,
                Integration::Coarse => &mut self.bound_de_rel.1,
            };
            match (exact, rk) {
                (Some(a), Some(b)) => {
                    let de = rel(a, b);
                    assert!(
                        de < tol.e_rel,
                        "{what}, {how:?}: travel {travel} from {y0}: {a} vs {b}"
                    );
                    *max = max.max(de);
                }
                (None, None) => {}
                _ => panic!("{what}, {how:?}: travel {travel} from {y0}: {exact:?} vs {rk:?}"),
            }
        }
    }
}

/// Every window of a log: the shooting (with its exhaust pressure if any, and without), and the
/// two abnormal bounds (`L_max` from 0, the normal strikes' mean `L_int`).
fn check_log(name: &str, records: &[StrikeRecord], ws: &[Window], tally: &mut Tally) {
    let h = hammer();
    let normals: Vec<f64> = records.iter().filter_map(|r| r.l_int_m).collect();
    let mean_l_int = normals.iter().sum::<f64>() / normals.len() as f64;
    for (r, w) in records.iter().zip(ws) {
        let what = format!("{name} strike {}", r.strike);
        if let Some(t_hp) = w.t_hp_s {
            if let Ok(exact) = shoot(&h, &w.ph_pa, w.dt, t_hp) {
                tally.shot(&what, &h, &exact, |how| {
                    reference::shoot_with_exhaust(how, &h, &w.ph_pa, None, w.dt, t_hp).unwrap()
                });
                // The analysis' record is this very shot.
                if r.y0_m.is_some() {
                    assert_eq!(
                        (r.y0_m, r.e_p_j, r.shoot_iters),
                        (Some(exact.y0_m), Some(exact.e_p_j), Some(exact.iterations)),
                        "{what}"
                    );
                }
            }
            if let Some(pe) = &w.pe_pa {
                let exact = shoot_with_exhaust(&h, &w.ph_pa, Some(pe), w.dt, t_hp).unwrap();
                tally.shot(&format!("{what} with p_e"), &h, &exact, |how| {
                    reference::shoot_with_exhaust(how, &h, &w.ph_pa, Some(pe), w.dt, t_hp).unwrap()
                });
            }
        }
        tally.bound(&what, &h, w, 0.0, h.l_max_m);
        tally.bound(&what, &h, w, h.l_max_m - mean_l_int, mean_l_int);
    }
}

/// The committed logs: 1 kHz rock drilling (100 cycles) and 50 kHz load-cell (6 cycles).
#[test]
fn exact_equals_rk45_on_the_committed_logs() {
    for (name, lc) in [("rock1k", false), ("lc50k", true)] {
        let (dt, pv, ph, f) = read_log(name);
        let (records, ws) = windows(dt, &pv, &ph, lc.then_some(&f[..]), None);
        let mut t = Tally::default();
        check_log(name, &records, &ws, &mut t);
        eprintln!("{name}: {} records, {t:?}", records.len());
        assert!(t.strike_figures >= records.len() / 2, "{name}: {t:?}");
        assert_eq!(t.bounds, 2 * records.len());
    }
}

/// Model runs with the model's exhaust pressure as an ideal exhaust sensor (calibrated-1a drill
/// at `mdot_in = 3e-4 kg/s`, lab sensors on `p_v`, `p_h`): 40 cycles at 1 kHz and 12 at 50 kHz.
#[test]
fn exact_equals_rk45_with_exhaust_on_model_runs() {
    use wip_model::sensors::{Instruments, SensorConfig};
    use wip_model::{simulate_cycles, CycleConfig, CycleInputs, Drill};
    for (rate, cycles, seed) in [(1000.0, 40, 3), (50_000.0, 12, 4)] {
        let mut params = Preset::Calibrated(LcCase::A1).params();
        params.mdot_in_kg_s = 3e-4;
        let p_atm = params.p_atm_pa;
        let drill = Drill::new(params).unwrap();
        let nominal = CycleInputs::nominal(&drill);
        let cfg = CycleConfig {
            n_cycles: cycles,
            sample_rate_hz: Some(rate),
            ..Default::default()
        };
        let mut ins = Instruments::new(SensorConfig::default(), rate, seed);
        let (mut pv, mut ph, mut pe) = (vec![], vec![], vec![]);
        simulate_cycles(&drill, &cfg, &mut |_| nominal, &mut |s| {
            let g = |p: f64| (p - p_atm) / PA_PER_PSI;
            let r = ins.read(s.t_s, g(s.p_v_pa), g(s.p_h_pa), 0.0);
            pv.push(r.p_vent_psig);
            ph.push(r.p_hammer_psig);
            pe.push(g(s.p_e_pa));
        })
        .unwrap();
        let dt = 1.0 / rate;
        let (records, ws) = windows(dt, &pv, &ph, None, Some(&pe));
        let mut t = Tally::default();
        check_log(&format!("model {rate} Hz"), &records, &ws, &mut t);
        eprintln!("model {rate} Hz: {} records, {t:?}", records.len());
        assert!(
            records.len() + 1 >= cycles,
            "{rate} Hz: {} strikes",
            records.len()
        );
        assert!(t.strike_figures >= records.len(), "{rate} Hz: {t:?}");
    }
}

/// Abnormal shootings: constant and ramped pressures with `t_hp` from 5 ms to 150 ms at 1 kHz
/// and 50 kHz. Long flights turn the spring's share of the affine map beyond -1 (no
/// convergence: 200 iterations, diverging), intermediate ones converge slowly, strong
/// pressures over long flights give `y0 < 0`; all alike both ways.
#[test]
fn exact_equals_rk45_on_abnormal_shootings() {
    let h = hammer();
    let mut t = Tally::default();
    for dt in [1e-3, 2e-5] {
        let n = (0.16 / dt) as usize;
        for p_pa in [2e4, 1e5, 4e5] {
            for ramp in [false, true] {
                let ph: Vec<f64> = (0..n)
                    .map(|i| {
                        let s = i as f64 * dt;
                        if ramp {
                            p_pa * (s / 0.02).min(1.0) * (1.0 + 0.3 * (300.0 * s).sin())
                        } else {
                            p_pa
                        }
                    })
                    .collect();
                // Fewer flights at 50 kHz, where each RK45 shooting is 50 times longer.
                let t_hps: &[f64] = if dt > 1e-4 {
                    &[0.005, 0.012, 0.03, 0.06, 0.09, 0.1, 0.115, 0.13, 0.15]
                } else {
                    &[0.012, 0.06, 0.115, 0.15]
                };
                for &t_hp in t_hps {
                    let what = format!("dt {dt} p {p_pa} ramp {ramp} t_hp {t_hp}");
                    let exact = shoot(&h, &ph, dt, t_hp).unwrap();
                    t.shot(&what, &h, &exact, |how| {
                        reference::shoot_with_exhaust(how, &h, &ph, None, dt, t_hp).unwrap()
                    });
                }
                let w = Window {
                    dt,
                    ph_pa: ph,
                    pe_pa: None,
                    t_hp_s: None,
                };
                t.bound("abnormal", &h, &w, 0.0, h.l_max_m);
            }
        }
    }
    eprintln!("{t:?}");
    assert!(t.not_converged >= 4 && t.negative_y0 >= 4, "{t:?}");
    assert!(t.strike_figures >= 10, "{t:?}");
}
