//! Rendering scenario errors with their place in the file: `FILE:LINE:COL`, the key, what was
//! found and what is allowed, and the offending line underlined (miette).

use crate::scenario::ScenarioError;
use miette::{Diagnostic, GraphicalReportHandler, GraphicalTheme, NamedSource, SourceSpan};
use std::ops::Range;
use toml::de::{DeTable, DeValue};

#[derive(Debug, thiserror::Error, Diagnostic)]
#[error("{message}")]
struct ScenarioDiagnostic {
    #[source_code]
    src: NamedSource<String>,
    #[label("{label}")]
    span: SourceSpan,
    label: String,
    message: String,
    #[help]
    help: Option<String>,
}

/// One step of a key path: a table key or an array index.
#[derive(Debug, Clone, PartialEq)]
enum Seg {
    Key(String),
    Index(usize),
}

fn parse_path(path: &str) -> Vec<Seg> {
    let mut out = Vec::new();
    for part in path.split('.') {
        let mut rest = part;
        if let Some(i) = rest.find('[') {
            if i > 0 {
                out.push(Seg::Key(rest[..i].to_string()));
            }
            rest = &rest[i..];
            while let Some(stripped) = rest.strip_prefix('[') {
                let Some(end) = stripped.find(']') else { break };
                if let Ok(n) = stripped[..end].parse() {
                    out.push(Seg::Index(n));
                }
                rest = &stripped[end + 1..];
            }
        } else if !rest.is_empty() {
            out.push(Seg::Key(rest.to_string()));
        }
    }
    out
}

/// The byte span of the value at a dotted key path (`controllers[1].k_e`), or of the deepest
/// part of the path that exists (for a missing key, the table that lacks it).
pub fn span_of(text: &str, path: &str) -> Option<Range<usize>> {
    walk(text, path).0
}

/// The byte span of the key itself at a dotted key path (`k_e` of `controllers[1].k_e`), when
/// the whole path exists and ends in a key; an unknown key is reported there rather than at
/// its value or its table.
pub fn key_span_of(text: &str, path: &str) -> Option<Range<usize>> {
    walk(text, path).1
}

/// [`span_of`] and [`key_span_of`] in one pass.
fn walk(text: &str, path: &str) -> (Option<Range<usize>>, Option<Range<usize>>) {
    let Ok(doc) = DeTable::parse(text) else {
        return (None, None);
    };
    let mut best: Option<Range<usize>> = None;
    let mut last_key: Option<Range<usize>> = None;
    let mut table: Option<&DeTable<'_>> = Some(doc.get_ref());
    let mut array: Option<&toml::de::DeArray<'_>> = None;
    for seg in parse_path(path) {
        last_key = None;
        let value = match (&seg, table, array) {
            (Seg::Key(k), Some(t), _) => t
                .iter()
                .find(|(key, _)| key.get_ref().as_ref() == k.as_str())
                .map(|(key, v)| {
                    best = Some(key.span());
                    last_key = Some(key.span());
                    v
                }),
            (Seg::Index(i), _, Some(a)) => a.get(*i),
            _ => None,
        };
        let Some(v) = value else {
            return (best, None);
        };
        best = Some(v.span());
        table = None;
        array = None;
        match v.get_ref() {
            DeValue::Table(t) => table = Some(t),
            DeValue::Array(a) => array = Some(a),
            _ => {}
        }
    }
    (best, last_key)
}

/// The name a serde "unknown field `x`, expected ..." or "unknown variant `x`, expected ..."
/// message is about, whether it is a field, and the valid names it lists.
fn unknown_name(message: &str) -> Option<(&str, bool, Vec<&str>)> {
    let (rest, field) = if let Some(r) = message.split_once("unknown field `") {
        (r.1, true)
    } else {
        (message.split_once("unknown variant `")?.1, false)
    };
    let (name, rest) = rest.split_once('`')?;
    let expected = rest.split_once("expected")?.1;
    // The valid names are the backquoted words after "expected".
    let names = expected.split('`').skip(1).step_by(2).collect();
    Some((name, field, names))
}

