//! A law defined outside the crate (`Design::custom`): flown by the runner like an entry, its
//! own error stops the flight with `law-failed` and the reason in the status message.

use crate::common::CASE2;
use quadctl::control::{Controller, ControllerKind, Design, LinearFeedback};
use quadctl::model::{Input, ModelError, State};
use quadctl::runner;
use quadctl::scenario::Scenario;
use quadctl::sim::Status;
use std::sync::Arc;

/// LQR that gives up once its altitude passes `z_max`.
struct Giving {
    lqr: LinearFeedback,
    z_max: f64,
}

impl Controller for Giving {
    fn kind(&self) -> ControllerKind {
        ControllerKind::Custom
    }
    fn control(&self, x: &State, x_ref: &State) -> Result<Input, ModelError> {
        if x[2] > self.z_max {
            return Err(ModelError::Law {
                reason: format!("altitude {:.3} m above the ceiling", x[2]),
            });
        }
        self.lqr.control(x, x_ref)
    }
}

#[test]
fn a_custom_law_flies_like_an_entry_and_its_error_is_reported() {
    let s = Scenario::from_toml(CASE2).unwrap();
    let lqr = LinearFeedback::lqr(s.model(), s.weights().unwrap()).unwrap();
    // Under a ceiling it never reaches it is LQR, bit for bit.
    let high = Design::custom(
        "mine",
        Arc::new(Giving {
            lqr: lqr.clone(),
            z_max: 1e9,
        }),
    )
    .unwrap();
    let a = runner::fly(&s, &high);
    let b = runner::fly(&s, s.select(Some("lqr"))[0]);
    assert_eq!(a.outcome.status, Status::Ok);
    assert!(
        a.samples
            .iter()
            .zip(&b.samples)
            .all(|(p, q)| p.x == q.x && p.u == q.u)
    );
    let sum = runner::summary(&s, &high, &a);
    assert_eq!(sum.kind, ControllerKind::Custom);
    assert_eq!(sum.controller, "mine");
    // A ceiling at 5 m (the set-point is 20 m): the law fails on the way up.
    let low = Design::custom("mine", Arc::new(Giving { lqr, z_max: 5.0 })).unwrap();
    let f = runner::fly(&s, &low);
    let Status::LawFailed { t } = f.outcome.status else {
        panic!("{:?}", f.outcome.status)
    };
    let last = f.samples.last().unwrap();
    assert_eq!(last.t, t);
    assert!(last.x[2] > 5.0 && f.samples[f.samples.len() - 2].x[2] <= 5.0);
    let msg = runner::summary(&s, &low, &f).status_message;
    assert!(msg.starts_with("law failed at t = "), "{msg}");
    assert!(msg.ends_with("m above the ceiling"), "{msg}");
    // Labels name folders: the label rules apply.
    let bad = Design::custom(
        "a/b",
        Arc::new(Giving {
            lqr: LinearFeedback::lqr(s.model(), s.weights().unwrap()).unwrap(),
            z_max: 1.0,
        }),
    );
    assert!(bad.unwrap_err().to_string().contains("label"));
}

/// The study of `with_controller`: paper case 2 (20 s) with 8 masses, LQR and a user's law
/// designed on each sample's vehicle.
fn mass_study(design: &str) -> quadctl::study::Study {
    use quadctl::study::{Study, StudyFile};
    let text = format!(
        "name = \"custom-mass\"\nscenario = \"unused.toml\"\ncontrollers = [\"lqr\"]\ndesign = \"{design}\"\nseed = 3\nsamples = 8\n[[random]]\nkey = \"vehicle.mass\"\ndist = \"uniform\"\nlow = -0.3\nhigh = 0.3\nrelative = true\n"
    );
    let base = Scenario::from_toml(CASE2)
        .unwrap()
        .with_duration(20.0)
        .unwrap();
    Study::resolve("custom-mass", StudyFile::parse(&text).unwrap(), &base).unwrap()
}

