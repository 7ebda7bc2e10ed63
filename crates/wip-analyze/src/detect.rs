//! Strike detection, `alg:HammerStrikeDetection` with the `tab:PressureStrikeDetection`
//! thresholds (SPEC §4.4), on whole arrays (the streaming detector must reproduce this exactly).
//!
//! 1. `dp_v/dt` and `d2p_v/dt2` by [`crate::deriv::df5`] of the vent pressure smoothed by the
//!    paper's zero-phase 1.6 ms moving mean ([`crate::filter`]). The smoothing is our choice: the
//!    paper's vent gauge is a 1 kHz sample-and-hold, and on its stair steps the raw 5-point
//!    derivative is a train of spikes at the stair edges, which puts `t0` on whichever edge is
//!    steepest. The vent pressure *drops* at opening, so the peaks sought are those of `-dp_v/dt`
//!    and `-d2p_v/dt2`, each divided by its largest magnitude over the whole log.
//! 2. Peaks of `p_h` with prominence >= `mt1thr` (4 psi) and width >= `wthr` (0.4 ms); of the
//!    normalised `-dp_v/dt` with prominence >= `mt2thr`; of `-d2p_v/dt2` with >= `mt3thr`.
//! 3. Each `p_h` peak is paired with the closest earlier `-dp_v/dt` peak; the pair is a strike if
//!    they are at most `tthr` apart. A `-dp_v/dt` peak makes at most one strike (the first `p_h`
//!    peak after it).
//! 4. `t0` is the closest `-d2p_v/dt2` peak at or before the `-dp_v/dt` peak, then moved back to
//!    the leading edge of the drop (see [`AnalysisConfig::leading_edge_frac`]); `t_se = t0 + 0.18 s`.
//! 5. Strike windows do not overlap: a candidate whose `t0` falls inside the previous strike's
//!    window is the same vent drop seen twice and is dropped (our rule; the valve cannot reopen
//!    before it has closed and the vent has recharged).

use crate::config::AnalysisConfig;
use crate::deriv::{df5, Boundary};
use crate::filter::{window_len, zero_phase_mean};
use crate::peaks::{find_peaks, PeakOptions};
use crate::AnalyzeError;

/// A strike found in the pressures.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Detected {
    /// Sample of `t0` (valve opening) and of the end of the strike window.
    pub i0: usize,
    pub i_se: usize,
    /// Samples of the `-dp_v/dt` peak and of the paired `p_h` peak.
    pub i_dpv: usize,
    pub i_ph: usize,
}

fn normalised_negative(d: &[f64]) -> Vec<f64> {
    let m = d
        .iter()
        .filter(|v| v.is_finite())
        .fold(0.0f64, |a, v| a.max(v.abs()));
    if m == 0.0 {
        return vec![0.0; d.len()];
    }
    d.iter().map(|v| -v / m).collect()
}

/// Find the strikes of a log sampled every `dt_s` (psig in, sample indices out).
pub fn detect_strikes(
    p_vent_psig: &[f64],
    p_hammer_psig: &[f64],
    dt_s: f64,
    cfg: &AnalysisConfig,
) -> Result<Vec<Detected>, AnalyzeError> {
    let n = p_vent_psig.len();
    if p_hammer_psig.len() != n {
        return Err(AnalyzeError::LengthMismatch {
            expected: n,
            got: p_hammer_psig.len(),
        });
    }
    if n < 5 {
        return Ok(vec![]);
    }
    let smooth = zero_phase_mean(p_vent_psig, window_len(1.0 / dt_s))?;
    let d1 = df5(&smooth, dt_s, Boundary::Corrected)?;
    let d2 = df5(&d1, dt_s, Boundary::Corrected)?;
    let (nd1, nd2) = (normalised_negative(&d1), normalised_negative(&d2));
    let min_width = cfg.min_ph_width_s / dt_s;
    let ph = find_peaks(
        p_hammer_psig,
        &PeakOptions {
            min_prominence: cfg.min_ph_prominence_psi,
            min_width,
        },
    )?;
    let p1 = find_peaks(
        &nd1,
        &PeakOptions {
            min_prominence: cfg.min_dpv_prominence,
            min_width: 0.0,
        },
    )?;
    let p2 = find_peaks(
        &nd2,
        &PeakOptions {
            min_prominence: cfg.min_d2pv_prominence,
            min_width: 0.0,
        },
    )?;
    let window = (cfg.strike_window_s / dt_s).round() as usize;
    let max_gap = (cfg.max_pair_gap_s / dt_s).round() as usize;
    let mut out: Vec<Detected> = Vec::new();
    let mut last_dpv: Option<usize> = None;
    for pk in &ph {
        let k = pk.index;
        // Closest -dp_v/dt peak strictly before the p_h peak.
        let j = p1.partition_point(|p| p.index < k);
        if j == 0 {
            continue;
        }
        let dpv = p1[j - 1].index;
        if k - dpv > max_gap || last_dpv == Some(dpv) {
            continue;
        }
        last_dpv = Some(dpv);
        // Closest -d2p_v/dt2 peak at or before it, else the -dp_v/dt peak itself.
        let m = p2.partition_point(|p| p.index <= dpv);
        let mut i0 = if m > 0 { p2[m - 1].index } else { dpv };
        // Leading edge: back while the drop rate is still a fraction of its peak.
        let edge = cfg.leading_edge_frac * nd1[dpv];
        while i0 > 0 && nd1[i0 - 1] > edge {
            i0 -= 1;
        }
        if out.last().is_some_and(|prev| i0 <= prev.i_se) {
            continue;
        }
        out.push(Detected {
            i0,
            i_se: (i0 + window).min(n - 1),
            i_dpv: dpv,
            i_ph: k,
        });
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn edge_cases() {
        let c = AnalysisConfig::default();
        assert!(detect_strikes(&[], &[], 1e-3, &c).unwrap().is_empty());
        assert!(detect_strikes(&[1.0; 3], &[1.0; 3], 1e-3, &c)
            .unwrap()
            .is_empty());
        assert!(
            detect_strikes(&[50.0; 1000], &[0.0; 1000], 1e-3, &c)
                .unwrap()
                .is_empty(),
            "flat log"
        );
        assert!(matches!(
            detect_strikes(&[1.0; 10], &[1.0; 9], 1e-3, &c),
            Err(AnalyzeError::LengthMismatch { .. })
        ));
    }
}
