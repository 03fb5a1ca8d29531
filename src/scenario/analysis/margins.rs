//! `[analysis.margins]`: the settings of stability margins (docs/robustness.md, "Margins").
//!
//! ```toml
//! [analysis.margins]
//! times = [0.0]                   # linearization times along the reference (s)
//! frequency_range = [1e-4, 1e4]   # rad/s; a sampled loop stops at the Nyquist frequency
//! points_per_decade = 100         # the log-spaced frequency grid
//! sampling = "auto"               # "auto", "continuous" or "zoh"
//! ```

use crate::validate::Invalid;
use serde::{Deserialize, Serialize};

/// The default linearization times (s): the reference at the start.
pub const DEFAULT_TIMES: [f64; 1] = [0.0];
/// The default frequency range (rad/s).
pub const DEFAULT_FREQUENCY_RANGE: [f64; 2] = [1e-4, 1e4];
/// The default density of the log-spaced frequency grid.
pub const DEFAULT_POINTS_PER_DECADE: u32 = 100;
/// The allowed densities of the frequency grid.
pub const POINTS_PER_DECADE_RANGE: (u32, u32) = (10, 10_000);
/// The most linearization times one scenario may list.
pub const MAX_TIMES: usize = 1000;
/// The most frequency points of a grid (`points_per_decade` × decades).
pub const MAX_FREQUENCIES: u64 = 1_000_000;

/// How the loop is modelled in time (`sampling`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Sampling {
    /// Continuous time for the design-model plant; the zero-order hold at `control_period`
    /// for the rigid body.
    #[default]
    Auto,
    /// The continuous-time loop (the control period's hold left out).
    Continuous,
    /// The discrete-time loop: the plant's exact zero-order-hold discretization at
    /// `simulation.control_period`, the law sampled.
    Zoh,
}

impl Sampling {
    /// The name in scenario files.
    pub fn name(self) -> &'static str {
        match self {
            Sampling::Auto => "auto",
            Sampling::Continuous => "continuous",
            Sampling::Zoh => "zoh",
        }
    }
}

/// `[analysis.margins]` as written (every key optional).
#[serde_with::skip_serializing_none]
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MarginsConfig {
    /// Linearization times along the reference (s, each in `[0, duration]`, increasing).
    pub times: Option<Vec<f64>>,
    /// `[lowest, highest]` frequency of the grid (rad/s).
    #[serde(deserialize_with = "crate::validate::exact_opt")]
    pub frequency_range: Option<[f64; 2]>,
    /// Grid points per decade of frequency.
    pub points_per_decade: Option<u32>,
    /// `auto`, `continuous` or `zoh`.
    pub sampling: Option<Sampling>,
}

impl MarginsConfig {
    /// The validated settings; keys relative to `[analysis.margins]`.
    pub fn validate(&self) -> Result<Margins, Invalid> {
        let times = self.times.clone().unwrap_or_else(|| DEFAULT_TIMES.to_vec());
        if times.is_empty() || times.len() > MAX_TIMES {
            return Err(Invalid::new(
                "times",
                format!("a list of {} times", times.len()),
                format!("1 to {MAX_TIMES} times (s)"),
            ));
        }
        for (i, t) in times.iter().enumerate() {
            crate::validate::non_negative(&format!("times[{i}]"), *t)?;
            if i > 0 && *t <= times[i - 1] {
                return Err(Invalid::new(
                    format!("times[{i}]"),
                    crate::validate::g4(*t),
                    format!(
                        "increasing times: more than times[{}] = {}",
                        i - 1,
                        crate::validate::g4(times[i - 1])
                    ),
                ));
            }
        }
        let [lo, hi] = self.frequency_range.unwrap_or(DEFAULT_FREQUENCY_RANGE);
        crate::validate::positive("frequency_range[0]", lo)?;
        crate::validate::positive("frequency_range[1]", hi)?;
        if hi <= lo {
            return Err(Invalid::new(
                "frequency_range[1]",
                crate::validate::g4(hi),
                format!("more than frequency_range[0] = {}", crate::validate::g4(lo)),
            ));
        }
        let ppd = self.points_per_decade.unwrap_or(DEFAULT_POINTS_PER_DECADE);
        let (pmin, pmax) = POINTS_PER_DECADE_RANGE;
        if !(pmin..=pmax).contains(&ppd) {
            return Err(Invalid::new(
                "points_per_decade",
                ppd,
                format!("an integer from {pmin} to {pmax}"),
            ));
        }
        let points = ((hi / lo).log10() * f64::from(ppd)).ceil() + 1.0;
        if !(points <= MAX_FREQUENCIES as f64) {
            return Err(Invalid::new(
                "points_per_decade",
                ppd,
                format!(
                    "a grid of at most {MAX_FREQUENCIES} frequencies over frequency_range (this one has {})",
                    crate::validate::g4(points)
                ),
            ));
        }
        Ok(Margins {
            times,
            frequency_range: [lo, hi],
            points_per_decade: ppd,
            sampling: self.sampling.unwrap_or_default(),
        })
    }
}

/// The validated `[analysis.margins]` settings.
#[derive(Debug, Clone, PartialEq)]
pub struct Margins {
    /// Linearization times (s), increasing, at least one.
    pub times: Vec<f64>,
    /// `[lowest, highest]` grid frequency (rad/s).
    pub frequency_range: [f64; 2],
    /// Grid density.
    pub points_per_decade: u32,
    /// Continuous or sampled loop.
    pub sampling: Sampling,
}

impl Default for Margins {
    fn default() -> Self {
        MarginsConfig::default()
            .validate()
            .unwrap_or_else(|_| unreachable!("the defaults are valid"))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_valid() {
        let s = Margins::default();
        assert_eq!(s.times, vec![0.0]);
        assert_eq!(s.frequency_range, DEFAULT_FREQUENCY_RANGE);
        assert_eq!(s.sampling, Sampling::Auto);
    }

    #[test]
    fn bad_keys_are_named() {
        let c = |f: fn(&mut MarginsConfig)| {
            let mut m = MarginsConfig::default();
            f(&mut m);
            m.validate().unwrap_err().key
        };
        assert_eq!(c(|m| m.times = Some(vec![])), "times");
        assert_eq!(c(|m| m.times = Some(vec![1.0, 1.0])), "times[1]");
        assert_eq!(c(|m| m.times = Some(vec![-1.0])), "times[0]");
        assert_eq!(
            c(|m| m.frequency_range = Some([1.0, 0.5])),
            "frequency_range[1]"
        );
        assert_eq!(
            c(|m| m.frequency_range = Some([0.0, 1.0])),
            "frequency_range[0]"
        );
        assert_eq!(c(|m| m.points_per_decade = Some(1)), "points_per_decade");
        assert_eq!(
            c(|m| {
                m.frequency_range = Some([1e-300, 1e300]);
                m.points_per_decade = Some(10_000)
            }),
            "points_per_decade"
        );
    }
}
