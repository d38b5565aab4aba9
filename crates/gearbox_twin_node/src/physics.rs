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

use gearbox_twin_core::config::GearboxConfig;
use gearbox_twin_core::messages::builtin_interfaces::Time;
use gearbox_twin_core::messages::gearbox_twin_msgs::{
    Energies, FaultState, LoadSharing, MeshForceBatch, VibrationBatch,
};
use gearbox_twin_core::messages::rosgraph_msgs::Clock;
use gearbox_twin_core::messages::sensor_msgs::JointState;
use gearbox_twin_core::model::Model;
use gearbox_twin_core::recording::batch::{BatchMessage, BatchSettings};
use gearbox_twin_core::recording::ground_truth::{FaultStateTracker, FeatureWindow};
use gearbox_twin_core::simulation::{Inputs, Simulation};
use gearbox_twin_core::solver::EventStats;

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
    /// Longest wall time of one chunk's computation since the last diagnostics read [s].
    pub max_chunk_compute_s: f64,
    /// Latest wake-up of the physics thread after its deadline, since the last read [s].
    pub max_wake_late_s: f64,
    /// Longest run-queue wait of the physics thread within one chunk (runnable but not
    /// running: CPU contention or a stolen virtual CPU), since the last read [s]; from
    /// `/proc/thread-self/schedstat`, 0 where that does not exist.
    pub max_runqueue_wait_s: f64,
    /// Largest delay of a publication past its release time on the publishing side, since
    /// the last read [s].
    pub max_release_delay_s: f64,
    /// The lead in force (`realtime.lead_s`; 0 outside realtime mode) [s].
    pub lead_s: f64,
    /// The solver's counters since the simulation (re)started.
    pub event_stats: EventStats,
    /// Right-hand-side evaluations of one plain step of the method in force.
    pub rhs_per_step: usize,
    /// Simulated length of one chunk of the physics thread [s].
    pub chunk_s: f64,
}

impl Stats {
    /// Restart the "since the last diagnostics read" maxima.
    pub fn restart_maxima(&mut self) {
        self.max_lag_s = self.lag_s;
        self.max_chunk_compute_s = 0.0;
        self.max_wake_late_s = 0.0;
        self.max_runqueue_wait_s = 0.0;
        self.max_release_delay_s = 0.0;
    }
}

/// One message for the publishing side and the wall-clock instant before which it must not be
/// published (realtime mode: the wall time of the end of the data it carries, so that data
/// computed ahead by `realtime.lead_s` never reaches subscribers before it has happened).
#[derive(Debug)]
pub struct Release {
    /// Publish no earlier than this (None: at once).
    pub at: Option<Instant>,
    /// The message.
    pub output: Output,
}

/// Run-queue wait of the calling thread from `/proc/thread-self/schedstat` (its second
/// field, nanoseconds spent runnable but not running).
struct RunqueueClock {
    file: Option<std::fs::File>,
    buf: [u8; 96],
}

impl RunqueueClock {
    /// Opens the calling thread's schedstat (None on kernels without it).
    fn for_this_thread() -> RunqueueClock {
        RunqueueClock {
            file: std::fs::File::open("/proc/thread-self/schedstat").ok(),
            buf: [0; 96],
        }
    }

    /// Total run-queue wait so far [s], or None.
    fn wait_s(&mut self) -> Option<f64> {
        use std::os::unix::fs::FileExt;
        let f = self.file.as_ref()?;
        let n = f.read_at(&mut self.buf, 0).ok()?;
        let text = std::str::from_utf8(&self.buf[..n]).ok()?;
        let ns: u64 = text.split_whitespace().nth(1)?.parse().ok()?;
        Some(ns as f64 * 1e-9)
    }
}

fn unix_now_ns() -> i64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map(|d| d.as_nanos() as i64)
        .unwrap_or(0)
}

impl From<BatchMessage> for Output {
    fn from(m: BatchMessage) -> Output {
        match m {
            BatchMessage::Vibration(v) => Output::Vibration(v),
            BatchMessage::MeshForces(m) => Output::MeshForces(m),
            BatchMessage::LoadSharing(l) => Output::LoadSharing(l),
            BatchMessage::Energies(e) => Output::Energies(e),
            BatchMessage::JointState(j) => Output::JointState(j),
            BatchMessage::Features(w) => Output::Features(w),
        }
    }
}

/// The node's publication settings as the shared batcher's settings.
fn batch_settings(s: &NodeSettings) -> BatchSettings {
    BatchSettings {
        frame_id: s.frame_id.clone(),
        vibration_batch_s: s.vibration_batch_s,
        mesh_force_rate_hz: s.mesh_force_rate_hz,
        mesh_force_batch_s: s.mesh_force_batch_s,
        joint_state_rate_hz: s.joint_state_rate_hz,
        energy_rate_hz: s.energy_rate_hz,
        features_window_s: s.features_window_s,
    }
}

/// The node's batcher (shared with the offline recorder: `recording::batch`).
type Batcher = gearbox_twin_core::recording::batch::Batcher<Output>;

