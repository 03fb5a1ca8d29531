//! The batched engine's two instruction-set paths (`lanes::Isa`): the AVX2 path chosen at run
//! time and the SSE2 baseline every x86-64 CPU runs give the same numbers, bit for bit, on
//! flights of every status (a fused multiply-add or a reordered sum on one path would fail
//! this).

use quadctl::lanes::Isa;
use quadctl::runner::batch_vehicle;
use quadctl::scenario::{Override, Scenario};
use quadctl::sim::{Outcome, batch};

const CASE1: &str = include_str!("../../scenarios/paper-case1-inspection.toml");
const CASE2: &str = include_str!("../../scenarios/paper-case2-wind-gust.toml");

fn set(text: &str, overrides: &[String]) -> Scenario {
    let o: Vec<Override> = overrides.iter().map(|t| t.parse().unwrap()).collect();
    Scenario::from_toml(text)
        .unwrap()
        .with_overrides(&o)
        .unwrap_or_else(|e| panic!("{overrides:?}: {e}"))
}

/// Every number of an outcome, as bits (status, time, state, rows, metrics).
fn bits(o: &Outcome) -> String {
    format!("{o:?}")
}

#[test]
fn avx2_and_baseline_paths_fly_the_same_numbers() {
    if Isa::detected() != Isa::Avx2 {
        eprintln!("this CPU has no AVX2: only the baseline path exists here");
        return;
    }
    // Vehicles that differ per lane (mass, gain, gust), some of which tumble or diverge, with
    // a batch size that leaves a padded chunk.
    let mut scenarios = Vec::new();
    for (i, (text, label)) in [(CASE2, "energy"), (CASE1, "pole-placement"), (CASE2, "lqr")]
        .into_iter()
        .enumerate()
    {
        let mut v = Vec::new();
        for j in 0..6 {
            let k = (i * 6 + j) as f64;
            let mut o = vec![format!("vehicle.mass={}", 0.6 + 0.15 * k)];
            if text == CASE2 {
                o.push(format!("wind.peak={}", 2.0 + 9.0 * (k % 4.0)));
                o.push(format!("controllers[0].k_e={}", 0.01 * 10f64.powf(k % 5.0)));
            }
            v.push(set(text, &o));
        }
        scenarios.push((v, label));
    }
    for (set_of, label) in &scenarios {
        let vehicles = || -> Vec<_> {
            set_of
                .iter()
                .map(|s| batch_vehicle(s, s.select(Some(label))[0]).unwrap())
                .collect()
        };
        let fast = batch::fly_on::<batch::Lane4>(Isa::Avx2, vehicles()).unwrap();
        let base = batch::fly_on::<batch::Lane4>(Isa::Baseline, vehicles()).unwrap();
        assert_eq!(fast.len(), base.len());
        for (a, b) in fast.iter().zip(&base) {
            assert_eq!(bits(a), bits(b), "{label}: the two paths differ");
        }
    }
}
