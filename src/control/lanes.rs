//! The control laws over any lane type ([`Lanes`]): the energy-based law and the linear
//! feedbacks written once, flown at `f64` by [`super::EnergyBased`] and
//! [`super::LinearFeedback`] and in SIMD lanes by the batched engine (`crate::sim::batch`).

use crate::lanes::{Lanes, Mask, mat_vec};
use crate::model::{Model, ThrustModel, TrigL, q_of, qd_of};
use nalgebra::{SMatrix, SVector, SimdBool, Vector4};

/// [`super::wrap_angle`] per lane (lanes already in `(−π, π]` pass unchanged; the
/// rare others go through the scalar function).
#[inline(always)]
pub fn wrap<T: Lanes>(d: T) -> T {
    use std::f64::consts::PI;
    let inside = d.simd_gt(T::splat(-PI)) & d.simd_le(T::splat(PI));
    if inside.all() {
        return d;
    }
    let mut out = d;
    for l in 0..T::LANES {
        out.replace(l, super::wrap_angle(d.extract(l)));
    }
    out
}

/// The state error `x − x_ref` with the yaw and roll errors wrapped to `(−π, π]` (the laws'
/// `x̄`, and the cost's): a vehicle that has rolled a full turn is level again. (The pitch of
/// an Euler state stays within the singularity guard, below 90°.)
#[inline(always)]
pub fn state_error<T: Lanes>(x: &SVector<T, 12>, x_ref: &SVector<T, 12>) -> SVector<T, 12> {
    let mut e = x - x_ref;
    e[3] = wrap(e[3]);
    e[5] = wrap(e[5]);
    e
}

/// The state and reference seen by a law designed at `ψ = 0`, for the `rigid-body` thrust
/// model (docs/model.md §4.6): positions and velocities of both rotated by `Rz(−ψ)` with `ψ`
/// the current heading, and yaw measured from it, as flight controllers do. With that thrust
/// model `Rz(−ψ) R(ψ, θ, φ) e₃ = R(0, θ, φ) e₃`, so the translational dynamics seen in this
/// frame do not depend on the heading and every law is invariant to the yaw set-point. The
/// `paper` thrust model is yaw-independent and is never transformed; a zero heading is the
/// identity and is skipped.
///
/// In lanes:
/// the state and reference in the current heading's frame for the `rigid-body` thrust model
/// (docs/model.md §4.6), lane by lane; lanes at `ψ = 0` are unchanged. `(s, cs)` are
/// `(sin ψ, cos ψ)` of `x` (unused with the paper's thrust model).
#[inline(always)]
fn heading_frame<T: Lanes>(
    body: &Model<T>,
    (s, cs): (T, T),
    x: &SVector<T, 12>,
    x_ref: &SVector<T, 12>,
) -> (SVector<T, 12>, SVector<T, 12>) {
    if body.thrust_model != ThrustModel::RigidBody {
        return (*x, *x_ref);
    }
    let psi = x[3];
    let at_zero = psi.simd_eq(T::zero());
    if at_zero.all() {
        return (*x, *x_ref);
    }
    #[inline(always)]
    fn rot<T: Lanes>(
        v: &SVector<T, 12>,
        (s, cs): (T, T),
        psi: T,
        at_zero: Mask<T>,
    ) -> SVector<T, 12> {
        let mut o = *v;
        for base in [0usize, 6] {
            let (a, b) = (v[base], v[base + 1]);
            o[base] = cs * a + s * b;
            o[base + 1] = -s * a + cs * b;
        }
        o[3] = v[3] - psi;
        for (oi, vi) in o.iter_mut().zip(v.iter()) {
            *oi = vi.select(at_zero, *oi);
        }
        o
    }
    (
        rot(x, (s, cs), psi, at_zero),
        rot(x_ref, (s, cs), psi, at_zero),
    )
}

/// The trigonometry of the state in the law's frame: the state's own, or with the
/// `rigid-body` thrust model the heading-frame state's (its yaw is `ψ − ψ = 0` exactly, in the
/// lanes at `ψ = 0` too).
#[inline(always)]
fn frame_trig<T: Lanes>(body: &Model<T>, trig: &TrigL<T>) -> TrigL<T> {
    match body.thrust_model {
        ThrustModel::Paper => *trig,
        ThrustModel::RigidBody => trig.level_heading(),
    }
}

