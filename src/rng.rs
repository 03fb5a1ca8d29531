//! The random generators of quadctl, a leaf module: SplitMix64 ([`splitmix64`], [`mix`],
//! [`SplitMix64`]: study draws and seeds, sensor streams, benchmark problems, the seeding of
//! the other) and xoshiro256** ([`Rng`]: turbulence and sensor noise). Each is defined here
//! only.

#[cfg(target_arch = "x86_64")]
use crate::lanes::Isa;
use crate::lanes::{Lane4, Lanes, poly_sin_cos_f64};
use crate::math::Libm;
use nalgebra::SimdValue;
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
///
/// The pairs are made four at a time, in lanes (`box_muller_lanes`: the same numbers as
/// `box_muller`, bit for bit), and handed out in order; the generator runs up to eight
/// uniforms ahead of the draws, which nothing else sees.
#[derive(Debug, Clone)]
pub struct NormalPairs {
    rng: Rng,
    /// `r₀ cos θ₀, r₀ sin θ₀, r₁ cos θ₁, …` of the last four pairs.
    block: [f64; 2 * PAIRS],
    /// The next unused draw of `block` (`2 · PAIRS` when it is used up).
    next: usize,
}

/// The pairs [`NormalPairs`] makes at once.
const PAIRS: usize = 4;

impl NormalPairs {
    /// From a 64-bit seed (the generator [`Rng::new`]`(seed)`).
    pub fn new(seed: u64) -> NormalPairs {
        NormalPairs {
            rng: Rng::new(seed),
            block: [0.0; 2 * PAIRS],
            next: 2 * PAIRS,
        }
    }

    /// The next standard normal: the sine branch of the last pair if it is unused, otherwise
    /// the cosine branch of a new pair.
    #[inline]
    pub fn normal(&mut self) -> f64 {
        if self.next == 2 * PAIRS {
            self.refill();
        }
        let v = self.block[self.next];
        self.next += 1;
        v
    }

    /// The next four pairs, from the next eight uniforms (`u₁, u₂` of each pair in turn).
    fn refill(&mut self) {
        #[cfg(target_arch = "x86_64")]
        if Isa::active() == Isa::Avx2 {
            // SAFETY: the CPU has AVX2 (`Isa::active` checked it).
            unsafe { self.refill_avx2() };
            return;
        }
        self.refill_lanes();
    }

    /// [`NormalPairs::refill`] compiled for AVX2 (the same operations, in 256-bit registers).
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn refill_avx2(&mut self) {
        self.refill_lanes();
    }

    #[inline(always)]
    fn refill_lanes(&mut self) {
        let mut u1 = [0.0; PAIRS];
        let mut u2 = [0.0; PAIRS];
        for (a, b) in u1.iter_mut().zip(u2.iter_mut()) {
            *a = self.rng.uniform();
            *b = self.rng.uniform();
        }
        let (c, s) = box_muller_lanes(u1, u2);
        for p in 0..PAIRS {
            self.block[2 * p] = c[p];
            self.block[2 * p + 1] = s[p];
        }
        self.next = 0;
    }
}

/// [`box_muller`] for four pairs of uniforms at once, bit for bit: the logarithm by
/// [`ln_lanes`], the square root and the products lane by lane, the angle's sine and cosine by
/// [`Lanes::lane_sin_cos`] (the same polynomial as [`poly_sin_cos_f64`]).
#[inline(always)]
fn box_muller_lanes(u1: [f64; PAIRS], u2: [f64; PAIRS]) -> ([f64; PAIRS], [f64; PAIRS]) {
    let ln = ln_lanes(u1);
    let mut r = [0.0; PAIRS];
    for (r, l) in r.iter_mut().zip(ln) {
        *r = (-2.0 * l).sqrt();
    }
    let (s, c) = (Lane4::splat(2.0 * PI) * Lane4::from(u2)).lane_sin_cos();
    let (s, c) = (s.0, c.0);
    let mut cos = [0.0; PAIRS];
    let mut sin = [0.0; PAIRS];
    for p in 0..PAIRS {
        cos[p] = r[p] * c[p];
        sin[p] = r[p] * s[p];
    }
    (cos, sin)
}

