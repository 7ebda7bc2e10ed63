//! Reading the committed synthetic logs of `testdata/` (shared by the accuracy tests and the
//! bench, which includes this file by path).

use std::path::{Path, PathBuf};

/// `testdata/`, or the directory in `WIP_ACCURACY_DIR` (the larger logs `scripts/accuracy`
/// generates, same names).
fn testdata() -> PathBuf {
    match std::env::var_os("WIP_ACCURACY_DIR") {
        Some(d) => PathBuf::from(d),
        None => Path::new(env!("CARGO_MANIFEST_DIR")).join("../../testdata"),
    }
}

/// A log's sample period and its `p_vent_psig`, `p_hammer_psig`, `f_load_n` columns.
pub fn read_log(name: &str) -> (f64, Vec<f64>, Vec<f64>, Vec<f64>) {
    let text = std::fs::read_to_string(testdata().join(format!("{name}.csv"))).unwrap();
    let rows: Vec<Vec<f64>> = text
        .lines()
        .filter(|l| !l.starts_with('#'))
        .skip(1)
        .map(|l| {
            l.split(',')
                .map(|c| c.parse().unwrap_or(f64::NAN))
                .collect()
        })
        .collect();
    let col = |k: usize| rows.iter().map(|r| r[k]).collect();
    (rows[1][0] - rows[0][0], col(1), col(2), col(3))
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
    let text = std::fs::read_to_string(testdata().join(format!("{name}_truth.csv"))).unwrap();
    text.lines()
        .filter(|l| !l.starts_with('#'))
        .skip(1)
        .map(|l| {
            let c: Vec<&str> = l.split(',').collect();
            Truth {
                t0: c[1].parse().unwrap(),
                t_h: c[2].parse().unwrap_or(f64::NAN),
                e: c[3].parse().unwrap(),
                t_close: c[6].parse().unwrap(),
                abnormal: c[8] == "true",
            }
        })
        .collect()
}
