//! Derived outputs: energies (paper Eqs. 26-27) and load-sharing coefficients (Eq. 28).

use crate::config::Dof;
use crate::mesh::backlash;
use crate::model::{Half, MeshKind, Model};
use crate::sample::{OutputSink, SampleView};

/// Energies at one instant [J].
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Energies {
    /// Body names.
    pub body_names: Vec<String>,
    /// Kinetic energy of each body in the housing frame, including its nominal spin
    /// (`½ m |v|² + ½ I_d (θ̇x² + θ̇y²) + ½ I_p ω_abs²`) [J].
    pub kinetic_energy_j: Vec<f64>,
    /// Kinetic energy of the vibratory motion only (`½ vᵀ M v` about the nominal motion) [J].
    pub vibration_kinetic_energy_j: Vec<f64>,
    /// Support names.
    pub support_names: Vec<String>,
    /// Strain energy per support `½ Σ k d²` [J].
    pub support_strain_energy_j: Vec<f64>,
    /// Mesh names.
    pub mesh_names: Vec<String>,
    /// Strain energy per mesh `½ k(t) g(δ)²` [J].
    pub mesh_strain_energy_j: Vec<f64>,
}

impl Energies {
    /// Energies of the sample `s` of `model`.
    pub fn of(model: &Model, s: &SampleView<'_>) -> Energies {
        let mut ke = Vec::new();
        let mut vke = Vec::new();
        for (bi, b) in model.bodies().iter().enumerate() {
            let mut e = 0.0;
            let mut spin_vib = 0.0;
            for d in Dof::ALL {
                if let Some(ix) = b.dof_index[d.index()] {
                    let v = s.velocity[ix];
                    if d == Dof::Rz {
                        spin_vib = 0.5 * b.polar_inertia_kg_m2 * v * v;
                    } else {
                        e += 0.5 * b.inertia_for(d) * v * v;
                    }
                } else if d.index() < 2 {
                    // a planet riding on its pin moves with the carrier along this axis
                    let v = model.centre_row(bi, d.index()).dot(s.velocity);
                    e += 0.5 * b.mass_kg * v * v;
                }
            }
            vke.push(e + spin_vib);
            let w = s.spin_speed_rad_s[bi];
            ke.push(e + 0.5 * b.polar_inertia_kg_m2 * w * w);
        }
        let rows = model.support_rows();
        let sse = model
            .supports()
            .iter()
            .map(|sup| {
                rows[sup.first_row..sup.first_row + sup.row_count]
                    .iter()
                    .map(|r| {
                        let d = r.row.dot(s.displacement);
                        0.5 * r.stiffness * d * d
                    })
                    .sum()
            })
            .collect();
        // with the backlash in effect (faults change it), as the mesh force sees it
        let mse = (s.mesh_deflection_m.iter())
            .zip(s.mesh_backlash_m)
            .zip(s.mesh_stiffness_n_m)
            .map(|((&delta, &b), &k)| {
                let (g, _) = backlash(delta, b);
                0.5 * k * g * g
            })
            .collect();
        let mut sse: Vec<f64> = sse;
        let mut support_names = model.support_names().to_vec();
        // flexible shafts: the body's kinetic energies are those of its whole block (gear and
        // shaft), and each shaft's strain energy follows the supports as `<body>_shaft`
        if let Some(f) = model.flex() {
            for b in &f.blocks {
                let (k, strain, ip, r_m_v) = f.energies(b, s.displacement, s.velocity);
                // spin_speed_rad_s includes the gear's vibratory rz velocity; the nominal part
                // turns the whole block: ½ (v + ω r)ᵀ M (v + ω r)
                let v_rz = model.bodies()[b.body].dof_index[5].map_or(0.0, |i| s.velocity[i]);
                let w = s.spin_speed_rad_s[b.body] - v_rz;
                vke[b.body] = k;
                ke[b.body] = k + w * r_m_v + 0.5 * ip * w * w;
                support_names.push(b.name.clone());
                sse.push(strain);
            }
        }
        Energies {
            body_names: model.body_names().to_vec(),
            kinetic_energy_j: ke,
            vibration_kinetic_energy_j: vke,
            support_names,
            support_strain_energy_j: sse,
            mesh_names: model.mesh_names().to_vec(),
            mesh_strain_energy_j: mse,
        }
    }
}

