//! The fixed-step explicit Runge–Kutta stepper ([`FixedRk`]).

use super::{MAX_STAGES, Tableau};

/// The times of one step of [`FixedRk::step_into`]: from `tau` to `t_end`, of size `h`
/// (`t_end` is `tau + h` to round-off, on the caller's time grid).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepSpan {
    /// Start time.
    pub tau: f64,
    /// End time (where the stages with `c_i = 1` are evaluated).
    pub t_end: f64,
    /// Step size.
    pub h: f64,
}

/// Scratch buffers of a fixed-step explicit Runge–Kutta method ([`Tableau`]).
#[derive(Debug, Clone)]
pub struct FixedRk {
    tableau: Tableau,
    qt: Vec<f64>,
    /// Stage velocities `V_i` (stage `i` at `i n`, from stage 2).
    sv: Vec<f64>,
    /// Stage accelerations `A_i`.
    sa: Vec<f64>,
}

impl FixedRk {
    /// Buffers for `n` DOFs.
    pub fn new(n: usize, tableau: Tableau) -> Self {
        assert!(
            (1..=MAX_STAGES).contains(&tableau.stages),
            "1 to {MAX_STAGES} stages"
        );
        FixedRk {
            tableau,
            qt: vec![0.0; n],
            sv: vec![0.0; n * tableau.stages],
            sa: vec![0.0; n * tableau.stages],
        }
    }

    /// The method.
    pub fn tableau(&self) -> &Tableau {
        &self.tableau
    }

    /// One step `span` (of size `h` from `tau`) from `start = (q0, v0, a0)` (with `a0` the
    /// right-hand side there) into `q`, `v`. Stage `i` is evaluated at `tau + c_i h`, or at
    /// `t_end` (the caller's time grid) where `c_i = 1`. No allocation.
    pub fn step_into<F>(
        &mut self,
        f: &mut F,
        span: StepSpan,
        start: (&[f64], &[f64], &[f64]),
        q: &mut [f64],
        v: &mut [f64],
    ) where
        F: FnMut(f64, &[f64], &[f64], &mut [f64]),
    {
        let StepSpan { tau, t_end, h } = span;
        let (q0, v0, a0) = start;
        let n = q0.len();
        let tab = self.tableau;
        for i in 1..tab.stages {
            // Q_i = q0 + h Σ a_ij V_j, V_i = v0 + h Σ a_ij A_j (V_1 = v0, A_1 = a0), one pass
            // each; V_i goes straight into its stage slot
            let (sv_done, sv_rest) = self.sv.split_at_mut(i * n);
            let (sa_done, sa_rest) = self.sa.split_at_mut(i * n);
            let (tq, tv, m) = stage_terms(h, &tab.a[i][..i], (v0, a0), (sv_done, sa_done), n);
            let vi = &mut sv_rest[..n];
            combine(&mut self.qt, q0, &tq[..m]);
            combine(vi, v0, &tv[..m]);
            let t = if tab.c[i] == 1.0 {
                t_end
            } else {
                tau + tab.c[i] * h
            };
            f(t, &self.qt, vi, &mut sa_rest[..n]);
        }
        let (tq, tv, m) = stage_terms(h, &tab.b[..tab.stages], (v0, a0), (&self.sv, &self.sa), n);
        combine(q, q0, &tq[..m]);
        combine(v, v0, &tv[..m]);
    }
}

/// Weighted stage terms of [`combine`]: up to [`MAX_STAGES`] pairs `(h w, x)`.
type StageTerms<'a> = [(f64, &'a [f64]); MAX_STAGES];

/// The nonzero `h w_j` of `weights` (one per stage, from stage 1) with stage `j`'s velocity
/// and acceleration, as the terms of [`combine`] for the positions and the velocities, and
/// their count. Stage 1 is `first = (v0, a0)`; stage `j ≥ 2` is at `j n` in `stored`.
#[inline(always)]
fn stage_terms<'a>(
    h: f64,
    weights: &[f64],
    first: (&'a [f64], &'a [f64]),
    stored: (&'a [f64], &'a [f64]),
    n: usize,
) -> (StageTerms<'a>, StageTerms<'a>, usize) {
    let empty: &[f64] = &[];
    let (mut tq, mut tv) = ([(0.0, empty); MAX_STAGES], [(0.0, empty); MAX_STAGES]);
    let mut m = 0;
    for (j, &wj) in weights.iter().enumerate() {
        let w = h * wj;
        if w != 0.0 {
            let (vj, aj) = if j == 0 {
                first
            } else {
                (&stored.0[j * n..(j + 1) * n], &stored.1[j * n..(j + 1) * n])
            };
            tq[m] = (w, vj);
            tv[m] = (w, aj);
            m += 1;
        }
    }
    (tq, tv, m)
}

/// `out = base + Σ w_j x_j` (summed left to right) in one pass over the vectors.
#[inline(always)]
fn combine(out: &mut [f64], base: &[f64], terms: &[(f64, &[f64])]) {
    match *terms {
        [] => out.copy_from_slice(base),
        [(w0, x0)] => {
            for ((o, b), a) in out.iter_mut().zip(base).zip(x0) {
                *o = b + w0 * a;
            }
        }
        [(w0, x0), (w1, x1)] => {
            for (((o, b), a), c) in out.iter_mut().zip(base).zip(x0).zip(x1) {
                *o = b + w0 * a + w1 * c;
            }
        }
        [(w0, x0), (w1, x1), (w2, x2)] => {
            for ((((o, b), a), c), d) in out.iter_mut().zip(base).zip(x0).zip(x1).zip(x2) {
                *o = b + w0 * a + w1 * c + w2 * d;
            }
        }
        _ => {
            out.copy_from_slice(base);
            for &(w, x) in terms {
                axpy(w, x, out);
            }
        }
    }
}

/// `y += w x`.
#[inline(always)]
fn axpy(w: f64, x: &[f64], y: &mut [f64]) {
    for (yi, xi) in y.iter_mut().zip(x) {
        *yi += w * xi;
    }
}
