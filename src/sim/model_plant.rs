//! The design model as a plant in lanes ([`ModelPlant`]): the Euler-Lagrange model of
//! `docs/model.md` §2 of each lane (its own mass and inertia), each lane's own wind field and
//! aerodynamic force, stepped by the one RK4 of the model ([`crate::sim::integrate`]'s
//! `rk4_model`, the same code at every lane width).

use crate::control::lane_law::{MAX_LANES, pack_model};
use crate::control::{BodyState, Command, CommandKind, Observation};
use crate::lanes::{Lanes, all_finite, bit, pack};
use crate::model::{Input, Model, Quadrotor, State, ThrustModel, TrigL};
use crate::plant::seam::{Held, LanePlant, MODEL_ACCEPTS, StateL, StepError, Stepped};
use crate::wind::{Aero, AeroL, WindField};
use nalgebra::{Vector3, Vector4};

/// Which of the air velocities at `t`, `t + dt/2`, `t + dt` each RK4 stage sees.
const STAGE_WIND: [usize; 4] = [0, 1, 1, 2];

/// The generalized input `[u, τ_ψ, τ_θ, τ_φ] = [thrust, W(η)ᵀ τ_B]` of a body wrench at the
/// attitude of the Euler state `x` (no inverse: defined at every attitude).
pub fn wrench_to_generalized(thrust: f64, moment: &Vector3<f64>, x: &State) -> Input {
    let tau = crate::model::body_to_generalized_torque(&Vector3::new(x[3], x[4], x[5]), moment);
    Input::new(thrust, tau[0], tau[1], tau[2])
}

/// What the vehicles of one [`ModelPlant`] must share: the plant's thrust model and the kind
/// of aerodynamic force (each lane has its own coefficients).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ModelKey {
    thrust_model: ThrustModel,
    aero: std::mem::Discriminant<Aero>,
}

impl ModelKey {
    /// The key of a vehicle flying `model` in `aero`.
    pub fn of(model: &Quadrotor, aero: &Aero) -> ModelKey {
        ModelKey {
            thrust_model: model.thrust_model,
            aero: std::mem::discriminant(aero),
        }
    }

    /// `Ok` when `other` may share a plant with `self`, else what differs.
    pub fn matches(&self, other: &ModelKey) -> Result<(), &'static str> {
        if self.thrust_model != other.thrust_model {
            return Err("the thrust model");
        }
        if self.aero != other.aero {
            return Err("the aerodynamic force's kind");
        }
        Ok(())
    }
}

