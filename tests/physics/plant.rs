//! The rotor-level rigid-body plant against independent references: the Euler-Lagrange model
//! (`ThrustModel::RigidBody`), conservation laws of the free rigid body, closed-form solutions
//! (axisymmetric free precession, a pure-pitch flip, motor lag, drag terminal velocity), the
//! allocation's defining identities and published preset values.

use nalgebra::{Matrix3, Quaternion, UnitQuaternion, Vector3, Vector4};
use proptest::prelude::*;
use quadctl::model::{
    Input, ModelError, Params, Quadrotor, State, ThrustModel, Trig, body_to_generalized_torque,
    euler_rate_matrix, rotation,
};
use quadctl::plant::rigid_body::normalize_quaternion;
use quadctl::plant::rotors::generalized_to_body;
use quadctl::plant::{
    Allocator, Drag, PlantError, PlantState, Preset, RigidBody, Rotors, SaturationPolicy,
    SensorConfig, Sensors, Vehicle, VehicleConfig, from_euler_state, motor_step_response,
    omega_body, quaternion, rotor_speeds, to_euler_state,
};
use quadctl::sim::integrate::rk4_step;
use std::convert::Infallible;
use std::f64::consts::{FRAC_PI_2, PI};

/// An asymmetric vehicle with ideal motors and limits far away.
fn asymmetric_ideal() -> Vehicle {
    Vehicle {
        mass: 0.8,
        inertia: Vector3::new(0.011, 0.013, 0.021),
        g: 9.81,
        rotors: Rotors::x_configuration(0.2, 6e-6, 3e-7, 0.0, 0.0, 1e5),
        drag: Drag::NONE,
    }
}

fn body(v: Vehicle) -> RigidBody {
    RigidBody::new(v).unwrap()
}

fn el_model(v: &Vehicle) -> Quadrotor {
    Quadrotor::new(v.params(), ThrustModel::RigidBody).unwrap()
}

fn eta_of(s: &State) -> Vector3<f64> {
    Vector3::new(s[3], s[4], s[5])
}

/// `Ẇ(η, η̇)`, differentiated entry by entry from `W = [[−sθ, 0, 1], [cθ sφ, cφ, 0],
/// [cθ cφ, −sφ, 0]]`.
fn w_dot(s: &State) -> Matrix3<f64> {
    let (sth, cth) = s[4].sin_cos();
    let (sph, cph) = s[5].sin_cos();
    let (thd, phd) = (s[10], s[11]);
    Matrix3::new(
        -cth * thd,
        0.0,
        0.0,
        -sth * thd * sph + cth * cph * phd,
        -sph * phd,
        0.0,
        -sth * thd * cph - cth * sph * phd,
        -cph * phd,
        0.0,
    )
}

/// `d/dt [q_z(ψ) q_y(θ) q_x(φ)]` by the product rule, `d/dt q_a(α) = ½ α̇ q_a ⊗ (0, e_a)`.
fn euler_quaternion_rate(s: &State) -> Quaternion<f64> {
    let qz = *UnitQuaternion::from_axis_angle(&Vector3::z_axis(), s[3]).quaternion();
    let qy = *UnitQuaternion::from_axis_angle(&Vector3::y_axis(), s[4]).quaternion();
    let qx = *UnitQuaternion::from_axis_angle(&Vector3::x_axis(), s[5]).quaternion();
    let ex = Quaternion::new(0.0, 1.0, 0.0, 0.0);
    let ey = Quaternion::new(0.0, 0.0, 1.0, 0.0);
    let ez = Quaternion::new(0.0, 0.0, 0.0, 1.0);
    (qz * ez * qy * qx * s[9] + qz * qy * ey * qx * s[10] + qz * qy * qx * ex * s[11]) * 0.5
}

