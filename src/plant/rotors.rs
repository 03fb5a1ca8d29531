//! Rotors, control allocation, saturation and motor lag (`docs/model.md` §8.2–§8.4).
//!
//! Rotor `i` sits at `r_i` (m, body frame: x forward, y left, z up) and spins at `Ω_i ≥ 0`
//! (rad/s). It produces a thrust `T_i = k_T Ω_i²` along body `+z` and a reaction torque
//! `dir_i k_Q Ω_i²` about body `z` (`dir_i = ±1`; `+1` means the reaction torque on the body is
//! `+k_Q Ω_i²` about `+z`). The body wrench is linear in the thrusts:
//!
//! ```text
//! [u; τ_x; τ_y; τ_z] = A T,   A = [ 1        1        1        1       ]
//!                                 [ r_1,y    r_2,y    r_3,y    r_4,y   ]   ((r_i × e₃)·e_x)
//!                                 [ −r_1,x   −r_2,x   −r_3,x   −r_4,x  ]   ((r_i × e₃)·e_y)
//!                                 [ κ dir_1  κ dir_2  κ dir_3  κ dir_4 ]   (κ = k_Q / k_T)
//! ```
//!
//! The controller's generalized torques `τ_η = [τ_ψ, τ_θ, τ_φ]` are `Wᵀ τ_B`, so the body torque
//! is `τ_B = W(η)⁻ᵀ τ_η` ([`generalized_to_body`]); then `T = A⁻¹ [u; τ_B]`, limited by a
//! [`SaturationPolicy`] to the box `T_min ≤ T_i ≤ T_max` (`T_min = k_T Ω_min²`,
//! `T_max = k_T Ω_max²`), and `Ω_cmd,i = √(T_i / k_T)`.

use super::PlantError;
use crate::math::Libm;
use crate::model::{Input, ModelError, SINGULAR_COS_THETA};
use nalgebra::{Matrix4, Vector3, Vector4};
use serde::{Deserialize, Serialize};

/// A body wrench `[u, τ_x, τ_y, τ_z]`: collective thrust along body `+z` (N) and body torques
/// about body x, y, z (N m).
pub type Wrench = Vector4<f64>;

/// The four rotors of a vehicle: geometry, aerodynamic coefficients, motor lag and limits (as
/// recorded in `summary.json`: each position an array `[x, y, z]`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Rotors {
    /// Hub positions `r_i` relative to the centre of mass (m, body frame, x forward, y left,
    /// z up).
    #[serde(serialize_with = "positions_as_arrays")]
    pub positions: [Vector3<f64>; 4],
    /// Spin directions `dir_i = ±1`: the reaction torque of rotor `i` on the body is
    /// `dir_i k_torque Ω_i²` about body `+z`.
    pub directions: [f64; 4],
    /// Thrust coefficient `k_T` (N/(rad/s)²): `T_i = k_T Ω_i²`.
    pub k_thrust: f64,
    /// Drag-torque coefficient `k_Q` (N m/(rad/s)²).
    pub k_torque: f64,
    /// Motor time constant `τ_m` (s, ≥ 0): `Ω̇_i = (Ω_cmd,i − Ω_i)/τ_m`; `0` is an ideal motor.
    pub motor_time_constant: f64,
    /// Smallest rotor speed `Ω_min` (rad/s, ≥ 0).
    pub rotor_speed_min: f64,
    /// Largest rotor speed `Ω_max` (rad/s, > `Ω_min`).
    pub rotor_speed_max: f64,
}

/// The hub positions as four arrays `[x, y, z]`.
fn positions_as_arrays<S: serde::Serializer>(
    positions: &[Vector3<f64>; 4],
    s: S,
) -> Result<S::Ok, S::Error> {
    positions.map(<[f64; 3]>::from).serialize(s)
}

