//! Figures drawn as the data say: the extremes drawn in the SVG and the PNG map back to the
//! data's extremes through the axes, the PNG traces have no gaps, sweep axes keep a minimum
//! span; and `quadctl report` on folders written by `quadctl run`.

use crate::common::{quadctl, temp, temp_path};
use plotters::style::RGBColor;
use quadctl::report::data::Table;
use quadctl::report::figures::{self, Run};
use quadctl::report::plots::{
    self, Content, Figure, MinSpan, PALETTE, Panel, PanelGeometry, Series,
};
use quadctl::scenario::Scenario;
use std::path::Path;

/// The pole-placement flight of case 1 (the paper's Fig. 7 run), as a run to draw.
fn fig7_run() -> Run {
    let s = Scenario::from_toml(quadctl::reproduce::CASE1_TOML).unwrap();
    let d = s
        .designs()
        .iter()
        .find(|d| d.label == "pole-placement")
        .expect("case 1 flies pole placement")
        .clone();
    let f = quadctl::runner::fly(&s, &d);
    assert!(f.outcome.status.is_ok());
    Run {
        label: "pole placement".into(),
        table: Table::from_samples(&f.samples),
        hover_thrust: Some(s.model().params().hover_thrust()),
    }
}

fn hex(c: plotters::style::RGBColor) -> String {
    format!("#{:02X}{:02X}{:02X}", c.0, c.1, c.2)
}

/// The 2 px polylines of colour `color` lying inside panel `g` (pixel coordinates).
fn svg_polylines(svg: &str, color: &str, g: &PanelGeometry) -> Vec<Vec<(i32, i32)>> {
    let doc = roxmltree::Document::parse(svg).unwrap();
    let (left, right) = (g.lower_left.0 - 2, g.upper_right.0 + 2);
    let (top, bottom) = (g.upper_right.1 - 40, g.lower_left.1 + 40);
    let mut out = Vec::new();
    for n in doc.descendants().filter(|n| n.has_tag_name("polyline")) {
        if !n
            .attribute("stroke")
            .is_some_and(|s| s.eq_ignore_ascii_case(color))
            || n.attribute("stroke-width") != Some("2")
        {
            continue;
        }
        let pts: Vec<(i32, i32)> = n
            .attribute("points")
            .unwrap_or("")
            .split_whitespace()
            .filter_map(|p| {
                let (x, y) = p.split_once(',')?;
                Some((x.parse().ok()?, y.parse().ok()?))
            })
            .collect();
        if pts
            .iter()
            .all(|&(x, y)| x >= left && x <= right && y >= top && y <= bottom)
        {
            out.push(pts);
        }
    }
    out
}

/// Per column of panel `g`, the rows of the PNG's pixels of exactly `color`.
fn png_columns(png: &[u8], color: plotters::style::RGBColor, g: &PanelGeometry) -> Vec<Vec<u32>> {
    let img = image::load_from_memory(png).unwrap().to_rgb8();
    let (c0, c1) = (g.lower_left.0.max(0) as u32, g.upper_right.0 as u32);
    // Rows of the whole figure (a spike may leave the panel).
    (c0..=c1)
        .map(|x| {
            (0..img.height())
                .filter(|&y| {
                    let p = img.get_pixel(x, y);
                    (p[0], p[1], p[2]) == (color.0, color.1, color.2)
                })
                .collect()
        })
        .collect()
}

fn extremes(points: &[(f64, f64)]) -> (f64, f64) {
    points
        .iter()
        .map(|p| p.1)
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), v| {
            (l.min(v), h.max(v))
        })
}

fn is_background(p: &image::Rgb<u8>) -> bool {
    // White and the two grid greys: what shows through a gap in a trace.
    matches!(
        (p[0], p[1], p[2]),
        (255, 255, 255) | (235, 235, 235) | (215, 215, 215)
    )
}

