//! Dense eigen-solver for real non-symmetric matrices: eigenvalues and right eigenvectors.
//!
//! nalgebra 0.35 has a real Schur decomposition (`Schur`, Hessenberg reduction + Francis
//! double-shift QR) but no eigenvectors of non-symmetric matrices (its `Eigen` module is
//! disabled). This module takes `A = Q T Qᵀ` from nalgebra and computes each wanted
//! eigenvector of the quasi-triangular `T` by back-substitution over its 1×1 and 2×2 diagonal
//! blocks, in complex arithmetic, as LAPACK `dtrevc` does (the partial vector is rescaled
//! against overflow), except that a singular block (a repeated eigenvalue) is solved in the
//! minimum-norm sense so that semi-simple repeated eigenvalues get independent eigenvectors;
//! the eigenvector of `A` is `Q v`.

use nalgebra::{Complex, DMatrix, DVector, Schur};

/// Eigen-solver failure.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum EigenError {
    /// The QR iteration did not converge within the iteration budget.
    #[error("Schur (QR) iteration did not converge for a {size}×{size} matrix")]
    NotConverged {
        /// Matrix size.
        size: usize,
    },
    /// The matrix holds a NaN or infinity.
    #[error("matrix holds a non-finite entry")]
    NonFinite,
}

/// One eigenpair `A v = λ v`, `‖v‖₂ = 1`.
#[derive(Debug, Clone)]
pub struct EigenPair {
    /// Eigenvalue `λ`.
    pub value: Complex<f64>,
    /// Right eigenvector, unit 2-norm.
    pub vector: DVector<Complex<f64>>,
}

/// Eigenvalues of the diagonal blocks of a real quasi-triangular `T`, with each value's
/// block `(start, size)`.
fn block_eigenvalues(t: &DMatrix<f64>) -> Vec<(Complex<f64>, usize, usize)> {
    let n = t.nrows();
    let mut out = Vec::with_capacity(n);
    let mut i = 0;
    while i < n {
        if i + 1 < n && t[(i + 1, i)] != 0.0 {
            let (a, b, c, d) = (t[(i, i)], t[(i, i + 1)], t[(i + 1, i)], t[(i + 1, i + 1)]);
            let p = 0.5 * (a - d);
            let disc = p * p + b * c;
            let mean = 0.5 * (a + d);
            if disc < 0.0 {
                let w = (-disc).sqrt();
                out.push((Complex::new(mean, w), i, 2));
                out.push((Complex::new(mean, -w), i, 2));
            } else {
                let w = disc.sqrt();
                out.push((Complex::new(mean + w, 0.0), i, 2));
                out.push((Complex::new(mean - w, 0.0), i, 2));
            }
            i += 2;
        } else {
            out.push((Complex::new(t[(i, i)], 0.0), i, 1));
            i += 1;
        }
    }
    out
}

/// Relative size (to `‖T‖`) below which `B − λI` of a diagonal block counts as singular, i.e.
/// the block holds (numerically) the same eigenvalue `λ` again.
const SINGULAR_TOL: f64 = 1e-10;

/// Solves `(B − λI) x = r` for a 1×1 or 2×2 real block `B` at rows `s..s+size` of `t`.
///
/// If `B − λI` is (numerically) singular, `λ` is a repeated eigenvalue and the minimum-norm
/// solution `x = (B − λI)⁺ r` is taken: for a semi-simple eigenvalue (the usual case in
/// rotordynamics, e.g. the degenerate x/y pairs of an axisymmetric rotor at rest) `r` lies in
/// the range and this yields an eigenvector independent of the first one, instead of the
/// near-parallel vector that LAPACK-style pivot perturbation gives. For a defective eigenvalue
/// it is the least-squares choice.
fn solve_block(
    t: &DMatrix<f64>,
    s: usize,
    size: usize,
    lambda: Complex<f64>,
    r: [Complex<f64>; 2],
    tnorm: f64,
) -> [Complex<f64>; 2] {
    let zero = Complex::new(0.0, 0.0);
    let tol = SINGULAR_TOL * tnorm;
    if size == 1 {
        let d = Complex::new(t[(s, s)], 0.0) - lambda;
        if d.norm() <= tol {
            [zero, zero]
        } else {
            [r[0] / d, zero]
        }
    } else {
        let a = Complex::new(t[(s, s)], 0.0) - lambda;
        let b = Complex::new(t[(s, s + 1)], 0.0);
        let c = Complex::new(t[(s + 1, s)], 0.0);
        let d = Complex::new(t[(s + 1, s + 1)], 0.0) - lambda;
        let det = a * d - b * c;
        let fro2 = a.norm_sqr() + b.norm_sqr() + c.norm_sqr() + d.norm_sqr();
        if det.norm() <= tol * fro2.sqrt() {
            // Rank ≤ 1: pseudo-inverse A⁺ = Aᴴ / ‖A‖_F².
            if fro2 == 0.0 {
                return [zero, zero];
            }
            [
                (a.conj() * r[0] + c.conj() * r[1]) / fro2,
                (b.conj() * r[0] + d.conj() * r[1]) / fro2,
            ]
        } else {
            [(d * r[0] - b * r[1]) / det, (a * r[1] - c * r[0]) / det]
        }
    }
}

