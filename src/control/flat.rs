//! Differential-flatness feed-forward (docs/model.md §4.7).
//!
//! The flat outputs of the Euler-Lagrange model are the position `p = [x, y, z]` and the yaw `ψ`.
//! From a [`RefSample`] (the flat outputs and their derivatives: position up to the snap, yaw up
//! to its second derivative) [`flat_reference`] returns the reference state
//! `x_ref = [p, ψ, θ, φ, ṗ, ψ̇, θ̇, φ̇]` and the input `u_ff = [u, τ_ψ, τ_θ, τ_φ]` that fly it
//! exactly on `M(q) q̈ + C(q, q̇) q̇ + G = B(q) u` (no external force):
//!
//! ```text
//! F   = m (p̈ + g e₃)                    (the thrust vector, N, inertial axes)
//! u   = ‖F‖
//! paper:       φ = atan2(F_y, F_z),  θ = atan2(−F_x, √(F_y² + F_z²))
//! rigid-body:  G = Rz(ψ)ᵀ F,  θ = atan2(G_x, G_z),  φ = atan2(−G_y, √(G_x² + G_z²))
//! τ   = J(η) η̈ + C_η(η, η̇) η̇          (η = [ψ, θ, φ])
//! ```
//!
//! The angle rates and accelerations follow from `Ḟ = m p⃛` and `F̈ = m p⁗` by differentiating
//! the `atan2` and the square root exactly (no finite differences). The branch taken is the one
//! with positive thrust, `|θ| < π/2` and `|φ| < π/2`.

use crate::math::Libm;
use crate::model::{Input, Quadrotor, SINGULAR_COS_THETA, State, ThrustModel, Trig, Vec6};
use nalgebra::Vector3;
use thiserror::Error;

/// A sample of a reference trajectory: the flat outputs and their time derivatives.
///
/// SI units, inertial (world) frame, z up. The yaw is the `ψ` of `q = [x, y, z, ψ, θ, φ]` (rad),
/// not wrapped.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RefSample {
    /// Position `p` (m).
    pub pos: Vector3<f64>,
    /// Velocity `ṗ` (m/s).
    pub vel: Vector3<f64>,
    /// Acceleration `p̈` (m/s²).
    pub acc: Vector3<f64>,
    /// Jerk `p⃛` (m/s³).
    pub jerk: Vector3<f64>,
    /// Snap `p⁗` (m/s⁴).
    pub snap: Vector3<f64>,
    /// Yaw `ψ` (rad).
    pub yaw: f64,
    /// Yaw rate `ψ̇` (rad/s).
    pub yaw_rate: f64,
    /// Yaw acceleration `ψ̈` (rad/s²).
    pub yaw_acc: f64,
}

impl RefSample {
    /// At rest at `pos` with yaw `yaw`: every derivative zero.
    pub fn at_rest(pos: Vector3<f64>, yaw: f64) -> RefSample {
        RefSample {
            pos,
            vel: Vector3::zeros(),
            acc: Vector3::zeros(),
            jerk: Vector3::zeros(),
            snap: Vector3::zeros(),
            yaw,
            yaw_rate: 0.0,
            yaw_acc: 0.0,
        }
    }

    /// `true` when every entry is finite.
    pub fn is_finite(&self) -> bool {
        [self.pos, self.vel, self.acc, self.jerk, self.snap]
            .iter()
            .all(|v| v.iter().all(|x| x.is_finite()))
            && self.yaw.is_finite()
            && self.yaw_rate.is_finite()
            && self.yaw_acc.is_finite()
    }
}

/// The feed-forward of a [`RefSample`]: the reference state and the input that flies it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FlatReference {
    /// `[x, y, z, ψ, θ, φ, ẋ, ẏ, ż, ψ̇, θ̇, φ̇]` (model order).
    pub state: State,
    /// `[u, τ_ψ, τ_θ, τ_φ]` (N, N·m): the thrust and the generalized torques.
    pub input: Input,
    /// The angle accelerations `η̈ = [ψ̈, θ̈, φ̈]` (rad/s²) the torques produce.
    pub eta_acc: Vector3<f64>,
}

