//! The local correction of [`EventRk`](super::EventRk): the impulses of a group of switching
//! elements integrated in the coordinates of their rows.

use super::root::illinois;
use super::{EVENT_TIME_TOLERANCE, MAX_SPLITS_PER_STEP, SIMULTANEOUS_EVENT_FRACTION};
use super::{ElementTerms, EventStats, Mode, SwitchedSystem};

/// Sub-steps of the local correction per step (classic RK4 on the element impulses; one: the
/// rattle step, `h / 3` of a sample, resolves the contact pulses, docs/solver.md).
pub const LOCAL_SUBSTEPS: usize = 1;
/// Local time grid points per step: the sub-step ends and midpoints.
const LOCAL_NODES: usize = 2 * LOCAL_SUBSTEPS + 1;
/// Located local switches per group and step before the rest is integrated without
/// location.
const MAX_LOCAL_SPLITS: usize = 32;
/// Elements of the local group of one step: every switching element and its partner
/// ([`SwitchedSystem::element_partner`], the other helix half of a herringbone mesh). A step
/// with more is redone on the full state (a five-planet herringbone gearbox has 20 meshes).
pub const MAX_GROUP: usize = 20;

/// A per-element quantity of a group.
type Gv = [f64; MAX_GROUP];
/// The impulse integrals of a group: `P1 = ∫ΔF`, `P2 = ∫P1`, `P3 = ∫P2`, `P4 = ∫P3`.
type Imp = [Gv; 4];

/// `(k(t), e(t))` of each element of a group at one instant.
type Kt = [[f64; 2]; MAX_GROUP];

/// One group of the local correction (fixed size: no allocation).
#[derive(Debug, Clone, Default)]
pub(super) struct Group {
    /// Element indices.
    idx: [usize; MAX_GROUP],
    pub(super) len: usize,
    /// Mobility `W_ab = r_a M⁻¹ r_bᵀ` within the group.
    w: [[f64; MAX_GROUP]; MAX_GROUP],
    /// Row projections of the held step's ends: `r·q0, r·v0, r·a0, r·q1, r·v1, r·a1`.
    ends: [[f64; 6]; MAX_GROUP],
    /// The constant terms of each element (clearances, damping, mean stiffness).
    consts: [ElementTerms; MAX_GROUP],
    /// Held (pre-event) branch and current local branch of each element.
    held: [Mode; MAX_GROUP],
    branch: [Mode; MAX_GROUP],
    /// `(k, e)` and their rates at the local nodes (cached; `node_valid` flags).
    terms: [Kt; LOCAL_NODES],
    rates: [Kt; LOCAL_NODES],
    node_valid: [bool; LOCAL_NODES],
    /// Impulses `P1 = ∫ΔF`, `P2 = ∫ P1` (so `ζ = −W P2`, `ζ̇ = −W P1`), and `P3 = ∫ P2`,
    /// `P4 = ∫ P3` for the rest's response ([`Group::higher_impulses`]).
    p: Imp,
}

/// One part `[s0, s1]` (fractions of the step) of the local integration: the impulses and
/// their derivatives at both ends, for the cubic Hermite interpolant of the part.
struct Part {
    s0: f64,
    s1: f64,
    p: Imp,
    d0: Gv,
    p_end: Imp,
    d1: Gv,
}

impl Part {
    /// The impulses of the first `n` elements at the fraction `s` of the step (of size `h`)
    /// on the part's cubic Hermite (`P1` with `ΔF`, each next integral with the previous).
    fn impulses_at(&self, s: f64, h: f64, n: usize) -> Imp {
        let len = self.s1 - self.s0;
        let [h00, h10, h01, h11] = hermite((s - self.s0) / len, len * h);
        let mut out = self.p;
        for (k, o) in out.iter_mut().enumerate() {
            let (d0, d1) = if k == 0 {
                (&self.d0, &self.d1)
            } else {
                (&self.p[k - 1], &self.p_end[k - 1])
            };
            for y in 0..n {
                o[y] = h00 * self.p[k][y] + h10 * d0[y] + h01 * self.p_end[k][y] + h11 * d1[y];
            }
        }
        out
    }
}

