//! The interface of a switched system ([`SwitchedSystem`]) and the element law of the local
//! correction ([`ElementTerms`]).

/// Branch (mode) of one switching element of a [`SwitchedSystem`], e.g. a mesh's contact
/// branch (0 = no force, 1 = drive flank, 2 = back flank).
pub type Mode = u8;

/// A second-order system whose right-hand side is smooth except where one of its *elements*
/// (gear meshes) switches between branches, each branch being a smooth formula that extends
/// beyond its switching surface (the dead zone, the contact onset with its damping jump, the
/// no-tension clip). [`EventRk`](super::EventRk) integrates it with the switching times located within the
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
    /// The natural branch of every element at the last [`SwitchedSystem::rhs`],
    /// [`SwitchedSystem::rhs_end`] or [`SwitchedSystem::rhs_frozen`] evaluation.
    fn modes(&self, out: &mut [Mode]);
    /// Starts watching the elements' contact over a step: called with the step's start
    /// evaluation the system's last one ([`EventRk::step`](super::EventRk::step)'s contract).
    /// An implementation may take a snapshot of its own contact state there; by default
    /// [`SwitchedSystem::contact_changed`] compares the natural branches with the start's.
    fn watch_contact(&mut self) {}
    /// Whether an element's contact at the last evaluation differs from the step start's
    /// (`start`: the natural branches there; `scratch`: work space of the same length). The
    /// default compares [`SwitchedSystem::modes`] with `start`; an implementation may compare
    /// a cheaper contact state taken by [`SwitchedSystem::watch_contact`], which must see
    /// every change of contact (it may also flag a change of branch within contact, or
    /// miss only a change of the force's sign at the no-tension clip).
    fn contact_changed(&self, start: &[Mode], scratch: &mut [Mode]) -> bool {
        self.modes(scratch);
        scratch[..] != start[..]
    }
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
    /// Whether [`EventRk`](super::EventRk) may correct a step through the rows of its switching elements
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
    /// `J_q x + J_v y` into `out`: the Jacobian of [`SwitchedSystem::rhs_frozen`] at `tau`
    /// with the elements held on `frozen`, applied to the displacement `x` and velocity `y`
    /// (the rest's response of the local correction, docs/solver.md). The right-hand side is
    /// affine in the state on held branches, so by default this is the difference of two
    /// evaluations; `zero` is a zero vector and `scratch` a work vector of the state's size.
    #[allow(clippy::too_many_arguments)]
    fn linear_response(
        &mut self,
        tau: f64,
        x: &[f64],
        y: &[f64],
        out: &mut [f64],
        frozen: &[Mode],
        zero: &[f64],
        scratch: &mut [f64],
    ) {
        self.rhs_frozen(tau, zero, zero, scratch, frozen);
        self.rhs_frozen(tau, x, y, out, frozen);
        for (o, s) in out.iter_mut().zip(scratch.iter()) {
            *o -= s;
        }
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
/// [`EventRk`](super::EventRk) ([`SwitchedSystem::element_terms`]): the element is a spring-damper along one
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
