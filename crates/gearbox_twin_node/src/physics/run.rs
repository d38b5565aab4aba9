//! The loop of the physics thread ([`PhysicsThread::run`]) in its stages, once per pass:
//!
//! 0. the ground truth: the fault state, whenever it changed ([`PhysicsThread::publish_fault_state`]);
//! 1. the commands already queued;
//! 2. pacing: is a chunk due, or wait for a command or the deadline
//!    ([`PhysicsThread::wait_for_chunk`]);
//! 3. the commands, when there are any ([`PhysicsThread::handle_commands`]), or else the
//!    computation of one chunk ([`PhysicsThread::compute_chunk`]).
//!
//! [`LoopState`] holds what the stages share from one pass to the next; [`Pacing`] its clocks.

use std::sync::Arc;
use std::sync::atomic::Ordering;
use std::sync::mpsc::RecvTimeoutError;
use std::time::{Duration, Instant};

use gearbox_twin_core::messages::builtin_interfaces::Time;
use gearbox_twin_core::messages::rosgraph_msgs::Clock;
use gearbox_twin_core::model::Model;
use gearbox_twin_core::recording::ground_truth::FaultStateTracker;
use gearbox_twin_core::simulation::Inputs;

use super::{
    Batcher, Command, Output, PhysicsThread, Release, RunqueueClock, batch_settings, unix_now_ns,
};
use crate::params::{NodeSettings, TimeMode};

/// The clocks of the loop: how simulated time maps onto stamps and onto the wall clock.
struct Pacing {
    /// The time mode (read-only at run time).
    mode: TimeMode,
    /// Stamp of simulated time 0 [ns]; the batcher's `epoch_ns` is kept equal to it.
    epoch_ns: i64,
    /// The latest reading of the external clock [ns] (time_mode external).
    clock_ns: Option<i64>,
    /// The forward step of the external clock before its latest one [ns]. The smaller of it
    /// and the latest is the publisher's usual step, added to the catch-up bound so that a
    /// slow publisher (1 Hz, say) is no jump (its first step is: one step tells nothing).
    clock_step_ns: i64,
    /// The latest forward step [ns].
    last_step_ns: i64,
    /// The wall-clock instant of simulated time `anchor_sim` (realtime).
    anchor_wall: Instant,
    /// The simulated time [s] at `anchor_wall`.
    anchor_sim: f64,
    /// Since when the simulation is paused (`pause` service).
    paused_since: Option<Instant>,
    /// The lag grew past one vibration batch period and has not come back below half of it
    /// (an overrun is counted once per such episode).
    lagging: bool,
}

impl Pacing {
    /// Wall-clock instant at which simulated time `t` is real (realtime mode only).
    fn wall_of(&self, t: f64) -> Option<Instant> {
        (self.mode == TimeMode::Realtime)
            .then(|| self.anchor_wall + Duration::from_secs_f64((t - self.anchor_sim).max(0.0)))
    }

    /// Anchors the wall clock: now is simulated time `sim_t`.
    fn anchor_now(&mut self, sim_t: f64) {
        self.anchor_wall = Instant::now();
        self.anchor_sim = sim_t;
    }
}

/// What the stages of the loop share from one pass to the next.
struct LoopState {
    /// The engine's sample rate in force [Hz].
    fs: f64,
    /// The clocks.
    pacing: Pacing,
    /// Samples to messages.
    batcher: Batcher,
    /// Simulated time of the next `energies` message [s].
    next_energy_t: f64,
    /// The inputs last handed to the engine.
    last_inputs: Option<Inputs>,
    /// Detects changes of the ground truth.
    faults: FaultStateTracker,
    /// The thread's run-queue wait, and its reading after the previous chunk.
    runqueue: RunqueueClock,
    last_runqueue_s: Option<f64>,
}

impl LoopState {
    /// Sets the stamp of simulated time 0, in the batcher as well.
    fn set_epoch(&mut self, epoch_ns: i64) {
        self.pacing.epoch_ns = epoch_ns;
        self.batcher.epoch_ns = epoch_ns;
    }

