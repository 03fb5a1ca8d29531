//! `quadctl reproduce` end to end, shortened.

use crate::common::temp;
use quadctl::reproduce::{Options, reproduce};

#[test]
fn shortened_reproduce_writes_every_file() {
    let out = temp("reproduce");
    let outcome = reproduce(&Options {
        out: out.clone(),
        duration: Some(30.0),
        sweep: vec![0.0, 3.0, 10.0],
        progress: false,
        force: false,
        overrides: Vec::new(),
    })
    .unwrap();
    let mut expected: Vec<String> = [
        "fig02_position_3d_energy",
        "fig03_attitude_energy",
        "fig04_inputs_energy",
        "fig05_position_3d_pole_placement",
        "fig06_attitude_pole_placement",
        "fig07_inputs_pole_placement",
        "fig08_wind",
        "fig09_position_3d_case2",
        "fig10_attitude_energy_case2",
        "fig11_attitude_lqr_case2",
        "ext_energy_lyapunov_case1",
        "ext_energy_lyapunov_case2",
        "ext_position_error_case1",
        "ext_position_error_case2",
        "ext_ke_sweep_case1",
        "ext_ke_sweep_case2",
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    let mut got: Vec<String> = outcome.figures.iter().map(|(n, _)| n.clone()).collect();
    expected.sort();
    got.sort();
    assert_eq!(got, expected);
    let html = std::fs::read_to_string(out.join("report.html")).unwrap();
    for name in &expected {
        let png = image::open(out.join(format!("{name}.png")))
            .unwrap_or_else(|e| panic!("{name}.png: {e}"));
        assert_eq!((png.width(), png.height()), (1200, 800), "{name}.png size");
        let svg = std::fs::read_to_string(out.join(format!("{name}.svg"))).unwrap();
        let doc = roxmltree::Document::parse(&svg).unwrap_or_else(|e| panic!("{name}.svg: {e}"));
        assert_eq!(doc.root_element().tag_name().name(), "svg");
        assert!(
            doc.descendants().any(|n| n.tag_name().name() == "text"),
            "{name}.svg has no text"
        );
        assert!(
            html.contains(&format!("id=\"{name}\"")),
            "report.html misses {name}"
        );
    }
    assert!(html.contains("Claims of the paper against the measurements"));
    let claims: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("claims.json")).unwrap()).unwrap();
    let rows = claims.as_array().unwrap();
    assert_eq!(rows.len(), 5);
    for r in rows {
        let v = r["verdict"].as_str().unwrap();
        assert!(["holds", "partly", "does-not-hold"].contains(&v));
        assert!(
            html.contains(
                r["claim"]
                    .as_str()
                    .unwrap()
                    .split(' ')
                    .take(4)
                    .collect::<Vec<_>>()
                    .join(" ")
                    .as_str()
            )
        );
    }
    let metrics: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("metrics.json")).unwrap()).unwrap();
    assert_eq!(metrics["cases"].as_array().unwrap().len(), 2);
    assert_eq!(
        metrics["cases"][0]["k_e_sweep"].as_array().unwrap().len(),
        3
    );
    for (case, ctrls) in [
        ("case1", &["energy", "pole-placement", "lqr"][..]),
        ("case2", &["energy", "lqr"][..]),
    ] {
        for &c in ctrls {
            let dir = out.join(case).join(c);
            let csv = std::fs::read_to_string(dir.join("trajectory.csv")).unwrap();
            assert_eq!(csv.lines().count(), 1 + 3001, "{case}/{c}");
            assert!(csv.starts_with("t,x,y,z,psi,theta,phi,"));
            let summary: serde_json::Value =
                serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap())
                    .unwrap();
            assert_eq!(summary["status"]["kind"], "ok");
        }
    }
    assert!(
        html.contains("Shortened run"),
        "a truncated reproduction must say so"
    );
    let _ = std::fs::remove_dir_all(&out);
}

