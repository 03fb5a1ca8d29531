//! The broken loop `L = K (sI − A)⁻¹ B` (or `K (zI − Φ)⁻¹ Γ` when sampled), its frequency
//! response, its closed loops under scaled feedback, and the exact zero-order-hold
//! discretization of a continuous plant.

use nalgebra::{Complex, DMatrix};

/// A loop broken at the plant input, in python-control's convention: the plant
/// `ẋ = A x + B u` (or `x⁺ = A x + B u` when `period` is given), the law `u = −K x`, the loop
/// transfer `L = K (sI − A)⁻¹ B` closed by negative feedback.
#[derive(Debug, Clone, PartialEq)]
pub struct Loop {
    /// State matrix (`n × n`).
    pub a: DMatrix<f64>,
    /// Input matrix (`n × m`).
    pub b: DMatrix<f64>,
    /// Feedback gain (`m × n`).
    pub k: DMatrix<f64>,
    /// The sample period (s) of a discrete-time loop; `None` for continuous time.
    pub period: Option<f64>,
}

/// Relative margin inside the stability boundary below which a closed loop counts as
/// unstable: continuous `max Re λ < −1e-12 · max(1, |λ|max)`, discrete `max |λ| < 1 − 1e-12`.
pub const STABILITY_TOL: f64 = 1e-12;

impl Loop {
    /// The number of loop channels `m`.
    pub fn channels(&self) -> usize {
        self.b.ncols()
    }

    /// The highest meaningful frequency (rad/s): the Nyquist frequency `π/T` when sampled.
    pub fn nyquist(&self) -> Option<f64> {
        self.period.map(|t| std::f64::consts::PI / t)
    }

    /// The complex variable at frequency `w` (rad/s): `jω`, or `e^{jωT}` when sampled.
    pub fn variable(&self, w: f64) -> Complex<f64> {
        match self.period {
            None => Complex::new(0.0, w),
            // The Nyquist frequency is z = −1 exactly (L is real there).
            Some(t) if w == std::f64::consts::PI / t => Complex::new(-1.0, 0.0),
            Some(t) => Complex::from_polar(1.0, w * t),
        }
    }

    /// `L` at frequency `w` (`m × m`), or `None` where `sI − A` is singular (a pole on the
    /// boundary, e.g. an integrator at `ω = 0`).
    pub fn response(&self, w: f64) -> Option<DMatrix<Complex<f64>>> {
        let n = self.a.nrows();
        let s = self.variable(w);
        let m = DMatrix::from_fn(n, n, |i, j| {
            let d = if i == j { s } else { Complex::new(0.0, 0.0) };
            d - Complex::new(self.a[(i, j)], 0.0)
        });
        let rhs = self.b.map(|v| Complex::new(v, 0.0));
        let x = m.lu().solve(&rhs)?;
        let l = self.k.map(|v| Complex::new(v, 0.0)) * x;
        l.iter()
            .all(|v| v.re.is_finite() && v.im.is_finite())
            .then_some(l)
    }

    /// The closed-loop state matrix with channel `i`'s feedback scaled by `gains[i]`:
    /// `A − B diag(gains) K`.
    pub fn closed(&self, gains: &[f64]) -> DMatrix<f64> {
        let mut bk = self.b.clone();
        for (j, g) in gains.iter().enumerate() {
            bk.column_mut(j).scale_mut(*g);
        }
        &self.a - bk * &self.k
    }

    /// Whether the state matrix `acl` of this loop's time domain is (strictly) stable.
    pub fn is_stable(&self, acl: &DMatrix<f64>) -> bool {
        if !acl.iter().all(|v| v.is_finite()) {
            return false;
        }
        let ev = acl.clone().complex_eigenvalues();
        match self.period {
            None => {
                let scale = ev.iter().map(|l| l.norm()).fold(1.0, f64::max);
                ev.iter().all(|l| l.re < -STABILITY_TOL * scale)
            }
            Some(_) => ev.iter().all(|l| l.norm() < 1.0 - 1e-12),
        }
    }

    /// Whether the nominal closed loop (every gain 1) is stable.
    pub fn nominal_stable(&self) -> bool {
        self.is_stable(&self.closed(&vec![1.0; self.channels()]))
    }

