//! The `quadctl` command-line tool: argument parsing and exit codes; each command lives in its
//! own module.

mod analyze;
mod bench;
mod common;
mod gains;
mod merge;
mod report;
mod reproduce;
mod run;
mod sweep;

use clap::{Parser, Subcommand};
use common::{EXIT_CODES, errln};
use std::process::ExitCode;

#[derive(Parser)]
#[command(
    name = "quadctl",
    version,
    about = "Quadrotor control research toolbox: the energy-based sub-optimal controller of Munoz, \
             Santos, Castillo and Fantoni (ACC 2013), LQR and pole placement",
    long_about = "Quadrotor control research toolbox: the energy-based sub-optimal controller of \
                  Munoz, Santos, Castillo and Fantoni (ACC 2013), LQR and pole placement, with a \
                  fixed-step closed-loop simulator.\n\n\
                  Start with `quadctl reproduce --out results` (the paper's experiments, figures \
                  and report), then `quadctl run scenarios/paper-case2-wind-gust.toml` to fly a \
                  scenario file (docs/scenarios.md) and `--set KEY=VALUE` to change any of its \
                  values without editing it.",
    after_help = EXIT_CODES
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Print the LQR design: P12, P22, K, closed-loop poles, the Riccati residual, the
    /// pole-placement gain and the energy law's damping bound; for the paper's case 1, the
    /// paper's printed P12/P22 beside the computed ones.
    #[command(after_help = EXIT_CODES)]
    Gains(gains::Args),
    /// Reproduce the paper: both experiments with every controller, a K_E sweep, figures 2-11
    /// (PNG and SVG), metrics.json, claims.json and a self-contained report.html.
    #[command(after_help = EXIT_CODES)]
    Reproduce(reproduce::Args),
    /// Measure speed on this machine: closed-loop steps per second per controller, one
    /// control evaluation, the Riccati solve, and a whole case-1 run (release builds only give
    /// meaningful numbers).
    Bench(bench::Args),
    /// Fly a scenario's controllers and write DIR/scenario.toml (the scenario as flown) and
    /// DIR/<label>/trajectory.csv, summary.json and timing.json (see docs/outputs.md).
    #[command(after_help = EXIT_CODES)]
    Run(run::Args),
    /// Run a study (docs/studies.md): a parameter grid and/or Monte Carlo over a base
    /// scenario, in parallel, resumable, shardable; writes DIR/runs.parquet, runs.csv,
    /// study.json and report.html.
    #[command(after_help = EXIT_CODES)]
    Sweep(sweep::Args),
    /// Join the shard folders of a study (`quadctl sweep --shard I/N`) into one study folder.
    #[command(after_help = EXIT_CODES)]
    Merge(merge::Args),
    /// Draw the figures (position, attitude, inputs, wind, position error, Lyapunov function,
    /// rotor speeds) and an offline report.html for folders written by `quadctl run`,
    /// overlaying their controllers.
    #[command(after_help = EXIT_CODES)]
    Report(report::Args),
    /// How robust a scenario's controllers are, in numbers: stability margins (gain, phase,
    /// delay, disk), the region of attraction (sampled), and the smallest gust peak that
    /// defeats each controller; writes margins.json, roa.json, worst_gust.json and report.html
    /// (see docs/robustness.md).
    #[command(after_help = EXIT_CODES)]
    Analyze(analyze::Args),
}

fn main() -> ExitCode {
    // Under a file-size limit (`ulimit -f`, as batch schedulers set) a write past it would
    // kill the process (SIGXFSZ) with its temporary left behind; ignored, the write fails with
    // EFBIG and is reported like a full disk (exit 1, INCOMPLETE kept, the temporary removed).
    // SAFETY: setting a signal's disposition to SIG_IGN before any thread starts.
    unsafe {
        libc::signal(libc::SIGXFSZ, libc::SIG_IGN);
    }
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Gains(a) => gains::main(a),
        Command::Run(a) => run::main(a),
        Command::Bench(a) => bench::main(a),
        Command::Reproduce(a) => reproduce::main(a),
        Command::Sweep(a) => sweep::main(a),
        Command::Merge(a) => merge::main(a),
        Command::Report(a) => report::main(a),
        Command::Analyze(a) => analyze::main(a),
    };
    match result {
        Ok(code) => ExitCode::from(code),
        Err(f) => {
            errln(&format!("error: {}", f.message()));
            ExitCode::from(f.code)
        }
    }
}
