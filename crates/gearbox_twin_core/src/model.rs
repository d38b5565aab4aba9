//! System assembly: bodies, DOF map, mesh and support elements, and the equations of motion.
//!
//! See `docs/model.md` for the derivation. In short, every body `B` has up to six DOFs
//! `q_B = [x, y, z, rx, ry, rz]` (translations of its centre and small rotations, in the
//! carrier frame; `rz` is the vibratory spin about the nominal rigid-body rotation). Every
//! elastic element (mesh, bearing, shaft) is a spring along a direction `d` between two
//! material points; its deflection is a linear functional of the state,
//! `δ = Σ_B s_B [d·u_B + (r_B × d)·θ_B]`, stored as a sparse [`Row`]. The equations of
//! motion are `M q̈ + G(Ω) q̇ + Σ_supports (k r rᵀ q + c r rᵀ q̇) + Σ_meshes F_m r_m = f(t)`.
//!
//! The model is immutable after construction; the mutable state lives in
//! [`crate::simulation::Simulation`].

use nalgebra::{DMatrix, DVector};
use std::f64::consts::PI;
use wide::f64x2;

use crate::config::{ConfigError, Dof, GearType, GearboxConfig, SupportConfig};
use crate::geometry::{Arrangement, GearSetGeometry, GearSetSpec, SpeedRatios};
use crate::mesh::{ContactState, HarmonicBasis, MAX_HARMONICS, PhasedSeries, backlash};

/// Largest number of state entries one element couples (two bodies × six DOFs).
pub const ROW_CAPACITY: usize = 12;

/// A sparse linear functional of the DOF vector: `value = Σ coef[i] · q[idx[i]]`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Row {
    /// Number of used entries.
    pub len: usize,
    /// DOF indices.
    pub idx: [u32; ROW_CAPACITY],
    /// Coefficients (m/m or m/rad).
    pub coef: [f64; ROW_CAPACITY],
}

impl Default for Row {
    fn default() -> Self {
        Row {
            len: 0,
            idx: [0; ROW_CAPACITY],
            coef: [0.0; ROW_CAPACITY],
        }
    }
}

impl Row {
    /// `Σ coef · x[idx]`.
    #[inline(always)]
    pub fn dot(&self, x: &[f64]) -> f64 {
        let mut s = 0.0;
        for (c, &i) in self.coef[..self.len].iter().zip(&self.idx[..self.len]) {
            s += c * x[i as usize];
        }
        s
    }

    /// `(Σ coef · x[idx], Σ coef · y[idx])` in one pass.
    #[inline(always)]
    pub fn dot2(&self, x: &[f64], y: &[f64]) -> (f64, f64) {
        let (mut sx, mut sy) = (0.0, 0.0);
        for (c, &i) in self.coef[..self.len].iter().zip(&self.idx[..self.len]) {
            sx += c * x[i as usize];
            sy += c * y[i as usize];
        }
        (sx, sy)
    }

    /// `y[idx] += a · coef`.
    #[inline(always)]
    pub fn scatter(&self, a: f64, y: &mut [f64]) {
        for (c, &i) in self.coef[..self.len].iter().zip(&self.idx[..self.len]) {
            y[i as usize] += a * c;
        }
    }

    fn add(&mut self, idx: usize, coef: f64) {
        if coef == 0.0 {
            return;
        }
        for i in 0..self.len {
            if self.idx[i] as usize == idx {
                self.coef[i] += coef;
                return;
            }
        }
        assert!(self.len < ROW_CAPACITY, "row capacity exceeded");
        self.idx[self.len] = idx as u32;
        self.coef[self.len] = coef;
        self.len += 1;
    }
}

/// Width of one contiguous window of a [`SegmentRow`].
pub const SEGMENT_WIDTH: usize = 6;

/// A [`Row`] stored as two contiguous windows of [`SEGMENT_WIDTH`] state entries each
/// (zero-padded), so that its products are fixed-length and vectorize. Every element couples
/// at most two bodies and a body's DOFs are contiguous in the state, so two windows always
/// hold a row of a state with at least [`SEGMENT_WIDTH`] entries (shorter states are padded
/// by [`Model::accelerations`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SegmentRow {
    /// First state index of each window.
    pub start: [usize; 2],
    /// Coefficients of each window.
    pub coef: [[f64; SEGMENT_WIDTH]; 2],
}

impl SegmentRow {
    /// The windows of `row` for a state of `n ≥ SEGMENT_WIDTH` entries (`None` if they do not fit).
    pub fn new(row: &Row, n: usize) -> Option<SegmentRow> {
        if n < SEGMENT_WIDTH {
            return None;
        }
        let mut s = SegmentRow {
            start: [0; 2],
            coef: [[0.0; SEGMENT_WIDTH]; 2],
        };
        let mut placed = [false; ROW_CAPACITY];
        for w in 0..2 {
            let Some(lo) = (0..row.len)
                .filter(|&e| !placed[e])
                .map(|e| row.idx[e] as usize)
                .min()
            else {
                s.start[w] = s.start[0];
                continue;
            };
            s.start[w] = lo.min(n - SEGMENT_WIDTH);
            for (e, done) in placed[..row.len].iter_mut().enumerate() {
                let i = row.idx[e] as usize;
                if !*done && i >= s.start[w] && i < s.start[w] + SEGMENT_WIDTH {
                    s.coef[w][i - s.start[w]] = row.coef[e];
                    *done = true;
                }
            }
        }
        placed[..row.len].iter().all(|&p| p).then_some(s)
    }

    /// One past the last state index the windows cover.
    #[inline(always)]
    pub fn end(&self) -> usize {
        self.start[0].max(self.start[1]) + SEGMENT_WIDTH
    }

    /// `(r · q, r · v)`, two lanes at a time.
    #[inline(always)]
    pub fn dot2(&self, q: &[f64], v: &[f64]) -> (f64, f64) {
        assert!(
            self.end() <= q.len().min(v.len()),
            "window inside the state"
        );
        // SAFETY: both windows end at or before `self.end()`, checked against both lengths.
        unsafe { self.dot2_unchecked(q, v) }
    }

    /// `y += a · r`, two lanes at a time.
    #[inline(always)]
    pub fn scatter(&self, a: f64, y: &mut [f64]) {
        assert!(self.end() <= y.len(), "window inside the state");
        // SAFETY: both windows end at or before `self.end() <= y.len()`.
        unsafe { self.scatter_unchecked(a, y) }
    }

    /// `[(r · q, r · v), (o · q, o · v)]` of this row `r` and a row `o` on the same windows,
    /// in one pass over the state.
    #[inline(always)]
    pub fn dot2_pair(&self, o: &SegmentRow, q: &[f64], v: &[f64]) -> [(f64, f64); 2] {
        assert_eq!(self.start, o.start, "rows on the same windows");
        assert!(
            self.end() <= q.len().min(v.len()),
            "window inside the state"
        );
        // SAFETY: same windows, ending at or before both lengths (checked above).
        unsafe { self.dot2_pair_unchecked(o, q, v) }
    }

    /// `y += a · r + b · o` for this row `r` and a row `o` on the same windows.
    #[inline(always)]
    pub fn scatter_pair(&self, a: f64, o: &SegmentRow, b: f64, y: &mut [f64]) {
        assert_eq!(self.start, o.start, "rows on the same windows");
        assert!(self.end() <= y.len(), "window inside the state");
        // SAFETY: same windows, ending at or before `y.len()` (checked above).
        unsafe { self.scatter_pair_unchecked(a, o, b, y) }
    }

    /// [`SegmentRow::dot2`] without the bounds check.
    ///
    /// # Safety
    /// `self.end() <= q.len()` and `self.end() <= v.len()`.
    #[inline(always)]
    unsafe fn dot2_unchecked(&self, q: &[f64], v: &[f64]) -> (f64, f64) {
        let [a, b] = self.start;
        // SAFETY: the caller guarantees both windows lie inside `q` and `v`.
        let (qa, qb, va, vb) = unsafe { (window(q, a), window(q, b), window(v, a), window(v, b)) };
        let [ca, cb] = &self.coef;
        let mut sq = f64x2::ZERO;
        let mut sv = f64x2::ZERO;
        for k in [0, 2, 4] {
            let (cak, cbk) = (lanes(ca, k), lanes(cb, k));
            sq += cak * lanes(qa, k) + cbk * lanes(qb, k);
            sv += cak * lanes(va, k) + cbk * lanes(vb, k);
        }
        (sq.reduce_add(), sv.reduce_add())
    }

    /// [`SegmentRow::scatter`] without the bounds check.
    ///
    /// # Safety
    /// `self.end() <= y.len()`.
    #[inline(always)]
    unsafe fn scatter_unchecked(&self, a: f64, y: &mut [f64]) {
        let a2 = f64x2::splat(a);
        for (&s, c) in self.start.iter().zip(&self.coef) {
            // SAFETY: the caller guarantees the window lies inside `y`.
            let yw = unsafe { window_mut(y, s) };
            for k in [0, 2, 4] {
                let r = (lanes(yw, k) + a2 * lanes(c, k)).to_array();
                yw[k] = r[0];
                yw[k + 1] = r[1];
            }
        }
    }

    /// [`SegmentRow::dot2_pair`] without the checks.
    ///
    /// # Safety
    /// `self.start == o.start`, `self.end() <= q.len()` and `self.end() <= v.len()`.
    #[inline(always)]
    unsafe fn dot2_pair_unchecked(&self, o: &SegmentRow, q: &[f64], v: &[f64]) -> [(f64, f64); 2] {
        debug_assert_eq!(self.start, o.start, "rows on the same windows");
        let [a, b] = self.start;
        // SAFETY: the caller guarantees both windows lie inside `q` and `v`.
        let (qa, qb, va, vb) = unsafe { (window(q, a), window(q, b), window(v, a), window(v, b)) };
        let ([ra, rb], [oa, ob]) = (&self.coef, &o.coef);
        let mut s = [f64x2::ZERO; 4];
        for k in [0, 2, 4] {
            let (xa, xb, ya, yb) = (lanes(qa, k), lanes(qb, k), lanes(va, k), lanes(vb, k));
            let (rak, rbk, oak, obk) = (lanes(ra, k), lanes(rb, k), lanes(oa, k), lanes(ob, k));
            s[0] += rak * xa + rbk * xb;
            s[1] += rak * ya + rbk * yb;
            s[2] += oak * xa + obk * xb;
            s[3] += oak * ya + obk * yb;
        }
        [
            (s[0].reduce_add(), s[1].reduce_add()),
            (s[2].reduce_add(), s[3].reduce_add()),
        ]
    }

    /// [`SegmentRow::scatter_pair`] without the checks.
    ///
    /// # Safety
    /// `self.start == o.start` and `self.end() <= y.len()`.
    #[inline(always)]
    unsafe fn scatter_pair_unchecked(&self, a: f64, o: &SegmentRow, b: f64, y: &mut [f64]) {
        debug_assert_eq!(self.start, o.start, "rows on the same windows");
        let (a2, b2) = (f64x2::splat(a), f64x2::splat(b));
        for ((&s, c), d) in self.start.iter().zip(&self.coef).zip(&o.coef) {
            // SAFETY: the caller guarantees the window lies inside `y`.
            let yw = unsafe { window_mut(y, s) };
            for k in [0, 2, 4] {
                let r = (lanes(yw, k) + (a2 * lanes(c, k) + b2 * lanes(d, k))).to_array();
                yw[k] = r[0];
                yw[k + 1] = r[1];
            }
        }
    }
}