impl Rotors {
    /// Four rotors in X configuration at distance `arm` (m) from the centre, numbered as in
    /// RotorPy: 1 front-left `arm/√2 · (1, 1, 0)`, 2 front-right `(1, −1, 0)`, 3 rear-right
    /// `(−1, −1, 0)`, 4 rear-left `(−1, 1, 0)`, directions `[+1, −1, +1, −1]`.
    pub fn x_configuration(
        arm: f64,
        k_thrust: f64,
        k_torque: f64,
        motor_time_constant: f64,
        rotor_speed_min: f64,
        rotor_speed_max: f64,
    ) -> Rotors {
        let c = arm * std::f64::consts::FRAC_1_SQRT_2;
        Rotors {
            positions: [
                Vector3::new(c, c, 0.0),
                Vector3::new(c, -c, 0.0),
                Vector3::new(-c, -c, 0.0),
                Vector3::new(-c, c, 0.0),
            ],
            directions: [1.0, -1.0, 1.0, -1.0],
            k_thrust,
            k_torque,
            motor_time_constant,
            rotor_speed_min,
            rotor_speed_max,
        }
    }

    /// The allocation matrix `A` (module docs): `[u; τ_B] = A T`.
    pub fn allocation_matrix(&self) -> Matrix4<f64> {
        let kappa = self.k_torque / self.k_thrust;
        let mut a = Matrix4::zeros();
        for i in 0..4 {
            let r = self.positions[i];
            a[(0, i)] = 1.0;
            a[(1, i)] = r[1];
            a[(2, i)] = -r[0];
            a[(3, i)] = kappa * self.directions[i];
        }
        a
    }

    /// `T_min = k_T Ω_min²` (N).
    pub fn thrust_min(&self) -> f64 {
        self.k_thrust * self.rotor_speed_min * self.rotor_speed_min
    }

    /// `T_max = k_T Ω_max²` (N).
    pub fn thrust_max(&self) -> f64 {
        self.k_thrust * self.rotor_speed_max * self.rotor_speed_max
    }

    /// The body wrench `[Σ T_i; Σ r_i × T_i e₃ + Σ dir_i k_Q Ω_i² e₃]` of rotor speeds `Ω`
    /// (rad/s), computed rotor by rotor from the cross products (not through `A`).
    pub fn wrench_of_speeds(&self, omega: &[f64; 4]) -> Wrench {
        self.wrench_of_squares(&omega.map(|w| w * w))
    }

    /// [`Rotors::wrench_of_speeds`] of the squared speeds `Ω_i²` ((rad/s)²).
    pub fn wrench_of_squares(&self, omega_sq: &[f64; 4]) -> Wrench {
        let mut f = 0.0;
        let mut tau = Vector3::zeros();
        for ((w2, r), dir) in omega_sq.iter().zip(&self.positions).zip(&self.directions) {
            let thrust = self.k_thrust * w2;
            f += thrust;
            tau += r.cross(&Vector3::new(0.0, 0.0, thrust));
            tau[2] += dir * self.k_torque * w2;
        }
        Wrench::new(f, tau[0], tau[1], tau[2])
    }
}

