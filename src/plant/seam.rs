//! The plant seams: [`Dynamics`], a plant flown one vehicle at a time (its own state, a held
//! command, one RK4 step), and [`LanePlant`], a plant flown in SIMD lanes by the one simulation
//! loop ([`crate::sim::engine`]). [`PerLane`] flies any [`Dynamics`] as a [`LanePlant`]: one
//! scalar state per lane, each lane stepped by its own scalar code. The design model in lanes
//! is `sim::ModelPlant` (layer 3, above this one).

use crate::control::lane_law::MAX_LANES;
use crate::control::{BodyState, Command, CommandKind, Observation};
use crate::lanes::{Lanes, pack};
use crate::model::{Input, State, TrigL};
use nalgebra::{SVector, Vector3};

/// A state in lanes.
pub type StateL<T> = SVector<T, 12>;

/// The command kinds the design model accepts.
pub const MODEL_ACCEPTS: &[CommandKind] = &[CommandKind::Generalized, CommandKind::Wrench];
/// The command kinds the rigid body with rotors accepts.
pub const ROTORS_ACCEPTS: &[CommandKind] = &[
    CommandKind::Generalized,
    CommandKind::Wrench,
    CommandKind::RotorSpeeds,
];
/// The command kinds the rigid body with `[plant] actuation = "wrench"` accepts.
pub const WRENCH_ACCEPTS: &[CommandKind] = &[CommandKind::Generalized, CommandKind::Wrench];

/// The rotor-level quantities of one logged instant (rigid-body plant only).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RotorSample {
    /// Rotor speeds acting at `t` (rad/s): the held command clamped to `[Ω_min, Ω_max]` for
    /// ideal motors (`τ_m = 0`), else the state's speeds.
    pub speeds: [f64; 4],
    /// Rotor speed commands held since the last control sample (rad/s; for an open-loop
    /// schedule the scheduled values, before clamping).
    pub commands: [f64; 4],
    /// Whether the last control sample's request was limited (allocation gave something up,
    /// or a scheduled speed lay outside `[Ω_min, Ω_max]`).
    pub saturated: bool,
    /// The attitude quaternion `[w, x, y, z]` (body → world, unit).
    pub quaternion: [f64; 4],
}

/// What a plant holds between control samples, as produced from one controller input.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Held<C> {
    /// The plant's held command (the model: the input itself; the rigid body: rotor speed
    /// commands).
    pub command: C,
    /// The generalized input `[u, τ_ψ, τ_θ, τ_φ]` recorded for this period (logged, fed to
    /// the metrics).
    pub input: Input,
    /// Whether the request was limited by the actuators.
    pub saturated: bool,
}

/// Why a plant step failed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum StepError {
    /// The model hit `|cos θ| < 1e-9` (Euler-Lagrange model only).
    Singularity {
        /// The pitch (rad).
        theta: f64,
    },
    /// Anything else (a non-finite derivative).
    Diverged,
}

