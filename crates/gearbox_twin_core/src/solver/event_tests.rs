//! Tests of the event-located stepper on a bouncing contact.

use super::*;

/// A mass `m` on a one-sided spring-damper contact at q = 0 (force `−(k q + c v)` while
/// `q > 0` and compressive, else none): free flight, contact, rebound, free flight.
struct Bouncer {
    k: f64,
    c: f64,
    m: f64,
    last_force: f64,
}

impl Bouncer {
    fn raw(&self, q: f64, v: f64) -> f64 {
        self.k * q + self.c * v
    }
}

impl SwitchedSystem for Bouncer {
    fn rhs(&mut self, _t: f64, q: &[f64], v: &[f64], a: &mut [f64]) {
        let f = if q[0] > 0.0 {
            self.raw(q[0], v[0]).max(0.0)
        } else {
            0.0
        };
        self.last_force = f;
        a[0] = -f / self.m;
    }
    fn rhs_frozen(&mut self, t: f64, q: &[f64], v: &[f64], a: &mut [f64], frozen: &[Mode]) {
        self.rhs(t, q, v, a);
        a[0] = if frozen[0] == 1 {
            -self.raw(q[0], v[0]) / self.m
        } else {
            0.0
        };
    }
    fn modes(&self, out: &mut [Mode]) {
        out[0] = (self.last_force > 0.0) as Mode;
    }
    fn switching(&mut self, _i: usize, mode: Mode, _t: f64, q: &[f64], v: &[f64]) -> (f64, Mode) {
        let g = q[0].min(self.raw(q[0], v[0]) / self.k);
        let natural = (g > 0.0) as Mode;
        (if mode == 1 { g } else { -g }, natural)
    }
}

/// [`Bouncer`] with the interface of the local correction: one element on the row
/// `r = [1]`, mobility `1/m`, clearance 0 on the drive side and none on the back side.
struct LocalBouncer(Bouncer);

impl SwitchedSystem for LocalBouncer {
    fn rhs(&mut self, t: f64, q: &[f64], v: &[f64], a: &mut [f64]) {
        self.0.rhs(t, q, v, a)
    }
    fn rhs_frozen(&mut self, t: f64, q: &[f64], v: &[f64], a: &mut [f64], frozen: &[Mode]) {
        self.0.rhs_frozen(t, q, v, a, frozen)
    }
    fn modes(&self, out: &mut [Mode]) {
        self.0.modes(out)
    }
    fn switching(&mut self, i: usize, mode: Mode, t: f64, q: &[f64], v: &[f64]) -> (f64, Mode) {
        self.0.switching(i, mode, t, q, v)
    }
    fn local_supported(&self) -> bool {
        true
    }
    fn element_projection(&self, _i: usize, x: &[f64]) -> f64 {
        x[0]
    }
    fn element_mobility(&self, _i: usize, _j: usize) -> f64 {
        1.0 / self.0.m
    }
    fn element_terms(&mut self, _i: usize, _tau: f64) -> ElementTerms {
        ElementTerms {
            k: self.0.k,
            e: 0.0,
            k_rate: 0.0,
            e_rate: 0.0,
            b_drive: 0.0,
            b_back: f64::INFINITY,
            c: self.0.c,
            k_mean: self.0.k,
        }
    }
    fn apply_element_impulse(&self, _i: usize, p1: f64, p2: f64, q: &mut [f64], v: &mut [f64]) {
        q[0] -= p2 / self.0.m;
        v[0] -= p1 / self.0.m;
    }
}

/// Analytical solution: flight from q0 < 0 at speed v0 > 0 reaches q = 0 at
/// t_c = −q0 / v0; in contact q̈ + 2ζω q̇ + ω² q = 0 from (0, v0), so
/// q = (v0/ω_d) e^{−ζωs} sin ω_d s; the force k q + c q̇ vanishes (the teeth let go) at
/// tan(ω_d s) = −2ζ ω_d / (ω (1 − 2ζ²)), then free flight at the exit speed.
struct Exact {
    t_contact: f64,
    t_release: f64,
    q_release: f64,
    v_release: f64,
}

fn exact(b: &Bouncer, q0: f64, v0: f64) -> Exact {
    let w = (b.k / b.m).sqrt();
    let z = b.c / (2.0 * (b.k * b.m).sqrt());
    let wd = w * (1.0 - z * z).sqrt();
    let s = (std::f64::consts::PI - (2.0 * z * wd / (w * (1.0 - 2.0 * z * z))).atan()) / wd;
    let e = (-z * w * s).exp();
    Exact {
        t_contact: -q0 / v0,
        t_release: -q0 / v0 + s,
        q_release: v0 / wd * e * (wd * s).sin(),
        v_release: v0 * e * ((wd * s).cos() - z * w / wd * (wd * s).sin()),
    }
}

/// Integrates to `t_end` with `steps` steps; returns (q, v, event times).
fn run(tab: Tableau, locate: bool, steps: usize, t_end: f64) -> (f64, f64, Vec<f64>) {
    let mut b = Bouncer {
        k: 1e6,
        c: 40.0,
        m: 1.0,
        last_force: 0.0,
    };
    run_system(&mut b, tab, locate, false, steps, t_end)
}

