//! Trajectories, the flat feed-forward and the step/path metrics against independent
//! references: interpolation and continuity conditions, first-order optimality, a hand-derived
//! optimum, finite differences, open-loop flight of the design model, closed-form second-order
//! step responses and hand-computed distances.

use nalgebra::{DMatrix, DVector, Vector3};
use quadctl::control::flat::{FlatError, RefSample, flat_reference};
use quadctl::metrics::step::{
    self as step_metrics, Polyline, RmsPeak, Signal, Step, StepMetricsConfig, path_deviation,
    point_segment_distance,
};
use quadctl::model::{Params, Quadrotor, State, ThrustModel};
use quadctl::sim::integrate::rk4_step;
use quadctl::sim::trajectory::{
    Circle, Lemniscate, MinDerivative, Order, PathParams, ReferenceKindConfig, Trajectory,
    Waypoint, YawMode,
};
use std::f64::consts::PI;

/// A small deterministic generator (xorshift64*), uniform in [0, 1).
struct XorShift(u64);

impl XorShift {
    fn next(&mut self) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        (self.0.wrapping_mul(0x2545_F491_4F6C_DD1D) >> 11) as f64 / (1u64 << 53) as f64
    }
    fn uniform(&mut self, a: f64, b: f64) -> f64 {
        a + (b - a) * self.next()
    }
}

fn random_waypoints(seed: u64, n: usize, spacing: (f64, f64)) -> Vec<Waypoint> {
    let mut rng = XorShift(seed);
    let mut t = rng.uniform(0.0, 2.0);
    (0..n)
        .map(|_| {
            let w = Waypoint {
                t,
                pos: Vector3::new(
                    rng.uniform(-50.0, 50.0),
                    rng.uniform(-50.0, 50.0),
                    rng.uniform(0.0, 30.0),
                ),
                yaw: rng.uniform(-3.0, 3.0),
            };
            t += rng.uniform(spacing.0, spacing.1);
            w
        })
        .collect()
}

fn waypoint_axis(w: &Waypoint, axis: usize) -> f64 {
    if axis < 3 { w.pos[axis] } else { w.yaw }
}

fn orders() -> [Order; 2] {
    [Order::Snap, Order::Jerk]
}

#[test]
fn min_derivative_passes_50_waypoints_at_their_times() {
    // 50 waypoints as asked, and 2000 to exercise the banded solve at scale.
    for (order, n) in orders().into_iter().flat_map(|o| [(o, 50), (o, 2000)]) {
        let wps = random_waypoints(0x5eed_0001 + n as u64, n, (0.5, 20.0));
        let traj = MinDerivative::new(order, &wps).unwrap();
        assert_eq!(traj.segments(), n - 1);
        let mut worst: f64 = 0.0;
        for (i, w) in wps.iter().enumerate() {
            let s = traj.sample(w.t);
            worst = worst.max((s.pos - w.pos).amax()).max((s.yaw - w.yaw).abs());
            // The left limit: the previous segment's polynomial at its end.
            if i > 0 {
                let dt = w.t - wps[i - 1].t;
                for axis in 0..4 {
                    let left = traj.segment_derivative(i - 1, axis, 0, dt).unwrap();
                    worst = worst.max((left - waypoint_axis(w, axis)).abs());
                }
            }
        }
        assert!(
            worst < 1e-9,
            "{order:?} {n}: worst waypoint miss {worst:e} m"
        );
    }
}

#[test]
fn sampling_with_the_cursor_matches_direct_evaluation_in_any_order() {
    let wps = random_waypoints(7, 20, (0.5, 5.0));
    let traj = MinDerivative::min_snap(&wps).unwrap();
    let mut rng = XorShift(99);
    let (t0, t1) = (wps[0].t, wps[19].t);
    let mut times: Vec<f64> = (0..400).map(|_| rng.uniform(t0, t1)).collect();
    let mut sorted = times.clone();
    sorted.sort_by(f64::total_cmp);
    times.extend(sorted);
    for t in times {
        let seg = wps
            .windows(2)
            .position(|w| w[0].t <= t && t < w[1].t)
            .unwrap();
        let s = traj.sample(t);
        let local = t - wps[seg].t;
        for (axis, v) in [s.pos[0], s.pos[1], s.pos[2], s.yaw].iter().enumerate() {
            let d = traj.segment_derivative(seg, axis, 0, local).unwrap();
            assert!((v - d).abs() <= 1e-12 * (1.0 + d.abs()), "t = {t}");
        }
        let jerk = traj.segment_derivative(seg, 1, 3, local).unwrap();
        assert!((s.jerk[1] - jerk).abs() <= 1e-12 * (1.0 + jerk.abs()));
    }
}

#[test]
fn min_derivative_is_continuous_up_to_2r_minus_2_at_interior_waypoints() {
    for order in orders() {
        let r = order.r();
        let wps = random_waypoints(0x5eed_0002, 50, (0.5, 20.0));
        let traj = MinDerivative::new(order, &wps).unwrap();
        let mut first_discontinuous_jump: f64 = 0.0;
        for k in 0..=(2 * r - 1) {
            for axis in 0..4 {
                // Scale: the largest magnitude of this derivative at the knots.
                let mut scale: f64 = 0.0;
                let mut jumps = Vec::new();
                for i in 1..wps.len() - 1 {
                    let dt = wps[i].t - wps[i - 1].t;
                    let left = traj.segment_derivative(i - 1, axis, k, dt).unwrap();
                    let right = traj.segment_derivative(i, axis, k, 0.0).unwrap();
                    scale = scale.max(left.abs()).max(right.abs());
                    jumps.push((left - right).abs());
                }
                assert_eq!(jumps.len(), 48);
                let worst = jumps.iter().cloned().fold(0.0, f64::max);
                if k <= 2 * r - 2 {
                    assert!(
                        worst <= 1e-8 * scale,
                        "{order:?} axis {axis} derivative {k}: jump {worst:e} (scale {scale:e})"
                    );
                } else {
                    first_discontinuous_jump = first_discontinuous_jump.max(worst / scale);
                }
            }
        }
        // The (2r − 1)-th derivative is generically discontinuous: the check discriminates.
        assert!(first_discontinuous_jump > 1e-3, "{order:?}");
    }
}

