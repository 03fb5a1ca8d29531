//! Scenario files (TOML): one file describes a whole experiment. The schema is documented in
//! `docs/scenarios.md`; every table denies unknown keys.
//!
//! - [`schema`]: the file as written ([`ScenarioFile`]), made of the domain types' own tables;
//! - [`overrides`]: `--set KEY=VALUE` edits of the document before validation;
//! - [`load`]: reading a file (size cap, encoding), parsing, overrides, diagnostics;
//! - [`diagnostic`]: rendering an error at its place in the file;
//! - this module: the validated [`Scenario`], which holds only validated domain values and the
//!   designed controllers, and never changes after validation (the `with_*` methods return a
//!   new, re-validated scenario).
//!
//! ```
//! use quadctl::scenario::Scenario;
//!
//! let text = r#"
//! name = "hover"
//! [simulation]
//! dt = 0.01
//! control_period = 0.02
//! duration = 5.0
//! [reference.z]
//! initial = 1.0
//! [weights]
//! q_diag = [5, 5, 250, 5, 50, 50, 5, 5, 5, 5, 5, 5]
//! r_diag = [1e4, 1e4, 1e4, 1e4]
//! [[controllers]]
//! kind = "energy"
//! label = "ke0"
//! k_e = 0.0
//! [[controllers]]
//! kind = "energy"
//! "#;
//! let s = Scenario::from_toml(text).unwrap();
//! assert_eq!(s.sim().steps, 500);
//! assert_eq!(s.sim().control_every, 2);
//! let labels: Vec<&str> = s.designs().iter().map(|d| d.label.as_str()).collect();
//! assert_eq!(labels, ["ke0", "energy"]);
//! // A bad value is named by its key path.
//! let err = Scenario::from_toml(&text.replace("duration = 5.0", "duration = -5.0")).unwrap_err();
//! assert!(err.to_string().contains("simulation.duration"));
//! ```

pub mod analysis;
pub mod diagnostic;
pub mod host;
pub mod load;
pub mod memo;
pub mod overrides;
pub mod schema;
pub mod units;

pub use load::LoadError;
pub use memo::Memo;
pub use overrides::{KeyPath, Override, OverrideError};
pub use schema::ScenarioFile;

use crate::control::{ControllerConfig, Design, DesignError, Weights, config::WeightsConfig};
use crate::metrics::GustWindow;
use crate::model::{Params, Quadrotor, State};
use crate::plant::{RigidBody, Sensors, Vehicle};
use crate::sim::reference::{Reference, ReferenceConfig};
use crate::sim::{PlantConfig, PlantKind, Simulation};
use crate::validate::Invalid;
use crate::wind::{Aero, Wind};
use std::ops::Range;
use std::sync::{Arc, OnceLock};
use thiserror::Error;

