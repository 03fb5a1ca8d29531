//! The controllers of docs/model.md §4: energy-based sub-optimal, LQR and pole placement.
//!
//! Every controller returns the full input `u = [m g, 0, 0, 0] + δu` for the error
//! `x̄ = x − x_ref` (`x̄₁ = q − q_ref`, `x̄₂ = q̇ − q̇_ref`).

pub mod config;
pub mod flat;

pub use config::{
    ControllerConfig, ControllerKind, Design, Feedforward, KeMode, PoleSpec, PolesSpec,
};

use crate::linalg::place::{PlaceError, ackermann};
use crate::linalg::riccati::{Lqr, RiccatiError, lqr};
use crate::model::{Input, ModelError, Quadrotor, State, StateMatrix, Trig, Vec6, q_of, qd_of};
use nalgebra::{Complex, DMatrix, DVector, Matrix4, SMatrix};
use thiserror::Error;

/// The 4x12 gain of a linear state feedback `δu = −K x̄`.
pub type Gain = SMatrix<f64, 4, 12>;

/// Errors while designing a controller.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum DesignError {
    /// The Riccati equation could not be solved.
    #[error("Riccati solve failed: {0}")]
    Riccati(#[from] RiccatiError),
    /// A pole-placement channel failed.
    #[error("pole placement of the {channel} channel failed: {source}")]
    Place {
        /// Which channel (`z`, `psi`, `x`, `y`).
        channel: &'static str,
        /// The failure.
        source: PlaceError,
    },
    /// The pole-placement poles are invalid.
    #[error("poles: {0}")]
    Poles(crate::validate::Invalid),
    /// A parameter of the controller is out of range.
    #[error("controller parameter `{field}` = {value} is invalid: {allowed}")]
    InvalidParameter {
        /// The parameter.
        field: &'static str,
        /// The value found.
        value: f64,
        /// What is allowed.
        allowed: &'static str,
    },
}

/// The reference at one sample instant: the state the controllers regulate to (positions,
/// angles and their rates; level attitude for a trajectory unless a controller flies it with
/// flat feed-forward) and, for trajectories, the flat outputs' derivatives.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RefPoint {
    /// The reference state (docs/model.md §1 order).
    pub state: State,
    /// The trajectory sample, for feed-forward.
    pub sample: Option<flat::RefSample>,
}

/// A state-feedback controller: `u = κ(x, x_ref)`, evaluated at each sample.
pub trait Controller: Send + Sync {
    /// The control law.
    fn kind(&self) -> ControllerKind;
    /// The full input for state `x` and reference `x_ref`.
    fn control(&self, x: &State, x_ref: &State) -> Result<Input, ModelError>;
    /// The reference state this controller regulates to at `r` (default `r.state`; flat
    /// feed-forward adds the attitude and rates that fly the trajectory).
    fn reference_state(&self, r: &RefPoint) -> State {
        r.state
    }
    /// The full input at the reference point `r` (default: [`Controller::control`] against
    /// [`Controller::reference_state`]).
    fn control_at(&self, x: &State, r: &RefPoint) -> Result<Input, ModelError> {
        self.control(x, &self.reference_state(r))
    }
    /// The controller's Lyapunov value at `(x, x_ref)`, where it defines one.
    fn lyapunov(&self, _x: &State, _x_ref: &State) -> Option<f64> {
        None
    }
    /// For the energy-based law, the largest altitude error below the set-point (m) for which
    /// the vertical damping stays positive ([`EnergyBased::damping_bound`]).
    fn damping_bound(&self) -> Option<f64> {
        None
    }
    /// For the energy-based law, the energy gain `K_E` in force.
    fn energy_gain(&self) -> Option<f64> {
        None
    }
    /// The law's concrete form, for engines that fly it in SIMD lanes
    /// ([`crate::sim::batch`]); [`Law::Other`] (the default) for anything else.
    fn law(&self) -> Law<'_> {
        Law::Other
    }
}

