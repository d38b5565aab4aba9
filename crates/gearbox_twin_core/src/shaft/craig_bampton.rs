//! Craig–Bampton component mode synthesis of a shaft line (Craig & Bampton 1968, *AIAA J.*
//! 6(7):1313; Friswell et al. 2010, §6.5).
//!
//! The DOFs split into boundary `b` (kept: the gear node, the bearing-node DOFs that carry a
//! bearing) and interior `i`. The reduction basis is
//!
//! ```text
//!     [x_b]   [ I    0 ] [x_b]
//!     [x_i] = [ Ψ    Φ ] [ η ],   Ψ = −K_ii⁻¹ K_ib,   K_ii Φ = M_ii Φ Ω²  (Φᵀ M_ii Φ = I)
//! ```
//!
//! with `Ψ` the static constraint modes and `Φ` the fixed-interface modes below a cutoff
//! frequency. Every matrix of `M q̈ + (C + Ω G) q̇ + K q = f` is projected, `X_r = Tᵀ X T`,
//! so the gyroscopic matrix stays skew-symmetric and the reduced model reproduces the static
//! response at the boundary exactly (the constraint modes span it) and the modes below the
//! cutoff to an error that falls as fixed-interface modes are added.

use nalgebra::{DMatrix, SymmetricEigen};
use std::f64::consts::PI;

use super::ShaftError;
use super::assembly::ShaftMatrices;

/// How many fixed-interface modes to keep.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ModeSelection {
    /// All fixed-interface modes with natural frequency below this [Hz].
    BelowHz(f64),
    /// The lowest `n` fixed-interface modes.
    Count(usize),
}

/// A Craig–Bampton reduced shaft line.
#[derive(Debug, Clone, PartialEq)]
pub struct CraigBampton {
    /// Full-model DOF index of each boundary coordinate, in reduced order (the first
    /// `boundary.len()` reduced coordinates).
    pub boundary: Vec<usize>,
    /// Natural frequency of each kept fixed-interface mode [Hz] (the last reduced
    /// coordinates, ascending).
    pub modal_frequencies_hz: Vec<f64>,
    /// Physical DOFs from reduced coordinates: `x = T x_r` (`n_full × n_reduced`).
    pub transform: DMatrix<f64>,
    /// Reduced matrices `Tᵀ X T`.
    pub matrices: ShaftMatrices,
}

