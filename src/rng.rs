//! The random generators of quadctl, a leaf module: SplitMix64 ([`splitmix64`], [`mix`],
//! [`SplitMix64`]: study draws and seeds, sensor streams, benchmark problems, the seeding of
//! the other) and xoshiro256** ([`Rng`]: turbulence and sensor noise). Each is defined here
//! only.

use crate::lanes::poly_sin_cos_f64;
use crate::math::Libm;
use std::f64::consts::PI;

/// φ · 2⁶⁴, the SplitMix64 increment.
pub const GOLDEN: u64 = 0x9E37_79B9_7F4A_7C15;

/// One SplitMix64 output for state `x` (the state advanced by [`GOLDEN`] first).
pub fn splitmix64(x: u64) -> u64 {
    let mut z = x.wrapping_add(GOLDEN);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// `sm(seed ^ sm(i ^ stream · φ))`: the seed of item `i` of stream `stream` (a study's
/// sample draws and seeds, docs/studies.md).
pub fn mix(seed: u64, i: u64, stream: u64) -> u64 {
    splitmix64(seed ^ splitmix64(i ^ stream.wrapping_mul(GOLDEN)))
}

/// A SplitMix64 generator.
#[derive(Debug, Clone)]
pub struct SplitMix64(u64);

impl SplitMix64 {
    /// Starts at `state`.
    pub fn new(state: u64) -> SplitMix64 {
        SplitMix64(state)
    }
    /// The next 64 bits.
    pub fn next_u64(&mut self) -> u64 {
        let out = splitmix64(self.0);
        self.0 = self.0.wrapping_add(GOLDEN);
        out
    }
    /// Uniform on [0, 1) with 53 random bits.
    pub fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }
    /// Standard normal (Box–Muller, the cosine branch: two uniforms per draw).
    pub fn normal(&mut self) -> f64 {
        let u1 = 1.0 - self.uniform(); // (0, 1]
        let u2 = self.uniform();
        box_muller(u1, u2).0
    }
}

/// The Box-Muller transform of two uniforms `u₁ ∈ (0, 1]`, `u₂`: `(r cos θ, r sin θ)` with
/// `r = √(−2 ln u₁)`, `θ = 2π u₂`, two independent standard normals (the cosine branch is the
/// one every generator's `normal` draws).
#[inline]
fn box_muller(u1: f64, u2: f64) -> (f64, f64) {
    let r = (-2.0 * u1.libm_ln()).sqrt();
    let (s, c) = poly_sin_cos_f64(2.0 * PI * u2);
    (r * c, r * s)
}

/// xoshiro256** seeded by SplitMix64: a small, fully specified generator so a seed gives the
/// same sequence on every platform and version.
#[derive(Debug, Clone)]
pub struct Rng {
    s: [u64; 4],
}

impl Rng {
    /// A generator from a 64-bit seed.
    pub fn new(seed: u64) -> Rng {
        let mut sm = SplitMix64::new(seed);
        let mut next = || sm.next_u64();
        Rng {
            s: [next(), next(), next(), next()],
        }
    }

    /// The next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        let result = self.s[1].wrapping_mul(5).rotate_left(7).wrapping_mul(9);
        let t = self.s[1] << 17;
        self.s[2] ^= self.s[0];
        self.s[3] ^= self.s[1];
        self.s[1] ^= self.s[2];
        self.s[0] ^= self.s[3];
        self.s[2] ^= t;
        self.s[3] = self.s[3].rotate_left(45);
        result
    }

    /// Uniform on (0, 1).
    pub fn uniform(&mut self) -> f64 {
        ((self.next_u64() >> 11) as f64 + 0.5) / (1u64 << 53) as f64
    }

    /// Standard normal (Box-Muller, one value per call).
    pub fn normal(&mut self) -> f64 {
        let u1 = self.uniform();
        let u2 = self.uniform();
        box_muller(u1, u2).0
    }
}

