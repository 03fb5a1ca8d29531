//! `quadctl reproduce` end to end, shortened.

use quadctl::reproduce::{Options, reproduce};
use std::path::PathBuf;

fn temp_dir(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("quadctl-test-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

#[test]
fn shortened_reproduce_writes_every_file() {
    let out = temp_dir("reproduce");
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
