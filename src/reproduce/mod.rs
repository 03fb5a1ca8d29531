//! `quadctl reproduce`: both experiments of the paper with every controller they compare,
//! a `K_E` sweep, the figures, the claims checked, and a self-contained HTML report.

pub mod claim4;
pub mod claims;
pub mod findings;
pub mod html;

use crate::control::design_lqr;
use crate::control::{ControllerConfig, ControllerKind, Design};
use crate::metrics::Metrics;
use crate::output::{OutputDir, OutputError, to_json};
use crate::paper::printed as paper;
use crate::report::data::Table;
use crate::report::figures::{self, Run};
use crate::report::plots::{self, Content, Figure, MinSpan, PALETTE, Panel, Series};
use crate::runner::{self, Flight};
use crate::scenario::{Scenario, ScenarioError};
use claims::{Claim, ClaimInputs};
use rayon::prelude::*;
use serde::Serialize;
use std::path::PathBuf;
use std::time::Instant;

/// The shipped case 1 scenario text.
pub const CASE1_TOML: &str = include_str!("../../scenarios/paper-case1-inspection.toml");
/// The shipped case 2 scenario text.
pub const CASE2_TOML: &str = include_str!("../../scenarios/paper-case2-wind-gust.toml");

/// The default `K_E` sweep: 0 (= LQR at level attitude) to 30, a dozen values.
pub const DEFAULT_SWEEP: [f64; 12] = [
    0.0, 0.5, 1.0, 2.0, 3.0, 5.0, 7.5, 10.0, 15.0, 20.0, 25.0, 30.0,
];

/// The most `K_E` values a reproduction sweeps.
pub const MAX_SWEEP: usize = 200;

/// Settings of a reproduction.
#[derive(Debug, Clone)]
pub struct Options {
    /// Output folder.
    pub out: PathBuf,
    /// Truncate every run at this time (s), for a quick look or tests.
    pub duration: Option<f64>,
    /// `K_E` values of the sweep.
    pub sweep: Vec<f64>,
    /// Print progress to stderr.
    pub progress: bool,
    /// Write into a non-empty folder that holds no earlier quadctl result.
    pub force: bool,
    /// Overrides applied to both paper scenarios before validation.
    pub overrides: Vec<crate::scenario::Override>,
}

