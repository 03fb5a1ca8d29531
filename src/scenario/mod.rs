//! Scenario files (TOML): one file describes a whole experiment. The schema is documented in
//! `docs/scenarios.md`; every table denies unknown keys.

pub mod diagnostic;

use crate::control::{ChannelPoles, Controller, DesignError, EnergyBased, LinearFeedback, Weights};
use crate::linalg::place::check_conjugates;
use crate::linalg::riccati::check_weights;
use crate::model::{Params, Quadrotor, State, StateMatrix, ThrustModel};
use crate::sim::SimConfig;
use crate::sim::reference::{Reference, StepSchedule, Switch};
use crate::sim::wind::{Aero, Dryden, DrydenParams, Gust, Wind};
use nalgebra::{Complex, DMatrix, Matrix4, Vector3};
use serde::{Deserialize, Serialize};
use std::ops::Range;
use thiserror::Error;

/// The largest number of integration steps a scenario may ask for.
pub const MAX_STEPS: u64 = 200_000_000;
/// The largest in-memory log a scenario may ask for (bytes).
pub const MAX_LOG_BYTES: u64 = 4 << 30;

/// An error in a scenario file.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum ScenarioError {
    /// TOML syntax, an unknown key, a wrong type or a missing key (from the parser).
    #[error("{message}")]
    Parse {
        /// The parser's message.
        message: String,
        /// Byte range in the file, where known.
        span: Option<Range<usize>>,
    },
    /// A value is out of its allowed range.
    #[error("`{key}` = {found}: {allowed}")]
    Invalid {
        /// Dotted key path, e.g. `simulation.dt` or `controllers[1].k_e`.
        key: String,
        /// What was found.
        found: String,
        /// What is allowed.
        allowed: String,
    },
}

fn invalid(
    key: impl Into<String>,
    found: impl std::fmt::Display,
    allowed: impl Into<String>,
) -> ScenarioError {
    ScenarioError::Invalid {
        key: key.into(),
        found: found.to_string(),
        allowed: allowed.into(),
    }
}

fn default_mass() -> f64 {
    Params::PAPER.mass
}
fn default_inertia() -> f64 {
    1.0
}
fn default_g() -> f64 {
    Params::PAPER.g
}
fn default_one() -> usize {
    1
}
fn default_guard() -> f64 {
    85.0
}
fn default_k_e() -> f64 {
    EnergyBased::DEFAULT_K_E
}
fn default_rho() -> f64 {
    1.225
}
fn default_cd_a() -> f64 {
    0.2
}

/// `[vehicle]`: physical parameters and thrust model (defaults: the paper's reconstruction).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VehicleSpec {
    /// Mass (kg).
    #[serde(default = "default_mass")]
    pub mass: f64,
    /// `Ixx` (kg m²).
    #[serde(default = "default_inertia")]
    pub ixx: f64,
    /// `Iyy` (kg m²).
    #[serde(default = "default_inertia")]
    pub iyy: f64,
    /// `Izz` (kg m²).
    #[serde(default = "default_inertia")]
    pub izz: f64,
    /// Gravity (m/s²).
    #[serde(default = "default_g")]
    pub g: f64,
    /// `paper` or `rigid-body`.
    #[serde(default)]
    pub thrust_model: ThrustModel,
}

impl Default for VehicleSpec {
    fn default() -> Self {
        VehicleSpec {
            mass: 1.0,
            ixx: 1.0,
            iyy: 1.0,
            izz: 1.0,
            g: 9.81,
            thrust_model: ThrustModel::Paper,
        }
    }
}

/// `[simulation]`: numerics of the run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SimulationSpec {
    /// RK4 step (s).
    pub dt: f64,
    /// Controller sample period (s), a whole multiple of `dt`.
    pub control_period: f64,
    /// Final time (s).
    pub duration: f64,
    /// Log every this many steps.
    #[serde(default = "default_one")]
    pub log_stride: usize,
    /// Stop when `|θ|` exceeds this (deg).
    #[serde(default = "default_guard")]
    pub singularity_guard_deg: f64,
    /// Seed of random wind.
    #[serde(default)]
    pub seed: u64,
}

