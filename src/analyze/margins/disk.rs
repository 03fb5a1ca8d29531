//! The multi-loop symmetric disk margin (Seiler, Packard and Gahinet, "An introduction to disk
//! margins", IEEE Control Systems Magazine 2020): every channel's gain may change at once, each
//! by its own factor in the disk `(1 + δ/2)/(1 − δ/2)`, `|δ| < α`. The largest such `α` is
//! `1 / sup_ω μ(S − I/2)`, `S = (I + L)⁻¹`, `μ` for diagonal complex perturbations. `μ` is
//! bounded above by diagonal D-scaling (`inf_D σ̄(D M D⁻¹)`) and below by `max_Q ρ(Q M)`
//! over diagonal unitary `Q`; the reported `α` comes from the upper bound (it is guaranteed).

use super::lti::Loop;
use super::siso::frequencies;
use nalgebra::{Complex, DMatrix, DVector};

/// The multi-loop disk margin of a loop.
#[derive(Debug, Clone, PartialEq)]
pub struct Disk {
    /// `α = 1 / sup μ̄`, with `μ̄` the D-scaling upper bound: every simultaneous perturbation
    /// of size below it is tolerated.
    pub alpha: f64,
    /// `1 / μ_lower` at the peak frequency: some perturbation of this size destabilizes.
    pub alpha_upper: f64,
    /// The frequency of the peak (rad/s).
    pub frequency: f64,
}

type CMat = DMatrix<Complex<f64>>;

/// The largest singular value.
fn sigma_max(m: &CMat) -> f64 {
    m.singular_values().max()
}

/// `D M D⁻¹` for `D = diag(e^d)`.
fn scaled(m: &CMat, d: &[f64]) -> CMat {
    CMat::from_fn(m.nrows(), m.ncols(), |i, j| m[(i, j)] * (d[i] - d[j]).exp())
}

/// Osborne's balancing of the off-diagonal row and column norms (a cheap D-scaling).
fn osborne(m: &CMat) -> Vec<f64> {
    let n = m.nrows();
    let mut d = vec![0.0; n];
    for _ in 0..20 {
        for i in 0..n {
            let s = scaled(m, &d);
            let (mut r, mut c) = (0.0, 0.0);
            for j in 0..n {
                if j != i {
                    r += s[(i, j)].norm_sqr();
                    c += s[(j, i)].norm_sqr();
                }
            }
            if r > 0.0 && c > 0.0 {
                d[i] += 0.25 * (c / r).ln();
            }
        }
    }
    let d0 = d[0];
    d.iter().map(|v| v - d0).collect()
}

/// `inf_D σ̄(D M D⁻¹)` from `d` by gradient descent on `ln D` (the function is convex in it):
/// `∂σ̄/∂dᵢ = σ̄ (|uᵢ|² − |vᵢ|²)` with `u`, `v` the top singular vectors. Returns the bound
/// and the final scaling.
fn d_scaled_bound(m: &CMat, mut d: Vec<f64>) -> (f64, Vec<f64>) {
    let n = m.nrows();
    let eval = |d: &[f64]| {
        let s = scaled(m, d);
        let svd = s.svd(true, true);
        let (k, sig) = svd
            .singular_values
            .iter()
            .enumerate()
            .fold((0, 0.0), |b, (k, &v)| if v > b.1 { (k, v) } else { b });
        let (u, vt) = match (svd.u, svd.v_t) {
            (Some(u), Some(vt)) => (u, vt),
            _ => return (sig, vec![0.0; n]),
        };
        let g: Vec<f64> = (0..n)
            .map(|i| u[(i, k)].norm_sqr() - vt[(k, i)].norm_sqr())
            .collect();
        (sig, g)
    };
    let (mut f, mut g) = eval(&d);
    let mut step = 1.0;
    for _ in 0..200 {
        if step < 1e-12 || g.iter().all(|v| v.abs() < 1e-12) {
            break;
        }
        let trial: Vec<f64> = d.iter().zip(&g).map(|(di, gi)| di - step * gi).collect();
        let (ft, gt) = eval(&trial);
        if ft < f {
            d = trial;
            f = ft;
            g = gt;
            step *= 2.0;
        } else {
            step *= 0.5;
        }
    }
    (f, d)
}

