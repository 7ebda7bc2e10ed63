//! LVM (LabVIEW Measurement) telemetry, read-only (`docs/formats.md`).
//!
//! A text file: the file header (`LabVIEW Measurement`, `Separator`, `Decimal_Separator`,
//! `X_Columns`, … up to `***End_of_Header***`), then segments, each with an optional segment
//! header (`Channels`, `Samples`, `Date`, `Time`, `Y_Unit_Label`, `X_Dimension`, `X0`,
//! `Delta_X`, `***End_of_Header***`), the column headings line (`X_Value`, the channel names,
//! `Comment`) and one row per sample.
//!
//! * Time comes from the X column (`X_Columns` `One`, or the first of `Multi`, whose other X
//!   columns must agree), or from `X0 + i * Delta_X` (`No`). The sample period is the first
//!   segment's `Delta_X`, else the interval of the first two rows, in whole nanoseconds; rows
//!   then follow the CSV reader's rules (jitter within ±25 % is placed on the grid, a longer
//!   interval is a gap, a shorter one an error).
//! * A segment whose time continues the previous one is read as it is; one whose time starts
//!   again (at or before the previous segment's last sample) is appended right after it.
//! * Units: `Y_Unit_Label`, else a `(unit)` or `[unit]` at the end of the channel name, else the
//!   name's suffix (`_psig`).
//! * Streaming, line by line: memory is one block. Errors name the line.
//! * A channel selection ([`BlockSource::select`]) is not native: every channel is
//!   decoded, and [`select`](crate::core::block::select) drops the others from the blocks.

mod rows;

use std::fs::File;
use std::io::BufReader;
use std::path::{Path, PathBuf};

use crate::core::block::{Block, BlockSource, Channel, Header, ReadReport};
use crate::core::error::{ErrorKind, LvmKind, Position, Result, TelemetryError};
use crate::core::range::TimeRange;
use crate::core::rows::RowBlocks;
use crate::core::text::{text_start, LineLimit};

use rows::LvmRows;

/// Streaming LVM telemetry reader.
pub struct LvmSource {
    path: PathBuf,
    header: Header,
    rows: LvmRows,
    blocks: RowBlocks,
}

impl LvmSource {
    /// Open keeping only rows with `from <= t <= to` (seconds).
    pub fn open(path: &Path, range: TimeRange) -> Result<Self> {
        let range_ns = range.ns(path)?;
        let file = File::open(path).map_err(|e| TelemetryError::io(path, "cannot open", e))?;
        let mut br = BufReader::with_capacity(1 << 20, LineLimit::new(file));
        text_start(path, &mut br)?;
        let mut rows = LvmRows::new(path, br, range_ns);
        let comments = rows.file_header()?;
        let mut blocks = RowBlocks::new(path);
        // The first row fixes the channels; the period is Delta_X, else the first interval.
        let first = rows.read_row()?;
        let Some(first) = first else {
            return Err(TelemetryError::new(
                path,
                Position::File,
                if rows.names.is_empty() {
                    LvmKind::NoHeadings.into()
                } else {
                    ErrorKind::HeaderOnly
                },
            ));
        };
        match rows.period_ns {
            Some(p) => {
                blocks.set_period(p);
                blocks.ahead = Some(first);
            }
            None => {
                let Some(second) = rows.read_row()? else {
                    return Err(TelemetryError::new(
                        path,
                        Position::File,
                        ErrorKind::OneSample,
                    ));
                };
                let dt = second.0 - first.0;
                if dt <= 0 {
                    return Err(TelemetryError::new(
                        path,
                        Position::Line(second.2),
                        ErrorKind::TimeNotIncreasing {
                            t_s: second.0 as f64 * 1e-9,
                        },
                    ));
                }
                // The first interval serves the segment checks while the first rows are read;
                // the period is then estimated from all of them.
                rows.period_ns = Some(dt as u64);
                blocks.start(vec![first, second], || rows.read_row())?;
                rows.period_ns = Some(blocks.period_ns);
            }
        }
        let period = blocks.period_ns;
        let channels = rows
            .names
            .iter()
            .enumerate()
            .map(|(j, name)| {
                // The unit label, else what the name says (`Channel::from_column`).
                let mut ch = Channel::from_column(name);
                let label = rows.unit_label(j);
                if !label.is_empty() {
                    ch.unit = label;
                }
                ch
            })
            .collect();
        Ok(Self {
            path: path.to_path_buf(),
            header: Header {
                channels,
                period_ns: period,
                comments,
            },
            rows,
            blocks,
        })
    }
}

impl BlockSource for LvmSource {
    fn header(&self) -> &Header {
        &self.header
    }

    fn report(&self) -> &ReadReport {
        &self.blocks.report
    }

    fn path(&self) -> &Path {
        &self.path
    }

    fn describe(&self) -> Vec<String> {
        let mut d = vec![self.rows.describe()];
        d.extend(self.blocks.report.warnings());
        d
    }

    fn set_block_len(&mut self, samples: usize) {
        self.blocks.set_block_len(samples);
    }

    fn next_block(&mut self) -> Result<Option<Block>> {
        let rows = &mut self.rows;
        self.blocks.next_block(&mut || rows.read_row())
    }
}
