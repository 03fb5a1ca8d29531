//! The flight envelope (`[envelope]`, `docs/model.md` §5.2): when a flight that is still
//! numerically fine counts as lost or crashed.
//!
//! Checked on every state after the initial one, in both engines, by [`Envelope::check`]:
//!
//! - **tilt**: the angle between body `z` and world `z`, `acos(cθ cφ)` (the `(3, 3)` entry of
//!   `R = Rz(ψ) Ry(θ) Rx(φ)`), covers roll and pitch together; past `max_tilt_deg` (default 90°)
//!   the flight is `lost` (reason `tilt`);
//! - **ground**: `z < ground_z` is `crashed` (default off: quadctl has no ground contact, and
//!   `z = 0` is a set-point, not the ground; the paper's case 1 dips below it);
//! - **distance**: `|p − p_ref| > max_position_error` (m, default off), with `p_ref` the
//!   reference position of the last control sample, is `lost` (reason `distance`).
//!
//! Open-loop flights (an `inputs` or `rotor_speeds` schedule) have no controller that could
//! lose the vehicle: the tilt limit applies to them only when the file sets it.

use crate::math::Libm;
use crate::model::State;
use crate::validate::Invalid;
use serde::{Deserialize, Serialize};

/// The default largest tilt (deg).
pub const DEFAULT_MAX_TILT_DEG: f64 = 90.0;

/// A limit that can be switched off: a number, or the string `"off"`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Limit {
    /// No limit.
    Off,
    /// The limit's value.
    At(f64),
}

impl Serialize for Limit {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        match self {
            Limit::Off => s.serialize_str("off"),
            Limit::At(v) => s.serialize_f64(*v),
        }
    }
}

impl<'de> Deserialize<'de> for Limit {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Limit, D::Error> {
        struct V;
        impl serde::de::Visitor<'_> for V {
            type Value = Limit;
            fn expecting(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
                f.write_str("a number or \"off\"")
            }
            fn visit_f64<E: serde::de::Error>(self, v: f64) -> Result<Limit, E> {
                Ok(Limit::At(v))
            }
            fn visit_i64<E: serde::de::Error>(self, v: i64) -> Result<Limit, E> {
                Ok(Limit::At(v as f64))
            }
            fn visit_u64<E: serde::de::Error>(self, v: u64) -> Result<Limit, E> {
                Ok(Limit::At(v as f64))
            }
            fn visit_str<E: serde::de::Error>(self, v: &str) -> Result<Limit, E> {
                if v == "off" {
                    Ok(Limit::Off)
                } else {
                    Err(E::custom(format!(
                        "`{v}` is not a limit: a number or \"off\""
                    )))
                }
            }
        }
        d.deserialize_any(V)
    }
}

/// `[envelope]` as written (every key optional; `docs/scenarios.md`).
#[serde_with::skip_serializing_none]
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct EnvelopeConfig {
    /// Largest tilt (deg, in (0, 180]) or `"off"`; default 90 (closed-loop flights).
    pub max_tilt_deg: Option<Limit>,
    /// A state with `z` below this (m) has `crashed`; default `"off"`.
    pub ground_z: Option<Limit>,
    /// Largest distance from the reference position (m, > 0) or `"off"` (default).
    pub max_position_error: Option<Limit>,
}

impl EnvelopeConfig {
    /// The validated envelope; keys relative to `[envelope]`.
    pub fn validate(&self) -> Result<Envelope, Invalid> {
        let (max_tilt, tilt_explicit) = match self.max_tilt_deg {
            None => (Some(DEFAULT_MAX_TILT_DEG.to_radians()), false),
            Some(Limit::Off) => (None, true),
            Some(Limit::At(d)) => {
                if !(d > 0.0 && d <= 180.0) {
                    return Err(Invalid::new(
                        "max_tilt_deg",
                        d,
                        "a tilt in (0, 180] degrees, or \"off\"",
                    ));
                }
                (Some(d.to_radians()), true)
            }
        };
        let ground_z = match self.ground_z {
            None | Some(Limit::Off) => None,
            Some(Limit::At(z)) => Some(crate::validate::finite("ground_z", z)?),
        };
        let max_position_error = match self.max_position_error {
            None | Some(Limit::Off) => None,
            Some(Limit::At(d)) => Some(crate::validate::positive("max_position_error", d)?),
        };
        Ok(Envelope {
            max_tilt,
            tilt_explicit,
            ground_z,
            max_position_error,
        })
    }
}

/// The validated envelope (angles in rad).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Envelope {
    /// Largest tilt (rad), `None` when off.
    pub max_tilt: Option<f64>,
    /// Whether the tilt limit was set in the file (then it applies to open-loop flights too).
    pub tilt_explicit: bool,
    /// `z` below this has crashed (m).
    pub ground_z: Option<f64>,
    /// Largest distance from the reference position (m).
    pub max_position_error: Option<f64>,
}

