//! `[analysis.worst_gust]`: the settings of the worst-case gust search (docs/robustness.md).

use crate::validate::{Invalid, finite, positive};
use serde::{Deserialize, Serialize};

/// The most gust directions a grid may list (azimuths × elevations).
pub const MAX_DIRECTIONS: usize = 10_000;

/// `[analysis.worst_gust]` as written (every key optional; [`WorstGust::default`] holds
/// the defaults).
#[serde_with::skip_serializing_none]
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct WorstGustConfig {
    /// Gust azimuths (deg from +x towards +y), each in `[0, 360)`.
    pub azimuths_deg: Option<Vec<f64>>,
    /// Gust elevations (deg above the horizontal), each in `[-90, 90]`.
    pub elevations_deg: Option<Vec<f64>>,
    /// Gust onset times (s); default: the scenario's gust onset, or a third of the duration.
    pub onsets: Option<Vec<f64>>,
    /// A flight is defeated when its largest distance from the reference, from the onset to
    /// its end, passes this (m) — or when it does not end `ok`.
    pub deviation_bound: Option<f64>,
    /// The largest peak searched (m/s).
    pub max_peak: Option<f64>,
    /// Bisection stops when the bracket is narrower than this fraction of its upper end.
    pub relative_tolerance: Option<f64>,
    /// Flight time after the gust has died down (s).
    pub settle_time: Option<f64>,
    /// Neighbouring azimuths whose boundaries differ by more than this fraction get a direction
    /// between them (repeated `refine_levels` times).
    pub refine_ratio: Option<f64>,
    /// How many times the azimuth grid is refined where neighbours disagree.
    pub refine_levels: Option<u32>,
}

/// The validated `[analysis.worst_gust]` settings (angles in deg as written).
#[derive(Debug, Clone, PartialEq)]
pub struct WorstGust {
    /// Azimuths (deg).
    pub azimuths_deg: Vec<f64>,
    /// Elevations (deg).
    pub elevations_deg: Vec<f64>,
    /// Onsets (s), `None` for the default.
    pub onsets: Option<Vec<f64>>,
    /// The deviation bound (m).
    pub deviation_bound: f64,
    /// The largest peak searched (m/s).
    pub max_peak: f64,
    /// Relative bisection tolerance.
    pub relative_tolerance: f64,
    /// Flight time after the gust (s).
    pub settle_time: f64,
    /// Refinement threshold.
    pub refine_ratio: f64,
    /// Refinement levels.
    pub refine_levels: u32,
}

impl Default for WorstGust {
    /// The defaults: azimuths every 30°, elevations −45°, 0°, 45°, the scenario's onset, a
    /// 20 m bound, peaks up to 40 m/s to 0.5 %, 10 s after the gust, refined twice where
    /// neighbours differ by more than 25 %.
    fn default() -> WorstGust {
        WorstGust {
            azimuths_deg: (0..12).map(|i| 30.0 * i as f64).collect(),
            elevations_deg: vec![-45.0, 0.0, 45.0],
            onsets: None,
            deviation_bound: 20.0,
            max_peak: 40.0,
            relative_tolerance: 0.005,
            settle_time: 10.0,
            refine_ratio: 0.25,
            refine_levels: 2,
        }
    }
}

fn angles(key: &str, v: &[f64], lo: f64, hi: f64, hi_open: bool) -> Result<Vec<f64>, Invalid> {
    if v.is_empty() {
        return Err(Invalid::new(key, "[]", "a list of at least one angle"));
    }
    for (i, a) in v.iter().enumerate() {
        let ok = a.is_finite() && *a >= lo && if hi_open { *a < hi } else { *a <= hi };
        if !ok {
            let close = if hi_open { ")" } else { "]" };
            return Err(Invalid::new(
                format!("{key}[{i}]"),
                a,
                format!("an angle in degrees in [{lo}, {hi}{close}"),
            ));
        }
        if v[..i].contains(a) {
            return Err(Invalid::new(
                format!("{key}[{i}]"),
                a,
                "an angle not listed before",
            ));
        }
    }
    let mut s = v.to_vec();
    s.sort_by(f64::total_cmp);
    Ok(s)
}