/// The closest of `candidates` to `word` when it is close enough to be a likely slip of the
/// keyboard (Jaro-Winkler similarity of at least 0.8, case ignored); `None` for a word like
/// none of them.
pub fn nearest<'a>(word: &str, candidates: impl IntoIterator<Item = &'a str>) -> Option<&'a str> {
    let w = word.to_lowercase();
    candidates
        .into_iter()
        .filter(|c| *c != word)
        .map(|c| (strsim::jaro_winkler(&w, &c.to_lowercase()), c))
        .filter(|(s, _)| *s >= 0.8)
        .max_by(|a, b| a.0.total_cmp(&b.0))
        .map(|(_, c)| c)
}

/// A parser message with "; did you mean `peak`?" appended when it is about an unknown field
/// or variant close to one of the valid names it lists; the message unchanged otherwise.
pub fn teach(message: &str) -> String {
    match unknown_name(message).and_then(|(name, _, names)| nearest(name, names)) {
        Some(best) if !message.contains("did you mean") => {
            format!("{message}; did you mean `{best}`?")
        }
        _ => message.to_string(),
    }
}

/// Where a parser error with `message` and `span` is in `text`, and the dotted key it is about:
/// a missing key is named in full at the table that lacks it; an unknown key is pointed at
/// itself, not at its table or its value.
pub fn locate(
    text: &str,
    message: &str,
    span: Option<&Range<usize>>,
) -> (Option<Range<usize>>, Option<String>) {
    let key = span.and_then(|s| key_at(text, s));
    let key = match (&key, missing_field(message)) {
        // A missing key is reported where it should be, named in full.
        (None, Some(field)) => Some(field),
        _ => key,
    };
    let unknown = unknown_name(message)
        .filter(|(_, field, _)| *field)
        .map(|(f, _, _)| f.to_string());
    // A message that names its key inside a table the parser points at as a whole.
    let named = message
        .strip_prefix('`')
        .and_then(|m| m.split_once("`: "))
        .map(|(f, _)| f.to_string())
        .or(unknown.clone());
    let ends_with = |k: &str, f: &str| k == f || k.ends_with(&format!(".{f}"));
    let (span, key) = match (key, named) {
        (Some(table), Some(field)) if !ends_with(&table, &field) => {
            let k = format!("{table}.{field}");
            (span_of(text, &k).or(span.cloned()), Some(k))
        }
        (key, _) => (span.cloned(), key),
    };
    match (&key, unknown) {
        // An unknown key: at the key itself.
        (Some(k), Some(_)) => (key_span_of(text, k).or(span), key),
        _ => (span, key),
    }
}

/// The dotted key path of the innermost value whose span contains `span` (for parser errors
/// that give a span but not the key).
pub fn key_at(text: &str, span: &Range<usize>) -> Option<String> {
    let doc = DeTable::parse(text).ok()?;
    let inside = |s: Range<usize>| s.start <= span.start && span.end <= s.end && s.end > s.start;
    // Depth-first: the deepest key whose value (or key) span holds the error span. Table
    // values opened by a `[header]` do not span their contents, so every child is searched.
    fn search(v: &DeValue<'_>, inside: &dyn Fn(Range<usize>) -> bool) -> Option<String> {
        match v {
            DeValue::Table(t) => t.iter().find_map(|(k, val)| {
                let name = k.get_ref().to_string();
                match search(val.get_ref(), inside) {
                    Some(rest) if rest.starts_with('[') => Some(format!("{name}{rest}")),
                    Some(rest) => Some(format!("{name}.{rest}")),
                    None if inside(val.span()) || inside(k.span()) => Some(name),
                    None => None,
                }
            }),
            DeValue::Array(a) => {
                a.iter()
                    .enumerate()
                    .find_map(|(i, val)| match search(val.get_ref(), inside) {
                        Some(rest) if rest.starts_with('[') => Some(format!("[{i}]{rest}")),
                        Some(rest) => Some(format!("[{i}].{rest}")),
                        None if inside(val.span()) => Some(format!("[{i}]")),
                        None => None,
                    })
            }
            _ => None,
        }
    }
    search(&DeValue::Table(doc.get_ref().clone()), &inside)
}

/// 1-based line and column of a byte offset.
pub fn line_col(text: &str, offset: usize) -> (usize, usize) {
    let offset = offset.min(text.len());
    let before = text.get(..offset).unwrap_or(text);
    let line = before.matches('\n').count() + 1;
    let col = before
        .rfind('\n')
        .map_or(before.chars().count(), |i| before[i + 1..].chars().count())
        + 1;
    (line, col)
}

