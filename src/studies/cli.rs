//! Front-end functions of the `sweep`, `merge` and `spectrum` subcommands: parallel
//! execution, wall-clock timing, progress bar, CSV/JSON/PNG files. The binary only parses
//! arguments into the option structs below and calls these functions.
//!
//! Exit codes: every bad-input error is returned as an `anyhow::Error` wrapping a
//! [`StudyError`]; the binary maps `e.downcast_ref::<StudyError>().is_some()` to exit code 2
//! and anything else (I/O while writing, a plot that cannot be drawn) to 1. A sweep in which
//! some runs fail (non-finite or runaway state) still writes its outputs; the failed runs
//! have `status: failed` and the function returns [`SweepOutcome::failed`] > 0 so the binary
//! can exit with 1.

use std::fs;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Instant;

use anyhow::{Context, Result};
use plotters::prelude::*;
use rayon::prelude::*;

use super::peaks::{Basis, Peak, PeakOptions, find_peaks};
use super::{
    Axis, Grid, METRIC_COLUMNS, RunRecord, RunSettings, RunStatus, SUMMARY_FORMAT, Shard,
    StudyDescription, StudyError, StudySummary, load_config_text, merge, run_point, table_header,
    table_rows,
};
use crate::ValidConfig;
use crate::analysis::spectrum::averaged_spectrum;
use crate::geometry::{CharacteristicFrequencies, SpeedRatios};
use crate::report::plot::{LineChart, Series};

/// Reads a config file in either form [`load_config_text`] accepts, or the embedded default
/// when `path` is `None`. Unreadable file → [`StudyError::Input`].
pub fn read_config(path: Option<&Path>) -> Result<ValidConfig, StudyError> {
    match path {
        None => Ok(ValidConfig::embedded_default()),
        Some(p) => {
            let text = fs::read_to_string(p).map_err(|e| {
                StudyError::Input(format!("cannot read config {}: {e}", p.display()))
            })?;
            load_config_text(&text).map_err(|e| match e {
                StudyError::Config(c) => StudyError::Input(format!("{}: {c}", p.display())),
                other => other,
            })
        }
    }
}

/// Options of `gearbox_twin sweep`.
#[derive(Debug, Clone)]
pub struct SweepOptions {
    /// Base config (full or override file); `None` = embedded default.
    pub config: Option<PathBuf>,
    /// Axes, each `PATH=V1,V2,...` (see [`Axis::parse`]); at least one.
    pub sets: Vec<String>,
    /// Output directory (created).
    pub out: PathBuf,
    /// `I/N` (0-based) or `None` for the whole grid.
    pub shard: Option<String>,
    /// Run settings (duration, settle, energy stride).
    pub settings: RunSettings,
    /// Worker threads; `None` = all cores (rayon's default).
    pub jobs: Option<usize>,
    /// Show a progress bar on stderr (the binary passes `stderr().is_terminal()`).
    pub progress: bool,
    /// Write the comparison PNGs.
    pub plots: bool,
}

/// What a sweep did.
#[derive(Debug, Clone)]
pub struct SweepOutcome {
    /// The summary written to `out/summary.json`.
    pub summary: StudySummary,
    /// Runs that failed.
    pub failed: usize,
    /// Wall time of the whole sweep [s].
    pub wall_s: f64,
    /// Worker threads used.
    pub threads: usize,
}

/// Runs `indices` of `grid` on a pool of `jobs` threads (all cores when `None`), calling
/// `progress(done, total)` after each run (from worker threads). Records come back in
/// `indices` order with `wall_s` and `real_time_factor` set.
pub fn run_grid_parallel(
    grid: &Grid,
    indices: &[usize],
    settings: &RunSettings,
    jobs: Option<usize>,
    progress: &(dyn Fn(usize, usize) + Sync),
) -> Result<(Vec<RunRecord>, usize)> {
    let simulated = settings.settle_s + settings.duration_s;
    run_parallel(indices, jobs, progress, |i| {
        let t0 = Instant::now();
        let mut r = run_point(grid, i, settings);
        r.wall_s = t0.elapsed().as_secs_f64();
        r.real_time_factor = simulated / r.wall_s.max(1e-12);
        r
    })
}

/// Maps `run` over `indices` on a rayon pool of `jobs` threads (all cores when `None`),
/// calling `progress(done, total)` after each item; results in `indices` order, and the
/// number of threads used.
pub fn run_parallel<T: Send>(
    indices: &[usize],
    jobs: Option<usize>,
    progress: &(dyn Fn(usize, usize) + Sync),
    run: impl Fn(usize) -> T + Sync,
) -> Result<(Vec<T>, usize)> {
    let mut b = rayon::ThreadPoolBuilder::new();
    if let Some(j) = jobs {
        b = b.num_threads(j.max(1));
    }
    let pool = b.build().context("building the thread pool")?;
    let done = AtomicUsize::new(0);
    let total = indices.len();
    let out = pool.install(|| {
        indices
            .par_iter()
            .map(|&i| {
                let r = run(i);
                progress(done.fetch_add(1, Ordering::Relaxed) + 1, total);
                r
            })
            .collect::<Vec<_>>()
    });
    Ok((out, pool.current_num_threads()))
}