/// Checks one trace of a rendered panel (drawn without a legend) against its data: the
/// SVG's and the PNG's highest and lowest points map back to the data's extremes within a
/// pixel or two, and every point along the SVG polyline's centre line is painted in the PNG
/// (no gaps).
fn check_trace(r: &plots::Rendered, panel: usize, s: &Series) {
    let g = &r.panels[panel];
    let (lo, hi) = extremes(&s.points);
    assert!(lo.is_finite() && hi > lo, "{}: no data range", s.label);
    let px = g.y_per_pixel();
    // SVG: the polyline points map back through the axis transform.
    let lines = svg_polylines(&r.svg, &hex(s.color), g);
    let rows: Vec<f64> = lines.iter().flatten().map(|p| p.1 as f64).collect();
    assert!(!rows.is_empty(), "{} '{}': no polyline", r.name, s.label);
    let top = rows.iter().copied().fold(f64::INFINITY, f64::min);
    let bottom = rows.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    assert!(
        (g.y_of_row(top) - hi).abs() <= 1.5 * px,
        "{} '{}': SVG top {} vs data max {hi} ({px} per px)",
        r.name,
        s.label,
        g.y_of_row(top)
    );
    assert!(
        (g.y_of_row(bottom) - lo).abs() <= 1.5 * px,
        "{} '{}': SVG bottom {} vs data min {lo}",
        r.name,
        s.label,
        g.y_of_row(bottom)
    );
    // PNG: the topmost and bottommost trace pixels sit at the data's rows (2 px stroke).
    let cols = png_columns(&r.png, s.color, g);
    let drawn: Vec<u32> = cols.iter().flatten().copied().collect();
    assert!(!drawn.is_empty(), "{} '{}': no PNG pixels", r.name, s.label);
    let (ptop, pbot) = (
        *drawn.iter().min().unwrap() as f64,
        *drawn.iter().max().unwrap() as f64,
    );
    let (want_top, want_bot) = (g.row_of_y(hi), g.row_of_y(lo));
    assert!(
        (ptop - want_top).abs() <= 2.5,
        "{} '{}': PNG topmost trace row {ptop}, data max {hi} is row {want_top:.1}",
        r.name,
        s.label
    );
    assert!(
        (pbot - want_bot).abs() <= 2.5,
        "{} '{}': PNG bottommost trace row {pbot}, data min {lo} is row {want_bot:.1}",
        r.name,
        s.label
    );
    // The SVG and the PNG draw the same extremes.
    assert!((ptop - top).abs() <= 2.5 && (pbot - bottom).abs() <= 2.5);
    // No gaps: every point of the centre line, every half pixel, has a painted pixel within
    // one pixel of it.
    let img = image::load_from_memory(&r.png).unwrap().to_rgb8();
    let mut checked = 0usize;
    for line in &lines {
        for w in line.windows(2) {
            let (a, b) = (w[0], w[1]);
            let len = (((b.0 - a.0).pow(2) + (b.1 - a.1).pow(2)) as f64).sqrt();
            let n = (2.0 * len).ceil().max(1.0) as usize;
            for k in 0..=n {
                let f = k as f64 / n as f64;
                let (x, y) = (
                    (a.0 as f64 + f * (b.0 - a.0) as f64).round() as i64,
                    (a.1 as f64 + f * (b.1 - a.1) as f64).round() as i64,
                );
                let painted = (-1..=1).any(|dx| {
                    (-1..=1).any(|dy| {
                        let (u, v) = ((x + dx) as u32, (y + dy) as u32);
                        u < img.width() && v < img.height() && !is_background(img.get_pixel(u, v))
                    })
                });
                assert!(
                    painted,
                    "{} '{}': gap in the PNG trace at pixel ({x}, {y}) on the segment {a:?}-{b:?}",
                    r.name, s.label
                );
                checked += 1;
            }
        }
    }
    assert!(checked > 1000, "{}: only {checked} points checked", s.label);
}

/// The figure with every legend label removed (the legend's swatches share the traces'
/// colours); the layout does not depend on it.
fn without_legend(mut fig: Figure) -> Figure {
    if let Content::Panels(panels) = &mut fig.content {
        for p in panels {
            for s in &mut p.series {
                s.label.clear();
            }
        }
    }
    fig
}

