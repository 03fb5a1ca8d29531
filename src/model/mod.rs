//! The quadrotor's Euler-Lagrange model (docs/model.md §2).
//!
//! Generalized coordinates `q = [x, y, z, ψ, θ, φ]` (position in m, yaw/pitch/roll in rad),
//! state `x = [q; q̇]`, input `u = [u, τ_ψ, τ_θ, τ_φ]` (total thrust in N, generalized torques
//! in N·m). The z axis points up.
//!
//! ```text
//! M(q) q̈ + C(q, q̇) q̇ + G = B(q) u + F_ext
//! ```
//!
//! `M = blockdiag(m I₃, J(η))` with `J = Wᵀ diag(Ixx, Iyy, Izz) W`, `C` from the Christoffel
//! symbols of the first kind, `G = [0, 0, m g, 0, 0, 0]`. The model is immutable: every function
//! takes the state it works on.

use crate::lanes::{Lanes, Mask, all_finite, finite};
use nalgebra::{Matrix3, SMatrix, SVector, Vector3, Vector4};
use serde::{Deserialize, Serialize};
use thiserror::Error;

/// The 12-entry state `[x, y, z, ψ, θ, φ, ẋ, ẏ, ż, ψ̇, θ̇, φ̇]`.
pub type State = SVector<f64, 12>;
/// The 4-entry input `[u, τ_ψ, τ_θ, τ_φ]`.
pub type Input = SVector<f64, 4>;
/// A 6-vector of generalized coordinates, velocities or forces.
pub type Vec6 = SVector<f64, 6>;
/// A 6x6 matrix on generalized coordinates.
pub type Mat6 = SMatrix<f64, 6, 6>;
/// The 6x4 input matrix `B(q)`.
pub type InputMatrix = SMatrix<f64, 6, 4>;
/// The 12x12 state matrix of a linearization.
pub type StateMatrix = SMatrix<f64, 12, 12>;
/// The 12x4 input matrix of a linearization.
pub type LinInputMatrix = SMatrix<f64, 12, 4>;

/// Names of the 12 state entries, in order (the CSV and JSON use these).
pub const STATE_NAMES: [&str; 12] = [
    "x", "y", "z", "psi", "theta", "phi", "xd", "yd", "zd", "psid", "thetad", "phid",
];
/// Names of the 4 inputs, in order.
pub const INPUT_NAMES: [&str; 4] = ["u", "tau_psi", "tau_theta", "tau_phi"];

/// `cos θ` below this magnitude is treated as the gimbal-lock singularity `θ = ±π/2`.
pub const SINGULAR_COS_THETA: f64 = 1e-9;

/// Errors of the model: bad parameters, or a state where the model is not defined.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum ModelError {
    /// A parameter is out of its allowed range.
    #[error("parameter `{field}` = {value} is invalid: {allowed}")]
    InvalidParameter {
        /// The parameter's name as in scenario files.
        field: &'static str,
        /// The value found.
        value: f64,
        /// What is allowed.
        allowed: &'static str,
    },
    /// `θ` is at the gimbal-lock singularity, where `W(η)` and `J(η)` are singular.
    #[error(
        "pitch theta = {} rad is at the singularity |theta| = pi/2, where W(eta) and J(eta) are singular",
        crate::validate::g4(*.theta)
    )]
    Singularity {
        /// The pitch angle found (rad).
        theta: f64,
    },
    /// A state or input entry is NaN or infinite.
    #[error("{what} is not finite")]
    NonFinite {
        /// What was not finite.
        what: &'static str,
    },
    /// A control law defined outside the crate failed, for the reason it gives (a Python
    /// law's traceback); the flight stops with `law-failed` and this reason in its message.
    #[error("{reason}")]
    Law {
        /// Why.
        reason: String,
    },
}

/// Physical parameters of the vehicle, SI units.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Params {
    /// Mass `m` (kg).
    pub mass: f64,
    /// Moment of inertia about the body x axis, `Ixx` (kg m²).
    pub ixx: f64,
    /// Moment of inertia about the body y axis, `Iyy` (kg m²).
    pub iyy: f64,
    /// Moment of inertia about the body z axis, `Izz` (kg m²).
    pub izz: f64,
    /// Gravitational acceleration `g` (m/s²).
    pub g: f64,
}

impl Params {
    /// The parameters that reproduce the paper's printed P matrices (docs/model.md §2):
    /// `m = 1 kg`, `Ixx = Iyy = Izz = 1 kg m²`, `g = 9.81 m/s²`.
    pub const PAPER: Params = Params {
        mass: 1.0,
        ixx: 1.0,
        iyy: 1.0,
        izz: 1.0,
        g: 9.81,
    };

