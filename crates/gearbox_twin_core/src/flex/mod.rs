//! The flexible gearbox: each member's shaft (sun, planets, ring/output) as a Timoshenko
//! finite-element shaft line ([`crate::shaft`]) with its gear as a rigid disk at the gear node,
//! bearings at its support nodes and the engine's meshes coupling the gear nodes.
//!
//! # How a shaft enters the engine
//! * The gear body's six DOFs *are* the gear node's DOFs (same axes and signs: `x, y, z`
//!   translations, right-handed small rotations `rx, ry, rz`; the shaft axis is the gear axis,
//!   the gear node sits at the body centre). Meshes, unbalance, the output torque and the
//!   vibration channels therefore act on it unchanged.
//! * The shaft's remaining coordinates are appended to the state after all bodies: for
//!   [`Fidelity::FlexibleFull`] every other node's six DOFs; for
//!   [`Fidelity::FlexibleReduced`] the Craig–Bampton coordinates ([`crate::shaft::craig_bampton`]):
//!   the bearing-node DOFs that carry a bearing term, then the fixed-interface modes below
//!   `model.cutoff_frequency_hz`.
//! * The body's rigid support rows (sun support and input shaft, ring support, planet bearings)
//!   are dropped and replaced by the shaft's bearings, which are ordinary
//!   [`SupportRow`]s on the bearing-node DOFs (so the housing path, the support strain
//!   energies and the studies see them under the usual names) plus, for cross-coupled
//!   bearings, a non-symmetric term in the block stiffness.
//! * The shaft's mass (elements and the gear disk), stiffness, Rayleigh damping and gyroscopic
//!   matrix form one dense *flexible block* over its state indices. [`FlexBlocks::apply`] adds
//!   `−(K q + (C + Ω G) q̇)` and then solves `M a = f` on the block in place with the Cholesky
//!   factor computed at build time (no allocation), in SIMD lane groups (the five planets in
//!   one pass, see `LaneGroup`). For the time integration the bearings' support rows are
//!   folded into the block `K`, `C` ([`FlexBlocks::fold_supports`]); everything else (names,
//!   energies, the housing path, the stiffness matrix) still sees them as support rows. The body's own gyroscopic entry is
//!   dropped: the disk's `±I_p` is in `G`.
//! * Nominal spin: every torsional coordinate of the block turns rigidly with the body, so,
//!   like the body's `rz`, it sees `−θ̈_nominal` (in the reduced model the rigid rotation is
//!   spanned exactly by the boundary `rz` coordinates: modal coordinates see nothing).
//!
//! Only the star arrangement with every body at six DOFs is supported (validated).
//! See `docs/shaft_model.md` for the default shafts and the accuracy of the reduction.

use nalgebra::DMatrix;

pub use crate::config::fidelity::{
    Fidelity, MemberShaftConfig, MemberShaftsConfig, ModelConfig, ShaftBearingConfig,
};
use crate::config::fidelity::{invalid, shaft_error};
use crate::config::{ConfigError, Dof, GearboxConfig};
use crate::shaft::{CraigBampton, ModeSelection, ShaftLine, ShaftMatrices};
use crate::structure::{Body, BodyKind, Row, SupportRow};

mod kernel;

use kernel::{Csr, LaneGroup};

/// One dense coupled block of the state: a flexible shaft.
#[derive(Debug, Clone)]
pub struct FlexBlock {
    /// Body (gear) index.
    pub body: usize,
    /// Name of the shaft, `<body>_shaft`.
    pub name: String,
    /// State index of each block coordinate (the gear node's six first).
    pub idx: Vec<u32>,
    /// Block mass matrix [kg, kg m²] (symmetric positive definite).
    pub mass: DMatrix<f64>,
    /// Block shaft stiffness (elements plus bearing cross-coupling) [N/m, N m/rad].
    pub stiffness: DMatrix<f64>,
    /// Whether each coordinate turns with the nominal spin (rigid torsion vector entry).
    pub torsion: Vec<bool>,
    /// Fixed-interface modal frequencies kept [Hz] (reduced fidelity).
    pub modal_frequencies_hz: Vec<f64>,
    /// Physical nodal DOFs (`6·node + d`) from block coordinates: `x = T x_b`.
    pub transform: DMatrix<f64>,
    /// Absolute spin speed of the body per unit sun speed.
    speed_ratio: f64,
    n: usize,
    /// `(K, C, G)` rows.
    kcg: Csr<3>,
    /// Strictly lower part of the Cholesky factor `L` of `mass`.
    l: Csr<1>,
    /// Strictly upper part of `Lᵀ`.
    lt: Csr<1>,
    /// `1 / L_ii`.
    l_dinv: Vec<f64>,
    /// State indices (other than the gear's `rz`) that see the nominal spin acceleration.
    spin_idx: Vec<u32>,
    /// Block damping `C` (Rayleigh).
    damping: DMatrix<f64>,
    /// Block gyroscopic matrix `G` (per unit spin speed, skew-symmetric).
    gyroscopic: DMatrix<f64>,
    /// Stiffness of the support rows folded into the block ([`FlexBlocks::fold_supports`]).
    support_stiffness: DMatrix<f64>,
    /// Damping of the support rows folded into the block.
    support_damping: DMatrix<f64>,
}

