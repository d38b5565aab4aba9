//! Rotor modal analysis at spin speed `Ω`: complex modes of
//! `M q̈ + (C + Ω G) q̇ + K q = 0` from the first-order (state-space) eigenproblem.
//!
//! **Partitions.** In this model lateral (`x, y, θx, θy`), axial (`z`) and torsional (`θz`)
//! DOFs never couple (elements, disks, bearings and Rayleigh damping all keep them apart),
//! so each partition is solved on its own; the result is identical to solving the whole.
//!
//! **Basis.** Each DOF group (x–z plane `x, θy`; y–z plane `y, θx`; axial; torsion) gets the
//! `M`-orthonormal undamped modes `Φ` of its own diagonal blocks (`K` symmetrised),
//! from the Cholesky factor `M = LLᵀ` and the symmetric eigenproblem of `L⁻¹KL⁻ᵀ`. The partition
//! is projected on the block-diagonal basis: `ÿ + Φᵀ(C + ΩG)Φ ẏ + ΦᵀKΦ y = 0` (cross-coupling
//! between planes from `G`, `k_xy` and anisotropy is kept in the projection). With the full
//! basis (default) this is only a change of coordinates, i.e. exact; with
//! `analysis.retained_modes = n` it is the usual modal truncation (Friswell et al. 2010, §6.4).
//!
//! **State space.** `z = [y; ẏ/s]`, `ż = [[0, sI], [−K_r/s, −D_r]] z`, with `s` the highest
//! retained undamped frequency so that the matrix is balanced (`‖A‖ ≈ s`). Eigenpairs come from
//! [`super::eigen::real_eigenpairs`]. For `λ = −σ + iω_d` (`ω_d > 0`): frequency
//! `f = ω_d / 2π`, damping ratio `ζ = −Re λ / |λ|`.
//!
//! **Whirl.** For lateral modes, at the node with the largest `|x|² + |y|²`, the orbit of
//! `Re{(X, Y) e^{iω t}}` has mean angular momentum `∝ Im(X Ȳ)`; the signed ellipticity
//! `e = 2 Im(X Ȳ) / (|X|² + |Y|²)` is `+1` for a counter-clockwise circle (from `+x` towards
//! `+y`, the sense of positive `Ω`). Whirl is *forward* when `e·sign(Ω) > 10⁻⁶`, *backward*
//! when `< −10⁻⁶`, else *none* (straight-line orbit); `sign(0) = +1`. Axial and torsional
//! modes are *none*. Pairs that are degenerate to `10⁻⁶` relative (e.g. an axisymmetric rotor
//! at `Ω = 0`) are recombined into the circular forward and backward modes at that node, so
//! that the classification is deterministic. If no node translates by more than `10⁻⁶` of
//! `|θ|·L` (`L` the shaft-line length), the tilt orbit `(θy, −θx)` of the most tilted node is
//! used instead.

use nalgebra::{Complex, DMatrix, DVector};
use serde::Serialize;

use super::config::{AnalysisConfig, ShaftLine, ShaftLineConfig};
use super::eigen::real_eigenpairs_lowest;
use super::{DOF_PER_NODE, ShaftError};

/// Sense of the orbit of a mode relative to the spin.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Whirl {
    /// Orbit in the sense of the spin.
    Forward,
    /// Orbit against the spin.
    Backward,
    /// No orbit sense: axial or torsional mode, or a straight-line lateral orbit.
    None,
}

/// Which DOF partition a mode lives in.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum ModeKind {
    /// Bending (`x, y, θx, θy`).
    Lateral,
    /// Axial (`z`).
    Axial,
    /// Torsional (`θz`).
    Torsional,
}

/// One complex mode at one speed.
#[derive(Debug, Clone)]
pub struct RotorMode {
    /// Spin speed `Ω` [rad/s].
    pub speed_rad_s: f64,
    /// Eigenvalue `λ = −σ + iω_d` [1/s].
    pub eigenvalue: Complex<f64>,
    /// Damped natural frequency `Im λ / 2π` [Hz].
    pub frequency_hz: f64,
    /// Undamped-equivalent frequency `|λ| / 2π` [Hz].
    pub undamped_frequency_hz: f64,
    /// Damping ratio `−Re λ / |λ|` [-].
    pub damping_ratio: f64,
    /// Partition.
    pub kind: ModeKind,
    /// Whirl direction.
    pub whirl: Whirl,
    /// Signed orbit ellipticity `e·sign(Ω)` at the dominant node, in `[−1, 1]`; `+1` circular
    /// forward, `−1` circular backward, 0 for axial/torsional.
    pub orbit_ellipticity: f64,
    /// Node with the largest lateral (or axial/torsional) amplitude.
    pub dominant_node: usize,
    /// Mode shape over all `6·nodes` DOFs (constrained DOFs zero), scaled so that the
    /// largest component is `1 + 0i`.
    pub shape: DVector<Complex<f64>>,
}