/// The spectral radius of a complex matrix (`None` if the Schur form fails).
fn spectral_radius(m: &CMat) -> Option<f64> {
    let ev: DVector<Complex<f64>> = m.clone().try_schur(1e-14, 10_000)?.eigenvalues()?;
    Some(ev.iter().map(|l| l.norm()).fold(0.0, f64::max))
}

/// A lower bound on `μ(M)`: `ρ(Q M)` maximized over diagonal unitary `Q` by coordinate
/// search on the phases, from the alignment of the top singular vectors of `D M D⁻¹`.
fn mu_lower(m: &CMat, d: &[f64]) -> f64 {
    let n = m.nrows();
    let s = scaled(m, d);
    let svd = s.svd(true, true);
    let mut theta = vec![0.0; n];
    if let (Some(u), Some(vt)) = (svd.u, svd.v_t) {
        let k = svd
            .singular_values
            .iter()
            .enumerate()
            .fold((0, 0.0), |b, (k, &v)| if v > b.1 { (k, v) } else { b })
            .0;
        for (i, t) in theta.iter_mut().enumerate() {
            // Q v ∥ u⁻¹: q_i = phase(conj(v_i) / u_i)… chosen so that Q (N v) = σ Q u ∥ v.
            let vi = vt[(k, i)].conj();
            let ui = u[(i, k)];
            if ui.norm() > 0.0 && vi.norm() > 0.0 {
                *t = (vi / ui).arg();
            }
        }
    }
    let rho = |th: &[f64]| {
        let q = CMat::from_fn(n, n, |i, j| {
            if i == j {
                Complex::from_polar(1.0, th[i])
            } else {
                Complex::new(0.0, 0.0)
            }
        });
        spectral_radius(&(q * m)).unwrap_or(0.0)
    };
    let mut best = rho(&theta).max(rho(&vec![0.0; n]));
    if rho(&vec![0.0; n]) > rho(&theta) {
        theta = vec![0.0; n];
    }
    let mut width = std::f64::consts::PI;
    for _ in 0..12 {
        for i in 0..n {
            for k in -4..=4 {
                let mut t = theta.clone();
                t[i] += width * f64::from(k) / 4.0;
                let r = rho(&t);
                if r > best {
                    best = r;
                    theta = t;
                }
            }
        }
        width *= 0.5;
    }
    best
}

/// `S − I/2` at frequency `w`, `None` where `L` or `I + L` is singular.
fn m_of(l: &Loop, w: f64) -> Option<CMat> {
    let lw = l.response(w)?;
    let n = lw.nrows();
    let s = (CMat::identity(n, n) + lw).try_inverse()?;
    Some(s - CMat::identity(n, n) * Complex::new(0.5, 0.0))
}

/// The μ bounds of one matrix: `(upper, lower)`.
pub fn mu_bounds(m: &CMat) -> (f64, f64) {
    let (ub, d) = d_scaled_bound(m, osborne(m));
    let ub = ub.min(sigma_max(m));
    (ub, mu_lower(m, &d).min(ub))
}

