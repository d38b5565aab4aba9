//! The physics thread: owns the [`Simulation`], paces it, batches its samples into messages and
//! hands them to the publishing side through a bounded channel. It never waits on publishing:
//! when the channel is full the message is dropped and counted (`dropped_batches`).
//!
//! Pacing (`time_mode`):
//! - realtime: a chunk of `realtime.chunk_s` simulated seconds is computed when the wall clock
//!   reaches the chunk's end, so published data never lies in the future. Stamps are wall-clock
//!   time of each first sample. When the thread falls behind it catches up at full speed; an
//!   *overrun* is counted each time the lag grows past one vibration batch period; when the lag
//!   exceeds `realtime.max_lag_s` the node gives up catching up (a *slip*): it re-anchors its
//!   clock, stamps jump forward by the lag, sample indices stay contiguous (no data is lost, the
//!   backlog is simply not compressed into a burst).
//! - fast: no pacing; stamps are simulated time and a `/clock` message follows every chunk.
//!   Here (only) the thread waits for the publishing side instead of dropping, since simulated
//!   time costs nothing to hold back.
//! - external: a chunk is computed once the external `/clock` has passed its end; stamps are
//!   external-clock time.
//!
//! Input changes (the target speed and torque) are read at every chunk boundary; the engine
//! applies its slew limit. A reset restarts the sample index at 0 while stamps keep increasing.

use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::mpsc::{Receiver, RecvTimeoutError, SyncSender, TrySendError};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use crate::config::GearboxConfig;
use crate::faults::FaultState as EngineFaultState;
use crate::indicators;
use crate::messages::builtin_interfaces::Time;
use crate::messages::gearbox_twin_msgs::{
    ConditionFeatures, Energies, Fault, FaultState, LoadSharing, MeshForceBatch, VibrationBatch,
};
use crate::messages::rosgraph_msgs::Clock;
use crate::messages::sensor_msgs::JointState;
use crate::messages::std_msgs::Header;
use crate::model::Model;
use crate::outputs::LoadSharingAccumulator;
use crate::sensors::{ChannelKind, SensorBank};
use crate::simulation::{Inputs, OutputSink, SampleView, Simulation};

use super::params::{NodeSettings, TimeMode};

/// Target inputs, written by the subscriptions, read by the physics thread at chunk boundaries.
#[derive(Debug, Default)]
pub struct Targets {
    speed_bits: AtomicU64,
    torque_bits: AtomicU64,
}

impl Targets {
    pub fn new(speed_rad_s: f64, torque_n_m: f64) -> Targets {
        let t = Targets::default();
        t.set_speed(speed_rad_s);
        t.set_torque(torque_n_m);
        t
    }
    pub fn set_speed(&self, v: f64) {
        self.speed_bits.store(v.to_bits(), Ordering::Relaxed);
    }
    pub fn set_torque(&self, v: f64) {
        self.torque_bits.store(v.to_bits(), Ordering::Relaxed);
    }
    pub fn get(&self) -> Inputs {
        Inputs {
            input_speed_rad_s: f64::from_bits(self.speed_bits.load(Ordering::Relaxed)),
            load_torque_n_m: f64::from_bits(self.torque_bits.load(Ordering::Relaxed)),
        }
    }
}

/// Requests to the physics thread.
#[derive(Debug)]
pub enum Command {
    /// New engine configuration (already validated; structural changes refused earlier).
    Reconfigure(Box<GearboxConfig>),
    /// New node settings (publish rates, pacing).
    Settings(Box<NodeSettings>),
    /// Restart the simulation from its initial state.
    Reset,
    /// Pause (true) or resume (false).
    Pause(bool),
    /// The external clock read `ns` nanoseconds (time_mode external).
    Clock(i64),
    /// Flush and stop.
    Shutdown,
}

/// Messages from the physics thread to the publishing side.
#[derive(Debug)]
pub enum Output {
    Vibration(VibrationBatch),
    MeshForces(MeshForceBatch),
    LoadSharing(LoadSharing),
    Energies(Energies),
    JointState(JointState),
    Clock(Clock),
    /// Ground truth of the faults (published latched on `fault_state`).
    FaultState(FaultState),
    /// A window of acceleration samples whose indicators the publishing side computes and
    /// publishes on `features` (kept off the physics thread).
    Features(Box<FeatureWindow>),
    /// Something the user should see in the log and diagnostics.
    Warning(String),
    /// A note for the log.
    Info(String),
}

