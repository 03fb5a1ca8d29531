//! The analysis report page (`report.html`): one section per analysis, offline, no scripts.
//! Heat maps are HTML tables (as in the study reports); the gust boundary is an inline SVG
//! polar plot.

use super::roa::{self, SampleRow};
use super::worst_gust;
use crate::report::page::{esc, head};
use crate::report::plots::PALETTE;
use crate::validate::g4;
use std::fmt::Write;

/// The page's own styles (heat-map cells, polar plots side by side).
const STYLE: &str = "<style>table.heat{border-collapse:collapse;margin-bottom:1em}\
table.heat td,table.heat th{padding:3px 6px;border:1px solid #ccc;font-size:12px;text-align:center}\
table.num td,table.num th{padding:2px 8px;border-bottom:1px solid #ddd;font-size:13px}\
.polar{display:inline-block;margin-right:1em}.warn{color:#a00000}</style>";

/// The whole page for `scenario` from the analyses' HTML sections, in order.
pub fn report_html(scenario: &str, sections: &[String]) -> String {
    let mut h = head(&format!("quadctl analyze: {scenario}"));
    h.push_str(STYLE);
    h.push_str(&format!(
        "<h1>Robustness of the controllers of {}</h1>\n",
        esc(scenario)
    ));
    for s in sections {
        h.push_str(s);
        h.push('\n');
    }
    h.push_str("</body></html>\n");
    h
}

/// `x` to 4 significant digits, or `—` for none.
fn opt(x: Option<f64>) -> String {
    x.map_or_else(|| "—".into(), g4)
}

/// The background of a cell with recovered fraction `f` (red 0 … green 1).
fn shade(f: f64) -> String {
    let f = f.clamp(0.0, 1.0);
    let r = (230.0 - 130.0 * f) as u8;
    let g = (120.0 + 110.0 * f) as u8;
    format!("rgb({r},{g},120)")
}

/// A heat map of the recovered fraction: rows by `row(sample)`, columns by `col(sample)`
/// (bin indices), each cell `survived/samples`.
#[allow(clippy::too_many_arguments)]
fn heat(
    h: &mut String,
    id: &str,
    title: &str,
    row_label: &str,
    rows: &[String],
    col_label: &str,
    cols: &[String],
    bin: &dyn Fn(&SampleRow) -> (usize, usize),
    samples: &[&SampleRow],
) {
    let mut n = vec![vec![(0u64, 0u64); cols.len()]; rows.len()];
    for s in samples {
        let (r, c) = bin(s);
        let cell = &mut n[r.min(rows.len() - 1)][c.min(cols.len() - 1)];
        cell.0 += 1;
        cell.1 += u64::from(s.recovered);
    }
    let _ = write!(
        h,
        "<table class=\"heat\" id=\"{id}\"><caption>{}</caption><tr><th>{} \\ {}</th>",
        esc(title),
        esc(row_label),
        esc(col_label)
    );
    for c in cols {
        let _ = write!(h, "<th>{}</th>", esc(c));
    }
    h.push_str("</tr>");
    for (r, label) in rows.iter().enumerate() {
        let _ = write!(h, "<tr><th>{}</th>", esc(label));
        for &(k, ok) in &n[r] {
            if k == 0 {
                h.push_str("<td>·</td>");
            } else {
                let f = ok as f64 / k as f64;
                let _ = write!(
                    h,
                    "<td style=\"background:{}\" title=\"{} of {} recovered\">{ok}/{k}</td>",
                    shade(f),
                    ok,
                    k
                );
            }
        }
        h.push_str("</tr>");
    }
    h.push_str("</table>\n");
}

fn edges(lo: f64, hi: f64, n: usize) -> Vec<String> {
    let w = (hi - lo) / n as f64;
    (0..n)
        .map(|i| {
            format!(
                "{} to {}",
                g4(lo + w * i as f64),
                g4(lo + w * (i + 1) as f64)
            )
        })
        .collect()
}

fn bin_of(x: f64, lo: f64, hi: f64, n: usize) -> usize {
    if hi <= lo {
        return 0;
    }
    (((x - lo) / (hi - lo) * n as f64).floor().max(0.0) as usize).min(n - 1)
}