    /// Run-queue wait since the previous call [s] (0 without schedstat).
    fn runqueue_wait_since_last(&mut self) -> f64 {
        let now = self.runqueue.wait_s();
        let wait = match (self.last_runqueue_s, now) {
            (Some(a), Some(b)) => b - a,
            _ => 0.0,
        };
        self.last_runqueue_s = now;
        wait
    }
}

/// The outcome of the pacing stage.
enum Wake {
    /// A chunk is due: compute it.
    Due,
    /// A command arrived while waiting.
    Command(Command),
    /// Nothing to compute yet (paused, or the external clock has not advanced): start over.
    Again,
    /// The command channel closed.
    Stop,
}

/// What one computed chunk reports to [`Stats`](super::Stats).
struct ChunkReport {
    /// Samples in the chunk.
    samples: usize,
    /// Simulated time at its end [s].
    t: f64,
    /// Stamp of its end [ns].
    stamp_ns: i64,
    /// Wall time of its computation [s].
    compute_s: f64,
    /// Run-queue wait of the thread during it [s].
    runqueue_wait_s: f64,
}

impl PhysicsThread {
    /// The loop; returns on `Shutdown` or when either channel closes.
    pub fn run(mut self) {
        self.apply_fifo_priority();
        let mut st = self.loop_state();
        loop {
            // 0. Ground truth.
            if !self.publish_fault_state(&mut st) {
                break;
            }
            // 1. Commands (non-blocking here; blocking waits below also land here).
            let mut pending: Vec<Command> = self.commands.try_iter().collect();
            // 2. Decide whether a chunk is due; otherwise wait for a command or the deadline.
            let chunk_n = ((self.settings.chunk_s * st.fs).round() as usize).max(1);
            let chunk_dt = chunk_n as f64 / st.fs;
            if pending.is_empty() {
                match self.wait_for_chunk(&mut st, chunk_dt) {
                    Wake::Due => {}
                    Wake::Command(c) => pending.push(c),
                    Wake::Again => continue,
                    Wake::Stop => break,
                }
            }
            if !pending.is_empty() {
                if !self.handle_commands(&mut st, pending) {
                    break;
                }
                continue;
            }
            // 3. Compute one chunk.
            if !self.compute_chunk(&mut st, chunk_n) {
                break;
            }
        }
        self.finished.store(true, Ordering::SeqCst);
    }

    /// Puts the thread under SCHED_FIFO when `realtime.sched_fifo_priority` asks for it, and
    /// says how that went.
    fn apply_fifo_priority(&self) {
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
    }

    /// The state of the loop at its start.
    fn loop_state(&self) -> LoopState {
        let mode = self.settings.time_mode;
        let fs = self.sim.sample_rate_hz();
        let epoch_ns: i64 = match mode {
            TimeMode::Realtime => unix_now_ns() - (self.sim.time_s() * 1e9) as i64,
            TimeMode::Fast => 0,
            TimeMode::External => 0,
        };
        let batcher = Batcher::new(&self.model, fs, &batch_settings(&self.settings), epoch_ns);
        let pacing = Pacing {
            mode,
            epoch_ns,
            clock_ns: None,
            clock_step_ns: 0,
            last_step_ns: 0,
            anchor_wall: Instant::now(),
            anchor_sim: self.sim.time_s(),
            paused_since: None,
            lagging: false,
        };
        let mut runqueue = RunqueueClock::for_this_thread();
        let last_runqueue_s = runqueue.wait_s();
        LoopState {
            fs,
            pacing,
            batcher,
            next_energy_t: self.sim.time_s(),
            last_inputs: None,
            faults: FaultStateTracker::default(),
            runqueue,
            last_runqueue_s,
        }
    }

    /// Stage 0: republishes the fault state whenever it changed (start, a reconfiguration or
    /// reset, an onset, the end of a ramp). False when the publishing side is gone.
    fn publish_fault_state(&self, st: &mut LoopState) -> bool {
        let batcher = &st.batcher;
        let Some(msg) = st.faults.changed(&self.sim.fault_state(), |t| {
            batcher.header(batcher.stamp_ns(t))
        }) else {
            return true;
        };
        // never dropped (ground truth): a blocking send, the publisher drains it; in
        // realtime mode it is released when its time has come, like the data
        let at = st.pacing.wall_of(self.sim.time_s());
        let release = Release {
            at,
            output: Output::FaultState(msg),
        };
        self.outputs.send(release).is_ok()
    }

