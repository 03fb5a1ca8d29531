//! Wind profiles and aerodynamic force models (SPEC §4).
//!
//! A [`WindField`] gives the air velocity (m/s, inertial) at a time; an [`AeroForce`] turns the
//! air velocity relative to the vehicle into a force (N). Both are small traits so a user can
//! plug in their own; [`Wind`] and [`Aero`] are the built-in, scenario-file-configurable ones.

use nalgebra::{Matrix2, Matrix4, Vector2, Vector3};
use std::f64::consts::PI;

/// Air velocity as a function of time.
pub trait WindField: Send + Sync {
    /// Air velocity (m/s, inertial axes) at time `t` (s).
    fn velocity(&self, t: f64) -> Vector3<f64>;
}

/// Force on the vehicle from the air velocity and the vehicle's velocity.
pub trait AeroForce: Send + Sync {
    /// Force (N, inertial) for air velocity `v_air` and vehicle velocity `v` (m/s).
    fn force(&self, v_air: &Vector3<f64>, v: &Vector3<f64>) -> Vector3<f64>;
}

/// The 1-cosine gust of SPEC §4: zero until `onset`, a 1-cosine rise to `peak` over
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
    /// Unit direction of the air velocity (normalized on construction).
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
            0.5 * self.peak * (1.0 - (PI * (t - self.onset) / self.rise_time).cos())
        } else if t <= t2 {
            self.peak
        } else {
            0.5 * self.peak * (1.0 + (PI * (t - t2) / self.fall_time).cos())
        }
    }
}

/// Dryden turbulence (MIL-HDBK-1797 forms) on top of a steady wind, seeded and reproducible.
///
/// Frozen turbulence at reference airspeed `V`: the x component has the longitudinal form
/// `H_u(s) = σ_u √(2L_u/(πV)) / (1 + (L_u/V) s)`, the y and z components the lateral/vertical
/// form `H(s) = σ √(L/(πV)) (1 + √3 (L/V) s) / (1 + (L/V) s)²`. Each is discretized exactly on
/// the grid `sample_time` (zero-order-hold white noise, Van Loan), started in its stationary
/// distribution, and interpolated linearly between grid points so the field is a deterministic
/// function of time (the RK4 stages evaluate it between samples).
#[derive(Debug, Clone)]
pub struct Dryden {
    mean: Vector3<f64>,
    sample_time: f64,
    samples: Vec<Vector3<f64>>,
}

/// xoshiro256** seeded by SplitMix64: a small, fully specified generator so a seed gives the
/// same sequence on every platform and version.
#[derive(Debug, Clone)]
pub struct Rng {
    s: [u64; 4],
}

impl Rng {
    /// A generator from a 64-bit seed.
    pub fn new(seed: u64) -> Rng {
        let mut sm = seed;
        let mut next = || {
            sm = sm.wrapping_add(0x9E37_79B9_7F4A_7C15);
            let mut z = sm;
            z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
            z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
            z ^ (z >> 31)
        };
        Rng {
            s: [next(), next(), next(), next()],
        }
    }

    /// The next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        let result = self.s[1].wrapping_mul(5).rotate_left(7).wrapping_mul(9);
        let t = self.s[1] << 17;
        self.s[2] ^= self.s[0];
        self.s[3] ^= self.s[1];
        self.s[1] ^= self.s[2];
        self.s[0] ^= self.s[3];
        self.s[2] ^= t;
        self.s[3] = self.s[3].rotate_left(45);
        result
    }

    /// Uniform on (0, 1).
    pub fn uniform(&mut self) -> f64 {
        ((self.next_u64() >> 11) as f64 + 0.5) / (1u64 << 53) as f64
    }

    /// Standard normal (Box-Muller, one value per call).
    pub fn normal(&mut self) -> f64 {
        let u1 = self.uniform();
        let u2 = self.uniform();
        (-2.0 * u1.ln()).sqrt() * (2.0 * PI * u2).cos()
    }
}

/// Parameters of [`Dryden`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DrydenParams {
    /// Steady wind (m/s).
    pub mean: Vector3<f64>,
    /// RMS intensities `σ_x, σ_y, σ_z` (m/s, >= 0).
    pub sigma: Vector3<f64>,
    /// Scale lengths `L_x, L_y, L_z` (m, > 0).
    pub length_scale: Vector3<f64>,
    /// Reference airspeed `V` for the frozen-turbulence time scale (m/s, > 0).
    pub airspeed: f64,
    /// Grid step of the generated sequence (s, > 0).
    pub sample_time: f64,
    /// Seed.
    pub seed: u64,
}

