//! Sensor models for synthetic telemetry: what the testbed's instruments would have
//! recorded of the model's true signals (paper `sec:SetupPercussiveTB`,
//! `sec:LCExperimentsandModelComp`).
//!
//! * Hammer-pressure transducer: full bandwidth at the DAQ rate, Gaussian noise, quantisation.
//! * Vent gauge: a first-order low-pass of its bandwidth (1 kHz) followed by a sample-and-hold
//!   that updates at 1 kHz, so that at 50 kHz it shows the paper's stair steps
//!   ("the pressure gauge measuring p_v had a bandwidth of only 1 kHz"), plus noise and
//!   quantisation to its display resolution.
//! * Load cell: reads `WOB - F_h` (the 37 N weight on bit is its tare, `eq:FLCdef` reaction),
//!   with Gaussian noise and quantisation.
//! * Clock jitter of the DAQ: off by default; when on, each sample time is moved by a Gaussian
//!   amount (the samples themselves are the model's at the nominal time).
//!
//! The defaults are this project's choices for a plausible lab rig (the paper gives no noise
//! figures): 0.15 psi rms and 0.01 psi steps on `p_h`, 0.05 psi rms and 0.1 psi steps on `p_v`,
//! 5 N rms and 0.5 N steps on the load cell.

use crate::rng::Rng;

/// Noise, resolution and bandwidth of the three instruments.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SensorConfig {
    pub hammer_noise_psi: f64,
    pub hammer_step_psi: f64,
    pub vent_noise_psi: f64,
    pub vent_step_psi: f64,
    pub vent_bandwidth_hz: f64,
    pub vent_update_hz: f64,
    pub load_noise_n: f64,
    pub load_step_n: f64,
    /// Standard deviation of the sample-time jitter (0: off).
    pub jitter_s: f64,
}

impl Default for SensorConfig {
    fn default() -> Self {
        Self {
            hammer_noise_psi: 0.15,
            hammer_step_psi: 0.01,
            vent_noise_psi: 0.05,
            vent_step_psi: 0.1,
            vent_bandwidth_hz: 1000.0,
            vent_update_hz: 1000.0,
            load_noise_n: 5.0,
            load_step_n: 0.5,
            jitter_s: 0.0,
        }
    }
}

/// Instrumented readings of one sample.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Reading {
    pub t_s: f64,
    pub p_vent_psig: f64,
    pub p_hammer_psig: f64,
    pub f_load_n: f64,
}

/// Round to a multiple of `step`. For decimal steps (0.1, 0.01, 0.5) the result is the double
/// nearest `k * step` (computed as `k / (1/step)`, one correctly rounded division), so it prints
/// as the short decimal a DAQ would log.
fn quantise(x: f64, step: f64) -> f64 {
    if step.is_nan() || step <= 0.0 {
        return x;
    }
    let k = (x / step).round();
    let inv = 1.0 / step;
    if (inv - inv.round()).abs() < 1e-9 {
        k / inv.round()
    } else {
        k * step
    }
}

/// The instruments of a rig, applied sample by sample at a fixed DAQ rate.
#[derive(Debug, Clone)]
pub struct Instruments {
    cfg: SensorConfig,
    rng: Rng,
    dt_s: f64,
    vent_filtered: Option<f64>,
    vent_held: f64,
    next_update_s: f64,
}

impl Instruments {
    pub fn new(cfg: SensorConfig, sample_rate_hz: f64, seed: u64) -> Self {
        Self {
            cfg,
            rng: Rng::new(seed ^ 0x5EED_5E75),
            dt_s: 1.0 / sample_rate_hz,
            vent_filtered: None,
            vent_held: 0.0,
            next_update_s: 0.0,
        }
    }

