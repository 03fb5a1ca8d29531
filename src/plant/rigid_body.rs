//! The Newton-Euler rigid body on a unit quaternion (`docs/model.md` §8.1).
//!
//! The 17-entry state [`PlantState`]:
//!
//! | entries | symbol | meaning | unit |
//! |---|---|---|---|
//! | 0..3   | `p`   | position of the centre of mass, world frame (z up) | m |
//! | 3..6   | `v`   | velocity, world frame | m/s |
//! | 6..10  | `q`   | unit quaternion body → world, `[w, x, y, z]` (scalar first) | – |
//! | 10..13 | `ω_B` | body angular velocity, body frame (x forward, y left, z up) | rad/s |
//! | 13..17 | `Ω`   | rotor speeds, rotors 1..4 | rad/s |
//!
//! Dynamics, with `R = R(q)`, `T_i = k_T Ω_i²`, `I = diag(Ixx, Iyy, Izz)`:
//!
//! ```text
//! ṗ = v
//! m v̇ = R (Σ T_i e₃ + F_aero,B) − m g e₃ + F_ext
//! q̇ = ½ q ⊗ (0, ω_B)
//! I ω̇_B = Σ r_i × T_i e₃ + Σ dir_i k_Q Ω_i² e₃ + τ_aero,B − ω_B × I ω_B
//! Ω̇_i = (Ω_cmd,i − Ω_i) / τ_m
//! ```
//!
//! `Ω_cmd` is clamped to `[Ω_min, Ω_max]`. The motor equation is linear under the held
//! command, so [`RigidBody::step`] integrates it exactly, not by RK4: over a step from `t`,
//! `Ω(t + s) = Ω_cmd + (Ω(t) − Ω_cmd) e^{−s/τ_m}` ([`super::motor_step_response`]); the RK4
//! stages of the rest of the state use these speeds at `t + dt/2` and `t + dt`, the first
//! stage the values that make RK4's quadrature of the rotor terms exact,
//! and the step ends with `Ω(t + dt)` in closed form. With `τ_m = 0` the rotors follow the command instantaneously:
//! the forces use `Ω_cmd` directly, `Ω̇ = 0`, and [`RigidBody::step`] writes `Ω = Ω_cmd` into
//! the state at the start of the step (so within a zero-order-hold period the state's `Ω` is
//! the held command, set at the hold instant, never integrated).
//!
//! Aerodynamics (body frame, both zero unless configured): with the air-relative body velocity
//! `v_b = Rᵀ (v − v_wind)`, frame drag `F = −|v_b| C v_b` (`C = diag(c_x, c_y, c_z)`, N/(m/s)²)
//! at the centre of mass, and at each hub linear rotor drag `F_i = −Ω_i K (v_b + ω_B × r_i)`
//! (`K = diag(k_d, k_d, k_z)`, N/(rad/s · m/s)) with moment `r_i × F_i`.
//!
//! The quaternion is used as stored in `q̇` (the equation is linear in `q`) and normalized
//! for `R`; [`RigidBody::step`] renormalizes it after every step.
//!
//! The derivative and the step are written once, over lanes, in [`RigidBodyL`]
//! (`super::rigid_body_lanes`); the scalar body's are that code at lane type `f64`
//! ([`RigidBody::lanes`]).

use super::PlantError;
use super::rigid_body_lanes::{RigidBodyL, state_of};
use super::rotors::Allocator;
use super::vehicle::Vehicle;
use crate::math::Libm;
use crate::model::{SINGULAR_COS_THETA, State, Trig, euler_rate_matrix};
use nalgebra::{Matrix3, Quaternion, SVector, Unit, UnitQuaternion, Vector3};
use std::f64::consts::PI;

/// The 17-entry plant state `[p, v, q (w, x, y, z), ω_B, Ω]` (module docs).
pub type PlantState = SVector<f64, 17>;

/// Index of `p_x` (positions are entries 0..3).
pub const POSITION: usize = 0;
/// Index of `v_x` (world velocities are entries 3..6).
pub const VELOCITY: usize = 3;
/// Index of the quaternion's scalar part `q_w` (entries 6..10 are `w, x, y, z`).
pub const QUATERNION: usize = 6;
/// Index of `ω_x` (body rates are entries 10..13).
pub const OMEGA: usize = 10;
/// Index of `Ω_1` (rotor speeds are entries 13..17).
pub const ROTOR_SPEEDS: usize = 13;

/// Names of the 17 entries, in order (for logs).
pub const PLANT_STATE_NAMES: [&str; 17] = [
    "px", "py", "pz", "vx", "vy", "vz", "qw", "qx", "qy", "qz", "wx", "wy", "wz", "rotor1",
    "rotor2", "rotor3", "rotor4",
];

