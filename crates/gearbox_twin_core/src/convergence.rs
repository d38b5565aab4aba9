//! Convergence of the production solver (the fixed-step method) against the reference mode
//! (Dormand–Prince 5(4) with error control), with the acceptance metrics of issue 3:
//!
//! - *smooth* scenario (rated load): for every mesh force and every body acceleration, the RMS
//!   of the difference divided by the RMS of the reference's fluctuating part (mean removed);
//! - *impacting* scenario (1 % load with the paper's unbalance): relative differences of peak
//!   and RMS mesh force, of the contact-loss fraction and of the spectrum amplitudes at the
//!   first three mesh harmonics.

use crate::analysis::spectrum::amplitude_spectrum;
use crate::config::{ConfigError, GearboxConfig, SolverMethod, ValidConfig};
use crate::model::Model;
use crate::simulation::{SampleView, SimError, Simulation};

/// Why a comparison could not run.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ConvergenceError {
    /// A compared config (the method, substeps or tolerance set) is not valid, or its model
    /// does not build.
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// A run failed.
    #[error(transparent)]
    Sim(#[from] SimError),
}

/// Recorded signals of one run.
struct Record {
    force: Vec<Vec<f64>>,
    accel: Vec<Vec<f64>>,
    separated: Vec<u64>,
    n: u64,
}

fn record(cfg: &ValidConfig, settle_s: f64, dur_s: f64) -> Result<Record, ConvergenceError> {
    let model = Model::new(cfg)?;
    let nm = model.meshes().len();
    let nd = model.dof_count();
    let mut sim = Simulation::new(model);
    let fs = sim.sample_rate_hz();
    sim.advance((settle_s * fs).round() as usize, &mut |_: &SampleView<
        '_,
    >| {})?;
    let mut r = Record {
        force: vec![Vec::new(); nm],
        accel: vec![Vec::new(); nd],
        separated: vec![0; nm],
        n: 0,
    };
    sim.advance((dur_s * fs).round() as usize, &mut |s: &SampleView<'_>| {
        for (i, f) in s.mesh_force_n.iter().enumerate() {
            r.force[i].push(*f);
            if s.contact[i] == crate::mesh::ContactState::Separated {
                r.separated[i] += 1;
            }
        }
        for (i, a) in s.acceleration.iter().enumerate() {
            r.accel[i].push(*a);
        }
        r.n += 1;
    })?;
    Ok(r)
}

fn mean(x: &[f64]) -> f64 {
    x.iter().sum::<f64>() / x.len().max(1) as f64
}

fn rms(x: &[f64]) -> f64 {
    (x.iter().map(|v| v * v).sum::<f64>() / x.len().max(1) as f64).sqrt()
}

fn rel(a: f64, b: f64) -> f64 {
    if b.abs() < 1e-300 {
        if a.abs() < 1e-300 { 0.0 } else { f64::INFINITY }
    } else {
        (a - b).abs() / b.abs()
    }
}

/// Result of the comparison.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct ConvergenceReport {
    /// Fixed-step method of the production run.
    pub method: SolverMethod,
    /// Steps per sample requested of the production run.
    pub substeps: u32,
    /// Reference tolerance.
    pub reference_tolerance: f64,
    /// Compared duration [s].
    pub duration_s: f64,
    /// Smooth scenario: worst mesh-force fluctuation error (fraction of its RMS fluctuation).
    pub smooth_mesh_force_error: f64,
    /// Smooth scenario: worst body-acceleration error (fraction of its RMS fluctuation).
    pub smooth_acceleration_error: f64,
    /// Smooth scenario: the DOF of the worst acceleration error.
    pub smooth_worst_acceleration_dof: String,
    /// Smooth scenario: worst acceleration error among DOFs whose RMS fluctuation is at
    /// least 1 % of the largest of their kind (translations or rotations).
    pub smooth_significant_acceleration_error: f64,
    /// Impacting scenario: worst relative peak-force difference.
    pub impact_peak_error: f64,
    /// Impacting scenario: worst relative RMS-force difference.
    pub impact_rms_error: f64,
    /// Impacting scenario: worst relative contact-loss-fraction difference.
    pub impact_contact_loss_error: f64,
    /// Impacting scenario: worst relative amplitude difference at 1-3 × f_m.
    pub impact_harmonic_error: f64,
    /// Reference contact-loss fraction of the impacting scenario (max over meshes).
    pub impact_contact_loss_fraction: f64,
    /// Impacting scenario: worst relative difference of the 99th percentile of the mesh
    /// force (a statistically stable high-force level; the peak itself is an extreme value).
    pub impact_p99_error: f64,
    /// Impacting scenario: every statistic, production against reference.
    pub impact: ImpactMetrics,
    /// Impacting scenario: the same statistics, reference (rtol) against reference at
    /// rtol / 100: the resolution to which each statistic is defined at all.
    pub reference_spread: ImpactMetrics,
    /// Smooth scenario: worst acceleration error over *all* DOFs, each relative to
    /// `max(its RMS fluctuation, floor)`, the floor being `acceleration_floor_fraction` of the
    /// largest RMS fluctuation of its kind (translations, rotations).
    pub smooth_floored_acceleration_error: f64,
    /// The DOF of the worst floored acceleration error.
    pub smooth_floored_worst_dof: String,
    /// The floor, as a fraction of the largest RMS fluctuation of the DOF's kind.
    pub acceleration_floor_fraction: f64,
}

