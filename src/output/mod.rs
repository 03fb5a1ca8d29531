//! Writing results: the output-folder protocol ([`folder`]), the trajectory CSV (streamed row
//! by row as the run goes, so memory does not grow with the run), and the typed JSON files
//! (`docs/outputs.md` lists every field with its unit).

pub mod columns;
pub mod folder;
pub mod table;

pub use columns::{COLUMNS, Column, Group, Kind};

pub use folder::{AtomicFile, OutputDir, OutputError, write_atomic};

use crate::control::{ControllerConfig, ControllerKind};
use crate::metrics::Metrics;
use crate::sim::Sample;
use crate::sim::{SampleSink, Status};
use serde::Serialize;
use std::io::Write;

/// An upper bound of the bytes of one CSV number and its separator (at most 24 characters).
pub const CSV_NUMBER_BYTES: u64 = 25;

/// The shortest decimal text that parses back to the finite `v`, in two pieces to append in
/// order, written as Ryu writes it (`20.0`, `0.001`, `1e-7`, `1.5e23`): Żmij's digits (the
/// `zmij` crate, about twice as fast as `ryu` here) with the `+` of a positive exponent
/// dropped, which makes the text identical to Ryu's (tested on millions of doubles).
pub fn shortest(buf: &mut zmij::Buffer, v: f64) -> (&str, &str) {
    let s = buf.format_finite(v);
    // Both write plain decimals below 1e16; only exponent notation can hold a `+`.
    if v.abs() < 1e15 {
        return (s, "");
    }
    match s.find('+') {
        Some(i) => (&s[..i], &s[i + 1..]),
        None => (s, ""),
    }
}

/// Appends a float in the shortest form that parses back to the same value ([`shortest`]);
/// NaN as `nan` and infinities as `inf`/`-inf`, which every CSV reader in Python, MATLAB,
/// pandas, polars and DuckDB parses as floats.
pub fn push_num(out: &mut Vec<u8>, v: f64) {
    if v.is_finite() {
        let mut buf = zmij::Buffer::new();
        let (a, b) = shortest(&mut buf, v);
        out.extend_from_slice(a.as_bytes());
        out.extend_from_slice(b.as_bytes());
    } else if v.is_nan() {
        out.extend_from_slice(b"nan");
    } else if v > 0.0 {
        out.extend_from_slice(b"inf");
    } else {
        out.extend_from_slice(b"-inf");
    }
}

/// The optional column groups of a trajectory CSV (none: the [`columns::Group::Core`]
/// columns alone).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct CsvColumns {
    /// The [`columns::Group::Measured`] columns (a `[sensors]` table is given).
    pub measured: bool,
    /// The [`columns::Group::Rotors`] columns (the rigid-body plant).
    pub rotors: bool,
    /// The [`columns::Group::Attitude`] columns (a geometric controller in the scenario).
    pub attitude: bool,
}

impl CsvColumns {
    /// Whether the columns of `group` are written.
    pub fn includes(&self, group: Group) -> bool {
        match group {
            Group::Core => true,
            Group::Measured => self.measured,
            Group::Rotors => self.rotors,
            Group::Attitude => self.attitude,
        }
    }

    /// The columns written, in order: those of [`columns::COLUMNS`] whose group is included.
    pub fn columns(&self) -> impl Iterator<Item = &'static Column> + '_ {
        columns::COLUMNS.iter().filter(|c| self.includes(c.group))
    }

    /// The header line (without newline): the names of [`CsvColumns::columns`].
    pub fn header(&self) -> String {
        self.columns().map(|c| c.name).collect::<Vec<_>>().join(",")
    }

    /// The number of columns.
    pub fn count(&self) -> usize {
        self.columns().count()
    }
}

/// Appends one sample as a CSV row with the [`columns::Group::Core`] columns. A controller without a
/// Lyapunov function gets `nan` in that column.
pub fn push_row(out: &mut Vec<u8>, s: &Sample) {
    push_row_with(out, s, CsvColumns::default());
}

