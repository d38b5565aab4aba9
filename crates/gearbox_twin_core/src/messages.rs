//! ROS 2 message types as plain serde structs, with no ROS middleware dependency.
//!
//! Every struct lists its fields in the order of the `.msg` definition, so that serde's
//! field order is the CDR wire order. They are shared by the ROS 2 node (which publishes them
//! through ros2-client / RustDDS) and by the offline front end (which writes them into MCAP
//! bags with [`to_cdr_le`]). The `gearbox_twin_msgs` types mirror `msg/msg/*.msg`; a test in
//! `tests/cdr_golden.rs` proves their CDR bytes equal what rclpy produces from the package built
//! from `msg/`.
//!
//! Fixed-size ROS types map as: `float64` → `f64`, `uint64` → `u64`, `uint32` → `u32`,
//! `uint8`/`byte` → `u8`, `bool` → `bool`, `string` → `String`, `T[]` → `Vec<T>`.

use serde::{Deserialize, Serialize};

/// Serialise a message as the DDS payload ROS 2 sends on the wire: the 4-byte encapsulation
/// header `00 01 00 00` (CDR, little-endian) followed by the CDR body (OMG CDR, alignment
/// relative to the start of the body). This is what RustDDS's `CDRSerializerAdapter` writes and
/// what rclpy's `serialize_message` returns, and what an MCAP `cdr` channel holds.
pub fn to_cdr_le<T: Serialize>(msg: &T) -> Result<Vec<u8>, cdr_encoding::Error> {
    let mut out = Vec::new();
    to_cdr_le_into(msg, &mut out)?;
    Ok(out)
}

/// [`to_cdr_le`] into a reused buffer (cleared first), for writers that serialise many
/// messages without allocating each time.
pub fn to_cdr_le_into<T: Serialize>(msg: &T, out: &mut Vec<u8>) -> Result<(), cdr_encoding::Error> {
    out.clear();
    out.extend_from_slice(&[0x00, 0x01, 0x00, 0x00]);
    // The serializer counts its own bytes, so alignment is relative to the body start.
    cdr_encoding::to_writer::<T, byteorder::LittleEndian, _>(&mut *out, msg)
}

/// Decode a payload written by [`to_cdr_le`] (or by any little-endian CDR writer).
pub fn from_cdr_le<T: for<'de> Deserialize<'de>>(bytes: &[u8]) -> Result<T, cdr_encoding::Error> {
    if bytes.len() < 4 || bytes[0] != 0x00 || bytes[1] != 0x01 {
        return Err(cdr_encoding::Error::Message(
            "not a CDR little-endian payload (encapsulation header 00 01 expected)".into(),
        ));
    }
    let (value, _consumed) = cdr_encoding::from_bytes::<T, byteorder::LittleEndian>(&bytes[4..])?;
    Ok(value)
}

/// `builtin_interfaces` package.
pub mod builtin_interfaces {
    use super::*;

    /// `builtin_interfaces/msg/Time`: seconds and nanoseconds (of the clock in use).
    #[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
    pub struct Time {
        /// Whole seconds [s].
        pub sec: i32,
        /// Nanoseconds within the second, 0..1e9 [ns].
        pub nanosec: u32,
    }

    impl Time {
        /// From seconds as `f64`; negative and non-finite values give zero, values beyond
        /// `i32::MAX` s saturate.
        pub fn from_secs_f64(t: f64) -> Time {
            if !t.is_finite() || t <= 0.0 {
                return Time::default();
            }
            Time::from_nanos((t * 1e9).round().min(i64::MAX as f64) as i64)
        }

        /// From nanoseconds; negative gives zero, beyond `i32::MAX` s saturates.
        pub fn from_nanos(ns: i64) -> Time {
            if ns <= 0 {
                return Time::default();
            }
            let sec = ns / 1_000_000_000;
            if sec > i32::MAX as i64 {
                return Time {
                    sec: i32::MAX,
                    nanosec: 999_999_999,
                };
            }
            Time {
                sec: sec as i32,
                nanosec: (ns % 1_000_000_000) as u32,
            }
        }

        /// Total nanoseconds.
        pub fn to_nanos(self) -> i64 {
            self.sec as i64 * 1_000_000_000 + self.nanosec as i64
        }

        /// Seconds as `f64`.
        pub fn as_secs_f64(self) -> f64 {
            self.sec as f64 + self.nanosec as f64 * 1e-9
        }
    }
}

/// `std_msgs` package.
pub mod std_msgs {
    pub use super::builtin_interfaces::Time;
    use super::*;

