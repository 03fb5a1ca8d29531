//! Minimum-snap and minimum-jerk piecewise polynomials through timed waypoints
//! (docs/model.md §9.2).
//!
//! Each axis `a ∈ {x, y, z, ψ}` is, on segment `i` (`t ∈ [tᵢ, tᵢ₊₁]`, `Tᵢ = tᵢ₊₁ − tᵢ`), a
//! polynomial of degree `2r − 1` in the local time `τ = (t − tᵢ)/Tᵢ ∈ [0, 1]`
//! (`r = 4`, degree 7 for minimum snap; `r = 3`, degree 5 for minimum jerk), minimizing
//!
//! ```text
//! J_a = Σᵢ ∫ (d^r pᵢ/dt^r)² dt = Σᵢ Tᵢ^(1−2r) cᵢᵀ Q cᵢ,   Q_jk = j!/(j−r)! · k!/(k−r)! / (j + k − 2r + 1)  (j, k ≥ r)
//! ```
//!
//! subject to `p(tᵢ) = waypointᵢ`, the derivatives `1 … r−1` zero at the first and last waypoint,
//! and continuity of the derivatives `0 … r−1` at the interior waypoints. Following Richter, Bry
//! and Roy (2013), the unknowns are the derivatives `1 … r−1` (in time units) at the interior
//! waypoints; each segment's coefficients are the Hermite interpolant `cᵢ = A⁻¹ Sᵢ dᵢ` of its
//! endpoint derivatives `dᵢ` (`Sᵢ = diag(Tᵢᵏ)` converts to τ units), so the cost is the quadratic
//! form `dᵢᵀ Tᵢ^(1−2r) Sᵢ A⁻ᵀ Q A⁻¹ Sᵢ dᵢ`. Setting its gradient in the free derivatives to zero
//! gives a symmetric positive definite, banded system (half-bandwidth `2r − 3`), solved by a
//! Jacobi-scaled banded Cholesky factorization; its solution is continuous up to the derivative
//! `2r − 2` (the 6th, resp. 4th) at the interior waypoints.

use super::{RefSample, Trajectory};
use nalgebra::{DMatrix, Vector3};
use std::sync::atomic::{AtomicUsize, Ordering};
use thiserror::Error;

/// Which derivative is minimized.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Order {
    /// `∫ ‖p⁽³⁾‖²`: degree-5 pieces, at rest up to the acceleration at the ends, C⁴.
    Jerk,
    /// `∫ ‖p⁽⁴⁾‖²`: degree-7 pieces, at rest up to the jerk at the ends, C⁶.
    Snap,
}

impl Order {
    /// The minimized derivative `r` (3 or 4).
    pub fn r(self) -> usize {
        match self {
            Order::Jerk => 3,
            Order::Snap => 4,
        }
    }

    /// The number of coefficients per segment and axis, `2r` (6 or 8).
    pub fn coefficients(self) -> usize {
        2 * self.r()
    }
}

/// A timed waypoint: time (s), position (m, world frame), yaw (rad).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Waypoint {
    /// Time (s).
    pub t: f64,
    /// Position (m).
    pub pos: Vector3<f64>,
    /// Yaw ψ (rad).
    pub yaw: f64,
}

/// Why waypoints admit no minimum-derivative trajectory.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum WaypointError {
    /// Fewer than two waypoints.
    #[error("{found} waypoints given, at least 2 are needed")]
    TooFew {
        /// How many were given.
        found: usize,
    },
    /// An entry is NaN or infinite.
    #[error("waypoint {index} is not finite")]
    NonFinite {
        /// Index of the waypoint.
        index: usize,
    },
    /// The time of a waypoint is not after the previous one.
    #[error("waypoint {index}: time {t} s is not after the previous waypoint's")]
    NotIncreasing {
        /// Index of the waypoint.
        index: usize,
        /// Its time (s).
        t: f64,
    },
    /// The linear system could not be factored (durations too disparate for double precision).
    #[error("the minimum-derivative system is numerically singular")]
    Singular,
}

/// Number of axes: x, y, z, ψ.
const AXES: usize = 4;

/// A minimum-snap or minimum-jerk trajectory (module docs). Holds at rest before the first and
/// after the last waypoint.
///
/// Sampling keeps a cursor on the last segment used (an atomic, so the type is `Sync`): for
/// non-decreasing times a sample costs O(1) amortized; a jump back costs a binary search.
#[derive(Debug)]
pub struct MinDerivative {
    order: Order,
    /// Waypoint times `t₀ < … < t_N`.
    knots: Vec<f64>,
    /// Per segment, per axis, the coefficients in τ (`coef[i][a][k]` of `τᵏ`; unused tail zero).
    coef: Vec<[[f64; 8]; AXES]>,
    /// First and last waypoints (for holding).
    first: Waypoint,
    last: Waypoint,
    cursor: AtomicUsize,
}

