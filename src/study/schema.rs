//! The study file as written (TOML, every table denies unknown keys) and its checks.
//!
//! Errors are [`ScenarioError`]s so that they render with the scenario diagnostics
//! (`FILE:LINE:COL`, the key, the offending line underlined):
//! [`crate::scenario::diagnostic::render`].

use crate::scenario::ScenarioError;
use crate::validate::Invalid;
use serde::{Deserialize, Serialize};

fn default_seed() -> u64 {
    1
}
fn one() -> u64 {
    1
}
fn default_trace_stride() -> usize {
    10
}

/// Which designs fly each sample.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum DesignMode {
    /// Each sample's controllers are designed on the sample's own (perturbed) scenario.
    #[default]
    Own,
    /// The controllers are designed once on the base scenario (after `set`) and fly every
    /// sample's vehicle, wind and aerodynamics: a robustness study of a fixed design.
    Nominal,
}

/// The whole study file.
#[serde_with::skip_serializing_none]
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StudyFile {
    /// A name for the study (default: the file stem).
    pub name: Option<String>,
    /// The base scenario: relative to the study file, or absolute.
    pub scenario: String,
    /// Controller labels (or kinds) of the base scenario to fly; empty: all.
    #[serde(default)]
    pub controllers: Vec<String>,
    /// The study seed: every draw and derived seed is a function of it and the sample index.
    #[serde(default = "default_seed")]
    pub seed: u64,
    /// Fixed overrides applied to the base scenario before anything else: each key of this
    /// table is a whole key path (quote dotted paths: `"simulation.duration" = 20.0`).
    #[serde(default)]
    pub set: toml::Table,
    /// Grid axes (full factorial, first axis slowest).
    #[serde(default)]
    pub grid: Vec<GridAxis>,
    /// Random axes, drawn `samples` times per grid cell.
    #[serde(default)]
    pub random: Vec<RandomAxis>,
    /// Random samples per grid cell (1 without random axes).
    #[serde(default = "one")]
    pub samples: u64,
    /// Repetitions of every sample over derived seeds written to `seed_key`.
    #[serde(default = "one")]
    pub replicates: u64,
    /// The key that receives each sample's derived seed (a TOML integer), e.g.
    /// `simulation.seed`; required when `replicates > 1`.
    pub seed_key: Option<String>,
    /// Two controller labels whose metric ratio (first / second) the report maps.
    #[serde(default)]
    pub compare: Vec<String>,
    /// With `--traces`: keep every `trace_stride`-th logged sample of each run.
    #[serde(default = "default_trace_stride")]
    pub trace_stride: usize,
    /// Which designs fly the samples.
    #[serde(default)]
    pub design: DesignMode,
    /// Run only the first `limit` samples (a reduced study; part of the study's identity).
    pub limit: Option<u64>,
    /// Shorten every flight to this many seconds (a whole multiple of `dt`), with
    /// [`crate::scenario::Scenario::with_duration`] (reference steps after the end dropped).
    pub duration: Option<f64>,
}

/// One grid axis: exactly one of `values`, `linspace`, `logspace`.
#[serde_with::skip_serializing_none]
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GridAxis {
    /// The `--set` key path.
    pub key: String,
    /// Explicit values, any TOML type (numbers, strings, arrays such as `[0, 1, 0]`).
    pub values: Option<Vec<toml::Value>>,
    /// `[a, b, n]`: `n` evenly spaced values from `a` to `b` inclusive (exactly three
    /// numbers: a fourth is refused, not dropped).
    #[serde(default, deserialize_with = "crate::validate::exact_opt")]
    pub linspace: Option<[f64; 3]>,
    /// `[a, b, n]`: `n` log-evenly spaced values from `a` to `b` inclusive (the endpoints
    /// themselves, both > 0, not exponents; exactly three numbers).
    #[serde(default, deserialize_with = "crate::validate::exact_opt")]
    pub logspace: Option<[f64; 3]>,
}

/// A distribution of a random axis.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Dist {
    /// `mean + std · z`, z standard normal.
    Normal,
    /// `low + (high − low) · u`, u uniform on [0, 1).
    Uniform,
    /// `exp(mu + sigma · z)`.
    Lognormal,
    /// One of `values`, each with probability 1/n.
    Choice,
}

