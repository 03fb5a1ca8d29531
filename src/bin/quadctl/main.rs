//! The `quadctl` command-line tool.

use anyhow::Context;
use clap::{Parser, Subcommand, ValueEnum};
use quadctl::control::{ChannelPoles, Weights, design_lqr, hover_pole_placement};
use quadctl::model::{Params, Quadrotor, ThrustModel};
use quadctl::paper::printed as paper;
use quadctl::runner;
use quadctl::scenario::{ControllerSpec, LoadError, Scenario};
use std::path::{Path, PathBuf};
use std::process::ExitCode;

/// `println!` that ends the program quietly when stdout is closed (`quadctl gains | head`).
macro_rules! outln {
    ($($arg:tt)*) => {{
        use std::io::Write as _;
        let mut out = std::io::stdout().lock();
        if writeln!(out, $($arg)*).is_err() {
            std::process::exit(0);
        }
    }};
}

const EXIT_CODES: &str = "\
EXIT CODES:
  0  success
  1  any other failure (for example a disk that fills up while writing)
  2  bad input: a scenario, option or output folder is invalid; nothing was written
  3  a simulation ended early (diverged or hit the singularity guard); its CSV up to that
     point and a summary.json whose status says why and when were written";

#[derive(Parser)]
#[command(
    name = "quadctl",
    version,
    about = "Quadrotor control research toolbox: the energy-based sub-optimal controller of Munoz, \
             Santos, Castillo and Fantoni (ACC 2013), LQR and pole placement",
    after_help = EXIT_CODES
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Clone, Copy, ValueEnum)]
enum Format {
    Table,
    Json,
}

#[derive(Clone, Copy, ValueEnum)]
enum ThrustArg {
    Paper,
    RigidBody,
}

#[derive(Subcommand)]
enum Command {
    /// Print the LQR design for a set of weights: P12, P22, K, closed-loop poles, the Riccati
    /// residual, and the paper's printed P12/P22 beside the computed ones.
    #[command(after_help = EXIT_CODES)]
    Gains {
        /// Paper weights: case 1 (R = diag{1e4, 2e4, 4e4, 2e4}) or case 2 (R = 1e4 I).
        #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u8).range(1..=2), conflicts_with = "scenario")]
        case: u8,
        /// Take the model and weights from a scenario file instead.
        #[arg(long, value_name = "FILE")]
        scenario: Option<PathBuf>,
        /// Thrust model for --case (a scenario file names its own).
        #[arg(long, value_enum, default_value = "paper", conflicts_with = "scenario")]
        thrust_model: ThrustArg,
        /// Output format: a readable table, or one JSON object.
        #[arg(long, value_enum, default_value = "table")]
        format: Format,
    },
    /// Reproduce the paper: both experiments with every controller, a K_E sweep, figures 2-11
    /// (PNG and SVG), metrics.json, claims.json and a self-contained report.html.
    #[command(after_help = EXIT_CODES)]
    Reproduce {
        /// Output folder (created; a folder holding an earlier quadctl result is replaced
        /// file by file, any other non-empty folder needs --force).
        #[arg(long, value_name = "DIR", default_value = "results")]
        out: PathBuf,
        /// Write into a non-empty folder that does not hold a quadctl result.
        #[arg(long)]
        force: bool,
        /// Truncate every run at this many seconds (a quick look; the report says so).
        #[arg(long, value_name = "SECONDS")]
        duration: Option<f64>,
        /// K_E values of the sweep, comma-separated (default 0,0.5,1,2,3,5,7.5,10,15,20,25,30).
        #[arg(long, value_delimiter = ',', value_name = "LIST")]
        sweep: Option<Vec<f64>>,
    },
    /// Measure speed on this machine: closed-loop steps per second per controller, one
    /// control evaluation, the Riccati solve, and a whole case-1 run (release builds only give
    /// meaningful numbers).
    Bench {
        /// Print one JSON object instead of a table.
        #[arg(long)]
        json: bool,
    },
    /// Fly a scenario's controllers and write DIR/<controller>/trajectory.csv, summary.json and
    /// timing.json (see docs/outputs.md).
    #[command(after_help = EXIT_CODES)]
    Run {
        /// The scenario file (TOML; see docs/scenarios.md).
        scenario: PathBuf,
        /// Fly only this controller (with its default settings if the scenario does not list it).
        #[arg(long, value_parser = ["energy", "lqr", "pole-placement"])]
        controller: Option<String>,
        /// Output folder (default: a new folder under results/).
        #[arg(long, value_name = "DIR")]
        out: Option<PathBuf>,
        /// Write into a non-empty output folder.
        #[arg(long)]
        force: bool,
    },
}

