//! `/diagnostics`: once a second, four statuses of the node — timing (pace, lag, the budget
//! and why it is behind real time), solver, inputs and configuration — from the physics
//! thread's [`Stats`] and the counters of the input and parameter sides.

use std::sync::Mutex;
use std::time::{Duration, Instant};

use ros2_client::Publisher;

use gearbox_twin_core::messages::builtin_interfaces::Time;
use gearbox_twin_core::messages::diagnostic_msgs::{DiagnosticArray, DiagnosticStatus, KeyValue};
use gearbox_twin_core::messages::std_msgs::Header;
use gearbox_twin_core::solver::EventStats;

use super::Tasks;
use super::inputs::InputState;
use super::parameters::ConfigState;
use crate::budget::{BudgetWindow, SolverWork, diagnose};
use crate::params::TimeMode;
use crate::physics::Stats;

fn kv(key: &str, value: impl ToString) -> KeyValue {
    KeyValue {
        key: key.to_string(),
        value: value.to_string(),
    }
}

/// A gauge with four decimals, `n/a` when it is not finite.
fn f(x: f64) -> String {
    if x.is_finite() {
        format!("{x:.4}")
    } else {
        "n/a".into()
    }
}

/// The rates of one diagnostics window.
#[derive(Debug, Clone, Copy)]
pub(super) struct Rates {
    /// Simulated seconds per wall second.
    pub(super) rtf: f64,
    /// Compute seconds of the physics thread per wall second.
    pub(super) load: f64,
    /// The budget measurements of the window (none before the second report).
    pub(super) budget: Option<BudgetWindow>,
}

/// The readings at the end of the previous diagnostics window.
#[derive(Debug, Default)]
pub(super) struct Window {
    last: Option<(Instant, u64, f64, EventStats)>,
}

impl Window {
    /// The rates since the previous reading (NaN and no budget at the first), and `st` at
    /// `now` as the next window's start.
    pub(super) fn rates(&mut self, now: Instant, st: &Stats) -> Rates {
        let rates = match &self.last {
            Some((t, samples, compute, events)) if st.sample_rate_hz > 0.0 => {
                let dt = now.duration_since(*t).as_secs_f64();
                let n = st.samples_total - samples;
                let sim_s = n as f64 / st.sample_rate_hz;
                let rtf = sim_s / dt;
                let load = (st.compute_s - compute) / dt;
                let window = BudgetWindow {
                    real_time_factor: rtf,
                    compute_s_per_sim_s: if sim_s > 0.0 {
                        (st.compute_s - compute) / sim_s
                    } else {
                        f64::NAN
                    },
                    work: SolverWork::between(events, &st.event_stats, n, st.rhs_per_step),
                    max_runqueue_wait_s: st.max_runqueue_wait_s,
                    chunk_s: st.chunk_s,
                };
                Rates {
                    rtf,
                    load,
                    budget: Some(window),
                }
            }
            _ => Rates {
                rtf: f64::NAN,
                load: f64::NAN,
                budget: None,
            },
        };
        self.last = Some((now, st.samples_total, st.compute_s, st.event_stats));
        rates
    }
}

/// Publishes the diagnostics once a second (the first after one second).
pub(super) async fn diagnostics_loop(t: &Tasks<'_>, publisher: &Publisher<DiagnosticArray>) {
    let mut tick = tokio::time::interval(Duration::from_secs(1));
    tick.tick().await;
    let mut window = Window::default();
    loop {
        tick.tick().await;
        let now = Instant::now();
        let st = {
            let mut g = t.stats.lock().expect("stats lock");
            let copy = g.clone();
            g.restart_maxima();
            copy
        };
        let rates = window.rates(now, &st);
        // a flood ends without further messages too
        let max_rate = t.input_limits(0).max_rate;
        t.input_state
            .lock()
            .expect("input lock")
            .roll_window(now, max_rate, t.log);
        let msg = diagnostics(t.fq_name, t.mode, &st, rates, t.input_state, t.config_state);
        if let Err(e) = publisher.publish(msg) {
            t.log.warn(&format!("diagnostics publish failed: {e:?}"));
        }
    }
}

