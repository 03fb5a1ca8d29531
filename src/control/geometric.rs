//! The geometric tracking controller on SE(3) of Lee, Leok and McClamroch (CDC 2010,
//! arXiv:1003.2005), written in quadctl's frame (world z up, body z up, thrust along body
//! `+z`; docs/model.md §11). With `e_x = x − x_d`, `e_v = v − v_d`:
//!
//! ```text
//! F_d = −k_x e_x − k_v e_v + m g e₃ + m ẍ_d
//! f   = F_d · R e₃                         (collective thrust, may be negative)
//! b₃d = F_d / |F_d|,  b₂d = b₃d × b₁c / |b₃d × b₁c|,  b₁d = b₂d × b₃d,  R_d = [b₁d b₂d b₃d]
//! e_R = ½ (R_dᵀ R − Rᵀ R_d)^∨,  e_Ω = Ω − Rᵀ R_d Ω_d
//! M   = −k_R e_R − k_Ω e_Ω + Ω × J Ω − J (Ω̂ Rᵀ R_d Ω_d − Rᵀ R_d Ω̇_d)
//! ```
//!
//! with `b₁c = [cos ψ_d, sin ψ_d, 0]` from the reference yaw. `Ω̂_d = R_dᵀ Ṙ_d` and `Ω̇_d`
//! ([`AngularFeedforward::Exact`], the paper's, the default) are the exact derivatives of this
//! `R_d`: `Ḟ_d`, `F̈_d` from the reference's jerk and snap (the trajectory layer's flat
//! outputs) and the error rates `ė_v = a − ẍ_d`, `ë_v = ȧ − x⃛_d`, with `a = f R e₃/m − g e₃`
//! and `ȧ = (ḟ R e₃ + f R Ω̂ e₃)/m` the model's acceleration and jerk under the commanded
//! thrust. [`AngularFeedforward::Flat`] takes instead the derivatives of the attitude `R_d*`
//! built in the same way from the flat outputs alone, `F* = m (ẍ_d + g e₃)`, `Ḟ* = m x⃛_d`,
//! `F̈* = m x⁗_d` (equal to the exact ones at zero position and velocity error). A step
//! reference has zero velocity, acceleration, jerk, snap and yaw rates between its steps.

use super::{AttitudeError, Command, Controller, ControllerKind, Observation, RefPoint};
use crate::model::{Input, ModelError, Quadrotor, State};
use nalgebra::{Matrix3, Vector3};

/// The gains of [`Geometric`] (per axis; a scalar gain is the same on each axis).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GeometricGains {
    /// Position gain `k_x` (N/m).
    pub k_x: Vector3<f64>,
    /// Velocity gain `k_v` (N s/m).
    pub k_v: Vector3<f64>,
    /// Attitude gain `k_R` (N m).
    pub k_r: Vector3<f64>,
    /// Angular-rate gain `k_Ω` (N m s).
    pub k_omega: Vector3<f64>,
}

/// The desired attitude and its first two derivatives.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DesiredAttitude {
    /// `R_d`.
    pub r: Matrix3<f64>,
    /// `Ω_d` with `Ω̂_d = R_dᵀ Ṙ_d` (rad/s).
    pub omega: Vector3<f64>,
    /// `Ω̇_d` (rad/s²).
    pub omega_dot: Vector3<f64>,
}

/// `x̂`, the skew matrix with `x̂ y = x × y`.
pub fn hat(x: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -x[2], x[1], x[2], 0.0, -x[0], -x[1], x[0], 0.0)
}

/// `S^∨` of a skew matrix `S`; for any matrix, the `^∨` of its skew part `½ (S − Sᵀ)`.
pub fn vee(s: &Matrix3<f64>) -> Vector3<f64> {
    0.5 * Vector3::new(
        s[(2, 1)] - s[(1, 2)],
        s[(0, 2)] - s[(2, 0)],
        s[(1, 0)] - s[(0, 1)],
    )
}