fn state_from_parts(pos: &[f64], psi: f64, th: f64, ph: f64, vel: &[f64]) -> State {
    let mut s = State::zeros();
    s[0] = pos[0];
    s[1] = pos[1];
    s[2] = pos[2];
    s[3] = psi;
    s[4] = th;
    s[5] = ph;
    for i in 0..6 {
        s[6 + i] = vel[i];
    }
    s
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(300))]

    /// Ideal actuators: the rigid body driven through the allocation has the Euler-Lagrange
    /// model's accelerations (η̈ from ω̇ = W η̈ + Ẇ η̇) and its quaternion rate is the derivative
    /// of q(η(t)).
    #[test]
    fn derivative_matches_euler_lagrange(
        pos in proptest::collection::vec(-5.0f64..5.0, 3),
        psi in -3.1f64..3.1,
        th in -1.0f64..1.0,
        ph in -3.1f64..3.1,
        vel in proptest::collection::vec(-2.0f64..2.0, 6),
        u_rel in 0.8f64..1.3,
        tau in proptest::collection::vec(-0.02f64..0.02, 3),
    ) {
        let v = asymmetric_ideal();
        let plant = body(v);
        let model = el_model(&v);
        let s = state_from_parts(&pos, psi, th, ph, &vel);
        let u = Input::new(u_rel * v.weight(), tau[0], tau[1], tau[2]);
        let a = plant.allocator().allocate(&u, &eta_of(&s), SaturationPolicy::Clip).unwrap();
        prop_assert!(!a.limited);
        let x = from_euler_state(&s, &[0.0; 4]);
        let dx = plant.derivative(0.0, &x, &a.rotor_speeds, &Vector3::zeros());
        let ds = model.state_derivative(&s, &u, &Vector3::zeros()).unwrap();
        for i in 0..3 {
            prop_assert!((dx[i] - s[6 + i]).abs() < 1e-12);
            prop_assert!((dx[3 + i] - ds[6 + i]).abs() < 1e-10, "acc {i}: {} vs {}", dx[3 + i], ds[6 + i]);
        }
        let trig = Trig::new(psi, th, ph);
        let w = euler_rate_matrix(&trig);
        let etad = Vector3::new(s[9], s[10], s[11]);
        let wdot = Vector3::new(dx[10], dx[11], dx[12]);
        let etadd = w.try_inverse().unwrap() * (wdot - w_dot(&s) * etad);
        for i in 0..3 {
            prop_assert!((etadd[i] - ds[9 + i]).abs() < 1e-10, "eta dd {i}: {} vs {}", etadd[i], ds[9 + i]);
        }
        let qd = euler_quaternion_rate(&s);
        let qd_plant = [dx[6], dx[7], dx[8], dx[9]];
        for (a, b) in qd_plant.iter().zip([qd.w, qd.i, qd.j, qd.k]) {
            prop_assert!((a - b).abs() < 1e-12);
        }
        prop_assert!(dx.rows(13, 4).amax() == 0.0);
    }

    /// `from_euler_state` then `to_euler_state` is the identity, and `R(q)` is the model's
    /// `Rz(ψ) Ry(θ) Rx(φ)`.
    #[test]
    fn euler_round_trip(
        pos in proptest::collection::vec(-5.0f64..5.0, 3),
        psi in (1e-9 - PI)..PI,
        th in -1.55f64..1.55,
        ph in (1e-9 - PI)..PI,
        vel in proptest::collection::vec(-2.0f64..2.0, 6),
    ) {
        let s = state_from_parts(&pos, psi, th, ph, &vel);
        let x = from_euler_state(&s, &[1.0, 2.0, 3.0, 4.0]);
        let r = quaternion(&x).to_rotation_matrix().into_inner();
        prop_assert!((r - rotation(&Trig::new(psi, th, ph))).amax() < 1e-14);
        prop_assert_eq!(rotor_speeds(&x), [1.0, 2.0, 3.0, 4.0]);
        let back = to_euler_state(&x);
        let tol = 1e-11 / th.cos();
        prop_assert!((back - s).amax() < tol, "{} vs {}", back, s);
    }

    /// Thrusts inside the box round-trip exactly through the wrench, for both policies, and
    /// through generalized torques at any attitude.
    #[test]
    fn allocation_round_trip(
        t_rel in proptest::collection::vec(0.0f64..1.0, 4),
        psi in -3.1f64..3.1,
        th in -1.4f64..1.4,
        ph in -3.1f64..3.1,
        preset in 0usize..3,
    ) {
        let preset = [Preset::Paper, Preset::Crazyflie, Preset::Hummingbird][preset];
        let rotors = preset.vehicle().rotors;
        let alloc = Allocator::new(&rotors).unwrap();
        let t_max = rotors.thrust_max();
        let speeds: [f64; 4] = std::array::from_fn(|i| rotors.rotor_speed_max * t_rel[i].sqrt());
        let thrusts = Vector4::from_fn(|i, _| rotors.k_thrust * speeds[i] * speeds[i]);
        // The wrench from the rotors' cross products, not from A.
        let w = rotors.wrench_of_speeds(&speeds);
        prop_assert!((alloc.wrench(&thrusts) - w).amax() < 1e-13 * t_max);
        for policy in SaturationPolicy::ALL {
            let a = alloc.allocate_body(&w, policy).unwrap();
            prop_assert!(!a.limited);
            prop_assert!((a.thrusts - thrusts).amax() < 1e-12 * t_max, "{:?}", policy);
            // Ω = √(T/k): a thrust error of 1e-12 T_max near T = 0 is 1e-6 Ω_max in speed.
            for (got, want) in a.rotor_speeds.iter().zip(&speeds) {
                prop_assert!((got - want).abs() < 1e-5 * rotors.rotor_speed_max);
            }
            prop_assert!((a.achieved - w).amax() < 1e-12 * t_max);
        }
        let eta = Vector3::new(psi, th, ph);
        let tau_eta = body_to_generalized_torque(&eta, &Vector3::new(w[1], w[2], w[3]));
        let u = Input::new(w[0], tau_eta[0], tau_eta[1], tau_eta[2]);
        let a = alloc.allocate(&u, &eta, SaturationPolicy::default()).unwrap();
        prop_assert!(!a.limited);
        prop_assert!((a.thrusts - thrusts).amax() < 1e-9 * t_max / th.cos());
    }

    /// Outside the box, `Clip` clips each unconstrained thrust; `ThrustFirst` keeps collective,
    /// then roll/pitch (scaled together, maximal), then yaw (maximal), and stays in the box.
    #[test]
    fn saturation_policies(
        u_rel in -0.5f64..5.0,
        tau in proptest::collection::vec(-3.0f64..3.0, 3),
    ) {
        let rotors = Preset::Hummingbird.vehicle().rotors;
        let alloc = Allocator::new(&rotors).unwrap();
        let (t_min, t_max) = (rotors.thrust_min(), rotors.thrust_max());
        let a_mat = rotors.allocation_matrix();
        let lu = a_mat.lu();
        let w = Vector4::new(u_rel * 4.905, tau[0], tau[1], tau[2] * 0.2);
        let unconstrained = lu.solve(&w).unwrap();
        let inside = |t: &Vector4<f64>| t.iter().all(|&x| x >= t_min - 1e-12 * t_max && x <= t_max + 1e-12 * t_max);

        let c = alloc.allocate_body(&w, SaturationPolicy::Clip).unwrap();
        let clipped = unconstrained.map(|t| t.clamp(t_min, t_max));
        prop_assert!((c.thrusts - clipped).amax() < 1e-12 * t_max);
        prop_assert_eq!(c.limited, !inside(&unconstrained));
        prop_assert!((c.achieved - a_mat * clipped).amax() < 1e-12 * t_max);

        let p = alloc.allocate_body(&w, SaturationPolicy::ThrustFirst).unwrap();
        prop_assert!(inside(&p.thrusts));
        prop_assert_eq!(p.limited, !inside(&unconstrained));
        let ach = a_mat * p.thrusts;
        prop_assert!((p.achieved - ach).amax() < 1e-12 * t_max);
        let (u_lo, u_hi) = (4.0 * t_min, 4.0 * t_max);
        let u_c = w[0].clamp(u_lo, u_hi);
        prop_assert!((ach[0] - u_c).abs() < 1e-9 * t_max);
        // roll/pitch: the same direction, scale s in [0, 1], maximal with zero yaw. (Checked in
        // absolute terms: the final clamp to the exact box moves thrusts by up to 1e-12 T_max.)
        let tol = 1e-10;
        let s_rp = if w[1].abs() > w[2].abs() { ach[1] / w[1] } else if w[2] != 0.0 { ach[2] / w[2] } else { 1.0 };
        let s_rp = s_rp.clamp(0.0, 1.0);
        prop_assert!((ach[1] - s_rp * w[1]).abs() < tol && (ach[2] - s_rp * w[2]).abs() < tol);
        if s_rp < 1.0 - 1e-9 {
            // No yaw fraction b ∈ [0, 1] makes a slightly larger roll/pitch fit: the feasible b
            // of each rotor's two bounds, intersected.
            let a_more = s_rp + 1e-6;
            let c = lu.solve(&Vector4::new(u_c, w[1] * a_more, w[2] * a_more, 0.0)).unwrap();
            let e = lu.solve(&Vector4::new(0.0, 0.0, 0.0, w[3])).unwrap();
            let (mut b_lo, mut b_hi) = (0.0f64, 1.0f64);
            let mut empty = false;
            for i in 0..4 {
                if e[i].abs() < 1e-300 {
                    empty |= !(c[i] >= t_min && c[i] <= t_max);
                } else {
                    let (p, q) = ((t_min - c[i]) / e[i], (t_max - c[i]) / e[i]);
                    b_lo = b_lo.max(p.min(q));
                    b_hi = b_hi.min(p.max(q));
                }
            }
            prop_assert!(empty || b_lo > b_hi, "roll/pitch scale {s_rp} not maximal");
        }
        // yaw: the same sign, scale in [0, 1], maximal given the rest.
        prop_assert!(ach[3] * w[3].signum() >= -tol && ach[3] * w[3].signum() <= w[3].abs() + tol);
        let s_y = if w[3] != 0.0 { (ach[3] / w[3]).clamp(0.0, 1.0) } else { 1.0 };
        if s_y < 1.0 - 1e-9 {
            let more = lu.solve(&Vector4::new(ach[0], ach[1], ach[2], w[3] * (s_y + 1e-6))).unwrap();
            prop_assert!(!inside(&more), "yaw scale {s_y} not maximal");
        }
        // Priority: whenever collective + roll/pitch fit (with no yaw), they are delivered
        // exactly; whenever everything fits, everything is.
        let no_yaw = lu.solve(&Vector4::new(w[0], w[1], w[2], 0.0)).unwrap();
        if inside(&no_yaw) {
            prop_assert!((ach.fixed_rows::<3>(0) - w.fixed_rows::<3>(0)).amax() < 1e-9);
        }
        if inside(&unconstrained) {
            prop_assert!((ach - w).amax() < 1e-9);
        }
    }
}

