//! The rigid-body plant's step in SIMD lanes (`docs/model.md` §8.1): [`RigidBodyL`] holds the
//! parameters of up to `T::LANES` bodies, one per lane, and steps a lane state
//! [`PlantStateL<T>`] (the layout of [`PlantState`]) with the computation of
//! [`RigidBody::step_in`] and [`RigidBody::step_wrench`], written once over [`Lanes`]: the
//! scalar body is this kernel at `T = f64` ([`RigidBody::lanes`]), and at
//! [`crate::lanes::Lane4`] each lane's numbers are those of its body flown alone (the same IEEE
//! operations in the same order, no fused multiply-adds, no per-lane library calls inside the
//! step).
//!
//! What branches in the scalar code on a body's parameters (ideal motors or a motor lag, drag
//! or none, frame drag or none) is one choice for a whole batch: [`RigidBodyKey`] says which,
//! and [`RigidBodyL::pack`] refuses bodies whose keys differ ([`MixedBodies`]).
//!
//! The motor lag's factors `e^{−dt/(2τ_m)}`, `e^{−dt/τ_m}` and the means of the first RK4
//! stage's rotor terms (`lag_first_stage`, which makes RK4's quadrature of them exact) depend
//! on the step only; they are computed per lane with the `libm` calls of
//! [`super::motor_step_response`], once per step length ([`RigidBodyL::with_step`] caches
//! them; a step of another length computes them).

use super::rigid_body::{PlantState, RigidBody, to_euler_state};
use crate::lanes::{Lanes, finite, pack};
use crate::math::Libm;
use nalgebra::{Matrix3, Quaternion, SVector, SimdBool, Unit, Vector3, Vector4};

/// A plant state in lanes: entry `i` of lane `l` is entry `i` of lane `l`'s [`PlantState`].
pub type PlantStateL<T> = SVector<T, 17>;

/// What bodies flown together in lanes must share: the branches of the scalar step.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RigidBodyKey {
    /// Motor time constant `τ_m > 0` (else ideal motors, `τ_m = 0`).
    pub lagged: bool,
    /// Some frame or rotor drag coefficient is non-zero.
    pub drag: bool,
    /// Some frame drag coefficient is non-zero (the `actuation = "wrench"` step's branch).
    pub frame_drag: bool,
}

/// Why bodies cannot be packed into one [`RigidBodyL`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum MixedBodies {
    /// No body was given.
    #[error("no rigid body to pack into lanes")]
    Empty,
    /// More bodies than lanes.
    #[error("{bodies} rigid bodies do not fit in {lanes} lanes")]
    TooMany {
        /// Bodies given.
        bodies: usize,
        /// Lanes of the lane type.
        lanes: usize,
    },
    /// Some bodies have ideal motors and others a motor lag.
    #[error(
        "the rigid bodies of a batch differ in their motors: some have motor_time_constant > 0, others 0 (ideal motors)"
    )]
    Motors,
    /// Some bodies have drag and others none.
    #[error(
        "the rigid bodies of a batch differ in drag: some have non-zero drag_coefficients or rotor_drag, others none"
    )]
    Drag,
    /// Some bodies have frame drag and others none.
    #[error(
        "the rigid bodies of a batch differ in frame drag: some have non-zero drag_coefficients, others none"
    )]
    FrameDrag,
}

impl RigidBodyKey {
    /// The key of `body`.
    pub fn of(body: &RigidBody) -> RigidBodyKey {
        let v = body.vehicle();
        RigidBodyKey {
            lagged: v.rotors.motor_time_constant > 0.0,
            drag: body.has_drag(),
            frame_drag: v.drag.frame != Vector3::zeros(),
        }
    }