/// An error with its exit code.
struct Failure {
    code: u8,
    error: anyhow::Error,
}

fn bad_input(error: anyhow::Error) -> Failure {
    Failure { code: 2, error }
}

fn other(error: anyhow::Error) -> Failure {
    Failure { code: 1, error }
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Gains {
            case,
            scenario,
            thrust_model,
            format,
        } => gains(case, scenario.as_deref(), thrust_model, format),
        Command::Run {
            scenario,
            controller,
            out,
            force,
        } => run(&scenario, controller.as_deref(), out, force),
        Command::Bench { json } => bench(json),
        Command::Reproduce {
            out,
            force,
            duration,
            sweep,
        } => reproduce(out, force, duration, sweep),
    };
    match result {
        Ok(code) => ExitCode::from(code),
        Err(f) => {
            if f.error.downcast_ref::<Rendered>().is_some() {
                eprintln!("error: {}", f.error);
            } else {
                eprintln!("error: {:#}", f.error);
            }
            ExitCode::from(f.code)
        }
    }
}

/// A failure whose message is already rendered (printed as is).
struct Rendered(String);

impl std::fmt::Debug for Rendered {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::fmt::Display for Rendered {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for Rendered {}

fn load_scenario(path: &Path) -> Result<Scenario, Failure> {
    match Scenario::load(path) {
        Ok((s, _)) => Ok(s),
        Err(e @ LoadError::Io { .. }) => Err(bad_input(anyhow::Error::new(e))),
        Err(LoadError::Scenario { path, text, error }) => Err(bad_input(anyhow::Error::new(
            Rendered(quadctl::scenario::diagnostic::render(&path, &text, &error)),
        ))),
    }
}

fn matrix_json<const R: usize, const C: usize>(
    m: &nalgebra::SMatrix<f64, R, C>,
) -> serde_json::Value {
    (0..R)
        .map(|i| (0..C).map(|j| m[(i, j)]).collect::<Vec<f64>>())
        .collect::<Vec<_>>()
        .into()
}

fn gains(
    case: u8,
    scenario: Option<&Path>,
    thrust: ThrustArg,
    format: Format,
) -> Result<u8, Failure> {
    let (model, weights, source) = match scenario {
        Some(path) => {
            let s = load_scenario(path)?;
            (
                s.model,
                s.weights,
                format!("scenario {} ({})", s.name(), path.display()),
            )
        }
        None => {
            let thrust_model = match thrust {
                ThrustArg::Paper => ThrustModel::Paper,
                ThrustArg::RigidBody => ThrustModel::RigidBody,
            };
            let model = Quadrotor::new(Params::PAPER, thrust_model).map_err(|e| other(e.into()))?;
            let w = if case == 1 {
                Weights::paper_case1()
            } else {
                Weights::paper_case2()
            };
            (model, w, format!("paper case {case} weights"))
        }
    };
    let design = design_lqr(&model, &weights)
        .map_err(|e| bad_input(anyhow::Error::new(e).context("LQR design failed")))?;
    let pp = hover_pole_placement(&model, &ChannelPoles::default())
        .map_err(|e| bad_input(anyhow::Error::new(e).context("pole placement failed")))?;
    let p12 = design.p.fixed_view::<6, 6>(0, 6).into_owned();
    let p22 = design.p.fixed_view::<6, 6>(6, 6).into_owned();
    match format {
        Format::Json => {
            let poles: Vec<[f64; 2]> = design
                .closed_loop_poles
                .iter()
                .map(|c| [c.re, c.im])
                .collect();
            let v = serde_json::json!({
                "P": matrix_json(&design.p),
                "P12": matrix_json(&p12),
                "P22": matrix_json(&p22),
                "K": matrix_json(&design.k),
                "closed_loop_poles": poles,
                "riccati_residual": design.residual,
                "pole_placement_K": matrix_json(&pp),
            });
            outln!(
                "{}",
                serde_json::to_string_pretty(&v)
                    .context("JSON")
                    .map_err(other)?
            );
        }
        Format::Table => print_gains_table(&source, &model, &design, &pp),
    }
    Ok(0)
}

fn print_gains_table(
    source: &str,
    model: &Quadrotor,
    design: &quadctl::linalg::riccati::Lqr<12, 4>,
    pp: &quadctl::control::Gain,
) {
    let p = &model.params;
    outln!("LQR design at hover for {source}");
    outln!(
        "model: m = {} kg, Ixx = {}, Iyy = {}, Izz = {} kg m^2, g = {} m/s^2, thrust model {}",
        p.mass,
        p.ixx,
        p.iyy,
        p.izz,
        p.g,
        model.thrust_model.name()
    );
    outln!("Riccati relative residual: {:.3e}\n", design.residual);
    let cmp = paper::compare_p(&design.p);
    for block in ["P12", "P22"] {
        outln!(
            "{block} (rows/cols x, y, z, psi, theta, phi): computed [printed in the paper], * = disagrees"
        );
        for i in 0..6 {
            let mut line = format!("  {:>5} ", paper::COORDS[i]);
            for j in 0..6 {
                let c = &cmp.iter().filter(|c| c.block == block).nth(i * 6 + j);
                if let Some(c) = c {
                    let flag = if c.agrees { ' ' } else { '*' };
                    line.push_str(&format!("{:>10.1} [{:>6}]{flag}", c.computed, c.printed));
                }
            }
            outln!("{line}");
        }
        outln!();
    }
    let bad: Vec<_> = cmp.iter().filter(|c| !c.agrees).collect();
    if bad.is_empty() {
        outln!("every entry rounds to the printed integer\n");
    } else {
        for c in bad {
            outln!(
                "disagrees: {}[{}, {}] computed {:.2}, printed {}, difference {:+.2}",
                c.block,
                c.row,
                c.col,
                c.computed,
                c.printed,
                c.difference
            );
        }
        outln!();
    }
    let names = quadctl::model::STATE_NAMES;
    for (title, k) in [
        ("LQR gain K (u = -K x)", &design.k),
        ("pole-placement gain K (SPEC 2.3 default poles)", pp),
    ] {
        outln!("{title}, columns {}", names.join(" "));
        for (i, input) in quadctl::model::INPUT_NAMES.iter().enumerate() {
            let row: Vec<String> = (0..12).map(|j| format!("{:>9.4}", k[(i, j)])).collect();
            outln!("  {input:>9} {}", row.join(" "));
        }
        outln!();
    }
    outln!("closed-loop poles of A - B K (LQR):");
    for c in &design.closed_loop_poles {
        if c.im == 0.0 {
            outln!("  {:>10.5}", c.re);
        } else {
            outln!("  {:>10.5} {:+.5}i", c.re, c.im);
        }
    }
}

fn default_out_dir(name: &str) -> PathBuf {
    let secs = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_secs())
        .unwrap_or(0);
    let mut dir = PathBuf::from("results").join(format!("{name}-{secs}"));
    let mut n = 1;
    while dir.exists() {
        dir = PathBuf::from("results").join(format!("{name}-{secs}-{n}"));
        n += 1;
    }
    dir
}

/// The file that marks a folder as holding a quadctl result (so it may be replaced).
const MARKER: &str = ".quadctl-output";

fn check_out_dir(dir: &Path, force: bool) -> Result<(), Failure> {
    if dir.exists() && !dir.join(MARKER).exists() {
        if !dir.is_dir() {
            return Err(bad_input(anyhow::anyhow!(
                "--out {}: exists and is not a folder",
                dir.display()
            )));
        }
        let non_empty = std::fs::read_dir(dir)
            .with_context(|| format!("cannot read output folder {}", dir.display()))
            .map_err(other)?
            .next()
            .is_some();
        if non_empty && !force {
            return Err(bad_input(anyhow::anyhow!(
                "--out {}: the folder is not empty and holds no earlier quadctl result; pass --force to write into it",
                dir.display()
            )));
        }
    }
    std::fs::create_dir_all(dir)
        .with_context(|| format!("cannot create output folder {}", dir.display()))
        .map_err(bad_input)?;
    std::fs::write(dir.join(MARKER), "written by quadctl\n")
        .with_context(|| format!("cannot write in output folder {}", dir.display()))
        .map_err(bad_input)
}

fn bench(json: bool) -> Result<u8, Failure> {
    let r = quadctl::bench::run();
    if json {
        outln!(
            "{}",
            serde_json::to_string_pretty(&r)
                .context("JSON")
                .map_err(other)?
        );
        return Ok(0);
    }
    if cfg!(debug_assertions) {
        outln!("note: this is a debug build; build with --release for meaningful numbers");
    }
    outln!("closed-loop RK4 steps (paper model, case 2 weights), single thread:");
    outln!(
        "  {:<16} {:>14} {:>12} {:>16}",
        "controller",
        "steps/s",
        "ns/step",
        "ns/step no wind"
    );
    for (name, sps) in &r.steps_per_second {
        outln!(
            "  {:<16} {:>14.0} {:>12.1} {:>16.1}",
            name,
            sps,
            r.ns_per_step[name],
            r.ns_per_step_no_wind[name]
        );
    }
    outln!(
        "energy-based control evaluation: {:.1} ns",
        r.energy_control_ns
    );
    outln!("Riccati solve, 12 states:        {:.1} us", r.care_us);
    outln!(
        "case-1 run, 25,000 steps:        {:.2} ms ({:.2} ms with CSV)",
        r.case1_run_ms,
        r.case1_run_with_csv_ms
    );
    outln!(
        "K_E sweep, 24 runs:              {:.1} ms on 1 thread, {:.1} ms on {} ({:.2}x)",
        r.sweep_ms_1_thread,
        r.sweep_ms_all_cores,
        r.cores,
        r.sweep_speedup
    );
    outln!("cores:                           {}", r.cores);
    Ok(0)
}

/// The marker left in an output folder while it is being written: a run that is killed leaves
/// it behind, so the folder says it is incomplete.
const INCOMPLETE: &str = "INCOMPLETE";

fn mark_incomplete(dir: &Path) -> Result<PathBuf, Failure> {
    let marker = dir.join(INCOMPLETE);
    std::fs::write(
        &marker,
        "quadctl is writing this folder (or was interrupted while writing it): its contents are not a complete result.\n",
    )
    .with_context(|| format!("cannot write in output folder {}", dir.display()))
    .map_err(other)?;
    Ok(marker)
}

fn finish_incomplete(marker: &Path) -> Result<(), Failure> {
    std::fs::remove_file(marker)
        .with_context(|| format!("cannot remove {}", marker.display()))
        .map_err(other)
}

fn reproduce(
    out: PathBuf,
    force: bool,
    duration: Option<f64>,
    sweep: Option<Vec<f64>>,
) -> Result<u8, Failure> {
    use std::io::IsTerminal;
    if let Some(d) = duration
        && !(d.is_finite() && d > 0.0)
    {
        return Err(bad_input(anyhow::anyhow!(
            "--duration {d}: must be a positive number of seconds"
        )));
    }
    let sweep = sweep.unwrap_or_else(|| quadctl::reproduce::DEFAULT_SWEEP.to_vec());
    if let Some(k) = sweep.iter().find(|k| !(k.is_finite() && **k >= 0.0)) {
        return Err(bad_input(anyhow::anyhow!(
            "--sweep {k}: K_E values must be finite and >= 0"
        )));
    }
    check_out_dir(&out, force)?;
    let incomplete = mark_incomplete(&out)?;
    let opts = quadctl::reproduce::Options {
        out: out.clone(),
        duration,
        sweep,
        progress: std::io::stderr().is_terminal(),
    };
    let outcome = quadctl::reproduce::reproduce(&opts).map_err(|e| other(e.into()))?;
    finish_incomplete(&incomplete)?;
    outln!(
        "wrote {} ({} figures, report.html, claims.json, metrics.json) in {:.2} s",
        out.display(),
        outcome.figures.len(),
        outcome.wall_time_s
    );
    for c in &outcome.claims {
        outln!("  claim {}: {:<14} {}", c.id, c.verdict.text(), c.claim);
    }
    let early = outcome
        .cases
        .iter()
        .flat_map(|c| &c.flights)
        .any(|f| !f.result.status.is_ok());
    Ok(if early { 3 } else { 0 })
}

fn run(path: &Path, only: Option<&str>, out: Option<PathBuf>, force: bool) -> Result<u8, Failure> {
    let mut scenario = load_scenario(path)?;
    if let Some(name) = only
        && !scenario.file.controllers.iter().any(|c| c.name() == name)
    {
        // Not in the file: fly it with its defaults on the scenario's model and weights.
        let spec = match name {
            "energy" => ControllerSpec::Energy {
                k_e: quadctl::control::EnergyBased::DEFAULT_K_E,
            },
            "lqr" => ControllerSpec::Lqr,
            _ => ControllerSpec::PolePlacement {
                poles: None,
                allow_unstable: false,
            },
        };
        eprintln!(
            "note: {} does not list `{name}`; flying it with its default settings",
            path.display()
        );
        scenario.file.controllers.push(spec);
    }
    // Design every controller before writing anything: a design failure is bad input.
    scenario
        .controllers(only)
        .map_err(|e| bad_input(anyhow::anyhow!("{}: {e}", path.display())))?;
    let dir = out.unwrap_or_else(|| default_out_dir(scenario.name()));
    check_out_dir(&dir, force)?;
    let incomplete = mark_incomplete(&dir)?;
    let flights = runner::fly_all(&scenario, only).map_err(|e| bad_input(e.into()))?;
    let mut early = false;
    outln!("scenario {} -> {}", scenario.name(), dir.display());
    outln!(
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
    );
    for f in &flights {
        runner::write_flight(&dir, &scenario, f).map_err(|e| other(e.into()))?;
        let m = &f.metrics;
        let tau = m
            .max_abs_torque
            .psi
            .max(m.max_abs_torque.theta)
            .max(m.max_abs_torque.phi);
        outln!(
            "{:<15} {:>8} {:>10.4} {:>10.4} {:>9.3} {:>9.3} {:>9.4} {:>10.4} {:>12.2} {:>8.3}  {}",
            f.controller,
            f.result.samples.len(),
            m.rms_position_error,
            m.max_position_error,
            m.max_abs_angle_deg.theta,
            m.max_abs_angle_deg.phi,
            m.max_abs_thrust_deviation,
            tau,
            m.cost_j,
            f.wall_time_s,
            f.result.status.describe()
        );
        if let Some(g) = m.max_position_deviation_during_gust {
            outln!(
                "{:<15} max position deviation during the gust: {g:.4} m",
                ""
            );
        }
        early |= !f.result.status.is_ok();
    }
    finish_incomplete(&incomplete)?;
    if early {
        outln!("a simulation ended early: see the status above and in summary.json");
        return Ok(3);
    }
    Ok(0)
}
