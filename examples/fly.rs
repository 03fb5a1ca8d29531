//! Fly the energy-based controller on your own vehicle from the library:
//! `cargo run --release --example fly`.

use quadctl::control::{Controller, EnergyBased, LinearFeedback, Weights};
use quadctl::metrics::Accumulator;
use quadctl::model::{Params, Quadrotor, State, ThrustModel};
use quadctl::sim::reference::Reference;
use quadctl::sim::{Plant, Simulation, simulate};
use quadctl::wind::{Aero, Gust, Wind};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    // A 0.52 kg vehicle with its measured inertias, physical thrust model.
    let params = Params {
        mass: 0.52,
        ixx: 0.0069,
        iyy: 0.0077,
        izz: 0.0149,
        g: 9.81,
    };
    let model = Quadrotor::new(params, ThrustModel::RigidBody)?;
    let weights = Weights::paper_case2();
    let controllers: Vec<Box<dyn Controller>> = vec![
        Box::new(EnergyBased::new(model, &weights, 3.0)?),
        Box::new(LinearFeedback::lqr(&model, &weights)?),
    ];
    let gust = Wind::Gust(Gust {
        onset: 20.0,
        peak: 3.0,
        ..Gust::paper()
    });
    let aero = Aero::Quadratic {
        rho: 1.225,
        cd_a: 0.05,
    };
    let plant = Plant {
        model: &model,
        wind: &gust,
        aero: &aero,
    };
    let reference = Reference::hover(5.0, 5.0, 10.0, 0.0);
    let cfg = Simulation {
        dt: 0.005,
        control_every: 2,
        steps: 20_000,
        log_stride: 10,
        singularity_guard: 85f64.to_radians(),
        envelope: Default::default(),
    };
    for c in &controllers {
        // Metrics are accumulated at every step; the gust window is (settle, start, end).
        let acc = Accumulator::new(&weights, &model.hover_input(), Some((10.0, 20.0, 80.0)));
        let run = simulate(&plant, c.as_ref(), &reference, &State::zeros(), &cfg, acc);
        let m = &run.outcome.metrics;
        println!(
            "{:<8} {:<40} rms error {:.3} m, max deviation in the gust {:.3} m, J {:.1}",
            c.kind().name(),
            run.outcome.status.describe(),
            m.rms_position_error,
            m.max_position_deviation_during_gust.unwrap_or(f64::NAN),
            m.cost_j
        );
    }
    Ok(())
}
