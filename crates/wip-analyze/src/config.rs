//! Every threshold, window and tolerance of the analysis, with the paper's values as defaults
//! (`tab:PressureStrikeDetection`, `eq:t_hfind`, `alg:y0_iterative`).

/// How the vent-derivative peaks are normalised before their prominence thresholds apply
///.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Norm {
    /// By the largest magnitude over the whole log (the paper; streaming, one pass settled at
    /// the end, or two: [`crate::analyze_file`]).
    Global,
    /// By the largest magnitude over the trailing `window_s` (single pass, for live use): the
    /// blocks of [`crate::detect::NORM_BLOCK_S`] from `window_s` before the peak's block up to
    /// and including it.
    Trailing { window_s: f64 },
}

/// What a vent drop that qualifies as a strike inside the previous strike's window does
/// (`alg:HammerStrikeDetection`'s `t_se = t0 + Delta t_L`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Overlap {
    /// It starts a new strike, and the previous strike's window ends at its `t0` (the earlier
    /// strike's events, shooting and bounds use only the samples up to there). A candidate is the
    /// same vent drop seen twice, and dropped, only when its `t0` is not after the previous
    /// candidate's `p_h` peak: a new opening needs the valve to have closed, and the hammer
    /// chamber stops filling (`t_pkh`) no earlier than that. Our rule (a deviation): after a
    /// partial opening the vent chamber is not emptied and re-charges to `p_o` within
    /// 0.1-0.18 s, so strikes can follow each other closer than the paper's window.
    Split,
    /// Strike windows do not overlap: a candidate whose `t0` falls inside the previous
    /// strike's window is dropped (the behaviour of our earlier releases; the paper's windows of
    /// 0.18 s after each `t0` never overlap).
    Drop,
}

/// How `t_hp`, the impact on the hammer-pressure trace, is found.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ThpMethod {
    /// The paper's `eq:t_hfind`: the largest peak of the filtered `d2p_h/dt2` after `t_pkh`.
    Derivative,
    /// The two-segment fit of `p_h` ([`crate::events::kink_fit`]), a sub-sample estimate that
    /// needs no second derivative (whose double five-point stencil spans 9 samples, 9 ms at
    /// 1 kHz, longer than the impact's distance from the `p_h` peak).
    Fit,
    /// [`ThpMethod::Fit`] below [`THP_FIT_BELOW_HZ`], [`ThpMethod::Derivative`] at or above it
    /// (chosen from the measurements in `docs/fidelity.md`).
    Auto,
}

/// Sample rate below which [`ThpMethod::Auto`] uses the fit, Hz.
pub const THP_FIT_BELOW_HZ: f64 = 10_000.0;

/// How a strike is classified normal or abnormal.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Classification {
    /// The paper's rule: events in order `t0 < t_pkh < t_hp < t_close <= t_se` and a
    /// shooting that converges with `0 <= y0` and `L_int <= L_max`.
    Paper,
    /// On the physics (our rule, a deviation): a strike whose events fail the paper's order is
    /// re-timed by the two-segment fit around the `p_h` peak (the impact of a short travel from a
    /// high `y0` comes at or before the peak, where `eq:t_hfind` does not look), and is normal
    /// when that impact is a slope increase of `p_h` (the model's strike signature) before
    /// `t_close`, and the shooting converges with `0 <= y0` and `L_int <= L_max`.
    Physics,
}

/// How the hammer's motion, hence `t_hp`, `y0` and `E_p`, is reconstructed from `p_h`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Kinematics {
    /// The paper's `alg:y0_iterative`: each strike from rest at the `y0` that brings the hammer
    /// to `L_max` at the `t_hp` of [`ThpMethod`]; [`Classification`] decides normal or abnormal.
    Shooting,
    /// Our method, beside the paper's ([`crate::track`]): the hammer tracked with the stroke's
    /// walls from rest `look_back_s` before `t0`, driven by the measured `p_h`. A strike is
    /// normal when the tracked hammer reaches the bit inside its window; `t_hp` is that impact,
    /// `E_p` its `M_h v^2 / 2`, `y0` the tracked position at `t0` and `L_int = L_max - y0`. A strike
    /// whose hammer does not reach the bit is abnormal and bounded as in the paper. With it,
    /// [`ThpMethod`] and [`Classification`] are not used.
    Tracking {
        look_back_s: f64,
        /// The exhaust chamber's back-pressure the tracking assumes.
        exhaust: crate::track::Exhaust,
    },
}