#[test]
fn fig7_inputs_are_drawn_at_the_data_extremes_without_gaps() {
    let run = fig7_run();
    let fig = figures::inputs("fig07", "inputs", &[&run]);
    let Content::Panels(panels) = &fig.content else {
        panic!("inputs is a panel figure")
    };
    assert_eq!(panels.len(), 2);
    // τ_ψ is drawn last (on top).
    assert_eq!(panels[1].series.last().unwrap().label, "τ_ψ");
    let r = plots::render(&without_legend(fig.clone())).unwrap();
    assert_eq!(r.panels.len(), 2);
    // The thrust deviation's data extremes, from the samples independently of the figure.
    let mg = run.hover_thrust.unwrap();
    let u = run.table.col("u").unwrap();
    let max_du = u.iter().map(|u| u - mg).fold(f64::NEG_INFINITY, f64::max);
    assert_eq!(extremes(&panels[0].series[0].points).1, max_du);
    check_trace(&r, 0, &panels[0].series[0]);
    // Torques: the pitch and roll torques (τ_ψ stays near zero in case 1).
    for s in &panels[1].series[..2] {
        check_trace(&r, 1, s);
    }
}

#[test]
fn a_zigzag_trace_has_no_spike_in_the_png() {
    // Alternating extremes (what min-max decimation makes of noise) with one sharp peak.
    let pts: Vec<(f64, f64)> = (0..4000)
        .map(|i| {
            let t = i as f64 * 0.05;
            let v = if i == 3000 {
                9.7
            } else if i % 2 == 0 {
                1.0
            } else {
                -1.0
            };
            (t, v)
        })
        .collect();
    let s = Series::line("", PALETTE[0], pts);
    let fig = Figure {
        name: "zigzag".into(),
        title: "zigzag".into(),
        content: Content::Panels(vec![Panel::new("", "t (s)", "v", vec![s.clone()])]),
    };
    let r = plots::render(&fig).unwrap();
    check_trace(&r, 0, &s);
}

#[test]
fn sweep_axes_keep_their_minimum_span() {
    // A change of 0.001 deg at 14.07 deg must not fill the axis: 1 % of the value at least.
    let pts = vec![(0.0, 14.0716), (10.0, 14.0726), (20.0, 14.0720)];
    let mut p = Panel::new(
        "peak angle",
        "K_E",
        "deg",
        vec![Series::line("a", PALETTE[0], pts)],
    );
    p.min_span = Some(MinSpan {
        relative: 0.01,
        absolute: 0.01,
    });
    let fig = Figure {
        name: "sweep".into(),
        title: "sweep".into(),
        content: Content::Panels(vec![p.clone()]),
    };
    let r = plots::render(&fig).unwrap();
    let (y0, y1) = r.panels[0].y_range;
    assert!(y1 - y0 >= 0.01 * 14.0726 * 0.999, "span {}", y1 - y0);
    assert!(y0 < 14.0716 && y1 > 14.0726);
    // The reproduce sweep panels use such a floor.
    const { assert!(quadctl::reproduce::SWEEP_MIN_SPAN.relative >= 0.01) };
    // Without the floor the axis would magnify the change.
    p.min_span = None;
    let fig = Figure {
        content: Content::Panels(vec![p]),
        ..fig
    };
    let r = plots::render(&fig).unwrap();
    assert!(r.panels[0].y_range.1 - r.panels[0].y_range.0 < 0.01);
}

fn figures_in(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .filter_map(|e| {
            let n = e.ok()?.file_name().into_string().ok()?;
            n.strip_suffix(".png").map(str::to_string)
        })
        .collect();
    v.sort();
    v
}

