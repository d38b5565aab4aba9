//! `gearbox_twin dataset --config FILE --out DIR`: a labelled vibration data set over a
//! scenario grid (fault scenarios × input speeds × loads × noise seeds), for training and
//! scoring fault detectors against known ground truth.
//!
//! The spec file (example: `config/dataset_example.yaml`) has one top-level key:
//!
//! ```yaml
//! dataset:
//!   base: default                 # or a gearbox config / override file, relative to this file
//!   overrides: {sensors.housing.path_floor: 0.1}   # dotted paths, applied to every run
//!   duration_s: 0.5               # recorded time per run, after the settle
//!   settle_s: 0.1                 # leading time not recorded (start transient)
//!   speeds_rpm: [6000, 9000]
//!   loads_n_m: [4920, 9840]
//!   seeds: [1, 2]                 # sensor-noise seeds (sensors.seed)
//!   scenarios:
//!     - {name: healthy, faults: []}
//!     - name: sun_crack
//!       faults: [{kind: tooth_crack, member: sun, tooth: 3, severity: 0.5}]
//! ```
//!
//! The scenario grid is a [`Grid`] over the axes `faults` (one value per scenario),
//! `operating.input_speed_rpm`, `operating.load_torque_n_m` and `sensors.seed`, so it has the
//! sweep's deterministic order and its validation (every point validates before anything
//! runs); runs go in parallel through [`run_parallel`] with the sweep's progress bar. The
//! spec parsing and grid building here are pure; [`dataset_command`] is front-end code (it
//! writes files). Output in `DIR`:
//!
//! - `index.csv`: one row per run (run id, scenario, healthy, fault kinds / members / teeth /
//!   severities / onsets joined by `;`, speed, load, seed, samples, status, file paths);
//! - `dataset.json`: the spec, the channel list and the run count;
//! - `runs/<id>/signals.csv`: `time_s` (simulated time) and every sensor channel
//!   (accelerometers [m/s²], tachometers) at the engine sample rate;
//! - `runs/<id>/labels.json`: the run's labels ([`RunLabels`]): scenario, every fault with
//!   kind, member, tooth, severity, onset and ramp, speed, load, seed, sample rate, channels,
//!   and the ground-truth fault state at the end of the run;
//! - `runs/<id>/config.yaml`: the full config of the run.
//!
//! Bad input (unreadable or invalid spec, a grid point that does not validate, no
//! accelerometer, an existing data set in `DIR`) is a [`StudyError`]: exit code 2, nothing
//! written.

use std::collections::BTreeMap;
use std::fs;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use gearbox_twin_core::config::path::Value;
use serde::{Deserialize, Serialize};

use super::cli::{progress_bar, read_config, run_parallel};
use super::{Axis, Grid, StudyError, apply_overrides};
use crate::faults::{FaultConfig, FaultState};
use crate::sensors::SensorChannel;
use crate::simulation::{SampleView, Simulation};
use crate::{GearboxConfig, Model, ValidConfig};

fn default_base() -> String {
    "default".into()
}
fn default_settle() -> f64 {
    0.05
}
fn default_seeds() -> Vec<u64> {
    vec![1]
}

/// The spec file: `dataset:` and nothing else.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DatasetFile {
    /// The data set.
    pub dataset: DatasetSpec,
}

/// A data-set spec (module docs).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DatasetSpec {
    /// `default` (the embedded gearbox) or a config / override file, relative to the spec
    /// file's directory. Default `default`.
    #[serde(default = "default_base")]
    pub base: String,
    /// Dotted-path overrides applied to the base for every run; default none.
    #[serde(default)]
    pub overrides: BTreeMap<String, Value>,
    /// Recorded simulated time per run, after the settle [s], in (0, 600].
    pub duration_s: f64,
    /// Leading simulated time that is simulated but not recorded [s], in [0, 60]; default 0.05.
    #[serde(default = "default_settle")]
    pub settle_s: f64,
    /// Input (sun) speeds [rpm], each > 0.
    pub speeds_rpm: Vec<f64>,
    /// Output load torques [N·m], each finite.
    pub loads_n_m: Vec<f64>,
    /// Sensor-noise seeds; default `[1]`.
    #[serde(default = "default_seeds")]
    pub seeds: Vec<u64>,
    /// Fault scenarios (at least one; names unique, `[A-Za-z0-9_.-]+`).
    pub scenarios: Vec<Scenario>,
}

