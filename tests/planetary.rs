//! The planetary arrangement made correct (issue 14): torque and power balance at speed in
//! both arrangements and every DOF set, the torsional DOF set carrying the load, and a static
//! start on the loaded flank. Each test names its reference.

use gearbox_twin::model::MeshKind;
use gearbox_twin::outputs::SummarySink;
use gearbox_twin::simulation::SampleView;
use gearbox_twin::{GearboxConfig, Model, Simulation};

mod common;
use common::{make_ideal, make_undamped, set, state_after, undamped_energy_drift};

/// The ideal gear set in `arrangement` with the DOF set `dofs` at `rpm`: no transmission
/// error, constant mesh stiffness, no unbalance (a steady state without vibration).
fn ideal(arrangement: &str, dofs: &str, rpm: f64) -> GearboxConfig {
    let mut c = GearboxConfig::embedded_default();
    set(&mut c, "gears.arrangement", arrangement);
    set(&mut c, "bodies.dof_set", dofs);
    set(&mut c, "operating.input_speed_rpm", &rpm.to_string());
    make_ideal(&mut c);
    c
}

/// Mean force of the sun and of the ring meshes over `dur_s` after `settle_s` [N].
fn mean_mesh_forces(cfg: &GearboxConfig, settle_s: f64, dur_s: f64) -> (f64, f64, Model) {
    let model = Model::from_config(cfg).unwrap();
    let mut sim = Simulation::new(model.clone());
    let fs = sim.sample_rate_hz();
    sim.advance((settle_s * fs).round() as usize, &mut |_: &SampleView<
        '_,
    >| {})
        .unwrap();
    let mut sink = SummarySink::new(sim.model());
    sim.advance((dur_s * fs).round() as usize, &mut sink)
        .unwrap();
    sink.finish();
    let mean = |kind: MeshKind| {
        let f: Vec<f64> = (model.meshes().iter().zip(&sink.mesh))
            .filter(|(m, _)| m.kind == kind)
            .map(|(_, s)| s.mean_n)
            .collect();
        f.iter().sum::<f64>() / f.len() as f64
    };
    (mean(MeshKind::SunPlanet), mean(MeshKind::RingPlanet), model)
}

/// Torque balance of the gear set: the output torque is carried by `N · halves` meshes on the
/// arm `r_b,ring` (star, ring output) or `r_b,sun + r_b,ring` (planetary, carrier output:
/// each planet carries the sun and the ring force at the centre distance, `2 a cos α_t`), and
/// the sun's torque times its speed equals the output power (Willis:
/// `ω_s / ω_out = r_b,ring / r_b,sun` or `(r_b,sun + r_b,ring) / r_b,sun`), so with equal
/// sun and ring mesh forces both balances say `F = T / (N · halves · arm · cos β_b)`
/// (`Model::ideal_mesh_force_n`). In the steady state of an ideal gear set without
/// vibration the mean sun and ring mesh forces must equal it: to 0.1 % at 0, 4500 and
/// 9000 rpm, both arrangements, the full, planar and torsional DOF sets. The rotating
/// carrier frame of the planetary arrangement must not change it: its centripetal force on
/// the planets following the carrier's rigid rotation is balanced by the steady centrifugal
/// pin loads turning with the carrier (docs/model.md §5). Before this was modelled the
/// planetary error grew as `m_p Ω_c²` (3.0 % at 9000 rpm), and the torsional planetary set
/// carried 0.2 N.
#[test]
fn torque_and_power_balance_hold_at_speed_in_both_arrangements_and_every_dof_set() {
    let mut worst: f64 = 0.0;
    let mut report = Vec::new();
    for arrangement in ["star", "planetary"] {
        for dofs in ["full", "planar", "torsional"] {
            for rpm in [0.0, 4500.0, 9000.0] {
                let cfg = ideal(arrangement, dofs, rpm);
                let (sun, ring, model) = mean_mesh_forces(&cfg, 0.3, 0.02);
                let ideal_f = model.ideal_mesh_force_n(cfg.operating.load_torque_n_m);
                let (es, er) = (sun / ideal_f - 1.0, ring / ideal_f - 1.0);
                report.push(format!(
                    "{arrangement} {dofs} {rpm} rpm: sun {:+.4} %, ring {:+.4} %",
                    100.0 * es,
                    100.0 * er
                ));
                worst = worst.max(es.abs()).max(er.abs());
            }
        }
    }
    let report = report.join("\n");
    println!("{report}");
    assert!(worst < 1e-3, "balance error {worst:.2e}:\n{report}");
}

