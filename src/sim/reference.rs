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

use crate::sim::trajectory::{ReferenceKindConfig, Trajectory};
use crate::validate::{Invalid, finite};
use serde::{Deserialize, Serialize};
use std::sync::Arc;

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

/// The reference of all six coordinates: step schedules, or a smooth trajectory.
#[derive(Clone, Default)]
pub struct Reference {
    /// Schedules of `x, y, z, ψ, θ, φ`, in that order (used when there is no trajectory).
    pub channels: [StepSchedule; 6],
    /// A smooth trajectory (docs/model.md §9); when set it gives position, yaw and their
    /// derivatives, and the schedules are not used.
    pub trajectory: Option<Arc<dyn Trajectory>>,
}

impl std::fmt::Debug for Reference {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Reference")
            .field("channels", &self.channels)
            .field("trajectory", &self.trajectory.is_some())
            .finish()
    }
}

impl PartialEq for Reference {
    fn eq(&self, other: &Self) -> bool {
        self.channels == other.channels
            && match (&self.trajectory, &other.trajectory) {
                (None, None) => true,
                (Some(a), Some(b)) => Arc::ptr_eq(a, b),
                _ => false,
            }
    }
}

pub use crate::control::RefPoint;

impl Reference {
    /// A constant set-point `[x, y, z, ψ]` with level attitude.
    pub fn hover(x: f64, y: f64, z: f64, psi: f64) -> Reference {
        Reference {
            channels: [x, y, z, psi, 0.0, 0.0].map(StepSchedule::constant),
            trajectory: None,
        }
    }

    /// A reference following `trajectory`.
    pub fn trajectory(trajectory: Arc<dyn Trajectory>) -> Reference {
        Reference {
            channels: Default::default(),
            trajectory: Some(trajectory),
        }
    }

    /// Whether the reference never changes (set-points without steps, no trajectory).
    pub fn is_constant(&self) -> bool {
        self.trajectory.is_none() && self.channels.iter().all(|c| c.steps.is_empty())
    }

    /// Whether the reference is made of set-points (step schedules, waypoints held, or a
    /// `hold`): only such references have step responses (a change of a set-point, or a
    /// set-point away from the initial state). A smooth trajectory changes at every sample and
    /// has none.
    pub fn has_set_points(&self) -> bool {
        self.trajectory.as_ref().is_none_or(|t| t.is_set_point())
    }

    /// The reference state at time `t`: step schedules (velocities zero), or the trajectory's
    /// position, yaw and their rates (level attitude).
    pub fn state(&self, t: f64) -> State {
        self.point(t).state
    }

    /// The reference at time `t`, with the trajectory sample for feed-forward.
    pub fn point(&self, t: f64) -> RefPoint {
        let mut r = State::zeros();
        match &self.trajectory {
            None => {
                for (i, c) in self.channels.iter().enumerate() {
                    r[i] = c.value(t);
                }
                RefPoint {
                    t,
                    state: r,
                    sample: None,
                }
            }
            Some(traj) => {
                let s = traj.sample(t);
                r[0] = s.pos[0];
                r[1] = s.pos[1];
                r[2] = s.pos[2];
                r[3] = s.yaw;
                r[6] = s.vel[0];
                r[7] = s.vel[1];
                r[8] = s.vel[2];
                r[9] = s.yaw_rate;
                RefPoint {
                    t,
                    state: r,
                    sample: Some(s),
                }
            }
        }
    }

