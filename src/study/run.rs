//! Flying one sample of a study: its rows, its optional trace, and the journal line format.

use super::StudyError;
use super::sample::{KeyValue, Layout, point};
use super::schema::{DesignMode, StudyFile};
use crate::control::Design;
use crate::lanes::Lane4;
use crate::output::table::{Column, ColumnType, Schema, TableWriter, Value};
use crate::scenario::{Override, OverrideError, Scenario, ScenarioError};
use crate::sim::batch::BatchKey;
use crate::sim::{Discard, Outcome, Sample, SampleSink, Status};
use nalgebra::SimdValue;
use serde::{Deserialize, Serialize};
use std::path::PathBuf;

/// The metric columns of `runs.parquet`, in order: every scalar of `summary.json`'s `metrics`,
/// nested ones flattened with a dot (units: m, rad, deg, N, N·m; `cost_j` dimensionless as in
/// the paper; `steps` a count), then the flight's robustness figures of `summary.json`:
/// `max_tilt_deg` (deg) and, for the rigid-body plant (absent otherwise),
/// `saturated_fraction`, `peak_rotor_speed` (rad/s) and `thrust_to_weight`.
pub const METRICS: [&str; 22] = {
    let mut out = [""; 22];
    let mut i = 0;
    while i < out.len() {
        out[i] = METRIC_TABLE[i].name;
        i += 1;
    }
    out
};

/// Each metric of [`METRICS`] with its unit, in the same order (figures' axis titles;
/// docs/studies.md's column table says the same), from [`METRIC_TABLE`].
pub const METRIC_UNITS: [(&str, &str); 22] = {
    let mut out = [("", ""); 22];
    let mut i = 0;
    while i < out.len() {
        out[i] = (METRIC_TABLE[i].name, METRIC_TABLE[i].unit);
        i += 1;
    }
    out
};

/// One metric column: its name, its unit and how its value is read from a flight.
#[derive(Clone, Copy)]
pub struct MetricColumn {
    /// The column name (nested `summary.json` keys joined with a dot).
    pub name: &'static str,
    /// The unit.
    pub unit: &'static str,
    /// The value of a flight (`Outcome`) with at least one step, given the vehicle's
    /// thrust-to-weight ratio (rigid-body plant only); `None` where the flight has none.
    pub value: fn(&Outcome, Option<f64>) -> Option<f64>,
}

const fn metric(
    name: &'static str,
    unit: &'static str,
    value: fn(&Outcome, Option<f64>) -> Option<f64>,
) -> MetricColumn {
    MetricColumn { name, unit, value }
}

/// A [`MetricColumn`] of a scalar that every flight has: `Some(o.metrics.<field>)`.
macro_rules! summary_metric {
    ($name:literal, $unit:literal, $($field:ident).+) => {
        metric($name, $unit, |o, _| Some(o.metrics.$($field).+))
    };
}

/// The metric columns, in order: the one place a metric's name, unit and value are stated.
/// `max_lyapunov` is in the units of the controller's Lyapunov function (not an energy in
/// joules in general); `cost_j` is the paper's dimensionless cost.
pub const METRIC_TABLE: [MetricColumn; 22] = [
    summary_metric!("rms_position_error", "m", rms_position_error),
    summary_metric!("max_position_error", "m", max_position_error),
    summary_metric!("final_position_error", "m", final_position_error),
    summary_metric!("max_abs_angle_rad.psi", "rad", max_abs_angle_rad.psi),
    summary_metric!("max_abs_angle_rad.theta", "rad", max_abs_angle_rad.theta),
    summary_metric!("max_abs_angle_rad.phi", "rad", max_abs_angle_rad.phi),
    summary_metric!("max_abs_angle_deg.psi", "deg", max_abs_angle_deg.psi),
    summary_metric!("max_abs_angle_deg.theta", "deg", max_abs_angle_deg.theta),
    summary_metric!("max_abs_angle_deg.phi", "deg", max_abs_angle_deg.phi),
    summary_metric!("max_abs_thrust_deviation", "N", max_abs_thrust_deviation),
    summary_metric!("max_abs_torque.psi", "N m", max_abs_torque.psi),
    summary_metric!("max_abs_torque.theta", "N m", max_abs_torque.theta),
    summary_metric!("max_abs_torque.phi", "N m", max_abs_torque.phi),
    summary_metric!("cost_j", "dimensionless", cost_j),
    metric("max_position_deviation_during_gust", "m", |o, _| {
        o.metrics.max_position_deviation_during_gust
    }),
    metric("max_position_deviation_before_gust", "m", |o, _| {
        o.metrics.max_position_deviation_before_gust
    }),
    metric("max_lyapunov", "cost units", |o, _| o.metrics.max_lyapunov),
    metric("steps", "count", |o, _| Some(o.metrics.steps as f64)),
    metric("max_tilt_deg", "deg", |o, _| Some(o.max_tilt.to_degrees())),
    metric("saturated_fraction", "fraction", |o, _| {
        o.rotors.map(|r| r.saturated_fraction)
    }),
    metric("peak_rotor_speed", "rad/s", |o, _| {
        o.rotors.map(|r| r.peak_rotor_speed)
    }),
    metric("thrust_to_weight", "ratio", |_, t| t),
];

