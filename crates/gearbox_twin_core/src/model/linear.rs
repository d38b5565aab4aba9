//! The linearized model: mean stiffness and static equilibrium.

use super::*;

impl Model {
    /// Mean-stiffness matrix (all meshes in drive contact, mean stiffness, supports).
    pub fn mean_stiffness_matrix(&self) -> DMatrix<f64> {
        let n = self.dof_count();
        let mut k = DMatrix::zeros(n, n);
        let mut add = |row: &Row, kk: f64| {
            for i in 0..row.len {
                for j in 0..row.len {
                    k[(row.idx[i] as usize, row.idx[j] as usize)] += kk * row.coef[i] * row.coef[j];
                }
            }
        };
        for s in &self.support_rows {
            add(&s.row, s.stiffness);
        }
        for m in &self.meshes {
            add(&m.row, m.mean_stiffness_n_m);
        }
        if let Some(f) = &self.flex {
            f.add_stiffness(&mut k);
        }
        k
    }

    /// The stiffness matrix of the operating point at load torque `load` and sun speed `w`:
    /// [`Model::mean_stiffness_matrix`] plus, in the planetary arrangement, the state-linear
    /// carrier-frame terms (the centripetal `−m Ω_c²` on the frame translations, the pin
    /// loads' `Ω_c² Σ m_p |C_n|²` on the carrier's spin) and the mesh forces' geometric
    /// stiffness `F̄ G` (docs/model.md §5a). Symmetric: with the skew Coriolis and gyroscopic
    /// terms, `½ q̇ᵀ M q̇ + ½ (q − q_s)ᵀ K (q − q_s)` is the energy of the undamped motion
    /// about the static equilibrium `q_s` (constant stiffness, meshes in contact).
    pub fn operating_stiffness_matrix(&self, load: f64, w: f64) -> DMatrix<f64> {
        let n = self.dof_count();
        let mut k = self.mean_stiffness_matrix();
        let wc = self.ratios.carrier * w;
        if wc != 0.0 {
            // minus the state-linear frame forces at rest (Coriolis drops out)
            let (zero, mut col, mut unit) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
            for j in 0..n {
                unit[j] = 1.0;
                col.fill(0.0);
                self.add_frame_terms(wc, &unit, &zero, &mut col);
                unit[j] = 0.0;
                for (i, c) in col.iter().enumerate() {
                    k[(i, j)] -= c;
                }
            }
        }
        let f_bar = self.ideal_mesh_force_n(load);
        for pair in &self.mesh_preload {
            // F̄ c (±p)(±p)ᵀ over the planet's (+) and the central member's (−) translations
            let dofs: Vec<(usize, f64)> = (0..2)
                .map(|a| (Some(pair.planet[a]), pair.p[a]))
                .chain((0..2).map(|a| (pair.central[a], -pair.p[a])))
                .filter_map(|(i, p)| i.map(|i| (i, p)))
                .collect();
            for &(i, pi) in &dofs {
                for &(j, pj) in &dofs {
                    k[(i, j)] += f_bar * pair.c * pi * pj;
                }
            }
        }
        k
    }

    /// The static system `K(Ω_c) q = f` of [`Model::static_equilibrium`] without the drive
    /// torque of a torque-driven sun.
    fn static_system(&self, load: f64, w: f64) -> (DMatrix<f64>, DVector<f64>) {
        let n = self.dof_count();
        let k = self.operating_stiffness_matrix(load, w);
        let mut f = DVector::zeros(n);
        if let Some(ix) = self.output_spin {
            f[ix] += self.output_sign * load;
        }
        // a positive load resists the output's nominal rotation in both arrangements: the
        // sun drives, so the drive flanks carry it
        let drive = load >= 0.0;
        for m in &self.meshes {
            // force k0 (δ − b) in drive contact (or k0 (δ + b) on the back flank)
            let b = if drive { m.backlash_m } else { -m.backlash_m };
            for i in 0..m.row.len {
                f[m.row.idx[i] as usize] += m.mean_stiffness_n_m * b * m.row.coef[i];
            }
        }
        let wc = self.ratios.carrier * w;
        for &(i, mc) in &self.centrifugal {
            f[i] += wc * wc * mc;
        }
        (k, f)
    }

    /// Steady equilibrium at load torque `load` and sun speed `w` (mean stiffness, every mesh
    /// on the flank the load presses: the drive flank for a resisting load, the back flank
    /// for an overrunning one, the backlash taken up), with the carrier-frame terms of a
    /// planetary arrangement (centripetal stiffness, the pin loads' stiffness and the
    /// centrifugal force): solves `K(Ω_c) q = f`. With a torque-driven sun the system is that
    /// of a free train, whose drive balances the load ([`TorqueDrive`]): its rigid-body
    /// rotation is fixed by holding the sun's angle at 0, the sun's equation being implied
    /// by the others.
    pub fn static_equilibrium(&self, load: f64, w: f64) -> Option<DVector<f64>> {
        let (mut k, mut f) = self.static_system(load, w);
        if let Some(d) = &self.sun_drive {
            k.row_mut(d.sun_spin).fill(0.0);
            k.column_mut(d.sun_spin).fill(0.0);
            k[(d.sun_spin, d.sun_spin)] = 1.0;
            f[d.sun_spin] = 0.0;
        }
        k.lu().solve(&f)
    }
}
