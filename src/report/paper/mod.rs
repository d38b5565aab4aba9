//! The generated paper report (`gearbox_twin paper-report --out docs/paper`): runs the
//! `config/paper/*.yaml` scenarios and the energy cases of Section 5, and writes
//! `README.md` with our result beside each claim of Zhang et al. (2025), point by point, with
//! PNG figures. Verdicts are computed from the numbers (a trend holds or not); the physics
//! explanations of the disagreements are fixed text that names the quantity it rests on.
//!
//! Stages, one submodule each: the runs (`runs`: the job list, one simulation per job), the
//! spectra of planet 1's sun–planet force with their peak table (`spectra`), the trend and
//! energy figures (`figures`), and `README.md`, one function per section of the paper
//! (`markdown`).
//!
//! Front-end code: files, threads (rayon), wall clock.

use std::fs;
use std::path::Path;
use std::time::Instant;

use anyhow::{Context, Result};
use rayon::prelude::*;

use crate::studies::RunMetrics;

mod figures;
mod markdown;
mod runs;
mod spectra;

use runs::{Outcome, report_jobs, run_job};

/// PNG size of the report's figures.
const SIZE: (u32, u32) = (900, 500);

/// Options of the report.
#[derive(Debug, Clone)]
pub struct PaperReportOptions {
    /// Output directory (created), e.g. `docs/paper`.
    pub out: std::path::PathBuf,
    /// Worker threads (`None`: all cores).
    pub jobs: Option<usize>,
}

/// The outcomes of all runs of the report, looked up by run name.
#[derive(Clone, Copy)]
struct Results<'a>(&'a [Outcome]);

impl<'a> Results<'a> {
    /// The run `n`; panics when `n` is not one of the report's runs (a bug in the report).
    fn get(&self, n: &str) -> &'a Outcome {
        self.0
            .iter()
            .find(|r| r.name == n)
            .unwrap_or_else(|| panic!("run {n} is in the job list"))
    }

    /// The metrics of run `n`.
    fn m(&self, n: &str) -> &'a RunMetrics {
        &self.get(n).metrics
    }
}

/// Runs everything and writes `README.md`, `results.json` and the PNGs into `opts.out`.
/// Returns the wall time [s].
pub fn paper_report_command(opts: &PaperReportOptions) -> Result<f64> {
    let t0 = Instant::now();
    let out = &opts.out;
    fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    let jobs = report_jobs()?;
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(opts.jobs.unwrap_or(0))
        .build()?;
    let results: Vec<Outcome> =
        pool.install(|| jobs.par_iter().map(run_job).collect::<Result<Vec<_>>>())?;
    let r = Results(&results);
    let peak_text = spectra::write_spectra(&jobs, r, out)?;
    figures::write_trend_figures(r, out)?;
    figures::write_energy_figures(r, out)?;
    let md = markdown::write_markdown(
        r,
        &peak_text,
        t0.elapsed().as_secs_f64(),
        pool.current_num_threads(),
    );
    fs::write(out.join("README.md"), md)?;
    write_results_json(&results, out)?;
    Ok(t0.elapsed().as_secs_f64())
}

/// `results.json`: name, metrics, separation travel and backlash of every run.
fn write_results_json(results: &[Outcome], out: &Path) -> Result<()> {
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
    Ok(())
}

/// The verdict of a claim: `**agrees**` or `**disagrees**`.
fn verdict(ok: bool) -> &'static str {
    if ok { "**agrees**" } else { "**disagrees**" }
}

#[cfg(test)]
mod tests;
