//! The closed-loop simulator (docs/model.md §5).
//!
//! Fixed-step classical RK4 with step `dt`; the time of step `k` is `k * dt` (computed, never
//! accumulated). The controller is sampled at the start of each control period (every
//! `control_every` steps) with the reference evaluated at that instant, and held (zero-order
//! hold). Wind and the external force are evaluated at each RK4 stage time and state. The run
//! stops early with a [`Status`] when the state is not finite, leaves the flight envelope
//! ([`envelope`]: lost by tilt or distance, crashed), `|θ|` passes the singularity guard (where
//! Euler angles are needed), or the model or controller fails.

pub mod batch;
pub mod engine;
pub mod envelope;
pub mod integrate;
pub mod model_plant;
pub mod reference;
pub mod rigid_body_plant;
pub mod trajectory;

use crate::control::{AttitudeError, Command, CommandKind, Controller, Observation};
use crate::metrics::{Accumulator, Metrics};
use crate::model::{Input, ModelError, Quadrotor, State};
use crate::plant::SaturationPolicy;
pub use crate::plant::seam::{
    Dynamics, Held, MODEL_ACCEPTS, ROTORS_ACCEPTS, RotorSample, StepError, WRENCH_ACCEPTS,
};
use crate::sim::reference::Reference;
use crate::validate::{Invalid, finite3, g4, positive};
use crate::wind::{Aero, AeroForce, WindField};
pub use envelope::{Breach, Envelope, EnvelopeConfig, LostReason};
pub use model_plant::{ModelPlant, wrench_to_generalized};
use nalgebra::Vector3;
pub use rigid_body_plant::{RigidBodyPlant, WrenchBodyPlant, body_state, scheduled};
use serde::{Deserialize, Serialize};

/// Why a run ended.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
#[serde(tag = "kind", rename_all = "kebab-case")]
pub enum Status {
    /// The run reached its final time inside its envelope.
    Ok,
    /// The vehicle left the flight envelope ([`envelope`]): its tilt or its distance from the
    /// reference passed the limit.
    Lost {
        /// Time of the first state past the limit (s).
        t: f64,
        /// Which limit.
        reason: LostReason,
        /// The value that tripped it (tilt in rad, distance in m).
        value: f64,
    },
    /// The vehicle went below `ground_z`.
    Crashed {
        /// Time of the first state below the ground (s).
        t: f64,
        /// Its `z` (m).
        z: f64,
    },
    /// The state stopped being finite (the step starting at `t` produced NaN or infinity).
    Diverged {
        /// Time of the last finite state (s).
        t: f64,
    },
    /// `|θ|` passed the singularity guard (flights that need Euler angles only).
    Singularity {
        /// Time of the state past the guard (s).
        t: f64,
        /// Its pitch (rad).
        theta: f64,
    },
    /// The control law (or the allocation of its input) could not be evaluated, for example
    /// `M(q)` singular, or it returned a non-finite input.
    LawFailed {
        /// Time of the failed sample (s).
        t: f64,
    },
}

impl Status {
    /// `true` for [`Status::Ok`].
    pub fn is_ok(&self) -> bool {
        matches!(self, Status::Ok)
    }

    /// The status's name in outputs (`ok`, `lost`, `crashed`, `diverged`, `singularity`,
    /// `law-failed`).
    pub fn name(&self) -> &'static str {
        match self {
            Status::Ok => "ok",
            Status::Lost { .. } => "lost",
            Status::Crashed { .. } => "crashed",
            Status::Diverged { .. } => "diverged",
            Status::Singularity { .. } => "singularity",
            Status::LawFailed { .. } => "law-failed",
        }
    }

    /// A one-line human description.
    pub fn describe(&self) -> String {
        match self {
            Status::Ok => "ok".to_string(),
            Status::Lost {
                t,
                reason: LostReason::Tilt,
                value,
            } => format!(
                "lost (tilt): the tilt reached {} deg, past envelope.max_tilt_deg, at t = {} s",
                g4(value.to_degrees()),
                g4(*t)
            ),
            Status::Lost {
                t,
                reason: LostReason::Distance,
                value,
            } => format!(
                "lost (distance): {} m from the reference, past envelope.max_position_error, at t = {} s",
                g4(*value),
                g4(*t)
            ),
            Status::Crashed { t, z } => format!(
                "crashed: z = {} m, below envelope.ground_z, at t = {} s",
                g4(*z),
                g4(*t)
            ),
            Status::Diverged { t } => {
                format!(
                    "diverged: the state stopped being finite after t = {} s",
                    g4(*t)
                )
            }
            Status::Singularity { t, theta } => format!(
                "singularity: |theta| = {} deg passed the guard at t = {} s",
                g4(theta.abs().to_degrees()),
                g4(*t)
            ),
            Status::LawFailed { t } => format!("law failed at t = {} s", g4(*t)),
        }
    }
}

