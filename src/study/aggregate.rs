//! Summary statistics of a metric over the ok runs of a grid cell.
//!
//! Over the `n` finite values `x₍₁₎ ≤ … ≤ x₍ₙ₎` (non-finite and absent values are left out and
//! counted separately):
//! - `mean = Σx / n` (summed in run order), `std` the sample standard deviation
//!   `√(Σ(x − mean)² / (n − 1))` (absent for n < 2);
//! - quantiles by linear interpolation between order statistics (Hyndman–Fan type 7, the
//!   default of R, NumPy and DuckDB's `quantile_cont`): `h = (n − 1) p`,
//!   `Q(p) = x₍⌊h⌋+1₎ + (h − ⌊h⌋)(x₍⌊h⌋+2₎ − x₍⌊h⌋+1₎)`;
//! - `ci95`, the Student-t 95 % interval of the mean (n ≥ 2; [`super::intervals`]).

use serde::Serialize;

/// Statistics of one metric.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Stats {
    /// Finite values used.
    pub n: u64,
    /// Values left out because absent or not finite.
    pub missing: u64,
    /// Mean.
    pub mean: Option<f64>,
    /// Sample standard deviation (n − 1).
    pub std: Option<f64>,
    /// The Student-t 95 % confidence interval of the mean, `[lo, hi]` (n ≥ 2).
    pub ci95: Option<[f64; 2]>,
    /// Minimum.
    pub min: Option<f64>,
    /// 5 % quantile (type 7).
    pub p5: Option<f64>,
    /// Median (type 7).
    pub p50: Option<f64>,
    /// 95 % quantile (type 7).
    pub p95: Option<f64>,
    /// Maximum.
    pub max: Option<f64>,
}

/// Type-7 quantile of sorted, non-empty `x` at `p` in [0, 1].
pub fn quantile_sorted(x: &[f64], p: f64) -> f64 {
    let n = x.len();
    if n == 1 {
        return x[0];
    }
    let h = (n - 1) as f64 * p;
    let lo = (h.floor() as usize).min(n - 1);
    let hi = (lo + 1).min(n - 1);
    x[lo] + (h - lo as f64) * (x[hi] - x[lo])
}

impl Stats {
    /// The statistics of `values` (in run order; absent entries are `None`).
    pub fn of(values: &[Option<f64>]) -> Stats {
        let finite: Vec<f64> = values
            .iter()
            .flatten()
            .copied()
            .filter(|v| v.is_finite())
            .collect();
        let n = finite.len();
        let missing = (values.len() - n) as u64;
        if n == 0 {
            return Stats {
                n: 0,
                missing,
                mean: None,
                std: None,
                ci95: None,
                min: None,
                p5: None,
                p50: None,
                p95: None,
                max: None,
            };
        }
        let mean = finite.iter().sum::<f64>() / n as f64;
        let std = (n >= 2).then(|| {
            (finite.iter().map(|v| (v - mean) * (v - mean)).sum::<f64>() / (n - 1) as f64).sqrt()
        });
        let mut sorted = finite;
        sorted.sort_by(f64::total_cmp);
        Stats {
            n: n as u64,
            missing,
            mean: Some(mean),
            std,
            ci95: std.and_then(|sd| super::intervals::student95(n as u64, mean, sd)),
            min: Some(sorted[0]),
            p5: Some(quantile_sorted(&sorted, 0.05)),
            p50: Some(quantile_sorted(&sorted, 0.5)),
            p95: Some(quantile_sorted(&sorted, 0.95)),
            max: Some(sorted[n - 1]),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn type7_matches_numpy_values() {
        // numpy.quantile([1, 2, 3, 4], [0.05, 0.5, 0.95]) = [1.15, 2.5, 3.85]
        let s = Stats::of(&[Some(4.0), Some(1.0), Some(3.0), Some(2.0)]);
        assert!((s.p5.unwrap() - 1.15).abs() < 1e-12);
        assert!((s.p50.unwrap() - 2.5).abs() < 1e-12);
        assert!((s.p95.unwrap() - 3.85).abs() < 1e-12);
        assert!((s.std.unwrap() - (5.0f64 / 3.0).sqrt()).abs() < 1e-12);
        // mean ± t₀.₉₇₅,₃ s/√n = 2.5 ± 3.182446305 · 1.2909944 / 2.
        let [lo, hi] = s.ci95.unwrap();
        assert!((hi - lo - 2.0 * 3.182_446_305 * (5.0f64 / 3.0).sqrt() / 2.0).abs() < 1e-8);
        assert!(((lo + hi) / 2.0 - 2.5).abs() < 1e-12);
    }

    #[test]
    fn missing_and_non_finite_are_left_out() {
        let s = Stats::of(&[None, Some(f64::NAN), Some(2.0)]);
        assert_eq!((s.n, s.missing), (1, 2));
        assert_eq!(s.p95, Some(2.0));
        assert_eq!(s.std, None);
    }
}