/// The unit vector `b = v/|v|` of `v` and its derivatives, from `v`, `v̇`, `v̈`.
fn unit_derivatives(
    v: &Vector3<f64>,
    vd: &Vector3<f64>,
    vdd: &Vector3<f64>,
) -> (Vector3<f64>, Vector3<f64>, Vector3<f64>) {
    let n = v.norm();
    let b = v / n;
    let nd = b.dot(vd);
    let bd = (vd - b * nd) / n;
    let ndd = bd.dot(vd) + b.dot(vdd);
    let bdd = (vdd - b * ndd - bd * (2.0 * nd)) / n;
    (b, bd, bdd)
}

/// `R_d`, `Ω_d`, `Ω̇_d` of the desired force `F_d` (with `Ḟ_d`, `F̈_d`) and the yaw `ψ`
/// (with `ψ̇`, `ψ̈`), as the paper builds `R_d`. `None` where `F_d = 0` or `b₃d ∥ b₁c`.
pub fn desired_attitude(f: [&Vector3<f64>; 3], yaw: [f64; 3]) -> Option<DesiredAttitude> {
    let [fd, fdd, fddd] = f;
    if !(fd.norm() > 1e-12) {
        return None;
    }
    let (b3, b3d, b3dd) = unit_derivatives(fd, fdd, fddd);
    let (s, c) = yaw[0].sin_cos();
    let b1c = Vector3::new(c, s, 0.0);
    let b1cd = Vector3::new(-s, c, 0.0) * yaw[1];
    let b1cdd = Vector3::new(-c, -s, 0.0) * (yaw[1] * yaw[1]) + Vector3::new(-s, c, 0.0) * yaw[2];
    let cr = b3.cross(&b1c);
    if !(cr.norm() > 1e-9) {
        return None;
    }
    let crd = b3d.cross(&b1c) + b3.cross(&b1cd);
    let crdd = b3dd.cross(&b1c) + 2.0 * b3d.cross(&b1cd) + b3.cross(&b1cdd);
    let (b2, b2d, b2dd) = unit_derivatives(&cr, &crd, &crdd);
    let b1 = b2.cross(&b3);
    let b1d = b2d.cross(&b3) + b2.cross(&b3d);
    let b1dd = b2dd.cross(&b3) + 2.0 * b2d.cross(&b3d) + b2.cross(&b3dd);
    let r = Matrix3::from_columns(&[b1, b2, b3]);
    let rd = Matrix3::from_columns(&[b1d, b2d, b3d]);
    let rdd = Matrix3::from_columns(&[b1dd, b2dd, b3dd]);
    Some(DesiredAttitude {
        r,
        omega: vee(&(r.transpose() * rd)),
        omega_dot: vee(&(r.transpose() * rdd)),
    })
}

/// The attitude error function `Ψ = ½ tr(I − R_dᵀ R)` (in `[0, 2]` for rotations), computed
/// as `¼ ‖R_d − R‖²_F` (equal for rotations, and never negative in rounding).
pub fn attitude_error_function(r_d: &Matrix3<f64>, r: &Matrix3<f64>) -> f64 {
    0.25 * (r_d - r).norm_squared()
}

/// `e_R = ½ (R_dᵀ R − Rᵀ R_d)^∨`.
pub fn attitude_error(r_d: &Matrix3<f64>, r: &Matrix3<f64>) -> Vector3<f64> {
    let m = r_d.transpose() * r;
    0.5 * vee(&(m - m.transpose()))
}

/// What one evaluation of the law gives.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GeometricOutput {
    /// Collective thrust `f` (N).
    pub thrust: f64,
    /// Body moment `M` (N m).
    pub moment: Vector3<f64>,
    /// The desired attitude and its derivatives.
    pub desired: DesiredAttitude,
    /// The logged error terms.
    pub error: AttitudeError,
}

/// The geometric controller (module docs). Commands a body wrench.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Geometric {
    mass: f64,
    g: f64,
    inertia: Matrix3<f64>,
    gains: GeometricGains,
    feedforward: AngularFeedforward,
    thrust_range: Option<(f64, f64)>,
}