    /// Stage 2 (with no command pending): how long until the next chunk of `chunk_dt`
    /// simulated seconds is due, and the wait for it, which a command cuts short.
    fn wait_for_chunk(&self, st: &mut LoopState, chunk_dt: f64) -> Wake {
        let wait: Option<Duration> = if st.pacing.paused_since.is_some() {
            Some(Duration::from_millis(100))
        } else {
            match st.pacing.mode {
                TimeMode::Realtime => self.realtime_wait(st, chunk_dt),
                TimeMode::Fast => None,
                TimeMode::External => self.external_wait(st, chunk_dt),
            }
        };
        let Some(w) = wait else {
            return Wake::Due;
        };
        let deadline = Instant::now() + w;
        match self.commands.recv_timeout(w) {
            Ok(c) => Wake::Command(c),
            Err(RecvTimeoutError::Timeout) => {
                let late = Instant::now()
                    .saturating_duration_since(deadline)
                    .as_secs_f64();
                let mut stats = self.stats.lock().expect("stats lock");
                stats.max_wake_late_s = stats.max_wake_late_s.max(late);
                drop(stats);
                if st.pacing.paused_since.is_some() || st.pacing.mode == TimeMode::External {
                    Wake::Again
                } else {
                    Wake::Due
                }
            }
            Err(RecvTimeoutError::Disconnected) => Wake::Stop,
        }
    }

    /// Realtime pacing: the wait until the next chunk is due (`None`: due now). Behind real
    /// time it measures the lag, counts overruns, and slips (re-anchors the clock) past
    /// `realtime.max_lag_s`.
    fn realtime_wait(&self, st: &mut LoopState, chunk_dt: f64) -> Option<Duration> {
        // A chunk is computed `lead_s` before its end is real; its data is released
        // (published) when it is.
        let lead = self.settings.lead_s;
        let p = &st.pacing;
        let due = p.anchor_wall
            + Duration::from_secs_f64(
                (self.sim.time_s() + chunk_dt - p.anchor_sim - lead).max(0.0),
            );
        let now = Instant::now();
        if now < due {
            return Some(due - now);
        }
        // behind real time: how late the chunk's data is
        let lag = (now - due).as_secs_f64() - lead;
        let batch_period = self.settings.vibration_batch_s;
        let mut stats = self.stats.lock().expect("stats lock");
        stats.lag_s = lag;
        stats.max_lag_s = stats.max_lag_s.max(lag);
        if lag > self.settings.max_lag_s {
            stats.slips += 1;
            drop(stats);
            let _ = self.send(Output::Warning(format!(
                "physics fell {lag:.3} s behind the wall clock (limit realtime.max_lag_s = {} s): \
                 re-anchoring; stamps jump forward, sample indices stay contiguous",
                self.settings.max_lag_s
            )));
            st.pacing.anchor_wall = now - Duration::from_secs_f64(chunk_dt);
            st.pacing.anchor_sim = self.sim.time_s();
            let epoch_ns = st.pacing.epoch_ns + (lag * 1e9) as i64;
            // a batch never spans the slip (its stamp is its first sample's)
            st.batcher.flush();
            st.set_epoch(epoch_ns);
        } else if lag > batch_period && !st.pacing.lagging {
            stats.overruns += 1;
            st.pacing.lagging = true;
        } else if lag < batch_period / 2.0 {
            st.pacing.lagging = false;
        }
        None
    }

