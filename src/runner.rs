//! Flying a scenario's designed controllers and writing their results.

use crate::control::Design;
use crate::control::LawForm;
use crate::lanes::Lane4;
use crate::metrics::Accumulator;
use crate::output::{
    ControllerSettings, CsvColumns, OutputDir, OutputError, Summary, Timing, VehicleOut,
    metrics_json, to_json,
};
use crate::plant::RigidBody;
use crate::plant::from_euler_state;
use crate::scenario::Scenario;
use crate::sim::batch::{BatchKey, PlantKey, Unsupported};
use crate::sim::engine::{self, Flight as EngineFlight};
use crate::sim::model_plant::ModelKey;
use crate::sim::rigid_body_plant::{BodyLanes, LanesBody, fly_bodies};
use crate::sim::{
    Actuation, ModelPlant, Outcome, RigidBodyPlant, Sample, SampleSink, WrenchBodyPlant, log_len,
};
use nalgebra::SimdValue;
use std::time::Instant;

/// One controller's flight of a scenario.
#[derive(Debug, Clone)]
pub struct Flight {
    /// The controller's label.
    pub label: String,
    /// How it ended, with its metrics.
    pub outcome: Outcome,
    /// The logged samples when the flight was kept in memory (empty when streamed to a file).
    pub samples: Vec<Sample>,
    /// Wall time of the simulation (s).
    pub wall_time_s: f64,
}

/// The metrics accumulator of a scenario: the paper's metrics, the path deviation, the named
/// windows (plus `gust` for a gust), the step responses (set-point references only) and the
/// `V` increase check.
pub fn accumulator(scenario: &Scenario) -> Accumulator {
    let cfg = scenario.metrics_config();
    let mut windows = cfg.windows.clone();
    if let Some((_, start, end)) = scenario.gust_window()
        && !windows.iter().any(|w| w.name == "gust")
    {
        windows.push(crate::metrics::WindowConfig {
            name: "gust".into(),
            start,
            end,
        });
    }
    let window_steps =
        ((cfg.steady_state_window / scenario.sim().dt).round() as usize).clamp(1, 1_000_000);
    let reference = scenario.reference();
    let acc = Accumulator::new(
        &scenario.cost_weights(),
        &scenario.model().hover_input(),
        scenario.gust_window(),
    )
    .with_path(reference.path(scenario.duration(), cfg.path_points))
    .with_windows(&windows)
    .with_lyapunov_tolerance(cfg.lyapunov_tolerance);
    if reference.has_set_points() {
        acc.with_steps(&cfg.settling_bands, window_steps)
    } else {
        acc
    }
}

/// The CSV columns of the scenario's flights: the measured state with `[sensors]`, the rotor
/// columns with the rigid-body plant.
pub fn csv_columns(scenario: &Scenario) -> CsvColumns {
    CsvColumns {
        measured: scenario.sensors().is_some(),
        rotors: scenario.rigid_body().is_some(),
        attitude: scenario
            .designs()
            .iter()
            .any(|d| d.controller.kind() == crate::control::ControllerKind::Geometric),
    }
}

/// Flies one design of the scenario into `sink`, on the scenario's plant (`[plant] kind`),
/// with its sensors and, for an open-loop entry, its schedule.
pub fn fly_into<S: SampleSink>(
    scenario: &Scenario,
    design: &Design,
    sink: &mut S,
) -> Result<(Outcome, f64), S::Error> {
    let rotor_schedule = design.config.schedules().1;
    let start = Instant::now();
    let outcome = match scenario.rigid_body() {
        None => {
            let plant = ModelPlant::single(scenario.model(), scenario.wind(), scenario.aero());
            fly_on(&plant, *scenario.x0(), (scenario, design), sink)?
        }
        Some(body) if scenario.plant().actuation == Actuation::Wrench => {
            let plant = BodyLanes::one(
                WrenchBodyPlant {
                    body,
                    wind: scenario.wind(),
                    aero: scenario.aero(),
                },
                scenario.aero(),
                scenario.sim().dt,
            );
            fly_on(&plant, body_x0(scenario), (scenario, design), sink)?
        }
        Some(body) => {
            let plant = BodyLanes::one(
                RigidBodyPlant {
                    body,
                    wind: scenario.wind(),
                    aero: scenario.aero(),
                    saturation: scenario.plant().saturation,
                    rotor_schedule,
                },
                scenario.aero(),
                scenario.sim().dt,
            );
            fly_on(&plant, body_x0(scenario), (scenario, design), sink)?
        }
    };
    Ok((outcome, start.elapsed().as_secs_f64()))
}

/// The rigid-body plant's initial state of `scenario`: its Euler state with the initial rotor
/// speeds.
fn body_x0(scenario: &Scenario) -> crate::plant::PlantState {
    from_euler_state(scenario.x0(), &scenario.initial_rotor_speeds())
}