/// Numerical settings of a run: the validated `[simulation]` table ([`SimulationConfig::validate`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Simulation {
    /// Integration step (s).
    pub dt: f64,
    /// The controller is sampled every this many steps (control period = `control_every * dt`).
    pub control_every: usize,
    /// Number of steps (final time = `steps * dt`).
    pub steps: usize,
    /// Log every this many steps (the initial state is always logged; so is the last state).
    pub log_stride: usize,
    /// Stop when `|θ|` exceeds this (rad; flights that need Euler angles only).
    pub singularity_guard: f64,
    /// The flight envelope (lost, crashed).
    pub envelope: Envelope,
}

/// One logged instant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sample {
    /// Time (s).
    pub t: f64,
    /// State.
    pub x: State,
    /// Input applied from `t` (held since the last sample).
    pub u: Input,
    /// Reference used by that input (evaluated at its sample instant).
    pub x_ref: State,
    /// Air velocity at `t` (m/s).
    pub wind: Vector3<f64>,
    /// Total energy (J).
    pub energy: f64,
    /// Controller's Lyapunov value, where it defines one.
    pub lyapunov: Option<f64>,
    /// The measurement the controller used for the input held at `t` (sensors on only).
    pub measured: Option<State>,
    /// Rotor speeds, commands, saturation and quaternion (rigid-body plant only).
    pub rotors: Option<RotorSample>,
    /// The attitude error terms of the held command's sample (geometric laws only).
    pub attitude: Option<AttitudeError>,
}

/// A run kept in memory: the log and the outcome.
#[derive(Debug, Clone)]
pub struct RunResult {
    /// Logged samples.
    pub samples: Vec<Sample>,
    /// How it ended, with its metrics.
    pub outcome: Outcome,
}

/// The system being flown: model, wind field and aerodynamic force.
pub struct Plant<'a> {
    /// The model.
    pub model: &'a Quadrotor,
    /// The air velocity field.
    pub wind: &'a dyn WindField,
    /// The aerodynamic force model.
    pub aero: &'a Aero,
}

impl<'a> Plant<'a> {
    /// This plant as the engine's design model in lanes, at one lane ([`ModelPlant`]).
    pub fn lanes(&self) -> ModelPlant<'a, f64> {
        ModelPlant::single(self.model, self.wind, self.aero)
    }

    /// The state derivative with the held input `u` at time `t`.
    pub fn derivative(&self, t: f64, x: &State, u: &Input) -> Result<State, ModelError> {
        self.model
            .state_derivative(x, u, &self.external_force(t, x))
    }

    /// The aerodynamic force at time `t` on the vehicle in state `x` (in the wind then).
    #[inline]
    fn external_force(&self, t: f64, x: &State) -> Vector3<f64> {
        let v = Vector3::new(x[6], x[7], x[8]);
        self.aero.force(&self.wind.velocity(t), &v)
    }
}

/// The number of samples a run logs (for pre-sizing buffers).
pub fn log_len(cfg: &Simulation) -> usize {
    let stride = cfg.log_stride.max(1);
    cfg.steps / stride + 1 + usize::from(!cfg.steps.is_multiple_of(stride))
}