/// What to do when the thrusts `A⁻¹ [u; τ_B]` leave the box `[T_min, T_max]⁴`
/// (`docs/model.md` §8.3). In scenario files: `"attitude-first"` (the default),
/// `"thrust-first"`, `"clip"`. The name `"prioritized"` of earlier versions is refused: it
/// meant what is now `thrust-first`, and it was the default, which `attitude-first` now is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum SaturationPolicy {
    /// Priorities, highest first: roll/pitch torque, collective thrust, yaw torque. With
    /// `a = A⁻¹ e₁`, `T_rp = A⁻¹ [0, τ_x, τ_y, 0]` and `T_yaw = A⁻¹ [0, 0, 0, τ_z]`, the
    /// delivered thrusts are `T = u_c a + s_rp T_rp + s_yaw T_yaw` with:
    ///
    /// 1. `s_rp` = the largest `s ∈ [0, 1]` for which some collective `u'` puts `u' a + s T_rp`
    ///    in the box (in closed form: each pair of a lower and an upper bound on `u'` gives one
    ///    linear bound on `s`);
    /// 2. `u_c` = the collective nearest to the request `u` among those that put
    ///    `u_c a + s_rp T_rp` in the box (an interval; a single point when `s_rp < 1`);
    /// 3. `s_yaw` = the largest `s' ∈ [0, 1]` that puts `T` in the box given `u_c` and `s_rp`.
    ///
    /// So a request inside the box is delivered exactly; otherwise the collective is shifted
    /// (up or down) to make room for roll and pitch, roll and pitch are scaled together (their
    /// direction kept) only if no collective makes them fit, and yaw is given up first. The
    /// delivered wrench is `[u_c, s_rp τ_x, s_rp τ_y, s_yaw τ_z]`. This is the order of PX4's
    /// multicopter mixer without "airmode". If the zero-torque range is empty (only for a
    /// vehicle that cannot hover) this falls back to [`SaturationPolicy::Clip`].
    #[default]
    AttitudeFirst,
    /// Priorities, highest first: collective thrust, roll/pitch torque, yaw torque
    /// (the policy named `prioritized` before). With `a`, `T_rp`, `T_yaw` as above,
    /// `T = u_c a + s_rp T_rp + s_yaw T_yaw` with:
    ///
    /// 1. `u_c = clamp(u, u_lo, u_hi)`, where `[u_lo, u_hi]` is the collective range with zero
    ///    torque (`{u : T_min ≤ u a_i ≤ T_max ∀i}`);
    /// 2. `s_rp` = the largest `s ∈ [0, 1]` for which some yaw fraction `s' ∈ [0, 1]` puts `T`
    ///    in the box (found exactly when it is 1, else by 64 bisection steps);
    /// 3. `s_yaw` = the largest `s' ∈ [0, 1]` that puts `T` in the box given `u_c` and `s_rp`.
    ///
    /// So a request inside the box is delivered exactly; otherwise yaw is given up first (down
    /// to zero if need be), then roll/pitch are scaled together (their direction kept), and the
    /// collective is changed only when it alone is out of range. The delivered wrench is
    /// `[u_c, s_rp τ_x, s_rp τ_y, s_yaw τ_z]`. At the collective limit this leaves no roll or
    /// pitch at all. If the zero-torque range is empty this falls back to
    /// [`SaturationPolicy::Clip`].
    ThrustFirst,
    /// Each rotor's thrust is clipped independently: `T_i ← clamp(T_i, T_min, T_max)`. The
    /// delivered wrench `A T` then generally differs from the request in every component.
    Clip,
}

impl SaturationPolicy {
    /// Every policy, the default first.
    pub const ALL: [SaturationPolicy; 3] = [
        SaturationPolicy::AttitudeFirst,
        SaturationPolicy::ThrustFirst,
        SaturationPolicy::Clip,
    ];

    /// The name in scenario files: `attitude-first`, `thrust-first`, `clip`.
    pub fn name(self) -> &'static str {
        match self {
            SaturationPolicy::AttitudeFirst => "attitude-first",
            SaturationPolicy::ThrustFirst => "thrust-first",
            SaturationPolicy::Clip => "clip",
        }
    }
}

/// The name of the former default policy, refused with a message that names its successor.
pub const RENAMED_POLICY: &str = "prioritized";

impl std::str::FromStr for SaturationPolicy {
    type Err = String;

    /// A policy by its name; `prioritized` (renamed, and no longer the default) and unknown
    /// names are refused with a message listing the names.
    fn from_str(s: &str) -> Result<SaturationPolicy, String> {
        if let Some(p) = SaturationPolicy::ALL.into_iter().find(|p| p.name() == s) {
            return Ok(p);
        }
        let names = SaturationPolicy::ALL
            .map(|p| format!("`{}`", p.name()))
            .join(", ");
        if s == RENAMED_POLICY {
            Err(format!(
                "saturation policy `prioritized` no longer exists and its meaning changed: the old \
                 collective-first policy is now `thrust-first`, and the default is now \
                 `attitude-first` (roll/pitch kept first, the collective shifted to make room); \
                 expected one of {names}"
            ))
        } else {
            Err(format!(
                "unknown saturation policy `{s}`, expected one of {names}"
            ))
        }
    }
}

impl<'de> Deserialize<'de> for SaturationPolicy {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<SaturationPolicy, D::Error> {
        let name = String::deserialize(d)?;
        name.parse().map_err(serde::de::Error::custom)
    }
}

