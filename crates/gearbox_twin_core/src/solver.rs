//! Time integrators for second-order systems `q̈ = a(τ, q, q̇)`.
//!
//! *What* is integrated is a closure `f(τ, q, v, a_out)`; *how* is here:
//! - [`FixedRk`]: an explicit Runge–Kutta method ([`Tableau`]: [`MERSON`], the production
//!   method, or the classic [`RK4`]) at a fixed step. Fixed cost per step: `s − 1` new
//!   right-hand-side evaluations plus the one at the step end, which the caller needs anyway
//!   for its outputs and which is the next step's first stage.
//! - [`EventRk`]: the same steps with the branch changes of a [`SwitchedSystem`] (contact
//!   onset and loss of the gear meshes) located within the step; a step without a branch
//!   change is the plain [`FixedRk`] step, bit for bit.
//! - [`Dopri5`]: Dormand–Prince 5(4) with embedded error control and PI-free standard step
//!   size adaptation. The reference method, to check the production step.
//!
//! Neither allocates after construction.

/// Largest number of stages of a [`Tableau`].
pub const MAX_STAGES: usize = 5;

/// The Butcher tableau of an explicit Runge–Kutta method with the stage values of the
/// first-order form `y = (q, q̇)`, `ẏ = (q̇, a)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Tableau {
    /// Method name as the config spells it.
    pub name: &'static str,
    /// Number of stages `s` (≤ [`MAX_STAGES`]).
    pub stages: usize,
    /// Nodes `c_i` (fractions of the step).
    pub c: [f64; MAX_STAGES],
    /// Coefficients `a_ij`, `j < i` (row `i`).
    pub a: [[f64; MAX_STAGES]; MAX_STAGES],
    /// Weights `b_i`.
    pub b: [f64; MAX_STAGES],
    /// Stability limit on the imaginary axis: `|R(iy)| ≤ 1` for `|y|` up to it, `R` being the
    /// method's stability polynomial (an undamped mode of angular frequency ω is stable at
    /// step `h` while `ωh` is below it).
    pub imaginary_stability_limit: f64,
}

impl Tableau {
    /// Right-hand-side evaluations per step: `s − 1` new stages (the first is the previous
    /// step's end evaluation) and the end evaluation.
    pub fn evaluations_per_step(&self) -> usize {
        self.stages
    }
}

/// Classic fourth-order Runge–Kutta (Kutta 1901): 4 stages, order 4. `|R(iy)| ≤ 1` up to
/// `y = 2√2`.
pub const RK4: Tableau = Tableau {
    name: "rk4",
    stages: 4,
    c: [0.0, 0.5, 0.5, 1.0, 0.0],
    a: [
        [0.0; MAX_STAGES],
        [0.5, 0.0, 0.0, 0.0, 0.0],
        [0.0, 0.5, 0.0, 0.0, 0.0],
        [0.0, 0.0, 1.0, 0.0, 0.0],
        [0.0; MAX_STAGES],
    ],
    b: [1.0 / 6.0, 1.0 / 3.0, 1.0 / 3.0, 1.0 / 6.0, 0.0],
    imaginary_stability_limit: 2.828,
};

/// Kutta–Merson (Merson 1957; Hairer, Nørsett & Wanner, *Solving ODEs I*, §II.4): 5 stages,
/// order 4. Its stability polynomial is `Σ_{k≤4} z^k/k! + z⁵/144`, so its error on a linear
/// mode at `ωh` is about `(ωh)⁵/720` per step against RK4's `(ωh)⁵/120` (one sixth), and
/// `|R(iy)| ≤ 1` up to `y ≈ 3.46` (RK4: 2.83). The production method: at one step per
/// 51.2 kHz sample it meets the accuracy criteria that RK4 needs two steps for
/// (docs/solver.md), for 5 evaluations instead of 8.
pub const MERSON: Tableau = Tableau {
    name: "merson",
    stages: 5,
    c: [0.0, 1.0 / 3.0, 1.0 / 3.0, 0.5, 1.0],
    a: [
        [0.0; MAX_STAGES],
        [1.0 / 3.0, 0.0, 0.0, 0.0, 0.0],
        [1.0 / 6.0, 1.0 / 6.0, 0.0, 0.0, 0.0],
        [1.0 / 8.0, 0.0, 3.0 / 8.0, 0.0, 0.0],
        [0.5, 0.0, -1.5, 2.0, 0.0],
    ],
    b: [1.0 / 6.0, 0.0, 0.0, 2.0 / 3.0, 1.0 / 6.0],
    imaginary_stability_limit: 3.464,
};

/// Scratch buffers of a fixed-step explicit Runge–Kutta method ([`Tableau`]).
#[derive(Debug, Clone)]
pub struct FixedRk {
    tableau: Tableau,
    qt: Vec<f64>,
    /// Stage velocities `V_i` (stage `i` at `i n`, from stage 2).
    sv: Vec<f64>,
    /// Stage accelerations `A_i`.
    sa: Vec<f64>,
}

impl FixedRk {
    /// Buffers for `n` DOFs.
    pub fn new(n: usize, tableau: Tableau) -> Self {
        assert!(
            (1..=MAX_STAGES).contains(&tableau.stages),
            "1 to {MAX_STAGES} stages"
        );
        FixedRk {
            tableau,
            qt: vec![0.0; n],
            sv: vec![0.0; n * tableau.stages],
            sa: vec![0.0; n * tableau.stages],
        }
    }

    /// The method.
    pub fn tableau(&self) -> &Tableau {
        &self.tableau
    }

    /// One step of size `h` from `start = (q0, v0, a0)` at `tau` (with `a0` the right-hand
    /// side there) into `q`, `v`. Stage `i` is evaluated at `tau + c_i h`, or at `t_end` (the
    /// caller's time grid) where `c_i = 1`. No allocation.
    #[allow(clippy::too_many_arguments)]
    pub fn step_into<F>(
        &mut self,
        f: &mut F,
        tau: f64,
        t_end: f64,
        h: f64,
        start: (&[f64], &[f64], &[f64]),
        q: &mut [f64],
        v: &mut [f64],
    ) where
        F: FnMut(f64, &[f64], &[f64], &mut [f64]),
    {
        let (q0, v0, a0) = start;
        let n = q0.len();
        let tab = self.tableau;
        for i in 1..tab.stages {
            // Q_i = q0 + h Σ a_ij V_j, V_i = v0 + h Σ a_ij A_j (V_1 = v0, A_1 = a0), one pass
            // each; V_i goes straight into its stage slot
            let (sv_done, sv_rest) = self.sv.split_at_mut(i * n);
            let (sa_done, sa_rest) = self.sa.split_at_mut(i * n);
            let (tq, tv, m) = stage_terms(h, &tab.a[i][..i], (v0, a0), (sv_done, sa_done), n);
            let vi = &mut sv_rest[..n];
            combine(&mut self.qt, q0, &tq[..m]);
            combine(vi, v0, &tv[..m]);
            let t = if tab.c[i] == 1.0 {
                t_end
            } else {
                tau + tab.c[i] * h
            };
            f(t, &self.qt, vi, &mut sa_rest[..n]);
        }
        let (tq, tv, m) = stage_terms(h, &tab.b[..tab.stages], (v0, a0), (&self.sv, &self.sa), n);
        combine(q, q0, &tq[..m]);
        combine(v, v0, &tv[..m]);
    }
}

/// Weighted stage terms of [`combine`]: up to [`MAX_STAGES`] pairs `(h w, x)`.
type StageTerms<'a> = [(f64, &'a [f64]); MAX_STAGES];

/// The nonzero `h w_j` of `weights` (one per stage, from stage 1) with stage `j`'s velocity
/// and acceleration, as the terms of [`combine`] for the positions and the velocities, and
/// their count. Stage 1 is `first = (v0, a0)`; stage `j ≥ 2` is at `j n` in `stored`.
#[inline(always)]
fn stage_terms<'a>(
    h: f64,
    weights: &[f64],
    first: (&'a [f64], &'a [f64]),
    stored: (&'a [f64], &'a [f64]),
    n: usize,
) -> (StageTerms<'a>, StageTerms<'a>, usize) {
    let empty: &[f64] = &[];
    let (mut tq, mut tv) = ([(0.0, empty); MAX_STAGES], [(0.0, empty); MAX_STAGES]);
    let mut m = 0;
    for (j, &wj) in weights.iter().enumerate() {
        let w = h * wj;
        if w != 0.0 {
            let (vj, aj) = if j == 0 {
                first
            } else {
                (&stored.0[j * n..(j + 1) * n], &stored.1[j * n..(j + 1) * n])
            };
            tq[m] = (w, vj);
            tv[m] = (w, aj);
            m += 1;
        }
    }
    (tq, tv, m)
}

