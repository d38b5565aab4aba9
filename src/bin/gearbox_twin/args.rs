//! The command line: subcommands and their arguments (clap). The help of a subcommand is
//! the doc comment of its `Command` variant; the `*Args` structs have plain comments only, as
//! clap would otherwise take theirs for that help.

use std::path::PathBuf;

use clap::{Parser, Subcommand};

#[derive(Parser)]
#[command(
    name = "gearbox_twin",
    version,
    about = "Virtual herringbone star gearbox: offline runs, modes and benchmarks"
)]
pub(crate) struct Cli {
    #[command(subcommand)]
    pub(crate) command: Command,
}

#[derive(clap::Args, Clone)]
pub(crate) struct ConfigArgs {
    /// Gearbox config YAML (default: the embedded paper gearbox).
    #[arg(long)]
    pub(crate) config: Option<PathBuf>,
    /// Override a config value: `--set meshes.sun_planet.backlash_m=5e-5` (repeatable).
    #[arg(long = "set", value_name = "PATH=VALUE")]
    pub(crate) set: Vec<String>,
}

#[derive(Subcommand)]
pub(crate) enum Command {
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
    Run(RunArgs),
    /// Compare the production solver (the config's fixed-step method) with the reference mode on a smooth (rated) and an
    /// impacting (1 % load, paper unbalance) scenario.
    Convergence(ConvergenceArgs),
    /// Rotor modes (frequency, damping, whirl) of a Timoshenko shaft line at given speeds.
    ShaftModes(ShaftModesArgs),
    /// Run a parameter grid in parallel: `--set PATH=V1,V2,...` per axis (repeatable).
    Sweep(SweepArgs),
    /// Write a labelled data set (vibration, tachometers, fault labels) over a scenario grid.
    Dataset(DatasetArgs),
    /// Merge the summaries of sweep shards into one.
    Merge(MergeArgs),
    /// Averaged spectrum of one channel of a `run` output (`--input`, `--column`) or of a
    /// rosbag2 MCAP bag (`--bag`, `--topic`, `--channel`), with labelled peaks
    /// (n f_m ± m1 f_s ± m2 f_p ± m3 f_r).
    Spectrum(SpectrumArgs),
    /// Run the paper's scenarios (config/paper/*.yaml) and the energy cases and write the
    /// report (README.md with our results beside the paper's claims, PNGs, results.json).
    PaperReport(PaperReportArgs),
    /// Measure the real-time factor on one thread.
    Bench(BenchArgs),
    /// rosbag2 bag tools.
    Bag {
        #[command(subcommand)]
        cmd: BagCommand,
    },
}

/// `gearbox_twin bag …`.
#[derive(Subcommand)]
pub(crate) enum BagCommand {
    /// Rebuild a bag whose recording was killed before it finished (no metadata.yaml, the
    /// MCAP cut in a chunk): every message up to the first incomplete record is kept, the MCAP
    /// is rewritten with its summary and index and metadata.yaml is written, as `ros2 bag
    /// reindex` does; the damaged file is kept as `<name>.damaged`. Prints a JSON report.
    Recover {
        /// The bag directory (e.g. `OUT/bag` of `gearbox_twin run --out OUT`).
        dir: PathBuf,
    },
}

// Arguments of `gearbox_twin run`.
#[derive(clap::Args)]
pub(crate) struct RunArgs {
    #[command(flatten)]
    pub(crate) cfg: ConfigArgs,
    /// Simulated duration [s].
    #[arg(long)]
    pub(crate) duration: f64,
    /// Output directory (new or empty, unless --force).
    #[arg(long)]
    pub(crate) out: PathBuf,
    /// Write into a non-empty output directory: the files of an earlier run there are
    /// replaced.
    #[arg(long)]
    pub(crate) force: bool,
    /// Leading time [s] excluded from statistics (start transient).
    #[arg(long, default_value_t = 0.02)]
    pub(crate) settle: f64,
    /// Write only every k-th sample to timeseries.csv.
    #[arg(long, default_value_t = 1)]
    pub(crate) csv_every: usize,
    /// Do not write the rosbag2 (MCAP) bag `DIR/bag/` of the node's topics.
    #[arg(long)]
    pub(crate) no_bag: bool,
    /// Input schedule (CSV `after_sample,input_speed_rad_s,load_torque_n_m`): targets
    /// applied after the given samples, as the node applies what it receives; replays a
    /// node's input history.
    #[arg(long, value_name = "FILE")]
    pub(crate) inputs: Option<PathBuf>,
}