    /// Each parameter with its name as in scenario files, in declaration order.
    pub fn named(&self) -> [(&'static str, f64); 5] {
        [
            ("mass", self.mass),
            ("ixx", self.ixx),
            ("iyy", self.iyy),
            ("izz", self.izz),
            ("g", self.g),
        ]
    }

    /// Checks that every parameter is positive and finite.
    pub fn validate(&self) -> Result<(), ModelError> {
        for (field, value) in self.named() {
            if !(value.is_finite() && value > 0.0) {
                return Err(ModelError::InvalidParameter {
                    field,
                    value,
                    allowed: "a positive finite number",
                });
            }
        }
        Ok(())
    }

    /// The hover thrust `m g` (N).
    pub fn hover_thrust(&self) -> f64 {
        self.mass * self.g
    }
}

impl Default for Params {
    fn default() -> Self {
        Params::PAPER
    }
}

/// How the thrust `u` acts on the translational coordinates (docs/model.md §2).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ThrustModel {
    /// The paper's eq. (2a): `f = [-sθ, cθ sφ, cθ cφ] u` (= `Rᵀ e₃ u`, yaw-independent).
    /// Its linearization reproduces the paper's printed P matrices.
    #[default]
    Paper,
    /// The physical rigid body: `f = R e₃ u` with `R = Rz(ψ) Ry(θ) Rx(φ)`.
    RigidBody,
}

impl ThrustModel {
    /// The name used in scenario files and outputs.
    pub fn name(self) -> &'static str {
        match self {
            ThrustModel::Paper => "paper",
            ThrustModel::RigidBody => "rigid-body",
        }
    }
}

/// Sines and cosines of the three Euler angles, computed once per evaluation.
#[derive(Debug, Clone, Copy)]
pub struct TrigL<T> {
    /// `sin ψ`.
    pub s_psi: T,
    /// `cos ψ`.
    pub c_psi: T,
    /// `sin θ`.
    pub s_th: T,
    /// `cos θ`.
    pub c_th: T,
    /// `sin φ`.
    pub s_ph: T,
    /// `cos φ`.
    pub c_ph: T,
}

/// The sines and cosines of one vehicle's Euler angles.
pub type Trig = TrigL<f64>;

impl<T: Lanes> TrigL<T> {
    /// The sines and cosines of `(ψ, θ, φ)`.
    #[inline(always)]
    pub fn new(psi: T, theta: T, phi: T) -> TrigL<T> {
        let (s_psi, c_psi) = psi.lane_sin_cos();
        let (s_th, c_th) = theta.lane_sin_cos();
        let (s_ph, c_ph) = phi.lane_sin_cos();
        TrigL {
            s_psi,
            c_psi,
            s_th,
            c_th,
            s_ph,
            c_ph,
        }
    }

    /// Those of the state `x`.
    #[inline(always)]
    pub fn of(x: &SVector<T, 12>) -> TrigL<T> {
        TrigL::new(x[3], x[4], x[5])
    }

    /// Those of `θ` and `φ` at heading zero (`sin 0 = 0`, `cos 0 = 1`), for equations that
    /// do not read `ψ`'s ([`Model::trig`]).
    #[inline(always)]
    pub fn attitude(theta: T, phi: T) -> TrigL<T> {
        let (s_th, c_th) = theta.lane_sin_cos();
        let (s_ph, c_ph) = phi.lane_sin_cos();
        TrigL {
            s_psi: T::zero(),
            c_psi: T::one(),
            s_th,
            c_th,
            s_ph,
            c_ph,
        }
    }

    /// Those of the generalized coordinates `q`.
    #[inline(always)]
    pub fn of_q(q: &SVector<T, 6>) -> TrigL<T> {
        TrigL::new(q[3], q[4], q[5])
    }

    /// Those of the same attitude at heading `ψ = 0` (`sin 0 = 0`, `cos 0 = 1` exactly).
    #[inline(always)]
    pub fn level_heading(&self) -> TrigL<T> {
        TrigL {
            s_psi: T::zero(),
            c_psi: T::one(),
            ..*self
        }
    }
}

/// The quadrotor model: its parameters and thrust model, the generic [`Model`] at lane type
/// `f64`. Immutable; states are passed in. Its own methods (`new`, the matrices, the checked
/// derivative, the linearization) add to the generic ones what needs a `State` or a `Result`.
pub type Quadrotor = Model<f64>;

/// The generalized coordinates `q` of a state.
pub fn q_of<T: Lanes>(x: &SVector<T, 12>) -> SVector<T, 6> {
    x.fixed_rows::<6>(0).into_owned()
}

/// The generalized velocities `q̇` of a state.
pub fn qd_of<T: Lanes>(x: &SVector<T, 12>) -> SVector<T, 6> {
    x.fixed_rows::<6>(6).into_owned()
}

