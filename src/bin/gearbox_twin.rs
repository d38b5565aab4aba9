//! `gearbox_twin`: the offline program over the physics core.
//!
//! Contract (keep names and JSON keys stable): `config`, `modes --json`, `run --duration
//! --out`, `bench --duration --json`. Bad config: a clear error naming field, value and rule,
//! exit code 2.

use std::fs;
use std::io::{IsTerminal, Write};
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::Arc;
use std::time::Instant;

use anyhow::{Context, Result};
use clap::{CommandFactory, FromArgMatches, Parser, Subcommand};
use serde_json::json;

use gearbox_twin::analysis::{modal, spectrum};
use gearbox_twin::geometry::CharacteristicFrequencies;
use gearbox_twin::model::{Half, MeshKind};
use gearbox_twin::outputs::SummarySink;
use gearbox_twin::recording::NodeRecorder;
use gearbox_twin::recording::bag::BagOptions;
use gearbox_twin::recording::batch::{BatchMessage, BatchSettings, Batcher};
use gearbox_twin::recording::ground_truth::FaultStateTracker;
use gearbox_twin::report::plot::{LineChart, Series};
use gearbox_twin::schedule::InputChange;
use gearbox_twin::sensors::VibrationChannels;
use gearbox_twin::simulation::{NullSink, OutputSink, SampleView};
use gearbox_twin::studies;
use gearbox_twin::{ConfigError, Model, Simulation, ValidConfig};

#[derive(Parser)]
#[command(
    name = "gearbox_twin",
    version,
    about = "Virtual herringbone star gearbox: offline runs, modes and benchmarks"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(clap::Args, Clone)]
struct ConfigArgs {
    /// Gearbox config YAML (default: the embedded paper gearbox).
    #[arg(long)]
    config: Option<PathBuf>,
    /// Override a config value: `--set meshes.sun_planet.backlash_m=5e-5` (repeatable).
    #[arg(long = "set", value_name = "PATH=VALUE")]
    set: Vec<String>,
}

