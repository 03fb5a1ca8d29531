//! Controller configurations: the `[[controllers]]` entries of a scenario file, validated, and
//! the designs built from them. One source of truth for each controller's keys, defaults and
//! rules.

use super::{ChannelPoles, Controller, DesignError, EnergyBased, LinearFeedback, Weights};
use crate::linalg::place::check_conjugates;
use crate::model::Quadrotor;
use crate::validate::Invalid;
use nalgebra::Complex;
use serde::{Deserialize, Serialize};
use std::sync::Arc;

/// The three control laws, by the name used in scenario files, on the command line and in
/// outputs.
#[derive(
    Debug,
    Clone,
    Copy,
    PartialEq,
    Eq,
    Hash,
    PartialOrd,
    Ord,
    Serialize,
    Deserialize,
    clap::ValueEnum,
)]
#[serde(rename_all = "kebab-case")]
pub enum ControllerKind {
    /// The energy-based sub-optimal controller (docs/model.md §4.1).
    Energy,
    /// LQR on the hover linearization (docs/model.md §4.2).
    Lqr,
    /// Linear state feedback by pole placement per channel (docs/model.md §4.3).
    PolePlacement,
    /// A scheduled open-loop input (generalized inputs or rotor speeds), no feedback and no
    /// Lyapunov function.
    OpenLoop,
    /// The geometric tracking controller on SE(3) of Lee et al. (docs/model.md §11): a body
    /// wrench from the position, velocity, attitude and rate errors.
    Geometric,
    /// A linear state feedback with a given gain `K` (and input at zero error `u₀`), no
    /// Lyapunov function.
    Linear,
    /// A law defined outside the crate (a Rust [`Controller`] or a Python callable), flown
    /// through [`Design::custom`]; never in a scenario file.
    #[serde(skip_deserializing)]
    #[value(skip)]
    Custom,
}

impl ControllerKind {
    /// Every kind a scenario file may name, in a fixed order (not [`ControllerKind::Custom`],
    /// which only the library API flies).
    pub const ALL: [ControllerKind; 6] = [
        ControllerKind::Energy,
        ControllerKind::Lqr,
        ControllerKind::PolePlacement,
        ControllerKind::OpenLoop,
        ControllerKind::Geometric,
        ControllerKind::Linear,
    ];

    /// The name in files and outputs: `energy`, `lqr`, `pole-placement`, `open-loop`, `geometric`, `linear`
    /// (and `custom` in the outputs of a user's law).
    pub fn name(self) -> &'static str {
        match self {
            ControllerKind::Energy => "energy",
            ControllerKind::Lqr => "lqr",
            ControllerKind::PolePlacement => "pole-placement",
            ControllerKind::OpenLoop => "open-loop",
            ControllerKind::Geometric => "geometric",
            ControllerKind::Linear => "linear",
            ControllerKind::Custom => "custom",
        }
    }

    /// Every kind's [`ControllerKind::name`], in [`ControllerKind::ALL`] order, joined by
    /// `", "` (for messages that list what is allowed).
    pub fn names() -> String {
        Self::ALL.map(Self::name).join(", ")
    }

    /// The kind's entry with every setting at its default, labelled by the kind (a `linear`
    /// entry then has no gain and fails validation, saying so).
    pub fn default_config(self) -> ControllerConfig {
        match self {
            ControllerKind::Energy => ControllerConfig::Energy {
                label: None,
                k_e: EnergyBased::DEFAULT_K_E,
                k_e_mode: KeMode::Plain,
                feedforward: Feedforward::None,
            },
            ControllerKind::Lqr => ControllerConfig::Lqr {
                label: None,
                feedforward: Feedforward::None,
            },
            ControllerKind::PolePlacement => ControllerConfig::PolePlacement {
                label: None,
                poles: None,
                allow_unstable: false,
                feedforward: Feedforward::None,
            },
            ControllerKind::OpenLoop => ControllerConfig::OpenLoop {
                label: None,
                inputs: None,
                rotor_speeds: None,
            },
            ControllerKind::Geometric => ControllerConfig::Geometric {
                label: None,
                k_x: AxisGain::Scalar(GEOMETRIC_DEFAULTS[0]),
                k_v: AxisGain::Scalar(GEOMETRIC_DEFAULTS[1]),
                k_r: AxisGain::Scalar(GEOMETRIC_DEFAULTS[2]),
                k_omega: AxisGain::Scalar(GEOMETRIC_DEFAULTS[3]),
                angular_feedforward: super::geometric::AngularFeedforward::Exact,
            },
            ControllerKind::Linear => ControllerConfig::Linear {
                label: None,
                gain: None,
                u0: None,
                feedforward: Feedforward::None,
            },
            ControllerKind::Custom => ControllerConfig::Custom { label: None },
        }
    }
}

