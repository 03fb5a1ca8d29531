//! The workloads behind `quadctl bench` and `cargo bench`: closed-loop steps per controller,
//! one energy-based control evaluation, the 12-state Riccati solve (reference and fast
//! solvers), the fast solver on random problems of sizes 2 to 64, and a whole case-1 run.

use crate::control::{ChannelPoles, Controller, EnergyBased, LinearFeedback, Weights, design_lqr};
use crate::linalg::riccati::care;
use crate::model::{Params, Quadrotor, State, ThrustModel};
use crate::scenario::Scenario;
use crate::study::{Study, StudyError, StudyFile};
use crate::wind::{Aero, Gust, Wind};

use crate::metrics::Accumulator;
use crate::sim::engine::{self, Flight};
use crate::sim::reference::Reference;
use crate::sim::{Discard, Plant, Simulation, simulate};
use nalgebra::DMatrix;
use serde::Serialize;
use std::collections::BTreeMap;
use std::hint::black_box;
use std::time::Instant;

/// Controllers by name.
pub type Named = Vec<(&'static str, Box<dyn Controller>)>;

/// The paper model and its three controllers (case 2 weights), boxed by name.
pub fn paper_controllers() -> (Quadrotor, Named) {
    let model = Quadrotor::from_params(Params::PAPER, ThrustModel::Paper);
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

/// The wind used by the "with wind" step benchmarks: the paper's gust with quadratic drag, 120 s
/// earlier (a bench flight's first 10 s lie in its 4.5 m/s hold).
pub fn bench_wind() -> (Wind, Aero) {
    let paper = Gust::paper();
    (
        Wind::Gust(Gust {
            onset: paper.onset - 120.0,
            ..paper
        }),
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

/// The engine's settings for a bench flight of `steps` steps of 10 ms (control at every step,
/// the first and last states logged).
fn bench_cfg(steps: usize) -> Simulation {
    Simulation {
        dt: 0.01,
        control_every: 1,
        steps,
        log_stride: steps.max(1),
        singularity_guard: 85f64.to_radians(),
        envelope: Default::default(),
    }
}

/// The flights of `n` steps in all, of at most 1,000 steps (10 s) each, every one from the
/// bench state (so the state never decays into subnormal numbers, which would time the FPU, not
/// the code): their numbers of steps.
fn bench_flights(n: usize) -> impl Iterator<Item = usize> {
    (0..n.div_ceil(1000)).map(move |i| (n - 1000 * i).min(1000))
}

/// Runs `n` closed-loop steps of the engine (the scalar engine, [`engine::fly_one`]: control,
/// one RK4 step and the metrics' per-step core, no log) on `plant` with `c` from the bench
/// state against its reference, in flights of 1,000 steps (`bench_flights`). Returns the
/// last flight's final state.
pub fn run_steps(plant: &Plant<'_>, c: &dyn Controller, n: usize) -> State {
    let (x0, r) = bench_state();
    let reference = Reference::hover(r[0], r[1], r[2], r[3]);
    let lanes = plant.lanes();
    let acc = Accumulator::new(&Weights::paper_case2(), &plant.model.hover_input(), None);
    let mut x = x0;
    for steps in bench_flights(n) {
        let mut sink = Discard;
        let flight = Flight {
            controller: c,
            reference: &reference,
            x0,
            acc: acc.clone(),
            sensors: None,
            inputs: None,
            sink: &mut sink,
        };
        x = match engine::fly_one(&lanes, &bench_cfg(steps), flight) {
            Ok(o) => o.final_state,
            Err(never) => match never {},
        };
    }
    x
}

/// [`run_steps`] in SIMD lanes: `n` closed-loop steps of each of `T::LANES` vehicles (the
/// bench state, each lane's position offset by its index) in the engine with the law in lanes
/// ([`engine::fly_on`] on the design model in lanes, the active instruction set), the same law,
/// wind and drag. Returns the last flights' final states (`None` when `c` has no lanes form).
pub fn run_steps_lanes<T: crate::lanes::Lanes>(
    model: &Quadrotor,
    wind: &Wind,
    aero: &Aero,
    c: &dyn Controller,
    n: usize,
) -> Option<Vec<State>> {
    use crate::control::BuiltinLaw;
    use crate::sim::ModelPlant;
    use crate::wind::WindField;
    let parts: Vec<(&Quadrotor, &dyn WindField, &Aero)> =
        vec![(model, wind as &dyn WindField, aero); T::LANES];
    let plant = ModelPlant::<T>::new(&parts).ok()?;
    let law = BuiltinLaw::<T>::pack(&vec![c; T::LANES])?;
    let (x0, r) = bench_state();
    let reference = Reference::hover(r[0], r[1], r[2], r[3]);
    let acc = Accumulator::new(&Weights::paper_case2(), &model.hover_input(), None);
    let mut last = Vec::new();
    for steps in bench_flights(n) {
        let mut sinks = vec![Discard; T::LANES];
        let flights: Vec<Flight<'_, State, Discard>> = sinks
            .iter_mut()
            .enumerate()
            .map(|(l, sink)| {
                let mut x = x0;
                x[0] += l as f64;
                Flight {
                    controller: c,
                    reference: &reference,
                    x0: x,
                    acc: acc.clone(),
                    sensors: None,
                    inputs: None,
                    sink,
                }
            })
            .collect();
        let out = engine::fly(&plant, Some(&law), &bench_cfg(steps), flights).ok()?;
        last = out
            .into_iter()
            .map(|o| match o {
                Ok(o) => o.final_state,
                Err(never) => match never {},
            })
            .collect();
    }
    Some(last)
}

/// Four Crazyflie-like bodies (the preset with masses `0.03 (1 + 0.01 l)` kg, motor lag; with
/// `drag`, frame and rotor drag too) for the rigid-body lane benchmarks, and their initial
/// states (hover at `(l, 0, 1)`, level, rotors at hover speed).
pub fn rigid_body_lanes_bodies(
    drag: bool,
) -> Vec<(crate::plant::RigidBody, crate::plant::PlantState)> {
    use crate::plant::{Drag, Preset, RigidBody};
    (0..4)
        .map(|l| {
            let mut v = Preset::Crazyflie.vehicle();
            v.mass *= 1.0 + 0.01 * l as f64;
            if drag {
                v.drag = Drag {
                    frame: nalgebra::Vector3::new(4e-4, 4e-4, 8e-4),
                    rotor: nalgebra::Vector3::new(5e-7, 5e-7, 2e-7),
                };
            }
            let body = RigidBody::new(v).expect("a flyable preset");
            let mut s = State::zeros();
            s[0] = l as f64;
            s[2] = 1.0;
            let x = body.state_at(&s);
            (body, x)
        })
        .collect()
}

/// `n` steps of `dt = 1 ms` of the rigid-body plant alone in lanes of `T`
/// ([`crate::plant::RigidBodyL::step_in`]) for the bodies of [`rigid_body_lanes_bodies`], each
/// lane at 1.02 times its hover speeds, in a steady 1.5 m/s lateral wind (per lane, packed once)
/// with no world force; restarted every 1,000 steps. Returns the lanes' state.
#[inline(always)]
pub fn run_rigid_body_lanes<T: crate::lanes::Lanes>(
    n: usize,
    drag: bool,
) -> crate::plant::PlantStateL<T> {
    use crate::lanes::pack;
    use crate::plant::{PlantStateL, RigidBodyL};
    let bodies = rigid_body_lanes_bodies(drag);
    let dt = 1e-3;
    let refs: Vec<_> = bodies.iter().map(|(b, _)| b).collect();
    let lanes = RigidBodyL::<T>::pack(&refs[..T::LANES.min(4)])
        .expect("one key")
        .with_step(dt);
    let x0 = PlantStateL::<T>::from_fn(|i, _| pack(|l| bodies[l.min(3)].1[i]));
    let cmd: [T; 4] =
        std::array::from_fn(|i| pack(|l| 1.02 * bodies[l.min(3)].0.hover_rotor_speeds()[i]));
    let wind = nalgebra::Vector3::new(T::splat(1.5), T::zero(), T::zero());
    let zero = nalgebra::Vector3::zeros();
    let mut x = x0;
    for k in 0..n {
        if k % 1000 == 0 {
            x = x0;
        }
        x = lanes.step_in(k as f64 * dt, &x, &cmd, dt, |_, _| (wind, zero));
    }
    x
}

/// [`run_rigid_body_lanes`] compiled for the instruction set `isa` ([`crate::lanes::Isa`]), as
/// the batched engine's loop is.
pub fn run_rigid_body_lanes_on<T: crate::lanes::Lanes>(
    isa: crate::lanes::Isa,
    n: usize,
    drag: bool,
) -> crate::plant::PlantStateL<T> {
    #[cfg(target_arch = "x86_64")]
    {
        #[target_feature(enable = "avx2")]
        unsafe fn avx2<T: crate::lanes::Lanes>(
            n: usize,
            drag: bool,
        ) -> crate::plant::PlantStateL<T> {
            run_rigid_body_lanes::<T>(n, drag)
        }
        if isa == crate::lanes::Isa::Avx2
            && crate::lanes::Isa::detected() == crate::lanes::Isa::Avx2
        {
            // SAFETY: the CPU has AVX2 (detected at run time just above).
            return unsafe { avx2::<T>(n, drag) };
        }
    }
    let _ = isa;
    run_rigid_body_lanes::<T>(n, drag)
}

/// The scalar counterpart of [`run_rigid_body_lanes`]: the same `n` steps of the first body
/// through [`crate::plant::RigidBody::step_in`].
pub fn run_rigid_body_scalar(n: usize, drag: bool) -> crate::plant::PlantState {
    let bodies = rigid_body_lanes_bodies(drag);
    let (body, x0) = bodies[0];
    let dt = 1e-3;
    let h = body.hover_rotor_speeds();
    let cmd = h.map(|w| 1.02 * w);
    let wind = nalgebra::Vector3::new(1.5, 0.0, 0.0);
    let mut x = x0;
    for k in 0..n {
        if k % 1000 == 0 {
            x = x0;
        }
        x = body.step_in(k as f64 * dt, &x, &cmd, dt, |_, _| {
            (wind, nalgebra::Vector3::zeros())
        });
    }
    x
}

/// Closed-loop steps per second (best of 3, metrics only) of the shipped
/// `scenarios/crazyflie-hover-gust.toml` flight (energy law, rotor-level rigid body with motor
/// lag, saturation and drag) on its rigid-body plant and, with `plant.kind = "model"`, on the
/// design model: `(rigid_body, design_model)`.
pub fn time_plants() -> (f64, f64) {
    let Ok(rigid) = Scenario::from_toml(include_str!("../scenarios/crazyflie-hover-gust.toml"))
    else {
        return (f64::NAN, f64::NAN);
    };
    let model = crate::scenario::overrides::Override::new(
        "plant.kind",
        toml::Value::String("model".into()),
    )
    .ok()
    .and_then(|o| rigid.with_overrides(&[o]).ok());
    let Some(model) = model else {
        return (f64::NAN, f64::NAN);
    };
    let rate = |s: &Scenario| {
        let Some(d) = s.designs().first() else {
            return f64::NAN;
        };
        let t = best_of(3, || {
            black_box(crate::runner::fly_metrics(s, d).outcome.status);
        });
        (s.sim().steps + 1) as f64 / t
    };
    (rate(&rigid), rate(&model))
}

/// [`BenchReport::study_overhead_us_per_sample`]: µs per sample (best of 3) of 1,000 one-step
/// samples of `studies/mass-uncertainty.toml` on one thread.
pub fn study_overhead_us_per_sample() -> f64 {
    let Ok(case2) = Scenario::from_toml(crate::reproduce::CASE2_TOML) else {
        return f64::NAN;
    };
    let samples = 1_000;
    let mut best = f64::INFINITY;
    for _ in 0..3 {
        match time_study_overhead(&case2, samples) {
            Ok(t) => best = best.min(t),
            Err(_) => return f64::NAN,
        }
    }
    best / samples as f64 * 1e6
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
    /// Closed-loop steps per second of the scalar engine (control, one RK4 step with the gust
    /// and drag, the metrics' per-step core; [`run_steps`]), by controller.
    pub steps_per_second: BTreeMap<String, f64>,
    /// Nanoseconds per closed-loop step (with wind), by controller.
    pub ns_per_step: BTreeMap<String, f64>,
    /// Nanoseconds per closed-loop step without wind, by controller.
    pub ns_per_step_no_wind: BTreeMap<String, f64>,
    /// One energy-based control evaluation (ns).
    pub energy_control_ns: f64,
    /// The controllers' design for the paper's 12-state problem (`design_lqr`: the fast solver
    /// with the closed-loop poles, the reference solver only as its fallback; µs, best of 5
    /// batches of 200).
    pub care_us: f64,
    /// The same 12×4 problem (case 1 weights) by the fast solver `linalg::riccati::care` (µs,
    /// median of repeated solves).
    pub care_fast_12x4_us: f64,
    /// The fast solver on the fixed random problem [`care_problem`]`(n, CARE_SEED)`, by `n`
    /// (`"2"`, `"4"`, ... `"64"`; µs, median of repeated solves).
    pub care_us_by_n: BTreeMap<String, f64>,
    /// A whole case-1 run, 25,000 steps, logging to memory (ms).
    pub case1_run_ms: f64,
    /// The same run plus writing its CSV to a string (ms; rows formatted on all cores after
    /// the flight).
    pub case1_run_with_csv_ms: f64,
    /// The same run streamed as `quadctl run` writes it: rows formatted on a second thread
    /// while the flight runs (`output::pipelined_csv`, into memory; ms).
    pub case1_run_streamed_csv_ms: f64,
    /// The 24-run `K_E` sweep of `reproduce` on one thread (ms).
    pub sweep_ms_1_thread: f64,
    /// The same sweep on all cores (ms).
    pub sweep_ms_all_cores: f64,
    /// `sweep_ms_1_thread / sweep_ms_all_cores`.
    pub sweep_speedup: f64,
    /// Vehicle-steps per second of whole case-2 flights (250 s, metrics, no log) in the
    /// batched engine's `WideF64x4` lanes on one thread, by controller ([`time_fleet`]).
    pub batched_steps_per_second: BTreeMap<String, f64>,
    /// The same flights one by one in the scalar engine, on one thread.
    pub scalar_flight_steps_per_second: BTreeMap<String, f64>,
    /// Closed-loop steps per second (the [`BenchReport::steps_per_second`] workload: the
    /// engine's step, control and one RK4 step with gust and drag and the metrics' core) per
    /// vehicle, four vehicles in `WideF64x4` lanes on one thread, by controller
    /// ([`run_steps_lanes`]).
    pub batched_closed_loop_steps_per_second: BTreeMap<String, f64>,
    /// The same in the engine at lane type `f64` with the law in lanes (one vehicle; bit for
    /// bit the scalar engine's numbers).
    pub kernel_f64_steps_per_second: BTreeMap<String, f64>,
    /// Steps per second of a whole flight on the rotor-level rigid-body plant
    /// ([`time_plants`]: the shipped Crazyflie gust scenario, metrics only).
    pub rigid_body_steps_per_second: f64,
    /// The same flight on the design model.
    pub design_model_steps_per_second: f64,
    /// `design_model_steps_per_second / rigid_body_steps_per_second`: the rigid body's cost
    /// relative to the design model's.
    pub rigid_body_cost_ratio: f64,
    /// Batched vehicle-steps per second on all cores (energy law).
    pub batched_steps_per_second_all_cores: f64,
    /// `batched_steps_per_second_all_cores / batched_steps_per_second["energy"]`.
    pub batched_speedup: f64,
    /// A study's cost per sample apart from flying (µs, best of 3, one thread): 1,000 samples
    /// of `studies/mass-uncertainty.toml` cut to one step
    /// ([`time_study_overhead`]).
    pub study_overhead_us_per_sample: f64,
    /// Wall time (s) of the 1,000-run Monte Carlo of `studies/mass-uncertainty.toml` (500
    /// samples × 2 controllers, 250 s case-2 flights in Dryden turbulence, metrics only) on all
    /// cores, through the study engine of `quadctl sweep` in memory
    /// ([`time_monte_carlo`]; no files written). Best of 2.
    pub monte_carlo_1000_s: f64,
    /// Vehicle-steps per second of rigid-body study flights on all cores: 100 samples × 2
    /// controllers of `scenarios/crazyflie-hover-gust.toml` with the mass drawn
    /// ([`time_rigid_body_study`]). Rigid-body flights are not batched in SIMD
    /// lanes (only design-model flights are): this is what the study path achieves for them,
    /// one flight at a time per thread.
    pub rigid_body_batched_steps_per_second: f64,
    /// Instructions per (vehicle-)step counted by callgrind, by workload, as written by
    /// `scripts/instructions.sh --json FILE` and passed with `quadctl bench --instructions
    /// FILE`; `null` when not given (the bench cannot count its own instructions).
    pub instructions_per_step: Option<BTreeMap<String, f64>>,
    /// Cores available.
    pub cores: usize,
}

/// [`BenchReport::monte_carlo_1000_s`] on `threads` threads (best of `reps`).
pub fn time_monte_carlo_1000(threads: usize, reps: usize) -> f64 {
    let Ok(case2) = Scenario::from_toml(crate::reproduce::CASE2_TOML) else {
        return f64::NAN;
    };
    let mut best = f64::INFINITY;
    for _ in 0..reps.max(1) {
        match time_monte_carlo(&case2, 500, threads) {
            Ok(t) => best = best.min(t),
            Err(_) => return f64::NAN,
        }
    }
    best
}

/// [`BenchReport::rigid_body_batched_steps_per_second`] for `samples` samples on `threads`
/// threads.
pub fn time_rigid_body_study(samples: u64, threads: usize) -> f64 {
    let Ok(s) = Scenario::from_toml(include_str!("../scenarios/crazyflie-hover-gust.toml")) else {
        return f64::NAN;
    };
    time_rigid_body_study_with(&s, samples, threads).unwrap_or(f64::NAN)
}

/// How [`time_fleet`] flies its vehicles.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Engine {
    /// One at a time ([`crate::sim::engine::fly_one`]).
    Scalar,
    /// Four at a time in SIMD lanes ([`crate::sim::batch`]).
    Lanes4,
    /// One at a time through the batched engine's kernels at lane type `f64`.
    Lanes1,
}

/// Vehicle-steps per second (best of 3) flying `vehicles` copies of the paper's case-2 flight
/// (`duration` s, the controller labelled `label`, metrics only) on a pool of `threads`
/// threads, each vehicle with its own mass (`1 + 0.01 i` kg: the lanes do not share a model).
pub fn time_fleet(
    label: &str,
    vehicles: usize,
    duration: f64,
    threads: usize,
    engine: Engine,
) -> f64 {
    use crate::sim::batch::{self, Lane4, Member};
    use rayon::prelude::*;
    let Ok(base) = Scenario::from_toml(crate::reproduce::CASE2_TOML) else {
        return f64::NAN;
    };
    let fleet: Vec<Scenario> = (0..vehicles)
        .filter_map(|i| {
            let mass = toml::Value::Float(1.0 + 0.01 * i as f64);
            let ov = crate::scenario::overrides::Override::new("vehicle.mass", mass).ok()?;
            base.with_overrides(&[ov])
                .ok()?
                .with_duration(duration)
                .ok()
        })
        .collect();
    if fleet.len() != vehicles {
        return f64::NAN;
    }
    let Some(jobs) = fleet
        .iter()
        .map(|s| {
            s.designs()
                .iter()
                .find(|d| d.label == label)
                .map(|d| (s, d.clone()))
        })
        .collect::<Option<Vec<_>>>()
    else {
        return f64::NAN;
    };
    let Ok(pool) = rayon::ThreadPoolBuilder::new().num_threads(threads).build() else {
        return f64::NAN;
    };
    let steps = jobs.first().map_or(0, |(s, _)| s.sim().steps + 1) * vehicles;
    let t = best_of(3, || {
        pool.install(|| match engine {
            Engine::Scalar => {
                let v: Vec<_> = jobs
                    .par_iter()
                    .map(|(s, d)| crate::runner::fly_metrics(s, d).outcome.status)
                    .collect();
                black_box(v);
            }
            Engine::Lanes4 | Engine::Lanes1 => {
                let width = if engine == Engine::Lanes4 { 4 } else { 1 };
                let v: Vec<_> = jobs
                    .par_chunks(width)
                    .map(|chunk| {
                        let vs: Vec<Member<'_>> = chunk
                            .iter()
                            .map(|(s, d)| Member {
                                model: s.model(),
                                wind: s.wind(),
                                aero: s.aero(),
                                controller: d.controller.as_ref(),
                                reference: s.reference(),
                                x0: *s.x0(),
                                cfg: s.sim(),
                                acc: crate::runner::accumulator(s),
                            })
                            .collect();
                        if width == 4 {
                            batch::fly::<Lane4>(vs).map(|o| o.len())
                        } else {
                            batch::fly::<f64>(vs).map(|o| o.len())
                        }
                    })
                    .collect();
                black_box(v);
            }
        })
    });
    steps as f64 / t
}

/// The state dimensions of [`BenchReport::care_us_by_n`].
pub const CARE_SIZES: [usize; 9] = [2, 4, 8, 12, 16, 20, 30, 48, 64];

/// The seed of the benchmark's random Riccati problems.
pub const CARE_SEED: u64 = 0x5EED_CA4E;

/// A fixed random CARE problem of order `n` with `m = max(1, n/4)` inputs, from the
/// splitmix64 stream started at `seed` (uniform draws `u ∈ (−1, 1)`, taken column by column
/// in the order A, B, C, D): `A = U₁/√n` (eigenvalues of order 1, typically some unstable),
/// `B = U₂`, `Q = CᵀC/n + 0.1 I`, `R = D Dᵀ/m + I`. With probability one `(A, B)` is
/// controllable and `Q ≻ 0`, so the stabilizing solution exists. Returns `(A, B, Q, R)`.
pub fn care_problem(
    n: usize,
    seed: u64,
) -> (DMatrix<f64>, DMatrix<f64>, DMatrix<f64>, DMatrix<f64>) {
    let m = (n / 4).max(1);
    let mut rng = crate::rng::SplitMix64::new(seed);
    let mut next = move || rng.uniform() * 2.0 - 1.0;
    let a = DMatrix::from_fn(n, n, |_, _| next()) / (n as f64).sqrt();
    let b = DMatrix::from_fn(n, m, |_, _| next());
    let c = DMatrix::from_fn(n, n, |_, _| next());
    let d = DMatrix::from_fn(m, m, |_, _| next());
    let q = c.transpose() * &c / n as f64 + DMatrix::identity(n, n) * 0.1;
    let r = &d * d.transpose() / m as f64 + DMatrix::identity(m, m);
    // Exactly symmetric (the products are, up to the order of summation).
    let q = (&q + q.transpose()) * 0.5;
    let r = (&r + r.transpose()) * 0.5;
    (a, b, q, r)
}

/// The paper's 12×4 hover problem as dynamic matrices: `(A, B, Q, R)` of the hover
/// linearization (paper thrust model) with the case-1 weights.
pub fn hover_problem() -> (DMatrix<f64>, DMatrix<f64>, DMatrix<f64>, DMatrix<f64>) {
    let model = Quadrotor::from_params(Params::PAPER, ThrustModel::Paper);
    let w = Weights::paper_case1();
    let (a, b) = model.linearize_hover();
    (
        DMatrix::from_column_slice(12, 12, a.as_slice()),
        DMatrix::from_column_slice(12, 4, b.as_slice()),
        DMatrix::from_column_slice(12, 12, w.q.as_slice()),
        DMatrix::from_column_slice(4, 4, w.r.as_slice()),
    )
}

/// Median wall time of `f` (s) over `reps` batches of `inner` calls each.
pub fn median_of(reps: usize, inner: usize, mut f: impl FnMut()) -> f64 {
    let mut t: Vec<f64> = (0..reps.max(1))
        .map(|_| {
            let start = Instant::now();
            for _ in 0..inner.max(1) {
                f();
            }
            start.elapsed().as_secs_f64() / inner.max(1) as f64
        })
        .collect();
    t.sort_by(f64::total_cmp);
    t[t.len() / 2]
}

/// Median time of one fast CARE solve (µs) of `(a, b, q, r)`, repeated for about `budget_s`
/// seconds (NaN if the solve fails).
pub fn time_care(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
    budget_s: f64,
) -> f64 {
    let t0 = Instant::now();
    if care(a, b, q, r).is_err() {
        return f64::NAN;
    }
    let once = t0.elapsed().as_secs_f64().max(1e-7);
    let reps = 21;
    let inner = ((budget_s / reps as f64 / once) as usize).clamp(1, 10_000);
    median_of(reps, inner, || {
        black_box(care(black_box(a), b, q, r).ok());
    }) * 1e6
}

/// [`BenchReport::care_us_by_n`]: the fast solver on [`care_problem`]`(n, CARE_SEED)` for
/// each `n` of [`CARE_SIZES`].
pub fn care_by_n() -> BTreeMap<String, f64> {
    CARE_SIZES
        .iter()
        .map(|&n| {
            let (a, b, q, r) = care_problem(n, CARE_SEED);
            (n.to_string(), time_care(&a, &b, &q, &r, 0.3))
        })
        .collect()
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
    let mut lanes_sps = BTreeMap::new();
    let mut kernel_sps = BTreeMap::new();
    for (name, c) in &controllers {
        let t = best_of(5, || {
            black_box(run_steps_lanes::<crate::sim::batch::Lane4>(
                &model,
                &wind,
                &aero,
                c.as_ref(),
                n / 4,
            ));
        });
        lanes_sps.insert(name.to_string(), n as f64 / t);
        let t = best_of(5, || {
            black_box(run_steps_lanes::<f64>(&model, &wind, &aero, c.as_ref(), n));
        });
        kernel_sps.insert(name.to_string(), n as f64 / t);
    }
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
    let (ha, hb, hq, hr) = hover_problem();
    let care_fast_12x4_us = time_care(&ha, &hb, &hq, &hr, 0.3);
    let care_us_by_n = care_by_n();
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
    let fleet = 32;
    let mut batched = BTreeMap::new();
    let mut scalar = BTreeMap::new();
    for label in ["energy", "lqr"] {
        batched.insert(
            label.to_string(),
            time_fleet(label, fleet, 250.0, 1, Engine::Lanes4),
        );
        scalar.insert(
            label.to_string(),
            time_fleet(label, fleet, 250.0, 1, Engine::Scalar),
        );
    }
    let batched_all = time_fleet("energy", fleet, 250.0, cores, Engine::Lanes4);
    let batched_speedup = batched_all / batched.get("energy").copied().unwrap_or(f64::NAN);
    let (rigid_sps, model_sps) = time_plants();
    let case1_run_streamed_csv_ms = Scenario::from_toml(crate::reproduce::CASE1_TOML)
        .ok()
        .and_then(|s| {
            let d = s.select(Some("energy")).first().map(|d| (*d).clone())?;
            let t = best_of(5, || {
                let r = crate::output::pipelined_csv(
                    Vec::with_capacity(8 << 20),
                    crate::runner::csv_columns(&s),
                    |pipe| crate::runner::fly_into(&s, &d, pipe),
                );
                black_box(r.ok());
            });
            Some(t * 1e3)
        })
        .unwrap_or(f64::NAN);
    let monte_carlo_1000_s = time_monte_carlo_1000(cores, 2);
    let rigid_body_batched_steps_per_second = time_rigid_body_study(100, cores);
    BenchReport {
        monte_carlo_1000_s,
        rigid_body_batched_steps_per_second,
        instructions_per_step: None,
        study_overhead_us_per_sample: study_overhead_us_per_sample(),
        rigid_body_steps_per_second: rigid_sps,
        design_model_steps_per_second: model_sps,
        rigid_body_cost_ratio: model_sps / rigid_sps,
        batched_closed_loop_steps_per_second: lanes_sps,
        kernel_f64_steps_per_second: kernel_sps,
        batched_steps_per_second: batched,
        scalar_flight_steps_per_second: scalar,
        batched_steps_per_second_all_cores: batched_all,
        batched_speedup,
        sweep_ms_1_thread,
        sweep_ms_all_cores,
        sweep_speedup: sweep_ms_1_thread / sweep_ms_all_cores,
        steps_per_second: sps,
        ns_per_step: ns,
        ns_per_step_no_wind: ns_still,
        energy_control_ns,
        care_us,
        care_fast_12x4_us,
        care_us_by_n,
        case1_run_ms,
        case1_run_with_csv_ms,
        case1_run_streamed_csv_ms,
        cores,
    }
}

/// The shipped `studies/mass-uncertainty.toml` (for benchmarks).
pub const MASS_UNCERTAINTY_TOML: &str = include_str!("../studies/mass-uncertainty.toml");

/// Wall time (s) of the first `samples` samples of `studies/mass-uncertainty.toml` (two
/// controllers each, so `2 · samples` runs of 250 s, metrics only) flown in memory on
/// `threads` threads, with `case2` the scenario of `scenarios/paper-case2-wind-gust.toml`.
/// `time_monte_carlo(&case2, 500, t)` is the 1,000-run benchmark.
pub fn time_monte_carlo(case2: &Scenario, samples: u64, threads: usize) -> Result<f64, StudyError> {
    time_mass_uncertainty(case2, samples, None, threads)
}

/// The study that [`time_rigid_body_study_with`] flies: the shipped
/// `scenarios/crazyflie-hover-gust.toml` (rotor-level rigid body, motor lag, saturation, drag,
/// sensor noise; 15 s at dt = 1 ms) with its mass drawn in ±10 % and each sample's own seed.
pub const RIGID_BODY_STUDY_TOML: &str = r#"
name = "rigid-body-bench"
scenario = "../scenarios/crazyflie-hover-gust.toml"
controllers = ["energy", "lqr"]
design = "nominal"
seed = 1
samples = 1000
seed_key = "simulation.seed"

[[random]]
key = "vehicle.mass"
dist = "uniform"
low = -0.1
high = 0.1
relative = true
"#;

/// Vehicle-steps per second of the first `samples` samples of [`RIGID_BODY_STUDY_TOML`] (two
/// controllers each, so `2 · samples` rigid-body flights, metrics only) flown in memory on
/// `threads` threads through the study engine that `quadctl sweep` uses, with `crazyflie`
/// the scenario of `scenarios/crazyflie-hover-gust.toml`. Rigid-body flights do not go
/// through the batched engine's lanes (only design-model flights do): this is the throughput
/// the study path achieves for them, one flight at a time per thread.
pub fn time_rigid_body_study_with(
    crazyflie: &Scenario,
    samples: u64,
    threads: usize,
) -> Result<f64, StudyError> {
    let mut file =
        StudyFile::parse(RIGID_BODY_STUDY_TOML).map_err(|e| StudyError::Invalid(e.to_string()))?;
    file.limit = Some(samples);
    let study = Study::resolve("rigid-body-bench", file, crazyflie)?;
    let start = Instant::now();
    let rows = study.run_in_memory(0..study.layout.total, Some(threads.max(1)))?;
    let t = start.elapsed().as_secs_f64();
    let expected = 2 * study.layout.total;
    if rows.len() as u64 != expected {
        return Err(StudyError::Incomplete {
            missing: expected - rows.len() as u64,
            expected,
        });
    }
    let steps = (crazyflie.sim().steps + 1) as f64 * expected as f64;
    Ok(steps / t)
}

/// Wall time (s) of the first `samples` samples of `studies/mass-uncertainty.toml` cut to one
/// step (`duration` = the scenario's `dt`, so a flight costs next to nothing) flown in memory
/// on one thread, with `case2` the scenario of `scenarios/paper-case2-wind-gust.toml`: the
/// study's cost per sample apart from flying (forming the sample, its scenario, its wind
/// field and its rows). `quadctl bench` reports it per sample as
/// `study_overhead_us_per_sample`.
pub fn time_study_overhead(case2: &Scenario, samples: u64) -> Result<f64, StudyError> {
    time_mass_uncertainty(case2, samples, Some(case2.sim().dt), 1)
}

/// Wall time (s) of the first `samples` samples of `studies/mass-uncertainty.toml` (with
/// `duration` when given) in memory on `threads` threads; every row must be there.
fn time_mass_uncertainty(
    case2: &Scenario,
    samples: u64,
    duration: Option<f64>,
    threads: usize,
) -> Result<f64, StudyError> {
    let mut file =
        StudyFile::parse(MASS_UNCERTAINTY_TOML).map_err(|e| StudyError::Invalid(e.to_string()))?;
    file.limit = Some(samples);
    file.duration = duration;
    let study = Study::resolve("mass-uncertainty", file, case2)?;
    let start = Instant::now();
    let rows = study.run_in_memory(0..study.layout.total, Some(threads.max(1)))?;
    let t = start.elapsed().as_secs_f64();
    if rows.len() as u64 != 2 * study.layout.total {
        return Err(StudyError::Incomplete {
            missing: 2 * study.layout.total - rows.len() as u64,
            expected: 2 * study.layout.total,
        });
    }
    Ok(t)
}