/// A progress bar of `len` runs on stderr, or `None` when `show` is false.
pub fn progress_bar(len: usize, show: bool) -> Option<indicatif::ProgressBar> {
    show.then(|| {
        let b = indicatif::ProgressBar::new(len as u64);
        b.set_style(
            indicatif::ProgressStyle::with_template("{bar:40} {pos}/{len} runs, eta {eta}")
                .expect("valid template"),
        );
        b
    })
}

/// `gearbox_twin sweep`: expands the grid, selects the shard, validates every selected point
/// (bad input → `StudyError`, exit 2, before anything runs), runs them in parallel, and
/// writes into `out`:
/// - `summary.json` ([`StudySummary`]; `merge` input),
/// - `summary.csv` (one row per run, columns of [`table_header`]),
/// - `runs/<id>/config.yaml` and `runs/<id>/record.json` per run,
/// - `plots/<axis>__{load_sharing,load_sharing_mean,mesh_force,contact,energy}.png` per
///   swept axis with at least two values (only when `plots`).
pub fn sweep_command(opts: &SweepOptions) -> Result<SweepOutcome> {
    opts.settings.validate()?;
    let base = read_config(opts.config.as_deref())?;
    let axes = opts
        .sets
        .iter()
        .map(|s| Axis::parse(s))
        .collect::<Result<Vec<_>, _>>()?;
    let grid = Grid::new(base.into_inner(), axes)?;
    let shard = match &opts.shard {
        Some(s) => Shard::parse(s)?,
        None => Shard::ALL,
    };
    let indices = shard.indices(grid.len());
    grid.validate_indices(&indices)?;
    let name = opts
        .config
        .as_ref()
        .and_then(|p| p.file_stem())
        .map_or("default".to_string(), |s| s.to_string_lossy().into_owned());
    fs::create_dir_all(&opts.out).with_context(|| format!("creating {}", opts.out.display()))?;
    let bar = progress_bar(indices.len(), opts.progress);
    let t0 = Instant::now();
    let cb = |d: usize, _t: usize| {
        if let Some(b) = &bar {
            b.set_position(d as u64);
        }
    };
    let (runs, threads) = run_grid_parallel(&grid, &indices, &opts.settings, opts.jobs, &cb)?;
    if let Some(b) = bar {
        b.finish_and_clear();
    }
    let wall_s = t0.elapsed().as_secs_f64();
    let runs_dir = opts.out.join("runs");
    for r in &runs {
        let d = runs_dir.join(&r.id);
        fs::create_dir_all(&d)?;
        if let Ok(c) = grid.config_at(r.index) {
            fs::write(d.join("config.yaml"), c.to_yaml_string())?;
        }
        fs::write(
            d.join("record.json"),
            serde_json::to_string_pretty(r)? + "\n",
        )?;
    }
    let failed = runs
        .iter()
        .filter(|r| r.status == RunStatus::Failed)
        .count();
    let summary = StudySummary {
        format: SUMMARY_FORMAT.to_string(),
        study: StudyDescription::new(&name, &grid, &opts.settings),
        shards: vec![[shard.index, shard.count]],
        missing: Vec::new(),
        runs,
    };
    write_study_outputs(&summary, &opts.out, opts.plots)?;
    Ok(SweepOutcome {
        summary,
        failed,
        wall_s,
        threads,
    })
}

/// `gearbox_twin merge`: reads each input (a `summary.json` or a directory holding one),
/// joins them with [`merge`], and writes `summary.json`, `summary.csv` and (when `plots`) the
/// comparison plots into `out`. An unreadable input or a mismatch → `StudyError`, exit 2.
/// Incomplete coverage is not an error: the returned summary's `missing` lists the indices
/// (the binary should warn).
pub fn merge_command(inputs: &[PathBuf], out: &Path, plots: bool) -> Result<StudySummary> {
    if inputs.is_empty() {
        return Err(StudyError::Merge("no input summaries given".into()).into());
    }
    let mut parts = Vec::new();
    for p in inputs {
        let f = if p.is_dir() {
            p.join("summary.json")
        } else {
            p.clone()
        };
        let text = fs::read_to_string(&f)
            .map_err(|e| StudyError::Input(format!("cannot read {}: {e}", f.display())))?;
        let s: StudySummary = serde_json::from_str(&text).map_err(|e| {
            StudyError::Input(format!("{} is not a study summary: {e}", f.display()))
        })?;
        parts.push(s);
    }
    let merged = merge(&parts)?;
    fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    write_study_outputs(&merged, out, plots)?;
    Ok(merged)
}