/// Joins `q` and `q̇` into a state.
pub fn state_from(q: &Vec6, qd: &Vec6) -> State {
    let mut x = State::zeros();
    x.fixed_rows_mut::<6>(0).copy_from(q);
    x.fixed_rows_mut::<6>(6).copy_from(qd);
    x
}

/// `W(η)`, with `ω_body = W η̇` (columns ψ̇, θ̇, φ̇), docs/model.md §2.1.
pub fn euler_rate_matrix(t: &Trig) -> Matrix3<f64> {
    Matrix3::new(
        -t.s_th,
        0.0,
        1.0,
        t.c_th * t.s_ph,
        t.c_ph,
        0.0,
        t.c_th * t.c_ph,
        -t.s_ph,
        0.0,
    )
}

/// Body torques `[τx, τy, τz]` (N·m, about body x, y, z) to generalized torques
/// `[τ_ψ, τ_θ, τ_φ] = Wᵀ τ_body` (docs/model.md §2.8).
pub fn body_to_generalized_torque(eta: &Vector3<f64>, tau_body: &Vector3<f64>) -> Vector3<f64> {
    euler_rate_matrix(&Trig::new(eta[0], eta[1], eta[2])).transpose() * tau_body
}

/// The rotation body → inertial, `R = Rz(ψ) Ry(θ) Rx(φ)`.
pub fn rotation(t: &Trig) -> Matrix3<f64> {
    let (cps, sps, cth, sth, cph, sph) = (t.c_psi, t.s_psi, t.c_th, t.s_th, t.c_ph, t.s_ph);
    Matrix3::new(
        cps * cth,
        cps * sth * sph - sps * cph,
        cps * sth * cph + sps * sph,
        sps * cth,
        sps * sth * sph + cps * cph,
        sps * sth * cph - cps * sph,
        -sth,
        cth * sph,
        cth * cph,
    )
}

impl Quadrotor {
    /// A model with the given parameters and thrust model. Fails on invalid parameters.
    pub fn new(params: Params, thrust_model: ThrustModel) -> Result<Quadrotor, ModelError> {
        params.validate()?;
        Ok(Quadrotor::from_params(params, thrust_model))
    }

    /// A model with the given parameters and thrust model, unchecked (for parameters already
    /// validated, or constants such as [`Params::PAPER`]); [`Quadrotor::new`] checks them.
    pub const fn from_params(params: Params, thrust_model: ThrustModel) -> Quadrotor {
        let Params {
            mass,
            ixx,
            iyy,
            izz,
            g,
        } = params;
        Model {
            mass,
            ixx,
            iyy,
            izz,
            g,
            thrust_model,
        }
    }

    /// The physical parameters.
    pub fn params(&self) -> Params {
        Params {
            mass: self.mass,
            ixx: self.ixx,
            iyy: self.iyy,
            izz: self.izz,
            g: self.g,
        }
    }

    /// The generalized inertia `M(q) = blockdiag(m I₃, J(η))`.
    pub fn mass_matrix(&self, q: &Vec6) -> Mat6 {
        let mut m = Mat6::zeros();
        for i in 0..3 {
            m[(i, i)] = self.mass;
        }
        m.fixed_view_mut::<3, 3>(3, 3)
            .copy_from(&self.inertia_eta(&Trig::of_q(q)));
        m
    }

    /// The Coriolis matrix `C(q, q̇) = blockdiag(0₃, C_η)`.
    pub fn coriolis(&self, q: &Vec6, qd: &Vec6) -> Mat6 {
        let mut c = Mat6::zeros();
        let etad = Vector3::new(qd[3], qd[4], qd[5]);
        c.fixed_view_mut::<3, 3>(3, 3)
            .copy_from(&self.coriolis_eta(&Trig::of_q(q), &etad));
        c
    }

    /// The gravity term `G = [0, 0, m g, 0, 0, 0]` (the gradient of `U = m g z`).
    pub fn gravity(&self) -> Vec6 {
        let mut g = Vec6::zeros();
        g[2] = self.mass * self.g;
        g
    }

    /// The input matrix `B(q)`: column 0 the thrust direction, columns 1..3 the generalized
    /// torques on ψ, θ, φ.
    pub fn input_matrix(&self, q: &Vec6) -> InputMatrix {
        let mut b = InputMatrix::zeros();
        let d = self.thrust_direction(&Trig::of_q(q));
        b[(0, 0)] = d[0];
        b[(1, 0)] = d[1];
        b[(2, 0)] = d[2];
        b[(3, 1)] = 1.0;
        b[(4, 2)] = 1.0;
        b[(5, 3)] = 1.0;
        b
    }

    /// The total energy `E = ½ q̇ᵀ M q̇ + m g z` (J) of the state `x` ([`Model::energy`] with
    /// `x`'s trigonometry).
    pub fn energy_of(&self, x: &State) -> f64 {
        self.energy(&Trig::of(x), x)
    }

