//! One study run: a config simulated over the settle and the statistics interval, reduced
//! to [`RunMetrics`] by [`StudySink`].

use super::*;
use crate::outputs;
use crate::simulation::NullSink;

/// Sink of one study run: the engine's [`SummarySink`] plus time-averaged instantaneous
/// load sharing, energy statistics and the planet-1 sun–planet force for its spectrum.
struct StudySink<'m> {
    model: &'m Model,
    summary: SummarySink,
    sets: [Vec<usize>; 4],
    b_sum: [f64; 4],
    b_n: [u64; 4],
    stride: usize,
    count: usize,
    e_n: u64,
    ke: Vec<(f64, f64)>,
    vke: Vec<(f64, f64)>,
    sse: Vec<(f64, f64)>,
    mse: (f64, f64),
    sp1_index: usize,
    sp1: Vec<f64>,
}

fn mesh_sets(model: &Model) -> [Vec<usize>; 4] {
    let n = model.planet_count();
    let find = |kind, half| -> Vec<usize> {
        (0..n)
            .filter_map(|p| {
                model
                    .mesh_index(kind, p, half)
                    .or_else(|| model.mesh_index(kind, p, Half::Single))
            })
            .collect()
    };
    [
        find(MeshKind::SunPlanet, Half::Left),
        find(MeshKind::SunPlanet, Half::Right),
        find(MeshKind::RingPlanet, Half::Left),
        find(MeshKind::RingPlanet, Half::Right),
    ]
}