#[test]
fn min_derivative_is_at_rest_at_the_ends_and_holds_outside() {
    for order in orders() {
        let r = order.r();
        let wps = random_waypoints(0x5eed_0003, 12, (0.5, 20.0));
        let traj = MinDerivative::new(order, &wps).unwrap();
        let n = wps.len() - 1;
        let dt_last = wps[n].t - wps[n - 1].t;
        for axis in 0..4 {
            for k in 1..r {
                let start = traj.segment_derivative(0, axis, k, 0.0).unwrap();
                let end = traj.segment_derivative(n - 1, axis, k, dt_last).unwrap();
                assert!(
                    start.abs() < 1e-9,
                    "{order:?} axis {axis} d{k} start {start}"
                );
                assert!(end.abs() < 1e-9, "{order:?} axis {axis} d{k} end {end}");
            }
            // The r-th derivative is not forced to zero (the trajectory does move).
            let dr = traj.segment_derivative(0, axis, r, 0.0).unwrap();
            assert!(dr.abs() > 1e-9, "{order:?} axis {axis}");
        }
        for (t, w) in [(wps[0].t - 3.0, &wps[0]), (wps[n].t + 3.0, &wps[n])] {
            let s = traj.sample(t);
            assert_eq!(s, RefSample::at_rest(w.pos, w.yaw));
        }
    }
}

/// Gauss-Legendre, 5 points, on [-1, 1] (exact for degree <= 9).
const GL5: [(f64, f64); 5] = [
    (-0.906_179_845_938_664, 0.236_926_885_056_189_1),
    (-0.538_469_310_105_683_1, 0.478_628_670_499_366_5),
    (0.0, 0.568_888_888_888_888_9),
    (0.538_469_310_105_683_1, 0.478_628_670_499_366_5),
    (0.906_179_845_938_664, 0.236_926_885_056_189_1),
];

/// A piecewise polynomial of degree 2r − 1 (monomials in local time `s`) with given
/// derivatives `0 … r−1` at each knot: the Hermite interpolant, built independently of the
/// library.
fn hermite_pieces(knots: &[f64], derivs: &[Vec<f64>], r: usize) -> Vec<DVector<f64>> {
    let n = 2 * r;
    let fall = |j: usize, k: usize| -> f64 { ((j + 1 - k)..=j).map(|v| v as f64).product() };
    knots
        .windows(2)
        .enumerate()
        .map(|(i, w)| {
            let t = w[1] - w[0];
            let a = DMatrix::from_fn(n, n, |row, j| {
                let (k, s) = if row < r { (row, 0.0) } else { (row - r, t) };
                if j < k {
                    0.0
                } else {
                    fall(j, k) * s.powi((j - k) as i32)
                }
            });
            let b = DVector::from_fn(n, |row, _| {
                if row < r {
                    derivs[i][row]
                } else {
                    derivs[i + 1][row - r]
                }
            });
            a.lu().solve(&b).unwrap()
        })
        .collect()
}

fn poly_deriv(c: &DVector<f64>, k: usize, s: f64) -> f64 {
    let fall = |j: usize| -> f64 { ((j + 1 - k)..=j).map(|v| v as f64).product() };
    (k..c.len())
        .map(|j| c[j] * fall(j) * s.powi((j - k) as i32))
        .sum()
}

#[test]
fn min_derivative_cost_is_not_lowered_by_admissible_perturbations() {
    for order in orders() {
        let r = order.r();
        let wps = random_waypoints(0x5eed_0004, 7, (0.5, 3.0));
        let knots: Vec<f64> = wps.iter().map(|w| w.t).collect();
        let traj = MinDerivative::new(order, &wps).unwrap();
        let axis = 0;
        // ∫ (p⁽ʳ⁾ + ε δ⁽ʳ⁾)² by quadrature, p⁽ʳ⁾ from the trajectory's samples.
        let rth = |s: &RefSample| if r == 4 { s.snap[axis] } else { s.jerk[axis] };
        let cost = |delta: &[DVector<f64>], eps: f64| -> f64 {
            let mut sum = 0.0;
            for (i, w) in knots.windows(2).enumerate() {
                let h = 0.5 * (w[1] - w[0]);
                for (x, wt) in GL5 {
                    let s = h * (1.0 + x);
                    let v = rth(&traj.sample(w[0] + s)) + eps * poly_deriv(&delta[i], r, s);
                    sum += wt * h * v * v;
                }
            }
            sum
        };
        let zero: Vec<DVector<f64>> = (0..knots.len() - 1)
            .map(|_| DVector::zeros(2 * r))
            .collect();
        let j0 = cost(&zero, 0.0);
        // The quadrature cost is the closed-form one.
        let closed = traj.cost()[axis];
        assert!((j0 - closed).abs() < 1e-9 * closed, "{j0} vs {closed}");
        let mut rng = XorShift(0xabc + r as u64);
        for trial in 0..20 {
            // δ: zero at every knot, zero derivatives at the ends, random free derivatives at
            // interior knots, C^(r−1) across them.
            let derivs: Vec<Vec<f64>> = (0..knots.len())
                .map(|i| {
                    (0..r)
                        .map(|k| {
                            if k == 0 || i == 0 || i == knots.len() - 1 {
                                0.0
                            } else {
                                rng.uniform(-1.0, 1.0) * 10f64.powi(-(k as i32))
                            }
                        })
                        .collect()
                })
                .collect();
            let delta = hermite_pieces(&knots, &derivs, r);
            let quad = cost(&delta, 1.0) - 2.0 * cost(&zero, 0.0) + cost(&delta, -1.0);
            let lin = 0.5 * (cost(&delta, 1.0) - cost(&delta, -1.0));
            assert!(quad > 0.0);
            // |⟨p, δ⟩| / (‖p‖ ‖δ‖): zero at the optimum.
            let cosine = lin / (2.0 * j0 * (0.5 * quad)).sqrt();
            assert!(
                cosine.abs() < 1e-6,
                "{order:?} trial {trial}: cosine {cosine:e}"
            );
            for eps in [1e-3, -1e-3, 0.1, -0.1, 1.0, -1.0] {
                let j = cost(&delta, eps);
                assert!(j >= j0 * (1.0 - 1e-12), "{order:?}: eps {eps}: {j} < {j0}");
            }
        }
    }
}