    /// `Ok` when a body of key `other` may share lanes with one of `self`, else what differs.
    pub fn compatible(&self, other: &RigidBodyKey) -> Result<(), MixedBodies> {
        if self.lagged != other.lagged {
            return Err(MixedBodies::Motors);
        }
        if self.drag != other.drag {
            return Err(MixedBodies::Drag);
        }
        if self.frame_drag != other.frame_drag {
            return Err(MixedBodies::FrameDrag);
        }
        Ok(())
    }
}

/// The rotor terms one RK4 stage sees, per lane: speeds `Ω_i` (for the rotor drag, linear in
/// `Ω`) and squared speeds `Ω_i²` (for thrusts and drag torques).
#[derive(Debug, Clone, Copy)]
struct StageL<T> {
    speeds: [T; 4],
    squares: [T; 4],
}

impl<T: Lanes> StageL<T> {
    #[inline(always)]
    fn at(speeds: [T; 4]) -> StageL<T> {
        StageL {
            speeds,
            squares: speeds.map(|w| w * w),
        }
    }
}

/// The motor lag's factors for one step length `dt`, per lane: `e^{−(dt/2)/τ_m}`,
/// `e^{−dt/τ_m}` and the means `m₁`, `m₂` of [`lag_first_stage`].
#[derive(Debug, Clone, Copy)]
struct LagL<T> {
    dt: f64,
    e_half: T,
    e_full: T,
    m1: T,
    m2: T,
}

/// The rigid-body plants of up to `T::LANES` vehicles, one per lane ([`RigidBodyL::pack`]).
/// Immutable; states are passed in.
#[derive(Debug, Clone, Copy)]
pub struct RigidBodyL<T> {
    key: RigidBodyKey,
    mass: T,
    g: T,
    inertia: Matrix3<T>,
    inertia_inv: Matrix3<T>,
    positions: [Vector3<T>; 4],
    directions: [T; 4],
    k_thrust: T,
    k_torque: T,
    tau: T,
    omega_min: T,
    omega_max: T,
    frame: Vector3<T>,
    rotor: Vector3<T>,
    lag: Option<LagL<T>>,
}

impl<T: Lanes> RigidBodyL<T> {
    /// The bodies `bodies` in lanes `0..bodies.len()`; the lanes past the end repeat the last
    /// body. Fails when there are none, more than `T::LANES`, or their [`RigidBodyKey`]s differ.
    pub fn pack(bodies: &[&RigidBody]) -> Result<RigidBodyL<T>, MixedBodies> {
        let Some(first) = bodies.first() else {
            return Err(MixedBodies::Empty);
        };
        if bodies.len() > T::LANES {
            return Err(MixedBodies::TooMany {
                bodies: bodies.len(),
                lanes: T::LANES,
            });
        }
        let key = RigidBodyKey::of(first);
        for b in &bodies[1..] {
            key.compatible(&RigidBodyKey::of(b))?;
        }
        Ok(Self::build(key, bodies))
    }

    /// `body` in every lane (at `T = f64`: the scalar body, [`RigidBody::lanes`]).
    #[inline]
    pub fn of(body: &RigidBody) -> RigidBodyL<T> {
        Self::build(RigidBodyKey::of(body), &[body])
    }

