//! Streamed tables written as CSV or Parquet (chosen by the file extension), atomically.
//! Rows go out in batches so memory stays bounded however long the run.

use std::path::Path;

use anyhow::{bail, Context, Result};
use polars::prelude::{
    Column, DataFrame, DataType, Field, ParquetCompression, ParquetWriter, PlSmallStr, Schema,
};

use super::atomic::AtomicFile;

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

/// Output format from a path's extension.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Format {
    Csv,
    Parquet,
}

impl Format {
    pub fn of(path: &Path) -> Result<Self> {
        match path
            .extension()
            .and_then(|e| e.to_str())
            .map(|e| e.to_ascii_lowercase())
            .as_deref()
        {
            Some("csv") => Ok(Format::Csv),
            Some("parquet") | Some("pq") => Ok(Format::Parquet),
            _ => bail!(
                "{}: unknown table format (use .csv or .parquet)",
                path.display()
            ),
        }
    }
}

const BATCH_ROWS: usize = 65_536;

enum Backend {
    Csv(Box<csv::Writer<std::io::BufWriter<std::fs::File>>>),
    Parquet {
        writer: Box<polars::io::parquet::write::BatchedWriter<std::fs::File>>,
        sync: std::fs::File,
        cols: Vec<ColBuf>,
    },
}

enum ColBuf {
    F(Vec<f64>),
    OptF(Vec<Option<f64>>),
    I(Vec<i64>),
    OptI(Vec<Option<i64>>),
    B(Vec<bool>),
    S(Vec<String>),
    OptS(Vec<Option<String>>),
}

/// A table being written.
pub struct TableWriter {
    file: Option<AtomicFile>,
    schema: Vec<(String, Kind)>,
    backend: Backend,
    rows: u64,
}

/// Shortest text that parses back to the same f64 (std's `Debug`: `0.00002`, `2.1e-15`,
/// `300.0`), so CSV round trips are bit-exact.
fn fmt_f64(x: f64) -> String {
    if x.is_finite() {
        format!("{x:?}")
    } else if x.is_nan() {
        "NaN".into()
    } else if x > 0.0 {
        "inf".into()
    } else {
        "-inf".into()
    }
}

impl TableWriter {
    /// Create `path` with the given columns; `comments` become `# ` lines before a CSV header
    /// and key-value metadata in Parquet.
    pub fn create(path: &Path, schema: &[(&str, Kind)], comments: &[String]) -> Result<Self> {
        let fmt = Format::of(path)?;
        let mut file = AtomicFile::create(path)?;
        let schema: Vec<(String, Kind)> = schema.iter().map(|(n, k)| (n.to_string(), *k)).collect();
        let backend = match fmt {
            Format::Csv => {
                use std::io::Write;
                let mut w = file.take();
                for c in comments {
                    writeln!(w, "# {c}")
                        .with_context(|| format!("{}: write failed", path.display()))?;
                }
                let mut csv = csv::WriterBuilder::new().from_writer(w);
                csv.write_record(schema.iter().map(|(n, _)| n.as_str()))
                    .with_context(|| format!("{}: write failed", path.display()))?;
                Backend::Csv(Box::new(csv))
            }
            Format::Parquet => {
                let fields = schema
                    .iter()
                    .map(|(n, k)| Field::new(n.as_str().into(), dtype(*k)));
                let pl_schema = Schema::from_iter(fields);
                let w = file
                    .take()
                    .into_inner()
                    .map_err(|e| e.into_error())
                    .with_context(|| format!("{}: write failed", path.display()))?;
                let sync = w
                    .try_clone()
                    .with_context(|| format!("{}: cannot reopen", path.display()))?;
                let writer = ParquetWriter::new(w)
                    .with_compression(ParquetCompression::Zstd(None))
                    .batched(&pl_schema)
                    .with_context(|| format!("{}: cannot start parquet", path.display()))?;
                let cols = schema.iter().map(|(_, k)| new_buf(*k)).collect();
                Backend::Parquet {
                    writer: Box::new(writer),
                    sync,
                    cols,
                }
            }
        };
        Ok(Self {
            file: Some(file),
            schema,
            backend,
            rows: 0,
        })
    }

