//! Result tables as CSV: typed cells written atomically with bit-exact floats, and read back
//! by column name. A result table's first line is its header, so that the usual readers
//! (`polars.read_csv`, `pandas.read_csv`, Python's `csv`) open it with their defaults; the
//! model's tables (traces, truth) may open with `#` comment lines that say how they were made.

use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use crate::core::atomic::{AtomicFile, Staged};
use crate::core::error::{ErrorKind, Position, Result, TelemetryError};

/// Column types of our tables.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    F64,
    /// Nullable float (an empty CSV cell).
    OptF64,
    I64,
    /// Nullable integer (an empty CSV cell).
    OptI64,
    Bool,
    Str,
    /// Nullable text (an empty CSV cell).
    OptStr,
}

/// One cell.
#[derive(Debug, Clone, PartialEq)]
pub enum Cell {
    F(f64),
    OptF(Option<f64>),
    I(i64),
    OptI(Option<i64>),
    B(bool),
    S(String),
    OptS(Option<String>),
}

/// Shortest text that parses back to the same f64 (std's `Debug`: `2e-5`, `2.1e-15`,
/// `300.0`), so CSV round trips are bit-exact.
pub fn fmt_f64(x: f64) -> String {
    let mut out = String::new();
    push_f64(&mut out, x);
    out
}

/// [`fmt_f64`] appended to `out`.
pub fn push_f64(out: &mut String, x: f64) {
    use std::fmt::Write as _;
    if x.is_nan() {
        out.push_str("NaN");
    } else if x.is_infinite() {
        out.push_str(if x > 0.0 { "inf" } else { "-inf" });
    } else {
        let _ = write!(out, "{x:?}");
    }
}

impl Cell {
    /// The CSV text of the cell (before quoting): floats by [`fmt_f64`], a missing value empty.
    pub fn text(&self) -> String {
        let mut out = String::new();
        self.push_text(&mut out);
        out
    }

    /// [`Cell::text`] appended to `out`.
    pub fn push_text(&self, out: &mut String) {
        use std::fmt::Write as _;
        match self {
            Cell::F(x) | Cell::OptF(Some(x)) => push_f64(out, *x),
            Cell::I(i) | Cell::OptI(Some(i)) => {
                let _ = write!(out, "{i}");
            }
            Cell::OptF(None) | Cell::OptI(None) | Cell::OptS(None) => {}
            Cell::B(b) => out.push_str(if *b { "true" } else { "false" }),
            Cell::S(t) | Cell::OptS(Some(t)) => out.push_str(t),
        }
    }
}

/// A CSV table being written: the header first, then rows; nothing appears under the file's
/// name until [`CsvTableWriter::finish_staged`]'s result is committed.
pub struct CsvTableWriter<W: std::io::Write = BufWriter<File>> {
    file: Option<AtomicFile>,
    target: PathBuf,
    w: csv::Writer<W>,
    columns: usize,
    /// The `#` lines of the table's sidecar.
    meta: Vec<String>,
    /// A row's cell texts, back to back, and where each ends.
    text: String,
    ends: Vec<usize>,
}

impl CsvTableWriter {
    pub fn create(path: &Path, columns: &[&str]) -> Result<Self> {
        Self::with_comments(path, columns, &[])
    }

    /// A table with `comments` in its sidecar (`NAME.csv.meta`, [`crate::csv::sidecar`]): the
    /// table itself starts with its header.
    pub fn with_comments(path: &Path, columns: &[&str], comments: &[String]) -> Result<Self> {
        let mut file = AtomicFile::create(path)?;
        let w = file.take();
        let mut t = CsvTableWriter::new(w, columns, path)?;
        t.file = Some(file);
        t.meta = comments.to_vec();
        Ok(t)
    }

    /// The complete, synced file, waiting for its rename.
    pub fn finish_staged(mut self) -> Result<Staged> {
        let inner = self.w.into_inner().map_err(|e| {
            let kind = e.error().kind();
            TelemetryError::io(&self.target, "write failed", std::io::Error::from(kind))
        })?;
        match self.file.take() {
            Some(f) => Ok(
                crate::csv::sidecar::stage(&self.target, &self.meta)?.then(f.stage_file(inner)?)
            ),
            None => Err(TelemetryError::new(
                &self.target,
                Position::File,
                ErrorKind::Write("the table has no file".into()),
            )),
        }
    }
}

