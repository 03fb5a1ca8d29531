//! The design model, the energy-based and linear laws, the aerodynamic force and RK4 over any
//! lane type: `f64` (one vehicle) or `simba`'s `WideF64x4` (four vehicles in one AVX2
//! register). Every expression is the scalar engine's, term for term and in the same order,
//! written once over [`Lanes`]; instantiated at `f64` it reproduces the scalar engine bit for
//! bit (tested), and over `WideF64x4` it differs only through the lane crate's `sin_cos`
//! (checked against `f64::sin_cos` in the tests).
//!
//! Failures do not return early: each function returns, beside its value, the lanes where the
//! scalar code would have failed, and the caller stops those lanes alone.

use crate::model::{SINGULAR_COS_THETA, State, ThrustModel};
use nalgebra::{Matrix3, SMatrix, SVector, SimdBool, SimdRealField, SimdValue};
use nalgebra::{Vector3, Vector4};

/// A lane type: `f64`, or several `f64` lanes evaluated together.
pub trait Lanes: SimdRealField<Element = f64> + Copy {
    /// `(sin x, cos x)` lane by lane: `f64::sin_cos` for `f64` (so the kernels reproduce the
    /// scalar engine bit for bit), [`poly_sin_cos`] for SIMD lanes.
    fn lane_sin_cos(self) -> (Self, Self);
}

impl Lanes for f64 {
    #[inline(always)]
    fn lane_sin_cos(self) -> (f64, f64) {
        self.sin_cos()
    }
}

impl Lanes for simba::simd::WideF64x4 {
    #[inline(always)]
    fn lane_sin_cos(self) -> (Self, Self) {
        poly_sin_cos(self)
    }
}

/// The largest `|x|` for which [`poly_sin_cos`] reduces the argument itself (beyond it, and
/// for non-finite lanes, a lane goes through `f64::sin_cos`).
pub const POLY_SIN_COS_RANGE: f64 = 1.0e5;

/// `(sin x, cos x)` per lane: `x = q π/2 + r` with `q = round(2x/π)` and `r` by a three-part
/// Cody-Waite subtraction with fused multiply-adds (exact to about 2⁻¹⁰⁰ relative for
/// `|x| ≤ 10⁵`), then the minimax polynomials of Cephes' `sin.c` on `|r| ≤ π/4` (degree 13
/// for sine, 14 for cosine), swapped and signed by the quadrant. Within 2 ulp of
/// `f64::sin_cos` (tested). Branch-free except for the rare lane outside
/// [`POLY_SIN_COS_RANGE`].
#[inline(always)]
// The coefficients are written as published (more digits than a double holds; each rounds to
// the nearest double).
#[allow(clippy::excessive_precision)]
pub fn poly_sin_cos<T: SimdRealField<Element = f64> + Copy>(x: T) -> (T, T) {
    const PIO2_1: f64 = 1.570_796_326_734_125_6;
    const PIO2_2: f64 = 6.077_100_506_303_966e-11;
    const PIO2_3: f64 = 2.022_266_248_711_166_5e-21;
    const S: [f64; 6] = [
        1.589_623_015_765_465_680_60e-10,
        -2.505_074_776_285_780_728_66e-8,
        2.755_731_362_138_572_452_13e-6,
        -1.984_126_982_958_953_859_96e-4,
        8.333_333_333_322_118_588_78e-3,
        -1.666_666_666_666_663_072_95e-1,
    ];
    const C: [f64; 6] = [
        -1.135_853_652_138_768_173_00e-11,
        2.087_570_084_197_473_167_78e-9,
        -2.755_731_417_929_673_881_12e-7,
        2.480_158_728_885_170_453_48e-5,
        -1.388_888_888_887_305_641_16e-3,
        4.166_666_666_666_659_292_18e-2,
    ];
    let k = |v: f64| T::splat(v);
    let q = (x * k(std::f64::consts::FRAC_2_PI)).simd_round();
    let r = (-q).simd_mul_add(k(PIO2_1), x);
    let r = (-q).simd_mul_add(k(PIO2_2), r);
    let r = (-q).simd_mul_add(k(PIO2_3), r);
    let z = r * r;
    let mut ps = k(S[0]);
    let mut pc = k(C[0]);
    for i in 1..6 {
        ps = ps.simd_mul_add(z, k(S[i]));
        pc = pc.simd_mul_add(z, k(C[i]));
    }
    let sin_r = (r * z).simd_mul_add(ps, r);
    let cos_r = (z * z).simd_mul_add(pc, k(-0.5).simd_mul_add(z, k(1.0)));
    // The quadrant q mod 4 as 0, 1, 2 or 3.
    let m = q - k(4.0) * (q * k(0.25)).simd_floor();
    let odd = (m - k(2.0) * (m * k(0.5)).simd_floor()).simd_eq(k(1.0));
    let s = cos_r.select(odd, sin_r);
    let c = sin_r.select(odd, cos_r);
    let s_neg = m.simd_ge(k(2.0));
    let c_neg = m.simd_eq(k(1.0)) | m.simd_eq(k(2.0));
    let mut s = (-s).select(s_neg, s);
    let mut c = (-c).select(c_neg, c);
    let inside = x.simd_abs().simd_le(k(POLY_SIN_COS_RANGE));
    if !inside.all() {
        for l in 0..T::LANES {
            if (inside.bitmask() >> l) & 1 == 0 {
                let (a, b) = x.extract(l).sin_cos();
                s.replace(l, a);
                c.replace(l, b);
            }
        }
    }
    (s, c)
}