/// fdlibm's `log` (the `libm` crate's, [`Libm::libm_ln`]) lane by lane, bit for bit: the
/// reduction `x = 2ᵏ (1 + f)` with `1 + f ∈ [√2/2, √2)`, then `s = f / (2 + f)` and the
/// degree-14 polynomial in `s`, each step the same IEEE operation. Branch-free for positive
/// normal finite lanes (every uniform of [`Rng`]); any other lane goes to `libm`.
#[inline(always)]
fn ln_lanes(x: [f64; PAIRS]) -> [f64; PAIRS] {
    // fdlibm's constants, by their bits (as its source gives them).
    const LN2_HI: f64 = f64::from_bits(0x3fe6_2e42_fee0_0000);
    const LN2_LO: f64 = f64::from_bits(0x3dea_39ef_3579_3c76);
    const LG: [f64; 7] = [
        f64::from_bits(0x3fe5_5555_5555_5593),
        f64::from_bits(0x3fd9_9999_9997_fa04),
        f64::from_bits(0x3fd2_4924_9422_9359),
        f64::from_bits(0x3fcc_71c5_1d8e_78af),
        f64::from_bits(0x3fc7_4664_96cb_03de),
        f64::from_bits(0x3fc3_9a09_d078_c69f),
        f64::from_bits(0x3fc2_f112_df3e_5244),
    ];
    let mut m = [0.0; PAIRS];
    let mut dk = [0.0; PAIRS];
    let mut plain = true;
    for p in 0..PAIRS {
        let ui = x[p].to_bits();
        let hx = (ui >> 32) as u32;
        // Positive, normal and finite: the main path of fdlibm's `log`.
        plain &= (0x0010_0000..0x7ff0_0000).contains(&hx);
        let hx = hx.wrapping_add(0x3ff0_0000 - 0x3fe6_a09e);
        dk[p] = f64::from(((hx >> 20) as i32) - 0x3ff);
        let hx = (hx & 0x000f_ffff) + 0x3fe6_a09e;
        m[p] = f64::from_bits((u64::from(hx) << 32) | (ui & 0xffff_ffff));
    }
    let mut out = [0.0; PAIRS];
    for p in 0..PAIRS {
        let f = m[p] - 1.0;
        let hfsq = 0.5 * f * f;
        let s = f / (2.0 + f);
        let z = s * s;
        let w = z * z;
        let t1 = w * (LG[1] + w * (LG[3] + w * LG[5]));
        let t2 = z * (LG[0] + w * (LG[2] + w * (LG[4] + w * LG[6])));
        let r = t2 + t1;
        out[p] = s * (hfsq + r) + dk[p] * LN2_LO - hfsq + f + dk[p] * LN2_HI;
    }
    if !plain {
        for p in 0..PAIRS {
            out[p] = x[p].libm_ln();
        }
    }
    out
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
    fn lanes_logarithm_is_libms_bit_for_bit() {
        // Every uniform Rng can give lies in [2⁻⁵⁴, 1 − 2⁻⁵⁴]; the reduction's boundary at
        // √2/2, powers of two, 1 and the special values (which take the libm lane) as well.
        let edges = [
            2f64.powi(-54),
            1.0 - 2f64.powi(-54),
            0.5,
            0.25,
            1.0,
            std::f64::consts::FRAC_1_SQRT_2,
            f64::from_bits(std::f64::consts::FRAC_1_SQRT_2.to_bits() - 1),
            f64::from_bits(std::f64::consts::FRAC_1_SQRT_2.to_bits() + 1),
            f64::from_bits(0x3fe6_a09e_0000_0000),
            f64::from_bits(0x3fe6_a09d_ffff_ffff),
            f64::MIN_POSITIVE,
            f64::MIN_POSITIVE / 8.0,
            0.0,
            -1.0,
            f64::INFINITY,
            f64::NAN,
            7.5,
            1e300,
        ];
        // One lane off the main path sends its whole block to libm, so each edge value goes
        // alone into every lane position of a block of plain lanes, and the random values in
        // blocks of four.
        let mut blocks = Vec::new();
        for &e in &edges {
            for p in 0..PAIRS {
                let mut x = [0.5; PAIRS];
                x[p] = e;
                blocks.push(x);
            }
        }
        let mut rng = Rng::new(5);
        let mut random: Vec<f64> = (0..100_000).map(|_| rng.uniform()).collect();
        random.extend((0..10_000).map(|_| rng.uniform().powi(40)));
        blocks.extend(random.chunks(PAIRS).map(|c| {
            let mut x = [0.5; PAIRS];
            x[..c.len()].copy_from_slice(c);
            x
        }));
        for x in blocks {
            let got = ln_lanes(x);
            for p in 0..PAIRS {
                let want = x[p].libm_ln();
                assert!(
                    got[p].to_bits() == want.to_bits() || (got[p].is_nan() && want.is_nan()),
                    "ln({:e}) = {:e}, libm {:e}",
                    x[p],
                    got[p],
                    want
                );
            }
        }
    }

    #[test]
    fn normal_pairs_are_the_scalar_transform_of_the_uniforms_in_order() {
        // Blocks of four pairs give the pairs box_muller makes one at a time, in the order
        // of the uniforms, across block boundaries, through the refill's AVX2 copy (where the
        // CPU has it) and its baseline-compiled form (whose sin_cos still follows
        // Isa::active; the kernels' own test covers both register widths).
        let mut uniforms = Rng::new(99);
        let mut pairs = NormalPairs::new(99);
        let mut baseline = NormalPairs::new(99);
        for i in 0..10_001 {
            let u1 = uniforms.uniform();
            let u2 = uniforms.uniform();
            let (c, s) = box_muller(u1, u2);
            assert_eq!(pairs.normal().to_bits(), c.to_bits(), "pair {i}, cosine");
            assert_eq!(pairs.normal().to_bits(), s.to_bits(), "pair {i}, sine");
            if baseline.next == 2 * PAIRS {
                baseline.refill_lanes();
            }
            assert_eq!(
                baseline.normal().to_bits(),
                c.to_bits(),
                "baseline pair {i}"
            );
            assert_eq!(
                baseline.normal().to_bits(),
                s.to_bits(),
                "baseline pair {i}"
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
