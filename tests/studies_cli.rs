//! The study front-end functions (`sweep`, `merge`, `spectrum`): files written, shards that
//! merge into the full grid, and bad input reported as `StudyError` (exit code 2).

use std::path::{Path, PathBuf};

use gearbox_twin::studies::cli::{
    SpectrumOptions, SweepOptions, merge_command, spectrum_command, sweep_command,
};
use gearbox_twin::studies::peaks::PeakOptions;
use gearbox_twin::studies::{RunSettings, RunStatus, StudyError, StudySummary};

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("gbt_studies_{}_{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

fn opts(out: &Path, sets: &[&str], shard: Option<&str>) -> SweepOptions {
    SweepOptions {
        config: None,
        sets: sets.iter().map(|s| s.to_string()).collect(),
        out: out.to_path_buf(),
        shard: shard.map(String::from),
        // short: debug builds run this in CI
        settings: RunSettings {
            duration_s: 0.01,
            settle_s: 0.005,
            energy_stride: 3,
        },
        jobs: Some(2),
        progress: false,
        plots: true,
    }
}

const SETS: &[&str] = &[
    "operating.load_torque_n_m=984,19680",
    "meshes.sun_planet.transmission_error.0.amplitude=2e-6,2e-5",
];

fn study_error(e: &anyhow::Error) -> &StudyError {
    e.downcast_ref::<StudyError>()
        .unwrap_or_else(|| panic!("not a StudyError: {e:#}"))
}

#[test]
fn sharded_sweeps_merge_into_the_full_sweep() {
    let full = tmp("full");
    let o = sweep_command(&opts(&full, SETS, None)).unwrap();
    assert_eq!(o.failed, 0);
    let s = &o.summary;
    assert_eq!(s.runs.len(), 4);
    assert!(s.runs.iter().all(|r| r.status == RunStatus::Ok));
    // last axis fastest
    assert_eq!(s.runs[1].point[1].1, "2e-5");
    assert_eq!(s.runs[2].point[0].1, "19680");
    for f in [
        "summary.json",
        "summary.csv",
        "runs/run_003/config.yaml",
        "runs/run_003/record.json",
    ] {
        assert!(full.join(f).is_file(), "{f}");
    }
    for axis in [
        "operating_load_torque_n_m",
        "meshes_sun_planet_transmission_error_0_amplitude",
    ] {
        for g in [
            "load_sharing",
            "load_sharing_mean",
            "mesh_force",
            "contact",
            "energy",
        ] {
            let p = full.join(format!("plots/{axis}__{g}.png"));
            assert!(p.is_file(), "{}", p.display());
        }
    }
    let csv = std::fs::read_to_string(full.join("summary.csv")).unwrap();
    assert_eq!(csv.lines().count(), 5);
    assert!(csv.lines().next().unwrap().starts_with(
        "index,id,status,operating.load_torque_n_m,meshes.sun_planet.transmission_error.0.amplitude,"
    ));
    // shards 0/3, 1/3, 2/3 (one of them holds 2 runs) and merge
    let parts: Vec<PathBuf> = (0..3)
        .map(|i| {
            let d = tmp(&format!("shard{i}"));
            let mut op = opts(&d, SETS, Some(&format!("{i}/3")));
            op.plots = false;
            op.jobs = Some(1);
            sweep_command(&op).unwrap();
            d
        })
        .collect();
    let merged_dir = tmp("merged");
    let m = merge_command(&parts, &merged_dir, false).unwrap();
    assert!(m.missing.is_empty());
    assert_eq!(m.shards, vec![[0, 3], [1, 3], [2, 3]]);
    // same grid, same metrics, bit for bit (runs are deterministic); wall times differ
    let strip = |s: &StudySummary| -> Vec<_> {
        s.runs
            .iter()
            .map(|r| (r.index, r.point.clone(), r.metrics.clone()))
            .collect()
    };
    // (compare with the full sweep as read back from its summary.json: JSON float parsing
    // is not guaranteed to round-trip the last bit, but parsing the same text is)
    let full_read: StudySummary =
        serde_json::from_str(&std::fs::read_to_string(full.join("summary.json")).unwrap()).unwrap();
    assert_eq!(strip(&full_read).len(), strip(s).len());
    assert_eq!(strip(&m), strip(&full_read));
    // incomplete merge is reported, not an error
    let m2 = merge_command(&parts[..2], &tmp("merged2"), false).unwrap();
    assert_eq!(m2.missing, vec![2]);
    // a different grid does not merge
    let other = tmp("other");
    let mut op = opts(
        &other,
        &["operating.load_torque_n_m=984,19681"],
        Some("0/1"),
    );
    op.plots = false;
    sweep_command(&op).unwrap();
    let e = merge_command(&[parts[0].clone(), other], &tmp("bad"), false).unwrap_err();
    assert!(matches!(study_error(&e), StudyError::Merge(_)), "{e}");
}

#[test]
fn bad_study_input_is_a_typed_error_before_anything_runs() {
    let out = tmp("bad_input");
    let cases: Vec<(Vec<&str>, Option<&str>)> = vec![
        (vec!["meshes.sun_planet.nope=1,2"], None),
        (vec![], None),
        (vec!["operating.load_torque_n_m="], None),
        (vec!["operating.load_torque_n_m=1,2"], Some("3/3")),
        (vec!["operating.load_torque_n_m=1,2"], Some("x")),
        (vec!["meshes.sun_planet.backlash_m=1e-4,-1"], None),
        (vec!["operating.load_torque_n_m"], None),
    ];
    for (sets, shard) in cases {
        let e = sweep_command(&opts(&out, &sets, shard)).unwrap_err();
        let se = study_error(&e);
        assert_eq!(se.exit_code(), 2);
        match sets.first().copied() {
            Some("meshes.sun_planet.nope=1,2") => {
                assert!(matches!(se, StudyError::UnknownParameter { .. }))
            }
            None => assert!(matches!(se, StudyError::EmptyGrid(_))),
            _ => {}
        }
    }
    assert!(!out.join("summary.json").exists(), "nothing ran");
    let mut o = opts(&out, SETS, None);
    o.config = Some(PathBuf::from("/nonexistent/config.yaml"));
    let e = sweep_command(&o).unwrap_err();
    assert!(matches!(study_error(&e), StudyError::Input(_)));
    let e = merge_command(&[PathBuf::from("/nonexistent")], &out, false).unwrap_err();
    assert!(matches!(study_error(&e), StudyError::Input(_)));
}

#[test]
fn spectrum_of_a_time_series_labels_its_combination_tones() {
    // a synthetic `run` time series: f_m, f_m + f_s and f_p at 51.2 kHz, 0.4 s
    let dir = tmp("spectrum_in");
    std::fs::create_dir_all(&dir).unwrap();
    let (fm, fs_, fp) = (7200.0, 150.0, 7200.0 / 37.0);
    let mut text = String::from("time_s,sun_planet1_left_force_n\n");
    for i in 0..20480 {
        let t = i as f64 / 51200.0;
        let tau = std::f64::consts::TAU;
        let v = 1000.0
            + 50.0 * (tau * fm * t).sin()
            + 5.0 * (tau * (fm + fs_) * t).sin()
            + 8.0 * (tau * fp * t).sin();
        text.push_str(&format!("{t:.9},{v:.6}\n"));
    }
    std::fs::write(dir.join("timeseries.csv"), text).unwrap();
    let out = tmp("spectrum_out");
    let mut o = SpectrumOptions {
        input: dir.clone(),
        column: "sun_planet1_left_force_n".into(),
        out: out.clone(),
        settle_s: 0.0,
        segment_s: 0.1,
        config: None, // no summary.json: frequencies of the embedded default (9000 rpm)
        peaks: PeakOptions::default(),
    };
    let r = spectrum_command(&o).unwrap();
    let labels: Vec<String> = r
        .peaks
        .iter()
        .map(|p| p.label.combination.to_string())
        .collect();
    assert_eq!(labels, ["f_p", "f_m", "f_m+f_s"], "{:#?}", r.peaks);
    assert!((r.peaks[1].amplitude / 50.0 - 1.0).abs() < 0.03);
    for f in [
        "peaks.csv",
        "peaks.json",
        "spectrum.png",
        "spectrum_mesh.png",
    ] {
        assert!(out.join(f).is_file(), "{f}");
    }
    o.column = "ring_acc_x_m_s2".into();
    let e = spectrum_command(&o).unwrap_err();
    assert!(matches!(study_error(&e), StudyError::Input(_)), "{e}");
}

/// `gearbox_twin run` (the binary) into a fresh directory; returns it.
fn offline_run(name: &str, duration: &str) -> PathBuf {
    offline_run_with(name, duration, &[])
}

/// [`offline_run`] with extra arguments (e.g. `--set PATH=V`).
fn offline_run_with(name: &str, duration: &str, extra: &[&str]) -> PathBuf {
    let out = tmp(name);
    let st = std::process::Command::new(env!("CARGO_BIN_EXE_gearbox_twin"))
        .args(["run", "--duration", duration, "--settle", "0.01"])
        .args(extra)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert!(
        st.status.success(),
        "{}",
        String::from_utf8_lossy(&st.stderr)
    );
    out
}

#[test]
fn run_bag_metadata_agrees_with_its_mcap_summary() {
    use gearbox_twin::recording::bag::{BagReader, OfferedQos, QosProfile};
    let out = offline_run("bag_meta", "0.12"); // one 0.1 s load-sharing window
    let bag = BagReader::open(&out.join("bag")).unwrap();
    let info = &bag.info;
    assert_eq!(info.version, 9);
    assert_eq!(info.storage_identifier, "mcap");
    assert_eq!(info.relative_file_paths, ["bag_0.mcap"]);
    let sums = bag.summaries().unwrap();
    assert_eq!(sums.len(), 1);
    let s = &sums[0];
    let stats = s.stats.as_ref().expect("statistics record");
    assert_eq!(stats.message_count, info.message_count);
    assert_eq!(info.files[0].message_count, info.message_count);
    assert_eq!(
        stats.message_start_time,
        info.starting_time.nanoseconds_since_epoch
    );
    assert_eq!(
        stats.message_end_time - stats.message_start_time,
        info.duration.nanoseconds
    );
    // the node's topics: six batched ones (bearing_forces among them), features (none in
    // 0.12 s: 1 s windows) and the ground truth fault_state (once at the start: the healthy
    // default has no faults)
    assert_eq!(info.topics_with_message_count.len(), 8);
    assert!(
        (info.topics_with_message_count.iter())
            .any(|t| t.topic_metadata.name == "/bearing_forces" && t.message_count > 0)
    );
    for t in &info.topics_with_message_count {
        let md = &t.topic_metadata;
        let (id, ch) = s
            .channels
            .iter()
            .find(|(_, c)| c.topic == md.name)
            .unwrap_or_else(|| panic!("no channel {}", md.name));
        // (MCAP statistics list only channels that have messages)
        assert_eq!(
            stats.channel_message_counts.get(id).copied().unwrap_or(0),
            t.message_count
        );
        let expected_nonzero = md.name != "/features";
        assert_eq!(t.message_count > 0, expected_nonzero, "{}", md.name);
        if md.name == "/fault_state" {
            assert_eq!(t.message_count, 1);
        }
        assert_eq!(ch.message_encoding, "cdr");
        let schema = ch.schema.as_ref().expect("schema");
        assert_eq!(schema.name, md.type_name);
        assert_eq!(schema.encoding, "ros2msg");
        let def = std::str::from_utf8(&schema.data).unwrap();
        assert!(def.contains("\nMSG: std_msgs/Header\n"), "{def}");
        // the channel's QoS is the same list as metadata.yaml's (rosbags matches them)
        let from_channel: Vec<QosProfile> =
            serde_saphyr::from_str(&ch.metadata["offered_qos_profiles"]).unwrap();
        assert_eq!(md.offered_qos_profiles, OfferedQos::List(from_channel));
    }
    // every message is counted where metadata.yaml says
    let mut counts = std::collections::BTreeMap::<String, u64>::new();
    bag.for_each(None, |m| {
        *counts.entry(m.topic.to_string()).or_default() += 1;
        Ok(())
    })
    .unwrap();
    for t in &info.topics_with_message_count {
        let n = counts.get(&t.topic_metadata.name).copied().unwrap_or(0);
        assert_eq!(n, t.message_count, "{}", t.topic_metadata.name);
    }
    // the custom types' schemas are the msg/ files verbatim (include_str!)
    let vib = s
        .schemas
        .values()
        .find(|x| x.name == "gearbox_twin_msgs/msg/VibrationBatch")
        .unwrap();
    let text = std::fs::read_to_string("msg/msg/VibrationBatch.msg").unwrap();
    assert!(
        std::str::from_utf8(&vib.data)
            .unwrap()
            .starts_with(text.trim_end())
    );
}

#[test]
fn spectrum_of_a_bag_finds_the_mesh_line_and_rejects_bad_input() {
    use gearbox_twin::studies::cli::{BagSpectrumOptions, bag_spectrum_command};
    let out = offline_run("bag_spec", "0.1");
    let spec_out = tmp("bag_spec_out");
    let mut o = BagSpectrumOptions {
        bag: out.join("bag"),
        topic: "vibration".into(),
        channel: None,
        out: spec_out.clone(),
        settle_s: 0.02,
        segment_s: 0.04,
        config: None,
        peaks: PeakOptions::default(),
    };
    let r = bag_spectrum_command(&o).unwrap();
    assert_eq!(r.topic, "/vibration");
    assert_eq!(r.gaps, 0);
    assert_eq!(r.speed_source, "joint_states");
    assert_eq!(r.samples, (0.08 * 51200.0) as usize);
    // f_m = Z_s f_s = 48 x 150 Hz (star gearbox, carrier held) is labelled in the housing
    // accelerometer, and it is the largest line above 1 kHz
    let fm = r
        .report
        .peaks
        .iter()
        .filter(|p| p.frequency_hz > 1000.0)
        .max_by(|a, b| a.amplitude.total_cmp(&b.amplitude))
        .unwrap();
    assert!(
        (fm.frequency_hz - 7200.0).abs() < r.report.resolution_hz,
        "{fm:?}"
    );
    assert_eq!(fm.label.text(), "f_m");
    for f in [
        "peaks.csv",
        "peaks.json",
        "spectrum.png",
        "bag_spectrum.json",
    ] {
        assert!(spec_out.join(f).is_file(), "{f}");
    }
    // mesh forces by mesh name
    o.topic = "/mesh_forces".into();
    o.channel = Some("ring_planet2_right".into());
    let r = bag_spectrum_command(&o).unwrap();
    assert_eq!(r.channel, "ring_planet2_right");
    assert_eq!(r.report.sample_rate_hz, 5120.0);
    // bad input: a clear StudyError::Input (exit code 2)
    for (bag, topic, channel) in [
        (out.join("bag"), "nope", None),
        (out.join("bag"), "energies", None),
        (out.join("bag"), "vibration", Some("no_such_channel")),
        (out.join("no_bag_here"), "vibration", None),
    ] {
        o.bag = bag;
        o.topic = topic.into();
        o.channel = channel.map(String::from);
        let e = bag_spectrum_command(&o).unwrap_err();
        assert_eq!(study_error(&e).exit_code(), 2, "{e}");
    }
    let st = std::process::Command::new(env!("CARGO_BIN_EXE_gearbox_twin"))
        .args(["spectrum", "--topic", "nope", "--bag"])
        .arg(out.join("bag"))
        .arg("--out")
        .arg(tmp("bag_spec_cli"))
        .output()
        .unwrap();
    assert_eq!(st.status.code(), Some(2));
    let err = String::from_utf8_lossy(&st.stderr);
    assert!(err.contains("has no topic `nope`"), "{err}");
}

/// Ground truth in offline bags (issue 5: `fault_state` "present in every recording"): a fault
/// with its onset inside the run gives two `fault_state` messages, the configured (inactive)
/// state at t = 0 and the active one at the onset, offered latched (transient local, depth 1)
/// like the node's topic; a run longer than one features window records one `features`
/// message.
#[test]
fn run_bag_records_fault_state_changes_and_features() {
    use gearbox_twin::recording::bag::{BagReader, OfferedQos};
    let out = offline_run_with(
        "bag_faults",
        "1.05",
        &[
            "--set",
            "faults=[{kind: tooth_crack, member: sun, tooth: 3, severity: 0.5, onset_s: 0.3}]",
        ],
    );
    let bag = BagReader::open(&out.join("bag")).unwrap();
    let count = |name: &str| {
        bag.info
            .topics_with_message_count
            .iter()
            .find(|t| t.topic_metadata.name == name)
            .map(|t| t.message_count)
    };
    assert_eq!(count("/fault_state"), Some(2));
    assert_eq!(count("/features"), Some(1));
    let md = &bag
        .info
        .topics_with_message_count
        .iter()
        .find(|t| t.topic_metadata.name == "/fault_state")
        .unwrap()
        .topic_metadata;
    match &md.offered_qos_profiles {
        OfferedQos::List(l) => {
            assert_eq!(l.len(), 1);
            assert_eq!(l[0].durability, "transient_local");
            assert_eq!(l[0].depth, 1);
        }
        other => panic!("{other:?}"),
    }
    let mut stamps = Vec::new();
    bag.for_each(None, |m| {
        if m.topic == "/fault_state" {
            stamps.push(m.log_time_ns);
        }
        Ok(())
    })
    .unwrap();
    // the onset is seen at the first chunk boundary (10 ms) at or after 0.3 s
    assert_eq!(stamps[0], 0);
    assert!(
        (300_000_000..=310_000_000).contains(&stamps[1]),
        "{stamps:?}"
    );
}