/// Integrates the Euler-Lagrange model and the plant (allocation evaluated at every stage) side
/// by side for 20 s of smooth small open-loop inputs.
#[test]
fn open_loop_trajectory_matches_euler_lagrange() {
    let mut v = Preset::Paper.vehicle();
    v.inertia = Vector3::new(0.8, 1.0, 1.3);
    let plant = body(v);
    let model = el_model(&v);
    let mg = v.weight();
    let input = |t: f64| {
        Input::new(
            mg * (1.0 + 0.02 * (0.7 * t).sin()),
            0.01 * (0.3 * t).sin(),
            0.02 * (0.5 * t + 0.4).sin(),
            0.02 * (0.4 * t).cos() - 0.004,
        )
    };
    let dt = 0.005;
    let mut s = State::zeros();
    let mut x = plant.state_at(&s);
    let mut worst: f64 = 0.0;
    let mut max_angle: f64 = 0.0;
    for k in 0..4000 {
        let t = k as f64 * dt;
        s = rk4_step(
            |tt, y| model.state_derivative(y, &input(tt), &Vector3::zeros()),
            t,
            &s,
            dt,
        )
        .unwrap();
        x = rk4_step(
            |tt, y| {
                let e = to_euler_state(y);
                let a = plant
                    .allocator()
                    .allocate(&input(tt), &eta_of(&e), SaturationPolicy::Clip)
                    .unwrap();
                assert!(!a.limited);
                Ok::<_, Infallible>(plant.derivative(tt, y, &a.rotor_speeds, &Vector3::zeros()))
            },
            t,
            &x,
            dt,
        )
        .unwrap();
        normalize_quaternion(&mut x);
        let e = to_euler_state(&x);
        worst = worst.max((e.fixed_rows::<6>(0) - s.fixed_rows::<6>(0)).amax());
        max_angle = max_angle.max(s[4].abs().max(s[5].abs()));
    }
    // The inputs do move the vehicle: pitch/roll of tens of mrad, metres of drift, and yaw
    // (kept below π so no wrapping enters the comparison).
    assert!(max_angle > 0.02, "max pitch/roll {max_angle}");
    assert!(s[3].abs() > 0.1 && s[3].abs() < 3.0, "yaw {}", s[3]);
    assert!(s.fixed_rows::<3>(0).amax() > 1.0);
    eprintln!(
        "open loop 20 s: largest position/angle difference {worst:e}, max pitch/roll {max_angle}, final yaw {}",
        s[3]
    );
    assert!(worst < 1e-8, "largest position/angle difference {worst}");
}

fn free_body(inertia: Vector3<f64>) -> RigidBody {
    let mut v = asymmetric_ideal();
    v.inertia = inertia;
    body(v)
}

fn world_momentum(b: &RigidBody, x: &PlantState) -> Vector3<f64> {
    quaternion(x) * omega_body(x).component_mul(&b.vehicle().inertia)
}

fn rotational_energy(b: &RigidBody, x: &PlantState) -> f64 {
    let w = omega_body(x);
    0.5 * w.dot(&w.component_mul(&b.vehicle().inertia))
}

/// Zero torque, tumbling near the intermediate axis: world angular momentum and rotational
/// energy conserved, the quaternion unit; the centre of mass falls freely (exact for RK4).
#[test]
fn free_rigid_body_conserves_momentum_and_energy() {
    let b = free_body(Vector3::new(0.01, 0.02, 0.03));
    let mut x = PlantState::zeros();
    x[6] = 1.0;
    x[10] = 0.05;
    x[11] = 3.0;
    x[12] = 0.05;
    let l0 = world_momentum(&b, &x);
    let e0 = rotational_energy(&b, &x);
    let dt = 1e-3;
    let mut min_wy = f64::INFINITY;
    let mut drift_before_normalize: f64 = 0.0;
    for k in 0..20_000 {
        let t = k as f64 * dt;
        let raw = rk4_step(
            |s, y| Ok::<_, Infallible>(b.derivative(s, y, &[0.0; 4], &Vector3::zeros())),
            t,
            &x,
            dt,
        )
        .unwrap();
        x = b.step(t, &x, &[0.0; 4], |_| Vector3::zeros(), dt);
        drift_before_normalize = drift_before_normalize.max((raw.rows(6, 4).norm() - 1.0).abs());
        min_wy = min_wy.min(x[11]);
        assert!((x.rows(6, 4).norm() - 1.0).abs() < 1e-15);
    }
    // It did tumble (the intermediate-axis spin reversed).
    assert!(min_wy < -2.0, "min ω_y {min_wy}");
    assert!(drift_before_normalize < 1e-9);
    let l = world_momentum(&b, &x);
    eprintln!(
        "free body 20 s: |ΔL|/|L| = {:e}, ΔE/E = {:e}, |q| drift per step before renormalizing {:e}",
        (l - l0).norm() / l0.norm(),
        (rotational_energy(&b, &x) - e0) / e0,
        drift_before_normalize
    );
    assert!((l - l0).norm() < 1e-9 * l0.norm(), "{l} vs {l0}");
    let e = rotational_energy(&b, &x);
    assert!((e - e0).abs() < 1e-9 * e0, "{e} vs {e0}");
    let t_end = 20.0;
    assert!((x[2] + 0.5 * 9.81 * t_end * t_end).abs() < 1e-9 * 9.81 * t_end * t_end);
    assert!((x[5] + 9.81 * t_end).abs() < 1e-10 * 9.81 * t_end);
}

/// Axisymmetric free body (`Ixx = Iyy`): `ω_z` constant and `(ω_x, ω_y)` rotates at
/// `λ = (Izz − Ixx)/Ixx ω_z`.
#[test]
fn axisymmetric_precession_closed_form() {
    let b = free_body(Vector3::new(0.01, 0.01, 0.02));
    let mut x = PlantState::zeros();
    x[6] = 1.0;
    x[10] = 0.3;
    x[12] = 1.5;
    let dt = 1e-3;
    for k in 0..10_000 {
        x = b.step(k as f64 * dt, &x, &[0.0; 4], |_| Vector3::zeros(), dt);
    }
    let lambda: f64 = 1.5;
    let t = 10.0;
    assert!((x[10] - 0.3 * (lambda * t).cos()).abs() < 1e-10);
    assert!((x[11] - 0.3 * (lambda * t).sin()).abs() < 1e-10);
    assert!((x[12] - 1.5).abs() < 1e-13);
}

/// An open-loop flip about body y with constant pitch torque: `ω = (0, τ t/Iyy, 0)`, so the
/// attitude is the rotation about y by `½ τ t²/Iyy`, through θ = 90° and on to 180°; the Euler
/// view reconstructs `R` at every step, including across the singularity.
#[test]
fn open_loop_flip_passes_ninety_degrees() {
    let v = Preset::Paper.vehicle();
    let b = body(v);
    let tau = 1.0;
    let a = b
        .allocator()
        .allocate_body(
            &Vector4::new(v.weight(), 0.0, tau, 0.0),
            SaturationPolicy::ThrustFirst,
        )
        .unwrap();
    assert!(!a.limited);
    let mut x = b.state_at(&State::zeros());
    let dt = 1e-3;
    let steps = ((2.0 * PI * v.inertia[1] / tau).sqrt() / dt).ceil() as usize;
    let mut max_pitch: f64 = 0.0;
    for k in 0..steps {
        x = b.step(k as f64 * dt, &x, &a.rotor_speeds, |_| Vector3::zeros(), dt);
        let t = (k + 1) as f64 * dt;
        let alpha = 0.5 * tau / v.inertia[1] * t * t;
        let exact = UnitQuaternion::from_axis_angle(&Vector3::y_axis(), alpha);
        assert!(quaternion(&x).angle_to(&exact) < 1e-9, "t = {t}");
        assert!((x[11] - tau * t / v.inertia[1]).abs() < 1e-11);
        let e = to_euler_state(&x);
        assert!(e.iter().all(|v| v.is_finite()));
        let r_euler = rotation(&Trig::new(e[3], e[4], e[5]));
        let r = quaternion(&x).to_rotation_matrix().into_inner();
        assert!((r_euler - r).amax() < 1e-9, "t = {t}");
        max_pitch = max_pitch.max(e[4]);
    }
    let alpha_end = 0.5 * tau / v.inertia[1] * (steps as f64 * dt).powi(2);
    assert!(alpha_end > PI);
    // Past the top, the ZYX view is θ = π − α with ψ = φ = π.
    let e = to_euler_state(&x);
    assert!((e[3] - PI).abs() < 1e-9 && (e[5] - PI).abs() < 1e-9, "{e}");
    assert!(max_pitch > FRAC_PI_2 - 1e-3, "max pitch {max_pitch}");
}

