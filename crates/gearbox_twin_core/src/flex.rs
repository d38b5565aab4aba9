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
use wide::f64x2;

pub use crate::config::fidelity::{
    Fidelity, MemberShaftConfig, MemberShaftsConfig, ModelConfig, ShaftBearingConfig,
};
use crate::config::fidelity::{invalid, shaft_error};
use crate::config::{ConfigError, Dof, GearboxConfig};
use crate::shaft::{CraigBampton, ModeSelection, ShaftMatrices};
use crate::structure::{Body, BodyKind, Row, SupportRow};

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

const LABELS: [&str; 6] = ["x", "y", "z", "rx", "ry", "rz"];

/// Blocks up to this size are evaluated in lane groups on stack buffers (a power of two);
/// larger ones are worked on in place through their indices.
const LANE_CAP: usize = 64;

/// Most `f64x2` vectors per coordinate in a lane group (6 lanes: the five planets in one
/// pass).
const MAX_WIDTH: usize = 3;

/// Compressed sparse rows of a block matrix (entries below `1e-13 · max|x|` dropped: the
/// shaft's plane, axial and torsion groups do not couple except through `G`).
#[derive(Debug, Clone, Default)]
struct Csr<const W: usize> {
    ptr: Vec<u32>,
    col: Vec<u32>,
    val: Vec<[f64; W]>,
}

impl<const W: usize> Csr<W> {
    /// From `W` dense matrices over the same pattern, `keep(i, j)` selecting the region.
    fn new(mats: [&DMatrix<f64>; W], keep: impl Fn(usize, usize) -> bool) -> Self {
        let n = mats[0].nrows();
        let tol: [f64; W] = std::array::from_fn(|w| 1e-13 * mats[w].amax());
        let mut c = Csr {
            ptr: vec![0],
            col: Vec::new(),
            val: Vec::new(),
        };
        for i in 0..n {
            for j in 0..n {
                let v: [f64; W] = std::array::from_fn(|w| mats[w][(i, j)]);
                if keep(i, j) && (0..W).any(|w| v[w].abs() > tol[w]) {
                    c.col.push(j as u32);
                    c.val.push(v);
                }
            }
            c.ptr.push(c.col.len() as u32);
        }
        c
    }

    /// Row starts and columns.
    fn pattern(&self) -> (&[u32], &[u32]) {
        (&self.ptr, &self.col)
    }

    #[inline(always)]
    fn row(&self, i: usize) -> (&[u32], &[[f64; W]]) {
        let r = self.ptr[i] as usize..self.ptr[i + 1] as usize;
        (&self.col[r.clone()], &self.val[r])
    }
}

impl FlexBlock {
    /// `a ← M⁻¹ (a − K q − (C + Ω G) v)`; `get(x, j)` reads block coordinate `j` of a state
    /// or gathered vector, `a` is read and written through `get`/`set`.
    #[inline(always)]
    fn solve_with(
        &self,
        w: f64,
        q: impl Fn(usize) -> f64,
        v: impl Fn(usize) -> f64,
        a: &mut [f64],
        at: impl Fn(usize) -> usize,
    ) {
        let n = self.n;
        let om = self.speed_ratio * w;
        for i in 0..n {
            let (cols, vals) = self.kcg.row(i);
            let mut s = 0.0;
            for (&j, x) in cols.iter().zip(vals) {
                let j = j as usize;
                s += x[0] * q(j) + (x[1] + om * x[2]) * v(j);
            }
            a[at(i)] -= s;
        }
        // forward L y = f, backward Lᵀ a = y (diagonal stored inverted)
        for i in 0..n {
            let (cols, vals) = self.l.row(i);
            let mut s = a[at(i)];
            for (&j, x) in cols.iter().zip(vals) {
                s -= x[0] * a[at(j as usize)];
            }
            a[at(i)] = s * self.l_dinv[i];
        }
        for i in (0..n).rev() {
            let (cols, vals) = self.lt.row(i);
            let mut s = a[at(i)];
            for (&j, x) in cols.iter().zip(vals) {
                s -= x[0] * a[at(j as usize)];
            }
            a[at(i)] = s * self.l_dinv[i];
        }
    }
}

