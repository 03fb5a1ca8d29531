//! The simulator, wind, references and scenario files.

use nalgebra::Vector3;
use quadctl::control::{
    ChannelPoles, Controller, ControllerKind, EnergyBased, LinearFeedback, Weights,
};
use quadctl::model::{Input, ModelError, Params, Quadrotor, State, ThrustModel};
use quadctl::scenario::{Scenario, ScenarioFile};
use quadctl::sim::reference::Reference;
use quadctl::sim::{Plant, Simulation, Status, simulate};
use quadctl::wind::{Aero, Dryden, DrydenParams, Gust, Wind, WindField};

/// A constant open-loop input.
struct Constant(Input);
impl Controller for Constant {
    fn kind(&self) -> ControllerKind {
        ControllerKind::Lqr
    }
    fn control(&self, _x: &State, _r: &State) -> Result<Input, ModelError> {
        Ok(self.0)
    }
}

/// A metrics accumulator with the paper's case 2 weights around the paper's hover.
fn acc() -> quadctl::metrics::Accumulator {
    quadctl::metrics::Accumulator::new(
        &Weights::paper_case2(),
        &Input::new(9.81, 0.0, 0.0, 0.0),
        None,
    )
}

fn cfg(dt: f64, duration: f64) -> Simulation {
    Simulation {
        dt,
        control_every: 1,
        steps: (duration / dt).round() as usize,
        log_stride: 1,
        singularity_guard: 85f64.to_radians(),
        envelope: Default::default(),
    }
}

fn smooth_initial() -> State {
    let mut x = State::zeros();
    x[3] = 0.2;
    x[4] = -0.3;
    x[5] = 0.25;
    x[6] = 1.0;
    x[9] = 0.5;
    x[10] = -0.4;
    x[11] = 0.6;
    x
}

#[test]
fn rk4_error_shrinks_by_sixteen_when_dt_halves() {
    let model = Quadrotor::new(
        Params {
            mass: 1.0,
            ixx: 0.7,
            iyy: 0.9,
            izz: 1.3,
            g: 9.81,
        },
        ThrustModel::RigidBody,
    )
    .unwrap();
    let wind = Wind::Constant(Vector3::new(1.0, -2.0, 0.5));
    let aero = Aero::Quadratic {
        rho: 1.225,
        cd_a: 0.2,
    };
    let plant = Plant {
        model: &model,
        wind: &wind,
        aero: &aero,
    };
    let ctrl = Constant(Input::new(10.5, 0.01, -0.02, 0.015));
    let x0 = smooth_initial();
    let r = Reference::default();
    let end = |dt: f64| {
        simulate(&plant, &ctrl, &r, &x0, &cfg(dt, 2.0), acc())
            .outcome
            .final_state
    };
    let reference = end(0.000625);
    let e1 = (end(0.04) - reference).norm();
    let e2 = (end(0.02) - reference).norm();
    let e3 = (end(0.01) - reference).norm();
    let r1 = e1 / e2;
    let r2 = e2 / e3;
    assert!(
        (13.0..19.0).contains(&r1),
        "ratio {r1} (errors {e1:e}, {e2:e})"
    );
    assert!(
        (13.0..19.0).contains(&r2),
        "ratio {r2} (errors {e2:e}, {e3:e})"
    );
}

#[test]
fn every_controller_holds_hover_at_the_set_point() {
    for thrust in [ThrustModel::Paper, ThrustModel::RigidBody] {
        let model = Quadrotor::new(Params::PAPER, thrust).unwrap();
        let w = Weights::paper_case2();
        let controllers: Vec<Box<dyn Controller>> = vec![
            Box::new(EnergyBased::new(model, &w, 3.0).unwrap()),
            Box::new(LinearFeedback::lqr(&model, &w).unwrap()),
            Box::new(LinearFeedback::pole_placement(&model, &ChannelPoles::default()).unwrap()),
        ];
        let r = Reference::hover(20.0, -5.0, 20.0, 0.3);
        let mut x0 = State::zeros();
        x0[0] = 20.0;
        x0[1] = -5.0;
        x0[2] = 20.0;
        x0[3] = 0.3;
        let plant = Plant {
            model: &model,
            wind: &Wind::None,
            aero: &Aero::None,
        };
        for c in &controllers {
            let run = simulate(&plant, c.as_ref(), &r, &x0, &cfg(0.01, 100.0), acc());
            assert_eq!(run.outcome.status, Status::Ok);
            let worst = run
                .samples
                .iter()
                .map(|s| (s.x - x0).amax())
                .fold(0.0, f64::max);
            assert!(worst < 1e-9, "{} on {thrust:?}: drift {worst:e}", c.kind());
        }
    }
}

