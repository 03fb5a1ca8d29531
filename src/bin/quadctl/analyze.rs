//! `quadctl analyze`.

use crate::common::{
    Failure, ScenarioOutput, bad_input, errln, load_scenario, other, outln, output_failure,
    overrides,
};
use quadctl::analyze::{self, Analysis};
use quadctl::output::OutputDir;
use quadctl::output::folder::{Writer, unique_folder};
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// The page every analysis folder holds.
const REPORT_FILE: &str = "report.html";

#[derive(clap::Args)]
pub struct Args {
    /// The scenario file (TOML; see docs/scenarios.md); its `[analysis]` table sets the ranges
    /// and criteria (docs/robustness.md).
    scenario: PathBuf,
    /// The analyses to run, comma-separated: margins (gain, phase, delay and disk margins of
    /// the loop broken at the plant input), roa (the region of attraction, sampled),
    /// worst-gust (the smallest gust peak that defeats each controller, per direction).
    #[arg(long, value_name = "LIST", default_value = "margins,roa,worst-gust")]
    what: String,
    #[command(flatten)]
    output: ScenarioOutput,
}

/// The analyses `--what` names, in their fixed order, each once.
fn parse_what(what: &str) -> Result<Vec<Analysis>, Failure> {
    let mut chosen = Vec::new();
    for name in what.split(',').map(str::trim) {
        let Some(a) = Analysis::from_name(name) else {
            return Err(bad_input(format!(
                "--what {what}: `{name}` is not an analysis; the analyses are {}",
                Analysis::names()
            )));
        };
        if !chosen.contains(&a) {
            chosen.push(a);
        }
    }
    chosen.sort();
    Ok(chosen)
}

pub fn main(a: Args) -> Result<u8, Failure> {
    let what = parse_what(&a.what)?;
    let sets = overrides(&a.output.set)?;
    let s = load_scenario(&a.scenario, &sets)?;
    let path = a.scenario.display().to_string();
    let dir_path = match a.output.out {
        Some(d) => d,
        None => unique_folder(Path::new("results"), &format!("{}-analysis", s.name()))
            .map_err(output_failure)?,
    };
    let mut planned: Vec<String> = what
        .iter()
        .map(|w| match w {
            Analysis::Margins => analyze::margins::FILE,
            Analysis::Roa => analyze::roa::FILE,
            Analysis::WorstGust => analyze::worst_gust::FILE,
        })
        .map(String::from)
        .collect();
    if what.contains(&Analysis::Roa) {
        planned.push(analyze::roa::TABLE_FILE.into());
    }
    planned.push(REPORT_FILE.into());
    let dir = OutputDir::open(&dir_path, Writer::Analyze, a.output.force, &planned)
        .map_err(output_failure)?;
    let fail = |e: analyze::AnalyzeError| match e {
        analyze::AnalyzeError::Unsupported(m) => bad_input(format!("{path}: {m}")),
        analyze::AnalyzeError::Numerical(m) => other(format!("{path}: {m}")),
    };
    let json = |e: serde_json::Error| other(format!("{path}: {e}"));
    let mut sections = Vec::new();
    for w in &what {
        let bar = Bar::new(w.name());
        let start = Instant::now();
        let progress = |done: u64, total: u64| bar.update(done, total);
        let (file, text, section) = match w {
            Analysis::Margins => {
                let r = analyze::margins::analyze(&s).map_err(fail)?;
                (
                    analyze::margins::FILE,
                    r.to_json().map_err(json)?,
                    r.html_section(),
                )
            }
            Analysis::Roa => {
                let r = analyze::roa::analyze(&s, &progress).map_err(fail)?;
                let table = dir
                    .claim_path(analyze::roa::TABLE_FILE)
                    .map_err(output_failure)?;
                r.write_table(&table)
                    .map_err(|e| other(format!("{}: {e}", table.display())))?;
                (
                    analyze::roa::FILE,
                    r.to_json().map_err(json)?,
                    r.html_section(),
                )
            }
            Analysis::WorstGust => {
                let r = analyze::worst_gust::analyze(&s, &progress).map_err(fail)?;
                (
                    analyze::worst_gust::FILE,
                    r.to_json().map_err(json)?,
                    r.html_section(),
                )
            }
        };
        let flights = bar.finish();
        errln(&format!(
            "analyze: {} done in {:.1} s{}",
            w.name(),
            start.elapsed().as_secs_f64(),
            if flights > 0 {
                format!(" ({flights} flights)")
            } else {
                String::new()
            }
        ));
        dir.write(file, text.as_bytes()).map_err(output_failure)?;
        sections.push(section);
    }
    let page = analyze::page::report_html(s.name(), &sections);
    dir.write(REPORT_FILE, page.as_bytes())
        .map_err(output_failure)?;
    dir.finish().map_err(output_failure)?;
    outln(&format!(
        "analysis of {} -> {}",
        s.name(),
        dir_path.display()
    ));
    Ok(0)
}

/// The progress of one analysis: a bar on a terminal, nothing otherwise (a line says when
/// each analysis starts and ends).
struct Bar {
    bar: Option<indicatif::ProgressBar>,
    done: std::sync::atomic::AtomicU64,
}

impl Bar {
    fn new(name: &str) -> Bar {
        errln(&format!("analyze: {name} ..."));
        let bar = std::io::stderr().is_terminal().then(|| {
            let b = indicatif::ProgressBar::with_draw_target(
                Some(0),
                indicatif::ProgressDrawTarget::stderr(),
            );
            if let Ok(style) = indicatif::ProgressStyle::with_template(
                "{msg} {bar:40} {pos}/{len} flights, ETA {eta}",
            ) {
                b.set_style(style);
            }
            b.set_message(name.to_string());
            b
        });
        Bar {
            bar,
            done: std::sync::atomic::AtomicU64::new(0),
        }
    }

    fn update(&self, done: u64, total: u64) {
        self.done
            .fetch_max(done, std::sync::atomic::Ordering::Relaxed);
        if let Some(b) = &self.bar {
            b.set_length(total.max(done));
            b.set_position(done);
        }
    }

    /// Clears the bar; the flights flown.
    fn finish(&self) -> u64 {
        if let Some(b) = &self.bar {
            b.finish_and_clear();
        }
        self.done.load(std::sync::atomic::Ordering::Relaxed)
    }
}
