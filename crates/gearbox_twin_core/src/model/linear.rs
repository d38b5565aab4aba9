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

    /// Static equilibrium at load torque `load` and sun speed `w` (mean stiffness, all meshes
    /// in drive contact, the backlash taken up): solves `K q = f`.
    pub fn static_equilibrium(&self, load: f64, w: f64) -> Option<DVector<f64>> {
        let n = self.dof_count();
        let k = self.mean_stiffness_matrix();
        let mut f = DVector::zeros(n);
        if let Some(ix) = self.output_spin {
            f[ix] += self.output_sign * load;
        }
        let drive = load * self.output_sign.signum() >= 0.0;
        for m in &self.meshes {
            // force k0 (δ − b) in drive contact (or k0 (δ + b) on the back flank)
            let b = if drive { m.backlash_m } else { -m.backlash_m };
            for i in 0..m.row.len {
                f[m.row.idx[i] as usize] += m.mean_stiffness_n_m * b * m.row.coef[i];
            }
        }
        let wc = self.ratios.carrier * w;
        if wc != 0.0 {
            for b in &self.bodies {
                if let (BodyKind::Planet(_), Some(ix), Some(iy)) =
                    (b.kind, b.dof_index[0], b.dof_index[1])
                {
                    f[ix] += b.mass_kg * wc * wc * b.centre_m[0];
                    f[iy] += b.mass_kg * wc * wc * b.centre_m[1];
                }
            }
        }
        k.lu().solve(&f)
    }
}