/// A controller's concrete form: what the batched engine can fly in lanes.
#[derive(Clone, Copy)]
pub enum Law<'a> {
    /// The energy-based law.
    Energy(&'a EnergyBased),
    /// A linear state feedback (LQR or pole placement).
    Linear(&'a LinearFeedback),
    /// Anything else (feed-forward wrappers, open loop, user laws).
    Other,
}

/// Weights of the quadratic cost `J = ½ ∫ (x̄ᵀ Q x̄ + δuᵀ R δu) dt`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Weights {
    /// State weight (12x12, symmetric positive semi-definite).
    pub q: StateMatrix,
    /// Input weight (4x4, symmetric positive definite).
    pub r: Matrix4<f64>,
}

impl Weights {
    /// The paper's `Q = diag{5, 5, 250, 5, 50, 50, 5, 5, 5, 5, 5, 5}` (docs/model.md §4.4).
    pub fn paper_q() -> StateMatrix {
        StateMatrix::from_diagonal(&SMatrix::<f64, 12, 1>::from_column_slice(&[
            5.0, 5.0, 250.0, 5.0, 50.0, 50.0, 5.0, 5.0, 5.0, 5.0, 5.0, 5.0,
        ]))
    }

    /// Case 1 weights: `R = diag{10000, 20000, 40000, 20000}`.
    pub fn paper_case1() -> Weights {
        Weights {
            q: Self::paper_q(),
            r: Matrix4::from_diagonal(&nalgebra::Vector4::new(10000.0, 20000.0, 40000.0, 20000.0)),
        }
    }

    /// Case 2 weights: `R = diag{10000, 10000, 10000, 10000}`.
    pub fn paper_case2() -> Weights {
        Weights {
            q: Self::paper_q(),
            r: Matrix4::from_diagonal(&nalgebra::Vector4::new(10000.0, 10000.0, 10000.0, 10000.0)),
        }
    }
}

/// The LQR design at hover for a model and weights (`(A, B)` from [`Quadrotor::linearize_hover`]).
pub fn design_lqr(model: &Quadrotor, w: &Weights) -> Result<Lqr<12, 4>, DesignError> {
    let (a, b) = model.linearize_hover();
    Ok(lqr(&a, &b, &w.q, &w.r)?)
}

/// Wraps an angle difference to `(−π, π]`; a value already in range is returned unchanged
/// (to the bit).
#[inline]
pub fn wrap_angle(d: f64) -> f64 {
    use std::f64::consts::{PI, TAU};
    if d > -PI && d <= PI {
        return d;
    }
    let w = d.rem_euclid(TAU);
    if w > PI { w - TAU } else { w }
}

/// The state and reference seen by a law designed at `ψ = 0`, for the `rigid-body` thrust
/// model (docs/model.md §4.6): positions and velocities of both rotated by `Rz(−ψ)` with `ψ`
/// the current heading, and yaw measured from it, as flight controllers do. With that thrust
/// model `Rz(−ψ) R(ψ, θ, φ) e₃ = R(0, θ, φ) e₃`, so the translational dynamics seen in this
/// frame do not depend on the heading and every law is invariant to the yaw set-point. The
/// `paper` thrust model is yaw-independent and is never transformed; a zero heading is the
/// identity and is skipped.
#[inline]
fn heading_frame(model: &Quadrotor, x: &State, x_ref: &State) -> Option<(State, State)> {
    let psi = x[3];
    if model.thrust_model != crate::model::ThrustModel::RigidBody || psi == 0.0 {
        return None;
    }
    let (s, c) = psi.sin_cos();
    let rot = |v: &State| {
        let mut o = *v;
        for base in [0usize, 6] {
            let (a, b) = (v[base], v[base + 1]);
            o[base] = c * a + s * b;
            o[base + 1] = -s * a + c * b;
        }
        o[3] = v[3] - psi;
        o
    };
    Some((rot(x), rot(x_ref)))
}

