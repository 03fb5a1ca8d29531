//! `kind = "linear"`, a linear feedback with a given gain: LQR's gain flies LQR's trajectory
//! (scalar engine and lanes), `u0` shifts the input at zero error (checked against a closed
//! form), and bad gains are refused naming the key.

use crate::common::flight;
use quadctl::control::{ControllerKind, design_lqr};
use quadctl::runner::batch_vehicle;
use quadctl::scenario::Scenario;
use quadctl::sim::{Status, batch};

/// The minimum-snap square of paper case 1, shortened, flown by `lqr` and by `linear`
/// entries whose gain is `K` written as TOML (Rust's `{:?}` of an `f64` reads back exactly).
fn scenario_with(k_rows: &str, extra: &str) -> Scenario {
    let base = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/scenarios/paper-case1-min-snap.toml"
    ))
    .unwrap();
    let text = format!("{base}\n[[controllers]]\nkind = \"linear\"\ngain = {k_rows}\n{extra}\n");
    Scenario::from_toml(&text).unwrap()
}

fn toml_rows(k: &quadctl::control::Gain) -> String {
    let rows: Vec<String> = (0..4)
        .map(|i| {
            let r: Vec<String> = (0..12).map(|j| format!("{:?}", k[(i, j)])).collect();
            format!("[{}]", r.join(", "))
        })
        .collect();
    format!("[{}]", rows.join(", "))
}

fn lqr_gain(s: &Scenario) -> quadctl::control::Gain {
    design_lqr(s.model(), s.weights().unwrap()).unwrap().k
}

#[test]
fn lqr_gain_flies_the_lqr_trajectory_to_1e_12() {
    let model_k = {
        let s = Scenario::from_toml(
            &std::fs::read_to_string(concat!(
                env!("CARGO_MANIFEST_DIR"),
                "/scenarios/paper-case1-min-snap.toml"
            ))
            .unwrap(),
        )
        .unwrap();
        lqr_gain(&s)
    };
    // The paper's case 1 weights: the gain is the paper's LQR gain, not a trivial one.
    assert!(model_k.iter().filter(|v| v.abs() > 1e-3).count() >= 12);
    let s = scenario_with(&toml_rows(&model_k), "");
    let d = s.select(Some("linear"))[0];
    assert_eq!(d.controller.kind(), ControllerKind::Linear);
    let (a, b) = (flight(&s, "lqr"), flight(&s, "linear"));
    assert_eq!(a.outcome.status, Status::Ok);
    assert_eq!(b.outcome.status, Status::Ok);
    assert_eq!(a.samples.len(), b.samples.len());
    let mut worst = 0.0f64;
    for (p, q) in a.samples.iter().zip(&b.samples) {
        assert_eq!(p.t, q.t);
        for (x, y) in p.x.iter().zip(q.x.iter()).chain(p.u.iter().zip(q.u.iter())) {
            worst = worst.max((x - y).abs() / x.abs().max(1.0));
        }
        // LQR has V = x̄ᵀ P x̄; a given gain has no Lyapunov function.
        assert!(p.lyapunov.is_some() && q.lyapunov.is_none());
    }
    assert!(worst <= 1e-12, "largest relative difference {worst:e}");
    // The vehicle moved: the comparison is of a flown square, not of a hover.
    let reach = a
        .samples
        .iter()
        .map(|p| p.x[0].abs() + p.x[2].abs())
        .fold(0.0, f64::max);
    assert!(reach > 20.0, "{reach}");
    // In lanes too: the batched engine flies the linear entry like the lqr one.
    let lanes = |label: &str| {
        let v = batch_vehicle(&s, s.select(Some(label))[0]).unwrap();
        batch::fly::<batch::Lane4>(vec![v]).unwrap().remove(0)
    };
    let (la, lb) = (lanes("lqr"), lanes("linear"));
    assert_eq!(la.final_state, lb.final_state);
    let rel = (lb.final_state - b.outcome.final_state).norm() / b.outcome.final_state.norm();
    assert!(rel <= 1e-9, "lanes vs scalar {rel:e}");
}

/// With `K = 0` the law is the constant `u0`: from rest at the origin a thrust `m g + δ` with
/// no torque climbs as `z = ½ (δ/m) t²` (the paper model, level attitude), exactly but for
/// the integrator's round-off (RK4 is exact on a quadratic).
#[test]
fn u0_is_the_input_at_zero_error() {
    let zeros = "[[0.0,0.0,0.0,0.0,0.0,0.0,0.0,0.0,0.0,0.0,0.0,0.0],[0.0,0.0,0.0,0.0,0.0,0.0,0.0,0.0,0.0,0.0,0.0,0.0],[0.0,0.0,0.0,0.0,0.0,0.0,0.0,0.0,0.0,0.0,0.0,0.0],[0.0,0.0,0.0,0.0,0.0,0.0,0.0,0.0,0.0,0.0,0.0,0.0]]";
    let delta = 0.5;
    let hover = |extra: &str| {
        Scenario::from_toml(&format!(
            "{}\n[[controllers]]\nkind = \"linear\"\ngain = {zeros}\n{extra}\n",
            crate::common::CASE1
        ))
        .unwrap()
    };
    let s = hover(&format!("u0 = [{}, 0.0, 0.0, 0.0]", 9.81 + delta));
    let f = flight(&s, "linear");
    // Until the envelope stops the climb (the reference is left behind).
    assert!(f.samples.len() > 1000, "{}", f.samples.len());
    for p in &f.samples {
        let z = 0.5 * delta * p.t * p.t;
        assert!(
            (p.x[2] - z).abs() <= 1e-9 * z.max(1.0),
            "t = {}: z = {} vs {z}",
            p.t,
            p.x[2]
        );
        assert_eq!(p.u[0], 9.81 + delta);
    }
    // Without u0 it is the hover input: the vehicle stays at the origin.
    let h = flight(&hover(""), "linear");
    assert!(h.outcome.final_state.norm() == 0.0);
}

