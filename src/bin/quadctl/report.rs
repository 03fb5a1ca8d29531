//! `quadctl report`.

use crate::common::{Failure, bad_input, other, outln};
use std::path::PathBuf;

#[derive(clap::Args)]
pub struct Args {
    /// Folders written by `quadctl run` (each holds scenario.toml and
    /// <label>/trajectory.csv, summary.json). Several are overlaid.
    #[arg(value_name = "DIR", required = true)]
    dirs: Vec<PathBuf>,
    /// Output folder (default: DIR/report for the first DIR).
    #[arg(long, value_name = "DIR")]
    out: Option<PathBuf>,
    /// Write into a non-empty folder that does not hold a quadctl result, or replace the result
    /// of another command in it (files quadctl did not write are never overwritten; an output
    /// folder that is one of the DIRs is always refused).
    #[arg(long)]
    force: bool,
}

pub fn main(a: Args) -> Result<u8, Failure> {
    let out = a.out.clone().unwrap_or_else(|| a.dirs[0].join("report"));
    let opts = quadctl::report::Options {
        dirs: a.dirs,
        out: out.clone(),
        force: a.force,
    };
    let outcome = quadctl::report::report(&opts).map_err(|e| {
        if e.is_bad_input() {
            bad_input(e)
        } else {
            other(e)
        }
    })?;
    outln(&format!(
        "wrote {} ({} runs; figures {}; report.html)",
        out.display(),
        outcome.runs,
        outcome.figures.join(", ")
    ));
    Ok(0)
}
