//! Tests of the node's stages that compute something: input checks, the parameter events'
//! counters, the diagnostics window and statuses. (The endpoints and tasks need DDS; the
//! interop tests cover them.)

use std::sync::Mutex;
use std::time::{Duration, Instant};

use gearbox_twin_core::messages::diagnostic_msgs::DiagnosticStatus;
use gearbox_twin_core::simulation::Inputs;

use super::Logger;
use super::diagnostics::{
    Rates, Window, config_status, diagnostics, input_status, solver_status, timing_status,
};
use super::inputs::{InputLimits, InputState, REJECTION_WARN_WINDOW, handle_input, input_problem};
use super::parameters::{ConfigState, ParamEvent};
use crate::args::LogLevel;
use crate::params::TimeMode;
use crate::physics::{Stats, Targets};

/// A logger that writes nowhere.
fn quiet() -> Logger {
    Logger::new(LogLevel::Fatal, false, "test".into())
}

fn value<'a>(s: &'a DiagnosticStatus, key: &str) -> &'a str {
    &s.values
        .iter()
        .find(|kv| kv.key == key)
        .unwrap_or_else(|| panic!("no {key}"))
        .value
}

#[test]
fn input_problems_name_the_value_and_the_limit() {
    assert_eq!(input_problem(0, 10.0, 100.0), None);
    assert_eq!(input_problem(1, 0.0, 100.0), None);
    assert_eq!(
        input_problem(0, f64::NAN, 100.0).unwrap(),
        "input_speed = NaN is not finite"
    );
    assert_eq!(
        input_problem(1, -1.0, 100.0).unwrap(),
        "load_torque = -1 N·m is negative"
    );
    assert_eq!(
        input_problem(0, 150.0, 100.0).unwrap(),
        "input_speed = 150 rad/s exceeds gearbox.operating.max_input_speed_rad_s = 100"
    );
    assert_eq!(
        input_problem(1, 150.0, 100.0).unwrap(),
        "load_torque = 150 N·m exceeds gearbox.operating.max_load_torque_n_m = 100"
    );
}

#[test]
fn accepted_inputs_become_targets_and_rejected_ones_are_counted() {
    let st = Mutex::new(InputState {
        target: [1.0, 2.0],
        ..InputState::default()
    });
    let targets = Targets::new(1.0, 2.0);
    let log = quiet();
    let limits = InputLimits {
        limit: 100.0,
        max_rate: 1e6,
    };
    handle_input(0, 50.0, limits, &st, &targets, &log);
    handle_input(1, 60.0, limits, &st, &targets, &log);
    assert_eq!(
        targets.get(),
        Inputs {
            input_speed_rad_s: 50.0,
            load_torque_n_m: 60.0
        }
    );
    // three rejections in a row: the first is warned, the next two counted for the next
    // warning; the targets keep the last good values
    for v in [-1.0, 200.0, f64::INFINITY] {
        handle_input(0, v, limits, &st, &targets, &log);
    }
    let s = st.lock().unwrap();
    assert_eq!(targets.get().input_speed_rad_s, 50.0);
    assert_eq!(s.target, [50.0, 60.0]);
    assert_eq!(s.received, [4, 1]);
    assert_eq!(s.rejected, 3);
    assert_eq!(s.suppressed, [2, 0]);
    assert_eq!(s.last_rejection, "input_speed = inf is not finite");
    assert!(s.last_warn[0].is_some() && s.last_warn[1].is_none());
}