/// The region-of-attraction section.
pub fn roa_section(r: &roa::Report) -> String {
    let s = &r.settings;
    let mut h = String::from("<section id=\"roa\"><h2>Region of attraction (sampled)</h2>\n");
    let _ = write!(
        h,
        "<p>Each controller flown from the same {} initial states per {}° tilt shell up to {}°: \
         the set-point ({}, {}, {}) m tilted about a random horizontal axis, with up to {} m/s, \
         {} °/s body rate and {} m offset, in still air for {} s. Recovered: ends ok within {} m, \
         {}° and {} m/s. Tilt limit off; the {}° singularity guard of the Euler angles counts as \
         not recovered. An estimate from samples (docs/robustness.md).</p>",
        s.samples_per_shell,
        g4(s.shell_width_deg),
        g4(s.max_tilt_deg),
        g4(s.set_point[0]),
        g4(s.set_point[1]),
        g4(s.set_point[2]),
        g4(s.max_speed),
        g4(s.max_body_rate_dps),
        g4(s.max_position_offset),
        g4(s.duration),
        g4(s.settle_position),
        g4(s.settle_tilt_deg),
        g4(s.settle_speed),
        g4(s.singularity_guard_deg),
    );
    h.push_str(
        "<table class=\"num\" id=\"roa-summary\"><caption>Region of attraction per \
         controller</caption><tr><th>controller</th><th>largest tilt, every \
         sample recovered (deg)</th><th>recovered (all shells)</th><th>Lyapunov level c</th>\
         <th>states with V ≤ c</th><th>first counterexample (V, V̇, why)</th></tr>",
    );
    for label in &r.order {
        let Some(c) = r.controllers.get(label) else {
            continue;
        };
        let (n, k) = c
            .shells
            .iter()
            .fold((0, 0), |(n, k), s| (n + s.samples, k + s.survived));
        let (lc, ls, lx) = match &c.lyapunov_level {
            None => ("no Lyapunov function".to_string(), "—".into(), "—".into()),
            Some(l) => (
                opt(l.c),
                format!("{} of {}", l.samples, l.checked),
                l.counterexample.as_ref().map_or("none".into(), |x| {
                    format!("V = {}, V̇ = {}, {}", g4(x.v), opt(x.v_dot), x.reason)
                }),
            ),
        };
        let _ = write!(
            h,
            "<tr><td>{}</td><td>{}</td><td>{k} of {n}</td><td>{}</td><td>{}</td><td>{}</td></tr>",
            esc(label),
            opt(c.max_recovered_tilt_deg),
            esc(&lc),
            esc(&ls),
            esc(&lx)
        );
    }
    h.push_str(
        "</table>\n<table class=\"num\" id=\"roa-shells\"><caption>Recovered per initial \
         tilt shell, with the Wilson 95 % interval of the fraction and how the others \
         ended</caption><tr><th>tilt (deg)</th>",
    );
    for label in &r.order {
        let _ = write!(h, "<th>{}</th>", esc(label));
    }
    h.push_str("</tr>");
    let n_shells = r
        .controllers
        .values()
        .map(|c| c.shells.len())
        .max()
        .unwrap_or(0);
    for i in 0..n_shells {
        let mut row = String::new();
        let mut edge = None;
        for label in &r.order {
            let Some(sh) = r.controllers.get(label).and_then(|c| c.shells.get(i)) else {
                row.push_str("<td>—</td>");
                continue;
            };
            edge = Some(sh.tilt_deg);
            let w = sh
                .wilson95
                .map_or("—".into(), |[a, b]| format!("[{}, {}]", g4(a), g4(b)));
            let lost: Vec<String> = sh
                .ended
                .iter()
                .filter(|(k, _)| k.as_str() != roa::RECOVERED)
                .map(|(k, v)| format!("{k} {v}"))
                .collect();
            let _ = write!(
                row,
                "<td style=\"background:{}\">{}/{} {}{}</td>",
                shade(if sh.samples > 0 {
                    sh.survived as f64 / sh.samples as f64
                } else {
                    0.0
                }),
                sh.survived,
                sh.samples,
                w,
                if lost.is_empty() {
                    String::new()
                } else {
                    format!("<br><small>{}</small>", esc(&lost.join(", ")))
                }
            );
        }
        let e = edge.unwrap_or([0.0, 0.0]);
        let _ = write!(h, "<tr><th>{}–{}</th>{row}</tr>", g4(e[0]), g4(e[1]));
    }
    h.push_str("</table>\n<h3>Slices</h3>");
    let shells = edges(0.0, s.max_tilt_deg, n_shells.max(1));
    let vmax = s.max_speed;
    let zbins = if vmax > 0.0 { 8 } else { 1 };
    for (i, label) in r.order.iter().enumerate() {
        let mine: Vec<&SampleRow> = r
            .samples
            .iter()
            .filter(|x| &x.controller == label)
            .collect();
        heat(
            &mut h,
            &format!("roa-heat-roll-pitch-{i}"),
            &format!("{label}: recovered by initial roll × pitch"),
            "pitch θ (deg)",
            &edges(-90.0, 90.0, 6),
            "roll φ (deg)",
            &edges(-180.0, 180.0, 12),
            &|x| {
                (
                    bin_of(x.x0[4].to_degrees(), -90.0, 90.0, 6),
                    bin_of(x.x0[5].to_degrees(), -180.0, 180.0, 12),
                )
            },
            &mine,
        );
        heat(
            &mut h,
            &format!("roa-heat-tilt-climb-{i}"),
            &format!("{label}: recovered by initial tilt × climb rate"),
            "tilt (deg)",
            &shells,
            "climb rate ż (m/s)",
            &edges(-vmax, vmax, zbins),
            &|x| (x.shell as usize, bin_of(x.x0[8], -vmax, vmax, zbins)),
            &mine,
        );
    }
    h.push_str("</section>");
    h
}