/// An error in a scenario.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum ScenarioError {
    /// TOML syntax, an unknown key, a wrong type or a missing key (from the parser).
    #[error("{message}")]
    Parse {
        /// The parser's message.
        message: String,
        /// Byte range in the text, where known.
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
    /// An override cannot be applied.
    #[error(transparent)]
    Override(#[from] OverrideError),
    /// An override made the scenario invalid.
    #[error("--set {set}: {error}")]
    InOverride {
        /// The override as given.
        set: String,
        /// What is wrong.
        error: Box<ScenarioError>,
    },
}

impl ScenarioError {
    /// A parser error: its message (with the nearest valid name for an unknown key or variant,
    /// "did you mean `peak`?") and its place.
    pub fn from_toml(e: &toml::de::Error) -> ScenarioError {
        ScenarioError::Parse {
            message: diagnostic::teach(e.message().trim()),
            span: e.span(),
        }
    }

    /// The key path the error is about, where known.
    pub fn key(&self) -> Option<&str> {
        match self {
            ScenarioError::Invalid { key, .. } => Some(key),
            ScenarioError::InOverride { error, .. } => error.key(),
            _ => None,
        }
    }
}

fn load_parse(e: &toml::de::Error) -> ScenarioError {
    ScenarioError::from_toml(e)
}

impl From<Invalid> for ScenarioError {
    fn from(e: Invalid) -> Self {
        ScenarioError::Invalid {
            key: e.key,
            found: e.found,
            allowed: e.allowed,
        }
    }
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

/// A validated scenario, ready to fly: validated domain values and the designed controllers.
#[derive(Clone)]
pub struct Scenario {
    file: ScenarioFile,
    source: Source,
    model: Quadrotor,
    sim: Simulation,
    x0: State,
    reference: Reference,
    wind: Arc<Wind>,
    aero: Aero,
    weights: Option<Weights>,
    designs: Vec<Design>,
    damping_bound: Option<f64>,
    largest_climb: f64,
    vehicle: Vehicle,
    body: Option<RigidBody>,
    rotors0: [f64; 4],
    sensors: Option<Sensors>,
    analysis: analysis::AnalysisSettings,
}

impl std::fmt::Debug for Scenario {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Scenario")
            .field("name", &self.file.name)
            .field("hash", &self.hash())
            .field("model", &self.model)
            .field("sim", &self.sim)
            .field("controllers", &self.file.controllers)
            .finish_non_exhaustive()
    }
}

/// The TOML a scenario was validated from, and its document, each made from the other on
/// first use: a scenario read from a file holds its text; one a study varies holds neither
/// until asked (its text is then its validated file written as TOML).
#[derive(Clone, Default)]
struct Source {
    text: OnceLock<Arc<str>>,
    doc: OnceLock<Arc<toml::Table>>,
    hash: OnceLock<String>,
}

impl Source {
    fn of_text(text: &str) -> Source {
        let s = Source::default();
        let _ = s.text.set(Arc::from(text));
        s
    }
}

/// What a validation may take from elsewhere instead of computing it: designs and wind fields
/// from a memo ([`Memo`]); with `design` false the entries are checked but not designed (the
/// scenario's [`Scenario::designs`] is then empty: a study with `design = "nominal"` flies
/// its base scenario's designs).
#[derive(Clone, Copy)]
struct Reuse<'a> {
    memo: Option<&'a Memo>,
    design: bool,
}

impl Reuse<'_> {
    const NONE: Reuse<'static> = Reuse {
        memo: None,
        design: true,
    };
}

fn within(e: Invalid, table: &str) -> ScenarioError {
    e.within(table).into()
}

/// The key to blame for a design failure: an extreme vehicle parameter, else the weight
/// matrix the error points at, else the controller entry.
fn design_key(file: &ScenarioFile, v: &Params, index: usize, e: &DesignError) -> String {
    use crate::linalg::riccati::RiccatiError as R;
    let extreme = |v: f64| !(1e-12..=1e12).contains(&v.abs());
    for (k, x) in v.named() {
        if extreme(x) {
            return format!("vehicle.{k}");
        }
    }
    // A weight's key (the full matrix's where given, else the diagonal's) and whether a
    // non-zero entry of it is extreme.
    let weight = |name: &str, diag: &Option<Vec<f64>>, full: &Option<Vec<Vec<f64>>>| {
        let key = if full.is_some() {
            format!("weights.{name}")
        } else {
            format!("weights.{name}_diag")
        };
        let entries = diag.iter().flatten().chain(full.iter().flatten().flatten());
        (key, entries.filter(|x| **x != 0.0).any(|x| extreme(*x)))
    };
    let none = WeightsConfig::default();
    let w = file.weights.as_ref().unwrap_or(&none);
    let (qkey, q_extreme) = weight("q", &w.q_diag, &w.q);
    let (rkey, r_extreme) = weight("r", &w.r_diag, &w.r);
    match e {
        DesignError::Place { channel, .. } => format!("controllers[{index}].poles.{channel}"),
        DesignError::Poles(inv) | DesignError::Entry(inv) => {
            format!("controllers[{index}].{}", inv.key)
        }
        DesignError::InvalidParameter { field, .. } => format!("controllers[{index}].{field}"),
        DesignError::Riccati(R::RNotPositiveDefinite { .. }) => rkey,
        DesignError::Riccati(R::QIndefinite { .. } | R::QNotSymmetric { .. }) => qkey,
        DesignError::Riccati(R::NotDetectable { .. }) => qkey,
        _ if r_extreme => rkey,
        _ if q_extreme => qkey,
        _ => format!("controllers[{index}]"),
    }
}