    /// External-clock pacing: due once the clock has passed the next chunk's end; otherwise
    /// look again in 100 ms (or at the next command). When the clock is more than
    /// `realtime.max_lag_s` (plus the clock's usual step) ahead of the simulation (a clock
    /// stepped forward, or an engine slower than the clock), the catch-up is bounded the way
    /// a realtime slip is: a WARN, the epoch moved so that the next chunk ends at the clock
    /// (stamps jump forward, sample indices stay contiguous), counted in `slips`.
    fn external_wait(&self, st: &mut LoopState, chunk_dt: f64) -> Option<Duration> {
        let sim_ns = (self.sim.time_s() * 1e9) as i64;
        if let Some(c) = st.pacing.clock_ns {
            let ahead_s = (c - st.pacing.epoch_ns - sim_ns) as f64 * 1e-9;
            let usual_step = st.pacing.clock_step_ns.min(st.pacing.last_step_ns);
            let bound = self.settings.max_lag_s + usual_step as f64 * 1e-9;
            if ahead_s > bound {
                self.stats.lock().expect("stats lock").slips += 1;
                let _ = self.send(Output::Warning(format!(
                    "external /clock is {ahead_s:.3} s ahead of the simulation (limit \
                     realtime.max_lag_s = {} s): skipping ahead instead of catching up; stamps \
                     jump forward, sample indices stay contiguous",
                    self.settings.max_lag_s
                )));
                // a batch never spans the jump (its stamp is its first sample's); then
                // one chunk is due now (rounded so that it is, not one nanosecond short)
                st.batcher.flush();
                st.set_epoch(c - sim_ns - (chunk_dt * 1e9).ceil() as i64 - 1);
            }
        }
        let p = &st.pacing;
        let ready = p
            .clock_ns
            .is_some_and(|c| (c - p.epoch_ns) as f64 >= (self.sim.time_s() + chunk_dt) * 1e9);
        self.stats.lock().expect("stats lock").waiting_for_clock = p.clock_ns.is_none();
        if ready {
            None
        } else {
            Some(Duration::from_millis(100))
        }
    }

    /// `Command::Clock`: the external clock's new value. The first one anchors the epoch. A
    /// clock that steps back (a bag played again, a simulator reset) would otherwise stall the
    /// node until it passed its old value: the simulation starts a new epoch at the new clock
    /// instead, as `~/reset` does (a WARN; `first_sample_index` restarts at 1).
    fn clock(&mut self, st: &mut LoopState, ns: i64) {
        match st.pacing.clock_ns {
            None => st.set_epoch(ns - (self.sim.time_s() * 1e9) as i64),
            Some(prev) if ns < prev => {
                let _ = self.send(Output::Warning(format!(
                    "external /clock jumped back by {:.3} s: the simulation restarts from its \
                     initial state at the new clock (a new epoch: first_sample_index restarts)",
                    (prev - ns) as f64 * 1e-9
                )));
                st.batcher.flush();
                st.pacing.clock_ns = Some(ns);
                self.restart(st, ns);
            }
            Some(prev) => {
                st.pacing.clock_step_ns = st.pacing.last_step_ns;
                st.pacing.last_step_ns = ns - prev;
            }
        }
        st.pacing.clock_ns = Some(ns);
    }

    /// Stage 3a: carries out the pending commands in order, then hands over what they
    /// flushed. False on `Shutdown` (after the final flush) or when the publishing side is
    /// gone.
    fn handle_commands(&mut self, st: &mut LoopState, pending: Vec<Command>) -> bool {
        for c in pending {
            match c {
                Command::Shutdown => {
                    st.batcher.flush();
                    for o in std::mem::take(&mut st.batcher.out) {
                        self.send(o);
                    }
                    return false;
                }
                Command::Clock(ns) => self.clock(st, ns),
                Command::Pause(p) => self.pause(st, p),
                Command::Reset => self.reset(st),
                Command::Reconfigure(model) => self.reconfigure(st, *model),
                Command::Settings(s) => self.apply_settings(st, &s),
            }
        }
        let at = st.pacing.wall_of(self.sim.time_s());
        self.send_outputs(st, at)
    }

    /// `Command::Pause`: pause (`true`) or resume; a resume shifts the clocks by the pause.
    fn pause(&self, st: &mut LoopState, p: bool) {
        if p && st.pacing.paused_since.is_none() {
            st.pacing.paused_since = Some(Instant::now());
        } else if !p && let Some(since) = st.pacing.paused_since.take() {
            let d = since.elapsed();
            st.pacing.anchor_wall += d;
            let mut epoch_ns = st.pacing.epoch_ns;
            if st.pacing.mode == TimeMode::Realtime {
                epoch_ns += d.as_nanos() as i64;
            } else if st.pacing.mode == TimeMode::External
                && let Some(c) = st.pacing.clock_ns
            {
                epoch_ns = c - (self.sim.time_s() * 1e9) as i64;
            }
            st.set_epoch(epoch_ns);
        }
        self.stats.lock().expect("stats lock").paused = st.pacing.paused_since.is_some();
    }

