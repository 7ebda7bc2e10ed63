//! CSV telemetry: `#` comment lines, a header row, then one row per sample with
//! the time column `t_s` first or anywhere.
//!
//! Dialects of DAQ exports (`docs/formats.md`): a UTF-8 BOM, CRLF line ends, `;` or tab
//! separators (found from the header line), decimal commas (with `;` or tab separators),
//! quoted header names and a time column in milliseconds (`t_ms`) are read; CR-only line ends
//! are refused with a message that says what to do.
//!
//! Metadata conventions (written by `wip`, read back exactly):
//! * `# wip.channel: NAME; unit=UNIT; sensor=TEXT; topic=TOPIC` describes one column;
//! * every other `#` line is free text, kept in order.
//!
//! Reading: the sample period is estimated from the first [`PERIOD_ROWS`] rows
//! ([`estimate_period_ns`]), in whole nanoseconds. A row whose interval is within ±25 % of the
//! period continues the block (timing jitter is not kept: samples sit on the nominal grid); a
//! longer interval is a gap (a new block starts at the row's own time and the gap is reported);
//! a time that does not increase, or an interval below 75 % of the period (a rate change), is
//! an error naming the line. A row more than [`GRID_TOLERANCE`] of a period off its place on
//! the grid restarts the grid there (reported), or is an error when the offset grew as a rate
//! change makes it grow. Empty cells, `nan` and `null` are dropouts (NaN); in a column without
//! a unit any other text is a dropout too (reported), and a column without a unit that holds
//! only text in the first rows is not read. Columns of the same name are named by their place
//! (`p_vent_psig (column 4)`). Memory is one block and the first rows, whatever the file length.

use std::collections::VecDeque;
use std::fs::File;
use std::io::{BufRead, BufReader, Read, Write};
use std::path::{Path, PathBuf};

use crate::atomic::AtomicFile;
use crate::block::{
    block_len, with_place, Block, BlockSource, Channel, Gap, Header, ReadReport, Resync,
    GRID_TOLERANCE,
};
use crate::error::{ErrorKind, Position, Result, TelemetryError};
use crate::plain::{Field, Layout, Next, PlainRows, RowRun};

pub const TIME_COLUMN: &str = "t_s";
const CHANNEL_TAG: &str = "wip.channel:";

fn parse_channel_meta(line: &str) -> Option<(String, Vec<(String, String)>)> {
    let rest = line.strip_prefix(CHANNEL_TAG)?.trim();
    let mut parts = rest.split(';');
    let name = parts.next()?.trim().to_string();
    let kv = parts
        .filter_map(|p| p.split_once('='))
        .map(|(k, v)| (k.trim().to_string(), v.trim().to_string()))
        .collect();
    Some((name, kv))
}

/// Parse one cell: a number, or a dropout (empty, `nan`, `null`, `NaN`).
fn parse_cell(s: &[u8]) -> Option<f64> {
    let s = std::str::from_utf8(s).ok()?.trim();
    if s.is_empty() || s.eq_ignore_ascii_case("nan") || s.eq_ignore_ascii_case("null") {
        return Some(f64::NAN);
    }
    s.parse::<f64>().ok()
}

/// Longest line accepted, bytes. A hostile file of one endless line would otherwise make the
/// reader buffer all of it.
pub const MAX_LINE: usize = 1 << 20;

/// Most columns a header may have. Every column is a channel with a block buffer of its own, so
/// a hostile header of a million empty names would otherwise take gigabytes.
pub const MAX_COLUMNS: usize = 1024;

/// A reader that fails on a line longer than [`MAX_LINE`], naming the line.
pub struct LineLimit<R> {
    inner: R,
    since_newline: usize,
    line: u64,
}

impl<R> LineLimit<R> {
    pub fn new(inner: R) -> Self {
        Self::from_line(inner, 1)
    }

    /// `inner` starts at file line `line`.
    pub fn from_line(inner: R, line: u64) -> Self {
        Self {
            inner,
            since_newline: 0,
            line,
        }
    }
}

impl<R: std::io::Read> std::io::Read for LineLimit<R> {
    fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
        let n = self.inner.read(buf)?;
        for &b in &buf[..n] {
            if b == b'\n' {
                self.since_newline = 0;
                self.line += 1;
            } else {
                self.since_newline += 1;
                if self.since_newline > MAX_LINE {
                    return Err(std::io::Error::new(
                        std::io::ErrorKind::InvalidData,
                        LineTooLong(self.line),
                    ));
                }
            }
        }
        Ok(n)
    }
}

/// The payload of the I/O error [`LineLimit`] raises, so that the reader can report it as
/// [`ErrorKind::LineTooLong`].
#[derive(Debug)]
struct LineTooLong(u64);

impl std::fmt::Display for LineTooLong {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "line {} is longer than {MAX_LINE} bytes", self.0)
    }
}

impl std::error::Error for LineTooLong {}

/// An I/O error of `path`, or [`ErrorKind::LineTooLong`] if [`LineLimit`] raised it.
pub(crate) fn read_error(path: &Path, e: std::io::Error) -> TelemetryError {
    match e.get_ref().and_then(|i| i.downcast_ref::<LineTooLong>()) {
        Some(LineTooLong(line)) => TelemetryError::new(
            path,
            Position::File,
            ErrorKind::LineTooLong {
                line: *line,
                limit: MAX_LINE,
            },
        ),
        None => TelemetryError::io(path, "read failed", e),
    }
}