/// One fault scenario: a name and the faults active in it (empty = healthy).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    /// Name (label of the runs).
    pub name: String,
    /// Faults (the config's `faults:` list); default none.
    #[serde(default)]
    pub faults: Vec<FaultConfig>,
}

/// Most runs a data set may have.
pub const MAX_RUNS: usize = 100_000;

impl DatasetSpec {
    /// Parses a spec file's text. Errors name the key.
    pub fn from_yaml_str(text: &str) -> Result<DatasetSpec, StudyError> {
        let f: DatasetFile = gearbox_twin_core::config::path::yaml_from_str(text)
            .map_err(|e| StudyError::Input(format!("dataset spec: {e}")))?;
        f.dataset.validate()?;
        Ok(f.dataset)
    }

    /// Checks ranges, non-empty lists and scenario names (the fault entries and the operating
    /// points are validated against the config rules by [`DatasetSpec::grid`]).
    pub fn validate(&self) -> Result<(), StudyError> {
        let bad = |path: &str, value: String, rule: &str| {
            StudyError::Input(format!("dataset.{path} = {value}: {rule}"))
        };
        if !(self.duration_s.is_finite() && self.duration_s > 0.0 && self.duration_s <= 600.0) {
            return Err(bad(
                "duration_s",
                self.duration_s.to_string(),
                "must be in (0, 600]",
            ));
        }
        if !(self.settle_s.is_finite() && (0.0..=60.0).contains(&self.settle_s)) {
            return Err(bad(
                "settle_s",
                self.settle_s.to_string(),
                "must be in [0, 60]",
            ));
        }
        for (key, list) in [
            ("speeds_rpm", &self.speeds_rpm),
            ("loads_n_m", &self.loads_n_m),
        ] {
            if list.is_empty() {
                return Err(bad(key, "[]".into(), "needs at least one value"));
            }
            for (i, v) in list.iter().enumerate() {
                let ok = v.is_finite() && (key != "speeds_rpm" || *v > 0.0);
                if !ok {
                    return Err(bad(
                        &format!("{key}.{i}"),
                        v.to_string(),
                        if key == "speeds_rpm" {
                            "must be finite and > 0"
                        } else {
                            "must be finite"
                        },
                    ));
                }
            }
        }
        if self.seeds.is_empty() {
            return Err(bad("seeds", "[]".into(), "needs at least one seed"));
        }
        if self.scenarios.is_empty() {
            return Err(bad("scenarios", "[]".into(), "needs at least one scenario"));
        }
        for (i, s) in self.scenarios.iter().enumerate() {
            let ok = !s.name.is_empty()
                && s.name
                    .chars()
                    .all(|c| c.is_ascii_alphanumeric() || "_.-".contains(c));
            if !ok {
                return Err(bad(
                    &format!("scenarios.{i}.name"),
                    format!("{:?}", s.name),
                    "must be non-empty and use only A-Z a-z 0-9 _ . -",
                ));
            }
            if self.scenarios[..i].iter().any(|o| o.name == s.name) {
                return Err(bad(
                    &format!("scenarios.{i}.name"),
                    s.name.clone(),
                    "must be unique",
                ));
            }
        }
        let runs = self.scenarios.len() as u128
            * self.speeds_rpm.len() as u128
            * self.loads_n_m.len() as u128
            * self.seeds.len() as u128;
        if runs > MAX_RUNS as u128 {
            return Err(bad(
                "scenarios",
                format!("{runs} runs"),
                &format!("the grid must have at most {MAX_RUNS} runs"),
            ));
        }
        Ok(())
    }