impl Default for Envelope {
    /// The defaults: tilt 90° (closed loop), no ground, no distance limit.
    fn default() -> Envelope {
        Envelope {
            max_tilt: Some(DEFAULT_MAX_TILT_DEG.to_radians()),
            tilt_explicit: false,
            ground_z: None,
            max_position_error: None,
        }
    }
}

/// Why a flight left its envelope.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum LostReason {
    /// The tilt passed `max_tilt_deg`.
    Tilt,
    /// The distance from the reference passed `max_position_error`.
    Distance,
}

impl LostReason {
    /// The name in outputs: `tilt`, `distance`.
    pub fn name(self) -> &'static str {
        match self {
            LostReason::Tilt => "tilt",
            LostReason::Distance => "distance",
        }
    }
}

/// An envelope limit passed by a state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Breach {
    /// `z` below `ground_z` (the `z` found).
    Crashed(f64),
    /// Lost, with the value that tripped (tilt in rad, distance in m).
    Lost(LostReason, f64),
}

/// The tilt `acos(cθ cφ)` of an Euler state (rad, in `[0, π]`).
pub fn tilt(x: &State) -> f64 {
    (x[4].libm_cos() * x[5].libm_cos())
        .clamp(-1.0, 1.0)
        .libm_acos()
}

/// A bound on how far the computed [`tilt`] can exceed `√(θ² + φ²)`: near zero tilt `acos`
/// turns the rounding of `cos θ cos φ` (a few ulps of 1) into up to `√(2 · 3ε) ≈ 4e-8` rad;
/// this is about three times that.
pub const TILT_ROUNDING: f64 = 1e-7;

/// Whether the computed [`tilt`] of `x` can be above `bound` (rad). The tilt is the
/// hypotenuse of a right spherical triangle with legs `|θ|`, `|φ|` (`cos c = cos a cos b`),
/// never longer than the plane one (Toponogov's comparison on the unit sphere):
/// `tilt ≤ √(θ² + φ²)`; [`TILT_ROUNDING`] covers the rounding of [`tilt`]. So where this is
/// `false` the tilt is at most `bound` and needs no trigonometry. `false` for a NaN state.
#[inline]
pub fn tilt_may_exceed(x: &State, bound: f64) -> bool {
    (x[4] * x[4] + x[5] * x[5]).sqrt() + TILT_ROUNDING > bound
}

/// The running maximum of the tilt over a flight's states (rad): a state evaluates [`tilt`]
/// only where [`tilt_may_exceed`] the maximum so far, so most steps need no trigonometry and
/// the maximum is the one of every state's [`tilt`].
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PeakTilt(f64);

impl PeakTilt {
    /// Takes one state.
    #[inline]
    pub fn see(&mut self, x: &State) {
        if tilt_may_exceed(x, self.0) {
            self.0 = self.0.max(tilt(x));
        }
    }

    /// The largest tilt seen (rad).
    pub fn get(&self) -> f64 {
        self.0
    }
}

impl Envelope {
    /// The limits in force for a flight (`closed_loop`: a controller closes the loop).
    pub fn for_flight(&self, closed_loop: bool) -> Envelope {
        let mut e = *self;
        if !closed_loop && !self.tilt_explicit {
            e.max_tilt = None;
        }
        e
    }

