//! Offline command-line program over the gearbox_twin physics core.

use std::path::PathBuf;

use anyhow::Context;
use clap::{Parser, Subcommand};
use gearbox_twin::shaft::shaft_modes_from_yaml;

#[derive(Parser)]
#[command(
    name = "gearbox_twin",
    version,
    about = "Herringbone star gearbox digital twin"
)]
struct Cli {
    #[command(subcommand)]
    command: Option<Command>,
}

#[derive(Subcommand)]
enum Command {
    /// Rotor modes (frequency, damping, whirl) of a shaft line at the given spin speeds.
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
        /// Print the report as JSON (`{"modes": [...]}`) instead of a table.
        #[arg(long)]
        json: bool,
    },
}

fn main() -> anyhow::Result<()> {
    let cli = Cli::parse();
    match cli.command {
        None => println!("gearbox_twin {}", env!("CARGO_PKG_VERSION")),
        Some(Command::ShaftModes {
            config,
            speeds,
            json,
        }) => {
            let yaml = std::fs::read_to_string(&config)
                .with_context(|| format!("reading {}", config.display()))?;
            let report = shaft_modes_from_yaml(&yaml, &speeds)
                .with_context(|| format!("shaft modes of {}", config.display()))?;
            if json {
                println!("{}", serde_json::to_string_pretty(&report)?);
            } else {
                println!(
                    "{:>12} {:>12} {:>9} {:>10} {:>10}",
                    "speed_rad_s", "freq_hz", "whirl", "kind", "zeta"
                );
                for m in &report.modes {
                    println!(
                        "{:>12.3} {:>12.3} {:>9} {:>10} {:>10.5}",
                        m.speed_rad_s,
                        m.frequency_hz,
                        format!("{:?}", m.whirl).to_lowercase(),
                        format!("{:?}", m.kind).to_lowercase(),
                        m.damping_ratio
                    );
                }
            }
        }
    }
    Ok(())
}
