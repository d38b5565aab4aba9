//! Batching of engine samples into the published messages: the one implementation shared by
//! the ROS 2 node (`ros::physics`) and the offline recorder (`gearbox_twin run`), so that a
//! bag written offline holds exactly what the node publishes (batch lengths, decimation,
//! header stamps, running sample indices, non-finite batches withheld).
//!
//! Pure: no I/O, no clock. Stamps are `epoch_ns` + simulated time; the node passes its clock's
//! epoch, the offline recorder 0 (stamps are simulated time).

use std::sync::Arc;

use crate::messages::builtin_interfaces::Time;
use crate::messages::gearbox_twin_msgs::{
    BearingForceBatch, Energies, LoadSharing, MeshForceBatch, VibrationBatch,
};
use crate::messages::sensor_msgs::JointState;
use crate::messages::std_msgs::Header;
use crate::model::Model;
use crate::outputs::{self, LoadSharingAccumulator};
use crate::sample::{OutputSink, SampleView};
use crate::sensors::VibrationChannels;

use super::ground_truth::{FeatureAccumulator, FeatureWindow};

/// Publication settings of the batched topics (the node's `publish.*` parameters).
#[derive(Debug, Clone, PartialEq)]
pub struct BatchSettings {
    /// Header frame of every message.
    pub frame_id: String,
    /// Length of one `VibrationBatch` [s].
    pub vibration_batch_s: f64,
    /// Rate of the `MeshForceBatch` and `BearingForceBatch` samples [Hz]; engine samples
    /// are decimated by `round(sample_rate / this)`.
    pub mesh_force_rate_hz: f64,
    /// Length of one `MeshForceBatch` and one `BearingForceBatch` [s].
    pub mesh_force_batch_s: f64,
    /// Rate of `JointState` messages [Hz].
    pub joint_state_rate_hz: f64,
    /// Rate of `Energies` messages [Hz] (emitted at chunk boundaries by the caller).
    pub energy_rate_hz: f64,
    /// Window of one `features` message (condition indicators of the acceleration channels)
    /// [s].
    pub features_window_s: f64,
}

impl Default for BatchSettings {
    /// The node's defaults (`config/gearbox_twin_node.yaml`).
    fn default() -> Self {
        BatchSettings {
            frame_id: "gearbox_housing".into(),
            vibration_batch_s: 0.02,
            mesh_force_rate_hz: 5120.0,
            mesh_force_batch_s: 0.02,
            joint_state_rate_hz: 50.0,
            energy_rate_hz: 10.0,
            features_window_s: 1.0,
        }
    }
}

/// One message produced by the [`Batcher`].
#[derive(Debug, Clone, PartialEq)]
pub enum BatchMessage {
    /// `vibration`.
    Vibration(VibrationBatch),
    /// `mesh_forces`.
    MeshForces(MeshForceBatch),
    /// `bearing_forces`.
    BearingForces(BearingForceBatch),
    /// `load_sharing`.
    LoadSharing(LoadSharing),
    /// `energies`.
    Energies(Energies),
    /// `joint_states`.
    JointState(JointState),
    /// A window of acceleration samples for `features` (the indicators are computed by the
    /// consumer, [`FeatureWindow::message`], off the physics thread in the node).
    Features(Box<FeatureWindow>),
}

/// Batches engine samples into messages of type `O` (anything a [`BatchMessage`] converts
/// into), appended to [`Batcher::out`] in the order they complete.
pub struct Batcher<O> {
    fs: f64,
    frame_id: String,
    channel_names: Vec<String>,
    frame_ids: Vec<String>,
    units: Vec<String>,
    mesh_names: Vec<String>,
    body_names: Vec<String>,
    /// Clock time of sample time 0 [ns].
    pub epoch_ns: i64,

    vib_target: usize,
    vib: Option<VibrationBatch>,
    vib_bad: bool,

    mesh_dec: u64,
    mesh_rate: f64,
    mesh_target: usize,
    mesh: Option<MeshForceBatch>,
    mesh_bad: bool,

    bearing_names: Vec<String>,
    bearing_units: Vec<String>,
    bearing: Option<BearingForceBatch>,
    bearing_bad: bool,
    /// One sample of the support loads (reused).
    bearing_row: Vec<f64>,

    js_dec: u64,

    ls: LoadSharingAccumulator,
    ls_start_ns: Option<i64>,

