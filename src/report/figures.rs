//! The figures a reader expects of a run, built from its columns ([`Table`]): position (3D
//! beside the x-y top view and altitude), attitude, inputs, wind, position error, the
//! Lyapunov function, rotor speeds and saturation. Several runs are overlaid (colour per
//! run, the second and later dashed). `quadctl report` and `quadctl reproduce` both draw
//! with these.

use super::data::Table;
use super::plots::{
    Content, Figure, Marker3, MinSpan, PALETTE, Panel, Path3, Position, REFERENCE, Series, Shape,
};

/// A run to draw: its legend label, its columns and its hover thrust `m g` (N), when known,
/// for the thrust deviation `u − m g`.
#[derive(Debug, Clone)]
pub struct Run {
    /// Legend label.
    pub label: String,
    /// The logged columns.
    pub table: Table,
    /// `m g` (N), if known.
    pub hover_thrust: Option<f64>,
}

const T: &str = "time (s)";

/// The colour of the `i`-th run.
pub fn color(i: usize) -> plotters::style::RGBColor {
    PALETTE[i % PALETTE.len()]
}

fn trace(label: &str, i: usize, points: Vec<(f64, f64)>) -> Series {
    Series {
        label: label.to_string(),
        color: color(i),
        dashed: i > 0,
        markers: false,
        points,
    }
}

fn reference(label: &str, points: Vec<(f64, f64)>) -> Series {
    Series {
        label: label.to_string(),
        color: REFERENCE,
        dashed: true,
        markers: false,
        points,
    }
}

fn fig(name: &str, title: &str, content: Content) -> Figure {
    Figure {
        name: name.to_string(),
        title: title.to_string(),
        content,
    }
}

/// The distinct successive reference positions (set-points), at most `max`.
pub fn set_points(t: &Table, max: usize) -> Vec<(f64, f64, f64)> {
    let mut out: Vec<(f64, f64, f64)> = Vec::new();
    for p in t.positions(true) {
        if !(p.0.is_finite() && p.1.is_finite() && p.2.is_finite()) {
            continue;
        }
        if out
            .iter()
            .all(|q| (q.0 - p.0).abs() + (q.1 - p.1).abs() + (q.2 - p.2).abs() > 1e-9)
        {
            out.push(p);
            if out.len() >= max {
                break;
            }
        }
    }
    out
}

/// Rows of pixels of a side panel's plot area (an estimate used to decide whether a
/// difference is visible).
const SIDE_PLOT_ROWS: f64 = 110.0;

/// The position figure: the 3D path of every run with the reference dashed grey, start
/// (circle), end (triangle) and set-point (cross) markers, beside the x-y top view and the
/// altitude against time (start drawn as a ring, so an end at the same place shows). With `lateral`, it adds y(t) of every run and, when the runs'
/// y differ by less than a pixel of that panel, the difference from the first run as its
/// own panel.
pub fn position(name: &str, title: &str, runs: &[&Run], lateral: bool) -> Figure {
    let mut paths = Vec::new();
    let mut markers = Vec::new();
    let mut top = Vec::new();
    let mut alt = Vec::new();
    let mut lat = Vec::new();
    if let Some(first) = runs.first() {
        let r = first.table.positions(true);
        if r.iter().any(|p| p.0.is_finite()) && set_points(&first.table, 2).len() > 1 {
            paths.push(Path3 {
                label: "reference".into(),
                color: REFERENCE,
                dashed: true,
                points: r.clone(),
            });
            top.push(reference("", r.iter().map(|p| (p.0, p.1)).collect()));
        }
        alt.push(reference("z_ref", first.table.series("z_ref")));
        lat.push(reference("y_ref", first.table.series("y_ref")));
        for p in set_points(&first.table, 20) {
            markers.push(Marker3 {
                label: "set-point".into(),
                color: REFERENCE,
                shape: Shape::Cross,
                point: p,
            });
        }
    }
    for (i, run) in runs.iter().enumerate() {
        let p = run.table.positions(false);
        paths.push(Path3 {
            label: run.label.clone(),
            color: color(i),
            dashed: i > 0,
            points: p.clone(),
        });
        if let (Some(s), Some(e)) = (p.first(), p.last()) {
            markers.push(Marker3 {
                label: "start".into(),
                color: color(i),
                shape: Shape::Circle,
                point: *s,
            });
            markers.push(Marker3 {
                label: "end".into(),
                color: color(i),
                shape: Shape::Triangle,
                point: *e,
            });
        }
        // No legend in the top view: the 3D plot's legend names the same colours.
        top.push(trace("", i, p.iter().map(|q| (q.0, q.1)).collect()));
        alt.push(trace(&run.label, i, run.table.series("z")));
        lat.push(trace(&run.label, i, run.table.series("y")));
    }
    let mut top_view = Panel::new("top view", "x (m)", "y (m)", top);
    top_view.equal_aspect = true;
    let mut side = vec![top_view, Panel::new("altitude", T, "z (m)", alt)];
    if lateral && !runs.is_empty() {
        let ys: Vec<f64> = lat
            .iter()
            .flat_map(|s| s.points.iter().map(|p| p.1))
            .collect();
        let span = span(&ys);
        side.push(Panel::new("lateral position", T, "y (m)", lat));
        // The difference from the first run, where it is below a pixel of the y(t) panel.
        let y0 = runs[0].table.col("y").unwrap_or(&[]);
        let mut diffs = Vec::new();
        let mut largest = 0.0f64;
        for (i, run) in runs.iter().enumerate().skip(1) {
            let (Some(t), Some(y)) = (run.table.col("t"), run.table.col("y")) else {
                continue;
            };
            let d: Vec<(f64, f64)> = t
                .iter()
                .zip(y.iter().zip(y0))
                .map(|(&t, (a, b))| (t, a - b))
                .collect();
            largest = d.iter().fold(largest, |m, p| m.max(p.1.abs()));
            diffs.push(trace(&format!("{} − {}", run.label, runs[0].label), i, d));
        }
        if !diffs.is_empty() && largest < span / SIDE_PLOT_ROWS {
            side.push(Panel::new(
                "lateral difference (below a pixel above)",
                T,
                "Δy (m)",
                diffs,
            ));
        }
    }
    fig(
        name,
        title,
        Content::Position(Position {
            paths,
            markers,
            side,
        }),
    )
}

