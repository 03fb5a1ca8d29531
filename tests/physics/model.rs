//! The model against its defining properties and independent references (docs/model.md §2).

use nalgebra::{Matrix3, SVector, Vector3};
use proptest::prelude::*;
use quadctl::model::{
    Input, Mat6, Params, Quadrotor, State, ThrustModel, Trig, Vec6, euler_rate_matrix, q_of, qd_of,
};
use quadctl::sim::integrate::rk4_step;

fn model(params: Params, thrust: ThrustModel) -> Quadrotor {
    Quadrotor::new(params, thrust).unwrap()
}

fn params_strategy() -> impl Strategy<Value = Params> {
    (0.2f64..3.0, 0.005f64..3.0, 0.005f64..3.0, 0.005f64..3.0).prop_map(|(mass, ixx, iyy, izz)| {
        Params {
            mass,
            ixx,
            iyy,
            izz,
            g: 9.81,
        }
    })
}

fn state_strategy() -> impl Strategy<Value = State> {
    (
        proptest::collection::vec(-3.0f64..3.0, 3),
        -3.1f64..3.1,
        -1.4f64..1.4,
        -3.1f64..3.1,
        proptest::collection::vec(-2.0f64..2.0, 6),
    )
        .prop_map(|(pos, psi, th, ph, vel)| {
            let mut x = State::zeros();
            x[0] = pos[0];
            x[1] = pos[1];
            x[2] = pos[2];
            x[3] = psi;
            x[4] = th;
            x[5] = ph;
            for i in 0..6 {
                x[6 + i] = vel[i];
            }
            x
        })
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(200))]

    /// Ṁ − 2C is skew-symmetric, with Ṁ by central differences along q̇.
    #[test]
    fn mdot_minus_2c_is_skew(p in params_strategy(), x in state_strategy()) {
        let m = model(p, ThrustModel::Paper);
        let q = q_of(&x);
        let qd = qd_of(&x);
        let h = 1e-6;
        let mdot: Mat6 = (m.mass_matrix(&(q + qd * h)) - m.mass_matrix(&(q - qd * h))) / (2.0 * h);
        let n = mdot - m.coriolis(&q, &qd) * 2.0;
        let scale = 1.0 + mdot.amax();
        prop_assert!((n + n.transpose()).amax() < 1e-7 * scale, "N + N^T = {}", n + n.transpose());
        // And it is not trivially satisfied: C itself is not skew in general.
    }

    /// C q̇ = J̇ η̇ − ½ ∂/∂η (η̇ᵀ J η̇), both terms numerically.
    #[test]
    fn coriolis_force_is_lagrangian(p in params_strategy(), x in state_strategy()) {
        let m = model(p, ThrustModel::Paper);
        let eta = Vector3::new(x[3], x[4], x[5]);
        let etad = Vector3::new(x[9], x[10], x[11]);
        let j = |e: &Vector3<f64>| m.inertia_eta(&Trig::new(e[0], e[1], e[2]));
        let h = 1e-6;
        let jdot = (j(&(eta + etad * h)) - j(&(eta - etad * h))) / (2.0 * h);
        let mut grad = Vector3::zeros();
        for i in 0..3 {
            let mut ep = eta;
            let mut em = eta;
            ep[i] += h;
            em[i] -= h;
            grad[i] = (etad.dot(&(j(&ep) * etad)) - etad.dot(&(j(&em) * etad))) / (2.0 * h);
        }
        let expected = jdot * etad - grad * 0.5;
        let c = m.coriolis_eta(&Trig::new(eta[0], eta[1], eta[2]), &etad) * etad;
        prop_assert!((c - expected).amax() < 1e-7 * (1.0 + expected.amax()), "{c} vs {expected}");
    }

    /// The matrix-free Coriolis force and rotational acceleration (the body rates' Euler
    /// equations through `J = Wᵀ I W`) equal the Christoffel matrix's `C η̇` and an LU solve
    /// of `J η̈ = τ − C η̇` to round-off; the state derivative uses them.
    #[test]
    fn matrix_free_rotation_matches_the_matrices(
        p in params_strategy(),
        x in state_strategy(),
        tau in proptest::collection::vec(-1.0f64..1.0, 3),
    ) {
        let m = model(p, ThrustModel::Paper);
        let t = Trig::new(x[3], x[4], x[5]);
        let etad = Vector3::new(x[9], x[10], x[11]);
        let tau = Vector3::new(tau[0], tau[1], tau[2]);
        let c_mat = m.coriolis_eta(&t, &etad) * etad;
        let c = m.coriolis_force(&t, &etad);
        let scale = 1.0 + c_mat.amax();
        prop_assert!((c - c_mat).amax() < 1e-12 * scale, "{c} vs {c_mat}");
        let rhs = tau - c_mat;
        let lu = m.inertia_eta(&t).lu().solve(&rhs).unwrap();
        let (acc, singular) = m.rotational_acceleration(&t, &etad, &tau);
        prop_assert!(!singular);
        // J's condition number grows as 1 / cos²θ.
        let tol = 1e-11 * (1.0 + lu.amax()) / (t.c_th * t.c_th);
        prop_assert!((acc - lu).amax() < tol, "{acc} vs {lu}");
        let qdd = m.qdd(&x, &Input::new(1.0, tau[0], tau[1], tau[2]), &Vector3::zeros()).unwrap();
        prop_assert_eq!(Vector3::new(qdd[3], qdd[4], qdd[5]), acc);
    }
}