impl<W: std::io::Write> CsvTableWriter<W> {
    /// A table on any writer (`path` names it in errors): standard output, a buffer.
    pub fn new(w: W, columns: &[&str], path: &Path) -> Result<Self> {
        let mut w = csv::WriterBuilder::new().from_writer(w);
        let target = path.to_path_buf();
        w.write_record(columns)
            .map_err(|e| write_error(&target, e))?;
        Ok(Self {
            file: None,
            target,
            w,
            columns: columns.len(),
            meta: Vec::new(),
            text: String::new(),
            ends: Vec::new(),
        })
    }

    pub fn write_row(&mut self, row: &[Cell]) -> Result<()> {
        if row.len() != self.columns {
            return Err(TelemetryError::new(
                &self.target,
                Position::File,
                ErrorKind::Write(format!(
                    "row of {} cells for {} columns",
                    row.len(),
                    self.columns
                )),
            ));
        }
        // Every cell's text in one buffer, then the record from slices of it.
        self.text.clear();
        self.ends.clear();
        for c in row {
            c.push_text(&mut self.text);
            self.ends.push(self.text.len());
        }
        let text = self.text.as_bytes();
        let starts = std::iter::once(0).chain(self.ends.iter().copied());
        self.w
            .write_record(starts.zip(&self.ends).map(|(a, &b)| &text[a..b]))
            .map_err(|e| write_error(&self.target, e))
    }

    /// Flush the rows written so far through to the writer (a live table on a pipe).
    pub fn flush(&mut self) -> Result<()> {
        self.w
            .flush()
            .map_err(|e| TelemetryError::io(&self.target, "write failed", e))
    }

    /// Flush and hand back the writer (for a table on a writer of the caller's).
    pub fn into_inner(self) -> Result<W> {
        let target = self.target;
        self.w.into_inner().map_err(|e| {
            TelemetryError::io(
                &target,
                "write failed",
                std::io::Error::from(e.error().kind()),
            )
        })
    }
}

fn write_error(path: &Path, e: csv::Error) -> TelemetryError {
    match e.into_kind() {
        csv::ErrorKind::Io(io) => TelemetryError::io(path, "write failed", io),
        other => TelemetryError::new(path, Position::File, ErrorKind::Write(format!("{other:?}"))),
    }
}

/// A CSV table read whole: its header and its rows as text. For our own result tables, which
/// are small (one row per strike or per run); `#` comment lines (the model's truth tables have
/// a preamble) are skipped.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct CsvTable {
    pub path: PathBuf,
    pub columns: Vec<String>,
    pub rows: Vec<Vec<String>>,
    /// The file line of `rows[0]` (2 unless the table is a later batch,
    /// [`CsvTable::read_in_batches`]).
    pub first_line: u64,
}

impl CsvTable {
    pub fn read(path: &Path) -> Result<Self> {
        let mut whole = None;
        Self::read_in_batches(path, usize::MAX, &mut |t| {
            whole = Some(t);
            Ok(())
        })?;
        Ok(whole.unwrap_or_else(|| unreachable!("a table is handed over at least once")))
    }

    /// Read the table `batch` rows at a time, each batch handed to `f` as a table of its own
    /// (with the header's columns; `first_line` its first row's line), so that a large table is
    /// never held as text whole. A table without rows is handed over once, empty.
    pub fn read_in_batches(
        path: &Path,
        batch: usize,
        f: &mut dyn FnMut(CsvTable) -> Result<()>,
    ) -> Result<()> {
        let file = File::open(path).map_err(|e| TelemetryError::io(path, "cannot open", e))?;
        let mut r = csv::ReaderBuilder::new()
            .comment(Some(b'#'))
            .from_reader(std::io::BufReader::new(file));
        let csv_err = |e: csv::Error| {
            let line = e.position().map_or(0, |p| p.line());
            let text = e.to_string();
            match e.into_kind() {
                csv::ErrorKind::Io(io) => TelemetryError::io(path, "read failed", io),
                _ => TelemetryError::new(path, Position::Line(line), ErrorKind::Csv(text)),
            }
        };
        let columns: Vec<String> = r
            .headers()
            .map_err(csv_err)?
            .iter()
            .map(str::to_string)
            .collect();
        let table = |rows, first_line| CsvTable {
            path: path.to_path_buf(),
            columns: columns.clone(),
            rows,
            first_line,
        };
        let (mut rows, mut first_line, mut handed) = (Vec::new(), 2u64, false);
        for rec in r.records() {
            rows.push(rec.map_err(csv_err)?.iter().map(str::to_string).collect());
            if rows.len() >= batch {
                let n = rows.len() as u64;
                f(table(std::mem::take(&mut rows), first_line))?;
                first_line += n;
                handed = true;
            }
        }
        if !rows.is_empty() || !handed {
            f(table(rows, first_line))?;
        }
        Ok(())
    }