/// Writes `summary.json`, `summary.csv` and (when `plots`) the comparison PNGs of `summary`
/// into `out` (which must exist).
pub fn write_study_outputs(summary: &StudySummary, out: &Path, plots: bool) -> Result<()> {
    fs::write(
        out.join("summary.json"),
        serde_json::to_string_pretty(summary)? + "\n",
    )?;
    let mut w = csv::Writer::from_path(out.join("summary.csv"))?;
    w.write_record(table_header(&summary.study))?;
    for row in table_rows(summary) {
        w.write_record(&row)?;
    }
    w.flush()?;
    if plots {
        write_comparison_plots(summary, &out.join("plots"))?;
    }
    Ok(())
}

/// Unit of a config path from its suffix (`_m` → m, `_n_m` → N m, ...); empty if none.
pub fn unit_of(path: &str) -> &'static str {
    const SUFFIXES: &[(&str, &str)] = &[
        ("_n_m_rad", "N m/rad"),
        ("_n_mm_um", "N/(mm µm)"),
        ("_kg_m2", "kg m²"),
        ("_kg_m", "kg m"),
        ("_n_m_s", "N m/s"),
        ("_n_m", "N m"),
        ("_rad_s2", "rad/s²"),
        ("_rad_s", "rad/s"),
        ("_mm_s", "mm/s"),
        ("_rpm", "rpm"),
        ("_deg", "deg"),
        ("_hz", "Hz"),
        ("_kg", "kg"),
        ("_m", "m"),
        ("_s", "s"),
    ];
    let last = path.rsplit('.').next().unwrap_or(path);
    if last == "amplitude" && path.contains("transmission_error") {
        return "m";
    }
    SUFFIXES
        .iter()
        .find(|(s, _)| last.ends_with(s))
        .map_or("", |(_, u)| u)
}

/// Plot groups: (file suffix, y label, log y, metric column names).
const PLOT_GROUPS: &[(&str, &str, bool, &[&str])] = &[
    (
        "load_sharing",
        "load-sharing coefficient, window max (Eq. 28) [-]",
        false,
        &["b_s", "b_s_prime", "b_r", "b_r_prime"],
    ),
    (
        "load_sharing_mean",
        "load-sharing coefficient, time mean of max_n (Eq. 28) [-]",
        false,
        &["b_s_mean", "b_s_prime_mean", "b_r_mean", "b_r_prime_mean"],
    ),
    (
        "mesh_force",
        "normal mesh force [N]",
        false,
        &[
            "sun_planet_peak_force_n",
            "sun_planet_rms_force_n",
            "ring_planet_peak_force_n",
            "ring_planet_rms_force_n",
        ],
    ),
    (
        "contact",
        "fraction of samples [-]",
        false,
        &[
            "contact_loss_fraction",
            "contact_loss_fraction_max",
            "backflank_contact_fraction",
            "backflank_contact_fraction_max",
        ],
    ),
    (
        "energy",
        "mean energy [J]",
        true,
        &[
            "sun_vibration_kinetic_energy_j",
            "ring_vibration_kinetic_energy_j",
            "planet1_vibration_kinetic_energy_j",
            "planet1_bearing_right_strain_energy_j",
            "sun_support_strain_energy_j",
            "mesh_strain_energy_j",
        ],
    ),
];

fn metric(name: &str) -> fn(&super::RunMetrics) -> f64 {
    METRIC_COLUMNS
        .iter()
        .find(|(n, _)| *n == name)
        .map(|(_, f)| *f)
        .expect("plot metric is a table column")
}

