//! Outcomes at the edge of the envelope: every status a flight can end with, in the scalar and
//! the batched engine, the exit code, the open-loop exemption from the Euler guard, and roll
//! errors wrapped like yaw.

use crate::common::{CASE1, CASE2, flight, quadctl};
use quadctl::runner::batch_vehicle;
use quadctl::scenario::{Override, Scenario};
use quadctl::sim::envelope::tilt;
use quadctl::sim::{LostReason, Outcome, Status, batch};

fn set(text: &str, overrides: &[&str]) -> Scenario {
    let o: Vec<Override> = overrides.iter().map(|t| t.parse().unwrap()).collect();
    Scenario::from_toml(text)
        .unwrap()
        .with_overrides(&o)
        .unwrap()
}

fn batched(s: &Scenario, label: &str) -> Outcome {
    let d = s.select(Some(label))[0];
    let v = batch_vehicle(s, d).expect("a design-model flight");
    batch::fly::<batch::Lane4>(vec![v]).unwrap().remove(0)
}

/// The status's time and value, and that both engines agree on them.
fn same_in_lanes(s: &Scenario, label: &str, scalar: &Outcome) {
    let lanes = batched(s, label);
    match (scalar.status, lanes.status) {
        (
            Status::Lost {
                t: a,
                reason: ra,
                value: va,
            },
            Status::Lost {
                t: b,
                reason: rb,
                value: vb,
            },
        ) => {
            assert_eq!((a, ra), (b, rb));
            assert!((va - vb).abs() <= 1e-9 * va.abs(), "{va} vs {vb}");
        }
        (Status::Crashed { t: a, z: za }, Status::Crashed { t: b, z: zb }) => {
            assert_eq!(a, b);
            assert!((za - zb).abs() <= 1e-9 * za.abs().max(1.0));
        }
        (a, b) => assert_eq!(a, b),
    }
    assert_eq!(scalar.rows, lanes.rows);
    assert!((scalar.max_tilt - lanes.max_tilt).abs() <= 1e-9 * scalar.max_tilt.max(1e-3));
}

#[test]
fn a_vehicle_rolled_over_by_the_gust_is_lost_not_ok() {
    // Case 2 with a 15 m/s gust: the energy law rolls past 90° (it used to roll a full turn and
    // come to rest far away, reported ok).
    let s = set(CASE2, &["wind.peak=15"]);
    let f = flight(&s, "energy");
    let Status::Lost { t, reason, value } = f.outcome.status else {
        panic!("{:?}", f.outcome.status);
    };
    assert_eq!(reason, LostReason::Tilt);
    assert!(value > 90f64.to_radians(), "{value}");
    // The state that tripped is the last logged one, at the status's time, and its tilt is the
    // value; the state before it was still inside.
    let last = f.samples.last().unwrap();
    assert_eq!(last.t, t);
    assert_eq!(f.outcome.end_time, t);
    assert!((tilt(&last.x) - value).abs() < 1e-12);
    let before = &f.samples[f.samples.len() - 2];
    assert!(tilt(&before.x) <= 90f64.to_radians());
    assert!((f.outcome.max_tilt - value).abs() < 1e-12);
    assert!(t < 250.0);
    same_in_lanes(&s, "energy", &f.outcome);
}

#[test]
fn the_paper_runs_stay_ok_and_inside_the_envelope() {
    for (text, labels) in [
        (CASE1, &["energy", "pole-placement"][..]),
        (CASE2, &["energy", "lqr"][..]),
    ] {
        let s = Scenario::from_toml(text).unwrap();
        for l in labels {
            let f = flight(&s, l);
            assert_eq!(f.outcome.status, Status::Ok, "{l}");
            let peak = f.samples.iter().map(|x| tilt(&x.x)).fold(0.0, f64::max);
            assert!((f.outcome.max_tilt - peak).abs() < 1e-12, "{l}");
            assert!(peak < 40f64.to_radians(), "{l}: {}", peak.to_degrees());
        }
    }
}

