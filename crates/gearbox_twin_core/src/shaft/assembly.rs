//! Assembly of the global shaft-line matrices `M`, `K`, `C`, `G` (dense, `6·nodes` square,
//! DOF `6·node + d` with `d` in [`super::DOF_PER_NODE`] order) for
//! `M q̈ + (C + Ω G) q̇ + K q = f` (Zhang et al. 2025, Eq. 2, summed over elements, disks and
//! bearings).

use nalgebra::DMatrix;

use super::DOF_PER_NODE;
use super::config::ShaftLine;

/// Global matrices of a shaft line (constrained DOFs still present).
#[derive(Debug, Clone, PartialEq)]
pub struct ShaftMatrices {
    /// Mass `M` [kg, kg·m²], symmetric.
    pub mass: DMatrix<f64>,
    /// Stiffness `K` [N/m, N·m/rad]; symmetric unless bearings are cross-coupled
    /// (`k_xy ≠ k_yx`).
    pub stiffness: DMatrix<f64>,
    /// Damping `C` [N·s/m, N·m·s/rad]: Rayleigh part plus bearing damping.
    pub damping: DMatrix<f64>,
    /// Gyroscopic matrix per unit spin speed `G` [kg·m²], skew-symmetric.
    pub gyroscopic: DMatrix<f64>,
}

impl ShaftLine {
    /// Assembles the global matrices. Rayleigh damping is `α M + β K_shaft` with `M` the
    /// rotor mass (elements and disks) and `K_shaft` the element stiffness only.
    pub fn assemble(&self) -> ShaftMatrices {
        let n = self.dof_count();
        let mut m = DMatrix::zeros(n, n);
        let mut k = DMatrix::zeros(n, n);
        let mut g = DMatrix::zeros(n, n);
        for (e, el) in self.elements.iter().enumerate() {
            let off = DOF_PER_NODE * e;
            let (me, ke, ge) = (el.mass(), el.stiffness(), el.gyroscopic());
            for a in 0..12 {
                for b in 0..12 {
                    m[(off + a, off + b)] += me[(a, b)];
                    k[(off + a, off + b)] += ke[(a, b)];
                    g[(off + a, off + b)] += ge[(a, b)];
                }
            }
        }
        for d in &self.disks {
            let o = DOF_PER_NODE * d.node;
            for t in 0..3 {
                m[(o + t, o + t)] += d.mass_kg;
            }
            m[(o + 3, o + 3)] += d.diametral_inertia_kg_m2;
            m[(o + 4, o + 4)] += d.diametral_inertia_kg_m2;
            m[(o + 5, o + 5)] += d.polar_inertia_kg_m2;
            // θx row: +Ip Ω θ̇y; θy row: −Ip Ω θ̇x (see element.rs).
            g[(o + 3, o + 4)] += d.polar_inertia_kg_m2;
            g[(o + 4, o + 3)] -= d.polar_inertia_kg_m2;
        }
        let r = self.rayleigh;
        let mut c = &m * r.alpha_per_s + &k * r.beta_s;
        for b in &self.bearings {
            let o = DOF_PER_NODE * b.node;
            for (mat, s) in [(&mut k, &b.stiffness), (&mut c, &b.damping)] {
                for i in 0..2 {
                    for j in 0..2 {
                        mat[(o + i, o + j)] += s.lateral[i][j];
                    }
                }
                mat[(o + 2, o + 2)] += s.axial;
                mat[(o + 3, o + 3)] += s.tilt;
                mat[(o + 4, o + 4)] += s.tilt;
                mat[(o + 5, o + 5)] += s.torsion;
            }
        }
        ShaftMatrices {
            mass: m,
            stiffness: k,
            damping: c,
            gyroscopic: g,
        }
    }
}