/// A planetary run starts in its steady state: the static equilibrium (docs/model.md §7)
/// puts every mesh on the flank the load presses (the drive flank for a resisting load on the
/// carrier, whose output sign is negative) and includes the carrier-frame terms, so the mean
/// mesh force over the first millisecond after the start is the torque-balance force
/// (`Model::ideal_mesh_force_n`) to 0.5 %. A start on the wrong flank began at 0 N and took
/// about 0.2 s to settle.
#[test]
fn a_planetary_run_starts_from_its_steady_state() {
    for dofs in ["full", "torsional"] {
        let cfg = ideal("planetary", dofs, 9000.0);
        let (sun, ring, model) = mean_mesh_forces(&cfg, 0.0, 0.001);
        let ideal_f = model.ideal_mesh_force_n(cfg.operating.load_torque_n_m);
        for (what, f) in [("sun", sun), ("ring", ring)] {
            assert!(
                (f / ideal_f - 1.0).abs() < 5e-3,
                "{dofs}: {what} mean {f:.1} N in the first ms vs {ideal_f:.1} N"
            );
        }
    }
}

/// The torsional DOF set of the planetary arrangement is the purely torsional model: the
/// limit of Lin & Parker's (1999, J. Vib. Acoust. 121:316) rotational–translational model with
/// rigid planet bearings, where the planets' translations relative to the carrier vanish, so
/// each planet moves with its pin, its mass adds `m_p a²` to the carrier's inertia and its
/// meshes see the carrier's rotation at the centre distance. The model has one DOF per member
/// (sun, N planets, carrier; the ring is held), the carrier's inertia is `I_c + N m_p a²`, and
/// no planet bearing is left.
#[test]
fn the_torsional_planetary_set_carries_the_planets_on_the_carrier() {
    let cfg = ideal("planetary", "torsional", 9000.0);
    let model = Model::from_config(&cfg).unwrap();
    assert_eq!(model.dof_count(), 1 + 5 + 1, "{:?}", model.dof_labels());
    let ic = model
        .dof_labels()
        .iter()
        .position(|l| l == "carrier.rz")
        .unwrap();
    let a = model.geometry().centre_distance_m;
    let expect = cfg.bodies.carrier.polar_inertia_kg_m2 + 5.0 * cfg.bodies.planet.mass_kg * a * a;
    let got = model.mass_diagonal()[ic];
    assert!((got / expect - 1.0).abs() < 1e-12, "{got} vs {expect}");
    // no bearing rows remain: the planets' pins are rigid in the torsional model
    assert!(
        model.supports().iter().all(|s| !s.name.contains("bearing")),
        "{:?}",
        model.support_names()
    );
}

/// Unevenly spaced planets riding on a carrier that also translates would couple the
/// carrier's translations and rotation through their masses (a mass matrix that is not
/// diagonal): refused with the field named.
#[test]
fn riding_planets_on_a_translating_carrier_must_be_balanced() {
    let mut cfg = ideal("planetary", "full", 9000.0);
    set(&mut cfg, "bodies.planet.dofs", "[rz]");
    set(&mut cfg, "bodies.carrier.dofs", "[x, y, rz]");
    set(&mut cfg, "bodies.sun.dofs", "[rz]");
    set(&mut cfg, "bodies.ring.dofs", "[x, y]");
    if let Err(e) = Model::from_config(&cfg) {
        panic!("evenly spaced planets ride: {e}");
    }
    set(
        &mut cfg,
        "gears.planet_angles_deg",
        "[18.0, 90.0, 162.0, 234.0, 299.6470588235294]",
    );
    let e = Model::from_config(&cfg).unwrap_err().to_string();
    assert!(e.contains("gears.planet_angles_deg"), "{e}");
}

