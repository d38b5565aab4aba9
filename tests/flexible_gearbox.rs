//! The flexible gearbox (issue 7): member shafts as finite-element shaft lines, reduced by
//! Craig–Bampton or unreduced, inside the engine.

mod common;

use gearbox_twin::analysis::{modal, spectrum};
use gearbox_twin::geometry::CharacteristicFrequencies;
use gearbox_twin::model::{Half, MeshKind};
use gearbox_twin::{GearboxConfig, Model, SampleView, Simulation};

fn with(mut c: GearboxConfig, sets: &[(&str, &str)]) -> GearboxConfig {
    for (p, v) in sets {
        common::set(&mut c, p, v);
    }
    c
}

fn freqs(c: &GearboxConfig) -> Vec<f64> {
    modal::modes(&Model::from_config(c).unwrap())
        .iter()
        .map(|m| m.frequency_hz)
        .collect()
}

/// Shafts that stand in for the rigid supports exactly: bearings with the rigid model's
/// stiffness and damping ratio at the rigid supports' axial positions, a shaft 1000× stiffer
/// than steel and 10⁴× lighter.
fn stiff_shafts(fidelity: &str) -> GearboxConfig {
    let mat = "{youngs_modulus_pa: 2.0e14, poissons_ratio: 0.3, density_kg_m3: 0.785}";
    let shafts = format!(
        r#"
sun:
  gear_station: 0
  material: {mat}
  segments: [{{length_m: 0.1, outer_diameter_m: 0.075, subdivisions: 2}}]
  bearings:
    - {{name: sun_support, station: 0, stiffness: [2.0e7, 2.0e7, 1.0e7, 1.0e5, 1.0e5, 0.0], damping_ratio: 0.05}}
    - {{name: input_shaft, station: 0, stiffness: [0, 0, 0, 0, 0, 1.0e6], damping_ratio: 0.05}}
planet:
  gear_station: 1
  material: {mat}
  segments:
    - {{length_m: 0.06, outer_diameter_m: 0.06, inner_diameter_m: 0.04, subdivisions: 2}}
    - {{length_m: 0.06, outer_diameter_m: 0.06, inner_diameter_m: 0.04, subdivisions: 2}}
  bearings:
    - {{name: bearing_right, station: 0, stiffness: [3.0e8, 3.0e8, 1.0e8, 0, 0, 0], damping_ratio: 0.03}}
    - {{name: bearing_left, station: 2, stiffness: [5.0e8, 5.0e8, 2.0e8, 0, 0, 0], damping_ratio: 0.03}}
ring:
  gear_station: 0
  material: {mat}
  segments: [{{length_m: 0.1, outer_diameter_m: 0.12, inner_diameter_m: 0.08, subdivisions: 2}}]
  bearings:
    - {{name: ring_support, station: 0, stiffness: [1.0e8, 1.0e8, 1.0e8, 5.0e6, 5.0e6, 0.0], damping_ratio: 0.05}}
"#
    );
    with(
        GearboxConfig::embedded_default(),
        &[("model.shafts", &shafts), ("model.fidelity", fidelity)],
    )
}

#[test]
fn stiff_light_shafts_reproduce_the_rigid_model_modes() {
    // limiting case: a rigid, massless shaft on the rigid model's supports is the rigid body
    let rigid = freqs(&GearboxConfig::embedded_default());
    assert_eq!(rigid.len(), 42);
    for fid in ["flexible_reduced", "flexible_full"] {
        let f = freqs(&stiff_shafts(fid));
        assert!(f.len() > 42);
        for (a, b) in rigid.iter().zip(&f) {
            assert!(((b - a) / a).abs() < 1e-3, "{fid}: {a} vs {b}");
        }
        // the next mode is a shaft mode far above the gear modes
        assert!(f[42] > 10.0 * rigid[41], "{fid}: {}", f[42]);
    }
}

