//! `quadctl reproduce`.

use crate::common::{Failure, bad_input, other, outln, output_failure, overrides};
use quadctl::reproduce::ReproduceError;
use std::path::PathBuf;

#[derive(clap::Args)]
pub struct Args {
    /// Output folder (created; a folder holding an earlier quadctl result is replaced
    /// file by file, any other non-empty folder needs --force).
    #[arg(long, value_name = "DIR", default_value = "results")]
    out: PathBuf,
    /// Write into a non-empty folder that does not hold a quadctl result (files quadctl did
    /// not write are never overwritten).
    #[arg(long)]
    force: bool,
    /// Shorten every run to this many seconds (a quick look; the report says so). A value
    /// beyond a run's own duration leaves it as it is.
    #[arg(long, value_name = "SECONDS")]
    duration: Option<f64>,
    /// K_E values of the sweep, comma-separated (default 0,0.5,1,2,3,5,7.5,10,15,20,25,30).
    #[arg(long, value_delimiter = ',', value_name = "LIST")]
    sweep: Option<Vec<f64>>,
    /// Change a value of both paper scenarios before they are validated (KEY=VALUE as for
    /// `run`, e.g. vehicle.thrust_model="rigid-body"). Repeatable.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    set: Vec<String>,
}

pub fn main(a: Args) -> Result<u8, Failure> {
    use std::io::IsTerminal;
    let opts = quadctl::reproduce::Options {
        out: a.out.clone(),
        duration: a.duration,
        sweep: a
            .sweep
            .unwrap_or_else(|| quadctl::reproduce::DEFAULT_SWEEP.to_vec()),
        progress: std::io::stderr().is_terminal(),
        force: a.force,
        overrides: overrides(&a.set)?,
    };
    let outcome = quadctl::reproduce::reproduce(&opts).map_err(|e| match e {
        ReproduceError::Write(w) => output_failure(w),
        e @ (ReproduceError::Option(_)
        | ReproduceError::Scenario { .. }
        | ReproduceError::Design(_)) => bad_input(e),
        e => other(e),
    })?;
    outln(&format!(
        "wrote {} ({} figures, report.html, claims.json, metrics.json) in {:.2} s",
        a.out.display(),
        outcome.figures.len(),
        outcome.wall_time_s
    ));
    for c in &outcome.claims {
        outln(&format!(
            "  claim {}: {:<14} {}",
            c.id,
            c.verdict.text(),
            c.claim
        ));
    }
    let early = outcome.cases.iter().any(|c| {
        c.flights.iter().any(|f| !f.outcome.status.is_ok()) || c.sweep.iter().any(|p| p.ended_early)
    });
    if early {
        outln("a simulation ended early (a flight or a sweep point): see metrics.json");
        return Ok(3);
    }
    Ok(0)
}