impl FlexBlock {
    /// Rows of `(K + K_s, C + C_s)` (block and folded supports) and the strictly upper part
    /// of the skew-symmetric `G` (the lower part is `−Gᵀ`).
    fn lane_rows(&self) -> (Csr<2>, Csr<1>) {
        let k = &self.stiffness + &self.support_stiffness;
        let c = &self.damping + &self.support_damping;
        (
            Csr::new([&k, &c], |_, _| true),
            Csr::new([&self.gyroscopic], |i, j| j > i),
        )
    }
}

/// Up to `2 MAX_WIDTH` blocks evaluated together, one block per `f64` lane of `width`
/// [`f64x2`] vectors per coordinate, so every matrix entry and index is read once per group
/// (the five identical planet shafts in one pass).
///
/// * Patterns: the union of the members' sparsity patterns with each lane's own values (zero
///   where a member has no entry). The `(K, C)` and `G` entries are kept apart (they never
///   share an entry in the shaft blocks: `G` couples the two bending planes, `K` and `C` do
///   not), so a row is `Σ (k q + c v) + Ω Σ g v`: the gyroscopic sum is scaled once per row,
///   and `G` is skew-symmetric, so only its upper part is stored and each entry serves two
///   rows.
/// * Padding: lanes beyond the members repeat the first member and are not written back;
///   coordinates beyond a member's size read its first coordinate and have a zero inverse
///   pivot, so they end at zero and add nothing to the member's rows.
/// * Each lane computes the terms of [`FlexBlock::solve_with`]; only the grouping of the
///   row sums differs (round-off; the test `lane_groups_equal_the_blockwise_evaluation`).
#[derive(Debug, Clone)]
struct LaneGroup {
    /// `f64x2` vectors per coordinate (1 to `MAX_WIDTH`).
    width: usize,
    /// Rows: the largest member's size.
    n: usize,
    /// Speed ratio of each lane.
    ratio: Vec<f64x2>,
    /// State index of coordinate `j`, lane `p`, at `2 width j + p`.
    gather: Vec<u32>,
    /// State indices written back, per coordinate and vector (`width` pairs per coordinate;
    /// `u32::MAX`: not written).
    scatter: Vec<[u32; 2]>,
    /// `(K, C)` rows: per entry `2 width` vectors (`K` lanes, then `C` lanes).
    kc: LaneCsr,
    /// Strictly upper `G` rows: per entry `width` vectors.
    g: LaneCsr,
    /// Strictly lower part of the Cholesky factors: per entry `width` vectors.
    l: LaneCsr,
    /// Strictly upper part of `Lᵀ`.
    lt: LaneCsr,
    /// `1 / L_ii` per row, `width` vectors (0 on padding).
    dinv: Vec<f64x2>,
}

/// Rows of a lane group's matrix: row lengths, columns, and a fixed number of vectors per
/// entry.
#[derive(Debug, Clone, Default)]
struct LaneCsr {
    len: Vec<u32>,
    col: Vec<u32>,
    val: Vec<f64x2>,
}

impl LaneCsr {
    /// The union over the lanes' matrices `csr[p]` (of `sizes[p]` rows) of `n` rows, with
    /// each lane's own values (zero where it has no entry).
    fn union<const W: usize>(csr: &[&Csr<W>], sizes: &[usize], n: usize) -> LaneCsr {
        let width = csr.len() / 2;
        let mut out = LaneCsr::default();
        for i in 0..n {
            let mut cols: Vec<u32> = Vec::new();
            for (c, &np) in csr.iter().zip(sizes) {
                if i < np {
                    cols.extend_from_slice(c.row(i).0);
                }
            }
            cols.sort_unstable();
            cols.dedup();
            for &j in &cols {
                let lane = |p: usize| -> [f64; W] {
                    if i >= sizes[p] {
                        return [0.0; W];
                    }
                    let (cs, vs) = csr[p].row(i);
                    cs.iter().position(|&x| x == j).map_or([0.0; W], |e| vs[e])
                };
                out.col.push(j);
                for w in 0..W {
                    for k in 0..width {
                        out.val
                            .push(f64x2::new([lane(2 * k)[w], lane(2 * k + 1)[w]]));
                    }
                }
            }
            out.len.push(cols.len() as u32);
        }
        out
    }
}

