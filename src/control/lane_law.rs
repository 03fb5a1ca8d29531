//! The lanes-law seam: a control law evaluated for every lane of a batch at once
//! ([`LaneLaw`]), and the built-in one ([`BuiltinLaw`]: the energy-based law and linear
//! feedback, packed from each lane's [`Controller::law`]).
//!
//! The simulation engine ([`crate::sim::engine`]) flies a batch with a lanes law when it is
//! given one; otherwise it calls each lane's `dyn Controller` on that lane's state. A law
//! written outside the crate implements [`LaneLaw`] and is handed to the engine directly.

use crate::control::lanes::{EnergyL, LinearL};
use crate::control::{Controller, Law};
use crate::lanes::{Lanes, Mask, pack};
use crate::model::{Model, ThrustModel, TrigL};
use nalgebra::{SMatrix, SVector, Vector4};

/// The widest lane type the engines accept (the widest there is: [`crate::lanes::Lane4`]).
pub const MAX_LANES: usize = 4;

/// A control law over lanes: one vehicle per lane, each with its own design.
///
/// `trig` is the trigonometry of `x` (`TrigL::of(x)`, shared with the plant; the attitude's at
/// heading zero, `TrigL::attitude`, when neither the law nor the plant reads the heading's,
/// [`LaneLaw::reads_heading`]). The input is the generalized input `[u, τ_ψ, τ_θ, τ_φ]` of
/// each lane; the mask marks the lanes where the
/// law could not be evaluated (the engine stops them with `law-failed`, as it does for a
/// non-finite input).
pub trait LaneLaw<T: Lanes> {
    /// The input of every lane at `x` against the reference `x_ref`, and the failed lanes.
    fn control(
        &self,
        trig: &TrigL<T>,
        x: &SVector<T, 12>,
        x_ref: &SVector<T, 12>,
    ) -> (Vector4<T>, Mask<T>);
    /// The Lyapunov value of every lane, where the law defines one (default: none).
    fn lyapunov(
        &self,
        _trig: &TrigL<T>,
        _x: &SVector<T, 12>,
        _x_ref: &SVector<T, 12>,
    ) -> Option<T> {
        None
    }
    /// [`LaneLaw::control`] and [`LaneLaw::lyapunov`] at the same state `x` together: the
    /// input, the Lyapunov value and the failed lanes. The default calls the two; a law that
    /// shares their work overrides it (the engine calls this at each control sample, where it
    /// takes both).
    #[inline(always)]
    fn control_with_lyapunov(
        &self,
        trig: &TrigL<T>,
        x: &SVector<T, 12>,
        x_ref: &SVector<T, 12>,
    ) -> (Vector4<T>, Option<T>, Mask<T>) {
        let (u, fail) = self.control(trig, x, x_ref);
        (u, self.lyapunov(trig, x, x_ref), fail)
    }
    /// Whether the law reads the sines and cosines of `ψ` in `trig` (default: yes). A law
    /// that does not may be handed those of the attitude at heading zero
    /// ([`TrigL::attitude`]), which the engine then computes with one `sin_cos` fewer.
    fn reads_heading(&self) -> bool {
        true
    }
}

/// The built-in laws in lanes: the energy-based law or a linear feedback, one design per lane.
#[derive(Debug, Clone)]
pub enum BuiltinLaw<T: Lanes> {
    /// The energy-based law.
    Energy(EnergyL<T>),
    /// A linear feedback (LQR, pole placement, `linear`).
    Linear(LinearL<T>),
}

impl<T: Lanes> LaneLaw<T> for BuiltinLaw<T> {
    #[inline(always)]
    fn control(
        &self,
        t: &TrigL<T>,
        x: &SVector<T, 12>,
        xr: &SVector<T, 12>,
    ) -> (Vector4<T>, Mask<T>) {
        match self {
            BuiltinLaw::Energy(e) => e.control(t, x, xr),
            BuiltinLaw::Linear(l) => (
                l.control((t.s_psi, t.c_psi), x, xr),
                crate::lanes::no_lanes::<T>(),
            ),
        }
    }

    #[inline(always)]
    fn lyapunov(&self, t: &TrigL<T>, x: &SVector<T, 12>, xr: &SVector<T, 12>) -> Option<T> {
        match self {
            BuiltinLaw::Energy(e) => Some(e.lyapunov(t, x, xr)),
            BuiltinLaw::Linear(l) => l.lyapunov((t.s_psi, t.c_psi), x, xr),
        }
    }

    #[inline(always)]
    fn control_with_lyapunov(
        &self,
        t: &TrigL<T>,
        x: &SVector<T, 12>,
        xr: &SVector<T, 12>,
    ) -> (Vector4<T>, Option<T>, Mask<T>) {
        match self {
            BuiltinLaw::Energy(e) => {
                let (u, v, fail) = e.control_with_lyapunov(t, x, xr);
                (u, Some(v), fail)
            }
            BuiltinLaw::Linear(l) => {
                let (u, v) = l.control_with_lyapunov((t.s_psi, t.c_psi), x, xr);
                (u, v, crate::lanes::no_lanes::<T>())
            }
        }
    }