/// Where the logged samples of a run go: a vector in memory, a CSV file written as the run
/// goes, a decimating recorder, or nowhere.
pub trait SampleSink {
    /// Why a sample could not be taken (for example a full disk).
    type Error;
    /// Whether the sink takes samples (default `true`; [`Discard`] does not, and the loop then
    /// builds none: it still checks each logged instant and counts its rows).
    const KEEPS: bool = true;
    /// Takes one logged sample.
    fn push(&mut self, s: &Sample) -> Result<(), Self::Error>;
}

impl SampleSink for Vec<Sample> {
    type Error = std::convert::Infallible;
    #[inline]
    fn push(&mut self, s: &Sample) -> Result<(), Self::Error> {
        Vec::push(self, *s);
        Ok(())
    }
}

/// A sink that drops every sample (metrics only).
#[derive(Debug, Clone, Copy, Default)]
pub struct Discard;

impl SampleSink for Discard {
    type Error = std::convert::Infallible;
    const KEEPS: bool = false;
    #[inline]
    fn push(&mut self, _s: &Sample) -> Result<(), Self::Error> {
        Ok(())
    }
}

/// How a run ended, with its metrics (accumulated at every step, whatever was logged).
#[derive(Debug, Clone)]
pub struct Outcome {
    /// Why the run ended.
    pub status: Status,
    /// Time of the last valid state (s).
    pub end_time: f64,
    /// The last state reached (the offending one for an early stop where it is finite).
    pub final_state: State,
    /// The metrics.
    pub metrics: Metrics,
    /// Number of samples logged.
    pub rows: usize,
    /// Rotor-level metrics (rigid-body plant only).
    pub rotors: Option<RotorMetrics>,
    /// The largest tilt (angle between body and world `z`) of any state flown (rad).
    pub max_tilt: f64,
    /// For [`Status::LawFailed`], the law's error when it gave one (a custom law's reason, a
    /// Python law's traceback).
    pub law_error: Option<String>,
}

impl Outcome {
    /// The status's one-line description ([`Status::describe`]), followed by the law's error
    /// when it gave one.
    pub fn status_message(&self) -> String {
        match &self.law_error {
            Some(e) => format!("{}: {e}", self.status.describe()),
            None => self.status.describe(),
        }
    }
}

impl Dynamics for Plant<'_> {
    type X = State;
    type Command = Input;

    #[inline]
    fn observe(&self, x: &State) -> State {
        *x
    }

    fn hover_input(&self) -> Input {
        self.model.hover_input()
    }

    fn initial_command(&self) -> Input {
        self.model.hover_input()
    }

    #[inline]
    fn command(&self, _t: f64, u: &Input, _seen: &State) -> Option<Held<Input>> {
        Some(Held {
            command: *u,
            input: *u,
            saturated: false,
        })
    }

    /// Generalized forces, and a body wrench as `τ_η = W(η)ᵀ τ_B` at the attitude seen.
    fn accepts(&self) -> &'static [CommandKind] {
        MODEL_ACCEPTS
    }

    fn apply(&self, t: f64, cmd: &Command, seen: &Observation) -> Option<Held<Input>> {
        match cmd {
            Command::Generalized(u) => self.command(t, u, &seen.euler),
            Command::Wrench { thrust, moment } => {
                let u = wrench_to_generalized(*thrust, moment, &seen.euler);
                self.command(t, &u, &seen.euler)
            }
            Command::RotorSpeeds(_) => None,
        }
    }

    /// One RK4 step ([`integrate::rk4_model`] at `f64`, the engine's step for one vehicle):
    /// the wind and the aerodynamic force at each stage time.
    #[inline]
    fn step(&self, t: f64, x: &State, u: &Input, dt: f64) -> Result<State, StepError> {
        let times = crate::lanes::rk4_times(t, dt);
        let (next, fail) =
            integrate::rk4_model(self.model, &crate::model::Trig::of(x), x, u, dt, |i, y| {
                self.external_force(times[i], y)
            });
        if fail.singular {
            Err(StepError::Singularity { theta: fail.theta })
        } else if fail.nonfinite {
            Err(StepError::Diverged)
        } else {
            Ok(next)
        }
    }

    #[inline]
    fn is_finite(x: &State) -> bool {
        x.iter().all(|v| v.is_finite())
    }

    fn energy(&self, x: &State) -> f64 {
        self.model.energy_of(x)
    }

    fn wind(&self, t: f64) -> Vector3<f64> {
        self.wind.velocity(t)
    }
}

