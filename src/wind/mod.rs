//! Wind profiles and aerodynamic force models (`docs/model.md` §7).
//!
//! A [`WindField`] gives the air velocity (m/s, inertial) at a time; an [`AeroForce`] turns the
//! air velocity relative to the vehicle into a force (N). Both are small traits so a user can
//! plug in their own; [`Wind`] and [`Aero`] are the built-in ones.
//!
//! [`WindConfig`] and [`Aero`] are the scenario file's `[wind]` and `[aero]` tables themselves
//! (serde types with `deny_unknown_fields`); [`WindConfig::validate`] checks a table and
//! [`WindConfig::build`] turns it into a [`Wind`], built once per scenario and cloned cheaply
//! (the Dryden sample table is shared behind an [`Arc`]).

use crate::lanes::poly_sin_cos_f64;
use crate::math::Libm;
use crate::validate::{Invalid, finite, finite3, non_negative, positive};
use nalgebra::{Matrix2, Vector2, Vector3};
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;
use std::sync::Arc;
use thiserror::Error;

/// The most Dryden samples one wind field may hold: 2²⁴ = 16 777 216 samples of three `f64`
/// (384 MiB). [`WindConfig::validate`] refuses a `[wind]` table that needs more
/// (`duration / sample_time + 2` samples), naming the count and the memory it would take.
pub const MAX_DRYDEN_SAMPLES: usize = 1 << 24;

/// A wind field that could not be built.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum WindError {
    /// A field of the `[wind]` table is out of range (key relative to the table).
    #[error(transparent)]
    Invalid(#[from] Invalid),
    /// The exact discretization of a Dryden filter failed (a covariance that is not positive
    /// semi-definite or not finite). Never replaced by zeros.
    #[error("Dryden axis {axis}: discretization failed at h·V/L = {ratio:e}: {reason}")]
    Discretization {
        /// Axis (0 longitudinal, 1 lateral, 2 vertical).
        axis: usize,
        /// The sample time over the filter's time constant.
        ratio: f64,
        /// What failed.
        reason: String,
    },
}

/// Air velocity as a function of time: a pure function (the same `t` gives the same velocity,
/// whatever was asked before; the engines may reuse a value they already have).
pub trait WindField: Send + Sync {
    /// Air velocity (m/s, inertial axes) at time `t` (s).
    fn velocity(&self, t: f64) -> Vector3<f64>;
}

/// Force on the vehicle from the air velocity and the vehicle's velocity.
pub trait AeroForce: Send + Sync {
    /// Force (N, inertial) for air velocity `v_air` and vehicle velocity `v` (m/s).
    fn force(&self, v_air: &Vector3<f64>, v: &Vector3<f64>) -> Vector3<f64>;
}

/// The unit vector along `d`, or `None` when `d` has a non-finite entry or is all zero.
///
/// `d` is first divided by its largest `|d_i|` (exact for a power of two, and never
/// overflowing or underflowing), then by the norm of the result, so `[0, 1e200, 0]` gives +y and
/// `[1e-200, 0, 0]` gives +x. For a `d` that is already a unit axis vector the result is `d`
/// bit for bit.
pub fn unit_direction(d: &[f64; 3]) -> Option<Vector3<f64>> {
    if !d.iter().all(|x| x.is_finite()) {
        return None;
    }
    let m = d.iter().fold(0.0f64, |m, x| m.max(x.abs()));
    if m.is_nan() || m <= 0.0 {
        return None;
    }
    let s = Vector3::new(d[0] / m, d[1] / m, d[2] / m);
    Some(s / s.norm())
}

/// The 1-cosine gust (`docs/model.md` §7.1): zero until `onset`, a 1-cosine rise to `peak` over
/// `rise_time`, held for `hold_time`, a 1-cosine fall to zero over `fall_time`, zero after.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Gust {
    /// Start of the rise (s).
    pub onset: f64,
    /// Duration of the rise (s, > 0).
    pub rise_time: f64,
    /// Duration at the peak (s, >= 0).
    pub hold_time: f64,
    /// Duration of the fall (s, > 0).
    pub fall_time: f64,
    /// Peak air speed (m/s).
    pub peak: f64,
    /// Unit direction of the air velocity (see [`unit_direction`]).
    pub direction: Vector3<f64>,
}

impl Gust {
    /// The paper's case 2 gust: +y, 0 until 100 s, rise to 4.5 m/s over 10 s, held until
    /// 150 s, fall over 10 s.
    pub fn paper() -> Gust {
        Gust {
            onset: 100.0,
            rise_time: 10.0,
            hold_time: 40.0,
            fall_time: 10.0,
            peak: 4.5,
            direction: Vector3::new(0.0, 1.0, 0.0),
        }
    }

    /// The time the gust has fully died down (s).
    pub fn end(&self) -> f64 {
        self.onset + self.rise_time + self.hold_time + self.fall_time
    }

