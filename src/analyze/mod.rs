//! `quadctl analyze`: how robust a scenario's controllers are, in numbers — stability margins
//! of the linearized loop ([`margins`]), the region of attraction by sampling the nonlinear
//! closed loop ([`roa`]), and the smallest gust that defeats each controller ([`worst_gust`]).
//! The assumptions behind each number are in docs/robustness.md.

mod fleet;
pub mod margins;
pub mod page;
pub mod roa;
pub mod worst_gust;

use thiserror::Error;

/// One of the analyses `quadctl analyze --what` runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Analysis {
    /// Stability margins of the loop broken at the plant input.
    Margins,
    /// The region of attraction, sampled.
    Roa,
    /// The smallest gust peak that makes a flight fail, over gust directions.
    WorstGust,
}

impl Analysis {
    /// Every analysis, in the order they run and appear in the report.
    pub const ALL: [Analysis; 3] = [Analysis::Margins, Analysis::Roa, Analysis::WorstGust];

    /// The name used by `--what`.
    pub fn name(self) -> &'static str {
        match self {
            Analysis::Margins => "margins",
            Analysis::Roa => "roa",
            Analysis::WorstGust => "worst-gust",
        }
    }

    /// The analysis named `name` (as `--what` spells it).
    pub fn from_name(name: &str) -> Option<Analysis> {
        Analysis::ALL.into_iter().find(|a| a.name() == name)
    }

    /// The names, comma-separated, for help texts and errors.
    pub fn names() -> String {
        Analysis::ALL.map(Analysis::name).join(", ")
    }
}

/// Why an analysis could not be made.
#[derive(Debug, Error)]
pub enum AnalyzeError {
    /// The scenario does not allow the analysis (the message says why and what would).
    #[error("{0}")]
    Unsupported(String),
    /// A numerical step failed (an eigenvalue or Riccati solve, a linearization).
    #[error("{0}")]
    Numerical(String),
}