impl std::fmt::Display for ControllerKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// How the `k_e` of an energy-based entry is read.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum KeMode {
    /// `K_E = k_e`, the paper's gain (units 1/(J s), as in eq. (10)).
    #[default]
    Plain,
    /// `K_E = k_e · k_ż / (m g (R⁻¹)₀₀)` with `k_ż` the design's vertical velocity gain: `k_e`
    /// is then the reciprocal of the altitude error (m) up to which the vertical damping stays
    /// positive (docs/model.md §4.5), so one value suits any vehicle.
    Normalized,
}

impl KeMode {
    fn is_plain(&self) -> bool {
        *self == KeMode::Plain
    }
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
    /// The pole as a complex number.
    pub fn value(self) -> Complex<f64> {
        match self {
            PoleSpec::Real(re) => Complex::new(re, 0.0),
            PoleSpec::Complex([re, im]) => Complex::new(re, im),
        }
    }
}

/// `[controllers.poles]` of a pole-placement entry, per channel.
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

impl PolesSpec {
    /// Validated channel poles; keys relative to the poles table (`x[2]`).
    pub fn channel_poles(&self, allow_unstable: bool) -> Result<ChannelPoles, Invalid> {
        let conv = |name: &str,
                    list: &[PoleSpec],
                    n: usize|
         -> Result<Vec<Complex<f64>>, Invalid> {
            if list.len() != n {
                return Err(Invalid::new(
                    name,
                    format!("{} poles", list.len()),
                    format!("{n} poles"),
                ));
            }
            let v: Vec<Complex<f64>> = list.iter().map(|p| p.value()).collect();
            for (i, c) in v.iter().enumerate() {
                if !(c.re.is_finite() && c.im.is_finite()) {
                    return Err(Invalid::new(format!("{name}[{i}]"), c, "finite values"));
                }
                if !(c.re < 0.0) && !allow_unstable {
                    return Err(Invalid::new(
                        format!("{name}[{i}]"),
                        c,
                        "a pole with negative real part (set allow_unstable = true to fly an unstable design on purpose)",
                    ));
                }
            }
            check_conjugates(&v)
                .map_err(|e| Invalid::new(name, e, "complex poles in conjugate pairs"))?;
            Ok(v)
        };
        Ok(ChannelPoles {
            z: conv("z", &self.z, 2)?,
            psi: conv("psi", &self.psi, 2)?,
            x: conv("x", &self.x, 4)?,
            y: conv("y", &self.y, 4)?,
        })
    }
}

/// Feed-forward of a controller along a trajectory.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Feedforward {
    /// None: the paper's laws regulate to the reference point.
    #[default]
    None,
    /// Differential flatness: regulate about the flat reference state and add the input that
    /// flies the trajectory on the model (docs/model.md §4.7).
    Flat,
}

impl Feedforward {
    fn is_none(&self) -> bool {
        *self == Feedforward::None
    }
}

fn default_k_e() -> f64 {
    EnergyBased::DEFAULT_K_E
}

