//! `quadctl run`.

use crate::common::{
    Failure, ScenarioOutput, bad_input, errln, load_scenario, outln, output_failure, overrides,
};
use clap::ValueEnum;
use quadctl::control::ControllerKind;
use quadctl::output::OutputDir;
use quadctl::output::folder::{Writer, check_space, unique_folder};
use quadctl::runner;
use std::path::{Path, PathBuf};

#[derive(clap::Args)]
pub struct Args {
    /// The scenario file (TOML; see docs/scenarios.md).
    scenario: PathBuf,
    #[arg(long, value_name = "LABEL|KIND", help = controller_help())]
    controller: Option<String>,
    #[command(flatten)]
    output: ScenarioOutput,
}

/// The help of `--controller`, naming every kind of [`ControllerKind::ALL`].
fn controller_help() -> String {
    format!(
        "Fly only this controller: a label of the scenario's [[controllers]], or a kind ({}); a kind the scenario does not list is flown with its default settings",
        ControllerKind::names()
    )
}

pub fn main(a: Args) -> Result<u8, Failure> {
    let sets = overrides(&a.output.set)?;
    let mut s = load_scenario(&a.scenario, &sets)?;
    let path = a.scenario.display().to_string();
    if let Some(name) = a.controller.as_deref() {
        if s.select(Some(name)).is_empty() {
            let Ok(kind) = ControllerKind::from_str(name, false) else {
                let labels: Vec<&str> = s.controllers().iter().map(|c| c.label()).collect();
                return Err(bad_input(format!(
                    "--controller {name}: {path} has no controller with that label or kind; its labels are {}; the kinds are {}",
                    labels.join(", "),
                    ControllerKind::names()
                )));
            };
            errln(&format!(
                "note: {path} does not list `{name}`; flying it with its default settings"
            ));
            s = s
                .with_controller(kind.default_config())
                .map_err(|e| bad_input(format!("{path}: {e}")))?;
        }
        // The scenario as flown: only the selected controllers.
        s = s
            .with_controllers(|c| c.matches(name))
            .map_err(|e| bad_input(format!("{path}: {e}")))?;
    }
    for w in s
        .thrust_model_warning()
        .into_iter()
        .chain(s.damping_warning())
    {
        errln(&format!("warning: {path}: {w}"));
    }
    let designs = s.designs();
    let need = runner::bytes_per_flight(&s) * designs.len() as u64;
    let dir_path = match a.output.out {
        Some(d) => d,
        None => {
            check_space(Path::new("results"), need).map_err(output_failure)?;
            unique_folder(Path::new("results"), s.name()).map_err(output_failure)?
        }
    };
    check_space(&dir_path, need).map_err(output_failure)?;
    // Every file this run writes, checked before anything is written (exit 2 leaves the
    // folder as it was).
    let planned = runner::run_files(designs);
    let dir = OutputDir::open(&dir_path, Writer::Run, a.output.force, &planned)
        .map_err(output_failure)?;
    dir.write(runner::SCENARIO_FILE, s.to_toml().as_bytes())
        .map_err(output_failure)?;
    let flights = {
        use rayon::prelude::*;
        designs
            .par_iter()
            .map(|d| runner::fly_to_dir(&dir, &s, d))
            .collect::<Result<Vec<_>, _>>()
            .map_err(output_failure)?
    };
    dir.finish().map_err(output_failure)?;
    outln(&format!("scenario {} -> {}", s.name(), dir_path.display()));
    outln(&format!(
        "{:<15} {:>8} {:>10} {:>10} {:>9} {:>9} {:>9} {:>10} {:>12} {:>8}  status",
        "controller",
        "rows",
        "rms_err_m",
        "max_err_m",
        "max_th_d",
        "max_ph_d",
        "max_du_N",
        "max_tau",
        "J",
        "wall_s"
    ));
    let mut early = false;
    for f in &flights {
        let m = &f.outcome.metrics;
        let tau = m
            .max_abs_torque
            .psi
            .max(m.max_abs_torque.theta)
            .max(m.max_abs_torque.phi);
        outln(&format!(
            "{:<15} {:>8} {:>10.4} {:>10.4} {:>9.3} {:>9.3} {:>9.4} {:>10.4} {:>12.2} {:>8.3}  {}",
            f.label,
            f.outcome.rows,
            m.rms_position_error,
            m.max_position_error,
            m.max_abs_angle_deg.theta,
            m.max_abs_angle_deg.phi,
            m.max_abs_thrust_deviation,
            tau,
            m.cost_j,
            f.wall_time_s,
            f.outcome.status_message()
        ));
        if let Some(g) = m.max_position_deviation_during_gust {
            outln(&format!(
                "{:<15} max position deviation during the gust: {g:.4} m",
                ""
            ));
        }
        early |= !f.outcome.status.is_ok();
    }
    if early {
        outln("a simulation ended early: see the status above and in summary.json");
        return Ok(3);
    }
    Ok(0)
}
