//! The run summaries as text: `summary.json` (with the provenance), `summary.csv` (one row per
//! run) and `summary.md`, a Markdown table laid out like `tab:rockExperiment_results_mean` (runs
//! as columns). The numbers are `wip_analyze::run::RunSummary`'s fields, in its order.

use wip_analyze::run::{RunSummary, Value};
use wip_telemetry::table::{Cell, CsvTableWriter};

/// Largest `summary.json` read back, bytes (a summary is about 3 kB a run).
pub const MAX_SUMMARY_BYTES: u64 = 64 << 20;

/// The runs of a `summary.json` (`wip compare`, `wip plot`): a regular file of at most
/// [`MAX_SUMMARY_BYTES`], each run once.
pub fn read_runs(path: &std::path::Path) -> anyhow::Result<Vec<RunSummary>> {
    use anyhow::{bail, Context};
    use std::io::Read;
    let meta =
        std::fs::metadata(path).with_context(|| format!("{}: cannot read", path.display()))?;
    if !meta.is_file() {
        bail!("{}: not a regular file (a summary is one)", path.display());
    }
    let mut text = String::new();
    std::fs::File::open(path)
        .with_context(|| format!("{}: cannot read", path.display()))?
        .take(MAX_SUMMARY_BYTES + 1)
        .read_to_string(&mut text)
        .with_context(|| format!("{}: cannot read", path.display()))?;
    if text.len() as u64 > MAX_SUMMARY_BYTES {
        bail!(
            "{}: larger than {} MiB: not a `wip analyze` summary",
            path.display(),
            MAX_SUMMARY_BYTES >> 20
        );
    }
    #[derive(serde::Deserialize)]
    struct SummaryFile {
        runs: Vec<RunSummary>,
    }
    let file: SummaryFile = serde_json::from_str(&text)
        .with_context(|| format!("{}: not a `wip analyze` summary", path.display()))?;
    for (k, r) in file.runs.iter().enumerate() {
        if file.runs[..k].iter().any(|o| o.run_id == r.run_id) {
            bail!("{}: run `{}` appears twice", path.display(), r.run_id);
        }
    }
    Ok(file.runs)
}

/// A number for people: 4 significant digits, scientific below 1e-3.
pub fn human(x: f64) -> String {
    if x == 0.0 || !x.is_finite() {
        return format!("{x}");
    }
    let a = x.abs();
    if a < 1e-3 {
        return format!("{x:.3e}");
    }
    let digits = (3 - a.log10().floor() as i32).max(0) as usize;
    format!("{x:.digits$}")
}

/// A Markdown table cell: `|`, backslashes and line breaks would break the table.
pub fn md_cell(t: &str) -> String {
    t.replace('\\', "\\\\")
        .replace('|', "\\|")
        .replace(['\r', '\n'], " ")
}

/// The Markdown table: one column per run.
pub fn markdown(runs: &[RunSummary]) -> String {
    let mut out = String::new();
    out.push_str("| quantity |");
    for r in runs {
        out.push_str(&format!(" {} |", md_cell(&r.run_id)));
    }
    out.push_str("\n|---|");
    out.push_str(&"---:|".repeat(runs.len()));
    out.push('\n');
    if runs.is_empty() {
        return out;
    }
    let fields: Vec<Vec<(&str, Value)>> = runs.iter().map(RunSummary::fields).collect();
    for (k, key) in RunSummary::FIELDS.iter().enumerate().skip(1) {
        out.push_str(&format!("| `{key}` |"));
        for f in &fields {
            let cell = match &f[k].1 {
                Value::Int(i) => i.to_string(),
                Value::Num(Some(x)) => human(*x),
                Value::Text(Some(s)) => md_cell(s),
                _ => "–".to_string(),
            };
            out.push_str(&format!(" {cell} |"));
        }
        out.push('\n');
    }
    out
}

/// `summary.csv`: a header of the field names, then one row per run, written by the same CSV
/// table writer as the strike table (floats bit-exact, text quoted where needed).
pub fn csv(runs: &[RunSummary]) -> anyhow::Result<String> {
    if runs.is_empty() {
        return Ok(String::new());
    }
    let path = std::path::Path::new("summary.csv");
    let mut t = CsvTableWriter::new(Vec::new(), RunSummary::FIELDS, path)?;
    for r in runs {
        let cells: Vec<Cell> = r
            .fields()
            .into_iter()
            .map(|(_, v)| match v {
                Value::Int(i) => Cell::I(i as i64),
                Value::Num(x) => Cell::OptF(x),
                Value::Text(t) => Cell::OptS(t),
            })
            .collect();
        t.write_row(&cells)?;
    }
    Ok(String::from_utf8(t.into_inner()?)?)
}

/// One run as a JSON object, keys in alphabetical order; a missing or non-finite number is
/// `null`.
pub fn to_json(r: &RunSummary) -> serde_json::Value {
    let mut m = serde_json::Map::new();
    for (k, v) in r.fields() {
        let j = match v {
            Value::Int(i) => serde_json::json!(i),
            Value::Num(Some(x)) if x.is_finite() => serde_json::json!(x),
            Value::Num(_) | Value::Text(None) => serde_json::Value::Null,
            Value::Text(Some(s)) => serde_json::json!(s),
        };
        m.insert(k.to_string(), j);
    }
    serde_json::Value::Object(m)
}

/// `summary.json`: the provenance and the runs.
pub fn json(provenance: &serde_json::Value, runs: &[RunSummary]) -> serde_json::Result<String> {
    let v = serde_json::json!({
        "provenance": provenance,
        "runs": runs.iter().map(to_json).collect::<Vec<_>>(),
    });
    Ok(serde_json::to_string_pretty(&v)? + "\n")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn numbers_for_people_and_cells_that_keep_the_table() {
        assert_eq!(human(94.71234), "94.71");
        assert_eq!(human(0.0583), "0.05830");
        assert_eq!(human(13700.0), "13700");
        assert_eq!(human(2.3e-4), "2.300e-4");
        assert_eq!(md_cell("a|b\nc"), "a\\|b c");
    }
}