#[test]
fn two_symmetric_segments_match_the_hand_derived_optimum() {
    // Waypoints 0, h, 0 at t0, t0 + T, t0 + 2T: by symmetry the optimum is even about the
    // middle, so p' = p''' = 0 there; minimizing the cost over the free p''(middle) = A gives,
    // with s = (t − t0)/T on the first segment (and s = (t0 + 2T − t)/T on the second):
    //   min snap: p = h (14 s⁴ − 126/5 s⁵ + 77/5 s⁶ − 16/5 s⁷), A = −42/5 h/T²
    //   min jerk: p = h (20/3 s³ − 25/3 s⁴ + 8/3 s⁵),         A = −20/3 h/T²
    let (t0, t) = (1.3, 1.7);
    let (hx, hpsi, z) = (2.5, -0.8, 3.0);
    let wps = [
        Waypoint {
            t: t0,
            pos: Vector3::new(0.0, 0.0, z),
            yaw: 0.0,
        },
        Waypoint {
            t: t0 + t,
            pos: Vector3::new(hx, 0.0, z),
            yaw: hpsi,
        },
        Waypoint {
            t: t0 + 2.0 * t,
            pos: Vector3::new(0.0, 0.0, z),
            yaw: 0.0,
        },
    ];
    let snap = DVector::from_vec(vec![
        0.0,
        0.0,
        0.0,
        0.0,
        14.0,
        -126.0 / 5.0,
        77.0 / 5.0,
        -16.0 / 5.0,
    ]);
    let jerk = DVector::from_vec(vec![0.0, 0.0, 0.0, 20.0 / 3.0, -25.0 / 3.0, 8.0 / 3.0]);
    for (order, p) in [(Order::Snap, snap), (Order::Jerk, jerk)] {
        let traj = MinDerivative::new(order, &wps).unwrap();
        // (At t0 + 2T itself the trajectory holds at rest: the snap jumps there.)
        for k in 0..40 {
            let tt = t0 + 2.0 * t * k as f64 / 40.0;
            let (s, sign) = if tt <= t0 + t {
                ((tt - t0) / t, 1.0f64)
            } else {
                ((t0 + 2.0 * t - tt) / t, -1.0f64)
            };
            let sm = traj.sample(tt);
            let d = |n: usize| poly_deriv(&p, n, s) * sign.powi(n as i32) / t.powi(n as i32);
            let got = [sm.pos[0], sm.vel[0], sm.acc[0], sm.jerk[0], sm.snap[0]];
            for (n, g) in got.iter().enumerate() {
                let want = hx * d(n);
                assert!(
                    (g - want).abs() < 1e-10 * (1.0 + want.abs()),
                    "{order:?} t {tt} d{n}: {g} vs {want}"
                );
            }
            let got_psi = [sm.yaw, sm.yaw_rate, sm.yaw_acc];
            for (n, g) in got_psi.iter().enumerate() {
                let want = hpsi * d(n);
                assert!(
                    (g - want).abs() < 1e-10 * (1.0 + want.abs()),
                    "{order:?} psi d{n}"
                );
            }
            assert!((sm.pos[1]).abs() < 1e-12 && (sm.pos[2] - z).abs() < 1e-12);
        }
        let a_mid = traj.sample(t0 + t).acc[0];
        let a_want = hx / (t * t)
            * if order == Order::Snap {
                -42.0 / 5.0
            } else {
                -20.0 / 3.0
            };
        assert!((a_mid - a_want).abs() < 1e-10 * a_want.abs());
    }
}

#[test]
fn one_segment_is_the_classical_rest_to_rest_polynomial() {
    // Rest to rest over one segment: min jerk 10 s³ − 15 s⁴ + 6 s⁵ (Flash and Hogan),
    // min snap 35 s⁴ − 84 s⁵ + 70 s⁶ − 20 s⁷.
    let (t0, t, a, b) = (
        0.5,
        3.2,
        Vector3::new(1.0, -2.0, 0.5),
        Vector3::new(4.0, 3.0, 2.5),
    );
    let wps = [
        Waypoint {
            t: t0,
            pos: a,
            yaw: 0.3,
        },
        Waypoint {
            t: t0 + t,
            pos: b,
            yaw: -1.2,
        },
    ];
    let jerk = DVector::from_vec(vec![0.0, 0.0, 0.0, 10.0, -15.0, 6.0]);
    let snap = DVector::from_vec(vec![0.0, 0.0, 0.0, 0.0, 35.0, -84.0, 70.0, -20.0]);
    for (order, p) in [(Order::Jerk, jerk), (Order::Snap, snap)] {
        let traj = MinDerivative::new(order, &wps).unwrap();
        for k in 0..50 {
            let s = k as f64 / 50.0;
            let sm = traj.sample(t0 + s * t);
            let want = a + (b - a) * poly_deriv(&p, 0, s);
            assert!((sm.pos - want).amax() < 1e-12, "{order:?} s {s}");
            let want_acc = (b - a) * (poly_deriv(&p, 2, s) / (t * t));
            assert!((sm.acc - want_acc).amax() < 1e-12, "{order:?} s {s}");
            let want_yaw = 0.3 + (-1.5) * poly_deriv(&p, 0, s);
            assert!((sm.yaw - want_yaw).abs() < 1e-12);
        }
    }
}

#[test]
fn min_derivative_rejects_bad_waypoints() {
    let w = |t: f64| Waypoint {
        t,
        pos: Vector3::zeros(),
        yaw: 0.0,
    };
    assert!(MinDerivative::min_snap(&[w(0.0)]).is_err());
    assert!(MinDerivative::min_snap(&[w(0.0), w(0.0)]).is_err());
    assert!(MinDerivative::min_jerk(&[w(0.0), w(f64::NAN)]).is_err());
    assert!(MinDerivative::min_jerk(&[w(1.0), w(0.5)]).is_err());
    assert!(MinDerivative::min_jerk(&[w(0.0), w(0.5)]).is_ok());
}

fn path(radius: f64, ramp: f64, yaw: YawMode) -> PathParams {
    PathParams {
        center: [1.5, -2.0],
        radius,
        period: 20.0,
        phase: 0.4,
        altitude: 2.0,
        ramp_time: ramp,
        yaw,
    }
}

