//! What every command shares: printing that never aborts the work, failures with exit codes,
//! scenario loading with rendered diagnostics.

use quadctl::output::OutputError;
use quadctl::scenario::{LoadError, Override, Scenario};
use std::io::Write;
use std::path::{Path, PathBuf};

pub const EXIT_CODES: &str = "\
EXIT CODES:
  0  success: every result was written
  1  any other failure (for example a disk that fills up while writing)
  2  bad input: a scenario, option or output folder is invalid (the message names the file,
     line, column and key, or the --set override); nothing was written
  3  a simulation ended early (diverged or hit the singularity guard); its CSV up to that
     point and a summary.json whose status says why and when were written";

/// Prints a line on stdout. A closed or full stdout (`quadctl run ... | head -1`) must not
/// stop the work: the error is ignored and the results are still written.
pub fn outln(line: &str) {
    let mut out = std::io::stdout().lock();
    let _ = writeln!(out, "{line}");
}

/// Prints a line on stderr, ignoring a closed stderr (never a panic).
pub fn errln(line: &str) {
    let mut err = std::io::stderr().lock();
    let _ = writeln!(err, "{line}");
}

/// A failure with its exit code.
pub struct Failure {
    pub code: u8,
    message: String,
}

impl Failure {
    pub fn message(&self) -> &str {
        &self.message
    }
}

/// Bad input (exit 2).
pub fn bad_input(message: impl std::fmt::Display) -> Failure {
    Failure {
        code: 2,
        message: message.to_string(),
    }
}

/// Any other failure (exit 1).
pub fn other(message: impl std::fmt::Display) -> Failure {
    Failure {
        code: 1,
        message: message.to_string(),
    }
}

/// An output error: bad input when it is about the folder given, a failure when writing.
pub fn output_failure(e: OutputError) -> Failure {
    if e.is_bad_input() {
        bad_input(e)
    } else {
        other(e)
    }
}

/// Parses `--set` arguments.
pub fn overrides(sets: &[String]) -> Result<Vec<Override>, Failure> {
    sets.iter()
        .map(|s| s.parse::<Override>().map_err(bad_input))
        .collect()
}

/// Loads a scenario file with overrides; errors are rendered at their place (exit 2).
pub fn load_scenario(path: &Path, sets: &[Override]) -> Result<Scenario, Failure> {
    Scenario::load(path, sets).map_err(|e: LoadError| bad_input(e.render()))
}

/// `%.4g`-style: four significant digits, plain or scientific as fits (the library's one
/// formatter of numbers in messages).
pub use quadctl::validate::g4 as sig4;

/// The options `run` and `analyze` share: the scenario's overrides and the output folder.
#[derive(clap::Args)]
pub struct ScenarioOutput {
    /// Change a value of the scenario before it is validated: KEY is a TOML key path
    /// (wind.peak, vehicle.mass, controllers[0].k_e, reference.z.initial), VALUE a TOML value
    /// (9, 1e-3, [0.0, 1.0, 0.0], "rigid-body"). Repeatable; `run` writes the scenario as
    /// flown to DIR/scenario.toml.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// Output folder (default: a new folder results/<name>-<UTC time>, or
    /// results/<name>-analysis-<UTC time> for `analyze`).
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Write into a non-empty folder that holds no earlier quadctl result, or replace the
    /// result of another command (a study, a report) in it (files quadctl did not write are
    /// never overwritten).
    #[arg(long)]
    pub force: bool,
}