/// The unit of metric `name` ([`METRIC_UNITS`]), or `None` for a name that is not a metric.
pub fn metric_unit(name: &str) -> Option<&'static str> {
    METRIC_UNITS
        .iter()
        .find(|(n, _)| *n == name)
        .map(|(_, u)| *u)
}

/// An axis title for metric `name`: `name (unit)`.
pub fn metric_title(name: &str) -> String {
    match metric_unit(name) {
        Some(u) => format!("{name} ({u})"),
        None => name.to_string(),
    }
}

/// The number of metric columns.
pub const METRIC_COLUMNS: usize = METRICS.len();

/// The metric values of a flight of scenario `s` in [`METRICS`] order (all absent for a
/// flight with no step).
pub fn metric_values(o: &Outcome, s: &Scenario) -> Vec<Option<f64>> {
    outcome_values(o, s.rigid_body().map(|b| b.vehicle().thrust_to_weight()))
}

/// [`metric_values`] with the vehicle's thrust-to-weight ratio given (rigid-body plant only).
pub fn outcome_values(o: &Outcome, thrust_to_weight: Option<f64>) -> Vec<Option<f64>> {
    if o.metrics.steps == 0 {
        return vec![None; METRIC_COLUMNS];
    }
    METRIC_TABLE
        .iter()
        .map(|m| (m.value)(o, thrust_to_weight))
        .collect()
}

/// How a row ended: the flight's [`Status`] by name, or `invalid` for a sample that could not
/// fly.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum RowStatus {
    /// The flight reached its final time inside its envelope.
    Ok,
    /// The vehicle left the envelope (tilt or distance).
    Lost,
    /// The vehicle went below the ground.
    Crashed,
    /// The state stopped being finite.
    Diverged,
    /// The pitch passed the singularity guard.
    Singularity,
    /// The control law could not be evaluated.
    #[serde(alias = "controller-failed")]
    LawFailed,
    /// The sample is not a valid scenario (nothing flew).
    Invalid,
}

impl RowStatus {
    /// Every status, in declaration order (`ALL[i] as usize == i`).
    pub const ALL: [RowStatus; 7] = [
        RowStatus::Ok,
        RowStatus::Lost,
        RowStatus::Crashed,
        RowStatus::Diverged,
        RowStatus::Singularity,
        RowStatus::LawFailed,
        RowStatus::Invalid,
    ];

    /// The `status` column text (the flight's [`Status::name`], or `invalid`).
    pub fn name(&self) -> &'static str {
        match self {
            RowStatus::Ok => "ok",
            RowStatus::Lost => "lost",
            RowStatus::Crashed => "crashed",
            RowStatus::Diverged => "diverged",
            RowStatus::Singularity => "singularity",
            RowStatus::LawFailed => "law-failed",
            RowStatus::Invalid => "invalid",
        }
    }

    /// The row status of a flight's status.
    pub fn of(s: &Status) -> RowStatus {
        match s {
            Status::Ok => RowStatus::Ok,
            Status::Lost { .. } => RowStatus::Lost,
            Status::Crashed { .. } => RowStatus::Crashed,
            Status::Diverged { .. } => RowStatus::Diverged,
            Status::Singularity { .. } => RowStatus::Singularity,
            Status::LawFailed { .. } => RowStatus::LawFailed,
        }
    }

    /// Whether the vehicle flew and failed (not ok, not invalid).
    pub fn is_failure(&self) -> bool {
        !matches!(self, RowStatus::Ok | RowStatus::Invalid)
    }
}

