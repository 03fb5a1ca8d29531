//! # quadctl
//!
//! A reference implementation of the energy-based sub-optimal quadrotor controller of Muñoz,
//! Santos, Castillo and Fantoni (ACC 2013), with the LQR and pole-placement baselines it is
//! compared against, a fixed-step closed-loop simulator, a rotor-level rigid-body plant,
//! smooth trajectories, studies over many conditions, and the paper's experiments. The
//! mathematics is stated in `docs/model.md` of the repository; the section numbers below
//! refer to it.
//!
//! ## The model (§2)
//!
//! Generalized coordinates `q = [x, y, z, ψ, θ, φ]`, state `x = [q; q̇]`, input
//! `u = [u, τ_ψ, τ_θ, τ_φ]`, z up:
//!
//! ```text
//! M(q) q̈ + C(q, q̇) q̇ + G = B(q) u + F_ext
//! M = blockdiag(m I₃, J(η)),  J(η) = W(η)ᵀ diag(Ixx, Iyy, Izz) W(η),  G = [0, 0, m g, 0, 0, 0]ᵀ
//! E = ½ q̇ᵀ M q̇ + m g z,       dE/dt = q̇ᵀ (B u + F_ext)          (passivity)
//! ```
//!
//! with `C` from the Christoffel symbols of `J` and the thrust direction of `B(q)` either the
//! paper's `Rᵀe₃` or the rigid body's `R e₃`.
//!
//! ## The energy-based law (§4.1)
//!
//! With `P` the stabilizing Riccati solution of the hover linearization for `(Q, R)`,
//! `x̄₁ = q − q_ref`, `x̄₂ = q̇ − q̇_ref`:
//!
//! ```text
//! ε̄  = ½ x̄₂ᵀ M(q) x̄₂ + m g (z − z_ref)                         eq. (12)
//! δu = −R⁻¹ B(q)ᵀ [ K_E ε̄ x̄₂ + M(q)⁻¹ (P₂₁ x̄₁ + P₂₂ x̄₂) ]      eq. (17), Remark 1
//! V  = ½ K_E ε̄² + ½ x̄ᵀ P x̄                                      eq. (10)
//! ```
//!
//! ## Layers
//!
//! - [`validate`], [`paper`], [`rng`], [`lanes`]: field checks; the paper's printed values;
//!   the random generator; lane types (`f64` or four `f64` in one SIMD register) with the
//!   `sin_cos` and RK4 written over them.
//! - [`model`], [`linalg`]: the Euler-Lagrange model; Riccati, Lyapunov, pole placement.
//! - [`control`]: the controllers behind one [`control::Controller`] trait.
//! - [`plant`]: the rotor-level rigid body, allocation, motors, sensors.
//! - [`sim`]: the closed-loop simulator (RK4, zero-order hold), references and trajectories,
//!   and the batched engine ([`sim::batch`]) that flies many vehicles in SIMD lanes.
//! - [`wind`]: wind fields (gust, Dryden turbulence) and the aerodynamic force.
//! - [`metrics`]: the metrics accumulated at every step, and the step-response and path
//!   metrics ([`metrics::step`]).
//!
//! The model's equations, the laws, the aerodynamic force, RK4 and the metrics' per-step core
//! are written once over [`lanes::Lanes`]: the scalar engine is their `f64` instance.
//! - [`scenario`]: scenario files parsed once into validated values, `--set` overrides.
//! - [`output`], [`report`], [`runner`], [`reproduce`]: result folders, figures, flights, the
//!   paper's reproduction (with its claim-4 study, [`reproduce::claim4`]). The benchmark
//!   workloads of `quadctl bench` (`bench`) are public for the benches but not documented.
//!
//! ## Examples
//!
//! The model's accelerations at hover balance gravity:
//!
//! ```
//! use nalgebra::Vector3;
//! use quadctl::model::{Params, Quadrotor, State, ThrustModel};
//!
//! let model = Quadrotor::new(Params::PAPER, ThrustModel::RigidBody).unwrap();
//! let qdd = model.qdd(&State::zeros(), &model.hover_input(), &Vector3::zeros()).unwrap();
//! assert!(qdd.amax() < 1e-15);
//! // A pure yaw torque accelerates yaw only, by τ / Izz at level attitude.
//! let mut u = model.hover_input();
//! u[1] = 0.5;
//! let qdd = model.qdd(&State::zeros(), &u, &Vector3::zeros()).unwrap();
//! assert!((qdd[3] - 0.5 / Params::PAPER.izz).abs() < 1e-15);
//! ```
//!
//! With `K_E = 0`, at level attitude, the energy-based law is LQR (§4.1):
//!
//! ```
//! use quadctl::control::{Controller, EnergyBased, LinearFeedback, Weights};
//! use quadctl::model::{Params, Quadrotor, State, ThrustModel};
//!
//! let model = Quadrotor::new(Params::PAPER, ThrustModel::Paper).unwrap();
//! let w = Weights::paper_case1();
//! let energy = EnergyBased::new(model, &w, 0.0).unwrap();
//! let lqr = LinearFeedback::lqr(&model, &w).unwrap();
//! let mut x = State::zeros();
//! x[0] = 1.0;
//! x[8] = -0.5;
//! let r = State::zeros();
//! let du = energy.control(&x, &r).unwrap() - lqr.control(&x, &r).unwrap();
//! assert!(du.amax() < 1e-12);
//! ```
//!
//! A closed-loop flight: LQR holds a hover set-point it starts at, and reaches a nearby one.
//!
//! ```
//! use quadctl::control::{LinearFeedback, Weights};
//! use quadctl::model::{Params, Quadrotor, State, ThrustModel};
//! use quadctl::metrics::Accumulator;
//! use quadctl::sim::reference::Reference;
//! use quadctl::wind::{Aero, Wind};
//! use quadctl::sim::{Plant, Simulation, simulate};
//!
//! let model = Quadrotor::new(Params::PAPER, ThrustModel::Paper).unwrap();
//! let w = Weights::paper_case2();
//! let lqr = LinearFeedback::lqr(&model, &w).unwrap();
//! let plant = Plant { model: &model, wind: &Wind::None, aero: &Aero::None };
//! let cfg = Simulation { dt: 0.01, control_every: 1, steps: 6000, log_stride: 100,
//!                       singularity_guard: 85f64.to_radians(),
//!                       envelope: Default::default() };
//! let acc = Accumulator::new(&w, &model.hover_input(), None);
//! let run = simulate(&plant, &lqr, &Reference::hover(1.0, 0.0, 2.0, 0.0), &State::zeros(), &cfg, acc);
//! assert!(run.outcome.status.is_ok());
//! assert_eq!(run.samples.len(), 61); // every 100th step, the first and the last
//! assert!(run.outcome.metrics.final_position_error < 1e-2);
//! assert_eq!(run.outcome.metrics.steps, 6001); // metrics see every step
//! ```
#![warn(missing_docs)]
// Checks are written so that NaN fails them (`!(x > 0.0)` rejects NaN, `x <= 0.0` would not).
#![allow(clippy::neg_cmp_op_on_partial_ord)]
// Errors carry the file text and key paths for their diagnostics; they are on the cold path.
#![allow(clippy::result_large_err)]

pub mod analyze;
#[doc(hidden)]
pub mod bench;
pub mod control;
pub mod lanes;
pub mod linalg;
pub mod math;
pub mod metrics;
pub mod model;
pub mod output;
pub mod paper;
pub mod plant;
pub mod report;
pub mod reproduce;
pub mod rng;
pub mod runner;
pub mod scenario;
pub mod sim;
pub mod study;
pub mod validate;
pub mod wind;