    /// `M(q)⁻¹ v` with the angles' sines and cosines given (see
    /// [`Quadrotor::mass_matrix_solve_at`]).
    pub fn mass_matrix_solve_trig(
        &self,
        t: &Trig,
        theta: f64,
        v: &Vec6,
    ) -> Result<Vec6, ModelError> {
        let (out, singular) = self.mass_matrix_solve(t, v);
        if singular {
            return Err(ModelError::Singularity { theta });
        }
        Ok(out)
    }

    /// The generalized accelerations `q̈` for input `u` and external force `f_ext` (N, inertial).
    ///
    /// Fails at the singularity `|cos θ| < 1e-9` and on non-finite results.
    pub fn qdd(&self, x: &State, u: &Input, f_ext: &Vector3<f64>) -> Result<Vec6, ModelError> {
        Ok(self
            .state_derivative(x, u, f_ext)?
            .fixed_rows::<6>(6)
            .into_owned())
    }

    /// The state derivative `ẋ = [q̇; q̈]`.
    pub fn state_derivative(
        &self,
        x: &State,
        u: &Input,
        f_ext: &Vector3<f64>,
    ) -> Result<State, ModelError> {
        let (dx, singular, nonfinite) = self.derivative(&Trig::of(x), x, u, f_ext);
        if singular {
            Err(ModelError::Singularity { theta: x[4] })
        } else if nonfinite {
            Err(ModelError::NonFinite {
                what: "acceleration",
            })
        } else {
            Ok(dx)
        }
    }

    /// The analytic linearization `(A, B)` at hover (`u = m g`, `η = 0`, rates 0),
    /// docs/model.md §2.7, for this model's thrust model.
    pub fn linearize_hover(&self) -> (StateMatrix, LinInputMatrix) {
        let p = self.params();
        let mut a = StateMatrix::zeros();
        for i in 0..6 {
            a[(i, i + 6)] = 1.0;
        }
        let sign = match self.thrust_model {
            ThrustModel::Paper => -1.0,
            ThrustModel::RigidBody => 1.0,
        };
        a[(6, 4)] = sign * p.g;
        a[(7, 5)] = -sign * p.g;
        let mut b = LinInputMatrix::zeros();
        b[(8, 0)] = 1.0 / p.mass;
        b[(9, 1)] = 1.0 / p.izz;
        b[(10, 2)] = 1.0 / p.iyy;
        b[(11, 3)] = 1.0 / p.ixx;
        (a, b)
    }

    /// Central finite-difference Jacobians `(∂ẋ/∂x, ∂ẋ/∂u)` of the state derivative about any
    /// state and input, with relative step `h` (a good choice is `1e-6`).
    pub fn jacobian_fd(
        &self,
        x: &State,
        u: &Input,
        f_ext: &Vector3<f64>,
        h: f64,
    ) -> Result<(StateMatrix, LinInputMatrix), ModelError> {
        let a = central_difference(x, h, |x| self.state_derivative(x, u, f_ext))?;
        let b = central_difference(u, h, |u| self.state_derivative(x, u, f_ext))?;
        Ok((a, b))
    }

    /// `M(q)⁻¹ v` at the coordinates `q`, using the block structure of `M`
    /// ([`Model::mass_matrix_solve`] with `q`'s trigonometry). Fails at the singularity.
    pub fn mass_matrix_solve_at(&self, q: &Vec6, v: &Vec6) -> Result<Vec6, ModelError> {
        self.mass_matrix_solve_trig(&Trig::of_q(q), q[4], v)
    }
}

/// The model's equations over any lane type ([`Lanes`]): its parameters, one value per lane,
/// and one thrust model for all lanes. At `f64` it is [`Quadrotor`]; the engine flies it in
/// SIMD lanes. Failures are reported as masks, not early returns.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Model<T> {
    /// Mass (kg).
    pub mass: T,
    /// Body inertias (kg m²).
    pub ixx: T,
    /// `Iyy`.
    pub iyy: T,
    /// `Izz`.
    pub izz: T,
    /// Gravity (m/s²).
    pub g: T,
    /// The thrust model of every lane.
    pub thrust_model: ThrustModel,
}

impl<T: Lanes> Model<T> {
    /// The unit thrust direction in inertial axes for the thrust model (paper or rigid-body,
    /// docs/model.md §2.2).
    #[inline(always)]
    pub fn thrust_direction(&self, t: &TrigL<T>) -> Vector3<T> {
        match self.thrust_model {
            ThrustModel::Paper => Vector3::new(-t.s_th, t.c_th * t.s_ph, t.c_th * t.c_ph),
            ThrustModel::RigidBody => Vector3::new(
                t.c_psi * t.s_th * t.c_ph + t.s_psi * t.s_ph,
                t.s_psi * t.s_th * t.c_ph - t.c_psi * t.s_ph,
                t.c_th * t.c_ph,
            ),
        }
    }

