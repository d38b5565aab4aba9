//! Offline parameter studies over the engine: grids of runs, shards of grids, merged
//! summaries, and the paper-reproduction scenarios.
//!
//! This module and [`grid`]/[`peaks`]/[`paper`] are pure (no file system, no clock, no
//! threads): a grid expands into configs deterministically, one run is a pure function of its
//! config and [`RunSettings`], and shard summaries merge by grid index. The front-end part —
//! parallel execution on a rayon pool, wall-clock timing, CSV/JSON/PNG files — is
//! `gearbox_twin::studies::cli` in the offline program crate.
//!
//! Flow: `--set PATH=V1,V2` strings → [`Axis`] → [`Grid`] (cartesian product, the last axis
//! varies fastest) → [`Shard`] selects indices `i ≡ I (mod N)` → [`run_point`] per index →
//! [`RunRecord`]s in a [`StudySummary`] → [`merge`] joins shard summaries.

pub mod grid;
pub mod paper;
pub mod peaks;
mod run;

pub use grid::{Axis, Grid, Shard, apply_overrides, load_config_text};
pub use run::run_config;

use serde::{Deserialize, Serialize};

use crate::analysis::spectrum;
use crate::config::{ConfigError, ValidConfig};
use crate::geometry::CharacteristicFrequencies;
use crate::model::{Half, MeshKind, Model};
use crate::outputs::{Energies, SummarySink};
use crate::simulation::{OutputSink, SampleView, SimError, Simulation};

/// Bad input to a study. Every variant is a usage error: the CLI maps it to exit code 2
/// (see [`StudyError::exit_code`]). A run whose *simulation* fails is not a `StudyError`: it
/// is recorded in its [`RunRecord`] (`status: failed`) and the rest of the grid goes on.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum StudyError {
    /// A `--set` argument that does not have the form `PATH=V1,V2,...`.
    #[error("--set {spec}: {reason}")]
    BadSet {
        /// The argument as given.
        spec: String,
        /// What is wrong.
        reason: String,
    },
    /// A parameter path that is not a leaf or subtree of the config.
    #[error("unknown parameter `{path}` ({}see `gearbox_twin config` for the paths)", suggestion.as_ref().map(|s| format!("did you mean `{s}`? ")).unwrap_or_default())]
    UnknownParameter {
        /// The dotted path.
        path: String,
        /// The nearest existing path, if one is close.
        suggestion: Option<String>,
    },
    /// A grid point whose config does not validate.
    #[error("grid point {index} ({point}): {source}")]
    InvalidPoint {
        /// Grid index.
        index: usize,
        /// The point's overrides, `path=value` joined by `, `.
        point: String,
        /// The validation error.
        source: ConfigError,
    },
    /// A config (base or scenario file) that does not load.
    #[error("{0}")]
    Config(ConfigError),
    /// A grid without points.
    #[error("empty grid: {0}")]
    EmptyGrid(String),
    /// A `--shard` argument that is not `I/N` with `0 <= I < N`.
    #[error("--shard {spec}: {reason}")]
    BadShard {
        /// The argument as given.
        spec: String,
        /// What is wrong.
        reason: String,
    },
    /// Run settings out of range (duration, settle time).
    #[error("bad run settings: {0}")]
    BadSettings(String),
    /// Summaries that cannot be merged (different grids, conflicting runs).
    #[error("cannot merge: {0}")]
    Merge(String),
    /// An input file that cannot be read or lacks what was asked for (a config file that
    /// does not exist, a time-series file without the requested channel).
    #[error("{0}")]
    Input(String),
}

impl StudyError {
    /// Process exit code for this error: always 2 (bad input).
    pub fn exit_code(&self) -> u8 {
        2
    }
}

impl From<ConfigError> for StudyError {
    fn from(e: ConfigError) -> Self {
        match e {
            ConfigError::UnknownPath { path, suggestion } => {
                StudyError::UnknownParameter { path, suggestion }
            }
            other => StudyError::Config(other),
        }
    }
}

