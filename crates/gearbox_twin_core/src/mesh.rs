//! Gear mesh excitation: time-varying stiffness and transmission error as Fourier series of
//! the mesh angle, the backlash dead zone and the contact state.
//!
//! The mesh angle Φ advances by 2π per tooth pair passing the pitch point (Φ = Z_s (θ_s − θ_c)
//! for the nominal kinematics). A series term is `a_j sin(jΦ + φ_j)`; each mesh has its own
//! constant phase offset γ (planet position, sun–ring phase, helix half), folded into the
//! per-mesh coefficients at model build time so that the step only multiplies.

use crate::config::Harmonic;

/// Contact state of a mesh.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize)]
#[repr(u8)]
pub enum ContactState {
    /// |δ| ≤ b: the teeth are apart.
    #[default]
    Separated = 0,
    /// δ > b: contact on the working flank.
    Drive = 1,
    /// δ < −b: contact on the back flank.
    Back = 2,
}

/// The contact states as bytes (their `repr(u8)` discriminants), for a comparison of many at
/// once.
pub fn contact_bytes(states: &[ContactState]) -> &[u8] {
    // SAFETY: `ContactState` is `repr(u8)` with discriminants 0-2, so it has the size and
    // alignment of `u8` and every value is a valid `u8`; the slice keeps the borrow.
    unsafe { std::slice::from_raw_parts(states.as_ptr().cast::<u8>(), states.len()) }
}

/// The paper's dead-zone function (Eq. 8/16): `g(δ) = δ − b` for δ > b, `0` for |δ| ≤ b,
/// `δ + b` for δ < −b. Returns the elastic deflection and the contact state.
#[inline]
pub fn backlash(delta: f64, b: f64) -> (f64, ContactState) {
    if delta > b {
        (delta - b, ContactState::Drive)
    } else if delta < -b {
        (delta + b, ContactState::Back)
    } else {
        (0.0, ContactState::Separated)
    }
}

/// Maximum number of harmonics kept per series.
pub const MAX_HARMONICS: usize = 20;

/// A Fourier series in the mesh angle with the mesh's constant phase folded in:
/// `f(Φ) = Σ_j A_j sin(jΦ) + B_j cos(jΦ)`, where `A_j = a_j cos(φ_j + jγ)` and
/// `B_j = a_j sin(φ_j + jγ)`.
#[derive(Debug, Clone, PartialEq)]
pub struct PhasedSeries {
    /// Highest order present (0 = empty series).
    pub max_order: usize,
    /// Sine coefficients by order (index 0 unused).
    pub sin_coef: [f64; MAX_HARMONICS + 1],
    /// Cosine coefficients by order (index 0 unused).
    pub cos_coef: [f64; MAX_HARMONICS + 1],
}

impl PhasedSeries {
    /// Builds the series of `harmonics` (amplitudes scaled by `scale`) for a mesh whose angle
    /// is `Φ + gamma`.
    pub fn new(harmonics: &[Harmonic], scale: f64, gamma: f64) -> Self {
        let mut s = PhasedSeries {
            max_order: 0,
            sin_coef: [0.0; MAX_HARMONICS + 1],
            cos_coef: [0.0; MAX_HARMONICS + 1],
        };
        for h in harmonics {
            let j = h.order as usize;
            let ph = h.phase_deg.to_radians() + j as f64 * gamma;
            s.sin_coef[j] += scale * h.amplitude * ph.cos();
            s.cos_coef[j] += scale * h.amplitude * ph.sin();
            s.max_order = s.max_order.max(j);
        }
        s
    }

    /// Evaluates with precomputed `(sin jΦ, cos jΦ)` for j = 1..=max_order.
    #[inline]
    pub fn eval(&self, basis: &HarmonicBasis) -> f64 {
        let m = self.max_order.min(MAX_HARMONICS);
        let mut acc = 0.0;
        for ((a, b), (s, c)) in self.sin_coef[1..=m]
            .iter()
            .zip(&self.cos_coef[1..=m])
            .zip(basis.sin[1..=m].iter().zip(&basis.cos[1..=m]))
        {
            acc += a * s + b * c;
        }
        acc
    }