/// The multi-loop symmetric disk margin of `l` over `grid` (rad/s; for a sampled loop, up to
/// the Nyquist frequency). The sup over frequency is found without optimizing the scaling at
/// every point: the points are visited in decreasing order of their Osborne-scaled bound (an
/// upper bound itself) and the search stops once that is below the best optimized bound.
pub fn multiloop(l: &Loop, grid: &[f64]) -> Disk {
    let ws = frequencies(l, grid);
    let mut pts: Vec<(f64, CMat, f64, Vec<f64>)> = ws
        .iter()
        .copied()
        .filter_map(|w| {
            let m = m_of(l, w)?;
            let d = osborne(&m);
            let b = sigma_max(&scaled(&m, &d)).min(sigma_max(&m));
            Some((w, m, b, d))
        })
        .collect();
    pts.sort_by(|a, b| b.2.total_cmp(&a.2));
    let mut best = (0.0, 0.0, 0usize);
    for (i, (w, m, b0, d)) in pts.iter().enumerate() {
        if *b0 <= best.0 {
            break;
        }
        let (ub, _) = d_scaled_bound(m, d.clone());
        let ub = ub.min(*b0);
        if ub > best.0 {
            best = (ub, *w, i);
        }
    }
    let (mut mu_ub, mut w, i) = best;
    let mut mu_lb = pts.get(i).map_or(0.0, |(_, m, _, d)| {
        mu_lower(m, &d_scaled_bound(m, d.clone()).1)
    });
    // Refine the peak between the grid neighbours of its frequency.
    if let Some(j) = ws.iter().position(|&x| x == w) {
        let lo = ws[j.saturating_sub(1)];
        let hi = ws[(j + 1).min(ws.len() - 1)];
        let ub_at = |x: f64| {
            m_of(l, x).map_or(0.0, |m| {
                let d = osborne(&m);
                d_scaled_bound(&m, d).0.min(sigma_max(&m))
            })
        };
        let (wr, ur) = super::siso::golden_max(lo, hi, ub_at);
        if ur > mu_ub
            && let Some(m) = m_of(l, wr)
        {
            mu_ub = ur;
            w = wr;
            let d = d_scaled_bound(&m, osborne(&m)).1;
            mu_lb = mu_lb.max(mu_lower(&m, &d));
        }
    }
    let mut alpha = if mu_ub > 0.0 {
        1.0 / mu_ub
    } else {
        f64::INFINITY
    };
    let mut alpha_upper = if mu_lb > 0.0 {
        1.0 / mu_lb
    } else {
        f64::INFINITY
    };
    if l.period.is_none() {
        // Strictly proper: S − I/2 → I/2 as ω → ∞, μ → 1/2.
        alpha = alpha.min(2.0);
        alpha_upper = alpha_upper.min(2.0);
    }
    Disk {
        alpha,
        alpha_upper: alpha_upper.max(alpha),
        frequency: w,
    }
}

/// The gain interval `[(1 − α/2)/(1 + α/2), (1 + α/2)/(1 − α/2)]` of a symmetric disk of size
/// `α` (`None` for the upper end when `α ≥ 2`).
pub fn gain_range(alpha: f64) -> (f64, Option<f64>) {
    let h = alpha / 2.0;
    if h >= 1.0 {
        (0.0, None)
    } else {
        ((1.0 - h) / (1.0 + h), Some((1.0 + h) / (1.0 - h)))
    }
}

/// The phase variation `±2 atan(α/2)` (deg) of a symmetric disk of size `α`.
pub fn phase_range_deg(alpha: f64) -> f64 {
    2.0 * (alpha / 2.0).atan().to_degrees()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rank_one_mu_is_the_sum_of_products() {
        // μ(a bᴴ) = Σ |aᵢ| |bᵢ| for diagonal complex perturbations.
        let a = [
            Complex::new(1.0, 2.0),
            Complex::new(-0.5, 0.1),
            Complex::new(0.3, -0.7),
        ];
        let b = [
            Complex::new(0.2, 0.0),
            Complex::new(1.5, -1.0),
            Complex::new(-0.4, 0.9),
        ];
        let m = CMat::from_fn(3, 3, |i, j| a[i] * b[j].conj());
        let want: f64 = (0..3).map(|i| a[i].norm() * b[i].norm()).sum();
        let (ub, lb) = mu_bounds(&m);
        assert!((ub - want).abs() < 1e-6 * want, "{ub} vs {want}");
        assert!((lb - want).abs() < 1e-6 * want, "{lb} vs {want}");
        assert!(sigma_max(&m) > want * 0.99);
    }

    #[test]
    fn diagonal_mu_is_the_largest_entry() {
        let m = CMat::from_diagonal(&DVector::from_vec(vec![
            Complex::new(0.3, 0.4),
            Complex::new(-2.0, 0.0),
            Complex::new(0.0, 1.0),
        ]));
        let (ub, lb) = mu_bounds(&m);
        assert!((ub - 2.0).abs() < 1e-12 && (lb - 2.0).abs() < 1e-12);
    }

    #[test]
    fn disk_ranges() {
        assert_eq!(gain_range(2.0), (0.0, None));
        let (lo, hi) = gain_range(1.0);
        assert!((lo - 1.0 / 3.0).abs() < 1e-15 && (hi.unwrap() - 3.0).abs() < 1e-15);
        assert!((phase_range_deg(2.0) - 90.0).abs() < 1e-12);
    }
}
