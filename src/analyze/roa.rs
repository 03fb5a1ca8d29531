//! The region of attraction, estimated by flying sampled initial conditions (see
//! docs/robustness.md).
//!
//! Every controller is flown from the same initial states: the hover set-point (the
//! reference at `t = 0`) tilted by an angle drawn uniformly inside each tilt shell about a
//! horizontal axis of uniformly random azimuth (so the tilt `acos(cθ cφ)` is exactly the angle
//! drawn), with a velocity, a body rate and a position offset of uniformly random direction
//! and a magnitude uniform up to the `[analysis.roa]` limits, in still air, for `duration`
//! seconds. A sample has *recovered* when its flight ends `ok` within the settle tolerances
//! (distance, tilt, speed). The tilt limit of the envelope is off for these flights (else every
//! sample past 90° would be lost at once); the singularity guard stays: a flight whose `|θ|`
//! passes it has not recovered (the design model's Euler angles are a real limit of the
//! paper's laws).
//!
//! The Lyapunov level is a separate sampled check: at `lyapunov_samples` states of the same
//! distribution shrunk by a factor log-uniform in `[10⁻³, 1]` ([`LEVEL_DECADES`]), `V` and `V̇ = ∇V · f(x, κ(x))` (the closed-loop design model in still air,
//! by a central difference of `V` along the vector field), and the largest `c` such that every
//! sampled state with `V ≤ c` has `V̇ < 0`. An estimate from samples, not a proof.

use super::AnalyzeError;
use super::fleet::{Fleet, Flight, check_scenario};
use crate::control::{Controller, Design};
use crate::metrics::Accumulator;
use crate::model::{State, Trig, euler_rate_matrix};
use crate::output::table::{Column, ColumnType, Schema, TableWriter, Value};
use crate::scenario::Scenario;
use crate::scenario::analysis::Roa;
use crate::sim::reference::Reference;
use crate::sim::{Outcome, Plant, Simulation, Status, envelope::tilt};
use crate::study::intervals::wilson95;
use crate::wind::Wind;
use nalgebra::{Matrix3, Vector3};
use rayon::prelude::*;
use serde::Serialize;
use std::collections::BTreeMap;
use std::sync::atomic::{AtomicU64, Ordering};

/// The file this analysis writes.
pub const FILE: &str = "roa.json";
/// The per-sample table it writes beside it.
pub const TABLE_FILE: &str = "roa.parquet";
/// States whose error norm `|x − x_ref|` is below this are "at the equilibrium": the `V̇ < 0`
/// check skips them (`V̇` vanishes there).
pub const EQUILIBRIUM_RADIUS: f64 = 1e-3;
/// The `V̇` check's states are the sampler's shrunk by a factor log-uniform over this many
/// decades (`10^-3` to 1), so that every scale of `V` near the equilibrium is sampled.
pub const LEVEL_DECADES: f64 = 3.0;
/// What a flight that ended `ok` outside the settle tolerances is counted as.
pub const UNSETTLED: &str = "unsettled";
/// What a recovered flight is counted as.
pub const RECOVERED: &str = "recovered";

/// The result of the analysis for every controller of a scenario.
#[derive(Debug, Clone, Serialize)]
pub struct Report {
    /// The settings the samples were drawn and judged with.
    pub settings: SettingsOut,
    /// Per controller label.
    pub controllers: BTreeMap<String, ControllerRoa>,
    /// Controller labels in the scenario's order.
    #[serde(skip)]
    pub order: Vec<String>,
    /// Every flown sample (for [`TABLE_FILE`] and the heat maps).
    #[serde(skip)]
    pub samples: Vec<SampleRow>,
}