/// The plant's `step` is the simulator's RK4 followed by renormalization, bit for bit.
/// With a lag far slower than the step the speeds are constant over it, and a step is the
/// simulator's `rk4_step` on the plant's derivative (rotor entries held), then `q ← q/|q|`:
/// the stage rule, with drag, wind and a tilted, rotating body.
#[test]
fn step_with_a_slow_lag_is_sim_rk4_then_normalize() {
    let mut v = Preset::Hummingbird.vehicle();
    v.drag.frame = Vector3::new(5e-3, 5e-3, 1e-2);
    v.drag.rotor = Vector3::new(1.19e-4, 1.19e-4, 2.32e-4);
    v.rotors.motor_time_constant = 1e9;
    let b = body(v);
    let mut s = State::zeros();
    s[4] = 0.3;
    s[5] = -0.2;
    s[6] = 1.0;
    s[10] = 0.4;
    let x0 = from_euler_state(&s, &[450.0, 470.0, 430.0, 460.0]);
    let cmd = [500.0, 420.0, 480.0, 1e9];
    let wind = |t: f64| Vector3::new(1.0 + t, -2.0, 0.5 * t);
    let got = b.step(0.3, &x0, &cmd, wind, 0.01);
    let mut expect = rk4_step(
        |t, y| {
            let mut d = b.derivative(t, y, &cmd, &wind(t));
            d.fixed_rows_mut::<4>(13).fill(0.0);
            Ok::<_, Infallible>(d)
        },
        0.3,
        &x0,
        0.01,
    )
    .unwrap();
    normalize_quaternion(&mut expect);
    // The speeds move by (Ω_cmd − Ω₀) dt/τ: 1e-8 rad/s for rotor 4 (toward the clamped
    // 1500), a relative thrust change of 2e-11.
    let body_gap = (got.rows(0, 13) - expect.rows(0, 13)).amax();
    assert!(body_gap < 1e-10, "{body_gap:e}");
    for i in 0..4 {
        let exact = motor_step_response(x0[13 + i], cmd[i].min(1500.0), 1e9, 0.01);
        assert!((got[13 + i] - exact).abs() < 1e-9);
    }
}

/// One step from a level hover at rest with rotors 1, 3 and 2, 4 commanded in pairs (no roll or
/// pitch torque, so the attitude stays level and `ω` stays about z): RK4 weighs the rotor
/// terms by Simpson's rule, and with the lag's fitted first stage the vertical velocity and the
/// yaw rate after the step are the exact integrals `v_z = (k_T/m) ∫ Σ Ω² ds − g h` and
/// `ω_z = (k_Q/I_zz) ∫ Σ dir_i Ω_i² ds`, from `∫ (c + Δ e^{−s/τ})² ds` in closed form, for any
/// lag from stiff to slow and from rest or from speed.
#[test]
fn step_integrates_the_lagged_rotor_forces_exactly() {
    let h = 1e-3;
    for tau in [1e-12, 1e-5, 3e-4, 1e-3, 5e-3, 0.072, 10.0] {
        for (w0, cmd) in [
            ([0.0; 4], [900.0, 700.0, 900.0, 700.0]),
            ([600.0; 4], [300.0, 500.0, 300.0, 500.0]),
        ] {
            let mut v = Preset::Hummingbird.vehicle();
            v.rotors.motor_time_constant = tau;
            let b = body(v);
            let x0 = from_euler_state(&State::zeros(), &w0);
            let x = b.step(0.0, &x0, &cmd, |_| Vector3::zeros(), h);
            let integral = |c: f64, o: f64| {
                let d = o - c;
                c * c * h
                    + 2.0 * c * d * tau * -(-h / tau).exp_m1()
                    + d * d * tau / 2.0 * -(-2.0 * h / tau).exp_m1()
            };
            let sq: Vec<f64> = (0..4).map(|i| integral(cmd[i], w0[i])).collect();
            let r = &v.rotors;
            let vz = r.k_thrust / v.mass * sq.iter().sum::<f64>() - v.g * h;
            let wz = r.k_torque / v.inertia[2] * (sq[0] - sq[1] + sq[2] - sq[3]);
            assert!(
                (x[5] - vz).abs() < 1e-12 * (1.0 + vz.abs()),
                "tau {tau}: v_z {} vs {vz}",
                x[5]
            );
            assert!(
                (x[12] - wz).abs() < 1e-12 * (1.0 + wz.abs()),
                "tau {tau}: w_z {} vs {wz}",
                x[12]
            );
            assert!(x[10].abs() < 1e-12 && x[11].abs() < 1e-12);
        }
    }
}

/// First-order motors: `Ω(t) = Ω_cmd + (Ω₀ − Ω_cmd) e^{−t/τ_m}`, integrated exactly; the
/// forces use the lagging speeds, not the command. Ideal motors take the command at the hold
/// instant.
#[test]
fn motor_lag_follows_first_order_response() {
    let v = Preset::Hummingbird.vehicle();
    let tau = v.rotors.motor_time_constant;
    assert_eq!(tau, 0.005);
    let b = body(v);
    let x0 = from_euler_state(&State::zeros(), &[400.0; 4]);
    let cmd = [800.0, 700.0, 600.0, 900.0];
    let d0 = b.derivative(0.0, &x0, &cmd, &Vector3::zeros());
    let expect_az = 4.0 * v.rotors.k_thrust * 400.0 * 400.0 / v.mass - v.g;
    assert!((d0[5] - expect_az).abs() < 1e-12);
    // dt = τ/50, and dt = 1 ms = τ/5, where RK4 on the lag was 4.4e-3 rad/s off RotorPy's
    // exact solution (the RK4 bound A |z|⁴ e⁻¹/120, z = dt/τ, is 2.5e-7 and 2.5e-3 rad/s for
    // the 500 rad/s step of rotor 4).
    for dt in [tau / 50.0, 1e-3] {
        let mut x = x0;
        let mut worst: f64 = 0.0;
        let steps = (10.0 * tau / dt).round() as usize;
        for k in 0..steps {
            x = b.step(k as f64 * dt, &x, &cmd, |_| Vector3::zeros(), dt);
            let t = (k + 1) as f64 * dt;
            for i in 0..4 {
                let exact = motor_step_response(400.0, cmd[i], tau, t);
                worst = worst.max((x[13 + i] - exact).abs());
            }
        }
        // After 10 τ the step is done to e^{-10}: the comparison covered the whole transient.
        assert!((x[16] - 900.0).abs() < 500.0 * 1e-4);
        assert!(worst < 1e-10, "dt = {dt}: largest error {worst} rad/s");
    }
    // A stiff lag (dt/τ = 1e9) is stable: the speed is the command after one step.
    let mut stiff = v;
    stiff.rotors.motor_time_constant = 1e-12;
    let sb = body(stiff);
    let x = sb.step(0.0, &x0, &cmd, |_| Vector3::zeros(), 1e-3);
    assert_eq!(rotor_speeds(&x), cmd);
    assert!(x.iter().all(|v| v.is_finite()));

    let ideal = body(asymmetric_ideal());
    let mut y = from_euler_state(&State::zeros(), &[0.0; 4]);
    y = ideal.step(0.0, &y, &cmd, |_| Vector3::zeros(), 0.01);
    assert_eq!(rotor_speeds(&y), cmd);
    // A command past the limit is clamped.
    y = ideal.step(0.01, &y, &[2e5, -1.0, 3.0, 4.0], |_| Vector3::zeros(), 0.01);
    assert_eq!(rotor_speeds(&y), [1e5, 0.0, 3.0, 4.0]);
}