    /// `J(η)`'s entries `(j11, j12, j13, j22)` (`j33 = Ixx`, `j23 = 0`).
    #[inline(always)]
    fn inertia_entries(&self, t: &TrigL<T>) -> (T, T, T, T) {
        let (ixx, iyy, izz) = (self.ixx, self.iyy, self.izz);
        let (sth, cth, sph, cph) = (t.s_th, t.c_th, t.s_ph, t.c_ph);
        let j11 = ixx * sth * sth + iyy * cth * cth * sph * sph + izz * cth * cth * cph * cph;
        let j12 = (iyy - izz) * cth * sph * cph;
        let j13 = -ixx * sth;
        let j22 = iyy * cph * cph + izz * sph * sph;
        (j11, j12, j13, j22)
    }

    /// The rotational inertia `J(η)` (docs/model.md §2.1).
    #[inline(always)]
    pub fn inertia_eta(&self, t: &TrigL<T>) -> Matrix3<T> {
        let (j11, j12, j13, j22) = self.inertia_entries(t);
        let z = T::zero();
        Matrix3::new(j11, j12, j13, j12, j22, z, j13, z, self.ixx)
    }

    /// The rotational Coriolis matrix `C(η, η̇)` (docs/model.md §2.3).
    #[inline(always)]
    pub fn coriolis_eta(&self, t: &TrigL<T>, etad: &Vector3<T>) -> Matrix3<T> {
        let (ixx, iyy, izz) = (self.ixx, self.iyy, self.izz);
        let (psd, thd, phd) = (etad[0], etad[1], etad[2]);
        let (sth, cth, sph, cph) = (t.s_th, t.c_th, t.s_ph, t.c_ph);
        let h = T::splat(0.5);
        let mh = T::splat(-0.5);
        let dyz = iyy - izz;
        let c2ph = cph * cph - sph * sph;
        let scth = sth * cth;
        let sph2 = sph * sph;
        let cph2 = cph * cph;
        let spcp = sph * cph;
        let cth2 = cth * cth;
        let c11 = ixx * thd * scth - iyy * thd * scth * sph2 - izz * thd * scth * cph2
            + dyz * phd * cth2 * spcp;
        let c12 = ixx * psd * scth
            - h * ixx * phd * cth
            - iyy * psd * scth * sph2
            - izz * psd * scth * cph2
            - dyz * thd * sth * spcp
            + h * dyz * phd * cth * c2ph;
        let c13 = mh * ixx * thd * cth + dyz * psd * cth2 * spcp + h * dyz * thd * cth * c2ph;
        let c21 = -ixx * psd * scth
            + h * ixx * phd * cth
            + iyy * psd * scth * sph2
            + izz * psd * scth * cph2
            + h * dyz * phd * cth * c2ph;
        let c22 = -dyz * phd * spcp;
        let c23 = h * ixx * psd * cth - dyz * thd * spcp + h * dyz * psd * cth * c2ph;
        let c31 = mh * ixx * thd * cth - dyz * psd * cth2 * spcp - h * dyz * thd * cth * c2ph;
        let c32 = mh * ixx * psd * cth + dyz * thd * spcp - h * dyz * psd * cth * c2ph;
        Matrix3::new(c11, c12, c13, c21, c22, c23, c31, c32, T::zero())
    }

    /// `J(η)⁻¹ r` by the adjugate of the structured `J`, with the lanes where it is singular.
    #[inline(always)]
    pub fn solve_inertia(&self, t: &TrigL<T>, r: &Vector3<T>) -> (Vector3<T>, Mask<T>) {
        let (j11, j12, j13, j22) = self.inertia_entries(t);
        let j33 = self.ixx;
        let det = j11 * j22 * j33 - j12 * j12 * j33 - j13 * j13 * j22;
        let bad = self.inertia_singular(t);
        let a11 = j22 * j33;
        let a12 = -j12 * j33;
        let a13 = -j13 * j22;
        let a22 = j11 * j33 - j13 * j13;
        let a23 = j12 * j13;
        let a33 = j11 * j22 - j12 * j12;
        let v = Vector3::new(
            a11 * r[0] + a12 * r[1] + a13 * r[2],
            a12 * r[0] + a22 * r[1] + a23 * r[2],
            a13 * r[0] + a23 * r[1] + a33 * r[2],
        ) / det;
        (v, bad)
    }

