//! Set-point references: step schedules per coordinate (docs/model.md §6, §9.1).
//!
//! Each coordinate `x, y, z, ψ, θ, φ` has a step schedule: an initial value and time-stamped
//! steps, each held until the next. The switch convention is explicit:
//!
//! - [`Switch::At`]: a step at time `T` applies for `t >= T` (case 1's `(x_ref, y_ref)`:
//!   "`(30, 0)` for `20 <= t < 70`").
//! - [`Switch::After`]: a step at time `T` applies for `t > T` (case 1's `z_ref`:
//!   "20 m for `t <= 70`, 40 m for `70 < t <= 110`").
//!
//! References are evaluated at the controller's sample instants `k * dt`; velocity references
//! are zero.

use crate::model::State;
use crate::validate::{Invalid, finite};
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

    /// The value at time `t`: the last step in force (a binary search, `O(log n)` per sample).
    pub fn value(&self, t: f64) -> f64 {
        let n = match self.switch {
            Switch::At => self.steps.partition_point(|&(time, _)| t >= time),
            Switch::After => self.steps.partition_point(|&(time, _)| t > time),
        };
        match n {
            0 => self.initial,
            n => self.steps[n - 1].1,
        }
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

    /// The case 1 schedule of docs/model.md §6.1 (building inspection).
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

/// One coordinate's step schedule in `[reference.<coord>]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ChannelConfig {
    /// Value before the first step (m or rad).
    pub initial: f64,
    /// `[[time_s, value], ...]`, strictly increasing times within the run.
    #[serde(default, deserialize_with = "crate::validate::exact_rows")]
    pub steps: Vec<[f64; 2]>,
    /// `at` (a step at T applies for t >= T) or `after` (for t > T).
    #[serde(default)]
    pub switch: Switch,
}

/// `[reference]`: per-coordinate schedules (a coordinate not given is held at 0), or
/// waypoints for `x, y, z, ψ`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct ReferenceConfig {
    /// x (m).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub x: Option<ChannelConfig>,
    /// y (m).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub y: Option<ChannelConfig>,
    /// z (m).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub z: Option<ChannelConfig>,
    /// ψ (rad).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub psi: Option<ChannelConfig>,
    /// θ (rad).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub theta: Option<ChannelConfig>,
    /// φ (rad).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub phi: Option<ChannelConfig>,
    /// Alternative to the `x`, `y`, `z`, `psi` schedules: `[[t, x, y, z, psi], ...]`, each held
    /// until the next; the first at `t = 0`.
    #[serde(
        default,
        skip_serializing_if = "Option::is_none",
        deserialize_with = "crate::validate::exact_rows_opt"
    )]
    pub waypoints: Option<Vec<[f64; 5]>>,
    /// The switch convention of `waypoints` (default `at`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub switch: Option<Switch>,
}

