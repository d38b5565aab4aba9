//! Trends of Zhang, Zhao, Zhai & Han (2025), Sections 4-5, that our model reproduces, run on
//! the compiled-in scenario files `config/paper/*.yaml` (the same files `gearbox_twin`
//! and the report use). Every run: 0.05 s settle + 0.1 s of statistics (19 planet-spin
//! periods, 6 ring revolutions, 720 mesh periods).
//!
//! Where our model disagrees with the paper (backlash, see docs/studies.md) the test pins
//! the physical reason instead of the paper's figure.

use std::collections::HashMap;
use std::sync::{Arc, Mutex, OnceLock};

use gearbox_twin::studies::{RunMetrics, RunSettings, paper, run_config};

const SETTINGS: RunSettings = RunSettings {
    duration_s: 0.1,
    settle_s: 0.05,
    energy_stride: 3,
};

/// Metrics of a scenario, computed once per test process (several tests share runs).
fn metrics(name: &str) -> Arc<RunMetrics> {
    static CACHE: OnceLock<Mutex<HashMap<String, Arc<RunMetrics>>>> = OnceLock::new();
    let cache = CACHE.get_or_init(|| Mutex::new(HashMap::new()));
    if let Some(m) = cache.lock().unwrap().get(name) {
        return m.clone();
    }
    let s = paper::scenario(name).unwrap_or_else(|| panic!("no scenario {name}"));
    let cfg = s.config().unwrap_or_else(|e| panic!("{name}: {e}"));
    let m = Arc::new(run_config(&cfg, &SETTINGS).unwrap_or_else(|e| panic!("{name}: {e}")));
    cache.lock().unwrap().insert(name.to_string(), m.clone());
    m
}

fn all_four(m: &RunMetrics) -> [f64; 4] {
    let l = &m.load_sharing_mean;
    [l.sun_left, l.sun_right, l.ring_left, l.ring_right]
}

#[test]
fn teeth_separate_at_one_percent_load_and_never_at_twice_rated() {
    // Section 4, Figs. 6-7: impacts at 1 % load (Table 5 case 2), continuous meshing at 200 %
    let light = metrics("load_1pct");
    assert!(
        light.contact_loss_fraction_max > 0.05,
        "contact loss at 1 %: {}",
        light.contact_loss_fraction_max
    );
    let mid = metrics("load_10pct");
    assert!(mid.contact_loss_fraction < light.contact_loss_fraction);
    let heavy = metrics("load_200pct");
    for r in &heavy.meshes {
        assert_eq!(r.contact_loss_fraction, 0.0, "{}", r.name);
        assert_eq!(r.backflank_contact_fraction, 0.0, "{}", r.name);
    }
}

#[test]
fn load_sharing_coefficient_falls_toward_one_as_load_rises() {
    // Figs. 15(a), 16: "as the load increases, the load sharing coefficient gradually
    // converges to 1". Time average of the instantaneous Eq. 28 coefficient, all four sets.
    let b: Vec<[f64; 4]> = ["load_1pct", "load_10pct", "load_200pct"]
        .iter()
        .map(|n| all_four(&metrics(n)))
        .collect();
    for k in 0..4 {
        assert!(
            b[0][k] > b[1][k] && b[1][k] > b[2][k],
            "set {k}: {:?}",
            b.iter().map(|x| x[k]).collect::<Vec<_>>()
        );
        assert!(
            b[2][k] >= 1.0 && b[2][k] < 1.5,
            "set {k} at 200 %: {}",
            b[2][k]
        );
    }
    // the window maximum (what `run` reports) too, from N (one planet loaded) toward 1
    let (l, h) = (metrics("load_1pct"), metrics("load_200pct"));
    assert!(h.load_sharing.sun_left < l.load_sharing.sun_left);
    assert!(h.load_sharing.sun_left < 1.5);
    // and the mesh forces and strain energy grow with load (Fig. 7, Fig. 13(c))
    assert!(h.sun_planet_peak_force_n > 5.0 * l.sun_planet_peak_force_n);
    assert!(h.mesh_strain_energy_j.mean > 100.0 * l.mesh_strain_energy_j.mean);
}