fn load_error(rows: &str, extra: &str) -> String {
    let base = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/scenarios/paper-case1-min-snap.toml"
    ))
    .unwrap();
    let text = format!("{base}\n[[controllers]]\nkind = \"linear\"\n{rows}\n{extra}\n");
    Scenario::from_toml(&text).unwrap_err().to_string()
}

#[test]
fn bad_gains_name_the_key_and_what_is_allowed() {
    let s = Scenario::from_toml(
        &std::fs::read_to_string(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/scenarios/paper-case1-min-snap.toml"
        ))
        .unwrap(),
    )
    .unwrap();
    let good = toml_rows(&lqr_gain(&s));
    // Missing gain.
    let e = load_error("", "");
    assert!(
        e.contains("controllers[4].gain") && e.contains("4 rows"),
        "{e}"
    );
    // Three rows.
    let three = good.rsplit_once(", [").unwrap().0.to_string() + "]";
    let e = load_error(&format!("gain = {three}"), "");
    assert!(
        e.contains("controllers[4].gain") && e.contains("3 rows"),
        "{e}"
    );
    // A row of 11.
    let short = {
        let (first, rest) = good.split_once("], ").unwrap();
        let first = first.rsplit_once(", ").unwrap().0;
        format!("{first}], {rest}")
    };
    let e = load_error(&format!("gain = {short}"), "");
    assert!(
        e.contains("controllers[4].gain") && e.contains("[11, 12, 12, 12]"),
        "{e}"
    );
    // A non-finite entry is named by row and column.
    let mut k = lqr_gain(&s);
    k[(2, 5)] = f64::NAN;
    let e = load_error(
        &format!("gain = {}", toml_rows(&k).replace("NaN", "nan")),
        "",
    );
    assert!(
        e.contains("controllers[4].gain[2][5]") && e.contains("tau_theta") && e.contains("phi"),
        "{e}"
    );
    // u0 of three values.
    let e = load_error(&format!("gain = {good}"), "u0 = [9.81, 0.0, 0.0]");
    assert!(
        e.contains("controllers[4].u0") && e.contains("4 values"),
        "{e}"
    );
    let e = load_error(&format!("gain = {good}"), "u0 = [9.81, 0.0, 0.0, inf]");
    assert!(e.contains("controllers[4].u0[3]"), "{e}");
    // A custom law is never read from a file.
    let text = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/scenarios/paper-case1-min-snap.toml"
    ))
    .unwrap()
        + "\n[[controllers]]\nkind = \"custom\"\n";
    let e = Scenario::from_toml(&text).unwrap_err().to_string();
    assert!(e.contains("custom") && e.contains("linear"), "{e}");
}

/// `summary.json` echoes a `linear` entry's `gain` (4 rows of 12) and the `u0` in force (its
/// own, or the hover input `[m g, 0, 0, 0]`); the echo written back as the entry's keys flies
/// the same trajectory, bit for bit.
#[test]
fn the_settings_echo_of_a_linear_entry_flies_the_same_trajectory() {
    let base = Scenario::from_toml(crate::common::CASE1).unwrap();
    let k = lqr_gain(&base);
    let echo = |s: &Scenario| {
        let f = flight(s, "linear");
        let summary = quadctl::runner::summary(s, s.select(Some("linear"))[0], &f);
        let v = serde_json::to_value(&summary).unwrap();
        (f, v["controller_settings"]["linear"].clone())
    };
    for extra in ["", "u0 = [9.9, 0.01, -0.02, 0.03]"] {
        let s = scenario_with(&toml_rows(&k), extra);
        let (f, lin) = echo(&s);
        let gain = lin["gain"]
            .as_array()
            .expect("controller_settings.linear.gain");
        assert_eq!(gain.len(), 4);
        for (i, row) in gain.iter().enumerate() {
            let row = row.as_array().unwrap();
            assert_eq!(row.len(), 12);
            for (j, v) in row.iter().enumerate() {
                assert_eq!(v.as_f64().unwrap(), k[(i, j)]);
            }
        }
        let u0: Vec<f64> = lin["u0"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_f64().unwrap())
            .collect();
        let p = s.model().params();
        let want = if extra.is_empty() {
            vec![p.mass * p.g, 0.0, 0.0, 0.0]
        } else {
            vec![9.9, 0.01, -0.02, 0.03]
        };
        assert_eq!(u0, want);
        // The echo as the entry's keys (JSON arrays are TOML arrays).
        let again = scenario_with(&lin["gain"].to_string(), &format!("u0 = {}", lin["u0"]));
        let (g, lin2) = echo(&again);
        assert_eq!(lin2, lin);
        assert_eq!(f.samples.len(), g.samples.len());
        for (a, b) in f.samples.iter().zip(&g.samples) {
            assert_eq!((a.t, a.x, a.u), (b.t, b.x, b.u));
        }
    }
}
