//! One function per subcommand except `run` (in `scenario`): each turns its arguments into
//! the library's options, calls it, and prints the result.

use std::fs;
use std::io::IsTerminal;
use std::time::Instant;

use anyhow::Result;
use serde_json::json;

use gearbox_twin::analysis::modal;
use gearbox_twin::simulation::NullSink;
use gearbox_twin::studies;
use gearbox_twin::studies::cli::SpectrumReport;
use gearbox_twin::{Simulation, ValidConfig};

use super::args::{
    BenchArgs, ConfigArgs, ConvergenceArgs, DatasetArgs, MergeArgs, PaperReportArgs,
    ShaftModesArgs, SpectrumArgs, SweepArgs,
};
use super::{UsageError, build_model, check_duration, load_config, study_error};

/// `config`: the effective configuration as YAML.
pub(crate) fn config(cfg: &ConfigArgs) -> Result<()> {
    let c = load_config(cfg)?;
    outln!("{}", c.to_yaml_string().trim_end());
    Ok(())
}

/// `modes`: the linearized modes, as a table or JSON.
pub(crate) fn modes(cfg: &ConfigArgs, json: bool) -> Result<()> {
    let model = build_model(&load_config(cfg)?)?;
    let modes = modal::modes(&model);
    if json {
        let v = json!({ "dof": model.dof_count(), "modes": modes });
        outln!("{}", serde_json::to_string_pretty(&v)?);
    } else {
        outln!(
            "{:>4} {:>10} {:>14} {:>5} {:>8}",
            "#",
            "f [Hz]",
            "class",
            "mult",
            "dominant"
        );
        for (i, m) in modes.iter().enumerate() {
            outln!(
                "{:>4} {:>10.2} {:>14} {:>5} {:>8}",
                i + 1,
                m.frequency_hz,
                format!("{:?}", m.class).to_lowercase(),
                m.multiplicity,
                m.dominant_dof
            );
        }
    }
    Ok(())
}

/// `sweep`: the grid in parallel; exit 1 when a run failed.
pub(crate) fn sweep(a: SweepArgs) -> Result<()> {
    let opts = studies::cli::SweepOptions {
        config: a.config,
        sets: a.set,
        out: a.out,
        shard: a.shard,
        settings: studies::RunSettings {
            duration_s: a.duration,
            settle_s: a.settle,
            ..Default::default()
        },
        jobs: a.jobs,
        progress: std::io::stderr().is_terminal(),
        plots: !a.no_plots,
    };
    let o = studies::cli::sweep_command(&opts).map_err(study_error)?;
    eprintln!(
        "{} runs ({} failed) in {:.1} s on {} threads; wrote {}",
        o.summary.runs.len(),
        o.failed,
        o.wall_s,
        o.threads,
        opts.out.display()
    );
    if o.failed > 0 {
        anyhow::bail!("{} runs failed", o.failed);
    }
    Ok(())
}

/// `dataset`: the labelled data set; exit 1 when a run failed.
pub(crate) fn dataset(a: DatasetArgs) -> Result<()> {
    let opts = studies::dataset::DatasetOptions {
        config: a.config,
        out: a.out,
        jobs: a.jobs,
        progress: std::io::stderr().is_terminal(),
    };
    let o = studies::dataset::dataset_command(&opts).map_err(study_error)?;
    eprintln!(
        "{} runs ({} failed) on {} threads; wrote {}",
        o.runs.len(),
        o.failed,
        o.threads,
        opts.out.join("index.csv").display()
    );
    if o.failed > 0 {
        anyhow::bail!("{} runs failed", o.failed);
    }
    Ok(())
}

/// `merge`: shard summaries into one; warns about grid indices without a record.
pub(crate) fn merge(a: &MergeArgs) -> Result<()> {
    let s = studies::cli::merge_command(&a.inputs, &a.out, !a.no_plots).map_err(study_error)?;
    if !s.missing.is_empty() {
        eprintln!("warning: grid indices without a record: {:?}", s.missing);
    }
    eprintln!("merged {} runs into {}", s.runs.len(), a.out.display());
    Ok(())
}

/// `spectrum`: of a bag channel (`--bag`) or a `run` CSV column; the peaks as a table.
pub(crate) fn spectrum(a: SpectrumArgs) -> Result<()> {
    let r = match a.bag {
        Some(_) => bag_spectrum(a)?,
        None => csv_spectrum(a)?,
    };
    outln!("{:>12} {:>14}  label", "f [Hz]", "amplitude");
    for p in &r.peaks {
        outln!(
            "{:>12.2} {:>14.6e}  {}",
            p.frequency_hz,
            p.amplitude,
            p.label.text()
        );
    }
    Ok(())
}