/// Why a sample has no feed-forward.
#[derive(Debug, Clone, Copy, PartialEq, Error)]
pub enum FlatError {
    /// An entry of the sample is NaN or infinite.
    #[error("the reference sample is not finite")]
    NonFinite,
    /// `‖p̈ + g e₃‖` is (near) zero: free fall, the attitude is undefined.
    #[error(
        "the required thrust {} N is zero (free fall): the attitude is undefined",
        crate::validate::g4(*.thrust)
    )]
    ZeroThrust {
        /// `‖F‖` (N).
        thrust: f64,
    },
    /// The required attitude is at the singularity `|θ| = π/2` (or, for the rigid-body model,
    /// `|φ| = π/2`).
    #[error(
        "the required attitude theta = {} rad, phi = {} rad is singular",
        crate::validate::g4(*.theta),
        crate::validate::g4(*.phi)
    )]
    Singularity {
        /// The pitch found (rad).
        theta: f64,
        /// The roll found (rad).
        phi: f64,
    },
}

/// A value with its first two time derivatives.
#[derive(Debug, Clone, Copy)]
struct D2 {
    v: f64,
    d: f64,
    dd: f64,
}

impl D2 {
    fn neg(self) -> D2 {
        D2 {
            v: -self.v,
            d: -self.d,
            dd: -self.dd,
        }
    }
}

/// `atan2(y, x)` and its derivatives: `α̇ = (x ẏ − y ẋ)/(x² + y²)`,
/// `α̈ = ((x ÿ − y ẍ)(x² + y²) − (x ẏ − y ẋ) 2 (x ẋ + y ẏ)) / (x² + y²)²`.
fn atan2_d2(y: D2, x: D2) -> D2 {
    let den = x.v * x.v + y.v * y.v;
    let num = x.v * y.d - y.v * x.d;
    let num_d = x.v * y.dd - y.v * x.dd;
    let den_d = 2.0 * (x.v * x.d + y.v * y.d);
    D2 {
        v: y.v.libm_atan2(x.v),
        d: num / den,
        dd: (num_d * den - num * den_d) / (den * den),
    }
}

/// `√(a² + b²)` and its derivatives: `ρ̇ = (a ȧ + b ḃ)/ρ`, `ρ̈ = (ȧ² + a ä + ḃ² + b b̈ − ρ̇²)/ρ`.
fn hypot_d2(a: D2, b: D2) -> D2 {
    let r = a.v.libm_hypot(b.v);
    let rd = (a.v * a.d + b.v * b.d) / r;
    let rdd = (a.d * a.d + a.v * a.dd + b.d * b.d + b.v * b.dd - rd * rd) / r;
    D2 {
        v: r,
        d: rd,
        dd: rdd,
    }
}