/// The collective thrust the plant can realize (N), for the designs that need it: the rotors'
/// zero-torque range on the rigid body flown through its rotors; `None` (any thrust acts) with
/// `actuation = "wrench"` and on the design model.
fn realizable_thrust(
    body: Option<&RigidBody>,
    actuation: crate::sim::Actuation,
) -> Option<(f64, f64)> {
    match (body, actuation) {
        (Some(b), crate::sim::Actuation::Rotors) => Some(b.allocator().collective_range()),
        _ => None,
    }
}

impl Scenario {
    /// The collective-thrust range the designs were made for ([`ControllerConfig::design_for`]):
    /// `Some` on the rigid body's rotors, `None` where any commanded thrust acts.
    pub fn thrust_range(&self) -> Option<(f64, f64)> {
        realizable_thrust(self.body.as_ref(), self.file.plant.actuation)
    }

    /// Parses and validates scenario text.
    pub fn from_toml(text: &str) -> Result<Scenario, ScenarioError> {
        load::from_text(text, &[])
    }

    /// Validates a parsed file; `text` is the TOML it was read from (kept for
    /// [`Scenario::to_toml`] and hashed).
    pub fn validate(file: ScenarioFile, text: &str) -> Result<Scenario, ScenarioError> {
        Self::validate_with(file, Source::of_text(text), Reuse::NONE)
    }

