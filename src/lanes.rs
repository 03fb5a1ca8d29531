//! Lane types: `f64` (one vehicle) or `simba`'s `AutoF64x4` (four vehicles: plain `[f64; 4]`
//! arrays that the compiler turns into one AVX2 register where the CPU has it, two SSE2
//! registers elsewhere; see [`Isa`]), and the few operations the generic model, laws and integrator need beyond
//! `SimdRealField`: a lane-wise `sin_cos` (one polynomial at every width, so a flight's numbers
//! depend neither on the lane width nor on the CPU), finiteness masks, and packing one `f64` per lane.
//!
//! The model (`crate::model`), the laws (`crate::control`), the aerodynamic force
//! (`crate::wind`) and RK4 (`crate::sim::integrate`) are written once over [`Lanes`];
//! the scalar engine flies them at `f64` and the batched engine (`crate::sim::batch`) in
//! [`Lane4`].

use nalgebra::{SVector, SimdBool, SimdRealField, SimdValue};

/// Four `f64` lanes: element-wise arithmetic on `[f64; 4]`, compiled for the instruction set
/// chosen at run time ([`Isa`]). The same IEEE operations in the same order on every path
/// (no fused multiply-adds), so results do not depend on the CPU.
pub type Lane4 = simba::simd::AutoF64x4;

/// The instruction set the batched engine's lanes are compiled for, chosen at run time: the
/// default build runs on any x86-64 CPU, and takes the AVX2 path where the CPU has it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Isa {
    /// SSE2, which every x86-64 CPU has (and any other architecture's default).
    Baseline,
    /// AVX2: one 256-bit register per four lanes (x86-64 only).
    Avx2,
}

impl Isa {
    /// The environment variable that forces the baseline path (`QUADCTL_SIMD=baseline`), to
    /// compare the paths on one machine.
    pub const ENV: &'static str = "QUADCTL_SIMD";

    /// The best instruction set this CPU has, unless [`Isa::ENV`] says `baseline`.
    pub fn active() -> Isa {
        static ACTIVE: std::sync::OnceLock<Isa> = std::sync::OnceLock::new();
        *ACTIVE.get_or_init(|| {
            if std::env::var(Isa::ENV).is_ok_and(|v| v == "baseline") {
                Isa::Baseline
            } else {
                Isa::detected()
            }
        })
    }

    /// The best instruction set this CPU has.
    pub fn detected() -> Isa {
        #[cfg(target_arch = "x86_64")]
        {
            if std::arch::is_x86_feature_detected!("avx2") {
                return Isa::Avx2;
            }
        }
        Isa::Baseline
    }

    /// The name (`baseline`, `avx2`), as benchmarks report it.
    pub fn name(self) -> &'static str {
        match self {
            Isa::Baseline => "baseline",
            Isa::Avx2 => "avx2",
        }
    }
}

/// A lane type: `f64`, or several `f64` lanes evaluated together.
pub trait Lanes: SimdRealField<Element = f64> + Copy {
    /// `(sin x, cos x)` lane by lane: [`poly_sin_cos`] at every width (the C library's
    /// `sin_cos` picks an FMA variant on some CPUs and would make results depend on the
    /// machine).
    fn lane_sin_cos(self) -> (Self, Self);
}

impl Lanes for f64 {
    #[inline(always)]
    fn lane_sin_cos(self) -> (f64, f64) {
        poly_sin_cos_f64(self)
    }
}

impl Lanes for Lane4 {
    #[inline(always)]
    fn lane_sin_cos(self) -> (Self, Self) {
        #[cfg(target_arch = "x86_64")]
        {
            x86::poly_sin_cos(self)
        }
        #[cfg(not(target_arch = "x86_64"))]
        {
            poly_sin_cos(self)
        }
    }
}

/// [`poly_sin_cos`] for [`Lane4`] in x86-64 vector registers, bit for bit: the same IEEE
/// operations, with `floor`'s and the quadrant's selects done by masks (a compare gives an
/// all-ones or all-zeros lane; a select is `(a & m) | (b & !m)`, a negation an exclusive or
/// with the sign bit). `simba`'s masks are arrays of `bool` and its `select` a branch per lane,
/// and the compiler split the generic form's lanes apart again: about 285 instructions a call,
/// against about 180 in two SSE2 halves and about 100 in one AVX2 register ([`Isa`] picks;
/// both give the same numbers).
#[cfg(target_arch = "x86_64")]
mod x86 {
    use super::{COS_POLY, Isa, Lane4, PIO2, POLY_SIN_COS_RANGE, ROUND_TO_INTEGER, SIN_POLY};
    use std::arch::x86_64::*;

