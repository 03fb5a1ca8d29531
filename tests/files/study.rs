//! Studies: shards and merge, threads, resume after SIGKILL, the Parquet schema against the
//! CSV, bad keys and invalid samples, aggregates against closed forms, the shipped studies.

use crate::common::{assert_metrics_match, csv_numbers, quadctl, temp};
use parquet::basic::{LogicalType, Type as PhysicalType};
use parquet::file::reader::{FileReader, SerializedFileReader};
use parquet::record::Field;
use quadctl::study::{Adjust, RunOptions, Shard, Study, StudyError, merge, run_study};
use std::path::{Path, PathBuf};

fn case2() -> String {
    format!(
        "{}/scenarios/paper-case2-wind-gust.toml",
        env!("CARGO_MANIFEST_DIR")
    )
}

/// Writes a study file (the base scenario is case 2 unless the body names one).
fn study_file(dir: &Path, body: &str) -> PathBuf {
    let p = dir.join("s.toml");
    let text = if body.contains("scenario =") {
        body.to_string()
    } else {
        format!("scenario = {:?}\n{body}", case2())
    };
    std::fs::write(&p, text).unwrap();
    p
}

const SMALL: &str = r#"
name = "small"
controllers = ["energy", "lqr"]
compare = ["energy", "lqr"]
seed = 7
duration = 10.0
samples = 2
replicates = 2
seed_key = "simulation.seed"

[[grid]]
key = "wind.peak"
linspace = [1.0, 9.0, 3]

[[random]]
key = "vehicle.mass"
dist = "uniform"
low = -0.2
high = 0.2
relative = true
"#;

fn opts(out: &Path, shard: Shard, threads: Option<usize>) -> RunOptions {
    RunOptions {
        out: out.to_path_buf(),
        shard,
        threads,
        traces: false,
        progress: false,
        progress_every_s: quadctl::study::progress::PROGRESS_EVERY_S,
        force: false,
    }
}

/// A Parquet column: name, physical type, logical type, optional.
type ColumnInfo = (String, PhysicalType, Option<LogicalType>, bool);

/// Every row of a Parquet file as (column name, field) lists, plus the schema's columns.
fn read_parquet(p: &Path) -> (Vec<ColumnInfo>, Vec<Vec<Field>>) {
    let r = SerializedFileReader::new(std::fs::File::open(p).unwrap()).unwrap();
    let schema = r.metadata().file_metadata().schema_descr_ptr();
    let cols = schema
        .columns()
        .iter()
        .map(|c| {
            (
                c.name().to_string(),
                c.physical_type(),
                c.logical_type_ref().cloned(),
                c.self_type().is_optional(),
            )
        })
        .collect();
    let rows = r
        .get_row_iter(None)
        .unwrap()
        .map(|row| {
            row.unwrap()
                .get_column_iter()
                .map(|(_, f)| f.clone())
                .collect()
        })
        .collect();
    (cols, rows)
}

#[test]
fn shards_merged_equal_the_unsharded_run_and_threads_do_not_matter() {
    let d = temp("shards");
    let f = study_file(&d, SMALL);
    let study = Study::load(&f, Adjust::default()).unwrap();
    assert_eq!(study.layout.total, 12);
    let whole = d.join("whole");
    let s = run_study(&study, &opts(&whole, Shard::ALL, Some(2))).unwrap();
    assert_eq!((s.runs, s.runs_executed, s.runs_resumed), (24, 24, 0));
    let mut parts = Vec::new();
    for i in 1..=3 {
        let p = d.join(format!("shard{i}"));
        let shard = Shard { index: i, count: 3 };
        let r = run_study(&study, &opts(&p, shard, Some(1))).unwrap();
        assert_eq!(r.runs, 8, "12 samples in 3 equal slices, 2 controllers");
        parts.push(p);
    }
    // Shards given in any order.
    parts.reverse();
    let merged = d.join("merged");
    assert_eq!(merge(&parts, &merged).unwrap(), 24);
    for name in ["study.json", "runs.parquet", "runs.csv", "report.html"] {
        let a = std::fs::read(whole.join(name)).unwrap();
        let b = std::fs::read(merged.join(name)).unwrap();
        assert!(
            a == b,
            "{name} differs between the unsharded and the merged study"
        );
    }
    // The figures against the grid axis title it with the key's unit (before: `wind.peak`).
    let report = std::fs::read_to_string(whole.join("report.html")).unwrap();
    assert!(
        report.contains("wind.peak (m/s)"),
        "no x axis title `wind.peak (m/s)` in report.html"
    );
    let (_, rows_a) = read_parquet(&whole.join("runs.parquet"));
    let (_, rows_b) = read_parquet(&merged.join("runs.parquet"));
    assert_eq!(rows_a.len(), 24);
    assert_eq!(rows_a, rows_b);
    // Run index order, and the controllers of each sample adjacent.
    for (i, r) in rows_a.iter().enumerate() {
        assert_eq!(r[0], Field::ULong(i as u64));
        assert_eq!(r[1], Field::ULong(i as u64 / 2));
    }
    // One thread gives the same bytes as two.
    let one = d.join("one");
    run_study(&study, &opts(&one, Shard::ALL, Some(1))).unwrap();
    for name in ["study.json", "runs.parquet"] {
        assert!(
            std::fs::read(one.join(name)).unwrap() == std::fs::read(whole.join(name)).unwrap(),
            "{name}: 1 thread differs from 2"
        );
    }
    // A shard missing, or one given twice, is refused.
    let e = merge(&parts[..2], &d.join("m2")).unwrap_err();
    assert!(e.is_bad_input() && e.to_string().contains("missing"), "{e}");
    let e = merge(
        &[parts[0].clone(), parts[0].clone(), parts[1].clone()],
        &d.join("m3"),
    )
    .unwrap_err();
    assert!(e.to_string().contains("twice"), "{e}");
    // A journal of another study in the folder is refused.
    let other = Study::load(
        &f,
        Adjust {
            limit: Some(3),
            ..Adjust::default()
        },
    )
    .unwrap();
    let e = run_study(&other, &opts(&whole, Shard::ALL, Some(1))).unwrap_err();
    assert!(matches!(e, StudyError::ForeignJournal { .. }), "{e}");
}

#[test]
fn parquet_has_the_documented_schema_and_matches_the_csv() {
    let d = temp("schema");
    let body = SMALL.replace(
        "[[grid]]\nkey = \"wind.peak\"\nlinspace = [1.0, 9.0, 3]",
        "[[grid]]\nkey = \"wind.direction\"\nvalues = [[0.0, 1.0, 0.0], [1.0, 0.0, 0.0]]",
    );
    let f = study_file(&d, &body);
    let study = Study::load(
        &f,
        Adjust {
            limit: Some(4),
            ..Adjust::default()
        },
    )
    .unwrap();
    let out = d.join("out");
    run_study(&study, &opts(&out, Shard::ALL, None)).unwrap();
    let (cols, rows) = read_parquet(&out.join("runs.parquet"));
    let names: Vec<&str> = cols.iter().map(|c| c.0.as_str()).collect();
    assert_eq!(
        &names[..10],
        [
            "run",
            "sample",
            "controller",
            "wind.direction",
            "vehicle.mass",
            "simulation.seed",
            "status",
            "message",
            "end_time",
            "rms_position_error"
        ]
    );
    assert_eq!(names.len(), 9 + quadctl::study::METRICS.len());
    assert!(names.contains(&"max_abs_angle_deg.theta"));
    assert!(names.contains(&"max_position_deviation_during_gust"));
    let col = |n: &str| cols.iter().find(|c| c.0 == n).unwrap().clone();
    let (_, t, l, opt) = col("run");
    assert_eq!(t, PhysicalType::INT64);
    assert_eq!(l, Some(LogicalType::integer(64, false)));
    assert!(!opt);
    for n in ["controller", "wind.direction", "status", "message"] {
        let (_, t, l, opt) = col(n);
        assert_eq!(t, PhysicalType::BYTE_ARRAY, "{n}");
        assert_eq!(l, Some(LogicalType::String), "{n}");
        assert!(!opt, "{n}");
    }
    for n in ["vehicle.mass", "simulation.seed"] {
        let (_, t, _, opt) = col(n);
        assert_eq!((t, opt), (PhysicalType::DOUBLE, false), "{n}");
    }
    for n in ["end_time", "cost_j", "max_lyapunov", "steps"] {
        let (_, t, _, opt) = col(n);
        assert_eq!((t, opt), (PhysicalType::DOUBLE, true), "{n}");
    }
    // The CSV holds the same values.
    let mut rdr = csv::Reader::from_path(out.join("runs.csv")).unwrap();
    let header: Vec<String> = rdr.headers().unwrap().iter().map(str::to_string).collect();
    assert_eq!(header, names);
    let csv_rows: Vec<csv::StringRecord> = rdr.records().map(Result::unwrap).collect();
    assert_eq!(csv_rows.len(), rows.len());
    assert_eq!(rows.len(), 8);
    let mut nulls = 0;
    for (p, c) in rows.iter().zip(&csv_rows) {
        for (j, field) in p.iter().enumerate() {
            let text = &c[j];
            match field {
                Field::ULong(v) => assert_eq!(text.parse::<u64>().unwrap(), *v),
                Field::Str(s) => assert_eq!(text, s),
                Field::Double(v) => {
                    let x: f64 = text.parse().unwrap();
                    assert!(
                        x == *v || (x.is_nan() && v.is_nan()),
                        "{} {text} {v}",
                        names[j]
                    );
                }
                Field::Null => {
                    assert_eq!(text, "");
                    nulls += 1;
                }
                other => panic!("unexpected field {other:?}"),
            }
        }
        assert_eq!(p[3], Field::Str(c[3].to_string()));
    }
    // Case 2 has no Lyapunov function for LQR and a gust beyond the 10 s flights.
    assert!(nulls > 0);
    assert!(matches!(&rows[0][3], Field::Str(s) if s == "[0.0, 1.0, 0.0]"));
}