/// Energy conservation (a conservation law of the undamped model): with damping and
/// excitation off and constant mesh stiffness, the equations about the steady state are
/// `M q̈ + G q̇ + K (q − q_s) = 0` with `K` symmetric (supports, meshes, and in the planetary
/// arrangement the centripetal, pin-load and mesh geometric stiffness of docs/model.md §5a)
/// and `G` skew (gyroscopic and Coriolis terms do no work), so the energy is a constant of
/// the motion. Kicked off the steady state at 9000 rpm and integrated for 1 s, the drift of
/// the energy must be that of a fourth-order integrator: below 1e-5 of the kick's energy at
/// 4 steps per sample, and shrinking by at least 2⁴ ·0.7 from 4 to 8 steps per sample. A
/// non-conservative term (an unbalanced frame torque, a missing or asymmetric stiffness) would
/// make it grow with the time, not with the step.
#[test]
fn undamped_motion_conserves_energy_in_both_arrangements() {
    for arrangement in ["star", "planetary"] {
        let mut drift = Vec::new();
        for substeps in [4, 8] {
            let mut cfg = ideal(arrangement, "full", 9000.0);
            make_undamped(&mut cfg);
            set(&mut cfg, "solver.substeps", &substeps.to_string());
            let model = Model::from_config(&cfg).unwrap();
            let n = model.dof_count();
            let v0: Vec<f64> = (0..n)
                .map(|i| 1e-3 * ((i * 7919 % 13) as f64 / 6.0 - 1.0))
                .collect();
            let (e0, spread) = undamped_energy_drift(
                &model,
                cfg.operating.load_torque_n_m,
                9000.0 * std::f64::consts::PI / 30.0,
                &v0,
            );
            assert!(e0 > 1e-7, "no motion: {e0}");
            println!(
                "{arrangement}, {substeps} steps per sample: energy drift {spread:.3e} of {e0:.3e} J"
            );
            drift.push(spread / e0);
        }
        assert!(
            drift[0] < 1e-5,
            "{arrangement}: drift {:.2e} at 4 steps per sample",
            drift[0]
        );
        assert!(
            drift[1] < drift[0] / (16.0 * 0.7),
            "{arrangement}: drift {:.2e} → {:.2e} from 4 to 8 steps per sample",
            drift[0],
            drift[1]
        );
    }
}

