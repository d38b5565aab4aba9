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

mod dopri5;
mod event;
mod fixed;
mod local;
mod root;
mod switched;
mod tableau;

pub use dopri5::{AdaptiveStats, Dopri5, StepTooSmall};
pub use event::{
    EVENT_TIME_TOLERANCE, EventRk, EventStats, MAX_SPLITS_PER_STEP, SIMULTANEOUS_EVENT_FRACTION,
    StepState,
};
pub use fixed::{FixedRk, StepSpan};
pub use local::{LOCAL_SUBSTEPS, MAX_GROUP};
pub use switched::{ElementTerms, Mode, SwitchedSystem};
pub use tableau::{MAX_STAGES, MERSON, RK4, Tableau};

#[cfg(test)]
mod event_tests;
#[cfg(test)]
mod tests;