/// The window of `x` that starts at `s`.
///
/// # Safety
/// `s + SEGMENT_WIDTH <= x.len()`.
#[inline(always)]
unsafe fn window(x: &[f64], s: usize) -> &[f64; SEGMENT_WIDTH] {
    debug_assert!(s + SEGMENT_WIDTH <= x.len());
    // SAFETY: the caller guarantees the SEGMENT_WIDTH entries from `s` lie inside `x`;
    // `[f64; N]` has the layout of N consecutive `f64`.
    unsafe { &*(x.as_ptr().add(s) as *const [f64; SEGMENT_WIDTH]) }
}

/// The mutable window of `x` that starts at `s`.
///
/// # Safety
/// `s + SEGMENT_WIDTH <= x.len()`.
#[inline(always)]
unsafe fn window_mut(x: &mut [f64], s: usize) -> &mut [f64; SEGMENT_WIDTH] {
    debug_assert!(s + SEGMENT_WIDTH <= x.len());
    // SAFETY: as in `window`; the borrow of `x` is exclusive.
    unsafe { &mut *(x.as_mut_ptr().add(s) as *mut [f64; SEGMENT_WIDTH]) }
}

/// Entries `k, k + 1` of a window as one vector.
#[inline(always)]
fn lanes(x: &[f64; SEGMENT_WIDTH], k: usize) -> f64x2 {
    f64x2::new([x[k], x[k + 1]])
}

/// The linear supports `Σ (k r rᵀ q + c r rᵀ q̇)` assembled once into `K` and `C`. Both are
/// symmetric by construction (sums of `k r rᵀ`), so they are stored as their diagonals
/// (contiguous, applied two lanes at a time) and their upper-triangle off-diagonal entries,
/// each applied to both `(i, j)` and `(j, i)`. This holds for any set of support rows (a
/// support between two bodies only adds off-diagonal entries); no block structure is assumed.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct SupportMatrix {
    /// Number of state entries the matrices act on.
    n: usize,
    /// Diagonal of K [N/m, N m/rad].
    stiffness_diagonal: Vec<f64>,
    /// Diagonal of C [N s/m, N m s/rad].
    damping_diagonal: Vec<f64>,
    /// Off-diagonal entries `K_ij = K_ji`, `C_ij = C_ji` with `i < j < n`, by row (private:
    /// [`SupportMatrix::apply_negative_from`] relies on the bounds).
    pairs: Vec<SupportPair>,
}

/// One off-diagonal entry pair of a [`SupportMatrix`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SupportPair {
    /// Row (the smaller index).
    pub i: u32,
    /// Column (the larger index).
    pub j: u32,
    /// `K_ij = K_ji` [N/m, N/rad, N m/m, N m/rad].
    pub stiffness: f64,
    /// `C_ij = C_ji`.
    pub damping: f64,
}

impl SupportMatrix {
    /// Assembles the rows (their indices below `n`).
    pub fn new(rows: &[SupportRow], n: usize) -> SupportMatrix {
        // the upper triangle (i ≤ j) of K and C, dense during assembly
        let mut k = vec![0.0; n * n];
        let mut c = vec![0.0; n * n];
        for s in rows {
            let r = &s.row;
            for a in 0..r.len {
                for b in 0..r.len {
                    let (i, j) = (r.idx[a] as usize, r.idx[b] as usize);
                    assert!(i < n && j < n, "support row inside the state");
                    // a row's indices are distinct (Row::add merges them): every unordered
                    // pair once
                    if i <= j {
                        k[i * n + j] += s.stiffness * r.coef[a] * r.coef[b];
                        c[i * n + j] += s.damping * r.coef[a] * r.coef[b];
                    }
                }
            }
        }
        let mut m = SupportMatrix {
            n,
            stiffness_diagonal: (0..n).map(|i| k[i * n + i]).collect(),
            damping_diagonal: (0..n).map(|i| c[i * n + i]).collect(),
            pairs: Vec::new(),
        };
        for i in 0..n {
            for j in i + 1..n {
                let ij = i * n + j;
                if k[ij] != 0.0 || c[ij] != 0.0 {
                    m.pairs.push(SupportPair {
                        i: i as u32,
                        j: j as u32,
                        stiffness: k[ij],
                        damping: c[ij],
                    });
                }
            }
        }
        m
    }

    /// Number of state entries the matrices act on.
    pub fn dim(&self) -> usize {
        self.n
    }

    /// Number of stored off-diagonal entry pairs.
    pub fn pair_count(&self) -> usize {
        self.pairs.len()
    }

    /// The dense `(K, C)` (for checks and analysis).
    pub fn dense(&self) -> (DMatrix<f64>, DMatrix<f64>) {
        let mut k = DMatrix::from_diagonal(&DVector::from_column_slice(&self.stiffness_diagonal));
        let mut c = DMatrix::from_diagonal(&DVector::from_column_slice(&self.damping_diagonal));
        for p in &self.pairs {
            let (i, j) = (p.i as usize, p.j as usize);
            k[(i, j)] = p.stiffness;
            k[(j, i)] = p.stiffness;
            c[(i, j)] = p.damping;
            c[(j, i)] = p.damping;
        }
        (k, c)
    }

    /// `f = f0 − (K q + C v)` on the first `n` entries: the copy of `f0` is fused into the
    /// pass over the diagonals.
    #[inline(always)]
    pub fn apply_negative_from(&self, f0: &[f64], q: &[f64], v: &[f64], f: &mut [f64]) {
        let n = self.n;
        let (q, v, f) = (&q[..n], &v[..n], &mut f[..n]);
        let (kd, cd) = (&self.stiffness_diagonal[..n], &self.damping_diagonal[..n]);
        let two = |x: &[f64]| f64x2::new([x[0], x[1]]);
        let tail = n - n % 2;
        let f0 = &f0[..n];
        for (((((fi, bi), qi), vi), ki), ci) in f
            .chunks_exact_mut(2)
            .zip(f0.chunks_exact(2))
            .zip(q.chunks_exact(2))
            .zip(v.chunks_exact(2))
            .zip(kd.chunks_exact(2))
            .zip(cd.chunks_exact(2))
        {
            let x = (two(bi) - (two(ki) * two(qi) + two(ci) * two(vi))).to_array();
            fi.copy_from_slice(&x);
        }
        for i in tail..n {
            f[i] = f0[i] - (kd[i] * q[i] + cd[i] * v[i]);
        }
        for p in &self.pairs {
            let (i, j) = (p.i as usize, p.j as usize);
            // SAFETY: the fields are private and set only by `SupportMatrix::new`, which
            // pushes pairs with i < j < n (its loops run i < j < n); `q`, `v`, `f` were sliced
            // to exactly `n` entries above (panicking if shorter), so both indices are in
            // bounds.
            debug_assert!(i < j && j < n);
            unsafe {
                let (qi, qj) = (*q.get_unchecked(i), *q.get_unchecked(j));
                let (vi, vj) = (*v.get_unchecked(i), *v.get_unchecked(j));
                *f.get_unchecked_mut(i) -= p.stiffness * qj + p.damping * vj;
                *f.get_unchecked_mut(j) -= p.stiffness * qi + p.damping * vi;
            }
        }
    }
}

/// The meshes' stiffness and transmission-error series as tables by harmonic order over the
/// meshes (structure of arrays): one contiguous, vectorizable pass per order evaluates every
/// mesh. Gives the values of [`PhasedSeries::eval`] bit for bit (per mesh the same
/// operations in the same order; orders above a mesh's own add zero coefficients).
#[derive(Debug, Clone, PartialEq, Default)]
struct MeshSeriesTable {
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
    fn new(meshes: &[MeshElement], order: usize) -> MeshSeriesTable {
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
    fn fill(&self, exc: &mut Excitation) {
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

/// What a body is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BodyKind {
    /// The sun gear (input).
    Sun,
    /// Planet number (0-based).
    Planet(usize),
    /// The ring gear.
    Ring,
    /// The carrier (free only in the planetary arrangement).
    Carrier,
}

/// A rigid body of the model.
#[derive(Debug, Clone, PartialEq)]
pub struct Body {
    /// Name (`sun`, `planet1`, …, `ring`, `carrier`).
    pub name: String,
    /// Kind.
    pub kind: BodyKind,
    /// Mass [kg].
    pub mass_kg: f64,
    /// Polar inertia [kg m²].
    pub polar_inertia_kg_m2: f64,
    /// Diametral inertia [kg m²].
    pub diametral_inertia_kg_m2: f64,
    /// Centre position in the carrier frame [m].
    pub centre_m: [f64; 3],
    /// State index of each of the six DOFs, `None` when held.
    pub dof_index: [Option<usize>; 6],
    /// Nominal spin speed relative to the carrier frame per unit sun speed.
    pub frame_speed_ratio: f64,
    /// Nominal absolute spin speed per unit sun speed (for gyroscopic moments).
    pub absolute_speed_ratio: f64,
    /// Unbalance m·e [kg m].
    pub unbalance_kg_m: f64,
    /// Unbalance angle in the body at t = 0 [rad].
    pub unbalance_phase_rad: f64,
    /// `(sin, cos)` of the unbalance angle.
    pub unbalance_phase_sin_cos: (f64, f64),
}

impl Body {
    /// Mass or inertia that goes with DOF `d`.
    pub fn inertia_for(&self, d: Dof) -> f64 {
        match d {
            Dof::X | Dof::Y | Dof::Z => self.mass_kg,
            Dof::Rx | Dof::Ry => self.diametral_inertia_kg_m2,
            Dof::Rz => self.polar_inertia_kg_m2,
        }
    }
}

/// Which mesh of a planet.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MeshKind {
    /// External mesh sun–planet.
    SunPlanet,
    /// Internal mesh ring–planet.
    RingPlanet,
}

/// Which helix half.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Half {
    /// Spur or single helical: one mesh.
    Single,
    /// Left half (positive z).
    Left,
    /// Right half (negative z).
    Right,
}

/// A gear mesh element.
#[derive(Debug, Clone, PartialEq)]
pub struct MeshElement {
    /// Name, e.g. `sun_planet1_left`.
    pub name: String,
    /// Sun–planet or ring–planet.
    pub kind: MeshKind,
    /// Planet index (0-based).
    pub planet: usize,
    /// Helix half.
    pub half: Half,
    /// Deflection functional along the normal line of action.
    pub row: Row,
    /// Mean stiffness k0 [N/m].
    pub mean_stiffness_n_m: f64,
    /// Relative stiffness fluctuation series (k = k0 (1 + series)).
    pub stiffness: PhasedSeries,
    /// Transmission error series [m].
    pub transmission_error: PhasedSeries,
    /// Mesh damping [N s/m].
    pub damping_n_s_m: f64,
    /// Unilateral backlash [m].
    pub backlash_m: f64,
    /// Unit normal of the line of action (force on the planet) in the carrier frame.
    pub normal: [f64; 3],
    /// Contact (pitch) point in the carrier frame [m].
    pub point_m: [f64; 3],
    /// Constant mesh phase offset γ [rad of mesh angle].
    pub phase_rad: f64,
}

/// One spring-damper direction of a support.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SupportRow {
    /// Relative displacement functional.
    pub row: Row,
    /// Stiffness [N/m or N m/rad].
    pub stiffness: f64,
    /// Damping [N s/m or N m s/rad].
    pub damping: f64,
}

