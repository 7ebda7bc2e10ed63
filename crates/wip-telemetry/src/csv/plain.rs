//! The CSV reader's fast path: plain rows parsed in chunks, in columns, on worker threads.
//!
//! A **plain** line is what `wip` and most DAQ exports write: exactly the header's number of
//! fields split by the separator, no quote, no `#`, ending in `\n` or `\r\n` (or at the end of
//! the file), with a finite time and every parsed cell a number or a dropout as
//! [`parse_number`] reads it. A chunk of whole plain lines is parsed into its rows' times and
//! the selected channels' values; the first chunk that holds any other line (a comment, a quoted
//! cell, a bad cell, a short row, a line longer than [`MAX_PLAIN_LINE`]) stops the fast path at
//! that chunk's first byte, and the row-by-row reader goes on from there. So every row, value,
//! report entry and error is the row-by-row reader's (tested): the fast path only ever reads
//! rows that reader reads the same way.
//!
//! Chunks tile the data: chunk `c` holds the lines whose first byte lies in
//! `[base + c * CHUNK, base + (c + 1) * CHUNK)` ([`CHUNK`] by default), so each worker finds its own chunk's lines from
//! the file alone. Worker `w` of `T` parses chunks `w, w + T, …` (its own file handle), at most
//! [`AHEAD`] ahead of the reader; the reader takes them in order and numbers their lines.
//!
//! Numbers: a decimal with at most 19 digits whose mantissa is below 2^53 and whose decimal
//! exponent is within ±22 is `m · 10^e` or `m / 10^e` of two exact doubles, one correctly
//! rounded operation (Clinger's fast path), which is what a correctly rounded parser such as
//! `str::parse::<f64>` returns; any other cell is parsed by [`parse_number`] itself.

use std::fs::File;
use std::io::{Read, Seek, SeekFrom};
use std::path::Path;
use std::sync::mpsc::{sync_channel, Receiver};
use std::thread::JoinHandle;

use crate::core::rows::RowRun;
use crate::core::text::parse_number;

/// Bytes of a chunk (nominal; a chunk ends at a line end).
pub const CHUNK: u64 = 1 << 20;

/// Longest line the fast path takes; a longer one stops it (the row-by-row reader applies
/// [`crate::core::text::MAX_LINE`]).
pub(crate) const MAX_PLAIN_LINE: u64 = 1 << 16;

/// Chunks a worker parses ahead of the reader.
const AHEAD: usize = 2;

/// What a field of a row is for the fast path.
#[derive(Clone, Copy, PartialEq, Eq, Debug)]
pub(crate) enum Field {
    Time,
    /// A parsed channel: its place among the row's values.
    Value(usize),
    /// Not parsed (a channel not selected, or a text column not read); only its bytes are checked.
    Skip,
}

/// How the rows of a file are laid out.
#[derive(Clone, Debug)]
pub(crate) struct Layout {
    pub separator: u8,
    pub decimal_comma: bool,
    /// Per field of a row.
    pub fields: Vec<Field>,
    /// Values per row.
    pub values: usize,
    /// Nanoseconds per unit of the time column.
    pub time_factor: f64,
}

/// What the fast path has next.
pub(crate) enum Next {
    Run(RowRun),
    /// The line starting at byte `offset`, file line `line`, begins a chunk that is not all
    /// plain (or could not be read): read row by row from there.
    Stop {
        offset: u64,
        line: u64,
    },
    /// The file is read to its end.
    End,
}

/// A chunk as a worker hands it over: its end offset and rows (`None`: not plain).
type Parsed = Option<(u64, Vec<i64>, Vec<Vec<f64>>)>;

/// The fast path over a file's data from `base` (a line start).
pub(crate) struct PlainRows {
    layout: Layout,
    base: u64,
    chunk_bytes: u64,
    chunks: u64,
    next_chunk: u64,
    /// End of the rows taken (the start of the next chunk), and its file line.
    offset: u64,
    line: u64,
    /// Parsing on the caller's thread: the file.
    inline: Option<File>,
    workers: Vec<Receiver<Parsed>>,
    handles: Vec<JoinHandle<()>>,
    done: bool,
}

