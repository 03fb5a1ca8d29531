//! Batches of design-model flights in SIMD lanes (`docs/performance.md`): which flights may
//! share lanes ([`key`]) and [`fly`], which packs them four at a time into the one simulation
//! loop ([`crate::sim::engine`]) with the design model in lanes ([`ModelPlant`]) and the
//! built-in lanes law ([`BuiltinLaw`]).
//!
//! Studies fly thousands of variations of one scenario. Here they fly four at a time in
//! `simba`'s `WideF64x4` lanes (structure of arrays: each lane is one vehicle with its own
//! mass, inertia, gains, wind and initial state), through the one generic implementation of
//! the model ([`crate::model::Model`]), the laws ([`crate::control::lanes`]), the aerodynamic
//! force ([`crate::wind::AeroL`]) and RK4 ([`crate::sim::integrate::rk4_model`]) that a flight
//! alone flies at `f64`. Each lane keeps its own status and gets the outcome the vehicle
//! flown alone gets (to round-off: 1e-9 relative or better on a well-conditioned flight; bit
//! for bit at lane type `f64`).
//!
//! What [`fly`] takes: the design-model plant with any wind field and any [`Aero`] kind, the
//! energy-based law, LQR and pole placement (without feed-forward), without sensors, metrics
//! only. Everything else flies in the engine directly ([`crate::sim::engine::fly_auto`]).

use crate::control::{BuiltinLaw, Controller, LawForm};
use crate::lanes::{Isa, Lanes};
use crate::metrics::Accumulator;
use crate::model::{Quadrotor, State};
use crate::sim::engine::{self, Flight};
use crate::sim::model_plant::ModelKey;
use crate::sim::reference::Reference;
use crate::sim::{Discard, ModelPlant, Outcome, Simulation};
use crate::wind::{Aero, WindField};

pub use crate::control::lane_law::MAX_LANES;
pub use crate::lanes::Lane4;
pub use crate::plant::seam::StateL;
pub use crate::sim::engine::Unsupported;

/// One member of a batch: a vehicle (design model, wind, aerodynamic force) and its flight.
pub struct Member<'a> {
    /// The design model (the plant).
    pub model: &'a Quadrotor,
    /// The air velocity field.
    pub wind: &'a dyn WindField,
    /// The aerodynamic force.
    pub aero: &'a Aero,
    /// The controller.
    pub controller: &'a dyn Controller,
    /// The reference.
    pub reference: &'a Reference,
    /// The initial state.
    pub x0: State,
    /// The numerics (shared by a batch).
    pub cfg: &'a Simulation,
    /// The metrics accumulator.
    pub acc: Accumulator,
}

/// What flights sharing a batch must have in common: the law (one lanes form, or each its own
/// controller), the plant's kind and what its lanes share, and the numerics.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BatchKey {
    law: Option<LawForm>,
    plant: PlantKey,
    numerics: NumericsKey,
}

/// The plant part of a [`BatchKey`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PlantKey {
    /// The design model ([`ModelPlant`]).
    Model(ModelKey),
    /// A scalar plant per lane ([`crate::plant::PerLane`]), by its kind's name.
    PerLane(&'static str),
}

/// The numerics part of a [`BatchKey`].
#[derive(Debug, Clone, Copy, PartialEq)]
struct NumericsKey {
    dt: f64,
    control_every: usize,
    steps: usize,
    log_stride: usize,
    guard: f64,
    envelope: crate::sim::Envelope,
}

impl NumericsKey {
    fn of(cfg: &Simulation) -> NumericsKey {
        NumericsKey {
            dt: cfg.dt,
            control_every: cfg.control_every.max(1),
            steps: cfg.steps,
            log_stride: cfg.log_stride.max(1),
            guard: cfg.singularity_guard,
            envelope: cfg.envelope,
        }
    }
}

impl BatchKey {
    /// The key of a flight: its law's lanes form (`None`: flown by its own controller), its
    /// plant's key and its numerics.
    pub fn new(law: Option<LawForm>, plant: PlantKey, cfg: &Simulation) -> BatchKey {
        BatchKey {
            law,
            plant,
            numerics: NumericsKey::of(cfg),
        }
    }

    /// `Ok` when `other` may share a batch with `self`, else what differs.
    pub fn matches(&self, other: &BatchKey) -> Result<(), Unsupported> {
        if self.law.map(law_kind) != other.law.map(law_kind) {
            return Err(Unsupported::Mixed("the controller"));
        }
        if self.law != other.law {
            return Err(Unsupported::Mixed("the thrust model"));
        }
        match (self.plant, other.plant) {
            (PlantKey::Model(a), PlantKey::Model(b)) => {
                a.matches(&b).map_err(Unsupported::Mixed)?
            }
            (a, b) if a != b => return Err(Unsupported::Mixed("the plant")),
            _ => {}
        }
        if self.numerics != other.numerics {
            return Err(Unsupported::Mixed("the numerics ([simulation])"));
        }
        Ok(())
    }
}

/// The law's form without its thrust model (what "the controller" differs in).
fn law_kind(f: LawForm) -> u8 {
    match f {
        LawForm::Energy(_) => 0,
        LawForm::Linear {
            lyapunov: false, ..
        } => 1,
        LawForm::Linear { lyapunov: true, .. } => 2,
    }
}