/// The world position `p` (m).
pub fn position(x: &PlantState) -> Vector3<f64> {
    Vector3::new(x[0], x[1], x[2])
}

/// The world velocity `v` (m/s).
pub fn velocity(x: &PlantState) -> Vector3<f64> {
    Vector3::new(x[3], x[4], x[5])
}

/// The attitude `q` (body → world), normalized.
pub fn quaternion(x: &PlantState) -> UnitQuaternion<f64> {
    Unit::new_normalize(Quaternion::new(x[6], x[7], x[8], x[9]))
}

/// The body rates `ω_B` (rad/s).
pub fn omega_body(x: &PlantState) -> Vector3<f64> {
    Vector3::new(x[10], x[11], x[12])
}

/// The rotor speeds `Ω` (rad/s).
pub fn rotor_speeds(x: &PlantState) -> [f64; 4] {
    [x[13], x[14], x[15], x[16]]
}

fn wrap_pi(a: f64) -> f64 {
    // atan2 returns [−π, π]; the half-open range (−π, π] maps −π to π.
    if a <= -PI { a + 2.0 * PI } else { a }
}

/// The controller's 12-entry Euler state `[x, y, z, ψ, θ, φ, ẋ, ẏ, ż, ψ̇, θ̇, φ̇]` of a plant
/// state (`docs/model.md` §1, §8.1).
///
/// With `R = R(q) = Rz(ψ) Ry(θ) Rx(φ)`: `θ = asin(−R₃₁) ∈ [−π/2, π/2]`,
/// `ψ = atan2(R₂₁, R₁₁)`, `φ = atan2(R₃₂, R₃₃)`, both in `(−π, π]`. At exact gimbal lock
/// (`R₁₁ = R₂₁ = 0`) only `ψ ∓ φ` is defined: `φ = 0`, `ψ = atan2(−R₁₂, R₂₂)`.
/// Euler rates `η̇ = W(η)⁻¹ ω_B`:
///
/// ```text
/// ψ̇ = (sφ ω_y + cφ ω_z)/cθ,   θ̇ = cφ ω_y − sφ ω_z,   φ̇ = ω_x + sθ ψ̇
/// ```
///
/// For `cos θ < 1e-9` the division uses `1e-9` (the rates are then finite but meaningless;
/// the simulator's singularity guard stops such a run first).
pub fn to_euler_state(x: &PlantState) -> State {
    let r = quaternion(x).to_rotation_matrix().into_inner();
    let s = (-r[(2, 0)]).clamp(-1.0, 1.0);
    let theta = s.libm_asin();
    let (psi, phi) = if r[(0, 0)] == 0.0 && r[(1, 0)] == 0.0 {
        (wrap_pi((-r[(0, 1)]).libm_atan2(r[(1, 1)])), 0.0)
    } else {
        (
            wrap_pi(r[(1, 0)].libm_atan2(r[(0, 0)])),
            wrap_pi(r[(2, 1)].libm_atan2(r[(2, 2)])),
        )
    };
    let (sth, cth) = theta.libm_sin_cos();
    let (sph, cph) = phi.libm_sin_cos();
    let w = omega_body(x);
    let psid = (sph * w[1] + cph * w[2]) / cth.max(SINGULAR_COS_THETA);
    let thetad = cph * w[1] - sph * w[2];
    let phid = w[0] + sth * psid;
    State::from_column_slice(&[
        x[0], x[1], x[2], psi, theta, phi, x[3], x[4], x[5], psid, thetad, phid,
    ])
}

/// The plant state of a 12-entry Euler state and rotor speeds `Ω` (rad/s): `q` represents
/// `Rz(ψ) Ry(θ) Rx(φ)`, `ω_B = W(η) η̇` (`docs/model.md` §2.1). The inverse of
/// [`to_euler_state`] for `θ ∈ (−π/2, π/2)`, `ψ, φ ∈ (−π, π]`.
pub fn from_euler_state(s: &State, rotor_speeds: &[f64; 4]) -> PlantState {
    let q = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), s[3])
        * UnitQuaternion::from_axis_angle(&Vector3::y_axis(), s[4])
        * UnitQuaternion::from_axis_angle(&Vector3::x_axis(), s[5]);
    let w = euler_rate_matrix(&Trig::new(s[3], s[4], s[5])) * Vector3::new(s[9], s[10], s[11]);
    let mut x = state_of(
        &Vector3::new(s[0], s[1], s[2]),
        &Vector3::new(s[6], s[7], s[8]),
        q.quaternion(),
        &w,
    );
    x.fixed_rows_mut::<4>(ROTOR_SPEEDS)
        .copy_from_slice(rotor_speeds);
    x
}