#[test]
fn unknown_key_fails_the_study_with_exit_2_naming_it() {
    let d = temp("unknown");
    let f = study_file(
        &d,
        "duration = 10.0\nsamples = 3\n[[random]]\nkey = \"vehicle.mas\"\ndist = \"uniform\"\nlow = 0.5\nhigh = 1.5\n",
    );
    let out = quadctl()
        .arg("sweep")
        .arg(&f)
        .arg("--out")
        .arg(d.join("out"))
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains("vehicle.mas"), "{err}");
    assert!(!d.join("out").join("runs.parquet").exists());
    // A study-file typo is reported at its line and column.
    let f = study_file(&d, "duration = 10.0\nsampels = 3\n");
    let out = quadctl().arg("sweep").arg(&f).output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains("s.toml:3:1"), "{err}");
}

#[test]
fn invalid_samples_are_rows_with_their_message() {
    let d = temp("invalid");
    // A wide normal on the mass: some draws are negative.
    let f = study_file(
        &d,
        "controllers = [\"lqr\"]\nduration = 2.0\nsamples = 24\n[[random]]\nkey = \"vehicle.mass\"\ndist = \"normal\"\nmean = 1.0\nstd = 2.0\n",
    );
    let study = Study::load(&f, Adjust::default()).unwrap();
    let rows = study.run_in_memory(0..24, Some(2)).unwrap();
    assert_eq!(rows.len(), 24);
    let bad: Vec<_> = rows
        .iter()
        .filter(|r| r.status == quadctl::study::RowStatus::Invalid)
        .collect();
    let good = rows.len() - bad.len();
    assert!(!bad.is_empty() && good > 0, "{} invalid of 24", bad.len());
    for r in &bad {
        let quadctl::study::KeyValue::Num(m) = r.keys[0] else {
            panic!("mass column")
        };
        assert!(
            m <= 0.0 || m.is_nan(),
            "a positive mass {m} was refused: {}",
            r.message
        );
        assert!(r.message.contains("vehicle.mass"), "{}", r.message);
        assert!(r.metrics.iter().all(Option::is_none));
    }
    for r in rows
        .iter()
        .filter(|r| r.status != quadctl::study::RowStatus::Invalid)
    {
        let quadctl::study::KeyValue::Num(m) = r.keys[0] else {
            panic!("mass column")
        };
        assert!(m > 0.0);
    }
}

/// Type-7 quantile, written independently of the library.
fn q7(mut v: Vec<f64>, p: f64) -> f64 {
    v.sort_by(|a, b| a.partial_cmp(b).unwrap());
    let h = (v.len() - 1) as f64 * p;
    let i = h.floor() as usize;
    let j = (i + 1).min(v.len() - 1);
    v[i] + (h - i as f64) * (v[j] - v[i])
}

#[test]
fn aggregates_equal_their_closed_forms() {
    let d = temp("agg");
    // `steps` (states of the run) is 100 d + 1 for a flight of d seconds at dt = 0.01: linear
    // in the drawn duration. `max_position_error` is the initial distance to the set point,
    // |(20, 20, 20)| = 20 √3 m, whatever the mass: constant.
    let f = study_file(
        &d,
        "controllers = [\"lqr\"]\nsamples = 40\n[[random]]\nkey = \"simulation.duration\"\ndist = \"choice\"\nvalues = [1.0, 2.0, 3.0, 5.0, 8.0]\n[[random]]\nkey = \"vehicle.mass\"\ndist = \"uniform\"\nlow = 0.8\nhigh = 1.2\n",
    );
    let study = Study::load(&f, Adjust::default()).unwrap();
    let out = d.join("out");
    run_study(&study, &opts(&out, Shard::ALL, None)).unwrap();
    let j: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("study.json")).unwrap()).unwrap();
    let cells = j["cells"].as_array().unwrap();
    assert_eq!(cells.len(), 1);
    let c = &cells[0]["controllers"][0];
    assert_eq!(c["count"], 40);
    assert_eq!(c["ok"], 40);
    // The durations drawn, from the CSV's key column.
    let mut rdr = csv::Reader::from_path(out.join("runs.csv")).unwrap();
    let durations: Vec<f64> = rdr
        .records()
        .map(|r| r.unwrap()[3].parse::<f64>().unwrap())
        .collect();
    assert_eq!(durations.len(), 40);
    let distinct: std::collections::BTreeSet<u64> = durations.iter().map(|d| *d as u64).collect();
    assert!(
        distinct.len() >= 3,
        "the draws cover the choices: {distinct:?}"
    );
    let steps: Vec<f64> = durations.iter().map(|d| 100.0 * d + 1.0).collect();
    let s = &c["metrics"]["steps"];
    let mean = steps.iter().sum::<f64>() / 40.0;
    let var = steps.iter().map(|x| (x - mean) * (x - mean)).sum::<f64>() / 39.0;
    let close = |a: &serde_json::Value, b: f64| {
        let a = a.as_f64().unwrap();
        assert!((a - b).abs() <= 1e-9 * b.abs().max(1.0), "{a} vs {b}");
    };
    close(&s["mean"], mean);
    close(&s["std"], var.sqrt());
    close(&s["min"], q7(steps.clone(), 0.0));
    close(&s["p5"], q7(steps.clone(), 0.05));
    close(&s["p50"], q7(steps.clone(), 0.5));
    close(&s["p95"], q7(steps.clone(), 0.95));
    close(&s["max"], q7(steps.clone(), 1.0));
    let m = &c["metrics"]["max_position_error"];
    let expect = 20.0 * 3f64.sqrt();
    for k in ["mean", "min", "p5", "p50", "p95", "max"] {
        close(&m[k], expect);
    }
    assert!(m["std"].as_f64().unwrap() < 1e-12);
}

#[cfg(unix)]
#[test]
fn a_killed_study_resumes_without_running_a_row_twice() {
    let d = temp("resume");
    let f = study_file(
        &d,
        "controllers = [\"energy\", \"lqr\"]\nduration = 50.0\nsamples = 200\nseed_key = \"simulation.seed\"\n[[random]]\nkey = \"wind.peak\"\ndist = \"uniform\"\nlow = 1.0\nhigh = 9.0\n",
    );
    let out = d.join("out");
    let journal = out.join(".runs.journal");
    let mut child = quadctl()
        .arg("sweep")
        .arg(&f)
        .arg("--threads")
        .arg("1")
        .arg("--out")
        .arg(&out)
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let rows_seen = loop {
        let lines = std::fs::read_to_string(&journal)
            .map(|t| t.lines().count())
            .unwrap_or(0);
        if lines > 1 {
            break lines - 1;
        }
        if let Some(status) = child.try_wait().unwrap() {
            panic!("the sweep ended ({status}) before any row was journaled");
        }
        std::thread::sleep(std::time::Duration::from_millis(10));
    };
    child.kill().unwrap(); // SIGKILL
    child.wait().unwrap();
    assert!(
        out.join("INCOMPLETE").exists(),
        "the study was killed before it finished"
    );
    assert!(!out.join("runs.parquet").exists());
    let again = quadctl()
        .arg("sweep")
        .arg(&f)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&again.stderr);
    assert!(again.status.success(), "{err}");
    let num = |what: &str| -> u64 {
        let i = err.find(what).unwrap_or_else(|| panic!("{what} in {err}"));
        err[..i]
            .trim_end()
            .rsplit([' ', '('])
            .next()
            .unwrap()
            .parse()
            .unwrap()
    };
    let (executed, resumed) = (num(" executed"), num(" resumed"));
    assert_eq!(executed + resumed, 400, "{err}");
    assert!(executed > 0, "the kill came before the end: {err}");
    // Every complete sample seen in the journal at the kill is kept (rows come in pairs).
    assert!(
        resumed >= (rows_seen as u64 / 2) * 2 && resumed > 0,
        "{err}"
    );
    assert!(!out.join("INCOMPLETE").exists());
    // The same result as an uninterrupted run.
    let study = Study::load(&f, Adjust::default()).unwrap();
    let clean = d.join("clean");
    run_study(&study, &opts(&clean, Shard::ALL, None)).unwrap();
    for name in ["study.json", "runs.parquet", "runs.csv"] {
        assert!(
            std::fs::read(out.join(name)).unwrap() == std::fs::read(clean.join(name)).unwrap(),
            "{name} differs after resuming"
        );
    }
    // Re-running a finished study flies nothing.
    let third = quadctl()
        .arg("sweep")
        .arg(&f)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    let err3 = String::from_utf8_lossy(&third.stderr);
    assert!(err3.contains("(0 executed, 400 resumed)"), "{err3}");
}

