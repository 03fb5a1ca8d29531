//! Metrics of a run, accumulated inside the simulation loop at every integration step, so they
//! do not depend on how densely the run is logged (`log_stride` only thins the CSV).
//!
//! Definitions (docs/outputs.md lists every field with its unit):
//! - position error `e_k = ‖p(k dt) − p_ref‖` at every step `k = 0 … K` (the reference is the
//!   one held by the input applied from that step); RMS over the `K + 1` steps, maximum, last;
//! - peak `|angle|` per axis and peak input deviations over every step;
//! - the paper's cost `J = ½ ∫ (x̄ᵀ Q x̄ + δuᵀ R δu) dt` (eq. (7)): the state term by the
//!   trapezoid rule between consecutive steps, the input term with the value actually held over
//!   each step (zero-order hold);
//! - with a gust, the peak position error during the gust and before it (from half the onset).

use crate::control::{Weights, wrap_angle};
use crate::model::{Input, State};
use crate::sim::Sample;
use serde::Serialize;

/// Per-axis values `[ψ, θ, φ]`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Default)]
pub struct Axes {
    /// Yaw.
    pub psi: f64,
    /// Pitch.
    pub theta: f64,
    /// Roll.
    pub phi: f64,
}

/// The metrics of one run. Lengths in m, angles in rad (and deg where named), forces in N,
/// torques in N·m. A run that ended before its first step has no metrics (see
/// [`Metrics::steps`]).
#[derive(Debug, Clone, PartialEq, Serialize, Default)]
pub struct Metrics {
    /// RMS over every integration step of the Euclidean position error `|p − p_ref|` (m).
    pub rms_position_error: f64,
    /// Maximum Euclidean position error (m).
    pub max_position_error: f64,
    /// Position error at the last state (m).
    pub final_position_error: f64,
    /// Maximum `|angle|` per axis (rad).
    pub max_abs_angle_rad: Axes,
    /// Maximum `|angle|` per axis (deg).
    pub max_abs_angle_deg: Axes,
    /// Maximum `|u − m g|` (N).
    pub max_abs_thrust_deviation: f64,
    /// Maximum `|τ|` per axis (N·m).
    pub max_abs_torque: Axes,
    /// The paper's cost `J = ½ ∫ (x̄ᵀ Q x̄ + δuᵀ R δu) dt`: state term by the trapezoid rule, the
    /// input term with the held input.
    pub cost_j: f64,
    /// For a run with a gust: the maximum Euclidean position error while the gust blows (m).
    pub max_position_deviation_during_gust: Option<f64>,
    /// For a run with a gust: the maximum Euclidean position error before the gust (m), from
    /// half the onset time to the onset.
    pub max_position_deviation_before_gust: Option<f64>,
    /// The largest `|V|` at the control samples, for controllers that define a Lyapunov
    /// function.
    pub max_lyapunov: Option<f64>,
    /// Integration steps the metrics cover (`K + 1` states).
    pub steps: u64,
}

/// The time windows of a run with a gust: `(settle, start, end)`.
pub type GustWindow = (f64, f64, f64);

/// Accumulates [`Metrics`] one step at a time.
#[derive(Debug, Clone)]
pub struct Accumulator {
    q: nalgebra::SMatrix<f64, 12, 12>,
    r: nalgebra::Matrix4<f64>,
    hover: Input,
    gust: Option<GustWindow>,
    m: Metrics,
    sum_sq: f64,
    last_state_term: Option<f64>,
    held_input_term: f64,
    during: Option<f64>,
    before: Option<f64>,
    last_error: f64,
}

impl Accumulator {
    /// An empty accumulator; `hover` is `[m g, 0, 0, 0]`.
    pub fn new(w: &Weights, hover: &Input, gust: Option<GustWindow>) -> Accumulator {
        Accumulator {
            q: w.q,
            r: w.r,
            hover: *hover,
            gust,
            m: Metrics::default(),
            sum_sq: 0.0,
            last_state_term: None,
            held_input_term: 0.0,
            during: None,
            before: None,
            last_error: 0.0,
        }
    }