    /// Derivative with respect to Φ, with the same basis.
    #[inline]
    pub fn eval_derivative(&self, basis: &HarmonicBasis) -> f64 {
        let mut acc = 0.0;
        for j in 1..=self.max_order {
            acc += j as f64 * (self.sin_coef[j] * basis.cos[j] - self.cos_coef[j] * basis.sin[j]);
        }
        acc
    }
}

/// `sin(jΦ)`, `cos(jΦ)` for j = 0..=order, computed with one `sin_cos` and the angle-addition
/// recurrence.
#[derive(Debug, Clone, PartialEq)]
pub struct HarmonicBasis {
    /// sin(jΦ).
    pub sin: [f64; MAX_HARMONICS + 1],
    /// cos(jΦ).
    pub cos: [f64; MAX_HARMONICS + 1],
}

impl HarmonicBasis {
    /// Basis at angle `phi` up to `order`.
    #[inline]
    pub fn new(phi: f64, order: usize) -> Self {
        let mut b = HarmonicBasis {
            sin: [0.0; MAX_HARMONICS + 1],
            cos: [0.0; MAX_HARMONICS + 1],
        };
        b.set(phi, order);
        b
    }

    /// Recomputes in place.
    #[inline]
    pub fn set(&mut self, phi: f64, order: usize) {
        let (s1, c1) = phi.sin_cos();
        self.set_sin_cos(s1, c1, order);
    }

    /// Recomputes in place from `sin Φ`, `cos Φ` given (e.g. by angle addition).
    #[inline]
    pub fn set_sin_cos(&mut self, s1: f64, c1: f64, order: usize) {
        self.sin[0] = 0.0;
        self.cos[0] = 1.0;
        for j in 1..=order.min(MAX_HARMONICS) {
            self.sin[j] = self.sin[j - 1] * c1 + self.cos[j - 1] * s1;
            self.cos[j] = self.cos[j - 1] * c1 - self.sin[j - 1] * s1;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dead_zone_matches_paper_eq_8() {
        let b = 1e-4;
        assert_eq!(backlash(3e-4, b), (3e-4 - b, ContactState::Drive));
        assert_eq!(backlash(-3e-4, b), (-3e-4 + b, ContactState::Back));
        assert_eq!(backlash(5e-5, b), (0.0, ContactState::Separated));
        assert_eq!(backlash(-1e-4, b), (0.0, ContactState::Separated));
        // zero backlash: linear spring
        assert_eq!(backlash(-2e-6, 0.0).0, -2e-6);
    }

    #[test]
    fn phased_series_equals_direct_evaluation() {
        let h = vec![
            Harmonic {
                order: 1,
                amplitude: 0.1,
                phase_deg: 30.0,
            },
            Harmonic {
                order: 3,
                amplitude: 0.02,
                phase_deg: -45.0,
            },
        ];
        let gamma = 1.234;
        let s = PhasedSeries::new(&h, 2.0, gamma);
        for phi in [0.0, 0.7, 3.0, 100.3] {
            let basis = HarmonicBasis::new(phi, 3);
            let direct: f64 = h
                .iter()
                .map(|h| {
                    2.0 * h.amplitude
                        * (h.order as f64 * (phi + gamma) + h.phase_deg.to_radians()).sin()
                })
                .sum();
            assert!((s.eval(&basis) - direct).abs() < 1e-12);
            let d: f64 = h
                .iter()
                .map(|h| {
                    2.0 * h.amplitude
                        * h.order as f64
                        * (h.order as f64 * (phi + gamma) + h.phase_deg.to_radians()).cos()
                })
                .sum();
            assert!((s.eval_derivative(&basis) - d).abs() < 1e-12);
        }
    }
}
