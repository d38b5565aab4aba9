//! Virtual sensors: housing accelerometers fed through a transmission-path model, and
//! tachometers on the input and output shafts, sample-synchronous with the engine.
//!
//! Data flow per engine sample (docs/sensors.md):
//! support and mesh forces of the [`SampleView`] → [`housing::HousingPath`] (rigid casing on
//! mounts + local path to each sensor, weighted by the sensor's angular distance from each
//! source, into local housing modes) → true acceleration along the sensor axis →
//! [`accelerometer`] chain (gain, anti-aliasing Butterworth low-pass, white noise of the
//! configured density, bias, range clipping). Noise comes from ChaCha8 streams seeded with
//! `sensors.seed` (one stream per channel): the same seed and inputs give bit-identical output.

pub mod accelerometer;
pub mod housing;
pub mod tachometer;

use serde::Serialize;

pub use crate::config::sensors::{
    AccelerometerConfig, Direction, HousingConfig, HousingMode, SensorsConfig, Shaft, TachSignal,
    TachometerConfig,
};
use crate::model::Model;
use crate::sample::SampleView;

pub use accelerometer::{AccelChannel, Butterworth};
pub use housing::{HousingPath, Sdof};
pub use tachometer::TachChannel;

/// The vibration channels a gearbox publishes, in the order of its vibration messages: the
/// sensor bank's channels when sensors are configured, else the model's member accelerations
/// ([`Model::acceleration_channel_names`], in m/s²).
#[derive(Debug, Clone, PartialEq)]
pub struct VibrationChannels {
    /// Channel names.
    pub names: Vec<String>,
    /// TF frame of each channel.
    pub frame_ids: Vec<String>,
    /// Unit of each channel (`m/s^2` for accelerations, `1` for a tachometer pulse).
    pub units: Vec<String>,
}

impl VibrationChannels {
    /// The channels of `model` with its configured sensors (from the config: no sensor
    /// bank is built).
    pub fn of(model: &Model) -> VibrationChannels {
        let cfg = &model.config().sensors;
        if !(cfg.accelerometers.is_empty() && cfg.tachometers.is_empty()) {
            let channels = sensor_channels(cfg);
            return VibrationChannels {
                names: channels.iter().map(|c| c.name.clone()).collect(),
                frame_ids: channels.iter().map(|c| c.frame_id.clone()).collect(),
                units: channels.iter().map(|c| c.unit.to_string()).collect(),
            };
        }
        VibrationChannels {
            names: model.acceleration_channel_names().to_vec(),
            frame_ids: model.acceleration_frame_ids().to_vec(),
            units: vec!["m/s^2".to_string(); model.acceleration_channel_names().len()],
        }
    }
}

/// The measuring axes of an accelerometer with channel-name suffixes: a triaxial one gives
/// radial, tangential and axial channels, any other one its own direction.
fn accelerometer_axes(d: Direction) -> &'static [(Direction, &'static str)] {
    match d {
        Direction::Triaxial => &[
            (Direction::Radial, "_radial"),
            (Direction::Tangential, "_tangential"),
            (Direction::Axial, "_axial"),
        ],
        Direction::Radial => &[(Direction::Radial, "")],
        Direction::Tangential => &[(Direction::Tangential, "")],
        Direction::Axial => &[(Direction::Axial, "")],
    }
}

/// The channels the sensors of `cfg` give, in the order of their values
/// ([`SensorBank::values`]): every accelerometer's axes ([`accelerometer_axes`]), then the
/// tachometers.
pub fn sensor_channels(cfg: &SensorsConfig) -> Vec<SensorChannel> {
    let mut channels = Vec::new();
    for a in &cfg.accelerometers {
        let frame = a.frame_id.clone().unwrap_or_else(|| a.name.clone());
        for (_, suffix) in accelerometer_axes(a.direction) {
            channels.push(SensorChannel {
                name: format!("{}{suffix}", a.name),
                frame_id: frame.clone(),
                kind: ChannelKind::Acceleration,
                unit: "m/s^2",
            });
        }
    }
    for t in &cfg.tachometers {
        channels.push(SensorChannel {
            name: t.name.clone(),
            frame_id: t.frame_id.clone().unwrap_or_else(|| t.name.clone()),
            kind: match t.signal {
                TachSignal::Pulse => ChannelKind::TachPulse,
                TachSignal::Angle => ChannelKind::ShaftAngle,
            },
            unit: match t.signal {
                TachSignal::Pulse => "1",
                TachSignal::Angle => "rad",
            },
        });
    }
    channels
}

/// What a channel measures.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum ChannelKind {
    /// Acceleration [m/s²].
    Acceleration,
    /// Tachometer pulse train (0/1).
    TachPulse,
    /// Shaft angle [rad].
    ShaftAngle,
}

/// Description of one output channel.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SensorChannel {
    /// Name (`acc_top_radial`, `tach_in`).
    pub name: String,
    /// TF frame id.
    pub frame_id: String,
    /// Kind.
    pub kind: ChannelKind,
    /// Unit text (`m/s^2`, `1`, `rad`).
    pub unit: &'static str,
}

