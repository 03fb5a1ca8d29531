//! The rigid body as a plant in lanes ([`BodyLanes`]): up to `T::LANES` rigid-body plants
//! flown together by the one simulation loop, their step in SIMD lanes ([`RigidBodyL`],
//! `docs/model.md` §8.1) and everything a control sample decides lane by lane in each lane's
//! own scalar plant (the allocator and the saturation policy, an open-loop rotor schedule, the
//! rotor log and tally). With rotors it is [`RigidBodyLanes`] (over [`RigidBodyPlant`]s, the
//! step [`RigidBodyL::step_in`]); with `[plant] actuation = "wrench"` it is [`WrenchBodyLanes`]
//! (over [`WrenchBodyPlant`]s, [`RigidBodyL::step_wrench`]). Each lane gets the numbers of its
//! plant flown alone through [`PerLane`], bit for bit: the same IEEE operations in the same
//! order. [`fly_bodies`] is the one place that picks it for a batch (bodies of one
//! [`RigidBodyKey`]) or falls back to [`PerLane`].

use crate::control::lane_law::MAX_LANES;
use crate::control::{BodyState, Command, CommandKind, Observation};
use crate::lanes::{Lanes, all_finite, bit, lane as lane_of, pack};
use crate::model::{Input, State, TrigL};
use crate::plant::seam::{
    Held, LanePlant, ROTORS_ACCEPTS, StateL, StepError, Stepped, WRENCH_ACCEPTS, scalar_lane_hooks,
};
use crate::plant::{
    MixedBodies, PerLane, PlantState, PlantStateL, RigidBody, RigidBodyKey, RigidBodyL,
    SaturationPolicy, Wrench, omega_body, position, quaternion, to_euler_state, velocity,
};
use crate::sim::engine::{self, Flight, Unsupported};
use crate::sim::wrench_to_generalized;
use crate::sim::{Dynamics, Outcome, RotorSample, SampleSink, Simulation};
use crate::wind::{Aero, AeroForce, AeroL, WindField};
use nalgebra::{Vector3, Vector4};

/// Which of the air velocities at `t`, `t + dt/2`, `t + dt` each RK4 stage sees.
const STAGE_WIND: [usize; 4] = [0, 1, 1, 2];

/// The world-frame aerodynamic force of the lanes: one [`Aero`] kind shared by every lane
/// (evaluated in lanes), or each lane's own [`AeroForce`] on its own lane.
#[derive(Clone, Copy)]
enum AirForce<T> {
    Shared(AeroL<T>),
    PerLane,
}

/// The rotor-level rigid body of [`crate::plant`] as a simulated plant: the controller's
/// generalized input is allocated to rotor speed commands at each control sample
/// (`τ_B = W(η)⁻ᵀ τ_η` at the attitude the controller saw, then [`SaturationPolicy`]), held,
/// and the 17-entry state is integrated by RK4 with the wind, the body's own drag and the
/// scenario's world-frame aerodynamic force ([`AeroForce`], on the air velocity relative to the
/// body's velocity) evaluated at every stage; the motor lag is integrated in closed form
/// ([`RigidBody::step_in`]).
pub struct RigidBodyPlant<'a> {
    /// The body.
    pub body: &'a RigidBody,
    /// The air velocity field.
    pub wind: &'a dyn WindField,
    /// The world-frame aerodynamic force.
    pub aero: &'a dyn AeroForce,
    /// How limited requests are resolved.
    pub saturation: SaturationPolicy,
    /// An open-loop rotor speed schedule `[t, Ω₁, Ω₂, Ω₃, Ω₄]` that replaces the allocation
    /// (each row held from its time; hover speeds before the first).
    pub rotor_schedule: Option<&'a [[f64; 5]]>,
}

/// The scheduled values in force at `t`: the last row whose time is `≤ t + 1e-9` s, or `None`
/// before the first row.
pub fn scheduled(rows: &[[f64; 5]], t: f64) -> Option<[f64; 4]> {
    rows.iter()
        .take_while(|r| r[0] <= t + 1e-9)
        .last()
        .map(|r| [r[1], r[2], r[3], r[4]])
}

impl RigidBodyPlant<'_> {
    fn rotor_power(&self, speeds: &[f64; 4]) -> f64 {
        let k = self.body.vehicle().rotors.k_torque;
        speeds.iter().map(|w| k * w * w * w).sum()
    }
}