    fn validate_with(
        file: ScenarioFile,
        source: Source,
        reuse: Reuse<'_>,
    ) -> Result<Scenario, ScenarioError> {
        if file.name.trim().is_empty() {
            return Err(Invalid::new("name", "\"\"", "a non-empty name").into());
        }
        // The design model: the vehicle's mass properties (preset and overrides) with the
        // thrust model. The rotor keys are only checked when the rigid-body plant flies.
        let vehicle = file.vehicle.resolved().map_err(|e| within(e, "vehicle"))?;
        let params = {
            use crate::validate::positive;
            let v = &vehicle;
            let p = |k: &str, x: f64| positive(k, x).map_err(|e| within(e, "vehicle"));
            Params {
                mass: p("mass", v.mass)?,
                ixx: p("ixx", v.inertia[0])?,
                iyy: p("iyy", v.inertia[1])?,
                izz: p("izz", v.inertia[2])?,
                g: p("g", v.g)?,
            }
        };
        let model = Quadrotor::from_params(params, file.vehicle.thrust_model);
        if file.plant.actuation == crate::sim::Actuation::Wrench
            && file.plant.kind != PlantKind::RigidBody
        {
            return Err(Invalid::new(
                "plant.actuation",
                "\"wrench\"",
                "\"rotors\" with [plant] kind = \"model\" (actuation = \"wrench\" needs kind = \"rigid-body\")",
            )
            .into());
        }
        let body = match file.plant.kind {
            PlantKind::Model => None,
            PlantKind::RigidBody => Some(
                file.vehicle
                    .rigid_body()
                    .map_err(|e| within(e, "vehicle"))?,
            ),
        };
        let mut sim = file
            .simulation
            .validate()
            .map_err(|e| within(e, "simulation"))?;
        sim.envelope = file
            .envelope
            .validate()
            .map_err(|e| within(e, "envelope"))?;
        let analysis = file
            .analysis
            .validate()
            .map_err(|e| within(e, "analysis"))?;
        let duration = sim.steps as f64 * sim.dt;
        let x0 = file
            .initial
            .validate(sim.singularity_guard)
            .map_err(|e| within(e, "initial"))?;
        let reference = file
            .reference
            .validate(duration, sim.singularity_guard)
            .map_err(|e| within(e, "reference"))?;
        file.wind
            .validate(duration, sim.dt)
            .map_err(|e| within(e, "wind"))?;
        file.aero.validate().map_err(|e| within(e, "aero"))?;
        let aero = file.aero;
        let rotors0 = match (&body, file.initial.rotor_speeds) {
            (Some(b), Some(w)) => {
                let r = &b.vehicle().rotors;
                for (i, wi) in w.iter().enumerate() {
                    if !(*wi >= r.rotor_speed_min && *wi <= r.rotor_speed_max) {
                        return Err(Invalid::new(
                            format!("initial.rotor_speeds[{i}]"),
                            wi,
                            format!(
                                "a speed in [rotor_speed_min, rotor_speed_max] = [{}, {}] rad/s",
                                r.rotor_speed_min, r.rotor_speed_max
                            ),
                        )
                        .into());
                    }
                }
                w
            }
            (Some(b), None) => b.hover_rotor_speeds(),
            (None, _) => [0.0; 4],
        };
        let sensors = match &file.sensors {
            Some(cfg) => {
                Some(Sensors::new(cfg, file.simulation.seed).map_err(|e| within(e, "sensors"))?)
            }
            None => None,
        };
        let weights = match &file.weights {
            Some(w) => Some(
                match reuse.memo {
                    Some(m) => m.weights(w),
                    None => w.validate(),
                }
                .map_err(|e| within(e, "weights"))?,
            ),
            None => None,
        };
        file.metrics
            .validate(duration)
            .map_err(|e| within(e, "metrics"))?;
        if file.controllers.is_empty() {
            return Err(Invalid::new(
                "controllers",
                "an empty list",
                "at least one [[controllers]] entry",
            )
            .into());
        }
        let thrust_range = realizable_thrust(body.as_ref(), file.plant.actuation);
        let mut designs: Vec<Design> = Vec::with_capacity(file.controllers.len());
        for (i, c) in file.controllers.iter().enumerate() {
            let key = format!("controllers[{i}]");
            c.validate().map_err(|e| within(e, &key))?;
            if body.is_none() && c.schedules().1.is_some() {
                return Err(Invalid::new(
                    format!("{key}.rotor_speeds"),
                    "a rotor-speed schedule with the model plant",
                    "`inputs` (generalized inputs), or [plant] kind = \"rigid-body\" (the model has no rotors)",
                )
                .into());
            }
            if let Some(j) = file.controllers[..i]
                .iter()
                .position(|d| d.label() == c.label())
            {
                return Err(Invalid::new(
                    format!("{key}.label"),
                    format!("{:?}", c.label()),
                    format!(
                        "a label no other entry has (controllers[{j}] is labelled {:?} too; give one a `label`)",
                        c.label()
                    ),
                )
                .into());
            }
            if weights.is_none() && c.needs_weights() {
                return Err(Invalid::new(
                    format!("{key}.kind"),
                    format!(
                        "\"{}\" (label {:?}), which designs its gain from the weights Q and R, and the scenario has no `weights` table",
                        c.kind().name(),
                        c.label()
                    ),
                    "a [weights] table (exactly one of `q_diag` (12 entries) and `q` (12x12), and exactly one of `r_diag` (4 entries) and `r` (4x4)), or a kind that does not read it (pole-placement, open-loop, geometric, linear)",
                )
                .into());
            }
            if !reuse.design {
                continue;
            }
            let d = match reuse.memo {
                Some(m) => m.design(&model, weights.as_ref(), thrust_range, c),
                None => c.design_for(&model, weights.as_ref(), thrust_range),
            };
            let d = d.map_err(|e| {
                ScenarioError::from(Invalid::new(
                    design_key(&file, &model.params(), i, &e),
                    "a design that fails",
                    format!("a controller that can be designed: {e}"),
                ))
            })?;
            let kind = d.controller.command_kind();
            if !file.plant.accepts().contains(&kind) {
                return Err(Invalid::new(
                    format!("{key}.kind"),
                    format!(
                        "\"{}\", which commands {}",
                        d.controller.kind().name(),
                        kind.name()
                    ),
                    format!(
                        "a controller whose command the plant {} accepts ({})",
                        file.plant.describe(),
                        crate::control::CommandKind::names(file.plant.accepts())
                    ),
                )
                .into());
            }
            designs.push(d);
        }
        let seed = file.simulation.seed;
        let build = || file.wind.build(duration, sim.dt, seed);
        let wind = match reuse.memo {
            Some(m) => m.wind((&file.wind, duration, sim.dt, seed), build),
            None => build().map(Arc::new),
        }
        .map_err(|e| match e {
            crate::wind::WindError::Invalid(i) => within(i, "wind"),
            other => ScenarioError::from(Invalid::new(
                "wind",
                "a turbulence model that cannot be discretized",
                other.to_string(),
            )),
        })?;
        let damping_bound = designs
            .iter()
            .filter_map(|d| d.controller.damping_bound())
            .reduce(f64::min);
        let largest_climb = ReferenceConfig::largest_climb(&reference, x0[2]);
        Ok(Scenario {
            source,
            file,
            model,
            sim,
            x0,
            reference,
            wind,
            aero,
            weights,
            designs,
            damping_bound,
            largest_climb,
            vehicle,
            body,
            rotors0,
            sensors,
            analysis,
        })
    }