/// What [`Group::locate`] looks for: the switch of element `x`, whose switching function
/// is `g_end ≤ 0` at the part's end, no later than `limit`.
#[derive(Debug, Clone, Copy)]
struct Search {
    x: usize,
    g_end: f64,
    limit: f64,
    /// The element switched at the part's start (its function is zero there to round-off;
    /// the root sought is a later one).
    fresh: bool,
}

/// Cubic Hermite basis at `s ∈ [0, 1]` of an interval of length `h`:
/// `(h00, h10 h, h01, h11 h)`.
#[inline]
fn hermite(s: f64, h: f64) -> [f64; 4] {
    let s1 = 1.0 - s;
    [
        (1.0 + 2.0 * s) * s1 * s1,
        s * s1 * s1 * h,
        s * s * (3.0 - 2.0 * s),
        -s * s * s1 * h,
    ]
}

// the loops run over parallel per-element arrays of the group
#[allow(clippy::needless_range_loop)]
impl Group {
    /// Sets the group up at the start `ta` of a held step: every element marked in
    /// `changed` (its natural branch left the held one in the step) and its partner, with
    /// their row projections of the step's ends (`states`: `q0, v0, a0` at the start,
    /// `q1, v1, a1` at the end), mobilities, constant terms and held branches (`frozen`),
    /// the impulses zero and no node evaluated. False (and nothing set) when they are more
    /// than [`MAX_GROUP`].
    ///
    /// All of a step's switching elements form one group because they are coupled through
    /// the bodies they share (the sun meshes with every planet, each planet with the sun and
    /// the ring): integrated as separate groups, each would see the others' held motion, not
    /// their impacts (docs/solver.md, *One local group per step*).
    pub(super) fn gather<S: SwitchedSystem>(
        &mut self,
        sys: &mut S,
        ta: f64,
        states: [&[f64]; 6],
        frozen: &[Mode],
        changed: &[bool],
    ) -> bool {
        self.len = 0;
        for i in 0..changed.len() {
            if !changed[i] || self.idx[..self.len].contains(&i) {
                continue;
            }
            let partner = sys
                .element_partner(i)
                .filter(|j| !self.idx[..self.len].contains(j));
            let add = 1 + partner.is_some() as usize;
            if self.len + add > MAX_GROUP {
                self.len = 0;
                return false;
            }
            self.idx[self.len] = i;
            self.len += 1;
            if let Some(j) = partner {
                self.idx[self.len] = j;
                self.len += 1;
            }
        }
        for x in 0..self.len {
            let e = self.idx[x];
            self.ends[x] = [
                sys.element_projection(e, states[0]),
                sys.element_projection(e, states[1]),
                sys.element_projection(e, states[2]),
                sys.element_projection(e, states[3]),
                sys.element_projection(e, states[4]),
                sys.element_projection(e, states[5]),
            ];
            for y in 0..self.len {
                self.w[x][y] = sys.element_mobility(e, self.idx[y]);
            }
            self.consts[x] = sys.element_terms(e, ta);
            self.held[x] = frozen[e];
            self.branch[x] = frozen[e];
            for k in 0..4 {
                self.p[k][x] = 0.0;
            }
        }
        self.node_valid = [false; LOCAL_NODES];
        true
    }

    /// The elements of the group.
    pub(super) fn members(&self) -> &[usize] {
        &self.idx[..self.len]
    }

    /// The local branch of the group's `x`-th element at the end of [`Group::integrate`].
    pub(super) fn branch_of(&self, x: usize) -> Mode {
        self.branch[x]
    }

    /// Adds the response to the group's impulses to the state `q, v`.
    pub(super) fn apply_impulses<S: SwitchedSystem>(&self, sys: &S, q: &mut [f64], v: &mut [f64]) {
        for x in 0..self.len {
            sys.apply_element_impulse(self.idx[x], self.p[0][x], self.p[1][x], q, v);
        }
    }