/// The energy-based law's design, one per lane ([`crate::control::EnergyBased`]).
#[derive(Debug, Clone)]
pub struct EnergyL<T: Lanes> {
    /// The model.
    pub body: Model<T>,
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
    /// The energy error `ε̄ = ½ x̄₂ᵀ M(q) x̄₂ + m g (z − z_ref)`; `t` is the trigonometry of `x`.
    #[inline(always)]
    pub fn energy_error(&self, t: &TrigL<T>, x: &SVector<T, 12>, x_ref: &SVector<T, 12>) -> T {
        self.energy_error_of(t, &(qd_of(x) - qd_of(x_ref)), x[2] - x_ref[2])
    }

    /// [`EnergyL::energy_error`] from the velocity error `e2` and the altitude error `dz`.
    #[inline(always)]
    fn energy_error_of(&self, t: &TrigL<T>, e2: &SVector<T, 6>, dz: T) -> T {
        let b = &self.body;
        b.kinetic(t, e2) + b.mass * b.g * dz
    }

    /// The law's terms at `x` against `x_ref` (`trig` is that of `x`): everything the input
    /// and `V` share.
    #[inline(always)]
    fn terms(&self, trig: &TrigL<T>, x: &SVector<T, 12>, x_ref: &SVector<T, 12>) -> Terms<T> {
        let (x, x_ref) = heading_frame(&self.body, (trig.s_psi, trig.c_psi), x, x_ref);
        let t = frame_trig(&self.body, trig);
        let e = state_error(&x, &x_ref);
        let (e1, e2) = (q_of(&e), qd_of(&e));
        let eps = self.energy_error_of(&t, &e2, e[2]);
        let g2 = mat_vec(&self.p21, &e1) + mat_vec(&self.p22, &e2);
        Terms { t, e, eps, g2 }
    }

    /// The input of the terms `k`, with the lanes where the law fails (singular `M(q)`).
    #[inline(always)]
    fn input_of(&self, k: &Terms<T>) -> (Vector4<T>, Mask<T>) {
        let b = &self.body;
        let (mv, singular) = b.mass_matrix_solve(&k.t, &k.g2);
        let w = qd_of(&k.e) * (self.k_e * k.eps) + mv;
        let d = b.thrust_direction(&k.t);
        let bt_w = Vector4::new(d[0] * w[0] + d[1] * w[1] + d[2] * w[2], w[3], w[4], w[5]);
        let du = -mat_vec(&self.r_inv, &bt_w);
        (b.hover_input() + du, singular)
    }

    /// The one formula of `V` from the terms `k`: `½ K_E ε̄² + ½ x̄ᵀ P x̄` with
    /// `x̄ᵀ P x̄ = x̄₁ᵀ (P₁₁ x̄₁ + P₁₂ x̄₂) + x̄₂ᵀ (P₂₁ x̄₁ + P₂₂ x̄₂)`, summed in one order.
    #[inline(always)]
    fn lyapunov_of(&self, k: &Terms<T>) -> T {
        let (e, g2) = (&k.e, &k.g2);
        // P's first six rows times x̄.
        let mut g1 = [T::zero(); 6];
        for (r, o) in g1.iter_mut().enumerate() {
            let mut acc = self.p[(r, 0)] * e[0];
            for j in 1..12 {
                acc = self.p[(r, j)] * e[j] + acc;
            }
            *o = acc;
        }
        let mut quad = e[0] * g1[0] + e[6] * g2[0];
        for i in 1..6 {
            quad += e[i] * g1[i] + e[6 + i] * g2[i];
        }
        let h = T::splat(0.5);
        h * self.k_e * k.eps * k.eps + h * quad
    }

    /// The input, with the lanes where the law fails (singular `M(q)`); `trig` is that of `x`.
    #[inline(always)]
    pub fn control(
        &self,
        trig: &TrigL<T>,
        x: &SVector<T, 12>,
        x_ref: &SVector<T, 12>,
    ) -> (Vector4<T>, Mask<T>) {
        self.input_of(&self.terms(trig, x, x_ref))
    }