/// The presets: published values, exact hover speeds `√(m g / (4 k_T))`, zero acceleration there.
#[test]
fn presets_hover_with_zero_acceleration() {
    // (preset, m, Ixx, Iyy, Izz, arm, k_T, k_Q, τ_m, Ω_max)
    let published = [
        (
            Preset::Crazyflie,
            0.03,
            1.43e-5,
            1.43e-5,
            2.89e-5,
            0.043,
            2.3e-8,
            7.8e-10,
            0.072,
            2500.0,
        ),
        (
            Preset::Hummingbird,
            0.5,
            3.65e-3,
            3.68e-3,
            7.03e-3,
            0.17,
            5.57e-6,
            1.36e-7,
            0.005,
            1500.0,
        ),
        (
            Preset::Paper,
            1.0,
            1.0,
            1.0,
            1.0,
            0.25,
            9.81e-6,
            0.025 * 9.81e-6,
            0.0,
            1000.0,
        ),
    ];
    for (p, m, ixx, iyy, izz, arm, kt, kq, tm, wmax) in published {
        let v = p.vehicle();
        assert_eq!(
            (v.mass, v.inertia, v.g),
            (m, Vector3::new(ixx, iyy, izz), 9.81)
        );
        assert!((v.rotors.k_thrust - kt).abs() < 1e-15 * kt);
        assert!((v.rotors.k_torque - kq).abs() < 1e-15 * kq);
        assert_eq!(v.rotors.motor_time_constant, tm);
        assert_eq!(
            (v.rotors.rotor_speed_min, v.rotors.rotor_speed_max),
            (0.0, wmax)
        );
        for r in &v.rotors.positions {
            assert!((r.norm() - arm).abs() < 1e-15);
            assert!((r[0].abs() - r[1].abs()).abs() < 1e-15, "X configuration");
        }
        let b = body(v);
        let hover = b.hover_rotor_speeds();
        let closed = (m * 9.81 / (4.0 * kt)).sqrt();
        for w in hover {
            assert!(
                (w - closed).abs() < 1e-12 * closed,
                "{p:?}: {w} vs {closed}"
            );
            assert!(w < wmax);
        }
        let x = b.state_at(&State::zeros());
        let d = b.derivative(0.0, &x, &hover, &Vector3::zeros());
        assert!(d.rows(3, 3).amax() < 1e-13, "{p:?}: {}", d.rows(3, 3));
        assert!(d.rows(10, 3).amax() < 1e-9, "{p:?}: {}", d.rows(10, 3));
        assert!(d.rows(13, 4).amax() == 0.0);
    }
    let paper = body(Preset::Paper.vehicle());
    assert!(
        paper
            .hover_rotor_speeds()
            .iter()
            .all(|w| (w - 500.0).abs() < 1e-12)
    );
}

/// Frame drag alone, rotors off: `v_z(t) = −v_t tanh(g t / v_t)`, `v_t = √(m g / c_z)`.
#[test]
fn frame_drag_terminal_velocity() {
    let mut v = asymmetric_ideal();
    v.drag.frame = Vector3::new(0.0, 0.0, 0.1);
    let b = body(v);
    let mut x = from_euler_state(&State::zeros(), &[0.0; 4]);
    let dt = 1e-3;
    for k in 0..5000 {
        x = b.step(k as f64 * dt, &x, &[0.0; 4], |_| Vector3::zeros(), dt);
    }
    let vt = (v.mass * v.g / 0.1).sqrt();
    let exact = -vt * (v.g * 5.0 / vt).tanh();
    assert!((x[5] - exact).abs() < 1e-9, "{} vs {exact}", x[5]);
    // The same fall in a downward wind of the terminal speed: no relative air, no drag.
    let mut y = from_euler_state(&State::zeros(), &[0.0; 4]);
    y[5] = -vt;
    let d = b.derivative(0.0, &y, &[0.0; 4], &Vector3::new(0.0, 0.0, -vt));
    assert!((d[5] + v.g).abs() < 1e-14);
}

/// Rotor drag at hover: `F_x = −Σ Ω_i k_d v_x`, and yaw damping `τ_z = −Σ Ω_i k_d |r_i|² ω_z`.
#[test]
fn rotor_drag_closed_forms() {
    let mut v = Preset::Hummingbird.vehicle();
    v.drag.rotor = Vector3::new(1.19e-4, 1.19e-4, 2.32e-4);
    let b = body(v);
    let hover = b.hover_rotor_speeds();
    let sum: f64 = hover.iter().sum();
    let mut x = b.state_at(&State::zeros());
    x[3] = 2.0;
    let d = b.derivative(0.0, &x, &hover, &Vector3::zeros());
    assert!((d[3] + sum * 1.19e-4 * 2.0 / v.mass).abs() < 1e-13);
    assert!(d.rows(10, 3).amax() < 1e-12);
    let mut y = b.state_at(&State::zeros());
    y[12] = 3.0;
    let d = b.derivative(0.0, &y, &hover, &Vector3::zeros());
    let expect = -sum * 1.19e-4 * 0.17 * 0.17 * 3.0 / v.inertia[2];
    assert!(
        (d[12] - expect).abs() < 1e-12 * expect.abs(),
        "{} vs {expect}",
        d[12]
    );
    assert!(d.rows(3, 3).amax() < 1e-12);
}

/// `W⁻ᵀ` inverts `Wᵀ` and fails at the singularity.
#[test]
fn generalized_torque_map() {
    let eta = Vector3::new(0.7, -1.2, 2.5);
    let tb = Vector3::new(0.3, -0.2, 0.1);
    let tg = body_to_generalized_torque(&eta, &tb);
    assert!((generalized_to_body(&tg, &eta).unwrap() - tb).amax() < 1e-14);
    assert!(matches!(
        generalized_to_body(&tg, &Vector3::new(0.0, FRAC_PI_2, 0.0)),
        Err(PlantError::Model(ModelError::Singularity { .. }))
    ));
    assert!(matches!(
        generalized_to_body(&Vector3::new(f64::NAN, 0.0, 0.0), &eta),
        Err(PlantError::Model(ModelError::NonFinite { .. }))
    ));
}

/// Vehicles that cannot fly are refused with the numbers.
#[test]
fn refuses_singular_and_underpowered_vehicles() {
    let mut v = Preset::Crazyflie.vehicle();
    v.rotors.rotor_speed_max = 1000.0;
    let max = 4.0 * 2.3e-8 * 1000.0 * 1000.0;
    match RigidBody::new(v) {
        Err(PlantError::CannotHover {
            weight, max_thrust, ..
        }) => {
            assert!((weight - 0.03 * 9.81).abs() < 1e-15);
            assert!((max_thrust - max).abs() < 1e-12 * max);
        }
        other => panic!("{other:?}"),
    }
    let mut v = Preset::Hummingbird.vehicle();
    v.rotors.directions = [1.0; 4];
    assert!(matches!(
        RigidBody::new(v),
        Err(PlantError::SingularAllocation { .. })
    ));
    let mut v = Preset::Hummingbird.vehicle();
    v.rotors.positions[2] = v.rotors.positions[0];
    assert!(matches!(
        RigidBody::new(v),
        Err(PlantError::SingularAllocation { .. })
    ));
    let mut v = Preset::Hummingbird.vehicle();
    v.rotors.rotor_speed_min = 1000.0;
    assert!(matches!(
        RigidBody::new(v),
        Err(PlantError::CannotHover { .. })
    ));
    let mut v = Preset::Hummingbird.vehicle();
    v.mass = f64::NAN;
    assert!(matches!(RigidBody::new(v), Err(PlantError::Invalid(e)) if e.key == "mass"));
}

fn parse(text: &str) -> VehicleConfig {
    toml::from_str(text).unwrap()
}