/// How each run of a study is simulated.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunSettings {
    /// Simulated time over which statistics are taken [s] (after `settle_s`).
    pub duration_s: f64,
    /// Leading simulated time excluded from all statistics (start transient) [s].
    pub settle_s: f64,
    /// Energies are evaluated every `energy_stride`-th sample (≥ 1; 3 at 51.2 kHz gives
    /// 17 kHz, incommensurate with the 7.2 kHz mesh frequency).
    pub energy_stride: usize,
}

impl Default for RunSettings {
    fn default() -> Self {
        RunSettings {
            duration_s: 0.2,
            settle_s: 0.05,
            energy_stride: 3,
        }
    }
}

impl RunSettings {
    /// Checks the ranges: `0 < duration_s <= 3600`, `0 <= settle_s <= 3600`,
    /// `energy_stride >= 1`.
    pub fn validate(&self) -> Result<(), StudyError> {
        if !(self.duration_s.is_finite() && self.duration_s > 0.0 && self.duration_s <= 3600.0) {
            return Err(StudyError::BadSettings(format!(
                "duration {} s must be in (0, 3600]",
                self.duration_s
            )));
        }
        if !(self.settle_s.is_finite() && self.settle_s >= 0.0 && self.settle_s <= 3600.0) {
            return Err(StudyError::BadSettings(format!(
                "settle time {} s must be in [0, 3600]",
                self.settle_s
            )));
        }
        if self.energy_stride == 0 {
            return Err(StudyError::BadSettings("energy stride must be >= 1".into()));
        }
        Ok(())
    }
}

/// The four system load-sharing coefficients of Eq. 28 (left = unprimed, right = primed).
/// NaN when no sample carried load (JSON `null`, read back as NaN).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct LoadSharing {
    /// B_s, sun–planet left.
    #[serde(deserialize_with = "nan_or_f64")]
    pub sun_left: f64,
    /// B_s', sun–planet right.
    #[serde(deserialize_with = "nan_or_f64")]
    pub sun_right: f64,
    /// B_r, ring–planet left.
    #[serde(deserialize_with = "nan_or_f64")]
    pub ring_left: f64,
    /// B_r', ring–planet right.
    #[serde(deserialize_with = "nan_or_f64")]
    pub ring_right: f64,
}

/// JSON has no NaN: serde_json writes it as `null`; read `null` back as NaN.
fn nan_or_f64<'de, D: serde::Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
    Ok(Option::<f64>::deserialize(d)?.unwrap_or(f64::NAN))
}

/// Mean and standard deviation over the statistics interval.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct MeanStd {
    /// Mean.
    pub mean: f64,
    /// Standard deviation (the paper's "fluctuation").
    pub std: f64,
}

/// One per-mesh statistics row.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MeshRow {
    /// Mesh name (`sun_planet1_left`, ...).
    pub name: String,
    /// Mean force [N].
    pub mean_n: f64,
    /// RMS force [N].
    pub rms_n: f64,
    /// Peak force [N].
    pub peak_n: f64,
    /// Standard deviation of the force [N].
    pub std_n: f64,
    /// Fraction of samples with the teeth separated.
    pub contact_loss_fraction: f64,
    /// Fraction of samples in back-flank contact.
    pub backflank_contact_fraction: f64,
}