/// A data row: time (ns), values, file line.
pub(crate) type Row = (i64, Vec<f64>, u64);

/// Where [`RowBlocks`] takes its rows from: one at a time, or, from a reader that parsed ahead,
/// runs of them in columns.
pub(crate) trait RowSource {
    /// The next row (the first of the current run, if there is one).
    fn read_row(&mut self) -> Result<Option<Row>>;

    /// Rows parsed ahead, at least one not taken, if the reader has them ready now.
    fn run(&mut self) -> Option<&mut RowRun> {
        None
    }
}

impl<F: FnMut() -> Result<Option<Row>>> RowSource for F {
    fn read_row(&mut self) -> Result<Option<Row>> {
        self()
    }
}

/// Rows read at the start of a file to find its sample period.
pub const PERIOD_ROWS: usize = 1000;

/// An estimated sample rate within this many parts per million of a whole number of hertz is
/// taken as that rate (the timestamps' rounding, not the DAQ clock, makes the difference).
pub const RATE_SNAP_PPM: f64 = 10.0;

/// A row whose offset from the sample grid grew by more than this fraction of a period per row
/// since the grid's last start marks a change of the sample rate (an error), not drift...
const RATE_CHANGE_PER_ROW: f64 = 0.01;
/// ... once the grid has held this many rows; sooner, a row off the grid is a single late or
/// early timestamp (the grid restarts at it) unless the grid restarted, off the same way, within
/// the last [`RATE_CHANGE_REPEAT_ROWS`] rows: a rate that changed makes the restarts repeat.
const RATE_CHANGE_MIN_ROWS: u64 = 8;
const RATE_CHANGE_REPEAT_ROWS: u64 = 50;

/// The sample period of rows at times `t_ns` (the first rows of a file), whole nanoseconds.
///
/// The intervals up to the first one that does not increase are used. Their median over the
/// first 16 fixes a band of ±25 %; the run of intervals in the band from the first one in it
/// gives the estimate: the median of `(t[i + h] - t[i]) / h` with `h` half the run, which a
/// jittered row or a few outliers do not move and in which the timestamps' rounding is divided
/// by `h`. A rate within [`RATE_SNAP_PPM`] of a whole number of hertz is snapped to it.
pub(crate) fn estimate_period_ns(t_ns: &[i64]) -> u64 {
    let d: Vec<i128> = t_ns
        .windows(2)
        .map(|w| w[1] as i128 - w[0] as i128)
        .take_while(|&x| x > 0)
        .collect();
    if d.is_empty() {
        return 1;
    }
    let mut head: Vec<i128> = d.iter().take(16).copied().collect();
    head.sort_unstable();
    let med = head[head.len() / 2];
    let in_band = |x: i128| 4 * x >= 3 * med && 4 * x <= 5 * med;
    let start = d.iter().position(|&x| in_band(x)).unwrap_or(0);
    let m = d[start..]
        .iter()
        .take_while(|&&x| in_band(x))
        .count()
        .max(1);
    let t = &t_ns[start..=start + m];
    let h = (m / 2).max(1);
    let mut est: Vec<f64> = (0..=m - h)
        .map(|i| (t[i + h] as i128 - t[i] as i128) as f64 / h as f64)
        .collect();
    est.sort_by(f64::total_cmp);
    let p = est[est.len() / 2];
    let rate = 1e9 / p;
    let r = rate.round();
    let p = if r >= 1.0 && (rate - r).abs() <= RATE_SNAP_PPM * 1e-6 * r {
        1e9 / r
    } else {
        p
    };
    (p.round() as u64).max(1)
}

/// How a row follows the previous one.
enum Follows {
    Next,
    AfterGap,
}

/// Cuts a stream of timed rows into blocks on the sample grid (shared by the CSV and LVM
/// readers). The period is fixed before the first block ([`estimate_period_ns`] over the first
/// [`PERIOD_ROWS`] rows, or given); a row within ±25 % of the period after the previous one
/// continues the block, a longer interval is a gap, a shorter one or a time that does not
/// increase is an error naming the line. Every continuing row is also checked against its place
/// on the grid: beyond [`GRID_TOLERANCE`] of a period the grid restarts at the row (reported in
/// [`ReadReport::resyncs`]), unless the offset grew fast enough to be a rate change (an error).
pub(crate) struct RowBlocks {
    path: PathBuf,
    pub(crate) period_ns: u64,
    /// The block length asked for ([`BlockSource::set_block_len`]); else the profile's.
    len_asked: Option<usize>,
    pub(crate) report: ReadReport,
    /// The row read ahead (the first of the next block).
    pub(crate) ahead: Option<Row>,
    /// Rows read at the start (to find the period), after `ahead`, and the error that ended
    /// that read.
    queue: VecDeque<Row>,
    queued_error: Option<TelemetryError>,
    /// Where the next block starts on the grid when it continues the previous one.
    grid_next: Option<i64>,
    /// Where the grid last started: time, file line, rows placed on it since.
    anchor: (i64, u64, u64),
    /// The file line of the last restart of the grid at a row off it, and whether that row was
    /// late.
    last_resync: Option<(u64, bool)>,
    /// An error found after samples that are still to be delivered.
    error: Option<TelemetryError>,
    done: bool,
}