#[test]
fn a_flood_is_detected_at_the_end_of_a_one_second_window() {
    let st = Mutex::new(InputState::default());
    let targets = Targets::new(0.0, 0.0);
    let log = quiet();
    let limits = InputLimits {
        limit: 100.0,
        max_rate: 5.0,
    };
    {
        // a window that started more than a second ago and holds 20 messages
        let mut s = st.lock().unwrap();
        s.window_start = Some(Instant::now() - Duration::from_millis(1100));
        s.window_count = [20, 1];
    }
    handle_input(1, 1.0, limits, &st, &targets, &log);
    let s = st.lock().unwrap();
    assert_eq!(s.flooding, [true, false]);
    assert_eq!(s.flood_events, 1);
    // the new window holds the message that closed the old one
    assert_eq!(s.window_count, [0, 1]);
    let status = input_status("/gt", &Stats::default(), &s);
    assert_eq!(status.level, DiagnosticStatus::WARN);
    assert_eq!(status.message, "input flood");
}

/// A flood state ends with the next window that holds no flood, without any message: the
/// diagnostics close the windows every second (issue 17: it stuck until the next input).
#[test]
fn a_flood_state_ends_without_further_messages() {
    let log = quiet();
    let mut s = InputState::default();
    let t0 = Instant::now() - Duration::from_secs(10);
    s.window_start = Some(t0);
    s.window_count = [20, 0];
    // the diagnostics' tick closes the flooded window ...
    s.roll_window(t0 + Duration::from_millis(1100), 5.0, &log);
    assert_eq!((s.flooding, s.flood_events), ([true, false], 1));
    // ... a tick within the next second changes nothing ...
    s.roll_window(t0 + Duration::from_millis(1500), 5.0, &log);
    assert_eq!(s.flooding, [true, false]);
    // ... and the next one, with no message in its window, ends the flood
    s.roll_window(t0 + Duration::from_millis(2200), 5.0, &log);
    assert_eq!((s.flooding, s.flood_events), ([false, false], 1));
    let status = input_status("/gt", &Stats::default(), &s);
    assert_eq!(
        (status.level, status.message.as_str()),
        (DiagnosticStatus::OK, "ok")
    );
}

/// The inputs status warns while rejections are recent and returns to OK
/// [`REJECTION_WARN_WINDOW`] after the last one, keeping the count (issue 17: one rejected
/// value left it WARN for the rest of the run).
#[test]
fn the_inputs_status_warns_only_while_rejections_are_recent() {
    let log = quiet();
    let mut s = InputState::default();
    s.reject(
        0,
        "input_speed = -1 rad/s is negative".into(),
        Instant::now(),
        &log,
    );
    let status = input_status("/gt", &Stats::default(), &s);
    assert_eq!(status.level, DiagnosticStatus::WARN);
    assert_eq!(
        status.message,
        "1 inputs rejected; last: input_speed = -1 rad/s is negative"
    );
    // the same rejection, longer ago than the window
    s.last_rejected_at = Some(Instant::now() - REJECTION_WARN_WINDOW - Duration::from_secs(1));
    let status = input_status("/gt", &Stats::default(), &s);
    assert_eq!(status.level, DiagnosticStatus::OK);
    assert_eq!(
        status.message,
        "ok (1 inputs rejected since start, none in the last 10 s)"
    );
    let rejected = status
        .values
        .iter()
        .find(|v| v.key == "rejected_inputs")
        .unwrap();
    assert_eq!(rejected.value, "1");
}

/// A subnormal value is what another type's payload read as a Float64 gives (an 8 MB
/// sequence's length read as 4.9e-318, issue 17); zero stays a valid input.
#[test]
fn subnormal_inputs_are_rejected_and_zero_is_not() {
    let p = input_problem(0, 4.9e-318, 100.0).unwrap();
    assert!(p.contains("subnormal"), "{p}");
    assert!(input_problem(0, 0.0, 100.0).is_none());
    assert!(input_problem(1, f64::MIN_POSITIVE, 100.0).is_none());
}

