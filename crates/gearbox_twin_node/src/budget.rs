//! The real-time budget of the node: what one simulated second costs, why the physics thread
//! falls behind when it does, and what a parameter change is expected to cost before it takes
//! effect.
//!
//! - [`trial_cost`] runs a new configuration for a short stretch of simulated time on the
//!   calling thread, at the operating point in force, and reports its real-time factor and
//!   its solver work (right-hand-side evaluations and contact events per sample). The node
//!   runs it for every engine parameter change in `time_mode: realtime` and accepts the change
//!   with a WARN naming the expected real-time factor when that is below 1.
//! - [`diagnose`] turns one diagnostics window's measurements into the cause the node reports
//!   in `/diagnostics` when it is behind real time: the engine's own compute (with its solver
//!   work), CPU contention (run-queue waits), or neither.

use std::time::Instant;

use gearbox_twin_core::model::Model;
use gearbox_twin_core::simulation::{Inputs, NullSink, Simulation};
use gearbox_twin_core::solver::EventStats;

/// Simulated time of a [`trial_cost`] run in the node [s]: long enough for the contact
/// events of a light load to set in, short enough that a parameter set answers within
/// about a tenth of a second at rated load.
pub const TRIAL_SIM_S: f64 = 0.03;

/// Wall time after which a trial stops early and reports what it measured [s].
pub const MAX_TRIAL_WALL_S: f64 = 0.25;

/// Samples a trial advances between two looks at its wall time.
const TRIAL_CHUNK_SAMPLES: usize = 256;

/// Below this real-time factor the node reports that it is behind real time.
pub const BEHIND_RTF: f64 = 0.95;

/// What a configuration costs, from a trial run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrialCost {
    /// Simulated time over wall time of the trial (on this machine, now).
    pub real_time_factor: f64,
    /// Wall seconds of compute per simulated second (1 / `real_time_factor`).
    pub compute_s_per_sim_s: f64,
    /// Work of the solver per sample (counts, independent of the machine).
    pub work: SolverWork,
}

/// Solver work per sample over a stretch of steps (from [`EventStats`] differences).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SolverWork {
    /// Right-hand-side evaluations per sample (the plain steps' and the event handling's).
    pub rhs_per_sample: f64,
    /// Fraction of the steps that held a contact event.
    pub event_step_fraction: f64,
}

impl SolverWork {
    /// The work between two readings of the counters, over `samples` samples, for a method
    /// of `rhs_per_step` evaluations per plain step. Zero when nothing was stepped (or the
    /// counters restarted with a reset).
    pub fn between(
        before: &EventStats,
        after: &EventStats,
        samples: u64,
        rhs_per_step: usize,
    ) -> SolverWork {
        if samples == 0 || after.steps < before.steps {
            return SolverWork::default();
        }
        let steps = after.steps - before.steps;
        let extra = after.extra_rhs.saturating_sub(before.extra_rhs);
        let evented = after
            .steps_with_events
            .saturating_sub(before.steps_with_events);
        SolverWork {
            rhs_per_sample: (steps as f64 * rhs_per_step as f64 + extra as f64) / samples as f64,
            event_step_fraction: if steps > 0 {
                evented as f64 / steps as f64
            } else {
                0.0
            },
        }
    }
}