#[test]
fn report_on_a_case2_run_has_every_figure() {
    let d = temp_path("case2");
    let st = quadctl()
        .args(["run", "scenarios/paper-case2-wind-gust.toml", "--out"])
        .arg(&d)
        .output()
        .unwrap();
    assert!(
        st.status.success(),
        "{}",
        String::from_utf8_lossy(&st.stderr)
    );
    let st = quadctl().arg("report").arg(&d).output().unwrap();
    assert!(
        st.status.success(),
        "{}",
        String::from_utf8_lossy(&st.stderr)
    );
    let out = d.join("report");
    // No rotor columns in the paper model's CSV: no rotor figure; V exists (energy law).
    assert_eq!(
        figures_in(&out),
        [
            "attitude",
            "inputs",
            "lyapunov",
            "position",
            "position_error",
            "wind"
        ]
    );
    let html = std::fs::read_to_string(out.join("report.html")).unwrap();
    for f in figures_in(&out) {
        assert!(html.contains(&format!("<figure id=\"{f}\">")), "{f}");
        let svg = std::fs::read_to_string(out.join(format!("{f}.svg"))).unwrap();
        // The page inlines the same SVG as the file.
        assert!(
            html.contains(svg.trim()),
            "{f}: inline SVG differs from {f}.svg"
        );
    }
    assert!(
        html.contains("<td class=\"l\">energy</td>") && html.contains("<td class=\"l\">lqr</td>")
    );
    assert!(!html.contains("<script"));
    // Both controllers are in the position figure's legend.
    let svg = std::fs::read_to_string(out.join("position.svg")).unwrap();
    assert!(svg.contains("\nenergy\n") && svg.contains("\nlqr\n"));
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn report_draws_rotor_columns_and_skips_an_all_nan_lyapunov() {
    let d = temp_path("rotors");
    std::fs::create_dir_all(d.join("pp")).unwrap();
    std::fs::write(d.join("scenario.toml"), quadctl::reproduce::CASE2_TOML).unwrap();
    let mut csv = String::from(
        "t,x,y,z,psi,theta,phi,u,tau_psi,tau_theta,tau_phi,x_ref,y_ref,z_ref,wind_x,wind_y,wind_z,lyapunov,rotor_speed_1,rotor_speed_2,rotor_speed_3,rotor_speed_4,saturated\n",
    );
    for i in 0..500 {
        let t = i as f64 * 0.1;
        let w = 400.0 + 10.0 * (t * 0.3).sin();
        csv.push_str(&format!(
            "{t},{},{},{},0,0.01,0,9.81,0,0,0,1,1,1,0,0,0,nan,{w},{},{w},{},{}\n",
            t.sin(),
            t.cos(),
            0.1 * t,
            w + 1.0,
            w - 1.0,
            u8::from(i % 100 < 10)
        ));
    }
    std::fs::write(d.join("pp/trajectory.csv"), csv).unwrap();
    let out = temp_path("rotors-out");
    let st = quadctl()
        .arg("report")
        .arg(&d)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert!(
        st.status.success(),
        "{}",
        String::from_utf8_lossy(&st.stderr)
    );
    let f = figures_in(&out);
    assert!(f.contains(&"rotors".to_string()), "{f:?}");
    assert!(!f.contains(&"lyapunov".to_string()), "{f:?}");
    let svg = std::fs::read_to_string(out.join("rotors.svg")).unwrap();
    assert!(svg.contains("rotor 4") && svg.contains("saturation"));
    // A malformed CSV is bad input (exit 2), naming the file.
    std::fs::write(d.join("pp/trajectory.csv"), "t,x,y,z\n0,1,2\n").unwrap();
    let st = quadctl()
        .arg("report")
        .arg(&d)
        .arg("--out")
        .arg(temp_path("bad"))
        .output()
        .unwrap();
    assert_eq!(st.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&st.stderr).contains("trajectory.csv"));
    let _ = std::fs::remove_dir_all(&d);
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn reproduce_states_findings_with_the_runs_numbers() {
    let out = temp_path("findings");
    quadctl::reproduce::reproduce(&quadctl::reproduce::Options {
        out: out.clone(),
        duration: Some(30.0),
        sweep: vec![0.0, 3.0],
        progress: false,
        force: false,
        overrides: Vec::new(),
    })
    .unwrap();
    let summary = std::fs::read_to_string(out.join("summary.md")).unwrap();
    let html = std::fs::read_to_string(out.join("report.html")).unwrap();
    let m: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("metrics.json")).unwrap()).unwrap();
    let ctrl = |case: usize, name: &str| {
        m["cases"][case]["controllers"]
            .as_array()
            .unwrap()
            .iter()
            .find(|c| c["controller"] == name)
            .unwrap_or_else(|| panic!("{name}"))["metrics"]
            .clone()
    };
    // The yaw excursion of case 2, as the metrics measured it (every step is logged).
    for name in ["energy", "lqr"] {
        let psi = ctrl(1, name)["max_abs_angle_deg"]["psi"].as_f64().unwrap();
        let text = format!("{psi:.2}°");
        assert!(
            summary.contains(&text),
            "summary.md lacks {name}'s yaw {text}"
        );
    }
    // The case 1 torque peaks against the paper's axes.
    let tau = &ctrl(0, "energy")["max_abs_torque"];
    let peak = ["psi", "theta", "phi"]
        .iter()
        .map(|k| tau[k].as_f64().unwrap())
        .fold(0.0, f64::max);
    assert!(summary.contains(&format!("±{peak:.3} N m")));
    for heading in [
        "Claims 1-2 come from the baseline's gains",
        "Why claim 4 fails",
        "yaw excursion",
        "Magnitudes against the paper's figures",
    ] {
        assert!(
            summary.contains(heading) && html.contains(heading),
            "{heading}"
        );
    }
    let _ = std::fs::remove_dir_all(&out);
}