/// [`run`] on any form of the bouncer, the stages held on the start branches or not.
fn run_system<S: SwitchedSystem>(
    b: &mut S,
    tab: Tableau,
    locate: bool,
    held_stages: bool,
    steps: usize,
    t_end: f64,
) -> (f64, f64, Vec<f64>) {
    let h = t_end / steps as f64;
    let mut rk = EventRk::new(1, 1, tab);
    rk.locate = locate;
    rk.held_stages = held_stages;
    let (mut q, mut v, mut a) = (vec![-1.234e-4], vec![0.1], vec![0.0]);
    let mut modes = [0];
    b.rhs(0.0, &q, &v, &mut a);
    b.modes(&mut modes);
    let mut events = Vec::new();
    for k in 0..steps {
        let tau = k as f64 * h;
        let state = StepState {
            q: &mut q,
            v: &mut v,
            a: &mut a,
            modes: &mut modes,
        };
        rk.step(b, tau, h, tau + h, state);
        events.extend(rk.last_event_times());
    }
    (q[0], v[0], events)
}

#[test]
fn located_contact_events_match_the_analytical_impact_and_restore_fourth_order() {
    let b = Bouncer {
        k: 1e6,
        c: 40.0,
        m: 1.0,
        last_force: 0.0,
    };
    let (q0, v0) = (-1.234e-4, 0.1);
    let ex = exact(&b, q0, v0);
    let t_end = 5e-3; // contact 1.234 ms .. about 4.4 ms, then flight
    let q_exact = |t: f64| ex.q_release + ex.v_release * (t - ex.t_release);
    for tab in [RK4, MERSON] {
        let err = |locate: bool, steps: usize| {
            let (q, v, ev) = run(tab, locate, steps, t_end);
            ((q - q_exact(t_end)).abs(), (v - ex.v_release).abs(), ev)
        };
        // the step is not a divisor of the contact times, so a fixed step straddles both
        // Merson's errors at RK4's steps are at the event-time floor: coarser steps
        let n1 = if tab == MERSON { 60 } else { 170 };
        let (eq1, ev1, times) = err(true, n1);
        assert_eq!(times.len(), 2, "{times:?}");
        assert!((times[0] - ex.t_contact).abs() < 1e-9, "{times:?}");
        assert!(
            (times[1] - ex.t_release).abs() < 1e-8,
            "{times:?} vs {}",
            ex.t_release
        );
        let (eq2, ev2, _) = err(true, 2 * n1);
        // fourth order with location (≈ 16 per halving)
        let order_q = (eq1 / eq2).log2();
        assert!(order_q > 3.5, "order {order_q}: {eq1:e} {eq2:e}");
        // the velocity converges at fourth order down to the floor the located event
        // times set: the damping jump c v / m times the time tolerance
        let floor = b.c * v0.abs() / b.m * EVENT_TIME_TOLERANCE * t_end / n1 as f64;
        assert!(
            ev1 / ev2 > 8.0 || ev1.max(ev2) < floor,
            "{}: {ev1:e} {ev2:e} (floor {floor:e})",
            tab.name
        );
        // without location the impact costs the order (and a lot of accuracy)
        let (pq1, _, _) = err(false, n1);
        let (pq2, _, _) = err(false, 2 * n1);
        assert!((pq1 / pq2).log2() < 2.5, "{pq1:e} {pq2:e}");
        assert!(
            pq1 > 100.0 * eq1,
            "{}: plain {pq1:e} located {eq1:e}",
            tab.name
        );
    }
}

/// The local correction (the held step plus the contact force integrated through the
/// element's row, here the whole 1-DOF state) against the analytical impact of
/// [`exact`]: the located contact and release times, and fourth-order convergence of the
/// exit state, with the stages held or not, under both methods.
#[test]
fn local_correction_matches_the_analytical_impact() {
    let mk = || {
        LocalBouncer(Bouncer {
            k: 1e6,
            c: 40.0,
            m: 1.0,
            last_force: 0.0,
        })
    };
    let (q0, v0) = (-1.234e-4, 0.1);
    let ex = exact(&mk().0, q0, v0);
    let t_end = 5e-3;
    let q_exact = |t: f64| ex.q_release + ex.v_release * (t - ex.t_release);
    for tab in [RK4, MERSON] {
        for held in [false, true] {
            let n1 = 60;
            let run = |steps: usize| run_system(&mut mk(), tab, true, held, steps, t_end);
            let (q1, v1, times) = run(n1);
            assert_eq!(times.len(), 2, "{} {held}: {times:?}", tab.name);
            assert!((times[0] - ex.t_contact).abs() < 1e-9, "{times:?}");
            assert!(
                (times[1] - ex.t_release).abs() < 1e-8,
                "{times:?} vs {}",
                ex.t_release
            );
            let (q2, v2, _) = run(2 * n1);
            let (e1, e2) = ((q1 - q_exact(t_end)).abs(), (q2 - q_exact(t_end)).abs());
            assert!((e1 / e2).log2() > 3.5, "{} {held}: {e1:e} {e2:e}", tab.name);
            assert!(
                (v1 - ex.v_release).abs() < 1e-6 * v0,
                "{v1} vs {}",
                ex.v_release
            );
            assert!(
                (v2 - ex.v_release).abs() < 1e-7 * v0,
                "{v2} vs {}",
                ex.v_release
            );
            // the step without location loses the order and is less accurate
            let (p1, _, _) = run_system(&mut mk(), tab, false, held, n1, t_end);
            let (p2, _, _) = run_system(&mut mk(), tab, false, held, 2 * n1, t_end);
            let (ep1, ep2) = ((p1 - q_exact(t_end)).abs(), (p2 - q_exact(t_end)).abs());
            assert!(
                (ep1 / ep2).log2() < 2.5,
                "{} {held}: {ep1:e} {ep2:e}",
                tab.name
            );
            assert!(ep1 > 10.0 * e1, "{} {held}: {ep1:e} {e1:e}", tab.name);
        }
    }
}