/// Runs a copy of `model` for `sim_s` of simulated time from its static start at `inputs`
/// (the operating point in force, [`Simulation::reset_at`]; the config's own when `None`)
/// and measures what it costs; a trial that takes longer than [`MAX_TRIAL_WALL_S`] stops
/// early and reports what it measured. Errors: the inputs are outside the model's limits, or
/// the simulation fails.
pub fn trial_cost(model: &Model, inputs: Option<Inputs>, sim_s: f64) -> Result<TrialCost, String> {
    let mut sim = Simulation::new(model.clone());
    if let Some(i) = inputs {
        sim.reset_at(i).map_err(|e| e.to_string())?;
    }
    let total = (sim_s * sim.sample_rate_hz()).ceil().max(1.0) as usize;
    let chunk = TRIAL_CHUNK_SAMPLES.min(total);
    let before = sim.event_stats();
    let rhs_per_step = sim.tableau().evaluations_per_step();
    let t0 = Instant::now();
    // in chunks, so that a very expensive change is measured on less simulated time and
    // the caller (the parameter service) is not held for long
    let mut n = 0;
    while n < total && (n == 0 || t0.elapsed().as_secs_f64() < MAX_TRIAL_WALL_S) {
        let k = chunk.min(total - n);
        sim.advance(k, &mut NullSink).map_err(|e| e.to_string())?;
        n += k;
    }
    let wall = t0.elapsed().as_secs_f64().max(1e-9);
    let simulated = n as f64 / sim.sample_rate_hz();
    let work = SolverWork::between(&before, &sim.event_stats(), n as u64, rhs_per_step);
    Ok(TrialCost {
        real_time_factor: simulated / wall,
        compute_s_per_sim_s: wall / simulated,
        work,
    })
}

/// One diagnostics window of the physics thread.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BudgetWindow {
    /// Simulated seconds per wall second over the window.
    pub real_time_factor: f64,
    /// Wall seconds the physics thread computed per simulated second.
    pub compute_s_per_sim_s: f64,
    /// Solver work per sample over the window.
    pub work: SolverWork,
    /// Longest run-queue wait of the physics thread within one chunk [s] (CPU contention).
    pub max_runqueue_wait_s: f64,
    /// Length of one chunk of the physics thread [s] (simulated).
    pub chunk_s: f64,
}

/// Why the node is behind real time, when it is (`None` when it keeps pace or the window
/// has no measurement).
pub fn diagnose(w: &BudgetWindow) -> Option<String> {
    if !w.real_time_factor.is_finite() || w.real_time_factor >= BEHIND_RTF {
        return None;
    }
    let work = format!(
        "{:.1} right-hand-side evaluations per sample, contact events in {:.0} % of the steps",
        w.work.rhs_per_sample,
        100.0 * w.work.event_step_fraction
    );
    Some(if w.compute_s_per_sim_s >= BEHIND_RTF {
        format!(
            "the engine needs {:.2} s of compute per simulated second (the budget is 1): {work}",
            w.compute_s_per_sim_s
        )
    } else if w.max_runqueue_wait_s >= 0.5 * w.chunk_s {
        format!(
            "CPU contention: the physics thread waited up to {:.1} ms runnable in one chunk \
             ({:.2} s of compute per simulated second would keep pace)",
            1e3 * w.max_runqueue_wait_s,
            w.compute_s_per_sim_s
        )
    } else {
        format!(
            "the physics thread computes {:.2} s per simulated second but was not running \
             enough of the time (other load or pacing): {work}",
            w.compute_s_per_sim_s
        )
    })
}