/// Load-sharing coefficients over one window.
///
/// The instantaneous coefficient of planet n in a mesh set (sun–planet left, …) is its share
/// of the set's drive-flank load, `b_n(t) = N F⁺_n(t) / Σ_k F⁺_k(t)` with `F⁺ = max(F, 0)`
/// (equal sharing gives 1, one planet carrying everything gives N, so `0 ≤ b_n ≤ N`). The
/// paper's Eq. 28 is written for forces that push (`F ≥ 0`); with the signed forces a
/// back-flank contact (`F < 0`) shrinks the denominator, and at light load `b` reached 35-58
/// for five planets, a ratio of two small numbers, not a share. A mesh on the back flank
/// carries no drive load here; `back_flank_samples` counts the samples in which a mesh of
/// any of the four sets was on the back flank. Per planet the window reports the maximum and
/// the mean of `b_n(t)`; the system values of Eq. 28 are the maxima over planets:
/// `B_s = max_n b_spn`, `B_s' = max_n b'_spn`, `B_r = max_n b_rpn`, `B_r' = max_n b'_rpn`
/// (unprimed = left half, primed = right half). Samples whose set carries no drive load
/// (Σ F⁺ ≤ 1 N: every tooth apart or on its back flank) are skipped; `valid_samples` counts
/// the others of the sun–planet left set. For spur and single helical gears, the one mesh
/// per planet is reported on both sides.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct LoadSharingWindow {
    /// Start of the window (time of its first sample) [s].
    pub start_time_s: f64,
    /// Window length [s].
    pub window_s: f64,
    /// Samples in which the sun–planet left set carried drive-flank load.
    pub valid_samples: usize,
    /// Samples in which a mesh of any of the four sets was in back-flank contact.
    pub back_flank_samples: usize,
    /// Planet names.
    pub planet_names: Vec<String>,
    /// Max over the window of b_n, sun–planet left.
    pub sun_left: Vec<f64>,
    /// Sun–planet right.
    pub sun_right: Vec<f64>,
    /// Ring–planet left.
    pub ring_left: Vec<f64>,
    /// Ring–planet right.
    pub ring_right: Vec<f64>,
    /// Mean over the window, sun–planet left.
    pub sun_left_mean: Vec<f64>,
    /// Mean, sun–planet right.
    pub sun_right_mean: Vec<f64>,
    /// Mean, ring–planet left.
    pub ring_left_mean: Vec<f64>,
    /// Mean, ring–planet right.
    pub ring_right_mean: Vec<f64>,
    /// B_s.
    pub b_s: f64,
    /// B_s'.
    pub b_s_prime: f64,
    /// B_r.
    pub b_r: f64,
    /// B_r'.
    pub b_r_prime: f64,
}

/// Below this drive-flank load a mesh set's sample says nothing about load sharing and is
/// skipped ([`LoadSharingWindow`]) [N].
pub const LOAD_SHARING_MIN_LOAD_N: f64 = 1.0;

/// The drive-flank load `Σ F⁺` of the meshes `set` (`F⁺ = max(F, 0)`): the denominator of
/// the load-sharing coefficients, `b_n = N F⁺_n / Σ F⁺` ([`LoadSharingWindow`]).
pub fn drive_load_n(force_n: &[f64], set: &[usize]) -> f64 {
    set.iter().map(|&i| force_n[i].max(0.0)).sum()
}

/// Accumulates samples into [`LoadSharingWindow`]s of a fixed number of samples.
#[derive(Debug, Clone)]
pub struct LoadSharingAccumulator {
    sets: [Vec<usize>; 4],
    window: usize,
    dt: f64,
    count: usize,
    valid: [usize; 4],
    back: usize,
    max: [Vec<f64>; 4],
    sum: [Vec<f64>; 4],
    start: f64,
    planet_names: Vec<String>,
}

