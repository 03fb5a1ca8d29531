//! The closed-loop simulator (docs/model.md §5).
//!
//! Fixed-step classical RK4 with step `dt`; the time of step `k` is `k * dt` (computed, never
//! accumulated). The controller is sampled at the start of each control period (every
//! `control_every` steps) with the reference evaluated at that instant, and held (zero-order
//! hold). Wind and the external force are evaluated at each RK4 stage time and state. The run
//! stops early with a [`Status`] when the state is not finite, `|θ|` passes the singularity
//! guard, or the model or controller fails.

pub mod integrate;
pub mod metrics;
pub mod reference;
pub mod step_metrics;
pub mod trajectory;
pub mod wind;

use crate::control::Controller;
use crate::model::{Input, ModelError, Quadrotor, State};
use crate::sim::integrate::rk4_step;
use crate::sim::reference::Reference;
use crate::sim::wind::{AeroForce, WindField};
use crate::validate::{Invalid, finite3, positive};
use metrics::{Accumulator, Metrics};
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

/// Why a run ended.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
#[serde(tag = "kind", rename_all = "kebab-case")]
pub enum Status {
    /// The run reached its final time.
    Ok,
    /// The state stopped being finite (the step starting at `t` produced NaN or infinity).
    Diverged {
        /// Time of the last finite state (s).
        t: f64,
    },
    /// `|θ|` passed the singularity guard.
    Singularity {
        /// Time of the state past the guard (s).
        t: f64,
        /// Its pitch (rad).
        theta: f64,
    },
    /// The controller could not be evaluated (for example `M(q)` singular).
    ControllerFailed {
        /// Time of the failed sample (s).
        t: f64,
    },
}

impl Status {
    /// `true` for [`Status::Ok`].
    pub fn is_ok(&self) -> bool {
        matches!(self, Status::Ok)
    }

    /// A one-line human description.
    pub fn describe(&self) -> String {
        match self {
            Status::Ok => "ok".to_string(),
            Status::Diverged { t } => {
                format!("diverged: the state stopped being finite after t = {t} s")
            }
            Status::Singularity { t, theta } => format!(
                "singularity: |theta| = {:.2} deg passed the guard at t = {t} s",
                theta.abs().to_degrees()
            ),
            Status::ControllerFailed { t } => format!("controller failed at t = {t} s"),
        }
    }
}

/// Numerical settings of a run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SimConfig {
    /// Integration step (s).
    pub dt: f64,
    /// The controller is sampled every this many steps (control period = `control_every * dt`).
    pub control_every: usize,
    /// Number of steps (final time = `steps * dt`).
    pub steps: usize,
    /// Log every this many steps (the initial state is always logged; so is the last state).
    pub log_stride: usize,
    /// Stop when `|θ|` exceeds this (rad).
    pub singularity_guard: f64,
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
    pub aero: &'a dyn AeroForce,
}

impl Plant<'_> {
    /// The state derivative with the held input `u` at time `t`.
    pub fn derivative(&self, t: f64, x: &State, u: &Input) -> Result<State, ModelError> {
        let v = Vector3::new(x[6], x[7], x[8]);
        let f = self.aero.force(&self.wind.velocity(t), &v);
        self.model.state_derivative(x, u, &f)
    }
}

/// The number of samples a run logs (for pre-sizing buffers).
pub fn log_len(cfg: &SimConfig) -> usize {
    let stride = cfg.log_stride.max(1);
    cfg.steps / stride + 1 + usize::from(!cfg.steps.is_multiple_of(stride))
}

/// Where the logged samples of a run go: a vector in memory, a CSV file written as the run
/// goes, a decimating recorder, or nowhere.
pub trait SampleSink {
    /// Why a sample could not be taken (for example a full disk).
    type Error;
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
}

