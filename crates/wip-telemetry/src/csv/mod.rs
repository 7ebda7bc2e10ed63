//! CSV telemetry: `#` comment lines, a header row, then one row per sample with
//! the time column `t_s` first or anywhere.
//!
//! Dialects of DAQ exports (`docs/formats.md`): a UTF-8 BOM, CRLF line ends, `;` or tab
//! separators (found from the header line), decimal commas (with `;` or tab separators),
//! quoted header names and a time column in milliseconds (`t_ms`) are read; CR-only line ends
//! are refused with a message that says what to do.
//!
//! Metadata conventions (written by `wip` into the sidecar `NAME.csv.meta`, [`sidecar`], and
//! read back exactly from it or from `#` lines before the header):
//! * `# wip.channel: NAME; unit=UNIT; sensor=TEXT; topic=TOPIC` describes one column;
//! * every other `#` line is free text, kept in order.
//!
//! Reading: the sample period is estimated from the first [`PERIOD_ROWS`] rows
//! ([`estimate_period_ns`](crate::core::rows::estimate_period_ns)), in whole nanoseconds. A row
//! whose interval is within ±25 % of the period continues the block (timing jitter is not kept:
//! samples sit on the nominal grid); a longer interval is a gap (a new block starts at the row's
//! own time and the gap is reported); a time that does not increase, or an interval below 75 %
//! of the period (a rate change), is an error naming the line. A row more than
//! [`GRID_TOLERANCE`](crate::core::block::GRID_TOLERANCE) of a period off its place on
//! the grid restarts the grid there (reported), or is an error when the offset grew as a rate
//! change makes it grow. Empty cells, `nan` and `null` are dropouts (NaN); in a column without
//! a unit any other text is a dropout too (reported), and a column without a unit that holds
//! only text in the first rows is not read. Columns of the same name are named by their place
//! (`p_vent_psig (column 4)`). Memory is one block and the first rows, whatever the file length.

mod header;
mod plain;
mod rows;
pub mod sidecar;
mod sink;

use std::fs::File;
use std::io::{BufReader, Read};
use std::path::{Path, PathBuf};

use crate::core::block::{Block, BlockSource, Header, ReadReport};
use crate::core::error::{Result, TelemetryError};
use crate::core::range::TimeRange;
use crate::core::rows::RowBlocks;
use crate::core::text::text_start;

use header::{read_preamble, Preamble};
use rows::CsvRows;

pub use crate::core::rows::{PERIOD_ROWS, RATE_SNAP_PPM};
pub use crate::core::text::{LineLimit, MAX_LINE};
pub use crate::core::units::{time_column_factor, TIME_COLUMNS};
pub use header::{MAX_COLUMNS, TIME_COLUMN};
pub use sink::CsvSink;

/// The dialect a CSV file was read in (for `wip inspect`).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Dialect {
    pub separator: u8,
    pub decimal_comma: bool,
    pub bom: bool,
    pub crlf: bool,
    pub time_column: String,
}

impl Dialect {
    fn describe(&self) -> String {
        let sep = match self.separator {
            b'\t' => "tab".to_string(),
            s => format!("`{}`", s as char),
        };
        let mut s = format!("CSV: separator {sep}");
        if self.decimal_comma {
            s.push_str(", decimal commas accepted");
        }
        s.push_str(&format!(", time column `{}`", self.time_column));
        if time_column_factor(&self.time_column) == Some(1e6) {
            s.push_str(" (milliseconds)");
        }
        if self.bom {
            s.push_str(", UTF-8 BOM");
        }
        if self.crlf {
            s.push_str(", CRLF line ends");
        }
        s
    }
}

/// Streaming CSV telemetry reader.
pub struct CsvSource {
    path: PathBuf,
    header: Header,
    rows: CsvRows,
    blocks: RowBlocks,
    dialect: Dialect,
}