/// The body view of a rigid-body state: position, velocity, `R(q)` and `ω_B`.
pub fn body_state(x: &PlantState) -> BodyState {
    BodyState {
        p: position(x),
        v: velocity(x),
        r: quaternion(x).to_rotation_matrix().into_inner(),
        omega: omega_body(x),
    }
}

/// The [`Dynamics`] methods both rigid-body plants answer from the body and its wind alone:
/// the Euler and body views of the 17-entry state (which is not in Euler angles), its
/// finiteness, the body's energy and the air velocity.
macro_rules! body_views {
    () => {
        fn observe(&self, x: &PlantState) -> State {
            to_euler_state(x)
        }

        fn has_euler_state(&self) -> bool {
            false
        }

        fn observe_body(&self, x: &PlantState) -> BodyState {
            body_state(x)
        }

        fn is_finite(x: &PlantState) -> bool {
            x.iter().all(|v| v.is_finite())
        }

        fn energy(&self, x: &PlantState) -> f64 {
            self.body.energy(x)
        }

        fn wind(&self, t: f64) -> Vector3<f64> {
            self.wind.velocity(t)
        }
    };
}

impl Dynamics for RigidBodyPlant<'_> {
    type X = PlantState;
    type Command = [f64; 4];

    body_views!();

    fn accepts(&self) -> &'static [CommandKind] {
        ROTORS_ACCEPTS
    }

    /// Generalized forces as today ([`Dynamics::command`]); a body wrench through the
    /// allocator with the saturation policy; rotor speeds clamped to `[Ω_min, Ω_max]`. The
    /// recorded input is the request as generalized forces at the attitude seen.
    fn apply(&self, t: f64, cmd: &Command, seen: &Observation) -> Option<Held<[f64; 4]>> {
        if self.rotor_schedule.is_some() {
            return self.command(t, &self.hover_input(), &seen.euler);
        }
        match cmd {
            Command::Generalized(u) => self.command(t, u, &seen.euler),
            Command::Wrench { thrust, moment } => {
                let w = Wrench::new(*thrust, moment[0], moment[1], moment[2]);
                let a = self
                    .body
                    .allocator()
                    .allocate_body(&w, self.saturation)
                    .ok()?;
                Some(Held {
                    command: a.rotor_speeds,
                    input: wrench_to_generalized(*thrust, moment, &seen.euler),
                    saturated: a.limited,
                })
            }
            Command::RotorSpeeds(w) => {
                let clamped = self.body.clamp_command(w);
                let f = self.body.vehicle().rotors.wrench_of_speeds(&clamped);
                Some(Held {
                    command: *w,
                    input: wrench_to_generalized(
                        f[0],
                        &Vector3::new(f[1], f[2], f[3]),
                        &seen.euler,
                    ),
                    saturated: clamped != *w,
                })
            }
        }
    }

    fn hover_input(&self) -> Input {
        Input::new(self.body.vehicle().weight(), 0.0, 0.0, 0.0)
    }

    fn initial_command(&self) -> [f64; 4] {
        self.body.hover_rotor_speeds()
    }

    fn command(&self, t: f64, u: &Input, seen: &State) -> Option<Held<[f64; 4]>> {
        let eta = Vector3::new(seen[3], seen[4], seen[5]);
        match self.rotor_schedule {
            Some(rows) => {
                let cmd = scheduled(rows, t).unwrap_or_else(|| self.body.hover_rotor_speeds());
                let clamped = self.body.clamp_command(&cmd);
                let w = self.body.vehicle().rotors.wrench_of_speeds(&clamped);
                let tau =
                    crate::model::body_to_generalized_torque(&eta, &Vector3::new(w[1], w[2], w[3]));
                Some(Held {
                    command: cmd,
                    input: Input::new(w[0], tau[0], tau[1], tau[2]),
                    saturated: clamped != cmd,
                })
            }
            None => {
                let a = self
                    .body
                    .allocator()
                    .allocate(u, &eta, self.saturation)
                    .ok()?;
                Some(Held {
                    command: a.rotor_speeds,
                    input: *u,
                    saturated: a.limited,
                })
            }
        }
    }

    fn step(
        &self,
        t: f64,
        x: &PlantState,
        cmd: &[f64; 4],
        dt: f64,
    ) -> Result<PlantState, StepError> {
        Ok(self.body.step_in(t, x, cmd, dt, |s, y| {
            let w = self.wind.velocity(s);
            (w, self.aero.force(&w, &velocity(y)))
        }))
    }

    /// A rotor-speed schedule needs no Euler angles (the body has none).
    fn euler_free(&self) -> bool {
        self.rotor_schedule.is_some()
    }

    fn has_rotors(&self) -> bool {
        true
    }

    fn rotors(&self, x: &PlantState, cmd: &[f64; 4], saturated: bool) -> Option<RotorSample> {
        Some(RotorSample {
            speeds: self.body.acting_speeds(x, cmd),
            commands: *cmd,
            saturated,
            quaternion: [x[6], x[7], x[8], x[9]],
        })
    }

    fn step_rotor_energy(&self, x: &PlantState, next: &PlantState, cmd: &[f64; 4], dt: f64) -> f64 {
        0.5 * dt
            * (self.rotor_power(&self.body.acting_speeds(x, cmd))
                + self.rotor_power(&self.body.acting_speeds(next, cmd)))
    }
}

