//! The production solver (the default `auto`: Kutta–Merson at one step per sample) against
//! the reference mode
//! (Dormand–Prince 5(4), rtol 1e-9): issue 3's accuracy criteria, on a shortened window so
//! the suite stays fast (`gearbox_twin convergence --duration 0.1` runs the full study).

use gearbox_twin::convergence::{
    back_flank_scenario, compare, compare_impacting, compare_on_attractor, impacting_scenario,
};
use gearbox_twin::{GearboxConfig, Inputs, Model, SampleView, Simulation};

#[test]
fn production_solver_converges_to_the_reference_mode() {
    let base = GearboxConfig::embedded_default();
    let imp = impacting_scenario(&base).unwrap();
    let r = compare(
        &base.clone().validated().unwrap(),
        &imp,
        base.solver.substeps,
        1e-9,
        0.05,
        0.1,
    )
    .unwrap();
    assert_eq!(
        base.solver.substeps, 1,
        "the default is one step per sample"
    );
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
    // the peak force too, now that the contact events are located within the step and the
    // step is refined while the teeth rattle (5.9 % before, docs/solver.md)
    assert!(r.impact_peak_error < 0.02, "{r:?}");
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
fn halving_the_step_reduces_the_smooth_error_by_the_fourth_order() {
    // the production method (Kutta–Merson) is 4th order: halving h should shrink the error
    // by ~16 (at least 8 here)
    let base = GearboxConfig::embedded_default();
    let imp = impacting_scenario(&base).unwrap();
    let a = compare(
        &base.clone().validated().unwrap(),
        &imp,
        1,
        1e-10,
        0.01,
        0.01,
    )
    .unwrap();
    let b = compare(
        &base.clone().validated().unwrap(),
        &imp,
        2,
        1e-10,
        0.01,
        0.01,
    )
    .unwrap();
    let ratio = a.smooth_mesh_force_error / b.smooth_mesh_force_error;
    assert!(ratio > 8.0, "error ratio {ratio}: {a:?} {b:?}");
}

#[test]
fn located_contact_events_restore_the_peak_force_without_refinement() {
    // event location alone (no rattle refinement) at S = 4: the peak force was 19 % off the
    // reference before the contact events were located (docs/solver.md), about 0.1 % now;
    // the reference (Dormand–Prince, rtol 1e-9) is the check
    let mut base = GearboxConfig::embedded_default();
    base.solver.contact_substeps = 1;
    let imp = impacting_scenario(&base).unwrap();
    let r = compare(&base.clone().validated().unwrap(), &imp, 4, 1e-9, 0.05, 0.1).unwrap();
    assert!(r.impact_peak_error < 0.02, "{r:?}");
    assert!(r.impact_p99_error < 0.02, "{r:?}");
    assert!(r.impact_harmonic_error < 0.02, "{r:?}");
}

/// Runs `samples` samples of `cfg` (a torque ramp half-way when `ramp`) and returns every
/// sample's displacements, velocities, accelerations and mesh forces, and the number of
/// steps with contact events.
fn trajectory(cfg: &GearboxConfig, samples: usize, ramp: bool) -> (Vec<f64>, u64) {
    let mut sim = Simulation::new(Model::from_config(cfg).unwrap());
    let mut out = Vec::new();
    let mut rec = |s: &SampleView<'_>| {
        out.extend_from_slice(s.displacement);
        out.extend_from_slice(s.velocity);
        out.extend_from_slice(s.acceleration);
        out.extend_from_slice(s.mesh_force_n);
    };
    sim.advance(samples / 2, &mut rec).unwrap();
    if ramp {
        let w = sim.inputs_in_force().input_speed_rad_s;
        let t = sim.inputs_in_force().load_torque_n_m;
        sim.set_inputs(Inputs {
            input_speed_rad_s: 1.01 * w,
            load_torque_n_m: 0.9 * t,
        })
        .unwrap();
    }
    sim.advance(samples - samples / 2, &mut rec).unwrap();
    (out, sim.event_stats().steps_with_events)
}