    /// The scenario grid over `base` (axes: scenario faults, speed, load, seed; the last
    /// varies fastest). Validates every point; the base must have an accelerometer.
    pub fn grid(&self, base: &GearboxConfig) -> Result<Grid, StudyError> {
        let ov: Vec<(String, Value)> = self
            .overrides
            .iter()
            .map(|(k, v)| (k.clone(), v.clone()))
            .collect();
        let base = apply_overrides(base, &ov).map_err(|e| {
            StudyError::Input(format!("dataset.overrides: {}", StudyError::from(e)))
        })?;
        if base.sensors.accelerometers.is_empty() {
            return Err(StudyError::Input(
                "dataset: the base config has no accelerometer (sensors.accelerometers): a \
                 data set needs at least one vibration channel"
                    .into(),
            ));
        }
        let num = |v: &[f64]| v.iter().map(|x| format!("{x:?}")).collect::<Vec<_>>();
        let faults = self
            .scenarios
            .iter()
            .map(|s| serde_json::to_string(&s.faults).expect("faults serialize"))
            .collect();
        let axes = vec![
            Axis {
                path: "faults".into(),
                values: faults,
            },
            Axis {
                path: "operating.input_speed_rpm".into(),
                values: num(&self.speeds_rpm),
            },
            Axis {
                path: "operating.load_torque_n_m".into(),
                values: num(&self.loads_n_m),
            },
            Axis {
                path: "sensors.seed".into(),
                values: self.seeds.iter().map(u64::to_string).collect(),
            },
        ];
        let grid = Grid::new(base.into_inner(), axes)?;
        let all: Vec<usize> = (0..grid.len()).collect();
        grid.validate_indices(&all).map_err(|e| match e {
            StudyError::InvalidPoint {
                index,
                point,
                source,
            } => StudyError::Input(format!(
                "dataset run {index} (scenario {}; {point}): {source}",
                self.scenarios[grid.coordinates(index)[0]].name
            )),
            other => other,
        })?;
        Ok(grid)
    }
}

/// One fault of a run's labels.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FaultLabel {
    /// Ground-truth label (`tooth_crack@sun#3`).
    pub name: String,
    /// Kind (`tooth_crack`, …).
    pub kind: String,
    /// Member (`sun`, `planet2`, `ring`).
    pub member: String,
    /// Tooth (local faults).
    pub tooth: Option<u32>,
    /// Full severity, unit per kind (docs/sensors.md).
    pub severity: f64,
    /// Onset, simulated time [s] (the `time_s` column of `signals.csv`).
    pub onset_s: f64,
    /// Ramp to full severity [s].
    pub ramp_s: f64,
}

/// `labels.json` of one run.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RunLabels {
    /// Run id (`run_003`).
    pub run_id: String,
    /// Grid index.
    pub index: usize,
    /// Scenario name.
    pub scenario: String,
    /// No fault configured.
    pub healthy: bool,
    /// Faults of the scenario.
    pub faults: Vec<FaultLabel>,
    /// Input (sun) speed [rpm].
    pub input_speed_rpm: f64,
    /// Output load torque [N·m].
    pub load_torque_n_m: f64,
    /// Sensor-noise seed.
    pub seed: u64,
    /// Sample rate [Hz].
    pub sample_rate_hz: f64,
    /// Simulated time of the first recorded sample [s].
    pub record_start_s: f64,
    /// Recorded samples.
    pub samples: usize,
    /// Channels of `signals.csv` after `time_s`.
    pub channels: Vec<SensorChannel>,
    /// Ground truth at the end of the run.
    pub fault_state_end: Option<FaultState>,
    /// `ok` or `failed`.
    pub status: String,
    /// Why the run failed.
    pub error: Option<String>,
}

/// Options of `gearbox_twin dataset`.
#[derive(Debug, Clone)]
pub struct DatasetOptions {
    /// Spec file.
    pub config: PathBuf,
    /// Output directory.
    pub out: PathBuf,
    /// Worker threads; `None` = all cores.
    pub jobs: Option<usize>,
    /// Progress bar on stderr.
    pub progress: bool,
}

/// What `dataset` did.
#[derive(Debug, Clone)]
pub struct DatasetOutcome {
    /// Labels of every run, in grid order.
    pub runs: Vec<RunLabels>,
    /// Runs that failed.
    pub failed: usize,
    /// Worker threads used.
    pub threads: usize,
}

/// Reads the spec at `path` and its base config (relative to the spec's directory).
pub fn load_spec(path: &Path) -> Result<(DatasetSpec, ValidConfig), StudyError> {
    let text = fs::read_to_string(path)
        .map_err(|e| StudyError::Input(format!("cannot read {}: {e}", path.display())))?;
    let spec = DatasetSpec::from_yaml_str(&text)
        .map_err(|e| StudyError::Input(format!("{}: {e}", path.display())))?;
    let base = if spec.base == "default" {
        ValidConfig::embedded_default()
    } else {
        let dir = path.parent().unwrap_or(Path::new("."));
        read_config(Some(&dir.join(&spec.base)))?
    };
    Ok((spec, base))
}