fn span(v: &[f64]) -> f64 {
    let (lo, hi) = v
        .iter()
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), &v| {
            (l.min(v), h.max(v))
        });
    if hi > lo { 1.12 * (hi - lo) } else { 0.0 }
}

/// Attitude (deg). One run: one panel with roll, pitch and yaw, yaw drawn last (on top, in
/// black: the claims are about it). Several runs: a panel per angle, yaw first.
pub fn attitude(name: &str, title: &str, runs: &[&Run]) -> Figure {
    let deg = |r: &Run, c: &str| r.table.map(c, f64::to_degrees);
    let panels = if let [r] = runs {
        vec![Panel::new(
            "",
            T,
            "angle (deg)",
            vec![
                Series::line("φ (roll)", PALETTE[2], deg(r, "phi")),
                Series::line("θ (pitch)", PALETTE[1], deg(r, "theta")),
                Series::line("ψ (yaw)", super::plots::EMPHASIS, deg(r, "psi")),
            ],
        )]
    } else {
        [
            ("psi", "ψ (yaw)"),
            ("theta", "θ (pitch)"),
            ("phi", "φ (roll)"),
        ]
        .iter()
        .map(|(c, n)| {
            Panel::new(
                n,
                T,
                &format!("{} (deg)", &n[..n.find(' ').unwrap_or(n.len())]),
                runs.iter()
                    .enumerate()
                    .map(|(i, r)| trace(&r.label, i, deg(r, c)))
                    .collect(),
            )
        })
        .collect()
    };
    fig(name, title, Content::Panels(panels))
}

fn thrust(r: &Run) -> (Vec<(f64, f64)>, &'static str) {
    match r.hover_thrust {
        Some(h) => (r.table.map("u", |u| u - h), "u − m g (N)"),
        None => (r.table.series("u"), "u (N)"),
    }
}

/// Inputs: thrust deviation `u − m g` (N) (the thrust `u` when `m g` is unknown) and the
/// generalized torques (N m). One run: the thrust panel and one torque panel with `τ_ψ`
/// drawn last (black). Several runs: one panel per input.
pub fn inputs(name: &str, title: &str, runs: &[&Run]) -> Figure {
    let panels = if let [r] = runs {
        let (u, label) = thrust(r);
        vec![
            Panel::new("thrust", T, label, vec![Series::line("", PALETTE[0], u)]),
            Panel::new(
                "generalized torques",
                T,
                "torque (N m)",
                vec![
                    Series::line("τ_φ", PALETTE[2], r.table.series("tau_phi")),
                    Series::line("τ_θ", PALETTE[1], r.table.series("tau_theta")),
                    Series::line("τ_ψ", super::plots::EMPHASIS, r.table.series("tau_psi")),
                ],
            ),
        ]
    } else {
        let label = if runs.iter().all(|r| r.hover_thrust.is_some()) {
            "u − m g (N)"
        } else {
            "u (N)"
        };
        let mut v = vec![Panel::new(
            "thrust",
            T,
            label,
            runs.iter()
                .enumerate()
                .map(|(i, r)| {
                    let u = if label == "u (N)" {
                        r.table.series("u")
                    } else {
                        thrust(r).0
                    };
                    trace(&r.label, i, u)
                })
                .collect(),
        )];
        for (c, n) in [("tau_psi", "τ_ψ"), ("tau_theta", "τ_θ"), ("tau_phi", "τ_φ")] {
            v.push(Panel::new(
                n,
                T,
                &format!("{n} (N m)"),
                runs.iter()
                    .enumerate()
                    .map(|(i, r)| trace(&r.label, i, r.table.series(c)))
                    .collect(),
            ));
        }
        v
    };
    fig(name, title, Content::Panels(panels))
}

