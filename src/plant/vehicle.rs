//! Vehicle parameters: presets, the `[vehicle]` table and its validation (`docs/model.md` §8.6).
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
use super::rotors::Rotors;
use crate::model::{Params, ThrustModel};
use crate::validate::{Invalid, non_negative, positive};
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

/// Aerodynamic coefficients of the plant (body frame; all zero by default).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Drag {
    /// Quadratic frame drag `C = diag(c_x, c_y, c_z)` (N/(m/s)²): `F = −|v_b| C v_b`.
    pub frame: Vector3<f64>,
    /// Linear rotor drag `K = diag(k_d, k_d, k_z)` (N/((rad/s)(m/s))): `F_i = −Ω_i K v_local,i`.
    pub rotor: Vector3<f64>,
}

impl Drag {
    /// No drag.
    pub const NONE: Drag = Drag {
        frame: Vector3::new(0.0, 0.0, 0.0),
        rotor: Vector3::new(0.0, 0.0, 0.0),
    };
}

/// A fully resolved vehicle: mass properties, rotors and drag, SI units.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Vehicle {
    /// Mass `m` (kg).
    pub mass: f64,
    /// Principal moments of inertia `[Ixx, Iyy, Izz]` (kg m², body axes).
    pub inertia: Vector3<f64>,
    /// Gravitational acceleration `g` (m/s²).
    pub g: f64,
    /// The rotors.
    pub rotors: Rotors,
    /// Aerodynamic coefficients.
    pub drag: Drag,
}

impl Vehicle {
    /// The Euler-Lagrange model's parameters of this vehicle (what the controller is designed
    /// with).
    pub fn params(&self) -> Params {
        Params {
            mass: self.mass,
            ixx: self.inertia[0],
            iyy: self.inertia[1],
            izz: self.inertia[2],
            g: self.g,
        }
    }

    /// The weight `m g` (N).
    pub fn weight(&self) -> f64 {
        self.mass * self.g
    }

    /// The thrust-to-weight ratio `4 k_T Ω_max² / (m g)`.
    pub fn thrust_to_weight(&self) -> f64 {
        4.0 * self.rotors.thrust_max() / self.weight()
    }

    /// Range checks, keys as in the `[vehicle]` table: `mass`, `ixx`, `iyy`, `izz`, `g`,
    /// `k_thrust` positive; `k_torque`, `motor_time_constant`, `rotor_speed_min`, every
    /// `drag_coefficients[i]` and `rotor_drag[i]` non-negative; `rotor_speed_max >
    /// rotor_speed_min`; `rotor_directions[i] = ±1`; every `rotor_positions[i][j]` finite. (The
    /// allocation and hover checks are [`RigidBody::new`]'s.)
    pub fn validate(&self) -> Result<(), Invalid> {
        positive("mass", self.mass)?;
        positive("ixx", self.inertia[0])?;
        positive("iyy", self.inertia[1])?;
        positive("izz", self.inertia[2])?;
        positive("g", self.g)?;
        self.rotors.check()?;
        for i in 0..3 {
            non_negative(&format!("drag_coefficients[{i}]"), self.drag.frame[i])?;
            non_negative(&format!("rotor_drag[{i}]"), self.drag.rotor[i])?;
        }
        Ok(())
    }
}

/// Named vehicles (`docs/model.md` §8.6 gives each one's source).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Preset {
    /// The paper's reconstruction (`m = 1 kg`, unit inertias, `g = 9.81`) with a rotor layout
    /// chosen here: X configuration, arm 0.25 m, `Ω ∈ [0, 1000] rad/s`,
    /// `k_T = m g / (4 · 500²) = 9.81e-6 N/(rad/s)²` so that hover is at 500 rad/s (mid range,
    /// thrust-to-weight 4), `k_Q = 0.025 k_T`, ideal motors (`τ_m = 0`).
    #[default]
    Paper,
    /// Crazyflie 2.x: `m = 0.03 kg`, `I = diag(1.43e-5, 1.43e-5, 2.89e-5) kg m²`, arm
    /// 0.043 m in X, `k_T = 2.3e-8`, `k_Q = 7.8e-10`, `τ_m = 0.072 s`, `Ω ∈ [0, 2500] rad/s`
    /// (RotorPy's `crazyflie_params.py`, after Förster 2015).
    Crazyflie,
    /// AscTec Hummingbird: `m = 0.5 kg`, `I = diag(3.65e-3, 3.68e-3, 7.03e-3) kg m²`, arm
    /// 0.17 m in X, `k_T = 5.57e-6`, `k_Q = 1.36e-7`, `τ_m = 0.005 s`, `Ω ∈ [0, 1500] rad/s`
    /// (RotorPy's `hummingbird_params.py`; not the RotorS set, see `docs/model.md` §8.6).
    Hummingbird,
}