/// Appends one sample as a CSV row with the columns of `cols` ([`CsvColumns::header`]); a
/// group the sample lacks is written as `nan`s.
/// The values of one row in the columns of `cols.header()` (for tables held in memory, such as
/// the Python bindings'); `saturated` as 1.0 or 0.0. `push_row_with` writes the same values
/// (a unit test checks that they agree column by column).
pub fn row_values(s: &Sample, cols: CsvColumns, out: &mut Vec<f64>) {
    out.clear();
    out.extend(cols.columns().map(|c| (c.value)(s)));
}

/// The text of each column's last number, so that a value repeated from the row before
/// (references, wind, constant inputs: half of a typical row) is copied, not formatted again.
/// Held inline (no allocation); columns past [`RowCache::COLUMNS`] are always formatted.
#[derive(Debug, Clone)]
pub struct RowCache {
    last: [(u64, u8, [u8; 32]); RowCache::COLUMNS],
}

impl Default for RowCache {
    fn default() -> Self {
        RowCache {
            last: [(0, 0, [0; 32]); RowCache::COLUMNS],
        }
    }
}

impl RowCache {
    /// The columns cached (a CSV has at most 66).
    pub const COLUMNS: usize = 72;

    fn push(&mut self, out: &mut Vec<u8>, col: usize, v: f64) {
        let Some((bits, len, text)) = self.last.get_mut(col) else {
            push_num(out, v);
            return;
        };
        // An entry is stored for finite values only (`len > 0`), so NaN never matches.
        if *len > 0 && *bits == v.to_bits() {
            out.extend_from_slice(&text[..usize::from(*len)]);
            return;
        }
        let start = out.len();
        push_num(out, v);
        let written = &out[start..];
        if v.is_finite() && written.len() <= 32 {
            text[..written.len()].copy_from_slice(written);
            *len = written.len() as u8;
            *bits = v.to_bits();
        } else {
            *len = 0;
        }
    }
}

/// Appends one sample as a CSV row in the columns of `cols.header()`.
pub fn push_row_with(out: &mut Vec<u8>, s: &Sample, cols: CsvColumns) {
    push_row_cached(out, s, cols, &mut RowCache::default());
}

/// [`push_row_with`], reusing the text of values unchanged since the previous row written
/// with the same `cache` (the same bytes either way).
pub fn push_row_cached(out: &mut Vec<u8>, s: &Sample, cols: CsvColumns, cache: &mut RowCache) {
    for (i, c) in cols.columns().enumerate() {
        if i > 0 {
            out.push(b',');
        }
        let v = (c.value)(s);
        match c.kind {
            Kind::Number => cache.push(out, i, v),
            Kind::Flag if v.is_nan() => out.extend_from_slice(b"nan"),
            Kind::Flag => out.push(if v != 0.0 { b'1' } else { b'0' }),
        }
    }
    out.push(b'\n');
}

/// The trajectory as CSV text with the [`columns::Group::Core`] columns (for logs held in
/// memory).
pub fn trajectory_csv(samples: &[Sample]) -> String {
    use rayon::prelude::*;
    // Blocks of rows formatted in parallel, each with its own cache (the cache changes only
    // the speed, never the bytes), then joined in order.
    let blocks: Vec<Vec<u8>> = samples
        .par_chunks(4096)
        .map(|block| {
            let mut out = Vec::with_capacity(block.len() * 400);
            let mut cache = RowCache::default();
            for s in block {
                push_row_cached(&mut out, s, CsvColumns::default(), &mut cache);
            }
            out
        })
        .collect();
    let mut out = Vec::with_capacity(blocks.iter().map(Vec::len).sum::<usize>() + 512);
    out.extend_from_slice(columns::core_header().as_bytes());
    out.push(b'\n');
    for b in &blocks {
        out.extend_from_slice(b);
    }
    String::from_utf8(out).unwrap_or_default()
}

/// A [`SampleSink`] that hands batches of samples to a [`CsvSink`] on another thread through
/// a bounded channel (at most `4 × 512` samples in flight), so that the flight and the CSV
/// formatting run on two cores; see [`pipelined_csv`].
pub struct CsvPipe {
    tx: Option<std::sync::mpsc::SyncSender<Vec<Sample>>>,
    batch: Vec<Sample>,
}

