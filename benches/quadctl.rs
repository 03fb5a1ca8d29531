//! `cargo bench`: closed-loop steps of the engine (flights of 1,000 steps) per controller with and without wind, one energy-based
//! control evaluation, the 12-state Riccati solve (reference and fast solvers), the fast solver
//! on random problems of order 2 to 64, a whole case-1 run, and the rigid-body plant's step
//! alone, scalar and four bodies in SIMD lanes.

use criterion::{Criterion, criterion_group, criterion_main};
use quadctl::bench::{
    CARE_SEED, CARE_SIZES, bench_state, bench_wind, care_problem, hover_problem, paper_controllers,
    run_rigid_body_lanes_on, run_rigid_body_scalar, run_steps,
};
use quadctl::control::{Weights, design_lqr};
use quadctl::lanes::{Isa, Lane4};
use quadctl::linalg::riccati::care;
use quadctl::scenario::Scenario;
use quadctl::sim::Plant;
use quadctl::wind::{Aero, Wind};
use std::hint::black_box;

fn steps(c: &mut Criterion) {
    let (model, controllers) = paper_controllers();
    let (wind, aero) = bench_wind();
    let still = Plant {
        model: &model,
        wind: &Wind::None,
        aero: &Aero::None,
    };
    let windy = Plant {
        model: &model,
        wind: &wind,
        aero: &aero,
    };
    let (x, r) = bench_state();
    for (name, ctrl) in &controllers {
        for (label, plant) in [("no wind", &still), ("gust", &windy)] {
            // The engine's own step: one 1,000-step flight per iteration.
            c.bench_function(&format!("closed-loop 1,000 steps/{name}/{label}"), |b| {
                b.iter(|| run_steps(plant, ctrl.as_ref(), black_box(1000)))
            });
        }
    }
    if let Some((_, energy)) = controllers.iter().find(|(n, _)| *n == "energy") {
        c.bench_function("energy control evaluation", |b| {
            b.iter(|| energy.control(black_box(&x), &r))
        });
    }
}

fn riccati(c: &mut Criterion) {
    let (model, _) = paper_controllers();
    let w = Weights::paper_case1();
    c.bench_function("riccati 12-state (paper case 1)", |b| {
        b.iter(|| design_lqr(black_box(&model), &w))
    });
    let (a, bm, q, r) = hover_problem();
    c.bench_function("riccati 12-state fast solver (paper case 1)", |b| {
        b.iter(|| care(black_box(&a), &bm, &q, &r))
    });
    let mut g = c.benchmark_group("riccati fast solver, random problem");
    g.sample_size(20);
    for &n in &CARE_SIZES {
        let (a, bm, q, r) = care_problem(n, CARE_SEED);
        g.bench_function(format!("n = {n}"), |b| {
            b.iter(|| care(black_box(&a), &bm, &q, &r))
        });
    }
    g.finish();
}

fn case1(c: &mut Criterion) {
    let Ok(s) = Scenario::from_toml(quadctl::reproduce::CASE1_TOML) else {
        return;
    };
    let Some(design) = s.select(Some("energy")).first().map(|d| (*d).clone()) else {
        return;
    };
    let mut g = c.benchmark_group("case-1 run");
    g.sample_size(20);
    g.bench_function("25,000 steps, log in memory", |b| {
        b.iter(|| quadctl::runner::fly(&s, &design))
    });
    g.bench_function("25,000 steps and CSV text", |b| {
        b.iter(|| quadctl::output::trajectory_csv(&quadctl::runner::fly(&s, &design).samples))
    });
    g.finish();
}

/// The rigid-body plant's step alone (1,000 steps of 1 ms, motor lag, with and without body
/// drag): one body in scalar code, and four at once in `Lane4` lanes on this CPU's instruction
/// set (`rigid_body_lanes_step_ns`: divide by 4,000 for a vehicle-step).
fn rigid_body(c: &mut Criterion) {
    let mut g = c.benchmark_group("rigid-body plant, 1,000 steps");
    for drag in [false, true] {
        let label = if drag { "drag" } else { "no drag" };
        g.bench_function(format!("scalar/{label}"), |b| {
            b.iter(|| run_rigid_body_scalar(black_box(1000), drag))
        });
        g.bench_function(format!("rigid_body_lanes_step_ns/4 lanes/{label}"), |b| {
            b.iter(|| run_rigid_body_lanes_on::<Lane4>(Isa::active(), black_box(1000), drag))
        });
    }
}

criterion_group!(benches, steps, riccati, case1, rigid_body);
criterion_main!(benches);