/// A plant the simulator flies: its own state, a command held between control samples, one
/// integration step, and the 12-entry Euler state the controller sees (`docs/model.md` §5).
/// [`crate::sim::Plant`] (the Euler-Lagrange model itself), [`crate::sim::RigidBodyPlant`] and
/// [`crate::sim::WrenchBodyPlant`] (the rotor-level rigid body) implement it; [`PerLane`] flies
/// it in the simulation engine.
pub trait Dynamics {
    /// The plant's state.
    type X: Copy;
    /// What is held between control samples.
    type Command: Copy;
    /// The controller's Euler state `[x, y, z, ψ, θ, φ, ẋ, ẏ, ż, ψ̇, θ̇, φ̇]` of a plant state.
    fn observe(&self, x: &Self::X) -> State;
    /// The hover input `[m g, 0, 0, 0]` (held before the first open-loop schedule entry).
    fn hover_input(&self) -> Input;
    /// The command held before the first control sample.
    fn initial_command(&self) -> Self::Command;
    /// The command for input `u` requested at time `t` by a controller that saw `seen`; `None`
    /// when it cannot be applied (for example `W(η)` singular in the allocation).
    fn command(&self, t: f64, u: &Input, seen: &State) -> Option<Held<Self::Command>>;
    /// The command kinds this plant accepts (default: generalized forces only).
    fn accepts(&self) -> &'static [CommandKind] {
        &[CommandKind::Generalized]
    }
    /// Whether the plant's own state is in Euler angles (default `true`; then every flight on
    /// it needs the singularity guard).
    fn has_euler_state(&self) -> bool {
        true
    }
    /// The body view of a plant state (default: derived from [`Dynamics::observe`]).
    fn observe_body(&self, x: &Self::X) -> BodyState {
        BodyState::of_euler(&self.observe(x))
    }
    /// The held command for a controller's request `cmd` at time `t`, seen `seen` (default:
    /// [`Dynamics::command`] of a generalized request; `None` for any other kind or when it
    /// cannot be applied).
    fn apply(&self, t: f64, cmd: &Command, seen: &Observation) -> Option<Held<Self::Command>> {
        match cmd {
            Command::Generalized(u) => self.command(t, u, &seen.euler),
            _ => None,
        }
    }
    /// One RK4 step of `dt` from `(t, x)` with `cmd` held (wind at every stage time).
    fn step(&self, t: f64, x: &Self::X, cmd: &Self::Command, dt: f64)
    -> Result<Self::X, StepError>;
    /// Whether every entry of `x` is finite.
    fn is_finite(x: &Self::X) -> bool;
    /// Whether this flight needs no Euler angles: neither the plant nor what commands it
    /// (then the singularity guard does not apply and the flight is open loop).
    fn euler_free(&self) -> bool {
        false
    }
    /// Total mechanical energy (J).
    fn energy(&self, x: &Self::X) -> f64;
    /// Air velocity at `t` (m/s, world).
    fn wind(&self, t: f64) -> Vector3<f64>;
    /// Whether the plant has rotors (then [`Dynamics::rotors`] gives a log; default `false`).
    fn has_rotors(&self) -> bool {
        false
    }
    /// The rotor-level log of `x` under `cmd` (`None` for plants without rotors).
    fn rotors(&self, _x: &Self::X, _cmd: &Self::Command, _saturated: bool) -> Option<RotorSample> {
        None
    }
    /// The rotor energy `∫ Σ k_Q Ω³ dt` (J) of the step from `x` to `next` under `cmd`
    /// (trapezoid rule on the acting speeds; `0` for plants without rotors).
    fn step_rotor_energy(
        &self,
        _x: &Self::X,
        _next: &Self::X,
        _cmd: &Self::Command,
        _dt: f64,
    ) -> f64 {
        0.0
    }
}

/// The result of one [`LanePlant::step`]: the next state of every lane, the lanes whose step
/// failed (a non-finite result is [`StepError::Diverged`]), and the air velocities of every
/// lane at the step's end when the plant evaluated them (the engine reuses them as the next
/// step's first stage: the wind field is a pure function of time).
pub struct Stepped<XL> {
    /// The next state.
    pub next: XL,
    /// Per lane, why its step failed.
    pub failed: [Option<StepError>; MAX_LANES],
    /// The air velocity of each lane at `t + dt`, when evaluated.
    pub wind_end: Option<[Vector3<f64>; MAX_LANES]>,
}

/// A plant flown in lanes by the simulation engine: one vehicle per lane (`lanes()` of them,
/// at most `T::LANES`; the lanes past the last repeat it). It has a state in lanes and one
/// lane's state, a held command per lane, the Euler view in lanes, the body view of one lane,
/// the per-lane allocation of a controller's [`Command`] (once per control sample), one RK4
/// step of every lane with the wind of each lane at the stage times, the energy in lanes, and
/// the rotor log and tally hooks of one lane.
pub trait LanePlant<T: Lanes> {
    /// One lane's state.
    type X: Copy;
    /// The states of every lane.
    type XL: Copy;
    /// One lane's held command.
    type Command: Copy;
    /// The held commands of every lane.
    type CommandL: Copy;
    /// Whether [`LanePlant::step`] and [`LanePlant::energy`] use the trigonometry of the Euler
    /// view (the engine then computes it at every step and hands it over).
    const USES_TRIG: bool = false;
    /// Whether [`LanePlant::step`] uses `wind_now` (the engine then evaluates it at every
    /// step; otherwise only where the loop needs it, and `wind_now` may be zeros).
    const USES_WIND: bool = false;
    /// Whether the held command of every lane is its generalized input itself (then a lanes
    /// law's input is held by [`LanePlant::hold_input`], with no per-lane allocation).
    const HOLDS_INPUT: bool = false;

