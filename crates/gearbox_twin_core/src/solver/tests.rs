//! Tests of the fixed-step methods and the reference integrator.

use super::*;

/// Harmonic oscillator q̈ = −ω² q: exact solution cos(ωt). The global error of both
/// fourth-order methods is O(h⁴).
#[test]
fn fixed_step_methods_are_fourth_order_on_the_harmonic_oscillator() {
    let w = 2.0 * std::f64::consts::PI * 10.0;
    let mut f = |_t: f64, q: &[f64], _v: &[f64], a: &mut [f64]| a[0] = -w * w * q[0];
    let mut errors = Vec::new();
    for tab in [RK4, MERSON] {
        let mut err = |steps: usize| {
            // end at 1.25 periods, where cos(ωt) = 0 and the phase error shows fully
            let h = 0.125 / steps as f64;
            let (mut q, mut v, mut a) = (vec![1.0], vec![0.0], vec![-w * w]);
            let mut rk = FixedRk::new(1, tab);
            for k in 0..steps {
                let (q0, v0) = (q.clone(), v.clone());
                let t = k as f64 * h;
                let span = StepSpan {
                    tau: t,
                    t_end: t + h,
                    h,
                };
                rk.step_into(&mut f, span, (&q0, &v0, &a), &mut q, &mut v);
                f(0.0, &q, &v, &mut a);
            }
            (q[0] - (w * 0.125).cos()).abs()
        };
        let (e1, e2) = (err(250), err(500));
        let order = (e1 / e2).log2();
        assert!(
            (order - 4.0).abs() < 0.2,
            "{}: observed order {order}",
            tab.name
        );
        errors.push(e1);
    }
    // the leading error of a linear mode: (ωh)⁵ (1/120 − r₅) per step, r₅ the z⁵
    // coefficient of the stability polynomial: 1/120 for RK4, 1/720 for Merson
    let ratio = errors[0] / errors[1];
    assert!((ratio - 6.0).abs() < 0.3, "RK4 / Merson error {ratio}");
}

/// Duffing oscillator q̈ = −q − q³ (nonlinear): Merson is fourth order there too.
/// Reference: the same system at 64 times the steps.
#[test]
fn merson_is_fourth_order_on_a_nonlinear_oscillator() {
    let mut f = |_t: f64, q: &[f64], _v: &[f64], a: &mut [f64]| a[0] = -q[0] - q[0].powi(3);
    let mut run = |steps: usize| {
        let h = 2.0 / steps as f64;
        let (mut q, mut v, mut a) = (vec![1.0], vec![0.0], vec![-2.0]);
        let mut rk = FixedRk::new(1, MERSON);
        for k in 0..steps {
            let (q0, v0) = (q.clone(), v.clone());
            let t = k as f64 * h;
            let span = StepSpan {
                tau: t,
                t_end: t + h,
                h,
            };
            rk.step_into(&mut f, span, (&q0, &v0, &a), &mut q, &mut v);
            f(0.0, &q, &v, &mut a);
        }
        q[0]
    };
    let exact = run(3200);
    let (e1, e2) = ((run(50) - exact).abs(), (run(100) - exact).abs());
    let order = (e1 / e2).log2();
    assert!((order - 4.0).abs() < 0.3, "observed order {order}");
}

/// The Butcher order conditions up to order 4 (Hairer, Nørsett & Wanner, Table II.2.2)
/// and the stability polynomial `R(z) = 1 + Σ z^(k+1) bᵀ A^k 1`: RK4's ends at z⁴/24,
/// Merson's has z⁵/144.
#[test]
fn tableaux_satisfy_the_fourth_order_conditions() {
    for tab in [RK4, MERSON] {
        let s = tab.stages;
        let (a, b, c) = (tab.a, tab.b, tab.c);
        let dot = |x: &[f64]| (0..s).map(|i| b[i] * x[i]).sum::<f64>();
        let mul = |x: &[f64]| -> Vec<f64> {
            (0..s)
                .map(|i| (0..i).map(|j| a[i][j] * x[j]).sum())
                .collect()
        };
        let one = vec![1.0; s];
        let cc: Vec<f64> = c[..s].to_vec();
        for (i, (row_sum, ci)) in mul(&one).iter().zip(&cc).enumerate() {
            assert!((row_sum - ci).abs() < 1e-15, "{}: row sum {i}", tab.name);
        }
        let c2: Vec<f64> = cc.iter().map(|x| x * x).collect();
        let c3: Vec<f64> = cc.iter().map(|x| x * x * x).collect();
        let ac = mul(&cc);
        let cac: Vec<f64> = cc.iter().zip(&ac).map(|(x, y)| x * y).collect();
        let conditions = [
            (dot(&one), 1.0),
            (dot(&cc), 0.5),
            (dot(&c2), 1.0 / 3.0),
            (dot(&ac), 1.0 / 6.0),
            (dot(&c3), 0.25),
            (dot(&cac), 0.125),
            (dot(&mul(&c2)), 1.0 / 12.0),
            (dot(&mul(&ac)), 1.0 / 24.0),
        ];
        for (k, (got, want)) in conditions.iter().enumerate() {
            assert!((got - want).abs() < 1e-15, "{}: condition {k}", tab.name);
        }
        let z5 = dot(&mul(&mul(&ac)));
        let expected = if tab == MERSON { 1.0 / 144.0 } else { 0.0 };
        assert!((z5 - expected).abs() < 1e-15, "{}: z⁵ {z5}", tab.name);
        // the stated imaginary-axis stability limit: |R(iy)| ≤ 1 just inside, > 1 outside
        let r = |y: f64| {
            let (mut re, mut im) = (1.0, 0.0);
            let coef = [1.0, 0.5, 1.0 / 6.0, 1.0 / 24.0, z5];
            let (mut pr, mut pi) = (1.0, 0.0);
            for k in coef {
                (pr, pi) = (-pi * y, pr * y);
                re += k * pr;
                im += k * pi;
            }
            (re * re + im * im).sqrt()
        };
        let lim = tab.imaginary_stability_limit;
        assert!(r(0.999 * lim) <= 1.0 + 1e-12, "{}", tab.name);
        assert!(r(1.002 * lim) > 1.0, "{}", tab.name);
    }
}

#[test]
fn dopri5_meets_its_tolerance_on_a_damped_oscillator() {
    // q̈ + 2ζω q̇ + ω² q = 0, q(0)=1, v(0)=0: closed form
    let (w, z) = (50.0f64, 0.05f64);
    let mut f =
        |_t: f64, q: &[f64], v: &[f64], a: &mut [f64]| a[0] = -2.0 * z * w * v[0] - w * w * q[0];
    let mut d = Dopri5::new(1, 1e-10, 1e-4);
    let (mut q, mut v) = (vec![1.0], vec![0.0]);
    d.integrate(&mut f, 0.0, 1.0, &mut q, &mut v).unwrap();
    let wd = w * (1.0 - z * z).sqrt();
    let exact = (-z * w).exp() * ((wd).cos() + z * w / wd * (wd).sin());
    assert!((q[0] - exact).abs() < 1e-8, "{} vs {}", q[0], exact);
    assert!(d.stats.accepted > 10);
}
