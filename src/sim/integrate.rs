//! Classical fixed-step Runge-Kutta 4 for fallible right-hand sides (the tableau itself is
//! [`crate::lanes::rk4`]).

use crate::lanes::{Lanes, Mask};
use crate::model::{Model, TrigL};
use nalgebra::{SVector, Vector3, Vector4};

/// One classical RK4 step of `ẋ = f(t, x)` from `(t, x)` with step `dt`.
///
/// `f` may fail (for example at a model singularity); the first failure is returned (the
/// stages after it are not evaluated).
pub fn rk4_step<const N: usize, E>(
    mut f: impl FnMut(f64, &SVector<f64, N>) -> Result<SVector<f64, N>, E>,
    t: f64,
    x: &SVector<f64, N>,
    dt: f64,
) -> Result<SVector<f64, N>, E> {
    let times = crate::lanes::rk4_times(t, dt);
    let mut err = None;
    let next = crate::lanes::rk4(x, dt, |i, y| {
        if err.is_some() {
            return SVector::zeros();
        }
        f(times[i], y).unwrap_or_else(|e| {
            err = Some(e);
            SVector::zeros()
        })
    });
    match err {
        Some(e) => Err(e),
        None => Ok(next),
    }
}

/// The first failure of an RK4 step, per lane.
#[derive(Clone, Copy)]
pub struct StepFail<T: Lanes> {
    /// Lanes that hit the singularity (the scalar `ModelError::Singularity`).
    pub singular: Mask<T>,
    /// Lanes whose derivative was not finite first (`ModelError::NonFinite`).
    pub nonfinite: Mask<T>,
    /// The pitch of the stage state that was singular.
    pub theta: T,
}

/// One RK4 step ([`crate::lanes::rk4`]) of the design model with the held input `u` and the
/// external force `force(stage, y)` at each stage; `trig` is that of `x` (the first stage's).
/// The design-model plant of both engines: the scalar one at `f64`, the batched one in lanes.
#[inline(always)]
pub fn rk4_model<T: Lanes>(
    body: &Model<T>,
    trig: &TrigL<T>,
    x: &SVector<T, 12>,
    u: &Vector4<T>,
    dt: f64,
    mut force: impl FnMut(usize, &SVector<T, 12>) -> Vector3<T>,
) -> (SVector<T, 12>, StepFail<T>) {
    let none = crate::lanes::no_lanes::<T>();
    let mut fail = StepFail {
        singular: none,
        nonfinite: none,
        theta: T::zero(),
    };
    let next = crate::lanes::rk4(
        x,
        dt,
        #[inline(always)]
        |i, y| {
            let f = force(i, y);
            let t = if i == 0 { *trig } else { body.trig(y) };
            let (dx, sing, nonfin) = body.derivative(&t, y, u, &f);
            let fresh = !(fail.singular | fail.nonfinite);
            let s_new = sing & fresh;
            fail.theta = y[4].select(s_new, fail.theta);
            fail.singular = fail.singular | s_new;
            fail.nonfinite = fail.nonfinite | (nonfin & !sing & fresh);
            dx
        },
    );
    (next, fail)
}
