//! Periodic paths: circle and lemniscate of Gerono, with a smooth start (docs/model.md §9.3).
//!
//! Both are curves `c(θ)` in the horizontal plane at a constant altitude, flown with the phase
//!
//! ```text
//! θ(t) = φ₀ + ω t                                  ramp_time T_r = 0
//! θ(t) = φ₀                          t ≤ 0
//!        φ₀ + ω T_r P(t/T_r)         0 < t < T_r
//!        φ₀ + ω (t − T_r/2)          t ≥ T_r         ramp_time T_r > 0
//! ```
//!
//! with `ω = 2π/period` and the angular rate `θ̇ = ω σ(t/T_r)` ramped by the degree-9
//! smoothstep `σ(s) = 126 s⁵ − 420 s⁶ + 540 s⁷ − 315 s⁸ + 70 s⁹` (σ(0) = 0, σ(1) = 1, its first
//! four derivatives zero at both ends), whose integral is
//! `P(s) = 21 s⁶ − 60 s⁷ + 135/2 s⁸ − 35 s⁹ + 7 s¹⁰` (`P(1) = 1/2`). The phase is therefore C⁵
//! and the position C⁵ in time: snap is continuous. Derivatives:
//! `σ' = 630 s⁴ (1 − s)⁴`, `σ'' = 2520 s³ (1 − s)³ (1 − 2s)`,
//! `σ''' = 2520 s² (1 − s)² (3 (1 − 2s)² − 2 s (1 − s))`.
//!
//! The curves (radius `r`, center `(c_x, c_y)`):
//!
//! ```text
//! circle:      x = c_x + r cos θ,   y = c_y + r sin θ                 (counter-clockwise)
//! lemniscate:  x = c_x + r sin θ,   y = c_y + (r/2) sin 2θ            (Gerono; half-width r,
//!                                                                     half-height r/2)
//! ```
//!
//! The lemniscate starts (θ = 0) at its crossing point, heading 45° left of +x; it flies the
//! right lobe clockwise and the left lobe counter-clockwise. Time derivatives of `c(θ(t))` follow
//! by Faà di Bruno's formula up to the 4th order.
//!
//! Yaw: [`YawMode::Fixed`] holds `ψ = 0`; [`YawMode::AlongPath`] points the body x axis along
//! the path tangent `dc/dθ`: `ψ = θ + π/2` on the circle, and on the lemniscate the continuous
//! branch of `atan2(cos 2θ, cos θ)`, which ranges over `[−5π/4, π/4]` (periodic in θ, no net
//! winding). The tangent `dc/dθ` never vanishes, so the yaw is defined at rest too.

use super::{RefSample, Trajectory};
use crate::math::Libm;
use crate::validate::{self, Invalid};
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};
use std::f64::consts::{FRAC_PI_2, PI};

/// How a periodic path sets the yaw.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum YawMode {
    /// `ψ = 0`.
    #[default]
    Fixed,
    /// `ψ` along the path tangent (module docs).
    AlongPath,
}

/// The parameters of a circle or lemniscate (the `[reference]` keys of `kind = "circle"` and
/// `kind = "lemniscate"`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PathParams {
    /// Center `[x, y]` (m).
    pub center: [f64; 2],
    /// Radius of the circle; half-width of the lemniscate (m), `> 0`.
    pub radius: f64,
    /// Time of one lap at full rate (s), `> 0`.
    pub period: f64,
    /// Phase `φ₀` at `t = 0` (rad). Default 0.
    #[serde(default)]
    pub phase: f64,
    /// Altitude `z` (m).
    pub altitude: f64,
    /// Duration of the rate ramp from hover (s), `>= 0`; 0 starts at full rate. Default 0.
    #[serde(default)]
    pub ramp_time: f64,
    /// Yaw mode. Default `fixed`.
    #[serde(default)]
    pub yaw: YawMode,
}

