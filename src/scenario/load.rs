//! Reading a scenario: the file (with a size cap and an encoding check), the TOML, the
//! overrides, and the mapping of every error back to its place in the file or to the override
//! that caused it.

use super::overrides::{self, KeyPath, Override};
use super::{Scenario, ScenarioError, ScenarioFile, diagnostic};
use std::io::Read;
use std::path::Path;
use thiserror::Error;

/// The largest scenario file read (bytes): a scenario is a few kilobytes; this bounds what a
/// mistaken path (`/dev/zero`, a log file) can cost.
pub const MAX_SCENARIO_BYTES: u64 = 16 << 20;

/// A scenario that could not be loaded.
#[derive(Debug, Error)]
pub enum LoadError {
    /// The file could not be read.
    #[error("cannot read scenario file {path}: {reason}")]
    Io {
        /// The path.
        path: String,
        /// The OS reason.
        reason: String,
    },
    /// The file is larger than [`MAX_SCENARIO_BYTES`].
    #[error(
        "scenario file {path} is larger than {} MiB: not a scenario (scenario files are a few kB)",
        MAX_SCENARIO_BYTES >> 20
    )]
    TooLarge {
        /// The path.
        path: String,
    },
    /// The file is not UTF-8 text.
    #[error(
        "{path}:{line}:{column}: the scenario file is not UTF-8 text: {reason} (byte offset {offset}; save the file as UTF-8)"
    )]
    Encoding {
        /// The path.
        path: String,
        /// 1-based line of the first offending byte.
        line: usize,
        /// 1-based column (in characters of the valid text before it on its line).
        column: usize,
        /// Byte offset of the first offending byte.
        offset: usize,
        /// What was found.
        reason: String,
    },
    /// The file is not a valid scenario.
    #[error("invalid scenario file {path}: {error}")]
    Scenario {
        /// The path.
        path: String,
        /// The file's text (for rendering the error in place).
        text: String,
        /// What is wrong.
        error: ScenarioError,
    },
}

impl LoadError {
    /// The error as a user should read it: `FILE:LINE:COL: key: message` with the offending
    /// line underlined, for errors inside the file; the plain message otherwise.
    pub fn render(&self) -> String {
        match self {
            LoadError::Scenario { path, text, error } => diagnostic::render(path, text, error),
            other => other.to_string(),
        }
    }
}

/// Reads a file of at most [`MAX_SCENARIO_BYTES`] as UTF-8 text.
pub fn read_text(path: &Path) -> Result<String, LoadError> {
    let p = path.display().to_string();
    let io = |e: std::io::Error| LoadError::Io {
        path: p.clone(),
        reason: e.to_string(),
    };
    let f = std::fs::File::open(path).map_err(io)?;
    if f.metadata().map(|m| m.is_dir()).unwrap_or(false) {
        return Err(LoadError::Io {
            path: p,
            reason: "is a folder, not a file".into(),
        });
    }
    let mut bytes = Vec::new();
    f.take(MAX_SCENARIO_BYTES + 1)
        .read_to_end(&mut bytes)
        .map_err(io)?;
    if bytes.len() as u64 > MAX_SCENARIO_BYTES {
        return Err(LoadError::TooLarge { path: p });
    }
    if bytes.starts_with(&[0xFF, 0xFE]) || bytes.starts_with(&[0xFE, 0xFF]) {
        return Err(LoadError::Encoding {
            path: p,
            line: 1,
            column: 1,
            offset: 0,
            reason: "a UTF-16 byte-order mark".into(),
        });
    }
    String::from_utf8(bytes).map_err(|e| {
        let offset = e.utf8_error().valid_up_to();
        let bytes = e.as_bytes();
        // The text before the first offending byte is valid UTF-8: its line and column.
        let valid = std::str::from_utf8(&bytes[..offset]).unwrap_or_default();
        let (line, column) = diagnostic::line_col(valid, offset);
        let byte = bytes.get(offset).copied().unwrap_or(0);
        let reason = match e.utf8_error().error_len() {
            Some(_) => format!("byte 0x{byte:02X} is not valid UTF-8 here"),
            None => format!("the file ends inside a character (byte 0x{byte:02X})"),
        };
        LoadError::Encoding {
            path: p,
            line,
            column,
            offset,
            reason,
        }
    })
}

/// Reads and validates a scenario file with `overrides` applied to its document.
pub fn load(path: &Path, overrides: &[Override]) -> Result<Scenario, LoadError> {
    let text = read_text(path)?;
    from_text(&text, overrides).map_err(|error| LoadError::Scenario {
        path: path.display().to_string(),
        text,
        error,
    })
}

fn parse_error(e: toml::de::Error) -> ScenarioError {
    ScenarioError::from_toml(&e)
}