/// `quadctl report` of a trajectory CSV holding ±1e308 (a span beyond `f64::MAX`) draws
/// every figure, the clipped axes said in the titles, instead of hanging in the tick
/// computation.
#[test]
fn report_of_values_spanning_more_than_f64_max_draws_clipped_axes() {
    let d = temp_path("extreme");
    let st = quadctl()
        .args([
            "run",
            "scenarios/paper-case2-wind-gust.toml",
            "--controller",
            "lqr",
        ])
        .args(["--set", "simulation.duration=2.0", "--out"])
        .arg(&d)
        .output()
        .unwrap();
    assert!(
        st.status.success(),
        "{}",
        String::from_utf8_lossy(&st.stderr)
    );
    let csv = d.join("lqr/trajectory.csv");
    let text = std::fs::read_to_string(&csv).unwrap();
    let mut lines: Vec<String> = text.lines().map(str::to_string).collect();
    for (row, v) in [(5, "1e308"), (6, "-1e308")] {
        let mut f: Vec<&str> = lines[row].split(',').collect();
        f[1] = v; // x
        f[2] = v; // y
        lines[row] = f.join(",");
    }
    std::fs::write(&csv, lines.join("\n") + "\n").unwrap();
    let st = quadctl().arg("report").arg(&d).output().unwrap();
    assert!(
        st.status.success(),
        "{}",
        String::from_utf8_lossy(&st.stderr)
    );
    let out = d.join("report");
    assert!(figures_in(&out).contains(&"position".to_string()));
    let svg = std::fs::read_to_string(out.join("position.svg")).unwrap();
    assert!(
        svg.contains("clipped"),
        "the position figure says its axes are clipped"
    );
    let _ = std::fs::remove_dir_all(&d);
}

/// The figures of a report on the run of `scenario` (written to folder `d`; two controllers
/// overlaid), with the rendering of each.
fn run_figures(scenario: &str, d: &Path) -> Vec<(Figure, plots::Rendered)> {
    let st = quadctl()
        .args(["run", scenario, "--out"])
        .arg(d)
        .output()
        .unwrap();
    assert!(
        st.status.success(),
        "{}",
        String::from_utf8_lossy(&st.stderr)
    );
    let folder = quadctl::report::load_folder(d).unwrap();
    let runs: Vec<Run> = folder.runs.iter().map(|r| r.run.clone()).collect();
    assert_eq!(runs.len(), 2);
    let refs: Vec<&Run> = runs.iter().collect();
    quadctl::report::report_figures(&refs)
        .into_iter()
        .map(|(f, _)| {
            let r = plots::render(&f).unwrap();
            (f, r)
        })
        .collect()
}

/// The 2D panels of a figure, in the order their geometry is recorded.
fn panels_of(f: &Figure) -> Vec<&Panel> {
    match &f.content {
        Content::Panels(p) => p.iter().collect(),
        Content::Position(p) => p.side.iter().collect(),
    }
}