#[test]
fn reduced_modes_below_the_cutoff_agree_with_the_full_model() {
    // Craig–Bampton with fixed-interface modes below 20 kHz (the default): the system modes
    // up to the mesh frequency (7.2 kHz) within 2e-3 (measured 7.7e-4), all below half the
    // cutoff within 2e-2 (measured 1.1e-2); the reduction is Rayleigh–Ritz, so never below
    let d = GearboxConfig::embedded_default();
    let red = freqs(&with(d.clone(), &[("model.fidelity", "flexible_reduced")]));
    let full = freqs(&with(d, &[("model.fidelity", "flexible_full")]));
    assert!(red.len() < full.len());
    let cutoff = 20_000.0;
    let n_below = |f: &[f64], lim: f64| f.iter().filter(|&&x| x < lim).count();
    // (a mode may cross the cutoff itself: counts compared below half of it)
    assert_eq!(n_below(&red, 0.5 * cutoff), n_below(&full, 0.5 * cutoff));
    for (a, b) in full.iter().zip(&red).filter(|(a, _)| **a < 0.5 * cutoff) {
        let e = (b - a) / a;
        let tol = if *a < 7200.0 { 2e-3 } else { 2e-2 };
        assert!(e.abs() < tol, "{a} vs {b}");
        assert!(e > -1e-6, "below the full model: {a} vs {b}");
    }
}

fn mesh_force(c: &GearboxConfig, settle_s: f64, dur_s: f64) -> (Vec<f64>, f64, Simulation) {
    let model = Model::from_config(c).unwrap();
    let idx = model
        .mesh_index(MeshKind::SunPlanet, 0, Half::Left)
        .unwrap();
    let mut sim = Simulation::new(model);
    let fs = sim.sample_rate_hz();
    sim.advance((settle_s * fs) as usize, &mut |_: &SampleView<'_>| {})
        .unwrap();
    let mut x = Vec::new();
    let mut finite = true;
    sim.advance((dur_s * fs) as usize, &mut |s: &SampleView<'_>| {
        x.push(s.mesh_force_n[idx]);
        finite &= s
            .displacement
            .iter()
            .chain(s.velocity)
            .all(|v| v.is_finite());
    })
    .unwrap();
    assert!(finite);
    (x, fs, sim)
}

#[test]
fn reduced_time_response_matches_the_full_model() {
    // the same run (static start, rated load) in both models, RK4 at 8 substeps (stable for
    // the full model's 128 kHz top mode): sun–planet 1 left mesh force over 20 ms
    let d = with(
        GearboxConfig::embedded_default(),
        &[("solver.substeps", "8")],
    );
    let (r, _, _) = mesh_force(
        &with(d.clone(), &[("model.fidelity", "flexible_reduced")]),
        0.0,
        0.02,
    );
    let (f, _, _) = mesh_force(&with(d, &[("model.fidelity", "flexible_full")]), 0.0, 0.02);
    let mean = f.iter().sum::<f64>() / f.len() as f64;
    let rms_dyn = (f.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / f.len() as f64).sqrt();
    let rms_diff =
        (f.iter().zip(&r).map(|(a, b)| (a - b).powi(2)).sum::<f64>() / f.len() as f64).sqrt();
    eprintln!("mesh force: dynamic RMS {rms_dyn:.1} N, reduced − full RMS {rms_diff:.2} N");
    assert!(
        rms_dyn > 0.01 * mean,
        "no dynamics to compare: {rms_dyn} of {mean}"
    );
    assert!(
        rms_diff < 1e-3 * rms_dyn, // measured 1.0e-4
        "difference {rms_diff} N vs dynamic RMS {rms_dyn} N"
    );
}