/// The WARN for a parameter change whose trial is slower than real time, if it is.
pub fn change_warning(change: &str, cost: &TrialCost) -> Option<String> {
    (cost.real_time_factor < 1.0).then(|| {
        format!(
            "{change}: expected real-time factor {:.2} ({:.2} s of compute per simulated second, \
             {:.1} right-hand-side evaluations per sample, contact events in {:.0} % of the \
             steps; a trial of up to {:.0} ms at the operating point in force): the node will fall \
             behind real time and says so in /diagnostics",
            cost.real_time_factor,
            cost.compute_s_per_sim_s,
            cost.work.rhs_per_sample,
            100.0 * cost.work.event_step_fraction,
            1e3 * TRIAL_SIM_S
        )
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use gearbox_twin_core::config::GearboxConfig;

    fn stats(steps: u64, evented: u64, extra: u64) -> EventStats {
        EventStats {
            steps,
            steps_with_events: evented,
            extra_rhs: extra,
            ..EventStats::default()
        }
    }

    #[test]
    fn solver_work_counts_plain_and_event_evaluations() {
        // 1000 steps of a 5-stage method over 1000 samples, 100 of them with events that
        // cost 2000 extra evaluations: 5 + 2 per sample, 10 % evented
        let w = SolverWork::between(&stats(0, 0, 0), &stats(1000, 100, 2000), 1000, 5);
        assert_eq!(w.rhs_per_sample, 7.0);
        assert_eq!(w.event_step_fraction, 0.1);
        // counters that went back (a reset) give no reading instead of garbage
        let w = SolverWork::between(&stats(50, 0, 0), &stats(10, 0, 0), 10, 5);
        assert_eq!(w, SolverWork::default());
    }

    #[test]
    fn the_cause_names_compute_contention_or_neither() {
        let work = SolverWork {
            rhs_per_sample: 40.0,
            event_step_fraction: 0.63,
        };
        let w = |rtf, compute, wait| BudgetWindow {
            real_time_factor: rtf,
            compute_s_per_sim_s: compute,
            work,
            max_runqueue_wait_s: wait,
            chunk_s: 0.005,
        };
        assert_eq!(diagnose(&w(1.0, 0.2, 0.0)), None);
        assert_eq!(diagnose(&w(f64::NAN, 0.2, 0.0)), None);
        let c = diagnose(&w(0.4, 2.5, 0.0)).unwrap();
        assert!(c.contains("2.50 s of compute per simulated second"), "{c}");
        assert!(c.contains("40.0 right-hand-side evaluations"), "{c}");
        assert!(c.contains("63 %"), "{c}");
        let c = diagnose(&w(0.8, 0.3, 0.004)).unwrap();
        assert!(c.starts_with("CPU contention"), "{c}");
        let c = diagnose(&w(0.8, 0.3, 0.0)).unwrap();
        assert!(c.contains("not running enough"), "{c}");
    }

    #[test]
    fn a_trial_reports_the_solver_work_of_the_configuration() {
        // counts, not seconds: the trial's evaluations per sample are the plan's, and the
        // rated load has no contact events (docs/solver.md)
        let cfg = GearboxConfig::embedded_default();
        let model = Model::from_config(&cfg).unwrap();
        let cost = trial_cost(&model, None, 0.005).unwrap();
        let sim = Simulation::new(model);
        let plain = (sim.steps_per_sample() * sim.tableau().evaluations_per_step()) as f64;
        assert!(cost.work.rhs_per_sample >= plain, "{cost:?}");
        assert_eq!(cost.work.event_step_fraction, 0.0, "{cost:?}");
        assert!(cost.real_time_factor > 0.0 && cost.real_time_factor.is_finite());
        assert!((cost.real_time_factor * cost.compute_s_per_sim_s - 1.0).abs() < 1e-9);
        // more steps per sample cost proportionally more work
        let mut heavy = cfg.clone();
        heavy.solver.substeps = 4 * sim.steps_per_sample() as u32;
        let h = trial_cost(&Model::from_config(&heavy).unwrap(), None, 0.005).unwrap();
        assert!(
            h.work.rhs_per_sample >= 3.9 * cost.work.rhs_per_sample,
            "{h:?} vs {cost:?}"
        );
        // a change that is slower than real time gets a WARN that names the expected RTF
        let slow = TrialCost {
            real_time_factor: 0.42,
            compute_s_per_sim_s: 1.0 / 0.42,
            work: h.work,
        };
        let w = change_warning("gearbox.solver.substeps = 40", &slow).unwrap();
        assert!(w.contains("expected real-time factor 0.42"), "{w}");
        assert_eq!(change_warning("x", &cost.clone_with_rtf(2.0)), None);
    }

    impl TrialCost {
        fn clone_with_rtf(&self, rtf: f64) -> TrialCost {
            TrialCost {
                real_time_factor: rtf,
                compute_s_per_sim_s: 1.0 / rtf,
                work: self.work,
            }
        }
    }
}