/// Where the geometric law's `Ω_d`, `Ω̇_d` come from (`angular_feedforward` in scenario files).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum AngularFeedforward {
    /// The exact derivatives of the `R_d` flown, as in the paper (the default; module docs).
    #[default]
    Exact,
    /// The derivatives of the flat outputs' attitude `R_d*` (module docs).
    Flat,
    /// None: `Ω_d = Ω̇_d = 0`.
    None,
}

impl Geometric {
    /// The law for the mass, inertia and `g` of `model`, with `gains` and the angular
    /// feed-forward `feedforward` ([`AngularFeedforward::None`]: `e_Ω = Ω` and
    /// `M = −k_R e_R − k_Ω Ω + Ω × J Ω`).
    pub fn new(
        model: &Quadrotor,
        gains: GeometricGains,
        feedforward: AngularFeedforward,
    ) -> Geometric {
        let p = model.params();
        Geometric {
            mass: p.mass,
            g: p.g,
            inertia: Matrix3::from_diagonal(&Vector3::new(p.ixx, p.iyy, p.izz)),
            gains,
            feedforward,
            thrust_range: None,
        }
    }

    /// The same law for a plant that realizes a collective thrust only in `[lo, hi]` (N; the
    /// rotors' [`crate::plant::Allocator::collective_range`]): [`AngularFeedforward::Exact`]
    /// then takes the acceleration and jerk under the thrust that can act, `f` clamped to
    /// `[lo, hi]` (and `ḟ = 0` while clamped), not under the commanded one (docs/model.md
    /// §11.3). Without it (the default, and with `actuation = "wrench"`) the thrust acts as
    /// commanded, as in the paper. The thrust and moment commanded are unchanged.
    pub fn with_thrust_range(mut self, lo: f64, hi: f64) -> Geometric {
        self.thrust_range = Some((lo, hi));
        self
    }

    /// The collective-thrust range the exact feed-forward assumes (`None`: any thrust acts).
    pub fn thrust_range(&self) -> Option<(f64, f64)> {
        self.thrust_range
    }

    /// The gains.
    pub fn gains(&self) -> &GeometricGains {
        &self.gains
    }

