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

use crate::control::Weights;
use crate::control::lanes::state_error;
use crate::lanes::{Lanes, Mask, all_finite, finite, pack};
use crate::model::{Input, State};
use crate::sim::Sample;
mod rest;
pub mod step;

use nalgebra::{SMatrix, SVector, SimdBool, Vector3, Vector4};
use rest::{RestL, WindowL};
use serde::Serialize;
use step::Polyline;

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

impl Axes {
    /// Of `[ψ, θ, φ]`.
    fn of(v: [f64; 3]) -> Axes {
        Axes {
            psi: v[0],
            theta: v[1],
            phi: v[2],
        }
    }

    /// Each in degrees (the value in radians).
    fn to_degrees(self) -> Axes {
        Axes::of([self.psi, self.theta, self.phi].map(f64::to_degrees))
    }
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
    /// RMS over every integration step of the distance from the reference path (the polyline
    /// through the set-points, or the trajectory sampled densely): the nearest point of the
    /// whole path, not the moving reference point (m).
    pub rms_path_deviation: f64,
    /// Maximum distance from the reference path (m).
    pub max_path_deviation: f64,
    /// RMS over every step of each input's deviation from hover `[u − m g, τ_ψ, τ_θ, τ_φ]`
    /// (N, N m).
    pub rms_input_deviation: Inputs,
    /// Control effort `∫ |δu_i| dt` per input (N s, N m s), with the held inputs.
    pub control_effort: Inputs,
    /// For controllers with a Lyapunov function: the fraction of consecutive control samples
    /// with the reference and the wind unchanged at which `V` increased by more than the
    /// tolerance (relative `lyapunov_tolerance` of `[metrics]`). `None` without such samples.
    pub lyapunov_increase_fraction: Option<f64>,
    /// How many sample pairs that fraction is over.
    pub lyapunov_pairs_checked: u64,
    /// Step responses, one per set-point change of `x`, `y`, `z` or `ψ`.
    pub step_responses: Vec<StepResponse>,
    /// Metrics per named window (`[[metrics.windows]]`, and `gust` for a gust).
    pub windows: Vec<WindowMetrics>,
}

/// One value per input `[u, τ_ψ, τ_θ, τ_φ]`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Default)]
pub struct Inputs {
    /// Thrust (N, or N s).
    pub u: f64,
    /// Yaw torque (N m, or N m s).
    pub tau_psi: f64,
    /// Pitch torque.
    pub tau_theta: f64,
    /// Roll torque.
    pub tau_phi: f64,
}

impl Inputs {
    fn from(v: &Input) -> Inputs {
        Inputs {
            u: v[0],
            tau_psi: v[1],
            tau_theta: v[2],
            tau_phi: v[3],
        }
    }
}

/// The response to one set-point step of one coordinate (times in s from the step; the
/// coordinate in m or rad).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct StepResponse {
    /// `x`, `y`, `z` or `psi`.
    pub coordinate: &'static str,
    /// When the set-point changed (s).
    pub time: f64,
    /// The set-point before (m or rad).
    pub from: f64,
    /// The set-point after.
    pub to: f64,
    /// Until when it held (the next change of this coordinate or the end of the run, s).
    pub until: f64,
    /// 10–90 % rise time (s), if reached.
    pub rise_time: Option<f64>,
    /// Settling time into each band of `settling_bands` (s), `None` if not settled.
    pub settling_time: Vec<Option<f64>>,
    /// The bands (fractions of the step).
    pub settling_bands: Vec<f64>,
    /// Overshoot beyond the new set-point (% of the step; 0 if none).
    pub overshoot_percent: f64,
    /// `to − mean(coordinate)` over the last `steady_state_window` seconds before `until`.
    pub steady_state_error: Option<f64>,
}

/// Metrics over a named time window `[start, end]`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct WindowMetrics {
    /// Its name.
    pub name: String,
    /// Start (s).
    pub start: f64,
    /// End (s).
    pub end: f64,
    /// RMS position error over the steps in the window (m); `None` if it holds no step.
    pub rms_position_error: Option<f64>,
    /// Maximum position error (m).
    pub max_position_error: Option<f64>,
    /// Maximum distance from the reference path (m).
    pub max_path_deviation: Option<f64>,
    /// The share of `J` accumulated in the window.
    pub cost_j: f64,
    /// Maximum `|angle|` per axis (deg).
    pub max_abs_angle_deg: Axes,
}

fn default_bands() -> Vec<f64> {
    vec![0.02, 0.05]
}
fn default_ss_window() -> f64 {
    1.0
}
fn default_lyap_tol() -> f64 {
    1e-9
}
fn default_path_points() -> usize {
    512
}

/// A named window of `[[metrics.windows]]`.
#[derive(Debug, Clone, PartialEq, Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WindowConfig {
    /// Name (appears in outputs).
    pub name: String,
    /// Start (s).
    pub start: f64,
    /// End (s), `>= start`.
    pub end: f64,
}

