//! The smallest gust peak that defeats each controller, over gust directions (see
//! docs/robustness.md).
//!
//! A gust of the scenario's 1-cosine shape (its `[wind]` gust's rise, hold and fall times; the
//! paper's 10 s, 40 s, 10 s when the scenario's wind is not a gust) blows along the direction
//! of azimuth `a` and elevation `e`, `(cos e cos a, cos e sin a, sin e)`, from an onset time. A
//! flight from the scenario's initial state is *defeated* when it does not end `ok` (lost,
//! crashed, diverged, singularity, law failed) or when its largest distance from the reference,
//! from the onset to its end (`settle_time` after the gust has died down), passes
//! `deviation_bound`. Per direction and onset, the smallest defeating peak is bracketed by
//! bisection on `[0, max_peak]` — every bracket of one step flown together in the batched
//! engine — and the boundary of a direction is the smallest over the onsets. Where
//! neighbouring azimuths disagree by more than `refine_ratio`, a direction between them is
//! added. Each boundary point is re-checked by two single flights of the scalar engine at
//! ±2 % of it: inside must survive, outside must be defeated.

use super::AnalyzeError;
use super::fleet::{Fleet, Flight, check_scenario};
use crate::control::Design;
use crate::metrics::Accumulator;
use crate::scenario::Scenario;
use crate::scenario::analysis::WorstGust;
use crate::sim::{Outcome, Simulation};
use crate::wind::{Gust, Wind};
use nalgebra::Vector3;
use rayon::prelude::*;
use serde::Serialize;
use std::collections::BTreeMap;
use std::sync::atomic::{AtomicU64, Ordering};

/// The file this analysis writes.
pub const FILE: &str = "worst_gust.json";
/// The re-check's distance from a boundary point (fraction of its peak).
pub const RECHECK: f64 = 0.02;
/// Azimuth gaps below this are not refined further (deg).
pub const MIN_GAP_DEG: f64 = 1.0;

/// The result of the analysis for every controller of a scenario.
#[derive(Debug, Clone, Serialize)]
pub struct Report {
    /// When a flight counts as defeated, and the search's settings.
    pub criterion: Criterion,
    /// Per controller label.
    pub controllers: BTreeMap<String, ControllerGust>,
    /// Controller labels in the scenario's order.
    #[serde(skip)]
    pub order: Vec<String>,
}

/// The criterion and the search's settings.
#[derive(Debug, Clone, Serialize)]
pub struct Criterion {
    /// What defeats a flight.
    pub defeated_when: String,
    /// The deviation bound (m).
    pub deviation_bound: f64,
    /// The largest peak searched (m/s).
    pub max_peak: f64,
    /// The bisection's relative tolerance.
    pub relative_tolerance: f64,
    /// The gust's rise, hold and fall times (s).
    pub shape_s: [f64; 3],
    /// The onsets searched (s).
    pub onsets: Vec<f64>,
    /// Flight time after the gust (s).
    pub settle_time: f64,
}

/// One controller's boundary.
#[derive(Debug, Clone, Serialize)]
pub struct ControllerGust {
    /// The controller kind.
    pub kind: String,
    /// Whether the flight without gust is already defeated (then every peak is 0).
    pub nominal_defeated: bool,
    /// The boundary, by elevation then azimuth.
    pub boundary: Vec<BoundaryPoint>,
    /// Re-checks that did not agree (inside defeated or outside survived).
    pub recheck_disagreements: u64,
    /// Flights flown.
    pub flights: u64,
}

/// One direction's smallest defeating peak.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct BoundaryPoint {
    /// Azimuth (deg from +x towards +y).
    pub azimuth_deg: f64,
    /// Elevation (deg above the horizontal).
    pub elevation_deg: f64,
    /// The smallest defeating peak (m/s; the middle of the final bracket), `None` when not
    /// defeated up to `max_peak`.
    pub peak: Option<f64>,
    /// The final bracket `[survived, defeated]` (m/s).
    pub bracket: Option<[f64; 2]>,
    /// The onset (s) of the smallest boundary.
    pub onset: f64,
    /// Added by refinement between neighbours.
    pub refined: bool,
    /// The ±2 % single-flight check.
    pub recheck: Option<Recheck>,
}

