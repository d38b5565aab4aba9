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
//! applies its slew limit. A reset starts a new epoch: the sample index restarts at 0, the
//! stamps never go back (the epoch starts where the data already stamped ends).
//!
//! This file holds the types the node shares with the thread; the thread's loop and its stages
//! are in `run.rs`, the tests in `tests.rs`.

use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::mpsc::{Receiver, SyncSender, TrySendError};
use std::sync::{Arc, Mutex};
use std::time::{Instant, SystemTime, UNIX_EPOCH};

use gearbox_twin_core::messages::gearbox_twin_msgs::{
    BearingForceBatch, Energies, FaultState, LoadSharing, MeshForceBatch, VibrationBatch,
};
use gearbox_twin_core::messages::rosgraph_msgs::Clock;
use gearbox_twin_core::messages::sensor_msgs::JointState;
use gearbox_twin_core::model::Model;
use gearbox_twin_core::recording::batch::{BatchMessage, BatchSettings};
use gearbox_twin_core::recording::ground_truth::FeatureWindow;
use gearbox_twin_core::simulation::{Inputs, Simulation};
use gearbox_twin_core::solver::EventStats;

use super::params::{NodeSettings, TimeMode};

mod run;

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
    /// A new engine model (its configuration validated and the model built once by the
    /// parameter handler; structural changes refused there).
    Reconfigure(Box<Model>),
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
    BearingForces(BearingForceBatch),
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
            BatchMessage::BearingForces(b) => Output::BearingForces(b),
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
}

#[cfg(test)]
mod tests;