#[test]
fn free_flight_energy_drift_is_at_rk4_error_level() {
    let model = Quadrotor::new(
        Params {
            mass: 1.0,
            ixx: 0.7,
            iyy: 0.9,
            izz: 1.3,
            g: 9.81,
        },
        ThrustModel::Paper,
    )
    .unwrap();
    let plant = Plant {
        model: &model,
        wind: &Wind::None,
        aero: &Aero::None,
    };
    // Round-off scale: the largest energy term met along the run.
    let drift = |ctrl: &Constant, x0: &State, dt: f64| {
        let run = simulate(
            &plant,
            ctrl,
            &Reference::default(),
            x0,
            &cfg(dt, 10.0),
            acc(),
        );
        let e0 = run.samples[0].energy;
        let scale = run
            .samples
            .iter()
            .map(|s| {
                (model.mass * model.g * s.x[2]).abs()
                    + (s.energy - model.mass * model.g * s.x[2]).abs()
            })
            .fold(1.0, f64::max);
        (
            run.samples
                .iter()
                .map(|s| (s.energy - e0).abs())
                .fold(0.0, f64::max),
            scale,
        )
    };
    // (a) u = [m g, 0, 0, 0], level, horizontal velocity and a yaw rate: thrust balances
    // gravity and does no work, so E is conserved.
    let mut x0 = State::zeros();
    x0[2] = 5.0;
    x0[6] = 1.5;
    x0[7] = -0.7;
    x0[9] = 0.8;
    let hover = Constant(model.hover_input());
    let (d, scale) = drift(&hover, &x0, 0.01);
    assert!(
        d < 1e-12 * scale,
        "hover thrust drift {d:e} (scale {scale})"
    );
    // (b) zero input, tumbling free fall: E is conserved, and the drift is RK4 truncation
    // (it shrinks with dt) unless already at round-off.
    let zero = Constant(Input::zeros());
    let x0 = smooth_initial();
    let (d1, scale) = drift(&zero, &x0, 0.02);
    let (d2, _) = drift(&zero, &x0, 0.01);
    assert!(d1 < 1e-8 * scale, "drift {d1:e}");
    assert!(
        d2 < d1 / 8.0 || d2 < 1e-12 * scale,
        "drift {d1:e} -> {d2:e} (scale {scale})"
    );
}

#[test]
fn time_is_k_dt_and_the_controller_is_held_between_samples() {
    let model = Quadrotor::new(Params::PAPER, ThrustModel::Paper).unwrap();
    let plant = Plant {
        model: &model,
        wind: &Wind::None,
        aero: &Aero::None,
    };
    let c = LinearFeedback::lqr(&model, &Weights::paper_case1()).unwrap();
    let mut config = cfg(0.01, 30.0);
    config.control_every = 5;
    let run = simulate(
        &plant,
        &c,
        &Reference::paper_case1(),
        &State::zeros(),
        &config,
        acc(),
    );
    let mut changes = 0;
    for (k, s) in run.samples.iter().enumerate() {
        assert_eq!(s.t, k as f64 * 0.01);
        if k % 5 == 0 {
            // Sampled at the start of the period, from the state and reference of that instant.
            assert_eq!(
                s.u,
                c.control(&s.x, &s.x_ref).unwrap(),
                "sampled at step {k}"
            );
            if k > 0 && s.u != run.samples[k - 1].u {
                changes += 1;
            }
        } else {
            assert_eq!(s.u, run.samples[5 * (k / 5)].u, "held at step {k}");
            assert_ne!(
                s.u,
                c.control(&s.x, &s.x_ref).unwrap(),
                "step {k} must hold the sampled input, not re-evaluate it"
            );
        }
    }
    assert!(
        changes > 500,
        "the input changes at the samples ({changes} changes)"
    );
    // The reference switches at t = 20 exactly (x: `at` convention) and is sampled there.
    let at20 = &run.samples[2000];
    assert_eq!(at20.x_ref[0], 30.0);
    assert_eq!(run.samples[1999].x_ref[0], 0.0);
}

