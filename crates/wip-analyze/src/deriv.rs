//! Five-point first derivative, `alg:firstDerivative`.
//!
//! Interior: `(f[i-2] - 8 f[i-1] + 8 f[i+1] - f[i+2]) / (12 h)` (the printed `dfout` is `df`).
//! Ends: the paper's five-point one-sided stencils.
//!
//! **Deviation, named.** As printed, the stencils for the second and the second-to-last sample
//! have their signs wrong: on `f = x` they give -1.5 and +1.5 instead of 1. The correct
//! five-point stencils are `(-3 f1 - 10 f2 + 18 f3 - 6 f4 + f5) / 12h` and its mirror. The
//! default here is [`Boundary::Corrected`], exact for
//! polynomials up to degree 4 like every other row, and [`Boundary::AsPrinted`] reproduces the
//! paper's MATLAB output sample for sample. Only samples 2 and n-1 of a log differ.

use crate::AnalyzeError;

/// Which end stencils to use for samples 2 and n-1.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Boundary {
    /// Correct five-point stencils (exact up to degree 4).
    #[default]
    Corrected,
    /// The stencils exactly as printed in `alg:firstDerivative`.
    AsPrinted,
}

/// Derivative of uniformly sampled `f` with sample spacing `h` into `out` (same length).
/// Needs at least five samples; NaN propagates to the derivatives whose stencil touches it.
pub fn df5_into(
    f: &[f64],
    h: f64,
    boundary: Boundary,
    out: &mut [f64],
) -> Result<(), AnalyzeError> {
    let n = f.len();
    if n < 5 {
        return Err(AnalyzeError::TooShort { needed: 5, got: n });
    }
    if !(h.is_finite() && h > 0.0) {
        return Err(AnalyzeError::BadSpacing { h });
    }
    if out.len() != n {
        return Err(AnalyzeError::LengthMismatch {
            expected: n,
            got: out.len(),
        });
    }
    let k = 1.0 / (12.0 * h);
    for i in 2..n - 2 {
        out[i] = (f[i - 2] - 8.0 * f[i - 1] + 8.0 * f[i + 1] - f[i + 2]) * k;
    }
    out[0] = (-25.0 * f[0] + 48.0 * f[1] - 36.0 * f[2] + 16.0 * f[3] - 3.0 * f[4]) * k;
    out[n - 1] = (25.0 * f[n - 1] - 48.0 * f[n - 2] + 36.0 * f[n - 3] - 16.0 * f[n - 4]
        + 3.0 * f[n - 5])
        * k;
    match boundary {
        Boundary::Corrected => {
            out[1] = (-3.0 * f[0] - 10.0 * f[1] + 18.0 * f[2] - 6.0 * f[3] + f[4]) * k;
            out[n - 2] = (3.0 * f[n - 1] + 10.0 * f[n - 2] - 18.0 * f[n - 3] + 6.0 * f[n - 4]
                - f[n - 5])
                * k;
        }
        Boundary::AsPrinted => {
            out[1] = (-3.0 * f[0] + 10.0 * f[1] - 18.0 * f[2] + 6.0 * f[3] - f[4]) * k;
            out[n - 2] = (3.0 * f[n - 1] - 10.0 * f[n - 2] + 18.0 * f[n - 3] - 6.0 * f[n - 4]
                + f[n - 5])
                * k;
        }
    }
    Ok(())
}

/// [`df5_into`] into a new vector.
pub fn df5(f: &[f64], h: f64, boundary: Boundary) -> Result<Vec<f64>, AnalyzeError> {
    let mut out = vec![0.0; f.len()];
    df5_into(f, h, boundary, &mut out)?;
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every stencil is exact (to rounding) for polynomials up to degree 4.
    #[test]
    fn exact_on_quartics() {
        let h = 0.01;
        let p = |x: f64| 2.0 - 3.0 * x + 0.5 * x * x - 4.0 * x.powi(3) + 1.5 * x.powi(4);
        let dp = |x: f64| -3.0 + x - 12.0 * x * x + 6.0 * x.powi(3);
        for n in [5, 6, 9, 40] {
            let xs: Vec<f64> = (0..n).map(|i| 0.3 + i as f64 * h).collect();
            let f: Vec<f64> = xs.iter().map(|&x| p(x)).collect();
            let d = df5(&f, h, Boundary::Corrected).unwrap();
            for (x, di) in xs.iter().zip(&d) {
                assert!(
                    (di - dp(*x)).abs() < 1e-9,
                    "n {n} x {x}: {di} vs {}",
                    dp(*x)
                );
            }
        }
    }

    /// Hand values on f = [1, 2, 3, 4, 5] (a line of slope 1 per sample, h = 1): the printed
    /// stencils give -1.5 at sample 2 and +1.5 at sample n-1; the corrected ones give 1.
    #[test]
    fn printed_boundary_stencils_by_hand() {
        let f = [1.0, 2.0, 3.0, 4.0, 5.0];
        assert_eq!(df5(&f, 1.0, Boundary::Corrected).unwrap(), vec![1.0; 5]);
        assert_eq!(
            df5(&f, 1.0, Boundary::AsPrinted).unwrap(),
            vec![1.0, -1.5, 1.0, 1.5, 1.0]
        );
    }

    #[test]
    fn edges_and_errors() {
        assert_eq!(
            df5(&[1.0; 4], 1.0, Boundary::Corrected),
            Err(AnalyzeError::TooShort { needed: 5, got: 4 })
        );
        assert_eq!(
            df5(&[], 1.0, Boundary::Corrected),
            Err(AnalyzeError::TooShort { needed: 5, got: 0 })
        );
        assert!(matches!(
            df5(&[1.0; 5], 0.0, Boundary::Corrected),
            Err(AnalyzeError::BadSpacing { .. })
        ));
        assert_eq!(
            df5(&[7.0; 6], 1e-3, Boundary::Corrected).unwrap(),
            vec![0.0; 6],
            "flat signal"
        );
        // NaN reaches only the stencils that touch it: the central stencil weighs its own sample
        // by zero, so sample 10 stays finite while 8, 9, 11, 12 do not.
        let mut f: Vec<f64> = (0..20).map(|i| i as f64).collect();
        f[10] = f64::NAN;
        let d = df5(&f, 1.0, Boundary::Corrected).unwrap();
        for (i, v) in d.iter().enumerate() {
            assert_eq!(v.is_nan(), [8, 9, 11, 12].contains(&i), "sample {i}: {v}");
        }
    }
}