/// One `[[controllers]]` entry: a control law, its settings and its label.
///
/// The label (default: the kind's name) names the output folder and every table column of the
/// flight; labels are unique within a scenario, so a scenario may fly one kind several times.
#[serde_with::skip_serializing_none]
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)]
pub enum ControllerConfig {
    /// The energy-based sub-optimal controller.
    Energy {
        /// Label (default `energy`).
        label: Option<String>,
        /// The energy gain `K_E` (>= 0; default 3).
        #[serde(default = "default_k_e")]
        k_e: f64,
        /// How `k_e` is read (default `plain`, the paper's gain).
        #[serde(default, skip_serializing_if = "KeMode::is_plain")]
        k_e_mode: KeMode,
        /// Feed-forward along a trajectory (default `none`, the paper's law).
        #[serde(default, skip_serializing_if = "Feedforward::is_none")]
        feedforward: Feedforward,
    },
    /// LQR.
    Lqr {
        /// Label (default `lqr`).
        label: Option<String>,
        /// Feed-forward along a trajectory (default `none`, the paper's law).
        #[serde(default, skip_serializing_if = "Feedforward::is_none")]
        feedforward: Feedforward,
    },
    /// Pole placement by channel.
    PolePlacement {
        /// Label (default `pole-placement`).
        label: Option<String>,
        /// Desired poles (default [`ChannelPoles::default`]).
        poles: Option<PolesSpec>,
        /// Accept poles with non-negative real part (to study an unstable design on purpose).
        #[serde(default, skip_serializing_if = "std::ops::Not::not")]
        allow_unstable: bool,
        /// Feed-forward along a trajectory (default `none`, the paper's law).
        #[serde(default, skip_serializing_if = "Feedforward::is_none")]
        feedforward: Feedforward,
    },
    /// An open-loop schedule: exactly one of `inputs` (generalized inputs
    /// `[t, u, τ_ψ, τ_θ, τ_φ]`, N and N·m) or `rotor_speeds` (rotor speed commands
    /// `[t, Ω₁, Ω₂, Ω₃, Ω₄]`, rad/s, rigid-body plant only). Each row is held from its time `t`
    /// (s; times `≥ 0`, strictly increasing) until the next; before the first row the vehicle
    /// gets its hover input (hover rotor speeds). The simulator applies the schedule; the
    /// designed controller only reports the kind.
    OpenLoop {
        /// Label (default `open-loop`).
        label: Option<String>,
        /// Generalized-input schedule.
        inputs: Option<Vec<[f64; 5]>>,
        /// Rotor-speed schedule.
        rotor_speeds: Option<Vec<[f64; 5]>>,
    },
    /// The geometric tracking controller on SE(3) (docs/model.md §11): commands a body wrench.
    Geometric {
        /// Label (default `geometric`).
        label: Option<String>,
        /// Position gain `k_x` (N/m; default `16 · 4.34`).
        #[serde(default = "default_k_x")]
        k_x: AxisGain,
        /// Velocity gain `k_v` (N s/m; default `5.6 · 4.34`).
        #[serde(default = "default_k_v")]
        k_v: AxisGain,
        /// Attitude gain `k_R` (N m; default 8.81).
        #[serde(default = "default_k_r")]
        k_r: AxisGain,
        /// Angular-rate gain `k_Ω` (N m s; default 2.54).
        #[serde(default = "default_k_omega")]
        k_omega: AxisGain,
        /// Where `Ω_d`, `Ω̇_d` come from: `exact` (default, the paper's), `flat` or `none`.
        #[serde(default)]
        angular_feedforward: super::geometric::AngularFeedforward,
    },
    /// A linear state feedback `u = u₀ − K x̄` with a given gain: `gain` is `K`, 4 rows (the
    /// inputs `u, τ_ψ, τ_θ, τ_φ`, N and N·m) of 12 values (the state error
    /// `x y z ψ θ φ` and their rates, m, rad, m/s, rad/s), as `quadctl gains --format json`
    /// prints `K`; `u0` the input at zero error `[u, τ_ψ, τ_θ, τ_φ]` (default the design
    /// model's hover input `[m g, 0, 0, 0]`). Same error as LQR (wrapped yaw and roll, the
    /// heading frame with the `rigid-body` thrust model); no Lyapunov function.
    Linear {
        /// Label (default `linear`).
        label: Option<String>,
        /// The gain `K` (4 rows of 12; required).
        gain: Option<Vec<Vec<f64>>>,
        /// The input at zero error (4 values; default the hover input).
        u0: Option<Vec<f64>>,
        /// Feed-forward along a trajectory (default `none`).
        #[serde(default, skip_serializing_if = "Feedforward::is_none")]
        feedforward: Feedforward,
    },
    /// A law defined outside the crate, built with [`Design::custom`]: it has only a label
    /// (default `custom`) and is never read from a file.
    #[serde(skip_deserializing)]
    Custom {
        /// Label (default `custom`).
        label: Option<String>,
    },
}

/// A gain of the geometric law: one number for every axis, or `[x, y, z]`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum AxisGain {
    /// The same gain on each axis.
    Scalar(f64),
    /// Per axis `[x, y, z]`.
    Axes([f64; 3]),
}

impl AxisGain {
    /// The gain per axis.
    pub fn axes(self) -> nalgebra::Vector3<f64> {
        match self {
            AxisGain::Scalar(k) => nalgebra::Vector3::repeat(k),
            AxisGain::Axes(k) => nalgebra::Vector3::from(k),
        }
    }

    fn check(self, key: &str) -> Result<(), Invalid> {
        for (i, k) in self.axes().iter().enumerate() {
            if !(k.is_finite() && *k > 0.0) {
                let at = match self {
                    AxisGain::Scalar(_) => key.to_string(),
                    AxisGain::Axes(_) => format!("{key}[{i}]"),
                };
                return Err(Invalid::new(
                    at,
                    k,
                    "a finite gain > 0 (one number, or [x, y, z])",
                ));
            }
        }
        Ok(())
    }
}