/// The rigid-body plant of one vehicle: its validated parameters, its allocator and its hover
/// rotor speeds. Immutable; states are passed in.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RigidBody {
    vehicle: Vehicle,
    allocator: Allocator,
    inertia: Matrix3<f64>,
    inertia_inv: Matrix3<f64>,
    hover: [f64; 4],
    has_drag: bool,
}

impl RigidBody {
    /// The plant of `vehicle`. Fails on an out-of-range parameter ([`PlantError::Invalid`]), a
    /// singular allocation matrix, or a vehicle whose weight `m g` is not strictly inside the
    /// zero-torque collective range ([`PlantError::CannotHover`]; for symmetric layouts
    /// `Σ k_T Ω_min² < m g < Σ k_T Ω_max²`).
    pub fn new(vehicle: Vehicle) -> Result<RigidBody, PlantError> {
        vehicle.validate()?;
        let allocator = Allocator::new(&vehicle.rotors)?;
        let weight = vehicle.weight();
        let (lo, hi) = allocator.collective_range();
        if !(lo < weight && weight < hi) {
            return Err(PlantError::CannotHover {
                weight,
                min_thrust: lo,
                max_thrust: hi,
            });
        }
        let k = vehicle.rotors.k_thrust;
        let t_hover = allocator.inverse().column(0) * weight;
        let hover = std::array::from_fn(|i| (t_hover[i] / k).sqrt());
        let inertia = Matrix3::from_diagonal(&vehicle.inertia);
        let inertia_inv = Matrix3::from_diagonal(&vehicle.inertia.map(|v| 1.0 / v));
        let has_drag =
            vehicle.drag.frame != Vector3::zeros() || vehicle.drag.rotor != Vector3::zeros();
        Ok(RigidBody {
            vehicle,
            allocator,
            inertia,
            inertia_inv,
            hover,
            has_drag,
        })
    }

    /// The vehicle's parameters.
    pub fn vehicle(&self) -> &Vehicle {
        &self.vehicle
    }

    /// `I = diag(Ixx, Iyy, Izz)` and its inverse (for the lanes, [`super::RigidBodyL`]).
    pub(super) fn inertia_matrices(&self) -> (&Matrix3<f64>, &Matrix3<f64>) {
        (&self.inertia, &self.inertia_inv)
    }

    /// Whether some frame or rotor drag coefficient is non-zero (the drag terms are skipped
    /// otherwise).
    pub(super) fn has_drag(&self) -> bool {
        self.has_drag
    }

    /// The vehicle's allocator.
    pub fn allocator(&self) -> &Allocator {
        &self.allocator
    }

    /// Rotor speeds that hover with zero torque (rad/s): `Ω_h,i = √(T_h,i / k_T)` with
    /// `T_h = A⁻¹ [m g, 0, 0, 0]` (for symmetric layouts `√(m g / (4 k_T))` each).
    pub fn hover_rotor_speeds(&self) -> [f64; 4] {
        self.hover
    }

    /// A plant state at rest at the 12-entry Euler state `s`, with the rotors at hover speed.
    pub fn state_at(&self, s: &State) -> PlantState {
        from_euler_state(s, &self.hover)
    }

    /// The rotor speeds the forces use: the command (clamped) for an ideal motor (`τ_m = 0`),
    /// else the state's (rad/s).
    pub fn acting_speeds(&self, x: &PlantState, cmd: &[f64; 4]) -> [f64; 4] {
        if self.vehicle.rotors.motor_time_constant > 0.0 {
            rotor_speeds(x)
        } else {
            self.clamp_command(cmd)
        }
    }

    /// `Ω_cmd` clamped to `[Ω_min, Ω_max]` (rad/s).
    pub fn clamp_command(&self, cmd: &[f64; 4]) -> [f64; 4] {
        let r = &self.vehicle.rotors;
        cmd.map(|w| w.clamp(r.rotor_speed_min, r.rotor_speed_max))
    }

    /// This body as the generic [`RigidBodyL`] at lane type `f64`: the one implementation of
    /// its derivative and step, which the scalar methods below call.
    #[inline]
    pub fn lanes(&self) -> RigidBodyL<f64> {
        RigidBodyL::of(self)
    }

    /// The state derivative `ẋ = f(t, x, Ω_cmd, v_wind)` (module docs), with the rotor speed
    /// commands `Ω_cmd` (rad/s) held and the air velocity `v_wind` (m/s, world) at this stage.
    /// `t` is unused (the dynamics are time-invariant) and kept for integrators.
    pub fn derivative(
        &self,
        t: f64,
        x: &PlantState,
        rotor_speed_cmd: &[f64; 4],
        wind: &Vector3<f64>,
    ) -> PlantState {
        self.derivative_with_force(t, x, rotor_speed_cmd, wind, &Vector3::zeros())
    }

