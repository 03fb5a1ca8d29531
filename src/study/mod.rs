//! Studies: parameter sweeps and Monte Carlo over a base scenario, from one machine to a
//! cluster (`quadctl sweep`, `quadctl merge`; the file format and outputs are documented in
//! `docs/studies.md`).
//!
//! - [`schema`]: the study file ([`StudyFile`]) and its checks;
//! - [`sample`]: the sample layout and the seed rule (results depend on the study seed and
//!   the sample index alone);
//! - [`run`]: flying one sample, its rows and the journal line format;
//! - [`aggregate`]: per-cell statistics (type-7 quantiles);
//! - [`report`]: the `report.html` page;
//! - this module: loading ([`Study::load`]), running with a resumable journal
//!   ([`run_study`]), shards and merging ([`merge`]). The paper's claim-4 grid, flown as a
//!   study, is [`crate::reproduce::claim4`].
//!
//! A run writes `DIR/.runs.journal` (JSON lines: a header naming the study's hash, then one
//! line per finished row, flushed and fsync'd in batches), then rebuilds `runs.parquet`,
//! `runs.csv`, `study.json` and `report.html` from it, rows sorted by run index. Re-running
//! the same command after an interruption keeps the journaled rows and flies only the rest.

pub mod aggregate;
pub mod compare;
pub mod intervals;
pub mod progress;
pub mod report;
pub mod run;
pub mod sample;
pub mod schema;

pub use run::{METRICS, Row, RowStatus};
pub use sample::{KeyValue, Layout};
pub use schema::{DesignMode, Dist, GridAxis, RandomAxis, StudyFile};

use crate::output::OutputDir;
use crate::output::OutputError;
use crate::output::folder::Writer;
use crate::output::table::{ColumnType, TableWriter};
use crate::scenario::{Override, Scenario, ScenarioError, diagnostic, fnv1a_hex};
use aggregate::Stats;
use rayon::prelude::*;
use run::{Context, METRIC_COLUMNS};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::io::{BufRead, Read, Seek, Write};
use std::ops::Range;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;
use thiserror::Error;

/// The journal's file name inside the output folder.
pub const JOURNAL: &str = ".runs.journal";

/// Every file of a study folder but the traces, in the order they are written: the journal
/// (`quadctl sweep` only), the tables, `study.json`, `report.html`. The one list the output
/// protocol checks before anything is written and the writers name their files from.
pub const STUDY_FILES: [&str; 5] = [
    JOURNAL,
    "runs.csv",
    "runs.parquet",
    "study.json",
    "report.html",
];

/// The files `quadctl merge` writes: [`STUDY_FILES`] without the journal.
pub fn merged_files() -> &'static [&'static str] {
    &STUDY_FILES[1..]
}

/// The traces of `--traces`, one per run (a pattern of the output protocol).
pub const TRACES: &str = "traces/run-*.parquet";

/// Rows per Parquet row group of `runs.parquet` (fixed, so outputs do not depend on shards).
const ROW_GROUP: usize = 65_536;

/// Metrics the report plots and `study.json` compares (those present in the study).
pub const HEADLINE: [&str; 5] = [
    "rms_position_error",
    "cost_j",
    "max_position_deviation_during_gust",
    "max_abs_angle_deg.theta",
    "max_abs_angle_deg.phi",
];

/// A study could not be loaded, run or merged.
#[derive(Debug, Error)]
pub enum StudyError {
    /// The study file or its base scenario is invalid (rendered with `FILE:LINE:COL`).
    #[error("{0}")]
    Invalid(String),
    /// A varied key does not exist in the scenario schema.
    #[error("{study}: key `{key}` does not exist in the scenario schema: {reason}")]
    UnknownKey {
        /// The study file.
        study: String,
        /// The key path.
        key: String,
        /// The parser's message.
        reason: String,
    },
    /// The output folder holds a journal of another study (or another shard).
    #[error(
        "{path}: this journal belongs to another study or shard ({reason}); use another --out folder"
    )]
    ForeignJournal {
        /// The journal.
        path: String,
        /// What differs.
        reason: String,
    },
    /// Shards cannot be merged.
    #[error("cannot merge: {0}")]
    Merge(String),
    /// The output folder.
    #[error(transparent)]
    Output(#[from] OutputError),
    /// Writing a table.
    #[error("{0}")]
    Table(String),
    /// A file operation.
    #[error("{path}: {reason}")]
    Io {
        /// The file.
        path: String,
        /// The OS reason.
        reason: String,
    },
    /// The study is larger than a documented limit (`docs/studies.md`).
    #[error("{study}: {error}")]
    TooLarge {
        /// The study file (or shard folder).
        study: String,
        /// What is too large.
        error: sample::SizeError,
    },
    /// A journal line is damaged.
    #[error(
        "{path}: line {line} is not a complete journal row (the journal is damaged); run the sweep of {folder} again to fly the rows from that line on"
    )]
    DamagedJournal {
        /// The journal.
        path: String,
        /// Its folder.
        folder: String,
        /// 1-based line number.
        line: u64,
    },
    /// Rows are missing from the journal(s) when building the outputs.
    #[error("{missing} of {expected} rows are missing from the journal")]
    Incomplete {
        /// Missing rows.
        missing: u64,
        /// Expected rows.
        expected: u64,
    },
}

impl StudyError {
    /// Whether the error is about the input (exit 2) rather than a failure while working.
    pub fn is_bad_input(&self) -> bool {
        match self {
            StudyError::Invalid(_)
            | StudyError::UnknownKey { .. }
            | StudyError::ForeignJournal { .. }
            | StudyError::TooLarge { .. }
            | StudyError::DamagedJournal { .. }
            | StudyError::Merge(_) => true,
            StudyError::Output(e) => e.is_bad_input(),
            _ => false,
        }
    }
}

fn io_err(path: &Path, e: impl std::fmt::Display) -> StudyError {
    StudyError::Io {
        path: path.display().to_string(),
        reason: e.to_string(),
    }
}

/// Adjustments applied to a study file before it is resolved (for reduced runs and tests).
#[derive(Debug, Clone, Copy, Default)]
pub struct Adjust {
    /// Replace `samples`.
    pub samples: Option<u64>,
    /// Replace `limit` (run only the first N samples).
    pub limit: Option<u64>,
    /// Replace `duration` (shorten every flight, s).
    pub duration: Option<f64>,
}

/// A resolved study: its file with controller labels resolved, the layout and the base
/// scenario (with `set` applied).
#[derive(Clone)]
pub struct Study {
    /// The study file's path as given (for messages).
    pub label: String,
    /// The resolved file (`controllers` holds labels).
    pub file: StudyFile,
    /// The sample layout.
    pub layout: Layout,
    /// The base scenario with `set` applied.
    pub base: Scenario,
    /// Its full document, defaults included.
    pub base_doc: toml::Value,
    /// The designs and wind fields its samples share (the base scenario's to begin with).
    pub memo: Arc<crate::scenario::Memo>,
    /// The hash of the base scenario file as read.
    pub base_scenario_hash: String,
    /// The study's identity: FNV-1a of the resolved file (JSON) and the base scenario hash.
    pub hash: String,
    /// The laws of your own it flies besides the file's entries ([`Study::with_controller`]).
    custom: Vec<CustomLaw>,
}

