//! Set-point references: step schedules per coordinate (SPEC §4).
//!
//! Each coordinate `x, y, z, ψ, θ, φ` has a step schedule: an initial value and time-stamped
//! steps, each held until the next. The switch convention is explicit:
//!
//! - [`Switch::At`]: a step at time `T` applies for `t >= T` (SPEC's `(x_ref, y_ref)`:
//!   "`(30, 0)` for `20 <= t < 70`").
//! - [`Switch::After`]: a step at time `T` applies for `t > T` (SPEC's `z_ref`:
//!   "20 m for `t <= 70`, 40 m for `70 < t <= 110`").
//!
//! References are evaluated at the controller's sample instants `k * dt`; velocity references
//! are zero.

use crate::model::State;
use serde::{Deserialize, Serialize};

/// When a step at time `T` takes effect.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Switch {
    /// For `t >= T`.
    #[default]
    At,
    /// For `t > T`.
    After,
}

/// A piecewise-constant schedule of one coordinate.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct StepSchedule {
    /// Value before the first step.
    pub initial: f64,
    /// `(time, value)` pairs with strictly increasing times.
    pub steps: Vec<(f64, f64)>,
    /// The switch convention.
    pub switch: Switch,
}

impl StepSchedule {
    /// A constant value.
    pub fn constant(value: f64) -> StepSchedule {
        StepSchedule {
            initial: value,
            steps: Vec::new(),
            switch: Switch::At,
        }
    }

    /// The value at time `t`.
    pub fn value(&self, t: f64) -> f64 {
        let mut v = self.initial;
        for &(time, value) in &self.steps {
            let active = match self.switch {
                Switch::At => t >= time,
                Switch::After => t > time,
            };
            if active {
                v = value;
            } else {
                break;
            }
        }
        v
    }
}

/// The reference of all six coordinates.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Reference {
    /// Schedules of `x, y, z, ψ, θ, φ`, in that order.
    pub channels: [StepSchedule; 6],
}

impl Reference {
    /// A constant set-point `[x, y, z, ψ]` with level attitude.
    pub fn hover(x: f64, y: f64, z: f64, psi: f64) -> Reference {
        Reference {
            channels: [x, y, z, psi, 0.0, 0.0].map(StepSchedule::constant),
        }
    }

    /// The reference state at time `t` (velocities zero).
    pub fn state(&self, t: f64) -> State {
        let mut r = State::zeros();
        for (i, c) in self.channels.iter().enumerate() {
            r[i] = c.value(t);
        }
        r
    }

    /// The case 1 schedule of SPEC §4 (building inspection).
    pub fn paper_case1() -> Reference {
        let z = StepSchedule {
            initial: 20.0,
            steps: vec![(70.0, 40.0), (110.0, 30.0), (180.0, 0.0)],
            switch: Switch::After,
        };
        let x = StepSchedule {
            initial: 0.0,
            steps: vec![(20.0, 30.0), (110.0, 0.0)],
            switch: Switch::At,
        };
        let y = StepSchedule {
            initial: 0.0,
            steps: vec![(70.0, 30.0), (180.0, 0.0)],
            switch: Switch::At,
        };
        Reference {
            channels: [
                x,
                y,
                z,
                StepSchedule::constant(0.0),
                StepSchedule::constant(0.0),
                StepSchedule::constant(0.0),
            ],
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn case1_conventions_at_the_switch_instants() {
        let r = Reference::paper_case1();
        assert_eq!(r.state(70.0)[2], 20.0, "z: 20 for t <= 70");
        assert_eq!(r.state(70.01)[2], 40.0);
        assert_eq!(r.state(110.0)[2], 40.0);
        assert_eq!(r.state(180.0)[2], 30.0);
        assert_eq!(r.state(180.01)[2], 0.0);
        assert_eq!(r.state(19.99)[0], 0.0, "x: (0,0) for t < 20");
        assert_eq!(r.state(20.0)[0], 30.0);
        assert_eq!(r.state(70.0)[1], 30.0, "(30,30) for 70 <= t");
        assert_eq!(r.state(110.0)[0], 0.0);
        assert_eq!(r.state(110.0)[1], 30.0);
        assert_eq!(r.state(180.0)[1], 0.0);
        assert_eq!(r.state(250.0), State::zeros());
    }
}