/// `s ← s − Σ_j x_j y_j` over the next `len` entries of `it` (`V` vectors per entry).
#[inline(always)]
fn dot_sub<'a, const V: usize, const CAP: usize>(
    it: &mut impl Iterator<Item = (&'a u32, &'a [f64x2])>,
    len: u32,
    y: &[[f64x2; V]; CAP],
    s: &mut [f64x2; V],
) {
    for (&j, x) in it.take(len as usize) {
        let yj = &y[j as usize & (CAP - 1)]; // j < n ≤ CAP: no bounds check
        for k in 0..V {
            s[k] -= x[k] * yj[k];
        }
    }
}

impl LaneGroup {
    /// The group of `members` (block indices, 1 to `2 MAX_WIDTH`); `rows[b]`: block `b`'s
    /// `(K, C)` and `G` rows.
    fn new(blocks: &[FlexBlock], rows: &[(Csr<2>, Csr<1>)], members: &[usize]) -> LaneGroup {
        let width = members.len().div_ceil(2);
        let lanes = 2 * width;
        let lane_member: Vec<usize> = (0..lanes)
            .map(|p| members[if p < members.len() { p } else { 0 }])
            .collect();
        let lane_block: Vec<&FlexBlock> = lane_member.iter().map(|&b| &blocks[b]).collect();
        let sizes: Vec<usize> = lane_block.iter().map(|b| b.n).collect();
        let n = sizes.iter().copied().max().unwrap_or(0);
        let pack = |f: &dyn Fn(&FlexBlock) -> f64| -> Vec<f64x2> {
            (0..width)
                .map(|k| f64x2::new([f(lane_block[2 * k]), f(lane_block[2 * k + 1])]))
                .collect()
        };
        let mut gather = Vec::with_capacity(n * lanes);
        let mut dinv = Vec::with_capacity(n * width);
        let mut scatter = Vec::with_capacity(n * width);
        for j in 0..n {
            for b in &lane_block {
                gather.push(b.idx[if j < b.n { j } else { 0 }]);
            }
            dinv.extend(pack(&|b| if j < b.n { b.l_dinv[j] } else { 0.0 }));
            for k in 0..width {
                scatter.push(std::array::from_fn(|h| match members.get(2 * k + h) {
                    Some(&bi) if j < blocks[bi].n => blocks[bi].idx[j],
                    _ => u32::MAX,
                }));
            }
        }
        let kc: Vec<&Csr<2>> = lane_member.iter().map(|&b| &rows[b].0).collect();
        let g: Vec<&Csr<1>> = lane_member.iter().map(|&b| &rows[b].1).collect();
        let l: Vec<&Csr<1>> = lane_block.iter().map(|b| &b.l).collect();
        let lt: Vec<&Csr<1>> = lane_block.iter().map(|b| &b.lt).collect();
        LaneGroup {
            width,
            n,
            ratio: pack(&|b| b.speed_ratio),
            gather,
            scatter,
            kc: LaneCsr::union(&kc, &sizes, n),
            g: LaneCsr::union(&g, &sizes, n),
            l: LaneCsr::union(&l, &sizes, n),
            lt: LaneCsr::union(&lt, &sizes, n),
            dinv,
        }
    }