impl PlainRows {
    /// The fast path from byte `base`, the first byte of file line `line`, in chunks of
    /// `chunk_bytes`, with `threads` workers (`1`: on the caller's thread). `None` if the file
    /// cannot be opened again (the row-by-row reader goes on and reports what is wrong).
    pub fn start(
        path: &Path,
        layout: Layout,
        (base, line): (u64, u64),
        chunk_bytes: u64,
        threads: usize,
    ) -> Option<Self> {
        let file = File::open(path).ok()?;
        let size = file.metadata().ok()?.len();
        let chunk_bytes = chunk_bytes.max(1);
        let chunks = size.saturating_sub(base).div_ceil(chunk_bytes);
        let mut rows = Self {
            layout,
            base,
            chunk_bytes,
            chunks,
            next_chunk: 0,
            offset: base,
            line,
            inline: None,
            workers: Vec::new(),
            handles: Vec::new(),
            done: false,
        };
        let threads = threads.clamp(1, 64);
        if threads == 1 || chunks < 2 {
            rows.inline = Some(file);
            return Some(rows);
        }
        for w in 0..threads as u64 {
            let (tx, rx) = sync_channel(AHEAD);
            let (path, layout) = (path.to_path_buf(), rows.layout.clone());
            let handle = std::thread::Builder::new()
                .name(format!("wip-csv-{w}"))
                .spawn(move || {
                    let Ok(mut f) = File::open(&path) else {
                        let _ = tx.send(None);
                        return;
                    };
                    let mut c = w;
                    while c < chunks {
                        let parsed = chunk(&mut f, &layout, (base, chunk_bytes), c, chunks);
                        let plain = parsed.is_some();
                        if tx.send(parsed).is_err() || !plain {
                            return;
                        }
                        c += threads as u64;
                    }
                });
            match handle {
                Ok(h) => {
                    rows.workers.push(rx);
                    rows.handles.push(h);
                }
                // No thread to be had: parse on the caller's thread.
                Err(_) => {
                    rows.stop_workers();
                    rows.inline = Some(file);
                    return Some(rows);
                }
            }
        }
        Some(rows)
    }

    /// Bytes of the file whose rows are taken.
    pub fn offset(&self) -> u64 {
        self.offset
    }

    pub fn next(&mut self) -> Next {
        if self.done {
            return Next::End;
        }
        if self.next_chunk == self.chunks {
            self.done = true;
            self.stop_workers();
            return Next::End;
        }
        let c = self.next_chunk;
        let parsed = match &mut self.inline {
            Some(f) => chunk(
                f,
                &self.layout,
                (self.base, self.chunk_bytes),
                c,
                self.chunks,
            ),
            None => {
                let w = (c % self.workers.len() as u64) as usize;
                self.workers[w].recv().ok().flatten()
            }
        };
        let Some((end, t_ns, cols)) = parsed else {
            self.done = true;
            self.stop_workers();
            return Next::Stop {
                offset: self.offset,
                line: self.line,
            };
        };
        self.next_chunk += 1;
        let run = RowRun {
            line0: self.line,
            pos: 0,
            t_ns,
            cols,
        };
        self.line += run.len() as u64;
        self.offset = end;
        Next::Run(run)
    }

    fn stop_workers(&mut self) {
        self.workers.clear();
        for h in self.handles.drain(..) {
            let _ = h.join();
        }
    }
}

impl Drop for PlainRows {
    fn drop(&mut self) {
        // The workers end at their next hand-over once their receivers are gone.
        self.stop_workers();
    }
}

/// Read `len` bytes at `at` (fewer at the end of the file).
fn read_at(f: &mut File, at: u64, len: u64) -> Option<Vec<u8>> {
    f.seek(SeekFrom::Start(at)).ok()?;
    let mut buf = Vec::with_capacity(len.min(CHUNK + 4096) as usize);
    f.take(len).read_to_end(&mut buf).ok()?;
    Some(buf)
}

/// Chunk `c` of `chunks` of `size` bytes from `base`, parsed: its end offset and rows, or
/// `None` if it is not all plain or cannot be read.
fn chunk(f: &mut File, layout: &Layout, (base, size): (u64, u64), c: u64, chunks: u64) -> Parsed {
    let nominal = base + c * size;
    let last = c + 1 == chunks;
    // From the byte before the chunk (a `\n` there means a line starts at the chunk) to the
    // first line end at or after the byte before the next chunk: first with a little more than
    // the chunk, then, if a line runs past that, with the longest plain line more.
    let from = if c == 0 { base } else { nominal - 1 };
    for extra in [4096, MAX_PLAIN_LINE] {
        let len = if last {
            u64::MAX - from
        } else {
            nominal + size - from + extra
        };
        let buf = read_at(f, from, len)?;
        let at_eof = last || (buf.len() as u64) < len;
        let start = if c == 0 {
            Some(0)
        } else {
            match buf.iter().position(|&b| b == b'\n') {
                Some(i) => Some(i + 1),
                None if at_eof => Some(buf.len()),
                None => None,
            }
        };
        let end = if last {
            Some(buf.len())
        } else {
            let next = (nominal + size - 1 - from) as usize;
            match buf
                .get(next..)
                .and_then(|t| t.iter().position(|&b| b == b'\n'))
            {
                Some(i) => Some(next + i + 1),
                None if at_eof => Some(buf.len()),
                None => None,
            }
        };
        // A line end not found within the read: a longer line, plain only within the limit.
        let (Some(start), Some(end)) = (start, end) else {
            continue;
        };
        if start > end {
            return None;
        }
        let (t, cols) = parse_rows(&buf[start..end], layout)?;
        return Some((from + end as u64, t, cols));
    }
    None
}