#[test]
fn flexible_default_run_shows_the_mesh_frequency_and_finite_outputs() {
    // the mesh frequency Z_s f_s (48 × 150 Hz = 7200 Hz) dominates the mesh force spectrum
    let c = with(
        GearboxConfig::embedded_default(),
        &[("model.fidelity", "flexible_reduced")],
    );
    let (x, fs, sim) = mesh_force(&c, 0.05, 0.1);
    let f = CharacteristicFrequencies::new(
        sim.model().ratios(),
        48,
        5,
        9000.0 * std::f64::consts::PI / 30.0,
    );
    assert!((f.mesh_hz - 7200.0).abs() < 1e-6);
    let s = spectrum::amplitude_spectrum(&x, fs);
    let (peak, _) = s.peak_in(500.0, 25000.0).unwrap();
    assert!((peak - f.mesh_hz).abs() < s.resolution_hz, "{peak}");
    // mean force near the torque balance (the shafts do not change the statics of sharing)
    let mean = x.iter().sum::<f64>() / x.len() as f64;
    let ideal = sim.model().ideal_mesh_force_n(9840.0);
    assert!((mean / ideal - 1.0).abs() < 0.1, "{mean} vs {ideal}");
    let e = sim.energies();
    let all = e
        .kinetic_energy_j
        .iter()
        .chain(&e.vibration_kinetic_energy_j)
        .chain(&e.support_strain_energy_j)
        .chain(&e.mesh_strain_energy_j);
    assert!(all.clone().all(|v| v.is_finite() && *v >= 0.0));
    // the shafts' strain energies are reported with the supports
    assert!(e.support_names.iter().any(|n| n == "planet1_shaft"));
    assert!(e.support_names.iter().any(|n| n == "planet1_bearing_left"));
}

/// The rule error of `c` with `path` set to `value` (the value's type is right; the rule is
/// checked by `validated`).
fn rule_error(mut c: GearboxConfig, path: &str, value: &str) -> String {
    c.set_path(path, value).unwrap();
    c.validated().unwrap_err().to_string()
}

#[test]
fn fidelity_is_validated() {
    let c = GearboxConfig::embedded_default();
    let e = c
        .clone()
        .set_path("model.fidelity", "\"elastic\"")
        .unwrap_err();
    assert!(e.to_string().contains("model.fidelity"), "{e}");
    let p = with(
        GearboxConfig::embedded_default(),
        &[("gears.arrangement", "planetary")],
    );
    let e = rule_error(p, "model.fidelity", "flexible_reduced");
    assert!(e.contains("model.fidelity") && e.contains("star"), "{e}");
    let e = rule_error(
        c,
        "model.shafts.planet.segments.0.outer_diameter_m",
        "-0.06",
    );
    assert!(
        e.contains("model.shafts.planet.segments.0.outer_diameter_m"),
        "{e}"
    );
    assert!(GearboxConfig::is_structural("model.fidelity"));
}

fn gt(args: &[&str]) -> std::process::Output {
    common::gearbox_twin(args)
}