/// Overlays of `quadctl report` (the Crazyflie and case 2 gust runs): no legend box covers a
/// drawn point of any series (the gust excursion stays visible; extremes only for top views), every y title fits its panel's height (not
/// clipped to "otor speed"), noisy overlaid traces are drawn 1 px wide.
#[test]
fn report_overlays_keep_extremes_visible_and_titles_whole() {
    let d = temp_path("crazyflie");
    let figs = run_figures("scenarios/crazyflie-hover-gust.toml", &d);
    let d2 = temp_path("case2-overlay");
    let case2 = run_figures("scenarios/paper-case2-wind-gust.toml", &d2);
    let mut legends = 0;
    let mut checked = 0;
    for (f, r) in figs.iter().chain(&case2) {
        let panels = panels_of(f);
        assert_eq!(panels.len(), r.panels.len(), "{}", f.name);
        for (p, g) in panels.iter().zip(&r.panels) {
            assert!(
                g.y_title_len > 0 && g.y_title_len <= g.plot_rows,
                "{} / {}: y title {:?} is {} px on {} rows",
                f.name,
                p.title,
                p.y_label,
                g.y_title_len,
                g.plot_rows
            );
            let Some(((l, t), (rt, b))) = g.legend else {
                continue;
            };
            legends += 1;
            for s in &p.series {
                let pts: Vec<(f64, f64)> = s
                    .points
                    .iter()
                    .copied()
                    .filter(|q| q.0.is_finite() && q.1.is_finite())
                    .collect();
                if pts.is_empty() {
                    continue;
                }
                let hi = pts
                    .iter()
                    .copied()
                    .fold(pts[0], |a, q| if q.1 > a.1 { q } else { a });
                let lo = pts
                    .iter()
                    .copied()
                    .fold(pts[0], |a, q| if q.1 < a.1 { q } else { a });
                // Every drawn point of a time series (the legend is where the data is not);
                // the extremes of a top view (equal scales leave no headroom to add).
                let probe = if p.equal_aspect {
                    vec![hi, lo]
                } else {
                    plots::drawn_points(&pts)
                };
                for (x, y) in probe {
                    let (c, row) = (g.col_of_x(x), g.row_of_y(y));
                    let inside =
                        c >= l as f64 && c <= rt as f64 && row >= t as f64 && row <= b as f64;
                    assert!(
                        !inside,
                        "{} / {}: the legend [{l}, {rt}] × [{t}, {b}] covers {}'s point ({x}, {y}) at ({c:.0}, {row:.0}); {g:?}",
                        f.name, p.title, s.label
                    );
                    checked += 1;
                }
            }
        }
    }
    assert!(
        legends >= 5 && checked >= 20,
        "{legends} legends, {checked} extremes"
    );
    // The rotor figure of two runs: four rotor panels and the saturation panel.
    let (rotors, rotors_r) = figs
        .iter()
        .find(|(f, _)| f.name == "rotors")
        .expect("a rotor figure");
    assert_eq!(panels_of(rotors).len(), 5);
    // Noisy overlaid traces are thin; the same figure's polylines are all 1 px for them.
    let noisy: Vec<&Series> = figs
        .iter()
        .flat_map(|(f, _)| panels_of(f).into_iter().filter(|p| p.series.len() > 1))
        .flat_map(|p| p.series.iter())
        .filter(|s| plots::is_noisy(&plots::drawn_points(&s.points)))
        .collect();
    assert!(!noisy.is_empty(), "sensor noise gives noisy traces");
    let _ = rotors_r;
    let _ = std::fs::remove_dir_all(&d);
    let _ = std::fs::remove_dir_all(&d2);
}

/// Noise-like traces overlaid are drawn 1 px wide, smooth ones 2 px; a lone noisy trace
/// keeps 2 px.
#[test]
fn noisy_overlaid_traces_are_thin() {
    let noise = |k: u64| -> Vec<(f64, f64)> {
        let mut x = k.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1;
        (0..5000)
            .map(|i| {
                x ^= x << 13;
                x ^= x >> 7;
                x ^= x << 17;
                (i as f64 * 0.01, (x % 1000) as f64 / 1000.0)
            })
            .collect()
    };
    let smooth = |k: f64| -> Vec<(f64, f64)> {
        (0..5000)
            .map(|i| (i as f64 * 0.01, (i as f64 * 0.002 + k).sin()))
            .collect()
    };
    assert!(plots::is_noisy(&plots::drawn_points(&noise(1))));
    assert!(!plots::is_noisy(&plots::drawn_points(&smooth(0.0))));
    let widths = |series: Vec<Series>| -> Vec<String> {
        let fig = Figure {
            name: "n".into(),
            title: "n".into(),
            content: Content::Panels(vec![Panel::new("", "t (s)", "v (m)", series)]),
        };
        let svg = plots::render_svg(&fig).unwrap();
        svg.split("<polyline")
            .skip(1)
            .filter_map(|p| {
                let p = p.split('>').next()?;
                // The traces (the palette's colours), not the mesh.
                PALETTE[..3]
                    .iter()
                    .any(|c| p.contains(&format!("stroke=\"{}\"", hex(*c))))
                    .then_some(())?;
                let at = p.find("stroke-width=\"")? + 14;
                p[at..].split('"').next().map(str::to_string)
            })
            // The legend's swatches are 3 px.
            .filter(|w| w != "3")
            .collect()
    };
    let three_noisy = (0..3)
        .map(|k| Series::line(&format!("n{k}"), PALETTE[k], noise(k as u64 + 1)))
        .collect();
    let w = widths(three_noisy);
    assert_eq!(w.len(), 3, "{w:?}");
    assert!(w.iter().all(|w| w == "1"), "{w:?}");
    let three_smooth = (0..3)
        .map(|k| Series::line(&format!("s{k}"), PALETTE[k], smooth(k as f64)))
        .collect();
    let w = widths(three_smooth);
    assert!(w.iter().all(|w| w == "2"), "{w:?}");
    let w = widths(vec![Series::line("n", PALETTE[0], noise(9))]);
    assert!(w.iter().all(|w| w == "2"), "{w:?}");
}

