//! The evaluation kernels of the flexible blocks: the sparse rows of a block ([`Csr`]), the
//! block-by-block solve ([`FlexBlock::solve_with`]) and the SIMD lane groups ([`LaneGroup`])
//! that evaluate several identical blocks in one pass.

use nalgebra::DMatrix;
use wide::f64x2;

use super::{FlexBlock, LANE_CAP};

/// Compressed sparse rows of a block matrix (entries below `1e-13 · max|x|` dropped: the
/// shaft's plane, axial and torsion groups do not couple except through `G`).
#[derive(Debug, Clone, Default)]
pub(super) struct Csr<const W: usize> {
    ptr: Vec<u32>,
    col: Vec<u32>,
    val: Vec<[f64; W]>,
}

impl<const W: usize> Csr<W> {
    /// From `W` dense matrices over the same pattern, `keep(i, j)` selecting the region.
    pub(super) fn new(mats: [&DMatrix<f64>; W], keep: impl Fn(usize, usize) -> bool) -> Self {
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
    pub(super) fn pattern(&self) -> (&[u32], &[u32]) {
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
    pub(super) fn solve_with(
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
    pub(super) fn lane_rows(&self) -> (Csr<2>, Csr<1>) {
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
pub(super) struct LaneGroup {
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
    pub(super) fn new(
        blocks: &[FlexBlock],
        rows: &[(Csr<2>, Csr<1>)],
        members: &[usize],
    ) -> LaneGroup {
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
    pub(super) fn apply(&self, w: f64, q: &[f64], v: &[f64], acc: &mut [f64]) {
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