    /// The number of vehicles flown.
    fn lanes(&self) -> usize;
    /// The lanes' states from one state per vehicle (`x.len() == lanes()`).
    fn pack(&self, x: &[Self::X]) -> Self::XL;
    /// Lane `l`'s state.
    fn lane(&self, x: &Self::XL, l: usize) -> Self::X;
    /// Sets lane `l`'s state.
    fn set_lane(&self, x: &mut Self::XL, l: usize, v: &Self::X);
    /// The controller's Euler state of every lane.
    fn observe(&self, x: &Self::XL) -> StateL<T>;
    /// The body view of lane `l`'s state `x`.
    fn observe_body(&self, l: usize, x: &Self::X) -> BodyState;
    /// Lane `l`'s hover input `[m g, 0, 0, 0]`.
    fn hover_input(&self, l: usize) -> Input;
    /// Lane `l`'s command held before the first control sample.
    fn initial_command(&self, l: usize) -> Self::Command;
    /// The held commands of every lane from one per vehicle (`c.len() == lanes()`).
    fn pack_commands(&self, c: &[Self::Command]) -> Self::CommandL;
    /// Holds `c` in lane `l`.
    fn hold(&self, held: &mut Self::CommandL, l: usize, c: &Self::Command);
    /// Holds the generalized input `u` in every lane (plants with [`LanePlant::HOLDS_INPUT`]
    /// only; the default does nothing).
    fn hold_input(&self, _held: &mut Self::CommandL, _u: &nalgebra::Vector4<T>) {}
    /// Lane `l`'s held command for a controller's request `cmd` at `t`, seen `seen` (`None`
    /// when it cannot be applied).
    fn apply(
        &self,
        l: usize,
        t: f64,
        cmd: &Command,
        seen: &Observation,
    ) -> Option<Held<Self::Command>>;
    /// The command kinds this plant accepts.
    fn accepts(&self) -> &'static [CommandKind];
    /// Whether the plant's own state is in Euler angles (then every flight on it needs the
    /// singularity guard).
    fn has_euler_state(&self) -> bool;
    /// Whether lane `l`'s flight needs no Euler angles by its plant alone (an open-loop rotor
    /// schedule).
    fn euler_free(&self, l: usize) -> bool;
    /// One RK4 step of `dt` from `(t, x)` of every lane with `held` (lane `l`'s air velocity
    /// now is `wind_now[l]`; `trig` is that of the Euler view when [`LanePlant::USES_TRIG`]).
    /// Lanes not `active` may be left as they are.
    #[allow(clippy::too_many_arguments)]
    fn step(
        &self,
        t: f64,
        x: &Self::XL,
        trig: Option<&TrigL<T>>,
        held: &Self::CommandL,
        dt: f64,
        wind_now: &[Vector3<f64>; MAX_LANES],
        active: &[bool; MAX_LANES],
    ) -> Stepped<Self::XL>;
    /// The total mechanical energy of every lane (J).
    fn energy(&self, x: &Self::XL, trig: Option<&TrigL<T>>) -> T;
    /// Whether [`LanePlant::step`] and [`LanePlant::energy`] read the sines and cosines of `ψ`
    /// in `trig` (default: yes). A plant that does not may be handed those of the attitude at
    /// heading zero ([`TrigL::attitude`]).
    fn reads_heading(&self) -> bool {
        true
    }
    /// Lane `l`'s total mechanical energy (J).
    fn lane_energy(&self, l: usize, x: &Self::X) -> f64;
    /// Lane `l`'s air velocity at `t` (m/s, world).
    fn wind(&self, l: usize, t: f64) -> Vector3<f64>;
    /// Whether the plant has rotors (then the engine calls the rotor hooks).
    fn has_rotors(&self) -> bool {
        false
    }
    /// Lane `l`'s rotor log of `x` under `cmd` (`None` for plants without rotors).
    fn rotors(
        &self,
        _l: usize,
        _x: &Self::X,
        _cmd: &Self::Command,
        _saturated: bool,
    ) -> Option<RotorSample> {
        None
    }
    /// Lane `l`'s rotor energy over the step from `x` to `next` under `cmd` (J).
    fn step_rotor_energy(
        &self,
        _l: usize,
        _x: &Self::X,
        _next: &Self::X,
        _cmd: &Self::Command,
        _dt: f64,
    ) -> f64 {
        0.0
    }
}