/// The settings, as written to `roa.json`.
#[derive(Debug, Clone, Serialize)]
pub struct SettingsOut {
    /// Shell width (deg).
    pub shell_width_deg: f64,
    /// Largest tilt (deg).
    pub max_tilt_deg: f64,
    /// Flights per shell and controller.
    pub samples_per_shell: u64,
    /// Largest initial speed (m/s).
    pub max_speed: f64,
    /// Largest initial body rate (deg/s).
    pub max_body_rate_dps: f64,
    /// Largest initial position offset (m).
    pub max_position_offset: f64,
    /// Flight duration (s).
    pub duration: f64,
    /// Settle tolerances: distance (m), tilt (deg), speed (m/s).
    pub settle_position: f64,
    /// Settle tilt (deg).
    pub settle_tilt_deg: f64,
    /// Settle speed (m/s).
    pub settle_speed: f64,
    /// The sampler's seed.
    pub seed: u64,
    /// The equilibrium (the reference at `t = 0`): `[x, y, z, ψ]` (m, m, m, rad).
    pub set_point: [f64; 4],
    /// The singularity guard of the flights (deg).
    pub singularity_guard_deg: f64,
}

/// One controller's region of attraction.
#[derive(Debug, Clone, Serialize)]
pub struct ControllerRoa {
    /// The controller kind.
    pub kind: String,
    /// The largest sampled tilt below the smallest tilt from which a sample did not recover
    /// (deg); `None` when the smallest sampled tilt already failed.
    pub max_recovered_tilt_deg: Option<f64>,
    /// Survival per tilt shell.
    pub shells: Vec<Shell>,
    /// The sampled Lyapunov level; `None` for a controller without a Lyapunov function.
    pub lyapunov_level: Option<LyapunovLevel>,
}

/// One shell of a sampled radius (tilt in deg for the quadrotor).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Shell {
    /// `[lo, hi]` of the shell.
    pub tilt_deg: [f64; 2],
    /// Samples in it.
    pub samples: u64,
    /// Samples that recovered.
    pub survived: u64,
    /// Wilson's 95 % interval of the survival fraction.
    pub wilson95: Option<[f64; 2]>,
    /// How the samples ended: `recovered`, `unsettled` or a status name, with counts.
    pub ended: BTreeMap<String, u64>,
}

/// One sample for [`shells`] and [`largest_recovered`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Judged {
    /// Its radius (tilt in deg).
    pub radius: f64,
    /// Whether it recovered.
    pub recovered: bool,
    /// How it ended (see [`Shell::ended`]).
    pub ended: &'static str,
    /// The shell it was drawn in (`None`: the one its radius falls in).
    pub shell: Option<usize>,
}

/// Degrees of `rad` to 12 significant digits (15° stays 15, not 14.999999999999998).
pub fn degrees(rad: f64) -> f64 {
    let d = rad.to_degrees();
    if d == 0.0 || !d.is_finite() {
        return d;
    }
    let scale = 10f64.powi(11 - d.abs().log10().floor() as i32);
    (d * scale).round() / scale
}

/// The sampled Lyapunov level of one controller.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LyapunovLevel {
    /// The largest sampled `V` below the smallest `V` of a counterexample (every sampled state
    /// with `V ≤ c` has `V̇ < 0`); `None` when the smallest sampled `V` is a counterexample.
    pub c: Option<f64>,
    /// Sampled states with `V ≤ c`, away from the equilibrium (the evidence for `c`).
    pub samples: u64,
    /// All sampled states checked.
    pub checked: u64,
    /// The counterexample of smallest `V`, or `None` when every sampled state decreases.
    pub counterexample: Option<Counterexample>,
}

/// A sampled state where `V` does not decrease.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Counterexample {
    /// `V` there.
    pub v: f64,
    /// `V̇` there (`None` where it could not be evaluated).
    pub v_dot: Option<f64>,
    /// Why: `v-dot-not-negative`, `singularity` (past the guard), `law-failed`.
    pub reason: &'static str,
    /// The state `[x, y, z, ψ, θ, φ, ẋ, ẏ, ż, ψ̇, θ̇, φ̇]` (m, rad, m/s, rad/s).
    pub state: [f64; 12],
}