/// Eigenpairs of the real square matrix `a` whose eigenvalue satisfies `want`, in Schur
/// order (unsorted). `max_iter_per_dim` bounds the QR sweeps (total budget
/// `max_iter_per_dim · n`).
pub fn real_eigenpairs(
    a: DMatrix<f64>,
    want: impl Fn(Complex<f64>) -> bool,
    max_iter_per_dim: usize,
) -> Result<Vec<EigenPair>, EigenError> {
    real_eigenpairs_lowest(a, want, None, max_iter_per_dim)
}

/// As [`real_eigenpairs`], but computes eigenvectors only for the `max_count` wanted
/// eigenvalues of smallest `|Im λ|` (all if `None`); returned sorted by `|Im λ|`.
pub fn real_eigenpairs_lowest(
    a: DMatrix<f64>,
    want: impl Fn(Complex<f64>) -> bool,
    max_count: Option<usize>,
    max_iter_per_dim: usize,
) -> Result<Vec<EigenPair>, EigenError> {
    let n = a.nrows();
    if n == 0 {
        return Ok(Vec::new());
    }
    if a.iter().any(|v| !v.is_finite()) {
        return Err(EigenError::NonFinite);
    }
    let schur = Schur::try_new(a, f64::EPSILON, max_iter_per_dim.max(1) * n)
        .ok_or(EigenError::NotConverged { size: n })?;
    let (q, t) = schur.unpack();
    let tnorm = t.amax().max(f64::MIN_POSITIVE);
    let blocks = block_eigenvalues(&t);
    // Block starts in order, for the upward sweep.
    let mut starts: Vec<(usize, usize)> = Vec::new();
    for &(_, s, size) in &blocks {
        if starts.last().is_none_or(|&(ls, _)| ls != s) {
            starts.push((s, size));
        }
    }
    let mut chosen: Vec<(Complex<f64>, usize, usize)> =
        blocks.iter().copied().filter(|b| want(b.0)).collect();
    if let Some(k) = max_count {
        chosen.sort_by(|x, y| x.0.im.abs().total_cmp(&y.0.im.abs()));
        chosen.truncate(k);
    }
    let zero = Complex::new(0.0, 0.0);
    let mut out = Vec::new();
    for &(lambda, s, size) in &chosen {
        let mut v = DVector::from_element(n, zero);
        if size == 1 {
            v[s] = Complex::new(1.0, 0.0);
        } else {
            let (a0, b0, c0, d0) = (t[(s, s)], t[(s, s + 1)], t[(s + 1, s)], t[(s + 1, s + 1)]);
            let v1 = [Complex::new(b0, 0.0), lambda - a0];
            let v2 = [lambda - d0, Complex::new(c0, 0.0)];
            let n1 = v1[0].norm_sqr() + v1[1].norm_sqr();
            let n2 = v2[0].norm_sqr() + v2[1].norm_sqr();
            let pick = if n1 >= n2 { v1 } else { v2 };
            v[s] = pick[0];
            v[s + 1] = pick[1];
        }
        let end = s + size; // v is zero from `end` on
        let bidx = starts.iter().position(|&(bs, _)| bs == s).unwrap_or(0);
        for &(js, jsize) in starts[..bidx].iter().rev() {
            let mut r = [zero, zero];
            for (k, rk) in r.iter_mut().enumerate().take(jsize) {
                let row = js + k;
                let mut acc = zero;
                for l in (js + jsize)..end {
                    acc += v[l] * t[(row, l)];
                }
                *rk = -acc;
            }
            let x = solve_block(&t, js, jsize, lambda, r, tnorm);
            v[js] = x[0];
            if jsize == 2 {
                v[js + 1] = x[1];
            }
            let big = v.iter().fold(0.0_f64, |m, c| m.max(c.norm()));
            if big > 1e100 {
                v /= Complex::new(big, 0.0);
            }
        }
        // x = Q v (only the first `end` columns of Q contribute).
        let mut x = DVector::from_element(n, zero);
        for l in 0..end {
            let vl = v[l];
            if vl == zero {
                continue;
            }
            for i in 0..n {
                x[i] += vl * q[(i, l)];
            }
        }
        let norm = x.iter().map(|c| c.norm_sqr()).sum::<f64>().sqrt();
        if norm > 0.0 {
            x /= Complex::new(norm, 0.0);
        }
        out.push(EigenPair {
            value: lambda,
            vector: x,
        });
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn residual(a: &DMatrix<f64>, p: &EigenPair) -> f64 {
        let ac = a.map(|v| Complex::new(v, 0.0));
        let r = &ac * &p.vector - &p.vector * p.value;
        r.iter().map(|c| c.norm_sqr()).sum::<f64>().sqrt()
    }

    /// Residual check ‖A v − λ v‖ ≤ 1e-10 ‖A‖ on a deterministic pseudo-random
    /// non-symmetric matrix (complex pairs and real eigenvalues both occur).
    #[test]
    fn eigenpairs_of_random_nonsymmetric_matrix_have_small_residual() {
        let n = 40;
        let mut seed = 12345_u64;
        let a = DMatrix::from_fn(n, n, |_, _| {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((seed >> 11) as f64 / (1u64 << 53) as f64) - 0.5
        });
        let pairs = real_eigenpairs(a.clone(), |_| true, 60).expect("converges");
        assert_eq!(pairs.len(), n);
        let anorm = a.amax() * n as f64;
        for p in &pairs {
            assert!(residual(&a, p) < 1e-10 * anorm, "λ = {}", p.value);
        }
        assert!(pairs.iter().any(|p| p.value.im.abs() > 1e-3));
    }

    /// Two identical oscillators mixed by an orthogonal similarity: the repeated (semi-simple)
    /// complex eigenvalue gets two independent eigenvectors (the minimum-norm back-substitution).
    #[test]
    fn repeated_semisimple_eigenvalue_gets_independent_eigenvectors() {
        let (w, z) = (50.0_f64, 0.02_f64);
        let mut a = DMatrix::zeros(4, 4);
        for o in [0, 2] {
            a[(o, o + 1)] = 1.0;
            a[(o + 1, o)] = -w * w;
            a[(o + 1, o + 1)] = -2.0 * z * w;
        }
        let (c, s) = (0.6_f64, 0.8_f64);
        let mut r = DMatrix::identity(4, 4);
        for (i, j) in [(0, 2), (1, 3)] {
            r[(i, i)] = c;
            r[(j, j)] = c;
            r[(i, j)] = -s;
            r[(j, i)] = s;
        }
        let a = &r * a * r.transpose();
        let pairs = real_eigenpairs(a.clone(), |l| l.im > 0.0, 60).expect("converges");
        assert_eq!(pairs.len(), 2);
        for p in &pairs {
            assert!(residual(&a, p) < 1e-9 * w * w);
        }
        let overlap = pairs[0].vector.dotc(&pairs[1].vector).norm();
        assert!(
            overlap < 0.9,
            "eigenvectors nearly parallel: |<v1, v2>| = {overlap}"
        );
    }

    /// Companion-like oscillator `[[0, 1], [−ω², −2ζω]]`: λ = −ζω ± iω√(1−ζ²).
    #[test]
    fn damped_oscillator_eigenvalue() {
        let (w, z) = (100.0_f64, 0.05_f64);
        let a = DMatrix::from_row_slice(
            3,
            3,
            &[0.0, 1.0, 0.0, -w * w, -2.0 * z * w, 0.0, 0.0, 0.0, -1.0],
        );
        let pairs = real_eigenpairs(a.clone(), |l| l.im > 0.0, 60).expect("converges");
        assert_eq!(pairs.len(), 1);
        let l = pairs[0].value;
        assert!((l.re + z * w).abs() < 1e-10 * w);
        assert!((l.im - w * (1.0 - z * z).sqrt()).abs() < 1e-10 * w);
        assert!(residual(&a, &pairs[0]) < 1e-10 * w);
    }
}
