//! The runs of the report: the job list (the paper's scenarios and the energy cases) and one
//! simulation per job.

use anyhow::{Context, Result};

use crate::model::{Half, MeshKind};
use crate::simulation::{SampleView, Simulation};
use crate::studies::paper::scenarios;
use crate::studies::{RunMetrics, RunSettings, run_config};
use crate::{GearboxConfig, ValidConfig};

/// The scenarios whose planet-1 sun–planet force spectrum the report shows, in table order.
pub(super) const SPECTRA: [&str; 6] = [
    "unbalance_case1",
    "unbalance_case2",
    "load_10pct",
    "load_200pct",
    "backlash_40um",
    "te_50um",
];

/// Unbalance case 1 with `unbalance.phase_reference: planet_position` (docs/model.md §5).
pub(super) const PLANET_POSITION_CASE: &str = "unbalance_case1_planet_position";

/// One run of the report.
pub(super) struct Job {
    pub(super) name: String,
    pub(super) cfg: ValidConfig,
    pub(super) settings: RunSettings,
    /// Also record the planet-1 sun–planet force for a spectrum.
    pub(super) spectrum: bool,
}

/// What a run gave.
pub(super) struct Outcome {
    pub(super) name: String,
    pub(super) metrics: RunMetrics,
    /// Planet-1 sun–planet (left) force after the settle [N].
    pub(super) sp1: Vec<f64>,
    /// Largest travel into the clearance over sun–planet meshes, `b − min δ` [m].
    pub(super) separation_travel_m: f64,
    /// The sun–planet backlash b [m].
    pub(super) backlash_m: f64,
}

/// The report's jobs: every paper scenario (with its own settings; a spectrum for those in
/// [`SPECTRA`]), then the energy cases at the default settings.
pub(super) fn report_jobs() -> Result<Vec<Job>> {
    let mut jobs = Vec::new();
    for s in &scenarios() {
        jobs.push(Job {
            name: s.info.name.clone(),
            cfg: s.config()?,
            settings: s.settings(),
            spectrum: SPECTRA.contains(&s.info.name.as_str()),
        });
    }
    // unbalance case 1 with the phases measured from each planet's own radial line (Table 5
    // gives magnitudes only): the other reading of the paper, beside the housing one
    let case1 = jobs
        .iter()
        .find(|j| j.name == "unbalance_case1")
        .context("the report's scenarios hold unbalance_case1")?;
    let mut relative: GearboxConfig = (*case1.cfg).clone();
    relative.set_path("unbalance.phase_reference", "planet_position")?;
    jobs.push(Job {
        name: PLANET_POSITION_CASE.into(),
        cfg: relative
            .validated()
            .context("unbalance case 1 with planet-position phases")?,
        settings: case1.settings.clone(),
        spectrum: false,
    });
    for (name, sets) in energy_cases() {
        let mut cfg = GearboxConfig::embedded_default();
        for (p, v) in &sets {
            cfg.set_path(p, v)
                .with_context(|| format!("{name}: {p}={v}"))?;
        }
        jobs.push(Job {
            cfg: cfg
                .validated()
                .with_context(|| format!("{name}: the energy case's config"))?,
            name,
            settings: RunSettings::default(),
            spectrum: false,
        });
    }
    Ok(jobs)
}

/// Runs `job`: its metrics, then a second pass for the force series and the clearance travel.
pub(super) fn run_job(job: &Job) -> Result<Outcome> {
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
pub(super) fn energy_cases() -> Vec<(String, Vec<(&'static str, String)>)> {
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