impl RowBlocks {
    pub(crate) fn new(path: &Path) -> Self {
        Self {
            path: path.to_path_buf(),
            period_ns: 0,
            len_asked: None,
            report: ReadReport::default(),
            ahead: None,
            queue: VecDeque::new(),
            queued_error: None,
            grid_next: None,
            anchor: (0, 0, 0),
            last_resync: None,
            error: None,
            done: false,
        }
    }

    pub(crate) fn set_period(&mut self, period_ns: u64) {
        self.period_ns = period_ns;
    }

    /// Blocks of up to `samples` samples from the next one on ([`BlockSource::set_block_len`]).
    pub(crate) fn set_block_len(&mut self, samples: usize) {
        self.len_asked = Some(samples.max(1));
    }

    /// Samples per block: the length asked for, else the profile's for the period.
    fn block_len(&self) -> usize {
        self.len_asked.unwrap_or_else(|| block_len(self.period_ns))
    }

    /// Read the first rows (after `read`, rows already read) up to [`PERIOD_ROWS`] and fix the
    /// period from them. An error before two rows are read is returned; a later one comes after
    /// the rows before it.
    pub(crate) fn start(
        &mut self,
        read: Vec<Row>,
        mut read_row: impl FnMut() -> Result<Option<Row>>,
    ) -> Result<()> {
        let mut rows = VecDeque::from(read);
        while rows.len() < PERIOD_ROWS {
            match read_row() {
                Ok(Some(r)) => rows.push_back(r),
                Ok(None) => break,
                Err(e) if rows.len() >= 2 => {
                    self.queued_error = Some(e);
                    break;
                }
                Err(e) => return Err(e),
            }
        }
        let err = |at, kind| TelemetryError::new(&self.path, at, kind);
        match rows.len() {
            0 => return Err(err(Position::File, ErrorKind::HeaderOnly)),
            1 => return Err(err(Position::File, ErrorKind::OneSample)),
            _ => {}
        }
        if rows[1].0 <= rows[0].0 {
            return Err(err(
                Position::Line(rows[1].2),
                ErrorKind::TimeNotIncreasing {
                    t_s: rows[1].0 as f64 * 1e-9,
                },
            ));
        }
        let times: Vec<i64> = rows.iter().map(|r| r.0).collect();
        self.set_period(estimate_period_ns(&times));
        self.ahead = rows.pop_front();
        self.queue = rows;
        Ok(())
    }

    /// The rows read at the start and not yet in a block (`ahead` first).
    pub(crate) fn queued_rows_mut(&mut self) -> impl Iterator<Item = &mut Row> {
        self.ahead.iter_mut().chain(self.queue.iter_mut())
    }

    fn pull(&mut self, src: &mut impl RowSource) -> Result<Option<Row>> {
        if let Some(r) = self.queue.pop_front() {
            return Ok(Some(r));
        }
        if let Some(e) = self.queued_error.take() {
            return Err(e);
        }
        src.read_row()
    }

    /// Place the rows of `run` from its position on, as long as each is the next sample on
    /// the grid within the tolerance and the block has room: what the row-by-row loop of
    /// [`RowBlocks::next_block`] does with such a row, for many at once. The first row that is
    /// anything else is left for that loop.
    fn place_run(
        &mut self,
        run: &mut RowRun,
        values: &mut [Vec<f64>],
        t0: i64,
        n: &mut usize,
        last_t: &mut i64,
    ) {
        let p = self.period_ns as i64;
        let p128 = p as i128;
        let tolerance = GRID_TOLERANCE * p as f64;
        let start = run.pos;
        let end = run.len().min(start + self.block_len().saturating_sub(*n));
        let (mut i, mut prev, mut max_off) = (start, *last_t, 0u64);
        while i < end {
            let t = run.t_ns[i];
            let dt = t as i128 - prev as i128;
            if dt <= 0 || 4 * dt < 3 * p128 || 4 * dt > 5 * p128 {
                break;
            }
            let on_grid = t0.saturating_add(((*n + i - start) as i64).saturating_mul(p));
            let Ok(off) = u64::try_from((t as i128 - on_grid as i128).unsigned_abs()) else {
                break;
            };
            if off as f64 > tolerance {
                break;
            }
            max_off = max_off.max(off);
            prev = t;
            i += 1;
        }
        let k = i - start;
        if k == 0 {
            return;
        }
        for (v, c) in values.iter_mut().zip(&run.cols) {
            v.extend_from_slice(&c[start..i]);
        }
        run.pos = i;
        *n += k;
        *last_t = prev;
        self.anchor.2 += k as u64;
        // The largest offset in seconds is the seconds of the largest offset (both conversions
        // are monotone).
        self.report.max_grid_offset_s = self.report.max_grid_offset_s.max(max_off as f64 * 1e-9);
    }

