//! Physics checks of the engine (issue 3): limiting cases, conservation laws, analytical
//! results. Each test names its reference.

use gearbox_twin::analysis::{modal, spectrum};
use gearbox_twin::geometry::CharacteristicFrequencies;
use gearbox_twin::model::{Half, MeshKind};
use gearbox_twin::outputs::SummarySink;
use gearbox_twin::simulation::SampleView;
use gearbox_twin::{GearboxConfig, Model, Simulation};

mod common;
use common::{make_ideal, make_undamped, set};

/// The ideal gear set: no transmission error, constant stiffness, no unbalance.
fn ideal() -> GearboxConfig {
    let mut c = GearboxConfig::embedded_default();
    make_ideal(&mut c);
    c
}

/// Paper Table 5 unbalance (10 × G6.3 permissible on planets and ring), case 1 or 2.
fn paper_unbalance(c: &mut GearboxConfig, case: u32) {
    for i in 0..5 {
        let m = if case == 1 || i == 0 { "10" } else { "0" };
        set(
            c,
            &format!("unbalance.planets.{i}.multiple_of_permissible"),
            m,
        );
    }
    let r = if case == 1 { "10" } else { "0" };
    set(c, "unbalance.ring.multiple_of_permissible", r);
    set(c, "unbalance.sun.multiple_of_permissible", "0");
}