#[test]
fn parameter_events_are_counted_for_the_configuration_status() {
    let log = quiet();
    let mut cs = ConfigState::default();
    let ok = config_status("/gt", &cs);
    assert_eq!(
        (ok.level, ok.message.as_str()),
        (DiagnosticStatus::OK, "ok")
    );
    cs.record(ParamEvent::Applied("gearbox.x = 1".into()), &log);
    cs.record(
        ParamEvent::Refused("gearbox.y".into(), "too large".into()),
        &log,
    );
    assert_eq!((cs.applied, cs.refused), (1, 1));
    assert_eq!(cs.last_refusal, "gearbox.y: too large");
    let s = config_status("/gt", &cs);
    assert_eq!(s.level, DiagnosticStatus::WARN);
    assert_eq!(
        s.message,
        "1 parameter sets refused; last: gearbox.y: too large"
    );
    // a change over budget is named until the next change that keeps pace
    cs.record(ParamEvent::Budget(Some("slow".into())), &log);
    assert_eq!(config_status("/gt", &cs).message, "slow");
    assert_eq!(value(&config_status("/gt", &cs), "over_budget"), "slow");
    cs.record(ParamEvent::Budget(None), &log);
    assert_eq!(cs.over_budget, None);
}

#[test]
fn the_window_gives_rates_from_the_second_reading_on() {
    let mut w = Window::default();
    let t0 = Instant::now();
    let mut st = Stats {
        sample_rate_hz: 1000.0,
        samples_total: 1000,
        compute_s: 0.5,
        rhs_per_step: 4,
        chunk_s: 0.005,
        ..Stats::default()
    };
    let first = w.rates(t0, &st);
    assert!(first.rtf.is_nan() && first.load.is_nan() && first.budget.is_none());
    // two wall seconds later: one simulated second more, 0.5 s more compute
    st.samples_total += 1000;
    st.compute_s += 0.5;
    st.event_stats.steps += 1000;
    let r = w.rates(t0 + Duration::from_secs(2), &st);
    assert!((r.rtf - 0.5).abs() < 1e-12, "{r:?}");
    assert!((r.load - 0.25).abs() < 1e-12, "{r:?}");
    let b = r.budget.unwrap();
    assert!((b.compute_s_per_sim_s - 0.5).abs() < 1e-12, "{b:?}");
    assert_eq!(b.work.rhs_per_sample, 4.0);
    assert_eq!(b.chunk_s, 0.005);
}

#[test]
fn the_timing_status_says_why_the_node_is_behind() {
    let st = Stats {
        sample_rate_hz: 1000.0,
        ..Stats::default()
    };
    let behind = Rates {
        rtf: 0.5,
        load: 1.0,
        budget: Some(crate::budget::BudgetWindow {
            real_time_factor: 0.5,
            compute_s_per_sim_s: 2.0,
            work: Default::default(),
            max_runqueue_wait_s: 0.0,
            chunk_s: 0.005,
        }),
    };
    let s = timing_status("/gt", TimeMode::Realtime, &st, &behind);
    assert_eq!(s.level, DiagnosticStatus::WARN);
    assert!(
        s.message
            .starts_with("behind real time (RTF 0.500): the engine needs 2.00 s"),
        "{}",
        s.message
    );
    assert_eq!(value(&s, "real_time_factor"), "0.5000");
    assert_eq!(value(&s, "compute_s_per_sim_s"), "2.0000");
    // only realtime mode is behind anything; paused is fine
    let s = timing_status("/gt", TimeMode::Fast, &st, &behind);
    assert_eq!(
        (s.level, s.message.as_str()),
        (DiagnosticStatus::OK, "keeping pace")
    );
    let paused = Stats {
        paused: true,
        ..st.clone()
    };
    let s = timing_status("/gt", TimeMode::Realtime, &paused, &behind);
    assert_eq!(
        (s.level, s.message.as_str()),
        (DiagnosticStatus::OK, "paused")
    );
    let first = Rates {
        rtf: f64::NAN,
        load: f64::NAN,
        budget: None,
    };
    let s = timing_status("/gt", TimeMode::Realtime, &st, &first);
    assert_eq!(value(&s, "real_time_factor"), "n/a");
    assert_eq!(value(&s, "behind_cause"), "");
}

