//! `quadctl analyze`'s region of attraction and worst-case gust: the sampler against a system
//! with a known region, `V̇` against its analytic derivative, the gust boundary against a
//! bisection of single scalar flights and monotone in the bound, the command's files, and its
//! report rendered offline by a real browser.

use crate::common::browser::{chromium, run_chromium};
use crate::common::{quadctl, temp};
use nalgebra::Vector3;
use quadctl::analyze::no_progress;
use quadctl::analyze::roa::{self, Judged, LevelPoint};
use quadctl::analyze::worst_gust::{self, Search};
use quadctl::model::State;
use quadctl::scenario::Scenario;
use quadctl::sim::Plant;
use quadctl::wind::Wind;
use std::path::Path;

/// A short case-2-like scenario: hover at the set-point from the start, a short gust, the
/// three paper controllers, and `extra` appended (analysis settings).
fn try_scenario(extra: &str) -> Result<Scenario, String> {
    let text = format!(
        r#"name = "analyze-test"
[vehicle]
mass = 1.0
ixx = 1.0
iyy = 1.0
izz = 1.0
g = 9.81
thrust_model = "paper"
[simulation]
dt = 0.01
control_period = 0.01
duration = 20.0
singularity_guard_deg = 85.0
[initial]
position = [1.0, 2.0, 3.0]
[reference.x]
initial = 1.0
[reference.y]
initial = 2.0
[reference.z]
initial = 3.0
[wind]
kind = "gust"
onset = 2.0
rise_time = 2.0
hold_time = 3.0
fall_time = 2.0
peak = 4.5
direction = [0.0, 1.0, 0.0]
[aero]
kind = "quadratic"
[weights]
q_diag = [5.0, 5.0, 250.0, 5.0, 50.0, 50.0, 5.0, 5.0, 5.0, 5.0, 5.0, 5.0]
r_diag = [10000.0, 10000.0, 10000.0, 10000.0]
[[controllers]]
kind = "energy"
k_e = 3.0
[[controllers]]
kind = "lqr"
[[controllers]]
kind = "pole-placement"
{extra}
"#
    );
    Scenario::from_toml(&text).map_err(|e| e.to_string())
}

fn scenario(extra: &str) -> Scenario {
    match try_scenario(extra) {
        Ok(s) => s,
        Err(e) => panic!("test scenario: {e}"),
    }
}

#[test]
fn the_sampler_recovers_the_region_of_a_known_system() {
    // ẋ = −x + x³: the origin attracts exactly |x| < 1 (x = ±1 are equilibria, beyond them
    // x runs away). Sample |x0| in [0, 2] in shells of 0.1, fly RK4 for 20 s.
    let f = |x: f64| -x + x * x * x;
    let fly = |mut x: f64| {
        let dt = 0.01;
        for _ in 0..2000 {
            let k1 = f(x);
            let k2 = f(x + 0.5 * dt * k1);
            let k3 = f(x + 0.5 * dt * k2);
            let k4 = f(x + dt * k3);
            x += dt / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4);
            if !x.is_finite() || x.abs() > 1e6 {
                return false;
            }
        }
        x.abs() < 1e-3
    };
    let mut rng = quadctl::rng::Rng::new(11);
    let mut samples = Vec::new();
    let mut points = Vec::new();
    for i in 0..20 {
        for _ in 0..50 {
            let r = 0.1 * (i as f64 + rng.uniform());
            let x0 = if rng.uniform() < 0.5 { -r } else { r };
            let ok = fly(x0);
            samples.push(Judged {
                radius: r,
                recovered: ok,
                ended: if ok { roa::RECOVERED } else { "lost" },
                shell: None,
            });
            // V = x², V̇ = 2x(−x + x³): negative exactly inside |x| < 1.
            let mut state = [0.0; 12];
            state[0] = x0;
            points.push(LevelPoint {
                v: x0 * x0,
                v_dot: Ok(2.0 * x0 * f(x0)),
                at_equilibrium: x0.abs() < 1e-3,
                state,
            });
        }
    }
    let shells = roa::shells(&samples, 0.1, 2.0);
    assert_eq!(shells.len(), 20);
    for (i, s) in shells.iter().enumerate() {
        assert_eq!(s.samples, 50);
        let expected = if i < 10 { 50 } else { 0 };
        assert_eq!(s.survived, expected, "shell {i}: {s:?}");
        let [lo, hi] = s.wilson95.unwrap();
        let p = s.survived as f64 / 50.0;
        assert!(lo <= p + 1e-12 && p <= hi + 1e-12, "{lo} {p} {hi}");
    }
    let r = roa::largest_recovered(&samples).unwrap();
    assert!(r < 1.0 && r > 0.98, "{r}");
    let level = roa::lyapunov_level(&points);
    let c = level.c.unwrap();
    assert!(c < 1.0 && c > 0.96, "{c}");
    let cx = level.counterexample.unwrap();
    assert!(cx.v >= 1.0 && cx.v < 1.05, "{cx:?}");
    let inside = points
        .iter()
        .filter(|p| !p.at_equilibrium && p.v < 1.0)
        .count() as u64;
    assert!(inside > 450);
    assert_eq!(level.samples, inside);
}