/// One row of `runs.parquet`.
#[derive(Debug, Clone, PartialEq)]
pub struct Row {
    /// `sample · L + c`.
    pub run: u64,
    /// The sample index.
    pub sample: u64,
    /// The controller label.
    pub controller: String,
    /// The varied keys' values ([`Layout::keys`] order).
    pub keys: Vec<KeyValue>,
    /// How it ended.
    pub status: RowStatus,
    /// Why, when not ok (empty when ok).
    pub message: String,
    /// The time of the last state (s); absent for an invalid sample.
    pub end_time: Option<f64>,
    /// [`METRICS`] values.
    pub metrics: Vec<Option<f64>>,
}

/// The columns of `runs.parquet` for a layout.
pub fn schema(layout: &Layout) -> Result<Schema, StudyError> {
    let mut c = vec![
        Column::new("run", ColumnType::U64),
        Column::new("sample", ColumnType::U64),
        Column::new("controller", ColumnType::Utf8),
    ];
    for (k, t) in &layout.keys {
        c.push(Column::new(k.clone(), *t));
    }
    c.push(Column::new("status", ColumnType::Utf8));
    c.push(Column::new("message", ColumnType::Utf8));
    c.push(Column::new("end_time", ColumnType::NullableF64));
    for m in &METRICS {
        c.push(Column::new(*m, ColumnType::NullableF64));
    }
    Schema::new(c).map_err(|e| StudyError::Table(e.to_string()))
}

impl Row {
    /// Pushes the row into a table of [`schema`]'s columns.
    pub fn push_to(&self, layout: &Layout, w: &mut TableWriter) -> Result<(), StudyError> {
        let texts: Vec<String> = self.keys.iter().map(KeyValue::text).collect();
        let mut v: Vec<Value<'_>> = Vec::with_capacity(8 + self.keys.len() + METRIC_COLUMNS);
        v.push(Value::U64(self.run));
        v.push(Value::U64(self.sample));
        v.push(Value::Utf8(&self.controller));
        for (i, (k, (_, t))) in self.keys.iter().zip(&layout.keys).enumerate() {
            v.push(match (t, k) {
                (ColumnType::F64, KeyValue::Num(x)) => Value::F64(*x),
                (ColumnType::F64, KeyValue::Text(_)) => Value::F64(f64::NAN),
                _ => Value::Utf8(&texts[i]),
            });
        }
        v.push(Value::Utf8(self.status.name()));
        v.push(Value::Utf8(&self.message));
        v.push(self.end_time.into());
        for m in &self.metrics {
            v.push((*m).into());
        }
        w.push(&v).map_err(|e| StudyError::Table(e.to_string()))
    }

    /// The journal line (JSON, floats as their IEEE-754 bits so NaN and infinities survive).
    pub fn to_journal(&self) -> String {
        let j = JRow {
            r: self.run,
            s: self.sample,
            c: self.controller.clone(),
            k: self
                .keys
                .iter()
                .map(|k| match k {
                    KeyValue::Num(x) => JKey::F(x.to_bits()),
                    KeyValue::Text(t) => JKey::S(t.clone()),
                })
                .collect(),
            st: self.status,
            m: self.message.clone(),
            e: self.end_time.map(f64::to_bits),
            v: self.metrics.iter().map(|m| m.map(f64::to_bits)).collect(),
        };
        serde_json::to_string(&j).unwrap_or_default()
    }

    /// Parses a journal line.
    pub fn from_journal(line: &str) -> Option<Row> {
        let j: JRow = serde_json::from_str(line).ok()?;
        if j.v.len() != METRIC_COLUMNS {
            return None;
        }
        Some(Row {
            run: j.r,
            sample: j.s,
            controller: j.c,
            keys: j
                .k
                .into_iter()
                .map(|k| match k {
                    JKey::F(b) => KeyValue::Num(f64::from_bits(b)),
                    JKey::S(s) => KeyValue::Text(s),
                })
                .collect(),
            status: j.st,
            message: j.m,
            end_time: j.e.map(f64::from_bits),
            metrics: j.v.into_iter().map(|m| m.map(f64::from_bits)).collect(),
        })
    }
}

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct JRow {
    r: u64,
    s: u64,
    c: String,
    k: Vec<JKey>,
    st: RowStatus,
    m: String,
    e: Option<u64>,
    v: Vec<Option<u64>>,
}