impl LoadSharingAccumulator {
    /// Windows of `window_samples` samples (≥ 1).
    pub fn new(model: &Model, window_samples: usize) -> Self {
        let n = model.planet_count();
        let find = |kind, half| -> Vec<usize> {
            (0..n)
                .map(|p| {
                    model
                        .mesh_index(kind, p, half)
                        .or_else(|| model.mesh_index(kind, p, Half::Single))
                        .expect("mesh exists")
                })
                .collect()
        };
        let sets = [
            find(MeshKind::SunPlanet, Half::Left),
            find(MeshKind::SunPlanet, Half::Right),
            find(MeshKind::RingPlanet, Half::Left),
            find(MeshKind::RingPlanet, Half::Right),
        ];
        LoadSharingAccumulator {
            sets,
            window: window_samples.max(1),
            dt: 1.0 / model.config().solver.sample_rate_hz,
            count: 0,
            valid: [0; 4],
            back: 0,
            max: std::array::from_fn(|_| vec![0.0; n]),
            sum: std::array::from_fn(|_| vec![0.0; n]),
            start: 0.0,
            planet_names: model.planet_names().to_vec(),
        }
    }

    /// The window length in samples the config asks for.
    pub fn from_config(model: &Model) -> Self {
        let c = &model.config().outputs;
        let w = (c.load_sharing_window_s * model.config().solver.sample_rate_hz).round() as usize;
        Self::new(model, w)
    }

    /// Ends the current window early: its coefficients over the samples seen so far, or
    /// `None` when it holds no sample.
    pub fn flush(&mut self) -> Option<LoadSharingWindow> {
        if self.count == 0 {
            return None;
        }
        Some(self.emit())
    }

    /// Adds a sample; returns a finished window every `window_samples` samples.
    pub fn push(&mut self, s: &SampleView<'_>) -> Option<LoadSharingWindow> {
        if self.count == 0 {
            self.start = s.time_s;
        }
        let mut back = false;
        for (k, set) in self.sets.iter().enumerate() {
            let drive = |i: usize| s.mesh_force_n[i].max(0.0);
            back |= set.iter().any(|&i| s.mesh_force_n[i] < 0.0);
            let total = drive_load_n(s.mesh_force_n, set);
            if total > LOAD_SHARING_MIN_LOAD_N {
                let n = set.len() as f64;
                self.valid[k] += 1;
                for (p, &i) in set.iter().enumerate() {
                    let b = n * drive(i) / total;
                    self.sum[k][p] += b;
                    if b > self.max[k][p] {
                        self.max[k][p] = b;
                    }
                }
            }
        }
        self.back += back as usize;
        self.count += 1;
        if self.count < self.window {
            return None;
        }
        Some(self.emit())
    }

    fn emit(&mut self) -> LoadSharingWindow {
        let mean = |k: usize| -> Vec<f64> {
            let c = self.valid[k].max(1) as f64;
            self.sum[k].iter().map(|x| x / c).collect()
        };
        let maxv = |v: &Vec<f64>| v.iter().cloned().fold(0.0, f64::max);
        let w = LoadSharingWindow {
            start_time_s: self.start,
            window_s: self.count as f64 * self.dt,
            valid_samples: self.valid[0],
            back_flank_samples: self.back,
            planet_names: self.planet_names.clone(),
            b_s: maxv(&self.max[0]),
            b_s_prime: maxv(&self.max[1]),
            b_r: maxv(&self.max[2]),
            b_r_prime: maxv(&self.max[3]),
            sun_left: self.max[0].clone(),
            sun_right: self.max[1].clone(),
            ring_left: self.max[2].clone(),
            ring_right: self.max[3].clone(),
            sun_left_mean: mean(0),
            sun_right_mean: mean(1),
            ring_left_mean: mean(2),
            ring_right_mean: mean(3),
        };
        self.count = 0;
        self.back = 0;
        self.valid = [0; 4];
        for k in 0..4 {
            self.max[k].fill(0.0);
            self.sum[k].fill(0.0);
        }
        w
    }
}

