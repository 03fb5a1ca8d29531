//! Figures and reports: panels of time series and 3D paths rendered to PNG and SVG
//! ([`plots`]), the figures of a run built from its columns ([`figures`], [`data`]), and
//! `quadctl report`: the figures and an offline `report.html` for folders written by
//! `quadctl run` ([`report`]).

pub mod data;
pub mod figures;
pub mod page;
pub mod plots;

use crate::output::{OutputDir, OutputError};
use data::{CsvError, Table};
use figures::Run;
use rayon::prelude::*;
use std::fmt::Write;
use std::path::{Path, PathBuf};

/// Why a report could not be made.
#[derive(Debug, thiserror::Error)]
pub enum ReportError {
    /// A file could not be read.
    #[error("cannot read {path}: {source}")]
    Read {
        /// The file.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
    /// A trajectory CSV is malformed.
    #[error("{path}: {error}")]
    Csv {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        error: CsvError,
    },
    /// A folder holds no run.
    #[error(
        "{0}: no run found (expected <label>/trajectory.csv beside scenario.toml, as written by `quadctl run`)"
    )]
    NoRuns(PathBuf),
    /// A folder holds `INCOMPLETE`: its run was interrupted or is still being written.
    #[error(
        "{0}: holds INCOMPLETE, so its run was interrupted (or is still being written) and is not a whole result; run it again to completion before drawing it"
    )]
    Incomplete(PathBuf),
    /// No folder was given.
    #[error("no folder given")]
    NoFolders,
    /// A figure could not be drawn.
    #[error(transparent)]
    Plot(#[from] plots::PlotError),
    /// The output could not be written.
    #[error(transparent)]
    Write(#[from] OutputError),
}

impl ReportError {
    /// Whether the error is about the input (exit code 2) rather than a failure while
    /// working (1).
    pub fn is_bad_input(&self) -> bool {
        match self {
            ReportError::Read { .. }
            | ReportError::Csv { .. }
            | ReportError::NoRuns(_)
            | ReportError::Incomplete(_)
            | ReportError::NoFolders => true,
            ReportError::Write(w) => w.is_bad_input(),
            ReportError::Plot(_) => false,
        }
    }
}

/// One run read back from a folder.
#[derive(Debug, Clone)]
pub struct LoadedRun {
    /// The run's columns and label.
    pub run: Run,
    /// The controller folder's name.
    pub controller: String,
    /// `summary.json`, when present and valid JSON.
    pub summary: Option<serde_json::Value>,
}

/// A folder written by `quadctl run`.
#[derive(Debug, Clone)]
pub struct Folder {
    /// Where it is.
    pub path: PathBuf,
    /// Scenario name (from `scenario.toml`, else the folder name).
    pub scenario: String,
    /// The scenario's description, if any.
    pub description: String,
    /// The runs, in the scenario's controller order where it can be read, else by name.
    pub runs: Vec<LoadedRun>,
    /// Remarks about what could not be read (shown in the report).
    pub notes: Vec<String>,
}

/// The largest `scenario.toml` or `summary.json` read (bytes): both are a few kilobytes.
pub const MAX_SMALL_FILE_BYTES: u64 = 16 << 20;

/// The largest `trajectory.csv` read (bytes): about 12 million rows of the 34 standard
/// columns; its columns take about half its size in memory.
pub const MAX_TRAJECTORY_BYTES: u64 = 4 << 30;

fn read(path: &Path, max: u64) -> Result<String, ReportError> {
    crate::output::folder::read_capped(path, max).map_err(|source| ReportError::Read {
        path: path.to_path_buf(),
        source,
    })
}

/// Reads a trajectory CSV of at most [`MAX_TRAJECTORY_BYTES`], line by line.
fn read_table(csv: &Path) -> Result<Table, ReportError> {
    use std::io::Read;
    let read_err = |source| ReportError::Read {
        path: csv.to_path_buf(),
        source,
    };
    let f = std::fs::File::open(csv).map_err(read_err)?;
    if f.metadata().is_ok_and(|m| m.len() > MAX_TRAJECTORY_BYTES) {
        return Err(read_err(std::io::Error::new(
            std::io::ErrorKind::FileTooLarge,
            format!(
                "larger than {} GiB, the most `quadctl report` reads",
                MAX_TRAJECTORY_BYTES >> 30
            ),
        )));
    }
    let mut capped = std::io::BufReader::with_capacity(1 << 16, f.take(MAX_TRAJECTORY_BYTES + 1));
    let table = Table::from_reader(&mut capped).map_err(|error| ReportError::Csv {
        path: csv.to_path_buf(),
        error,
    })?;
    if capped.into_inner().limit() == 0 {
        return Err(read_err(std::io::Error::new(
            std::io::ErrorKind::FileTooLarge,
            format!(
                "larger than {} GiB, the most `quadctl report` reads",
                MAX_TRAJECTORY_BYTES >> 30
            ),
        )));
    }
    Ok(table)
}

/// `m g` and the controller order from a scenario text: through the scenario loader, else
/// from the `[vehicle]` table directly (a scenario from another version).
fn scenario_facts(
    text: &str,
) -> (
    Option<f64>,
    Vec<String>,
    Option<String>,
    String,
    Option<String>,
) {
    match crate::scenario::Scenario::from_toml(text) {
        Ok(s) => (
            Some(s.model().params().hover_thrust()),
            s.controllers()
                .iter()
                .map(|c| c.label().to_string())
                .collect(),
            Some(s.name().to_string()),
            s.description().to_string(),
            None,
        ),
        Err(e) => {
            let v: Option<toml::Table> = text.parse().ok();
            let get = |t: &toml::Table, k: &str| t.get(k).and_then(|v| v.as_float());
            let hover = v.as_ref().and_then(|t| {
                let veh = t.get("vehicle")?.as_table()?;
                Some(get(veh, "mass")? * get(veh, "g").unwrap_or(9.81))
            });
            let name = v
                .as_ref()
                .and_then(|t| t.get("name")?.as_str().map(str::to_string));
            (
                hover,
                Vec::new(),
                name,
                String::new(),
                Some(format!(
                    "scenario.toml does not load in this version ({e}); runs ordered by name"
                )),
            )
        }
    }
}

/// Reads a folder written by `quadctl run`: `scenario.toml` and every `<label>/trajectory.csv`
/// (with its `summary.json`).
pub fn load_folder(path: &Path) -> Result<Folder, ReportError> {
    if path.join(crate::output::folder::INCOMPLETE).exists() {
        return Err(ReportError::Incomplete(path.to_path_buf()));
    }
    let scenario_path = path.join(crate::runner::SCENARIO_FILE);
    let scenario_text = match read(&scenario_path, MAX_SMALL_FILE_BYTES) {
        Ok(t) => Some(t),
        Err(ReportError::Read { source, .. }) if source.kind() == std::io::ErrorKind::NotFound => {
            None
        }
        Err(e) => return Err(e),
    };
    let mut notes = Vec::new();
    let (hover, order, name, description) = match &scenario_text {
        Some(t) => {
            let (h, o, n, d, note) = scenario_facts(t);
            notes.extend(note);
            (h, o, n, d)
        }
        None => {
            notes.push("no scenario.toml: u is drawn without subtracting m g".into());
            (None, Vec::new(), None, String::new())
        }
    };
    let entries = std::fs::read_dir(path).map_err(|source| ReportError::Read {
        path: path.to_path_buf(),
        source,
    })?;
    let mut dirs: Vec<String> = entries
        .filter_map(Result::ok)
        // Any entry under that name (a link to a device included) is a run to read, or refuse.
        .filter(|e| {
            std::fs::symlink_metadata(e.path().join(crate::runner::FLIGHT_FILES[0])).is_ok()
        })
        .filter_map(|e| e.file_name().to_str().map(str::to_string))
        .collect();
    dirs.sort_by_key(|d| {
        (
            order.iter().position(|o| o == d).unwrap_or(usize::MAX),
            d.clone(),
        )
    });
    if dirs.is_empty() {
        return Err(ReportError::NoRuns(path.to_path_buf()));
    }
    let runs = dirs
        .par_iter()
        .map(|d| {
            let [csv_name, summary_name, _] = crate::runner::FLIGHT_FILES;
            let csv = path.join(d).join(csv_name);
            let table = read_table(&csv)?;
            let summary_path = path.join(d).join(summary_name);
            let summary = match read(&summary_path, MAX_SMALL_FILE_BYTES) {
                Ok(t) => serde_json::from_str(&t).ok(),
                Err(ReportError::Read { source, .. })
                    if source.kind() == std::io::ErrorKind::NotFound =>
                {
                    None
                }
                Err(e) => return Err(e),
            };
            Ok(LoadedRun {
                run: Run {
                    label: d.clone(),
                    table,
                    hover_thrust: hover,
                },
                controller: d.clone(),
                summary,
            })
        })
        .collect::<Result<Vec<_>, ReportError>>()?;
    let folder_name = path
        .file_name()
        .and_then(|n| n.to_str())
        .unwrap_or("run")
        .to_string();
    Ok(Folder {
        path: path.to_path_buf(),
        scenario: name.unwrap_or(folder_name),
        description,
        runs,
        notes,
    })
}

/// The figures of a report on `runs` (labels already distinct), with captions.
pub fn report_figures(runs: &[&Run]) -> Vec<(plots::Figure, String)> {
    let n = runs.len();
    let which = if n == 1 {
        format!("the {} run", runs[0].label)
    } else {
        format!(
            "{} runs overlaid ({}: first solid, the others dashed)",
            n,
            runs.iter()
                .map(|r| r.label.as_str())
                .collect::<Vec<_>>()
                .join(", ")
        )
    };
    let mut out = vec![
        (
            figures::position("position", "Position", runs, n > 1),
            format!(
                "3D position of {which}, with the reference dashed grey, start (circle), end (triangle) and set-points (crosses); right: the x-y top view (equal scales) and the altitude against time{}.",
                if n > 1 {
                    "; then y(t), and the difference in y from the first run when it is below a pixel of that panel"
                } else {
                    ""
                }
            ),
        ),
        (
            figures::attitude("attitude", "Attitude", runs),
            format!("Yaw ψ, pitch θ and roll φ (deg) of {which}; yaw is drawn last (on top)."),
        ),
        (
            figures::inputs("inputs", "Inputs", runs),
            format!(
                "Thrust deviation u − m g (N) and the generalized torques τ_ψ, τ_θ, τ_φ (N m) of {which}; τ_ψ is drawn last."
            ),
        ),
        (
            figures::wind("wind", "Wind", runs),
            format!("Air velocity components that are not zero throughout (m/s), {which}."),
        ),
        (
            figures::position_error("position_error", "Position error", runs),
            format!("Euclidean position error |p − p_ref| (m) of {which}."),
        ),
    ];
    if let Some(f) = figures::lyapunov("lyapunov", "Lyapunov function", runs) {
        out.push((
            f,
            "The controller's Lyapunov function V (in the units of the cost J, not an energy) where it defines one (the energy-based law, eq. (10)); runs without one are left out.".into(),
        ));
    }
    if let Some(f) = figures::rotors("rotors", "Rotor speeds and saturation", runs) {
        out.push((
            f,
            "Rotor speeds (rad/s) and the saturation flag (1 when a rotor is at its limit) of the runs that logged them.".into(),
        ));
    }
    out
}

/// Settings of `quadctl report`.
#[derive(Debug, Clone)]
pub struct Options {
    /// Folders written by `quadctl run`.
    pub dirs: Vec<PathBuf>,
    /// Output folder.
    pub out: PathBuf,
    /// Write into a non-empty folder that holds no earlier quadctl result.
    pub force: bool,
}

/// What a report produced.
#[derive(Debug, Clone)]
pub struct ReportOutcome {
    /// Figure stems written.
    pub figures: Vec<String>,
    /// Runs drawn.
    pub runs: usize,
}

/// Reads the folders, draws the figures and writes them with `report.html` into `opts.out`.
pub fn report(opts: &Options) -> Result<ReportOutcome, ReportError> {
    if opts.dirs.is_empty() {
        return Err(ReportError::NoFolders);
    }
    // The output folder must not be one of the folders read: writing it would remove the runs
    // being drawn.
    if let Ok(out) = std::fs::canonicalize(&opts.out) {
        for d in &opts.dirs {
            if std::fs::canonicalize(d).is_ok_and(|d| d == out) {
                return Err(ReportError::Write(OutputError::IsInput {
                    path: opts.out.display().to_string(),
                    this: crate::output::folder::Writer::Report.name(),
                }));
            }
        }
    }
    let mut folders = opts
        .dirs
        .iter()
        .map(|d| load_folder(d))
        .collect::<Result<Vec<_>, _>>()?;
    // Labels: the controller's, prefixed with the folder's name when several folders are given.
    let several = folders.len() > 1;
    let mut runs: Vec<Run> = Vec::new();
    for (k, f) in folders.iter_mut().enumerate() {
        let stem = f
            .path
            .file_name()
            .and_then(|n| n.to_str())
            .map_or_else(|| format!("folder {}", k + 1), str::to_string);
        for r in &mut f.runs {
            // The columns move (a trajectory is held once); the folder keeps the rest.
            let mut run = Run {
                label: r.run.label.clone(),
                table: std::mem::take(&mut r.run.table),
                hover_thrust: r.run.hover_thrust,
            };
            if several {
                run.label = format!("{stem}/{}", run.label);
            }
            while runs.iter().any(|o| o.label == run.label) {
                run.label = format!("{} ({})", run.label, k + 1);
            }
            runs.push(run);
        }
    }
    let refs: Vec<&Run> = runs.iter().collect();
    let figs = report_figures(&refs);
    let planned: Vec<String> = figs
        .iter()
        .flat_map(|(f, _)| figure_files(&f.name))
        .chain(std::iter::once("report.html".to_string()))
        .collect();
    let dir = OutputDir::open(
        &opts.out,
        crate::output::folder::Writer::Report,
        opts.force,
        &planned,
    )?;
    let rendered = write_figures::<ReportError>(&dir, &figs)?;
    let html = report_page(&folders, &runs, &figs, &rendered);
    dir.write("report.html", html.as_bytes())?;
    dir.finish()?;
    Ok(ReportOutcome {
        figures: rendered.iter().map(|r| r.name.clone()).collect(),
        runs: runs.len(),
    })
}

/// The files a figure named `stem` is written to: its PNG and its SVG.
pub(crate) fn figure_files(stem: &str) -> [String; 2] {
    [format!("{stem}.png"), format!("{stem}.svg")]
}

/// Renders the figures (on all cores) and writes each to its [`figure_files`] in `dir`.
pub(crate) fn write_figures<E: From<plots::PlotError> + From<OutputError>>(
    dir: &OutputDir,
    figs: &[(plots::Figure, String)],
) -> Result<Vec<plots::Rendered>, E> {
    let rendered: Vec<plots::Rendered> = figs
        .par_iter()
        .map(|(f, _)| plots::render(f))
        .collect::<Result<_, _>>()?;
    for r in &rendered {
        let [png, svg] = figure_files(&r.name);
        dir.write(&png, &r.png)?;
        dir.write(&svg, r.svg.as_bytes())?;
    }
    Ok(rendered)
}

fn metric(s: &Option<serde_json::Value>, path: &str) -> f64 {
    let mut v = match s {
        Some(v) => v,
        None => return f64::NAN,
    };
    for k in path.split('.') {
        match v.get(k) {
            Some(c) => v = c,
            None => return f64::NAN,
        }
    }
    v.as_f64().unwrap_or(f64::NAN)
}

/// The robustness columns of the runs table: `summary.json` key and column title. All but
/// `max_tilt_deg` exist for the rigid-body plant only, and are shown when a run has them.
pub const RUN_ROBUSTNESS: [(&str, &str); 4] = [
    ("max_tilt_deg", "max tilt (deg)"),
    ("saturated_fraction", "saturated fraction"),
    ("thrust_to_weight", "thrust-to-weight"),
    ("peak_rotor_speed", "peak rotor speed (rad/s)"),
];

/// The `report.html` of `quadctl report`.
fn report_page(
    folders: &[Folder],
    runs: &[Run],
    figs: &[(plots::Figure, String)],
    rendered: &[plots::Rendered],
) -> String {
    use page::{esc, num};
    let mut h = page::head("quadctl report");
    let _ = writeln!(
        h,
        "<h1>quadctl report</h1>\n<p>Generated by quadctl {} (<code>quadctl report</code>) from {} folder{} written by <code>quadctl run</code>; {} run{}.</p>",
        env!("CARGO_PKG_VERSION"),
        folders.len(),
        if folders.len() == 1 { "" } else { "s" },
        runs.len(),
        if runs.len() == 1 { "" } else { "s" },
    );
    h.push_str("<h2>Folders</h2>\n<table id=\"folders\"><caption>Folders read</caption><tr><th class=\"l\">folder</th><th class=\"l\">scenario</th><th class=\"l\">description</th><th class=\"l\">runs</th><th class=\"l\">notes</th></tr>\n");
    for f in folders {
        let _ = writeln!(
            h,
            "<tr><td class=\"l\"><code>{}</code></td><td class=\"l\">{}</td><td class=\"l\">{}</td><td class=\"l\">{}</td><td class=\"l\">{}</td></tr>",
            esc(&f.path.display().to_string()),
            esc(&f.scenario),
            esc(&f.description),
            esc(&f
                .runs
                .iter()
                .map(|r| r.controller.as_str())
                .collect::<Vec<_>>()
                .join(", ")),
            esc(&f.notes.join("; "))
        );
    }
    h.push_str("</table>\n<h2>Runs</h2>\n<table id=\"runs\"><caption>Metrics of each run (from its summary.json; n/a where absent)</caption><tr><th class=\"l\">run</th><th class=\"l\">status</th><th>end time (s)</th><th>rows</th><th>RMS position error (m)</th><th>max position error (m)</th><th>final position error (m)</th><th>max |ψ| (deg)</th><th>max |θ| (deg)</th><th>max |φ| (deg)</th><th>max |u − m g| (N)</th><th>max |τ_ψ| (N m)</th><th>max |τ_θ| (N m)</th><th>max |τ_φ| (N m)</th><th>cost J</th>");
    let summaries: Vec<&Option<serde_json::Value>> = folders
        .iter()
        .flat_map(|f| f.runs.iter().map(|r| &r.summary))
        .collect();
    // The robustness columns of a rigid-body run, when any run has them.
    let rigid = summaries.iter().any(|s| {
        s.as_ref()
            .is_some_and(|v| v.get("saturated_fraction").is_some())
    });
    let extra: Vec<(&str, &str)> = RUN_ROBUSTNESS
        .iter()
        .copied()
        .filter(|(k, _)| rigid || *k == "max_tilt_deg")
        .collect();
    for (_, title) in &extra {
        let _ = write!(h, "<th>{}</th>", esc(title));
    }
    h.push_str("</tr>\n");
    for (run, s) in runs.iter().zip(summaries) {
        let status = s
            .as_ref()
            .and_then(|v| v.get("status_message")?.as_str().map(str::to_string))
            .unwrap_or_else(|| "n/a (no summary.json)".into());
        let _ = write!(
            h,
            "<tr><td class=\"l\">{}</td><td class=\"l\">{}</td>",
            esc(&run.label),
            esc(&status)
        );
        for k in [
            "end_time",
            "rows",
            "metrics.rms_position_error",
            "metrics.max_position_error",
            "metrics.final_position_error",
            "metrics.max_abs_angle_deg.psi",
            "metrics.max_abs_angle_deg.theta",
            "metrics.max_abs_angle_deg.phi",
            "metrics.max_abs_thrust_deviation",
            "metrics.max_abs_torque.psi",
            "metrics.max_abs_torque.theta",
            "metrics.max_abs_torque.phi",
            "metrics.cost_j",
        ]
        .into_iter()
        .chain(extra.iter().map(|(k, _)| *k))
        {
            let _ = write!(h, "<td>{}</td>", num(metric(s, k)));
        }
        h.push_str("</tr>\n");
    }
    h.push_str("</table>\n<h2>Figures</h2>\n");
    for ((_, caption), r) in figs.iter().zip(rendered) {
        page::figure(&mut h, &r.name, caption, &r.svg);
    }
    h.push_str("</body></html>\n");
    h
}