impl CsvPipe {
    const BATCH: usize = 512;

    fn send(&mut self) -> std::io::Result<()> {
        if self.batch.is_empty() {
            return Ok(());
        }
        let full = std::mem::replace(&mut self.batch, Vec::with_capacity(Self::BATCH));
        match &self.tx {
            Some(tx) => tx.send(full).map_err(|_| {
                std::io::Error::other("the CSV writer stopped (its error is reported instead)")
            }),
            None => Ok(()),
        }
    }
}

impl SampleSink for CsvPipe {
    type Error = std::io::Error;

    fn push(&mut self, s: &Sample) -> Result<(), std::io::Error> {
        self.batch.push(*s);
        if self.batch.len() >= Self::BATCH {
            self.send()?;
        }
        Ok(())
    }
}

/// Runs `fill` with a [`CsvPipe`] whose rows a second thread writes to `out` in the columns of
/// `cols` (header first): the same bytes as a [`CsvSink`] on `out`. A write error stops the
/// pipe and is returned (in preference to the error it causes on the sending side).
pub fn pipelined_csv<W: Write + Send, R>(
    out: W,
    cols: CsvColumns,
    fill: impl FnOnce(&mut CsvPipe) -> std::io::Result<R>,
) -> std::io::Result<R> {
    let (tx, rx) = std::sync::mpsc::sync_channel::<Vec<Sample>>(4);
    std::thread::scope(|scope| {
        let writer = scope.spawn(move || -> std::io::Result<()> {
            let mut sink = CsvSink::with_columns(out, cols)?;
            for batch in rx {
                for s in &batch {
                    sink.push(s)?;
                }
            }
            sink.out.flush()
        });
        let mut pipe = CsvPipe {
            tx: Some(tx),
            batch: Vec::with_capacity(CsvPipe::BATCH),
        };
        let r = fill(&mut pipe).and_then(|r| pipe.send().map(|()| r));
        pipe.tx = None;
        let w = writer
            .join()
            .unwrap_or_else(|_| Err(std::io::Error::other("the CSV writer panicked")));
        match (r, w) {
            (_, Err(e)) => Err(e),
            (r, Ok(())) => r,
        }
    })
}

/// A [`SampleSink`] that writes CSV rows to a writer as the run produces them, through a
/// reusable row buffer (no allocation per row once warm).
pub struct CsvSink<W: Write> {
    out: W,
    row: Vec<u8>,
    cols: CsvColumns,
    cache: RowCache,
}

impl<W: Write> CsvSink<W> {
    /// Writes the header of the [`columns::Group::Core`] columns and returns the sink.
    pub fn new(out: W) -> std::io::Result<CsvSink<W>> {
        Self::with_columns(out, CsvColumns::default())
    }

    /// Writes the header of `cols` and returns a sink writing those columns.
    pub fn with_columns(mut out: W, cols: CsvColumns) -> std::io::Result<CsvSink<W>> {
        out.write_all(cols.header().as_bytes())?;
        out.write_all(b"\n")?;
        Ok(CsvSink {
            out,
            row: Vec::with_capacity(1024),
            cols,
            cache: RowCache::default(),
        })
    }

    /// The writer back.
    pub fn into_inner(self) -> W {
        self.out
    }
}

impl<W: Write> SampleSink for CsvSink<W> {
    type Error = std::io::Error;

    fn push(&mut self, s: &Sample) -> Result<(), std::io::Error> {
        self.row.clear();
        push_row_cached(&mut self.row, s, self.cols, &mut self.cache);
        self.out.write_all(&self.row)
    }
}

