//! `gearbox_twin run`: one scenario written as `timeseries.csv`, `summary.json`, two PNGs and
//! (unless `--no-bag`) the node's topics as a rosbag2 bag `DIR/bag/`. Stages of
//! [`run_scenario`]: set-up ([`set_up`]: the files of [`Outputs::open`], the simulation and
//! its sink), the sample loop ([`Runner::run`]), the summary ([`summary_json`]) and the plots
//! ([`write_plots`]).

use std::fs;
use std::io::{IsTerminal, Write};
use std::path::Path;
use std::sync::Arc;
use std::time::Instant;

use anyhow::{Context, Result};
use serde_json::json;

use gearbox_twin::analysis::spectrum::{AveragedSpectrum, Spectrum};
use gearbox_twin::geometry::CharacteristicFrequencies;
use gearbox_twin::model::{Half, MeshKind, SupportRow};
use gearbox_twin::outputs::SummarySink;
use gearbox_twin::recording::NodeRecorder;
use gearbox_twin::recording::bag::{BagInfo, BagOptions};
use gearbox_twin::recording::batch::{BatchMessage, BatchSettings, Batcher};
use gearbox_twin::recording::ground_truth::FaultStateTracker;
use gearbox_twin::report::plot::{LineChart, Series};
use gearbox_twin::schedule::InputChange;
use gearbox_twin::sensors::VibrationChannels;
use gearbox_twin::simulation::{OutputSink, SampleView};
use gearbox_twin::{GearboxConfig, Model, Simulation, ValidConfig};

use super::args::RunArgs;
use super::{UsageError, build_model, check_duration, load_config};

/// `run`: reads the input schedule and the config, then [`run_scenario`].
pub(crate) fn run_command(a: &RunArgs) -> Result<()> {
    check_out_dir(&a.out, a.force)?;
    let schedule = match &a.inputs {
        None => Vec::new(),
        Some(p) => {
            let text = fs::read_to_string(p)
                .with_context(|| format!("reading --inputs {}", p.display()))?;
            gearbox_twin::schedule::parse_schedule(&text)
                .map_err(|e| UsageError(format!("--inputs {}: {e}", p.display())))?
        }
    };
    run_scenario(&RunRequest {
        cfg: &load_config(&a.cfg)?,
        duration: a.duration,
        out: &a.out,
        settle: a.settle,
        every: a.csv_every.max(1),
        bag: !a.no_bag,
        schedule: &schedule,
    })
}

/// A run writes into a new or empty directory; into a non-empty one (an earlier run's
/// results, say) only with `force`, so that nothing is overwritten by accident.
fn check_out_dir(out: &Path, force: bool) -> Result<()> {
    let non_empty = match fs::read_dir(out) {
        Ok(mut entries) => entries.next().is_some(),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => false,
        Err(e) => {
            return Err(UsageError(format!("--out {}: {e}", out.display())).into());
        }
    };
    if non_empty && !force {
        return Err(UsageError(format!(
            "--out {}: the directory is not empty (an earlier run's results?); give --force to write into it",
            out.display()
        ))
        .into());
    }
    Ok(())
}

/// What to run and write.
struct RunRequest<'a> {
    cfg: &'a ValidConfig,
    /// Simulated duration [s].
    duration: f64,
    /// Output directory.
    out: &'a Path,
    /// Leading time excluded from statistics [s].
    settle: f64,
    /// Write every `every`-th sample to the CSV (≥ 1).
    every: usize,
    /// Write the bag.
    bag: bool,
    /// Input changes, by sample.
    schedule: &'a [InputChange],
}

/// Simulated time shown by the mesh-force time plot [s].
const PLOT_WINDOW_S: f64 = 0.01;

/// Segment of the planet-1 force spectra [s] (at least 64 samples, at most the run).
const SPECTRUM_SEGMENT_S: f64 = 0.1;

