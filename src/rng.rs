//! The random generators of quadctl, a leaf module: SplitMix64 ([`splitmix64`], [`mix`],
//! [`SplitMix64`]: study draws and seeds, sensor streams, benchmark problems, the seeding of
//! the other) and xoshiro256** ([`Rng`]: turbulence and sensor noise). Each is defined here
//! only.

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
        (-2.0 * u1.libm_ln()).sqrt() * (std::f64::consts::TAU * u2).libm_cos()
    }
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
        (-2.0 * u1.libm_ln()).sqrt() * (2.0 * PI * u2).libm_cos()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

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