/// One state of the `V̇` check for [`lyapunov_level`].
#[derive(Debug, Clone, PartialEq)]
pub struct LevelPoint {
    /// `V`.
    pub v: f64,
    /// `V̇`, or why it could not be evaluated.
    pub v_dot: Result<f64, &'static str>,
    /// At the equilibrium (skipped).
    pub at_equilibrium: bool,
    /// The state.
    pub state: [f64; 12],
}

/// One flown sample (a row of [`TABLE_FILE`]).
#[derive(Debug, Clone, PartialEq)]
pub struct SampleRow {
    /// Controller label.
    pub controller: String,
    /// Shell index.
    pub shell: u64,
    /// Initial tilt (deg).
    pub tilt_deg: f64,
    /// Azimuth of the tilt axis (deg).
    pub axis_azimuth_deg: f64,
    /// The initial state.
    pub x0: State,
    /// Initial body rates (rad/s).
    pub body_rate: [f64; 3],
    /// `V` at the initial state.
    pub v0: Option<f64>,
    /// How it ended (see [`Shell::ended`]).
    pub ended: &'static str,
    /// Whether it recovered.
    pub recovered: bool,
    /// End time (s).
    pub end_time: f64,
    /// Final distance from the set-point (m).
    pub final_distance: f64,
    /// Final tilt (deg).
    pub final_tilt_deg: f64,
    /// Final speed (m/s).
    pub final_speed: f64,
}

/// The shells of width `width` from 0 up to `max` (the last may be narrower), with the samples
/// counted in them (a sample on an inner edge counts in the outer shell; `max` itself in the
/// last).
pub fn shells(samples: &[Judged], width: f64, max: f64) -> Vec<Shell> {
    let n = ((max / width - 1e-9).ceil() as usize).max(1);
    let mut out: Vec<Shell> = (0..n)
        .map(|i| Shell {
            tilt_deg: [i as f64 * width, ((i + 1) as f64 * width).min(max)],
            samples: 0,
            survived: 0,
            wilson95: None,
            ended: BTreeMap::new(),
        })
        .collect();
    for s in samples {
        let i = s
            .shell
            .unwrap_or((s.radius / width).floor().max(0.0) as usize)
            .min(n - 1);
        let sh = &mut out[i];
        sh.samples += 1;
        sh.survived += u64::from(s.recovered);
        *sh.ended.entry(s.ended.to_string()).or_default() += 1;
    }
    for sh in &mut out {
        sh.wilson95 = wilson95(sh.survived, sh.samples);
    }
    out
}

/// The largest sampled radius below the smallest radius of a sample that did not recover (the
/// largest radius of all when every sample recovered); `None` when the smallest sample failed
/// or there are none.
pub fn largest_recovered(samples: &[Judged]) -> Option<f64> {
    let first_fail = samples
        .iter()
        .filter(|s| !s.recovered)
        .map(|s| s.radius)
        .fold(f64::INFINITY, f64::min);
    samples
        .iter()
        .filter(|s| s.recovered && s.radius < first_fail)
        .map(|s| s.radius)
        .fold(None, |m: Option<f64>, r| Some(m.map_or(r, |m| m.max(r))))
}

/// The largest level `c` such that every point with `V ≤ c` away from the equilibrium has
/// `V̇ < 0` (see [`LyapunovLevel`]).
pub fn lyapunov_level(points: &[LevelPoint]) -> LyapunovLevel {
    let away: Vec<&LevelPoint> = points.iter().filter(|p| !p.at_equilibrium).collect();
    let bad = away
        .iter()
        .filter(|p| !matches!(p.v_dot, Ok(d) if d < 0.0))
        .min_by(|a, b| a.v.total_cmp(&b.v));
    let limit = bad.map_or(f64::INFINITY, |p| p.v);
    let below: Vec<f64> = away.iter().map(|p| p.v).filter(|v| *v < limit).collect();
    let c = below
        .iter()
        .copied()
        .fold(None, |m: Option<f64>, v| Some(m.map_or(v, |m| m.max(v))));
    LyapunovLevel {
        c,
        samples: below.len() as u64,
        checked: points.len() as u64,
        counterexample: bad.map(|p| Counterexample {
            v: p.v,
            v_dot: p.v_dot.ok(),
            reason: match p.v_dot {
                Ok(_) => "v-dot-not-negative",
                Err(why) => why,
            },
            state: p.state,
        }),
    }
}

