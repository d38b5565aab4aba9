//! Unit tests of the sample loop's stages: the input ramp, the nominal kinematics, the
//! health check and its rollback, and the input limits.

use super::*;
use crate::config::GearboxConfig;

fn sim(edit: impl FnOnce(&mut GearboxConfig)) -> Simulation {
    let mut c = GearboxConfig::embedded_default();
    edit(&mut c);
    Simulation::new(Model::from_config(&c).unwrap())
}

/// The inputs in force move toward their targets at the slew limits, linearly within each
/// sample, and stop exactly at the target (the slew limit is the configured rate × dt).
#[test]
fn inputs_ramp_at_the_slew_limits_and_stop_at_the_target() {
    let mut s = sim(|_| {});
    let dt = 1.0 / s.sample_rate_hz();
    let op = s.model().config().operating.clone();
    let start = s.inputs_in_force();
    let target = Inputs {
        input_speed_rad_s: start.input_speed_rad_s - 10.0,
        load_torque_n_m: start.load_torque_n_m + 1000.0,
    };
    s.set_inputs(target).unwrap();
    s.advance(1, &mut NullSink).unwrap();
    let now = s.inputs_in_force();
    let dw = now.input_speed_rad_s - start.input_speed_rad_s;
    let dtq = now.load_torque_n_m - start.load_torque_n_m;
    assert!((dw + op.speed_slew_rad_s2 * dt).abs() < 1e-9, "{dw}");
    assert!((dtq - op.torque_slew_n_m_s * dt).abs() < 1e-6, "{dtq}");
    // 10 rad/s at 500 rad/s² takes 20 ms; 1000 N m at 2e5 N m/s takes 5 ms
    let n = (0.03 / dt).ceil() as usize;
    s.advance(n, &mut NullSink).unwrap();
    assert_eq!(s.inputs_in_force(), target);
}

/// At steady inputs the mesh angle advances by `Z_s (ω_s − ω_c) dt` per sample and every
/// body's spin angle by its absolute speed × dt (the nominal kinematics, docs/model.md).
#[test]
fn nominal_angles_advance_with_the_speed_in_force() {
    let mut s = sim(|_| {});
    let dt = 1.0 / s.sample_rate_hz();
    let w = s.inputs_in_force().input_speed_rad_s;
    s.advance(10, &mut NullSink).unwrap();
    let (m0, t0) = (s.view().mesh_angle_rad, s.time_s());
    let n = 7;
    s.advance(n, &mut NullSink).unwrap();
    let expect = wrap_tau(m0 + s.model().mesh_angle_ratio() * w * n as f64 * dt);
    let got = s.view().mesh_angle_rad;
    let d = (got - expect).abs();
    assert!(d.min(std::f64::consts::TAU - d) < 1e-9, "{got} {expect}");
    assert!((s.time_s() - t0 - n as f64 * dt).abs() < 1e-12);
    assert_eq!(s.sample_index(), 17);
}

/// A displacement beyond `solver.runaway_displacement_m` is refused with the DOF and its
/// value, and the simulation stays at the last good sample: its state, time, index, nominal
/// angles and inputs (the failed sample is not delivered).
#[test]
fn a_runaway_state_rolls_back_to_the_last_good_sample() {
    // the static deflection at rated load is some µm: a 1 nm limit is exceeded at once
    let mut s = sim(|c| {
        c.solver.runaway_displacement_m = 1e-9;
        c.solver.start_from_static_equilibrium = false;
    });
    let (t, i, q) = (s.time_s(), s.sample_index(), s.view().displacement.to_vec());
    let m = s.view().mesh_angle_rad;
    let mut delivered = 0;
    let e = s
        .advance(50, &mut |_: &SampleView<'_>| delivered += 1)
        .unwrap_err();
    match &e {
        SimError::Runaway { dof, value, .. } => {
            assert!(s.model().dof_labels().contains(dof), "{dof}");
            assert!(value.abs() > 1e-9, "{value}");
        }
        other => panic!("{other:?}"),
    }
    assert_eq!(delivered, 0, "the first sample already exceeds 1 nm");
    assert_eq!((s.sample_index(), s.time_s()), (i, t));
    assert_eq!(s.view().displacement, &q[..]);
    assert_eq!(s.view().mesh_angle_rad, m);
    // and it goes on from there once the limit allows it
    let mut ok = s.model().config().clone().into_inner();
    ok.solver.runaway_displacement_m = 0.01;
    s.reconfigure(&ok.validated().unwrap()).unwrap();
    s.advance(2, &mut NullSink).unwrap();
    assert_eq!(s.sample_index(), i + 2);
}

/// A non-finite state is refused as `NonFinite` with nothing delivered and nothing advanced.
#[test]
fn a_non_finite_state_is_refused_without_advancing() {
    let mut s = sim(|_| {});
    let mut v = s.view().velocity.to_vec();
    v[0] = f64::NAN;
    let q = s.view().displacement.to_vec();
    s.set_state(&q, &v);
    let (t, i) = (s.time_s(), s.sample_index());
    let mut delivered = 0;
    let e = s
        .advance(3, &mut |_: &SampleView<'_>| delivered += 1)
        .unwrap_err();
    assert!(matches!(e, SimError::NonFinite { .. }), "{e:?}");
    assert_eq!((delivered, s.sample_index(), s.time_s()), (0, i, t));
}

/// Inputs outside the limits or not finite are refused and change nothing.
#[test]
fn out_of_range_inputs_are_refused_and_change_nothing() {
    let mut s = sim(|_| {});
    let before = s.target_inputs();
    let max = s.model().config().operating.max_input_speed_rad_s;
    for bad in [
        Inputs {
            input_speed_rad_s: -1.0,
            ..before
        },
        Inputs {
            input_speed_rad_s: max * 1.01,
            ..before
        },
        Inputs {
            load_torque_n_m: f64::NAN,
            ..before
        },
    ] {
        assert!(s.set_inputs(bad).is_err(), "{bad:?}");
        assert_eq!(s.target_inputs(), before);
    }
}

/// `reset_at` starts where a model built with that operating point starts: the same
/// samples, bit for bit (the state, the inputs in force and the mesh forces).
#[test]
fn reset_at_equals_a_model_built_at_that_operating_point() {
    let rpm = 4000.0;
    let at = Inputs {
        input_speed_rad_s: rpm * std::f64::consts::PI / 30.0,
        load_torque_n_m: 2000.0,
    };
    let mut a = sim(|_| {});
    a.reset_at(at).unwrap();
    let mut b = sim(|c| {
        c.operating.input_speed_rpm = rpm;
        c.operating.load_torque_n_m = at.load_torque_n_m;
    });
    assert_eq!(b.inputs_in_force().load_torque_n_m, at.load_torque_n_m);
    for s in [&mut a, &mut b] {
        s.advance(20, &mut NullSink).unwrap();
    }
    assert_eq!(a.view().displacement, b.view().displacement);
    assert_eq!(a.view().mesh_force_n, b.view().mesh_force_n);
    assert_eq!(a.inputs_in_force(), b.inputs_in_force());
    let bad = Inputs {
        input_speed_rad_s: -1.0,
        ..at
    };
    let before = a.view().displacement.to_vec();
    assert!(a.reset_at(bad).is_err());
    assert_eq!(a.view().displacement, &before[..]);
}
