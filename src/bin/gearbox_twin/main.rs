//! `gearbox_twin`: the offline program over the physics core.
//!
//! Contract (keep names and JSON keys stable): `config`, `modes --json`, `run --duration
//! --out`, `bench --duration --json`. Bad config: a clear error naming field, value and rule,
//! exit code 2.
//!
//! This file holds `main`, the dispatch to the subcommands and the helpers they share (config
//! loading, exit codes); `args` the command line, `commands` one function per subcommand,
//! `scenario` the `run` subcommand.

use std::process::ExitCode;

use anyhow::Result;
use clap::{CommandFactory, FromArgMatches};

use gearbox_twin::studies;
use gearbox_twin::{ConfigError, Model, ValidConfig};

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

mod args;
mod commands;
mod scenario;

use args::{Cli, Command, ConfigArgs};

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
        Command::Config { cfg } => commands::config(&cfg),
        Command::Modes { cfg, json } => commands::modes(&cfg, json),
        Command::ShaftModes(a) => commands::shaft_modes(&a),
        Command::Sweep(a) => commands::sweep(a),
        Command::Dataset(a) => commands::dataset(a),
        Command::Merge(a) => commands::merge(&a),
        Command::Spectrum(a) => commands::spectrum(a),
        Command::PaperReport(a) => commands::paper_report(&a),
        Command::Convergence(a) => commands::convergence(&a),
        Command::Bench(a) => commands::bench(&a),
        Command::Run(a) => scenario::run_command(&a),
        Command::Bag {
            cmd: args::BagCommand::Recover { dir },
        } => commands::bag_recover(&dir),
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