/// `gearbox_twin dataset` (module docs).
pub fn dataset_command(opts: &DatasetOptions) -> Result<DatasetOutcome> {
    let (spec, base) = load_spec(&opts.config)?;
    let grid = spec.grid(&base)?;
    if opts.out.join("index.csv").exists() {
        return Err(StudyError::Input(format!(
            "{} already holds a data set (index.csv); choose another --out",
            opts.out.display()
        ))
        .into());
    }
    let runs_dir = opts.out.join("runs");
    fs::create_dir_all(&runs_dir).with_context(|| format!("creating {}", runs_dir.display()))?;
    let indices: Vec<usize> = (0..grid.len()).collect();
    let bar = progress_bar(indices.len(), opts.progress);
    let cb = |d: usize, _t: usize| {
        if let Some(b) = &bar {
            b.set_position(d as u64);
        }
    };
    let (results, threads) = run_parallel(&indices, opts.jobs, &cb, |i| {
        record_run(&grid, &spec, i, &runs_dir.join(grid.run_id(i)))
    })?;
    if let Some(b) = bar {
        b.finish_and_clear();
    }
    let runs = results.into_iter().collect::<Result<Vec<_>>>()?;
    write_index(&opts.out, &runs)?;
    let summary = serde_json::json!({
        "format": "gearbox_twin.dataset/1",
        "spec": spec,
        "runs": runs.len(),
        "channels": runs.first().map(|r| &r.channels),
    });
    fs::write(
        opts.out.join("dataset.json"),
        serde_json::to_string_pretty(&summary)? + "\n",
    )?;
    let failed = runs.iter().filter(|r| r.status != "ok").count();
    Ok(DatasetOutcome {
        runs,
        failed,
        threads,
    })
}

/// Simulates grid point `index` and writes its files into `dir`. A simulation failure is
/// recorded in the labels (`status: failed`); an I/O failure is an error.
fn record_run(grid: &Grid, spec: &DatasetSpec, index: usize, dir: &Path) -> Result<RunLabels> {
    let cfg = grid.config_at(index).expect("validated before running");
    fs::create_dir_all(dir)?;
    fs::write(dir.join("config.yaml"), cfg.to_yaml_string())?;
    let scenario = &spec.scenarios[grid.coordinates(index)[0]];
    let model = Model::new(&cfg).expect("validated before running");
    let mut sim = Simulation::new(model);
    let fs_hz = sim.sample_rate_hz();
    let channels = sim.sensor_channels().to_vec();
    let file = dir.join("signals.csv");
    let mut w = BufWriter::new(
        fs::File::create(&file).with_context(|| format!("creating {}", file.display()))?,
    );
    let mut header = String::from("time_s");
    for c in &channels {
        header.push(',');
        header.push_str(&c.name);
    }
    writeln!(w, "{header}")?;
    let skip = (spec.settle_s * fs_hz).round() as u64;
    let total = skip as usize + (spec.duration_s * fs_hz).round() as usize;
    let mut samples = 0usize;
    let mut io_error: Option<std::io::Error> = None;
    let mut line = String::new();
    let mut sink = |s: &SampleView<'_>| {
        if s.index <= skip || io_error.is_some() {
            return;
        }
        line.clear();
        use std::fmt::Write as _;
        let _ = write!(line, "{:?}", s.time_s);
        for v in s.sensors {
            let _ = write!(line, ",{v:?}");
        }
        if let Err(e) = writeln!(w, "{line}") {
            io_error = Some(e);
        }
        samples += 1;
    };
    let result = sim.advance(total, &mut sink);
    if let Some(e) = io_error {
        return Err(e).with_context(|| format!("writing {}", file.display()));
    }
    w.flush()?;
    let labels = RunLabels {
        run_id: grid.run_id(index),
        index,
        scenario: scenario.name.clone(),
        healthy: scenario.faults.is_empty(),
        faults: scenario
            .faults
            .iter()
            .map(|f| FaultLabel {
                name: f.label(),
                kind: f.kind.name().into(),
                member: f.member.name(),
                tooth: f.kind.is_local().then_some(f.tooth),
                severity: f.severity,
                onset_s: f.onset_s,
                ramp_s: f.ramp_s,
            })
            .collect(),
        input_speed_rpm: cfg.operating.input_speed_rpm,
        load_torque_n_m: cfg.operating.load_torque_n_m,
        seed: cfg.sensors.seed,
        sample_rate_hz: fs_hz,
        record_start_s: (skip + 1) as f64 / fs_hz,
        samples,
        channels,
        fault_state_end: Some(sim.fault_state()),
        status: if result.is_ok() { "ok" } else { "failed" }.into(),
        error: result.err().map(|e| e.to_string()),
    };
    fs::write(
        dir.join("labels.json"),
        serde_json::to_string_pretty(&labels)? + "\n",
    )?;
    Ok(labels)
}