/// The rigid body of [`crate::plant`] with `[plant] actuation = "wrench"`: the commanded
/// collective thrust and body moments act on the body as they are (no rotors, no saturation,
/// the thrust may be negative), held over each control period; generalized forces are mapped
/// to body moments by `τ_B = W(η)⁻ᵀ τ_η` at the attitude seen. Wind, frame drag and the
/// world-frame aerodynamic force as for [`RigidBodyPlant`]; the rotor entries of the state
/// stay as they start.
pub struct WrenchBodyPlant<'a> {
    /// The body.
    pub body: &'a RigidBody,
    /// The air velocity field.
    pub wind: &'a dyn WindField,
    /// The world-frame aerodynamic force.
    pub aero: &'a dyn AeroForce,
}

impl Dynamics for WrenchBodyPlant<'_> {
    type X = PlantState;
    type Command = Wrench;

    body_views!();

    fn accepts(&self) -> &'static [CommandKind] {
        WRENCH_ACCEPTS
    }

    fn hover_input(&self) -> Input {
        Input::new(self.body.vehicle().weight(), 0.0, 0.0, 0.0)
    }

    fn initial_command(&self) -> Wrench {
        Wrench::new(self.body.vehicle().weight(), 0.0, 0.0, 0.0)
    }

    fn command(&self, _t: f64, u: &Input, seen: &State) -> Option<Held<Wrench>> {
        let eta = Vector3::new(seen[3], seen[4], seen[5]);
        let tau = crate::plant::rotors::generalized_to_body(&Vector3::new(u[1], u[2], u[3]), &eta)
            .ok()?;
        Some(Held {
            command: Wrench::new(u[0], tau[0], tau[1], tau[2]),
            input: *u,
            saturated: false,
        })
    }

    fn apply(&self, t: f64, cmd: &Command, seen: &Observation) -> Option<Held<Wrench>> {
        match cmd {
            Command::Generalized(u) => self.command(t, u, &seen.euler),
            Command::Wrench { thrust, moment } => Some(Held {
                command: Wrench::new(*thrust, moment[0], moment[1], moment[2]),
                input: wrench_to_generalized(*thrust, moment, &seen.euler),
                saturated: false,
            }),
            Command::RotorSpeeds(_) => None,
        }
    }

    fn step(&self, t: f64, x: &PlantState, cmd: &Wrench, dt: f64) -> Result<PlantState, StepError> {
        Ok(self.body.step_wrench(t, x, cmd, dt, |s, y| {
            let w = self.wind.velocity(s);
            (w, self.aero.force(&w, &velocity(y)))
        }))
    }
}

/// What the four numbers a rigid-body plant holds between control samples are.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum HeldKind {
    /// Rotor speed commands (rad/s), stepped by [`RigidBodyL::step_in`].
    RotorSpeeds,
    /// A body wrench `[u, τ_x, τ_y, τ_z]` acting as it is, stepped by
    /// [`RigidBodyL::step_wrench`].
    Wrench,
}

