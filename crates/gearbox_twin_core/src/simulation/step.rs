//! The sample loop: [`Simulation::advance`] in its stages (the interval end, the
//! integration, the move to the end, the health check, the output evaluation) and the
//! rollback of a failed sample.

use super::*;

impl Simulation {
    /// Advances `n` samples, delivering each into `sink`. On error the state is that of the
    /// last good sample and the error says where and when it failed.
    pub fn advance(&mut self, n: usize, sink: &mut impl OutputSink) -> Result<(), SimError> {
        let dt = 1.0 / self.sample_rate_hz();
        let op = self.model.config().operating.clone();
        let runaway = self.model.config().solver.runaway_displacement_m;
        for _ in 0..n {
            let end = self.interval_end(dt, &op);
            self.q_prev.copy_from_slice(&self.q);
            self.v_prev.copy_from_slice(&self.v);
            if self.dopri.is_some() {
                self.integrate_reference(&end.iv, dt)?;
            } else {
                self.integrate_fixed(&end, dt);
            }
            let start = self.swap_nominal(&end.at);
            // a failed sample leaves the simulation at the last good one: the state, the
            // nominal angles, the inputs in force, the time and the index
            if let Err(e) = self
                .check_state(runaway)
                .and_then(|_| self.evaluate_sample())
            {
                self.swap_nominal(&start);
                self.rollback();
                return Err(e);
            }
            self.index += 1;
            if let Some(mut b) = self.sensors.take() {
                b.update(&self.view());
                self.sensors = Some(b);
            }
            sink.sample(&self.view());
        }
        Ok(())
    }

    /// The input ramp over the next sample interval (the inputs move toward their targets
    /// linearly, within the slew limits) and the nominal state at its end; the end's body
    /// angles are written into `end_angle`.
    fn interval_end(&mut self, dt: f64, op: &OperatingConfig) -> IntervalEnd {
        let dw = (self.target.input_speed_rad_s - self.speed)
            .clamp(-op.speed_slew_rad_s2 * dt, op.speed_slew_rad_s2 * dt);
        let dtq = (self.target.load_torque_n_m - self.torque)
            .clamp(-op.torque_slew_n_m_s * dt, op.torque_slew_n_m_s * dt);
        let iv = Interval {
            w0: self.speed,
            alpha: dw / dt,
            t0: self.torque,
            tdot: dtq / dt,
        };
        let dphi = iv.dphi(dt);
        for ((e, ang), b) in self
            .end_angle
            .iter_mut()
            .zip(&self.body_angle)
            .zip(self.model.bodies())
        {
            *e = wrap_tau(*ang + b.frame_speed_ratio * dphi);
        }
        IntervalEnd {
            iv,
            dphi,
            at: Nominal {
                mesh_angle: wrap_tau(self.mesh_angle + self.model.mesh_angle_ratio() * dphi),
                carrier_angle: wrap_tau(self.carrier_angle + self.model.ratios().carrier * dphi),
                speed: self.speed + dw,
                torque: self.torque + dtq,
                time_s: (self.index + 1) as f64 * dt,
            },
        }
    }

    /// One sample interval with the reference integrator (Dormand–Prince, error control).
    fn integrate_reference(&mut self, iv: &Interval, dt: f64) -> Result<(), SimError> {
        let Some(d) = self.dopri.as_mut() else {
            return Ok(());
        };
        let (model, exc, scratch) = (&self.model, &mut self.exc, &mut self.scratch_mesh);
        let faults = &self.faults;
        let angles = &mut self.stage_angle;
        let start = IntervalStart {
            iv: *iv,
            time_s: self.time_s,
            mesh_angle: self.mesh_angle,
            angles: &self.body_angle,
        };
        // RK45's stages do not share times; the cache still saves the FSAL repeat
        let mut last_tau = f64::NAN;
        let mut f = |tau: f64, q: &[f64], v: &[f64], a: &mut [f64]| {
            if tau != last_tau {
                excitation_at(model, faults, exc, angles, &start, tau, None);
                last_tau = tau;
            }
            model.accelerations(exc, q, v, a, scratch);
        };
        if let Err(e) = d.integrate(&mut f, 0.0, dt, &mut self.q, &mut self.v) {
            self.rollback();
            return Err(SimError::Reference {
                time_s: self.time_s,
                reason: e.to_string(),
            });
        }
        Ok(())
    }