impl Clone for MinDerivative {
    fn clone(&self) -> Self {
        MinDerivative {
            order: self.order,
            knots: self.knots.clone(),
            coef: self.coef.clone(),
            first: self.first,
            last: self.last,
            cursor: AtomicUsize::new(self.cursor.load(Ordering::Relaxed)),
        }
    }
}

/// `j!/(j−k)!` (zero for `k > j`).
fn falling(j: usize, k: usize) -> f64 {
    if k > j {
        return 0.0;
    }
    ((j - k + 1)..=j).map(|v| v as f64).product()
}

/// The Hermite matrix `A` (rows: derivatives `0 … r−1` at τ = 0, then at τ = 1, of `τʲ`).
fn hermite(r: usize) -> DMatrix<f64> {
    let n = 2 * r;
    DMatrix::from_fn(n, n, |row, j| {
        if row < r {
            if j == row { falling(j, row) } else { 0.0 }
        } else {
            falling(j, row - r)
        }
    })
}

/// The cost matrix `Q_jk = ∫₀¹ (dʳτʲ/dτʳ)(dʳτᵏ/dτʳ) dτ`.
fn cost_matrix(r: usize) -> DMatrix<f64> {
    let n = 2 * r;
    DMatrix::from_fn(n, n, |j, k| {
        if j < r || k < r {
            0.0
        } else {
            falling(j, r) * falling(k, r) / ((j + k - 2 * r + 1) as f64)
        }
    })
}

/// Banded Cholesky `K = L Lᵀ` of a symmetric positive definite matrix of half-bandwidth `b`,
/// stored by rows of the lower band: `band[i * (b + 1) + (b − (i − j))] = K_ij` for
/// `i − b ≤ j ≤ i`.
struct Band {
    n: usize,
    b: usize,
    data: Vec<f64>,
}

impl Band {
    fn new(n: usize, b: usize) -> Band {
        Band {
            n,
            b,
            data: vec![0.0; n * (b + 1)],
        }
    }

    fn idx(&self, i: usize, j: usize) -> usize {
        i * (self.b + 1) + self.b + j - i
    }

    fn add(&mut self, i: usize, j: usize, v: f64) {
        let (i, j) = if i >= j { (i, j) } else { (j, i) };
        debug_assert!(i - j <= self.b);
        let k = self.idx(i, j);
        self.data[k] += v;
    }

    fn get(&self, i: usize, j: usize) -> f64 {
        self.data[self.idx(i, j)]
    }

    /// Factors in place; `None` if not positive definite.
    fn cholesky(mut self) -> Option<Band> {
        for i in 0..self.n {
            for j in i.saturating_sub(self.b)..=i {
                let mut sum = self.get(i, j);
                for k in i.saturating_sub(self.b)..j {
                    sum -= self.get(i, k) * self.get(j, k);
                }
                let v = if i == j {
                    if !(sum.is_finite() && sum > 0.0) {
                        return None;
                    }
                    sum.sqrt()
                } else {
                    sum / self.get(j, j)
                };
                let idx = self.idx(i, j);
                self.data[idx] = v;
            }
        }
        Some(self)
    }

    /// Solves `L Lᵀ x = rhs` in place.
    fn solve(&self, x: &mut [f64]) {
        for i in 0..self.n {
            let s: f64 = (i.saturating_sub(self.b)..i)
                .map(|k| self.get(i, k) * x[k])
                .sum();
            x[i] = (x[i] - s) / self.get(i, i);
        }
        for i in (0..self.n).rev() {
            let s: f64 = ((i + 1)..self.n.min(i + self.b + 1))
                .map(|k| self.get(k, i) * x[k])
                .sum();
            x[i] = (x[i] - s) / self.get(i, i);
        }
    }
}

impl MinDerivative {
    /// The minimum-snap trajectory through `waypoints`.
    pub fn min_snap(waypoints: &[Waypoint]) -> Result<MinDerivative, WaypointError> {
        MinDerivative::new(Order::Snap, waypoints)
    }

    /// The minimum-jerk trajectory through `waypoints`.
    pub fn min_jerk(waypoints: &[Waypoint]) -> Result<MinDerivative, WaypointError> {
        MinDerivative::new(Order::Jerk, waypoints)
    }

