//! The findings stated in words beside the verdicts, every number computed from the runs:
//! what LQR on the same weights shows about claims 1-2, why claim 4 fails, the case 2 yaw
//! excursion, and the magnitudes against the paper's printed figures.

use super::{Case, flight, peak_torque};
use crate::control::{design_lqr, hover_pole_placement, wrap_angle};
use crate::metrics::Metrics;
use crate::model::{q_of, qd_of};
use crate::runner::Flight;
use serde::Serialize;

/// Axis limits of the paper's printed figures (N for thrust, N m for torques), read from the
/// tick labels of Figs. 4 and 7: the traces there fill these axes.
pub mod paper_axes {
    /// Fig. 4 (energy-based law): thrust deviation axis ±5.
    pub const FIG4_THRUST: f64 = 5.0;
    /// Fig. 4: torque axis ±6.
    pub const FIG4_TORQUE: f64 = 6.0;
    /// Fig. 7 (linear feedback): thrust axis −40 to 30 (largest magnitude 40).
    pub const FIG7_THRUST: f64 = 40.0;
    /// Fig. 7: torque axis ±10.
    pub const FIG7_TORQUE: f64 = 10.0;
}

/// One finding: a heading and a paragraph of plain text with its numbers.
#[derive(Debug, Clone, Serialize)]
pub struct Finding {
    /// Short heading.
    pub title: String,
    /// The finding in words.
    pub text: String,
}

/// `|a − b| / max(|a|, |b|)`.
fn rel(a: f64, b: f64) -> f64 {
    let d = a.abs().max(b.abs());
    if d > 0.0 { (a - b).abs() / d } else { 0.0 }
}

fn pct(v: f64) -> String {
    format!("{:.2} %", 100.0 * v)
}

