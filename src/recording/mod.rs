//! Recordings: the node's message batching (pure, in the core crate, re-exported here) and
//! rosbag2/MCAP bags (files; front-end code like `studies::cli`).
//!
//! - [`batch`], [`ground_truth`]: engine samples → the node's messages ([`batch::Batcher`]),
//!   from [`gearbox_twin_core::recording`].
//! - [`bag`]: a generic rosbag2 (MCAP storage) writer and reader.
//! - [`recover`]: a bag whose writer was killed, rebuilt from its complete records.
//! - [`NodeRecorder`]: the node's topics in a bag, for `gearbox_twin run`.
//!
//! Adding a topic to offline bags is one call: implement [`bag::RosMessage`] for its struct
//! (type name and `include_str!` of its `.msg`), then `writer.add_typed_topic::<T>("/name")`
//! and `writer.write(id, log_time_ns, &msg)`.

pub use gearbox_twin_core::recording::*;

pub mod bag;
pub mod recover;

use std::path::Path;

use bag::{BagError, BagInfo, BagOptions, BagWriter, QosProfile, TopicId};
use batch::BatchMessage;

use crate::messages::builtin_interfaces::Time;
use crate::messages::gearbox_twin_msgs::{
    BearingForceBatch, ConditionFeatures, Energies, FaultState, LoadSharing, MeshForceBatch,
    VibrationBatch,
};
use crate::messages::sensor_msgs::JointState;

/// The node's topic names (in the root namespace, as `gearbox_twin_node` without
/// `__ns` publishes them).
pub const TOPIC_VIBRATION: &str = "/vibration";
/// See [`TOPIC_VIBRATION`].
pub const TOPIC_MESH_FORCES: &str = "/mesh_forces";
/// See [`TOPIC_VIBRATION`].
pub const TOPIC_BEARING_FORCES: &str = "/bearing_forces";
/// See [`TOPIC_VIBRATION`].
pub const TOPIC_LOAD_SHARING: &str = "/load_sharing";
/// See [`TOPIC_VIBRATION`].
pub const TOPIC_ENERGIES: &str = "/energies";
/// See [`TOPIC_VIBRATION`].
pub const TOPIC_JOINT_STATES: &str = "/joint_states";
/// See [`TOPIC_VIBRATION`].
pub const TOPIC_FEATURES: &str = "/features";
/// See [`TOPIC_VIBRATION`] (the node publishes it latched: reliable, transient local, depth 1).
pub const TOPIC_FAULT_STATE: &str = "/fault_state";

/// A bag with the node's topics; [`NodeRecorder::write`] takes the [`batch::Batcher`]'s
/// messages.
///
/// Log time of a message = the simulated instant its data were complete, i.e. when the node
/// (time_mode fast) would publish it: the last sample of a batch, the end of a load-sharing
/// window, the stamp of an energy or joint-state sample.
pub struct NodeRecorder {
    /// The bag (add further topics to it directly).
    pub writer: BagWriter,
    vibration: TopicId,
    mesh_forces: TopicId,
    bearing_forces: TopicId,
    load_sharing: TopicId,
    energies: TopicId,
    joint_states: TopicId,
    features: TopicId,
    fault_state: TopicId,
    /// `features` windows whose indicators were not finite (withheld, as the node does).
    pub withheld_features: u64,
}

fn ns(t: Time) -> u64 {
    t.to_nanos().max(0) as u64
}

fn after(t: Time, seconds: f64) -> u64 {
    ns(t) + (seconds.max(0.0) * 1e9).round() as u64
}

impl NodeRecorder {
    /// Create the bag directory `dir` with the node's topics.
    pub fn create(dir: &Path, opts: BagOptions) -> Result<NodeRecorder, BagError> {
        let mut writer = BagWriter::create(dir, opts)?;
        let vibration = writer.add_typed_topic::<VibrationBatch>(TOPIC_VIBRATION)?;
        let mesh_forces = writer.add_typed_topic::<MeshForceBatch>(TOPIC_MESH_FORCES)?;
        let bearing_forces = writer.add_typed_topic::<BearingForceBatch>(TOPIC_BEARING_FORCES)?;
        let load_sharing = writer.add_typed_topic::<LoadSharing>(TOPIC_LOAD_SHARING)?;
        let energies = writer.add_typed_topic::<Energies>(TOPIC_ENERGIES)?;
        let joint_states = writer.add_typed_topic::<JointState>(TOPIC_JOINT_STATES)?;
        let features = writer.add_typed_topic::<ConditionFeatures>(TOPIC_FEATURES)?;
        let mut latched = QosProfile::reliable(1);
        latched.durability = "transient_local".into();
        let fault_state = writer.add_topic(
            TOPIC_FAULT_STATE,
            &<FaultState as bag::RosMessage>::message_type(),
            &[latched],
        )?;
        Ok(NodeRecorder {
            writer,
            vibration,
            mesh_forces,
            bearing_forces,
            load_sharing,
            energies,
            joint_states,
            features,
            fault_state,
            withheld_features: 0,
        })
    }

    /// Write one message of the batcher.
    pub fn write(&mut self, m: &BatchMessage) -> Result<(), BagError> {
        match m {
            BatchMessage::Vibration(v) => {
                let last = v.samples_per_channel.saturating_sub(1) as f64 / v.sample_rate_hz;
                self.writer
                    .write(self.vibration, after(v.header.stamp, last), v)
            }
            BatchMessage::MeshForces(f) => {
                let last = f.samples_per_mesh.saturating_sub(1) as f64 / f.sample_rate_hz;
                self.writer
                    .write(self.mesh_forces, after(f.header.stamp, last), f)
            }
            BatchMessage::BearingForces(b) => {
                let last = b.samples_per_row.saturating_sub(1) as f64 / b.sample_rate_hz;
                self.writer
                    .write(self.bearing_forces, after(b.header.stamp, last), b)
            }
            BatchMessage::LoadSharing(l) => {
                self.writer
                    .write(self.load_sharing, after(l.header.stamp, l.window_s), l)
            }
            BatchMessage::Energies(e) => self.writer.write(self.energies, ns(e.header.stamp), e),
            BatchMessage::JointState(j) => {
                self.writer.write(self.joint_states, ns(j.header.stamp), j)
            }
            BatchMessage::Features(w) => match w.message() {
                Some(m) => {
                    let end = after(m.header.stamp, m.window_s);
                    self.writer.write(self.features, end, &m)
                }
                None => {
                    self.withheld_features += 1;
                    Ok(())
                }
            },
        }
    }

    /// Write a `fault_state` message (logged at its stamp), e.g. from a
    /// [`ground_truth::FaultStateTracker`].
    pub fn write_fault_state(&mut self, m: &FaultState) -> Result<(), BagError> {
        self.writer.write(self.fault_state, ns(m.header.stamp), m)
    }

    /// Finish the bag (see [`BagWriter::finish`]).
    pub fn finish(self) -> Result<BagInfo, BagError> {
        self.writer.finish()
    }
}