    /// The register operations the kernel needs, on two (`__m128d`) or four (`__m256d`)
    /// lanes, each one intrinsic (the loads and stores with their slice's bounds check).
    ///
    /// # Safety
    /// The methods execute the instructions of their register type's instruction set:
    /// implement it only for register types whose instructions [`lanes`] callers check for
    /// (SSE2 is part of every x86-64 CPU; AVX2 is reached only under `poly_sin_cos_avx2`).
    unsafe trait Pd: Copy {
        const LANES: usize;
        fn splat(v: f64) -> Self;
        fn load(v: &[f64]) -> Self;
        fn store(self, out: &mut [f64]);
        fn add(self, b: Self) -> Self;
        fn sub(self, b: Self) -> Self;
        fn mul(self, b: Self) -> Self;
        fn and(self, b: Self) -> Self;
        /// `!self & b`.
        fn and_not(self, b: Self) -> Self;
        fn or(self, b: Self) -> Self;
        fn xor(self, b: Self) -> Self;
        fn eq(self, b: Self) -> Self;
        fn gt(self, b: Self) -> Self;
        fn ge(self, b: Self) -> Self;
        fn le(self, b: Self) -> Self;
        /// Bit `l` set where lane `l`'s sign (mask) bit is.
        fn bits(self) -> i32;
    }

    /// `impl Pd` for a register type from its intrinsics, one per method, in the order of
    /// the trait (a compare is any expression callable on two registers).
    macro_rules! impl_pd {
        ($v:ty, $lanes:literal, $set1:ident, $load:ident, $store:ident, $add:ident,
         $sub:ident, $mul:ident, $and:ident, $andnot:ident, $or:ident, $xor:ident,
         $eq:expr, $gt:expr, $ge:expr, $le:expr, $movemask:ident) => {
            unsafe impl Pd for $v {
                const LANES: usize = $lanes;
                #[inline(always)]
                fn splat(v: f64) -> Self {
                    unsafe { $set1(v) }
                }
                #[inline(always)]
                fn load(v: &[f64]) -> Self {
                    let v = &v[..$lanes];
                    unsafe { $load(v.as_ptr()) }
                }
                #[inline(always)]
                fn store(self, out: &mut [f64]) {
                    let out = &mut out[..$lanes];
                    unsafe { $store(out.as_mut_ptr(), self) }
                }
                #[inline(always)]
                fn add(self, b: Self) -> Self {
                    unsafe { $add(self, b) }
                }
                #[inline(always)]
                fn sub(self, b: Self) -> Self {
                    unsafe { $sub(self, b) }
                }
                #[inline(always)]
                fn mul(self, b: Self) -> Self {
                    unsafe { $mul(self, b) }
                }
                #[inline(always)]
                fn and(self, b: Self) -> Self {
                    unsafe { $and(self, b) }
                }
                #[inline(always)]
                fn and_not(self, b: Self) -> Self {
                    unsafe { $andnot(self, b) }
                }
                #[inline(always)]
                fn or(self, b: Self) -> Self {
                    unsafe { $or(self, b) }
                }
                #[inline(always)]
                fn xor(self, b: Self) -> Self {
                    unsafe { $xor(self, b) }
                }
                #[inline(always)]
                fn eq(self, b: Self) -> Self {
                    unsafe { $eq(self, b) }
                }
                #[inline(always)]
                fn gt(self, b: Self) -> Self {
                    unsafe { $gt(self, b) }
                }
                #[inline(always)]
                fn ge(self, b: Self) -> Self {
                    unsafe { $ge(self, b) }
                }
                #[inline(always)]
                fn le(self, b: Self) -> Self {
                    unsafe { $le(self, b) }
                }
                #[inline(always)]
                fn bits(self) -> i32 {
                    unsafe { $movemask(self) }
                }
            }
        };
    }

