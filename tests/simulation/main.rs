//! The simulator and its loop: integration, controllers in the loop, scenario files (`sim`),
//! the rigid-body plant in flight (`plant_flight`), metrics accumulated in the loop
//! (`metrics`), flight outcomes at the edge of the envelope (`outcomes`), the batched engine
//! against the scalar one (`batch`), its AVX2 and baseline paths giving the same numbers
//! (`isa`), a loop that allocates nothing (`alloc`) and random study batches against their
//! flights alone (`study_lanes`).

#[path = "../common/mod.rs"]
mod common;

mod alloc;
mod batch;
mod custom;
mod geometric;
mod isa;
mod linear;
mod metrics;
mod outcomes;
mod plant_flight;
mod rigid_body_lanes;
mod sim;
mod study_lanes;
