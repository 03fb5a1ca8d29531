//! `[analysis.roa]`: the settings of the sampled region of attraction (docs/robustness.md).

use crate::validate::{Invalid, positive};
use serde::{Deserialize, Serialize};

/// The most flights the sampler may plan per controller (shells × samples per shell).
pub const MAX_SAMPLES: u64 = 10_000_000;

/// `[analysis.roa]` as written (every key optional; [`Roa::default`] holds the
/// defaults).
#[serde_with::skip_serializing_none]
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RoaConfig {
    /// Width of a tilt shell (deg).
    pub shell_width_deg: Option<f64>,
    /// The largest initial tilt sampled (deg, at most 180).
    pub max_tilt_deg: Option<f64>,
    /// Flights per shell and controller.
    pub samples_per_shell: Option<u64>,
    /// The largest initial speed (m/s), in a uniformly random direction.
    pub max_speed: Option<f64>,
    /// The largest initial body rate `|ω|` (deg/s), about a uniformly random axis.
    pub max_body_rate_dps: Option<f64>,
    /// The largest initial distance from the set-point (m), in a uniformly random direction.
    pub max_position_offset: Option<f64>,
    /// How long each sample is flown (s).
    pub duration: Option<f64>,
    /// Settled: distance from the set-point at the end at most this (m).
    pub settle_position: Option<f64>,
    /// Settled: tilt at the end at most this (deg).
    pub settle_tilt_deg: Option<f64>,
    /// Settled: speed at the end at most this (m/s).
    pub settle_speed: Option<f64>,
    /// States sampled for the `V̇ < 0` check of each controller with a Lyapunov function.
    pub lyapunov_samples: Option<u64>,
    /// Seed of the sampler (default: `[simulation] seed`).
    pub seed: Option<u64>,
}

/// The validated `[analysis.roa]` settings (angles in rad).
#[derive(Debug, Clone, PartialEq)]
pub struct Roa {
    /// Width of a tilt shell (rad).
    pub shell_width: f64,
    /// The largest initial tilt (rad).
    pub max_tilt: f64,
    /// Flights per shell and controller.
    pub samples_per_shell: u64,
    /// The largest initial speed (m/s).
    pub max_speed: f64,
    /// The largest initial body rate (rad/s).
    pub max_body_rate: f64,
    /// The largest initial distance from the set-point (m).
    pub max_position_offset: f64,
    /// Flight duration (s).
    pub duration: f64,
    /// Settle tolerance on the distance (m).
    pub settle_position: f64,
    /// Settle tolerance on the tilt (rad).
    pub settle_tilt: f64,
    /// Settle tolerance on the speed (m/s).
    pub settle_speed: f64,
    /// States of the `V̇` check.
    pub lyapunov_samples: u64,
    /// The sampler's seed (`None`: the scenario's).
    pub seed: Option<u64>,
}

impl Default for Roa {
    /// The defaults: 15° shells up to 180°, 150 flights each, up to 2 m/s and 60 °/s, no
    /// position offset, 60 s flights, settled within 0.25 m, 5° and 0.25 m/s, 20,000 `V̇`
    /// states.
    fn default() -> Roa {
        Roa {
            shell_width: 15f64.to_radians(),
            max_tilt: std::f64::consts::PI,
            samples_per_shell: 150,
            max_speed: 2.0,
            max_body_rate: 60f64.to_radians(),
            max_position_offset: 0.0,
            duration: 60.0,
            settle_position: 0.25,
            settle_tilt: 5f64.to_radians(),
            settle_speed: 0.25,
            lyapunov_samples: 20_000,
            seed: None,
        }
    }
}

impl Roa {
    /// The number of tilt shells (the last may be narrower).
    pub fn shells(&self) -> u64 {
        let n = (self.max_tilt / self.shell_width - 1e-9).ceil();
        (n as u64).max(1)
    }

    /// Flights per controller.
    pub fn samples(&self) -> u64 {
        self.shells().saturating_mul(self.samples_per_shell)
    }
}

fn non_negative(key: &str, v: f64) -> Result<f64, Invalid> {
    crate::validate::non_negative(key, v)
}