/// A smooth bounded random signal: a sum of sinusoids with fixed frequencies and phases.
fn smooth(t: f64, seed: f64) -> f64 {
    (0.7 * t + seed).sin() * 0.5 + (1.9 * t + 2.0 * seed).sin() * 0.3 + (3.1 * t - seed).cos() * 0.2
}

#[test]
fn energy_balance_with_inputs_and_external_force() {
    for thrust in [ThrustModel::Paper, ThrustModel::RigidBody] {
        let p = Params {
            mass: 0.52,
            ixx: 0.0069,
            iyy: 0.0077,
            izz: 0.0149,
            g: 9.81,
        };
        let m = model(p, thrust);
        let input = |t: f64| {
            Input::new(
                p.mass * p.g * (1.0 + 0.2 * smooth(t, 0.1)),
                1e-3 * smooth(t, 1.0),
                1e-3 * smooth(t, 2.0),
                1e-3 * smooth(t, 3.0),
            )
        };
        let force = |t: f64| {
            Vector3::new(
                0.3 * smooth(t, 4.0),
                -0.2 * smooth(t, 5.0),
                0.1 * smooth(t, 6.0),
            )
        };
        // Augmented state: the 12 states and ∫ q̇ᵀ (B u + F) dt.
        let f = |t: f64,
                 s: &SVector<f64, 13>|
         -> Result<SVector<f64, 13>, quadctl::model::ModelError> {
            let x = State::from_iterator(s.iter().take(12).copied());
            let u = input(t);
            let fe = force(t);
            let xd = m.state_derivative(&x, &u, &fe)?;
            let mut gen_force: Vec6 = m.input_matrix(&q_of(&x)) * u;
            gen_force[0] += fe[0];
            gen_force[1] += fe[1];
            gen_force[2] += fe[2];
            let power = qd_of(&x).dot(&gen_force);
            let mut out = SVector::<f64, 13>::zeros();
            out.fixed_rows_mut::<12>(0).copy_from(&xd);
            out[12] = power;
            Ok(out)
        };
        let mut s = SVector::<f64, 13>::zeros();
        s[3] = 0.2;
        s[4] = -0.3;
        s[5] = 0.25;
        s[9] = 0.5;
        s[10] = -0.4;
        s[11] = 0.6;
        let x0 = State::from_iterator(s.iter().take(12).copied());
        let e0 = m.energy_of(&x0);
        let dt = 1e-3;
        let mut max_err: f64 = 0.0;
        let mut max_de: f64 = 0.0;
        for k in 0..5000 {
            s = rk4_step(f, k as f64 * dt, &s, dt).unwrap();
            let x = State::from_iterator(s.iter().take(12).copied());
            let de = m.energy_of(&x) - e0;
            max_de = max_de.max(de.abs());
            max_err = max_err.max((de - s[12]).abs());
        }
        assert!(max_de > 1.0, "the test must move energy: {max_de}");
        assert!(
            max_err < 1e-8 * max_de,
            "{thrust:?}: balance error {max_err:e} of {max_de}"
        );
    }
}

