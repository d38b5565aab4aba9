//! The fixed-step stepper with located branch changes ([`EventRk`]).

use super::local::Group;
use super::root::illinois;
use super::{FixedRk, Mode, StepSpan, SwitchedSystem, Tableau};

/// Largest number of located events (splits) in one step; past it the rest of the step
/// is integrated as without event location.
pub const MAX_SPLITS_PER_STEP: usize = 8;
/// Switching times are located to this fraction of the (sub)step.
pub const EVENT_TIME_TOLERANCE: f64 = 1e-5;
/// Elements switching within this fraction of the (sub)step after the earliest switch
/// (the two helix halves of a planet, say) switch together with it.
pub const SIMULTANEOUS_EVENT_FRACTION: f64 = 1e-4;

/// Counters of [`EventRk`].
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct EventStats {
    /// Steps taken.
    pub steps: u64,
    /// Steps in which a branch change was detected (and located).
    pub steps_with_events: u64,
    /// Located switching times (a simultaneous switch of several elements counts once).
    pub splits: u64,
    /// Element switches applied at located times.
    pub switches: u64,
    /// Steps that hit [`MAX_SPLITS_PER_STEP`] (or the local correction's split limit).
    pub exhausted: u64,
    /// Right-hand-side evaluations spent on event handling (beyond the plain step's).
    pub extra_rhs: u64,
    /// Steps with events corrected locally through the switching elements' rows.
    pub local_corrections: u64,
    /// Elements integrated in those corrections (switching ones and coupled neighbours).
    pub local_elements: u64,
    /// Steps with events redone on the full state (the local correction not applicable).
    pub full_resteps: u64,
    /// Elements whose natural branch at the end of a locally corrected step differs from
    /// the branch the correction left them on: a switch caused by the correction in an
    /// element that the held step did not see switch (not located).
    pub unseen_switches: u64,
    /// Samples taken again from their start at the rattle refinement: the first contact
    /// event after a quiet stretch (counted by the simulation on the stepper that takes the
    /// sample again, not by the stepper itself).
    pub redone_samples: u64,
}

impl EventStats {
    /// The counts of `self` and `other` added.
    pub fn merged(&self, other: &EventStats) -> EventStats {
        EventStats {
            steps: self.steps + other.steps,
            steps_with_events: self.steps_with_events + other.steps_with_events,
            splits: self.splits + other.splits,
            switches: self.switches + other.switches,
            exhausted: self.exhausted + other.exhausted,
            extra_rhs: self.extra_rhs + other.extra_rhs,
            local_corrections: self.local_corrections + other.local_corrections,
            local_elements: self.local_elements + other.local_elements,
            full_resteps: self.full_resteps + other.full_resteps,
            unseen_switches: self.unseen_switches + other.unseen_switches,
            redone_samples: self.redone_samples + other.redone_samples,
        }
    }
}

/// The state one [`EventRk::step`] advances: displacements, velocities, the accelerations
/// at the step start (at its end on return) and the natural contact branch of every element.
pub struct StepState<'a> {
    /// Displacements.
    pub q: &'a mut Vec<f64>,
    /// Velocities.
    pub v: &'a mut Vec<f64>,
    /// Accelerations.
    pub a: &'a mut Vec<f64>,
    /// Natural branch of every element.
    pub modes: &'a mut [Mode],
}