/// The first samples of planet 1's forces, for the time plot.
struct PlotWindow {
    cap: usize,
    t: Vec<f64>,
    sp1: Vec<f64>,
    rp1: Vec<f64>,
}

impl PlotWindow {
    fn new(cap: usize) -> PlotWindow {
        PlotWindow {
            cap,
            t: Vec::with_capacity(cap),
            sp1: Vec::with_capacity(cap),
            rp1: Vec::with_capacity(cap),
        }
    }

    /// Keeps the sample while the window is not full.
    fn push(&mut self, t: f64, sp1: f64, rp1: f64) {
        if self.t.len() < self.cap {
            self.t.push(t);
            self.sp1.push(sp1);
            self.rp1.push(rp1);
        }
    }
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
    /// The support rows, for the support forces of the CSV.
    support_rows: Vec<SupportRow>,
    /// The first [`PLOT_WINDOW_S`] after the settle of planet 1's sun–planet and ring–planet
    /// forces (the time plot) and their spectra, averaged as the samples come: what is kept
    /// does not grow with the duration.
    shown: PlotWindow,
    sp1_spectrum: AveragedSpectrum,
    rp1_spectrum: AveragedSpectrum,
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
            let (sp1, rp1) = (
                s.mesh_force_n[self.sp1_index],
                s.mesh_force_n[self.rp1_index],
            );
            self.shown.push(s.time_s, sp1, rp1);
            self.sp1_spectrum.push(sp1);
            self.rp1_spectrum.push(rp1);
        }
        if (s.index as usize).is_multiple_of(self.every) && self.err.is_none() {
            format_csv_line(&mut self.line, s, &self.support_rows);
            if let Err(e) = self.csv.write_all(self.line.as_bytes()) {
                self.err = Some(e);
            }
        }
    }
}

/// One `timeseries.csv` line of sample `s` into `l` (cleared first): time, inputs, mesh
/// forces, contact states (0/1), vibration channels, support forces (of `rows`).
fn format_csv_line(l: &mut String, s: &SampleView<'_>, rows: &[SupportRow]) {
    use std::fmt::Write as _;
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
    // support loads to the mN (N m·10⁻³): kN-sized, so 1e-6 of their size
    for r in rows {
        let _ = write!(l, ",{:.3}", r.force(s.displacement, s.velocity));
    }
    l.push('\n');
}

/// The header of `timeseries.csv`: time, inputs, `<mesh>_force_n`, `<mesh>_contact`, the
/// vibration channels with their unit (`_m_s2`; none for unit `1`), then the support forces
/// (`Model::support_force_names`: `<support>_<axis>_n` or `_n_m`, the load on the support).
fn csv_header(model: &Model) -> Vec<String> {
    let mut header = vec![
        "time_s".to_string(),
        "input_speed_rad_s".into(),
        "load_torque_n_m".into(),
    ];
    header.extend(model.mesh_names().iter().map(|m| format!("{m}_force_n")));
    header.extend(model.mesh_names().iter().map(|m| format!("{m}_contact")));
    let channels = VibrationChannels::of(model);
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
    header.extend(model.support_force_names());
    header
}

/// The index of planet 1's left (or single) mesh of `kind`.
fn planet1_mesh(model: &Model, kind: MeshKind) -> usize {
    model
        .mesh_index(kind, 0, Half::Left)
        .or_else(|| model.mesh_index(kind, 0, Half::Single))
        .expect("planet 1 has meshes")
}

/// The files opened before the run: the CSV after its header, and the bag recorder.
struct Outputs {
    csv: std::io::BufWriter<fs::File>,
    recorder: Option<NodeRecorder>,
}