#[test]
fn v_dot_equals_the_analytic_derivative_on_the_design_model() {
    // LQR: V = x̄ᵀ P x̄, so V̇ = 2 x̄ᵀ P f(x, κ(x)) exactly (the yaw error is wrapped, so
    // ψ stays away from ±π here).
    let s = scenario("");
    let lqr = s.designs().iter().find(|d| d.label == "lqr").unwrap();
    let quadctl::control::Law::Linear(l) = lqr.controller.law() else {
        panic!("lqr is linear")
    };
    let p = l.lanes().p.unwrap();
    let plant = Plant {
        model: s.model(),
        wind: &Wind::None,
        aero: s.aero(),
    };
    let x_ref = s.reference().state(0.0);
    let mut rng = quadctl::rng::Rng::new(5);
    let mut worst: f64 = 0.0;
    for _ in 0..500 {
        let x = roa::initial_state(
            [x_ref[0], x_ref[1], x_ref[2], 0.0],
            2.5 * rng.uniform(),
            6.0 * rng.uniform(),
            Vector3::new(rng.normal(), rng.normal(), rng.normal()),
            Vector3::new(rng.normal(), rng.normal(), rng.normal()) * 0.5,
            Vector3::new(rng.normal(), rng.normal(), rng.normal()),
        );
        if x[4].abs() > 1.4 {
            continue;
        }
        let c = lqr.controller.as_ref();
        let u = c.control(&x, &x_ref).unwrap();
        let f = plant.derivative(0.0, &x, &u).unwrap();
        let e: State = x - x_ref;
        let analytic = 2.0 * e.dot(&(p * f));
        let numeric = roa::v_dot(c, &plant, &x, &x_ref).unwrap().unwrap();
        let rel = (numeric - analytic).abs() / analytic.abs().max(1.0);
        worst = worst.max(rel);
    }
    assert!(worst < 1e-6, "{worst}");
    // Near the equilibrium the LQR's V decreases (the linear closed loop's
    // V̇ = −x̄ᵀ (Q + Kᵀ R K) x̄).
    let mut x = x_ref;
    x[0] += 1e-3;
    x[5] += 1e-3;
    x[10] -= 1e-3;
    let d = roa::v_dot(lqr.controller.as_ref(), &plant, &x, &x_ref)
        .unwrap()
        .unwrap();
    assert!(d < 0.0, "{d}");
}

/// Cheap analysis settings for the test scenario.
const SMALL: &str = r#"
[analysis.roa]
samples_per_shell = 12
shell_width_deg = 30
duration = 20.0
lyapunov_samples = 400
[analysis.worst_gust]
azimuths_deg = [0.0, 90.0, 200.0]
elevations_deg = [0.0]
onsets = [2.0]
deviation_bound = 1.0
max_peak = 30.0
relative_tolerance = 0.004
settle_time = 2.0
refine_levels = 0
"#;

