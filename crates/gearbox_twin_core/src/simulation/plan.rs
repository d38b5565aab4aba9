//! The fixed-step plan of a model: the method and its steps per output sample, normal and
//! while the meshes rattle, from the highest natural frequency and the stability limit.

use super::*;

/// The fixed-step method and its steps per output sample for `solver.method` and
/// `solver.substeps` on a model whose highest mode is `highest_mode_rad_s`:
/// - `merson`, `rk4`: that method at [`steps_per_sample`];
/// - `auto`: Kutta–Merson at `substeps`, or RK4 at twice that (as accurate on the smooth
///   response, docs/solver.md), whichever costs fewer evaluations per sample once both are
///   raised to their stable step (a stiff model, whose step stability sets, gets RK4);
/// - `reference`: the adaptive method integrates; the fixed-step one is unused.
///
/// The samples in which the meshes rattle (after located contact events) use the method of
/// [`plan_rattle_steps`].
pub fn plan_fixed_steps(
    method: SolverMethod,
    substeps: u32,
    sample_interval_s: f64,
    highest_mode_rad_s: f64,
) -> (Tableau, usize) {
    let plan = |tab: Tableau, requested: u32| {
        let n = steps_per_sample(&tab, requested, sample_interval_s, highest_mode_rad_s);
        (tab, n)
    };
    match method {
        SolverMethod::Merson => plan(MERSON, substeps),
        SolverMethod::Rk4 | SolverMethod::Reference => plan(RK4, substeps),
        SolverMethod::Auto => {
            let m = plan(MERSON, substeps);
            let r = plan(RK4, substeps.saturating_mul(2));
            if r.0.evaluations_per_step() * r.1 < m.0.evaluations_per_step() * m.1 {
                r
            } else {
                m
            }
        }
    }
}

/// The method and steps per sample of the samples in which the meshes rattle, given the
/// normal plan `normal = (tableau, steps)`: `solver.contact_substeps` steps (at least the
/// normal ones) of RK4 under `auto` (the short contact pulses, a few steps long, set the step
/// there, not the smooth response, and RK4 costs 4 evaluations per step against Merson's 5;
/// docs/solver.md), of the configured method otherwise.
pub fn plan_rattle_steps(
    method: SolverMethod,
    contact_substeps: u32,
    sample_interval_s: f64,
    highest_mode_rad_s: f64,
    normal: (Tableau, usize),
) -> (Tableau, usize) {
    if contact_substeps as usize <= normal.1 {
        // no refinement (the default with the local contact correction): the normal plan
        return normal;
    }
    let tab = match method {
        SolverMethod::Auto => RK4,
        _ => normal.0,
    };
    let n = steps_per_sample(
        &tab,
        contact_substeps,
        sample_interval_s,
        highest_mode_rad_s,
    );
    (tab, n.max(normal.1))
}

/// Fraction of a method's imaginary-axis stability limit that the fixed step may use on the
/// model's highest mode at mean mesh stiffness: the margin covers the stiffness fluctuation
/// of the meshes (the instantaneous frequency is higher where `k(t) > k0`) and is what
/// [`steps_per_sample`] keeps.
pub const STABILITY_FRACTION: f64 = 0.8;

/// Fixed steps per output sample: at least `requested`, and enough that `ω_max h` stays
/// below [`STABILITY_FRACTION`] of the method's imaginary stability limit.
pub fn steps_per_sample(
    tableau: &Tableau,
    requested: u32,
    sample_interval_s: f64,
    highest_mode_rad_s: f64,
) -> usize {
    let limit = STABILITY_FRACTION * tableau.imaginary_stability_limit;
    let needed = (highest_mode_rad_s * sample_interval_s / limit).ceil();
    let needed = if needed.is_finite() && needed >= 1.0 {
        needed.min(1e6) as usize
    } else {
        1
    };
    needed.max(requested as usize)
}
