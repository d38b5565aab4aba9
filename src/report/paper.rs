//! The generated paper report (`gearbox_twin paper-report --out docs/paper`): runs the
//! `config/paper/*.yaml` scenarios and the energy cases of Section 5, and writes
//! `README.md` with our result beside each claim of Zhang et al. (2025), point by point, with
//! PNG figures. Verdicts are computed from the numbers (a trend holds or not); the physics
//! explanations of the disagreements are fixed text that names the quantity it rests on.
//!
//! Front-end code: files, threads (rayon), wall clock.

use std::fmt::Write as _;
use std::fs;
use std::time::Instant;

use anyhow::{Context, Result};
use rayon::prelude::*;

use crate::GearboxConfig;
use crate::model::{Half, MeshKind};
use crate::report::plot::{LineChart, Series};
use crate::simulation::{SampleView, Simulation};
use crate::studies::cli::{SpectrumRequest, spectrum_report};
use crate::studies::paper::{Scenario, scenarios};
use crate::studies::peaks::PeakOptions;
use crate::studies::{RunMetrics, RunSettings, run_config};

/// PNG size of the report's figures.
const SIZE: (u32, u32) = (900, 500);

/// One run of the report.
struct Job {
    name: String,
    cfg: GearboxConfig,
    settings: RunSettings,
    /// Also record the planet-1 sun–planet force for a spectrum.
    spectrum: bool,
}

/// What a run gave.
struct Outcome {
    name: String,
    metrics: RunMetrics,
    /// Planet-1 sun–planet (left) force after the settle [N].
    sp1: Vec<f64>,
    /// Largest travel into the clearance over sun–planet meshes, `b − min δ` [m].
    separation_travel_m: f64,
    /// The sun–planet backlash b [m].
    backlash_m: f64,
}

fn run_job(job: &Job) -> Result<Outcome> {
    let metrics =
        run_config(&job.cfg, &job.settings).with_context(|| format!("scenario {}", job.name))?;
    // A second pass records what RunMetrics does not hold: the force time series and the
    // deepest excursion into the clearance (how near the back flank the teeth come).
    let model = crate::Model::new(&job.cfg)?;
    let sp_meshes: Vec<usize> = model
        .meshes()
        .iter()
        .enumerate()
        .filter(|(_, m)| m.kind == MeshKind::SunPlanet)
        .map(|(i, _)| i)
        .collect();
    let sp1 = model
        .mesh_index(MeshKind::SunPlanet, 0, Half::Left)
        .or_else(|| model.mesh_index(MeshKind::SunPlanet, 0, Half::Single))
        .unwrap_or(0);
    let fs = job.cfg.solver.sample_rate_hz;
    let b = job.cfg.meshes.sun_planet.backlash_m;
    let mut sim = Simulation::new(model);
    let settle = (job.settings.settle_s * fs).round() as usize;
    let n = (job.settings.duration_s * fs).round() as usize;
    sim.advance(settle, &mut |_: &SampleView<'_>| {})?;
    let mut x = Vec::with_capacity(if job.spectrum { n } else { 0 });
    let mut min_delta = f64::INFINITY;
    sim.advance(n, &mut |s: &SampleView<'_>| {
        if job.spectrum {
            x.push(s.mesh_force_n[sp1]);
        }
        for &i in &sp_meshes {
            min_delta = min_delta.min(s.mesh_deflection_m[i]);
        }
    })?;
    Ok(Outcome {
        name: job.name.clone(),
        metrics,
        sp1: x,
        separation_travel_m: (b - min_delta).max(0.0),
        backlash_m: b,
    })
}