/// What makes a user's law for a scenario: called with each distinct design input of a
/// study's samples ([`Study::with_controller`]); an error makes that sample's rows invalid,
/// with its message.
pub type ControllerFactory = dyn Fn(
        &Scenario,
    ) -> Result<Arc<dyn crate::control::Controller>, Box<dyn std::error::Error + Send + Sync>>
    + Send
    + Sync;

/// What a built-in design depends on, and so what a user's law is made again for: the
/// design model, the resolved vehicle (rotors included), the weights and the thrust the plant
/// can realize.
type DesignInput = (
    crate::model::Quadrotor,
    crate::plant::Vehicle,
    Option<crate::control::Weights>,
    Option<(f64, f64)>,
);

fn design_input(s: &Scenario) -> DesignInput {
    (
        *s.model(),
        *s.vehicle(),
        s.weights().copied(),
        s.thrust_range(),
    )
}

/// A law of your own in a study: its label, its factory and the designs made so far (one per
/// distinct [`DesignInput`], the last [`crate::scenario::memo::MAX_DESIGNS`] kept).
#[derive(Clone)]
pub(crate) struct CustomLaw {
    label: String,
    factory: Arc<ControllerFactory>,
    made: Arc<std::sync::Mutex<std::collections::VecDeque<(DesignInput, crate::control::Design)>>>,
}

impl CustomLaw {
    /// The law's design for scenario `s`: a kept one with the same design input, or the
    /// factory's.
    fn design(&self, s: &Scenario) -> Result<crate::control::Design, String> {
        let key = design_input(s);
        if let Ok(q) = self.made.lock()
            && let Some((_, d)) = q.iter().find(|(k, _)| *k == key)
        {
            return Ok(d.clone());
        }
        let c = (self.factory)(s).map_err(|e| format!("controller {:?}: {e}", self.label))?;
        let d = crate::control::Design::custom(&self.label, c).map_err(|e| e.to_string())?;
        if let Ok(mut q) = self.made.lock() {
            if q.len() >= crate::scenario::memo::MAX_DESIGNS {
                q.pop_front();
            }
            q.push_back((key, d.clone()));
        }
        Ok(d)
    }
}

/// Sample scenario `s` with the study's laws of your own added to its designs (a sample of a
/// `design = "nominal"` study flies the base scenario's, which have them already).
pub(crate) fn with_custom_laws(ctx: &Context<'_>, mut s: Scenario) -> Result<Scenario, String> {
    if ctx.file.design == DesignMode::Own {
        for law in ctx.custom {
            let d = law.design(&s)?;
            s = s
                .with_design(d)
                .map_err(|e| format!("controller {:?}: {e}", law.label))?;
        }
    }
    Ok(s)
}

impl std::fmt::Debug for Study {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Study")
            .field("label", &self.label)
            .field("hash", &self.hash)
            .finish_non_exhaustive()
    }
}

/// The reason when applying one override to a scenario that loads fails because its key does
/// not exist there (an unknown field, as for `controllers[1].k_e` on an LQR entry).
fn is_unknown_key(e: &ScenarioError) -> Option<String> {
    match e {
        ScenarioError::Override(o) => Some(o.to_string()),
        ScenarioError::Parse { message, .. } if message.contains("unknown field") => {
            Some(message.clone())
        }
        ScenarioError::InOverride { error, .. } => match error.as_ref() {
            ScenarioError::Parse { message, .. } if message.contains("unknown field") => {
                Some(message.clone())
            }
            ScenarioError::Override(o) => Some(o.to_string()),
            _ => None,
        },
        _ => None,
    }
}

/// Fills the `[vehicle]` table of a scenario document with the resolved values of the keys it
/// leaves to its preset or to a default, so that a relative axis scales the value the
/// scenario flies (`vehicle.mass` of `preset = "crazyflie"`).
fn resolve_vehicle(doc: &mut toml::Value, v: &crate::plant::Vehicle) {
    let Some(root) = doc.as_table_mut() else {
        return;
    };
    let table = root
        .entry("vehicle")
        .or_insert_with(|| toml::Value::Table(toml::Table::new()));
    let Some(t) = table.as_table_mut() else {
        return;
    };
    let f = toml::Value::Float;
    let arr = |x: &[f64]| toml::Value::Array(x.iter().map(|v| f(*v)).collect());
    let r = &v.rotors;
    let resolved = [
        ("mass", f(v.mass)),
        ("ixx", f(v.inertia[0])),
        ("iyy", f(v.inertia[1])),
        ("izz", f(v.inertia[2])),
        ("g", f(v.g)),
        (
            "rotor_positions",
            toml::Value::Array(r.positions.iter().map(|p| arr(p.as_slice())).collect()),
        ),
        ("rotor_directions", arr(&r.directions)),
        ("k_thrust", f(r.k_thrust)),
        ("k_torque", f(r.k_torque)),
        ("motor_time_constant", f(r.motor_time_constant)),
        ("rotor_speed_min", f(r.rotor_speed_min)),
        ("rotor_speed_max", f(r.rotor_speed_max)),
        ("drag_coefficients", arr(v.drag.frame.as_slice())),
        ("rotor_drag", arr(v.drag.rotor.as_slice())),
    ];
    for (k, val) in resolved {
        t.entry(k).or_insert(val);
    }
}

impl Study {
    /// Reads a study file and its base scenario.
    pub fn load(path: &Path, adjust: Adjust) -> Result<Study, StudyError> {
        let label = path.display().to_string();
        let text =
            crate::scenario::load::read_text(path).map_err(|e| StudyError::Invalid(e.render()))?;
        let render = |e: ScenarioError| StudyError::Invalid(diagnostic::render(&label, &text, &e));
        let mut file = StudyFile::parse(&text).map_err(render)?;
        file.validate().map_err(render)?;
        let scen = Path::new(&file.scenario);
        let scen = if scen.is_absolute() {
            scen.to_path_buf()
        } else {
            path.parent().unwrap_or(Path::new(".")).join(scen)
        };
        let base0 = Scenario::load(&scen, &[]).map_err(|e| StudyError::Invalid(e.render()))?;
        if adjust.samples.is_some() {
            file.samples = adjust.samples.unwrap_or(1);
        }
        if adjust.limit.is_some() {
            file.limit = adjust.limit;
        }
        if adjust.duration.is_some() {
            file.duration = adjust.duration;
        }
        file.validate()
            .map_err(|e| StudyError::Invalid(format!("{label}: {e}")))?;
        if file.name.is_none() {
            file.name = path.file_stem().map(|s| s.to_string_lossy().into_owned());
        }
        Study::resolve(&label, file, &base0)
    }

