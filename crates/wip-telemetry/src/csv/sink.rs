//! The CSV telemetry writer: the header row, one row per sample; the comments and the channel
//! metadata in the sidecar ([`super::sidecar`]).

use std::fs::File;
use std::io::Write;
use std::path::Path;

use crate::core::atomic::AtomicFile;
use crate::core::block::{Block, Header};
use crate::core::error::{Result, TelemetryError};

use super::header::TIME_COLUMN;
use super::sidecar;

/// Streaming CSV telemetry writer (atomic: nothing appears under the name until `finish`).
pub struct CsvSink {
    file: AtomicFile,
    /// The `#` lines of the sidecar.
    meta: Vec<String>,
    w: std::io::BufWriter<File>,
    period_ns: i64,
    line: String,
}

impl CsvSink {
    pub fn create(path: &Path, header: &Header) -> Result<Self> {
        let mut file = AtomicFile::create(path)?;
        let mut w = file.take();
        let io = |e: std::io::Error| TelemetryError::io(path, "write failed", e);
        let names: Vec<&str> = std::iter::once(TIME_COLUMN)
            .chain(header.channels.iter().map(|c| c.name.as_str()))
            .collect();
        writeln!(w, "{}", names.join(",")).map_err(io)?;
        Ok(Self {
            file,
            meta: sidecar::header_lines(header),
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

    /// Complete the file and its sidecar and rename both into place (the sidecar first).
    pub fn finish(self) -> Result<()> {
        let target = self.file.target().to_path_buf();
        let data = self.file.stage_file(self.w)?;
        sidecar::stage(&target, &self.meta)?.then(data).commit()
    }
}