    /// The directions of the rest's response: adds `−M⁻¹Rᵀ P4` to `x4`, `−M⁻¹Rᵀ P3` to
    /// `x3` and `−M⁻¹Rᵀ P2` to `x2`.
    pub(super) fn higher_impulses<S: SwitchedSystem>(
        &self,
        sys: &S,
        x4: &mut [f64],
        x3: &mut [f64],
        x2: &mut [f64],
    ) {
        for x in 0..self.len {
            let e = self.idx[x];
            sys.apply_element_impulse(e, self.p[2][x], self.p[3][x], x4, x3);
            sys.apply_element_impulse(e, self.p[1][x], 0.0, x3, x2);
        }
    }

    /// The deflection correction of element `x` and its first two derivatives from the
    /// impulses `p` and `ΔF = d`: `ζ = −W P2`, `ζ̇ = −W P1`, `ζ̈ = −W ΔF`. (The next terms
    /// of the impulse response through the rest of the system, `−(r J_q M⁻¹ Rᵀ) P4 −
    /// (r J_v M⁻¹ Rᵀ) P3`, are about 0.3 % of these at one step per sample and were measured
    /// to change nothing, docs/solver.md; the state receives the rest's response, `EventRk`.)
    #[inline]
    fn correction(&self, x: usize, p: &Imp, d: Option<&Gv>) -> [f64; 3] {
        let w = &self.w[x];
        let (mut z, mut zd, mut zdd) = (0.0, 0.0, 0.0);
        for y in 0..self.len {
            z -= w[y] * p[1][y];
            zd -= w[y] * p[0][y];
            if let Some(d) = d {
                zdd -= w[y] * d[y];
            }
        }
        [z, zd, zdd]
    }

    /// The time terms of the group at the fraction `s` of the step `[ta, ta + h]`: evaluated
    /// (and cached) at the local nodes, between them the cubic Hermite of the node values and
    /// rates (nodes `h / 8` apart: for a harmonic of the mesh frequency at `ωh = 0.88` the
    /// interpolation error is about `(ωh/8)⁴/384 ≈ 4e-7` of its amplitude).
    fn terms_at<S: SwitchedSystem>(&mut self, sys: &mut S, ta: f64, h: f64, s: f64) -> Kt {
        let scaled = s * (LOCAL_NODES - 1) as f64;
        if scaled >= (LOCAL_NODES - 1) as f64 {
            self.fill_node(sys, ta, h, LOCAL_NODES - 1);
            return self.terms[LOCAL_NODES - 1];
        }
        let node = scaled as usize;
        self.fill_node(sys, ta, h, node);
        if node as f64 == scaled {
            return self.terms[node];
        }
        self.fill_node(sys, ta, h, node + 1);
        let dh = h / (LOCAL_NODES - 1) as f64;
        let [h00, h10, h01, h11] = hermite(scaled - node as f64, dh);
        let mut t = [[0.0; 2]; MAX_GROUP];
        let (a, b) = (&self.terms[node], &self.terms[node + 1]);
        let (ra, rb) = (&self.rates[node], &self.rates[node + 1]);
        for x in 0..self.len {
            for c in 0..2 {
                t[x][c] = h00 * a[x][c] + h10 * ra[x][c] + h01 * b[x][c] + h11 * rb[x][c];
            }
        }
        t
    }

    /// `(k, e)` of the group's element `x` alone at the fraction `s` of the step (as
    /// [`Group::terms_at`]).
    fn term_of<S: SwitchedSystem>(
        &mut self,
        sys: &mut S,
        ta: f64,
        h: f64,
        s: f64,
        x: usize,
    ) -> [f64; 2] {
        let scaled = s * (LOCAL_NODES - 1) as f64;
        if scaled >= (LOCAL_NODES - 1) as f64 {
            self.fill_node(sys, ta, h, LOCAL_NODES - 1);
            return self.terms[LOCAL_NODES - 1][x];
        }
        let node = scaled as usize;
        self.fill_node(sys, ta, h, node);
        if node as f64 == scaled {
            return self.terms[node][x];
        }
        self.fill_node(sys, ta, h, node + 1);
        let dh = h / (LOCAL_NODES - 1) as f64;
        let [h00, h10, h01, h11] = hermite(scaled - node as f64, dh);
        let (a, b) = (&self.terms[node][x], &self.terms[node + 1][x]);
        let (ra, rb) = (&self.rates[node][x], &self.rates[node + 1][x]);
        [
            h00 * a[0] + h10 * ra[0] + h01 * b[0] + h11 * rb[0],
            h00 * a[1] + h10 * ra[1] + h01 * b[1] + h11 * rb[1],
        ]
    }

