//! Stability margins of each controller, the loop broken at the plant input (see
//! docs/robustness.md, "Margins"): loop-at-a-time gain, phase and delay margins, the per-loop
//! and multi-loop symmetric disk margins, of the loop linearized at the reference at the
//! times `[analysis.margins] times` lists.
//!
//! - [`lti`]: the broken loop `L = K (sI − A)⁻¹ B`, its frequency response, closed loops and the
//!   zero-order-hold discretization;
//! - [`linearize`]: the loop of a design at a reference point (design model or rigid body);
//! - [`siso`]: the loop-at-a-time margins;
//! - [`disk`]: the multi-loop disk margin (structured singular value bounds).

pub mod disk;
pub mod linearize;
pub mod lti;
pub mod siso;

use super::AnalyzeError;
use crate::control::ControllerKind;
use crate::report::page::esc;
use crate::scenario::Scenario;
use crate::scenario::analysis::margins::{Margins, Sampling};
use crate::sim::PlantKind;
use crate::validate::g4;
use linearize::{LinearizeError, Linearized};
use lti::Loop;
use serde::ser::{SerializeMap, Serializer};

/// The file this analysis writes.
pub const FILE: &str = "margins.json";

/// The margins of one loop channel, the others closed.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Channel {
    /// The input the loop is broken at (`u`, `tau_psi`, … or `rotor_1`, …).
    pub input: String,
    /// `[lo, hi]`: the loop stays stable for gains in `(lo, hi)`; `lo = 0` when no reduction
    /// destabilizes, `hi = null` when no increase does.
    pub gain_margin: (f64, Option<f64>),
    /// The frequencies (rad/s) at which the gains `lo` and `hi` put a closed-loop pole on the
    /// stability boundary (the loop's crossings of the negative real axis; python-control's
    /// `wcg`); `null` where there is none (`lo = 0`, `hi = null`).
    pub gain_margin_rad_s: (Option<f64>, Option<f64>),
    /// The smallest-magnitude phase margin over the unit-gain crossovers (deg), `null` when
    /// `|L|` never crosses 1.
    pub phase_margin_deg: Option<f64>,
    /// Its crossover frequency (rad/s).
    pub crossover_rad_s: Option<f64>,
    /// The smallest destabilizing delay (s) over the crossovers.
    pub delay_margin_s: Option<f64>,
    /// The same in control periods (sampled loops only).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub delay_margin_periods: Option<f64>,
    /// This loop's own symmetric disk margin (the others closed and unperturbed).
    pub disk_margin: DiskMargin,
}

/// A symmetric disk margin and the gain and phase variations it guarantees.
#[serde_with::skip_serializing_none]
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct DiskMargin {
    /// The disk size `α` (guaranteed: from the upper bound on μ for the multi-loop margin).
    pub alpha: f64,
    /// For the multi-loop margin, `1/μ_lower`: a perturbation of this size destabilizes, so
    /// the true margin is in `[alpha, alpha_upper]`.
    pub alpha_upper: Option<f64>,
    /// `[(1 − α/2)/(1 + α/2), (1 + α/2)/(1 − α/2)]`, `null` upper end for `α ≥ 2`.
    pub gain: (f64, Option<f64>),
    /// `±2 atan(α/2)` (deg).
    pub phase_deg: f64,
    /// The frequency of the worst case (rad/s).
    pub frequency_rad_s: f64,
}

impl DiskMargin {
    fn of(alpha: f64, alpha_upper: Option<f64>, frequency_rad_s: f64) -> DiskMargin {
        DiskMargin {
            alpha,
            alpha_upper,
            gain: disk::gain_range(alpha),
            phase_deg: disk::phase_range_deg(alpha),
            frequency_rad_s,
        }
    }
}