#[derive(Subcommand)]
enum Command {
    /// Print the effective configuration (YAML).
    Config {
        #[command(flatten)]
        cfg: ConfigArgs,
    },
    /// Linearized modal analysis (mean stiffness, no backlash).
    Modes {
        #[command(flatten)]
        cfg: ConfigArgs,
        /// JSON on stdout.
        #[arg(long)]
        json: bool,
    },
    /// Run a scenario and write summary.json, timeseries.csv, PNG plots and a rosbag2 bag
    /// (MCAP, the node's topics: `DIR/bag/`) into DIR.
    Run {
        #[command(flatten)]
        cfg: ConfigArgs,
        /// Simulated duration [s].
        #[arg(long)]
        duration: f64,
        /// Output directory.
        #[arg(long)]
        out: PathBuf,
        /// Leading time [s] excluded from statistics (start transient).
        #[arg(long, default_value_t = 0.02)]
        settle: f64,
        /// Write only every k-th sample to timeseries.csv.
        #[arg(long, default_value_t = 1)]
        csv_every: usize,
        /// Do not write the rosbag2 (MCAP) bag `DIR/bag/` of the node's topics.
        #[arg(long)]
        no_bag: bool,
        /// Input schedule (CSV `after_sample,input_speed_rad_s,load_torque_n_m`): targets
        /// applied after the given samples, as the node applies what it receives; replays a
        /// node's input history.
        #[arg(long, value_name = "FILE")]
        inputs: Option<PathBuf>,
    },
    /// Compare the production solver (the config's fixed-step method) with the reference mode on a smooth (rated) and an
    /// impacting (1 % load, paper unbalance) scenario.
    Convergence {
        #[command(flatten)]
        cfg: ConfigArgs,
        /// Fixed steps per sample to test (default: the config's).
        #[arg(long)]
        substeps: Option<u32>,
        /// Compared duration [s] (after a 0.05 s settle).
        #[arg(long, default_value_t = 0.1)]
        duration: f64,
        /// Reference relative tolerance.
        #[arg(long, default_value_t = 1e-9)]
        tolerance: f64,
        /// Instead, the long-window statistics of the chaotic regime (force percentiles,
        /// contact-loss and back-flank fractions, RMS, spectral envelope, impact rate) of the
        /// config itself against the reference, with the reference's own spread (a tenth of
        /// the tolerance, a 1 nm initial perturbation) as the floor (docs/solver.md).
        #[arg(long)]
        statistics: bool,
        /// Instead, the impacting criteria (peak, p99, RMS, contact loss, harmonics) on the
        /// config itself (e.g. config/paper/te_50um.yaml), with the reference's spread.
        #[arg(long)]
        as_impacting: bool,
    },
    /// Rotor modes (frequency, damping, whirl) of a Timoshenko shaft line at given speeds.
    ShaftModes {
        /// ShaftLineConfig YAML file (e.g. config/shaft_planet.yaml).
        #[arg(long)]
        config: PathBuf,
        /// Comma-separated spin speeds [rad/s], e.g. `0,1222.7`.
        #[arg(
            long,
            value_delimiter = ',',
            required = true,
            allow_hyphen_values = true
        )]
        speeds: Vec<f64>,
        /// JSON on stdout (`{"modes": [...]}`) instead of a table.
        #[arg(long)]
        json: bool,
    },
    /// Run a parameter grid in parallel: `--set PATH=V1,V2,...` per axis (repeatable).
    Sweep {
        /// Base config (full or override file; default: the embedded gearbox).
        #[arg(long)]
        config: Option<PathBuf>,
        /// Grid axis `PATH=V1,V2,...` (also `lin(a,b,n)`, `log(a,b,n)`); repeatable.
        #[arg(long = "set", value_name = "PATH=VALUES", required = true)]
        set: Vec<String>,
        /// Output directory.
        #[arg(long)]
        out: PathBuf,
        /// Run only part I of N (0-based) of the grid, e.g. `--shard 3/16`.
        #[arg(long)]
        shard: Option<String>,
        /// Simulated duration per run, after the settle [s].
        #[arg(long, default_value_t = 0.2)]
        duration: f64,
        /// Leading simulated time excluded from statistics [s].
        #[arg(long, default_value_t = 0.05)]
        settle: f64,
        /// Worker threads (default: all cores).
        #[arg(long)]
        jobs: Option<usize>,
        /// Skip the comparison plots.
        #[arg(long)]
        no_plots: bool,
    },
    /// Write a labelled data set (vibration, tachometers, fault labels) over a scenario grid.
    Dataset {
        /// Data-set spec (a `dataset:` file, e.g. config/dataset_example.yaml).
        #[arg(long)]
        config: PathBuf,
        /// Output directory (must not hold a data set yet).
        #[arg(long)]
        out: PathBuf,
        /// Worker threads (default: all cores).
        #[arg(long)]
        jobs: Option<usize>,
    },
    /// Merge the summaries of sweep shards into one.
    Merge {
        /// Shard output directories (or their summary.json files).
        inputs: Vec<PathBuf>,
        /// Output directory.
        #[arg(long)]
        out: PathBuf,
        /// Skip the comparison plots.
        #[arg(long)]
        no_plots: bool,
    },
    /// Averaged spectrum of one channel of a `run` output (`--input`, `--column`) or of a
    /// rosbag2 MCAP bag (`--bag`, `--topic`, `--channel`), with labelled peaks
    /// (n f_m ± m1 f_s ± m2 f_p ± m3 f_r).
    Spectrum {
        /// `timeseries.csv` of `gearbox_twin run`, or its directory.
        #[arg(long, conflicts_with_all = ["bag", "topic", "channel"], required_unless_present = "bag")]
        input: Option<PathBuf>,
        /// Column name, e.g. `sun_planet1_left_force_n` or `acc_planet1_m_s2` (with `--input`).
        #[arg(long, requires = "input")]
        column: Option<String>,
        /// rosbag2 bag directory (MCAP), e.g. `run`'s `DIR/bag` or a live recording.
        #[arg(long, requires = "topic")]
        bag: Option<PathBuf>,
        /// Topic of the bag (VibrationBatch or MeshForceBatch), e.g. `vibration` or
        /// `/ns/mesh_forces`.
        #[arg(long, requires = "bag")]
        topic: Option<String>,
        /// Channel (vibration) or mesh name (mesh forces); default: the first.
        #[arg(long, requires = "bag")]
        channel: Option<String>,
        /// Output directory (peaks.csv, peaks.json, spectrum.png).
        #[arg(long)]
        out: PathBuf,
        /// Leading time excluded [s].
        #[arg(long, default_value_t = 0.0)]
        settle: f64,
        /// Welch segment length [s].
        #[arg(long, default_value_t = 0.1)]
        segment: f64,
        /// Config for the characteristic frequencies when the input has no summary.json
        /// (with `--bag`: the geometry; the speed comes from the bag's joint_states).
        #[arg(long)]
        config: Option<PathBuf>,
    },
    /// Run the paper's scenarios (config/paper/*.yaml) and the energy cases and write the
    /// report (README.md with our results beside the paper's claims, PNGs, results.json).
    PaperReport {
        /// Output directory.
        #[arg(long, default_value = "docs/paper")]
        out: PathBuf,
        /// Worker threads (default: all cores).
        #[arg(long)]
        jobs: Option<usize>,
    },
    /// Measure the real-time factor on one thread.
    Bench {
        #[command(flatten)]
        cfg: ConfigArgs,
        /// Simulated duration [s].
        #[arg(long, default_value_t = 1.0)]
        duration: f64,
        /// JSON on stdout.
        #[arg(long)]
        json: bool,
    },
}