impl Outputs {
    /// Writes the CSV header into `out/timeseries.csv` and, with `bag`, replaces `out/bag`
    /// by a new recording.
    fn open(out: &Path, model: &Model, bag: bool) -> Result<Outputs> {
        let file = fs::File::create(out.join("timeseries.csv"))?;
        let mut csv = csv::Writer::from_writer(std::io::BufWriter::with_capacity(1 << 20, file));
        csv.write_record(csv_header(model))?;
        let csv = csv
            .into_inner()
            .map_err(|e| anyhow::anyhow!("timeseries.csv: {}", e.error()))?;
        let recorder = if bag {
            let dir = out.join("bag");
            if dir.exists() {
                fs::remove_dir_all(&dir).with_context(|| format!("removing {}", dir.display()))?;
            }
            Some(NodeRecorder::create(&dir, BagOptions::default())?)
        } else {
            None
        };
        Ok(Outputs { csv, recorder })
    }
}

/// A progress bar of `total` samples on stderr when it is a terminal.
fn progress_bar(total: usize) -> Option<indicatif::ProgressBar> {
    std::io::stderr().is_terminal().then(|| {
        let b = indicatif::ProgressBar::new(total as u64);
        b.set_style(
            indicatif::ProgressStyle::with_template(
                "{bar:40} {percent:>3}% simulated {msg} eta {eta}",
            )
            .expect("valid template"),
        );
        b
    })
}

/// The sample loop's state: the simulation, its sink and the bag recorder.
struct Runner<W: Write> {
    sim: Simulation,
    sink: RunSink<W>,
    recorder: Option<NodeRecorder>,
    fs_hz: f64,
    /// Rate of the energies messages of the bag [Hz].
    energy_rate_hz: f64,
}

impl<W: Write> Runner<W> {
    /// Runs `total` samples in chunks of 0.01 s, as the node does: the fault ground truth
    /// (on change) and the scheduled inputs at the start of a chunk; the batches and energies
    /// into the bag after it.
    fn run(
        &mut self,
        total: usize,
        schedule: &[InputChange],
        bar: Option<&indicatif::ProgressBar>,
    ) -> Result<()> {
        let chunk = (0.01 * self.fs_hz).max(1.0) as usize;
        let mut done = 0;
        // energies at chunk boundaries, as the node publishes them
        let mut next_energy_t = 0.0;
        // fault ground truth at chunk boundaries, republished on change, as the node does
        let mut fault_tracker = FaultStateTracker::default();
        let mut next_change = 0;
        while done < total {
            if let (Some(rec), Some(b)) = (&mut self.recorder, &self.sink.batcher)
                && let Some(m) =
                    fault_tracker.changed(&self.sim.fault_state(), |t| b.header(b.stamp_ns(t)))
            {
                rec.write_fault_state(&m)?;
            }
            next_change = self.apply_due_inputs(schedule, next_change)?;
            let until_change = schedule.get(next_change).map_or(usize::MAX, |c| {
                (c.after_sample - self.sim.sample_index()) as usize
            });
            let n = chunk.min(total - done).min(until_change);
            self.sim.advance(n, &mut self.sink)?;
            done += n;
            self.record_chunk(&mut next_energy_t, done == total)?;
            if let Some(b) = bar {
                b.set_position(done as u64);
                b.set_message(format!("{:.3} s", self.sim.time_s()));
            }
        }
        Ok(())
    }

    /// Applies the scheduled targets due after the current sample (from `schedule[next]`
    /// on), as the node applies its inputs at the start of a chunk; returns the next
    /// pending change.
    fn apply_due_inputs(&mut self, schedule: &[InputChange], mut next: usize) -> Result<usize> {
        while let Some(c) = schedule.get(next)
            && c.after_sample == self.sim.sample_index()
        {
            self.sim.set_inputs(c.inputs).map_err(|e| {
                UsageError(format!("--inputs: after sample {}: {e}", c.after_sample))
            })?;
            next += 1;
        }
        Ok(next)
    }