/// Counters and gauges shared with the diagnostics task.
#[derive(Debug, Clone, Default)]
pub struct Stats {
    /// Simulated time since start or reset [s].
    pub sim_time_s: f64,
    /// Samples computed in total, across resets.
    pub samples_total: u64,
    /// Engine sample rate [Hz].
    pub sample_rate_hz: f64,
    /// ROS time of the latest sample [ns].
    pub stamp_ns: i64,
    /// Lag behind the wall clock at the last chunk (realtime) [s].
    pub lag_s: f64,
    /// Largest lag since the last diagnostics read [s].
    pub max_lag_s: f64,
    /// Times the lag grew past one vibration batch period.
    pub overruns: u64,
    /// Times the lag exceeded `realtime.max_lag_s` and the clock was re-anchored.
    pub slips: u64,
    /// Messages dropped because the publishing side was not keeping up.
    pub dropped_batches: u64,
    /// Batches withheld because they held non-finite values.
    pub nonfinite_batches: u64,
    /// Failures of the solver (the simulation was reset after each).
    pub solver_failures: u64,
    /// Text of the last solver failure.
    pub last_solver_error: String,
    /// Wall time spent computing [s], cumulative.
    pub compute_s: f64,
    /// Paused by the `pause` service.
    pub paused: bool,
    /// Waiting for an external clock.
    pub waiting_for_clock: bool,
    /// The inputs the engine is applying (after its slew limit).
    pub inputs_in_force: Option<Inputs>,
}

fn unix_now_ns() -> i64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map(|d| d.as_nanos() as i64)
        .unwrap_or(0)
}

/// Batches engine samples into messages.
struct Batcher {
    fs: f64,
    frame_id: String,
    channel_names: Vec<String>,
    frame_ids: Vec<String>,
    units: Vec<String>,
    mesh_names: Vec<String>,
    body_names: Vec<String>,
    /// ROS time of sample time 0 [ns].
    epoch_ns: i64,

    vib_target: usize,
    vib: Option<VibrationBatch>,
    vib_bad: bool,

    mesh_dec: u64,
    mesh_rate: f64,
    mesh_target: usize,
    mesh: Option<MeshForceBatch>,
    mesh_bad: bool,

    js_dec: u64,

    ls: LoadSharingAccumulator,
    ls_start_ns: Option<i64>,

    out: Vec<Output>,
    nonfinite: u64,

    features: FeatureAccumulator,
}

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
struct FeatureAccumulator {
    model: Arc<Model>,
    /// (index in `SampleView::sensors`, name) of each acceleration channel.
    channels: Vec<(usize, String)>,
    target: usize,
    start_ns: Option<i64>,
    data: Vec<Vec<f64>>,
    angle: Vec<f64>,
    last_wrapped: f64,
    bad: bool,
}