/// A ring on a torsional support (`supports.ring.stiffness` rz, planetary): the ring turns on
/// it and reacts its share of the torque. The moment balance of the whole gear set gives
/// `T_sun + T_ring = T_carrier` with the sun and ring forces at their base radii and equal
/// (each planet's moment balance), so the ring carries `T r_b,ring / (r_b,sun + r_b,ring)`
/// (7062 N m of the default 9840 N m) and winds up by that over its stiffness; the mesh forces
/// keep torque balance. Checked on the steady state of the dynamics (0.3 s from the static
/// start) to 0.1 %, and a star config with a ring rz support is refused.
#[test]
fn a_ring_on_a_torsional_support_reacts_its_share_of_the_torque() {
    let k_rz = 2.0e7;
    let mut cfg = ideal("planetary", "full", 4500.0);
    set(
        &mut cfg,
        "supports.ring.stiffness",
        &format!("[1.0e8, 1.0e8, 1.0e8, 5.0e6, 5.0e6, {k_rz}]"),
    );
    let model = Model::from_config(&cfg).unwrap();
    let ring_rz = model
        .dof_labels()
        .iter()
        .position(|l| l == "ring.rz")
        .expect("ring.rz is a DOF");
    let g = model.geometry();
    let t = cfg.operating.load_torque_n_m;
    let share = t * g.base_radius_ring_m / (g.base_radius_sun_m + g.base_radius_ring_m);
    let reaction = k_rz * state_after(&model, 0.3)[ring_rz].abs();
    assert!(
        (reaction / share - 1.0).abs() < 1e-3,
        "ring reaction {reaction:.1} N m vs {share:.1} N m"
    );
    let (sun, ring, _) = mean_mesh_forces(&cfg, 0.3, 0.02);
    let ideal_f = model.ideal_mesh_force_n(t);
    for f in [sun, ring] {
        assert!((f / ideal_f - 1.0).abs() < 1e-3, "{f} vs {ideal_f}");
    }
    // holding the ring rigidly or on a spring changes the DOFs (a structural change, refused
    // at run time with the field named); a new spring stiffness does not
    let held = ideal("planetary", "full", 4500.0);
    assert_eq!(
        held.structural_difference(&cfg).as_deref(),
        Some("supports.ring.stiffness.5")
    );
    let mut stiffer = cfg.clone();
    set(&mut stiffer, "supports.ring.stiffness.5", "3.0e7");
    assert_eq!(cfg.structural_difference(&stiffer), None);
    let mut star = ideal("star", "full", 4500.0);
    set(
        &mut star,
        "supports.ring.stiffness",
        &format!("[1.0e8, 1.0e8, 1.0e8, 5.0e6, 5.0e6, {k_rz}]"),
    );
    let e = Model::from_config(&star).unwrap_err().to_string();
    assert!(e.contains("supports.ring.stiffness.5"), "{e}");
}

/// A star carrier on a torsional support (`supports.carrier.stiffness` rz): the carrier turns
/// on it and reacts the torque of the whole gear set. Each planet's moment balance makes its
/// sun and ring forces equal, and its bearings carry their sum at the centre distance, so the
/// carrier reacts `T (r_b,sun + r_b,ring) / r_b,ring` (13711 N m for the default 9840 N m
/// on the ring) and winds up by that over its stiffness; the output is still the ring, so the
/// mesh forces keep the torque balance `Model::ideal_mesh_force_n`. Checked on the steady
/// state of the dynamics (0.3 s from the static start) to 0.1 %. Holding the carrier rigidly
/// or on a spring is a structural change; a planetary carrier (the output) with an rz
/// support is refused, and so are flexible shafts with the carrier on a spring.
#[test]
fn a_star_carrier_on_a_torsional_support_reacts_the_gear_sets_torque() {
    let k_rz = 5.0e7;
    let mut cfg = ideal("star", "full", 4500.0);
    set(&mut cfg, "supports.carrier.stiffness.5", &k_rz.to_string());
    let model = Model::from_config(&cfg).unwrap();
    let held = Model::from_config(&ideal("star", "full", 4500.0)).unwrap();
    assert_eq!(model.dof_count(), held.dof_count() + 1);
    let carrier_rz = model
        .dof_labels()
        .iter()
        .position(|l| l == "carrier.rz")
        .expect("carrier.rz is a DOF");
    let g = model.geometry();
    let t = cfg.operating.load_torque_n_m;
    let reaction_expected = t * (g.base_radius_sun_m + g.base_radius_ring_m) / g.base_radius_ring_m;
    let reaction = k_rz * state_after(&model, 0.3)[carrier_rz].abs();
    println!("carrier reaction {reaction:.1} N m, expected {reaction_expected:.1} N m");
    assert!(
        (reaction / reaction_expected - 1.0).abs() < 1e-3,
        "carrier reaction {reaction:.1} N m vs {reaction_expected:.1} N m"
    );
    let (sun, ring, _) = mean_mesh_forces(&cfg, 0.3, 0.02);
    let ideal_f = model.ideal_mesh_force_n(t);
    for f in [sun, ring] {
        assert!((f / ideal_f - 1.0).abs() < 1e-3, "{f} vs {ideal_f}");
    }
    let rigid = ideal("star", "full", 4500.0);
    assert_eq!(
        rigid.structural_difference(&cfg).as_deref(),
        Some("supports.carrier.stiffness.5")
    );
    let mut planetary = ideal("planetary", "full", 4500.0);
    set(&mut planetary, "supports.carrier.stiffness.5", "1.0e7");
    let e = Model::from_config(&planetary).unwrap_err().to_string();
    assert!(e.contains("supports.carrier.stiffness.5"), "{e}");
}