/// Flies `controller` on `plant` from `x0` following `reference`, feeding the logged samples to
/// `sink` and the metrics accumulator `acc` at every step. On an early stop the last finite
/// state is logged too. A sink error ends the run and is returned.
pub fn simulate_into<S: SampleSink>(
    plant: &Plant<'_>,
    controller: &dyn Controller,
    reference: &Reference,
    x0: &State,
    cfg: &SimConfig,
    mut acc: Accumulator,
    sink: &mut S,
) -> Result<Outcome, S::Error> {
    let dt = cfg.dt;
    let every = cfg.control_every.max(1);
    let stride = cfg.log_stride.max(1);
    let mut x = *x0;
    let mut u = plant.model.hover_input();
    let mut x_ref = controller.reference_state(&reference.point(0.0));
    let mut rows = 0usize;
    let mut last_logged: Option<usize> = None;
    let log = |sink: &mut S,
               rows: &mut usize,
               t: f64,
               x: &State,
               u: &Input,
               x_ref: &State|
     -> Result<bool, S::Error> {
        let sample = Sample {
            t,
            x: *x,
            u: *u,
            x_ref: *x_ref,
            wind: plant.wind.velocity(t),
            energy: plant.model.energy(x),
            lyapunov: controller.lyapunov(x, x_ref),
        };
        // Never log a non-finite number: an overflowing energy or V is a divergence.
        if !(sample.energy.is_finite()
            && sample.lyapunov.is_none_or(f64::is_finite)
            && sample.wind.iter().all(|v| v.is_finite()))
        {
            return Ok(false);
        }
        sink.push(&sample)?;
        *rows += 1;
        Ok(true)
    };
    let done = |status: Status, end_time: f64, final_state: State, acc: &Accumulator, rows| {
        Ok(Outcome {
            status,
            end_time,
            final_state,
            metrics: acc.finish(),
            rows,
        })
    };
    for k in 0..=cfg.steps {
        let t = k as f64 * dt;
        if k.is_multiple_of(every) {
            let point = reference.point(t);
            x_ref = controller.reference_state(&point);
            u = match controller.control_at(&x, &point) {
                Ok(u) if u.iter().all(|v| v.is_finite()) => u,
                _ => {
                    if last_logged != Some(k) {
                        log(sink, &mut rows, t, &x, &u, &x_ref)?;
                    }
                    return done(Status::ControllerFailed { t }, t, x, &acc, rows);
                }
            };
            if let Some(v) = controller.lyapunov(&x, &x_ref)
                && v.is_finite()
            {
                acc.lyapunov(v, &x_ref, &plant.wind.velocity(t));
            }
        }
        if k.is_multiple_of(stride) || k == cfg.steps {
            if !log(sink, &mut rows, t, &x, &u, &x_ref)? {
                return done(Status::Diverged { t }, t, x, &acc, rows);
            }
            last_logged = Some(k);
        }
        acc.step(t, if k == 0 { 0.0 } else { dt }, &x, &u, &x_ref);
        if k == cfg.steps {
            break;
        }
        let next = rk4_step(|s, y| plant.derivative(s, y, &u), t, &x, dt);
        let next = match next {
            Ok(n) if n.iter().all(|v| v.is_finite()) => n,
            Ok(_) | Err(_) => {
                if last_logged != Some(k) {
                    log(sink, &mut rows, t, &x, &u, &x_ref)?;
                }
                let status = match next {
                    Err(ModelError::Singularity { theta }) => Status::Singularity { t, theta },
                    _ => Status::Diverged { t },
                };
                return done(status, t, x, &acc, rows);
            }
        };
        let t_next = (k + 1) as f64 * dt;
        if next[4].abs() > cfg.singularity_guard {
            // The state past the guard is finite: it is the last state, logged and measured.
            if last_logged != Some(k) {
                log(sink, &mut rows, t, &x, &u, &x_ref)?;
            }
            if log(sink, &mut rows, t_next, &next, &u, &x_ref)? {
                acc.step(t_next, dt, &next, &u, &x_ref);
            }
            return done(
                Status::Singularity {
                    t: t_next,
                    theta: next[4],
                },
                t_next,
                next,
                &acc,
                rows,
            );
        }
        x = next;
    }
    done(Status::Ok, cfg.steps as f64 * dt, x, &acc, rows)
}

/// [`simulate_into`] with every logged sample kept in memory.
pub fn simulate(
    plant: &Plant<'_>,
    controller: &dyn Controller,
    reference: &Reference,
    x0: &State,
    cfg: &SimConfig,
    acc: Accumulator,
) -> RunResult {
    let mut samples = Vec::with_capacity(log_len(cfg));
    let outcome = match simulate_into(plant, controller, reference, x0, cfg, acc, &mut samples) {
        Ok(o) => o,
        Err(never) => match never {},
    };
    RunResult { samples, outcome }
}

/// One closed-loop step: sample the controller at `(t, x)` against `x_ref`, then one RK4 step
/// of `dt` with that input held. Returns the new state and the input used. The building block
/// of [`simulate_into`] when the control period equals `dt`, exposed for benchmarks and custom
/// loops.
pub fn closed_loop_step(
    plant: &Plant<'_>,
    controller: &dyn Controller,
    x: &State,
    x_ref: &State,
    t: f64,
    dt: f64,
) -> Result<(State, Input), ModelError> {
    let u = controller.control(x, x_ref)?;
    let next = rk4_step(|s, y| plant.derivative(s, y, &u), t, x, dt)?;
    Ok((next, u))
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
    pub fn validate(&self) -> Result<SimConfig, Invalid> {
        let dt = positive("dt", self.dt)?;
        let period = positive("control_period", self.control_period)?;
        let duration = positive("duration", self.duration)?;
        let every = whole_multiple(period, dt).ok_or_else(|| {
            Invalid::new(
                "control_period",
                period,
                format!(
                    "a whole multiple of dt = {dt} s (found {} times dt)",
                    period / dt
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
                    "a whole multiple of dt = {dt} s (found {} times dt)",
                    duration / dt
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
        Ok(SimConfig {
            dt,
            control_every: every as usize,
            steps: steps as usize,
            log_stride: self.log_stride,
            singularity_guard: guard_deg.to_radians(),
        })
    }
}

/// `[initial]`: the initial state (default: at rest at the origin, level).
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