/// `[metrics]`: settings of the metrics a run reports.
#[derive(Debug, Clone, PartialEq, Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MetricsConfig {
    /// Named windows (a gust adds `gust` by itself).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub windows: Vec<WindowConfig>,
    /// Settling bands as fractions of the step (default `[0.02, 0.05]`).
    #[serde(default = "default_bands")]
    pub settling_bands: Vec<f64>,
    /// Window of the steady-state error, before the next step or the end (s, default 1).
    #[serde(default = "default_ss_window")]
    pub steady_state_window: f64,
    /// Tolerance of a `V` increase, relative to the largest `V` of the run so far (default
    /// 1e-9).
    #[serde(default = "default_lyap_tol")]
    pub lyapunov_tolerance: f64,
    /// Points of a trajectory's sampled path for the path deviation (default 512).
    #[serde(default = "default_path_points")]
    pub path_points: usize,
}

impl Default for MetricsConfig {
    fn default() -> Self {
        MetricsConfig {
            windows: Vec::new(),
            settling_bands: default_bands(),
            steady_state_window: default_ss_window(),
            lyapunov_tolerance: default_lyap_tol(),
            path_points: default_path_points(),
        }
    }
}

impl MetricsConfig {
    /// Checks the settings for a run of `duration` seconds; keys relative to `[metrics]`.
    pub fn validate(&self, duration: f64) -> Result<(), crate::validate::Invalid> {
        use crate::validate::{Invalid, finite, non_negative, positive};
        for (i, w) in self.windows.iter().enumerate() {
            if w.name.trim().is_empty() {
                return Err(Invalid::new(format!("windows[{i}].name"), "\"\"", "a name"));
            }
            non_negative(&format!("windows[{i}].start"), w.start)?;
            finite(&format!("windows[{i}].end"), w.end)?;
            if !(w.end >= w.start) {
                return Err(Invalid::new(
                    format!("windows[{i}].end"),
                    w.end,
                    format!("a time >= start ({} s)", w.start),
                ));
            }
            if !(w.start <= duration) {
                return Err(Invalid::new(
                    format!("windows[{i}].start"),
                    w.start,
                    format!("a time within the run, 0 to {duration} s"),
                ));
            }
        }
        for (i, b) in self.settling_bands.iter().enumerate() {
            if !(*b > 0.0 && *b < 1.0) {
                return Err(Invalid::new(
                    format!("settling_bands[{i}]"),
                    b,
                    "a fraction in (0, 1)",
                ));
            }
        }
        positive("steady_state_window", self.steady_state_window)?;
        non_negative("lyapunov_tolerance", self.lyapunov_tolerance)?;
        if !(2..=100_000).contains(&self.path_points) {
            return Err(Invalid::new(
                "path_points",
                self.path_points,
                "2 to 100000 points",
            ));
        }
        Ok(())
    }
}

/// The time windows of a run with a gust: `(settle, start, end)`.
pub type GustWindow = (f64, f64, f64);

const COORDS: [&str; 4] = ["x", "y", "z", "psi"];

/// A settling band of a [`Tracker`]: its half-width (a fraction of the step) and when the
/// response last entered it (`None` while outside).
#[derive(Debug, Clone, Copy)]
struct Band {
    width: f64,
    entered: Option<f64>,
}

/// The online step-response tracker of one coordinate (allocated once, reused per step).
#[derive(Debug, Clone)]
struct Tracker {
    active: bool,
    t_s: f64,
    y0: f64,
    y1: f64,
    t10: Option<f64>,
    t90: Option<f64>,
    peak: f64,
    /// The settling bands, each with when the response last entered it.
    bands: Vec<Band>,
    prev: (f64, f64),
    /// `norm(prev.1)`, kept rather than recomputed (the same division of the same numbers).
    prev_n: f64,
    ring: Vec<f64>,
    ring_len: usize,
    ring_pos: usize,
}

impl Tracker {
    fn new(bands: &[f64], ring: usize) -> Tracker {
        Tracker {
            active: false,
            t_s: 0.0,
            y0: 0.0,
            y1: 0.0,
            t10: None,
            t90: None,
            peak: f64::NEG_INFINITY,
            bands: bands
                .iter()
                .map(|&width| Band {
                    width,
                    entered: None,
                })
                .collect(),
            prev: (0.0, 0.0),
            prev_n: 0.0,
            ring: vec![0.0; ring.max(1)],
            ring_len: 0,
            ring_pos: 0,
        }
    }

    fn start(&mut self, t: f64, y0: f64, y1: f64, y: f64) {
        self.active = true;
        self.t_s = t;
        self.y0 = y0;
        self.y1 = y1;
        self.t10 = None;
        self.t90 = None;
        self.peak = f64::NEG_INFINITY;
        self.bands.iter_mut().for_each(|b| b.entered = None);
        self.prev = (t, y);
        self.prev_n = self.norm(y);
        self.ring_len = 0;
        self.ring_pos = 0;
    }

    fn norm(&self, y: f64) -> f64 {
        (y - self.y0) / (self.y1 - self.y0)
    }