/// The free gear train of a torque-driven sun (`operating.sun_drive: torque`), planar and
/// spur so that it is the model of Lin & Parker (1999), "Analytical characterization of the
/// unique properties of planetary gear free vibration", J. Vib. Acoust. 121:316-321: sun
/// free in torsion, ring on a torsional spring, carrier free (its load torque is an input),
/// N = 5 equally spaced planets, three DOFs per body. Their results, checked here on
/// `analysis::modes`:
/// - the structure: 24 modes in 6 rotational modes (multiplicity 1), 6 translational pairs
///   (multiplicity 2) and 3 planet modes of multiplicity N − 3 = 2, in which the central
///   members do not move;
/// - the rigid-body rotation of the free train is one of the rotational modes, at zero
///   frequency (below 1 Hz here, the lowest elastic mode being hundreds of Hz);
/// - each planet mode's frequency is an eigenvalue of one planet with the central members
///   held, `(K_p − ω² M_p) x = 0` on the planet's (radial, tangential, rotation): `K_p =
///   k_p diag(1, 1, 0) + k_sp a aᵀ + k_rp b bᵀ` with the mesh rows `a = (−sin α, −cos α, r_b)`
///   and `b = (sin α, −cos α, −r_b)` (their Eq. for δ_sn, δ_rn with u = r_b θ), `M_p = diag(m,
///   m, I_p)`: built here from the config's numbers alone and compared to 1e-6.
///
/// With the default input shaft (speed drive) the same train has no zero mode.
#[test]
fn the_free_gear_train_has_the_classic_planetary_modes_and_a_rigid_body_rotation() {
    let mut cfg = ideal("planetary", "planar", 0.0);
    set(&mut cfg, "gears.gear_type", "spur");
    set(&mut cfg, "operating.sun_drive", "torque");
    set(&mut cfg, "supports.ring.stiffness.5", "1.0e8");
    let model = Model::from_config(&cfg).unwrap();
    assert_eq!(model.dof_count(), 24);
    let modes = gearbox_twin::analysis::modal::modes(&model);
    use gearbox_twin::analysis::modal::ModeClass;
    let count = |c: ModeClass, mult: usize| {
        modes
            .iter()
            .filter(|m| m.class == c && m.multiplicity == mult)
            .count()
    };
    for m in &modes {
        println!(
            "{:10.2} Hz {:?} x{}",
            m.frequency_hz, m.class, m.multiplicity
        );
    }
    assert_eq!(count(ModeClass::Rotational, 1), 6);
    assert_eq!(count(ModeClass::Translational, 2), 12);
    assert_eq!(count(ModeClass::Planet, 2), 6);
    assert_eq!(modes[0].class, ModeClass::Rotational);
    assert!(modes[0].frequency_hz < 1.0, "{} Hz", modes[0].frequency_hz);
    assert!(
        modes[1].frequency_hz > 100.0,
        "{} Hz",
        modes[1].frequency_hz
    );

    // one planet with the central members held (Lin & Parker's planet-mode eigenproblem)
    let g = model.geometry();
    let alpha = g.transverse_pressure_angle_rad;
    let rb = g.base_radius_planet_m;
    let k_of = |prefix: &str| {
        model
            .meshes()
            .iter()
            .find(|m| m.name.starts_with(prefix))
            .unwrap()
            .mean_stiffness_n_m
    };
    let (k_sp, k_rp) = (k_of("sun_planet1"), k_of("ring_planet1"));
    let s = &cfg.supports;
    let k_p = s.planet_bearing_left.stiffness[0] + s.planet_bearing_right.stiffness[0];
    assert_eq!(
        k_p,
        s.planet_bearing_left.stiffness[1] + s.planet_bearing_right.stiffness[1],
        "isotropic bearings, as Lin & Parker assume"
    );
    let a = nalgebra::Vector3::new(-alpha.sin(), -alpha.cos(), rb);
    let b = nalgebra::Vector3::new(alpha.sin(), -alpha.cos(), -rb);
    let k = nalgebra::Matrix3::from_diagonal(&nalgebra::Vector3::new(k_p, k_p, 0.0))
        + k_sp * a * a.transpose()
        + k_rp * b * b.transpose();
    let p = &cfg.bodies.planet;
    let m_inv_sqrt =
        nalgebra::Vector3::new(p.mass_kg, p.mass_kg, p.polar_inertia_kg_m2).map(|m| 1.0 / m.sqrt());
    let sym = nalgebra::Matrix3::from_diagonal(&m_inv_sqrt)
        * k
        * nalgebra::Matrix3::from_diagonal(&m_inv_sqrt);
    let mut analytic: Vec<f64> = sym
        .symmetric_eigenvalues()
        .iter()
        .map(|l| l.sqrt() / (2.0 * std::f64::consts::PI))
        .collect();
    analytic.sort_by(f64::total_cmp);
    let mut planet: Vec<f64> = modes
        .iter()
        .filter(|m| m.class == ModeClass::Planet)
        .map(|m| m.frequency_hz)
        .collect();
    planet.dedup_by(|x, y| (*x - *y).abs() < 1e-6 * *y);
    println!("planet modes {planet:?} Hz, Lin & Parker {analytic:?} Hz");
    assert_eq!(planet.len(), 3);
    for (f, fa) in planet.iter().zip(&analytic) {
        assert!((f / fa - 1.0).abs() < 1e-6, "{f} vs {fa} Hz");
    }

    let mut driven = cfg.clone();
    set(&mut driven, "operating.sun_drive", "speed");
    let modes = gearbox_twin::analysis::modal::modes(&Model::from_config(&driven).unwrap());
    assert!(
        modes[0].frequency_hz > 100.0,
        "{} Hz",
        modes[0].frequency_hz
    );
}

