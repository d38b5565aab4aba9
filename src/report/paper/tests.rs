//! Unit tests of the report's computations (the runs themselves are covered by
//! `tests/paper_trends.rs`).

use super::runs::{Outcome, energy_cases, report_jobs};
use super::*;
use crate::GearboxConfig;
use crate::studies::peaks::Basis;
use crate::studies::{LoadSharing, MeanStd, MeshRow};

/// Metrics with every number zero, the given supports and bodies (mean/std zero).
pub(super) fn metrics(supports: &[&str], bodies: &[&str]) -> RunMetrics {
    let ls = LoadSharing::default();
    RunMetrics {
        mesh_frequency_hz: 0.0,
        characteristic_frequencies_hz: Basis {
            mesh_hz: 0.0,
            sun_hz: 0.0,
            planet_hz: 0.0,
            ring_hz: 0.0,
        },
        ideal_mesh_force_n: 0.0,
        load_sharing_window_s: 0.0,
        load_sharing: ls,
        load_sharing_mean: ls,
        sun_planet_peak_force_n: 0.0,
        sun_planet_rms_force_n: 0.0,
        sun_planet_force_std_n: 0.0,
        ring_planet_peak_force_n: 0.0,
        ring_planet_rms_force_n: 0.0,
        ring_planet_force_std_n: 0.0,
        contact_loss_fraction: 0.0,
        contact_loss_fraction_max: 0.0,
        backflank_contact_fraction: 0.0,
        backflank_contact_fraction_max: 0.0,
        meshes: Vec::<MeshRow>::new(),
        body_names: bodies.iter().map(|b| b.to_string()).collect(),
        kinetic_energy_j: vec![MeanStd::default(); bodies.len()],
        vibration_kinetic_energy_j: vec![MeanStd::default(); bodies.len()],
        support_names: supports.iter().map(|b| b.to_string()).collect(),
        support_strain_energy_j: vec![MeanStd::default(); supports.len()],
        mesh_strain_energy_j: MeanStd::default(),
        sp1_mesh_harmonics_n: [0.0; 3],
        sp1_unbalance_lines_n: [None; 2],
        samples: 0,
    }
}

pub(super) fn outcome(name: &str, metrics: RunMetrics) -> Outcome {
    Outcome {
        name: name.into(),
        metrics,
        sp1: Vec::new(),
        separation_travel_m: 0.0,
        backlash_m: 0.0,
    }
}

#[test]
fn verdicts_read_agrees_or_disagrees() {
    assert_eq!(verdict(true), "**agrees**");
    assert_eq!(verdict(false), "**disagrees**");
}

#[test]
fn results_are_found_by_name() {
    let mut m = metrics(&[], &[]);
    m.samples = 7;
    let all = [outcome("a", metrics(&[], &[])), outcome("b", m)];
    let r = Results(&all);
    assert_eq!(r.m("b").samples, 7);
    assert_eq!(r.get("a").name, "a");
}

#[test]
#[should_panic(expected = "run c is in the job list")]
fn an_unknown_run_is_a_bug() {
    let all = [outcome("a", metrics(&[], &[]))];
    Results(&all).get("c");
}

#[test]
fn mean_load_sharing_in_figure_order() {
    let mut m = metrics(&[], &[]);
    m.load_sharing_mean = LoadSharing {
        sun_left: 1.1,
        sun_right: 1.2,
        ring_left: 1.3,
        ring_right: 1.4,
    };
    assert_eq!(figures::mean_load_sharing(&m), [1.1, 1.2, 1.3, 1.4]);
}

#[test]
fn energy_cases_are_valid_overrides_of_the_default() {
    let cases = energy_cases();
    let names: Vec<&str> = cases.iter().map(|(n, _)| n.as_str()).collect();
    assert_eq!(
        names,
        [
            "energy_ideal",
            "energy_actual",
            "energy_backlash_20um",
            "energy_backlash_30um",
            "energy_backlash_40um",
            "energy_te_20um",
            "energy_te_50um",
            "energy_load_50pct",
            "energy_load_200pct",
        ]
    );
    let (_, load200) = &cases[8];
    assert_eq!(
        load200[0],
        ("operating.load_torque_n_m", "19680".to_string())
    );
    let mut c = GearboxConfig::embedded_default();
    for (p, v) in &cases[3].1 {
        c.set_path(p, v).unwrap();
    }
    assert!((c.meshes.sun_planet.backlash_m - 30e-6).abs() < 1e-15);
    assert!((c.meshes.ring_planet.backlash_m - 30e-6).abs() < 1e-15);
}

#[test]
fn the_job_list_holds_every_run_the_report_reads() {
    let jobs = report_jobs().unwrap();
    let names: Vec<&str> = jobs.iter().map(|j| j.name.as_str()).collect();
    for n in runs::SPECTRA
        .iter()
        .chain(&figures::LOADS)
        .chain(&figures::TES)
        .chain(&figures::BACKLASHES)
        .chain(&["energy_ideal", "energy_actual", "unbalance_case1"])
    {
        assert!(names.contains(n), "{n} missing from {names:?}");
    }
    let spectra: Vec<&str> = jobs
        .iter()
        .filter(|j| j.spectrum)
        .map(|j| j.name.as_str())
        .collect();
    assert_eq!(spectra.len(), runs::SPECTRA.len());
}