    /// Reads and validates a scenario file with overrides applied ([`load::load`]).
    pub fn load(path: &std::path::Path, overrides: &[Override]) -> Result<Scenario, LoadError> {
        load::load(path, overrides)
    }

    /// A new scenario with `overrides` applied to this one's document and validated again.
    /// The document is not parsed again, and the designs and wind field whose inputs the
    /// overrides leave unchanged are this scenario's (no Riccati equation solved again for
    /// `wind.peak`). An error is reported as reading the text with the overrides reports it
    /// ([`load::from_text`]: the override to blame, the place in the file).
    pub fn with_overrides(&self, overrides: &[Override]) -> Result<Scenario, ScenarioError> {
        let memo = Memo::of(self);
        self.vary(overrides, &memo, true, true)
            .or_else(|_| load::from_text(self.to_toml(), overrides))
    }

    /// [`Scenario::with_overrides`] for a study's sample: designs and wind fields from `memo`
    /// (shared by the samples), no design at all without `design` (the scenario's
    /// [`Scenario::designs`] is then empty), and no TOML text written unless asked for
    /// ([`Scenario::to_toml`] is then the validated file written as TOML). Errors are
    /// [`Scenario::with_overrides`]'s.
    pub fn with_overrides_memo(
        &self,
        overrides: &[Override],
        memo: &Memo,
        design: bool,
    ) -> Result<Scenario, ScenarioError> {
        self.vary(overrides, memo, design, false)
            .or_else(|_| load::from_text(self.to_toml(), overrides))
    }

    /// The overrides applied to this scenario's document (parsed once and kept), the result
    /// read as a [`ScenarioFile`] straight from the document (no TOML text in between) and
    /// validated reusing `memo`. With `text`, the result holds its text as
    /// [`load::from_text`] writes it. Errors are plain (see [`Scenario::with_overrides`]).
    fn vary(
        &self,
        overrides: &[Override],
        memo: &Memo,
        design: bool,
        text: bool,
    ) -> Result<Scenario, ScenarioError> {
        let mut doc: toml::Table = (*self.doc()?).clone();
        overrides::apply_all_in_place(&mut doc, overrides)?;
        let source = Source::default();
        if text {
            let t = toml::to_string(&doc).map_err(|e| ScenarioError::Parse {
                message: e.to_string(),
                span: None,
            })?;
            let _ = source.text.set(Arc::from(t));
        }
        let file: ScenarioFile =
            toml::Value::Table(doc)
                .try_into()
                .map_err(|e: toml::de::Error| ScenarioError::Parse {
                    message: e.message().to_string(),
                    span: None,
                })?;
        let reuse = Reuse {
            memo: Some(memo),
            design,
        };
        Scenario::validate_with(file, source, reuse)
    }

    /// The document of [`Scenario::to_toml`] (parsed on first use, then kept).
    fn doc(&self) -> Result<Arc<toml::Table>, ScenarioError> {
        if let Some(d) = self.source.doc.get() {
            return Ok(d.clone());
        }
        let d: toml::Table = toml::from_str(self.to_toml()).map_err(|e| load_parse(&e))?;
        Ok(self.source.doc.get_or_init(|| Arc::new(d)).clone())
    }

    /// A new scenario that also flies `c` (validated again).
    pub fn with_controller(&self, c: ControllerConfig) -> Result<Scenario, ScenarioError> {
        let mut f = self.file.clone();
        f.controllers.push(c);
        Self::from_file(f)
    }

    /// A new scenario flying only the entries `keep` selects (validated again).
    pub fn with_controllers(
        &self,
        keep: impl Fn(&ControllerConfig) -> bool,
    ) -> Result<Scenario, ScenarioError> {
        let mut f = self.file.clone();
        f.controllers.retain(keep);
        Self::from_file(f)
    }

