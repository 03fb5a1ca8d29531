//! Loop-at-a-time margins of a scalar loop `L`: the gain margin interval from the closed
//! loop's eigenvalues (with the Nyquist crossings of the negative real axis as break points),
//! the phase margin at each unit-gain crossover, the delay margin and the symmetric disk
//! margin (docs/robustness.md, "Margins").

use super::lti::Loop;
use nalgebra::Complex;

/// The margins of one scalar loop.
#[derive(Debug, Clone, PartialEq)]
pub struct Scalar {
    /// `[lo, hi]`: the closed loop of `k L` is stable for every `k` in `(lo, hi)`; `lo = 0`
    /// when no reduction destabilizes, `hi = None` when no increase does.
    pub gain_margin: (f64, Option<f64>),
    /// The phase margin (deg) with the smallest magnitude over the unit-gain crossovers, in
    /// python-control's convention `(∠L mod 360°) − 180°`; `None` when `|L|` never crosses 1.
    pub phase_margin_deg: Option<f64>,
    /// Its crossover frequency (rad/s).
    pub crossover_rad_s: Option<f64>,
    /// The smallest delay that destabilizes: the least `(PM_c mod 2π)/ω_c` over crossovers
    /// (s); `None` without a crossover.
    pub delay_margin_s: Option<f64>,
    /// Every unit-gain crossover `(ω_c, PM_c°)`, by frequency.
    pub crossovers: Vec<(f64, f64)>,
    /// The negative-real-axis crossings `(ω, −1/L(jω))`, by frequency: the gains at which a
    /// closed-loop pole can cross the stability boundary.
    pub real_crossings: Vec<(f64, f64)>,
    /// The symmetric disk margin `α = 2 / max_ω |(1 − L)/(1 + L)|` over the grid.
    pub disk_alpha: f64,
    /// Where that maximum is (rad/s).
    pub disk_frequency: f64,
}

/// Bisection steps on a bracketed sign change (enough for 1e-15 relative on a decade).
const BISECT: usize = 60;
/// Gain scan: this many points per decade, out to `GAIN_DECADES` decades each side of 1.
const GAIN_PER_DECADE: u32 = 20;
/// How far the gain scan goes (decades).
pub const GAIN_DECADES: u32 = 6;

/// Bisects `f` between `a` and `b` (where `f(a)`, `f(b)` differ in sign, `f(a)` may be zero).
fn bisect(mut a: f64, mut b: f64, f: impl Fn(f64) -> f64) -> f64 {
    let fa = f(a);
    if fa == 0.0 {
        return a;
    }
    for _ in 0..BISECT {
        let m = 0.5 * (a + b);
        if m == a || m == b {
            break;
        }
        let fm = f(m);
        if (fm > 0.0) == (fa > 0.0) && fm != 0.0 {
            a = m;
        } else {
            b = m;
        }
    }
    0.5 * (a + b)
}

/// The maximum of `f` on `[a, b]` by golden-section search (`f` unimodal there), as
/// `(argmax, max)`.
pub fn golden_max(mut a: f64, mut b: f64, f: impl Fn(f64) -> f64) -> (f64, f64) {
    let r = (5f64.sqrt() - 1.0) / 2.0;
    let mut c = b - r * (b - a);
    let mut d = a + r * (b - a);
    let (mut fc, mut fd) = (f(c), f(d));
    for _ in 0..80 {
        if b - a <= 1e-14 * b.abs().max(1e-300) {
            break;
        }
        if fc > fd {
            b = d;
            d = c;
            fd = fc;
            c = b - r * (b - a);
            fc = f(c);
        } else {
            a = c;
            c = d;
            fc = fd;
            d = a + r * (b - a);
            fd = f(d);
        }
    }
    if fc > fd { (c, fc) } else { (d, fd) }
}

/// `L(ω)` of a scalar loop.
fn scalar(l: &Loop, w: f64) -> Option<Complex<f64>> {
    l.response(w).map(|m| m[(0, 0)])
}

