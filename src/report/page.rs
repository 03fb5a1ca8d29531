//! Pieces of the offline HTML pages (`quadctl report`, `quadctl reproduce`): the style sheet,
//! escaping, number formatting and figure blocks. No scripts, no external resources.

use std::fmt::Write;

/// The style sheet, inlined in every page.
pub const STYLE: &str = "body{font-family:DejaVu Sans,Helvetica,Arial,sans-serif;max-width:1200px;margin:2em auto;padding:0 1em;color:#222;line-height:1.45}\
table{border-collapse:collapse;margin:0.4em 0 1.2em 0;font-size:0.92em}th,td{border:1px solid #ccc;padding:4px 8px;text-align:right;vertical-align:top}\
caption{caption-side:top;text-align:left;font-weight:bold;padding:0.3em 0}\
th{background:#f2f2f2}td.l,th.l{text-align:left}.holds{background:#d9f2d9}.partly{background:#fff2cc}.does-not-hold{background:#f8d7d7}\
figure{margin:2em 0}figure svg{max-width:100%;height:auto;border:1px solid #ddd}figcaption{font-size:0.95em;color:#444}td.m{min-width:17em}\
.bad{background:#f8d7d7}.failed{color:#a00000;font-weight:bold}code{background:#f4f4f4;padding:0 3px}.findings li{margin:0.4em 0}";

/// Escapes text for HTML.
pub fn esc(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

/// A number for a table: `n/a` for NaN, integers plain, four decimals or scientific form.
pub fn num(v: f64) -> String {
    if v.is_nan() {
        "n/a".into()
    } else if v.fract() == 0.0 && v.abs() < 1e9 {
        format!("{v:.0}")
    } else if v != 0.0 && (v.abs() >= 1e5 || v.abs() < 1e-3) {
        format!("{v:.4e}")
    } else {
        format!("{v:.4}")
    }
}

/// The opening of a page, up to and including `<body>`.
pub fn head(title: &str) -> String {
    format!(
        "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"><title>{}</title><style>{STYLE}</style></head><body>\n",
        esc(title)
    )
}

/// A figure block: the inline SVG with its caption naming the files.
pub fn figure(h: &mut String, stem: &str, caption: &str, svg: &str) {
    let _ = writeln!(
        h,
        "<figure id=\"{stem}\">\n{svg}\n<figcaption><strong>{stem}</strong> ({stem}.png, {stem}.svg). {}</figcaption></figure>",
        esc(caption)
    );
}