    /// Resolves a checked study file against its base scenario (as read, before `set`).
    pub fn resolve(
        label: &str,
        mut file: StudyFile,
        base0: &Scenario,
    ) -> Result<Study, StudyError> {
        file.validate()
            .map_err(|e| StudyError::Invalid(format!("{label}: {e}")))?;
        let mut fixed = Vec::new();
        for (k, v) in &file.set {
            fixed.push(
                Override::new(k, v.clone())
                    .map_err(|e| StudyError::Invalid(format!("{label}: `set`: {e}")))?,
            );
        }
        let mut base = base0
            .with_overrides(&fixed)
            .map_err(|e| StudyError::Invalid(format!("{label}: `set`: {}", run::describe(&e))))?;
        if let Some(d) = file.duration {
            base = base.with_duration(d).map_err(|e| {
                StudyError::Invalid(format!("{label}: `duration`: {}", run::describe(&e)))
            })?;
        }
        let mut labels: Vec<String> = Vec::new();
        if file.controllers.is_empty() {
            labels = base.designs().iter().map(|d| d.label.clone()).collect();
        } else {
            for name in &file.controllers {
                // By label only: `lqr` does not also fly an entry labelled `lqr-noff`.
                if !base.designs().iter().any(|d| d.label == *name) {
                    let have: Vec<&str> = base.designs().iter().map(|d| d.label.as_str()).collect();
                    return Err(StudyError::Invalid(format!(
                        "{label}: `controllers`: the base scenario has no controller labelled {name:?} (its labels: {have:?})"
                    )));
                }
                if !labels.contains(name) {
                    labels.push(name.clone());
                }
            }
        }
        file.controllers = labels;
        for c in &file.compare {
            if !file.controllers.contains(c) {
                return Err(StudyError::Invalid(format!(
                    "{label}: `compare`: {c:?} is not one of the study's controllers {:?}",
                    file.controllers
                )));
            }
        }
        let mut base_doc = toml::Value::try_from(base.file())
            .map_err(|e| StudyError::Invalid(format!("{label}: {e}")))?;
        resolve_vehicle(&mut base_doc, base.vehicle());
        let layout = Layout::of(&file).map_err(|error| StudyError::TooLarge {
            study: label.to_string(),
            error,
        })?;
        if layout.total == 0 {
            return Err(StudyError::Invalid(format!(
                "{label}: the study has no samples"
            )));
        }
        // Every varied key must exist in the scenario schema: try sample 0's value of each
        // key alone, then all together.
        let pt = sample::point(&file, &layout, Some(&base_doc), 0).map_err(|e| {
            StudyError::UnknownKey {
                study: label.to_string(),
                key: e.key,
                reason: e.reason,
            }
        })?;
        for (k, v) in &pt {
            let o = Override::new(k, v.clone()).map_err(|e| StudyError::UnknownKey {
                study: label.to_string(),
                key: k.clone(),
                reason: e.to_string(),
            })?;
            if let Err(e) = base.with_overrides(std::slice::from_ref(&o))
                && let Some(reason) = is_unknown_key(&e)
            {
                return Err(StudyError::UnknownKey {
                    study: label.to_string(),
                    key: k.clone(),
                    reason,
                });
            }
        }
        let json = serde_json::to_string(&file).unwrap_or_default();
        let hash = fnv1a_hex(&format!("{json}\n{}", base0.hash()));
        Ok(Study {
            label: label.to_string(),
            layout,
            memo: Arc::new(crate::scenario::Memo::of(&base)),
            base,
            base_doc,
            base_scenario_hash: base0.hash().to_string(),
            hash,
            file,
            custom: Vec::new(),
        })
    }

    /// The same study flying also a law of your own, labelled `label`: `factory` makes it for
    /// the base scenario now and for each sample's scenario (once per distinct design input:
    /// design model, vehicle, weights, realizable thrust, as the built-in designs are made;
    /// under `design = "nominal"` every sample flies the base scenario's). Its rows name it
    /// `label` (after the file's controllers, in the order added), and `compare` may not name
    /// it (the file's `compare` is checked when the file is read). Refused: a label that is
    /// not a valid folder name or that a controller of the study already has, a law the plant
    /// does not accept, and a factory that fails on the base scenario.
    pub fn with_controller(
        mut self,
        label: &str,
        factory: Arc<ControllerFactory>,
    ) -> Result<Study, StudyError> {
        let bad =
            |m: String| StudyError::Invalid(format!("{}: controller {label:?}: {m}", self.label));
        crate::control::config::check_label("label", label).map_err(|e| bad(e.to_string()))?;
        if self.file.controllers.iter().any(|c| c == label) {
            return Err(bad(format!(
                "the study already flies a controller with this label (its controllers: {:?})",
                self.file.controllers
            )));
        }
        let law = CustomLaw {
            label: label.to_string(),
            factory,
            made: Arc::default(),
        };
        let d = law.design(&self.base).map_err(bad)?;
        self.base = self.base.with_design(d).map_err(|e| bad(e.to_string()))?;
        self.file.controllers.push(label.to_string());
        self.layout = Layout::of(&self.file).map_err(|error| StudyError::TooLarge {
            study: self.label.clone(),
            error,
        })?;
        self.custom.push(law);
        let json = serde_json::to_string(&self.file).unwrap_or_default();
        self.hash = fnv1a_hex(&format!("{json}\n{}", self.base_scenario_hash));
        Ok(self)
    }

    /// The study's name.
    pub fn name(&self) -> &str {
        self.file.name.as_deref().unwrap_or("study")
    }

    fn meta(&self) -> Meta {
        Meta {
            file: self.file.clone(),
            layout: self.layout.clone(),
            study_hash: self.hash.clone(),
            base_scenario_hash: self.base_scenario_hash.clone(),
        }
    }

    /// Flies the given samples in memory (sorted by run index), on `threads` threads (all
    /// cores for `None`).
    pub fn run_in_memory(
        &self,
        samples: Range<u64>,
        threads: Option<usize>,
    ) -> Result<Vec<Row>, StudyError> {
        let ctx = self.context(None);
        let pending: Vec<u64> = samples.collect();
        let mut rows = Vec::new();
        execute(&ctx, &pending, threads, None, |r| {
            rows.extend(r);
            Ok(())
        })?;
        rows.sort_by_key(|r| r.run);
        Ok(rows)
    }

    fn context<'a>(
        &'a self,
        traces: Option<&'a (dyn Fn(u64) -> Result<PathBuf, StudyError> + Sync)>,
    ) -> Context<'a> {
        Context {
            file: &self.file,
            layout: &self.layout,
            base: &self.base,
            base_doc: &self.base_doc,
            memo: &self.memo,
            traces,
            custom: &self.custom,
        }
    }
}

/// A contiguous slice `I/N` (1-based) of the sample index.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Shard {
    /// `I`, 1..=N.
    pub index: u64,
    /// `N` >= 1.
    pub count: u64,
}

impl std::str::FromStr for Shard {
    type Err = String;
    fn from_str(s: &str) -> Result<Shard, String> {
        let bad = || format!("`{s}`: expected I/N with 1 <= I <= N, e.g. 2/8");
        let (i, n) = s.split_once('/').ok_or_else(bad)?;
        let (index, count): (u64, u64) = (
            i.trim().parse().map_err(|_| bad())?,
            n.trim().parse().map_err(|_| bad())?,
        );
        if !(1 <= index && index <= count) {
            return Err(bad());
        }
        Ok(Shard { index, count })
    }
}

impl Shard {
    /// The whole study.
    pub const ALL: Shard = Shard { index: 1, count: 1 };

    /// The samples of this shard among `total`: `[⌊total·(I−1)/N⌋, ⌊total·I/N⌋)`.
    pub fn range(&self, total: u64) -> Range<u64> {
        let at = |i: u64| ((total as u128 * i as u128) / self.count as u128) as u64;
        at(self.index - 1)..at(self.index)
    }
}