    // SAFETY (every method): SSE2 is part of every x86-64 CPU; the loads and stores take
    // slices of exactly two `f64` (the slice index checks it).
    impl_pd!(
        __m128d,
        2,
        _mm_set1_pd,
        _mm_loadu_pd,
        _mm_storeu_pd,
        _mm_add_pd,
        _mm_sub_pd,
        _mm_mul_pd,
        _mm_and_pd,
        _mm_andnot_pd,
        _mm_or_pd,
        _mm_xor_pd,
        _mm_cmpeq_pd,
        _mm_cmpgt_pd,
        _mm_cmpge_pd,
        _mm_cmple_pd,
        _mm_movemask_pd
    );

    // SAFETY (every method): only reached from `poly_sin_cos_avx2`, which runs where the CPU
    // has AVX2 (`Isa::Avx2`); the loads and stores take slices of exactly four `f64`.
    impl_pd!(
        __m256d,
        4,
        _mm256_set1_pd,
        _mm256_loadu_pd,
        _mm256_storeu_pd,
        _mm256_add_pd,
        _mm256_sub_pd,
        _mm256_mul_pd,
        _mm256_and_pd,
        _mm256_andnot_pd,
        _mm256_or_pd,
        _mm256_xor_pd,
        _mm256_cmp_pd::<_CMP_EQ_OQ>,
        _mm256_cmp_pd::<_CMP_GT_OQ>,
        _mm256_cmp_pd::<_CMP_GE_OQ>,
        _mm256_cmp_pd::<_CMP_LE_OQ>,
        _mm256_movemask_pd
    );

    /// `poly_sin_cos` of four lanes: one AVX2 register where the CPU has it, else two SSE2
    /// halves. The choice follows [`Isa::active`] (the CPU and `QUADCTL_SIMD`), not the
    /// instruction set a caller asked the engine for (`engine::fly_on`): both give the same
    /// numbers, and a process started with `QUADCTL_SIMD=baseline` runs the SSE2 form
    /// throughout.
    #[inline(always)]
    pub(super) fn poly_sin_cos(x: Lane4) -> (Lane4, Lane4) {
        if Isa::active() == Isa::Avx2 {
            // SAFETY: the CPU has AVX2 (`Isa::active` checked it).
            unsafe { poly_sin_cos_avx2(x) }
        } else {
            // SAFETY: SSE2 is part of every x86-64 CPU.
            unsafe { lanes::<__m128d>(x) }
        }
    }

    #[inline]
    #[target_feature(enable = "avx2")]
    fn poly_sin_cos_avx2(x: Lane4) -> (Lane4, Lane4) {
        // SAFETY: this function runs only where the CPU has AVX2.
        unsafe { lanes::<__m256d>(x) }
    }

    /// The kernel over four lanes in registers of `V::LANES`, the rare lane outside
    /// [`POLY_SIN_COS_RANGE`] (or not finite) through `libm`'s `sincos`.
    ///
    /// # Safety
    /// The CPU has `V`'s instruction set.
    #[inline(always)]
    unsafe fn lanes<V: Pd>(x: Lane4) -> (Lane4, Lane4) {
        let v = x.0;
        let mut s = [0.0; 4];
        let mut c = [0.0; 4];
        let mut inside = 0;
        for h in (0..4).step_by(V::LANES) {
            let (sh, ch, ih) = kernel(V::load(&v[h..]));
            sh.store(&mut s[h..]);
            ch.store(&mut c[h..]);
            inside |= ih << h;
        }
        if inside != 0b1111 {
            for l in 0..4 {
                if inside & (1 << l) == 0 {
                    (s[l], c[l]) = libm::sincos(v[l]);
                }
            }
        }
        (Lane4::from(s), Lane4::from(c))
    }

    /// `⌊v⌋` as `floor_small`: one taken off (`1.0 & m`, else `+0.0`; `r − 0 = r` for
    /// every `r`, −0 included) where the rounding went up.
    #[inline(always)]
    fn floor<V: Pd>(v: V) -> V {
        let big = V::splat(ROUND_TO_INTEGER);
        let r = v.add(big).sub(big);
        r.sub(r.gt(v).and(V::splat(1.0)))
    }

