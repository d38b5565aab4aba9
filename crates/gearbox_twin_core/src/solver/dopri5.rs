//! Dormand–Prince 5(4), the adaptive reference integrator.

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
