//! Tests of the physics thread: contiguous batches and `/clock` (fast), release instants
//! with a lead (realtime), waiting for the clock (external), fault state and features.

use super::*;
use gearbox_twin_core::config::GearboxConfig;
use std::sync::mpsc;
use std::time::Duration;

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
                let model = Model::from_config(&c).unwrap();
                ctx.send(Command::Reconfigure(Box::new(model))).unwrap();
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

/// The vibration batches of a realtime run, as (release instant, stamp of the first sample
/// [ns], stamp just past the last sample [ns], first sample index), until `n` arrived.
fn realtime_batches(
    orx: &mpsc::Receiver<Release>,
    n: usize,
    into: &mut Vec<(Instant, i64, i64, u64)>,
) {
    let deadline = Instant::now() + Duration::from_secs(60);
    let target = into.len() + n;
    while into.len() < target && Instant::now() < deadline {
        let r = orx.recv_timeout(Duration::from_secs(30)).expect("output");
        if let Output::Vibration(v) = r.output {
            let at = r.at.expect("realtime data carries a release instant");
            let stamp = v.header.stamp.to_nanos();
            let dt_ns = (v.samples_per_channel as f64 / v.sample_rate_hz * 1e9).round() as i64;
            into.push((at, stamp, stamp + dt_ns, v.first_sample_index));
        }
    }
    assert_eq!(into.len(), target, "batches within 60 s");
}

/// Issue 17: a reset while running started the new epoch at the reset instant, about the lead
/// (here 50 ms) before the end of the data already computed, so sample times went back. Now
/// the stamps never go back: the new epoch (first_sample_index 1) starts where the old data
/// ends, and its release instants follow its stamps.
#[test]
fn a_reset_while_running_never_moves_the_stamps_back() {
    let (ctx, orx, _stats, h) = start(TimeMode::Realtime);
    let mut b = Vec::new();
    realtime_batches(&orx, 5, &mut b);
    ctx.send(Command::Reset).unwrap();
    realtime_batches(&orx, 15, &mut b);
    ctx.send(Command::Shutdown).unwrap();
    h.join().unwrap();
    // the run starts with first_sample_index 1 too: the new epoch's first batch is the next
    let restart = 1 + b[1..]
        .iter()
        .position(|x| x.3 == 1)
        .expect("a batch of the new epoch (first_sample_index 1)");
    assert!(restart >= 5, "{b:?}");
    for w in b.windows(2) {
        assert!(
            w[1].1 >= w[0].2 - 1,
            "stamps went back by {} ns: {b:?}",
            w[0].2 - w[1].1
        );
    }
    // after the reset, release instants advance as the stamps do
    let (at0, s0, _, _) = b[restart];
    for &(at, s, _, _) in &b[restart + 1..] {
        let wall = at.saturating_duration_since(at0).as_secs_f64();
        let sim = (s - s0) as f64 * 1e-9;
        assert!((wall - sim).abs() <= 0.0051, "{wall} s vs {sim} s");
    }
}

/// Issue 17: a reset while paused, then resume, published nothing for as long as the pause
/// had lasted before the reset. Now the new epoch's data comes as soon as it is real after
/// the resume.
#[test]
fn a_reset_while_paused_adds_no_silence_after_the_resume() {
    let (ctx, orx, _stats, h) = start(TimeMode::Realtime);
    let mut b = Vec::new();
    realtime_batches(&orx, 3, &mut b);
    ctx.send(Command::Pause(true)).unwrap();
    std::thread::sleep(Duration::from_millis(600));
    ctx.send(Command::Reset).unwrap();
    std::thread::sleep(Duration::from_millis(100));
    let resumed = Instant::now();
    ctx.send(Command::Pause(false)).unwrap();
    let mut after = Vec::new();
    while after.iter().all(|x: &(Instant, i64, i64, u64)| x.3 != 1) {
        realtime_batches(&orx, 1, &mut after);
    }
    ctx.send(Command::Shutdown).unwrap();
    h.join().unwrap();
    let first = after.iter().find(|x| x.3 == 1).unwrap();
    let wait = first.0.saturating_duration_since(resumed).as_secs_f64();
    // the first batch's data is a batch period long (plus the lead's chunk granularity);
    // before the fix it came 0.6 s later
    assert!(
        wait < 0.3,
        "first batch after the resume released {wait} s later"
    );
}