#[derive(Serialize, Deserialize)]
#[serde(untagged)]
enum JKey {
    F(u64),
    S(String),
}

/// Keeps every `stride`-th logged sample.
struct Decimate {
    stride: usize,
    seen: usize,
    kept: Vec<Sample>,
}

impl SampleSink for Decimate {
    type Error = std::convert::Infallible;
    fn push(&mut self, s: &Sample) -> Result<(), Self::Error> {
        if self.seen.is_multiple_of(self.stride) {
            self.kept.push(*s);
        }
        self.seen += 1;
        Ok(())
    }
}

/// Everything a worker needs to fly samples.
pub struct Context<'a> {
    /// The resolved study.
    pub file: &'a StudyFile,
    /// Its layout.
    pub layout: &'a Layout,
    /// The base scenario with `set` applied.
    pub base: &'a Scenario,
    /// Its full document (defaults included), for relative axes.
    pub base_doc: &'a toml::Value,
    /// The designs and wind fields the samples share ([`Scenario::with_overrides_memo`]).
    pub memo: &'a crate::scenario::Memo,
    /// Where to write traces (`DIR/traces/run-<n>.parquet` resolved per run), if asked.
    pub traces: Option<&'a (dyn Fn(u64) -> Result<PathBuf, StudyError> + Sync)>,
    /// The laws of your own the study flies ([`super::Study::with_controller`]).
    pub(crate) custom: &'a [super::CustomLaw],
}

/// The overrides of a sample and its key values.
pub fn sample_overrides(
    ctx: &Context<'_>,
    sample: u64,
) -> Result<(Vec<Override>, Vec<KeyValue>), String> {
    let pt = point(ctx.file, ctx.layout, Some(ctx.base_doc), sample)
        .map_err(|e| format!("`{}`: {}", e.key, e.reason))?;
    let keys = pt.iter().map(|(_, v)| KeyValue::of(v)).collect();
    let ovs = pt
        .into_iter()
        .map(|(k, v)| Override::new(&k, v))
        .collect::<Result<Vec<_>, OverrideError>>()
        .map_err(|e| e.to_string())?;
    Ok((ovs, keys))
}

/// Flies `design` in the plant (`[plant] kind`: the design model or the rotor-level rigid
/// body), sensors, reference, initial state and settings of `s`: the same flight as
/// `quadctl run` ([`crate::runner::fly_into`]).
pub fn fly<S: SampleSink>(
    s: &Scenario,
    design: &Design,
    sink: &mut S,
) -> Result<Outcome, S::Error> {
    crate::runner::fly_into(s, design, sink).map(|(o, _)| o)
}

/// The rows of one sample (one per controller, in label order).
pub fn run_sample(ctx: &Context<'_>, sample: u64) -> Result<Vec<Row>, StudyError> {
    run_samples(ctx, &[sample])
        .pop()
        .unwrap_or_else(|| Ok(Vec::new()))
}

/// A sample's scenario and key values, or its rows when it is invalid.
type Prepared = Result<(Scenario, Vec<KeyValue>), Vec<Row>>;

/// The invalid row of controller `c` (labelled `label`) of `sample`.
fn invalid_row(
    ctx: &Context<'_>,
    sample: u64,
    (c, label): (usize, &str),
    keys: &[KeyValue],
    message: String,
) -> Row {
    Row {
        run: sample * ctx.layout.controllers.len() as u64 + c as u64,
        sample,
        controller: label.to_string(),
        keys: keys.to_vec(),
        status: RowStatus::Invalid,
        message,
        end_time: None,
        metrics: vec![None; METRIC_COLUMNS],
    }
}

