//! Timoshenko rotating-shaft finite element: 2 nodes × 6 DOF, consistent mass with rotary
//! inertia, shear-deformable bending in two planes, axial and torsional bars, gyroscopic
//! matrix.
//!
//! Per node the DOFs are `[x, y, z, θx, θy, θz]` ([`super::DOF_PER_NODE`]); the element
//! vector is `[node i; node j]` as in Zhang et al. 2025, Eq. (1).
//!
//! **Bending planes and signs.** With `z` the shaft axis and right-handed rotations, a
//! small rotation `θy` tilts the axis towards `+x` and `θx` tilts it towards `−y`, so in
//! the Euler–Bernoulli limit `∂x/∂z = θy` and `∂y/∂z = −θx`. The `x–z` plane uses the
//! textbook element in `(w, φ) = (x, θy)` directly; the `y–z` plane uses `(w, φ) = (y, −θx)`,
//! i.e. `T K T` with `T = diag(1, −1, 1, −1)` on `(y, θx)`.
//!
//! **Textbook plane element** (Przemieniecki 1968; Friswell, Penny, Garvey & Lees,
//! *Dynamics of Rotating Machines*, CUP 2010, §5.4.4, Eqs. 5.86–5.88; Nelson 1980,
//! J. Mech. Des. 102, 793–803), DOFs `(w₁, φ₁, w₂, φ₂)`, shear parameter
//! `Φ = 12 E I / (κ G A L²)`:
//!
//! ```text
//! K = EI/((1+Φ)L³) [ 12    6L       −12   6L
//!                    6L   (4+Φ)L²   −6L  (2−Φ)L²
//!                   −12   −6L        12  −6L
//!                    6L   (2−Φ)L²   −6L  (4+Φ)L² ]
//! M_t = ρAL/(1+Φ)² [ m1 m2L m3 −m4L ; m2L m5L² m4L −m6L² ; m3 m4L m1 −m2L ; −m4L −m6L² −m2L m5L² ]
//! M_r = ρI/((1+Φ)²L) [ m7 m8L −m7 m8L ; m8L m9L² −m8L −m10L² ; −m7 −m8L m7 −m8L ; m8L −m10L² −m8L m9L² ]
//! ```
//!
//! with `m1 = 13/35 + 7Φ/10 + Φ²/3`, `m2 = 11/210 + 11Φ/120 + Φ²/24`,
//! `m3 = 9/70 + 3Φ/10 + Φ²/6`, `m4 = 13/420 + 3Φ/40 + Φ²/24`, `m5 = 1/105 + Φ/60 + Φ²/120`,
//! `m6 = 1/140 + Φ/60 + Φ²/120`, `m7 = 6/5`, `m8 = 1/10 − Φ/2`, `m9 = 2/15 + Φ/6 + Φ²/3`,
//! `m10 = 1/30 + Φ/6 − Φ²/6`.
//!
//! **Gyroscopic matrix.** The spinning section (polar inertia `ρJ = 2ρI` per length) adds the
//! moments `+ρJ Ω θ̇y` to the `θx` equation and `−ρJ Ω θ̇x` to the `θy` equation (from
//! `dH/dt` with `H ≈ ρJ Ω (θy, −θx, 1)`). Interpolating the rotations with the rotation
//! shape functions `N_φ` gives `G_yx = ρJ S R` with `R = ∫ N_φᵀ N_φ dz = M_r / (ρI)`
//! (rows `(y, θx)`, columns `(x, θy)`, `S = diag(−1, 1, −1, 1)`) and `G_xy = −G_yxᵀ`;
//! see `docs/shaft_model.md`.

use nalgebra::{SMatrix, SVector};

use super::section::{CircularSection, Material};

/// 12×12 element matrix.
pub type ElementMatrix = SMatrix<f64, 12, 12>;