impl CraigBampton {
    /// Reduces `full` keeping the DOFs `boundary` (unique, in range) and the
    /// fixed-interface modes chosen by `modes`. The stiffness of the interior partition must
    /// be non-singular (the boundary must hold the line: true when it has one full node),
    /// and its mass positive definite.
    pub fn new(
        full: &ShaftMatrices,
        boundary: &[usize],
        modes_sel: ModeSelection,
    ) -> Result<Self, ShaftError> {
        let n = full.mass.nrows();
        let mut is_b = vec![false; n];
        for &b in boundary {
            if b >= n || is_b[b] {
                return Err(ShaftError::InvalidField {
                    field: "boundary".into(),
                    value: b.to_string(),
                    rule: "boundary DOFs must be unique and within the model",
                });
            }
            is_b[b] = true;
        }
        let interior: Vec<usize> = (0..n).filter(|&i| !is_b[i]).collect();
        let (nb, ni) = (boundary.len(), interior.len());
        let sub = |a: &DMatrix<f64>, r: &[usize], c: &[usize]| {
            DMatrix::from_fn(r.len(), c.len(), |i, j| a[(r[i], c[j])])
        };
        let kii = sub(&full.stiffness, &interior, &interior);
        let kib = sub(&full.stiffness, &interior, boundary);
        let mii = sub(&full.mass, &interior, &interior);
        let (psi, phi, freqs) = if ni == 0 {
            (DMatrix::zeros(0, nb), DMatrix::zeros(0, 0), Vec::new())
        } else {
            let lu = kii.clone().lu();
            let psi = -lu.solve(&kib).ok_or(ShaftError::InvalidField {
                field: "boundary".into(),
                value: format!("{nb} DOFs"),
                rule: "the interior stiffness must be non-singular (the boundary must hold the line)",
            })?;
            // The interior eigenproblem splits into uncoupled DOF sets (connected components
            // of the pattern of M_ii + K_ii: for a shaft the x–z plane, the y–z plane, axial
            // and torsion), solved one by one so that degenerate x/y pairs come out as
            // pure-plane modes and the reduced matrices keep the block sparsity.
            let ksym = 0.5 * (&kii + kii.transpose());
            let comps = components(&mii, &ksym);
            let mut modes: Vec<(f64, Vec<(usize, f64)>)> = Vec::new();
            for comp in &comps {
                let mc = sub(&mii, comp, comp);
                let kc = sub(&ksym, comp, comp);
                let l = mc
                    .cholesky()
                    .ok_or(ShaftError::MassNotPositiveDefinite { group: "interior" })?
                    .l();
                // A = L⁻¹ K L⁻ᵀ
                let a = l
                    .solve_lower_triangular(&kc)
                    .expect("Cholesky factor is non-singular");
                let a = l
                    .solve_lower_triangular(&a.transpose())
                    .expect("Cholesky factor is non-singular");
                let eig = SymmetricEigen::new(0.5 * (&a + a.transpose()));
                // Φ = L⁻ᵀ ψ (mass-normalised)
                let phi = l
                    .transpose()
                    .solve_upper_triangular(&eig.eigenvectors)
                    .expect("Cholesky factor is non-singular");
                for c in 0..comp.len() {
                    let f = eig.eigenvalues[c].max(0.0).sqrt() / (2.0 * PI);
                    let shape = comp.iter().enumerate().map(|(r, &i)| (i, phi[(r, c)]));
                    modes.push((f, shape.collect()));
                }
            }
            modes.sort_by(|x, y| x.0.total_cmp(&y.0));
            let kept: Vec<&(f64, Vec<(usize, f64)>)> = match modes_sel {
                ModeSelection::BelowHz(f) => modes.iter().filter(|m| m.0 < f).collect(),
                ModeSelection::Count(k) => modes.iter().take(k).collect(),
            };
            let mut phi = DMatrix::zeros(ni, kept.len());
            for (j, m) in kept.iter().enumerate() {
                for &(i, x) in &m.1 {
                    phi[(i, j)] = x;
                }
            }
            (psi, phi, kept.iter().map(|m| m.0).collect())
        };
        let nm = freqs.len();
        let mut t = DMatrix::zeros(n, nb + nm);
        for (j, &b) in boundary.iter().enumerate() {
            t[(b, j)] = 1.0;
        }
        for (r, &i) in interior.iter().enumerate() {
            for j in 0..nb {
                t[(i, j)] = psi[(r, j)];
            }
            for j in 0..nm {
                t[(i, nb + j)] = phi[(r, j)];
            }
        }
        let project = |a: &DMatrix<f64>| t.transpose() * a * &t;
        let matrices = ShaftMatrices {
            mass: {
                let m = project(&full.mass);
                0.5 * (&m + m.transpose())
            },
            stiffness: project(&full.stiffness),
            damping: project(&full.damping),
            gyroscopic: {
                let g = project(&full.gyroscopic);
                0.5 * (&g - g.transpose())
            },
        };
        Ok(CraigBampton {
            boundary: boundary.to_vec(),
            modal_frequencies_hz: freqs,
            transform: t,
            matrices,
        })
    }

    /// Number of reduced coordinates (boundary + modal).
    pub fn reduced_dof_count(&self) -> usize {
        self.transform.ncols()
    }
}

/// Connected components of the DOF coupling graph of `a + b` (non-zero off-diagonals).
fn components(a: &DMatrix<f64>, b: &DMatrix<f64>) -> Vec<Vec<usize>> {
    let n = a.nrows();
    let mut comp = vec![usize::MAX; n];
    let mut out = Vec::new();
    for s in 0..n {
        if comp[s] != usize::MAX {
            continue;
        }
        let id = out.len();
        let mut members = vec![s];
        comp[s] = id;
        let mut k = 0;
        while k < members.len() {
            let i = members[k];
            k += 1;
            for j in 0..n {
                if comp[j] == usize::MAX && (a[(i, j)] != 0.0 || b[(i, j)] != 0.0) {
                    comp[j] = id;
                    members.push(j);
                }
            }
        }
        members.sort_unstable();
        out.push(members);
    }
    out
}

