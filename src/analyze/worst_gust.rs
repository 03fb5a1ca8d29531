//! The smallest gust peak that defeats each controller, over gust directions (see docs/robustness.md).

use super::AnalyzeError;
use crate::scenario::Scenario;

/// The file this analysis writes.
pub const FILE: &str = "worst_gust.json";

/// The result of the analysis for every controller of a scenario.
#[derive(Debug, Clone, serde::Serialize)]
pub struct Report {}

/// Runs the analysis on every controller of `scenario`.
pub fn analyze(scenario: &Scenario) -> Result<Report, AnalyzeError> {
    let _ = scenario;
    Err(AnalyzeError::Unsupported(format!("{FILE}: not built yet")))
}

impl Report {
    /// The JSON written to [`FILE`].
    pub fn to_json(&self) -> serde_json::Result<String> {
        serde_json::to_string_pretty(self)
    }

    /// The report page's section for this analysis.
    pub fn html_section(&self) -> String {
        String::new()
    }
}