/// The air velocity (m/s), per component that is not zero throughout; the wind of the first
/// run when every run flew the same wind, else one panel per component with every run.
pub fn wind(name: &str, title: &str, runs: &[&Run]) -> Figure {
    let comps = [("wind_x", "x"), ("wind_y", "y"), ("wind_z", "z")];
    let nonzero = |r: &Run, c: &str| {
        r.table
            .col(c)
            .is_some_and(|v| v.iter().any(|w| w.is_finite() && *w != 0.0))
    };
    let same = runs.windows(2).all(|w| {
        comps
            .iter()
            .all(|(c, _)| w[0].table.col(c) == w[1].table.col(c))
    });
    let panels = if same || runs.len() < 2 {
        let series: Vec<Series> = runs
            .first()
            .map(|r| {
                comps
                    .iter()
                    .enumerate()
                    .filter(|(_, (c, _))| nonzero(r, c))
                    .map(|(i, (c, n))| {
                        Series::line(&format!("wind {n}"), PALETTE[i], r.table.series(c))
                    })
                    .collect()
            })
            .unwrap_or_default();
        let series = if series.is_empty() {
            runs.first()
                .map(|r| {
                    vec![Series::line(
                        "wind (zero)",
                        PALETTE[0],
                        r.table.series("wind_x"),
                    )]
                })
                .unwrap_or_default()
        } else {
            series
        };
        vec![Panel::new("", T, "wind speed (m/s)", series)]
    } else {
        comps
            .iter()
            .filter(|(c, _)| runs.iter().any(|r| nonzero(r, c)))
            .map(|(c, n)| {
                Panel::new(
                    &format!("wind {n}"),
                    T,
                    "wind speed (m/s)",
                    runs.iter()
                        .enumerate()
                        .map(|(i, r)| trace(&r.label, i, r.table.series(c)))
                        .collect(),
                )
            })
            .collect()
    };
    fig(name, title, Content::Panels(panels))
}

/// `|p − p_ref|` (m) against time for every run.
pub fn position_error(name: &str, title: &str, runs: &[&Run]) -> Figure {
    fig(
        name,
        title,
        Content::Panels(vec![Panel::new(
            "",
            T,
            "|p − p_ref| (m)",
            runs.iter()
                .enumerate()
                .map(|(i, r)| trace(&r.label, i, r.table.position_error()))
                .collect(),
        )]),
    )
}

/// The Lyapunov function `V` of the runs whose `lyapunov` column is not all NaN; `None`
/// when no run has one.
pub fn lyapunov(name: &str, title: &str, runs: &[&Run]) -> Option<Figure> {
    let series: Vec<Series> = runs
        .iter()
        .enumerate()
        .filter(|(_, r)| r.table.has_data("lyapunov"))
        .map(|(i, r)| trace(&r.label, i, r.table.series("lyapunov")))
        .collect();
    if series.is_empty() {
        return None;
    }
    Some(fig(
        name,
        title,
        Content::Panels(vec![Panel::new("", T, "V (controller units)", series)]),
    ))
}

/// The names of the rotor speed columns.
pub const ROTOR_COLUMNS: [&str; 4] = [
    "rotor_speed_1",
    "rotor_speed_2",
    "rotor_speed_3",
    "rotor_speed_4",
];

/// Rotor speeds (rad/s) and, where the column exists, the `saturated` flag, of the runs that
/// logged them; `None` when none did.
pub fn rotors(name: &str, title: &str, runs: &[&Run]) -> Option<Figure> {
    let with: Vec<(usize, &&Run)> = runs
        .iter()
        .enumerate()
        .filter(|(_, r)| ROTOR_COLUMNS.iter().any(|c| r.table.has_data(c)))
        .collect();
    let sat: Vec<(usize, &&Run)> = runs
        .iter()
        .enumerate()
        .filter(|(_, r)| r.table.has_data("saturated"))
        .collect();
    if with.is_empty() && sat.is_empty() {
        return None;
    }
    let mut panels = Vec::new();
    if let [(_, r)] = with.as_slice() {
        panels.push(Panel::new(
            "rotor speeds",
            T,
            "rotor speed (rad/s)",
            ROTOR_COLUMNS
                .iter()
                .enumerate()
                .map(|(k, c)| {
                    Series::line(&format!("rotor {}", k + 1), PALETTE[k], r.table.series(c))
                })
                .collect(),
        ));
    } else {
        for (k, c) in ROTOR_COLUMNS.iter().enumerate() {
            if with.iter().any(|(_, r)| r.table.has_data(c)) {
                panels.push(Panel::new(
                    &format!("rotor {}", k + 1),
                    T,
                    "rotor speed (rad/s)",
                    with.iter()
                        .map(|(i, r)| trace(&r.label, *i, r.table.series(c)))
                        .collect(),
                ));
            }
        }
    }
    if !sat.is_empty() {
        let mut p = Panel::new(
            "saturation",
            T,
            "saturated (1 = at a limit)",
            sat.iter()
                .map(|(i, r)| trace(&r.label, *i, r.table.series("saturated")))
                .collect(),
        );
        p.min_span = Some(MinSpan {
            relative: 0.0,
            absolute: 1.0,
        });
        panels.push(p);
    }
    Some(fig(name, title, Content::Panels(panels)))
}