    /// The next block, pulling rows from `src`. Everything read before an error is delivered
    /// first; the error comes with the next call.
    pub(crate) fn next_block(&mut self, src: &mut impl RowSource) -> Result<Option<Block>> {
        if let Some(e) = self.error.take() {
            self.done = true;
            return Err(e);
        }
        if self.done {
            return Ok(None);
        }
        let Some((t_first, first, first_line)) = self.ahead.take() else {
            self.done = true;
            return Ok(None);
        };
        let t0 = match self.grid_next.take() {
            Some(t) => t,
            None => {
                self.anchor = (t_first, first_line, 0);
                t_first
            }
        };
        let mut values: Vec<Vec<f64>> = first
            .iter()
            .map(|x| {
                let mut v = Vec::with_capacity(self.block_len());
                v.push(*x);
                v
            })
            .collect();
        let p = self.period_ns as i64;
        let mut n = 1usize;
        let mut last_t = t_first;
        loop {
            if self.queue.is_empty() && self.queued_error.is_none() {
                if let Some(run) = src.run() {
                    self.place_run(run, &mut values, t0, &mut n, &mut last_t);
                    if run.remaining() == 0 {
                        continue;
                    }
                }
            }
            let row = match self.pull(src) {
                Ok(Some(r)) => r,
                Ok(None) => break,
                Err(e) => {
                    self.error = Some(e);
                    break;
                }
            };
            match self.follows(last_t, &row) {
                Err(e) => {
                    self.error = Some(e);
                    break;
                }
                Ok(Follows::AfterGap) => {
                    self.report.gaps.push(Gap {
                        after_s: last_t as f64 * 1e-9,
                        missing_s: (row.0 as i128 - last_t as i128 - p as i128) as f64 * 1e-9,
                    });
                    self.ahead = Some(row);
                    break;
                }
                Ok(Follows::Next) => {
                    let on_grid = t0.saturating_add((n as i64).saturating_mul(p));
                    let off = row.0 as i128 - on_grid as i128;
                    self.anchor.2 += 1;
                    let off_abs = off.unsigned_abs() as f64;
                    if off_abs > GRID_TOLERANCE * p as f64 {
                        let (t_a, line_a, k) = self.anchor;
                        let repeated = self.last_resync.is_some_and(|(line, late)| {
                            late == (off > 0)
                                && row.2.saturating_sub(line) <= RATE_CHANGE_REPEAT_ROWS
                        });
                        let growing = k >= RATE_CHANGE_MIN_ROWS
                            && off_abs > RATE_CHANGE_PER_ROW * p as f64 * k as f64;
                        if growing || repeated {
                            self.error = Some(TelemetryError::new(
                                &self.path,
                                Position::Line(row.2),
                                ErrorKind::PeriodChange {
                                    period_s: p as f64 / 1e9,
                                    new_period_s: ((row.0 as i128 - t_a as i128) as f64 / k as f64)
                                        .round()
                                        / 1e9,
                                    since_line: line_a,
                                    offset_s: off as f64 / 1e9,
                                },
                            ));
                            break;
                        }
                        self.last_resync = Some((row.2, off > 0));
                        self.report.resyncs += 1;
                        self.report.first_resync.get_or_insert(Resync {
                            line: row.2,
                            t_s: row.0 as f64 / 1e9,
                            offset_s: off as f64 / 1e9,
                            period_ns: self.period_ns,
                        });
                        self.ahead = Some(row);
                        break;
                    }
                    self.report.max_grid_offset_s =
                        self.report.max_grid_offset_s.max(off_abs * 1e-9);
                    if n == self.block_len() {
                        self.grid_next = Some(on_grid);
                        self.ahead = Some(row);
                        break;
                    }
                    for (v, x) in values.iter_mut().zip(&row.1) {
                        v.push(*x);
                    }
                    n += 1;
                    last_t = row.0;
                }
            }
        }
        self.report.samples += n as u64;
        self.report.blocks += 1;
        self.report.dropouts += values.iter().flatten().filter(|x| x.is_nan()).count() as u64;
        Ok(Some(Block { t0_ns: t0, values }))
    }

    fn follows(&self, last_t: i64, row: &Row) -> Result<Follows> {
        let p = self.period_ns as i128;
        let dt = row.0 as i128 - last_t as i128;
        let err = |kind| TelemetryError::new(&self.path, Position::Line(row.2), kind);
        if dt <= 0 {
            return Err(err(ErrorKind::TimeGoesBack {
                t_s: row.0 as f64 * 1e-9,
                previous_s: last_t as f64 * 1e-9,
            }));
        }
        if 4 * dt < 3 * p {
            return Err(err(ErrorKind::ShortInterval {
                dt_s: dt as f64 * 1e-9,
                period_s: p as f64 * 1e-9,
            }));
        }
        Ok(if 4 * dt > 5 * p {
            Follows::AfterGap
        } else {
            Follows::Next
        })
    }
}

/// Time column names accepted (case-insensitive), with the factor from the column's unit to
/// nanoseconds. `wip` writes `t_s`.
pub const TIME_COLUMNS: [(&str, f64); 8] = [
    ("t_s", 1e9),
    ("time_s", 1e9),
    ("time (s)", 1e9),
    ("time [s]", 1e9),
    ("t_ms", 1e6),
    ("time_ms", 1e6),
    ("time (ms)", 1e6),
    ("time [ms]", 1e6),
];

/// The factor to nanoseconds of a time column named `name`, if it is one.
pub fn time_column_factor(name: &str) -> Option<f64> {
    let n = name.trim();
    TIME_COLUMNS
        .iter()
        .find(|(t, _)| t.eq_ignore_ascii_case(n))
        .map(|(_, f)| *f)
}

/// The separator of a header line: the most frequent of `,`, `;` and tab outside double
/// quotes (`,` when there is none or on a tie).
fn detect_separator(line: &str) -> u8 {
    let mut counts = [0usize; 3];
    let mut quoted = false;
    for b in line.bytes() {
        match b {
            b'"' => quoted = !quoted,
            b',' if !quoted => counts[0] += 1,
            b';' if !quoted => counts[1] += 1,
            b'\t' if !quoted => counts[2] += 1,
            _ => {}
        }
    }
    let seps = [b',', b';', b'\t'];
    let mut best = 0;
    for i in 1..3 {
        if counts[i] > counts[best] {
            best = i;
        }
    }
    seps[best]
}