    /// The lanes of `bodies` (at least one, of key `key`), lanes past the end the last.
    #[inline]
    fn build(key: RigidBodyKey, bodies: &[&RigidBody]) -> RigidBodyL<T> {
        let at = |l: usize| bodies[l.min(bodies.len() - 1)];
        let p = |f: &dyn Fn(&RigidBody) -> f64| pack::<T>(|l| f(at(l)));
        let mat = |f: &dyn Fn(&RigidBody) -> Matrix3<f64>| {
            Matrix3::from_fn(|i, j| pack::<T>(|l| f(at(l))[(i, j)]))
        };
        let vec3 = |f: &dyn Fn(&RigidBody) -> Vector3<f64>| {
            Vector3::from_fn(|i, _| pack::<T>(|l| f(at(l))[i]))
        };
        RigidBodyL {
            key,
            mass: p(&|b| b.vehicle().mass),
            g: p(&|b| b.vehicle().g),
            inertia: mat(&|b| *b.inertia_matrices().0),
            inertia_inv: mat(&|b| *b.inertia_matrices().1),
            positions: std::array::from_fn(|r| vec3(&|b| b.vehicle().rotors.positions[r])),
            directions: std::array::from_fn(|r| p(&|b| b.vehicle().rotors.directions[r])),
            k_thrust: p(&|b| b.vehicle().rotors.k_thrust),
            k_torque: p(&|b| b.vehicle().rotors.k_torque),
            tau: p(&|b| b.vehicle().rotors.motor_time_constant),
            omega_min: p(&|b| b.vehicle().rotors.rotor_speed_min),
            omega_max: p(&|b| b.vehicle().rotors.rotor_speed_max),
            frame: vec3(&|b| b.vehicle().drag.frame),
            rotor: vec3(&|b| b.vehicle().drag.rotor),
            lag: None,
        }
    }

    /// These bodies with the motor lag's factors for steps of `dt` computed once (a step of
    /// `dt` then makes no `libm` call; the numbers are the same either way).
    pub fn with_step(mut self, dt: f64) -> RigidBodyL<T> {
        self.lag = self.key.lagged.then(|| self.lag_factors(dt));
        self
    }

    /// The batch's key.
    pub fn key(&self) -> RigidBodyKey {
        self.key
    }

    /// The lag's factors for `dt`, lane by lane with the scalar body's `libm` calls
    /// ([`super::motor_step_response`], [`lag_first_stage`]).
    fn lag_factors(&self, dt: f64) -> LagL<T> {
        let tau = |l: usize| self.tau.extract(l);
        let r = |l: usize| dt / tau(l);
        LagL {
            dt,
            e_half: pack(|l| (-(0.5 * dt) / tau(l)).libm_exp()),
            e_full: pack(|l| (-dt / tau(l)).libm_exp()),
            m1: pack(|l| -(-r(l)).libm_exp_m1() / r(l)),
            m2: pack(|l| -(-2.0 * r(l)).libm_exp_m1() / (2.0 * r(l))),
        }
    }

    /// `Ω_cmd` clamped to `[Ω_min, Ω_max]` (as `f64::clamp`: a NaN command stays NaN).
    #[inline(always)]
    fn clamp_command(&self, cmd: &[T; 4]) -> [T; 4] {
        let (lo, hi) = (self.omega_min, self.omega_max);
        cmd.map(|w| {
            let w = lo.select(w.simd_lt(lo), w);
            hi.select(w.simd_gt(hi), w)
        })
    }

    /// The body wrench `[Σ T_i, τ_x, τ_y, τ_z]` of squared rotor speeds
    /// ([`super::Rotors::wrench_of_squares`]).
    #[inline(always)]
    fn wrench_of_squares(&self, omega_sq: &[T; 4]) -> Vector4<T> {
        let z = T::zero();
        let mut f = z;
        let mut tau = Vector3::new(z, z, z);
        for ((&w2, r), &dir) in omega_sq.iter().zip(&self.positions).zip(&self.directions) {
            let thrust = self.k_thrust * w2;
            f += thrust;
            tau += r.cross(&Vector3::new(z, z, thrust));
            tau[2] += dir * self.k_torque * w2;
        }
        Vector4::new(f, tau[0], tau[1], tau[2])
    }

