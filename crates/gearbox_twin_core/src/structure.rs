//! The sparse building blocks of the lumped model: the deflection [`Row`]s of elastic
//! elements, their contiguous [`SegmentRow`] form, the assembled [`SupportMatrix`], and the
//! bodies, mesh elements and supports that [`crate::model::Model`] and the flexible shafts
//! ([`crate::flex`]) are assembled from.

use nalgebra::{DMatrix, DVector};
use wide::f64x2;

use crate::config::Dof;
use crate::mesh::PhasedSeries;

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

    pub(crate) fn add(&mut self, idx: usize, coef: f64) {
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
    pub(crate) unsafe fn dot2_unchecked(&self, q: &[f64], v: &[f64]) -> (f64, f64) {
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
    pub(crate) unsafe fn scatter_unchecked(&self, a: f64, y: &mut [f64]) {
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
    pub(crate) unsafe fn dot2_pair_unchecked(
        &self,
        o: &SegmentRow,
        q: &[f64],
        v: &[f64],
    ) -> [(f64, f64); 2] {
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
    pub(crate) unsafe fn scatter_pair_unchecked(
        &self,
        a: f64,
        o: &SegmentRow,
        b: f64,
        y: &mut [f64],
    ) {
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
    /// The helix half's part of `phase_rad` [rad of mesh angle]: where its contact is,
    /// relative to the apex plane z = 0, along the tooth (0 for spur and helical gears).
    pub half_phase_rad: f64,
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

impl SupportRow {
    /// The force (or moment) the row carries at the state `(q, v)`, `k r·q + c r·q̇` along its
    /// axis [N, N m]: the load the body puts on its support.
    #[inline]
    pub fn force(&self, q: &[f64], v: &[f64]) -> f64 {
        let (d, dv) = self.row.dot2(q, v);
        self.stiffness * d + self.damping * dv
    }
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