/// `println!` that ends the program quietly when stdout is closed (e.g. piped into `head`).
macro_rules! outln {
    ($($arg:tt)*) => {{
        use std::io::Write as _;
        if let Err(e) = writeln!(std::io::stdout(), $($arg)*) {
            if e.kind() == std::io::ErrorKind::BrokenPipe {
                std::process::exit(0);
            }
            return Err(e.into());
        }
    }};
}

/// A config error: exit code 2.
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
struct UsageError(String);

fn load_config(a: &ConfigArgs) -> Result<ValidConfig> {
    // a full config or an override file of the embedded default (config/paper/*.yaml)
    let cfg =
        studies::cli::read_config(a.config.as_deref()).map_err(|e| UsageError(e.to_string()))?;
    if a.set.is_empty() {
        return Ok(cfg);
    }
    // the --set values apply together (so that e.g. sun_teeth and ring_teeth may change at
    // once), then the result is checked against every rule once
    let mut raw = cfg.into_inner();
    for s in &a.set {
        let (path, value) = s
            .split_once('=')
            .ok_or_else(|| UsageError(format!("--set {s}: expected PATH=VALUE")))?;
        raw.set_path(path.trim(), value.trim())
            .map_err(|e: ConfigError| UsageError(format!("--set {s}: {e}")))?;
    }
    raw.validated().map_err(|e| {
        let sets: Vec<String> = a.set.iter().map(|s| format!("--set {s}")).collect();
        UsageError(format!("{}: {e}", sets.join(" "))).into()
    })
}

fn build_model(cfg: &ValidConfig) -> Result<Model> {
    Model::new(cfg).map_err(|e| UsageError(e.to_string()).into())
}

/// The parsed command line. Negative numbers are values, not flags, in every subcommand, so
/// that `--duration -1` reaches the range check ("must be in (0, 3600] s") instead of clap's
/// "unexpected argument '-1'".
fn parse_cli() -> Cli {
    let cmd = Cli::command().mut_subcommands(|s| s.allow_negative_numbers(true));
    let matches = cmd.get_matches();
    Cli::from_arg_matches(&matches).unwrap_or_else(|e| e.exit())
}

