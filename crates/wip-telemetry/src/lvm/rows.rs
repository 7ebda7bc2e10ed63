//! The LVM line reader: the file header, segments with their headers and column headings, and
//! one timed row per data line.

use std::fs::File;
use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};

use crate::core::error::{ErrorKind, LvmKind, Position, Result, TelemetryError};
use crate::core::rows::Row;
use crate::core::text::{parse_number, read_error, LineLimit};

const END_OF_HEADER: &str = "***End_of_Header***";

/// Where the X (time) values are.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum XColumns {
    No,
    One,
    Multi,
}

/// Where the reader is in the file.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum State {
    /// Between segments (after the file header or a blank line ending the data).
    Between,
    /// In a segment header.
    SegmentHeader,
    /// After a segment header: the headings line comes next.
    Headings,
    Data,
}

/// A segment header's per-channel lists.
#[derive(Debug, Clone, Default)]
struct SegHeader {
    x0: Vec<String>,
    delta_x: Vec<String>,
    units: Vec<String>,
    x_dimension: Vec<String>,
}

/// The LVM line reader: segments, headings and rows.
pub(super) struct LvmRows {
    path: PathBuf,
    br: BufReader<LineLimit<File>>,
    line: Vec<u8>,
    line_no: u64,
    sep: char,
    decimal_comma: bool,
    x_columns: XColumns,
    state: State,
    /// Inside `***Start_Special***` … `***End_Special***`: the state to return to.
    special: Option<State>,
    /// A row past the end of the time range was seen.
    past_to: bool,
    /// Channel names (of the first segment's headings), their data columns, and the X columns.
    pub(super) names: Vec<String>,
    data_cols: Vec<usize>,
    x_cols: Vec<usize>,
    /// The current segment's header.
    seg: SegHeader,
    segments: u64,
    restarts: u64,
    /// Row index in the current segment.
    row_in_seg: u64,
    /// Added to the current segment's times (after a restart).
    offset_ns: i64,
    /// `X_Columns No`: the current segment's first time and period, ns.
    x0_ns: i64,
    dx_ns: Option<u64>,
    /// The sample period: the first segment's `Delta_X`, else the first rows' interval.
    pub(super) period_ns: Option<u64>,
    last_t: Option<i64>,
    from_ns: Option<i64>,
    to_ns: Option<i64>,
    /// Field boundaries of the current row (kept to reuse the allocation).
    ranges: Vec<(usize, usize)>,
}

/// The fields of a row.
struct Fields<'a> {
    line: &'a str,
    ranges: &'a [(usize, usize)],
}

impl<'a> std::ops::Index<usize> for Fields<'a> {
    type Output = str;
    fn index(&self, k: usize) -> &str {
        let (a, b) = self.ranges[k];
        &self.line[a..b]
    }
}

impl Fields<'_> {
    fn len(&self) -> usize {
        self.ranges.len()
    }
}

/// A field that is a number (a data row rather than a headings line).
fn numeric(s: &str, decimal_comma: bool) -> bool {
    let s = s.trim();
    !s.is_empty() && parse_number(s.as_bytes(), decimal_comma).is_some_and(|x| !x.is_nan())
}

impl LvmRows {
    /// The lines of `br` (the file after its BOM), rows kept within `from_ns..=to_ns`.
    pub(super) fn new(
        path: &Path,
        br: BufReader<LineLimit<File>>,
        (from_ns, to_ns): (Option<i64>, Option<i64>),
    ) -> Self {
        Self {
            path: path.to_path_buf(),
            br,
            line: Vec::new(),
            line_no: 0,
            sep: '\t',
            decimal_comma: false,
            x_columns: XColumns::One,
            state: State::Between,
            special: None,
            past_to: false,
            names: vec![],
            data_cols: vec![],
            x_cols: vec![],
            seg: SegHeader::default(),
            segments: 0,
            restarts: 0,
            row_in_seg: 0,
            offset_ns: 0,
            x0_ns: 0,
            dx_ns: None,
            period_ns: None,
            last_t: None,
            from_ns,
            to_ns,
            ranges: Vec::new(),
        }
    }