    /// The minimum-`order` trajectory through `waypoints` (at least two, finite, strictly
    /// increasing times).
    pub fn new(order: Order, waypoints: &[Waypoint]) -> Result<MinDerivative, WaypointError> {
        if waypoints.len() < 2 {
            return Err(WaypointError::TooFew {
                found: waypoints.len(),
            });
        }
        for (i, w) in waypoints.iter().enumerate() {
            if !(w.t.is_finite() && w.yaw.is_finite() && w.pos.iter().all(|v| v.is_finite())) {
                return Err(WaypointError::NonFinite { index: i });
            }
            if i > 0 && w.t <= waypoints[i - 1].t {
                return Err(WaypointError::NotIncreasing { index: i, t: w.t });
            }
        }
        let r = order.r();
        let nc = 2 * r;
        let segs = waypoints.len() - 1;
        let a_inv = hermite(r).try_inverse().ok_or(WaypointError::Singular)?;
        let h_tau = a_inv.transpose() * cost_matrix(r) * &a_inv;
        let durations: Vec<f64> = waypoints.windows(2).map(|w| w[1].t - w[0].t).collect();
        // Unknowns: derivatives 1..r-1 at interior knots 1..segs-1.
        let per = r - 1;
        let nf = (segs - 1) * per;
        let free = |knot: usize, k: usize| -> Option<usize> {
            if k == 0 || knot == 0 || knot == segs {
                None
            } else {
                Some((knot - 1) * per + (k - 1))
            }
        };
        let fixed_value = |knot: usize, k: usize, axis: usize| -> f64 {
            if k > 0 {
                0.0
            } else if axis < 3 {
                waypoints[knot].pos[axis]
            } else {
                waypoints[knot].yaw
            }
        };
        let local = |l: usize, seg: usize| -> (usize, usize) {
            if l < r { (seg, l) } else { (seg + 1, l - r) }
        };
        // Segment Hessians in time units: Hₛ = T^(1−2r) S H_τ S.
        let seg_hessian = |seg: usize| -> DMatrix<f64> {
            let t = durations[seg];
            let s: Vec<f64> = (0..nc).map(|l| t.powi((l % r) as i32)).collect();
            let scale = t.powi(1 - 2 * r as i32);
            DMatrix::from_fn(nc, nc, |l, m| scale * s[l] * h_tau[(l, m)] * s[m])
        };
        let hessians: Vec<DMatrix<f64>> = (0..segs).map(seg_hessian).collect();
        let b = (2 * r - 3).max(1);
        let mut kmat = Band::new(nf, b);
        let mut rhs = vec![[0.0; AXES]; nf];
        for (seg, h) in hessians.iter().enumerate() {
            for l in 0..nc {
                let (kl, dl) = local(l, seg);
                let Some(fl) = free(kl, dl) else { continue };
                for m in 0..nc {
                    let (km, dm) = local(m, seg);
                    match free(km, dm) {
                        Some(fm) => {
                            if fm <= fl {
                                kmat.add(fl, fm, h[(l, m)]);
                            }
                        }
                        None => {
                            for (axis, v) in rhs[fl].iter_mut().enumerate() {
                                *v -= h[(l, m)] * fixed_value(km, dm, axis);
                            }
                        }
                    }
                }
            }
        }
        // Jacobi scaling D K D, D = diag(K)^(-1/2).
        let d: Vec<f64> = (0..nf).map(|i| 1.0 / kmat.get(i, i).sqrt()).collect();
        if !d.iter().all(|v| v.is_finite() && *v > 0.0) {
            return Err(WaypointError::Singular);
        }
        for i in 0..nf {
            for j in i.saturating_sub(b)..=i {
                let idx = kmat.idx(i, j);
                kmat.data[idx] *= d[i] * d[j];
            }
        }
        let chol = kmat.cholesky().ok_or(WaypointError::Singular)?;
        let mut sol = vec![[0.0; AXES]; nf];
        let mut col = vec![0.0; nf];
        for axis in 0..AXES {
            for i in 0..nf {
                col[i] = rhs[i][axis] * d[i];
            }
            chol.solve(&mut col);
            for i in 0..nf {
                sol[i][axis] = col[i] * d[i];
            }
        }
        let value = |knot: usize, k: usize, axis: usize| -> f64 {
            match free(knot, k) {
                Some(f) => sol[f][axis],
                None => fixed_value(knot, k, axis),
            }
        };
        let mut coef = Vec::with_capacity(segs);
        for (seg, &t) in durations.iter().enumerate() {
            let mut c = [[0.0; 8]; AXES];
            for (axis, ca) in c.iter_mut().enumerate() {
                let d_tau = nalgebra::DVector::from_fn(nc, |l, _| {
                    let (kn, k) = local(l, seg);
                    value(kn, k, axis) * t.powi(k as i32)
                });
                let cv = &a_inv * d_tau;
                ca[..nc].copy_from_slice(cv.as_slice());
            }
            coef.push(c);
        }
        if !coef
            .iter()
            .all(|c| c.iter().all(|a| a.iter().all(|v| v.is_finite())))
        {
            return Err(WaypointError::Singular);
        }
        Ok(MinDerivative {
            order,
            knots: waypoints.iter().map(|w| w.t).collect(),
            coef,
            first: waypoints[0],
            last: waypoints[segs],
            cursor: AtomicUsize::new(0),
        })
    }