/// Parse one cell: a number, or a dropout (empty, `nan`, `null`, `NaN`). With
/// `decimal_comma`, a `,` is the decimal mark.
pub(crate) fn parse_number(s: &[u8], decimal_comma: bool) -> Option<f64> {
    if decimal_comma && s.contains(&b',') {
        let mut buf = [0u8; 64];
        if s.len() > buf.len() {
            return None;
        }
        for (d, &c) in buf.iter_mut().zip(s) {
            *d = if c == b',' { b'.' } else { c };
        }
        return parse_cell(&buf[..s.len()]);
    }
    parse_cell(s)
}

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

/// The row reader of a CSV file.
struct CsvRows {
    path: PathBuf,
    rdr: RowReader,
    /// File line of the header row (1-based).
    header_line: u64,
    time_col: usize,
    /// Nanoseconds per unit of the time column.
    time_factor: f64,
    /// Fields of a row (the header's).
    ncols: usize,
    value_cols: Vec<usize>,
    names: Vec<String>,
    /// Per channel: it has no unit, so a cell that is not a number is read as a dropout (a
    /// column of notes) instead of failing the file; and how many such cells were met.
    lenient: Vec<bool>,
    text_seen: Vec<u64>,
    /// Per channel: its cells are parsed ([`BlockSource::select`]); a row holds the values of
    /// these channels only.
    parsed: Vec<bool>,
    decimal_comma: bool,
    record: csv::ByteRecord,
    /// Notes for the read report, not yet handed over.
    notes: Vec<String>,
    from_ns: Option<i64>,
    to_ns: Option<i64>,
    separator: u8,
    /// File offset of `rdr`'s first byte.
    rdr_offset: u64,
    fast: Fast,
    /// Bytes of a fast-path chunk.
    chunk_bytes: u64,
    /// Rows of the fast path not yet taken.
    run: RowRun,
}

/// The fast path of a CSV file ([`crate::plain`]).
enum Fast {
    /// Not for this file (a stream, or a time range), or stopped: rows come from `rdr`.
    Off,
    /// To start at the next row read after the first rows, on this many threads.
    Ready(usize),
    On(PlainRows),
    /// The fast path read the file to its end, this many bytes.
    Ended(u64),
    /// Going on row by row failed (the file could not be opened again): the error, once.
    Failed(Option<TelemetryError>),
}

/// The row reader of a file's data. A row ends at `\n` only, so that every record's line is
/// its file line (with CSV's default `\r\n`, the `\n` of a CRLF line end would be read as the
/// start of the next record, one line too early); the `\r` of a CRLF line end is then the last
/// cell's, and [`CsvRows::cell`] drops it.
type RowReader = csv::Reader<BufReader<LineLimit<Box<dyn Read + Send>>>>;

fn row_reader(separator: u8, br: BufReader<LineLimit<Box<dyn Read + Send>>>) -> RowReader {
    csv::ReaderBuilder::new()
        .has_headers(false)
        .flexible(true)
        .delimiter(separator)
        .terminator(csv::Terminator::Any(b'\n'))
        .from_reader(br)
}

/// The start of a text file: a UTF-8 BOM is skipped (and reported); CR-only line ends are
/// refused before they can look like one endless line.
pub(crate) fn text_start<R: BufRead>(path: &Path, br: &mut R) -> Result<bool> {
    let buf = br.fill_buf().map_err(|e| read_error(path, e))?;
    let bom = buf.starts_with(b"\xEF\xBB\xBF");
    let body = if bom { &buf[3..] } else { buf };
    if let Some(i) = body.iter().position(|&b| b == b'\n' || b == b'\r') {
        if body[i] == b'\r' && body.get(i + 1).is_some_and(|&b| b != b'\n') {
            return Err(TelemetryError::new(
                path,
                Position::Line(1),
                ErrorKind::CrOnly,
            ));
        }
    }
    if bom {
        br.consume(3);
    }
    Ok(bom)
}

impl CsvSource {
    /// Open keeping only rows with `from <= t_s <= to`.
    pub fn open_range(path: &Path, range_s: (Option<f64>, Option<f64>)) -> Result<Self> {
        let file = File::open(path).map_err(|e| TelemetryError::io(path, "cannot open", e))?;
        let mut src = Self::from_reader(Box::new(file), path, range_s)?;
        if range_s == (None, None) {
            src.rows.fast = Fast::Ready(1);
        }
        Ok(src)
    }

    /// [`CsvSource::open_range`] without the fast path: every row through the row-by-row
    /// reader, the reference the fast path is tested and fuzzed against.
    pub fn open_row_by_row(path: &Path, range_s: (Option<f64>, Option<f64>)) -> Result<Self> {
        let file = File::open(path).map_err(|e| TelemetryError::io(path, "cannot open", e))?;
        Self::from_reader(Box::new(file), path, range_s)
    }

