//! Tolerances: what each summary field is (its quantity, its unit, its group), its default
//! tolerance, and the `--tol FIELD=VALUE` overrides.
//!
//! A field's quantity follows from its name (the units are in the names): counts `n_*` and
//! `samples`; energies `e_*` and `sum_*` (J); MSE `mse_*` (MJ/m3); rates `*_hz` and
//! `*_per_h`; pressures `*_psig*` and `*_mpa`; times `*_s` and `*_s_*`; lengths `*_m` and
//! `*_m_*`; and the text fields `run_id`, `files`, `simulant`. The rules are tried in that
//! order (`rop_m_per_h` is a rate, `mse_lint_mj_m3` an MSE), and a unit test checks that every
//! field of [`RunSummary::FIELDS`] has one.

use wip_analyze::run::RunSummary;

/// What a summary field measures.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Quantity {
    Count,
    Energy,
    Time,
    Pressure,
    Stress,
    Length,
    Mse,
    Rate,
    Speed,
    /// A dimensionless ratio (a gauge's gain).
    Ratio,
    /// A viscous friction, kg/s (`c_2`).
    Friction,
    Text,
}

/// The field groups: one JUnit test case per run and group.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum Group {
    Presence,
    Run,
    Counts,
    Energies,
    Times,
    Pressures,
    Geometry,
    Rates,
    Calibration,
    Strikes,
}

impl Group {
    /// Every group a run on both sides is checked for, in report order.
    pub const CHECKED: [Group; 9] = [
        Group::Run,
        Group::Counts,
        Group::Energies,
        Group::Times,
        Group::Pressures,
        Group::Geometry,
        Group::Rates,
        Group::Calibration,
        Group::Strikes,
    ];

    /// The JUnit test case's name.
    pub fn name(self) -> &'static str {
        match self {
            Group::Presence => "presence",
            Group::Run => "run info",
            Group::Counts => "counts",
            Group::Energies => "energies",
            Group::Times => "times",
            Group::Pressures => "pressures",
            Group::Geometry => "geometry and MSE",
            Group::Rates => "rates",
            Group::Calibration => "self-calibration",
            Group::Strikes => "strikes",
        }
    }
}

impl Quantity {
    /// The quantity of a summary field, from its name.
    pub fn of(field: &str) -> Option<Quantity> {
        let q = match field {
            "run_id" | "files" | "simulant" | "diagnostics" => Quantity::Text,
            f if f.starts_with("hammer_gain") => Quantity::Ratio,
            f if f.ends_with("_kg_s") => Quantity::Friction,
            "samples" => Quantity::Count,
            f if f.starts_with("n_") => Quantity::Count,
            f if f.starts_with("mse_") => Quantity::Mse,
            f if f.ends_with("_hz") => Quantity::Rate,
            f if f.ends_with("_per_h") => Quantity::Speed,
            f if f.starts_with("e_") || f.starts_with("sum_") => Quantity::Energy,
            f if f.contains("_psig") || f.ends_with("_psi") => Quantity::Pressure,
            f if f.ends_with("_mpa") => Quantity::Stress,
            f if f.ends_with("_s") || f.contains("_s_") => Quantity::Time,
            f if f.ends_with("_m") || f.contains("_m_") => Quantity::Length,
            _ => return None,
        };
        Some(q)
    }