/// The default gains `k_x, k_v, k_R, k_Ω` of a geometric entry: Lee et al.'s for their 4.34 kg
/// vehicle (`k_x = 16 m`, `k_v = 5.6 m` with `m = 4.34`, `k_R = 8.81`, `k_Ω = 2.54`).
pub const GEOMETRIC_DEFAULTS: [f64; 4] = [16.0 * 4.34, 5.6 * 4.34, 8.81, 2.54];

fn default_k_x() -> AxisGain {
    AxisGain::Scalar(GEOMETRIC_DEFAULTS[0])
}

fn default_k_v() -> AxisGain {
    AxisGain::Scalar(GEOMETRIC_DEFAULTS[1])
}

fn default_k_r() -> AxisGain {
    AxisGain::Scalar(GEOMETRIC_DEFAULTS[2])
}

fn default_k_omega() -> AxisGain {
    AxisGain::Scalar(GEOMETRIC_DEFAULTS[3])
}

/// The gain `K` of a `linear` entry, checked: 4 rows of 12 finite values; keys `gain`,
/// `gain[i][j]`.
pub fn check_gain(rows: &[Vec<f64>]) -> Result<super::Gain, Invalid> {
    if rows.len() != 4 || rows.iter().any(|r| r.len() != 12) {
        return Err(Invalid::new(
            "gain",
            format!(
                "{} rows of lengths {:?}",
                rows.len(),
                rows.iter().map(Vec::len).collect::<Vec<_>>()
            ),
            "4 rows (inputs u, tau_psi, tau_theta, tau_phi) of 12 values (state x y z psi theta phi and their rates), as `quadctl gains --format json` prints K",
        ));
    }
    for (i, r) in rows.iter().enumerate() {
        for (j, v) in r.iter().enumerate() {
            if !v.is_finite() {
                return Err(Invalid::new(
                    format!("gain[{i}][{j}]"),
                    v,
                    format!(
                        "a finite number (row {i} = input {}, column {j} = state {})",
                        crate::model::INPUT_NAMES[i],
                        crate::model::STATE_NAMES[j]
                    ),
                ));
            }
        }
    }
    Ok(super::Gain::from_fn(|i, j| rows[i][j]))
}

/// A `linear` entry's `K` and `u₀` ([`ControllerConfig::given_gain`]).
fn linear_gain(
    gain: &Option<Vec<Vec<f64>>>,
    u0: &Option<Vec<f64>>,
    model: &Quadrotor,
) -> Result<(super::Gain, crate::model::Input), Invalid> {
    let k = check_gain(gain.as_deref().unwrap_or_default())?;
    let u0 = match u0 {
        Some(u0) => check_u0(u0)?,
        None => model.hover_input(),
    };
    Ok((k, u0))
}

/// The input at zero error `u0` of a `linear` entry, checked: 4 finite values.
pub fn check_u0(u0: &[f64]) -> Result<crate::model::Input, Invalid> {
    if u0.len() != 4 {
        return Err(Invalid::new(
            "u0",
            format!("{} values", u0.len()),
            "4 values [u, tau_psi, tau_theta, tau_phi] (N, N m)",
        ));
    }
    for (i, v) in u0.iter().enumerate() {
        crate::validate::finite(&format!("u0[{i}]"), *v)?;
    }
    Ok(crate::model::Input::new(u0[0], u0[1], u0[2], u0[3]))
}

/// An open-loop schedule: rows `[t, a, b, c, d]`, each held from its time `t` (s).
pub type Schedule = [[f64; 5]];

/// The controller of an open-loop entry: it reports its kind and the hover input; the
/// simulator replaces its output by the entry's schedule.
#[derive(Debug, Clone, Copy)]
pub struct OpenLoop {
    hover: crate::model::Input,
}

impl Controller for OpenLoop {
    fn kind(&self) -> ControllerKind {
        ControllerKind::OpenLoop
    }

    fn control(
        &self,
        _x: &crate::model::State,
        _x_ref: &crate::model::State,
    ) -> Result<crate::model::Input, crate::model::ModelError> {
        Ok(self.hover)
    }
}