/// The methods of a [`LanePlant`] whose answers are each lane's scalar [`Dynamics`]
/// (`self.plant(l)`, lane 0's for the whole batch): the body view, the hover input, the
/// initial and applied commands, the accepted kinds, the Euler flags, one lane's energy and
/// wind, and the rotor log and tally hooks. Expanded in the `LanePlant` impls of [`PerLane`]
/// and [`crate::sim::rigid_body_plant::BodyLanes`], whose lanes are scalar plants.
macro_rules! scalar_lane_hooks {
    () => {
        fn observe_body(&self, l: usize, x: &Self::X) -> $crate::control::BodyState {
            self.plant(l).observe_body(x)
        }

        fn hover_input(&self, l: usize) -> $crate::model::Input {
            self.plant(l).hover_input()
        }

        fn initial_command(&self, l: usize) -> Self::Command {
            self.plant(l).initial_command()
        }

        fn apply(
            &self,
            l: usize,
            t: f64,
            cmd: &$crate::control::Command,
            seen: &$crate::control::Observation,
        ) -> Option<$crate::plant::seam::Held<Self::Command>> {
            self.plant(l).apply(t, cmd, seen)
        }

        fn accepts(&self) -> &'static [$crate::control::CommandKind] {
            self.plant(0).accepts()
        }

        fn has_euler_state(&self) -> bool {
            self.plant(0).has_euler_state()
        }

        fn euler_free(&self, l: usize) -> bool {
            self.plant(l).euler_free()
        }

        fn lane_energy(&self, l: usize, x: &Self::X) -> f64 {
            self.plant(l).energy(x)
        }

        #[inline]
        fn wind(&self, l: usize, t: f64) -> nalgebra::Vector3<f64> {
            self.plant(l).wind(t)
        }

        fn has_rotors(&self) -> bool {
            self.plant(0).has_rotors()
        }

        fn rotors(
            &self,
            l: usize,
            x: &Self::X,
            cmd: &Self::Command,
            saturated: bool,
        ) -> Option<$crate::plant::seam::RotorSample> {
            self.plant(l).rotors(x, cmd, saturated)
        }

        fn step_rotor_energy(
            &self,
            l: usize,
            x: &Self::X,
            next: &Self::X,
            cmd: &Self::Command,
            dt: f64,
        ) -> f64 {
            self.plant(l).step_rotor_energy(x, next, cmd, dt)
        }
    };
}
pub(crate) use scalar_lane_hooks;

/// The [`LanePlant`] methods of a plant whose lane state is one `SVector<T, N>` of the scalar
/// `SVector<f64, N>` (the design model, the rigid body): packing, reading and writing a lane.
macro_rules! vector_lanes {
    () => {
        fn pack(&self, x: &[Self::X]) -> Self::XL {
            $crate::lanes::pack_vectors(x)
        }

        #[inline]
        fn lane(&self, x: &Self::XL, l: usize) -> Self::X {
            $crate::lanes::lane(x, l)
        }

        #[inline]
        fn set_lane(&self, x: &mut Self::XL, l: usize, v: &Self::X) {
            $crate::lanes::set_lane(x, l, v);
        }
    };
}
pub(crate) use vector_lanes;