#[test]
fn the_quadrotor_region_is_counted_whole_and_repeats() {
    let s = scenario(SMALL);
    let a = roa::analyze(&s, &no_progress).unwrap();
    let b = roa::analyze(&s, &no_progress).unwrap();
    assert_eq!(
        a.to_json().unwrap(),
        b.to_json().unwrap(),
        "same seed, same report"
    );
    assert_eq!(a.order, ["energy", "lqr", "pole-placement"]);
    for (label, c) in &a.controllers {
        assert_eq!(c.shells.len(), 6, "{label}");
        assert!(c.shells.iter().all(|sh| sh.samples == 12));
        let counted: u64 = c.shells.iter().flat_map(|sh| sh.ended.values()).sum();
        assert_eq!(counted, 72);
        // A small tilt from hover recovers.
        assert_eq!(c.shells[0].survived, 12, "{label}: {:?}", c.shells[0]);
        let m = c.max_recovered_tilt_deg.unwrap();
        assert!((0.0..=180.0).contains(&m) && m >= 20.0, "{label}: {m}");
        // Pole placement has no Lyapunov function; the others have a level.
        assert_eq!(c.lyapunov_level.is_some(), label != "pole-placement");
        if let Some(l) = &c.lyapunov_level {
            assert_eq!(l.checked, 400);
            assert!(l.samples > 0, "{label}: {l:?}");
        }
    }
    // The samples agree with the shells.
    let lqr: Vec<_> = a.samples.iter().filter(|r| r.controller == "lqr").collect();
    assert_eq!(lqr.len(), 72);
    let survived: u64 = a.controllers["lqr"].shells.iter().map(|s| s.survived).sum();
    assert_eq!(lqr.iter().filter(|r| r.recovered).count() as u64, survived);
    // A different seed draws different states.
    let c = roa::analyze(
        &scenario(&SMALL.replace("[analysis.worst_gust]", "seed = 3\n[analysis.worst_gust]")),
        &no_progress,
    )
    .unwrap();
    assert_eq!(c.settings.seed, 3);
    assert_ne!(c.samples[0].x0, a.samples[0].x0);
}

/// The smallest defeating peak by bisection of single scalar flights, to `rel` of it.
fn single_bisection(
    search: &Search<'_>,
    d: &quadctl::control::Design,
    az: f64,
    max: f64,
) -> Option<f64> {
    if !search.single(d, 0, az, 0.0, max) {
        return None;
    }
    let (mut lo, mut hi) = (0.0, max);
    while hi - lo > 0.004 * hi {
        let mid = 0.5 * (lo + hi);
        if search.single(d, 0, az, 0.0, mid) {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    Some(0.5 * (lo + hi))
}

#[test]
fn the_gust_boundary_agrees_with_single_flights_and_grows_with_the_bound() {
    let s = scenario(SMALL);
    let r = worst_gust::analyze(&s, &no_progress).unwrap();
    let search = Search::new(&s).unwrap();
    for label in ["energy", "pole-placement"] {
        let d = s.designs().iter().find(|d| d.label == label).unwrap();
        let c = &r.controllers[label];
        assert!(!c.nominal_defeated);
        assert_eq!(c.boundary.len(), 3);
        for p in &c.boundary {
            let peak = p.peak.expect("defeated below 30 m/s");
            let [lo, hi] = p.bracket.unwrap();
            assert!(lo < peak && peak < hi && hi - lo <= 0.004 * hi);
            let single = single_bisection(&search, d, p.azimuth_deg, 30.0).unwrap();
            assert!(
                (single - peak).abs() <= 0.004 * peak,
                "{label} {}: lanes {peak}, single flights {single}",
                p.azimuth_deg
            );
            let rc = p.recheck.unwrap();
            assert!(rc.agrees, "{label}: {p:?}");
        }
    }
    // A larger bound is never reached by a smaller gust.
    let loose = worst_gust::analyze(
        &scenario(&SMALL.replace("deviation_bound = 1.0", "deviation_bound = 2.0")),
        &no_progress,
    )
    .unwrap();
    for (label, c) in &r.controllers {
        for (a, b) in c.boundary.iter().zip(&loose.controllers[label].boundary) {
            assert_eq!(a.azimuth_deg, b.azimuth_deg);
            let (pa, pb) = (a.peak.unwrap(), b.peak.unwrap_or(f64::INFINITY));
            assert!(pb >= pa, "{label} {}: {pa} then {pb}", a.azimuth_deg);
        }
    }
}

#[test]
fn bad_settings_name_their_key_and_the_rigid_body_plant_is_refused() {
    for (extra, key) in [
        (
            "[analysis.roa]\nshell_width_deg = 0",
            "analysis.roa.shell_width_deg",
        ),
        (
            "[analysis.worst_gust]\nazimuths_deg = [400]",
            "analysis.worst_gust.azimuths_deg[0]",
        ),
    ] {
        let msg = try_scenario(extra).err().unwrap_or_default();
        assert!(msg.contains(key), "{extra}: {msg}");
    }
    let s = scenario(&format!(
        "{SMALL}\n[plant]\nkind = \"rigid-body\"\nsaturation = \"attitude-first\"\n"
    ));
    let e = roa::analyze(&s, &no_progress).unwrap_err().to_string();
    assert!(e.contains("[plant]"), "{e}");
    let e = worst_gust::analyze(&s, &no_progress)
        .unwrap_err()
        .to_string();
    assert!(e.contains("[plant]"), "{e}");
}

#[test]
fn the_command_writes_the_analyses_and_a_page_that_renders_offline() {
    let dir = temp("analyze-cli");
    let file = dir.join("s.toml");
    std::fs::write(&file, scenario(SMALL).to_toml()).unwrap();
    let out = dir.join("out");
    let o = quadctl()
        .args([
            "analyze",
            file.to_str().unwrap(),
            "--what",
            "roa,worst-gust",
            "--out",
        ])
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let roa: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("roa.json")).unwrap()).unwrap();
    for label in ["energy", "lqr", "pole-placement"] {
        let c = &roa[label];
        assert!(c["max_recovered_tilt_deg"].is_number(), "{label}");
        let sh = &c["shells"][0];
        for k in ["tilt_deg", "samples", "survived", "wilson95"] {
            assert!(!sh[k].is_null(), "{label} shell {k}");
        }
        assert!(c.get("lyapunov_level").is_some());
    }
    assert!(roa["lqr"]["lyapunov_level"]["c"].is_number());
    assert!(roa["pole-placement"]["lyapunov_level"].is_null());
    let g: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("worst_gust.json")).unwrap())
            .unwrap();
    assert!(g["lqr"]["criterion"]["deviation_bound"].is_number());
    let p = &g["lqr"]["boundary"][0];
    for k in ["azimuth_deg", "elevation_deg", "peak"] {
        assert!(p[k].is_number(), "{k}");
    }
    let pq = std::fs::read(out.join("roa.parquet")).unwrap();
    assert_eq!(&pq[..4], b"PAR1");
    let page = std::fs::read_to_string(out.join("report.html")).unwrap();
    for id in [
        "roa-summary",
        "roa-shells",
        "roa-heat-roll-pitch-0",
        "roa-heat-tilt-climb-2",
        "worst-gust-summary",
        "worst-gust-polar-0",
    ] {
        assert!(page.contains(&format!("id=\"{id}\"")), "{id} missing");
    }
    browser_check(&out.join("report.html"), &dir.join("browser"));
}