    pub fn write_row(&mut self, row: &[Cell]) -> Result<()> {
        if row.len() != self.schema.len() {
            bail!(
                "internal: row of {} cells for {} columns",
                row.len(),
                self.schema.len()
            );
        }
        self.rows += 1;
        match &mut self.backend {
            Backend::Csv(w) => {
                let cells = row.iter().map(|c| match c {
                    Cell::F(x) => fmt_f64(*x),
                    Cell::OptF(Some(x)) => fmt_f64(*x),
                    Cell::OptF(None) => String::new(),
                    Cell::I(i) => i.to_string(),
                    Cell::OptI(Some(i)) => i.to_string(),
                    Cell::OptI(None) => String::new(),
                    Cell::B(b) => b.to_string(),
                    Cell::S(t) => t.clone(),
                    Cell::OptS(t) => t.clone().unwrap_or_default(),
                });
                w.write_record(cells).context("csv write failed")?;
            }
            Backend::Parquet { cols, .. } => {
                for (buf, c) in cols.iter_mut().zip(row) {
                    match (buf, c) {
                        (ColBuf::F(v), Cell::F(x)) => v.push(*x),
                        (ColBuf::OptF(v), Cell::OptF(x)) => v.push(*x),
                        (ColBuf::OptF(v), Cell::F(x)) => v.push(Some(*x)),
                        (ColBuf::I(v), Cell::I(x)) => v.push(*x),
                        (ColBuf::OptI(v), Cell::OptI(x)) => v.push(*x),
                        (ColBuf::B(v), Cell::B(x)) => v.push(*x),
                        (ColBuf::S(v), Cell::S(x)) => v.push(x.clone()),
                        (ColBuf::OptS(v), Cell::OptS(x)) => v.push(x.clone()),
                        _ => bail!("internal: cell type does not match its column"),
                    }
                }
                if self.rows % BATCH_ROWS as u64 == 0 {
                    self.flush_parquet()?;
                }
            }
        }
        Ok(())
    }

    fn flush_parquet(&mut self) -> Result<()> {
        let Backend::Parquet { writer, cols, .. } = &mut self.backend else {
            return Ok(());
        };
        let n = match cols.first() {
            Some(c) => buf_len(c),
            None => 0,
        };
        if n == 0 {
            return Ok(());
        }
        let columns: Vec<Column> = self
            .schema
            .iter()
            .zip(cols.iter_mut())
            .map(|((name, _), buf)| {
                let name: PlSmallStr = name.as_str().into();
                match buf {
                    ColBuf::F(v) => Column::new(name, std::mem::take(v)),
                    ColBuf::OptF(v) => Column::new(name, std::mem::take(v)),
                    ColBuf::I(v) => Column::new(name, std::mem::take(v)),
                    ColBuf::OptI(v) => Column::new(name, std::mem::take(v)),
                    ColBuf::B(v) => Column::new(name, std::mem::take(v)),
                    ColBuf::S(v) => Column::new(name, std::mem::take(v)),
                    ColBuf::OptS(v) => Column::new(name, std::mem::take(v)),
                }
            })
            .collect();
        let df = DataFrame::new(n, columns).context("internal: building a parquet batch")?;
        writer.write_batch(&df).context("parquet write failed")?;
        Ok(())
    }

    /// Finish the file and move it into place.
    pub fn finish(self) -> Result<()> {
        self.finish_staged()?.commit()
    }

    /// Finish the file, complete and synced, but leave the rename to the caller.
    pub fn finish_staged(mut self) -> Result<super::atomic::Staged> {
        self.flush_parquet()?;
        let file = self.file.take().expect("file present until finish");
        let target = file.target().display().to_string();
        match self.backend {
            Backend::Csv(w) => {
                let inner = (*w)
                    .into_inner()
                    .map_err(|e| anyhow::anyhow!("{target}: write failed: {}", e.error()))?;
                file.stage_file(inner)
            }
            Backend::Parquet { writer, sync, .. } => {
                writer
                    .finish()
                    .with_context(|| format!("{target}: parquet footer"))?;
                drop(writer);
                file.stage_synced(&sync)
            }
        }
    }
}

