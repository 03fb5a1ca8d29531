//! Writing results: the output-folder protocol ([`folder`]), the trajectory CSV (streamed row
//! by row as the run goes, so memory does not grow with the run), and the typed JSON files
//! (`docs/outputs.md` lists every field with its unit).

pub mod folder;
pub mod table;

pub use folder::{AtomicFile, OutputDir, OutputError, write_atomic};

use crate::control::{ControllerConfig, ControllerKind};
use crate::sim::Sample;
use crate::sim::metrics::Metrics;
use crate::sim::{SampleSink, Status};
use serde::Serialize;
use std::io::Write;

/// The CSV header (docs/outputs.md), exactly.
pub const CSV_HEADER: &str = "t,x,y,z,psi,theta,phi,xd,yd,zd,psid,thetad,phid,u,tau_psi,tau_theta,tau_phi,x_ref,y_ref,z_ref,psi_ref,theta_ref,phi_ref,wind_x,wind_y,wind_z,energy,lyapunov,xd_ref,yd_ref,zd_ref,psid_ref,thetad_ref,phid_ref";

/// An upper bound of the bytes of one CSV row (34 numbers of at most 24 characters).
pub const CSV_ROW_BYTES: u64 = 34 * 25;

/// Appends a float in the shortest form that parses back to the same value (Ryu); NaN as
/// `nan` and infinities as `inf`/`-inf`, which every CSV reader in Python, MATLAB, pandas,
/// polars and DuckDB parses as floats.
pub fn push_num(out: &mut Vec<u8>, v: f64) {
    if v.is_finite() {
        out.extend_from_slice(ryu::Buffer::new().format_finite(v).as_bytes());
    } else if v.is_nan() {
        out.extend_from_slice(b"nan");
    } else if v > 0.0 {
        out.extend_from_slice(b"inf");
    } else {
        out.extend_from_slice(b"-inf");
    }
}

/// Appends one sample as a CSV row with [`CSV_HEADER`]'s columns. A controller without a
/// Lyapunov function gets `nan` in that column.
pub fn push_row(out: &mut Vec<u8>, s: &Sample) {
    push_num(out, s.t);
    for v in
        s.x.iter()
            .chain(s.u.iter())
            .chain(s.x_ref.iter().take(6))
            .chain(s.wind.iter())
    {
        out.push(b',');
        push_num(out, *v);
    }
    out.push(b',');
    push_num(out, s.energy);
    out.push(b',');
    push_num(out, s.lyapunov.unwrap_or(f64::NAN));
    for v in s.x_ref.iter().skip(6) {
        out.push(b',');
        push_num(out, *v);
    }
    out.push(b'\n');
}

/// The trajectory as CSV text with [`CSV_HEADER`] (for logs held in memory).
pub fn trajectory_csv(samples: &[Sample]) -> String {
    let mut out = Vec::with_capacity(samples.len() * 400 + CSV_HEADER.len() + 1);
    out.extend_from_slice(CSV_HEADER.as_bytes());
    out.push(b'\n');
    for s in samples {
        push_row(&mut out, s);
    }
    String::from_utf8(out).unwrap_or_default()
}

/// A [`SampleSink`] that writes CSV rows to a writer as the run produces them, through a
/// reusable row buffer (no allocation per row once warm).
pub struct CsvSink<W: Write> {
    out: W,
    row: Vec<u8>,
}

impl<W: Write> CsvSink<W> {
    /// Writes the header and returns the sink.
    pub fn new(mut out: W) -> std::io::Result<CsvSink<W>> {
        out.write_all(CSV_HEADER.as_bytes())?;
        out.write_all(b"\n")?;
        Ok(CsvSink {
            out,
            row: Vec::with_capacity(1024),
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
        push_row(&mut self.row, s);
        self.out.write_all(&self.row)
    }
}

/// A controller's settings as recorded in `summary.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Default)]
pub struct ControllerSettings {
    /// The energy gain as configured (energy-based only).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub k_e: Option<f64>,
    /// The energy gain in force, after `k_e_mode` (energy-based only).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub k_e_effective: Option<f64>,
    /// `plain` or `normalized` (energy-based only).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub k_e_mode: Option<crate::control::KeMode>,
    /// Poles per channel as `[re, im]` (pole placement only).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub poles: Option<PolesOut>,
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
    /// The settings of an entry; `k_e_effective` is the gain the designed law uses.
    pub fn of(c: &ControllerConfig, k_e_effective: Option<f64>) -> ControllerSettings {
        match c {
            ControllerConfig::Energy { k_e, k_e_mode, .. } => ControllerSettings {
                k_e: Some(*k_e),
                k_e_effective,
                k_e_mode: Some(*k_e_mode),
                poles: None,
            },
            ControllerConfig::Lqr { .. } => ControllerSettings::default(),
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
    /// Thrust model flown.
    pub thrust_model: String,
    /// Why the run ended.
    pub status: Status,
    /// Human-readable status.
    pub status_message: String,
    /// Time of the last valid state (s).
    pub end_time: f64,
    /// The last state reached (docs/model.md §1 order).
    pub final_state: Vec<f64>,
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
    /// Where the wall time is recorded (`timing.json` beside this file): kept out of the summary
    /// so that the same scenario, version and seed give a byte-identical summary.
    pub timing_file: String,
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
