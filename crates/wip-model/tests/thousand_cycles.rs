//! Issue acceptance: 1000 cycles of the `calibrated` drill complete without NaN, without
//! step-size collapse, with one strike per cycle; the nominal drill settles into a periodic
//! cycle (no drift).

use wip_model::{simulate_cycles, CycleConfig, CycleInputs, Drill, LcCase, Preset};

#[test]
fn thousand_calibrated_cycles() {
    let d = Drill::new(Preset::Calibrated(LcCase::A1).params()).unwrap();
    let nominal = CycleInputs::nominal(&d);
    let cfg = CycleConfig {
        n_cycles: 1000,
        ..Default::default()
    };
    let mut n_samples = 0usize;
    let mut all_finite = true;
    let cfg_sampled = CycleConfig {
        sample_rate_hz: Some(1000.0),
        ..cfg
    };
    let r = simulate_cycles(&d, &cfg_sampled, &mut |_| nominal, &mut |s| {
        n_samples += 1;
        all_finite &= [
            s.p_v_pa, s.p_h_pa, s.p_e_pa, s.y_m, s.ydot_m_s, s.t_h_k, s.f_h_n,
        ]
        .iter()
        .all(|v| v.is_finite());
    })
    .unwrap();
    eprintln!(
        "1000 cycles: {:.1} simulated s, {:?}, {:.0} rhs evals per simulated s",
        r.t_end_s,
        r.stats,
        r.stats.rhs_evals as f64 / r.t_end_s
    );
    assert_eq!(r.strikes.len(), 1000);
    assert!(
        r.strikes.iter().all(|s| s.t_h_s.is_some() && !s.abnormal),
        "every cycle strikes"
    );
    assert!(all_finite, "no NaN or inf in any sampled signal");
    assert!(r.final_state.iter().all(|v| v.is_finite()));
    // Step-size collapse would show as tiny steps and a runaway evaluation count. Measured
    // (2026-12-12): smallest accepted step 2.1e-9 s, 7.0e4 rhs evaluations per simulated second;
    // a collapse to the 1e-15 s floor would cost ~1e15. The bounds leave a factor of 20 and 14.
    assert!(r.stats.min_step > 1e-10, "min step {:e}", r.stats.min_step);
    let evals_per_sim_s = r.stats.rhs_evals as f64 / r.t_end_s;
    assert!(
        evals_per_sim_s < 1.0e6,
        "{evals_per_sim_s} rhs evals per simulated second"
    );
    assert_eq!(n_samples as f64, (r.t_end_s * 1000.0).floor() + 1.0);
    // Periodic steady state: the last 100 strikes agree to 0.1 % in energy and start position.
    let tail = &r.strikes[900..];
    let e0 = tail[0].e_strike_j;
    let y0 = tail[0].y0_m;
    for s in tail {
        assert!(
            ((s.e_strike_j - e0) / e0).abs() < 1e-3,
            "strike {} E {} vs {}",
            s.strike,
            s.e_strike_j,
            e0
        );
        assert!(
            (s.y0_m - y0).abs() < 1e-3 * d.l_max_m,
            "strike {} y0 {} vs {}",
            s.strike,
            s.y0_m,
            y0
        );
    }
}