/// The result of one allocation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Allocation {
    /// The requested body wrench `[u, τ_x, τ_y, τ_z]` (N, N m).
    pub requested: Wrench,
    /// The wrench the limited thrusts deliver, `A T` (N, N m).
    pub achieved: Wrench,
    /// Rotor thrusts `T_i` after limiting (N), within `[T_min, T_max]`.
    pub thrusts: Vector4<f64>,
    /// Rotor speed commands `Ω_cmd,i = √(T_i / k_T)` (rad/s), within `[Ω_min, Ω_max]`.
    pub rotor_speeds: [f64; 4],
    /// `true` when the request was not met: some unconstrained thrust left the box by more than
    /// [`ROUNDOFF`]` · T_max` (`Clip`), or a priority stage gave something up (the others).
    pub limited: bool,
    /// Rotors whose thrust is at `T_min` or `T_max` (within `1e-12 T_max`).
    pub at_limit: [bool; 4],
}

/// Body torques from generalized torques, `τ_B = W(η)⁻ᵀ τ_η` with `τ_η = [τ_ψ, τ_θ, τ_φ]` and
/// `η = [ψ, θ, φ]` (`docs/model.md` §2.8, §8.2):
///
/// ```text
/// τ_x = τ_φ
/// τ_y = (sφ/cθ) τ_ψ + cφ τ_θ + sφ tθ τ_φ
/// τ_z = (cφ/cθ) τ_ψ − sφ τ_θ + cφ tθ τ_φ
/// ```
///
/// Fails when `|cos θ| < 1e-9` ([`ModelError::Singularity`]) or an entry is not finite.
pub fn generalized_to_body(
    tau_eta: &Vector3<f64>,
    eta: &Vector3<f64>,
) -> Result<Vector3<f64>, PlantError> {
    if !(tau_eta.iter().all(|v| v.is_finite()) && eta.iter().all(|v| v.is_finite())) {
        return Err(ModelError::NonFinite {
            what: "generalized torque or attitude",
        }
        .into());
    }
    let (sth, cth) = eta[1].libm_sin_cos();
    let (sph, cph) = eta[2].libm_sin_cos();
    if cth.abs() < SINGULAR_COS_THETA {
        return Err(ModelError::Singularity { theta: eta[1] }.into());
    }
    let (tpsi, tth, tphi) = (tau_eta[0], tau_eta[1], tau_eta[2]);
    let tan = sth / cth;
    Ok(Vector3::new(
        tphi,
        sph / cth * tpsi + cph * tth + sph * tan * tphi,
        cph / cth * tpsi - sph * tth + cph * tan * tphi,
    ))
}

/// Thrusts within `ROUNDOFF · T_max` of the box count as inside it (rounding in `A⁻¹ A T` is
/// not saturation); the final thrusts are clamped to the exact box.
pub const ROUNDOFF: f64 = 1e-12;

/// The range of `u` with `lo ≤ u c_i ≤ hi` for every `i`.
fn collective_range(c: &Vector4<f64>, lo: f64, hi: f64) -> (f64, f64) {
    let (mut u_lo, mut u_hi) = (f64::NEG_INFINITY, f64::INFINITY);
    for &ci in c.iter() {
        if ci > 0.0 {
            u_lo = u_lo.max(lo / ci);
            u_hi = u_hi.min(hi / ci);
        } else if ci < 0.0 {
            u_lo = u_lo.max(hi / ci);
            u_hi = u_hi.min(lo / ci);
        } else if !(lo <= 0.0 && 0.0 <= hi) {
            // The rotor gets no thrust from the collective: only feasible if 0 is in the box.
            return (f64::INFINITY, f64::NEG_INFINITY);
        }
    }
    (u_lo, u_hi)
}