impl WorstGustConfig {
    /// The validated settings; keys relative to `[analysis.worst_gust]`.
    pub fn validate(&self) -> Result<WorstGust, Invalid> {
        let d = WorstGust::default();
        let azimuths_deg = match &self.azimuths_deg {
            Some(v) => angles("azimuths_deg", v, 0.0, 360.0, true)?,
            None => d.azimuths_deg,
        };
        let elevations_deg = match &self.elevations_deg {
            Some(v) => angles("elevations_deg", v, -90.0, 90.0, false)?,
            None => d.elevations_deg,
        };
        let directions = azimuths_deg.len().saturating_mul(elevations_deg.len());
        if directions > MAX_DIRECTIONS {
            return Err(Invalid::new(
                "azimuths_deg",
                azimuths_deg.len(),
                format!(
                    "at most {MAX_DIRECTIONS} directions with the elevations: {} × {} is {directions}",
                    azimuths_deg.len(),
                    elevations_deg.len()
                ),
            ));
        }
        let onsets = match &self.onsets {
            None => None,
            Some(v) if v.is_empty() => {
                return Err(Invalid::new("onsets", "[]", "a list of at least one time"));
            }
            Some(v) => {
                for (i, t) in v.iter().enumerate() {
                    let t = finite(&format!("onsets[{i}]"), *t)?;
                    if t < 0.0 {
                        return Err(Invalid::new(format!("onsets[{i}]"), t, "a time >= 0 (s)"));
                    }
                }
                Some(v.clone())
            }
        };
        let pos =
            |key: &str, v: Option<f64>, default: f64| v.map_or(Ok(default), |v| positive(key, v));
        let relative_tolerance = pos(
            "relative_tolerance",
            self.relative_tolerance,
            d.relative_tolerance,
        )?;
        if relative_tolerance >= 0.02 {
            return Err(Invalid::new(
                "relative_tolerance",
                relative_tolerance,
                "a fraction below 0.02 (each boundary point is re-checked at ±2 %)",
            ));
        }
        let settle_time = match self.settle_time {
            None => d.settle_time,
            Some(v) => crate::validate::non_negative("settle_time", v)?,
        };
        let refine_levels = self.refine_levels.unwrap_or(d.refine_levels);
        if refine_levels > 6 {
            return Err(Invalid::new(
                "refine_levels",
                refine_levels,
                "a whole number from 0 to 6",
            ));
        }
        Ok(WorstGust {
            azimuths_deg,
            elevations_deg,
            onsets,
            deviation_bound: pos("deviation_bound", self.deviation_bound, d.deviation_bound)?,
            max_peak: pos("max_peak", self.max_peak, d.max_peak)?,
            relative_tolerance,
            settle_time,
            refine_ratio: pos("refine_ratio", self.refine_ratio, d.refine_ratio)?,
            refine_levels,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_and_bad_values() {
        assert_eq!(
            WorstGustConfig::default().validate().unwrap(),
            WorstGust::default()
        );
        let c: WorstGustConfig = toml::from_str("azimuths_deg = [90, 0]").unwrap();
        assert_eq!(c.validate().unwrap().azimuths_deg, vec![0.0, 90.0]);
        for (text, key) in [
            ("azimuths_deg = [360]", "azimuths_deg[0]"),
            ("azimuths_deg = []", "azimuths_deg"),
            ("azimuths_deg = [10, 10]", "azimuths_deg[1]"),
            ("elevations_deg = [0, 91]", "elevations_deg[1]"),
            ("onsets = [-1]", "onsets[0]"),
            ("deviation_bound = 0", "deviation_bound"),
            ("relative_tolerance = 0.05", "relative_tolerance"),
            ("refine_levels = 7", "refine_levels"),
        ] {
            let c: WorstGustConfig = toml::from_str(text).unwrap();
            assert_eq!(c.validate().unwrap_err().key, key, "{text}");
        }
    }
}