    /// `std_msgs/msg/Header`.
    #[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
    pub struct Header {
        /// Time of the data (for batches: of the first sample).
        pub stamp: Time,
        /// Coordinate frame the data refers to.
        pub frame_id: String,
    }

    /// `std_msgs/msg/Float64`.
    #[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
    pub struct Float64 {
        /// The value (unit given by the topic: `input_speed` [rad/s], `load_torque` [N·m]).
        pub data: f64,
    }
}

/// `sensor_msgs` package.
pub mod sensor_msgs {
    use super::std_msgs::Header;
    use super::*;

    /// `sensor_msgs/msg/JointState`: position [rad], velocity [rad/s], effort [N·m].
    #[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
    pub struct JointState {
        /// Stamp of the state (simulation time).
        pub header: Header,
        /// Joint names (sun, planets, ring, carrier).
        pub name: Vec<String>,
        /// Shaft angles [rad].
        pub position: Vec<f64>,
        /// Shaft speeds [rad/s].
        pub velocity: Vec<f64>,
        /// Torques [N·m] (empty when not published).
        pub effort: Vec<f64>,
    }
}

/// `diagnostic_msgs` package.
pub mod diagnostic_msgs {
    use super::std_msgs::Header;
    use super::*;

    /// `diagnostic_msgs/msg/KeyValue`.
    #[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
    pub struct KeyValue {
        /// Name of the value.
        pub key: String,
        /// The value as text.
        pub value: String,
    }

    /// `diagnostic_msgs/msg/DiagnosticStatus`.
    #[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
    pub struct DiagnosticStatus {
        /// One of [`DiagnosticStatus::OK`], `WARN`, `ERROR`, `STALE` (ROS type `byte`).
        pub level: u8,
        /// Name of the component (`gearbox_twin: timing`, ...).
        pub name: String,
        /// One-line summary.
        pub message: String,
        /// Fully qualified node name.
        pub hardware_id: String,
        /// Named values (real-time factor, lag, counters, ...).
        pub values: Vec<KeyValue>,
    }

    impl DiagnosticStatus {
        /// Level: everything is fine.
        pub const OK: u8 = 0;
        /// Level: degraded (e.g. behind real time).
        pub const WARN: u8 = 1;
        /// Level: failing.
        pub const ERROR: u8 = 2;
        /// Level: no recent update.
        pub const STALE: u8 = 3;
    }

    /// `diagnostic_msgs/msg/DiagnosticArray`.
    #[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
    pub struct DiagnosticArray {
        /// Stamp of the report.
        pub header: Header,
        /// One status per component.
        pub status: Vec<DiagnosticStatus>,
    }
}

/// `rosgraph_msgs` package.
pub mod rosgraph_msgs {
    use super::builtin_interfaces::Time;
    use super::*;

    /// `rosgraph_msgs/msg/Clock`.
    #[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
    pub struct Clock {
        /// The current simulated time.
        pub clock: Time,
    }
}

/// `gearbox_twin_msgs` package: the custom messages of `msg/msg/*.msg`.
pub mod gearbox_twin_msgs {
    use super::std_msgs::Header;
    use super::*;

    /// `gearbox_twin_msgs/msg/VibrationBatch` (see `msg/msg/VibrationBatch.msg`).
    #[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
    pub struct VibrationBatch {
        /// Stamp of the first sample of the batch (simulation time).
        pub header: Header,
        /// Sampling rate [Hz].
        pub sample_rate_hz: f64,
        /// Running index of the first sample since start or reset.
        pub first_sample_index: u64,
        /// Samples per channel in this batch.
        pub samples_per_channel: u32,
        /// One name per channel, e.g. "housing_acc_radial_0deg".
        pub channel_names: Vec<String>,
        /// One TF frame id per channel (where the sensor is mounted).
        pub frame_ids: Vec<String>,
        /// Physical unit of each channel, e.g. "m/s^2".
        pub units: Vec<String>,
        /// Sample-major: `data[k * channel_count + c]` [unit of the channel].
        pub data: Vec<f64>,
    }