/// The range of `x` for which some `y` satisfies every constraint `α x + β y ≤ γ` of `cons`
/// (Fourier-Motzkin elimination of `y`: each pair of an upper and a lower bound on `y` gives
/// one bound on `x`). Conditions that do not involve `x` are assumed to hold (the callers'
/// problems are feasible by construction); `lo > hi` means no `x` (or rounding at a point).
fn project(cons: &[(f64, f64, f64)]) -> (f64, f64) {
    let (mut x_lo, mut x_hi) = (f64::NEG_INFINITY, f64::INFINITY);
    let mut bound = |a: f64, g: f64| {
        // a x ≤ g; the callers pass a = 0 for exactly 0 (a = 0 up to rounding is 0 too).
        if a > 0.0 {
            x_hi = x_hi.min(g / a);
        } else if a < 0.0 {
            x_lo = x_lo.max(g / a);
        }
        // a = 0: a condition that does not involve x. The callers' problems are feasible by
        // construction, so such a condition holds up to rounding and is skipped.
    };
    for &(a, b, g) in cons {
        if b == 0.0 {
            bound(a, g);
        }
    }
    for &(a_u, b_u, g_u) in cons.iter().filter(|c| c.1 > 0.0) {
        // y ≤ (g_u − a_u x)/b_u
        for &(a_l, b_l, g_l) in cons.iter().filter(|c| c.1 < 0.0) {
            // y ≥ (g_l − a_l x)/b_l (b_l < 0); lower ≤ upper:
            // (g_l − a_l x)/b_l ≤ (g_u − a_u x)/b_u
            // ⇔ (a_u/b_u − a_l/b_l) x ≤ g_u/b_u − g_l/b_l
            let (p, q) = (a_u / b_u, a_l / b_l);
            // Equal slopes (two rotors the collective moves alike): a condition without x,
            // however the rounding of A⁻¹ left its last bits.
            let a = if (p - q).abs() <= 1e-12 * (p.abs() + q.abs()) {
                0.0
            } else {
                p - q
            };
            bound(a, g_u / b_u - g_l / b_l);
        }
    }
    (x_lo, x_hi)
}

/// The constraints `lo ≤ p_i x + q_i y + r_i ≤ hi` (each rotor's thrust, linear in two
/// unknowns) and `y_lo ≤ y ≤ y_hi`, as `α x + β y ≤ γ` for [`project`].
fn box_constraints(
    p: &Vector4<f64>,
    q: &Vector4<f64>,
    r: &Vector4<f64>,
    (lo, hi): (f64, f64),
    (y_lo, y_hi): (f64, f64),
) -> [(f64, f64, f64); 10] {
    let mut c = [(0.0, 0.0, 0.0); 10];
    for i in 0..4 {
        c[2 * i] = (p[i], q[i], hi - r[i]);
        c[2 * i + 1] = (-p[i], -q[i], r[i] - lo);
    }
    c[8] = (0.0, 1.0, y_hi);
    c[9] = (0.0, -1.0, -y_lo);
    c
}

/// `v` clamped to `[lo, hi]`; the midpoint when rounding turned a one-point interval inside out.
/// A wrench's rotor thrusts by part, `c + s_rp d + s_yaw e`: `c` of the collective, `d` of the
/// roll and pitch torques, `e` of the yaw torque, with the fractions `s_rp`, `s_yaw` of the
/// torques that the limits leave.
struct Parts {
    c: Vector4<f64>,
    d: Vector4<f64>,
    e: Vector4<f64>,
}

impl Parts {
    /// `c + s_rp d + s_yaw e`.
    fn thrusts(&self, s_rp: f64, s_yaw: f64) -> Vector4<f64> {
        self.c + self.d * s_rp + self.e * s_yaw
    }
}

fn clamp_or_mid(v: f64, lo: f64, hi: f64) -> f64 {
    if lo <= hi {
        v.clamp(lo, hi)
    } else if lo.is_finite() && hi.is_finite() {
        0.5 * (lo + hi)
    } else {
        v
    }
}

/// The allocation of a fixed rotor set: `A`, `A⁻¹`, the thrust box and the zero-torque
/// collective range, computed once.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Allocator {
    a: Matrix4<f64>,
    a_inv: Matrix4<f64>,
    collective: Vector4<f64>,
    t_min: f64,
    t_max: f64,
    slack: f64,
    u_lo: f64,
    u_hi: f64,
    u_lo_slack: f64,
    u_hi_slack: f64,
    k_thrust: f64,
    omega_min: f64,
    omega_max: f64,
}