/// The `[vehicle]` table: presets, overrides, and validation naming the key.
#[test]
fn vehicle_config_resolves_and_validates() {
    let c = parse("preset = \"hummingbird\"\nmass = 0.6\nrotor_directions = [-1, 1, -1, 1]\n");
    let r = c.resolved().unwrap();
    assert_eq!(r.mass, 0.6);
    assert_eq!(r.inertia, Vector3::new(3.65e-3, 3.68e-3, 7.03e-3));
    assert_eq!(r.rotors.directions, [-1.0, 1.0, -1.0, 1.0]);
    assert!(c.validate().is_ok());
    assert_eq!(parse("").resolved().unwrap(), Preset::Paper.vehicle());
    let full = parse(
        "preset = \"crazyflie\"\nrotor_positions = [[0.1, 0, 0], [0, 0.1, 0], [-0.1, 0, 0], [0, -0.1, 0]]\n\
         drag_coefficients = [0.1, 0.2, 0.3]\nrotor_drag = [1e-7, 1e-7, 2e-7]\nk_thrust = 3e-8\n",
    );
    let r = full.resolved().unwrap();
    assert_eq!(r.rotors.positions[1], Vector3::new(0.0, 0.1, 0.0));
    assert_eq!(r.drag.frame, Vector3::new(0.1, 0.2, 0.3));
    assert_eq!(r.rotors.k_thrust, 3e-8);
    assert!(full.validate().is_ok(), "{:?}", full.validate());

    let key = |text: &str| parse(text).validate().unwrap_err().within("vehicle").key;
    assert_eq!(
        key("rotor_positions = [[0.1, 0, 0], [0, 0.1, 0], [-0.1, 0, 0]]"),
        "vehicle.rotor_positions"
    );
    assert_eq!(
        key("rotor_positions = [[0.1, 0, 0], [0, 0.1, 0], [-0.1, 0], [0, -0.1, 0]]"),
        "vehicle.rotor_positions[2]"
    );
    assert_eq!(
        key("rotor_directions = [1, -1, 1]"),
        "vehicle.rotor_directions"
    );
    assert_eq!(
        key("rotor_directions = [1, -1, 2, -1]"),
        "vehicle.rotor_directions[2]"
    );
    assert_eq!(
        key("rotor_directions = [1, 1, 1, 1]"),
        "vehicle.rotor_positions"
    );
    assert_eq!(
        key("drag_coefficients = [0.1, 0.2]"),
        "vehicle.drag_coefficients"
    );
    assert_eq!(
        key("rotor_drag = [0.1, -0.2, 0.1]"),
        "vehicle.rotor_drag[1]"
    );
    assert_eq!(key("rotor_speed_max = 100.0"), "vehicle.rotor_speed_max");
    assert_eq!(key("rotor_speed_min = 900.0"), "vehicle.rotor_speed_min");
    assert_eq!(key("rotor_speed_min = 1200.0"), "vehicle.rotor_speed_max");
    assert_eq!(key("mass = nan"), "vehicle.mass");
    assert_eq!(key("k_thrust = 0.0"), "vehicle.k_thrust");
    assert_eq!(
        key("motor_time_constant = -0.1"),
        "vehicle.motor_time_constant"
    );
    assert_eq!(
        key("rotor_positions = [[0.1, 0, inf], [0, 0.1, 0], [-0.1, 0, 0], [0, -0.1, 0]]"),
        "vehicle.rotor_positions[0][2]"
    );
    assert!(toml::from_str::<VehicleConfig>("preset = \"bumblebee\"").is_err());
    assert!(toml::from_str::<VehicleConfig>("arm = 0.2").is_err());
}

fn noisy_config() -> SensorConfig {
    SensorConfig {
        position_noise: [0.01, 0.02, 0.03],
        velocity_noise: [0.1, 0.2, 0.3],
        attitude_noise: [0.001, 0.002, 0.003],
        rate_noise: [0.05, 0.0, 0.5],
        position_bias: [1.0, -2.0, 0.5],
        velocity_bias: [0.0, 0.1, 0.0],
        attitude_bias: [0.01, 0.0, -0.02],
        rate_bias: [0.0, 0.0, 0.3],
        delay_periods: 0,
    }
}

/// A long record has the configured σ and bias on every entry.
#[test]
fn sensor_noise_has_configured_sigma() {
    let cfg = noisy_config();
    let mut s = Sensors::new(&cfg, 7).unwrap();
    let truth = State::from_fn(|i, _| i as f64 * 0.1);
    let n = 200_000;
    let mut sum = State::zeros();
    let mut sum2 = State::zeros();
    for _ in 0..n {
        let e = s.measure(&truth) - truth;
        sum += e;
        sum2 += e.component_mul(&e);
    }
    let sigma = cfg.sigma();
    let bias = cfg.bias();
    for i in 0..12 {
        let mean = sum[i] / n as f64;
        let var = sum2[i] / n as f64 - mean * mean;
        let sd = var.max(0.0).sqrt();
        if sigma[i] == 0.0 {
            assert!(sd < 1e-12 && (mean - bias[i]).abs() < 1e-12, "entry {i}");
        } else {
            assert!(
                (sd / sigma[i] - 1.0).abs() < 0.02,
                "entry {i}: sd {sd} vs σ {}",
                sigma[i]
            );
            assert!(
                (mean - bias[i]).abs() < 5.0 * sigma[i] / (n as f64).sqrt(),
                "entry {i}: mean {mean} vs bias {}",
                bias[i]
            );
        }
    }
}

/// The delay is `d` samples (the first sample repeats until then); same seed → same output.
#[test]
fn sensor_delay_and_reproducibility() {
    let mut cfg = SensorConfig {
        delay_periods: 3,
        ..SensorConfig::default()
    };
    let mut s = Sensors::new(&cfg, 1).unwrap();
    assert_eq!(s.delay_periods(), 3);
    for k in 0..20 {
        let truth = State::from_element(10.0 + k as f64);
        let y = s.measure(&truth);
        let expect = 10.0 + (k as f64 - 3.0).max(0.0);
        assert_eq!(y, State::from_element(expect), "k = {k}");
    }
    cfg = noisy_config();
    cfg.delay_periods = 2;
    let record = |seed: u64| {
        let mut s = Sensors::new(&cfg, seed).unwrap();
        (0..100)
            .map(|k| s.measure(&State::from_element(k as f64)))
            .collect::<Vec<_>>()
    };
    let a = record(42);
    assert_eq!(a, record(42));
    let b = record(43);
    assert!(a.iter().zip(&b).all(|(x, y)| x != y));
    // Zero noise, no delay: the identity.
    let mut ideal = Sensors::new(&SensorConfig::default(), 5).unwrap();
    let x = State::from_fn(|i, _| (i as f64).sin());
    assert_eq!(ideal.measure(&x), x);
    // Validation names the key.
    let mut bad = noisy_config();
    bad.rate_noise[1] = -0.1;
    assert_eq!(
        Sensors::new(&bad, 0).unwrap_err().within("sensors").key,
        "sensors.rate_noise[1]"
    );
    let parsed: SensorConfig =
        toml::from_str("position_noise = [0.1, 0.1, 0.2]\ndelay_periods = 2").unwrap();
    assert_eq!(parsed.delay_periods, 2);
    assert!(toml::from_str::<SensorConfig>("lag = 2").is_err());
}

/// Sanity of the test's own reference: the Euler-Lagrange model with `Params` built from a
/// preset is the same vehicle.
#[test]
fn vehicle_params_are_the_model_params() {
    let v = Preset::Hummingbird.vehicle();
    assert_eq!(
        v.params(),
        Params {
            mass: 0.5,
            ixx: 3.65e-3,
            iyy: 3.68e-3,
            izz: 7.03e-3,
            g: 9.81
        }
    );
}

/// Counts allocations per thread (tests run in parallel threads), so one test can check that
/// the plant's per-step work allocates nothing.
mod counting {
    use std::alloc::{GlobalAlloc, Layout, System};
    use std::cell::Cell;

    thread_local! {
        pub static COUNT: Cell<usize> = const { Cell::new(0) };
    }

    pub struct Counting;

    unsafe impl GlobalAlloc for Counting {
        unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
            let _ = COUNT.try_with(|c| c.set(c.get() + 1));
            unsafe { System.alloc(layout) }
        }
        unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
            unsafe { System.dealloc(ptr, layout) }
        }
        unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
            let _ = COUNT.try_with(|c| c.set(c.get() + 1));
            unsafe { System.realloc(ptr, layout, new_size) }
        }
    }

    #[global_allocator]
    static GLOBAL: Counting = Counting;

    pub fn count() -> usize {
        COUNT.with(|c| c.get())
    }
}