    /// One sample interval with the fixed-step method and contact-event handling: the
    /// normal steps, or the refined ones while the meshes rattle.
    ///
    /// The first sample with a contact event after a quiet stretch is taken again from its
    /// start with the refined steps (their stages held and watched, the switches located
    /// and corrected). The normal step's own re-step locates switches between its ends only,
    /// so a contact pulse inside it (which its stage watch reports) would be lost there
    /// (docs/solver.md, *A contact pulse inside one step*).
    fn integrate_fixed(&mut self, end: &IntervalEnd, dt: f64) {
        let rattling = self.index < self.refine_until;
        let refined = self.rattle_steps != self.steps;
        let may_redo = !rattling && refined && self.stepper.locate;
        // the stage rotations are functions of the angle increment from the sample's start
        // values, which a sample taken again shares
        self.trig.begin_sample(self.mesh_angle, &self.body_angle);
        let mut events = self.integrate_sample(end, dt, rattling, false);
        if events && may_redo {
            self.q.copy_from_slice(&self.q_prev);
            self.v.copy_from_slice(&self.v_prev);
            self.rattle_stepper.stats.redone_samples += 1;
            // the refined steps' events are the sample's (at least the one just seen)
            events = self.integrate_sample(end, dt, true, true) || events;
        }
        self.trig
            .end_sample(end.dphi, end.at.mesh_angle, &self.end_angle);
        if events {
            self.refine_until = self.index + 1 + CONTACT_HOLD_SAMPLES;
        }
    }

    /// The steps of one sample interval from the state in `q, v, a, modes` (between
    /// [`StageTrig::begin_sample`] and [`StageTrig::end_sample`]): the refined
    /// ones (`rattle_stepper`) when `rattling` and the rattle refinement differs from the
    /// normal step, else the normal ones (their stages on the start branches while
    /// `rattling`). `fresh`: evaluate the accelerations and branches at the start first (a
    /// sample taken again: the system's last evaluation is the first attempt's end). True
    /// when a step had a contact event.
    fn integrate_sample(
        &mut self,
        end: &IntervalEnd,
        dt: f64,
        rattling: bool,
        fresh: bool,
    ) -> bool {
        let iv = end.iv;
        let steady = iv.alpha == 0.0 && iv.tdot == 0.0;
        let mut sys = SampleRhs {
            model: &self.model,
            faults: &self.faults,
            exc: &mut self.exc,
            angles: &mut self.stage_angle,
            start: IntervalStart {
                iv,
                time_s: self.time_s,
                mesh_angle: self.mesh_angle,
                angles: &self.body_angle,
            },
            last_tau: f64::NAN,
            out: &mut self.mesh_out,
            end: None,
            basis: &mut self.switch_basis,
            trig: &mut self.trig,
            local: self.local_contact,
            local_bases: &mut self.local_bases,
            partners: &self.partners,
            contact_at_start: &mut self.contact_at_start,
        };
        // the cached local bases are keyed on the time within this interval
        sys.local_bases.tau = [f64::NAN; LOCAL_BASES];
        let (stepper, substeps) = if rattling && self.rattle_steps != self.steps {
            (&mut self.rattle_stepper, self.rattle_steps)
        } else {
            // no refinement: the normal step, its stages on the start branches while
            // the meshes rattle (a contact change then costs no wasted step)
            self.stepper.held_stages = rattling;
            (&mut self.stepper, self.steps)
        };
        let events_before = stepper.stats.steps_with_events;
        let h = dt / substeps as f64;
        // the stored end-point acceleration is the first stage unless the speed ramp
        // (nominal inertial load) changed at the interval start
        if iv.alpha != 0.0 || fresh {
            sys.rhs(0.0, &self.q, &self.v, &mut self.a);
            sys.modes(&mut self.modes);
        }
        for s in 0..substeps {
            let tau = s as f64 * h;
            let last = s + 1 == substeps;
            let tau_end = if last { tau + h } else { (s + 1) as f64 * h };
            if last && !steady {
                // the sample's output evaluation is at the interval end's nominal
                // state with steady inputs (as `evaluate_end_at`)
                sys.end = Some(IntervalStart {
                    iv: Interval {
                        w0: end.at.speed,
                        alpha: 0.0,
                        t0: end.at.torque,
                        tdot: 0.0,
                    },
                    time_s: end.at.time_s,
                    mesh_angle: end.at.mesh_angle,
                    angles: &self.end_angle,
                });
            }
            let state = StepState {
                q: &mut self.q,
                v: &mut self.v,
                a: &mut self.a,
                modes: &mut self.modes,
            };
            stepper.step(&mut sys, tau, h, tau_end, state);
        }
        stepper.stats.steps_with_events != events_before
    }