impl PathParams {
    /// Checks every value; keys relative to the table (`center[1]`, `radius`).
    pub fn validate(&self) -> Result<(), Invalid> {
        validate::finite("center[0]", self.center[0])?;
        validate::finite("center[1]", self.center[1])?;
        validate::positive("radius", self.radius)?;
        validate::positive("period", self.period)?;
        validate::finite("phase", self.phase)?;
        validate::finite("altitude", self.altitude)?;
        validate::non_negative("ramp_time", self.ramp_time)?;
        Ok(())
    }

    /// `ω = 2π/period` (rad/s).
    pub fn rate(&self) -> f64 {
        2.0 * PI / self.period
    }

    /// The phase `θ(t)` and its time derivatives `[θ, θ̇, θ̈, θ⃛, θ⁗]` (module docs).
    pub fn phase_derivatives(&self, t: f64) -> [f64; 5] {
        let w = self.rate();
        let tr = self.ramp_time;
        if tr <= 0.0 {
            return [self.phase + w * t, w, 0.0, 0.0, 0.0];
        }
        if t <= 0.0 {
            return [self.phase, 0.0, 0.0, 0.0, 0.0];
        }
        if t >= tr {
            return [self.phase + w * (t - 0.5 * tr), w, 0.0, 0.0, 0.0];
        }
        let s = t / tr;
        let m = 1.0 - s;
        let s2 = s * s;
        let s4 = s2 * s2;
        let m2 = m * m;
        // P(s) = s⁶ (21 − 60 s + 67.5 s² − 35 s³ + 7 s⁴)
        let p = s4 * s2 * (21.0 + s * (-60.0 + s * (67.5 + s * (-35.0 + 7.0 * s))));
        // σ(s) = s⁵ (126 − 420 s + 540 s² − 315 s³ + 70 s⁴)
        let sig = s4 * s * (126.0 + s * (-420.0 + s * (540.0 + s * (-315.0 + 70.0 * s))));
        let sig1 = 630.0 * s4 * m2 * m2;
        let sig2 = 2520.0 * s2 * s * m2 * m * (1.0 - 2.0 * s);
        let u = 1.0 - 2.0 * s;
        let sig3 = 2520.0 * s2 * m2 * (3.0 * u * u - 2.0 * s * m);
        [
            self.phase + w * tr * p,
            w * sig,
            w * sig1 / tr,
            w * sig2 / (tr * tr),
            w * sig3 / (tr * tr * tr),
        ]
    }
}

/// Time derivatives `0 … 4` of `f(θ(t))` from `f`'s θ-derivatives `f[k] = dᵏf/dθᵏ` and `θ`'s
/// time derivatives `th = [θ, θ̇, θ̈, θ⃛, θ⁗]` (Faà di Bruno).
pub(crate) fn compose(f: &[f64; 5], th: &[f64; 5]) -> [f64; 5] {
    let (a, b, c, d) = (th[1], th[2], th[3], th[4]);
    [
        f[0],
        f[1] * a,
        f[2] * a * a + f[1] * b,
        f[3] * a * a * a + 3.0 * f[2] * a * b + f[1] * c,
        f[4] * a * a * a * a
            + 6.0 * f[3] * a * a * b
            + f[2] * (3.0 * b * b + 4.0 * a * c)
            + f[1] * d,
    ]
}

/// `dᵏ/dθᵏ [amp sin(n θ + off)]` for `k = 0 … 4`.
fn sin_derivatives(amp: f64, n: f64, off: f64, theta: f64) -> [f64; 5] {
    let mut out = [0.0; 5];
    let mut scale = amp;
    for (k, o) in out.iter_mut().enumerate() {
        *o = scale * (n * theta + off + k as f64 * FRAC_PI_2).libm_sin();
        scale *= n;
    }
    out
}

