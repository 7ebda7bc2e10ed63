//! The strike table: one row per analysed strike, the 20 columns of the output contract (new
//! columns are only ever appended after them), and the way back from a written table to
//! [`StrikeRecord`]s.

use wip_telemetry::table::{Cell, CsvTable, Kind};
use wip_telemetry::TelemetryError;

use crate::record::{AbnormalReason, Class, StrikeRecord};

/// The strike table's columns, in order, with their types.
pub const STRIKE_COLUMNS: [(&str, Kind); 20] = [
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
    ]
}

/// A row of a written strike table.
#[derive(Debug, Clone, PartialEq)]
pub struct StrikeRow {
    pub run_id: String,
    pub file: String,
    pub record: StrikeRecord,
}

/// Read a `strikes.csv` back, by column name. A class or reason that is not ours, or a
/// missing number, is an error naming the line.
pub fn read_strikes_csv(path: &std::path::Path) -> Result<Vec<StrikeRow>, TelemetryError> {
    let t = CsvTable::read(path)?;
    let num = |name: &str| t.f64s(name);
    let (t0, t_se, pv, t_pkh, ph_peak) = (
        num("t0_s")?,
        num("t_se_s")?,
        num("pv_t0_psig")?,
        num("t_pkh_s")?,
        num("ph_peak_psig")?,
    );
    let (t_hp, t_close, t_hlc, y0, l_int) = (
        num("t_hp_s")?,
        num("t_close_s")?,
        num("t_hlc_s")?,
        num("y0_m")?,
        num("l_int_m")?,
    );
    let (e_p, e_lint, e_lmax, e_lc, iters, strike) = (
        num("e_p_j")?,
        num("e_lint_j")?,
        num("e_lmax_j")?,
        num("e_lc_j")?,
        num("shoot_iters")?,
        num("strike")?,
    );
    let (run, file, class, reason) = (
        t.strs("run_id")?,
        t.strs("file")?,
        t.strs("class")?,
        t.strs("reason")?,
    );
    let bad = |i: usize, what: String| {
        TelemetryError::new(
            path,
            wip_telemetry::Position::Line(i as u64 + 2),
            wip_telemetry::ErrorKind::Csv(what),
        )
    };
    let mut rows = Vec::with_capacity(t.rows.len());
    for i in 0..t.rows.len() {
        let need = |v: &[Option<f64>], name: &str| {
            v[i].ok_or_else(|| bad(i, format!("column `{name}` is empty")))
        };
        let class = match class[i] {
            "normal" => Class::Normal,
            "abnormal" => Class::Abnormal,
            other => return Err(bad(i, format!("class `{other}` is not normal or abnormal"))),
        };
        let reason = match reason[i] {
            "" => None,
            text => Some(
                AbnormalReason::parse(text)
                    .ok_or_else(|| bad(i, format!("unknown reason `{text}`")))?,
            ),
        };
        rows.push(StrikeRow {
            run_id: run[i].to_string(),
            file: file[i].to_string(),
            record: StrikeRecord {
                strike: need(&strike, "strike")? as usize,
                t0_s: need(&t0, "t0_s")?,
                t_se_s: need(&t_se, "t_se_s")?,
                pv_t0_psig: need(&pv, "pv_t0_psig")?,
                t_pkh_s: need(&t_pkh, "t_pkh_s")?,
                ph_peak_psig: need(&ph_peak, "ph_peak_psig")?,
                t_hp_s: t_hp[i],
                t_close_s: need(&t_close, "t_close_s")?,
                t_hlc_s: t_hlc[i],
                class,
                reason,
                y0_m: y0[i],
                l_int_m: l_int[i],
                e_p_j: e_p[i],
                e_lint_j: e_lint[i],
                e_lmax_j: e_lmax[i],
                e_lc_j: e_lc[i],
                shoot_iters: iters[i].map(|n| n as usize),
            },
        });
    }
    Ok(rows)
}