/// Without a terminal, progress is a plain line at most every `--progress-every` seconds.
#[test]
fn progress_without_a_terminal_is_a_line_at_most_every_interval() {
    let d = temp("progress");
    let f = study_file(
        &d,
        "controllers = [\"energy\", \"lqr\"]\nduration = 50.0\nsamples = 60\nseed_key = \"simulation.seed\"\n[[random]]\nkey = \"wind.peak\"\ndist = \"uniform\"\nlow = 1.0\nhigh = 9.0\n",
    );
    let every = 0.1;
    let o = sweep_cli(
        &f,
        &d.join("out"),
        &["--threads", "1", "--progress-every", "0.1"],
    );
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    // `sweep: K/120 runs (P %), R runs/s, E s elapsed, about L left`
    let lines: Vec<&str> = err.lines().filter(|l| l.contains("/120 runs (")).collect();
    assert!(!lines.is_empty(), "no progress line:\n{err}");
    let elapsed: Vec<f64> = lines
        .iter()
        .map(|l| {
            let e = l.split(", ").find(|p| p.ends_with(" elapsed")).unwrap();
            let (v, unit) = e.trim_end_matches(" elapsed").split_once(' ').unwrap();
            v.parse::<f64>().unwrap() * if unit == "min" { 60.0 } else { 1.0 }
        })
        .collect();
    assert!(elapsed[0] >= every * 0.999, "{err}");
    for w in elapsed.windows(2) {
        // Printed to 4 significant digits: a rounding slack.
        assert!(
            w[1] - w[0] >= every * 0.98,
            "lines closer than {every} s:\n{err}"
        );
    }
    // A small study prints no estimate.
    assert!(!err.contains("runs to fly"), "{err}");
    assert!(err.contains("sweep: 120 runs (120 executed"), "{err}");
    let bad = sweep_cli(&f, &d.join("bad"), &["--progress-every", "0"]);
    assert_eq!(bad.status.code(), Some(2));
}

/// A study of more than 10^4 runs prints its run count and an estimated time before flying;
/// Ctrl-C (SIGINT) says the study is resumable, with the same command, and exits 130.
#[cfg(unix)]
#[test]
fn a_large_study_estimates_its_time_and_ctrl_c_says_how_to_resume() {
    use std::io::Read;
    let d = temp("estimate");
    let f = study_file(
        &d,
        "controllers = [\"energy\", \"lqr\"]\nduration = 1.0\nsamples = 6000\nseed_key = \"simulation.seed\"\n[[random]]\nkey = \"wind.peak\"\ndist = \"uniform\"\nlow = 1.0\nhigh = 9.0\n",
    );
    let out = d.join("out dir");
    let mut child = quadctl()
        .arg("sweep")
        .arg(&f)
        .args(["--threads", "1", "--out"])
        .arg(&out)
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let mut stderr = child.stderr.take().unwrap();
    // Read until the estimate is printed, then interrupt.
    let mut err = String::new();
    let mut buf = [0u8; 4096];
    while !err.contains("for the rest on 1 thread") {
        let n = stderr.read(&mut buf).unwrap();
        assert!(n > 0, "the sweep ended before its estimate:\n{err}");
        err.push_str(&String::from_utf8_lossy(&buf[..n]));
    }
    // SAFETY: signalling the child we started.
    assert_eq!(unsafe { libc::kill(child.id() as i32, libc::SIGINT) }, 0);
    stderr.read_to_string(&mut err).unwrap();
    let status = child.wait().unwrap();
    assert_eq!(status.code(), Some(130), "{err}");
    let first = err.lines().next().unwrap_or_default();
    assert!(
        first.starts_with("sweep: 12000 runs to fly (6000 samples x 2 controllers)"),
        "{err}"
    );
    let estimate = err.lines().nth(1).unwrap_or_default();
    assert!(
        estimate.starts_with("sweep: the first 4 samples took ") && estimate.contains(": about "),
        "{err}"
    );
    assert!(err.contains("is resumable"), "{err}");
    // The same command, the folder with a space quoted for the shell.
    let command = format!(
        "  quadctl sweep {} --threads 1 --out '{}'",
        f.display(),
        out.display()
    );
    assert!(
        err.lines().any(|l| l == command),
        "{command:?} not in:\n{err}"
    );
    assert!(out.join("INCOMPLETE").exists());
    assert!(
        std::fs::read_to_string(out.join(".runs.journal"))
            .unwrap()
            .lines()
            .count()
            > 1,
        "the pilot's rows are journaled"
    );
}

#[test]
fn shipped_studies_run_reduced() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("studies");
    let mut names: Vec<PathBuf> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "toml"))
        .collect();
    names.sort();
    assert!(names.len() >= 4, "{names:?}");
    for p in &names {
        let full = Study::load(p, Adjust::default()).unwrap();
        let reduced = Study::load(
            p,
            Adjust {
                limit: Some(2),
                duration: Some(5.0),
                ..Adjust::default()
            },
        )
        .unwrap();
        let rows = reduced.run_in_memory(0..2, None).unwrap();
        assert_eq!(rows.len(), 2 * reduced.layout.controllers.len());
        assert!(
            rows.iter()
                .all(|r| r.status == quadctl::study::RowStatus::Ok),
            "{}: {:?}",
            p.display(),
            rows.iter().map(|r| &r.message).collect::<Vec<_>>()
        );
        let name = p.file_stem().unwrap().to_string_lossy().into_owned();
        match name.as_str() {
            "claim4-gust" => assert_eq!(full.layout.total, 6 * 3 * 5 * 2),
            "mass-uncertainty" => {
                assert_eq!(full.layout.total, 1000);
                assert_eq!(full.file.design, quadctl::study::DesignMode::Nominal);
            }
            n if n.starts_with("ke-tuning") => {
                // 10^(-2 + 0.2 i), i = 0..=25.
                assert_eq!(full.layout.total, 26);
                let v = &full.layout.grid[0].1;
                assert_eq!(v[0].as_float(), Some(0.01));
                assert_eq!(v[25].as_float(), Some(1000.0));
                assert!((v[10].as_float().unwrap() - 1.0).abs() < 1e-12);
                assert!((v[15].as_float().unwrap() - 10.0).abs() < 1e-11);
                assert!((v[1].as_float().unwrap() - 10f64.powf(-1.8)).abs() < 1e-15);
            }
            n if n.starts_with("geometric-vs-energy-") => {
                // Every law of the base scenario, the energy law compared with the geometric.
                assert_eq!(
                    full.layout.controllers,
                    [
                        "energy",
                        "lqr",
                        "pole-placement",
                        "geometric",
                        "geometric-no-ff"
                    ]
                );
                assert_eq!(full.file.compare, ["energy", "geometric"]);
                if n == "geometric-vs-energy-gust-lee" {
                    // 7 gust peaks × 3 directions × 2 weights (Bryson's, the paper's).
                    assert_eq!(full.layout.total, 42);
                } else if n == "geometric-vs-energy-gust-crazyflie" {
                    // 7 gust peaks × 3 directions.
                    assert_eq!(full.layout.total, 21);
                } else {
                    assert!(n.starts_with("geometric-vs-energy-tilt-"), "{n}");
                    // Rolls 0 … 165° by 15°, Lee's 178.2° and the exactly inverted 180°, in
                    // still air and with the tilt envelope off.
                    assert_eq!(full.layout.total, 14);
                    let v = &full.layout.grid[0].1;
                    let roll = |i: usize| match &v[i] {
                        toml::Value::Array(a) => a[2].as_float().unwrap(),
                        other => panic!("{other:?}"),
                    };
                    assert_eq!(roll(0), 0.0);
                    assert!((roll(12) - 3.110187274829728).abs() < 1e-15);
                    assert_eq!(roll(13), std::f64::consts::PI);
                    assert_eq!(
                        full.file.set.get("envelope.max_tilt_deg"),
                        Some(&toml::Value::String("off".into()))
                    );
                }
            }
            other => panic!("unexpected study {other}"),
        }
    }
}

#[test]
fn nominal_design_flies_the_base_design_in_the_perturbed_vehicle() {
    // With design = "nominal" the LQR gain is the base vehicle's: a heavier vehicle flown by
    // it differs from the same vehicle flown by its own design.
    let d = temp("nominal");
    let body = "controllers = [\"lqr\"]\nduration = 10.0\n[[grid]]\nkey = \"vehicle.mass\"\nvalues = [1.0, 1.5]\n";
    let own = Study::load(&study_file(&d, body), Adjust::default()).unwrap();
    let own_rows = own.run_in_memory(0..2, Some(1)).unwrap();
    let nominal = Study::load(
        &study_file(&d, &format!("design = \"nominal\"\n{body}")),
        Adjust::default(),
    )
    .unwrap();
    let nom_rows = nominal.run_in_memory(0..2, Some(1)).unwrap();
    // Mass 1.0 is the base vehicle: the same flight either way.
    assert_eq!(own_rows[0].metrics, nom_rows[0].metrics);
    assert_ne!(own_rows[1].metrics, nom_rows[1].metrics);
}

#[test]
fn claim4_small_gives_a_consistent_heat_map_and_verdict() {
    let case2 = quadctl::scenario::Scenario::load(Path::new(&case2()), &[]).unwrap();
    let r = quadctl::reproduce::claim4::claim4_small(&case2, None).unwrap();
    assert_eq!(r.cells.len(), 2 * 2 * 5 * 2);
    assert_eq!(r.cells_holding, r.cells.iter().filter(|c| c.holds).count());
    assert_eq!(r.holds_somewhere, r.cells_holding > 0);
    for c in &r.cells {
        if let (Some(e), Some(l), Some(ratio)) = (c.energy, c.lqr, c.ratio) {
            assert!((ratio - e / l).abs() <= 1e-12 * ratio.abs());
            assert_eq!(c.holds, ratio <= 0.5);
        }
    }
    // K_E changes only the energy law: LQR's deviation is the same across K_E.
    let mut compared = 0;
    for a in &r.cells {
        for b in &r.cells {
            if a.peak == b.peak
                && a.direction == b.direction
                && a.thrust_model == b.thrust_model
                && a.k_e != b.k_e
                && a.lqr.is_some()
            {
                assert_eq!(a.lqr, b.lqr);
                compared += 1;
            }
        }
    }
    assert!(compared > 0);
    // K_E = 0 makes the energy law the LQR law at level attitude (docs/model.md §4.1): off
    // level they differ (a lot in the 15 m/s gust), so in the paper's 4.5 m/s gust the
    // deviations agree to 0.1 %.
    let ke0: Vec<_> = r
        .cells
        .iter()
        .filter(|c| c.k_e == 0.0 && c.peak == 4.5 && c.ratio.is_some())
        .collect();
    assert!(!ke0.is_empty());
    for c in ke0 {
        assert!((c.ratio.unwrap() - 1.0).abs() < 1e-3, "{c:?}");
    }
    assert!(r.verdict.contains("claim 4"));
}