    /// The gust's air speed (m/s) at time `t`.
    pub fn speed(&self, t: f64) -> f64 {
        let t1 = self.onset + self.rise_time;
        let t2 = t1 + self.hold_time;
        let t3 = t2 + self.fall_time;
        if t <= self.onset || t >= t3 {
            0.0
        } else if t < t1 {
            0.5 * self.peak * (1.0 - poly_sin_cos_f64(PI * (t - self.onset) / self.rise_time).1)
        } else if t <= t2 {
            self.peak
        } else {
            0.5 * self.peak * (1.0 + poly_sin_cos_f64(PI * (t - t2) / self.fall_time).1)
        }
    }
}

use crate::rng::NormalPairs;
pub use crate::rng::Rng;

/// Which published form of the Dryden spectra to use (`docs/model.md` §7.2). Both have
/// variance `σ²` on every axis and the same longitudinal form
/// `H_u(s) = σ_u √(2L_u/(πV)) / (1 + (L_u/V) s)`; they differ in the lateral/vertical form.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum DrydenSpec {
    /// MIL-F-8785C: `H(s) = σ √(L/(πV)) (1 + √3 (L/V) s) / (1 + (L/V) s)²` for the lateral and
    /// vertical axes (autocorrelation `σ² (1 − τV/(2L)) e^{−τV/L}`). The default: it is the
    /// form quadctl has always flown (existing scenario files keep their statistics) and the
    /// default of the common reference implementations.
    #[default]
    #[serde(rename = "mil-f-8785c")]
    MilF8785c,
    /// MIL-HDBK-1797: `H(s) = σ √(2L/(πV)) (1 + 2√3 (L/V) s) / (1 + 2(L/V) s)²` for the
    /// lateral and vertical axes (the 8785C form with `L` replaced by `2L`; autocorrelation
    /// `σ² (1 − τV/(4L)) e^{−τV/(2L)}`). The handbook's scale lengths are quoted as `2L_v`,
    /// `2L_w`, so the same physical turbulence has half the 8785C `L_v`, `L_w`.
    #[serde(rename = "mil-hdbk-1797")]
    MilHdbk1797,
}

impl DrydenSpec {
    /// The time constant (s) of the filter of `axis` (0 longitudinal, 1 lateral, 2 vertical)
    /// for scale length `l` (m) and airspeed `v` (m/s): `L/V`, or `2L/V` for the lateral and
    /// vertical axes of [`DrydenSpec::MilHdbk1797`].
    pub fn time_constant(self, axis: usize, l: f64, v: f64) -> f64 {
        match (self, axis) {
            (DrydenSpec::MilHdbk1797, 1 | 2) => 2.0 * l / v,
            _ => l / v,
        }
    }

    /// The normalized autocorrelation `ρ(τ) = R(τ)/σ²` of `axis` at lag `tau` (s) for time
    /// constant `t` = [`DrydenSpec::time_constant`]: `e^{−τ/T}` (longitudinal) or
    /// `(1 − τ/(2T)) e^{−τ/T}` (lateral, vertical).
    pub fn autocorrelation(axis: usize, tau: f64, t: f64) -> f64 {
        let a = tau.abs() / t;
        if axis == 0 {
            (-a).libm_exp()
        } else {
            (1.0 - 0.5 * a) * (-a).libm_exp()
        }
    }
}

/// Parameters of [`Dryden`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DrydenParams {
    /// Steady wind (m/s, inertial).
    pub mean: Vector3<f64>,
    /// RMS intensities `σ_u, σ_v, σ_w` (m/s, >= 0): longitudinal, lateral, vertical.
    pub sigma: Vector3<f64>,
    /// Scale lengths `L_u, L_v, L_w` (m, > 0).
    pub length_scale: Vector3<f64>,
    /// Reference airspeed `V` for the frozen-turbulence time scale (m/s, > 0).
    pub airspeed: f64,
    /// Grid step of the generated sequence (s, > 0).
    pub sample_time: f64,
    /// Seed.
    pub seed: u64,
}

/// Dryden turbulence on top of a steady wind, seeded and reproducible (`docs/model.md` §7.2).
///
/// Frozen turbulence at reference airspeed `V`. The longitudinal component `u` lies along the
/// horizontal direction of the mean wind, the lateral `v` horizontal and 90° to its left
/// (`e_v = e_z × e_u`), the vertical `w` along inertial z; with no horizontal mean wind `u` is
/// along inertial x and `v` along y. Each axis is the stationary output of its [`DrydenSpec`]
/// filter, discretized exactly on the grid `k · sample_time` (`Φ = e^{A h}`,
/// `Q_d = P∞ − Φ P∞ Φᵀ` in closed form), started in its stationary distribution, so the
/// samples have variance `σ²` and the continuous autocorrelation at every sample time. Between
/// grid points the field is interpolated linearly, so it is a deterministic function of time
/// (the RK4 stages evaluate it between samples); before 0 it holds the first sample, after the
/// table the last.
///
/// The table is generated once, sequentially from one [`NormalPairs`] stream (both
/// Box-Muller branches of [`Rng`]'s uniforms; so it does not depend on threads), and shared behind an [`Arc`]: cloning a `Dryden` is cheap. Its length is
/// `⌈duration / sample_time⌉ + 2`, at most [`MAX_DRYDEN_SAMPLES`].
#[derive(Clone)]
pub struct Dryden {
    mean: Vector3<f64>,
    sample_time: f64,
    samples: Arc<[Vector3<f64>]>,
}