/// A torque-driven sun carries the load without an input shaft: the drive torque balances the
/// load torque by virtual work on the free train's rigid-body rotation (the Willis ratio,
/// plus in planetary the work of the linearized frame's potential on it, `TorqueDrive`), so
/// the mean mesh forces keep the torque balance (0.1 %, as with the speed drive) and the train
/// keeps its speed: over 0.3 s the sun's mean speed deviation stays below 1e-8 of the nominal
/// speed, in both arrangements, at the configured 4500 rpm and at 9000 rpm and half the load
/// (measured: 3e-10 of it at 9000 rpm). Without the frame term of the drive the planetary
/// train drifted at −0.035 rad/s² at 4500 rpm (−7.9e-3 rad/s after 0.3 s): the linearized
/// frame's potential does work on the rigid rotation. A sun without a rotation DOF is refused
/// naming `operating.sun_drive`.
#[test]
fn a_torque_driven_sun_carries_the_load_and_keeps_the_speed() {
    for arrangement in ["star", "planetary"] {
        let mut cfg = ideal(arrangement, "full", 4500.0);
        set(&mut cfg, "operating.sun_drive", "torque");
        let model = Model::from_config(&cfg).unwrap();
        assert!(
            !model.support_names().iter().any(|n| n == "input_shaft"),
            "{arrangement}: no input shaft"
        );
        let sun_rz = model
            .dof_labels()
            .iter()
            .position(|l| l == "sun.rz")
            .unwrap();
        for (rpm, load) in [(4500.0, cfg.operating.load_torque_n_m), (9000.0, 4920.0)] {
            let mut sim = Simulation::new(model.clone());
            let w = rpm * std::f64::consts::PI / 30.0;
            sim.reset_at(gearbox_twin::Inputs {
                input_speed_rad_s: w,
                load_torque_n_m: load,
            })
            .unwrap();
            let fs = sim.sample_rate_hz();
            let mut speed = Vec::new();
            sim.advance((0.3 * fs) as usize, &mut |s: &SampleView<'_>| {
                speed.push(s.velocity[sun_rz]);
            })
            .unwrap();
            let tail = &speed[speed.len() / 2..];
            let mean = tail.iter().sum::<f64>() / tail.len() as f64;
            println!(
                "{arrangement} at {rpm} rpm, {load} N m: sun speed deviation {mean:.3e} rad/s, \
                 angle {:.3e} rad",
                sim.view().displacement[sun_rz]
            );
            assert!(
                mean.abs() < 1e-8 * w,
                "{arrangement}, {rpm} rpm: {mean} rad/s"
            );
        }
        let (sun, ring, _) = mean_mesh_forces(&cfg, 0.3, 0.02);
        let ideal_f = model.ideal_mesh_force_n(cfg.operating.load_torque_n_m);
        for f in [sun, ring] {
            assert!(
                (f / ideal_f - 1.0).abs() < 1e-3,
                "{arrangement}: {f} vs {ideal_f}"
            );
        }
    }
    let mut torsionless = ideal("star", "full", 4500.0);
    set(&mut torsionless, "operating.sun_drive", "torque");
    set(&mut torsionless, "bodies.sun.dofs", "[x, y, z]");
    let e = Model::from_config(&torsionless).unwrap_err().to_string();
    assert!(e.contains("operating.sun_drive"), "{e}");
    assert_eq!(
        ideal("star", "full", 4500.0)
            .structural_difference(&{
                let mut c = ideal("star", "full", 4500.0);
                set(&mut c, "operating.sun_drive", "torque");
                c
            })
            .as_deref(),
        Some("operating.sun_drive")
    );
}