/// The lanes' boolean mask.
pub type Mask<T> = <T as SimdValue>::SimdBool;

/// A state in lanes.
pub type StateL<T> = SVector<T, 12>;

#[inline(always)]
fn c<T: Lanes>(v: f64) -> T {
    T::splat(v)
}

/// The lanes where `v` is finite (`v − v = 0` holds exactly for finite `v` only).
#[inline(always)]
#[allow(clippy::eq_op)]
pub fn finite<T: Lanes>(v: T) -> Mask<T> {
    (v - v).simd_eq(T::zero())
}

/// The lanes where every entry of `v` is finite.
#[inline(always)]
pub fn all_finite<T: Lanes, const N: usize>(v: &SVector<T, N>) -> Mask<T> {
    let mut m = finite(v[0]);
    for i in 1..N {
        m = m & finite(v[i]);
    }
    m
}

/// Whether lane `l` of mask `m` is set.
#[inline(always)]
pub fn bit<T: Lanes>(m: Mask<T>, l: usize) -> bool {
    (m.bitmask() >> l) & 1 == 1
}

/// Builds a lane value from one `f64` per lane (`f(lane)`).
#[inline]
pub fn pack<T: Lanes>(f: impl Fn(usize) -> f64) -> T {
    let mut v = T::splat(f(0));
    for l in 1..T::LANES {
        v.replace(l, f(l));
    }
    v
}

/// One lane of a state.
#[inline]
pub fn lane_state<T: Lanes>(x: &StateL<T>, l: usize) -> State {
    State::from_fn(|i, _| x[i].extract(l))
}

/// The sines and cosines of the Euler angles, in lanes.
#[derive(Clone, Copy)]
pub struct TrigL<T> {
    s_psi: T,
    c_psi: T,
    s_th: T,
    c_th: T,
    s_ph: T,
    c_ph: T,
}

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
    pub fn of(x: &StateL<T>) -> TrigL<T> {
        TrigL::new(x[3], x[4], x[5])
    }

    /// Those of the state seen in its own heading's frame (`ψ = 0`: `sin 0 = 0`, `cos 0 = 1`
    /// exactly; pitch and roll unchanged).
    #[inline(always)]
    fn level_heading(&self) -> TrigL<T> {
        TrigL {
            s_psi: T::zero(),
            c_psi: T::one(),
            ..*self
        }
    }
}

