//! The lines before a CSV file's data: `#` comments and `wip.channel` metadata, then the
//! header row, its separator, its time column and the channels it names.

use std::io::BufRead;
use std::path::Path;

use crate::core::block::{with_place, Channel};
use crate::core::error::{ErrorKind, Position, Result, TelemetryError};
use crate::core::text::read_error;
use crate::core::units::time_column_factor;

pub const TIME_COLUMN: &str = "t_s";
pub(super) const CHANNEL_TAG: &str = "wip.channel:";

/// Most columns a header may have. Every column is a channel with a block buffer of its own, so
/// a hostile header of a million empty names would otherwise take gigabytes.
pub const MAX_COLUMNS: usize = 1024;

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

/// What the lines before the data give.
pub(super) struct Preamble {
    /// The free-text `#` lines, in order.
    pub(super) comments: Vec<String>,
    /// The header row: its column names, separator and line end, and its file line (1-based).
    pub(super) names: Vec<String>,
    pub(super) separator: u8,
    pub(super) crlf: bool,
    pub(super) line: u64,
    /// Bytes of the file before the first data row.
    pub(super) bytes: u64,
    /// The time column and its nanoseconds per unit.
    pub(super) time_col: usize,
    pub(super) time_factor: f64,
    /// The other columns as channels, and their places in a row.
    pub(super) channels: Vec<Channel>,
    pub(super) value_cols: Vec<usize>,
    /// Notes for the read report (columns of the same name).
    pub(super) notes: Vec<String>,
}

/// Read the comments and the header row from `br` (past a BOM of `bom`), up to the first data
/// row; `sidecar` holds the `#` lines of the file's sidecar (without their `#`), which come
/// before the file's own (a `wip.channel` line of the file wins over the sidecar's).
pub(super) fn read_preamble<R: BufRead>(
    path: &Path,
    br: &mut R,
    bom: bool,
    sidecar: &[String],
) -> Result<Preamble> {
    let mut comments = Vec::new();
    let mut metas = Vec::new();
    let mut side_metas = Vec::new();
    for c in sidecar {
        match parse_channel_meta(c) {
            Some(m) => side_metas.push(m),
            None => comments.push(c.clone()),
        }
    }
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
    metas.append(&mut side_metas);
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
    Ok(Preamble {
        comments,
        separator,
        crlf,
        line: line_no,
        bytes: header_bytes,
        time_col,
        time_factor,
        channels,
        value_cols,
        notes,
        names,
    })
}
