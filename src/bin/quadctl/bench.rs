//! `quadctl bench`.

use crate::common::{Failure, other, outln};

#[derive(clap::Args)]
pub struct Args {
    /// Print one JSON object instead of a table.
    #[arg(long)]
    json: bool,
}

pub fn main(a: Args) -> Result<u8, Failure> {
    let r = quadctl::bench::run();
    if a.json {
        outln(&serde_json::to_string_pretty(&r).map_err(other)?);
        return Ok(0);
    }
    if cfg!(debug_assertions) {
        outln("note: this is a debug build; build with --release for meaningful numbers");
    }
    outln("closed-loop RK4 steps (paper model, case 2 weights), single thread:");
    outln(&format!(
        "  {:<16} {:>14} {:>12} {:>16}",
        "controller", "steps/s", "ns/step", "ns/step no wind"
    ));
    for (name, sps) in &r.steps_per_second {
        outln(&format!(
            "  {:<16} {:>14.0} {:>12.1} {:>16.1}",
            name, sps, r.ns_per_step[name], r.ns_per_step_no_wind[name]
        ));
    }
    outln(&format!(
        "energy-based control evaluation: {:.1} ns",
        r.energy_control_ns
    ));
    outln(&format!(
        "Riccati solve, 12 states:        {:.1} us",
        r.care_us
    ));
    outln(&format!(
        "case-1 run, 25,000 steps:        {:.2} ms ({:.2} ms with CSV)",
        r.case1_run_ms, r.case1_run_with_csv_ms
    ));
    outln(&format!(
        "K_E sweep, 24 runs:              {:.1} ms on 1 thread, {:.1} ms on {} ({:.2}x)",
        r.sweep_ms_1_thread, r.sweep_ms_all_cores, r.cores, r.sweep_speedup
    ));
    outln(&format!("cores:                           {}", r.cores));
    Ok(0)
}
