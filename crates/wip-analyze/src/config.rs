//! Every threshold, window and tolerance of the analysis, with the paper's values as defaults
//! (`tab:PressureStrikeDetection`, `eq:t_hfind`, `alg:y0_iterative`).

/// Analysis settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AnalysisConfig {
    /// `wthr`: minimum `p_h` peak width, 20 samples at the 50 kHz the thresholds were tuned on
    /// (SPEC §4.4), i.e. 0.4 ms, converted to samples at other rates.
    pub min_ph_width_s: f64,
    /// `mt1thr`: minimum `p_h` peak prominence, psi (4).
    pub min_ph_prominence_psi: f64,
    /// `mt2thr`: minimum prominence of the normalised `-dp_v/dt` peaks (0.12).
    pub min_dpv_prominence: f64,
    /// `mt3thr`: minimum prominence of the normalised `-d2p_v/dt2` peaks (0.1).
    pub min_d2pv_prominence: f64,
    /// `tthr`: largest time from a `-dp_v/dt` peak to its `p_h` peak, s (0.045).
    pub max_pair_gap_s: f64,
    /// `Delta t_L`: strike window length, `t_se = t0 + 0.18 s`.
    pub strike_window_s: f64,
    /// The leading edge of the vent drop: `t0` moves back from the `-d2p_v/dt2` peak while the
    /// normalised `-dp_v/dt` stays above this fraction of its value at the peak (0.05). The paper
    /// says only that `t0` is "shifted to capture the leading edge"; this is our definition.
    pub leading_edge_frac: f64,
}

impl Default for AnalysisConfig {
    fn default() -> Self {
        Self {
            min_ph_width_s: 20.0 / 50_000.0,
            min_ph_prominence_psi: 4.0,
            min_dpv_prominence: 0.12,
            min_d2pv_prominence: 0.1,
            max_pair_gap_s: 0.045,
            strike_window_s: 0.18,
            leading_edge_frac: 0.05,
        }
    }
}