/// Eigenvalue and physical shape of one mode before classification.
type RawMode = (Complex<f64>, DVector<Complex<f64>>);

/// DOF groups of one partition: name and global DOF indices.
type Groups = Vec<(&'static str, Vec<usize>)>;

/// One projected partition.
#[derive(Debug, Clone)]
struct Partition {
    kind: ModeKind,
    /// Global DOF indices of the partition.
    dofs: Vec<usize>,
    /// Basis `Φ` (partition DOFs × retained modes), `M`-orthonormal.
    basis: DMatrix<f64>,
    k_r: DMatrix<f64>,
    c_r: DMatrix<f64>,
    g_r: DMatrix<f64>,
    /// Balancing scale `s` [rad/s].
    scale: f64,
    /// Eigenvalues and shapes if the partition does not depend on speed (`G_r = 0`, e.g.
    /// axial and torsion): solved once in [`RotorModalModel::new`].
    cached: Option<Vec<RawMode>>,
}

/// Speed-independent part of the modal analysis of a shaft line: the projected matrices.
/// Build once, then call [`RotorModalModel::modes_at`] per speed.
#[derive(Debug, Clone)]
pub struct RotorModalModel {
    partitions: Vec<Partition>,
    n_dof: usize,
    n_nodes: usize,
    /// Shaft-line length, the scale relating tilt to translation in the whirl test [m].
    length_scale_m: f64,
    analysis: AnalysisConfig,
}

fn sub(a: &DMatrix<f64>, rows: &[usize], cols: &[usize]) -> DMatrix<f64> {
    DMatrix::from_fn(rows.len(), cols.len(), |i, j| a[(rows[i], cols[j])])
}

/// `M`-orthonormal undamped modes of a DOF group, lowest first, at most `keep`.
fn group_basis(
    m: &DMatrix<f64>,
    k: &DMatrix<f64>,
    keep: Option<usize>,
    group: &'static str,
) -> Result<DMatrix<f64>, ShaftError> {
    let n = m.nrows();
    let ksym = (k + k.transpose()) * 0.5;
    let chol = m
        .clone()
        .cholesky()
        .ok_or(ShaftError::MassNotPositiveDefinite { group })?;
    let l = chol.l();
    let x = l
        .solve_lower_triangular(&ksym)
        .ok_or(ShaftError::MassNotPositiveDefinite { group })?;
    let a = l
        .solve_lower_triangular(&x.transpose())
        .ok_or(ShaftError::MassNotPositiveDefinite { group })?;
    let a = (&a + a.transpose()) * 0.5;
    let eig = a.symmetric_eigen();
    let mut order: Vec<usize> = (0..n).collect();
    order.sort_by(|&i, &j| eig.eigenvalues[i].total_cmp(&eig.eigenvalues[j]));
    let keep = keep.unwrap_or(n).min(n);
    let y = DMatrix::from_fn(n, keep, |i, j| eig.eigenvectors[(i, order[j])]);
    l.tr_solve_lower_triangular(&y)
        .ok_or(ShaftError::MassNotPositiveDefinite { group })
}

impl RotorModalModel {
    /// Builds the projected partitions of `line` (constraints eliminated).
    pub fn new(line: &ShaftLine) -> Result<Self, ShaftError> {
        let mats = line.assemble();
        let n_nodes = line.node_count();
        let free = |d: usize| -> Vec<usize> {
            (0..n_nodes)
                .map(|n| DOF_PER_NODE * n + d)
                .filter(|g| line.fixed_dofs.binary_search(g).is_err())
                .collect()
        };
        let interleave = |a: usize, b: usize| -> Vec<usize> {
            let mut v: Vec<usize> = free(a).into_iter().chain(free(b)).collect();
            v.sort_unstable();
            v
        };
        let groups: Vec<(ModeKind, Groups)> = vec![
            (
                ModeKind::Lateral,
                vec![
                    ("x-z plane", interleave(0, 4)),
                    ("y-z plane", interleave(1, 3)),
                ],
            ),
            (ModeKind::Axial, vec![("axial", free(2))]),
            (ModeKind::Torsional, vec![("torsion", free(5))]),
        ];
        let keep = line.analysis.retained_modes;
        let mut partitions = Vec::new();
        for (kind, gs) in groups {
            let dofs: Vec<usize> = gs.iter().flat_map(|(_, d)| d.iter().copied()).collect();
            if dofs.is_empty() {
                continue;
            }
            let mut blocks = Vec::new();
            for (name, gd) in &gs {
                if gd.is_empty() {
                    continue;
                }
                let phi = group_basis(
                    &sub(&mats.mass, gd, gd),
                    &sub(&mats.stiffness, gd, gd),
                    keep,
                    name,
                )?;
                blocks.push(phi);
            }
            let m_total: usize = blocks.iter().map(|b| b.ncols()).sum();
            let mut basis = DMatrix::zeros(dofs.len(), m_total);
            let (mut r0, mut c0) = (0, 0);
            for b in &blocks {
                basis
                    .view_mut((r0, c0), (b.nrows(), b.ncols()))
                    .copy_from(b);
                r0 += b.nrows();
                c0 += b.ncols();
            }
            let project = |a: &DMatrix<f64>| basis.transpose() * sub(a, &dofs, &dofs) * &basis;
            let k_r = project(&mats.stiffness);
            let c_r = project(&mats.damping);
            let g_r = project(&mats.gyroscopic);
            let scale = k_r
                .diagonal()
                .iter()
                .fold(0.0_f64, |m, v| m.max(v.abs()))
                .sqrt()
                .max(1.0);
            partitions.push(Partition {
                kind,
                dofs,
                basis,
                k_r,
                c_r,
                g_r,
                scale,
                cached: None,
            });
        }
        let mut model = Self {
            partitions,
            n_dof: line.dof_count(),
            n_nodes,
            length_scale_m: line
                .node_z_m
                .last()
                .copied()
                .unwrap_or(1.0)
                .max(f64::MIN_POSITIVE),
            analysis: line.analysis,
        };
        for i in 0..model.partitions.len() {
            if model.partitions[i].g_r.amax() == 0.0 {
                let solved = model.solve_partition(&model.partitions[i], 0.0)?;
                model.partitions[i].cached = Some(solved);
            }
        }
        Ok(model)
    }

    /// Eigenvalues (`Im λ > 0`, above `min_frequency_hz`, the lowest `max_modes + 1`) and
    /// physical shapes of one partition at `speed_rad_s`, sorted by frequency.
    fn solve_partition(&self, p: &Partition, speed_rad_s: f64) -> Result<Vec<RawMode>, ShaftError> {
        let two_pi = 2.0 * std::f64::consts::PI;
        let f_min = self.analysis.min_frequency_hz;
        let m = p.basis.ncols();
        let s = p.scale;
        let mut a = DMatrix::zeros(2 * m, 2 * m);
        for i in 0..m {
            a[(i, m + i)] = s;
            for j in 0..m {
                a[(m + i, j)] = -p.k_r[(i, j)] / s;
                a[(m + i, m + j)] = -(p.c_r[(i, j)] + speed_rad_s * p.g_r[(i, j)]);
            }
        }
        // One extra so that a degenerate pair is never cut in half by `max_modes`.
        let count = self.analysis.max_modes.map(|n| n + 1);
        let pairs = real_eigenpairs_lowest(a, |l| l.im > 0.0 && l.im / two_pi >= f_min, count, 100)
            .map_err(|source| ShaftError::Eigen {
                speed_rad_s,
                source,
            })?;
        let phi_c = p.basis.map(|v| Complex::new(v, 0.0));
        let mut out: Vec<RawMode> = pairs
            .into_iter()
            .map(|pair| {
                let y = pair.vector.rows(0, m).into_owned();
                let qp = &phi_c * y;
                let mut shape = DVector::from_element(self.n_dof, Complex::new(0.0, 0.0));
                for (i, &g) in p.dofs.iter().enumerate() {
                    shape[g] = qp[i];
                }
                (pair.value, shape)
            })
            .collect();
        out.sort_by(|a, b| a.0.im.total_cmp(&b.0.im));
        if p.kind == ModeKind::Lateral {
            split_degenerate_pairs(&mut out, self.n_nodes, self.length_scale_m);
        }
        Ok(out)
    }

    /// Number of state-space unknowns solved per speed (sum over partitions).
    pub fn state_dimension(&self) -> usize {
        self.partitions.iter().map(|p| 2 * p.basis.ncols()).sum()
    }

    /// Complex modes at spin speed `speed_rad_s` [rad/s], sorted by frequency, filtered by
    /// `analysis.min_frequency_hz` and truncated to `analysis.max_modes`.
    pub fn modes_at(&self, speed_rad_s: f64) -> Result<Vec<RotorMode>, ShaftError> {
        if !speed_rad_s.is_finite() {
            return Err(ShaftError::InvalidField {
                field: "speed_rad_s".into(),
                value: speed_rad_s.to_string(),
                rule: "must be finite",
            });
        }
        let mut modes = Vec::new();
        for p in &self.partitions {
            let solved = match &p.cached {
                Some(c) => c.clone(),
                None => self.solve_partition(p, speed_rad_s)?,
            };
            for (lambda, shape) in solved {
                modes.push(self.make_mode(speed_rad_s, p.kind, lambda, shape));
            }
        }
        modes.sort_by(|a, b| a.frequency_hz.total_cmp(&b.frequency_hz));
        if let Some(n) = self.analysis.max_modes {
            modes.truncate(n);
        }
        Ok(modes)
    }

    fn make_mode(
        &self,
        speed_rad_s: f64,
        kind: ModeKind,
        lambda: Complex<f64>,
        mut shape: DVector<Complex<f64>>,
    ) -> RotorMode {
        let two_pi = 2.0 * std::f64::consts::PI;
        // Normalise: largest component = 1 + 0i.
        let (imax, _) = shape
            .iter()
            .enumerate()
            .fold((0, -1.0), |(bi, bv), (i, c)| {
                if c.norm() > bv {
                    (i, c.norm())
                } else {
                    (bi, bv)
                }
            });
        let pivot = shape[imax];
        if pivot.norm() > 0.0 {
            shape /= pivot;
        }
        let (whirl, ell, node) = match kind {
            ModeKind::Lateral => {
                let site = orbit_site(&shape, self.n_nodes, self.length_scale_m);
                let (x, y) = orbit_xy(&shape, site);
                let node = site.node;
                let e = ellipticity(x, y);
                let sign = if speed_rad_s < 0.0 { -1.0 } else { 1.0 };
                let rel = e * sign;
                let w = if rel > WHIRL_TOL {
                    Whirl::Forward
                } else if rel < -WHIRL_TOL {
                    Whirl::Backward
                } else {
                    Whirl::None
                };
                (w, rel, node)
            }
            _ => (Whirl::None, 0.0, imax / DOF_PER_NODE),
        };
        RotorMode {
            speed_rad_s,
            eigenvalue: lambda,
            frequency_hz: lambda.im / two_pi,
            undamped_frequency_hz: lambda.norm() / two_pi,
            damping_ratio: -lambda.re / lambda.norm(),
            kind,
            whirl,
            orbit_ellipticity: ell,
            dominant_node: node,
            shape,
        }
    }
}

/// Ellipticity magnitude below which an orbit counts as a straight line.
const WHIRL_TOL: f64 = 1e-6;
/// Relative eigenvalue distance below which two lateral modes are treated as degenerate.
const DEGENERATE_TOL: f64 = 1e-6;

/// Where a lateral orbit is read: a node and whether its translation `(x, y)` or its tilt
/// `(θy, −θx)` is used.
#[derive(Debug, Clone, Copy)]
struct OrbitSite {
    node: usize,
    translation: bool,
}

/// The node with the largest `|x|² + |y|²`; if no node translates by more than `10⁻⁶` of
/// the tilt-induced displacement `|θ| · length_scale_m`, the node with the largest tilt and
/// the tilt orbit instead.
fn orbit_site(shape: &DVector<Complex<f64>>, n_nodes: usize, length_scale_m: f64) -> OrbitSite {
    let amp = |n: usize, a: usize, b: usize| {
        shape[DOF_PER_NODE * n + a].norm_sqr() + shape[DOF_PER_NODE * n + b].norm_sqr()
    };
    let best = |a: usize, b: usize| {
        (0..n_nodes).fold((0, 0.0), |(bn, bv), n| {
            let v = amp(n, a, b);
            if v > bv { (n, v) } else { (bn, bv) }
        })
    };
    let (nt, vt) = best(0, 1);
    let (nr, vr) = best(3, 4);
    if vt > 1e-12 * vr * length_scale_m * length_scale_m {
        OrbitSite {
            node: nt,
            translation: true,
        }
    } else {
        OrbitSite {
            node: nr,
            translation: false,
        }
    }
}

/// `(X, Y)` of `u` at `site`.
fn orbit_xy(u: &DVector<Complex<f64>>, site: OrbitSite) -> (Complex<f64>, Complex<f64>) {
    let o = DOF_PER_NODE * site.node;
    if site.translation {
        (u[o], u[o + 1])
    } else {
        (u[o + 4], -u[o + 3])
    }
}

/// `2 Im(X Ȳ) / (|X|² + |Y|²)`: +1 counter-clockwise circle, −1 clockwise, 0 line.
fn ellipticity(x: Complex<f64>, y: Complex<f64>) -> f64 {
    let den = x.norm_sqr() + y.norm_sqr();
    if den > 0.0 {
        2.0 * (x * y.conj()).im / den
    } else {
        0.0
    }
}

/// Recombines numerically degenerate lateral pairs into circular forward/backward modes at
/// their dominant node (`X − iY = 0` is forward, `X + iY = 0` backward).
fn split_degenerate_pairs(modes: &mut [RawMode], n_nodes: usize, length_scale_m: f64) {
    let mut i = 0;
    while i + 1 < modes.len() {
        let (l1, l2) = (modes[i].0, modes[i + 1].0);
        if (l1 - l2).norm() <= DEGENERATE_TOL * l1.norm() {
            let u1 = modes[i].1.clone();
            let u2 = modes[i + 1].1.clone();
            let sum =
                u1.map(|c| Complex::new(c.norm(), 0.0)) + u2.map(|c| Complex::new(c.norm(), 0.0));
            let site = orbit_site(&sum, n_nodes, length_scale_m);
            let (x1, y1) = orbit_xy(&u1, site);
            let (x2, y2) = orbit_xy(&u2, site);
            let i_unit = Complex::new(0.0, 1.0);
            let (a1, a2) = (x1 - i_unit * y1, x2 - i_unit * y2);
            let (b1, b2) = (x1 + i_unit * y1, x2 + i_unit * y2);
            let vf = &u1 * a2 - &u2 * a1;
            let vb = &u1 * b2 - &u2 * b1;
            let (nf, nb) = (vf.norm(), vb.norm());
            if nf > 1e-8 && nb > 1e-8 {
                modes[i].1 = vb / Complex::new(nb, 0.0);
                modes[i + 1].1 = vf / Complex::new(nf, 0.0);
            }
            i += 2;
        } else {
            i += 1;
        }
    }
}

/// One row of the `shaft-modes` CLI output.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ModeRecord {
    /// Spin speed `Ω` [rad/s].
    pub speed_rad_s: f64,
    /// Damped natural frequency [Hz].
    pub frequency_hz: f64,
    /// Whirl direction: `forward`, `backward` or `none`.
    pub whirl: Whirl,
    /// Damping ratio [-].
    pub damping_ratio: f64,
    /// `lateral`, `axial` or `torsional`.
    pub kind: ModeKind,
    /// Undamped-equivalent frequency `|λ|/2π` [Hz].
    pub undamped_frequency_hz: f64,
    /// Signed orbit ellipticity (+1 circular forward, −1 circular backward) [-].
    pub orbit_ellipticity: f64,
    /// Finite-element node with the largest amplitude.
    pub dominant_node: usize,
}

