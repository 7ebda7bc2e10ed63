//! The first pass's scan: the vent derivatives' largest magnitudes over a log, block by block,
//! for the global normalisation.

use crate::config::AnalysisConfig;
use crate::detect::{Detector, Part, Scales};
use crate::AnalyzeError;

/// Samples the scale scan accumulates before scanning.
const SCAN_CHUNK: usize = 1 << 14;

/// The first pass for [`crate::config::Norm::Global`]: the vent derivatives' magnitudes, block by block, with
/// the same arithmetic as the detection (so the scales equal [`analyze_log`]'s exactly).
///
/// The samples are scanned in parts ([`ScanPart`]) that may be scanned anywhere (a thread pool)
/// and merged back in order ([`ScaleScan::merge`]): the magnitudes are maxima, so the result is
/// the same however the parts are cut and wherever they are scanned.
#[derive(Debug, Clone)]
pub struct ScaleScan {
    det: Detector,
    pv: Vec<f64>,
    g_base: usize,
    scales: Scales,
}

/// A stretch of the vent samples for [`ScaleScan`], with the margins its exact region needs.
#[derive(Debug, Clone)]
pub struct ScanPart {
    pv: Vec<f64>,
    g0: usize,
    at_end: bool,
}

impl ScanPart {
    /// The magnitudes of this part's exact region.
    pub fn scan(&self, det: &Detector) -> Result<Scales, AnalyzeError> {
        let part = Part {
            pv: &self.pv,
            ph: &self.pv,
            lc: None,
            g0: self.g0,
            at_start: self.g0 == 0,
            at_end: self.at_end,
        };
        let mut scales = det.new_scales();
        det.scan(&part, &mut scales)?;
        Ok(scales)
    }
}

impl ScaleScan {
    pub fn new(dt_s: f64, cfg: &AnalysisConfig) -> Result<Self, AnalyzeError> {
        let det = Detector::new(dt_s, cfg)?;
        let scales = det.new_scales();
        Ok(Self {
            det,
            pv: Vec::new(),
            g_base: 0,
            scales,
        })
    }

    /// The detector whose arithmetic the parts are scanned with.
    pub fn detector(&self) -> &Detector {
        &self.det
    }

    /// Scan and merge here.
    pub fn push(&mut self, pv: &[f64]) -> Result<(), AnalyzeError> {
        if let Some(part) = self.push_part(pv) {
            let s = part.scan(&self.det)?;
            self.merge(&s);
        }
        Ok(())
    }

    /// Add samples; a part, once enough samples are held, to be scanned and merged.
    pub fn push_part(&mut self, pv: &[f64]) -> Option<ScanPart> {
        self.pv.extend_from_slice(pv);
        let m = self.det.margin();
        (self.pv.len() >= SCAN_CHUNK + 4 * m).then(|| self.cut(false))
    }

    /// The part of all the samples held, the next part starting 2 margins before its end so
    /// that their exact regions meet.
    fn cut(&mut self, at_end: bool) -> ScanPart {
        let part = ScanPart {
            pv: self.pv.clone(),
            g0: self.g_base,
            at_end,
        };
        let m = self.det.margin();
        let end = self.g_base + self.pv.len();
        let keep_from = end.saturating_sub(2 * m + 1).max(self.g_base);
        self.pv.drain(..keep_from - self.g_base);
        self.g_base = keep_from;
        part
    }

    /// The magnitudes of a part, merged (in the order the parts were cut).
    pub fn merge(&mut self, scales: &Scales) {
        self.scales.merge(scales);
    }

    /// The last part (rescanning the overlap with the one before is harmless: maxima are
    /// idempotent), if samples are held.
    pub fn finish_part(&mut self) -> Option<ScanPart> {
        (!self.pv.is_empty()).then(|| self.cut(true))
    }

    /// The magnitudes merged so far.
    pub fn into_scales(self) -> Scales {
        self.scales
    }

    pub fn finish(mut self) -> Result<Scales, AnalyzeError> {
        if let Some(part) = self.finish_part() {
            let s = part.scan(&self.det)?;
            self.merge(&s);
        }
        Ok(self.scales)
    }
}