/// A support (bearing, mount or shaft) with its rows.
#[derive(Debug, Clone, PartialEq)]
pub struct Support {
    /// Name, e.g. `planet1_bearing_left`.
    pub name: String,
    /// Index of the first row in [`Model::support_rows`].
    pub first_row: usize,
    /// Number of rows.
    pub row_count: usize,
    /// DOF label of each row (`x`, `y`, `z`, `rx`, `ry`, `rz`; planets' x/y are radial and
    /// tangential).
    pub row_labels: Vec<&'static str>,
}

/// The assembled model.
#[derive(Debug, Clone)]
pub struct Model {
    config: GearboxConfig,
    geometry: GearSetGeometry,
    ratios: SpeedRatios,
    bodies: Vec<Body>,
    dof_labels: Vec<String>,
    /// Inverse mass/inertia per DOF.
    inv_mass: Vec<f64>,
    mass: Vec<f64>,
    meshes: Vec<MeshElement>,
    mesh_names: Vec<String>,
    support_rows: Vec<SupportRow>,
    /// The mesh rows as contiguous windows (of a state padded to at least SEGMENT_WIDTH).
    mesh_segments: Vec<SegmentRow>,
    /// The meshes in evaluation groups `(first, pair)`: a pair (the two helix halves of a
    /// herringbone mesh) shares its windows (checked at construction).
    mesh_groups: Vec<(usize, bool)>,
    /// One past the last state index any mesh window covers (≤ the padded state length).
    mesh_window_end: usize,
    /// The meshes' time-varying series by harmonic order (structure of arrays, see
    /// [`MeshSeriesTable`]).
    mesh_series: MeshSeriesTable,
    /// The support rows assembled into K and C.
    support_matrix: SupportMatrix,
    supports: Vec<Support>,
    support_names: Vec<String>,
    body_names: Vec<String>,
    planet_names: Vec<String>,
    /// (tilt x index, tilt y index, I_p, absolute speed ratio) for gyroscopic coupling.
    gyro: Vec<(usize, usize, f64, f64)>,
    /// (x index, y index) pairs for carrier-frame Coriolis/centripetal terms.
    frame_xy: Vec<(usize, usize)>,
    /// Spin DOF index and frame ratio per body (for nominal inertial torque, joint states).
    spin: Vec<(Option<usize>, f64)>,
    output_spin: Option<usize>,
    output_sign: f64,
    max_order: usize,
    vibration_channels: Vec<(String, String, usize)>,
    vibration_names: Vec<String>,
    vibration_frames: Vec<String>,
    vibration_units: Vec<String>,
    faults: crate::faults::FaultSet,
    /// Flexible shaft blocks (`model.fidelity` flexible), see [`crate::flex`].
    flex: Option<crate::flex::FlexBlocks>,
    /// Mesh mobilities `W_ij = r_i M⁻¹ r_jᵀ` (row-major, meshes × meshes) of a model with a
    /// diagonal mass matrix (empty with flexible shafts); see [`Model::mesh_mobility`].
    mesh_mobility: Vec<f64>,
}

/// Time-only excitation at one instant: nominal kinematics, loads, mesh-angle basis.
#[derive(Debug, Clone, PartialEq)]
pub struct Excitation {
    /// Time [s].
    pub time_s: f64,
    /// Nominal sun speed [rad/s].
    pub sun_speed_rad_s: f64,
    /// Nominal sun acceleration [rad/s²].
    pub sun_accel_rad_s2: f64,
    /// Load torque [N m].
    pub load_torque_n_m: f64,
    /// Mesh angle Φ (wrapped) [rad].
    pub mesh_angle_rad: f64,
    /// sin/cos of jΦ.
    pub basis: HarmonicBasis,
    /// Nominal spin angle of each body relative to the carrier frame (wrapped) [rad].
    pub body_angle_rad: Vec<f64>,
    /// Unbalance force of each body in the frame `[f_x, f_y]` [N] (see [`Model::fill_time_terms`]).
    pub unbalance_force_n: Vec<[f64; 2]>,
    /// Per-mesh multiplicative stiffness factor (1 = healthy); set by fault models.
    pub mesh_stiffness_factor: Vec<f64>,
    /// Per-mesh additional transmission error [m] (0 = healthy); set by fault models.
    pub mesh_extra_te_m: Vec<f64>,
    /// Per-mesh backlash change [m] (0 = healthy); set by fault models.
    pub mesh_backlash_change_m: Vec<f64>,
    /// Extra generalized force per DOF [N, N m] (fault unbalance); used only when
    /// `extra_force_active`.
    pub dof_extra_force: Vec<f64>,
    /// Whether `dof_extra_force` holds anything.
    pub extra_force_active: bool,
    /// Mesh stiffness k(t) of each mesh, faults included [N/m] (derived by
    /// [`Model::fill_time_terms`]).
    pub mesh_stiffness_n_m: Vec<f64>,
    /// Transmission error e(t) of each mesh, faults included [m] (derived).
    pub mesh_transmission_error_m: Vec<f64>,
    /// Backlash of each mesh, faults included [m] (derived).
    pub mesh_backlash_m: Vec<f64>,
    /// Time-only generalized force per DOF: load torque, unbalance and fault forces
    /// [N, N m] (derived).
    pub dof_force: Vec<f64>,
}

/// Mesh contact branch: no force (teeth apart, or in flank contact with the force clipped
/// at zero).
pub const MESH_BRANCH_OFF: u8 = 0;
/// Mesh contact branch: compressive force on the drive flank.
pub const MESH_BRANCH_DRIVE: u8 = 1;
/// Mesh contact branch: compressive force on the back flank.
pub const MESH_BRANCH_BACK: u8 = 2;

/// The contact branch of a mesh from its (natural) force: [`MESH_BRANCH_DRIVE`] when
/// positive, [`MESH_BRANCH_BACK`] when negative, [`MESH_BRANCH_OFF`] when zero.
#[inline(always)]
pub fn mesh_branch(force_n: f64) -> u8 {
    (force_n > 0.0) as u8 | (((force_n < 0.0) as u8) << 1)
}

/// Per-evaluation mesh quantities written by [`Model::accelerations`].
#[derive(Debug, Clone, PartialEq, Default)]
pub struct MeshOutputs {
    /// Normal mesh force [N] (positive on the drive flank).
    pub force_n: Vec<f64>,
    /// Deflection δ including transmission error [m].
    pub deflection_m: Vec<f64>,
    /// Instantaneous stiffness k(t) [N/m].
    pub stiffness_n_m: Vec<f64>,
    /// Contact state.
    pub contact: Vec<ContactState>,
}

impl MeshOutputs {
    /// Buffers for `n` meshes.
    pub fn new(n: usize) -> Self {
        MeshOutputs {
            force_n: vec![0.0; n],
            deflection_m: vec![0.0; n],
            stiffness_n_m: vec![0.0; n],
            contact: vec![ContactState::Separated; n],
        }
    }
}

fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