/// Fraction of the largest RMS acceleration fluctuation of a DOF's kind below which a DOF's
/// error is judged against that floor (symmetry-cancelled DOFs, docs/solver.md).
pub const ACCEL_FLOOR: f64 = 0.01;

/// Statistics of the impacting scenario: worst relative difference over the meshes.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize)]
pub struct ImpactMetrics {
    /// Peak mesh force.
    pub peak: f64,
    /// 99th percentile of the mesh force.
    pub p99: f64,
    /// 99.9th percentile of the mesh force.
    pub p999: f64,
    /// RMS mesh force.
    pub rms: f64,
    /// Contact-loss fraction.
    pub contact_loss: f64,
    /// Spectrum amplitudes at 1-3 × f_m.
    pub harmonic: f64,
}

/// The `p`-quantile (0..1) of `x` (nearest rank).
fn quantile(x: &[f64], p: f64) -> f64 {
    let mut v = x.to_vec();
    v.sort_by(f64::total_cmp);
    if v.is_empty() {
        return 0.0;
    }
    v[((p * v.len() as f64).ceil() as usize).clamp(1, v.len()) - 1]
}

fn impact_metrics(p: &Record, r: &Record, fs: f64, fm: f64) -> ImpactMetrics {
    let mut m = ImpactMetrics::default();
    for i in 0..p.force.len() {
        let peak = |x: &[f64]| x.iter().cloned().fold(f64::MIN, f64::max);
        m.peak = m.peak.max(rel(peak(&p.force[i]), peak(&r.force[i])));
        m.p99 = m.p99.max(rel(
            quantile(&p.force[i], 0.99),
            quantile(&r.force[i], 0.99),
        ));
        m.p999 = m.p999.max(rel(
            quantile(&p.force[i], 0.999),
            quantile(&r.force[i], 0.999),
        ));
        m.rms = m.rms.max(rel(rms(&p.force[i]), rms(&r.force[i])));
        let (lp, lr) = (
            p.separated[i] as f64 / p.n as f64,
            r.separated[i] as f64 / r.n as f64,
        );
        m.contact_loss = m.contact_loss.max(rel(lp, lr));
        let sp = amplitude_spectrum(&p.force[i], fs);
        let sr = amplitude_spectrum(&r.force[i], fs);
        for h in 1..=3 {
            let f = h as f64 * fm;
            m.harmonic = m
                .harmonic
                .max(rel(sp.amplitude_near(f, 1), sr.amplitude_near(f, 1)));
        }
    }
    m
}

fn with_method(
    cfg: &ValidConfig,
    reference: bool,
    substeps: u32,
    tol: f64,
) -> Result<ValidConfig, ConfigError> {
    let mut c = cfg.clone().into_inner();
    c.solver.method = match (reference, cfg.solver.method) {
        (true, _) => SolverMethod::Reference,
        // a reference config compared "against itself" checks the production default
        (false, SolverMethod::Reference) => SolverMethod::Merson,
        (false, m) => m,
    };
    c.solver.substeps = substeps;
    c.solver.reference_tolerance = tol;
    c.validated()
}

