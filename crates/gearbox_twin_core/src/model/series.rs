//! The mesh series table.

use super::*;

/// The meshes' stiffness and transmission-error series as tables by harmonic order over the
/// meshes (structure of arrays): one contiguous, vectorizable pass per order evaluates every
/// mesh. Gives the values of [`PhasedSeries::eval`] bit for bit (per mesh the same
/// operations in the same order; orders above a mesh's own add zero coefficients).
#[derive(Debug, Clone, PartialEq, Default)]
pub(super) struct MeshSeriesTable {
    /// Highest order.
    order: usize,
    /// Number of meshes.
    meshes: usize,
    /// Sine and cosine coefficients of the relative stiffness fluctuation, `[(j − 1) n + i]`.
    stiffness_sin: Vec<f64>,
    stiffness_cos: Vec<f64>,
    /// The same for the transmission error [m].
    te_sin: Vec<f64>,
    te_cos: Vec<f64>,
    /// Mean stiffness k0 [N/m] and backlash [m] per mesh.
    mean_stiffness: Vec<f64>,
    backlash: Vec<f64>,
}

impl MeshSeriesTable {
    pub(super) fn new(meshes: &[MeshElement], order: usize) -> MeshSeriesTable {
        let n = meshes.len();
        let table = |f: &dyn Fn(&MeshElement) -> &[f64; MAX_HARMONICS + 1]| -> Vec<f64> {
            (1..=order)
                .flat_map(|j| meshes.iter().map(move |m| f(m)[j]))
                .collect()
        };
        MeshSeriesTable {
            order,
            meshes: n,
            stiffness_sin: table(&|m| &m.stiffness.sin_coef),
            stiffness_cos: table(&|m| &m.stiffness.cos_coef),
            te_sin: table(&|m| &m.transmission_error.sin_coef),
            te_cos: table(&|m| &m.transmission_error.cos_coef),
            mean_stiffness: meshes.iter().map(|m| m.mean_stiffness_n_m).collect(),
            backlash: meshes.iter().map(|m| m.backlash_m).collect(),
        }
    }

    /// Writes k(t) (times the fault factor), e(t) (plus the fault TE) and the backlash (plus
    /// its fault change) of every mesh into `exc`, from its basis.
    #[inline]
    pub(super) fn fill(&self, exc: &mut Excitation) {
        let n = self.meshes;
        let k = &mut exc.mesh_stiffness_n_m[..n];
        let e = &mut exc.mesh_transmission_error_m[..n];
        k.fill(0.0);
        e.fill(0.0);
        for j in 1..=self.order {
            let (s, c) = (exc.basis.sin[j], exc.basis.cos[j]);
            let r = (j - 1) * n..j * n;
            for ((k, a), b) in k
                .iter_mut()
                .zip(&self.stiffness_sin[r.clone()])
                .zip(&self.stiffness_cos[r.clone()])
            {
                *k += a * s + b * c;
            }
            for ((e, a), b) in e
                .iter_mut()
                .zip(&self.te_sin[r.clone()])
                .zip(&self.te_cos[r])
            {
                *e += a * s + b * c;
            }
        }
        for ((k, k0), f) in k
            .iter_mut()
            .zip(&self.mean_stiffness)
            .zip(&exc.mesh_stiffness_factor)
        {
            *k = k0 * (1.0 + *k) * f;
        }
        for (e, x) in e.iter_mut().zip(&exc.mesh_extra_te_m) {
            *e += x;
        }
        for ((b, b0), db) in exc.mesh_backlash_m[..n]
            .iter_mut()
            .zip(&self.backlash)
            .zip(&exc.mesh_backlash_change_m)
        {
            *b = b0 + db;
        }
    }
}