    /// `½ vᵀ M(q) v` for the generalized velocity `v`, with the angles' sines and cosines given.
    #[inline(always)]
    pub fn kinetic(&self, t: &TrigL<T>, v: &SVector<T, 6>) -> T {
        let rot = Vector3::new(v[3], v[4], v[5]);
        T::splat(0.5)
            * (self.mass * (v[0] * v[0] + v[1] * v[1] + v[2] * v[2])
                + rot.dot(&(self.inertia_eta(t) * rot)))
    }

    /// `M(q)⁻¹ v` by the block structure (`v[0..3] / m`, `J(η)⁻¹ v[3..6]`), with the lanes
    /// where `M(q)` is singular (`|cos θ| < 1e-9` or `J(η)` numerically singular).
    #[inline(always)]
    pub fn mass_matrix_solve(&self, t: &TrigL<T>, v: &SVector<T, 6>) -> (SVector<T, 6>, Mask<T>) {
        let sing = Self::singular(t);
        let (rot, bad) = self.solve_inertia(t, &Vector3::new(v[3], v[4], v[5]));
        let m = self.mass;
        let out = SVector::<T, 6>::new(v[0] / m, v[1] / m, v[2] / m, rot[0], rot[1], rot[2]);
        (out, sing | bad)
    }

    /// The hover input `[m g, 0, 0, 0]`.
    #[inline(always)]
    pub fn hover_input(&self) -> Vector4<T> {
        let z = T::zero();
        Vector4::new(self.mass * self.g, z, z, z)
    }

    /// The lanes at the singularity `|cos θ| < 1e-9` ([`SINGULAR_COS_THETA`]).
    #[inline(always)]
    fn singular(t: &TrigL<T>) -> Mask<T> {
        t.c_th.simd_abs().simd_lt(T::splat(SINGULAR_COS_THETA))
    }

    /// The total energy `T + m g z`, with `t` the trigonometry of `x`.
    #[inline(always)]
    pub fn energy(&self, t: &TrigL<T>, x: &SVector<T, 12>) -> T {
        self.kinetic(t, &qd_of(x)) + self.mass * self.g * x[2]
    }

    /// The sines and cosines the model's equations read at the state `x`: all three angles'
    /// with the `rigid-body` thrust model; with the `paper` thrust model, which never reads
    /// `ψ`'s, those of `θ` and `φ` only, at heading zero ([`TrigL::level_heading`]), which
    /// saves one `sin_cos` per evaluation and changes no number of [`Model::derivative`].
    #[inline(always)]
    pub fn trig(&self, x: &SVector<T, 12>) -> TrigL<T> {
        match self.thrust_model {
            ThrustModel::Paper => TrigL::attitude(x[4], x[5]),
            ThrustModel::RigidBody => TrigL::of(x),
        }
    }

    /// The body angular velocity `ω = W(η) η̇` (docs/model.md §2), for the rates `etad`.
    #[inline(always)]
    fn body_rates(t: &TrigL<T>, etad: &Vector3<T>) -> Vector3<T> {
        let (psd, thd, phd) = (etad[0], etad[1], etad[2]);
        let cs = t.c_th * t.s_ph;
        let cc = t.c_th * t.c_ph;
        Vector3::new(
            phd - t.s_th * psd,
            cs * psd + t.c_ph * thd,
            cc * psd - t.s_ph * thd,
        )
    }

    /// The Coriolis force `C(η, η̇) η̇` without the matrix: for `J = Wᵀ I W` and `ω = W η̇`
    /// the Euler-Lagrange equations are `Wᵀ (I ω̇ + ω × I ω) = τ` with `ω̇ = W η̈ + Ẇ η̇`, so
    /// `C η̇ = Wᵀ (I Ẇ η̇ + ω × I ω)` (the same vector as `coriolis_eta(t, η̇) η̇` up to
    /// round-off; about a third of its operations).
    #[inline(always)]
    pub fn coriolis_force(&self, t: &TrigL<T>, etad: &Vector3<T>) -> Vector3<T> {
        let w = Self::body_rates(t, etad);
        let wd = Self::w_dot_etad(t, etad);
        let v = Vector3::new(
            self.ixx * wd[0] + self.gyroscopic(&w, 0),
            self.iyy * wd[1] + self.gyroscopic(&w, 1),
            self.izz * wd[2] + self.gyroscopic(&w, 2),
        );
        // Wᵀ v.
        Vector3::new(
            -t.s_th * v[0] + t.c_th * (t.s_ph * v[1] + t.c_ph * v[2]),
            t.c_ph * v[1] - t.s_ph * v[2],
            v[0],
        )
    }

