//! One accelerometer channel: local housing modes, gain, anti-aliasing low-pass, noise,
//! bias and range clipping.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

use super::housing::Sdof;
use super::{AccelerometerConfig, Direction, HousingConfig};

/// A Butterworth low-pass as cascaded biquads (bilinear transform with pre-warping),
/// transposed direct form II. DC gain 1; starts in steady state on the first input.
#[derive(Debug, Clone, PartialEq)]
pub struct Butterworth {
    /// (b0, b1, b2, a1, a2) per section.
    coef: Vec<[f64; 5]>,
    z: Vec<[f64; 2]>,
    started: bool,
}

impl Butterworth {
    /// Order `order` (even) with −3 dB cut-off `fc` at sample rate `fs`.
    pub fn new(order: u32, fc: f64, fs: f64) -> Butterworth {
        let n = order as usize;
        let k = (std::f64::consts::PI * fc / fs).tan();
        let coef = (1..=n / 2)
            .map(|i| {
                let q = 1.0
                    / (2.0 * ((2 * i - 1) as f64 * std::f64::consts::PI / (2 * n) as f64).cos());
                let norm = 1.0 / (1.0 + k / q + k * k);
                let b0 = k * k * norm;
                [
                    b0,
                    2.0 * b0,
                    b0,
                    2.0 * (k * k - 1.0) * norm,
                    (1.0 - k / q + k * k) * norm,
                ]
            })
            .collect::<Vec<_>>();
        Butterworth {
            z: vec![[0.0; 2]; coef.len()],
            coef,
            started: false,
        }
    }

    /// Filters one sample.
    #[inline]
    pub fn process(&mut self, mut x: f64) -> f64 {
        if !self.started {
            for (c, z) in self.coef.iter().zip(self.z.iter_mut()) {
                z[1] = (c[2] - c[4]) * x;
                z[0] = (c[1] - c[3]) * x + z[1];
            }
            self.started = true;
        }
        for (c, z) in self.coef.iter().zip(self.z.iter_mut()) {
            let y = c[0] * x + z[0];
            z[0] = c[1] * x - c[3] * y + z[1];
            z[1] = c[2] * x - c[4] * y;
            x = y;
        }
        x
    }

    /// Back to the unstarted state.
    pub fn reset(&mut self) {
        self.started = false;
        self.z.iter_mut().for_each(|z| *z = [0.0; 2]);
    }
}

/// State of one accelerometer axis.
#[derive(Debug, Clone)]
pub struct AccelChannel {
    /// Position angle [rad].
    pub angle: f64,
    /// Mounting point (housing frame) [m].
    pub point: [f64; 3],
    /// Measuring axis (housing frame).
    pub dir: [f64; 3],
    modes: Vec<(Sdof, f64)>,
    filter: Option<Butterworth>,
    gain: f64,
    bias: f64,
    noise_sigma: f64,
    range: f64,
    seed: u64,
    stream: u64,
    rng: ChaCha8Rng,
}

impl AccelChannel {
    /// Channel of sensor `a` measuring along `d` (not triaxial).
    pub fn new(
        a: &AccelerometerConfig,
        d: Direction,
        h: &HousingConfig,
        fs: f64,
        seed: u64,
        stream: u64,
    ) -> AccelChannel {
        let phi = a.angle_deg.to_radians();
        let (s, c) = phi.sin_cos();
        let dir = match d {
            Direction::Radial => [c, s, 0.0],
            Direction::Tangential => [-s, c, 0.0],
            _ => [0.0, 0.0, 1.0],
        };
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        rng.set_stream(stream);
        AccelChannel {
            angle: phi,
            point: [h.sensor_radius_m * c, h.sensor_radius_m * s, a.axial_m],
            dir,
            modes: h
                .local_modes
                .iter()
                .map(|m| {
                    (
                        Sdof::new(m.frequency_hz, m.damping_ratio, fs),
                        1.0 / m.modal_mass_kg,
                    )
                })
                .collect(),
            filter: (a.cutoff_hz > 0.0).then(|| Butterworth::new(a.filter_order, a.cutoff_hz, fs)),
            gain: a.sensitivity,
            bias: a.bias_m_s2,
            // one-sided density ρ over 0..fs/2: variance ρ² fs/2
            noise_sigma: a.noise_density_m_s2_rthz * (0.5 * fs).sqrt(),
            range: a.range_m_s2,
            seed,
            stream,
            rng,
        }
    }

    /// Restarts filters, modes and the noise stream.
    pub fn reset(&mut self) {
        for (m, _) in self.modes.iter_mut() {
            m.reset();
        }
        if let Some(f) = self.filter.as_mut() {
            f.reset();
        }
        self.rng = ChaCha8Rng::seed_from_u64(self.seed);
        self.rng.set_stream(self.stream);
    }

    /// Output for a rigid-casing acceleration `rigid` [m/s²] and a path-weighted local force
    /// `local` [N] along the axis: `clip(LP(g (a_rigid + Σ q̈_mode)) + n + bias)`.
    #[inline]
    pub fn measure(&mut self, rigid: f64, local: f64) -> f64 {
        let mut a = rigid;
        for (m, inv_mass) in self.modes.iter_mut() {
            a += m.step(local * *inv_mass);
        }
        let mut y = self.gain * a;
        if let Some(f) = self.filter.as_mut() {
            y = f.process(y);
        }
        if self.noise_sigma > 0.0 {
            let n: f64 = StandardNormal.sample(&mut self.rng);
            y += self.noise_sigma * n;
        }
        (y + self.bias).clamp(-self.range, self.range)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn butterworth_is_3db_at_cutoff_and_unity_at_dc() {
        let fs = 51200.0;
        for order in [2, 4, 8] {
            let gain = |f: f64| {
                let mut b = Butterworth::new(order, 10000.0, fs);
                let n = 20000;
                let mut p = 0.0f64;
                for i in 0..n {
                    let y = b.process((std::f64::consts::TAU * f * i as f64 / fs).sin());
                    if i > n / 2 {
                        p = p.max(y.abs());
                    }
                }
                p
            };
            assert!((gain(10000.0) - 0.5f64.sqrt()).abs() < 0.01, "{order}");
            assert!((gain(100.0) - 1.0).abs() < 0.01);
        }
    }
}