/// A polar plot of the boundary at one elevation: radius the smallest defeating peak (m/s),
/// angle the azimuth; a direction not defeated up to `max_peak` is a cross on the rim.
fn polar(r: &worst_gust::Report, elevation: f64, id: &str) -> String {
    let (cx, cy, rad) = (190.0, 200.0, 150.0);
    let max_peak = r.criterion.max_peak;
    let top = r
        .controllers
        .values()
        .flat_map(|c| c.boundary.iter())
        .filter(|p| p.elevation_deg == elevation)
        .filter_map(|p| p.peak)
        .fold(0.0f64, f64::max);
    let scale_max = if top > 0.0 {
        (top * 1.15).min(max_peak)
    } else {
        max_peak
    };
    let mut s = format!(
        "<svg id=\"{id}\" xmlns=\"http://www.w3.org/2000/svg\" width=\"560\" height=\"400\" \
         viewBox=\"0 0 560 400\" font-family=\"sans-serif\" font-size=\"12\">\
         <rect width=\"560\" height=\"400\" fill=\"white\"/>\
         <text x=\"10\" y=\"20\" font-size=\"14\">elevation {}°: smallest defeating peak \
         (m/s, radius) by azimuth (deg)</text>",
        g4(elevation)
    );
    for k in 1..=4 {
        let rr = rad * k as f64 / 4.0;
        let _ = write!(
            s,
            "<circle cx=\"{cx}\" cy=\"{cy}\" r=\"{rr}\" fill=\"none\" stroke=\"#ccc\"/>\
             <text x=\"{:.1}\" y=\"{:.1}\" fill=\"#666\" font-size=\"11\">{}</text>",
            cx + rr * 0.924 + 2.0,
            cy - rr * 0.383 - 2.0,
            g4(scale_max * k as f64 / 4.0)
        );
    }
    for a in (0..360).step_by(45) {
        let t = (a as f64).to_radians();
        let (x, y) = (cx + rad * t.cos(), cy - rad * t.sin());
        let _ = write!(
            s,
            "<line x1=\"{cx}\" y1=\"{cy}\" x2=\"{x}\" y2=\"{y}\" stroke=\"#e0e0e0\"/>\
             <text x=\"{}\" y=\"{}\" text-anchor=\"middle\" fill=\"#444\">{a}°</text>",
            cx + (rad + 16.0) * t.cos(),
            cy - (rad + 16.0) * t.sin() + 4.0
        );
    }
    let mut legend_y = 60.0;
    for (i, label) in r.order.iter().enumerate() {
        let Some(c) = r.controllers.get(label) else {
            continue;
        };
        let color = PALETTE[i % PALETTE.len()];
        let col = format!("rgb({},{},{})", color.0, color.1, color.2);
        // Every other controller dashed, so coinciding boundaries stay visible.
        let dash = if i % 2 == 1 {
            " stroke-dasharray=\"8 5\""
        } else {
            ""
        };
        let mut pts: Vec<&worst_gust::BoundaryPoint> = c
            .boundary
            .iter()
            .filter(|p| p.elevation_deg == elevation)
            .collect();
        pts.sort_by(|a, b| a.azimuth_deg.total_cmp(&b.azimuth_deg));
        let at = |az: f64, v: f64| {
            let t = az.to_radians();
            let rr = rad * (v / scale_max).min(1.0);
            (cx + rr * t.cos(), cy - rr * t.sin())
        };
        let line: Vec<String> = pts
            .iter()
            .filter_map(|p| p.peak.map(|v| at(p.azimuth_deg, v)))
            .map(|(x, y)| format!("{x:.1},{y:.1}"))
            .collect();
        if line.len() >= 2 {
            let _ = write!(
                s,
                "<polygon points=\"{}\" fill=\"none\" stroke=\"{col}\" stroke-width=\"2\"{dash}/>",
                line.join(" ")
            );
        }
        for p in &pts {
            match p.peak {
                Some(v) => {
                    let (x, y) = at(p.azimuth_deg, v);
                    let _ = write!(
                        s,
                        "<circle cx=\"{x:.1}\" cy=\"{y:.1}\" r=\"3\" fill=\"{col}\"><title>{}: {}° → {} m/s</title></circle>",
                        esc(label),
                        g4(p.azimuth_deg),
                        g4(v)
                    );
                    if p.recheck.is_some_and(|r| !r.agrees) {
                        let _ = write!(
                            s,
                            "<circle cx=\"{x:.1}\" cy=\"{y:.1}\" r=\"7\" fill=\"none\" stroke=\"#a00000\"/>"
                        );
                    }
                }
                None => {
                    let (x, y) = at(p.azimuth_deg, scale_max);
                    let _ = write!(
                        s,
                        "<path d=\"M{} {}L{} {}M{} {}L{} {}\" stroke=\"{col}\" stroke-width=\"2\"/>",
                        x - 5.0,
                        y - 5.0,
                        x + 5.0,
                        y + 5.0,
                        x - 5.0,
                        y + 5.0,
                        x + 5.0,
                        y - 5.0
                    );
                }
            }
        }
        let _ = write!(
            s,
            "<line x1=\"390\" y1=\"{legend_y}\" x2=\"415\" y2=\"{legend_y}\" stroke=\"{col}\" stroke-width=\"2\"{dash}/>\
             <text x=\"420\" y=\"{}\">{}</text>",
            legend_y + 4.0,
            esc(label)
        );
        legend_y += 20.0;
    }
    let _ = write!(
        s,
        "<text x=\"390\" y=\"{}\" fill=\"#444\">× on the rim: not defeated</text>\
         <text x=\"390\" y=\"{}\" fill=\"#444\">up to {} m/s</text>\
         <text x=\"390\" y=\"{}\" fill=\"#a00000\">○ re-check disagreed</text></svg>",
        legend_y + 10.0,
        legend_y + 26.0,
        g4(max_peak),
        legend_y + 46.0
    );
    s
}