    /// `(sin x, cos x, inside)`: `reduced_sin_cos` and `poly_sin_cos`'s quadrant, operation
    /// for operation; `inside` has bit `l` set where `|x| ≤ 10⁵`.
    #[inline(always)]
    fn kernel<V: Pd>(x: V) -> (V, V, i32) {
        let k = V::splat;
        let q = floor(x.mul(k(std::f64::consts::FRAC_2_PI)).add(k(0.5)));
        let r = x.sub(q.mul(k(PIO2[0])));
        let r = r.sub(q.mul(k(PIO2[1])));
        let r = r.sub(q.mul(k(PIO2[2])));
        let z = r.mul(r);
        let mut ps = k(SIN_POLY[0]);
        let mut pc = k(COS_POLY[0]);
        for i in 1..6 {
            ps = ps.mul(z).add(k(SIN_POLY[i]));
            pc = pc.mul(z).add(k(COS_POLY[i]));
        }
        let sin_r = r.add(r.mul(z).mul(ps));
        let cos_r = k(1.0).sub(k(0.5).mul(z)).add(z.mul(z).mul(pc));
        let m = q.sub(k(4.0).mul(floor(q.mul(k(0.25)))));
        let odd = m.eq(k(1.0)).or(m.eq(k(3.0)));
        let s = odd.and(cos_r).or(odd.and_not(sin_r));
        let c = odd.and(sin_r).or(odd.and_not(cos_r));
        let sign = k(-0.0);
        let s = s.xor(m.ge(k(2.0)).and(sign));
        let c = c.xor(m.eq(k(1.0)).or(m.eq(k(2.0))).and(sign));
        let inside = sign.and_not(x).le(k(POLY_SIN_COS_RANGE));
        (s, c, inside.bits())
    }

    #[cfg(test)]
    mod tests {
        use super::super::{poly_sin_cos, poly_sin_cos_f64};
        use super::*;

        #[test]
        fn both_register_widths_are_the_scalar_polynomial_bit_for_bit() {
            // Quadrant edges, the range's edge, the libm lanes (huge, infinite, NaN), signed
            // zeros and random arguments at every scale; each lane position in turn.
            let mut xs = vec![
                0.0,
                -0.0,
                f64::NAN,
                f64::INFINITY,
                -f64::INFINITY,
                1e6,
                -3e7,
            ];
            xs.extend([
                POLY_SIN_COS_RANGE,
                -POLY_SIN_COS_RANGE,
                POLY_SIN_COS_RANGE.next_up(),
            ]);
            for k in -60..=60 {
                let b = std::f64::consts::FRAC_PI_4 * f64::from(k);
                xs.extend([b, b.next_up(), b.next_down()]);
            }
            let mut rng = crate::rng::Rng::new(23);
            for i in 0..40_000 {
                xs.push((rng.uniform() - 0.5) * 10f64.powi(i % 9 - 3));
            }
            let same = |a: f64, b: f64| a.to_bits() == b.to_bits() || (a.is_nan() && b.is_nan());
            let avx2 = std::arch::is_x86_feature_detected!("avx2");
            for w in xs.windows(4) {
                let x = Lane4::from([w[0], w[1], w[2], w[3]]);
                // SAFETY: SSE2 is part of every x86-64 CPU.
                let mut got = vec![unsafe { lanes::<__m128d>(x) }];
                if avx2 {
                    // SAFETY: the CPU has AVX2.
                    got.push(unsafe { poly_sin_cos_avx2(x) });
                }
                let generic = poly_sin_cos(x);
                for (s, c) in got {
                    for (l, &wl) in w.iter().enumerate() {
                        let (es, ec) = poly_sin_cos_f64(wl);
                        assert!(same(s.0[l], es) && same(c.0[l], ec), "{wl:e}");
                        assert!(same(s.0[l], generic.0.0[l]) && same(c.0[l], generic.1.0[l]));
                    }
                }
            }
        }
    }
}

/// The largest `|x|` for which [`poly_sin_cos`] reduces the argument itself (beyond it, and
/// for non-finite lanes, a lane goes through `libm`'s `sincos`, crate::math).
pub const POLY_SIN_COS_RANGE: f64 = 1.0e5;