#[test]
fn the_diagnostics_hold_four_statuses_of_the_node() {
    let st = Stats {
        solver_failures: 2,
        last_solver_error: "step failed".into(),
        stamp_ns: 5_000_000_000,
        ..Stats::default()
    };
    let rates = Rates {
        rtf: f64::NAN,
        load: f64::NAN,
        budget: None,
    };
    let inputs = Mutex::new(InputState::default());
    let config = Mutex::new(ConfigState::default());
    let d = diagnostics("/ns/gt", TimeMode::Fast, &st, rates, &inputs, &config);
    let names: Vec<&str> = d.status.iter().map(|s| s.name.as_str()).collect();
    assert_eq!(
        names,
        [
            "/ns/gt: timing",
            "/ns/gt: solver",
            "/ns/gt: inputs",
            "/ns/gt: configuration"
        ]
    );
    assert!(d.status.iter().all(|s| s.hardware_id == "/ns/gt"));
    // outside realtime mode the stamp is the latest sample's
    assert_eq!(d.header.stamp.to_nanos(), 5_000_000_000);
    let solver = solver_status("/ns/gt", &st);
    assert_eq!(solver.level, DiagnosticStatus::ERROR);
    assert_eq!(solver.message, "2 solver failures; last: step failed");
}

/// A handler of parameter sets over the embedded default (fast mode: no budget trial).
fn handler() -> (
    super::parameters::ParamHandler,
    std::sync::mpsc::Receiver<crate::physics::Command>,
    tokio::sync::mpsc::UnboundedReceiver<ParamEvent>,
) {
    use std::sync::Arc;
    use std::sync::atomic::AtomicBool;
    let (commands, cmd_rx) = std::sync::mpsc::channel();
    let (events, ev_rx) = tokio::sync::mpsc::unbounded_channel();
    let h = super::parameters::ParamHandler {
        cfg: Arc::new(Mutex::new(crate::params::NodeConfig::embedded_default())),
        running: Arc::new(AtomicBool::new(true)),
        commands,
        events,
        stats: Arc::new(Mutex::new(Stats::default())),
        mode: TimeMode::Fast,
        validated: Arc::default(),
        generation: Arc::default(),
    };
    (h, cmd_rx, ev_rx)
}

/// The set action takes the configuration (and the model) its validation made of the same
/// change on the same configuration, and applies the change itself otherwise: either way
/// the physics thread gets the model of what one `NodeConfig::apply` gives.
#[test]
fn a_set_takes_the_validated_configuration_only_for_the_same_change() {
    use ros2_client::ParameterValue::Double;
    let torque = "gearbox.operating.load_torque_n_m";
    let speed_limit = "gearbox.operating.max_input_speed_rad_s";
    let (h, cmd_rx, _ev) = handler();
    let expect = |changes: &[(&str, f64)]| {
        let mut c = crate::params::NodeConfig::embedded_default();
        for (n, v) in changes {
            c.apply(n, &Double(*v), true).unwrap();
        }
        c.gearbox
    };
    let sent = || match cmd_rx.try_recv().unwrap() {
        crate::physics::Command::Reconfigure(model) => model.config().clone(),
        c => panic!("{c:?}"),
    };
    // validated, then set: the validated configuration
    h.validate(torque, &Double(5000.0)).unwrap();
    h.set(torque, &Double(5000.0)).unwrap();
    assert_eq!(sent(), expect(&[(torque, 5000.0)]));
    assert!(h.validated.lock().unwrap().is_none());
    // validated, but another change is set: applied, and the validation is forgotten
    h.validate(torque, &Double(6000.0)).unwrap();
    h.set(speed_limit, &Double(1000.0)).unwrap();
    assert_eq!(sent(), expect(&[(torque, 5000.0), (speed_limit, 1000.0)]));
    assert!(h.validated.lock().unwrap().is_none());
    // validated against a configuration that changed since: applied to the new one
    h.validate(torque, &Double(7000.0)).unwrap();
    let stale = h.validated.lock().unwrap().take();
    h.set(speed_limit, &Double(1100.0)).unwrap();
    sent();
    *h.validated.lock().unwrap() = stale;
    h.set(torque, &Double(7000.0)).unwrap();
    assert_eq!(
        sent(),
        expect(&[(torque, 5000.0), (speed_limit, 1100.0), (torque, 7000.0)])
    );
    // a refused value leaves nothing validated
    let refused = ros2_client::ParameterValue::String("fast".into());
    assert!(h.validate(torque, &refused).is_err());
    assert!(h.validated.lock().unwrap().is_none());
    assert_eq!(h.generation.load(std::sync::atomic::Ordering::SeqCst), 4);
}