impl Dryden {
    /// Generates the turbulence on `[0, duration]`.
    pub fn new(p: &DrydenParams, duration: f64) -> Dryden {
        let n = (duration / p.sample_time).ceil() as usize + 2;
        let mut rng = Rng::new(p.seed);
        let h = p.sample_time;
        // x: first order, exact AR(1) with stationary variance σ².
        let tx = p.length_scale[0] / p.airspeed;
        let ax = (-h / tx).exp();
        let bx = p.sigma[0] * (1.0 - ax * ax).sqrt();
        let mut ux = p.sigma[0] * rng.normal();
        // y, z: second order cascade y1' = (w − y1)/T, y2' = (y1 − y2)/T,
        // out = K ((1 − √3) y2 + √3 y1): the transfer (1 + √3 T s)/(1 + T s)².
        let lat = [1usize, 2]
            .map(|axis| SecondOrder::new(p.sigma[axis], p.length_scale[axis] / p.airspeed, h));
        let mut states = lat.map(|f| f.stationary_draw(&mut rng));
        let mut samples = Vec::with_capacity(n);
        for _ in 0..n {
            samples.push(Vector3::new(
                ux,
                lat[0].output(&states[0]),
                lat[1].output(&states[1]),
            ));
            ux = ax * ux + bx * rng.normal();
            for (f, s) in lat.iter().zip(states.iter_mut()) {
                *s = f.step(s, &mut rng);
            }
        }
        Dryden {
            mean: p.mean,
            sample_time: h,
            samples,
        }
    }

    /// The generated turbulence samples (without the mean), on the grid `k * sample_time`.
    pub fn samples(&self) -> &[Vector3<f64>] {
        &self.samples
    }
}

impl WindField for Dryden {
    fn velocity(&self, t: f64) -> Vector3<f64> {
        let s = (t / self.sample_time).max(0.0);
        let i = s.floor() as usize;
        let last = self.samples.len().saturating_sub(1);
        if i >= last {
            return self.mean
                + self
                    .samples
                    .get(last)
                    .copied()
                    .unwrap_or_else(Vector3::zeros);
        }
        let f = s - i as f64;
        self.mean + self.samples[i] * (1.0 - f) + self.samples[i + 1] * f
    }
}

/// The exact discretization of the second-order Dryden cascade.
#[derive(Debug, Clone, Copy)]
struct SecondOrder {
    phi: Matrix2<f64>,
    noise_chol: Matrix2<f64>,
    stationary_chol: Matrix2<f64>,
    out: Vector2<f64>,
}

impl SecondOrder {
    fn new(sigma: f64, t: f64, h: f64) -> SecondOrder {
        let a = Matrix2::new(-1.0 / t, 0.0, 1.0 / t, -1.0 / t);
        let g = Vector2::new(1.0 / t, 0.0);
        // Van Loan: exp([[−A, G Gᵀ], [0, Aᵀ]] h) = [[·, Φ⁻¹ Qd], [0, Φᵀ]].
        let mut vl = Matrix4::<f64>::zeros();
        vl.fixed_view_mut::<2, 2>(0, 0).copy_from(&(-a));
        vl.fixed_view_mut::<2, 2>(0, 2)
            .copy_from(&(g * g.transpose()));
        vl.fixed_view_mut::<2, 2>(2, 2).copy_from(&a.transpose());
        let e = (vl * h).exp();
        let phi = e.fixed_view::<2, 2>(2, 2).transpose();
        let qd = phi * e.fixed_view::<2, 2>(0, 2);
        let qd = (qd + qd.transpose()) * 0.5;
        // Stationary covariance of the continuous system: A P + P Aᵀ + G Gᵀ = 0 (closed form).
        // For this cascade: P11 = 1/(2T), P12 = 1/(4T), P22 = 1/(4T).
        let p = Matrix2::new(0.5 / t, 0.25 / t, 0.25 / t, 0.25 / t);
        let s3 = 3f64.sqrt();
        let c = Vector2::new(s3, 1.0 - s3);
        let var = c.dot(&(p * c));
        let k = sigma / var.sqrt();
        let chol = |m: Matrix2<f64>| m.cholesky().map(|c| c.l()).unwrap_or_else(Matrix2::zeros);
        SecondOrder {
            phi,
            noise_chol: chol(qd),
            stationary_chol: chol(p),
            out: c * k,
        }
    }

    fn stationary_draw(&self, rng: &mut Rng) -> Vector2<f64> {
        self.stationary_chol * Vector2::new(rng.normal(), rng.normal())
    }

    fn step(&self, s: &Vector2<f64>, rng: &mut Rng) -> Vector2<f64> {
        self.phi * s + self.noise_chol * Vector2::new(rng.normal(), rng.normal())
    }

    fn output(&self, s: &Vector2<f64>) -> f64 {
        self.out.dot(s)
    }
}

/// The built-in wind profiles.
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

/// The built-in aerodynamic force models.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Aero {
    /// No aerodynamic force (the paper's model).
    None,
    /// Quadratic drag on the relative air velocity: `F = ½ ρ C_d A |v_w − v| (v_w − v)`.
    Quadratic {
        /// Air density ρ (kg/m³).
        rho: f64,
        /// Drag area `C_d A` (m²).
        cd_a: f64,
    },
    /// Linear drag: `F = c (v_w − v)`.
    Linear {
        /// Coefficient `c` (N s/m).
        coefficient: f64,
    },
}

impl AeroForce for Aero {
    fn force(&self, v_air: &Vector3<f64>, v: &Vector3<f64>) -> Vector3<f64> {
        match *self {
            Aero::None => Vector3::zeros(),
            Aero::Quadratic { rho, cd_a } => {
                let rel = v_air - v;
                rel * (0.5 * rho * cd_a * rel.norm())
            }
            Aero::Linear { coefficient } => (v_air - v) * coefficient,
        }
    }
}