/// A study's rows (flown in SIMD lanes) against the same points flown one by one by
/// `quadctl run`'s engine: every metric within 1e-9 relative, statuses and end times equal.
#[test]
fn sweep_rows_in_lanes_equal_single_runs_of_their_points() {
    rows_equal_single_runs(false);
}

/// The same with `design = "nominal"`: the lanes fly the base design's law (its model's mass
/// and inertia) in each sample's perturbed vehicle.
#[test]
fn nominal_sweep_rows_in_lanes_equal_single_runs_of_their_points() {
    rows_equal_single_runs(true);
}

fn rows_equal_single_runs(nominal: bool) {
    use quadctl::scenario::{Override, Scenario};
    let d = temp("lanes");
    let body = format!(
        "{}controllers = [\"energy\", \"lqr\"]\nduration = 20.0\n[[grid]]\nkey = \"wind.peak\"\nvalues = [0.0, 3.0, 6.0]\n[[grid]]\nkey = \"vehicle.mass\"\nvalues = [0.8, 1.0, 1.3]\n[[grid]]\nkey = \"wind.onset\"\nvalues = [2.0]\n",
        if nominal {
            "design = \"nominal\"\n"
        } else {
            ""
        }
    );
    let body = body.as_str();
    let study = Study::load(&study_file(&d, body), Adjust::default()).unwrap();
    let rows = study.run_in_memory(0..9, Some(2)).unwrap();
    assert_eq!(rows.len(), 18);
    let base = Scenario::from_toml(&std::fs::read_to_string(case2()).unwrap()).unwrap();
    let mut compared = 0;
    for r in &rows {
        let num = |i: usize| match r.keys[i] {
            quadctl::study::KeyValue::Num(v) => v,
            _ => panic!("numeric key"),
        };
        let ovs = [
            Override::new("wind.peak", toml::Value::Float(num(0))).unwrap(),
            Override::new("vehicle.mass", toml::Value::Float(num(1))).unwrap(),
            Override::new("wind.onset", toml::Value::Float(num(2))).unwrap(),
        ];
        let s = base
            .with_overrides(&ovs)
            .unwrap()
            .with_duration(20.0)
            .unwrap();
        let designs = if nominal { base.designs() } else { s.designs() };
        let design = designs.iter().find(|x| x.label == r.controller).unwrap();
        let single = quadctl::runner::fly_metrics(&s, design).outcome;
        assert_eq!(r.status, quadctl::study::RowStatus::Ok, "{}", r.message);
        assert!(single.status.is_ok());
        assert_eq!(r.end_time, Some(single.end_time));
        let want = quadctl::study::run::metric_values(&single, &s);
        let what = format!("{} sample {}", r.controller, r.sample);
        compared += assert_metrics_match(&r.metrics, &want, &what);
    }
    assert!(compared >= 18 * 15, "{compared}");
}

/// Every row of a sweep over `key` in `scenario` (flown four at a time in the engine's lanes)
/// against the same point flown alone by `quadctl run`'s engine: statuses and end times
/// equal, every metric within 1e-9 relative. Returns the rows compared.
fn grid_rows_equal_single_runs(
    scenario: &str,
    controllers: &[&str],
    key: &str,
    values: &[f64],
) -> usize {
    use quadctl::scenario::{Override, Scenario};
    let d = temp(&format!("lanes-{}", controllers.join("-")));
    let scen = format!("{}/scenarios/{scenario}", env!("CARGO_MANIFEST_DIR"));
    let body = format!(
        "scenario = {scen:?}\ncontrollers = {controllers:?}\nduration = 1.0\n[[grid]]\nkey = {key:?}\nvalues = {values:?}\n"
    );
    let study = Study::load(&study_file(&d, &body), Adjust::default()).unwrap();
    let n = values.len() as u64;
    let rows = study.run_in_memory(0..n, Some(2)).unwrap();
    assert_eq!(rows.len(), values.len() * controllers.len());
    let base = Scenario::from_toml(&std::fs::read_to_string(&scen).unwrap()).unwrap();
    let mut compared = 0;
    for r in &rows {
        let v = match r.keys[0] {
            quadctl::study::KeyValue::Num(v) => v,
            _ => panic!("numeric key"),
        };
        let s = base
            .with_overrides(&[Override::new(key, toml::Value::Float(v)).unwrap()])
            .unwrap()
            .with_duration(1.0)
            .unwrap();
        let design = s
            .designs()
            .iter()
            .find(|x| x.label == r.controller)
            .unwrap();
        let single = quadctl::runner::fly_metrics(&s, design).outcome;
        assert_eq!(
            r.status,
            quadctl::study::RowStatus::of(&single.status),
            "{scenario} {} {v}: {}",
            r.controller,
            r.message
        );
        assert_eq!(r.end_time, Some(single.end_time));
        let want = quadctl::study::run::metric_values(&single, &s);
        let what = format!("{scenario} {} {key} = {v}", r.controller);
        compared += assert_metrics_match(&r.metrics, &want, &what);
    }
    compared
}

/// Four rigid-body flights with sensors fly together in the engine's lanes
/// (`runner::fly_batch` accepts them: one batch key), each with the outcome it gets alone.
#[test]
fn rigid_body_flights_share_lanes_and_keep_their_single_outcomes() {
    use quadctl::scenario::{Override, Scenario};
    let scen = format!(
        "{}/scenarios/crazyflie-hover-gust.toml",
        env!("CARGO_MANIFEST_DIR")
    );
    let base = Scenario::from_toml(&std::fs::read_to_string(&scen).unwrap()).unwrap();
    let set: Vec<Scenario> = [0.5, 1.0, 1.5, 2.0]
        .iter()
        .map(|p| {
            base.with_overrides(&[Override::new("wind.peak", toml::Value::Float(*p)).unwrap()])
                .unwrap()
                .with_duration(0.5)
                .unwrap()
        })
        .collect();
    assert!(set[0].rigid_body().is_some() && set[0].sensors().is_some());
    let items: Vec<_> = set
        .iter()
        .map(|s| (s, s.designs().iter().find(|d| d.label == "energy").unwrap()))
        .collect();
    let keys: Vec<_> = items
        .iter()
        .map(|(s, d)| quadctl::runner::batch_key(s, d))
        .collect();
    assert!(keys.iter().all(|k| keys[0].matches(k).is_ok()));
    let mut sinks = vec![quadctl::sim::Discard; 4];
    let outs = quadctl::runner::fly_batch(&items, &mut sinks).expect("one batch");
    assert_eq!(outs.len(), 4);
    for ((s, d), o) in items.iter().zip(outs) {
        let Ok(o) = o;
        let single = quadctl::runner::fly_metrics(s, d).outcome;
        assert_eq!(o.status, single.status);
        assert_eq!(o.rows, single.rows);
        assert_eq!(o.rotors, single.rotors);
        assert_eq!(
            quadctl::study::run::metric_values(&o, s),
            quadctl::study::run::metric_values(&single, s)
        );
    }
    // A model-plant flight does not share a rigid body's batch.
    let model = set[0]
        .with_overrides(&[
            Override::new("plant.kind", toml::Value::String("model".into())).unwrap(),
        ])
        .unwrap();
    let md = model
        .designs()
        .iter()
        .find(|d| d.label == "energy")
        .unwrap();
    assert!(
        keys[0]
            .matches(&quadctl::runner::batch_key(&model, md))
            .is_err()
    );
}

/// Rigid-body sweeps fly in lanes (five samples: a batch of four and one alone) and their
/// rows equal single runs: the rotor-level plant with sensors (each lane its own law and
/// noise), the wrench-actuated body under the geometric law with and without feed-forward,
/// and the design model's flat feed-forward beside the lanes laws.
#[test]
fn rigid_body_sensor_and_feedforward_rows_in_lanes_equal_single_runs() {
    let peaks = [0.5, 1.0, 1.5, 2.0, 2.5];
    let n = grid_rows_equal_single_runs(
        "crazyflie-hover-gust.toml",
        &["energy", "lqr"],
        "wind.peak",
        &peaks,
    );
    assert!(n >= 10 * 15, "{n}");
    let omegas = [3.0, 3.1, 3.2, 3.3, 3.4];
    let n = grid_rows_equal_single_runs(
        "lee-case1-helix.toml",
        &["geometric", "geometric-no-ff"],
        "reference.omega",
        &omegas,
    );
    assert!(n >= 10 * 10, "{n}");
    let radii = [4.0, 4.5, 5.0, 5.5, 6.0];
    let n = grid_rows_equal_single_runs(
        "circle-tracking.toml",
        &["energy", "energy-flat", "lqr", "lqr-flat"],
        "reference.radius",
        &radii,
    );
    assert!(n >= 20 * 15, "{n}");
}