    #[inline]
    fn add(&mut self, t: f64, y: f64) {
        let yn = self.norm(y);
        let (tp, ynp) = (self.prev.0, self.prev_n);
        let cross = |level: f64| {
            if yn == ynp {
                t
            } else {
                tp + (t - tp) * ((level - ynp) / (yn - ynp)).clamp(0.0, 1.0)
            }
        };
        // Once `t90` is found `t10` is too (it is taken first, at the same or an earlier step).
        if self.t90.is_none() {
            if self.t10.is_none() && yn >= 0.1 {
                self.t10 = Some(cross(0.1));
            }
            if yn >= 0.9 {
                self.t90 = Some(cross(0.9));
            }
        }
        self.peak = self.peak.max(yn);
        let off = (yn - 1.0).abs();
        for band in self.bands.iter_mut() {
            let b = band.width;
            let inside = off <= b;
            match (band.entered, inside) {
                (Some(_), false) => band.entered = None,
                (None, true) => {
                    let edge = if ynp < 1.0 { 1.0 - b } else { 1.0 + b };
                    band.entered = Some(if t == self.t_s { t } else { cross(edge) });
                }
                _ => {}
            }
        }
        let cap = self.ring.len();
        self.ring[self.ring_pos] = y;
        self.ring_pos += 1;
        if self.ring_pos == cap {
            self.ring_pos = 0;
        }
        self.ring_len = (self.ring_len + 1).min(cap);
        self.prev = (t, y);
        self.prev_n = yn;
    }

    fn finish(&mut self, coord: usize, until: f64) -> StepResponse {
        self.active = false;
        let rise_time = match (self.t10, self.t90) {
            (Some(a), Some(b)) => Some(b - a),
            _ => None,
        };
        let mean = if self.ring_len > 0 {
            let n = self.ring_len;
            let cap = self.ring.len();
            let sum: f64 = (0..n)
                .map(|i| self.ring[(self.ring_pos + cap - 1 - i) % cap])
                .sum();
            Some(sum / n as f64)
        } else {
            None
        };
        StepResponse {
            coordinate: COORDS[coord],
            time: self.t_s,
            from: self.y0,
            to: self.y1,
            until,
            rise_time,
            settling_time: self
                .bands
                .iter()
                .map(|b| b.entered.map(|t| t - self.t_s))
                .collect(),
            settling_bands: self.bands.iter().map(|b| b.width).collect(),
            overshoot_percent: (self.peak - 1.0).max(0.0) * 100.0,
            steady_state_error: mean.map(|m| self.y1 - m),
        }
    }
}

/// The weights of the cost `J` and the hover input, over any lane type (one value per lane).
#[derive(Debug, Clone)]
pub struct WeightsL<T: Lanes> {
    q: SMatrix<T, 12, 12>,
    r: SMatrix<T, 4, 4>,
    /// The diagonals of `Q` and `R` when they are diagonal (the usual case): `Q x̄` is then
    /// `diag(Q) ∘ x̄`, the same numbers as the full product for a finite `x̄`.
    q_diag: Option<SVector<T, 12>>,
    r_diag: Option<Vector4<T>>,
    hover: Vector4<T>,
}

impl<T: Lanes> WeightsL<T> {
    /// The weights of up to `T::LANES` vehicles in lanes (lanes past the end repeat the last).
    pub fn pack(w: &[&WeightsL<f64>]) -> Option<WeightsL<T>> {
        let n = w.len();
        let first = w.first()?;
        let l = |i: usize| w[i.min(n - 1)];
        let all_q = first.q_diag.is_some() && w.iter().all(|x| x.q_diag.is_some());
        let all_r = first.r_diag.is_some() && w.iter().all(|x| x.r_diag.is_some());
        Some(WeightsL {
            q: SMatrix::from_fn(|r, c| pack(|i| l(i).q[(r, c)])),
            r: SMatrix::from_fn(|r, c| pack(|i| l(i).r[(r, c)])),
            q_diag: all_q
                .then(|| SVector::from_fn(|r, _| pack(|i| l(i).q_diag.map_or(0.0, |d| d[r])))),
            r_diag: all_r
                .then(|| Vector4::from_fn(|r, _| pack(|i| l(i).r_diag.map_or(0.0, |d| d[r])))),
            hover: Vector4::from_fn(|r, _| pack(|i| l(i).hover[r])),
        })
    }
}

/// `vᵀ Q v`, by `Q`'s diagonal `diag` when it is diagonal and `v` is finite (the same numbers
/// as the full product for a finite `v`), else by the full product. The diagonal's sum is
/// finite only if every entry of `v` is (an infinite or NaN `v_i` makes its term
/// `v_i (v_i q_ii)` infinite or NaN, and with it the sum), so one test of the sum replaces the
/// test of every entry on the usual path.
#[inline(always)]
fn quadratic<T: Lanes, const N: usize>(
    q: &SMatrix<T, N, N>,
    diag: Option<&SVector<T, N>>,
    v: &SVector<T, N>,
) -> T {
    if let Some(d) = diag {
        let term = v.dot(&v.component_mul(d));
        if finite(term).all() || all_finite(v).all() {
            return term;
        }
    }
    v.dot(&(q * v))
}