    /// The unit the field is written in (empty for counts and text).
    pub fn unit(self) -> &'static str {
        match self {
            Quantity::Count | Quantity::Text | Quantity::Ratio => "",
            Quantity::Friction => "kg/s",
            Quantity::Energy => "J",
            Quantity::Time => "s",
            Quantity::Pressure => "psig",
            Quantity::Stress => "MPa",
            Quantity::Length => "m",
            Quantity::Mse => "MJ/m3",
            Quantity::Rate => "Hz",
            Quantity::Speed => "m/h",
        }
    }

    /// The units an absolute tolerance may be given in, with their value in the field's unit.
    pub fn units(self) -> &'static [(&'static str, f64)] {
        match self {
            Quantity::Count | Quantity::Text => &[],
            Quantity::Ratio => &[],
            Quantity::Friction => &[("kg/s", 1.0)],
            Quantity::Energy => &[("J", 1.0), ("mJ", 1e-3), ("kJ", 1e3)],
            Quantity::Time => &[("s", 1.0), ("ms", 1e-3), ("us", 1e-6), ("µs", 1e-6)],
            Quantity::Pressure => &[("psig", 1.0), ("psi", 1.0)],
            Quantity::Stress => &[("MPa", 1.0), ("kPa", 1e-3)],
            Quantity::Length => &[("m", 1.0), ("mm", 1e-3), ("um", 1e-6), ("µm", 1e-6)],
            Quantity::Mse => &[("MJ/m3", 1.0), ("MJ/m^3", 1.0), ("MPa", 1.0)],
            Quantity::Rate => &[("Hz", 1.0), ("kHz", 1e3)],
            Quantity::Speed => &[("m/h", 1.0), ("mm/h", 1e-3)],
        }
    }

    pub fn group(self) -> Group {
        match self {
            Quantity::Text => Group::Run,
            Quantity::Count => Group::Counts,
            Quantity::Energy => Group::Energies,
            Quantity::Time => Group::Times,
            Quantity::Pressure | Quantity::Stress => Group::Pressures,
            Quantity::Length | Quantity::Mse => Group::Geometry,
            Quantity::Rate | Quantity::Speed => Group::Rates,
            Quantity::Ratio | Quantity::Friction => Group::Calibration,
        }
    }

    fn what(self) -> &'static str {
        match self {
            Quantity::Count => "a count",
            Quantity::Energy => "an energy",
            Quantity::Time => "a time",
            Quantity::Pressure => "a pressure",
            Quantity::Stress => "a stress",
            Quantity::Length => "a length",
            Quantity::Mse => "a mechanical specific energy",
            Quantity::Rate => "a rate",
            Quantity::Speed => "a rate of penetration",
            Quantity::Ratio => "a ratio",
            Quantity::Friction => "a friction",
            Quantity::Text => "text",
        }
    }
}

/// A tolerance, with the text it is shown as.
#[derive(Debug, Clone, PartialEq)]
pub enum Tol {
    /// Not compared.
    Ignore,
    /// `|new − baseline| <= frac · |baseline|`.
    Rel { frac: f64, shown: String },
    /// `|new − baseline| <= abs`, in the field's own unit (`Abs` 0: exact; text: equal).
    Abs { abs: f64, shown: String },
}

impl Tol {
    pub fn exact() -> Tol {
        Tol::Abs {
            abs: 0.0,
            shown: "exact".into(),
        }
    }

    pub fn rel_percent(p: f64) -> Tol {
        Tol::Rel {
            frac: p / 100.0,
            shown: format!("{p} %"),
        }
    }

    /// True when `new` is within the tolerance of `base` (both finite).
    pub fn admits(&self, base: f64, new: f64) -> bool {
        let d = (new - base).abs();
        match self {
            Tol::Ignore => true,
            Tol::Rel { frac, .. } => d <= frac * base.abs(),
            Tol::Abs { abs, .. } => d <= *abs,
        }
    }

    pub fn shown(&self) -> &str {
        match self {
            Tol::Ignore => "ignored",
            Tol::Rel { shown, .. } | Tol::Abs { shown, .. } => shown,
        }
    }
}

/// The strike table's tolerance names (not summary fields).
pub const T0: &str = "t0_s";
pub const STRIKE_E: &str = "strike_e_j";

/// The default tolerance of a summary field.
pub fn default_tol(field: &str, q: Quantity) -> Tol {
    match q {
        Quantity::Text if field == "files" => Tol::Ignore,
        Quantity::Text | Quantity::Count => Tol::exact(),
        Quantity::Mse => Tol::rel_percent(2.0),
        _ => Tol::rel_percent(1.0),
    }
}

/// One `--tol FIELD=VALUE`, checked against the field (clap's value parser: a bad one is a
/// usage error, exit 2).
#[derive(Debug, Clone, PartialEq)]
pub struct TolSpec {
    pub field: String,
    pub tol: Tol,
}

/// Parse `FIELD=VALUE`: `VALUE` is `N%` (relative), `N` with a unit that fits the field, a bare
/// `N` (absolute, in the field's own unit), `exact`, or `ignore`.
pub fn parse_spec(s: &str) -> Result<TolSpec, String> {
    let (field, value) = s
        .split_once('=')
        .ok_or_else(|| format!("`{s}`: use FIELD=VALUE, e.g. e_p_j_mean=0.5% or t0_s=2ms"))?;
    let (field, value) = (field.trim(), value.trim());
    let q = match field {
        T0 => Quantity::Time,
        STRIKE_E => Quantity::Energy,
        "run_id" => {
            return Err("`run_id` is how runs are matched; it has no tolerance".to_string());
        }
        f => Quantity::of(f)
            .filter(|_| RunSummary::FIELDS.contains(&f))
            .ok_or_else(|| {
                format!(
                    "no field `{f}`: use a summary field ({}), or {T0} (strike matching), or {STRIKE_E} (per-strike energy)",
                    RunSummary::FIELDS[1..].join(", ")
                )
            })?,
    };
    let tol = parse_value(field, q, value)?;
    if field == T0 && !matches!(tol, Tol::Abs { .. }) {
        return Err(format!(
            "`{field}` is the time window strikes are matched in: give a time, e.g. {field}=2ms"
        ));
    }
    Ok(TolSpec {
        field: field.to_string(),
        tol,
    })
}