/// `out = base + Σ w_j x_j` (summed left to right) in one pass over the vectors.
#[inline(always)]
fn combine(out: &mut [f64], base: &[f64], terms: &[(f64, &[f64])]) {
    match *terms {
        [] => out.copy_from_slice(base),
        [(w0, x0)] => {
            for ((o, b), a) in out.iter_mut().zip(base).zip(x0) {
                *o = b + w0 * a;
            }
        }
        [(w0, x0), (w1, x1)] => {
            for (((o, b), a), c) in out.iter_mut().zip(base).zip(x0).zip(x1) {
                *o = b + w0 * a + w1 * c;
            }
        }
        [(w0, x0), (w1, x1), (w2, x2)] => {
            for ((((o, b), a), c), d) in out.iter_mut().zip(base).zip(x0).zip(x1).zip(x2) {
                *o = b + w0 * a + w1 * c + w2 * d;
            }
        }
        _ => {
            out.copy_from_slice(base);
            for &(w, x) in terms {
                axpy(w, x, out);
            }
        }
    }
}

/// `y += w x`.
#[inline(always)]
fn axpy(w: f64, x: &[f64], y: &mut [f64]) {
    for (yi, xi) in y.iter_mut().zip(x) {
        *yi += w * xi;
    }
}

/// Statistics of an adaptive integration.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct AdaptiveStats {
    /// Accepted steps.
    pub accepted: u64,
    /// Rejected steps.
    pub rejected: u64,
}

/// Dormand–Prince 5(4) for `y = (q, v)`, `y' = (v, a)`.
#[derive(Debug, Clone)]
pub struct Dopri5 {
    /// Relative tolerance.
    pub rtol: f64,
    /// Absolute tolerance on displacements [m or rad].
    pub atol_q: f64,
    /// Absolute tolerance on velocities.
    pub atol_v: f64,
    /// Current step proposal.
    pub h: f64,
    /// Smallest step allowed before reporting failure.
    pub h_min: f64,
    k: [Vec<f64>; 7],
    kv: [Vec<f64>; 7],
    qt: Vec<f64>,
    vt: Vec<f64>,
    q5: Vec<f64>,
    v5: Vec<f64>,
    /// Counters.
    pub stats: AdaptiveStats,
}

const C: [f64; 7] = [0.0, 1.0 / 5.0, 3.0 / 10.0, 4.0 / 5.0, 8.0 / 9.0, 1.0, 1.0];
const A: [[f64; 6]; 7] = [
    [0.0; 6],
    [1.0 / 5.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    [3.0 / 40.0, 9.0 / 40.0, 0.0, 0.0, 0.0, 0.0],
    [44.0 / 45.0, -56.0 / 15.0, 32.0 / 9.0, 0.0, 0.0, 0.0],
    [
        19372.0 / 6561.0,
        -25360.0 / 2187.0,
        64448.0 / 6561.0,
        -212.0 / 729.0,
        0.0,
        0.0,
    ],
    [
        9017.0 / 3168.0,
        -355.0 / 33.0,
        46732.0 / 5247.0,
        49.0 / 176.0,
        -5103.0 / 18656.0,
        0.0,
    ],
    [
        35.0 / 384.0,
        0.0,
        500.0 / 1113.0,
        125.0 / 192.0,
        -2187.0 / 6784.0,
        11.0 / 84.0,
    ],
];
const B5: [f64; 7] = [
    35.0 / 384.0,
    0.0,
    500.0 / 1113.0,
    125.0 / 192.0,
    -2187.0 / 6784.0,
    11.0 / 84.0,
    0.0,
];
const B4: [f64; 7] = [
    5179.0 / 57600.0,
    0.0,
    7571.0 / 16695.0,
    393.0 / 640.0,
    -92097.0 / 339200.0,
    187.0 / 2100.0,
    1.0 / 40.0,
];

/// Error of the adaptive integrator.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
#[error("reference integrator step fell below {h_min:e} s at τ = {tau:e} s")]
pub struct StepTooSmall {
    /// Where.
    pub tau: f64,
    /// Minimum step.
    pub h_min: f64,
}

impl Dopri5 {
    /// Buffers for `n` DOFs.
    pub fn new(n: usize, rtol: f64, h0: f64) -> Self {
        let z = || vec![0.0; n];
        Dopri5 {
            rtol,
            atol_q: 1e-12,
            atol_v: 1e-9,
            h: h0,
            h_min: 1e-12,
            k: [z(), z(), z(), z(), z(), z(), z()],
            kv: [z(), z(), z(), z(), z(), z(), z()],
            qt: z(),
            vt: z(),
            q5: z(),
            v5: z(),
            stats: AdaptiveStats::default(),
        }
    }

    /// Integrates from `tau0` to `tau1` in place.
    pub fn integrate<F>(
        &mut self,
        f: &mut F,
        tau0: f64,
        tau1: f64,
        q: &mut [f64],
        v: &mut [f64],
    ) -> Result<(), StepTooSmall>
    where
        F: FnMut(f64, &[f64], &[f64], &mut [f64]),
    {
        let n = q.len();
        let mut tau = tau0;
        self.kv[0].copy_from_slice(v);
        f(tau, q, v, &mut self.k[0]);
        while tau < tau1 - 1e-15 * tau1.abs().max(1.0) {
            let h = self.h.min(tau1 - tau);
            for s in 1..7 {
                for i in 0..n {
                    let mut dq = 0.0;
                    let mut dv = 0.0;
                    for (j, a) in A[s][..s].iter().enumerate() {
                        dq += a * self.kv[j][i];
                        dv += a * self.k[j][i];
                    }
                    self.qt[i] = q[i] + h * dq;
                    self.vt[i] = v[i] + h * dv;
                }
                self.kv[s].copy_from_slice(&self.vt);
                let (head, tail) = self.k.split_at_mut(s);
                let _ = head;
                f(tau + C[s] * h, &self.qt, &self.vt, &mut tail[0]);
            }
            // 5th-order solution is the last stage point (FSAL)
            self.q5.copy_from_slice(&self.qt);
            self.v5.copy_from_slice(&self.vt);
            let mut err: f64 = 0.0;
            for i in 0..n {
                let mut eq = 0.0;
                let mut ev = 0.0;
                for s in 0..7 {
                    eq += (B5[s] - B4[s]) * self.kv[s][i];
                    ev += (B5[s] - B4[s]) * self.k[s][i];
                }
                let sq = self.atol_q + self.rtol * q[i].abs().max(self.q5[i].abs());
                let sv = self.atol_v + self.rtol * v[i].abs().max(self.v5[i].abs());
                err = err.max((h * eq / sq).abs()).max((h * ev / sv).abs());
            }
            if !err.is_finite() {
                err = 1e10;
            }
            if err <= 1.0 {
                tau += h;
                q.copy_from_slice(&self.q5);
                v.copy_from_slice(&self.v5);
                let (k0, k6) = self.k.split_at_mut(6);
                k0[0].copy_from_slice(&k6[0]);
                let (v0, v6) = self.kv.split_at_mut(6);
                v0[0].copy_from_slice(&v6[0]);
                self.stats.accepted += 1;
            } else {
                self.stats.rejected += 1;
            }
            let fac = if err == 0.0 {
                5.0
            } else {
                (0.9 * err.powf(-0.2)).clamp(0.2, 5.0)
            };
            self.h = h * fac;
            if self.h < self.h_min {
                return Err(StepTooSmall {
                    tau,
                    h_min: self.h_min,
                });
            }
        }
        Ok(())
    }
}

/// Branch (mode) of one switching element of a [`SwitchedSystem`], e.g. a mesh's contact
/// branch (0 = no force, 1 = drive flank, 2 = back flank).
pub type Mode = u8;

/// A second-order system whose right-hand side is smooth except where one of its *elements*
/// (gear meshes) switches between branches, each branch being a smooth formula that extends
/// beyond its switching surface (the dead zone, the contact onset with its damping jump, the
/// no-tension clip). [`EventRk`] integrates it with the switching times located within the
/// step.
pub trait SwitchedSystem {
    /// The natural right-hand side at a stage: every element on the branch its state is in.
    fn rhs(&mut self, tau: f64, q: &[f64], v: &[f64], a: &mut [f64]);
    /// The natural right-hand side at the end of a step (by default [`SwitchedSystem::rhs`]);
    /// it is the next step's first stage and the step's output evaluation.
    fn rhs_end(&mut self, tau: f64, q: &[f64], v: &[f64], a: &mut [f64]) {
        self.rhs(tau, q, v, a)
    }
    /// Whether [`SwitchedSystem::rhs_end`] is [`SwitchedSystem::rhs`] (so that a stage-type
    /// evaluation at the step end on the natural branches can stand for it).
    fn end_is_stage(&self) -> bool {
        true
    }
    /// The right-hand side with every element held on the branch `frozen[i]` whatever its
    /// state (the smooth extension of that branch).
    fn rhs_frozen(&mut self, tau: f64, q: &[f64], v: &[f64], a: &mut [f64], frozen: &[Mode]);
    /// The natural branch of every element at the last [`SwitchedSystem::rhs_end`] or
    /// [`SwitchedSystem::rhs_frozen`] evaluation.
    fn modes(&self, out: &mut [Mode]);
    /// Switching function of `element` out of branch `mode` at `(tau, q, v)`: positive while
    /// the element stays on `mode`, continuous in the state; and the natural branch there.
    fn switching(
        &mut self,
        element: usize,
        mode: Mode,
        tau: f64,
        q: &[f64],
        v: &[f64],
    ) -> (f64, Mode);
    /// Whether [`EventRk`] may correct a step through the rows of its switching elements
    /// alone (the local correction, docs/solver.md): the acceleration is `M⁻¹` times a
    /// generalized force to which element `i` adds `−r_iᵀ F_i` with the law of
    /// [`ElementTerms`], `M` constant. When false (the default) a step with a branch change
    /// is redone on the full state.
    fn local_supported(&self) -> bool {
        false
    }
    /// The element that shares both bodies' windows with element `i` and switches with it
    /// (the other helix half of a herringbone mesh), kept coupled in the local correction.
    fn element_partner(&self, _element: usize) -> Option<usize> {
        None
    }
    /// `r_i · x`: the row of element `i` applied to a state vector.
    fn element_projection(&self, _element: usize, _x: &[f64]) -> f64 {
        0.0
    }
    /// The mobility `W_ij = r_i M⁻¹ r_jᵀ` of two elements (the deflection acceleration of
    /// element `i` per unit force of element `j`, which acts as `−r_jᵀ F_j`).
    fn element_mobility(&self, _i: usize, _j: usize) -> f64 {
        0.0
    }
    /// The time-only terms of element `i` at `tau`.
    fn element_terms(&mut self, _element: usize, _tau: f64) -> ElementTerms {
        ElementTerms::default()
    }
    /// Adds the response to force impulses of element `i` to a state: `q −= M⁻¹ r_iᵀ p2`,
    /// `v −= M⁻¹ r_iᵀ p1`, with `p1 = ∫ ΔF dt` and `p2 = ∫ (t_end − t) ΔF dt`.
    fn apply_element_impulse(
        &self,
        _element: usize,
        _p1: f64,
        _p2: f64,
        _q: &mut [f64],
        _v: &mut [f64],
    ) {
    }
}

/// Time-only terms of one switching element at one instant, for the local correction of
/// [`EventRk`] ([`SwitchedSystem::element_terms`]): the element is a spring-damper along one
/// row `r` of the state with a dead zone, `F = k (δ − b_drive) + c r·q̇` on the drive branch
/// (δ > b_drive), `F = k (δ + b_back) + c r·q̇` on the back branch (δ < −b_back), `F = 0`
/// between, and no tension (the force is clipped at zero where the branch formula changes
/// sign), `δ = r·q + e(t)`. A gear mesh with backlash `b` has `b_drive = b_back = b`.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct ElementTerms {
    /// Stiffness `k(t)`.
    pub k: f64,
    /// Offset `e(t)` of the deflection (transmission error).
    pub e: f64,
    /// `dk/dt` (for the interpolation of the time terms between the local nodes).
    pub k_rate: f64,
    /// `de/dt`.
    pub e_rate: f64,
    /// Drive-side clearance.
    pub b_drive: f64,
    /// Back-side clearance (`f64::INFINITY` for a one-sided contact).
    pub b_back: f64,
    /// Damping `c` (acts in contact only).
    pub c: f64,
    /// Mean stiffness `k̄` (scales the clip part of the switching function to metres).
    pub k_mean: f64,
}