impl std::fmt::Debug for Dryden {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Dryden")
            .field("mean", &self.mean)
            .field("sample_time", &self.sample_time)
            .field("samples", &self.samples.len())
            .finish()
    }
}

/// The unit vectors `(e_u, e_v)` of the longitudinal and lateral axes for a mean wind.
fn horizontal_axes(mean: &Vector3<f64>) -> (Vector3<f64>, Vector3<f64>) {
    match unit_direction(&[mean[0], mean[1], 0.0]) {
        Some(e) => (e, Vector3::new(-e[1], e[0], 0.0)),
        None => (Vector3::x(), Vector3::y()),
    }
}

/// The number of samples a run of `duration` needs at `sample_time`, as a float (so an absurd
/// request is reported, not wrapped).
fn sample_count(duration: f64, sample_time: f64) -> f64 {
    (duration.max(0.0) / sample_time).ceil() + 2.0
}

fn check_sample_count(duration: f64, sample_time: f64) -> Result<usize, Invalid> {
    let n = sample_count(duration, sample_time);
    if n.is_finite() && n <= MAX_DRYDEN_SAMPLES as f64 {
        Ok(n as usize)
    } else {
        Err(Invalid::new(
            "sample_time",
            sample_time,
            format!(
                "at most {MAX_DRYDEN_SAMPLES} Dryden samples ({} MiB) over the run; this asks \
                 for {n:.4e} samples ({:.4e} MiB)",
                MAX_DRYDEN_SAMPLES * 24 / (1 << 20),
                n * 24.0 / (1u64 << 20) as f64
            ),
        ))
    }
}

impl Dryden {
    /// Generates MIL-F-8785C turbulence on `[0, duration]` (the constructor existing callers
    /// use; the scenario path uses [`WindConfig::build`]).
    ///
    /// Precondition: `p` is valid (see [`WindConfig::validate`]). If it is not, or the table
    /// would exceed [`MAX_DRYDEN_SAMPLES`], the field is NaN everywhere (never zero), so the
    /// simulation's guard stops the run; use [`Dryden::generate`] to get the error instead.
    pub fn new(p: &DrydenParams, duration: f64) -> Dryden {
        Dryden::generate(p, DrydenSpec::MilF8785c, duration).unwrap_or_else(|_| Dryden {
            mean: p.mean,
            sample_time: p.sample_time,
            samples: Arc::from(vec![Vector3::repeat(f64::NAN)]),
        })
    }

    /// Generates turbulence of form `spec` on `[0, duration]` (s).
    pub fn generate(
        p: &DrydenParams,
        spec: DrydenSpec,
        duration: f64,
    ) -> Result<Dryden, WindError> {
        finite3("mean", &[p.mean[0], p.mean[1], p.mean[2]])?;
        for i in 0..3 {
            non_negative(&format!("sigma[{i}]"), p.sigma[i])?;
            positive(&format!("length_scale[{i}]"), p.length_scale[i])?;
        }
        positive("airspeed", p.airspeed)?;
        let h = positive("sample_time", p.sample_time)?;
        non_negative("duration", duration)?;
        let n = check_sample_count(duration, h)?;
        let ratio = |axis: usize| h / spec.time_constant(axis, p.length_scale[axis], p.airspeed);
        let lon = FirstOrder::new(p.sigma[0], ratio(0))?;
        let lat = [
            SecondOrder::new(1, p.sigma[1], ratio(1))?,
            SecondOrder::new(2, p.sigma[2], ratio(2))?,
        ];
        let (e_u, e_v) = horizontal_axes(&p.mean);
        let e_w = Vector3::z();
        let mut rng = NormalPairs::new(p.seed);
        let mut u = lon.stationary_draw(&mut rng);
        let mut states = lat.map(|f| f.stationary_draw(&mut rng));
        // Collected from a range, the table is written in place (no second copy).
        let samples: Arc<[Vector3<f64>]> = (0..n)
            .map(|_| {
                let v = e_u * u + e_v * lat[0].output(&states[0]) + e_w * lat[1].output(&states[1]);
                u = lon.step(u, &mut rng);
                for (f, s) in lat.iter().zip(states.iter_mut()) {
                    *s = f.step(s, &mut rng);
                }
                v
            })
            .collect();
        Ok(Dryden {
            mean: p.mean,
            sample_time: h,
            samples,
        })
    }