/// A study over a rigid-body scenario flies the rigid body (rotor metrics, the same numbers as
/// `quadctl run`), not the design model.
#[test]
fn sweep_rows_fly_the_scenarios_plant() {
    use quadctl::scenario::Scenario;
    let d = temp("rigid");
    let scen = format!(
        "{}/scenarios/crazyflie-hover-gust.toml",
        env!("CARGO_MANIFEST_DIR")
    );
    let body = format!(
        "scenario = {scen:?}\ncontrollers = [\"energy\"]\nduration = 2.0\n[[grid]]\nkey = \"wind.peak\"\nvalues = [1.0]\n"
    );
    let study = Study::load(&study_file(&d, &body), Adjust::default()).unwrap();
    let rows = study.run_in_memory(0..1, Some(1)).unwrap();
    assert_eq!(rows.len(), 1);
    let s = Scenario::from_toml(&std::fs::read_to_string(&scen).unwrap())
        .unwrap()
        .with_overrides(&[
            quadctl::scenario::Override::new("wind.peak", toml::Value::Float(1.0)).unwrap(),
        ])
        .unwrap()
        .with_duration(2.0)
        .unwrap();
    assert!(s.rigid_body().is_some());
    let design = s.designs().iter().find(|x| x.label == "energy").unwrap();
    let single = quadctl::runner::fly_metrics(&s, design).outcome;
    assert!(single.rotors.is_some(), "the single run flies the rotors");
    assert_eq!(
        rows[0].metrics,
        quadctl::study::run::metric_values(&single, &s)
    );
    // The design model flies differently (the check above can fail).
    let model = s
        .with_overrides(&[quadctl::scenario::Override::new(
            "plant.kind",
            toml::Value::String("model".into()),
        )
        .unwrap()])
        .unwrap();
    let md = model
        .designs()
        .iter()
        .find(|x| x.label == "energy")
        .unwrap();
    let other = quadctl::runner::fly_metrics(&model, md).outcome;
    assert_ne!(
        rows[0].metrics,
        quadctl::study::run::metric_values(&other, &model)
    );
}