    /// Moves the nominal state to `to` (the scalars, and the body angles by swapping
    /// `body_angle` with `end_angle`, which holds those of `to`) and returns the one it
    /// left, with whose angles `end_angle` now holds: called again with it, it undoes the
    /// move.
    fn swap_nominal(&mut self, to: &Nominal) -> Nominal {
        let from = Nominal {
            mesh_angle: self.mesh_angle,
            carrier_angle: self.carrier_angle,
            speed: self.speed,
            torque: self.torque,
            time_s: self.time_s,
        };
        std::mem::swap(&mut self.body_angle, &mut self.end_angle);
        self.mesh_angle = to.mesh_angle;
        self.carrier_angle = to.carrier_angle;
        self.speed = to.speed;
        self.torque = to.torque;
        self.time_s = to.time_s;
        from
    }

    /// The health check before anything leaves: a non-finite state or a displacement beyond
    /// the runaway limit is an error that says which DOF and when. One
    /// branch-free pass (a NaN fails the `<=`); the offending DOF is searched only when it
    /// fails.
    fn check_state(&mut self, runaway: f64) -> Result<(), SimError> {
        let healthy = self
            .q
            .iter()
            .zip(&self.v)
            .zip(&self.runaway_scale)
            .fold(true, |ok, ((q, v), scale)| {
                ok & (q.abs() <= runaway * scale) & (v.abs() < f64::INFINITY)
            });
        if healthy {
            return Ok(());
        }
        let time_s = self.time_s;
        let n = self.q.len();
        let err = if let Some(i) = self.q.iter().chain(&self.v).position(|x| !x.is_finite()) {
            SimError::NonFinite {
                time_s,
                dof: self.model.dof_labels()[i % n].clone(),
            }
        } else if let Some((i, x)) = self
            .q
            .iter()
            .enumerate()
            .find(|(i, x)| x.abs() > runaway * self.runaway_scale[*i])
        {
            SimError::Runaway {
                time_s,
                dof: self.model.dof_labels()[i].clone(),
                value: *x,
            }
        } else {
            return Ok(());
        };
        Err(err)
    }

    /// The output evaluation of the sample just advanced: accelerations, mesh outputs and
    /// views; non-finite accelerations are an error.
    fn evaluate_sample(&mut self) -> Result<(), SimError> {
        if self.dopri.is_none() {
            // the RK4 step's end evaluation is the output evaluation: at steady inputs the
            // last stage's excitation (the one at the interval end, to round-off in the
            // unwrapped angles), else the one at the end's nominal state
            self.fill_views();
        } else {
            let t = self.time_s;
            self.evaluate_end_at(t);
        }
        if !self
            .a
            .iter()
            .fold(true, |ok, x| ok & (x.abs() < f64::INFINITY))
        {
            return Err(SimError::NonFinite {
                time_s: self.time_s,
                dof: "acceleration".into(),
            });
        }
        Ok(())
    }

    fn rollback(&mut self) {
        self.q.copy_from_slice(&self.q_prev);
        self.v.copy_from_slice(&self.v_prev);
        let t = self.time_s;
        self.evaluate_end_at(t);
    }
}
