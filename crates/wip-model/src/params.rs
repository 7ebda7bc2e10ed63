//! Every parameter of `tab:parametersTable` in one serde struct, SI units, paper defaults;
//! presets `ideal`, `calibrated` (1a/1b/1c) and `mars`.
//!
//! Deviations and choices, named:
//! * Areas are derived from the tabulated diameters (`A_h = pi D_h^2/4 = 6.357e-4 m^2` against the
//!   tabulated 6.359e-4; `A_v1 = 8.107e-5` against 8.11e-5; `A_v2 = 1.5328e-4` against 1.5332e-4),
//!   so that a sweep of a diameter moves its area. The differences are below 0.05 %.
//! * `rho_atm` is derived, `p_atm / (R T_0atm)` (1.17697 kg/m^3 for air, tabulated 1.1769).
//! * The gap `h` is the tabulated 7.5e-5 m, not `(D_ch - D_h)/2 = 9.5e-5 m` from `eq:hgapsize`
//!   (`docs/model.md` convention C7); it is its own parameter so either can be used.
//! * `p_o` is gauge: the valve opens at `p_v = p_atm + p_o` (convention 1).
//! * `t_open_frac` is `t_open / t_close` of `eq:Av1topen` (0.75).

use serde::{Deserialize, Serialize};
use thiserror::Error;

use crate::gas::Gas;

/// Pascal per psi (exact: 0.45359237 kgf * 9.80665 / 0.0254^2).
pub const PA_PER_PSI: f64 = 6_894.757_293_168_361;

/// Valve-area law `A_v1(t)` (`docs/model.md` convention C10).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ValveLaw {
    /// Full bore from `t0` to `t_close`.
    Step,
    /// `eq:Av1TimingEq`: quadratic opening to `t_open = t_open_frac * t_close`, linear closing.
    Paper,
    /// User table of `[t since opening (s), area fraction]`, linearly interpolated, held at its
    /// end values, and zero from `t_close` on.
    Table(Vec<[f64; 2]>),
}

/// Hammer-chamber energy closure (`docs/model.md` convention C6).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum EnergyClosure {
    /// `eq:Th` as published, with `v = |ydot|` (no boundary work).
    Paper,
    /// Open-system first law with `p dV` boundary work.
    FirstLaw,
}

/// All model inputs. Field names carry their SI unit.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Params {
    /// Gravitational acceleration `g` (9.81).
    pub g_m_s2: f64,
    /// Vent chamber volume `V_v` (7.25e-5).
    pub v_v_m3: f64,
    /// Vent chamber volumetric efficiency `eta_v` (1; 0.75 calibrated), `eq:Vveff`.
    pub eta_v: f64,
    /// Valve diameter `D_v1` (0.01016).
    pub d_v1_m: f64,
    /// Flapper valve close time after opening `t_close` (0.02 ideal).
    pub t_close_s: f64,
    /// `t_open / t_close` (0.75, `eq:Av1topen`).
    pub t_open_frac: f64,
    /// Flapper valve discharge coefficient `C_v1` (0.45).
    pub c_v1: f64,
    /// Mass flow rate into the vent chamber `mdot_in` (7.14e-4).
    pub mdot_in_kg_s: f64,
    /// Valve opening pressure `p_o`, gauge (100 psig = 689476 Pa).
    pub p_o_pa: f64,
    /// Exhaust hole diameter `D_v2` (0.01397; area of all holes as one orifice).
    pub d_v2_m: f64,
    /// Exhaust discharge coefficient `C_v2` (0.60).
    pub c_v2: f64,
    /// Constant friction `c_1` (0).
    pub c1_n: f64,
    /// Rayleigh friction `c_2` (0; 1.75 calibrated).
    pub c2_kg_s: f64,
    /// Exhaust dead volume `V_0e` (3.967e-7).
    pub v_0e_m3: f64,
    /// Hammer chamber dead volume `V_0h` (1.131e-5).
    pub v_0h_m3: f64,
    /// Hammer mass `M_h` (0.143).
    pub m_h_kg: f64,
    /// Spring stiffness `k` (96).
    pub k_n_m: f64,
    /// Uncompressed spring length `L_s` (0.127).
    pub l_s_m: f64,
    /// Hammer diameter `D_h` (0.02845).
    pub d_h_m: f64,
    /// Hammer chamber diameter `D_ch` (0.02864).
    pub d_ch_m: f64,
    /// Hammer length `L_h` (0.030).
    pub l_h_m: f64,
    /// Hammer chamber length `L_ch` (0.1088).
    pub l_ch_m: f64,
    /// Initial hammer position at `t0` (0).
    pub y0_m: f64,
    /// Gap around the hammer `h` (7.5e-5, as tabulated).
    pub h_gap_m: f64,
    /// Stagnation atmospheric temperature `T_0atm` (300).
    pub t_0atm_k: f64,
    /// Atmospheric pressure `p_atm` (101352.9 = 14.7 psi).
    pub p_atm_pa: f64,
    /// Wall stiffness `k_w` (1e6).
    pub k_w_n_m: f64,
    /// Wall damping `c_w` (1000).
    pub c_w_n_s_m: f64,
    /// Pressure ratio above which orifice flow is taken laminar (linear in the pressure
    /// difference); 0.999. Not in the paper: see `chambers::orifice_flow`. 1 disables it.
    pub orifice_r_lam: f64,
    /// Working gas (air).
    pub gas: Gas,
    /// Valve-area law (step).
    pub valve: ValveLaw,
    /// Hammer-chamber energy closure (paper).
    pub energy: EnergyClosure,
}

