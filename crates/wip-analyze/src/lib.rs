//! `wip-analyze`: strike detection and energy reconstruction from WiP drill telemetry (paper
//! `sec:LCExperimentsandModelComp`, `sec:RockExperiments`, appendix algorithms).
//!
//! The whole pipeline from a telemetry file to a run's summary, as a library:
//!
//! ```text
//! file ─► wip_telemetry::open ─► condition::Conditioner (units, dropouts, gaps, segments)
//!      ─► driver::Driver (the streaming detector; serial, or pieces on a thread pool)
//!      ─► run::FilePartial ─► run::RunPartial::merge … ─► RunPartial::finish ─► run::Run
//!         (strike records and the typed run::RunSummary)
//! ```
//!
//! [`analyze_file`] does the first three steps for one file. The numerical steps work on slices
//! of samples and return plain values with typed errors:
//!
//! * [`deriv`]: the five-point derivative `alg:firstDerivative`.
//! * [`filter`]: zero-phase moving mean.
//! * [`peaks`]: MATLAB `findpeaks`: prominence, half-prominence width.
//! * [`detect`]: strike detection `alg:HammerStrikeDetection`.
//! * [`events`], [`loadcell`], [`shoot`]: `t_pkh`, `t_hp`, `t_close`, the load-cell onset
//!   `alg:hammerStrikeTimeLC` and the `y0` shooting `alg:y0_iterative`.
//! * [`record`]: classification and the abnormal bounds; [`record::analyze_log`] is the
//!   whole-array reference of the pipeline.
//! * [`totals`]: MSE (`eq:MSE`), penetration per impact and ROP.
//!
//! Analysing one file and writing its strike table, as `wip analyze FILE` does:
//!
//! ```
//! use wip_analyze::{analyze_file, config::AnalysisConfig, driver::Exec, run::{RunInfo, RunPartial}};
//! use wip_analyze::{shoot::Hammer, strikes::{strike_row, STRIKE_COLUMNS}};
//! use wip_telemetry::{table::CsvTableWriter, Channels};
//! # let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../testdata/rock1k.mcap");
//! let hammer = Hammer::paper(1.75)?;
//! let cfg = AnalysisConfig::default(); // the paper's method (tab:PressureStrikeDetection)
//! let file = analyze_file(&path, &Channels::default(), &cfg, &hammer, Exec::Serial, &())?;
//! let run = RunPartial::from(file).finish(&RunInfo::named("rock1k"), &hammer)?;
//! let mut table = CsvTableWriter::new(Vec::new(), &STRIKE_COLUMNS.map(|c| c.0), &path)?;
//! for (f, r) in &run.records {
//!     table.write_row(&strike_row(&run.info.id, &run.files[*f], r))?;
//! }
//! let csv = String::from_utf8(table.into_inner()?)?;
//! assert_eq!(csv.lines().count(), 1 + run.summary.n_total as usize);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
//!
//! ```
//! use wip_analyze::deriv::{df5, Boundary};
//! // d/dt of t^2 sampled at 1 kHz is 2t, exactly for a quadratic.
//! let f: Vec<f64> = (0..10).map(|i| (i as f64 * 1e-3).powi(2)).collect();
//! let d = df5(&f, 1e-3, Boundary::Corrected).unwrap();
//! assert!((d[5] - 2.0 * 5e-3).abs() < 1e-12);
//! ```

use std::path::PathBuf;

use thiserror::Error;

pub mod batch;
pub mod calibrate;
pub mod condition;
pub mod config;
pub mod deriv;
pub mod detect;
pub mod driver;
pub mod events;
pub mod file;
pub mod filter;
pub mod loadcell;
pub mod peaks;
pub mod record;
pub mod replay;
pub mod run;
pub mod scan;
pub mod selfcal;
pub mod shoot;
pub mod strikes;
pub mod totals;
pub mod track;
pub mod windows;

pub use batch::analyze_batch;
pub use file::analyze_file;

/// Analysis errors, with the numbers that explain them. [`AnalyzeError::Misuse`] is a call the
/// API does not allow; the other variants are data the analysis cannot use.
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
    /// The call breaks the API's contract (e.g. global normalisation without its first pass).
    #[error("API misuse: {0}")]
    Misuse(&'static str),
    /// The drill parameters do not describe a hammer.
    #[error("hammer model")]
    Model(#[source] wip_model::ParamError),
    #[error("hammer integration")]
    Integrator(#[source] wip_model::rk45::IntegratorError),
    /// The abnormal strikes' windows kept in a temporary file could not be read back.
    #[error("the abnormal strikes' windows could not be read back from their temporary file: {0}")]
    Spill(String),
}

/// A file that could not be analysed, or not to its end: where, and why.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum FileError {
    /// The file cannot be read (or not beyond this point).
    #[error(transparent)]
    Telemetry(#[from] wip_telemetry::TelemetryError),
    /// A drill channel is missing or has a unit that does not fit.
    #[error("{}: {error}", path.display())]
    Channel {
        path: PathBuf,
        error: wip_telemetry::ChannelError,
    },
    #[error("{}: sample rate {} Hz is outside what the analysis accepts ({} Hz to {} Hz)", path.display(), hz_text(*rate_hz), condition::RATE_RANGE_HZ.0, condition::RATE_RANGE_HZ.1)]
    RateOutOfRange { path: PathBuf, rate_hz: f64 },
    #[error("{}: the sample rate changes near t = {t_s} s (from {from_hz} Hz to about {to_hz:.0} Hz): split the file at the change", path.display())]
    RateChange {
        path: PathBuf,
        t_s: f64,
        from_hz: f64,
        to_hz: f64,
    },
    /// A gap too long to fill, where one stretch of samples is needed.
    #[error("{}: a gap longer than {} s before t = {t_s} s; split the file", path.display(), condition::MAX_FILL_S)]
    LongGap { path: PathBuf, t_s: f64 },
    #[error("{}: analysis", path.display())]
    Analysis {
        path: PathBuf,
        #[source]
        error: AnalyzeError,
    },
}

/// A rate for a message: plain between 1 Hz and 10 MHz, else in scientific notation.
fn hz_text(rate_hz: f64) -> String {
    if (1.0..1e7).contains(&rate_hz) {
        format!("{rate_hz}")
    } else {
        format!("{rate_hz:e}")
    }
}