/// Everything the physics thread needs.
pub struct PhysicsThread {
    pub sim: Simulation,
    pub model: Arc<Model>,
    pub settings: NodeSettings,
    pub targets: Arc<Targets>,
    pub commands: Receiver<Command>,
    pub outputs: SyncSender<Release>,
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

    /// Hands `o` to the publishing side at once (logs, warnings).
    fn send(&self, o: Output) -> bool {
        self.send_at(None, o)
    }

    /// Hands `o` to the publishing side, to be published no earlier than `at`.
    fn send_at(&self, at: Option<Instant>, output: Output) -> bool {
        let r = Release { at, output };
        if self.settings.time_mode == TimeMode::Fast {
            // Simulated time is free in fast mode: wait for the publisher instead of dropping.
            return self.outputs.send(r).is_ok();
        }
        match self.outputs.try_send(r) {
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
        let mut batcher = Batcher::new(&self.model, fs, &batch_settings(&self.settings), epoch_ns);
        let mut anchor_wall = Instant::now();
        let mut anchor_sim = self.sim.time_s();
        let mut paused_since: Option<Instant> = None;
        let mut lagging = false;
        let mut next_energy_t = self.sim.time_s();
        let mut last_inputs: Option<Inputs> = None;
        let mut faults = FaultStateTracker::default();
        let mut runqueue = RunqueueClock::for_this_thread();
        let mut last_runqueue_s = runqueue.wait_s();
        // Wall-clock instant at which simulated time `t` is real (realtime mode only).
        let wall_of = |anchor_wall: Instant, anchor_sim: f64, t: f64| {
            (mode == TimeMode::Realtime)
                .then(|| anchor_wall + Duration::from_secs_f64((t - anchor_sim).max(0.0)))
        };

        'outer: loop {
            // 0. Ground truth: republish the fault state whenever it changed (start, a
            // reconfiguration or reset, an onset, the end of a ramp).
            if let Some(msg) = faults.changed(&self.sim.fault_state(), |t| {
                batcher.header(batcher.stamp_ns(t))
            }) {
                // never dropped (ground truth): a blocking send, the publisher drains it; in
                // realtime mode it is released when its time has come, like the data
                let at = wall_of(anchor_wall, anchor_sim, self.sim.time_s());
                let release = Release {
                    at,
                    output: Output::FaultState(msg),
                };
                if self.outputs.send(release).is_err() {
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
                            // A chunk is computed `lead_s` before its end is real; its data
                            // is released (published) when it is.
                            let lead = self.settings.lead_s;
                            let due = anchor_wall
                                + Duration::from_secs_f64(
                                    (self.sim.time_s() + chunk_dt - anchor_sim - lead).max(0.0),
                                );
                            let now = Instant::now();
                            if now < due {
                                Some(due - now)
                            } else {
                                // behind real time: how late the chunk's data is
                                let lag = (now - due).as_secs_f64() - lead;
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
                    let deadline = Instant::now() + w;
                    match self.commands.recv_timeout(w) {
                        Ok(c) => pending.push(c),
                        Err(RecvTimeoutError::Timeout) => {
                            let late = Instant::now()
                                .saturating_duration_since(deadline)
                                .as_secs_f64();
                            let mut st = self.stats.lock().expect("stats lock");
                            st.max_wake_late_s = st.max_wake_late_s.max(late);
                            drop(st);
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
                            batcher = Batcher::new(
                                &self.model,
                                fs,
                                &batch_settings(&self.settings),
                                epoch_ns,
                            );
                            batcher.out = out;
                        }
                        Command::Reconfigure(cfg) => {
                            let built = (*cfg).validated().and_then(|cfg| {
                                self.sim.reconfigure(&cfg)?;
                                Ok(self.sim.model().clone())
                            });
                            match built {
                                Ok(model) => {
                                    batcher.flush();
                                    self.model = Arc::new(model);
                                    let new_fs = self.sim.sample_rate_hz();
                                    if new_fs != fs {
                                        // Keep the wall anchor consistent with the simulated time.
                                        anchor_wall = Instant::now();
                                        anchor_sim = self.sim.time_s();
                                        fs = new_fs;
                                    }
                                    let out = std::mem::take(&mut batcher.out);
                                    batcher = Batcher::new(
                                        &self.model,
                                        fs,
                                        &batch_settings(&self.settings),
                                        epoch_ns,
                                    );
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
                            self.settings.lead_s = s.lead_s;
                            self.settings.frame_id = s.frame_id.clone();
                            let out = std::mem::take(&mut batcher.out);
                            batcher = Batcher::new(
                                &self.model,
                                fs,
                                &batch_settings(&self.settings),
                                epoch_ns,
                            );
                            batcher.out = out;
                        }
                    }
                }
                let at = wall_of(anchor_wall, anchor_sim, self.sim.time_s());
                for o in std::mem::take(&mut batcher.out) {
                    if !self.send_at(at, o) {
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
            let runqueue_now = runqueue.wait_s();
            let runqueue_wait = match (last_runqueue_s, runqueue_now) {
                (Some(a), Some(b)) => b - a,
                _ => 0.0,
            };
            last_runqueue_s = runqueue_now;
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
                batcher = Batcher::new(&self.model, fs, &batch_settings(&self.settings), epoch_ns);
                batcher.out = out;
            }
            let t = self.sim.time_s();
            if t + 0.5 / fs >= next_energy_t {
                batcher.push_energies(t, self.sim.energies());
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
                st.max_chunk_compute_s = st.max_chunk_compute_s.max(compute);
                st.lead_s = if mode == TimeMode::Realtime {
                    self.settings.lead_s
                } else {
                    0.0
                };
                st.max_runqueue_wait_s = st.max_runqueue_wait_s.max(runqueue_wait);
                st.nonfinite_batches += std::mem::take(&mut batcher.nonfinite);
                st.inputs_in_force = Some(self.sim.inputs_in_force());
                st.event_stats = self.sim.event_stats();
                st.rhs_per_step = self.sim.tableau().evaluations_per_step();
                st.chunk_s = chunk_n as f64 / fs;
                if let Some(due) = wall_of(anchor_wall, anchor_sim, t) {
                    // negative while ahead of real time by up to the lead
                    let now = Instant::now();
                    st.lag_s = if now >= due {
                        (now - due).as_secs_f64()
                    } else {
                        -(due - now).as_secs_f64()
                    };
                }
            }
            let at = wall_of(anchor_wall, anchor_sim, t);
            for o in std::mem::take(&mut batcher.out) {
                if !self.send_at(at, o) {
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
        mpsc::Receiver<Release>,
        Arc<Mutex<Stats>>,
        std::thread::JoinHandle<()>,
    ) {
        let cfg = GearboxConfig::embedded_default();
        let model = Model::from_config(&cfg).unwrap();
        let sim = Simulation::new(model.clone());
        let settings = NodeSettings {
            time_mode: mode,
            lead_s: 0.05,
            ..NodeSettings::default()
        };
        let (ctx, crx) = mpsc::channel();
        let (otx, orx) = mpsc::sync_channel(100_000);
        let stats = Arc::new(Mutex::new(Stats::default()));
        let p = PhysicsThread {
            sim,
            model: Arc::new(model),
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
                .map(|r| r.output)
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

    /// Realtime mode with a lead (`realtime.lead_s` = 0.05 s): batches reach the publishing
    /// side before they have happened, each with the release instant of its data's end, and
    /// those instants advance exactly as the stamps do (wall clock = simulated time).
    #[test]
    fn realtime_lead_computes_ahead_and_releases_at_the_data_time() {
        let (ctx, orx, _stats, h) = start(TimeMode::Realtime);
        let mut batches: Vec<(Instant, Instant, i64, u32)> = Vec::new();
        let deadline = Instant::now() + Duration::from_secs(60);
        while batches.len() < 10 && Instant::now() < deadline {
            let r = orx.recv_timeout(Duration::from_secs(30)).expect("output");
            if let Output::Vibration(v) = r.output {
                let at = r.at.expect("realtime data carries a release instant");
                let stamp = v.header.stamp.to_nanos();
                batches.push((Instant::now(), at, stamp, v.samples_per_channel));
            }
        }
        ctx.send(Command::Shutdown).unwrap();
        h.join().unwrap();
        assert_eq!(batches.len(), 10);
        // computed ahead: received before the release instant (all but a stalled one or two)
        let ahead = batches.iter().filter(|b| b.0 < b.1).count();
        assert!(
            ahead >= 8,
            "only {ahead} of 10 batches arrived before their release"
        );
        let (_, at0, stamp0, _) = batches[0];
        for &(_, at, stamp, n) in &batches[1..] {
            let wall = (at - at0).as_secs_f64();
            let sim = (stamp - stamp0) as f64 * 1e-9;
            // release is the end of the chunk that completed the batch: within one chunk
            // (5 ms) of the batch's own end
            assert!(
                (wall - sim).abs() <= 0.0051,
                "release advanced {wall} s while stamps advanced {sim} s ({n} samples)"
            );
        }
    }

    #[test]
    fn external_mode_waits_for_the_clock() {
        let (ctx, orx, _stats, h) = start(TimeMode::External);
        std::thread::sleep(Duration::from_millis(300));
        assert!(
            orx.try_iter()
                .all(|r| !matches!(r.output, Output::Vibration(_))),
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
            if let Ok(Output::Vibration(v)) = orx
                .recv_timeout(Duration::from_millis(100))
                .map(|r| r.output)
            {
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
        use gearbox_twin_core::messages::gearbox_twin_msgs::ConditionFeatures;
        let (ctx, orx, _stats, h) = start(TimeMode::Fast);
        let mut states: Vec<FaultState> = Vec::new();
        let mut features: Option<ConditionFeatures> = None;
        let mut reconfigured = false;
        let deadline = Instant::now() + Duration::from_secs(120);
        while (states.len() < 3 || features.is_none()) && Instant::now() < deadline {
            match orx
                .recv_timeout(Duration::from_secs(60))
                .expect("output")
                .output
            {
                Output::FaultState(f) => states.push(f),
                Output::Features(w) => {
                    features = Some(w.message().expect("finite features"));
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