/// `(sin x, cos x)` per lane: `x = q π/2 + r` with `q = ⌊2x/π + ½⌋` and `r` by fdlibm's
/// three-part Cody-Waite subtraction (exact products for `|x| ≤ 10⁵`), then the minimax
/// polynomials of Cephes' `sin.c` on `|r| ≤ π/4` (degree 13 for sine, 14 for cosine),
/// swapped and signed by the quadrant. Within 2 ulp of `f64::sin_cos` (tested); the same
/// numbers with or without FMA hardware. Branch-free except for the rare lane outside
/// [`POLY_SIN_COS_RANGE`].
#[inline(always)]
pub fn poly_sin_cos<T: SimdRealField<Element = f64> + Copy>(x: T) -> (T, T) {
    let (q, sin_r, cos_r) = reduced_sin_cos(x);
    let k = |v: f64| T::splat(v);
    // The quadrant q mod 4 as 0, 1, 2 or 3 (every step exact: q is an integer below 2²⁰).
    let m = q - k(4.0) * floor_small(q * k(0.25));
    let odd = m.simd_eq(k(1.0)) | m.simd_eq(k(3.0));
    let s = cos_r.select(odd, sin_r);
    let c = sin_r.select(odd, cos_r);
    let s_neg = m.simd_ge(k(2.0));
    let c_neg = m.simd_eq(k(1.0)) | m.simd_eq(k(2.0));
    let mut s = (-s).select(s_neg, s);
    let mut c = (-c).select(c_neg, c);
    let inside = x.simd_abs().simd_le(k(POLY_SIN_COS_RANGE));
    if !inside.all() {
        for l in 0..T::LANES {
            if !bit::<T>(inside, l) {
                let (a, b) = libm::sincos(x.extract(l));
                s.replace(l, a);
                c.replace(l, b);
            }
        }
    }
    (s, c)
}

/// [`poly_sin_cos`] for one `f64`, bit for bit: the same reduction and polynomials, the
/// quadrant taken from the integer `q` (a conversion and two bit operations in place of a
/// second `floor` and the masks).
#[inline(always)]
pub fn poly_sin_cos_f64(x: f64) -> (f64, f64) {
    let (q, sin_r, cos_r) = reduced_sin_cos(x);
    // `|x| ≤ 10⁵` fails for NaN too.
    if !(x.abs() <= POLY_SIN_COS_RANGE) {
        return libm::sincos(x);
    }
    // `q` is an integer with `|q| < 2¹⁷` here; `& 3` of its two's complement is `q mod 4`.
    let m = (q as i64) & 3;
    let (s, c) = if m & 1 == 0 {
        (sin_r, cos_r)
    } else {
        (cos_r, sin_r)
    };
    // Negation is the sign bit: `s` is negated in quadrants 2 and 3, `c` in 1 and 2.
    let s_sign = ((m >> 1) as u64) << 63;
    let c_sign = (((m ^ (m >> 1)) & 1) as u64) << 63;
    (
        f64::from_bits(s.to_bits() ^ s_sign),
        f64::from_bits(c.to_bits() ^ c_sign),
    )
}

/// `π/2` in three parts (fdlibm's `pio2_1`, `pio2_2`, `pio2_3`): the first two have 33
/// significant bits, so `q · PIO2[i]` is exact for `|q| < 2²⁰`.
// The coefficients are written as published (more digits than a double holds; each rounds to
// the nearest double).
#[allow(clippy::excessive_precision)]
const PIO2: [f64; 3] = [
    1.570_796_326_734_125_6,
    6.077_100_506_303_966e-11,
    2.022_266_248_711_166_5e-21,
];

/// `1.5 · 2⁵²`: `(v + ROUND_TO_INTEGER) − ROUND_TO_INTEGER` rounds `|v| < 2⁵¹` to the nearest
/// integer (the sum's ulp is 1), the first step of [`floor_small`] and its register form.
const ROUND_TO_INTEGER: f64 = 6_755_399_441_055_744.0;

/// Cephes' `sin.c` minimax coefficients for `sin r = r + r³ P(r²)` on `|r| ≤ π/4`.
#[allow(clippy::excessive_precision)]
const SIN_POLY: [f64; 6] = [
    1.589_623_015_765_465_680_60e-10,
    -2.505_074_776_285_780_728_66e-8,
    2.755_731_362_138_572_452_13e-6,
    -1.984_126_982_958_953_859_96e-4,
    8.333_333_333_322_118_588_78e-3,
    -1.666_666_666_666_663_072_95e-1,
];

