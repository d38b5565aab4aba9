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

/// Runs `rk` on `sys` for `steps` steps of `h` from the state `(q, v)` (its accelerations
/// and branches evaluated first); leaves the end state in `q, v`.
fn integrate_from<S: SwitchedSystem>(
    rk: &mut EventRk,
    sys: &mut S,
    (q, v): (&mut Vec<f64>, &mut Vec<f64>),
    modes: &mut [Mode],
    steps: usize,
    h: f64,
) {
    let mut a = vec![0.0; q.len()];
    sys.rhs(0.0, q, v, &mut a);
    sys.modes(modes);
    for k in 0..steps {
        let tau = k as f64 * h;
        let state = StepState {
            q: &mut *q,
            v: &mut *v,
            a: &mut a,
            modes: &mut *modes,
        };
        rk.step(sys, tau, h, tau + h, state);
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

/// Two bouncers `A` and `C` (mass `m` each) that hit a free middle body `B` (mass `m`) from
/// both sides: element 0 between `A` and `B` (deflection `q_A − q_B`, row `[1, −1, 0]`),
/// element 1 between `B` and `C` (`q_B − q_C`, row `[0, 1, −1]`). They share `B`, so their
/// mobility is coupled (`W_01 = −1/m`), and with mirror-image starts they switch together.
struct Chain {
    k: f64,
    c: f64,
    m: f64,
    force: [f64; 2],
}

impl Chain {
    const ROWS: [[f64; 3]; 2] = [[1.0, -1.0, 0.0], [0.0, 1.0, -1.0]];

    fn dot(r: &[f64; 3], x: &[f64]) -> f64 {
        r.iter().zip(x).map(|(a, b)| a * b).sum()
    }

    fn raw(&self, i: usize, q: &[f64], v: &[f64]) -> f64 {
        self.k * Self::dot(&Self::ROWS[i], q) + self.c * Self::dot(&Self::ROWS[i], v)
    }

    fn apply(&self, f: [f64; 2], a: &mut [f64]) {
        for (x, ax) in a.iter_mut().enumerate() {
            *ax = -(Self::ROWS[0][x] * f[0] + Self::ROWS[1][x] * f[1]) / self.m;
        }
    }
}

impl SwitchedSystem for Chain {
    fn rhs(&mut self, _t: f64, q: &[f64], v: &[f64], a: &mut [f64]) {
        let mut f = [0.0; 2];
        for (i, fi) in f.iter_mut().enumerate() {
            if Self::dot(&Self::ROWS[i], q) > 0.0 {
                *fi = self.raw(i, q, v).max(0.0);
            }
        }
        self.force = f;
        self.apply(f, a);
    }
    fn rhs_frozen(&mut self, t: f64, q: &[f64], v: &[f64], a: &mut [f64], frozen: &[Mode]) {
        self.rhs(t, q, v, a);
        let mut f = [0.0; 2];
        for (i, fi) in f.iter_mut().enumerate() {
            if frozen[i] == 1 {
                *fi = self.raw(i, q, v);
            }
        }
        self.apply(f, a);
    }
    fn modes(&self, out: &mut [Mode]) {
        for (o, f) in out.iter_mut().zip(self.force) {
            *o = (f > 0.0) as Mode;
        }
    }
    fn switching(&mut self, i: usize, mode: Mode, _t: f64, q: &[f64], v: &[f64]) -> (f64, Mode) {
        let g = Self::dot(&Self::ROWS[i], q).min(self.raw(i, q, v) / self.k);
        (if mode == 1 { g } else { -g }, (g > 0.0) as Mode)
    }
    fn local_supported(&self) -> bool {
        true
    }
    fn element_projection(&self, i: usize, x: &[f64]) -> f64 {
        Self::dot(&Self::ROWS[i], x)
    }
    fn element_mobility(&self, i: usize, j: usize) -> f64 {
        Self::dot(&Self::ROWS[i], &Self::ROWS[j]) / self.m
    }
    fn element_terms(&mut self, _i: usize, _tau: f64) -> ElementTerms {
        ElementTerms {
            k: self.k,
            e: 0.0,
            k_rate: 0.0,
            e_rate: 0.0,
            b_drive: 0.0,
            b_back: f64::INFINITY,
            c: self.c,
            k_mean: self.k,
        }
    }
    fn apply_element_impulse(&self, i: usize, p1: f64, p2: f64, q: &mut [f64], v: &mut [f64]) {
        for x in 0..3 {
            q[x] -= Self::ROWS[i][x] * p2 / self.m;
            v[x] -= Self::ROWS[i][x] * p1 / self.m;
        }
    }
}

/// The local correction of two coupled elements that switch in the same steps (both sides
/// of the [`Chain`] hit the middle body at once), against the analytical solution: by
/// symmetry `B` stays at rest, so each side is a [`Bouncer`] against a fixed wall
/// ([`exact`] with the mass `m`). All of a step's switching elements are integrated as one
/// group: corrected separately, each side would see `B` recoil freely within the event
/// steps (effective mass `m / 2` instead of `m`); with only one of them in the group the
/// test fails.
#[test]
fn coupled_elements_switching_together_are_corrected_as_one_group() {
    let (k, c, m) = (1e6, 40.0, 1.0);
    let (q0, v0) = (-1.234e-4, 0.1);
    let ex = exact(
        &Bouncer {
            k,
            c,
            m,
            last_force: 0.0,
        },
        q0,
        v0,
    );
    let t_end = 5e-3;
    let q_exact = ex.q_release + ex.v_release * (t_end - ex.t_release);
    let run = |tab: Tableau, steps: usize| {
        let mut sys = Chain {
            k,
            c,
            m,
            force: [0.0; 2],
        };
        let h = t_end / steps as f64;
        let mut rk = EventRk::new(3, 2, tab);
        rk.held_stages = true;
        let (mut q, mut v) = (vec![q0, 0.0, -q0], vec![v0, 0.0, -v0]);
        let mut modes = [0; 2];
        integrate_from(&mut rk, &mut sys, (&mut q, &mut v), &mut modes, steps, h);
        assert_eq!(rk.stats.full_resteps, 0, "{:?}", rk.stats);
        assert!(rk.stats.local_corrections >= 2, "{:?}", rk.stats);
        (q, v)
    };
    for tab in [RK4, MERSON] {
        let n1 = 60;
        let (qa, va) = run(tab, n1);
        let (qb, vb) = run(tab, 2 * n1);
        // the middle body stays at rest and the sides stay mirror images
        for (q, v) in [(&qa, &va), (&qb, &vb)] {
            assert!(q[1].abs() < 1e-12 && v[1].abs() < 1e-9, "{q:?} {v:?}");
            assert!((q[0] + q[2]).abs() < 1e-12, "{q:?}");
        }
        let (e1, e2) = ((qa[0] - q_exact).abs(), (qb[0] - q_exact).abs());
        assert!((e1 / e2).log2() > 3.5, "{}: {e1:e} {e2:e}", tab.name);
        assert!(
            (va[0] - ex.v_release).abs() < 1e-6 * v0,
            "{}: {} vs {}",
            tab.name,
            va[0],
            ex.v_release
        );
    }
}

/// Body A (mass `m_a`, DOF 0) hits a one-sided spring-damper contact at `q_a = 0` and is tied
/// to body B (mass `m_b`, DOF 1) by a spring `k_c`: the contact is the element (row
/// `[1, 0]`), the spring is "the rest of the system" the local correction's impulses act
/// through.
struct TwoBody {
    contact: Bouncer,
    m_b: f64,
    k_c: f64,
}

impl TwoBody {
    fn accelerations(&mut self, q: &[f64], v: &[f64], a: &mut [f64], force: f64) {
        let spring = self.k_c * (q[0] - q[1]);
        a[0] = (-force - spring) / self.contact.m;
        a[1] = spring / self.m_b;
        let _ = v;
    }
}

impl SwitchedSystem for TwoBody {
    fn rhs(&mut self, _t: f64, q: &[f64], v: &[f64], a: &mut [f64]) {
        let f = if q[0] > 0.0 {
            self.contact.raw(q[0], v[0]).max(0.0)
        } else {
            0.0
        };
        self.contact.last_force = f;
        self.accelerations(q, v, a, f);
    }
    fn rhs_frozen(&mut self, t: f64, q: &[f64], v: &[f64], a: &mut [f64], frozen: &[Mode]) {
        self.rhs(t, q, v, a);
        let f = if frozen[0] == 1 {
            self.contact.raw(q[0], v[0])
        } else {
            0.0
        };
        self.accelerations(q, v, a, f);
    }
    fn modes(&self, out: &mut [Mode]) {
        self.contact.modes(out)
    }
    fn switching(&mut self, i: usize, mode: Mode, t: f64, q: &[f64], v: &[f64]) -> (f64, Mode) {
        self.contact.switching(i, mode, t, q, v)
    }
    fn local_supported(&self) -> bool {
        true
    }
    fn element_projection(&self, _i: usize, x: &[f64]) -> f64 {
        x[0]
    }
    fn element_mobility(&self, _i: usize, _j: usize) -> f64 {
        1.0 / self.contact.m
    }
    fn element_terms(&mut self, _i: usize, _tau: f64) -> ElementTerms {
        ElementTerms {
            k: self.contact.k,
            e: 0.0,
            k_rate: 0.0,
            e_rate: 0.0,
            b_drive: 0.0,
            b_back: f64::INFINITY,
            c: self.contact.c,
            k_mean: self.contact.k,
        }
    }
    fn apply_element_impulse(&self, _i: usize, p1: f64, p2: f64, q: &mut [f64], v: &mut [f64]) {
        q[0] -= p2 / self.contact.m;
        v[0] -= p1 / self.contact.m;
    }
}

/// [`TwoBody`] from A approaching the contact with B in step, over `t_end` in `steps` RK4
/// steps with the stages held (every step with an event corrected locally, or, with
/// `local` false, redone on the full state); `rest` switches the rest's response on.
fn two_body_run(steps: usize, local: bool, rest: bool, t_end: f64) -> [f64; 4] {
    let mut sys = TwoBody {
        contact: Bouncer {
            k: 1e6,
            c: 40.0,
            m: 1.0,
            last_force: 0.0,
        },
        m_b: 2.0,
        k_c: 1e6,
    };
    let h = t_end / steps as f64;
    let mut rk = EventRk::new(2, 1, RK4);
    rk.held_stages = true;
    rk.local = local;
    rk.rest_response = rest;
    let (mut q, mut v) = (vec![-1.234e-4, 0.0], vec![0.1, 0.1]);
    let mut modes = [0];
    integrate_from(&mut rk, &mut sys, (&mut q, &mut v), &mut modes, steps, h);
    [q[0], q[1], v[0], v[1]]
}

/// The local correction's impulses move the element's bodies, and the rest of the system
/// (here the spring to body B, whose frequency is the contact's) responds within the step:
/// `z = −[U P2 + J(U P4, U P3)]` (docs/solver.md, *The rest's response*). The check is the
/// full re-step at the same steps (every event step redone on the full state with the events
/// located, exact but for the method's own truncation, which both share): without the term
/// body B's exit state differs from it by `(ω_c τ)²/12` of the correction per corrected step,
/// with it by the next order.
#[test]
fn the_rest_of_the_system_responds_to_the_local_correction() {
    let t_end = 5e-3;
    for steps in [30, 60] {
        let full = two_body_run(steps, false, false, t_end);
        // body B's position [m] and velocity [m/s], scaled to the motion (0.1 mm, 0.1 m/s)
        let off = |s: [f64; 4]| {
            ((s[1] - full[1]) / 1e-4)
                .abs()
                .max(((s[3] - full[3]) / 0.1).abs())
        };
        let without = off(two_body_run(steps, true, false, t_end));
        let with = off(two_body_run(steps, true, true, t_end));
        assert!(
            without > 1e-7,
            "{steps}: the case exercises the coupling: {without:e}"
        );
        assert!(
            with < without / 20.0,
            "{steps}: with {with:e} against without {without:e}"
        );
    }
}

/// A free mass whose element's deflection is `q + e(t)` with `e(t) = A sin(π t / T)`: from
/// `q = −A/2` at rest it is in contact only for `t ∈ (T/6, 5T/6)`, and the contact is soft
/// enough to leave the motion nearly free.
struct Grazer {
    a: f64,
    period: f64,
    k: f64,
    force: f64,
}

impl Grazer {
    fn delta(&self, t: f64, q: f64) -> f64 {
        q + self.a * (std::f64::consts::PI * t / self.period).sin()
    }
}

impl SwitchedSystem for Grazer {
    fn rhs(&mut self, t: f64, q: &[f64], _v: &[f64], a: &mut [f64]) {
        self.force = (self.k * self.delta(t, q[0])).max(0.0);
        a[0] = -self.force;
    }
    fn rhs_frozen(&mut self, t: f64, q: &[f64], v: &[f64], a: &mut [f64], frozen: &[Mode]) {
        self.rhs(t, q, v, a);
        a[0] = if frozen[0] == 1 {
            -self.k * self.delta(t, q[0])
        } else {
            0.0
        };
    }
    fn modes(&self, out: &mut [Mode]) {
        out[0] = (self.force > 0.0) as Mode;
    }
    fn switching(&mut self, _i: usize, mode: Mode, t: f64, q: &[f64], _v: &[f64]) -> (f64, Mode) {
        let g = self.delta(t, q[0]);
        (if mode == 1 { g } else { -g }, (g > 0.0) as Mode)
    }
}

#[test]
fn a_contact_pulse_inside_one_step_is_an_event() {
    // one Kutta–Merson step over the whole pulse: the stages at T/3 and T/2 are in contact,
    // the ends are not; before every stage was watched, the step counted no event and its
    // stages took the contact force unlocated (docs/solver.md, *A contact pulse inside one
    // step*)
    let h = 1.0;
    let mut sys = Grazer {
        a: 1e-6,
        period: h,
        k: 1.0,
        force: 0.0,
    };
    let (mut q, mut v, mut a) = (vec![-0.5e-6], vec![0.0], vec![0.0]);
    let mut modes = vec![0];
    sys.rhs(0.0, &q, &v, &mut a);
    sys.modes(&mut modes);
    assert_eq!(modes, [0], "apart at the start");
    let mut rk = EventRk::new(1, 1, MERSON);
    let state = StepState {
        q: &mut q,
        v: &mut v,
        a: &mut a,
        modes: &mut modes,
    };
    rk.step(&mut sys, 0.0, h, h, state);
    assert_eq!(modes, [0], "apart at the end");
    assert_eq!(rk.stats.steps_with_events, 1, "{:?}", rk.stats);
    // without location nothing is watched
    let mut plain = EventRk::new(1, 1, MERSON);
    plain.locate = false;
    let (mut q, mut v) = (vec![-0.5e-6], vec![0.0]);
    let mut modes = vec![0];
    sys.rhs(0.0, &q, &v, &mut a);
    let state = StepState {
        q: &mut q,
        v: &mut v,
        a: &mut a,
        modes: &mut modes,
    };
    plain.step(&mut sys, 0.0, h, h, state);
    assert_eq!(plain.stats.steps_with_events, 0);
}
