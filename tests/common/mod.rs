//! Fixtures shared by the integration tests (`mod common;` in each test file that uses them)
//! and the benchmarks (`#[path = "../tests/common/mod.rs"] mod common;`).

#![allow(dead_code)] // each test crate uses its own subset

use std::ffi::OsStr;
use std::process::{Command, Output};

use gearbox_twin::GearboxConfig;
use gearbox_twin::sensors::{AccelerometerConfig, Direction, Shaft, TachSignal, TachometerConfig};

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
