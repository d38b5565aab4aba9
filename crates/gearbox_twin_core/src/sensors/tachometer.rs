//! Tachometers: once-per-revolution (or N-per-revolution) pulses or shaft angles, taken from
//! the simulated absolute shaft angle (nominal plus vibratory twist) at each engine sample.

use std::f64::consts::{PI, TAU};

use crate::geometry::Arrangement;
use crate::model::{BodyKind, Model};
use crate::sample::SampleView;

use super::{Shaft, TachSignal, TachometerConfig};

/// State of one tachometer.
#[derive(Debug, Clone, PartialEq)]
pub struct TachChannel {
    body: usize,
    signal: TachSignal,
    ppr: f64,
    prev: Option<f64>,
    /// Unwrapped absolute angle [rad].
    travel: f64,
    count: f64,
}

impl TachChannel {
    /// Tachometer `t` on `model`.
    pub fn new(model: &Model, t: &TachometerConfig) -> TachChannel {
        let kind = match (t.shaft, model.config().gears.arrangement) {
            (Shaft::Input, _) => BodyKind::Sun,
            (Shaft::Output, Arrangement::Star) => BodyKind::Ring,
            (Shaft::Output, Arrangement::Planetary) => BodyKind::Carrier,
        };
        TachChannel {
            body: model
                .bodies()
                .iter()
                .position(|b| b.kind == kind)
                .expect("shaft body"),
            signal: t.signal,
            ppr: t.pulses_per_rev as f64,
            prev: None,
            travel: 0.0,
            count: 0.0,
        }
    }

    /// Back to the start.
    pub fn reset(&mut self) {
        self.prev = None;
        self.travel = 0.0;
        self.count = 0.0;
    }

    /// Value for sample `s`.
    pub fn update(&mut self, s: &SampleView<'_>) -> f64 {
        let a = s.spin_angle_rad[self.body];
        match self.signal {
            TachSignal::Angle => a,
            TachSignal::Pulse => {
                // pulse marks at body-fixed angles 2πk/ppr: a pulse when the unwrapped
                // absolute angle crosses one (either direction of rotation)
                let mut out = 0.0;
                match self.prev {
                    None => {
                        self.travel = a;
                        self.count = (a * self.ppr / TAU).floor();
                    }
                    Some(p) => {
                        self.travel += (a - p + PI).rem_euclid(TAU) - PI;
                        let c = (self.travel * self.ppr / TAU).floor();
                        if c != self.count {
                            out = 1.0;
                            self.count = c;
                        }
                    }
                }
                self.prev = Some(a);
                out
            }
        }
    }
}