/// The per-step core of the metrics over any lane type: the position error's sum of squares,
/// maximum and last value, the largest angles and input deviations, the cost `J` (trapezoid
/// for the state term, held input for the input term), the control effort and the input
/// deviations' sums of squares. [`Accumulator::step`] is this at `f64` plus the rest; the
/// batched engine runs it in lanes, with the lane-generic remainder (the gust and time
/// windows, the step count, the Lyapunov bookkeeping; [`CoreL::rest`], [`CoreL::lyapunov`]).
#[derive(Debug, Clone)]
pub struct CoreL<T: Lanes> {
    sum_sq: T,
    max_e: T,
    max_ang: [T; 3],
    max_du: [T; 4],
    cost_j: T,
    effort: [T; 4],
    started: bool,
    last_state_term: T,
    held_input_term: T,
    held_abs: Vector4<T>,
    input_sq: Vector4<T>,
    last_error: T,
    rest: RestL<T>,
}

impl<T: Lanes> Default for CoreL<T> {
    fn default() -> Self {
        Self::new()
    }
}

impl<T: Lanes> CoreL<T> {
    /// Nothing added yet.
    pub fn new() -> CoreL<T> {
        let z = T::zero();
        CoreL {
            sum_sq: z,
            max_e: z,
            max_ang: [z; 3],
            max_du: [z; 4],
            cost_j: z,
            effort: [z; 4],
            started: false,
            last_state_term: z,
            held_input_term: z,
            held_abs: Vector4::zeros(),
            input_sq: Vector4::zeros(),
            last_error: z,
            rest: RestL::new(None),
        }
    }

    /// Adds the state `x` with the input `u` applied from now and the reference `x_ref`
    /// (`dt` the step that ends here); returns the position error and the cost increment.
    #[inline(always)]
    pub fn step(
        &mut self,
        w: &WeightsL<T>,
        dt: f64,
        x: &SVector<T, 12>,
        u: &Vector4<T>,
        x_ref: &SVector<T, 12>,
    ) -> (T, T) {
        let h = T::splat(0.5);
        let d = x.fixed_rows::<3>(0) - x_ref.fixed_rows::<3>(0);
        let e = d.norm();
        self.sum_sq += e * e;
        self.max_e = self.max_e.simd_max(e);
        for i in 0..3 {
            self.max_ang[i] = self.max_ang[i].simd_max(x[3 + i].simd_abs());
        }
        let du = u - w.hover;
        for i in 0..4 {
            self.max_du[i] = self.max_du[i].simd_max(du[i].simd_abs());
        }
        let xb = state_error(x, x_ref);
        let state_term = quadratic(&w.q, w.q_diag.as_ref(), &xb);
        let dtl = T::splat(dt);
        let mut dj = T::zero();
        if self.started {
            // The interval that ends here: trapezoid for the state, held input for the input.
            dj = h * (h * dtl * (self.last_state_term + state_term) + dtl * self.held_input_term);
            self.cost_j += dj;
            for i in 0..4 {
                self.effort[i] += dtl * self.held_abs[i];
            }
        }
        self.started = true;
        self.last_state_term = state_term;
        self.held_input_term = quadratic(&w.r, w.r_diag.as_ref(), &du);
        self.held_abs = du.map(|v| v.simd_abs());
        self.input_sq += du.component_mul(&du);
        self.last_error = e;
        (e, dj)
    }

    /// Lane `l`'s core.
    pub fn lane(&self, l: usize) -> CoreL<f64> {
        let x = |v: T| v.extract(l);
        CoreL {
            sum_sq: x(self.sum_sq),
            max_e: x(self.max_e),
            max_ang: self.max_ang.map(x),
            max_du: self.max_du.map(x),
            cost_j: x(self.cost_j),
            effort: self.effort.map(x),
            started: self.started,
            last_state_term: x(self.last_state_term),
            held_input_term: x(self.held_input_term),
            held_abs: self.held_abs.map(x),
            input_sq: self.input_sq.map(x),
            last_error: x(self.last_error),
            rest: self.rest.lane(l),
        }
    }

    /// The cores of up to `T::LANES` vehicles in lanes (lanes past the end repeat the last):
    /// `None` when there are none, too many, or some have started and others not (the lanes
    /// share one step count).
    pub fn pack(cores: &[&CoreL<f64>]) -> Option<CoreL<T>> {
        let n = cores.len();
        if n == 0 || n > T::LANES || cores.iter().any(|c| c.started != cores[0].started) {
            return None;
        }
        let rests: Vec<&RestL<f64>> = cores.iter().map(|c| &c.rest).collect();
        let rest = RestL::pack(&rests)?;
        let c = |l: usize| cores[l.min(n - 1)];
        let p = |f: &dyn Fn(&CoreL<f64>) -> f64| pack::<T>(|l| f(c(l)));
        Some(CoreL {
            sum_sq: p(&|c| c.sum_sq),
            max_e: p(&|c| c.max_e),
            max_ang: std::array::from_fn(|i| p(&|c| c.max_ang[i])),
            max_du: std::array::from_fn(|i| p(&|c| c.max_du[i])),
            cost_j: p(&|c| c.cost_j),
            effort: std::array::from_fn(|i| p(&|c| c.effort[i])),
            started: cores[0].started,
            last_state_term: p(&|c| c.last_state_term),
            held_input_term: p(&|c| c.held_input_term),
            held_abs: Vector4::from_fn(|i, _| p(&|c| c.held_abs[i])),
            input_sq: Vector4::from_fn(|i, _| p(&|c| c.input_sq[i])),
            last_error: p(&|c| c.last_error),
            rest,
        })
    }

