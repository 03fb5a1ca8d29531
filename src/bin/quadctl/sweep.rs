//! `quadctl sweep`.

use crate::common::{Failure, bad_input, errln, other};
use quadctl::study::{Adjust, RunOptions, Shard, Study, StudyError, run_study};
use std::path::PathBuf;

#[derive(clap::Args)]
pub struct Args {
    /// The study file (TOML; see docs/studies.md).
    study: PathBuf,
    /// Output folder (default: out/<study name>, or out/<study name>-shard-I-of-N). Re-running
    /// the same command into the same folder resumes an interrupted study.
    #[arg(long, value_name = "DIR")]
    out: Option<PathBuf>,
    /// Run only the I-th of N contiguous slices of the samples (1-based), for clusters;
    /// join the shard folders with `quadctl merge`.
    #[arg(long, value_name = "I/N")]
    shard: Option<String>,
    /// Worker threads (default: all cores).
    #[arg(long, value_name = "N")]
    threads: Option<usize>,
    /// Also write each run's trajectory, every `trace_stride`-th logged sample, as
    /// DIR/traces/run-<n>.parquet.
    #[arg(long)]
    traces: bool,
    /// Replace the study's `samples` (random samples per grid cell).
    #[arg(long, value_name = "N")]
    samples: Option<u64>,
    /// Run only the first N samples (a reduced study, for a quick look or a test).
    #[arg(long, value_name = "N")]
    limit: Option<u64>,
    /// Shorten every flight to D seconds (the study's `duration`).
    #[arg(long, value_name = "S")]
    duration: Option<f64>,
    /// Replace the result of another command (a run's flights, a report) in the output folder
    /// (files quadctl did not write are never overwritten).
    #[arg(long)]
    force: bool,
}

pub fn failure(e: StudyError) -> Failure {
    if e.is_bad_input() {
        bad_input(e)
    } else {
        other(e)
    }
}

pub fn main(a: Args) -> Result<u8, Failure> {
    let shard = match &a.shard {
        Some(s) => s
            .parse::<Shard>()
            .map_err(|e| bad_input(format!("--shard {e}")))?,
        None => Shard::ALL,
    };
    if a.threads == Some(0) {
        return Err(bad_input("--threads 0: give at least 1"));
    }
    let study = Study::load(
        &a.study,
        Adjust {
            samples: a.samples,
            limit: a.limit,
            duration: a.duration,
        },
    )
    .map_err(failure)?;
    let out = a.out.unwrap_or_else(|| {
        let name = quadctl::output::folder::sanitize(study.name());
        if shard == Shard::ALL {
            PathBuf::from("out").join(name)
        } else {
            PathBuf::from("out").join(format!("{name}-shard-{}-of-{}", shard.index, shard.count))
        }
    });
    let opts = RunOptions {
        out: out.clone(),
        shard,
        threads: a.threads,
        traces: a.traces,
        progress: true,
        force: a.force,
    };
    let summary = run_study(&study, &opts).map_err(failure)?;
    errln(&format!("{} -> {}", summary.line(), out.display()));
    Ok(0)
}
