//! The strike table: one row per analysed strike, the 20 columns of the output contract (new
//! columns are only ever appended after them), and the way back from a written table to
//! [`StrikeRecord`]s.

use wip_telemetry::table::{Cell, CsvTable, Kind};
use wip_telemetry::TelemetryError;

use crate::record::{AbnormalReason, Class, StrikeRecord};

/// The strike table's columns, in order, with their types: the 20 of the contract, then the
/// appended ones.
pub const STRIKE_COLUMNS: [(&str, Kind); 21] = [
    ("run_id", Kind::Str),
    ("file", Kind::Str),
    ("strike", Kind::I64),
    ("t0_s", Kind::F64),
    ("t_se_s", Kind::F64),
    ("pv_t0_psig", Kind::F64),
    ("t_pkh_s", Kind::F64),
    ("ph_peak_psig", Kind::F64),
    ("t_hp_s", Kind::OptF64),
    ("t_close_s", Kind::F64),
    ("t_hlc_s", Kind::OptF64),
    ("class", Kind::Str),
    ("reason", Kind::OptStr),
    ("y0_m", Kind::OptF64),
    ("l_int_m", Kind::OptF64),
    ("e_p_j", Kind::OptF64),
    ("e_lint_j", Kind::OptF64),
    ("e_lmax_j", Kind::OptF64),
    ("e_lc_j", Kind::OptF64),
    ("shoot_iters", Kind::OptI64),
    ("e_p_sd_j", Kind::OptF64),
];

/// The table row of a strike of run `run_id` in `file`.
pub fn strike_row(run_id: &str, file: &str, r: &StrikeRecord) -> Vec<Cell> {
    vec![
        Cell::S(run_id.to_string()),
        Cell::S(file.to_string()),
        Cell::I(r.strike as i64),
        Cell::F(r.t0_s),
        Cell::F(r.t_se_s),
        Cell::F(r.pv_t0_psig),
        Cell::F(r.t_pkh_s),
        Cell::F(r.ph_peak_psig),
        Cell::OptF(r.t_hp_s),
        Cell::F(r.t_close_s),
        Cell::OptF(r.t_hlc_s),
        Cell::S(r.class.as_str().into()),
        Cell::OptS(r.reason.map(|x| x.as_str().to_string())),
        Cell::OptF(r.y0_m),
        Cell::OptF(r.l_int_m),
        Cell::OptF(r.e_p_j),
        Cell::OptF(r.e_lint_j),
        Cell::OptF(r.e_lmax_j),
        Cell::OptF(r.e_lc_j),
        Cell::OptI(r.shoot_iters.map(|n| n as i64)),
        Cell::OptF(r.e_p_sd_j),
    ]
}

/// A row of a written strike table.
#[derive(Debug, Clone, PartialEq)]
pub struct StrikeRow {
    pub run_id: String,
    pub file: String,
    pub record: StrikeRecord,
}

/// The numeric columns of the strike table other than `strike` and `shoot_iters`, in the order
/// of [`StrikeColumns::nums`].
pub const NUM_COLUMNS: [&str; 14] = [
    "t0_s",
    "t_se_s",
    "pv_t0_psig",
    "t_pkh_s",
    "ph_peak_psig",
    "t_hp_s",
    "t_close_s",
    "t_hlc_s",
    "y0_m",
    "l_int_m",
    "e_p_j",
    "e_lint_j",
    "e_lmax_j",
    "e_lc_j",
];

/// A strike table read back by column name, from any format (CSV here, Parquet in the CLI):
/// the one place where columns become [`StrikeRow`]s.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct StrikeColumns {
    /// `run_id`, `file`, `class`, `reason`.
    pub text: [Vec<Option<String>>; 4],
    /// `strike`, `shoot_iters`.
    pub ints: [Vec<Option<i64>>; 2],
    /// [`NUM_COLUMNS`].
    pub nums: [Vec<Option<f64>>; 14],
    /// The appended `e_p_sd_j`, empty when the table has no such column (it was written
    /// before the column existed).
    pub e_p_sd_j: Vec<Option<f64>>,
}

impl StrikeColumns {
    /// The rows; an error names the row (0-based) and what is wrong with it.
    pub fn rows(&self) -> Result<Vec<StrikeRow>, (usize, String)> {
        let n = self.text[0].len();
        let lens_agree = self.text.iter().all(|c| c.len() == n)
            && self.ints.iter().all(|c| c.len() == n)
            && self.nums.iter().all(|c| c.len() == n);
        if !lens_agree {
            return Err((0, "the columns have different lengths".into()));
        }
        (0..n)
            .map(|i| {
                let need = |k: usize| {
                    self.nums[k][i].ok_or_else(|| (i, format!("`{}` is empty", NUM_COLUMNS[k])))
                };
                let opt = |k: usize| self.nums[k][i];
                let text = |k: usize| self.text[k][i].as_deref().unwrap_or("");
                let class = match text(2) {
                    "normal" => Class::Normal,
                    "abnormal" => Class::Abnormal,
                    other => return Err((i, format!("class `{other}` is not normal or abnormal"))),
                };
                let reason = match text(3) {
                    "" => None,
                    t => Some(
                        AbnormalReason::parse(t)
                            .ok_or_else(|| (i, format!("unknown reason `{t}`")))?,
                    ),
                };
                let count = |v: Option<i64>| v.map(|n| n.max(0) as usize);
                Ok(StrikeRow {
                    run_id: text(0).to_string(),
                    file: text(1).to_string(),
                    record: StrikeRecord {
                        strike: count(self.ints[0][i])
                            .ok_or_else(|| (i, "`strike` is empty".to_string()))?,
                        t0_s: need(0)?,
                        t_se_s: need(1)?,
                        pv_t0_psig: need(2)?,
                        t_pkh_s: need(3)?,
                        ph_peak_psig: need(4)?,
                        t_hp_s: opt(5),
                        t_close_s: need(6)?,
                        t_hlc_s: opt(7),
                        class,
                        reason,
                        y0_m: opt(8),
                        l_int_m: opt(9),
                        e_p_j: opt(10),
                        e_lint_j: opt(11),
                        e_lmax_j: opt(12),
                        e_lc_j: opt(13),
                        shoot_iters: count(self.ints[1][i]),
                        e_p_sd_j: self.e_p_sd_j.get(i).copied().flatten(),
                    },
                })
            })
            .collect()
    }
}

