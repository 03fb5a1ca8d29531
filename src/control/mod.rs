//! The controllers of docs/model.md §4: energy-based sub-optimal, LQR and pole placement.
//!
//! Every controller returns the full input `u = [m g, 0, 0, 0] + δu` for the error
//! `x̄ = x − x_ref` (`x̄₁ = q − q_ref`, `x̄₂ = q̇ − q̇_ref`).

pub mod command;
pub mod config;
pub mod flat;
pub mod geometric;
pub mod lane_law;
pub mod lanes;

pub use command::{BodyState, Command, CommandKind, Observation};
pub use config::{
    ControllerConfig, ControllerKind, Design, Feedforward, KeMode, PoleSpec, PolesSpec,
};
pub use lane_law::{BuiltinLaw, LaneLaw, LawForm};

use crate::linalg::place::{PlaceError, ackermann};
use crate::linalg::riccati::{Lqr, RiccatiError, lqr};
use crate::model::{Input, ModelError, Quadrotor, State, StateMatrix};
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
    /// A setting of the entry is invalid (key relative to the entry).
    #[error("{0}")]
    Entry(crate::validate::Invalid),
    /// The entry designs its gain from `[weights]` and the scenario has none.
    #[error(
        "a {kind} entry designs its gain from the weights Q and R, and the scenario has no [weights] table"
    )]
    NoWeights {
        /// The entry's kind.
        kind: &'static str,
    },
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
    /// The sample instant (s).
    pub t: f64,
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
    /// What this controller commands (default [`CommandKind::Generalized`]). A plant flies it
    /// only if it accepts this kind.
    fn command_kind(&self) -> CommandKind {
        CommandKind::Generalized
    }
    /// Whether the law reads Euler angles (default `true`). A law that reads only
    /// [`Observation::body`], flown on a plant without Euler angles and without sensors, is
    /// not stopped by the singularity guard.
    fn needs_euler(&self) -> bool {
        true
    }
    /// Whether the law reads [`Observation::body`] (default: when it commands anything but
    /// generalized forces, or reads no Euler angles). The loop fills the body view only for
    /// such laws (it costs about 400 instructions a sample); the others see it as NaN.
    fn reads_body(&self) -> bool {
        self.command_kind() != CommandKind::Generalized || !self.needs_euler()
    }
    /// The command at observation `obs` for the reference point `r` (default:
    /// [`Command::Generalized`] of [`Controller::control_at`] on the Euler state).
    fn command(&self, obs: &Observation, r: &RefPoint) -> Result<Command, ModelError> {
        Ok(Command::Generalized(self.control_at(&obs.euler, r)?))
    }
    /// [`Controller::command`] with the attitude error terms logged for this sample (geometric
    /// laws, which compute both in one evaluation; default: no error terms).
    fn command_logged(
        &self,
        obs: &Observation,
        r: &RefPoint,
    ) -> Result<(Command, Option<AttitudeError>), ModelError> {
        Ok((self.command(obs, r)?, None))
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

/// The attitude error terms of a geometric law at one sample (docs/model.md §11): the error
/// function `Ψ = ½ tr(I − R_dᵀ R)`, `e_R` and `e_Ω`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AttitudeError {
    /// `Ψ ∈ [0, 2]`.
    pub psi: f64,
    /// `e_R = ½ (R_dᵀ R − Rᵀ R_d)^∨`.
    pub e_r: [f64; 3],
    /// `e_Ω = Ω − Rᵀ R_d Ω_d` (rad/s).
    pub e_omega: [f64; 3],
}

/// A controller's concrete form: what the batched engine can fly in lanes.
#[derive(Clone, Copy)]
pub enum Law<'a> {
    /// The energy-based law.
    Energy(&'a EnergyBased),
    /// A linear state feedback (LQR, pole placement, a given gain).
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

    /// The weights of a scenario without `[weights]`: NaN on both diagonals (zero elsewhere),
    /// so that the cost `J` they weigh is NaN, not defined, rather than a number from weights
    /// no one chose.
    pub fn undefined() -> Weights {
        Weights {
            q: StateMatrix::from_diagonal_element(f64::NAN),
            r: Matrix4::from_diagonal_element(f64::NAN),
        }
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
/// the frame of the current heading: the yaw of the state it is given (the measured one with
/// `[sensors]`), not the reference's (docs/model.md §4.6).
#[derive(Debug, Clone)]
pub struct EnergyBased {
    model: Quadrotor,
    /// The design as the generic law at `f64` (the one implementation of the law).
    law: lanes::EnergyL<f64>,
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
        let scale = model.mass * model.g * r_inv[(0, 0)];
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
            law: lanes::EnergyL {
                body: model,
                p: design.p,
                p21: design.p.fixed_view::<6, 6>(6, 0).into_owned(),
                p22: design.p.fixed_view::<6, 6>(6, 6).into_owned(),
                r_inv,
                k_e,
            },
            vertical_gain,
        })
    }

    /// The energy gain `K_E` in force (after normalization, if any).
    pub fn k_e(&self) -> f64 {
        self.law.k_e
    }

    /// The Riccati solution `P` used.
    pub fn p(&self) -> &StateMatrix {
        &self.law.p
    }

    /// The law as the generic [`lanes::EnergyL`] at `f64`.
    pub fn lanes(&self) -> &lanes::EnergyL<f64> {
        &self.law
    }

    /// The largest altitude error below the set-point (m) for which the closed loop's vertical
    /// damping stays positive near level attitude (docs/model.md §4.5):
    /// `k_ż / (K_E m g (R⁻¹)₀₀)`, with `k_ż` the LQR gain on `ż`. Infinite when `K_E = 0`.
    pub fn damping_bound(&self) -> f64 {
        let den = self.law.k_e * self.model.mass * self.model.g * self.law.r_inv[(0, 0)];
        if den > 0.0 {
            self.vertical_gain / den
        } else {
            f64::INFINITY
        }
    }

    /// The energy error `ε̄ = ½ x̄₂ᵀ M(q) x̄₂ + m g (z − z_ref)` (eq. (12)).
    pub fn energy_error(&self, x: &State, x_ref: &State) -> f64 {
        self.law.energy_error(&self.law.body.trig(x), x, x_ref)
    }
}