fn main() -> ExitCode {
    let cli = parse_cli();
    match run(cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            if e.downcast_ref::<UsageError>().is_some() {
                ExitCode::from(2)
            } else {
                ExitCode::FAILURE
            }
        }
    }
}

fn run(cli: Cli) -> Result<()> {
    match cli.command {
        Command::Config { cfg } => {
            let c = load_config(&cfg)?;
            outln!("{}", c.to_yaml_string().trim_end());
            Ok(())
        }
        Command::Modes { cfg, json } => {
            let model = build_model(&load_config(&cfg)?)?;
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
        Command::ShaftModes {
            config,
            speeds,
            json,
        } => shaft_modes(&config, &speeds, json),
        Command::Sweep {
            config,
            set,
            out,
            shard,
            duration,
            settle,
            jobs,
            no_plots,
        } => {
            let opts = studies::cli::SweepOptions {
                config,
                sets: set,
                out,
                shard,
                settings: studies::RunSettings {
                    duration_s: duration,
                    settle_s: settle,
                    ..Default::default()
                },
                jobs,
                progress: std::io::stderr().is_terminal(),
                plots: !no_plots,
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
        Command::Dataset { config, out, jobs } => {
            let opts = studies::dataset::DatasetOptions {
                config,
                out,
                jobs,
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
        Command::Merge {
            inputs,
            out,
            no_plots,
        } => {
            let s = studies::cli::merge_command(&inputs, &out, !no_plots).map_err(study_error)?;
            if !s.missing.is_empty() {
                eprintln!("warning: grid indices without a record: {:?}", s.missing);
            }
            eprintln!("merged {} runs into {}", s.runs.len(), out.display());
            Ok(())
        }
        Command::Spectrum {
            input,
            column,
            bag,
            topic,
            channel,
            out,
            settle,
            segment,
            config,
        } => {
            let r = if let Some(bag) = bag {
                let opts = studies::cli::BagSpectrumOptions {
                    bag,
                    topic: topic.unwrap_or_default(),
                    channel,
                    out,
                    settle_s: settle,
                    segment_s: segment,
                    config,
                    peaks: Default::default(),
                };
                let b = studies::cli::bag_spectrum_command(&opts).map_err(study_error)?;
                eprintln!(
                    "{} {}: {} samples at {} Hz, {} gaps, speed from {}",
                    b.topic, b.channel, b.samples, b.report.sample_rate_hz, b.gaps, b.speed_source
                );
                b.report
            } else {
                let column = column.ok_or_else(|| {
                    UsageError("spectrum --input needs --column NAME".to_string())
                })?;
                let opts = studies::cli::SpectrumOptions {
                    input: input.expect("clap: --input or --bag"),
                    column,
                    out,
                    settle_s: settle,
                    segment_s: segment,
                    config,
                    peaks: Default::default(),
                };
                studies::cli::spectrum_command(&opts).map_err(study_error)?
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
        Command::PaperReport { out, jobs } => {
            let wall = gearbox_twin::report::paper::paper_report_command(
                &gearbox_twin::report::paper::PaperReportOptions {
                    out: out.clone(),
                    jobs,
                },
            )?;
            eprintln!("paper report in {:.1} s; wrote {}", wall, out.display());
            Ok(())
        }
        Command::Convergence {
            cfg,
            substeps,
            duration,
            tolerance,
            statistics,
            as_impacting,
        } => {
            check_duration(duration)?;
            let base = load_config(&cfg)?;
            let sub = substeps.unwrap_or(base.solver.substeps);
            let with_sub = || {
                base.with_path("solver.substeps", &sub.to_string())
                    .map_err(|e| UsageError(format!("--substeps {sub}: {e}")))
            };
            if statistics {
                let base = with_sub()?;
                let r = gearbox_twin::convergence::compare_statistics(
                    &base, tolerance, 0.05, duration,
                )?;
                outln!("{}", serde_json::to_string_pretty(&r)?);
                return Ok(());
            }
            if as_impacting {
                let base = with_sub()?;
                let r =
                    gearbox_twin::convergence::compare_impacting(&base, tolerance, 0.05, duration)?;
                outln!("{}", serde_json::to_string_pretty(&r)?);
                return Ok(());
            }
            let imp = gearbox_twin::convergence::impacting_scenario(&base)
                .map_err(|e| UsageError(e.to_string()))?;
            let r =
                gearbox_twin::convergence::compare(&base, &imp, sub, tolerance, 0.05, duration)?;
            outln!("{}", serde_json::to_string_pretty(&r)?);
            Ok(())
        }
        Command::Bench {
            cfg,
            duration,
            json,
        } => bench(&load_config(&cfg)?, duration, json),
        Command::Run {
            cfg,
            duration,
            out,
            settle,
            csv_every,
            no_bag,
            inputs,
        } => {
            let schedule = match inputs {
                None => Vec::new(),
                Some(p) => {
                    let text = fs::read_to_string(&p)
                        .with_context(|| format!("reading --inputs {}", p.display()))?;
                    gearbox_twin::schedule::parse_schedule(&text)
                        .map_err(|e| UsageError(format!("--inputs {}: {e}", p.display())))?
                }
            };
            run_scenario(
                &load_config(&cfg)?,
                duration,
                &out,
                settle,
                csv_every.max(1),
                !no_bag,
                &schedule,
            )
        }
    }
}

/// Study errors (bad grid, unknown path, bad shard, unreadable input) are usage errors.
fn study_error(e: anyhow::Error) -> anyhow::Error {
    if e.downcast_ref::<studies::StudyError>().is_some() {
        UsageError(format!("{e:#}")).into()
    } else {
        e
    }
}

fn check_duration(d: f64) -> Result<()> {
    if !(d.is_finite() && d > 0.0 && d <= 3600.0) {
        return Err(UsageError(format!("--duration {d}: must be in (0, 3600] s")).into());
    }
    Ok(())
}

fn bench(cfg: &ValidConfig, duration: f64, json: bool) -> Result<()> {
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

/// Collects the time series written to CSV and used for plots and spectra.
struct RunSink<W: Write> {
    summary: SummarySink,
    /// `timeseries.csv` after its header (plain numbers: written directly, one reused line
    /// buffer, no allocation per sample).
    csv: W,
    every: usize,
    skip: u64,
    line: String,
    sp1: Vec<f64>,
    rp1: Vec<f64>,
    t: Vec<f64>,
    err: Option<std::io::Error>,
    /// Mesh indices of planet 1's sun–planet and ring–planet (left or single) meshes.
    sp1_index: usize,
    rp1_index: usize,
    /// The node's messages, batched as the node does, for the bag.
    batcher: Option<Batcher<BatchMessage>>,
}

impl<W: Write> OutputSink for RunSink<W> {
    fn sample(&mut self, s: &SampleView<'_>) {
        if let Some(b) = &mut self.batcher {
            b.sample(s);
        }
        if s.index > self.skip {
            self.summary.sample(s);
            self.t.push(s.time_s);
            self.sp1.push(s.mesh_force_n[self.sp1_index]);
            self.rp1.push(s.mesh_force_n[self.rp1_index]);
        }
        if (s.index as usize).is_multiple_of(self.every) && self.err.is_none() {
            use std::fmt::Write as _;
            let l = &mut self.line;
            l.clear();
            // formatting into a String cannot fail
            let _ = write!(
                l,
                "{:.9},{:.6},{:.6}",
                s.time_s, s.inputs.input_speed_rad_s, s.inputs.load_torque_n_m
            );
            for f in s.mesh_force_n {
                let _ = write!(l, ",{f:.6}");
            }
            for c in s.contact {
                let _ = write!(l, ",{}", *c as u8);
            }
            for a in s.vibration {
                let _ = write!(l, ",{a:.6}");
            }
            l.push('\n');
            if let Err(e) = self.csv.write_all(self.line.as_bytes()) {
                self.err = Some(e);
            }
        }
    }
}

fn run_scenario(
    cfg: &ValidConfig,
    duration: f64,
    out: &Path,
    settle: f64,
    every: usize,
    bag: bool,
    schedule: &[InputChange],
) -> Result<()> {
    check_duration(duration)?;
    if !(settle.is_finite() && settle >= 0.0 && settle < duration) {
        return Err(UsageError(format!("--settle {settle}: must be >= 0 and < --duration")).into());
    }
    let model = build_model(cfg)?;
    fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    let fs_hz = cfg.solver.sample_rate_hz;
    let w = cfg.operating.input_speed_rpm * std::f64::consts::PI / 30.0;
    let freqs = CharacteristicFrequencies::new(
        model.ratios(),
        cfg.gears.sun_teeth,
        model.planet_count(),
        w,
    );
    let mut header = vec![
        "time_s".to_string(),
        "input_speed_rad_s".into(),
        "load_torque_n_m".into(),
    ];
    header.extend(model.mesh_names().iter().map(|m| format!("{m}_force_n")));
    header.extend(model.mesh_names().iter().map(|m| format!("{m}_contact")));
    let channels = VibrationChannels::of(&model);
    header.extend(
        channels
            .names
            .iter()
            .zip(&channels.units)
            .map(|(c, u)| match u.as_str() {
                "m/s^2" => format!("{c}_m_s2"),
                "1" => c.clone(),
                other => format!("{c}_{other}"),
            }),
    );
    let file = fs::File::create(out.join("timeseries.csv"))?;
    let mut csv = csv::Writer::from_writer(std::io::BufWriter::with_capacity(1 << 20, file));
    csv.write_record(&header)?;
    let csv = csv
        .into_inner()
        .map_err(|e| anyhow::anyhow!("timeseries.csv: {}", e.error()))?;
    let mesh_names = model.mesh_names().to_vec();
    let planet1_mesh = |kind| {
        model
            .mesh_index(kind, 0, Half::Left)
            .or_else(|| model.mesh_index(kind, 0, Half::Single))
            .expect("planet 1 has meshes")
    };
    let (sp1_index, rp1_index) = (
        planet1_mesh(MeshKind::SunPlanet),
        planet1_mesh(MeshKind::RingPlanet),
    );
    let bag_settings = BatchSettings::default();
    let mut recorder = if bag {
        let dir = out.join("bag");
        if dir.exists() {
            fs::remove_dir_all(&dir).with_context(|| format!("removing {}", dir.display()))?;
        }
        Some(NodeRecorder::create(&dir, BagOptions::default())?)
    } else {
        None
    };
    let batcher = recorder
        .as_ref()
        .map(|_| Batcher::new(&Arc::new(model.clone()), fs_hz, &bag_settings, 0));
    let mut sim = Simulation::new(model);
    let mut sink = RunSink {
        summary: SummarySink::new(sim.model()),
        csv,
        every,
        skip: (settle * fs_hz) as u64,
        line: String::with_capacity(1024),
        sp1: Vec::new(),
        rp1: Vec::new(),
        t: Vec::new(),
        err: None,
        sp1_index,
        rp1_index,
        batcher,
    };
    let total = (duration * fs_hz).round() as usize;
    let chunk = (0.01 * fs_hz).max(1.0) as usize;
    let bar = if std::io::stderr().is_terminal() {
        let b = indicatif::ProgressBar::new(total as u64);
        b.set_style(
            indicatif::ProgressStyle::with_template(
                "{bar:40} {percent:>3}% simulated {msg} eta {eta}",
            )
            .expect("valid template"),
        );
        Some(b)
    } else {
        None
    };
    let t0 = Instant::now();
    let mut done = 0;
    // energies at chunk boundaries, as the node publishes them
    let mut next_energy_t = 0.0;
    // fault ground truth at chunk boundaries, republished on change, as the node does
    let mut fault_tracker = FaultStateTracker::default();
    if let Some(late) = schedule
        .iter()
        .find(|c| c.after_sample >= total as u64 && c.after_sample > 0)
    {
        return Err(UsageError(format!(
            "--inputs: after_sample {} is beyond the run ({total} samples)",
            late.after_sample
        ))
        .into());
    }
    let mut next_change = 0;
    while done < total {
        if let (Some(rec), Some(b)) = (&mut recorder, &sink.batcher)
            && let Some(m) = fault_tracker.changed(&sim.fault_state(), |t| b.header(b.stamp_ns(t)))
        {
            rec.write_fault_state(&m)?;
        }
        // scheduled targets take effect after their sample, as the node applies its inputs
        // at the start of a chunk
        while let Some(c) = schedule.get(next_change)
            && c.after_sample == sim.sample_index()
        {
            sim.set_inputs(c.inputs).map_err(|e| {
                UsageError(format!("--inputs: after sample {}: {e}", c.after_sample))
            })?;
            next_change += 1;
        }
        let until_change = schedule.get(next_change).map_or(usize::MAX, |c| {
            (c.after_sample - sim.sample_index()) as usize
        });
        let n = chunk.min(total - done).min(until_change);
        sim.advance(n, &mut sink)?;
        done += n;
        if let (Some(rec), Some(b)) = (&mut recorder, &mut sink.batcher) {
            let t = sim.time_s();
            if t + 0.5 / fs_hz >= next_energy_t {
                b.push_energies(t, sim.energies());
                next_energy_t = t + 1.0 / bag_settings.energy_rate_hz;
            }
            if done == total {
                b.flush();
            }
            for m in b.out.drain(..) {
                rec.write(&m)?;
            }
        }
        if let Some(b) = &bar {
            b.set_position(done as u64);
            b.set_message(format!("{:.3} s", sim.time_s()));
        }
    }
    let bag_info = match recorder {
        Some(r) => Some(r.finish()?),
        None => None,
    };
    let wall = t0.elapsed().as_secs_f64();
    if let Some(b) = bar {
        b.finish_and_clear();
    }
    if let Some(e) = sink.err.take() {
        return Err(e.into());
    }
    sink.csv.flush()?;
    sink.summary.finish();
    // spectrum of sun–planet 1 mesh force
    let seg = (fs_hz * 0.1).min(sink.sp1.len() as f64) as usize;
    let spec = spectrum::averaged_spectrum(&sink.sp1, fs_hz, seg.max(64));
    let measured = spec
        .peak_in(0.5 * freqs.mesh_hz, 1.5 * freqs.mesh_hz)
        .map(|p| p.0)
        .unwrap_or(0.0);
    let ls = &sink.summary.windows;
    let mean_of = |f: &dyn Fn(&gearbox_twin::outputs::LoadSharingWindow) -> f64| {
        if ls.is_empty() {
            0.0
        } else {
            ls.iter().map(f).sum::<f64>() / ls.len() as f64
        }
    };
    let per_mesh = |f: &dyn Fn(&gearbox_twin::outputs::MeshStats) -> f64| {
        mesh_names
            .iter()
            .zip(&sink.summary.mesh)
            .map(|(n, m)| (n.clone(), json!(f(m))))
            .collect::<serde_json::Map<_, _>>()
    };
    let energies = sim.energies();
    let summary = json!({
        "duration_s": duration,
        "settle_s": settle,
        "sample_rate_hz": fs_hz,
        "dof": sim.model().dof_count(),
        "mesh_frequency_hz": freqs.mesh_hz,
        "measured_mesh_frequency_hz": measured,
        "characteristic_frequencies_hz": freqs,
        "ideal_mesh_force_n": sim.model().ideal_mesh_force_n(cfg.operating.load_torque_n_m),
        "load_sharing": {
            "sun_left": mean_of(&|w| w.b_s),
            "sun_right": mean_of(&|w| w.b_s_prime),
            "ring_left": mean_of(&|w| w.b_r),
            "ring_right": mean_of(&|w| w.b_r_prime),
            "windows": ls.len(),
            "window_s": cfg.outputs.load_sharing_window_s,
            "definition": "mean over windows of the window maximum over planets and time of N F_n / sum F (Eq. 28)",
        },
        "contact_loss_fraction": per_mesh(&|m| m.contact_loss_fraction),
        "backflank_contact_fraction": per_mesh(&|m| m.backflank_contact_fraction),
        "mesh_force_mean_n": per_mesh(&|m| m.mean_n),
        "mesh_force_rms_n": per_mesh(&|m| m.rms_n),
        "mesh_force_peak_n": per_mesh(&|m| m.peak_n),
        "final_energies": energies,
        "real_time_factor": duration / wall,
        "wall_s": wall,
        "bag": bag_info.as_ref().map(|i| json!({
            "path": "bag",
            "message_count": i.message_count,
            "topics": i.topics_with_message_count.iter()
                .map(|t| (t.topic_metadata.name.clone(), json!(t.message_count)))
                .collect::<serde_json::Map<_, _>>(),
        })),
    });
    fs::write(
        out.join("summary.json"),
        serde_json::to_string_pretty(&summary)? + "\n",
    )?;
    // plots
    let title = format!(
        "{} rpm, {:.0} N m, backlash {:.0} µm, TE {:.1} µm",
        cfg.operating.input_speed_rpm,
        cfg.operating.load_torque_n_m,
        cfg.meshes.sun_planet.backlash_m * 1e6,
        cfg.meshes
            .sun_planet
            .transmission_error
            .first()
            .map_or(0.0, |h| h.amplitude * 1e6)
    );
    let nshow = ((0.01 * fs_hz) as usize).min(sink.t.len());
    let tms: Vec<f64> = sink.t[..nshow].iter().map(|t| t * 1e3).collect();
    LineChart {
        title: format!("Mesh forces, planet 1 — {title}"),
        x_label: "time [ms]".into(),
        y_label: "normal mesh force [N]".into(),
        series: vec![
            Series {
                label: mesh_names[sp1_index].clone(),
                x: &tms,
                y: &sink.sp1[..nshow],
            },
            Series {
                label: mesh_names[rp1_index].clone(),
                x: &tms,
                y: &sink.rp1[..nshow],
            },
        ],
        log_y: false,
    }
    .write_png(&out.join("mesh_force_time.png"))?;
    let spec_r = spectrum::averaged_spectrum(&sink.rp1, fs_hz, seg.max(64));
    LineChart {
        title: format!("Mesh force spectra, planet 1 — {title}"),
        x_label: "frequency [Hz]".into(),
        y_label: "amplitude [N]".into(),
        series: vec![
            Series {
                label: mesh_names[sp1_index].clone(),
                x: &spec.frequency_hz,
                y: &spec.amplitude,
            },
            Series {
                label: mesh_names[rp1_index].clone(),
                x: &spec_r.frequency_hz,
                y: &spec_r.amplitude,
            },
        ],
        log_y: true,
    }
    .write_png(&out.join("mesh_force_spectrum.png"))?;
    eprintln!(
        "{:.3} s simulated in {:.2} s (real-time factor {:.2}); wrote {}",
        duration,
        wall,
        duration / wall,
        out.display()
    );
    Ok(())
}

fn shaft_modes(config: &Path, speeds: &[f64], json: bool) -> Result<()> {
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