/// The energy-based sub-optimal controller of docs/model.md §4.1 (paper eqs. (10)-(18),
/// Remark 1):
///
/// ```text
/// ε̄  = ½ x̄₂ᵀ M(q) x̄₂ + m g (z − z_ref)
/// w  = K_E ε̄ x̄₂ + M(q)⁻¹ (P₂₁ x̄₁ + P₂₂ x̄₂)
/// δu = −R⁻¹ B(q)ᵀ w
/// V  = ½ K_E ε̄² + ½ x̄ᵀ P x̄
/// ```
///
/// The yaw error is wrapped to `(−π, π]`; with the `rigid-body` thrust model the law works in
/// the reference heading's frame (docs/model.md §4.6).
#[derive(Debug, Clone)]
pub struct EnergyBased {
    model: Quadrotor,
    p: StateMatrix,
    p21: SMatrix<f64, 6, 6>,
    p22: SMatrix<f64, 6, 6>,
    r_inv: Matrix4<f64>,
    k_e: f64,
    vertical_gain: f64,
}

impl EnergyBased {
    /// The default energy gain `K_E` (the paper gives none).
    pub const DEFAULT_K_E: f64 = 3.0;

    /// Builds the controller from the Riccati solution `P` of the model's hover linearization,
    /// with the paper's plain gain `K_E = k_e`.
    pub fn new(model: Quadrotor, w: &Weights, k_e: f64) -> Result<EnergyBased, DesignError> {
        Self::with_mode(model, w, k_e, KeMode::Plain)
    }

    /// Builds the controller with `k_e` read as `mode` says ([`KeMode`]).
    pub fn with_mode(
        model: Quadrotor,
        w: &Weights,
        k_e: f64,
        mode: KeMode,
    ) -> Result<EnergyBased, DesignError> {
        if !(k_e.is_finite() && k_e >= 0.0) {
            return Err(DesignError::InvalidParameter {
                field: "k_e",
                value: k_e,
                allowed: "a finite number >= 0",
            });
        }
        let design = design_lqr(&model, w)?;
        let r_inv =
            w.r.try_inverse()
                .ok_or(DesignError::Riccati(RiccatiError::RNotPositiveDefinite {
                    min_eigenvalue: 0.0,
                }))?;
        // The LQR gain on the vertical velocity error (thrust row, ż column).
        let vertical_gain = design.k[(0, 8)];
        let scale = model.params.mass * model.params.g * r_inv[(0, 0)];
        let k_e = match mode {
            KeMode::Plain => k_e,
            KeMode::Normalized => k_e * vertical_gain / scale,
        };
        if !k_e.is_finite() {
            return Err(DesignError::InvalidParameter {
                field: "k_e",
                value: k_e,
                allowed: "a normalized k_e whose K_E is finite",
            });
        }
        Ok(EnergyBased {
            model,
            p: design.p,
            p21: design.p.fixed_view::<6, 6>(6, 0).into_owned(),
            p22: design.p.fixed_view::<6, 6>(6, 6).into_owned(),
            r_inv,
            k_e,
            vertical_gain,
        })
    }

    /// The energy gain `K_E` in force (after normalization, if any).
    pub fn k_e(&self) -> f64 {
        self.k_e
    }

    /// The Riccati solution `P` used.
    pub fn p(&self) -> &StateMatrix {
        &self.p
    }

    /// The design model.
    pub fn model(&self) -> &Quadrotor {
        &self.model
    }

    /// `R⁻¹`.
    pub fn r_inv(&self) -> &Matrix4<f64> {
        &self.r_inv
    }

    /// The largest altitude error below the set-point (m) for which the closed loop's vertical
    /// damping stays positive near level attitude (docs/model.md §4.5):
    /// `k_ż / (K_E m g (R⁻¹)₀₀)`, with `k_ż` the LQR gain on `ż`. Infinite when `K_E = 0`.
    pub fn damping_bound(&self) -> f64 {
        let den = self.k_e * self.model.params.mass * self.model.params.g * self.r_inv[(0, 0)];
        if den > 0.0 {
            self.vertical_gain / den
        } else {
            f64::INFINITY
        }
    }

    /// The energy error `ε̄ = ½ x̄₂ᵀ M(q) x̄₂ + m g (z − z_ref)` (eq. (12)).
    pub fn energy_error(&self, x: &State, x_ref: &State) -> f64 {
        self.energy_error_trig(&Trig::new(x[3], x[4], x[5]), x, x_ref)
    }