/// How to run a study.
#[derive(Debug, Clone)]
pub struct RunOptions {
    /// The output folder.
    pub out: PathBuf,
    /// The slice to run.
    pub shard: Shard,
    /// Worker threads (all cores for `None`).
    pub threads: Option<usize>,
    /// Write decimated traces.
    pub traces: bool,
    /// Report progress on stderr: before a study of more than [`progress::LARGE_STUDY_RUNS`]
    /// runs its run count and an estimated time; then a bar on a terminal, else a plain line
    /// at most every `progress_every_s` seconds.
    pub progress: bool,
    /// Seconds between plain progress lines ([`progress::PROGRESS_EVERY_S`] by default).
    pub progress_every_s: f64,
    /// Replace the result of another command (a run, a report) in `out`.
    pub force: bool,
}

/// What a run did.
#[derive(Debug, Clone, Serialize)]
pub struct RunSummary {
    /// Rows in the outputs.
    pub runs: u64,
    /// Rows flown by this invocation.
    pub runs_executed: u64,
    /// Rows taken from the journal of an earlier, interrupted invocation.
    pub runs_resumed: u64,
    /// Rows whose flight ended early.
    pub failed: u64,
    /// Rows whose sample was invalid.
    pub invalid: u64,
    /// Wall time (s).
    pub wall_s: f64,
    /// Of which building the outputs (s).
    pub write_s: f64,
}

impl RunSummary {
    /// The one-line summary the CLI prints.
    pub fn line(&self) -> String {
        format!(
            "sweep: {} runs ({} executed, {} resumed), {} failed, {} invalid, {:.2} s ({:.1} runs/s, outputs {:.3} s)",
            self.runs,
            self.runs_executed,
            self.runs_resumed,
            self.failed,
            self.invalid,
            self.wall_s,
            if self.wall_s > 0.0 {
                self.runs_executed as f64 / self.wall_s
            } else {
                0.0
            },
            self.write_s
        )
    }
}

/// The first line of a journal.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct JournalHeader {
    quadctl_study_journal: u32,
    study_hash: String,
    base_scenario_hash: String,
    shard: [u64; 2],
    study: StudyFile,
}

/// What the outputs need (no scenario: merging works from journals alone).
#[derive(Debug, Clone)]
struct Meta {
    file: StudyFile,
    layout: Layout,
    study_hash: String,
    base_scenario_hash: String,
}

/// Whether the journal at `path` holds a whole first line (its header): a journal cut short
/// before that (zero bytes, part of the header) holds no row. A first line that does not parse
/// is left to [`read_header`] to refuse.
fn journal_has_header(path: &Path) -> Result<bool, StudyError> {
    let Ok(f) = std::fs::File::open(path) else {
        return Ok(false);
    };
    let mut head = Vec::new();
    std::io::BufReader::new(f.take(HEADER_CAP))
        .read_until(b'\n', &mut head)
        .map_err(|e| io_err(path, e))?;
    Ok(head.ends_with(b"\n") || head.len() as u64 >= HEADER_CAP)
}

/// The longest journal header read (bytes): the study file as JSON, far below this.
const HEADER_CAP: u64 = 2 * crate::scenario::load::MAX_SCENARIO_BYTES;

fn read_header(path: &Path) -> Result<(JournalHeader, u64), StudyError> {
    let f = std::fs::File::open(path).map_err(|e| io_err(path, e))?;
    let mut r = std::io::BufReader::new(f.take(HEADER_CAP));
    let mut line = String::new();
    let n = r.read_line(&mut line).map_err(|e| io_err(path, e))?;
    let h: JournalHeader =
        serde_json::from_str(line.trim_end()).map_err(|e| StudyError::ForeignJournal {
            path: path.display().to_string(),
            reason: format!("its header does not parse: {e}"),
        })?;
    Ok((h, n as u64))
}

/// One indexed journal line.
#[derive(Debug, Clone, Copy)]
struct Entry {
    run: u64,
    file: usize,
    offset: u64,
    len: u32,
}

/// The longest journal row read (bytes): a row is a few kilobytes.
const ROW_CAP: u64 = 1 << 20;

/// Indexes the complete row lines of a journal; returns the entries and the end of the last
/// complete line. Not `strict` (resuming), it stops at the first line that is not a complete
/// row (cut short by an interruption: the caller drops it and what follows); `strict` (the
/// journal of a finished shard), such a line is an error naming the journal and the line.
fn index_journal(
    path: &Path,
    file: usize,
    out: &mut Vec<Entry>,
    strict: bool,
) -> Result<u64, StudyError> {
    let f = std::fs::File::open(path).map_err(|e| io_err(path, e))?;
    let mut r = std::io::BufReader::with_capacity(1 << 16, f);
    let mut line = Vec::new();
    let mut offset = (&mut r)
        .take(HEADER_CAP)
        .read_until(b'\n', &mut line)
        .map_err(|e| io_err(path, e))? as u64;
    let mut good_end = offset;
    let mut number = 1u64;
    loop {
        line.clear();
        number += 1;
        let n = (&mut r)
            .take(ROW_CAP)
            .read_until(b'\n', &mut line)
            .map_err(|e| io_err(path, e))?;
        if n == 0 {
            break;
        }
        let text = std::str::from_utf8(&line).ok();
        let complete = line.ends_with(b"\n");
        // `{"r":RUN,...`: the run index is the first field.
        let run = text
            .and_then(|t| t.strip_prefix("{\"r\":"))
            .and_then(|rest| rest.split(',').next())
            .and_then(|d| d.parse::<u64>().ok());
        match (run, text) {
            (Some(run), Some(t)) if complete && Row::from_journal(t.trim_end()).is_some() => {
                out.push(Entry {
                    run,
                    file,
                    offset,
                    len: n as u32,
                });
                good_end = offset + n as u64;
            }
            _ if strict => {
                return Err(StudyError::DamagedJournal {
                    path: path.display().to_string(),
                    folder: path
                        .parent()
                        .map_or_else(|| ".".into(), |p| p.display().to_string()),
                    line: number,
                });
            }
            _ => break,
        }
        offset += n as u64;
    }
    Ok(good_end)
}

