//! Metrics of a logged run (SPEC §5).

use crate::control::Weights;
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
/// torques in N·m.
#[derive(Debug, Clone, PartialEq, Serialize, Default)]
pub struct Metrics {
    /// RMS over the logged samples of the Euclidean position error `|p − p_ref|` (m).
    pub rms_position_error: f64,
    /// Maximum Euclidean position error (m).
    pub max_position_error: f64,
    /// Position error at the last logged sample (m).
    pub final_position_error: f64,
    /// Maximum `|angle|` per axis (rad).
    pub max_abs_angle_rad: Axes,
    /// Maximum `|angle|` per axis (deg).
    pub max_abs_angle_deg: Axes,
    /// Maximum `|u − m g|` (N).
    pub max_abs_thrust_deviation: f64,
    /// Maximum `|τ|` per axis (N·m).
    pub max_abs_torque: Axes,
    /// The paper's cost `J = ½ ∫ (x̄ᵀ Q x̄ + δuᵀ R δu) dt`, trapezoidal over the logged samples.
    pub cost_j: f64,
    /// For a run with a gust: the maximum Euclidean position error while the gust blows (m).
    pub max_position_deviation_during_gust: Option<f64>,
    /// For a run with a gust: the maximum Euclidean position error before the gust (m), from
    /// `settle_time` to the onset.
    pub max_position_deviation_before_gust: Option<f64>,
    /// The largest Lyapunov value `V` logged, for controllers that define one.
    pub max_lyapunov: Option<f64>,
}

fn position_error(s: &Sample) -> f64 {
    let d = s.x.fixed_rows::<3>(0) - s.x_ref.fixed_rows::<3>(0);
    d.norm()
}

/// Computes the metrics from a log; `hover` is `[m g, 0, 0, 0]`; `gust` is the gust window
/// `(start, end)` if any, with `settle` the start of the "before the gust" window.
pub fn compute(
    samples: &[Sample],
    w: &Weights,
    hover: &Input,
    gust: Option<(f64, f64, f64)>,
) -> Metrics {
    let mut m = Metrics::default();
    if samples.is_empty() {
        return m;
    }
    let mut sum_sq = 0.0;
    let mut prev: Option<(f64, f64)> = None;
    let mut during: Option<f64> = None;
    let mut before: Option<f64> = None;
    for s in samples {
        let e = position_error(s);
        sum_sq += e * e;
        m.max_position_error = m.max_position_error.max(e);
        let ang = [s.x[3].abs(), s.x[4].abs(), s.x[5].abs()];
        m.max_abs_angle_rad.psi = m.max_abs_angle_rad.psi.max(ang[0]);
        m.max_abs_angle_rad.theta = m.max_abs_angle_rad.theta.max(ang[1]);
        m.max_abs_angle_rad.phi = m.max_abs_angle_rad.phi.max(ang[2]);
        let du: Input = s.u - hover;
        m.max_abs_thrust_deviation = m.max_abs_thrust_deviation.max(du[0].abs());
        m.max_abs_torque.psi = m.max_abs_torque.psi.max(du[1].abs());
        m.max_abs_torque.theta = m.max_abs_torque.theta.max(du[2].abs());
        m.max_abs_torque.phi = m.max_abs_torque.phi.max(du[3].abs());
        let xb: State = s.x - s.x_ref;
        let integrand = xb.dot(&(w.q * xb)) + du.dot(&(w.r * du));
        if let Some((t0, f0)) = prev {
            m.cost_j += 0.5 * 0.5 * (s.t - t0) * (f0 + integrand);
        }
        prev = Some((s.t, integrand));
        if let Some((settle, start, end)) = gust {
            if s.t >= start && s.t <= end {
                during = Some(during.map_or(e, |d: f64| d.max(e)));
            } else if s.t >= settle && s.t < start {
                before = Some(before.map_or(e, |d: f64| d.max(e)));
            }
        }
        if let Some(v) = s.lyapunov {
            m.max_lyapunov = Some(m.max_lyapunov.map_or(v.abs(), |x: f64| x.max(v.abs())));
        }
    }
    m.rms_position_error = (sum_sq / samples.len() as f64).sqrt();
    m.final_position_error = samples.last().map_or(0.0, position_error);
    m.max_abs_angle_deg = Axes {
        psi: m.max_abs_angle_rad.psi.to_degrees(),
        theta: m.max_abs_angle_rad.theta.to_degrees(),
        phi: m.max_abs_angle_rad.phi.to_degrees(),
    };
    m.max_position_deviation_during_gust = during;
    m.max_position_deviation_before_gust = before;
    m
}