/// Drains the outputs for `for_ms` ms: the vibration batches as (stamp [ns], first sample
/// index, simulated seconds) and the warnings.
fn drain(orx: &mpsc::Receiver<Release>, for_ms: u64) -> (Vec<(i64, u64, f64)>, Vec<String>) {
    let (mut vib, mut warn) = (Vec::new(), Vec::new());
    let end = Instant::now() + Duration::from_millis(for_ms);
    while let Some(left) = end.checked_duration_since(Instant::now()) {
        match orx.recv_timeout(left).map(|r| r.output) {
            Ok(Output::Vibration(v)) => vib.push((
                v.header.stamp.to_nanos(),
                v.first_sample_index,
                v.samples_per_channel as f64 / v.sample_rate_hz,
            )),
            Ok(Output::Warning(w)) => warn.push(w),
            Ok(_) => {}
            Err(_) => break,
        }
    }
    (vib, warn)
}

/// Issue 17: an external /clock that stepped back stalled the node silently until it passed
/// its old value. Now the step back is a WARN and a new epoch at the new clock.
#[test]
fn an_external_clock_stepped_back_starts_a_new_epoch() {
    let (ctx, orx, _stats, h) = start(TimeMode::External);
    ctx.send(Command::Clock(1_000_000_000)).unwrap();
    ctx.send(Command::Clock(1_100_000_000)).unwrap();
    let (before, _) = drain(&orx, 3000);
    assert!(!before.is_empty(), "data before the jump");
    ctx.send(Command::Clock(500_000_000)).unwrap();
    ctx.send(Command::Clock(560_000_000)).unwrap();
    let (after, warnings) = drain(&orx, 3000);
    ctx.send(Command::Shutdown).unwrap();
    h.join().unwrap();
    assert!(
        warnings
            .iter()
            .any(|w| w.contains("jumped back by 0.600 s")),
        "{warnings:?}"
    );
    let first = after.first().expect("data after the step back (no stall)");
    assert_eq!(first.1, 1, "a new epoch: {after:?}");
    assert!(first.0 >= 500_000_000 && first.0 < 560_000_000, "{after:?}");
    let simulated: f64 = after.iter().map(|b| b.2).sum();
    assert!(
        simulated <= 0.06 + 1e-9,
        "followed the new clock: {simulated} s"
    );
}

/// Issue 17: an external /clock stepped forward by 30 s made the node compute 21 s of data in
/// a burst. Now the catch-up is bounded by `realtime.max_lag_s` (a WARN, stamps jump
/// forward, indices stay contiguous).
#[test]
fn an_external_clock_stepped_forward_is_skipped_not_caught_up() {
    let (ctx, orx, stats, h) = start(TimeMode::External);
    ctx.send(Command::Clock(1_000_000_000)).unwrap();
    ctx.send(Command::Clock(1_050_000_000)).unwrap();
    let (before, _) = drain(&orx, 3000);
    ctx.send(Command::Clock(31_050_000_000)).unwrap();
    let (mut after, mut warnings) = drain(&orx, 500);
    // the clock goes on from its new value
    ctx.send(Command::Clock(31_100_000_000)).unwrap();
    let (more, w) = drain(&orx, 3000);
    after.extend(more);
    warnings.extend(w);
    ctx.send(Command::Shutdown).unwrap();
    h.join().unwrap();
    assert!(
        warnings
            .iter()
            .any(|w| w.contains("ahead of the simulation")),
        "{warnings:?}"
    );
    assert_eq!(stats.lock().unwrap().slips, 1);
    let all: Vec<_> = before.iter().chain(&after).copied().collect();
    let k = all
        .iter()
        .position(|b| b.0 > 31_000_000_000)
        .expect("data after the jump");
    assert!(k > 0, "{all:?}");
    let (prev, first) = (all[k - 1], all[k]);
    // contiguous indices; the batch before the jump ends at the old clock (a batch never
    // spans the jump), the first after it starts at the new one
    assert_eq!(
        first.1,
        prev.1 + (prev.2 * 51200.0).round() as u64,
        "{all:?}"
    );
    assert!(prev.0 + (prev.2 * 1e9) as i64 <= 1_060_000_000, "{all:?}");
    assert!(first.0 >= 31_040_000_000, "{all:?}");
    let after: Vec<_> = all[k..].to_vec();
    let simulated: f64 = after.iter().map(|b| b.2).sum();
    assert!(simulated < 0.1, "caught up {simulated} s of data");
}