/// Runs (or resumes) a study into `opts.out`.
pub fn run_study(study: &Study, opts: &RunOptions) -> Result<RunSummary, StudyError> {
    let start = Instant::now();
    let total = study.layout.total;
    if opts.shard.count > total {
        return Err(StudyError::Invalid(format!(
            "{}: --shard {}/{}: the study has {total} samples, so at most {total} shards (one sample each)",
            study.label, opts.shard.index, opts.shard.count
        )));
    }
    let planned: Vec<String> = STUDY_FILES.iter().map(|f| f.to_string()).collect();
    let dir = OutputDir::open(&opts.out, Writer::Sweep, opts.force, &planned)?;
    let jpath = dir.claim_path(JOURNAL)?;
    if opts.traces {
        dir.claim_pattern(TRACES)?;
    }
    let l = study.layout.controllers.len() as u64;
    let range = opts.shard.range(total);
    let header = JournalHeader {
        quadctl_study_journal: 1,
        study_hash: study.hash.clone(),
        base_scenario_hash: study.base_scenario_hash.clone(),
        shard: [opts.shard.index, opts.shard.count],
        study: study.file.clone(),
    };
    let mut done = vec![0u32; (range.end - range.start) as usize];
    let mut resumed = 0u64;
    // A journal cut short before its header line was complete (a kill while creating it, a
    // full disk) holds no row: it is started again.
    if journal_has_header(&jpath)? {
        let (h, _) = read_header(&jpath)?;
        if h.study_hash != study.hash || h.shard != header.shard {
            return Err(StudyError::ForeignJournal {
                path: jpath.display().to_string(),
                reason: format!(
                    "journal: study {} shard {}/{}; this run: study {} shard {}/{}",
                    h.study_hash,
                    h.shard[0],
                    h.shard[1],
                    study.hash,
                    opts.shard.index,
                    opts.shard.count
                ),
            });
        }
        let mut entries = Vec::new();
        let end = index_journal(&jpath, 0, &mut entries, false)?;
        // Drop a line cut short by an interruption.
        let f = std::fs::OpenOptions::new()
            .write(true)
            .open(&jpath)
            .map_err(|e| io_err(&jpath, e))?;
        f.set_len(end).map_err(|e| io_err(&jpath, e))?;
        entries.sort_by_key(|e| e.run);
        entries.dedup_by_key(|e| e.run);
        for e in &entries {
            let s = e.run / l;
            if range.contains(&s) {
                done[(s - range.start) as usize] += 1;
                resumed += 1;
            }
        }
    } else {
        let mut text = serde_json::to_string(&header).unwrap_or_default();
        text.push('\n');
        let mut f = std::fs::File::create(&jpath).map_err(|e| io_err(&jpath, e))?;
        f.write_all(text.as_bytes())
            .map_err(|e| io_err(&jpath, e))?;
        f.sync_all().map_err(|e| io_err(&jpath, e))?;
    }
    // Samples whose rows are all journaled are done; a partly journaled sample flies again
    // (duplicates are dropped when building the outputs).
    let pending: Vec<u64> = range
        .clone()
        .filter(|s| u64::from(done[(s - range.start) as usize]) < l)
        .collect();
    resumed -= range
        .clone()
        .filter(|s| {
            let d = u64::from(done[(s - range.start) as usize]);
            d < l
        })
        .map(|s| u64::from(done[(s - range.start) as usize]))
        .sum::<u64>();
    drop(done);
    let traces_dir = opts.traces.then_some(&dir);
    let path_of = |run: u64| -> Result<PathBuf, StudyError> {
        let d = traces_dir.ok_or_else(|| StudyError::Table("no trace folder".into()))?;
        Ok(d.claim_path(&TRACES.replace('*', &run.to_string()))?)
    };
    let ctx = study.context(if opts.traces { Some(&path_of) } else { None });
    let runs_pending = pending.len() as u64 * l;
    let mut progress = opts
        .progress
        .then(|| progress::Progress::new(runs_pending, opts.progress_every_s));
    let mut journal = std::io::BufWriter::new(
        std::fs::OpenOptions::new()
            .append(true)
            .open(&jpath)
            .map_err(|e| io_err(&jpath, e))?,
    );
    let mut executed = 0u64;
    let mut last_sync = Instant::now();
    let mut unsynced = 0usize;
    let mut on_rows = |rows: Vec<Row>| -> Result<(), StudyError> {
        for r in &rows {
            let mut line = r.to_journal();
            line.push('\n');
            journal
                .write_all(line.as_bytes())
                .map_err(|e| io_err(&jpath, e))?;
        }
        executed += rows.len() as u64;
        unsynced += rows.len();
        // Synced in batches: every 256 rows or 0.25 s, and after the first sample (so that
        // an interruption right after it already keeps it).
        let first = executed == rows.len() as u64;
        if first || unsynced >= 256 || last_sync.elapsed().as_secs_f64() > 0.25 {
            journal.flush().map_err(|e| io_err(&jpath, e))?;
            journal
                .get_ref()
                .sync_data()
                .map_err(|e| io_err(&jpath, e))?;
            unsynced = 0;
            last_sync = Instant::now();
        }
        Ok(())
    };
    // A large study says how many runs it flies and, from its first lane batch timed alone,
    // about how long that takes. The rest flies in the same batches of four as without it.
    let mut rest: &[u64] = &pending;
    if opts.progress && runs_pending > progress::LARGE_STUDY_RUNS {
        let threads = opts.threads.unwrap_or_else(|| {
            std::thread::available_parallelism().map_or(1, std::num::NonZero::get)
        });
        eprintln!(
            "sweep: {runs_pending} runs to fly ({} samples x {l} controllers{}); timing the first samples for an estimate",
            pending.len(),
            if resumed > 0 {
                format!(", {resumed} more already in the journal")
            } else {
                String::new()
            }
        );
        let (pilot, after) = pending.split_at(pending.len().min(4));
        let t0 = Instant::now();
        for r in run::run_samples(&ctx, pilot) {
            let rows = r?;
            let n = rows.len() as u64;
            on_rows(rows)?;
            if let Some(p) = progress.as_mut() {
                p.inc(n);
            }
        }
        let pilot_s = t0.elapsed().as_secs_f64();
        let estimate = pilot_s * after.len().div_ceil(4) as f64 / threads as f64;
        eprintln!(
            "sweep: the first {} samples took {} on one thread: about {} for the rest on {threads} thread{}",
            pilot.len(),
            progress::duration_text(pilot_s),
            progress::duration_text(estimate),
            if threads == 1 { "" } else { "s" }
        );
        rest = after;
    }
    execute(&ctx, rest, opts.threads, progress.as_mut(), &mut on_rows)?;
    journal.flush().map_err(|e| io_err(&jpath, e))?;
    journal
        .get_ref()
        .sync_data()
        .map_err(|e| io_err(&jpath, e))?;
    drop(journal);
    if let Some(p) = &progress {
        p.finish();
    }
    let t_write = Instant::now();
    let stats = build_outputs(&dir, &study.meta(), &[jpath], range)?;
    dir.finish()?;
    Ok(RunSummary {
        runs: stats.rows,
        runs_executed: executed,
        runs_resumed: resumed,
        failed: stats.failed,
        invalid: stats.invalid,
        wall_s: start.elapsed().as_secs_f64(),
        write_s: t_write.elapsed().as_secs_f64(),
    })
}

/// Flies `pending` samples on a pool of `threads`, handing each sample's rows to `on_rows` on
/// the calling thread (in completion order). Stops early when `on_rows` fails.
fn execute(
    ctx: &Context<'_>,
    pending: &[u64],
    threads: Option<usize>,
    mut progress: Option<&mut progress::Progress>,
    mut on_rows: impl FnMut(Vec<Row>) -> Result<(), StudyError>,
) -> Result<(), StudyError> {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads.unwrap_or(0))
        .build()
        .map_err(|e| StudyError::Io {
            path: "thread pool".into(),
            reason: e.to_string(),
        })?;
    let stop = AtomicBool::new(false);
    let (tx, rx) = std::sync::mpsc::sync_channel::<Result<Vec<Row>, StudyError>>(256);
    std::thread::scope(|scope| {
        let stop = &stop;
        let worker = scope.spawn(move || {
            pool.install(|| {
                // Chunks of one lane batch (`crate::sim::batch`): four samples fly together.
                pending.par_chunks(4).for_each_with(tx, |tx, chunk| {
                    if stop.load(Ordering::Relaxed) {
                        return;
                    }
                    for rows in run::run_samples(ctx, chunk) {
                        let _ = tx.send(rows);
                    }
                });
            });
        });
        let mut first_err = None;
        for r in rx {
            if first_err.is_some() {
                continue;
            }
            let n = r.as_ref().map_or(0, |v| v.len() as u64);
            if let Err(e) = r.and_then(&mut on_rows) {
                stop.store(true, Ordering::Relaxed);
                first_err = Some(e);
            } else if let Some(p) = progress.as_deref_mut() {
                p.inc(n);
            }
        }
        let _ = worker.join();
        match first_err {
            Some(e) => Err(e),
            None => Ok(()),
        }
    })
}