/// Measure, allocate and step 1,000 times (delayed noisy sensors, motor lag, drag, wind): no
/// allocation after construction.
#[test]
fn plant_loop_allocates_nothing() {
    let mut v = Preset::Hummingbird.vehicle();
    v.drag.frame = Vector3::new(5e-3, 5e-3, 1e-2);
    v.drag.rotor = Vector3::new(1.19e-4, 1.19e-4, 2.32e-4);
    let b = body(v);
    let mut cfg = noisy_config();
    cfg.delay_periods = 5;
    let mut sensors = Sensors::new(&cfg, 3).unwrap();
    let mut x = b.state_at(&State::zeros());
    let before = counting::count();
    let mut sum = 0.0;
    for k in 0..1000 {
        let t = k as f64 * 0.002;
        let y = sensors.measure(&to_euler_state(&x));
        let u = Input::new(v.weight() - 0.5 * y[2], 0.0, -1e-3 * y[4], -1e-3 * y[5]);
        let a = b
            .allocator()
            .allocate(
                &u,
                &Vector3::new(y[3], y[4], y[5]),
                SaturationPolicy::AttitudeFirst,
            )
            .unwrap();
        x = b.step(t, &x, &a.rotor_speeds, |s| Vector3::new(1.0, s, 0.0), 0.002);
        sum += x[2];
    }
    assert_eq!(counting::count() - before, 0);
    assert!(sum.is_finite());
}

/// The X layout's thrusts in closed form, written from the geometry (not from `A⁻¹`): rotor `i`
/// at `c (sx_i, sy_i)` with spin `dir_i` takes `T_i = u/4 + sy_i τ_x/(4c) − sx_i τ_y/(4c) +
/// dir_i τ_z/(4κ)` (`κ = k_Q/k_T`). Returned split into the collective share `u/4`, the
/// roll/pitch part `d` and the yaw part `e`.
struct XSplit {
    d: [f64; 4],
    e: [f64; 4],
}

const X_SIGNS: [(f64, f64); 4] = [(1.0, 1.0), (1.0, -1.0), (-1.0, -1.0), (-1.0, 1.0)];
const X_DIRS: [f64; 4] = [1.0, -1.0, 1.0, -1.0];

fn x_split(r: &Rotors, w: &Vector4<f64>) -> XSplit {
    let c = r.positions[0][0];
    let kappa = r.k_torque / r.k_thrust;
    XSplit {
        d: std::array::from_fn(|i| {
            let (sx, sy) = X_SIGNS[i];
            sy * w[1] / (4.0 * c) - sx * w[2] / (4.0 * c)
        }),
        e: std::array::from_fn(|i| X_DIRS[i] * w[3] / (4.0 * kappa)),
    }
}

/// The wrench of thrusts on the X layout, from the geometry.
fn x_wrench(r: &Rotors, t: &[f64; 4]) -> Vector4<f64> {
    let c = r.positions[0][0];
    let kappa = r.k_torque / r.k_thrust;
    let mut w = Vector4::zeros();
    for i in 0..4 {
        let (sx, sy) = X_SIGNS[i];
        w += Vector4::new(1.0, sy * c, -sx * c, X_DIRS[i] * kappa) * t[i];
    }
    w
}

fn delivered(r: &Rotors, w: Vector4<f64>, policy: SaturationPolicy) -> Vector4<f64> {
    Allocator::new(r)
        .unwrap()
        .allocate_body(&w, policy)
        .unwrap()
        .achieved
}

fn close(got: Vector4<f64>, want: Vector4<f64>, what: &str) {
    // Torques and forces of the Crazyflie are ~1e-3 and ~0.5: an absolute 1e-12 is rounding.
    assert!(
        (got - want).amax() < 1e-12,
        "{what}: delivered {got:?}, closed form {want:?}"
    );
}

/// The worked examples of `docs/model.md` §8.3 on the Crazyflie (`T_min = 0`,
/// `T_max = k_T 2500² = 0.14375 N`, collective limit 0.575 N), each policy against the closed
/// form derived by hand for the X layout.
#[test]
fn saturation_policies_deliver_the_closed_forms() {
    use SaturationPolicy::{AttitudeFirst, Clip, ThrustFirst};
    let r = Preset::Crazyflie.vehicle().rotors;
    let t_max = r.thrust_max();
    assert!((t_max - 0.14375).abs() < 1e-15);
    let c = r.positions[0][0];
    let kappa = r.k_torque / r.k_thrust;

    // (a) Pure collective over the limit: 0.60 N, every rotor asked 0.15 N. All three give
    // the collective limit 4 T_max and no torque.
    let w = Vector4::new(0.60, 0.0, 0.0, 0.0);
    for p in SaturationPolicy::ALL {
        close(
            delivered(&r, w, p),
            Vector4::new(4.0 * t_max, 0.0, 0.0, 0.0),
            "(a)",
        );
    }

    // (b) 0.60 N plus a roll torque of 1e-3 N m: δ = τ_x/(4c) = 8.22e-3 N up on the left
    // rotors (1, 4), down on the right (2, 3).
    let tx = 1e-3;
    let delta = tx / (4.0 * c);
    let w = Vector4::new(0.60, tx, 0.0, 0.0);
    // clip: left at T_max, right at 0.15 − δ (inside the box).
    let right = 0.15 - delta;
    assert!(right < t_max);
    close(
        delivered(&r, w, Clip),
        Vector4::new(
            2.0 * t_max + 2.0 * right,
            2.0 * c * (t_max - right),
            0.0,
            0.0,
        ),
        "(b) clip",
    );
    // thrust-first: the collective limit leaves no room: no roll at all.
    close(
        delivered(&r, w, ThrustFirst),
        Vector4::new(4.0 * t_max, 0.0, 0.0, 0.0),
        "(b) thrust-first",
    );
    // attitude-first: the whole roll torque, the collective lowered to 4 (T_max − δ).
    close(
        delivered(&r, w, AttitudeFirst),
        Vector4::new(4.0 * (t_max - delta), tx, 0.0, 0.0),
        "(b) attitude-first",
    );
    assert!((4.0 * (t_max - delta) - 0.542_112).abs() < 1e-6);

    // (c) A roll torque no collective can give: 0.3 N with τ_x = 0.01 N m (δ = 0.0822 N, more
    // than T_max/2).
    let tx = 0.01;
    let delta = tx / (4.0 * c);
    assert!(2.0 * delta > t_max);
    let w = Vector4::new(0.3, tx, 0.0, 0.0);
    // attitude-first: the spread 2 s δ fills the box, the collective at its middle, 2 T_max.
    let s_af = t_max / (2.0 * delta);
    close(
        delivered(&r, w, AttitudeFirst),
        Vector4::new(2.0 * t_max, s_af * tx, 0.0, 0.0),
        "(c) attitude-first",
    );
    // thrust-first: the collective kept at 0.3 N (0.075 N a rotor); roll scaled to the
    // nearer bound, min(T_max − 0.075, 0.075)/δ.
    let s_tf = (t_max - 0.075f64).min(0.075) / delta;
    assert!(s_tf < s_af);
    close(
        delivered(&r, w, ThrustFirst),
        Vector4::new(0.3, s_tf * tx, 0.0, 0.0),
        "(c) thrust-first",
    );
    // clip: left 0.075 + δ > T_max → T_max, right 0.075 − δ < 0 → 0.
    close(
        delivered(&r, w, Clip),
        Vector4::new(2.0 * t_max, 2.0 * c * t_max, 0.0, 0.0),
        "(c) clip",
    );

    // (d) Yaw only, at hover: ε = τ_z/(4κ) = 0.1 N on rotors 1, 3 and −0.1 N on 2, 4.
    let u = Preset::Crazyflie.vehicle().weight();
    let tz = 0.4 * kappa;
    let w = Vector4::new(u, 0.0, 0.0, tz);
    let s_yaw = (t_max - u / 4.0).min(u / 4.0) / 0.1;
    assert!(s_yaw > 0.0 && s_yaw < 1.0);
    for p in [AttitudeFirst, ThrustFirst] {
        close(
            delivered(&r, w, p),
            Vector4::new(u, 0.0, 0.0, s_yaw * tz),
            "(d) yaw",
        );
    }
    close(
        delivered(&r, w, Clip),
        Vector4::new(2.0 * t_max, 0.0, 0.0, 2.0 * kappa * t_max),
        "(d) clip",
    );

    // (e) Roll near the collective limit plus yaw: attitude-first keeps the roll and lowers
    // the collective; the left rotors then sit at T_max, so positive yaw (which raises
    // rotor 1) has no room at all.
    let tx = 1e-3;
    let delta = tx / (4.0 * c);
    let w = Vector4::new(0.56, tx, 0.0, 1e-5);
    close(
        delivered(&r, w, AttitudeFirst),
        Vector4::new(4.0 * (t_max - delta), tx, 0.0, 0.0),
        "(e) attitude-first",
    );

    // (f) Inside the box: every policy delivers the request.
    let w = Vector4::new(0.35, 2e-4, -3e-4, 1e-5);
    for p in SaturationPolicy::ALL {
        let a = Allocator::new(&r).unwrap().allocate_body(&w, p).unwrap();
        assert!(!a.limited, "{p:?}");
        close(a.achieved, w, "(f)");
    }
}

