//! Front-end functions of the `sweep`, `merge` and `spectrum` subcommands: parallel
//! execution, wall-clock timing, progress bar, CSV/JSON/PNG files. The binary only parses
//! arguments into the option structs below and calls these functions.
//!
//! This file holds the config reader, the parallel runner and `sweep`/`merge`; the
//! submodules (private, their items re-exported here) hold the comparison plots of a study
//! (`plots`), the spectrum of a `run` time series and the shared spectrum analysis
//! (`spectrum`), and the spectrum of a recorded bag (`bag_spectrum`).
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
use rayon::prelude::*;

use super::{
    Axis, Grid, RunRecord, RunSettings, RunStatus, SUMMARY_FORMAT, Shard, StudyDescription,
    StudyError, StudySummary, load_config_text, merge, run_point, table_header, table_rows,
};
use crate::ValidConfig;

mod bag_spectrum;
mod plots;
mod spectrum;

pub use bag_spectrum::{BagSpectrum, BagSpectrumOptions, bag_spectrum_command};
pub use plots::{unit_of, write_comparison_plots};
pub use spectrum::{
    SPECTRUM_PNG_SIZE, SpectrumOptions, SpectrumReport, SpectrumRequest, spectrum_command,
    spectrum_report,
};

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
