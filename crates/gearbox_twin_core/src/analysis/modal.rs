//! Linearized modal analysis: mean mesh stiffness, all meshes in contact, no backlash, no
//! damping, no gyroscopic coupling. Solves `K φ = ω² M φ` through the symmetric problem
//! `M^{-1/2} K M^{-1/2} ψ = ω² ψ`.
//!
//! Classification follows the structure proven for equally spaced planets by Lin & Parker
//! (1999, planar) and Eritenel & Parker (2009, three-dimensional helical): in *rotational*
//! modes (rotational–axial in 3D) the central members (sun, ring, carrier) only turn and move
//! axially (multiplicity 1); in *translational* modes (translational–tilting) they only
//! translate and tilt in the transverse plane (multiplicity 2); in *planet* modes the central
//! members do not move at all (multiplicity N − 3).

use nalgebra::{DMatrix, SymmetricEigen};

use crate::config::Dof;
use crate::model::{BodyKind, Model};

/// Class of a mode.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum ModeClass {
    /// Central members turn (and move axially) only.
    Rotational,
    /// Central members translate (and tilt) only.
    Translational,
    /// Central members at rest; planets only.
    Planet,
    /// None of the above (unequal spacing, mixed).
    Mixed,
}

/// A natural mode.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Mode {
    /// Natural frequency [Hz].
    pub frequency_hz: f64,
    /// Class.
    pub class: ModeClass,
    /// The DOF type that holds most of the modal kinetic energy (`x`, `y`, `z`, `rx`, `ry`,
    /// `rz`).
    pub dominant_dof: &'static str,
    /// Fraction of modal kinetic energy in the central members.
    pub central_energy_fraction: f64,
    /// Number of modes (including this one) within 1e-6 relative frequency.
    pub multiplicity: usize,
    /// Mass-normalized mode shape (state order).
    #[serde(skip)]
    pub shape: Vec<f64>,
}

/// `K φ = ω² M φ` with `M = L Lᵀ` (diagonal for rigid bodies, dense blocks for flexible
/// shafts) as the symmetric `A = L⁻¹ K L⁻ᵀ` (`φ = L⁻ᵀ ψ`); returns `(A, L, M)`.
fn symmetric_problem(model: &Model) -> (DMatrix<f64>, DMatrix<f64>, DMatrix<f64>) {
    let k = model.mean_stiffness_matrix();
    let mm = model.mass_matrix();
    let l = mm
        .clone()
        .cholesky()
        .expect("the mass matrix is positive definite")
        .l();
    let a = l.solve_lower_triangular(&k).expect("non-singular factor");
    let a = l
        .solve_lower_triangular(&a.transpose())
        .expect("non-singular factor");
    (0.5 * (&a + a.transpose()), l, mm)
}

/// The highest undamped natural frequency ω_max [rad/s] (mean stiffness, no backlash), from
/// the eigenvalues alone: what bounds an explicit method's stable step.
pub fn highest_natural_frequency_rad_s(model: &Model) -> f64 {
    let (a, _, _) = symmetric_problem(model);
    a.symmetric_eigenvalues()
        .iter()
        .fold(0.0f64, |m, &l| m.max(l))
        .sqrt()
}

/// All modes sorted by frequency.
pub fn modes(model: &Model) -> Vec<Mode> {
    let n = model.dof_count();
    let (a, l, mm) = symmetric_problem(model);
    let eig = SymmetricEigen::new(a);
    let phi = l
        .transpose()
        .solve_upper_triangular(&eig.eigenvectors)
        .expect("non-singular factor");
    let m_phi = &mm * &phi;
    // classify each eigenvector
    let mut central = vec![false; n];
    let mut dof_type = vec![Dof::X; n];
    for b in model.bodies() {
        for d in Dof::ALL {
            if let Some(ix) = b.dof_index[d.index()] {
                central[ix] = !matches!(b.kind, BodyKind::Planet(_));
                dof_type[ix] = d;
            }
        }
    }
    if let Some(f) = model.flex() {
        let first = n - f.extra.len();
        for (k, e) in f.extra.iter().enumerate() {
            central[first + k] = !matches!(model.bodies()[e.body].kind, BodyKind::Planet(_));
            dof_type[first + k] = e.dof;
        }
    }
    let mut out: Vec<Mode> = (0..n)
        .map(|c| {
            let lam = eig.eigenvalues[c].max(0.0);
            let shape: Vec<f64> = phi.column(c).iter().copied().collect();
            // kinetic energy distribution φ_i (M φ)_i (= m φ² for a diagonal mass)
            let e: Vec<f64> = (0..n).map(|i| phi[(i, c)] * m_phi[(i, c)]).collect();
            let total: f64 = e.iter().sum();
            let ec: f64 = (0..n).filter(|&i| central[i]).map(|i| e[i]).sum::<f64>() / total;
            let mut by = [0.0; 6];
            let mut by_central = [0.0; 6];
            for i in 0..n {
                by[dof_type[i].index()] += e[i];
                if central[i] {
                    by_central[dof_type[i].index()] += e[i];
                }
            }
            let dom = (0..6).max_by(|&a, &b| by[a].total_cmp(&by[b])).unwrap_or(0);
            let rot_ax = by_central[Dof::Z.index()] + by_central[Dof::Rz.index()];
            let tr_tilt = by_central[0] + by_central[1] + by_central[3] + by_central[4];
            let class = if ec < 1e-8 {
                ModeClass::Planet
            } else if tr_tilt < 1e-8 * total {
                ModeClass::Rotational
            } else if rot_ax < 1e-8 * total {
                ModeClass::Translational
            } else {
                ModeClass::Mixed
            };
            Mode {
                frequency_hz: lam.sqrt() / (2.0 * std::f64::consts::PI),
                class,
                dominant_dof: Dof::ALL[dom].name(),
                central_energy_fraction: ec,
                multiplicity: 1,
                shape,
            }
        })
        .collect();
    out.sort_by(|a, b| a.frequency_hz.total_cmp(&b.frequency_hz));
    let freqs: Vec<f64> = out.iter().map(|m| m.frequency_hz).collect();
    for (i, mo) in out.iter_mut().enumerate() {
        let f = freqs[i];
        mo.multiplicity = freqs
            .iter()
            .filter(|&&g| (g - f).abs() <= 1e-6 * f.max(1e-3))
            .count();
    }
    out
}