    /// `Command::Reset`: the simulation restarts from its initial state (a new epoch); stamps
    /// never go back. In realtime mode the data already computed reaches `realtime.lead_s`
    /// beyond the wall clock, so the new epoch starts where that data ends, and its data is
    /// released when its stamps are real (not at the reset instant, which would overlap the
    /// old data by the lead). A reset while paused restarts the pause at the reset: the
    /// resume shifts the new epoch by the time paused since then only.
    fn reset(&mut self, st: &mut LoopState) {
        st.batcher.flush();
        let sim_ns = (self.sim.time_s() * 1e9) as i64;
        // the end of the data stamped so far
        let data_end_ns = st.pacing.epoch_ns + sim_ns;
        let now_ns = unix_now_ns();
        let epoch_ns = match st.pacing.mode {
            TimeMode::Realtime => now_ns.max(data_end_ns),
            TimeMode::Fast => data_end_ns,
            TimeMode::External => st.pacing.clock_ns.unwrap_or(data_end_ns).max(data_end_ns),
        };
        self.restart(st, epoch_ns);
        if st.pacing.mode == TimeMode::Realtime && epoch_ns > now_ns {
            st.pacing.anchor_wall += Duration::from_nanos((epoch_ns - now_ns) as u64);
        }
        if st.pacing.paused_since.is_some() {
            st.pacing.paused_since = Some(Instant::now());
        }
    }

    /// Restarts the simulation from its initial state, stamped from `epoch_ns` on (a reset,
    /// or the recovery from a solver failure). The batcher must have been flushed.
    fn restart(&mut self, st: &mut LoopState, epoch_ns: i64) {
        st.pacing.epoch_ns = epoch_ns;
        self.sim.reset();
        st.last_inputs = None;
        st.pacing.anchor_now(self.sim.time_s());
        st.next_energy_t = self.sim.time_s();
        self.rebuild_batcher(st);
    }

    /// `Command::Reconfigure`: the engine takes the new model (or refuses it, with a
    /// warning); a new sample rate re-anchors the wall clock. The batcher gets a clone of
    /// it (not a second build).
    fn reconfigure(&mut self, st: &mut LoopState, model: Model) {
        match self
            .sim
            .replace_model(model)
            .map(|()| self.sim.model().clone())
        {
            Ok(model) => {
                st.batcher.flush();
                self.model = Arc::new(model);
                let new_fs = self.sim.sample_rate_hz();
                if new_fs != st.fs {
                    // Keep the wall anchor consistent with the simulated time.
                    st.pacing.anchor_now(self.sim.time_s());
                    st.fs = new_fs;
                }
                self.rebuild_batcher(st);
            }
            Err(e) => {
                let _ = self.send(Output::Warning(format!(
                    "reconfiguration refused by the engine: {e}"
                )));
            }
        }
    }

    /// `Command::Settings`: the publication and pacing settings that may change at run time.
    fn apply_settings(&mut self, st: &mut LoopState, s: &NodeSettings) {
        st.batcher.flush();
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
        self.rebuild_batcher(st);
    }

    /// A new batcher for the model, sample rate, settings and epoch in force, which keeps the
    /// messages the old one had not handed over yet. The old one must have been flushed.
    fn rebuild_batcher(&self, st: &mut LoopState) {
        let out = std::mem::take(&mut st.batcher.out);
        st.batcher = Batcher::new(
            &self.model,
            st.fs,
            &batch_settings(&self.settings),
            st.pacing.epoch_ns,
        );
        st.batcher.out = out;
    }