    /// The `Y_Unit_Label` of channel `j` in the current segment's header (empty without one).
    pub(super) fn unit_label(&self, j: usize) -> String {
        self.seg_value(&self.seg.units, j).trim().to_string()
    }

    /// What `wip inspect` says of the file's layout.
    pub(super) fn describe(&self) -> String {
        let sep = match self.sep {
            '\t' => "tab".to_string(),
            c => format!("`{c}`"),
        };
        format!(
            "LVM: {} segments read ({} restarting time), separator {sep}, decimal {}, X columns {:?}",
            self.segments,
            self.restarts,
            if self.decimal_comma { "comma" } else { "point" },
            self.x_columns
        )
    }

    fn err(&self, kind: impl Into<ErrorKind>) -> TelemetryError {
        TelemetryError::new(&self.path, Position::Line(self.line_no), kind)
    }

    /// Read the next line into `self.line` without its end; `false` at the end of the file.
    fn fill_line(&mut self) -> Result<bool> {
        self.line.clear();
        let n = self
            .br
            .read_until(b'\n', &mut self.line)
            .map_err(|e| read_error(&self.path, e))?;
        if n == 0 {
            return Ok(false);
        }
        self.line_no += 1;
        while matches!(self.line.last(), Some(b'\n' | b'\r')) {
            self.line.pop();
        }
        Ok(true)
    }

    /// The next line without its end, `None` at the end of the file (for the file header).
    fn next_line(&mut self) -> Result<Option<String>> {
        if !self.fill_line()? {
            return Ok(None);
        }
        Ok(Some(String::from_utf8_lossy(&self.line).into_owned()))
    }

