//! The Rust message structs serialize to exactly the bytes rclpy (ROS 2 Jazzy, Fast DDS) makes
//! of the same contents.
//!
//! The golden hex files in `tests/data/cdr/` are rclpy's output for the sample messages defined
//! in `tests/interop/cdr_golden.py` (padding bytes zeroed, see there). They are regenerated and
//! compared by the interop suite (`tests/interop/test_node_cdr_golden.py`), so they cannot go
//! stale against the `.msg` files; this test needs no ROS software.

use gearbox_twin::messages::builtin_interfaces::Time;
use gearbox_twin::messages::gearbox_twin_msgs::{
    BearingForceBatch, ConditionFeatures, Energies, Fault, FaultState, LoadSharing, MeshForceBatch,
    VibrationBatch,
};
use gearbox_twin::messages::std_msgs::Header;
use gearbox_twin::messages::{from_cdr_le, to_cdr_le};

fn golden(name: &str) -> Vec<u8> {
    let path = format!("{}/tests/data/cdr/{name}.hex", env!("CARGO_MANIFEST_DIR"));
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{path}: {e}"));
    let hex = text.trim();
    assert!(
        hex.len().is_multiple_of(2),
        "{path}: odd number of hex digits"
    );
    (0..hex.len())
        .step_by(2)
        .map(|i| u8::from_str_radix(&hex[i..i + 2], 16).expect("hex digit"))
        .collect()
}

fn header() -> Header {
    Header {
        stamp: Time {
            sec: 12,
            nanosec: 345,
        },
        frame_id: "gearbox".into(),
    }
}

fn s(v: &[&str]) -> Vec<String> {
    v.iter().map(|x| x.to_string()).collect()
}

fn check<T>(name: &str, msg: &T)
where
    T: serde::Serialize + for<'de> serde::Deserialize<'de> + PartialEq + std::fmt::Debug,
{
    let ours = to_cdr_le(msg).unwrap();
    let theirs = golden(name);
    if ours != theirs {
        let first = ours
            .iter()
            .zip(&theirs)
            .position(|(a, b)| a != b)
            .unwrap_or(ours.len().min(theirs.len()));
        panic!(
            "{name}: CDR differs from rclpy's at byte {first} (ours {} bytes, rclpy {} bytes)\n ours: {}\nrclpy: {}",
            ours.len(),
            theirs.len(),
            hex(&ours),
            hex(&theirs)
        );
    }
    let back: T = from_cdr_le(&theirs).unwrap();
    assert_eq!(
        &back, msg,
        "{name}: decoding rclpy's bytes gives the sample back"
    );
}

fn hex(b: &[u8]) -> String {
    b.iter().map(|x| format!("{x:02x}")).collect()
}

#[test]
fn vibration_batch_serializes_like_rclpy() {
    check(
        "VibrationBatch",
        &VibrationBatch {
            header: header(),
            sample_rate_hz: 51200.0,
            first_sample_index: 7,
            samples_per_channel: 3,
            channel_names: s(&["housing_acc_radial_0deg", "housing_acc_radial_90deg"]),
            frame_ids: s(&["housing_0deg", "housing_90deg"]),
            units: s(&["m/s^2", "m/s^2"]),
            data: vec![-0.5, -0.25, 0.0, 0.25, 0.5, 0.75],
        },
    );
}

#[test]
fn mesh_force_batch_serializes_like_rclpy() {
    check(
        "MeshForceBatch",
        &MeshForceBatch {
            header: header(),
            sample_rate_hz: 51200.0,
            first_sample_index: 7,
            samples_per_mesh: 2,
            mesh_names: s(&["sun_planet1_left", "ring_planet1_right"]),
            force_n: vec![1500.5, -2.25, 0.0, 31250.0],
            deflection_m: vec![0.0009765625, -0.0001220703125, 0.0, 0.000030517578125],
            contact_state: vec![1, 2, 0, 1],
        },
    );
}