    /// The generated turbulence samples (inertial, without the mean), on the grid
    /// `k * sample_time`.
    pub fn samples(&self) -> &[Vector3<f64>] {
        &self.samples
    }

    /// The grid step (s).
    pub fn sample_time(&self) -> f64 {
        self.sample_time
    }

    /// The steady wind (m/s).
    pub fn mean(&self) -> Vector3<f64> {
        self.mean
    }
}

impl WindField for Dryden {
    fn velocity(&self, t: f64) -> Vector3<f64> {
        let s = (t / self.sample_time).max(0.0);
        let last = self.samples.len().saturating_sub(1);
        // The table holds at most `MAX_DRYDEN_SAMPLES` (2²⁴) samples, so every index is exact
        // as an `i64` and a float; the signed conversions are one instruction each on x86-64,
        // the unsigned ones a sequence.
        let last_f = last as i64 as f64;
        if s.is_nan() || s >= last_f {
            return self.mean
                + self
                    .samples
                    .get(last)
                    .copied()
                    .unwrap_or_else(|| Vector3::repeat(f64::NAN));
        }
        // `0 ≤ s < last` here, so truncation is `floor` (the C library's `floor` is a call in
        // the baseline x86-64 build, about 50 instructions of every evaluation).
        let i = s as i64;
        let f = s - i as f64;
        let i = i as usize;
        let (a, b) = (self.samples[i], self.samples[i + 1]);
        self.mean + a * (1.0 - f) + b * f
    }
}

/// The exact discretization of the longitudinal filter: the AR(1)
/// `u_{k+1} = a u_k + σ √(1 − a²) n_k`, `a = e^{−r}`, `r = h/T`.
#[derive(Debug, Clone, Copy)]
struct FirstOrder {
    sigma: f64,
    a: f64,
    b: f64,
}

impl FirstOrder {
    fn new(sigma: f64, r: f64) -> Result<FirstOrder, WindError> {
        let a = (-r).libm_exp();
        // 1 − a² = −expm1(−2r), accurate for small r.
        let b = sigma * (-(-2.0 * r).libm_exp_m1()).sqrt();
        if !(r > 0.0 && a.is_finite() && b.is_finite() && (b > 0.0 || sigma == 0.0)) {
            return Err(WindError::Discretization {
                axis: 0,
                ratio: r,
                reason: format!(
                    "process noise gain {} for σ = {}",
                    crate::validate::g4(b),
                    crate::validate::g4(sigma)
                ),
            });
        }
        Ok(FirstOrder { sigma, a, b })
    }

    fn stationary_draw(&self, rng: &mut NormalPairs) -> f64 {
        self.sigma * rng.normal()
    }

    fn step(&self, u: f64, rng: &mut NormalPairs) -> f64 {
        self.a * u + self.b * rng.normal()
    }
}

/// `e^x − 1 − Σ_{k<j} x^k/k!` times `e^{−x}`, for `x > 0`, without cancellation: the series
/// `Σ_{k≥j} x^k/k!` below 1, the direct form above.
fn exp_tail_scaled(x: f64, j: u32) -> f64 {
    let e = (-x).libm_exp();
    if x < 1.0 {
        let mut term = 1.0;
        for k in 1..=j {
            term *= x / k as f64;
        }
        let mut sum = 0.0;
        let mut k = j;
        loop {
            sum += term;
            k += 1;
            term *= x / k as f64;
            if term.is_nan() || term <= 0.5 * f64::EPSILON * sum || k > j + 60 {
                break;
            }
        }
        e * sum
    } else if e == 0.0 {
        1.0
    } else {
        let mut head = 1.0;
        let mut term = 1.0;
        for k in 1..j {
            term *= x / k as f64;
            head += term;
        }
        1.0 - e * head
    }
}

/// The exact discretization of the lateral/vertical filter
/// `(1 + √3 T s)/(1 + T s)²`, realized as the cascade `y1' = (n − y1)/T`, `y2' = (y1 − y2)/T`
/// with output `√3 y1 + (1 − √3) y2`. The state is scaled by `√T` so that, with `r = h/T`,
///
/// - `Φ = e^{A h} = e^{−r} [[1, 0], [r, 1]]`,
/// - `P∞ = [[1/2, 1/4], [1/4, 1/4]]` (the solution of `A P + P Aᵀ + G Gᵀ = 0`),
/// - `Q_d = P∞ − Φ P∞ Φᵀ = [[(1 − e^{−2r})/2, (1 − e^{−2r}(1 + 2r))/4],
///   [·, (1 − e^{−2r}(1 + 2r + 2r²))/4]]`, evaluated without cancellation.
#[derive(Debug, Clone, Copy)]
struct SecondOrder {
    phi: Matrix2<f64>,
    noise_chol: Matrix2<f64>,
    stationary_chol: Matrix2<f64>,
    out: Vector2<f64>,
}