    /// After a chunk: the energies when due, the batches (flushed at the end) into the bag.
    fn record_chunk(&mut self, next_energy_t: &mut f64, last: bool) -> Result<()> {
        if let (Some(rec), Some(b)) = (&mut self.recorder, &mut self.sink.batcher) {
            let t = self.sim.time_s();
            if t + 0.5 / self.fs_hz >= *next_energy_t {
                b.push_energies(t, self.sim.energies());
                *next_energy_t = t + 1.0 / self.energy_rate_hz;
            }
            if last {
                b.flush();
            }
            for m in b.out.drain(..) {
                rec.write(&m)?;
            }
        }
        Ok(())
    }
}

/// Set-up: the CSV with its header, the bag, and the simulation of `model` with its sink.
fn set_up(
    req: &RunRequest<'_>,
    model: Model,
    total: usize,
) -> Result<Runner<std::io::BufWriter<fs::File>>> {
    let fs_hz = req.cfg.solver.sample_rate_hz;
    let skip = (req.settle * fs_hz) as u64;
    // the samples after the settle, which the statistics, the plot and the spectra see
    let recorded = total.saturating_sub(skip as usize);
    let segment = ((fs_hz * SPECTRUM_SEGMENT_S).min(recorded as f64) as usize).max(64);
    let (sp1_index, rp1_index) = (
        planet1_mesh(&model, MeshKind::SunPlanet),
        planet1_mesh(&model, MeshKind::RingPlanet),
    );
    let outputs = Outputs::open(req.out, &model, req.bag)?;
    let bag_settings = BatchSettings::default();
    let batcher = outputs
        .recorder
        .as_ref()
        .map(|_| Batcher::new(&Arc::new(model.clone()), fs_hz, &bag_settings, 0));
    let sim = Simulation::new(model);
    let sink = RunSink {
        summary: SummarySink::new(sim.model()),
        csv: outputs.csv,
        every: req.every,
        skip,
        line: String::with_capacity(1024),
        support_rows: sim.model().support_rows().to_vec(),
        shown: PlotWindow::new((PLOT_WINDOW_S * fs_hz) as usize),
        sp1_spectrum: AveragedSpectrum::new(fs_hz, segment, recorded),
        rp1_spectrum: AveragedSpectrum::new(fs_hz, segment, recorded),
        err: None,
        sp1_index,
        rp1_index,
        batcher,
    };
    Ok(Runner {
        sim,
        sink,
        recorder: outputs.recorder,
        fs_hz,
        energy_rate_hz: bag_settings.energy_rate_hz,
    })
}

/// Runs `req` and writes its outputs into `req.out`.
fn run_scenario(req: &RunRequest<'_>) -> Result<()> {
    let (cfg, duration, out, settle) = (req.cfg, req.duration, req.out, req.settle);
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
    let total = (duration * fs_hz).round() as usize;
    let mut runner = set_up(req, model, total)?;
    let bar = progress_bar(total);
    let t0 = Instant::now();
    check_schedule(req.schedule, total)?;
    runner.run(total, req.schedule, bar.as_ref())?;
    let Runner {
        sim,
        mut sink,
        recorder,
        ..
    } = runner;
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
    let spectra = Planet1Spectra::new(&sink);
    let finished = Finished {
        sim: &sim,
        sink: &sink,
        freqs: &freqs,
        spectra: &spectra,
        wall_s: wall,
        bag: bag_info.as_ref(),
    };
    let summary = summary_json(req, &finished);
    fs::write(
        out.join("summary.json"),
        serde_json::to_string_pretty(&summary)? + "\n",
    )?;
    write_plots(req, &finished)?;
    eprintln!(
        "{:.3} s simulated in {:.2} s (real-time factor {:.2}); wrote {}",
        duration,
        wall,
        duration / wall,
        out.display()
    );
    Ok(())
}

/// A change scheduled after the last sample (other than at sample 0) is a usage error.
fn check_schedule(schedule: &[InputChange], total: usize) -> Result<()> {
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
    Ok(())
}