/// `[initial]`: the initial state (default: at rest at the origin, level).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct InitialSpec {
    /// `[x, y, z]` (m).
    #[serde(default)]
    pub position: [f64; 3],
    /// `[ψ, θ, φ]` (rad).
    #[serde(default)]
    pub attitude: [f64; 3],
    /// `[ẋ, ẏ, ż]` (m/s).
    #[serde(default)]
    pub velocity: [f64; 3],
    /// `[ψ̇, θ̇, φ̇]` (rad/s).
    #[serde(default)]
    pub euler_rates: [f64; 3],
}

/// One coordinate's step schedule in `[reference.<coord>]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ChannelSpec {
    /// Value before the first step (m or rad).
    pub initial: f64,
    /// `[[time_s, value], ...]`, strictly increasing times within the run.
    #[serde(default)]
    pub steps: Vec<[f64; 2]>,
    /// `at` (a step at T applies for t >= T) or `after` (for t > T).
    #[serde(default)]
    pub switch: Switch,
}

/// `[reference]`: per-coordinate schedules; a coordinate not given is held at 0.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct ReferenceSpec {
    /// x (m).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub x: Option<ChannelSpec>,
    /// y (m).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub y: Option<ChannelSpec>,
    /// z (m).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub z: Option<ChannelSpec>,
    /// ψ (rad).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub psi: Option<ChannelSpec>,
    /// θ (rad).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub theta: Option<ChannelSpec>,
    /// φ (rad).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub phi: Option<ChannelSpec>,
    /// Alternative to the `x`, `y`, `z`, `psi` schedules: `[[t, x, y, z, psi], ...]`, each held
    /// until the next; the first at `t = 0`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub waypoints: Option<Vec<[f64; 5]>>,
    /// The switch convention of `waypoints` (default `at`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub switch: Option<Switch>,
}

/// Turns `reference.waypoints` into per-coordinate schedules of x, y, z, ψ, after checking
/// the times (first at 0, strictly increasing, within the run) and values.
fn waypoint_channels(
    rs: &ReferenceSpec,
    duration: f64,
) -> Result<Option<[ChannelSpec; 4]>, ScenarioError> {
    let Some(wps) = &rs.waypoints else {
        if rs.switch.is_some() {
            return Err(invalid(
                "reference.switch",
                "given without waypoints",
                "`switch` only with `waypoints` (each coordinate schedule has its own)",
            ));
        }
        return Ok(None);
    };
    if rs.x.is_some() || rs.y.is_some() || rs.z.is_some() || rs.psi.is_some() {
        return Err(invalid(
            "reference.waypoints",
            "waypoints and [reference.x|y|z|psi] schedules",
            "either `waypoints` or per-coordinate schedules for x, y, z, psi, not both",
        ));
    }
    let Some(first) = wps.first() else {
        return Err(invalid(
            "reference.waypoints",
            "an empty list",
            "at least one waypoint [t, x, y, z, psi]",
        ));
    };
    let mut last = f64::NEG_INFINITY;
    for (j, w) in wps.iter().enumerate() {
        for (i, v) in w.iter().enumerate() {
            finite(&format!("reference.waypoints[{j}][{i}]"), *v)?;
        }
        let key = format!("reference.waypoints[{j}][0]");
        if j == 0 && w[0] != 0.0 {
            return Err(invalid(
                &key,
                w[0],
                "0: the first waypoint holds from the start of the run",
            ));
        }
        if w[0] <= last {
            return Err(invalid(
                &key,
                w[0],
                format!("a time after the previous waypoint's {last} s (times must increase)"),
            ));
        }
        if w[0] > duration {
            return Err(invalid(
                &key,
                w[0],
                format!("a time within the run, 0 to {duration} s"),
            ));
        }
        last = w[0];
    }
    let switch = rs.switch.unwrap_or_default();
    let chan = |i: usize| ChannelSpec {
        initial: first[i],
        steps: wps.iter().skip(1).map(|w| [w[0], w[i]]).collect(),
        switch,
    };
    Ok(Some([chan(1), chan(2), chan(3), chan(4)]))
}