/// A fixed-step explicit Runge–Kutta method ([`FixedRk`]) with location of branch changes
/// of a [`SwitchedSystem`].
///
/// Each step is first taken exactly as [`FixedRk::step_into`] does, followed by the natural end
/// evaluation (which the caller needs anyway). When no element's branch differs between the
/// step's start and end, that is the result: the trajectory is the plain fixed-step one, bit for
/// bit. While [`EventRk::held_stages`] is set (the caller sets it while the elements rattle)
/// the stages are evaluated on the start branches instead, with the natural branch of every
/// element watched at every stage (equal to the plain step, bit for bit, when nothing
/// switches), so a change costs no wasted step.
///
/// A step with a branch change is handled in one of two ways (docs/solver.md):
/// - **local correction** ([`EventRk::local`], where [`SwitchedSystem::local_supported`]):
///   the step on the start branches stands for the whole state, and the effect of the force
///   changes of the switching elements (and their coupled neighbours in contact) is
///   integrated in the few coordinates of their rows: the impulses `P1 = ∫ΔF`, `P2 = ∫P1`
///   obey `P1' = ΔF(t, δ_held(t) − W P2, r·q̇_held(t) − W P1)` (`W` the elements' mobility,
///   `δ_held` the cubic Hermite of the held step's row projections), integrated by
///   [`LOCAL_SUBSTEPS`] RK4 sub-steps with the switches located; the state then receives
///   `q −= M⁻¹ Rᵀ P2`, `v −= M⁻¹ Rᵀ P1` and, with [`EventRk::rest_response`], the response
///   of the rest of the system to the next order, `q += J(−M⁻¹Rᵀ P4, −M⁻¹Rᵀ P3)`,
///   `v += J(−M⁻¹Rᵀ P3, −M⁻¹Rᵀ P2)` ([`SwitchedSystem::linear_response`]). Cost: one
///   right-hand side (the natural end evaluation), two Jacobian products and scalar work
///   per switching element;
/// - **full re-step**: the step is redone with the branches frozen at the start (every stage
///   on the pre-event branch), the earliest switching time is located on the cubic Hermite
///   interpolant of that frozen step (regula falsi with the Illinois modification on the
///   switching functions), the step is integrated to the event on the pre-event branches,
///   the switching elements are put on their new branches, and the remainder is integrated
///   in the same way, up to [`MAX_SPLITS_PER_STEP`] splits.
///
/// No allocation after construction.
///
/// [`LOCAL_SUBSTEPS`]: super::LOCAL_SUBSTEPS
#[derive(Debug, Clone)]
pub struct EventRk {
    stages: FixedRk,
    q0: Vec<f64>,
    v0: Vec<f64>,
    a0: Vec<f64>,
    qi: Vec<f64>,
    vi: Vec<f64>,
    end_modes: Vec<Mode>,
    frozen: Vec<Mode>,
    next: Vec<Mode>,
    g_lo: Vec<f64>,
    g_hi: Vec<f64>,
    root: Vec<f64>,
    target: Vec<Mode>,
    /// Elements whose natural branch left the held one at some stage of the held step.
    changed: Vec<bool>,
    group: Box<Group>,
    /// Work vectors of the rest's response: `x4, x3, x2`, a zero vector and the two
    /// Jacobian products.
    lin: [Vec<f64>; 6],
    /// Branches of the rest's response: the held ones, the group's elements without force.
    lin_modes: Vec<Mode>,
    /// Whether the local correction adds the response of the rest of the system (supports,
    /// meshes in contact outside the group) to the group's impulses (docs/solver.md).
    pub rest_response: bool,
    event_times: [f64; MAX_SPLITS_PER_STEP],
    event_count: usize,
    /// Whether branch changes are located (false: the plain fixed step).
    pub locate: bool,
    /// Whether steps with branch changes are corrected locally where the system supports
    /// it (else, and where it does not, they are redone on the full state).
    pub local: bool,
    /// Whether the stages are evaluated on the start branches with every stage's natural
    /// branches watched (set while the elements rattle; no effect without `locate`).
    pub held_stages: bool,
    /// Counters.
    pub stats: EventStats,
}