impl Model {
    /// Builds the model from a config (validated here again).
    pub fn new(config: &GearboxConfig) -> Result<Model, ConfigError> {
        config.validate()?;
        let g = &config.gears;
        let n_planets = g.planet_angles_deg.len();
        let spur = g.gear_type == GearType::Spur;
        let spec = GearSetSpec {
            sun_teeth: g.sun_teeth,
            planet_teeth: g.planet_teeth,
            ring_teeth: g.ring_teeth,
            normal_module_m: g.normal_module_m,
            normal_pressure_angle_rad: g.normal_pressure_angle_deg.to_radians(),
            helix_angle_rad: if spur {
                0.0
            } else {
                g.helix_angle_deg.to_radians()
            },
            face_width_m: g.face_width_m,
            addendum_coefficient: g.addendum_coefficient,
        };
        let geo = GearSetGeometry::new(&spec);
        for (p, eps) in [
            ("sun_planet", geo.contact_ratio_sun_planet),
            ("ring_planet", geo.contact_ratio_ring_planet),
        ] {
            if !(eps.is_finite() && eps >= 1.0) {
                return Err(ConfigError::Invalid {
                    path: "gears".into(),
                    value: format!("{p} transverse contact ratio {eps:.3}"),
                    rule: "must be >= 1 for continuous meshing".into(),
                });
            }
        }
        let ratios = SpeedRatios::new(g.arrangement, g.sun_teeth, g.planet_teeth, g.ring_teeth);
        let star = g.arrangement == Arrangement::Star;

        // ---- bodies and DOF map -------------------------------------------------------
        let global_dofs = config.bodies.dof_set.dofs();
        let u = &config.unbalance;
        let g_m_s = u.balance_grade_mm_s * 1e-3;
        let w_max = u.max_sun_speed_rpm * PI / 30.0;
        let unb = |b: &crate::config::BodyUnbalance, mass: f64, ratio: f64| -> f64 {
            b.mass_eccentricity_kg_m.unwrap_or_else(|| {
                let w = (w_max * ratio).abs();
                if w > 0.0 {
                    b.multiple_of_permissible * mass * g_m_s / w
                } else {
                    0.0
                }
            })
        };
        let mut bodies = Vec::new();
        let mk = |name: String,
                  kind: BodyKind,
                  bc: &crate::config::BodyConfig,
                  centre: [f64; 3],
                  frame_ratio: f64,
                  abs_ratio: f64,
                  unbalance: f64,
                  phase: f64| Body {
            name,
            kind,
            mass_kg: bc.mass_kg,
            polar_inertia_kg_m2: bc.polar_inertia_kg_m2,
            diametral_inertia_kg_m2: bc.diametral_inertia_kg_m2,
            centre_m: centre,
            dof_index: [None; 6],
            frame_speed_ratio: frame_ratio,
            absolute_speed_ratio: abs_ratio,
            unbalance_kg_m: unbalance,
            unbalance_phase_rad: phase,
            unbalance_phase_sin_cos: phase.sin_cos(),
        };
        let bc = &config.bodies;
        bodies.push(mk(
            "sun".into(),
            BodyKind::Sun,
            &bc.sun,
            [0.0; 3],
            ratios.sun - ratios.carrier,
            ratios.sun,
            unb(&u.sun, bc.sun.mass_kg, ratios.sun),
            u.sun.phase_deg.to_radians(),
        ));
        let a = geo.centre_distance_m;
        for (i, ang) in g.planet_angles_deg.iter().enumerate() {
            let psi = ang.to_radians();
            bodies.push(mk(
                format!("planet{}", i + 1),
                BodyKind::Planet(i),
                &bc.planet,
                [a * psi.cos(), a * psi.sin(), 0.0],
                ratios.planet,
                ratios.planet + ratios.carrier,
                unb(&u.planets[i], bc.planet.mass_kg, ratios.planet),
                u.planets[i].phase_deg.to_radians(),
            ));
        }
        bodies.push(mk(
            "ring".into(),
            BodyKind::Ring,
            &bc.ring,
            [0.0; 3],
            ratios.ring - ratios.carrier,
            ratios.ring,
            unb(&u.ring, bc.ring.mass_kg, ratios.ring),
            u.ring.phase_deg.to_radians(),
        ));
        if !star {
            bodies.push(mk(
                "carrier".into(),
                BodyKind::Carrier,
                &bc.carrier,
                [0.0; 3],
                0.0,
                ratios.carrier,
                0.0,
                0.0,
            ));
        }
        let mut dof_labels = Vec::new();
        let mut mass = Vec::new();
        for b in bodies.iter_mut() {
            let cfg_dofs = match b.kind {
                BodyKind::Sun => &bc.sun.dofs,
                BodyKind::Planet(_) => &bc.planet.dofs,
                BodyKind::Ring => &bc.ring.dofs,
                BodyKind::Carrier => &bc.carrier.dofs,
            };
            let mut active = cfg_dofs.clone().unwrap_or_else(|| global_dofs.clone());
            // the held member of a planetary arrangement (the ring) does not turn
            if !star && b.kind == BodyKind::Ring {
                active.retain(|d| *d != Dof::Rz);
            }
            for d in Dof::ALL {
                if active.contains(&d) {
                    b.dof_index[d.index()] = Some(mass.len());
                    dof_labels.push(format!("{}.{}", b.name, d.name()));
                    mass.push(b.inertia_for(d));
                }
            }
        }
        let n_dof = mass.len();
        if n_dof == 0 {
            return Err(ConfigError::Invalid {
                path: "bodies.dof_set".into(),
                value: "no DOF".into(),
                rule: "the model needs at least one DOF".into(),
            });
        }
        // flexible shafts (crate::flex): extra coordinates after all bodies' DOFs
        let mut flex = crate::flex::FlexBlocks::build(config, &bodies, mass.len())?;
        if let Some(f) = &flex {
            for e in &f.extra {
                dof_labels.push(e.label.clone());
                mass.push(e.mass);
            }
        }
        let body_index = |k: BodyKind| bodies.iter().position(|b| b.kind == k);
        let sun_i = body_index(BodyKind::Sun).expect("sun");
        let ring_i = body_index(BodyKind::Ring).expect("ring");
        let carrier_i = body_index(BodyKind::Carrier);

        // Adds the displacement of material point `p` of body `bi` along `d` (times `sign`).
        let add_point = |row: &mut Row, bi: usize, p: [f64; 3], d: [f64; 3], sign: f64| {
            let b = &bodies[bi];
            let r = sub(p, b.centre_m);
            let m = cross(r, d);
            for (k, coef) in [d[0], d[1], d[2], m[0], m[1], m[2]].into_iter().enumerate() {
                if let Some(ix) = b.dof_index[k] {
                    row.add(ix, sign * coef);
                }
            }
        };
        // Adds rotation of body `bi` about axis `d` (times `sign`).
        let add_rotation = |row: &mut Row, bi: usize, d: [f64; 3], sign: f64| {
            let b = &bodies[bi];
            for (k, coef) in d.iter().enumerate() {
                if let Some(ix) = b.dof_index[3 + k] {
                    row.add(ix, sign * coef);
                }
            }
        };

        // ---- meshes ---------------------------------------------------------------------
        let alpha = geo.transverse_pressure_angle_rad;
        let beta_b = geo.base_helix_angle_rad;
        let (cb, sb) = (beta_b.cos(), beta_b.sin());
        let halves: Vec<(Half, f64, f64)> = match g.gear_type {
            GearType::Spur | GearType::Helical => vec![(Half::Single, 0.0, 1.0)],
            GearType::Herringbone => {
                let zh = 0.5 * (g.face_width_m + g.herringbone_gap_m);
                vec![(Half::Left, zh, 1.0), (Half::Right, -zh, -1.0)]
            }
        };
        let zs = g.sun_teeth as f64;
        let zp = g.planet_teeth as f64;
        // sun–ring phase within a planet (standard gears, pitch-point reference):
        // γ_rs = (Z_p − 1)/2 mesh periods (docs/model.md §4).
        let gamma_rs = PI * (zp - 1.0);
        let tan_beta = spec.helix_angle_rad.tan();
        let mt = geo.transverse_module_m;
        let rb = [
            geo.base_radius_sun_m,
            geo.base_radius_planet_m,
            geo.base_radius_ring_m,
        ];
        let m_eq = |i_a: f64, r_a: f64, i_b: f64, r_b: f64| {
            let (ma, mb) = (i_a / (r_a * r_a), i_b / (r_b * r_b));
            ma * mb / (ma + mb)
        };
        let me_sp = m_eq(
            bc.sun.polar_inertia_kg_m2,
            rb[0],
            bc.planet.polar_inertia_kg_m2,
            rb[1],
        );
        let me_rp = m_eq(
            bc.ring.polar_inertia_kg_m2,
            rb[2],
            bc.planet.polar_inertia_kg_m2,
            rb[1],
        );
        let mut meshes = Vec::new();
        for (pi, ang) in g.planet_angles_deg.iter().enumerate() {
            let psi = ang.to_radians();
            let planet_bi = 1 + pi;
            let er = [psi.cos(), psi.sin(), 0.0];
            let et = [-psi.sin(), psi.cos(), 0.0];
            for (kind, mcfg, central_bi, radius, me) in [
                (
                    MeshKind::SunPlanet,
                    &config.meshes.sun_planet,
                    sun_i,
                    geo.pitch_radius_sun_m,
                    me_sp,
                ),
                (
                    MeshKind::RingPlanet,
                    &config.meshes.ring_planet,
                    ring_i,
                    geo.pitch_radius_ring_m,
                    me_rp,
                ),
            ] {
                for &(half, zh, hand) in &halves {
                    let (n_t, axial) = match kind {
                        // force on the planet at the sun-side pitch point
                        MeshKind::SunPlanet => (
                            [
                                alpha.cos() * et[0] + alpha.sin() * er[0],
                                alpha.cos() * et[1] + alpha.sin() * er[1],
                            ],
                            hand * sb,
                        ),
                        // force on the planet at the ring-side pitch point
                        MeshKind::RingPlanet => (
                            [
                                alpha.cos() * et[0] - alpha.sin() * er[0],
                                alpha.cos() * et[1] - alpha.sin() * er[1],
                            ],
                            -hand * sb,
                        ),
                    };
                    let n = [cb * n_t[0], cb * n_t[1], axial];
                    let p = [radius * er[0], radius * er[1], zh];
                    let mut row = Row::default();
                    add_point(&mut row, central_bi, p, n, 1.0);
                    add_point(&mut row, planet_bi, p, n, -1.0);
                    let k0 = mcfg.mean_stiffness_n_m.unwrap_or_else(|| {
                        mcfg.iso_stiffness_n_mm_um * 1e9 * g.face_width_m / (cb * cb)
                    });
                    // mesh phase: planet position, sun–ring offset, helix half offset
                    let half_phase = 2.0 * zh * tan_beta / mt;
                    let gamma = -zs * (psi - g.planet_angles_deg[0].to_radians())
                        + if kind == MeshKind::RingPlanet {
                            gamma_rs
                        } else {
                            0.0
                        }
                        + half_phase;
                    let gamma = gamma.rem_euclid(2.0 * PI);
                    let central = match kind {
                        MeshKind::SunPlanet => "sun",
                        MeshKind::RingPlanet => "ring",
                    };
                    let name = match half {
                        Half::Single => format!("{central}_planet{}", pi + 1),
                        Half::Left => format!("{central}_planet{}_left", pi + 1),
                        Half::Right => format!("{central}_planet{}_right", pi + 1),
                    };
                    meshes.push(MeshElement {
                        name,
                        kind,
                        planet: pi,
                        half,
                        row,
                        mean_stiffness_n_m: k0,
                        stiffness: PhasedSeries::new(&mcfg.stiffness_harmonics, 1.0, gamma),
                        transmission_error: PhasedSeries::new(&mcfg.transmission_error, 1.0, gamma),
                        damping_n_s_m: 2.0 * mcfg.damping_ratio * (k0 * me).sqrt(),
                        backlash_m: mcfg.backlash_m,
                        normal: n,
                        point_m: p,
                        phase_rad: gamma,
                    });
                }
            }
        }
        let max_order = meshes
            .iter()
            .map(|m| m.stiffness.max_order.max(m.transmission_error.max_order))
            .max()
            .unwrap_or(0)
            .min(MAX_HARMONICS);

        // ---- supports -------------------------------------------------------------------
        let mut support_rows = Vec::new();
        let mut supports = Vec::new();
        let labels = ["x", "y", "z", "rx", "ry", "rz"];
        // `frame` gives the three unit axes of the support's x, y, z.
        let mut add_support = |name: String,
                               bi: usize,
                               other: Option<usize>,
                               sc: &SupportConfig,
                               frame: [[f64; 3]; 3],
                               skip_rz: bool| {
            let b = &bodies[bi];
            let p = [
                b.centre_m[0],
                b.centre_m[1],
                b.centre_m[2] + sc.axial_position_m,
            ];
            let first = support_rows.len();
            let mut row_labels = Vec::new();
            for k in 0..6 {
                if skip_rz && k == 5 {
                    continue;
                }
                let kk = sc.stiffness[k];
                let mut row = Row::default();
                let axis = frame[k % 3];
                if k < 3 {
                    add_point(&mut row, bi, p, axis, 1.0);
                    if let Some(o) = other {
                        add_point(&mut row, o, p, axis, -1.0);
                    }
                } else {
                    add_rotation(&mut row, bi, axis, 1.0);
                    if let Some(o) = other {
                        add_rotation(&mut row, o, axis, -1.0);
                    }
                }
                let c = match &sc.damping {
                    Some(c) => c[k],
                    None => {
                        let d = Dof::ALL[k];
                        2.0 * sc.damping_ratio * (kk * b.inertia_for(d)).sqrt()
                    }
                };
                if row.len == 0 || (kk == 0.0 && c == 0.0) {
                    continue;
                }
                support_rows.push(SupportRow {
                    row,
                    stiffness: kk,
                    damping: c,
                });
                row_labels.push(labels[k]);
            }
            if support_rows.len() > first {
                supports.push(Support {
                    name,
                    first_row: first,
                    row_count: support_rows.len() - first,
                    row_labels,
                });
            }
        };
        let global = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
        let s = &config.supports;
        add_support("sun_support".into(), sun_i, None, &s.sun, global, true);
        // the ring's rz is never a support row: in star it turns (output), in planetary it
        // is held (not a DOF)
        add_support("ring_support".into(), ring_i, None, &s.ring, global, true);
        if let Some(ci) = carrier_i {
            add_support("carrier_support".into(), ci, None, &s.carrier, global, true);
        }
        for (pi, ang) in g.planet_angles_deg.iter().enumerate() {
            let psi = ang.to_radians();
            let local = [
                [psi.cos(), psi.sin(), 0.0],
                [-psi.sin(), psi.cos(), 0.0],
                [0.0, 0.0, 1.0],
            ];
            for (side, sc) in [
                ("left", &s.planet_bearing_left),
                ("right", &s.planet_bearing_right),
            ] {
                add_support(
                    format!("planet{}_bearing_{side}", pi + 1),
                    1 + pi,
                    carrier_i,
                    sc,
                    local,
                    true,
                );
            }
        }
        // input shaft: torsional spring between the drive (nominal angle) and the sun
        if bodies[sun_i].dof_index[5].is_some() {
            let mut row = Row::default();
            add_rotation(&mut row, sun_i, [0.0, 0.0, 1.0], 1.0);
            let k = s.input_shaft_torsional_stiffness_n_m_rad;
            let first = support_rows.len();
            support_rows.push(SupportRow {
                row,
                stiffness: k,
                damping: 2.0
                    * s.input_shaft_damping_ratio
                    * (k * bodies[sun_i].polar_inertia_kg_m2).sqrt(),
            });
            supports.push(Support {
                name: "input_shaft".into(),
                first_row: first,
                row_count: 1,
                row_labels: vec!["rz"],
            });
        }

        // ---- inertial couplings -------------------------------------------------------
        let mut gyro = Vec::new();
        let mut frame_xy = Vec::new();
        let mut spin = Vec::new();
        for b in &bodies {
            if let (Some(ix), Some(iy)) = (b.dof_index[3], b.dof_index[4]) {
                gyro.push((ix, iy, b.polar_inertia_kg_m2, b.absolute_speed_ratio));
            }
            if !star && let (Some(ix), Some(iy)) = (b.dof_index[0], b.dof_index[1]) {
                frame_xy.push((ix, iy));
            }
            spin.push((b.dof_index[5], b.frame_speed_ratio));
        }
        let (output_spin, output_sign) = if star {
            // ring turns opposite to the sun: a resisting load is a positive torque
            (bodies[ring_i].dof_index[5], -ratios.ring.signum())
        } else {
            let ci = carrier_i.expect("carrier");
            (bodies[ci].dof_index[5], -ratios.carrier.signum())
        };
        // first-version vibration channels: ring (housing-mounted member) accelerations
        let mut vibration_channels = Vec::new();
        for (k, axis) in [(0usize, "x"), (1, "y"), (2, "z")] {
            if let Some(ix) = bodies[ring_i].dof_index[k] {
                vibration_channels.push((format!("ring_acc_{axis}"), "ring".to_string(), ix));
            }
        }
        if let Some(f) = &flex {
            f.replace_supports(&bodies, &mut supports, &mut support_rows, &mut gyro);
        }
        // the shaft bearings are evaluated inside the flexible blocks
        let matrix_rows = match flex.as_mut() {
            Some(f) => f.fold_supports(&support_rows),
            None => support_rows.clone(),
        };
        let n_state = mass.len();
        assert!(
            gyro.iter()
                .all(|&(ix, iy, _, _)| ix < n_state && iy < n_state),
            "gyroscopic DOFs inside the state"
        );
        let mut inv_mass: Vec<f64> = mass.iter().map(|m| 1.0 / m).collect();
        if let Some(f) = &flex {
            f.unit_inverse_mass(&mut inv_mass);
        }
        // every mesh couples two bodies, whose DOFs are contiguous: two windows hold it
        let mesh_segments: Vec<SegmentRow> = meshes
            .iter()
            .map(|m| SegmentRow::new(&m.row, n_dof.max(SEGMENT_WIDTH)).expect("two bodies"))
            .collect();
        let mut mesh_groups = Vec::new();
        let mut i = 0;
        while i < mesh_segments.len() {
            let pair =
                i + 1 < mesh_segments.len() && mesh_segments[i].start == mesh_segments[i + 1].start;
            mesh_groups.push((i, pair));
            i += 1 + pair as usize;
        }
        // the windows lie inside the (padded) body DOFs, which precede any flexible extras
        let mesh_window_end = mesh_segments.iter().map(SegmentRow::end).max().unwrap_or(0);
        assert!(mesh_window_end <= n_state.max(SEGMENT_WIDTH));
        let mesh_series = MeshSeriesTable::new(&meshes, max_order);
        let body_names = bodies.iter().map(|b| b.name.clone()).collect();
        let planet_names = (1..=n_planets).map(|i| format!("planet{i}")).collect();
        let mesh_names = meshes.iter().map(|m| m.name.clone()).collect();
        let support_names = supports.iter().map(|s| s.name.clone()).collect();
        let mut model = Model {
            faults: crate::faults::FaultSet::default(),
            flex,
            config: config.clone(),
            geometry: geo,
            ratios,
            vibration_names: vibration_channels.iter().map(|c| c.0.clone()).collect(),
            vibration_frames: vibration_channels.iter().map(|c| c.1.clone()).collect(),
            vibration_channels,
            bodies,
            dof_labels,
            inv_mass,
            mass,
            meshes,
            mesh_names,
            mesh_segments,
            mesh_groups,
            mesh_window_end,
            mesh_series,
            // all state DOFs (the rows not folded into flexible blocks)
            support_matrix: SupportMatrix::new(&matrix_rows, n_state),
            support_rows,
            supports,
            support_names,
            body_names,
            planet_names,
            gyro,
            frame_xy,
            spin,
            output_spin,
            output_sign,
            max_order,
            vibration_units: Vec::new(),
            mesh_mobility: Vec::new(),
        };
        if model.flex.is_none() {
            let nm = model.meshes.len();
            let mut w = vec![0.0; nm * nm];
            for (i, mi) in model.meshes.iter().enumerate() {
                for (j, mj) in model.meshes.iter().enumerate() {
                    let mut acc = 0.0;
                    for (ci, &ki) in mi.row.coef[..mi.row.len].iter().zip(&mi.row.idx) {
                        for (cj, &kj) in mj.row.coef[..mj.row.len].iter().zip(&mj.row.idx) {
                            if ki == kj {
                                acc += ci * cj * model.inv_mass[ki as usize];
                            }
                        }
                    }
                    w[i * nm + j] = acc;
                }
            }
            model.mesh_mobility = w;
        }
        model.faults = crate::faults::FaultSet::new(&config.faults, &model);
        // with virtual sensors configured, the vibration channels are theirs
        if let Some(bank) = crate::sensors::SensorBank::new(&model) {
            model.vibration_names = bank.channels().iter().map(|c| c.name.clone()).collect();
            model.vibration_frames = bank.channels().iter().map(|c| c.frame_id.clone()).collect();
            model.vibration_units = bank.channels().iter().map(|c| c.unit.to_string()).collect();
        } else {
            model.vibration_units = vec!["m/s^2".to_string(); model.vibration_names.len()];
        }
        Ok(model)
    }