    /// Completed messages, oldest first; the caller drains it.
    pub out: Vec<O>,
    /// Messages withheld because they held non-finite values (since the caller last took it).
    pub nonfinite: u64,

    features: FeatureAccumulator,
}

impl<O: From<BatchMessage>> Batcher<O> {
    /// A batcher for `model` sampled at `fs` [Hz], stamping with `epoch_ns` + simulated time.
    /// The model is shared (not copied) with the feature windows it emits.
    pub fn new(model: &Arc<Model>, fs: f64, s: &BatchSettings, epoch_ns: i64) -> Batcher<O> {
        let mesh_dec = ((fs / s.mesh_force_rate_hz).round() as u64).max(1);
        let mesh_rate = fs / mesh_dec as f64;
        let channels = VibrationChannels::of(model);
        let bearing_names = model.support_force_names();
        let bearing_units = bearing_names
            .iter()
            .map(|n| if n.ends_with("_n_m") { "N m" } else { "N" }.to_string())
            .collect();
        Batcher {
            fs,
            frame_id: s.frame_id.clone(),
            channel_names: channels.names,
            frame_ids: channels.frame_ids,
            units: channels.units,
            mesh_names: model.mesh_names().to_vec(),
            body_names: model.body_names().to_vec(),
            epoch_ns,
            vib_target: ((s.vibration_batch_s * fs).round() as usize).max(1),
            vib: None,
            vib_bad: false,
            mesh_dec,
            mesh_rate,
            mesh_target: ((s.mesh_force_batch_s * mesh_rate).round() as usize).max(1),
            mesh: None,
            mesh_bad: false,
            bearing_row: vec![0.0; bearing_names.len()],
            bearing_names,
            bearing_units,
            bearing: None,
            bearing_bad: false,
            js_dec: ((fs / s.joint_state_rate_hz).round() as u64).max(1),
            ls: LoadSharingAccumulator::from_config(model),
            ls_start_ns: None,
            out: Vec::new(),
            nonfinite: 0,
            features: FeatureAccumulator::new(model, fs, s.features_window_s),
        }
    }

    /// Clock time of simulated time `time_s` [ns].
    pub fn stamp_ns(&self, time_s: f64) -> i64 {
        self.epoch_ns + (time_s * 1e9).round() as i64
    }

    /// A header stamped `ns` in the batcher's frame.
    pub fn header(&self, ns: i64) -> Header {
        Header {
            stamp: Time::from_nanos(ns),
            frame_id: self.frame_id.clone(),
        }
    }

    /// Emit partial batches (so that indices stay contiguous across a rebuild or reset, and
    /// nothing is lost at the end of a recording).
    pub fn flush(&mut self) {
        if let Some(v) = self.vib.take()
            && v.samples_per_channel > 0
        {
            self.emit_vib(v);
        }
        if let Some(m) = self.mesh.take()
            && m.samples_per_mesh > 0
        {
            self.emit_mesh(m);
        }
        if let Some(b) = self.bearing.take()
            && b.samples_per_row > 0
        {
            self.emit_bearing(b);
        }
    }

    /// Append an `Energies` message stamped at simulated time `time_s`, unless it holds a
    /// non-finite value (then it is counted in [`Batcher::nonfinite`]).
    pub fn push_energies(&mut self, time_s: f64, e: outputs::Energies) {
        let finite = e
            .kinetic_energy_j
            .iter()
            .chain(&e.support_strain_energy_j)
            .chain(&e.mesh_strain_energy_j)
            .all(|x| x.is_finite());
        if !finite {
            self.nonfinite += 1;
            return;
        }
        let header = self.header(self.stamp_ns(time_s));
        self.out.push(O::from(BatchMessage::Energies(Energies {
            header,
            body_names: e.body_names,
            kinetic_energy_j: e.kinetic_energy_j,
            support_names: e.support_names,
            support_strain_energy_j: e.support_strain_energy_j,
            mesh_names: e.mesh_names,
            mesh_strain_energy_j: e.mesh_strain_energy_j,
        })));
    }

    fn emit_vib(&mut self, v: VibrationBatch) {
        if std::mem::take(&mut self.vib_bad) {
            self.nonfinite += 1;
        } else {
            self.out.push(O::from(BatchMessage::Vibration(v)));
        }
    }