/// One random axis.
#[serde_with::skip_serializing_none]
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RandomAxis {
    /// The `--set` key path.
    pub key: String,
    /// The distribution.
    pub dist: Dist,
    /// normal: the mean.
    pub mean: Option<f64>,
    /// normal: the standard deviation (>= 0).
    pub std: Option<f64>,
    /// uniform: the lower bound.
    pub low: Option<f64>,
    /// uniform: the upper bound (>= low).
    pub high: Option<f64>,
    /// lognormal: the mean of the logarithm.
    pub mu: Option<f64>,
    /// lognormal: the standard deviation of the logarithm (>= 0).
    pub sigma: Option<f64>,
    /// choice: the values (any TOML type).
    pub values: Option<Vec<toml::Value>>,
    /// Scale the base scenario's value: `base × (1 + d)` for normal and uniform, `base × d`
    /// for lognormal (not allowed for choice).
    #[serde(default)]
    pub relative: bool,
}

fn inv(key: String, found: impl std::fmt::Display, allowed: impl Into<String>) -> ScenarioError {
    Invalid::new(key, found, allowed).into()
}

fn need(key: &str, v: Option<f64>, dist: &str) -> Result<f64, ScenarioError> {
    match v {
        Some(x) if x.is_finite() => Ok(x),
        Some(x) => Err(inv(key.into(), x, "a finite number")),
        None => Err(inv(
            key.into(),
            "nothing",
            format!("a number (required by dist = \"{dist}\")"),
        )),
    }
}

impl StudyFile {
    /// Parses study text (syntax, unknown keys, types).
    pub fn parse(text: &str) -> Result<StudyFile, ScenarioError> {
        toml::from_str(text).map_err(|e: toml::de::Error| ScenarioError::from_toml(&e))
    }