    fn energy_error_trig(&self, t: &Trig, x: &State, x_ref: &State) -> f64 {
        let e2 = qd_of(x) - qd_of(x_ref);
        let par = self.model.params;
        self.model.kinetic(t, &e2) + par.mass * par.g * (x[2] - x_ref[2])
    }

    fn control_in_frame(&self, x: &State, x_ref: &State) -> Result<Input, ModelError> {
        // The angles' sines and cosines once; M(q) and B(q) by their structure.
        let t = Trig::new(x[3], x[4], x[5]);
        let mut e1: Vec6 = q_of(x) - q_of(x_ref);
        e1[3] = wrap_angle(e1[3]);
        let e2: Vec6 = qd_of(x) - qd_of(x_ref);
        let eps = self.energy_error_trig(&t, x, x_ref);
        let w = e2 * (self.k_e * eps)
            + self
                .model
                .mass_matrix_solve_trig(&t, x[4], &(self.p21 * e1 + self.p22 * e2))?;
        let d = self.model.thrust_direction(&t);
        let bt_w =
            nalgebra::Vector4::new(d[0] * w[0] + d[1] * w[1] + d[2] * w[2], w[3], w[4], w[5]);
        let du = -(self.r_inv * bt_w);
        Ok(self.model.hover_input() + du)
    }

    fn lyapunov_in_frame(&self, x: &State, x_ref: &State) -> f64 {
        let mut e = x - x_ref;
        e[3] = wrap_angle(e[3]);
        let eps = self.energy_error(x, x_ref);
        0.5 * self.k_e * eps * eps + 0.5 * e.dot(&(self.p * e))
    }
}

impl Controller for EnergyBased {
    fn kind(&self) -> ControllerKind {
        ControllerKind::Energy
    }

    fn control(&self, x: &State, x_ref: &State) -> Result<Input, ModelError> {
        match heading_frame(&self.model, x, x_ref) {
            Some((xf, rf)) => self.control_in_frame(&xf, &rf),
            None => self.control_in_frame(x, x_ref),
        }
    }

    fn lyapunov(&self, x: &State, x_ref: &State) -> Option<f64> {
        Some(match heading_frame(&self.model, x, x_ref) {
            Some((xf, rf)) => self.lyapunov_in_frame(&xf, &rf),
            None => self.lyapunov_in_frame(x, x_ref),
        })
    }

    fn damping_bound(&self) -> Option<f64> {
        Some(EnergyBased::damping_bound(self))
    }

    fn energy_gain(&self) -> Option<f64> {
        Some(self.k_e)
    }

    fn law(&self) -> Law<'_> {
        Law::Energy(self)
    }
}

/// A linear state feedback `u = [m g, 0, 0, 0] − K x̄` (LQR or pole placement), with the yaw
/// error wrapped to `(−π, π]` and, for the `rigid-body` thrust model, in the reference
/// heading's frame (docs/model.md §4.6).
#[derive(Debug, Clone)]
pub struct LinearFeedback {
    kind: ControllerKind,
    model: Quadrotor,
    hover: Input,
    k: Gain,
    /// The Riccati solution of an LQR design (its Lyapunov function is `x̄ᵀ P x̄`).
    p: Option<StateMatrix>,
}

impl LinearFeedback {
    /// A feedback with gain `K`, flown as `kind`, without a Lyapunov function.
    pub fn new(kind: ControllerKind, model: &Quadrotor, k: Gain) -> LinearFeedback {
        LinearFeedback {
            kind,
            model: *model,
            hover: model.hover_input(),
            k,
            p: None,
        }
    }

    /// LQR (docs/model.md §4.2): `K = R⁻¹ Bᵀ P` for the hover linearization; its Lyapunov
    /// function is `V = x̄ᵀ P x̄`.
    pub fn lqr(model: &Quadrotor, w: &Weights) -> Result<LinearFeedback, DesignError> {
        let d = design_lqr(model, w)?;
        let mut f = Self::new(ControllerKind::Lqr, model, d.k);
        f.p = Some(d.p);
        Ok(f)
    }