#[test]
fn euler_lagrange_matches_newton_euler() {
    let p = Params {
        mass: 1.0,
        ixx: 0.7,
        iyy: 0.9,
        izz: 1.3,
        g: 9.81,
    };
    let m = model(p, ThrustModel::RigidBody);
    let inertia = Matrix3::from_diagonal(&Vector3::new(p.ixx, p.iyy, p.izz));
    let inertia_inv = inertia.try_inverse().unwrap();
    let tau_body = |t: f64| {
        Vector3::new(
            0.2 * smooth(t, 0.3),
            0.2 * smooth(t, 1.3),
            0.1 * smooth(t, 2.3),
        )
    };
    let eta0 = Vector3::new(0.3, -0.4, 0.5);
    let etad0 = Vector3::new(0.3, -0.2, 0.4);
    // Newton-Euler: state (η, ω_body), I ω̇ + ω × I ω = τ_body, η̇ = W⁻¹ ω.
    let ne = |t: f64, s: &SVector<f64, 6>| -> Result<SVector<f64, 6>, ()> {
        let eta = Vector3::new(s[0], s[1], s[2]);
        let w = Vector3::new(s[3], s[4], s[5]);
        let wmat = euler_rate_matrix(&Trig::new(eta[0], eta[1], eta[2]));
        let etad = wmat.try_inverse().ok_or(())? * w;
        let wdot = inertia_inv * (tau_body(t) - w.cross(&(inertia * w)));
        Ok(SVector::<f64, 6>::new(
            etad[0], etad[1], etad[2], wdot[0], wdot[1], wdot[2],
        ))
    };
    let w0 = euler_rate_matrix(&Trig::new(eta0[0], eta0[1], eta0[2])) * etad0;
    let mut s_ne = SVector::<f64, 6>::new(eta0[0], eta0[1], eta0[2], w0[0], w0[1], w0[2]);
    // Euler-Lagrange with τ_η = Wᵀ τ_body, thrust 0, no gravity effect on rotation.
    let el = |t: f64, x: &State| {
        let eta = Vector3::new(x[3], x[4], x[5]);
        let tau = quadctl::model::body_to_generalized_torque(&eta, &tau_body(t));
        m.state_derivative(
            x,
            &Input::new(0.0, tau[0], tau[1], tau[2]),
            &Vector3::zeros(),
        )
    };
    let mut x = State::zeros();
    x[3] = eta0[0];
    x[4] = eta0[1];
    x[5] = eta0[2];
    x[9] = etad0[0];
    x[10] = etad0[1];
    x[11] = etad0[2];
    let dt = 1e-3;
    let mut worst: f64 = 0.0;
    let mut moved: f64 = 0.0;
    for k in 0..5000 {
        let t = k as f64 * dt;
        s_ne = rk4_step(ne, t, &s_ne, dt).unwrap();
        x = rk4_step(el, t, &x, dt).unwrap();
        for i in 0..3 {
            worst = worst.max((x[3 + i] - s_ne[i]).abs());
            moved = moved.max((x[3 + i] - [eta0[0], eta0[1], eta0[2]][i]).abs());
        }
    }
    assert!(moved > 0.5, "the attitude must move: {moved}");
    assert!(worst < 1e-8, "EL vs NE: {worst:e} rad");
}