/// The margins of one controller at one linearization time.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Point {
    /// The linearization time along the reference (s).
    pub t_s: f64,
    /// Whether the nominal linearized closed loop is stable (margins only when it is).
    pub stable: bool,
    /// Per channel, in input order (empty when unstable).
    pub channels: Vec<Channel>,
    /// The multi-loop symmetric disk margin (`null` when unstable).
    pub disk_margin: Option<DiskMargin>,
    /// The loop the margins are of (for the Python package and tests).
    #[serde(skip)]
    pub lp: Loop,
}

/// The margins of one controller.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct ControllerMargins {
    /// The control law.
    pub kind: ControllerKind,
    /// `model` or `rigid-body`.
    pub plant: &'static str,
    /// Where the loop is broken: `generalized inputs` or `rotor speed commands`.
    pub loop_broken_at: &'static str,
    /// `continuous` or `zoh`.
    pub time_domain: &'static str,
    /// The sample period of a `zoh` loop (s).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub sample_period_s: Option<f64>,
    /// Why there are no margins (an open-loop entry has no feedback).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub skipped: Option<String>,
    /// The margins at the first linearization time.
    #[serde(flatten)]
    pub first: Option<Point>,
    /// The margins at the later times, if `times` lists more than one.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub later: Vec<Point>,
}

impl ControllerMargins {
    /// Every linearization point, in time order.
    pub fn points(&self) -> impl Iterator<Item = &Point> {
        self.first.iter().chain(self.later.iter())
    }
}

/// The result of the analysis for every controller of a scenario.
#[derive(Debug, Clone, PartialEq)]
pub struct Report {
    /// `(label, margins)` in the scenario's controller order.
    pub controllers: Vec<(String, ControllerMargins)>,
}

impl serde::Serialize for Report {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        let mut m = s.serialize_map(Some(self.controllers.len()))?;
        for (label, c) in &self.controllers {
            m.serialize_entry(label, c)?;
        }
        m.end()
    }
}

/// The margins of a linearized continuous loop, in continuous time or sampled at `period`.
pub fn margins_of(lin: &Linearized, t_s: f64, period: Option<f64>, grid: &[f64]) -> Point {
    let lp = match period {
        None => lin.lp.clone(),
        Some(t) => {
            let (phi, gam) = lti::zoh(&lin.lp.a, &lin.lp.b, t);
            Loop {
                a: phi,
                b: gam,
                k: lin.lp.k.clone(),
                period: Some(t),
            }
        }
    };
    margins_of_loop(&lp, &lin.inputs, t_s, grid)
}

/// The margins of a loop (continuous or sampled) whose channels are named `inputs`.
pub fn margins_of_loop(lp: &Loop, inputs: &[String], t_s: f64, grid: &[f64]) -> Point {
    if !lp.nominal_stable() {
        return Point {
            t_s,
            stable: false,
            channels: Vec::new(),
            disk_margin: None,
            lp: lp.clone(),
        };
    }
    let channels = inputs
        .iter()
        .enumerate()
        .map(|(i, name)| {
            let s = siso::margins(&lp.channel(i), grid);
            let at = |g: Option<f64>| {
                let g = g.filter(|g| *g > 0.0)?;
                s.real_crossings
                    .iter()
                    .filter(|(_, c)| (c - g).abs() <= 1e-6 * g)
                    .min_by(|a, b| (a.1 - g).abs().total_cmp(&(b.1 - g).abs()))
                    .map(|c| c.0)
            };
            Channel {
                input: name.clone(),
                gain_margin: s.gain_margin,
                gain_margin_rad_s: (at(Some(s.gain_margin.0)), at(s.gain_margin.1)),
                phase_margin_deg: s.phase_margin_deg,
                crossover_rad_s: s.crossover_rad_s,
                delay_margin_s: s.delay_margin_s,
                delay_margin_periods: lp.period.zip(s.delay_margin_s).map(|(t, d)| d / t),
                disk_margin: DiskMargin::of(s.disk_alpha, None, s.disk_frequency),
            }
        })
        .collect();
    let d = disk::multiloop(lp, grid);
    Point {
        t_s,
        stable: true,
        channels,
        disk_margin: Some(DiskMargin::of(d.alpha, Some(d.alpha_upper), d.frequency)),
        lp: lp.clone(),
    }
}