/// One PNG per swept axis (with ≥ 2 values) and plot group, in `dir`. With one axis the
/// lines are the group's metrics; with more axes, the group's first metric is drawn once per
/// combination of the other axes (at most 6 lines, labelled with those values).
pub fn write_comparison_plots(summary: &StudySummary, dir: &Path) -> Result<()> {
    fs::create_dir_all(dir)?;
    let axes = &summary.study.axes;
    let st = &summary.study.settings;
    let ok: Vec<&RunRecord> = summary
        .runs
        .iter()
        .filter(|r| r.status == RunStatus::Ok && r.metrics.is_some())
        .collect();
    for (ai, axis) in axes.iter().enumerate() {
        if axis.values.len() < 2 {
            continue;
        }
        let numeric: Option<Vec<f64>> = axis.values.iter().map(|v| v.parse().ok()).collect();
        let mut unit = unit_of(&axis.path).to_string();
        let mut scale = 1.0;
        if let Some(v) = &numeric
            && unit == "m"
            && v.iter().all(|x| x.abs() < 1e-2)
        {
            unit = "µm".into();
            scale = 1e6;
        }
        let x_label = match (&numeric, unit.is_empty()) {
            (Some(_), false) => format!("{} [{unit}]", axis.path),
            (Some(_), true) => axis.path.clone(),
            (None, _) => format!("{} (value number)", axis.path),
        };
        let xval = |r: &RunRecord| -> f64 {
            let pos = axis
                .values
                .iter()
                .position(|v| *v == r.point[ai].1)
                .unwrap_or(0);
            numeric.as_ref().map_or(pos as f64, |v| v[pos] * scale)
        };
        // group the runs by the values of the other axes
        let mut groups: Vec<(String, Vec<&RunRecord>)> = Vec::new();
        for r in &ok {
            let key: Vec<String> = r
                .point
                .iter()
                .enumerate()
                .filter(|(k, _)| *k != ai)
                .map(|(_, (p, v))| format!("{}={v}", p.rsplit('.').next().unwrap_or(p)))
                .collect();
            let key = key.join(", ");
            match groups.iter_mut().find(|(k, _)| *k == key) {
                Some((_, v)) => v.push(r),
                None => groups.push((key, vec![r])),
            }
        }
        for (_, g) in &mut groups {
            g.sort_by(|a, b| xval(a).total_cmp(&xval(b)));
        }
        groups.truncate(6);
        let stem: String = axis
            .path
            .chars()
            .map(|c| {
                if c.is_ascii_alphanumeric() || c == '_' {
                    c
                } else {
                    '_'
                }
            })
            .collect();
        for (suffix, y_label, log_y, cols) in PLOT_GROUPS {
            let mut data: Vec<(String, Vec<f64>, Vec<f64>)> = Vec::new();
            if groups.len() <= 1 {
                let g = groups.first().map(|(_, g)| g.clone()).unwrap_or_default();
                for c in *cols {
                    let f = metric(c);
                    data.push((
                        c.to_string(),
                        g.iter().map(|r| xval(r)).collect(),
                        g.iter()
                            .map(|r| f(r.metrics.as_ref().expect("ok run")))
                            .collect(),
                    ));
                }
            } else {
                let f = metric(cols[0]);
                for (k, g) in &groups {
                    data.push((
                        format!("{} ({k})", cols[0]),
                        g.iter().map(|r| xval(r)).collect(),
                        g.iter()
                            .map(|r| f(r.metrics.as_ref().expect("ok run")))
                            .collect(),
                    ));
                }
            }
            LineChart {
                title: format!(
                    "{} vs {} — {} ({} runs, {} s after {} s settle)",
                    suffix.replace('_', " "),
                    axis.path,
                    summary.study.name,
                    ok.len(),
                    st.duration_s,
                    st.settle_s
                ),
                x_label: x_label.clone(),
                y_label: y_label.to_string(),
                series: data
                    .iter()
                    .map(|(l, x, y)| Series {
                        label: l.clone(),
                        x,
                        y,
                    })
                    .collect(),
                log_y: *log_y,
            }
            .write_png(&dir.join(format!("{stem}__{suffix}.png")))?;
        }
    }
    Ok(())
}

/// Options of `gearbox_twin spectrum` over a `gearbox_twin run` time series.
#[derive(Debug, Clone)]
pub struct SpectrumOptions {
    /// `timeseries.csv` of `gearbox_twin run`, or its directory.
    pub input: PathBuf,
    /// Column (channel) name, e.g. `sun_planet1_left_force_n` or `ring_acc_x_m_s2`.
    pub column: String,
    /// Output directory (created): `peaks.csv`, `peaks.json`, `spectrum.png`,
    /// `spectrum_mesh.png`.
    pub out: PathBuf,
    /// Leading time excluded [s].
    pub settle_s: f64,
    /// Welch segment length [s] (50 % overlap, Hann); the resolution is its inverse.
    pub segment_s: f64,
    /// Config for the characteristic frequencies when the input directory has no
    /// `summary.json` (`None` = embedded default).
    pub config: Option<PathBuf>,
    /// Peak detection and labelling.
    pub peaks: PeakOptions,
}

/// Result of [`spectrum_command`].
#[derive(Debug, Clone, serde::Serialize)]
pub struct SpectrumReport {
    /// Channel.
    pub column: String,
    /// Sample rate [Hz].
    pub sample_rate_hz: f64,
    /// Frequency resolution [Hz].
    pub resolution_hz: f64,
    /// Segments averaged.
    pub segments: usize,
    /// Base frequencies used for the labels [Hz].
    pub basis: Basis,
    /// Label tolerance [Hz].
    pub tolerance_hz: f64,
    /// Significant peaks, by frequency.
    pub peaks: Vec<Peak>,
}

