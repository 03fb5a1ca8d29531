//! `quadctl sweep`.

use crate::common::{Failure, bad_input, errln, other};
use quadctl::study::progress::PROGRESS_EVERY_S;
use quadctl::study::{Adjust, RunOptions, Shard, Study, StudyError, run_study};
use std::path::PathBuf;
use std::sync::OnceLock;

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
    /// Without a terminal (a log file, a cluster job), print a progress line at most every S
    /// seconds.
    #[arg(long, value_name = "S", default_value_t = PROGRESS_EVERY_S)]
    progress_every: f64,
}

/// What Ctrl-C (SIGINT) or SIGTERM prints before the sweep exits: it is written from the
/// signal handler, so it is composed before the study starts.
static INTERRUPTED: OnceLock<Vec<u8>> = OnceLock::new();

extern "C" fn on_interrupt(sig: libc::c_int) {
    if let Some(m) = INTERRUPTED.get() {
        // SAFETY: write(2) and _exit(2) are async-signal-safe; the message is initialized
        // before the handler is installed and never changed.
        unsafe {
            libc::write(2, m.as_ptr().cast(), m.len());
        }
    }
    // SAFETY: as above.
    unsafe { libc::_exit(128 + sig) }
}

/// `arg` as the shell reads it: quoted when it holds anything but plain characters.
fn shell_word(arg: &str) -> String {
    let plain = !arg.is_empty()
        && arg
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || "-_./=:,+@%".contains(c));
    if plain {
        arg.to_string()
    } else {
        format!("'{}'", arg.replace('\'', "'\\''"))
    }
}

/// The message an interrupted sweep prints: the study is resumable, with the same command.
fn interrupted_message(out: &std::path::Path) -> String {
    let args: Vec<String> = std::env::args().skip(1).map(|a| shell_word(&a)).collect();
    format!(
        "\ninterrupted: the study in {} is resumable: the runs flown so far are kept in its journal; run the same command to fly only the rest:\n  quadctl {}\n",
        out.display(),
        args.join(" ")
    )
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
    if !(a.progress_every.is_finite() && a.progress_every > 0.0) {
        return Err(bad_input(format!(
            "--progress-every {}: give a positive number of seconds",
            a.progress_every
        )));
    }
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
        progress_every_s: a.progress_every,
        force: a.force,
    };
    if INTERRUPTED
        .set(interrupted_message(&out).into_bytes())
        .is_ok()
    {
        let handler = on_interrupt as extern "C" fn(libc::c_int);
        // SAFETY: the handler only calls async-signal-safe functions (see `on_interrupt`).
        unsafe {
            libc::signal(libc::SIGINT, handler as libc::sighandler_t);
            libc::signal(libc::SIGTERM, handler as libc::sighandler_t);
        }
    }
    let summary = run_study(&study, &opts).map_err(failure)?;
    errln(&format!("{} -> {}", summary.line(), out.display()));
    Ok(0)
}