/// Everything a study reports about one successful run. Forces are normal mesh forces;
/// "sun_planet_*" aggregates are over all sun–planet meshes (both halves, all planets).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunMetrics {
    /// Nominal mesh frequency at the initial speed [Hz].
    pub mesh_frequency_hz: f64,
    /// Base frequencies f_m, f_s, f_p, f_r at the initial speed [Hz].
    pub characteristic_frequencies_hz: peaks::Basis,
    /// Quasi-static mesh force of an ideal gearbox at the load torque [N].
    pub ideal_mesh_force_n: f64,
    /// Window actually used for the load-sharing windows [s]: the config's window, shortened
    /// to the statistics interval when that is shorter.
    pub load_sharing_window_s: f64,
    /// Eq. 28 system coefficients as `gearbox_twin run` reports them: the maximum over
    /// planets and over each window of `N F_n / Σ F`, averaged over windows.
    pub load_sharing: LoadSharing,
    /// Time average of the instantaneous system coefficient `max_n N F_n(t) / Σ F(t)`
    /// (the paper's Fig. 16 "average value").
    pub load_sharing_mean: LoadSharing,
    /// Largest peak force over sun–planet meshes [N].
    pub sun_planet_peak_force_n: f64,
    /// Largest RMS force over sun–planet meshes [N].
    pub sun_planet_rms_force_n: f64,
    /// Largest force standard deviation over sun–planet meshes [N].
    pub sun_planet_force_std_n: f64,
    /// Largest peak force over ring–planet meshes [N].
    pub ring_planet_peak_force_n: f64,
    /// Largest RMS force over ring–planet meshes [N].
    pub ring_planet_rms_force_n: f64,
    /// Largest force standard deviation over ring–planet meshes [N].
    pub ring_planet_force_std_n: f64,
    /// Contact-loss fraction averaged over all meshes.
    pub contact_loss_fraction: f64,
    /// Largest contact-loss fraction of any mesh.
    pub contact_loss_fraction_max: f64,
    /// Back-flank contact fraction averaged over all meshes.
    pub backflank_contact_fraction: f64,
    /// Largest back-flank contact fraction of any mesh.
    pub backflank_contact_fraction_max: f64,
    /// Per mesh, in model order.
    pub meshes: Vec<MeshRow>,
    /// Body names (order of the energy vectors).
    pub body_names: Vec<String>,
    /// Kinetic energy per body in the housing frame including nominal spin (Eq. 27) [J].
    pub kinetic_energy_j: Vec<MeanStd>,
    /// Kinetic energy of the vibratory motion per body [J].
    pub vibration_kinetic_energy_j: Vec<MeanStd>,
    /// Support names.
    pub support_names: Vec<String>,
    /// Strain energy per support (Eq. 26) [J].
    pub support_strain_energy_j: Vec<MeanStd>,
    /// Total mesh strain energy [J].
    pub mesh_strain_energy_j: MeanStd,
    /// Amplitude of the planet-1 sun–planet (left) force spectrum at f_m, 2 f_m, 3 f_m [N].
    pub sp1_mesh_harmonics_n: [f64; 3],
    /// Amplitude of the same spectrum at f_p and f_r [N] (unbalance lines); `None` when the
    /// spectrum's resolution (1/min(duration, 0.1 s)) cannot separate f_r from DC and f_p
    /// (resolution > f_r / 2: runs shorter than about 34 ms at 9000 rpm).
    pub sp1_unbalance_lines_n: [Option<f64>; 2],
    /// Samples in the statistics interval.
    pub samples: u64,
}

/// Run status.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RunStatus {
    /// Finished; `metrics` is present.
    Ok,
    /// The simulation failed; `error` says why.
    Failed,
}

/// One grid point's result.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunRecord {
    /// Grid index (0-based, the position in [`Grid::point`] order).
    pub index: usize,
    /// Stable id, `run_00042` (zero-padded to the grid's size).
    pub id: String,
    /// The point: (path, value text) per axis, in axis order.
    pub point: Vec<(String, String)>,
    /// Ok or failed.
    pub status: RunStatus,
    /// Simulation error of a failed run.
    pub error: Option<String>,
    /// Metrics of a successful run.
    pub metrics: Option<RunMetrics>,
    /// Wall time of the run [s] (set by the front end; 0 from [`run_point`]).
    pub wall_s: f64,
    /// Simulated seconds per wall second (set by the front end).
    pub real_time_factor: f64,
}