/// `quadctl sweep --traces` writes one trace per run with the trajectory CSV's columns, and
/// each trace holds every `trace_stride`-th row of a single `quadctl run` of its sample.
#[test]
fn traces_have_the_trajectory_columns_and_the_single_run_rows() {
    let d = temp("traces");
    let f = study_file(
        &d,
        r#"
name = "traces"
controllers = ["energy", "lqr"]
trace_stride = 7

[set]
"simulation.duration" = 6.0
"wind.onset" = 1.0
"wind.hold_time" = 2.0

[[grid]]
key = "wind.peak"
values = [3.0, 6.0]
"#,
    );
    let out = d.join("out");
    let st = quadctl()
        .args(["sweep", f.to_str().unwrap(), "--traces", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    assert!(
        st.status.success(),
        "{}",
        String::from_utf8_lossy(&st.stderr)
    );
    // Run 3: sample 1 (wind.peak = 6), controller 1 (lqr).
    let single = d.join("single");
    let st = quadctl()
        .arg("run")
        .arg(case2())
        .args(["--controller", "lqr"])
        .args(["--set", "simulation.duration=6.0"])
        .args(["--set", "wind.onset=1.0"])
        .args(["--set", "wind.hold_time=2.0"])
        .args(["--set", "wind.peak=6.0"])
        .arg("--out")
        .arg(&single)
        .output()
        .unwrap();
    assert!(
        st.status.success(),
        "{}",
        String::from_utf8_lossy(&st.stderr)
    );
    let (header, csv_rows) = csv_numbers(&single.join("lqr").join("trajectory.csv"));
    assert_eq!(header.len(), 34);
    for run in 0..4 {
        assert!(out.join(format!("traces/run-{run}.parquet")).is_file());
    }
    let (cols, rows) = read_parquet(&out.join("traces/run-3.parquet"));
    let names: Vec<&str> = cols.iter().map(|c| c.0.as_str()).collect();
    assert_eq!(names, header, "the trace's columns are the CSV's");
    let want: Vec<&Vec<f64>> = csv_rows.iter().step_by(7).collect();
    assert_eq!(rows.len(), want.len());
    assert!(rows.len() > 50);
    let lyap = header.iter().position(|h| h == "lyapunov").unwrap();
    for (r, (got, want)) in rows.iter().zip(&want).enumerate() {
        for (c, (g, w)) in got.iter().zip(want.iter()).enumerate() {
            match g {
                Field::Double(g) => assert!(
                    (g - w).abs() <= 1e-9 * (1.0 + w.abs()),
                    "row {r} `{}`: {g} vs {w}",
                    header[c]
                ),
                Field::Null => assert!(c == lyap && w.is_nan(), "row {r} `{}` null", header[c]),
                other => panic!("row {r} `{}`: {other:?}", header[c]),
            }
        }
    }
}

/// The heat tables of a report: per table, its title and its rows (row label, cell texts).
type HeatTables = Vec<(String, Vec<(String, Vec<String>)>)>;

fn heat_tables(html: &str) -> HeatTables {
    let strip = |s: &str| {
        let mut out = String::new();
        let mut in_tag = false;
        for ch in s.chars() {
            match ch {
                '<' => in_tag = true,
                '>' => in_tag = false,
                c if !in_tag => out.push(c),
                _ => {}
            }
        }
        out
    };
    let mut tables = Vec::new();
    for part in html.split("<h3>").skip(1) {
        let Some((title, rest)) = part.split_once("</h3>") else {
            continue;
        };
        let Some(table) = rest
            .strip_prefix("<table class=\"heat\">")
            .and_then(|t| t.split_once("</table>"))
            .map(|t| t.0)
        else {
            continue;
        };
        let mut rows = Vec::new();
        for tr in table.split("<tr>").skip(1) {
            let tr = tr.trim_end_matches("</tr>");
            let mut cells = tr.split("<th>").skip(1);
            let Some(first) = cells.next() else { continue };
            let label = strip(first.split("</th>").next().unwrap_or(""));
            let mut texts: Vec<String> = tr
                .split("<td")
                .skip(1)
                .map(|td| strip(&format!("<td{td}")))
                .collect();
            if texts.is_empty() {
                // The header row: the column titles.
                texts = std::iter::once(first)
                    .chain(cells)
                    .skip(1)
                    .map(strip)
                    .collect();
                rows.push((format!("header {label}"), texts));
            } else {
                rows.push((label, texts));
            }
        }
        tables.push((title.to_string(), rows));
    }
    tables
}

/// A shard whose first cell is in the middle of a heat-map row: every value of its heat maps
/// sits under the (row, column) labels where the whole study's report has it.
#[test]
fn a_shards_heat_map_puts_each_cell_under_its_labels() {
    let d = temp("heat");
    let f = study_file(
        &d,
        r#"
name = "heat"
controllers = ["energy", "lqr"]
compare = ["energy", "lqr"]
duration = 5.0

[set]
"wind.onset" = 0.5
"wind.rise_time" = 1.0
"wind.hold_time" = 1.0
"wind.fall_time" = 1.0

[[grid]]
key = "wind.peak"
values = [2.0, 5.0]

[[grid]]
key = "vehicle.mass"
values = [0.8, 1.0, 1.25]
"#,
    );
    let study = Study::load(&f, Adjust::default()).unwrap();
    assert_eq!(study.layout.total, 6);
    let whole = d.join("whole");
    run_study(&study, &opts(&whole, Shard::ALL, Some(1))).unwrap();
    let shard = d.join("shard");
    // Samples 2 and 3 of 6: the last cell of the first row and the first of the second.
    let r = run_study(&study, &opts(&shard, Shard { index: 2, count: 3 }, Some(1))).unwrap();
    assert_eq!(r.runs, 4);
    let read = |p: &Path| std::fs::read_to_string(p.join("report.html")).unwrap();
    assert_no_empty_slots(&read(&whole), "heat whole");
    assert_no_empty_slots(&read(&shard), "heat shard");
    let (all, part) = (heat_tables(&read(&whole)), heat_tables(&read(&shard)));
    assert_eq!(all.len(), 3, "two controllers and the ratio");
    assert_eq!(
        all.iter().map(|t| &t.0).collect::<Vec<_>>(),
        part.iter().map(|t| &t.0).collect::<Vec<_>>()
    );
    for ((title, rows_all), (_, rows_part)) in all.iter().zip(&part) {
        // The shard shows only the columns holding its cells (1.25 and 0.8 of the last axis),
        // each under the title the whole study gives it.
        let (head_all, head_part) = (&rows_all[0].1, &rows_part[0].1);
        assert_eq!(rows_all[0].0, rows_part[0].0, "{title}: the row title");
        assert_eq!(head_all.len(), 3, "{title}: {head_all:?}");
        assert_eq!(
            head_part.len(),
            2,
            "{title}: only flown columns {head_part:?}"
        );
        let mut shown = 0;
        for (label, texts) in &rows_part[1..] {
            let (_, want) = rows_all
                .iter()
                .find(|(l, _)| l == label)
                .unwrap_or_else(|| panic!("{title}: no row {label} in the whole study"));
            assert_eq!(texts.len(), head_part.len(), "{title} row {label}");
            for (col, got) in head_part.iter().zip(texts) {
                let at = head_all
                    .iter()
                    .position(|h| h == col)
                    .unwrap_or_else(|| panic!("{title}: no column {col} in the whole study"));
                if got != "–" {
                    assert_eq!(got, &want[at], "{title} row {label} column {col}");
                    shown += 1;
                }
            }
        }
        assert_eq!(shown, 2, "{title}: the shard's two cells");
    }
}

/// `report.html` is bounded by the rows flown, not by the grid: `limit = 4` of a
/// 10³ × 10⁶ grid shows a heat map of the four flown cells (one row, four columns), not a
/// header of 10⁶ columns (which made a 40 MB page).
#[test]
fn a_limited_huge_grid_gives_a_small_report() {
    let d = temp("bounded");
    let f = study_file(
        &d,
        r#"
name = "bounded"
controllers = ["lqr"]
duration = 1.0
limit = 4

[[grid]]
key = "wind.peak"
linspace = [1.0, 2.0, 1000]

[[grid]]
key = "wind.onset"
linspace = [0.5, 0.9, 1000000]
"#,
    );
    let study = Study::load(&f, Adjust::default()).unwrap();
    assert_eq!(study.layout.total, 4);
    let out = d.join("out");
    run_study(&study, &opts(&out, Shard::ALL, Some(1))).unwrap();
    let html = std::fs::read_to_string(out.join("report.html")).unwrap();
    assert!(
        html.len() < 64 * 1024,
        "report.html is {} bytes",
        html.len()
    );
    assert_no_empty_slots(&html, "bounded");
    let tables = heat_tables(&html);
    assert_eq!(tables.len(), 1, "one controller, no ratio");
    let rows = &tables[0].1;
    assert_eq!(rows.len(), 2, "the header and one row: {rows:?}");
    assert_eq!(rows[0].1.len(), 4, "four flown columns: {:?}", rows[0].1);
    assert!(
        rows[0].1[0].starts_with("wind.onset = 0.5"),
        "{:?}",
        rows[0].1
    );
    assert_eq!(rows[1].1.len(), 4);
    assert!(rows[1].1.iter().all(|t| t != "–"), "every shown cell flown");
}

/// A grid axis from -1e308 to 1e308 (a span beyond `f64::MAX`): the report's figure against
/// it is drawn with a clipped axis and the study finishes, instead of hanging in plotting.
#[test]
fn a_grid_axis_spanning_more_than_f64_max_is_reported() {
    let d = temp("extreme");
    let f = study_file(
        &d,
        r#"
name = "extreme"
controllers = ["lqr"]
duration = 1.0

[[grid]]
key = "reference.psi.initial"
values = [-1e308, 0.0, 1e308]
"#,
    );
    let study = Study::load(&f, Adjust::default()).unwrap();
    let out = d.join("out");
    run_study(&study, &opts(&out, Shard::ALL, Some(1))).unwrap();
    assert!(!out.join("INCOMPLETE").exists());
    let html = std::fs::read_to_string(out.join("report.html")).unwrap();
    assert!(html.contains("<svg"), "a figure against the axis");
    assert!(html.contains("clipped"), "its axis is said to be clipped");
    assert!(!html.contains("failed:"));
    assert_no_empty_slots(&html, "extreme");
}

// ------------------------------------------------------------- sizes, journals, merge refusals

fn sweep_cli(f: &Path, out: &Path, extra: &[&str]) -> std::process::Output {
    quadctl()
        .arg("sweep")
        .arg(f)
        .arg("--out")
        .arg(out)
        .args(extra)
        .output()
        .unwrap()
}

/// Studies too large to fly (or to count in 64 bits) are refused before anything is allocated
/// or written, naming the exact count and the limit.
#[test]
fn oversized_studies_are_refused_with_the_count_and_the_limit() {
    let d = temp("sizes");
    let axis = |k: &str, n: u64| format!("[[grid]]\nkey = \"{k}\"\nlinspace = [0.0, 1.0, {n}]\n");
    let random = "[[random]]\nkey = \"wind.peak\"\ndist = \"uniform\"\nlow = 1.0\nhigh = 2.0\n";
    let twenty: String = (0..20)
        .map(|i| axis(&format!("controllers[0].q[{i}]"), 10))
        .collect();
    let cases: Vec<(String, Vec<&str>, String)> = vec![
        // 10^20 grid cells: more than 64 bits.
        (twenty, vec![], "100000000000000000000 samples".into()),
        // 3 × (2^64 + 2)/3 = 2^64 + 2: wrapped to 2 before.
        (
            "replicates = 6148914691236517206\nseed_key = \"simulation.seed\"\n[[grid]]\nkey = \"wind.peak\"\nvalues = [1.0, 2.0, 3.0]\n".to_string(),
            vec![],
            "18446744073709551618 samples".into(),
        ),
        // Two 10^6-value axes: 10^12 samples.
        (
            axis("wind.peak", 1_000_000) + &axis("wind.onset", 1_000_000),
            vec![],
            "1000000000000 samples to fly".into(),
        ),
        (
            "replicates = 1000000000000\nseed_key = \"simulation.seed\"\n".to_string(),
            vec![],
            "1000000000000 samples to fly".into(),
        ),
        (
            format!("samples = 1000000000000\n{random}"),
            vec![],
            "1000000000000 samples to fly".into(),
        ),
        (
            random.to_string(),
            vec!["--samples", "1000000000000"],
            "1000000000000 samples to fly".into(),
        ),
        // 10^6 cells flown by two controllers: 2·10^6 aggregates in study.json.
        (
            axis("wind.peak", 1_000_000),
            vec![],
            "2000000 cell aggregates".into(),
        ),
    ];
    for (i, (body, extra, needle)) in cases.iter().enumerate() {
        let f = study_file(&d, &format!("controllers = [\"energy\", \"lqr\"]\n{body}"));
        let out = d.join(format!("out{i}"));
        let start = std::time::Instant::now();
        let o = sweep_cli(&f, &out, extra);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "case {i}: {err}");
        assert!(err.contains(needle.as_str()), "case {i}: {err}");
        assert!(err.contains("at most"), "case {i}: {err}");
        assert!(!out.exists(), "case {i}: the refused study wrote {out:?}");
        // Refused before anything is formed (a hang guard, not a speed test).
        assert!(start.elapsed().as_secs() < 60, "case {i}");
    }
    // With `limit`, a large grid flies its first samples only.
    let f = study_file(
        &d,
        &format!(
            "controllers = [\"lqr\"]\nduration = 1.0\nlimit = 2\n{}",
            axis("wind.peak", 1_000_000) + &axis("wind.onset", 1_000)
        ),
    );
    let study = Study::load(&f, Adjust::default()).unwrap();
    assert_eq!((study.layout.cells, study.layout.total), (1_000_000_000, 2));
}

#[test]
fn merge_refuses_its_own_shards_another_studys_journal_and_a_claimed_shard_count() {
    let d = temp("merge-refusals");
    let f = study_file(&d, SMALL);
    let study = Study::load(&f, Adjust::default()).unwrap();
    let parts: Vec<PathBuf> = (1..=2).map(|i| d.join(format!("s{i}"))).collect();
    for (i, p) in parts.iter().enumerate() {
        run_study(
            &study,
            &opts(
                p,
                Shard {
                    index: i as u64 + 1,
                    count: 2,
                },
                Some(1),
            ),
        )
        .unwrap();
    }
    let snapshot = |p: &Path| -> Vec<(String, Vec<u8>)> {
        let mut v: Vec<_> = std::fs::read_dir(p)
            .unwrap()
            .map(|e| e.unwrap())
            .filter(|e| e.file_type().unwrap().is_file())
            .map(|e| {
                (
                    e.file_name().to_string_lossy().into_owned(),
                    std::fs::read(e.path()).unwrap(),
                )
            })
            .collect();
        v.sort();
        v
    };
    // Into one of its shards: refused, even with force; the shard is untouched.
    let before = snapshot(&parts[0]);
    for force in [false, true] {
        let e = quadctl::study::merge_with(&parts, &parts[0], force).unwrap_err();
        assert!(
            e.is_bad_input() && e.to_string().contains("also an input"),
            "{e}"
        );
    }
    assert_eq!(snapshot(&parts[0]), before);
    // Into a folder holding another study's journal: refused, even with force.
    let other = Study::load(
        &f,
        Adjust {
            limit: Some(1),
            ..Adjust::default()
        },
    )
    .unwrap();
    let o = d.join("other");
    run_study(&other, &opts(&o, Shard::ALL, Some(1))).unwrap();
    let before = snapshot(&o);
    for force in [false, true] {
        let e = quadctl::study::merge_with(&parts, &o, force).unwrap_err();
        assert!(matches!(e, StudyError::ForeignJournal { .. }), "{e}");
    }
    assert_eq!(snapshot(&o), before);
    // A shard claiming 10^12 shards: refused at once (it allocated 1 TB before).
    let j = parts[0].join(".runs.journal");
    let text = std::fs::read_to_string(&j).unwrap();
    std::fs::write(
        &j,
        text.replacen("\"shard\":[1,2]", "\"shard\":[1,1000000000000]", 1),
    )
    .unwrap();
    let e = merge(&parts[..1], &d.join("m")).unwrap_err();
    assert!(e.is_bad_input() && e.to_string().contains("missing"), "{e}");
    std::fs::write(&j, &text).unwrap();
    // A damaged line in a shard's journal: the shard folder and the line are named.
    let mut lines: Vec<&str> = text.lines().collect();
    lines[2] = "{\"r\":1,\"damaged";
    std::fs::write(&j, lines.join("\n") + "\n").unwrap();
    let e = merge(&parts, &d.join("m")).unwrap_err();
    let msg = e.to_string();
    assert!(
        msg.contains(&parts[0].display().to_string()) && msg.contains("line 3"),
        "{msg}"
    );
}

#[test]
fn an_interrupted_folder_with_an_empty_journal_resumes() {
    let d = temp("empty-journal");
    let f = study_file(&d, SMALL);
    let study = Study::load(&f, Adjust::default()).unwrap();
    let whole = d.join("whole");
    run_study(&study, &opts(&whole, Shard::ALL, Some(1))).unwrap();
    let want = std::fs::read(whole.join("runs.csv")).unwrap();
    let header = std::fs::read_to_string(whole.join(".runs.journal"))
        .unwrap()
        .lines()
        .next()
        .unwrap()
        .to_string();
    for (tag, journal) in [
        ("zero", String::new()),
        ("half-header", header[..header.len() / 2].to_string()),
        ("header-only", format!("{header}\n")),
    ] {
        let out = d.join(tag);
        // An interrupted folder: the marker (listing INCOMPLETE), INCOMPLETE and the journal as
        // a kill left them.
        run_study(&study, &opts(&out, Shard::ALL, Some(1))).unwrap();
        let marker = out.join(".quadctl-output");
        let listed = std::fs::read_to_string(&marker).unwrap();
        std::fs::write(&marker, format!("{listed}INCOMPLETE\n")).unwrap();
        std::fs::write(out.join("INCOMPLETE"), "interrupted\n").unwrap();
        std::fs::write(out.join(".runs.journal"), &journal).unwrap();
        let s = run_study(&study, &opts(&out, Shard::ALL, Some(1)))
            .unwrap_or_else(|e| panic!("{tag}: {e}"));
        assert_eq!((s.runs_resumed, s.runs_executed), (0, s.runs), "{tag}");
        assert_eq!(std::fs::read(out.join("runs.csv")).unwrap(), want, "{tag}");
        assert!(!out.join("INCOMPLETE").exists(), "{tag}");
    }
}

/// `relative = true` scales the value the scenario flies when it comes from a preset (it was
/// refused as a key that "does not exist"); a grid key the entry it names does not have
/// (`k_e` on an LQR entry) fails the study at load with exit 2 (it flew as `invalid` rows).
#[test]
fn relative_axes_scale_preset_values_and_keys_an_entry_lacks_are_refused() {
    let d = temp("relative-preset");
    let scen = d.join("preset.toml");
    let text = std::fs::read_to_string(case2()).unwrap();
    assert!(text.contains("[vehicle]\nmass = 1.0\n"));
    std::fs::write(
        &scen,
        text.replacen(
            "[vehicle]\nmass = 1.0\n",
            "[vehicle]\npreset = \"crazyflie\"\n",
            1,
        ),
    )
    .unwrap();
    let f = study_file(
        &d,
        &format!(
            "scenario = {:?}\ncontrollers = [\"lqr\"]\nduration = 1.0\nsamples = 4\n[[random]]\nkey = \"vehicle.mass\"\ndist = \"uniform\"\nlow = -0.1\nhigh = 0.1\nrelative = true\n",
            scen.display().to_string()
        ),
    );
    let study = Study::load(&f, Adjust::default()).unwrap_or_else(|e| panic!("{e}"));
    let base = quadctl::scenario::Scenario::load(&scen, &[])
        .unwrap()
        .vehicle()
        .mass;
    assert_eq!(base, 0.03);
    let rows = study.run_in_memory(0..4, Some(1)).unwrap();
    assert_eq!(rows.len(), 4);
    for r in &rows {
        let quadctl::study::KeyValue::Num(m) = r.keys[0] else {
            panic!("{:?}", r.keys)
        };
        assert!((0.9 * base..1.1 * base).contains(&m), "{m}");
        assert_eq!(r.status, quadctl::study::RowStatus::Ok, "{}", r.message);
    }
    // k_e on the LQR entry (controllers[1] of case 2).
    let f = study_file(
        &d,
        "duration = 1.0\n[[grid]]\nkey = \"controllers[1].k_e\"\nvalues = [1.0, 2.0]\n",
    );
    let out = d.join("ke");
    let o = sweep_cli(&f, &out, &[]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("controllers[1].k_e"), "{err}");
    assert!(!out.exists());
}

/// Failures count: in a study where the 15 m/s gust loses some flights, every cell keeps its
/// verdict, computed here again from the rows (survival of each controller; a failed flight
/// loses to one that finishes), `status_counts` add up, the survival interval is Wilson's,
/// `comparison` counts every cell, and the report's ratio map names each failed controller.
#[test]
fn failed_flights_count_in_every_comparison() {
    let d = temp("failures");
    let f = study_file(
        &d,
        r#"
name = "failures"
controllers = ["energy", "lqr"]
compare = ["energy", "lqr"]
seed = 3
duration = 170.0

[[grid]]
key = "wind.peak"
values = [4.5, 15.0]

[[grid]]
key = "controllers[0].k_e"
values = [0.0, 3.0, 30.0]

[[grid]]
key = "wind.direction"
values = [[0.0, 1.0, 0.0], [1.0, 1.0, 0.0]]
"#,
    );
    let study = Study::load(&f, Adjust::default()).unwrap();
    let rows = study.run_in_memory(0..study.layout.total, None).unwrap();
    let cells = quadctl::study::aggregate_rows(&study, &rows);
    use quadctl::study::compare::Verdict;
    let mut decided_by_failures = 0;
    for c in &cells {
        let ok = |label: &str| {
            rows.iter()
                .filter(|r| study.layout.cell_of(r.sample) == c.cell && r.controller == label)
                .map(|r| r.status == quadctl::study::RowStatus::Ok)
                .collect::<Vec<bool>>()
        };
        let (a, b) = (ok("energy"), ok("lqr"));
        let (sa, sb) = (
            a.iter().filter(|x| **x).count() as f64 / a.len() as f64,
            b.iter().filter(|x| **x).count() as f64 / b.len() as f64,
        );
        let want = if sa == 1.0 && sb == 1.0 {
            Verdict::Compared
        } else if sa > sb {
            Verdict::SecondFailed
        } else if sa < sb {
            Verdict::FirstFailed
        } else {
            Verdict::BothFailed
        };
        assert_eq!(c.verdict, Some(want), "cell {}", c.cell);
        decided_by_failures += usize::from(want != Verdict::Compared);
        for x in &c.controllers {
            assert_eq!(x.status_counts.values().sum::<u64>(), x.count);
            assert_eq!(x.status_counts["ok"], x.ok);
            let s = x.survival.unwrap();
            assert_eq!(s.rate, x.ok as f64 / x.count as f64);
            assert!(s.ci95[0] <= s.rate && s.rate <= s.ci95[1]);
        }
    }
    assert!(
        decided_by_failures > 0,
        "the 15 m/s gust loses some flights"
    );
    let cmp = quadctl::study::comparison(&study.file, &cells).unwrap();
    assert_eq!(cmp.cells, cells.len() as u64);
    assert_eq!(
        cmp.cells_compared
            + cmp.cells_first_failed
            + cmp.cells_second_failed
            + cmp.cells_both_failed,
        cells
            .iter()
            .filter(
                |c| c.verdict == Some(Verdict::Compared) && c.ratio.values().any(Option::is_some)
            )
            .count() as u64
            + cmp.cells_first_failed
            + cmp.cells_second_failed
            + cmp.cells_both_failed
    );
    // The report marks every failed cell of the ratio map with who failed.
    let out = d.join("out");
    run_study(&study, &opts(&out, Shard::ALL, Some(1))).unwrap();
    let html = std::fs::read_to_string(out.join("report.html")).unwrap();
    assert_no_empty_slots(&html, "failures");
    let marked = html.matches("energy failed:").count()
        + html.matches("lqr failed:").count()
        + html.matches("both failed:").count();
    assert_eq!(marked, decided_by_failures, "{html}");
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("study.json")).unwrap()).unwrap();
    assert_eq!(json["comparison"]["cells"], cells.len() as u64);
    assert!(json["cells"][0]["controllers"][0]["survival"]["ci95"].is_array());
}