/// The frequencies the margins are looked for at: `0` (when `L(0)` is defined), the grid
/// (cut at the Nyquist frequency when sampled) and the Nyquist frequency itself.
pub fn frequencies(l: &Loop, grid: &[f64]) -> Vec<f64> {
    let mut w = vec![0.0];
    let top = l.nyquist().unwrap_or(f64::INFINITY);
    w.extend(grid.iter().copied().filter(|&g| g < top));
    if let Some(n) = l.nyquist() {
        w.push(n);
    }
    w
}

/// The margins of the scalar loop `l` (`1 × 1`), looked for on `grid` (rad/s).
pub fn margins(l: &Loop, grid: &[f64]) -> Scalar {
    let ws = frequencies(l, grid);
    let pts: Vec<(f64, Complex<f64>)> = ws
        .iter()
        .filter_map(|&w| scalar(l, w).map(|v| (w, v)))
        .collect();

    // Crossings of the real axis (Im L = 0) and of the unit circle (ln |L| = 0).
    let mut real_crossings = Vec::new();
    let mut crossovers = Vec::new();
    for (i, &(w, v)) in pts.iter().enumerate() {
        if v.im == 0.0 && v.re < 0.0 {
            real_crossings.push((w, -1.0 / v.re));
        }
        let Some(&(w2, v2)) = pts.get(i + 1) else {
            continue;
        };
        if v.im != 0.0 && v2.im != 0.0 && (v.im > 0.0) != (v2.im > 0.0) {
            let wc = bisect(w, w2, |x| scalar(l, x).map_or(f64::NAN, |v| v.im));
            if let Some(c) = scalar(l, wc).filter(|c| c.re < 0.0) {
                real_crossings.push((wc, -1.0 / c.re));
            }
        }
        let (g1, g2) = (v.norm().ln(), v2.norm().ln());
        if g1 == 0.0 || (g1 > 0.0) != (g2 > 0.0) && g2 != 0.0 {
            let wc = bisect(w, w2, |x| scalar(l, x).map_or(f64::NAN, |v| v.norm().ln()));
            if let Some(c) = scalar(l, wc) {
                crossovers.push((wc, phase_margin_deg(c)));
            }
        }
    }
    if let Some(&(w, v)) = pts.last()
        && v.norm() == 1.0
    {
        crossovers.push((w, phase_margin_deg(v)));
    }

    let best = crossovers
        .iter()
        .copied()
        .min_by(|a, b| a.1.abs().total_cmp(&b.1.abs()));
    let delay = crossovers
        .iter()
        .filter(|(w, _)| *w > 0.0)
        .map(|&(w, pm)| pm.to_radians().rem_euclid(std::f64::consts::TAU) / w)
        .min_by(f64::total_cmp);

    // The symmetric disk margin.
    let one = Complex::new(1.0, 0.0);
    let s_minus_t = |w: f64| scalar(l, w).map_or(0.0, |v| ((one - v) / (one + v)).norm());
    let (mut peak, mut peak_w, mut at) = (0.0, 0.0, 0);
    for (i, &(w, v)) in pts.iter().enumerate() {
        let s = ((one - v) / (one + v)).norm();
        if s > peak || !s.is_finite() {
            peak = s;
            peak_w = w;
            at = i;
        }
    }
    if peak.is_finite() && !pts.is_empty() {
        let lo = pts[at.saturating_sub(1)].0;
        let hi = pts[(at + 1).min(pts.len() - 1)].0;
        let (w, v) = golden_max(lo, hi, s_minus_t);
        if v > peak {
            (peak, peak_w) = (v, w);
        }
    }
    // A continuous loop here is strictly proper: |(1 − L)/(1 + L)| → 1 as ω → ∞, so α ≤ 2.
    let mut disk_alpha = if peak.is_finite() { 2.0 / peak } else { 0.0 };
    if l.period.is_none() {
        disk_alpha = disk_alpha.min(2.0);
    }

    Scalar {
        gain_margin: gain_interval(l, &real_crossings),
        phase_margin_deg: best.map(|b| b.1),
        crossover_rad_s: best.map(|b| b.0),
        delay_margin_s: delay,
        crossovers,
        real_crossings,
        disk_alpha,
        disk_frequency: peak_w,
    }
}