/// The diagnostics of the node `fq_name` for one window.
pub(super) fn diagnostics(
    fq_name: &str,
    mode: TimeMode,
    st: &Stats,
    rates: Rates,
    inputs: &Mutex<InputState>,
    config: &Mutex<ConfigState>,
) -> DiagnosticArray {
    let stamp = if mode == TimeMode::Realtime || st.stamp_ns == 0 {
        Time::from_nanos(
            std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .map(|d| d.as_nanos() as i64)
                .unwrap_or(0),
        )
    } else {
        Time::from_nanos(st.stamp_ns)
    };
    let timing = timing_status(fq_name, mode, st, &rates);
    let solver = solver_status(fq_name, st);
    let input = input_status(fq_name, st, &inputs.lock().expect("input lock"));
    let conf = config_status(fq_name, &config.lock().expect("config state lock"));
    DiagnosticArray {
        header: Header {
            stamp,
            frame_id: String::new(),
        },
        status: vec![timing, solver, input, conf],
    }
}

/// Pace, lag, the budget and why the node is behind real time (if it is).
pub(super) fn timing_status(
    fq_name: &str,
    mode: TimeMode,
    st: &Stats,
    rates: &Rates,
) -> DiagnosticStatus {
    let Rates { rtf, load, budget } = *rates;
    let cause = budget
        .as_ref()
        .filter(|_| mode == TimeMode::Realtime && !st.paused && !st.waiting_for_clock)
        .and_then(diagnose);
    let (level, message) = if st.paused {
        (DiagnosticStatus::OK, "paused".to_string())
    } else if st.waiting_for_clock {
        (DiagnosticStatus::WARN, "waiting for /clock".to_string())
    } else if let Some(cause) = &cause {
        (
            DiagnosticStatus::WARN,
            format!("behind real time (RTF {rtf:.3}): {cause}"),
        )
    } else if st.slips > 0 {
        (
            DiagnosticStatus::WARN,
            format!("{} clock slips since start", st.slips),
        )
    } else {
        (DiagnosticStatus::OK, "keeping pace".to_string())
    };
    DiagnosticStatus {
        level,
        name: format!("{fq_name}: timing"),
        message,
        hardware_id: fq_name.to_string(),
        values: vec![
            kv("time_mode", mode.name()),
            kv("real_time_factor", f(rtf)),
            kv("lag_s", f(st.lag_s)),
            kv("max_lag_s", f(st.max_lag_s)),
            kv("lead_s", f(st.lead_s)),
            kv("max_chunk_compute_s", f(st.max_chunk_compute_s)),
            kv("max_wake_late_s", f(st.max_wake_late_s)),
            kv("max_runqueue_wait_s", f(st.max_runqueue_wait_s)),
            kv("max_release_delay_s", f(st.max_release_delay_s)),
            kv("overruns", st.overruns),
            kv("slips", st.slips),
            kv("dropped_batches", st.dropped_batches),
            kv("physics_cpu_fraction", f(load)),
            kv(
                "compute_s_per_sim_s",
                f(budget.map_or(f64::NAN, |b| b.compute_s_per_sim_s)),
            ),
            kv(
                "rhs_per_sample",
                f(budget.map_or(f64::NAN, |b| b.work.rhs_per_sample)),
            ),
            kv(
                "event_step_fraction",
                f(budget.map_or(f64::NAN, |b| b.work.event_step_fraction)),
            ),
            kv("behind_cause", cause.as_deref().unwrap_or("")),
            kv("sim_time_s", f(st.sim_time_s)),
            kv("samples_total", st.samples_total),
            kv("sample_rate_hz", f(st.sample_rate_hz)),
            kv("paused", st.paused),
        ],
    }
}

