//! Helpers shared by the integration-test crates, written once: the paper's scenario files,
//! the command-line runner, fresh temporary folders, the output readers and scenario edits.
//! Each crate declares it with `#[path = "../common/mod.rs"] mod common;`.

// Each crate uses a part of them.
#![allow(dead_code)]

pub mod browser;

use quadctl::runner::{self, Flight};
use quadctl::scenario::Scenario;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::sync::atomic::{AtomicUsize, Ordering};

/// The paper's case 1 (inspection, set-point steps) and case 2 (wind gust) scenario files.
pub const CASE1: &str = include_str!("../../scenarios/paper-case1-inspection.toml");
pub const CASE2: &str = include_str!("../../scenarios/paper-case2-wind-gust.toml");

/// The `quadctl` binary cargo built for these tests.
pub const EXE: &str = env!("CARGO_BIN_EXE_quadctl");

/// A command running the `quadctl` binary.
pub fn quadctl() -> Command {
    Command::new(EXE)
}

/// A fresh path `quadctl-TAG-PID-N` in the system's temporary folder, not created: unique in
/// the process (one binary runs the tests of many modules), removed if an earlier process of
/// the same id left it.
pub fn temp_path(tag: &str) -> PathBuf {
    static N: AtomicUsize = AtomicUsize::new(0);
    let n = N.fetch_add(1, Ordering::Relaxed);
    let d = std::env::temp_dir().join(format!("quadctl-{tag}-{}-{n}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

/// A fresh empty folder ([`temp_path`], created).
pub fn temp(tag: &str) -> PathBuf {
    let d = temp_path(tag);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// Exit code, stdout and stderr, for an assertion message.
pub fn show(o: &Output) -> String {
    format!(
        "exit {:?}\nstdout:\n{}\nstderr:\n{}",
        o.status.code(),
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    )
}

pub fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// `quadctl run FILE --out OUT EXTRA…`.
pub fn run_out(file: &Path, out: &Path, extra: &[&str]) -> Output {
    quadctl()
        .arg("run")
        .arg(file)
        .arg("--out")
        .arg(out)
        .args(extra)
        .output()
        .unwrap()
}

/// Writes `text` to DIR/scenario.toml and runs it into DIR/out with `extra` arguments.
pub fn run_text(dir: &Path, text: &str, extra: &[&str]) -> (Output, PathBuf) {
    let file = dir.join("scenario.toml");
    std::fs::write(&file, text).unwrap();
    let out = dir.join("out");
    (run_out(&file, &out, extra), out)
}

/// `base` with the first `from` replaced by `to` (which must be there).
pub fn edit(base: &str, from: &str, to: &str) -> String {
    assert!(base.contains(from), "{from:?} not in the base file");
    base.replacen(from, to, 1)
}

/// Case 2 shortened to `duration` seconds.
pub fn case2(duration: &str) -> String {
    edit(CASE2, "duration = 250.0", &format!("duration = {duration}"))
}

/// A CSV file as its header and rows of floats (every field must parse as a float and every
/// row must have the header's length).
pub fn csv_numbers(path: &Path) -> (Vec<String>, Vec<Vec<f64>>) {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    let header: Vec<String> = lines
        .next()
        .unwrap()
        .split(',')
        .map(str::to_string)
        .collect();
    let rows: Vec<Vec<f64>> = lines
        .map(|l| {
            l.split(',')
                .map(|f| {
                    f.parse::<f64>().unwrap_or_else(|_| {
                        panic!("{}: field {f:?} is not a float", path.display())
                    })
                })
                .collect()
        })
        .collect();
    for r in &rows {
        assert_eq!(r.len(), header.len());
    }
    (header, rows)
}

/// The index of column `name` in `header`.
pub fn col(header: &[String], name: &str) -> usize {
    header
        .iter()
        .position(|h| h == name)
        .unwrap_or_else(|| panic!("no column {name:?}"))
}

pub fn json(path: &Path) -> serde_json::Value {
    serde_json::from_slice(&std::fs::read(path).unwrap()).unwrap()
}

/// The flight of the one controller labelled `label`, in the library.
pub fn flight(s: &Scenario, label: &str) -> Flight {
    let d = s.select(Some(label));
    assert_eq!(d.len(), 1, "{label}");
    runner::fly(s, d[0])
}

/// Asserts that two rows of study metrics (in `study::run::METRICS` order, `None` where a
/// metric is undefined) agree: both undefined (`None` or NaN), or within 1e-9 relative (with
/// magnitudes below 1e-6 compared at 1e-6). `what` names the row in a failure. Returns how
/// many defined metrics were compared.
pub fn assert_metrics_match(got: &[Option<f64>], want: &[Option<f64>], what: &str) -> usize {
    assert_eq!(got.len(), want.len(), "{what}: metric count");
    let mut compared = 0;
    for (i, (a, b)) in got.iter().zip(want).enumerate() {
        let (a, b) = (a.unwrap_or(f64::NAN), b.unwrap_or(f64::NAN));
        let name = quadctl::study::run::METRICS[i];
        if a.is_nan() || b.is_nan() {
            assert!(a.is_nan() && b.is_nan(), "{what} {name}: {a} vs {b}");
            continue;
        }
        assert!(
            (a - b).abs() <= 1e-9 * a.abs().max(b.abs()).max(1e-6),
            "{what} {name}: {a:e} vs {b:e}"
        );
        compared += 1;
    }
    compared
}
