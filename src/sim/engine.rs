//! The one simulation loop (`docs/model.md` §5, `docs/architecture.md`): [`fly`] flies up to
//! `T::LANES` vehicles together, one per SIMD lane, over any plant in lanes
//! ([`LanePlant`]: the design model [`crate::sim::ModelPlant`], or any scalar [`crate::plant::Dynamics`]
//! through [`crate::plant::PerLane`]). At `T = f64` it is the scalar engine.
//!
//! Time `k·dt`; at the start of each control period each lane's controller is sampled at its
//! (measured, if sensors are on) Euler state with its reference at that instant and its
//! request converted to the lane's held command (zero-order hold); one RK4 step per `dt`. The
//! law is evaluated in lanes when a [`LaneLaw`] is given (no sensors, no open-loop schedule),
//! else each lane's `dyn Controller` on its own lane. The metrics run in lanes (the per-step
//! core, the gust and time windows, the step count, the Lyapunov count) but for the path
//! deviation and the step responses; everything else a flight keeps (its accumulator,
//! reference, sensors, sink, rows, rotor tally, attitude log and law error) is its own.
//!
//! Each lane keeps its own status: a lane that diverges, leaves the envelope, passes the
//! singularity guard, whose law fails or whose sink fails stops alone (and then flies its
//! initial state again, so it never computes on NaN; its results are fixed), with the outcome
//! it has flown alone.

use crate::control::lane_law::{BuiltinLaw, LaneLaw, MAX_LANES};
use crate::control::{AttitudeError, BodyState, Command, Controller, Observation};
use crate::lanes::{Isa, Lanes, all_finite, bit, finite, lane as lane_of, pack};
use crate::metrics::{Accumulator, CoreL, WeightsL};
use crate::model::{Input, State, TrigL};
use crate::plant::Sensors;
use crate::plant::seam::{Held, LanePlant, StateL, StepError};
use crate::sim::reference::Reference;
use crate::sim::{
    Envelope, Outcome, RotorSample, Sample, SampleSink, Simulation, Status, Tally, limit_status,
    scheduled,
};
use nalgebra::{Vector3, Vector4};

/// One flight of a batch: what it flies besides the plant.
pub struct Flight<'a, X, S> {
    /// The controller (sampled every `control_every` steps).
    pub controller: &'a dyn Controller,
    /// The reference.
    pub reference: &'a Reference,
    /// The initial state of the plant.
    pub x0: X,
    /// The metrics accumulator.
    pub acc: Accumulator,
    /// Sensors: when given, the controller sees a measurement of the true Euler state, taken
    /// once per control sample (a fresh copy of these sensors, so reruns repeat the noise).
    pub sensors: Option<&'a Sensors>,
    /// An open-loop schedule of generalized inputs `[t, u, τ_ψ, τ_θ, τ_φ]` used instead of the
    /// controller (each row held from its time; the hover input before the first).
    pub inputs: Option<&'a [[f64; 5]]>,
    /// Where its logged samples go ([`crate::sim::Discard`] for metrics only).
    pub sink: &'a mut S,
}

/// Why a batch cannot fly as given.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum Unsupported {
    /// A lanes law was given, or asked for, for flights it cannot fly (sensors, an open-loop
    /// schedule, a controller without a lanes form).
    #[error(
        "the controller is not the energy-based law, LQR or pole placement without feed-forward, \
         sensors or an open-loop schedule"
    )]
    Law,
    /// The flights' metrics accumulators cannot share lanes (some have seen steps, others not).
    #[error("a vehicle's metrics accumulator is not fresh")]
    UsedAccumulator,
    /// The vehicles of one batch differ in a shared setting.
    #[error("the vehicles of a batch differ in {0}")]
    Mixed(&'static str),
}

/// The bookkeeping of every lane, in lane order.
type Runs<'a, X, C, S> = [Option<LaneRun<'a, X, C, S>>; MAX_LANES];