    fn fields<'a>(&self, line: &'a str) -> Vec<&'a str> {
        line.split(self.sep).collect()
    }

    /// A line with no content but separators.
    fn blank(&self, line: &str) -> bool {
        line.chars().all(|c| c == self.sep || c.is_whitespace())
    }

    /// The file header, up to `***End_of_Header***`; its fields become comments.
    pub(super) fn file_header(&mut self) -> Result<Vec<String>> {
        let Some(first) = self.next_line()? else {
            return Err(self.err(LvmKind::NotLvm));
        };
        let Some(rest) = first.strip_prefix("LabVIEW Measurement") else {
            return Err(self.err(LvmKind::NotLvm));
        };
        if let Some(c) = rest.chars().next() {
            if matches!(c, '\t' | ',' | ';') {
                self.sep = c;
            }
        }
        let mut comments = Vec::new();
        let mut decimal = None;
        loop {
            let Some(line) = self.next_line()? else {
                return Err(self.err(LvmKind::NoEndOfHeader));
            };
            if line.starts_with(END_OF_HEADER) {
                break;
            }
            if let Some(rest) = line.strip_prefix("Separator") {
                let c = rest.chars().next().unwrap_or('\t');
                let named = rest
                    .get(c.len_utf8()..)
                    .unwrap_or("")
                    .trim_end_matches(c)
                    .trim();
                let by_name = match named {
                    "Tab" => '\t',
                    "Comma" => ',',
                    "Semicolon" => ';',
                    other => {
                        return Err(self.err(LvmKind::Header(format!(
                            "unknown Separator `{other}` (Tab, Comma or Semicolon)"
                        ))))
                    }
                };
                if by_name != c {
                    return Err(self.err(LvmKind::Header(format!(
                        "the Separator line says `{named}` but is separated by `{}`",
                        c.escape_default()
                    ))));
                }
                self.sep = c;
                continue;
            }
            let f = self.fields(&line);
            let key = f[0].trim();
            let value = f.get(1).copied().unwrap_or("").trim();
            match key {
                "Decimal_Separator" => decimal = Some(value.to_string()),
                "X_Columns" => {
                    self.x_columns = match value {
                        "No" => XColumns::No,
                        "One" => XColumns::One,
                        "Multi" => XColumns::Multi,
                        other => {
                            return Err(self.err(LvmKind::Header(format!(
                                "unknown X_Columns `{other}` (No, One or Multi)"
                            ))))
                        }
                    }
                }
                "" => {}
                _ => comments.push(format!("lvm {key}: {}", f[1..].join(" ").trim())),
            }
        }
        match decimal.as_deref() {
            None | Some(".") | Some("") => {}
            Some(",") if self.sep == ',' => {
                return Err(self.err(LvmKind::Header(
                    "Decimal_Separator `,` with Separator Comma: the numbers cannot be told apart"
                        .to_string(),
                )))
            }
            Some(",") => self.decimal_comma = true,
            Some(other) => {
                return Err(self.err(LvmKind::Header(format!(
                    "unknown Decimal_Separator `{other}` (`.` or `,`)"
                ))))
            }
        }
        Ok(comments)
    }

    /// A segment header value for channel `j` (the lists are aligned to the data columns
    /// after the first).
    fn seg_value<'a>(&self, list: &'a [String], j: usize) -> &'a str {
        let col = self.data_cols.get(j).copied().unwrap_or(j + 1);
        list.get(col.saturating_sub(1)).map_or("", String::as_str)
    }

    fn parse_seconds(&self, s: &str) -> Option<f64> {
        parse_number(s.trim().as_bytes(), self.decimal_comma).filter(|x| x.is_finite())
    }

    /// A new segment begins (its header, if any, has been read).
    fn begin_segment(&mut self) -> Result<()> {
        self.segments += 1;
        self.row_in_seg = 0;
        for (j, d) in self.seg.x_dimension.iter().enumerate() {
            let d = d.trim();
            if !d.is_empty() && d != "Time" {
                return Err(self.err(LvmKind::Header(format!(
                    "X_Dimension `{d}` of column {} is not Time",
                    j + 2
                ))));
            }
        }
        // Delta_X of every channel: one clock.
        let mut dx = None;
        for j in 0..self.names.len().max(1) {
            let v = self.seg_value(&self.seg.delta_x, j).to_string();
            if v.trim().is_empty() {
                continue;
            }
            let Some(x) = self.parse_seconds(&v).filter(|x| *x > 0.0) else {
                return Err(self.err(LvmKind::Header(format!(
                    "Delta_X `{v}` is not a positive number"
                ))));
            };
            let p = (x * 1e9).round() as u64;
            match dx {
                None => dx = Some(p),
                Some(q) if q != p => {
                    return Err(self.err(LvmKind::PeriodMismatch {
                        segment: self.segments,
                        delta_x_s: x,
                        period_s: q as f64 * 1e-9,
                    }))
                }
                _ => {}
            }
        }
        if let Some(p) = dx.filter(|p| *p > 0) {
            match self.period_ns {
                None => self.period_ns = Some(p),
                Some(q) if q != p => {
                    return Err(self.err(LvmKind::PeriodMismatch {
                        segment: self.segments,
                        delta_x_s: p as f64 * 1e-9,
                        period_s: q as f64 * 1e-9,
                    }))
                }
                _ => {}
            }
            self.dx_ns = Some(p);
        }
        let x0 = self.seg_value(&self.seg.x0, 0).to_string();
        self.x0_ns = match x0.trim() {
            "" => 0,
            s => match self.parse_seconds(s) {
                Some(x) if (x * 1e9).abs() < 9e18 => (x * 1e9).round() as i64,
                _ => return Err(self.err(LvmKind::Header(format!("X0 `{s}` is not a time")))),
            },
        };
        if self.x_columns == XColumns::No && self.dx_ns.is_none() {
            return Err(self.err(LvmKind::Header(
                "X_Columns No needs Delta_X in the segment header".to_string(),
            )));
        }
        Ok(())
    }

    /// The column headings: channel names and where their values are.
    fn headings(&mut self, line: &str) -> Result<()> {
        let mut f: Vec<String> = self
            .fields(line)
            .iter()
            .map(|s| s.trim().to_string())
            .collect();
        while f.last().is_some_and(|s| s.is_empty()) {
            f.pop();
        }
        if f.last().is_some_and(|s| s == "Comment") {
            f.pop();
        }
        let (names, data_cols, x_cols): (Vec<String>, Vec<usize>, Vec<usize>) = match self.x_columns
        {
            XColumns::One => (
                f.iter().skip(1).cloned().collect(),
                (1..f.len()).collect(),
                vec![0],
            ),
            XColumns::Multi => (
                f.iter().skip(1).step_by(2).cloned().collect(),
                (1..f.len()).step_by(2).collect(),
                (0..f.len()).step_by(2).collect(),
            ),
            XColumns::No => {
                let skip = usize::from(f.first().is_some_and(|s| s == "X_Value"));
                (
                    f.iter().skip(skip).cloned().collect(),
                    (skip..f.len()).collect(),
                    vec![],
                )
            }
        };
        if names.is_empty() {
            return Err(self.err(LvmKind::Header(
                "the column headings name no channel".to_string(),
            )));
        }
        if let Some(i) = names.iter().position(String::is_empty) {
            return Err(self.err(ErrorKind::UnnamedColumn {
                column: data_cols[i] + 1,
            }));
        }
        if self.names.is_empty() {
            self.names = names;
            self.data_cols = data_cols;
            self.x_cols = x_cols;
        } else if names != self.names {
            return Err(self.err(LvmKind::ChannelsChange {
                segment: self.segments + 1,
                found: names.join(", "),
                expected: self.names.join(", "),
            }));
        }
        Ok(())
    }

    /// Next data row: (time ns, values, file line).
    pub(super) fn read_row(&mut self) -> Result<Option<Row>> {
        loop {
            if self.past_to {
                return Ok(None);
            }
            if !self.fill_line()? {
                return match self.state {
                    State::SegmentHeader => Err(self.err(LvmKind::NoEndOfHeader)),
                    _ if self.special.is_some() => Err(self.err(LvmKind::NoEndOfHeader)),
                    _ => Ok(None),
                };
            }
            let buf = std::mem::take(&mut self.line);
            let step = self.on_line(&String::from_utf8_lossy(&buf));
            self.line = buf;
            if let Some(row) = step? {
                return Ok(Some(row));
            }
        }
    }

    /// One line of the file after its header: a row, or `None` for a line that is no row (or
    /// a row outside the time range).
    fn on_line(&mut self, line: &str) -> Result<Option<Row>> {
        {
            let first = line.split(self.sep).next().unwrap_or("").trim();
            if let Some(back) = self.special {
                if first == "***End_Special***" {
                    self.state = back;
                    self.special = None;
                }
                return Ok(None);
            }
            if first == "***Start_Special***" {
                self.special = Some(match self.state {
                    State::Data => State::Between,
                    s => s,
                });
                return Ok(None);
            }
            match self.state {
                State::Between => {
                    if self.blank(line) {
                        return Ok(None);
                    }
                    if numeric(first, self.decimal_comma)
                        || (self.x_columns == XColumns::No && first.is_empty())
                    {
                        // A segment without a header: the same layout, time from its rows.
                        if self.names.is_empty() {
                            return Err(self.err(LvmKind::NoHeadings));
                        }
                        self.seg.x0.clear();
                        self.begin_segment()?;
                        self.state = State::Data;
                        if let Some(r) = self.data_row(line)? {
                            return Ok(Some(r));
                        }
                        return Ok(None);
                    }
                    if first == "X_Value" {
                        self.seg = SegHeader::default();
                        self.headings(line)?;
                        self.begin_segment()?;
                        self.state = State::Data;
                        return Ok(None);
                    }
                    self.seg = SegHeader::default();
                    self.state = State::SegmentHeader;
                    self.segment_header_line(line);
                }
                State::SegmentHeader => {
                    if first == END_OF_HEADER {
                        self.state = State::Headings;
                        return Ok(None);
                    }
                    self.segment_header_line(line);
                }
                State::Headings => {
                    if self.blank(line) {
                        return Ok(None);
                    }
                    let data_like = numeric(first, self.decimal_comma)
                        || (self.x_columns == XColumns::No && first.is_empty());
                    if !data_like {
                        self.headings(line)?;
                        self.begin_segment()?;
                        self.state = State::Data;
                        return Ok(None);
                    }
                    if self.names.is_empty() {
                        return Err(self.err(LvmKind::NoHeadings));
                    }
                    self.begin_segment()?;
                    self.state = State::Data;
                    if let Some(r) = self.data_row(line)? {
                        return Ok(Some(r));
                    }
                }
                State::Data => {
                    if self.blank(line) {
                        self.state = State::Between;
                        return Ok(None);
                    }
                    if first == "Channels" {
                        self.seg = SegHeader::default();
                        self.state = State::SegmentHeader;
                        return Ok(None);
                    }
                    if let Some(r) = self.data_row(line)? {
                        return Ok(Some(r));
                    }
                }
            }
        }
        Ok(None)
    }

    fn segment_header_line(&mut self, line: &str) {
        let f = self.fields(line);
        let values = || f[1..].iter().map(|s| s.to_string()).collect::<Vec<_>>();
        match f[0].trim() {
            "X0" => self.seg.x0 = values(),
            "Delta_X" => self.seg.delta_x = values(),
            "Y_Unit_Label" => self.seg.units = values(),
            "X_Dimension" => self.seg.x_dimension = values(),
            _ => {}
        }
    }

    /// One data row; `None` when it is outside the time range.
    fn data_row(&mut self, line: &str) -> Result<Option<Row>> {
        let mut ranges = std::mem::take(&mut self.ranges);
        ranges.clear();
        let sep = self.sep as u8;
        let mut start = 0;
        for (i, &b) in line.as_bytes().iter().enumerate() {
            if b == sep {
                ranges.push((start, i));
                start = i + 1;
            }
        }
        ranges.push((start, line.len()));
        let f = Fields {
            line,
            ranges: &ranges,
        };
        let r = self.data_row_fields(&f);
        self.ranges = ranges;
        r
    }

    fn data_row_fields(&mut self, f: &Fields) -> Result<Option<Row>> {
        let need = self
            .data_cols
            .iter()
            .chain(&self.x_cols)
            .copied()
            .max()
            .unwrap_or(0)
            + 1;
        if f.len() < need {
            return Err(self.err(ErrorKind::FieldCount {
                expected: need,
                found: f.len(),
            }));
        }
        let i = self.row_in_seg;
        self.row_in_seg += 1;
        let raw_t = match self.x_columns {
            XColumns::No => {
                let p = self.dx_ns.unwrap_or(0) as i64;
                self.x0_ns + i as i64 * p
            }
            _ => {
                let x = &f[self.x_cols[0]];
                let Some(t) = self.parse_seconds(x) else {
                    return Err(self.err(ErrorKind::BadTime {
                        text: x.trim().to_string(),
                    }));
                };
                let t_ns = (t * 1e9).round();
                if t_ns.abs() >= 9.0e18 {
                    return Err(self.err(ErrorKind::TimeOutOfRange { t_s: t }));
                }
                if let Some(p) = self.period_ns {
                    for (k, &c) in self.x_cols.iter().enumerate().skip(1) {
                        let other = self.parse_seconds(&f[c]);
                        let ok = other.is_some_and(|o| ((o - t) * 1e9).abs() * 4.0 <= p as f64);
                        if !ok {
                            return Err(self.err(LvmKind::XMismatch {
                                channel: self.names[k].clone(),
                                x_s: other.unwrap_or(f64::NAN),
                                t_s: t,
                            }));
                        }
                    }
                }
                t_ns as i64
            }
        };
        // A segment whose time starts again follows the previous one directly.
        if i == 0 && self.segments > 1 {
            if let (Some(last), Some(p)) = (self.last_t, self.period_ns) {
                if raw_t + self.offset_ns <= last {
                    self.offset_ns = last + p as i64 - raw_t;
                    self.restarts += 1;
                }
            }
        }
        let t_ns = raw_t + self.offset_ns;
        let mut vals = Vec::with_capacity(self.data_cols.len());
        for (k, &c) in self.data_cols.iter().enumerate() {
            let raw = f[c].trim();
            match parse_number(raw.as_bytes(), self.decimal_comma) {
                Some(v) => vals.push(v),
                None => {
                    return Err(self.err(ErrorKind::BadCell {
                        column: self.names[k].clone(),
                        text: raw.to_string(),
                    }))
                }
            }
        }
        self.last_t = Some(t_ns);
        if self.to_ns.is_some_and(|to| t_ns > to) {
            self.past_to = true;
            return Ok(None);
        }
        if self.from_ns.is_some_and(|from| t_ns < from) {
            return Ok(None);
        }
        Ok(Some((t_ns, vals, self.line_no)))
    }
}