    /// Evaluates the time terms at local node `node` unless cached.
    fn fill_node<S: SwitchedSystem>(&mut self, sys: &mut S, ta: f64, h: f64, node: usize) {
        if self.node_valid[node] {
            return;
        }
        let s = node as f64 / (LOCAL_NODES - 1) as f64;
        let tau = if node == LOCAL_NODES - 1 {
            ta + h
        } else {
            ta + s * h
        };
        for x in 0..self.len {
            let et = sys.element_terms(self.idx[x], tau);
            self.terms[node][x] = [et.k, et.e];
            self.rates[node][x] = [et.k_rate, et.e_rate];
        }
        self.node_valid[node] = true;
    }

    /// The terms of element `x` with `(k, e)` from `kt`.
    #[inline(always)]
    fn et(&self, kt: &Kt, x: usize) -> ElementTerms {
        let mut t = self.consts[x];
        (t.k, t.e) = (kt[x][0], kt[x][1]);
        t
    }

    /// The held step's row projection of element `x` and its rate at the fraction `s` of the
    /// step (of size `h`): the cubic Hermite of `r·q` with `r·v`, and of `r·v` with `r·a`.
    /// (A quintic of `r·q` with `r·v`, `r·a` changed nothing measurable, docs/solver.md.)
    #[inline]
    fn held_rows(&self, x: usize, s: f64, h: f64) -> (f64, f64) {
        let e = &self.ends[x];
        let [h00, h10, h01, h11] = hermite(s, h);
        (
            h00 * e[0] + h10 * e[1] + h01 * e[3] + h11 * e[4],
            h00 * e[1] + h10 * e[2] + h01 * e[4] + h11 * e[5],
        )
    }

    /// Deflection and rate of element `x` at `s` with the impulses `p`: the held step's
    /// (Hermite of its row projections, plus `e(t)`) and the correction ([`Group::correction`]).
    #[inline]
    fn deflection(&self, t: &ElementTerms, x: usize, s: f64, h: f64, p: &Imp) -> [f64; 4] {
        let (dq, dv) = self.held_rows(x, s, h);
        let dq = dq + t.e;
        let [z, zd, _] = self.correction(x, p, None);
        [dq, dv, z, zd]
    }

    /// Switching function of element `x` out of its current local branch at `s`, and the
    /// natural branch there.
    #[inline]
    fn switching(&self, kt: &Kt, x: usize, s: f64, h: f64, p: &Imp) -> (f64, Mode) {
        let t = self.et(kt, x);
        let [dq, dv, z, zd] = self.deflection(&t, x, s, h, p);
        t.switching(self.branch[x], dq + z, dv + zd)
    }

    /// `P1' = ΔF` of every element at `s` (the local branches held).
    #[inline]
    fn derivative(&self, kt: &Kt, s: f64, h: f64, p: &Imp) -> Gv {
        let mut d = [0.0; MAX_GROUP];
        for (x, dx) in d.iter_mut().enumerate().take(self.len) {
            if self.branch[x] == 0 && self.held[x] == 0 {
                // no force on either side
                continue;
            }
            let t = self.et(kt, x);
            let [dq, dv, z, zd] = self.deflection(&t, x, s, h, p);
            *dx = t.branch_force(self.branch[x], dq + z, dv + zd)
                - t.branch_force(self.held[x], dq, dv);
        }
        d
    }