/// A controller's settings as recorded in `summary.json`.
#[serde_with::skip_serializing_none]
#[derive(Debug, Clone, PartialEq, Serialize, Default)]
pub struct ControllerSettings {
    /// The energy gain as configured (energy-based only).
    pub k_e: Option<f64>,
    /// The energy gain in force, after `k_e_mode` (energy-based only).
    pub k_e_effective: Option<f64>,
    /// `plain` or `normalized` (energy-based only).
    pub k_e_mode: Option<crate::control::KeMode>,
    /// Poles per channel as `[re, im]` (pole placement only).
    pub poles: Option<PolesOut>,
    /// The gains per axis (geometric only).
    pub geometric: Option<GeometricOut>,
    /// The gain `K` and the input at zero error `u₀` (linear only).
    pub linear: Option<LinearOut>,
}

/// A `linear` entry's gain and input at zero error, as its `gain` and `u0` keys take them.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LinearOut {
    /// `K`: 4 rows (inputs `u, τ_ψ, τ_θ, τ_φ`) of 12 values (state error `x y z ψ θ φ` and
    /// their rates).
    pub gain: Vec<[f64; 12]>,
    /// `u₀ = [u, τ_ψ, τ_θ, τ_φ]` (N, N m): the entry's, or the design model's hover input.
    pub u0: [f64; 4],
}

/// A geometric entry's gains per axis `[x, y, z]` and whether it flies the angular
/// feed-forward.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct GeometricOut {
    /// `k_x` (N/m).
    pub k_x: [f64; 3],
    /// `k_v` (N s/m).
    pub k_v: [f64; 3],
    /// `k_R` (N m).
    pub k_r: [f64; 3],
    /// `k_Ω` (N m s).
    pub k_omega: [f64; 3],
    /// Where `Ω_d`, `Ω̇_d` come from: `exact`, `flat` or `none`.
    pub angular_feedforward: crate::control::geometric::AngularFeedforward,
}

/// Pole-placement poles as `[re, im]` pairs per channel.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PolesOut {
    /// `(z, ż)`.
    pub z: Vec<[f64; 2]>,
    /// `(ψ, ψ̇)`.
    pub psi: Vec<[f64; 2]>,
    /// `(x, θ, ẋ, θ̇)`.
    pub x: Vec<[f64; 2]>,
    /// `(y, φ, ẏ, φ̇)`.
    pub y: Vec<[f64; 2]>,
}

impl ControllerSettings {
    /// The settings of an entry designed on `model`; `k_e_effective` is the gain the designed
    /// law uses.
    pub fn of(
        c: &ControllerConfig,
        k_e_effective: Option<f64>,
        model: &crate::model::Quadrotor,
    ) -> ControllerSettings {
        match c {
            ControllerConfig::Energy { k_e, k_e_mode, .. } => ControllerSettings {
                k_e: Some(*k_e),
                k_e_effective,
                k_e_mode: Some(*k_e_mode),
                ..ControllerSettings::default()
            },
            ControllerConfig::Geometric { .. } => ControllerSettings {
                geometric: c.geometric().map(|(g, angular_feedforward)| GeometricOut {
                    k_x: g.k_x.into(),
                    k_v: g.k_v.into(),
                    k_r: g.k_r.into(),
                    k_omega: g.k_omega.into(),
                    angular_feedforward,
                }),
                ..ControllerSettings::default()
            },
            ControllerConfig::Lqr { .. } | ControllerConfig::OpenLoop { .. } => {
                ControllerSettings::default()
            }
            ControllerConfig::Linear { .. } => ControllerSettings {
                linear: c
                    .given_gain(model)
                    .and_then(Result::ok)
                    .map(|(k, u0)| LinearOut {
                        gain: (0..4).map(|i| std::array::from_fn(|j| k[(i, j)])).collect(),
                        u0: u0.into(),
                    }),
                ..ControllerSettings::default()
            },
            ControllerConfig::Custom { .. } => ControllerSettings::default(),
            ControllerConfig::PolePlacement { .. } => {
                let poles = c.channel_poles().and_then(Result::ok).map(|p| {
                    let f = |v: &[nalgebra::Complex<f64>]| {
                        v.iter().map(|c| [c.re, c.im]).collect::<Vec<_>>()
                    };
                    PolesOut {
                        z: f(&p.z),
                        psi: f(&p.psi),
                        x: f(&p.x),
                        y: f(&p.y),
                    }
                });
                ControllerSettings {
                    poles,
                    ..ControllerSettings::default()
                }
            }
        }
    }
}