/// Any [`Dynamics`] flown in lanes: one plant (with its own wind, schedule …) and one scalar
/// state per lane, each lane stepped by the plant's own scalar code. At one lane it is that
/// plant flown alone.
///
/// `N` is the number of states it holds (at least the lane width it flies at: 1 for one
/// flight alone, 4 for [`crate::lanes::Lane4`]); its lanes past the last plant repeat it.
pub struct PerLane<P, const N: usize = MAX_LANES> {
    plants: Vec<P>,
}

impl<P: Dynamics, const N: usize> PerLane<P, N> {
    /// The plants of the lanes (at least one, at most `N`; `None` otherwise).
    pub fn new(plants: Vec<P>) -> Option<PerLane<P, N>> {
        (!plants.is_empty() && plants.len() <= N).then_some(PerLane { plants })
    }
}

impl<P: Dynamics> PerLane<P, 1> {
    /// One plant flown alone.
    pub fn one(plant: P) -> PerLane<P, 1> {
        PerLane {
            plants: vec![plant],
        }
    }
}

impl<P: Dynamics, const N: usize> PerLane<P, N> {
    /// The plant of lane `l`.
    pub fn plant(&self, l: usize) -> &P {
        &self.plants[l.min(self.plants.len() - 1)]
    }
}

impl<T: Lanes, P: Dynamics, const N: usize> LanePlant<T> for PerLane<P, N> {
    type X = P::X;
    type XL = [P::X; N];
    type Command = P::Command;
    type CommandL = [P::Command; N];

    fn lanes(&self) -> usize {
        self.plants.len()
    }

    fn pack(&self, x: &[P::X]) -> [P::X; N] {
        std::array::from_fn(|l| x[l.min(x.len() - 1)])
    }

    #[inline]
    fn lane(&self, x: &[P::X; N], l: usize) -> P::X {
        x[l]
    }

    #[inline]
    fn set_lane(&self, x: &mut [P::X; N], l: usize, v: &P::X) {
        x[l.min(N - 1)] = *v;
    }

    #[inline]
    fn observe(&self, x: &[P::X; N]) -> StateL<T> {
        if T::LANES == 1 {
            return self.plants[0].observe(&x[0]).map(T::splat);
        }
        let n = self.plants.len();
        let e: [State; MAX_LANES] = std::array::from_fn(|l| {
            let l = l.min(n - 1);
            self.plants[l].observe(&x[l])
        });
        StateL::from_fn(|i, _| pack(|l| e[l][i]))
    }

    fn pack_commands(&self, c: &[P::Command]) -> [P::Command; N] {
        std::array::from_fn(|l| c[l.min(c.len() - 1)])
    }

    #[inline]
    fn hold(&self, held: &mut [P::Command; N], l: usize, c: &P::Command) {
        held[l.min(N - 1)] = *c;
    }

    scalar_lane_hooks!();

    #[inline]
    fn step(
        &self,
        t: f64,
        x: &[P::X; N],
        _trig: Option<&TrigL<T>>,
        held: &[P::Command; N],
        dt: f64,
        _wind_now: &[Vector3<f64>; MAX_LANES],
        active: &[bool; MAX_LANES],
    ) -> Stepped<[P::X; N]> {
        let mut next = *x;
        let mut failed = [None; MAX_LANES];
        for (l, p) in self.plants.iter().enumerate() {
            if !active[l] {
                continue;
            }
            match p.step(t, &x[l], &held[l], dt) {
                Ok(n) if P::is_finite(&n) => next[l] = n,
                Ok(_) => failed[l] = Some(StepError::Diverged),
                Err(e) => failed[l] = Some(e),
            }
        }
        Stepped {
            next,
            failed,
            wind_end: None,
        }
    }

    fn energy(&self, x: &[P::X; N], _trig: Option<&TrigL<T>>) -> T {
        let n = self.plants.len();
        pack(|l| {
            let l = l.min(n - 1);
            self.plants[l].energy(&x[l])
        })
    }
}