    /// `gearbox_twin_msgs/msg/MeshForceBatch` (see `msg/msg/MeshForceBatch.msg`).
    #[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
    pub struct MeshForceBatch {
        /// Stamp of the first sample of the batch (simulation time).
        pub header: Header,
        /// Rate of the samples in this batch [Hz].
        pub sample_rate_hz: f64,
        /// Running index of the first sample (at `sample_rate_hz`) since start or reset.
        pub first_sample_index: u64,
        /// Samples per mesh in this batch.
        pub samples_per_mesh: u32,
        /// Mesh names, e.g. "sun_planet1_left", "ring_planet1_right".
        pub mesh_names: Vec<String>,
        /// Normal mesh force along the line of action [N], sample-major.
        pub force_n: Vec<f64>,
        /// Mesh deflection including transmission error [m], sample-major.
        pub deflection_m: Vec<f64>,
        /// Contact state ([`MeshForceBatch::CONTACT_SEPARATED`], ...), sample-major.
        pub contact_state: Vec<u8>,
    }

    impl MeshForceBatch {
        /// |deflection| within the backlash: no tooth contact.
        pub const CONTACT_SEPARATED: u8 = 0;
        /// Contact on the working (drive) flank.
        pub const CONTACT_DRIVE: u8 = 1;
        /// Contact on the back (coast) flank beyond the backlash.
        pub const CONTACT_BACK: u8 = 2;
    }

    /// `gearbox_twin_msgs/msg/BearingForceBatch` (see `msg/msg/BearingForceBatch.msg`).
    #[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
    pub struct BearingForceBatch {
        /// Stamp of the first sample of the batch (simulation time).
        pub header: Header,
        /// Rate of the samples in this batch [Hz] (the mesh-force rate).
        pub sample_rate_hz: f64,
        /// Running index of the first sample (at `sample_rate_hz`) since start or reset.
        pub first_sample_index: u64,
        /// Samples per row in this batch.
        pub samples_per_row: u32,
        /// Row names (`Model::support_force_names`), e.g. "planet1_bearing_left_radial_n".
        pub row_names: Vec<String>,
        /// Unit of each row: "N" or "N m".
        pub units: Vec<String>,
        /// Load the body puts on its support along each row [N or N m], sample-major:
        /// `load[k * row_count + r]`.
        pub load: Vec<f64>,
    }

    /// `gearbox_twin_msgs/msg/LoadSharing` (see `msg/msg/LoadSharing.msg`).
    #[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
    pub struct LoadSharing {
        /// Start of the window.
        pub header: Header,
        /// Window length [s].
        pub window_s: f64,
        /// Planet names, e.g. "planet1".
        pub planet_names: Vec<String>,
        /// Per-planet maximum coefficient over the window: sun-planet left/right, ring-planet left/right.
        pub sun_left: Vec<f64>,
        /// Per-planet maximum load-sharing coefficient over the window, sun–planet right half.
        pub sun_right: Vec<f64>,
        /// Per-planet maximum load-sharing coefficient over the window, ring–planet left half.
        pub ring_left: Vec<f64>,
        /// Per-planet maximum load-sharing coefficient over the window, ring–planet right half.
        pub ring_right: Vec<f64>,
        /// Per-planet mean coefficient over the window (same order).
        pub sun_left_mean: Vec<f64>,
        /// Per-planet mean load-sharing coefficient over the window, sun–planet right half.
        pub sun_right_mean: Vec<f64>,
        /// Per-planet mean load-sharing coefficient over the window, ring–planet left half.
        pub ring_left_mean: Vec<f64>,
        /// Per-planet mean load-sharing coefficient over the window, ring–planet right half.
        pub ring_right_mean: Vec<f64>,
        /// System load-sharing coefficient B_s (paper Eq. 28): maximum over planets, sun–planet left half.
        pub b_s: f64,
        /// System coefficient B_s': sun–planet right half.
        pub b_s_prime: f64,
        /// System coefficient B_r: ring–planet left half.
        pub b_r: f64,
        /// System coefficient B_r': ring–planet right half.
        pub b_r_prime: f64,
    }

    /// `gearbox_twin_msgs/msg/Energies` (see `msg/msg/Energies.msg`).
    #[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
    pub struct Energies {
        /// Mechanical energies at one instant (Eqs. 26-27 of Zhang et al. 2025), in joules.
        pub header: Header,
        /// Kinetic energy of the vibratory motion of each body [J] (1/2 v^T M v about the nominal motion).
        pub body_names: Vec<String>,
        /// Kinetic energy per body [J].
        pub kinetic_energy_j: Vec<f64>,
        /// Strain energy stored in each support (bearing) [J] (1/2 x^T K x).
        pub support_names: Vec<String>,
        /// Strain energy per support [J].
        pub support_strain_energy_j: Vec<f64>,
        /// Strain energy stored in each gear mesh [J] (1/2 k(t) g(delta)^2).
        pub mesh_names: Vec<String>,
        /// Strain energy per mesh [J].
        pub mesh_strain_energy_j: Vec<f64>,
    }

