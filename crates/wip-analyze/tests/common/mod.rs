//! Reading the committed synthetic logs of `testdata/` through the library's own conditioning
//! (shared by the tests and the bench, which includes this file by path).

use std::path::{Path, PathBuf};

use wip_analyze::condition::Log;
use wip_telemetry::table::CsvTable;
use wip_telemetry::Channels;

/// `testdata/`, or the directory in `WIP_ACCURACY_DIR` (the larger logs `scripts/accuracy`
/// generates, same names).
#[allow(dead_code)] // not every test binary reads a truth table
pub fn testdata() -> PathBuf {
    match std::env::var_os("WIP_ACCURACY_DIR") {
        Some(d) => PathBuf::from(d),
        None => Path::new(env!("CARGO_MANIFEST_DIR")).join("../../testdata"),
    }
}

/// rock1k.csv's data rows `copies` times one after the other (the copies after the first
/// carry the time on, 55.12 s each), changed by `edit` (row index over all copies, cells; `false`
/// drops the row), written to `dir`.
#[allow(dead_code)] // not every test binary edits a log
pub fn edited_rock1k(
    dir: &Path,
    name: &str,
    copies: usize,
    edit: impl Fn(usize, &mut Vec<String>) -> bool,
) -> PathBuf {
    let text = std::fs::read_to_string(testdata().join("rock1k.csv")).unwrap();
    let (header, rows): (Vec<&str>, Vec<&str>) = text
        .lines()
        .partition(|l| l.starts_with('#') || l.starts_with("t_s"));
    let mut out = header.join("\n") + "\n";
    for (row, line) in (0..copies).flat_map(|_| &rows).enumerate() {
        let mut cells: Vec<String> = line.split(',').map(str::to_string).collect();
        if row >= rows.len() {
            cells[0] = format!("{}", row as f64 / 1000.0);
        }
        if edit(row, &mut cells) {
            out += &cells.join(",");
            out.push('\n');
        }
    }
    let p = dir.join(name);
    std::fs::write(&p, out).unwrap();
    p
}

/// A log's sample period and its vent, hammer and load-cell channels.
#[allow(dead_code)] // not every test binary reads a log
pub fn read_log(name: &str) -> (f64, Vec<f64>, Vec<f64>, Vec<f64>) {
    let l = Log::read(
        &testdata().join(format!("{name}.csv")),
        &Channels::default(),
    )
    .unwrap();
    let n = l.pv_psig.len();
    (
        l.dt_s,
        l.pv_psig,
        l.ph_psig,
        l.f_lc_n.unwrap_or_else(|| vec![f64::NAN; n]),
    )
}

/// One row of a truth table.
#[allow(dead_code)] // the bench reads logs only
pub struct Truth {
    pub t0: f64,
    pub t_h: f64,
    pub e: f64,
    pub t_close: f64,
    pub abnormal: bool,
}

#[allow(dead_code)] // the bench reads logs only
pub fn read_truth(name: &str) -> Vec<Truth> {
    let t = CsvTable::read(&testdata().join(format!("{name}_truth.csv"))).unwrap();
    let num = |c: &str| t.f64s(c).unwrap();
    let (t0, t_h, e, t_close) = (
        num("t0_s"),
        num("t_h_s"),
        num("e_strike_j"),
        num("t_close_s"),
    );
    let abnormal = t.strs("abnormal").unwrap();
    (0..t.rows.len())
        .map(|i| Truth {
            t0: t0[i].unwrap(),
            t_h: t_h[i].unwrap_or(f64::NAN),
            e: e[i].unwrap(),
            t_close: t_close[i].unwrap(),
            abnormal: abnormal[i] == "true",
        })
        .collect()
}