#[test]
fn gust_profile_is_continuous_with_its_peak_and_zero_outside() {
    let g = Gust::paper();
    assert_eq!(g.speed(0.0), 0.0);
    assert_eq!(g.speed(100.0), 0.0);
    assert_eq!(g.speed(160.0), 0.0);
    assert_eq!(g.speed(200.0), 0.0);
    assert_eq!(g.speed(99.999), 0.0);
    assert_eq!(g.speed(110.0), 4.5);
    assert_eq!(g.speed(150.0), 4.5);
    assert!((g.speed(105.0) - 2.25).abs() < 1e-12);
    assert!((g.speed(155.0) - 2.25).abs() < 1e-12);
    let mut max: f64 = 0.0;
    let mut jump: f64 = 0.0;
    let h = 1e-4;
    let mut t = 90.0;
    while t < 170.0 {
        let a = g.speed(t);
        max = max.max(a);
        jump = jump.max((g.speed(t + h) - a).abs());
        t += h;
    }
    assert_eq!(max, 4.5);
    // Continuous: the largest slope of a 1-cosine rise is peak π / (2 rise) = 0.707 m/s².
    assert!(jump < 0.71 * h * 1.01, "jump {jump}");
    let w = Wind::Gust(g);
    assert_eq!(w.velocity(120.0), Vector3::new(0.0, 4.5, 0.0));
}

fn autocorrelation(x: &[f64], lag: usize) -> f64 {
    let n = x.len() - lag;
    let mean = x.iter().sum::<f64>() / x.len() as f64;
    let var = x.iter().map(|v| (v - mean) * (v - mean)).sum::<f64>() / x.len() as f64;
    (0..n)
        .map(|i| (x[i] - mean) * (x[i + lag] - mean))
        .sum::<f64>()
        / n as f64
        / var
}

#[test]
fn dryden_has_its_rms_and_correlation_and_is_reproducible() {
    let p = DrydenParams {
        mean: Vector3::new(2.0, 0.0, 0.0),
        sigma: Vector3::new(1.5, 1.0, 0.5),
        length_scale: Vector3::new(100.0, 50.0, 20.0),
        airspeed: 10.0,
        sample_time: 0.1,
        seed: 7,
    };
    let d = Dryden::new(&p, 100_000.0);
    let s = d.samples();
    for axis in 0..3 {
        let v: Vec<f64> = s.iter().map(|w| w[axis]).collect();
        let rms = (v.iter().map(|x| x * x).sum::<f64>() / v.len() as f64).sqrt();
        assert!(
            (rms / p.sigma[axis] - 1.0).abs() < 0.04,
            "axis {axis}: rms {rms}"
        );
        let t = p.length_scale[axis] / p.airspeed;
        for mult in [0.5, 1.0, 2.0] {
            let lag = (mult * t / p.sample_time).round() as usize;
            let tau = lag as f64 * p.sample_time;
            let expected = if axis == 0 {
                (-tau / t).exp()
            } else {
                (1.0 - tau / (2.0 * t)) * (-tau / t).exp()
            };
            let got = autocorrelation(&v, lag);
            assert!(
                (got - expected).abs() < 0.04,
                "axis {axis} lag {tau}: {got} vs {expected}"
            );
        }
    }
    // The mean is added; the same seed gives the same field, another seed another.
    assert!((d.velocity(0.0) - s[0] - p.mean).norm() < 1e-12);
    let again = Dryden::new(&p, 1000.0);
    assert_eq!(&again.samples()[..1000], &s[..1000]);
    let other = Dryden::new(&DrydenParams { seed: 8, ..p }, 1000.0);
    assert_ne!(&other.samples()[..1000], &s[..1000]);
    // Interpolated between grid points.
    let mid = d.velocity(0.05);
    assert!((mid - (s[0] + s[1]) * 0.5 - p.mean).norm() < 1e-12);
}