/// Flies `design` of `scenario` on `plant` from `x0` into `sink` (the one flight of every
/// plant of [`fly_into`]).
fn fly_on<P: crate::plant::LanePlant<f64>, S: SampleSink>(
    plant: &P,
    x0: P::X,
    (scenario, design): (&Scenario, &Design),
    sink: &mut S,
) -> Result<Outcome, S::Error> {
    let flight = engine_flight((scenario, design), sink, x0);
    engine::fly_one(plant, scenario.sim(), flight)
}

/// The flight of `design` in `scenario` as a vehicle of [`crate::sim::batch::fly`] (the
/// design model, lanes laws, metrics only): `None` for the rigid-body plant or with sensors
/// (they fly in lanes through [`fly_batch`]). Whether its law batches is
/// [`crate::sim::batch::key`].
pub fn batch_vehicle<'a>(
    scenario: &'a Scenario,
    design: &'a Design,
) -> Option<crate::sim::batch::Member<'a>> {
    if scenario.rigid_body().is_some() || scenario.sensors().is_some() {
        return None;
    }
    Some(crate::sim::batch::Member {
        model: scenario.model(),
        wind: scenario.wind(),
        aero: scenario.aero(),
        controller: design.controller.as_ref(),
        reference: scenario.reference(),
        x0: *scenario.x0(),
        cfg: scenario.sim(),
        acc: accumulator(scenario),
    })
}

/// The engine batch key of the flight of `design` in `scenario` ([`crate::sim::batch::BatchKey`]):
/// the lanes form of its law (none with sensors or an open-loop schedule: each lane then flies
/// its own controller), the plant's kind and what its lanes share, and the numerics. Flights
/// with one key fly together in [`fly_batch`].
pub fn batch_key(scenario: &Scenario, design: &Design) -> BatchKey {
    let (inputs, rotor_schedule) = design.config.schedules();
    let law = (scenario.sensors().is_none() && inputs.is_none() && rotor_schedule.is_none())
        .then(|| LawForm::of(design.controller.as_ref()))
        .flatten();
    let plant = match scenario.rigid_body() {
        None => PlantKey::Model(ModelKey::of(scenario.model(), scenario.aero())),
        Some(_) if scenario.plant().actuation == Actuation::Wrench => {
            PlantKey::PerLane("rigid-body (actuation = \"wrench\")")
        }
        Some(_) => PlantKey::PerLane("rigid-body"),
    };
    BatchKey::new(law, plant, scenario.sim())
}

/// Flies up to four flights `(scenario, design)` of one [`batch_key`] together in the engine's
/// lanes ([`crate::sim::engine::fly_auto`] at [`Lane4`]), each into its own sink: the outcome
/// each gets flown alone ([`fly_into`]), to round-off. [`Unsupported`] (nothing flown) when
/// their keys differ or there are more than four.
pub fn fly_batch<S: SampleSink>(
    items: &[(&Scenario, &Design)],
    sinks: &mut [S],
) -> Result<Vec<Result<Outcome, S::Error>>, Unsupported> {
    let Some(&(s0, d0)) = items.first() else {
        return Ok(Vec::new());
    };
    if items.len() > Lane4::LANES || sinks.len() != items.len() {
        return Err(Unsupported::Mixed("their number and the lanes"));
    }
    let k0 = batch_key(s0, d0);
    for (s, d) in items {
        k0.matches(&batch_key(s, d))?;
    }
    match s0.rigid_body() {
        None => {
            let parts: Vec<(
                &crate::model::Quadrotor,
                &dyn crate::wind::WindField,
                &crate::wind::Aero,
            )> = items
                .iter()
                .map(|(s, _)| (s.model(), s.wind() as &dyn crate::wind::WindField, s.aero()))
                .collect();
            let plant = ModelPlant::<Lane4>::new(&parts).map_err(Unsupported::Mixed)?;
            let flights = (items.iter().copied().zip(sinks.iter_mut()))
                .map(|(i, k)| engine_flight(i, k, *i.0.x0()))
                .collect();
            engine::fly_auto(&plant, s0.sim(), flights)
        }
        Some(_) if s0.plant().actuation == Actuation::Wrench => {
            fly_body_batch(items, sinks, |s, _, body| WrenchBodyPlant {
                body,
                wind: s.wind(),
                aero: s.aero(),
            })
        }
        Some(_) => fly_body_batch(items, sinks, |s, d, body| RigidBodyPlant {
            body,
            wind: s.wind(),
            aero: s.aero(),
            saturation: s.plant().saturation,
            rotor_schedule: d.config.schedules().1,
        }),
    }
}