/// Cephes' `sin.c` coefficients for `cos r = 1 − r²/2 + r⁴ Q(r²)` on `|r| ≤ π/4`.
#[allow(clippy::excessive_precision)]
const COS_POLY: [f64; 6] = [
    -1.135_853_652_138_768_173_00e-11,
    2.087_570_084_197_473_167_78e-9,
    -2.755_731_417_929_673_881_12e-7,
    2.480_158_728_885_170_453_48e-5,
    -1.388_888_888_887_305_641_16e-3,
    4.166_666_666_666_659_292_18e-2,
];

/// The reduction and the polynomials of [`poly_sin_cos`]: `(q, sin r, cos r)` with
/// `x = q π/2 + r`.
#[inline(always)]
fn reduced_sin_cos<T: SimdRealField<Element = f64> + Copy>(x: T) -> (T, T, T) {
    let k = |v: f64| T::splat(v);
    // Plain multiplies and adds, no fused multiply-add, and `floor`: the same numbers from a
    // build with or without FMA. `PIO2[0]` and `PIO2[1]` have 33 significant bits, so `q · PIO2[i]`
    // is exact for `|q| < 2²⁰` and the reduction needs no FMA (fdlibm's design).
    let q = floor_small(x * k(std::f64::consts::FRAC_2_PI) + k(0.5));
    let r = x - q * k(PIO2[0]);
    let r = r - q * k(PIO2[1]);
    let r = r - q * k(PIO2[2]);
    let z = r * r;
    let mut ps = k(SIN_POLY[0]);
    let mut pc = k(COS_POLY[0]);
    for i in 1..6 {
        ps = ps * z + k(SIN_POLY[i]);
        pc = pc * z + k(COS_POLY[i]);
    }
    let sin_r = r + (r * z) * ps;
    let cos_r = (k(1.0) - k(0.5) * z) + (z * z) * pc;
    (q, sin_r, cos_r)
}

/// `⌊v⌋` by additions and a compare, exact for `|v| < 2⁵¹` (and for every integer-valued
/// `v`; NaN stays NaN; `−0` gives `+0`, which no caller can produce): `v + 1.5·2⁵² − 1.5·2⁵²` rounds `v` to the nearest integer (the sum's
/// ulp is 1), and one is taken off where that rounded up. The same bits as `f64::floor` where
/// it is exact, on any CPU: the x86-64 baseline has no rounding instruction, and its `floor`
/// is a library call (about 700 instructions of every energy-law step went there).
#[inline(always)]
pub fn floor_small<T: SimdRealField<Element = f64> + Copy>(v: T) -> T {
    let big = T::splat(ROUND_TO_INTEGER);
    let r = (v + big) - big;
    (r - T::splat(1.0)).select(r.simd_gt(v), r)
}

/// The lanes' boolean mask.
pub type Mask<T> = <T as SimdValue>::SimdBool;

/// The lanes where `v` is finite (`v − v = 0` holds exactly for finite `v` only).
#[inline(always)]
#[allow(clippy::eq_op)]
pub fn finite<T: Lanes>(v: T) -> Mask<T> {
    (v - v).simd_eq(T::zero())
}

/// The mask with no lane set.
#[inline(always)]
pub fn no_lanes<T: Lanes>() -> Mask<T> {
    T::zero().simd_ne(T::zero())
}

/// The lanes where every entry of `v` is finite.
#[inline(always)]
pub fn all_finite<T: Lanes, const N: usize>(v: &SVector<T, N>) -> Mask<T> {
    let mut m = finite(v[0]);
    for i in 1..N {
        m = m & finite(v[i]);
    }
    m
}

/// Whether lane `l` of mask `m` is set.
#[inline(always)]
pub fn bit<T: SimdValue>(m: T::SimdBool, l: usize) -> bool {
    (m.bitmask() >> l) & 1 == 1
}

/// Lane `l` of a vector in lanes.
#[inline]
pub fn lane<T: Lanes, const N: usize>(v: &SVector<T, N>, l: usize) -> SVector<f64, N> {
    SVector::from_fn(|i, _| v[i].extract(l))
}

/// A vector in lanes from one vector per lane (`v.len()` at least 1; the lanes past the last
/// repeat it).
#[inline]
pub fn pack_vectors<T: Lanes, const N: usize>(v: &[SVector<f64, N>]) -> SVector<T, N> {
    SVector::from_fn(|i, _| pack(|l| v[l.min(v.len() - 1)][i]))
}

