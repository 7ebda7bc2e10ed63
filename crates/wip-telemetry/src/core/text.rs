//! Lines and cells of the text formats (CSV, LVM), shared by their readers and the CSV fast
//! path: the line-length cap, the start of a file (a BOM, CR-only line ends) and the parsing of
//! one cell.

use std::io::BufRead;
use std::path::Path;

use crate::core::error::{ErrorKind, Position, Result, TelemetryError};

/// Longest line accepted, bytes. A hostile file of one endless line would otherwise make the
/// reader buffer all of it.
pub const MAX_LINE: usize = 1 << 20;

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

/// Parse one cell: a number, or a dropout (empty, `nan`, `null`, `NaN`).
fn parse_cell(s: &[u8]) -> Option<f64> {
    let s = std::str::from_utf8(s).ok()?.trim();
    if s.is_empty() || s.eq_ignore_ascii_case("nan") || s.eq_ignore_ascii_case("null") {
        return Some(f64::NAN);
    }
    s.parse::<f64>().ok()
}