impl Kinematics {
    /// Tracking from 1 s before `t0` (longer changes nothing on the generated rock logs).
    /// With the model's exhaust back-pressure.
    pub const TRACKING: Kinematics = Kinematics::Tracking {
        look_back_s: 1.0,
        exhaust: crate::track::Exhaust::MODEL,
    };
}

/// What [`crate::analyze_file`] fits from the file itself before analysing it
/// ([`crate::selfcal`]): the hammer gauge's zero and gain, and the hammer's friction `c_2`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct SelfCalibration {
    /// Fit the hammer gauge's zero and gain and correct for them (else
    /// [`AnalysisConfig::hammer_zero_psi`] and [`AnalysisConfig::hammer_gain`]).
    pub fit_gauge: bool,
    /// Fit `c_2` and track with it (else the hammer's `c_2`).
    pub fit_c2: bool,
}

impl SelfCalibration {
    /// Both fitted.
    pub const ON: SelfCalibration = SelfCalibration {
        fit_gauge: true,
        fit_c2: true,
    };

    pub fn any(&self) -> bool {
        self.fit_gauge || self.fit_c2
    }
}

/// Analysis settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AnalysisConfig {
    /// `wthr`: minimum `p_h` peak width, 20 samples at the 50 kHz the thresholds were tuned on
    ///, i.e. 0.4 ms, converted to samples at other rates.
    pub min_ph_width_s: f64,
    /// `mt1thr`: minimum `p_h` peak prominence, psi (4).
    pub min_ph_prominence_psi: f64,
    /// `mt2thr`: minimum prominence of the normalised `-dp_v/dt` peaks (0.12).
    pub min_dpv_prominence: f64,
    /// `mt3thr`: minimum prominence of the normalised `-d2p_v/dt2` peaks (0.1).
    pub min_d2pv_prominence: f64,
    /// `tthr`: largest time from a `-dp_v/dt` peak to its `p_h` peak, s (0.045).
    pub max_pair_gap_s: f64,
    /// A `-dp_v/dt` peak may follow its `p_h` peak by this much, s (2 ms). The paper pairs a `p_h`
    /// peak with an *earlier* `-dp_v/dt` peak; at 1 kHz the steepest vent drop can fall a sample
    /// after the hammer-pressure peak (measured: 2 of 394 model strikes, both of 17 J, were
    /// missed without it). Our addition; 0 is the paper's rule.
    pub pair_slack_s: f64,
    /// `Delta t_L`: strike window length, `t_se = t0 + 0.18 s`.
    pub strike_window_s: f64,
    /// The leading edge of the vent drop: `t0` moves back from the `-d2p_v/dt2` peak while the
    /// normalised `-dp_v/dt` stays above this fraction of its value at the peak (0.05). The paper
    /// says only that `t0` is "shifted to capture the leading edge"; this is our definition.
    pub leading_edge_frac: f64,
    /// Bases of a peak's prominence are sought at most this far either side of it (0.5 s), so that
    /// a strike's detection depends only on the signal near it: what lets the streaming and
    /// chunked detectors reproduce the whole-array result exactly. `None` is MATLAB's unbounded
    /// search (whole-array only). A named deviation; on the committed test logs it changes no
    /// detection (test `bounded_prominence_changes_nothing`).
    pub prominence_half_window_s: Option<f64>,
    /// Normalisation of the vent derivatives.
    pub norm: Norm,
    /// Strikes in quick succession (default [`Overlap::Drop`], the paper's windows).
    pub overlap: Overlap,
    /// The `t_hp` estimator (default [`ThpMethod::Derivative`], the paper's).
    pub t_hp_method: ThpMethod,
    /// Normal or abnormal (default [`Classification::Paper`]).
    pub classification: Classification,
    /// The hammer's motion (default [`Kinematics::Shooting`], the paper's).
    pub kinematics: Kinematics,
    /// What is fitted from the file before its analysis (default nothing, the paper's).
    pub self_calibration: SelfCalibration,
    /// The hammer gauge's zero error, psi, subtracted from every hammer sample (default 0). With
    /// [`SelfCalibration::fit_gauge`], [`crate::analyze_file`] sets it from the fit.
    pub hammer_zero_psi: f64,
    /// Standard uncertainties of the zero and of the hammer's `c_2`, for the per-strike energy
    /// uncertainty of [`Kinematics::Tracking`] (set by [`crate::analyze_file`] from its fit; 0
    /// when they are taken as exact).
    pub hammer_zero_sd_psi: f64,
    pub c2_sd_kg_s: f64,
    /// The hammer gauge's gain error (reading over true gauge pressure), divided out after the
    /// zero; with [`SelfCalibration::fit_gauge`] it is fitted together with the zero. Its
    /// standard uncertainty as for the zero.
    pub hammer_gain: f64,
    pub hammer_gain_sd: f64,
    /// The load cell's gain (reading over true force, default 1): `-1` reads a cell wired the
    /// other way round.
    pub load_gain: f64,
}