/// [`fly_batch`] on a rigid-body plant: `plant` builds each lane's scalar plant from its
/// scenario, design and body, [`fly_bodies`] flies them.
fn fly_body_batch<'a, P: LanesBody<'a>, S: SampleSink>(
    items: &[(&'a Scenario, &'a Design)],
    sinks: &mut [S],
    plant: impl Fn(&'a Scenario, &'a Design, &'a RigidBody) -> P,
) -> Result<Vec<Result<Outcome, S::Error>>, Unsupported> {
    let plants = items
        .iter()
        .map(|&(s, d)| {
            let body = s.rigid_body().ok_or(Unsupported::Mixed("the plant"))?;
            Ok(plant(s, d, body))
        })
        .collect::<Result<Vec<_>, Unsupported>>()?;
    // The rigid body's step in lanes when the bodies share a key, else each lane's own.
    let aeros: Vec<&crate::wind::Aero> = items.iter().map(|(s, _)| s.aero()).collect();
    let flights = items
        .iter()
        .copied()
        .zip(sinks.iter_mut())
        .map(|(i, k)| engine_flight(i, k, body_x0(i.0)))
        .collect();
    fly_bodies(plants, &aeros, items[0].0.sim(), flights)
}

/// The engine flight of `design` in `scenario` from `x0` into `sink`.
fn engine_flight<'a, X, S>(
    (s, d): (&'a Scenario, &'a Design),
    sink: &'a mut S,
    x0: X,
) -> EngineFlight<'a, X, S> {
    EngineFlight {
        controller: d.controller.as_ref(),
        reference: s.reference(),
        x0,
        acc: accumulator(s),
        sensors: s.sensors(),
        inputs: d.config.schedules().0,
        sink,
    }
}

/// Flies one design, keeping every logged sample in memory.
pub fn fly(scenario: &Scenario, design: &Design) -> Flight {
    let mut samples = Vec::with_capacity(log_len(scenario.sim()));
    let (outcome, wall_time_s) = match fly_into(scenario, design, &mut samples) {
        Ok(r) => r,
        Err(never) => match never {},
    };
    Flight {
        label: design.label.clone(),
        outcome,
        samples,
        wall_time_s,
    }
}

/// Flies one design keeping only its metrics (no log: memory independent of the run length).
pub fn fly_metrics(scenario: &Scenario, design: &Design) -> Flight {
    let (outcome, wall_time_s) = match fly_into(scenario, design, &mut crate::sim::Discard) {
        Ok(r) => r,
        Err(never) => match never {},
    };
    Flight {
        label: design.label.clone(),
        outcome,
        samples: Vec::new(),
        wall_time_s,
    }
}

/// Flies the designs `only` selects (by label or kind; all for `None`) in parallel, in memory.
pub fn fly_all(scenario: &Scenario, only: Option<&str>) -> Vec<Flight> {
    use rayon::prelude::*;
    scenario
        .select(only)
        .par_iter()
        .map(|d| fly(scenario, d))
        .collect()
}

/// The summary of a flight.
pub fn summary(scenario: &Scenario, design: &Design, f: &Flight) -> Summary {
    let (metrics, undefined_metrics) = metrics_json(&f.outcome.metrics);
    let bound = design.controller.damping_bound();
    let k_e_effective = design.controller.energy_gain();
    let mut warnings: Vec<String> = scenario.thrust_model_warning().into_iter().collect();
    if bound.is_some() {
        warnings.extend(scenario.damping_warning());
    }
    Summary {
        scenario: scenario.name().to_string(),
        scenario_hash: scenario.hash().to_string(),
        seed: scenario.seed(),
        quadctl_version: env!("CARGO_PKG_VERSION").to_string(),
        controller: f.label.clone(),
        kind: design.config.kind(),
        controller_settings: ControllerSettings::of(
            &design.config,
            k_e_effective,
            scenario.model(),
        ),
        thrust_model: scenario.model().thrust_model.name().to_string(),
        plant: scenario.plant().kind.name().to_string(),
        vehicle: VehicleOut::of(
            scenario.file().vehicle.preset,
            scenario.vehicle(),
            scenario.rigid_body(),
        ),
        status: f.outcome.status,
        status_message: f.outcome.status_message(),
        end_time: f.outcome.end_time,
        final_state: f.outcome.final_state.iter().copied().collect(),
        max_tilt_deg: f.outcome.max_tilt.to_degrees(),
        dt: scenario.sim().dt,
        rows: f.outcome.rows,
        metrics,
        undefined_metrics,
        energy_damping_bound_m: bound.filter(|b| b.is_finite()),
        warnings,
        saturated_fraction: f.outcome.rotors.map(|r| r.saturated_fraction),
        peak_rotor_speed: f.outcome.rotors.map(|r| r.peak_rotor_speed),
        thrust_to_weight: scenario
            .rigid_body()
            .map(|b| b.vehicle().thrust_to_weight()),
        rotor_energy_j: f.outcome.rotors.map(|r| r.rotor_energy_j),
        timing_file: "timing.json".to_string(),
    }
}

