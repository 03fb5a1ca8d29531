//! Dense numerics that no trustworthy crate offers: the continuous algebraic Riccati equation,
//! LQR, Lyapunov equations and pole placement. All on `nalgebra`'s dynamic matrices (these run
//! once per design, never inside a simulation step).

pub mod place;
pub mod riccati;

use nalgebra::{Complex, DMatrix};

/// Eigenvalues of a real square matrix, sorted by real part then imaginary part.
pub fn eigenvalues(a: &DMatrix<f64>) -> Vec<Complex<f64>> {
    let mut ev: Vec<Complex<f64>> = a.clone().complex_eigenvalues().iter().copied().collect();
    ev.sort_by(|x, y| x.re.total_cmp(&y.re).then(x.im.total_cmp(&y.im)));
    ev
}

/// Largest absolute asymmetry `max |a_ij - a_ji|` relative to `max |a_ij|` (0 for a zero matrix).
pub fn relative_asymmetry(a: &DMatrix<f64>) -> f64 {
    let scale = a.amax();
    if scale == 0.0 {
        return 0.0;
    }
    (a - a.transpose()).amax() / scale
}

/// Smallest eigenvalue of the symmetric part of `a`.
pub fn min_symmetric_eigenvalue(a: &DMatrix<f64>) -> f64 {
    let s = (a + a.transpose()) * 0.5;
    s.symmetric_eigenvalues().iter().copied().fold(f64::INFINITY, f64::min)
}