fn prepare(ctx: &Context<'_>, sample: u64) -> Prepared {
    let invalid = |keys: Vec<KeyValue>, message: String| -> Vec<Row> {
        ctx.layout
            .controllers
            .iter()
            .enumerate()
            .map(|(c, label)| invalid_row(ctx, sample, (c, label), &keys, message.clone()))
            .collect()
    };
    let (ovs, keys) = match sample_overrides(ctx, sample) {
        Ok(x) => x,
        Err(m) => {
            let n = ctx.layout.keys.len();
            return Err(invalid(vec![KeyValue::Num(f64::NAN); n], m));
        }
    };
    // Under `design = "nominal"` the samples fly the base scenario's designs: none is made.
    let design = ctx.file.design == DesignMode::Own;
    match ctx.base.with_overrides_memo(&ovs, ctx.memo, design) {
        Ok(s) => match super::with_custom_laws(ctx, s) {
            Ok(s) => Ok((s, keys)),
            Err(m) => Err(invalid(keys, m)),
        },
        Err(e) => Err(invalid(keys, describe(&e))),
    }
}

/// The design labelled `label` that flies in sample scenario `s`.
fn design_of<'a>(ctx: &'a Context<'_>, s: &'a Scenario, label: &str) -> Option<&'a Design> {
    let designs = match ctx.file.design {
        DesignMode::Own => s.designs(),
        DesignMode::Nominal => ctx.base.designs(),
    };
    designs.iter().find(|d| d.label == label)
}

/// A flight flown in a batch: its outcome and, with traces, its decimated samples.
type Flown = (Outcome, Option<Vec<Sample>>);

/// Flies the flights `items` (at most four, one [`crate::runner::batch_key`]) together in the
/// engine's lanes, each into its own sink (a decimating one when traces are written): `None`
/// when the engine refuses the batch (they then fly one by one).
fn fly_lanes(ctx: &Context<'_>, items: &[(&Scenario, &Design)]) -> Option<Vec<Flown>> {
    match ctx.traces {
        None => {
            let mut sinks = vec![Discard; items.len()];
            let outs = crate::runner::fly_batch(items, &mut sinks).ok()?;
            Some(
                outs.into_iter()
                    .map(|o| match o {
                        Ok(o) => (o, None),
                        Err(never) => match never {},
                    })
                    .collect(),
            )
        }
        Some(_) => {
            let mut sinks: Vec<Decimate> = items
                .iter()
                .map(|_| Decimate {
                    stride: ctx.file.trace_stride,
                    seen: 0,
                    kept: Vec::new(),
                })
                .collect();
            let outs = crate::runner::fly_batch(items, &mut sinks).ok()?;
            Some(
                outs.into_iter()
                    .zip(sinks)
                    .map(|(o, sink)| match o {
                        Ok(o) => (o, Some(sink.kept)),
                        Err(never) => match never {},
                    })
                    .collect(),
            )
        }
    }
}