/// Counts of a build.
struct BuildStats {
    rows: u64,
    failed: u64,
    invalid: u64,
}

/// Aggregates of one controller in one cell.
#[derive(Debug, Clone, Serialize)]
pub struct ControllerCell {
    /// The controller label.
    pub controller: String,
    /// Rows.
    pub count: u64,
    /// Rows that ended ok.
    pub ok: u64,
    /// Rows whose flight failed (lost, crashed, diverged, singularity, law failed).
    pub failed: u64,
    /// Rows whose sample was invalid.
    pub invalid: u64,
    /// `failed / (count − invalid)`; absent when every row was invalid.
    pub failure_rate: Option<f64>,
    /// Rows by status name (every status, zeros included).
    pub status_counts: BTreeMap<&'static str, u64>,
    /// The survival rate `ok / (count − invalid)` with its 95 % Wilson interval; absent when
    /// every row was invalid.
    pub survival: Option<Survival>,
    /// Per metric, statistics over the ok rows.
    pub metrics: BTreeMap<String, Stats>,
}

impl ControllerCell {
    /// The statuses `keep` selects that some row has, as text: `lost 2, singularity 1`, or the
    /// name alone (`lost`) when it is the only one listed and `alone` says the count goes
    /// without saying; `None` when no row has a selected status.
    pub fn statuses(&self, keep: impl Fn(&str) -> bool, alone: bool) -> Option<String> {
        let listed: Vec<(&str, u64)> = self
            .status_counts
            .iter()
            .filter(|(k, n)| **n > 0 && keep(k))
            .map(|(k, n)| (*k, *n))
            .collect();
        match &listed[..] {
            [] => None,
            [(k, _)] if alone => Some(k.to_string()),
            many => Some(
                many.iter()
                    .map(|(k, n)| format!("{k} {n}"))
                    .collect::<Vec<_>>()
                    .join(", "),
            ),
        }
    }
}

/// A survival rate with its 95 % Wilson interval ([`intervals::wilson95`]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Survival {
    /// `ok / flown`.
    pub rate: f64,
    /// `[lo, hi]`.
    pub ci95: [f64; 2],
}

impl Survival {
    /// The survival of `ok` flights out of `flown` (`None` for none flown).
    pub fn of(ok: u64, flown: u64) -> Option<Survival> {
        intervals::wilson95(ok, flown).map(|ci95| Survival {
            rate: ok as f64 / flown as f64,
            ci95,
        })
    }
}

/// One grid cell's aggregates.
#[serde_with::skip_serializing_none]
#[derive(Debug, Clone, Serialize)]
pub struct Cell {
    /// The cell index (mixed radix over the grid axes, first axis slowest).
    pub cell: u64,
    /// The grid axes' values in this cell, in axis order: `[key, value]`.
    pub values: Vec<(String, serde_json::Value)>,
    /// Per controller.
    pub controllers: Vec<ControllerCell>,
    /// With `compare = [A, B]`: per headline metric, the ratio of the medians A / B over the
    /// flights that finished (absent when either is absent or B's is below [`RATIO_FLOOR`]).
    #[serde(skip_serializing_if = "BTreeMap::is_empty")]
    pub ratio: BTreeMap<String, Option<f64>>,
    /// With `compare = [A, B]`: how the cell came out, failures counted
    /// ([`compare::Verdict`]).
    pub verdict: Option<compare::Verdict>,
}

/// Streams rows (sorted by run) into per-cell aggregates.
struct Aggregator<'a> {
    meta: &'a Meta,
    cell: Option<u64>,
    // Per controller: metric columns of the ok rows, counts.
    values: Vec<Vec<Vec<Option<f64>>>>,
    counts: Vec<[u64; RowStatus::ALL.len()]>,
    cells: Vec<Cell>,
}