    /// The state derivative `ẋ = f(x, Ω_cmd, v_wind, f_ext)` per lane (`docs/model.md` §8.1,
    /// [`RigidBody::derivative_with_force`]): the rotor terms of the command (clamped) for ideal
    /// motors, else of the state's speeds, and with a motor lag `Ω̇ = (Ω_cmd − Ω)/τ_m`.
    #[inline(always)]
    pub fn derivative_with_force(
        &self,
        x: &PlantStateL<T>,
        rotor_speed_cmd: &[T; 4],
        wind: &Vector3<T>,
        f_ext: &Vector3<T>,
    ) -> PlantStateL<T> {
        let cmd = self.clamp_command(rotor_speed_cmd);
        let speeds = if self.key.lagged {
            std::array::from_fn(|i| x[13 + i])
        } else {
            cmd
        };
        let mut dx = self.body_derivative(x, &StageL::at(speeds), wind, f_ext);
        if self.key.lagged {
            for i in 0..4 {
                dx[13 + i] = (cmd[i] - x[13 + i]) / self.tau;
            }
        }
        dx
    }

    /// The derivative of `p, v, q, ω_B` with the rotor terms of `stage` (thrusts and drag
    /// torques from its squared speeds, rotor drag from its speeds), whatever the state's `Ω`;
    /// the rotor entries are zero.
    #[inline(always)]
    fn body_derivative(
        &self,
        x: &PlantStateL<T>,
        stage: &StageL<T>,
        wind: &Vector3<T>,
        f_ext: &Vector3<T>,
    ) -> PlantStateL<T> {
        let (q_raw, r, w) = attitude(x);
        let wrench = self.wrench_of_squares(&stage.squares);
        let z = T::zero();
        let mut force_b = Vector3::new(z, z, wrench[0]);
        let mut torque_b = Vector3::new(wrench[1], wrench[2], wrench[3]);
        if self.key.drag {
            let (v_b, drag) = self.frame_drag(x, &r, wind);
            force_b -= drag;
            for (ri, wi) in self.positions.iter().zip(stage.speeds) {
                let v_local = v_b + w.cross(ri);
                let f_i = -v_local.component_mul(&self.rotor) * wi;
                force_b += f_i;
                torque_b += ri.cross(&f_i);
            }
        }
        self.rigid_derivative(x, &q_raw, &r, &w, &force_b, &torque_b, f_ext)
    }

    /// The air-relative body velocity `v_b = Rᵀ (v − v_wind)` and the frame drag
    /// `|v_b| C v_b` it meets (to subtract from the body force).
    #[inline(always)]
    fn frame_drag(
        &self,
        x: &PlantStateL<T>,
        r: &Matrix3<T>,
        wind: &Vector3<T>,
    ) -> (Vector3<T>, Vector3<T>) {
        let v_b = r.transpose() * (Vector3::new(x[3], x[4], x[5]) - wind);
        let drag = v_b.component_mul(&self.frame) * v_b.norm();
        (v_b, drag)
    }

    /// The derivative of `p, v, q, ω_B` under the body force `force_b` and torque `torque_b`
    /// (body frame), the world force `f_ext`, gravity and the gyroscopic term; the rotor
    /// entries are zero. `q_raw` is the stored quaternion, `r` its normalized rotation.
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    fn rigid_derivative(
        &self,
        x: &PlantStateL<T>,
        q_raw: &Quaternion<T>,
        r: &Matrix3<T>,
        w: &Vector3<T>,
        force_b: &Vector3<T>,
        torque_b: &Vector3<T>,
        f_ext: &Vector3<T>,
    ) -> PlantStateL<T> {
        let z = T::zero();
        let acc = (r * force_b + f_ext) / self.mass - Vector3::new(z, z, self.g);
        let wdot = self.inertia_inv * (torque_b - w.cross(&(self.inertia * w)));
        let qdot = half_rate(q_raw, w);
        state_of(&Vector3::new(x[3], x[4], x[5]), &acc, &qdot, &wdot)
    }

    /// Sets the rotor speeds to the clamped command for ideal motors; leaves the state
    /// unchanged with a motor lag ([`RigidBody::hold`]).
    #[inline(always)]
    pub fn hold(&self, x: &mut PlantStateL<T>, rotor_speed_cmd: &[T; 4]) {
        if self.key.lagged {
            return;
        }
        let cmd = self.clamp_command(rotor_speed_cmd);
        for i in 0..4 {
            x[13 + i] = cmd[i];
        }
    }

