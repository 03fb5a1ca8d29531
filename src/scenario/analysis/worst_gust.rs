//! `[analysis.worst_gust]`: the settings of the worst-case gust search (docs/robustness.md).

use crate::validate::Invalid;
use serde::{Deserialize, Serialize};

/// `[analysis.worst_gust]` as written (every key optional).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct WorstGustConfig {}

impl WorstGustConfig {
    /// Whether every key is at its default.
    pub fn is_default(&self) -> bool {
        *self == WorstGustConfig::default()
    }

    /// The validated settings; keys relative to `[analysis.worst_gust]`.
    pub fn validate(&self) -> Result<WorstGustSettings, Invalid> {
        Ok(WorstGustSettings {})
    }
}

/// The validated `[analysis.worst_gust]` settings.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct WorstGustSettings {}