impl Allocator {
    /// The allocator of `rotors`. Fails when `A` is singular ([`PlantError::SingularAllocation`]:
    /// after scaling each row to unit largest entry, `σ_min < 1e-9 σ_max`) or when a rotor
    /// parameter is out of range (`k_thrust > 0`, `k_torque ≥ 0`, `0 ≤ Ω_min < Ω_max`, all
    /// finite).
    pub fn new(rotors: &Rotors) -> Result<Allocator, PlantError> {
        rotors.check()?;
        let a = rotors.allocation_matrix();
        let mut scaled = a;
        for r in 0..4 {
            let m = scaled.row(r).amax();
            if !(m.is_finite() && m > 0.0) {
                return Err(PlantError::SingularAllocation {
                    sigma_min: 0.0,
                    sigma_max: 0.0,
                });
            }
            for c in 0..4 {
                scaled[(r, c)] /= m;
            }
        }
        let sv = scaled.singular_values();
        let (sigma_min, sigma_max) = (sv.min(), sv.max());
        let a_inv = match a.try_inverse() {
            Some(inv) if sigma_min >= 1e-9 * sigma_max => inv,
            _ => {
                return Err(PlantError::SingularAllocation {
                    sigma_min,
                    sigma_max,
                });
            }
        };
        let collective = a_inv.column(0).into_owned();
        let (t_min, t_max) = (rotors.thrust_min(), rotors.thrust_max());
        let (u_lo, u_hi) = collective_range(&collective, t_min, t_max);
        let slack = ROUNDOFF * t_max;
        let (u_lo_slack, u_hi_slack) = collective_range(&collective, t_min - slack, t_max + slack);
        Ok(Allocator {
            a,
            a_inv,
            collective,
            t_min,
            t_max,
            slack,
            u_lo,
            u_hi,
            u_lo_slack,
            u_hi_slack,
            k_thrust: rotors.k_thrust,
            omega_min: rotors.rotor_speed_min,
            omega_max: rotors.rotor_speed_max,
        })
    }

    /// The allocation matrix `A`.
    pub fn matrix(&self) -> &Matrix4<f64> {
        &self.a
    }

    /// Its inverse `A⁻¹`.
    pub fn inverse(&self) -> &Matrix4<f64> {
        &self.a_inv
    }

    /// The thrust box `(T_min, T_max)` of each rotor (N).
    pub fn thrust_limits(&self) -> (f64, f64) {
        (self.t_min, self.t_max)
    }

    /// The collective-thrust range with zero body torque, `(u_lo, u_hi)` (N): the `u` with
    /// `T_min ≤ u (A⁻¹ e₁)_i ≤ T_max` for every rotor. Empty (`u_lo > u_hi`) only for
    /// degenerate layouts.
    pub fn collective_range(&self) -> (f64, f64) {
        (self.u_lo, self.u_hi)
    }

    /// The unconstrained thrusts `A⁻¹ w` for a body wrench `w`.
    pub fn thrusts(&self, w: &Wrench) -> Vector4<f64> {
        self.a_inv * w
    }

    /// The wrench `A T` of rotor thrusts `T`.
    pub fn wrench(&self, thrusts: &Vector4<f64>) -> Wrench {
        self.a * thrusts
    }

    /// Allocates the controller's generalized input `u = [u, τ_ψ, τ_θ, τ_φ]` at attitude
    /// `η = [ψ, θ, φ]` (the attitude the controller used): `τ_B = W(η)⁻ᵀ τ_η`
    /// ([`generalized_to_body`]), then [`Allocator::allocate_body`].
    pub fn allocate(
        &self,
        u: &Input,
        eta: &Vector3<f64>,
        policy: SaturationPolicy,
    ) -> Result<Allocation, PlantError> {
        let tau_b = generalized_to_body(&Vector3::new(u[1], u[2], u[3]), eta)?;
        self.allocate_body(&Wrench::new(u[0], tau_b[0], tau_b[1], tau_b[2]), policy)
    }