fn check_schedule(key: &str, rows: &[[f64; 5]], speeds: bool) -> Result<(), Invalid> {
    if rows.is_empty() {
        return Err(Invalid::new(
            key,
            "an empty list",
            "at least one row [t, ...]",
        ));
    }
    let mut last = f64::NEG_INFINITY;
    for (i, r) in rows.iter().enumerate() {
        for (j, v) in r.iter().enumerate() {
            crate::validate::finite(&format!("{key}[{i}][{j}]"), *v)?;
        }
        if !(r[0] >= 0.0 && r[0] > last) {
            return Err(Invalid::new(
                format!("{key}[{i}][0]"),
                r[0],
                format!("a time >= 0 s and after the previous row's ({last} s)"),
            ));
        }
        last = r[0];
        if speeds {
            for (j, w) in r.iter().enumerate().skip(1) {
                crate::validate::non_negative(&format!("{key}[{i}][{j}]"), *w)?;
            }
        }
    }
    Ok(())
}

/// The longest label allowed.
pub const MAX_LABEL_LEN: usize = 64;

/// Checks a label used as a folder and column name: 1 to 64 characters from `A-Z a-z 0-9 . _ -`,
/// not starting with `.` or `-`.
pub fn check_label(key: &str, label: &str) -> Result<(), Invalid> {
    let ok_chars = label
        .chars()
        .all(|c| c.is_ascii_alphanumeric() || matches!(c, '.' | '_' | '-'));
    if label.is_empty()
        || label.len() > MAX_LABEL_LEN
        || !ok_chars
        || label.starts_with('.')
        || label.starts_with('-')
    {
        return Err(Invalid::new(
            key,
            format!("{label:?}"),
            format!(
                "1 to {MAX_LABEL_LEN} characters from A-Z a-z 0-9 . _ -, not starting with . or - (it names a folder)"
            ),
        ));
    }
    Ok(())
}

/// The `label` field of a [`ControllerConfig`] (every kind has one), borrowed as the entry is:
/// `label_field!(&entry)` or `label_field!(&mut entry)`.
macro_rules! label_field {
    ($entry:expr) => {
        match $entry {
            ControllerConfig::Energy { label, .. }
            | ControllerConfig::Lqr { label, .. }
            | ControllerConfig::PolePlacement { label, .. }
            | ControllerConfig::OpenLoop { label, .. }
            | ControllerConfig::Geometric { label, .. }
            | ControllerConfig::Linear { label, .. }
            | ControllerConfig::Custom { label } => label,
        }
    };
}

impl ControllerConfig {
    /// The control law.
    pub fn kind(&self) -> ControllerKind {
        match self {
            ControllerConfig::Energy { .. } => ControllerKind::Energy,
            ControllerConfig::Lqr { .. } => ControllerKind::Lqr,
            ControllerConfig::PolePlacement { .. } => ControllerKind::PolePlacement,
            ControllerConfig::OpenLoop { .. } => ControllerKind::OpenLoop,
            ControllerConfig::Geometric { .. } => ControllerKind::Geometric,
            ControllerConfig::Linear { .. } => ControllerKind::Linear,
            ControllerConfig::Custom { .. } => ControllerKind::Custom,
        }
    }

    /// The label: the one given, else the kind's name.
    pub fn label(&self) -> &str {
        let l: &Option<String> = label_field!(self);
        l.as_deref().unwrap_or(self.kind().name())
    }

    /// An energy-based entry with the plain gain `k_e` and every other setting at its default.
    pub fn energy(k_e: f64) -> ControllerConfig {
        ControllerConfig::Energy {
            label: None,
            k_e,
            k_e_mode: KeMode::Plain,
            feedforward: Feedforward::None,
        }
    }

    /// The same entry with label `label`.
    pub fn labelled(mut self, new: impl Into<String>) -> ControllerConfig {
        let l: &mut Option<String> = label_field!(&mut self);
        *l = Some(new.into());
        self
    }

    /// The entry's feed-forward.
    pub fn feedforward(&self) -> Feedforward {
        match self {
            ControllerConfig::Energy { feedforward, .. }
            | ControllerConfig::Lqr { feedforward, .. }
            | ControllerConfig::PolePlacement { feedforward, .. } => *feedforward,
            ControllerConfig::Linear { feedforward, .. } => *feedforward,
            ControllerConfig::OpenLoop { .. }
            | ControllerConfig::Geometric { .. }
            | ControllerConfig::Custom { .. } => Feedforward::None,
        }
    }

    /// The open-loop schedules `(inputs, rotor_speeds)` of an open-loop entry (`None`s for the
    /// other kinds).
    pub fn schedules(&self) -> (Option<&Schedule>, Option<&Schedule>) {
        match self {
            ControllerConfig::OpenLoop {
                inputs,
                rotor_speeds,
                ..
            } => (inputs.as_deref(), rotor_speeds.as_deref()),
            _ => (None, None),
        }
    }