/// Solver failures and batches withheld for non-finite values.
pub(super) fn solver_status(fq_name: &str, st: &Stats) -> DiagnosticStatus {
    DiagnosticStatus {
        level: if st.solver_failures > 0 || st.nonfinite_batches > 0 {
            DiagnosticStatus::ERROR
        } else {
            DiagnosticStatus::OK
        },
        name: format!("{fq_name}: solver"),
        message: if st.solver_failures > 0 {
            format!(
                "{} solver failures; last: {}",
                st.solver_failures, st.last_solver_error
            )
        } else if st.nonfinite_batches > 0 {
            format!(
                "{} batches withheld for non-finite values",
                st.nonfinite_batches
            )
        } else {
            "healthy".into()
        },
        hardware_id: fq_name.to_string(),
        values: vec![
            kv("solver_failures", st.solver_failures),
            kv("nonfinite_batches", st.nonfinite_batches),
            kv("last_error", &st.last_solver_error),
        ],
    }
}

/// The inputs in force and targeted, rejections and floods.
pub(super) fn input_status(fq_name: &str, st: &Stats, is: &InputState) -> DiagnosticStatus {
    let (in_speed, in_torque) = st
        .inputs_in_force
        .map(|i| (i.input_speed_rad_s, i.load_torque_n_m))
        .unwrap_or((f64::NAN, f64::NAN));
    let flooding = is.flooding.iter().any(|x| *x);
    let recent = is
        .last_rejected_at
        .is_some_and(|t| t.elapsed() < super::inputs::REJECTION_WARN_WINDOW);
    DiagnosticStatus {
        level: if recent || flooding {
            DiagnosticStatus::WARN
        } else {
            DiagnosticStatus::OK
        },
        name: format!("{fq_name}: inputs"),
        message: if flooding {
            "input flood".into()
        } else if recent {
            format!(
                "{} inputs rejected; last: {}",
                is.rejected, is.last_rejection
            )
        } else if is.rejected > 0 {
            format!(
                "ok ({} inputs rejected since start, none in the last {} s)",
                is.rejected,
                super::inputs::REJECTION_WARN_WINDOW.as_secs()
            )
        } else {
            "ok".into()
        },
        hardware_id: fq_name.to_string(),
        values: vec![
            kv("input_speed_rad_s", f(in_speed)),
            kv("load_torque_n_m", f(in_torque)),
            kv("target_speed_rad_s", f(is.target[0])),
            kv("target_torque_n_m", f(is.target[1])),
            kv("received_input_speed", is.received[0]),
            kv("received_load_torque", is.received[1]),
            kv("rejected_inputs", is.rejected),
            kv("unreadable_inputs", is.unreadable),
            kv("last_rejection", &is.last_rejection),
            kv("flood_events", is.flood_events),
        ],
    }
}

/// Configuration problems at start, refused parameter sets, a change over budget.
pub(super) fn config_status(fq_name: &str, cs: &ConfigState) -> DiagnosticStatus {
    DiagnosticStatus {
        level: if !cs.startup_warnings.is_empty() || cs.refused > 0 || cs.over_budget.is_some() {
            DiagnosticStatus::WARN
        } else {
            DiagnosticStatus::OK
        },
        name: format!("{fq_name}: configuration"),
        message: if let Some(w) = &cs.over_budget {
            w.clone()
        } else if let Some(w) = cs.startup_warnings.first() {
            format!(
                "{} configuration problems at start; first: {w}",
                cs.startup_warnings.len()
            )
        } else if cs.refused > 0 {
            format!(
                "{} parameter sets refused; last: {}",
                cs.refused, cs.last_refusal
            )
        } else {
            "ok".into()
        },
        hardware_id: fq_name.to_string(),
        values: vec![
            kv("startup_warnings", cs.startup_warnings.len()),
            kv("parameters_applied", cs.applied),
            kv("parameters_refused", cs.refused),
            kv("last_refusal", &cs.last_refusal),
            kv("over_budget", cs.over_budget.as_deref().unwrap_or("")),
        ],
    }
}
