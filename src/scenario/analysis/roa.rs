//! `[analysis.roa]`: the settings of the sampled region of attraction (docs/robustness.md).

use crate::validate::Invalid;
use serde::{Deserialize, Serialize};

/// `[analysis.roa]` as written (every key optional).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RoaConfig {}

impl RoaConfig {
    /// Whether every key is at its default.
    pub fn is_default(&self) -> bool {
        *self == RoaConfig::default()
    }

    /// The validated settings; keys relative to `[analysis.roa]`.
    pub fn validate(&self) -> Result<RoaSettings, Invalid> {
        Ok(RoaSettings {})
    }
}

/// The validated `[analysis.roa]` settings.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct RoaSettings {}