    /// Pole placement by channel (docs/model.md §4.3).
    pub fn pole_placement(
        model: &Quadrotor,
        poles: &ChannelPoles,
    ) -> Result<LinearFeedback, DesignError> {
        Ok(Self::new(
            ControllerKind::PolePlacement,
            model,
            hover_pole_placement(model, poles)?,
        ))
    }

    /// The gain `K`.
    pub fn gain(&self) -> &Gain {
        &self.k
    }

    /// The design model.
    pub fn model(&self) -> &Quadrotor {
        &self.model
    }

    /// The Riccati solution of an LQR design (`None` for pole placement).
    pub fn riccati(&self) -> Option<&StateMatrix> {
        self.p.as_ref()
    }

    fn error(&self, x: &State, x_ref: &State) -> State {
        let mut e = match heading_frame(&self.model, x, x_ref) {
            Some((xf, rf)) => xf - rf,
            None => x - x_ref,
        };
        e[3] = wrap_angle(e[3]);
        e
    }
}

impl Controller for LinearFeedback {
    fn kind(&self) -> ControllerKind {
        self.kind
    }

    fn control(&self, x: &State, x_ref: &State) -> Result<Input, ModelError> {
        Ok(self.hover - self.k * self.error(x, x_ref))
    }

    fn lyapunov(&self, x: &State, x_ref: &State) -> Option<f64> {
        let p = self.p.as_ref()?;
        let e = self.error(x, x_ref);
        Some(e.dot(&(p * e)))
    }

    fn law(&self) -> Law<'_> {
        Law::Linear(self)
    }
}

/// Desired closed-loop poles of the four decoupled hover channels (docs/model.md §4.3).
#[derive(Debug, Clone, PartialEq)]
pub struct ChannelPoles {
    /// Altitude channel `(z, ż)` on `u`: 2 poles.
    pub z: Vec<Complex<f64>>,
    /// Yaw channel `(ψ, ψ̇)` on `τ_ψ`: 2 poles.
    pub psi: Vec<Complex<f64>>,
    /// `(x, θ, ẋ, θ̇)` on `τ_θ`: 4 poles.
    pub x: Vec<Complex<f64>>,
    /// `(y, φ, ẏ, φ̇)` on `τ_φ`: 4 poles.
    pub y: Vec<Complex<f64>>,
}

impl Default for ChannelPoles {
    /// `z, ψ: {−1, −2}`; `x, y: {−0.8, −1.0, −1.2, −1.4}`.
    fn default() -> Self {
        let r = |v: &[f64]| {
            v.iter()
                .map(|&re| Complex::new(re, 0.0))
                .collect::<Vec<_>>()
        };
        ChannelPoles {
            z: r(&[-1.0, -2.0]),
            psi: r(&[-1.0, -2.0]),
            x: r(&[-0.8, -1.0, -1.2, -1.4]),
            y: r(&[-0.8, -1.0, -1.2, -1.4]),
        }
    }
}

/// The state indices and input index of each hover channel.
pub const CHANNELS: [(&str, &[usize], usize); 4] = [
    ("z", &[2, 8], 0),
    ("psi", &[3, 9], 1),
    ("x", &[0, 4, 6, 10], 2),
    ("y", &[1, 5, 7, 11], 3),
];

/// Places the poles of each decoupled channel of the hover linearization by Ackermann's
/// formula and assembles the 4x12 gain.
pub fn hover_pole_placement(model: &Quadrotor, poles: &ChannelPoles) -> Result<Gain, DesignError> {
    let (a, b) = model.linearize_hover();
    let mut k = Gain::zeros();
    for (channel, idx, input) in CHANNELS {
        let p = match channel {
            "z" => &poles.z,
            "psi" => &poles.psi,
            "x" => &poles.x,
            _ => &poles.y,
        };
        let n = idx.len();
        let sub_a = DMatrix::from_fn(n, n, |i, j| a[(idx[i], idx[j])]);
        let sub_b = DVector::from_fn(n, |i, _| b[(idx[i], input)]);
        let kc = ackermann(&sub_a, &sub_b, p)
            .map_err(|source| DesignError::Place { channel, source })?;
        for (j, &col) in idx.iter().enumerate() {
            k[(input, col)] = kc[(0, j)];
        }
    }
    Ok(k)
}