// ---- The browser check (Chromium from tests/common/browser.rs).

/// Chromium's stdout for `page`, with no console message in its log.
fn rendered(bin: &Path, page: &Path, work: &Path, extra: &[String]) -> String {
    let (out, log) = run_chromium(bin, page, work, extra);
    let console: Vec<&str> = log
        .lines()
        .filter(|l| l.contains(":CONSOLE") || l.contains("Uncaught"))
        .collect();
    assert!(console.is_empty(), "console messages: {console:?}");
    out
}

fn browser_check(page: &Path, work: &Path) {
    let Some(bin) = chromium() else { return };
    let source = std::fs::read_to_string(page).unwrap();
    let dom = rendered(&bin, page, &work.join("dom"), &["--dump-dom".into()]);
    let n = source.matches("<table").count();
    assert!(n >= 3);
    assert_eq!(dom.matches("<table").count(), n, "every table is rendered");
    assert_eq!(
        dom.matches("<caption>").count(),
        n,
        "every table has a heading"
    );
    assert!(
        dom.contains("<svg") && dom.contains("<polygon"),
        "the polar plot is drawn"
    );
    assert!(!dom.contains("<script"), "the page has a script");
    assert!(
        !dom.to_ascii_lowercase().contains("src=\"http"),
        "network sources"
    );
    let shot = work.join("shot.png");
    rendered(
        &bin,
        page,
        &work.join("shot"),
        &[
            format!("--screenshot={}", shot.display()),
            "--window-size=1280,3000".into(),
        ],
    );
    let img = image::load_from_memory(&std::fs::read(&shot).unwrap())
        .unwrap()
        .to_rgb8();
    let ink = img.pixels().filter(|p| p.0 != [255, 255, 255]).count() as f64
        / (img.width() * img.height()) as f64;
    assert!(ink > 0.01, "the screenshot is blank ({ink})");
}