fn run(cfg: &GearboxConfig, settle_s: f64, dur_s: f64) -> (Simulation, SummarySink) {
    let model = Model::from_config(cfg).unwrap();
    let mut sim = Simulation::new(model);
    let fs = sim.sample_rate_hz();
    sim.advance((settle_s * fs) as usize, &mut |_: &SampleView<'_>| {})
        .unwrap();
    let mut sink = SummarySink::new(sim.model());
    sim.advance((dur_s * fs) as usize, &mut sink).unwrap();
    sink.finish();
    (sim, sink)
}

#[test]
fn static_load_share_is_one_and_mean_force_matches_torque_balance() {
    // Torque balance on the ring: T = Σ_n Σ_halves F r_b,ring cos β_b, so for equal sharing
    // each half carries F = T / (N · 2 · r_b,ring · cos β_b) (Zhang et al. 2025, Eq. 28 → 1).
    let cfg = ideal();
    let (sim, sink) = run(&cfg, 0.05, 0.05);
    let model = sim.model();
    let ideal_f = model.ideal_mesh_force_n(cfg.operating.load_torque_n_m);
    assert!((ideal_f - 4988.64).abs() < 0.1, "{ideal_f}");
    for kind in [MeshKind::SunPlanet, MeshKind::RingPlanet] {
        let mut pair_means = Vec::new();
        for p in 0..5 {
            let l = model.mesh_index(kind, p, Half::Left).unwrap();
            let r = model.mesh_index(kind, p, Half::Right).unwrap();
            // the two helix halves together carry twice the ideal force
            let pair = 0.5 * (sink.mesh[l].mean_n + sink.mesh[r].mean_n);
            assert!(
                (pair - ideal_f).abs() < 1e-3 * ideal_f,
                "{kind:?} planet {p}: {pair} vs {ideal_f}"
            );
            pair_means.push(pair);
        }
        let spread = pair_means.iter().cloned().fold(f64::MIN, f64::max)
            - pair_means.iter().cloned().fold(f64::MAX, f64::min);
        assert!(spread < 1e-6 * ideal_f, "unequal sharing {spread}");
    }
    for w in &sink.windows {
        for b in [w.b_s, w.b_s_prime, w.b_r, w.b_r_prime] {
            assert!((b - 1.0).abs() < 1e-6, "load sharing {b}");
        }
    }
    // no contact loss under steady rated load
    assert!(sink.mesh.iter().all(|m| m.contact_loss_fraction == 0.0));
}

#[test]
fn static_equilibrium_balances_the_load_torque() {
    // K q = f must hold at the solution, and the resulting mesh forces sum to the torque.
    let cfg = ideal();
    let model = Model::from_config(&cfg).unwrap();
    let q = model.static_equilibrium(9840.0, 942.48).unwrap();
    let sum: f64 = model
        .meshes()
        .iter()
        .filter(|m| m.kind == MeshKind::RingPlanet)
        .map(|m| m.mean_stiffness_n_m * (m.row.dot(q.as_slice()) - m.backlash_m))
        .sum();
    let g = model.geometry();
    let torque = sum * g.base_radius_ring_m * g.base_helix_angle_rad.cos();
    assert!((torque - 9840.0).abs() < 1e-6 * 9840.0, "{torque}");
}

#[test]
fn energy_is_conserved_without_damping_and_with_constant_stiffness() {
    // Conservative system: E = ½ vᵀMv + ½ Σ k d² + ½ Σ k g(δ)² − T_L θ_ring is a constant of
    // motion when damping is zero, stiffness constant and the drive speed constant
    // (gyroscopic moments do no work). The backlash dead zone is a conservative potential.
    let mut cfg = ideal();
    make_undamped(&mut cfg);
    set(&mut cfg, "solver.substeps", "16");
    let model = Model::from_config(&cfg).unwrap();
    let ring_rz = model
        .dof_labels()
        .iter()
        .position(|l| l == "ring.rz")
        .unwrap();
    let load = cfg.operating.load_torque_n_m;
    let n = model.dof_count();
    let mut sim = Simulation::new(model);
    // perturb the static equilibrium: every body gets a velocity kick (no tooth separation)
    let q0 = sim.view().displacement.to_vec();
    let v0: Vec<f64> = (0..n)
        .map(|i| 1e-3 * ((i * 7919 % 13) as f64 / 6.0 - 1.0))
        .collect();
    sim.set_state(&q0, &v0);
    let energy = |sim: &Simulation| {
        let e = sim.energies();
        let q = sim.view().displacement[ring_rz];
        e.vibration_kinetic_energy_j.iter().sum::<f64>()
            + e.support_strain_energy_j.iter().sum::<f64>()
            + e.mesh_strain_energy_j.iter().sum::<f64>()
            - load * q
    };
    let e0 = energy(&sim);
    let mut emin = e0;
    let mut emax = e0;
    for _ in 0..20 {
        sim.advance(128, &mut |_: &SampleView<'_>| {}).unwrap();
        let e = energy(&sim);
        emin = emin.min(e);
        emax = emax.max(e);
    }
    // compare with the energy of the perturbation (initial vibratory kinetic energy)
    sim.set_state(&q0, &v0);
    let ke_scale = sim
        .energies()
        .vibration_kinetic_energy_j
        .iter()
        .sum::<f64>();
    assert!(ke_scale > 1e-6, "no motion: {ke_scale}");
    assert!(
        (emax - emin) < 1e-6 * ke_scale,
        "energy drift {} over scale {}",
        emax - emin,
        ke_scale
    );
}

#[test]
fn modes_of_equally_spaced_planets_have_the_lin_parker_multiplicities() {
    // Lin & Parker (1999, J. Vib. Acoust. 121:316) and Eritenel & Parker (2009, J. Mech. Des.
    // 131:051002): rotational modes are single, translational modes double, planet modes have
    // multiplicity N − 3.
    let model = Model::from_config(&GearboxConfig::embedded_default()).unwrap();
    let modes = modal::modes(&model);
    assert_eq!(modes.len(), 42);
    let mut counts = [0usize; 3];
    for m in &modes {
        let expect = match m.class {
            modal::ModeClass::Rotational => {
                counts[0] += 1;
                1
            }
            modal::ModeClass::Translational => {
                counts[1] += 1;
                2
            }
            modal::ModeClass::Planet => {
                counts[2] += 1;
                5 - 3
            }
            modal::ModeClass::Mixed => panic!("mixed mode at {} Hz", m.frequency_hz),
        };
        assert_eq!(
            m.multiplicity, expect,
            "{:?} at {} Hz",
            m.class, m.frequency_hz
        );
        assert!(m.frequency_hz > 1.0);
    }
    // every DOF is in exactly one class: 42 = rot + trans + planet
    assert_eq!(counts.iter().sum::<usize>(), 42);
    assert!(counts.iter().all(|&c| c > 0), "{counts:?}");
    // the planar (Lin & Parker) model: 3 DOF per body, 21 modes, same structure
    let mut p = GearboxConfig::embedded_default();
    set(&mut p, "bodies.dof_set", "planar");
    set(&mut p, "gears.gear_type", "spur");
    let pm = modal::modes(&Model::from_config(&p).unwrap());
    assert_eq!(pm.len(), 21);
    let rot = pm
        .iter()
        .filter(|m| m.class == modal::ModeClass::Rotational)
        .count();
    let planet = pm
        .iter()
        .filter(|m| m.class == modal::ModeClass::Planet)
        .count();
    // Lin & Parker: 3 rotational (central members' rz + in-phase planets), N−3 planet modes
    // per planet DOF (3 × 2 = 6), the rest translational pairs
    assert_eq!(planet, 6);
    assert_eq!((21 - rot - planet) % 2, 0);
}

/// Force signal of sun–planet 1 (left half) after settling.
fn force_signal(cfg: &GearboxConfig, settle: f64, dur: f64) -> (Vec<f64>, f64) {
    let model = Model::from_config(cfg).unwrap();
    let idx = model
        .mesh_index(MeshKind::SunPlanet, 0, Half::Left)
        .unwrap();
    let mut sim = Simulation::new(model);
    let fs = sim.sample_rate_hz();
    sim.advance((settle * fs) as usize, &mut |_: &SampleView<'_>| {})
        .unwrap();
    let mut x = Vec::new();
    sim.advance((dur * fs) as usize, &mut |s: &SampleView<'_>| {
        x.push(s.mesh_force_n[idx])
    })
    .unwrap();
    (x, fs)
}

#[test]
fn spectrum_peaks_at_mesh_harmonics_and_shows_unbalance_lines_and_sidebands() {
    // Zhang et al. 2025, Section 4 / Fig. 5: the mesh force spectrum holds f_m and its
    // harmonics; with unbalance, lines at f_p and f_r and sidebands f_m ± m f_p (Eq. 25).
    let mut cfg = GearboxConfig::embedded_default();
    paper_unbalance(&mut cfg, 1);
    let (x, fs) = force_signal(&cfg, 0.05, 0.2);
    let s = spectrum::amplitude_spectrum(&x, fs);
    let model = Model::from_config(&cfg).unwrap();
    let f =
        CharacteristicFrequencies::new(model.ratios(), 48, 5, 9000.0 * std::f64::consts::PI / 30.0);
    let (peak_f, _) = s.peak_in(500.0, 25000.0).unwrap();
    assert!((peak_f - f.mesh_hz).abs() < s.resolution_hz, "{peak_f}");
    let floor = {
        let mut a = s.amplitude.clone();
        a.sort_by(|a, b| a.total_cmp(b));
        a[a.len() / 2]
    };
    for h in [2.0, 3.0] {
        assert!(
            s.amplitude_near(h * f.mesh_hz, 1) > 100.0 * floor,
            "harmonic {h}"
        );
    }
    let ap = s.amplitude_near(f.planet_hz, 1);
    let ar = s.amplitude_near(f.ring_hz, 1);
    let sb = s.amplitude_near(f.mesh_hz + f.planet_hz, 1);
    assert!(ap > 30.0 * floor, "f_p line {ap} vs floor {floor}");
    assert!(ar > 30.0 * floor, "f_r line {ar} vs floor {floor}");
    assert!(
        sb > 30.0 * floor,
        "f_m + f_p sideband {sb} vs floor {floor}"
    );
    // without unbalance the same lines are absent (more than 20 times lower)
    let mut bal = cfg.clone();
    paper_unbalance(&mut bal, 2);
    set(&mut bal, "unbalance.planets.0.multiple_of_permissible", "0");
    let (y, _) = force_signal(&bal, 0.15, 0.2);
    let t = spectrum::amplitude_spectrum(&y, fs);
    // (what remains is the decaying start transient of the 188 Hz rotational mode)
    assert!(t.amplitude_near(f.planet_hz, 1) < 0.05 * ap);
    assert!(t.amplitude_near(f.mesh_hz + f.planet_hz, 1) < 0.05 * sb);
}

#[test]
fn contact_is_lost_at_one_percent_load_and_never_at_twice_rated() {
    // Zhang et al. 2025 Section 4 (Figs. 6-7): with the Table 5 unbalance, teeth separate
    // and impact at 1 % of rated load; at 200 % the gears mesh continuously.
    let mut light = GearboxConfig::embedded_default();
    paper_unbalance(&mut light, 2);
    set(&mut light, "operating.load_torque_n_m", "98.4");
    let (_, s1) = run(&light, 0.05, 0.1);
    let loss = s1
        .mesh
        .iter()
        .map(|m| m.contact_loss_fraction)
        .fold(0.0, f64::max);
    assert!(loss > 0.05, "contact loss at 1 % load: {loss}");
    let mut heavy = light.clone();
    set(&mut heavy, "operating.load_torque_n_m", "19680");
    let (_, s2) = run(&heavy, 0.05, 0.1);
    for m in &s2.mesh {
        assert_eq!(m.contact_loss_fraction, 0.0);
        assert_eq!(m.backflank_contact_fraction, 0.0);
    }
}

#[test]
fn speed_changes_are_followed_by_the_mesh_frequency() {
    // The mesh angle is integrated from the speed in force: after a slewed step from
    // 9000 to 6000 rpm the measured mesh frequency is Z_s · 100 Hz = 4800 Hz.
    let mut cfg = ideal();
    set(
        &mut cfg,
        "meshes.sun_planet.transmission_error",
        "[{order: 1, amplitude: 2.0e-6, phase_deg: 0}]",
    );
    set(&mut cfg, "operating.speed_slew_rad_s2", "20000");
    let model = Model::from_config(&cfg).unwrap();
    let idx = model
        .mesh_index(MeshKind::SunPlanet, 0, Half::Left)
        .unwrap();
    let mut sim = Simulation::new(model);
    let fs = sim.sample_rate_hz();
    sim.set_inputs(gearbox_twin::Inputs {
        input_speed_rad_s: 6000.0 * std::f64::consts::PI / 30.0,
        load_torque_n_m: 9840.0,
    })
    .unwrap();
    sim.advance((0.06 * fs) as usize, &mut |_: &SampleView<'_>| {})
        .unwrap();
    assert!((sim.inputs_in_force().input_speed_rad_s - 628.3185).abs() < 1e-3);
    let mut x = Vec::new();
    sim.advance(8192, &mut |s: &SampleView<'_>| x.push(s.mesh_force_n[idx]))
        .unwrap();
    let s = spectrum::amplitude_spectrum(&x, fs);
    let (f, _) = s.peak_in(1000.0, 20000.0).unwrap();
    assert!((f - 4800.0).abs() < s.resolution_hz, "{f}");
}

#[test]
fn bad_inputs_are_refused_and_change_nothing() {
    let mut sim = Simulation::new(Model::from_config(&GearboxConfig::embedded_default()).unwrap());
    let before = sim.target_inputs();
    for (w, t) in [
        (f64::NAN, 0.0),
        (f64::INFINITY, 0.0),
        (-1.0, 0.0),
        (1e6, 0.0),
        (100.0, f64::NAN),
        (100.0, 1e9),
    ] {
        assert!(
            sim.set_inputs(gearbox_twin::Inputs {
                input_speed_rad_s: w,
                load_torque_n_m: t
            })
            .is_err()
        );
        assert_eq!(sim.target_inputs(), before);
    }
}

#[test]
fn runaway_state_is_reported_and_never_output() {
    // An absurdly soft support with huge unbalance drives the state past the runaway limit:
    // advance returns an error and the sink never sees the bad sample.
    let mut cfg = GearboxConfig::embedded_default();
    set(
        &mut cfg,
        "supports.ring.stiffness",
        "[1.0, 1.0, 1.0e8, 5.0e6, 5.0e6, 0.0]",
    );
    set(&mut cfg, "supports.ring.damping_ratio", "0");
    set(&mut cfg, "unbalance.ring.multiple_of_permissible", "1000");
    set(&mut cfg, "solver.runaway_displacement_m", "1e-4");
    let mut sim = Simulation::new(Model::from_config(&cfg).unwrap());
    let mut max_seen: f64 = 0.0;
    let r = sim.advance(51200, &mut |s: &SampleView<'_>| {
        for &q in &s.displacement[..3] {
            max_seen = max_seen.max(q.abs());
        }
        assert!(s.mesh_force_n.iter().all(|f| f.is_finite()));
    });
    assert!(
        matches!(r, Err(gearbox_twin::SimError::Runaway { .. })),
        "{r:?}"
    );
    assert!(max_seen <= 1e-4 * 100.0);
}

#[test]
fn non_finite_state_is_reported_and_never_output() {
    // a NaN velocity in one DOF (as an overflow would leave it): the first sample fails,
    // the error names a DOF, and the sink never sees a sample
    let cfg = GearboxConfig::embedded_default();
    let mut sim = Simulation::new(Model::from_config(&cfg).unwrap());
    sim.advance(64, &mut gearbox_twin::simulation::NullSink)
        .unwrap();
    let q = sim.view().displacement.to_vec();
    let mut v = sim.view().velocity.to_vec();
    v[7] = f64::NAN;
    sim.set_state(&q, &v);
    let mut seen = 0;
    let r = sim.advance(10, &mut |_: &SampleView<'_>| seen += 1);
    match r {
        Err(gearbox_twin::SimError::NonFinite { dof, .. }) => {
            assert!(sim.model().dof_labels().contains(&dof), "{dof}")
        }
        other => panic!("{other:?}"),
    }
    assert_eq!(seen, 0);
    // a finite but runaway-free state is accepted again afterwards
    v[7] = 0.0;
    sim.set_state(&q, &v);
    sim.advance(10, &mut |_: &SampleView<'_>| seen += 1)
        .unwrap();
    assert_eq!(seen, 10);
}

/// Load sharing under back-flank contact (issue 15): the paper's Eq. 28 divides a planet's
/// mesh force by the mean of the set's, which is a share of the load only while the forces
/// push. Under back-flank rattle (1 % load with the paper's unbalance, 50 µm transmission
/// error, 40 µm backlash: `convergence::back_flank_scenario`) the signed forces gave
/// coefficients of 35-58 for five planets. The coefficients are now each planet's share of
/// the set's drive-flank load (`outputs::LoadSharingWindow`): every one within `[0, N]`, and
/// the planets' shares of each sample add up to `N`, so the planets' window means add up to
/// `N` (a partition of the load).
#[test]
fn load_sharing_is_a_share_of_the_drive_load_under_back_flank_contact() {
    use gearbox_twin::outputs::LoadSharingAccumulator;
    let cfg =
        gearbox_twin::convergence::back_flank_scenario(&GearboxConfig::embedded_default()).unwrap();
    let model = Model::from_config(&cfg).unwrap();
    let n = model.planet_count() as f64;
    let mut acc = LoadSharingAccumulator::new(&model, 1024);
    let mut sim = Simulation::new(model);
    let mut windows = Vec::new();
    sim.advance(5 * 1024, &mut |s: &SampleView<'_>| {
        windows.extend(acc.push(s));
    })
    .unwrap();
    assert_eq!(windows.len(), 5);
    let back: usize = windows.iter().map(|w| w.back_flank_samples).sum();
    assert!(
        back > 1000,
        "the case reaches the back flank: {back} samples"
    );
    for w in &windows {
        assert!(w.valid_samples > 0);
        for (what, v) in [
            ("sun left", &w.sun_left),
            ("sun right", &w.sun_right),
            ("ring left", &w.ring_left),
            ("ring right", &w.ring_right),
        ] {
            for b in v {
                assert!((0.0..=n + 1e-12).contains(b), "{what}: {b} outside [0, N]");
            }
        }
        for (what, m) in [
            ("sun left", &w.sun_left_mean),
            ("sun right", &w.sun_right_mean),
            ("ring left", &w.ring_left_mean),
            ("ring right", &w.ring_right_mean),
        ] {
            let sum: f64 = m.iter().sum();
            assert!((sum - n).abs() < 1e-9, "{what}: the means add up to {sum}");
        }
        assert!(w.b_s <= n + 1e-12 && w.b_s >= 1.0, "B_s {}", w.b_s);
    }
}