/// `V̇ = ∇V · f(x, κ(x))` of `controller` at `x` on `plant` (time 0), by a central difference of
/// `V` along the closed-loop vector field; `Ok(None)` for a controller without a Lyapunov
/// function, `Err` when the law or the model cannot be evaluated at `x`.
pub fn v_dot(
    controller: &dyn Controller,
    plant: &Plant<'_>,
    x: &State,
    x_ref: &State,
) -> Result<Option<f64>, &'static str> {
    if controller.lyapunov(x, x_ref).is_none() {
        return Ok(None);
    }
    let u = controller.control(x, x_ref).map_err(|_| "law-failed")?;
    let f = plant.derivative(0.0, x, &u).map_err(|_| "law-failed")?;
    let h = 1e-6 / f.norm().max(1.0);
    let vp = controller.lyapunov(&(x + f * h), x_ref);
    let vm = controller.lyapunov(&(x - f * h), x_ref);
    match (vp, vm) {
        (Some(p), Some(m)) if (p - m).is_finite() => Ok(Some((p - m) / (2.0 * h))),
        _ => Err("law-failed"),
    }
}

/// A unit vector of uniformly random direction.
fn direction(rng: &mut crate::rng::Rng) -> Vector3<f64> {
    loop {
        let v = Vector3::new(rng.normal(), rng.normal(), rng.normal());
        let n = v.norm();
        if n > 1e-12 {
            return v / n;
        }
    }
}

/// The rotation by `angle` about the unit `axis` (Rodrigues).
fn rotation(axis: &Vector3<f64>, angle: f64) -> Matrix3<f64> {
    let k = axis.cross_matrix();
    Matrix3::identity() + k * angle.sin() + k * k * (1.0 - angle.cos())
}

/// The initial state of a sample: the set-point `set_point` (`[x, y, z, ψ]`) tilted by `tilt`
/// (rad) about the horizontal axis of azimuth `axis_azimuth` (rad), with velocity `v`, body
/// rates `w` (rad/s) and position offset `dp`. The Euler angles are those of `Rz(ψ) Ry(θ) Rx(φ)
/// = Rot(axis, tilt) Rz(ψ_ref)`; the Euler rates are `W(η)⁻¹ ω` (zero where `W` is singular,
/// at `|θ| = 90°`, past the guard).
pub fn initial_state(
    set_point: [f64; 4],
    tilt: f64,
    axis_azimuth: f64,
    v: Vector3<f64>,
    w: Vector3<f64>,
    dp: Vector3<f64>,
) -> State {
    let axis = Vector3::new(axis_azimuth.cos(), axis_azimuth.sin(), 0.0);
    let r = rotation(&axis, tilt) * rotation(&Vector3::z(), set_point[3]);
    let theta = (-r[(2, 0)]).clamp(-1.0, 1.0).asin();
    let (psi, phi) = if theta.cos() > 1e-12 {
        (r[(1, 0)].atan2(r[(0, 0)]), r[(2, 1)].atan2(r[(2, 2)]))
    } else {
        // Gimbal lock: ψ and φ are one angle; put it all on ψ.
        ((-r[(0, 1)]).atan2(r[(1, 1)]), 0.0)
    };
    let mut x = State::zeros();
    for i in 0..3 {
        x[i] = set_point[i] + dp[i];
        x[6 + i] = v[i];
    }
    x[3] = psi;
    x[4] = theta;
    x[5] = phi;
    let rates = euler_rate_matrix(&Trig::new(psi, theta, phi))
        .try_inverse()
        .map(|m| m * w)
        .unwrap_or_else(Vector3::zeros);
    for i in 0..3 {
        x[9 + i] = rates[i];
    }
    x
}