/// `controllers` names labels: `["energy", "lqr"]` on a scenario that also has `energy-flat`
/// and `lqr-flat` entries of those kinds flies only the two named (it used to fly all four),
/// and a kind that is no label is refused naming the labels.
#[test]
fn study_controllers_are_selected_by_label_only() {
    let d = temp("labels");
    let scenario = format!(
        "{}/scenarios/circle-tracking.toml",
        env!("CARGO_MANIFEST_DIR")
    );
    let f = study_file(
        &d,
        &format!(
            "scenario = {scenario:?}\nname = \"labels\"\ncontrollers = [\"energy\", \"lqr\"]\nduration = 1.0\n"
        ),
    );
    let study = Study::load(&f, Adjust::default()).unwrap();
    assert_eq!(study.layout.controllers, ["energy", "lqr"]);
    let f = study_file(
        &d,
        &format!(
            "scenario = {scenario:?}\nname = \"labels\"\ncontrollers = [\"pole-placement\"]\nduration = 1.0\n"
        ),
    );
    let e = Study::load(&f, Adjust::default()).unwrap_err().to_string();
    assert!(
        e.contains("no controller labelled") && e.contains("lqr-flat"),
        "{e}"
    );
}

// ------------------------------------------------------------------- the report's figures

/// The text of a page (tags removed).
fn page_text(html: &str) -> String {
    let mut out = String::new();
    let mut in_tag = false;
    for ch in html.chars() {
        match ch {
            '<' => {
                in_tag = true;
                out.push(' ');
            }
            '>' => in_tag = false,
            c if !in_tag => out.push(c),
            _ => {}
        }
    }
    out
}