/// The stationary covariance of the scaled cascade.
const P_INF: [[f64; 2]; 2] = [[0.5, 0.25], [0.25, 0.25]];

/// Lower Cholesky factor of a symmetric 2×2 matrix, allowing a zero Schur complement (a
/// noise that is rank one to machine precision); `None` if not positive semi-definite.
fn chol2(q11: f64, q12: f64, q22: f64) -> Option<Matrix2<f64>> {
    if !(q11 > 0.0 && q12.is_finite() && q22 >= 0.0) {
        return None;
    }
    let l11 = q11.sqrt();
    let l21 = q12 / l11;
    let schur = q22 - l21 * l21;
    // Rounding may leave a tiny negative Schur complement for a nearly singular Q; more than a
    // few ulps of q22 means Q is not PSD.
    let schur = if schur < 0.0 && schur > -8.0 * f64::EPSILON * q22 {
        0.0
    } else {
        schur
    };
    if schur.is_nan() || schur < 0.0 {
        return None;
    }
    Some(Matrix2::new(l11, 0.0, l21, schur.sqrt()))
}

/// `Q_d` of the scaled cascade for `r = h/T`, as `(q11, q12, q22)`.
fn second_order_qd(r: f64) -> (f64, f64, f64) {
    let x = 2.0 * r;
    (
        0.5 * exp_tail_scaled(x, 1),
        0.25 * exp_tail_scaled(x, 2),
        0.25 * exp_tail_scaled(x, 3),
    )
}

impl SecondOrder {
    fn new(axis: usize, sigma: f64, r: f64) -> Result<SecondOrder, WindError> {
        let fail = |reason: String| WindError::Discretization {
            axis,
            ratio: r,
            reason,
        };
        if r.is_nan() || r <= 0.0 {
            return Err(fail("h·V/L is not positive".into()));
        }
        let e = (-r).libm_exp();
        let phi = Matrix2::new(e, 0.0, r * e, e);
        let (q11, q12, q22) = second_order_qd(r);
        let noise_chol = chol2(q11, q12, q22)
            .ok_or_else(|| fail(format!("Q_d = [[{q11:e}, {q12:e}], [·, {q22:e}]] not PSD")))?;
        let stationary_chol = chol2(P_INF[0][0], P_INF[0][1], P_INF[1][1])
            .ok_or_else(|| fail("P∞ not positive definite".into()))?;
        let s3 = 3f64.sqrt();
        let c = Vector2::new(s3, 1.0 - s3);
        let p = Matrix2::new(P_INF[0][0], P_INF[0][1], P_INF[1][0], P_INF[1][1]);
        let var = c.dot(&(p * c));
        let out = c * (sigma / var.sqrt());
        if !(phi.iter().all(|v| v.is_finite()) && out.iter().all(|v| v.is_finite())) {
            return Err(fail("non-finite transition or output".into()));
        }
        Ok(SecondOrder {
            phi,
            noise_chol,
            stationary_chol,
            out,
        })
    }

    fn stationary_draw(&self, rng: &mut NormalPairs) -> Vector2<f64> {
        self.stationary_chol * Vector2::new(rng.normal(), rng.normal())
    }

    fn step(&self, s: &Vector2<f64>, rng: &mut NormalPairs) -> Vector2<f64> {
        self.phi * s + self.noise_chol * Vector2::new(rng.normal(), rng.normal())
    }

    fn output(&self, s: &Vector2<f64>) -> f64 {
        self.out.dot(s)
    }
}

/// The built-in wind profiles. Cloning is cheap (the Dryden table is shared).
#[derive(Debug, Clone)]
pub enum Wind {
    /// Still air.
    None,
    /// A constant air velocity (m/s).
    Constant(Vector3<f64>),
    /// The 1-cosine gust.
    Gust(Gust),
    /// Steady wind plus Dryden turbulence.
    Dryden(Box<Dryden>),
}

impl WindField for Wind {
    fn velocity(&self, t: f64) -> Vector3<f64> {
        match self {
            Wind::None => Vector3::zeros(),
            Wind::Constant(v) => *v,
            Wind::Gust(g) => g.direction * g.speed(t),
            Wind::Dryden(d) => d.velocity(t),
        }
    }
}

