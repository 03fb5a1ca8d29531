//! `quadctl gains`.

use crate::common::{Failure, bad_input, load_scenario, other, outln, overrides, sig4};
use clap::ValueEnum;
use quadctl::control::{
    ChannelPoles, ControllerConfig, ControllerKind, EnergyBased, Gain, KeMode, Weights, design_lqr,
    hover_pole_placement,
};
use quadctl::linalg::riccati::Lqr;
use quadctl::model::{Params, Quadrotor, ThrustModel};
use quadctl::paper::printed::{self as paper, Comparison};
use serde::Serialize;
use std::path::PathBuf;

#[derive(Clone, Copy, ValueEnum)]
pub enum Format {
    Table,
    Json,
}

#[derive(clap::Args)]
pub struct Args {
    /// Paper weights: case 1 (R = diag{1e4, 2e4, 4e4, 2e4}) or case 2 (R = 1e4 I).
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u8).range(1..=2), conflicts_with = "scenario")]
    case: u8,
    /// Take the model, weights and controller settings from a scenario file instead.
    #[arg(long, value_name = "FILE")]
    scenario: Option<PathBuf>,
    /// Change a value of the scenario file: KEY is a TOML key path (vehicle.mass,
    /// weights.r_diag, controllers[0].k_e), VALUE a TOML value (2.0, [1, 2], "rigid-body").
    /// Repeatable.
    #[arg(long = "set", value_name = "KEY=VALUE", requires = "scenario")]
    set: Vec<String>,
    /// Thrust model for --case (a scenario file names its own).
    #[arg(long, value_enum, default_value = "paper", conflicts_with = "scenario")]
    thrust_model: ThrustArg,
    /// Output format: a readable table, or one JSON object.
    #[arg(long, value_enum, default_value = "table")]
    format: Format,
}

#[derive(Clone, Copy, ValueEnum)]
enum ThrustArg {
    Paper,
    RigidBody,
}

/// The `gains --format json` object.
#[derive(Serialize)]
struct GainsReport {
    source: String,
    #[serde(rename = "P")]
    p: Vec<Vec<f64>>,
    #[serde(rename = "P12")]
    p12: Vec<Vec<f64>>,
    #[serde(rename = "P22")]
    p22: Vec<Vec<f64>>,
    #[serde(rename = "K")]
    k: Vec<Vec<f64>>,
    closed_loop_poles: Vec<[f64; 2]>,
    riccati_residual: f64,
    #[serde(rename = "pole_placement_K")]
    pole_placement_k: Vec<Vec<f64>>,
    pole_placement_poles: PolesJson,
    energy_k_e: f64,
    energy_damping_bound_m: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    p_comparison: Option<Vec<Comparison>>,
}

#[derive(Serialize)]
struct PolesJson {
    z: Vec<[f64; 2]>,
    psi: Vec<[f64; 2]>,
    x: Vec<[f64; 2]>,
    y: Vec<[f64; 2]>,
}

fn rows<const R: usize, const C: usize>(m: &nalgebra::SMatrix<f64, R, C>) -> Vec<Vec<f64>> {
    (0..R)
        .map(|i| (0..C).map(|j| m[(i, j)]).collect())
        .collect()
}

pub fn main(a: Args) -> Result<u8, Failure> {
    let sets = overrides(&a.set)?;
    let (model, weights, source, poles, k_e, mode) = match &a.scenario {
        Some(path) => {
            let s = load_scenario(path, &sets)?;
            let pp = s
                .controllers()
                .iter()
                .find(|c| c.kind() == ControllerKind::PolePlacement)
                .and_then(|c| c.channel_poles())
                .transpose()
                .map_err(bad_input)?
                .unwrap_or_default();
            let (k_e, mode) = s
                .controllers()
                .iter()
                .find_map(|c| match c {
                    ControllerConfig::Energy { k_e, k_e_mode, .. } => Some((*k_e, *k_e_mode)),
                    _ => None,
                })
                .unwrap_or((EnergyBased::DEFAULT_K_E, KeMode::Plain));
            (
                *s.model(),
                *s.weights().ok_or_else(|| {
                    bad_input(format!(
                        "{}: no [weights] table: `quadctl gains` designs LQR and the energy law from Q and R (add [weights] with q_diag or q, and r_diag or r)",
                        path.display()
                    ))
                })?,
                format!("scenario {} ({})", s.name(), path.display()),
                pp,
                k_e,
                mode,
            )
        }
        None => {
            let thrust_model = match a.thrust_model {
                ThrustArg::Paper => ThrustModel::Paper,
                ThrustArg::RigidBody => ThrustModel::RigidBody,
            };
            let model = Quadrotor::new(Params::PAPER, thrust_model).map_err(other)?;
            let w = if a.case == 1 {
                Weights::paper_case1()
            } else {
                Weights::paper_case2()
            };
            (
                model,
                w,
                format!("paper case {} weights", a.case),
                ChannelPoles::default(),
                EnergyBased::DEFAULT_K_E,
                KeMode::Plain,
            )
        }
    };
    let design = design_lqr(&model, &weights).map_err(|e| bad_input(format!("LQR design: {e}")))?;
    let pp = hover_pole_placement(&model, &poles)
        .map_err(|e| bad_input(format!("pole placement: {e}")))?;
    let energy = EnergyBased::with_mode(model, &weights, k_e, mode)
        .map_err(|e| bad_input(format!("energy-based design: {e}")))?;
    // The printed P belongs to the paper's case 1: compare only there.
    let is_paper_case1 = model.params() == Params::PAPER
        && model.thrust_model == ThrustModel::Paper
        && weights == Weights::paper_case1();
    let cmp = is_paper_case1.then(|| paper::compare_p(&design.p));
    let p12 = design.p.fixed_view::<6, 6>(0, 6).into_owned();
    let p22 = design.p.fixed_view::<6, 6>(6, 6).into_owned();
    let bound = energy.damping_bound();
    match a.format {
        Format::Json => {
            let f = |v: &[nalgebra::Complex<f64>]| v.iter().map(|c| [c.re, c.im]).collect();
            let r = GainsReport {
                source,
                p: rows(&design.p),
                p12: rows(&p12),
                p22: rows(&p22),
                k: rows(&design.k),
                closed_loop_poles: design
                    .closed_loop_poles
                    .iter()
                    .map(|c| [c.re, c.im])
                    .collect(),
                riccati_residual: design.residual,
                pole_placement_k: rows(&pp),
                pole_placement_poles: PolesJson {
                    z: f(&poles.z),
                    psi: f(&poles.psi),
                    x: f(&poles.x),
                    y: f(&poles.y),
                },
                energy_k_e: energy.k_e(),
                energy_damping_bound_m: bound.is_finite().then_some(bound),
                p_comparison: cmp,
            };
            let text = serde_json::to_string_pretty(&r).map_err(other)?;
            outln(&text);
        }
        Format::Table => table(&source, &model, &design, &pp, cmp.as_deref(), &energy),
    }
    Ok(0)
}