/// Issue 17 item 6: a structural parameter set to the value in force succeeds and changes
/// nothing (a dumped parameter file loads back); to another value it is refused.
#[test]
fn read_only_parameters_accept_their_value_in_force_and_nothing_else() {
    use ros2_client::ParameterValue::{Integer, String as S};
    let (h, cmd_rx, mut ev) = handler();
    assert!(h.validate("gearbox.gears.sun_teeth", &Integer(48)).is_ok());
    assert!(h.set("gearbox.gears.sun_teeth", &Integer(48)).is_ok());
    assert!(
        cmd_rx.try_recv().is_err(),
        "an unchanged set reached the physics"
    );
    assert!(matches!(ev.try_recv(), Ok(ParamEvent::Applied(w)) if w.contains("unchanged")));
    let e = h
        .validate("gearbox.gears.sun_teeth", &Integer(50))
        .unwrap_err();
    assert!(e.contains("structural"), "{e}");
    // time_mode is read-only too (the handler's node runs in fast mode, the config says realtime)
    assert!(h.validate("time_mode", &S("realtime".into())).is_ok());
    assert!(h.validate("time_mode", &S("fast".into())).is_err());
    assert_eq!(h.generation.load(std::sync::atomic::Ordering::SeqCst), 0);
}

/// Issue 17 item 6: every parameter has a descriptor with a description from the config's
/// doc comments (or the settings table), its range from the validation's rule, and
/// `read_only` for the structural and start-only ones; an unknown name gives no answer.
#[test]
fn every_parameter_is_described_with_its_unit_range_and_read_only_flag() {
    use ros2_client::parameters::{NumericRange, ParameterType};
    let c = crate::params::NodeConfig::embedded_default();
    let names: Vec<String> = c.parameters().into_iter().map(|(n, _)| n).collect();
    let d: Vec<_> = c
        .descriptors(&names)
        .into_iter()
        .map(|d| d.expect("described"))
        .collect();
    assert_eq!(d.len(), names.len());
    for x in &d {
        assert!(!x.description.is_empty(), "{}", x.name);
        assert!(!x.description.contains("not implemented"), "{}", x.name);
        // only a null field (its type comes when it is set) has no type
        let null = c.value_of(&x.name) == Some(ros2_client::ParameterValue::NotSet);
        assert_eq!(x.param_type == ParameterType::NotSet, null, "{}", x.name);
        assert_eq!(x.dynamic_typing, null, "{}", x.name);
    }
    let by = |n: &str| d.iter().find(|x| x.name == n).unwrap();
    // the doc comment of MeshConfig::backlash_m, under its mesh, with the validation's range
    let b = by("gearbox.meshes.sun_planet.backlash_m");
    assert!(b.description.contains("[m]"), "{}", b.description);
    assert!(b.description.starts_with("Sun–planet"), "{}", b.description);
    assert!(
        matches!(b.range, NumericRange::FloatingPointRange { from_value, to_value, .. }
            if from_value == 0.0 && to_value == 2e-3)
    );
    assert!(!b.read_only);
    // a positive field: the exact interval of positive doubles
    let m = by("gearbox.bodies.sun.mass_kg");
    assert!(
        matches!(m.range, NumericRange::FloatingPointRange { from_value, .. }
        if from_value > 0.0 && from_value < 1e-300)
    );
    assert!(m.additional_constraints.contains("> 0"));
    // structural and start-only parameters are read-only
    for n in [
        "gearbox.gears.sun_teeth",
        "gearbox.bodies.dof_set",
        "time_mode",
        "realtime.lock_memory",
    ] {
        assert!(by(n).read_only, "{n}");
    }
    let teeth = by("gearbox.gears.sun_teeth");
    assert!(matches!(
        teeth.range,
        NumericRange::IntegerRange {
            from_value: 6,
            step: 1,
            ..
        }
    ));
    // a node setting: its table entry and range
    let lead = by("realtime.lead_s");
    assert!(lead.description.contains("[s]"));
    assert!(
        matches!(lead.range, NumericRange::FloatingPointRange { from_value, to_value, .. }
        if from_value == 0.0 && to_value == 0.2)
    );
    assert!(by("realtime.sched_fifo_priority").read_only);
    // the range follows the configuration in force
    let mut c2 = c.clone();
    c2.apply(
        "gearbox.operating.max_load_torque_n_m",
        &ros2_client::ParameterValue::Double(20000.0),
        true,
    )
    .unwrap();
    let t = c2
        .descriptors(&["gearbox.operating.load_torque_n_m".into()])
        .remove(0)
        .unwrap();
    assert!(
        matches!(t.range, NumericRange::FloatingPointRange { to_value, .. } if to_value == 20000.0)
    );
    assert!(c.descriptors(&["no_such_parameter".into()])[0].is_none());
}