impl EventRk {
    /// Buffers for `n` DOFs and `elements` switching elements.
    pub fn new(n: usize, elements: usize, tableau: Tableau) -> Self {
        let z = vec![0.0; n];
        EventRk {
            stages: FixedRk::new(n, tableau),
            q0: z.clone(),
            v0: z.clone(),
            a0: z.clone(),
            qi: z.clone(),
            vi: z,
            end_modes: vec![0; elements],
            frozen: vec![0; elements],
            next: vec![0; elements],
            g_lo: vec![0.0; elements],
            g_hi: vec![0.0; elements],
            root: vec![0.0; elements],
            target: vec![0; elements],
            changed: vec![false; elements],
            group: Box::default(),
            lin: std::array::from_fn(|_| vec![0.0; n]),
            lin_modes: vec![0; elements],
            rest_response: true,
            event_times: [0.0; MAX_SPLITS_PER_STEP],
            event_count: 0,
            locate: true,
            local: true,
            held_stages: false,
            stats: EventStats::default(),
        }
    }

    /// The method.
    pub fn tableau(&self) -> &Tableau {
        self.stages.tableau()
    }

    /// The switching times located in the last step.
    pub fn last_event_times(&self) -> &[f64] {
        &self.event_times[..self.event_count]
    }

    /// One step of size `h` from `tau` of the state `(q, v, a, modes)`. On entry `a` holds
    /// `a(tau, q, v)` (natural, and the system's last evaluation) and `modes` the natural
    /// branches there; on return `q`, `v` are at the step end, `a` holds
    /// [`SwitchedSystem::rhs_end`] at `tau_end` and `modes` the natural branches there.
    /// `tau_end` is the step end (`tau + h` to round-off; the caller's time grid). The
    /// vectors of `state` are swapped with internal buffers, not copied.
    pub fn step<S: SwitchedSystem>(
        &mut self,
        sys: &mut S,
        tau: f64,
        h: f64,
        tau_end: f64,
        state: StepState<'_>,
    ) {
        let StepState { q, v, a, modes } = state;
        self.stats.steps += 1;
        self.event_count = 0;
        std::mem::swap(q, &mut self.q0);
        std::mem::swap(v, &mut self.v0);
        std::mem::swap(a, &mut self.a0);
        if self.locate && self.held_stages {
            // stages on the start branches, every stage's natural branches watched
            self.frozen.copy_from_slice(modes);
            self.changed.fill(false);
            let span = StepSpan {
                tau,
                t_end: tau + h,
                h,
            };
            let changed = self.held_step(sys, span, tau_end, q, v, a);
            if !changed {
                // nothing switched: the plain step, bit for bit (the held equations on the
                // natural branches are the natural ones)
                if !sys.end_is_stage() {
                    sys.rhs_end(tau_end, q, v, a);
                    self.stats.extra_rhs += 1;
                }
                sys.modes(modes);
                return;
            }
        } else {
            // with location, every stage's natural branches are watched too: a contact
            // pulse shorter than the step (in at one stage, out again by the end) leaves the
            // end branches equal to the start ones, but its force entered some stages
            let (locate, start_modes, seen) = (self.locate, &*modes, &mut self.end_modes);
            if locate {
                sys.watch_contact();
            }
            let mut stage_switch = false;
            self.stages.step_into(
                &mut |s: f64, x: &[f64], y: &[f64], z: &mut [f64]| {
                    sys.rhs(s, x, y, z);
                    if locate {
                        stage_switch |= sys.contact_changed(start_modes, seen);
                    }
                },
                StepSpan {
                    tau,
                    t_end: tau + h,
                    h,
                },
                (&self.q0, &self.v0, &self.a0),
                q,
                v,
            );
            sys.rhs_end(tau_end, q, v, a);
            sys.modes(&mut self.end_modes);
            if !self.locate || (self.end_modes[..] == modes[..] && !stage_switch) {
                modes.copy_from_slice(&self.end_modes);
                return;
            }
            // the first event after a quiet stretch (typically the impact after the longest
            // free flight, with the largest force) is redone on the full state: there the
            // local correction's dropped coupling would act over a whole unrefined step
        }
        self.stats.steps_with_events += 1;
        if self.held_stages
            && self.local
            && sys.local_supported()
            && self.local_correct(sys, tau, tau_end, q, v, a)
        {
            sys.rhs_end(tau_end, q, v, a);
            self.stats.extra_rhs += 1;
            sys.modes(modes);
            // `end_modes` holds the branches the correction left
            for (m, e) in modes.iter().zip(&self.end_modes) {
                self.stats.unseen_switches += (m != e) as u64;
            }
            return;
        }
        self.stats.full_resteps += 1;
        let natural_end = self.resolve(sys, (tau, tau_end), q, v, a, modes);
        if !(natural_end && sys.end_is_stage()) {
            sys.rhs_end(tau_end, q, v, a);
            self.stats.extra_rhs += 1;
        }
        sys.modes(modes);
    }