    /// Stage 3b: computes one chunk of `chunk_n` samples at the targets in force, then
    /// hands over its messages. False when the publishing side is gone.
    fn compute_chunk(&mut self, st: &mut LoopState, chunk_n: usize) -> bool {
        self.apply_targets(st);
        let t0 = Instant::now();
        let result = self.sim.advance(chunk_n, &mut st.batcher);
        let compute_s = t0.elapsed().as_secs_f64();
        let runqueue_wait_s = st.runqueue_wait_since_last();
        if let Err(e) = result {
            self.recover_from_solver_failure(st, e.to_string());
        }
        let t = self.sim.time_s();
        if t + 0.5 / st.fs >= st.next_energy_t {
            st.batcher.push_energies(t, self.sim.energies());
            st.next_energy_t = t + 1.0 / self.settings.energy_rate_hz;
        }
        let stamp_ns = st.batcher.stamp_ns(t);
        if st.pacing.mode == TimeMode::Fast {
            st.batcher.out.push(Output::Clock(Clock {
                clock: Time::from_nanos(stamp_ns),
            }));
        }
        let report = ChunkReport {
            samples: chunk_n,
            t,
            stamp_ns,
            compute_s,
            runqueue_wait_s,
        };
        self.update_stats(st, &report);
        let at = st.pacing.wall_of(t);
        self.send_outputs(st, at)
    }

    /// Hands the input targets to the engine when they changed since the last chunk.
    fn apply_targets(&mut self, st: &mut LoopState) {
        let inputs = self.targets.get();
        if st.last_inputs != Some(inputs) {
            st.last_inputs = Some(inputs);
            if let Err(e) = self.sim.set_inputs(inputs) {
                // The node checks inputs first; this only happens when a reconfiguration
                // tightened the engine's limits under a target already accepted.
                let _ = self.send(Output::Warning(format!(
                    "engine refused the inputs ({e}); keeping its previous target"
                )));
            }
        }
    }

    /// After a failed chunk: count and report the failure, restart the simulation.
    fn recover_from_solver_failure(&mut self, st: &mut LoopState, text: String) {
        st.batcher.flush();
        {
            let mut stats = self.stats.lock().expect("stats lock");
            stats.solver_failures += 1;
            stats.last_solver_error = text.clone();
        }
        let _ = self.send(Output::Warning(format!(
            "solver failure ({text}); the simulation was reset to its initial state"
        )));
        let epoch_ns = st.batcher.stamp_ns(self.sim.time_s());
        self.restart(st, epoch_ns);
    }

    /// The gauges and counters of one computed chunk, for diagnostics.
    fn update_stats(&self, st: &mut LoopState, r: &ChunkReport) {
        let mut stats = self.stats.lock().expect("stats lock");
        stats.sim_time_s = r.t;
        stats.samples_total += r.samples as u64;
        stats.sample_rate_hz = st.fs;
        stats.stamp_ns = r.stamp_ns;
        stats.compute_s += r.compute_s;
        stats.max_chunk_compute_s = stats.max_chunk_compute_s.max(r.compute_s);
        stats.lead_s = if st.pacing.mode == TimeMode::Realtime {
            self.settings.lead_s
        } else {
            0.0
        };
        stats.max_runqueue_wait_s = stats.max_runqueue_wait_s.max(r.runqueue_wait_s);
        stats.nonfinite_batches += std::mem::take(&mut st.batcher.nonfinite);
        stats.inputs_in_force = Some(self.sim.inputs_in_force());
        stats.event_stats = self.sim.event_stats();
        stats.rhs_per_step = self.sim.tableau().evaluations_per_step();
        stats.chunk_s = r.samples as f64 / st.fs;
        if let Some(due) = st.pacing.wall_of(r.t) {
            // negative while ahead of real time by up to the lead
            let now = Instant::now();
            stats.lag_s = if now >= due {
                (now - due).as_secs_f64()
            } else {
                -(due - now).as_secs_f64()
            };
        }
    }

    /// Hands the batcher's messages to the publishing side, to be published no earlier than
    /// `at`. False when the publishing side is gone.
    fn send_outputs(&self, st: &mut LoopState, at: Option<Instant>) -> bool {
        for o in std::mem::take(&mut st.batcher.out) {
            if !self.send_at(at, o) {
                return false;
            }
        }
        true
    }
}