    /// What follows [`CoreL::step`] at the step time `t` (shared by the lanes) with the same
    /// state `x`, its position error `e` and cost increment `dj`, and with a path the
    /// distances `path_d` from it: the gust's maxima, the named windows and the step count.
    #[inline(always)]
    pub fn rest(&mut self, t: f64, x: &SVector<T, 12>, e: T, dj: T, path_d: Option<T>) {
        self.rest.step(t, x, e, dj, path_d);
    }

    /// Adds the Lyapunov values `v` of the lanes of `m` at a control sample, with each lane's
    /// reference `x_ref` and wind `wind` at that instant: consecutive samples of a lane with
    /// both unchanged count towards its fraction of `V` increases.
    #[inline(always)]
    pub fn lyapunov(&mut self, m: Mask<T>, v: T, x_ref: &SVector<T, 12>, wind: &Vector3<T>) {
        self.rest.lyapunov(m, v, x_ref, wind);
    }
}

/// Accumulates [`Metrics`] one step at a time.
#[derive(Debug, Clone)]
pub struct Accumulator {
    weights: WeightsL<f64>,
    /// The per-step core and the lane-generic remainder (the batched engine keeps them in
    /// lanes and hands each vehicle its own back).
    core: CoreL<f64>,
    path: Option<Polyline>,
    path_sq: f64,
    path_n: u64,
    path_max: f64,
    path_cursor: usize,
    /// The named windows, in the order of the core's window sums.
    windows: Vec<WindowConfig>,
    trackers: Vec<Tracker>,
    done_steps: Vec<StepResponse>,
    last_t: f64,
    /// The last step's set-points of `x, y, z, ψ` (what a step response follows).
    last_set_points: Option<[f64; 4]>,
}

impl Accumulator {
    /// An empty accumulator; `hover` is `[m g, 0, 0, 0]`.
    pub fn new(w: &Weights, hover: &Input, gust: Option<GustWindow>) -> Accumulator {
        let diagonal =
            |m: &[f64], n: usize| (0..n).all(|j| (0..n).all(|i| i == j || m[j * n + i] == 0.0));
        let mut core = CoreL::new();
        core.rest = RestL::new(gust);
        Accumulator {
            weights: WeightsL {
                q: w.q,
                r: w.r,
                q_diag: diagonal(w.q.as_slice(), 12).then(|| w.q.diagonal()),
                r_diag: diagonal(w.r.as_slice(), 4).then(|| w.r.diagonal()),
                hover: *hover,
            },
            core,
            path: None,
            path_sq: 0.0,
            path_n: 0,
            path_max: 0.0,
            path_cursor: 0,
            windows: Vec::new(),
            trackers: Vec::new(),
            done_steps: Vec::new(),
            last_t: 0.0,
            last_set_points: None,
        }
    }

    /// Also measures the distance from the reference path through `points` (none when
    /// `points` is empty or not finite).
    pub fn with_path(mut self, points: Vec<Vector3<f64>>) -> Accumulator {
        self.path = Polyline::new(points);
        self
    }

    /// Also measures the named windows.
    pub fn with_windows(mut self, windows: &[WindowConfig]) -> Accumulator {
        self.windows = windows.to_vec();
        self.core.rest.windows = windows
            .iter()
            .map(|w| WindowL::new(w.start, w.end))
            .collect();
        self
    }

    /// Also tracks the step responses of `x, y, z, ψ` with the settling `bands` and a
    /// steady-state window of `window_steps` integration steps: one response per change of a
    /// coordinate's set-point (and one from the initial state to a set-point away from it).
    /// For set-point references only ([`crate::sim::reference::Reference::has_set_points`]): on a smooth
    /// trajectory every sample would count as a change.
    pub fn with_steps(mut self, bands: &[f64], window_steps: usize) -> Accumulator {
        self.trackers = (0..4).map(|_| Tracker::new(bands, window_steps)).collect();
        self
    }

    /// The relative tolerance of a `V` increase (default 1e-9).
    pub fn with_lyapunov_tolerance(mut self, lyapunov_tolerance: f64) -> Accumulator {
        self.core.rest.set_lyapunov_tolerance(lyapunov_tolerance);
        self
    }

    /// Adds the state `x` at step time `t`, with the input `u` applied from `t` and the
    /// reference `x_ref` it was computed for; `dt` is the step. Call once per step in order.
    #[inline]
    pub fn step(&mut self, t: f64, dt: f64, x: &State, u: &Input, x_ref: &State) {
        let (e, dj) = self.core.step(&self.weights, dt, x, u, x_ref);
        let path_d = self.per_vehicle(t, x, x_ref);
        self.core.rest(t, x, e, dj, path_d);
    }

    /// The weights of the cost and the hover input, as the generic [`WeightsL`] at `f64`.
    pub(crate) fn weights(&self) -> &WeightsL<f64> {
        &self.weights
    }

    /// Replaces the per-step core's state (with the lane-generic remainder): the batched
    /// engine keeps the cores of its lanes in SIMD lanes and hands each vehicle its own back
    /// when it stops.
    pub(crate) fn set_core(&mut self, core: CoreL<f64>) {
        self.core = core;
    }

    /// The per-step core's state (the engine packs the cores of its lanes from these).
    pub(crate) fn core(&self) -> &CoreL<f64> {
        &self.core
    }

