//! Butcher tableaus of the fixed-step explicit Runge–Kutta methods.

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
