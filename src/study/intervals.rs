//! 95 % confidence intervals of study statistics (`docs/studies.md`).
//!
//! - **A proportion** (the survival rate `k / n`): Wilson's score interval,
//!   `(p̂ + z²/2n ± z √(p̂(1 − p̂)/n + z²/4n²)) / (1 + z²/n)` with `z = Φ⁻¹(0.975)`. Unlike
//!   the normal approximation it stays inside `[0, 1]` and is not empty at `k = 0` or `k = n`.
//! - **A mean** of `n ≥ 2` values with sample standard deviation `s`: Student's
//!   `mean ± t₀.₉₇₅,ₙ₋₁ s / √n`. The quantile is found by Newton's method on the exact
//!   distribution function `F(t) = 1 − ½ I_{ν/(ν+t²)}(ν/2, ½)` (`t > 0`), with the regularized
//!   incomplete beta function `I` by its continued fraction (modified Lentz).

/// `Φ⁻¹(0.975)`, the 97.5 % point of the standard normal distribution.
pub const Z95: f64 = 1.959_963_984_540_054;

/// Wilson's 95 % interval of a proportion `k / n` (`None` for `n = 0`).
pub fn wilson95(k: u64, n: u64) -> Option<[f64; 2]> {
    if n == 0 {
        return None;
    }
    let (k, n) = (k.min(n) as f64, n as f64);
    let p = k / n;
    let z2 = Z95 * Z95;
    let denom = 1.0 + z2 / n;
    let centre = (p + z2 / (2.0 * n)) / denom;
    let half = Z95 * (p * (1.0 - p) / n + z2 / (4.0 * n * n)).sqrt() / denom;
    Some([(centre - half).max(0.0), (centre + half).min(1.0)])
}

/// The Student-t 95 % interval of the mean of `n` values with mean `mean` and sample
/// standard deviation `std` (`None` for `n < 2` or a non-finite input).
pub fn student95(n: u64, mean: f64, std: f64) -> Option<[f64; 2]> {
    if n < 2 || !(mean.is_finite() && std.is_finite()) {
        return None;
    }
    let half = student_t_quantile(0.975, (n - 1) as f64) * std / (n as f64).sqrt();
    Some([mean - half, mean + half])
}

/// `ln Γ(x)` for `x > 0` (Lanczos, g = 7, nine terms; relative error below 1e-15).
fn ln_gamma(x: f64) -> f64 {
    const G: [f64; 9] = [
        0.999_999_999_999_809_9,
        676.520_368_121_885_1,
        -1_259.139_216_722_402_8,
        771.323_428_777_653_1,
        -176.615_029_162_140_6,
        12.507_343_278_686_905,
        -0.138_571_095_265_720_12,
        9.984_369_578_019_572e-6,
        1.505_632_735_149_311_6e-7,
    ];
    if x < 0.5 {
        // Reflection: Γ(x) Γ(1 − x) = π / sin(πx).
        let pi = std::f64::consts::PI;
        return (pi / (pi * x).sin()).ln() - ln_gamma(1.0 - x);
    }
    let x = x - 1.0;
    let mut a = G[0];
    let t = x + 7.5;
    for (i, g) in G.iter().enumerate().skip(1) {
        a += g / (x + i as f64);
    }
    0.5 * (2.0 * std::f64::consts::PI).ln() + (x + 0.5) * t.ln() - t + a.ln()
}

/// The continued fraction of the incomplete beta function (modified Lentz).
fn beta_cf(a: f64, b: f64, x: f64) -> f64 {
    const TINY: f64 = 1e-300;
    let floor = |v: f64| if v.abs() < TINY { TINY } else { v };
    let (qab, qap, qam) = (a + b, a + 1.0, a - 1.0);
    let mut c = 1.0;
    let mut d = 1.0 / floor(1.0 - qab * x / qap);
    let mut h = d;
    // One term `aa` of the fraction: Lentz's update of (c, d); returns the factor of h.
    let mut term = |aa: f64| {
        d = 1.0 / floor(1.0 + aa * d);
        c = floor(1.0 + aa / c);
        d * c
    };
    for m in 1..=300 {
        let m = m as f64;
        let m2 = 2.0 * m;
        h *= term(m * (b - m) * x / ((qam + m2) * (a + m2)));
        let del = term(-(a + m) * (qab + m) * x / ((a + m2) * (qap + m2)));
        h *= del;
        if (del - 1.0).abs() < 1e-16 {
            break;
        }
    }
    h
}

/// The regularized incomplete beta function `I_x(a, b)`, `x ∈ [0, 1]`.
fn inc_beta(a: f64, b: f64, x: f64) -> f64 {
    if x <= 0.0 {
        return 0.0;
    }
    if x >= 1.0 {
        return 1.0;
    }
    let ln_front = ln_gamma(a + b) - ln_gamma(a) - ln_gamma(b) + a * x.ln() + b * (1.0 - x).ln();
    let front = ln_front.exp();
    if x < (a + 1.0) / (a + b + 2.0) {
        front * beta_cf(a, b, x) / a
    } else {
        1.0 - front * beta_cf(b, a, 1.0 - x) / b
    }
}