impl Default for AnalysisConfig {
    fn default() -> Self {
        Self {
            min_ph_width_s: 20.0 / 50_000.0,
            min_ph_prominence_psi: 4.0,
            min_dpv_prominence: 0.12,
            min_d2pv_prominence: 0.1,
            max_pair_gap_s: 0.045,
            pair_slack_s: 0.002,
            strike_window_s: 0.18,
            leading_edge_frac: 0.05,
            prominence_half_window_s: Some(0.5),
            norm: Norm::Global,
            overlap: Overlap::Drop,
            t_hp_method: ThpMethod::Derivative,
            classification: Classification::Paper,
            kinematics: Kinematics::Shooting,
            self_calibration: SelfCalibration::default(),
            hammer_zero_psi: 0.0,
            hammer_zero_sd_psi: 0.0,
            hammer_gain: 1.0,
            hammer_gain_sd: 0.0,
            c2_sd_kg_s: 0.0,
            load_gain: 1.0,
        }
    }
}

impl AnalysisConfig {
    /// The paper's detection thresholds with our reconstruction for logs at the rock-test rate
    /// (1 kHz) with degraded-valve strikes: strikes in quick succession split
    /// ([`Overlap::Split`]) and the hammer tracked ([`Kinematics::TRACKING`]). Measured against the
    /// model's truth in `docs/fidelity.md`.
    pub fn tracking() -> Self {
        Self {
            overlap: Overlap::Split,
            kinematics: Kinematics::TRACKING,
            ..Self::default()
        }
    }

    /// [`AnalysisConfig::tracking`] with the hammer gauge's zero and `c_2` fitted from each file
    /// ([`SelfCalibration::ON`]): what the measurements in `docs/fidelity.md` choose for logs
    /// from real instruments.
    pub fn calibrated_tracking() -> Self {
        Self {
            self_calibration: SelfCalibration::ON,
            ..Self::tracking()
        }
    }

    /// The paper's thresholds with the rules for logs at the rock-test rate (1 kHz) with
    /// degraded-valve strikes: strikes in quick succession split ([`Overlap::Split`]), `t_hp` by
    /// the fit below 10 kHz ([`ThpMethod::Auto`]), classification on the physics
    /// ([`Classification::Physics`]). Not the default: measured on the generated hard cases
    /// (`docs/fidelity.md`), it finds the follow-up strikes (recall 0.998 on 2400 cycles at
    /// 25 % and 60 % degraded openings) and calls more nominal strikes normal, but its run energy
    /// under the `E|L_int` bound is further from the truth (+11 to +15 % on the 100-cycle logs at
    /// 1 to 50 kHz, against +4 to +8 % with the paper's rules; +14.5 % and +40.3 % on the hard
    /// cases), because each small degraded strike it separates is bounded with the normal
    /// strikes' mean travel.
    pub fn quick_succession() -> Self {
        Self {
            overlap: Overlap::Split,
            t_hp_method: ThpMethod::Auto,
            classification: Classification::Physics,
            ..Self::default()
        }
    }
}