    /// `gearbox_twin_msgs/msg/Fault` (see `msg/msg/Fault.msg`): one fault's ground truth.
    #[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
    pub struct Fault {
        /// Label (`tooth_crack@sun#3`).
        pub name: String,
        /// Kind (`tooth_crack`, …).
        pub kind: String,
        /// Member (`sun`, `ring`, `planet1`…).
        pub member: String,
        /// Tooth (0-based) of a local fault; −1 otherwise.
        pub tooth: i32,
        /// Configured severity, unit per kind.
        pub severity: f64,
        /// Severity in force at the stamp, same unit.
        pub current_severity: f64,
        /// Onset, simulated time [s].
        pub onset_s: f64,
        /// Ramp duration [s].
        pub ramp_s: f64,
        /// Whether the fault has started.
        pub active: bool,
    }

    /// `gearbox_twin_msgs/msg/FaultState` (see `msg/msg/FaultState.msg`).
    #[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
    pub struct FaultState {
        /// Stamp of the change.
        pub header: Header,
        /// Simulated time since start or reset [s].
        pub sim_time_s: f64,
        /// Every configured fault.
        pub faults: Vec<Fault>,
    }

    /// `gearbox_twin_msgs/msg/ConditionFeatures` (see `msg/msg/ConditionFeatures.msg`).
    #[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
    pub struct ConditionFeatures {
        /// Stamp of the first sample of the window.
        pub header: Header,
        /// Window length [s].
        pub window_s: f64,
        /// Mesh frequency [Hz].
        pub mesh_frequency_hz: f64,
        /// Acceleration channels.
        pub channel_names: Vec<String>,
        /// RMS per channel [m/s²].
        pub rms: Vec<f64>,
        /// Peak per channel [m/s²].
        pub peak: Vec<f64>,
        /// Crest factor per channel.
        pub crest_factor: Vec<f64>,
        /// Kurtosis per channel.
        pub kurtosis: Vec<f64>,
        /// Mesh harmonics per channel (H).
        pub mesh_harmonics: u32,
        /// Channel-major `[c H + h − 1]` [m/s²].
        pub mesh_harmonic_amplitudes: Vec<f64>,
        /// Sun sideband energy per channel [(m/s²)²].
        pub sideband_energy_sun: Vec<f64>,
        /// Planet sideband energy per channel [(m/s²)²].
        pub sideband_energy_planet: Vec<f64>,
        /// Ring sideband energy per channel [(m/s²)²].
        pub sideband_energy_ring: Vec<f64>,
        /// TSA members (M).
        pub members: Vec<String>,
        /// Revolutions averaged, channel-major `[c M + m]`.
        pub revolutions: Vec<u32>,
        /// FM0, channel-major.
        pub fm0: Vec<f64>,
        /// FM4, channel-major.
        pub fm4: Vec<f64>,
        /// Residual kurtosis, channel-major.
        pub residual_kurtosis: Vec<f64>,
    }

    /// `.msg` definition texts, e.g. for MCAP schemas (encoding `ros2msg`): VibrationBatch.
    pub const VIBRATION_BATCH_MSG: &str = include_str!("../../../msg/msg/VibrationBatch.msg");
    /// The `MeshForceBatch.msg` definition text.
    pub const MESH_FORCE_BATCH_MSG: &str = include_str!("../../../msg/msg/MeshForceBatch.msg");
    /// The `BearingForceBatch.msg` definition text.
    pub const BEARING_FORCE_BATCH_MSG: &str =
        include_str!("../../../msg/msg/BearingForceBatch.msg");
    /// The `LoadSharing.msg` definition text.
    pub const LOAD_SHARING_MSG: &str = include_str!("../../../msg/msg/LoadSharing.msg");
    /// The `Energies.msg` definition text.
    pub const ENERGIES_MSG: &str = include_str!("../../../msg/msg/Energies.msg");
    /// The `Fault.msg` definition text.
    pub const FAULT_MSG: &str = include_str!("../../../msg/msg/Fault.msg");
    /// The `FaultState.msg` definition text.
    pub const FAULT_STATE_MSG: &str = include_str!("../../../msg/msg/FaultState.msg");
    /// The `ConditionFeatures.msg` definition text.
    pub const CONDITION_FEATURES_MSG: &str = include_str!("../../../msg/msg/ConditionFeatures.msg");
}