#[test]
fn larger_transmission_error_raises_load_sharing_force_fluctuation_and_strain_energy() {
    // Figs. 9, 13(b), 15(c), 16 at 10 % load, Table 5 case 2: TE 2 → 20 → 50 µm
    let m: Vec<Arc<RunMetrics>> = ["te_2um", "te_20um", "te_50um"]
        .iter()
        .map(|n| metrics(n))
        .collect();
    for w in m.windows(2) {
        let (a, b) = (all_four(&w[0]), all_four(&w[1]));
        // strictly on the sun side; the ring side is already within 1e-3 of N = 5 at 20 µm
        assert!(b[0] > a[0] && b[1] > a[1], "{a:?} -> {b:?}");
        assert!(b[2] >= a[2] - 1e-3 && b[3] >= a[3] - 1e-3, "{a:?} -> {b:?}");
        assert!(w[1].sun_planet_force_std_n > w[0].sun_planet_force_std_n);
        assert!(w[1].sun_planet_peak_force_n > w[0].sun_planet_peak_force_n);
        assert!(w[1].mesh_strain_energy_j.mean > w[0].mesh_strain_energy_j.mean);
        assert!(w[1].mesh_strain_energy_j.std > w[0].mesh_strain_energy_j.std);
        assert!(w[1].contact_loss_fraction > w[0].contact_loss_fraction);
    }
    // the right planet-1 bearing's strain energy rises with TE (Fig. 13(b))
    let se = |m: &RunMetrics| {
        let i = m
            .support_names
            .iter()
            .position(|n| n == "planet1_bearing_right")
            .expect("planet1_bearing_right");
        m.support_strain_energy_j[i].mean
    };
    assert!(se(&m[0]) < se(&m[1]) && se(&m[1]) < se(&m[2]));
}

#[test]
fn ring_unbalance_puts_the_ring_rotation_line_into_the_sun_planet_force() {
    // Figs. 5-6: with the ring unbalanced (case 1) F_sp1 holds f_r; with planet 1 alone
    // (case 2) the f_r line disappears and the f_p line remains
    let c1 = metrics("unbalance_case1");
    let c2 = metrics("unbalance_case2");
    let [fp2, fr2] = c2
        .sp1_unbalance_lines_n
        .map(|x| x.expect("resolved at 0.1 s"));
    let fr1 = c1.sp1_unbalance_lines_n[1].expect("resolved at 0.1 s");
    assert!(fr2 < 0.05 * fr1, "f_r line: case 1 {fr1} N, case 2 {fr2} N");
    assert!(fp2 > 10.0 * fr2, "case 2: f_p {fp2} N vs f_r {fr2} N");
    // impacts in both cases at 1 % load
    assert!(c1.contact_loss_fraction_max > 0.05 && c2.contact_loss_fraction_max > 0.05);
}

#[test]
fn planet_position_phases_put_the_planet_line_into_the_sun_planet_force() {
    // Fig. 5b (case 1): f_p is a main line of F_sp1. Table 5 gives magnitudes, not phases:
    // measured from the housing axis (the default) the five equal unbalances push the
    // planets the same way and f_p nearly cancels in the meshes; measured from each planet's
    // radial line (`unbalance.phase_reference: planet_position`, docs/model.md §5) they keep
    // the planets' symmetry and the line is there (report: 3.3 N against 43.5 N, f_m 92 N)
    let housing = metrics("unbalance_case1");
    let s = paper::scenario("unbalance_case1").unwrap();
    let mut cfg: gearbox_twin::GearboxConfig = (*s.config().unwrap()).clone();
    cfg.set_path("unbalance.phase_reference", "planet_position")
        .unwrap();
    let relative = run_config(&cfg.validated().unwrap(), &SETTINGS).unwrap();
    let line = |m: &RunMetrics| m.sp1_unbalance_lines_n[0].expect("resolved at 0.1 s");
    let (fm_h, fm_r) = (
        housing.sp1_mesh_harmonics_n[0],
        relative.sp1_mesh_harmonics_n[0],
    );
    assert!(
        line(&housing) < 0.1 * fm_h,
        "housing: f_p {} N, f_m {fm_h} N",
        line(&housing)
    );
    assert!(
        line(&relative) > 0.2 * fm_r,
        "planet_position: f_p {} N, f_m {fm_r} N",
        line(&relative)
    );
}

#[test]
fn backlash_has_no_effect_while_the_back_flank_never_touches() {
    // A disagreement with Fig. 8 (documented in docs/studies.md): in our model the
    // separation excursion at 1 % load (about 1 µm: the 1.1 kN unbalance force on ~1e9 N/m)
    // never crosses a 2 × 40 µm dead zone, so back-flank contact never happens and the
    // dead-zone width only shifts the coordinate: the responses are identical.
    let wide = metrics("backlash_200um");
    let narrow = metrics("backlash_40um");
    assert_eq!(narrow.backflank_contact_fraction_max, 0.0);
    assert_eq!(wide.backflank_contact_fraction_max, 0.0);
    let rel = |a: f64, b: f64| (a - b).abs() / b.abs().max(1e-12);
    assert!(rel(narrow.sun_planet_peak_force_n, wide.sun_planet_peak_force_n) < 1e-6);
    assert!(rel(narrow.contact_loss_fraction, wide.contact_loss_fraction) < 1e-6);
}