/// One drawn initial condition.
#[derive(Debug, Clone, Copy)]
struct Drawn {
    shell: u64,
    tilt: f64,
    axis_azimuth: f64,
    x0: State,
    w: Vector3<f64>,
}

/// Draws a sample with tilt uniform in `[lo, hi]`.
fn draw(
    s: &Roa,
    set_point: [f64; 4],
    shell: u64,
    lo: f64,
    hi: f64,
    rng: &mut crate::rng::Rng,
) -> Drawn {
    let tilt = lo + (hi - lo) * rng.uniform();
    let axis_azimuth = 2.0 * std::f64::consts::PI * rng.uniform();
    let v = direction(rng) * (s.max_speed * rng.uniform());
    let w = direction(rng) * (s.max_body_rate * rng.uniform());
    let dp = direction(rng) * (s.max_position_offset * rng.uniform());
    Drawn {
        shell,
        tilt,
        axis_azimuth,
        x0: initial_state(set_point, tilt, axis_azimuth, v, w, dp),
        w,
    }
}

/// The shells' edges (rad): `(index, lo, hi)`.
fn shell_edges(s: &Roa) -> Vec<(u64, f64, f64)> {
    (0..s.shells())
        .map(|i| {
            let lo = i as f64 * s.shell_width;
            (i, lo, (lo + s.shell_width).min(s.max_tilt))
        })
        .collect()
}

/// How a flight ended against the settle criterion.
fn judge(o: &Outcome, s: &Roa, set_point: [f64; 4]) -> (&'static str, bool) {
    if !matches!(o.status, Status::Ok) {
        return (o.status.name(), false);
    }
    let x = &o.final_state;
    let d = (Vector3::new(x[0], x[1], x[2])
        - Vector3::new(set_point[0], set_point[1], set_point[2]))
    .norm();
    let v = Vector3::new(x[6], x[7], x[8]).norm();
    if d <= s.settle_position && tilt(x) <= s.settle_tilt && v <= s.settle_speed {
        (RECOVERED, true)
    } else {
        (UNSETTLED, false)
    }
}

/// The numerics of the sampled flights: the scenario's, for `duration`, without the tilt limit
/// and without logging.
pub fn flight_config(scenario: &Scenario, duration: f64) -> Result<Simulation, AnalyzeError> {
    let mut cfg = *scenario.sim();
    let steps = (duration / cfg.dt).round();
    if !(1.0..=1e9).contains(&steps) {
        return Err(AnalyzeError::Unsupported(format!(
            "[analysis.roa] duration = {duration} s is not 1 to 1e9 steps of dt = {} s",
            cfg.dt
        )));
    }
    cfg.steps = steps as usize;
    cfg.log_stride = cfg.steps;
    cfg.envelope.max_tilt = None;
    Ok(cfg)
}