/// The rows of `b` (whole lines; the last may end at the end of `b`), or `None` if a line is
/// not plain.
pub(crate) fn parse_rows(b: &[u8], layout: &Layout) -> Option<(Vec<i64>, Vec<Vec<f64>>)> {
    let est = b.len() / 16 + 1;
    let mut t_ns = Vec::with_capacity(est);
    let mut cols: Vec<Vec<f64>> = (0..layout.values)
        .map(|_| Vec::with_capacity(est))
        .collect();
    let sep = layout.separator;
    let nf = layout.fields.len();
    let mut i = 0;
    while i < b.len() {
        let line_start = i;
        for (f, field) in layout.fields.iter().enumerate() {
            let value = match field {
                Field::Skip => {
                    while i < b.len() && !matches!(b[i], b'\n' | b'\r' | b'"') && b[i] != sep {
                        i += 1;
                    }
                    if i < b.len() && b[i] == b'"' {
                        return None;
                    }
                    None
                }
                Field::Time | Field::Value(_) => {
                    let (v, end) = match fast_number(b, i, sep) {
                        Some(r) => r,
                        None => {
                            let mut e = i;
                            while e < b.len()
                                && !matches!(b[e], b'\n' | b'\r' | b'"')
                                && b[e] != sep
                            {
                                e += 1;
                            }
                            if e < b.len() && b[e] == b'"' {
                                return None;
                            }
                            (parse_number(&b[i..e], layout.decimal_comma)?, e)
                        }
                    };
                    i = end;
                    Some(v)
                }
            };
            match (field, value) {
                (Field::Time, Some(t)) => {
                    if !t.is_finite() {
                        return None;
                    }
                    let x = t * layout.time_factor;
                    if x.abs() >= 9.0e18 {
                        return None;
                    }
                    t_ns.push(round_to_i64(x));
                }
                (Field::Value(k), Some(v)) => cols[*k].push(v),
                _ => {}
            }
            if f + 1 < nf {
                if i < b.len() && b[i] == sep {
                    i += 1;
                } else {
                    return None;
                }
            } else if i == b.len() {
            } else if b[i] == b'\n' {
                i += 1;
            } else if b[i] == b'\r' && b.get(i + 1) == Some(&b'\n') {
                i += 2;
            } else {
                return None;
            }
        }
        if (i - line_start) as u64 > MAX_PLAIN_LINE {
            return None;
        }
    }
    Some((t_ns, cols))
}

/// `x.round() as i64` for finite `|x| < 9e18` (half away from zero), without a call to
/// `round`: the truncation is exact and so is `x` minus it (below 2^52 both have the same
/// exponent or less; above, `x` is a whole number).
#[inline]
fn round_to_i64(x: f64) -> i64 {
    let i = x as i64;
    let frac = x - i as f64;
    if frac >= 0.5 {
        i + 1
    } else if frac <= -0.5 {
        i - 1
    } else {
        i
    }
}

const POW10: [f64; 23] = [
    1e0, 1e1, 1e2, 1e3, 1e4, 1e5, 1e6, 1e7, 1e8, 1e9, 1e10, 1e11, 1e12, 1e13, 1e14, 1e15, 1e16,
    1e17, 1e18, 1e19, 1e20, 1e21, 1e22,
];

/// A `-` or `+` at `b[*i]`, stepped over: whether it was `-`.
#[inline]
fn sign(b: &[u8], i: &mut usize) -> bool {
    match b.get(*i) {
        Some(&c @ (b'-' | b'+')) => {
            *i += 1;
            c == b'-'
        }
        _ => false,
    }
}

/// The decimal digit at `b[i]`, if there is one.
#[inline]
fn digit(b: &[u8], i: usize) -> Option<u8> {
    b.get(i).map(|c| c.wrapping_sub(b'0')).filter(|d| *d < 10)
}