/// Every number README.md quotes under "What the paper claims and what we measured" comes from a
/// run: each decimal number there must equal, at its printed precision, a number that a fresh
/// `reproduce` writes (claims.json, metrics.json, summary.md) or that the claim-4 study of
/// `studies/claim4-gust.toml` gives; the study's cell counts are checked by phrase.
#[test]
fn readme_numbers_are_what_a_fresh_run_writes() {
    let readme = include_str!("../../README.md");
    let start = readme
        .find("## What the paper claims and what we measured")
        .unwrap();
    let end = start + readme[start..].find("\n## Commands").unwrap();
    let section = &readme[start..end];
    let out = temp("readme");
    reproduce(&Options {
        out: out.clone(),
        duration: None,
        sweep: vec![0.0, 3.0, 10.0],
        progress: false,
        force: false,
        overrides: Vec::new(),
    })
    .unwrap();
    let mut produced: Vec<f64> = Vec::new();
    for f in ["claims.json", "metrics.json", "summary.md"] {
        let text = std::fs::read_to_string(out.join(f)).unwrap();
        produced.extend(numbers(&text).into_iter().map(|(v, _)| v));
    }
    // The 360-run claim-4 study.
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("studies/claim4-gust.toml");
    let study = quadctl::study::Study::load(&path, Default::default()).unwrap();
    let rows = study.run_in_memory(0..study.layout.total, None).unwrap();
    let cells = quadctl::study::aggregate_rows(&study, &rows);
    let c = quadctl::study::comparison(&study.file, &cells).unwrap();
    let (lo, hi) = (c.min_ratio.unwrap(), c.max_ratio.unwrap());
    produced.extend([lo, hi]);
    let phrase = format!(
        "the energy law alone fails in\n  {}, both in {}, LQR alone in {}",
        c.cells_first_failed,
        c.cells_both_failed,
        if c.cells_second_failed == 0 {
            "none".to_string()
        } else {
            c.cells_second_failed.to_string()
        }
    );
    assert!(section.contains(&phrase), "README lacks {phrase:?}");
    assert!(section.contains(&format!("flies 360 ({} cells", c.cells)));
    // Parameters of the runs, not measurements.
    let fixed = [0.01, 0.5];
    let mut checked = 0;
    for (v, tol) in numbers(section) {
        if tol >= 0.5 || fixed.contains(&v) {
            continue;
        }
        let hit = produced.iter().any(|p| (p.abs() - v.abs()).abs() <= tol);
        assert!(
            hit,
            "README's {v} (to ±{tol:e}) is not in the run's outputs"
        );
        checked += 1;
    }
    assert!(checked > 25, "only {checked} numbers checked");
    let _ = std::fs::remove_dir_all(&out);
}

/// The numbers in `text` with half a unit of their last printed digit (`4.74`: 0.005;
/// `2.4e-16`: 0.05e-16; an integer: 0.5).
fn numbers(text: &str) -> Vec<(f64, f64)> {
    let b = text.as_bytes();
    let mut out = Vec::new();
    let mut i = 0;
    while i < b.len() {
        let starts = b[i].is_ascii_digit()
            && (i == 0
                || !(b[i - 1].is_ascii_alphanumeric() || b[i - 1] == b'_' || b[i - 1] == b'.'));
        if !starts {
            i += 1;
            continue;
        }
        let mut j = i;
        while j < b.len() && b[j].is_ascii_digit() {
            j += 1;
        }
        let mut decimals = 0;
        if j + 1 < b.len() && b[j] == b'.' && b[j + 1].is_ascii_digit() {
            j += 1;
            let d0 = j;
            while j < b.len() && b[j].is_ascii_digit() {
                j += 1;
            }
            decimals = j - d0;
        }
        let mut k = j;
        let mut exp = None;
        if k < b.len() && (b[k] == b'e' || b[k] == b'E') {
            let mut m = k + 1;
            if m < b.len() && (b[m] == b'-' || b[m] == b'+') {
                m += 1;
            }
            let e0 = m;
            while m < b.len() && b[m].is_ascii_digit() {
                m += 1;
            }
            if m > e0 {
                exp = Some(&text[k + 1..m]);
                k = m;
            }
        }
        if let Ok(v) = text[i..k].parse::<f64>() {
            let e: i32 = exp.and_then(|e| e.parse().ok()).unwrap_or(0);
            let tol = 0.5 * 10f64.powi(e - decimals as i32) * (1.0 + 1e-9);
            out.push((v, tol));
        }
        i = k.max(i + 1);
    }
    out
}