/// Runs the analysis on every controller of `scenario`, calling `progress(done, total)` as
/// flights end ([`super::no_progress`] for none).
pub fn analyze(
    scenario: &Scenario,
    progress: &(dyn Fn(u64, u64) + Sync),
) -> Result<Report, AnalyzeError> {
    check_scenario(scenario, "the region of attraction")?;
    let s = &scenario.analysis().roa;
    let seed = s.seed.unwrap_or(scenario.seed());
    let r0 = scenario.reference().state(0.0);
    let set_point = [r0[0], r0[1], r0[2], r0[3]];
    let reference = Reference::hover(set_point[0], set_point[1], set_point[2], set_point[3]);
    let x_ref = reference.state(0.0);
    let cfg = flight_config(scenario, s.duration)?;
    let still = Wind::None;
    let designs = scenario.designs();
    let total = s.samples().saturating_mul(designs.len() as u64);
    let done = AtomicU64::new(0);
    let tick = |n: u64| progress(done.fetch_add(n, Ordering::Relaxed) + n, total);

    // The same initial conditions for every controller (common random numbers).
    let mut rng = crate::rng::Rng::new(seed);
    let mut drawn = Vec::new();
    for (i, lo, hi) in shell_edges(s) {
        for _ in 0..s.samples_per_shell {
            drawn.push(draw(s, set_point, i, lo, hi, &mut rng));
        }
    }
    let mut rng = crate::rng::Rng::new(seed ^ 0x5eed_1a9a_0b0f_f00d);
    let level_states: Vec<State> = (0..s.lyapunov_samples)
        .map(|_| {
            let scale = 10f64.powf(-LEVEL_DECADES * rng.uniform());
            let shrunk = Roa {
                max_speed: scale * s.max_speed,
                max_body_rate: scale * s.max_body_rate,
                max_position_offset: scale * s.max_position_offset,
                ..s.clone()
            };
            draw(&shrunk, set_point, 0, 0.0, scale * s.max_tilt, &mut rng).x0
        })
        .collect();

    let mut controllers = BTreeMap::new();
    let mut order = Vec::new();
    let mut samples = Vec::new();
    for design in designs {
        let (rows, roa) = one_controller(
            scenario,
            design,
            s,
            set_point,
            &reference,
            &x_ref,
            &cfg,
            &still,
            &drawn,
            &level_states,
            &tick,
        );
        samples.extend(rows);
        order.push(design.label.clone());
        controllers.insert(design.label.clone(), roa);
    }
    Ok(Report {
        settings: SettingsOut {
            shell_width_deg: degrees(s.shell_width),
            max_tilt_deg: degrees(s.max_tilt),
            samples_per_shell: s.samples_per_shell,
            max_speed: s.max_speed,
            max_body_rate_dps: degrees(s.max_body_rate),
            max_position_offset: s.max_position_offset,
            duration: cfg.steps as f64 * cfg.dt,
            settle_position: s.settle_position,
            settle_tilt_deg: degrees(s.settle_tilt),
            settle_speed: s.settle_speed,
            seed,
            set_point,
            singularity_guard_deg: degrees(cfg.singularity_guard),
        },
        controllers,
        order,
        samples,
    })
}

#[allow(clippy::too_many_arguments)]
fn one_controller(
    scenario: &Scenario,
    design: &Design,
    s: &Roa,
    set_point: [f64; 4],
    reference: &Reference,
    x_ref: &State,
    cfg: &Simulation,
    still: &Wind,
    drawn: &[Drawn],
    level_states: &[State],
    tick: &(dyn Fn(u64) + Sync),
) -> (Vec<SampleRow>, ControllerRoa) {
    let model = scenario.model();
    let c = design.controller.as_ref();
    let fleet = Fleet {
        model,
        aero: scenario.aero(),
        controller: c,
        reference,
        cfg,
    };
    let acc = Accumulator::new(&scenario.cost_weights(), &model.hover_input(), None);
    let flights = drawn
        .iter()
        .map(|d| Flight {
            wind: still,
            x0: d.x0,
            acc: acc.clone(),
        })
        .collect();
    let outcomes = fleet.fly(flights, tick);
    let mut rows = Vec::with_capacity(drawn.len());
    let mut judged = Vec::with_capacity(drawn.len());
    for (d, o) in drawn.iter().zip(&outcomes) {
        let (ended, recovered) = judge(o, s, set_point);
        let x = &o.final_state;
        let tilt_deg = d.tilt.to_degrees();
        judged.push(Judged {
            radius: tilt_deg,
            recovered,
            ended,
            shell: Some(d.shell as usize),
        });
        rows.push(SampleRow {
            controller: design.label.clone(),
            shell: d.shell,
            tilt_deg,
            axis_azimuth_deg: d.axis_azimuth.to_degrees(),
            x0: d.x0,
            body_rate: [d.w[0], d.w[1], d.w[2]],
            v0: c.lyapunov(&d.x0, x_ref),
            ended,
            recovered,
            end_time: o.end_time,
            final_distance: (Vector3::new(x[0], x[1], x[2])
                - Vector3::new(set_point[0], set_point[1], set_point[2]))
            .norm(),
            final_tilt_deg: tilt(x).to_degrees(),
            final_speed: Vector3::new(x[6], x[7], x[8]).norm(),
        });
    }
    let width = degrees(s.shell_width);
    let roa = ControllerRoa {
        kind: design.config.kind().name().to_string(),
        max_recovered_tilt_deg: largest_recovered(&judged),
        shells: shells(&judged, width, degrees(s.max_tilt)),
        lyapunov_level: level_of(scenario, c, x_ref, cfg.singularity_guard, level_states),
    };
    (rows, roa)
}