/// Local indices of the x–z plane DOFs `(x_i, θy_i, x_j, θy_j)`.
const XZ: [usize; 4] = [0, 4, 6, 10];
/// Local indices of the y–z plane DOFs `(y_i, θx_i, y_j, θx_j)`.
const YZ: [usize; 4] = [1, 3, 7, 9];
/// Local indices of the axial DOFs `(z_i, z_j)`.
const AX: [usize; 2] = [2, 8];
/// Local indices of the torsional DOFs `(θz_i, θz_j)`.
const TO: [usize; 2] = [5, 11];

/// A uniform Timoshenko shaft element between two nodes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TimoshenkoElement {
    /// Element length `L` [m].
    pub length_m: f64,
    /// Cross-section.
    pub section: CircularSection,
    /// Material.
    pub material: Material,
    /// Shear coefficient `κ` [-] (Cowper's value unless overridden).
    pub shear_coefficient: f64,
}

impl TimoshenkoElement {
    /// Element with Cowper's shear coefficient for the section.
    pub fn new(length_m: f64, section: CircularSection, material: Material) -> Self {
        let kappa = section.cowper_shear_coefficient(material.poissons_ratio());
        Self {
            length_m,
            section,
            material,
            shear_coefficient: kappa,
        }
    }

    /// Shear parameter `Φ = 12 E I / (κ G A L²)` [-].
    pub fn shear_parameter(&self) -> f64 {
        let s = &self.section;
        let m = &self.material;
        12.0 * m.youngs_modulus_pa * s.second_moment_m4()
            / (self.shear_coefficient * m.shear_modulus_pa * s.area_m2() * self.length_m.powi(2))
    }

    /// Textbook plane bending stiffness in `(w₁, φ₁, w₂, φ₂)` [N/m, N, N·m/rad].
    fn plane_stiffness(&self) -> SMatrix<f64, 4, 4> {
        let l = self.length_m;
        let p = self.shear_parameter();
        let ei = self.material.youngs_modulus_pa * self.section.second_moment_m4();
        let c = ei / ((1.0 + p) * l.powi(3));
        let l2 = l * l;
        SMatrix::<f64, 4, 4>::new(
            12.0,
            6.0 * l,
            -12.0,
            6.0 * l,
            6.0 * l,
            (4.0 + p) * l2,
            -6.0 * l,
            (2.0 - p) * l2,
            -12.0,
            -6.0 * l,
            12.0,
            -6.0 * l,
            6.0 * l,
            (2.0 - p) * l2,
            -6.0 * l,
            (4.0 + p) * l2,
        ) * c
    }

    /// Rotary-inertia shape integral `R = ∫ N_φᵀ N_φ dz` (so that `M_r = ρ I R`) [m·…].
    fn plane_rotation_integral(&self) -> SMatrix<f64, 4, 4> {
        let l = self.length_m;
        let p = self.shear_parameter();
        let c = 1.0 / ((1.0 + p).powi(2) * l);
        let m7 = 6.0 / 5.0;
        let m8 = 0.1 - p / 2.0;
        let m9 = 2.0 / 15.0 + p / 6.0 + p * p / 3.0;
        let m10 = 1.0 / 30.0 + p / 6.0 - p * p / 6.0;
        let l2 = l * l;
        SMatrix::<f64, 4, 4>::new(
            m7,
            m8 * l,
            -m7,
            m8 * l,
            m8 * l,
            m9 * l2,
            -m8 * l,
            -m10 * l2,
            -m7,
            -m8 * l,
            m7,
            -m8 * l,
            m8 * l,
            -m10 * l2,
            -m8 * l,
            m9 * l2,
        ) * c
    }

