//! # quadctl
//!
//! A reference implementation of the energy-based sub-optimal quadrotor controller of Muñoz,
//! Santos, Castillo and Fantoni (ACC 2013), with the LQR and pole-placement baselines it is
//! compared against, a fixed-step closed-loop simulator and the paper's experiments.
//!
//! - [`model`]: the Euler-Lagrange quadrotor (SPEC §1).
//! - [`linalg`]: Riccati/LQR, Lyapunov and pole placement.
//! - [`control`]: the three controllers (SPEC §2).
//! - [`sim`], [`wind`], [`reference`], [`scenario`], [`metrics`]: the closed-loop simulator.
//! - [`report`]: `quadctl reproduce`.
//!
//! ```
//! use quadctl::control::{Controller, EnergyBased, LinearFeedback, Weights};
//! use quadctl::model::{Params, Quadrotor, State, ThrustModel};
//!
//! let model = Quadrotor::new(Params::PAPER, ThrustModel::Paper).unwrap();
//! let w = Weights::paper_case1();
//! // With K_E = 0, at level attitude, the energy-based law is LQR (SPEC §2.1).
//! let energy = EnergyBased::new(model, &w, 0.0).unwrap();
//! let lqr = LinearFeedback::lqr(&model, &w).unwrap();
//! let mut x = State::zeros();
//! x[0] = 1.0;
//! x[8] = -0.5;
//! let r = State::zeros();
//! let du = energy.control(&x, &r).unwrap() - lqr.control(&x, &r).unwrap();
//! assert!(du.amax() < 1e-12);
//! ```
#![warn(missing_docs)]
// Checks are written so that NaN fails them (`!(x > 0.0)` rejects NaN, `x <= 0.0` would not).
#![allow(clippy::neg_cmp_op_on_partial_ord)]
// Errors carry the file text and key paths for their diagnostics; they are on the cold path.
#![allow(clippy::result_large_err)]

pub mod bench;
pub mod control;
pub mod linalg;
pub mod model;
pub mod output;
pub mod paper;
pub mod plant;
pub mod report;
pub mod reproduce;
pub mod runner;
pub mod scenario;
pub mod sim;
pub mod study;
pub mod validate;