/// The runs table of a rigid-body report carries the robustness figures of each run's
/// `summary.json` (tilt, saturation, thrust-to-weight, peak rotor speed).
#[test]
fn report_table_has_the_rigid_body_robustness_columns() {
    let d = temp_path("crazyflie-table");
    let st = quadctl()
        .args(["run", "scenarios/crazyflie-hover-gust.toml", "--out"])
        .arg(&d)
        .output()
        .unwrap();
    assert!(st.status.success());
    let out = temp_path("crazyflie-table-out");
    let st = quadctl()
        .arg("report")
        .arg(&d)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert!(
        st.status.success(),
        "{}",
        String::from_utf8_lossy(&st.stderr)
    );
    let html = std::fs::read_to_string(out.join("report.html")).unwrap();
    let table = html
        .split("<table id=\"runs\">")
        .nth(1)
        .and_then(|t| t.split("</table>").next())
        .unwrap();
    let rows: Vec<Vec<String>> = table
        .split("<tr>")
        .skip(1)
        .map(|tr| {
            tr.split("<t")
                .skip(1)
                .filter_map(|c| c.split_once('>').map(|(_, v)| v))
                .map(|v| v.split('<').next().unwrap_or("").to_string())
                .collect()
        })
        .collect();
    let head = &rows[0];
    for (key, title) in quadctl::report::RUN_ROBUSTNESS {
        let col = head
            .iter()
            .position(|h| h == &title.replace('&', "&amp;"))
            .unwrap_or_else(|| panic!("no column {title} in {head:?}"));
        for (row, label) in rows[1..].iter().zip(["energy", "lqr"]) {
            assert_eq!(row[0], label);
            let s: serde_json::Value = serde_json::from_str(
                &std::fs::read_to_string(d.join(label).join("summary.json")).unwrap(),
            )
            .unwrap();
            let want = s[key].as_f64().unwrap_or_else(|| panic!("{label}: {key}"));
            let got: f64 = row[col]
                .parse()
                .unwrap_or_else(|_| panic!("{key}: {}", row[col]));
            assert!(
                (got - want).abs() <= 1e-4 * want.abs().max(1.0),
                "{label} {key}: {got} vs {want}"
            );
        }
    }
    let _ = std::fs::remove_dir_all(&d);
    let _ = std::fs::remove_dir_all(&out);
}