/// Compares the config's fixed-step method at `substeps` with the reference at `tol` on `smooth` and `impacting`
/// scenarios, each over `dur_s` after `settle_s`.
pub fn compare(
    smooth: &ValidConfig,
    impacting: &ValidConfig,
    substeps: u32,
    tol: f64,
    settle_s: f64,
    dur_s: f64,
) -> Result<ConvergenceReport, ConvergenceError> {
    let p = record(&with_method(smooth, false, substeps, tol)?, settle_s, dur_s)?;
    let r = record(&with_method(smooth, true, substeps, tol)?, settle_s, dur_s)?;
    let fluct_err = |a: &[Vec<f64>], b: &[Vec<f64>]| -> f64 {
        a.iter()
            .zip(b)
            .map(|(x, y)| {
                let m = mean(y);
                let fl: Vec<f64> = y.iter().map(|v| v - m).collect();
                let d: Vec<f64> = x.iter().zip(y).map(|(u, v)| u - v).collect();
                let s = rms(&fl);
                if s > 0.0 { rms(&d) / s } else { 0.0 }
            })
            .fold(0.0, f64::max)
    };
    let smooth_f = fluct_err(&p.force, &r.force);
    let smooth_a = fluct_err(&p.accel, &r.accel);
    let labels = Model::new(smooth)?.dof_labels().to_vec();
    let per_dof: Vec<(f64, f64)> = (0..labels.len())
        .map(|i| {
            let m = mean(&r.accel[i]);
            let fl: Vec<f64> = r.accel[i].iter().map(|v| v - m).collect();
            (fluct_err(&p.accel[i..i + 1], &r.accel[i..i + 1]), rms(&fl))
        })
        .collect();
    let worst = (0..labels.len())
        .max_by(|&a, &b| per_dof[a].0.total_cmp(&per_dof[b].0))
        .unwrap_or(0);
    // DOFs whose vibration symmetry cancels (herringbone axial, sequentially phased
    // torsion) have fluctuations orders of magnitude below the rest; report them apart
    let is_rot = |l: &String| l.contains(".r");
    let max_rms = |rot: bool| {
        (0..labels.len())
            .filter(|&i| is_rot(&labels[i]) == rot)
            .map(|i| per_dof[i].1)
            .fold(0.0, f64::max)
    };
    let (mt, mr) = (max_rms(false), max_rms(true));
    let floor_of = |i: usize| ACCEL_FLOOR * if is_rot(&labels[i]) { mr } else { mt };
    let floored_of = |i: usize| {
        // per_dof.0 = rms(d)/rms_i; judged against max(rms_i, floor) instead
        let (e, s) = per_dof[i];
        if s > 0.0 {
            e * s / s.max(floor_of(i))
        } else {
            0.0
        }
    };
    let floored_worst = (0..labels.len())
        .max_by(|&a, &b| floored_of(a).total_cmp(&floored_of(b)))
        .unwrap_or(0);
    let floored = floored_of(floored_worst);
    let significant = (0..labels.len())
        .filter(|&i| per_dof[i].1 >= 0.01 * if is_rot(&labels[i]) { mr } else { mt })
        .map(|i| per_dof[i].0)
        .fold(0.0, f64::max);
    let p = record(
        &with_method(impacting, false, substeps, tol)?,
        settle_s,
        dur_s,
    )?;
    let r = record(
        &with_method(impacting, true, substeps, tol)?,
        settle_s,
        dur_s,
    )?;
    let fs = impacting.solver.sample_rate_hz;
    let fm = impacting.gears.sun_teeth as f64 * impacting.operating.input_speed_rpm / 60.0;
    let imp = impact_metrics(&p, &r, fs, fm);
    // the reference against itself at a 100× tighter tolerance: how well posed each
    // statistic of the impacting (rattling) regime is
    let r2 = record(
        &with_method(impacting, true, substeps, tol / 100.0)?,
        settle_s,
        dur_s,
    )?;
    let spread = impact_metrics(&r2, &r, fs, fm);
    let clr = (0..r.force.len())
        .map(|i| r.separated[i] as f64 / r.n as f64)
        .fold(0.0, f64::max);
    Ok(ConvergenceReport {
        method: with_method(smooth, false, substeps, tol)?.solver.method,
        substeps,
        reference_tolerance: tol,
        duration_s: dur_s,
        smooth_mesh_force_error: smooth_f,
        smooth_acceleration_error: smooth_a,
        smooth_worst_acceleration_dof: labels[worst].clone(),
        smooth_significant_acceleration_error: significant,
        impact_peak_error: imp.peak,
        impact_rms_error: imp.rms,
        impact_contact_loss_error: imp.contact_loss,
        impact_harmonic_error: imp.harmonic,
        impact_contact_loss_fraction: clr,
        impact_p99_error: imp.p99,
        impact: imp,
        reference_spread: spread,
        smooth_floored_acceleration_error: floored,
        smooth_floored_worst_dof: labels[floored_worst].clone(),
        acceleration_floor_fraction: ACCEL_FLOOR,
    })
}

/// The impacting scenario of issue 3: `base` at 1 % of its load with the paper's Table 5
/// unbalance case 1 (10 × G6.3 permissible on the planets and the ring).
pub fn impacting_scenario(base: &GearboxConfig) -> Result<ValidConfig, ConfigError> {
    impacting(base)?.validated()
}