    /// The law at observation `obs` against the reference point `r`.
    pub fn evaluate(&self, obs: &Observation, r: &RefPoint) -> Result<GeometricOutput, ModelError> {
        let b = &obs.body;
        let k = &self.gains;
        let (m, g) = (self.mass, self.g);
        let e3 = Vector3::z();
        let (xd, vd, ad, jd, sd, yaw) = match &r.sample {
            Some(s) => (
                s.pos,
                s.vel,
                s.acc,
                s.jerk,
                s.snap,
                [s.yaw, s.yaw_rate, s.yaw_acc],
            ),
            None => {
                let x = &r.state;
                let z = Vector3::zeros();
                (
                    Vector3::new(x[0], x[1], x[2]),
                    Vector3::new(x[6], x[7], x[8]),
                    z,
                    z,
                    z,
                    [x[3], x[9], 0.0],
                )
            }
        };
        let ex = b.p - xd;
        let ev = b.v - vd;
        let f_d = -k.k_x.component_mul(&ex) - k.k_v.component_mul(&ev) + e3 * (m * g) + ad * m;
        let re3 = b.r * e3;
        let thrust = f_d.dot(&re3);
        let w_hat = hat(&b.omega);
        let z = Vector3::zeros();
        let fail = ModelError::NonFinite {
            what: "desired attitude (F_d = 0 or b3d parallel to the yaw direction)",
        };
        let desired = match self.feedforward {
            AngularFeedforward::Exact => {
                // The model's acceleration and jerk under the thrust that acts (the commanded
                // one, or on rotors the nearest they can give), for the error rates.
                let re3_dot = b.r * (w_hat * e3);
                let (acting, clamped) = match self.thrust_range {
                    Some((lo, _)) if thrust < lo => (lo, true),
                    Some((_, hi)) if thrust > hi => (hi, true),
                    _ => (thrust, false),
                };
                let acc = re3 * (acting / m) - e3 * g;
                let ev_dot = acc - ad;
                let f_d_dot = -k.k_x.component_mul(&ev) - k.k_v.component_mul(&ev_dot) + jd * m;
                let thrust_dot = if clamped {
                    0.0
                } else {
                    f_d_dot.dot(&re3) + f_d.dot(&re3_dot)
                };
                let jerk = (re3 * thrust_dot + re3_dot * acting) / m;
                let ev_ddot = jerk - jd;
                let f_d_ddot =
                    -k.k_x.component_mul(&ev_dot) - k.k_v.component_mul(&ev_ddot) + sd * m;
                desired_attitude([&f_d, &f_d_dot, &f_d_ddot], yaw).ok_or(fail)?
            }
            AngularFeedforward::Flat | AngularFeedforward::None => {
                let r_d = desired_attitude([&f_d, &z, &z], [yaw[0], 0.0, 0.0])
                    .ok_or(fail.clone())?
                    .r;
                // Ω_d, Ω̇_d of the flat outputs: the attitude that flies the reference exactly.
                let flat = desired_attitude([&((ad + e3 * g) * m), &(jd * m), &(sd * m)], yaw)
                    .ok_or(fail)?;
                DesiredAttitude {
                    r: r_d,
                    omega: flat.omega,
                    omega_dot: flat.omega_dot,
                }
            }
        };
        let (wd, wd_dot) = if self.feedforward != AngularFeedforward::None {
            (desired.omega, desired.omega_dot)
        } else {
            (Vector3::zeros(), Vector3::zeros())
        };
        let rt_rd = b.r.transpose() * desired.r;
        let e_r = attitude_error(&desired.r, &b.r);
        let e_w = b.omega - rt_rd * wd;
        let j = &self.inertia;
        let moment = -k.k_r.component_mul(&e_r) - k.k_omega.component_mul(&e_w)
            + b.omega.cross(&(j * b.omega))
            - j * (w_hat * rt_rd * wd - rt_rd * wd_dot);
        Ok(GeometricOutput {
            thrust,
            moment,
            desired,
            error: AttitudeError {
                psi: attitude_error_function(&desired.r, &b.r),
                e_r: e_r.into(),
                e_omega: e_w.into(),
            },
        })
    }
}

impl Controller for Geometric {
    fn kind(&self) -> ControllerKind {
        ControllerKind::Geometric
    }

    /// The generalized input of the law's wrench at the Euler state `x` (`τ_η = W(η)ᵀ M`),
    /// for callers of the Euler interface.
    fn control(&self, x: &State, x_ref: &State) -> Result<Input, ModelError> {
        let r = RefPoint {
            t: 0.0,
            state: *x_ref,
            sample: None,
        };
        self.control_at(x, &r)
    }

    fn control_at(&self, x: &State, r: &RefPoint) -> Result<Input, ModelError> {
        let o = self.evaluate(&Observation::of_euler(r.t, x), r)?;
        Ok(crate::sim::wrench_to_generalized(o.thrust, &o.moment, x))
    }

    fn command_kind(&self) -> super::CommandKind {
        super::CommandKind::Wrench
    }

    fn needs_euler(&self) -> bool {
        false
    }

    fn command(&self, obs: &Observation, r: &RefPoint) -> Result<Command, ModelError> {
        Ok(self.command_logged(obs, r)?.0)
    }

    /// One evaluation gives the wrench and the logged `Ψ`, `e_R`, `e_Ω`.
    fn command_logged(
        &self,
        obs: &Observation,
        r: &RefPoint,
    ) -> Result<(Command, Option<AttitudeError>), ModelError> {
        let o = self.evaluate(obs, r)?;
        let c = Command::Wrench {
            thrust: o.thrust,
            moment: o.moment,
        };
        Ok((c, Some(o.error)))
    }
}