    /// Read CSV telemetry from `reader` (a pipe, a growing file), named `path` in messages.
    pub fn from_reader(
        reader: Box<dyn Read + Send>,
        path: &Path,
        range_s: (Option<f64>, Option<f64>),
    ) -> Result<Self> {
        let (from_ns, to_ns) = crate::range_ns(path, range_s)?;
        let mut br = BufReader::with_capacity(1 << 20, LineLimit::new(reader));
        let bom = text_start(path, &mut br)?;
        let mut comments = Vec::new();
        let mut metas = Vec::new();
        let mut line_no = 0u64;
        let mut header_bytes = if bom { 3u64 } else { 0 };
        let mut line = String::new();
        // Comment preamble, then the header row.
        let (header_row, crlf) = loop {
            line.clear();
            let n = br.read_line(&mut line).map_err(|e| read_error(path, e))?;
            if n == 0 {
                return Err(TelemetryError::new(
                    path,
                    Position::File,
                    ErrorKind::NoHeader,
                ));
            }
            line_no += 1;
            header_bytes += n as u64;
            let l = line.trim_end_matches(['\n', '\r']);
            if let Some(c) = l.strip_prefix('#') {
                let c = c.strip_prefix(' ').unwrap_or(c);
                match parse_channel_meta(c) {
                    Some(m) => metas.push(m),
                    None => comments.push(c.to_string()),
                }
                continue;
            }
            if l.trim().is_empty() {
                continue;
            }
            break (l.to_string(), line.ends_with("\r\n"));
        };
        let separator = detect_separator(&header_row);
        let names: Vec<String> = csv::ReaderBuilder::new()
            .has_headers(false)
            .flexible(true)
            .delimiter(separator)
            .from_reader(header_row.as_bytes())
            .records()
            .next()
            .and_then(|r| r.ok())
            .map(|r| {
                r.iter()
                    .map(|s| s.trim().trim_matches('"').trim().to_string())
                    .collect()
            })
            .unwrap_or_default();
        if names.len() > MAX_COLUMNS {
            return Err(TelemetryError::new(
                path,
                Position::Line(line_no),
                ErrorKind::TooManyColumns {
                    found: names.len(),
                    limit: MAX_COLUMNS,
                },
            ));
        }
        let Some((time_col, time_factor)) = names
            .iter()
            .enumerate()
            .find_map(|(i, n)| time_column_factor(n).map(|f| (i, f)))
        else {
            return Err(TelemetryError::new(
                path,
                Position::Line(line_no),
                ErrorKind::NoTimeColumn {
                    time_column: TIME_COLUMN,
                    columns: names.join(", "),
                },
            ));
        };
        // The time column once: a second column of the same name would be a second clock.
        if let Some(j) = names
            .iter()
            .enumerate()
            .skip(time_col + 1)
            .find(|(_, n)| n.eq_ignore_ascii_case(&names[time_col]))
            .map(|(j, _)| j)
        {
            return Err(TelemetryError::new(
                path,
                Position::Line(line_no),
                ErrorKind::DuplicateTimeColumn {
                    name: names[time_col].clone(),
                    first: time_col + 1,
                    second: j + 1,
                },
            ));
        }
        let mut notes = Vec::new();
        let mut channels = Vec::new();
        let mut value_cols = Vec::new();
        for (i, n) in names.iter().enumerate() {
            if i == time_col {
                continue;
            }
            if n.is_empty() {
                return Err(TelemetryError::new(
                    path,
                    Position::Line(line_no),
                    ErrorKind::UnnamedColumn { column: i + 1 },
                ));
            }
            let mut ch = Channel::from_column(n);
            if let Some((_, kv)) = metas.iter().find(|(name, _)| name == n) {
                for (k, v) in kv {
                    match k.as_str() {
                        "unit" => ch.unit = v.clone(),
                        "sensor" => ch.sensor = v.clone(),
                        "topic" => ch.topic = v.clone(),
                        _ => {}
                    }
                }
            }
            // A duplicated name: every column of it is named by its place, so that none is
            // taken for the channel silently (`Header::role_index` refuses the bare name).
            let same: Vec<usize> = (0..names.len())
                .filter(|&j| j != time_col && names[j] == *n)
                .collect();
            if same.len() > 1 {
                let place = format!("column {}", i + 1);
                ch.name = with_place(n, &place);
                ch.topic = with_place(&ch.topic, &place);
                if same[0] == i {
                    let places: Vec<String> = same
                        .iter()
                        .map(|j| format!("`{}`", with_place(n, &format!("column {}", j + 1))))
                        .collect();
                    notes.push(format!(
                        "{} columns are named `{n}`: read as {}",
                        same.len(),
                        places.join(", ")
                    ));
                }
            }
            channels.push(ch);
            value_cols.push(i);
        }
        let rdr = row_reader(separator, br);
        let decimal_comma = separator != b',';
        let mut rows = CsvRows {
            path: path.to_path_buf(),
            rdr,
            header_line: line_no,
            time_col,
            time_factor,
            ncols: names.len(),
            lenient: channels.iter().map(|c| c.unit.is_empty()).collect(),
            text_seen: vec![0; channels.len()],
            parsed: vec![true; channels.len()],
            value_cols,
            names: channels.iter().map(|c| c.name.clone()).collect(),
            decimal_comma,
            record: csv::ByteRecord::new(),
            notes: Vec::new(),
            from_ns,
            to_ns,
            separator,
            rdr_offset: header_bytes,
            fast: Fast::Off,
            chunk_bytes: crate::plain::CHUNK,
            run: RowRun::default(),
        };
        let mut blocks = RowBlocks::new(path);
        blocks.start(Vec::new(), || rows.read_row())?;
        // A column without a unit whose every cell in the first rows is text (a timestamp, a
        // note) is no channel: it is dropped and not read further.
        let read = blocks.queued_rows_mut().count() as u64;
        let text: Vec<usize> = (0..channels.len())
            .filter(|&k| rows.lenient[k] && rows.text_seen[k] == read)
            .collect();
        rows.notes.clear();
        for &k in &text {
            notes.push(format!(
                "column {} `{}` holds text, not numbers: not read",
                rows.value_cols[k] + 1,
                rows.names[k]
            ));
        }
        for &k in text.iter().rev() {
            channels.remove(k);
            rows.value_cols.remove(k);
            rows.names.remove(k);
            rows.lenient.remove(k);
            rows.text_seen.remove(k);
            rows.parsed.remove(k);
            for r in blocks.queued_rows_mut() {
                r.1.remove(k);
            }
        }
        // Text met in the first rows of the other columns without a unit.
        for k in 0..channels.len() {
            if rows.lenient[k] && rows.text_seen[k] > 0 {
                notes.push(rows.text_note(k));
            }
        }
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
                decimal_comma,
                bom,
                crlf,
                time_column: names[time_col].clone(),
            },
        })
    }

    /// Parse the fast path's chunks of `bytes` (1 MiB by default) from here on. Small chunks
    /// put many chunk boundaries into a small file: the tests and the fuzzer use them.
    pub fn set_chunk_bytes(&mut self, bytes: u64) {
        self.rows.chunk_bytes = bytes.max(1);
    }

    /// The dialect the file was read in.
    pub fn dialect(&self) -> &Dialect {
        &self.dialect
    }
}

