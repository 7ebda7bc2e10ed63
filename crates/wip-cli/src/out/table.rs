//! Streamed tables written as CSV or Parquet (chosen by the file extension), atomically.
//! Rows go out in batches so memory stays bounded however long the run. The CSV form is
//! `wip_telemetry::table`'s (header first, bit-exact floats); Parquet carries the provenance as
//! key-value metadata.

use std::path::Path;

use anyhow::{bail, Context, Result};
use polars::io::parquet::write::KeyValueMetadata;
use polars::prelude::{
    Column, DataFrame, DataType, Field, ParquetCompression, ParquetWriter, PlSmallStr, Schema,
};
use wip_analyze::strikes::{StrikeColumns, StrikeRow, NUM_COLUMNS};
use wip_telemetry::atomic::{AtomicFile, Staged};
use wip_telemetry::table::CsvTableWriter;
pub use wip_telemetry::table::{Cell, Kind};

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
    Csv(Box<CsvTableWriter>),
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

impl TableWriter {
    /// Create `path` with the given columns. `comments` become `# ` lines before a CSV header
    /// (for the model's tables; a result table has none) and `metadata` (key, value) pairs the
    /// Parquet file's key-value metadata.
    pub fn create(
        path: &Path,
        schema: &[(&str, Kind)],
        comments: &[String],
        metadata: &[(String, String)],
    ) -> Result<Self> {
        let fmt = Format::of(path)?;
        let schema: Vec<(String, Kind)> = schema.iter().map(|(n, k)| (n.to_string(), *k)).collect();
        let (file, backend) = match fmt {
            Format::Csv => {
                let names: Vec<&str> = schema.iter().map(|(n, _)| n.as_str()).collect();
                let w = CsvTableWriter::with_comments(path, &names, comments)?;
                (None, Backend::Csv(Box::new(w)))
            }
            Format::Parquet => {
                let mut file = AtomicFile::create(path)?;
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
                let kv = KeyValueMetadata::from_static(metadata.to_vec());
                let writer = ParquetWriter::new(w)
                    .with_compression(ParquetCompression::Zstd(None))
                    .with_key_value_metadata(Some(kv))
                    .batched(&pl_schema)
                    .with_context(|| format!("{}: cannot start parquet", path.display()))?;
                let cols = schema.iter().map(|(_, k)| new_buf(*k)).collect();
                (
                    Some(file),
                    Backend::Parquet {
                        writer: Box::new(writer),
                        sync,
                        cols,
                    },
                )
            }
        };
        Ok(Self {
            file,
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
            Backend::Csv(w) => w.write_row(row)?,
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
                if self.rows.is_multiple_of(BATCH_ROWS as u64) {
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
        Ok(self.finish_staged()?.commit()?)
    }

    /// Finish the file, complete and synced, but leave the rename to the caller.
    pub fn finish_staged(mut self) -> Result<Staged> {
        self.flush_parquet()?;
        match (self.backend, self.file.take()) {
            (Backend::Csv(w), _) => Ok(w.finish_staged()?),
            (Backend::Parquet { writer, sync, .. }, Some(file)) => {
                let target = file.target().display().to_string();
                writer
                    .finish()
                    .with_context(|| format!("{target}: parquet footer"))?;
                drop(writer);
                Ok(file.stage_synced(&sync)?)
            }
            (Backend::Parquet { .. }, None) => bail!("internal: parquet table without its file"),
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

/// Read a `strikes.parquet` back, by column name.
pub fn read_strikes_parquet(path: &Path) -> Result<Vec<StrikeRow>> {
    use polars::prelude::{ParquetReader, SerReader};
    let file =
        std::fs::File::open(path).with_context(|| format!("{}: cannot open", path.display()))?;
    let df = ParquetReader::new(file)
        .finish()
        .with_context(|| format!("{}: not a readable Parquet file", path.display()))?;
    let col = |name: &str| {
        df.column(name)
            .with_context(|| format!("{}: no column `{name}`", path.display()))
    };
    let typed =
        |name: &str, what: &str| format!("{}: column `{name}` is not {what}", path.display());
    let f64s = |name: &str| -> Result<Vec<Option<f64>>> {
        let ca = col(name)?.f64().with_context(|| typed(name, "Float64"))?;
        Ok((0..ca.len()).map(|i| ca.get(i)).collect())
    };
    let i64s = |name: &str| -> Result<Vec<Option<i64>>> {
        let ca = col(name)?.i64().with_context(|| typed(name, "Int64"))?;
        Ok((0..ca.len()).map(|i| ca.get(i)).collect())
    };
    let strs = |name: &str| -> Result<Vec<Option<String>>> {
        let ca = col(name)?.str().with_context(|| typed(name, "String"))?;
        Ok((0..ca.len())
            .map(|i| ca.get(i).map(str::to_string))
            .collect())
    };
    let mut cols = StrikeColumns {
        text: [
            strs("run_id")?,
            strs("file")?,
            strs("class")?,
            strs("reason")?,
        ],
        ints: [i64s("strike")?, i64s("shoot_iters")?],
        ..Default::default()
    };
    for (k, name) in NUM_COLUMNS.iter().enumerate() {
        cols.nums[k] = f64s(name)?;
    }
    cols.e_p_sd_j = f64s("e_p_sd_j").unwrap_or_default();
    cols.rows()
        .map_err(|(i, what)| anyhow::anyhow!("{}: row {i}: {what}", path.display()))
}

/// The provenance in a strike table's Parquet metadata (key `wip`), if it has one.
pub fn read_parquet_provenance(path: &Path) -> Result<Option<serde_json::Value>> {
    use polars::prelude::{ParquetReader, SerReader};
    let file =
        std::fs::File::open(path).with_context(|| format!("{}: cannot open", path.display()))?;
    let mut r = ParquetReader::new(file);
    let meta = r
        .get_metadata()
        .with_context(|| format!("{}: not a readable Parquet file", path.display()))?;
    let text = meta
        .key_value_metadata
        .iter()
        .flatten()
        .find(|kv| kv.key == "wip")
        .and_then(|kv| kv.value.clone());
    Ok(text.and_then(|t| serde_json::from_str::<serde_json::Value>(&t).ok()))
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
        let meta = [("k".to_string(), "v".to_string())];
        let mut t = TableWriter::create(&path, &SCHEMA, &[], &meta).unwrap();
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
}
