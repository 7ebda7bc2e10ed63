//! File I/O: atomic writes, streamed tables, telemetry (CSV, MCAP) and units.

pub mod atomic;
pub mod csv;
#[cfg(test)]
pub mod fuzz;
pub mod mcap;
pub mod table;
pub mod telemetry;
pub mod units;

use std::path::Path;

use anyhow::{bail, Context, Result};
use telemetry::{Block, BlockSource, Header};

/// Telemetry file formats, recognised by content (the MCAP magic), else by extension.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TelemetryFormat {
    Csv,
    Mcap,
}

impl TelemetryFormat {
    /// The format of an existing file: MCAP if it starts with the MCAP magic, else CSV.
    pub fn sniff(path: &Path) -> Result<Self> {
        use std::io::Read;
        let mut f = std::fs::File::open(path)
            .with_context(|| format!("{}: cannot open", path.display()))?;
        let mut magic = [0u8; 8];
        let n = f
            .read(&mut magic)
            .with_context(|| format!("{}: cannot read", path.display()))?;
        Ok(if n == 8 && magic == *::mcap::MAGIC {
            TelemetryFormat::Mcap
        } else {
            TelemetryFormat::Csv
        })
    }

    /// The format a new file gets from its extension.
    pub fn for_output(path: &Path) -> Result<Self> {
        match path
            .extension()
            .and_then(|e| e.to_str())
            .map(str::to_ascii_lowercase)
            .as_deref()
        {
            Some("mcap") => Ok(TelemetryFormat::Mcap),
            Some("csv") => Ok(TelemetryFormat::Csv),
            _ => bail!(
                "{}: unknown telemetry format (use .csv or .mcap)",
                path.display()
            ),
        }
    }
}

/// Open a telemetry file of either format.
pub fn open_telemetry(
    path: &Path,
    range_s: (Option<f64>, Option<f64>),
) -> Result<Box<dyn BlockSource>> {
    Ok(match TelemetryFormat::sniff(path)? {
        TelemetryFormat::Mcap => Box::new(mcap::McapSource::open(path, range_s)?),
        TelemetryFormat::Csv => Box::new(csv::CsvSource::open_range(path, range_s)?),
    })
}

/// A telemetry writer of either format.
pub enum TelemetrySink {
    Csv(csv::CsvSink),
    Mcap(Box<mcap::McapSink>),
}

impl TelemetrySink {
    pub fn create(path: &Path, header: &Header) -> Result<Self> {
        Ok(match TelemetryFormat::for_output(path)? {
            TelemetryFormat::Csv => TelemetrySink::Csv(csv::CsvSink::create(path, header)?),
            TelemetryFormat::Mcap => {
                TelemetrySink::Mcap(Box::new(mcap::McapSink::create(path, header)?))
            }
        })
    }

    pub fn write_block(&mut self, b: &Block) -> Result<()> {
        match self {
            TelemetrySink::Csv(s) => s.write_block(b),
            TelemetrySink::Mcap(s) => s.write_block(b),
        }
    }

    pub fn finish(self) -> Result<()> {
        match self {
            TelemetrySink::Csv(s) => s.finish(),
            TelemetrySink::Mcap(s) => s.finish(),
        }
    }
}
