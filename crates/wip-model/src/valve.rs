//! Flapper-valve flow area `A_v1(t)` (`docs/model.md` convention C10, `eq:Av1TimingEq`, `eq:Av1topen`).

use crate::params::ValveLaw;

/// Open-area fraction of the full bore `pi D_v1^2 / 4` at time `tau` after opening.
///
/// * `Step`: 1 on `[0, t_close)`, else 0.
/// * `Paper` (`eq:Av1TimingEq`): `(tau/t_open)^2` on `[0, t_open)`, then
///   `(tau - t_close)/(t_open - t_close)` on `[t_open, t_close)`, else 0, with
///   `t_open = t_open_frac * t_close`.
/// * `Table`: linear interpolation of `(tau, fraction)`, held at the end values, 0 from `t_close`.
pub fn area_fraction(law: &ValveLaw, tau_s: f64, t_close_s: f64, t_open_frac: f64) -> f64 {
    if !(0.0..t_close_s).contains(&tau_s) {
        return 0.0;
    }
    match law {
        ValveLaw::Step => 1.0,
        ValveLaw::Paper => {
            let t_open = t_open_frac * t_close_s;
            if tau_s < t_open {
                (tau_s / t_open).powi(2)
            } else {
                (tau_s - t_close_s) / (t_open - t_close_s)
            }
        }
        ValveLaw::Table(rows) => interp_held(rows, tau_s),
    }
}

fn interp_held(rows: &[[f64; 2]], x: f64) -> f64 {
    let (Some(first), Some(last)) = (rows.first(), rows.last()) else {
        return 0.0;
    };
    if x <= first[0] {
        return first[1];
    }
    if x >= last[0] {
        return last[1];
    }
    let i = rows.partition_point(|r| r[0] <= x);
    let (a, b) = (rows[i - 1], rows[i]);
    a[1] + (b[1] - a[1]) * (x - a[0]) / (b[0] - a[0])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn step_law() {
        assert_eq!(area_fraction(&ValveLaw::Step, -1e-9, 0.02, 0.75), 0.0);
        assert_eq!(area_fraction(&ValveLaw::Step, 0.0, 0.02, 0.75), 1.0);
        assert_eq!(area_fraction(&ValveLaw::Step, 0.0199, 0.02, 0.75), 1.0);
        assert_eq!(area_fraction(&ValveLaw::Step, 0.02, 0.02, 0.75), 0.0);
    }

    #[test]
    fn paper_law_by_hand() {
        // t_close 0.02 -> t_open 0.015. tau = 0.0075: (0.5)^2 = 0.25; tau = 0.015: 1;
        // tau = 0.0175: (0.0175-0.02)/(0.015-0.02) = 0.5.
        let f = |t| area_fraction(&ValveLaw::Paper, t, 0.02, 0.75);
        assert!((f(0.0075) - 0.25).abs() < 1e-12);
        assert!((f(0.015) - 1.0).abs() < 1e-12);
        assert!((f(0.0175) - 0.5).abs() < 1e-12);
        assert_eq!(f(0.02), 0.0);
    }

    #[test]
    fn table_law() {
        let law = ValveLaw::Table(vec![[0.0, 0.0], [0.004, 1.0], [0.01, 0.5]]);
        let f = |t| area_fraction(&law, t, 0.02, 0.75);
        assert!((f(0.002) - 0.5).abs() < 1e-12);
        assert!((f(0.007) - 0.75).abs() < 1e-12);
        assert_eq!(f(0.015), 0.5, "held after the last row");
        assert_eq!(f(0.02), 0.0, "closed at t_close");
    }
}
