//! The scenario file as written: a collection of the domain types' own configuration tables
//! (each with its keys, defaults and rules next to the type it configures).

use crate::control::{ControllerConfig, config::WeightsConfig};
use crate::metrics::MetricsConfig;
use crate::plant::{SensorConfig, VehicleConfig};
use crate::scenario::analysis::AnalysisConfig;
use crate::sim::reference::ReferenceSpec;
use crate::sim::{EnvelopeConfig, InitialConfig, PlantConfig, SimulationConfig};
use crate::wind::{Aero, WindConfig};
use serde::{Deserialize, Serialize};

/// The serde image of a scenario file (docs/scenarios.md).
#[serde_with::skip_serializing_none]
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScenarioFile {
    /// Name (used in outputs).
    pub name: String,
    /// Free text.
    #[serde(default)]
    pub description: String,
    /// Vehicle: a preset (default `paper`: m = 1 kg, unit inertias) with overrides, and the
    /// design model's thrust model.
    #[serde(default)]
    pub vehicle: VehicleConfig,
    /// The plant flown (default: the design model).
    #[serde(default, skip_serializing_if = "crate::validate::is_default")]
    pub plant: PlantConfig,
    /// Sensors (default: none, the controller sees the true state).
    pub sensors: Option<SensorConfig>,
    /// Numerics.
    pub simulation: SimulationConfig,
    /// The flight envelope: when a flight is lost or crashed (default: tilt 90°).
    #[serde(default, skip_serializing_if = "crate::validate::is_default")]
    pub envelope: EnvelopeConfig,
    /// Initial state.
    #[serde(default)]
    pub initial: InitialConfig,
    /// Reference.
    #[serde(default)]
    pub reference: ReferenceSpec,
    /// Wind profile.
    #[serde(default)]
    pub wind: WindConfig,
    /// Aerodynamic force.
    #[serde(default)]
    pub aero: Aero,
    /// Weights `Q`, `R`: required when an entry designs its gain from them (energy, LQR;
    /// [`ControllerConfig::needs_weights`]), else optional; they also weigh the cost `J`
    /// (NaN without them).
    pub weights: Option<WeightsConfig>,
    /// Controllers to fly.
    pub controllers: Vec<ControllerConfig>,
    /// Metrics settings.
    #[serde(default, skip_serializing_if = "crate::validate::is_default")]
    pub metrics: MetricsConfig,
    /// Settings of `quadctl analyze` (docs/robustness.md).
    #[serde(default, skip_serializing_if = "crate::validate::is_default")]
    pub analysis: AnalysisConfig,
}

impl ScenarioFile {
    /// Parses TOML text (syntax, unknown keys, types, missing keys; no validation).
    pub fn parse(text: &str) -> Result<ScenarioFile, crate::scenario::ScenarioError> {
        toml::from_str(text)
            .map_err(|e: toml::de::Error| crate::scenario::ScenarioError::from_toml(&e))
    }

    /// The file as TOML text.
    pub fn to_toml(&self) -> Result<String, crate::scenario::ScenarioError> {
        toml::to_string(self).map_err(|e| crate::scenario::ScenarioError::Parse {
            message: e.to_string(),
            span: None,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A table whose keys are all at their defaults is left out of the generated TOML, and
    /// written once one of its keys is set (each table of `crate::validate::is_default`).
    #[test]
    fn tables_at_their_defaults_are_left_out_of_generated_toml() {
        let text = include_str!("../../scenarios/paper-case2-wind-gust.toml");
        let base = ScenarioFile::parse(text).expect("the shipped scenario parses");
        let written = base.to_toml().expect("writes");
        for table in ["[plant]", "[envelope]", "[metrics]", "[analysis"] {
            assert!(!written.contains(table), "{table} in\n{written}");
        }
        let mut set = base.clone();
        set.envelope.ground_z = ScenarioFile::parse(&text.replace(
            "[simulation]",
            "[envelope]\nground_z = -1.0\n\n[simulation]",
        ))
        .expect("parses")
        .envelope
        .ground_z;
        set.analysis.roa.seed = Some(7);
        set.metrics = MetricsConfig {
            lyapunov_tolerance: 0.5,
            ..MetricsConfig::default()
        };
        let written = set.to_toml().expect("writes");
        for table in ["[envelope]", "[metrics]", "[analysis.roa]"] {
            assert!(written.contains(table), "{table} not in\n{written}");
        }
        assert!(!written.contains("[analysis.margins]"), "{written}");
        assert_eq!(ScenarioFile::parse(&written).expect("reads back"), set);
    }
}