/// `gearbox_twin spectrum`: averaged Hann spectrum of one channel of a run's time series,
/// its significant peaks labelled with the nearest combination tone (Eqs. 23-25), written as
/// `peaks.csv`/`peaks.json` and two PNGs (full band; ± 8 f_s around f_m) with the labels.
/// The sample rate comes from the time column; f_m, f_s, f_p, f_r from `summary.json` next
/// to the CSV (`characteristic_frequencies_hz`), else from the config at its input speed.
/// A missing file or column, or too few samples → `StudyError::Input` (exit 2).
pub fn spectrum_command(opts: &SpectrumOptions) -> Result<SpectrumReport> {
    let csv_path = if opts.input.is_dir() {
        opts.input.join("timeseries.csv")
    } else {
        opts.input.clone()
    };
    let input_err = |m: String| anyhow::Error::from(StudyError::Input(m));
    let mut rd = csv::Reader::from_path(&csv_path)
        .map_err(|e| input_err(format!("cannot read {}: {e}", csv_path.display())))?;
    let header = rd.headers()?.clone();
    let col = header
        .iter()
        .position(|h| h == opts.column)
        .ok_or_else(|| {
            input_err(format!(
                "{} has no column `{}` (columns: {})",
                csv_path.display(),
                opts.column,
                header.iter().collect::<Vec<_>>().join(", ")
            ))
        })?;
    let tcol = header
        .iter()
        .position(|h| h == "time_s")
        .ok_or_else(|| input_err(format!("{} has no `time_s` column", csv_path.display())))?;
    let (mut t, mut x) = (Vec::new(), Vec::new());
    for rec in rd.records() {
        let rec = rec?;
        let tv: f64 = rec[tcol].parse().unwrap_or(f64::NAN);
        let xv: f64 = rec[col].parse().unwrap_or(f64::NAN);
        if tv >= opts.settle_s {
            t.push(tv);
            x.push(xv);
        }
    }
    if x.len() < 64 || x.iter().any(|v| !v.is_finite()) {
        return Err(input_err(format!(
            "`{}`: need at least 64 finite samples after {} s, got {}",
            opts.column,
            opts.settle_s,
            x.len()
        )));
    }
    let fs_hz = (t.len() - 1) as f64 / (t[t.len() - 1] - t[0]);
    let summary_path = csv_path.with_file_name("summary.json");
    let basis = match fs::read_to_string(&summary_path)
        .ok()
        .and_then(|s| serde_json::from_str::<serde_json::Value>(&s).ok())
        .and_then(|v| {
            let f = v.get("characteristic_frequencies_hz")?;
            Some(Basis {
                mesh_hz: f.get("mesh_hz")?.as_f64()?,
                sun_hz: f.get("sun_hz")?.as_f64()?,
                planet_hz: f.get("planet_hz")?.as_f64()?,
                ring_hz: f.get("ring_hz")?.as_f64()?,
            })
        }) {
        Some(b) => b,
        None => basis_from_config(opts.config.as_deref(), None)?,
    };
    let source = csv_path
        .parent()
        .and_then(|p| p.file_name())
        .map_or(String::new(), |s| s.to_string_lossy().into_owned());
    spectrum_report(
        &x,
        fs_hz,
        &basis,
        &opts.column,
        &source,
        opts.segment_s,
        &opts.peaks,
        &opts.out,
    )
}

/// f_m, f_s, f_p, f_r of the config at `path` (embedded default when `None`), at
/// `sun_speed_rad_s` when given, else at the config's input speed.
fn basis_from_config(path: Option<&Path>, sun_speed_rad_s: Option<f64>) -> Result<Basis> {
    let c = read_config(path)?;
    let g = &c.gears;
    let r = SpeedRatios::new(g.arrangement, g.sun_teeth, g.planet_teeth, g.ring_teeth);
    let w = sun_speed_rad_s.unwrap_or(c.operating.input_speed_rpm * std::f64::consts::PI / 30.0);
    Ok(Basis::from(&CharacteristicFrequencies::new(
        &r,
        g.sun_teeth,
        g.planet_angles_deg.len(),
        w,
    )))
}

/// Options of `gearbox_twin spectrum --bag DIR --topic NAME [--channel C]`.
#[derive(Debug, Clone)]
pub struct BagSpectrumOptions {
    /// rosbag2 bag directory (MCAP storage): `gearbox_twin run`'s `DIR/bag`, or a recording of
    /// the live node.
    pub bag: PathBuf,
    /// Topic: its full name (`/ns/vibration`) or a name that ends exactly one topic of the bag
    /// (`vibration`). Type `gearbox_twin_msgs/msg/VibrationBatch` or `MeshForceBatch`.
    pub topic: String,
    /// Channel (vibration) or mesh (mesh forces) name; `None` = the first.
    pub channel: Option<String>,
    /// Output directory (as [`SpectrumOptions::out`]).
    pub out: PathBuf,
    /// Leading time excluded, from the first sample [s].
    pub settle_s: f64,
    /// Welch segment length [s].
    pub segment_s: f64,
    /// Config for the gear geometry (embedded default when `None`). The speed is the bag's
    /// mean sun speed from `joint_states` (same namespace) when the bag has it, else the
    /// config's input speed.
    pub config: Option<PathBuf>,
    /// Peak detection and labelling.
    pub peaks: PeakOptions,
}

/// Result of [`bag_spectrum_command`].
#[derive(Debug, Clone, serde::Serialize)]
pub struct BagSpectrum {
    /// The spectrum and its peaks.
    pub report: SpectrumReport,
    /// The topic used.
    pub topic: String,
    /// The channel used.
    pub channel: String,
    /// Sample-index gaps found (the longest gap-free stretch is analysed).
    pub gaps: usize,
    /// Samples analysed.
    pub samples: usize,
    /// Where the sun speed of the labels came from: `joint_states` or `config`.
    pub speed_source: String,
}

/// One sampled batch of a bag: first index, rate, samples of the chosen channel.
struct Stretch {
    first: u64,
    rate: f64,
    x: Vec<f64>,
}