    /// Whether `name` selects this entry: its label, or its kind's name.
    pub fn matches(&self, name: &str) -> bool {
        self.label() == name || self.kind().name() == name
    }

    /// Checks every setting; keys relative to the entry (`k_e`, `poles.x[1]`).
    pub fn validate(&self) -> Result<(), Invalid> {
        check_label("label", self.label())?;
        match self {
            ControllerConfig::Energy { k_e, .. } => {
                crate::validate::non_negative("k_e", *k_e)?;
            }
            ControllerConfig::Lqr { .. } => {}
            ControllerConfig::Geometric {
                k_x,
                k_v,
                k_r,
                k_omega,
                ..
            } => {
                k_x.check("k_x")?;
                k_v.check("k_v")?;
                k_r.check("k_r")?;
                k_omega.check("k_omega")?;
            }
            ControllerConfig::PolePlacement {
                poles: Some(p),
                allow_unstable,
                ..
            } => {
                p.channel_poles(*allow_unstable)
                    .map_err(|e| e.within("poles"))?;
            }
            ControllerConfig::PolePlacement { poles: None, .. } => {}
            ControllerConfig::OpenLoop {
                inputs,
                rotor_speeds,
                ..
            } => match (inputs, rotor_speeds) {
                (Some(rows), None) => check_schedule("inputs", rows, false)?,
                (None, Some(rows)) => check_schedule("rotor_speeds", rows, true)?,
                (Some(_), Some(_)) => {
                    return Err(Invalid::new(
                        "rotor_speeds",
                        "both `inputs` and `rotor_speeds` given",
                        "exactly one of `inputs` and `rotor_speeds`",
                    ));
                }
                (None, None) => {
                    return Err(Invalid::new(
                        "inputs",
                        "missing",
                        "exactly one of `inputs` ([[t, u, tau_psi, tau_theta, tau_phi], ...]) and `rotor_speeds` ([[t, w1, w2, w3, w4], ...])",
                    ));
                }
            },
            ControllerConfig::Linear { gain, u0, .. } => {
                match gain {
                    Some(rows) => check_gain(rows)?,
                    None => {
                        return Err(Invalid::new(
                            "gain",
                            "missing",
                            "the gain K: 4 rows (inputs u, tau_psi, tau_theta, tau_phi) of 12 values (state x y z psi theta phi and their rates), as `quadctl gains --format json` prints K",
                        ));
                    }
                };
                if let Some(u0) = u0 {
                    check_u0(u0)?;
                }
            }
            ControllerConfig::Custom { .. } => {
                return Err(Invalid::new(
                    "kind",
                    "custom",
                    format!(
                        "one of {} (a custom law is flown from code, through Design::custom)",
                        ControllerKind::names()
                    ),
                ));
            }
        }
        Ok(())
    }

    /// The pole-placement poles of this entry (the defaults when none are given); `None` for
    /// the other kinds.
    pub fn channel_poles(&self) -> Option<Result<ChannelPoles, Invalid>> {
        match self {
            ControllerConfig::PolePlacement {
                poles,
                allow_unstable,
                ..
            } => Some(match poles {
                Some(p) => p
                    .channel_poles(*allow_unstable)
                    .map_err(|e| e.within("poles")),
                None => Ok(ChannelPoles::default()),
            }),
            _ => None,
        }
    }

    /// A `linear` entry's gain `K` and input at zero error `u₀` on `model` (`u₀` the model's
    /// hover input `[m g, 0, 0, 0]` unless the entry gives its own), checked; `None` for the
    /// other kinds.
    pub fn given_gain(
        &self,
        model: &Quadrotor,
    ) -> Option<Result<(super::Gain, crate::model::Input), Invalid>> {
        match self {
            ControllerConfig::Linear { gain, u0, .. } => Some(linear_gain(gain, u0, model)),
            _ => None,
        }
    }

    /// The per-axis gains and the angular feed-forward of a geometric entry; `None` for the
    /// other kinds.
    pub fn geometric(
        &self,
    ) -> Option<(
        super::geometric::GeometricGains,
        super::geometric::AngularFeedforward,
    )> {
        match self {
            ControllerConfig::Geometric {
                k_x,
                k_v,
                k_r,
                k_omega,
                angular_feedforward,
                ..
            } => Some((
                super::geometric::GeometricGains {
                    k_x: k_x.axes(),
                    k_v: k_v.axes(),
                    k_r: k_r.axes(),
                    k_omega: k_omega.axes(),
                },
                *angular_feedforward,
            )),
            _ => None,
        }
    }