impl CsvSource {
    /// Open keeping only rows with `from <= t_s <= to`.
    pub fn open_range(path: &Path, range: TimeRange) -> Result<Self> {
        let file = File::open(path).map_err(|e| TelemetryError::io(path, "cannot open", e))?;
        let mut src = Self::from_reader(Box::new(file), path, range)?;
        if range.is_all() {
            src.rows.use_fast_path();
        }
        Ok(src)
    }

    /// [`CsvSource::open_range`] without the fast path: every row through the row-by-row
    /// reader, the reference the fast path is tested and fuzzed against.
    pub fn open_row_by_row(path: &Path, range: TimeRange) -> Result<Self> {
        let file = File::open(path).map_err(|e| TelemetryError::io(path, "cannot open", e))?;
        Self::from_reader(Box::new(file), path, range)
    }

    /// Read CSV telemetry from `reader` (a pipe, a growing file), named `path` in messages.
    pub fn from_reader(
        reader: Box<dyn Read + Send>,
        path: &Path,
        range: TimeRange,
    ) -> Result<Self> {
        let range_ns = range.ns(path)?;
        let mut br = BufReader::with_capacity(1 << 20, LineLimit::new(reader));
        let bom = text_start(path, &mut br)?;
        let side = sidecar::read_lines(path)?;
        let preamble = read_preamble(path, &mut br, bom, &side)?;
        let mut rows = CsvRows::new(path, br, &preamble, range_ns);
        let Preamble {
            comments,
            names,
            separator,
            crlf,
            time_col,
            mut channels,
            mut notes,
            ..
        } = preamble;
        let mut blocks = RowBlocks::new(path);
        blocks.start(Vec::new(), || rows.read_row())?;
        notes.extend(rows.drop_text_columns(&mut channels, &mut blocks));
        blocks.report.notes = notes;
        Ok(Self {
            path: path.to_path_buf(),
            header: Header {
                channels,
                period_ns: blocks.period_ns,
                comments,
            },
            rows,
            blocks,
            dialect: Dialect {
                separator,
                decimal_comma: separator != b',',
                bom,
                crlf,
                time_column: names[time_col].clone(),
            },
        })
    }

    /// Parse the fast path's chunks of `bytes` (1 MiB by default) from here on. Small chunks
    /// put many chunk boundaries into a small file: the tests and the fuzzer use them.
    pub fn set_chunk_bytes(&mut self, bytes: u64) {
        self.rows.set_chunk_bytes(bytes);
    }

    /// The dialect the file was read in.
    pub fn dialect(&self) -> &Dialect {
        &self.dialect
    }
}

impl BlockSource for CsvSource {
    fn header(&self) -> &Header {
        &self.header
    }

    fn report(&self) -> &ReadReport {
        &self.blocks.report
    }

    fn path(&self) -> &Path {
        &self.path
    }

    fn bytes_read(&self) -> u64 {
        self.rows.bytes_read()
    }

    fn describe(&self) -> Vec<String> {
        let mut d = vec![self.dialect.describe()];
        d.extend(self.blocks.report.warnings());
        d
    }

    /// Only the time column and the kept columns' cells are parsed from here on; the rows
    /// read already (to find the period) lose the others' values.
    fn select(&mut self, keep: &[bool]) -> bool {
        if !keep.contains(&true) {
            return true;
        }
        let parsed: Vec<bool> = (0..self.header.channels.len())
            .map(|k| keep.get(k) == Some(&true))
            .collect();
        for r in self.blocks.queued_rows_mut() {
            let mut k = 0;
            r.1.retain(|_| {
                k += 1;
                parsed[k - 1]
            });
        }
        self.rows.set_parsed(parsed);
        true
    }

    /// The fast path parses on `threads` workers (on the caller's thread with 1).
    fn set_decode_threads(&mut self, threads: usize) {
        self.rows.set_fast_threads(threads);
    }

    fn set_block_len(&mut self, samples: usize) {
        self.blocks.set_block_len(samples);
    }

    fn next_block(&mut self) -> Result<Option<Block>> {
        let b = self.blocks.next_block(&mut self.rows);
        self.blocks.report.notes.append(&mut self.rows.take_notes());
        b
    }
}
