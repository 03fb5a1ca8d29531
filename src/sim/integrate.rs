//! Classical fixed-step Runge-Kutta 4.

use nalgebra::SVector;

/// One classical RK4 step of `ẋ = f(t, x)` from `(t, x)` with step `dt`.
///
/// `f` may fail (for example at a model singularity); the first failure is returned.
pub fn rk4_step<const N: usize, E>(
    mut f: impl FnMut(f64, &SVector<f64, N>) -> Result<SVector<f64, N>, E>,
    t: f64,
    x: &SVector<f64, N>,
    dt: f64,
) -> Result<SVector<f64, N>, E> {
    let half = 0.5 * dt;
    let k1 = f(t, x)?;
    let k2 = f(t + half, &(x + k1 * half))?;
    let k3 = f(t + half, &(x + k2 * half))?;
    let k4 = f(t + dt, &(x + k3 * dt))?;
    Ok(x + (k1 + (k2 + k3) * 2.0 + k4) * (dt / 6.0))
}