    /// Checks the values (key paths as `grid[1].linspace`).
    pub fn validate(&self) -> Result<(), ScenarioError> {
        let mut keys: Vec<&str> = Vec::new();
        for (i, g) in self.grid.iter().enumerate() {
            let at = format!("grid[{i}]");
            if g.key.trim().is_empty() || keys.contains(&g.key.as_str()) {
                return Err(inv(
                    format!("{at}.key"),
                    format!("{:?}", g.key),
                    "a non-empty key path no other axis varies",
                ));
            }
            keys.push(&g.key);
            let given = [
                g.values.is_some(),
                g.linspace.is_some(),
                g.logspace.is_some(),
            ]
            .iter()
            .filter(|b| **b)
            .count();
            if given != 1 {
                return Err(inv(
                    at,
                    format!("{given} of values/linspace/logspace"),
                    "exactly one of `values`, `linspace`, `logspace`",
                ));
            }
            if let Some(v) = &g.values
                && v.is_empty()
            {
                return Err(inv(format!("{at}.values"), "[]", "at least one value"));
            }
            for (name, spec, log) in [
                ("linspace", g.linspace, false),
                ("logspace", g.logspace, true),
            ] {
                let Some([a, b, n]) = spec else { continue };
                let k = format!("{at}.{name}");
                if !(a.is_finite() && b.is_finite()) {
                    return Err(inv(k, format!("[{a}, {b}, {n}]"), "finite endpoints"));
                }
                if log && !(a > 0.0 && b > 0.0) {
                    return Err(inv(k, format!("[{a}, {b}, {n}]"), "endpoints a, b > 0"));
                }
                if !(n >= 1.0 && n.fract() == 0.0 && n <= 1e6) {
                    return Err(inv(
                        k,
                        format!("[{a}, {b}, {n}]"),
                        "a count n: a whole number 1..1e6",
                    ));
                }
            }
        }
        for (i, r) in self.random.iter().enumerate() {
            let at = format!("random[{i}]");
            if r.key.trim().is_empty() || keys.contains(&r.key.as_str()) {
                return Err(inv(
                    format!("{at}.key"),
                    format!("{:?}", r.key),
                    "a non-empty key path no other axis varies",
                ));
            }
            keys.push(&r.key);
            let given: Vec<&str> = [
                ("mean", r.mean.is_some()),
                ("std", r.std.is_some()),
                ("low", r.low.is_some()),
                ("high", r.high.is_some()),
                ("mu", r.mu.is_some()),
                ("sigma", r.sigma.is_some()),
                ("values", r.values.is_some()),
            ]
            .iter()
            .filter(|(_, b)| *b)
            .map(|(n, _)| *n)
            .collect();
            let (name, allowed): (&str, &[&str]) = match r.dist {
                Dist::Normal => ("normal", &["mean", "std"]),
                Dist::Uniform => ("uniform", &["low", "high"]),
                Dist::Lognormal => ("lognormal", &["mu", "sigma"]),
                Dist::Choice => ("choice", &["values"]),
            };
            if let Some(extra) = given.iter().find(|g| !allowed.contains(g)) {
                return Err(inv(
                    format!("{at}.{extra}"),
                    "a parameter",
                    format!("only {allowed:?} for dist = \"{name}\""),
                ));
            }
            match r.dist {
                Dist::Normal => {
                    need(&format!("{at}.mean"), r.mean, name)?;
                    let s = need(&format!("{at}.std"), r.std, name)?;
                    if !(s >= 0.0) {
                        return Err(inv(format!("{at}.std"), s, "std >= 0"));
                    }
                }
                Dist::Uniform => {
                    let lo = need(&format!("{at}.low"), r.low, name)?;
                    let hi = need(&format!("{at}.high"), r.high, name)?;
                    if !(hi >= lo) {
                        return Err(inv(format!("{at}.high"), hi, format!("high >= low ({lo})")));
                    }
                }
                Dist::Lognormal => {
                    need(&format!("{at}.mu"), r.mu, name)?;
                    let s = need(&format!("{at}.sigma"), r.sigma, name)?;
                    if !(s >= 0.0) {
                        return Err(inv(format!("{at}.sigma"), s, "sigma >= 0"));
                    }
                }
                Dist::Choice => {
                    match &r.values {
                        Some(v) if !v.is_empty() => {}
                        _ => {
                            return Err(inv(
                                format!("{at}.values"),
                                "nothing",
                                "at least one value",
                            ));
                        }
                    }
                    if r.relative {
                        return Err(inv(
                            format!("{at}.relative"),
                            true,
                            "false for dist = \"choice\"",
                        ));
                    }
                }
            }
        }
        if let Some(k) = &self.seed_key
            && keys.contains(&k.as_str())
        {
            return Err(inv(
                "seed_key".into(),
                format!("{k:?}"),
                "a key no axis varies",
            ));
        }
        if self.samples == 0 {
            return Err(inv("samples".into(), 0, "at least 1"));
        }
        if self.random.is_empty() && self.samples != 1 {
            return Err(inv(
                "samples".into(),
                self.samples,
                "1 when there are no [[random]] axes (use `replicates` to repeat over seeds)",
            ));
        }
        if self.replicates == 0 {
            return Err(inv("replicates".into(), 0, "at least 1"));
        }
        if self.replicates > 1 && self.seed_key.is_none() {
            return Err(inv(
                "replicates".into(),
                self.replicates,
                "1, or give `seed_key` (e.g. \"simulation.seed\") to receive each replicate's seed",
            ));
        }
        if !(self.compare.is_empty() || self.compare.len() == 2) {
            return Err(inv(
                "compare".into(),
                format!("{:?}", self.compare),
                "two controller labels, e.g. [\"energy\", \"lqr\"]",
            ));
        }
        if self.trace_stride == 0 {
            return Err(inv("trace_stride".into(), 0, "at least 1"));
        }
        if let Some(d) = self.duration
            && !(d > 0.0 && d.is_finite())
        {
            return Err(inv("duration".into(), d, "a positive number of seconds"));
        }
        if self.limit == Some(0) {
            return Err(inv("limit".into(), 0, "at least 1"));
        }
        Ok(())
    }
}

impl GridAxis {
    /// The number of values (without forming them).
    pub fn len(&self) -> usize {
        if let Some(v) = &self.values {
            return v.len();
        }
        match (self.linspace, self.logspace) {
            (Some([_, _, n]), _) | (_, Some([_, _, n])) => n as usize,
            _ => 0,
        }
    }

    /// Whether the axis has no values.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The axis values, in order.
    pub fn resolved(&self) -> Vec<toml::Value> {
        if let Some(v) = &self.values {
            return v.clone();
        }
        let (spec, log) = match (self.linspace, self.logspace) {
            (Some(s), _) => (s, false),
            (_, Some(s)) => (s, true),
            _ => return Vec::new(),
        };
        let [a, b, n] = spec;
        let n = n as usize;
        (0..n)
            .map(|i| {
                let v = if n == 1 || i == 0 {
                    a
                } else if i + 1 == n {
                    b
                } else {
                    let f = i as f64 / (n - 1) as f64;
                    if log {
                        10f64.powf(a.log10() + f * (b.log10() - a.log10()))
                    } else {
                        a + f * (b - a)
                    }
                };
                toml::Value::Float(v)
            })
            .collect()
    }
}