/// What a study was: enough to check that shard summaries belong to the same grid.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StudyDescription {
    /// Free-text name (base config file name, scenario name).
    pub name: String,
    /// FNV-1a 64 digest (hex) of the base config's YAML text.
    pub base_config_digest: String,
    /// The axes.
    pub axes: Vec<Axis>,
    /// Number of grid points.
    pub total_points: usize,
    /// Run settings.
    pub settings: RunSettings,
}

/// A study's (or one shard's) summary: `summary.json` of `sweep`, input and output of
/// `merge`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StudySummary {
    /// Format tag, [`SUMMARY_FORMAT`].
    pub format: String,
    /// The grid.
    pub study: StudyDescription,
    /// The shards this summary holds (`[I, N]` pairs); a full run is `[[0, 1]]`.
    pub shards: Vec<[usize; 2]>,
    /// Records, sorted by index.
    pub runs: Vec<RunRecord>,
    /// Grid indices with no record (after a merge of incomplete shards).
    pub missing: Vec<usize>,
}

/// Format tag of [`StudySummary`].
pub const SUMMARY_FORMAT: &str = "gearbox_twin.study.v1";

/// FNV-1a 64-bit digest, hex. Deterministic across platforms and Rust versions.
pub fn digest_hex(text: &str) -> String {
    let mut h: u64 = 0xcbf29ce484222325;
    for b in text.as_bytes() {
        h ^= *b as u64;
        h = h.wrapping_mul(0x100000001b3);
    }
    format!("{h:016x}")
}

impl StudyDescription {
    /// Description of `grid` run with `settings`.
    pub fn new(name: &str, grid: &Grid, settings: &RunSettings) -> Self {
        StudyDescription {
            name: name.to_string(),
            base_config_digest: digest_hex(&grid.base().to_yaml_string()),
            axes: grid.axes().to_vec(),
            total_points: grid.len(),
            settings: settings.clone(),
        }
    }
}

/// Runs grid point `index` of `grid` (which must be `< grid.len()`; the config must
/// validate, as [`Grid::validate_indices`] checks beforehand) and wraps the outcome in a
/// record with `wall_s = 0`.
pub fn run_point(grid: &Grid, index: usize, settings: &RunSettings) -> RunRecord {
    let point = grid.point(index);
    let (status, error, metrics) = match grid.config_at(index) {
        Err(e) => (RunStatus::Failed, Some(e.to_string()), None),
        Ok(cfg) => match run_config(&cfg, settings) {
            Ok(m) => (RunStatus::Ok, None, Some(m)),
            Err(e) => (RunStatus::Failed, Some(e.to_string()), None),
        },
    };
    RunRecord {
        index,
        id: grid.run_id(index),
        point,
        status,
        error,
        metrics,
        wall_s: 0.0,
        real_time_factor: 0.0,
    }
}

/// Joins shard summaries of one grid. All parts must have the same [`StudyDescription`]
/// (axes, base digest, settings). A grid index present in two parts must carry the same point
/// (the record of the earlier part is kept). The result lists the union of the shards, the
/// records sorted by index, and the indices that no part covered in `missing` (a merge of
/// incomplete shards is not an error; the CLI warns).
pub fn merge(parts: &[StudySummary]) -> Result<StudySummary, StudyError> {
    let first = parts
        .first()
        .ok_or_else(|| StudyError::Merge("no summaries given".into()))?;
    for (i, p) in parts.iter().enumerate() {
        if p.format != SUMMARY_FORMAT {
            return Err(StudyError::Merge(format!(
                "part {i} has format `{}`, expected `{SUMMARY_FORMAT}`",
                p.format
            )));
        }
        if p.study != first.study {
            let what = if p.study.axes != first.study.axes {
                "axes"
            } else if p.study.base_config_digest != first.study.base_config_digest {
                "base config"
            } else if p.study.settings != first.study.settings {
                "run settings"
            } else {
                "study name or size"
            };
            return Err(StudyError::Merge(format!(
                "part {i} belongs to a different study (its {what} differ from part 0)"
            )));
        }
    }
    let total = first.study.total_points;
    let mut slot: Vec<Option<RunRecord>> = vec![None; total];
    let mut shards = Vec::new();
    for p in parts {
        for s in &p.shards {
            if !shards.contains(s) {
                shards.push(*s);
            }
        }
        for r in &p.runs {
            if r.index >= total {
                return Err(StudyError::Merge(format!(
                    "run index {} outside the grid of {total} points",
                    r.index
                )));
            }
            match &slot[r.index] {
                Some(prev) if prev.point != r.point => {
                    return Err(StudyError::Merge(format!(
                        "run {} appears twice with different points",
                        r.index
                    )));
                }
                Some(_) => {}
                None => slot[r.index] = Some(r.clone()),
            }
        }
    }
    shards.sort();
    let missing = (0..total).filter(|&i| slot[i].is_none()).collect();
    Ok(StudySummary {
        format: SUMMARY_FORMAT.to_string(),
        study: first.study.clone(),
        shards,
        runs: slot.into_iter().flatten().collect(),
        missing,
    })
}