/// The bookkeeping of one lane.
struct LaneRun<'a, X, C, S: SampleSink> {
    controller: &'a dyn Controller,
    reference: &'a Reference,
    inputs: Option<&'a [[f64; 5]]>,
    sink: &'a mut S,
    acc: Accumulator,
    sensors: Option<Sensors>,
    x0: X,
    x_ref: State,
    cmd: C,
    saturated: bool,
    measured: Option<State>,
    attitude: Option<AttitudeError>,
    tally: Tally,
    rows: usize,
    last_logged: Option<usize>,
    law_error: Option<String>,
    guard: Option<f64>,
    envelope: Envelope,
    reads_body: bool,
    /// Set when the lane stopped: its status, end time and final Euler state.
    stopped: Option<(Status, f64, State)>,
    /// The sink's error, when it stopped the lane.
    error: Option<S::Error>,
}

impl<X, C, S: SampleSink> LaneRun<'_, X, C, S> {
    #[inline]
    fn active(&self) -> bool {
        self.stopped.is_none()
    }

    /// Logs `(t, xe)` with the lane's held input `u`, energy, `V`, wind and rotor log:
    /// `Some(true)` when logged, `Some(false)` when a value is not finite (never logged: a
    /// divergence), `None` when the sink failed (the lane is stopped with its error).
    #[allow(clippy::too_many_arguments)]
    #[inline]
    fn log(
        &mut self,
        t: f64,
        xe: &State,
        u: &Input,
        energy: f64,
        lyapunov: Option<f64>,
        wind: Vector3<f64>,
        rotors: impl FnOnce(&C, bool) -> Option<RotorSample>,
    ) -> Option<bool> {
        if !(energy.is_finite()
            && lyapunov.is_none_or(f64::is_finite)
            && wind.iter().all(|v| v.is_finite()))
        {
            return Some(false);
        }
        if S::KEEPS {
            let sample = Sample {
                t,
                x: *xe,
                u: *u,
                x_ref: self.x_ref,
                wind,
                energy,
                lyapunov,
                measured: self.measured,
                rotors: rotors(&self.cmd, self.saturated),
                attitude: self.attitude,
            };
            if let Err(e) = self.sink.push(&sample) {
                self.error = Some(e);
                self.stopped = Some((Status::Ok, t, *xe));
                return None;
            }
        }
        self.rows += 1;
        Some(true)
    }

    /// Stops the lane, handing its accumulator its own core (`core`, lane `l`'s now).
    #[inline]
    fn stop<T: Lanes>(&mut self, status: Status, t: f64, x: State, core: &CoreL<T>, l: usize) {
        if self.stopped.is_none() {
            self.acc.set_core(core.lane(l));
            self.stopped = Some((status, t, x));
        }
    }
}

/// The lanes still flying, with their lane numbers.
#[inline(always)]
fn active_lanes<'s, 'a, X, C, S: SampleSink>(
    runs: &'s mut Runs<'a, X, C, S>,
) -> impl Iterator<Item = (usize, &'s mut LaneRun<'a, X, C, S>)> {
    runs.iter_mut()
        .flatten()
        .enumerate()
        .filter(|(_, r)| r.active())
}

/// Logs lane `l`'s row at step `k` (its Euler state `xe_l` at `t`, its held input in `u`, the
/// wind `wind`, `V` from `v`) unless the loop has logged it already: the last row of a lane
/// about to stop. `None` when the sink failed (the lane is then stopped with its error).
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn log_last<'r, T: Lanes, P: LanePlant<T>, S: SampleSink>(
    plant: &P,
    r: &mut LaneRun<'r, P::X, P::Command, S>,
    (l, k, t): (usize, usize, f64),
    xe_l: &State,
    x: &P::XL,
    u: &Vector4<T>,
    wind: Vector3<f64>,
    v: impl FnOnce(&LaneRun<'r, P::X, P::Command, S>) -> Option<f64>,
) -> Option<bool> {
    if r.last_logged == Some(k) {
        return Some(true);
    }
    let v = v(r);
    let xl = plant.lane(x, l);
    let e = plant.lane_energy(l, &xl);
    r.log(t, xe_l, &lane_of(u, l), e, v, wind, |c, s| {
        plant.rotors(l, &xl, c, s)
    })
}