#[test]
fn scenario_files_round_trip() {
    for path in [
        "scenarios/paper-case1-inspection.toml",
        "scenarios/paper-case2-wind-gust.toml",
    ] {
        let text = std::fs::read_to_string(path).unwrap();
        let parsed = ScenarioFile::parse(&text).unwrap();
        let written = parsed.to_toml().unwrap();
        let again = ScenarioFile::parse(&written).unwrap();
        assert_eq!(parsed, again, "{path}");
    }
    // A scenario with every optional form round-trips too.
    let text = r#"
name = "all-forms"
[simulation]
dt = 0.005
control_period = 0.02
duration = 10.0
seed = 3
[reference.psi]
initial = 0.1
steps = [[1.0, 0.2]]
switch = "after"
[wind]
kind = "dryden"
mean = [1.0, 0.0, 0.0]
sigma = [0.5, 0.5, 0.2]
length_scale = [50.0, 50.0, 10.0]
airspeed = 5.0
[aero]
kind = "linear"
coefficient = 0.3
[weights]
q = [[1,0,0,0,0,0,0,0,0,0,0,0],[0,1,0,0,0,0,0,0,0,0,0,0],[0,0,1,0,0,0,0,0,0,0,0,0],[0,0,0,1,0,0,0,0,0,0,0,0],[0,0,0,0,1,0,0,0,0,0,0,0],[0,0,0,0,0,1,0,0,0,0,0,0],[0,0,0,0,0,0,1,0,0,0,0,0],[0,0,0,0,0,0,0,1,0,0,0,0],[0,0,0,0,0,0,0,0,1,0,0,0],[0,0,0,0,0,0,0,0,0,1,0,0],[0,0,0,0,0,0,0,0,0,0,1,0],[0,0,0,0,0,0,0,0,0,0,0,1]]
r_diag = [1.0, 1.0, 1.0, 1.0]
[[controllers]]
kind = "pole-placement"
[controllers.poles]
z = [[-1.0, 0.5], [-1.0, -0.5]]
psi = [-1.0, -2.0]
x = [-0.8, -1.0, -1.2, -1.4]
y = [-0.8, -1.0, -1.2, -1.4]
"#;
    let parsed = ScenarioFile::parse(text).unwrap();
    let again = ScenarioFile::parse(&parsed.to_toml().unwrap()).unwrap();
    assert_eq!(parsed, again);
    let s = Scenario::from_file(parsed).unwrap();
    assert_eq!(s.sim().control_every, 4);
    assert_eq!(s.sim().steps, 2000);
}

#[test]
fn shipped_paper_scenarios_run_to_the_end() {
    for path in [
        "scenarios/paper-case1-inspection.toml",
        "scenarios/paper-case2-wind-gust.toml",
    ] {
        let s = Scenario::load(std::path::Path::new(path), &[]).unwrap();
        assert_eq!(s.duration(), 250.0);
        let flights = quadctl::runner::fly_all(&s, None);
        assert_eq!(flights.len(), 2);
        for f in flights {
            assert_eq!(f.outcome.status, Status::Ok, "{path} {}", f.label);
            assert_eq!(f.samples.len(), 25001);
            assert_eq!(f.samples.last().unwrap().t, 250.0);
            // Every controller ends at its final set-point.
            assert!(
                f.outcome.metrics.final_position_error < 1e-3,
                "{path} {}: {}",
                f.label,
                f.outcome.metrics.final_position_error
            );
        }
    }
}