impl<'m> StudySink<'m> {
    /// A sink for `model` over `n` samples with the energy stride of `settings`.
    fn new(model: &'m Model, settings: &RunSettings, n: usize) -> StudySink<'m> {
        let sp1_index = model
            .mesh_index(MeshKind::SunPlanet, 0, Half::Left)
            .or_else(|| model.mesh_index(MeshKind::SunPlanet, 0, Half::Single))
            .unwrap_or(0);
        StudySink {
            model,
            summary: SummarySink::new(model),
            sets: mesh_sets(model),
            b_sum: [0.0; 4],
            b_n: [0; 4],
            stride: settings.energy_stride.max(1),
            count: 0,
            e_n: 0,
            ke: vec![(0.0, 0.0); model.bodies().len()],
            vke: vec![(0.0, 0.0); model.bodies().len()],
            sse: vec![(0.0, 0.0); model.supports().len()],
            mse: (0.0, 0.0),
            sp1_index,
            sp1: Vec::with_capacity(n),
        }
    }

    /// The per-mesh rows of the finished summary.
    fn mesh_rows(&self) -> Vec<MeshRow> {
        self.model
            .mesh_names()
            .iter()
            .zip(&self.summary.mesh)
            .map(|(name, m)| MeshRow {
                name: name.clone(),
                mean_n: m.mean_n,
                rms_n: m.rms_n,
                peak_n: m.peak_n,
                std_n: (m.rms_n * m.rms_n - m.mean_n * m.mean_n).max(0.0).sqrt(),
                contact_loss_fraction: m.contact_loss_fraction,
                backflank_contact_fraction: m.backflank_contact_fraction,
            })
            .collect()
    }

    /// Eq. 28 load sharing over the summary's windows, and the time mean of the
    /// instantaneous load sharing.
    fn load_sharing(&self) -> (LoadSharing, LoadSharing) {
        let wins = &self.summary.windows;
        let wmean = |f: &dyn Fn(&crate::outputs::LoadSharingWindow) -> f64| {
            if wins.is_empty() {
                f64::NAN
            } else {
                wins.iter().map(f).sum::<f64>() / wins.len() as f64
            }
        };
        let bm = |k: usize| {
            if self.b_n[k] == 0 {
                f64::NAN
            } else {
                self.b_sum[k] / self.b_n[k] as f64
            }
        };
        (
            LoadSharing {
                sun_left: wmean(&|w| w.b_s),
                sun_right: wmean(&|w| w.b_s_prime),
                ring_left: wmean(&|w| w.b_r),
                ring_right: wmean(&|w| w.b_r_prime),
            },
            LoadSharing {
                sun_left: bm(0),
                sun_right: bm(1),
                ring_left: bm(2),
                ring_right: bm(3),
            },
        )
    }

    /// The planet-1 sun–planet force spectrum's amplitudes at the first three mesh harmonics
    /// and, where the resolution separates them, at the planet and ring unbalance lines.
    fn sp1_lines(
        &self,
        fs: f64,
        freqs: &CharacteristicFrequencies,
    ) -> ([f64; 3], [Option<f64>; 2]) {
        let seg = ((0.1 * fs) as usize)
            .min(self.sp1.len())
            .max(64.min(self.sp1.len()));
        let spec = spectrum::averaged_spectrum(&self.sp1, fs, seg);
        let at = |f: f64| spec.amplitude_near(f, 1);
        let harmonics = [
            at(freqs.mesh_hz),
            at(2.0 * freqs.mesh_hz),
            at(3.0 * freqs.mesh_hz),
        ];
        let unbalance = if spec.resolution_hz <= 0.5 * freqs.ring_hz.min(freqs.planet_hz) {
            [Some(at(freqs.planet_hz)), Some(at(freqs.ring_hz))]
        } else {
            [None, None]
        };
        (harmonics, unbalance)
    }

    /// The run's metrics from the finished sink.
    fn metrics(&self, run: &RunFacts) -> RunMetrics {
        let model = self.model;
        let rows = self.mesh_rows();
        let agg = |prefix: &str, f: &dyn Fn(&MeshRow) -> f64| {
            rows.iter()
                .filter(|r| r.name.starts_with(prefix))
                .map(f)
                .fold(0.0, f64::max)
        };
        let nm = rows.len().max(1) as f64;
        let ms = |v: &[(f64, f64)]| -> Vec<MeanStd> {
            v.iter().map(|(a, b)| mean_std(*a, *b, self.e_n)).collect()
        };
        let (load_sharing, load_sharing_mean) = self.load_sharing();
        let (sp1_mesh_harmonics_n, sp1_unbalance_lines_n) = self.sp1_lines(run.fs, &run.freqs);
        RunMetrics {
            mesh_frequency_hz: run.freqs.mesh_hz,
            characteristic_frequencies_hz: peaks::Basis::from(&run.freqs),
            ideal_mesh_force_n: run.ideal_mesh_force_n,
            load_sharing_window_s: run.load_sharing_window_s,
            load_sharing,
            load_sharing_mean,
            sun_planet_peak_force_n: agg("sun_", &|r| r.peak_n),
            sun_planet_rms_force_n: agg("sun_", &|r| r.rms_n),
            sun_planet_force_std_n: agg("sun_", &|r| r.std_n),
            ring_planet_peak_force_n: agg("ring_", &|r| r.peak_n),
            ring_planet_rms_force_n: agg("ring_", &|r| r.rms_n),
            ring_planet_force_std_n: agg("ring_", &|r| r.std_n),
            contact_loss_fraction: rows.iter().map(|r| r.contact_loss_fraction).sum::<f64>() / nm,
            contact_loss_fraction_max: agg("", &|r| r.contact_loss_fraction),
            backflank_contact_fraction: rows
                .iter()
                .map(|r| r.backflank_contact_fraction)
                .sum::<f64>()
                / nm,
            backflank_contact_fraction_max: agg("", &|r| r.backflank_contact_fraction),
            meshes: rows,
            body_names: model.body_names().to_vec(),
            kinetic_energy_j: ms(&self.ke),
            vibration_kinetic_energy_j: ms(&self.vke),
            support_names: model.support_names().to_vec(),
            support_strain_energy_j: ms(&self.sse),
            mesh_strain_energy_j: mean_std(self.mse.0, self.mse.1, self.e_n),
            sp1_mesh_harmonics_n,
            sp1_unbalance_lines_n,
            samples: self.summary.samples,
        }
    }
}

/// What a run's metrics need besides the sink: the sample rate, the characteristic
/// frequencies, the ideal mesh force and the load-sharing window in force.
struct RunFacts {
    fs: f64,
    freqs: CharacteristicFrequencies,
    ideal_mesh_force_n: f64,
    load_sharing_window_s: f64,
}

impl OutputSink for StudySink<'_> {
    fn sample(&mut self, s: &SampleView<'_>) {
        self.summary.sample(s);
        for (k, set) in self.sets.iter().enumerate() {
            // each planet's share of the drive-flank load, as the windows define it
            // (outputs::LoadSharingWindow)
            let total = outputs::drive_load_n(s.mesh_force_n, set);
            if total > outputs::LOAD_SHARING_MIN_LOAD_N {
                let mx = set
                    .iter()
                    .map(|&i| s.mesh_force_n[i].max(0.0))
                    .fold(0.0, f64::max);
                self.b_sum[k] += set.len() as f64 * mx / total;
                self.b_n[k] += 1;
            }
        }
        self.sp1.push(s.mesh_force_n[self.sp1_index]);
        if self.count.is_multiple_of(self.stride) {
            let e = Energies::of(self.model, s);
            let acc = |dst: &mut Vec<(f64, f64)>, src: &[f64]| {
                for (d, x) in dst.iter_mut().zip(src) {
                    d.0 += x;
                    d.1 += x * x;
                }
            };
            acc(&mut self.ke, &e.kinetic_energy_j);
            acc(&mut self.vke, &e.vibration_kinetic_energy_j);
            acc(&mut self.sse, &e.support_strain_energy_j);
            let m: f64 = e.mesh_strain_energy_j.iter().sum();
            self.mse.0 += m;
            self.mse.1 += m * m;
            self.e_n += 1;
        }
        self.count += 1;
    }
}

