//! The row reader of a CSV file's data: the fast path ([`super::plain`]) while the rows are
//! plain, then the `csv` crate's reader row by row from the first line that is not.

use std::fs::File;
use std::io::{BufReader, Read};
use std::path::{Path, PathBuf};

use crate::core::block::Channel;
use crate::core::error::{ErrorKind, Position, Result, TelemetryError};
use crate::core::rows::{Row, RowBlocks, RowRun, RowSource};
use crate::core::text::{parse_number, read_error, LineLimit};

use super::header::Preamble;
use super::plain::{Field, Layout, Next, PlainRows, CHUNK};

/// The row reader of a CSV file.
pub(super) struct CsvRows {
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

/// The fast path of a CSV file ([`super::plain`]).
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

impl CsvRows {
    /// The rows after the header of `p`, read from `br` (the file after its header row) and
    /// kept within `from_ns..=to_ns`; row by row until [`CsvRows::use_fast_path`].
    pub(super) fn new(
        path: &Path,
        br: BufReader<LineLimit<Box<dyn Read + Send>>>,
        p: &Preamble,
        (from_ns, to_ns): (Option<i64>, Option<i64>),
    ) -> Self {
        let channels = &p.channels;
        Self {
            path: path.to_path_buf(),
            rdr: row_reader(p.separator, br),
            header_line: p.line,
            time_col: p.time_col,
            time_factor: p.time_factor,
            ncols: p.names.len(),
            lenient: channels.iter().map(|c| c.unit.is_empty()).collect(),
            text_seen: vec![0; channels.len()],
            parsed: vec![true; channels.len()],
            value_cols: p.value_cols.clone(),
            names: channels.iter().map(|c| c.name.clone()).collect(),
            decimal_comma: p.separator != b',',
            record: csv::ByteRecord::new(),
            notes: Vec::new(),
            from_ns,
            to_ns,
            separator: p.separator,
            rdr_offset: p.bytes,
            fast: Fast::Off,
            chunk_bytes: CHUNK,
            run: RowRun::default(),
        }
    }

    /// The rows after the first ones go through the fast path (on one thread until
    /// [`CsvRows::set_fast_threads`]).
    pub(super) fn use_fast_path(&mut self) {
        self.fast = Fast::Ready(1);
    }

    /// The fast path parses on `threads` workers, if it has not started.
    pub(super) fn set_fast_threads(&mut self, threads: usize) {
        if let Fast::Ready(t) = &mut self.fast {
            *t = threads.max(1);
        }
    }

    /// The fast path's chunks are of `bytes` from here on.
    pub(super) fn set_chunk_bytes(&mut self, bytes: u64) {
        self.chunk_bytes = bytes.max(1);
    }

    /// Only the cells of the channels `parsed` says are parsed from here on.
    pub(super) fn set_parsed(&mut self, parsed: Vec<bool>) {
        self.parsed = parsed;
    }

    /// The notes for the read report met since the last call.
    pub(super) fn take_notes(&mut self) -> Vec<String> {
        std::mem::take(&mut self.notes)
    }

    /// After the first rows (queued in `blocks`): a column without a unit whose every cell in
    /// them is text (a timestamp, a note) is no channel: it is dropped from `channels` and not
    /// read further. Returns the notes on such columns and on the others without a unit that
    /// had text; the notes of the first rows are dropped.
    pub(super) fn drop_text_columns(
        &mut self,
        channels: &mut Vec<Channel>,
        blocks: &mut RowBlocks,
    ) -> Vec<String> {
        let mut notes = Vec::new();
        let read = blocks.queued_rows_mut().count() as u64;
        let text: Vec<usize> = (0..channels.len())
            .filter(|&k| self.lenient[k] && self.text_seen[k] == read)
            .collect();
        self.notes.clear();
        for &k in &text {
            notes.push(format!(
                "column {} `{}` holds text, not numbers: not read",
                self.value_cols[k] + 1,
                self.names[k]
            ));
        }
        for &k in text.iter().rev() {
            channels.remove(k);
            self.value_cols.remove(k);
            self.names.remove(k);
            self.lenient.remove(k);
            self.text_seen.remove(k);
            self.parsed.remove(k);
            for r in blocks.queued_rows_mut() {
                r.1.remove(k);
            }
        }
        // Text met in the first rows of the other columns without a unit.
        for k in 0..channels.len() {
            if self.lenient[k] && self.text_seen[k] > 0 {
                notes.push(self.text_note(k));
            }
        }
        notes
    }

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
    pub(super) fn bytes_read(&self) -> u64 {
        match &self.fast {
            Fast::On(p) => p.offset(),
            Fast::Ended(bytes) => *bytes,
            _ => self.rdr_offset + self.rdr.position().byte(),
        }
    }

    /// Next data row: (time ns, values, file line).
    pub(super) fn read_row(&mut self) -> Result<Option<Row>> {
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
