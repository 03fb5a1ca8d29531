//! The closed-loop simulator (SPEC §3).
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
use nalgebra::Vector3;
use serde::Serialize;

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

/// The outcome of a run: the log, why it ended, and the final state.
#[derive(Debug, Clone)]
pub struct RunResult {
    /// Logged samples.
    pub samples: Vec<Sample>,
    /// Why the run ended.
    pub status: Status,
    /// Time of the last valid state (s).
    pub end_time: f64,
    /// The last state reached (the offending one for an early stop where it is finite).
    pub final_state: State,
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

/// Flies `controller` on `plant` from `x0` following `reference`; appends samples to `log`
/// (cleared first; reserve [`log_len`] to keep the loop free of allocation).
pub fn simulate_into(
    plant: &Plant<'_>,
    controller: &dyn Controller,
    reference: &Reference,
    x0: &State,
    cfg: &SimConfig,
    log: &mut Vec<Sample>,
) -> (Status, f64, State) {
    log.clear();
    let dt = cfg.dt;
    let every = cfg.control_every.max(1);
    let stride = cfg.log_stride.max(1);
    let mut x = *x0;
    let mut u = plant.model.hover_input();
    let mut x_ref = reference.state(0.0);
    for k in 0..=cfg.steps {
        let t = k as f64 * dt;
        if k.is_multiple_of(every) {
            x_ref = reference.state(t);
            u = match controller.control(&x, &x_ref) {
                Ok(u) if u.iter().all(|v| v.is_finite()) => u,
                _ => return (Status::ControllerFailed { t }, t, x),
            };
        }
        if k.is_multiple_of(stride) || k == cfg.steps {
            let sample = Sample {
                t,
                x,
                u,
                x_ref,
                wind: plant.wind.velocity(t),
                energy: plant.model.energy(&x),
                lyapunov: controller.lyapunov(&x, &x_ref),
            };
            // Never log a non-finite number: an overflowing energy or V is a divergence.
            if !(sample.energy.is_finite()
                && sample.lyapunov.is_none_or(f64::is_finite)
                && sample.wind.iter().all(|v| v.is_finite()))
            {
                return (Status::Diverged { t }, t, x);
            }
            log.push(sample);
        }
        if k == cfg.steps {
            break;
        }
        let next = match rk4_step(|s, y| plant.derivative(s, y, &u), t, &x, dt) {
            Ok(n) => n,
            Err(ModelError::Singularity { theta }) => {
                return (Status::Singularity { t, theta }, t, x);
            }
            Err(_) => return (Status::Diverged { t }, t, x),
        };
        if !next.iter().all(|v| v.is_finite()) {
            return (Status::Diverged { t }, t, x);
        }
        let t_next = (k + 1) as f64 * dt;
        if next[4].abs() > cfg.singularity_guard {
            return (
                Status::Singularity {
                    t: t_next,
                    theta: next[4],
                },
                t_next,
                next,
            );
        }
        x = next;
    }
    (Status::Ok, cfg.steps as f64 * dt, x)
}

/// [`simulate_into`] with a fresh log.
pub fn simulate(
    plant: &Plant<'_>,
    controller: &dyn Controller,
    reference: &Reference,
    x0: &State,
    cfg: &SimConfig,
) -> RunResult {
    let mut samples = Vec::with_capacity(log_len(cfg));
    let (status, end_time, final_state) =
        simulate_into(plant, controller, reference, x0, cfg, &mut samples);
    RunResult {
        samples,
        status,
        end_time,
        final_state,
    }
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