/// A report's text has no empty slot: no sentence missing its value (" at ."), no empty
/// parentheses or brackets, no `key = ,`, no NaN where a number is expected (in the text or
/// in the figures' coordinates).
fn assert_no_empty_slots(html: &str, what: &str) {
    let text = page_text(html);
    let squeezed: String = text.split_whitespace().collect::<Vec<_>>().join(" ");
    for bad in [
        " at .", " at ,", "()", "( )", "[]", "[ ]", "[, ", ", ]", "= ,", "= .", "=,", ": .",
        " in .", "of .",
    ] {
        assert!(
            !squeezed.contains(bad),
            "{what}: empty slot {bad:?} in …{}…",
            squeezed
                .find(bad)
                .map(|i| &squeezed[i.saturating_sub(60)..(i + 40).min(squeezed.len())])
                .unwrap_or("")
        );
    }
    let lower = html.to_ascii_lowercase();
    for (i, _) in lower.match_indices("nan") {
        let before = lower[..i].chars().next_back().unwrap_or(' ');
        let after = lower[i + 3..].chars().next().unwrap_or(' ');
        assert!(
            before.is_ascii_alphabetic() || after.is_ascii_alphabetic(),
            "{what}: NaN at byte {i}: …{}…",
            &html[i.saturating_sub(60)..(i + 20).min(html.len())]
        );
    }
}

/// The `cx` of every circle of `fill` colour and radius `r` in an SVG.
fn circles(svg: &str, fill: &str, r: &str) -> Vec<f64> {
    svg.split("<circle")
        .skip(1)
        .filter_map(|c| {
            let c = c.split('>').next()?;
            let attr = |name: &str| {
                let at = c.find(&format!(" {name}=\""))? + name.len() + 3;
                c[at..].split('"').next().map(str::to_string)
            };
            (attr("fill")?.eq_ignore_ascii_case(fill) && attr("r")? == r)
                .then(|| attr("cx")?.parse().ok())
                .flatten()
        })
        .collect()
}

/// One log-spaced grid axis: drawn on a log x axis (the points evenly spaced in pixels),
/// failed cells marked with a legend entry naming the controller, axis titles with units, no
/// quantile band for one flight a cell, the minimum span said, no empty slot in the text.
#[test]
fn a_log_spaced_axis_report_draws_log_x_marks_failures_and_names_units() {
    let d = temp("logaxis");
    let f = study_file(
        &d,
        r#"
name = "logaxis"
controllers = ["energy", "lqr"]
compare = ["energy", "lqr"]
duration = 6.0

[set]
"wind.peak" = 15.0
"wind.onset" = 1.0
"wind.rise_time" = 1.0
"wind.hold_time" = 1.0
"wind.fall_time" = 1.0

[[grid]]
key = "controllers[0].k_e"
logspace = [0.01, 1000.0, 6]
"#,
    );
    let study = Study::load(&f, Adjust::default()).unwrap();
    let rows = study.run_in_memory(0..study.layout.total, None).unwrap();
    let failed = |label: &str| {
        rows.iter()
            .any(|r| r.controller == label && r.status != quadctl::study::RowStatus::Ok)
    };
    let out = d.join("out");
    run_study(&study, &opts(&out, Shard::ALL, Some(1))).unwrap();
    let html = std::fs::read_to_string(out.join("report.html")).unwrap();
    assert_no_empty_slots(&html, "logaxis");
    assert!(
        failed("energy") || failed("lqr"),
        "the 15 m/s gust at k_e up to 1000 loses a flight (the test needs one)"
    );
    for label in ["energy", "lqr"] {
        assert_eq!(
            html.contains(&format!("{label} failed flights")),
            failed(label),
            "{label}: a failure mark exactly when it failed"
        );
    }
    let svgs: Vec<&str> = html.split("<svg").skip(1).collect();
    assert!(!svgs.is_empty());
    let mut checked = 0;
    for svg in &svgs {
        assert!(svg.contains("controllers[0].k_e (dimensionless, log scale)"));
        // The energy medians (first palette colour, radius 4): on a log axis, the cells
        // 10× apart are evenly spaced, so every gap is a whole multiple of the smallest.
        let mut xs = circles(svg, "#0072B2", "4");
        xs.sort_by(f64::total_cmp);
        xs.dedup_by(|a, b| (*a - *b).abs() < 0.5);
        if xs.len() >= 3 {
            let gaps: Vec<f64> = xs.windows(2).map(|w| w[1] - w[0]).collect();
            let g = gaps.iter().copied().fold(f64::INFINITY, f64::min);
            for q in &gaps {
                let k = (q / g).round();
                assert!(
                    k >= 1.0 && (q - k * g).abs() < 2.0,
                    "gaps {gaps:?} are not a log axis"
                );
            }
            checked += 1;
        }
        // One flight a cell: no band.
        assert!(!svg.contains(" p5<") && !svg.contains(" p95<"));
    }
    assert!(checked > 0, "some figure has three energy medians");
    for title in [
        "rms_position_error (m)",
        "cost_j (dimensionless)",
        "max_abs_angle_deg.theta (deg)",
    ] {
        assert!(html.contains(title), "axis title {title}");
    }
    assert!(html.contains("at least 1 %"), "the minimum span is stated");
    assert!(html.contains("no quantile band"));
}

/// Random axes only, with a seed key: no scatter against the seed, histogram ticks at round
/// values between the ends (not only `0.0000` and the largest count), and the comparison's
/// sentences have no empty slot although the study has no grid axis.
#[test]
fn a_random_study_report_has_readable_ticks_and_no_seed_scatter() {
    let d = temp("random");
    let f = study_file(
        &d,
        r#"
name = "random"
controllers = ["energy", "lqr"]
compare = ["energy", "lqr"]
seed = 5
duration = 3.0
samples = 12
replicates = 2
seed_key = "simulation.seed"

[[random]]
key = "wind.peak"
dist = "uniform"
low = 1.0
high = 9.0
"#,
    );
    let study = Study::load(&f, Adjust::default()).unwrap();
    let out = d.join("out");
    run_study(&study, &opts(&out, Shard::ALL, Some(1))).unwrap();
    let html = std::fs::read_to_string(out.join("report.html")).unwrap();
    assert_no_empty_slots(&html, "random");
    assert!(
        !html.contains("against simulation.seed"),
        "no scatter against the seed"
    );
    assert!(html.contains("against wind.peak"));
    let hist = html
        .split("<svg")
        .find(|s| s.contains("histogram of"))
        .expect("a histogram");
    let labels: Vec<&str> = hist
        .split("text-anchor=\"middle\">")
        .skip(1)
        .filter_map(|t| t.split('<').next())
        .filter(|t| t.parse::<f64>().is_ok())
        .collect();
    assert!(labels.len() >= 3, "x ticks between the ends: {labels:?}");
    let counts: Vec<&str> = hist
        .split("text-anchor=\"end\">")
        .skip(1)
        .filter_map(|t| t.split('<').next())
        .filter(|t| t.parse::<f64>().is_ok())
        .collect();
    assert!(counts.len() >= 2, "{counts:?}");
    for t in labels.iter().chain(&counts) {
        assert!(!t.ends_with(".0000"), "tick {t} has needless decimals");
    }
    for t in &counts {
        assert!(!t.contains('.'), "counts are whole: {t}");
    }
}

/// The unit of every metric (the figures' axis titles) is the one docs/studies.md's column
/// table gives it.
#[test]
fn metric_units_match_the_documented_column_table() {
    let doc =
        std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/docs/studies.md")).unwrap();
    let mut documented = std::collections::BTreeMap::new();
    for line in doc.lines().filter(|l| l.starts_with("| `")) {
        let cols: Vec<&str> = line.split(" | ").collect();
        let names: Vec<&str> = cols[0].split('`').skip(1).step_by(2).collect();
        let unit = cols
            .get(1)
            .and_then(|c| c.split_once('(').and_then(|(_, u)| u.split_once(')')))
            .map(|(u, _)| u.to_string());
        let stem = names[0].rsplit_once('.').map_or(names[0], |(s, _)| s);
        for n in &names {
            let full = if n.starts_with('.') {
                format!("{stem}{n}")
            } else {
                n.to_string()
            };
            documented.insert(full, unit.clone());
        }
    }
    for (name, unit) in quadctl::study::run::METRIC_UNITS {
        assert_eq!(
            documented.get(name),
            Some(&Some(unit.to_string())),
            "docs/studies.md's unit of {name}"
        );
        assert_eq!(
            quadctl::study::run::metric_title(name),
            format!("{name} ({unit})")
        );
    }
}

/// `linspace = [a, b, n, extra]` (and `logspace`) is refused at its line: the fourth number
/// used to be dropped without a word and the study flown.
#[test]
fn a_grid_range_with_a_fourth_number_is_refused_at_its_line() {
    for (kind, range) in [
        ("linspace", "[1.0, 2.0, 3, 99]"),
        ("logspace", "[1.0, 10.0, 3, 7]"),
    ] {
        let d = temp(kind);
        let f = study_file(
            &d,
            &format!("duration = 1.0\n\n[[grid]]\nkey = \"wind.peak\"\n{kind} = {range}\n"),
        );
        let out = d.join("out");
        let o = sweep_cli(&f, &out, &[]);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{kind}: {err}");
        assert!(
            err.contains(":6:") && err.contains("exactly 3"),
            "{kind}: {err}"
        );
        assert!(!out.exists());
        // Three numbers still work.
        let ok = study_file(
            &d,
            &format!("duration = 1.0\n\n[[grid]]\nkey = \"wind.peak\"\n{kind} = [1.0, 2.0, 3]\n"),
        );
        assert!(Study::load(&ok, Adjust::default()).is_ok(), "{kind}");
    }
}