/// `list_parameters` follows rclcpp's prefix and depth rules.
#[test]
fn list_parameters_follows_rclcpp_prefixes_and_depth() {
    let all: Vec<String> = [
        "time_mode",
        "publish.energy_rate_hz",
        "gearbox.gears.sun_teeth",
        "gearbox.faults",
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    let list = super::param_services::list_names;
    assert_eq!(list(&all, &[], 0).names.len(), 4);
    assert_eq!(list(&all, &[], 1).names, ["time_mode"]);
    assert_eq!(
        list(&all, &[], 2).names,
        ["time_mode", "publish.energy_rate_hz", "gearbox.faults"]
    );
    let r = list(&all, &["gearbox".into()], 0);
    assert_eq!(r.names, ["gearbox.gears.sun_teeth", "gearbox.faults"]);
    assert_eq!(r.prefixes, ["gearbox.gears", "gearbox"]);
    // depth counts the levels below the prefix: "gears.sun_teeth" has two
    assert_eq!(list(&all, &["gearbox".into()], 2).names, ["gearbox.faults"]);
    assert_eq!(list(&all, &["gearbox".into()], 3).names.len(), 2);
    assert_eq!(list(&all, &["time_mode".into()], 1).names, ["time_mode"]);
    assert!(list(&all, &["gear".into()], 0).names.is_empty());
}
/// The answer to `describe_parameters` for every parameter of the embedded default fits in
/// 60 kB of CDR: RustDDS 0.15.1 never delivered a service reply above 64 kB to rclpy
/// (measured: 260 descriptors, 57 kB, answered in 5 ms; 290, about 65 kB, never). rqt and
/// `ros2 param` describe all parameters in one request.
#[test]
fn describing_every_parameter_fits_one_service_reply() {
    let c = crate::params::NodeConfig::embedded_default();
    let names: Vec<String> = c.parameters().into_iter().map(|(n, _)| n).collect();
    let values = c
        .descriptors(&names)
        .into_iter()
        .map(|d| d.expect("described").into())
        .collect();
    let resp = ros2_client::rcl_interfaces::DescribeParametersResponse { values };
    let bytes = gearbox_twin_core::messages::to_cdr_le(&resp).unwrap().len();
    assert!(
        bytes < super::param_services::REPLY_LIMIT_BYTES,
        "{bytes} bytes"
    );
}
