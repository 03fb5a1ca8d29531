//! Controllers and pole placement.

use nalgebra::{Complex, DMatrix};
use proptest::prelude::*;
use quadctl::control::{
    ChannelPoles, Controller, EnergyBased, LinearFeedback, Weights, hover_pole_placement,
};
use quadctl::linalg::place::{PlaceError, ackermann, place, pole_error};
use quadctl::model::{Params, Quadrotor, State, ThrustModel};

fn paper_model(thrust: ThrustModel) -> Quadrotor {
    Quadrotor::new(Params::PAPER, thrust).unwrap()
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(100))]

    /// With K_E = 0 at η = 0 the energy-based input equals the LQR input (docs/model.md §4.1).
    #[test]
    fn energy_with_zero_gain_is_lqr_at_level_attitude(
        pos in proptest::collection::vec(-30.0f64..30.0, 3),
        vel in proptest::collection::vec(-5.0f64..5.0, 6),
        refp in proptest::collection::vec(-30.0f64..30.0, 4),
        case2 in proptest::bool::ANY,
        rigid in proptest::bool::ANY,
    ) {
        let thrust = if rigid { ThrustModel::RigidBody } else { ThrustModel::Paper };
        let model = paper_model(thrust);
        let w = if case2 { Weights::paper_case2() } else { Weights::paper_case1() };
        let energy = EnergyBased::new(model, &w, 0.0).unwrap();
        let lqr = LinearFeedback::lqr(&model, &w).unwrap();
        let mut x = State::zeros();
        for i in 0..3 { x[i] = pos[i]; }
        for i in 0..6 { x[6 + i] = vel[i]; }
        let mut r = State::zeros();
        r[0] = refp[0]; r[1] = refp[1]; r[2] = refp[2]; r[3] = 0.0;
        let ue = energy.control(&x, &r).unwrap();
        let ul = lqr.control(&x, &r).unwrap();
        prop_assert!((ue - ul).amax() <= 1e-12 * (1.0 + ul.amax()), "{ue} vs {ul}");
        // With K_E > 0 they differ as soon as there is a velocity error.
        let e3 = EnergyBased::new(model, &w, 3.0).unwrap();
        if vel.iter().any(|v| v.abs() > 0.5) {
            prop_assert!((e3.control(&x, &r).unwrap() - ul).amax() > 1e-9);
        }
    }
}

#[test]
fn hover_channels_put_poles_where_asked() {
    let complex_pair = |re: f64, im: f64| [Complex::new(re, im), Complex::new(re, -im)];
    let custom = ChannelPoles {
        z: complex_pair(-1.5, 0.5).to_vec(),
        psi: vec![Complex::new(-0.7, 0.0), Complex::new(-3.0, 0.0)],
        x: [complex_pair(-0.9, 0.4), complex_pair(-1.3, 0.2)].concat(),
        y: vec![
            Complex::new(-0.5, 0.0),
            Complex::new(-0.6, 0.0),
            Complex::new(-0.7, 0.0),
            Complex::new(-0.8, 0.0),
        ],
    };
    for thrust in [ThrustModel::Paper, ThrustModel::RigidBody] {
        for params in [
            Params::PAPER,
            Params {
                mass: 0.52,
                ixx: 0.0069,
                iyy: 0.0077,
                izz: 0.0149,
                g: 9.81,
            },
        ] {
            let model = Quadrotor::new(params, thrust).unwrap();
            for poles in [ChannelPoles::default(), custom.clone()] {
                let k = hover_pole_placement(&model, &poles).unwrap();
                let (a, b) = model.linearize_hover();
                let all: Vec<Complex<f64>> = [
                    poles.z.clone(),
                    poles.psi.clone(),
                    poles.x.clone(),
                    poles.y.clone(),
                ]
                .concat();
                let ad = DMatrix::from_column_slice(12, 12, a.as_slice());
                let bd = DMatrix::from_column_slice(12, 4, b.as_slice());
                let kd = DMatrix::from_column_slice(4, 12, k.as_slice());
                let err = pole_error(&ad, &bd, &kd, &all);
                assert!(err < 1e-8, "{thrust:?}: pole error {err:e}");
            }
        }
    }
}

#[test]
fn general_placement_on_the_hover_model() {
    let model = paper_model(ThrustModel::Paper);
    let (a, b) = model.linearize_hover();
    let ad = DMatrix::from_column_slice(12, 12, a.as_slice());
    let bd = DMatrix::from_column_slice(12, 4, b.as_slice());
    let poles: Vec<Complex<f64>> = (0..12)
        .map(|i| Complex::new(-0.5 - 0.25 * i as f64, 0.0))
        .collect();
    let k = place(&ad, &bd, &poles).unwrap();
    assert!(pole_error(&ad, &bd, &k, &poles) < 1e-8);
}

