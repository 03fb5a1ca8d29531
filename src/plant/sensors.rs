//! Sensors: white noise, constant biases and a delay on the controller's Euler state
//! (`docs/model.md` §8.5).
//!
//! Called once per control sample `k` with the true state `x_k`, [`Sensors::measure`] returns
//!
//! ```text
//! y_k = x_{k−d} + b + σ ∘ n_k,   n_k ~ N(0, I₁₂) independent across k
//! ```
//!
//! with `d` the delay in control periods (`x_{k−d} = x_0` while `k < d`), `b` the biases and
//! `σ` the standard deviations, both in state order `[x, y, z, ψ, θ, φ, ẋ, ẏ, ż, ψ̇, θ̇, φ̇]`. All
//! twelve normals are drawn every call, so changing one `σ` leaves the others' noise unchanged.
//! Angles are not wrapped after the noise is added.

use crate::model::State;
use crate::rng::Rng;
use crate::validate::{Invalid, finite, non_negative};
use serde::{Deserialize, Serialize};

/// The stream id mixed into `simulation.seed` for the sensor noise (ASCII "SENSORS\0"), so the
/// sensor noise is independent of the wind turbulence drawn from the same seed.
pub const SENSOR_STREAM: u64 = 0x5345_4E53_4F52_5300;

/// The `[sensors]` table. Every entry defaults to zero (perfect, undelayed measurement).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SensorConfig {
    /// White-noise standard deviation of `[x, y, z]` (m, ≥ 0).
    #[serde(deserialize_with = "crate::validate::exact")]
    pub position_noise: [f64; 3],
    /// White-noise standard deviation of `[ẋ, ẏ, ż]` (m/s, ≥ 0).
    #[serde(deserialize_with = "crate::validate::exact")]
    pub velocity_noise: [f64; 3],
    /// White-noise standard deviation of `[ψ, θ, φ]` (rad, ≥ 0).
    #[serde(deserialize_with = "crate::validate::exact")]
    pub attitude_noise: [f64; 3],
    /// White-noise standard deviation of `[ψ̇, θ̇, φ̇]` (rad/s, ≥ 0).
    #[serde(deserialize_with = "crate::validate::exact")]
    pub rate_noise: [f64; 3],
    /// Constant bias of `[x, y, z]` (m).
    #[serde(deserialize_with = "crate::validate::exact")]
    pub position_bias: [f64; 3],
    /// Constant bias of `[ẋ, ẏ, ż]` (m/s).
    #[serde(deserialize_with = "crate::validate::exact")]
    pub velocity_bias: [f64; 3],
    /// Constant bias of `[ψ, θ, φ]` (rad).
    #[serde(deserialize_with = "crate::validate::exact")]
    pub attitude_bias: [f64; 3],
    /// Constant bias of `[ψ̇, θ̇, φ̇]` (rad/s).
    #[serde(deserialize_with = "crate::validate::exact")]
    pub rate_bias: [f64; 3],
    /// Delay, in whole control periods.
    pub delay_periods: usize,
}

/// The largest delay accepted (control periods).
pub const MAX_DELAY_PERIODS: usize = 100_000;

impl SensorConfig {
    /// `σ` in state order.
    pub fn sigma(&self) -> State {
        join(
            &self.position_noise,
            &self.attitude_noise,
            &self.velocity_noise,
            &self.rate_noise,
        )
    }

    /// `b` in state order.
    pub fn bias(&self) -> State {
        join(
            &self.position_bias,
            &self.attitude_bias,
            &self.velocity_bias,
            &self.rate_bias,
        )
    }

    /// Checks every key (relative to `[sensors]`): noise entries finite and `≥ 0`, biases
    /// finite, `delay_periods ≤ 100000`.
    pub fn validate(&self) -> Result<(), Invalid> {
        for (key, v) in [
            ("position_noise", &self.position_noise),
            ("velocity_noise", &self.velocity_noise),
            ("attitude_noise", &self.attitude_noise),
            ("rate_noise", &self.rate_noise),
        ] {
            for (i, x) in v.iter().enumerate() {
                non_negative(&format!("{key}[{i}]"), *x)?;
            }
        }
        for (key, v) in [
            ("position_bias", &self.position_bias),
            ("velocity_bias", &self.velocity_bias),
            ("attitude_bias", &self.attitude_bias),
            ("rate_bias", &self.rate_bias),
        ] {
            for (i, x) in v.iter().enumerate() {
                finite(&format!("{key}[{i}]"), *x)?;
            }
        }
        if self.delay_periods > MAX_DELAY_PERIODS {
            return Err(Invalid::new(
                "delay_periods",
                self.delay_periods,
                format!("at most {MAX_DELAY_PERIODS}"),
            ));
        }
        Ok(())
    }
}

fn join(p: &[f64; 3], a: &[f64; 3], v: &[f64; 3], r: &[f64; 3]) -> State {
    let mut s = State::zeros();
    for i in 0..3 {
        s[i] = p[i];
        s[3 + i] = a[i];
        s[6 + i] = v[i];
        s[9 + i] = r[i];
    }
    s
}

/// The seed of stream `stream` of a run seeded with `seed`:
/// `splitmix64(seed ^ splitmix64(stream))`.
pub fn stream_seed(seed: u64, stream: u64) -> u64 {
    use crate::rng::splitmix64;
    splitmix64(seed ^ splitmix64(stream))
}

/// The measurement of one run: noise generator, biases and the delay line (allocated once).
#[derive(Debug, Clone)]
pub struct Sensors {
    sigma: State,
    bias: State,
    ring: Vec<State>,
    count: usize,
    rng: Rng,
}

impl Sensors {
    /// Sensors from a validated table and the run's seed (`simulation.seed`), mixed with
    /// [`SENSOR_STREAM`] by [`stream_seed`]. Fails on an invalid table.
    pub fn new(cfg: &SensorConfig, seed: u64) -> Result<Sensors, Invalid> {
        cfg.validate()?;
        Ok(Sensors {
            sigma: cfg.sigma(),
            bias: cfg.bias(),
            ring: vec![State::zeros(); cfg.delay_periods + 1],
            count: 0,
            rng: Rng::new(stream_seed(seed, SENSOR_STREAM)),
        })
    }

    /// The delay `d` (control periods).
    pub fn delay_periods(&self) -> usize {
        self.ring.len() - 1
    }

    /// The measurement `y_k = x_{k−d} + b + σ ∘ n_k` of the `k`-th call (module docs). No
    /// allocation.
    pub fn measure(&mut self, true_state: &State) -> State {
        let n = self.ring.len();
        if self.count == 0 {
            self.ring.fill(*true_state);
        }
        let slot = self.count % n;
        self.ring[slot] = *true_state;
        // x_{k−d} sits in the slot written d calls ago: (k − d) mod (d + 1) = (k + 1) mod (d + 1).
        let delayed = self.ring[(self.count + 1) % n];
        self.count += 1;
        let mut y = delayed + self.bias;
        for i in 0..12 {
            y[i] += self.sigma[i] * self.rng.normal();
        }
        y
    }
}