/// The summary of one flight (`summary.json`).
#[derive(Debug, Clone, Serialize)]
pub struct Summary {
    /// Scenario name.
    pub scenario: String,
    /// FNV-1a 64 hash of the resolved scenario text (`scenario.toml` in the parent folder).
    pub scenario_hash: String,
    /// The seed of everything random.
    pub seed: u64,
    /// quadctl version.
    pub quadctl_version: String,
    /// The controller's label (its folder name; the kind's name unless the entry sets one).
    pub controller: String,
    /// The control law.
    pub kind: ControllerKind,
    /// Controller settings.
    pub controller_settings: ControllerSettings,
    /// Thrust model of the design model (and of the plant flown with `plant = "model"`).
    pub thrust_model: String,
    /// The plant flown: `model` or `rigid-body`.
    pub plant: String,
    /// The resolved vehicle.
    pub vehicle: VehicleOut,
    /// Why the run ended.
    pub status: Status,
    /// Human-readable status.
    pub status_message: String,
    /// Time of the last valid state (s).
    pub end_time: f64,
    /// The last state reached (docs/model.md §1 order).
    pub final_state: Vec<f64>,
    /// The largest tilt of any state flown (deg): the angle between body and world `z`.
    pub max_tilt_deg: f64,
    /// Integration step (s).
    pub dt: f64,
    /// Number of logged rows.
    pub rows: usize,
    /// The metrics, accumulated at every step; `null` when the run ended before its first
    /// step. A metric that is not a finite number is left out and named in
    /// `undefined_metrics`.
    pub metrics: Option<serde_json::Value>,
    /// Metrics left out because they are not finite numbers (they overflowed).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub undefined_metrics: Vec<String>,
    /// For the energy-based law: the largest altitude error below the set-point (m) for which
    /// its vertical damping stays positive (docs/model.md §4.5).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub energy_damping_bound_m: Option<f64>,
    /// Warnings about the scenario (for example a climb beyond the damping bound).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub warnings: Vec<String>,
    /// Rigid-body plant only: the fraction of control samples whose request the rotors could
    /// not meet (allocation limited).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub saturated_fraction: Option<f64>,
    /// Rigid-body plant only: the largest rotor speed acting at any step (rad/s).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub peak_rotor_speed: Option<f64>,
    /// Rigid-body plant only: `Σ k_T Ω_max² / (m g)`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub thrust_to_weight: Option<f64>,
    /// Rigid-body plant only: `∫ Σ k_Q Ω_i³ dt` (J), the work of the rotors against their drag
    /// torque.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub rotor_energy_j: Option<f64>,
    /// Where the wall time is recorded (`timing.json` beside this file): kept out of the summary
    /// so that the same scenario, version and seed give a byte-identical summary.
    pub timing_file: String,
}

/// The resolved vehicle in `summary.json`.
#[serde_with::skip_serializing_none]
#[derive(Debug, Clone, Serialize)]
pub struct VehicleOut {
    /// The preset the values start from.
    pub preset: String,
    /// Mass (kg).
    pub mass: f64,
    /// `[Ixx, Iyy, Izz]` (kg m²).
    pub inertia: [f64; 3],
    /// Gravity (m/s²).
    pub g: f64,
    /// The rotors (rigid-body plant only: the model plant ignores them).
    pub rotors: Option<RotorsOut>,
}

/// The rotor set in `summary.json`: the rotors' keys, then the hover speeds and the drag.
#[derive(Debug, Clone, Serialize)]
pub struct RotorsOut {
    /// Geometry, coefficients, motor lag and limits.
    #[serde(flatten)]
    pub rotors: crate::plant::Rotors,
    /// Hover rotor speeds (rad/s).
    pub hover_rotor_speeds: [f64; 4],
    /// Frame drag `[c_x, c_y, c_z]` (N/(m/s)²).
    pub drag_coefficients: [f64; 3],
    /// Rotor drag `[k_d, k_d, k_z]` (N/((rad/s)(m/s))).
    pub rotor_drag: [f64; 3],
}