fn write_index(out: &Path, runs: &[RunLabels]) -> Result<()> {
    let mut w = csv::Writer::from_path(out.join("index.csv"))?;
    w.write_record([
        "run_id",
        "scenario",
        "healthy",
        "fault_kinds",
        "fault_members",
        "fault_teeth",
        "fault_severities",
        "fault_onsets_s",
        "input_speed_rpm",
        "load_torque_n_m",
        "seed",
        "sample_rate_hz",
        "samples",
        "status",
        "signals",
        "labels",
    ])?;
    for r in runs {
        let join = |f: &dyn Fn(&FaultLabel) -> String| {
            r.faults.iter().map(f).collect::<Vec<_>>().join(";")
        };
        w.write_record([
            r.run_id.clone(),
            r.scenario.clone(),
            r.healthy.to_string(),
            join(&|f| f.kind.clone()),
            join(&|f| f.member.clone()),
            join(&|f| f.tooth.map_or(String::new(), |t| t.to_string())),
            join(&|f| format!("{:?}", f.severity)),
            join(&|f| format!("{:?}", f.onset_s)),
            format!("{:?}", r.input_speed_rpm),
            format!("{:?}", r.load_torque_n_m),
            r.seed.to_string(),
            format!("{:?}", r.sample_rate_hz),
            r.samples.to_string(),
            r.status.clone(),
            format!("runs/{}/signals.csv", r.run_id),
            format!("runs/{}/labels.json", r.run_id),
        ])?;
    }
    w.flush()?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    const SPEC: &str = "dataset:
  duration_s: 0.1
  speeds_rpm: [6000, 9000]
  loads_n_m: [9840]
  seeds: [1, 2]
  scenarios:
    - {name: healthy}
    - name: sun_crack
      faults: [{kind: tooth_crack, member: sun, tooth: 3, severity: 0.5}]
";

    #[test]
    fn spec_expands_into_a_validated_grid_scenario_slowest() {
        let s = DatasetSpec::from_yaml_str(SPEC).unwrap();
        let g = s.grid(&GearboxConfig::embedded_default()).unwrap();
        assert_eq!(g.len(), 2 * 2 * 2);
        let c = g.config_at(5).unwrap(); // scenario 1, speed 0, load 0, seed 1
        assert_eq!(c.faults.len(), 1);
        assert_eq!(c.operating.input_speed_rpm, 6000.0);
        assert_eq!(c.sensors.seed, 2);
        assert!(g.config_at(0).unwrap().faults.is_empty());
    }

    #[test]
    fn bad_specs_name_the_key() {
        let cases = [
            (
                SPEC.replace("duration_s: 0.1", "duration_s: -1"),
                "duration_s",
            ),
            (SPEC.replace("[6000, 9000]", "[6000, .nan]"), "speeds_rpm.1"),
            (SPEC.replace("seeds: [1, 2]", "seeds: []"), "seeds"),
            (
                SPEC.replace("name: sun_crack", "name: healthy"),
                "scenarios.1.name",
            ),
            (SPEC.replace("duration_s", "duration"), "unknown field"),
        ];
        for (text, key) in cases {
            let e = DatasetSpec::from_yaml_str(&text).unwrap_err().to_string();
            assert!(e.contains(key), "{key}: {e}");
        }
        let s = DatasetSpec::from_yaml_str(&SPEC.replace("tooth: 3", "tooth: 99")).unwrap();
        let e = s
            .grid(&GearboxConfig::embedded_default())
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("sun_crack") && e.contains("faults.0.tooth"),
            "{e}"
        );
    }
}