/// The reference state and feed-forward input that fly `r` exactly on `model` (module docs).
///
/// Fails on a non-finite sample, at zero required thrust (`p̈ = −g e₃`) and where the required
/// attitude is singular.
pub fn flat_reference(model: &Quadrotor, r: &RefSample) -> Result<FlatReference, FlatError> {
    if !r.is_finite() {
        return Err(FlatError::NonFinite);
    }
    let m = model.mass;
    let f = m * (r.acc + Vector3::new(0.0, 0.0, model.g));
    let fd = m * r.jerk;
    let fdd = m * r.snap;
    let thrust = f.norm();
    if !(thrust.is_finite() && thrust > 1e-12 * m * model.g.abs().max(1.0)) {
        return Err(FlatError::ZeroThrust { thrust });
    }
    let comp = |i: usize| D2 {
        v: f[i],
        d: fd[i],
        dd: fdd[i],
    };
    let (theta, phi) = match model.thrust_model {
        ThrustModel::Paper => {
            // F/u = [−sθ, cθ sφ, cθ cφ]
            let (fx, fy, fz) = (comp(0), comp(1), comp(2));
            let phi = atan2_d2(fy, fz);
            let rho = hypot_d2(fy, fz);
            if !(rho.v.is_finite() && rho.v > SINGULAR_COS_THETA * thrust) {
                return Err(FlatError::Singularity {
                    theta: (-fx.v).libm_atan2(rho.v),
                    phi: phi.v,
                });
            }
            (atan2_d2(fx.neg(), rho), phi)
        }
        ThrustModel::RigidBody => {
            // G = Rz(ψ)ᵀ F = u [sθ cφ, −sφ, cθ cφ];
            // Ġ = Rzᵀ Ḟ + ψ̇ S Rzᵀ F,  G̈ = Rzᵀ F̈ + 2 ψ̇ S Rzᵀ Ḟ + ψ̈ S Rzᵀ F − ψ̇² Rzᵀ F (xy part),
            // with S (a, b) = (b, −a).
            let (s, c) = r.yaw.libm_sin_cos();
            let rot = |v: &Vector3<f64>| (c * v[0] + s * v[1], -s * v[0] + c * v[1]);
            let (w, wd) = (r.yaw_rate, r.yaw_acc);
            let (a0, b0) = rot(&f);
            let (a1, b1) = rot(&fd);
            let (a2, b2) = rot(&fdd);
            let gx = D2 {
                v: a0,
                d: a1 + w * b0,
                dd: a2 + 2.0 * w * b1 + wd * b0 - w * w * a0,
            };
            let gy = D2 {
                v: b0,
                d: b1 - w * a0,
                dd: b2 - 2.0 * w * a1 - wd * a0 - w * w * b0,
            };
            let gz = comp(2);
            let theta = atan2_d2(gx, gz);
            let rho = hypot_d2(gx, gz);
            if !(rho.v.is_finite() && rho.v > SINGULAR_COS_THETA * thrust) {
                return Err(FlatError::Singularity {
                    theta: theta.v,
                    phi: (-gy.v).libm_atan2(rho.v),
                });
            }
            (theta, atan2_d2(gy.neg(), rho))
        }
    };
    let trig = Trig::new(r.yaw, theta.v, phi.v);
    if !(trig.c_th.is_finite() && trig.c_th.abs() >= SINGULAR_COS_THETA) {
        return Err(FlatError::Singularity {
            theta: theta.v,
            phi: phi.v,
        });
    }
    let eta_d = Vector3::new(r.yaw_rate, theta.d, phi.d);
    let eta_acc = Vector3::new(r.yaw_acc, theta.dd, phi.dd);
    let tau = model.inertia_eta(&trig) * eta_acc + model.coriolis_eta(&trig, &eta_d) * eta_d;
    let q = Vec6::new(r.pos[0], r.pos[1], r.pos[2], r.yaw, theta.v, phi.v);
    let qd = Vec6::new(r.vel[0], r.vel[1], r.vel[2], eta_d[0], eta_d[1], eta_d[2]);
    let out = FlatReference {
        state: crate::model::state_from(&q, &qd),
        input: Input::new(thrust, tau[0], tau[1], tau[2]),
        eta_acc,
    };
    if out
        .state
        .iter()
        .chain(out.input.iter())
        .all(|v| v.is_finite())
    {
        Ok(out)
    } else {
        Err(FlatError::NonFinite)
    }
}

/// A controller flown with flat feed-forward (`feedforward = "flat"`, docs/model.md §4.7):
/// along a trajectory it regulates about the flat reference state (with the attitude and
/// rates that fly the trajectory on the model) and adds the flat input's deviation from hover,
/// `u = u_ff + (κ(x, x_flat) − [m g, 0, 0, 0])`. Without a trajectory sample it is the inner
/// law unchanged.
pub struct FlatFeedforward {
    inner: std::sync::Arc<dyn super::Controller>,
    model: Quadrotor,
}

impl FlatFeedforward {
    /// Wraps `inner`, designed on `model`.
    pub fn new(inner: std::sync::Arc<dyn super::Controller>, model: Quadrotor) -> FlatFeedforward {
        FlatFeedforward { inner, model }
    }
}

impl super::Controller for FlatFeedforward {
    fn kind(&self) -> super::ControllerKind {
        self.inner.kind()
    }

    fn control(&self, x: &State, x_ref: &State) -> Result<Input, crate::model::ModelError> {
        self.inner.control(x, x_ref)
    }

    fn reference_state(&self, r: &super::RefPoint) -> State {
        match &r.sample {
            Some(s) => flat_reference(&self.model, s).map_or(r.state, |f| f.state),
            None => r.state,
        }
    }

    fn control_at(
        &self,
        x: &State,
        r: &super::RefPoint,
    ) -> Result<Input, crate::model::ModelError> {
        let Some(s) = &r.sample else {
            return self.inner.control(x, &r.state);
        };
        let f =
            flat_reference(&self.model, s).map_err(|_| crate::model::ModelError::NonFinite {
                what: "the flat feed-forward of the reference",
            })?;
        let u = self.inner.control(x, &f.state)?;
        Ok(f.input + (u - self.model.hover_input()))
    }

    fn lyapunov(&self, x: &State, x_ref: &State) -> Option<f64> {
        self.inner.lyapunov(x, x_ref)
    }

    fn damping_bound(&self) -> Option<f64> {
        self.inner.damping_bound()
    }

    fn energy_gain(&self) -> Option<f64> {
        self.inner.energy_gain()
    }
}