/// Damped natural frequencies [Hz] (positive imaginary parts, ascending) of
/// `M q̈ + D q̇ + K q = 0`. The system is first written in the complete basis of its undamped
/// `M`-orthonormal modes `Φ` (`ω_i²` from the symmetric part of `K`), then in the balanced
/// first-order form `z = [W y; ẏ]`, `ż = [[0, W], [−Φᵀ K Φ W⁻¹, −Φᵀ D Φ]] z` with
/// `W = diag(max(ω_i, 1 rad/s))`, so every entry is of the order of a frequency and the Schur
/// eigenvalues (nalgebra) are accurate to `ε·ω_max` rather than `ε·ω_max²`. `None` if `M` is
/// not positive definite. Dense and `O(n³)`: for checks of small models.
pub fn damped_frequencies_hz(
    mass: &DMatrix<f64>,
    damping: &DMatrix<f64>,
    stiffness: &DMatrix<f64>,
) -> Option<Vec<f64>> {
    let n = mass.nrows();
    let l = mass.clone().cholesky()?.l();
    let ksym = 0.5 * (stiffness + stiffness.transpose());
    let a = l.solve_lower_triangular(&ksym)?;
    let a = l.solve_lower_triangular(&a.transpose())?;
    let eig = SymmetricEigen::new(0.5 * (&a + a.transpose()));
    let phi = l.transpose().solve_upper_triangular(&eig.eigenvectors)?;
    let kr = phi.transpose() * stiffness * &phi;
    let dr = phi.transpose() * damping * &phi;
    let w: Vec<f64> = eig
        .eigenvalues
        .iter()
        .map(|&x| x.max(0.0).sqrt().max(1.0))
        .collect();
    let mut s = DMatrix::zeros(2 * n, 2 * n);
    for i in 0..n {
        s[(i, n + i)] = w[i];
        for j in 0..n {
            s[(n + i, j)] = -kr[(i, j)] / w[j];
            s[(n + i, n + j)] = -dr[(i, j)];
        }
    }
    let ev = s.complex_eigenvalues();
    let mut f: Vec<f64> = ev
        .iter()
        .filter(|l| l.im > 1e-9 * l.norm().max(1.0))
        .map(|l| l.im / (2.0 * PI))
        .collect();
    f.sort_by(f64::total_cmp);
    Some(f)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::shaft::{DOF_PER_NODE, ShaftLineConfig};

    /// A steel rotor of 0.8 m, Ø50 mm, in 16 elements, with a 20 kg disk at 0.3 m and two
    /// anisotropic bearings at the ends: the classic overhung-free two-bearing rotor.
    fn rotor() -> (ShaftMatrices, Vec<usize>) {
        let yaml = r#"
material: {youngs_modulus_pa: 2.1e11, poissons_ratio: 0.3, density_kg_m3: 7800}
segments:
  - {length_m: 0.3, outer_diameter_m: 0.05, subdivisions: 6}
  - {length_m: 0.5, outer_diameter_m: 0.05, subdivisions: 10}
disks:
  - {station: 1, mass_kg: 20.0, polar_inertia_kg_m2: 0.25, diametral_inertia_kg_m2: 0.13}
bearings:
  - {station: 0, kxx_n_per_m: 2.0e7, kyy_n_per_m: 3.0e7, kzz_n_per_m: 1.0e7, k_torsion_n_m_per_rad: 1.0e5}
  - {station: 2, kxx_n_per_m: 2.0e7, kyy_n_per_m: 3.0e7, kzz_n_per_m: 1.0e7}
rayleigh: {alpha_per_s: 2.0, beta_s: 1.0e-6}
"#;
        let line = ShaftLineConfig::from_yaml_str(yaml)
            .unwrap()
            .validate()
            .unwrap();
        let m = line.assemble();
        // boundary: all six DOFs of the disk node; translations (+ torsion at station 0) at
        // the bearing nodes
        let disk = DOF_PER_NODE * line.station_nodes[1];
        let b0 = DOF_PER_NODE * line.station_nodes[0];
        let b2 = DOF_PER_NODE * line.station_nodes[2];
        let mut boundary: Vec<usize> = (disk..disk + 6).collect();
        boundary.extend([b0, b0 + 1, b0 + 2, b0 + 5, b2, b2 + 1, b2 + 2]);
        (m, boundary)
    }

    fn undamped_hz(m: &ShaftMatrices) -> Vec<f64> {
        let z = DMatrix::zeros(m.mass.nrows(), m.mass.nrows());
        damped_frequencies_hz(&m.mass, &z, &m.stiffness).unwrap()
    }

    #[test]
    fn reduced_frequencies_converge_to_the_full_model_below_the_cutoff() {
        // Rayleigh–Ritz: CB frequencies are upper bounds of the full ones (same Rayleigh
        // quotient over a subspace), and the error falls as fixed-interface modes are added.
        let (full, boundary) = rotor();
        let ff = undamped_hz(&full);
        let cutoff = 2000.0;
        let below: Vec<f64> = ff.iter().copied().filter(|&f| f < cutoff).collect();
        assert!(below.len() >= 6, "{below:?}");
        let mut last = f64::INFINITY;
        for k in [0usize, 4, 8, 16] {
            let cb = CraigBampton::new(&full, &boundary, ModeSelection::Count(k)).unwrap();
            let fr = undamped_hz(&cb.matrices);
            let mut err: f64 = 0.0;
            for (a, b) in below.iter().zip(&fr) {
                assert!(*b >= a * (1.0 - 1e-9), "upper bound broken: {b} < {a}");
                err = err.max((b - a) / a);
            }
            assert!(err < last || err < 1e-9, "k = {k}: {err} !< {last}");
            last = err;
        }
        // fixed-interface modes kept up to the cutoff: the modes below it within 1e-2
        // (measured 7.4e-3); up to 10× the cutoff: within 5e-5 (measured 1.9e-5)
        for (keep, tol) in [(cutoff, 1e-2), (10.0 * cutoff, 5e-5)] {
            let cb = CraigBampton::new(&full, &boundary, ModeSelection::BelowHz(keep)).unwrap();
            let fr = undamped_hz(&cb.matrices);
            for (a, b) in below.iter().zip(&fr) {
                assert!(((b - a) / a).abs() < tol, "{a} vs {b}");
            }
        }
        let cb = CraigBampton::new(&full, &boundary, ModeSelection::BelowHz(cutoff)).unwrap();
        assert!(cb.reduced_dof_count() < full.mass.nrows() / 2);
    }

    #[test]
    fn gyroscopic_splitting_is_preserved() {
        // forward/backward pairs at Ω = 1000 rad/s: reduced vs full damped frequencies of
        // M q̈ + (C + ΩG) q̇ + K q = 0 below the cutoff, and their splitting
        let (full, boundary) = rotor();
        let cb = CraigBampton::new(&full, &boundary, ModeSelection::BelowHz(20000.0)).unwrap();
        let w = 1000.0;
        let d_full = &full.damping + &full.gyroscopic * w;
        let r = &cb.matrices;
        let d_red = &r.damping + &r.gyroscopic * w;
        let ff = damped_frequencies_hz(&full.mass, &d_full, &full.stiffness).unwrap();
        let fr = damped_frequencies_hz(&r.mass, &d_red, &r.stiffness).unwrap();
        let f0 = undamped_hz(&full);
        let below: Vec<(f64, f64)> = ff
            .iter()
            .zip(&fr)
            .filter(|(a, _)| **a < 2000.0)
            .map(|(a, b)| (*a, *b))
            .collect();
        assert!(below.len() >= 6);
        for (a, b) in &below {
            assert!(((b - a) / a).abs() < 5e-5, "{a} vs {b}");
        }
        // the speed shifts the modes (forward up, backward down) and the reduced model
        // shifts them by the same amounts
        let f0r = undamped_hz(r);
        let mut max_shift: f64 = 0.0;
        let mut max_diff: f64 = 0.0;
        for i in 0..below.len() {
            let sf = ff[i] - f0[i];
            let sr = fr[i] - f0r[i];
            max_shift = max_shift.max(sf.abs());
            max_diff = max_diff.max((sf - sr).abs());
        }
        assert!(max_shift > 1.0, "no gyroscopic shift: {max_shift} Hz");
        assert!(
            max_diff < 1e-3 * max_shift,
            "{max_diff} Hz of {max_shift} Hz"
        );
        // G stays skew-symmetric
        assert!((&r.gyroscopic + r.gyroscopic.transpose()).amax() < 1e-12 * r.gyroscopic.amax());
    }

    /// Newmark average acceleration (γ = ½, β = ¼, unconditionally stable) for
    /// `M ẍ + D ẋ + K x = f(t)` from rest; returns `x` at every step.
    fn newmark(
        m: &DMatrix<f64>,
        d: &DMatrix<f64>,
        k: &DMatrix<f64>,
        f: impl Fn(f64) -> nalgebra::DVector<f64>,
        dt: f64,
        steps: usize,
    ) -> Vec<nalgebra::DVector<f64>> {
        let n = m.nrows();
        let (beta, gamma) = (0.25, 0.5);
        let keff = k + m / (beta * dt * dt) + d * (gamma / (beta * dt));
        let lu = keff.lu();
        let mut x = nalgebra::DVector::zeros(n);
        let mut v = nalgebra::DVector::zeros(n);
        let mut a = m.clone().lu().solve(&f(0.0)).unwrap();
        let mut out = Vec::with_capacity(steps);
        for s in 1..=steps {
            let t = s as f64 * dt;
            let rhs = f(t)
                + m * (&x / (beta * dt * dt) + &v / (beta * dt) + &a * (0.5 / beta - 1.0))
                + d * (&x * (gamma / (beta * dt))
                    + &v * (gamma / beta - 1.0)
                    + &a * (dt * (gamma / (2.0 * beta) - 1.0)));
            let xn = lu.solve(&rhs).unwrap();
            let an = (&xn - &x) / (beta * dt * dt) - &v / (beta * dt) - &a * (0.5 / beta - 1.0);
            let vn = &v + (&a * (1.0 - gamma) + &an * gamma) * dt;
            x = xn;
            v = vn;
            a = an;
            out.push(x.clone());
        }
        out
    }

    #[test]
    fn time_response_to_a_force_at_the_disk_agrees_with_the_full_model() {
        // a harmonic force of 300 Hz (below the cutoff) plus a step, at the disk node, at
        // Ω = 500 rad/s; disk-node displacement histories over 50 ms
        let (full, boundary) = rotor();
        let cb = CraigBampton::new(&full, &boundary, ModeSelection::BelowHz(3000.0)).unwrap();
        let w = 500.0;
        let dof = boundary[0]; // disk x
        let load = |n: usize, at: usize| {
            move |t: f64| {
                let mut f = nalgebra::DVector::zeros(n);
                f[at] = 1000.0 * (1.0 + (2.0 * PI * 300.0 * t).sin());
                f
            }
        };
        let (dt, steps) = (2e-5, 2500);
        let r = &cb.matrices;
        let xf = newmark(
            &full.mass,
            &(&full.damping + &full.gyroscopic * w),
            &full.stiffness,
            load(full.mass.nrows(), dof),
            dt,
            steps,
        );
        let xr = newmark(
            &r.mass,
            &(&r.damping + &r.gyroscopic * w),
            &r.stiffness,
            load(r.mass.nrows(), 0),
            dt,
            steps,
        );
        let (mut num, mut den) = (0.0, 0.0);
        for (a, b) in xf.iter().zip(&xr) {
            // the same physical DOF, and y (the gyroscopic cross response)
            for (ia, ib) in [(dof, 0usize), (dof + 1, 1)] {
                num += (a[ia] - b[ib]).powi(2);
                den += a[ia].powi(2);
            }
        }
        let rel = (num / den).sqrt();
        assert!(rel < 2e-3, "relative RMS difference {rel}");
        assert!(den > 0.0);
    }
}
