//! The rigid body with rotors in lanes (`RigidBodyLanes`) in the engine against the same
//! flights on the per-lane scalar plant (`PerLane<RigidBodyPlant>`) in `Lane4` and flown alone:
//! Crazyflie hover flights in a gust (sensors off), batches of four and of three (a padded
//! lane), with the law in lanes and with each lane's own controller, one lane lost early. Every
//! outcome (status, end time, final state, every metric, rows, rotor metrics) and every logged
//! row must agree bit for bit (compared through `{:?}`, which prints each `f64` exactly).

use quadctl::control::Design;
use quadctl::lanes::Lane4;
use quadctl::plant::{PerLane, PlantState, from_euler_state};
use quadctl::runner::{accumulator, fly};
use quadctl::scenario::{Override, Scenario};
use quadctl::sim::engine::{self, Flight};
use quadctl::sim::rigid_body_plant::{BodyLanes, LanesBody};
use quadctl::sim::{Outcome, RigidBodyPlant, Sample, Status, WrenchBodyPlant};
use quadctl::wind::Aero;

const HOVER_GUST: &str = include_str!("../../scenarios/crazyflie-hover-gust.toml");

/// The shipped Crazyflie hover-gust scenario without its sensors, shortened to 7 s with the
/// gust from 2 s, with `overrides` on top.
fn scenario(overrides: &[&str]) -> Scenario {
    scenario_in(HOVER_GUST, overrides)
}

/// [`scenario`] of the text `file`.
fn scenario_in(file: &str, overrides: &[&str]) -> Scenario {
    let start = file.find("[sensors]").expect("a [sensors] table");
    let end = file.find("[weights]").expect("a [weights] table");
    let text = format!("{}{}", &file[..start], &file[end..]);
    let base = Scenario::from_toml(&text).expect("the shipped scenario");
    let mut all = vec!["simulation.duration=7.0", "wind.onset=2.0"];
    all.extend_from_slice(overrides);
    let o: Vec<Override> = all.iter().map(|t| t.parse().expect("override")).collect();
    base.with_overrides(&o).expect("overrides")
}

fn design<'a>(s: &'a Scenario, label: &str) -> &'a Design {
    s.designs()
        .iter()
        .find(|d| d.label == label)
        .unwrap_or_else(|| panic!("no design {label}"))
}

fn plant<'a>(s: &'a Scenario, d: &'a Design) -> RigidBodyPlant<'a> {
    RigidBodyPlant {
        body: s.rigid_body().expect("a rigid body"),
        wind: s.wind(),
        aero: s.aero(),
        saturation: s.plant().saturation,
        rotor_schedule: d.config.schedules().1,
    }
}

fn wrench_plant<'a>(s: &'a Scenario, _d: &'a Design) -> WrenchBodyPlant<'a> {
    WrenchBodyPlant {
        body: s.rigid_body().expect("a rigid body"),
        wind: s.wind(),
        aero: s.aero(),
    }
}

fn x0(s: &Scenario) -> PlantState {
    from_euler_state(s.x0(), &s.initial_rotor_speeds())
}

/// Which plant the batch flies on.
#[derive(Clone, Copy, Debug)]
enum Path {
    Lanes,
    PerLane,
}

/// The flights `(scenario, label)` together in `Lane4` on `path`: each outcome with its rows.
fn batch(items: &[(&Scenario, &str)], path: Path) -> Vec<(Outcome, Vec<Sample>)> {
    if items[0].0.plant().actuation == quadctl::sim::Actuation::Wrench {
        batch_of(items, path, wrench_plant)
    } else {
        batch_of(items, path, plant)
    }
}