/// Student's t distribution function with `nu > 0` degrees of freedom.
pub fn student_t_cdf(t: f64, nu: f64) -> f64 {
    let tail = 0.5 * inc_beta(0.5 * nu, 0.5, nu / (nu + t * t));
    if t >= 0.0 { 1.0 - tail } else { tail }
}

/// Student's t density.
fn student_t_pdf(t: f64, nu: f64) -> f64 {
    let ln = ln_gamma(0.5 * (nu + 1.0))
        - ln_gamma(0.5 * nu)
        - 0.5 * (nu * std::f64::consts::PI).ln()
        - 0.5 * (nu + 1.0) * (1.0 + t * t / nu).ln();
    ln.exp()
}

/// The `p` quantile of Student's t with `nu > 0` degrees of freedom, `p ∈ (0.5, 1)`:
/// Newton's method on [`student_t_cdf`] from the normal quantile, safeguarded by bisection.
pub fn student_t_quantile(p: f64, nu: f64) -> f64 {
    let (mut lo, mut hi) = (0.0f64, 1.0f64);
    while student_t_cdf(hi, nu) < p {
        hi *= 2.0;
        if hi > 1e12 {
            return f64::INFINITY;
        }
    }
    let mut t = Z95.clamp(lo, hi);
    for _ in 0..200 {
        let f = student_t_cdf(t, nu) - p;
        if f > 0.0 {
            hi = t;
        } else {
            lo = t;
        }
        let step = f / student_t_pdf(t, nu);
        let next = t - step;
        if step.abs() <= 1e-15 * t.abs() {
            return next;
        }
        t = if next > lo && next < hi {
            next
        } else {
            0.5 * (lo + hi)
        };
        if hi - lo <= 1e-15 * hi {
            break;
        }
    }
    t
}

#[cfg(test)]
mod tests {
    use super::*;

    /// t₀.₉₇₅ by degrees of freedom: the published table values to nine decimals (R's
    /// `qt(0.975, df)`), and for ν = 10⁷ the expansion `z + (z³ + z)/(4ν)`.
    #[test]
    fn student_quantiles_match_published_values() {
        for (df, want) in [
            (1.0, 12.706_204_736),
            (2.0, 4.302_652_730),
            (3.0, 3.182_446_305),
            (5.0, 2.570_581_836),
            (10.0, 2.228_138_852),
            (30.0, 2.042_272_456),
            (100.0, 1.983_971_519),
            (1e7, 1.959_964_222),
        ] {
            let got = student_t_quantile(0.975, df);
            assert!((got - want).abs() < 2e-9, "df {df}: {got} vs {want}");
        }
        // ν = 1 is the Cauchy distribution: F(t) = ½ + atan(t)/π exactly.
        for t in [-3.0, -0.5, 0.0, 0.7, 10.0] {
            let exact = 0.5 + f64::atan(t) / std::f64::consts::PI;
            assert!((student_t_cdf(t, 1.0) - exact).abs() < 1e-14);
        }
        // ν = 2: F(t) = ½ + t / (2 √(2 + t²)).
        for t in [-2.0f64, 0.3, 4.0] {
            let exact = 0.5 + t / (2.0 * (2.0 + t * t).sqrt());
            assert!((student_t_cdf(t, 2.0) - exact).abs() < 1e-14);
        }
    }

    #[test]
    fn wilson_matches_a_hand_computation() {
        // k = 8, n = 10: p = 0.8, z² = 3.8415; centre = (0.8 + 0.19207)/1.38415 = 0.71674,
        // half = 1.95996 √(0.016 + 0.0096037)/1.38415 = 0.22656.
        let [lo, hi] = wilson95(8, 10).unwrap();
        assert!((lo - 0.490_162).abs() < 1e-6, "{lo}");
        assert!((hi - 0.943_318).abs() < 1e-6, "{hi}");
        // All survived: the upper end is 1, the lower n/(n + z²).
        let [lo, hi] = wilson95(20, 20).unwrap();
        assert_eq!(hi, 1.0);
        assert!((lo - 20.0 / (20.0 + Z95 * Z95)).abs() < 1e-12);
        let [lo, _] = wilson95(0, 5).unwrap();
        assert_eq!(lo, 0.0);
        assert_eq!(wilson95(0, 0), None);
    }

    #[test]
    fn student_interval_matches_a_hand_computation() {
        // 1, 2, 3, 4: mean 2.5, s = √(5/3), t₀.₉₇₅,₃ = 3.182446305; half = 2.054260.
        let s = (5.0f64 / 3.0).sqrt();
        let [lo, hi] = student95(4, 2.5, s).unwrap();
        assert!((hi - 2.5 - 3.182_446_305 * s / 2.0).abs() < 1e-9);
        assert!((lo - (2.5 - 2.054_260)).abs() < 1e-5, "{lo}");
        assert_eq!(student95(1, 2.0, 0.0), None);
    }
}