/// `std_msgs/msg/Header` definition text (for MCAP `ros2msg` schemas, appended after a line
/// of 80 `=` and `MSG: std_msgs/Header`).
pub const HEADER_MSG: &str = "\
# Standard metadata for higher-level stamped data types.
builtin_interfaces/Time stamp
string frame_id
";

/// `builtin_interfaces/msg/Time` definition text.
pub const TIME_MSG: &str = "\
int32 sec
uint32 nanosec
";

#[cfg(test)]
mod tests {
    use super::builtin_interfaces::Time;
    use super::gearbox_twin_msgs::*;
    use super::*;

    #[test]
    fn time_conversions_round_trip_and_saturate() {
        let t = Time::from_secs_f64(12.25);
        assert_eq!(
            t,
            Time {
                sec: 12,
                nanosec: 250_000_000
            }
        );
        assert_eq!(Time::from_nanos(t.to_nanos()), t);
        assert_eq!(Time::from_secs_f64(f64::NAN), Time::default());
        assert_eq!(Time::from_secs_f64(-1.0), Time::default());
        assert_eq!(Time::from_secs_f64(1e12).sec, i32::MAX);
    }

    #[test]
    fn cdr_round_trip_of_a_vibration_batch() {
        let m = VibrationBatch {
            header: std_msgs::Header {
                stamp: Time { sec: 1, nanosec: 2 },
                frame_id: "f".into(),
            },
            sample_rate_hz: 51200.0,
            first_sample_index: 7,
            samples_per_channel: 2,
            channel_names: vec!["a".into()],
            frame_ids: vec!["fa".into()],
            units: vec!["m/s^2".into()],
            data: vec![0.5, -0.5],
        };
        let bytes = to_cdr_le(&m).unwrap();
        assert_eq!(&bytes[..4], &[0, 1, 0, 0]);
        let back: VibrationBatch = from_cdr_le(&bytes).unwrap();
        assert_eq!(back, m);
    }

    #[test]
    fn msg_texts_name_every_struct_field_in_order() {
        // A cheap guard that the struct and the .msg stay in step: the field names of the
        // .msg appear in the serde order of the struct.
        fn fields(text: &str) -> Vec<String> {
            text.lines()
                .map(|l| l.split('#').next().unwrap().trim())
                .filter(|l| !l.is_empty() && !l.contains('='))
                .map(|l| l.split_whitespace().nth(1).unwrap().to_string())
                .collect()
        }
        assert_eq!(
            fields(VIBRATION_BATCH_MSG),
            [
                "header",
                "sample_rate_hz",
                "first_sample_index",
                "samples_per_channel",
                "channel_names",
                "frame_ids",
                "units",
                "data"
            ]
        );
        assert_eq!(
            fields(MESH_FORCE_BATCH_MSG),
            [
                "header",
                "sample_rate_hz",
                "first_sample_index",
                "samples_per_mesh",
                "mesh_names",
                "force_n",
                "deflection_m",
                "contact_state"
            ]
        );
        assert_eq!(
            fields(LOAD_SHARING_MSG),
            [
                "header",
                "window_s",
                "planet_names",
                "sun_left",
                "sun_right",
                "ring_left",
                "ring_right",
                "sun_left_mean",
                "sun_right_mean",
                "ring_left_mean",
                "ring_right_mean",
                "b_s",
                "b_s_prime",
                "b_r",
                "b_r_prime"
            ]
        );
        assert_eq!(
            fields(FAULT_MSG),
            [
                "name",
                "kind",
                "member",
                "tooth",
                "severity",
                "current_severity",
                "onset_s",
                "ramp_s",
                "active"
            ]
        );
        assert_eq!(fields(FAULT_STATE_MSG), ["header", "sim_time_s", "faults"]);
        assert_eq!(
            fields(CONDITION_FEATURES_MSG),
            [
                "header",
                "window_s",
                "mesh_frequency_hz",
                "channel_names",
                "rms",
                "peak",
                "crest_factor",
                "kurtosis",
                "mesh_harmonics",
                "mesh_harmonic_amplitudes",
                "sideband_energy_sun",
                "sideband_energy_planet",
                "sideband_energy_ring",
                "members",
                "revolutions",
                "fm0",
                "fm4",
                "residual_kurtosis"
            ]
        );
        assert_eq!(
            fields(ENERGIES_MSG),
            [
                "header",
                "body_names",
                "kinetic_energy_j",
                "support_names",
                "support_strain_energy_j",
                "mesh_names",
                "mesh_strain_energy_j"
            ]
        );
    }
}