/// `[wind]`: the air velocity profile.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)]
pub enum WindSpec {
    /// Still air.
    #[default]
    None,
    /// Constant air velocity.
    Constant {
        /// `[vx, vy, vz]` (m/s).
        velocity: [f64; 3],
    },
    /// 1-cosine gust.
    Gust {
        /// Start of the rise (s).
        onset: f64,
        /// Rise duration (s).
        rise_time: f64,
        /// Duration at the peak (s).
        hold_time: f64,
        /// Fall duration (s).
        fall_time: f64,
        /// Peak speed (m/s).
        peak: f64,
        /// Direction (normalized).
        direction: [f64; 3],
    },
    /// Steady wind plus Dryden turbulence.
    Dryden {
        /// Steady wind (m/s).
        #[serde(default)]
        mean: [f64; 3],
        /// RMS per axis (m/s).
        sigma: [f64; 3],
        /// Scale length per axis (m).
        length_scale: [f64; 3],
        /// Reference airspeed for the time scale (m/s).
        airspeed: f64,
        /// Grid step of the generated turbulence (s); default: the simulation's `dt`.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        sample_time: Option<f64>,
    },
}

/// `[aero]`: the force of the air on the vehicle.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)]
pub enum AeroSpec {
    /// No aerodynamic force.
    #[default]
    None,
    /// `F = ½ ρ C_d A |v_w − v| (v_w − v)`.
    Quadratic {
        /// ρ (kg/m³).
        #[serde(default = "default_rho")]
        rho: f64,
        /// `C_d A` (m²).
        #[serde(default = "default_cd_a")]
        cd_a: f64,
    },
    /// `F = c (v_w − v)`.
    Linear {
        /// c (N s/m).
        coefficient: f64,
    },
}

/// `[weights]`: `Q` and `R`, each as a diagonal or a full matrix (exactly one of each).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WeightsSpec {
    /// Diagonal of Q (12 entries).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub q_diag: Option<Vec<f64>>,
    /// Full Q (12 rows of 12).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub q: Option<Vec<Vec<f64>>>,
    /// Diagonal of R (4 entries).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub r_diag: Option<Vec<f64>>,
    /// Full R (4 rows of 4).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub r: Option<Vec<Vec<f64>>>,
}

/// A pole: a real number or `[re, im]`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum PoleSpec {
    /// A real pole.
    Real(f64),
    /// A complex pole `[re, im]` (its conjugate must be listed too).
    Complex([f64; 2]),
}

impl PoleSpec {
    fn value(self) -> Complex<f64> {
        match self {
            PoleSpec::Real(re) => Complex::new(re, 0.0),
            PoleSpec::Complex([re, im]) => Complex::new(re, im),
        }
    }
}

/// `poles` of a pole-placement controller, per channel (defaults: SPEC §2.3).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PolesSpec {
    /// `(z, ż)`: 2 poles.
    pub z: Vec<PoleSpec>,
    /// `(ψ, ψ̇)`: 2 poles.
    pub psi: Vec<PoleSpec>,
    /// `(x, θ, ẋ, θ̇)`: 4 poles.
    pub x: Vec<PoleSpec>,
    /// `(y, φ, ẏ, φ̇)`: 4 poles.
    pub y: Vec<PoleSpec>,
}

/// One `[[controllers]]` entry.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)]
pub enum ControllerSpec {
    /// The energy-based sub-optimal controller.
    Energy {
        /// The energy gain `K_E` (>= 0).
        #[serde(default = "default_k_e")]
        k_e: f64,
    },
    /// LQR.
    Lqr,
    /// Pole placement by channel.
    PolePlacement {
        /// Desired poles (default SPEC §2.3).
        #[serde(default, skip_serializing_if = "Option::is_none")]
        poles: Option<PolesSpec>,
        /// Accept poles with non-negative real part (to study an unstable design on purpose).
        #[serde(default, skip_serializing_if = "std::ops::Not::not")]
        allow_unstable: bool,
    },
}

impl ControllerSpec {
    /// The controller's name (`energy`, `lqr`, `pole-placement`).
    pub fn name(&self) -> &'static str {
        match self {
            ControllerSpec::Energy { .. } => "energy",
            ControllerSpec::Lqr => "lqr",
            ControllerSpec::PolePlacement { .. } => "pole-placement",
        }
    }
}