    /// The minimized derivative.
    pub fn order(&self) -> Order {
        self.order
    }

    /// The waypoint times `t₀ < … < t_N` (s).
    pub fn knots(&self) -> &[f64] {
        &self.knots
    }

    /// The number of segments `N`.
    pub fn segments(&self) -> usize {
        self.coef.len()
    }

    /// The `order`-th time derivative of `axis` (0 x, 1 y, 2 z, 3 ψ) of segment `segment`'s
    /// polynomial at local time `s = t − t_segment` (s). Evaluates the polynomial itself, also
    /// outside `[0, T]`, so `segment_derivative(i − 1, a, k, T_{i−1})` and
    /// `segment_derivative(i, a, k, 0)` are the left and right limits at knot `i`. `None` for
    /// an out-of-range segment or axis.
    pub fn segment_derivative(
        &self,
        segment: usize,
        axis: usize,
        order: usize,
        s: f64,
    ) -> Option<f64> {
        let c = self.coef.get(segment)?.get(axis)?;
        let t = self.knots[segment + 1] - self.knots[segment];
        Some(poly_derivative(c, self.order.coefficients(), order, s / t) / t.powi(order as i32))
    }

    /// The cost `∫ (d^r p_a/dt^r)² dt` of each axis (x, y, z, ψ), in closed form from the
    /// coefficients.
    pub fn cost(&self) -> [f64; AXES] {
        let r = self.order.r();
        let q = cost_matrix(r);
        let nc = 2 * r;
        let mut out = [0.0; AXES];
        for (seg, c) in self.coef.iter().enumerate() {
            let t = self.knots[seg + 1] - self.knots[seg];
            for (axis, o) in out.iter_mut().enumerate() {
                let mut sum = 0.0;
                for j in 0..nc {
                    for k in 0..nc {
                        sum += c[axis][j] * q[(j, k)] * c[axis][k];
                    }
                }
                *o += sum * t.powi(1 - 2 * r as i32);
            }
        }
        out
    }

    /// The segment containing `t` (`t₀ ≤ t < t_N`), using and updating the cursor.
    fn locate(&self, t: f64) -> usize {
        let n = self.coef.len();
        let mut i = self.cursor.load(Ordering::Relaxed).min(n - 1);
        if t < self.knots[i] {
            i = self.search(t);
        } else {
            let mut steps = 0;
            while i + 1 < n && t >= self.knots[i + 1] {
                i += 1;
                steps += 1;
                if steps > 8 {
                    i = self.search(t);
                    break;
                }
            }
        }
        self.cursor.store(i, Ordering::Relaxed);
        i
    }

    fn search(&self, t: f64) -> usize {
        let n = self.coef.len();
        self.knots[..n]
            .partition_point(|&k| k <= t)
            .saturating_sub(1)
            .min(n - 1)
    }
}

/// `dᵏ/dτᵏ Σ_j c_j τʲ` at `tau` (Horner).
fn poly_derivative(c: &[f64; 8], n: usize, k: usize, tau: f64) -> f64 {
    if k >= n {
        return 0.0;
    }
    let mut acc = 0.0;
    for j in (k..n).rev() {
        acc = acc * tau + c[j] * falling(j, k);
    }
    acc
}

impl Trajectory for MinDerivative {
    fn sample(&self, t: f64) -> RefSample {
        let t0 = self.knots[0];
        let t_end = self.knots[self.knots.len() - 1];
        if t < t0 || t.is_nan() {
            return RefSample::at_rest(self.first.pos, self.first.yaw);
        }
        if t >= t_end {
            return RefSample::at_rest(self.last.pos, self.last.yaw);
        }
        let i = self.locate(t);
        let dt = self.knots[i + 1] - self.knots[i];
        let tau = (t - self.knots[i]) / dt;
        let n = self.order.coefficients();
        let c = &self.coef[i];
        let inv = 1.0 / dt;
        let d = |axis: usize, k: usize| poly_derivative(&c[axis], n, k, tau) * inv.powi(k as i32);
        let v3 = |k: usize| Vector3::new(d(0, k), d(1, k), d(2, k));
        RefSample {
            pos: v3(0),
            vel: v3(1),
            acc: v3(2),
            jerk: v3(3),
            snap: v3(4),
            yaw: d(3, 0),
            yaw_rate: d(3, 1),
            yaw_acc: d(3, 2),
        }
    }
}