    fn emit_mesh(&mut self, m: MeshForceBatch) {
        if std::mem::take(&mut self.mesh_bad) {
            self.nonfinite += 1;
        } else {
            self.out.push(O::from(BatchMessage::MeshForces(m)));
        }
    }

    fn emit_bearing(&mut self, b: BearingForceBatch) {
        if std::mem::take(&mut self.bearing_bad) {
            self.nonfinite += 1;
        } else {
            self.out.push(O::from(BatchMessage::BearingForces(b)));
        }
    }
}

impl<O: From<BatchMessage>> OutputSink for Batcher<O> {
    fn sample(&mut self, s: &SampleView<'_>) {
        let ns = self.stamp_ns(s.time_s);
        self.sample_vibration(s, ns);
        if s.index.is_multiple_of(self.mesh_dec) {
            self.sample_mesh_forces(s, ns);
            self.sample_bearing_forces(s, ns);
        }
        if s.index.is_multiple_of(self.js_dec) {
            self.sample_joint_state(s, ns);
        }
        self.sample_features(s, ns);
        self.sample_load_sharing(s, ns);
    }
}

/// `a` wrapped into `(−π, π]` (`rem_euclid` to `[0, 2π)`, then the upper half down by 2π).
fn wrap_angle(a: f64) -> f64 {
    let w = a.rem_euclid(std::f64::consts::TAU);
    if w > std::f64::consts::PI {
        w - std::f64::consts::TAU
    } else {
        w
    }
}

/// The stages of [`OutputSink::sample`], one per message type; `ns` is the sample's stamp.
impl<O: From<BatchMessage>> Batcher<O> {
    /// Vibration: every sample into the open batch, emitted when full.
    fn sample_vibration(&mut self, s: &SampleView<'_>, ns: i64) {
        if self.vib.is_none() {
            let nch = self.channel_names.len();
            self.vib = Some(VibrationBatch {
                header: self.header(ns),
                sample_rate_hz: self.fs,
                first_sample_index: s.index,
                samples_per_channel: 0,
                channel_names: self.channel_names.clone(),
                frame_ids: self.frame_ids.clone(),
                units: self.units.clone(),
                data: Vec::with_capacity(self.vib_target * nch),
            });
        }
        let vib = self.vib.as_mut().expect("created above");
        if s.vibration.iter().any(|x| !x.is_finite()) {
            self.vib_bad = true;
        }
        vib.data.extend_from_slice(s.vibration);
        vib.samples_per_channel += 1;
        if vib.samples_per_channel as usize >= self.vib_target {
            let v = self.vib.take().expect("present");
            self.emit_vib(v);
        }
    }

    /// Mesh forces (at the decimated samples): into the open batch, emitted when full.
    fn sample_mesh_forces(&mut self, s: &SampleView<'_>, ns: i64) {
        if self.mesh.is_none() {
            let nm = self.mesh_names.len();
            self.mesh = Some(MeshForceBatch {
                header: self.header(ns),
                sample_rate_hz: self.mesh_rate,
                first_sample_index: s.index / self.mesh_dec,
                samples_per_mesh: 0,
                mesh_names: self.mesh_names.clone(),
                force_n: Vec::with_capacity(self.mesh_target * nm),
                deflection_m: Vec::with_capacity(self.mesh_target * nm),
                contact_state: Vec::with_capacity(self.mesh_target * nm),
            });
        }
        let m = self.mesh.as_mut().expect("created above");
        if s.mesh_force_n
            .iter()
            .chain(s.mesh_deflection_m)
            .any(|x| !x.is_finite())
        {
            self.mesh_bad = true;
        }
        m.force_n.extend_from_slice(s.mesh_force_n);
        m.deflection_m.extend_from_slice(s.mesh_deflection_m);
        m.contact_state.extend(s.contact.iter().map(|c| *c as u8));
        m.samples_per_mesh += 1;
        if m.samples_per_mesh as usize >= self.mesh_target {
            let m = self.mesh.take().expect("present");
            self.emit_mesh(m);
        }
    }