    /// Allocates a body wrench `w = [u, τ_x, τ_y, τ_z]` to rotor thrusts and speed commands,
    /// limited by `policy`. Fails only on a non-finite request.
    pub fn allocate_body(
        &self,
        w: &Wrench,
        policy: SaturationPolicy,
    ) -> Result<Allocation, PlantError> {
        if !w.iter().all(|v| v.is_finite()) {
            return Err(ModelError::NonFinite {
                what: "requested wrench",
            }
            .into());
        }
        let (thrusts, limited) = match policy {
            SaturationPolicy::AttitudeFirst if self.u_lo_slack <= self.u_hi_slack => {
                self.attitude_first(w)
            }
            SaturationPolicy::ThrustFirst if self.u_lo_slack <= self.u_hi_slack => {
                self.thrust_first(w)
            }
            _ => self.clip(w),
        };
        let thrusts = thrusts.map(|t| t.clamp(self.t_min, self.t_max));
        let tol = self.slack;
        let at_limit = std::array::from_fn(|i| {
            thrusts[i] - self.t_min <= tol || self.t_max - thrusts[i] <= tol
        });
        let rotor_speeds = std::array::from_fn(|i| {
            (thrusts[i].max(0.0) / self.k_thrust)
                .sqrt()
                .clamp(self.omega_min, self.omega_max)
        });
        Ok(Allocation {
            requested: *w,
            achieved: self.a * thrusts,
            thrusts,
            rotor_speeds,
            limited,
            at_limit,
        })
    }

    fn clip(&self, w: &Wrench) -> (Vector4<f64>, bool) {
        let t = self.a_inv * w;
        let (lo, hi) = (self.t_min - self.slack, self.t_max + self.slack);
        let limited = t.iter().any(|&ti| !(ti >= lo && ti <= hi));
        (t, limited)
    }

    fn attitude_first(&self, w: &Wrench) -> (Vector4<f64>, bool) {
        let boxed = (self.t_min - self.slack, self.t_max + self.slack);
        let direct = self.a_inv * w;
        if direct.iter().all(|&t| t >= boxed.0 && t <= boxed.1) {
            return (direct, false);
        }
        let a = &self.collective;
        let d = self.a_inv * Wrench::new(0.0, w[1], w[2], 0.0);
        let e = self.a_inv * Wrench::new(0.0, 0.0, 0.0, w[3]);
        let zero = Vector4::zeros();
        // 1. The largest roll/pitch fraction s ∈ [0, 1] that some collective makes fit (no yaw).
        let (_, s_hi) = project(&box_constraints(&d, a, &zero, boxed, (-f64::MAX, f64::MAX)));
        let s_rp = s_hi.clamp(0.0, 1.0);
        // 2. The collective nearest the request for which some yaw fraction in [0, 1] fits.
        let (u_lo, u_hi) = project(&box_constraints(a, &e, &(d * s_rp), boxed, (0.0, 1.0)));
        let u_c = clamp_or_mid(w[0], u_lo, u_hi);
        // 3. The largest yaw fraction given both.
        let parts = Parts { c: a * u_c, d, e };
        let (y_lo, y_hi) = self.yaw_bounds(&parts, s_rp);
        let s_yaw = clamp_or_mid(y_hi, y_lo, y_hi).clamp(0.0, 1.0);
        (parts.thrusts(s_rp, s_yaw), true)
    }

    fn thrust_first(&self, w: &Wrench) -> (Vector4<f64>, bool) {
        let u_c = w[0].clamp(self.u_lo_slack, self.u_hi_slack);
        let parts = Parts {
            c: self.collective * u_c,
            d: self.a_inv * Wrench::new(0.0, w[1], w[2], 0.0),
            e: self.a_inv * Wrench::new(0.0, 0.0, 0.0, w[3]),
        };
        // The feasible roll/pitch fractions form an interval [0, s_rp,max] (the projection of a
        // convex polygon that contains (0, 0)): take 1 if feasible, else bisect.
        let s_rp = if self.yaw_range(&parts, 1.0).is_some() {
            1.0
        } else {
            let (mut ok, mut bad) = (0.0, 1.0);
            for _ in 0..64 {
                let mid = 0.5 * (ok + bad);
                if self.yaw_range(&parts, mid).is_some() {
                    ok = mid;
                } else {
                    bad = mid;
                }
            }
            ok
        };
        let s_yaw = self.yaw_range(&parts, s_rp).map_or(0.0, |(_, hi)| hi);
        let t = parts.thrusts(s_rp, s_yaw);
        (t, u_c != w[0] || s_rp < 1.0 || s_yaw < 1.0)
    }