/// The files of one flight, in its folder `LABEL/`: the trajectory, the summary, the timing.
pub const FLIGHT_FILES: [&str; 3] = ["trajectory.csv", "summary.json", "timing.json"];

/// The scenario as flown, beside the flights' folders.
pub const SCENARIO_FILE: &str = "scenario.toml";

/// Every file `quadctl run` writes for `designs` (checked before anything is written): the
/// scenario and [`FLIGHT_FILES`] under each label.
pub fn run_files(designs: &[Design]) -> Vec<String> {
    std::iter::once(SCENARIO_FILE.to_string())
        .chain(
            designs
                .iter()
                .flat_map(|d| FLIGHT_FILES.map(|f| format!("{}/{f}", d.label))),
        )
        .collect()
}

/// Writes `LABEL/summary.json` and `LABEL/timing.json` of a flight.
pub fn write_summary(
    dir: &OutputDir,
    base: &str,
    scenario: &Scenario,
    design: &Design,
    f: &Flight,
) -> Result<(), OutputError> {
    let label = format!("{base}{}", f.label);
    dir.write(
        &format!("{label}/{}", FLIGHT_FILES[1]),
        to_json(&summary(scenario, design, f)).as_bytes(),
    )?;
    let steps = (f.outcome.end_time / scenario.sim().dt).round() as usize;
    let timing = Timing {
        wall_time_s: f.wall_time_s,
        steps,
        steps_per_second: if f.wall_time_s > 0.0 {
            steps as f64 / f.wall_time_s
        } else {
            0.0
        },
    };
    dir.write(
        &format!("{label}/{}", FLIGHT_FILES[2]),
        to_json(&timing).as_bytes(),
    )
}

/// Writes a flight held in memory: `LABEL/trajectory.csv`, `summary.json`, `timing.json`.
pub fn write_flight(
    dir: &OutputDir,
    scenario: &Scenario,
    design: &Design,
    f: &Flight,
) -> Result<(), OutputError> {
    write_flight_in(dir, "", scenario, design, f)
}

/// Writes `rel` in `dir` as a trajectory CSV with the scenario's columns, its rows from
/// `fill`, and puts it in place; an I/O error names the file.
fn write_csv<R>(
    dir: &OutputDir,
    rel: &str,
    scenario: &Scenario,
    fill: impl FnOnce(&mut crate::output::CsvPipe) -> std::io::Result<R>,
) -> Result<R, OutputError> {
    let mut file = dir.create(rel)?;
    let path = file.writer().target().display().to_string();
    let ioe = |e: std::io::Error| OutputError::Io {
        path: path.clone(),
        reason: e.to_string(),
    };
    // The rows are formatted and written on a second thread while the flight runs.
    let r =
        crate::output::pipelined_csv(file.writer(), csv_columns(scenario), fill).map_err(ioe)?;
    file.commit()?;
    Ok(r)
}

/// [`write_flight`] under the subfolder `base` of `dir` (`""` for the folder itself).
pub fn write_flight_in(
    dir: &OutputDir,
    base: &str,
    scenario: &Scenario,
    design: &Design,
    f: &Flight,
) -> Result<(), OutputError> {
    let base = if base.is_empty() {
        String::new()
    } else {
        format!("{base}/")
    };
    write_csv(
        dir,
        &format!("{base}{}/{}", f.label, FLIGHT_FILES[0]),
        scenario,
        |sink| f.samples.iter().try_for_each(|s| sink.push(s)),
    )?;
    write_summary(dir, &base, scenario, design, f)
}

/// Flies one design straight into `LABEL/trajectory.csv` (streamed: memory does not grow with
/// the run), then writes its summary and timing.
pub fn fly_to_dir(
    dir: &OutputDir,
    scenario: &Scenario,
    design: &Design,
) -> Result<Flight, OutputError> {
    let (outcome, wall_time_s) = write_csv(
        dir,
        &format!("{}/{}", design.label, FLIGHT_FILES[0]),
        scenario,
        |sink| fly_into(scenario, design, sink),
    )?;
    let f = Flight {
        label: design.label.clone(),
        outcome,
        samples: Vec::new(),
        wall_time_s,
    };
    write_summary(dir, "", scenario, design, &f)?;
    Ok(f)
}

/// An upper bound of the bytes a run of `scenario` writes per controller.
pub fn bytes_per_flight(scenario: &Scenario) -> u64 {
    let per_row = crate::output::CSV_NUMBER_BYTES * csv_columns(scenario).count() as u64;
    log_len(scenario.sim()) as u64 * per_row + 64 * 1024
}