/// Lane `l`'s control sample at step `k` of `steps`, settled: a held command `h` goes into the
/// lane (its recorded input into `u`, its command held in `held`) and is counted in the
/// tally (the sample at `t` = duration is logged but never held over a step); `None` (the law
/// failed, or its request could not be applied) logs the lane's last row ([`log_last`]) and
/// stops it `law-failed`. Whether the lane holds a command.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn settle<'r, T: Lanes, P: LanePlant<T>, S: SampleSink>(
    plant: &P,
    r: &mut LaneRun<'r, P::X, P::Command, S>,
    (l, k, t): (usize, usize, f64),
    steps: usize,
    h: Option<Held<P::Command>>,
    xe_l: State,
    x: &P::XL,
    u: &mut Vector4<T>,
    held: &mut P::CommandL,
    wind: Vector3<f64>,
    core: &CoreL<T>,
    v: impl FnOnce(&LaneRun<'r, P::X, P::Command, S>) -> Option<f64>,
) -> bool {
    let Some(h) = h else {
        log_last(plant, r, (l, k, t), &xe_l, x, u, wind, v);
        r.stop(Status::LawFailed { t }, t, xe_l, core, l);
        return false;
    };
    for i in 0..4 {
        u[i].replace(l, h.input[i]);
    }
    r.cmd = h.command;
    r.saturated = h.saturated;
    plant.hold(held, l, &h.command);
    if k < steps {
        r.tally.samples += 1;
        r.tally.saturated += u64::from(h.saturated);
    }
    true
}

/// Flies `flights` (one per lane of `plant`, at most `T::LANES`) with the numerics `cfg`: the
/// law in lanes when `law` is given, else each flight's controller on its own lane. Returns
/// each flight's outcome in order, or its sink's error. [`Unsupported`] (and nothing flown)
/// when the flights do not match the plant's lanes, when a lanes law meets sensors or an
/// open-loop schedule, or when the accumulators cannot share lanes.
pub fn fly<T: Lanes, P: LanePlant<T>, L: LaneLaw<T>, S: SampleSink>(
    plant: &P,
    law: Option<&L>,
    cfg: &Simulation,
    flights: Vec<Flight<'_, P::X, S>>,
) -> Result<Vec<Result<Outcome, S::Error>>, Unsupported> {
    fly_on(Isa::active(), plant, law, cfg, flights)
}

/// [`fly`] on the given instruction set (`Isa::Avx2` on a CPU without AVX2 falls back to the
/// baseline); both give the same numbers.
pub fn fly_on<T: Lanes, P: LanePlant<T>, L: LaneLaw<T>, S: SampleSink>(
    isa: Isa,
    plant: &P,
    law: Option<&L>,
    cfg: &Simulation,
    flights: Vec<Flight<'_, P::X, S>>,
) -> Result<Vec<Result<Outcome, S::Error>>, Unsupported> {
    const { assert!(T::LANES <= MAX_LANES) };
    if flights.is_empty() {
        return Ok(Vec::new());
    }
    if flights.len() != plant.lanes() || flights.len() > T::LANES {
        return Err(Unsupported::Mixed("their number and the plant's lanes"));
    }
    if law.is_some()
        && flights
            .iter()
            .any(|f| f.sensors.is_some() || f.inputs.is_some())
    {
        return Err(Unsupported::Law);
    }
    let cores: Vec<&CoreL<f64>> = flights.iter().map(|f| f.acc.core()).collect();
    let Some(core) = CoreL::<T>::pack(&cores) else {
        return Err(Unsupported::UsedAccumulator);
    };
    let weights: Vec<&WeightsL<f64>> = flights.iter().map(|f| f.acc.weights()).collect();
    let Some(weights) = WeightsL::<T>::pack(&weights) else {
        return Err(Unsupported::Mixed("nothing: no vehicle"));
    };
    #[cfg(target_arch = "x86_64")]
    {
        if isa == Isa::Avx2 && Isa::detected() == Isa::Avx2 && T::LANES > 1 {
            let mut out = Vec::with_capacity(flights.len());
            // SAFETY: the CPU has AVX2 (detected at run time just above).
            unsafe {
                run_avx2(plant, law, cfg, flights.into_iter(), core, weights, |r| {
                    out.push(r)
                })
            };
            return Ok(out);
        }
    }
    let _ = isa;
    let mut out = Vec::with_capacity(flights.len());
    run(plant, law, cfg, flights.into_iter(), core, weights, |r| {
        out.push(r)
    });
    Ok(out)
}