    /// Whether no step has been added yet.
    pub fn is_fresh(&self) -> bool {
        !self.core.started && self.core.rest.is_fresh()
    }

    /// The part of a step that stays with each vehicle, before [`CoreL::rest`]: the path
    /// deviation (returned, with a path) and the step responses. Only a set-point change or
    /// an active response costs more than a few tests.
    #[inline]
    pub(crate) fn per_vehicle(&mut self, t: f64, x: &State, x_ref: &State) -> Option<f64> {
        let path_d = if let Some(path) = &self.path {
            // The nearest point of the whole path (every lap and crossing), the search started
            // from the last step's nearest segment.
            let p = Vector3::new(x[0], x[1], x[2]);
            let pd = path.nearest(&p, &mut self.path_cursor);
            self.path_sq += pd * pd;
            self.path_n += 1;
            self.path_max = self.path_max.max(pd);
            Some(pd)
        } else {
            None
        };
        if !self.trackers.is_empty() {
            let set_points = [x_ref[0], x_ref[1], x_ref[2], x_ref[3]];
            if self.last_set_points != Some(set_points) {
                self.set_point_changes(t, x, &set_points);
            }
            for (c, tr) in self.trackers.iter_mut().enumerate() {
                if tr.active {
                    tr.add(t, x[c]);
                }
            }
            self.last_set_points = Some(set_points);
        }
        self.last_t = t;
        path_d
    }

    /// Starts a step response for every coordinate whose set-point changed (finishing its
    /// previous one), or at the start for a set-point away from the initial state (a step
    /// from where the vehicle is).
    #[cold]
    fn set_point_changes(&mut self, t: f64, x: &State, set_points: &[f64; 4]) {
        for (c, &to) in set_points.iter().enumerate() {
            let from = match self.last_set_points {
                Some(r) if r[c] != to => Some(r[c]),
                None if x[c] != to => Some(x[c]),
                _ => None,
            };
            if let Some(from) = from {
                if self.trackers[c].active {
                    let r = self.trackers[c].finish(c, t);
                    self.done_steps.push(r);
                }
                self.trackers[c].start(t, from, to, x[c]);
            }
        }
    }

    /// Adds a Lyapunov value at a control sample, with the reference it was computed for and
    /// the wind velocity at that instant: consecutive samples with both unchanged count
    /// towards the fraction of `V` increases.
    #[inline]
    pub fn lyapunov(&mut self, v: f64, x_ref: &State, wind: &Vector3<f64>) {
        self.core.lyapunov(true, v, x_ref, wind);
    }