fn table(
    source: &str,
    model: &Quadrotor,
    design: &Lqr<12, 4>,
    pp: &Gain,
    cmp: Option<&[Comparison]>,
    energy: &EnergyBased,
) {
    let p = model.params();
    outln(&format!("LQR design at hover for {source}"));
    outln(&format!(
        "model: m = {} kg, Ixx = {}, Iyy = {}, Izz = {} kg m^2, g = {} m/s^2, thrust model {}",
        p.mass,
        p.ixx,
        p.iyy,
        p.izz,
        p.g,
        model.thrust_model.name()
    ));
    outln(&format!(
        "Riccati relative residual: {:.3e}\n",
        design.residual
    ));
    match cmp {
        Some(cmp) => {
            for block in ["P12", "P22"] {
                outln(&format!(
                    "{block} (rows/cols x, y, z, psi, theta, phi): computed [printed in the paper], * = disagrees"
                ));
                let entries: Vec<&Comparison> = cmp.iter().filter(|c| c.block == block).collect();
                for i in 0..6 {
                    let mut line = format!("  {:>5} ", paper::COORDS[i]);
                    for c in entries.iter().skip(i * 6).take(6) {
                        let flag = if c.agrees { ' ' } else { '*' };
                        line.push_str(&format!("{:>10.1} [{:>6}]{flag}", c.computed, c.printed));
                    }
                    outln(&line);
                }
                outln("");
            }
            let bad: Vec<_> = cmp.iter().filter(|c| !c.agrees).collect();
            for c in &bad {
                outln(&format!(
                    "disagrees: {}[{}, {}] computed {:.2}, printed {}, difference {:+.2}",
                    c.block, c.row, c.col, c.computed, c.printed, c.difference
                ));
            }
            if bad.is_empty() {
                outln("every entry rounds to the printed integer");
            }
            outln("");
        }
        None => {
            for (block, r0) in [("P12", 0usize), ("P22", 6usize)] {
                outln(&format!("{block} (rows/cols x, y, z, psi, theta, phi)"));
                for i in 0..6 {
                    let row: Vec<String> = (0..6)
                        .map(|j| format!("{:>11}", sig4(design.p[(r0 + i, 6 + j)])))
                        .collect();
                    outln(&format!("  {:>5} {}", paper::COORDS[i], row.join(" ")));
                }
                outln("");
            }
            outln(
                "(the paper prints P for its case 1 only: no comparison for this vehicle and these weights)\n",
            );
        }
    }
    let names = quadctl::model::STATE_NAMES;
    for (title, k) in [
        ("LQR gain K (u = -K x)", &design.k),
        ("pole-placement gain K", pp),
    ] {
        outln(&format!("{title}, columns {}", names.join(" ")));
        for (i, input) in quadctl::model::INPUT_NAMES.iter().enumerate() {
            let row: Vec<String> = (0..12)
                .map(|j| format!("{:>10}", sig4(k[(i, j)])))
                .collect();
            outln(&format!("  {input:>9} {}", row.join(" ")));
        }
        outln("");
    }
    outln("closed-loop poles of A - B K (LQR):");
    for c in &design.closed_loop_poles {
        if c.im == 0.0 {
            outln(&format!("  {:>10}", sig4(c.re)));
        } else {
            outln(&format!("  {:>10} {:+}i", sig4(c.re), sig4(c.im)));
        }
    }
    let b = energy.damping_bound();
    outln(&format!(
        "\nenergy-based law, K_E = {}: vertical damping stays positive for altitude errors down to {} below the set-point (docs/model.md §4.5)",
        sig4(energy.k_e()),
        if b.is_finite() {
            format!("{} m", sig4(b))
        } else {
            "any depth".to_string()
        }
    ));
}