/// The decimal starting at `b[i]`, if it is a whole cell (followed by the separator, a line end
/// or the end of `b`) that the exact fast path takes: its value and end. `None` means "ask
/// [`parse_number`]", never "not a number".
#[inline]
fn fast_number(b: &[u8], mut i: usize, sep: u8) -> Option<(f64, usize)> {
    let neg = sign(b, &mut i);
    // The digits before and after the point run into one mantissa (wrapping: more than 19
    // digits are declined below, before the value is used).
    let mut m: u64 = 0;
    let mut digits = |i: &mut usize| {
        let start = *i;
        while let Some(d) = digit(b, *i) {
            m = m.wrapping_mul(10).wrapping_add(d as u64);
            *i += 1;
        }
        *i - start
    };
    let whole = digits(&mut i);
    let fraction = if b.get(i) == Some(&b'.') {
        i += 1;
        digits(&mut i)
    } else {
        0
    };
    let digits = whole + fraction;
    if digits > 19 {
        return None;
    }
    // The exponent of ten of the mantissa's last digit.
    let mut e: i32 = -(fraction as i32);
    if digits == 0 {
        return None;
    }
    if matches!(b.get(i), Some(b'e' | b'E')) {
        i += 1;
        let eneg = sign(b, &mut i);
        let mut x: i32 = 0;
        let mut n = 0;
        while let Some(d) = digit(b, i) {
            if n == 4 {
                return None;
            }
            x = x * 10 + d as i32;
            n += 1;
            i += 1;
        }
        if n == 0 {
            return None;
        }
        e += if eneg { -x } else { x };
    }
    match b.get(i) {
        None | Some(b'\n' | b'\r') => {}
        Some(&c) if c == sep => {}
        _ => return None,
    }
    if m > 1 << 53 || !(-22..=22).contains(&e) {
        return None;
    }
    let v = if e >= 0 {
        m as f64 * POW10[e as usize]
    } else {
        m as f64 / POW10[(-e) as usize]
    };
    Some((if neg { -v } else { v }, i))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The fast path's value of a cell, or `parse_number`'s where it declines.
    fn cell(s: &str) -> Option<f64> {
        match fast_number(s.as_bytes(), 0, b',') {
            Some((v, end)) => {
                assert_eq!(end, s.len(), "{s}");
                Some(v)
            }
            None => parse_number(s.as_bytes(), false),
        }
    }

    fn same(a: Option<f64>, b: Option<f64>) -> bool {
        match (a, b) {
            (Some(x), Some(y)) => x.to_bits() == y.to_bits() || x.is_nan() && y.is_nan(),
            (None, None) => true,
            _ => false,
        }
    }

    #[test]
    fn cells_read_as_the_reference_parser_reads_them() {
        let cases = [
            "0",
            "-0",
            "+0",
            "0.0",
            "-0.0",
            "97.6",
            "2.61",
            "25.0",
            "0.009",
            "1.",
            ".5",
            "-.5",
            "1e5",
            "1E+05",
            "1e-5",
            "2.5e-3",
            "1e22",
            "1e23",
            "1e-22",
            "1e-23",
            "9007199254740992",
            "9007199254740993",
            "12345678901234567890",
            "0.1234567890123456789",
            "3599.999",
            "1234567.125",
            "-17.25",
            "",
            "nan",
            "NaN",
            "null",
            "inf",
            "-infinity",
            "1e",
            "1e+",
            "-",
            "+",
            ".",
            "1.2.3",
            "0x10",
            " 5",
            "5 ",
            "1e99999",
            "00000000000000000001.5",
        ];
        for s in cases {
            assert!(
                same(cell(s), parse_number(s.as_bytes(), false)),
                "{s}: {:?} against {:?}",
                cell(s),
                parse_number(s.as_bytes(), false)
            );
        }
        // The fast path takes the usual cells itself.
        for s in ["97.6", "-0.009", "1e5", "3599.999"] {
            assert!(fast_number(s.as_bytes(), 0, b',').is_some(), "{s}");
        }
    }

    #[test]
    fn random_decimals_read_as_the_reference_parser_reads_them() {
        let mut x: u64 = 0x9E37_79B9_7F4A_7C15;
        let mut next = || {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            x
        };
        for _ in 0..200_000 {
            let r = next();
            let int = r % 10u64.pow((r >> 40) as u32 % 12);
            let frac_digits = (r >> 50) as usize % 12;
            let frac = next() % 10u64.pow(frac_digits as u32);
            let sign = if r & 1 == 1 { "-" } else { "" };
            let mut s = if frac_digits > 0 {
                format!("{sign}{int}.{frac:0frac_digits$}")
            } else {
                format!("{sign}{int}")
            };
            if r & 2 == 2 {
                s.push_str(&format!("e{}", (next() % 61) as i64 - 30));
            }
            assert!(same(cell(&s), parse_number(s.as_bytes(), false)), "{s}");
        }
    }

    #[test]
    fn rounding_to_whole_nanoseconds_is_round() {
        let mut cases = vec![
            0.5,
            -0.5,
            1.5,
            -1.5,
            2.5,
            0.49999999999999994,
            -0.49999999999999994,
        ];
        cases.extend([
            4503599627370495.5,
            -4503599627370495.5,
            4503599627370497.0,
            8.99e18,
        ]);
        cases.extend([-8.99e18, 1e-300, -0.0, 0.0, 123456789.5, 3599999000000.0001]);
        let mut x: u64 = 12345;
        for _ in 0..100_000 {
            x = x
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            let v = f64::from_bits(x);
            if v.is_finite() && v.abs() < 9e18 {
                cases.push(v);
            }
            cases.push((x >> 11) as f64 * 1e-3 - 4e12);
            cases.push((x % 2_000_000) as f64 * 0.5 - 5e5);
        }
        for v in cases {
            assert_eq!(round_to_i64(v), v.round() as i64, "{v:e}");
        }
    }

    fn layout(fields: &[Field], values: usize) -> Layout {
        Layout {
            separator: b',',
            decimal_comma: false,
            fields: fields.to_vec(),
            values,
            time_factor: 1e9,
        }
    }

    #[test]
    fn plain_rows_are_parsed_and_other_lines_stop_the_chunk() {
        let l = layout(
            &[Field::Time, Field::Value(0), Field::Skip, Field::Value(1)],
            2,
        );
        let (t, c) = parse_rows(b"0.001,1.5,x,2\r\n0.002,,y,nan\n0.003,-1e-3,,4", &l).unwrap();
        assert_eq!(t, [1_000_000, 2_000_000, 3_000_000]);
        assert_eq!(c[0][0], 1.5);
        assert!(c[0][1].is_nan());
        assert_eq!(c[0][2], -1e-3);
        assert_eq!(c[1][0], 2.0);
        assert!(c[1][1].is_nan());
        for bad in [
            "0.001,1,2,3\n\n",
            "# note\n",
            "0.001,\"1\",2,3\n",
            "0.001,1,2\n",
            "0.001,1,2,3,4\n",
            "0.001,abc,2,3\n",
            "nan,1,2,3\n",
            "0.001,1,2,3\r0.002,1,2,3\n",
            "1e300,1,2,3\n",
        ] {
            assert!(parse_rows(bad.as_bytes(), &l).is_none(), "{bad:?}");
        }
    }

    #[test]
    fn chunks_tile_the_file_at_line_starts() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("rows.csv");
        let mut text = String::from("t_s,p\n");
        let n = 300_000;
        for i in 0..n {
            text.push_str(&format!(
                "{},{}\n",
                i as f64 * 1e-3,
                (i % 977) as f64 * 0.25
            ));
        }
        std::fs::write(&p, &text).unwrap();
        let l = layout(&[Field::Time, Field::Value(0)], 1);
        for (threads, chunk) in [(1, CHUNK), (2, CHUNK), (3, CHUNK), (2, 7), (1, 100)] {
            let mut rows = PlainRows::start(&p, l.clone(), (6, 2), chunk, threads).unwrap();
            let (mut t, mut v, mut line) = (Vec::new(), Vec::new(), 2);
            loop {
                match rows.next() {
                    Next::Run(r) => {
                        assert_eq!(r.line0, line);
                        line += r.len() as u64;
                        t.extend(r.t_ns);
                        v.extend(r.cols[0].iter().copied());
                    }
                    Next::End => break,
                    Next::Stop { .. } => panic!("plain file stopped"),
                }
            }
            assert_eq!(t.len(), n, "{threads} threads");
            assert!(t
                .iter()
                .enumerate()
                .all(|(i, &x)| x == (i as f64 * 1e-3 * 1e9).round() as i64));
            assert!(v
                .iter()
                .enumerate()
                .all(|(i, &x)| x == (i % 977) as f64 * 0.25));
            assert_eq!(rows.offset(), text.len() as u64);
        }
    }
}