/// Flies one flight alone (`T = f64`) with the built-in lanes law when its controller has one
/// and it has no sensors or schedule, else with its own controller: the scalar engine.
pub fn fly_one<P: LanePlant<f64>, S: SampleSink>(
    plant: &P,
    cfg: &Simulation,
    flight: Flight<'_, P::X, S>,
) -> Result<Outcome, S::Error> {
    // One lane: its own core and weights, whatever the accumulator has seen.
    let core = flight.acc.core().clone();
    let weights = flight.acc.weights().clone();
    let law = lanes_law::<f64, _, S>(std::slice::from_ref(&flight));
    let mut out = None;
    run(
        plant,
        law.as_ref(),
        cfg,
        std::iter::once(flight),
        core,
        weights,
        |r| out = Some(r),
    );
    match out {
        Some(r) => r,
        // `run` hands over one result per flight.
        None => unreachable!("the engine gives every flight its result"),
    }
}

/// [`fly`] with the built-in lanes law ([`BuiltinLaw`]) when every flight's controller has
/// one and none has sensors or an open-loop schedule; else each with its own controller.
pub fn fly_auto<T: Lanes, P: LanePlant<T>, S: SampleSink>(
    plant: &P,
    cfg: &Simulation,
    flights: Vec<Flight<'_, P::X, S>>,
) -> Result<Vec<Result<Outcome, S::Error>>, Unsupported> {
    let law = lanes_law::<T, _, S>(&flights);
    fly(plant, law.as_ref(), cfg, flights)
}