impl Preset {
    /// The name used in scenario files.
    pub fn name(self) -> &'static str {
        match self {
            Preset::Paper => "paper",
            Preset::Crazyflie => "crazyflie",
            Preset::Hummingbird => "hummingbird",
        }
    }

    /// The preset's parameters (no drag).
    pub fn vehicle(self) -> Vehicle {
        match self {
            Preset::Paper => {
                let params = Params::PAPER;
                let k_thrust = params.mass * params.g / (4.0 * 500.0 * 500.0);
                Vehicle {
                    mass: params.mass,
                    inertia: Vector3::new(params.ixx, params.iyy, params.izz),
                    g: params.g,
                    rotors: Rotors::x_configuration(
                        0.25,
                        k_thrust,
                        0.025 * k_thrust,
                        0.0,
                        0.0,
                        1000.0,
                    ),
                    drag: Drag::NONE,
                }
            }
            Preset::Crazyflie => Vehicle {
                mass: 0.03,
                inertia: Vector3::new(1.43e-5, 1.43e-5, 2.89e-5),
                g: 9.81,
                rotors: Rotors::x_configuration(0.043, 2.3e-8, 7.8e-10, 0.072, 0.0, 2500.0),
                drag: Drag::NONE,
            },
            Preset::Hummingbird => Vehicle {
                mass: 0.5,
                inertia: Vector3::new(3.65e-3, 3.68e-3, 7.03e-3),
                g: 9.81,
                rotors: Rotors::x_configuration(0.17, 5.57e-6, 1.36e-7, 0.005, 0.0, 1500.0),
                drag: Drag::NONE,
            },
        }
    }
}

/// The `[vehicle]` table: a preset and optional overrides of any of its values. Vectors are
/// read as lists so a wrong length is a validation error naming the key.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct VehicleConfig {
    /// The base vehicle (default `paper`).
    pub preset: Preset,
    /// Mass (kg).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub mass: Option<f64>,
    /// `Ixx` (kg m²).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub ixx: Option<f64>,
    /// `Iyy` (kg m²).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub iyy: Option<f64>,
    /// `Izz` (kg m²).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub izz: Option<f64>,
    /// Gravity (m/s²).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub g: Option<f64>,
    /// Four hub positions `[x, y, z]` (m, body frame: x forward, y left, z up).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub rotor_positions: Option<Vec<Vec<f64>>>,
    /// Four spin directions, each `1` or `-1` (`+1`: reaction torque `+k_torque Ω²` about body z).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub rotor_directions: Option<Vec<f64>>,
    /// Thrust coefficient (N/(rad/s)²).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub k_thrust: Option<f64>,
    /// Drag-torque coefficient (N m/(rad/s)²).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub k_torque: Option<f64>,
    /// Motor time constant (s, `0` = ideal motors).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub motor_time_constant: Option<f64>,
    /// Smallest rotor speed (rad/s).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub rotor_speed_min: Option<f64>,
    /// Largest rotor speed (rad/s).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub rotor_speed_max: Option<f64>,
    /// Frame drag `[c_x, c_y, c_z]` (N/(m/s)²).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub drag_coefficients: Option<Vec<f64>>,
    /// Rotor drag `[k_d, k_d, k_z]` (N/((rad/s)(m/s))).
    #[serde(skip_serializing_if = "Option::is_none")]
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
    match v {
        [a, b, c] => Ok(Vector3::new(*a, *b, *c)),
        _ => Err(Invalid::new(
            key,
            format!("{} entries", v.len()),
            "exactly 3 entries",
        )),
    }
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
            if p.len() != 4 {
                return Err(Invalid::new(
                    "rotor_positions",
                    format!("{} entries", p.len()),
                    "exactly 4 positions [x, y, z]",
                ));
            }
            for (i, r) in p.iter().enumerate() {
                v.rotors.positions[i] = vec3(&format!("rotor_positions[{i}]"), r)?;
            }
        }
        if let Some(d) = &self.rotor_directions {
            match d.as_slice() {
                [a, b, c, e] => v.rotors.directions = [*a, *b, *c, *e],
                _ => {
                    return Err(Invalid::new(
                        "rotor_directions",
                        format!("{} entries", d.len()),
                        "exactly 4 entries, each 1 or -1",
                    ));
                }
            }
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