    /// The step `span` from the start in `q0, v0, a0` on the held branches `frozen` into
    /// `q, v`, with `a` the held right-hand side at the end (stage-type, at `tau_end`); marks
    /// in `changed` every element whose natural branch differs from the held one at a stage
    /// or at the end, and returns whether any does.
    fn held_step<S: SwitchedSystem>(
        &mut self,
        sys: &mut S,
        span: StepSpan,
        tau_end: f64,
        q: &mut [f64],
        v: &mut [f64],
        a: &mut [f64],
    ) -> bool {
        let (frozen, changed, seen) = (&self.frozen, &mut self.changed, &mut self.end_modes);
        let mut watch = |sys: &mut S| {
            sys.modes(seen);
            let mut any = false;
            for ((c, s), f) in changed.iter_mut().zip(seen.iter()).zip(frozen) {
                *c |= s != f;
                any |= *c;
            }
            any
        };
        self.stages.step_into(
            &mut |s: f64, x: &[f64], y: &[f64], z: &mut [f64]| {
                sys.rhs_frozen(s, x, y, z, frozen);
                watch(sys);
            },
            span,
            (&self.q0, &self.v0, &self.a0),
            q,
            v,
        );
        sys.rhs_frozen(tau_end, q, v, a, frozen);
        watch(sys)
    }

    /// Redoes the step `[ta, tb]` from the start state in `q0, v0, a0` (branches `modes`)
    /// with the events located; leaves the end state in `q, v`. True when the last part ended
    /// on the branches it was integrated with, so that its end evaluation (in `a`) is the
    /// natural one.
    fn resolve<S: SwitchedSystem>(
        &mut self,
        sys: &mut S,
        (ta, tb): (f64, f64),
        q: &mut Vec<f64>,
        v: &mut Vec<f64>,
        a: &mut [f64],
        modes: &[Mode],
    ) -> bool {
        let mut t = ta;
        self.frozen.copy_from_slice(modes);
        let mut splits = 0;
        loop {
            let h = tb - t;
            if splits == MAX_SPLITS_PER_STEP {
                // bounded work: the rest of the step as without location
                self.stats.exhausted += 1;
                self.stages.step_into(
                    &mut |s: f64, x: &[f64], y: &[f64], z: &mut [f64]| sys.rhs(s, x, y, z),
                    StepSpan {
                        tau: t,
                        t_end: tb,
                        h,
                    },
                    (&self.q0, &self.v0, &self.a0),
                    q,
                    v,
                );
                self.stats.extra_rhs += self.stages.tableau().stages as u64 - 1;
                return false;
            }
            // the rest of the step with every element on its current branch
            let frozen = &self.frozen;
            self.stages.step_into(
                &mut |s: f64, x: &[f64], y: &[f64], z: &mut [f64]| {
                    sys.rhs_frozen(s, x, y, z, frozen)
                },
                StepSpan {
                    tau: t,
                    t_end: tb,
                    h,
                },
                (&self.q0, &self.v0, &self.a0),
                q,
                v,
            );
            sys.rhs_frozen(tb, q, v, a, frozen);
            sys.modes(&mut self.end_modes);
            self.stats.extra_rhs += self.stages.tableau().stages as u64;
            if self.end_modes == self.frozen {
                return true;
            }
            let Some(ts) = self.locate_earliest(sys, t, tb, q, v, a) else {
                return false;
            };
            // integrate to the event on the pre-event branches; that is the new start
            let hs = ts - t;
            let frozen = &self.frozen;
            if hs > 0.0 {
                self.stages.step_into(
                    &mut |s: f64, x: &[f64], y: &[f64], z: &mut [f64]| {
                        sys.rhs_frozen(s, x, y, z, frozen)
                    },
                    StepSpan {
                        tau: t,
                        t_end: ts,
                        h: hs,
                    },
                    (&self.q0, &self.v0, &self.a0),
                    q,
                    v,
                );
                std::mem::swap(q, &mut self.q0);
                std::mem::swap(v, &mut self.v0);
                self.stats.extra_rhs += self.stages.tableau().stages as u64 - 1;
            }
            self.frozen.copy_from_slice(&self.next);
            sys.rhs_frozen(ts, &self.q0, &self.v0, &mut self.a0, &self.frozen);
            self.stats.extra_rhs += 1;
            self.stats.splits += 1;
            self.event_times[self.event_count] = ts;
            self.event_count += 1;
            splits += 1;
            t = ts;
        }
    }