impl ElementTerms {
    /// The force on `branch` (its smooth extension) at deflection `delta` and rate `rate`.
    #[inline]
    pub fn branch_force(&self, branch: Mode, delta: f64, rate: f64) -> f64 {
        match branch {
            1 => self.k * (delta - self.b_drive) + self.c * rate,
            2 => self.k * (delta + self.b_back) + self.c * rate,
            _ => 0.0,
        }
    }

    /// Switching function out of `branch` (positive while the element stays on it, the
    /// same definition as the gear mesh's, `Model::mesh_switching`) and the natural branch.
    #[inline]
    pub fn switching(&self, branch: Mode, delta: f64, rate: f64) -> (f64, Mode) {
        let inv_k = 1.0 / self.k_mean;
        let gd =
            (delta - self.b_drive).min((self.k * (delta - self.b_drive) + self.c * rate) * inv_k);
        let gb =
            (-delta - self.b_back).min(-(self.k * (delta + self.b_back) + self.c * rate) * inv_k);
        let natural = if gd > 0.0 {
            1
        } else if gb > 0.0 {
            2
        } else {
            0
        };
        let g = match branch {
            1 => gd,
            2 => gb,
            _ => -gd.max(gb),
        };
        (g, natural)
    }
}

/// Sub-steps of the local correction per step (classic RK4 on the element impulses).
pub const LOCAL_SUBSTEPS: usize = 4;
/// Local time grid points per step: the sub-step ends and midpoints.
const LOCAL_NODES: usize = 2 * LOCAL_SUBSTEPS + 1;
/// Located local switches per group and step before the rest is integrated without
/// location.
const MAX_LOCAL_SPLITS: usize = 32;
/// Elements of one local group: a switching element and its partner
/// ([`SwitchedSystem::element_partner`], the other helix half of a herringbone mesh).
pub const MAX_GROUP: usize = 2;

/// A per-element quantity of a group.
type Gv = [f64; MAX_GROUP];
/// `(k(t), e(t))` of each element of a group at one instant.
type Kt = [[f64; 2]; MAX_GROUP];

/// One group of the local correction (fixed size: no allocation).
#[derive(Debug, Clone, Default)]
struct Group {
    /// Element indices.
    idx: [usize; MAX_GROUP],
    len: usize,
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
    /// Impulses `P1 = ∫ΔF`, `P2 = ∫ P1` (so `ζ = −W P2`, `ζ̇ = −W P1`).
    p1: Gv,
    p2: Gv,
}

/// One part `[s0, s1]` (fractions of the step) of the local integration: the impulses and
/// their derivatives at both ends, for the cubic Hermite interpolant of the part.
struct Part {
    s0: f64,
    s1: f64,
    p: (Gv, Gv),
    d0: Gv,
    p_end: (Gv, Gv),
    d1: Gv,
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

    /// Deflection and rate of element `x` at `s` with the impulses `p1, p2`: the held step's
    /// (Hermite of its row projections, plus `e(t)`) and the correction `−W P`.
    #[inline]
    fn deflection(&self, t: &ElementTerms, x: usize, s: f64, h: f64, p1: &Gv, p2: &Gv) -> [f64; 4] {
        let [h00, h10, h01, h11] = hermite(s, h);
        let e = &self.ends[x];
        let dq = h00 * e[0] + h10 * e[1] + h01 * e[3] + h11 * e[4] + t.e;
        let dv = h00 * e[1] + h10 * e[2] + h01 * e[4] + h11 * e[5];
        let (mut z, mut zd) = (0.0, 0.0);
        for y in 0..self.len {
            z -= self.w[x][y] * p2[y];
            zd -= self.w[x][y] * p1[y];
        }
        [dq, dv, z, zd]
    }

    /// Switching function of element `x` out of its current local branch at `s`, and the
    /// natural branch there.
    #[inline]
    fn switching(&self, kt: &Kt, x: usize, s: f64, h: f64, p1: &Gv, p2: &Gv) -> (f64, Mode) {
        let t = self.et(kt, x);
        let [dq, dv, z, zd] = self.deflection(&t, x, s, h, p1, p2);
        t.switching(self.branch[x], dq + z, dv + zd)
    }

    /// `P1' = ΔF` of every element at `s` (the local branches held).
    #[inline]
    fn derivative(&self, kt: &Kt, s: f64, h: f64, p1: &Gv, p2: &Gv) -> Gv {
        let mut d = [0.0; MAX_GROUP];
        for (x, dx) in d.iter_mut().enumerate().take(self.len) {
            let t = self.et(kt, x);
            let [dq, dv, z, zd] = self.deflection(&t, x, s, h, p1, p2);
            *dx = t.branch_force(self.branch[x], dq + z, dv + zd)
                - t.branch_force(self.held[x], dq, dv);
        }
        d
    }

    /// Classic RK4 on `(P1, P2)` from `s0` (the impulses in `p1, p2`) to `s1`, the local
    /// branches held; returns the impulses at `s1`.
    fn rk4<S: SwitchedSystem>(
        &mut self,
        sys: &mut S,
        ta: f64,
        h: f64,
        s0: f64,
        s1: f64,
    ) -> (Gv, Gv) {
        let n = self.len;
        let hl = (s1 - s0) * h;
        let sm = 0.5 * (s0 + s1);
        let (p1, p2) = (self.p1, self.p2);
        let t0 = self.terms_at(sys, ta, h, s0);
        let tm = self.terms_at(sys, ta, h, sm);
        let t1 = self.terms_at(sys, ta, h, s1);
        let k1 = self.derivative(&t0, s0, h, &p1, &p2);
        let (mut a1, mut a2) = (p1, p2);
        for x in 0..n {
            a1[x] = p1[x] + 0.5 * hl * k1[x];
            a2[x] = p2[x] + 0.5 * hl * p1[x];
        }
        let k2 = self.derivative(&tm, sm, h, &a1, &a2);
        let (mut b1, mut b2) = (p1, p2);
        for x in 0..n {
            b1[x] = p1[x] + 0.5 * hl * k2[x];
            b2[x] = p2[x] + 0.5 * hl * a1[x];
        }
        let k3 = self.derivative(&tm, sm, h, &b1, &b2);
        let (mut c1, mut c2) = (p1, p2);
        for x in 0..n {
            c1[x] = p1[x] + hl * k3[x];
            c2[x] = p2[x] + hl * b1[x];
        }
        let k4 = self.derivative(&t1, s1, h, &c1, &c2);
        let (mut o1, mut o2) = (p1, p2);
        for x in 0..n {
            o1[x] = p1[x] + hl / 6.0 * (k1[x] + 2.0 * k2[x] + 2.0 * k3[x] + k4[x]);
            o2[x] = p2[x] + hl / 6.0 * (p1[x] + 2.0 * a1[x] + 2.0 * b1[x] + c1[x]);
        }
        (o1, o2)
    }