    /// Adds the state `x` at step time `t`, with the input `u` applied from `t` and the
    /// reference `x_ref` it was computed for; `dt` is the step. Call once per step in order.
    #[inline]
    pub fn step(&mut self, t: f64, dt: f64, x: &State, u: &Input, x_ref: &State) {
        let m = &mut self.m;
        let d = x.fixed_rows::<3>(0) - x_ref.fixed_rows::<3>(0);
        let e = d.norm();
        self.sum_sq += e * e;
        m.max_position_error = m.max_position_error.max(e);
        m.max_abs_angle_rad.psi = m.max_abs_angle_rad.psi.max(x[3].abs());
        m.max_abs_angle_rad.theta = m.max_abs_angle_rad.theta.max(x[4].abs());
        m.max_abs_angle_rad.phi = m.max_abs_angle_rad.phi.max(x[5].abs());
        let du: Input = u - self.hover;
        m.max_abs_thrust_deviation = m.max_abs_thrust_deviation.max(du[0].abs());
        m.max_abs_torque.psi = m.max_abs_torque.psi.max(du[1].abs());
        m.max_abs_torque.theta = m.max_abs_torque.theta.max(du[2].abs());
        m.max_abs_torque.phi = m.max_abs_torque.phi.max(du[3].abs());
        let mut xb: State = x - x_ref;
        xb[3] = wrap_angle(xb[3]);
        let state_term = xb.dot(&(self.q * xb));
        if let Some(prev) = self.last_state_term {
            // The interval that ends here: trapezoid for the state, held input for the input.
            m.cost_j += 0.5 * (0.5 * dt * (prev + state_term) + dt * self.held_input_term);
        }
        self.last_state_term = Some(state_term);
        self.held_input_term = du.dot(&(self.r * du));
        if let Some((settle, start, end)) = self.gust {
            if t >= start && t <= end {
                self.during = Some(self.during.map_or(e, |v: f64| v.max(e)));
            } else if t >= settle && t < start {
                self.before = Some(self.before.map_or(e, |v: f64| v.max(e)));
            }
        }
        self.last_error = e;
        m.steps += 1;
    }

    /// Adds a Lyapunov value (at a control sample).
    #[inline]
    pub fn lyapunov(&mut self, v: f64) {
        let a = v.abs();
        self.m.max_lyapunov = Some(self.m.max_lyapunov.map_or(a, |x: f64| x.max(a)));
    }

    /// The metrics so far.
    pub fn finish(&self) -> Metrics {
        let mut m = self.m.clone();
        if m.steps > 0 {
            m.rms_position_error = (self.sum_sq / m.steps as f64).sqrt();
            m.final_position_error = self.last_error;
        }
        m.max_abs_angle_deg = Axes {
            psi: m.max_abs_angle_rad.psi.to_degrees(),
            theta: m.max_abs_angle_rad.theta.to_degrees(),
            phi: m.max_abs_angle_rad.phi.to_degrees(),
        };
        m.max_position_deviation_during_gust = self.during;
        m.max_position_deviation_before_gust = self.before;
        m
    }
}

/// The metrics of a log in which every step was logged (`log_stride = 1`), for custom loops and
/// tests: the same definitions as the simulator's own accumulation.
pub fn compute(
    samples: &[Sample],
    w: &Weights,
    hover: &Input,
    gust: Option<GustWindow>,
) -> Metrics {
    let mut acc = Accumulator::new(w, hover, gust);
    for (i, s) in samples.iter().enumerate() {
        let dt = if i > 0 { s.t - samples[i - 1].t } else { 0.0 };
        acc.step(s.t, dt, &s.x, &s.u, &s.x_ref);
        if let Some(v) = s.lyapunov {
            acc.lyapunov(v);
        }
    }
    acc.finish()
}
