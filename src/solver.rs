//! Time integrators for second-order systems `q̈ = a(τ, q, q̇)`.
//!
//! *What* is integrated is a closure `f(τ, q, v, a_out)`; *how* is here:
//! - [`Rk4`]: classic fourth-order Runge–Kutta at a fixed step. Fixed cost per step (three new
//!   right-hand-side evaluations per step plus the one at the step end, which the caller needs
//!   anyway for its outputs and which is the next step's first stage). The production method.
//! - [`Dopri5`]: Dormand–Prince 5(4) with embedded error control and PI-free standard step
//!   size adaptation. The reference method, to check the production step.
//!
//! Neither allocates after construction.

/// Scratch buffers of the fixed-step RK4.
#[derive(Debug, Clone)]
pub struct Rk4 {
    qt: Vec<f64>,
    vt: Vec<f64>,
    k2a: Vec<f64>,
    k3a: Vec<f64>,
    k4a: Vec<f64>,
    k2v: Vec<f64>,
    k3v: Vec<f64>,
}

impl Rk4 {
    /// Buffers for `n` DOFs.
    pub fn new(n: usize) -> Self {
        let z = vec![0.0; n];
        Rk4 {
            qt: z.clone(),
            vt: z.clone(),
            k2a: z.clone(),
            k3a: z.clone(),
            k4a: z.clone(),
            k2v: z.clone(),
            k3v: z,
        }
    }

    /// One step of size `h` from `tau`: `a0` must hold `a(tau, q, v)` on entry. On return
    /// `q`, `v` are advanced; `a0` is NOT updated (the caller evaluates the end point).
    pub fn step<F>(&mut self, f: &mut F, tau: f64, h: f64, q: &mut [f64], v: &mut [f64], a0: &[f64])
    where
        F: FnMut(f64, &[f64], &[f64], &mut [f64]),
    {
        let n = q.len();
        let hh = 0.5 * h;
        // stage 2
        for i in 0..n {
            self.qt[i] = q[i] + hh * v[i];
            self.vt[i] = v[i] + hh * a0[i];
        }
        self.k2v.copy_from_slice(&self.vt);
        f(tau + hh, &self.qt, &self.vt, &mut self.k2a);
        // stage 3
        for i in 0..n {
            self.qt[i] = q[i] + hh * self.k2v[i];
            self.vt[i] = v[i] + hh * self.k2a[i];
        }
        self.k3v.copy_from_slice(&self.vt);
        f(tau + hh, &self.qt, &self.vt, &mut self.k3a);
        // stage 4
        for i in 0..n {
            self.qt[i] = q[i] + h * self.k3v[i];
            self.vt[i] = v[i] + h * self.k3a[i];
        }
        f(tau + h, &self.qt, &self.vt, &mut self.k4a);
        let h6 = h / 6.0;
        for i in 0..n {
            // k4v = vt
            q[i] += h6 * (v[i] + 2.0 * self.k2v[i] + 2.0 * self.k3v[i] + self.vt[i]);
            v[i] += h6 * (a0[i] + 2.0 * self.k2a[i] + 2.0 * self.k3a[i] + self.k4a[i]);
        }
    }
}

/// Statistics of an adaptive integration.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct AdaptiveStats {
    /// Accepted steps.
    pub accepted: u64,
    /// Rejected steps.
    pub rejected: u64,
}

/// Dormand–Prince 5(4) for `y = (q, v)`, `y' = (v, a)`.
#[derive(Debug, Clone)]
pub struct Dopri5 {
    /// Relative tolerance.
    pub rtol: f64,
    /// Absolute tolerance on displacements [m or rad].
    pub atol_q: f64,
    /// Absolute tolerance on velocities.
    pub atol_v: f64,
    /// Current step proposal.
    pub h: f64,
    /// Smallest step allowed before reporting failure.
    pub h_min: f64,
    k: [Vec<f64>; 7],
    kv: [Vec<f64>; 7],
    qt: Vec<f64>,
    vt: Vec<f64>,
    q5: Vec<f64>,
    v5: Vec<f64>,
    /// Counters.
    pub stats: AdaptiveStats,
}