fn mean_std(sum: f64, sum2: f64, n: u64) -> MeanStd {
    let n = n.max(1) as f64;
    let mean = sum / n;
    MeanStd {
        mean,
        std: (sum2 / n - mean * mean).max(0.0).sqrt(),
    }
}

/// Simulates one config with `settings` and reduces it to [`RunMetrics`]. Pure and
/// deterministic: the same config and settings give bit-identical metrics on one platform.
///
/// The load-sharing window is shortened to the statistics interval when that is shorter
/// than `outputs.load_sharing_window_s` (so a 0.1 s run still reports Eq. 28 values).
pub fn run_config(cfg: &ValidConfig, settings: &RunSettings) -> Result<RunMetrics, SimError> {
    let mut cfg = cfg.clone().into_inner();
    cfg.outputs.load_sharing_window_s = cfg.outputs.load_sharing_window_s.min(settings.duration_s);
    let model = cfg
        .validated()
        .and_then(|cfg| Model::new(&cfg))
        .map_err(|e| SimError::Reference {
            time_s: 0.0,
            reason: format!("model does not build: {e}"),
        })?;
    let run = {
        let cfg = model.config();
        let w = cfg.operating.input_speed_rpm * std::f64::consts::PI / 30.0;
        RunFacts {
            fs: cfg.solver.sample_rate_hz,
            freqs: CharacteristicFrequencies::new(
                model.ratios(),
                cfg.gears.sun_teeth,
                model.planet_count(),
                w,
            ),
            ideal_mesh_force_n: model.ideal_mesh_force_n(cfg.operating.load_torque_n_m),
            load_sharing_window_s: cfg.outputs.load_sharing_window_s,
        }
    };
    let fs = run.fs;
    let mut sim = Simulation::new(model);
    let model = sim.model().clone();
    let settle = (settings.settle_s * fs).round() as usize;
    let n = ((settings.duration_s * fs).round() as usize).max(1);
    sim.advance(settle, &mut NullSink)?;
    let mut sink = StudySink::new(&model, settings, n);
    sim.advance(n, &mut sink)?;
    sink.summary.finish();
    Ok(sink.metrics(&run))
}