#[test]
fn below_the_ground_is_crashed() {
    // Case 1 dips below z = 0 on its way down to the first corner.
    let s = set(CASE1, &["envelope.ground_z=0.0"]);
    let f = flight(&s, "energy");
    let Status::Crashed { t, z } = f.outcome.status else {
        panic!("{:?}", f.outcome.status);
    };
    assert!(z < 0.0);
    let last = f.samples.last().unwrap();
    assert_eq!((last.t, last.x[2]), (t, z));
    assert!(f.samples.iter().rev().skip(1).all(|x| x.x[2] >= 0.0));
    same_in_lanes(&s, "energy", &f.outcome);
}

#[test]
fn too_far_from_the_reference_is_lost_by_distance() {
    // Case 2's gust pushes both laws about 18 m off; a 1 m limit trips during the gust.
    let s = set(
        CASE2,
        &[
            "envelope.max_position_error=1.0",
            "initial.position=[20.0, 20.0, 20.0]",
        ],
    );
    for l in ["energy", "lqr"] {
        let f = flight(&s, l);
        let Status::Lost { t, reason, value } = f.outcome.status else {
            panic!("{l}: {:?}", f.outcome.status);
        };
        assert_eq!(reason, LostReason::Distance);
        assert!(value > 1.0 && value < 1.01, "{l}: {value}");
        let dist =
            |x: &quadctl::sim::Sample| (x.x.fixed_rows::<3>(0) - x.x_ref.fixed_rows::<3>(0)).norm();
        let last = f.samples.last().unwrap();
        assert_eq!(last.t, t);
        assert!((dist(last) - value).abs() < 1e-12);
        assert!(dist(&f.samples[f.samples.len() - 2]) <= 1.0);
        same_in_lanes(&s, l, &f.outcome);
    }
}

#[test]
fn switching_the_tilt_limit_off_lets_the_flight_go_on() {
    let s = set(CASE2, &["wind.peak=15", "envelope.max_tilt_deg=\"off\""]);
    let f = flight(&s, "energy");
    // With no tilt limit it rolls over, and ends by the singularity guard or at the end.
    assert!(
        !matches!(f.outcome.status, Status::Lost { .. }),
        "{:?}",
        f.outcome.status
    );
    assert!(f.outcome.max_tilt > 90f64.to_radians());
    let tighter = set(CASE2, &["envelope.max_tilt_deg=10"]);
    assert!(matches!(
        flight(&tighter, "lqr").outcome.status,
        Status::Lost {
            reason: LostReason::Tilt,
            ..
        }
    ));
}

/// A rigid body (the paper's vehicle with rotors) under a constant roll torque from its rotor
/// speeds: the left rotors faster than the right, no pitch or yaw torque.
const TUMBLE: &str = r#"
name = "tumble"
[plant]
kind = "rigid-body"
[simulation]
dt = 0.001
control_period = 0.001
duration = 3.0
[initial]
position = [0.0, 0.0, 10.0]
[weights]
q_diag = [1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1]
r_diag = [1, 1, 1, 1]
[[controllers]]
kind = "open-loop"
rotor_speeds = [[0.0, 700.0, 300.0, 300.0, 700.0]]
"#;

#[test]
fn an_open_loop_rigid_body_tumbles_through_ninety_degrees_for_its_whole_duration() {
    let s = Scenario::from_toml(TUMBLE).unwrap();
    let f = flight(&s, "open-loop");
    assert_eq!(
        f.outcome.status,
        Status::Ok,
        "{}",
        f.outcome.status.describe()
    );
    assert_eq!(f.outcome.end_time, 3.0);
    assert_eq!(f.samples.len(), 3001);
    // The tilt from the quaternion (R₃₃ = 1 − 2(qx² + qy²)) passes 90° and 180° and comes back.
    let tilts: Vec<f64> = f
        .samples
        .iter()
        .map(|x| {
            let q = x.rotors.unwrap().quaternion;
            (1.0 - 2.0 * (q[1] * q[1] + q[2] * q[2]))
                .clamp(-1.0, 1.0)
                .acos()
                .to_degrees()
        })
        .collect();
    let peak = tilts.iter().copied().fold(0.0, f64::max);
    assert!(peak > 179.0, "{peak}");
    let crossings = tilts
        .windows(2)
        .filter(|w| (w[0] - 90.0) * (w[1] - 90.0) < 0.0)
        .count();
    assert!(crossings >= 2, "{crossings}");
    assert!((f.outcome.max_tilt.to_degrees() - peak).abs() < 1e-6);
    // A tilt limit set in the file applies to open-loop flights too.
    let limited = set(TUMBLE, &["envelope.max_tilt_deg=90"]);
    let g = flight(&limited, "open-loop");
    assert!(
        matches!(g.outcome.status, Status::Lost { reason: LostReason::Tilt, t, .. } if t < 3.0),
        "{:?}",
        g.outcome.status
    );
}