/// A scalar rigid-body plant whose step [`BodyLanes`] takes in lanes: its body, wind and
/// aerodynamic force, and its held command as four numbers of kind [`LanesBody::HELD`].
pub trait LanesBody<'a>: Dynamics<X = PlantState> {
    /// What the held command's four numbers are (which kernel of [`RigidBodyL`] steps it).
    const HELD: HeldKind;
    /// The body, the air velocity field and the world-frame aerodynamic force.
    fn parts(&self) -> (&'a RigidBody, &'a dyn WindField, &'a dyn AeroForce);
    /// The held command's four numbers.
    fn entries(c: &Self::Command) -> [f64; 4];
}

impl<'a> LanesBody<'a> for RigidBodyPlant<'a> {
    const HELD: HeldKind = HeldKind::RotorSpeeds;

    fn parts(&self) -> (&'a RigidBody, &'a dyn WindField, &'a dyn AeroForce) {
        (self.body, self.wind, self.aero)
    }

    #[inline(always)]
    fn entries(c: &[f64; 4]) -> [f64; 4] {
        *c
    }
}

impl<'a> LanesBody<'a> for WrenchBodyPlant<'a> {
    const HELD: HeldKind = HeldKind::Wrench;

    fn parts(&self) -> (&'a RigidBody, &'a dyn WindField, &'a dyn AeroForce) {
        (self.body, self.wind, self.aero)
    }

    #[inline(always)]
    fn entries(c: &Vector4<f64>) -> [f64; 4] {
        [c[0], c[1], c[2], c[3]]
    }
}

/// The rigid bodies of up to `T::LANES` vehicles, one per lane, each with its own wind,
/// aerodynamic force and (with rotors) saturation policy and rotor schedule; the bodies must
/// share a [`RigidBodyKey`]. Lanes past the last vehicle repeat it.
pub struct BodyLanes<'a, T: Lanes, P> {
    body: RigidBodyL<T>,
    air: AirForce<T>,
    plants: Vec<P>,
    _parts: std::marker::PhantomData<&'a ()>,
}

/// The rigid body with rotors in lanes.
pub type RigidBodyLanes<'a, T> = BodyLanes<'a, T, RigidBodyPlant<'a>>;
/// The rigid body with `[plant] actuation = "wrench"` in lanes.
pub type WrenchBodyLanes<'a, T> = BodyLanes<'a, T, WrenchBodyPlant<'a>>;

impl<'a, T: Lanes, P: LanesBody<'a>> BodyLanes<'a, T, P> {
    /// The plants of the lanes, stepped in lanes with the motor lag's factors cached for steps
    /// of `dt`. `aeros`, when given, names each plant's aerodynamic force as an [`Aero`] (the
    /// same objects as the plants', in order): when they are one kind, the force is evaluated
    /// in lanes ([`AeroL`]); otherwise (or not given) each lane calls its own. Fails when there
    /// are no plants, more than `T::LANES`, or bodies whose keys differ ([`MixedBodies`]).
    pub fn new(
        plants: Vec<P>,
        aeros: Option<&[&'a Aero]>,
        dt: f64,
    ) -> Result<BodyLanes<'a, T, P>, MixedBodies> {
        let bodies: Vec<&RigidBody> = plants.iter().map(|p| p.parts().0).collect();
        let body = RigidBodyL::<T>::pack(&bodies)?;
        Ok(Self::of(body, plants, aeros, dt))
    }

    /// The lanes of `plants` stepped by `body` (their bodies in lanes).
    fn of(
        body: RigidBodyL<T>,
        plants: Vec<P>,
        aeros: Option<&[&'a Aero]>,
        dt: f64,
    ) -> BodyLanes<'a, T, P> {
        let air = aeros
            .and_then(|a| shared_aero::<T, P>(&plants, a))
            .map_or(AirForce::PerLane, AirForce::Shared);
        BodyLanes {
            body: body.with_step(dt),
            air,
            plants,
            _parts: std::marker::PhantomData,
        }
    }

    /// The plant of lane `l` (lanes past the last vehicle: the last).
    #[inline]
    fn plant(&self, l: usize) -> &P {
        &self.plants[l.min(self.plants.len() - 1)]
    }

    /// Whether the aerodynamic force is evaluated in lanes (the lanes share one [`Aero`] kind).
    pub fn shares_aero(&self) -> bool {
        matches!(self.air, AirForce::Shared(_))
    }

    /// The air velocity of every lane at `t` (lanes past the last copy it).
    #[inline]
    fn winds_at(&self, t: f64) -> [Vector3<f64>; MAX_LANES] {
        let mut w = [Vector3::zeros(); MAX_LANES];
        let n = self.plants.len();
        for (l, p) in self.plants.iter().enumerate() {
            w[l] = p.parts().1.velocity(t);
        }
        for l in n..T::LANES {
            w[l] = w[n - 1];
        }
        w
    }

    /// The world-frame aerodynamic force of every lane in the air velocities `ws` at the stage
    /// state `y`.
    #[inline(always)]
    fn force(
        &self,
        ws: &[Vector3<f64>; MAX_LANES],
        w: &Vector3<T>,
        y: &PlantStateL<T>,
    ) -> Vector3<T> {
        match self.air {
            AirForce::Shared(a) => a.force(w, &Vector3::new(y[3], y[4], y[5])),
            AirForce::PerLane => {
                let f: [Vector3<f64>; MAX_LANES] = std::array::from_fn(|l| {
                    if l < T::LANES {
                        let v = Vector3::new(y[3].extract(l), y[4].extract(l), y[5].extract(l));
                        self.plant(l).parts().2.force(&ws[l], &v)
                    } else {
                        Vector3::zeros()
                    }
                });
                packed(&f)
            }
        }
    }

    /// The air of RK4 stage `i` (0 to 3) at the stage state `y`: the air velocity in lanes and
    /// the world-frame aerodynamic force, from the air velocities `ws` at `t`, `t + dt/2`,
    /// `t + dt` (`winds` the same in lanes).
    #[inline(always)]
    fn stage_air(
        &self,
        ws: &[&[Vector3<f64>; MAX_LANES]; 3],
        winds: &[Vector3<T>; 3],
        i: usize,
        y: &PlantStateL<T>,
    ) -> (Vector3<T>, Vector3<T>) {
        let s = STAGE_WIND[i];
        (winds[s], self.force(ws[s], &winds[s], y))
    }
}