    /// A new scenario whose runs end at `duration` (s), a whole multiple of `dt`. Reference
    /// steps after the new end (which could never apply) are dropped.
    pub fn with_duration(&self, duration: f64) -> Result<Scenario, ScenarioError> {
        let mut f = self.file.clone();
        f.simulation.duration = duration;
        if let Some(r) = f.reference.steps_mut() {
            for c in [
                &mut r.x,
                &mut r.y,
                &mut r.z,
                &mut r.psi,
                &mut r.theta,
                &mut r.phi,
            ]
            .into_iter()
            .flatten()
            {
                c.steps.retain(|s| s[0] <= duration);
            }
            if let Some(w) = &mut r.waypoints {
                w.retain(|w| w[0] <= duration);
            }
        }
        Self::from_file(f)
    }

    /// Validates a file built in code (its TOML text is generated for hashing and output).
    pub fn from_file(file: ScenarioFile) -> Result<Scenario, ScenarioError> {
        let text = toml::to_string(&file).map_err(|e| ScenarioError::Parse {
            message: e.to_string(),
            span: None,
        })?;
        Scenario::validate(file, &text)
    }

    /// The TOML this scenario was validated from (the file as given, or the document after
    /// overrides): writing it beside results lets any result folder be re-run as it stands.
    pub fn to_toml(&self) -> &str {
        self.source.text.get_or_init(|| {
            let t = self
                .file
                .to_toml()
                .unwrap_or_else(|e| format!("# the scenario could not be written as TOML: {e}\n"));
            Arc::from(t)
        })
    }

    /// The validated file (a copy of the configuration).
    pub fn file(&self) -> &ScenarioFile {
        &self.file
    }

    /// The validated `[analysis]` settings of `quadctl analyze`.
    pub fn analysis(&self) -> &analysis::AnalysisSettings {
        &self.analysis
    }

    /// The scenario's name.
    pub fn name(&self) -> &str {
        &self.file.name
    }

    /// Its description.
    pub fn description(&self) -> &str {
        &self.file.description
    }

    /// FNV-1a 64 hash of [`Scenario::to_toml`], hex.
    pub fn hash(&self) -> &str {
        self.source.hash.get_or_init(|| fnv1a_hex(self.to_toml()))
    }

    /// The design model (and the plant flown with `[plant] kind = "model"`).
    pub fn model(&self) -> &Quadrotor {
        &self.model
    }

    /// The `[plant]` table.
    pub fn plant(&self) -> &PlantConfig {
        &self.file.plant
    }

    /// The resolved vehicle (preset and overrides; its rotor values matter only to the
    /// rigid-body plant).
    pub fn vehicle(&self) -> &Vehicle {
        &self.vehicle
    }

    /// The validated rigid body, when `[plant] kind = "rigid-body"`.
    pub fn rigid_body(&self) -> Option<&RigidBody> {
        self.body.as_ref()
    }

    /// The rigid body's initial rotor speeds (rad/s; the hover speeds unless
    /// `[initial] rotor_speeds` is given; zeros for the model plant).
    pub fn initial_rotor_speeds(&self) -> [f64; 4] {
        self.rotors0
    }

    /// The sensors, when a `[sensors]` table is given (seeded from `simulation.seed`; each
    /// flight measures with a fresh copy).
    pub fn sensors(&self) -> Option<&Sensors> {
        self.sensors.as_ref()
    }

    /// The numerics.
    pub fn sim(&self) -> &Simulation {
        &self.sim
    }

    /// The initial state.
    pub fn x0(&self) -> &State {
        &self.x0
    }

    /// The reference.
    pub fn reference(&self) -> &Reference {
        &self.reference
    }

    /// The wind field, built once (Dryden turbulence from the seed).
    pub fn wind(&self) -> &Wind {
        &self.wind
    }

    /// The aerodynamic force model.
    pub fn aero(&self) -> &Aero {
        &self.aero
    }

    /// The weights of `[weights]` (`None` without the table, which only entries that do not
    /// [need it](ControllerConfig::needs_weights) allow).
    pub fn weights(&self) -> Option<&Weights> {
        self.weights.as_ref()
    }

    /// The weights of the cost `J`: [`Scenario::weights`], or without `[weights]`
    /// [`Weights::undefined`] (the cost is then NaN).
    pub fn cost_weights(&self) -> Weights {
        self.weights.unwrap_or_else(Weights::undefined)
    }