/// The built-in aerodynamic force models; also the scenario file's `[aero]` table
/// (`kind = "none" | "quadratic" | "linear"`).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)]
pub enum Aero {
    /// No aerodynamic force (the paper's model).
    #[default]
    None,
    /// Quadratic drag on the relative air velocity: `F = ½ ρ C_d A |v_w − v| (v_w − v)`.
    Quadratic {
        /// Air density ρ (kg/m³, >= 0); default [`Aero::DEFAULT_RHO`].
        #[serde(default = "default_rho")]
        rho: f64,
        /// Drag area `C_d A` (m², >= 0); default [`Aero::DEFAULT_CD_A`].
        #[serde(default = "default_cd_a")]
        cd_a: f64,
    },
    /// Linear drag: `F = c (v_w − v)`.
    Linear {
        /// Coefficient `c` (N s/m, >= 0).
        coefficient: f64,
    },
}

fn default_rho() -> f64 {
    Aero::DEFAULT_RHO
}

fn default_cd_a() -> f64 {
    Aero::DEFAULT_CD_A
}

impl Aero {
    /// The default air density of `quadratic` (kg/m³, ISA sea level).
    pub const DEFAULT_RHO: f64 = 1.225;
    /// The default drag area of `quadratic` (m²).
    pub const DEFAULT_CD_A: f64 = 0.2;

    /// Checks the coefficients (finite, `>= 0`); keys relative to the `[aero]` table.
    pub fn validate(&self) -> Result<(), Invalid> {
        match *self {
            Aero::None => {}
            Aero::Quadratic { rho, cd_a } => {
                non_negative("rho", rho)?;
                non_negative("cd_a", cd_a)?;
            }
            Aero::Linear { coefficient } => {
                non_negative("coefficient", coefficient)?;
            }
        }
        Ok(())
    }
}

impl AeroForce for Aero {
    #[inline]
    fn force(&self, v_air: &Vector3<f64>, v: &Vector3<f64>) -> Vector3<f64> {
        self.lanes().force(v_air, v)
    }
}

impl Aero {
    /// This force as the generic [`AeroL`] at `f64` (its one implementation).
    #[inline]
    pub fn lanes(&self) -> AeroL<f64> {
        match *self {
            Aero::None => AeroL::None,
            Aero::Quadratic { rho, cd_a } => AeroL::Quadratic(0.5 * rho * cd_a),
            Aero::Linear { coefficient } => AeroL::Linear(coefficient),
        }
    }
}

/// The aerodynamic force over any lane type ([`crate::lanes::Lanes`]), all lanes of one kind:
/// `F = k |v_w − v| (v_w − v)` with `k = ½ ρ C_d A` per lane, or `F = c (v_w − v)`.
#[derive(Debug, Clone, Copy)]
pub enum AeroL<T> {
    /// None.
    None,
    /// Quadratic: the coefficient `½ ρ C_d A` per lane.
    Quadratic(T),
    /// Linear: the coefficient per lane.
    Linear(T),
}

impl<T: crate::lanes::Lanes> AeroL<T> {
    /// `F(v_air, v)` ([`crate::wind::Aero`]'s formulas).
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

/// The scenario file's `[wind]` table (`kind = "none" | "constant" | "gust" | "dryden"`).
#[serde_with::skip_serializing_none]
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)]
pub enum WindConfig {
    /// Still air.
    #[default]
    None,
    /// Constant air velocity.
    Constant {
        /// `[vx, vy, vz]` (m/s, inertial, finite).
        #[serde(deserialize_with = "crate::validate::named3::velocity")]
        velocity: [f64; 3],
    },
    /// The 1-cosine gust ([`Gust`]).
    Gust {
        /// Start of the rise (s, >= 0).
        onset: f64,
        /// Rise duration (s, > 0).
        rise_time: f64,
        /// Duration at the peak (s, >= 0).
        hold_time: f64,
        /// Fall duration (s, > 0).
        fall_time: f64,
        /// Peak speed (m/s, finite).
        peak: f64,
        /// Direction, any finite non-zero vector (normalized by [`unit_direction`]).
        #[serde(deserialize_with = "crate::validate::named3::direction")]
        direction: [f64; 3],
    },
    /// Steady wind plus Dryden turbulence ([`Dryden`]).
    Dryden {
        /// Steady wind (m/s, inertial); default zero.
        #[serde(default, deserialize_with = "crate::validate::named3::mean")]
        mean: [f64; 3],
        /// RMS `σ_u, σ_v, σ_w` (m/s, >= 0): longitudinal, lateral, vertical.
        #[serde(deserialize_with = "crate::validate::named3::sigma")]
        sigma: [f64; 3],
        /// Scale lengths `L_u, L_v, L_w` (m, > 0), in the convention of `spec`.
        #[serde(deserialize_with = "crate::validate::named3::length_scale")]
        length_scale: [f64; 3],
        /// Reference airspeed `V` for the time scale (m/s, > 0).
        airspeed: f64,
        /// Grid step of the generated turbulence (s, > 0); default: the simulation's `dt`.
        sample_time: Option<f64>,
        /// The form of the spectra; default [`DrydenSpec::MilF8785c`].
        #[serde(default)]
        spec: DrydenSpec,
    },
}