    /// The local correction of a held step `[ta, tb]` (start in `q0, v0, a0`, end in `q, v`
    /// with the held right-hand side `a`): the elements marked in `changed` and their
    /// partners are integrated as one [`Group`] in the coordinates of their rows, and the
    /// response to their force impulses is added to `q, v`; `end_modes` receives the
    /// branches the correction ends on. False (nothing changed) when the group would exceed
    /// [`super::MAX_GROUP`] elements.
    fn local_correct<S: SwitchedSystem>(
        &mut self,
        sys: &mut S,
        ta: f64,
        tb: f64,
        q: &mut [f64],
        v: &mut [f64],
        a: &[f64],
    ) -> bool {
        let gr = &mut *self.group;
        let states = [&self.q0[..], &self.v0, &self.a0, q, v, a];
        if !gr.gather(sys, ta, states, &self.frozen, &self.changed) {
            return false;
        }
        gr.integrate(
            sys,
            ta,
            tb - ta,
            &mut self.stats,
            (&mut self.event_times, &mut self.event_count),
        );
        gr.apply_impulses(sys, q, v);
        if self.rest_response {
            // the rest's response to the group's force changes, to the next order of the
            // impulse response: z = −[U P2 + J(U P4, U P3)], ż = −[U P1 + J(U P3, U P2)],
            // with J(x, y) = J_q x + J_v y and U = M⁻¹Rᵀ (docs/solver.md): the rest of the
            // system (supports, the meshes in contact outside the group) on the held
            // branches, the group's elements without force (their laws act through the
            // impulses), at the step end, whose time terms the held step left (at mid-step
            // the deflections moved by under 1e-4 nm)
            self.lin_modes.copy_from_slice(&self.frozen);
            for &e in gr.members() {
                self.lin_modes[e] = 0;
            }
            let [x4, x3, x2, zero, dq, dv] = &mut self.lin;
            for x in [&mut *x4, &mut *x3, &mut *x2] {
                x.fill(0.0);
            }
            gr.higher_impulses(sys, x4, x3, x2);
            sys.linear_response(tb, x4, x3, dq, &self.lin_modes, zero, &mut self.qi);
            sys.linear_response(tb, x3, x2, dv, &self.lin_modes, zero, &mut self.qi);
            for i in 0..q.len() {
                q[i] += dq[i];
                v[i] += dv[i];
            }
        }
        self.end_modes.copy_from_slice(&self.frozen);
        for (x, &e) in gr.members().iter().enumerate() {
            self.end_modes[e] = gr.branch_of(x);
        }
        self.stats.local_corrections += 1;
        self.stats.local_elements += gr.len as u64;
        true
    }