    /// The switching time of element `x` in `part` (its function `g_end ≤ 0` at the part's
    /// end), at most `limit`, by regula falsi with the Illinois modification on the part's
    /// cubic Hermite interpolant of the impulses, to [`EVENT_TIME_TOLERANCE`] of the step.
    /// `fresh`: the element switched at the part's start (its function is zero there to
    /// round-off; the root sought is a later one).
    #[allow(clippy::too_many_arguments)]
    fn locate<S: SwitchedSystem>(
        &mut self,
        sys: &mut S,
        ta: f64,
        h: f64,
        x: usize,
        part: &Part,
        g_end: f64,
        limit: f64,
        fresh: bool,
    ) -> f64 {
        let len = part.s1 - part.s0;
        let hp = len * h;
        let eval = |gr: &mut Group, sys: &mut S, s: f64| {
            let u = (s - part.s0) / len;
            let [h00, h10, h01, h11] = hermite(u, hp);
            let (mut p1, mut p2) = (part.p.0, part.p.1);
            for y in 0..gr.len {
                p1[y] =
                    h00 * part.p.0[y] + h10 * part.d0[y] + h01 * part.p_end.0[y] + h11 * part.d1[y];
                p2[y] = h00 * part.p.1[y]
                    + h10 * part.p.0[y]
                    + h01 * part.p_end.1[y]
                    + h11 * part.p_end.0[y];
            }
            let kt = gr.terms_at(sys, ta, h, s);
            gr.switching(&kt, x, s, h, &p1, &p2).0
        };
        let t0 = self.terms_at(sys, ta, h, part.s0);
        let (mut lo, mut glo) = (
            part.s0,
            self.switching(&t0, x, part.s0, h, &part.p.0, &part.p.1).0,
        );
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
        let mut side = 0i8;
        for _ in 0..60 {
            if hi - lo <= EVENT_TIME_TOLERANCE || ghi == 0.0 {
                break;
            }
            let mut s = hi - ghi * (hi - lo) / (ghi - glo);
            if !(s > lo && s < hi) {
                s = 0.5 * (lo + hi);
            }
            let g = eval(self, sys, s);
            if g > 0.0 {
                (lo, glo) = (s, g);
                if side == -1 {
                    ghi *= 0.5;
                }
                side = -1;
            } else {
                (hi, ghi) = (s, g);
                if side == 1 {
                    glo *= 0.5;
                }
                side = 1;
            }
        }
        hi
    }