#[test]
fn without_contact_events_the_trajectory_is_the_plain_rk4_one_bit_for_bit() {
    // rated load: the teeth never separate, so event location must change nothing at all
    // (the plain RK4 path is the one with `locate_contact_events: false`)
    for ramp in [false, true] {
        let on = GearboxConfig::embedded_default();
        let mut off = on.clone();
        off.solver.locate_contact_events = false;
        let (a, events) = trajectory(&on, 2000, ramp);
        let (b, _) = trajectory(&off, 2000, ramp);
        assert_eq!(events, 0, "rated load has no contact events");
        assert_eq!(a.len(), b.len());
        let differ = a
            .iter()
            .zip(&b)
            .filter(|(x, y)| x.to_bits() != y.to_bits())
            .count();
        assert_eq!(differ, 0, "ramp {ramp}: {differ} values differ");
    }
}

/// The default (events located, steps with events corrected locally through the switching
/// meshes' rows, RK4 at 4 steps per sample while the teeth rattle) on the paper's larger
/// transmission errors (config/paper/te_20um.yaml and te_50um.yaml: 10 % load, Fig. 9),
/// where the teeth separate and impact: the impacting criteria of issue 3 against the
/// Dormand–Prince reference (rtol 1e-9), on a short window so the suite stays fast
/// (`gearbox_twin convergence --as-impacting --config config/paper/te_50um.yaml` runs it).
#[test]
fn larger_transmission_errors_meet_the_impacting_criteria() {
    for name in ["te_20um", "te_50um"] {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join(format!("config/paper/{name}.yaml"));
        let cfg = gearbox_twin::studies::cli::read_config(Some(&path)).unwrap();
        assert!(cfg.solver.locate_contact_events && cfg.solver.local_contact_correction);
        let r = compare_impacting(&cfg, 1e-9, 0.05, 0.05).unwrap();
        // the case impacts (the teeth separate for part of the time)
        assert!(r.contact_loss_fraction > 0.01, "{name}: no impacts: {r:?}");
        let m = r.impact;
        for (what, e) in [
            ("peak", m.peak),
            ("rms", m.rms),
            ("contact loss", m.contact_loss),
            ("harmonic", m.harmonic),
        ] {
            assert!(e < 0.02, "{name}: {what} {e}: {r:?}");
        }
    }
}

/// With back-flank contact (1 % load with the paper's unbalance, 50 µm transmission error,
/// 40 µm backlash on both meshes) the motion is a chaotic transient of 0.1-0.5 s, whose
/// length depends on perturbations of 1e-8 (for the reference too: Dormand–Prince at seven
/// tolerances from 1e-6 to 1e-9 was still in it at 0.2 s in four runs and had left it in
/// three), followed by one periodic rattle (RMS force 45.5 kN, contact loss 32 %), the same
/// for every solver tried (docs/solver.md, *Truth where the motion is chaotic*). Over a
/// window that includes the transient the statistics are bimodal and compare nothing; on
/// the attractor they are reproducible: production against the reference over 0.1 s after
/// 0.6 s (`gearbox_twin convergence --attractor --settle 0.6` on the case runs it).
#[test]
fn back_flank_rattle_on_its_attractor_agrees_with_the_reference() {
    let cfg = back_flank_scenario(&GearboxConfig::embedded_default()).unwrap();
    let r = compare_on_attractor(&cfg, 1e-8, 0.6, 0.1).unwrap();
    // the regime is the intended one: back-flank contact and contact loss
    assert!(r.reference.back_flank_fraction > 0.01, "{r:?}");
    assert!(r.reference.contact_loss_fraction > 0.1, "{r:?}");
    // both runs are on the attractor: their half-windows agree (measured ≤ 0.16 %; the
    // transient's 50 ms windows differ by 3-10 % in RMS force)
    for (who, halves) in [
        ("production", &r.production_halves),
        ("reference", &r.reference_halves),
    ] {
        for (name, e) in halves.entries() {
            assert!(e < 0.01, "{who} not on the attractor: {name} {e}: {r:?}");
        }
    }
    // production against the reference there (measured ≤ 0.06 %)
    for (name, e) in r.difference.entries() {
        assert!(e < ATTRACTOR_TOLERANCE, "{name}: {e}: {r:?}");
    }
}

/// The accuracy to which [`back_flank_rattle_on_its_attractor_agrees_with_the_reference`]
/// holds each statistic (docs/solver.md).
const ATTRACTOR_TOLERANCE: f64 = 0.005;
