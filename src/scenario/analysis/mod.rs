//! `[analysis]`: the settings of `quadctl analyze` (docs/robustness.md), one sub-table per
//! analysis. Every key is optional; a scenario without the table is analysed with the
//! defaults. The scenario layer owns the table because no domain type below it does.

pub mod margins;
pub mod roa;
pub mod worst_gust;

pub use margins::{Margins, MarginsConfig};
pub use roa::{Roa, RoaConfig};
pub use worst_gust::{WorstGust, WorstGustConfig};

use crate::validate::Invalid;
use serde::{Deserialize, Serialize};

/// `[analysis]` as written.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct AnalysisConfig {
    /// `[analysis.margins]`.
    #[serde(skip_serializing_if = "crate::validate::is_default")]
    pub margins: MarginsConfig,
    /// `[analysis.roa]`.
    #[serde(skip_serializing_if = "crate::validate::is_default")]
    pub roa: RoaConfig,
    /// `[analysis.worst_gust]`.
    #[serde(skip_serializing_if = "crate::validate::is_default")]
    pub worst_gust: WorstGustConfig,
}

impl AnalysisConfig {
    /// The validated settings; keys relative to `[analysis]`.
    pub fn validate(&self) -> Result<AnalysisSettings, Invalid> {
        Ok(AnalysisSettings {
            margins: self.margins.validate().map_err(|e| e.within("margins"))?,
            roa: self.roa.validate().map_err(|e| e.within("roa"))?,
            worst_gust: self
                .worst_gust
                .validate()
                .map_err(|e| e.within("worst_gust"))?,
        })
    }
}

/// The validated `[analysis]` settings.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct AnalysisSettings {
    /// Margins.
    pub margins: Margins,
    /// Region of attraction.
    pub roa: Roa,
    /// Worst-case gust.
    pub worst_gust: WorstGust,
}