impl Default for Params {
    fn default() -> Self {
        Self {
            g_m_s2: 9.81,
            v_v_m3: 7.25e-5,
            eta_v: 1.0,
            d_v1_m: 0.01016,
            t_close_s: 0.02,
            t_open_frac: 0.75,
            c_v1: 0.45,
            mdot_in_kg_s: 7.14e-4,
            p_o_pa: 100.0 * PA_PER_PSI,
            d_v2_m: 0.01397,
            c_v2: 0.60,
            c1_n: 0.0,
            c2_kg_s: 0.0,
            v_0e_m3: 3.967e-7,
            v_0h_m3: 1.131e-5,
            m_h_kg: 0.143,
            k_n_m: 96.0,
            l_s_m: 0.127,
            d_h_m: 0.02845,
            d_ch_m: 0.02864,
            l_h_m: 0.030,
            l_ch_m: 0.1088,
            y0_m: 0.0,
            h_gap_m: 7.5e-5,
            t_0atm_k: 300.0,
            p_atm_pa: 101_352.9,
            k_w_n_m: 1e6,
            c_w_n_s_m: 1000.0,
            orifice_r_lam: 0.999,
            gas: Gas::AIR,
            valve: ValveLaw::Step,
            energy: EnergyClosure::Paper,
        }
    }
}

/// A load-cell experiment whose measured means drive the `calibrated` preset
/// (`tab:experimental_results_mean`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LcCase {
    A1,
    B1,
    C1,
}

impl LcCase {
    pub const ALL: [LcCase; 3] = [LcCase::A1, LcCase::B1, LcCase::C1];

    pub fn id(self) -> &'static str {
        match self {
            LcCase::A1 => "1a",
            LcCase::B1 => "1b",
            LcCase::C1 => "1c",
        }
    }

    /// `(target p_o psig, measured p_v(t0) psig, t_close s, L_int m)` from
    /// `tab:experimental_results_mean`.
    pub fn measured(self) -> (f64, f64, f64, f64) {
        match self {
            LcCase::A1 => (100.0, 97.36, 0.0230, 0.0653),
            LcCase::B1 => (80.0, 77.51, 0.0232, 0.0673),
            LcCase::C1 => (60.0, 60.96, 0.0264, 0.0685),
        }
    }
}

/// Named parameter sets (`docs/model.md`, Presets).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Preset {
    /// `sec:idealModelResults`: air, `c2 = 0`, `eta_v = 1`, step valve, `t_close = 0.02 s`, `y0 = 0`.
    Ideal,
    /// `sec:ModelComp`: air, `eta_v = 0.75`, `c2 = 1.75`, paper valve; `p_o = p_v(t0)`,
    /// `t_close` and `y0 = L_max - L_int` from the case's measured means.
    Calibrated(LcCase),
    /// `sec: Representative Mars drilling case`: CO2, otherwise ideal.
    Mars,
}

impl Preset {
    pub fn name(self) -> String {
        match self {
            Preset::Ideal => "ideal".into(),
            Preset::Calibrated(c) => format!("calibrated-{}", c.id()),
            Preset::Mars => "mars".into(),
        }
    }

