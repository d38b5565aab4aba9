//! The production solver (the default `auto`: Kutta–Merson at one step per sample) against
//! the reference mode
//! (Dormand–Prince 5(4), rtol 1e-9): issue 3's accuracy criteria, on a shortened window so
//! the suite stays fast (`gearbox_twin convergence --duration 0.1` runs the full study).

use gearbox_twin::convergence::{
    back_flank_scenario, compare, compare_by_regime, compare_impacting, impacting_scenario,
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

/// Mesh forces of the first `samples` samples of `cfg`, sample-major.
fn mesh_forces(cfg: &GearboxConfig, samples: usize) -> Vec<f64> {
    let mut sim = Simulation::new(Model::from_config(cfg).unwrap());
    let mut out = Vec::new();
    sim.advance(samples, &mut |s: &SampleView<'_>| {
        out.extend_from_slice(s.mesh_force_n)
    })
    .unwrap();
    out
}

/// A contact pulse shorter than one step: on config/paper/te_50um.yaml with the herringbone
/// halves in phase (aligned apexes) every mesh is apart from 0.16 ms, the whole train flies
/// free, and in the sample ending at 0.527 ms a planet's mesh touches and lets go again
/// within one Kutta–Merson step. Its branches at the step's ends are equal, so a watch of
/// the ends alone missed it: its force entered some stages unlocated, and the first impact
/// at 0.586 ms came 99 N (0.4 %) off, 410 N over the first millisecond (docs/solver.md, *A
/// contact pulse inside one step*). The reference is Dormand–Prince at rtol 1e-9; every
/// mesh force of every sample over the first 1.2 ms must be within 20 N of it (4.2 N now,
/// as at two steps per sample).
#[test]
fn a_contact_pulse_inside_one_step_is_seen() {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("config/paper/te_50um.yaml");
    let mut cfg: GearboxConfig =
        (*gearbox_twin::studies::cli::read_config(Some(&path)).unwrap()).clone();
    cfg.set_path("gears.herringbone_apex_offset_m", "0")
        .unwrap();
    let samples = (1.2e-3 * cfg.solver.sample_rate_hz) as usize;
    let production = mesh_forces(&cfg, samples);
    let mut reference = cfg.clone();
    reference.set_path("solver.method", "reference").unwrap();
    reference
        .set_path("solver.reference_tolerance", "1e-9")
        .unwrap();
    let reference = mesh_forces(&reference, samples);
    let worst = production
        .iter()
        .zip(&reference)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    // the case impacts hard: the first impact reaches tens of kN
    assert!(reference.iter().cloned().fold(0.0, f64::max) > 2e4);
    assert!(worst < 20.0, "largest mesh-force difference {worst} N");
}

/// With back-flank contact (1 % load with the paper's unbalance, 50 µm transmission error,
/// 40 µm backlash on both meshes) the motion is a chaotic transient (RMS force 30-35 kN,
/// contact loss 43-46 %) that ends on a periodic rattle (45.5 kN, 32 %) at a time no solver
/// can predict: perturbations of 1e-9 m move it by a second or more (0.1 s to 1.4 s were
/// measured, for the reference too; docs/solver.md, *Truth where the motion is chaotic*). A
/// fixed window would compare regimes, not solvers. So each run is cut into 0.1 s windows,
/// each window classified by its RMS force (40 kN lies between the regimes), and the
/// statistics of every regime that both runs visit are compared, against the reference's own
/// spread (the reference from a state perturbed by 1 nm) as the floor.
#[test]
fn back_flank_rattle_agrees_with_the_reference_regime_by_regime() {
    let cfg = back_flank_scenario(&GearboxConfig::embedded_default()).unwrap();
    let r = compare_by_regime(&cfg, 1e-8, 0.05, 0.6, 0.1, 40e3).unwrap();
    // the transient is where every run starts: it is compared
    assert!(r.regimes.iter().any(|g| g.regime == "transient"), "{r:?}");
    for g in &r.regimes {
        let floor = g.reference_spread.unwrap_or_default();
        for ((name, e), (_, s)) in g.difference.entries().iter().zip(floor.entries()) {
            let tol = (2.0 * s).max(REGIME_TOLERANCE);
            assert!(*e < tol, "{}: {name} {e} (spread {s}): {r:?}", g.regime);
        }
    }
}

/// The accuracy to which [`back_flank_rattle_agrees_with_the_reference_regime_by_regime`]
/// holds each statistic where the reference's spread is smaller (docs/solver.md).
const REGIME_TOLERANCE: f64 = 0.03;
