//! The scenario file as written: a collection of the domain types' own configuration tables
//! (each with its keys, defaults and rules next to the type it configures).

use crate::control::{ControllerConfig, config::WeightsConfig};
use crate::model::VehicleConfig;
use crate::sim::reference::ReferenceConfig;
use crate::sim::{InitialConfig, SimulationConfig};
use serde::{Deserialize, Serialize};

pub use wind::{AeroSpec, WindSpec};

/// The serde image of a scenario file (docs/scenarios.md).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScenarioFile {
    /// Name (used in outputs).
    pub name: String,
    /// Free text.
    #[serde(default)]
    pub description: String,
    /// Vehicle.
    #[serde(default)]
    pub vehicle: VehicleConfig,
    /// Numerics.
    pub simulation: SimulationConfig,
    /// Initial state.
    #[serde(default)]
    pub initial: InitialConfig,
    /// Reference.
    #[serde(default)]
    pub reference: ReferenceConfig,
    /// Wind profile.
    #[serde(default)]
    pub wind: WindSpec,
    /// Aerodynamic force.
    #[serde(default)]
    pub aero: AeroSpec,
    /// Weights.
    pub weights: WeightsConfig,
    /// Controllers to fly.
    pub controllers: Vec<ControllerConfig>,
}

impl ScenarioFile {
    /// Parses TOML text (syntax, unknown keys, types, missing keys; no validation).
    pub fn parse(text: &str) -> Result<ScenarioFile, crate::scenario::ScenarioError> {
        toml::from_str(text).map_err(|e: toml::de::Error| crate::scenario::ScenarioError::Parse {
            message: e.message().trim().to_string(),
            span: e.span(),
        })
    }

    /// The file as TOML text.
    pub fn to_toml(&self) -> Result<String, crate::scenario::ScenarioError> {
        toml::to_string(self).map_err(|e| crate::scenario::ScenarioError::Parse {
            message: e.to_string(),
            span: None,
        })
    }
}

/// `[wind]` and `[aero]`.
pub mod wind {
    use crate::sim::wind::{Aero, Dryden, DrydenParams, Gust, Wind};
    use crate::validate::{Invalid, finite, finite3, non_negative, positive};
    use nalgebra::Vector3;
    use serde::{Deserialize, Serialize};

    fn default_rho() -> f64 {
        1.225
    }
    fn default_cd_a() -> f64 {
        0.2
    }
    /// `[wind]`: the air velocity profile.
    #[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
    #[serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)]
    pub enum WindSpec {
        /// Still air.
        #[default]
        None,
        /// Constant air velocity.
        Constant {
            /// `[vx, vy, vz]` (m/s).
            velocity: [f64; 3],
        },
        /// 1-cosine gust.
        Gust {
            /// Start of the rise (s).
            onset: f64,
            /// Rise duration (s).
            rise_time: f64,
            /// Duration at the peak (s).
            hold_time: f64,
            /// Fall duration (s).
            fall_time: f64,
            /// Peak speed (m/s).
            peak: f64,
            /// Direction (normalized).
            direction: [f64; 3],
        },
        /// Steady wind plus Dryden turbulence.
        Dryden {
            /// Steady wind (m/s).
            #[serde(default)]
            mean: [f64; 3],
            /// RMS per axis (m/s).
            sigma: [f64; 3],
            /// Scale length per axis (m).
            length_scale: [f64; 3],
            /// Reference airspeed for the time scale (m/s).
            airspeed: f64,
            /// Grid step of the generated turbulence (s); default: the simulation's `dt`.
            #[serde(default, skip_serializing_if = "Option::is_none")]
            sample_time: Option<f64>,
        },
    }

    /// `[aero]`: the force of the air on the vehicle.
    #[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
    #[serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)]
    pub enum AeroSpec {
        /// No aerodynamic force.
        #[default]
        None,
        /// `F = ½ ρ C_d A |v_w − v| (v_w − v)`.
        Quadratic {
            /// ρ (kg/m³).
            #[serde(default = "default_rho")]
            rho: f64,
            /// `C_d A` (m²).
            #[serde(default = "default_cd_a")]
            cd_a: f64,
        },
        /// `F = c (v_w − v)`.
        Linear {
            /// c (N s/m).
            coefficient: f64,
        },
    }