/// Bearing and support forces (`Model::support_forces`, the loads in `run`'s summary and time
/// series) are the forces that act in the dynamics: Newton's second law for each planet
/// (star arrangement, where the frame does not turn), `m_p ü = Σ_meshes F n − Σ_bearings f e`
/// with `n` each mesh's line of action (force on the planet) and `e` each bearing row's axis
/// in the planet's radial, tangential and axial directions, holds to 1e-9 of the largest force
/// at every sample of a transient (kicked off the steady state).
#[test]
fn bearing_and_mesh_forces_balance_each_planets_inertia() {
    let cfg = ideal("star", "full", 9000.0);
    let model = Model::from_config(&cfg).unwrap();
    let names = model.support_force_names();
    assert!(
        names.contains(&"planet1_bearing_left_radial_n".to_string()),
        "{names:?}"
    );
    let n = model.dof_count();
    let mut sim = Simulation::new(model.clone());
    let q0 = sim.view().displacement.to_vec();
    let v0: Vec<f64> = (0..n).map(|i| 0.02 * ((i * 31 % 7) as f64 - 3.0)).collect();
    sim.set_state(&q0, &v0);
    let mut forces = vec![0.0; model.support_rows().len()];
    let mut worst: f64 = 0.0;
    let mut checked = 0;
    sim.advance(200, &mut |s: &SampleView<'_>| {
        model.support_forces(s.displacement, s.velocity, &mut forces);
        let scale = s.mesh_force_n.iter().fold(1.0f64, |a, f| a.max(f.abs()));
        for (p, body) in model
            .bodies()
            .iter()
            .enumerate()
            .filter(|(_, b)| b.name.starts_with("planet"))
        {
            let psi = body.centre_m[1].atan2(body.centre_m[0]);
            let axes = [
                [psi.cos(), psi.sin(), 0.0],
                [-psi.sin(), psi.cos(), 0.0],
                [0.0, 0.0, 1.0],
            ];
            let mut sum = [0.0; 3];
            for (m, f) in model.meshes().iter().zip(s.mesh_force_n) {
                if 1 + m.planet == p {
                    for (acc, n) in sum.iter_mut().zip(m.normal) {
                        *acc += f * n;
                    }
                }
            }
            for sup in model
                .supports()
                .iter()
                .filter(|x| x.name.starts_with(&format!("{}_bearing_", body.name)))
            {
                for (r, label) in sup.row_labels.iter().enumerate() {
                    let axis = match *label {
                        "x" => axes[0],
                        "y" => axes[1],
                        "z" => axes[2],
                        _ => continue,
                    };
                    for (acc, e) in sum.iter_mut().zip(axis) {
                        *acc -= forces[sup.first_row + r] * e;
                    }
                }
            }
            for (k, total) in sum.iter().enumerate() {
                let i = body.dof_index[k].unwrap();
                let inertia = body.mass_kg * s.acceleration[i];
                worst = worst.max((inertia - total).abs() / scale);
            }
            checked += 1;
        }
    })
    .unwrap();
    assert_eq!(checked, 200 * 5);
    assert!(
        worst < 1e-9,
        "Newton's law off by {worst:.2e} of the largest force"
    );
}

