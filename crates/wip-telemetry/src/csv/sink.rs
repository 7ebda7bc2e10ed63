//! The CSV telemetry writer: `# wip.channel` metadata, the header row, one row per sample.

use std::fs::File;
use std::io::Write;
use std::path::Path;

use crate::core::atomic::AtomicFile;
use crate::core::block::{Block, Header};
use crate::core::error::{Result, TelemetryError};

use super::header::{CHANNEL_TAG, TIME_COLUMN};

/// Streaming CSV telemetry writer (atomic: nothing appears under the name until `finish`).
pub struct CsvSink {
    file: AtomicFile,
    w: std::io::BufWriter<File>,
    period_ns: i64,
    line: String,
}

impl CsvSink {
    pub fn create(path: &Path, header: &Header) -> Result<Self> {
        let mut file = AtomicFile::create(path)?;
        let mut w = file.take();
        let io = |e: std::io::Error| TelemetryError::io(path, "write failed", e);
        for c in &header.comments {
            writeln!(w, "# {c}").map_err(io)?;
        }
        for ch in &header.channels {
            writeln!(
                w,
                "# {CHANNEL_TAG} {}; unit={}; sensor={}; topic={}",
                ch.name,
                ch.unit,
                ch.sensor.replace(';', ","),
                ch.topic
            )
            .map_err(io)?;
        }
        let names: Vec<&str> = std::iter::once(TIME_COLUMN)
            .chain(header.channels.iter().map(|c| c.name.as_str()))
            .collect();
        writeln!(w, "{}", names.join(",")).map_err(io)?;
        Ok(Self {
            file,
            w,
            period_ns: header.period_ns as i64,
            line: String::with_capacity(256),
        })
    }

    pub fn write_block(&mut self, b: &Block) -> Result<()> {
        use std::fmt::Write as _;
        for i in 0..b.len() {
            self.line.clear();
            let t_ns = b.t0_ns + i as i64 * self.period_ns;
            let _ = write!(self.line, "{:?}", t_ns as f64 / 1e9);
            for v in &b.values {
                self.line.push(',');
                let x = v[i];
                if !x.is_nan() {
                    let _ = write!(self.line, "{x:?}");
                }
            }
            self.line.push('\n');
            self.w
                .write_all(self.line.as_bytes())
                .map_err(|e| TelemetryError::io(self.file.target(), "write failed", e))?;
        }
        Ok(())
    }

    pub fn finish(self) -> Result<()> {
        self.file.commit_file(self.w)
    }
}
