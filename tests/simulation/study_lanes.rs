//! Random batches of the flights studies fly four at a time (`runner::fly_batch`) against the
//! same flights alone (`runner::fly_metrics`, `quadctl run`'s engine): the rotor-level rigid
//! body with and without sensor noise, the wrench-actuated body under the geometric law with
//! and without its feed-forward, and the design model's flat feed-forward (issue 24: "every
//! lane result equals the scalar engine's to 1e-9, the existing proptest, now also over
//! rigid-body, sensor and feed-forward flights"). Statuses, end times and rows are equal;
//! every study metric is within 1e-9 relative.
//!
//! What would fail it: a lane reading a batch mate's state, wind, noise stream or held command;
//! a padded lane leaking into the others; a lane that stops early and keeps being counted; the
//! lanes kernel and the scalar step drifting apart.

use proptest::prelude::*;
use quadctl::runner::{batch_key, fly_batch, fly_metrics};
use quadctl::scenario::{Override, Scenario};
use quadctl::sim::Discard;
use quadctl::study::run::metric_values;

use crate::common::assert_metrics_match;

/// A shipped scenario's text, with its `[sensors]` table cut out when `sensors` is false.
fn shipped(name: &str, sensors: bool) -> String {
    let path = format!("{}/scenarios/{name}", env!("CARGO_MANIFEST_DIR"));
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{path}: {e}"));
    if sensors {
        return text;
    }
    match (text.find("[sensors]"), text.find("[weights]")) {
        (Some(a), Some(b)) if a < b => format!("{}{}", &text[..a], &text[b..]),
        _ => text,
    }
}

fn with(base: &Scenario, sets: &[(&str, toml::Value)]) -> Option<Scenario> {
    let o: Vec<Override> = sets
        .iter()
        .map(|(k, v)| Override::new(k, v.clone()).expect("a known key"))
        .collect();
    match base.with_overrides(&o) {
        Ok(s) => Some(s),
        Err(e) => {
            eprintln!("refused: {e}");
            None
        }
    }
}

fn float(v: f64) -> toml::Value {
    toml::Value::Float(v)
}

fn floats(v: &[f64]) -> toml::Value {
    toml::Value::Array(v.iter().copied().map(float).collect())
}

/// Flies `items` together and alone and compares them.
fn same_batched_and_alone(items: &[(Scenario, &str)]) -> Result<(), TestCaseError> {
    let pairs: Vec<_> = items
        .iter()
        .map(|(s, l)| {
            let d = s
                .designs()
                .iter()
                .find(|d| d.label == *l)
                .unwrap_or_else(|| panic!("no design {l}"));
            (s, d)
        })
        .collect();
    let keys: Vec<_> = pairs.iter().map(|(s, d)| batch_key(s, d)).collect();
    // Only flights of one batch key share lanes; studies fly the others apart.
    prop_assume!(keys.iter().all(|k| keys[0].matches(k).is_ok()));
    let mut sinks = vec![Discard; pairs.len()];
    let outs = fly_batch(&pairs, &mut sinks).expect("one batch key");
    prop_assert_eq!(outs.len(), pairs.len());
    for (i, ((s, d), o)) in pairs.iter().zip(outs).enumerate() {
        let Ok(got) = o;
        let want = fly_metrics(s, d).outcome;
        let what = format!("lane {i} of {}, {}", pairs.len(), d.label);
        prop_assert_eq!(&got.status, &want.status, "{}", what);
        prop_assert_eq!(got.end_time, want.end_time, "{}", what);
        prop_assert_eq!(got.rows, want.rows, "{}", what);
        assert_metrics_match(&metric_values(&got, s), &metric_values(&want, s), &what);
    }
    Ok(())
}

proptest! {
    // A fixed seed: CI runs the same cases every time (a random one made another proptest
    // pass or fail by chance); the cases below still span the families and batch sizes.
    #![proptest_config(ProptestConfig {
        cases: 12,
        rng_seed: proptest::test_runner::RngSeed::Fixed(20_261_219),
        ..ProptestConfig::default()
    })]

    /// The Crazyflie on its rotors (motor lag, saturation, drag), with or without sensor
    /// noise, each lane its own mass, gust, noise seed and initial attitude.
    #[test]
    fn rigid_body_batches_equal_their_flights_alone(
        lanes in prop::collection::vec((
            0.85f64..1.25,
            0.0f64..3.0,
            0u64..1_000,
            prop::array::uniform3(-0.4f64..0.4),
        ), 1..5),
        sensors in any::<bool>(),
        lqr in any::<bool>(),
    ) {
        let base = Scenario::from_toml(&shipped("crazyflie-hover-gust.toml", sensors))
            .expect("the shipped scenario");
        let label = if lqr { "lqr" } else { "energy" };
        let items: Vec<(Scenario, &str)> = lanes
            .iter()
            .filter_map(|&(m, peak, seed, att)| {
                with(&base, &[
                    ("simulation.duration", float(0.6)),
                    ("wind.onset", float(0.1)),
                    ("wind.rise_time", float(0.1)),
                    ("wind.peak", float(peak)),
                    ("vehicle.mass", float(0.03 * m)),
                    ("simulation.seed", toml::Value::Integer(seed as i64)),
                    ("initial.attitude", floats(&att)),
                ])
            })
            .map(|s| (s, label))
            .collect();
        prop_assume!(!items.is_empty());
        same_batched_and_alone(&items)?;
    }

    /// The wrench-actuated body under the geometric law (with and without its feed-forward)
    /// on Lee's helix, and the design model's flat feed-forward on the circle, each lane its
    /// own speed or radius.
    #[test]
    fn feedforward_batches_equal_their_flights_alone(
        values in prop::collection::vec(0.0f64..1.0, 1..5),
        family in 0usize..4,
    ) {
        let (file, key, lo, hi, label) = [
            ("lee-case1-helix.toml", "reference.omega", 2.5, 3.5, "geometric"),
            ("lee-case1-helix.toml", "reference.omega", 2.5, 3.5, "geometric-no-ff"),
            ("circle-tracking.toml", "reference.radius", 3.0, 6.0, "energy-flat"),
            ("circle-tracking.toml", "reference.radius", 3.0, 6.0, "lqr-flat"),
        ][family];
        let base = Scenario::from_toml(&shipped(file, true)).expect("the shipped scenario");
        let items: Vec<(Scenario, &str)> = values
            .iter()
            .filter_map(|&u| {
                with(&base, &[
                    ("simulation.duration", float(1.0)),
                    (key, float(lo + (hi - lo) * u)),
                ])
            })
            .map(|s| (s, label))
            .collect();
        prop_assume!(!items.is_empty());
        same_batched_and_alone(&items)?;
    }
}