fn batch_of<'a, P: LanesBody<'a>>(
    items: &[(&'a Scenario, &str)],
    path: Path,
    plant: impl Fn(&'a Scenario, &'a Design) -> P,
) -> Vec<(Outcome, Vec<Sample>)> {
    let designs: Vec<&Design> = items.iter().map(|(s, l)| design(s, l)).collect();
    let mut sinks: Vec<Vec<Sample>> = vec![Vec::new(); items.len()];
    let flights: Vec<Flight<'_, PlantState, Vec<Sample>>> = items
        .iter()
        .zip(&designs)
        .zip(sinks.iter_mut())
        .map(|((&(s, _), d), sink)| Flight {
            controller: d.controller.as_ref(),
            reference: s.reference(),
            x0: x0(s),
            acc: accumulator(s),
            sensors: s.sensors(),
            inputs: d.config.schedules().0,
            sink,
        })
        .collect();
    let plants: Vec<P> = items
        .iter()
        .zip(&designs)
        .map(|(&(s, _), d)| plant(s, d))
        .collect();
    let cfg = items[0].0.sim();
    let out = match path {
        Path::Lanes => {
            let aeros: Vec<&Aero> = items.iter().map(|(s, _)| s.aero()).collect();
            let p = BodyLanes::<Lane4, P>::new(plants, Some(&aeros), cfg.dt).expect("packs");
            let kind = |a: &Aero| std::mem::discriminant(a);
            let one_kind = aeros.iter().all(|a| kind(a) == kind(aeros[0]));
            assert_eq!(p.shares_aero(), one_kind);
            engine::fly_auto(&p, cfg, flights)
        }
        Path::PerLane => {
            let p = PerLane::<_, 4>::new(plants).expect("at most four");
            engine::fly_auto::<Lane4, _, _>(&p, cfg, flights)
        }
    }
    .expect("flies");
    out.into_iter()
        .zip(sinks)
        .map(|(o, rows)| {
            let o = match o {
                Ok(o) => o,
                Err(never) => match never {},
            };
            (o, rows)
        })
        .collect()
}

/// Both batch paths and every flight alone agree to the bit.
fn assert_all_agree(items: &[(&Scenario, &str)]) -> Vec<Outcome> {
    let lanes = batch(items, Path::Lanes);
    let per_lane = batch(items, Path::PerLane);
    assert_eq!(lanes.len(), items.len());
    for (i, ((&(s, label), a), b)) in items.iter().zip(&lanes).zip(&per_lane).enumerate() {
        let what = format!("flight {i} ({label})");
        assert!(a.0.rows > 100, "{what}: {} rows", a.0.rows);
        if a.0.status == Status::Ok {
            assert_eq!(a.0.rows, quadctl::sim::log_len(s.sim()), "{what}: rows");
        }
        assert_eq!(a.0.rows, a.1.len(), "{what}");
        let rotors = s.plant().actuation == quadctl::sim::Actuation::Rotors;
        assert_eq!(a.0.rotors.is_some(), rotors, "{what}: rotor metrics");
        assert_eq!(
            format!("{:?}", a.0),
            format!("{:?}", b.0),
            "{what}: lanes vs PerLane"
        );
        assert!(
            a.1 == b.1 || format!("{:?}", a.1) == format!("{:?}", b.1),
            "{what}: rows"
        );
        let alone = fly(s, design(s, label));
        assert_eq!(
            format!("{:?}", a.0),
            format!("{:?}", alone.outcome),
            "{what}: lanes vs alone"
        );
        assert_eq!(
            format!("{:?}", a.1),
            format!("{:?}", alone.samples),
            "{what}: rows alone"
        );
    }
    lanes.into_iter().map(|(o, _)| o).collect()
}

#[test]
fn four_gusty_flights_in_lanes_are_each_flown_alone_bit_for_bit() {
    let a = scenario(&[]);
    let b = scenario(&["vehicle.mass=0.032", "initial.position=[0.05, -0.02, 0.97]"]);
    let c = scenario(&["wind.peak=2.5", "aero.cd_a=6e-3"]);
    let d = scenario(&["vehicle.ixx=1.8e-5", "wind.direction=[1.0, 0.0, 0.0]"]);
    let labels: Vec<String> = a.designs().iter().map(|d| d.label.clone()).collect();
    assert!(labels.len() >= 2, "{labels:?}");
    // One law in lanes (the energy-based law on every lane) and each lane's own controller
    // (two laws mixed).
    for pick in [[0, 0, 0, 0], [0, 1, 1, 0]] {
        let items: Vec<(&Scenario, &str)> = [&a, &b, &c, &d]
            .into_iter()
            .zip(pick)
            .map(|(s, i)| (s, labels[i].as_str()))
            .collect();
        let out = assert_all_agree(&items);
        assert!(out.iter().all(|o| o.status == Status::Ok), "{out:?}");
        // The four flights differ: the batch is not one flight four times.
        assert_ne!(out[0].final_state, out[1].final_state);
        assert_ne!(out[2].final_state, out[3].final_state);
    }
}

/// The shipped file with a linear aerodynamic force instead of its quadratic one.
fn linear_aero() -> String {
    let quadratic = "kind = \"quadratic\"\nrho = 1.225\ncd_a = 4e-3";
    assert!(HOVER_GUST.contains(quadratic));
    HOVER_GUST.replace(quadratic, "kind = \"linear\"\ncoefficient = 0.01")
}

#[test]
fn three_flights_fill_a_padded_batch() {
    // Logged every 7th step: the loop then evaluates the wind itself only where it needs it.
    let a = scenario(&["simulation.log_stride=7"]);
    let b = scenario(&[
        "simulation.log_stride=7",
        "vehicle.mass=0.029",
        "wind.peak=1.0",
    ]);
    let c = scenario(&[
        "simulation.log_stride=7",
        "initial.position=[0.1, 0.0, 1.0]",
    ]);
    let l = a.designs()[1].label.clone();
    let items = [(&a, l.as_str()), (&b, l.as_str()), (&c, l.as_str())];
    let out = assert_all_agree(&items);
    assert!(out.iter().all(|o| o.status == Status::Ok));
    // Two aerodynamic kinds: each lane's own force on its own lane.
    let linear = scenario_in(
        &linear_aero(),
        &["simulation.log_stride=7", "wind.peak=2.0"],
    );
    let items = [(&a, l.as_str()), (&linear, l.as_str()), (&b, l.as_str())];
    let out = assert_all_agree(&items);
    assert!(out.iter().all(|o| o.status == Status::Ok));
}

#[test]
fn a_lane_lost_early_stops_alone() {
    let a = scenario(&[]);
    // A 40 m/s gust blows the second vehicle away, past a 0.5 m distance limit.
    let lost = scenario(&["wind.peak=40.0"]);
    let c = scenario(&["vehicle.mass=0.031"]);
    let d = scenario(&["wind.peak=0.5"]);
    let with_limit = |s: &Scenario| {
        let o: Override = "envelope.max_position_error=0.5".parse().expect("override");
        s.with_overrides(&[o]).expect("envelope")
    };
    let [a, lost, c, d] = [&a, &lost, &c, &d].map(with_limit);
    let l = a.designs()[0].label.clone();
    let items = [
        (&a, l.as_str()),
        (&lost, l.as_str()),
        (&c, l.as_str()),
        (&d, l.as_str()),
    ];
    let out = assert_all_agree(&items);
    assert!(
        matches!(out[1].status, Status::Lost { .. }),
        "{:?}",
        out[1].status
    );
    assert!(out[1].end_time < 6.0, "{}", out[1].end_time);
    for i in [0, 2, 3] {
        assert_eq!(out[i].status, Status::Ok, "flight {i}");
    }
}

#[test]
fn wrench_actuated_bodies_in_lanes_are_each_flown_alone_bit_for_bit() {
    let w = [
        "plant.actuation=\"wrench\"",
        "vehicle.drag_coefficients=[0.01, 0.01, 0.02]",
    ];
    let with = |extra: &[&'static str]| {
        let mut o = w.to_vec();
        o.extend_from_slice(extra);
        scenario(&o)
    };
    let a = with(&[]);
    let b = with(&["vehicle.mass=0.033", "wind.peak=2.0"]);
    let c = scenario_in(&linear_aero(), &w);
    let l0 = a.designs()[0].label.clone();
    let l1 = a.designs()[1].label.clone();
    let items = [(&a, l0.as_str()), (&b, l1.as_str()), (&a, l1.as_str())];
    let out = assert_all_agree(&items);
    assert!(out.iter().all(|o| o.status == Status::Ok), "{out:?}");
    // Two aerodynamic kinds in one batch: each lane's own force.
    let aeros = [a.aero(), c.aero()];
    let mixed = BodyLanes::<Lane4, _>::new(
        vec![
            wrench_plant(&a, design(&a, &l0)),
            wrench_plant(&c, design(&c, &l0)),
        ],
        Some(&aeros),
        a.sim().dt,
    )
    .expect("packs");
    assert!(!mixed.shares_aero());
}

/// Studies' batches (`runner::fly_batch`): bodies of one key fly in lanes, bodies of two keys
/// (ideal motors and a motor lag) fall back to each lane's scalar step; both give each flight
/// its numbers alone.
#[test]
fn fly_batch_picks_the_lanes_or_falls_back_with_the_same_numbers() {
    let a = scenario(&[]);
    let b = scenario(&["vehicle.mass=0.031"]);
    let ideal = scenario(&["vehicle.motor_time_constant=0.0"]);
    let l = a.designs()[0].label.clone();
    for group in [[&a, &b, &a], [&a, &ideal, &b]] {
        let items: Vec<(&Scenario, &Design)> = group.iter().map(|s| (*s, design(s, &l))).collect();
        let mut sinks: Vec<Vec<Sample>> = vec![Vec::new(); items.len()];
        let out = quadctl::runner::fly_batch(&items, &mut sinks).expect("one batch key");
        for (i, (o, rows)) in out.into_iter().zip(&sinks).enumerate() {
            let o = match o {
                Ok(o) => o,
                Err(never) => match never {},
            };
            let alone = fly(items[i].0, items[i].1);
            assert_eq!(
                format!("{o:?}"),
                format!("{:?}", alone.outcome),
                "flight {i}"
            );
            assert_eq!(
                format!("{rows:?}"),
                format!("{:?}", alone.samples),
                "flight {i}"
            );
        }
    }
}

/// Still air, for the free-flight test.
struct Still;

impl quadctl::wind::WindField for Still {
    fn velocity(&self, _t: f64) -> nalgebra::Vector3<f64> {
        nalgebra::Vector3::zeros()
    }
}

/// A body flown alone takes the lanes kernel at width 1 (`BodyLanes::one`); that kernel against
/// the laws of free flight, not against itself. A body of three different moments of inertia,
/// spinning about a tilted axis, with no wrench, no drag and no wind: its centre of mass falls
/// along the closed form `p₀ + v₀ t − ½ g t² e₃` (RK4 integrates a quadratic exactly, so to
/// round-off), its rotational energy `½ ω_Bᵀ I ω_B` and its world-frame angular momentum
/// `R(q) I ω_B` are conserved (Euler's torque-free equations; RK4's error at this step is far
/// below the tolerance), so its total energy `½ m |v|² + ½ ω_Bᵀ I ω_B + m g z` too, and the
/// quaternion stays a unit one.
#[test]
fn a_body_alone_in_free_flight_keeps_its_energy_and_angular_momentum() {
    use nalgebra::{Matrix3, Vector3, Vector4};
    use quadctl::control::lane_law::MAX_LANES;
    use quadctl::plant::seam::LanePlant;
    use quadctl::plant::{Preset, RigidBody, quaternion};

    let mut vehicle = Preset::Crazyflie.vehicle();
    vehicle.inertia = Vector3::new(1.4e-5, 2.1e-5, 2.9e-5);
    let body = RigidBody::new(vehicle).expect("a valid body");
    let aero = Aero::None;
    let dt = 1e-3;
    let lanes = BodyLanes::one(
        WrenchBodyPlant {
            body: &body,
            wind: &Still,
            aero: &aero,
        },
        &aero,
        dt,
    );
    let (p0, v0) = (Vector3::new(0.3, -0.2, 5.0), Vector3::new(1.0, 0.5, 2.0));
    let mut x = PlantState::zeros();
    x.fixed_rows_mut::<3>(0).copy_from(&p0);
    x.fixed_rows_mut::<3>(3).copy_from(&v0);
    let q0 = nalgebra::UnitQuaternion::from_euler_angles(0.4, -0.3, 1.1);
    x.fixed_rows_mut::<4>(6)
        .copy_from(&Vector4::new(q0.w, q0.i, q0.j, q0.k));
    x.fixed_rows_mut::<3>(10)
        .copy_from(&Vector3::new(4.0, -6.0, 9.0));
    let inertia = Matrix3::from_diagonal(&vehicle.inertia);
    let rotational = |x: &PlantState| {
        let w = Vector3::new(x[10], x[11], x[12]);
        0.5 * w.dot(&(inertia * w))
    };
    let momentum = |x: &PlantState| {
        let w = Vector3::new(x[10], x[11], x[12]);
        quaternion(x).to_rotation_matrix().into_inner() * (inertia * w)
    };
    let (e0, k0, l0) = (body.energy(&x), rotational(&x), momentum(&x));
    let held = [0.0; 4];
    let still = [Vector3::zeros(); MAX_LANES];
    let mut active = [false; MAX_LANES];
    active[0] = true;
    let g = vehicle.g;
    for k in 0..2000 {
        let t = k as f64 * dt;
        let s = LanePlant::<f64>::step(&lanes, t, &x, None, &held, dt, &still, &active);
        assert!(s.failed[0].is_none(), "step {k} failed");
        x = s.next;
        let te = (k + 1) as f64 * dt;
        let p = p0 + v0 * te - Vector3::new(0.0, 0.0, 0.5 * g * te * te);
        for i in 0..3 {
            assert!(
                (x[i] - p[i]).abs() < 1e-12,
                "p[{i}] at {te} s: {} vs {}",
                x[i],
                p[i]
            );
        }
        let qn = (x[6] * x[6] + x[7] * x[7] + x[8] * x[8] + x[9] * x[9]).sqrt();
        assert!((qn - 1.0).abs() < 1e-14, "|q| = {qn} at {te} s");
    }
    let (e1, k1, l1) = (body.energy(&x), rotational(&x), momentum(&x));
    assert!(
        (k1 - k0).abs() < 1e-9 * k0,
        "rotational energy {k0} -> {k1}"
    );
    assert!(
        (l1 - l0).norm() < 1e-9 * l0.norm(),
        "angular momentum {l0} -> {l1}"
    );
    assert!(
        (e1 - e0).abs() < 1e-9 * e0.abs(),
        "total energy {e0} -> {e1}"
    );
    // The spin is far from trivial: the body rates have turned (energy and momentum are kept
    // by a real rotation, not by a state that stood still).
    let w = Vector3::new(x[10], x[11], x[12]);
    assert!((w - Vector3::new(4.0, -6.0, 9.0)).norm() > 1.0, "ω_B = {w}");
}