    /// `Ẇ(η, η̇) η̇`, the part of `ω̇` that does not come from `η̈`.
    #[inline(always)]
    fn w_dot_etad(t: &TrigL<T>, etad: &Vector3<T>) -> Vector3<T> {
        let (psd, thd, phd) = (etad[0], etad[1], etad[2]);
        let (sth, cth, sph, cph) = (t.s_th, t.c_th, t.s_ph, t.c_ph);
        let sth_thd = sth * thd;
        let cth_phd = cth * phd;
        Vector3::new(
            -(cth * thd) * psd,
            (cth_phd * cph - sth_thd * sph) * psd - sph * phd * thd,
            -(sth_thd * cph + cth_phd * sph) * psd - cph * phd * thd,
        )
    }

    /// Entry `i` of `ω × I ω`.
    #[inline(always)]
    fn gyroscopic(&self, w: &Vector3<T>, i: usize) -> T {
        let (a, b, c) = (self.ixx * w[0], self.iyy * w[1], self.izz * w[2]);
        match i {
            0 => w[1] * c - w[2] * b,
            1 => w[2] * a - w[0] * c,
            _ => w[0] * b - w[1] * a,
        }
    }

    /// `η̈ = J(η)⁻¹ (τ − C(η, η̇) η̇)` by the factors of `J = Wᵀ I W`:
    /// `η̈ = W⁻¹ (I⁻¹ (W⁻ᵀ τ − ω × I ω) − Ẇ η̇)` (the body rates' Euler equations, mapped
    /// back to Euler-angle rates), with the lanes where `J(η)` is numerically singular (the
    /// test of [`Model::solve_inertia`]). The same accelerations as the Coriolis matrix and the
    /// adjugate solve up to round-off, with about 80 operations instead of about 190.
    #[inline(always)]
    pub fn rotational_acceleration(
        &self,
        t: &TrigL<T>,
        etad: &Vector3<T>,
        tau: &Vector3<T>,
    ) -> (Vector3<T>, Mask<T>) {
        let (sth, cth, sph, cph) = (t.s_th, t.c_th, t.s_ph, t.c_ph);
        let w = Self::body_rates(t, etad);
        let wd = Self::w_dot_etad(t, etad);
        // W⁻ᵀ τ: Wᵀ a = τ gives a₁ = τ_φ, sφ a₂ + cφ a₃ = (τ_ψ + sθ τ_φ) / cθ, cφ a₂ − sφ a₃ = τ_θ.
        let s = (tau[0] + sth * tau[2]) / cth;
        let d = tau[1];
        let a = Vector3::new(tau[2], sph * s + cph * d, cph * s - sph * d);
        // ω̇ = I⁻¹ (a − ω × I ω) − Ẇ η̇.
        let b = Vector3::new(
            (a[0] - self.gyroscopic(&w, 0)) / self.ixx - wd[0],
            (a[1] - self.gyroscopic(&w, 1)) / self.iyy - wd[1],
            (a[2] - self.gyroscopic(&w, 2)) / self.izz - wd[2],
        );
        // η̈ = W⁻¹ ω̇: cθ ψ̈ = sφ ω̇₂ + cφ ω̇₃, θ̈ = cφ ω̇₂ − sφ ω̇₃, φ̈ = ω̇₁ + sθ ψ̈.
        let psdd = (sph * b[1] + cph * b[2]) / cth;
        let out = Vector3::new(psdd, cph * b[1] - sph * b[2], b[0] + sth * psdd);
        (out, self.inertia_singular(t))
    }

    /// The lanes where `J(η)` is numerically singular: its determinant (by the adjugate's
    /// formula) at most `10⁻¹⁴ |j₁₁ j₂₂ j₃₃|`, or not finite.
    #[inline(always)]
    fn inertia_singular(&self, t: &TrigL<T>) -> Mask<T> {
        let (j11, j12, j13, j22) = self.inertia_entries(t);
        let j33 = self.ixx;
        let det = j11 * j22 * j33 - j12 * j12 * j33 - j13 * j13 * j22;
        let scale = j11.simd_abs() * j22.simd_abs() * j33.simd_abs();
        det.simd_abs().simd_le(T::splat(1e-14) * scale) | !finite(det)
    }

    /// The state derivative for input `u` and external force `f_ext`, with the lanes where the
    /// scalar model reports a singularity and those where the result is not finite.
    #[inline(always)]
    pub fn derivative(
        &self,
        t: &TrigL<T>,
        x: &SVector<T, 12>,
        u: &Vector4<T>,
        f_ext: &Vector3<T>,
    ) -> (SVector<T, 12>, Mask<T>, Mask<T>) {
        let sing = Self::singular(t);
        let d = self.thrust_direction(t);
        let acc = (d * u[0] + f_ext) / self.mass - Vector3::new(T::zero(), T::zero(), self.g);
        let etad = Vector3::new(x[9], x[10], x[11]);
        let (etadd, bad) = self.rotational_acceleration(t, &etad, &Vector3::new(u[1], u[2], u[3]));
        let out = SVector::<T, 6>::new(acc[0], acc[1], acc[2], etadd[0], etadd[1], etadd[2]);
        let nonfinite = !all_finite(&out);
        let mut dx = SVector::<T, 12>::zeros();
        for i in 0..6 {
            dx[i] = x[i + 6];
            dx[i + 6] = out[i];
        }
        (dx, sing | bad, nonfinite)
    }
}