    /// Only with the `rigid-body` thrust model (the heading frame, docs/model.md §4.6): with
    /// the `paper` one neither law reads `ψ`'s sines and cosines ([`crate::model::Model::trig`]).
    fn reads_heading(&self) -> bool {
        let body = match self {
            BuiltinLaw::Energy(e) => &e.body,
            BuiltinLaw::Linear(l) => &l.body,
        };
        body.thrust_model == ThrustModel::RigidBody
    }
}

/// What the controllers of one lanes batch must share: the built-in law's form and its design
/// model's thrust model.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LawForm {
    /// The energy-based law.
    Energy(ThrustModel),
    /// A linear feedback, with or without a Lyapunov function.
    Linear {
        /// The design model's thrust model.
        thrust_model: ThrustModel,
        /// Whether it has `P` (LQR).
        lyapunov: bool,
    },
}

impl LawForm {
    /// The form of `c`'s law, or `None` when it has no lanes form ([`Law::Other`]).
    pub fn of(c: &dyn Controller) -> Option<LawForm> {
        match c.law() {
            Law::Energy(e) => Some(LawForm::Energy(e.lanes().body.thrust_model)),
            Law::Linear(l) => Some(LawForm::Linear {
                thrust_model: l.lanes().body.thrust_model,
                lyapunov: l.lanes().p.is_some(),
            }),
            Law::Other => None,
        }
    }
}

/// Models of up to `T::LANES` vehicles packed in lanes (`m(lane)`; one thrust model, lane 0's).
pub(crate) fn pack_model<T: Lanes>(m: impl Fn(usize) -> Model<f64>) -> Model<T> {
    let ms: [Model<f64>; MAX_LANES] = std::array::from_fn(|l| m(l.min(T::LANES - 1)));
    Model {
        mass: pack(|l| ms[l].mass),
        ixx: pack(|l| ms[l].ixx),
        iyy: pack(|l| ms[l].iyy),
        izz: pack(|l| ms[l].izz),
        g: pack(|l| ms[l].g),
        thrust_model: ms[0].thrust_model,
    }
}

fn pack_mat<T: Lanes, const R: usize, const C: usize>(
    n: usize,
    m: impl Fn(usize) -> SMatrix<f64, R, C>,
) -> SMatrix<T, R, C> {
    let ms: [SMatrix<f64, R, C>; MAX_LANES] = std::array::from_fn(|l| m(l.min(n - 1)));
    SMatrix::from_fn(|r, c| pack(|l| ms[l][(r, c)]))
}

/// Each lane's law of `controllers` (`n ≥ 1` of them; lanes past the end repeat the last) as
/// `get` reads it from [`Controller::law`]: `None` when one is not of that kind.
fn lane_laws<'c, L>(
    controllers: &[&'c dyn Controller],
    get: impl Fn(Law<'c>) -> Option<&'c L>,
) -> Option<[&'c L; MAX_LANES]> {
    let n = controllers.len();
    let first = get(controllers.first()?.law())?;
    let mut out = [first; MAX_LANES];
    for (l, o) in out.iter_mut().enumerate().skip(1) {
        *o = get(controllers[l.min(n - 1)].law())?;
    }
    Some(out)
}

impl<T: Lanes> BuiltinLaw<T> {
    /// The laws of `controllers` (one per lane; lanes past the end repeat the last), packed in
    /// lanes: `None` when one has no lanes form, or when they differ in [`LawForm`].
    pub fn pack(controllers: &[&dyn Controller]) -> Option<BuiltinLaw<T>> {
        let n = controllers.len();
        if n == 0 || n > T::LANES {
            return None;
        }
        let f0 = LawForm::of(controllers[0])?;
        for c in controllers {
            if LawForm::of(*c)? != f0 {
                return None;
            }
        }
        Some(match f0 {
            LawForm::Energy(_) => {
                let es = lane_laws(controllers, |law| match law {
                    Law::Energy(e) => Some(e.lanes()),
                    _ => None,
                })?;
                let e = |l: usize| es[l];
                BuiltinLaw::Energy(EnergyL {
                    body: pack_model(|l| e(l).body),
                    p: pack_mat(n, |l| e(l).p),
                    p21: pack_mat(n, |l| e(l).p21),
                    p22: pack_mat(n, |l| e(l).p22),
                    r_inv: pack_mat(n, |l| e(l).r_inv),
                    k_e: pack(|l| e(l).k_e),
                })
            }
            LawForm::Linear { lyapunov, .. } => {
                let fs = lane_laws(controllers, |law| match law {
                    Law::Linear(f) => Some(f.lanes()),
                    _ => None,
                })?;
                let f = |l: usize| fs[l];
                let p = if lyapunov {
                    let p0 = fs[0].p?;
                    Some(pack_mat(n, |l| f(l).p.unwrap_or(p0)))
                } else {
                    None
                };
                BuiltinLaw::Linear(LinearL {
                    body: pack_model(|l| f(l).body),
                    k: pack_mat(n, |l| f(l).k),
                    u0: pack_mat(n, |l| f(l).u0),
                    p,
                })
            }
        })
    }
}