    /// One step of `dt` from `x` with the rotor speed commands held, the air at each RK4 stage
    /// `i` (0 to 3, at the times [`crate::lanes::rk4_times`]`(t, dt)`) given by
    /// `air(i, y) = (v_wind, f_ext)` in lanes (m/s and N, world frame): lane by lane
    /// [`RigidBody::step_in`] (the hold, RK4 with the lag's closed form at `dt/2` and `dt` and
    /// the first stage of `lag_first_stage`, `Ω(t + dt)` in closed form, the quaternion
    /// renormalized). `t` is the step's start time; the dynamics do not depend on it (the
    /// caller's `air` does, through the stage index).
    #[inline(always)]
    pub fn step_in(
        &self,
        _t: f64,
        x: &PlantStateL<T>,
        rotor_speed_cmd: &[T; 4],
        dt: f64,
        mut air: impl FnMut(usize, &PlantStateL<T>) -> (Vector3<T>, Vector3<T>),
    ) -> PlantStateL<T> {
        let mut x0 = *x;
        self.hold(&mut x0, rotor_speed_cmd);
        let cmd = self.clamp_command(rotor_speed_cmd);
        let (first, mid, end) = if self.key.lagged {
            let lag = match self.lag {
                Some(l) if l.dt.to_bits() == dt.to_bits() => l,
                _ => self.lag_factors(dt),
            };
            let omega0: [T; 4] = std::array::from_fn(|i| x0[13 + i]);
            let lagged = |e: T| std::array::from_fn(|i| cmd[i] + (omega0[i] - cmd[i]) * e);
            let mid = StageL::at(lagged(lag.e_half));
            let end = StageL::at(lagged(lag.e_full));
            let first = lag_first_stage(&omega0, &cmd, lag.m1, lag.m2, &mid, &end);
            (first, mid, end)
        } else {
            let end = StageL::at(cmd);
            (end, end, end)
        };
        let stage = [first, mid, mid, end];
        let mut next = crate::lanes::rk4(
            &x0,
            dt,
            #[inline(always)]
            |i, y| {
                let (wind, f_ext) = air(i, y);
                self.body_derivative(y, &stage[i], &wind, &f_ext)
            },
        );
        for i in 0..4 {
            next[13 + i] = end.speeds[i];
        }
        normalize_quaternion_lanes(&mut next);
        next
    }

    /// The derivative of `p, v, q, ω_B` per lane when the body wrench `[u, τ_x, τ_y, τ_z]` acts
    /// on the body as it is (`[plant] actuation = "wrench"`: no rotors, so no rotor drag, and
    /// `u` may be negative), with frame drag, the air velocity `wind` and the world force
    /// `f_ext`; the rotor entries are zero ([`RigidBody::wrench_derivative`]).
    #[inline(always)]
    pub fn wrench_derivative(
        &self,
        x: &PlantStateL<T>,
        wrench: &Vector4<T>,
        wind: &Vector3<T>,
        f_ext: &Vector3<T>,
    ) -> PlantStateL<T> {
        let (q_raw, r, w) = attitude(x);
        let z = T::zero();
        let mut force_b = Vector3::new(z, z, wrench[0]);
        let torque_b = Vector3::new(wrench[1], wrench[2], wrench[3]);
        if self.key.frame_drag {
            force_b -= self.frame_drag(x, &r, wind).1;
        }
        self.rigid_derivative(x, &q_raw, &r, &w, &force_b, &torque_b, f_ext)
    }