/// `spectrum --bag`: the spectrum of a bag channel, with a line on what was read.
fn bag_spectrum(a: SpectrumArgs) -> Result<SpectrumReport> {
    let opts = studies::cli::BagSpectrumOptions {
        bag: a.bag.expect("called with --bag"),
        topic: a.topic.unwrap_or_default(),
        channel: a.channel,
        out: a.out,
        settle_s: a.settle,
        segment_s: a.segment,
        config: a.config,
        peaks: Default::default(),
    };
    let b = studies::cli::bag_spectrum_command(&opts).map_err(study_error)?;
    eprintln!(
        "{} {}: {} samples at {} Hz, {} gaps, speed from {}",
        b.topic, b.channel, b.samples, b.report.sample_rate_hz, b.gaps, b.speed_source
    );
    Ok(b.report)
}

/// `spectrum --input --column`: the spectrum of a column of a `run` time series.
fn csv_spectrum(a: SpectrumArgs) -> Result<SpectrumReport> {
    let column = a
        .column
        .ok_or_else(|| UsageError("spectrum --input needs --column NAME".to_string()))?;
    let opts = studies::cli::SpectrumOptions {
        input: a.input.expect("clap: --input or --bag"),
        column,
        out: a.out,
        settle_s: a.settle,
        segment_s: a.segment,
        config: a.config,
        peaks: Default::default(),
    };
    studies::cli::spectrum_command(&opts).map_err(study_error)
}

/// `paper-report`: the generated report.
pub(crate) fn paper_report(a: &PaperReportArgs) -> Result<()> {
    let wall = gearbox_twin::report::paper::paper_report_command(
        &gearbox_twin::report::paper::PaperReportOptions {
            out: a.out.clone(),
            jobs: a.jobs,
        },
    )?;
    eprintln!("paper report in {:.1} s; wrote {}", wall, a.out.display());
    Ok(())
}

/// `convergence`: the production solver against the reference, as JSON.
pub(crate) fn convergence(a: &ConvergenceArgs) -> Result<()> {
    use gearbox_twin::convergence as cv;
    check_duration(a.duration)?;
    if !(a.settle.is_finite() && a.settle >= 0.0) {
        return Err(UsageError(format!(
            "--settle {}: must be a finite time ≥ 0 s",
            a.settle
        ))
        .into());
    }
    let base = load_config(&a.cfg)?;
    let sub = a.substeps.unwrap_or(base.solver.substeps);
    let with_sub = || {
        base.with_path("solver.substeps", &sub.to_string())
            .map_err(|e| UsageError(format!("--substeps {sub}: {e}")))
    };
    if a.statistics {
        let base = with_sub()?;
        let r = cv::compare_statistics(&base, a.tolerance, a.settle, a.duration)?;
        outln!("{}", serde_json::to_string_pretty(&r)?);
        return Ok(());
    }
    if let Some(window) = a.regimes {
        if !(window > 0.0 && window <= a.duration) {
            return Err(UsageError(format!(
                "--regimes {window}: the window must be positive and at most --duration"
            ))
            .into());
        }
        let base = with_sub()?;
        let r = cv::compare_by_regime(
            &base,
            a.tolerance,
            a.settle,
            a.duration,
            window,
            a.regime_threshold,
        )?;
        outln!("{}", serde_json::to_string_pretty(&r)?);
        return Ok(());
    }
    if a.attractor {
        let base = with_sub()?;
        let r = cv::compare_on_attractor(&base, a.tolerance, a.settle, a.duration)?;
        outln!("{}", serde_json::to_string_pretty(&r)?);
        return Ok(());
    }
    if a.as_impacting {
        let base = with_sub()?;
        let r = cv::compare_impacting(&base, a.tolerance, a.settle, a.duration)?;
        outln!("{}", serde_json::to_string_pretty(&r)?);
        return Ok(());
    }
    let imp = cv::impacting_scenario(&base).map_err(|e| UsageError(e.to_string()))?;
    let r = cv::compare(&base, &imp, sub, a.tolerance, a.settle, a.duration)?;
    outln!("{}", serde_json::to_string_pretty(&r)?);
    Ok(())
}