fn impacting(base: &GearboxConfig) -> Result<GearboxConfig, ConfigError> {
    let mut c = base.clone();
    let load = 0.01 * c.operating.load_torque_n_m;
    c.set_path("operating.load_torque_n_m", &load.to_string())?;
    for i in 0..c.unbalance.planets.len() {
        c.set_path(
            &format!("unbalance.planets.{i}.multiple_of_permissible"),
            "10",
        )?;
    }
    c.set_path("unbalance.ring.multiple_of_permissible", "10")?;
    Ok(c)
}

/// Long-window statistics of the mesh forces of one run, for the chaotic (rattling,
/// back-flank) regime where pointwise comparison means nothing: every mesh's samples pooled.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct ForceStatistics {
    /// Percentiles [`STAT_PERCENTILES`] of the mesh force over all meshes and samples [N].
    pub percentiles_n: Vec<f64>,
    /// RMS mesh force [N].
    pub rms_n: f64,
    /// Fraction of mesh samples with the teeth apart.
    pub contact_loss_fraction: f64,
    /// Fraction of mesh samples in back-flank contact.
    pub back_flank_fraction: f64,
    /// Contact onsets (separated → drive or back flank, sample to sample) per mesh and
    /// second [1/s].
    pub impact_rate_hz: f64,
    /// RMS of the mesh force in the spectral bands of [`spectral_bands_hz`] (mean over the
    /// meshes of the band power of the Welch-averaged spectrum, square-rooted) [N].
    pub band_rms_n: Vec<f64>,
}

/// The percentiles of [`ForceStatistics::percentiles_n`].
pub const STAT_PERCENTILES: [f64; 9] = [0.0001, 0.001, 0.01, 0.1, 0.5, 0.9, 0.99, 0.999, 0.9999];

/// The spectral bands of [`ForceStatistics::band_rms_n`] for mesh frequency `fm`: half-open
/// `[lo, hi)` bands of width `fm / 2` (the mesh harmonics, their sidebands and the
/// sub-harmonics of rattling each in their own band) up to the Nyquist frequency `fs / 2`
/// (the last band cut there).
pub fn spectral_bands_hz(fm: f64, fs: f64) -> Vec<(f64, f64)> {
    let mut b = Vec::new();
    let mut lo = 0.0;
    while lo < 0.5 * fs && b.len() < 64 {
        let hi = (lo + 0.5 * fm).min(0.5 * fs);
        b.push((lo, hi));
        lo = hi;
    }
    b
}

fn statistics(
    r: &Record,
    contact: &[Vec<crate::mesh::ContactState>],
    fs: f64,
    fm: f64,
) -> ForceStatistics {
    use crate::mesh::ContactState;
    let mut all: Vec<f64> = r.force.iter().flatten().copied().collect();
    all.sort_by(f64::total_cmp);
    let q = |p: f64| {
        if all.is_empty() {
            0.0
        } else {
            all[((p * all.len() as f64).ceil() as usize).clamp(1, all.len()) - 1]
        }
    };
    let total = all.len().max(1) as f64;
    let rms_n = (all.iter().map(|x| x * x).sum::<f64>() / total).sqrt();
    let (mut sep, mut back, mut onsets) = (0usize, 0usize, 0usize);
    for c in contact {
        for (k, s) in c.iter().enumerate() {
            match s {
                ContactState::Separated => sep += 1,
                ContactState::Back => back += 1,
                ContactState::Drive => {}
            }
            if k > 0 && c[k - 1] == ContactState::Separated && *s != ContactState::Separated {
                onsets += 1;
            }
        }
    }
    let duration = r.n as f64 / fs;
    let bands = spectral_bands_hz(fm, fs);
    let mut band_power = vec![0.0; bands.len()];
    let segment = 4096.min(r.n as usize).max(16);
    for f in &r.force {
        let s = crate::analysis::spectrum::averaged_spectrum(f, fs, segment);
        for (fr, a) in s.frequency_hz.iter().zip(&s.amplitude) {
            if let Some(b) = bands.iter().position(|(lo, hi)| fr >= lo && fr < hi) {
                // a one-sided amplitude a carries the power a²/2 (the DC bin a²)
                band_power[b] += if *fr == 0.0 { a * a } else { 0.5 * a * a };
            }
        }
    }
    let nm = r.force.len().max(1) as f64;
    ForceStatistics {
        percentiles_n: STAT_PERCENTILES.iter().map(|&p| q(p)).collect(),
        rms_n,
        contact_loss_fraction: sep as f64 / total,
        back_flank_fraction: back as f64 / total,
        impact_rate_hz: onsets as f64 / nm / duration.max(1e-300),
        band_rms_n: band_power.iter().map(|p| (p / nm).sqrt()).collect(),
    }
}