/// A state coordinate added by a flexible shaft.
#[derive(Debug, Clone, PartialEq)]
pub struct ExtraDof {
    /// `<body>_shaft.n<node>.<dof>` or `<body>_shaft.mode<k>`.
    pub label: String,
    /// Owning body.
    pub body: usize,
    /// DOF type (for modal coordinates: the type holding most of the mode's kinetic energy).
    pub dof: Dof,
    /// Diagonal entry of the block mass.
    pub mass: f64,
}

/// A support built from a shaft bearing.
#[derive(Debug, Clone, PartialEq)]
pub struct FlexSupport {
    /// Support name.
    pub name: String,
    /// Rows.
    pub rows: Vec<SupportRow>,
    /// Row labels (`x`, `y`, `z`, `rx`, `ry`, `rz`).
    pub labels: Vec<&'static str>,
}

/// All flexible blocks of a model and what the engine needs from them.
#[derive(Debug, Clone)]
pub struct FlexBlocks {
    /// Blocks, one per flexible body.
    pub blocks: Vec<FlexBlock>,
    /// Coordinates appended after the bodies' DOFs, in state order.
    pub extra: Vec<ExtraDof>,
    /// Supports that replace the rigid supports of the flexible bodies.
    pub supports: Vec<FlexSupport>,
    /// Support rows evaluated inside the blocks ([`FlexBlocks::fold_supports`]).
    folded: Vec<SupportRow>,
    /// Fidelity the blocks were built for.
    pub fidelity: Fidelity,
    /// The blocks as SIMD lane groups (see [`LaneGroup`]); blocks in no group (larger than
    /// [`LANE_CAP`]) are evaluated one by one.
    groups: Vec<LaneGroup>,
    /// Blocks evaluated one by one (not in a lane group).
    single: Vec<usize>,
}

/// One member's shaft for [`FlexBlocks::add_shaft`]: gear body `b` (index `bi`), its shaft
/// `sh` (config path `path`) and its support frame (rows: the bearing axes `x`, `y`, `z` in
/// the global frame; a planet's radial and tangential directions).
struct Member<'a> {
    bi: usize,
    b: &'a Body,
    sh: &'a MemberShaftConfig,
    path: &'a str,
    frame: [[f64; 3]; 3],
}

/// Adds the bearings' cross-coupling of `m`'s shaft to `mats` (support frame → global:
/// `R [[0, kxy], [kyx, 0]] Rᵀ`) and returns the bearing-node DOFs that carry a bearing
/// term (sorted; not those of the gear node `gear`).
fn add_bearing_cross_coupling(
    mats: &mut ShaftMatrices,
    m: &Member,
    line: &ShaftLine,
    gear: usize,
) -> Vec<usize> {
    let frame = &m.frame;
    let mut bearing_dofs: Vec<usize> = Vec::new();
    for bc in &m.sh.bearings {
        let node = line.station_nodes[bc.station];
        let o = 6 * node;
        let [kxy, kyx] = bc.cross_stiffness_n_m;
        let local = [[0.0, kxy], [kyx, 0.0]];
        for i in 0..2 {
            for j in 0..2 {
                let mut s = 0.0;
                for a in 0..2 {
                    for c in 0..2 {
                        s += frame[a][i] * local[a][c] * frame[c][j];
                    }
                }
                mats.stiffness[(o + i, o + j)] += s;
            }
        }
        let s = &bc.stiffness;
        let lateral = s[0] > 0.0 || s[1] > 0.0 || kxy != 0.0 || kyx != 0.0;
        let mut add = |d: usize| {
            if node != gear && !bearing_dofs.contains(&(o + d)) {
                bearing_dofs.push(o + d);
            }
        };
        if lateral {
            add(0);
            add(1);
        }
        if s[2] > 0.0 {
            add(2);
        }
        if s[3] > 0.0 || s[4] > 0.0 {
            add(3);
            add(4);
        }
        if s[5] > 0.0 {
            add(5);
        }
    }
    bearing_dofs.sort_unstable();
    bearing_dofs
}