/// Why a reproduction failed.
#[derive(Debug, thiserror::Error)]
pub enum ReproduceError {
    /// A shipped scenario is invalid (a bug).
    #[error("shipped scenario {name}: {error}")]
    Scenario {
        /// Which.
        name: &'static str,
        /// What.
        error: ScenarioError,
    },
    /// A controller could not be designed.
    #[error("controller design failed: {0}")]
    Design(#[from] crate::control::DesignError),
    /// A figure could not be drawn.
    #[error(transparent)]
    Plot(#[from] plots::PlotError),
    /// A file could not be written.
    #[error(transparent)]
    Write(#[from] OutputError),
    /// An option is out of range.
    #[error("{0}")]
    Option(String),
}

/// One case: its scenario and flights.
pub struct Case {
    /// `case1` or `case2`.
    pub id: &'static str,
    /// The scenario.
    pub scenario: Scenario,
    /// Its designed controllers, in the scenario's order.
    pub designs: Vec<Design>,
    /// Flights of its controllers, in the same order.
    pub flights: Vec<Flight>,
    /// The `K_E` sweep of the energy-based controller.
    pub sweep: Vec<SweepPoint>,
}

/// One point of the `K_E` sweep.
#[derive(Debug, Clone, Serialize)]
pub struct SweepPoint {
    /// The energy gain.
    pub k_e: f64,
    /// Cost `J`.
    pub cost_j: f64,
    /// Peak `max(|θ|, |φ|)` (deg).
    pub peak_angle_deg: f64,
    /// Peak `|u − m g|` (N).
    pub peak_thrust_deviation: f64,
    /// Peak `|τ|` over the axes (N·m).
    pub peak_torque: f64,
    /// RMS position error (m).
    pub rms_position_error: f64,
    /// Status.
    pub status: String,
    /// Whether the run ended before its final time.
    pub ended_early: bool,
}

/// What a reproduction produced.
pub struct Reproduction {
    /// The two cases.
    pub cases: Vec<Case>,
    /// The claims table.
    pub claims: Vec<Claim>,
    /// Figure file stems with captions.
    pub figures: Vec<(String, String)>,
    /// Wall time (s).
    pub wall_time_s: f64,
}

fn load(
    name: &'static str,
    text: &str,
    duration: Option<f64>,
    overrides: &[crate::scenario::Override],
) -> Result<Scenario, ReproduceError> {
    let s = crate::scenario::load::from_text(text, overrides)
        .map_err(|error| ReproduceError::Scenario { name, error })?;
    match duration {
        // Shorten only: a duration beyond the run's own leaves it as it is.
        Some(d) if d < s.duration() => {
            let steps = ((d / s.sim().dt).round() as usize).max(1);
            s.with_duration(steps as f64 * s.sim().dt)
                .map_err(|error| ReproduceError::Scenario { name, error })
        }
        _ => Ok(s),
    }
}

fn progress(on: bool, msg: &str) {
    if on {
        eprintln!("quadctl reproduce: {msg}");
    }
}

pub(crate) fn peak_torque(m: &Metrics) -> f64 {
    m.max_abs_torque
        .psi
        .max(m.max_abs_torque.theta)
        .max(m.max_abs_torque.phi)
}

/// Runs everything and writes `opts.out`.
pub fn reproduce(opts: &Options) -> Result<Reproduction, ReproduceError> {
    if let Some(d) = opts.duration
        && !(d.is_finite() && d > 0.0)
    {
        return Err(ReproduceError::Option(format!(
            "--duration {d}: must be a positive number of seconds"
        )));
    }
    if opts.sweep.iter().any(|k| !(k.is_finite() && *k >= 0.0)) {
        return Err(ReproduceError::Option(
            "--sweep values must be finite and >= 0".into(),
        ));
    }
    if opts.sweep.len() > MAX_SWEEP {
        return Err(ReproduceError::Option(format!(
            "--sweep has {} values; at most {MAX_SWEEP} (for larger studies use `quadctl sweep`)",
            opts.sweep.len()
        )));
    }
    let start = Instant::now();
    let dir = OutputDir::open(
        &opts.out,
        crate::output::folder::Writer::Reproduce,
        opts.force,
        &[],
    )?;
    let s1 = load(
        "paper-case1-inspection",
        CASE1_TOML,
        opts.duration,
        &opts.overrides,
    )?;
    // Beyond the paper: LQR on the same weights flies case 1 too, to separate the effect of the
    // energy term from that of the baseline's gains.
    let s1 = if s1
        .controllers()
        .iter()
        .any(|c| c.kind() == ControllerKind::Lqr)
    {
        s1
    } else {
        s1.with_controller(ControllerKind::Lqr.default_config())
            .map_err(|error| ReproduceError::Scenario {
                name: "paper-case1-inspection",
                error,
            })?
    };
    let s2 = load(
        "paper-case2-wind-gust",
        CASE2_TOML,
        opts.duration,
        &opts.overrides,
    )?;
    // Shortened when a run is shorter than its scenario file says (250 s for both).
    let truncated = [(&s1, CASE1_TOML), (&s2, CASE2_TOML)]
        .iter()
        .any(|(s, text)| {
            Scenario::from_toml(text).is_ok_and(|full| s.duration() < full.duration())
        });
    progress(opts.progress, "flying both cases and the K_E sweep");
    // One job list: every controller of both cases, and the sweep; run in parallel, results
    // keyed by index so they do not depend on scheduling.
    let scenarios = [&s1, &s2];
    let mut jobs: Vec<(usize, Design)> = Vec::new();
    for (ci, s) in scenarios.iter().enumerate() {
        for d in s.designs() {
            jobs.push((ci, d.clone()));
        }
    }
    let n_main = jobs.len();
    for (ci, s) in scenarios.iter().enumerate() {
        for &k_e in &opts.sweep {
            let c = ControllerConfig::energy(k_e).labelled(format!("energy-k_e-{k_e}"));
            jobs.push((ci, c.design(s.model(), s.weights())?));
        }
    }
    // The paper's flights keep their logs (figures, CSV); sweep points keep metrics only.
    let flights: Vec<Flight> = jobs
        .par_iter()
        .enumerate()
        .map(|(i, (ci, d))| {
            if i < n_main {
                runner::fly(scenarios[*ci], d)
            } else {
                runner::fly_metrics(scenarios[*ci], d)
            }
        })
        .collect();
    let mut cases = Vec::new();
    for (ci, (id, s)) in [("case1", s1), ("case2", s2)].into_iter().enumerate() {
        let main: Vec<(Design, Flight)> = jobs[..n_main]
            .iter()
            .zip(&flights[..n_main])
            .filter(|(j, _)| j.0 == ci)
            .map(|(j, f)| (j.1.clone(), f.clone()))
            .collect();
        let sweep = jobs[n_main..]
            .iter()
            .zip(&flights[n_main..])
            .filter(|(j, _)| j.0 == ci)
            .map(|(j, f)| {
                let m = &f.outcome.metrics;
                SweepPoint {
                    k_e: j.1.controller.energy_gain().unwrap_or(f64::NAN),
                    cost_j: m.cost_j,
                    peak_angle_deg: m.max_abs_angle_deg.theta.max(m.max_abs_angle_deg.phi),
                    peak_thrust_deviation: m.max_abs_thrust_deviation,
                    peak_torque: peak_torque(m),
                    rms_position_error: m.rms_position_error,
                    status: f.outcome.status_message(),
                    ended_early: !f.outcome.status.is_ok(),
                }
            })
            .collect();
        let (designs, flights): (Vec<Design>, Vec<Flight>) = main.into_iter().unzip();
        cases.push(Case {
            id,
            scenario: s,
            designs,
            flights,
            sweep,
        });
    }
    progress(opts.progress, "writing trajectories");
    for c in &cases {
        dir.write(
            &format!("{}/scenario.toml", c.id),
            c.scenario.to_toml().as_bytes(),
        )?;
    }
    cases.par_iter().try_for_each(|c| {
        c.designs
            .par_iter()
            .zip(&c.flights)
            .try_for_each(|(d, f)| runner::write_flight_in(&dir, c.id, &c.scenario, d, f))
    })?;

    // The P comparison on the case 1 design.
    let design = design_lqr(cases[0].scenario.model(), &cases[0].scenario.cost_weights())?;
    let comparison = paper::compare_p(&design.p);
    let claims = claims::evaluate(&claim_inputs(&cases, &comparison));
    let mut found = findings::findings(&cases);
    // The claim-4 study: is there any gust, K_E or thrust model where the claim holds?
    progress(opts.progress, "flying the claim-4 study");
    let claim4 = match claim4::claim4_small(&cases[1].scenario, None) {
        Ok(c) => {
            found.push(findings::Finding {
                title: "Claim 4 over gust peak, direction, K_E and thrust model".into(),
                text: c.verdict.clone(),
            });
            Some(c)
        }
        Err(e) => {
            found.push(findings::Finding {
                title: "Claim 4 study not flown".into(),
                text: e.to_string(),
            });
            None
        }
    };

    progress(opts.progress, "drawing figures");
    let figs = figures(&cases);
    let rendered = crate::report::write_figures::<ReproduceError>(&dir, &figs)?;

    progress(opts.progress, "writing the report");
    let metrics = MetricsFile {
        quadctl_version: env!("CARGO_PKG_VERSION"),
        cases: cases
            .iter()
            .map(|c| CaseMetrics {
                id: c.id,
                scenario: c.scenario.name().to_string(),
                scenario_hash: c.scenario.hash().to_string(),
                duration_s: c.scenario.duration(),
                controllers: c
                    .flights
                    .iter()
                    .zip(&c.designs)
                    .map(|(f, d)| ControllerMetrics {
                        controller: f.label.clone(),
                        kind: d.config.kind(),
                        status: f.outcome.status,
                        metrics: f.outcome.metrics.clone(),
                    })
                    .collect(),
                k_e_sweep: c.sweep.clone(),
            })
            .collect(),
        riccati_residual_case1: design.residual,
        p_comparison: comparison.clone(),
        claim4_study: claim4.clone(),
    };
    dir.write("metrics.json", to_json(&metrics).as_bytes())?;
    dir.write("claims.json", to_json(&claims).as_bytes())?;
    let captions: Vec<(String, String)> = figs
        .iter()
        .map(|(f, c)| (f.name.clone(), c.clone()))
        .collect();
    let page = html::page(&html::PageInput {
        cases: &cases,
        claims: &claims,
        comparison: &comparison,
        residual: design.residual,
        figures: &captions
            .iter()
            .zip(&rendered)
            .map(|((n, c), r)| (n.as_str(), c.as_str(), r.svg.as_str()))
            .collect::<Vec<_>>(),
        truncated: if truncated { opts.duration } else { None },
        findings: &found,
        claim4: claim4.as_ref(),
    });
    dir.write("report.html", page.as_bytes())?;
    dir.write(
        "summary.md",
        html::summary_paragraph(&claims, &cases, &found).as_bytes(),
    )?;
    dir.finish()?;
    Ok(Reproduction {
        cases,
        claims,
        figures: captions,
        wall_time_s: start.elapsed().as_secs_f64(),
    })
}

/// `metrics.json`.
#[derive(Debug, Clone, Serialize)]
pub struct MetricsFile {
    /// quadctl version.
    pub quadctl_version: &'static str,
    /// Per case.
    pub cases: Vec<CaseMetrics>,
    /// Relative residual of the case 1 Riccati solution.
    pub riccati_residual_case1: f64,
    /// The computed P12/P22 against the printed ones.
    pub p_comparison: Vec<paper::Comparison>,
    /// The claim-4 study (cells and verdict), when it was flown.
    pub claim4_study: Option<claim4::Claim4>,
}

/// One case in `metrics.json`.
#[derive(Debug, Clone, Serialize)]
pub struct CaseMetrics {
    /// `case1` or `case2`.
    pub id: &'static str,
    /// Scenario name.
    pub scenario: String,
    /// Hash of the scenario text flown (`<id>/scenario.toml`).
    pub scenario_hash: String,
    /// Duration of the runs (s).
    pub duration_s: f64,
    /// Per controller.
    pub controllers: Vec<ControllerMetrics>,
    /// The `K_E` sweep.
    pub k_e_sweep: Vec<SweepPoint>,
}

/// One controller of a case in `metrics.json`.
#[derive(Debug, Clone, Serialize)]
pub struct ControllerMetrics {
    /// Label.
    pub controller: String,
    /// Control law.
    pub kind: ControllerKind,
    /// How the run ended.
    pub status: crate::sim::Status,
    /// Metrics.
    pub metrics: Metrics,
}

pub(crate) fn flight<'a>(c: &'a Case, name: &str) -> Option<&'a Flight> {
    c.flights.iter().find(|f| f.label == name)
}

/// The entries of the P comparison that are not zero by structure: non-zero in the printed
/// blocks, the symmetric P22 counted once (upper triangle).
fn structural(cmp: &[paper::Comparison]) -> impl Iterator<Item = &paper::Comparison> {
    let idx = |n: &str| paper::COORDS.iter().position(|c| *c == n).unwrap_or(0);
    cmp.iter()
        .filter(move |c| c.printed != 0.0 && (c.block == "P12" || idx(c.row) <= idx(c.col)))
}

fn claim_inputs(cases: &[Case], cmp: &[paper::Comparison]) -> ClaimInputs {
    let nan = Metrics {
        rms_position_error: f64::NAN,
        ..Metrics::default()
    };
    let get =
        |c: usize, n: &str| flight(&cases[c], n).map_or(nan.clone(), |f| f.outcome.metrics.clone());
    let (e1, p1, e2, l2) = (
        get(0, "energy"),
        get(0, "pole-placement"),
        get(1, "energy"),
        get(1, "lqr"),
    );
    let ang = |m: &Metrics| {
        [
            m.max_abs_angle_deg.theta,
            m.max_abs_angle_deg.phi,
            m.max_abs_angle_deg.psi,
        ]
    };
    ClaimInputs {
        c1_energy_thrust: e1.max_abs_thrust_deviation,
        c1_energy_torque: peak_torque(&e1),
        c1_pp_thrust: p1.max_abs_thrust_deviation,
        c1_pp_torque: peak_torque(&p1),
        c1_energy_angles: ang(&e1),
        c1_pp_angles: ang(&p1),
        c1_energy_rms: e1.rms_position_error,
        c1_pp_rms: p1.rms_position_error,
        failed: [
            (0, "energy"),
            (0, "pole-placement"),
            (1, "energy"),
            (1, "lqr"),
        ]
        .map(|(c, n)| {
            flight(&cases[c], n)
                .and_then(|f| (!f.outcome.status.is_ok()).then(|| f.outcome.status_message()))
        }),
        c2_energy_before: e2.max_position_deviation_before_gust.unwrap_or(f64::NAN),
        c2_lqr_before: l2.max_position_deviation_before_gust.unwrap_or(f64::NAN),
        c2_energy_during: e2.max_position_deviation_during_gust.unwrap_or(f64::NAN),
        c2_lqr_during: l2.max_position_deviation_during_gust.unwrap_or(f64::NAN),
        p_structural_agreeing: structural(cmp).filter(|c| c.agrees).count(),
        p_structural_total: structural(cmp).count(),
        p_entries_agreeing: cmp.iter().filter(|c| c.agrees).count(),
        p_entries_total: cmp.len(),
    }
}

/// A flight as a run to draw.
pub fn run_of(f: &Flight, label: &str, hover: f64) -> Run {
    Run {
        label: label.to_string(),
        table: Table::from_samples(&f.samples),
        hover_thrust: Some(hover),
    }
}

fn series(label: &str, color: usize, points: Vec<(f64, f64)>) -> Series {
    Series::line(label, PALETTE[color % PALETTE.len()], points)
}

fn energy_lyapunov(c: &Case, f: &Flight) -> Vec<Panel> {
    let model = &c.scenario.model();
    let mg = model.mass * model.g;
    let eps: Vec<(f64, f64)> = f
        .samples
        .iter()
        .map(|s| {
            let q = crate::model::q_of(&s.x);
            let e2 = crate::model::qd_of(&s.x) - crate::model::qd_of(&s.x_ref);
            (
                s.t,
                0.5 * e2.dot(&(model.mass_matrix(&q) * e2)) + mg * (s.x[2] - s.x_ref[2]),
            )
        })
        .collect();
    let v: Vec<(f64, f64)> = f
        .samples
        .iter()
        .filter_map(|s| s.lyapunov.map(|v| (s.t, v)))
        .collect();
    vec![
        Panel::new(
            "energy error",
            "time (s)",
            "energy error (J)",
            vec![series("energy error", 0, eps)],
        ),
        Panel::new(
            "Lyapunov function",
            "time (s)",
            "V (cost units)",
            vec![series("V", 1, v)],
        ),
    ]
}

/// The smallest span of the sweep panels' y axes: 1 % of the largest value, at least 0.01
/// of the axis unit.
pub const SWEEP_MIN_SPAN: MinSpan = MinSpan {
    relative: 0.01,
    absolute: 0.01,
};

fn sweep_panels(c: &Case) -> Vec<Panel> {
    let pts =
        |g: &dyn Fn(&SweepPoint) -> f64| c.sweep.iter().map(|p| (p.k_e, g(p))).collect::<Vec<_>>();
    let lqr = |g: &dyn Fn(&SweepPoint) -> f64| {
        let mut s = series(
            "LQR (K_E = 0)",
            1,
            c.sweep
                .iter()
                .filter(|p| p.k_e == 0.0)
                .map(|p| (p.k_e, g(p)))
                .collect(),
        );
        s.markers = true;
        s
    };
    let mk = |label: &str, color: usize, g: &dyn Fn(&SweepPoint) -> f64| {
        let mut s = series(label, color, pts(g));
        s.markers = true;
        s
    };
    let mut panels = vec![
        Panel::new(
            "cost",
            "K_E",
            "J",
            vec![mk("energy-based", 0, &|p| p.cost_j), lqr(&|p| p.cost_j)],
        ),
        Panel::new(
            "peak angle",
            "K_E",
            "max |θ|, |φ| (deg)",
            vec![
                mk("energy-based", 0, &|p| p.peak_angle_deg),
                lqr(&|p| p.peak_angle_deg),
            ],
        ),
        Panel::new(
            "peak inputs",
            "K_E",
            "peak input (N, N m)",
            vec![
                mk("max |u − m g| (N)", 0, &|p| p.peak_thrust_deviation),
                mk("max |τ| (N m)", 2, &|p| p.peak_torque),
                lqr(&|p| p.peak_thrust_deviation),
            ],
        ),
    ];
    for p in &mut panels {
        p.min_span = Some(SWEEP_MIN_SPAN);
    }
    panels
}

/// Case 1's three figures of one controller, paper figures `first` to `first + 2`: its 3D
/// position (`figNN_position_3d_<slug>`), attitude and inputs, with their captions.
fn case1_figures(
    r: &Run,
    first: u32,
    slug: &str,
    title: &str,
    captions: [String; 3],
) -> [(Figure, String); 3] {
    let [position, attitude, inputs] = captions;
    [
        (
            figures::position(
                &format!("fig{first:02}_position_3d_{slug}"),
                &format!("Case 1: position, {title}"),
                &[r],
                false,
            ),
            position,
        ),
        (
            figures::attitude(
                &format!("fig{:02}_attitude_{slug}", first + 1),
                &format!("Case 1: attitude, {title}"),
                &[r],
            ),
            attitude,
        ),
        (
            figures::inputs(
                &format!("fig{:02}_inputs_{slug}", first + 2),
                &format!("Case 1: inputs, {title}"),
                &[r],
            ),
            inputs,
        ),
    ]
}

/// The figures with their captions.
pub fn figures(cases: &[Case]) -> Vec<(Figure, String)> {
    let mut out = Vec::new();
    let (c1, c2) = (&cases[0], &cases[1]);
    let hover1 = c1.scenario.model().params().hover_thrust();
    let hover2 = c2.scenario.model().params().hover_thrust();
    let markers = "start (circle), end (triangle) and set-points (crosses) marked; right: the x-y top view (equal scales) and the altitude against time";
    if let Some(e) = flight(c1, "energy") {
        out.extend(case1_figures(&run_of(e, "energy-based", hover1), 2, "energy", "energy-based controller", [
            format!("Regenerates paper Fig. 2: 3D position of the building inspection with the energy-based controller (17); the reference is dashed grey, {markers}."),
            "Regenerates paper Fig. 3: yaw, pitch and roll (deg) with the energy-based controller; yaw, which the claims are about, is drawn last (black).".to_string(),
            "Regenerates paper Fig. 4: thrust deviation u − m g (N) and the generalized torques (N m) with the energy-based controller; τ_ψ is drawn last (black).".to_string(),
        ]));
    }
    if let Some(p) = flight(c1, "pole-placement") {
        out.extend(case1_figures(&run_of(p, "pole placement", hover1), 5, "pole_placement", "pole-placement feedback", [
            format!("Regenerates paper Fig. 5: 3D position with the linear state feedback (pole placement, Ackermann's formula per channel); the reference is dashed grey, {markers}."),
            "Regenerates paper Fig. 6: attitude (deg) with the linear state feedback; yaw drawn last (black).".to_string(),
            "Regenerates paper Fig. 7: thrust deviation and torques with the linear state feedback; τ_ψ drawn last (black).".to_string(),
        ]));
    }
    if let Some(e) = c2.flights.first() {
        let r = run_of(e, &e.label, hover2);
        out.push((
            figures::wind("fig08_wind", "Case 2: wind", &[&r]),
            "Regenerates paper Fig. 8: the lateral wind gust (1-cosine rise and fall; the shape is the project's reconstruction, docs/model.md §7.1).".to_string(),
        ));
    }
    if let (Some(e), Some(l)) = (flight(c2, "energy"), flight(c2, "lqr")) {
        let (re, rl) = (run_of(e, "energy-based", hover2), run_of(l, "LQR", hover2));
        out.push((
            figures::position("fig09_position_3d_case2", "Case 2: position in the gust, energy-based (solid) and LQR (dashed)", &[&re, &rl], true),
            format!("Regenerates paper Fig. 9: 3D position in the lateral gust, energy-based solid and LQR dashed, {markers}; then y(t) of both, and their difference as its own panel when it is below a pixel of the y(t) panel."),
        ));
        out.push((
            figures::attitude("fig10_attitude_energy_case2", "Case 2: attitude, energy-based controller", &[&re]),
            "Regenerates paper Fig. 10: attitude in the gust with the energy-based controller; yaw drawn last (black).".to_string(),
        ));
        out.push((
            figures::attitude("fig11_attitude_lqr_case2", "Case 2: attitude, LQR", &[&rl]),
            "Regenerates paper Fig. 11: attitude in the gust with LQR; yaw drawn last (black)."
                .to_string(),
        ));
    }
    for (c, label, hover) in [(c1, "Case 1", hover1), (c2, "Case 2", hover2)] {
        if let Some(e) = flight(c, "energy") {
            out.push((
                Figure {
                    name: format!("ext_energy_lyapunov_{}", c.id),
                    title: format!("{label}: energy error and Lyapunov function, energy-based controller"),
                    content: Content::Panels(energy_lyapunov(c, e)),
                },
                format!("Beyond the paper ({label}): the energy error of eq. (12) and the Lyapunov candidate V of eq. (10) along the energy-based run."),
            ));
        }
        let runs: Vec<Run> = c
            .flights
            .iter()
            .map(|f| run_of(f, &f.label, hover))
            .collect();
        let refs: Vec<&Run> = runs.iter().collect();
        out.push((
            figures::position_error(&format!("ext_position_error_{}", c.id), &format!("{label}: position error"), &refs),
            format!("Beyond the paper ({label}): Euclidean position error against time for every controller flown (the first solid, the others dashed)."),
        ));
        if !c.sweep.is_empty() {
            out.push((
                Figure {
                    name: format!("ext_ke_sweep_{}", c.id),
                    title: format!("{label}: K_E sweep of the energy-based controller"),
                    content: Content::Panels(sweep_panels(c)),
                },
                format!("Beyond the paper ({label}): cost J, peak angle and peak inputs against K_E; K_E = 0 is LQR at level attitude (marked). Each y axis spans at least 1 % of its largest value and at least 0.01 of its unit, so that differences below that resolution are not magnified."),
            ));
        }
    }
    out
}