impl WindConfig {
    /// Checks the table for a run of `duration` (s) at step `dt` (s); keys relative to the
    /// table (`peak`, `direction`, `sigma[1]`). For Dryden this includes the table size
    /// ([`MAX_DRYDEN_SAMPLES`]) and the discretization of every axis.
    pub fn validate(&self, duration: f64, dt: f64) -> Result<(), Invalid> {
        match self {
            WindConfig::None => {}
            WindConfig::Constant { velocity } => {
                finite3("velocity", velocity)?;
            }
            WindConfig::Gust { .. } => {
                self.checked_gust()?;
            }
            WindConfig::Dryden { .. } => {
                let (p, spec) = self.dryden_params(dt, 0)?;
                finite3("mean", &[p.mean[0], p.mean[1], p.mean[2]])?;
                for i in 0..3 {
                    non_negative(&format!("sigma[{i}]"), p.sigma[i])?;
                    positive(&format!("length_scale[{i}]"), p.length_scale[i])?;
                }
                positive("airspeed", p.airspeed)?;
                check_sample_count(duration, p.sample_time)?;
                for axis in 0..3 {
                    let r =
                        p.sample_time / spec.time_constant(axis, p.length_scale[axis], p.airspeed);
                    let ok = if axis == 0 {
                        FirstOrder::new(p.sigma[0], r).map(|_| ())
                    } else {
                        SecondOrder::new(axis, p.sigma[axis], r).map(|_| ())
                    };
                    if let Err(e) = ok {
                        return Err(Invalid::new("sample_time", p.sample_time, e.to_string()));
                    }
                }
            }
        }
        Ok(())
    }

    /// The Dryden parameters and form of a `dryden` table (`sample_time` defaulted to `dt`).
    fn dryden_params(&self, dt: f64, seed: u64) -> Result<(DrydenParams, DrydenSpec), Invalid> {
        match self {
            WindConfig::Dryden {
                mean,
                sigma,
                length_scale,
                airspeed,
                sample_time,
                spec,
            } => {
                let h = positive("sample_time", sample_time.unwrap_or(dt))?;
                Ok((
                    DrydenParams {
                        mean: Vector3::from(*mean),
                        sigma: Vector3::from(*sigma),
                        length_scale: Vector3::from(*length_scale),
                        airspeed: *airspeed,
                        sample_time: h,
                        seed,
                    },
                    *spec,
                ))
            }
            _ => Err(Invalid::new("kind", "not dryden", "dryden")),
        }
    }

    /// Builds the wind field for a run of `duration` (s) at step `dt` (s), Dryden turbulence
    /// drawn from `seed`. Validates first; build once per scenario and clone the result.
    pub fn build(&self, duration: f64, dt: f64, seed: u64) -> Result<Wind, WindError> {
        self.validate(duration, dt)?;
        Ok(match self {
            WindConfig::None => Wind::None,
            WindConfig::Constant { velocity } => Wind::Constant(Vector3::from(*velocity)),
            WindConfig::Gust { .. } => match self.checked_gust()? {
                Some(gust) => Wind::Gust(gust),
                None => unreachable!("a gust table has a gust"),
            },
            WindConfig::Dryden { .. } => {
                let (p, spec) = self.dryden_params(dt, seed)?;
                Wind::Dryden(Box::new(Dryden::generate(&p, spec, duration)?))
            }
        })
    }

    /// The [`Gust`] of a `gust` table, checked (keys relative to the table); `None` for the
    /// other kinds.
    fn checked_gust(&self) -> Result<Option<Gust>, Invalid> {
        let WindConfig::Gust {
            onset,
            rise_time,
            hold_time,
            fall_time,
            peak,
            direction,
        } = self
        else {
            return Ok(None);
        };
        non_negative("onset", *onset)?;
        positive("rise_time", *rise_time)?;
        non_negative("hold_time", *hold_time)?;
        positive("fall_time", *fall_time)?;
        finite("peak", *peak)?;
        finite3("direction", direction)?;
        let direction = unit_direction(direction).ok_or_else(|| {
            Invalid::new("direction", format!("{direction:?}"), "a non-zero vector")
        })?;
        Ok(Some(Gust {
            onset: *onset,
            rise_time: *rise_time,
            hold_time: *hold_time,
            fall_time: *fall_time,
            peak: *peak,
            direction,
        }))
    }

    /// The gust window `(onset, end)` (s) if this is a gust.
    pub fn gust_window(&self) -> Option<(f64, f64)> {
        match self {
            WindConfig::Gust {
                onset,
                rise_time,
                hold_time,
                fall_time,
                ..
            } => Some((*onset, onset + rise_time + hold_time + fall_time)),
            _ => None,
        }
    }
}