/// The widest excerpt of a line shown under a diagnostic (characters either side of the span).
const WINDOW: usize = 60;

/// The line holding `span` cut to a window around it, with the span's range inside the window:
/// a diagnostic on a long line (a one-line list of thousands of waypoints) shows only the part
/// around the error.
fn excerpt(text: &str, span: &Range<usize>) -> (String, Range<usize>) {
    let start = span.start.min(text.len());
    let line_start = text[..start].rfind('\n').map_or(0, |i| i + 1);
    let line_end = text[start..].find('\n').map_or(text.len(), |i| start + i);
    let line = &text[line_start..line_end];
    let s0 = start - line_start;
    let s1 = (span.end.min(line_end).max(start)) - line_start;
    // Character-safe window bounds.
    let floor = |mut i: usize| {
        while i > 0 && !line.is_char_boundary(i) {
            i -= 1;
        }
        i
    };
    let ceil = |mut i: usize| {
        while i < line.len() && !line.is_char_boundary(i) {
            i += 1;
        }
        i
    };
    let w0 = floor(s0.saturating_sub(WINDOW));
    let w1 = ceil((s1.max(s0 + 1) + WINDOW).min(line.len()));
    let s1 = s1.min(w1).min(s0 + 2 * WINDOW);
    let (pre, post) = (
        if w0 > 0 { "…" } else { "" },
        if w1 < line.len() { "…" } else { "" },
    );
    let shown = format!("{pre}{}{post}", &line[w0..w1]);
    let off = pre.len();
    (shown, (s0 - w0 + off)..(s1 - w0 + off))
}

/// Renders a scenario error: a first line `FILE:LINE:COL: key: message`, then the line with
/// the offending value underlined (cut to a window around it on long lines). Errors in an
/// override name the override instead of a place in the file.
pub fn render(path: &str, text: &str, err: &ScenarioError) -> String {
    let (span, key, message, help) = match err {
        ScenarioError::Parse { message, span } => {
            let (span, key) = locate(text, message, span.as_ref());
            (span, key, message.trim().to_string(), None)
        }
        ScenarioError::Invalid {
            key,
            found,
            allowed,
        } => (
            span_of(text, key),
            Some(key.clone()),
            format!("found {found}; allowed: {allowed}"),
            // The headline already says what is allowed: a help line would print it twice.
            None,
        ),
        // The override's own message starts with `--set KEY=VALUE`; the file comes after.
        ScenarioError::Override(e) => return format!("{e} (applied to {path})"),
        ScenarioError::InOverride { set, error } => {
            let inner = match error.as_ref() {
                ScenarioError::Invalid {
                    key,
                    found,
                    allowed,
                } => format!("`{key}` = {found}: allowed: {allowed}"),
                other => other.to_string(),
            };
            return format!("--set {set}: {inner} (applied to {path})");
        }
    };
    let span = span.unwrap_or(0..0);
    let (line, col) = line_col(text, span.start);
    let key_text = key
        .as_deref()
        .map(|k| format!("`{k}`: "))
        .unwrap_or_default();
    let headline = format!("{path}:{line}:{col}: {key_text}{message}");
    let (shown, local) = excerpt(text, &span);
    // Blank lines before the excerpt keep the renderer's line numbers those of the file.
    let pad = line.saturating_sub(1);
    let src = format!("{}{shown}", "\n".repeat(pad));
    let diag = ScenarioDiagnostic {
        src: NamedSource::new(path, src),
        span: (local.start + pad, local.end.saturating_sub(local.start)).into(),
        label: key.map_or_else(|| "here".to_string(), |k| format!("`{k}`")),
        message: headline.clone(),
        help,
    };
    let mut out = String::new();
    let handler = GraphicalReportHandler::new_themed(GraphicalTheme::unicode_nocolor());
    if handler.render_report(&mut out, &diag).is_err() {
        out = headline;
    }
    out
}

/// The field named by a serde "missing field `x`" message.
pub fn missing_field(message: &str) -> Option<String> {
    let rest = message.split("missing field `").nth(1)?;
    Some(rest.split('`').next()?.to_string())
}