/// `gearbox_twin spectrum --bag`: the spectrum of one channel of a `VibrationBatch` or
/// `MeshForceBatch` topic of a rosbag2 MCAP bag, with the outputs of [`spectrum_report`].
/// Batches are ordered by their running sample index; at a gap (a lost message) the longest
/// contiguous stretch is used. Missing bag, topic not in the bag, a topic of another type,
/// unknown channel, too few samples → `StudyError::Input` (exit 2).
pub fn bag_spectrum_command(opts: &BagSpectrumOptions) -> Result<BagSpectrum> {
    use crate::messages::from_cdr_le;
    use crate::messages::gearbox_twin_msgs::{MeshForceBatch, VibrationBatch};
    use crate::messages::sensor_msgs::JointState;
    use crate::recording::bag::BagReader;

    let input_err = |m: String| anyhow::Error::from(StudyError::Input(m));
    let bag = BagReader::open(&opts.bag)
        .map_err(|e| input_err(format!("cannot read bag {}: {e}", opts.bag.display())))?;
    let topics = bag.topics();
    let listing = || {
        topics
            .iter()
            .map(|(n, t)| format!("{n} [{t}]"))
            .collect::<Vec<_>>()
            .join(", ")
    };
    let suffix = format!("/{}", opts.topic.trim_start_matches('/'));
    let exact: Vec<_> = topics.iter().filter(|(n, _)| *n == opts.topic).collect();
    let matching: Vec<_> = if exact.is_empty() {
        topics
            .iter()
            .filter(|(n, _)| n.ends_with(&suffix))
            .collect()
    } else {
        exact
    };
    let (topic, type_name) = match matching.as_slice() {
        [one] => (*one).clone(),
        [] => {
            return Err(input_err(format!(
                "bag {} has no topic `{}` (topics: {})",
                opts.bag.display(),
                opts.topic,
                listing()
            )));
        }
        _ => {
            return Err(input_err(format!(
                "topic `{}` is ambiguous in bag {} (topics: {}); give the full name",
                opts.topic,
                opts.bag.display(),
                listing()
            )));
        }
    };
    let is_vibration = match type_name.as_str() {
        "gearbox_twin_msgs/msg/VibrationBatch" => true,
        "gearbox_twin_msgs/msg/MeshForceBatch" => false,
        other => {
            return Err(input_err(format!(
                "topic {topic} is of type {other}; a spectrum needs a VibrationBatch or MeshForceBatch topic"
            )));
        }
    };
    let mut names: Option<Vec<String>> = None;
    let mut col = 0;
    let mut stretches: Vec<Stretch> = Vec::new();
    let decode_err = |e: cdr_encoding::Error| {
        crate::recording::bag::BagError::Metadata(format!("{topic}: undecodable message: {e}"))
    };
    let choose = |list: &[String]| -> Result<usize, crate::recording::bag::BagError> {
        match &opts.channel {
            None => Ok(0),
            Some(c) => list.iter().position(|n| n == c).ok_or_else(|| {
                crate::recording::bag::BagError::Usage(format!(
                    "topic {topic} has no channel `{c}` (channels: {})",
                    list.join(", ")
                ))
            }),
        }
    };
    bag.for_each(Some(&topic), |m| {
        let (first, rate, n, list, data): (u64, f64, usize, Vec<String>, Vec<f64>) = if is_vibration
        {
            let v: VibrationBatch = from_cdr_le(m.data).map_err(decode_err)?;
            (
                v.first_sample_index,
                v.sample_rate_hz,
                v.samples_per_channel as usize,
                v.channel_names,
                v.data,
            )
        } else {
            let f: MeshForceBatch = from_cdr_le(m.data).map_err(decode_err)?;
            (
                f.first_sample_index,
                f.sample_rate_hz,
                f.samples_per_mesh as usize,
                f.mesh_names,
                f.force_n,
            )
        };
        if names.as_ref() != Some(&list) {
            col = choose(&list)?;
            names = Some(list);
        }
        let width = names.as_ref().map_or(1, |l| l.len()).max(1);
        if data.len() != n * width {
            return Err(crate::recording::bag::BagError::Metadata(format!(
                "{topic}: batch at index {first} holds {} values, expected {n} x {width}",
                data.len()
            )));
        }
        stretches.push(Stretch {
            first,
            rate,
            x: data.iter().skip(col).step_by(width).copied().collect(),
        });
        Ok(())
    })
    .map_err(|e| input_err(format!("bag {}: {e}", opts.bag.display())))?;
    let channel = names
        .as_ref()
        .and_then(|l| l.get(col).cloned())
        .ok_or_else(|| input_err(format!("topic {topic} holds no messages")))?;
    stretches.sort_by_key(|s| s.first);
    // contiguous runs (same rate, next index = previous end)
    let mut runs: Vec<(f64, u64, Vec<f64>)> = Vec::new();
    let mut gaps = 0;
    for s in stretches {
        match runs.last_mut() {
            Some((rate, end, x)) if *rate == s.rate && *end == s.first => {
                x.extend_from_slice(&s.x);
                *end += s.x.len() as u64;
            }
            last => {
                if last.is_some() {
                    gaps += 1;
                }
                runs.push((s.rate, s.first + s.x.len() as u64, s.x));
            }
        }
    }
    let (fs_hz, _, x) = runs
        .into_iter()
        .max_by_key(|r| r.2.len())
        .expect("at least one batch");
    let skip = ((opts.settle_s.max(0.0) * fs_hz).round() as usize).min(x.len());
    let x = &x[skip..];
    // sun speed from joint_states in the topic's namespace
    let ns = &topic[..topic.len() - topic.rsplit('/').next().map_or(0, str::len)];
    let js_topic = format!("{ns}joint_states");
    let mut speeds = Vec::new();
    if topics.iter().any(|(n, _)| *n == js_topic) {
        bag.for_each(Some(&js_topic), |m| {
            if let Ok(j) = from_cdr_le::<JointState>(m.data)
                && let Some(k) = j.name.iter().position(|n| n == "sun")
                && let Some(w) = j.velocity.get(k)
                && w.is_finite()
            {
                speeds.push(*w);
            }
            Ok(())
        })
        .map_err(|e| input_err(format!("bag {}: {e}", opts.bag.display())))?;
    }
    let (speed, speed_source) = if speeds.is_empty() {
        (None, "config")
    } else {
        (
            Some(speeds.iter().sum::<f64>() / speeds.len() as f64),
            "joint_states",
        )
    };
    let basis = basis_from_config(opts.config.as_deref(), speed)?;
    let source = format!(
        "bag {}",
        opts.bag
            .file_name()
            .map_or(String::new(), |s| s.to_string_lossy().into_owned())
    );
    let report = spectrum_report(
        x,
        fs_hz,
        &basis,
        &format!("{topic} {channel}"),
        &source,
        opts.segment_s,
        &opts.peaks,
        &opts.out,
    )?;
    let out = BagSpectrum {
        report,
        topic,
        channel,
        gaps,
        samples: x.len(),
        speed_source: speed_source.into(),
    };
    fs::write(
        opts.out.join("bag_spectrum.json"),
        serde_json::to_string_pretty(&out)? + "\n",
    )?;
    Ok(out)
}