    /// One RK4 step of `dt` with the body wrench held (`actuation = "wrench"`), lane by lane
    /// [`RigidBody::step_wrench`]; `air` as in [`RigidBodyL::step_in`].
    #[inline(always)]
    pub fn step_wrench(
        &self,
        _t: f64,
        x: &PlantStateL<T>,
        wrench: &Vector4<T>,
        dt: f64,
        mut air: impl FnMut(usize, &PlantStateL<T>) -> (Vector3<T>, Vector3<T>),
    ) -> PlantStateL<T> {
        let mut next = crate::lanes::rk4(
            x,
            dt,
            #[inline(always)]
            |i, y| {
                let (wind, f_ext) = air(i, y);
                self.wrench_derivative(y, wrench, &wind, &f_ext)
            },
        );
        normalize_quaternion_lanes(&mut next);
        next
    }

    /// Total mechanical energy `½ m |v|² + ½ ω_Bᵀ I ω_B + m g z` (J) per lane
    /// ([`RigidBody::energy`]).
    #[inline(always)]
    pub fn energy(&self, x: &PlantStateL<T>) -> T {
        let v = Vector3::new(x[3], x[4], x[5]);
        let w = Vector3::new(x[10], x[11], x[12]);
        let h = T::splat(0.5);
        h * self.mass * v.norm_squared()
            + h * w.dot(&(self.inertia * w))
            + self.mass * self.g * x[2]
    }
}

/// The state `[p, v, q (w, x, y, z), ω_B, Ω]` with these `p`, `v`, `q`, `ω_B` and zero rotor
/// speeds (the layout of [`PlantState`], module docs of [`super::rigid_body`]).
#[inline(always)]
pub(super) fn state_of<T: Lanes>(
    p: &Vector3<T>,
    v: &Vector3<T>,
    q: &Quaternion<T>,
    w: &Vector3<T>,
) -> PlantStateL<T> {
    let mut x = PlantStateL::<T>::zeros();
    let entries = [
        p[0], p[1], p[2], v[0], v[1], v[2], q.w, q.i, q.j, q.k, w[0], w[1], w[2],
    ];
    for (i, e) in entries.into_iter().enumerate() {
        x[i] = e;
    }
    x
}

/// The stored quaternion of `x`, its rotation `R(q/|q|)` and the body rates `ω_B`.
#[inline(always)]
fn attitude<T: Lanes>(x: &PlantStateL<T>) -> (Quaternion<T>, Matrix3<T>, Vector3<T>) {
    let q_raw = Quaternion::new(x[6], x[7], x[8], x[9]);
    (
        q_raw,
        rotation_matrix(&q_raw),
        Vector3::new(x[10], x[11], x[12]),
    )
}

/// `R(q/|q|)`: nalgebra's `Unit::new_normalize(q).to_rotation_matrix()`, the same operations
/// in the same order, always inlined (nalgebra's is a call, compiled for the baseline
/// instruction set).
#[inline(always)]
fn rotation_matrix<T: Lanes>(q_raw: &Quaternion<T>) -> Matrix3<T> {
    let q = Unit::new_normalize(*q_raw);
    let (w, i, j, k) = (q.w, q.i, q.j, q.k);
    let two = T::splat(2.0);
    let (ww, ii, jj, kk) = (w * w, i * i, j * j, k * k);
    let ij = i * j * two;
    let wk = w * k * two;
    let wj = w * j * two;
    let ik = i * k * two;
    let jk = j * k * two;
    let wi = w * i * two;
    Matrix3::new(
        ww + ii - jj - kk,
        ij - wk,
        wj + ik,
        wk + ij,
        ww - ii + jj - kk,
        jk - wi,
        ik - wj,
        wi + jk,
        ww - ii - jj + kk,
    )
}