/// The rotor-level metrics of a rigid-body run.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Default)]
pub struct RotorMetrics {
    /// Control samples held over at least one step (the sample at the final instant is logged
    /// but never applied, and not counted).
    pub control_samples: u64,
    /// Fraction of those control samples whose request was limited.
    pub saturated_fraction: f64,
    /// The largest rotor speed that acted (rad/s): over every step, the speeds at its start and
    /// end under the command held over it (a command sampled at the final instant never acts).
    pub peak_rotor_speed: f64,
    /// `∫ Σ k_Q Ω_i³ dt` over the run (J): the mechanical power the rotors spend against their
    /// drag torque, by the trapezoid rule on the acting speeds of each step.
    pub rotor_energy_j: f64,
}

/// What a flight counts as it goes besides the metrics accumulator: the peak tilt, and the
/// rotor-level figures of [`RotorMetrics`] (rigid-body plant only).
#[derive(Default)]
pub(crate) struct Tally {
    tilt: envelope::PeakTilt,
    samples: u64,
    saturated: u64,
    peak: f64,
    energy: f64,
    any: bool,
}

impl Tally {
    fn finish(&self) -> Option<RotorMetrics> {
        self.any.then(|| RotorMetrics {
            control_samples: self.samples,
            saturated_fraction: if self.samples > 0 {
                self.saturated as f64 / self.samples as f64
            } else {
                0.0
            },
            peak_rotor_speed: self.peak,
            rotor_energy_j: self.energy,
        })
    }
}

/// Flies `controller` on `plant` from `x0` following `reference`, feeding the logged samples to
/// `sink` and the metrics accumulator `acc` at every step. On an early stop the last finite
/// state is logged too. A sink error ends the run and is returned. (The design model flown
/// alone in the engine, [`engine::fly_one`], without sensors.)
pub fn simulate_into<S: SampleSink>(
    plant: &Plant<'_>,
    controller: &dyn Controller,
    reference: &Reference,
    x0: &State,
    cfg: &Simulation,
    acc: Accumulator,
    sink: &mut S,
) -> Result<Outcome, S::Error> {
    let model = plant.lanes();
    let flight = engine::Flight {
        controller,
        reference,
        x0: *x0,
        acc,
        sensors: None,
        inputs: None,
        sink,
    };
    engine::fly_one(&model, cfg, flight)
}

/// The status of a new state `x` at `t` past one of the limits: the singularity guard on `|θ|`
/// (`guard`, where Euler angles are needed), then the envelope against the held reference
/// `x_ref`. One rule for both engines.
#[inline]
pub fn limit_status(
    guard: Option<f64>,
    envelope: &Envelope,
    t: f64,
    x: &State,
    x_ref: &State,
) -> Option<Status> {
    if let Some(g) = guard
        && x[4].abs() > g
    {
        return Some(Status::Singularity { t, theta: x[4] });
    }
    envelope.check(x, x_ref).map(|b| match b {
        Breach::Crashed(z) => Status::Crashed { t, z },
        Breach::Lost(reason, value) => Status::Lost { t, reason, value },
    })
}

/// [`simulate_into`] with every logged sample kept in memory.
pub fn simulate(
    plant: &Plant<'_>,
    controller: &dyn Controller,
    reference: &Reference,
    x0: &State,
    cfg: &Simulation,
    acc: Accumulator,
) -> RunResult {
    let mut samples = Vec::with_capacity(log_len(cfg));
    let outcome = match simulate_into(plant, controller, reference, x0, cfg, acc, &mut samples) {
        Ok(o) => o,
        Err(never) => match never {},
    };
    RunResult { samples, outcome }
}

/// The largest number of integration steps a run may ask for.
pub const MAX_STEPS: u64 = 200_000_000;