/// `Giving` with a ceiling it never reaches, LQR designed on the scenario's model.
fn giving_factory(z_max: f64) -> Arc<quadctl::study::ControllerFactory> {
    Arc::new(move |s: &Scenario| {
        let w = s.weights().ok_or("no [weights]")?;
        let c: Arc<dyn Controller> = Arc::new(Giving {
            lqr: LinearFeedback::lqr(s.model(), w)?,
            z_max,
        });
        Ok(c)
    })
}

#[test]
fn a_custom_law_flies_through_the_study_api_and_its_rows_are_single_runs() {
    use quadctl::study::{KeyValue, RowStatus, run::metric_values};
    let calls = Arc::new(std::sync::atomic::AtomicUsize::new(0));
    let counted = {
        let calls = calls.clone();
        let inner = giving_factory(1e9);
        let f: Arc<quadctl::study::ControllerFactory> = Arc::new(move |s: &Scenario| {
            calls.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
            inner(s)
        });
        f
    };
    let study = mass_study("own").with_controller("mine", counted).unwrap();
    assert_eq!(study.file.controllers, ["lqr", "mine"]);
    let rows = study.run_in_memory(0..8, Some(2)).unwrap();
    assert_eq!(rows.len(), 16);
    // Made for the base scenario, then once per distinct sample vehicle (8 masses).
    assert_eq!(calls.load(std::sync::atomic::Ordering::Relaxed), 9);
    let base = &study.base;
    let mut masses = Vec::new();
    for r in &rows {
        assert_eq!(r.status, RowStatus::Ok, "{}", r.message);
        let [KeyValue::Num(mass)] = r.keys[..] else {
            panic!("{:?}", r.keys)
        };
        masses.push(mass);
        // The single run: the sample's mass set on the base scenario, the law made for it.
        let s = base
            .with_overrides(&[format!("vehicle.mass={mass:?}").parse().unwrap()])
            .unwrap();
        let d = match r.controller.as_str() {
            "mine" => Design::custom("mine", giving_factory(1e9)(&s).unwrap()).unwrap(),
            "lqr" => s.select(Some("lqr"))[0].clone(),
            other => panic!("{other}"),
        };
        let single = metric_values(&runner::fly_metrics(&s, &d).outcome, &s);
        assert_eq!(single.len(), r.metrics.len());
        for (a, b) in single.iter().zip(&r.metrics) {
            match (a, b) {
                (Some(a), Some(b)) => assert!(
                    (a - b).abs() <= 1e-12 * a.abs().max(1.0),
                    "{}: {a} vs {b}",
                    r.controller
                ),
                (a, b) => assert_eq!(a.is_some(), b.is_some()),
            }
        }
    }
    // The masses differ (each sample's law was made for its own vehicle), and the user's law
    // never reaching its ceiling flies LQR's rows exactly.
    masses.dedup();
    assert_eq!(masses.len(), 8);
    let same = |lqr: &quadctl::study::Row, mine: &quadctl::study::Row| {
        // Every metric but LQR's Lyapunov ones (a user's law defines none).
        let mut n = 0;
        for (a, b) in lqr.metrics.iter().zip(&mine.metrics) {
            if b.is_some() {
                assert_eq!(a, b);
                n += 1;
            }
        }
        assert!(n >= 15, "{n}");
    };
    for pair in rows.chunks(2) {
        assert_eq!(
            (&*pair[0].controller, &*pair[1].controller),
            ("lqr", "mine")
        );
        same(&pair[0], &pair[1]);
    }
    // Under design = "nominal" every sample flies the base scenario's law: one call.
    let calls = Arc::new(std::sync::atomic::AtomicUsize::new(0));
    let c2 = calls.clone();
    let inner = giving_factory(1e9);
    let nominal = mass_study("nominal")
        .with_controller(
            "mine",
            Arc::new(move |s: &Scenario| {
                c2.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                inner(s)
            }),
        )
        .unwrap();
    let n = nominal.run_in_memory(0..8, Some(2)).unwrap();
    assert_eq!(calls.load(std::sync::atomic::Ordering::Relaxed), 1);
    for pair in n.chunks(2) {
        same(&pair[0], &pair[1]);
    }
}