/// All sensors of a simulation, with their state (filters, noise streams, unwrapped angles).
#[derive(Debug, Clone)]
pub struct SensorBank {
    cfg: SensorsConfig,
    housing: HousingPath,
    accels: Vec<AccelChannel>,
    tachs: Vec<TachChannel>,
    channels: Vec<SensorChannel>,
    values: Vec<f64>,
    sigma: f64,
    floor: f64,
    /// Path weight of each accelerometer channel for each source, `[channel · sources +
    /// source]`, at the source angles `weight_angles` (recomputed only for a source whose
    /// angle changed: in a star gearbox the sources do not move).
    weights: Vec<f64>,
    /// Source angles the weights were computed at (NaN: not yet).
    weight_angles: Vec<f64>,
}

impl SensorBank {
    /// The bank of `model`'s config, or `None` when it configures no sensor.
    pub fn new(model: &Model) -> Option<SensorBank> {
        let cfg = &model.config().sensors;
        if cfg.accelerometers.is_empty() && cfg.tachometers.is_empty() {
            return None;
        }
        let fs = model.config().solver.sample_rate_hz;
        let housing = HousingPath::new(model, &cfg.housing, fs);
        let mut accels = Vec::new();
        for a in &cfg.accelerometers {
            for (d, _) in accelerometer_axes(a.direction) {
                let stream = accels.len() as u64;
                accels.push(AccelChannel::new(a, *d, &cfg.housing, fs, cfg.seed, stream));
            }
        }
        let tachs = cfg
            .tachometers
            .iter()
            .map(|t| TachChannel::new(model, t))
            .collect();
        let channels = sensor_channels(cfg);
        Some(SensorBank {
            values: vec![0.0; channels.len()],
            sigma: cfg.housing.path_width_deg.to_radians(),
            floor: cfg.housing.path_floor,
            weights: Vec::new(),
            weight_angles: Vec::new(),
            cfg: cfg.clone(),
            housing,
            accels,
            tachs,
            channels,
        })
    }

    /// The sensors config this bank was built from.
    pub fn config(&self) -> &SensorsConfig {
        &self.cfg
    }

    /// Rebuilds the transmission path for a reconfigured model (same sensors), keeping the
    /// filter, noise and angle states.
    pub fn refresh(&mut self, model: &Model) {
        let mut h = HousingPath::new(
            model,
            &self.cfg.housing,
            model.config().solver.sample_rate_hz,
        );
        std::mem::swap(&mut h, &mut self.housing);
        self.weight_angles.clear();
        // keep the casing state: the oscillators are unchanged unless the housing changed
        if h.radius_m == self.housing.radius_m {
            self.housing.lin = h.lin;
            self.housing.ang = h.ang;
        }
    }

    /// Back to the initial state (noise streams restart from the seed).
    pub fn reset(&mut self) {
        self.housing.reset();
        for a in self.accels.iter_mut() {
            a.reset();
        }
        for t in self.tachs.iter_mut() {
            t.reset();
        }
        self.values.fill(0.0);
    }

    /// Channel descriptions, in the order of [`SensorBank::values`].
    pub fn channels(&self) -> &[SensorChannel] {
        &self.channels
    }

    /// Values of the last sample.
    pub fn values(&self) -> &[f64] {
        &self.values
    }

    /// The transmission path (for inspection).
    pub fn housing(&self) -> &HousingPath {
        &self.housing
    }

    /// Processes one engine sample. No allocation.
    pub fn update(&mut self, s: &SampleView<'_>) {
        if !self.accels.is_empty() {
            self.housing.update(s);
        }
        let h = &self.housing;
        let ns = h.source_angle.len();
        if self.weight_angles.len() != ns {
            self.weight_angles = vec![f64::NAN; ns];
            self.weights = vec![0.0; ns * self.accels.len()];
        }
        for (k, (&ang, last)) in h
            .source_angle
            .iter()
            .zip(self.weight_angles.iter_mut())
            .enumerate()
        {
            if ang.to_bits() != last.to_bits() {
                for (ai, a) in self.accels.iter().enumerate() {
                    self.weights[ai * ns + k] =
                        housing::path_weight(a.angle - ang, self.sigma, self.floor);
                }
                *last = ang;
            }
        }
        for ((a, out), ws) in self
            .accels
            .iter_mut()
            .zip(self.values.iter_mut())
            .zip(self.weights.chunks_exact(ns.max(1)))
        {
            let mut local = 0.0;
            for (w, f) in ws.iter().zip(&h.source_force) {
                local += w * (f[0] * a.dir[0] + f[1] * a.dir[1] + f[2] * a.dir[2]);
            }
            let rigid = h.rigid_acceleration(a.point, a.dir);
            *out = a.measure(rigid, local);
        }
        let off = self.accels.len();
        for (t, out) in self.tachs.iter_mut().zip(self.values[off..].iter_mut()) {
            *out = t.update(s);
        }
    }
}