    /// The seed of everything random.
    pub fn seed(&self) -> u64 {
        self.file.simulation.seed
    }

    /// The controller entries, in file order.
    pub fn controllers(&self) -> &[ControllerConfig] {
        &self.file.controllers
    }

    /// The designed controllers, in file order.
    pub fn designs(&self) -> &[Design] {
        &self.designs
    }

    /// This scenario with `design` (a law of your own, [`Design::custom`]) flown after its
    /// entries' designs, as a study's custom law is ([`crate::study::Study::with_controller`]).
    /// Refused when its label is one a design already has, or when the plant does not accept
    /// what it commands.
    pub fn with_design(mut self, design: Design) -> Result<Scenario, Invalid> {
        if self.designs.iter().any(|d| d.label == design.label) {
            return Err(Invalid::new(
                "label",
                format!("{:?}", design.label),
                format!(
                    "a label no design of the scenario has (its labels: {:?})",
                    self.designs
                        .iter()
                        .map(|d| d.label.as_str())
                        .collect::<Vec<_>>()
                ),
            ));
        }
        let kind = design.controller.command_kind();
        let plant = &self.file.plant;
        if !plant.accepts().contains(&kind) {
            return Err(Invalid::new(
                "command",
                format!("{:?}, which commands {}", design.label, kind.name()),
                format!(
                    "a controller whose command the plant {} accepts ({})",
                    plant.describe(),
                    crate::control::CommandKind::names(plant.accepts())
                ),
            ));
        }
        self.designs.push(design);
        Ok(self)
    }

    /// The designs `name` selects (by label or by kind), all of them for `None`.
    pub fn select(&self, name: Option<&str>) -> Vec<&Design> {
        self.designs
            .iter()
            .filter(|d| name.is_none_or(|n| d.config.matches(n)))
            .collect()
    }

    /// The final time (s).
    pub fn duration(&self) -> f64 {
        self.sim.steps as f64 * self.sim.dt
    }

    /// The gust window `(settle, start, end)` if the wind is a gust.
    pub fn gust_window(&self) -> Option<GustWindow> {
        self.file
            .wind
            .gust_window()
            .map(|(start, end)| (0.5 * start, start, end))
    }

    /// The metrics settings.
    pub fn metrics_config(&self) -> &crate::metrics::MetricsConfig {
        &self.file.metrics
    }

    /// The smallest damping bound of the energy-based entries (m), where there are any
    /// (docs/model.md §4.5).
    pub fn damping_bound(&self) -> Option<f64> {
        self.damping_bound
    }

    /// The largest upward step of the altitude set-point (m), from the initial altitude on.
    pub fn largest_climb(&self) -> f64 {
        self.largest_climb
    }

    /// A warning when the rigid-body plant flies controllers designed with the paper's thrust
    /// model, whose thrust direction has the opposite sign of a physical vehicle's x–θ and y–φ
    /// couplings (docs/scenarios.md): such a law does not fly a physical vehicle.
    pub fn thrust_model_warning(&self) -> Option<String> {
        (self.plant().kind == PlantKind::RigidBody
            && self.model().thrust_model == crate::model::ThrustModel::Paper)
            .then(|| {
                "the rigid-body plant flies controllers designed with vehicle.thrust_model = \"paper\", whose thrust direction has the opposite sign of a physical vehicle's x-theta and y-phi couplings (docs/scenarios.md): the position loops push the wrong way and cannot fly it; set vehicle.thrust_model = \"rigid-body\"".to_string()
            })
    }

    /// A warning when the reference climbs further than an energy-based entry keeps its
    /// vertical damping positive.
    pub fn damping_warning(&self) -> Option<String> {
        let bound = self.damping_bound?;
        (self.largest_climb > bound).then(|| {
            format!(
                "the altitude set-point climbs {} m in one step, beyond the {} m up to which the energy-based law keeps its vertical damping positive (docs/model.md §4.5): expect it to lose damping or diverge while far below the set-point; lower k_e or use k_e_mode = \"normalized\"",
                crate::validate::g4(self.largest_climb),
                crate::validate::g4(bound)
            )
        })
    }
}
