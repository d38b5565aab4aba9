//! `gearbox_twin dataset`: a labelled data set over a scenario grid, run through the binary.
//! The labels must agree with the signals (tachometer pulse rate = labelled speed; a fault
//! changes nothing before its labelled onset), and bad input exits with code 2 and writes
//! nothing.

use std::path::{Path, PathBuf};
use std::process::Command;

use gearbox_twin::studies::dataset::load_spec;

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("gbt_dataset_{}_{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

fn dataset(spec: &Path, out: &Path) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_gearbox_twin"))
        .args(["dataset", "--jobs", "2", "--config"])
        .arg(spec)
        .arg("--out")
        .arg(out)
        .output()
        .expect("runs the binary")
}

// short runs: debug builds run this in CI
const SPEC: &str = "dataset:
  duration_s: 0.04
  settle_s: 0.01
  speeds_rpm: [6000, 9000]
  loads_n_m: [9840]
  seeds: [4]
  scenarios:
    - {name: healthy}
    - name: sun_crack
      faults: [{kind: tooth_crack, member: sun, tooth: 3, severity: 0.5, onset_s: 0.03}]
";

fn read_csv(p: &Path) -> (Vec<String>, Vec<Vec<String>>) {
    let mut r = csv::Reader::from_path(p).unwrap();
    let h = r.headers().unwrap().iter().map(String::from).collect();
    let rows = r
        .records()
        .map(|x| x.unwrap().iter().map(String::from).collect())
        .collect();
    (h, rows)
}

fn column(header: &[String], rows: &[Vec<String>], name: &str) -> Vec<f64> {
    let i = header.iter().position(|h| h == name).expect(name);
    rows.iter().map(|r| r[i].parse().unwrap()).collect()
}

#[test]
fn dataset_writes_an_index_signals_and_labels_that_agree_with_the_signals() {
    let dir = tmp("ok");
    std::fs::create_dir_all(&dir).unwrap();
    let spec = dir.join("spec.yaml");
    std::fs::write(&spec, SPEC).unwrap();
    let out = dir.join("out");
    let o = dataset(&spec, &out);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));

    let (h, idx) = read_csv(&out.join("index.csv"));
    assert_eq!(idx.len(), 4, "2 scenarios x 2 speeds");
    let col = |r: &Vec<String>, n: &str| r[h.iter().position(|x| x == n).unwrap()].clone();
    // scenario is the slowest axis, the seed the fastest
    let scen: Vec<String> = idx.iter().map(|r| col(r, "scenario")).collect();
    assert_eq!(scen, ["healthy", "healthy", "sun_crack", "sun_crack"]);
    assert_eq!(col(&idx[2], "fault_kinds"), "tooth_crack");
    assert_eq!(col(&idx[2], "fault_members"), "sun");
    assert_eq!(col(&idx[2], "fault_teeth"), "3");
    assert_eq!(col(&idx[2], "fault_onsets_s"), "0.03");
    assert_eq!(col(&idx[0], "healthy"), "true");

    let fs = 51200.0;
    let mut signals = Vec::new();
    for r in &idx {
        assert_eq!(col(r, "status"), "ok");
        assert_eq!(col(r, "seed"), "4");
        let labels: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(out.join(col(r, "labels"))).unwrap())
                .unwrap();
        let (sh, rows) = read_csv(&out.join(col(r, "signals")));
        assert_eq!(rows.len(), (0.04 * fs) as usize);
        assert_eq!(labels["samples"], rows.len());
        let names: Vec<&str> = labels["channels"]
            .as_array()
            .unwrap()
            .iter()
            .map(|c| c["name"].as_str().unwrap())
            .collect();
        assert_eq!(sh[0], "time_s");
        assert_eq!(&sh[1..], names.as_slice());
        let t = column(&sh, &rows, "time_s");
        assert!(t[0] > 0.01 && t[0] < 0.01 + 2.0 / fs, "{}", t[0]);
        // the labelled speed is the one the tachometer sees: f_s pulses per second
        let rpm: f64 = col(r, "input_speed_rpm").parse().unwrap();
        let pulses = column(&sh, &rows, "tach_input")
            .iter()
            .filter(|p| **p > 0.5)
            .count() as f64;
        let expect = rpm / 60.0 * 0.04;
        assert!((pulses - expect).abs() <= 1.0, "{pulses} vs {expect}");
        assert!(
            column(&sh, &rows, "acc_planet1")
                .iter()
                .all(|v| v.is_finite())
        );
        let fault = &labels["faults"];
        if labels["healthy"] == true {
            assert_eq!(fault.as_array().unwrap().len(), 0);
        } else {
            assert_eq!(fault[0]["name"], "tooth_crack@sun#3");
            assert_eq!(fault[0]["severity"], 0.5);
            assert_eq!(labels["fault_state_end"]["faults"][0]["active"], true);
        }
        signals.push((t, column(&sh, &rows, "acc_planet1")));
    }
    // ground truth is causal: before the labelled onset (0.03 s) the faulty run is the
    // healthy one bit for bit (same speed, load, seed); after it, it differs
    for (h, f) in [(0, 2), (1, 3)] {
        let (t, a) = &signals[h];
        let b = &signals[f].1;
        let before = t.iter().position(|x| *x >= 0.03).unwrap();
        assert_eq!(a[..before], b[..before]);
        let d = a[before..]
            .iter()
            .zip(&b[before..])
            .map(|(x, y)| (x - y).abs())
            .fold(0.0, f64::max);
        assert!(d > 1e-3, "fault did not change the signal after onset: {d}");
    }
    assert!(out.join("dataset.json").exists());
    assert!(out.join("runs/run_000/config.yaml").exists());

    // a second run into the same directory is refused: nothing is lost
    let o = dataset(&spec, &out);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("already holds a data set"));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn bad_specs_exit_2_name_the_key_and_write_nothing() {
    let dir = tmp("bad");
    std::fs::create_dir_all(&dir).unwrap();
    for (name, text, needle) in [
        (
            "neg",
            SPEC.replace("duration_s: 0.04", "duration_s: -1"),
            "dataset.duration_s",
        ),
        (
            "tooth",
            SPEC.replace("tooth: 3", "tooth: 48"),
            "faults.0.tooth",
        ),
        (
            "typo",
            SPEC.replace("loads_n_m", "load_n_m"),
            "unknown field",
        ),
        (
            "dup",
            SPEC.replace("name: sun_crack", "name: healthy"),
            "scenarios.1.name",
        ),
        (
            "speed",
            SPEC.replace("[6000, 9000]", "[6000, 1e9]"),
            "input_speed_rpm",
        ),
    ] {
        let spec = dir.join(format!("{name}.yaml"));
        std::fs::write(&spec, text).unwrap();
        let out = dir.join(format!("out_{name}"));
        let o = dataset(&spec, &out);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{name}: {err}");
        assert!(err.contains(needle), "{name}: {err}");
        assert!(!out.exists(), "{name}: wrote output");
    }
    let o = dataset(&dir.join("missing.yaml"), &dir.join("out_missing"));
    assert_eq!(o.status.code(), Some(2));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn the_shipped_example_grid_validates() {
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("config/dataset_example.yaml");
    let (spec, base) = load_spec(&p).unwrap();
    let grid = spec.grid(&base).unwrap();
    assert_eq!(grid.len(), 4 * 2 * 2);
}