impl From<&RotorMode> for ModeRecord {
    fn from(m: &RotorMode) -> Self {
        Self {
            speed_rad_s: m.speed_rad_s,
            frequency_hz: m.frequency_hz,
            whirl: m.whirl,
            damping_ratio: m.damping_ratio,
            kind: m.kind,
            undamped_frequency_hz: m.undamped_frequency_hz,
            orbit_ellipticity: m.orbit_ellipticity,
            dominant_node: m.dominant_node,
        }
    }
}

/// Output of [`shaft_modes_from_yaml`]: all modes, sorted by speed then frequency.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ShaftModesReport {
    /// Modes, sorted by `speed_rad_s` then `frequency_hz`.
    pub modes: Vec<ModeRecord>,
}

/// CLI contract of `gearbox_twin shaft-modes`: parses and validates a [`ShaftLineConfig`]
/// YAML text and returns the modes at each speed [rad/s] (any order; the output is sorted).
pub fn shaft_modes_from_yaml(
    yaml: &str,
    speeds_rad_s: &[f64],
) -> Result<ShaftModesReport, ShaftError> {
    let line = ShaftLineConfig::from_yaml_str(yaml)?.validate()?;
    for (i, w) in speeds_rad_s.iter().enumerate() {
        if !w.is_finite() {
            return Err(ShaftError::InvalidField {
                field: format!("speeds_rad_s[{i}]"),
                value: w.to_string(),
                rule: "must be finite",
            });
        }
    }
    let model = RotorModalModel::new(&line)?;
    let mut speeds = speeds_rad_s.to_vec();
    speeds.sort_by(f64::total_cmp);
    let mut modes = Vec::new();
    for w in speeds {
        modes.extend(model.modes_at(w)?.iter().map(ModeRecord::from));
    }
    Ok(ShaftModesReport { modes })
}