impl CsvRows {
    fn err(&self, line: u64, kind: ErrorKind) -> TelemetryError {
        TelemetryError::new(&self.path, Position::Line(line), kind)
    }

    /// A cell that is not a number: with `,` as the separator, a quoted decimal comma gets
    /// its own message.
    fn bad_cell(&self, line: u64, column: String, raw: &[u8]) -> TelemetryError {
        let text = String::from_utf8_lossy(raw).into_owned();
        if !self.decimal_comma && raw.contains(&b',') && parse_number(raw, true).is_some() {
            return self.err(line, ErrorKind::DecimalComma { column, text });
        }
        self.err(line, ErrorKind::BadCell { column, text })
    }

    /// The note on text cells in channel `k` (a column without a unit).
    fn text_note(&self, k: usize) -> String {
        format!(
            "column `{}` (no unit) has cells that are not numbers, read as dropouts",
            self.names[k]
        )
    }

    /// The fast path's layout of a row: the time, the parsed channels' values in order, the
    /// other fields skipped.
    fn layout(&self) -> Layout {
        let mut fields = vec![Field::Skip; self.ncols];
        fields[self.time_col] = Field::Time;
        let mut values = 0;
        for (k, &c) in self.value_cols.iter().enumerate() {
            if self.parsed[k] {
                fields[c] = Field::Value(values);
                values += 1;
            }
        }
        Layout {
            separator: self.separator,
            decimal_comma: self.decimal_comma,
            fields,
            values,
            time_factor: self.time_factor,
        }
    }

    /// Refill the run from the fast path (starting it if it is ready); `false` when the fast
    /// path has no rows: the file has ended (`Fast::Ended`), `rdr` goes on (`Fast::Off`) or
    /// cannot (`Fast::Failed`).
    fn fetch(&mut self) -> bool {
        if let Fast::Ready(threads) = self.fast {
            let pos = self.rdr.position();
            let base = self.rdr_offset + pos.byte();
            let line = self.header_line + pos.line();
            let at = (base, line);
            self.fast =
                match PlainRows::start(&self.path, self.layout(), at, self.chunk_bytes, threads) {
                    Some(p) => Fast::On(p),
                    None => Fast::Off,
                };
        }
        let Fast::On(p) = &mut self.fast else {
            return false;
        };
        match p.next() {
            Next::Run(r) => {
                self.run = r;
                return true;
            }
            Next::End => self.fast = Fast::Ended(p.offset()),
            Next::Stop { offset, line } => {
                self.fast = match self.reopen(offset, line) {
                    Ok(()) => Fast::Off,
                    Err(e) => Fast::Failed(Some(e)),
                }
            }
        }
        false
    }

    /// Go on row by row from byte `offset`, the start of file line `line`.
    fn reopen(&mut self, offset: u64, line: u64) -> Result<()> {
        let mut f =
            File::open(&self.path).map_err(|e| TelemetryError::io(&self.path, "cannot open", e))?;
        std::io::Seek::seek(&mut f, std::io::SeekFrom::Start(offset))
            .map_err(|e| TelemetryError::io(&self.path, "seek failed", e))?;
        let inner: Box<dyn Read + Send> = Box::new(f);
        self.rdr = row_reader(
            self.separator,
            BufReader::with_capacity(1 << 20, LineLimit::from_line(inner, line)),
        );
        self.rdr_offset = offset;
        self.header_line = line - 1;
        Ok(())
    }

    /// Bytes of the file read.
    fn bytes_read(&self) -> u64 {
        match &self.fast {
            Fast::On(p) => p.offset(),
            Fast::Ended(bytes) => *bytes,
            _ => self.rdr_offset + self.rdr.position().byte(),
        }
    }

