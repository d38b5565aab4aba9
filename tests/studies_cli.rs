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
