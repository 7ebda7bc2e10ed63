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
//! * Calibration errors of each pressure gauge ([`GaugeError`]): a zero offset, a gain, a slow
//!   linear drift of the zero, and (hammer gauge) a first-order bandwidth. A gauge reads
//!   `gain * p_filtered + zero + drift * t`, then its noise and quantisation. All off by
//!   default; a real transducer's zero is within ±0.25–0.5 % of its span (0.4–0.75 psi on
//!   0–150 psi) and its gain within ±1–3 %, so every real log carries some of both.
//!
//! The defaults are this project's choices for a plausible lab rig (the paper gives no noise
//! figures): 0.15 psi rms and 0.01 psi steps on `p_h`, 0.05 psi rms and 0.1 psi steps on `p_v`,
//! 5 N rms and 0.5 N steps on the load cell.

use crate::rng::Rng;

/// Calibration error of one pressure gauge: what it reads of a true gauge pressure `p` at time
/// `t` is `gain * p + zero_psi + drift_psi_per_h * t / 3600` (before noise and quantisation).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GaugeError {
    pub zero_psi: f64,
    pub gain: f64,
    pub drift_psi_per_h: f64,
}

impl Default for GaugeError {
    fn default() -> Self {
        Self {
            zero_psi: 0.0,
            gain: 1.0,
            drift_psi_per_h: 0.0,
        }
    }
}

impl GaugeError {
    /// The reading of true gauge pressure `p_psig` at `t_s`.
    pub fn apply(&self, p_psig: f64, t_s: f64) -> f64 {
        if self.is_none() {
            return p_psig;
        }
        self.gain * p_psig + self.zero_psi + self.drift_psi_per_h * t_s / 3600.0
    }

    /// Whether the gauge is perfect.
    pub fn is_none(&self) -> bool {
        *self == Self::default()
    }
}

/// Noise, resolution, bandwidth and calibration errors of the three instruments.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SensorConfig {
    pub hammer_noise_psi: f64,
    pub hammer_step_psi: f64,
    /// First-order bandwidth of the hammer gauge, Hz (infinite: none).
    pub hammer_bandwidth_hz: f64,
    pub hammer_error: GaugeError,
    pub vent_error: GaugeError,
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
            hammer_bandwidth_hz: f64::INFINITY,
            hammer_error: GaugeError::default(),
            vent_error: GaugeError::default(),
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

/// One step of the exact discretisation of a first-order low-pass of `bandwidth_hz` (its state
/// starts at the first input).
fn low_pass(state: &mut Option<f64>, x: f64, bandwidth_hz: f64, dt_s: f64) -> f64 {
    let alpha = 1.0 - (-2.0 * std::f64::consts::PI * bandwidth_hz * dt_s).exp();
    let f = match *state {
        None => x,
        Some(prev) => prev + alpha * (x - prev),
    };
    *state = Some(f);
    f
}

/// The instruments of a rig, applied sample by sample at a fixed DAQ rate.
#[derive(Debug, Clone)]
pub struct Instruments {
    cfg: SensorConfig,
    rng: Rng,
    dt_s: f64,
    vent_filtered: Option<f64>,
    hammer_filtered: Option<f64>,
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
            hammer_filtered: None,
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
        let f = low_pass(
            &mut self.vent_filtered,
            p_vent_psig,
            c.vent_bandwidth_hz,
            self.dt_s,
        );
        if t_s + 1e-12 >= self.next_update_s {
            let f = c.vent_error.apply(f, t_s);
            self.vent_held = quantise(f + c.vent_noise_psi * self.rng.normal(), c.vent_step_psi);
            self.next_update_s += 1.0 / c.vent_update_hz;
            if self.next_update_s <= t_s {
                self.next_update_s = t_s + 1.0 / c.vent_update_hz;
            }
        }
        let p_hammer_psig = if c.hammer_bandwidth_hz.is_finite() {
            low_pass(
                &mut self.hammer_filtered,
                p_hammer_psig,
                c.hammer_bandwidth_hz,
                self.dt_s,
            )
        } else {
            p_hammer_psig
        };
        let p_h = quantise(
            c.hammer_error.apply(p_hammer_psig, t_s) + c.hammer_noise_psi * self.rng.normal(),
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

    /// A gauge's zero, gain and drift are applied to the true pressure as stated; the hammer
    /// gauge's bandwidth lags a step by its time constant.
    #[test]
    fn gauge_errors_are_applied_as_stated() {
        let cfg = SensorConfig {
            hammer_noise_psi: 0.0,
            hammer_step_psi: 0.0,
            vent_noise_psi: 0.0,
            vent_step_psi: 0.0,
            vent_update_hz: 1000.0,
            hammer_error: GaugeError {
                zero_psi: 0.5,
                gain: 1.03,
                drift_psi_per_h: 3.6,
            },
            vent_error: GaugeError {
                zero_psi: -0.25,
                gain: 0.97,
                drift_psi_per_h: 0.0,
            },
            ..Default::default()
        };
        let mut s = Instruments::new(cfg, 1000.0, 1);
        let r = s.read(0.0, 100.0, 20.0, 37.0);
        assert!((r.p_hammer_psig - (20.6 + 0.5)).abs() < 1e-12, "{r:?}");
        assert!((r.p_vent_psig - (97.0 - 0.25)).abs() < 1e-12, "{r:?}");
        // 3.6 psi/h is 1e-3 psi/s: after 10 s, 0.01 psi more.
        let r = s.read(10.0, 100.0, 20.0, 37.0);
        assert!((r.p_hammer_psig - (20.6 + 0.51)).abs() < 1e-12, "{r:?}");
        // A 100 Hz hammer gauge at 50 kHz: a step reaches 1 - 1/e of its height after one time
        // constant, 1/(2 pi 100 Hz) = 1.59 ms (80 samples), to within one sample's movement.
        let mut s = Instruments::new(
            SensorConfig {
                hammer_bandwidth_hz: 100.0,
                hammer_noise_psi: 0.0,
                hammer_step_psi: 0.0,
                ..Default::default()
            },
            50_000.0,
            1,
        );
        let mut out = vec![];
        for n in 0..200 {
            let truth = if n == 0 { 0.0 } else { 10.0 };
            out.push(s.read(n as f64 / 50_000.0, 0.0, truth, 0.0).p_hammer_psig);
        }
        let k = out
            .iter()
            .position(|&p| p >= 10.0 * (1.0 - (-1.0f64).exp()))
            .unwrap();
        assert!((79..=81).contains(&k), "{k}");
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