impl FeatureAccumulator {
    fn new(model: &Model, fs: f64, window_s: f64) -> FeatureAccumulator {
        let channels: Vec<(usize, String)> = SensorBank::new(model)
            .map(|b| {
                b.channels()
                    .iter()
                    .enumerate()
                    .filter(|(_, c)| c.kind == ChannelKind::Acceleration)
                    .map(|(i, c)| (i, c.name.clone()))
                    .collect()
            })
            .unwrap_or_default();
        FeatureAccumulator {
            model: Arc::new(model.clone()),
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
    fn push(&mut self, s: &SampleView<'_>, ns: i64) -> Option<(i64, Vec<Vec<f64>>, Vec<f64>)> {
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
        let data = std::mem::replace(&mut self.data, vec![Vec::new(); n]);
        let angle = std::mem::take(&mut self.angle);
        if std::mem::take(&mut self.bad) {
            return Some((start, Vec::new(), angle));
        }
        Some((start, data, angle))
    }
}

/// The `features` message of a window, or `None` when an indicator is not finite (the window
/// is then counted as withheld, never published).
pub fn features_message(w: &FeatureWindow) -> Option<ConditionFeatures> {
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

impl Batcher {
    fn new(model: &Model, fs: f64, s: &NodeSettings, epoch_ns: i64) -> Batcher {
        let mesh_dec = ((fs / s.mesh_force_rate_hz).round() as u64).max(1);
        let mesh_rate = fs / mesh_dec as f64;
        Batcher {
            fs,
            frame_id: s.frame_id.clone(),
            channel_names: model.vibration_channel_names().to_vec(),
            frame_ids: model.vibration_frame_ids().to_vec(),
            units: model.vibration_units().to_vec(),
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
            js_dec: ((fs / s.joint_state_rate_hz).round() as u64).max(1),
            ls: LoadSharingAccumulator::from_config(model),
            ls_start_ns: None,
            out: Vec::new(),
            nonfinite: 0,
            features: FeatureAccumulator::new(model, fs, s.features_window_s),
        }
    }

    fn stamp_ns(&self, time_s: f64) -> i64 {
        self.epoch_ns + (time_s * 1e9).round() as i64
    }

    fn header(&self, ns: i64) -> Header {
        Header {
            stamp: Time::from_nanos(ns),
            frame_id: self.frame_id.clone(),
        }
    }

    /// Emit partial batches (so that indices stay contiguous across a rebuild or reset).
    fn flush(&mut self) {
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
    }

    fn emit_vib(&mut self, v: VibrationBatch) {
        if std::mem::take(&mut self.vib_bad) {
            self.nonfinite += 1;
        } else {
            self.out.push(Output::Vibration(v));
        }
    }

    fn emit_mesh(&mut self, m: MeshForceBatch) {
        if std::mem::take(&mut self.mesh_bad) {
            self.nonfinite += 1;
        } else {
            self.out.push(Output::MeshForces(m));
        }
    }
}

impl OutputSink for Batcher {
    fn sample(&mut self, s: &SampleView<'_>) {
        let ns = self.stamp_ns(s.time_s);
        // Vibration.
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

        // Mesh forces, decimated.
        if s.index.is_multiple_of(self.mesh_dec) {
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

        // Joint states.
        if s.index.is_multiple_of(self.js_dec) {
            let finite = s
                .spin_angle_rad
                .iter()
                .chain(s.spin_speed_rad_s)
                .all(|x| x.is_finite());
            if finite {
                let wrap = |a: f64| {
                    let w = a.rem_euclid(std::f64::consts::TAU);
                    if w > std::f64::consts::PI {
                        w - std::f64::consts::TAU
                    } else {
                        w
                    }
                };
                self.out.push(Output::JointState(JointState {
                    header: self.header(ns),
                    name: self.body_names.clone(),
                    position: s.spin_angle_rad.iter().map(|a| wrap(*a)).collect(),
                    velocity: s.spin_speed_rad_s.to_vec(),
                    effort: Vec::new(),
                }));
            } else {
                self.nonfinite += 1;
            }
        }

        // Condition-indicator windows.
        if let Some((start, data, angle)) = self.features.push(s, ns) {
            if data.is_empty() {
                self.nonfinite += 1;
            } else {
                let names = self.features.channels.iter().map(|c| c.1.clone()).collect();
                self.out.push(Output::Features(Box::new(FeatureWindow {
                    header: self.header(start),
                    fs: self.fs,
                    model: self.features.model.clone(),
                    names,
                    data,
                    input_angle_rad: angle,
                })));
            }
        }

        // Load sharing.
        if self.ls_start_ns.is_none() {
            self.ls_start_ns = Some(ns);
        }
        if let Some(w) = self.ls.push(s) {
            let start = self.ls_start_ns.take().unwrap_or(ns);
            let values = [w.b_s, w.b_s_prime, w.b_r, w.b_r_prime];
            if values
                .iter()
                .chain(&w.sun_left)
                .chain(&w.ring_left)
                .all(|x| x.is_finite())
            {
                self.out.push(Output::LoadSharing(LoadSharing {
                    header: self.header(start),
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
                }));
            } else {
                self.nonfinite += 1;
            }
        }
    }
}

/// Everything the physics thread needs.
pub struct PhysicsThread {
    pub sim: Simulation,
    pub model: Model,
    pub settings: NodeSettings,
    pub targets: Arc<Targets>,
    pub commands: Receiver<Command>,
    pub outputs: SyncSender<Output>,
    pub stats: Arc<Mutex<Stats>>,
    /// Set when the thread ends (for the node's shutdown).
    pub finished: Arc<AtomicBool>,
}

impl PhysicsThread {
    /// Start the thread.
    pub fn spawn(self) -> std::io::Result<std::thread::JoinHandle<()>> {
        std::thread::Builder::new()
            .name("gearbox_physics".into())
            .spawn(move || self.run())
    }

    fn send(&self, o: Output) -> bool {
        if self.settings.time_mode == TimeMode::Fast {
            // Simulated time is free in fast mode: wait for the publisher instead of dropping.
            return self.outputs.send(o).is_ok();
        }
        match self.outputs.try_send(o) {
            Ok(()) => true,
            Err(TrySendError::Full(_)) => {
                self.stats.lock().expect("stats lock").dropped_batches += 1;
                true
            }
            Err(TrySendError::Disconnected(_)) => false,
        }
    }

    /// Put the calling thread under SCHED_FIFO at `priority` (1-99).
    fn set_fifo(priority: i64) -> Result<(), String> {
        let param = libc::sched_param {
            sched_priority: priority as libc::c_int,
        };
        // SAFETY: plain syscall on the calling thread (pid 0) with a valid sched_param.
        let rc = unsafe { libc::sched_setscheduler(0, libc::SCHED_FIFO, &param) };
        if rc == 0 {
            Ok(())
        } else {
            Err(std::io::Error::last_os_error().to_string())
        }
    }

    /// The loop; returns on `Shutdown` or when either channel closes.
    pub fn run(mut self) {
        if self.settings.sched_fifo_priority > 0 {
            let p = self.settings.sched_fifo_priority;
            let out = match Self::set_fifo(p) {
                Ok(()) => {
                    Output::Info(format!("physics thread runs under SCHED_FIFO priority {p}"))
                }
                Err(e) => Output::Warning(format!(
                    "cannot use SCHED_FIFO priority {p} for the physics thread ({e}); normal scheduling"
                )),
            };
            let _ = self.send(out);
        }
        let mode = self.settings.time_mode;
        let mut fs = self.sim.sample_rate_hz();
        let mut epoch_ns: i64 = match mode {
            TimeMode::Realtime => unix_now_ns() - (self.sim.time_s() * 1e9) as i64,
            TimeMode::Fast => 0,
            TimeMode::External => 0,
        };
        let mut clock_ns: Option<i64> = None;
        let mut batcher = Batcher::new(&self.model, fs, &self.settings, epoch_ns);
        let mut anchor_wall = Instant::now();
        let mut anchor_sim = self.sim.time_s();
        let mut paused_since: Option<Instant> = None;
        let mut lagging = false;
        let mut next_energy_t = self.sim.time_s();
        let mut last_inputs: Option<Inputs> = None;
        let mut last_faults: Option<String> = None;

        'outer: loop {
            // 0. Ground truth: republish the fault state whenever it changed (start, a
            // reconfiguration or reset, an onset, the end of a ramp).
            let st = self.sim.fault_state();
            let key = fault_key(&st);
            if last_faults.as_deref() != Some(key.as_str()) {
                let msg = fault_state_message(&st, batcher.header(batcher.stamp_ns(st.time_s)));
                last_faults = Some(key);
                // never dropped (ground truth): a blocking send, the publisher drains it
                if self.outputs.send(Output::FaultState(msg)).is_err() {
                    break 'outer;
                }
            }
            // 1. Commands (non-blocking here; blocking waits below also land here).
            let mut pending: Vec<Command> = self.commands.try_iter().collect();
            // 2. Decide whether a chunk is due; otherwise wait for a command or the deadline.
            let chunk_n = ((self.settings.chunk_s * fs).round() as usize).max(1);
            let chunk_dt = chunk_n as f64 / fs;
            if pending.is_empty() {
                let wait: Option<Duration> = if paused_since.is_some() {
                    Some(Duration::from_millis(100))
                } else {
                    match mode {
                        TimeMode::Realtime => {
                            let due = anchor_wall
                                + Duration::from_secs_f64(
                                    (self.sim.time_s() + chunk_dt - anchor_sim).max(0.0),
                                );
                            let now = Instant::now();
                            if now < due {
                                Some(due - now)
                            } else {
                                let lag = (now - due).as_secs_f64();
                                let batch_period = self.settings.vibration_batch_s;
                                let mut st = self.stats.lock().expect("stats lock");
                                st.lag_s = lag;
                                st.max_lag_s = st.max_lag_s.max(lag);
                                if lag > self.settings.max_lag_s {
                                    st.slips += 1;
                                    drop(st);
                                    let _ = self.send(Output::Warning(format!(
                                        "physics fell {lag:.3} s behind the wall clock (limit realtime.max_lag_s = {} s): \
                                         re-anchoring; stamps jump forward, sample indices stay contiguous",
                                        self.settings.max_lag_s
                                    )));
                                    anchor_wall = now - Duration::from_secs_f64(chunk_dt);
                                    anchor_sim = self.sim.time_s();
                                    epoch_ns += (lag * 1e9) as i64;
                                    batcher.epoch_ns = epoch_ns;
                                } else if lag > batch_period && !lagging {
                                    st.overruns += 1;
                                    lagging = true;
                                } else if lag < batch_period / 2.0 {
                                    lagging = false;
                                }
                                None
                            }
                        }
                        TimeMode::Fast => None,
                        TimeMode::External => {
                            let ready = clock_ns.is_some_and(|c| {
                                (c - epoch_ns) as f64 >= (self.sim.time_s() + chunk_dt) * 1e9
                            });
                            self.stats.lock().expect("stats lock").waiting_for_clock =
                                clock_ns.is_none();
                            if ready {
                                None
                            } else {
                                Some(Duration::from_millis(100))
                            }
                        }
                    }
                };
                if let Some(w) = wait {
                    match self.commands.recv_timeout(w) {
                        Ok(c) => pending.push(c),
                        Err(RecvTimeoutError::Timeout) => {
                            if paused_since.is_some() || mode == TimeMode::External {
                                continue 'outer;
                            }
                        }
                        Err(RecvTimeoutError::Disconnected) => break 'outer,
                    }
                }
            }
            if !pending.is_empty() {
                for c in pending {
                    match c {
                        Command::Shutdown => {
                            batcher.flush();
                            for o in std::mem::take(&mut batcher.out) {
                                self.send(o);
                            }
                            break 'outer;
                        }
                        Command::Clock(ns) => {
                            if clock_ns.is_none() {
                                epoch_ns = ns - (self.sim.time_s() * 1e9) as i64;
                                batcher.epoch_ns = epoch_ns;
                            }
                            clock_ns = Some(ns);
                        }
                        Command::Pause(p) => {
                            if p && paused_since.is_none() {
                                paused_since = Some(Instant::now());
                            } else if !p && let Some(since) = paused_since.take() {
                                let d = since.elapsed();
                                anchor_wall += d;
                                if mode == TimeMode::Realtime {
                                    epoch_ns += d.as_nanos() as i64;
                                } else if mode == TimeMode::External
                                    && let Some(c) = clock_ns
                                {
                                    epoch_ns = c - (self.sim.time_s() * 1e9) as i64;
                                }
                                batcher.epoch_ns = epoch_ns;
                            }
                            self.stats.lock().expect("stats lock").paused = paused_since.is_some();
                        }
                        Command::Reset => {
                            batcher.flush();
                            epoch_ns = match mode {
                                TimeMode::Realtime => unix_now_ns(),
                                TimeMode::Fast => epoch_ns + (self.sim.time_s() * 1e9) as i64,
                                TimeMode::External => {
                                    clock_ns.unwrap_or(epoch_ns + (self.sim.time_s() * 1e9) as i64)
                                }
                            };
                            self.sim.reset();
                            last_inputs = None;
                            anchor_wall = Instant::now();
                            anchor_sim = self.sim.time_s();
                            next_energy_t = self.sim.time_s();
                            let out = std::mem::take(&mut batcher.out);
                            batcher = Batcher::new(&self.model, fs, &self.settings, epoch_ns);
                            batcher.out = out;
                        }
                        Command::Reconfigure(cfg) => {
                            match self.sim.reconfigure(&cfg).and_then(|_| Model::new(&cfg)) {
                                Ok(model) => {
                                    batcher.flush();
                                    self.model = model;
                                    let new_fs = self.sim.sample_rate_hz();
                                    if new_fs != fs {
                                        // Keep the wall anchor consistent with the simulated time.
                                        anchor_wall = Instant::now();
                                        anchor_sim = self.sim.time_s();
                                        fs = new_fs;
                                    }
                                    let out = std::mem::take(&mut batcher.out);
                                    batcher =
                                        Batcher::new(&self.model, fs, &self.settings, epoch_ns);
                                    batcher.out = out;
                                }
                                Err(e) => {
                                    let _ = self.send(Output::Warning(format!(
                                        "reconfiguration refused by the engine: {e}"
                                    )));
                                }
                            }
                        }
                        Command::Settings(s) => {
                            batcher.flush();
                            self.settings.vibration_batch_s = s.vibration_batch_s;
                            self.settings.mesh_force_rate_hz = s.mesh_force_rate_hz;
                            self.settings.mesh_force_batch_s = s.mesh_force_batch_s;
                            self.settings.energy_rate_hz = s.energy_rate_hz;
                            self.settings.joint_state_rate_hz = s.joint_state_rate_hz;
                            self.settings.features_window_s = s.features_window_s;
                            self.settings.chunk_s = s.chunk_s;
                            self.settings.max_lag_s = s.max_lag_s;
                            self.settings.frame_id = s.frame_id.clone();
                            let out = std::mem::take(&mut batcher.out);
                            batcher = Batcher::new(&self.model, fs, &self.settings, epoch_ns);
                            batcher.out = out;
                        }
                    }
                }
                for o in std::mem::take(&mut batcher.out) {
                    if !self.send(o) {
                        break 'outer;
                    }
                }
                continue 'outer;
            }

            // 3. Compute one chunk.
            let inputs = self.targets.get();
            if last_inputs != Some(inputs) {
                last_inputs = Some(inputs);
                if let Err(e) = self.sim.set_inputs(inputs) {
                    // The node checks inputs first; this only happens when a reconfiguration
                    // tightened the engine's limits under a target already accepted.
                    let _ = self.send(Output::Warning(format!(
                        "engine refused the inputs ({e}); keeping its previous target"
                    )));
                }
            }
            let t0 = Instant::now();
            let result = self.sim.advance(chunk_n, &mut batcher);
            let compute = t0.elapsed().as_secs_f64();
            if let Err(e) = result {
                batcher.flush();
                let text = e.to_string();
                {
                    let mut st = self.stats.lock().expect("stats lock");
                    st.solver_failures += 1;
                    st.last_solver_error = text.clone();
                }
                let _ = self.send(Output::Warning(format!(
                    "solver failure ({text}); the simulation was reset to its initial state"
                )));
                epoch_ns = batcher.stamp_ns(self.sim.time_s());
                self.sim.reset();
                last_inputs = None;
                anchor_wall = Instant::now();
                anchor_sim = self.sim.time_s();
                next_energy_t = self.sim.time_s();
                let out = std::mem::take(&mut batcher.out);
                batcher = Batcher::new(&self.model, fs, &self.settings, epoch_ns);
                batcher.out = out;
            }
            let t = self.sim.time_s();
            if t + 0.5 / fs >= next_energy_t {
                let e = self.sim.energies();
                let finite = e
                    .kinetic_energy_j
                    .iter()
                    .chain(&e.support_strain_energy_j)
                    .chain(&e.mesh_strain_energy_j)
                    .all(|x| x.is_finite());
                if finite {
                    let ns = batcher.stamp_ns(t);
                    batcher.out.push(Output::Energies(Energies {
                        header: batcher.header(ns),
                        body_names: e.body_names,
                        kinetic_energy_j: e.kinetic_energy_j,
                        support_names: e.support_names,
                        support_strain_energy_j: e.support_strain_energy_j,
                        mesh_names: e.mesh_names,
                        mesh_strain_energy_j: e.mesh_strain_energy_j,
                    }));
                } else {
                    batcher.nonfinite += 1;
                }
                next_energy_t = t + 1.0 / self.settings.energy_rate_hz;
            }
            let stamp_ns = batcher.stamp_ns(t);
            if mode == TimeMode::Fast {
                batcher.out.push(Output::Clock(Clock {
                    clock: Time::from_nanos(stamp_ns),
                }));
            }
            {
                let mut st = self.stats.lock().expect("stats lock");
                st.sim_time_s = t;
                st.samples_total += chunk_n as u64;
                st.sample_rate_hz = fs;
                st.stamp_ns = stamp_ns;
                st.compute_s += compute;
                st.nonfinite_batches += std::mem::take(&mut batcher.nonfinite);
                st.inputs_in_force = Some(self.sim.inputs_in_force());
                if mode == TimeMode::Realtime {
                    let due = anchor_wall + Duration::from_secs_f64((t - anchor_sim).max(0.0));
                    st.lag_s = Instant::now().saturating_duration_since(due).as_secs_f64();
                }
            }
            for o in std::mem::take(&mut batcher.out) {
                if !self.send(o) {
                    break 'outer;
                }
            }
        }
        self.finished.store(true, Ordering::SeqCst);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::mpsc;

    fn start(
        mode: TimeMode,
    ) -> (
        mpsc::Sender<Command>,
        mpsc::Receiver<Output>,
        Arc<Mutex<Stats>>,
        std::thread::JoinHandle<()>,
    ) {
        let cfg = GearboxConfig::embedded_default();
        let model = Model::new(&cfg).unwrap();
        let sim = Simulation::new(model.clone());
        let settings = NodeSettings {
            time_mode: mode,
            ..NodeSettings::default()
        };
        let (ctx, crx) = mpsc::channel();
        let (otx, orx) = mpsc::sync_channel(100_000);
        let stats = Arc::new(Mutex::new(Stats::default()));
        let p = PhysicsThread {
            sim,
            model,
            settings,
            targets: Arc::new(Targets::new(942.5, 9840.0)),
            commands: crx,
            outputs: otx,
            stats: stats.clone(),
            finished: Arc::new(AtomicBool::new(false)),
        };
        let h = p.spawn().unwrap();
        (ctx, orx, stats, h)
    }

    #[test]
    fn fast_mode_batches_are_contiguous_and_clock_advances() {
        let (ctx, orx, stats, h) = start(TimeMode::Fast);
        let mut next_vib: Option<u64> = None;
        let mut next_mesh: Option<u64> = None;
        let mut vib_batches = 0;
        let mut last_clock = -1i64;
        let deadline = Instant::now() + Duration::from_secs(60);
        while vib_batches < 10 && Instant::now() < deadline {
            match orx
                .recv_timeout(Duration::from_secs(30))
                .expect("output within 30 s")
            {
                Output::Vibration(v) => {
                    assert_eq!(
                        v.first_sample_index,
                        next_vib.unwrap_or(v.first_sample_index),
                        "vibration gap"
                    );
                    next_vib = Some(v.first_sample_index + v.samples_per_channel as u64);
                    assert_eq!(
                        v.data.len(),
                        v.samples_per_channel as usize * v.channel_names.len()
                    );
                    assert!(v.data.iter().all(|x| x.is_finite()));
                    vib_batches += 1;
                }
                Output::MeshForces(m) => {
                    assert_eq!(
                        m.first_sample_index,
                        next_mesh.unwrap_or(m.first_sample_index),
                        "mesh-force gap"
                    );
                    next_mesh = Some(m.first_sample_index + m.samples_per_mesh as u64);
                    assert_eq!(
                        m.force_n.len(),
                        m.samples_per_mesh as usize * m.mesh_names.len()
                    );
                }
                Output::Clock(c) => {
                    assert!(c.clock.to_nanos() > last_clock);
                    last_clock = c.clock.to_nanos();
                }
                _ => {}
            }
        }
        assert_eq!(vib_batches, 10);
        ctx.send(Command::Reset).unwrap();
        ctx.send(Command::Shutdown).unwrap();
        h.join().unwrap();
        assert!(stats.lock().unwrap().samples_total > 0);
    }

    #[test]
    fn external_mode_waits_for_the_clock() {
        let (ctx, orx, _stats, h) = start(TimeMode::External);
        std::thread::sleep(Duration::from_millis(300));
        assert!(
            orx.try_iter().all(|o| !matches!(o, Output::Vibration(_))),
            "no data without a clock"
        );
        ctx.send(Command::Clock(1_000_000_000)).unwrap();
        ctx.send(Command::Clock(1_100_000_000)).unwrap();
        let mut got = 0.0;
        let deadline = Instant::now() + Duration::from_secs(60);
        let mut settle: Option<Instant> = None;
        while Instant::now() < deadline
            && settle.is_none_or(|t| t.elapsed() < Duration::from_millis(500))
        {
            if let Ok(Output::Vibration(v)) = orx.recv_timeout(Duration::from_millis(100)) {
                assert!(v.header.stamp.to_nanos() >= 1_000_000_000);
                got += v.samples_per_channel as f64 / v.sample_rate_hz;
            }
            if got >= 0.095 && settle.is_none() {
                settle = Some(Instant::now());
            }
        }
        assert!(
            got > 0.05 && got <= 0.1 + 1e-9,
            "followed the clock: {got} s simulated"
        );
        ctx.send(Command::Shutdown).unwrap();
        h.join().unwrap();
    }

    /// The fault state is sent at start, again when a run-time reconfiguration adds a fault
    /// (what a `gearbox.faults` parameter set does) and when that fault reaches its onset; a
    /// features window of the default accelerometers gives finite indicators.
    #[test]
    fn fault_state_follows_changes_and_features_are_finite() {
        let (ctx, orx, _stats, h) = start(TimeMode::Fast);
        let mut states: Vec<FaultState> = Vec::new();
        let mut features: Option<ConditionFeatures> = None;
        let mut reconfigured = false;
        let deadline = Instant::now() + Duration::from_secs(120);
        while (states.len() < 3 || features.is_none()) && Instant::now() < deadline {
            match orx.recv_timeout(Duration::from_secs(60)).expect("output") {
                Output::FaultState(f) => states.push(f),
                Output::Features(w) => {
                    features = Some(features_message(&w).expect("finite features"));
                }
                Output::Clock(_) if !reconfigured => {
                    let mut c = GearboxConfig::embedded_default();
                    c.set_path(
                        "faults",
                        "[{kind: tooth_crack, member: sun, tooth: 3, severity: 0.5, onset_s: 0.1}]",
                    )
                    .unwrap();
                    ctx.send(Command::Reconfigure(Box::new(c))).unwrap();
                    reconfigured = true;
                }
                _ => {}
            }
        }
        ctx.send(Command::Shutdown).unwrap();
        h.join().unwrap();
        assert!(states.len() >= 3, "{} fault states", states.len());
        assert!(states[0].faults.is_empty());
        let f = &states[1].faults[0];
        assert_eq!(
            (f.name.as_str(), f.tooth, f.active),
            ("tooth_crack@sun#3", 3, false)
        );
        let f = &states[2].faults[0];
        assert!(f.active && f.current_severity == 0.5 && states[2].sim_time_s >= 0.1);
        let m = features.expect("a features window");
        assert_eq!(m.channel_names, ["acc_planet1", "acc_top"]);
        assert_eq!(m.members.len(), 3);
        assert_eq!(m.fm4.len(), 2 * m.members.len());
        assert_eq!(
            m.mesh_harmonic_amplitudes.len(),
            2 * m.mesh_harmonics as usize
        );
        assert!(
            (m.mesh_frequency_hz - 7200.0).abs() < 1.0,
            "{}",
            m.mesh_frequency_hz
        );
        assert!((m.window_s - 1.0).abs() < 1e-9);
    }
}