fn sample_from(
    params: &PathParams,
    t: f64,
    fx: impl Fn(f64) -> [f64; 5],
    fy: impl Fn(f64) -> [f64; 5],
    yaw: impl Fn(&[f64; 5]) -> [f64; 3],
) -> RefSample {
    let th = params.phase_derivatives(t);
    let x = compose(&fx(th[0]), &th);
    let y = compose(&fy(th[0]), &th);
    let v = |k: usize| Vector3::new(x[k], y[k], 0.0);
    let mut pos = v(0);
    pos[0] += params.center[0];
    pos[1] += params.center[1];
    pos[2] = params.altitude;
    let psi = match params.yaw {
        YawMode::Fixed => [0.0; 3],
        YawMode::AlongPath => yaw(&th),
    };
    RefSample {
        pos,
        vel: v(1),
        acc: v(2),
        jerk: v(3),
        snap: v(4),
        yaw: psi[0],
        yaw_rate: psi[1],
        yaw_acc: psi[2],
    }
}

/// A counter-clockwise circle (module docs).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Circle {
    params: PathParams,
}

impl Circle {
    /// A circle with validated parameters.
    pub fn new(params: PathParams) -> Result<Circle, Invalid> {
        params.validate()?;
        Ok(Circle { params })
    }

    /// Its parameters.
    pub fn params(&self) -> &PathParams {
        &self.params
    }
}

impl Trajectory for Circle {
    fn sample(&self, t: f64) -> RefSample {
        let r = self.params.radius;
        sample_from(
            &self.params,
            t,
            |th| sin_derivatives(r, 1.0, FRAC_PI_2, th),
            |th| sin_derivatives(r, 1.0, 0.0, th),
            |th| [th[0] + FRAC_PI_2, th[1], th[2]],
        )
    }
}

/// A lemniscate of Gerono (module docs).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Lemniscate {
    params: PathParams,
}

impl Lemniscate {
    /// A lemniscate with validated parameters.
    pub fn new(params: PathParams) -> Result<Lemniscate, Invalid> {
        params.validate()?;
        Ok(Lemniscate { params })
    }

    /// Its parameters.
    pub fn params(&self) -> &PathParams {
        &self.params
    }
}

/// The continuous tangent heading `α(θ)` of the lemniscate and its θ-derivatives `α', α''`.
///
/// With `u = cos θ`, `v = cos 2θ` (the tangent up to the factor `r`), `u' = −sin θ`,
/// `v' = −2 sin 2θ`, `u'' = −cos θ`, `v'' = −4 cos 2θ`:
/// `α' = (u v' − v u')/(u² + v²)`, `α'' = ((u v'' − v u'')(u² + v²) − (u v' − v u') 2 (u u' + v v'))/(u² + v²)²`.
fn lemniscate_heading(theta: f64) -> [f64; 3] {
    let (s1, c1) = theta.libm_sin_cos();
    let (s2, c2) = (2.0 * theta).libm_sin_cos();
    let (u, v) = (c1, c2);
    let (u1, v1) = (-s1, -2.0 * s2);
    let (u2, v2) = (-c1, -4.0 * c2);
    let den = u * u + v * v;
    let num = u * v1 - v * u1;
    let num1 = u * v2 - v * u2;
    let den1 = 2.0 * (u * u1 + v * v1);
    let mut alpha = v.libm_atan2(u);
    // The continuous branch lies in [−5π/4, π/4]; atan2 never returns (π/4, 3π/4) on it.
    if alpha > FRAC_PI_2 {
        alpha -= 2.0 * PI;
    }
    [alpha, num / den, (num1 * den - num * den1) / (den * den)]
}

impl Trajectory for Lemniscate {
    fn sample(&self, t: f64) -> RefSample {
        let r = self.params.radius;
        sample_from(
            &self.params,
            t,
            |th| sin_derivatives(r, 1.0, 0.0, th),
            |th| sin_derivatives(0.5 * r, 2.0, 0.0, th),
            |th| {
                let a = lemniscate_heading(th[0]);
                [a[0], a[1] * th[1], a[2] * th[1] * th[1] + a[1] * th[2]]
            },
        )
    }
}
