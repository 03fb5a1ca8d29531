//! A rotor-level rigid-body plant: Newton-Euler dynamics on a unit quaternion, four rotors with
//! thrust and drag-torque coefficients, first-order motor lag, speed limits, optional frame and
//! rotor drag, and a noisy, delayed measurement of the controller's 12-entry Euler state
//! (`docs/model.md` §8).
//!
//! - [`rigid_body`]: the 17-entry state [`PlantState`], its derivative and an RK4 step
//!   ([`RigidBody`]), and the conversions to and from the controller's Euler state
//!   ([`to_euler_state`], [`from_euler_state`]).
//! - [`rigid_body_lanes`]: the same step for several bodies at once in SIMD lanes
//!   ([`RigidBodyL`]; the scalar body's numbers, lane by lane).
//! - [`rotors`]: the rotor set ([`Rotors`]), the allocation matrix and its inverse
//!   ([`Allocator`]), the three saturation policies ([`SaturationPolicy`]) and the motor lag's
//!   closed form ([`motor_step_response`]).
//! - [`vehicle`]: the vehicle presets ([`Preset`]) and the resolved, validated parameters
//!   ([`Vehicle`]).
//! - [`config`]: the `[vehicle]` table ([`VehicleConfig`]), resolved into a [`Vehicle`] and
//!   its [`RigidBody`].
//! - [`sensors`]: the `[sensors]` table ([`SensorConfig`]) and the seeded measurement
//!   ([`Sensors`]).
//!
//! The plant sits above `model` and `control` and below `sim`: it uses [`crate::model::State`]
//! and [`crate::model::Input`] and never imports the simulator.
//!
//! ```
//! use nalgebra::Vector3;
//! use quadctl::model::{Input, State};
//! use quadctl::plant::{Preset, RigidBody, SaturationPolicy, from_euler_state, to_euler_state};
//!
//! let body = RigidBody::new(Preset::Crazyflie.vehicle()).unwrap();
//! let hover = body.hover_rotor_speeds();
//! let mut x = from_euler_state(&State::zeros(), &hover);
//! // The controller's generalized input [u, τ_ψ, τ_θ, τ_φ] → rotor speed commands.
//! let u = Input::new(body.vehicle().weight(), 0.0, 0.0, 0.0);
//! let eta = to_euler_state(&x).fixed_rows::<3>(3).into_owned(); // [ψ, θ, φ]
//! let a = body.allocator().allocate(&u, &eta, SaturationPolicy::AttitudeFirst).unwrap();
//! assert!(!a.limited);
//! x = body.step(0.0, &x, &a.rotor_speeds, |_t| Vector3::zeros(), 0.001);
//! assert!(to_euler_state(&x).amax() < 1e-12); // hover stays put
//! ```

pub mod config;
pub mod rigid_body;
pub mod rigid_body_lanes;
pub mod rotors;
pub mod seam;
pub mod sensors;
pub mod vehicle;

pub use config::VehicleConfig;
pub use rigid_body::{
    PlantState, RigidBody, from_euler_state, omega_body, position, quaternion, rotor_speeds,
    to_euler_state, velocity,
};
pub use rigid_body_lanes::{MixedBodies, PlantStateL, RigidBodyKey, RigidBodyL};
pub use rotors::{Allocation, Allocator, Rotors, SaturationPolicy, Wrench, motor_step_response};
pub use seam::{Dynamics, LanePlant, PerLane};
pub use sensors::{SensorConfig, Sensors};
pub use vehicle::{Drag, Preset, Vehicle};

use crate::validate::Invalid;
use thiserror::Error;

/// Errors of the plant: bad parameters, a vehicle that cannot fly, or a state where the
/// generalized torques cannot be mapped to body torques.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum PlantError {
    /// A parameter is out of range (key relative to the `[vehicle]` or `[sensors]` table).
    #[error(transparent)]
    Invalid(#[from] Invalid),
    /// The allocation matrix `A` is (numerically) singular: after scaling each row to unit
    /// largest entry, its smallest singular value is below `1e-9` times its largest.
    #[error(
        "the rotor allocation matrix is singular: row-scaled singular values {} (smallest) and {} (largest), ratio below 1e-9; check rotor_positions, rotor_directions and k_torque",
        crate::validate::g4(*.sigma_min),
        crate::validate::g4(*.sigma_max)
    )]
    SingularAllocation {
        /// Smallest singular value of the row-scaled `A`.
        sigma_min: f64,
        /// Largest singular value of the row-scaled `A`.
        sigma_max: f64,
    },
    /// The weight `m g` is outside the range of collective thrust the rotors can produce with
    /// zero body torque (for a symmetric layout `[Σ k Ω_min², Σ k Ω_max²]`).
    #[error(
        "the vehicle cannot hover: weight m g = {} N, but with zero torque the rotors give a collective thrust in [{}, {}] N",
        crate::validate::g4(*.weight),
        crate::validate::g4(*.min_thrust),
        crate::validate::g4(*.max_thrust)
    )]
    CannotHover {
        /// `m g` (N).
        weight: f64,
        /// Smallest collective thrust at zero torque (N).
        min_thrust: f64,
        /// Largest collective thrust at zero torque (N).
        max_thrust: f64,
    },
    /// A state where the Euler-angle model is not defined (`|cos θ| < 1e-9`: `W(η)` and
    /// `J(η)` are singular, generalized torques have no body-torque image), or an input that is
    /// NaN or infinite.
    #[error(transparent)]
    Model(#[from] crate::model::ModelError),
}