/// The relative differences of two [`ForceStatistics`]: each percentile relative to the
/// reference's force range (p99.99 − p0.01: percentiles of a distribution that straddles zero
/// are not scaled by themselves), RMS, fractions and impact rate relative to themselves, the
/// spectral bands relative to the total RMS.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize)]
pub struct StatisticsDifference {
    /// Worst percentile difference / force range.
    pub percentiles: f64,
    /// RMS force.
    pub rms: f64,
    /// Contact-loss fraction.
    pub contact_loss: f64,
    /// Back-flank fraction (absolute difference when the reference has none).
    pub back_flank: f64,
    /// Impact rate.
    pub impact_rate: f64,
    /// Worst band RMS difference / total RMS.
    pub spectral_envelope: f64,
}

impl StatisticsDifference {
    /// `a` against the reference `r`.
    pub fn of(a: &ForceStatistics, r: &ForceStatistics) -> StatisticsDifference {
        let range = (r.percentiles_n[STAT_PERCENTILES.len() - 1] - r.percentiles_n[0])
            .abs()
            .max(1e-300);
        let pct = a
            .percentiles_n
            .iter()
            .zip(&r.percentiles_n)
            .map(|(x, y)| (x - y).abs() / range)
            .fold(0.0, f64::max);
        let band = a
            .band_rms_n
            .iter()
            .zip(&r.band_rms_n)
            .map(|(x, y)| (x - y).abs() / r.rms_n.max(1e-300))
            .fold(0.0, f64::max);
        let frac = |x: f64, y: f64| if y > 0.0 { rel(x, y) } else { (x - y).abs() };
        StatisticsDifference {
            percentiles: pct,
            rms: rel(a.rms_n, r.rms_n),
            contact_loss: frac(a.contact_loss_fraction, r.contact_loss_fraction),
            back_flank: frac(a.back_flank_fraction, r.back_flank_fraction),
            impact_rate: frac(a.impact_rate_hz, r.impact_rate_hz),
            spectral_envelope: band,
        }
    }

    /// The larger of each entry.
    pub fn max(&self, o: &StatisticsDifference) -> StatisticsDifference {
        StatisticsDifference {
            percentiles: self.percentiles.max(o.percentiles),
            rms: self.rms.max(o.rms),
            contact_loss: self.contact_loss.max(o.contact_loss),
            back_flank: self.back_flank.max(o.back_flank),
            impact_rate: self.impact_rate.max(o.impact_rate),
            spectral_envelope: self.spectral_envelope.max(o.spectral_envelope),
        }
    }

    /// The entries as `(name, value)`.
    pub fn entries(&self) -> [(&'static str, f64); 6] {
        [
            ("percentiles", self.percentiles),
            ("rms", self.rms),
            ("contact_loss", self.contact_loss),
            ("back_flank", self.back_flank),
            ("impact_rate", self.impact_rate),
            ("spectral_envelope", self.spectral_envelope),
        ]
    }
}

/// The statistical comparison of the chaotic regime ([`compare_statistics`]).
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct StatisticsReport {
    /// Compared window [s] (after the settle).
    pub duration_s: f64,
    /// Reference tolerance (the second reference runs at a tenth of it).
    pub reference_tolerance: f64,
    /// The production run's statistics.
    pub production: ForceStatistics,
    /// The reference's.
    pub reference: ForceStatistics,
    /// Production against reference.
    pub difference: StatisticsDifference,
    /// The reference's own spread: the larger, entry by entry, of the reference at a tenth of
    /// the tolerance and of the reference from an initial state perturbed by
    /// [`PERTURBATION_M`], each against the reference.
    pub reference_spread: StatisticsDifference,
}

/// Displacement added to every translational DOF of the settled state for the perturbed
/// reference run of [`compare_statistics`] [m] (1 nm: far below any physical tolerance, far
/// above the integration error, so that it samples the chaotic spread).
pub const PERTURBATION_M: f64 = 1e-9;

fn record_stats(
    cfg: &ValidConfig,
    settle_s: f64,
    dur_s: f64,
    perturb: bool,
) -> Result<ForceStatistics, ConvergenceError> {
    let w = record_window(cfg, settle_s, dur_s, perturb)?;
    Ok(statistics(&w.record, &w.contact, w.fs, w.fm))
}

/// The mesh forces and contact states of one run over `dur_s` after `settle_s`.
struct Window {
    record: Record,
    contact: Vec<Vec<crate::mesh::ContactState>>,
    fs: f64,
    fm: f64,
}

impl Window {
    /// The samples `[from, to)` of the window.
    fn part(&self, from: usize, to: usize) -> Window {
        let force: Vec<Vec<f64>> = self
            .record
            .force
            .iter()
            .map(|f| f[from..to].to_vec())
            .collect();
        Window {
            record: Record {
                // not used by the statistics (they count the contact states)
                separated: vec![0; force.len()],
                force,
                accel: Vec::new(),
                n: (to - from) as u64,
            },
            contact: self.contact.iter().map(|c| c[from..to].to_vec()).collect(),
            fs: self.fs,
            fm: self.fm,
        }
    }