    /// Integrates the group's local equations over the step (`ta`, `h`) with the switches
    /// located; leaves the impulses in `p1, p2`.
    fn integrate<S: SwitchedSystem>(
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
                    let (g, nat) = self.switching(&t0, x, s0, h, &self.p1, &self.p2);
                    if !fresh[x] && g <= 0.0 && nat != self.branch[x] {
                        self.branch[x] = nat;
                    }
                }
                // before the first switch every ΔF is zero: nothing to integrate
                let quiet = (0..n).all(|x| {
                    self.p1[x] == 0.0 && self.p2[x] == 0.0 && self.branch[x] == self.held[x]
                });
                let (p1, p2) = if quiet {
                    (self.p1, self.p2)
                } else {
                    self.rk4(sys, ta, h, s0, s1)
                };
                if splits == MAX_LOCAL_SPLITS {
                    stats.exhausted += 1;
                    (self.p1, self.p2) = (p1, p2);
                    break;
                }
                // switching functions at the part's end on the held local branches
                let t1 = self.terms_at(sys, ta, h, s1);
                let mut any = false;
                let mut g_end = [0.0; MAX_GROUP];
                let mut target = self.branch;
                for x in 0..n {
                    let (g, nat) = self.switching(&t1, x, s1, h, &p1, &p2);
                    g_end[x] = g;
                    if g <= 0.0 && nat != self.branch[x] {
                        any = true;
                        target[x] = nat;
                    }
                }
                if !any {
                    (self.p1, self.p2) = (p1, p2);
                    fresh = [false; MAX_GROUP];
                    break;
                }
                // the earliest switch on the part's interpolant
                let d0 = self.derivative(&t0, s0, h, &self.p1, &self.p2);
                let d1 = self.derivative(&t1, s1, h, &p1, &p2);
                let part = Part {
                    s0,
                    s1,
                    p: (self.p1, self.p2),
                    d0,
                    p_end: (p1, p2),
                    d1,
                };
                let mut best = s1;
                let mut root = [f64::INFINITY; MAX_GROUP];
                for x in 0..n {
                    if target[x] == self.branch[x] {
                        continue;
                    }
                    let r = self.locate(sys, ta, h, x, &part, g_end[x], best, fresh[x]);
                    root[x] = r;
                    best = best.min(r);
                }
                // integrate to the switch on the old local branches, then switch
                if best > s0 && !quiet {
                    (self.p1, self.p2) = self.rk4(sys, ta, h, s0, best);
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

/// Largest number of located events (splits) in one step; past it the rest of the step
/// is integrated as without event location.
pub const MAX_SPLITS_PER_STEP: usize = 8;
/// Switching times are located to this fraction of the (sub)step.
pub const EVENT_TIME_TOLERANCE: f64 = 1e-5;
/// Elements switching within this fraction of the (sub)step after the earliest switch
/// (the two helix halves of a planet, say) switch together with it.
pub const SIMULTANEOUS_EVENT_FRACTION: f64 = 1e-4;

/// Counters of [`EventRk`].
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct EventStats {
    /// Steps taken.
    pub steps: u64,
    /// Steps in which a branch change was detected (and located).
    pub steps_with_events: u64,
    /// Located switching times (a simultaneous switch of several elements counts once).
    pub splits: u64,
    /// Element switches applied at located times.
    pub switches: u64,
    /// Steps that hit [`MAX_SPLITS_PER_STEP`] (or the local correction's split limit).
    pub exhausted: u64,
    /// Right-hand-side evaluations spent on event handling (beyond the plain step's).
    pub extra_rhs: u64,
    /// Steps with events corrected locally through the switching elements' rows.
    pub local_corrections: u64,
    /// Elements integrated in those corrections (switching ones and coupled neighbours).
    pub local_elements: u64,
    /// Steps with events redone on the full state (the local correction not applicable).
    pub full_resteps: u64,
}

impl EventStats {
    /// The counts of `self` and `other` added.
    pub fn merged(&self, other: &EventStats) -> EventStats {
        EventStats {
            steps: self.steps + other.steps,
            steps_with_events: self.steps_with_events + other.steps_with_events,
            splits: self.splits + other.splits,
            switches: self.switches + other.switches,
            exhausted: self.exhausted + other.exhausted,
            extra_rhs: self.extra_rhs + other.extra_rhs,
            local_corrections: self.local_corrections + other.local_corrections,
            local_elements: self.local_elements + other.local_elements,
            full_resteps: self.full_resteps + other.full_resteps,
        }
    }
}

/// A fixed-step explicit Runge–Kutta method ([`FixedRk`]) with location of branch changes
/// of a [`SwitchedSystem`].
///
/// Each step is first taken exactly as [`FixedRk::step_into`] does, followed by the natural end
/// evaluation (which the caller needs anyway). When no element's branch differs between the
/// step's start and end, that is the result: the trajectory is the plain fixed-step one, bit for
/// bit. While [`EventRk::held_stages`] is set (the caller sets it while the elements rattle)
/// the stages are evaluated on the start branches instead, with the natural branch of every
/// element watched at every stage (equal to the plain step, bit for bit, when nothing
/// switches), so a change costs no wasted step.
///
/// A step with a branch change is handled in one of two ways (docs/solver.md):
/// - **local correction** ([`EventRk::local`], where [`SwitchedSystem::local_supported`]):
///   the step on the start branches stands for the whole state, and the effect of the force
///   changes of the switching elements (and their coupled neighbours in contact) is
///   integrated in the few coordinates of their rows: the impulses `P1 = ∫ΔF`, `P2 = ∫P1`
///   obey `P1' = ΔF(t, δ_held(t) − W P2, r·q̇_held(t) − W P1)` (`W` the elements' mobility,
///   `δ_held` the cubic Hermite of the held step's row projections), integrated by
///   [`LOCAL_SUBSTEPS`] RK4 sub-steps with the switches located; the state then receives
///   `q −= M⁻¹ Rᵀ P2`, `v −= M⁻¹ Rᵀ P1`. Cost: one right-hand side (the natural end
///   evaluation) plus scalar work per switching element;
/// - **full re-step**: the step is redone with the branches frozen at the start (every stage
///   on the pre-event branch), the earliest switching time is located on the cubic Hermite
///   interpolant of that frozen step (regula falsi with the Illinois modification on the
///   switching functions), the step is integrated to the event on the pre-event branches,
///   the switching elements are put on their new branches, and the remainder is integrated
///   in the same way, up to [`MAX_SPLITS_PER_STEP`] splits.
///
/// No allocation after construction.
#[derive(Debug, Clone)]
pub struct EventRk {
    stages: FixedRk,
    q0: Vec<f64>,
    v0: Vec<f64>,
    a0: Vec<f64>,
    qi: Vec<f64>,
    vi: Vec<f64>,
    end_modes: Vec<Mode>,
    frozen: Vec<Mode>,
    next: Vec<Mode>,
    g_lo: Vec<f64>,
    g_hi: Vec<f64>,
    root: Vec<f64>,
    target: Vec<Mode>,
    /// Elements whose natural branch left the held one at some stage of the held step.
    changed: Vec<bool>,
    group: Box<Group>,
    event_times: [f64; MAX_SPLITS_PER_STEP],
    event_count: usize,
    /// Whether branch changes are located (false: the plain fixed step).
    pub locate: bool,
    /// Whether steps with branch changes are corrected locally where the system supports
    /// it (else, and where it does not, they are redone on the full state).
    pub local: bool,
    /// Whether the stages are evaluated on the start branches with every stage's natural
    /// branches watched (set while the elements rattle; no effect without `locate`).
    pub held_stages: bool,
    /// Counters.
    pub stats: EventStats,
}

impl EventRk {
    /// Buffers for `n` DOFs and `elements` switching elements.
    pub fn new(n: usize, elements: usize, tableau: Tableau) -> Self {
        let z = vec![0.0; n];
        EventRk {
            stages: FixedRk::new(n, tableau),
            q0: z.clone(),
            v0: z.clone(),
            a0: z.clone(),
            qi: z.clone(),
            vi: z,
            end_modes: vec![0; elements],
            frozen: vec![0; elements],
            next: vec![0; elements],
            g_lo: vec![0.0; elements],
            g_hi: vec![0.0; elements],
            root: vec![0.0; elements],
            target: vec![0; elements],
            changed: vec![false; elements],
            group: Box::default(),
            event_times: [0.0; MAX_SPLITS_PER_STEP],
            event_count: 0,
            locate: true,
            local: true,
            held_stages: false,
            stats: EventStats::default(),
        }
    }

    /// The method.
    pub fn tableau(&self) -> &Tableau {
        self.stages.tableau()
    }

    /// The switching times located in the last step.
    pub fn last_event_times(&self) -> &[f64] {
        &self.event_times[..self.event_count]
    }

    /// One step of size `h` from `tau`. On entry `a` holds `a(tau, q, v)` (natural) and
    /// `modes` the natural branches there; on return `q`, `v` are at the step end, `a` holds
    /// [`SwitchedSystem::rhs_end`] at `tau_end` and `modes` the natural branches there.
    /// `tau_end` is the step end (`tau + h` to round-off; the caller's time grid). The
    /// vectors are swapped with internal buffers, not copied.
    #[allow(clippy::too_many_arguments)]
    pub fn step<S: SwitchedSystem>(
        &mut self,
        sys: &mut S,
        tau: f64,
        h: f64,
        tau_end: f64,
        q: &mut Vec<f64>,
        v: &mut Vec<f64>,
        a: &mut Vec<f64>,
        modes: &mut [Mode],
    ) {
        self.stats.steps += 1;
        self.event_count = 0;
        std::mem::swap(q, &mut self.q0);
        std::mem::swap(v, &mut self.v0);
        std::mem::swap(a, &mut self.a0);
        if self.locate && self.held_stages {
            // stages on the start branches, every stage's natural branches watched
            self.frozen.copy_from_slice(modes);
            self.changed.fill(false);
            let changed = self.held_step(sys, tau, h, tau_end, q, v, a);
            if !changed {
                // nothing switched: the plain step, bit for bit (the held equations on the
                // natural branches are the natural ones)
                if !sys.end_is_stage() {
                    sys.rhs_end(tau_end, q, v, a);
                    self.stats.extra_rhs += 1;
                }
                sys.modes(modes);
                return;
            }
        } else {
            self.stages.step_into(
                &mut |s: f64, x: &[f64], y: &[f64], z: &mut [f64]| sys.rhs(s, x, y, z),
                tau,
                tau + h,
                h,
                (&self.q0, &self.v0, &self.a0),
                q,
                v,
            );
            sys.rhs_end(tau_end, q, v, a);
            sys.modes(&mut self.end_modes);
            if !self.locate || self.end_modes[..] == modes[..] {
                modes.copy_from_slice(&self.end_modes);
                return;
            }
            // the first event after a quiet stretch (typically the impact after the longest
            // free flight, with the largest force) is redone on the full state: there the
            // local correction's dropped coupling would act over a whole unrefined step
        }
        self.stats.steps_with_events += 1;
        if self.held_stages && self.local && sys.local_supported() {
            self.local_correct(sys, tau, tau_end, q, v, a);
            sys.rhs_end(tau_end, q, v, a);
            self.stats.extra_rhs += 1;
            sys.modes(modes);
            return;
        }
        self.stats.full_resteps += 1;
        let natural_end = self.resolve(sys, tau, tau_end, q, v, a, modes);
        if !(natural_end && sys.end_is_stage()) {
            sys.rhs_end(tau_end, q, v, a);
            self.stats.extra_rhs += 1;
        }
        sys.modes(modes);
    }

    /// The step from the start in `q0, v0, a0` on the held branches `frozen` into `q, v`,
    /// with `a` the held right-hand side at the end (stage-type, at `tau_end`); marks in
    /// `changed` every element whose natural branch differs from the held one at a stage or
    /// at the end, and returns whether any does.
    #[allow(clippy::too_many_arguments)]
    fn held_step<S: SwitchedSystem>(
        &mut self,
        sys: &mut S,
        tau: f64,
        h: f64,
        tau_end: f64,
        q: &mut [f64],
        v: &mut [f64],
        a: &mut [f64],
    ) -> bool {
        let (frozen, changed, seen) = (&self.frozen, &mut self.changed, &mut self.end_modes);
        let mut watch = |sys: &mut S| {
            sys.modes(seen);
            let mut any = false;
            for ((c, s), f) in changed.iter_mut().zip(seen.iter()).zip(frozen) {
                *c |= s != f;
                any |= *c;
            }
            any
        };
        self.stages.step_into(
            &mut |s: f64, x: &[f64], y: &[f64], z: &mut [f64]| {
                sys.rhs_frozen(s, x, y, z, frozen);
                watch(sys);
            },
            tau,
            tau + h,
            h,
            (&self.q0, &self.v0, &self.a0),
            q,
            v,
        );
        sys.rhs_frozen(tau_end, q, v, a, frozen);
        watch(sys)
    }

    /// Redoes the step from the start state in `q0, v0, a0` (branches `modes`) to `tb` with
    /// the events located; leaves the end state in `q, v`. True when the last part ended on
    /// the branches it was integrated with, so that its end evaluation (in `a`) is the natural
    /// one.
    #[allow(clippy::too_many_arguments)]
    fn resolve<S: SwitchedSystem>(
        &mut self,
        sys: &mut S,
        ta: f64,
        tb: f64,
        q: &mut Vec<f64>,
        v: &mut Vec<f64>,
        a: &mut [f64],
        modes: &[Mode],
    ) -> bool {
        let mut t = ta;
        self.frozen.copy_from_slice(modes);
        let mut splits = 0;
        loop {
            let h = tb - t;
            if splits == MAX_SPLITS_PER_STEP {
                // bounded work: the rest of the step as without location
                self.stats.exhausted += 1;
                self.stages.step_into(
                    &mut |s: f64, x: &[f64], y: &[f64], z: &mut [f64]| sys.rhs(s, x, y, z),
                    t,
                    tb,
                    h,
                    (&self.q0, &self.v0, &self.a0),
                    q,
                    v,
                );
                self.stats.extra_rhs += self.stages.tableau().stages as u64 - 1;
                return false;
            }
            // the rest of the step with every element on its current branch
            let frozen = &self.frozen;
            self.stages.step_into(
                &mut |s: f64, x: &[f64], y: &[f64], z: &mut [f64]| {
                    sys.rhs_frozen(s, x, y, z, frozen)
                },
                t,
                tb,
                h,
                (&self.q0, &self.v0, &self.a0),
                q,
                v,
            );
            sys.rhs_frozen(tb, q, v, a, frozen);
            sys.modes(&mut self.end_modes);
            self.stats.extra_rhs += self.stages.tableau().stages as u64;
            if self.end_modes == self.frozen {
                return true;
            }
            let Some(ts) = self.locate_earliest(sys, t, tb, q, v, a) else {
                return false;
            };
            // integrate to the event on the pre-event branches; that is the new start
            let hs = ts - t;
            let frozen = &self.frozen;
            if hs > 0.0 {
                self.stages.step_into(
                    &mut |s: f64, x: &[f64], y: &[f64], z: &mut [f64]| {
                        sys.rhs_frozen(s, x, y, z, frozen)
                    },
                    t,
                    ts,
                    hs,
                    (&self.q0, &self.v0, &self.a0),
                    q,
                    v,
                );
                std::mem::swap(q, &mut self.q0);
                std::mem::swap(v, &mut self.v0);
                self.stats.extra_rhs += self.stages.tableau().stages as u64 - 1;
            }
            self.frozen.copy_from_slice(&self.next);
            sys.rhs_frozen(ts, &self.q0, &self.v0, &mut self.a0, &self.frozen);
            self.stats.extra_rhs += 1;
            self.stats.splits += 1;
            self.event_times[self.event_count] = ts;
            self.event_count += 1;
            splits += 1;
            t = ts;
        }
    }

    /// The local correction of a held step `[ta, tb]` (start in `q0, v0, a0`, end in `q, v`
    /// with the held right-hand side `a`): every element marked in `changed` is integrated
    /// with its partner as a [`Group`] in the coordinates of their rows, and the response to
    /// their force impulses is added to `q, v`.
    #[allow(clippy::too_many_arguments)]
    fn local_correct<S: SwitchedSystem>(
        &mut self,
        sys: &mut S,
        ta: f64,
        tb: f64,
        q: &mut [f64],
        v: &mut [f64],
        a: &[f64],
    ) {
        let m = self.frozen.len();
        let h = tb - ta;
        let gr = &mut *self.group;
        let done = &mut self.next;
        done.fill(0);
        let mut elements = 0;
        for i in 0..m {
            if !self.changed[i] || done[i] != 0 {
                continue;
            }
            gr.idx[0] = i;
            gr.len = 1;
            if let Some(j) = sys.element_partner(i) {
                gr.idx[1] = j;
                gr.len = 2;
            }
            for x in 0..gr.len {
                let e = gr.idx[x];
                done[e] = 1;
                gr.ends[x] = [
                    sys.element_projection(e, &self.q0),
                    sys.element_projection(e, &self.v0),
                    sys.element_projection(e, &self.a0),
                    sys.element_projection(e, q),
                    sys.element_projection(e, v),
                    sys.element_projection(e, a),
                ];
                for y in 0..gr.len {
                    gr.w[x][y] = sys.element_mobility(e, gr.idx[y]);
                }
                gr.consts[x] = sys.element_terms(e, ta);
                gr.held[x] = self.frozen[e];
                gr.branch[x] = self.frozen[e];
                gr.p1[x] = 0.0;
                gr.p2[x] = 0.0;
            }
            gr.node_valid = [false; LOCAL_NODES];
            gr.integrate(
                sys,
                ta,
                h,
                &mut self.stats,
                (&mut self.event_times, &mut self.event_count),
            );
            for x in 0..gr.len {
                sys.apply_element_impulse(gr.idx[x], gr.p1[x], gr.p2[x], q, v);
            }
            elements += gr.len;
        }
        self.stats.local_corrections += 1;
        self.stats.local_elements += elements as u64;
    }

    /// Interpolates the frozen step `[ta, tb]` (start in `q0, v0, a0`, end in `q1, v1, a1`)
    /// at `t` into `qi, vi` (cubic Hermite of q with v, and of v with a).
    #[allow(clippy::too_many_arguments)]
    fn interpolate(
        qi: &mut [f64],
        vi: &mut [f64],
        ta: f64,
        tb: f64,
        t: f64,
        start: (&[f64], &[f64], &[f64]),
        end: (&[f64], &[f64], &[f64]),
    ) {
        let hs = tb - ta;
        let s = (t - ta) / hs;
        let s1 = 1.0 - s;
        let h00 = (1.0 + 2.0 * s) * s1 * s1;
        let h10 = s * s1 * s1 * hs;
        let h01 = s * s * (3.0 - 2.0 * s);
        let h11 = -s * s * s1 * hs;
        let (q0, v0, a0) = start;
        let (q1, v1, a1) = end;
        for i in 0..qi.len() {
            qi[i] = h00 * q0[i] + h10 * v0[i] + h01 * q1[i] + h11 * v1[i];
            vi[i] = h00 * v0[i] + h10 * a0[i] + h01 * v1[i] + h11 * a1[i];
        }
    }

    /// Switching function of element `i` held on `mode` at time `t`, on the interpolant of the
    /// step `[ta, tb]` from the stored start to `end` (state `q1, v1, a1`).
    fn switching_on_interpolant<S: SwitchedSystem>(
        &mut self,
        sys: &mut S,
        i: usize,
        mode: Mode,
        (ta, tb): (f64, f64),
        t: f64,
        end: (&[f64], &[f64], &[f64]),
    ) -> (f64, Mode) {
        Self::interpolate(
            &mut self.qi,
            &mut self.vi,
            ta,
            tb,
            t,
            (&self.q0, &self.v0, &self.a0),
            end,
        );
        sys.switching(i, mode, t, &self.qi, &self.vi)
    }

    /// The earliest switching time in `[ta, tb]` of the elements whose natural branch at
    /// the frozen step's end (`end_modes`) differs from the frozen one, on the interpolant of
    /// that step (end state `q1, v1, a1`); sets `next` to the branches after it. `None` when
    /// no switching function changes sign on the interpolant.
    #[allow(clippy::too_many_arguments)]
    fn locate_earliest<S: SwitchedSystem>(
        &mut self,
        sys: &mut S,
        ta: f64,
        tb: f64,
        q1: &[f64],
        v1: &[f64],
        a1: &[f64],
    ) -> Option<f64> {
        let m = self.frozen.len();
        let hs = tb - ta;
        // switching functions at both ends (one time-only evaluation per end)
        for i in 0..m {
            self.root[i] = f64::NAN;
            if self.end_modes[i] != self.frozen[i] {
                let (g, mode) = sys.switching(i, self.frozen[i], tb, q1, v1);
                self.g_hi[i] = g;
                self.target[i] = mode;
            }
        }
        for i in 0..m {
            if self.end_modes[i] != self.frozen[i] {
                let (g, mode) = sys.switching(i, self.frozen[i], ta, &self.q0, &self.v0);
                self.g_lo[i] = g;
                if g.is_nan() || g <= 0.0 {
                    // already on (or past) its switching surface at the start of this part
                    // (a neighbour's event moved it there, or round-off at the surface):
                    // it switches now
                    self.root[i] = ta;
                    if mode != self.frozen[i] {
                        self.target[i] = mode;
                    }
                }
            }
        }
        let mut best = if self.root[..m].contains(&ta) {
            ta
        } else {
            f64::INFINITY
        };
        // candidates by their linear root estimate, earliest first
        loop {
            let mut pick = None;
            let mut est_min = f64::INFINITY;
            for i in 0..m {
                if self.end_modes[i] == self.frozen[i] || !self.root[i].is_nan() {
                    continue;
                }
                if self.g_hi[i].is_nan() || self.g_hi[i] > 0.0 {
                    // no sign change on the interpolant (a branch change by round-off at
                    // the surface): not located
                    self.root[i] = f64::INFINITY;
                    continue;
                }
                let (gl, gh) = (self.g_lo[i], self.g_hi[i]);
                let est = ta + hs * gl / (gl - gh);
                if est < est_min {
                    est_min = est;
                    pick = Some(i);
                }
            }
            let Some(i) = pick else { break };
            let mode = self.frozen[i];
            // bracket [ta, hi]: up to the earliest root so far (plus the simultaneity margin)
            let (mut lo, mut glo) = (ta, self.g_lo[i]);
            let (mut hi, mut ghi, mut thi) = (tb, self.g_hi[i], self.target[i]);
            if best.is_finite() {
                let t = (best + SIMULTANEOUS_EVENT_FRACTION * hs).min(tb);
                let (g, md) =
                    self.switching_on_interpolant(sys, i, mode, (ta, tb), t, (q1, v1, a1));
                if g > 0.0 {
                    self.root[i] = f64::INFINITY;
                    continue;
                }
                (hi, ghi, thi) = (t, g, md);
            }
            // Illinois: regula falsi halving the retained end's value when one end repeats
            let mut side = 0i8;
            for _ in 0..60 {
                if hi - lo <= EVENT_TIME_TOLERANCE * hs || ghi == 0.0 {
                    break;
                }
                let mut t = hi - ghi * (hi - lo) / (ghi - glo);
                if !(t > lo && t < hi) {
                    t = 0.5 * (lo + hi);
                }
                let (g, md) =
                    self.switching_on_interpolant(sys, i, mode, (ta, tb), t, (q1, v1, a1));
                if g > 0.0 {
                    (lo, glo) = (t, g);
                    if side == -1 {
                        ghi *= 0.5;
                    }
                    side = -1;
                } else {
                    (hi, ghi, thi) = (t, g, md);
                    if side == 1 {
                        glo *= 0.5;
                    }
                    side = 1;
                }
            }
            self.root[i] = hi;
            if thi != mode {
                // else the switching function rounds to zero at hi: the branch at the end
                self.target[i] = thi;
            }
            best = best.min(hi);
        }
        if !best.is_finite() {
            return None;
        }
        let tol = SIMULTANEOUS_EVENT_FRACTION * hs;
        self.next.copy_from_slice(&self.frozen);
        for i in 0..m {
            if self.root[i] <= best + tol {
                self.next[i] = self.target[i];
                self.stats.switches += 1;
            }
        }
        Some(best)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Harmonic oscillator q̈ = −ω² q: exact solution cos(ωt). The global error of both
    /// fourth-order methods is O(h⁴).
    #[test]
    fn fixed_step_methods_are_fourth_order_on_the_harmonic_oscillator() {
        let w = 2.0 * std::f64::consts::PI * 10.0;
        let mut f = |_t: f64, q: &[f64], _v: &[f64], a: &mut [f64]| a[0] = -w * w * q[0];
        let mut errors = Vec::new();
        for tab in [RK4, MERSON] {
            let mut err = |steps: usize| {
                // end at 1.25 periods, where cos(ωt) = 0 and the phase error shows fully
                let h = 0.125 / steps as f64;
                let (mut q, mut v, mut a) = (vec![1.0], vec![0.0], vec![-w * w]);
                let mut rk = FixedRk::new(1, tab);
                for k in 0..steps {
                    let (q0, v0) = (q.clone(), v.clone());
                    let t = k as f64 * h;
                    rk.step_into(&mut f, t, t + h, h, (&q0, &v0, &a), &mut q, &mut v);
                    f(0.0, &q, &v, &mut a);
                }
                (q[0] - (w * 0.125).cos()).abs()
            };
            let (e1, e2) = (err(250), err(500));
            let order = (e1 / e2).log2();
            assert!(
                (order - 4.0).abs() < 0.2,
                "{}: observed order {order}",
                tab.name
            );
            errors.push(e1);
        }
        // the leading error of a linear mode: (ωh)⁵ (1/120 − r₅) per step, r₅ the z⁵
        // coefficient of the stability polynomial: 1/120 for RK4, 1/720 for Merson
        let ratio = errors[0] / errors[1];
        assert!((ratio - 6.0).abs() < 0.3, "RK4 / Merson error {ratio}");
    }

    /// Duffing oscillator q̈ = −q − q³ (nonlinear): Merson is fourth order there too.
    /// Reference: the same system at 64 times the steps.
    #[test]
    fn merson_is_fourth_order_on_a_nonlinear_oscillator() {
        let mut f = |_t: f64, q: &[f64], _v: &[f64], a: &mut [f64]| a[0] = -q[0] - q[0].powi(3);
        let mut run = |steps: usize| {
            let h = 2.0 / steps as f64;
            let (mut q, mut v, mut a) = (vec![1.0], vec![0.0], vec![-2.0]);
            let mut rk = FixedRk::new(1, MERSON);
            for k in 0..steps {
                let (q0, v0) = (q.clone(), v.clone());
                let t = k as f64 * h;
                rk.step_into(&mut f, t, t + h, h, (&q0, &v0, &a), &mut q, &mut v);
                f(0.0, &q, &v, &mut a);
            }
            q[0]
        };
        let exact = run(3200);
        let (e1, e2) = ((run(50) - exact).abs(), (run(100) - exact).abs());
        let order = (e1 / e2).log2();
        assert!((order - 4.0).abs() < 0.3, "observed order {order}");
    }

    /// The Butcher order conditions up to order 4 (Hairer, Nørsett & Wanner, Table II.2.2)
    /// and the stability polynomial `R(z) = 1 + Σ z^(k+1) bᵀ A^k 1`: RK4's ends at z⁴/24,
    /// Merson's has z⁵/144.
    #[test]
    fn tableaux_satisfy_the_fourth_order_conditions() {
        for tab in [RK4, MERSON] {
            let s = tab.stages;
            let (a, b, c) = (tab.a, tab.b, tab.c);
            let dot = |x: &[f64]| (0..s).map(|i| b[i] * x[i]).sum::<f64>();
            let mul = |x: &[f64]| -> Vec<f64> {
                (0..s)
                    .map(|i| (0..i).map(|j| a[i][j] * x[j]).sum())
                    .collect()
            };
            let one = vec![1.0; s];
            let cc: Vec<f64> = c[..s].to_vec();
            for (i, (row_sum, ci)) in mul(&one).iter().zip(&cc).enumerate() {
                assert!((row_sum - ci).abs() < 1e-15, "{}: row sum {i}", tab.name);
            }
            let c2: Vec<f64> = cc.iter().map(|x| x * x).collect();
            let c3: Vec<f64> = cc.iter().map(|x| x * x * x).collect();
            let ac = mul(&cc);
            let cac: Vec<f64> = cc.iter().zip(&ac).map(|(x, y)| x * y).collect();
            let conditions = [
                (dot(&one), 1.0),
                (dot(&cc), 0.5),
                (dot(&c2), 1.0 / 3.0),
                (dot(&ac), 1.0 / 6.0),
                (dot(&c3), 0.25),
                (dot(&cac), 0.125),
                (dot(&mul(&c2)), 1.0 / 12.0),
                (dot(&mul(&ac)), 1.0 / 24.0),
            ];
            for (k, (got, want)) in conditions.iter().enumerate() {
                assert!((got - want).abs() < 1e-15, "{}: condition {k}", tab.name);
            }
            let z5 = dot(&mul(&mul(&ac)));
            let expected = if tab == MERSON { 1.0 / 144.0 } else { 0.0 };
            assert!((z5 - expected).abs() < 1e-15, "{}: z⁵ {z5}", tab.name);
            // the stated imaginary-axis stability limit: |R(iy)| ≤ 1 just inside, > 1 outside
            let r = |y: f64| {
                let (mut re, mut im) = (1.0, 0.0);
                let coef = [1.0, 0.5, 1.0 / 6.0, 1.0 / 24.0, z5];
                let (mut pr, mut pi) = (1.0, 0.0);
                for k in coef {
                    (pr, pi) = (-pi * y, pr * y);
                    re += k * pr;
                    im += k * pi;
                }
                (re * re + im * im).sqrt()
            };
            let lim = tab.imaginary_stability_limit;
            assert!(r(0.999 * lim) <= 1.0 + 1e-12, "{}", tab.name);
            assert!(r(1.002 * lim) > 1.0, "{}", tab.name);
        }
    }

    #[test]
    fn dopri5_meets_its_tolerance_on_a_damped_oscillator() {
        // q̈ + 2ζω q̇ + ω² q = 0, q(0)=1, v(0)=0: closed form
        let (w, z) = (50.0f64, 0.05f64);
        let mut f = |_t: f64, q: &[f64], v: &[f64], a: &mut [f64]| {
            a[0] = -2.0 * z * w * v[0] - w * w * q[0]
        };
        let mut d = Dopri5::new(1, 1e-10, 1e-4);
        let (mut q, mut v) = (vec![1.0], vec![0.0]);
        d.integrate(&mut f, 0.0, 1.0, &mut q, &mut v).unwrap();
        let wd = w * (1.0 - z * z).sqrt();
        let exact = (-z * w).exp() * ((wd).cos() + z * w / wd * (wd).sin());
        assert!((q[0] - exact).abs() < 1e-8, "{} vs {}", q[0], exact);
        assert!(d.stats.accepted > 10);
    }
}

#[cfg(test)]
mod event_tests {
    use super::*;

    /// A mass `m` on a one-sided spring-damper contact at q = 0 (force `−(k q + c v)` while
    /// `q > 0` and compressive, else none): free flight, contact, rebound, free flight.
    struct Bouncer {
        k: f64,
        c: f64,
        m: f64,
        last_force: f64,
    }

    impl Bouncer {
        fn raw(&self, q: f64, v: f64) -> f64 {
            self.k * q + self.c * v
        }
    }

    impl SwitchedSystem for Bouncer {
        fn rhs(&mut self, _t: f64, q: &[f64], v: &[f64], a: &mut [f64]) {
            let f = if q[0] > 0.0 {
                self.raw(q[0], v[0]).max(0.0)
            } else {
                0.0
            };
            self.last_force = f;
            a[0] = -f / self.m;
        }
        fn rhs_frozen(&mut self, t: f64, q: &[f64], v: &[f64], a: &mut [f64], frozen: &[Mode]) {
            self.rhs(t, q, v, a);
            a[0] = if frozen[0] == 1 {
                -self.raw(q[0], v[0]) / self.m
            } else {
                0.0
            };
        }
        fn modes(&self, out: &mut [Mode]) {
            out[0] = (self.last_force > 0.0) as Mode;
        }
        fn switching(
            &mut self,
            _i: usize,
            mode: Mode,
            _t: f64,
            q: &[f64],
            v: &[f64],
        ) -> (f64, Mode) {
            let g = q[0].min(self.raw(q[0], v[0]) / self.k);
            let natural = (g > 0.0) as Mode;
            (if mode == 1 { g } else { -g }, natural)
        }
    }

    /// [`Bouncer`] with the interface of the local correction: one element on the row
    /// `r = [1]`, mobility `1/m`, clearance 0 on the drive side and none on the back side.
    struct LocalBouncer(Bouncer);

    impl SwitchedSystem for LocalBouncer {
        fn rhs(&mut self, t: f64, q: &[f64], v: &[f64], a: &mut [f64]) {
            self.0.rhs(t, q, v, a)
        }
        fn rhs_frozen(&mut self, t: f64, q: &[f64], v: &[f64], a: &mut [f64], frozen: &[Mode]) {
            self.0.rhs_frozen(t, q, v, a, frozen)
        }
        fn modes(&self, out: &mut [Mode]) {
            self.0.modes(out)
        }
        fn switching(&mut self, i: usize, mode: Mode, t: f64, q: &[f64], v: &[f64]) -> (f64, Mode) {
            self.0.switching(i, mode, t, q, v)
        }
        fn local_supported(&self) -> bool {
            true
        }
        fn element_projection(&self, _i: usize, x: &[f64]) -> f64 {
            x[0]
        }
        fn element_mobility(&self, _i: usize, _j: usize) -> f64 {
            1.0 / self.0.m
        }
        fn element_terms(&mut self, _i: usize, _tau: f64) -> ElementTerms {
            ElementTerms {
                k: self.0.k,
                e: 0.0,
                k_rate: 0.0,
                e_rate: 0.0,
                b_drive: 0.0,
                b_back: f64::INFINITY,
                c: self.0.c,
                k_mean: self.0.k,
            }
        }
        fn apply_element_impulse(&self, _i: usize, p1: f64, p2: f64, q: &mut [f64], v: &mut [f64]) {
            q[0] -= p2 / self.0.m;
            v[0] -= p1 / self.0.m;
        }
    }

    /// Analytical solution: flight from q0 < 0 at speed v0 > 0 reaches q = 0 at
    /// t_c = −q0 / v0; in contact q̈ + 2ζω q̇ + ω² q = 0 from (0, v0), so
    /// q = (v0/ω_d) e^{−ζωs} sin ω_d s; the force k q + c q̇ vanishes (the teeth let go) at
    /// tan(ω_d s) = −2ζ ω_d / (ω (1 − 2ζ²)), then free flight at the exit speed.
    struct Exact {
        t_contact: f64,
        t_release: f64,
        q_release: f64,
        v_release: f64,
    }

    fn exact(b: &Bouncer, q0: f64, v0: f64) -> Exact {
        let w = (b.k / b.m).sqrt();
        let z = b.c / (2.0 * (b.k * b.m).sqrt());
        let wd = w * (1.0 - z * z).sqrt();
        let s = (std::f64::consts::PI - (2.0 * z * wd / (w * (1.0 - 2.0 * z * z))).atan()) / wd;
        let e = (-z * w * s).exp();
        Exact {
            t_contact: -q0 / v0,
            t_release: -q0 / v0 + s,
            q_release: v0 / wd * e * (wd * s).sin(),
            v_release: v0 * e * ((wd * s).cos() - z * w / wd * (wd * s).sin()),
        }
    }

    /// Integrates to `t_end` with `steps` steps; returns (q, v, event times).
    fn run(tab: Tableau, locate: bool, steps: usize, t_end: f64) -> (f64, f64, Vec<f64>) {
        let mut b = Bouncer {
            k: 1e6,
            c: 40.0,
            m: 1.0,
            last_force: 0.0,
        };
        run_system(&mut b, tab, locate, false, steps, t_end)
    }

    /// [`run`] on any form of the bouncer, the stages held on the start branches or not.
    fn run_system<S: SwitchedSystem>(
        b: &mut S,
        tab: Tableau,
        locate: bool,
        held_stages: bool,
        steps: usize,
        t_end: f64,
    ) -> (f64, f64, Vec<f64>) {
        let h = t_end / steps as f64;
        let mut rk = EventRk::new(1, 1, tab);
        rk.locate = locate;
        rk.held_stages = held_stages;
        let (mut q, mut v, mut a) = (vec![-1.234e-4], vec![0.1], vec![0.0]);
        let mut modes = [0];
        b.rhs(0.0, &q, &v, &mut a);
        b.modes(&mut modes);
        let mut events = Vec::new();
        for k in 0..steps {
            let tau = k as f64 * h;
            rk.step(b, tau, h, tau + h, &mut q, &mut v, &mut a, &mut modes);
            events.extend(rk.last_event_times());
        }
        (q[0], v[0], events)
    }

    #[test]
    fn located_contact_events_match_the_analytical_impact_and_restore_fourth_order() {
        let b = Bouncer {
            k: 1e6,
            c: 40.0,
            m: 1.0,
            last_force: 0.0,
        };
        let (q0, v0) = (-1.234e-4, 0.1);
        let ex = exact(&b, q0, v0);
        let t_end = 5e-3; // contact 1.234 ms .. about 4.4 ms, then flight
        let q_exact = |t: f64| ex.q_release + ex.v_release * (t - ex.t_release);
        for tab in [RK4, MERSON] {
            let err = |locate: bool, steps: usize| {
                let (q, v, ev) = run(tab, locate, steps, t_end);
                ((q - q_exact(t_end)).abs(), (v - ex.v_release).abs(), ev)
            };
            // the step is not a divisor of the contact times, so a fixed step straddles both
            // Merson's errors at RK4's steps are at the event-time floor: coarser steps
            let n1 = if tab == MERSON { 60 } else { 170 };
            let (eq1, ev1, times) = err(true, n1);
            assert_eq!(times.len(), 2, "{times:?}");
            assert!((times[0] - ex.t_contact).abs() < 1e-9, "{times:?}");
            assert!(
                (times[1] - ex.t_release).abs() < 1e-8,
                "{times:?} vs {}",
                ex.t_release
            );
            let (eq2, ev2, _) = err(true, 2 * n1);
            // fourth order with location (≈ 16 per halving)
            let order_q = (eq1 / eq2).log2();
            assert!(order_q > 3.5, "order {order_q}: {eq1:e} {eq2:e}");
            // the velocity converges at fourth order down to the floor the located event
            // times set: the damping jump c v / m times the time tolerance
            let floor = b.c * v0.abs() / b.m * EVENT_TIME_TOLERANCE * t_end / n1 as f64;
            assert!(
                ev1 / ev2 > 8.0 || ev1.max(ev2) < floor,
                "{}: {ev1:e} {ev2:e} (floor {floor:e})",
                tab.name
            );
            // without location the impact costs the order (and a lot of accuracy)
            let (pq1, _, _) = err(false, n1);
            let (pq2, _, _) = err(false, 2 * n1);
            assert!((pq1 / pq2).log2() < 2.5, "{pq1:e} {pq2:e}");
            assert!(
                pq1 > 100.0 * eq1,
                "{}: plain {pq1:e} located {eq1:e}",
                tab.name
            );
        }
    }

    /// The local correction (the held step plus the contact force integrated through the
    /// element's row, here the whole 1-DOF state) against the analytical impact of
    /// [`exact`]: the located contact and release times, and fourth-order convergence of the
    /// exit state, with the stages held or not, under both methods.
    #[test]
    fn local_correction_matches_the_analytical_impact() {
        let mk = || {
            LocalBouncer(Bouncer {
                k: 1e6,
                c: 40.0,
                m: 1.0,
                last_force: 0.0,
            })
        };
        let (q0, v0) = (-1.234e-4, 0.1);
        let ex = exact(&mk().0, q0, v0);
        let t_end = 5e-3;
        let q_exact = |t: f64| ex.q_release + ex.v_release * (t - ex.t_release);
        for tab in [RK4, MERSON] {
            for held in [false, true] {
                let n1 = 60;
                let run = |steps: usize| run_system(&mut mk(), tab, true, held, steps, t_end);
                let (q1, v1, times) = run(n1);
                assert_eq!(times.len(), 2, "{} {held}: {times:?}", tab.name);
                assert!((times[0] - ex.t_contact).abs() < 1e-9, "{times:?}");
                assert!(
                    (times[1] - ex.t_release).abs() < 1e-8,
                    "{times:?} vs {}",
                    ex.t_release
                );
                let (q2, v2, _) = run(2 * n1);
                let (e1, e2) = ((q1 - q_exact(t_end)).abs(), (q2 - q_exact(t_end)).abs());
                assert!((e1 / e2).log2() > 3.5, "{} {held}: {e1:e} {e2:e}", tab.name);
                assert!(
                    (v1 - ex.v_release).abs() < 1e-6 * v0,
                    "{v1} vs {}",
                    ex.v_release
                );
                assert!(
                    (v2 - ex.v_release).abs() < 1e-7 * v0,
                    "{v2} vs {}",
                    ex.v_release
                );
                // the step without location loses the order and is less accurate
                let (p1, _, _) = run_system(&mut mk(), tab, false, held, n1, t_end);
                let (p2, _, _) = run_system(&mut mk(), tab, false, held, 2 * n1, t_end);
                let (ep1, ep2) = ((p1 - q_exact(t_end)).abs(), (p2 - q_exact(t_end)).abs());
                assert!(
                    (ep1 / ep2).log2() < 2.5,
                    "{} {held}: {ep1:e} {ep2:e}",
                    tab.name
                );
                assert!(ep1 > 10.0 * e1, "{} {held}: {ep1:e} {e1:e}", tab.name);
            }
        }
    }
}