fn shapes() -> Vec<(&'static str, Box<dyn Trajectory>)> {
    let mut out: Vec<(&'static str, Box<dyn Trajectory>)> = Vec::new();
    for ramp in [0.0, 6.0] {
        for yaw in [YawMode::Fixed, YawMode::AlongPath] {
            out.push((
                "circle",
                Box::new(Circle::new(path(5.0, ramp, yaw)).unwrap()),
            ));
            out.push((
                "lemniscate",
                Box::new(Lemniscate::new(path(5.0, ramp, yaw)).unwrap()),
            ));
        }
    }
    out
}

#[test]
fn circle_and_lemniscate_derivatives_are_finite_differences_of_the_position() {
    let h = 1e-4;
    let all = shapes();
    assert_eq!(all.len(), 8);
    for (name, traj) in &all {
        let mut checked = 0;
        for k in 0..200 {
            let t = -1.0 + 0.1234567 * k as f64;
            let s = traj.sample(t);
            let (sp, sm) = (traj.sample(t + h), traj.sample(t - h));
            let fd = |a: Vector3<f64>, b: Vector3<f64>| (a - b) / (2.0 * h);
            let pairs = [
                (s.vel, fd(sp.pos, sm.pos)),
                (s.acc, fd(sp.vel, sm.vel)),
                (s.jerk, fd(sp.acc, sm.acc)),
                (s.snap, fd(sp.jerk, sm.jerk)),
            ];
            for (n, (an, num)) in pairs.iter().enumerate() {
                assert!(
                    (an - num).amax() < 1e-7,
                    "{name} t {t} d{}: {an} vs {num}",
                    n + 1
                );
            }
            let yr = (sp.yaw - sm.yaw) / (2.0 * h);
            let ya = (sp.yaw_rate - sm.yaw_rate) / (2.0 * h);
            assert!(
                (s.yaw_rate - yr).abs() < 1e-7,
                "{name} t {t}: yaw rate {} vs {yr}",
                s.yaw_rate
            );
            assert!(
                (s.yaw_acc - ya).abs() < 1e-7,
                "{name} t {t}: yaw acc {} vs {ya}",
                s.yaw_acc
            );
            checked += 1;
        }
        assert_eq!(checked, 200);
    }
}

#[test]
fn circle_and_lemniscate_have_their_shape_period_and_heading() {
    for ramp in [0.0, 6.0] {
        let p = path(5.0, ramp, YawMode::AlongPath);
        let circle = Circle::new(p).unwrap();
        let lem = Lemniscate::new(p).unwrap();
        for k in 0..500 {
            let t = 0.071 * k as f64;
            let (c, l) = (circle.sample(t), lem.sample(t));
            let dc = c.pos - Vector3::new(1.5, -2.0, 2.0);
            assert!((dc.norm() - 5.0).abs() < 1e-12);
            // Gerono: x⁴ = a² (x² − y²).
            let (x, y) = (l.pos[0] - 1.5, l.pos[1] + 2.0);
            assert!((x.powi(4) - 25.0 * (x * x - y * y)).abs() < 1e-9);
            assert_eq!(c.pos[2], 2.0);
            // After the ramp: periodic, and the yaw is the velocity's heading.
            if t >= ramp {
                for s in [&c, &l] {
                    let heading = s.vel[1].atan2(s.vel[0]);
                    let diff = (s.yaw - heading).rem_euclid(2.0 * PI);
                    assert!(diff.min(2.0 * PI - diff) < 1e-9, "t {t}");
                }
                let (c2, l2) = (circle.sample(t + 20.0), lem.sample(t + 20.0));
                assert!((c2.pos - c.pos).amax() < 1e-9 && (l2.pos - l.pos).amax() < 1e-9);
                assert!((c2.vel - c.vel).amax() < 1e-9 && (l2.vel - l.vel).amax() < 1e-9);
                // Speed at full rate: r ω on the circle.
                assert!((c.vel.norm() - 5.0 * 2.0 * PI / 20.0).abs() < 1e-12);
            }
        }
        // The yaw has no 2π jumps over a lap.
        let mut prev = lem.sample(0.0).yaw;
        for k in 1..=4000 {
            let y = lem.sample(0.01 * k as f64).yaw;
            assert!((y - prev).abs() < 0.05, "yaw jump at {}", 0.01 * k as f64);
            prev = y;
        }
        if ramp > 0.0 {
            // At rest at the start, at the phase's point.
            let s = circle.sample(0.0);
            assert_eq!(s.vel, Vector3::zeros());
            assert!(
                (s.pos - Vector3::new(1.5 + 5.0 * 0.4f64.cos(), -2.0 + 5.0 * 0.4f64.sin(), 2.0))
                    .amax()
                    < 1e-12
            );
            assert_eq!(circle.sample(-1.0), s);
        }
    }
}

fn models() -> [Quadrotor; 2] {
    [ThrustModel::Paper, ThrustModel::RigidBody]
        .map(|tm| Quadrotor::new(Params::PAPER, tm).unwrap())
}

/// Flies `traj` open loop with the flat input evaluated at every RK4 stage time; returns the
/// worst position error over `[0, t_end]`.
fn fly_open_loop(model: &Quadrotor, traj: &dyn Trajectory, t_end: f64, dt: f64) -> f64 {
    let mut x: State = flat_reference(model, &traj.sample(0.0)).unwrap().state;
    let steps = (t_end / dt).round() as usize;
    let mut worst: f64 = 0.0;
    for k in 0..steps {
        let t = k as f64 * dt;
        x = rk4_step(
            |s, y| {
                let ff = flat_reference(model, &traj.sample(s)).unwrap();
                model.state_derivative(y, &ff.input, &Vector3::zeros())
            },
            t,
            &x,
            dt,
        )
        .unwrap();
        let want = traj.sample((k + 1) as f64 * dt).pos;
        worst = worst.max((Vector3::new(x[0], x[1], x[2]) - want).norm());
    }
    worst
}

#[test]
fn flat_feed_forward_flies_the_circle_open_loop_for_both_thrust_models() {
    for model in models() {
        for yaw in [YawMode::Fixed, YawMode::AlongPath] {
            for ramp in [0.0, 5.0] {
                let circle = Circle::new(PathParams {
                    center: [0.0, 0.0],
                    radius: 5.0,
                    period: 20.0,
                    phase: 0.0,
                    altitude: 2.0,
                    ramp_time: ramp,
                    yaw,
                })
                .unwrap();
                // The ramp's higher derivatives cost RK4 accuracy: halve the step there.
                let dt = if ramp > 0.0 { 0.005 } else { 0.01 };
                let err = fly_open_loop(&model, &circle, 20.0 + ramp, dt);
                assert!(
                    err < 1e-6,
                    "{:?} {yaw:?} ramp {ramp}: {err:e} m",
                    model.thrust_model
                );
            }
        }
    }
}

#[test]
fn flat_feed_forward_flies_a_min_snap_and_a_lemniscate_open_loop() {
    let wps = [
        Waypoint {
            t: 0.0,
            pos: Vector3::new(0.0, 0.0, 1.0),
            yaw: 0.0,
        },
        Waypoint {
            t: 4.0,
            pos: Vector3::new(3.0, 1.0, 2.0),
            yaw: 0.7,
        },
        Waypoint {
            t: 7.0,
            pos: Vector3::new(2.0, 4.0, 1.5),
            yaw: -0.4,
        },
        Waypoint {
            t: 12.0,
            pos: Vector3::new(-1.0, 0.0, 1.0),
            yaw: 0.2,
        },
    ];
    let ms = MinDerivative::min_snap(&wps).unwrap();
    let lem = Lemniscate::new(path(4.0, 3.0, YawMode::AlongPath)).unwrap();
    for model in models() {
        let e1 = fly_open_loop(&model, &ms, 12.0, 0.01);
        let e2 = fly_open_loop(&model, &lem, 23.0, 0.005);
        assert!(
            e1 < 1e-6 && e2 < 1e-6,
            "{:?}: {e1:e} {e2:e}",
            model.thrust_model
        );
    }
}

#[test]
fn flat_reference_is_consistent_with_the_model_at_random_samples() {
    let mut rng = XorShift(42);
    for model in models() {
        for _ in 0..200 {
            let v = |rng: &mut XorShift, a: f64| {
                Vector3::new(rng.uniform(-a, a), rng.uniform(-a, a), rng.uniform(-a, a))
            };
            let r = RefSample {
                pos: v(&mut rng, 5.0),
                vel: v(&mut rng, 3.0),
                acc: v(&mut rng, 4.0),
                jerk: v(&mut rng, 5.0),
                snap: v(&mut rng, 10.0),
                yaw: rng.uniform(-3.0, 3.0),
                yaw_rate: rng.uniform(-1.0, 1.0),
                yaw_acc: rng.uniform(-1.0, 1.0),
            };
            let ff = flat_reference(&model, &r).unwrap();
            let qdd = model.qdd(&ff.state, &ff.input, &Vector3::zeros()).unwrap();
            for i in 0..3 {
                assert!((qdd[i] - r.acc[i]).abs() < 1e-10);
                assert!((qdd[3 + i] - ff.eta_acc[i]).abs() < 1e-8);
                assert_eq!(ff.state[i], r.pos[i]);
                assert_eq!(ff.state[6 + i], r.vel[i]);
            }
            assert_eq!(ff.state[3], r.yaw);
            assert_eq!(ff.state[9], r.yaw_rate);
            assert!(ff.input[0] > 0.0);
            // θ̇, φ̇ against central differences along the sample's own Taylor expansion.
            let h = 1e-5;
            let shift = |s: f64| RefSample {
                acc: r.acc + r.jerk * s + r.snap * (0.5 * s * s),
                jerk: r.jerk + r.snap * s,
                yaw: r.yaw + r.yaw_rate * s + 0.5 * r.yaw_acc * s * s,
                yaw_rate: r.yaw_rate + r.yaw_acc * s,
                ..r
            };
            let (p, m) = (
                flat_reference(&model, &shift(h)).unwrap(),
                flat_reference(&model, &shift(-h)).unwrap(),
            );
            for i in 4..6 {
                let fd = (p.state[i] - m.state[i]) / (2.0 * h);
                assert!(
                    (ff.state[6 + i] - fd).abs() < 1e-6,
                    "{:?} rate {i}",
                    model.thrust_model
                );
            }
        }
        // Hover: [m g, 0, 0, 0] and level.
        let ff = flat_reference(
            &model,
            &RefSample::at_rest(Vector3::new(1.0, 2.0, 3.0), 0.5),
        )
        .unwrap();
        assert!((ff.input - model.hover_input()).amax() < 1e-12);
        assert!(ff.state[4].abs() < 1e-15 && ff.state[5].abs() < 1e-15);
        // Free fall has no attitude.
        let mut fall = RefSample::at_rest(Vector3::zeros(), 0.0);
        fall.acc = Vector3::new(0.0, 0.0, -model.g);
        assert!(matches!(
            flat_reference(&model, &fall),
            Err(FlatError::ZeroThrust { .. })
        ));
        fall.acc[0] = f64::NAN;
        assert_eq!(flat_reference(&model, &fall), Err(FlatError::NonFinite));
    }
}

/// The unit step response of `ωn² / (s² + 2 ζ ωn s + ωn²)`, `0 < ζ < 1`.
fn second_order(zeta: f64, wn: f64, t: f64) -> f64 {
    let wd = wn * (1.0 - zeta * zeta).sqrt();
    1.0 - (-zeta * wn * t).exp() / (1.0 - zeta * zeta).sqrt() * (wd * t + zeta.acos()).sin()
}

/// The first root of `f` in `[a, b]` by bisection (f(a), f(b) of opposite signs).
fn bisect(f: impl Fn(f64) -> f64, mut a: f64, mut b: f64) -> f64 {
    let fa = f(a);
    assert!(fa * f(b) <= 0.0);
    for _ in 0..200 {
        let m = 0.5 * (a + b);
        if (f(m) > 0.0) == (fa > 0.0) {
            a = m
        } else {
            b = m
        }
    }
    0.5 * (a + b)
}

#[test]
fn step_metrics_match_the_second_order_closed_forms() {
    let (t_s, y0, y1) = (1.0, 2.0, -1.0); // a downward step of −3
    for (zeta, wn) in [(0.2, 2.0), (0.5, 1.0), (0.7, 3.0)] {
        let dt = 1e-3;
        let t: Vec<f64> = (0..30000).map(|k| k as f64 * dt).collect();
        let y: Vec<f64> = t
            .iter()
            .map(|&tt| {
                if tt < t_s {
                    y0
                } else {
                    y0 + (y1 - y0) * second_order(zeta, wn, tt - t_s)
                }
            })
            .collect();
        let sig = Signal::new(&t, &y).unwrap();
        let step = Step {
            t_step: t_s,
            y0,
            y1,
        };
        let wd = wn * (1.0 - zeta * zeta).sqrt();
        // Overshoot 100 exp(−π ζ/√(1 − ζ²)) at the peak time π/ωd.
        let (os, tp) = step_metrics::overshoot(&sig, &step).unwrap();
        let os_want = 100.0 * (-PI * zeta / (1.0 - zeta * zeta).sqrt()).exp();
        assert!(
            (os - os_want).abs() < 1e-4,
            "zeta {zeta}: {os} vs {os_want}"
        );
        assert!((tp - PI / wd).abs() <= dt);
        // 0–100 % rise time (π − acos ζ)/ωd.
        let tr = step_metrics::rise_time(&sig, &step, 0.0, 1.0).unwrap();
        assert!((tr - (PI - zeta.acos()) / wd).abs() < 1e-6, "{tr}");
        // 10–90 %: the roots of the closed form.
        let tr_want = bisect(|s| second_order(zeta, wn, s) - 0.9, 0.0, PI / wd)
            - bisect(|s| second_order(zeta, wn, s) - 0.1, 0.0, PI / wd);
        let tr = step_metrics::rise_time(&sig, &step, 0.1, 0.9).unwrap();
        assert!((tr - tr_want).abs() < 1e-6, "{tr} vs {tr_want}");
        for band in [step_metrics::BAND_2_PERCENT, step_metrics::BAND_5_PERCENT] {
            // The last time |e − 1| = band: scan the closed form backwards from the envelope
            // bound −ln(band √(1 − ζ²))/(ζ ωn), beyond which it is inside.
            let bound = -(band * (1.0 - zeta * zeta).sqrt()).ln() / (zeta * wn);
            let dev = |s: f64| (second_order(zeta, wn, s) - 1.0).abs() - band;
            let mut hi = bound;
            while dev(hi - 1e-3) <= 0.0 {
                hi -= 1e-3;
            }
            let ts_want = bisect(dev, hi - 1e-3, hi);
            let ts = step_metrics::settling_time(&sig, &step, band).unwrap();
            assert!(
                (ts - ts_want).abs() < 1e-6,
                "zeta {zeta} band {band}: {ts} vs {ts_want}"
            );
            assert!(ts <= bound + 1e-9);
        }
        let all = step_metrics::step_response(&sig, &step, &StepMetricsConfig::default());
        assert_eq!(all.overshoot_percent, Some(os));
        let sse = all.steady_state_error.unwrap();
        assert!(sse.abs() < 1e-3, "{sse}");
    }
}

#[test]
fn step_metrics_undefined_cases_and_offsets() {
    let t: Vec<f64> = (0..2001).map(|k| k as f64 * 0.01).collect();
    let step = Step {
        t_step: 0.0,
        y0: 0.0,
        y1: 1.0,
    };
    // Undamped oscillation around 1: never settles, overshoot 100 %.
    let osc: Vec<f64> = t.iter().map(|&s| 1.0 - (3.0 * s).cos()).collect();
    let sig = Signal::new(&t, &osc).unwrap();
    assert_eq!(step_metrics::settling_time(&sig, &step, 0.02), None);
    let (os, _) = step_metrics::overshoot(&sig, &step).unwrap();
    assert!((os - 100.0).abs() < 0.1);
    // First order with an offset: no overshoot, steady-state error −0.1, never reaches 90 % …
    let first: Vec<f64> = t.iter().map(|&s| 0.8 * (1.0 - (-2.0 * s).exp())).collect();
    let sig = Signal::new(&t, &first).unwrap();
    assert_eq!(step_metrics::overshoot(&sig, &step).unwrap().0, 0.0);
    assert_eq!(step_metrics::rise_time(&sig, &step, 0.1, 0.9), None);
    assert_eq!(step_metrics::settling_time(&sig, &step, 0.05), None);
    let sse = step_metrics::steady_state_error(&sig, &step, 1.0).unwrap();
    assert!((sse - 0.2).abs() < 1e-6);
    // … and its 10–70 % rise time is ln(0.9/0.125)/2 (e = 0.8 (1 − e^(−2t))).
    let tr = step_metrics::rise_time(&sig, &step, 0.1, 0.7).unwrap();
    let want = (-(1.0f64 - 0.7 / 0.8).ln() + (1.0f64 - 0.1 / 0.8).ln()) / 2.0;
    assert!((tr - want).abs() < 1e-4, "{tr} vs {want}");
    // A zero step and a step after the last sample are undefined.
    let flat = Step {
        t_step: 0.0,
        y0: 1.0,
        y1: 1.0,
    };
    assert_eq!(step_metrics::overshoot(&sig, &flat), None);
    let late = Step {
        t_step: 100.0,
        y0: 0.0,
        y1: 1.0,
    };
    assert_eq!(step_metrics::settling_time(&sig, &late, 0.02), None);
    // Bad signals.
    assert!(Signal::new(&[0.0, 1.0], &[0.0]).is_err());
    assert!(Signal::new(&[], &[]).is_err());
    assert!(Signal::new(&[0.0, 0.0], &[0.0, 1.0]).is_err());
    assert!(Signal::new(&[0.0, 1.0], &[0.0, f64::NAN]).is_err());
}

#[test]
fn path_deviation_on_a_polyline_with_known_distances() {
    let v = Vector3::new;
    let path = Polyline::new(vec![v(0.0, 0.0, 0.0), v(1.0, 0.0, 0.0), v(1.0, 1.0, 0.0)]).unwrap();
    let cases = [
        (v(0.5, -0.3, 0.0), 0.3),
        (v(2.0, 2.0, 0.0), 2f64.sqrt()),
        (v(0.5, 0.5, 0.4), 0.41f64.sqrt()),
        (v(-1.0, 0.0, 0.0), 1.0),
        (v(1.2, 0.5, 0.0), 0.2),
        (v(0.7, 0.0, 0.0), 0.0),
    ];
    for (p, d) in &cases {
        assert!(
            (path.distance(p) - d).abs() < 1e-15,
            "{p}: {} vs {d}",
            path.distance(p)
        );
    }
    let points: Vec<Vector3<f64>> = cases.iter().map(|c| c.0).collect();
    let dev = path_deviation(&path, &points).unwrap();
    let sum2: f64 = cases.iter().map(|c| c.1 * c.1).sum();
    assert!((dev.rms - (sum2 / 6.0).sqrt()).abs() < 1e-15);
    assert_eq!(dev.peak, 2f64.sqrt());
    assert_eq!(dev.peak_index, 1);
    assert_eq!(dev.count, 6);
    assert_eq!(
        point_segment_distance(&v(3.0, 4.0, 0.0), &v(0.0, 0.0, 0.0), &v(0.0, 0.0, 0.0)),
        5.0
    );
    assert!(Polyline::new(vec![]).is_none());
    assert!(RmsPeak::of(std::iter::empty()).is_none());
    // A densely sampled circle: points on a concentric circle of radius 5.3 are 0.3 away
    // (up to the sagitta r (1 − cos(π/n)) of the chords).
    let circle = Circle::new(path_params_plain()).unwrap();
    let dense = Polyline::from_trajectory(&circle, 0.0, 20.0, 4001).unwrap();
    let ring: Vec<Vector3<f64>> = (0..100)
        .map(|k| {
            let a = 0.0628 * k as f64;
            v(5.3 * a.cos(), 5.3 * a.sin(), 2.0)
        })
        .collect();
    let dev = path_deviation(&dense, &ring).unwrap();
    let sagitta = 5.0 * (1.0 - (PI / 4000.0).cos());
    assert!((dev.rms - 0.3).abs() <= sagitta + 1e-12 && (dev.peak - 0.3).abs() <= sagitta + 1e-12);
}

fn path_params_plain() -> PathParams {
    PathParams {
        center: [0.0, 0.0],
        radius: 5.0,
        period: 20.0,
        phase: 0.0,
        altitude: 2.0,
        ramp_time: 0.0,
        yaw: YawMode::Fixed,
    }
}

#[derive(serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct Doc {
    reference: ReferenceKindConfig,
}