#[test]
fn roll_errors_are_wrapped_like_yaw() {
    // Starting at φ = 2π − 0.1 is starting at φ = −0.1: the laws see the same error.
    let base = ["simulation.duration=10.0", "wind.peak=0.0"];
    let a = set(
        CASE2,
        &[&base[..], &["initial.attitude=[0.0, 0.0, -0.1]"]].concat(),
    );
    let turned = format!(
        "initial.attitude=[0.0, 0.0, {}]",
        2.0 * std::f64::consts::PI - 0.1
    );
    let b = set(CASE2, &[&base[..], &[turned.as_str()]].concat());
    for l in ["energy", "lqr"] {
        let (fa, fb) = (flight(&a, l), flight(&b, l));
        assert_eq!(fa.outcome.status, Status::Ok);
        assert_eq!(fb.outcome.status, Status::Ok);
        for (p, q) in fa.samples.iter().zip(&fb.samples) {
            for i in [0, 1, 2, 3, 4, 6, 7, 8] {
                assert!((p.x[i] - q.x[i]).abs() < 1e-9, "{l} t = {} x[{i}]", p.t);
            }
            assert!((p.u - q.u).amax() < 1e-9, "{l} t = {}", p.t);
        }
    }
}

#[test]
fn every_non_ok_status_exits_3_with_its_kind_in_the_summary() {
    let dir = std::env::temp_dir().join(format!("quadctl-outcomes-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("case2.toml");
    std::fs::write(&file, CASE2).unwrap();
    for (i, (sets, kind)) in [
        (&["wind.peak=15"][..], "lost"),
        (&["envelope.ground_z=-0.5", "wind.peak=15"][..], "crashed"),
    ]
    .iter()
    .enumerate()
    {
        let out = dir.join(format!("out{i}"));
        let mut c = quadctl();
        c.arg("run")
            .arg(&file)
            .args(["--controller", "energy", "--out"])
            .arg(&out);
        for s in *sets {
            c.args(["--set", s]);
        }
        let o = c.output().unwrap();
        assert_eq!(
            o.status.code(),
            Some(3),
            "{}",
            String::from_utf8_lossy(&o.stderr)
        );
        let text = std::fs::read_to_string(out.join("energy/summary.json")).unwrap();
        let v: serde_json::Value = serde_json::from_str(&text).unwrap();
        assert_eq!(v["status"]["kind"], *kind, "{text}");
        assert!(v["max_tilt_deg"].as_f64().unwrap() > 0.0);
        // The CSV up to that point is kept, and ends at the status's time.
        let csv = std::fs::read_to_string(out.join("energy/trajectory.csv")).unwrap();
        let last_t: f64 = csv
            .lines()
            .last()
            .unwrap()
            .split(',')
            .next()
            .unwrap()
            .parse()
            .unwrap();
        assert!((last_t - v["status"]["t"].as_f64().unwrap()).abs() < 1e-9);
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn bad_envelope_values_name_their_key() {
    for (set_, key) in [
        ("envelope.max_tilt_deg=0", "envelope.max_tilt_deg"),
        ("envelope.max_tilt_deg=200", "envelope.max_tilt_deg"),
        (
            "envelope.max_position_error=-1",
            "envelope.max_position_error",
        ),
    ] {
        let o: Override = set_.parse().unwrap();
        let e = Scenario::from_toml(CASE2)
            .unwrap()
            .with_overrides(&[o])
            .unwrap_err();
        assert_eq!(e.key(), Some(key), "{e}");
    }
    let o: Override = "envelope.ground_z=\"of\"".parse().unwrap();
    let e = Scenario::from_toml(CASE2)
        .unwrap()
        .with_overrides(&[o])
        .unwrap_err();
    assert!(e.to_string().contains("\"off\""), "{e}");
}