/// `(∠c mod 360°) − 180°`.
fn phase_margin_deg(c: Complex<f64>) -> f64 {
    c.arg().to_degrees().rem_euclid(360.0) - 180.0
}

/// The interval of feedback gains `k` around 1 for which `A − k B K` stays stable: the gains
/// are scanned geometrically (`GAIN_PER_DECADE` a decade, `GAIN_DECADES` decades each way)
/// together with just either side of every real-axis crossing gain, and the first unstable one
/// each way is bisected against the last stable one.
pub fn gain_interval(l: &Loop, real_crossings: &[(f64, f64)]) -> (f64, Option<f64>) {
    let stable = |g: f64| l.is_stable(&l.closed(&[g]));
    let scan = |up: bool| -> Vec<f64> {
        let n = GAIN_PER_DECADE * GAIN_DECADES;
        let mut p: Vec<f64> = (1..=n)
            .map(|i| {
                let e = f64::from(i) / f64::from(GAIN_PER_DECADE);
                if up { 10f64.powf(e) } else { 10f64.powf(-e) }
            })
            .collect();
        for &(_, c) in real_crossings {
            for f in [1.0 - 1e-9, 1.0 + 1e-9, 1.0 + 1e-3, 1.0 - 1e-3] {
                let g = c * f;
                if g.is_finite() && g > 0.0 && (g > 1.0) == up {
                    p.push(g);
                }
            }
        }
        if up {
            p.sort_by(f64::total_cmp);
        } else {
            p.sort_by(|a, b| b.total_cmp(a));
        }
        p
    };
    let edge = |up: bool| -> Option<f64> {
        let mut last: f64 = 1.0;
        for g in scan(up) {
            if !stable(g) {
                // Bisect in log g: `last` stable, `g` unstable.
                let (mut a, mut b) = (last.ln(), g.ln());
                for _ in 0..BISECT {
                    let m = 0.5 * (a + b);
                    if stable(m.exp()) {
                        a = m;
                    } else {
                        b = m;
                    }
                }
                return Some((0.5 * (a + b)).exp());
            }
            last = g;
        }
        None
    };
    (edge(false).unwrap_or(0.0), edge(true))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::analyze::margins::lti::log_grid;
    use nalgebra::DMatrix;

    /// `L = k / (s + a)` in state space.
    fn first_order(k: f64, a: f64) -> Loop {
        Loop {
            a: DMatrix::from_element(1, 1, -a),
            b: DMatrix::from_element(1, 1, 1.0),
            k: DMatrix::from_element(1, 1, k),
            period: None,
        }
    }

    #[test]
    fn bisect_finds_a_root() {
        let r = bisect(0.0, 2.0, |x| x * x - 2.0);
        assert!((r - 2f64.sqrt()).abs() < 1e-14);
    }

    #[test]
    fn first_order_loop_closed_forms() {
        // L = k/(s + a), k > a: |L| = 1 at ω_c = √(k² − a²), PM = 180° − atan(ω_c/a),
        // delay margin PM/ω_c, gain interval (a/k·(−1)…) = (0, ∞) for k > 0 since the pole
        // −(a + g k) stays left for every g > −a/k: lo = 0, hi = ∞.
        let (k, a) = (5.0, 1.0);
        let m = margins(&first_order(k, a), &log_grid(1e-3, 1e3, 100));
        let wc = (k * k - a * a).sqrt();
        let pm = 180.0 - (wc / a).atan().to_degrees();
        assert!((m.crossover_rad_s.unwrap() - wc).abs() < 1e-9 * wc);
        assert!((m.phase_margin_deg.unwrap() - pm).abs() < 1e-9);
        let dm = pm.to_radians() / wc;
        assert!((m.delay_margin_s.unwrap() - dm).abs() < 1e-9 * dm);
        assert_eq!(m.gain_margin, (0.0, None));
        // |(1 − L)/(1 + L)| = |jω + a − k|/|jω + a + k| rises from (k − a)/(k + a) at ω = 0
        // to 1 as ω → ∞: α = 2.
        assert_eq!(m.disk_alpha, 2.0);
    }

    #[test]
    fn unstable_first_order_loop_has_a_lower_gain_margin() {
        // L = k/(s − a): closed-loop pole a − g k, stable for g > a/k.
        let (k, a) = (4.0, 1.0);
        let m = margins(&first_order(k, -a), &log_grid(1e-3, 1e3, 100));
        let (lo, hi) = m.gain_margin;
        assert!((lo - a / k).abs() < 1e-12, "{lo}");
        assert_eq!(hi, None);
        // The crossing of the negative real axis at ω = 0: L(0) = −k/a → gain a/k.
        assert!((m.real_crossings[0].1 - a / k).abs() < 1e-12);
    }

    #[test]
    fn third_order_loop_upper_gain_margin() {
        // L = k/(s + 1)³: the negative real axis is crossed at ω = √3 where
        // |L| = k/8, so the closed loop is stable for g < 8/k.
        let k = 2.0;
        // Controllable canonical form of 1/(s³ + 3s² + 3s + 1), output gain k.
        let l = Loop {
            a: DMatrix::from_row_slice(3, 3, &[0.0, 1.0, 0.0, 0.0, 0.0, 1.0, -1.0, -3.0, -3.0]),
            b: DMatrix::from_row_slice(3, 1, &[0.0, 0.0, 1.0]),
            k: DMatrix::from_row_slice(1, 3, &[k, 0.0, 0.0]),
            period: None,
        };
        let m = margins(&l, &log_grid(1e-3, 1e3, 100));
        assert_eq!(m.gain_margin.0, 0.0);
        let hi = m.gain_margin.1.unwrap();
        assert!((hi - 8.0 / k).abs() < 1e-9, "{hi}");
        let (w180, g) = m.real_crossings[0];
        assert!((w180 - 3f64.sqrt()).abs() < 1e-9 && (g - 4.0).abs() < 1e-9);
        // Gain crossover: k² = (1 + ω²)³.
        let wc = (k.powf(2.0 / 3.0) - 1.0).sqrt();
        assert!((m.crossover_rad_s.unwrap() - wc).abs() < 1e-9);
        let pm = 180.0 - 3.0 * wc.atan().to_degrees();
        assert!((m.phase_margin_deg.unwrap() - pm).abs() < 1e-8);
    }

    #[test]
    fn sampled_delay_loop() {
        // x⁺ = x + T u, u = −k x (a sampled integrator): L(z) = kT/(z − 1), stable for
        // 0 < g k T < 2, so [0, 2/(kT)].
        let (k, t) = (10.0, 0.01);
        let l = Loop {
            a: DMatrix::from_element(1, 1, 1.0),
            b: DMatrix::from_element(1, 1, t),
            k: DMatrix::from_element(1, 1, k),
            period: Some(t),
        };
        let m = margins(&l, &log_grid(1e-3, 1e3, 100));
        assert_eq!(m.gain_margin.0, 0.0);
        assert!((m.gain_margin.1.unwrap() - 2.0 / (k * t)).abs() < 1e-9);
        // The Nyquist point z = −1: L = −kT/2 → the crossing gain 2/(kT).
        let last = m.real_crossings.last().unwrap();
        assert!((last.1 - 2.0 / (k * t)).abs() < 1e-9);
    }
}
