//! Writing results: the trajectory CSV and the summary JSON (SPEC §5, `docs/outputs.md`).
//!
//! Every file is written to a temporary name in its target folder and renamed into place when
//! complete, so a reader never sees a truncated file under the final name.

pub mod table;

use crate::sim::metrics::Metrics;
use crate::sim::{Sample, Status};
use serde::Serialize;
use std::io::Write;
use std::path::{Path, PathBuf};
use thiserror::Error;

/// The CSV header of SPEC §5, exactly.
pub const CSV_HEADER: &str = "t,x,y,z,psi,theta,phi,xd,yd,zd,psid,thetad,phid,u,tau_psi,tau_theta,tau_phi,x_ref,y_ref,z_ref,psi_ref,theta_ref,phi_ref,wind_x,wind_y,wind_z,energy,lyapunov";

/// A file could not be written.
#[derive(Debug, Error)]
#[error("cannot write {path}: {reason}")]
pub struct WriteError {
    /// The path.
    pub path: String,
    /// The OS reason.
    pub reason: String,
}

fn werr(path: &Path, e: impl std::fmt::Display) -> WriteError {
    WriteError {
        path: path.display().to_string(),
        reason: e.to_string(),
    }
}

/// Writes `bytes` to `path` atomically (temporary file in the same folder, then rename).
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), WriteError> {
    let dir = path
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    std::fs::create_dir_all(dir).map_err(|e| werr(dir, e))?;
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let tmp: PathBuf = dir.join(format!(".{name}.tmp-{}", std::process::id()));
    let result = (|| {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
        std::fs::rename(&tmp, path)
    })();
    if let Err(e) = result {
        let _ = std::fs::remove_file(&tmp);
        return Err(werr(path, e));
    }
    Ok(())
}

/// Appends a float in the shortest form that parses back to the same value (Ryu; about three
/// times faster than `Display`, which dominated the cost of writing a run).
fn num(out: &mut String, v: f64) {
    if v.is_finite() {
        out.push_str(ryu::Buffer::new().format_finite(v));
    } else {
        use std::fmt::Write as _;
        let _ = write!(out, "{v}");
    }
}

/// The trajectory as CSV text with [`CSV_HEADER`].
pub fn trajectory_csv(samples: &[Sample]) -> String {
    let mut out = String::with_capacity(samples.len() * 400 + CSV_HEADER.len() + 1);
    out.push_str(CSV_HEADER);
    out.push('\n');
    for s in samples {
        num(&mut out, s.t);
        for v in
            s.x.iter()
                .chain(s.u.iter())
                .chain(s.x_ref.iter().take(6))
                .chain(s.wind.iter())
        {
            out.push(',');
            num(&mut out, *v);
        }
        out.push(',');
        num(&mut out, s.energy);
        out.push(',');
        if let Some(v) = s.lyapunov {
            num(&mut out, v);
        }
        out.push('\n');
    }
    out
}

/// The summary of one run (`summary.json`).
#[derive(Debug, Clone, Serialize)]
pub struct Summary {
    /// Scenario name.
    pub scenario: String,
    /// FNV-1a 64 hash of the scenario file text.
    pub scenario_hash: String,
    /// The wind seed.
    pub seed: u64,
    /// quadctl version.
    pub quadctl_version: String,
    /// Controller name.
    pub controller: String,
    /// Controller settings (for example `k_e`).
    pub controller_settings: serde_json::Value,
    /// Thrust model flown.
    pub thrust_model: String,
    /// Why the run ended.
    pub status: Status,
    /// Human-readable status.
    pub status_message: String,
    /// Time of the last valid state (s).
    pub end_time: f64,
    /// The last state reached (SPEC §1 order).
    pub final_state: Vec<f64>,
    /// Integration step (s).
    pub dt: f64,
    /// Number of logged rows.
    pub rows: usize,
    /// The metrics.
    pub metrics: Metrics,
    /// Where the wall time is recorded (`timing.json` beside this file): kept out of the summary
    /// so that the same scenario, version and seed give a byte-identical summary.
    pub timing_file: String,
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