    /// Classic RK4 on the impulses from `s0` (the impulses in `p`) to `s1`, the local
    /// branches held; returns the impulses at `s1`.
    fn rk4<S: SwitchedSystem>(&mut self, sys: &mut S, ta: f64, h: f64, s0: f64, s1: f64) -> Imp {
        let n = self.len;
        let hl = (s1 - s0) * h;
        let sm = 0.5 * (s0 + s1);
        let p = self.p;
        let t0 = self.terms_at(sys, ta, h, s0);
        let tm = self.terms_at(sys, ta, h, sm);
        let t1 = self.terms_at(sys, ta, h, s1);
        // stage `f(P) = (ΔF, P1, P2, P3)`, and `p + c f` into `out`
        let advance = |out: &mut Imp, from: &Imp, d: &Gv, c: f64| {
            for x in 0..n {
                out[0][x] = p[0][x] + c * d[x];
                for k in 1..4 {
                    out[k][x] = p[k][x] + c * from[k - 1][x];
                }
            }
        };
        let k1 = self.derivative(&t0, s0, h, &p);
        let mut a = p;
        advance(&mut a, &p, &k1, 0.5 * hl);
        let k2 = self.derivative(&tm, sm, h, &a);
        let mut b = p;
        advance(&mut b, &a, &k2, 0.5 * hl);
        let k3 = self.derivative(&tm, sm, h, &b);
        let mut c = p;
        advance(&mut c, &b, &k3, hl);
        let k4 = self.derivative(&t1, s1, h, &c);
        let mut o = p;
        let w = hl / 6.0;
        for x in 0..n {
            o[0][x] = p[0][x] + w * (k1[x] + 2.0 * k2[x] + 2.0 * k3[x] + k4[x]);
            for k in 1..4 {
                o[k][x] = p[k][x]
                    + w * (p[k - 1][x] + 2.0 * a[k - 1][x] + 2.0 * b[k - 1][x] + c[k - 1][x]);
            }
        }
        o
    }

    /// The switching time of `search.x` in `part`, at most `search.limit`, by regula falsi
    /// with the Illinois modification on the part's cubic Hermite interpolant of the
    /// impulses, to [`EVENT_TIME_TOLERANCE`] of the step ([`Search`]).
    fn locate<S: SwitchedSystem>(
        &mut self,
        sys: &mut S,
        ta: f64,
        h: f64,
        part: &Part,
        search: Search,
    ) -> f64 {
        let Search {
            x,
            g_end,
            limit,
            fresh,
        } = search;
        let len = part.s1 - part.s0;
        let hp = len * h;
        // element x's correction `ζ = −W P2`, `ζ̇ = −W P1` on the part's Hermite of the
        // impulses is the Hermite of its end values: four dot products, then O(1) per trial
        let [z0, zd0, zdd0] = self.correction(x, &part.p, Some(&part.d0));
        let [z1, zd1, zdd1] = self.correction(x, &part.p_end, Some(&part.d1));
        let zq = [z0, zd0, z1, zd1];
        let zv = [zd0, zdd0, zd1, zdd1];
        let eval = |gr: &mut Group, sys: &mut S, s: f64| {
            let u = (s - part.s0) / len;
            let [h00, h10, h01, h11] = hermite(u, hp);
            let z = h00 * zq[0] + h10 * zq[1] + h01 * zq[2] + h11 * zq[3];
            let zd = h00 * zv[0] + h10 * zv[1] + h01 * zv[2] + h11 * zv[3];
            let [k, e] = gr.term_of(sys, ta, h, s, x);
            let mut t = gr.consts[x];
            (t.k, t.e) = (k, e);
            let (dq, dv) = gr.held_rows(x, s, h);
            let dq = dq + t.e;
            t.switching(gr.branch[x], dq + z, dv + zd).0
        };
        let t0 = self.terms_at(sys, ta, h, part.s0);
        let (lo, mut glo) = (part.s0, self.switching(&t0, x, part.s0, h, &part.p).0);
        let (mut hi, mut ghi) = (part.s1, g_end);
        if limit < part.s1 {
            let g = eval(self, sys, limit);
            if g > 0.0 {
                return f64::INFINITY;
            }
            (hi, ghi) = (limit, g);
        }
        if glo <= 0.0 {
            if !fresh {
                return part.s0;
            }
            glo = f64::MIN_POSITIVE;
        }
        illinois((lo, glo), (hi, ghi, ()), EVENT_TIME_TOLERANCE, |s| {
            (eval(self, sys, s), ())
        })
        .0
    }