/// Read a `strikes.csv` back, by column name. A class or reason that is not ours, or a
/// missing number, is an error naming the line.
pub fn read_strikes_csv(path: &std::path::Path) -> Result<Vec<StrikeRow>, TelemetryError> {
    let mut out = Vec::new();
    // In batches: a million strikes are never held as text whole.
    CsvTable::read_in_batches(path, READ_BATCH_ROWS, &mut |t| {
        out.extend(rows_of(&t)?);
        Ok(())
    })?;
    Ok(out)
}

/// Rows of a strike table read at a time ([`read_strikes_csv`]).
const READ_BATCH_ROWS: usize = 65_536;

/// The strike rows of one batch of a strike table.
fn rows_of(t: &CsvTable) -> Result<Vec<StrikeRow>, TelemetryError> {
    let text = |name: &str| -> Result<Vec<Option<String>>, TelemetryError> {
        Ok(t.strs(name)?
            .into_iter()
            .map(|s| Some(s.to_string()))
            .collect())
    };
    let int = |name: &str| -> Result<Vec<Option<i64>>, TelemetryError> {
        Ok(t.f64s(name)?
            .into_iter()
            .map(|v| v.map(|x| x as i64))
            .collect())
    };
    let mut cols = StrikeColumns {
        text: [
            text("run_id")?,
            text("file")?,
            text("class")?,
            text("reason")?,
        ],
        ints: [int("strike")?, int("shoot_iters")?],
        ..Default::default()
    };
    for (k, name) in NUM_COLUMNS.iter().enumerate() {
        cols.nums[k] = t.f64s(name)?;
    }
    cols.e_p_sd_j = t.f64s("e_p_sd_j").unwrap_or_default();
    cols.rows().map_err(|(i, what)| {
        TelemetryError::new(
            &t.path,
            wip_telemetry::Position::Line(i as u64 + t.first_line),
            wip_telemetry::ErrorKind::Csv(what),
        )
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use wip_telemetry::table::CsvTableWriter;

    /// A table written with [`strike_row`] reads back to the same records.
    #[test]
    fn rows_round_trip_through_csv() {
        let rec = |strike: usize, class: Class| StrikeRecord {
            strike,
            t0_s: 0.1 * strike as f64,
            t_se_s: 0.1 * strike as f64 + 0.18,
            pv_t0_psig: 97.5,
            t_pkh_s: 0.008,
            ph_peak_psig: 58.25,
            t_hp_s: (class == Class::Normal).then_some(0.0131),
            t_close_s: 0.02,
            t_hlc_s: None,
            class,
            reason: (class == Class::Abnormal).then_some(AbnormalReason::EventsOutOfOrder),
            y0_m: (class == Class::Normal).then_some(0.0127),
            l_int_m: (class == Class::Normal).then_some(0.066),
            e_p_j: (class == Class::Normal).then_some(13.1),
            e_lint_j: Some(12.0),
            e_lmax_j: Some(14.5),
            e_lc_j: None,
            shoot_iters: (class == Class::Normal).then_some(7),
            e_p_sd_j: (class == Class::Normal).then_some(0.4),
        };
        let recs = [rec(0, Class::Normal), rec(1, Class::Abnormal)];
        let d = tempfile::tempdir().unwrap();
        let p = d.path().join("strikes.csv");
        let mut t = CsvTableWriter::create(&p, &STRIKE_COLUMNS.map(|c| c.0)).unwrap();
        for r in &recs {
            t.write_row(&strike_row("run, one", "a.csv", r)).unwrap();
        }
        t.finish_staged().unwrap().commit().unwrap();
        let back = read_strikes_csv(&p).unwrap();
        assert_eq!(back.len(), 2);
        for (b, r) in back.iter().zip(&recs) {
            assert_eq!((b.run_id.as_str(), b.file.as_str()), ("run, one", "a.csv"));
            assert_eq!(&b.record, r);
        }
        let text = std::fs::read_to_string(&p)
            .unwrap()
            .replace("abnormal", "weird");
        std::fs::write(&p, text).unwrap();
        let e = read_strikes_csv(&p).unwrap_err().to_string();
        assert!(
            e.ends_with("strikes.csv:3: class `weird` is not normal or abnormal"),
            "{e}"
        );
    }
}