/// The batch key of `v` for [`fly`], or why it cannot fly there (a law without a lanes form).
pub fn key(v: &Member<'_>) -> Result<BatchKey, Unsupported> {
    let law = LawForm::of(v.controller).ok_or(Unsupported::Law)?;
    Ok(BatchKey::new(
        Some(law),
        PlantKey::Model(ModelKey::of(v.model, v.aero)),
        v.cfg,
    ))
}

/// Flies every vehicle, `T::LANES` at a time, and returns their outcomes in order. All must
/// share one [`BatchKey`] (else [`Unsupported`] and nothing is flown).
pub fn fly<T: Lanes>(vehicles: Vec<Member<'_>>) -> Result<Vec<Outcome>, Unsupported> {
    fly_on::<T>(Isa::active(), vehicles)
}

/// [`fly`] on the given instruction set (`Isa::Avx2` on a CPU without AVX2 falls back to the
/// baseline); both give the same numbers.
pub fn fly_on<T: Lanes>(isa: Isa, vehicles: Vec<Member<'_>>) -> Result<Vec<Outcome>, Unsupported> {
    let Some(first) = vehicles.first() else {
        return Ok(Vec::new());
    };
    let k0 = key(first)?;
    for v in &vehicles {
        k0.matches(&key(v)?)?;
        if !v.acc.is_fresh() {
            return Err(Unsupported::UsedAccumulator);
        }
    }
    let mut out = Vec::with_capacity(vehicles.len());
    for chunk in vehicles.chunks(T::LANES) {
        out.extend(fly_chunk::<T>(isa, chunk)?);
    }
    Ok(out)
}

/// One chunk of at most `T::LANES` vehicles sharing a key, in the engine.
fn fly_chunk<T: Lanes>(isa: Isa, chunk: &[Member<'_>]) -> Result<Vec<Outcome>, Unsupported> {
    let parts: Vec<(&Quadrotor, &dyn WindField, &Aero)> =
        chunk.iter().map(|v| (v.model, v.wind, v.aero)).collect();
    let plant = ModelPlant::<T>::new(&parts).map_err(Unsupported::Mixed)?;
    let controllers: Vec<&dyn Controller> = chunk.iter().map(|v| v.controller).collect();
    let law = BuiltinLaw::<T>::pack(&controllers).ok_or(Unsupported::Law)?;
    let mut sinks = vec![Discard; chunk.len()];
    let flights: Vec<Flight<'_, State, Discard>> = chunk
        .iter()
        .zip(sinks.iter_mut())
        .map(|(v, sink)| Flight {
            controller: v.controller,
            reference: v.reference,
            x0: v.x0,
            acc: v.acc.clone(),
            sensors: None,
            inputs: None,
            sink,
        })
        .collect();
    let out = engine::fly_on(isa, &plant, Some(&law), chunk[0].cfg, flights)?;
    Ok(out
        .into_iter()
        .map(|o| match o {
            Ok(o) => o,
            Err(never) => match never {},
        })
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::lanes::{Lanes, POLY_SIN_COS_RANGE};
    use nalgebra::SimdValue;

    /// The lanes' `sin_cos` against `f64::sin_cos` on the angles a flight sees and beyond
    /// (to the reduction's range, and past it where lanes fall back to `f64::sin_cos`): within
    /// 2 ulp of the magnitude-1 result, and every lane of a vector agrees with the same value
    /// flown alone.
    #[test]
    fn lane_sin_cos_is_within_two_ulp() {
        let mut worst = 0.0f64;
        let mut n = 0;
        let mut rng = crate::rng::Rng::new(11);
        for i in 0..400_000 {
            let a = match i % 4 {
                0 => -20.0 + 40.0 * rng.uniform(),
                1 => (rng.uniform() - 0.5) * 1e-3,
                2 => (rng.uniform() - 0.5) * 2.0 * POLY_SIN_COS_RANGE,
                _ => (rng.uniform() - 0.5) * 1e9,
            };
            let v = Lane4::from([a, -a, 0.5 * a, 1.0]);
            let (s, c) = v.lane_sin_cos();
            for (l, x) in [a, -a, 0.5 * a, 1.0].into_iter().enumerate() {
                let (rs, rc) = x.sin_cos();
                worst = worst
                    .max((s.extract(l) - rs).abs())
                    .max((c.extract(l) - rc).abs());
            }
            n += 1;
        }
        assert_eq!(n, 400_000);
        assert!(worst <= 2.0 * f64::EPSILON, "worst |Δ| = {worst:e}");
        let (s, c) = Lane4::from([0.0, f64::NAN, f64::INFINITY, -0.0]).lane_sin_cos();
        assert_eq!((s.extract(0), c.extract(0)), (0.0, 1.0));
        assert!(s.extract(1).is_nan() && c.extract(1).is_nan());
        assert!(s.extract(2).is_nan() && c.extract(2).is_nan());
        assert_eq!(c.extract(3), 1.0);
        eprintln!("worst |Δ| = {worst:e}");
        assert_eq!(<Lane4 as SimdValue>::LANES, 4);
        assert_eq!(<f64 as SimdValue>::LANES, 1);
    }
}