impl VehicleOut {
    /// The record of `v` (preset `preset`), with its rotors when `body` (the rigid-body plant)
    /// is given.
    pub fn of(
        preset: crate::plant::Preset,
        v: &crate::plant::Vehicle,
        body: Option<&crate::plant::RigidBody>,
    ) -> VehicleOut {
        VehicleOut {
            preset: preset.name().to_string(),
            mass: v.mass,
            inertia: v.inertia.into(),
            g: v.g,
            rotors: body.map(|b| RotorsOut {
                rotors: b.vehicle().rotors,
                hover_rotor_speeds: b.hover_rotor_speeds(),
                drag_coefficients: b.vehicle().drag.frame.into(),
                rotor_drag: b.vehicle().drag.rotor.into(),
            }),
        }
    }
}

/// Metrics as JSON with non-finite values left out; returns the names left out.
pub fn metrics_json(m: &Metrics) -> (Option<serde_json::Value>, Vec<String>) {
    if m.steps == 0 {
        return (None, Vec::new());
    }
    let mut undefined = Vec::new();
    let mut v = serde_json::to_value(m).unwrap_or(serde_json::Value::Null);
    fn prune(v: &mut serde_json::Value, path: &str, out: &mut Vec<String>, m: &Metrics) {
        if let serde_json::Value::Object(map) = v {
            let keys: Vec<String> = map.keys().cloned().collect();
            for k in keys {
                let p = if path.is_empty() {
                    k.clone()
                } else {
                    format!("{path}.{k}")
                };
                let Some(child) = map.get_mut(&k) else {
                    continue;
                };
                if child.is_object() {
                    prune(child, &p, out, m);
                } else if child.is_null() && numeric_null(m, &p) {
                    map.remove(&k);
                    out.push(p);
                }
            }
        }
    }
    prune(&mut v, "", &mut undefined, m);
    (Some(v), undefined)
}

/// Whether a `null` at `path` stands for a non-finite number (serde_json writes NaN and
/// infinities as `null`) rather than an absent optional metric.
fn numeric_null(m: &Metrics, path: &str) -> bool {
    let opt = |o: Option<f64>| o.is_some();
    match path {
        "max_position_deviation_during_gust" => opt(m.max_position_deviation_during_gust),
        "max_position_deviation_before_gust" => opt(m.max_position_deviation_before_gust),
        "max_lyapunov" => opt(m.max_lyapunov),
        "lyapunov_increase_fraction" => opt(m.lyapunov_increase_fraction),
        _ => true,
    }
}

/// The wall time of one run (`timing.json`): the only output that varies between runs.
#[derive(Debug, Clone, Serialize)]
pub struct Timing {
    /// Wall time of the simulation alone (s).
    pub wall_time_s: f64,
    /// Steps simulated.
    pub steps: usize,
    /// Steps per second.
    pub steps_per_second: f64,
}

/// Serializes to pretty JSON (infallible for these types; errors become a JSON string).
pub fn to_json<T: Serialize>(v: &T) -> String {
    serde_json::to_string_pretty(v).unwrap_or_else(|e| format!("{{\"error\": \"{e}\"}}"))
}

#[cfg(test)]
mod tests {

    fn samples(n: usize) -> Vec<Sample> {
        (0..n)
            .map(|k| Sample {
                t: k as f64 * 0.01,
                x: crate::model::State::from_fn(|i, _| (k * 12 + i) as f64 * 0.001),
                u: crate::model::Input::new(9.81, 0.0, 0.0, 0.0),
                x_ref: crate::model::State::zeros(),
                wind: nalgebra::Vector3::new(0.0, 1.5, 0.0),
                energy: 1.0 + k as f64,
                lyapunov: Some(0.5),
                measured: None,
                rotors: None,
                attitude: None,
            })
            .collect()
    }