/// The sampled Lyapunov level of `c` (`None` without a Lyapunov function).
fn level_of(
    scenario: &Scenario,
    c: &dyn Controller,
    x_ref: &State,
    guard: f64,
    states: &[State],
) -> Option<LyapunovLevel> {
    c.lyapunov(x_ref, x_ref)?;
    let plant = Plant {
        model: scenario.model(),
        wind: &Wind::None,
        aero: scenario.aero(),
    };
    let points: Vec<LevelPoint> = states
        .par_iter()
        .filter_map(|x| {
            let v = c.lyapunov(x, x_ref)?;
            let mut e = x - x_ref;
            e[3] = crate::control::wrap_angle(e[3]);
            let v_dot = if x[4].abs() > guard {
                Err("singularity")
            } else {
                v_dot(c, &plant, x, x_ref).and_then(|d| d.ok_or("law-failed"))
            };
            Some(LevelPoint {
                v,
                v_dot,
                at_equilibrium: e.norm() < EQUILIBRIUM_RADIUS,
                state: (*x).into(),
            })
        })
        .collect();
    Some(lyapunov_level(&points))
}

/// The columns of [`TABLE_FILE`].
pub const COLUMNS: [(&str, ColumnType); 24] = [
    ("controller", ColumnType::Utf8),
    ("shell", ColumnType::U64),
    ("tilt_deg", ColumnType::F64),
    ("axis_azimuth_deg", ColumnType::F64),
    ("x", ColumnType::F64),
    ("y", ColumnType::F64),
    ("z", ColumnType::F64),
    ("psi_deg", ColumnType::F64),
    ("theta_deg", ColumnType::F64),
    ("phi_deg", ColumnType::F64),
    ("xd", ColumnType::F64),
    ("yd", ColumnType::F64),
    ("zd", ColumnType::F64),
    ("wx_dps", ColumnType::F64),
    ("wy_dps", ColumnType::F64),
    ("wz_dps", ColumnType::F64),
    ("v0", ColumnType::NullableF64),
    ("ended", ColumnType::Utf8),
    ("recovered", ColumnType::U64),
    ("end_time", ColumnType::F64),
    ("final_distance", ColumnType::F64),
    ("final_tilt_deg", ColumnType::F64),
    ("final_speed", ColumnType::F64),
    ("seed", ColumnType::U64),
];

