//! The workloads behind `quadctl bench` and `cargo bench`: closed-loop steps per controller,
//! one energy-based control evaluation, the 12-state Riccati solve, and a whole case-1 run.

use crate::control::{ChannelPoles, Controller, EnergyBased, LinearFeedback, Weights, design_lqr};
use crate::model::{Params, Quadrotor, State, ThrustModel};
use crate::scenario::Scenario;
use crate::sim::wind::{Aero, Gust, Wind};
use crate::sim::{Plant, closed_loop_step, simulate};
use serde::Serialize;
use std::collections::BTreeMap;
use std::hint::black_box;
use std::time::Instant;

/// Controllers by name.
pub type Named = Vec<(&'static str, Box<dyn Controller>)>;

/// The paper model and its three controllers (case 2 weights), boxed by name.
pub fn paper_controllers() -> (Quadrotor, Named) {
    let model = Quadrotor {
        params: Params::PAPER,
        thrust_model: ThrustModel::Paper,
    };
    let w = Weights::paper_case2();
    let mut v: Named = Vec::new();
    if let Ok(c) = EnergyBased::new(model, &w, EnergyBased::DEFAULT_K_E) {
        v.push(("energy", Box::new(c)));
    }
    if let Ok(c) = LinearFeedback::lqr(&model, &w) {
        v.push(("lqr", Box::new(c)));
    }
    if let Ok(c) = LinearFeedback::pole_placement(&model, &ChannelPoles::default()) {
        v.push(("pole-placement", Box::new(c)));
    }
    (model, v)
}

/// The wind used by the "with wind" step benchmarks: the paper's gust with quadratic drag,
/// evaluated inside the gust.
pub fn bench_wind() -> (Wind, Aero) {
    (
        Wind::Gust(Gust::paper()),
        Aero::Quadratic {
            rho: 1.225,
            cd_a: 0.2,
        },
    )
}

/// A state off the set-point, so every term of the controllers is exercised.
pub fn bench_state() -> (State, State) {
    let mut x = State::zeros();
    x[0] = 1.0;
    x[1] = -2.0;
    x[2] = 19.0;
    x[3] = 0.05;
    x[4] = 0.1;
    x[5] = -0.08;
    x[6] = 0.3;
    x[7] = -0.2;
    x[8] = 0.1;
    x[10] = 0.02;
    let mut r = State::zeros();
    r[0] = 2.0;
    r[1] = -1.0;
    r[2] = 20.0;
    (x, r)
}

/// Runs `n` closed-loop steps from a perturbed hover, restarting from it every 1000 steps
/// (so the state never decays into subnormal numbers, which would time the FPU, not the code).
pub fn run_steps(plant: &Plant<'_>, c: &dyn Controller, n: usize) -> State {
    let (x0, r) = bench_state();
    let mut x = x0;
    let dt = 0.01;
    for k in 0..n {
        if k % 1000 == 0 {
            x = x0;
        }
        // Start inside the gust window so wind is non-zero.
        let t = 120.0 + (k % 1000) as f64 * dt;
        x = match closed_loop_step(plant, c, &x, &r, t, dt) {
            Ok((next, _)) => next,
            Err(_) => x0,
        };
    }
    x
}

/// Best-of-`reps` wall time of `f` (s).
pub fn best_of(reps: usize, mut f: impl FnMut()) -> f64 {
    let mut best = f64::INFINITY;
    for _ in 0..reps.max(1) {
        let t = Instant::now();
        f();
        best = best.min(t.elapsed().as_secs_f64());
    }
    best
}

/// The figures of `quadctl bench --json`.
#[derive(Debug, Clone, Serialize)]
pub struct BenchReport {
    /// Closed-loop RK4 steps per second (with the gust and drag), by controller.
    pub steps_per_second: BTreeMap<String, f64>,
    /// Nanoseconds per closed-loop step (with wind), by controller.
    pub ns_per_step: BTreeMap<String, f64>,
    /// Nanoseconds per closed-loop step without wind, by controller.
    pub ns_per_step_no_wind: BTreeMap<String, f64>,
    /// One energy-based control evaluation (ns).
    pub energy_control_ns: f64,
    /// The Riccati solve for the paper's 12-state problem (µs).
    pub care_us: f64,
    /// A whole case-1 run, 25,000 steps, logging to memory (ms).
    pub case1_run_ms: f64,
    /// The same run plus writing its CSV to a string (ms).
    pub case1_run_with_csv_ms: f64,
    /// The 24-run `K_E` sweep of `reproduce` on one thread (ms).
    pub sweep_ms_1_thread: f64,
    /// The same sweep on all cores (ms).
    pub sweep_ms_all_cores: f64,
    /// `sweep_ms_1_thread / sweep_ms_all_cores`.
    pub sweep_speedup: f64,
    /// Cores available.
    pub cores: usize,
}

/// Times the `K_E` sweep of `reproduce` (both cases, the default values) on a pool of
/// `threads` threads (ms, best of 3).
pub fn time_sweep(threads: usize) -> f64 {
    use crate::control::ControllerConfig;
    use rayon::prelude::*;
    let scenarios: Vec<Scenario> = [crate::reproduce::CASE1_TOML, crate::reproduce::CASE2_TOML]
        .iter()
        .filter_map(|t| Scenario::from_toml(t).ok())
        .collect();
    let jobs: Vec<(usize, crate::control::Design)> = scenarios
        .iter()
        .enumerate()
        .flat_map(|(i, s)| {
            crate::reproduce::DEFAULT_SWEEP
                .iter()
                .filter_map(move |&k_e| {
                    let c = ControllerConfig::energy(k_e);
                    c.design(s.model(), s.weights()).ok().map(|d| (i, d))
                })
        })
        .collect();
    let Ok(pool) = rayon::ThreadPoolBuilder::new().num_threads(threads).build() else {
        return f64::NAN;
    };
    best_of(3, || {
        pool.install(|| {
            let v: Vec<_> = jobs
                .par_iter()
                .map(|(i, d)| crate::runner::fly(&scenarios[*i], d))
                .collect();
            black_box(v);
        })
    }) * 1e3
}

/// Measures everything (a few seconds).
pub fn run() -> BenchReport {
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
    let n = 200_000;
    let mut sps = BTreeMap::new();
    let mut ns = BTreeMap::new();
    let mut ns_still = BTreeMap::new();
    for (name, c) in &controllers {
        let t = best_of(5, || {
            black_box(run_steps(&windy, c.as_ref(), n));
        });
        sps.insert(name.to_string(), n as f64 / t);
        ns.insert(name.to_string(), t / n as f64 * 1e9);
        let t = best_of(5, || {
            black_box(run_steps(&still, c.as_ref(), n));
        });
        ns_still.insert(name.to_string(), t / n as f64 * 1e9);
    }
    let (x, r) = bench_state();
    let energy = controllers
        .iter()
        .find(|(n, _)| *n == "energy")
        .map(|(_, c)| c);
    let evals = 1_000_000;
    let energy_control_ns = energy.map_or(f64::NAN, |c| {
        best_of(5, || {
            for _ in 0..evals {
                black_box(c.control(black_box(&x), black_box(&r)).ok());
            }
        }) / evals as f64
            * 1e9
    });
    let w = Weights::paper_case1();
    let solves = 200;
    let care_us = best_of(5, || {
        for _ in 0..solves {
            black_box(design_lqr(black_box(&model), &w).ok());
        }
    }) / solves as f64
        * 1e6;
    let (case1_run_ms, case1_run_with_csv_ms) =
        match Scenario::from_toml(crate::reproduce::CASE1_TOML) {
            Ok(s) => {
                let c = s
                    .select(Some("energy"))
                    .first()
                    .map(|d| d.controller.clone());
                match c {
                    Some(c) => {
                        let plant = Plant {
                            model: s.model(),
                            wind: &Wind::None,
                            aero: s.aero(),
                        };
                        let run = || {
                            simulate(
                                &plant,
                                c.as_ref(),
                                s.reference(),
                                s.x0(),
                                s.sim(),
                                crate::runner::accumulator(&s),
                            )
                        };
                        let a = best_of(5, || {
                            black_box(run());
                        });
                        let b = best_of(5, || {
                            let r = run();
                            black_box(crate::output::trajectory_csv(&r.samples));
                        });
                        (a * 1e3, b * 1e3)
                    }
                    None => (f64::NAN, f64::NAN),
                }
            }
            Err(_) => (f64::NAN, f64::NAN),
        };
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let sweep_ms_1_thread = time_sweep(1);
    let sweep_ms_all_cores = time_sweep(cores);
    BenchReport {
        sweep_ms_1_thread,
        sweep_ms_all_cores,
        sweep_speedup: sweep_ms_1_thread / sweep_ms_all_cores,
        steps_per_second: sps,
        ns_per_step: ns,
        ns_per_step_no_wind: ns_still,
        energy_control_ns,
        care_us,
        case1_run_ms,
        case1_run_with_csv_ms,
        cores,
    }
}
