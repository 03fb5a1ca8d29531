//! The simulation loop allocates nothing: a counting global allocator watches 1,000 steps of
//! each controller, with wind and drag, logging into a pre-sized buffer.

use quadctl::bench::{bench_state, paper_controllers};
use quadctl::control::Weights;
use quadctl::metrics::Accumulator;
use quadctl::sim::reference::Reference;
use quadctl::sim::{Plant, Simulation, log_len, simulate_into};
use quadctl::wind::{Aero, Dryden, DrydenParams, Gust, Wind};
use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::Ordering;

struct Counting;

thread_local! {
    /// Whether this thread counts its allocations: the test harness's own threads (output
    /// capture) and the other tests allocate concurrently and must not count.
    static COUNTING: std::cell::Cell<bool> = const { std::cell::Cell::new(false) };
    /// This thread's allocations while counting.
    static MINE: std::cell::Cell<usize> = const { std::cell::Cell::new(0) };
}

/// The allocations counted on this thread so far.
struct Allocations;

impl Allocations {
    fn load(&self, _: Ordering) -> usize {
        MINE.with(|c| c.get())
    }
}

static ALLOCATIONS: Allocations = Allocations;

fn count() {
    // `try_with`: the allocator may run while this thread's locals are being torn down.
    if COUNTING.try_with(|c| c.get()).unwrap_or(false) {
        let _ = MINE.try_with(|c| c.set(c.get() + 1));
    }
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        count();
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        count();
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
fn the_hot_loop_allocates_nothing() {
    COUNTING.with(|c| c.set(true));
    let (model, controllers) = paper_controllers();
    let dryden = Wind::Dryden(Box::new(Dryden::new(
        &DrydenParams {
            mean: nalgebra::Vector3::new(1.0, 2.0, 0.0),
            sigma: nalgebra::Vector3::new(1.0, 1.0, 0.5),
            length_scale: nalgebra::Vector3::new(50.0, 50.0, 10.0),
            airspeed: 5.0,
            sample_time: 0.01,
            seed: 1,
        },
        20.0,
    )));
    let gust = Wind::Gust(Gust {
        onset: 1.0,
        ..Gust::paper()
    });
    let aero = Aero::Quadratic {
        rho: 1.225,
        cd_a: 0.2,
    };
    let (x0, _) = bench_state();
    let reference = Reference::paper_case1();
    let cfg = Simulation {
        dt: 0.01,
        control_every: 1,
        steps: 1000,
        log_stride: 1,
        singularity_guard: 85f64.to_radians(),
        envelope: Default::default(),
    };
    // All three controllers were built (a failed design would silently shrink the loop).
    let names: Vec<&str> = controllers.iter().map(|(n, _)| *n).collect();
    assert_eq!(names, ["energy", "lqr", "pole-placement"]);
    let mut flown = 0;
    for wind in [&gust, &dryden] {
        let plant = Plant {
            model: &model,
            wind,
            aero: &aero,
        };
        for (name, c) in &controllers {
            let mut log = Vec::with_capacity(log_len(&cfg));
            let acc = Accumulator::new(&Weights::paper_case2(), &model.hover_input(), None);
            let before = ALLOCATIONS.load(Ordering::SeqCst);
            let outcome = simulate_into(&plant, c.as_ref(), &reference, &x0, &cfg, acc, &mut log);
            let after = ALLOCATIONS.load(Ordering::SeqCst);
            let Ok(outcome) = outcome;
            assert!(outcome.status.is_ok(), "{name}: {:?}", outcome.status);
            flown += 1;
            assert_eq!(log.len(), 1001);
            assert_eq!(
                after - before,
                0,
                "{name}: {} allocations in 1,000 steps",
                after - before
            );
        }
    }
    assert_eq!(flown, 6);
    // The counter works: a fresh Vec allocates.
    let before = ALLOCATIONS.load(Ordering::SeqCst);
    let v: Vec<u64> = Vec::with_capacity(10);
    std::hint::black_box(&v);
    assert!(ALLOCATIONS.load(Ordering::SeqCst) > before);
}

/// The batched engine's step loop allocates nothing: a flight's allocations (setting up the
/// lanes, the outcomes) are the same for 1,000 and for 3,000 steps, for both laws and four
/// lanes of different vehicles.
#[test]
fn the_batched_loop_allocates_nothing_per_step() {
    use quadctl::sim::batch::{self, Lane4, Member};
    let (model, controllers) = paper_controllers();
    let gust = Wind::Gust(Gust {
        onset: 2.0,
        ..Gust::paper()
    });
    let aero = Aero::Quadratic {
        rho: 1.225,
        cd_a: 0.2,
    };
    let reference = Reference::hover(1.0, -1.0, 2.0, 0.3);
    let models: Vec<quadctl::model::Quadrotor> = (0..4)
        .map(|i| {
            let mut m = model;
            m.mass = 1.0 + 0.1 * i as f64;
            m
        })
        .collect();
    let w = Weights::paper_case2();
    let mut flown = 0;
    for (name, c) in &controllers {
        let count_for = |steps: usize| -> usize {
            let cfg = Simulation {
                dt: 0.01,
                control_every: 1,
                steps,
                log_stride: 1,
                singularity_guard: 85f64.to_radians(),
                envelope: Default::default(),
            };
            let vehicles: Vec<Member<'_>> = models
                .iter()
                .enumerate()
                .map(|(i, m)| {
                    let mut x0 = bench_state().0;
                    x0[0] += i as f64;
                    Member {
                        model: m,
                        wind: &gust,
                        aero: &aero,
                        controller: c.as_ref(),
                        reference: &reference,
                        x0,
                        cfg: &cfg,
                        acc: Accumulator::new(&w, &m.hover_input(), None),
                    }
                })
                .collect();
            COUNTING.with(|c| c.set(true));
            let before = ALLOCATIONS.load(Ordering::SeqCst);
            let out = batch::fly::<Lane4>(vehicles);
            let after = ALLOCATIONS.load(Ordering::SeqCst);
            COUNTING.with(|c| c.set(false));
            let out = out.expect("one batch key");
            assert_eq!(out.len(), 4);
            assert!(
                out.iter().all(|o| o.metrics.steps as usize == steps + 1),
                "{name}"
            );
            after - before
        };
        let short = count_for(1000);
        let long = count_for(3000);
        assert_eq!(
            short, long,
            "{name}: allocations grow with the flight's length"
        );
        assert!(short > 0, "the counter sees the set-up allocations");
        flown += 1;
    }
    assert_eq!(flown, 3);
}