const C: [f64; 7] = [0.0, 1.0 / 5.0, 3.0 / 10.0, 4.0 / 5.0, 8.0 / 9.0, 1.0, 1.0];
const A: [[f64; 6]; 7] = [
    [0.0; 6],
    [1.0 / 5.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    [3.0 / 40.0, 9.0 / 40.0, 0.0, 0.0, 0.0, 0.0],
    [44.0 / 45.0, -56.0 / 15.0, 32.0 / 9.0, 0.0, 0.0, 0.0],
    [
        19372.0 / 6561.0,
        -25360.0 / 2187.0,
        64448.0 / 6561.0,
        -212.0 / 729.0,
        0.0,
        0.0,
    ],
    [
        9017.0 / 3168.0,
        -355.0 / 33.0,
        46732.0 / 5247.0,
        49.0 / 176.0,
        -5103.0 / 18656.0,
        0.0,
    ],
    [
        35.0 / 384.0,
        0.0,
        500.0 / 1113.0,
        125.0 / 192.0,
        -2187.0 / 6784.0,
        11.0 / 84.0,
    ],
];
const B5: [f64; 7] = [
    35.0 / 384.0,
    0.0,
    500.0 / 1113.0,
    125.0 / 192.0,
    -2187.0 / 6784.0,
    11.0 / 84.0,
    0.0,
];
const B4: [f64; 7] = [
    5179.0 / 57600.0,
    0.0,
    7571.0 / 16695.0,
    393.0 / 640.0,
    -92097.0 / 339200.0,
    187.0 / 2100.0,
    1.0 / 40.0,
];

/// Error of the adaptive integrator.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
#[error("reference integrator step fell below {h_min:e} s at τ = {tau:e} s")]
pub struct StepTooSmall {
    /// Where.
    pub tau: f64,
    /// Minimum step.
    pub h_min: f64,
}

impl Dopri5 {
    /// Buffers for `n` DOFs.
    pub fn new(n: usize, rtol: f64, h0: f64) -> Self {
        let z = || vec![0.0; n];
        Dopri5 {
            rtol,
            atol_q: 1e-12,
            atol_v: 1e-9,
            h: h0,
            h_min: 1e-12,
            k: [z(), z(), z(), z(), z(), z(), z()],
            kv: [z(), z(), z(), z(), z(), z(), z()],
            qt: z(),
            vt: z(),
            q5: z(),
            v5: z(),
            stats: AdaptiveStats::default(),
        }
    }

    /// Integrates from `tau0` to `tau1` in place.
    pub fn integrate<F>(
        &mut self,
        f: &mut F,
        tau0: f64,
        tau1: f64,
        q: &mut [f64],
        v: &mut [f64],
    ) -> Result<(), StepTooSmall>
    where
        F: FnMut(f64, &[f64], &[f64], &mut [f64]),
    {
        let n = q.len();
        let mut tau = tau0;
        self.kv[0].copy_from_slice(v);
        f(tau, q, v, &mut self.k[0]);
        while tau < tau1 - 1e-15 * tau1.abs().max(1.0) {
            let h = self.h.min(tau1 - tau);
            for s in 1..7 {
                for i in 0..n {
                    let mut dq = 0.0;
                    let mut dv = 0.0;
                    for (j, a) in A[s][..s].iter().enumerate() {
                        dq += a * self.kv[j][i];
                        dv += a * self.k[j][i];
                    }
                    self.qt[i] = q[i] + h * dq;
                    self.vt[i] = v[i] + h * dv;
                }
                self.kv[s].copy_from_slice(&self.vt);
                let (head, tail) = self.k.split_at_mut(s);
                let _ = head;
                f(tau + C[s] * h, &self.qt, &self.vt, &mut tail[0]);
            }
            // 5th-order solution is the last stage point (FSAL)
            self.q5.copy_from_slice(&self.qt);
            self.v5.copy_from_slice(&self.vt);
            let mut err: f64 = 0.0;
            for i in 0..n {
                let mut eq = 0.0;
                let mut ev = 0.0;
                for s in 0..7 {
                    eq += (B5[s] - B4[s]) * self.kv[s][i];
                    ev += (B5[s] - B4[s]) * self.k[s][i];
                }
                let sq = self.atol_q + self.rtol * q[i].abs().max(self.q5[i].abs());
                let sv = self.atol_v + self.rtol * v[i].abs().max(self.v5[i].abs());
                err = err.max((h * eq / sq).abs()).max((h * ev / sv).abs());
            }
            if !err.is_finite() {
                err = 1e10;
            }
            if err <= 1.0 {
                tau += h;
                q.copy_from_slice(&self.q5);
                v.copy_from_slice(&self.v5);
                let (k0, k6) = self.k.split_at_mut(6);
                k0[0].copy_from_slice(&k6[0]);
                let (v0, v6) = self.kv.split_at_mut(6);
                v0[0].copy_from_slice(&v6[0]);
                self.stats.accepted += 1;
            } else {
                self.stats.rejected += 1;
            }
            let fac = if err == 0.0 {
                5.0
            } else {
                (0.9 * err.powf(-0.2)).clamp(0.2, 5.0)
            };
            self.h = h * fac;
            if self.h < self.h_min {
                return Err(StepTooSmall {
                    tau,
                    h_min: self.h_min,
                });
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Harmonic oscillator q̈ = −ω² q: exact solution cos(ωt). RK4 global error is O(h⁴).
    #[test]
    fn rk4_is_fourth_order_on_the_harmonic_oscillator() {
        let w = 2.0 * std::f64::consts::PI * 10.0;
        let mut f = |_t: f64, q: &[f64], _v: &[f64], a: &mut [f64]| a[0] = -w * w * q[0];
        let mut err = |steps: usize| {
            // end at 1.25 periods, where cos(ωt) = 0 and the phase error shows fully
            let h = 0.125 / steps as f64;
            let (mut q, mut v, mut a) = (vec![1.0], vec![0.0], vec![-w * w]);
            let mut rk = Rk4::new(1);
            for k in 0..steps {
                rk.step(&mut f, k as f64 * h, h, &mut q, &mut v, &a.clone());
                f(0.0, &q, &v, &mut a);
            }
            (q[0] - (w * 0.125).cos()).abs()
        };
        let (e1, e2) = (err(250), err(500));
        let order = (e1 / e2).log2();
        assert!((order - 4.0).abs() < 0.2, "observed order {order}");
    }

    #[test]
    fn dopri5_meets_its_tolerance_on_a_damped_oscillator() {
        // q̈ + 2ζω q̇ + ω² q = 0, q(0)=1, v(0)=0: closed form
        let (w, z) = (50.0f64, 0.05f64);
        let mut f = |_t: f64, q: &[f64], v: &[f64], a: &mut [f64]| {
            a[0] = -2.0 * z * w * v[0] - w * w * q[0]
        };
        let mut d = Dopri5::new(1, 1e-10, 1e-4);
        let (mut q, mut v) = (vec![1.0], vec![0.0]);
        d.integrate(&mut f, 0.0, 1.0, &mut q, &mut v).unwrap();
        let wd = w * (1.0 - z * z).sqrt();
        let exact = (-z * w).exp() * ((wd).cos() + z * w / wd * (wd).sin());
        assert!((q[0] - exact).abs() < 1e-8, "{} vs {}", q[0], exact);
        assert!(d.stats.accepted > 10);
    }
}