fn count(key: &str, v: u64, max: u64) -> Result<u64, Invalid> {
    if (1..=max).contains(&v) {
        Ok(v)
    } else {
        Err(Invalid::new(
            key,
            v,
            format!("a whole number from 1 to {max}"),
        ))
    }
}

impl RoaConfig {
    /// The validated settings; keys relative to `[analysis.roa]`.
    pub fn validate(&self) -> Result<Roa, Invalid> {
        let d = Roa::default();
        let deg = |key: &str, v: Option<f64>, default: f64, max: f64| -> Result<f64, Invalid> {
            match v {
                None => Ok(default),
                Some(v) if v.is_finite() && v > 0.0 && v <= max => Ok(v.to_radians()),
                Some(v) => Err(Invalid::new(
                    key,
                    v,
                    format!("an angle in degrees above 0 and at most {max}"),
                )),
            }
        };
        let pos =
            |key: &str, v: Option<f64>, default: f64| v.map_or(Ok(default), |v| positive(key, v));
        let nonneg = |key: &str, v: Option<f64>, default: f64| {
            v.map_or(Ok(default), |v| non_negative(key, v))
        };
        let s = Roa {
            shell_width: deg(
                "shell_width_deg",
                self.shell_width_deg,
                d.shell_width,
                180.0,
            )?,
            max_tilt: deg("max_tilt_deg", self.max_tilt_deg, d.max_tilt, 180.0)?,
            samples_per_shell: self
                .samples_per_shell
                .map_or(Ok(d.samples_per_shell), |v| {
                    count("samples_per_shell", v, MAX_SAMPLES)
                })?,
            max_speed: nonneg("max_speed", self.max_speed, d.max_speed)?,
            max_body_rate: nonneg(
                "max_body_rate_dps",
                self.max_body_rate_dps,
                d.max_body_rate.to_degrees(),
            )?
            .to_radians(),
            max_position_offset: nonneg(
                "max_position_offset",
                self.max_position_offset,
                d.max_position_offset,
            )?,
            duration: pos("duration", self.duration, d.duration)?,
            settle_position: pos("settle_position", self.settle_position, d.settle_position)?,
            settle_tilt: deg(
                "settle_tilt_deg",
                self.settle_tilt_deg,
                d.settle_tilt,
                180.0,
            )?,
            settle_speed: pos("settle_speed", self.settle_speed, d.settle_speed)?,
            lyapunov_samples: self.lyapunov_samples.map_or(Ok(d.lyapunov_samples), |v| {
                count("lyapunov_samples", v, MAX_SAMPLES)
            })?,
            seed: self.seed,
        };
        if s.shell_width > s.max_tilt {
            return Err(Invalid::new(
                "shell_width_deg",
                s.shell_width.to_degrees(),
                format!(
                    "at most max_tilt_deg ({})",
                    crate::validate::g4(s.max_tilt.to_degrees())
                ),
            ));
        }
        if s.samples() > MAX_SAMPLES {
            return Err(Invalid::new(
                "samples_per_shell",
                s.samples_per_shell,
                format!(
                    "at most {MAX_SAMPLES} flights per controller in all: {} shells of {} is {}",
                    s.shells(),
                    s.samples_per_shell,
                    s.samples()
                ),
            ));
        }
        Ok(s)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_and_bad_values() {
        assert_eq!(RoaConfig::default().validate().unwrap(), Roa::default());
        assert_eq!(Roa::default().shells(), 12);
        let c: RoaConfig = toml::from_str("shell_width_deg = 10\nmax_tilt_deg = 95").unwrap();
        assert_eq!(c.validate().unwrap().shells(), 10);
        for (text, key) in [
            ("shell_width_deg = 0", "shell_width_deg"),
            ("max_tilt_deg = 181", "max_tilt_deg"),
            ("samples_per_shell = 0", "samples_per_shell"),
            ("max_speed = -1", "max_speed"),
            ("duration = 0", "duration"),
            ("shell_width_deg = 30\nmax_tilt_deg = 20", "shell_width_deg"),
            ("samples_per_shell = 9000000", "samples_per_shell"),
        ] {
            let c: RoaConfig = toml::from_str(text).unwrap();
            assert_eq!(c.validate().unwrap_err().key, key, "{text}");
        }
        assert!(toml::from_str::<RoaConfig>("samples = 3").is_err());
    }
}