impl ReferenceConfig {
    /// The validated reference over a run of `duration` seconds; `|θ_ref|` must stay below
    /// `guard` (rad). Keys relative to `[reference]`.
    pub fn validate(&self, duration: f64, guard: f64) -> Result<Reference, Invalid> {
        let from_waypoints = self.waypoint_channels(duration)?;
        let (cx, cy, cz, cpsi) = match from_waypoints {
            Some([a, b, c, d]) => (Some(a), Some(b), Some(c), Some(d)),
            None => (
                self.x.clone(),
                self.y.clone(),
                self.z.clone(),
                self.psi.clone(),
            ),
        };
        let chans = [
            ("x", cx),
            ("y", cy),
            ("z", cz),
            ("psi", cpsi),
            ("theta", self.theta.clone()),
            ("phi", self.phi.clone()),
        ];
        let mut reference = Reference::default();
        for (i, (name, spec)) in chans.into_iter().enumerate() {
            let Some(c) = spec else { continue };
            finite(&format!("{name}.initial"), c.initial)?;
            let mut last = f64::NEG_INFINITY;
            for (j, st) in c.steps.iter().enumerate() {
                let tk = format!("{name}.steps[{j}][0]");
                let t = finite(&tk, st[0])?;
                finite(&format!("{name}.steps[{j}][1]"), st[1])?;
                if !(t > last) {
                    return Err(Invalid::new(
                        &tk,
                        t,
                        format!("a time after the previous step's {last} s (times must increase)"),
                    ));
                }
                if !(t >= 0.0 && t <= duration) {
                    return Err(Invalid::new(
                        &tk,
                        t,
                        format!("a time within the run, 0 to {duration} s"),
                    ));
                }
                last = t;
            }
            if name == "theta" {
                let values = std::iter::once(c.initial).chain(c.steps.iter().map(|s| s[1]));
                for v in values {
                    if !(v.abs() < guard) {
                        return Err(Invalid::new(
                            name,
                            v,
                            "|theta_ref| below the singularity guard",
                        ));
                    }
                }
            }
            reference.channels[i] = StepSchedule {
                initial: c.initial,
                steps: c.steps.iter().map(|s| (s[0], s[1])).collect(),
                switch: c.switch,
            };
        }
        Ok(reference)
    }

    /// `waypoints` as per-coordinate schedules of x, y, z, ψ, after checking the times (first at
    /// 0, strictly increasing, within the run) and values.
    fn waypoint_channels(&self, duration: f64) -> Result<Option<[ChannelConfig; 4]>, Invalid> {
        let Some(wps) = &self.waypoints else {
            if self.switch.is_some() {
                return Err(Invalid::new(
                    "switch",
                    "given without waypoints",
                    "`switch` only with `waypoints` (each coordinate schedule has its own)",
                ));
            }
            return Ok(None);
        };
        if self.x.is_some() || self.y.is_some() || self.z.is_some() || self.psi.is_some() {
            return Err(Invalid::new(
                "waypoints",
                "waypoints and [reference.x|y|z|psi] schedules",
                "either `waypoints` or per-coordinate schedules for x, y, z, psi, not both",
            ));
        }
        let Some(first) = wps.first() else {
            return Err(Invalid::new(
                "waypoints",
                "an empty list",
                "at least one waypoint [t, x, y, z, psi]",
            ));
        };
        let mut last = f64::NEG_INFINITY;
        for (j, w) in wps.iter().enumerate() {
            for (i, v) in w.iter().enumerate() {
                finite(&format!("waypoints[{j}][{i}]"), *v)?;
            }
            let key = format!("waypoints[{j}][0]");
            if j == 0 && w[0] != 0.0 {
                return Err(Invalid::new(
                    &key,
                    w[0],
                    "0: the first waypoint holds from the start of the run",
                ));
            }
            if !(w[0] > last) {
                return Err(Invalid::new(
                    &key,
                    w[0],
                    format!("a time after the previous waypoint's {last} s (times must increase)"),
                ));
            }
            if !(w[0] <= duration) {
                return Err(Invalid::new(
                    &key,
                    w[0],
                    format!("a time within the run, 0 to {duration} s"),
                ));
            }
            last = w[0];
        }
        let switch = self.switch.unwrap_or_default();
        let chan = |i: usize| ChannelConfig {
            initial: first[i],
            steps: wps.iter().skip(1).map(|w| [w[0], w[i]]).collect(),
            switch,
        };
        Ok(Some([chan(1), chan(2), chan(3), chan(4)]))
    }

    /// The largest upward step of the `z` set-point (m), including from `z0` at the start:
    /// what the energy law's damping bound is compared with (docs/model.md §4.5).
    pub fn largest_climb(reference: &Reference, z0: f64) -> f64 {
        let z = &reference.channels[2];
        let mut prev = z0;
        let mut climb: f64 = 0.0;
        for v in std::iter::once(z.initial).chain(z.steps.iter().map(|s| s.1)) {
            climb = climb.max(v - prev);
            prev = v;
        }
        climb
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
