//! The input subscriptions (`input_speed`, `load_torque`): each message is checked against the
//! limits in force and either becomes the physics thread's target or is rejected (warned at
//! most once per second and topic, counted for diagnostics); floods are detected over 1 s
//! windows.

use std::pin::pin;
use std::sync::Mutex;
use std::time::{Duration, Instant};

use futures::StreamExt;
use ros2_client::Subscription;

use gearbox_twin_core::messages::std_msgs::Float64;

use super::{Logger, Tasks};
use crate::physics::Targets;

/// How long after the last rejected input the inputs status stays WARN (then OK again, with
/// the count since start kept in its values).
pub(super) const REJECTION_WARN_WINDOW: Duration = Duration::from_secs(10);

/// The topic names of the two inputs, by kind (0: speed, 1: torque).
pub(super) const KIND_NAMES: [&str; 2] = ["input_speed", "load_torque"];

/// Counters of the input side, for diagnostics.
#[derive(Default)]
pub(super) struct InputState {
    pub(super) rejected: u64,
    pub(super) last_rejection: String,
    /// When the last value was rejected (the inputs status warns for
    /// [`REJECTION_WARN_WINDOW`] after it).
    pub(super) last_rejected_at: Option<Instant>,
    /// Messages whose payload could not be read as a `std_msgs/Float64` (counted in
    /// `rejected` too).
    pub(super) unreadable: u64,
    pub(super) flood_events: u64,
    pub(super) received: [u64; 2],
    pub(super) window_start: Option<Instant>,
    pub(super) window_count: [u64; 2],
    pub(super) last_warn: [Option<Instant>; 2],
    pub(super) suppressed: [u64; 2],
    pub(super) flooding: [bool; 2],
    pub(super) target: [f64; 2],
}

/// What an input is checked against (the configuration in force).
#[derive(Debug, Clone, Copy)]
pub(super) struct InputLimits {
    /// The largest accepted value (`gearbox.operating.max_input_speed_rad_s` or
    /// `gearbox.operating.max_load_torque_n_m`).
    pub(super) limit: f64,
    /// `inputs.max_rate_hz`: the message rate per topic beyond which a flood is reported.
    pub(super) max_rate: f64,
}

impl InputState {
    /// Counts one message on `kind` (after closing the rate window if it is over).
    fn count_message(&mut self, kind: usize, now: Instant, max_rate: f64, log: &Logger) {
        self.received[kind] += 1;
        self.roll_window(now, max_rate, log);
        self.window_count[kind] += 1;
    }

    /// Flood detection over 1 s windows: when the window that began with the first message
    /// after the last one is over at `now`, checks the rates of both topics in it, warns when
    /// one starts to flood, and starts the next window. Called for every message and by the
    /// diagnostics every second, so that a flood state ends within two seconds of the last
    /// message of the flood, whether more messages come or not.
    pub(super) fn roll_window(&mut self, now: Instant, max_rate: f64, log: &Logger) {
        let Some(start) = self.window_start else {
            self.window_start = Some(now);
            return;
        };
        let elapsed = now.duration_since(start);
        if elapsed < Duration::from_secs(1) {
            return;
        }
        for (k, topic) in KIND_NAMES.iter().enumerate() {
            let rate = self.window_count[k] as f64 / elapsed.as_secs_f64();
            let flooding = rate > max_rate;
            if flooding && !self.flooding[k] {
                self.flood_events += 1;
                log.warn(&format!(
                    "input flood on {}: {rate:.0} messages/s (limit inputs.max_rate_hz = {max_rate}); \
                     only the latest value per physics chunk takes effect",
                    topic
                ));
            }
            self.flooding[k] = flooding;
            self.window_count[k] = 0;
        }
        self.window_start = Some(now);
    }

    /// Counts a rejected value of `kind`; warns at most once per second and topic (the rest
    /// are counted and named in the next warning).
    pub(super) fn reject(&mut self, kind: usize, problem: String, now: Instant, log: &Logger) {
        self.rejected += 1;
        self.last_rejected_at = Some(now);
        self.last_rejection = problem.clone();
        let due =
            self.last_warn[kind].is_none_or(|t| now.duration_since(t) >= Duration::from_secs(1));
        if due {
            let suppressed = std::mem::take(&mut self.suppressed[kind]);
            self.last_warn[kind] = Some(now);
            let extra = if suppressed > 0 {
                format!(" ({suppressed} more rejected since the last warning)")
            } else {
                String::new()
            };
            log.warn(&format!(
                "rejected {problem}; keeping the last good value {}{extra}",
                self.target[kind]
            ));
        } else {
            self.suppressed[kind] += 1;
        }
    }
}

/// Why `value` is not acceptable on input `kind` under `limit`, if it is not.
pub(super) fn input_problem(kind: usize, value: f64, limit: f64) -> Option<String> {
    let unit = if kind == 0 { "rad/s" } else { "N·m" };
    if !value.is_finite() {
        Some(format!("{} = {value} is not finite", KIND_NAMES[kind]))
    } else if value != 0.0 && !value.is_normal() {
        // a subnormal (|x| < 2.2e-308) is no physical speed or torque: it is what the 8
        // bytes of another type's payload (a sequence length, a string) read as
        Some(format!(
            "{} = {value:e} is subnormal (not a std_msgs/Float64 value from a real sender?)",
            KIND_NAMES[kind]
        ))
    } else if value < 0.0 {
        Some(format!("{} = {value} {unit} is negative", KIND_NAMES[kind]))
    } else if value > limit {
        let param = if kind == 0 {
            "gearbox.operating.max_input_speed_rad_s"
        } else {
            "gearbox.operating.max_load_torque_n_m"
        };
        Some(format!(
            "{} = {value} {unit} exceeds {param} = {limit}",
            KIND_NAMES[kind]
        ))
    } else {
        None
    }
}

/// One input message: counted, checked, and either made the target of the physics thread or
/// rejected.
pub(super) fn handle_input(
    kind: usize,
    value: f64,
    limits: InputLimits,
    st: &Mutex<InputState>,
    targets: &Targets,
    log: &Logger,
) {
    let now = Instant::now();
    let mut s = st.lock().expect("input lock");
    s.count_message(kind, now, limits.max_rate, log);
    match input_problem(kind, value, limits.limit) {
        None => {
            s.target[kind] = value;
            if kind == 0 {
                targets.set_speed(value);
            } else {
                targets.set_torque(value);
            }
        }
        Some(p) => s.reject(kind, p, now, log),
    }
}

/// Serves the subscription of input `kind` until its stream ends.
pub(super) async fn input_loop(t: &Tasks<'_>, sub: &Subscription<Float64>, kind: usize) {
    let mut s = pin!(sub.async_stream());
    while let Some(r) = s.next().await {
        match r {
            Ok((m, _)) => {
                let limits = t.input_limits(kind);
                handle_input(kind, m.data, limits, t.input_state, t.targets, t.log)
            }
            Err(e) => {
                // counted and rate-limited like a rejected value; the target is kept
                let now = Instant::now();
                let mut st = t.input_state.lock().expect("input lock");
                st.unreadable += 1;
                let problem = format!("unreadable {} message: {e:?}", KIND_NAMES[kind]);
                st.reject(kind, problem, now, t.log);
            }
        }
    }
}