/// The model's parameters, one value per lane; the thrust model is shared.
#[derive(Clone, Copy)]
pub struct BodyL<T> {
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

/// The aerodynamic force in lanes (all lanes of one kind).
#[derive(Clone, Copy)]
pub enum AeroL<T> {
    /// None.
    None,
    /// Quadratic: the coefficient `½ ρ C_d A` per lane.
    Quadratic(T),
    /// Linear: the coefficient per lane.
    Linear(T),
}

impl<T: Lanes> AeroL<T> {
    /// `F(v_air, v)` ([`crate::sim::wind::Aero`]'s formulas).
    #[inline(always)]
    pub fn force(&self, v_air: &Vector3<T>, v: &Vector3<T>) -> Vector3<T> {
        match *self {
            AeroL::None => Vector3::zeros(),
            AeroL::Quadratic(k) => {
                let rel = v_air - v;
                rel * (k * rel.norm())
            }
            AeroL::Linear(k) => (v_air - v) * k,
        }
    }
}

impl<T: Lanes> BodyL<T> {
    #[inline(always)]
    fn thrust_direction(&self, t: &TrigL<T>) -> Vector3<T> {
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

    #[inline(always)]
    fn inertia_eta(&self, t: &TrigL<T>) -> Matrix3<T> {
        let (j11, j12, j13, j22) = self.inertia_entries(t);
        let z = T::zero();
        Matrix3::new(j11, j12, j13, j12, j22, z, j13, z, self.ixx)
    }

    #[inline(always)]
    fn coriolis_eta(&self, t: &TrigL<T>, etad: &Vector3<T>) -> Matrix3<T> {
        let (ixx, iyy, izz) = (self.ixx, self.iyy, self.izz);
        let (psd, thd, phd) = (etad[0], etad[1], etad[2]);
        let (sth, cth, sph, cph) = (t.s_th, t.c_th, t.s_ph, t.c_ph);
        let h = c::<T>(0.5);
        let mh = c::<T>(-0.5);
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
    fn solve_inertia(&self, t: &TrigL<T>, r: &Vector3<T>) -> (Vector3<T>, Mask<T>) {
        let (j11, j12, j13, j22) = self.inertia_entries(t);
        let j33 = self.ixx;
        let det = j11 * j22 * j33 - j12 * j12 * j33 - j13 * j13 * j22;
        let scale = j11.simd_abs() * j22.simd_abs() * j33.simd_abs();
        let bad = det.simd_abs().simd_le(c::<T>(1e-14) * scale) | !finite(det);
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

    /// `½ vᵀ M(q) v` for the generalized velocity `v`.
    #[inline(always)]
    fn kinetic(&self, t: &TrigL<T>, v: &SVector<T, 6>) -> T {
        let rot = Vector3::new(v[3], v[4], v[5]);
        c::<T>(0.5)
            * (self.mass * (v[0] * v[0] + v[1] * v[1] + v[2] * v[2])
                + rot.dot(&(self.inertia_eta(t) * rot)))
    }

    /// The total energy `T + m g z`, with `t` the trigonometry of `x`.
    #[inline(always)]
    pub fn energy(&self, t: &TrigL<T>, x: &StateL<T>) -> T {
        self.kinetic(t, &qd(x)) + self.mass * self.g * x[2]
    }

    /// The state derivative for input `u` and external force `f_ext`, with the lanes where the
    /// scalar model reports a singularity and those where the result is not finite.
    #[inline(always)]
    pub fn derivative(
        &self,
        t: &TrigL<T>,
        x: &StateL<T>,
        u: &Vector4<T>,
        f_ext: &Vector3<T>,
    ) -> (StateL<T>, Mask<T>, Mask<T>) {
        let sing = t.c_th.simd_abs().simd_lt(c::<T>(SINGULAR_COS_THETA));
        let d = self.thrust_direction(t);
        let acc = (d * u[0] + f_ext) / self.mass - Vector3::new(T::zero(), T::zero(), self.g);
        let etad = Vector3::new(x[9], x[10], x[11]);
        let rhs = Vector3::new(u[1], u[2], u[3]) - self.coriolis_eta(t, &etad) * etad;
        let (etadd, bad) = self.solve_inertia(t, &rhs);
        let out = SVector::<T, 6>::new(acc[0], acc[1], acc[2], etadd[0], etadd[1], etadd[2]);
        let nonfinite = !all_finite(&out);
        let mut dx = StateL::<T>::zeros();
        for i in 0..6 {
            dx[i] = x[i + 6];
            dx[i + 6] = out[i];
        }
        (dx, sing | bad, nonfinite)
    }
}

#[inline(always)]
fn q<T: Lanes>(x: &StateL<T>) -> SVector<T, 6> {
    x.fixed_rows::<6>(0).into_owned()
}

#[inline(always)]
fn qd<T: Lanes>(x: &StateL<T>) -> SVector<T, 6> {
    x.fixed_rows::<6>(6).into_owned()
}

/// [`crate::control::wrap_angle`] per lane (lanes already in `(−π, π]` pass unchanged; the
/// rare others go through the scalar function).
#[inline(always)]
fn wrap<T: Lanes>(d: T) -> T {
    use std::f64::consts::PI;
    let inside = d.simd_gt(c::<T>(-PI)) & d.simd_le(c::<T>(PI));
    if inside.all() {
        return d;
    }
    let mut out = d;
    for l in 0..T::LANES {
        out.replace(l, crate::control::wrap_angle(d.extract(l)));
    }
    out
}

/// The state and reference in the current heading's frame for the `rigid-body` thrust model
/// (`crate::control`'s `heading_frame`), lane by lane; lanes at `ψ = 0` are unchanged. `trig`
/// is that of `x`.
#[inline(always)]
fn heading_frame<T: Lanes>(
    body: &BodyL<T>,
    trig: &TrigL<T>,
    x: &StateL<T>,
    x_ref: &StateL<T>,
) -> (StateL<T>, StateL<T>) {
    if body.thrust_model != ThrustModel::RigidBody {
        return (*x, *x_ref);
    }
    let psi = x[3];
    let at_zero = psi.simd_eq(T::zero());
    if at_zero.all() {
        return (*x, *x_ref);
    }
    let (s, cs) = (trig.s_psi, trig.c_psi);
    let rot = |v: &StateL<T>| {
        let mut o = *v;
        for base in [0usize, 6] {
            let (a, b) = (v[base], v[base + 1]);
            o[base] = cs * a + s * b;
            o[base + 1] = -s * a + cs * b;
        }
        o[3] = v[3] - psi;
        StateL::from_fn(|i, _| v[i].select(at_zero, o[i]))
    };
    (rot(x), rot(x_ref))
}

/// The trigonometry of the state in the law's frame: the state's own, or with the
/// `rigid-body` thrust model the heading-frame state's (its yaw is `ψ − ψ = 0` exactly, in the
/// lanes at `ψ = 0` too).
#[inline(always)]
fn frame_trig<T: Lanes>(body: &BodyL<T>, trig: &TrigL<T>) -> TrigL<T> {
    match body.thrust_model {
        ThrustModel::Paper => *trig,
        ThrustModel::RigidBody => trig.level_heading(),
    }
}

/// The energy-based law's design, one per lane ([`crate::control::EnergyBased`]).
#[derive(Clone)]
pub struct EnergyL<T: Lanes> {
    /// The model.
    pub body: BodyL<T>,
    /// `P`.
    pub p: SMatrix<T, 12, 12>,
    /// `P₂₁`.
    pub p21: SMatrix<T, 6, 6>,
    /// `P₂₂`.
    pub p22: SMatrix<T, 6, 6>,
    /// `R⁻¹`.
    pub r_inv: SMatrix<T, 4, 4>,
    /// `K_E`.
    pub k_e: T,
}

impl<T: Lanes> EnergyL<T> {
    #[inline(always)]
    fn energy_error(&self, t: &TrigL<T>, x: &StateL<T>, x_ref: &StateL<T>) -> T {
        let e2 = qd(x) - qd(x_ref);
        let b = &self.body;
        b.kinetic(t, &e2) + b.mass * b.g * (x[2] - x_ref[2])
    }

    /// The input, with the lanes where the law fails (singular `M(q)`); `trig` is that of `x`.
    #[inline(always)]
    pub fn control(
        &self,
        trig: &TrigL<T>,
        x: &StateL<T>,
        x_ref: &StateL<T>,
    ) -> (Vector4<T>, Mask<T>) {
        let (x, x_ref) = heading_frame(&self.body, trig, x, x_ref);
        let b = &self.body;
        let t = frame_trig(b, trig);
        let mut e1 = q(&x) - q(&x_ref);
        e1[3] = wrap(e1[3]);
        let e2 = qd(&x) - qd(&x_ref);
        let eps = self.energy_error(&t, &x, &x_ref);
        let v = self.p21 * e1 + self.p22 * e2;
        let sing = t.c_th.simd_abs().simd_lt(c::<T>(SINGULAR_COS_THETA));
        let (rot, bad) = b.solve_inertia(&t, &Vector3::new(v[3], v[4], v[5]));
        let m = b.mass;
        let mv = SVector::<T, 6>::new(v[0] / m, v[1] / m, v[2] / m, rot[0], rot[1], rot[2]);
        let w = e2 * (self.k_e * eps) + mv;
        let d = b.thrust_direction(&t);
        let bt_w = Vector4::new(d[0] * w[0] + d[1] * w[1] + d[2] * w[2], w[3], w[4], w[5]);
        let du = -(self.r_inv * bt_w);
        let z = T::zero();
        (Vector4::new(b.mass * b.g, z, z, z) + du, sing | bad)
    }

    /// `V = ½ K_E ε̄² + ½ x̄ᵀ P x̄`; `trig` is that of `x`.
    #[inline(always)]
    pub fn lyapunov(&self, trig: &TrigL<T>, x: &StateL<T>, x_ref: &StateL<T>) -> T {
        let (x, x_ref) = heading_frame(&self.body, trig, x, x_ref);
        let mut e = x - x_ref;
        e[3] = wrap(e[3]);
        let t = frame_trig(&self.body, trig);
        let eps = self.energy_error(&t, &x, &x_ref);
        let h = c::<T>(0.5);
        h * self.k_e * eps * eps + h * e.dot(&(self.p * e))
    }
}

/// A linear feedback, one per lane ([`crate::control::LinearFeedback`]).
#[derive(Clone)]
pub struct LinearL<T: Lanes> {
    /// The model.
    pub body: BodyL<T>,
    /// `K`.
    pub k: SMatrix<T, 4, 12>,
    /// The LQR design's `P` (`None` for pole placement: no Lyapunov function).
    pub p: Option<SMatrix<T, 12, 12>>,
}

impl<T: Lanes> LinearL<T> {
    #[inline(always)]
    fn error(&self, trig: &TrigL<T>, x: &StateL<T>, x_ref: &StateL<T>) -> StateL<T> {
        let (xf, rf) = heading_frame(&self.body, trig, x, x_ref);
        let mut e = xf - rf;
        e[3] = wrap(e[3]);
        e
    }

    /// `u = [m g, 0, 0, 0] − K x̄`; `trig` is that of `x`.
    #[inline(always)]
    pub fn control(&self, trig: &TrigL<T>, x: &StateL<T>, x_ref: &StateL<T>) -> Vector4<T> {
        let b = &self.body;
        let z = T::zero();
        Vector4::new(b.mass * b.g, z, z, z) - self.k * self.error(trig, x, x_ref)
    }

    /// `V = x̄ᵀ P x̄` (LQR); `trig` is that of `x`.
    #[inline(always)]
    pub fn lyapunov(&self, trig: &TrigL<T>, x: &StateL<T>, x_ref: &StateL<T>) -> Option<T> {
        let p = self.p.as_ref()?;
        let e = self.error(trig, x, x_ref);
        Some(e.dot(&(p * e)))
    }
}

/// The first failure of an RK4 step, per lane.
#[derive(Clone, Copy)]
pub struct StepFail<T: Lanes> {
    /// Lanes that hit the singularity (the scalar `ModelError::Singularity`).
    pub singular: Mask<T>,
    /// Lanes whose derivative was not finite first (`ModelError::NonFinite`).
    pub nonfinite: Mask<T>,
    /// The pitch of the stage state that was singular.
    pub theta: T,
}

/// One RK4 step of the model with the held input `u`, the air velocity at `t`, `t + dt/2`
/// and `t + dt` (`wind[0..3]`) and the aerodynamic force `aero` at every stage
/// ([`crate::sim::integrate::rk4_step`] over [`crate::sim::Plant::derivative`]); `trig` is
/// that of `x` (the first stage's).
#[inline(always)]
pub fn rk4<T: Lanes>(
    body: &BodyL<T>,
    aero: &AeroL<T>,
    wind: &[Vector3<T>; 3],
    trig: &TrigL<T>,
    x: &StateL<T>,
    u: &Vector4<T>,
    dt: f64,
) -> (StateL<T>, StepFail<T>) {
    let none = T::zero().simd_ne(T::zero());
    let mut fail = StepFail {
        singular: none,
        nonfinite: none,
        theta: T::zero(),
    };
    let mut stage = |w: &Vector3<T>, t: &TrigL<T>, y: &StateL<T>| {
        let v = Vector3::new(y[6], y[7], y[8]);
        let f = aero.force(w, &v);
        let (dx, sing, nonfin) = body.derivative(t, y, u, &f);
        let fresh = !(fail.singular | fail.nonfinite);
        let s_new = sing & fresh;
        fail.theta = y[4].select(s_new, fail.theta);
        fail.singular = fail.singular | s_new;
        fail.nonfinite = fail.nonfinite | (nonfin & !sing & fresh);
        dx
    };
    let half = c::<T>(0.5 * dt);
    let k1 = stage(&wind[0], trig, x);
    let y2 = x + k1 * half;
    let k2 = stage(&wind[1], &TrigL::of(&y2), &y2);
    let y3 = x + k2 * half;
    let k3 = stage(&wind[1], &TrigL::of(&y3), &y3);
    let y4 = x + k3 * c::<T>(dt);
    let k4 = stage(&wind[2], &TrigL::of(&y4), &y4);
    let next = x + (k1 + (k2 + k3) * c::<T>(2.0) + k4) * c::<T>(dt / 6.0);
    (next, fail)
}
