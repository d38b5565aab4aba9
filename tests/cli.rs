//! The `gearbox_twin` command-line contract (issue 3): names, JSON keys and exit codes.

mod common;

fn gt(args: &[&str]) -> std::process::Output {
    common::gearbox_twin(args)
}

#[test]
fn modes_json_lists_modes_sorted_by_frequency_with_class() {
    let o = gt(&["modes", "--json"]);
    assert!(o.status.success());
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let modes = v["modes"].as_array().unwrap();
    assert_eq!(modes.len(), 42);
    let f: Vec<f64> = modes
        .iter()
        .map(|m| m["frequency_hz"].as_f64().unwrap())
        .collect();
    assert!(f.windows(2).all(|w| w[0] <= w[1]));
    assert!(modes.iter().all(|m| m["class"].is_string()));
}

#[test]
fn bad_config_is_a_clear_error_with_exit_code_2() {
    let o = gt(&[
        "bench",
        "--set",
        "meshes.sun_planet.backlash_m=-1",
        "--duration",
        "0.01",
    ]);
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("meshes.sun_planet.backlash_m") && err.contains("-1"),
        "{err}"
    );
    assert!(!err.contains("panicked"));
    let o = gt(&[
        "run",
        "--config",
        "/nonexistent.yaml",
        "--duration",
        "0.01",
        "--out",
        "/tmp/x",
    ]);
    assert_eq!(o.status.code(), Some(2));
    let o = gt(&["sweep", "--set", "no.such.path=1,2", "--out", "/tmp/x"]);
    assert_eq!(o.status.code(), Some(2));
}

#[test]
fn run_writes_summary_with_the_contract_keys() {
    let dir = std::env::temp_dir().join(format!("gt_cli_run_{}", std::process::id()));
    let d = dir.to_str().unwrap();
    let o = gt(&["run", "--duration", "0.05", "--settle", "0.01", "--out", d]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    assert!((v["mesh_frequency_hz"].as_f64().unwrap() - 7200.0).abs() < 1e-6);
    for k in ["sun_left", "sun_right", "ring_left", "ring_right"] {
        assert!(v["load_sharing"][k].as_f64().unwrap() >= 1.0);
    }
    assert_eq!(v["contact_loss_fraction"].as_object().unwrap().len(), 20);
    assert_eq!(
        v["backflank_contact_fraction"].as_object().unwrap().len(),
        20
    );
    assert!(v["real_time_factor"].as_f64().unwrap() > 0.0);
    for f in [
        "timeseries.csv",
        "mesh_force_time.png",
        "mesh_force_spectrum.png",
    ] {
        assert!(dir.join(f).metadata().unwrap().len() > 0, "{f}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn bench_json_reports_real_time_factor_dof_and_step() {
    let o = gt(&["bench", "--duration", "0.02", "--json"]);
    assert!(o.status.success());
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["dof"].as_u64(), Some(42));
    assert!(v["real_time_factor"].as_f64().unwrap() > 0.0);
    // the default: Kutta–Merson at one step per sample (docs/solver.md), 5 evaluations
    assert!((v["step_s"].as_f64().unwrap() - 1.0 / 51200.0).abs() < 1e-12);
    assert_eq!(v["integrator"].as_str(), Some("merson"));
    assert_eq!(v["rhs_evaluations_per_sample"].as_u64(), Some(5));
}

#[test]
fn bench_raises_the_steps_where_the_flexible_shafts_need_them() {
    // the reduced flexible model's top mode (28.5 kHz, docs/shaft_model.md) is beyond
    // Merson's stability limit at one step per 51.2 kHz sample (ωh = 3.5 > 3.46): `auto`
    // takes RK4 at two steps, stable (ωh = 1.75 < 0.8 × 2.83) and cheaper than Merson at two
    let o = gt(&[
        "bench",
        "--duration",
        "0.01",
        "--json",
        "--set",
        "model.fidelity=flexible_reduced",
    ]);
    assert!(o.status.success());
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["integrator"].as_str(), Some("rk4"));
    assert_eq!(v["substeps"].as_u64(), Some(2));
    assert_eq!(v["rhs_evaluations_per_sample"].as_u64(), Some(8));
}

/// A run into a non-empty directory (an earlier run's results) is refused with exit code 2
/// and leaves the directory as it was; `--force` writes into it (issue 17).
#[test]
fn run_refuses_a_non_empty_out_dir_without_force() {
    let dir = std::env::temp_dir().join(format!("gt_cli_force_{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join("keep.txt"), "earlier results").unwrap();
    let d = dir.to_str().unwrap();
    let run = |extra: &[&str]| {
        let mut args = vec!["run", "--duration", "0.02", "--settle", "0.01", "--no-bag"];
        args.extend_from_slice(&["--out", d]);
        args.extend_from_slice(extra);
        gt(&args)
    };
    let o = run(&[]);
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("not empty") && err.contains("--force"),
        "{err}"
    );
    assert!(!dir.join("summary.json").exists());
    let o = run(&["--force"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(dir.join("summary.json").exists());
    assert_eq!(
        std::fs::read_to_string(dir.join("keep.txt")).unwrap(),
        "earlier results"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// What a run keeps does not grow with its duration: the peak resident memory of a 6 s run
/// is within 20 % of a 0.3 s one (the forces of every sample kept for the plots and spectra
/// took 24 bytes per sample, 1.2 MB per simulated second, before; issue 17).
#[test]
fn run_memory_does_not_grow_with_the_duration() {
    let peak = |duration: &str| {
        let dir =
            std::env::temp_dir().join(format!("gt_cli_rss_{duration}_{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let o = gt(&[
            "run",
            "--duration",
            duration,
            "--settle",
            "0.01",
            "--no-bag",
            "--csv-every",
            "1000000",
            "--out",
            dir.to_str().unwrap(),
        ]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let v: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap())
                .unwrap();
        let _ = std::fs::remove_dir_all(&dir);
        v["peak_rss_mb"].as_f64().expect("procfs on Linux")
    };
    let (short, long) = (peak("0.3"), peak("6"));
    assert!(
        long <= 1.2 * short,
        "peak RSS {long:.1} MB at 6 s vs {short:.1} MB at 0.3 s"
    );
}
