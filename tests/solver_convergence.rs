//! The production solver (RK4 at the default substeps) against the reference mode
//! (Dormand–Prince 5(4), rtol 1e-9): issue 3's accuracy criteria, on a shortened window so
//! the suite stays fast (`gearbox_twin convergence --duration 0.1` runs the full study).

use gearbox_twin::GearboxConfig;
use gearbox_twin::analysis::convergence::{compare, impacting_scenario};

#[test]
fn production_solver_converges_to_the_reference_mode() {
    let base = GearboxConfig::embedded_default();
    let imp = impacting_scenario(&base).unwrap();
    let r = compare(&base, &imp, base.solver.substeps, 1e-9, 0.05, 0.1).unwrap();
    // rated load: fluctuating mesh forces and (non-cancelled) accelerations within 1 %
    assert!(r.smooth_mesh_force_error < 0.01, "{r:?}");
    assert!(r.smooth_significant_acceleration_error < 0.01, "{r:?}");
    // every DOF, the symmetry-cancelled ones judged against the stated floor (1 % of the
    // largest RMS fluctuation of their kind, docs/solver.md)
    assert!(r.smooth_floored_acceleration_error < 0.01, "{r:?}");
    // 1 % load with tooth impacts: statistics within 2 %
    assert!(r.impact_contact_loss_fraction > 0.1, "no impacts: {r:?}");
    assert!(r.impact_rms_error < 0.02, "{r:?}");
    assert!(r.impact_contact_loss_error < 0.02, "{r:?}");
    assert!(r.impact_harmonic_error < 0.02, "{r:?}");
    // the reference mode is converged on every statistic, the peak included: a 100× tighter
    // tolerance changes none of them by half the 2 % criterion (so the peak criterion is well
    // posed, and its miss at the default step, documented in docs/solver.md, is the production
    // solver's)
    let s = r.reference_spread;
    for (name, e) in [
        ("peak", s.peak),
        ("p99", s.p99),
        ("rms", s.rms),
        ("contact loss", s.contact_loss),
        ("harmonic", s.harmonic),
    ] {
        assert!(e < 0.01, "reference {name} spread {e}: {r:?}");
    }
}

#[test]
fn halving_the_step_reduces_the_smooth_error_by_the_rk4_order() {
    // RK4 is 4th order: halving h should shrink the error by ~16 (at least 8 here).
    let base = GearboxConfig::embedded_default();
    let imp = impacting_scenario(&base).unwrap();
    let a = compare(&base, &imp, 1, 1e-10, 0.01, 0.01).unwrap();
    let b = compare(&base, &imp, 2, 1e-10, 0.01, 0.01).unwrap();
    let ratio = a.smooth_mesh_force_error / b.smooth_mesh_force_error;
    assert!(ratio > 8.0, "error ratio {ratio}: {a:?} {b:?}");
}