/// The [`AeroL`] of the lanes when `aeros` are the plants' own forces (by address) and of one
/// kind, else `None`.
fn shared_aero<'a, T: Lanes, P: LanesBody<'a>>(plants: &[P], aeros: &[&Aero]) -> Option<AeroL<T>> {
    if aeros.len() != plants.len()
        || !plants
            .iter()
            .zip(aeros)
            .all(|(p, a)| std::ptr::addr_eq(p.parts().2 as *const dyn AeroForce, *a as *const Aero))
    {
        return None;
    }
    let n = aeros.len();
    let k = |l: usize| aeros[l.min(n - 1)].lanes();
    match aeros[0].lanes() {
        AeroL::None => aeros
            .iter()
            .all(|a| matches!(a, Aero::None))
            .then_some(AeroL::None),
        AeroL::Quadratic(_) => aeros
            .iter()
            .all(|a| matches!(a, Aero::Quadratic { .. }))
            .then(|| {
                AeroL::Quadratic(pack(|l| match k(l) {
                    AeroL::Quadratic(c) => c,
                    _ => f64::NAN,
                }))
            }),
        AeroL::Linear(_) => aeros
            .iter()
            .all(|a| matches!(a, Aero::Linear { .. }))
            .then(|| {
                AeroL::Linear(pack(|l| match k(l) {
                    AeroL::Linear(c) => c,
                    _ => f64::NAN,
                }))
            }),
    }
}

#[inline(always)]
fn packed<T: Lanes>(ws: &[Vector3<f64>; MAX_LANES]) -> Vector3<T> {
    Vector3::from_fn(|i, _| pack(|l| ws[l][i]))
}

impl<'a, P: LanesBody<'a>> BodyLanes<'a, f64, P> {
    /// One plant flown alone, at lane width 1: the kernel of a batch at `T = f64` (`aero` is
    /// the plant's own aerodynamic force, evaluated as in a batch of one kind).
    pub fn one(plant: P, aero: &'a Aero, dt: f64) -> BodyLanes<'a, f64, P> {
        let body = RigidBodyL::of(plant.parts().0);
        Self::of(body, vec![plant], Some(std::slice::from_ref(&aero)), dt)
    }
}