#[test]
fn a_study_refuses_a_bad_custom_law_and_reports_a_failing_factory() {
    let e = mass_study("own")
        .with_controller("lqr", giving_factory(1e9))
        .unwrap_err()
        .to_string();
    assert!(e.contains("\"lqr\"") && e.contains("already"), "{e}");
    let e = mass_study("own")
        .with_controller("a/b", giving_factory(1e9))
        .unwrap_err()
        .to_string();
    assert!(e.contains("label"), "{e}");
    // A factory failing on the base scenario is refused; one failing on a sample makes that
    // sample's rows invalid, with its message.
    let never: Arc<quadctl::study::ControllerFactory> =
        Arc::new(|_: &Scenario| Err("no law today".into()));
    let e = mass_study("own")
        .with_controller("mine", never)
        .unwrap_err()
        .to_string();
    assert!(e.contains("no law today"), "{e}");
    let base_mass = Scenario::from_toml(CASE2).unwrap().model().mass;
    let light_only = {
        let inner = giving_factory(1e9);
        let f: Arc<quadctl::study::ControllerFactory> = Arc::new(move |s: &Scenario| {
            if s.model().mass > base_mass {
                return Err(format!("mass {} kg too heavy", s.model().mass).into());
            }
            inner(s)
        });
        f
    };
    let rows = mass_study("own")
        .with_controller("mine", light_only)
        .unwrap()
        .run_in_memory(0..8, Some(1))
        .unwrap();
    let heavy: Vec<_> = rows
        .iter()
        .filter(|r| r.message.contains("too heavy"))
        .collect();
    assert!(!heavy.is_empty() && heavy.len() < 16, "{}", heavy.len());
    for r in heavy {
        assert_eq!(r.status, quadctl::study::RowStatus::Invalid);
        assert!(r.message.contains("controller \"mine\""), "{}", r.message);
    }
}

/// An altitude law written outside the crate, scalar: `u = m g + k_p (z_ref − z) − k_d ż`,
/// failing above `z_max`.
struct Altitude {
    m_g: f64,
    kp: f64,
    kd: f64,
    z_max: f64,
}

impl Controller for Altitude {
    fn kind(&self) -> ControllerKind {
        ControllerKind::Custom
    }
    fn control(&self, x: &State, x_ref: &State) -> Result<Input, ModelError> {
        if x[2] > self.z_max {
            return Err(ModelError::Singularity { theta: x[4] });
        }
        let u = self.m_g + self.kp * (x_ref[2] - x[2]) - self.kd * x[8];
        Ok(Input::new(u, 0.0, 0.0, 0.0))
    }
}

/// The same law in lanes, through the public lanes-law seam (one design per lane).
struct AltitudeL<T> {
    m_g: T,
    kp: T,
    kd: T,
    z_max: T,
}

impl<T: quadctl::lanes::Lanes> quadctl::control::LaneLaw<T> for AltitudeL<T> {
    fn control(
        &self,
        _trig: &quadctl::model::TrigL<T>,
        x: &nalgebra::SVector<T, 12>,
        x_ref: &nalgebra::SVector<T, 12>,
    ) -> (nalgebra::Vector4<T>, quadctl::lanes::Mask<T>) {
        let u = self.m_g + self.kp * (x_ref[2] - x[2]) - self.kd * x[8];
        let z = T::zero();
        (nalgebra::Vector4::new(u, z, z, z), x[2].simd_gt(self.z_max))
    }
}