    /// Points of the reference path (for path deviation): the set-point corners of step
    /// schedules, or the trajectory sampled every `duration / n` seconds.
    pub fn path(&self, duration: f64, n: usize) -> Vec<nalgebra::Vector3<f64>> {
        match &self.trajectory {
            Some(traj) => (0..=n.max(1))
                .map(|i| traj.sample(duration * i as f64 / n.max(1) as f64).pos)
                .collect(),
            None => {
                let mut times: Vec<f64> = vec![0.0];
                for c in &self.channels[..3] {
                    times.extend(c.steps.iter().map(|s| s.0));
                }
                times.sort_by(f64::total_cmp);
                times.dedup();
                let mut pts: Vec<nalgebra::Vector3<f64>> = Vec::new();
                for t in times {
                    // The set-point in force just after each switch (either convention).
                    let t = t + 1e-9 * (1.0 + t.abs());
                    let s = self.state(t);
                    let p = nalgebra::Vector3::new(s[0], s[1], s[2]);
                    if pts.last() != Some(&p) {
                        pts.push(p);
                    }
                }
                pts
            }
        }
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
            trajectory: None,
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
#[serde_with::skip_serializing_none]
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct ReferenceConfig {
    /// x (m).
    pub x: Option<ChannelConfig>,
    /// y (m).
    pub y: Option<ChannelConfig>,
    /// z (m).
    pub z: Option<ChannelConfig>,
    /// ψ (rad).
    pub psi: Option<ChannelConfig>,
    /// θ (rad).
    pub theta: Option<ChannelConfig>,
    /// φ (rad).
    pub phi: Option<ChannelConfig>,
    /// Alternative to the `x`, `y`, `z`, `psi` schedules: `[[t, x, y, z, psi], ...]`, each held
    /// until the next; the first at `t = 0`.
    #[serde(default, deserialize_with = "crate::validate::exact_rows_opt")]
    pub waypoints: Option<Vec<[f64; 5]>>,
    /// The switch convention of `waypoints` (default `at`).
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

/// The `[reference]` table: step schedules or waypoints held ([`ReferenceConfig`], `kind`
/// absent, `"steps"` or `"waypoints"`), or a smooth trajectory ([`ReferenceKindConfig`]:
/// `kind = "min-snap" | "min-jerk" | "circle" | "lemniscate" | "hold"`).
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(untagged)]
pub enum ReferenceSpec {
    /// Step schedules per coordinate, or held waypoints.
    Steps(ReferenceConfig),
    /// A smooth trajectory.
    Trajectory(ReferenceKindConfig),
}

impl Default for ReferenceSpec {
    fn default() -> Self {
        ReferenceSpec::Steps(ReferenceConfig::default())
    }
}

impl<'de> Deserialize<'de> for ReferenceSpec {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        use serde::de::Error;
        let v = toml::Value::deserialize(d)?;
        let toml::Value::Table(mut t) = v else {
            return Err(D::Error::custom("`reference` must be a table"));
        };
        match t.get("kind").map(|k| k.as_str()) {
            None => ReferenceConfig::deserialize(toml::Value::Table(t))
                .map(ReferenceSpec::Steps)
                .map_err(D::Error::custom),
            Some(Some("steps" | "waypoints")) => {
                t.remove("kind");
                ReferenceConfig::deserialize(toml::Value::Table(t))
                    .map(ReferenceSpec::Steps)
                    .map_err(D::Error::custom)
            }
            Some(Some(_)) => ReferenceKindConfig::deserialize(toml::Value::Table(t))
                .map(ReferenceSpec::Trajectory)
                .map_err(|e| {
                    D::Error::custom(format!(
                        "{e} (reference kinds: steps, waypoints, min-snap, min-jerk, circle, lemniscate, hold)"
                    ))
                }),
            Some(None) => Err(D::Error::custom("`reference.kind` must be a string")),
        }
    }
}

impl ReferenceSpec {
    /// The validated reference over a run of `duration` seconds; keys relative to
    /// `[reference]`.
    pub fn validate(&self, duration: f64, guard: f64) -> Result<Reference, Invalid> {
        match self {
            ReferenceSpec::Steps(c) => c.validate(duration, guard),
            ReferenceSpec::Trajectory(k) => {
                let traj = k.validate(duration)?;
                Ok(Reference::trajectory(Arc::from(traj)))
            }
        }
    }

    /// The step configuration, if this is one.
    pub fn steps_mut(&mut self) -> Option<&mut ReferenceConfig> {
        match self {
            ReferenceSpec::Steps(c) => Some(c),
            ReferenceSpec::Trajectory(_) => None,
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