    fn statistics(&self) -> ForceStatistics {
        statistics(&self.record, &self.contact, self.fs, self.fm)
    }
}

fn record_window(
    cfg: &ValidConfig,
    settle_s: f64,
    dur_s: f64,
    perturb: bool,
) -> Result<Window, ConvergenceError> {
    let model = Model::new(cfg)?;
    let nm = model.meshes().len();
    let labels = model.dof_labels().to_vec();
    let mut sim = Simulation::new(model);
    let fs = sim.sample_rate_hz();
    sim.advance((settle_s * fs).round() as usize, &mut |_: &SampleView<
        '_,
    >| {})?;
    if perturb {
        let v = sim.view();
        let mut q = v.displacement.to_vec();
        let vel = v.velocity.to_vec();
        for (x, l) in q.iter_mut().zip(&labels) {
            if !l.contains(".r") {
                *x += PERTURBATION_M;
            }
        }
        sim.set_state(&q, &vel);
    }
    let mut r = Record {
        force: vec![Vec::new(); nm],
        accel: Vec::new(),
        separated: vec![0; nm],
        n: 0,
    };
    let mut contact = vec![Vec::new(); nm];
    sim.advance((dur_s * fs).round() as usize, &mut |s: &SampleView<'_>| {
        for (i, f) in s.mesh_force_n.iter().enumerate() {
            r.force[i].push(*f);
            contact[i].push(s.contact[i]);
        }
        r.n += 1;
    })?;
    let fm = cfg.gears.sun_teeth as f64 * cfg.operating.input_speed_rpm / 60.0;
    Ok(Window {
        record: r,
        contact,
        fs,
        fm,
    })
}

/// [`compare_on_attractor`]: the statistics of the production solver and of the reference
/// over one window, and how much each run's two half-windows differ (small on a periodic
/// attractor, large in a chaotic transient).
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct AttractorReport {
    /// Settle before the window [s].
    pub settle_s: f64,
    /// Window [s].
    pub duration_s: f64,
    /// Reference relative tolerance.
    pub reference_tolerance: f64,
    /// Production statistics over the window.
    pub production: ForceStatistics,
    /// Reference statistics over the window.
    pub reference: ForceStatistics,
    /// Production against reference.
    pub difference: StatisticsDifference,
    /// Production: second half of the window against the first.
    pub production_halves: StatisticsDifference,
    /// Reference: second half of the window against the first.
    pub reference_halves: StatisticsDifference,
}

/// The long-run statistics of `cfg`, production against the reference at `tol`, over
/// `dur_s` after `settle_s`, with each run's half-window difference as the test that it has
/// left its transient. The back-flank scenario ([`back_flank_scenario`]) rattles chaotically
/// for 0.1-0.5 s (how long depends on perturbations of 1e-8, for the reference too) and then
/// settles on one periodic rattle, the same for every solver tried (docs/solver.md).
pub fn compare_on_attractor(
    cfg: &ValidConfig,
    tol: f64,
    settle_s: f64,
    dur_s: f64,
) -> Result<AttractorReport, ConvergenceError> {
    let halves = |w: &Window| {
        let n = w.record.n as usize;
        StatisticsDifference::of(
            &w.part(n / 2, n).statistics(),
            &w.part(0, n / 2).statistics(),
        )
    };
    let p = record_window(
        &with_method(cfg, false, cfg.solver.substeps, tol)?,
        settle_s,
        dur_s,
        false,
    )?;
    let r = record_window(
        &with_method(cfg, true, cfg.solver.substeps, tol)?,
        settle_s,
        dur_s,
        false,
    )?;
    let (production, reference) = (p.statistics(), r.statistics());
    Ok(AttractorReport {
        settle_s,
        duration_s: dur_s,
        reference_tolerance: tol,
        difference: StatisticsDifference::of(&production, &reference),
        production_halves: halves(&p),
        reference_halves: halves(&r),
        production,
        reference,
    })
}