/// The file as written: the serde image of a scenario file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScenarioFile {
    /// Name (used in outputs).
    pub name: String,
    /// Free text.
    #[serde(default)]
    pub description: String,
    /// Vehicle.
    #[serde(default)]
    pub vehicle: VehicleSpec,
    /// Numerics.
    pub simulation: SimulationSpec,
    /// Initial state.
    #[serde(default)]
    pub initial: InitialSpec,
    /// Reference.
    #[serde(default)]
    pub reference: ReferenceSpec,
    /// Wind profile.
    #[serde(default)]
    pub wind: WindSpec,
    /// Aerodynamic force.
    #[serde(default)]
    pub aero: AeroSpec,
    /// Weights.
    pub weights: WeightsSpec,
    /// Controllers to fly.
    pub controllers: Vec<ControllerSpec>,
}

impl ScenarioFile {
    /// Parses TOML text (syntax, unknown keys, types, missing keys).
    pub fn parse(text: &str) -> Result<ScenarioFile, ScenarioError> {
        toml::from_str(text).map_err(|e: toml::de::Error| ScenarioError::Parse {
            message: e.message().to_string(),
            span: e.span(),
        })
    }

    /// Writes the scenario as TOML.
    pub fn to_toml(&self) -> Result<String, ScenarioError> {
        toml::to_string(self).map_err(|e| ScenarioError::Parse {
            message: e.to_string(),
            span: None,
        })
    }
}

/// A validated scenario, ready to fly.
#[derive(Debug, Clone)]
pub struct Scenario {
    /// The file it came from (as parsed).
    pub file: ScenarioFile,
    /// The model.
    pub model: Quadrotor,
    /// The numerics.
    pub sim: SimConfig,
    /// The initial state.
    pub x0: State,
    /// The reference.
    pub reference: Reference,
    /// The aerodynamic force model.
    pub aero: Aero,
    /// The weights.
    pub weights: Weights,
    /// The wind seed.
    pub seed: u64,
    /// FNV-1a 64 hash of the file text, hex.
    pub hash: String,
}