    /// [`FlexBlock::solve_with`] for every member on the state (`q`, `v`, `acc`).
    #[inline]
    fn apply(&self, w: f64, q: &[f64], v: &[f64], acc: &mut [f64]) {
        match (self.width, self.n <= LANE_CAP / 2) {
            (1, true) => self.run::<1, { LANE_CAP / 2 }>(w, q, v, acc),
            (2, true) => self.run::<2, { LANE_CAP / 2 }>(w, q, v, acc),
            (3, true) => self.run::<3, { LANE_CAP / 2 }>(w, q, v, acc),
            (1, false) => self.run::<1, LANE_CAP>(w, q, v, acc),
            (2, false) => self.run::<2, LANE_CAP>(w, q, v, acc),
            _ => self.run::<3, LANE_CAP>(w, q, v, acc),
        }
    }

    /// The kernel: `V` vectors per coordinate, `CAP ≥ n` (a power of two) buffer rows.
    #[inline(always)]
    fn run<const V: usize, const CAP: usize>(&self, w: f64, q: &[f64], v: &[f64], acc: &mut [f64]) {
        let n = self.n;
        let m = CAP - 1; // i & m == i for i < n ≤ CAP (no bounds check)
        let mut qb = [[f64x2::ZERO; V]; CAP];
        let mut vb = [[f64x2::ZERO; V]; CAP];
        let mut ab = [[f64x2::ZERO; V]; CAP];
        // (one bounds check per index serves the three vectors)
        let len = q.len().min(v.len()).min(acc.len());
        let (q, v, acc_in) = (&q[..len], &v[..len], &acc[..len]);
        for (j, ix) in self.gather.chunks_exact(2 * V).enumerate().take(n) {
            let j = j & m;
            for k in 0..V {
                let (a, b) = (ix[2 * k] as usize, ix[2 * k + 1] as usize);
                qb[j][k] = f64x2::new([q[a], q[b]]);
                vb[j][k] = f64x2::new([v[a], v[b]]);
                ab[j][k] = f64x2::new([acc_in[a], acc_in[b]]);
            }
        }
        let ws = f64x2::splat(w);
        let om: [f64x2; V] = std::array::from_fn(|k| self.ratio[k] * ws);
        // a ← a − Σ (k q + c v) − Ω Σ g v
        let mut kc = self.kc.col.iter().zip(self.kc.val.chunks_exact(2 * V));
        // G from its upper part: row i adds g_ij v_j and hands −g_ij v_i to row j > i
        let mut g = self.g.col.iter().zip(self.g.val.chunks_exact(V));
        let mut g_lower = [[f64x2::ZERO; V]; CAP];
        for (i, (&nkc, &ng)) in self.kc.len.iter().zip(&self.g.len).enumerate() {
            let i = i & m;
            let mut s = [f64x2::ZERO; V];
            for (&j, x) in kc.by_ref().take(nkc as usize) {
                let j = j as usize & m;
                for k in 0..V {
                    s[k] += x[k] * qb[j][k] + x[V + k] * vb[j][k];
                }
            }
            let vi = vb[i];
            let mut sg = g_lower[i];
            for (&j, x) in g.by_ref().take(ng as usize) {
                let j = j as usize & m;
                for k in 0..V {
                    sg[k] += x[k] * vb[j][k];
                    g_lower[j][k] -= x[k] * vi[k];
                }
            }
            let a = &mut ab[i];
            for k in 0..V {
                a[k] = a[k] - s[k] - om[k] * sg[k];
            }
        }
        // forward L y = f, backward Lᵀ a = y (diagonal stored inverted)
        let mut l = self.l.col.iter().zip(self.l.val.chunks_exact(V));
        for (i, &len) in self.l.len.iter().enumerate() {
            let mut s = ab[i & m];
            dot_sub(&mut l, len, &ab, &mut s);
            for k in 0..V {
                ab[i & m][k] = s[k] * self.dinv[V * i + k];
            }
        }
        let mut lt = self.lt.col.iter().zip(self.lt.val.chunks_exact(V)).rev();
        for (i, &len) in self.lt.len.iter().enumerate().rev() {
            let mut s = ab[i & m];
            dot_sub(&mut lt, len, &ab, &mut s);
            for k in 0..V {
                ab[i & m][k] = s[k] * self.dinv[V * i + k];
            }
        }
        for (j, ix) in self.scatter.chunks_exact(V).enumerate().take(n) {
            for k in 0..V {
                let [lo, hi] = ab[j & m][k].to_array();
                if ix[k][0] != u32::MAX {
                    acc[ix[k][0] as usize] = lo;
                }
                if ix[k][1] != u32::MAX {
                    acc[ix[k][1] as usize] = hi;
                }
            }
        }
    }
}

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
            out.add_shaft(cfg, bi, b, sh, path, frame, first_extra)?;
        }
        out.group_blocks();
        Ok(Some(out))
    }

    #[allow(clippy::too_many_arguments)]
    fn add_shaft(
        &mut self,
        cfg: &GearboxConfig,
        bi: usize,
        b: &Body,
        sh: &MemberShaftConfig,
        path: &str,
        frame: [[f64; 3]; 3],
        first_extra: usize,
    ) -> Result<(), ConfigError> {
        // `first_extra`: state index of the first extra coordinate of all blocks
        let line = sh.line(
            path,
            b.mass_kg,
            b.polar_inertia_kg_m2,
            b.diametral_inertia_kg_m2,
        )?;
        let mut mats: ShaftMatrices = line.assemble();
        let gear = line.station_nodes[sh.gear_station];
        // bearing cross-coupling (support frame → global: R [[0, kxy], [kyx, 0]] Rᵀ)
        let mut bearing_dofs: Vec<usize> = Vec::new();
        for bc in &sh.bearings {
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
        let n_full = mats.mass.nrows();
        let og = 6 * gear;
        let mut boundary: Vec<usize> = (og..og + 6).collect();
        let (red, modal_hz) = match self.fidelity {
            Fidelity::FlexibleReduced => {
                boundary.extend(&bearing_dofs);
                let cb = CraigBampton::new(
                    &mats,
                    &boundary,
                    ModeSelection::BelowHz(cfg.model.cutoff_frequency_hz),
                )
                .map_err(|e| shaft_error(path, e))?;
                (cb.clone(), cb.modal_frequencies_hz)
            }
            _ => {
                boundary.extend((0..n_full).filter(|d| !(og..og + 6).contains(d)));
                let cb = CraigBampton::new(&mats, &boundary, ModeSelection::Count(0))
                    .map_err(|e| shaft_error(path, e))?;
                (cb, Vec::new())
            }
        };
        let nb = boundary.len();
        let n = red.reduced_dof_count();
        let r = &red.matrices;
        let name = format!("{}_shaft", b.name);
        let mut idx = Vec::with_capacity(n);
        let mut torsion = vec![false; n];
        let diag_mass = r.mass.diagonal();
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
                body: bi,
                dof,
                mass: diag_mass[c],
            });
        }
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
        let prefix = match b.kind {
            BodyKind::Planet(_) => format!("{}_", b.name),
            _ => String::new(),
        };
        for bc in &sh.bearings {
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
        let spin_idx = (6..n).filter(|&c| torsion[c]).map(|c| idx[c]).collect();
        self.blocks.push(FlexBlock {
            body: bi,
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
mod tests {
    use super::*;
    use crate::Model;
    use crate::model::{Healthy, MeshOutputs, NominalPoint};
    use nalgebra::DVector;
    use rand::{RngExt, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn model(fidelity: &str) -> Model {
        let mut c = GearboxConfig::embedded_default();
        c.set_path("model.fidelity", fidelity).unwrap();
        Model::from_config(&c).unwrap()
    }

    /// A random state of physical size: displacements ~1e-5 m, velocities ~1e-2 m/s, forces
    /// ~1e3 N (rotations, rates and moments alike).
    fn random_state(n: usize, seed: u64) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut r =
            |s: f64| -> Vec<f64> { (0..n).map(|_| s * rng.random_range(-1.0..1.0)).collect() };
        (r(1e-5), r(1e-2), r(1e3))
    }

    /// Largest `|a − b|` relative to the largest `|b|` over each block's coordinates of one
    /// DOF type (translations and rotations apart).
    fn block_error(f: &FlexBlocks, a: &[f64], b: &[f64]) -> f64 {
        let mut worst: f64 = 0.0;
        for blk in &f.blocks {
            let ix: Vec<usize> = blk.idx.iter().map(|&i| i as usize).collect();
            let scale = ix.iter().map(|&i| b[i].abs()).fold(0.0, f64::max);
            for &i in &ix {
                worst = worst.max((a[i] - b[i]).abs() / scale);
            }
        }
        worst
    }

    #[test]
    fn lane_groups_equal_the_blockwise_evaluation() {
        // the SIMD lane groups against the scalar block-by-block formulation (sparse rows,
        // triangular solves, the folded bearings as separate support rows): the same
        // arithmetic up to the grouping of the sums, so round-off only
        for fid in ["flexible_reduced", "flexible_full"] {
            let m = model(fid);
            let f = m.flex().unwrap();
            assert!(!f.folded.is_empty(), "{fid}: the bearings are folded");
            for seed in 0..3 {
                let (q, v, acc) = random_state(m.dof_count(), seed);
                let (mut a1, mut a2) = (acc.clone(), acc.clone());
                f.apply(942.48, 12.5, &q, &v, &mut a1);
                f.apply_blockwise(942.48, 12.5, &q, &v, &mut a2);
                let e = block_error(f, &a1, &a2);
                eprintln!("{fid} seed {seed}: lane groups vs blockwise {e:e}");
                assert!(e < 1e-12, "{fid} seed {seed}: {e:e}");
                // coordinates outside the blocks are untouched
                let inside: Vec<bool> = (0..q.len())
                    .map(|i| f.blocks.iter().any(|b| b.idx.contains(&(i as u32))))
                    .collect();
                for i in 0..q.len() {
                    if !inside[i] {
                        assert_eq!(a1[i], acc[i]);
                    }
                }
            }
        }
    }

    #[test]
    fn block_evaluation_equals_the_dense_element_form() {
        // each block: a = M⁻¹ (f − (K + K_b) q − (C + C_b + Ω G) q̇) − θ̈_nominal on the
        // shaft's torsion coordinates, with dense matrices and an LU solve (nalgebra)
        for fid in ["flexible_reduced", "flexible_full"] {
            let m = model(fid);
            let f = m.flex().unwrap();
            let (w, al) = (942.48, 12.5);
            let (q, v, acc) = random_state(m.dof_count(), 11);
            let mut a = acc.clone();
            f.apply(w, al, &q, &v, &mut a);
            let mut reference = acc.clone();
            for b in &f.blocks {
                let pick =
                    |x: &[f64]| DVector::from_iterator(b.n, b.idx.iter().map(|&i| x[i as usize]));
                let (qb, vb, fb) = (pick(&q), pick(&v), pick(&acc));
                let k = &b.stiffness + &b.support_stiffness;
                let d = &b.damping + &b.support_damping + &b.gyroscopic * (b.speed_ratio * w);
                let rhs = fb - k * qb - d * vb;
                let ab = b.mass.clone().lu().solve(&rhs).unwrap();
                for (c, &i) in b.idx.iter().enumerate() {
                    reference[i as usize] = ab[c];
                }
                for &i in &b.spin_idx {
                    reference[i as usize] -= b.speed_ratio * al;
                }
            }
            let e = block_error(f, &a, &reference);
            eprintln!("{fid}: lane groups vs dense element form {e:e}");
            assert!(e < 1e-10, "{fid}: {e:e}");
        }
    }

    #[test]
    fn model_accelerations_equal_the_assembled_equations_of_motion() {
        // the engine's right-hand side with the bearings folded into the blocks against
        // M q̈ = f_ext + f_mesh − Σ_supports (k r rᵀ q + c r rᵀ q̇) − Σ_blocks (K q + (C + Ω G) q̇)
        // assembled densely (full mass matrix, LU solve): no support counted twice or lost.
        // Also an unreduced ring of 12 elements (78 coordinates > LANE_CAP): that block is
        // evaluated on its own and its bearings stay in the support matrix.
        let reduced = model("flexible_reduced");
        let mut c = GearboxConfig::embedded_default();
        c.set_path("model.fidelity", "flexible_full").unwrap();
        c.set_path("model.shafts.ring.segments.0.subdivisions", "12")
            .unwrap();
        let fine = Model::from_config(&c).unwrap();
        let fb = fine.flex().unwrap();
        assert_eq!(fb.single.len(), 1, "the fine ring is evaluated on its own");
        assert!(fb.blocks[fb.single[0]].n > LANE_CAP);
        for m in [reduced, fine] {
            check_against_assembled(&m);
        }
    }

    fn check_against_assembled(m: &Model) {
        let f = m.flex().unwrap();
        let n = m.dof_count();
        let w = 942.48;
        let mut exc = m.new_excitation();
        let at = NominalPoint {
            time_s: 0.0,
            sun_speed_rad_s: w,
            sun_accel_rad_s2: 0.0,
            load_torque_n_m: 9840.0,
            mesh_angle_rad: 0.3,
        };
        m.excitation_into(&mut exc, &at, &vec![0.0; m.bodies().len()], &Healthy);
        // the static equilibrium at rated load (meshes in contact) plus a random disturbance
        let q0 = m.static_equilibrium(9840.0, w).unwrap();
        let (mut q, mut v, _) = random_state(n, 5);
        for (x, x0) in q.iter_mut().zip(q0.iter()) {
            *x = x0 + 1e-3 * *x;
        }
        for x in v.iter_mut() {
            *x *= 1e-2;
        }
        let mut out = MeshOutputs::new(m.meshes().len());
        let mut acc = vec![0.0; n];
        m.accelerations(&exc, &q, &v, &mut acc, &mut out);
        let mut fv = DVector::from_column_slice(&exc.dof_force);
        let mut mesh = vec![0.0; n];
        let mut out2 = MeshOutputs::new(m.meshes().len());
        m.add_mesh_forces(&exc, &q, &v, &mut mesh, &mut out2);
        fv += DVector::from_column_slice(&mesh);
        for s in m.support_rows() {
            let r = &s.row;
            let (mut dq, mut dv) = (0.0, 0.0);
            for a in 0..r.len {
                dq += r.coef[a] * q[r.idx[a] as usize];
                dv += r.coef[a] * v[r.idx[a] as usize];
            }
            for a in 0..r.len {
                fv[r.idx[a] as usize] -= r.coef[a] * (s.stiffness * dq + s.damping * dv);
            }
        }
        for b in &f.blocks {
            let d = &b.damping + &b.gyroscopic * (b.speed_ratio * w);
            for (i, &a) in b.idx.iter().enumerate() {
                for (j, &c) in b.idx.iter().enumerate() {
                    fv[a as usize] -=
                        b.stiffness[(i, j)] * q[c as usize] + d[(i, j)] * v[c as usize];
                }
            }
        }
        let reference = m.mass_matrix().lu().solve(&fv).unwrap();
        let e = block_error(f, &acc, reference.as_slice());
        eprintln!("engine vs assembled equations of motion: {e:e}");
        assert!(e < 1e-10, "{e:e}");
        assert!(
            (0..n).all(|i| f.blocks.iter().any(|b| b.idx.contains(&(i as u32)))),
            "every DOF is in a block (star arrangement, all members flexible)"
        );
        assert!(out.force_n.iter().any(|&x| x > 0.0), "meshes in contact");
    }
}