/// Whether `value` is a whole multiple `n ≥ 1` of `dt`, to a millionth of a step (an absolute
/// tolerance in time, plus the rounding of `n · dt` itself).
fn whole_multiple(value: f64, dt: f64) -> Option<u64> {
    let n = (value / dt).round();
    if !(n >= 1.0) || n > MAX_STEPS as f64 * 2.0 {
        return None;
    }
    let err = (n * dt - value).abs();
    let tol = 1e-6 * dt + 4.0 * f64::EPSILON * value.abs();
    (err <= tol).then_some(n as u64)
}

fn default_guard_deg() -> f64 {
    85.0
}

fn default_stride() -> usize {
    1
}

/// `[simulation]`: the numerics of a run, as written in a scenario file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SimulationConfig {
    /// RK4 step (s).
    pub dt: f64,
    /// Controller sample period (s), a whole multiple of `dt`.
    pub control_period: f64,
    /// Final time (s), a whole multiple of `dt`.
    pub duration: f64,
    /// Log every this many steps (default 1; the first and last states are always logged).
    #[serde(default = "default_stride")]
    pub log_stride: usize,
    /// Stop when `|θ|` exceeds this (deg; default 85).
    #[serde(default = "default_guard_deg")]
    pub singularity_guard_deg: f64,
    /// Seed of everything random in the run (turbulence, sensor noise; default 0).
    #[serde(default)]
    pub seed: u64,
}

impl SimulationConfig {
    /// The validated numerics; keys relative to `[simulation]`.
    pub fn validate(&self) -> Result<Simulation, Invalid> {
        let dt = positive("dt", self.dt)?;
        let period = positive("control_period", self.control_period)?;
        let duration = positive("duration", self.duration)?;
        let every = whole_multiple(period, dt).ok_or_else(|| {
            Invalid::new(
                "control_period",
                period,
                format!(
                    "a whole multiple of dt = {} s (found {} times dt)",
                    g4(dt),
                    g4(period / dt)
                ),
            )
        })?;
        let steps_f = (duration / dt).round();
        if steps_f > MAX_STEPS as f64 {
            return Err(Invalid::new(
                "duration",
                duration,
                format!("at most {MAX_STEPS} steps of dt; this asks for {steps_f:.3e} steps"),
            ));
        }
        let steps = whole_multiple(duration, dt).ok_or_else(|| {
            Invalid::new(
                "duration",
                duration,
                format!(
                    "a whole multiple of dt = {} s (found {} times dt)",
                    g4(dt),
                    g4(duration / dt)
                ),
            )
        })?;
        if self.log_stride == 0 {
            return Err(Invalid::new("log_stride", 0, "a whole number >= 1"));
        }
        let guard_deg = self.singularity_guard_deg;
        if !(guard_deg > 0.0 && guard_deg < 90.0) {
            return Err(Invalid::new(
                "singularity_guard_deg",
                guard_deg,
                "a number in (0, 90) degrees",
            ));
        }
        Ok(Simulation {
            dt,
            control_every: every as usize,
            steps: steps as usize,
            log_stride: self.log_stride,
            singularity_guard: guard_deg.to_radians(),
            envelope: Envelope::default(),
        })
    }
}

/// Which plant a run flies (`[plant] kind`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum PlantKind {
    /// The Euler-Lagrange design model itself (`docs/model.md` §2), with the scenario's
    /// thrust model: the paper's setting.
    #[default]
    Model,
    /// The rotor-level Newton-Euler rigid body (`docs/model.md` §8): rotor speeds as states,
    /// allocation with saturation, motor lag, drag.
    RigidBody,
}

impl PlantKind {
    /// The name in files and outputs: `model`, `rigid-body`.
    pub fn name(self) -> &'static str {
        match self {
            PlantKind::Model => "model",
            PlantKind::RigidBody => "rigid-body",
        }
    }
}

/// How the rigid body's commands act (`[plant] actuation`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Actuation {
    /// Through the four rotors: allocation, saturation, motor lag (the default).
    #[default]
    Rotors,
    /// The commanded collective thrust and body moments act on the body as they are: no
    /// rotors, no saturation, the thrust may be negative ([`WrenchBodyPlant`]).
    Wrench,
}