fn parse(text: &str) -> Result<ReferenceKindConfig, toml::de::Error> {
    toml::from_str::<Doc>(text).map(|d| d.reference)
}

#[test]
fn reference_config_parses_every_kind_and_names_bad_keys() {
    let ms = parse(
        "[reference]\nkind = \"min-snap\"\nwaypoints = [[0, 0, 0, 1, 0], [5, 2, 0, 1, 0], [10, 2, 2, 1.5, 1.57]]\n",
    )
    .unwrap();
    let traj = ms.validate(20.0).unwrap();
    assert!((traj.sample(5.0).pos - Vector3::new(2.0, 0.0, 1.0)).amax() < 1e-12);
    let mj =
        parse("[reference]\nkind = \"min-jerk\"\nwaypoints = [[0, 0, 0, 1, 0], [5, 2, 0, 1, 0]]\n")
            .unwrap();
    assert!(mj.validate(5.0).is_ok());
    let c = parse(
        "[reference]\nkind = \"circle\"\ncenter = [0, 0]\nradius = 5.0\nperiod = 20.0\naltitude = 2.0\nramp_time = 5.0\nyaw = \"along-path\"\n",
    )
    .unwrap();
    assert_eq!(
        c,
        ReferenceKindConfig::Circle(PathParams {
            ramp_time: 5.0,
            yaw: YawMode::AlongPath,
            ..path_params_plain()
        })
    );
    assert!(c.validate(10.0).is_ok());
    let l = parse("[reference]\nkind = \"lemniscate\"\ncenter = [1, 2]\nradius = 3\nperiod = 10\naltitude = 1\n").unwrap();
    let lt = l.validate(10.0).unwrap();
    assert!((lt.sample(0.0).pos - Vector3::new(1.0, 2.0, 1.0)).amax() < 1e-15);
    let h = parse("[reference]\nkind = \"hold\"\nposition = [1, 2, 3]\n").unwrap();
    assert_eq!(
        h.validate(1.0).unwrap().sample(3.0).pos,
        Vector3::new(1.0, 2.0, 3.0)
    );

    // Unknown keys and kinds are rejected.
    assert!(parse("[reference]\nkind = \"hold\"\nposition = [1, 2, 3]\nextra = 1\n").is_err());
    assert!(parse("[reference]\nkind = \"circle\"\ncenter = [0, 0]\nradius = 5.0\nperiod = 20.0\naltitude = 2.0\nspeed = 1\n").is_err());
    assert!(parse("[reference]\nkind = \"spiral\"\n").is_err());
    assert!(parse("[reference]\nkind = \"circle\"\ncenter = [0, 0]\nradius = 5.0\nperiod = 20.0\naltitude = 2.0\nyaw = \"sideways\"\n").is_err());

    let key =
        |text: &str, duration: f64| parse(text).unwrap().validate(duration).err().map(|e| e.key);
    let wp = |rows: &str| format!("[reference]\nkind = \"min-snap\"\nwaypoints = {rows}\n");
    assert_eq!(
        key(&wp("[[0, 0, 0, 1, 0]]"), 10.0).as_deref(),
        Some("waypoints")
    );
    assert_eq!(
        key(&wp("[[0, 0, 0, 1, 0], [1, 0, 0, 1]]"), 10.0).as_deref(),
        Some("waypoints[1]")
    );
    assert_eq!(
        key(
            &wp("[[0, 0, 0, 1, 0], [1, 0, 0, 1, 0], [2, 0, 0, 1, 0], [2, 1, 0, 1, 0]]"),
            10.0
        )
        .as_deref(),
        Some("waypoints[3][0]")
    );
    assert_eq!(
        key(&wp("[[0, 0, 0, 1, 0], [1, 0, nan, 1, 0]]"), 10.0).as_deref(),
        Some("waypoints[1][2]")
    );
    assert_eq!(
        key(&wp("[[0, 0, 0, 1, 0], [11, 0, 0, 1, 0]]"), 10.0).as_deref(),
        Some("waypoints[1][0]")
    );
    assert_eq!(
        key(&wp("[[-1, 0, 0, 1, 0], [1, 0, 0, 1, 0]]"), 10.0).as_deref(),
        Some("waypoints[0][0]")
    );
    let circle = |extra: &str| {
        format!(
            "[reference]\nkind = \"circle\"\ncenter = [0, 0]\nperiod = 20.0\naltitude = 2.0\n{extra}\n"
        )
    };
    assert_eq!(key(&circle("radius = -1"), 10.0).as_deref(), Some("radius"));
    assert_eq!(
        key(&circle("radius = nan"), 10.0).as_deref(),
        Some("radius")
    );
    assert_eq!(
        key(&circle("radius = 1\nramp_time = -1"), 10.0).as_deref(),
        Some("ramp_time")
    );
    assert_eq!(
        key(&circle("radius = 1\nphase = inf"), 10.0).as_deref(),
        Some("phase")
    );
    let bad_center = "[reference]\nkind = \"lemniscate\"\ncenter = [0, nan]\nradius = 1\nperiod = 0\naltitude = 2.0\n";
    assert_eq!(key(bad_center, 10.0).as_deref(), Some("center[1]"));
    let bad_period = "[reference]\nkind = \"lemniscate\"\ncenter = [0, 0]\nradius = 1\nperiod = 0\naltitude = 2.0\n";
    assert_eq!(key(bad_period, 10.0).as_deref(), Some("period"));
    assert_eq!(
        key(
            "[reference]\nkind = \"hold\"\nposition = [1, inf, 3]\n",
            1.0
        )
        .as_deref(),
        Some("position[1]")
    );
}