/// FNV-1a 64-bit hash of a text, as 16 hex digits.
pub fn fnv1a_hex(text: &str) -> String {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in text.bytes() {
        h ^= u64::from(b);
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    format!("{h:016x}")
}

fn finite(key: &str, v: f64) -> Result<f64, ScenarioError> {
    if v.is_finite() {
        Ok(v)
    } else {
        Err(invalid(key, v, "a finite number"))
    }
}

fn positive(key: &str, v: f64) -> Result<f64, ScenarioError> {
    if v.is_finite() && v > 0.0 {
        Ok(v)
    } else {
        Err(invalid(key, v, "a positive finite number"))
    }
}

fn non_negative(key: &str, v: f64) -> Result<f64, ScenarioError> {
    if v.is_finite() && v >= 0.0 {
        Ok(v)
    } else {
        Err(invalid(key, v, "a finite number >= 0"))
    }
}

fn finite3(key: &str, v: &[f64; 3]) -> Result<Vector3<f64>, ScenarioError> {
    for (i, x) in v.iter().enumerate() {
        finite(&format!("{key}[{i}]"), *x)?;
    }
    Ok(Vector3::new(v[0], v[1], v[2]))
}

fn matrix<const N: usize>(
    key_diag: &str,
    key_full: &str,
    diag: &Option<Vec<f64>>,
    full: &Option<Vec<Vec<f64>>>,
) -> Result<DMatrix<f64>, ScenarioError> {
    match (diag, full) {
        (Some(_), Some(_)) => Err(invalid(
            key_full,
            "both given",
            format!("exactly one of `{key_diag}` and `{key_full}`"),
        )),
        (None, None) => Err(invalid(
            key_diag,
            "missing",
            format!("exactly one of `{key_diag}` ({N} entries) and `{key_full}` ({N}x{N})"),
        )),
        (Some(d), None) => {
            if d.len() != N {
                return Err(invalid(
                    key_diag,
                    format!("{} entries", d.len()),
                    format!("{N} entries"),
                ));
            }
            for (i, v) in d.iter().enumerate() {
                finite(&format!("{key_diag}[{i}]"), *v)?;
            }
            Ok(DMatrix::from_diagonal(
                &nalgebra::DVector::from_column_slice(d),
            ))
        }
        (None, Some(rows)) => {
            if rows.len() != N || rows.iter().any(|r| r.len() != N) {
                let shape = format!(
                    "{} rows of lengths {:?}",
                    rows.len(),
                    rows.iter().map(Vec::len).collect::<Vec<_>>()
                );
                return Err(invalid(key_full, shape, format!("{N} rows of {N} entries")));
            }
            for (i, r) in rows.iter().enumerate() {
                for (j, v) in r.iter().enumerate() {
                    finite(&format!("{key_full}[{i}][{j}]"), *v)?;
                }
            }
            Ok(DMatrix::from_fn(N, N, |i, j| rows[i][j]))
        }
    }
}

/// Validates the weights of a file into [`Weights`].
pub fn weights_of(w: &WeightsSpec) -> Result<Weights, ScenarioError> {
    let q = matrix::<12>("weights.q_diag", "weights.q", &w.q_diag, &w.q)?;
    let r = matrix::<4>("weights.r_diag", "weights.r", &w.r_diag, &w.r)?;
    let qkey = if w.q.is_some() {
        "weights.q"
    } else {
        "weights.q_diag"
    };
    let rkey = if w.r.is_some() {
        "weights.r"
    } else {
        "weights.r_diag"
    };
    use crate::linalg::riccati::RiccatiError as E;
    check_weights(&q, &r).map_err(|e| match e {
        E::QNotSymmetric { .. } | E::QIndefinite { .. } => invalid(
            qkey,
            e.to_string(),
            "a symmetric positive semi-definite 12x12 matrix",
        ),
        _ => invalid(
            rkey,
            e.to_string(),
            "a symmetric positive definite 4x4 matrix",
        ),
    })?;
    Ok(Weights {
        q: StateMatrix::from_fn(|i, j| q[(i, j)]),
        r: Matrix4::from_fn(|i, j| r[(i, j)]),
    })
}

/// Channel poles of a `pole-placement` entry, validated.
pub fn poles_of(
    key: &str,
    p: &Option<PolesSpec>,
    allow_unstable: bool,
) -> Result<ChannelPoles, ScenarioError> {
    let Some(p) = p else {
        return Ok(ChannelPoles::default());
    };
    let conv = |name: &str,
                list: &[PoleSpec],
                n: usize|
     -> Result<Vec<Complex<f64>>, ScenarioError> {
        let k = format!("{key}.poles.{name}");
        if list.len() != n {
            return Err(invalid(
                &k,
                format!("{} poles", list.len()),
                format!("{n} poles"),
            ));
        }
        let v: Vec<Complex<f64>> = list.iter().map(|p| p.value()).collect();
        for (i, c) in v.iter().enumerate() {
            if !(c.re.is_finite() && c.im.is_finite()) {
                return Err(invalid(
                    format!("{k}[{i}]"),
                    format!("{c}"),
                    "finite values",
                ));
            }
            if c.re >= 0.0 && !allow_unstable {
                return Err(invalid(
                    format!("{k}[{i}]"),
                    format!("{c}"),
                    "a pole with negative real part (set allow_unstable = true to fly an unstable design on purpose)",
                ));
            }
        }
        check_conjugates(&v)
            .map_err(|e| invalid(&k, e.to_string(), "complex poles in conjugate pairs"))?;
        Ok(v)
    };
    Ok(ChannelPoles {
        z: conv("z", &p.z, 2)?,
        psi: conv("psi", &p.psi, 2)?,
        x: conv("x", &p.x, 4)?,
        y: conv("y", &p.y, 4)?,
    })
}

impl Scenario {
    /// Parses and validates scenario text.
    pub fn from_toml(text: &str) -> Result<Scenario, ScenarioError> {
        Scenario::validate(ScenarioFile::parse(text)?, fnv1a_hex(text))
    }

    /// Validates a parsed file.
    pub fn from_file(file: ScenarioFile) -> Result<Scenario, ScenarioError> {
        let hash = fnv1a_hex(&file.to_toml().unwrap_or_default());
        Scenario::validate(file, hash)
    }

    /// Validates a parsed file; `hash` identifies its text.
    fn validate(file: ScenarioFile, hash: String) -> Result<Scenario, ScenarioError> {
        let v = &file.vehicle;
        let params = Params {
            mass: positive("vehicle.mass", v.mass)?,
            ixx: positive("vehicle.ixx", v.ixx)?,
            iyy: positive("vehicle.iyy", v.iyy)?,
            izz: positive("vehicle.izz", v.izz)?,
            g: positive("vehicle.g", v.g)?,
        };
        let model = Quadrotor {
            params,
            thrust_model: v.thrust_model,
        };
        let s = &file.simulation;
        let dt = positive("simulation.dt", s.dt)?;
        let period = positive("simulation.control_period", s.control_period)?;
        let duration = positive("simulation.duration", s.duration)?;
        let ratio = period / dt;
        let every = ratio.round();
        if every < 1.0 || (ratio - every).abs() > 1e-9 * ratio.max(1.0) {
            return Err(invalid(
                "simulation.control_period",
                period,
                format!("a whole multiple of simulation.dt = {dt} s (found {ratio} times dt)"),
            ));
        }
        let steps_f = (duration / dt).round();
        if (duration / dt - steps_f).abs() > 1e-6 * steps_f.max(1.0) {
            return Err(invalid(
                "simulation.duration",
                duration,
                format!("a whole multiple of simulation.dt = {dt} s"),
            ));
        }
        if steps_f > MAX_STEPS as f64 {
            return Err(invalid(
                "simulation.duration",
                duration,
                format!("at most {MAX_STEPS} steps of dt; this asks for {steps_f:.3e} steps"),
            ));
        }
        let steps = steps_f as usize;
        if s.log_stride == 0 {
            return Err(invalid("simulation.log_stride", 0, "a whole number >= 1"));
        }
        let rows = (steps / s.log_stride + 2) as u64;
        let bytes = rows * std::mem::size_of::<crate::sim::Sample>() as u64;
        if bytes > MAX_LOG_BYTES {
            return Err(invalid(
                "simulation.log_stride",
                s.log_stride,
                format!(
                    "a log that fits in memory: {rows} rows need about {:.1} GiB (limit {} GiB); raise log_stride or shorten the run",
                    bytes as f64 / (1u64 << 30) as f64,
                    MAX_LOG_BYTES >> 30
                ),
            ));
        }
        let guard_deg = s.singularity_guard_deg;
        if !(guard_deg.is_finite() && guard_deg > 0.0 && guard_deg < 90.0) {
            return Err(invalid(
                "simulation.singularity_guard_deg",
                guard_deg,
                "a number in (0, 90) degrees",
            ));
        }
        let guard = guard_deg.to_radians();
        let sim = SimConfig {
            dt,
            control_every: every as usize,
            steps,
            log_stride: s.log_stride,
            singularity_guard: guard,
        };

        let ini = &file.initial;
        let p = finite3("initial.position", &ini.position)?;
        let a = finite3("initial.attitude", &ini.attitude)?;
        let vel = finite3("initial.velocity", &ini.velocity)?;
        let r = finite3("initial.euler_rates", &ini.euler_rates)?;
        if a[1].abs() >= guard {
            return Err(invalid(
                "initial.attitude[1]",
                a[1],
                format!("|theta| below the singularity guard {guard_deg} deg ({guard:.4} rad)"),
            ));
        }
        let x0 = State::from_column_slice(&[
            p[0], p[1], p[2], a[0], a[1], a[2], vel[0], vel[1], vel[2], r[0], r[1], r[2],
        ]);

        let rs = &file.reference;
        let from_waypoints = waypoint_channels(rs, duration)?;
        let wp = |i: usize| from_waypoints.as_ref().map(|c| c[i].clone());
        let (cx, cy, cz, cpsi) = match &from_waypoints {
            Some(_) => (wp(0), wp(1), wp(2), wp(3)),
            None => (rs.x.clone(), rs.y.clone(), rs.z.clone(), rs.psi.clone()),
        };
        let chans = [
            ("x", &cx),
            ("y", &cy),
            ("z", &cz),
            ("psi", &cpsi),
            ("theta", &rs.theta),
            ("phi", &rs.phi),
        ];
        let mut reference = Reference::default();
        for (i, (name, spec)) in chans.iter().enumerate() {
            let Some(c) = spec else { continue };
            let key = format!("reference.{name}");
            finite(&format!("{key}.initial"), c.initial)?;
            let mut last = f64::NEG_INFINITY;
            for (j, st) in c.steps.iter().enumerate() {
                let tk = format!("{key}.steps[{j}][0]");
                let t = finite(&tk, st[0])?;
                finite(&format!("{key}.steps[{j}][1]"), st[1])?;
                if t <= last {
                    return Err(invalid(
                        &tk,
                        t,
                        format!("a time after the previous step's {last} s (times must increase)"),
                    ));
                }
                if t < 0.0 || t > duration {
                    return Err(invalid(
                        &tk,
                        t,
                        format!("a time within the run, 0 to {duration} s"),
                    ));
                }
                last = t;
            }
            if *name == "theta"
                && (c.initial.abs() >= guard || c.steps.iter().any(|s| s[1].abs() >= guard))
            {
                return Err(invalid(
                    &key,
                    "a pitch reference",
                    "|theta_ref| below the singularity guard",
                ));
            }
            reference.channels[i] = StepSchedule {
                initial: c.initial,
                steps: c.steps.iter().map(|s| (s[0], s[1])).collect(),
                switch: c.switch,
            };
        }
        validate_wind(&file.wind, duration, dt)?;
        let aero = match file.aero {
            AeroSpec::None => Aero::None,
            AeroSpec::Quadratic { rho, cd_a } => Aero::Quadratic {
                rho: non_negative("aero.rho", rho)?,
                cd_a: non_negative("aero.cd_a", cd_a)?,
            },
            AeroSpec::Linear { coefficient } => Aero::Linear {
                coefficient: non_negative("aero.coefficient", coefficient)?,
            },
        };
        let weights = weights_of(&file.weights)?;
        if file.controllers.is_empty() {
            return Err(invalid(
                "controllers",
                "an empty list",
                "at least one [[controllers]] entry",
            ));
        }
        let mut names = Vec::new();
        for (i, c) in file.controllers.iter().enumerate() {
            let key = format!("controllers[{i}]");
            match c {
                ControllerSpec::Energy { k_e } => {
                    non_negative(&format!("{key}.k_e"), *k_e)?;
                }
                ControllerSpec::PolePlacement {
                    poles,
                    allow_unstable,
                } => {
                    poles_of(&key, poles, *allow_unstable)?;
                }
                ControllerSpec::Lqr => {}
            }
            if names.contains(&c.name()) {
                return Err(invalid(
                    format!("{key}.kind"),
                    c.name(),
                    "each controller kind at most once per scenario",
                ));
            }
            names.push(c.name());
        }
        if file.name.trim().is_empty() {
            return Err(invalid("name", "\"\"", "a non-empty name"));
        }
        let seed = s.seed;
        Ok(Scenario {
            file,
            model,
            sim,
            x0,
            reference,
            aero,
            weights,
            seed,
            hash,
        })
    }

    /// Reads and validates a scenario file.
    pub fn load(path: &std::path::Path) -> Result<(Scenario, String), LoadError> {
        let text = std::fs::read_to_string(path).map_err(|e| LoadError::Io {
            path: path.display().to_string(),
            reason: e.to_string(),
        })?;
        let s = Scenario::from_toml(&text).map_err(|error| LoadError::Scenario {
            path: path.display().to_string(),
            text: text.clone(),
            error,
        })?;
        Ok((s, text))
    }

    /// The scenario's name.
    pub fn name(&self) -> &str {
        &self.file.name
    }

    /// The final time (s).
    pub fn duration(&self) -> f64 {
        self.sim.steps as f64 * self.sim.dt
    }

    /// The wind field for this scenario (Dryden turbulence generated from the seed).
    pub fn wind(&self) -> Wind {
        build_wind(&self.file.wind, self.duration(), self.sim.dt, self.seed)
    }

    /// The gust window `(settle, start, end)` if the wind is a gust: `settle` is half the
    /// onset (the "before the gust" comparison window starts there).
    pub fn gust_window(&self) -> Option<(f64, f64, f64)> {
        match &self.file.wind {
            WindSpec::Gust {
                onset,
                rise_time,
                hold_time,
                fall_time,
                ..
            } => Some((
                0.5 * onset,
                *onset,
                onset + rise_time + hold_time + fall_time,
            )),
            _ => None,
        }
    }

    /// Builds the controllers the scenario names (all of them, or only `only`).
    pub fn controllers(&self, only: Option<&str>) -> Result<Vec<Box<dyn Controller>>, DesignError> {
        let mut out: Vec<Box<dyn Controller>> = Vec::new();
        for (i, c) in self.file.controllers.iter().enumerate() {
            if only.is_some_and(|n| n != c.name()) {
                continue;
            }
            out.push(self.build_controller(i, c)?);
        }
        Ok(out)
    }

    /// Builds one controller spec on this scenario's model and weights.
    pub fn build_controller(
        &self,
        i: usize,
        c: &ControllerSpec,
    ) -> Result<Box<dyn Controller>, DesignError> {
        Ok(match c {
            ControllerSpec::Energy { k_e } => {
                Box::new(EnergyBased::new(self.model, &self.weights, *k_e)?)
            }
            ControllerSpec::Lqr => Box::new(LinearFeedback::lqr(&self.model, &self.weights)?),
            ControllerSpec::PolePlacement {
                poles,
                allow_unstable,
            } => {
                let p = poles_of(&format!("controllers[{i}]"), poles, *allow_unstable).map_err(
                    |_| DesignError::InvalidParameter {
                        field: "poles",
                        value: f64::NAN,
                        allowed: "valid poles",
                    },
                )?;
                Box::new(LinearFeedback::pole_placement(&self.model, &p)?)
            }
        })
    }
}

fn validate_wind(w: &WindSpec, duration: f64, dt: f64) -> Result<(), ScenarioError> {
    match w {
        WindSpec::None => {}
        WindSpec::Constant { velocity } => {
            finite3("wind.velocity", velocity)?;
        }
        WindSpec::Gust {
            onset,
            rise_time,
            hold_time,
            fall_time,
            peak,
            direction,
        } => {
            non_negative("wind.onset", *onset)?;
            positive("wind.rise_time", *rise_time)?;
            non_negative("wind.hold_time", *hold_time)?;
            positive("wind.fall_time", *fall_time)?;
            finite("wind.peak", *peak)?;
            let d = finite3("wind.direction", direction)?;
            if d.norm() == 0.0 {
                return Err(invalid("wind.direction", "[0, 0, 0]", "a non-zero vector"));
            }
        }
        WindSpec::Dryden {
            mean,
            sigma,
            length_scale,
            airspeed,
            sample_time,
        } => {
            finite3("wind.mean", mean)?;
            for i in 0..3 {
                non_negative(&format!("wind.sigma[{i}]"), sigma[i])?;
                positive(&format!("wind.length_scale[{i}]"), length_scale[i])?;
            }
            positive("wind.airspeed", *airspeed)?;
            let h = match sample_time {
                Some(h) => positive("wind.sample_time", *h)?,
                None => dt,
            };
            let samples = duration / h;
            if samples > MAX_STEPS as f64 {
                return Err(invalid(
                    "wind.sample_time",
                    h,
                    format!(
                        "at most {MAX_STEPS} turbulence samples over the run; this asks for {samples:.3e}"
                    ),
                ));
            }
        }
    }
    Ok(())
}

/// Builds the wind field of a validated spec.
pub fn build_wind(w: &WindSpec, duration: f64, dt: f64, seed: u64) -> Wind {
    match w {
        WindSpec::None => Wind::None,
        WindSpec::Constant { velocity } => Wind::Constant(Vector3::from_column_slice(velocity)),
        WindSpec::Gust {
            onset,
            rise_time,
            hold_time,
            fall_time,
            peak,
            direction,
        } => {
            let d = Vector3::from_column_slice(direction);
            Wind::Gust(Gust {
                onset: *onset,
                rise_time: *rise_time,
                hold_time: *hold_time,
                fall_time: *fall_time,
                peak: *peak,
                direction: d / d.norm(),
            })
        }
        WindSpec::Dryden {
            mean,
            sigma,
            length_scale,
            airspeed,
            sample_time,
        } => Wind::Dryden(Box::new(Dryden::new(
            &DrydenParams {
                mean: Vector3::from_column_slice(mean),
                sigma: Vector3::from_column_slice(sigma),
                length_scale: Vector3::from_column_slice(length_scale),
                airspeed: *airspeed,
                sample_time: sample_time.unwrap_or(dt),
                seed,
            },
            duration,
        ))),
    }
}

/// A scenario that could not be loaded.
#[derive(Debug, Error)]
pub enum LoadError {
    /// The file could not be read.
    #[error("cannot read scenario file {path}: {reason}")]
    Io {
        /// The path.
        path: String,
        /// The OS reason.
        reason: String,
    },
    /// The file is not a valid scenario.
    #[error("invalid scenario file {path}: {error}")]
    Scenario {
        /// The path.
        path: String,
        /// The file's text (for rendering the error in place).
        text: String,
        /// What is wrong.
        error: ScenarioError,
    },
}