    /// Whether the entry designs its gain from the weights `Q`, `R` (energy-based and LQR:
    /// both solve the Riccati equation of `[weights]`; pole placement, open loop, geometric
    /// and a given gain do not read them).
    pub fn needs_weights(&self) -> bool {
        match self.kind() {
            ControllerKind::Energy | ControllerKind::Lqr => true,
            ControllerKind::PolePlacement
            | ControllerKind::OpenLoop
            | ControllerKind::Geometric
            | ControllerKind::Linear
            | ControllerKind::Custom => false,
        }
    }

    /// Designs the controller on `model` with `weights` (`None`: no `[weights]`, which an
    /// entry that [needs them](ControllerConfig::needs_weights) refuses with
    /// [`DesignError::NoWeights`]), for a plant on which any commanded thrust acts.
    pub fn design(
        &self,
        model: &Quadrotor,
        weights: Option<&Weights>,
    ) -> Result<Design, DesignError> {
        self.design_for(model, weights, None)
    }

    /// [`ControllerConfig::design`] for a plant that realizes a collective thrust only in
    /// `thrust_range` (N; `Some` for the rigid body on its rotors): the geometric law's exact
    /// feed-forward then assumes the thrust that can act
    /// ([`super::geometric::Geometric::with_thrust_range`]); the other laws do not use it.
    pub fn design_for(
        &self,
        model: &Quadrotor,
        weights: Option<&Weights>,
        thrust_range: Option<(f64, f64)>,
    ) -> Result<Design, DesignError> {
        let need = || {
            weights.ok_or(DesignError::NoWeights {
                kind: self.kind().name(),
            })
        };
        let controller: Arc<dyn Controller> = match self {
            ControllerConfig::Energy { k_e, k_e_mode, .. } => {
                Arc::new(EnergyBased::with_mode(*model, need()?, *k_e, *k_e_mode)?)
            }
            ControllerConfig::Lqr { .. } => Arc::new(LinearFeedback::lqr(model, need()?)?),
            ControllerConfig::PolePlacement { .. } => {
                let poles = match self.channel_poles() {
                    Some(Ok(p)) => p,
                    Some(Err(e)) => return Err(DesignError::Poles(e)),
                    None => ChannelPoles::default(),
                };
                Arc::new(LinearFeedback::pole_placement(model, &poles)?)
            }
            ControllerConfig::OpenLoop { .. } => Arc::new(OpenLoop {
                hover: model.hover_input(),
            }),
            ControllerConfig::Geometric { .. } => match self.geometric() {
                Some((gains, feedforward)) => {
                    let g = super::geometric::Geometric::new(model, gains, feedforward);
                    Arc::new(match thrust_range {
                        Some((lo, hi)) => g.with_thrust_range(lo, hi),
                        None => g,
                    })
                }
                None => unreachable!("a geometric entry has geometric gains"),
            },
            ControllerConfig::Linear { gain, u0, .. } => {
                let (k, u0) = linear_gain(gain, u0, model).map_err(DesignError::Entry)?;
                Arc::new(LinearFeedback::given(model, k, u0))
            }
            ControllerConfig::Custom { .. } => {
                return Err(DesignError::Entry(Invalid::new(
                    "kind",
                    "custom",
                    "an entry that can be designed (a custom law is built in code: Design::custom)",
                )));
            }
        };
        let controller: Arc<dyn Controller> = match self.feedforward() {
            Feedforward::None => controller,
            Feedforward::Flat => Arc::new(super::flat::FlatFeedforward::new(controller, *model)),
        };
        Ok(Design {
            label: self.label().to_string(),
            config: self.clone(),
            controller,
        })
    }
}

/// A designed controller with the entry it came from.
#[derive(Clone)]
pub struct Design {
    /// The entry's label.
    pub label: String,
    /// The entry.
    pub config: ControllerConfig,
    /// The controller, ready to fly.
    pub controller: Arc<dyn Controller>,
}

impl Design {
    /// A law defined outside the crate, ready to fly with [`crate::runner::fly`] and the other
    /// functions that take a [`Design`]: its outputs name it `label` and kind
    /// [`ControllerKind::Custom`] (whatever `controller.kind()` reports). The label must be
    /// one [`check_label`] accepts, since it names a folder.
    pub fn custom(
        label: impl Into<String>,
        controller: Arc<dyn Controller>,
    ) -> Result<Design, Invalid> {
        let label = label.into();
        check_label("label", &label)?;
        Ok(Design {
            config: ControllerConfig::Custom {
                label: Some(label.clone()),
            },
            label,
            controller,
        })
    }
}

impl std::fmt::Debug for Design {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Design")
            .field("label", &self.label)
            .field("config", &self.config)
            .finish_non_exhaustive()
    }
}