/// Long-window statistical comparison of the config's production solver with the reference
/// (at `tol`) over `dur_s` after `settle_s`, with the reference's own spread (tolerance
/// `tol / 10`, and a [`PERTURBATION_M`] initial perturbation) as the floor: the criteria for
/// the chaotic regime (back-flank contact), where trajectories diverge (docs/solver.md).
pub fn compare_statistics(
    cfg: &ValidConfig,
    tol: f64,
    settle_s: f64,
    dur_s: f64,
) -> Result<StatisticsReport, ConvergenceError> {
    let production = record_stats(
        &with_method(cfg, false, cfg.solver.substeps, tol)?,
        settle_s,
        dur_s,
        false,
    )?;
    let reference = record_stats(
        &with_method(cfg, true, cfg.solver.substeps, tol)?,
        settle_s,
        dur_s,
        false,
    )?;
    let tight = record_stats(
        &with_method(cfg, true, cfg.solver.substeps, tol / 10.0)?,
        settle_s,
        dur_s,
        false,
    )?;
    let perturbed = record_stats(
        &with_method(cfg, true, cfg.solver.substeps, tol)?,
        settle_s,
        dur_s,
        true,
    )?;
    let spread = StatisticsDifference::of(&tight, &reference)
        .max(&StatisticsDifference::of(&perturbed, &reference));
    Ok(StatisticsReport {
        duration_s: dur_s,
        reference_tolerance: tol,
        difference: StatisticsDifference::of(&production, &reference),
        production,
        reference,
        reference_spread: spread,
    })
}

/// The back-flank scenario of issue 13: `base` at 1 % of its load with the paper's Table 5
/// unbalance case 1, 50 µm transmission error and 40 µm backlash on both meshes.
pub fn back_flank_scenario(base: &GearboxConfig) -> Result<ValidConfig, ConfigError> {
    let mut c = impacting(base)?;
    for m in ["sun_planet", "ring_planet"] {
        c.set_path(
            &format!("meshes.{m}.transmission_error.0.amplitude"),
            "50e-6",
        )?;
        c.set_path(&format!("meshes.{m}.backlash_m"), "40e-6")?;
    }
    c.validated()
}

/// The impacting criteria on one config ([`compare`]'s impacting statistics without the
/// smooth scenario and without changing the config): production against the reference at
/// `tol`, and the reference at `tol / 100` against it.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct ImpactReport {
    /// Compared window [s] (after the settle).
    pub duration_s: f64,
    /// Production against reference.
    pub impact: ImpactMetrics,
    /// The reference at a hundredth of the tolerance against the reference.
    pub reference_spread: ImpactMetrics,
    /// Reference contact-loss fraction (max over meshes).
    pub contact_loss_fraction: f64,
}

/// [`ImpactReport`] of `cfg` over `dur_s` after `settle_s`.
pub fn compare_impacting(
    cfg: &ValidConfig,
    tol: f64,
    settle_s: f64,
    dur_s: f64,
) -> Result<ImpactReport, ConvergenceError> {
    let sub = cfg.solver.substeps;
    let p = record(&with_method(cfg, false, sub, tol)?, settle_s, dur_s)?;
    let r = record(&with_method(cfg, true, sub, tol)?, settle_s, dur_s)?;
    let r2 = record(&with_method(cfg, true, sub, tol / 100.0)?, settle_s, dur_s)?;
    let fs = cfg.solver.sample_rate_hz;
    let fm = cfg.gears.sun_teeth as f64 * cfg.operating.input_speed_rpm / 60.0;
    Ok(ImpactReport {
        duration_s: dur_s,
        impact: impact_metrics(&p, &r, fs, fm),
        reference_spread: impact_metrics(&r2, &r, fs, fm),
        contact_loss_fraction: (0..r.force.len())
            .map(|i| r.separated[i] as f64 / r.n as f64)
            .fold(0.0, f64::max),
    })
}

/// One regime of [`compare_by_regime`]: the windows of each run in it and the statistics
/// averaged over them.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct RegimeComparison {
    /// `"transient"` (RMS force below the threshold) or `"attractor"`.
    pub regime: &'static str,
    /// Windows of the production run in the regime.
    pub production_windows: usize,
    /// Windows of the reference run in the regime.
    pub reference_windows: usize,
    /// Windows of the perturbed reference run in the regime.
    pub perturbed_windows: usize,
    /// Production against reference (window statistics averaged over the regime).
    pub difference: StatisticsDifference,
    /// The reference perturbed by [`PERTURBATION_M`] against the reference: the spread of
    /// the regime's statistics (when the perturbed run has windows in it).
    pub reference_spread: Option<StatisticsDifference>,
}