#[test]
fn bearing_force_batch_serializes_like_rclpy() {
    check(
        "BearingForceBatch",
        &BearingForceBatch {
            header: header(),
            sample_rate_hz: 5120.0,
            first_sample_index: 7,
            samples_per_row: 2,
            row_names: s(&["planet1_bearing_left_radial_n", "input_shaft_rz_n_m"]),
            units: s(&["N", "N m"]),
            load: vec![1500.5, -2.25, 0.0, 31250.0],
        },
    );
}

#[test]
fn load_sharing_serializes_like_rclpy() {
    check(
        "LoadSharing",
        &LoadSharing {
            header: header(),
            window_s: 0.5,
            planet_names: s(&["planet1", "planet2"]),
            sun_left: vec![1.0625, 0.9375],
            sun_right: vec![1.125, 0.875],
            ring_left: vec![1.03125, 0.96875],
            ring_right: vec![1.25, 0.75],
            sun_left_mean: vec![1.0, 1.0],
            sun_right_mean: vec![1.0078125, 0.9921875],
            ring_left_mean: vec![0.5, 1.5],
            ring_right_mean: vec![1.015625, 0.984375],
            b_s: 1.0625,
            b_s_prime: 1.125,
            b_r: 1.03125,
            b_r_prime: 1.25,
        },
    );
}

#[test]
fn energies_serializes_like_rclpy() {
    check(
        "Energies",
        &Energies {
            header: header(),
            body_names: s(&["sun", "planet1"]),
            kinetic_energy_j: vec![0.5, 0.125],
            support_names: s(&["sun_bearing"]),
            support_strain_energy_j: vec![0.03125],
            mesh_names: s(&["sun_planet1_left"]),
            mesh_strain_energy_j: vec![2.5],
        },
    );
}

fn crack() -> Fault {
    Fault {
        name: "tooth_crack@sun#3".into(),
        kind: "tooth_crack".into(),
        member: "sun".into(),
        tooth: 3,
        severity: 0.5,
        current_severity: 0.25,
        onset_s: 0.125,
        ramp_s: 1.5,
        active: true,
    }
}

#[test]
fn fault_serializes_like_rclpy() {
    check("Fault", &crack());
}

#[test]
fn fault_state_serializes_like_rclpy() {
    check(
        "FaultState",
        &FaultState {
            header: header(),
            sim_time_s: 2.75,
            faults: vec![
                crack(),
                Fault {
                    name: "wear@ring".into(),
                    kind: "wear".into(),
                    member: "ring".into(),
                    tooth: -1,
                    severity: 0.0000152587890625,
                    current_severity: 0.0,
                    onset_s: 4.0,
                    ramp_s: 0.0,
                    active: false,
                },
            ],
        },
    );
}

#[test]
fn condition_features_serializes_like_rclpy() {
    check(
        "ConditionFeatures",
        &ConditionFeatures {
            header: header(),
            window_s: 1.0,
            mesh_frequency_hz: 7200.0,
            channel_names: s(&["acc_planet1", "acc_top"]),
            rms: vec![3.5, 2.25],
            peak: vec![12.5, 8.0],
            crest_factor: vec![3.5714111328125, 3.5555419921875],
            kurtosis: vec![3.0625, 2.875],
            mesh_harmonics: 2,
            mesh_harmonic_amplitudes: vec![1.5, 0.25, 1.125, 0.125],
            sideband_energy_sun: vec![0.0625, 0.03125],
            sideband_energy_planet: vec![0.015625, 0.0078125],
            sideband_energy_ring: vec![0.00390625, 0.001953125],
            members: s(&["sun", "ring"]),
            revolutions: vec![150, 59, 150, 59],
            fm0: vec![3.25, 2.5, 3.125, 2.375],
            fm4: vec![2.75, 4.5, 2.8125, 4.25],
            residual_kurtosis: vec![2.75, 4.5, 2.8125, 4.25],
        },
    );
}