    /// Interpolates the frozen step `[ta, tb]` (start in `q0, v0, a0`, end in `q1, v1, a1`)
    /// at `t` into `qi, vi` (cubic Hermite of q with v, and of v with a).
    fn interpolate(
        qi: &mut [f64],
        vi: &mut [f64],
        ta: f64,
        tb: f64,
        t: f64,
        start: (&[f64], &[f64], &[f64]),
        end: (&[f64], &[f64], &[f64]),
    ) {
        let hs = tb - ta;
        let s = (t - ta) / hs;
        let s1 = 1.0 - s;
        let h00 = (1.0 + 2.0 * s) * s1 * s1;
        let h10 = s * s1 * s1 * hs;
        let h01 = s * s * (3.0 - 2.0 * s);
        let h11 = -s * s * s1 * hs;
        let (q0, v0, a0) = start;
        let (q1, v1, a1) = end;
        for i in 0..qi.len() {
            qi[i] = h00 * q0[i] + h10 * v0[i] + h01 * q1[i] + h11 * v1[i];
            vi[i] = h00 * v0[i] + h10 * a0[i] + h01 * v1[i] + h11 * a1[i];
        }
    }

    /// Switching function of element `i` held on `mode` at time `t`, on the interpolant of the
    /// step `[ta, tb]` from the stored start to `end` (state `q1, v1, a1`).
    fn switching_on_interpolant<S: SwitchedSystem>(
        &mut self,
        sys: &mut S,
        i: usize,
        mode: Mode,
        (ta, tb): (f64, f64),
        t: f64,
        end: (&[f64], &[f64], &[f64]),
    ) -> (f64, Mode) {
        Self::interpolate(
            &mut self.qi,
            &mut self.vi,
            ta,
            tb,
            t,
            (&self.q0, &self.v0, &self.a0),
            end,
        );
        sys.switching(i, mode, t, &self.qi, &self.vi)
    }

    /// The earliest switching time in `[ta, tb]` of the elements whose natural branch at
    /// the frozen step's end (`end_modes`) differs from the frozen one, on the interpolant of
    /// that step (end state `q1, v1, a1`); sets `next` to the branches after it. `None` when
    /// no switching function changes sign on the interpolant.
    fn locate_earliest<S: SwitchedSystem>(
        &mut self,
        sys: &mut S,
        ta: f64,
        tb: f64,
        q1: &[f64],
        v1: &[f64],
        a1: &[f64],
    ) -> Option<f64> {
        let m = self.frozen.len();
        let hs = tb - ta;
        self.switching_at_ends(sys, (ta, tb), q1, v1);
        let mut best = if self.root[..m].contains(&ta) {
            ta
        } else {
            f64::INFINITY
        };
        while let Some(i) = self.next_candidate(ta, hs) {
            let root = self.locate_root(sys, i, (ta, tb), best, (q1, v1, a1));
            self.root[i] = root;
            best = best.min(root);
        }
        if !best.is_finite() {
            return None;
        }
        self.switch_simultaneous(best, hs);
        Some(best)
    }