/// `bench`: the real-time factor on one thread, as a line or JSON.
pub(crate) fn bench(a: &BenchArgs) -> Result<()> {
    let cfg: &ValidConfig = &load_config(&a.cfg)?;
    let (duration, json) = (a.duration, a.json);
    check_duration(duration)?;
    let model = build_model(cfg)?;
    let dof = model.dof_count();
    let meshes = model.meshes().len();
    let mut sim = Simulation::new(model);
    let fs = sim.sample_rate_hz();
    // warm-up
    sim.advance((0.01 * fs) as usize, &mut NullSink)?;
    let n = (duration * fs).round() as usize;
    let t0 = Instant::now();
    sim.advance(n, &mut NullSink)?;
    let wall = t0.elapsed().as_secs_f64();
    // the steps actually taken per sample (solver.substeps raised for stability if needed)
    let substeps = sim.steps_per_sample();
    let per_step = sim.tableau().evaluations_per_step();
    let ev = sim.event_stats();
    let v = json!({
        "real_time_factor": duration / wall,
        "dof": dof,
        "meshes": meshes,
        "step_s": 1.0 / fs / substeps as f64,
        "sample_rate_hz": fs,
        "substeps": substeps,
        "method": cfg.solver.method,
        "integrator": sim.tableau().name,
        "simulated_s": duration,
        "wall_s": wall,
        "rhs_evaluations_per_sample": per_step * substeps,
        "wall_per_step_ns": wall / (n as f64 * substeps as f64) * 1e9,
        "locate_contact_events": cfg.solver.locate_contact_events,
        "contact_events": {
            "steps": ev.steps,
            "steps_with_events": ev.steps_with_events,
            "located_splits": ev.splits,
            "mesh_switches": ev.switches,
            "steps_at_split_limit": ev.exhausted,
            "extra_rhs_evaluations": ev.extra_rhs,
            "local_corrections": ev.local_corrections,
            "local_elements": ev.local_elements,
            "unseen_switches": ev.unseen_switches,
            "redone_samples": ev.redone_samples,
            "full_resteps": ev.full_resteps,
            // per output sample, over the whole run (warm-up included)
            "events_per_sample": ev.splits as f64 / sim.sample_index().max(1) as f64,
            "extra_rhs_per_sample": ev.extra_rhs as f64 / sim.sample_index().max(1) as f64,
        },
    });
    if json {
        outln!("{}", serde_json::to_string_pretty(&v)?);
    } else {
        outln!(
            "{dof} DOF, {meshes} meshes, step {:.3} µs: real-time factor {:.2}",
            1e6 / fs / substeps as f64,
            duration / wall
        );
    }
    Ok(())
}

/// `shaft-modes`: the rotor modes of a shaft line, as a table or JSON.
pub(crate) fn shaft_modes(a: &ShaftModesArgs) -> Result<()> {
    let (config, speeds, json) = (&a.config, &a.speeds, a.json);
    let yaml = fs::read_to_string(config)
        .map_err(|e| UsageError(format!("cannot read {}: {e}", config.display())))?;
    let report = gearbox_twin::shaft::shaft_modes_from_yaml(&yaml, speeds)
        .map_err(|e| UsageError(format!("{}: {e}", config.display())))?;
    if json {
        outln!("{}", serde_json::to_string_pretty(&report)?);
    } else {
        outln!(
            "{:>12} {:>12} {:>9} {:>10} {:>10}",
            "speed_rad_s",
            "freq_hz",
            "whirl",
            "kind",
            "zeta"
        );
        for m in &report.modes {
            outln!(
                "{:>12.3} {:>12.3} {:>9} {:>10} {:>10.5}",
                m.speed_rad_s,
                m.frequency_hz,
                format!("{:?}", m.whirl).to_lowercase(),
                format!("{:?}", m.kind).to_lowercase(),
                m.damping_ratio
            );
        }
    }
    Ok(())
}

/// `bag recover DIR`: rebuild a killed recording's bag; a JSON report on stdout.
pub(crate) fn bag_recover(dir: &std::path::Path) -> Result<()> {
    let (info, r) = gearbox_twin::recording::recover::recover(dir)?;
    let report = serde_json::json!({
        "dir": dir,
        "file": r.file,
        "damaged_copy": r.damaged_copy,
        "messages": r.messages,
        "topics": r.topics,
        "duration_s": r.duration_s,
        "stopped_at": r.stopped_at,
        "messages_per_topic": info
            .topics_with_message_count
            .iter()
            .map(|t| (t.topic_metadata.name.clone(), t.message_count))
            .collect::<std::collections::BTreeMap<_, _>>(),
    });
    outln!("{}", serde_json::to_string_pretty(&report)?);
    Ok(())
}
