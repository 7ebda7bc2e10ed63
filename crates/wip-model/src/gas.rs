//! Working-gas properties (`docs/model.md` convention C8, `tab:parametersTable`).

use serde::{Deserialize, Serialize};

/// An ideal gas: ratio of specific heats, specific gas constant, dynamic viscosity.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Gas {
    /// Ratio of specific heats `gamma` [-].
    pub gamma: f64,
    /// Specific gas constant `R` [J/(kg K)].
    pub r_j_kgk: f64,
    /// Dynamic viscosity `mu` [Pa s] (gap leakage, `eq:leakage`).
    pub mu_pa_s: f64,
}

impl Gas {
    /// Air: gamma 1.4, R 287.04 J/(kg K) (`tab:parametersTable`), mu 1.846e-5 Pa s at 300 K.
    pub const AIR: Gas = Gas {
        gamma: 1.4,
        r_j_kgk: 287.04,
        mu_pa_s: 1.846e-5,
    };
    /// CO2: gamma 1.289, R 188.92 J/(kg K), mu 1.50e-5 Pa s at 300 K (`sec: Representative Mars drilling case`).
    pub const CO2: Gas = Gas {
        gamma: 1.289,
        r_j_kgk: 188.92,
        mu_pa_s: 1.50e-5,
    };

    /// Specific heat at constant volume `C_v = R / (gamma - 1)` [J/(kg K)].
    pub fn cv(&self) -> f64 {
        self.r_j_kgk / (self.gamma - 1.0)
    }

    /// Specific heat at constant pressure `c_p = gamma R / (gamma - 1)` [J/(kg K)].
    pub fn cp(&self) -> f64 {
        self.gamma * self.cv()
    }

    /// Critical pressure ratio `(2/(gamma+1))^(gamma/(gamma-1))` (`eq:chokedcondition`).
    pub fn critical_pressure_ratio(&self) -> f64 {
        (2.0 / (self.gamma + 1.0)).powf(self.gamma / (self.gamma - 1.0))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn air_constants_by_hand() {
        // C_v = 287.04 / 0.4 = 717.6; c_p = 1004.64; r* = (2/2.4)^3.5 = 0.528282
        assert!((Gas::AIR.cv() - 717.6).abs() < 1e-9);
        assert!((Gas::AIR.cp() - 1004.64).abs() < 1e-9);
        assert!((Gas::AIR.critical_pressure_ratio() - 0.528_281_8).abs() < 1e-6);
    }
}