#[test]
fn placement_errors_are_typed() {
    let a = DMatrix::from_row_slice(2, 2, &[0.0, 1.0, 0.0, 0.0]);
    let b = DMatrix::from_row_slice(2, 1, &[0.0, 1.0]);
    let err = ackermann(
        &a,
        &b.column(0).into_owned(),
        &[Complex::new(-1.0, 1.0), Complex::new(-2.0, 0.0)],
    )
    .unwrap_err();
    assert!(
        matches!(err, PlaceError::MissingConjugate { .. }),
        "{err:?}"
    );
    let err = ackermann(
        &a,
        &DMatrix::from_row_slice(2, 1, &[1.0, 0.0])
            .column(0)
            .into_owned(),
        &[Complex::new(-1.0, 0.0), Complex::new(-2.0, 0.0)],
    )
    .unwrap_err();
    assert!(matches!(err, PlaceError::Uncontrollable { .. }), "{err:?}");
    let err = ackermann(&a, &b.column(0).into_owned(), &[Complex::new(-1.0, 0.0)]).unwrap_err();
    assert!(
        matches!(err, PlaceError::WrongCount { order: 2, found: 1 }),
        "{err:?}"
    );
    let a3 = DMatrix::from_row_slice(3, 3, &[0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0]);
    let b3 = DMatrix::from_row_slice(3, 2, &[0.0, 0.0, 1.0, 0.0, 0.0, 0.0]);
    let err = place(
        &a3,
        &b3,
        &[
            Complex::new(-1.0, 0.0),
            Complex::new(-2.0, 0.0),
            Complex::new(-3.0, 0.0),
        ],
    )
    .unwrap_err();
    assert!(matches!(err, PlaceError::Uncontrollable { .. }), "{err:?}");
}

#[test]
fn lyapunov_value_is_zero_at_the_reference_and_positive_elsewhere() {
    let model = paper_model(ThrustModel::Paper);
    let c = EnergyBased::new(model, &Weights::paper_case1(), 3.0).unwrap();
    let mut r = State::zeros();
    r[0] = 3.0;
    r[2] = 20.0;
    assert!(c.lyapunov(&r, &r).unwrap().abs() < 1e-12);
    let u = c.control(&r, &r).unwrap();
    assert!(
        (u - model.hover_input()).amax() < 1e-12,
        "hover at the set-point"
    );
    let mut x = r;
    x[1] += 0.5;
    x[9] = 0.1;
    assert!(c.lyapunov(&x, &r).unwrap() > 0.0);
    // LQR's Lyapunov function is x̄ᵀ P x̄ with the same P: twice the energy law's quadratic
    // part, which is all of its V when K_E = 0.
    let lin = LinearFeedback::lqr(&model, &Weights::paper_case1()).unwrap();
    let e0 = EnergyBased::new(model, &Weights::paper_case1(), 0.0).unwrap();
    let v_lqr = lin.lyapunov(&x, &r).unwrap();
    let v_e0 = e0.lyapunov(&x, &r).unwrap();
    assert!(v_lqr > 0.0);
    assert!(
        (v_lqr - 2.0 * v_e0).abs() <= 1e-12 * v_lqr,
        "{v_lqr} vs 2 x {v_e0}"
    );
    assert_eq!(lin.lyapunov(&r, &r), Some(0.0));
    let pp = LinearFeedback::pole_placement(&model, &ChannelPoles::default()).unwrap();
    assert!(pp.lyapunov(&x, &r).is_none(), "pole placement defines no V");
}

#[test]
fn invalid_energy_gain_is_refused() {
    let model = paper_model(ThrustModel::Paper);
    assert!(EnergyBased::new(model, &Weights::paper_case1(), -1.0).is_err());
    assert!(EnergyBased::new(model, &Weights::paper_case1(), f64::NAN).is_err());
}

/// A seeded uniform generator on [-1, 1) for the placement draws.
fn lcg(seed: &mut u64) -> f64 {
    *seed = seed
        .wrapping_mul(6364136223846793005)
        .wrapping_add(1442695040888963407);
    ((*seed >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
}

fn ctrb_rcond(a: &DMatrix<f64>, b: &DMatrix<f64>) -> f64 {
    let (n, m) = (a.nrows(), b.ncols());
    let mut c = DMatrix::zeros(n, n * m);
    let mut blk = b.clone();
    for j in 0..n {
        c.view_mut((0, j * m), (n, m)).copy_from(&blk);
        blk = a * blk;
    }
    let sv = quadctl::linalg::singular_values(&c).unwrap();
    sv.min() / sv.max()
}

/// Random well-controllable pairs, single and multi-input, with real poles and complex pairs:
/// every placement succeeds and lands within 1e-8 relative.
#[test]
fn random_placements_are_accurate() {
    let mut seed = 42u64;
    let mut tried = 0;
    for case in 0..400 {
        let (n, m) = [(2, 1), (3, 1), (4, 1), (4, 2), (5, 2), (6, 3)][case % 6];
        let a = DMatrix::from_fn(n, n, |_, _| lcg(&mut seed));
        let b = DMatrix::from_fn(n, m, |_, _| lcg(&mut seed));
        if ctrb_rcond(&a, &b) < 0.1 {
            continue;
        }
        tried += 1;
        let mut poles = Vec::new();
        while poles.len() < n {
            let re = -0.3 - 2.0 * (lcg(&mut seed) + 1.0);
            if n - poles.len() >= 2 && lcg(&mut seed) > 0.0 {
                let im = 0.2 + lcg(&mut seed).abs();
                poles.push(Complex::new(re, im));
                poles.push(Complex::new(re, -im));
            } else {
                poles.push(Complex::new(re, 0.0));
            }
        }
        let k = place(&a, &b, &poles).unwrap_or_else(|e| panic!("case {case} (n={n}, m={m}): {e}"));
        let err = pole_error(&a, &b, &k, &poles);
        assert!(err < 1e-8, "case {case}: error {err:e}");
    }
    assert!(tried > 100, "only {tried} draws were tried");
}