    /// The configured faults, prepared for this model.
    pub fn faults(&self) -> &crate::faults::FaultSet {
        &self.faults
    }

    /// The flexible shaft blocks, if `model.fidelity` is flexible.
    pub fn flex(&self) -> Option<&crate::flex::FlexBlocks> {
        self.flex.as_ref()
    }

    /// Full mass matrix (the diagonal, with the dense flexible blocks written in).
    pub fn mass_matrix(&self) -> DMatrix<f64> {
        let mut m = DMatrix::from_diagonal(&DVector::from_column_slice(&self.mass));
        if let Some(f) = &self.flex {
            f.set_mass(&mut m);
        }
        m
    }

    /// The config the model was built from.
    pub fn config(&self) -> &GearboxConfig {
        &self.config
    }
    /// Derived gear geometry.
    pub fn geometry(&self) -> &GearSetGeometry {
        &self.geometry
    }
    /// Nominal speed ratios.
    pub fn ratios(&self) -> &SpeedRatios {
        &self.ratios
    }
    /// Number of DOFs in the state.
    pub fn dof_count(&self) -> usize {
        self.mass.len()
    }
    /// `body.dof` label of each state entry.
    pub fn dof_labels(&self) -> &[String] {
        &self.dof_labels
    }
    /// Bodies.
    pub fn bodies(&self) -> &[Body] {
        &self.bodies
    }
    /// Body names.
    pub fn body_names(&self) -> &[String] {
        &self.body_names
    }
    /// Planet names.
    pub fn planet_names(&self) -> &[String] {
        &self.planet_names
    }
    /// Planet count.
    pub fn planet_count(&self) -> usize {
        self.planet_names.len()
    }
    /// Mesh elements.
    pub fn meshes(&self) -> &[MeshElement] {
        &self.meshes
    }
    /// Mesh names.
    pub fn mesh_names(&self) -> &[String] {
        &self.mesh_names
    }
    /// Supports.
    pub fn supports(&self) -> &[Support] {
        &self.supports
    }
    /// Support rows (all supports, concatenated).
    pub fn support_rows(&self) -> &[SupportRow] {
        &self.support_rows
    }
    /// Support names.
    pub fn support_names(&self) -> &[String] {
        &self.support_names
    }
    /// Diagonal mass matrix entries (with flexible shafts: the gear bodies' rigid inertias
    /// and the diagonal of the block mass for the extra coordinates; the full matrix is
    /// [`Model::mass_matrix`]).
    pub fn mass_diagonal(&self) -> &[f64] {
        &self.mass
    }
    /// Vibration channel names (first version: ring accelerations).
    pub fn vibration_channel_names(&self) -> &[String] {
        &self.vibration_names
    }
    /// Unit of each vibration channel (`m/s^2` for accelerations).
    pub fn vibration_units(&self) -> &[String] {
        &self.vibration_units
    }
    /// TF frame of each vibration channel.
    pub fn vibration_frame_ids(&self) -> &[String] {
        &self.vibration_frames
    }
    /// State index of the vibration channels' accelerations.
    pub fn vibration_dofs(&self) -> impl Iterator<Item = usize> + '_ {
        self.vibration_channels.iter().map(|c| c.2)
    }
    /// Index of the mesh (kind, planet, half), if present.
    pub fn mesh_index(&self, kind: MeshKind, planet: usize, half: Half) -> Option<usize> {
        self.meshes
            .iter()
            .position(|m| m.kind == kind && m.planet == planet && m.half == half)
    }
    /// Nominal spin DOF index and frame speed ratio of each body.
    pub fn spin_dofs(&self) -> &[(Option<usize>, f64)] {
        &self.spin
    }
    /// Highest harmonic order used by any mesh series.
    pub fn max_harmonic_order(&self) -> usize {
        self.max_order
    }

    /// Mean mesh force per mesh [N] that torque balance predicts for an ideal gear set
    /// (equal sharing) at output torque `t_out`: `T / (N · halves · r_b,ring · cos β_b)`.
    pub fn ideal_mesh_force_n(&self, load_torque_n_m: f64) -> f64 {
        let halves = self.meshes.len() as f64 / (2.0 * self.planet_count() as f64);
        let arm = match self.config.gears.arrangement {
            Arrangement::Star => self.geometry.base_radius_ring_m,
            // carrier output: T_c = N (F_sp + F_rp) a cos α cos β_b … = 2 N F r_b,s (1+Z_r/Z_s)/2
            Arrangement::Planetary => {
                0.5 * (self.geometry.base_radius_sun_m + self.geometry.base_radius_ring_m) * 2.0
            }
        };
        load_torque_n_m
            / (self.planet_count() as f64 * halves * arm * self.geometry.base_helix_angle_rad.cos())
    }

    /// Builds the excitation at time `t` for nominal sun speed `w`, acceleration `alpha`, load
    /// torque `load` and the wrapped nominal angles (`mesh_angle`, `body_angles` relative to
    /// the frame): the mesh-angle basis, every time-only term ([`Model::fill_time_terms`]) and
    /// the configured faults. The one way to build an [`Excitation`].
    #[allow(clippy::too_many_arguments)]
    pub fn excitation_into(
        &self,
        exc: &mut Excitation,
        t: f64,
        w: f64,
        alpha: f64,
        load: f64,
        mesh_angle: f64,
        body_angles: &[f64],
    ) {
        exc.time_s = t;
        exc.sun_speed_rad_s = w;
        exc.sun_accel_rad_s2 = alpha;
        exc.load_torque_n_m = load;
        exc.mesh_angle_rad = mesh_angle;
        exc.basis.set(mesh_angle, self.max_order);
        exc.body_angle_rad.copy_from_slice(body_angles);
        self.fill_time_terms(exc);
    }

    /// [`Model::excitation_into`] with the sin/cos of the angles given: `mesh_sin_cos` of
    /// `mesh_angle` and `body_sin_cos(i)` of `body_angles[i]` (asked only for the bodies with
    /// unbalance), e.g. by angle addition from the sample start (the simulation's stage
    /// times). Equal to [`Model::excitation_into`] to the round-off of the given values.
    #[allow(clippy::too_many_arguments)]
    pub fn excitation_into_with_sin_cos(
        &self,
        exc: &mut Excitation,
        t: f64,
        w: f64,
        alpha: f64,
        load: f64,
        (mesh_angle, mesh_sin_cos): (f64, (f64, f64)),
        body_angles: &[f64],
        body_sin_cos: impl Fn(usize) -> (f64, f64),
    ) {
        exc.time_s = t;
        exc.sun_speed_rad_s = w;
        exc.sun_accel_rad_s2 = alpha;
        exc.load_torque_n_m = load;
        exc.mesh_angle_rad = mesh_angle;
        exc.basis
            .set_sin_cos(mesh_sin_cos.0, mesh_sin_cos.1, self.max_order);
        exc.body_angle_rad.copy_from_slice(body_angles);
        self.fill_time_terms_with(exc, |bi, _| body_sin_cos(bi));
    }

    /// Computes the time-only terms of `exc` from its time, speed, acceleration, load and
    /// angles, once per distinct stage time rather than in every right-hand side:
    /// - the unbalance forces `U [ω² cos φ + ω̇ sin φ, ω² sin φ − ω̇ cos φ]` at each body's
    ///   nominal angle plus its unbalance phase (bodies at the same nominal angle, the
    ///   planets, share one `sin_cos`);
    /// - the fault modifiers ([`crate::faults::FaultSet::apply`]);
    /// - per mesh, k(t) = k0 [1 + Σ ε_j sin(·)] × fault factor, e(t) + fault TE and the
    ///   backlash with its fault change;
    /// - the generalized force of the load torque, the unbalance and the fault forces.
    pub fn fill_time_terms(&self, exc: &mut Excitation) {
        let mut last = f64::NAN;
        let mut sc = (0.0, 1.0);
        self.fill_time_terms_with(exc, |_, ang| {
            if ang != last {
                sc = ang.sin_cos();
                last = ang;
            }
            sc
        });
    }

    /// [`Model::fill_time_terms`] with `sin_cos(body, angle)` giving the sin/cos of each
    /// unbalanced body's nominal angle.
    #[inline]
    fn fill_time_terms_with(
        &self,
        exc: &mut Excitation,
        mut sin_cos: impl FnMut(usize, f64) -> (f64, f64),
    ) {
        let w = exc.sun_speed_rad_s;
        let al = exc.sun_accel_rad_s2;
        for (bi, b) in self.bodies.iter().enumerate() {
            if b.unbalance_kg_m == 0.0 {
                exc.unbalance_force_n[bi] = [0.0, 0.0];
                continue;
            }
            let (s0, c0) = sin_cos(bi, exc.body_angle_rad[bi]);
            let (sp, cp) = b.unbalance_phase_sin_cos;
            let (s, c) = (s0 * cp + c0 * sp, c0 * cp - s0 * sp);
            let wb = b.frame_speed_ratio * w;
            let ab = b.frame_speed_ratio * al;
            exc.unbalance_force_n[bi] = [
                b.unbalance_kg_m * (wb * wb * c + ab * s),
                b.unbalance_kg_m * (wb * wb * s - ab * c),
            ];
        }
        // fault models act inside the dynamics, at every stage time
        self.faults.apply(exc);
        self.mesh_series.fill(exc);
        let f = &mut exc.dof_force;
        if exc.extra_force_active {
            f.copy_from_slice(&exc.dof_extra_force);
        } else {
            f.fill(0.0);
        }
        if let Some(ix) = self.output_spin {
            f[ix] += self.output_sign * exc.load_torque_n_m;
        }
        for (b, u) in self.bodies.iter().zip(&exc.unbalance_force_n) {
            if b.unbalance_kg_m == 0.0 {
                continue;
            }
            if let Some(ix) = b.dof_index[0] {
                f[ix] += u[0];
            }
            if let Some(iy) = b.dof_index[1] {
                f[iy] += u[1];
            }
        }
    }

    /// A fresh excitation buffer.
    pub fn new_excitation(&self) -> Excitation {
        Excitation {
            time_s: 0.0,
            sun_speed_rad_s: 0.0,
            sun_accel_rad_s2: 0.0,
            load_torque_n_m: 0.0,
            mesh_angle_rad: 0.0,
            basis: HarmonicBasis::new(0.0, 0),
            body_angle_rad: vec![0.0; self.bodies.len()],
            unbalance_force_n: vec![[0.0; 2]; self.bodies.len()],
            mesh_stiffness_factor: vec![1.0; self.meshes.len()],
            mesh_extra_te_m: vec![0.0; self.meshes.len()],
            mesh_backlash_change_m: vec![0.0; self.meshes.len()],
            dof_extra_force: vec![0.0; self.mass.len()],
            extra_force_active: false,
            mesh_stiffness_n_m: self.meshes.iter().map(|m| m.mean_stiffness_n_m).collect(),
            mesh_transmission_error_m: vec![0.0; self.meshes.len()],
            mesh_backlash_m: self.meshes.iter().map(|m| m.backlash_m).collect(),
            dof_force: vec![0.0; self.mass.len()],
        }
    }

    /// Mesh frequency of the nominal kinematics per unit sun speed [rad of mesh angle per rad].
    pub fn mesh_angle_ratio(&self) -> f64 {
        self.config.gears.sun_teeth as f64 * (self.ratios.sun - self.ratios.carrier)
    }

    /// The equations of motion: accelerations `acc` of the state (q, v) under `exc` (built by
    /// [`Model::excitation_into`]). Writes mesh quantities into `mesh_out`. No allocation.
    pub fn accelerations(
        &self,
        exc: &Excitation,
        q: &[f64],
        v: &[f64],
        acc: &mut [f64],
        mesh_out: &mut MeshOutputs,
    ) {
        self.accelerations_padded::<false>(exc, q, v, acc, mesh_out, &[]);
    }

    /// [`Model::accelerations`] with every mesh held on the contact branch `frozen[i]`
    /// ([`MESH_BRANCH_OFF`], [`MESH_BRANCH_DRIVE`], [`MESH_BRANCH_BACK`]) whatever its
    /// deflection: the smooth extension of that branch past its switching surface (no force;
    /// or `k (δ ∓ b) + c δ̇` without the dead zone and the no-tension clip), as event location
    /// needs it (docs/solver.md). `mesh_out` still receives the natural quantities (the force
    /// with the dead zone and the clip), so [`mesh_branch`] of its forces is the natural
    /// branch.
    pub fn accelerations_frozen(
        &self,
        exc: &Excitation,
        q: &[f64],
        v: &[f64],
        acc: &mut [f64],
        mesh_out: &mut MeshOutputs,
        frozen: &[u8],
    ) {
        assert_eq!(frozen.len(), self.meshes.len(), "one branch per mesh");
        self.accelerations_padded::<true>(exc, q, v, acc, mesh_out, frozen);
    }

    #[inline(always)]
    fn accelerations_padded<const FROZEN: bool>(
        &self,
        exc: &Excitation,
        q: &[f64],
        v: &[f64],
        acc: &mut [f64],
        mesh_out: &mut MeshOutputs,
        frozen: &[u8],
    ) {
        let n = self.dof_count();
        if n >= SEGMENT_WIDTH {
            self.accelerations_of::<FROZEN>(exc, q, v, acc, mesh_out, frozen);
        } else {
            // the mesh windows are SEGMENT_WIDTH wide: pad a shorter state (on the stack)
            let (mut qp, mut vp, mut ap) = (
                [0.0; SEGMENT_WIDTH],
                [0.0; SEGMENT_WIDTH],
                [0.0; SEGMENT_WIDTH],
            );
            qp[..n].copy_from_slice(&q[..n]);
            vp[..n].copy_from_slice(&v[..n]);
            self.accelerations_of::<FROZEN>(exc, &qp, &vp, &mut ap, mesh_out, frozen);
            acc[..n].copy_from_slice(&ap[..n]);
        }
    }

    /// [`Model::accelerations`] on a state of at least `SEGMENT_WIDTH` entries (the first
    /// `dof_count()` are the DOFs, the rest zero).
    #[inline]
    fn accelerations_of<const FROZEN: bool>(
        &self,
        exc: &Excitation,
        q: &[f64],
        v: &[f64],
        acc: &mut [f64],
        mesh_out: &mut MeshOutputs,
        frozen: &[u8],
    ) {
        let n = self.dof_count();
        // time-only forces (load, unbalance, faults), then the linear supports
        acc[n..].fill(0.0);
        self.support_matrix
            .apply_negative_from(&exc.dof_force, q, v, &mut acc[..n]);
        self.add_mesh_forces_of::<FROZEN>(exc, q, v, acc, mesh_out, frozen);
        let w = exc.sun_speed_rad_s;
        let al = exc.sun_accel_rad_s2;
        // carrier-frame terms (planetary): Coriolis and centripetal, and the centrifugal
        // force of the planets' nominal positions
        let wc = self.ratios.carrier * w;
        if wc != 0.0 {
            for &(ix, iy) in &self.frame_xy {
                let m = self.mass[ix];
                acc[ix] += m * (2.0 * wc * v[iy] + wc * wc * q[ix]);
                acc[iy] += m * (-2.0 * wc * v[ix] + wc * wc * q[iy]);
            }
            for b in &self.bodies {
                if let (BodyKind::Planet(_), Some(ix), Some(iy)) =
                    (b.kind, b.dof_index[0], b.dof_index[1])
                {
                    acc[ix] += b.mass_kg * wc * wc * b.centre_m[0];
                    acc[iy] += b.mass_kg * wc * wc * b.centre_m[1];
                }
            }
        }
        // gyroscopic moments: I_d θ̈x + I_p Ω θ̇y = M_x, I_d θ̈y − I_p Ω θ̇x = M_y
        let (acc_n, v_n) = (&mut acc[..n], &v[..n]);
        for &(ix, iy, ip, ratio) in &self.gyro {
            let h = ip * ratio * w;
            debug_assert!(ix < n && iy < n);
            // SAFETY: `Model::new` asserts every gyroscopic index below `dof_count()` = n,
            // and both slices hold exactly n entries.
            unsafe {
                let (vx, vy) = (*v_n.get_unchecked(ix), *v_n.get_unchecked(iy));
                *acc_n.get_unchecked_mut(ix) -= h * vy;
                *acc_n.get_unchecked_mut(iy) += h * vx;
            }
        }
        for (a, im) in acc[..n].iter_mut().zip(&self.inv_mass) {
            *a *= im;
        }
        // flexible shafts: dense block forces and mass solve (crate::flex)
        if let Some(f) = &self.flex {
            f.apply(w, al, q, v, acc);
        }
        // nominal spin acceleration: the vibratory coordinate sees −θ̈_nominal
        if al != 0.0 {
            for (bi, &(ix, _)) in self.spin.iter().enumerate() {
                if let Some(ix) = ix {
                    acc[ix] -= self.bodies[bi].absolute_speed_ratio * al;
                }
            }
        }
    }

    /// The mesh part of [`Model::accelerations`]: adds each mesh's generalized force to `f`
    /// (force units, before the mass scaling) and writes the mesh outputs. Time-varying
    /// stiffness, backlash, damping only in contact, no tensile force. `q`, `v` and `f` hold at
    /// least `SEGMENT_WIDTH` entries.
    #[inline]
    pub fn add_mesh_forces(
        &self,
        exc: &Excitation,
        q: &[f64],
        v: &[f64],
        f: &mut [f64],
        mesh_out: &mut MeshOutputs,
    ) {
        self.add_mesh_forces_of::<false>(exc, q, v, f, mesh_out, &[]);
    }

    /// [`Model::add_mesh_forces`], the branches natural or (`FROZEN`) held at `frozen`.
    #[inline(always)]
    fn add_mesh_forces_of<const FROZEN: bool>(
        &self,
        exc: &Excitation,
        q: &[f64],
        v: &[f64],
        f: &mut [f64],
        mesh_out: &mut MeshOutputs,
        frozen: &[u8],
    ) {
        // the two helix halves of a herringbone mesh share their windows: one pass over the
        // state for both
        let segs = &self.mesh_segments;
        let end = self.mesh_window_end;
        assert!(
            q.len() >= end && v.len() >= end && f.len() >= end,
            "mesh windows inside the state"
        );
        let nm = self.meshes.len();
        assert!(
            segs.len() == nm
                && exc.mesh_stiffness_n_m.len() >= nm
                && exc.mesh_transmission_error_m.len() >= nm
                && exc.mesh_backlash_m.len() >= nm
                && mesh_out.force_n.len() >= nm
                && mesh_out.deflection_m.len() >= nm
                && mesh_out.stiffness_n_m.len() >= nm
                && mesh_out.contact.len() >= nm
                && (!FROZEN || frozen.len() >= nm),
            "one entry per mesh"
        );
        for &(i, pair) in &self.mesh_groups {
            // `Model::new` builds the groups with i (+ 1 for a pair) < nm; the fields are
            // private and not changed after construction
            debug_assert!(i + (pair as usize) < nm);
            if pair {
                // SAFETY: i + 1 < nm = segs.len() (construction, above)
                let (r, o) = unsafe { (segs.get_unchecked(i), segs.get_unchecked(i + 1)) };
                // SAFETY: `Model::new` groups only rows with equal windows as pairs, and every
                // window ends at or before `mesh_window_end`, checked against the three
                // lengths above.
                let [(dq1, dv1), (dq2, dv2)] = unsafe { r.dot2_pair_unchecked(o, q, v) };
                // SAFETY: i, i + 1 < nm and every per-mesh vector holds nm entries (checked
                // above).
                let (f1, f2) = unsafe {
                    (
                        self.force_of::<FROZEN>(i, exc, dq1, dv1, mesh_out, frozen),
                        self.force_of::<FROZEN>(i + 1, exc, dq2, dv2, mesh_out, frozen),
                    )
                };
                if f1 != 0.0 || f2 != 0.0 {
                    // SAFETY: as above.
                    unsafe { r.scatter_pair_unchecked(-f1, o, -f2, f) };
                }
            } else {
                // SAFETY: i < nm = segs.len() (construction, above)
                let r = unsafe { segs.get_unchecked(i) };
                // SAFETY: the window ends at or before `mesh_window_end` (checked above).
                let (dq, dv) = unsafe { r.dot2_unchecked(q, v) };
                // SAFETY: i < nm and every per-mesh vector holds nm entries (checked above).
                let force = unsafe { self.force_of::<FROZEN>(i, exc, dq, dv, mesh_out, frozen) };
                if force != 0.0 {
                    // SAFETY: as above.
                    unsafe { r.scatter_unchecked(-force, f) };
                }
            }
        }
    }

    /// Force of mesh `i` from its deflection functional `dq = r·q` and rate `dv = r·v`,
    /// written into `mesh_out` with the deflection, stiffness and contact state.
    ///
    /// # Safety
    /// `i < self.meshes.len()`, and the per-mesh vectors of `exc` (stiffness, transmission
    /// error, backlash) and of `mesh_out` hold at least `self.meshes.len()` entries.
    #[inline(always)]
    unsafe fn mesh_force(
        &self,
        i: usize,
        exc: &Excitation,
        dq: f64,
        dv: f64,
        mesh_out: &mut MeshOutputs,
    ) -> f64 {
        debug_assert!(i < self.meshes.len());
        // SAFETY: `i` is below every length involved (the caller's contract).
        unsafe {
            let k = *exc.mesh_stiffness_n_m.get_unchecked(i);
            let delta = dq + *exc.mesh_transmission_error_m.get_unchecked(i);
            let (g, state) = backlash(delta, *exc.mesh_backlash_m.get_unchecked(i));
            let c = self.meshes.get_unchecked(i).damping_n_s_m;
            let force = match state {
                ContactState::Separated => 0.0,
                ContactState::Drive => (k * g + c * dv).max(0.0),
                ContactState::Back => (k * g + c * dv).min(0.0),
            };
            *mesh_out.force_n.get_unchecked_mut(i) = force;
            *mesh_out.deflection_m.get_unchecked_mut(i) = delta;
            *mesh_out.stiffness_n_m.get_unchecked_mut(i) = k;
            *mesh_out.contact.get_unchecked_mut(i) = state;
            force
        }
    }

    /// The force of mesh `i`: natural, or (`FROZEN`) on the branch `frozen[i]`.
    ///
    /// # Safety
    /// As [`Model::mesh_force`], and with `FROZEN` also `i < frozen.len()`.
    #[inline(always)]
    unsafe fn force_of<const FROZEN: bool>(
        &self,
        i: usize,
        exc: &Excitation,
        dq: f64,
        dv: f64,
        mesh_out: &mut MeshOutputs,
        frozen: &[u8],
    ) -> f64 {
        // SAFETY: the caller's contract, passed on.
        unsafe {
            if FROZEN {
                self.mesh_force_frozen(i, exc, dq, dv, mesh_out, *frozen.get_unchecked(i))
            } else {
                self.mesh_force(i, exc, dq, dv, mesh_out)
            }
        }
    }

    /// [`Model::mesh_force`] with the mesh held on `branch`: writes the natural quantities
    /// into `mesh_out` and returns the force of the held branch, `0` or `k (δ ∓ b) + c δ̇`
    /// (the same expression as the natural one, so equal to it when the branches agree).
    ///
    /// # Safety
    /// As [`Model::mesh_force`].
    #[inline(always)]
    unsafe fn mesh_force_frozen(
        &self,
        i: usize,
        exc: &Excitation,
        dq: f64,
        dv: f64,
        mesh_out: &mut MeshOutputs,
        branch: u8,
    ) -> f64 {
        // SAFETY: the caller's contract, passed on.
        unsafe {
            // the natural quantities as `mesh_force` computes them (same expressions, so the
            // same bits), the terms loaded once
            let k = *exc.mesh_stiffness_n_m.get_unchecked(i);
            let delta = dq + *exc.mesh_transmission_error_m.get_unchecked(i);
            let b = *exc.mesh_backlash_m.get_unchecked(i);
            let c = self.meshes.get_unchecked(i).damping_n_s_m;
            let (g, state) = backlash(delta, b);
            let natural = match state {
                ContactState::Separated => 0.0,
                ContactState::Drive => (k * g + c * dv).max(0.0),
                ContactState::Back => (k * g + c * dv).min(0.0),
            };
            *mesh_out.force_n.get_unchecked_mut(i) = natural;
            *mesh_out.deflection_m.get_unchecked_mut(i) = delta;
            *mesh_out.stiffness_n_m.get_unchecked_mut(i) = k;
            *mesh_out.contact.get_unchecked_mut(i) = state;
            match branch {
                MESH_BRANCH_DRIVE => k * (delta - b) + c * dv,
                MESH_BRANCH_BACK => k * (delta + b) + c * dv,
                _ => 0.0,
            }
        }
    }

    /// Switching function of mesh `i` out of `branch` at the state `(q, v)` under `exc`
    /// (positive while the mesh stays on `branch`), and the natural branch there. With
    /// `δ` the deflection, `b` the backlash, `k`, `c` stiffness and damping and `k̄` the mean
    /// stiffness, the drive branch holds while `g_D = min(δ − b, (k (δ − b) + c r·q̇) / k̄) > 0`
    /// (flank contact and a compressive force), the back branch while
    /// `g_B = min(−δ − b, −(k (δ + b) + c r·q̇) / k̄) > 0`, the force-free branch while
    /// `−max(g_D, g_B) ≥ 0`. Both parts are continuous in time along a trajectory: the first
    /// is the contact onset (where the force jumps by `c r·q̇`), the second the no-tension
    /// clip (a kink). Units: metres.
    pub fn mesh_switching(
        &self,
        i: usize,
        exc: &Excitation,
        q: &[f64],
        v: &[f64],
        branch: u8,
    ) -> (f64, u8) {
        self.switching_of(
            i,
            exc.mesh_stiffness_n_m[i],
            exc.mesh_transmission_error_m[i],
            exc.mesh_backlash_m[i],
            q,
            v,
            branch,
        )
    }

    /// [`Model::mesh_switching`] at the mesh angle `mesh_angle` without building a whole
    /// [`Excitation`]: only mesh `i`'s stiffness and transmission error are evaluated (the
    /// same expressions as [`Model::fill_time_terms`], so the same values). `None` when the
    /// model has faults (their modifiers need the whole excitation).
    #[allow(clippy::too_many_arguments)]
    pub fn mesh_switching_at_angle(
        &self,
        i: usize,
        mesh_angle: f64,
        basis: &mut HarmonicBasis,
        q: &[f64],
        v: &[f64],
        branch: u8,
    ) -> Option<(f64, u8)> {
        if !self.faults.is_empty() {
            return None;
        }
        let m = &self.meshes[i];
        basis.set(mesh_angle, self.max_order);
        let k = m.mean_stiffness_n_m * (1.0 + m.stiffness.eval(basis)) * 1.0;
        let e = m.transmission_error.eval(basis) + 0.0;
        let b = m.backlash_m + 0.0;
        Some(self.switching_of(i, k, e, b, q, v, branch))
    }

    #[allow(clippy::too_many_arguments)]
    #[inline]
    fn switching_of(
        &self,
        i: usize,
        k: f64,
        e: f64,
        b: f64,
        q: &[f64],
        v: &[f64],
        branch: u8,
    ) -> (f64, u8) {
        let m = &self.meshes[i];
        let (dq, dv) = (m.row.dot(q), m.row.dot(v));
        let delta = dq + e;
        let c = m.damping_n_s_m;
        let inv_k = 1.0 / m.mean_stiffness_n_m;
        let gd = (delta - b).min((k * (delta - b) + c * dv) * inv_k);
        let gb = (-delta - b).min(-(k * (delta + b) + c * dv) * inv_k);
        let natural = if gd > 0.0 {
            MESH_BRANCH_DRIVE
        } else if gb > 0.0 {
            MESH_BRANCH_BACK
        } else {
            MESH_BRANCH_OFF
        };
        let g = match branch {
            MESH_BRANCH_DRIVE => gd,
            MESH_BRANCH_BACK => gb,
            _ => -gd.max(gb),
        };
        (g, natural)
    }

    /// The mobility `W_ij = r_i M⁻¹ r_jᵀ` of meshes `i` and `j` (the acceleration of mesh
    /// `i`'s deflection per unit force of mesh `j`, which acts on the bodies as `−r_jᵀ F_j`);
    /// `None` with flexible shafts (no diagonal mass matrix). Local contact corrections
    /// (`solver::EventRk`, docs/solver.md) use it.
    pub fn mesh_mobility(&self, i: usize, j: usize) -> Option<f64> {
        let nm = self.meshes.len();
        self.mesh_mobility.get(i * nm + j).copied()
    }

    /// The other helix half of mesh `i` (the mesh evaluated in one pass with it, on the same
    /// two body windows), if any.
    pub fn mesh_partner(&self, i: usize) -> Option<usize> {
        self.mesh_groups
            .iter()
            .find_map(|&(f, pair)| match (pair, i) {
                (true, x) if x == f => Some(f + 1),
                (true, x) if x == f + 1 => Some(f),
                _ => None,
            })
    }

    /// Whether the local contact correction applies: a diagonal mass matrix (no flexible
    /// shafts) and no faults (their mesh modifiers need the whole excitation).
    pub fn supports_local_contact_correction(&self) -> bool {
        !self.mesh_mobility.is_empty() && self.faults.is_empty()
    }

    /// Mesh `i`'s stiffness `k(t)`, transmission error `e(t)` and backlash at the mesh-angle
    /// basis `basis` (the same expressions as [`Model::fill_time_terms`] without faults).
    pub fn mesh_time_terms(&self, i: usize, basis: &HarmonicBasis) -> (f64, f64, f64) {
        let m = &self.meshes[i];
        let k = m.mean_stiffness_n_m * (1.0 + m.stiffness.eval(basis)) * 1.0;
        let e = m.transmission_error.eval(basis) + 0.0;
        (k, e, m.backlash_m + 0.0)
    }

    /// Adds to `(q, v)` the response of the bodies of mesh `i` to its force impulses
    /// `p1 = ∫ F dt` and `p2 = ∫ (t_end − t) F dt`: `q −= M⁻¹ r_iᵀ p2`, `v −= M⁻¹ r_iᵀ p1`
    /// (the mesh force acts as `−r_iᵀ F`). Rigid models (diagonal mass matrix).
    pub fn apply_mesh_impulse(&self, i: usize, p1: f64, p2: f64, q: &mut [f64], v: &mut [f64]) {
        let r = &self.meshes[i].row;
        for (c, &k) in r.coef[..r.len].iter().zip(&r.idx) {
            let w = c * self.inv_mass[k as usize];
            q[k as usize] -= w * p2;
            v[k as usize] -= w * p1;
        }
    }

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