/// The built-in lanes law of `flights`, when they qualify ([`fly_auto`]).
pub fn lanes_law<T: Lanes, X, S>(flights: &[Flight<'_, X, S>]) -> Option<BuiltinLaw<T>> {
    if flights
        .iter()
        .any(|f| f.sensors.is_some() || f.inputs.is_some())
    {
        return None;
    }
    let n = flights.len();
    if n == 0 || n > MAX_LANES {
        return None;
    }
    let cs: [&dyn Controller; MAX_LANES] =
        std::array::from_fn(|l| flights[l.min(n - 1)].controller);
    BuiltinLaw::pack(&cs[..n])
}

/// [`run`] compiled for AVX2: everything it inlines (the step, the model, the law, RK4, the
/// metrics' core) uses 256-bit registers for [`crate::lanes::Lane4`].
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn run_avx2<'a, T: Lanes, P: LanePlant<T>, L: LaneLaw<T>, S: SampleSink + 'a>(
    plant: &P,
    law: Option<&L>,
    cfg: &Simulation,
    flights: impl Iterator<Item = Flight<'a, P::X, S>>,
    core: CoreL<T>,
    weights: WeightsL<T>,
    out: impl FnMut(Result<Outcome, S::Error>),
) {
    run(plant, law, cfg, flights, core, weights, out)
}

#[inline(always)]
fn run<'a, T: Lanes, P: LanePlant<T>, L: LaneLaw<T>, S: SampleSink + 'a>(
    plant: &P,
    law: Option<&L>,
    cfg: &Simulation,
    flights: impl Iterator<Item = Flight<'a, P::X, S>>,
    mut core: CoreL<T>,
    weights: WeightsL<T>,
    mut out: impl FnMut(Result<Outcome, S::Error>),
) {
    let dt = cfg.dt;
    let every = cfg.control_every.max(1);
    let stride = cfg.log_stride.max(1);
    let mut flights = flights.enumerate().take(T::LANES);
    // The lanes' bookkeeping, in lane order (no allocation: a flight alone allocates nothing).
    let mut runs: Runs<'a, P::X, P::Command, S> = std::array::from_fn(|_| {
        flights.next().map(|(l, f)| {
            let open_loop = plant.euler_free(l);
            // The singularity guard applies where Euler angles are needed: by the plant's own
            // state, an open-loop generalized schedule, the sensors (they measure Euler
            // angles) or the law.
            let euler_free = open_loop
                || (!plant.has_euler_state()
                    && f.inputs.is_none()
                    && f.sensors.is_none()
                    && !f.controller.needs_euler());
            LaneRun {
                controller: f.controller,
                reference: f.reference,
                inputs: f.inputs,
                sink: f.sink,
                acc: f.acc,
                sensors: f.sensors.cloned(),
                x0: f.x0,
                x_ref: f.controller.reference_state(&f.reference.point(0.0)),
                cmd: plant.initial_command(l),
                saturated: false,
                measured: None,
                attitude: None,
                tally: Tally::default(),
                rows: 0,
                last_logged: None,
                law_error: None,
                guard: (!euler_free).then_some(cfg.singularity_guard),
                envelope: cfg.envelope.for_flight(f.inputs.is_none() && !open_loop),
                reads_body: f.controller.reads_body(),
                stopped: None,
                error: None,
            }
        })
    });
    let n = runs.iter().flatten().count();
    let Some(first) = runs[0].as_ref().map(|r| r.x0) else {
        return;
    };
    let x0s: [P::X; MAX_LANES] = std::array::from_fn(|l| runs[l].as_ref().map_or(first, |r| r.x0));
    let x0 = plant.pack(&x0s[..n]);
    let x0e = plant.observe(&x0);
    let mut x = x0;
    let mut xe = x0e;
    let hovers: [Input; MAX_LANES] = std::array::from_fn(|l| plant.hover_input(l.min(n - 1)));
    let mut u: Vector4<T> = Vector4::from_fn(|i, _| pack(|l| hovers[l][i]));
    let cmds: [P::Command; MAX_LANES] =
        std::array::from_fn(|l| plant.initial_command(l.min(n - 1)));
    let mut held = plant.pack_commands(&cmds[..n]);
    let pack_ref = |runs: &Runs<'a, P::X, P::Command, S>| {
        StateL::<T>::from_fn(|i, _| {
            pack(|l| runs[l.min(n - 1)].as_ref().map_or(0.0, |r| r.x_ref[i]))
        })
    };
    let mut xr = pack_ref(&runs);
    // A lanes law regulates to the reference point's state itself: a reference that never
    // changes is evaluated once.
    let constant_ref = runs.iter().flatten().all(|r| r.reference.is_constant());
    // The air velocities at the end of the previous step, at that time: reused when it is the
    // same number as this step's time (the wind field is a pure function of time).
    let mut w_end: Option<(f64, [Vector3<f64>; MAX_LANES])> = None;
    // The lanes still flying, and the winds in lanes (for the metrics' Lyapunov bookkeeping).
    let live = |runs: &Runs<'a, P::X, P::Command, S>| {
        pack::<T>(|l| f64::from(u8::from(runs[l].as_ref().is_some_and(|r| r.active()))))
            .simd_ne(T::zero())
    };
    let pack_wind = |w: &[Vector3<f64>; MAX_LANES]| Vector3::from_fn(|i, _| pack::<T>(|l| w[l][i]));
    let lane_lyapunov = |l: usize, xe_l: &State, r: &LaneRun<'_, P::X, P::Command, S>| match law {
        Some(law) => {
            let xs = xe_l.map(T::splat);
            let rs = r.x_ref.map(T::splat);
            law.lyapunov(&TrigL::of(&xs), &xs, &rs)
                .map(|v| v.extract(l))
        }
        None => r.controller.lyapunov(xe_l, &r.x_ref),
    };
    // The sines and cosines of the Euler view: those of the attitude at heading zero when
    // neither the plant (where it uses them) nor the law reads ψ's (the `paper` thrust model,
    // `Model::trig`), which saves one `sin_cos` per step; else all three angles'.
    let level = (!P::USES_TRIG || !plant.reads_heading()) && law.is_none_or(|l| !l.reads_heading());
    let trig_of = |x: &StateL<T>| {
        if level {
            TrigL::attitude(x[4], x[5])
        } else {
            TrigL::of(x)
        }
    };
    for k in 0..=cfg.steps {
        if runs.iter().flatten().all(|r| !r.active()) {
            break;
        }
        let t = k as f64 * dt;
        // The air velocity of each lane now: for the plant's first RK4 stage where it needs
        // it, V's bookkeeping at control samples and the log; evaluated only then.
        let need_wind =
            P::USES_WIND || k.is_multiple_of(every) || k.is_multiple_of(stride) || k == cfg.steps;
        let w_now = match w_end {
            Some((te, w)) if te.to_bits() == t.to_bits() => w,
            _ if !need_wind => [Vector3::zeros(); MAX_LANES],
            _ => {
                let mut w = [Vector3::zeros(); MAX_LANES];
                for (l, v) in w.iter_mut().enumerate().take(n) {
                    *v = plant.wind(l, t);
                }
                for l in n..T::LANES {
                    w[l] = w[n - 1];
                }
                w
            }
        };
        let wind_of = |l: usize| {
            if need_wind {
                w_now[l]
            } else {
                plant.wind(l, t)
            }
        };
        // The sines and cosines of this step's Euler view, for the law, V, the energy and the
        // first RK4 stage.
        let trig = (P::USES_TRIG || law.is_some()).then(|| trig_of(&xe));
        let mut v_now: Option<Option<T>> = None;
        if k.is_multiple_of(every) {
            // A lane's control sample settled, on either path ([`settle`]).
            let settle_lane = |r: &mut LaneRun<'a, P::X, P::Command, S>,
                               l: usize,
                               h: Option<Held<P::Command>>,
                               xe_l: State,
                               u: &mut Vector4<T>,
                               held: &mut P::CommandL| {
                let v = |r: &LaneRun<'a, P::X, P::Command, S>| lane_lyapunov(l, &xe_l, r);
                settle(
                    plant,
                    r,
                    (l, k, t),
                    cfg.steps,
                    h,
                    xe_l,
                    &x,
                    u,
                    held,
                    w_now[l],
                    &core,
                    v,
                )
            };
            match law {
                Some(law) => {
                    let trig = &match trig {
                        Some(t) => t,
                        None => trig_of(&xe),
                    };
                    if !constant_ref {
                        for (_, r) in active_lanes(&mut runs) {
                            r.x_ref = r.controller.reference_state(&r.reference.point(t));
                        }
                        xr = pack_ref(&runs);
                    }
                    // The law sees the true state here (a lanes law never meets sensors), so
                    // its input and V come from one evaluation.
                    let (u_new, v, fail) = law.control_with_lyapunov(trig, &xe, &xr);
                    let bad = fail | !all_finite(&u_new);
                    if P::HOLDS_INPUT {
                        // The plant holds the input itself: no per-lane allocation.
                        for (l, r) in active_lanes(&mut runs) {
                            if bit::<T>(bad, l) {
                                let xe_l = lane_of(&xe, l);
                                settle_lane(r, l, None, xe_l, &mut u, &mut held);
                            } else if k < cfg.steps {
                                r.tally.samples += 1;
                            }
                        }
                        u = u_new;
                        plant.hold_input(&mut held, &u);
                    } else {
                        for (l, r) in active_lanes(&mut runs) {
                            let xe_l = lane_of(&xe, l);
                            let h = if bit::<T>(bad, l) {
                                None
                            } else {
                                let obs = Observation {
                                    t,
                                    euler: xe_l,
                                    body: BodyState::NAN,
                                };
                                plant.apply(l, t, &Command::Generalized(lane_of(&u_new, l)), &obs)
                            };
                            settle_lane(r, l, h, xe_l, &mut u, &mut held);
                        }
                    }
                    if let Some(v) = v {
                        core.lyapunov(live(&runs) & finite(v), v, &xr, &pack_wind(&w_now));
                    }
                    v_now = Some(v);
                }
                None => {
                    // Each lane's finite V, added in lanes after the loop.
                    let mut v_lanes = [None; MAX_LANES];
                    for (l, r) in active_lanes(&mut runs) {
                        let point = r.reference.point(t);
                        r.x_ref = r.controller.reference_state(&point);
                        let xe_l = lane_of(&xe, l);
                        let seen = match r.sensors.as_mut() {
                            Some(s) => {
                                let y = s.measure(&xe_l);
                                r.measured = Some(y);
                                y
                            }
                            None => xe_l,
                        };
                        let obs = Observation {
                            t,
                            euler: seen,
                            body: if !r.reads_body {
                                BodyState::NAN
                            } else if r.measured.is_some() {
                                BodyState::of_euler(&seen)
                            } else {
                                plant.observe_body(l, &plant.lane(&x, l))
                            },
                        };
                        let request = match r.inputs {
                            Some(rows) => Ok(Command::Generalized(scheduled(rows, t).map_or_else(
                                || plant.hover_input(l),
                                |s| Input::new(s[0], s[1], s[2], s[3]),
                            ))),
                            None => match r.controller.command_logged(&obs, &point) {
                                Ok((c, logged)) => {
                                    r.attitude = logged;
                                    Ok(c)
                                }
                                Err(e) => {
                                    r.attitude = None;
                                    Err(e)
                                }
                            },
                        };
                        let h = match request {
                            Ok(req) if req.is_finite() => plant.apply(l, t, &req, &obs),
                            Ok(_) => None,
                            Err(e) => {
                                if let crate::model::ModelError::Law { reason } = e {
                                    r.law_error = Some(reason);
                                }
                                None
                            }
                        };
                        if !settle_lane(r, l, h, xe_l, &mut u, &mut held) {
                            continue;
                        }
                        if let Some(v) = r.controller.lyapunov(&xe_l, &r.x_ref)
                            && v.is_finite()
                        {
                            v_lanes[l] = Some(v);
                        }
                    }
                    xr = pack_ref(&runs);
                    if v_lanes.iter().any(Option::is_some) {
                        let m = pack::<T>(|l| v_lanes[l].map_or(0.0, |_| 1.0)).simd_ne(T::zero());
                        let v = pack(|l| v_lanes[l].unwrap_or(0.0));
                        core.lyapunov(m, v, &xr, &pack_wind(&w_now));
                    }
                }
            }
            // Lanes past the last vehicle copy it (a plant that holds the input itself holds
            // the lanes law's, which copies it).
            let fast = P::HOLDS_INPUT && law.is_some();
            if let Some(last) = runs[n - 1].as_ref().filter(|_| !fast) {
                for l in n..T::LANES {
                    for i in 0..4 {
                        let v = u[i].extract(n - 1);
                        u[i].replace(l, v);
                    }
                    plant.hold(&mut held, l, &last.cmd);
                }
            }
        }
        if k.is_multiple_of(stride) || k == cfg.steps {
            let e = plant.energy(&x, trig.as_ref());
            let v = match (law, v_now) {
                (Some(_), Some(v)) => v,
                (Some(law), None) => trig.as_ref().and_then(|trig| law.lyapunov(trig, &xe, &xr)),
                (None, _) => None,
            };
            for (l, r) in active_lanes(&mut runs) {
                let xe_l = lane_of(&xe, l);
                let vl = match law {
                    Some(_) => v.map(|v| v.extract(l)),
                    None => r.controller.lyapunov(&xe_l, &r.x_ref),
                };
                let ul = lane_of(&u, l);
                let logged = if S::KEEPS && plant.has_rotors() {
                    let xl = plant.lane(&x, l);
                    r.log(t, &xe_l, &ul, e.extract(l), vl, w_now[l], |c, s| {
                        plant.rotors(l, &xl, c, s)
                    })
                } else {
                    r.log(t, &xe_l, &ul, e.extract(l), vl, w_now[l], |_, _| None)
                };
                match logged {
                    Some(true) => r.last_logged = Some(k),
                    Some(false) => r.stop(Status::Diverged { t }, t, xe_l, &core, l),
                    None => {}
                }
            }
        }
        let step_dt = if k == 0 { 0.0 } else { dt };
        let (e, dj) = core.step(&weights, step_dt, &xe, &u, &xr);
        // The path deviation and step responses per vehicle, the rest of the metrics in lanes.
        let mut path_d = [None; MAX_LANES];
        for (l, r) in active_lanes(&mut runs) {
            let xe_l = lane_of(&xe, l);
            path_d[l] = r.acc.per_vehicle(t, &xe_l, &r.x_ref);
            r.tally.tilt.see(&xe_l);
        }
        let path_d = path_d
            .iter()
            .any(Option::is_some)
            .then(|| pack(|l| path_d[l].unwrap_or(f64::NAN)));
        core.rest(t, &xe, e, dj, path_d);
        if k == cfg.steps {
            break;
        }
        let mut active = [false; MAX_LANES];
        for (a, r) in active.iter_mut().zip(runs.iter()) {
            *a = r.as_ref().is_some_and(|r| r.active());
        }
        let stepped = plant.step(t, &x, trig.as_ref(), &held, dt, &w_now, &active);
        w_end = stepped.wind_end.map(|w| (t + dt, w));
        // Read in place (the lanes' state is large: one copy a step, at the end).
        let next = &stepped.next;
        let next_e = plant.observe(next);
        let t_next = (k + 1) as f64 * dt;
        for (l, r) in active_lanes(&mut runs) {
            let xe_l = lane_of(&xe, l);
            if let Some(err) = stepped.failed[l] {
                log_last(plant, r, (l, k, t), &xe_l, &x, &u, wind_of(l), |r| {
                    lane_lyapunov(l, &xe_l, r)
                });
                let status = match err {
                    StepError::Singularity { theta } => Status::Singularity { t, theta },
                    StepError::Diverged => Status::Diverged { t },
                };
                r.stop(status, t, xe_l, &core, l);
                continue;
            }
            if plant.has_rotors() {
                let xl = plant.lane(&x, l);
                let nl = plant.lane(next, l);
                r.tally.energy += plant.step_rotor_energy(l, &xl, &nl, &r.cmd, dt);
                // The speeds that acted over this step, at both its ends (in between they lie
                // between the two: the motor lag is monotone under a held command).
                for y in [&xl, &nl] {
                    if let Some(rs) = plant.rotors(l, y, &r.cmd, r.saturated) {
                        r.tally.any = true;
                        r.tally.peak = rs.speeds.iter().fold(r.tally.peak, |m, w| m.max(*w));
                    }
                }
            }
            let ne_l = lane_of(&next_e, l);
            if let Some(status) = limit_status(r.guard, &r.envelope, t_next, &ne_l, &r.x_ref) {
                // The state past the limit is finite: it is the last state, logged and
                // measured.
                let ul = lane_of(&u, l);
                let w = wind_of(l);
                if log_last(plant, r, (l, k, t), &xe_l, &x, &u, w, |r| {
                    lane_lyapunov(l, &xe_l, r)
                })
                .is_none()
                {
                    continue;
                }
                r.stop(status, t_next, ne_l, &core, l);
                let v = lane_lyapunov(l, &ne_l, r);
                let nl = plant.lane(next, l);
                let e = plant.lane_energy(l, &nl);
                let w = plant.wind(l, t_next);
                if r.log(t_next, &ne_l, &ul, e, v, w, |c, s| {
                    plant.rotors(l, &nl, c, s)
                }) == Some(true)
                {
                    let xr_l = r.x_ref;
                    r.acc.step(t_next, dt, &ne_l, &ul, &xr_l);
                    r.tally.tilt.see(&ne_l);
                }
            }
        }
        x = stepped.next;
        xe = next_e;
        // A stopped lane flies its initial state again (so it never computes on NaN or
        // subnormal numbers); its results are already fixed. Lanes past the last vehicle
        // copy it, and follow it.
        for l in 0..T::LANES {
            let src = l.min(n - 1);
            if runs[src].as_ref().is_some_and(|r| !r.active()) {
                let x0_l = plant.lane(&x0, src);
                plant.set_lane(&mut x, l, &x0_l);
                for i in 0..12 {
                    xe[i].replace(l, x0e[i].extract(src));
                }
            }
        }
    }
    let end = cfg.steps as f64 * dt;
    for (l, mut r) in runs.into_iter().flatten().enumerate() {
        if let Some(e) = r.error.take() {
            out(Err(e));
            continue;
        }
        if r.active() {
            r.acc.set_core(core.lane(l));
        }
        let (status, end_time, final_state) = r
            .stopped
            .unwrap_or_else(|| (Status::Ok, end, lane_of(&xe, l)));
        out(Ok(Outcome {
            status,
            end_time,
            final_state,
            metrics: r.acc.finish(),
            rows: r.rows,
            rotors: r.tally.finish(),
            max_tilt: r.tally.tilt.get(),
            law_error: r.law_error.take(),
        }));
    }
}