    /// The yaw fractions `s ∈ [0, 1]` with `c + s_rp d + s e` in the (slack) box, as an interval,
    /// or `None` if there are none.
    fn yaw_range(&self, parts: &Parts, s_rp: f64) -> Option<(f64, f64)> {
        let Parts { c, d, e } = parts;
        let (lo, hi) = (self.t_min - self.slack, self.t_max + self.slack);
        for i in 0..4 {
            let r = c[i] + s_rp * d[i];
            if e[i] == 0.0 && !(lo <= r && r <= hi) {
                return None;
            }
        }
        let (s_lo, s_hi) = self.yaw_bounds(parts, s_rp);
        (s_lo <= s_hi).then_some((s_lo, s_hi))
    }

    /// The bounds `[s_lo, s_hi] ⊂ [0, 1]` on the yaw fraction from the rotors with `e_i ≠ 0`
    /// (inside out, `s_lo > s_hi`, when no fraction fits).
    fn yaw_bounds(&self, parts: &Parts, s_rp: f64) -> (f64, f64) {
        let Parts { c, d, e } = parts;
        let (lo, hi) = (self.t_min - self.slack, self.t_max + self.slack);
        let (mut s_lo, mut s_hi): (f64, f64) = (0.0, 1.0);
        for i in 0..4 {
            let r = c[i] + s_rp * d[i];
            if e[i] > 0.0 {
                s_lo = s_lo.max((lo - r) / e[i]);
                s_hi = s_hi.min((hi - r) / e[i]);
            } else if e[i] < 0.0 {
                s_lo = s_lo.max((hi - r) / e[i]);
                s_hi = s_hi.min((lo - r) / e[i]);
            }
        }
        (s_lo, s_hi)
    }
}

impl Rotors {
    /// Range checks of the rotor parameters (keys as in the `[vehicle]` table).
    pub(crate) fn check(&self) -> Result<(), crate::validate::Invalid> {
        use crate::validate::{Invalid, finite, non_negative, positive};
        for (i, r) in self.positions.iter().enumerate() {
            for j in 0..3 {
                finite(&format!("rotor_positions[{i}][{j}]"), r[j])?;
            }
        }
        for (i, d) in self.directions.iter().enumerate() {
            if !(*d == 1.0 || *d == -1.0) {
                return Err(Invalid::new(format!("rotor_directions[{i}]"), d, "1 or -1"));
            }
        }
        positive("k_thrust", self.k_thrust)?;
        non_negative("k_torque", self.k_torque)?;
        non_negative("motor_time_constant", self.motor_time_constant)?;
        non_negative("rotor_speed_min", self.rotor_speed_min)?;
        positive("rotor_speed_max", self.rotor_speed_max)?;
        if !(self.rotor_speed_max.is_finite() && self.rotor_speed_max > self.rotor_speed_min) {
            return Err(Invalid::new(
                "rotor_speed_max",
                self.rotor_speed_max,
                format!("greater than rotor_speed_min = {}", self.rotor_speed_min),
            ));
        }
        Ok(())
    }
}

/// The first-order motor's response to a constant command: `Ω(t) = Ω_cmd + (Ω₀ − Ω_cmd)
/// e^{−t/τ_m}`, i.e. the fraction `1 − e^{−t/τ_m}` of the step is done at time `t` (s).
/// With `τ_m = 0` the motor is ideal: `Ω(t) = Ω_cmd` for `t ≥ 0`.
///
/// ```
/// use quadctl::plant::motor_step_response;
/// let w = motor_step_response(0.0, 100.0, 0.02, 0.02);
/// assert!((w - 100.0 * (1.0 - (-1.0f64).exp())).abs() < 1e-12);
/// ```
pub fn motor_step_response(omega0: f64, omega_cmd: f64, tau_m: f64, t: f64) -> f64 {
    if tau_m > 0.0 {
        omega_cmd + (omega0 - omega_cmd) * (-t / tau_m).libm_exp()
    } else {
        omega_cmd
    }
}