#[test]
fn support_strain_energy_follows_the_bearing_stiffness_and_grows_with_load() {
    // Fig. 12 (paper): the ring support stores far less than the planet bearings, and the
    // right (softer) planet bearing more than the left. For one planet the two bearings share
    // the planet load; with E = F^2 / (2 k) the softer bearing stores more (config: radial
    // 5e8 N/m left, 3e8 N/m right). Fig. 13(c): strain energy rises steeply with load —
    // quadratically in a linear support (E ~ F^2), so x 4 from 100 % to 200 % (load_200pct
    // vs the rated default, both with small TE, contact never lost).
    let heavy = metrics("load_200pct");
    let e = |m: &RunMetrics, name: &str| {
        let k = m
            .support_names
            .iter()
            .position(|n| n == name)
            .unwrap_or_else(|| panic!("no support {name}"));
        m.support_strain_energy_j[k].mean
    };
    for p in 1..=5 {
        let (l, r) = (
            e(&heavy, &format!("planet{p}_bearing_left")),
            e(&heavy, &format!("planet{p}_bearing_right")),
        );
        assert!(r > l, "planet {p}: right {r} J <= left {l} J");
        assert!(
            e(&heavy, "ring_support") < 0.1 * l,
            "ring support vs planet {p}"
        );
    }
    let rated = run_config(&gearbox_twin::ValidConfig::embedded_default(), &SETTINGS).unwrap();
    let ratio = e(&heavy, "planet1_bearing_right") / e(&rated, "planet1_bearing_right");
    assert!((ratio - 4.0).abs() < 0.4, "E(200 %) / E(100 %) = {ratio}");
}

/// Relative tolerance of [`the_committed_report_is_the_one_the_program_generates`]: the
/// report is deterministic (fixed runs, no clock in the numbers), so this only absorbs
/// round-off between build profiles.
const REPORT_TOLERANCE: f64 = 1e-6;

/// Every number of `a` within [`REPORT_TOLERANCE`] of `b`'s (relative, or 1e-12 absolute),
/// and the same structure and strings; `path` names the place for the message.
fn same_numbers(a: &serde_json::Value, b: &serde_json::Value, path: &str) -> Result<(), String> {
    use serde_json::Value;
    match (a, b) {
        (Value::Number(x), Value::Number(y)) => {
            let (x, y) = (x.as_f64().unwrap(), y.as_f64().unwrap());
            if (x - y).abs() <= REPORT_TOLERANCE * x.abs().max(y.abs()) + 1e-12 {
                Ok(())
            } else {
                Err(format!("{path}: {x} generated, {y} committed"))
            }
        }
        (Value::Array(x), Value::Array(y)) if x.len() == y.len() => x
            .iter()
            .zip(y)
            .enumerate()
            .try_for_each(|(i, (p, q))| same_numbers(p, q, &format!("{path}[{i}]"))),
        (Value::Object(x), Value::Object(y)) if x.len() == y.len() => {
            x.iter().try_for_each(|(k, p)| {
                let q = y.get(k).ok_or(format!("{path}.{k}: not committed"))?;
                same_numbers(p, q, &format!("{path}.{k}"))
            })
        }
        _ if a == b => Ok(()),
        _ => Err(format!("{path}: {a} generated, {b} committed")),
    }
}

/// The report cannot go stale (issue 15): `gearbox_twin paper-report` is run here into a
/// temporary directory, and the committed docs/paper/results.json must hold the same numbers
/// (to [`REPORT_TOLERANCE`]) and docs/paper/README.md the same text, but for its first line's
/// wall time. After a change of the model: `gearbox_twin paper-report --out docs/paper`.
#[test]
fn the_committed_report_is_the_one_the_program_generates() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let out = std::env::temp_dir().join(format!("gearbox_twin_report_{}", std::process::id()));
    gearbox_twin::report::paper::paper_report_command(
        &gearbox_twin::report::paper::PaperReportOptions {
            out: out.clone(),
            jobs: None,
        },
    )
    .unwrap();
    let read = |p: &std::path::Path| std::fs::read_to_string(p).unwrap();
    let json =
        |p: &std::path::Path| -> serde_json::Value { serde_json::from_str(&read(p)).unwrap() };
    let regenerate = "regenerate it: gearbox_twin paper-report --out docs/paper";
    if let Err(e) = same_numbers(
        &json(&out.join("results.json")),
        &json(&root.join("docs/paper/results.json")),
        "results",
    ) {
        panic!("docs/paper/results.json is stale ({e}); {regenerate}");
    }
    let body = |s: String| -> Vec<String> {
        s.lines()
            .filter(|l| !l.starts_with("Generated by"))
            .map(str::to_owned)
            .collect()
    };
    let (generated, committed) = (
        body(read(&out.join("README.md"))),
        body(read(&root.join("docs/paper/README.md"))),
    );
    if let Some((i, (g, c))) = generated
        .iter()
        .zip(&committed)
        .enumerate()
        .find(|(_, (g, c))| g != c)
    {
        panic!(
            "docs/paper/README.md differs at line {}: generated `{g}`, committed `{c}`; {regenerate}",
            i + 1
        );
    }
    assert_eq!(
        generated.len(),
        committed.len(),
        "docs/paper/README.md: {regenerate}"
    );
    std::fs::remove_dir_all(&out).unwrap();
}