/// The worst-case gust section.
pub fn worst_gust_section(r: &worst_gust::Report) -> String {
    let c = &r.criterion;
    let mut h = String::from("<section id=\"worst-gust\"><h2>Worst-case gust</h2>\n");
    let _ = write!(
        h,
        "<p>A 1-cosine gust (rise {} s, hold {} s, fall {} s) from onset {} s. Defeated when {}. \
         Bisection on [0, {}] m/s to {} %, each boundary point re-checked by single flights at \
         ±2 %.</p>",
        g4(c.shape_s[0]),
        g4(c.shape_s[1]),
        g4(c.shape_s[2]),
        c.onsets
            .iter()
            .map(|t| g4(*t))
            .collect::<Vec<_>>()
            .join(", "),
        esc(&c.defeated_when),
        g4(c.max_peak),
        g4(100.0 * c.relative_tolerance)
    );
    h.push_str(
        "<table class=\"num\" id=\"worst-gust-summary\"><caption>Smallest defeating gust \
         per controller</caption><tr><th>controller</th><th>smallest \
         defeating peak (m/s)</th><th>at azimuth, elevation (deg)</th><th>directions not \
         defeated</th><th>re-checks disagreeing</th><th>flights</th></tr>",
    );
    for label in &r.order {
        let Some(g) = r.controllers.get(label) else {
            continue;
        };
        let worst = g
            .boundary
            .iter()
            .filter(|p| p.peak.is_some())
            .min_by(|a, b| a.peak.unwrap_or(0.0).total_cmp(&b.peak.unwrap_or(0.0)));
        let none = g.boundary.iter().filter(|p| p.peak.is_none()).count();
        let _ = write!(
            h,
            "<tr><td>{}</td><td>{}</td><td>{}</td><td>{none} of {}</td><td{}>{}</td><td>{}</td></tr>",
            esc(label),
            opt(worst.and_then(|p| p.peak)),
            worst.map_or("—".into(), |p| format!(
                "{}, {}",
                g4(p.azimuth_deg),
                g4(p.elevation_deg)
            )),
            g.boundary.len(),
            if g.recheck_disagreements > 0 {
                " class=\"warn\""
            } else {
                ""
            },
            g.recheck_disagreements,
            g.flights
        );
    }
    h.push_str("</table>\n");
    let mut els: Vec<f64> = r
        .controllers
        .values()
        .flat_map(|c| c.boundary.iter().map(|p| p.elevation_deg))
        .collect();
    els.sort_by(f64::total_cmp);
    els.dedup();
    for (i, e) in els.iter().enumerate() {
        let _ = write!(
            h,
            "<div class=\"polar\">{}</div>",
            polar(r, *e, &format!("worst-gust-polar-{i}"))
        );
    }
    h.push_str("</section>");
    h
}
