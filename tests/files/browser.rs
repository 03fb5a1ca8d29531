//! The reports rendered by a real browser (headless Chromium): every figure and table is
//! present in the rendered page, nothing is requested from the network, the console shows
//! nothing, and a screenshot is drawn.
//!
//! Without `chromium` on PATH the test fails when the `CI` environment variable is set (CI
//! installs it from Debian packages, see .ci/run) and is skipped otherwise, saying why.

use crate::common::browser::{chromium, run_chromium};
use crate::common::{quadctl, temp_path};
use std::path::Path;

/// What the browser did with a page.
struct Rendered {
    dom: String,
    log: String,
    /// URLs of requests the page itself made (not the browser's own background traffic).
    page_requests: Vec<String>,
    screenshot: Vec<u8>,
}

/// Requests in a Chromium net log made on behalf of a page (their network isolation key or
/// initiator is the page's origin), leaving out the browser's own traffic ("not an origin").
fn page_requests(netlog: &str) -> Vec<String> {
    let v: serde_json::Value = serde_json::from_str(netlog).expect("net log is JSON");
    let types = &v["constants"]["logEventTypes"];
    let start = types["URL_REQUEST_START_JOB"]
        .as_i64()
        .expect("event type id");
    let events = v["events"].as_array().expect("events");
    assert!(!events.is_empty(), "empty net log");
    events
        .iter()
        .filter(|e| e["type"].as_i64() == Some(start))
        .filter(|e| {
            let p = &e["params"];
            p["initiator"].as_str() != Some("not an origin")
                || p["network_isolation_key"]
                    .as_str()
                    .is_some_and(|k| k.contains("file://"))
        })
        .filter_map(|e| e["params"]["url"].as_str().map(str::to_string))
        .collect()
}

fn render(bin: &Path, page: &Path, work: &Path) -> Rendered {
    let netlog = work.join("netlog.json");
    let (dom, log) = run_chromium(
        bin,
        page,
        &work.join("dom"),
        &[
            format!("--log-net-log={}", netlog.display()),
            "--dump-dom".into(),
        ],
    );
    let shot = work.join("shot.png");
    run_chromium(
        bin,
        page,
        &work.join("shot"),
        &[
            format!("--screenshot={}", shot.display()),
            "--window-size=1280,4000".into(),
        ],
    );
    Rendered {
        dom,
        log,
        page_requests: page_requests(&std::fs::read_to_string(&netlog).expect("net log written")),
        screenshot: std::fs::read(&shot).expect("screenshot written"),
    }
}

/// Console messages of the page (any: the pages have no scripts).
fn console_lines(log: &str) -> Vec<&str> {
    log.lines()
        .filter(|l| l.contains(":CONSOLE") || l.contains("Uncaught"))
        .collect()
}

/// `src=`/`href=`/`url(` pointing to http(s) in the rendered page.
fn http_sources(dom: &str) -> Vec<String> {
    let lower = dom.to_ascii_lowercase();
    let mut found = Vec::new();
    for pat in [
        "src=\"http",
        "href=\"http",
        "url(http",
        "url(\"http",
        "src='http",
        "href='http",
    ] {
        let mut i = 0;
        while let Some(k) = lower[i..].find(pat) {
            found.push(lower[i + k..(i + k + 60).min(lower.len())].to_string());
            i += k + pat.len();
        }
    }
    found
}

fn non_white_fraction(png: &[u8]) -> f64 {
    let img = image::load_from_memory(png)
        .expect("screenshot is an image")
        .to_rgb8();
    let n = img.pixels().filter(|p| p.0 != [255, 255, 255]).count();
    n as f64 / (img.width() * img.height()) as f64
}