fn parse_value(field: &str, q: Quantity, value: &str) -> Result<Tol, String> {
    match value {
        "ignore" => return Ok(Tol::Ignore),
        "exact" => return Ok(Tol::exact()),
        _ => {}
    }
    if q == Quantity::Text {
        return Err(format!(
            "`{field}` is text: its tolerance is `exact` or `ignore`, not `{value}`"
        ));
    }
    // The longest leading number (`1e-3s`, `0.5MJ/m3`), then the unit.
    let (num, x) = value
        .char_indices()
        .map(|(i, c)| &value[..i + c.len_utf8()])
        .rev()
        .find_map(|n| n.parse::<f64>().ok().map(|x| (n, x)))
        .ok_or_else(|| {
            format!("`{field}={value}`: the tolerance is N%, N with a unit (e.g. 1%, 0.1ms), a bare N, exact or ignore")
        })?;
    let unit = value[num.len()..].trim();
    if !(x.is_finite() && x >= 0.0) {
        return Err(format!(
            "`{field}={value}`: a tolerance is finite and not negative"
        ));
    }
    if unit == "%" {
        return Ok(Tol::Rel {
            frac: x / 100.0,
            shown: format!("{num} %"),
        });
    }
    if unit.is_empty() {
        let own = q.unit();
        return Ok(Tol::Abs {
            abs: x,
            shown: if own.is_empty() {
                format!("± {num}")
            } else {
                format!("± {num} {own}")
            },
        });
    }
    let (_, factor) = q.units().iter().find(|(u, _)| *u == unit).ok_or_else(|| {
        let units: Vec<&str> = q.units().iter().map(|(u, _)| *u).collect();
        let fit = if units.is_empty() {
            "a bare N".to_string()
        } else {
            format!(
                "N with one of {}, or a bare N in {}",
                units.join(", "),
                q.unit()
            )
        };
        format!(
            "`{field}` is {}: the unit `{unit}` does not fit it (use N%, {fit})",
            q.what()
        )
    })?;
    Ok(Tol::Abs {
        abs: x * factor,
        shown: format!("± {num} {unit}"),
    })
}