#[test]
fn modes_and_run_commands_work_with_the_reduced_flexible_model() {
    let o = gt(&[
        "modes",
        "--json",
        "--set",
        "model.fidelity=flexible_reduced",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let n = v["dof"].as_u64().unwrap() as usize;
    assert!(n > 42);
    assert_eq!(v["modes"].as_array().unwrap().len(), n);

    let dir = std::env::temp_dir().join(format!("gt_flex_run_{}", std::process::id()));
    let o = gt(&[
        "run",
        "--duration",
        "0.05",
        "--out",
        dir.to_str().unwrap(),
        "--set",
        "model.fidelity=flexible_reduced",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let s: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.join("summary.json")).unwrap()).unwrap();
    let fm = s["measured_mesh_frequency_hz"].as_f64().unwrap();
    assert!((fm - 7200.0).abs() < 50.0, "{fm}");
    let _ = std::fs::remove_dir_all(&dir);

    let o = gt(&["modes", "--json", "--set", "model.fidelity=wobbly"]);
    assert_eq!(o.status.code(), Some(2));
}

/// Energy conservation of the flexible model (a conservation law, as
/// `tests/planetary.rs::undamped_motion_conserves_energy_in_both_arrangements` for the rigid
/// one): the default shafts (Craig–Bampton reduced) with every damping off (bearings,
/// Rayleigh, meshes), no excitation and constant mesh stiffness. About the steady state the
/// equations are `M q̈ + G q̇ + K (q − q_s) = 0` with the dense symmetric `M` and `K` of the
/// shaft blocks and skew gyroscopic `G`, so `½ q̇ᵀ M q̇ + ½ (q − q_s)ᵀ K (q − q_s)` is constant.
/// Kicked off the steady state at 9000 rpm along the modes below 4 kHz (the shaft modes near
/// the integrator's stability limit would lose energy to RK4's damping of them, which is the
/// integrator's, not the model's, property) and integrated for 1 s with RK4, the energy's
/// drift is the integrator's: below 1e-3 of the kick's energy at twice the stable step count
/// and shrinking by at least 2⁴ · 0.7 when the step is halved again (RK4 loses energy as
/// `(hω)⁶` per step; measured: 6.3e-4 → 2.0e-5 at 4 → 8 steps per sample, and 1.0e-2 →
/// 3.3e-4 with the modes to 8 kHz kicked). A non-conservative term of the model would leave a drift that does not shrink
/// with the step.
/// Flexible shafts exist in the star arrangement only (the planetary one is refused,
/// `fidelity_is_validated`).
#[test]
fn undamped_flexible_motion_conserves_energy() {
    let mut c = with(
        GearboxConfig::embedded_default(),
        &[
            ("model.fidelity", "flexible_reduced"),
            ("solver.method", "rk4"),
        ],
    );
    common::make_ideal(&mut c);
    common::make_undamped(&mut c);
    for member in ["sun", "planet", "ring"] {
        common::set(
            &mut c,
            &format!("model.shafts.{member}.rayleigh"),
            "{alpha_per_s: 0.0, beta_s: 0.0}",
        );
        for b in 0..2 {
            common::set(
                &mut c,
                &format!("model.shafts.{member}.bearings.{b}.damping_ratio"),
                "0",
            );
        }
    }
    common::set(&mut c, "solver.substeps", "1");
    let model = Model::from_config(&c).unwrap();
    let stable = Simulation::new(model.clone()).steps_per_sample();
    let n = model.dof_count();
    let mut v0 = vec![0.0; n];
    for (j, mode) in modal::modes(&model)
        .iter()
        .filter(|m| m.frequency_hz < 4000.0)
        .enumerate()
    {
        let a = 1e-3 * ((j * 7919 % 13) as f64 / 6.0 - 1.0);
        for (v, p) in v0.iter_mut().zip(&mode.shape) {
            *v += a * p;
        }
    }
    let (load, w) = (
        c.operating.load_torque_n_m,
        9000.0 * std::f64::consts::PI / 30.0,
    );
    let mut drift = Vec::new();
    for steps in [2 * stable, 4 * stable] {
        let mut c = c.clone();
        common::set(&mut c, "solver.substeps", &steps.to_string());
        let model = Model::from_config(&c).unwrap();
        assert_eq!(Simulation::new(model.clone()).steps_per_sample(), steps);
        let (e0, spread) = common::undamped_energy_drift(&model, load, w, &v0);
        assert!(e0 > 1e-9, "no motion: {e0}");
        println!("flexible, {steps} RK4 steps per sample: energy drift {spread:.3e} of {e0:.3e} J");
        drift.push(spread / e0);
    }
    assert!(
        drift[0] < 1e-3,
        "drift {:.2e} at twice the stable step count",
        drift[0]
    );
    assert!(
        drift[1] < drift[0] / (16.0 * 0.7),
        "drift {:.2e} → {:.2e} when the step is halved",
        drift[0],
        drift[1]
    );
}