// Arguments of `gearbox_twin convergence`.
#[derive(clap::Args)]
pub(crate) struct ConvergenceArgs {
    #[command(flatten)]
    pub(crate) cfg: ConfigArgs,
    /// Fixed steps per sample to test (default: the config's).
    #[arg(long)]
    pub(crate) substeps: Option<u32>,
    /// Compared duration [s] (after the settle).
    #[arg(long, default_value_t = 0.1)]
    pub(crate) duration: f64,
    /// Leading simulated time excluded from the comparison [s]. The back-flank rattle of
    /// `convergence::back_flank_scenario` is a chaotic transient of 0.1-0.5 s before a
    /// periodic attractor: `--statistics --settle 0.6` compares on the attractor
    /// (docs/solver.md).
    #[arg(long, default_value_t = 0.05)]
    pub(crate) settle: f64,
    /// Reference relative tolerance.
    #[arg(long, default_value_t = 1e-9)]
    pub(crate) tolerance: f64,
    /// Instead, the long-window statistics of the chaotic regime (force percentiles,
    /// contact-loss and back-flank fractions, RMS, spectral envelope, impact rate) of the
    /// config itself against the reference, with the reference's own spread (a tenth of
    /// the tolerance, a 1 nm initial perturbation) as the floor (docs/solver.md).
    #[arg(long)]
    pub(crate) statistics: bool,
    /// Instead, the impacting criteria (peak, p99, RMS, contact loss, harmonics) on the
    /// config itself (e.g. config/paper/te_50um.yaml), with the reference's spread.
    #[arg(long)]
    pub(crate) as_impacting: bool,
    /// Instead, the statistics of the config itself on its long-run attractor: production
    /// against the reference over the window after `--settle` (give one past the transient,
    /// e.g. 0.6 s for the back-flank case), with each run's half-window difference (small on
    /// a periodic attractor, large while the transient lasts).
    #[arg(long, conflicts_with_all = ["statistics", "as_impacting"])]
    pub(crate) attractor: bool,
    /// Instead, the statistics regime by regime (`convergence::compare_by_regime`): both runs
    /// cut into windows of this length [s] over `--duration` after `--settle`, each window
    /// classified as transient or attractor by its RMS force against `--regime-threshold`,
    /// and every regime both runs visit compared, with a 1 nm perturbed reference as the
    /// spread (for a chaotic transient whose end no solver can predict, docs/solver.md).
    #[arg(long, value_name = "WINDOW_S", conflicts_with_all = ["statistics", "as_impacting", "attractor"])]
    pub(crate) regimes: Option<f64>,
    /// RMS mesh force separating the transient from the attractor for `--regimes` [N] (the
    /// back-flank scenario: 30-35 kN transient, 45.5 kN attractor).
    #[arg(long, default_value_t = 40e3, requires = "regimes")]
    pub(crate) regime_threshold: f64,
}

// Arguments of `gearbox_twin shaft-modes`.
#[derive(clap::Args)]
pub(crate) struct ShaftModesArgs {
    /// ShaftLineConfig YAML file (e.g. config/shaft_planet.yaml).
    #[arg(long)]
    pub(crate) config: PathBuf,
    /// Comma-separated spin speeds [rad/s], e.g. `0,1222.7`.
    #[arg(
        long,
        value_delimiter = ',',
        required = true,
        allow_hyphen_values = true
    )]
    pub(crate) speeds: Vec<f64>,
    /// JSON on stdout (`{"modes": [...]}`) instead of a table.
    #[arg(long)]
    pub(crate) json: bool,
}