/// The design model of up to `T::LANES` vehicles in lanes, each with its own wind field and
/// aerodynamic force: the plant's held command is its generalized input. At `T = f64` it is
/// [`crate::sim::Plant`] flown alone, to the bit.
pub struct ModelPlant<'a, T: Lanes> {
    body: Model<T>,
    aero: AeroL<T>,
    n: usize,
    models: [&'a Quadrotor; MAX_LANES],
    winds: [&'a dyn WindField; MAX_LANES],
}

impl<'a, T: Lanes> ModelPlant<'a, T> {
    /// The plant of `(model, wind, aero)` per lane (lanes past the end repeat the last): an
    /// error names what the vehicles differ in ([`ModelKey`]), or says there are none or more
    /// than `T::LANES`.
    pub fn new(
        parts: &[(&'a Quadrotor, &'a dyn WindField, &'a Aero)],
    ) -> Result<ModelPlant<'a, T>, &'static str> {
        let n = parts.len();
        if n == 0 {
            return Err("nothing: no vehicle");
        }
        if n > T::LANES {
            return Err("number: more vehicles than lanes");
        }
        let k0 = ModelKey::of(parts[0].0, parts[0].2);
        for (m, _, a) in parts {
            k0.matches(&ModelKey::of(m, a))?;
        }
        let lane = |l: usize| l.min(n - 1);
        let body = pack_model(|l| *parts[lane(l)].0);
        let aero = match parts[0].2 {
            Aero::None => AeroL::None,
            Aero::Quadratic { .. } => AeroL::Quadratic(pack(|l| match parts[lane(l)].2.lanes() {
                AeroL::Quadratic(k) => k,
                _ => 0.0,
            })),
            Aero::Linear { .. } => AeroL::Linear(pack(|l| match parts[lane(l)].2.lanes() {
                AeroL::Linear(k) => k,
                _ => 0.0,
            })),
        };
        Ok(ModelPlant {
            body,
            aero,
            n,
            models: std::array::from_fn(|l| parts[lane(l)].0),
            winds: std::array::from_fn(|l| parts[lane(l)].1),
        })
    }

    /// The plant of one vehicle (at any lane type: every lane flies it).
    pub fn single(
        model: &'a Quadrotor,
        wind: &'a dyn WindField,
        aero: &'a Aero,
    ) -> ModelPlant<'a, T> {
        ModelPlant {
            body: pack_model(|_| *model),
            aero: match aero.lanes() {
                AeroL::None => AeroL::None,
                AeroL::Quadratic(k) => AeroL::Quadratic(T::splat(k)),
                AeroL::Linear(k) => AeroL::Linear(T::splat(k)),
            },
            n: 1,
            models: [model; MAX_LANES],
            winds: [wind; MAX_LANES],
        }
    }

    /// The aerodynamic force in lanes.
    pub fn aero(&self) -> AeroL<T> {
        self.aero
    }

    /// The models in lanes.
    pub fn body(&self) -> &Model<T> {
        &self.body
    }

    /// The air velocity of every lane at `t` (lanes past the last copy it).
    #[inline]
    fn winds_at(&self, t: f64) -> [Vector3<f64>; MAX_LANES] {
        let mut w = [Vector3::zeros(); MAX_LANES];
        let n = self.n;
        for (l, f) in self.winds.iter().enumerate().take(n) {
            w[l] = f.velocity(t);
        }
        for l in n..T::LANES {
            w[l] = w[n - 1];
        }
        w
    }
}

#[inline(always)]
fn packed<T: Lanes>(ws: &[Vector3<f64>; MAX_LANES]) -> Vector3<T> {
    Vector3::from_fn(|i, _| pack(|l| ws[l][i]))
}

impl<T: Lanes> LanePlant<T> for ModelPlant<'_, T> {
    type X = State;
    type XL = StateL<T>;
    type Command = Input;
    type CommandL = Vector4<T>;
    const USES_TRIG: bool = true;
    const USES_WIND: bool = true;
    const HOLDS_INPUT: bool = true;

    fn lanes(&self) -> usize {
        self.n
    }

    crate::plant::seam::vector_lanes!();

    #[inline(always)]
    fn observe(&self, x: &StateL<T>) -> StateL<T> {
        *x
    }

    fn observe_body(&self, _l: usize, x: &State) -> BodyState {
        BodyState::of_euler(x)
    }

    fn hover_input(&self, l: usize) -> Input {
        self.models[l].hover_input()
    }

    fn initial_command(&self, l: usize) -> Input {
        self.models[l].hover_input()
    }

    fn pack_commands(&self, c: &[Input]) -> Vector4<T> {
        Vector4::from_fn(|i, _| pack(|l| c[l.min(c.len() - 1)][i]))
    }

    #[inline]
    fn hold(&self, held: &mut Vector4<T>, l: usize, c: &Input) {
        for i in 0..4 {
            held[i].replace(l, c[i]);
        }
    }

    #[inline(always)]
    fn hold_input(&self, held: &mut Vector4<T>, u: &Vector4<T>) {
        *held = *u;
    }

    /// Generalized forces as they are, and a body wrench as `τ_η = W(η)ᵀ τ_B` at the attitude
    /// seen.
    #[inline]
    fn apply(&self, _l: usize, _t: f64, cmd: &Command, seen: &Observation) -> Option<Held<Input>> {
        let u = match cmd {
            Command::Generalized(u) => *u,
            Command::Wrench { thrust, moment } => {
                wrench_to_generalized(*thrust, moment, &seen.euler)
            }
            Command::RotorSpeeds(_) => return None,
        };
        Some(Held {
            command: u,
            input: u,
            saturated: false,
        })
    }

    fn accepts(&self) -> &'static [CommandKind] {
        MODEL_ACCEPTS
    }

    fn has_euler_state(&self) -> bool {
        true
    }

    fn euler_free(&self, _l: usize) -> bool {
        false
    }

    #[inline(always)]
    fn step(
        &self,
        t: f64,
        x: &StateL<T>,
        trig: Option<&TrigL<T>>,
        held: &Vector4<T>,
        dt: f64,
        wind_now: &[Vector3<f64>; MAX_LANES],
        _active: &[bool; MAX_LANES],
    ) -> Stepped<StateL<T>> {
        let trig = trig.copied().unwrap_or_else(|| self.body.trig(x));
        let end = self.winds_at(t + dt);
        let winds = [
            packed(wind_now),
            packed(&self.winds_at(t + 0.5 * dt)),
            packed(&end),
        ];
        let (next, fail) =
            crate::sim::integrate::rk4_model(&self.body, &trig, x, held, dt, |i, y| {
                self.aero
                    .force(&winds[STAGE_WIND[i]], &Vector3::new(y[6], y[7], y[8]))
            });
        let finite = all_finite(&next);
        let mut failed = [None; MAX_LANES];
        for (l, f) in failed.iter_mut().enumerate().take(self.n) {
            if bit::<T>(fail.singular, l) {
                *f = Some(StepError::Singularity {
                    theta: fail.theta.extract(l),
                });
            } else if bit::<T>(fail.nonfinite, l) || !bit::<T>(finite, l) {
                *f = Some(StepError::Diverged);
            }
        }
        Stepped {
            next,
            failed,
            wind_end: Some(end),
        }
    }

    #[inline(always)]
    fn energy(&self, x: &StateL<T>, trig: Option<&TrigL<T>>) -> T {
        match trig {
            Some(t) => self.body.energy(t, x),
            None => self.body.energy(&self.body.trig(x), x),
        }
    }

    /// Only with the `rigid-body` thrust model: the model's derivative and energy read `ψ`'s
    /// sines and cosines with no other ([`Model::trig`]).
    fn reads_heading(&self) -> bool {
        self.body.thrust_model == ThrustModel::RigidBody
    }

    fn lane_energy(&self, l: usize, x: &State) -> f64 {
        self.models[l].energy_of(x)
    }

    #[inline]
    fn wind(&self, l: usize, t: f64) -> Vector3<f64> {
        self.winds[l].velocity(t)
    }
}