    /// Index of a column, or an error naming it and the file.
    pub fn column(&self, name: &str) -> Result<usize> {
        self.columns.iter().position(|c| c == name).ok_or_else(|| {
            TelemetryError::new(
                &self.path,
                Position::Line(1),
                ErrorKind::NoColumn {
                    name: name.to_string(),
                    columns: self.columns.join(", "),
                },
            )
        })
    }

    /// A column of numbers; an empty cell is `None`.
    pub fn f64s(&self, name: &str) -> Result<Vec<Option<f64>>> {
        let c = self.column(name)?;
        self.rows
            .iter()
            .enumerate()
            .map(|(i, row)| {
                let s = row.get(c).map_or("", String::as_str);
                if s.is_empty() {
                    return Ok(None);
                }
                s.parse::<f64>().map(Some).map_err(|_| {
                    TelemetryError::new(
                        &self.path,
                        Position::Line(i as u64 + self.first_line),
                        ErrorKind::BadCell {
                            column: name.to_string(),
                            text: s.to_string(),
                        },
                    )
                })
            })
            .collect()
    }

    /// A column of text.
    pub fn strs(&self, name: &str) -> Result<Vec<&str>> {
        let c = self.column(name)?;
        Ok(self
            .rows
            .iter()
            .map(|row| row.get(c).map_or("", String::as_str))
            .collect())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Batches hand over every row once, in order, and an error in a later batch names its
    /// line in the file.
    #[test]
    fn batches_keep_the_rows_and_their_lines() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("t.csv");
        std::fs::write(&p, "a,b\n1,x\n2,y\n3,z\nbad,w\n5,v\n").unwrap();
        let mut seen = Vec::new();
        CsvTable::read_in_batches(&p, 2, &mut |t| {
            seen.push((t.first_line, t.strs("b").unwrap().join("")));
            Ok(())
        })
        .unwrap();
        assert_eq!(seen, [(2, "xy".into()), (4, "zw".into()), (6, "v".into())]);
        let e = CsvTable::read_in_batches(&p, 2, &mut |t| t.f64s("a").map(drop)).unwrap_err();
        assert!(e.to_string().contains("t.csv:5:"), "{e}");
        assert_eq!(CsvTable::read(&p).unwrap().rows.len(), 5);
    }

    /// Floats parse back bit for bit; missing values are empty cells; the header is the first
    /// line; the reader finds columns by name.
    #[test]
    fn csv_round_trip_is_bit_exact() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("t.csv");
        let vals = [
            0.1,
            1.0 / 3.0,
            2.1105768643641093e-15,
            -6894.757293168361,
            1e300,
            300.0,
            0.00002,
        ];
        let mut t = CsvTableWriter::create(&path, &["v", "o", "s"]).unwrap();
        for v in vals {
            t.write_row(&[Cell::F(v), Cell::OptF(None), Cell::S("a,b".into())])
                .unwrap();
        }
        assert!(t.write_row(&[Cell::F(1.0)]).is_err(), "wrong width");
        assert!(!path.exists(), "nothing under the name before the commit");
        t.finish_staged().unwrap().commit().unwrap();
        let text = std::fs::read_to_string(&path).unwrap();
        let mut lines = text.lines();
        assert_eq!(lines.next(), Some("v,o,s"));
        for (line, v) in lines.zip(vals) {
            let (a, rest) = line.split_once(',').unwrap();
            assert_eq!(a.parse::<f64>().unwrap().to_bits(), v.to_bits(), "{line}");
            assert_eq!(rest, ",\"a,b\"");
        }
        let back = CsvTable::read(&path).unwrap();
        let v = back.f64s("v").unwrap();
        assert_eq!(v.len(), vals.len());
        assert!(v
            .iter()
            .zip(vals)
            .all(|(a, b)| a.unwrap().to_bits() == b.to_bits()));
        assert_eq!(back.f64s("o").unwrap(), vec![None; vals.len()]);
        assert_eq!(back.strs("s").unwrap()[0], "a,b");
        let e = back.column("nope").unwrap_err().to_string();
        assert!(
            e.ends_with("t.csv:1: no column `nope` (the table has v, o, s)"),
            "{e}"
        );
    }
}