/// [`compare_by_regime`]: the regimes found in both the production and the reference run.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct RegimeReport {
    /// Window length [s].
    pub window_s: f64,
    /// RMS force separating the transient from the attractor [N].
    pub threshold_n: f64,
    /// Each window's RMS force, production [N].
    pub production_rms_n: Vec<f64>,
    /// Each window's RMS force, reference [N].
    pub reference_rms_n: Vec<f64>,
    /// The regimes with at least two windows in both runs.
    pub regimes: Vec<RegimeComparison>,
}

/// The mean of window statistics (entry by entry).
fn mean_statistics(s: &[ForceStatistics]) -> ForceStatistics {
    let n = s.len() as f64;
    let avg = |f: &dyn Fn(&ForceStatistics) -> f64| s.iter().map(f).sum::<f64>() / n;
    let avg_vec = |f: &dyn Fn(&ForceStatistics) -> &Vec<f64>| {
        let len = f(&s[0]).len();
        (0..len)
            .map(|k| s.iter().map(|x| f(x)[k]).sum::<f64>() / n)
            .collect::<Vec<f64>>()
    };
    ForceStatistics {
        percentiles_n: avg_vec(&|x| &x.percentiles_n),
        rms_n: avg(&|x| x.rms_n),
        contact_loss_fraction: avg(&|x| x.contact_loss_fraction),
        back_flank_fraction: avg(&|x| x.back_flank_fraction),
        impact_rate_hz: avg(&|x| x.impact_rate_hz),
        band_rms_n: avg_vec(&|x| &x.band_rms_n),
    }
}

/// Statistics of a regime-switching rattle, regime by regime. The back-flank scenario
/// ([`back_flank_scenario`]) is a chaotic transient (RMS force 30-35 kN, contact loss
/// 43-46 %) that ends, at a time that perturbations of 1e-9 m move by a second or more (0.1 s
/// to 1.4 s measured, docs/solver.md), on a periodic rattle (45.5 kN, 32 %). A comparison over
/// a fixed window compares regimes, not solvers. Here both runs (and the reference from a
/// state perturbed by [`PERTURBATION_M`] after `settle_s`, for the spread) are cut into
/// windows of `window_s` over `dur_s` after `settle_s`; each window is classified by its RMS
/// force against `threshold_n`; the statistics of each regime are averaged over its windows
/// and compared where both runs have at least two windows in it.
pub fn compare_by_regime(
    cfg: &ValidConfig,
    tol: f64,
    settle_s: f64,
    dur_s: f64,
    window_s: f64,
    threshold_n: f64,
) -> Result<RegimeReport, ConvergenceError> {
    let windows = |w: &Window| -> Vec<ForceStatistics> {
        let len = (window_s * w.fs).round() as usize;
        let n = w.record.n as usize;
        (0..n / len.max(1))
            .map(|k| w.part(k * len, (k + 1) * len).statistics())
            .collect()
    };
    let production = windows(&record_window(
        &with_method(cfg, false, cfg.solver.substeps, tol)?,
        settle_s,
        dur_s,
        false,
    )?);
    let reference_cfg = with_method(cfg, true, cfg.solver.substeps, tol)?;
    let reference = windows(&record_window(&reference_cfg, settle_s, dur_s, false)?);
    let perturbed = windows(&record_window(&reference_cfg, settle_s, dur_s, true)?);
    let pick = |s: &[ForceStatistics], attractor: bool| -> Vec<ForceStatistics> {
        s.iter()
            .filter(|x| (x.rms_n >= threshold_n) == attractor)
            .cloned()
            .collect()
    };
    let mut regimes = Vec::new();
    for (regime, attractor) in [("transient", false), ("attractor", true)] {
        let (p, r, q) = (
            pick(&production, attractor),
            pick(&reference, attractor),
            pick(&perturbed, attractor),
        );
        if p.len() < 2 || r.len() < 2 {
            continue;
        }
        let rm = mean_statistics(&r);
        regimes.push(RegimeComparison {
            regime,
            production_windows: p.len(),
            reference_windows: r.len(),
            perturbed_windows: q.len(),
            difference: StatisticsDifference::of(&mean_statistics(&p), &rm),
            reference_spread: (q.len() >= 2)
                .then(|| StatisticsDifference::of(&mean_statistics(&q), &rm)),
        });
    }
    Ok(RegimeReport {
        window_s,
        threshold_n,
        production_rms_n: production.iter().map(|s| s.rms_n).collect(),
        reference_rms_n: reference.iter().map(|s| s.rms_n).collect(),
        regimes,
    })
}
