//! Many flights of one design that differ only in their initial state and wind, flown in
//! parallel: in the batched engine's lanes when the law batches ([`batch::key`]), else one by
//! one in the engine at one lane. Both give the outcome [`crate::sim::engine::fly_one`] gives
//! for the flight alone (the lanes to round-off, `docs/performance.md`).

use super::AnalyzeError;
use crate::control::Controller;
use crate::lanes::Lane4;
use crate::metrics::Accumulator;
use crate::model::{Quadrotor, State};
use crate::scenario::Scenario;
use crate::sim::batch::{self, Member, Unsupported};
use crate::sim::engine;
use crate::sim::reference::Reference;
use crate::sim::{Discard, ModelPlant, Outcome, Simulation};
use crate::wind::{Aero, WindField};
use rayon::prelude::*;

/// Flights per parallel task (a multiple of the lane width).
const CHUNK: usize = 32;

/// The plant and law shared by every flight of a fleet.
pub(crate) struct Fleet<'a> {
    /// The design model.
    pub model: &'a Quadrotor,
    /// The aerodynamic force.
    pub aero: &'a Aero,
    /// The controller.
    pub controller: &'a dyn Controller,
    /// The reference.
    pub reference: &'a Reference,
    /// The numerics.
    pub cfg: &'a Simulation,
}

/// One flight of a fleet: its wind, initial state and metrics accumulator.
pub(crate) struct Flight<'a> {
    /// The air velocity field.
    pub wind: &'a dyn WindField,
    /// The initial state.
    pub x0: State,
    /// A fresh accumulator.
    pub acc: Accumulator,
}

/// Refuses the plants and options the analyses cannot fly (`what`: the analysis' name).
pub(crate) fn check_scenario(scenario: &Scenario, what: &str) -> Result<(), AnalyzeError> {
    if scenario.rigid_body().is_some() {
        return Err(AnalyzeError::Unsupported(format!(
            "{what} flies the design-model plant only; this scenario's `[plant] kind` is the \
             rigid-body plant (use `kind = \"design-model\"`, the default, to analyse it)"
        )));
    }
    if scenario.sensors().is_some() {
        return Err(AnalyzeError::Unsupported(format!(
            "{what} flies the true state; remove the scenario's `[sensors]` table to analyse it"
        )));
    }
    Ok(())
}

impl Fleet<'_> {
    /// Flies every flight (in parallel, order kept), calling `done(n)` as `n` more end.
    pub fn fly(&self, flights: Vec<Flight<'_>>, done: &(dyn Fn(u64) + Sync)) -> Vec<Outcome> {
        let mut chunks: Vec<Vec<Flight<'_>>> = Vec::new();
        let mut rest = flights;
        while !rest.is_empty() {
            let tail = rest.split_off(rest.len().min(CHUNK));
            chunks.push(rest);
            rest = tail;
        }
        let out: Vec<Vec<Outcome>> = chunks
            .into_par_iter()
            .map(|chunk| {
                let n = chunk.len() as u64;
                let o = self.fly_chunk(chunk);
                done(n);
                o
            })
            .collect();
        out.into_iter().flatten().collect()
    }

    fn fly_chunk(&self, chunk: Vec<Flight<'_>>) -> Vec<Outcome> {
        let vehicles: Vec<Member<'_>> = chunk
            .iter()
            .map(|f| Member {
                model: self.model,
                wind: f.wind,
                aero: self.aero,
                controller: self.controller,
                reference: self.reference,
                x0: f.x0,
                cfg: self.cfg,
                acc: f.acc.clone(),
            })
            .collect();
        match batch::fly::<Lane4>(vehicles) {
            Ok(o) => o,
            Err(Unsupported::Law | Unsupported::Mixed(_) | Unsupported::UsedAccumulator) => {
                chunk.into_iter().map(|f| self.fly_one(f)).collect()
            }
        }
    }

    /// One flight alone, in the engine at one lane.
    pub fn fly_one(&self, f: Flight<'_>) -> Outcome {
        let plant = ModelPlant::single(self.model, f.wind, self.aero);
        let flight = engine::Flight {
            controller: self.controller,
            reference: self.reference,
            x0: f.x0,
            acc: f.acc,
            sensors: None,
            inputs: None,
            sink: &mut Discard,
        };
        match engine::fly_one(&plant, self.cfg, flight) {
            Ok(o) => o,
            Err(never) => match never {},
        }
    }
}