/// The bodies' vibratory kinetic energies (`outputs::Energies`, the `energies` topic) add up
/// to the model's kinetic energy `½ q̇ᵀ M q̇` (the definition, with the mass matrix the
/// dynamics integrate) for any velocity, to 1e-12: in star and planetary, with the planets'
/// own translations and with planets riding on their pins (torsional and `[rz]` planets),
/// whose translation is the carrier's. Before, a riding planet's translational energy was
/// missing (the carrier carried its mass in the dynamics, not in the energies). And an
/// unbalance fault on a riding planet acts through its pin (it did nothing before).
#[test]
fn body_energies_add_up_to_the_kinetic_energy_and_riding_planets_take_their_faults() {
    for (arrangement, dofs) in [
        ("star", "full"),
        ("planetary", "full"),
        ("planetary", "planar"),
        ("planetary", "torsional"),
    ] {
        let cfg = ideal(arrangement, dofs, 4500.0);
        let model = Model::from_config(&cfg).unwrap();
        let n = model.dof_count();
        let v: Vec<f64> = (0..n)
            .map(|i| ((i * 37 % 11) as f64 - 5.0) * 1e-2)
            .collect();
        let mut sim = Simulation::new(model.clone());
        sim.set_state(&vec![0.0; n], &v);
        let e = gearbox_twin::outputs::Energies::of(&model, &sim.view());
        let sum: f64 = e.vibration_kinetic_energy_j.iter().sum();
        let m = model.mass_matrix();
        let vv = nalgebra::DVector::from_column_slice(&v);
        let exact = 0.5 * vv.dot(&(&m * &vv));
        println!("{arrangement} {dofs}: Σ bodies {sum:.9e} J, ½ vᵀMv {exact:.9e} J");
        assert!(
            (sum - exact).abs() <= 1e-12 * exact,
            "{arrangement} {dofs}: {sum} vs {exact} J"
        );
    }
    let run = |faults: &str| {
        let mut c = ideal("planetary", "torsional", 4500.0);
        set(&mut c, "faults", faults);
        let mut sim = Simulation::new(Model::from_config(&c).unwrap());
        let mut q = Vec::new();
        sim.advance(400, &mut |s: &SampleView<'_>| {
            q.push(s.displacement.iter().sum::<f64>())
        })
        .unwrap();
        q
    };
    let (healthy, faulty) = (
        run("[]"),
        run("[{kind: unbalance, member: planet1, severity: 1.0e-3}]"),
    );
    let diff = healthy
        .iter()
        .zip(&faulty)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    assert!(diff > 0.0, "the riding planet's unbalance did not act");
}