/// The names in scenario files, and the refusal of the former `prioritized`.
#[test]
fn saturation_policy_names() {
    for p in SaturationPolicy::ALL {
        assert_eq!(p.name().parse::<SaturationPolicy>(), Ok(p));
    }
    assert_eq!(SaturationPolicy::default(), SaturationPolicy::AttitudeFirst);
    let err = "prioritized".parse::<SaturationPolicy>().unwrap_err();
    for needle in ["meaning changed", "thrust-first", "attitude-first", "clip"] {
        assert!(err.contains(needle), "{err}");
    }
    assert!("bogus".parse::<SaturationPolicy>().is_err());
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(2000))]

    /// Random requests on the three presets' X layouts: every policy stays in the box and
    /// delivers a feasible request exactly; attitude-first never gives less roll/pitch than
    /// thrust-first; when some collective makes roll/pitch fit (on the X layout: the spread
    /// `max d − min d` of the roll/pitch thrusts is at most `T_max − T_min`) they are
    /// delivered in full, else scaled to fill the box; the collective is the nearest to the
    /// request that leaves some yaw fraction; yaw is the largest fraction that fits given the
    /// rest.
    #[test]
    fn attitude_first_properties(
        preset in 0usize..3,
        u_rel in -0.5f64..2.5,
        tau in proptest::collection::vec(-1.0f64..1.0, 3),
        tau_scale in prop_oneof![Just(0.01), Just(0.3), Just(3.0)],
    ) {
        let preset = [Preset::Paper, Preset::Crazyflie, Preset::Hummingbird][preset];
        let r = preset.vehicle().rotors;
        let alloc = Allocator::new(&r).unwrap();
        let (t_min, t_max) = (r.thrust_min(), r.thrust_max());
        let c = r.positions[0][0];
        let kappa = r.k_torque / r.k_thrust;
        // Torques scaled to the rotors' authority: c T_max for roll/pitch, κ T_max for yaw.
        let w = Vector4::new(
            u_rel * 4.0 * t_max,
            tau[0] * tau_scale * c * t_max,
            tau[1] * tau_scale * c * t_max,
            tau[2] * tau_scale * kappa * t_max,
        );
        let tol = 1e-9 * t_max;
        let split = x_split(&r, &w);
        let un: [f64; 4] = std::array::from_fn(|i| w[0] / 4.0 + split.d[i] + split.e[i]);
        let inside = |t: &[f64; 4], slack: f64| t.iter().all(|&x| x >= t_min - slack && x <= t_max + slack);
        let mut rp = [0.0; 3];
        for (k, p) in SaturationPolicy::ALL.into_iter().enumerate() {
            let a = alloc.allocate_body(&w, p).unwrap();
            prop_assert!(a.thrusts.iter().all(|&t| t >= t_min && t <= t_max), "{p:?}: {:?}", a.thrusts);
            let t: [f64; 4] = std::array::from_fn(|i| a.thrusts[i]);
            let got = x_wrench(&r, &t);
            prop_assert!((got - a.achieved).amax() < tol);
            if inside(&un, 0.0) {
                prop_assert!((got - w).amax() < tol, "{p:?}: feasible {w:?} delivered as {got:?}");
            }
            // The roll/pitch fraction delivered (direction kept for the priority policies).
            let big = if w[1].abs() >= w[2].abs() { 1 } else { 2 };
            rp[k] = if w[big] == 0.0 { 1.0 } else { got[big] / w[big] };
        }
        let af = alloc.allocate_body(&w, SaturationPolicy::AttitudeFirst).unwrap();
        let got = af.achieved;
        prop_assert!(rp[0] >= rp[1] - 1e-9, "attitude-first {} < thrust-first {}", rp[0], rp[1]);
        let d_max = split.d.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        let d_min = split.d.iter().copied().fold(f64::INFINITY, f64::min);
        let s = if d_max - d_min <= t_max - t_min {
            1.0
        } else {
            (t_max - t_min) / (d_max - d_min)
        };
        let abs_tol = 1e-9 * (c + kappa + 1.0) * t_max;
        prop_assert!((got[1] - s * w[1]).abs() < abs_tol && (got[2] - s * w[2]).abs() < abs_tol,
            "roll/pitch {:?} vs s = {s} of {:?}", got, w);
        // The yaw fractions in [0, 1] that fit at collective u (roll/pitch at s): the
        // intersection of each rotor's interval, by hand.
        let yaw_interval = |u: f64, slack: f64| {
            let (mut lo, mut hi) = (0.0f64, 1.0f64);
            for i in 0..4 {
                let base = u / 4.0 + s * split.d[i];
                let (a, b) = (t_min - slack - base, t_max + slack - base);
                let e = split.e[i];
                if e > 0.0 {
                    lo = lo.max(a / e);
                    hi = hi.min(b / e);
                } else if e < 0.0 {
                    lo = lo.max(b / e);
                    hi = hi.min(a / e);
                } else if !(a <= 0.0 && 0.0 <= b) {
                    return None;
                }
            }
            (lo <= hi).then_some((lo, hi))
        };
        // The collective: some yaw fraction fits, and none does a little nearer the request.
        let u_c = got[0];
        prop_assert!(yaw_interval(u_c, 1e-9 * t_max).is_some(), "collective {u_c} leaves no yaw fraction");
        let step = 1e-6 * t_max;
        if (w[0] - u_c).abs() > step {
            let nearer = u_c + step * (w[0] - u_c).signum();
            prop_assert!(yaw_interval(nearer, 0.0).is_none(), "collective {u_c} is not the nearest to {}", w[0]);
        }
        // Yaw: same sign, fraction in [0, 1], the largest that fits given the rest.
        let s_yaw = if w[3] == 0.0 { 1.0 } else { (got[3] / w[3]).clamp(0.0, 1.0) };
        prop_assert!(got[3] * w[3].signum() >= -abs_tol && got[3].abs() <= w[3].abs() + abs_tol,
            "yaw {} of {}", got[3], w[3]);
        let e_max = split.e.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        if s_yaw < 1.0 - 1e-6 && e_max > 0.0 {
            // A larger fraction that moves some thrust by 1e-9 T_max leaves the box.
            let more = s_yaw + (1e-9 * t_max / e_max).max(1e-6);
            let t: [f64; 4] = std::array::from_fn(|i| u_c / 4.0 + s * split.d[i] + more * split.e[i]);
            prop_assert!(!inside(&t, 0.0), "yaw fraction {s_yaw} is not the largest");
        }
        prop_assert_eq!(af.limited, !inside(&un, 1e-12 * t_max));
    }
}
