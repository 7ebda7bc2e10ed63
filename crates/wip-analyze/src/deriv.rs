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
    let k = check(f.len(), h)?;
    let n = f.len();
    if out.len() != n {
        return Err(AnalyzeError::LengthMismatch {
            expected: n,
            got: out.len(),
        });
    }
    for (o, w) in out[2..n - 2].iter_mut().zip(f.windows(5)) {
        *o = interior(w, k);
    }
    let (first, last) = ends(f, k, boundary);
    out[..2].copy_from_slice(&first);
    out[n - 2..].copy_from_slice(&last);
    Ok(())
}

/// [`df5_into`] into a new vector (built in order, never zeroed first).
pub fn df5(f: &[f64], h: f64, boundary: Boundary) -> Result<Vec<f64>, AnalyzeError> {
    let k = check(f.len(), h)?;
    let (first, last) = ends(f, k, boundary);
    let mut out = Vec::with_capacity(f.len());
    out.extend_from_slice(&first);
    out.extend(f.windows(5).map(|w| interior(w, k)));
    out.extend_from_slice(&last);
    Ok(out)
}

/// `1 / 12h` for `n` samples at spacing `h`, or why there is no derivative.
fn check(n: usize, h: f64) -> Result<f64, AnalyzeError> {
    if n < 5 {
        return Err(AnalyzeError::TooShort { needed: 5, got: n });
    }
    if !(h.is_finite() && h > 0.0) {
        return Err(AnalyzeError::BadSpacing { h });
    }
    Ok(1.0 / (12.0 * h))
}

/// The interior stencil on the five samples around one.
#[inline]
fn interior(w: &[f64], k: f64) -> f64 {
    (w[0] - 8.0 * w[1] + 8.0 * w[3] - w[4]) * k
}

/// The derivatives at samples 0, 1 and n-2, n-1.
fn ends(f: &[f64], k: f64, boundary: Boundary) -> ([f64; 2], [f64; 2]) {
    let n = f.len();
    let d0 = (-25.0 * f[0] + 48.0 * f[1] - 36.0 * f[2] + 16.0 * f[3] - 3.0 * f[4]) * k;
    let d_last = (25.0 * f[n - 1] - 48.0 * f[n - 2] + 36.0 * f[n - 3] - 16.0 * f[n - 4]
        + 3.0 * f[n - 5])
        * k;
    let (d1, d_before) = match boundary {
        Boundary::Corrected => (
            (-3.0 * f[0] - 10.0 * f[1] + 18.0 * f[2] - 6.0 * f[3] + f[4]) * k,
            (3.0 * f[n - 1] + 10.0 * f[n - 2] - 18.0 * f[n - 3] + 6.0 * f[n - 4] - f[n - 5]) * k,
        ),
        Boundary::AsPrinted => (
            (-3.0 * f[0] + 10.0 * f[1] - 18.0 * f[2] + 6.0 * f[3] - f[4]) * k,
            (3.0 * f[n - 1] - 10.0 * f[n - 2] + 18.0 * f[n - 3] - 6.0 * f[n - 4] + f[n - 5]) * k,
        ),
    };
    ([d0, d1], [d_before, d_last])
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `df5` and `df5_into` give, bit for bit, the stencils written out sample by sample, on
    /// random signals with NaNs, both boundaries, lengths 5 to 60.
    #[test]
    fn both_forms_are_the_stencils_sample_by_sample() {
        let mut rng = wip_model::rng::Rng::new(3);
        for n in 5..60 {
            let f: Vec<f64> = (0..n)
                .map(|_| {
                    let u = rng.uniform();
                    if u < 0.03 {
                        f64::NAN
                    } else {
                        1e3 * (u - 0.5)
                    }
                })
                .collect();
            let h = 1e-3 * (1.0 + rng.uniform());
            for b in [Boundary::Corrected, Boundary::AsPrinted] {
                let k = 1.0 / (12.0 * h);
                let s = if b == Boundary::Corrected { 1.0 } else { -1.0 };
                let mut want = vec![0.0; n];
                for i in 2..n - 2 {
                    want[i] = (f[i - 2] - 8.0 * f[i - 1] + 8.0 * f[i + 1] - f[i + 2]) * k;
                }
                want[0] = (-25.0 * f[0] + 48.0 * f[1] - 36.0 * f[2] + 16.0 * f[3] - 3.0 * f[4]) * k;
                want[n - 1] = (25.0 * f[n - 1] - 48.0 * f[n - 2] + 36.0 * f[n - 3]
                    - 16.0 * f[n - 4]
                    + 3.0 * f[n - 5])
                    * k;
                want[1] = if s > 0.0 {
                    (-3.0 * f[0] - 10.0 * f[1] + 18.0 * f[2] - 6.0 * f[3] + f[4]) * k
                } else {
                    (-3.0 * f[0] + 10.0 * f[1] - 18.0 * f[2] + 6.0 * f[3] - f[4]) * k
                };
                want[n - 2] = if s > 0.0 {
                    (3.0 * f[n - 1] + 10.0 * f[n - 2] - 18.0 * f[n - 3] + 6.0 * f[n - 4] - f[n - 5])
                        * k
                } else {
                    (3.0 * f[n - 1] - 10.0 * f[n - 2] + 18.0 * f[n - 3] - 6.0 * f[n - 4] + f[n - 5])
                        * k
                };
                let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
                let got = df5(&f, h, b).unwrap();
                let mut into = vec![7.0; n];
                df5_into(&f, h, b, &mut into).unwrap();
                assert_eq!(bits(&got), bits(&want), "n {n} {b:?}");
                assert_eq!(bits(&into), bits(&want), "n {n} {b:?}");
            }
        }
    }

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