/// The frequency grid of the settings (rad/s).
pub fn grid(settings: &Margins) -> Vec<f64> {
    let [lo, hi] = settings.frequency_range;
    lti::log_grid(lo, hi, settings.points_per_decade)
}

/// The linearized continuous loop of design `index` of `scenario` at time `t`.
pub fn linearize_design(
    scenario: &Scenario,
    index: usize,
    t: f64,
) -> Result<Linearized, AnalyzeError> {
    let d = &scenario.designs()[index];
    let r = scenario.reference().point(t);
    let res = match scenario.plant().kind {
        PlantKind::Model => {
            linearize::design_model(scenario.model(), scenario.aero(), d.controller.as_ref(), &r)
        }
        PlantKind::RigidBody => {
            let body = scenario.rigid_body().ok_or_else(|| {
                AnalyzeError::Numerical("the rigid-body plant was not built".into())
            })?;
            linearize::rigid_body(
                body,
                scenario.aero(),
                scenario.plant().saturation,
                d.controller.as_ref(),
                &r,
            )
        }
    };
    res.map_err(|e| match e {
        LinearizeError::Model(m) => AnalyzeError::Numerical(format!(
            "margins of `{}` at t = {} s: the linearization failed: {m}",
            d.label,
            g4(t)
        )),
        LinearizeError::Saturated => AnalyzeError::Unsupported(format!(
            "margins of `{}` at t = {} s: the rotor allocation is limited at the reference, so the loop is not linear there; choose other `analysis.margins.times`",
            d.label,
            g4(t)
        )),
    })
}

/// The sample period of the analysed loop, `None` for continuous time.
pub fn period_of(scenario: &Scenario) -> Option<f64> {
    let control_period = scenario.sim().dt * scenario.sim().control_every as f64;
    match (scenario.analysis().margins.sampling, scenario.plant().kind) {
        (Sampling::Continuous, _) | (Sampling::Auto, PlantKind::Model) => None,
        (Sampling::Zoh, _) | (Sampling::Auto, PlantKind::RigidBody) => Some(control_period),
    }
}

/// Runs the analysis on every controller of `scenario`.
pub fn analyze(scenario: &Scenario) -> Result<Report, AnalyzeError> {
    analyze_selected(scenario, None)
}

/// Runs the analysis on the controllers `name` selects (label or kind; all for `None`).
pub fn analyze_selected(scenario: &Scenario, name: Option<&str>) -> Result<Report, AnalyzeError> {
    let settings = &scenario.analysis().margins;
    let duration = scenario.duration();
    for (i, t) in settings.times.iter().enumerate() {
        if *t > duration {
            return Err(AnalyzeError::Unsupported(format!(
                "`analysis.margins.times[{i}]` = {}: a time within the run, [0, {}] s",
                g4(*t),
                g4(duration)
            )));
        }
    }
    let grid = grid(settings);
    let period = period_of(scenario);
    let (plant, broken) = match scenario.plant().kind {
        PlantKind::Model => ("model", "generalized inputs"),
        PlantKind::RigidBody => ("rigid-body", "rotor speed commands"),
    };
    let mut controllers = Vec::new();
    for (index, d) in scenario.designs().iter().enumerate() {
        if name.is_some_and(|n| !d.config.matches(n)) {
            continue;
        }
        let kind = d.config.kind();
        let mut c = ControllerMargins {
            kind,
            plant,
            loop_broken_at: broken,
            time_domain: if period.is_some() {
                "zoh"
            } else {
                "continuous"
            },
            sample_period_s: period,
            skipped: None,
            first: None,
            later: Vec::new(),
        };
        if kind == ControllerKind::OpenLoop {
            c.skipped = Some("an open-loop schedule has no feedback, so no loop to break".into());
        } else {
            for &t in &settings.times {
                let lin = linearize_design(scenario, index, t)?;
                let p = margins_of(&lin, t, period, &grid);
                if c.first.is_none() {
                    c.first = Some(p);
                } else {
                    c.later.push(p);
                }
            }
        }
        controllers.push((d.label.clone(), c));
    }
    Ok(Report { controllers })
}