/// The rows of several samples (each: one row per controller, in label order). The flights
/// of one controller are grouped by their engine batch key ([`crate::runner::batch_key`]:
/// the law's lanes form or each its own law, the plant and the numerics) and flown four at a
/// time in the engine's SIMD lanes: design-model and rigid-body flights, with sensors,
/// feed-forward, open-loop schedules or traces alike. A lane's result does not depend on the
/// other vehicles of its batch, so a study's rows do not depend on how its samples were
/// chunked or on the thread count, and equal the flights' single runs.
pub fn run_samples(ctx: &Context<'_>, samples: &[u64]) -> Vec<Result<Vec<Row>, StudyError>> {
    let l = ctx.layout.controllers.len();
    let preps: Vec<Prepared> = samples.iter().map(|&s| prepare(ctx, s)).collect();
    let mut batched: Vec<Vec<Option<Flown>>> = vec![vec![None; l]; preps.len()];
    for (c, label) in ctx.layout.controllers.iter().enumerate() {
        let mut groups: Vec<(BatchKey, Vec<usize>)> = Vec::new();
        for (i, p) in preps.iter().enumerate() {
            let Ok((s, _)) = p else { continue };
            let Some(d) = design_of(ctx, s, label) else {
                continue;
            };
            let k = crate::runner::batch_key(s, d);
            match groups.iter_mut().find(|(g, _)| g.matches(&k).is_ok()) {
                Some((_, idx)) => idx.push(i),
                None => groups.push((k, vec![i])),
            }
        }
        for (_, idx) in groups {
            for chunk in idx.chunks(Lane4::LANES) {
                let items: Vec<(&Scenario, &Design)> = chunk
                    .iter()
                    .filter_map(|&i| {
                        let (s, _) = preps[i].as_ref().ok()?;
                        Some((s, design_of(ctx, s, label)?))
                    })
                    .collect();
                if items.len() != chunk.len() {
                    continue;
                }
                // On a refusal the flights fly one by one below.
                if let Some(outs) = fly_lanes(ctx, &items) {
                    for (&i, o) in chunk.iter().zip(outs) {
                        batched[i][c] = Some(o);
                    }
                }
            }
        }
    }
    preps
        .into_iter()
        .zip(samples)
        .zip(batched)
        .map(|((p, &sample), mut done)| {
            let (s, keys) = match p {
                Ok(x) => x,
                Err(rows) => return Ok(rows),
            };
            let mut rows = Vec::with_capacity(l);
            for (c, label) in ctx.layout.controllers.iter().enumerate() {
                let run = sample * l as u64 + c as u64;
                let Some(d) = design_of(ctx, &s, label) else {
                    let message = format!("the sample has no controller labelled {label:?}");
                    rows.push(invalid_row(ctx, sample, (c, label), &keys, message));
                    continue;
                };
                let outcome = match (done[c].take(), ctx.traces) {
                    (Some((o, kept)), path_of) => {
                        if let (Some(path_of), Some(kept)) = (path_of, kept) {
                            write_trace(&path_of(run)?, &kept, crate::runner::csv_columns(&s))?;
                        }
                        o
                    }
                    (None, None) => match fly(&s, d, &mut Discard) {
                        Ok(o) => o,
                        Err(never) => match never {},
                    },
                    (None, Some(path_of)) => {
                        let mut sink = Decimate {
                            stride: ctx.file.trace_stride,
                            seen: 0,
                            kept: Vec::new(),
                        };
                        let o = match fly(&s, d, &mut sink) {
                            Ok(o) => o,
                            Err(never) => match never {},
                        };
                        write_trace(&path_of(run)?, &sink.kept, crate::runner::csv_columns(&s))?;
                        o
                    }
                };
                let status = RowStatus::of(&outcome.status);
                rows.push(Row {
                    run,
                    sample,
                    controller: label.clone(),
                    keys: keys.clone(),
                    status,
                    message: if status == RowStatus::Ok {
                        String::new()
                    } else {
                        outcome.status_message()
                    },
                    end_time: Some(outcome.end_time),
                    metrics: metric_values(&outcome, &s),
                });
            }
            Ok(rows)
        })
        .collect()
}

/// A one-line description of a sample's scenario error.
pub fn describe(e: &ScenarioError) -> String {
    match e {
        ScenarioError::InOverride { set, error } => match error.as_ref() {
            ScenarioError::Invalid {
                key,
                found,
                allowed,
            } => format!("--set {set}: `{key}` = {found}: allowed: {allowed}"),
            other => format!("--set {set}: {other}"),
        },
        other => other.to_string(),
    }
}

/// Writes a decimated trace as Parquet with the trajectory CSV's columns of the flight's
/// scenario (`cols`: [`crate::output::CsvColumns::header`] and the values of
/// [`crate::output::row_values`], the one column list both use); `lyapunov` is null where the
/// controller defines none (the CSV's `nan`).
fn write_trace(
    path: &std::path::Path,
    samples: &[Sample],
    cols: crate::output::CsvColumns,
) -> Result<(), StudyError> {
    let header = cols.header();
    let names: Vec<&str> = header.split(',').collect();
    let lyapunov = names.iter().position(|n| *n == "lyapunov");
    let columns = names
        .iter()
        .enumerate()
        .map(|(i, n)| {
            let ty = if Some(i) == lyapunov {
                ColumnType::NullableF64
            } else {
                ColumnType::F64
            };
            Column::new(*n, ty)
        })
        .collect();
    let table = |e: crate::output::table::TableError| StudyError::Table(e.to_string());
    let schema = Schema::new(columns).map_err(table)?;
    let mut w = TableWriter::create(schema, None, Some(path), 65_536).map_err(table)?;
    let mut values: Vec<f64> = Vec::with_capacity(names.len());
    let mut row: Vec<Value<'_>> = Vec::with_capacity(names.len());
    for s in samples {
        crate::output::row_values(s, cols, &mut values);
        row.clear();
        row.extend(values.iter().enumerate().map(|(i, v)| {
            if Some(i) == lyapunov {
                s.lyapunov.into()
            } else {
                Value::F64(*v)
            }
        }));
        w.push(&row).map_err(table)?;
    }
    w.finish().map_err(table)?;
    Ok(())
}
