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

/// The progress callback of an analysis run without progress ([`roa::analyze`],
/// [`worst_gust::analyze`]).
pub fn no_progress(_done: u64, _total: u64) {}

/// The layout of the analyses' JSON files: one object per controller label, in `order` (the
/// scenario's), each with its results and `shared` flattened beside them (the settings or
/// criterion they were judged by, the same in every entry).
pub(crate) fn by_label_json<R: serde::Serialize, S: serde::Serialize>(
    order: &[String],
    results: &std::collections::BTreeMap<String, R>,
    shared: &S,
) -> serde_json::Result<String> {
    use serde::ser::SerializeMap;
    #[derive(serde::Serialize)]
    struct Entry<'a, R, S> {
        #[serde(flatten)]
        results: &'a R,
        #[serde(flatten)]
        shared: &'a S,
    }
    struct ByLabel<'a, R, S>(
        &'a [String],
        &'a std::collections::BTreeMap<String, R>,
        &'a S,
    );
    impl<R: serde::Serialize, S: serde::Serialize> serde::Serialize for ByLabel<'_, R, S> {
        fn serialize<Z: serde::Serializer>(&self, z: Z) -> Result<Z::Ok, Z::Error> {
            let mut m = z.serialize_map(Some(self.0.len()))?;
            for label in self.0 {
                if let Some(results) = self.1.get(label) {
                    m.serialize_entry(
                        label,
                        &Entry {
                            results,
                            shared: self.2,
                        },
                    )?;
                }
            }
            m.end()
        }
    }
    serde_json::to_string_pretty(&ByLabel(order, results, shared))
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