    /// Textbook plane consistent mass (translational + rotary inertia).
    fn plane_mass(&self) -> SMatrix<f64, 4, 4> {
        let l = self.length_m;
        let p = self.shear_parameter();
        let rho = self.material.density_kg_m3;
        let c = rho * self.section.area_m2() * l / (1.0 + p).powi(2);
        let m1 = 13.0 / 35.0 + 7.0 * p / 10.0 + p * p / 3.0;
        let m2 = 11.0 / 210.0 + 11.0 * p / 120.0 + p * p / 24.0;
        let m3 = 9.0 / 70.0 + 3.0 * p / 10.0 + p * p / 6.0;
        let m4 = 13.0 / 420.0 + 3.0 * p / 40.0 + p * p / 24.0;
        let m5 = 1.0 / 105.0 + p / 60.0 + p * p / 120.0;
        let m6 = 1.0 / 140.0 + p / 60.0 + p * p / 120.0;
        let l2 = l * l;
        let mt = SMatrix::<f64, 4, 4>::new(
            m1,
            m2 * l,
            m3,
            -m4 * l,
            m2 * l,
            m5 * l2,
            m4 * l,
            -m6 * l2,
            m3,
            m4 * l,
            m1,
            -m2 * l,
            -m4 * l,
            -m6 * l2,
            -m2 * l,
            m5 * l2,
        ) * c;
        mt + self.plane_rotation_integral() * (rho * self.section.second_moment_m4())
    }

    /// Element stiffness matrix `K_s` [SI], symmetric, six rigid-body modes.
    pub fn stiffness(&self) -> ElementMatrix {
        let mut k = ElementMatrix::zeros();
        let kb = self.plane_stiffness();
        scatter_plane(&mut k, &kb);
        let l = self.length_m;
        let ea = self.material.youngs_modulus_pa * self.section.area_m2() / l;
        let gj = self.material.shear_modulus_pa * self.section.polar_moment_m4() / l;
        scatter_bar(&mut k, AX, ea);
        scatter_bar(&mut k, TO, gj);
        k
    }

    /// Consistent element mass matrix `M_s` [SI], symmetric positive definite.
    pub fn mass(&self) -> ElementMatrix {
        let mut m = ElementMatrix::zeros();
        let mb = self.plane_mass();
        scatter_plane(&mut m, &mb);
        let l = self.length_m;
        let rho = self.material.density_kg_m3;
        let ma = rho * self.section.area_m2() * l / 6.0;
        let mj = rho * self.section.polar_moment_m4() * l / 6.0;
        scatter_consistent_bar(&mut m, AX, ma);
        scatter_consistent_bar(&mut m, TO, mj);
        m
    }

    /// Gyroscopic matrix `G_s` per unit spin speed [kg·m²] (the damping-like term is
    /// `Ω G_s q̇`), skew-symmetric.
    pub fn gyroscopic(&self) -> ElementMatrix {
        let rho_j = self.material.density_kg_m3 * self.section.polar_moment_m4();
        let r = self.plane_rotation_integral() * rho_j;
        let s = SVector::<f64, 4>::new(-1.0, 1.0, -1.0, 1.0);
        let mut g = ElementMatrix::zeros();
        for a in 0..4 {
            for b in 0..4 {
                let gyx = s[a] * r[(a, b)];
                g[(YZ[a], XZ[b])] += gyx;
                g[(XZ[b], YZ[a])] -= gyx;
            }
        }
        g
    }
}

/// Adds the x–z plane matrix `p` and its y–z image `T p T` into `out`.
fn scatter_plane(out: &mut ElementMatrix, p: &SMatrix<f64, 4, 4>) {
    let t = [1.0, -1.0, 1.0, -1.0];
    for a in 0..4 {
        for b in 0..4 {
            out[(XZ[a], XZ[b])] += p[(a, b)];
            out[(YZ[a], YZ[b])] += t[a] * p[(a, b)] * t[b];
        }
    }
}

/// Adds a two-node bar stiffness `k [1 −1; −1 1]`.
fn scatter_bar(out: &mut ElementMatrix, idx: [usize; 2], k: f64) {
    out[(idx[0], idx[0])] += k;
    out[(idx[1], idx[1])] += k;
    out[(idx[0], idx[1])] -= k;
    out[(idx[1], idx[0])] -= k;
}