const LABELS: [&str; 6] = ["x", "y", "z", "rx", "ry", "rz"];

/// Blocks up to this size are evaluated in lane groups on stack buffers (a power of two);
/// larger ones are worked on in place through their indices.
const LANE_CAP: usize = 64;

/// Most `f64x2` vectors per coordinate in a lane group (6 lanes: the five planets in one
/// pass).
const MAX_WIDTH: usize = 3;

impl FlexBlocks {
    /// Builds the blocks for `bodies` (with their DOF map; extra coordinates start at state
    /// index `first_extra`). `None` for the rigid fidelity.
    pub fn build(
        cfg: &GearboxConfig,
        bodies: &[Body],
        first_extra: usize,
    ) -> Result<Option<FlexBlocks>, ConfigError> {
        let fidelity = cfg.model.fidelity;
        let Some(shafts) = cfg
            .model
            .shafts
            .as_ref()
            .filter(|_| fidelity != Fidelity::Rigid)
        else {
            return Ok(None);
        };
        let mut out = FlexBlocks {
            blocks: Vec::new(),
            extra: Vec::new(),
            supports: Vec::new(),
            fidelity,
            groups: Vec::new(),
            single: Vec::new(),
            folded: Vec::new(),
        };
        for (bi, b) in bodies.iter().enumerate() {
            let (sh, path) = match b.kind {
                BodyKind::Sun => (&shafts.sun, "model.shafts.sun"),
                BodyKind::Planet(_) => (&shafts.planet, "model.shafts.planet"),
                BodyKind::Ring => (&shafts.ring, "model.shafts.ring"),
                BodyKind::Carrier => continue,
            };
            let frame = match b.kind {
                BodyKind::Planet(_) => {
                    let psi = b.centre_m[1].atan2(b.centre_m[0]);
                    let (s, c) = psi.sin_cos();
                    [[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]]
                }
                _ => [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
            };
            let member = Member {
                bi,
                b,
                sh,
                path,
                frame,
            };
            out.add_shaft(cfg, &member, first_extra)?;
        }
        out.group_blocks();
        Ok(Some(out))
    }

    /// Adds the block of `m`'s shaft (`first_extra`: state index of the first extra
    /// coordinate of all blocks): its line with bearing cross-coupling, reduced to the
    /// fidelity's coordinates, with its extra coordinates and its bearings' support rows.
    fn add_shaft(
        &mut self,
        cfg: &GearboxConfig,
        m: &Member,
        first_extra: usize,
    ) -> Result<(), ConfigError> {
        let (b, path) = (m.b, m.path);
        let line = m.sh.line(
            path,
            b.mass_kg,
            b.polar_inertia_kg_m2,
            b.diametral_inertia_kg_m2,
        )?;
        let mut mats: ShaftMatrices = line.assemble();
        let gear = line.station_nodes[m.sh.gear_station];
        let bearing_dofs = add_bearing_cross_coupling(&mut mats, m, &line, gear);
        let (red, modal_hz, boundary) = self.reduce(cfg, path, &mats, gear, &bearing_dofs)?;
        let nb = boundary.len();
        let n = red.reduced_dof_count();
        let r = &red.matrices;
        let name = format!("{}_shaft", b.name);
        let (idx, torsion) = self.block_coordinates(m, &name, &mats, &red, &boundary, first_extra);
        let chol = r.mass.clone().cholesky().ok_or_else(|| {
            invalid(
                path.to_string(),
                "shaft line",
                "block mass matrix is not positive definite (a massless node?)",
            )
        })?;
        let l = chol.l();
        let l = l.clone_owned();
        let lt = l.transpose();
        // bearings as support rows on the block's coordinates
        let coord_of = |d: usize| -> Option<u32> {
            boundary[..nb].iter().position(|&x| x == d).map(|c| idx[c])
        };
        self.add_bearing_supports(m, &line, coord_of);
        let spin_idx = (6..n).filter(|&c| torsion[c]).map(|c| idx[c]).collect();
        self.blocks.push(FlexBlock {
            body: m.bi,
            name,
            speed_ratio: b.absolute_speed_ratio,
            n,
            kcg: Csr::new([&r.stiffness, &r.damping, &r.gyroscopic], |_, _| true),
            l: Csr::new([&l], |i, j| j < i),
            lt: Csr::new([&lt], |i, j| j > i),
            l_dinv: (0..n).map(|i| 1.0 / l[(i, i)]).collect(),
            spin_idx,
            idx,
            mass: r.mass.clone(),
            stiffness: r.stiffness.clone(),
            damping: r.damping.clone(),
            gyroscopic: r.gyroscopic.clone(),
            support_stiffness: DMatrix::zeros(n, n),
            support_damping: DMatrix::zeros(n, n),
            torsion,
            modal_frequencies_hz: modal_hz,
            transform: red.transform.clone(),
        });
        Ok(())
    }

    /// The shaft `mats` reduced to the block coordinates of the fidelity: the gear node's six
    /// DOFs first, then (reduced) the `bearing_dofs` and the fixed-interface modes below the
    /// cutoff frequency, or (full) every other nodal DOF. Returns the reduction, its modal
    /// frequencies and the boundary DOFs.
    fn reduce(
        &self,
        cfg: &GearboxConfig,
        path: &str,
        mats: &ShaftMatrices,
        gear: usize,
        bearing_dofs: &[usize],
    ) -> Result<(CraigBampton, Vec<f64>, Vec<usize>), ConfigError> {
        let n_full = mats.mass.nrows();
        let og = 6 * gear;
        let mut boundary: Vec<usize> = (og..og + 6).collect();
        let (red, modal_hz) = match self.fidelity {
            Fidelity::FlexibleReduced => {
                boundary.extend(bearing_dofs);
                let cb = CraigBampton::new(
                    mats,
                    &boundary,
                    ModeSelection::BelowHz(cfg.model.cutoff_frequency_hz),
                )
                .map_err(|e| shaft_error(path, e))?;
                (cb.clone(), cb.modal_frequencies_hz)
            }
            _ => {
                boundary.extend((0..n_full).filter(|d| !(og..og + 6).contains(d)));
                let cb = CraigBampton::new(mats, &boundary, ModeSelection::Count(0))
                    .map_err(|e| shaft_error(path, e))?;
                (cb, Vec::new())
            }
        };
        Ok((red, modal_hz, boundary))
    }

    /// The state index and torsion flag of every block coordinate of `m`'s shaft (reduction
    /// `red` of `mats` on the `boundary` DOFs): the gear body's own six DOFs, then new
    /// extra coordinates (appended to [`FlexBlocks::extra`], labelled under `name`).
    fn block_coordinates(
        &mut self,
        m: &Member,
        name: &str,
        mats: &ShaftMatrices,
        red: &CraigBampton,
        boundary: &[usize],
        first_extra: usize,
    ) -> (Vec<u32>, Vec<bool>) {
        let b = m.b;
        let nb = boundary.len();
        let n = red.reduced_dof_count();
        let n_full = mats.mass.nrows();
        let mut idx = Vec::with_capacity(n);
        let mut torsion = vec![false; n];
        let diag_mass = red.matrices.mass.diagonal();
        for c in 0..n {
            if c < 6 {
                idx.push(b.dof_index[c].expect("validated: six DOFs") as u32);
                torsion[c] = c == 5;
                continue;
            }
            let (label, dof) = if c < nb {
                let d = boundary[c];
                torsion[c] = d % 6 == 5;
                (
                    format!("{name}.n{}.{}", d / 6, LABELS[d % 6]),
                    Dof::ALL[d % 6],
                )
            } else {
                // dominant DOF type by kinetic energy (diagonal mass weighting)
                let mut by = [0.0; 6];
                for i in 0..n_full {
                    by[i % 6] += mats.mass[(i, i)] * red.transform[(i, c)].powi(2);
                }
                let d = (0..6).max_by(|&x, &y| by[x].total_cmp(&by[y])).unwrap_or(0);
                (format!("{name}.mode{}", c - nb + 1), Dof::ALL[d])
            };
            idx.push((first_extra + self.extra.len()) as u32);
            self.extra.push(ExtraDof {
                label,
                body: m.bi,
                dof,
                mass: diag_mass[c],
            });
        }
        (idx, torsion)
    }

    /// The support rows of `m`'s bearings on the block coordinates (`coord_of`: the block
    /// coordinate's state index of a nodal DOF), appended to [`FlexBlocks::supports`].
    fn add_bearing_supports(
        &mut self,
        m: &Member,
        line: &ShaftLine,
        coord_of: impl Fn(usize) -> Option<u32>,
    ) {
        let (b, frame) = (m.b, &m.frame);
        let prefix = match b.kind {
            BodyKind::Planet(_) => format!("{}_", b.name),
            _ => String::new(),
        };
        for bc in &m.sh.bearings {
            let o = 6 * line.station_nodes[bc.station];
            let mut rows = Vec::new();
            let mut labels = Vec::new();
            for k in 0..6 {
                let kk = bc.stiffness[k];
                let c = 2.0 * bc.damping_ratio * (kk * b.inertia_for(Dof::ALL[k])).sqrt();
                if kk == 0.0 && c == 0.0 {
                    continue;
                }
                let axis = frame[k % 3];
                let base = if k < 3 { o } else { o + 3 };
                let mut row = Row::default();
                for (a, &coef) in axis.iter().enumerate() {
                    if coef == 0.0 {
                        continue;
                    }
                    let ix = coord_of(base + a).expect("bearing DOFs are block coordinates");
                    row.idx[row.len] = ix;
                    row.coef[row.len] = coef;
                    row.len += 1;
                }
                rows.push(SupportRow {
                    row,
                    stiffness: kk,
                    damping: c,
                });
                labels.push(LABELS[k]);
            }
            if !rows.is_empty() {
                self.supports.push(FlexSupport {
                    name: format!("{prefix}{}", bc.name),
                    rows,
                    labels,
                });
            }
        }
    }

    /// Whether body `bi` is a flexible shaft.
    pub fn is_flexible(&self, bi: usize) -> bool {
        self.blocks.iter().any(|b| b.body == bi)
    }

    /// The engine hook, called after the diagonal inverse mass has been applied (the block
    /// coordinates carry a unit entry there, so `acc` holds forces on them): adds each
    /// block's `−(K q + (C + Ω G) q̇)` (with the folded bearings' `−(k r rᵀ q + c r rᵀ q̇)`,
    /// [`FlexBlocks::fold_supports`]) at sun speed `w`, solves `M a = f` in place, and
    /// subtracts the nominal spin acceleration (sun acceleration `al`) from the block's
    /// torsional coordinates other than the gear's. No allocation.
    ///
    /// The blocks are evaluated in SIMD lane groups (one block per `f64` lane, the identical
    /// planet shafts together): each lane computes the terms of
    /// [`FlexBlocks::apply_blockwise`]; only the grouping of the row sums differs, so the
    /// results agree to round-off (tested to 1e-12 relative).
    #[inline]
    pub fn apply(&self, w: f64, al: f64, q: &[f64], v: &[f64], acc: &mut [f64]) {
        for g in &self.groups {
            g.apply(w, q, v, acc);
        }
        for &bi in &self.single {
            let b = &self.blocks[bi];
            let ix = |j: usize| b.idx[j] as usize;
            b.solve_with(w, |j| q[ix(j)], |j| v[ix(j)], acc, ix);
        }
        if al != 0.0 {
            for b in &self.blocks {
                for &ix in &b.spin_idx {
                    acc[ix as usize] -= b.speed_ratio * al;
                }
            }
        }
    }

    /// [`FlexBlocks::apply`] block by block, one scalar sparse pass per block (the
    /// formulation before the lane groups; the reference of the equivalence test).
    pub fn apply_blockwise(&self, w: f64, al: f64, q: &[f64], v: &[f64], acc: &mut [f64]) {
        for s in &self.folded {
            let r = &s.row;
            let (mut dq, mut dv) = (0.0, 0.0);
            for a in 0..r.len {
                dq += r.coef[a] * q[r.idx[a] as usize];
                dv += r.coef[a] * v[r.idx[a] as usize];
            }
            let f = s.stiffness * dq + s.damping * dv;
            for a in 0..r.len {
                acc[r.idx[a] as usize] -= r.coef[a] * f;
            }
        }
        for b in &self.blocks {
            if b.n <= LANE_CAP {
                let mut qb = [0.0; LANE_CAP];
                let mut vb = [0.0; LANE_CAP];
                let mut ab = [0.0; LANE_CAP];
                for (i, &ix) in b.idx.iter().enumerate() {
                    qb[i] = q[ix as usize];
                    vb[i] = v[ix as usize];
                    ab[i] = acc[ix as usize];
                }
                b.solve_with(w, |j| qb[j], |j| vb[j], &mut ab, |i| i);
                for (i, &ix) in b.idx.iter().enumerate() {
                    acc[ix as usize] = ab[i];
                }
            } else {
                let ix = |j: usize| b.idx[j] as usize;
                b.solve_with(w, |j| q[ix(j)], |j| v[ix(j)], acc, ix);
            }
            if al != 0.0 {
                for &ix in &b.spin_idx {
                    acc[ix as usize] -= b.speed_ratio * al;
                }
            }
        }
    }

    /// Puts the blocks into lane groups: blocks with the same sparsity pattern (the identical
    /// planet shafts) share a group of up to `2 MAX_WIDTH` lanes, the remaining ones are
    /// paired; blocks larger than [`LANE_CAP`] are evaluated one by one.
    fn group_blocks(&mut self) {
        self.groups.clear();
        self.single.clear();
        let rows: Vec<(Csr<2>, Csr<1>)> = self.blocks.iter().map(|b| b.lane_rows()).collect();
        let same = |a: usize, b: usize| {
            let (x, y) = (&self.blocks[a], &self.blocks[b]);
            x.n == y.n
                && rows[a].0.pattern() == rows[b].0.pattern()
                && rows[a].1.pattern() == rows[b].1.pattern()
                && x.l.pattern() == y.l.pattern()
        };
        let mut left: Vec<usize> = Vec::new();
        for (i, b) in self.blocks.iter().enumerate() {
            if b.n <= LANE_CAP {
                left.push(i);
            } else {
                self.single.push(i);
            }
        }
        let mut lone = Vec::new();
        let mut sets = Vec::new();
        while let Some(&first) = left.first() {
            let set: Vec<usize> = left.iter().copied().filter(|&i| same(i, first)).collect();
            left.retain(|i| !set.contains(i));
            for c in set.chunks(2 * MAX_WIDTH) {
                if c.len() == 1 {
                    lone.push(c[0]);
                } else {
                    sets.push(c.to_vec());
                }
            }
        }
        sets.extend(lone.chunks(2).map(|c| c.to_vec()));
        for members in sets {
            let group = LaneGroup::new(&self.blocks, &rows, &members);
            self.groups.push(group);
        }
    }

    /// Moves the support rows that act on the coordinates of one block only (the shaft
    /// bearings) into that block: [`FlexBlocks::apply`] then adds their `−(k r rᵀ q + c r rᵀ q̇)`
    /// with the block's own forces. Returns the rows left for the engine's support matrix.
    /// The supports' names, rows and energies are unchanged ([`crate::model::Model::supports`]).
    pub fn fold_supports(&mut self, rows: &[SupportRow]) -> Vec<SupportRow> {
        let mut rest = Vec::new();
        for r in rows {
            let ix = &r.row.idx[..r.row.len];
            let home = self
                .blocks
                .iter()
                .position(|b| b.n <= LANE_CAP && ix.iter().all(|i| b.idx.contains(i)));
            let Some(bi) = home.filter(|_| r.row.len > 0) else {
                rest.push(*r);
                continue;
            };
            let b = &mut self.blocks[bi];
            let at = |i: u32| b.idx.iter().position(|&x| x == i).expect("in the block");
            for a in 0..r.row.len {
                for c in 0..r.row.len {
                    let (i, j) = (at(r.row.idx[a]), at(r.row.idx[c]));
                    let cc = r.row.coef[a] * r.row.coef[c];
                    b.support_stiffness[(i, j)] += r.stiffness * cc;
                    b.support_damping[(i, j)] += r.damping * cc;
                }
            }
            self.folded.push(*r);
        }
        self.group_blocks();
        rest
    }

    /// Adds the block stiffness matrices into the system stiffness `k` (state order).
    pub fn add_stiffness(&self, k: &mut DMatrix<f64>) {
        for b in &self.blocks {
            for (i, &a) in b.idx.iter().enumerate() {
                for (j, &c) in b.idx.iter().enumerate() {
                    k[(a as usize, c as usize)] += b.stiffness[(i, j)];
                }
            }
        }
    }

    /// Writes the block mass matrices into the system mass `m` (state order), replacing the
    /// diagonal entries of the gear bodies' DOFs.
    pub fn set_mass(&self, m: &mut DMatrix<f64>) {
        for b in &self.blocks {
            for (i, &a) in b.idx.iter().enumerate() {
                for (j, &c) in b.idx.iter().enumerate() {
                    m[(a as usize, c as usize)] = b.mass[(i, j)];
                }
            }
        }
    }

    /// Of block `b`: the vibratory kinetic energy `½ vᵀ M v` [J], the strain energy
    /// `½ qᵀ K_s q` (symmetric part of the shaft stiffness; the bearings are support rows) [J],
    /// the rigid polar inertia `rᵀ M r` (gear and shaft) [kg m²] and `rᵀ M v` [kg m²/s], with
    /// `r` the rigid rotation about the axis.
    pub fn energies(&self, b: &FlexBlock, q: &[f64], v: &[f64]) -> (f64, f64, f64, f64) {
        let n = b.n;
        let (mut ke, mut se, mut ip, mut rmv) = (0.0, 0.0, 0.0, 0.0);
        for i in 0..n {
            let (vi, qi) = (v[b.idx[i] as usize], q[b.idx[i] as usize]);
            for j in 0..n {
                let (vj, qj) = (v[b.idx[j] as usize], q[b.idx[j] as usize]);
                ke += 0.5 * vi * b.mass[(i, j)] * vj;
                se += 0.25 * qi * (b.stiffness[(i, j)] + b.stiffness[(j, i)]) * qj;
                if b.torsion[i] {
                    rmv += b.mass[(i, j)] * vj;
                    if b.torsion[j] {
                        ip += b.mass[(i, j)];
                    }
                }
            }
        }
        (ke, se, ip, rmv)
    }
}

impl FlexBlocks {
    /// The engine's build hook: drops the rigid supports and gyroscopic entries of the
    /// flexible bodies (`gyro` entries are `(rx index, ry index, I_p, speed ratio)`) and
    /// appends the shaft bearings as supports.
    pub fn replace_supports(
        &self,
        bodies: &[Body],
        supports: &mut Vec<crate::structure::Support>,
        rows: &mut Vec<SupportRow>,
        gyro: &mut Vec<(usize, usize, f64, f64)>,
    ) {
        let owned = |ix: usize| {
            self.blocks
                .iter()
                .any(|b| bodies[b.body].dof_index.contains(&Some(ix)))
        };
        gyro.retain(|g| !owned(g.0));
        let old_rows = std::mem::take(rows);
        let old = std::mem::take(supports);
        for s in old {
            let r = &old_rows[s.first_row..s.first_row + s.row_count];
            if r.iter()
                .any(|r| r.row.idx[..r.row.len].iter().any(|&i| owned(i as usize)))
            {
                continue;
            }
            let first = rows.len();
            rows.extend_from_slice(r);
            supports.push(crate::structure::Support {
                first_row: first,
                ..s
            });
        }
        for s in &self.supports {
            let first = rows.len();
            rows.extend_from_slice(&s.rows);
            supports.push(crate::structure::Support {
                name: s.name.clone(),
                first_row: first,
                row_count: s.rows.len(),
                row_labels: s.labels.clone(),
            });
        }
    }

    /// Sets the diagonal inverse mass of every block coordinate to 1 (the block solve in
    /// [`FlexBlocks::apply`] does the inversion).
    pub fn unit_inverse_mass(&self, inv_mass: &mut [f64]) {
        for b in &self.blocks {
            for &i in &b.idx {
                inv_mass[i as usize] = 1.0;
            }
        }
    }
}

#[cfg(test)]
mod tests;
