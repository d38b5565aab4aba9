//! Measurements quoted in docs/studies.md (release build):
//! `cargo run --release --no-default-features --example studies_probe -- speedup|paper|peaks`
//! - `speedup`: a 12-point sweep (load x TE) with 1 and 2 worker threads, twice
//!   (`STRIDE=n` sets the energy stride);
//! - `paper`: every `config/paper` scenario with its suggested settings, one table row each;
//! - `peaks`: labelled peaks of planet 1's sun-planet force over 1 s for three scenarios.

use gearbox_twin::analysis::spectrum::averaged_spectrum;
use gearbox_twin::geometry::CharacteristicFrequencies;
use gearbox_twin::model::{Half, MeshKind};
use gearbox_twin::simulation::SampleView;
use gearbox_twin::studies::cli::{SweepOptions, sweep_command};
use gearbox_twin::studies::peaks::{Basis, PeakOptions, find_peaks};
use gearbox_twin::studies::{RunSettings, paper, run_config};
use gearbox_twin::{Model, Simulation};

fn main() {
    let what = std::env::args().nth(1).unwrap_or_default();
    if what == "speedup" {
        for jobs in [1, 2, 1, 2] {
            let o = SweepOptions {
                config: None,
                sets: vec![
                    "operating.load_torque_n_m=98.4,984,4920,9840,19680,29520".into(),
                    "meshes.sun_planet.transmission_error.0.amplitude=2e-6,2e-5".into(),
                ],
                out: format!("/tmp/probe_sweep_j{jobs}").into(),
                shard: None,
                settings: RunSettings {
                    duration_s: 0.2,
                    settle_s: 0.05,
                    energy_stride: std::env::var("STRIDE")
                        .ok()
                        .and_then(|v| v.parse().ok())
                        .unwrap_or(3),
                },
                jobs: Some(jobs),
                progress: false,
                plots: true,
            };
            let r = sweep_command(&o).unwrap();
            let mean_rtf: f64 = r
                .summary
                .runs
                .iter()
                .map(|x| x.real_time_factor)
                .sum::<f64>()
                / r.summary.runs.len() as f64;
            println!(
                "jobs {jobs}: {} runs in {:.2} s wall (threads {}), mean per-run RTF {:.2}",
                r.summary.runs.len(),
                r.wall_s,
                r.threads,
                mean_rtf
            );
        }
    } else if what == "paper" {
        for s in paper::scenarios() {
            let m = run_config(&s.config().unwrap(), &s.settings()).unwrap();
            println!(
                "| {} | {:.3} | {:.3} | {:.3} | {:.3} | {:.0} | {:.0} | {:.0} | {:.3} | {:.3} | {:.2e} | {:.2e} | {:.1} | {:.1} | {:.1} |",
                s.info.name,
                m.load_sharing.sun_left,
                m.load_sharing_mean.sun_left,
                m.load_sharing_mean.sun_right,
                m.load_sharing_mean.ring_left,
                m.ideal_mesh_force_n,
                m.sun_planet_peak_force_n,
                m.sun_planet_force_std_n,
                m.contact_loss_fraction,
                m.backflank_contact_fraction_max,
                m.mesh_strain_energy_j.mean,
                m.support_strain_energy_j[3].mean,
                m.sp1_mesh_harmonics_n[0],
                m.sp1_unbalance_lines_n[0].unwrap(),
                m.sp1_unbalance_lines_n[1].unwrap()
            );
        }
    } else {
        for name in ["unbalance_case1", "unbalance_case2", "load_200pct"] {
            let s = paper::scenario(name).unwrap();
            let cfg = s.config().unwrap();
            let model = Model::new(&cfg).unwrap();
            let idx = model
                .mesh_index(MeshKind::SunPlanet, 0, Half::Left)
                .unwrap();
            let f = CharacteristicFrequencies::new(
                model.ratios(),
                48,
                5,
                9000.0 * std::f64::consts::PI / 30.0,
            );
            let mut sim = Simulation::new(model);
            sim.advance(2560, &mut |_: &SampleView<'_>| {}).unwrap();
            let mut x = Vec::new();
            sim.advance(51200, &mut |v: &SampleView<'_>| x.push(v.mesh_force_n[idx]))
                .unwrap();
            let spec = averaged_spectrum(&x, 51200.0, 8192);
            let p = find_peaks(
                &spec,
                &Basis::from(&f),
                &PeakOptions {
                    max_peaks: 15,
                    label: gearbox_twin::studies::peaks::LabelOptions {
                        sample_rate_hz: Some(51200.0),
                        ..Default::default()
                    },
                    ..Default::default()
                },
            );
            println!("{name}:");
            for q in p {
                println!(
                    "  {:9.2} Hz {:10.3} N  {:>16} err {:6.2} Hz {}",
                    q.frequency_hz,
                    q.amplitude,
                    q.label.text(),
                    q.label.error_hz,
                    if q.label.within_tolerance {
                        ""
                    } else {
                        "(unexplained)"
                    }
                );
            }
        }
    }
}