// ------------------------------------------------------------ exact path deviation

/// The distance from `p` to the polyline through `pts` by scanning every segment.
fn brute_force(pts: &[Vector3<f64>], p: &Vector3<f64>) -> f64 {
    if pts.len() == 1 {
        return (p - pts[0]).norm();
    }
    pts.windows(2)
        .map(|w| point_segment_distance(p, &w[0], &w[1]))
        .fold(f64::INFINITY, f64::min)
}

/// A path that crosses itself (a lemniscate) and one that repeats (2.75 laps of a circle), as
/// the metric samples them.
fn self_crossing_paths() -> Vec<(&'static str, Vec<Vector3<f64>>)> {
    let lem = Lemniscate::new(path(5.0, 5.0, YawMode::Fixed)).unwrap();
    let circle = Circle::new(path(5.0, 5.0, YawMode::Fixed)).unwrap();
    // 2.75 laps after the 5 s ramp (which flies half a lap's time at full rate): 57.5 s.
    let sampled = |t: &dyn Trajectory, duration: f64| {
        Polyline::from_trajectory(t, 0.0, duration, 513)
            .unwrap()
            .points()
            .to_vec()
    };
    vec![
        ("lemniscate", sampled(&lem, 60.0)),
        ("circle 2.75 laps", sampled(&circle, 57.5)),
    ]
}