/// Adds a two-node consistent bar mass `m [2 1; 1 2]`.
fn scatter_consistent_bar(out: &mut ElementMatrix, idx: [usize; 2], m: f64) {
    out[(idx[0], idx[0])] += 2.0 * m;
    out[(idx[1], idx[1])] += 2.0 * m;
    out[(idx[0], idx[1])] += m;
    out[(idx[1], idx[0])] += m;
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::DMatrix;

    fn steel_hollow() -> TimoshenkoElement {
        TimoshenkoElement::new(
            0.07,
            CircularSection {
                outer_radius_m: 0.03,
                inner_radius_m: 0.012,
            },
            Material::from_poisson(2.06e11, 0.3, 7850.0),
        )
    }

    /// Energy principle: K and M of a conservative element are symmetric; the gyroscopic
    /// matrix is skew-symmetric (Friswell et al. 2010, §5.4.4).
    #[test]
    fn element_matrices_symmetric_and_gyroscopic_skew() {
        let e = steel_hollow();
        let (k, m, g) = (e.stiffness(), e.mass(), e.gyroscopic());
        assert!((k - k.transpose()).amax() <= 1e-12 * k.amax());
        assert!((m - m.transpose()).amax() <= 1e-12 * m.amax());
        assert!((g + g.transpose()).amax() <= 1e-12 * g.amax());
        assert!(g.amax() > 0.0);
    }

    /// A free element has exactly six rigid-body modes: K has nullity 6 and M is positive
    /// definite.
    #[test]
    fn free_element_has_six_rigid_body_modes() {
        let e = steel_hollow();
        let k = DMatrix::from_iterator(12, 12, e.stiffness().iter().copied());
        let ev = k.symmetric_eigen().eigenvalues;
        let kmax = ev.amax();
        let zeros = ev.iter().filter(|v| v.abs() < 1e-10 * kmax).count();
        assert_eq!(zeros, 6, "eigenvalues {ev}");
        let m = DMatrix::from_iterator(12, 12, e.mass().iter().copied());
        assert!(m.cholesky().is_some());
        // Rigid translations and rotations are in the null space.
        let l = e.length_m;
        let mut rigid = Vec::new();
        for d in 0..3 {
            let mut v = SVector::<f64, 12>::zeros();
            v[d] = 1.0;
            v[d + 6] = 1.0;
            rigid.push(v);
        }
        // Rotation about y: x = θy · z, θy = 1 (node j at z = L).
        let mut ry = SVector::<f64, 12>::zeros();
        ry[4] = 1.0;
        ry[10] = 1.0;
        ry[6] = l;
        rigid.push(ry);
        // Rotation about x: y = −θx · z.
        let mut rx = SVector::<f64, 12>::zeros();
        rx[3] = 1.0;
        rx[9] = 1.0;
        rx[7] = -l;
        rigid.push(rx);
        let mut rz = SVector::<f64, 12>::zeros();
        rz[5] = 1.0;
        rz[11] = 1.0;
        rigid.push(rz);
        let ke = e.stiffness();
        for v in rigid {
            assert!(
                (ke * v).amax() < 1e-9 * kmax,
                "rigid motion strains element"
            );
        }
    }

    /// Euler–Bernoulli limit: with Φ → 0 the plane matrices equal the classical
    /// Hermite-cubic ones (Przemieniecki 1968: K = EI/L³[12 6L …], M = ρAL/420 [156 22L …]).
    #[test]
    fn reduces_to_euler_bernoulli_without_shear() {
        let mut e = steel_hollow();
        e.shear_coefficient = 1e30; // Φ → 0
        let l = e.length_m;
        let k = e.plane_stiffness();
        let ei = e.material.youngs_modulus_pa * e.section.second_moment_m4();
        assert!((k[(1, 3)] - 2.0 * ei / l).abs() < 1e-9 * k[(1, 3)]);
        let m =
            e.plane_mass() - e.plane_rotation_integral() * (7850.0 * e.section.second_moment_m4());
        let c = 7850.0 * e.section.area_m2() * l / 420.0;
        assert!((m[(0, 0)] - 156.0 * c).abs() < 1e-12 * c);
        assert!((m[(0, 3)] + 13.0 * l * c).abs() < 1e-12 * c);
        assert!((m[(1, 3)] + 3.0 * l * l * c).abs() < 1e-12 * c);
    }
}