fn dtype(k: Kind) -> DataType {
    match k {
        Kind::F64 | Kind::OptF64 => DataType::Float64,
        Kind::I64 | Kind::OptI64 => DataType::Int64,
        Kind::Bool => DataType::Boolean,
        Kind::Str | Kind::OptStr => DataType::String,
    }
}

fn new_buf(k: Kind) -> ColBuf {
    match k {
        Kind::F64 => ColBuf::F(Vec::with_capacity(BATCH_ROWS)),
        Kind::OptF64 => ColBuf::OptF(Vec::with_capacity(BATCH_ROWS)),
        Kind::I64 => ColBuf::I(Vec::new()),
        Kind::OptI64 => ColBuf::OptI(Vec::new()),
        Kind::Bool => ColBuf::B(Vec::new()),
        Kind::Str => ColBuf::S(Vec::new()),
        Kind::OptStr => ColBuf::OptS(Vec::new()),
    }
}

fn buf_len(b: &ColBuf) -> usize {
    match b {
        ColBuf::F(v) => v.len(),
        ColBuf::OptF(v) => v.len(),
        ColBuf::I(v) => v.len(),
        ColBuf::OptI(v) => v.len(),
        ColBuf::B(v) => v.len(),
        ColBuf::S(v) => v.len(),
        ColBuf::OptS(v) => v.len(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use polars::prelude::{ParquetReader, SerReader};

    fn sample_rows() -> Vec<[Cell; 4]> {
        (0..150_000)
            .map(|i| {
                let x = (i as f64).sqrt() * 1e-7 - 3.0;
                [
                    Cell::F(x),
                    Cell::OptF((i % 3 != 0).then_some(x * 2.0)),
                    Cell::I(i),
                    Cell::B(i % 2 == 0),
                ]
            })
            .collect()
    }

    const SCHEMA: [(&str, Kind); 4] = [
        ("x", Kind::F64),
        ("y", Kind::OptF64),
        ("i", Kind::I64),
        ("b", Kind::Bool),
    ];

    /// Parquet written in batches (150k rows, three batches) reads back exactly.
    #[test]
    fn parquet_round_trip() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("t.parquet");
        let rows = sample_rows();
        let mut t = TableWriter::create(&path, &SCHEMA, &["meta".into()]).unwrap();
        for r in &rows {
            t.write_row(r).unwrap();
        }
        t.finish().unwrap();
        let df = ParquetReader::new(std::fs::File::open(&path).unwrap())
            .finish()
            .unwrap();
        assert_eq!(df.height(), rows.len());
        let x = df.column("x").unwrap().f64().unwrap();
        let y = df.column("y").unwrap().f64().unwrap();
        let i = df.column("i").unwrap().i64().unwrap();
        for (k, r) in rows.iter().enumerate().step_by(997) {
            let Cell::F(xv) = r[0] else { unreachable!() };
            let Cell::OptF(yv) = r[1] else { unreachable!() };
            assert_eq!(x.get(k), Some(xv));
            assert_eq!(y.get(k), yv);
            assert_eq!(i.get(k), Some(k as i64));
        }
    }

    /// CSV floats parse back bit for bit; missing values are empty cells; comments precede the header.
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
        let mut t = TableWriter::create(
            &path,
            &[("v", Kind::F64), ("o", Kind::OptF64)],
            &["a comment".into()],
        )
        .unwrap();
        for v in vals {
            t.write_row(&[Cell::F(v), Cell::OptF(None)]).unwrap();
        }
        t.finish().unwrap();
        let text = std::fs::read_to_string(&path).unwrap();
        let mut lines = text.lines();
        assert_eq!(lines.next(), Some("# a comment"));
        assert_eq!(lines.next(), Some("v,o"));
        for (line, v) in lines.zip(vals) {
            let (a, b) = line.split_once(',').unwrap();
            assert_eq!(a.parse::<f64>().unwrap().to_bits(), v.to_bits(), "{line}");
            assert_eq!(b, "");
        }
        assert!(Format::of(Path::new("x.txt")).is_err());
    }
}
