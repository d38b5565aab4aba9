//! Ground truth and condition indicators for the published and recorded streams (pure):
//! the `fault_state` message of the engine's fault state and when to republish it
//! ([`FaultStateTracker`]), and the windows of acceleration samples behind the `features`
//! topic ([`FeatureWindow`]; the indicators themselves are [`crate::indicators`]).
//! Shared by the node (`ros::physics`) and the offline recorder (`gearbox_twin run`).

use std::sync::Arc;

use crate::faults::FaultState as EngineFaultState;
use crate::indicators;
use crate::messages::gearbox_twin_msgs::{ConditionFeatures, Fault, FaultState};
use crate::messages::std_msgs::Header;
use crate::model::Model;
use crate::sample::SampleView;
use crate::sensors::{ChannelKind, sensor_channels};

/// One window of acceleration samples for the `features` topic.
#[derive(Debug, Clone)]
pub struct FeatureWindow {
    /// Stamp of the first sample.
    pub header: Header,
    /// Sample rate [Hz].
    pub fs: f64,
    /// The model (gear-set data for the indicators).
    pub model: Arc<Model>,
    /// Channel names.
    pub names: Vec<String>,
    /// Samples per channel.
    pub data: Vec<Vec<f64>>,
    /// Unwrapped input-shaft (sun) absolute angle per sample [rad]: what an angle
    /// tachometer on the input shaft reads.
    pub input_angle_rad: Vec<f64>,
}

/// Collects acceleration samples into feature windows.
#[derive(Debug)]
pub(crate) struct FeatureAccumulator {
    pub(crate) model: Arc<Model>,
    /// (index in `SampleView::sensors`, name) of each acceleration channel.
    pub(crate) channels: Vec<(usize, String)>,
    target: usize,
    start_ns: Option<i64>,
    data: Vec<Vec<f64>>,
    angle: Vec<f64>,
    last_wrapped: f64,
    bad: bool,
}

impl FeatureAccumulator {
    pub(crate) fn new(model: &Arc<Model>, fs: f64, window_s: f64) -> FeatureAccumulator {
        let channels: Vec<(usize, String)> = sensor_channels(&model.config().sensors)
            .iter()
            .enumerate()
            .filter(|(_, c)| c.kind == ChannelKind::Acceleration)
            .map(|(i, c)| (i, c.name.clone()))
            .collect();
        FeatureAccumulator {
            model: Arc::clone(model),
            target: ((window_s * fs).round() as usize).max(2),
            start_ns: None,
            data: vec![Vec::new(); channels.len()],
            channels,
            angle: Vec::new(),
            last_wrapped: 0.0,
            bad: false,
        }
    }

    /// Adds sample `s` (stamped `ns`); returns a full window.
    pub(crate) fn push(
        &mut self,
        s: &SampleView<'_>,
        ns: i64,
    ) -> Option<(i64, Vec<Vec<f64>>, Vec<f64>)> {
        if self.channels.is_empty() || s.spin_angle_rad.is_empty() {
            return None;
        }
        if self.start_ns.is_none() {
            self.start_ns = Some(ns);
        }
        for ((i, _), d) in self.channels.iter().zip(self.data.iter_mut()) {
            let v = s.sensors.get(*i).copied().unwrap_or(f64::NAN);
            if !v.is_finite() {
                self.bad = true;
            }
            d.push(v);
        }
        let a = s.spin_angle_rad[0];
        let unwrapped = match self.angle.last() {
            Some(prev) => {
                let d = (a - self.last_wrapped + std::f64::consts::PI)
                    .rem_euclid(std::f64::consts::TAU)
                    - std::f64::consts::PI;
                prev + d
            }
            None => a,
        };
        self.last_wrapped = a;
        self.angle.push(unwrapped);
        if self.angle.len() < self.target {
            return None;
        }
        let start = self.start_ns.take().unwrap_or(ns);
        let n = self.channels.len();
        // the next window's buffers at full size now: no reallocation while it fills
        let fresh = (0..n).map(|_| Vec::with_capacity(self.target)).collect();
        let data = std::mem::replace(&mut self.data, fresh);
        let angle = std::mem::replace(&mut self.angle, Vec::with_capacity(self.target));
        if std::mem::take(&mut self.bad) {
            return Some((start, Vec::new(), angle));
        }
        Some((start, data, angle))
    }
}

/// Equal when the samples, stamps and channels are (the model is the same by construction).
impl PartialEq for FeatureWindow {
    fn eq(&self, o: &Self) -> bool {
        self.header == o.header
            && self.fs == o.fs
            && self.names == o.names
            && self.data == o.data
            && self.input_angle_rad == o.input_angle_rad
    }
}