/// The two single flights at ±2 % of a boundary point.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Recheck {
    /// `0.98 peak` (m/s).
    pub inside_peak: f64,
    /// Whether that flight was defeated (should be `false`).
    pub inside_defeated: bool,
    /// `1.02 peak` (m/s).
    pub outside_peak: f64,
    /// Whether that flight was defeated (should be `true`).
    pub outside_defeated: bool,
    /// Both as expected.
    pub agrees: bool,
}

/// The answer to a batch of `(search, value)` queries: defeated or not, in order.
pub type Oracle<'a> = dyn FnMut(&[(usize, f64)]) -> Vec<bool> + 'a;

/// Brackets of the smallest defeating value of each of `n` searches on `[0, max]`:
/// `defeated(queries)` answers `(search, value)` queries together. A search whose `max` is not
/// defeated gives `None`; one whose 0 is defeated gives `[0, 0]`; else the bracket
/// `[survived, defeated]` narrower than `rel_tol` of its upper end. With `zero_defeated`
/// given, the queries at 0 are not asked (that is their answer).
pub fn bisect(
    n: usize,
    max: f64,
    rel_tol: f64,
    zero_defeated: Option<bool>,
    defeated: &mut Oracle<'_>,
) -> Vec<Option<[f64; 2]>> {
    let mut out: Vec<Option<[f64; 2]>> = vec![None; n];
    let top: Vec<(usize, f64)> = (0..n).map(|i| (i, max)).collect();
    let at_top = defeated(&top);
    let zero = match zero_defeated {
        Some(z) => vec![z; n],
        None => defeated(&(0..n).map(|i| (i, 0.0)).collect::<Vec<_>>()),
    };
    let mut active = Vec::new();
    for i in 0..n {
        if zero[i] {
            out[i] = Some([0.0, 0.0]);
        } else if at_top[i] {
            out[i] = Some([0.0, max]);
            active.push(i);
        }
    }
    while !active.is_empty() {
        let q: Vec<(usize, f64)> = active
            .iter()
            .map(|&i| {
                let [lo, hi] = out[i].unwrap_or([0.0, max]);
                (i, 0.5 * (lo + hi))
            })
            .collect();
        let d = defeated(&q);
        for (&(i, mid), hit) in q.iter().zip(d) {
            if let Some(b) = out[i].as_mut() {
                if hit {
                    b[1] = mid;
                } else {
                    b[0] = mid;
                }
            }
        }
        active.retain(|&i| out[i].is_some_and(|[lo, hi]| hi - lo > rel_tol * hi));
    }
    out
}

/// The unit direction of azimuth `a` and elevation `e` (deg).
pub fn direction(azimuth_deg: f64, elevation_deg: f64) -> Vector3<f64> {
    let (a, e) = (azimuth_deg.to_radians(), elevation_deg.to_radians());
    Vector3::new(e.cos() * a.cos(), e.cos() * a.sin(), e.sin())
}

/// The search's flights of one scenario: the gust shape, onsets and numerics per onset.
pub struct Search<'a> {
    scenario: &'a Scenario,
    settings: &'a WorstGust,
    shape: Gust,
    onsets: Vec<f64>,
    cfgs: Vec<Simulation>,
}