    /// [`RigidBody::derivative`] with an extra external force `f_ext` (N, world frame) at the
    /// centre of mass (for example a world-frame aerodynamic model):
    /// [`RigidBodyL::derivative_with_force`].
    pub fn derivative_with_force(
        &self,
        _t: f64,
        x: &PlantState,
        rotor_speed_cmd: &[f64; 4],
        wind: &Vector3<f64>,
        f_ext: &Vector3<f64>,
    ) -> PlantState {
        self.lanes()
            .derivative_with_force(x, rotor_speed_cmd, wind, f_ext)
    }

    /// One step with the air at each stage given by `air(t, x) = (v_wind, f_ext)` (m/s and N,
    /// world frame), `docs/model.md` §8.4: [`RigidBody::hold`]; a classical RK4 step of
    /// `p, v, q, ω_B` (the stage rule of the simulator's `rk4_step`) whose stages at
    /// `t + dt/2` and `t + dt` see the rotor speeds of the lag's closed form
    /// ([`super::motor_step_response`]) and whose first stage sees the values that make RK4's
    /// quadrature of the rotor terms exact over the step; then `Ω(t + dt)` in closed form and
    /// the quaternion renormalized ([`RigidBodyL::step_in`]).
    pub fn step_in(
        &self,
        t: f64,
        x: &PlantState,
        rotor_speed_cmd: &[f64; 4],
        dt: f64,
        mut air: impl FnMut(f64, &PlantState) -> (Vector3<f64>, Vector3<f64>),
    ) -> PlantState {
        let times = crate::lanes::rk4_times(t, dt);
        self.lanes()
            .step_in(t, x, rotor_speed_cmd, dt, |i, y| air(times[i], y))
    }

    /// The derivative of `p, v, q, ω_B` when the body wrench `[u, τ_x, τ_y, τ_z]` acts on the
    /// body as it is (`[plant] actuation = "wrench"`: no rotors, so no rotor drag, and `u` may
    /// be negative), with frame drag, the air velocity `wind` and the world force `f_ext`; the
    /// rotor entries are zero ([`RigidBodyL::wrench_derivative`]).
    pub fn wrench_derivative(
        &self,
        x: &PlantState,
        wrench: &super::Wrench,
        wind: &Vector3<f64>,
        f_ext: &Vector3<f64>,
    ) -> PlantState {
        self.lanes().wrench_derivative(x, wrench, wind, f_ext)
    }

    /// One RK4 step of `dt` with the body wrench `wrench` held and acting as it is
    /// ([`RigidBody::wrench_derivative`]; the air at each stage from `air(t, x)`, as in
    /// [`RigidBody::step_in`]); the rotor speeds are left as they are and the quaternion is
    /// renormalized ([`RigidBodyL::step_wrench`]).
    pub fn step_wrench(
        &self,
        t: f64,
        x: &PlantState,
        wrench: &super::Wrench,
        dt: f64,
        mut air: impl FnMut(f64, &PlantState) -> (Vector3<f64>, Vector3<f64>),
    ) -> PlantState {
        let times = crate::lanes::rk4_times(t, dt);
        self.lanes()
            .step_wrench(t, x, wrench, dt, |i, y| air(times[i], y))
    }

    /// Sets the state's rotor speeds to the (clamped) command when the motor is ideal
    /// (`τ_m = 0`); leaves the state unchanged otherwise. Call at the hold instant.
    pub fn hold(&self, x: &mut PlantState, rotor_speed_cmd: &[f64; 4]) {
        self.lanes().hold(x, rotor_speed_cmd);
    }

    /// One step of length `dt` with the wind evaluated at each stage time and no external
    /// force: [`RigidBody::step_in`] (rotor speeds exact, the rest by RK4, the quaternion
    /// renormalized).
    pub fn step(
        &self,
        t: f64,
        x: &PlantState,
        rotor_speed_cmd: &[f64; 4],
        mut wind: impl FnMut(f64) -> Vector3<f64>,
        dt: f64,
    ) -> PlantState {
        self.step_in(t, x, rotor_speed_cmd, dt, |s, _| {
            (wind(s), Vector3::zeros())
        })
    }

    /// Total mechanical energy `½ m |v|² + ½ ω_Bᵀ I ω_B + m g z` (J).
    pub fn energy(&self, x: &PlantState) -> f64 {
        self.lanes().energy(x)
    }
}

/// Normalizes the quaternion entries of `x` in place (`q ← q/|q|`); leaves a zero or
/// non-finite quaternion unchanged.
pub fn normalize_quaternion(x: &mut PlantState) {
    super::rigid_body_lanes::normalize_quaternion_lanes(x);
}