impl<'a> Aggregator<'a> {
    fn new(meta: &'a Meta) -> Aggregator<'a> {
        let l = meta.layout.controllers.len();
        Aggregator {
            meta,
            cell: None,
            values: vec![vec![Vec::new(); METRIC_COLUMNS]; l],
            counts: vec![[0; RowStatus::ALL.len()]; l],
            cells: Vec::new(),
        }
    }

    fn push(&mut self, r: &Row) {
        let cell = self.meta.layout.cell_of(r.sample);
        if self.cell != Some(cell) {
            self.flush();
            self.cell = Some(cell);
        }
        let l = self.meta.layout.controllers.len() as u64;
        let c = (r.run % l) as usize;
        self.counts[c][r.status as usize] += 1;
        if r.status == RowStatus::Ok {
            for (i, m) in r.metrics.iter().enumerate() {
                self.values[c][i].push(*m);
            }
        }
    }

    fn flush(&mut self) {
        let Some(cell) = self.cell.take() else { return };
        let layout = &self.meta.layout;
        let values = layout
            .grid
            .iter()
            .zip(layout.cell_indices(cell))
            .map(|((k, v), i)| {
                (
                    k.clone(),
                    serde_json::to_value(&v[i]).unwrap_or(serde_json::Value::Null),
                )
            })
            .collect();
        let mut controllers = Vec::new();
        for (c, label) in layout.controllers.iter().enumerate() {
            let by = self.counts[c];
            let count: u64 = by.iter().sum();
            let ok = by[RowStatus::Ok as usize];
            let invalid = by[RowStatus::Invalid as usize];
            let failed = count - ok - invalid;
            let status_counts = RowStatus::ALL
                .iter()
                .map(|s| (s.name(), by[*s as usize]))
                .collect();
            let mut metrics = BTreeMap::new();
            for (i, name) in METRICS.iter().enumerate() {
                metrics.insert(name.to_string(), Stats::of(&self.values[c][i]));
                self.values[c][i].clear();
            }
            self.counts[c] = [0; RowStatus::ALL.len()];
            let denom = count - invalid;
            controllers.push(ControllerCell {
                controller: label.clone(),
                count,
                ok,
                failed,
                invalid,
                failure_rate: (denom > 0).then(|| failed as f64 / denom as f64),
                status_counts,
                survival: Survival::of(ok, denom),
                metrics,
            });
        }
        let mut ratio = BTreeMap::new();
        let mut verdict = None;
        if let [a, b] = &self.meta.file.compare[..] {
            let find = |label: &str| controllers.iter().find(|c| c.controller == label);
            if let (Some(x), Some(y)) = (find(a), find(b)) {
                verdict = Some(compare::Verdict::of(x, y));
            }
            let med = |label: &str, m: &str| {
                controllers
                    .iter()
                    .find(|c| c.controller == label)
                    .and_then(|c| c.metrics.get(m))
                    .and_then(|s| s.p50)
            };
            for m in HEADLINE {
                let r = match (med(a, m), med(b, m)) {
                    (Some(x), Some(y)) if y.abs() >= RATIO_FLOOR => Some(x / y),
                    _ => None,
                };
                ratio.insert(m.to_string(), r);
            }
        }
        self.cells.push(Cell {
            cell,
            values,
            controllers,
            ratio,
            verdict,
        });
    }

    fn finish(mut self) -> Vec<Cell> {
        self.flush();
        self.cells
    }
}

/// The comparison of `compare = [A, B]` over the cells, on one metric.
#[derive(Debug, Clone, Serialize)]
pub struct Comparison {
    /// A.
    pub first: String,
    /// B.
    pub second: String,
    /// The metric (median per cell).
    pub metric: String,
    /// The ratio threshold of the claim: A / B at most this.
    pub threshold: f64,
    /// Cells where both flew (every verdict but `no-data`): none is dropped.
    pub cells: u64,
    /// Cells where both finished every flight and the ratio is defined.
    pub cells_compared: u64,
    /// Cells where A failed more often than B (A loses them).
    pub cells_first_failed: u64,
    /// Cells where B failed more often than A (A wins them).
    pub cells_second_failed: u64,
    /// Cells where both failed, equally often.
    pub cells_both_failed: u64,
    /// Cells where the claim holds: compared with A / B <= threshold, or second-failed.
    pub cells_holding: u64,
    /// The smallest ratio of a compared cell.
    pub min_ratio: Option<f64>,
    /// The cell of the smallest ratio.
    pub min_ratio_cell: Option<u64>,
    /// The largest ratio.
    pub max_ratio: Option<f64>,
}

/// Medians of B below this are not compared (a ratio of two numerical zeros, such as the gust
/// deviations of a run with a zero gust peak, 1e-11 m, means nothing).
pub const RATIO_FLOOR: f64 = 1e-6;

/// The ratio threshold of claim 4 (the energy law's deviation at most half of LQR's).
pub const CLAIM4_THRESHOLD: f64 = 0.5;

/// The comparison on the first headline metric with a defined ratio in some cell (preferring
/// the gust deviation).
pub fn comparison(file: &StudyFile, cells: &[Cell]) -> Option<Comparison> {
    let [a, b] = &file.compare[..] else {
        return None;
    };
    let order = [
        "max_position_deviation_during_gust",
        "rms_position_error",
        "cost_j",
    ];
    let metric = order.iter().find(|m| {
        cells
            .iter()
            .any(|c| c.ratio.get(**m).copied().flatten().is_some())
    })?;
    let mut cmp = Comparison {
        first: a.clone(),
        second: b.clone(),
        metric: metric.to_string(),
        threshold: CLAIM4_THRESHOLD,
        cells: 0,
        cells_compared: 0,
        cells_first_failed: 0,
        cells_second_failed: 0,
        cells_both_failed: 0,
        cells_holding: 0,
        min_ratio: None,
        min_ratio_cell: None,
        max_ratio: None,
    };
    for c in cells {
        let verdict = c.verdict.unwrap_or(compare::Verdict::NoData);
        let ratio = c.ratio.get(*metric).copied().flatten();
        match verdict {
            compare::Verdict::NoData => continue,
            compare::Verdict::Compared => {}
            compare::Verdict::FirstFailed => cmp.cells_first_failed += 1,
            compare::Verdict::SecondFailed => cmp.cells_second_failed += 1,
            compare::Verdict::BothFailed => cmp.cells_both_failed += 1,
        }
        cmp.cells += 1;
        cmp.cells_holding += u64::from(verdict.holds(ratio, CLAIM4_THRESHOLD));
        let (compare::Verdict::Compared, Some(r)) = (verdict, ratio) else {
            continue;
        };
        cmp.cells_compared += 1;
        if cmp.min_ratio.is_none_or(|m| r < m) {
            cmp.min_ratio = Some(r);
            cmp.min_ratio_cell = Some(c.cell);
        }
        if cmp.max_ratio.is_none_or(|m| r > m) {
            cmp.max_ratio = Some(r);
        }
    }
    Some(cmp)
}

/// `study.json`.
#[serde_with::skip_serializing_none]
#[derive(Serialize)]
struct StudyJson<'a> {
    quadctl_version: &'a str,
    name: &'a str,
    study_hash: &'a str,
    base_scenario: &'a str,
    base_scenario_hash: &'a str,
    study: &'a StudyFile,
    samples: [u64; 2],
    runs: u64,
    status_counts: BTreeMap<&'static str, u64>,
    columns: Vec<(String, String)>,
    quantiles: &'static str,
    cells: &'a [Cell],
    comparison: Option<Comparison>,
}

/// Points of random studies kept for the report (first rows by run index).
const REPORT_POINTS: usize = 20_000;

/// Builds `runs.parquet`, `runs.csv`, `study.json` and `report.html` from journals.
fn build_outputs(
    dir: &OutputDir,
    meta: &Meta,
    journals: &[PathBuf],
    samples: Range<u64>,
) -> Result<BuildStats, StudyError> {
    let l = meta.layout.controllers.len() as u64;
    let mut entries = Vec::new();
    for (i, j) in journals.iter().enumerate() {
        index_journal(j, i, &mut entries, true)?;
    }
    entries.sort_by_key(|e| e.run);
    entries.dedup_by_key(|e| e.run);
    let runs = (samples.start * l)..(samples.end * l);
    entries.retain(|e| runs.contains(&e.run));
    let expected = runs.end - runs.start;
    if (entries.len() as u64) != expected {
        return Err(StudyError::Incomplete {
            missing: expected - entries.len() as u64,
            expected,
        });
    }
    let schema = run::schema(&meta.layout)?;
    let table = |e: crate::output::table::TableError| StudyError::Table(e.to_string());
    let [_, csv_name, parquet_name, json_name, html_name] = STUDY_FILES;
    let mut w = TableWriter::create(
        schema,
        Some(&dir.claim_path(csv_name)?),
        Some(&dir.claim_path(parquet_name)?),
        ROW_GROUP,
    )
    .map_err(table)?;
    let mut files = journals
        .iter()
        .map(|j| std::fs::File::open(j).map_err(|e| io_err(j, e)))
        .collect::<Result<Vec<_>, _>>()?;
    let mut agg = Aggregator::new(meta);
    let mut counts: BTreeMap<&'static str, u64> = BTreeMap::new();
    let mut points = report::Points::default();
    let mut buf = Vec::new();
    let (mut failed, mut invalid) = (0, 0);
    for e in &entries {
        let f = &mut files[e.file];
        buf.resize(e.len as usize, 0);
        f.seek(std::io::SeekFrom::Start(e.offset))
            .and_then(|_| f.read_exact(&mut buf))
            .map_err(|err| io_err(&journals[e.file], err))?;
        let text = String::from_utf8_lossy(&buf);
        let row = Row::from_journal(text.trim_end()).ok_or_else(|| StudyError::Io {
            path: journals[e.file].display().to_string(),
            reason: format!("journal line of run {} changed while reading", e.run),
        })?;
        row.push_to(&meta.layout, &mut w)?;
        *counts.entry(row.status.name()).or_insert(0) += 1;
        match row.status {
            RowStatus::Ok => {}
            RowStatus::Invalid => invalid += 1,
            _ => failed += 1,
        }
        agg.push(&row);
        if points.len() < REPORT_POINTS {
            points.push(&meta.layout, &row);
        }
    }
    w.finish().map_err(table)?;
    let cells = agg.finish();
    let comparison = comparison(&meta.file, &cells);
    let doc = StudyJson {
        quadctl_version: env!("CARGO_PKG_VERSION"),
        name: meta.file.name.as_deref().unwrap_or("study"),
        study_hash: &meta.study_hash,
        base_scenario: &meta.file.scenario,
        base_scenario_hash: &meta.base_scenario_hash,
        study: &meta.file,
        samples: [samples.start, samples.end],
        runs: expected,
        status_counts: counts,
        columns: run::schema(&meta.layout)?
            .columns()
            .iter()
            .map(|c| (c.name.clone(), c.kind.to_string()))
            .collect(),
        quantiles: "linear interpolation between order statistics (Hyndman-Fan type 7)",
        cells: &cells,
        comparison: comparison.clone(),
    };
    // Streamed to the file (never held whole: ~6 KB per cell and controller).
    let mut file = dir.create(json_name)?;
    let json_err = |e: &dyn std::fmt::Display| StudyError::Io {
        path: dir.root().join(json_name).display().to_string(),
        reason: e.to_string(),
    };
    serde_json::to_writer_pretty(file.writer(), &doc).map_err(|e| json_err(&e))?;
    file.writer().write_all(b"\n").map_err(|e| json_err(&e))?;
    file.commit()?;
    let html = report::html(
        &meta.file,
        &meta.layout,
        &cells,
        comparison.as_ref(),
        &points,
    );
    dir.write(html_name, html.as_bytes())?;
    Ok(BuildStats {
        rows: expected,
        failed,
        invalid,
    })
}