impl<'a> Search<'a> {
    /// The search of `scenario` with its `[analysis.worst_gust]` settings.
    pub fn new(scenario: &'a Scenario) -> Result<Search<'a>, AnalyzeError> {
        check_scenario(scenario, "the worst-case gust")?;
        let settings = &scenario.analysis().worst_gust;
        let shape = match scenario.wind() {
            Wind::Gust(g) => *g,
            _ => Gust::paper(),
        };
        let duration = scenario.duration();
        let onsets = match &settings.onsets {
            Some(v) => v.clone(),
            None => vec![match scenario.wind() {
                Wind::Gust(g) => g.onset,
                _ => duration / 3.0,
            }],
        };
        let sim = scenario.sim();
        let mut cfgs = Vec::new();
        for (i, &t0) in onsets.iter().enumerate() {
            if t0 >= duration {
                return Err(AnalyzeError::Unsupported(format!(
                    "[analysis.worst_gust] onsets[{i}] = {t0} s: the gust must start before the \
                     end of the flight ([simulation] duration = {duration} s)"
                )));
            }
            let end =
                t0 + shape.rise_time + shape.hold_time + shape.fall_time + settings.settle_time;
            let mut cfg = *sim;
            cfg.steps = ((end / sim.dt).ceil() as usize).clamp(1, sim.steps);
            cfg.log_stride = cfg.steps;
            cfgs.push(cfg);
        }
        Ok(Search {
            scenario,
            settings,
            shape,
            onsets,
            cfgs,
        })
    }

    fn wind(&self, onset: f64, az: f64, el: f64, peak: f64) -> Wind {
        Wind::Gust(Gust {
            onset,
            peak,
            direction: direction(az, el),
            ..self.shape
        })
    }

    fn accumulator(&self, k: usize) -> Accumulator {
        let cfg = &self.cfgs[k];
        let t0 = self.onsets[k];
        let end = cfg.steps as f64 * cfg.dt;
        Accumulator::new(
            &self.scenario.cost_weights(),
            &self.scenario.model().hover_input(),
            Some((0.5 * t0, t0, end)),
        )
    }

    fn fleet<'b>(&'b self, design: &'b Design, k: usize) -> Fleet<'b> {
        Fleet {
            model: self.scenario.model(),
            aero: self.scenario.aero(),
            controller: design.controller.as_ref(),
            reference: self.scenario.reference(),
            cfg: &self.cfgs[k],
        }
    }

    /// Whether an outcome is defeated.
    pub fn defeated(&self, o: &Outcome) -> bool {
        !o.status.is_ok()
            || o.metrics
                .max_position_deviation_during_gust
                .is_some_and(|d| d > self.settings.deviation_bound)
    }

    /// One flight in the scalar engine: whether `design` is defeated by the gust of `peak`
    /// from `(azimuth, elevation)` at the `k`-th onset.
    pub fn single(&self, design: &Design, k: usize, az: f64, el: f64, peak: f64) -> bool {
        let wind = self.wind(self.onsets[k], az, el, peak);
        let o = self.fleet(design, k).fly_one(Flight {
            wind: &wind,
            x0: *self.scenario.x0(),
            acc: self.accumulator(k),
        });
        self.defeated(&o)
    }

    /// Many flights in the batched engine: `(onset index, azimuth, elevation, peak)` each.
    pub fn many(
        &self,
        design: &Design,
        queries: &[(usize, f64, f64, f64)],
        done: &(dyn Fn(u64) + Sync),
    ) -> Vec<bool> {
        let mut out = vec![false; queries.len()];
        for k in 0..self.onsets.len() {
            let idx: Vec<usize> = (0..queries.len()).filter(|&i| queries[i].0 == k).collect();
            if idx.is_empty() {
                continue;
            }
            let winds: Vec<Wind> = idx
                .iter()
                .map(|&i| {
                    let (_, az, el, p) = queries[i];
                    self.wind(self.onsets[k], az, el, p)
                })
                .collect();
            let flights = winds
                .iter()
                .map(|w| Flight {
                    wind: w,
                    x0: *self.scenario.x0(),
                    acc: self.accumulator(k),
                })
                .collect();
            let o = self.fleet(design, k).fly(flights, done);
            for (&i, o) in idx.iter().zip(&o) {
                out[i] = self.defeated(o);
            }
        }
        out
    }

    /// The boundary of one direction over the onsets: `(peak, bracket, onset index)` from the
    /// per-onset brackets.
    fn smallest(brackets: &[Option<[f64; 2]>]) -> (Option<[f64; 2]>, usize) {
        let mut best: (Option<[f64; 2]>, usize) = (None, 0);
        for (k, b) in brackets.iter().enumerate() {
            if let Some(b) = b
                && best.0.is_none_or(|c| b[0] + b[1] < c[0] + c[1])
            {
                best = (Some(*b), k);
            }
        }
        best
    }

    /// The boundary points of `directions` for `design` (`nominal`: the no-gust flight per
    /// onset is defeated).
    fn boundary(
        &self,
        design: &Design,
        directions: &[(f64, f64)],
        nominal: &[bool],
        refined: bool,
        done: &(dyn Fn(u64) + Sync),
    ) -> Vec<BoundaryPoint> {
        let n_on = self.onsets.len();
        let searches: Vec<(usize, usize)> = (0..directions.len())
            .flat_map(|d| (0..n_on).map(move |k| (d, k)))
            .collect();
        let s = self.settings;
        let mut out: Vec<Option<[f64; 2]>> = vec![None; searches.len()];
        // Searches whose onset's nominal flight is defeated are [0, 0] without flying.
        let live: Vec<usize> = (0..searches.len())
            .filter(|&i| !nominal[searches[i].1])
            .collect();
        for (i, (_, k)) in searches.iter().enumerate() {
            if nominal[*k] {
                out[i] = Some([0.0, 0.0]);
            }
        }
        let b = bisect(
            live.len(),
            s.max_peak,
            s.relative_tolerance,
            Some(false),
            &mut |q: &[(usize, f64)]| {
                let qs: Vec<(usize, f64, f64, f64)> = q
                    .iter()
                    .map(|&(j, p)| {
                        let (d, k) = searches[live[j]];
                        (k, directions[d].0, directions[d].1, p)
                    })
                    .collect();
                self.many(design, &qs, done)
            },
        );
        for (j, b) in live.iter().zip(b) {
            out[*j] = b;
        }
        directions
            .iter()
            .enumerate()
            .map(|(d, &(az, el))| {
                let (bracket, k) = Self::smallest(&out[d * n_on..(d + 1) * n_on]);
                BoundaryPoint {
                    azimuth_deg: az,
                    elevation_deg: el,
                    peak: bracket.map(|[lo, hi]| 0.5 * (lo + hi)),
                    bracket,
                    onset: self.onsets[k],
                    refined,
                    recheck: None,
                }
            })
            .collect()
    }

    /// The pairs of neighbouring azimuths (per elevation, around the circle) whose boundaries
    /// disagree by more than `refine_ratio`: the directions between them.
    fn to_refine(&self, points: &[BoundaryPoint]) -> Vec<(f64, f64)> {
        let mut by_el: BTreeMap<i64, Vec<&BoundaryPoint>> = BTreeMap::new();
        for p in points {
            by_el
                .entry((p.elevation_deg * 1e6).round() as i64)
                .or_default()
                .push(p);
        }
        let mut new = Vec::new();
        for ps in by_el.values_mut() {
            ps.sort_by(|a, b| a.azimuth_deg.total_cmp(&b.azimuth_deg));
            let n = ps.len();
            if n < 2 || ps[0].elevation_deg.abs() >= 90.0 {
                continue;
            }
            let pairs = if n >= 3 { n } else { n - 1 };
            for i in 0..pairs {
                let (a, b) = (ps[i], ps[(i + 1) % n]);
                let mut gap = b.azimuth_deg - a.azimuth_deg;
                if gap <= 0.0 {
                    gap += 360.0;
                }
                if !(2.0 * MIN_GAP_DEG..=180.0).contains(&gap) {
                    continue;
                }
                let differ = match (a.peak, b.peak) {
                    (Some(x), Some(y)) => (x - y).abs() > self.settings.refine_ratio * x.min(y),
                    (None, None) => false,
                    _ => true,
                };
                if differ {
                    new.push(((a.azimuth_deg + 0.5 * gap) % 360.0, a.elevation_deg));
                }
            }
        }
        new
    }
}

/// Runs the analysis on every controller of `scenario`, calling `progress(done, planned)` as
/// flights end (the plan grows with the refinement; [`super::no_progress`] for none).
pub fn analyze(
    scenario: &Scenario,
    progress: &(dyn Fn(u64, u64) + Sync),
) -> Result<Report, AnalyzeError> {
    let search = Search::new(scenario)?;
    let s = search.settings;
    let grid: Vec<(f64, f64)> = s
        .elevations_deg
        .iter()
        .flat_map(|&e| s.azimuths_deg.iter().map(move |&a| (a, e)))
        .collect();
    let n_on = search.onsets.len() as u64;
    let steps = (1.0 / s.relative_tolerance).log2().ceil() as u64 + 2;
    let designs = scenario.designs();
    let planned = AtomicU64::new(
        (grid.len() as u64 * n_on * (steps + 1) + 2 * grid.len() as u64 + n_on)
            * designs.len() as u64,
    );
    let done = AtomicU64::new(0);
    let tick = |n: u64| {
        let d = done.fetch_add(n, Ordering::Relaxed) + n;
        progress(d, planned.load(Ordering::Relaxed).max(d));
    };
    let mut controllers = BTreeMap::new();
    let mut order = Vec::new();
    for design in designs {
        let before = done.load(Ordering::Relaxed);
        let nominal: Vec<bool> = (0..search.onsets.len())
            .map(|k| search.single(design, k, 0.0, 0.0, 0.0))
            .collect();
        tick(n_on);
        let mut points = search.boundary(design, &grid, &nominal, false, &tick);
        for _ in 0..s.refine_levels {
            let new = search.to_refine(&points);
            if new.is_empty() {
                break;
            }
            planned.fetch_add(
                new.len() as u64 * (n_on * (steps + 1) + 2),
                Ordering::Relaxed,
            );
            points.extend(search.boundary(design, &new, &nominal, true, &tick));
        }
        points.sort_by(|a, b| {
            a.elevation_deg
                .total_cmp(&b.elevation_deg)
                .then(a.azimuth_deg.total_cmp(&b.azimuth_deg))
        });
        let k_of = |t: f64| search.onsets.iter().position(|&o| o == t).unwrap_or(0);
        points.par_iter_mut().for_each(|p| {
            if let Some(peak) = p.peak.filter(|&x| x > 0.0) {
                let k = k_of(p.onset);
                let (pi, po) = ((1.0 - RECHECK) * peak, (1.0 + RECHECK) * peak);
                let di = search.single(design, k, p.azimuth_deg, p.elevation_deg, pi);
                let dout = search.single(design, k, p.azimuth_deg, p.elevation_deg, po);
                tick(2);
                p.recheck = Some(Recheck {
                    inside_peak: pi,
                    inside_defeated: di,
                    outside_peak: po,
                    outside_defeated: dout,
                    agrees: !di && dout,
                });
            }
        });
        let disagree = points
            .iter()
            .filter(|p| p.recheck.is_some_and(|r| !r.agrees))
            .count() as u64;
        order.push(design.label.clone());
        controllers.insert(
            design.label.clone(),
            ControllerGust {
                kind: design.config.kind().name().to_string(),
                nominal_defeated: nominal.iter().any(|&d| d),
                boundary: points,
                recheck_disagreements: disagree,
                flights: done.load(Ordering::Relaxed) - before,
            },
        );
    }
    Ok(Report {
        criterion: Criterion {
            defeated_when: format!(
                "the flight does not end ok (lost, crashed, diverged, singularity, law-failed), \
                 or its largest distance from the reference from the gust onset to the end of \
                 the flight ({} s after the gust) passes {} m",
                s.settle_time, s.deviation_bound
            ),
            deviation_bound: s.deviation_bound,
            max_peak: s.max_peak,
            relative_tolerance: s.relative_tolerance,
            shape_s: [
                search.shape.rise_time,
                search.shape.hold_time,
                search.shape.fall_time,
            ],
            onsets: search.onsets.clone(),
            settle_time: s.settle_time,
        },
        controllers,
        order,
    })
}

impl Report {
    /// The JSON written to [`FILE`].
    /// The file's layout: one object per controller label, in the scenario's order, each with
    /// its results and the `criterion` it was judged by.
    pub fn to_json(&self) -> serde_json::Result<String> {
        #[derive(serde::Serialize)]
        struct Shared<'a> {
            criterion: &'a Criterion,
        }
        super::by_label_json(
            &self.order,
            &self.controllers,
            &Shared {
                criterion: &self.criterion,
            },
        )
    }

    /// The report page's section for this analysis.
    pub fn html_section(&self) -> String {
        super::page::worst_gust_section(self)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bisection_finds_thresholds() {
        let thresholds = [3.3, 0.0, 50.0, 12.0];
        let mut calls = 0;
        let b = bisect(4, 40.0, 1e-3, None, &mut |q| {
            calls += 1;
            q.iter().map(|&(i, v)| v >= thresholds[i]).collect()
        });
        assert_eq!(b[1], Some([0.0, 0.0]));
        assert_eq!(b[2], None);
        for i in [0, 3] {
            let [lo, hi] = b[i].unwrap();
            assert!(lo < thresholds[i] && thresholds[i] <= hi, "{i}: {lo} {hi}");
            assert!(hi - lo <= 1e-3 * hi);
        }
        assert!(calls < 20, "{calls}");
    }

    #[test]
    fn directions_are_unit_and_oriented() {
        assert!((direction(90.0, 0.0) - Vector3::y()).norm() < 1e-15);
        assert!((direction(123.0, 90.0) - Vector3::z()).norm() < 1e-15);
        assert!((direction(200.0, -30.0).norm() - 1.0).abs() < 1e-15);
    }
}
