//! Elementary functions that give the same bits on every CPU. The C library's `sin`, `cos`,
//! `exp`, `log`, `pow`, `atan2`… (what `f64::sin` and friends call) pick an FMA variant at run
//! time on CPUs that have one, which rounds differently in the last bit, so a flight's numbers
//! would depend on the machine. Every function a flight, a design or a random draw uses comes
//! from here instead: the `libm` crate (a pure-Rust port of musl's, within 1 ulp, the same
//! operations whatever the CPU), except the sines and cosines of the attitude, the gust and
//! the Box-Muller angle, which come from `lanes::poly_sin_cos_f64` (plain `f64` operations,
//! within 1 ulp of `libm`'s, the same bits on every CPU).

/// Declares [`Libm`] and its `f64` implementation from one table: each method with its doc and
/// the `libm` function it calls.
macro_rules! libm_methods {
    ($($(#[$doc:meta])* fn $name:ident($($arg:ident),*) -> $ret:ty = $libm:ident;)*) => {
        /// The functions, as methods on `f64` (named for where they come from, so a call to the
        /// C library's version stands out).
        pub trait Libm: Copy {
            $($(#[$doc])* fn $name(self, $($arg: f64),*) -> $ret;)*
        }

        impl Libm for f64 {
            $(
                #[inline]
                fn $name(self, $($arg: f64),*) -> $ret {
                    libm::$libm(self, $($arg),*)
                }
            )*
        }
    };
}

libm_methods! {
    /// `(sin x, cos x)`.
    fn libm_sin_cos() -> (f64, f64) = sincos;
    /// `sin x`.
    fn libm_sin() -> f64 = sin;
    /// `cos x`.
    fn libm_cos() -> f64 = cos;
    /// `eˣ`.
    fn libm_exp() -> f64 = exp;
    /// `eˣ − 1`, accurate near 0.
    fn libm_exp_m1() -> f64 = expm1;
    /// The natural logarithm.
    fn libm_ln() -> f64 = log;
    /// `selfʸ`.
    fn libm_powf(y) -> f64 = pow;
    /// The four-quadrant arctangent of `self / x`.
    fn libm_atan2(x) -> f64 = atan2;
    /// `asin x`.
    fn libm_asin() -> f64 = asin;
    /// `acos x`.
    fn libm_acos() -> f64 = acos;
    /// `√(self² + y²)` without overflow.
    fn libm_hypot(y) -> f64 = hypot;
}

#[cfg(test)]
mod tests {
    use super::Libm;

    /// Within 1 ulp-ish of the C library's on a spread of arguments, and exact where the value
    /// is exact (a wrong binding — `sin` for `cos`, `exp` for `exp_m1` — fails this).
    #[test]
    fn agrees_with_the_c_library_to_round_off() {
        let close = |a: f64, b: f64| (a - b).abs() <= 4.0 * f64::EPSILON * b.abs().max(1e-300);
        for i in 0..2000 {
            let x = -50.0 + 0.05 * i as f64 + 1e-3;
            let (s, c) = x.libm_sin_cos();
            assert!(close(s, x.sin()) || (s - x.sin()).abs() < 1e-16, "sin {x}");
            assert!(close(c, x.cos()) || (c - x.cos()).abs() < 1e-16, "cos {x}");
            assert_eq!(s, x.libm_sin());
            assert_eq!(c, x.libm_cos());
            let y = x / 10.0;
            assert!(close(y.libm_exp(), y.exp()), "exp {y}");
            assert!(close(y.libm_exp_m1(), y.exp_m1()), "exp_m1 {y}");
            assert!(
                close(x.abs().libm_ln(), x.abs().ln()) || x.abs() == 1.0,
                "ln {x}"
            );
            assert!(close(x.libm_atan2(1.5), x.atan2(1.5)), "atan2 {x}");
            assert!(close(x.libm_hypot(2.0), x.hypot(2.0)), "hypot {x}");
            let u = (x / 50.0).clamp(-1.0, 1.0);
            assert!(close(u.libm_asin(), u.asin()) || u == 0.0, "asin {u}");
            assert!(close(u.libm_acos(), u.acos()), "acos {u}");
            assert!(close(2.5f64.libm_powf(y), 2.5f64.powf(y)), "pow {y}");
        }
        assert_eq!(0.0f64.libm_exp(), 1.0);
        assert_eq!(1.0f64.libm_ln(), 0.0);
        assert_eq!(0.0f64.libm_sin_cos(), (0.0, 1.0));
    }
}