/// Standard normals from an [`Rng`] by Box-Muller using both branches: each pair of uniforms
/// `(u₁, u₂)` gives `r cos θ` and then `r sin θ`, `r = √(−2 ln u₁)`, `θ = 2π u₂` (two
/// independent standard normals), so a draw costs one uniform and half a logarithm, square
/// root and `sin_cos`. The first draw of each pair equals [`Rng::normal`]'s for the same
/// generator state. Dryden turbulence draws from this (docs/model.md §7.2).
#[derive(Debug, Clone)]
pub struct NormalPairs {
    rng: Rng,
    spare: Option<f64>,
}

impl NormalPairs {
    /// From a 64-bit seed (the generator [`Rng::new`]`(seed)`).
    pub fn new(seed: u64) -> NormalPairs {
        NormalPairs {
            rng: Rng::new(seed),
            spare: None,
        }
    }

    /// The next standard normal: the sine branch of the last pair if it is unused, otherwise
    /// the cosine branch of a new pair.
    pub fn normal(&mut self) -> f64 {
        if let Some(s) = self.spare.take() {
            return s;
        }
        let u1 = self.rng.uniform();
        let u2 = self.rng.uniform();
        let (c, s) = box_muller(u1, u2);
        self.spare = Some(s);
        c
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn normal_pairs_use_both_branches_of_one_pair_of_uniforms() {
        // The pair (r cos θ, r sin θ) from the uniforms of Rng: the cosine branch is
        // Rng::normal's draw, the sine branch the second, and the pair lies on the circle of
        // radius r = √(−2 ln u₁).
        let mut reference = Rng::new(42);
        let mut pairs = NormalPairs::new(42);
        for _ in 0..1000 {
            let mut uniforms = reference.clone();
            let u1 = uniforms.uniform();
            let u2 = uniforms.uniform();
            let c = pairs.normal();
            let s = pairs.normal();
            assert_eq!(c, reference.normal());
            let r2 = -2.0 * u1.libm_ln();
            assert!((c * c + s * s - r2).abs() <= 1e-13 * r2.max(1.0));
            assert!(
                (s.atan2(c) - (2.0 * PI * u2 - if u2 > 0.5 { 2.0 * PI } else { 0.0 })).abs()
                    < 1e-12
            );
        }
    }

    #[test]
    fn normal_pairs_have_unit_variance_and_uncorrelated_branches() {
        let mut g = NormalPairs::new(7);
        let n = 200_000;
        let (mut sum, mut sq, mut cross, mut kurt) = (0.0, 0.0, 0.0, 0.0);
        for _ in 0..n / 2 {
            let a = g.normal();
            let b = g.normal();
            sum += a + b;
            sq += a * a + b * b;
            kurt += a.powi(4) + b.powi(4);
            cross += a * b;
        }
        let nf = n as f64;
        // Standard errors: mean 1/√n, variance √(2/n), E[ab] √(2/n), E[x⁴] √(96/n).
        assert!((sum / nf).abs() < 5.0 / nf.sqrt());
        assert!((sq / nf - 1.0).abs() < 5.0 * (2.0 / nf).sqrt());
        assert!((cross / (nf / 2.0)).abs() < 5.0 * (2.0 / nf).sqrt());
        assert!((kurt / nf - 3.0).abs() < 5.0 * (96.0 / nf).sqrt());
    }

    #[test]
    fn splitmix_matches_the_reference_sequence() {
        // The published SplitMix64 sequence from state 0 (Vigna's splitmix64.c).
        let mut r = SplitMix64::new(0);
        assert_eq!(r.next_u64(), 0xe220_a839_7b1d_cdaf);
        assert_eq!(r.next_u64(), 0x6e78_9e6a_a1b9_65f4);
        assert_eq!(r.next_u64(), 0x06c4_5d18_8009_454f);
    }

    #[test]
    fn xoshiro_is_seeded_by_the_splitmix_sequence() {
        // xoshiro256**'s first output is rotl(s1 * 5, 7) * 9 of its state, the SplitMix64
        // sequence of the seed (the reference splitmix64.c values above for seed 0).
        let mut r = Rng::new(0);
        let s1: u64 = 0x6e78_9e6a_a1b9_65f4;
        assert_eq!(
            r.next_u64(),
            s1.wrapping_mul(5).rotate_left(7).wrapping_mul(9)
        );
    }
}