/// The analysis and outputs of `spectrum` for samples from any source (a `run` CSV, a
/// recorded bag): averaged Hann spectrum of `x` sampled at `fs_hz` with segments of
/// `segment_s`, peaks labelled against `basis` (aliases at `fs_hz` considered unless
/// `peaks.label.sample_rate_hz` is set), and `peaks.csv`, `peaks.json`, `spectrum.png`,
/// `spectrum_mesh.png` in `out` (created). `channel` and `source` go into the titles.
#[allow(clippy::too_many_arguments)]
pub fn spectrum_report(
    x: &[f64],
    fs_hz: f64,
    basis: &Basis,
    channel: &str,
    source: &str,
    segment_s: f64,
    peaks: &PeakOptions,
    out: &Path,
) -> Result<SpectrumReport> {
    spectrum_report_sized(
        x,
        fs_hz,
        basis,
        channel,
        source,
        segment_s,
        peaks,
        out,
        (1400, 800),
    )
}

/// [`spectrum_report`] with PNGs of `size` pixels (width, height).
#[allow(clippy::too_many_arguments)]
pub fn spectrum_report_sized(
    x: &[f64],
    fs_hz: f64,
    basis: &Basis,
    channel: &str,
    source: &str,
    segment_s: f64,
    peaks: &PeakOptions,
    out: &Path,
    size: (u32, u32),
) -> Result<SpectrumReport> {
    let basis = *basis;
    if x.len() < 64 || x.iter().any(|v| !v.is_finite()) || !(fs_hz.is_finite() && fs_hz > 0.0) {
        return Err(StudyError::Input(format!(
            "`{channel}`: need at least 64 finite samples and a positive sample rate, got {} samples at {fs_hz} Hz",
            x.len()
        ))
        .into());
    }
    if !(segment_s.is_finite() && segment_s > 0.0) {
        return Err(StudyError::BadSettings(format!("segment {} s must be > 0", segment_s)).into());
    }
    let seg = ((segment_s * fs_hz).round() as usize).clamp(64, x.len());
    let spec = averaged_spectrum(x, fs_hz, seg);
    let segments = if x.len() >= seg {
        (x.len() - seg) / (seg / 2) + 1
    } else {
        1
    };
    let tol = peaks
        .label
        .tolerance_hz
        .unwrap_or(0.75 * spec.resolution_hz);
    let mut popts = *peaks;
    popts.label.sample_rate_hz.get_or_insert(fs_hz);
    let found = find_peaks(&spec, &basis, &popts);
    fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    let mut w = csv::Writer::from_path(out.join("peaks.csv"))?;
    w.write_record([
        "frequency_hz",
        "amplitude",
        "label",
        "label_frequency_hz",
        "error_hz",
        "order",
        "explained",
        "aliased",
    ])?;
    for p in &found {
        w.write_record([
            format!("{:.3}", p.frequency_hz),
            format!("{:.6e}", p.amplitude),
            p.label.text(),
            format!("{:.3}", p.label.frequency_hz),
            format!("{:.3}", p.label.error_hz),
            p.label.combination.order().to_string(),
            p.label.within_tolerance.to_string(),
            p.label.aliased.to_string(),
        ])?;
    }
    w.flush()?;
    let report = SpectrumReport {
        column: channel.to_string(),
        sample_rate_hz: fs_hz,
        resolution_hz: spec.resolution_hz,
        segments,
        basis,
        tolerance_hz: tol,
        peaks: found,
    };
    fs::write(
        out.join("peaks.json"),
        serde_json::to_string_pretty(&report)? + "\n",
    )?;
    let title = format!(
        "{} — {} ({:.2} Hz resolution)",
        channel, source, spec.resolution_hz
    );
    draw_labelled_spectrum(
        &out.join("spectrum.png"),
        &title,
        &spec.frequency_hz,
        &spec.amplitude,
        &report.peaks,
        (0.0, fs_hz / 2.0),
        14,
        size,
    )?;
    let span = 8.0 * basis.sun_hz.max(basis.planet_hz);
    draw_labelled_spectrum(
        &out.join("spectrum_mesh.png"),
        &format!("{title}, around f_m = {:.1} Hz", basis.mesh_hz),
        &spec.frequency_hz,
        &spec.amplitude,
        &report.peaks,
        ((basis.mesh_hz - span).max(0.0), basis.mesh_hz + span),
        24,
        size,
    )?;
    Ok(report)
}

