//! # quadctl
//!
//! A reference implementation of the energy-based sub-optimal quadrotor controller of Muñoz,
//! Santos, Castillo and Fantoni (ACC 2013), with the LQR and pole-placement baselines it is
//! compared against, a fixed-step closed-loop simulator and the paper's experiments.
//!
//! - [`model`]: the Euler-Lagrange quadrotor (SPEC §1).
//! - [`linalg`]: Riccati/LQR, Lyapunov and pole placement.
//! - [`control`]: the three controllers (SPEC §2).
#![warn(missing_docs)]

pub mod bench;
pub mod control;
pub mod diagnostic;
pub mod integrate;
pub mod linalg;
pub mod metrics;
pub mod model;
pub mod output;
pub mod paper;
pub mod reference;
pub mod report;
pub mod runner;
pub mod scenario;
pub mod sim;
pub mod wind;