/// The central finite-difference Jacobian of `f` at `v`, column `j` with the step
/// `h (1 + |v_j|)`.
fn central_difference<const N: usize>(
    v: &SVector<f64, N>,
    h: f64,
    f: impl Fn(&SVector<f64, N>) -> Result<State, ModelError>,
) -> Result<SMatrix<f64, 12, N>, ModelError> {
    let mut out = SMatrix::<f64, 12, N>::zeros();
    for j in 0..N {
        let step = h * (1.0 + v[j].abs());
        let mut plus = *v;
        let mut minus = *v;
        plus[j] += step;
        minus[j] -= step;
        out.set_column(j, &((f(&plus)? - f(&minus)?) / (2.0 * step)));
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn structured_solve_matches_lu() {
        let model = Quadrotor::new(
            Params {
                mass: 0.5,
                ixx: 0.007,
                iyy: 0.008,
                izz: 0.015,
                g: 9.81,
            },
            ThrustModel::Paper,
        )
        .unwrap();
        let t = Trig::new(0.3, -0.7, 1.1);
        let j = model.inertia_eta(&t);
        let r = Vector3::new(0.3, -1.0, 2.0);
        let (a, singular) = model.solve_inertia(&t, &r);
        assert!(!singular);
        let b = j.lu().solve(&r).unwrap();
        assert!((a - b).norm() < 1e-10 * b.norm());
    }

    #[test]
    fn inertia_is_w_transpose_i_w() {
        let model = Quadrotor::new(
            Params {
                mass: 0.5,
                ixx: 0.7,
                iyy: 0.8,
                izz: 1.5,
                g: 9.81,
            },
            ThrustModel::Paper,
        )
        .unwrap();
        let t = Trig::new(0.3, -0.7, 1.1);
        let w = euler_rate_matrix(&t);
        let i = Matrix3::from_diagonal(&Vector3::new(0.7, 0.8, 1.5));
        assert!((w.transpose() * i * w - model.inertia_eta(&t)).norm() < 1e-14);
    }

    #[test]
    fn quadrotor_is_the_model_at_f64() {
        let p = Params {
            mass: 0.5,
            ixx: 0.007,
            iyy: 0.008,
            izz: 0.015,
            g: 9.81,
        };
        let q = Quadrotor::new(p, ThrustModel::RigidBody).unwrap();
        assert_eq!(q, Quadrotor::from_params(p, ThrustModel::RigidBody));
        assert_eq!(q.params(), p);
        assert_eq!(
            (q.mass, q.ixx, q.iyy, q.izz, q.g),
            (0.5, 0.007, 0.008, 0.015, 9.81)
        );
        // `new` checks what `from_params` takes as given.
        let bad = Params { ixx: 0.0, ..p };
        assert!(Quadrotor::new(bad, ThrustModel::Paper).is_err());
        assert_eq!(Quadrotor::from_params(bad, ThrustModel::Paper).ixx, 0.0);
        // The state-taking energy is the generic one at the state's trigonometry, and equals
        // ½ q̇ᵀ M(q) q̇ + m g z from the matrix.
        let x = State::from_iterator((0..12).map(|i| 0.1 * i as f64 - 0.4));
        let qd = qd_of(&x);
        let by_matrix = 0.5 * qd.dot(&(q.mass_matrix(&q_of(&x)) * qd)) + p.mass * p.g * x[2];
        assert_eq!(q.energy_of(&x), q.energy(&Trig::of(&x), &x));
        assert!((q.energy_of(&x) - by_matrix).abs() < 1e-12 * by_matrix.abs().max(1.0));
    }

    #[test]
    fn invalid_parameters_are_named() {
        let mut p = Params::PAPER;
        p.iyy = -1.0;
        let err = p.validate().unwrap_err();
        assert!(matches!(
            err,
            ModelError::InvalidParameter { field: "iyy", .. }
        ));
        p.iyy = f64::NAN;
        assert!(p.validate().is_err());
    }

    #[test]
    fn singularity_is_an_error() {
        let model = Quadrotor::new(Params::PAPER, ThrustModel::Paper).unwrap();
        let mut x = State::zeros();
        x[4] = std::f64::consts::FRAC_PI_2;
        let err = model
            .qdd(&x, &model.hover_input(), &Vector3::zeros())
            .unwrap_err();
        assert!(matches!(err, ModelError::Singularity { .. }));
    }
}
