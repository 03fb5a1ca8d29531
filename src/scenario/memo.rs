//! What validating a varied scenario may reuse instead of computing it again: the designed
//! controllers, keyed by their design inputs (the design model, the weights and the entry),
//! and the wind fields, keyed by theirs (the `[wind]` table, the duration, the step and the
//! seed). A design and a wind field are pure functions of those inputs, so a reused one is
//! bit for bit the one a fresh validation would make.
//!
//! [`Memo::of`] holds one scenario's designs and wind (what `Scenario::with_overrides` reuses);
//! a study's variation (`study`) keeps a shared, bounded memo for all its samples, so that a
//! grid designs each distinct design input once.

use crate::control::config::WeightsConfig;
use crate::control::{ControllerConfig, Design, DesignError, Weights};
use crate::model::Quadrotor;
use crate::validate::Invalid;
use crate::wind::{Wind, WindConfig};
use std::collections::VecDeque;
use std::sync::{Arc, Mutex};

/// The most designs a memo keeps (the oldest go first): a grid over a few design keys
/// designs each of its cells' controllers once; a random axis over the vehicle misses every
/// time and only pays the comparisons.
pub const MAX_DESIGNS: usize = 64;

/// The most wind fields a memo keeps (a Dryden field of a 250 s flight at 10 ms is 0.6 MB).
pub const MAX_WINDS: usize = 8;

struct DesignEntry {
    model: Quadrotor,
    weights: Option<Weights>,
    thrust_range: Option<(f64, f64)>,
    config: ControllerConfig,
    design: Design,
}

struct WindEntry {
    config: WindConfig,
    duration: f64,
    dt: f64,
    seed: u64,
    wind: Arc<Wind>,
}

/// The most validated `[weights]` tables a memo keeps.
pub const MAX_WEIGHTS: usize = 4;

/// Designs, wind fields and validated weights by their inputs (thread-safe, bounded).
#[derive(Default)]
pub struct Memo {
    designs: Mutex<VecDeque<DesignEntry>>,
    winds: Mutex<VecDeque<WindEntry>>,
    weights: Mutex<VecDeque<(WeightsConfig, Weights)>>,
}

impl std::fmt::Debug for Memo {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Memo").finish_non_exhaustive()
    }
}

fn push_bounded<T>(q: &mut VecDeque<T>, item: T, cap: usize) {
    if q.len() >= cap {
        q.pop_front();
    }
    q.push_back(item);
}

impl Memo {
    /// A memo holding `s`'s designs and wind field.
    pub fn of(s: &super::Scenario) -> Memo {
        let memo = Memo::default();
        if let Ok(mut q) = memo.designs.lock() {
            for d in s.designs() {
                push_bounded(
                    &mut q,
                    DesignEntry {
                        model: *s.model(),
                        weights: s.weights().copied(),
                        thrust_range: s.thrust_range(),
                        config: d.config.clone(),
                        design: d.clone(),
                    },
                    MAX_DESIGNS,
                );
            }
        }
        if let (Ok(mut q), Some(c), Some(w)) = (memo.weights.lock(), &s.file().weights, s.weights())
        {
            q.push_back((c.clone(), *w));
        }
        if let Ok(mut q) = memo.winds.lock() {
            q.push_back(WindEntry {
                config: s.file().wind.clone(),
                duration: s.duration(),
                dt: s.sim().dt,
                seed: s.seed(),
                wind: s.wind.clone(),
            });
        }
        memo
    }

    /// The validated `[weights]` table `w` (its definiteness checks solve eigenvalue
    /// problems): a kept one, or `w.validate()` (kept when it succeeds).
    pub fn weights(&self, w: &WeightsConfig) -> Result<Weights, Invalid> {
        if let Ok(q) = self.weights.lock()
            && let Some((_, v)) = q.iter().find(|(c, _)| c == w)
        {
            return Ok(*v);
        }
        let v = w.validate()?;
        if let Ok(mut q) = self.weights.lock() {
            push_bounded(&mut q, (w.clone(), v), MAX_WEIGHTS);
        }
        Ok(v)
    }

    /// The design of entry `c` on `model` with `weights`: a kept one with the same inputs, or
    /// a new one (kept when it succeeds).
    pub fn design(
        &self,
        model: &Quadrotor,
        weights: Option<&Weights>,
        thrust_range: Option<(f64, f64)>,
        c: &ControllerConfig,
    ) -> Result<Design, DesignError> {
        if let Ok(q) = self.designs.lock()
            && let Some(e) = q.iter().find(|e| {
                e.model == *model
                    && e.config == *c
                    && e.weights.as_ref() == weights
                    && e.thrust_range == thrust_range
            })
        {
            return Ok(e.design.clone());
        }
        let d = c.design_for(model, weights, thrust_range)?;
        if let Ok(mut q) = self.designs.lock() {
            push_bounded(
                &mut q,
                DesignEntry {
                    model: *model,
                    weights: weights.copied(),
                    thrust_range,
                    config: c.clone(),
                    design: d.clone(),
                },
                MAX_DESIGNS,
            );
        }
        Ok(d)
    }

    /// The wind field of `config` for a run of `duration` at step `dt` seeded by `seed`: a
    /// kept one with the same inputs, or `build()` (kept when it succeeds).
    pub fn wind<E>(
        &self,
        (config, duration, dt, seed): (&WindConfig, f64, f64, u64),
        build: impl FnOnce() -> Result<Wind, E>,
    ) -> Result<Arc<Wind>, E> {
        let same = |e: &WindEntry| {
            e.seed == seed
                && e.duration.to_bits() == duration.to_bits()
                && e.dt.to_bits() == dt.to_bits()
                && e.config == *config
        };
        if let Ok(q) = self.winds.lock()
            && let Some(e) = q.iter().find(|e| same(e))
        {
            return Ok(e.wind.clone());
        }
        let w = Arc::new(build()?);
        if let Ok(mut q) = self.winds.lock() {
            push_bounded(
                &mut q,
                WindEntry {
                    config: config.clone(),
                    duration,
                    dt,
                    seed,
                    wind: w.clone(),
                },
                MAX_WINDS,
            );
        }
        Ok(w)
    }
}