/// Column names of the flat summary table ([`table_rows`]), in order: `index`, `id`,
/// `status`, one column per axis path, then the scalar metrics.
pub fn table_header(study: &StudyDescription) -> Vec<String> {
    let mut h: Vec<String> = ["index", "id", "status"].map(String::from).to_vec();
    h.extend(study.axes.iter().map(|a| a.path.clone()));
    h.extend(METRIC_COLUMNS.iter().map(|(n, _)| n.to_string()));
    h.push("real_time_factor".into());
    h.push("error".into());
    h
}

type MetricFn = fn(&RunMetrics) -> f64;

/// Scalar metric columns of the summary table: (column name, getter).
pub const METRIC_COLUMNS: &[(&str, MetricFn)] = &[
    ("mesh_frequency_hz", |m| m.mesh_frequency_hz),
    ("ideal_mesh_force_n", |m| m.ideal_mesh_force_n),
    ("b_s", |m| m.load_sharing.sun_left),
    ("b_s_prime", |m| m.load_sharing.sun_right),
    ("b_r", |m| m.load_sharing.ring_left),
    ("b_r_prime", |m| m.load_sharing.ring_right),
    ("b_s_mean", |m| m.load_sharing_mean.sun_left),
    ("b_s_prime_mean", |m| m.load_sharing_mean.sun_right),
    ("b_r_mean", |m| m.load_sharing_mean.ring_left),
    ("b_r_prime_mean", |m| m.load_sharing_mean.ring_right),
    ("sun_planet_peak_force_n", |m| m.sun_planet_peak_force_n),
    ("sun_planet_rms_force_n", |m| m.sun_planet_rms_force_n),
    ("sun_planet_force_std_n", |m| m.sun_planet_force_std_n),
    ("ring_planet_peak_force_n", |m| m.ring_planet_peak_force_n),
    ("ring_planet_rms_force_n", |m| m.ring_planet_rms_force_n),
    ("ring_planet_force_std_n", |m| m.ring_planet_force_std_n),
    ("contact_loss_fraction", |m| m.contact_loss_fraction),
    ("contact_loss_fraction_max", |m| m.contact_loss_fraction_max),
    ("backflank_contact_fraction", |m| {
        m.backflank_contact_fraction
    }),
    ("backflank_contact_fraction_max", |m| {
        m.backflank_contact_fraction_max
    }),
    ("sun_kinetic_energy_j", |m| body_e(m, "sun", false).mean),
    ("ring_kinetic_energy_j", |m| body_e(m, "ring", false).mean),
    ("planet1_kinetic_energy_j", |m| {
        body_e(m, "planet1", false).mean
    }),
    ("sun_vibration_kinetic_energy_j", |m| {
        body_e(m, "sun", true).mean
    }),
    ("ring_vibration_kinetic_energy_j", |m| {
        body_e(m, "ring", true).mean
    }),
    ("planet1_vibration_kinetic_energy_j", |m| {
        body_e(m, "planet1", true).mean
    }),
    ("sun_support_strain_energy_j", |m| {
        support_e(m, "sun_support").mean
    }),
    ("ring_support_strain_energy_j", |m| {
        support_e(m, "ring_support").mean
    }),
    ("planet1_bearing_left_strain_energy_j", |m| {
        support_e(m, "planet1_bearing_left").mean
    }),
    ("planet1_bearing_right_strain_energy_j", |m| {
        support_e(m, "planet1_bearing_right").mean
    }),
    ("mesh_strain_energy_j", |m| m.mesh_strain_energy_j.mean),
    ("mesh_strain_energy_std_j", |m| m.mesh_strain_energy_j.std),
    ("sp1_amplitude_fm_n", |m| m.sp1_mesh_harmonics_n[0]),
    ("sp1_amplitude_2fm_n", |m| m.sp1_mesh_harmonics_n[1]),
    ("sp1_amplitude_3fm_n", |m| m.sp1_mesh_harmonics_n[2]),
    ("sp1_amplitude_fp_n", |m| {
        m.sp1_unbalance_lines_n[0].unwrap_or(f64::NAN)
    }),
    ("sp1_amplitude_fr_n", |m| {
        m.sp1_unbalance_lines_n[1].unwrap_or(f64::NAN)
    }),
];