#[test]
fn analytic_linearization_equals_finite_differences() {
    for thrust in [ThrustModel::Paper, ThrustModel::RigidBody] {
        for p in [
            Params::PAPER,
            Params {
                mass: 0.52,
                ixx: 0.0069,
                iyy: 0.0077,
                izz: 0.0149,
                g: 9.81,
            },
        ] {
            let m = model(p, thrust);
            let (a, b) = m.linearize_hover();
            let (afd, bfd) = m
                .jacobian_fd(&State::zeros(), &m.hover_input(), &Vector3::zeros(), 1e-6)
                .unwrap();
            assert!(
                (a - afd).amax() < 1e-6 * (1.0 + a.amax()),
                "{thrust:?} A: {}",
                a - afd
            );
            assert!(
                (b - bfd).amax() < 1e-6 * (1.0 + b.amax()),
                "{thrust:?} B: {}",
                b - bfd
            );
        }
    }
    // The two thrust models have opposite x-θ and y-φ couplings.
    let (ap, _) = model(Params::PAPER, ThrustModel::Paper).linearize_hover();
    let (ar, _) = model(Params::PAPER, ThrustModel::RigidBody).linearize_hover();
    assert_eq!(ap[(6, 4)], -9.81);
    assert_eq!(ar[(6, 4)], 9.81);
    assert_eq!(ap[(7, 5)], 9.81);
    assert_eq!(ar[(7, 5)], -9.81);
}

#[test]
fn rigid_body_thrust_is_r_e3() {
    let m = model(Params::PAPER, ThrustModel::RigidBody);
    let t = Trig::new(0.7, -0.3, 0.4);
    let r = quadctl::model::rotation(&t);
    assert!((m.thrust_direction(&t) - r.column(2)).amax() < 1e-15);
    // The paper's thrust is Rᵀ e₃ (the third row of R).
    let mp = model(Params::PAPER, ThrustModel::Paper);
    assert!((mp.thrust_direction(&t) - r.row(2).transpose()).amax() < 1e-15);
}

/// The scalar `sin_cos` (integer quadrant) is the lanes' polynomial bit for bit: on every
/// quadrant boundary's neighbours, both signs, zeros, random angles up to the reduction's range
/// and beyond it (the library's), and non-finite values; four lanes give each lane's value.
#[test]
fn scalar_sin_cos_is_the_lane_polynomial() {
    use nalgebra::SimdValue;
    use quadctl::lanes::{Lane4, Lanes, POLY_SIN_COS_RANGE, poly_sin_cos, poly_sin_cos_f64};
    use std::f64::consts::FRAC_PI_4;
    let mut xs = vec![
        0.0,
        -0.0,
        f64::NAN,
        f64::INFINITY,
        f64::NEG_INFINITY,
        POLY_SIN_COS_RANGE,
        -POLY_SIN_COS_RANGE,
        POLY_SIN_COS_RANGE * (1.0 + f64::EPSILON),
        1e6,
        -3e7,
    ];
    for k in -40..=40 {
        let b = FRAC_PI_4 * (2 * k + 1) as f64;
        xs.extend([
            b,
            b.next_up(),
            b.next_down(),
            b * 0.5,
            2.0 * FRAC_PI_4 * k as f64,
        ]);
    }
    let mut s = 0x2545_f491_4f6c_dd1du64;
    for i in 0..100_000 {
        s ^= s << 13;
        s ^= s >> 7;
        s ^= s << 17;
        let unit = (s >> 11) as f64 / (1u64 << 53) as f64 - 0.5;
        xs.push(unit * 10f64.powi(i % 7 - 1));
    }
    for x in xs {
        let (a, b) = poly_sin_cos_f64(x);
        let (c, d) = poly_sin_cos::<f64>(x);
        assert_eq!(
            (a.to_bits(), b.to_bits()),
            (c.to_bits(), d.to_bits()),
            "{x:e}"
        );
        assert_eq!(x.lane_sin_cos().0.to_bits(), a.to_bits());
        let (ls, lc) = Lane4::from([x, -x, 0.5 * x, x + 1.0]).lane_sin_cos();
        for (l, y) in [x, -x, 0.5 * x, x + 1.0].into_iter().enumerate() {
            let (e, f) = poly_sin_cos_f64(y);
            assert_eq!(
                (ls.extract(l).to_bits(), lc.extract(l).to_bits()),
                (e.to_bits(), f.to_bits()),
                "{y:e}"
            );
        }
    }
}
