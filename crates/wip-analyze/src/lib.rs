//! `wip-analyze`: strike detection and energy reconstruction from WiP drill telemetry (paper
//! `sec:LCExperimentsandModelComp`, `sec:RockExperiments`, appendix algorithms).
//!
//! Works on slices of samples and returns plain values with typed errors; no I/O.
//!
//! * [`deriv`]: the five-point derivative `alg:firstDerivative` (SPEC §4.1).
//! * [`filter`]: zero-phase moving mean (SPEC §4.3).
//! * [`peaks`]: MATLAB `findpeaks`: prominence, half-prominence width (SPEC §4.2).
//! * [`totals`]: MSE (`eq:MSE`), penetration per impact and ROP (SPEC §4.11).
//!
//! ```
//! use wip_analyze::deriv::{df5, Boundary};
//! // d/dt of t^2 sampled at 1 kHz is 2t, exactly for a quadratic.
//! let f: Vec<f64> = (0..10).map(|i| (i as f64 * 1e-3).powi(2)).collect();
//! let d = df5(&f, 1e-3, Boundary::Corrected).unwrap();
//! assert!((d[5] - 2.0 * 5e-3).abs() < 1e-12);
//! ```

use thiserror::Error;

pub mod calibrate;
pub mod config;
pub mod deriv;
pub mod detect;
pub mod events;
pub mod filter;
pub mod loadcell;
pub mod peaks;
pub mod record;
pub mod shoot;
pub mod totals;

/// Analysis errors, with the numbers that explain them.
#[derive(Debug, Error, Clone, PartialEq)]
#[non_exhaustive]
pub enum AnalyzeError {
    #[error("signal too short: needs at least {needed} samples, got {got}")]
    TooShort { needed: usize, got: usize },
    #[error("sample spacing must be finite and > 0, got {h}")]
    BadSpacing { h: f64 },
    #[error("output has {got} samples, input {expected}")]
    LengthMismatch { expected: usize, got: usize },
    #[error("`{name}` must be finite and > 0, got {value}")]
    NotPositive { name: &'static str, value: f64 },
    #[error("{0}")]
    BadSignal(&'static str),
    #[error("hammer model: {0}")]
    Model(String),
}