fn num(v: Option<f64>) -> String {
    v.map_or_else(|| "∞".to_string(), g4)
}

fn opt(v: Option<f64>) -> String {
    v.map_or_else(|| "—".to_string(), g4)
}

impl Report {
    /// The JSON written to [`FILE`].
    pub fn to_json(&self) -> serde_json::Result<String> {
        serde_json::to_string_pretty(self)
    }

    /// The report page's section for this analysis.
    pub fn html_section(&self) -> String {
        let mut h = String::from("<section id=\"margins\">\n<h2>Stability margins</h2>\n");
        h.push_str(
            "<p>The loop linearized at the reference and broken at the plant input, one \
             channel at a time with the others closed (docs/robustness.md, \u{201c}Margins\u{201d}). \
             Gain margin: the interval of loop gains that keeps the closed loop stable. \
             Disk margin: the symmetric disk size \u{3b1} and the gain and phase variations it \
             guarantees, for this channel alone and for all channels at once.</p>\n",
        );
        for (label, c) in &self.controllers {
            h.push_str(&format!(
                "<h3>{} <small>({}, {} plant, broken at the {}, {}{})</small></h3>\n",
                esc(label),
                c.kind.name(),
                c.plant,
                c.loop_broken_at,
                if c.time_domain == "zoh" {
                    "sampled with a zero-order hold"
                } else {
                    "continuous time"
                },
                c.sample_period_s
                    .map_or(String::new(), |t| format!(" at {} s", g4(t)))
            ));
            if let Some(s) = &c.skipped {
                h.push_str(&format!("<p>{}</p>\n", esc(s)));
                continue;
            }
            for p in c.points() {
                h.push_str(&format!("<p>Linearized at t = {} s.", g4(p.t_s)));
                if !p.stable {
                    h.push_str(" The linearized closed loop is <strong>unstable</strong>: no margins.</p>\n");
                    continue;
                }
                if let Some(d) = &p.disk_margin {
                    h.push_str(&format!(
                        " Multi-loop disk margin \u{3b1} = {} (at most {}), gains [{}, {}], phase \u{b1}{}\u{b0}, at {} rad/s.",
                        g4(d.alpha),
                        opt(d.alpha_upper),
                        g4(d.gain.0),
                        num(d.gain.1),
                        g4(d.phase_deg),
                        g4(d.frequency_rad_s)
                    ));
                }
                h.push_str("</p>\n<table>\n<tr><th>input</th><th>gain margin</th><th>phase margin (\u{b0})</th><th>crossover (rad/s)</th><th>delay margin (s)</th><th>disk \u{3b1}</th><th>disk gains</th><th>disk phase (\u{b0})</th></tr>\n");
                for ch in &p.channels {
                    let dm = match (ch.delay_margin_s, ch.delay_margin_periods) {
                        (Some(d), Some(n)) => format!("{} ({} periods)", g4(d), g4(n)),
                        (d, _) => num(d),
                    };
                    h.push_str(&format!(
                        "<tr><td>{}</td><td>[{}, {}]</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>[{}, {}]</td><td>\u{b1}{}</td></tr>\n",
                        esc(&ch.input),
                        g4(ch.gain_margin.0),
                        num(ch.gain_margin.1),
                        num(ch.phase_margin_deg),
                        opt(ch.crossover_rad_s),
                        dm,
                        g4(ch.disk_margin.alpha),
                        g4(ch.disk_margin.gain.0),
                        num(ch.disk_margin.gain.1),
                        g4(ch.disk_margin.phase_deg),
                    ));
                }
                h.push_str("</table>\n");
            }
        }
        h.push_str("</section>\n");
        h
    }
}