    pub fn params(self) -> Params {
        let ideal = Params::default();
        match self {
            Preset::Ideal => ideal,
            Preset::Mars => Params {
                gas: Gas::CO2,
                ..ideal
            },
            Preset::Calibrated(case) => {
                let (_, pv0, t_close, l_int) = case.measured();
                let l_max = ideal.l_ch_m - ideal.l_h_m;
                Params {
                    eta_v: 0.75,
                    c2_kg_s: 1.75,
                    valve: ValveLaw::Paper,
                    p_o_pa: pv0 * PA_PER_PSI,
                    t_close_s: t_close,
                    y0_m: l_max - l_int,
                    ..ideal
                }
            }
        }
    }
}

impl std::str::FromStr for Preset {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Ok(match s.to_ascii_lowercase().as_str() {
            "ideal" => Preset::Ideal,
            "mars" => Preset::Mars,
            "calibrated" | "calibrated-1a" | "1a" => Preset::Calibrated(LcCase::A1),
            "calibrated-1b" | "1b" => Preset::Calibrated(LcCase::B1),
            "calibrated-1c" | "1c" => Preset::Calibrated(LcCase::C1),
            _ => {
                return Err(format!(
                    "unknown preset `{s}` (ideal, calibrated[-1a|-1b|-1c], mars)"
                ))
            }
        })
    }
}

/// A parameter that cannot describe a drill.
#[derive(Debug, Error, Clone, PartialEq)]
#[non_exhaustive]
pub enum ParamError {
    #[error("parameter `{name}` = {value}: {why}")]
    Invalid {
        name: &'static str,
        value: f64,
        why: &'static str,
    },
    #[error("valve table: {0}")]
    ValveTable(String),
    #[error("cannot read parameters: {0}")]
    Parse(String),
    #[error("unknown parameter `{0}`")]
    Unknown(String),
}

impl Params {
    /// Maximum hammer travel `L_max = L_ch - L_h`.
    pub fn l_max_m(&self) -> f64 {
        self.l_ch_m - self.l_h_m
    }

    /// Parse a TOML document; absent fields keep their paper defaults.
    pub fn from_toml_str(s: &str) -> Result<Self, ParamError> {
        let p: Params = toml::from_str(s).map_err(|e| ParamError::Parse(e.to_string()))?;
        p.validate()?;
        Ok(p)
    }

    /// Overlay a (partial) TOML parameter file on these parameters: keys present in the file
    /// replace ours, nested tables (`[gas]`) merge key by key.
    pub fn overlay_toml(&mut self, s: &str) -> Result<(), ParamError> {
        let over: toml::Table = toml::from_str(s).map_err(|e| ParamError::Parse(e.to_string()))?;
        let mut doc: toml::Table =
            toml::Table::try_from(&*self).map_err(|e| ParamError::Parse(e.to_string()))?;
        fn merge(dst: &mut toml::Table, src: toml::Table) {
            for (k, v) in src {
                match (dst.get_mut(&k), v) {
                    (Some(toml::Value::Table(d)), toml::Value::Table(s)) => merge(d, s),
                    (_, v) => {
                        dst.insert(k, v);
                    }
                }
            }
        }
        merge(&mut doc, over);
        let p: Params = doc
            .try_into()
            .map_err(|e: toml::de::Error| ParamError::Parse(e.to_string()))?;
        p.validate()?;
        *self = p;
        Ok(())
    }

    pub fn to_toml_string(&self) -> String {
        toml::to_string(self).unwrap_or_default()
    }

    /// Set one parameter by its field name (`c2_kg_s`, `gas.gamma`, `valve`, `energy`).
    /// Numbers are parsed as numbers; anything else as a string (`valve=paper`).
    /// Unit aliases at the edge: a name ending in `_psig`/`_psi` sets the `_pa` field
    /// (times 6894.757), `_mm` sets `_m`, `_ms` sets `_s`.
    pub fn set(&mut self, name: &str, value: &str) -> Result<(), ParamError> {
        let (field, factor) = resolve_alias(name);
        let mut doc: toml::Table =
            toml::Table::try_from(&*self).map_err(|e| ParamError::Parse(e.to_string()))?;
        let parsed: toml::Value = match value.trim().parse::<f64>() {
            Ok(x) => toml::Value::Float(x * factor),
            Err(_) => {
                if factor != 1.0 {
                    return Err(ParamError::Parse(format!(
                        "`{name}` needs a number, got `{value}`"
                    )));
                }
                let v = value.trim();
                toml::Value::String(v.to_string())
            }
        };
        let mut parts = field.split('.').peekable();
        let mut table = &mut doc;
        while let Some(part) = parts.next() {
            if parts.peek().is_none() {
                if !table.contains_key(part) {
                    return Err(ParamError::Unknown(name.to_string()));
                }
                table.insert(part.to_string(), parsed);
                break;
            }
            table = match table.get_mut(part) {
                Some(toml::Value::Table(t)) => t,
                _ => return Err(ParamError::Unknown(name.to_string())),
            };
        }
        let p: Params = doc.try_into().map_err(|e: toml::de::Error| {
            ParamError::Parse(format!("`{name}` = `{value}`: {e}"))
        })?;
        p.validate()?;
        *self = p;
        Ok(())
    }