    /// Readings of the true `(p_v, p_h)` in psig and `F_LC = WOB - F_h` in N at time `t_s`.
    pub fn read(
        &mut self,
        t_s: f64,
        p_vent_psig: f64,
        p_hammer_psig: f64,
        f_load_n: f64,
    ) -> Reading {
        let c = self.cfg;
        // Vent gauge: exact discretisation of a first-order low-pass, then sample-and-hold.
        let alpha = 1.0 - (-2.0 * std::f64::consts::PI * c.vent_bandwidth_hz * self.dt_s).exp();
        let f = match self.vent_filtered {
            None => p_vent_psig,
            Some(prev) => prev + alpha * (p_vent_psig - prev),
        };
        self.vent_filtered = Some(f);
        if t_s + 1e-12 >= self.next_update_s {
            self.vent_held = quantise(f + c.vent_noise_psi * self.rng.normal(), c.vent_step_psi);
            self.next_update_s += 1.0 / c.vent_update_hz;
            if self.next_update_s <= t_s {
                self.next_update_s = t_s + 1.0 / c.vent_update_hz;
            }
        }
        let p_h = quantise(
            p_hammer_psig + c.hammer_noise_psi * self.rng.normal(),
            c.hammer_step_psi,
        );
        let f_lc = quantise(f_load_n + c.load_noise_n * self.rng.normal(), c.load_step_n);
        let t = if c.jitter_s > 0.0 {
            t_s + c.jitter_s * self.rng.normal3()
        } else {
            t_s
        };
        Reading {
            t_s: t,
            p_vent_psig: self.vent_held,
            p_hammer_psig: p_h,
            f_load_n: f_lc,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// At 50 kHz the vent gauge holds each reading for 50 samples (1 kHz stair steps) and lags
    /// a step change with its 1 kHz bandwidth (time constant 0.16 ms).
    #[test]
    fn vent_gauge_stair_steps_and_lag() {
        let cfg = SensorConfig {
            vent_noise_psi: 0.0,
            vent_step_psi: 0.0,
            ..Default::default()
        };
        let mut s = Instruments::new(cfg, 50_000.0, 1);
        let mut out = vec![];
        for n in 0..500 {
            let t = n as f64 / 50_000.0;
            let truth = if t < 2e-3 { 100.0 } else { 40.0 };
            out.push(s.read(t, truth, 0.0, 37.0).p_vent_psig);
        }
        // Constant within each 1 ms stair.
        for k in 0..10 {
            let stair = &out[k * 50..(k + 1) * 50];
            assert!(stair.iter().all(|v| *v == stair[0]), "stair {k}");
        }
        assert_eq!(out[0], 100.0);
        // 1 ms after the drop the first-order filter has moved 1 - e^(-2 pi) = 99.8 % of the way.
        let after = out[150];
        assert!(after < 40.2 && after > 39.9, "{after}");
    }

    #[test]
    fn quantised_values_print_short() {
        assert_eq!(format!("{:?}", quantise(97.31234, 0.1)), "97.3");
        assert_eq!(format!("{:?}", quantise(12.3456, 0.01)), "12.35");
        assert_eq!(format!("{:?}", quantise(41.26, 0.5)), "41.5");
        assert_eq!(quantise(3.3, 0.0), 3.3);
    }

    #[test]
    fn jitter_moves_times_only_when_on() {
        let mut off = Instruments::new(SensorConfig::default(), 1000.0, 1);
        assert_eq!(off.read(0.5, 1.0, 1.0, 1.0).t_s, 0.5);
        let mut on = Instruments::new(
            SensorConfig {
                jitter_s: 1e-6,
                ..Default::default()
            },
            1000.0,
            1,
        );
        let t = on.read(0.5, 1.0, 1.0, 1.0).t_s;
        assert!(t != 0.5 && (t - 0.5).abs() <= 3e-6, "{t}");
    }

    #[test]
    fn noise_and_quantisation_have_the_stated_size() {
        let mut s = Instruments::new(SensorConfig::default(), 1000.0, 3);
        let n = 20_000;
        let (mut sum, mut sum2) = (0.0, 0.0);
        for k in 0..n {
            let r = s.read(k as f64 / 1000.0, 50.0, 20.0, 37.0);
            assert!(
                ((r.p_hammer_psig / 0.01) - (r.p_hammer_psig / 0.01).round()).abs() < 1e-6,
                "quantised to 0.01 psi"
            );
            sum += r.f_load_n - 37.0;
            sum2 += (r.f_load_n - 37.0).powi(2);
        }
        let sd = (sum2 / n as f64 - (sum / n as f64).powi(2)).sqrt();
        // 5 N rms noise, 0.5 N steps (adds 0.5^2/12): 5.002 N; 20k samples give ±2.5 % at 3 sigma.
        assert!((sd - 5.0).abs() < 0.15, "load noise {sd}");
    }
}