    /// [`EnergyL::control`] and [`EnergyL::lyapunov`] from one evaluation of the law's terms:
    /// `(u, V, failed lanes)` at the state `x`, whose trigonometry is `trig`, each bit for bit
    /// the value of its own function (`V` reuses the frame, the error `x̄`, the energy error
    /// `ε̄` and the law's `P₂₁ x̄₁ + P₂₂ x̄₂`). For a loop that takes both at a control sample
    /// (about 80 % of `lyapunov`'s own work saved).
    #[inline(always)]
    pub fn control_with_lyapunov(
        &self,
        trig: &TrigL<T>,
        x: &SVector<T, 12>,
        x_ref: &SVector<T, 12>,
    ) -> (Vector4<T>, T, Mask<T>) {
        let k = self.terms(trig, x, x_ref);
        let (u, singular) = self.input_of(&k);
        (u, self.lyapunov_of(&k), singular)
    }

    /// `V = ½ K_E ε̄² + ½ x̄ᵀ P x̄`; `trig` is that of `x`. The same number, bit for bit, as
    /// [`EnergyL::control_with_lyapunov`]'s (one kernel), so a flight's `V` does not depend on
    /// which of the two its loop calls.
    #[inline(always)]
    pub fn lyapunov(&self, trig: &TrigL<T>, x: &SVector<T, 12>, x_ref: &SVector<T, 12>) -> T {
        self.lyapunov_of(&self.terms(trig, x, x_ref))
    }
}

/// What the energy law's input and `V` share at one state: the trigonometry in the law's
/// frame, the state error `x̄`, the energy error `ε̄` and `P₂₁ x̄₁ + P₂₂ x̄₂`.
struct Terms<T: Lanes> {
    t: TrigL<T>,
    e: SVector<T, 12>,
    eps: T,
    g2: SVector<T, 6>,
}

/// A linear feedback, one per lane ([`crate::control::LinearFeedback`]).
#[derive(Debug, Clone)]
pub struct LinearL<T: Lanes> {
    /// The model.
    pub body: Model<T>,
    /// `K`.
    pub k: SMatrix<T, 4, 12>,
    /// The input at zero error `u₀` (the model's hover input `[m g, 0, 0, 0]` unless a
    /// `linear` entry gives its own).
    pub u0: Vector4<T>,
    /// The LQR design's `P` (`None` for pole placement: no Lyapunov function).
    pub p: Option<SMatrix<T, 12, 12>>,
}

impl<T: Lanes> LinearL<T> {
    #[inline(always)]
    fn error(&self, sc: (T, T), x: &SVector<T, 12>, x_ref: &SVector<T, 12>) -> SVector<T, 12> {
        let (xf, rf) = heading_frame(&self.body, sc, x, x_ref);
        state_error(&xf, &rf)
    }

    /// `u = u₀ − K x̄` (`u₀ = [m g, 0, 0, 0]` by default); `sc` is `(sin ψ, cos ψ)` of `x`.
    #[inline(always)]
    pub fn control(&self, sc: (T, T), x: &SVector<T, 12>, x_ref: &SVector<T, 12>) -> Vector4<T> {
        self.u0 - mat_vec(&self.k, &self.error(sc, x, x_ref))
    }

    /// [`LinearL::control`] and [`LinearL::lyapunov`] from one state error: the input bit for
    /// bit, and `V` bit for bit (the same operations on the same `x̄`); `sc` is `(sin ψ, cos ψ)`
    /// of `x`.
    #[inline(always)]
    pub fn control_with_lyapunov(
        &self,
        sc: (T, T),
        x: &SVector<T, 12>,
        x_ref: &SVector<T, 12>,
    ) -> (Vector4<T>, Option<T>) {
        let e = self.error(sc, x, x_ref);
        let u = self.u0 - mat_vec(&self.k, &e);
        (u, self.p.as_ref().map(|p| e.dot(&mat_vec(p, &e))))
    }

    /// `V = x̄ᵀ P x̄` (LQR); `sc` is `(sin ψ, cos ψ)` of `x`.
    #[inline(always)]
    pub fn lyapunov(&self, sc: (T, T), x: &SVector<T, 12>, x_ref: &SVector<T, 12>) -> Option<T> {
        let p = self.p.as_ref()?;
        let e = self.error(sc, x, x_ref);
        Some(e.dot(&mat_vec(p, &e)))
    }
}