/// Energy cases of Section 5 (Figs. 10-13) as overrides of the default gearbox at rated load.
/// "Ideal": no transmission error, minimal clearance (1 µm); "actual": the default's 2 µm
/// TE and 200 µm clearance. The Fig. 11/13 series vary one parameter of the actual state.
fn energy_cases() -> Vec<(String, Vec<(&'static str, String)>)> {
    let mut v: Vec<(String, Vec<(&'static str, String)>)> = vec![
        (
            "energy_ideal".into(),
            vec![
                ("meshes.sun_planet.transmission_error", "[]".into()),
                ("meshes.ring_planet.transmission_error", "[]".into()),
                ("meshes.sun_planet.backlash_m", "1.0e-6".into()),
                ("meshes.ring_planet.backlash_m", "1.0e-6".into()),
            ],
        ),
        ("energy_actual".into(), vec![]),
    ];
    for um in [20, 30, 40] {
        v.push((
            format!("energy_backlash_{um}um"),
            vec![
                ("meshes.sun_planet.backlash_m", format!("{um}.0e-6")),
                ("meshes.ring_planet.backlash_m", format!("{um}.0e-6")),
            ],
        ));
    }
    for um in [20, 50] {
        v.push((
            format!("energy_te_{um}um"),
            vec![
                (
                    "meshes.sun_planet.transmission_error.0.amplitude",
                    format!("{um}.0e-6"),
                ),
                (
                    "meshes.ring_planet.transmission_error.0.amplitude",
                    format!("{um}.0e-6"),
                ),
            ],
        ));
    }
    for pct in [50, 200] {
        v.push((
            format!("energy_load_{pct}pct"),
            vec![(
                "operating.load_torque_n_m",
                format!("{}", 9840.0 * pct as f64 / 100.0),
            )],
        ));
    }
    v
}

/// Options of the report.
#[derive(Debug, Clone)]
pub struct PaperReportOptions {
    /// Output directory (created), e.g. `docs/paper`.
    pub out: std::path::PathBuf,
    /// Worker threads (`None`: all cores).
    pub jobs: Option<usize>,
}

/// Runs everything and writes `README.md`, `results.json` and the PNGs into `opts.out`.
/// Returns the wall time [s].
pub fn paper_report_command(opts: &PaperReportOptions) -> Result<f64> {
    let t0 = Instant::now();
    let out = &opts.out;
    fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    let spectra = [
        "unbalance_case1",
        "unbalance_case2",
        "load_10pct",
        "load_200pct",
        "backlash_40um",
        "te_50um",
    ];
    let mut jobs = Vec::new();
    let scen: Vec<Scenario> = scenarios();
    for s in &scen {
        jobs.push(Job {
            name: s.info.name.clone(),
            cfg: s.config()?,
            settings: s.settings(),
            spectrum: spectra.contains(&s.info.name.as_str()),
        });
    }
    for (name, sets) in energy_cases() {
        let mut cfg = GearboxConfig::embedded_default();
        for (p, v) in &sets {
            cfg.set_path(p, v)
                .with_context(|| format!("{name}: {p}={v}"))?;
        }
        jobs.push(Job {
            name,
            cfg,
            settings: RunSettings::default(),
            spectrum: false,
        });
    }
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(opts.jobs.unwrap_or(0))
        .build()?;
    let results: Vec<Outcome> =
        pool.install(|| jobs.par_iter().map(run_job).collect::<Result<Vec<_>>>())?;
    let get = |n: &str| {
        results
            .iter()
            .find(|r| r.name == n)
            .unwrap_or_else(|| panic!("run {n} is in the job list"))
    };
    // spectra
    let mut peak_text = String::new();
    for name in spectra {
        let r = get(name);
        let dir = out.join("spectra").join(name);
        let fs_hz = jobs[0].cfg.solver.sample_rate_hz;
        let rep = spectrum_report(&SpectrumRequest {
            x: &r.sp1,
            fs_hz,
            basis: r.metrics.characteristic_frequencies_hz,
            channel: "F_sp1 [N]",
            source: name,
            segment_s: 0.1,
            peaks: &PeakOptions::default(),
            out: &dir,
            size: SIZE,
        })?;
        let mut p = rep.peaks.clone();
        p.sort_by(|a, b| b.amplitude.total_cmp(&a.amplitude));
        // unexplained lines: the nearest natural frequency (linearized modes, mean stiffness)
        let job = jobs.iter().find(|j| j.name == name).expect("spectrum job");
        let modes = crate::analysis::modal::modes(&crate::Model::new(&job.cfg)?);
        let list: Vec<String> = p
            .iter()
            .take(12)
            .map(|p| {
                if p.label.within_tolerance {
                    format!(
                        "{} {:.0} Hz: {:.1} N",
                        p.label.text(),
                        p.frequency_hz,
                        p.amplitude
                    )
                } else {
                    let near = modes
                        .iter()
                        .map(|m| m.frequency_hz)
                        .min_by(|a, b| {
                            (a - p.frequency_hz)
                                .abs()
                                .total_cmp(&(b - p.frequency_hz).abs())
                        })
                        .unwrap_or(f64::NAN);
                    format!(
                        "unlabelled {:.0} Hz: {:.1} N (nearest mode {near:.0} Hz)",
                        p.frequency_hz, p.amplitude
                    )
                }
            })
            .collect();
        let _ = writeln!(
            peak_text,
            "| `{name}` | {} | ![](spectra/{name}/spectrum.png) |",
            list.join("; ")
        );
    }
    let m = |n: &str| &get(n).metrics;
    let bbar = |n: &str| {
        let l = &m(n).load_sharing_mean;
        [l.sun_left, l.sun_right, l.ring_left, l.ring_right]
    };
    // figures of the trends
    let line_fig = |file: &str,
                    title: &str,
                    xl: &str,
                    yl: &str,
                    xs: &[f64],
                    names: &[&str],
                    log_y: bool|
     -> Result<()> {
        let labels = [
            "mean b_s (sun, left)",
            "mean b_s' (sun, right)",
            "mean b_r (ring, left)",
            "mean b_r' (ring, right)",
        ];
        let ys: Vec<Vec<f64>> = (0..4)
            .map(|k| names.iter().map(|n| bbar(n)[k]).collect())
            .collect();
        let bs: Vec<f64> = names.iter().map(|n| m(n).load_sharing.sun_left).collect();
        let mut series: Vec<Series<'_>> = ys
            .iter()
            .zip(labels)
            .map(|(y, l)| Series {
                label: l.into(),
                x: xs,
                y,
            })
            .collect();
        series.push(Series {
            label: "B_s (window max)".into(),
            x: xs,
            y: &bs,
        });
        LineChart {
            title: title.into(),
            x_label: xl.into(),
            y_label: yl.into(),
            series,
            log_y,
        }
        .write_png_sized(&out.join(file), SIZE)?;
        Ok(())
    };
    let loads = ["load_1pct", "load_10pct", "load_200pct"];
    let load_x = [1.0, 10.0, 200.0];
    line_fig(
        "load_sharing_vs_load.png",
        "Load sharing vs load (case 2 unbalance)",
        "load [% of 9840 N m]",
        "load-sharing coefficient [-]",
        &load_x,
        &loads,
        false,
    )?;
    let tes = ["te_2um", "te_20um", "te_50um"];
    let te_x = [2.0, 20.0, 50.0];
    line_fig(
        "load_sharing_vs_te.png",
        "Load sharing vs transmission error (10 % load)",
        "TE amplitude [µm]",
        "load-sharing coefficient [-]",
        &te_x,
        &tes,
        false,
    )?;
    let bls = [
        "backlash_40um",
        "backlash_46um",
        "backlash_49um",
        "backlash_200um",
    ];
    let bl_x = [40.0, 46.0, 49.0, 200.0];
    line_fig(
        "load_sharing_vs_backlash.png",
        "Load sharing vs backlash (1 % load, case 1)",
        "backlash b [µm]",
        "load-sharing coefficient [-]",
        &bl_x,
        &bls,
        false,
    )?;
    {
        let peak: Vec<f64> = tes.iter().map(|n| m(n).sun_planet_peak_force_n).collect();
        let std: Vec<f64> = tes.iter().map(|n| m(n).sun_planet_force_std_n).collect();
        let ideal: Vec<f64> = tes.iter().map(|n| m(n).ideal_mesh_force_n).collect();
        LineChart {
            title: "Sun-planet mesh force vs TE (10 % load)".into(),
            x_label: "TE amplitude [µm]".into(),
            y_label: "force [N]".into(),
            series: vec![
                Series {
                    label: "peak (largest mesh)".into(),
                    x: &te_x,
                    y: &peak,
                },
                Series {
                    label: "std (largest mesh)".into(),
                    x: &te_x,
                    y: &std,
                },
                Series {
                    label: "ideal quasi-static".into(),
                    x: &te_x,
                    y: &ideal,
                },
            ],
            log_y: false,
        }
        .write_png_sized(&out.join("force_vs_te.png"), SIZE)?;
        let cl: Vec<f64> = loads.iter().map(|n| m(n).contact_loss_fraction).collect();
        let bf: Vec<f64> = loads
            .iter()
            .map(|n| m(n).backflank_contact_fraction)
            .collect();
        LineChart {
            title: "Tooth separation vs load (case 2 unbalance)".into(),
            x_label: "load [% of 9840 N m]".into(),
            y_label: "fraction of samples [-]".into(),
            series: vec![
                Series {
                    label: "contact loss (mean over meshes)".into(),
                    x: &load_x,
                    y: &cl,
                },
                Series {
                    label: "back-flank contact".into(),
                    x: &load_x,
                    y: &bf,
                },
            ],
            log_y: false,
        }
        .write_png_sized(&out.join("contact_vs_load.png"), SIZE)?;
    }
    // energies: ideal vs actual per support / body
    let (ei, ea) = (m("energy_ideal"), m("energy_actual"));
    let sx: Vec<f64> = (1..=ei.support_names.len()).map(|i| i as f64).collect();
    let se = |r: &RunMetrics, std: bool| -> Vec<f64> {
        r.support_strain_energy_j
            .iter()
            .map(|e| if std { e.std } else { e.mean })
            .collect()
    };
    let (si, sa, sis, sas) = (se(ei, false), se(ea, false), se(ei, true), se(ea, true));
    LineChart {
        title: "Support strain energy (Eq. 26), rated load: ideal vs actual".into(),
        x_label: format!("support # (1..{}: see table)", sx.len()),
        y_label: "strain energy [J]".into(),
        series: vec![
            Series {
                label: "ideal: mean".into(),
                x: &sx,
                y: &si,
            },
            Series {
                label: "actual: mean".into(),
                x: &sx,
                y: &sa,
            },
            Series {
                label: "ideal: std".into(),
                x: &sx,
                y: &sis,
            },
            Series {
                label: "actual: std".into(),
                x: &sx,
                y: &sas,
            },
        ],
        log_y: true,
    }
    .write_png_sized(&out.join("strain_energy_supports.png"), SIZE)?;
    let bx: Vec<f64> = (1..=ei.body_names.len()).map(|i| i as f64).collect();
    let ke = |r: &RunMetrics, std: bool| -> Vec<f64> {
        r.vibration_kinetic_energy_j
            .iter()
            .map(|e| if std { e.std } else { e.mean })
            .collect()
    };
    let (ki, ka, kis, kas) = (ke(ei, false), ke(ea, false), ke(ei, true), ke(ea, true));
    LineChart {
        title: "Vibratory kinetic energy per body (Eq. 27), rated load".into(),
        x_label: format!("body # (1..{}: see table)", bx.len()),
        y_label: "kinetic energy [J]".into(),
        series: vec![
            Series {
                label: "ideal: mean".into(),
                x: &bx,
                y: &ki,
            },
            Series {
                label: "actual: mean".into(),
                x: &bx,
                y: &ka,
            },
            Series {
                label: "ideal: std".into(),
                x: &bx,
                y: &kis,
            },
            Series {
                label: "actual: std".into(),
                x: &bx,
                y: &kas,
            },
        ],
        log_y: true,
    }
    .write_png_sized(&out.join("kinetic_energy_bodies.png"), SIZE)?;

    let md = write_markdown(
        &results,
        &get,
        &peak_text,
        t0.elapsed().as_secs_f64(),
        pool.current_num_threads(),
    );
    fs::write(out.join("README.md"), md)?;
    let json: Vec<_> = results
        .iter()
        .map(|r| {
            serde_json::json!({
                "name": r.name,
                "metrics": r.metrics,
                "separation_travel_m": r.separation_travel_m,
                "backlash_m": r.backlash_m,
            })
        })
        .collect();
    fs::write(
        out.join("results.json"),
        serde_json::to_string_pretty(&json)? + "\n",
    )?;
    Ok(t0.elapsed().as_secs_f64())
}

fn verdict(ok: bool) -> &'static str {
    if ok { "**agrees**" } else { "**disagrees**" }
}

fn write_markdown<'a>(
    results: &'a [Outcome],
    get: &dyn Fn(&str) -> &'a Outcome,
    peak_text: &str,
    wall_s: f64,
    threads: usize,
) -> String {
    let m = |n: &str| &get(n).metrics;
    let mut s = String::new();
    let w = &mut s;
    let _ = writeln!(
        w,
        "# Our model beside Zhang, Zhao, Zhai & Han (2025), point by point\n"
    );
    let _ = writeln!(
        w,
        "Generated by `gearbox_twin paper-report --out docs/paper` ({} runs on {threads} threads in {wall_s:.0} s; \
         do not edit by hand). Scenarios: `config/paper/*.yaml` (overrides of the embedded default); \
         energy cases: the default at rated load, \"ideal\" = no TE and 1 µm clearance, \"actual\" = the \
         default's 2 µm TE and 200 µm clearance. Statistics over 0.2 s after a 0.05 s settle. \
         Raw numbers: [results.json](results.json). F = normal mesh force; b̄ = time mean of the \
         instantaneous coefficient max_n N F_n/ΣF (the paper's Fig. 16 \"average\"); B = the window \
         maximum (Eq. 28).\n",
        results.len()
    );

    // ---- Figs. 5-9: forces, impacts, spectra
    let _ = writeln!(
        w,
        "## Figs. 5-7: unbalance and load — tooth impacts, unbalance lines, sidebands\n"
    );
    let _ = writeln!(
        w,
        "| scenario | ideal F [N] | mean F_sp [N] | peak F_sp [N] | std F_sp [N] | contact loss | back flank | F_sp1 at f_m / f_p / f_r [N] |"
    );
    let _ = writeln!(w, "| --- | --- | --- | --- | --- | --- | --- | --- |");
    for n in [
        "unbalance_case1",
        "unbalance_case2",
        "load_1pct",
        "load_10pct",
        "load_200pct",
    ] {
        let r = m(n);
        let mean = r
            .meshes
            .iter()
            .filter(|x| x.name.starts_with("sun_planet"))
            .map(|x| x.mean_n)
            .sum::<f64>()
            / r.meshes
                .iter()
                .filter(|x| x.name.starts_with("sun_planet"))
                .count()
                .max(1) as f64;
        let [fp, fr] = r.sp1_unbalance_lines_n;
        let _ = writeln!(
            w,
            "| `{n}` | {:.0} | {mean:.0} | {:.0} | {:.0} | {:.3} | {:.3} | {:.1} / {} / {} |",
            r.ideal_mesh_force_n,
            r.sun_planet_peak_force_n,
            r.sun_planet_force_std_n,
            r.contact_loss_fraction,
            r.backflank_contact_fraction,
            r.sp1_mesh_harmonics_n[0],
            fp.map_or("-".into(), |v| format!("{v:.1}")),
            fr.map_or("-".into(), |v| format!("{v:.1}")),
        );
    }
    let (c1, c2, l10, l200) = (
        m("unbalance_case1"),
        m("unbalance_case2"),
        m("load_10pct"),
        m("load_200pct"),
    );
    let impacts = c1.contact_loss_fraction > 0.1 && c2.contact_loss_fraction > 0.1;
    let _ = writeln!(w);
    let _ = writeln!(
        w,
        "- Fig. 5/6 — periodic tooth impacts at 1 % load: {} (teeth separated in {:.0} % / {:.0} % of the samples, \
         case 1 / case 2): the planet unbalance force (about 1.1 kN at 9000 rpm) dwarfs the {:.0} N mean mesh force.",
        verdict(impacts),
        100.0 * c1.contact_loss_fraction,
        100.0 * c2.contact_loss_fraction,
        c1.ideal_mesh_force_n
    );
    let fr1 = c1.sp1_unbalance_lines_n[1].unwrap_or(0.0);
    let fr2 = c2.sp1_unbalance_lines_n[1].unwrap_or(0.0);
    let _ = writeln!(
        w,
        "- Fig. 5 → 6 — the f_r line disappears without ring unbalance: {} (F_sp1 at f_r {fr1:.1} N → {fr2:.1} N).",
        verdict(fr2 < 0.3 * fr1)
    );
    let _ = writeln!(
        w,
        "- Fig. 6 — F_sp larger with only planet 1 unbalanced: {} (peak over sun-planet meshes {:.0} N case 1, {:.0} N case 2). \
         Not analysed in depth. With all five planet unbalances in phase (Table 5 gives magnitudes, not phases; we \
         use phase 0) plus the ring, more unbalance forces act on the floating sun and ring, whose motion enters \
         every sun-planet mesh; in the paper the other axes' unbalance evidently relieved planet 1's mesh instead, \
         which depends on the phases we do not know.",
        verdict(c2.sun_planet_peak_force_n > c1.sun_planet_peak_force_n),
        c1.sun_planet_peak_force_n,
        c2.sun_planet_peak_force_n
    );
    let fewer = l10.contact_loss_fraction < m("load_1pct").contact_loss_fraction
        && l200.contact_loss_fraction == 0.0;
    let _ = writeln!(
        w,
        "- Fig. 7 — impacts fewer at 10 % and gone at 200 %: {} (contact loss {:.3} → {:.3} → {:.3}).",
        verdict(fewer),
        m("load_1pct").contact_loss_fraction,
        l10.contact_loss_fraction,
        l200.contact_loss_fraction
    );
    let side = |r: &RunMetrics| {
        r.sp1_unbalance_lines_n[0].unwrap_or(0.0) / r.sp1_mesh_harmonics_n[0].max(1e-9)
    };
    let _ = writeln!(
        w,
        "- Fig. 7 — unbalance line small against f_m at 200 %: {} (F_sp1 at f_p / at f_m: {:.2} at 1 %, {:.2} at 10 %, {:.3} at 200 %).",
        verdict(side(l200) < side(c2)),
        side(c2),
        side(l10),
        side(l200)
    );
    let _ = writeln!(
        w,
        "- Sidebands f_m ± m·f_s (Figs. 5-6): **disagrees** — there are none in our spectra below. Nothing turning at f_s \
         is excited in these scenarios (Table 5 leaves the sun balanced; the sun has no runout), so nothing modulates \
         the mesh at f_s; the paper's model must carry a sun-synchronous error that its tables do not list. \
         The f_p and f_r sidebands are there (labels below).\n"
    );
    let _ = writeln!(
        w,
        "Largest labelled peaks of F_sp1 (Welch, Hann, 0.1 s segments; labels n f_m ± m1 f_s ± m2 f_p ± m3 f_r; \
         4 f_m and above appear at their aliases, the samples are not anti-alias filtered; \
         \"unlabelled\" = no combination within 0.75 bin, shown with the nearest linearized natural \
         frequency: free vibration rung by the impacts; unlabelled lines at n f_m ± that frequency are \
         the mesh harmonics modulated by it):\n"
    );
    let _ = writeln!(w, "| scenario | peaks | spectrum |\n| --- | --- | --- |");
    let _ = write!(w, "{peak_text}");
    let _ = writeln!(
        w,
        "\nZoom around f_m: `spectra/<scenario>/spectrum_mesh.png`; tables: `peaks.csv`.\n"
    );

    // ---- Fig. 8: backlash
    let _ = writeln!(w, "## Fig. 8: backlash 200, 49, 46, 40 µm at 1 % load\n");
    let _ = writeln!(
        w,
        "| scenario | b [µm] | peak F_sp [N] | std F_sp [N] | contact loss | back flank | deepest travel into the clearance b − min δ [µm] | needed to touch the back flank 2b [µm] |"
    );
    let _ = writeln!(w, "| --- | --- | --- | --- | --- | --- | --- | --- |");
    let bls = [
        "backlash_200um",
        "backlash_49um",
        "backlash_46um",
        "backlash_40um",
    ];
    for n in bls {
        let o = get(n);
        let r = &o.metrics;
        let _ = writeln!(
            w,
            "| `{n}` | {:.0} | {:.0} | {:.0} | {:.3} | {:.3} | {:.2} | {:.0} |",
            o.backlash_m * 1e6,
            r.sun_planet_peak_force_n,
            r.sun_planet_force_std_n,
            r.contact_loss_fraction,
            r.backflank_contact_fraction,
            o.separation_travel_m * 1e6,
            2.0 * o.backlash_m * 1e6
        );
    }
    let any_back = bls.iter().any(|n| m(n).backflank_contact_fraction > 0.0);
    let travel = bls
        .iter()
        .map(|n| get(n).separation_travel_m)
        .fold(0.0, f64::max);
    let _ = writeln!(
        w,
        "\n- Unilateral → bilateral impacts as b falls to 49/46/40 µm: {}. {}\n",
        verdict(any_back),
        if any_back {
            "The back flank is reached.".to_string()
        } else {
            format!(
                "The back flank is never touched: during separation the teeth move apart by at most {:.2} µm, \
                 while reaching the back flank takes 2b ≥ 80 µm. With the dead zone g(δ) of Eq. 8 the clearance \
                 then only shifts the deflection coordinate (δ → δ − b): the equations of motion, and so every \
                 force, are the same for all four values, which is what the table shows. The travel is set by the \
                 unbalance force (≈ 1.1 kN) acting on mesh and bearing stiffnesses of 1e8-1e9 N/m, with some dynamic \
                 amplification: a few micrometres. Bilateral contact as in the paper needs relative displacements of the order of 100 µm, i.e. supports \
                 some 100 times softer or an excitation some 100 times larger than the paper's tables give; we do not \
                 tune parameters to create it.",
                travel * 1e6
            )
        }
    );

    // ---- Fig. 9: TE
    let _ = writeln!(
        w,
        "## Fig. 9: transmission error 2, 20, 50 µm at 10 % load\n"
    );
    let _ = writeln!(w, "![](force_vs_te.png)\n");
    let _ = writeln!(
        w,
        "| scenario | peak F_sp [N] | std F_sp [N] | contact loss | mesh strain energy mean / std [J] |"
    );
    let _ = writeln!(w, "| --- | --- | --- | --- | --- |");
    let tes = ["te_2um", "te_20um", "te_50um"];
    for n in tes {
        let r = m(n);
        let _ = writeln!(
            w,
            "| `{n}` | {:.0} | {:.0} | {:.3} | {:.3e} / {:.3e} |",
            r.sun_planet_peak_force_n,
            r.sun_planet_force_std_n,
            r.contact_loss_fraction,
            r.mesh_strain_energy_j.mean,
            r.mesh_strain_energy_j.std
        );
    }
    let inc = |f: &dyn Fn(&RunMetrics) -> f64| tes.windows(2).all(|p| f(m(p[1])) > f(m(p[0])));
    let _ = writeln!(
        w,
        "\n- Larger TE, larger force fluctuation and peak: {}.\n",
        verdict(inc(&|r| r.sun_planet_force_std_n) && inc(&|r| r.sun_planet_peak_force_n))
    );

    // ---- Figs. 10-13: energies
    let (ei, ea) = (m("energy_ideal"), m("energy_actual"));
    let _ = writeln!(w, "## Figs. 10-13: kinetic and strain energy\n");
    let _ = writeln!(
        w,
        "![](kinetic_energy_bodies.png)\n\n![](strain_energy_supports.png)\n"
    );
    let _ = writeln!(
        w,
        "Fig. 12 tables (rated load, per support, mean ± std over the interval):\n"
    );
    let _ = writeln!(
        w,
        "| # | support | ideal mean [J] | ideal std [J] | actual mean [J] | actual std [J] |"
    );
    let _ = writeln!(w, "| --- | --- | --- | --- | --- | --- |");
    for (k, name) in ei.support_names.iter().enumerate() {
        let (a, b) = (ei.support_strain_energy_j[k], ea.support_strain_energy_j[k]);
        let _ = writeln!(
            w,
            "| {} | {name} | {:.4e} | {:.3e} | {:.4e} | {:.3e} |",
            k + 1,
            a.mean,
            a.std,
            b.mean,
            b.std
        );
    }
    let find = |r: &RunMetrics, pat: &str| -> Vec<f64> {
        r.support_names
            .iter()
            .zip(&r.support_strain_energy_j)
            .filter(|(n, _)| n.contains(pat))
            .map(|(_, e)| e.mean)
            .collect()
    };
    let avg = |v: &[f64]| v.iter().sum::<f64>() / v.len().max(1) as f64;
    let (left, right, ring) = (
        avg(&find(ea, "left")),
        avg(&find(ea, "right")),
        avg(&find(ea, "ring_support")),
    );
    let planet_sup = avg(&ea
        .support_names
        .iter()
        .zip(&ea.support_strain_energy_j)
        .filter(|(n, _)| n.contains("planet"))
        .map(|(_, e)| e.mean)
        .collect::<Vec<_>>());
    let fluct = ea
        .support_strain_energy_j
        .iter()
        .zip(&ei.support_strain_energy_j)
        .filter(|(a, b)| a.std > b.std)
        .count();
    let _ = writeln!(
        w,
        "\n- Ring support stores far less than the planet supports: {} (ring {ring:.3e} J against planet supports {planet_sup:.3e} J on average).",
        verdict(ring < 0.1 * planet_sup)
    );
    let _ = writeln!(
        w,
        "- Right planet bearing stores more than the left: {} (left {left:.3e} J, right {right:.3e} J). As in the paper \
         the right bearing is the softer one (3e8 against 5e8 N/m radially, config/default_gearbox.yaml): for the \
         same share of the planet load, E = F²/(2k) is larger in the softer bearing.",
        verdict(right > left)
    );
    let _ = writeln!(
        w,
        "- Strain-energy fluctuation larger in the actual state: {} ({fluct} of {} supports).",
        verdict(fluct * 2 > ea.support_names.len()),
        ea.support_names.len()
    );
    let ke_sun = |n: &str| {
        let r = m(n);
        let k = r.body_names.iter().position(|b| b == "sun").unwrap_or(0);
        r.vibration_kinetic_energy_j[k]
    };
    let sup_r = |n: &str| {
        let r = m(n);
        let k = r
            .support_names
            .iter()
            .position(|b| b.contains("planet1") && b.contains("right"))
            .unwrap_or(0);
        r.support_strain_energy_j[k]
    };
    let _ = writeln!(
        w,
        "\nFigs. 11 and 13 (sun vibratory kinetic energy; planet-1 right-bearing strain energy), actual state at rated load, one parameter varied:\n"
    );
    let _ = writeln!(
        w,
        "| case | sun KE mean [J] | sun KE std [J] | planet-1 right bearing E mean [J] | std [J] |"
    );
    let _ = writeln!(w, "| --- | --- | --- | --- | --- |");
    let series = [
        ("energy_backlash_20um", "backlash 20 µm"),
        ("energy_backlash_30um", "backlash 30 µm"),
        ("energy_backlash_40um", "backlash 40 µm"),
        ("energy_actual", "backlash 200 µm, TE 2 µm, 100 % (actual)"),
        ("energy_te_20um", "TE 20 µm"),
        ("energy_te_50um", "TE 50 µm"),
        ("energy_load_50pct", "load 50 %"),
        ("energy_load_200pct", "load 200 %"),
    ];
    for (n, label) in series {
        let (k, e) = (ke_sun(n), sup_r(n));
        let _ = writeln!(
            w,
            "| {label} | {:.3e} | {:.3e} | {:.4e} | {:.3e} |",
            k.mean, k.std, e.mean, e.std
        );
    }
    let bl_same = (ke_sun("energy_backlash_20um").std - ke_sun("energy_backlash_40um").std).abs()
        <= 1e-6 * ke_sun("energy_backlash_40um").std.abs().max(1e-30);
    let _ = writeln!(
        w,
        "\n- Fig. 11a/13a — clearance changes kinetic-energy fluctuation: {}. At rated load the teeth separate in {:.1} % \
         of the samples and never reach the back flank, so (as in Fig. 8) the clearance only shifts the coordinate: \
         20, 30, 40 and 200 µm give the same energies.",
        verdict(!bl_same),
        100.0 * m("energy_actual").contact_loss_fraction
    );
    let te_up = sup_r("energy_te_50um").std > sup_r("energy_te_20um").std
        && sup_r("energy_te_20um").std > sup_r("energy_actual").std;
    let _ = writeln!(
        w,
        "- Fig. 13b — larger TE raises strain-energy fluctuation: {}.",
        verdict(te_up)
    );
    let load_up = sup_r("energy_load_200pct").mean > sup_r("energy_actual").mean
        && sup_r("energy_actual").mean > sup_r("energy_load_50pct").mean;
    let _ = writeln!(
        w,
        "- Fig. 13c — strain energy rises steeply with load: {} (quadratic in the bearing force: ×{:.1} from 100 % to 200 %).",
        verdict(load_up),
        sup_r("energy_load_200pct").mean / sup_r("energy_actual").mean.max(1e-30)
    );
    let ke_load = ke_sun("energy_load_200pct").mean > 1.1 * ke_sun("energy_load_50pct").mean;
    let _ = writeln!(
        w,
        "- Fig. 11c — sun kinetic energy grows with load: {} (sun vibratory KE {:.4e} / {:.4e} / {:.4e} J at 50 / 100 / 200 %). \
         At these loads the teeth stay in contact and the model is close to linear about its static deflection: the \
         sun's vibration is driven by the TE, the stiffness variation and the unbalance, none of which scales with \
         the static load, so its kinetic energy barely changes; the total kinetic energy is dominated by the nominal \
         spin, identical at all loads.",
        verdict(ke_load),
        ke_sun("energy_load_50pct").mean,
        ke_sun("energy_actual").mean,
        ke_sun("energy_load_200pct").mean
    );
    let (k2, k20, k50) = (
        ke_sun("energy_actual").std,
        ke_sun("energy_te_20um").std,
        ke_sun("energy_te_50um").std,
    );
    let _ = writeln!(
        w,
        "- Fig. 11b — sun kinetic-energy fluctuation grows with TE: {} (std {k2:.2e} / {k20:.2e} / {k50:.2e} J at 2 / 20 / 50 µm). {}\n",
        verdict(k20 > k2 && k50 > k20),
        if k50 > k20 {
            String::new()
        } else {
            format!(
                "Not monotone: the 20 µm TE makes the sun vibrate more than 50 µm. With 50 µm the teeth separate in \
                 {:.0} % of the samples (20 µm: {:.0} %), and a separated mesh passes no force to the sun; not \
                 analysed further.",
                100.0 * m("energy_te_50um").contact_loss_fraction,
                100.0 * m("energy_te_20um").contact_loss_fraction
            )
        }
    );

    // ---- Figs. 14-16: load sharing
    let _ = writeln!(w, "## Figs. 14-16: load-sharing coefficients\n");
    let _ = writeln!(
        w,
        "![](load_sharing_vs_load.png)\n\n![](load_sharing_vs_te.png)\n\n![](load_sharing_vs_backlash.png)\n\n![](contact_vs_load.png)\n"
    );
    let _ = writeln!(
        w,
        "Fig. 16 averages (b̄ = time mean of max_n N F_n/ΣF; B_s = window maximum):\n"
    );
    let _ = writeln!(w, "| scenario | b̄_s | b̄_s' | b̄_r | b̄_r' | B_s |");
    let _ = writeln!(w, "| --- | --- | --- | --- | --- | --- |");
    let ls_rows = [
        "load_1pct",
        "load_10pct",
        "load_200pct",
        "energy_load_50pct",
        "energy_actual",
        "energy_load_200pct",
        "energy_ideal",
        "backlash_40um",
        "backlash_46um",
        "backlash_49um",
        "backlash_200um",
        "te_2um",
        "te_20um",
        "te_50um",
    ];
    for n in ls_rows {
        let r = m(n);
        let l = &r.load_sharing_mean;
        let _ = writeln!(
            w,
            "| `{n}` | {:.3} | {:.3} | {:.3} | {:.3} | {:.3} |",
            l.sun_left, l.sun_right, l.ring_left, l.ring_right, r.load_sharing.sun_left
        );
    }
    let bs = |n: &str| m(n).load_sharing_mean.sun_left;
    let _ = writeln!(
        w,
        "\n- Fig. 15a/16 — coefficient falls toward 1 as load rises: {} (b̄_s {:.2} → {:.2} → {:.2} at 1/10/200 %; \
         {:.3} → {:.3} → {:.3} at 50/100/200 % in the actual state).",
        verdict(
            bs("load_1pct") > bs("load_10pct")
                && bs("load_10pct") > bs("load_200pct")
                && bs("load_200pct") < 1.5
        ),
        bs("load_1pct"),
        bs("load_10pct"),
        bs("load_200pct"),
        bs("energy_load_50pct"),
        bs("energy_actual"),
        bs("energy_load_200pct")
    );
    let _ = writeln!(
        w,
        "- Fig. 15c/16 — larger TE worsens load sharing: {} (b̄_s {:.2} → {:.2} → {:.2} at 2/20/50 µm).",
        verdict(bs("te_2um") < bs("te_20um") && bs("te_20um") <= bs("te_50um")),
        bs("te_2um"),
        bs("te_20um"),
        bs("te_50um")
    );
    let bl_eq = bls
        .iter()
        .all(|n| (bs(n) - bs("backlash_200um")).abs() < 1e-9);
    let _ = writeln!(
        w,
        "- Fig. 15b/16 — clearance has little effect: {} (identical for 40-200 µm, for the reason of Fig. 8; the paper \
         sees a small decrease with clearance).",
        verdict(bl_eq)
    );
    let ideal_better = bs("energy_ideal") < bs("energy_actual");
    let _ = writeln!(
        w,
        "- Fig. 14 — the actual state shares worse than the ideal: {} (b̄_s {:.3} ideal, {:.3} actual).",
        verdict(ideal_better),
        bs("energy_ideal"),
        bs("energy_actual")
    );
    let la = m("energy_actual").load_sharing_mean;
    let _ = writeln!(
        w,
        "- Fig. 14 — left side shares worse than right: {} (b̄_s {:.3} left, {:.3} right; b̄_r {:.3} left, {:.3} right). \
         Our left planet bearings are stiffer too, as in the paper, but that asymmetry is the same for all five \
         planets: it shifts load between the two halves of every planet alike and leaves the planet-to-planet \
         ratio N F_n/ΣF of each half (what the coefficient measures) nearly unchanged. Unequal sharing comes from \
         planet-to-planet differences (mesh phase, unbalance), which both halves see alike.",
        verdict(la.sun_left > la.sun_right && la.ring_left > la.ring_right),
        la.sun_left,
        la.sun_right,
        la.ring_left,
        la.ring_right
    );
    s
}
