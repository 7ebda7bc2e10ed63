//! Run totals, mechanical specific energy and predicted penetration (paper `eq:MSE`,
//! `sec:RockExperiments`, `sec: Representative Mars drilling case`).
//!
//! `MSE = E_total / (pi/4 OD^2 H_d)`, the energy delivered per volume of rock removed, in MJ/m^3.
//! The penetration per impact of a strike of energy `E` in a rock of specific energy `MSE` with a
//! bit of face area `A` is `E / (MSE A)`, and the rate of penetration at `f` strikes per second is
//! `f E / (MSE A)`.

use crate::AnalyzeError;

/// Meters per inch.
pub const M_PER_IN: f64 = 0.0254;

/// Bit face area `pi/4 OD^2` in m^2.
pub fn bit_area_m2(bit_od_m: f64) -> f64 {
    std::f64::consts::PI / 4.0 * bit_od_m * bit_od_m
}

fn positive(name: &'static str, v: f64) -> Result<f64, AnalyzeError> {
    if v.is_finite() && v > 0.0 {
        Ok(v)
    } else {
        Err(AnalyzeError::NotPositive { name, value: v })
    }
}

/// `eq:MSE` in MJ/m^3 from a total energy (J), drilled depth `H_d` (m) and bit OD (m).
pub fn mse_mj_m3(energy_j: f64, depth_m: f64, bit_od_m: f64) -> Result<f64, AnalyzeError> {
    let e = if energy_j.is_finite() && energy_j >= 0.0 {
        energy_j
    } else {
        return Err(AnalyzeError::NotPositive {
            name: "energy_j",
            value: energy_j,
        });
    };
    let v = bit_area_m2(positive("bit_od_m", bit_od_m)?) * positive("depth_m", depth_m)?;
    Ok(e / v / 1e6)
}

/// Penetration per impact (m) of a strike of `energy_j` into rock of `mse_mj_m3` with a bit of
/// OD `bit_od_m`.
pub fn penetration_per_impact_m(
    energy_j: f64,
    mse_mj_m3: f64,
    bit_od_m: f64,
) -> Result<f64, AnalyzeError> {
    let mse = positive("mse_mj_m3", mse_mj_m3)? * 1e6;
    Ok(positive("energy_j", energy_j)? / (mse * bit_area_m2(positive("bit_od_m", bit_od_m)?)))
}

/// Rate of penetration (m/h) at `strike_rate_hz` strikes per second.
pub fn rop_m_per_h(
    energy_j: f64,
    mse_mj_m3: f64,
    bit_od_m: f64,
    strike_rate_hz: f64,
) -> Result<f64, AnalyzeError> {
    Ok(penetration_per_impact_m(energy_j, mse_mj_m3, bit_od_m)?
        * positive("strike_rate_hz", strike_rate_hz)?
        * 3600.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `tab:rockExperiment_results_mean` arithmetic: the sums, depths and measured bit ODs
    /// (`tab:drillbits`: BBH35 1.41 in for 2a/3a, BBH41 1.68 in for 2b/3b) give the published MSE
    /// values. The paper gives 94.7 / 74.1 / 222.6 / 114.8 (L_int bound) and 125.3 / 84.1 / 357.9
    /// / 146.2 (L_max bound) to ±0.1.
    #[test]
    fn paper_mse_table() {
        let runs = [
            ("2a", 5560.0, 7360.0, 0.0583, 1.41, 94.7, 125.3),
            ("2b", 2460.0, 2790.0, 0.0232, 1.68, 74.1, 84.1),
            ("3a", 8520.0, 13700.0, 0.0380, 1.41, 222.6, 357.9),
            ("3b", 6290.0, 8010.0, 0.0383, 1.68, 114.8, 146.2),
        ];
        for (id, e_lint, e_lmax, h_d, od_in, want_lint, want_lmax) in runs {
            let od = od_in * M_PER_IN;
            let a = mse_mj_m3(e_lint, h_d, od).unwrap();
            let b = mse_mj_m3(e_lmax, h_d, od).unwrap();
            assert!((a - want_lint).abs() <= 0.1, "{id} L_int: {a}");
            assert!((b - want_lmax).abs() <= 0.1, "{id} L_max: {b}");
        }
    }

    /// Mars section: 26.2 / 23.5 / 21.1 J with the nominal 1-5/8 in bit give 0.23 / 0.21 /
    /// 0.19 mm per impact in sandstone (84.2 MJ/m^3) and 0.13 / 0.12 / 0.11 mm in basalt
    /// (146 MJ/m^3), to the paper's two decimals; at 0.5 Hz, 19 to 42 cm per hour.
    #[test]
    fn paper_mars_penetration() {
        let od = 1.625 * M_PER_IN;
        for (e, sand, basalt) in [(26.2, 0.23, 0.13), (23.5, 0.21, 0.12), (21.1, 0.19, 0.11)] {
            let s = penetration_per_impact_m(e, 84.2, od).unwrap() * 1e3;
            let b = penetration_per_impact_m(e, 146.0, od).unwrap() * 1e3;
            assert!((s - sand).abs() < 0.005, "{e} J sandstone {s} mm");
            assert!((b - basalt).abs() < 0.005, "{e} J basalt {b} mm");
        }
        let fastest = rop_m_per_h(26.2, 84.2, od, 0.5).unwrap() * 100.0;
        let slowest = rop_m_per_h(21.1, 146.0, od, 0.5).unwrap() * 100.0;
        assert!(
            (fastest - 42.0).abs() < 0.5 && (slowest - 19.0).abs() < 0.5,
            "{slowest}..{fastest} cm/h"
        );
    }

    #[test]
    fn bad_inputs_are_errors() {
        assert_eq!(
            mse_mj_m3(1.0, 0.0, 0.03),
            Err(AnalyzeError::NotPositive {
                name: "depth_m",
                value: 0.0
            })
        );
        assert!(mse_mj_m3(f64::NAN, 0.01, 0.03).is_err());
        assert!(penetration_per_impact_m(1.0, -5.0, 0.03).is_err());
        assert_eq!(mse_mj_m3(0.0, 0.01, 0.03).unwrap(), 0.0);
        // By hand: 13700 J into 38 mm of a 1.41 in hole = 13700 / (pi/4 * 0.035814^2 * 0.038) = 357.9 MJ/m^3.
        assert!((mse_mj_m3(13_700.0, 0.038, 1.41 * M_PER_IN).unwrap() - 357.88).abs() < 0.01);
    }
}