/// Low-altitude scale lengths (`docs/model.md` §7.2) for height `h_ft` (ft above ground,
/// clamped to `[10, 1000]`), returned in feet as `[L_u, L_v, L_w]` in the convention of `spec`:
/// MIL-F-8785C `L_w = h`, `L_u = L_v = h / (0.177 + 0.000823 h)^1.2`; MIL-HDBK-1797 quotes
/// `2L_w = h`, `L_u = 2L_v = h / (0.177 + 0.000823 h)^1.2`.
pub fn low_altitude_scale_lengths_ft(h_ft: f64, spec: DrydenSpec) -> [f64; 3] {
    let h = h_ft.clamp(10.0, 1000.0);
    let l_u = h / (0.177 + 0.000823 * h).libm_powf(1.2);
    match spec {
        DrydenSpec::MilF8785c => [l_u, l_u, h],
        DrydenSpec::MilHdbk1797 => [l_u, 0.5 * l_u, 0.5 * h],
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Matrix4;

    /// `Q_d` by Van Loan's method with the matrix exponential (independent of the closed
    /// form), in the same √T-scaled coordinates (T = 1, h = r).
    fn van_loan(r: f64) -> (Matrix2<f64>, Matrix2<f64>) {
        let a = Matrix2::new(-1.0, 0.0, 1.0, -1.0);
        let g = Vector2::new(1.0, 0.0);
        let mut vl = Matrix4::<f64>::zeros();
        vl.fixed_view_mut::<2, 2>(0, 0).copy_from(&(-a));
        vl.fixed_view_mut::<2, 2>(0, 2)
            .copy_from(&(g * g.transpose()));
        vl.fixed_view_mut::<2, 2>(2, 2).copy_from(&a.transpose());
        let e = Matrix4::from_column_slice(
            crate::linalg::dense::expm(&nalgebra::DMatrix::from_column_slice(
                4,
                4,
                (vl * r).as_slice(),
            ))
            .as_slice(),
        );
        let phi = e.fixed_view::<2, 2>(2, 2).transpose();
        let qd = phi * e.fixed_view::<2, 2>(0, 2);
        (phi, (qd + qd.transpose()) * 0.5)
    }

    #[test]
    fn closed_form_matches_van_loan_and_lyapunov() {
        let p = Matrix2::new(0.5, 0.25, 0.25, 0.25);
        let a = Matrix2::new(-1.0, 0.0, 1.0, -1.0);
        // P∞ solves A P + P Aᵀ + G Gᵀ = 0.
        let lyap = a * p + p * a.transpose() + Matrix2::new(1.0, 0.0, 0.0, 0.0);
        assert!(lyap.amax() < 1e-15);
        for r in [0.01, 0.1, 0.5, 1.0, 3.0] {
            let (phi_ref, q_ref) = van_loan(r);
            let f = SecondOrder::new(1, 1.0, r).unwrap();
            assert!((f.phi - phi_ref).amax() < 1e-13, "r {r}");
            let (q11, q12, q22) = second_order_qd(r);
            let q = Matrix2::new(q11, q12, q12, q22);
            assert!(
                (q - q_ref).amax() < 1e-12 * q_ref.amax().max(1e-3),
                "r {r}: {q} vs {q_ref}"
            );
            // And Q_d = P∞ − Φ P∞ Φᵀ directly (fine at these r).
            let direct = p - phi_ref * p * phi_ref.transpose();
            assert!((q - direct).amax() < 1e-13, "r {r}");
        }
    }

    #[test]
    fn small_ratio_keeps_relative_accuracy() {
        // Leading terms: q11 ≈ r, q12 ≈ r²/2, q22 ≈ r³/3 for r → 0.
        for r in [1e-4, 1e-8, 1e-12] {
            let (q11, q12, q22) = second_order_qd(r);
            assert!((q11 / r - 1.0).abs() < 2.0 * r, "r {r}");
            assert!((q12 / (r * r / 2.0) - 1.0).abs() < 4.0 * r, "r {r}");
            assert!((q22 / (r * r * r / 3.0) - 1.0).abs() < 4.0 * r, "r {r}");
            assert!(chol2(q11, q12, q22).is_some());
        }
        // Large r: Q_d → P∞ without overflow.
        let (q11, q12, q22) = second_order_qd(1e6);
        assert_eq!((q11, q12, q22), (0.5, 0.25, 0.25));
    }

    #[test]
    fn output_variance_is_sigma_squared() {
        let f = SecondOrder::new(1, 2.0, 0.3).unwrap();
        let p = Matrix2::new(0.5, 0.25, 0.25, 0.25);
        assert!((f.out.dot(&(p * f.out)) - 4.0).abs() < 1e-14);
        let s = f.stationary_chol;
        assert!((s * s.transpose() - p).amax() < 1e-15);
    }
}