impl Actuation {
    /// The name in files: `rotors`, `wrench`.
    pub fn name(self) -> &'static str {
        match self {
            Actuation::Rotors => "rotors",
            Actuation::Wrench => "wrench",
        }
    }
}

/// `[plant]`: the system flown (default: the design model).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PlantConfig {
    /// `model` (default) or `rigid-body`.
    pub kind: PlantKind,
    /// How the rigid body resolves requests its rotors cannot meet: `attitude-first`
    /// (default), `thrust-first` or `clip` (`docs/model.md` §8.3; ignored by the model plant).
    pub saturation: SaturationPolicy,
    /// How the rigid body is actuated: `rotors` (default) or `wrench` (rigid-body plant
    /// only).
    #[serde(skip_serializing_if = "is_rotors")]
    pub actuation: Actuation,
}

fn is_rotors(a: &Actuation) -> bool {
    *a == Actuation::Rotors
}

impl PlantConfig {
    /// The plant's name in messages: `model`, `rigid-body`, `rigid-body (actuation =
    /// "wrench")`.
    pub fn describe(&self) -> String {
        match (self.kind, self.actuation) {
            (PlantKind::RigidBody, Actuation::Wrench) => {
                "rigid-body (actuation = \"wrench\")".to_string()
            }
            (k, _) => k.name().to_string(),
        }
    }

    /// The command kinds the plant accepts (the lists its [`Dynamics`] impl declares).
    pub fn accepts(&self) -> &'static [CommandKind] {
        match (self.kind, self.actuation) {
            (PlantKind::Model, _) => MODEL_ACCEPTS,
            (PlantKind::RigidBody, Actuation::Rotors) => ROTORS_ACCEPTS,
            (PlantKind::RigidBody, Actuation::Wrench) => WRENCH_ACCEPTS,
        }
    }

    /// Whether every key is at its default (then the table is left out of generated TOML).
    pub fn is_default(&self) -> bool {
        *self == PlantConfig::default()
    }
}

/// `[initial]`: the initial state (default: at rest at the origin, level).
#[serde_with::skip_serializing_none]
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct InitialConfig {
    /// `[x, y, z]` (m).
    #[serde(default, deserialize_with = "crate::validate::exact")]
    pub position: [f64; 3],
    /// `[ψ, θ, φ]` (rad).
    #[serde(default, deserialize_with = "crate::validate::exact")]
    pub attitude: [f64; 3],
    /// `[ẋ, ẏ, ż]` (m/s).
    #[serde(default, deserialize_with = "crate::validate::exact")]
    pub velocity: [f64; 3],
    /// `[ψ̇, θ̇, φ̇]` (rad/s).
    #[serde(default, deserialize_with = "crate::validate::exact")]
    pub euler_rates: [f64; 3],
    /// Initial rotor speeds `[Ω₁, Ω₂, Ω₃, Ω₄]` (rad/s) of the rigid-body plant (default: the
    /// hover speeds; ignored by the model plant).
    #[serde(default, deserialize_with = "crate::validate::exact_opt")]
    pub rotor_speeds: Option<[f64; 4]>,
}

impl InitialConfig {
    /// The initial state; `|θ|` must be below `guard` (rad). Keys relative to `[initial]`.
    pub fn validate(&self, guard: f64) -> Result<State, Invalid> {
        let p = finite3("position", &self.position)?;
        let a = finite3("attitude", &self.attitude)?;
        let v = finite3("velocity", &self.velocity)?;
        let r = finite3("euler_rates", &self.euler_rates)?;
        if !(a[1].abs() < guard) {
            return Err(Invalid::new(
                "attitude[1]",
                a[1],
                format!(
                    "|theta| below the singularity guard {:.4} rad ({} deg)",
                    guard,
                    guard.to_degrees()
                ),
            ));
        }
        Ok(State::from_column_slice(&[
            p[0], p[1], p[2], a[0], a[1], a[2], v[0], v[1], v[2], r[0], r[1], r[2],
        ]))
    }
}