impl Controller for EnergyBased {
    fn kind(&self) -> ControllerKind {
        ControllerKind::Energy
    }

    fn control(&self, x: &State, x_ref: &State) -> Result<Input, ModelError> {
        let (u, singular) = self.law.control(&self.law.body.trig(x), x, x_ref);
        if singular {
            return Err(ModelError::Singularity { theta: x[4] });
        }
        Ok(u)
    }

    fn lyapunov(&self, x: &State, x_ref: &State) -> Option<f64> {
        Some(self.law.lyapunov(&self.law.body.trig(x), x, x_ref))
    }

    fn damping_bound(&self) -> Option<f64> {
        Some(EnergyBased::damping_bound(self))
    }

    fn energy_gain(&self) -> Option<f64> {
        Some(self.law.k_e)
    }

    fn law(&self) -> Law<'_> {
        Law::Energy(self)
    }
}

/// A linear state feedback `u = u₀ − K x̄` (LQR, pole placement, or a `linear` entry's given
/// gain; `u₀ = [m g, 0, 0, 0]` unless the entry gives its own), with the yaw
/// error wrapped to `(−π, π]` and, for the `rigid-body` thrust model, in the frame of the
/// current heading (the yaw of the state it is given, not the reference's; docs/model.md
/// §4.6). LQR's Lyapunov value is `x̄ᵀ P x̄`, without the ½ of the energy law's `V`.
#[derive(Debug, Clone)]
pub struct LinearFeedback {
    kind: ControllerKind,
    model: Quadrotor,
    /// The gain and, for LQR, the Riccati solution (its Lyapunov function is `x̄ᵀ P x̄`), as
    /// the generic law at `f64`.
    law: lanes::LinearL<f64>,
}

impl LinearFeedback {
    /// A feedback with gain `K`, flown as `kind`, without a Lyapunov function.
    pub fn new(kind: ControllerKind, model: &Quadrotor, k: Gain) -> LinearFeedback {
        LinearFeedback {
            kind,
            model: *model,
            law: lanes::LinearL {
                body: *model,
                k,
                u0: model.hover_input(),
                p: None,
            },
        }
    }

    /// A `linear` entry's feedback (docs/scenarios.md): gain `K` and input at zero error `u₀`
    /// given, no Lyapunov function.
    pub fn given(model: &Quadrotor, k: Gain, u0: Input) -> LinearFeedback {
        let mut f = Self::new(ControllerKind::Linear, model, k);
        f.law.u0 = u0;
        f
    }

    /// The input at zero error `u₀`.
    pub fn u0(&self) -> &Input {
        &self.law.u0
    }

    /// LQR (docs/model.md §4.2): `K = R⁻¹ Bᵀ P` for the hover linearization; its Lyapunov
    /// function is `V = x̄ᵀ P x̄`.
    pub fn lqr(model: &Quadrotor, w: &Weights) -> Result<LinearFeedback, DesignError> {
        let d = design_lqr(model, w)?;
        let mut f = Self::new(ControllerKind::Lqr, model, d.k);
        f.law.p = Some(d.p);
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
        &self.law.k
    }

    /// The law as the generic [`lanes::LinearL`] at `f64`.
    pub fn lanes(&self) -> &lanes::LinearL<f64> {
        &self.law
    }

    /// `(sin ψ, cos ψ)` of `x` where the law needs them (the heading frame of the
    /// `rigid-body` thrust model).
    fn heading(&self, x: &State) -> (f64, f64) {
        match self.model.thrust_model {
            crate::model::ThrustModel::RigidBody => crate::lanes::Lanes::lane_sin_cos(x[3]),
            crate::model::ThrustModel::Paper => (0.0, 1.0),
        }
    }
}

impl Controller for LinearFeedback {
    fn kind(&self) -> ControllerKind {
        self.kind
    }

    fn control(&self, x: &State, x_ref: &State) -> Result<Input, ModelError> {
        Ok(self.law.control(self.heading(x), x, x_ref))
    }

    fn lyapunov(&self, x: &State, x_ref: &State) -> Option<f64> {
        self.law.lyapunov(self.heading(x), x, x_ref)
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