/// The tolerances in force: the defaults with the overrides.
#[derive(Debug, Clone)]
pub struct Tolerances {
    /// One per summary field, in [`RunSummary::FIELDS`] order (`run_id` included, unused).
    pub fields: Vec<(&'static str, Quantity, Tol)>,
    /// Strikes whose `t0_s` are this close (s) are the same strike.
    pub t0_s: f64,
    pub t0_shown: String,
    /// Per matched strike: its energy (`E_p`, or `E|L_int` for an abnormal strike).
    pub strike_e: Tol,
}

impl Tolerances {
    pub fn new(specs: &[TolSpec]) -> Self {
        let mut t = Tolerances {
            fields: RunSummary::FIELDS
                .iter()
                .map(|&f| {
                    let q = Quantity::of(f).unwrap_or(Quantity::Text);
                    (f, q, default_tol(f, q))
                })
                .collect(),
            t0_s: 5e-3,
            t0_shown: "± 5 ms".into(),
            strike_e: Tol::rel_percent(5.0),
        };
        for s in specs {
            match (s.field.as_str(), &s.tol) {
                (T0, Tol::Abs { abs, shown }) => {
                    t.t0_s = *abs;
                    t.t0_shown = shown.clone();
                }
                (STRIKE_E, tol) => t.strike_e = tol.clone(),
                (f, tol) => {
                    if let Some(slot) = t.fields.iter_mut().find(|(n, _, _)| *n == f) {
                        slot.2 = tol.clone();
                    }
                }
            }
        }
        t
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_summary_field_has_a_quantity_and_the_documented_default() {
        for f in RunSummary::FIELDS {
            assert!(Quantity::of(f).is_some(), "{f} has no quantity");
        }
        let q = |f: &str| Quantity::of(f).unwrap();
        assert_eq!(q("rop_m_per_h"), Quantity::Speed);
        assert_eq!(q("mse_lint_mj_m3"), Quantity::Mse);
        assert_eq!(q("pv_t0_psig_mean"), Quantity::Pressure);
        assert_eq!(q("t_hp_s_std"), Quantity::Time);
        assert_eq!(q("duration_s"), Quantity::Time);
        assert_eq!(q("penetration_per_impact_m"), Quantity::Length);
        assert_eq!(q("l_int_m_mean"), Quantity::Length);
        assert_eq!(q("strike_rate_hz"), Quantity::Rate);
        assert_eq!(q("sum_norm_j"), Quantity::Energy);
        assert_eq!(q("samples"), Quantity::Count);
        assert_eq!(q("ucs_mpa"), Quantity::Stress);
        assert_eq!(q("hammer_zero_sd_psi"), Quantity::Pressure);
        assert_eq!(q("hammer_gain"), Quantity::Ratio);
        assert_eq!(q("c2_sd_kg_s"), Quantity::Friction);
        assert_eq!(q("diagnostics"), Quantity::Text);
        let t = Tolerances::new(&[]);
        let tol = |f: &str| t.fields.iter().find(|x| x.0 == f).unwrap().2.clone();
        assert_eq!(tol("files"), Tol::Ignore);
        assert_eq!(tol("simulant"), Tol::exact());
        assert_eq!(tol("n_abn"), Tol::exact());
        assert_eq!(tol("mse_lmax_mj_m3"), Tol::rel_percent(2.0));
        assert_eq!(tol("e_p_j_mean"), Tol::rel_percent(1.0));
        assert_eq!(tol("rop_m_per_h"), Tol::rel_percent(1.0));
        assert_eq!((t.t0_s, t.strike_e.clone()), (5e-3, Tol::rel_percent(5.0)));
    }

    #[test]
    fn tolerance_values_with_and_without_units() {
        let abs = |s: &str| match parse_spec(s).unwrap().tol {
            Tol::Abs { abs, .. } => abs,
            other => panic!("{s}: {other:?}"),
        };
        assert_eq!(abs("t_hp_s_mean=0.1ms"), 0.1 * 1e-3);
        assert_eq!(abs("t0_s=2ms"), 2e-3);
        assert_eq!(abs("t0_s = 1e-3 s"), 1e-3);
        assert_eq!(abs("t_hp_s_mean=50us"), 50.0 * 1e-6);
        assert_eq!(abs("e_p_j_mean=0.5"), 0.5);
        assert_eq!(abs("sum_norm_j=2J"), 2.0);
        assert_eq!(abs("pv_t0_psig_mean=0.5psi"), 0.5);
        assert_eq!(abs("l_int_m_mean=1mm"), 1e-3);
        assert_eq!(abs("mse_lint_mj_m3=0.5MJ/m3"), 0.5);
        assert_eq!(abs("mse_lint_mj_m3=3 MJ/m3"), 3.0);
        assert_eq!(abs("n_abn=2"), 2.0);
        assert_eq!(abs("simulant=exact"), 0.0);
        let rel = parse_spec("e_p_j_mean=0.5%").unwrap().tol;
        assert_eq!(
            rel,
            Tol::Rel {
                frac: 0.005,
                shown: "0.5 %".into()
            }
        );
        assert_eq!(parse_spec("files=ignore").unwrap().tol, Tol::Ignore);
        assert!(rel.admits(100.0, 100.5) && !rel.admits(100.0, 100.51));
    }

    #[test]
    fn bad_tolerances_name_the_field() {
        for (spec, want) in [
            ("nope=1%", "no field `nope`"),
            ("e_p_j_mean=3ms", "`e_p_j_mean` is an energy"),
            ("t_hp_s_mean=2J", "the unit `J` does not fit"),
            ("t0_s=5%", "`t0_s` is the time window"),
            ("simulant=1%", "`simulant` is text"),
            ("run_id=exact", "`run_id`"),
            ("e_p_j_mean=abc", "`e_p_j_mean=abc`"),
            ("e_p_j_mean=-1%", "`e_p_j_mean=-1%`"),
            ("e_p_j_mean", "FIELD=VALUE"),
            ("n_abn=1s", "`n_abn` is a count"),
        ] {
            let e = parse_spec(spec).unwrap_err();
            assert!(e.contains(want), "{spec}: {e}");
        }
    }
}
