//! The `[vehicle]` table ([`VehicleConfig`]): a preset and its overrides, resolved into a
//! validated [`Vehicle`] and its [`RigidBody`] (`docs/model.md` §8.6).
//!
//! A `[vehicle]` table names a [`Preset`] (default `paper`) and may override any of its values:
//!
//! ```toml
//! [vehicle]
//! preset = "crazyflie"
//! mass = 0.032                 # overrides the preset's 0.03 kg
//! drag_coefficients = [0.0, 0.0, 0.0]
//! ```

use super::PlantError;
use super::rigid_body::RigidBody;
use super::vehicle::{Preset, Vehicle};
use crate::model::ThrustModel;
use crate::validate::Invalid;
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

/// The `[vehicle]` table: a preset and optional overrides of any of its values. Vectors are
/// read as lists so a wrong length is a validation error naming the key.
#[serde_with::skip_serializing_none]
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct VehicleConfig {
    /// The base vehicle (default `paper`).
    pub preset: Preset,
    /// Mass (kg).
    pub mass: Option<f64>,
    /// `Ixx` (kg m²).
    pub ixx: Option<f64>,
    /// `Iyy` (kg m²).
    pub iyy: Option<f64>,
    /// `Izz` (kg m²).
    pub izz: Option<f64>,
    /// Gravity (m/s²).
    pub g: Option<f64>,
    /// Four hub positions `[x, y, z]` (m, body frame: x forward, y left, z up).
    pub rotor_positions: Option<Vec<Vec<f64>>>,
    /// Four spin directions, each `1` or `-1` (`+1`: reaction torque `+k_torque Ω²` about body z).
    pub rotor_directions: Option<Vec<f64>>,
    /// Thrust coefficient (N/(rad/s)²).
    pub k_thrust: Option<f64>,
    /// Drag-torque coefficient (N m/(rad/s)²).
    pub k_torque: Option<f64>,
    /// Motor time constant (s, `0` = ideal motors).
    pub motor_time_constant: Option<f64>,
    /// Smallest rotor speed (rad/s).
    pub rotor_speed_min: Option<f64>,
    /// Largest rotor speed (rad/s).
    pub rotor_speed_max: Option<f64>,
    /// Frame drag `[c_x, c_y, c_z]` (N/(m/s)²).
    pub drag_coefficients: Option<Vec<f64>>,
    /// Rotor drag `[k_d, k_d, k_z]` (N/((rad/s)(m/s))).
    pub rotor_drag: Option<Vec<f64>>,
    /// How the design model's thrust acts (`paper`, the default, or `rigid-body`;
    /// `docs/model.md` §2.4): the model the controllers are designed on, and the plant flown
    /// with `[plant] kind = "model"`.
    #[serde(skip_serializing_if = "is_paper")]
    pub thrust_model: ThrustModel,
}

fn is_paper(t: &ThrustModel) -> bool {
    *t == ThrustModel::Paper
}

fn vec3(key: &str, v: &[f64]) -> Result<Vector3<f64>, Invalid> {
    crate::validate::entries(key, v, "exactly 3 entries").map(|v| Vector3::from(*v))
}

impl VehicleConfig {
    /// The preset with every given key applied. Fails (key relative to `[vehicle]`) on a list of
    /// the wrong length; values are range-checked by [`VehicleConfig::validate`].
    pub fn resolved(&self) -> Result<Vehicle, Invalid> {
        let mut v = self.preset.vehicle();
        let set = |slot: &mut f64, value: Option<f64>| {
            if let Some(x) = value {
                *slot = x;
            }
        };
        set(&mut v.mass, self.mass);
        set(&mut v.inertia[0], self.ixx);
        set(&mut v.inertia[1], self.iyy);
        set(&mut v.inertia[2], self.izz);
        set(&mut v.g, self.g);
        set(&mut v.rotors.k_thrust, self.k_thrust);
        set(&mut v.rotors.k_torque, self.k_torque);
        set(&mut v.rotors.motor_time_constant, self.motor_time_constant);
        set(&mut v.rotors.rotor_speed_min, self.rotor_speed_min);
        set(&mut v.rotors.rotor_speed_max, self.rotor_speed_max);
        if let Some(p) = &self.rotor_positions {
            let p: &[Vec<f64>; 4] =
                crate::validate::entries("rotor_positions", p, "exactly 4 positions [x, y, z]")?;
            for (i, r) in p.iter().enumerate() {
                v.rotors.positions[i] = vec3(&format!("rotor_positions[{i}]"), r)?;
            }
        }
        if let Some(d) = &self.rotor_directions {
            v.rotors.directions = *crate::validate::entries(
                "rotor_directions",
                d,
                "exactly 4 entries, each 1 or -1",
            )?;
        }
        if let Some(c) = &self.drag_coefficients {
            v.drag.frame = vec3("drag_coefficients", c)?;
        }
        if let Some(k) = &self.rotor_drag {
            v.drag.rotor = vec3("rotor_drag", k)?;
        }
        Ok(v)
    }

    /// Checks every key (relative to `[vehicle]`): list lengths, ranges
    /// ([`Vehicle::validate`]), an invertible allocation matrix (reported on
    /// `rotor_positions`) and the ability to hover (reported on `rotor_speed_max`, or on
    /// `rotor_speed_min` when the smallest thrust already exceeds the weight).
    pub fn validate(&self) -> Result<(), Invalid> {
        self.rigid_body().map(|_| ())
    }

    /// The plant of this table ([`VehicleConfig::resolved`], then [`RigidBody::new`]), with
    /// every error as an [`Invalid`] naming a key of `[vehicle]`.
    pub fn rigid_body(&self) -> Result<RigidBody, Invalid> {
        match RigidBody::new(self.resolved()?) {
            Ok(b) => Ok(b),
            Err(PlantError::Invalid(e)) => Err(e),
            Err(PlantError::SingularAllocation {
                sigma_min,
                sigma_max,
            }) => Err(Invalid::new(
                "rotor_positions",
                format!(
                    "a layout whose row-scaled allocation matrix has singular values {} .. {}",
                    crate::validate::g4(sigma_min),
                    crate::validate::g4(sigma_max)
                ),
                "an invertible allocation matrix (check rotor_positions, rotor_directions, k_torque)",
            )),
            Err(PlantError::CannotHover {
                weight,
                min_thrust,
                max_thrust,
            }) => {
                let (key, found) = if weight >= max_thrust {
                    (
                        "rotor_speed_max",
                        format!(
                            "a largest zero-torque collective thrust of {} N",
                            crate::validate::g4(max_thrust)
                        ),
                    )
                } else {
                    (
                        "rotor_speed_min",
                        format!(
                            "a smallest zero-torque collective thrust of {} N",
                            crate::validate::g4(min_thrust)
                        ),
                    )
                };
                Err(Invalid::new(
                    key,
                    found,
                    format!(
                        "a thrust range that strictly contains the weight m g = {} N",
                        crate::validate::g4(weight)
                    ),
                ))
            }
            Err(e) => Err(Invalid::new("", e.to_string(), "a valid vehicle")),
        }
    }
}