    /// Integrates the group's local equations over the step (`ta`, `h`) with the switches
    /// located; leaves the impulses in `p`.
    pub(super) fn integrate<S: SwitchedSystem>(
        &mut self,
        sys: &mut S,
        ta: f64,
        h: f64,
        stats: &mut EventStats,
        events: (&mut [f64; MAX_SPLITS_PER_STEP], &mut usize),
    ) {
        let n = self.len;
        let (event_times, event_count) = events;
        let mut splits = 0;
        // elements switched at the current part start: not switched back there (the state
        // integrated to a located switch sits on its surface to round-off)
        let mut fresh = [false; MAX_GROUP];
        for j in 0..LOCAL_SUBSTEPS {
            let mut s0 = j as f64 / LOCAL_SUBSTEPS as f64;
            let s1 = (j + 1) as f64 / LOCAL_SUBSTEPS as f64;
            loop {
                // elements already past their surface at the start of this part switch now
                let t0 = self.terms_at(sys, ta, h, s0);
                for x in 0..n {
                    let (g, nat) = self.switching(&t0, x, s0, h, &self.p);
                    if !fresh[x] && g <= 0.0 && nat != self.branch[x] {
                        self.branch[x] = nat;
                    }
                }
                // before the first switch every ΔF is zero: nothing to integrate
                let quiet = (0..n).all(|x| {
                    self.p[0][x] == 0.0 && self.p[1][x] == 0.0 && self.branch[x] == self.held[x]
                });
                let p_end = if quiet {
                    self.p
                } else {
                    self.rk4(sys, ta, h, s0, s1)
                };
                if splits == MAX_LOCAL_SPLITS {
                    stats.exhausted += 1;
                    self.p = p_end;
                    break;
                }
                // switching functions at the part's end on the held local branches
                let t1 = self.terms_at(sys, ta, h, s1);
                let mut any = false;
                let mut g_end = [0.0; MAX_GROUP];
                let mut target = self.branch;
                for x in 0..n {
                    let (g, nat) = self.switching(&t1, x, s1, h, &p_end);
                    g_end[x] = g;
                    if g <= 0.0 && nat != self.branch[x] {
                        any = true;
                        target[x] = nat;
                    }
                }
                if !any {
                    self.p = p_end;
                    fresh = [false; MAX_GROUP];
                    break;
                }
                // the earliest switch on the part's interpolant
                let d0 = self.derivative(&t0, s0, h, &self.p);
                let d1 = self.derivative(&t1, s1, h, &p_end);
                let part = Part {
                    s0,
                    s1,
                    p: self.p,
                    d0,
                    p_end,
                    d1,
                };
                let mut best = s1;
                let mut root = [f64::INFINITY; MAX_GROUP];
                for x in 0..n {
                    if target[x] == self.branch[x] {
                        continue;
                    }
                    let search = Search {
                        x,
                        g_end: g_end[x],
                        limit: best,
                        fresh: fresh[x],
                    };
                    let r = self.locate(sys, ta, h, &part, search);
                    root[x] = r;
                    best = best.min(r);
                }
                // the impulses at the switch on the old local branches, then the switch:
                // the part's cubic Hermite (the interpolant the switch was located on). A
                // second RK4 from `s0` to the switch cost a third of the local work; at three
                // rattle steps per sample it changed the impacting errors by under 0.01 %
                // (docs/solver.md)
                if best > s0 && !quiet {
                    self.p = part.impulses_at(best, h, n);
                }
                for x in 0..n {
                    fresh[x] = root[x] <= best + SIMULTANEOUS_EVENT_FRACTION;
                    if fresh[x] {
                        self.branch[x] = target[x];
                        stats.switches += 1;
                    }
                }
                stats.splits += 1;
                if *event_count < MAX_SPLITS_PER_STEP {
                    event_times[*event_count] = ta + best * h;
                    *event_count += 1;
                }
                splits += 1;
                if best >= s1 {
                    break;
                }
                s0 = best;
            }
        }
    }
}