/// A lanes law defined outside the crate flies in the engine's lanes with the outcome each
/// lane's scalar controller gives through the per-lane path: the same statuses (one lane's
/// law fails past its ceiling), end times, rows and metrics, bit for bit.
#[test]
fn a_lanes_law_from_outside_the_crate_equals_its_scalar_law_per_lane() {
    use quadctl::control::BuiltinLaw;
    use quadctl::lanes::{Lane4, pack};
    use quadctl::metrics::Accumulator;
    use quadctl::sim::engine::{self, Flight};
    use quadctl::sim::reference::Reference;
    use quadctl::sim::{Discard, ModelPlant, Simulation};
    use quadctl::wind::{Aero, Wind};
    let s = Scenario::from_toml(CASE2).unwrap();
    let model = s.model();
    let laws: Vec<Altitude> = (0..4)
        .map(|l| Altitude {
            m_g: model.hover_input()[0],
            kp: 2.0 + l as f64,
            kd: 3.0,
            z_max: if l == 2 { 1.0 } else { 1e9 },
        })
        .collect();
    let lanes = AltitudeL::<Lane4> {
        m_g: pack(|l| laws[l].m_g),
        kp: pack(|l| laws[l].kp),
        kd: pack(|l| laws[l].kd),
        z_max: pack(|l| laws[l].z_max),
    };
    let wind = Wind::None;
    let aero = Aero::Linear { coefficient: 0.1 };
    let plant =
        ModelPlant::<Lane4>::new(&[(model, &wind as &dyn quadctl::wind::WindField, &aero); 4])
            .unwrap();
    let reference = Reference::hover(0.0, 0.0, 2.0, 0.0);
    let cfg = Simulation {
        dt: 0.01,
        control_every: 2,
        steps: 500,
        log_stride: 3,
        singularity_guard: 85f64.to_radians(),
        envelope: Default::default(),
    };
    let fly = |with_lanes: bool| {
        let mut sinks = [Discard; 4];
        let flights: Vec<_> = sinks
            .iter_mut()
            .zip(&laws)
            .map(|(sink, c)| Flight {
                controller: c as &dyn Controller,
                reference: &reference,
                x0: State::zeros(),
                acc: Accumulator::new(&s.cost_weights(), &model.hover_input(), None),
                sensors: None,
                inputs: None,
                sink,
            })
            .collect();
        let out = if with_lanes {
            engine::fly(&plant, Some(&lanes), &cfg, flights)
        } else {
            engine::fly::<Lane4, _, BuiltinLaw<Lane4>, _>(&plant, None, &cfg, flights)
        };
        out.unwrap()
            .into_iter()
            .map(|o| match o {
                Ok(o) => o,
                Err(never) => match never {},
            })
            .collect::<Vec<_>>()
    };
    let (a, b) = (fly(true), fly(false));
    for (l, (a, b)) in a.iter().zip(&b).enumerate() {
        assert_eq!(a.status, b.status, "lane {l}");
        assert_eq!(a.end_time, b.end_time);
        assert_eq!(a.rows, b.rows);
        // Debug text: every number to the bit, and NaN (undefined) equal to NaN.
        assert_eq!(
            format!("{:?}", a.metrics),
            format!("{:?}", b.metrics),
            "lane {l}"
        );
        assert_eq!(a.final_state, b.final_state);
    }
    assert!(
        matches!(a[2].status, Status::LawFailed { .. }),
        "{:?}",
        a[2].status
    );
    assert!(a[0].status.is_ok() && a[1].status.is_ok() && a[3].status.is_ok());
    // The lanes differ (each its own gain): the comparison can fail.
    assert_ne!(a[0].final_state, a[1].final_state);
}

/// An off-reference state with a heading (ψ = 0.7 rad), some tilt and velocities.
fn off_reference() -> (State, State) {
    let x = State::from_column_slice(&[
        0.3, -0.2, 1.4, 0.7, 0.12, -0.08, 0.5, -0.4, 0.2, 0.05, -0.1, 0.15,
    ]);
    let mut x_ref = State::zeros();
    x_ref[2] = 2.0;
    x_ref[3] = 0.2;
    (x, x_ref)
}

