//! The time range a reader keeps: seconds on the file's clock, as the command line gives them,
//! and the nanoseconds the readers compare sample times with.

use std::path::Path;

use crate::core::error::{ErrorKind, Position, Result, TelemetryError};

/// The samples with `from <= t <= to`, in seconds on the file's clock; `None` for an open end.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct TimeRange {
    pub from_s: Option<f64>,
    pub to_s: Option<f64>,
}

impl TimeRange {
    /// The whole file.
    pub const ALL: TimeRange = TimeRange {
        from_s: None,
        to_s: None,
    };

    pub fn new(from_s: Option<f64>, to_s: Option<f64>) -> Self {
        Self { from_s, to_s }
    }

    /// Neither end is bounded.
    pub fn is_all(&self) -> bool {
        self.from_s.is_none() && self.to_s.is_none()
    }

    /// The range as the readers' nanoseconds (`from`, `to`) for `path`: a bound beyond ±2^62 ns
    /// (146 years) is clamped there, so that no reader's arithmetic on it can overflow; a NaN
    /// bound is an error.
    pub(crate) fn ns(self, path: &Path) -> Result<(Option<i64>, Option<i64>)> {
        const LIMIT_NS: f64 = (1u64 << 62) as f64;
        let ns = |s: Option<f64>, bound: &'static str| -> Result<Option<i64>> {
            match s {
                None => Ok(None),
                Some(s) if s.is_nan() => Err(TelemetryError::new(
                    path,
                    Position::File,
                    ErrorKind::BadRange { bound },
                )),
                Some(s) => Ok(Some((s * 1e9).round().clamp(-LIMIT_NS, LIMIT_NS) as i64)),
            }
        };
        Ok((ns(self.from_s, "from")?, ns(self.to_s, "to")?))
    }
}

impl From<(Option<f64>, Option<f64>)> for TimeRange {
    fn from((from_s, to_s): (Option<f64>, Option<f64>)) -> Self {
        Self { from_s, to_s }
    }
}