impl FeatureWindow {
    /// The `features` message of this window, or `None` when an indicator is not finite (the
    /// window is then counted as withheld, never published).
    pub fn message(&self) -> Option<ConditionFeatures> {
        let w = self;
        let n = w.data.first().map_or(0, Vec::len);
        let mut m = ConditionFeatures {
            header: w.header.clone(),
            window_s: n as f64 / w.fs,
            mesh_harmonics: indicators::MESH_HARMONICS as u32,
            channel_names: w.names.clone(),
            ..ConditionFeatures::default()
        };
        for (c, x) in w.data.iter().enumerate() {
            let ci = indicators::compute(&w.model, x, w.fs, &w.input_angle_rad);
            if c == 0 {
                m.mesh_frequency_hz = ci.mesh_frequency_hz;
                m.members = ci.members.iter().map(|t| t.member.clone()).collect();
            }
            if ci.members.len() != m.members.len() {
                return None;
            }
            m.rms.push(ci.rms);
            m.peak.push(ci.peak);
            m.crest_factor.push(ci.crest_factor);
            m.kurtosis.push(ci.kurtosis);
            m.mesh_harmonic_amplitudes
                .extend_from_slice(&ci.mesh_harmonic_amplitudes);
            m.sideband_energy_sun.push(ci.sideband_energy_sun);
            m.sideband_energy_planet.push(ci.sideband_energy_planet);
            m.sideband_energy_ring.push(ci.sideband_energy_ring);
            for t in &ci.members {
                m.revolutions.push(t.revolutions as u32);
                m.fm0.push(t.fm0);
                m.fm4.push(t.fm4);
                m.residual_kurtosis.push(t.residual_kurtosis);
            }
        }
        let finite = [m.window_s, m.mesh_frequency_hz]
            .iter()
            .chain(&m.rms)
            .chain(&m.peak)
            .chain(&m.crest_factor)
            .chain(&m.kurtosis)
            .chain(&m.mesh_harmonic_amplitudes)
            .chain(&m.sideband_energy_sun)
            .chain(&m.sideband_energy_planet)
            .chain(&m.sideband_energy_ring)
            .chain(&m.fm0)
            .chain(&m.fm4)
            .chain(&m.residual_kurtosis)
            .all(|v| v.is_finite());
        (finite && !w.data.is_empty()).then_some(m)
    }
}

/// The `fault_state` message of the engine's ground truth `st`, stamped `header`.
pub fn fault_state_message(st: &EngineFaultState, header: Header) -> FaultState {
    FaultState {
        header,
        sim_time_s: st.time_s,
        faults: st
            .faults
            .iter()
            .map(|f| Fault {
                name: f.name.clone(),
                kind: f.kind.name().into(),
                member: f.member.clone(),
                tooth: f.tooth.map_or(-1, |t| t as i32),
                severity: f.severity,
                current_severity: f.current_severity,
                onset_s: f.onset_s,
                ramp_s: f.ramp_s,
                active: f.active,
            })
            .collect(),
    }
}

/// What makes a fault state "changed": the configured faults, which are active and which
/// have finished their ramp (the current severity of a ramping fault is in the message but
/// does not trigger one).
fn fault_key(st: &EngineFaultState) -> String {
    st.faults
        .iter()
        .map(|f| {
            let full = f.active && f.current_severity == f.severity;
            format!(
                "{}|{:?}|{}|{:?}|{}|{}|{}|{}|{}",
                f.name, f.kind, f.member, f.tooth, f.severity, f.onset_s, f.ramp_s, f.active, full
            )
        })
        .collect::<Vec<_>>()
        .join(";")
}

/// Decides when the fault state is republished: at the first call and whenever the key of
/// [`fault_key`] changes.
#[derive(Debug, Default)]
pub struct FaultStateTracker {
    last: Option<String>,
}

impl FaultStateTracker {
    /// The `fault_state` message for `st` (stamped by `header_at(st.time_s)`) if it differs
    /// from the last one returned, else `None`.
    pub fn changed(
        &mut self,
        st: &EngineFaultState,
        header_at: impl FnOnce(f64) -> Header,
    ) -> Option<FaultState> {
        let key = fault_key(st);
        if self.last.as_deref() == Some(key.as_str()) {
            return None;
        }
        self.last = Some(key);
        Some(fault_state_message(st, header_at(st.time_s)))
    }
}