/// The metrics compared between the energy law and LQR in case 1, with their values.
fn compared(m: &Metrics) -> [(&'static str, f64); 6] {
    [
        ("peak |u − m g|", m.max_abs_thrust_deviation),
        ("peak |τ|", peak_torque(m)),
        ("max |θ|", m.max_abs_angle_deg.theta),
        ("max |φ|", m.max_abs_angle_deg.phi),
        ("RMS position error", m.rms_position_error),
        ("cost J", m.cost_j),
    ]
}

/// Peak over the gust of the energy term `|K_E ε̄ x̄₂|` and of the linear term
/// `|M(q)⁻¹ (P₂₁ x̄₁ + P₂₂ x̄₂)|` of `w` (docs/model.md §4.1), with the peaks of `|ε̄|` (J)
/// and `|x̄₂|`, along an energy-based flight.
struct Terms {
    energy: f64,
    linear: f64,
    eps: f64,
    rate: f64,
}

fn terms(c: &Case, f: &Flight, k_e: f64, window: (f64, f64)) -> Option<Terms> {
    let model = c.scenario.model();
    let p = design_lqr(model, &c.scenario.cost_weights()).ok()?.p;
    let p21 = p.fixed_view::<6, 6>(6, 0).into_owned();
    let p22 = p.fixed_view::<6, 6>(6, 6).into_owned();
    let mg = model.mass * model.g;
    let mut out = Terms {
        energy: 0.0,
        linear: 0.0,
        eps: 0.0,
        rate: 0.0,
    };
    let mut n = 0;
    for s in f
        .samples
        .iter()
        .filter(|s| s.t >= window.0 && s.t <= window.1)
    {
        let q = q_of(&s.x);
        let mut e1 = q - q_of(&s.x_ref);
        e1[3] = wrap_angle(e1[3]);
        let e2 = qd_of(&s.x) - qd_of(&s.x_ref);
        let m = model.mass_matrix(&q);
        let eps = 0.5 * e2.dot(&(m * e2)) + mg * (s.x[2] - s.x_ref[2]);
        let lin = m.try_inverse()? * (p21 * e1 + p22 * e2);
        out.energy = out.energy.max((k_e * eps * e2).norm());
        out.linear = out.linear.max(lin.norm());
        out.eps = out.eps.max(eps.abs());
        out.rate = out.rate.max(e2.norm());
        n += 1;
    }
    (n > 0).then_some(out)
}

/// Largest `|ψ|` (deg) of a flight and when.
fn yaw_peak(f: &Flight) -> (f64, f64) {
    f.samples
        .iter()
        .map(|s| (s.x[3].to_degrees().abs(), s.t))
        .fold((0.0, 0.0), |a, b| if b.0 > a.0 { b } else { a })
}

/// The findings, computed from the cases (case 1 first, then case 2).
pub fn findings(cases: &[Case]) -> Vec<Finding> {
    let mut out = Vec::new();
    let Some(c1) = cases.first() else { return out };
    // 1. LQR on the same weights against the energy law and the pole placement, case 1.
    if let (Some(e), Some(l), Some(p)) = (
        flight(c1, "energy"),
        flight(c1, "lqr"),
        flight(c1, "pole-placement"),
    ) {
        let (me, ml, mp) = (&e.outcome.metrics, &l.outcome.metrics, &p.outcome.metrics);
        let diffs: Vec<(&str, f64)> = compared(me)
            .iter()
            .zip(compared(ml))
            .map(|(a, b)| (a.0, rel(a.1, b.1)))
            .collect();
        let worst = diffs
            .iter()
            .copied()
            .fold(("", 0.0), |a, b| if b.1 > a.1 { b } else { a });
        let thrust_ratio = ml.max_abs_thrust_deviation / mp.max_abs_thrust_deviation;
        let torque_ratio = peak_torque(ml) / peak_torque(mp);
        let mut gains = String::new();
        let pp_design = c1.designs.iter().find(|d| d.label == "pole-placement");
        if let (Ok(lqr), Some(Some(Ok(poles)))) = (
            design_lqr(c1.scenario.model(), &c1.scenario.cost_weights()),
            pp_design.map(|d| d.config.channel_poles()),
        ) && let Ok(kp) = hover_pole_placement(c1.scenario.model(), &poles)
        {
            // Position gains: thrust on z (row 0, column 2), pitch torque on x (row 2, column 0).
            let row_max = |k: &crate::control::Gain, r: usize| {
                (0..12).map(|j| k[(r, j)].abs()).fold(0.0, f64::max)
            };
            gains = format!(
                " The pole-placement gains are the larger ones: on the altitude error {:.3} vs LQR's {:.3} N/m, on the x error {:.3} vs {:.3} N m/m, and the largest entry of the pitch-torque row {:.3} vs {:.3}.",
                kp[(0, 2)].abs(),
                lqr.k[(0, 2)].abs(),
                kp[(2, 0)].abs(),
                lqr.k[(2, 0)].abs(),
                row_max(&kp, 2),
                row_max(&lqr.k, 2),
            );
        }
        out.push(Finding {
            title: "Claims 1-2 come from the baseline's gains, not the energy term".into(),
            text: format!(
                "In case 1, LQR on the same weights matches the energy-based law to within {} (largest relative difference, in {}; the others: {}). LQR's inputs are as small against the pole placement's as the energy law's are (peak |u − m g| ratio {:.3}, peak |τ| ratio {:.3}), so the smaller inputs and angles behind claims 1 and 2 come from the pole-placement baseline's higher gains, not from the energy term.{gains}",
                pct(worst.1),
                worst.0,
                diffs
                    .iter()
                    .filter(|d| d.0 != worst.0)
                    .map(|d| format!("{} {}", d.0, pct(d.1)))
                    .collect::<Vec<_>>()
                    .join(", "),
                thrust_ratio,
                torque_ratio,
            ),
        });
    }
    let Some(c2) = cases.get(1) else { return out };
    // 2. Why claim 4 fails.
    if let (Some(e), Some(l)) = (flight(c2, "energy"), flight(c2, "lqr")) {
        let (me, ml) = (&e.outcome.metrics, &l.outcome.metrics);
        let k_e = c2
            .designs
            .iter()
            .find(|d| d.label == "energy")
            .and_then(|d| d.controller.energy_gain())
            .unwrap_or(f64::NAN);
        let during = (
            me.max_position_deviation_during_gust.unwrap_or(f64::NAN),
            ml.max_position_deviation_during_gust.unwrap_or(f64::NAN),
        );
        let window = c2.scenario.gust_window().map(|w| (w.1, w.2));
        let t = window.and_then(|w| terms(c2, e, k_e, w).map(|t| (w, t)));
        let mut text = format!(
            "During the gust the energy-based law deviates at most {:.4} m from the set-point and LQR {:.4} m (ratio {:.4}): the two hold the position alike, so claim 4's \"LQR does not stay close while the energy-based controller does\" is not reproduced.",
            during.0,
            during.1,
            during.0 / during.1
        );
        if let Some(((t0, t1), t)) = t {
            text.push_str(&format!(
                " Near hover the energy term K_E ε̄ x̄₂ of w is the product of two small errors (the energy error ε̄ and the rate error x̄₂), so the law is LQR to first order: from t = {t0} s to {t1} s, with K_E = {k_e}, |ε̄| stays below {:.4} J and |x̄₂| (m/s, rad/s) below {:.4}, and the energy term's peak {:.4} is {} of the linear term's peak {:.4}.",
                t.eps,
                t.rate,
                t.energy,
                pct(t.energy / t.linear),
                t.linear
            ));
        }
        out.push(Finding {
            title: "Why claim 4 fails".into(),
            text,
        });
        // 3. The yaw excursion of case 2.
        let (ye, te) = yaw_peak(e);
        let (yl, tl) = yaw_peak(l);
        let climb_eps = c2
            .scenario
            .gust_window()
            .and_then(|w| terms(c2, e, k_e, (0.0, w.1)))
            .map(|t| t.eps);
        let when = match (c2.scenario.gust_window(), climb_eps) {
            (Some((_, onset, _)), Some(eps)) if te < onset => format!(
                "The peak comes before the gust (onset {onset} s), while the vehicle climbs from the ground to the set-point: there the errors are not small (|ε̄| up to {eps:.1} J), and the energy term K_E ε̄ x̄₂ scales every component of the rate error, the yaw rate's included, by ε̄."
            ),
            (Some((_, onset, end)), _) if te >= onset && te <= end => {
                format!("The peak comes during the gust ({onset} s to {end} s).")
            }
            _ => String::new(),
        };
        out.push(Finding {
            title: "Case 2: the energy law's yaw excursion".into(),
            text: format!(
                "The energy-based law's yaw reaches {ye:.2}° (at t = {te:.2} s) against LQR's {yl:.2}° (at t = {tl:.2} s): {}. {when}",
                if ye > yl {
                    format!("{:.1} times LQR's", ye / yl.max(f64::MIN_POSITIVE))
                } else {
                    "no larger than LQR's".into()
                }
            ),
        });
    }
    // 4. Magnitudes against the paper's figures.
    if let (Some(e), Some(p)) = (flight(c1, "energy"), flight(c1, "pole-placement")) {
        let (me, mp) = (&e.outcome.metrics, &p.outcome.metrics);
        use paper_axes::*;
        out.push(Finding {
            title: "Magnitudes against the paper's figures".into(),
            text: format!(
                "Against the axes of the paper's printed figures: the energy-based torques peak at ±{:.3} N m against about ±{FIG4_TORQUE} in Fig. 4 ({:.2} of it) and its thrust deviation at {:.3} N against about ±{FIG4_THRUST} ({:.2}); the linear feedback's torques peak at ±{:.3} N m against about ±{FIG7_TORQUE} in Fig. 7 ({:.2}) and its thrust deviation at {:.3} N against about {FIG7_THRUST} ({:.2}). The paper's inputs come from a model or gains other than the printed ones (its pole-placement poles are not given), so the claims compare controllers by ratios, not by these magnitudes.",
                peak_torque(me),
                peak_torque(me) / FIG4_TORQUE,
                me.max_abs_thrust_deviation,
                me.max_abs_thrust_deviation / FIG4_THRUST,
                peak_torque(mp),
                peak_torque(mp) / FIG7_TORQUE,
                mp.max_abs_thrust_deviation,
                mp.max_abs_thrust_deviation / FIG7_THRUST,
            ),
        });
    }
    out
}