/// `[weights]`: `Q` and `R`, each as a diagonal or a full matrix (exactly one of each).
#[serde_with::skip_serializing_none]
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WeightsConfig {
    /// Diagonal of Q (12 entries).
    pub q_diag: Option<Vec<f64>>,
    /// Full Q (12 rows of 12).
    pub q: Option<Vec<Vec<f64>>>,
    /// Diagonal of R (4 entries).
    pub r_diag: Option<Vec<f64>>,
    /// Full R (4 rows of 4).
    pub r: Option<Vec<Vec<f64>>>,
}

fn matrix<const N: usize>(
    key_diag: &str,
    key_full: &str,
    diag: &Option<Vec<f64>>,
    full: &Option<Vec<Vec<f64>>>,
) -> Result<nalgebra::DMatrix<f64>, Invalid> {
    use crate::validate::finite;
    match (diag, full) {
        (Some(_), Some(_)) => Err(Invalid::new(
            key_full,
            "both given",
            format!("exactly one of `{key_diag}` and `{key_full}`"),
        )),
        (None, None) => Err(Invalid::new(
            key_diag,
            "missing",
            format!("exactly one of `{key_diag}` ({N} entries) and `{key_full}` ({N}x{N})"),
        )),
        (Some(d), None) => {
            if d.len() != N {
                return Err(Invalid::new(
                    key_diag,
                    format!("{} entries", d.len()),
                    format!("{N} entries"),
                ));
            }
            for (i, v) in d.iter().enumerate() {
                finite(&format!("{key_diag}[{i}]"), *v)?;
            }
            Ok(nalgebra::DMatrix::from_diagonal(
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
                return Err(Invalid::new(
                    key_full,
                    shape,
                    format!("{N} rows of {N} entries"),
                ));
            }
            for (i, r) in rows.iter().enumerate() {
                for (j, v) in r.iter().enumerate() {
                    finite(&format!("{key_full}[{i}][{j}]"), *v)?;
                }
            }
            Ok(nalgebra::DMatrix::from_fn(N, N, |i, j| rows[i][j]))
        }
    }
}

impl WeightsConfig {
    /// The paper's weights for case 1 or 2, as a file would give them.
    pub fn from_weights(w: &Weights) -> WeightsConfig {
        let is_diag = |m: &nalgebra::DMatrix<f64>| {
            (0..m.nrows()).all(|i| (0..m.ncols()).all(|j| i == j || m[(i, j)] == 0.0))
        };
        let q = nalgebra::DMatrix::from_fn(12, 12, |i, j| w.q[(i, j)]);
        let r = nalgebra::DMatrix::from_fn(4, 4, |i, j| w.r[(i, j)]);
        let diag = |m: &nalgebra::DMatrix<f64>| m.diagonal().iter().copied().collect::<Vec<_>>();
        let rows = |m: &nalgebra::DMatrix<f64>| {
            (0..m.nrows())
                .map(|i| m.row(i).iter().copied().collect())
                .collect::<Vec<Vec<f64>>>()
        };
        let (q_diag, q_full) = if is_diag(&q) {
            (Some(diag(&q)), None)
        } else {
            (None, Some(rows(&q)))
        };
        let (r_diag, r_full) = if is_diag(&r) {
            (Some(diag(&r)), None)
        } else {
            (None, Some(rows(&r)))
        };
        WeightsConfig {
            q_diag,
            q: q_full,
            r_diag,
            r: r_full,
        }
    }

    /// The validated weights; keys relative to `[weights]`.
    pub fn validate(&self) -> Result<Weights, Invalid> {
        let q = matrix::<12>("q_diag", "q", &self.q_diag, &self.q)?;
        let r = matrix::<4>("r_diag", "r", &self.r_diag, &self.r)?;
        let qkey = if self.q.is_some() { "q" } else { "q_diag" };
        let rkey = if self.r.is_some() { "r" } else { "r_diag" };
        use crate::linalg::riccati::RiccatiError as E;
        crate::linalg::riccati::check_weights(&q, &r).map_err(|e| match e {
            E::QNotSymmetric { .. } | E::QIndefinite { .. } => {
                Invalid::new(qkey, &e, "a symmetric positive semi-definite 12x12 matrix")
            }
            _ => Invalid::new(rkey, &e, "a symmetric positive definite 4x4 matrix"),
        })?;
        Ok(Weights {
            q: crate::model::StateMatrix::from_fn(|i, j| q[(i, j)]),
            r: nalgebra::Matrix4::from_fn(|i, j| r[(i, j)]),
        })
    }
}