/// On random points near and far from a self-crossing or repeating path, the nearest
/// segment's distance equals the scan of every segment, with any hint and with the hint the
/// previous query left (a random walk, as a vehicle moves).
#[test]
fn path_distance_equals_brute_force_on_crossing_and_repeating_paths() {
    let mut rng = XorShift(0x9E37_79B9_7F4A_7C15);
    for (name, pts) in self_crossing_paths() {
        let line = Polyline::new(pts.clone()).unwrap();
        let segs = pts.len() - 1;
        let (mut hint, mut worst, mut tests, mut boxes) = (0usize, 0.0f64, 0u64, 0u64);
        let mut offset = Vector3::zeros();
        let n = 20_000;
        for k in 0..n {
            let far = if k % 10 == 0 { 200.0 } else { 8.0 };
            let p = Vector3::new(
                1.5 + rng.uniform(-far, far),
                -2.0 + rng.uniform(-far, far),
                2.0 + rng.uniform(-far / 4.0, far / 4.0),
            );
            let want = brute_force(&pts, &p);
            let mut any = (rng.next() * segs as f64) as usize;
            assert!(
                (line.nearest(&p, &mut any) - want).abs() <= 1e-9,
                "{name} {p:?}"
            );
            assert!((line.distance(&p) - want).abs() <= 1e-9, "{name} {p:?}");
            // A vehicle tracking the path: along it in order, off it by up to about 1 m
            // (a slow random walk), the hint carried over.
            offset += Vector3::new(
                rng.uniform(-0.05, 0.05),
                rng.uniform(-0.05, 0.05),
                rng.uniform(-0.01, 0.01),
            );
            offset = offset.map(|c| c.clamp(-1.0, 1.0));
            let at = k as f64 * segs as f64 / n as f64;
            let (i, f) = (at as usize, at.fract());
            let walk = pts[i] + (pts[i + 1] - pts[i]) * f + offset;
            let (d, c) = line.nearest_counted(&walk, &mut hint);
            let want = brute_force(&pts, &walk);
            worst = worst.max((d - want).abs());
            tests += c.segments;
            boxes += c.boxes;
        }
        assert!(worst <= 1e-9, "{name}: {worst}");
        // The search is local: far fewer segment tests than a scan.
        let per_query = tests as f64 / n as f64;
        assert!(
            per_query < 25.0,
            "{name}: {per_query} segment tests per query"
        );
        eprintln!(
            "{name}: {segs} segments, per tracking query {per_query:.1} segment tests and {:.1} box tests",
            boxes as f64 / n as f64
        );
    }
    // Degenerate paths: a point, a zero-length segment, a straight line retraced.
    let v = Vector3::new;
    let point = Polyline::new(vec![v(1.0, 2.0, 3.0)]).unwrap();
    assert_eq!(point.distance(&v(1.0, 2.0, 5.0)), 2.0);
    let retraced = vec![
        v(0.0, 0.0, 0.0),
        v(0.0, 0.0, 0.0),
        v(4.0, 0.0, 0.0),
        v(0.0, 0.0, 0.0),
    ];
    let line = Polyline::new(retraced.clone()).unwrap();
    for p in [v(2.0, 3.0, 0.0), v(-1.0, 0.0, 0.0), v(9.0, 9.0, 9.0)] {
        assert_eq!(line.distance(&p), brute_force(&retraced, &p));
    }
}