    impl WindSpec {
        /// Checks every value; keys relative to `[wind]`.
        pub fn validate(&self, duration: f64, dt: f64) -> Result<(), Invalid> {
            match self {
                WindSpec::None => {}
                WindSpec::Constant { velocity } => {
                    finite3("velocity", velocity)?;
                }
                WindSpec::Gust {
                    onset,
                    rise_time,
                    hold_time,
                    fall_time,
                    peak,
                    direction,
                } => {
                    non_negative("onset", *onset)?;
                    positive("rise_time", *rise_time)?;
                    non_negative("hold_time", *hold_time)?;
                    positive("fall_time", *fall_time)?;
                    finite("peak", *peak)?;
                    let d = finite3("direction", direction)?;
                    if d.norm() == 0.0 {
                        return Err(Invalid::new("direction", "[0, 0, 0]", "a non-zero vector"));
                    }
                }
                WindSpec::Dryden {
                    mean,
                    sigma,
                    length_scale,
                    airspeed,
                    sample_time,
                } => {
                    finite3("mean", mean)?;
                    for i in 0..3 {
                        non_negative(&format!("sigma[{i}]"), sigma[i])?;
                        positive(&format!("length_scale[{i}]"), length_scale[i])?;
                    }
                    positive("airspeed", *airspeed)?;
                    let h = match sample_time {
                        Some(h) => positive("sample_time", *h)?,
                        None => dt,
                    };
                    let samples = duration / h;
                    if samples > crate::sim::MAX_STEPS as f64 {
                        return Err(Invalid::new(
                            "sample_time",
                            h,
                            format!(
                                "at most {} turbulence samples over the run; this asks for {samples:.3e}",
                                crate::sim::MAX_STEPS
                            ),
                        ));
                    }
                }
            }
            Ok(())
        }

        /// Builds the wind field of a validated spec.
        pub fn build(&self, duration: f64, dt: f64, seed: u64) -> Wind {
            match self {
                WindSpec::None => Wind::None,
                WindSpec::Constant { velocity } => {
                    Wind::Constant(Vector3::from_column_slice(velocity))
                }
                WindSpec::Gust {
                    onset,
                    rise_time,
                    hold_time,
                    fall_time,
                    peak,
                    direction,
                } => {
                    let d = Vector3::from_column_slice(direction);
                    Wind::Gust(Gust {
                        onset: *onset,
                        rise_time: *rise_time,
                        hold_time: *hold_time,
                        fall_time: *fall_time,
                        peak: *peak,
                        direction: d / d.norm(),
                    })
                }
                WindSpec::Dryden {
                    mean,
                    sigma,
                    length_scale,
                    airspeed,
                    sample_time,
                } => Wind::Dryden(Box::new(Dryden::new(
                    &DrydenParams {
                        mean: Vector3::from_column_slice(mean),
                        sigma: Vector3::from_column_slice(sigma),
                        length_scale: Vector3::from_column_slice(length_scale),
                        airspeed: *airspeed,
                        sample_time: sample_time.unwrap_or(dt),
                        seed,
                    },
                    duration,
                ))),
            }
        }

        /// The gust window `(settle, start, end)` if the wind is a gust: `settle` is half the
        /// onset (the "before the gust" comparison window starts there).
        pub fn gust_window(&self) -> Option<(f64, f64, f64)> {
            match self {
                WindSpec::Gust {
                    onset,
                    rise_time,
                    hold_time,
                    fall_time,
                    ..
                } => Some((
                    0.5 * onset,
                    *onset,
                    onset + rise_time + hold_time + fall_time,
                )),
                _ => None,
            }
        }
    }

    impl AeroSpec {
        /// The validated force model; keys relative to `[aero]`.
        pub fn validate(&self) -> Result<Aero, Invalid> {
            Ok(match *self {
                AeroSpec::None => Aero::None,
                AeroSpec::Quadratic { rho, cd_a } => Aero::Quadratic {
                    rho: non_negative("rho", rho)?,
                    cd_a: non_negative("cd_a", cd_a)?,
                },
                AeroSpec::Linear { coefficient } => Aero::Linear {
                    coefficient: non_negative("coefficient", coefficient)?,
                },
            })
        }
    }
}