    /// Check that the parameters describe a physical drill.
    pub fn validate(&self) -> Result<(), ParamError> {
        let positive: [(&'static str, f64); 19] = [
            ("g_m_s2", self.g_m_s2.max(f64::MIN_POSITIVE)), // g may be 0 but not negative
            ("v_v_m3", self.v_v_m3),
            ("eta_v", self.eta_v),
            ("d_v1_m", self.d_v1_m),
            ("t_close_s", self.t_close_s),
            ("d_v2_m", self.d_v2_m),
            ("v_0e_m3", self.v_0e_m3),
            ("v_0h_m3", self.v_0h_m3),
            ("m_h_kg", self.m_h_kg),
            ("d_h_m", self.d_h_m),
            ("l_h_m", self.l_h_m),
            ("l_ch_m", self.l_ch_m),
            ("t_0atm_k", self.t_0atm_k),
            ("p_atm_pa", self.p_atm_pa),
            ("k_w_n_m", self.k_w_n_m),
            ("gas.r_j_kgk", self.gas.r_j_kgk),
            ("gas.mu_pa_s", self.gas.mu_pa_s),
            ("c_v1", self.c_v1),
            ("c_v2", self.c_v2),
        ];
        for (name, value) in positive {
            if !(value.is_finite() && value > 0.0) {
                return Err(ParamError::Invalid {
                    name,
                    value,
                    why: "must be finite and > 0",
                });
            }
        }
        let non_negative: [(&'static str, f64); 9] = [
            ("g_m_s2", self.g_m_s2),
            ("mdot_in_kg_s", self.mdot_in_kg_s),
            ("c1_n", self.c1_n),
            ("c2_kg_s", self.c2_kg_s),
            ("k_n_m", self.k_n_m),
            ("c_w_n_s_m", self.c_w_n_s_m),
            ("h_gap_m", self.h_gap_m),
            ("p_o_pa", self.p_o_pa),
            ("l_s_m", self.l_s_m),
        ];
        for (name, value) in non_negative {
            if !(value.is_finite() && value >= 0.0) {
                return Err(ParamError::Invalid {
                    name,
                    value,
                    why: "must be finite and >= 0",
                });
            }
        }
        if !(self.gas.gamma.is_finite() && self.gas.gamma > 1.0) {
            return Err(ParamError::Invalid {
                name: "gas.gamma",
                value: self.gas.gamma,
                why: "must be > 1",
            });
        }
        if !(self.orifice_r_lam.is_finite()
            && self.orifice_r_lam > self.gas.critical_pressure_ratio())
        {
            return Err(ParamError::Invalid {
                name: "orifice_r_lam",
                value: self.orifice_r_lam,
                why: "must exceed the critical pressure ratio (use 1 for the published law)",
            });
        }
        if !(self.t_open_frac > 0.0 && self.t_open_frac < 1.0) {
            return Err(ParamError::Invalid {
                name: "t_open_frac",
                value: self.t_open_frac,
                why: "must be in (0, 1)",
            });
        }
        if self.l_max_m() <= 0.0 {
            return Err(ParamError::Invalid {
                name: "l_ch_m",
                value: self.l_ch_m,
                why: "must exceed l_h_m (L_max > 0)",
            });
        }
        if !(self.y0_m.is_finite() && self.y0_m >= 0.0 && self.y0_m < self.l_max_m()) {
            return Err(ParamError::Invalid {
                name: "y0_m",
                value: self.y0_m,
                why: "must be in [0, L_max)",
            });
        }
        if let ValveLaw::Table(rows) = &self.valve {
            if rows.is_empty() {
                return Err(ParamError::ValveTable("no rows".into()));
            }
            for (i, w) in rows.windows(2).enumerate() {
                if w[1][0].partial_cmp(&w[0][0]) != Some(std::cmp::Ordering::Greater) {
                    return Err(ParamError::ValveTable(format!(
                        "row {}: time {} does not increase",
                        i + 2,
                        w[1][0]
                    )));
                }
            }
            for (i, r) in rows.iter().enumerate() {
                if !(r[0].is_finite() && r[1].is_finite() && (0.0..=1.0).contains(&r[1])) {
                    return Err(ParamError::ValveTable(format!(
                        "row {}: need finite time and a fraction in [0, 1], got {:?}",
                        i + 1,
                        r
                    )));
                }
            }
        }
        Ok(())
    }
}

fn resolve_alias(name: &str) -> (String, f64) {
    for (suffix, to, factor) in [
        ("_psig", "_pa", PA_PER_PSI),
        ("_psi", "_pa", PA_PER_PSI),
        ("_mm", "_m", 1e-3),
        ("_ms", "_s", 1e-3),
    ] {
        if let Some(stem) = name.strip_suffix(suffix) {
            return (format!("{stem}{to}"), factor);
        }
    }
    (name.to_string(), 1.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_the_paper_table() {
        let p = Params::default();
        assert_eq!(p.v_v_m3, 7.25e-5);
        assert!(
            (p.p_o_pa - 689_475.7).abs() < 0.1,
            "100 psi = 689476 Pa (table)"
        );
        assert!((p.l_max_m() - 0.0788).abs() < 1e-12);
        p.validate().unwrap();
    }

    #[test]
    fn presets() {
        let c = Preset::Calibrated(LcCase::B1).params();
        assert_eq!(
            (c.eta_v, c.c2_kg_s, c.valve.clone()),
            (0.75, 1.75, ValveLaw::Paper)
        );
        assert!((c.y0_m - (0.0788 - 0.0673)).abs() < 1e-12);
        assert!((c.p_o_pa / PA_PER_PSI - 77.51).abs() < 1e-9);
        assert_eq!(Preset::Mars.params().gas, Gas::CO2);
        assert_eq!(
            "calibrated".parse::<Preset>().unwrap(),
            Preset::Calibrated(LcCase::A1)
        );
        assert!("nope".parse::<Preset>().is_err());
    }

    #[test]
    fn set_by_name_with_unit_alias() {
        let mut p = Params::default();
        p.set("c2_kg_s", "1.75").unwrap();
        p.set("p_o_psig", "80").unwrap();
        p.set("gas.gamma", "1.3").unwrap();
        p.set("valve", "paper").unwrap();
        p.set("energy", "first-law").unwrap();
        p.set("y0_mm", "10").unwrap();
        assert_eq!(p.c2_kg_s, 1.75);
        assert!((p.p_o_pa - 80.0 * PA_PER_PSI).abs() < 1e-9);
        assert_eq!(p.gas.gamma, 1.3);
        assert_eq!(p.valve, ValveLaw::Paper);
        assert_eq!(p.energy, EnergyClosure::FirstLaw);
        assert!((p.y0_m - 0.01).abs() < 1e-15);
        assert_eq!(p.set("nope", "1"), Err(ParamError::Unknown("nope".into())));
        assert!(matches!(
            p.set("m_h_kg", "-1"),
            Err(ParamError::Invalid { name: "m_h_kg", .. })
        ));
        assert!(matches!(
            p.set("gas.gamma", "0.9"),
            Err(ParamError::Invalid {
                name: "gas.gamma",
                ..
            })
        ));
    }

    #[test]
    fn toml_round_trip_and_partial_file() {
        let p = Preset::Calibrated(LcCase::C1).params();
        let back = Params::from_toml_str(&p.to_toml_string()).unwrap();
        assert_eq!(back, p);
        let partial = Params::from_toml_str(
            "c2_kg_s = 1.75\nvalve = { table = [[0.0, 0.0], [0.004, 1.0]] }\n",
        )
        .unwrap();
        assert_eq!(partial.c2_kg_s, 1.75);
        assert_eq!(
            partial.valve,
            ValveLaw::Table(vec![[0.0, 0.0], [0.004, 1.0]])
        );
        assert!(Params::from_toml_str("bogus = 1").is_err());
        let mut over = Preset::Calibrated(LcCase::A1).params();
        over.overlay_toml("c2_kg_s = 0.5\n[gas]\ngamma = 1.3\n")
            .unwrap();
        assert_eq!(
            (over.c2_kg_s, over.eta_v, over.gas.gamma, over.gas.r_j_kgk),
            (0.5, 0.75, 1.3, 287.04)
        );
        assert!(over.overlay_toml("nope = 2").is_err());
        assert!(Params::from_toml_str("valve = { table = [[0.0, 0.0], [0.0, 1.0]] }").is_err());
    }
}
