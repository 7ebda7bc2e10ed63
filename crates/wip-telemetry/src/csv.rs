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
//! Reading: the sample period comes from the first two rows, rounded to whole nanoseconds.
//! A row whose interval is within ±25 % of the period continues the block (timing jitter is not
//! kept: samples sit on the nominal grid); a longer interval is a gap (a new block starts at the
//! row's own time and the gap is reported); a time that does not increase, or an interval below
//! 75 % of the period (a rate change), is an error naming the line. Empty cells, `nan` and
//! `null` are dropouts (NaN). Memory is one block, whatever the file length.

use std::fs::File;
use std::io::{BufRead, BufReader, Read, Write};
use std::path::{Path, PathBuf};

use crate::atomic::AtomicFile;
use crate::block::{block_len, Block, BlockSource, Channel, Gap, Header, ReadReport};
use crate::error::{ErrorKind, Position, Result, TelemetryError};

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
        Self {
            inner,
            since_newline: 0,
            line: 1,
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

/// How a row follows the previous one.
enum Follows {
    Next,
    AfterGap,
}

/// Cuts a stream of timed rows into blocks on the sample grid (shared by the CSV and LVM
/// readers). The period is fixed before the first block; a row within ±25 % of the period
/// continues the block, a longer interval is a gap, a shorter one or a time that does not
/// increase is an error naming the line.
pub(crate) struct RowBlocks {
    path: PathBuf,
    pub(crate) period_ns: u64,
    pub(crate) block_len: usize,
    pub(crate) report: ReadReport,
    /// The row read ahead (the first of the next block).
    pub(crate) ahead: Option<Row>,
    /// Where the next block starts on the grid when it continues the previous one.
    grid_next: Option<i64>,
    /// An error found after samples that are still to be delivered.
    error: Option<TelemetryError>,
    done: bool,
}

impl RowBlocks {
    pub(crate) fn new(path: &Path) -> Self {
        Self {
            path: path.to_path_buf(),
            period_ns: 0,
            block_len: 1000,
            report: ReadReport::default(),
            ahead: None,
            grid_next: None,
            error: None,
            done: false,
        }
    }

    pub(crate) fn set_period(&mut self, period_ns: u64) {
        self.period_ns = period_ns;
        self.block_len = block_len(period_ns);
    }

    /// The next block, pulling rows from `read_row`. Everything read before an error is
    /// delivered first; the error comes with the next call.
    pub(crate) fn next_block(
        &mut self,
        mut read_row: impl FnMut() -> Result<Option<Row>>,
    ) -> Result<Option<Block>> {
        if let Some(e) = self.error.take() {
            self.done = true;
            return Err(e);
        }
        if self.done {
            return Ok(None);
        }
        let Some((t_first, first, _)) = self.ahead.take() else {
            self.done = true;
            return Ok(None);
        };
        let t0 = self.grid_next.take().unwrap_or(t_first);
        let mut values: Vec<Vec<f64>> = first
            .iter()
            .map(|x| {
                let mut v = Vec::with_capacity(self.block_len);
                v.push(*x);
                v
            })
            .collect();
        let mut n = 1usize;
        let mut last_t = t_first;
        loop {
            let row = match read_row() {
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
                        missing_s: (row.0 - last_t - self.period_ns as i64) as f64 * 1e-9,
                    });
                    self.ahead = Some(row);
                    break;
                }
                Ok(Follows::Next) if n == self.block_len => {
                    self.grid_next = Some(t0 + n as i64 * self.period_ns as i64);
                    self.ahead = Some(row);
                    break;
                }
                Ok(Follows::Next) => {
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
        let p = self.period_ns as i64;
        let dt = row.0 - last_t;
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
    rdr: csv::Reader<BufReader<LineLimit<Box<dyn Read + Send>>>>,
    /// File line of the header row (1-based).
    header_line: u64,
    time_col: usize,
    /// Nanoseconds per unit of the time column.
    time_factor: f64,
    value_cols: Vec<usize>,
    names: Vec<String>,
    decimal_comma: bool,
    /// Second row read by `open` to find the period, not yet consumed.
    pending_second: Option<Row>,
    record: csv::ByteRecord,
    from_ns: Option<i64>,
    to_ns: Option<i64>,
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
        Self::from_reader(Box::new(file), path, range_s)
    }

    /// Read CSV telemetry from `reader` (a pipe, a growing file), named `path` in messages.
    pub fn from_reader(
        reader: Box<dyn Read + Send>,
        path: &Path,
        range_s: (Option<f64>, Option<f64>),
    ) -> Result<Self> {
        let mut br = BufReader::with_capacity(1 << 20, LineLimit::new(reader));
        let bom = text_start(path, &mut br)?;
        let mut comments = Vec::new();
        let mut metas = Vec::new();
        let mut line_no = 0u64;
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
            channels.push(ch);
            value_cols.push(i);
        }
        let rdr = csv::ReaderBuilder::new()
            .has_headers(false)
            .flexible(true)
            .delimiter(separator)
            .from_reader(br);
        let decimal_comma = separator != b',';
        let mut rows = CsvRows {
            path: path.to_path_buf(),
            rdr,
            header_line: line_no,
            time_col,
            time_factor,
            value_cols,
            names: channels.iter().map(|c| c.name.clone()).collect(),
            decimal_comma,
            pending_second: None,
            record: csv::ByteRecord::new(),
            from_ns: range_s.0.map(|s| (s * 1e9).round() as i64),
            to_ns: range_s.1.map(|s| (s * 1e9).round() as i64),
        };
        let mut blocks = RowBlocks::new(path);
        // The period from the first two rows.
        let first = rows.read_row()?;
        let second = rows.read_row()?;
        match (first, second) {
            (Some(a), Some(b)) => {
                let dt = b.0 - a.0;
                if dt <= 0 {
                    return Err(TelemetryError::new(
                        path,
                        Position::Line(b.2),
                        ErrorKind::TimeNotIncreasing {
                            t_s: b.0 as f64 * 1e-9,
                        },
                    ));
                }
                blocks.set_period(dt as u64);
                blocks.ahead = Some(a);
                rows.pending_second = Some(b);
            }
            (Some(_), None) => {
                return Err(TelemetryError::new(
                    path,
                    Position::File,
                    ErrorKind::OneSample,
                ))
            }
            _ => {
                return Err(TelemetryError::new(
                    path,
                    Position::File,
                    ErrorKind::HeaderOnly,
                ))
            }
        }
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

    /// Next data row: (time ns, values, file line).
    fn read_row(&mut self) -> Result<Option<Row>> {
        if let Some(r) = self.pending_second.take() {
            return Ok(Some(r));
        }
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
            let ncols = self.value_cols.len() + 1;
            if self.record.len() != ncols {
                return Err(self.err(
                    line,
                    ErrorKind::FieldCount {
                        expected: ncols,
                        found: self.record.len(),
                    },
                ));
            }
            let t_raw = self.record.get(self.time_col).unwrap_or_default();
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
            let mut vals = Vec::with_capacity(self.value_cols.len());
            for (k, &c) in self.value_cols.iter().enumerate() {
                let raw = self.record.get(c).unwrap_or_default();
                match parse_number(raw, self.decimal_comma) {
                    Some(v) => vals.push(v),
                    None => return Err(self.bad_cell(line, self.names[k].clone(), raw)),
                }
            }
            let t_ns = t_ns as i64;
            if self.from_ns.is_some_and(|f| t_ns < f) {
                continue;
            }
            if self.to_ns.is_some_and(|to| t_ns > to) {
                return Ok(None);
            }
            return Ok(Some((t_ns, vals, line)));
        }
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
        self.rows.rdr.position().byte()
    }

    fn describe(&self) -> Vec<String> {
        vec![self.dialect.describe()]
    }

    fn next_block(&mut self) -> Result<Option<Block>> {
        let rows = &mut self.rows;
        self.blocks.next_block(|| rows.read_row())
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