#[cfg(test)]
mod tests {
    use super::*;

    /// The element form of docs/model.md §7 evaluated row by row (the definition):
    /// `M a = f(t) − Σ_s (k r rᵀ q + c r rᵀ v) − Σ_m F_m r_m + gyroscopic`, plus in the
    /// planetary arrangement the carrier-frame terms of docs/model.md (Coriolis
    /// `2 m Ω_c (v_y, −v_x)`, centripetal `m Ω_c² (x, y)` and the centrifugal force of the
    /// planets' nominal positions `m Ω_c² c`).
    fn element_form(model: &Model, exc: &Excitation, q: &[f64], v: &[f64]) -> Vec<f64> {
        let mut f = exc.dof_force.clone();
        for s in model.support_rows() {
            s.row.scatter(
                -(s.stiffness * s.row.dot(q) + s.damping * s.row.dot(v)),
                &mut f,
            );
        }
        for (i, m) in model.meshes().iter().enumerate() {
            let delta = m.row.dot(q) + exc.mesh_transmission_error_m[i];
            let (g, st) = backlash(delta, exc.mesh_backlash_m[i]);
            let raw = exc.mesh_stiffness_n_m[i] * g + m.damping_n_s_m * m.row.dot(v);
            let force = match st {
                ContactState::Separated => 0.0,
                ContactState::Drive => raw.max(0.0),
                ContactState::Back => raw.min(0.0),
            };
            m.row.scatter(-force, &mut f);
        }
        for &(ix, iy, ip, ratio) in &model.gyro {
            let h = ip * ratio * exc.sun_speed_rad_s;
            f[ix] -= h * v[iy];
            f[iy] += h * v[ix];
        }
        let wc = model.ratios().carrier * exc.sun_speed_rad_s;
        if model.config().gears.arrangement == Arrangement::Planetary {
            for b in model.bodies() {
                if let (Some(ix), Some(iy)) = (b.dof_index[0], b.dof_index[1]) {
                    let m = b.mass_kg;
                    f[ix] += m * (2.0 * wc * v[iy] + wc * wc * q[ix]);
                    f[iy] += m * (-2.0 * wc * v[ix] + wc * wc * q[iy]);
                    if let BodyKind::Planet(_) = b.kind {
                        f[ix] += m * wc * wc * b.centre_m[0];
                        f[iy] += m * wc * wc * b.centre_m[1];
                    }
                }
            }
        }
        f.iter()
            .zip(model.mass_diagonal())
            .map(|(f, m)| f / m)
            .collect()
    }

