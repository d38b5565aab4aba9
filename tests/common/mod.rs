//! Fixtures shared by the integration tests (`mod common;` in each test file that uses them)
//! and the benchmarks (`#[path = "../tests/common/mod.rs"] mod common;`).

#![allow(dead_code)] // each test crate uses its own subset

use std::ffi::OsStr;
use std::process::{Command, Output};

use gearbox_twin::sensors::{AccelerometerConfig, Direction, Shaft, TachSignal, TachometerConfig};
use gearbox_twin::{GearboxConfig, Model, SampleView, Simulation};

/// Sets the dotted `path` of `cfg` to the YAML `value` (types checked; the rules are checked
/// where the config is validated); panics with the path on error.
pub fn set(cfg: &mut GearboxConfig, path: &str, value: &str) {
    cfg.set_path(path, value)
        .unwrap_or_else(|e| panic!("{path}={value}: {e}"));
}

/// A radial accelerometer `name` at `angle_deg` on the housing, unit sensitivity, 1e5 m/s²
/// range, white noise of `noise` m/s²/√Hz, no bias, a 4th-order 20 kHz anti-aliasing filter.
pub fn accelerometer(name: &str, angle_deg: f64, noise: f64) -> AccelerometerConfig {
    AccelerometerConfig {
        name: name.into(),
        frame_id: None,
        angle_deg,
        axial_m: 0.0,
        direction: Direction::Radial,
        sensitivity: 1.0,
        range_m_s2: 1e5,
        noise_density_m_s2_rthz: noise,
        bias_m_s2: 0.0,
        cutoff_hz: 20_000.0,
        filter_order: 4,
    }
}

/// A once-per-revolution tachometer `name` on `shaft` giving `signal`.
pub fn tachometer(name: &str, shaft: Shaft, signal: TachSignal) -> TachometerConfig {
    TachometerConfig {
        name: name.into(),
        frame_id: None,
        shaft,
        signal,
        pulses_per_rev: 1,
    }
}

/// Runs the `gearbox_twin` binary of this build with `args` and returns its output.
pub fn gearbox_twin<I, S>(args: I) -> Output
where
    I: IntoIterator<Item = S>,
    S: AsRef<OsStr>,
{
    Command::new(env!("CARGO_BIN_EXE_gearbox_twin"))
        .args(args)
        .output()
        .expect("runs the gearbox_twin binary")
}

/// Makes `cfg` an ideal gear set: no transmission error, constant mesh stiffness, no
/// unbalance.
pub fn make_ideal(cfg: &mut GearboxConfig) {
    for m in ["sun_planet", "ring_planet"] {
        set(cfg, &format!("meshes.{m}.transmission_error"), "[]");
        set(cfg, &format!("meshes.{m}.stiffness_harmonics"), "[]");
    }
    set(cfg, "unbalance.sun.multiple_of_permissible", "0");
    set(cfg, "unbalance.ring.multiple_of_permissible", "0");
    for i in 0..cfg.gears.planet_angles_deg.len() {
        set(
            cfg,
            &format!("unbalance.planets.{i}.multiple_of_permissible"),
            "0",
        );
    }
}

/// Removes every damping of `cfg`'s rigid model: supports, input shaft, meshes.
pub fn make_undamped(cfg: &mut GearboxConfig) {
    for s in [
        "sun",
        "ring",
        "carrier",
        "planet_bearing_left",
        "planet_bearing_right",
    ] {
        set(cfg, &format!("supports.{s}.damping_ratio"), "0");
    }
    set(cfg, "supports.input_shaft_damping_ratio", "0");
    set(cfg, "meshes.sun_planet.damping_ratio", "0");
    set(cfg, "meshes.ring_planet.damping_ratio", "0");
}

/// The energy of the undamped motion about the steady state at load `load` and sun speed `w`
/// (`Model::operating_stiffness_matrix`, `Model::static_equilibrium`): `E = ½ q̇ᵀ M q̇ +
/// ½ (q − q_s)ᵀ K (q − q_s)`. Kicked off the steady state with the velocity `v0` and
/// integrated for 1 s (100 × 512 samples), returns the energy at the kick and its spread
/// `max − min` over the run; panics if a mesh lost contact (the energy is then not
/// quadratic).
pub fn undamped_energy_drift(model: &Model, load: f64, w: f64, v0: &[f64]) -> (f64, f64) {
    let n = model.dof_count();
    let k = model.operating_stiffness_matrix(load, w);
    let m = model.mass_matrix();
    let qs: Vec<f64> = model
        .static_equilibrium(load, w)
        .unwrap()
        .iter()
        .copied()
        .collect();
    let energy = |q: &[f64], v: &[f64]| {
        let dq = nalgebra::DVector::from_iterator(n, (0..n).map(|i| q[i] - qs[i]));
        let v = nalgebra::DVector::from_column_slice(&v[..n]);
        0.5 * v.dot(&(&m * &v)) + 0.5 * dq.dot(&(&k * &dq))
    };
    let mut sim = Simulation::new(model.clone());
    sim.set_state(&qs, v0);
    let e0 = energy(&qs, v0);
    let (mut lo, mut hi) = (e0, e0);
    let mut lost_contact = false;
    for _ in 0..100 {
        sim.advance(512, &mut |s: &SampleView<'_>| {
            lost_contact |= s.mesh_force_n.iter().any(|f| *f <= 0.0);
        })
        .unwrap();
        let e = energy(sim.view().displacement, sim.view().velocity);
        lo = lo.min(e);
        hi = hi.max(e);
    }
    assert!(
        !lost_contact,
        "a mesh lost contact (the energy is not quadratic)"
    );
    (e0, hi - lo)
}

/// The state reached from the static start after `seconds` of simulated time.
pub fn state_after(model: &Model, seconds: f64) -> Vec<f64> {
    let mut sim = Simulation::new(model.clone());
    let n = (seconds * sim.sample_rate_hz()) as usize;
    sim.advance(n, &mut |_: &SampleView<'_>| {}).unwrap();
    sim.view().displacement.to_vec()
}