// Arguments of `gearbox_twin sweep`.
#[derive(clap::Args)]
pub(crate) struct SweepArgs {
    /// Base config (full or override file; default: the embedded gearbox).
    #[arg(long)]
    pub(crate) config: Option<PathBuf>,
    /// Grid axis `PATH=V1,V2,...` (also `lin(a,b,n)`, `log(a,b,n)`); repeatable.
    #[arg(long = "set", value_name = "PATH=VALUES", required = true)]
    pub(crate) set: Vec<String>,
    /// Output directory.
    #[arg(long)]
    pub(crate) out: PathBuf,
    /// Run only part I of N (0-based) of the grid, e.g. `--shard 3/16`.
    #[arg(long)]
    pub(crate) shard: Option<String>,
    /// Simulated duration per run, after the settle [s].
    #[arg(long, default_value_t = 0.2)]
    pub(crate) duration: f64,
    /// Leading simulated time excluded from statistics [s].
    #[arg(long, default_value_t = 0.05)]
    pub(crate) settle: f64,
    /// Worker threads (default: all cores).
    #[arg(long)]
    pub(crate) jobs: Option<usize>,
    /// Skip the comparison plots.
    #[arg(long)]
    pub(crate) no_plots: bool,
}

// Arguments of `gearbox_twin dataset`.
#[derive(clap::Args)]
pub(crate) struct DatasetArgs {
    /// Data-set spec (a `dataset:` file, e.g. config/dataset_example.yaml).
    #[arg(long)]
    pub(crate) config: PathBuf,
    /// Output directory (must not hold a data set yet).
    #[arg(long)]
    pub(crate) out: PathBuf,
    /// Worker threads (default: all cores).
    #[arg(long)]
    pub(crate) jobs: Option<usize>,
}

// Arguments of `gearbox_twin merge`.
#[derive(clap::Args)]
pub(crate) struct MergeArgs {
    /// Shard output directories (or their summary.json files).
    pub(crate) inputs: Vec<PathBuf>,
    /// Output directory.
    #[arg(long)]
    pub(crate) out: PathBuf,
    /// Skip the comparison plots.
    #[arg(long)]
    pub(crate) no_plots: bool,
}

// Arguments of `gearbox_twin spectrum`.
#[derive(clap::Args)]
pub(crate) struct SpectrumArgs {
    /// `timeseries.csv` of `gearbox_twin run`, or its directory.
    #[arg(long, conflicts_with_all = ["bag", "topic", "channel"], required_unless_present = "bag")]
    pub(crate) input: Option<PathBuf>,
    /// Column name, e.g. `sun_planet1_left_force_n` or `acc_planet1_m_s2` (with `--input`).
    #[arg(long, requires = "input")]
    pub(crate) column: Option<String>,
    /// rosbag2 bag directory (MCAP), e.g. `run`'s `DIR/bag` or a live recording.
    #[arg(long, requires = "topic")]
    pub(crate) bag: Option<PathBuf>,
    /// Topic of the bag (VibrationBatch or MeshForceBatch), e.g. `vibration` or
    /// `/ns/mesh_forces`.
    #[arg(long, requires = "bag")]
    pub(crate) topic: Option<String>,
    /// Channel (vibration) or mesh name (mesh forces); default: the first.
    #[arg(long, requires = "bag")]
    pub(crate) channel: Option<String>,
    /// Output directory (peaks.csv, peaks.json, spectrum.png).
    #[arg(long)]
    pub(crate) out: PathBuf,
    /// Leading time excluded [s].
    #[arg(long, default_value_t = 0.0)]
    pub(crate) settle: f64,
    /// Welch segment length [s].
    #[arg(long, default_value_t = 0.1)]
    pub(crate) segment: f64,
    /// Config for the characteristic frequencies when the input has no summary.json
    /// (with `--bag`: the geometry; the speed comes from the bag's joint_states).
    #[arg(long)]
    pub(crate) config: Option<PathBuf>,
}

// Arguments of `gearbox_twin paper-report`.
#[derive(clap::Args)]
pub(crate) struct PaperReportArgs {
    /// Output directory.
    #[arg(long, default_value = "docs/paper")]
    pub(crate) out: PathBuf,
    /// Worker threads (default: all cores).
    #[arg(long)]
    pub(crate) jobs: Option<usize>,
}

// Arguments of `gearbox_twin bench`.
#[derive(clap::Args)]
pub(crate) struct BenchArgs {
    #[command(flatten)]
    pub(crate) cfg: ConfigArgs,
    /// Simulated duration [s].
    #[arg(long, default_value_t = 1.0)]
    pub(crate) duration: f64,
    /// JSON on stdout.
    #[arg(long)]
    pub(crate) json: bool,
}