    fn check(cfg: &GearboxConfig) {
        let model = Model::new(cfg).unwrap();
        let n = model.dof_count();
        let mut exc = model.new_excitation();
        let angles: Vec<f64> = (0..model.bodies().len()).map(|i| 0.3 * i as f64).collect();
        model.excitation_into(&mut exc, 0.01, 942.0, 0.0, 9840.0, 1.1, &angles);
        // a state with every mesh state present: static deflection plus a perturbation
        let q0 = model.static_equilibrium(9840.0, 942.0).unwrap();
        for (scale, seed) in [(0.0, 1.0), (3e-5, 2.0), (3e-4, 3.0)] {
            let q: Vec<f64> = (0..n)
                .map(|i| q0[i] + scale * (seed * i as f64 * 0.77).sin())
                .collect();
            let v: Vec<f64> = (0..n)
                .map(|i| 1e-2 * (seed * i as f64 * 1.3).cos())
                .collect();
            let mut acc = vec![0.0; n];
            let mut out = MeshOutputs::new(model.meshes().len());
            model.accelerations(&exc, &q, &v, &mut acc, &mut out);
            let want = element_form(&model, &exc, &q, &v);
            // held on their natural branches, the meshes give the natural equations bit for
            // bit; every branch held on "no force" gives the equations without meshes, and
            // the switching functions agree in sign with the natural branch
            let natural: Vec<u8> = out.force_n.iter().map(|f| mesh_branch(*f)).collect();
            let mut held = vec![0.0; n];
            let mut out2 = MeshOutputs::new(model.meshes().len());
            model.accelerations_frozen(&exc, &q, &v, &mut held, &mut out2, &natural);
            assert_eq!(acc, held);
            assert_eq!(out.force_n, out2.force_n);
            for (i, &b) in natural.iter().enumerate() {
                let (g, nat) = model.mesh_switching(i, &exc, &q, &v, b);
                assert!(
                    g >= 0.0 && nat == b,
                    "mesh {i}: branch {b}, g {g}, natural {nat}"
                );
                // the one-mesh evaluation (exc was built at mesh angle 1.1) is the same
                let mut basis = HarmonicBasis::new(0.0, 0);
                let one = model.mesh_switching_at_angle(i, 1.1, &mut basis, &q, &v, b);
                assert_eq!(one, Some((g, nat)), "mesh {i}");
            }
            let off = vec![MESH_BRANCH_OFF; model.meshes().len()];
            model.accelerations_frozen(&exc, &q, &v, &mut held, &mut out2, &off);
            let mut free = exc.clone();
            free.mesh_backlash_m.fill(1.0);
            let mut without = vec![0.0; n];
            model.accelerations(&free, &q, &v, &mut without, &mut out2);
            assert_eq!(without, held);
            let scale_a = want.iter().fold(0.0f64, |m, a| m.max(a.abs()));
            for i in 0..n {
                assert!(
                    (acc[i] - want[i]).abs() <= 1e-11 * scale_a,
                    "{}: {} vs {}",
                    model.dof_labels()[i],
                    acc[i],
                    want[i]
                );
            }
        }
    }