    /// Stage 1 of [`EventRk::locate_earliest`]: for every element whose branch changed over
    /// the frozen step `[ta, tb]` (end state `q1, v1`), its switching function at both ends
    /// (`g_lo`, `g_hi`) and its branch at the end (`target`); an element already on (or
    /// past) its surface at the start switches there (`root = ta`), the others' roots are
    /// unknown (NaN).
    fn switching_at_ends<S: SwitchedSystem>(
        &mut self,
        sys: &mut S,
        (ta, tb): (f64, f64),
        q1: &[f64],
        v1: &[f64],
    ) {
        let m = self.frozen.len();
        // one time-only evaluation per end
        for i in 0..m {
            self.root[i] = f64::NAN;
            if self.end_modes[i] != self.frozen[i] {
                let (g, mode) = sys.switching(i, self.frozen[i], tb, q1, v1);
                self.g_hi[i] = g;
                self.target[i] = mode;
            }
        }
        for i in 0..m {
            if self.end_modes[i] != self.frozen[i] {
                let (g, mode) = sys.switching(i, self.frozen[i], ta, &self.q0, &self.v0);
                self.g_lo[i] = g;
                if g.is_nan() || g <= 0.0 {
                    // already on (or past) its switching surface at the start of this part
                    // (a neighbour's event moved it there, or round-off at the surface):
                    // it switches now
                    self.root[i] = ta;
                    if mode != self.frozen[i] {
                        self.target[i] = mode;
                    }
                }
            }
        }
    }

    /// Stage 2: the unlocated element with the earliest linear root estimate on the step
    /// (from `ta`, of size `hs`), or `None` when none is left. Elements without a sign change
    /// on the interpolant (a branch change by round-off at the surface) are not located
    /// (`root = ∞`).
    fn next_candidate(&mut self, ta: f64, hs: f64) -> Option<usize> {
        let m = self.frozen.len();
        let mut pick = None;
        let mut est_min = f64::INFINITY;
        for i in 0..m {
            if self.end_modes[i] == self.frozen[i] || !self.root[i].is_nan() {
                continue;
            }
            if self.g_hi[i].is_nan() || self.g_hi[i] > 0.0 {
                self.root[i] = f64::INFINITY;
                continue;
            }
            let (gl, gh) = (self.g_lo[i], self.g_hi[i]);
            let est = ta + hs * gl / (gl - gh);
            if est < est_min {
                est_min = est;
                pick = Some(i);
            }
        }
        pick
    }

    /// Stage 3: the switching time of element `i` on the interpolant of the frozen step
    /// `[ta, tb]` (end state `end`), bracketed up to the earliest root so far (`best`, plus
    /// the simultaneity margin), by regula falsi with the Illinois modification to
    /// [`EVENT_TIME_TOLERANCE`] of the step; `∞` when it does not switch before `best`.
    /// Updates the element's `target` to its branch at the root.
    fn locate_root<S: SwitchedSystem>(
        &mut self,
        sys: &mut S,
        i: usize,
        (ta, tb): (f64, f64),
        best: f64,
        end: (&[f64], &[f64], &[f64]),
    ) -> f64 {
        let hs = tb - ta;
        let mode = self.frozen[i];
        let lo = (ta, self.g_lo[i]);
        let mut hi = (tb, self.g_hi[i], self.target[i]);
        if best.is_finite() {
            let t = (best + SIMULTANEOUS_EVENT_FRACTION * hs).min(tb);
            let (g, md) = self.switching_on_interpolant(sys, i, mode, (ta, tb), t, end);
            if g > 0.0 {
                return f64::INFINITY;
            }
            hi = (t, g, md);
        }
        let (root, thi) = illinois(lo, hi, EVENT_TIME_TOLERANCE * hs, |t| {
            self.switching_on_interpolant(sys, i, mode, (ta, tb), t, end)
        });
        if thi != mode {
            // else the switching function rounds to zero at the root: the branch at the end
            self.target[i] = thi;
        }
        root
    }

    /// Stage 4: `next` from the frozen branches with every element switching within the
    /// simultaneity margin of the earliest root `best` (step size `hs`) on its target.
    fn switch_simultaneous(&mut self, best: f64, hs: f64) {
        let m = self.frozen.len();
        let tol = SIMULTANEOUS_EVENT_FRACTION * hs;
        self.next.copy_from_slice(&self.frozen);
        for i in 0..m {
            if self.root[i] <= best + tol {
                self.next[i] = self.target[i];
                self.stats.switches += 1;
            }
        }
    }
}
