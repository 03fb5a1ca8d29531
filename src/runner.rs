//! Flying a scenario's controllers and writing their results.

use crate::control::DesignError;
use crate::output::{Summary, Timing, WriteError, to_json, trajectory_csv, write_atomic};
use crate::scenario::{ControllerSpec, Scenario};
use crate::sim::metrics::{self, Metrics};
use crate::sim::{Plant, RunResult, simulate};
use std::path::Path;
use std::time::Instant;

/// One controller's flight of a scenario.
#[derive(Debug, Clone)]
pub struct Flight {
    /// Controller name.
    pub controller: String,
    /// The run.
    pub result: RunResult,
    /// Its metrics.
    pub metrics: Metrics,
    /// Wall time of the simulation (s).
    pub wall_time_s: f64,
}

/// Flies one controller spec of the scenario.
pub fn fly(
    scenario: &Scenario,
    index: usize,
    spec: &ControllerSpec,
) -> Result<Flight, DesignError> {
    let controller = scenario.build_controller(index, spec)?;
    let wind = scenario.wind();
    let plant = Plant {
        model: &scenario.model,
        wind: &wind,
        aero: &scenario.aero,
    };
    let start = Instant::now();
    let result = simulate(
        &plant,
        controller.as_ref(),
        &scenario.reference,
        &scenario.x0,
        &scenario.sim,
    );
    let wall_time_s = start.elapsed().as_secs_f64();
    let metrics = metrics::compute(
        &result.samples,
        &scenario.weights,
        &scenario.model.hover_input(),
        scenario.gust_window(),
    );
    Ok(Flight {
        controller: controller.name().to_string(),
        result,
        metrics,
        wall_time_s,
    })
}

/// Flies the scenario's controllers (all, or only the one named), in parallel.
pub fn fly_all(scenario: &Scenario, only: Option<&str>) -> Result<Vec<Flight>, DesignError> {
    use rayon::prelude::*;
    let specs: Vec<(usize, &ControllerSpec)> = scenario
        .file
        .controllers
        .iter()
        .enumerate()
        .filter(|(_, c)| only.is_none_or(|n| n == c.name()))
        .collect();
    specs
        .par_iter()
        .map(|(i, c)| fly(scenario, *i, c))
        .collect()
}

/// The summary of a flight.
pub fn summary(scenario: &Scenario, spec: Option<&ControllerSpec>, f: &Flight) -> Summary {
    let settings = match spec {
        Some(ControllerSpec::Energy { k_e }) => serde_json::json!({ "k_e": k_e }),
        Some(ControllerSpec::PolePlacement {
            poles,
            allow_unstable,
        }) => {
            let p = crate::scenario::poles_of("", poles, *allow_unstable).unwrap_or_default();
            let fmt =
                |v: &[nalgebra::Complex<f64>]| v.iter().map(|c| [c.re, c.im]).collect::<Vec<_>>();
            serde_json::json!({ "poles": { "z": fmt(&p.z), "psi": fmt(&p.psi), "x": fmt(&p.x), "y": fmt(&p.y) } })
        }
        _ => serde_json::json!({}),
    };
    Summary {
        scenario: scenario.name().to_string(),
        scenario_hash: scenario.hash.clone(),
        seed: scenario.seed,
        quadctl_version: env!("CARGO_PKG_VERSION").to_string(),
        controller: f.controller.clone(),
        controller_settings: settings,
        thrust_model: scenario.model.thrust_model.name().to_string(),
        status: f.result.status,
        status_message: f.result.status.describe(),
        end_time: f.result.end_time,
        final_state: f.result.final_state.iter().copied().collect(),
        dt: scenario.sim.dt,
        rows: f.result.samples.len(),
        metrics: f.metrics.clone(),
        timing_file: "timing.json".to_string(),
    }
}

/// Writes `DIR/<controller>/trajectory.csv`, `summary.json` and `timing.json`.
pub fn write_flight(dir: &Path, scenario: &Scenario, f: &Flight) -> Result<(), WriteError> {
    let spec = scenario
        .file
        .controllers
        .iter()
        .find(|c| c.name() == f.controller);
    let sub = dir.join(&f.controller);
    write_atomic(
        &sub.join("trajectory.csv"),
        trajectory_csv(&f.result.samples).as_bytes(),
    )?;
    write_atomic(
        &sub.join("summary.json"),
        to_json(&summary(scenario, spec, f)).as_bytes(),
    )?;
    let steps = f
        .result
        .samples
        .last()
        .map_or(0, |s| (s.t / scenario.sim.dt).round() as usize);
    let timing = Timing {
        wall_time_s: f.wall_time_s,
        steps,
        steps_per_second: if f.wall_time_s > 0.0 {
            steps as f64 / f.wall_time_s
        } else {
            0.0
        },
    };
    write_atomic(&sub.join("timing.json"), to_json(&timing).as_bytes())?;
    Ok(())
}