/// A parser error in the scenario `text`, at its place. Entries of `[[controllers]]` are read
/// through their `kind` tag, which loses the place: the parser points at the first entry
/// whichever entry failed. The failing entry is then found by reading each alone.
fn file_parse_error(text: &str, e: toml::de::Error) -> ScenarioError {
    use serde::Deserialize;
    let base = parse_error(e);
    let ScenarioError::Parse { span: Some(s), .. } = &base else {
        return base;
    };
    let in_controllers = diagnostic::key_at(text, s)
        .is_some_and(|k| k == "controllers" || k.starts_with("controllers["));
    if !in_controllers {
        return base;
    }
    let Ok(doc) = toml::from_str::<toml::Table>(text) else {
        return base;
    };
    let Some(toml::Value::Array(entries)) = doc.get("controllers") else {
        return base;
    };
    for (j, entry) in entries.iter().enumerate() {
        if let Err(err) = crate::control::ControllerConfig::deserialize(entry.clone()) {
            let message = diagnostic::teach(err.message().trim());
            // An unknown field is pointed at itself.
            let field = message
                .strip_prefix("unknown field `")
                .and_then(|m| m.split('`').next())
                .filter(|f| entry.get(*f).is_some());
            let key = match field {
                Some(f) => format!("controllers[{j}].{f}"),
                None => format!("controllers[{j}]"),
            };
            return ScenarioError::Parse {
                message,
                span: diagnostic::key_span_of(text, &key)
                    .or_else(|| diagnostic::span_of(text, &key)),
            };
        }
    }
    base
}

/// The override responsible for an error at `key`: one whose path is the key, lies inside it
/// or contains it.
fn culprit<'a>(overrides: &'a [Override], key: &str) -> Option<&'a Override> {
    let k: KeyPath = key.parse().ok()?;
    overrides
        .iter()
        .rev()
        .find(|o| k.starts_with(&o.key) || o.key.starts_with(&k))
}

/// Parses and validates `text` with `overrides` applied. Errors not caused by an override
/// point into `text`; those caused by one name it.
pub fn from_text(text: &str, overrides: &[Override]) -> Result<Scenario, ScenarioError> {
    from_text_blaming(text, overrides, true)
}

/// [`from_text`]; with `search`, an error whose key no override names (a rigid-body check on
/// `vehicle.rotor_speed_max` failed by `--set vehicle.mass=100`) is blamed on the first
/// override after which the scenario no longer loads, when the file alone loads.
fn from_text_blaming(
    text: &str,
    overrides: &[Override],
    search: bool,
) -> Result<Scenario, ScenarioError> {
    if overrides.is_empty() {
        let file: ScenarioFile = toml::from_str(text).map_err(|e| file_parse_error(text, e))?;
        return Scenario::validate(file, text);
    }
    let mut doc: toml::Table = toml::from_str(text).map_err(parse_error)?;
    overrides::apply_all(&mut doc, overrides)?;
    let resolved = toml::to_string(&doc).map_err(|e| ScenarioError::Parse {
        message: e.to_string(),
        span: None,
    })?;
    let blame = |error: ScenarioError, key: Option<String>| -> ScenarioError {
        let by_key = key.as_deref().and_then(|k| culprit(overrides, k));
        let found = by_key.or_else(|| {
            if !search || from_text_blaming(text, &[], false).is_err() {
                return None;
            }
            (1..=overrides.len())
                .find(|&k| from_text_blaming(text, &overrides[..k], false).is_err())
                .map(|k| &overrides[k - 1])
        });
        match found {
            Some(o) => ScenarioError::InOverride {
                set: o.text.clone(),
                error: Box::new(match error {
                    ScenarioError::Parse { message, .. } => ScenarioError::Parse {
                        message,
                        span: None,
                    },
                    e => e,
                }),
            },
            None => match error {
                // A parser error in the resolved text: point at the same key in the file.
                ScenarioError::Parse { message, .. } => ScenarioError::Parse {
                    message,
                    span: key.as_deref().and_then(|k| diagnostic::span_of(text, k)),
                },
                e => e,
            },
        }
    };
    let file: ScenarioFile = match toml::from_str(&resolved) {
        Ok(f) => f,
        Err(e) => {
            let missing = diagnostic::missing_field(e.message());
            let e = file_parse_error(&resolved, e);
            let key = match &e {
                ScenarioError::Parse { span, .. } => {
                    span.as_ref().and_then(|s| diagnostic::key_at(&resolved, s))
                }
                _ => None,
            };
            return Err(blame(e, key.or(missing)));
        }
    };
    Scenario::validate(file, &resolved).map_err(|e| {
        let key = e.key().map(str::to_string);
        blame(e, key)
    })
}