fn body_e(m: &RunMetrics, name: &str, vib: bool) -> MeanStd {
    let v = if vib {
        &m.vibration_kinetic_energy_j
    } else {
        &m.kinetic_energy_j
    };
    m.body_names
        .iter()
        .position(|n| n == name)
        .and_then(|i| v.get(i).copied())
        .unwrap_or(MeanStd {
            mean: f64::NAN,
            std: f64::NAN,
        })
}

fn support_e(m: &RunMetrics, name: &str) -> MeanStd {
    m.support_names
        .iter()
        .position(|n| n == name)
        .and_then(|i| m.support_strain_energy_j.get(i).copied())
        .unwrap_or(MeanStd {
            mean: f64::NAN,
            std: f64::NAN,
        })
}

/// The table rows of `summary`, one per record, matching [`table_header`]. Numbers use
/// Rust's shortest round-trip formatting; a failed run has empty metric cells and its error.
pub fn table_rows(summary: &StudySummary) -> Vec<Vec<String>> {
    summary
        .runs
        .iter()
        .map(|r| {
            let mut row = vec![
                r.index.to_string(),
                r.id.clone(),
                match r.status {
                    RunStatus::Ok => "ok".into(),
                    RunStatus::Failed => "failed".into(),
                },
            ];
            row.extend(r.point.iter().map(|(_, v)| v.clone()));
            for (_, f) in METRIC_COLUMNS {
                row.push(
                    r.metrics
                        .as_ref()
                        .map_or(String::new(), |m| f(m).to_string()),
                );
            }
            row.push(r.real_time_factor.to_string());
            row.push(r.error.clone().unwrap_or_default());
            row
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every metric column of a sweep names something the run measured: none is NaN on the
    /// default gearbox, except the unbalance lines of a run without unbalance. (The sun and
    /// ring support strain energies were NaN: their lookup used `sun` and `ring`, while the
    /// supports are `sun_support` and `ring_support`; issue 15.)
    #[test]
    fn every_metric_column_is_measured() {
        let cfg = crate::config::ValidConfig::embedded_default();
        let settings = RunSettings {
            duration_s: 0.02,
            settle_s: 0.005,
            energy_stride: 3,
        };
        let m = run_config(&cfg, &settings).unwrap();
        for (name, f) in METRIC_COLUMNS {
            let unbalance_line = name.starts_with("sp1_amplitude_f") && !name.contains("fm");
            if unbalance_line && m.sp1_unbalance_lines_n.iter().all(Option::is_none) {
                continue;
            }
            assert!(f(&m).is_finite(), "{name} = {}", f(&m));
        }
        assert!(m.support_names.iter().any(|n| n == "sun_support"));
    }
}
