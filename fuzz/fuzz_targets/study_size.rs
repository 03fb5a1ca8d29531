//! Fuzzes study sizes: grids of up to 24 axes with lengths up to 2⁴⁰, `samples`, `replicates`,
//! `limit` and shards, resolved against the paper's case 2. A study is refused with a typed
//! error or laid out within the documented limits, with the sample count equal to the exact
//! product; every shard's range lies inside the study and the shards partition it. Never a
//! panic, a wrapped product or an allocation sized by an unchecked count.
#![no_main]

use libfuzzer_sys::fuzz_target;
use quadctl::study::sample::{MAX_AGGREGATES, MAX_RUNS, MAX_SAMPLES};
use quadctl::study::{Shard, Study, StudyFile};
use std::sync::OnceLock;

static BASE: OnceLock<quadctl::scenario::Scenario> = OnceLock::new();

/// A size from 5 input bytes: small ones often, up to 2⁴⁰.
fn size(b: &[u8]) -> u64 {
    let v = b.iter().fold(0u64, |a, x| (a << 8) | u64::from(*x));
    match b.first().copied().unwrap_or(0) % 4 {
        0 => v % 4,
        1 => v % 1000,
        _ => v,
    }
}

fuzz_target!(|data: &[u8]| {
    if data.len() < 16 {
        return;
    }
    let base = BASE.get_or_init(|| {
        quadctl::scenario::Scenario::from_toml(quadctl::reproduce::CASE2_TOML).expect("case 2")
    });
    let (head, axes) = data.split_at(16);
    let samples = size(&head[0..5]).max(1);
    let replicates = size(&head[5..10]).max(1);
    let limit = (head[10] % 2 == 0).then(|| size(&head[11..16]));
    let mut text = format!(
        "name = \"fuzz\"\nscenario = \"case2.toml\"\nseed = 1\nsamples = {samples}\nreplicates = {replicates}\n"
    );
    if let Some(l) = limit {
        text.push_str(&format!("limit = {}\n", l.max(1)));
    }
    if samples > 1 {
        text.push_str("[[random]]\nkey = \"wind.peak\"\ndist = \"uniform\"\nlow = 0.0\nhigh = 1.0\n");
    }
    let mut lens: Vec<u128> = Vec::new();
    for (i, c) in axes.chunks_exact(5).take(24).enumerate() {
        let n = size(c).max(1);
        lens.push(u128::from(n));
        let key = if i % 2 == 0 { "wind.onset" } else { "controllers[0].k_e" };
        text.push_str(&format!(
            "[[grid]]\nkey = \"{key}\"\nlinspace = [1.0, 2.0, {n}]\n"
        ));
    }
    let Ok(file) = StudyFile::parse(&text) else {
        return;
    };
    if file.validate().is_err() {
        return;
    }
    let Ok(study) = Study::resolve("fuzz.toml", file, base) else {
        return;
    };
    let l = &study.layout;
    let all: u128 = lens
        .iter()
        .product::<u128>()
        .saturating_mul(u128::from(samples))
        .saturating_mul(u128::from(replicates));
    let want = limit.map_or(all, |x| all.min(u128::from(x.max(1))));
    assert_eq!(u128::from(l.total), want, "{text}");
    assert!(l.total <= MAX_SAMPLES);
    assert!(u128::from(l.total) * l.controllers.len() as u128 <= u128::from(MAX_RUNS));
    let _ = MAX_AGGREGATES;
    // Shards partition the samples.
    let n = u64::from(head[12]).max(1).min(l.total.max(1));
    let mut next = 0;
    for i in 1..=n {
        let r = Shard { index: i, count: n }.range(l.total);
        assert_eq!(r.start, next);
        assert!(r.end >= r.start && r.end <= l.total);
        next = r.end;
    }
    assert_eq!(next, l.total);
});