impl Report {
    /// The JSON written to [`FILE`].
    /// The file's layout: one object per controller label, in the scenario's order, each with
    /// its results and the `settings` it was judged by.
    pub fn to_json(&self) -> serde_json::Result<String> {
        #[derive(serde::Serialize)]
        struct Shared<'a> {
            settings: &'a SettingsOut,
        }
        super::by_label_json(
            &self.order,
            &self.controllers,
            &Shared {
                settings: &self.settings,
            },
        )
    }

    /// Writes every sample to the Parquet file `path` ([`COLUMNS`]).
    pub fn write_table(&self, path: &std::path::Path) -> Result<u64, String> {
        let schema = Schema::new(COLUMNS.iter().map(|(n, k)| Column::new(*n, *k)).collect())
            .map_err(|e| e.to_string())?;
        let mut w = TableWriter::create(
            schema,
            None,
            Some(path),
            TableWriter::DEFAULT_ROW_GROUP_ROWS,
        )
        .map_err(|e| e.to_string())?;
        for r in &self.samples {
            let x = &r.x0;
            let deg = f64::to_degrees;
            let row = [
                Value::Utf8(&r.controller),
                Value::U64(r.shell),
                Value::F64(r.tilt_deg),
                Value::F64(r.axis_azimuth_deg),
                Value::F64(x[0]),
                Value::F64(x[1]),
                Value::F64(x[2]),
                Value::F64(deg(x[3])),
                Value::F64(deg(x[4])),
                Value::F64(deg(x[5])),
                Value::F64(x[6]),
                Value::F64(x[7]),
                Value::F64(x[8]),
                Value::F64(deg(r.body_rate[0])),
                Value::F64(deg(r.body_rate[1])),
                Value::F64(deg(r.body_rate[2])),
                r.v0.map_or(Value::Null, Value::F64),
                Value::Utf8(r.ended),
                Value::U64(u64::from(r.recovered)),
                Value::F64(r.end_time),
                Value::F64(r.final_distance),
                Value::F64(r.final_tilt_deg),
                Value::F64(r.final_speed),
                Value::U64(self.settings.seed),
            ];
            w.push(&row).map_err(|e| e.to_string())?;
        }
        w.finish().map_err(|e| e.to_string())
    }

    /// The report page's section for this analysis.
    pub fn html_section(&self) -> String {
        super::page::roa_section(self)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_tilt_drawn_is_the_tilt_flown() {
        let mut rng = crate::rng::Rng::new(7);
        for _ in 0..2000 {
            let a = std::f64::consts::PI * rng.uniform();
            let b = 2.0 * std::f64::consts::PI * rng.uniform();
            let x = initial_state(
                [1.0, 2.0, 3.0, 0.4],
                a,
                b,
                Vector3::zeros(),
                Vector3::zeros(),
                Vector3::zeros(),
            );
            assert!((tilt(&x) - a).abs() < 1e-9, "{a} {b}: {}", tilt(&x));
        }
        // No tilt keeps the reference heading.
        let x = initial_state(
            [0.0; 4],
            0.0,
            1.0,
            Vector3::zeros(),
            Vector3::zeros(),
            Vector3::zeros(),
        );
        assert!(x.iter().all(|v| v.abs() < 1e-15));
    }

    #[test]
    fn body_rates_map_back() {
        let w = Vector3::new(0.3, -0.2, 0.5);
        let x = initial_state([0.0; 4], 0.7, 0.3, Vector3::zeros(), w, Vector3::zeros());
        let back =
            euler_rate_matrix(&Trig::new(x[3], x[4], x[5])) * Vector3::new(x[9], x[10], x[11]);
        assert!((back - w).norm() < 1e-12);
    }

    #[test]
    fn degrees_read_as_written() {
        assert_eq!(degrees(15f64.to_radians()), 15.0);
        assert_eq!(degrees(std::f64::consts::PI), 180.0);
        assert_eq!(degrees(60f64.to_radians()), 60.0);
        assert_eq!(degrees(0.0), 0.0);
    }

    #[test]
    fn level_stops_below_the_first_counterexample() {
        let p = |v: f64, d: f64| LevelPoint {
            v,
            v_dot: Ok(d),
            at_equilibrium: false,
            state: [0.0; 12],
        };
        let l = lyapunov_level(&[p(1.0, -1.0), p(3.0, 0.5), p(2.0, -1.0), p(4.0, -1.0)]);
        assert_eq!(l.c, Some(2.0));
        assert_eq!(l.samples, 2);
        assert_eq!(l.counterexample.as_ref().map(|c| c.v), Some(3.0));
        let l = lyapunov_level(&[p(1.0, -1.0), p(4.0, -1.0)]);
        assert_eq!((l.c, l.counterexample), (Some(4.0), None));
    }
}
