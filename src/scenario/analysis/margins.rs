//! `[analysis.margins]`: the settings of stability margins (docs/robustness.md).

use crate::validate::Invalid;
use serde::{Deserialize, Serialize};

/// `[analysis.margins]` as written (every key optional).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MarginsConfig {}

impl MarginsConfig {
    /// Whether every key is at its default.
    pub fn is_default(&self) -> bool {
        *self == MarginsConfig::default()
    }

    /// The validated settings; keys relative to `[analysis.margins]`.
    pub fn validate(&self) -> Result<MarginsSettings, Invalid> {
        Ok(MarginsSettings {})
    }
}

/// The validated `[analysis.margins]` settings.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct MarginsSettings {}