#[test]
fn waypoints_equal_per_coordinate_schedules() {
    let base = std::fs::read_to_string("scenarios/paper-case2-wind-gust.toml").unwrap();
    let channels = "[reference.x]\ninitial = 20.0\n\n[reference.y]\ninitial = 20.0\n\n[reference.z]\ninitial = 20.0\n";
    assert!(base.contains(channels));
    let per_coord = base.replace(
        channels,
        "[reference.x]\ninitial = 0.0\nsteps = [[20.0, 30.0], [110.0, 0.0]]\nswitch = \"after\"\n\n[reference.z]\ninitial = 20.0\nsteps = [[70.0, 40.0]]\nswitch = \"after\"\n\n[reference.psi]\ninitial = 0.0\nsteps = [[110.0, 0.5]]\nswitch = \"after\"\n",
    );
    let waypoints = base.replace(
        channels,
        "[reference]\nswitch = \"after\"\nwaypoints = [[0.0, 0.0, 0.0, 20.0, 0.0], [20.0, 30.0, 0.0, 20.0, 0.0], [70.0, 30.0, 0.0, 40.0, 0.0], [110.0, 0.0, 0.0, 40.0, 0.5]]\n",
    );
    let a = Scenario::from_toml(&per_coord).unwrap();
    let b = Scenario::from_toml(&waypoints).unwrap();
    for k in 0..25_001 {
        let t = k as f64 * 0.01;
        assert_eq!(a.reference().state(t), b.reference().state(t), "t = {t}");
    }
    assert_eq!(
        b.reference().state(20.0)[0],
        0.0,
        "`after`: the old value holds at the switch instant"
    );
    // The waypoints round-trip, and the two forms cannot be mixed.
    let f = ScenarioFile::parse(&waypoints).unwrap();
    assert_eq!(ScenarioFile::parse(&f.to_toml().unwrap()).unwrap(), f);
    let mixed = waypoints.replace(
        "[reference]\n",
        "[reference.x]\ninitial = 1.0\n\n[reference]\n",
    );
    assert!(Scenario::from_toml(&mixed).is_err());
    let late = waypoints.replace(
        "[[0.0, 0.0, 0.0, 20.0, 0.0],",
        "[[5.0, 0.0, 0.0, 20.0, 0.0],",
    );
    let err = Scenario::from_toml(&late).unwrap_err();
    assert!(
        err.to_string().contains("reference.waypoints[0][0]"),
        "{err}"
    );
}

/// The benchmarks' closed-loop workload flies the engine: `run_steps` (the scalar engine) is
/// `simulate` of the same flight to the bit (a second entry to the same loop), the engine at
/// lane type `f64` with the law in lanes gives the same numbers, and four lanes give each
/// vehicle its own flight (lane 0 is the scalar one, to round-off; the others start 1 m apart,
/// so they end elsewhere); the state has moved from the bench state and stayed finite.
#[test]
fn the_bench_workload_is_the_engines_flight() {
    use quadctl::bench::{bench_state, bench_wind, paper_controllers, run_steps, run_steps_lanes};
    let (model, controllers) = paper_controllers();
    let (wind, aero) = bench_wind();
    assert!(
        wind.velocity(5.0).norm() > 4.0,
        "the bench flight lies in the gust"
    );
    let plant = Plant {
        model: &model,
        wind: &wind,
        aero: &aero,
    };
    let (x0, r) = bench_state();
    for (name, c) in &controllers {
        let x = run_steps(&plant, c.as_ref(), 700);
        let cfg = Simulation {
            dt: 0.01,
            control_every: 1,
            steps: 700,
            log_stride: 700,
            singularity_guard: 85f64.to_radians(),
            envelope: Default::default(),
        };
        let reference = Reference::hover(r[0], r[1], r[2], r[3]);
        let alone = simulate(&plant, c.as_ref(), &reference, &x0, &cfg, acc());
        assert_eq!(x, alone.outcome.final_state, "{name}");
        assert!(
            x.iter().all(|v| v.is_finite()) && (x - x0).norm() > 0.1,
            "{name}: {x}"
        );
        let one = run_steps_lanes::<f64>(&model, &wind, &aero, c.as_ref(), 700).unwrap();
        assert_eq!(one, vec![x], "{name}");
        let four = run_steps_lanes::<quadctl::lanes::Lane4>(&model, &wind, &aero, c.as_ref(), 700)
            .unwrap();
        assert_eq!(four.len(), 4);
        let d = (four[0] - x).norm();
        assert!(d <= 1e-9 * x.norm(), "{name}: lane 0 off by {d:e}");
        assert!(
            (four[1] - x).norm() > 1e-3,
            "{name}: lane 1 flew its own flight"
        );
    }
}