    /// The support product (diagonals plus symmetric off-diagonal pairs) equals the dense
    /// `K q + C v` of the support rows assembled entry by entry (`K = Σ k r rᵀ`, the
    /// definition in docs/model.md §7) to 1e-12 of the product's magnitude, in the star
    /// default (every support on one body) and in the planetary arrangement, where each
    /// planet bearing couples a planet to the carrier (off-diagonal blocks between bodies).
    #[test]
    fn support_product_equals_the_dense_assembled_matrices() {
        let star = GearboxConfig::embedded_default();
        let mut planetary = star.clone();
        planetary.gears.arrangement = Arrangement::Planetary;
        for (cfg, couples) in [(&star, false), (&planetary, true)] {
            let model = Model::new(cfg).unwrap();
            assert!(model.flex.is_none());
            let n = model.dof_count();
            let sm = &model.support_matrix;
            assert_eq!(sm.dim(), n);
            // the dense matrices from the rows, and whether some row spans two bodies
            let mut k = DMatrix::<f64>::zeros(n, n);
            let mut c = DMatrix::<f64>::zeros(n, n);
            let body_of = |i: usize| {
                model
                    .bodies()
                    .iter()
                    .position(|b| b.dof_index.contains(&Some(i)))
                    .unwrap()
            };
            let mut two_bodies = false;
            for r in model.support_rows() {
                let row = &r.row;
                for a in 0..row.len {
                    let i = row.idx[a] as usize;
                    two_bodies |= body_of(i) != body_of(row.idx[0] as usize);
                    for b in 0..row.len {
                        let j = row.idx[b] as usize;
                        k[(i, j)] += r.stiffness * row.coef[a] * row.coef[b];
                        c[(i, j)] += r.damping * row.coef[a] * row.coef[b];
                    }
                }
            }
            assert_eq!(two_bodies, couples, "{:?}", cfg.gears.arrangement);
            let (kd, cd) = sm.dense();
            let scale_k = k.iter().fold(0.0f64, |m, x| m.max(x.abs()));
            let scale_c = c.iter().fold(0.0f64, |m, x| m.max(x.abs()));
            assert!((&kd - &k).amax() <= 1e-14 * scale_k);
            assert!((&cd - &c).amax() <= 1e-14 * scale_c);
            for seed in [1.0, 2.0, 3.0] {
                let q = DVector::from_fn(n, |i, _| 1e-5 * (seed * i as f64 * 0.77).sin());
                let v = DVector::from_fn(n, |i, _| 1e-2 * (seed * i as f64 * 1.3).cos());
                let want = &k * &q + &c * &v;
                let mag = k.abs() * q.abs() + c.abs() * v.abs();
                let mut f = vec![0.0; n];
                sm.apply_negative_from(&vec![0.0; n], q.as_slice(), v.as_slice(), &mut f);
                for i in 0..n {
                    assert!(
                        (-f[i] - want[i]).abs() <= 1e-12 * mag.max(),
                        "{}: {} vs {}",
                        model.dof_labels()[i],
                        -f[i],
                        want[i]
                    );
                }
            }
        }
    }

    /// The assembled support matrix and the windowed mesh rows reproduce the element-by-element
    /// equations of motion to round-off, for the 42-DOF default, its planetary variant (planet
    /// bearings coupling planets and carrier) and for a 3-DOF model (one
    /// planet, torsional) whose state is shorter than a window.
    #[test]
    fn assembled_equations_equal_the_element_form() {
        let base = GearboxConfig::embedded_default();
        check(&base);
        let mut planetary = base.clone();
        planetary.gears.arrangement = Arrangement::Planetary;
        check(&planetary);
        let mut c = base.clone();
        c.set_path("bodies.dof_set", "torsional").unwrap();
        check(&c);
        c.gears.planet_angles_deg = vec![0.0];
        c.unbalance.planets.truncate(1);
        assert_eq!(Model::new(&c).unwrap().dof_count(), 3);
        check(&c);
    }
}