    /// Bearing and support loads (at the mesh-force samples, `Model::support_forces`): into
    /// the open batch, emitted when full.
    fn sample_bearing_forces(&mut self, s: &SampleView<'_>, ns: i64) {
        if self.bearing_names.is_empty() {
            return;
        }
        if self.bearing.is_none() {
            let nr = self.bearing_names.len();
            self.bearing = Some(BearingForceBatch {
                header: self.header(ns),
                sample_rate_hz: self.mesh_rate,
                first_sample_index: s.index / self.mesh_dec,
                samples_per_row: 0,
                row_names: self.bearing_names.clone(),
                units: self.bearing_units.clone(),
                load: Vec::with_capacity(self.mesh_target * nr),
            });
        }
        // the model the feature windows share
        self.features
            .model
            .support_forces(s.displacement, s.velocity, &mut self.bearing_row);
        if self.bearing_row.iter().any(|x| !x.is_finite()) {
            self.bearing_bad = true;
        }
        let b = self.bearing.as_mut().expect("created above");
        b.load.extend_from_slice(&self.bearing_row);
        b.samples_per_row += 1;
        if b.samples_per_row as usize >= self.mesh_target {
            let b = self.bearing.take().expect("present");
            self.emit_bearing(b);
        }
    }

    /// Joint states (at the decimated samples): one message, angles wrapped to `(−π, π]`.
    fn sample_joint_state(&mut self, s: &SampleView<'_>, ns: i64) {
        let finite = s
            .spin_angle_rad
            .iter()
            .chain(s.spin_speed_rad_s)
            .all(|x| x.is_finite());
        if !finite {
            self.nonfinite += 1;
            return;
        }
        let header = self.header(ns);
        self.out.push(O::from(BatchMessage::JointState(JointState {
            header,
            name: self.body_names.clone(),
            position: s.spin_angle_rad.iter().map(|a| wrap_angle(*a)).collect(),
            velocity: s.spin_speed_rad_s.to_vec(),
            effort: Vec::new(),
        })));
    }

    /// Condition-indicator windows: a window of acceleration samples when one completes.
    fn sample_features(&mut self, s: &SampleView<'_>, ns: i64) {
        let Some((start, data, angle)) = self.features.push(s, ns) else {
            return;
        };
        if data.is_empty() {
            self.nonfinite += 1;
            return;
        }
        let names = self.features.channels.iter().map(|c| c.1.clone()).collect();
        self.out
            .push(O::from(BatchMessage::Features(Box::new(FeatureWindow {
                header: self.header(start),
                fs: self.fs,
                model: self.features.model.clone(),
                names,
                data,
                input_angle_rad: angle,
            }))));
    }

    /// Load sharing: a message when a window completes, stamped at the window's start.
    fn sample_load_sharing(&mut self, s: &SampleView<'_>, ns: i64) {
        if self.ls_start_ns.is_none() {
            self.ls_start_ns = Some(ns);
        }
        let Some(w) = self.ls.push(s) else {
            return;
        };
        let start = self.ls_start_ns.take().unwrap_or(ns);
        let values = [w.b_s, w.b_s_prime, w.b_r, w.b_r_prime];
        if !values
            .iter()
            .chain(&w.sun_left)
            .chain(&w.ring_left)
            .all(|x| x.is_finite())
        {
            self.nonfinite += 1;
            return;
        }
        let header = self.header(start);
        self.out
            .push(O::from(BatchMessage::LoadSharing(LoadSharing {
                header,
                window_s: w.window_s,
                planet_names: w.planet_names,
                sun_left: w.sun_left,
                sun_right: w.sun_right,
                ring_left: w.ring_left,
                ring_right: w.ring_right,
                sun_left_mean: w.sun_left_mean,
                sun_right_mean: w.sun_right_mean,
                ring_left_mean: w.ring_left_mean,
                ring_right_mean: w.ring_right_mean,
                b_s: w.b_s,
                b_s_prime: w.b_s_prime,
                b_r: w.b_r,
                b_r_prime: w.b_r_prime,
            })));
    }
}

#[cfg(test)]
mod tests {
    use super::wrap_angle;
    use std::f64::consts::PI;

    #[test]
    fn joint_angles_wrap_into_the_half_open_interval_around_zero() {
        assert_eq!(wrap_angle(0.0), 0.0);
        assert_eq!(wrap_angle(PI), PI);
        assert!((wrap_angle(1.5 * PI) + 0.5 * PI).abs() < 1e-12);
        assert!((wrap_angle(-0.25 * PI) + 0.25 * PI).abs() < 1e-12);
        assert!((wrap_angle(7.0 * PI + 0.5) - (-PI + 0.5)).abs() < 1e-9);
    }
}