    /// The pipelined writer gives the bytes of a plain `CsvSink`, and a write error on its
    /// thread is the error returned (not the sending side's "writer stopped").
    #[test]
    fn pipelined_csv_writes_the_same_bytes_and_reports_write_errors() {
        let rows = samples(3000);
        let mut plain = CsvSink::new(Vec::new()).unwrap();
        for s in &rows {
            plain.push(s).unwrap();
        }
        let want = plain.into_inner();
        let mut got = Vec::new();
        let n = pipelined_csv(&mut got, CsvColumns::default(), |pipe| {
            for s in &rows {
                pipe.push(s)?;
            }
            Ok(rows.len())
        })
        .unwrap();
        assert_eq!(n, 3000);
        assert_eq!(got, want);
        struct Full(usize);
        impl std::io::Write for Full {
            fn write(&mut self, b: &[u8]) -> std::io::Result<usize> {
                if self.0 < b.len() {
                    return Err(std::io::Error::new(
                        std::io::ErrorKind::StorageFull,
                        "disk full",
                    ));
                }
                self.0 -= b.len();
                Ok(b.len())
            }
            fn flush(&mut self) -> std::io::Result<()> {
                Ok(())
            }
        }
        let err = pipelined_csv(Full(100_000), CsvColumns::default(), |pipe| {
            for s in &rows {
                pipe.push(s)?;
            }
            Ok(())
        })
        .unwrap_err();
        assert_eq!(err.kind(), std::io::ErrorKind::StorageFull, "{err}");
    }

    /// [`push_num`]'s text is Ryu's, byte for byte, on random bit patterns (subnormals, huge
    /// and tiny exponents), decimal-looking values and powers of ten: the CSV text of every
    /// earlier result is unchanged by the switch to Żmij's digits.
    #[test]
    fn shortest_text_is_ryus() {
        let mut rng = crate::rng::Rng::new(3);
        let mut checked = 0;
        let mut out = Vec::new();
        for i in 0..2_000_000u64 {
            let v = match i % 4 {
                0 => f64::from_bits(rng.next_u64()),
                1 => (rng.uniform() - 0.5) * 10f64.powi((i % 61) as i32 - 30),
                2 => (i % 100_003) as f64 / 100.0,
                _ => 10f64.powi((i % 600) as i32 - 300),
            };
            if !v.is_finite() {
                continue;
            }
            out.clear();
            push_num(&mut out, v);
            let want = ryu::Buffer::new().format_finite(v).to_string();
            assert_eq!(std::str::from_utf8(&out).ok(), Some(want.as_str()), "{v:e}");
            checked += 1;
        }
        assert!(checked > 1_900_000, "{checked}");
    }

    use super::*;

    #[test]
    fn row_values_match_the_csv_row_and_header() {
        let mut s = Sample {
            t: 0.25,
            x: crate::model::State::from_fn(|i, _| i as f64 * 0.5 - 1.0),
            u: crate::model::Input::new(9.81, 0.1, -0.2, 0.3),
            x_ref: crate::model::State::from_fn(|i, _| 2.0 + i as f64),
            wind: nalgebra::Vector3::new(0.0, 4.5, -1.0),
            energy: 123.5,
            lyapunov: Some(7.25),
            measured: Some(crate::model::State::from_fn(|i, _| 10.0 + i as f64)),
            rotors: None,
            attitude: None,
        };
        for (measured, rotors) in [(false, false), (true, false), (true, true), (false, true)] {
            if rotors {
                s.rotors = Some(crate::sim::RotorSample {
                    speeds: [1.0, 2.0, 3.0, 4.0],
                    commands: [5.0, 6.0, 7.0, 8.0],
                    saturated: true,
                    quaternion: [1.0, 0.0, 0.0, 0.0],
                });
            }
            let cols = CsvColumns {
                measured,
                rotors,
                attitude: false,
            };
            let mut text = Vec::new();
            push_row_with(&mut text, &s, cols);
            let text = String::from_utf8(text).unwrap();
            let parsed: Vec<f64> = text.trim().split(',').map(|v| v.parse().unwrap()).collect();
            let mut values = Vec::new();
            row_values(&s, cols, &mut values);
            assert_eq!(cols.header().split(',').count(), values.len());
            assert_eq!(parsed, values, "measured {measured}, rotors {rotors}");
        }
    }
}