    /// The scalar loop seen at channel `i` with every other channel closed: the plant
    /// `A − Σ_{j≠i} B_j K_j`, input `B_i`, gain `K_i`.
    pub fn channel(&self, i: usize) -> Loop {
        let mut gains = vec![1.0; self.channels()];
        gains[i] = 0.0;
        Loop {
            a: self.closed(&gains),
            b: self.b.columns(i, 1).into_owned(),
            k: self.k.rows(i, 1).into_owned(),
            period: self.period,
        }
    }
}

/// The exact zero-order-hold discretization over `t` of `ẋ = A x + B u`: `(Φ, Γ)` with
/// `Φ = e^{A t}` and `Γ = ∫₀ᵗ e^{A s} ds B`, both read off `exp([[A, B], [0, 0]] t)`
/// (scaling and squaring, `linalg::dense::expm`).
pub fn zoh(a: &DMatrix<f64>, b: &DMatrix<f64>, t: f64) -> (DMatrix<f64>, DMatrix<f64>) {
    let (n, m) = (a.nrows(), b.ncols());
    let mut big = DMatrix::zeros(n + m, n + m);
    big.view_mut((0, 0), (n, n)).copy_from(&(a * t));
    big.view_mut((0, n), (n, m)).copy_from(&(b * t));
    let e = crate::linalg::dense::expm(&big);
    (
        e.view((0, 0), (n, n)).into_owned(),
        e.view((0, n), (n, m)).into_owned(),
    )
}

/// `count` log-spaced frequencies per decade from `lo` to `hi` (both included).
pub fn log_grid(lo: f64, hi: f64, per_decade: u32) -> Vec<f64> {
    let decades = (hi / lo).log10();
    let n = ((decades * f64::from(per_decade)).ceil() as usize).max(1);
    (0..=n)
        .map(|i| lo * 10f64.powf(decades * i as f64 / n as f64))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn zoh_of_a_double_integrator_is_the_closed_form() {
        let a = DMatrix::from_row_slice(2, 2, &[0.0, 1.0, 0.0, 0.0]);
        let b = DMatrix::from_row_slice(2, 1, &[0.0, 1.0]);
        let t = 0.3;
        let (phi, gam) = zoh(&a, &b, t);
        let phi_ref = DMatrix::from_row_slice(2, 2, &[1.0, t, 0.0, 1.0]);
        let gam_ref = DMatrix::from_row_slice(2, 1, &[t * t / 2.0, t]);
        assert!((phi - phi_ref).amax() < 1e-14);
        assert!((gam - gam_ref).amax() < 1e-14);
    }

    #[test]
    fn zoh_of_an_oscillator_is_the_closed_form() {
        // ẋ = [[0, w], [−w, 0]] x + [0, 1] u: Φ a rotation by −w t.
        let w = 7.0;
        let t = 0.9;
        let a = DMatrix::from_row_slice(2, 2, &[0.0, w, -w, 0.0]);
        let b = DMatrix::from_row_slice(2, 1, &[0.0, 1.0]);
        let (phi, gam) = zoh(&a, &b, t);
        let (s, c) = (w * t).sin_cos();
        let phi_ref = DMatrix::from_row_slice(2, 2, &[c, s, -s, c]);
        // Γ = ∫₀ᵗ [sin w τ, cos w τ] dτ.
        let gam_ref = DMatrix::from_row_slice(2, 1, &[(1.0 - c) / w, s / w]);
        assert!((phi - phi_ref).amax() < 1e-13);
        assert!((gam - gam_ref).amax() < 1e-13);
    }

    #[test]
    fn first_order_response_and_stability() {
        // L = k/(s + a): k = 2, a = 1.
        let l = Loop {
            a: DMatrix::from_element(1, 1, -1.0),
            b: DMatrix::from_element(1, 1, 1.0),
            k: DMatrix::from_element(1, 1, 2.0),
            period: None,
        };
        let r = l.response(3.0).unwrap()[(0, 0)];
        let want = Complex::new(2.0, 0.0) / Complex::new(1.0, 3.0);
        assert!((r - want).norm() < 1e-15);
        assert!(l.nominal_stable());
        assert!(l.is_stable(&l.closed(&[-0.4])));
        assert!(!l.is_stable(&l.closed(&[-0.6])));
    }

    #[test]
    fn grid_spans_the_range() {
        let g = log_grid(1e-2, 1e2, 10);
        assert_eq!(g.len(), 41);
        assert!((g[0] - 1e-2).abs() < 1e-15 && (g[40] - 1e2).abs() < 1e-10);
    }
}