/// Averaged spectra of planet 1's sun–planet and ring–planet forces after the settle
/// (segments of 0.1 s, at least 64 samples).
struct Planet1Spectra {
    sun: Spectrum,
    ring: Spectrum,
}

impl Planet1Spectra {
    fn new<W: Write>(sink: &RunSink<W>) -> Planet1Spectra {
        Planet1Spectra {
            sun: sink.sp1_spectrum.finish(),
            ring: sink.rp1_spectrum.finish(),
        }
    }
}

/// A finished run: what the summary and the plots are made of.
struct Finished<'a, W: Write> {
    sim: &'a Simulation,
    sink: &'a RunSink<W>,
    freqs: &'a CharacteristicFrequencies,
    spectra: &'a Planet1Spectra,
    wall_s: f64,
    bag: Option<&'a BagInfo>,
}

/// The frequency of the largest line within ± 50 % of the nominal mesh frequency (0 when
/// there is none).
fn measured_mesh_frequency(spec: &Spectrum, mesh_hz: f64) -> f64 {
    spec.peak_in(0.5 * mesh_hz, 1.5 * mesh_hz)
        .map(|p| p.0)
        .unwrap_or(0.0)
}

/// The mean of `f` over `items`, 0 when there are none.
fn mean_of<T>(items: &[T], f: impl Fn(&T) -> f64) -> f64 {
    if items.is_empty() {
        0.0
    } else {
        items.iter().map(f).sum::<f64>() / items.len() as f64
    }
}

/// A JSON object `{mesh name: f(stats)}` in mesh order.
fn by_mesh<T>(
    names: &[String],
    stats: &[T],
    f: impl Fn(&T) -> f64,
) -> serde_json::Map<String, serde_json::Value> {
    names
        .iter()
        .zip(stats)
        .map(|(n, m)| (n.clone(), json!(f(m))))
        .collect()
}

/// `summary.json`.
fn summary_json<W: Write>(req: &RunRequest<'_>, r: &Finished<'_, W>) -> serde_json::Value {
    let cfg = req.cfg;
    let (duration, wall) = (req.duration, r.wall_s);
    let model = r.sim.model();
    let mesh_names = model.mesh_names();
    let ls = &r.sink.summary.windows;
    let mesh = &r.sink.summary.mesh;
    json!({
        "duration_s": duration,
        "settle_s": req.settle,
        "sample_rate_hz": cfg.solver.sample_rate_hz,
        "dof": model.dof_count(),
        "mesh_frequency_hz": r.freqs.mesh_hz,
        "measured_mesh_frequency_hz": measured_mesh_frequency(&r.spectra.sun, r.freqs.mesh_hz),
        "characteristic_frequencies_hz": r.freqs,
        "ideal_mesh_force_n": model.ideal_mesh_force_n(cfg.operating.load_torque_n_m),
        "load_sharing": {
            "sun_left": mean_of(ls, |w| w.b_s),
            "sun_right": mean_of(ls, |w| w.b_s_prime),
            "ring_left": mean_of(ls, |w| w.b_r),
            "ring_right": mean_of(ls, |w| w.b_r_prime),
            "windows": ls.len(),
            "window_s": cfg.outputs.load_sharing_window_s,
            "definition": "mean over windows of the window maximum over planets and time of N F_n / sum F (Eq. 28)",
        },
        "contact_loss_fraction": by_mesh(mesh_names, mesh, |m| m.contact_loss_fraction),
        "backflank_contact_fraction": by_mesh(mesh_names, mesh, |m| m.backflank_contact_fraction),
        "mesh_force_mean_n": by_mesh(mesh_names, mesh, |m| m.mean_n),
        "mesh_force_rms_n": by_mesh(mesh_names, mesh, |m| m.rms_n),
        "mesh_force_peak_n": by_mesh(mesh_names, mesh, |m| m.peak_n),
        "support_force_mean": by_mesh(&r.sink.summary.support_names, &r.sink.summary.support, |f| f.mean),
        "support_force_rms": by_mesh(&r.sink.summary.support_names, &r.sink.summary.support, |f| f.rms),
        "support_force_peak_abs": by_mesh(&r.sink.summary.support_names, &r.sink.summary.support, |f| f.peak_abs),
        "final_energies": r.sim.energies(),
        "real_time_factor": duration / wall,
        "wall_s": wall,
        "peak_rss_mb": peak_rss_mb(),
        "bag": r.bag.map(|i| json!({
            "path": "bag",
            "message_count": i.message_count,
            "topics": i.topics_with_message_count.iter()
                .map(|t| (t.topic_metadata.name.clone(), json!(t.message_count)))
                .collect::<serde_json::Map<_, _>>(),
        })),
    })
}

