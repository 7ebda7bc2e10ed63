//! Every threshold, window and tolerance of the analysis, with the paper's values as defaults
//! (`tab:PressureStrikeDetection`, `eq:t_hfind`, `alg:y0_iterative`).

/// How the vent-derivative peaks are normalised before their prominence thresholds apply
///.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Norm {
    /// By the largest magnitude over the whole log (the paper; two passes when streaming).
    Global,
    /// By the largest magnitude over the trailing `window_s` (single pass, for live use): the
    /// blocks of [`crate::detect::NORM_BLOCK_S`] from `window_s` before the peak's block up to
    /// and including it.
    Trailing { window_s: f64 },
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
        }
    }
}
