//! Units at the edge: pressures in psig, psia, psi, kPa, bar, Pa; forces in N, lbf; the time
//! columns' seconds and milliseconds.
//! Values travel through `wip` in their file's unit (so conversions between formats are
//! bit-exact) and are converted to SI (gauge Pa, N) only where numbers are computed.
//!
//! Gauge versus absolute: `psig`, `psi`, `kPa`, `bar` and `Pa` are read as gauge (the DAQ
//! convention of the paper's logs); `psia` is absolute and is made gauge with
//! `p_atm = 101352.9 Pa` (`tab:parametersTable`).

use crate::core::error::ChannelError;

/// Pascal per psi, exact by the definitions of the pound-force and the inch (the model's
/// constant: one definition for the workspace).
pub use wip_model::PA_PER_PSI;
pub const P_ATM_PA: f64 = 101_352.9;
pub const N_PER_LBF: f64 = 4.448_221_615_260_5;

/// What a channel measures.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Quantity {
    Pressure,
    Force,
}

/// Multiply-and-offset to SI: `si = (x + offset) * scale`; pressure SI is gauge Pa.
pub fn si_factor(unit: &str) -> Result<(Quantity, f64, f64), ChannelError> {
    Ok(match unit.trim().to_ascii_lowercase().as_str() {
        "psig" | "psi" => (Quantity::Pressure, PA_PER_PSI, 0.0),
        "psia" => (Quantity::Pressure, PA_PER_PSI, -P_ATM_PA / PA_PER_PSI),
        "kpa" => (Quantity::Pressure, 1e3, 0.0),
        "bar" => (Quantity::Pressure, 1e5, 0.0),
        "pa" => (Quantity::Pressure, 1.0, 0.0),
        "n" => (Quantity::Force, 1.0, 0.0),
        "lbf" => (Quantity::Force, N_PER_LBF, 0.0),
        other => {
            return Err(ChannelError::UnknownUnit {
                unit: other.to_string(),
            })
        }
    })
}

/// A length with its unit, to meters: `1.41in`, `1.41 in`, `58.3mm`, `3.58cm`, `0.0583m`,
/// `0.19ft` (a bare number is refused: inches and metres are both in use).
pub fn parse_length_m(s: &str) -> Result<f64, String> {
    let t = s.trim();
    let (num, unit) = t.split_at(number_prefix_len(t));
    let not_a_length = || format!("`{s}`: not a length (e.g. 1.41in, 58.3mm)");
    // A unit starts with a letter (or is `"`); anything else left over is a malformed number.
    if unit
        .trim_start()
        .starts_with(|c: char| !(c.is_ascii_alphabetic() || c == '"'))
    {
        return Err(not_a_length());
    }
    let x: f64 = num.trim().parse().map_err(|_| not_a_length())?;
    let factor = match unit.trim().to_ascii_lowercase().as_str() {
        // A bare number could be inches or metres: 1.41 read as metres is a 40-fold MSE error.
        "" => {
            return Err(format!(
                "`{s}`: a length needs its unit ({}in, {}mm or {}m)",
                num.trim(),
                num.trim(),
                num.trim()
            ))
        }
        "m" => 1.0,
        "mm" => 1e-3,
        "cm" => 1e-2,
        "in" | "\"" => 0.0254,
        "ft" => 0.3048,
        u => {
            return Err(format!(
                "`{s}`: unknown length unit `{u}` (m, cm, mm, in, ft)"
            ))
        }
    };
    let m = x * factor;
    if !(m.is_finite() && m > 0.0) {
        return Err(format!("`{s}`: a length must be finite and positive"));
    }
    Ok(m)
}

/// Length in bytes of the decimal number that `s` starts with: a sign, digits with at most one
/// point, and an exponent (`e-2`, `E+3`) only when digits follow it, so that in `3.8e-2m` the
/// number is `3.8e-2` and the unit `m`. What follows is the unit (or, if the number is
/// malformed, part of the text the parse then refuses).
fn number_prefix_len(s: &str) -> usize {
    let b = s.as_bytes();
    let digits = |mut i: usize| {
        while i < b.len() && b[i].is_ascii_digit() {
            i += 1;
        }
        i
    };
    let mut i = usize::from(matches!(b.first(), Some(b'+' | b'-')));
    i = digits(i);
    if b.get(i) == Some(&b'.') {
        i = digits(i + 1);
    }
    if matches!(b.get(i), Some(b'e' | b'E')) {
        let mut j = i + 1;
        if matches!(b.get(j), Some(b'+' | b'-')) {
            j += 1;
        }
        let end = digits(j);
        if end > j {
            i = end;
        }
    }
    i
}

/// A unit in brackets at the end of a channel name: `Pressure (psig)`, `F [N]`.
pub fn unit_in_name(name: &str) -> Option<String> {
    let n = name.trim_end();
    for (open, close) in [('(', ')'), ('[', ']')] {
        if let Some(body) = n.strip_suffix(close) {
            if let Some(i) = body.rfind(open) {
                let u = body[i + 1..].trim();
                if !u.is_empty() {
                    return Some(u.to_string());
                }
            }
        }
    }
    None
}