/// `½ q ⊗ (0, ω)`: nalgebra's `q * Quaternion::new(0, ω_x, ω_y, ω_z) * 0.5`, the same
/// operations (the products with the zero scalar part included) in the same order, always
/// inlined.
#[inline(always)]
fn half_rate<T: Lanes>(q: &Quaternion<T>, w: &Vector3<T>) -> Quaternion<T> {
    let (a, b, c, d) = (q.w, q.i, q.j, q.k);
    let (z, x, y, u) = (T::zero(), w[0], w[1], w[2]);
    let h = T::splat(0.5);
    Quaternion::new(
        (a * z - b * x - c * y - d * u) * h,
        (a * x + b * z + c * u - d * y) * h,
        (a * y - b * u + c * z + d * x) * h,
        (a * u + b * y - c * x + d * z) * h,
    )
}

/// The first RK4 stage's rotor terms per lane over a step of `h` from the speeds `omega0` with
/// the (clamped) command `cmd` held and lag `τ > 0`, given the other stages' `mid` (at `h/2`)
/// and `end` (at `h`): the values `g₁` with `(g₁ + 4 g_mid + g_end)/6 = (1/h) ∫₀ʰ g(Ω(s)) ds`
/// for `g = Ω` and `g = Ω²`, the exact means of `Ω(s) = c + Δ e^{−s/τ}` (`Δ = Ω₀ − c`):
///
/// ```text
/// mean Ω  = c + Δ m₁,               m₁ = (1 − e^{−h/τ}) τ/h
/// mean Ω² = c² + 2 c Δ m₁ + Δ² m₂,  m₂ = (1 − e^{−2h/τ}) τ/(2h)
/// ```
///
/// (`m₁`, `m₂` given.) RK4 weighs the rotor terms of a step by Simpson's rule; with these
/// first-stage values that rule integrates them exactly (for the state frozen over the step).
/// When `τ ≫ h` they differ from the speeds at the step's start by `O((h/τ)⁴)` (Simpson's
/// error), so the scheme keeps its fourth order; when `τ ≪ h` they tend to the command, so the
/// flight tends to the ideal motor's. (The first-stage `Ω²` may be negative, as a quadrature
/// weight can be.)
#[inline(always)]
fn lag_first_stage<T: Lanes>(
    omega0: &[T; 4],
    cmd: &[T; 4],
    m1: T,
    m2: T,
    mid: &StageL<T>,
    end: &StageL<T>,
) -> StageL<T> {
    let (two, four, six) = (T::splat(2.0), T::splat(4.0), T::splat(6.0));
    let mut first = StageL::at(*omega0);
    for i in 0..4 {
        let (c, d) = (cmd[i], omega0[i] - cmd[i]);
        let mean = c + d * m1;
        let mean_sq = c * c + two * c * d * m1 + d * d * m2;
        first.speeds[i] = six * mean - four * mid.speeds[i] - end.speeds[i];
        first.squares[i] = six * mean_sq - four * mid.squares[i] - end.squares[i];
    }
    first
}

/// Normalizes the quaternion entries in place, lane by lane; a lane whose quaternion is zero or
/// not finite is left unchanged ([`super::rigid_body::normalize_quaternion`]).
#[inline(always)]
pub fn normalize_quaternion_lanes<T: Lanes>(x: &mut PlantStateL<T>) {
    let n = (x[6] * x[6] + x[7] * x[7] + x[8] * x[8] + x[9] * x[9]).simd_sqrt();
    let ok = n.simd_gt(T::zero()) & finite(n);
    if ok.none() {
        return;
    }
    for i in 6..10 {
        x[i] = (x[i] / n).select(ok, x[i]);
    }
}

/// The controller's 12-entry Euler state of each lane ([`to_euler_state`]), lane by lane in
/// scalar code: the view needs `asin` and `atan2`, which have no lane version here.
pub fn to_euler_state_lanes<T: Lanes>(x: &PlantStateL<T>) -> SVector<T, 12> {
    let mut out = SVector::<T, 12>::zeros();
    for l in 0..T::LANES {
        let view = to_euler_state(&PlantState::from_fn(|i, _| x[i].extract(l)));
        for i in 0..12 {
            out[i].replace(l, view[i]);
        }
    }
    out
}