/// The process's peak resident memory [MB] (`VmHWM` of `/proc/self/status`; `None` where
/// there is no procfs).
fn peak_rss_mb() -> Option<f64> {
    let status = fs::read_to_string("/proc/self/status").ok()?;
    let kb: f64 = status
        .lines()
        .find_map(|l| l.strip_prefix("VmHWM:"))?
        .trim()
        .trim_end_matches("kB")
        .trim()
        .parse()
        .ok()?;
    Some(kb / 1024.0)
}

/// The plots' common title: speed, load, backlash and first TE harmonic of the config.
fn plot_title(cfg: &GearboxConfig) -> String {
    format!(
        "{} rpm, {:.0} N m, backlash {:.0} µm, TE {:.1} µm",
        cfg.operating.input_speed_rpm,
        cfg.operating.load_torque_n_m,
        cfg.meshes.sun_planet.backlash_m * 1e6,
        cfg.meshes
            .sun_planet
            .transmission_error
            .first()
            .map_or(0.0, |h| h.amplitude * 1e6)
    )
}

/// `mesh_force_time.png` (the first 10 ms after the settle) and `mesh_force_spectrum.png` of
/// planet 1's sun–planet and ring–planet forces.
fn write_plots<W: Write>(req: &RunRequest<'_>, r: &Finished<'_, W>) -> Result<()> {
    let (out, sink) = (req.out, r.sink);
    let mesh_names = r.sim.model().mesh_names();
    let (sp1_name, rp1_name) = (&mesh_names[sink.sp1_index], &mesh_names[sink.rp1_index]);
    let title = plot_title(req.cfg);
    let shown = &sink.shown;
    let tms: Vec<f64> = shown.t.iter().map(|t| t * 1e3).collect();
    // the plot keeps only the first PLOT_WINDOW_S after the settle (memory flat in the
    // duration); the title says which part of the run it shows
    let window = match (shown.t.first(), shown.t.last()) {
        (Some(a), Some(b)) => format!("{:.1}-{:.1} ms of {:.3} s", a * 1e3, b * 1e3, req.duration),
        _ => "no samples".into(),
    };
    LineChart {
        title: format!("Mesh forces, planet 1, {window} — {title}"),
        x_label: "time [ms]".into(),
        y_label: "normal mesh force [N]".into(),
        series: vec![
            Series {
                label: sp1_name.clone(),
                x: &tms,
                y: &shown.sp1,
            },
            Series {
                label: rp1_name.clone(),
                x: &tms,
                y: &shown.rp1,
            },
        ],
        log_y: false,
        x_names: Vec::new(),
    }
    .write_png(&out.join("mesh_force_time.png"))?;
    let (spec, spec_r) = (&r.spectra.sun, &r.spectra.ring);
    LineChart {
        title: format!("Mesh force spectra, planet 1 — {title}"),
        x_label: "frequency [Hz]".into(),
        y_label: "amplitude [N]".into(),
        series: vec![
            Series {
                label: sp1_name.clone(),
                x: &spec.frequency_hz,
                y: &spec.amplitude,
            },
            Series {
                label: rp1_name.clone(),
                x: &spec_r.frequency_hz,
                y: &spec_r.amplitude,
            },
        ],
        log_y: true,
        x_names: Vec::new(),
    }
    .write_png(&out.join("mesh_force_spectrum.png"))?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use gearbox_twin::simulation::Inputs;

    #[test]
    fn csv_lines_match_the_header() {
        let cfg = GearboxConfig::embedded_default();
        let model = Model::from_config(&cfg).unwrap();
        let header = csv_header(&model);
        let meshes = model.mesh_names().len();
        assert_eq!(
            header[..3],
            ["time_s", "input_speed_rad_s", "load_torque_n_m"]
        );
        assert_eq!(header[3], format!("{}_force_n", model.mesh_names()[0]));
        assert_eq!(
            header[3 + meshes],
            format!("{}_contact", model.mesh_names()[0])
        );
        assert!(header.iter().any(|h| h.ends_with("_m_s2")), "{header:?}");
        let mut sim = Simulation::new(model);
        let mut line = String::new();
        let rows = sim.model().support_rows().to_vec();
        sim.advance(1, &mut |s: &SampleView<'_>| {
            format_csv_line(&mut line, s, &rows)
        })
        .unwrap();
        assert!(line.ends_with('\n'));
        let fields: Vec<&str> = line.trim_end().split(',').collect();
        assert_eq!(fields.len(), header.len());
        // time with 9 decimals, contact states as 0/1
        assert_eq!(fields[0].split('.').nth(1).map(str::len), Some(9));
        assert!(
            fields[3 + meshes..3 + 2 * meshes]
                .iter()
                .all(|c| *c == "0" || *c == "1")
        );
    }

    #[test]
    fn means_and_per_mesh_maps() {
        assert_eq!(mean_of::<f64>(&[], |x| *x), 0.0);
        assert_eq!(mean_of(&[1.0, 2.0, 6.0], |x| *x), 3.0);
        let names = vec!["a".to_string(), "b".to_string()];
        let m = by_mesh(&names, &[1.5, 2.5], |x| 2.0 * x);
        assert_eq!(serde_json::Value::Object(m), json!({"a": 3.0, "b": 5.0}));
    }

    #[test]
    fn measured_mesh_frequency_is_the_line_near_nominal() {
        let fs = 10_000.0;
        let x: Vec<f64> = (0..4000)
            .map(|k| {
                let t = k as f64 / fs;
                (2.0 * std::f64::consts::PI * 1050.0 * t).sin()
                    + 3.0 * (2.0 * std::f64::consts::PI * 3000.0 * t).sin()
            })
            .collect();
        let spec = gearbox_twin::analysis::spectrum::averaged_spectrum(&x, fs, 1000);
        assert!((measured_mesh_frequency(&spec, 1000.0) - 1050.0).abs() <= 10.0);
        // the band lies above the Nyquist frequency: no line
        assert_eq!(measured_mesh_frequency(&spec, 20_000.0), 0.0);
    }

    #[test]
    fn plot_title_of_the_default() {
        let cfg = GearboxConfig::embedded_default();
        assert_eq!(
            plot_title(&cfg),
            format!(
                "9000 rpm, {:.0} N m, backlash 200 µm, TE 2.0 µm",
                cfg.operating.load_torque_n_m
            )
        );
    }

    #[test]
    fn schedule_beyond_the_run_is_refused() {
        let change = |after_sample| InputChange {
            after_sample,
            inputs: Inputs {
                input_speed_rad_s: 100.0,
                load_torque_n_m: 0.0,
            },
        };
        assert!(check_schedule(&[change(0), change(99)], 100).is_ok());
        let e = check_schedule(&[change(100)], 100).unwrap_err();
        assert_eq!(
            e.to_string(),
            "--inputs: after_sample 100 is beyond the run (100 samples)"
        );
        assert!(e.downcast_ref::<UsageError>().is_some());
        assert!(check_schedule(&[change(0)], 0).is_ok());
    }
}