/// Sets lane `l` of the vector in lanes `x` to `v`.
#[inline]
pub fn set_lane<T: Lanes, const N: usize>(x: &mut SVector<T, N>, l: usize, v: &SVector<f64, N>) {
    for i in 0..N {
        x[i].replace(l, v[i]);
    }
}

/// Builds a lane value from one `f64` per lane (`f(lane)`).
#[inline]
pub fn pack<T: Lanes>(f: impl Fn(usize) -> f64) -> T {
    let mut v = T::splat(f(0));
    for l in 1..T::LANES {
        v.replace(l, f(l));
    }
    v
}

/// The times of the four classical RK4 stages from `t` with step `dt`: `t`, `t + dt/2` twice,
/// `t + dt`.
#[inline(always)]
pub fn rk4_times(t: f64, dt: f64) -> [f64; 4] {
    let half = 0.5 * dt;
    [t, t + half, t + half, t + dt]
}

/// One classical RK4 step of `ẋ = f(stage, x)` from `x` with step `dt`, over any lane type:
/// `f` gets the stage index (0 to 3, at the times [`rk4_times`]) and the stage state. The one
/// Butcher tableau of the project (the design-model, rigid-body and batched engines).
#[inline(always)]
pub fn rk4<T: Lanes, const N: usize>(
    x: &SVector<T, N>,
    dt: f64,
    mut f: impl FnMut(usize, &SVector<T, N>) -> SVector<T, N>,
) -> SVector<T, N> {
    let half = T::splat(0.5 * dt);
    let k1 = f(0, x);
    let k2 = f(1, &(x + k1 * half));
    let k3 = f(2, &(x + k2 * half));
    let k4 = f(3, &(x + k3 * T::splat(dt)));
    x + (k1 + (k2 + k3) * T::splat(2.0) + k4) * T::splat(dt / 6.0)
}

/// `m v`, always inlined (so it is compiled for the caller's instruction set, [`Isa`]), summed
/// in nalgebra's order: `Σ_j m[(r, j)] v[j]` from `j = 0` up, one product added at a time.
#[inline(always)]
pub fn mat_vec<T: Lanes, const R: usize, const C: usize>(
    m: &nalgebra::SMatrix<T, R, C>,
    v: &SVector<T, C>,
) -> SVector<T, R> {
    let mut out = [T::zero(); R];
    for (r, o) in out.iter_mut().enumerate() {
        let mut acc = m[(r, 0)] * v[0];
        for j in 1..C {
            acc = m[(r, j)] * v[j] + acc;
        }
        *o = acc;
    }
    SVector::<T, R>::from(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `floor_small` gives `f64::floor`'s bits on halves, integers, both signs, tiny and large
    /// magnitudes up to its range and random values; non-finite values pass through.
    #[test]
    fn floor_small_is_floor() {
        let mut rng = crate::rng::Rng::new(5);
        let mut values = vec![
            0.0,
            0.5,
            -0.5,
            1.0,
            -1.0,
            1.5,
            -1.5,
            2.5,
            -2.5,
            0.499_999_999_999_999_94,
            -0.499_999_999_999_999_94,
            f64::MIN_POSITIVE,
            -f64::MIN_POSITIVE,
            2f64.powi(51) - 0.5,
            -(2f64.powi(51) - 0.5),
            2f64.powi(60),
            -2f64.powi(60),
            1e300,
        ];
        for i in 0..200_000 {
            let scale = 10f64.powi(i % 16 - 3);
            values.push((rng.uniform() - 0.5) * scale);
        }
        for v in values {
            let f = floor_small(v);
            assert_eq!(f.to_bits(), v.floor().to_bits(), "{v:e}: {f:e}");
            let l = floor_small(Lane4::from([v, -v, 0.5 * v, v + 1.0]));
            for (i, w) in [v, -v, 0.5 * v, v + 1.0].into_iter().enumerate() {
                assert_eq!(l.extract(i), w.floor(), "{w:e}");
            }
        }
        assert_eq!(floor_small(-0.0f64), 0.0);
        assert!(floor_small(f64::NAN).is_nan());
        assert_eq!(floor_small(f64::INFINITY), f64::INFINITY);
        assert_eq!(floor_small(f64::NEG_INFINITY), f64::NEG_INFINITY);
    }
}