/// Joins shard folders (each written by `run_study` with `--shard I/N`) into one study in
/// `out`: the same `runs.parquet`, `runs.csv`, `study.json` and `report.html` as the unsharded
/// run. Every shard `1..=N` must be given exactly once, all of the same study.
pub fn merge(parts: &[PathBuf], out: &Path) -> Result<u64, StudyError> {
    merge_with(parts, out, false)
}

/// [`merge`], with `force` to replace the result of another command in `out`. Always refused:
/// an `out` that is one of the shards, or holds the journal of another study.
pub fn merge_with(parts: &[PathBuf], out: &Path, force: bool) -> Result<u64, StudyError> {
    if parts.is_empty() {
        return Err(StudyError::Merge("no shard folders given".into()));
    }
    if let Ok(o) = std::fs::canonicalize(out) {
        for p in parts {
            if std::fs::canonicalize(p).is_ok_and(|p| p == o) {
                return Err(StudyError::Output(OutputError::IsInput {
                    path: out.display().to_string(),
                    this: Writer::Merge.name(),
                }));
            }
        }
    }
    let mut headers = Vec::new();
    let mut journals = Vec::new();
    for p in parts {
        let j = p.join(JOURNAL);
        if !j.is_file() {
            return Err(StudyError::Merge(format!(
                "{}: no {JOURNAL} (not a `quadctl sweep` folder)",
                p.display()
            )));
        }
        if p.join(crate::output::folder::INCOMPLETE).exists() {
            return Err(StudyError::Merge(format!(
                "{}: the shard is incomplete (re-run its sweep command to finish it)",
                p.display()
            )));
        }
        let (h, _) = read_header(&j)?;
        headers.push(h);
        journals.push(j);
    }
    let first = &headers[0];
    let n = first.shard[1];
    // Every shard exactly once: fewer folders than shards is refused before anything is sized
    // by the shard count a header claims.
    if (parts.len() as u64) < n {
        let mut given: Vec<u64> = headers
            .iter()
            .filter(|h| h.shard[1] == n)
            .map(|h| h.shard[0])
            .collect();
        given.sort_unstable();
        given.dedup();
        let missing = (1u64..)
            .zip(&given)
            .find(|(i, g)| i != *g)
            .map_or(given.len() as u64 + 1, |(i, _)| i);
        return Err(StudyError::Merge(format!(
            "shard {missing}/{n} is missing ({} folder{} given for {n} shards)",
            parts.len(),
            if parts.len() == 1 { "" } else { "s" }
        )));
    }
    let mut seen = vec![false; n as usize];
    for (h, p) in headers.iter().zip(parts) {
        if h.study_hash != first.study_hash {
            return Err(StudyError::Merge(format!(
                "{} is study {}, {} is study {}",
                p.display(),
                h.study_hash,
                parts[0].display(),
                first.study_hash
            )));
        }
        if h.shard[1] != n {
            return Err(StudyError::Merge(format!(
                "{} is a shard of {} , the first of {n}",
                p.display(),
                h.shard[1]
            )));
        }
        let i = h.shard[0].wrapping_sub(1) as usize;
        if seen.get(i).copied().unwrap_or(true) {
            return Err(StudyError::Merge(format!(
                "shard {}/{n} given twice",
                h.shard[0]
            )));
        }
        seen[i] = true;
    }
    if let Some(i) = seen.iter().position(|s| !s) {
        return Err(StudyError::Merge(format!("shard {}/{n} is missing", i + 1)));
    }
    let layout = Layout::of(&first.study).map_err(|error| StudyError::TooLarge {
        study: parts[0].join(JOURNAL).display().to_string(),
        error,
    })?;
    let meta = Meta {
        layout,
        file: first.study.clone(),
        study_hash: first.study_hash.clone(),
        base_scenario_hash: first.base_scenario_hash.clone(),
    };
    // A journal in `out` is the work of a sweep: another study's is never replaced.
    let oj = out.join(JOURNAL);
    if oj.is_file() {
        let other = read_header(&oj).map(|(h, _)| h.study_hash);
        if other.as_ref().ok() != Some(&meta.study_hash) {
            return Err(StudyError::ForeignJournal {
                path: oj.display().to_string(),
                reason: format!(
                    "it holds {}, the shards are study {}",
                    match &other {
                        Ok(h) => format!("study {h}"),
                        Err(_) => "a journal that does not parse".into(),
                    },
                    meta.study_hash
                ),
            });
        }
    }
    let planned: Vec<String> = merged_files().iter().map(|f| f.to_string()).collect();
    let dir = OutputDir::open(out, Writer::Merge, force, &planned)?;
    let stats = build_outputs(&dir, &meta, &journals, 0..meta.layout.total)?;
    dir.finish()?;
    Ok(stats.rows)
}

/// Aggregates rows (sorted by run) of a study held in memory.
pub fn aggregate_rows(study: &Study, rows: &[Row]) -> Vec<Cell> {
    let meta = study.meta();
    let mut agg = Aggregator::new(&meta);
    for r in rows {
        agg.push(r);
    }
    agg.finish()
}

/// The column type of a varied key (for documentation and tests).
pub fn key_type(layout: &Layout, key: &str) -> Option<ColumnType> {
    layout.keys.iter().find(|(k, _)| k == key).map(|(_, t)| *t)
}