/// The energy law (`k_e = 3`) and LQR on the paper's vehicle with `thrust`, case-2 weights.
fn energy_and_lqr(thrust: quadctl::model::ThrustModel) -> Vec<Box<dyn Controller>> {
    use quadctl::control::{EnergyBased, Weights};
    use quadctl::model::{Params, Quadrotor};
    let model = Quadrotor::new(Params::PAPER, thrust).unwrap();
    let w = Weights::paper_case2();
    vec![
        Box::new(EnergyBased::new(model, &w, 3.0).unwrap()),
        Box::new(LinearFeedback::lqr(&model, &w).unwrap()),
    ]
}

/// The built-in lanes law's one-evaluation `control_with_lyapunov` (which the engine calls at
/// each control sample) gives `control`'s input, the same failed lanes, and `lyapunov`'s V,
/// all bit for bit, for both thrust models; so does the scalar controller's own V.
#[test]
fn the_builtin_lanes_law_gives_input_and_v_from_one_evaluation_as_from_two() {
    use quadctl::control::{BuiltinLaw, LaneLaw};
    use quadctl::model::{ThrustModel, TrigL};
    let (x, x_ref) = off_reference();
    for thrust in [ThrustModel::Paper, ThrustModel::RigidBody] {
        let controllers = energy_and_lqr(thrust);
        for c in &controllers {
            let law = BuiltinLaw::<f64>::pack(&[c.as_ref()]).unwrap();
            let trig = TrigL::of(&x);
            let (u1, f1) = law.control(&trig, &x, &x_ref);
            let v1 = law.lyapunov(&trig, &x, &x_ref).unwrap();
            let (u2, v2, f2) = law.control_with_lyapunov(&trig, &x, &x_ref);
            let v2 = v2.unwrap();
            assert_eq!(u1, u2, "{thrust:?} {:?}", c.kind());
            assert_eq!(f1, f2);
            assert!(v1 > 0.0);
            assert_eq!(v1.to_bits(), v2.to_bits(), "{v1} vs {v2}");
            // The scalar controller's own V (the `f64` path the engine takes without a lanes
            // law) is the same number.
            let vs = c.lyapunov(&x, &x_ref).unwrap();
            assert_eq!(vs.to_bits(), v1.to_bits(), "{vs} vs {v1}");
        }
    }
}

/// With the `paper` thrust model neither built-in law reads ψ's sines and cosines: the
/// trigonometry of the attitude at heading zero (what the engine then computes, one
/// `sin_cos` fewer) gives the same input and V bit for bit at a state with a heading. With the
/// `rigid-body` thrust model the law says it reads them, and indeed gives another input.
#[test]
fn a_lanes_law_that_does_not_read_the_heading_is_the_same_with_the_attitude_trigonometry() {
    use quadctl::control::{BuiltinLaw, LaneLaw};
    use quadctl::model::{ThrustModel, TrigL};
    let (x, x_ref) = off_reference();
    for thrust in [ThrustModel::Paper, ThrustModel::RigidBody] {
        let controllers = energy_and_lqr(thrust);
        for c in &controllers {
            let law = BuiltinLaw::<f64>::pack(&[c.as_ref()]).unwrap();
            let full = law.control_with_lyapunov(&TrigL::of(&x), &x, &x_ref);
            let level = law.control_with_lyapunov(&TrigL::attitude(x[4], x[5]), &x, &x_ref);
            match thrust {
                ThrustModel::Paper => {
                    assert!(!law.reads_heading());
                    assert_eq!(full.0, level.0, "{:?}", c.kind());
                    assert_eq!(full.1, level.1);
                }
                ThrustModel::RigidBody => {
                    assert!(law.reads_heading());
                    assert_ne!(full.0, level.0, "{:?}", c.kind());
                }
            }
        }
    }
}