/// A log-amplitude spectrum in `[f0, f1]` with markers on every peak and labels on the
/// largest `max_labels` that do not overlap an already placed label.
#[allow(clippy::too_many_arguments)]
fn draw_labelled_spectrum(
    path: &Path,
    title: &str,
    f: &[f64],
    a: &[f64],
    peaks: &[Peak],
    (f0, f1): (f64, f64),
    max_labels: usize,
    size: (u32, u32),
) -> Result<()> {
    crate::report::plot::register_font();
    let err = |e: &dyn std::fmt::Display| anyhow::anyhow!("drawing {}: {e}", path.display());
    let pts: Vec<(f64, f64)> = f
        .iter()
        .zip(a)
        .filter(|(x, y)| **x >= f0 && **x <= f1 && **y > 0.0 && y.is_finite())
        .map(|(x, y)| (*x, *y))
        .collect();
    let ymax = pts.iter().map(|p| p.1).fold(1e-300, f64::max);
    let (y0, y1) = (ymax * 1e-6, ymax * 8.0);
    let root = BitMapBackend::new(path, size).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(&e))?;
    let mut chart = ChartBuilder::on(&root)
        .caption(
            title,
            ("sans-serif", (f64::from(size.0) / 56.0).clamp(14.0, 24.0)),
        )
        .margin(15)
        .x_label_area_size(50)
        .y_label_area_size(90)
        .build_cartesian_2d(f0..f1.max(f0 + 1.0), (y0..y1).log_scale())
        .map_err(|e| err(&e))?;
    chart
        .configure_mesh()
        .x_desc("frequency [Hz]")
        .y_desc("amplitude [channel unit]")
        .label_style(("sans-serif", 16))
        .axis_desc_style(("sans-serif", 18))
        .draw()
        .map_err(|e| err(&e))?;
    chart
        .draw_series(LineSeries::new(
            pts.iter().map(|p| (p.0, p.1.max(y0))),
            BLUE.stroke_width(1),
        ))
        .map_err(|e| err(&e))?;
    let inside: Vec<&Peak> = peaks
        .iter()
        .filter(|p| p.frequency_hz >= f0 && p.frequency_hz <= f1)
        .collect();
    chart
        .draw_series(
            inside
                .iter()
                .map(|p| Circle::new((p.frequency_hz, p.amplitude), 4, RED.filled())),
        )
        .map_err(|e| err(&e))?;
    let mut by_amp = inside.clone();
    by_amp.sort_by(|x, y| y.amplitude.total_cmp(&x.amplitude));
    let mut placed: Vec<(f64, f64)> = Vec::new();
    let dx = 0.06 * (f1 - f0);
    for p in by_amp {
        if placed.len() >= max_labels {
            break;
        }
        let (x, y) = (p.frequency_hz, p.amplitude * 1.6);
        if placed
            .iter()
            .any(|(px, py)| (px - x).abs() < dx && (py / y).ln().abs() < 1.2)
        {
            continue;
        }
        placed.push((x, y));
        let txt = if p.label.within_tolerance {
            p.label.text()
        } else {
            format!("? {:.0} Hz", p.frequency_hz)
        };
        chart
            .draw_series(std::iter::once(Text::new(
                txt,
                (x, y),
                ("sans-serif", 15).into_font().color(&BLACK),
            )))
            .map_err(|e| err(&e))?;
    }
    root.present().map_err(|e| err(&e))?;
    Ok(())
}