    /// Next data row: (time ns, values, file line).
    fn read_row(&mut self) -> Result<Option<Row>> {
        loop {
            if self.run.remaining() > 0 {
                return Ok(Some(self.run.take()));
            }
            if !self.fetch() {
                return match &mut self.fast {
                    Fast::Ended(_) => Ok(None),
                    Fast::Failed(e) => e.take().map_or(Ok(None), Err),
                    Fast::Off | Fast::Ready(_) | Fast::On(_) => self.read_row_by_row(),
                };
            }
        }
    }

    /// Field `c` of the record read, without the `\r` of a CRLF line end.
    fn cell(&self, c: usize) -> &[u8] {
        let raw = self.record.get(c).unwrap_or_default();
        match raw.strip_suffix(b"\r") {
            Some(r) if c + 1 == self.record.len() => r,
            _ => raw,
        }
    }

    /// Next data row from `rdr`.
    fn read_row_by_row(&mut self) -> Result<Option<Row>> {
        loop {
            let more = self.rdr.read_byte_record(&mut self.record).map_err(|e| {
                let line = e.position().map_or(0, |p| p.line()) + self.header_line;
                let text = e.to_string();
                match e.into_kind() {
                    csv::ErrorKind::Io(io) => read_error(&self.path, io),
                    _ => self.err(line, ErrorKind::Csv(text)),
                }
            })?;
            if !more {
                return Ok(None);
            }
            let line = self.record.position().map_or(0, |p| p.line()) + self.header_line;
            if self.record.len() == 1
                && self
                    .record
                    .get(0)
                    .is_some_and(|f| f.iter().all(u8::is_ascii_whitespace))
            {
                continue; // blank line
            }
            if self.record.get(0).is_some_and(|f| f.first() == Some(&b'#')) {
                continue; // a comment after the header
            }
            let ncols = self.ncols;
            if self.record.len() != ncols {
                return Err(self.err(
                    line,
                    ErrorKind::FieldCount {
                        expected: ncols,
                        found: self.record.len(),
                    },
                ));
            }
            let t_raw = self.cell(self.time_col);
            let Some(t) = parse_number(t_raw, self.decimal_comma).filter(|t| t.is_finite()) else {
                return Err(self.err(
                    line,
                    ErrorKind::BadTime {
                        text: String::from_utf8_lossy(t_raw).into_owned(),
                    },
                ));
            };
            let t_ns = (t * self.time_factor).round();
            if t_ns.abs() >= 9.0e18 {
                return Err(self.err(
                    line,
                    ErrorKind::TimeOutOfRange {
                        t_s: t * self.time_factor * 1e-9,
                    },
                ));
            }
            let t_ns = t_ns as i64;
            if self.from_ns.is_some_and(|f| t_ns < f) {
                continue;
            }
            if self.to_ns.is_some_and(|to| t_ns > to) {
                return Ok(None);
            }
            let mut vals = Vec::with_capacity(self.value_cols.len());
            for (k, &c) in self.value_cols.iter().enumerate() {
                if !self.parsed[k] {
                    continue;
                }
                let raw = self.cell(c);
                match parse_number(raw, self.decimal_comma) {
                    Some(v) => vals.push(v),
                    None if self.lenient[k] => {
                        if self.text_seen[k] == 0 {
                            self.notes.push(self.text_note(k));
                        }
                        self.text_seen[k] += 1;
                        vals.push(f64::NAN);
                    }
                    None => return Err(self.bad_cell(line, self.names[k].clone(), raw)),
                }
            }
            return Ok(Some((t_ns, vals, line)));
        }
    }
}

impl RowSource for CsvRows {
    fn read_row(&mut self) -> Result<Option<Row>> {
        CsvRows::read_row(self)
    }

    fn run(&mut self) -> Option<&mut RowRun> {
        if self.run.remaining() == 0 && !self.fetch() {
            return None;
        }
        Some(&mut self.run)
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
        self.rows.parsed = parsed;
        true
    }

    /// The fast path parses on `threads` workers (on the caller's thread with 1).
    fn set_decode_threads(&mut self, threads: usize) {
        if let Fast::Ready(t) = &mut self.rows.fast {
            *t = threads.max(1);
        }
    }

    fn set_block_len(&mut self, samples: usize) {
        self.blocks.set_block_len(samples);
    }

    fn next_block(&mut self) -> Result<Option<Block>> {
        let b = self.blocks.next_block(&mut self.rows);
        self.blocks.report.notes.append(&mut self.rows.notes);
        b
    }
}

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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn period_estimate_ignores_a_jittered_row_and_timestamp_rounding() {
        let mut t: Vec<i64> = (0..1000).map(|k| k * 1_000_000).collect();
        t[1] = 1_100_000;
        assert_eq!(estimate_period_ns(&t), 1_000_000, "one jittered row");
        // Epoch times in f64 seconds: steps of about 238 ns.
        let t: Vec<i64> = (0..1000)
            .map(|k| ((1.7e9 + k as f64 * 0.001) * 1e9).round() as i64)
            .collect();
        assert_eq!(estimate_period_ns(&t), 1_000_000, "snapped to 1000 Hz");
        // A real 50 ppm clock error is kept, not snapped.
        let t: Vec<i64> = (0..1000).map(|k| k * 1_000_050).collect();
        assert_eq!(estimate_period_ns(&t), 1_000_050);
        // Two rows: their interval; a rate change after row 3 does not move the estimate.
        assert_eq!(estimate_period_ns(&[0, 20_000]), 20_000);
        assert_eq!(estimate_period_ns(&[0, 1000, 2000, 2500, 3000]), 1000);
    }
}
