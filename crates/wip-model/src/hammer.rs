//! Hammer dynamics (paper `eq:HammerFBDImplemented`, `eq:Fsh`, `eq:Vh`; walls `F_BC`).
//!
//! The piecewise wall force and volume clamp are discontinuous at `y = 0` and `y = L_max`. The
//! integrator works on one [`Contact`] regime at a time (discontinuity locking): inside a segment
//! the regime's smooth formula holds even a hair past the boundary, and an event at the boundary
//! ends the segment. The regime at a position is [`Contact::at`], which is the paper's piecewise
//! definition.

/// Which branch of `F_BC` and of the volume clamp applies.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Contact {
    /// `0 < y < L_max`: no wall force, `Vdot_h = A_h ydot`.
    Free,
    /// Pressed into the top wall (`y <= 0`).
    Top,
    /// Pressed into the bit (`y >= L_max`).
    Bit,
}

impl Contact {
    /// The paper's piecewise regime at `y`.
    pub fn at(y: f64, l_max_m: f64) -> Self {
        if y <= 0.0 {
            Contact::Top
        } else if y >= l_max_m {
            Contact::Bit
        } else {
            Contact::Free
        }
    }
}

/// Constant force term `eq:Fsh`: `F_sh = -k [L_s - (L_ch - L_h)] - c_1 + M_h g`
/// (spring preload at `y = 0`, constant friction, gravity).
pub fn constant_force(
    k_n_m: f64,
    l_s_m: f64,
    l_max_m: f64,
    c1_n: f64,
    m_h_kg: f64,
    g_m_s2: f64,
) -> f64 {
    -k_n_m * (l_s_m - l_max_m) - c1_n + m_h_kg * g_m_s2
}

/// Stiff, dissipative wall at both ends of the stroke (`F_BC`):
/// `-k_w y - c_w ydot` for `y <= 0`, `-k_w (y - L_max) - c_w ydot` for `y >= L_max`, else 0,
/// evaluated in the given regime.
pub fn wall_force(contact: Contact, y: f64, ydot: f64, l_max_m: f64, k_w: f64, c_w: f64) -> f64 {
    match contact {
        Contact::Top => -k_w * y - c_w * ydot,
        Contact::Bit => -k_w * (y - l_max_m) - c_w * ydot,
        Contact::Free => 0.0,
    }
}

/// Net hammer force `M_h yddot` of `eq:HammerFBDImplemented`:
/// `(p_h - p_e) A_h + F_sh - c_2 ydot - k y + F_BC`.
#[allow(clippy::too_many_arguments)]
pub fn net_force(
    p_h: f64,
    p_e: f64,
    a_h_m2: f64,
    f_sh: f64,
    c2: f64,
    k: f64,
    y: f64,
    ydot: f64,
    f_bc: f64,
) -> f64 {
    (p_h - p_e) * a_h_m2 + f_sh - c2 * ydot - k * y + f_bc
}

/// Chamber volumes and rates (`docs/model.md` convention C4): `V_h = V_0h + A_h y`,
/// `V_e = V_0e + A_h (L_max - y)` with `y` clamped to `[0, L_max]` at a wall, and
/// `Vdot_h = A_h ydot` in free flight, 0 while the hammer is pressed into a wall.
/// Returns `(V_h, Vdot_h, V_e, Vdot_e)`.
pub fn volumes(
    contact: Contact,
    y: f64,
    ydot: f64,
    l_max_m: f64,
    a_h_m2: f64,
    v_0h: f64,
    v_0e: f64,
) -> (f64, f64, f64, f64) {
    let (yv, v_h_dot) = match contact {
        // A hair past a wall inside a free segment: keep the smooth formula, bounded so that no
        // volume can reach zero.
        Contact::Free => (y.clamp(-0.5 * l_max_m, 1.5 * l_max_m), a_h_m2 * ydot),
        Contact::Top => (0.0, 0.0),
        Contact::Bit => (l_max_m, 0.0),
    };
    let v_h = (v_0h + a_h_m2 * yv).max(0.01 * v_0h);
    let v_e = (v_0e + a_h_m2 * (l_max_m - yv)).max(0.01 * v_0e);
    (v_h, v_h_dot, v_e, -v_h_dot)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn constant_force_by_hand() {
        // -96 * (0.127 - 0.0788) - 0 + 0.143 * 9.81 = -4.6272 + 1.40283 = -3.22437 N
        assert!((constant_force(96.0, 0.127, 0.0788, 0.0, 0.143, 9.81) + 3.224_37).abs() < 1e-9);
    }

    #[test]
    fn wall_force_by_hand() {
        let w = |y: f64, v: f64| wall_force(Contact::at(y, 0.0788), y, v, 0.0788, 1e6, 1000.0);
        assert_eq!(w(0.04, 5.0), 0.0);
        // 0.1 mm into the bit at 10 m/s: -1e6 * 1e-4 - 1000 * 10 = -10100 N
        assert!((w(0.0789, 10.0) + 10_100.0).abs() < 1e-6);
        // 0.01 mm above the top wall moving up at 1 m/s: -1e6 * -1e-5 - 1000 * -1 = 1010 N
        assert!((w(-1e-5, -1.0) - 1010.0).abs() < 1e-9);
        assert_eq!(Contact::at(0.0, 0.0788), Contact::Top);
        assert_eq!(Contact::at(0.0788, 0.0788), Contact::Bit);
        assert_eq!(Contact::at(0.03, 0.0788), Contact::Free);
    }

    #[test]
    fn volumes_clamp_and_freeze() {
        let a = 6.357e-4;
        let v =
            |y: f64, yd: f64| volumes(Contact::at(y, 0.0788), y, yd, 0.0788, a, 1.131e-5, 3.967e-7);
        let (vh, vhd, ve, ved) = v(0.04, 10.0);
        assert!((vh - (1.131e-5 + a * 0.04)).abs() < 1e-18 && (vhd - a * 10.0).abs() < 1e-15);
        assert!((ve - (3.967e-7 + a * 0.0388)).abs() < 1e-18 && (ved + a * 10.0).abs() < 1e-15);
        let (vh, vhd, ve, ved) = v(0.0790, 3.0);
        assert!((vh - (1.131e-5 + a * 0.0788)).abs() < 1e-18);
        assert_eq!((vhd, ve, ved), (0.0, 3.967e-7, 0.0));
    }
}