    /// The first limit `x` passes (ground, then tilt, then distance), with `x_ref` the held
    /// reference. The tilt needs no trigonometry while [`tilt_may_exceed`] says it cannot pass
    /// the limit.
    #[inline]
    pub fn check(&self, x: &State, x_ref: &State) -> Option<Breach> {
        if let Some(g) = self.ground_z
            && x[2] < g
        {
            return Some(Breach::Crashed(x[2]));
        }
        if let Some(m) = self.max_tilt
            && tilt_may_exceed(x, m)
        {
            let a = tilt(x);
            if a > m {
                return Some(Breach::Lost(LostReason::Tilt, a));
            }
        }
        if let Some(d) = self.max_position_error {
            let e = (x.fixed_rows::<3>(0) - x_ref.fixed_rows::<3>(0)).norm();
            if e > d {
                return Some(Breach::Lost(LostReason::Distance, e));
            }
        }
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn state(z: f64, theta: f64, phi: f64) -> State {
        let mut x = State::zeros();
        x[2] = z;
        x[4] = theta;
        x[5] = phi;
        x
    }

    #[test]
    fn tilt_is_the_angle_between_body_and_world_z() {
        // A pure roll or pitch is its own tilt; both of 60° give acos(1/4).
        assert!((tilt(&state(0.0, 0.3, 0.0)) - 0.3).abs() < 1e-15);
        assert!((tilt(&state(0.0, 0.0, -0.3)) - 0.3).abs() < 1e-15);
        let a = 60f64.to_radians();
        assert!((tilt(&state(0.0, a, a)) - 0.25f64.libm_acos()).abs() < 1e-12);
        // A full roll is level again.
        assert!(tilt(&state(0.0, 0.0, -2.0 * std::f64::consts::PI)) < 1e-12);
    }

    #[test]
    fn limits_trip_in_order_and_not_before() {
        let e = EnvelopeConfig {
            max_tilt_deg: Some(Limit::At(90.0)),
            ground_z: Some(Limit::At(-1.0)),
            max_position_error: Some(Limit::At(5.0)),
        }
        .validate()
        .unwrap();
        let r = State::zeros();
        assert_eq!(e.check(&state(0.0, 0.0, 1.5), &r), None);
        // |θ| + |φ| > 90° but the tilt is acos(cos 1 cos 1) = 73°: inside.
        assert_eq!(e.check(&state(0.0, 1.0, 1.0), &r), None);
        assert!(matches!(
            e.check(&state(0.0, 0.0, 1.6), &r),
            Some(Breach::Lost(LostReason::Tilt, a)) if (a - 1.6).abs() < 1e-12
        ));
        assert_eq!(
            e.check(&state(-1.5, 0.0, 2.0), &r),
            Some(Breach::Crashed(-1.5))
        );
        assert!(matches!(
            e.check(&state(4.0, 0.0, 0.0), &state(-2.0, 0.0, 0.0)),
            Some(Breach::Lost(LostReason::Distance, d)) if (d - 6.0).abs() < 1e-12
        ));
    }

    #[test]
    fn peak_tilt_equals_the_maximum_over_states() {
        let mut p = PeakTilt::default();
        let mut best = 0.0f64;
        let mut rng = crate::rng::Rng::new(3);
        for _ in 0..10_000 {
            let x = state(
                0.0,
                (rng.uniform() - 0.5) * 3.0,
                (rng.uniform() - 0.5) * 12.0,
            );
            p.see(&x);
            best = best.max(tilt(&x));
        }
        assert_eq!(p.get(), best);
    }

    #[test]
    fn tilt_never_exceeds_the_plane_hypotenuse_by_more_than_its_rounding() {
        // The bound PeakTilt skips by, at every scale: near zero (where acos turns the
        // rounding of cos θ cos φ into ~1e-8 rad), small, large and past π.
        let mut rng = crate::rng::Rng::new(17);
        let mut worst = f64::NEG_INFINITY;
        for scale in [1e-9, 1e-7, 1e-5, 1e-3, 0.1, 1.0, 3.0, 10.0] {
            let mut p = PeakTilt::default();
            let mut best = 0.0f64;
            for _ in 0..20_000 {
                let x = state(
                    0.0,
                    (rng.uniform() - 0.5) * scale,
                    (rng.uniform() - 0.5) * scale,
                );
                let excess = tilt(&x) - (x[4] * x[4] + x[5] * x[5]).sqrt();
                worst = worst.max(excess);
                assert!(excess < TILT_ROUNDING, "tilt {} over the bound", excess);
                p.see(&x);
                best = best.max(tilt(&x));
            }
            assert_eq!(p.get(), best, "scale {scale}");
        }
        // The rounding is real (so the margin matters), and well inside the margin.
        assert!(
            worst > 0.0 && worst < TILT_ROUNDING / 2.0,
            "worst {worst:e}"
        );
    }

    #[test]
    fn defaults_and_open_loop() {
        let e = EnvelopeConfig::default().validate().unwrap();
        assert_eq!(e, Envelope::default());
        assert_eq!(e.for_flight(false).max_tilt, None);
        let set = EnvelopeConfig {
            max_tilt_deg: Some(Limit::At(120.0)),
            ..Default::default()
        }
        .validate()
        .unwrap();
        assert!(set.for_flight(false).max_tilt.is_some());
        for bad in [0.0, -5.0, 181.0, f64::NAN] {
            let c = EnvelopeConfig {
                max_tilt_deg: Some(Limit::At(bad)),
                ..Default::default()
            };
            assert!(c.validate().is_err(), "{bad}");
        }
    }

    #[test]
    fn off_and_numbers_parse() {
        let c: EnvelopeConfig =
            toml::from_str("max_tilt_deg = \"off\"\nground_z = -2\nmax_position_error = 3.5")
                .unwrap();
        assert_eq!(c.max_tilt_deg, Some(Limit::Off));
        assert_eq!(c.ground_z, Some(Limit::At(-2.0)));
        let e = toml::from_str::<EnvelopeConfig>("max_tilt_deg = \"of\"").unwrap_err();
        assert!(e.to_string().contains("\"off\""), "{e}");
    }
}