    /// The metrics so far.
    pub fn finish(&self) -> Metrics {
        let c = &self.core;
        let rest = &c.rest;
        let mut m = Metrics {
            steps: rest.steps,
            max_lyapunov: rest.lyapunov.max.get(),
            ..Metrics::default()
        };
        m.max_position_error = c.max_e;
        m.max_abs_angle_rad = Axes::of(c.max_ang);
        m.max_abs_thrust_deviation = c.max_du[0];
        m.max_abs_torque = Axes::of([c.max_du[1], c.max_du[2], c.max_du[3]]);
        m.cost_j = c.cost_j;
        m.control_effort = Inputs::from(&Input::from(c.effort));
        if m.steps > 0 {
            m.rms_position_error = (c.sum_sq / m.steps as f64).sqrt();
            m.final_position_error = c.last_error;
            let n = m.steps as f64;
            m.rms_input_deviation = Inputs::from(&(c.input_sq / n).map(f64::sqrt));
        }
        if self.path_n > 0 {
            m.rms_path_deviation = (self.path_sq / self.path_n as f64).sqrt();
            m.max_path_deviation = self.path_max;
        } else {
            m.rms_path_deviation = f64::NAN;
            m.max_path_deviation = f64::NAN;
        }
        m.max_abs_angle_deg = m.max_abs_angle_rad.to_degrees();
        m.max_position_deviation_during_gust = rest.during.get();
        m.max_position_deviation_before_gust = rest.before.get();
        // Exact counts (below 2⁵³) kept as lane values.
        let (pairs, up) = (rest.lyapunov.pairs as u64, rest.lyapunov.up as u64);
        m.lyapunov_pairs_checked = pairs;
        m.lyapunov_increase_fraction = (pairs > 0).then(|| up as f64 / pairs as f64);
        m.step_responses = self.done_steps.clone();
        for (c, tr) in self.trackers.iter().enumerate() {
            if tr.active {
                let mut tr = tr.clone();
                m.step_responses.push(tr.finish(c, self.last_t));
            }
        }
        m.step_responses.sort_by(|a, b| {
            a.time
                .total_cmp(&b.time)
                .then(a.coordinate.cmp(b.coordinate))
        });
        m.windows = self
            .windows
            .iter()
            .zip(&rest.windows)
            .map(|(cfg, w)| {
                let n = w.n as u64;
                WindowMetrics {
                    name: cfg.name.clone(),
                    start: cfg.start,
                    end: cfg.end,
                    rms_position_error: (n > 0).then(|| (w.sum_sq / n as f64).sqrt()),
                    max_position_error: (n > 0).then_some(w.max_e),
                    max_path_deviation: (self.path.is_some() && n > 0).then_some(w.max_path),
                    cost_j: w.cost_j,
                    max_abs_angle_deg: Axes::of(w.max_ang).to_degrees(),
                }
            })
            .collect();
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
            acc.lyapunov(v, &s.x_ref, &s.wind);
        }
    }
    acc.finish()
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{SimdPartialOrd, SimdValue};

    /// The diagonal shortcut for `x̄ᵀ Q x̄` and `δuᵀ R δu` gives the same numbers, bit for bit,
    /// as the full products on a long random flight-like sequence.
    #[test]
    fn diagonal_weights_shortcut_is_exact() {
        let w = Weights::paper_case2();
        let hover = Input::new(9.81, 0.0, 0.0, 0.0);
        let mut fast = Accumulator::new(&w, &hover, None);
        assert!(fast.weights.q_diag.is_some() && fast.weights.r_diag.is_some());
        let mut full = fast.clone();
        full.weights.q_diag = None;
        full.weights.r_diag = None;
        let mut rng = crate::rng::Rng::new(7);
        let x_ref = State::from_fn(|i, _| if i < 3 { 20.0 } else { 0.0 });
        for k in 0..5_000 {
            let x = State::from_fn(|_, _| 10.0 * rng.normal());
            let u = Input::from_fn(|_, _| 9.81 + rng.normal());
            let t = k as f64 * 0.01;
            let dt = if k == 0 { 0.0 } else { 0.01 };
            fast.step(t, dt, &x, &u, &x_ref);
            full.step(t, dt, &x, &u, &x_ref);
        }
        let (a, b) = (fast.finish(), full.finish());
        assert_eq!(a.cost_j.to_bits(), b.cost_j.to_bits());
        assert!(a.cost_j > 0.0);
        // Debug prints every number in shortest round-trip form (NaN fields compare too).
        assert_eq!(format!("{a:?}"), format!("{b:?}"));
    }

    /// With diagonal weights, states and inputs that are infinite, NaN or overflow the sum
    /// still give the full products' numbers (the shortcut is taken only when it equals
    /// them): an infinite error with a zero off-diagonal weight is NaN in the full product,
    /// infinite on the diagonal.
    #[test]
    fn diagonal_shortcut_falls_back_on_non_finite_values() {
        let w = Weights::paper_case2();
        let hover = Input::new(9.81, 0.0, 0.0, 0.0);
        let x_ref = State::zeros();
        for bad in [f64::INFINITY, f64::NEG_INFINITY, f64::NAN, 1e200] {
            for i in [0usize, 5, 11] {
                let mut fast = Accumulator::new(&w, &hover, None);
                let mut full = fast.clone();
                full.weights.q_diag = None;
                full.weights.r_diag = None;
                let mut x = State::from_fn(|k, _| 0.1 * k as f64);
                let mut u = Input::new(9.0, 0.01, 0.02, 0.03);
                fast.step(0.0, 0.0, &x, &u, &x_ref);
                full.step(0.0, 0.0, &x, &u, &x_ref);
                x[i] = bad;
                u[i % 4] = bad;
                fast.step(0.01, 0.01, &x, &u, &x_ref);
                full.step(0.01, 0.01, &x, &u, &x_ref);
                let (a, b) = (fast.finish(), full.finish());
                assert_eq!(format!("{a:?}"), format!("{b:?}"), "{bad} at {i}");
                if bad.is_infinite() {
                    assert!(a.cost_j.is_nan(), "{bad} at {i}: {}", a.cost_j);
                }
            }
        }
    }

    /// Four vehicles with their own gusts, windows (one with fewer) and Lyapunov samples,
    /// accumulated in `Lane4` lanes and handed back, give each vehicle the metrics of its
    /// scalar accumulator bit for bit; the gust maxima, window counts and Lyapunov pairs also
    /// match a brute-force count over the recorded sequence.
    #[test]
    fn remainder_in_lanes_is_each_vehicles_own() {
        use crate::lanes::Lane4;
        let w = Weights::paper_case2();
        let hover = Input::new(9.81, 0.0, 0.0, 0.0);
        let gusts = [
            Some((1.0, 2.0, 3.0)),
            None,
            Some((0.5, 0.7, 4.0)),
            Some((2.0, 2.5, 2.6)),
        ];
        let win = |name: &str, start: f64, end: f64| WindowConfig {
            name: name.into(),
            start,
            end,
        };
        let windows = [
            vec![win("a", 0.0, 1.5), win("b", 2.2, 4.9)],
            vec![win("a", 3.0, 3.0)],
            vec![],
            vec![win("a", 1.0, 2.0), win("b", 0.0, 9.0)],
        ];
        let mut scalar: Vec<Accumulator> = (0..4)
            .map(|l| {
                Accumulator::new(&w, &hover, gusts[l])
                    .with_windows(&windows[l])
                    .with_lyapunov_tolerance(1e-3 * l as f64)
            })
            .collect();
        let mut lanes = scalar.clone();
        let cores: Vec<&CoreL<f64>> = lanes.iter().map(|a| a.core()).collect();
        let mut core = CoreL::<Lane4>::pack(&cores).expect("fresh");
        let weights: Vec<&WeightsL<f64>> = lanes.iter().map(|a| a.weights()).collect();
        let weights = WeightsL::<Lane4>::pack(&weights).expect("four");
        let mut rng = crate::rng::Rng::new(11);
        let mut errors = vec![Vec::new(); 4];
        let mut samples = vec![Vec::new(); 4];
        let dt = 0.01;
        for k in 0..500 {
            let t = k as f64 * dt;
            let xs: [State; 4] = std::array::from_fn(|_| State::from_fn(|_, _| rng.normal()));
            let us: [Input; 4] =
                std::array::from_fn(|_| Input::from_fn(|_, _| 9.81 + rng.normal()));
            // References and winds that change now and then, per lane.
            let refs: [State; 4] =
                std::array::from_fn(|l| State::from_element(((k + l) / 37) as f64));
            let winds: [Vector3<f64>; 4] =
                std::array::from_fn(|l| Vector3::from_element(((k + 3 * l) / 53) as f64));
            let step_dt = if k == 0 { 0.0 } else { dt };
            for l in 0..4 {
                scalar[l].step(t, step_dt, &xs[l], &us[l], &refs[l]);
                let d = xs[l].fixed_rows::<3>(0) - refs[l].fixed_rows::<3>(0);
                errors[l].push((t, d.norm()));
            }
            let x = SVector::<Lane4, 12>::from_fn(|i, _| pack(|l| xs[l][i]));
            let u = Vector4::<Lane4>::from_fn(|i, _| pack(|l| us[l][i]));
            let xr = SVector::<Lane4, 12>::from_fn(|i, _| pack(|l| refs[l][i]));
            let (e, dj) = core.step(&weights, step_dt, &x, &u, &xr);
            core.rest(t, &x, e, dj, None);
            if k % 3 == 0 {
                // Lane 1 has no V at some samples, and a V that rises slowly elsewhere.
                let vs: [f64; 4] = std::array::from_fn(|l| (k as f64).sin() + 0.01 * l as f64);
                let have: [bool; 4] = std::array::from_fn(|l| l != 1 || k % 2 == 0);
                for l in (0..4).filter(|&l| have[l]) {
                    scalar[l].lyapunov(vs[l], &refs[l], &winds[l]);
                    samples[l].push((vs[l], refs[l], winds[l]));
                }
                let m = SimdPartialOrd::simd_ne(
                    pack::<Lane4>(|l| f64::from(u8::from(have[l]))),
                    <Lane4 as SimdValue>::splat(0.0),
                );
                let wl = Vector3::from_fn(|i, _| pack(|l| winds[l][i]));
                core.lyapunov(m, pack(|l| vs[l]), &xr, &wl);
            }
        }
        for l in 0..4 {
            lanes[l].set_core(core.lane(l));
            let (a, b) = (lanes[l].finish(), scalar[l].finish());
            assert_eq!(format!("{a:?}"), format!("{b:?}"), "lane {l}");
            assert_eq!(a.windows.len(), windows[l].len());
            // Brute force: the gust maxima and the window counts over the errors.
            let max_in = |lo: f64, hi: f64, open_hi: bool| {
                errors[l]
                    .iter()
                    .filter(|(t, _)| *t >= lo && if open_hi { *t < hi } else { *t <= hi })
                    .map(|(_, e)| *e)
                    .reduce(f64::max)
            };
            let (during, before) = match gusts[l] {
                Some((s, a, b)) => (max_in(a, b, false), max_in(s, a, true)),
                None => (None, None),
            };
            assert_eq!(a.max_position_deviation_during_gust, during, "lane {l}");
            assert_eq!(a.max_position_deviation_before_gust, before, "lane {l}");
            for (wm, wc) in a.windows.iter().zip(&windows[l]) {
                assert_eq!(
                    wm.max_position_error,
                    max_in(wc.start, wc.end, false),
                    "lane {l}"
                );
            }
            // Brute force: pairs with the same reference and wind, and increases among them.
            let tol = 1e-3 * l as f64;
            let (mut pairs, mut up, mut vmax) = (0u64, 0u64, 0.0f64);
            for (i, (v, r, wd)) in samples[l].iter().enumerate() {
                vmax = vmax.max(v.abs());
                if i > 0 && samples[l][i - 1].1 == *r && samples[l][i - 1].2 == *wd {
                    pairs += 1;
                    up += u64::from(*v > samples[l][i - 1].0 + tol * vmax);
                }
            }
            assert!(pairs > 10 && up > 0 && up < pairs, "lane {l}: {pairs} {up}");
            assert_eq!(a.lyapunov_pairs_checked, pairs, "lane {l}");
            assert_eq!(a.lyapunov_increase_fraction, Some(up as f64 / pairs as f64));
            assert_eq!(a.max_lyapunov, Some(vmax));
            assert_eq!(a.steps, 500);
        }
    }

    #[test]
    fn dense_weights_take_the_full_product() {
        let mut w = Weights::paper_case2();
        w.q[(0, 1)] = 0.5;
        w.q[(1, 0)] = 0.5;
        let acc = Accumulator::new(&w, &Input::zeros(), None);
        assert!(acc.weights.q_diag.is_none() && acc.weights.r_diag.is_some());
    }
}