/// The unit implied by a column name's suffix (`p_vent_psig` -> psig, `f_load_n` -> N).
pub fn unit_from_name(name: &str) -> Option<&'static str> {
    let lower = name.to_ascii_lowercase();
    [
        ("_psig", "psig"),
        ("_psia", "psia"),
        ("_psi", "psi"),
        ("_kpa", "kPa"),
        ("_bar", "bar"),
        ("_pa", "Pa"),
        ("_lbf", "lbf"),
        ("_n", "N"),
    ]
    .into_iter()
    .find(|(suffix, _)| lower.ends_with(suffix))
    .map(|(_, u)| u)
}

/// Time column names accepted (case-insensitive), with the factor from the column's unit to
/// nanoseconds. `wip` writes `t_s`.
pub const TIME_COLUMNS: [(&str, f64); 8] = [
    ("t_s", 1e9),
    ("time_s", 1e9),
    ("time (s)", 1e9),
    ("time [s]", 1e9),
    ("t_ms", 1e6),
    ("time_ms", 1e6),
    ("time (ms)", 1e6),
    ("time [ms]", 1e6),
];

/// The factor to nanoseconds of a time column named `name`, if it is one.
pub fn time_column_factor(name: &str) -> Option<f64> {
    let n = name.trim();
    TIME_COLUMNS
        .iter()
        .find(|(t, _)| t.eq_ignore_ascii_case(n))
        .map(|(_, f)| *f)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn conversions_by_hand() {
        let to_si = |u: &str, x: f64| {
            let (_, s, o) = si_factor(u).unwrap();
            (x + o) * s
        };
        assert!((to_si("psig", 100.0) - 689_475.729).abs() < 1e-3);
        assert!(
            (to_si("psia", 14.7) - (14.7 * PA_PER_PSI - P_ATM_PA)).abs() < 1e-9,
            "14.7 psia is ~0 gauge"
        );
        assert_eq!(to_si("kPa", 1.5), 1500.0);
        assert_eq!(to_si("bar", 2.0), 2e5);
        assert!((to_si("lbf", 1.0) - 4.448_221_615).abs() < 1e-9);
        assert_eq!(si_factor("N").unwrap().0, Quantity::Force);
        let e = si_factor("furlong").unwrap_err().to_string();
        assert!(e.contains("unknown unit `furlong`"), "{e}");
        assert_eq!(unit_from_name("p_vent_psig"), Some("psig"));
        assert_eq!(unit_from_name("f_load_n"), Some("N"));
        assert_eq!(unit_from_name("t_h_k"), None);
        assert_eq!(unit_in_name("Vent Pressure (psi)").as_deref(), Some("psi"));
        assert_eq!(unit_in_name("Hammer [kPa] ").as_deref(), Some("kPa"));
        assert_eq!(unit_in_name("Load cell"), None);
        assert!((parse_length_m("1.41in").unwrap() - 0.035814).abs() < 1e-12);
        assert!((parse_length_m(" 58.3 mm").unwrap() - 0.0583).abs() < 1e-12);
        assert_eq!(parse_length_m("0.5m").unwrap(), 0.5);
        assert_eq!(
            parse_length_m("1.41").unwrap_err(),
            "`1.41`: a length needs its unit (1.41in, 1.41mm or 1.41m)"
        );
        assert!(parse_length_m("3 furlong")
            .unwrap_err()
            .contains("unknown length unit `furlong`"));
        assert!(parse_length_m("-1mm").is_err() && parse_length_m("abc").is_err());
    }

    /// A number with an exponent keeps it, whatever unit follows.
    #[test]
    fn lengths_with_exponents() {
        for (s, m) in [
            ("3.8e-2m", 3.8e-2),
            ("3.8E-2 m", 3.8e-2),
            ("38e0mm", 38e-3),
            ("1e1in", 10.0 * 0.0254),
            ("5.83e+1mm", 5.83e1 * 1e-3),
            ("2e-2m", 2e-2),
            (".5cm", 0.5e-2),
            ("+4mm", 4e-3),
        ] {
            assert_eq!(parse_length_m(s), Ok(m), "{s}");
        }
        // `e` without digits after it is a unit's letter: `em` is not a length unit.
        assert_eq!(
            parse_length_m("3em").unwrap_err(),
            "`3em`: unknown length unit `em` (m, cm, mm, in, ft)"
        );
        assert_eq!(
            parse_length_m("1e400mm").unwrap_err(),
            "`1e400mm`: a length must be finite and positive"
        );
        assert_eq!(
            parse_length_m("inf").unwrap_err(),
            "`inf`: not a length (e.g. 1.41in, 58.3mm)"
        );
        assert_eq!(
            parse_length_m("nan m").unwrap_err(),
            "`nan m`: not a length (e.g. 1.41in, 58.3mm)"
        );
        assert_eq!(
            parse_length_m("1.2.3mm").unwrap_err(),
            "`1.2.3mm`: not a length (e.g. 1.41in, 58.3mm)"
        );
    }
}