/// A sink that collects everything a summary needs: per-mesh statistics and load-sharing
/// windows. Memory stays bounded (no time series).
#[derive(Debug, Clone)]
pub struct SummarySink {
    /// Load-sharing accumulator.
    pub load_sharing: LoadSharingAccumulator,
    /// Finished windows.
    pub windows: Vec<LoadSharingWindow>,
    /// Per-mesh statistics.
    pub mesh: Vec<MeshStats>,
    /// Names of the support forces ([`Model::support_force_names`]).
    pub support_names: Vec<String>,
    /// Per-support-row force statistics, in the order of `support_names`.
    pub support: Vec<ForceStats>,
    /// Samples seen.
    pub samples: u64,
    /// The model's support rows (for the support forces of each sample).
    support_rows: Vec<crate::model::SupportRow>,
}

/// Running statistics of one force [N or N m].
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize)]
pub struct ForceStats {
    /// Mean.
    pub mean: f64,
    /// RMS.
    pub rms: f64,
    /// Largest magnitude.
    pub peak_abs: f64,
    #[serde(skip)]
    sum: f64,
    #[serde(skip)]
    sum2: f64,
    #[serde(skip)]
    n: u64,
}

/// Running statistics of one mesh.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize)]
pub struct MeshStats {
    /// Mean force [N].
    pub mean_n: f64,
    /// RMS force [N].
    pub rms_n: f64,
    /// Peak force [N].
    pub peak_n: f64,
    /// Minimum force [N].
    pub min_n: f64,
    /// Fraction of samples with the teeth separated.
    pub contact_loss_fraction: f64,
    /// Fraction of samples in back-flank contact.
    pub backflank_contact_fraction: f64,
    #[serde(skip)]
    sum: f64,
    #[serde(skip)]
    sum2: f64,
    #[serde(skip)]
    separated: u64,
    #[serde(skip)]
    back: u64,
    #[serde(skip)]
    n: u64,
}

impl SummarySink {
    /// For `model`.
    pub fn new(model: &Model) -> Self {
        SummarySink {
            load_sharing: LoadSharingAccumulator::from_config(model),
            windows: Vec::new(),
            mesh: vec![
                MeshStats {
                    min_n: f64::INFINITY,
                    peak_n: f64::NEG_INFINITY,
                    ..Default::default()
                };
                model.meshes().len()
            ],
            support_names: model.support_force_names(),
            support: vec![ForceStats::default(); model.support_rows().len()],
            samples: 0,
            support_rows: model.support_rows().to_vec(),
        }
    }

    /// Finalizes the statistics; a run shorter than one load-sharing window reports its
    /// one partial window.
    pub fn finish(&mut self) {
        for f in &mut self.support {
            let n = f.n.max(1) as f64;
            f.mean = f.sum / n;
            f.rms = (f.sum2 / n).sqrt();
        }
        if self.windows.is_empty()
            && let Some(w) = self.load_sharing.flush()
        {
            self.windows.push(w);
        }
        for m in &mut self.mesh {
            let n = m.n.max(1) as f64;
            m.mean_n = m.sum / n;
            m.rms_n = (m.sum2 / n).sqrt();
            m.contact_loss_fraction = m.separated as f64 / n;
            m.backflank_contact_fraction = m.back as f64 / n;
            if m.n == 0 {
                m.min_n = 0.0;
                m.peak_n = 0.0;
            }
        }
    }
}

impl OutputSink for SummarySink {
    fn sample(&mut self, s: &SampleView<'_>) {
        self.samples += 1;
        for (i, m) in self.mesh.iter_mut().enumerate() {
            let f = s.mesh_force_n[i];
            m.sum += f;
            m.sum2 += f * f;
            m.peak_n = m.peak_n.max(f);
            m.min_n = m.min_n.min(f);
            m.n += 1;
            match s.contact[i] {
                crate::mesh::ContactState::Separated => m.separated += 1,
                crate::mesh::ContactState::Back => m.back += 1,
                crate::mesh::ContactState::Drive => {}
            }
        }
        if let Some(w) = self.load_sharing.push(s) {
            self.windows.push(w);
        }
        for (st, r) in self.support.iter_mut().zip(&self.support_rows) {
            let f = r.force(s.displacement, s.velocity);
            st.sum += f;
            st.sum2 += f * f;
            st.peak_abs = st.peak_abs.max(f.abs());
            st.n += 1;
        }
    }
}