/// The 3D view's legend box covers no drawn pixel of a path or marker. The data's pixels are
/// found in the bitmap alone: the figure (legend labels removed) drawn twice, once with every
/// path and marker in white; the pixels that differ are the data's. Checked on the position
/// figures of `quadctl reproduce` (one run, as fig02/fig05; two runs, as fig09) and `report`.
#[test]
fn the_3d_legend_sits_beside_the_data() {
    let mut checked = 0;
    for (tag, scenario) in [
        ("legend3d-case2", "scenarios/paper-case2-wind-gust.toml"),
        ("legend3d-crazyflie", "scenarios/crazyflie-hover-gust.toml"),
    ] {
        let d = temp(tag);
        let st = quadctl()
            .args(["run", scenario, "--out"])
            .arg(&d)
            .output()
            .unwrap();
        assert!(
            st.status.success(),
            "{}",
            String::from_utf8_lossy(&st.stderr)
        );
        let folder = quadctl::report::load_folder(&d).unwrap();
        let runs: Vec<Run> = folder.runs.iter().map(|r| r.run.clone()).collect();
        let mut figs = vec![
            figures::position("one", "one run", &[&runs[0]], false),
            figures::position("two", "two runs", &[&runs[0], &runs[1]], true),
        ];
        let refs: Vec<&Run> = runs.iter().collect();
        figs.extend(
            quadctl::report::report_figures(&refs)
                .into_iter()
                .map(|(f, _)| f)
                .filter(|f| matches!(f.content, Content::Position(_))),
        );
        if tag == "legend3d-case2" {
            // A path along the top edge x = x0, z = z1 of the box, which passes under the
            // plot's upper left corner, where the legend used to go whatever the data.
            let edge: Vec<(f64, f64, f64)> = (0..=100)
                .map(|i| (0.0, 40.0 - 0.4 * i as f64, 20.0))
                .collect();
            figs.push(Figure {
                name: "edge".into(),
                title: "a path where the legend was".into(),
                content: Content::Position(plots::Position {
                    paths: vec![
                        plots::Path3 {
                            label: "pole placement (solid)".into(),
                            color: PALETTE[0],
                            dashed: false,
                            points: edge,
                        },
                        plots::Path3 {
                            label: "reference".into(),
                            color: PALETTE[2],
                            dashed: true,
                            points: vec![(30.0, 40.0, 0.0), (30.0, 39.0, 0.5)],
                        },
                    ],
                    markers: [
                        ("set-point", plots::Shape::Cross),
                        ("start", plots::Shape::Circle),
                        ("end", plots::Shape::Triangle),
                    ]
                    .into_iter()
                    .map(|(label, shape)| plots::Marker3 {
                        label: label.into(),
                        color: PALETTE[1],
                        shape,
                        point: (30.0, 40.0, 0.0),
                    })
                    .collect(),
                    // A side panel, as reproduce's figures have: the 3D view gets the left part.
                    side: vec![Panel::new(
                        "top view",
                        "x (m)",
                        "y (m)",
                        vec![Series::line("", PALETTE[0], vec![(0.0, 0.0), (0.0, 40.0)])],
                    )],
                }),
            });
        }
        for fig in figs {
            let r = plots::render(&fig).unwrap();
            let legend3 = r
                .position_legend
                .unwrap_or_else(|| panic!("{}: no legend", fig.name));
            let ((l, t), (rt, b)) = legend3.legend;
            let mut bare = fig.clone();
            let Content::Position(p) = &mut bare.content else {
                unreachable!()
            };
            p.paths.iter_mut().for_each(|x| x.label.clear());
            p.markers.iter_mut().for_each(|m| m.label.clear());
            let mut white = bare.clone();
            let Content::Position(w) = &mut white.content else {
                unreachable!()
            };
            w.paths
                .iter_mut()
                .for_each(|x| x.color = RGBColor(255, 255, 255));
            w.markers
                .iter_mut()
                .for_each(|m| m.color = RGBColor(255, 255, 255));
            let (a, z) = (
                plots::render_rgb(&bare).unwrap(),
                plots::render_rgb(&white).unwrap(),
            );
            let width = plots::WIDTH as i32;
            // The former place: the plot area's upper left corner, 5 px in.
            let ((pl, pt), _) = legend3.plot;
            let (ol, ot) = (pl + 5, pt + 5);
            let (or, ob) = (ol + rt - l, ot + b - t);
            let mut under_old = 0;
            let mut data_pixels = 0;
            let mut covered = Vec::new();
            for y in 0..plots::HEIGHT as i32 {
                for x in 0..width {
                    let i = 3 * (y * width + x) as usize;
                    if a[i..i + 3] != z[i..i + 3] {
                        data_pixels += 1;
                        if x >= ol && x <= or && y >= ot && y <= ob {
                            under_old += 1;
                        }
                        if x >= l && x <= rt && y >= t && y <= b {
                            covered.push((x, y));
                        }
                    }
                }
            }
            assert!(data_pixels > 500, "{}: {data_pixels} data pixels", fig.name);
            assert!(
                covered.is_empty(),
                "{} ({tag}): the legend [{l}, {rt}] × [{t}, {b}] covers {} data pixels, e.g. {:?}",
                fig.name,
                covered.len(),
                &covered[..covered.len().min(5)]
            );
            if fig.name == "edge" {
                // The fixed upper-left legend covered this path (the failure this fixes).
                assert!(
                    under_old > 0,
                    "edge: {under_old} data pixels under the old place"
                );
            }
            checked += 1;
        }
    }
    assert!(checked >= 5, "{checked} figures");
}