impl<'a, T: Lanes, P: LanesBody<'a>> LanePlant<T> for BodyLanes<'a, T, P> {
    type X = PlantState;
    type XL = PlantStateL<T>;
    type Command = P::Command;
    type CommandL = [T; 4];
    const USES_WIND: bool = true;

    fn lanes(&self) -> usize {
        self.plants.len()
    }

    crate::plant::seam::vector_lanes!();

    /// Each lane's Euler view by its plant's own scalar code (it needs `asin` and `atan2`).
    #[inline]
    fn observe(&self, x: &PlantStateL<T>) -> StateL<T> {
        let e: [crate::model::State; MAX_LANES] = std::array::from_fn(|l| {
            if l < T::LANES {
                self.plant(l).observe(&lane_of(x, l))
            } else {
                crate::model::State::zeros()
            }
        });
        StateL::from_fn(|i, _| pack(|l| e[l][i]))
    }

    fn pack_commands(&self, c: &[P::Command]) -> [T; 4] {
        let e: [[f64; 4]; MAX_LANES] = std::array::from_fn(|l| P::entries(&c[l.min(c.len() - 1)]));
        std::array::from_fn(|i| pack(|l| e[l][i]))
    }

    #[inline]
    fn hold(&self, held: &mut [T; 4], l: usize, c: &P::Command) {
        for (h, v) in held.iter_mut().zip(P::entries(c)) {
            h.replace(l, v);
        }
    }

    // Each lane's own scalar plant decides: the allocator with its saturation policy, or its
    // rotor schedule; the rotor log and tally.
    scalar_lane_hooks!();

    #[inline(always)]
    fn step(
        &self,
        t: f64,
        x: &PlantStateL<T>,
        _trig: Option<&TrigL<T>>,
        held: &[T; 4],
        dt: f64,
        wind_now: &[Vector3<f64>; MAX_LANES],
        active: &[bool; MAX_LANES],
    ) -> Stepped<PlantStateL<T>> {
        let half = self.winds_at(t + 0.5 * dt);
        let end = self.winds_at(t + dt);
        let ws = [wind_now, &half, &end];
        let winds = [packed(wind_now), packed(&half), packed(&end)];
        let next = match P::HELD {
            HeldKind::RotorSpeeds => self.body.step_in(
                t,
                x,
                held,
                dt,
                #[inline(always)]
                |i, y| self.stage_air(&ws, &winds, i, y),
            ),
            HeldKind::Wrench => self.body.step_wrench(
                t,
                x,
                &Vector4::from(*held),
                dt,
                #[inline(always)]
                |i, y| self.stage_air(&ws, &winds, i, y),
            ),
        };
        let finite = all_finite(&next);
        let mut failed = [None; MAX_LANES];
        for (l, f) in failed.iter_mut().enumerate().take(self.plants.len()) {
            if active[l] && !bit::<T>(finite, l) {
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
    fn energy(&self, x: &PlantStateL<T>, _trig: Option<&TrigL<T>>) -> T {
        self.body.energy(x)
    }
}

/// Flies up to four rigid-body flights (one scalar plant each, `aeros` naming each plant's
/// aerodynamic force) together in [`crate::lanes::Lane4`] lanes: on [`BodyLanes`] when their
/// bodies share a [`RigidBodyKey`] (the step in lanes), else on [`PerLane`] (each lane's
/// scalar step); the numbers are the same either way. The one place that picks the rigid
/// body's plant in lanes.
pub fn fly_bodies<'a, P: LanesBody<'a>, S: SampleSink>(
    plants: Vec<P>,
    aeros: &[&'a Aero],
    cfg: &Simulation,
    flights: Vec<Flight<'_, PlantState, S>>,
) -> Result<Vec<Result<Outcome, S::Error>>, Unsupported> {
    use crate::lanes::Lane4;
    if plants.is_empty() || plants.len() > <Lane4 as nalgebra::SimdValue>::LANES {
        return Err(Unsupported::Mixed("their number and the lanes"));
    }
    let key = RigidBodyKey::of(plants[0].parts().0);
    if plants
        .iter()
        .all(|p| key.compatible(&RigidBodyKey::of(p.parts().0)).is_ok())
    {
        let plant = BodyLanes::<Lane4, P>::new(plants, Some(aeros), cfg.dt)
            .map_err(|_| Unsupported::Mixed("the rigid bodies"))?;
        engine::fly_auto(&plant, cfg, flights)
    } else {
        let plant = PerLane::<_, 4>::new(plants).ok_or(Unsupported::Mixed("the plant"))?;
        engine::fly_auto::<Lane4, _, _>(&plant, cfg, flights)
    }
}