fn check_page(bin: &Path, page: &Path, figures: &[String], tables: &[&str], work: &Path) {
    assert!(!figures.is_empty());
    let source = std::fs::read_to_string(page).unwrap();
    let r = render(bin, page, work);
    for f in figures {
        let at = r
            .dom
            .find(&format!("<figure id=\"{f}\">"))
            .unwrap_or_else(|| panic!("{}: figure {f} not rendered", page.display()));
        let end = r.dom[at..].find("</figure>").expect("figure closes") + at;
        assert!(
            r.dom[at..end].contains("<svg") && r.dom[at..end].contains("<polyline"),
            "{f}: no inline SVG drawing"
        );
    }
    for t in tables {
        assert!(
            r.dom.contains(&format!("<table id=\"{t}\">")),
            "{}: table {t} not rendered",
            page.display()
        );
    }
    let n_tables = source.matches("<table").count();
    assert!(n_tables >= tables.len());
    assert_eq!(
        r.dom.matches("<table").count(),
        n_tables,
        "every table is rendered"
    );
    assert_eq!(
        r.dom.matches("<caption>").count(),
        n_tables,
        "every table has a heading"
    );
    assert!(!r.dom.contains("<script"), "the page has a script");
    assert_eq!(
        http_sources(&r.dom),
        Vec::<String>::new(),
        "network sources"
    );
    assert_eq!(
        r.page_requests,
        Vec::<String>::new(),
        "the page requested URLs"
    );
    assert_eq!(
        console_lines(&r.log),
        Vec::<&str>::new(),
        "console messages"
    );
    let ink = non_white_fraction(&r.screenshot);
    assert!(ink > 0.01, "the screenshot is blank ({ink})");
}

fn pngs(dir: &Path) -> Vec<String> {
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
fn reports_render_offline_in_chromium() {
    let Some(bin) = chromium() else { return };
    let work = temp_path("work");
    // The checks catch what they are meant to: a page with a network image and a failing
    // script trips each of them.
    let probe = work.join("probe.html");
    std::fs::create_dir_all(&work).unwrap();
    std::fs::write(
        &probe,
        "<html><body><img src=\"http://probe.invalid/x.png\"><script>console.error('x'); missing();</script></body></html>",
    )
    .unwrap();
    let r = render(&bin, &probe, &work.join("probe"));
    assert!(
        r.page_requests.iter().any(|u| u.contains("probe.invalid")),
        "the net log check misses a page request: {:?}",
        r.page_requests
    );
    assert!(!http_sources(&r.dom).is_empty());
    assert!(console_lines(&r.log).iter().any(|l| l.contains("Uncaught")));

    // `quadctl report` on a case 2 run.
    let run = temp_path("case2");
    let st = quadctl()
        .args(["run", "scenarios/paper-case2-wind-gust.toml", "--out"])
        .arg(&run)
        .output()
        .unwrap();
    assert!(
        st.status.success(),
        "{}",
        String::from_utf8_lossy(&st.stderr)
    );
    let st = quadctl().arg("report").arg(&run).output().unwrap();
    assert!(
        st.status.success(),
        "{}",
        String::from_utf8_lossy(&st.stderr)
    );
    let out = run.join("report");
    check_page(
        &bin,
        &out.join("report.html"),
        &pngs(&out),
        &["folders", "runs"],
        &work.join("report"),
    );

    // `quadctl reproduce`, shortened.
    let rep = temp_path("reproduce");
    quadctl::reproduce::reproduce(&quadctl::reproduce::Options {
        out: rep.clone(),
        duration: Some(30.0),
        sweep: vec![0.0, 3.0],
        progress: false,
        force: false,
        overrides: Vec::new(),
    })
    .unwrap();
    check_page(
        &bin,
        &rep.join("report.html"),
        &pngs(&rep),
        &[
            "runs",
            "claims",
            "metrics-case1",
            "metrics-case2",
            "sweep-case1",
            "sweep-case2",
            "P12",
            "P22",
        ],
        &work.join("reproduce"),
    );
    for d in [&work, &run, &rep] {
        let _ = std::fs::remove_dir_all(d);
    }
}
