//! `--set KEY=VALUE` overrides: edits of the scenario document before it is validated, so every
//! rule and diagnostic applies to them. Studies vary parameters through the same function.
//!
//! `KEY` is a path into the TOML document (`wind.peak`, `vehicle.mass`, `controllers[0].k_e`,
//! `reference.z.initial`); `VALUE` is a TOML value (`9`, `1e-3`, `[0.0, 1.0, 0.0]`,
//! `"rigid-body"`). A path may create a key or a table the document does not have; whether it
//! may exist is then the schema's decision. An array index must name an existing entry.

use std::str::FromStr;
use thiserror::Error;
use toml::{Table, Value};

/// One step of a key path: a table key or an array index.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Segment {
    /// A table key.
    Key(String),
    /// An array index.
    Index(usize),
}

/// A key path such as `controllers[0].k_e`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct KeyPath(pub Vec<Segment>);

/// A key path or an override that cannot be used.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum OverrideError {
    /// Not of the form `KEY=VALUE`.
    #[error(
        "--set {text}: expected KEY=VALUE (for example wind.peak=9 or vehicle.thrust_model=\"rigid-body\")"
    )]
    Form {
        /// The argument.
        text: String,
    },
    /// The key path is malformed.
    #[error("--set {text}: bad key path `{key}`: {reason}")]
    Key {
        /// The argument.
        text: String,
        /// The key.
        key: String,
        /// What is wrong.
        reason: String,
    },
    /// The value is not a TOML value.
    #[error(
        "--set {text}: `{value}` is not a TOML value ({reason}); strings need quotes, e.g. {key}=\"{value}\""
    )]
    Value {
        /// The argument.
        text: String,
        /// The key.
        key: String,
        /// The value text.
        value: String,
        /// The parser's reason.
        reason: String,
    },
    /// The value is followed by more keys (a newline in the argument).
    #[error(
        "--set {text:?}: the value is followed by a line setting `{extra}`: one --set takes one KEY=VALUE; give each override its own --set"
    )]
    Several {
        /// The argument.
        text: String,
        /// The first key that follows.
        extra: String,
    },
    /// The path does not fit the document (an index past the end, a key inside a number).
    #[error("--set {text}: {reason}")]
    Path {
        /// The argument.
        text: String,
        /// What is wrong.
        reason: String,
    },
}

impl std::fmt::Display for KeyPath {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        for (i, s) in self.0.iter().enumerate() {
            match s {
                Segment::Key(k) if i == 0 => write!(f, "{k}")?,
                Segment::Key(k) => write!(f, ".{k}")?,
                Segment::Index(n) => write!(f, "[{n}]")?,
            }
        }
        Ok(())
    }
}

impl FromStr for KeyPath {
    type Err = String;

    /// Parses `a.b[2].c`: keys of letters, digits, `_` and `-`, indices in brackets.
    fn from_str(s: &str) -> Result<KeyPath, String> {
        let mut out = Vec::new();
        let b = s.as_bytes();
        let mut i = 0;
        let mut expect_key = true;
        while i < b.len() {
            match b[i] {
                b'[' => {
                    let end = s[i..]
                        .find(']')
                        .map(|e| i + e)
                        .ok_or_else(|| "an unclosed `[`".to_string())?;
                    let n: usize = s[i + 1..end]
                        .parse()
                        .map_err(|_| format!("`{}` is not an array index", &s[i + 1..end]))?;
                    if out.is_empty() {
                        return Err("a path starts with a key".into());
                    }
                    out.push(Segment::Index(n));
                    i = end + 1;
                    expect_key = false;
                }
                b'.' => {
                    if expect_key {
                        return Err("an empty key".into());
                    }
                    expect_key = true;
                    i += 1;
                }
                _ => {
                    if !expect_key {
                        return Err("keys are separated by `.`".into());
                    }
                    let end = s[i..].find(['.', '[']).map_or(s.len(), |e| i + e);
                    let key = &s[i..end];
                    if !key
                        .chars()
                        .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-')
                    {
                        return Err(format!("`{key}`: keys are letters, digits, `_` and `-`"));
                    }
                    out.push(Segment::Key(key.to_string()));
                    i = end;
                    expect_key = false;
                }
            }
        }
        if out.is_empty() || expect_key {
            return Err("an empty key".into());
        }
        Ok(KeyPath(out))
    }
}

impl KeyPath {
    /// Whether `self` is `other` or lies inside it (`wind.peak` within `wind`).
    pub fn starts_with(&self, other: &KeyPath) -> bool {
        self.0.len() >= other.0.len() && self.0[..other.0.len()] == other.0[..]
    }
}

/// One `KEY=VALUE` override.
#[derive(Debug, Clone, PartialEq)]
pub struct Override {
    /// Where.
    pub key: KeyPath,
    /// The new value.
    pub value: Value,
    /// The argument as given (for messages).
    pub text: String,
}

impl FromStr for Override {
    type Err = OverrideError;

    fn from_str(text: &str) -> Result<Override, OverrideError> {
        let Some((k, v)) = text.split_once('=') else {
            return Err(OverrideError::Form { text: text.into() });
        };
        let (k, v) = (k.trim(), v.trim());
        let key: KeyPath = k.parse().map_err(|reason| OverrideError::Key {
            text: text.into(),
            key: k.into(),
            reason,
        })?;
        let (value, extra) = parse_one(v).map_err(|reason| OverrideError::Value {
            text: text.into(),
            key: k.into(),
            value: v.into(),
            reason,
        })?;
        if let Some(extra) = extra {
            return Err(OverrideError::Several {
                text: text.into(),
                extra,
            });
        }
        Ok(Override {
            key,
            value,
            text: text.into(),
        })
    }
}

impl Override {
    /// An override of `key` with `value` (for library callers and studies).
    pub fn new(key: &str, value: Value) -> Result<Override, OverrideError> {
        let path: KeyPath = key.parse().map_err(|reason| OverrideError::Key {
            text: format!("{key}=…"),
            key: key.into(),
            reason,
        })?;
        let text = format!("{key}={value}");
        Ok(Override {
            key: path,
            value,
            text,
        })
    }
}

/// Parses a TOML value on its own (`9`, `"a"`, `[1, 2]`, `{ a = 1 }`; an array or string
/// may span lines). Text after the value that TOML would read as more keys (`3` then a line
/// `wind.onset=0.9`) is refused, never dropped.
pub fn parse_value(v: &str) -> Result<Value, String> {
    match parse_one(v)? {
        (value, None) => Ok(value),
        (_, Some(extra)) => Err(format!(
            "it holds more than one value (a line setting `{extra}` follows): give each override its own --set"
        )),
    }
}

/// The value, and the first key of what follows it when TOML reads more keys after it.
fn parse_one(v: &str) -> Result<(Value, Option<String>), String> {
    let doc = format!("v = {v}");
    let mut t: Table = toml::from_str(&doc).map_err(|e| e.message().trim().to_string())?;
    let value = t.remove("v").ok_or_else(|| "no value".to_string())?;
    // The first key that follows, as a dotted path (`wind.onset`, not `wind`).
    let extra = t.iter().next().map(|(k, mut v)| {
        let mut path = k.clone();
        while let Some((k, inner)) = v
            .as_table()
            .filter(|t| t.len() == 1)
            .and_then(|t| t.iter().next())
        {
            path.push('.');
            path.push_str(k);
            v = inner;
        }
        path
    });
    Ok((value, extra))
}

/// Applies one override to a document. On error the document is unchanged.
pub fn apply(doc: &mut Table, ov: &Override) -> Result<(), OverrideError> {
    let mut copy = Value::Table(doc.clone());
    set(&mut copy, &ov.key.0, 0, ov).map_err(|reason| OverrideError::Path {
        text: ov.text.clone(),
        reason,
    })?;
    if let Value::Table(t) = copy {
        *doc = t;
    }
    Ok(())
}

fn set(cur: &mut Value, segs: &[Segment], i: usize, ov: &Override) -> Result<(), String> {
    let here = || KeyPath(segs[..i].to_vec());
    let last = i + 1 == segs.len();
    match &segs[i] {
        Segment::Key(k) => {
            let kind = cur.type_str();
            let Value::Table(t) = cur else {
                return Err(format!(
                    "`{}` is a {kind}, not a table, so it has no key `{k}`",
                    here()
                ));
            };
            if last {
                t.insert(k.clone(), ov.value.clone());
                return Ok(());
            }
            if let (Segment::Index(n), false) = (&segs[i + 1], t.contains_key(k)) {
                let whole = KeyPath(segs[..=i].to_vec());
                return Err(format!(
                    "`{whole}` is not set, so it has no index {n}; set the whole array instead (e.g. {whole}=[...])"
                ));
            }
            let next = t
                .entry(k.clone())
                .or_insert_with(|| Value::Table(Table::new()));
            set(next, segs, i + 1, ov)
        }
        Segment::Index(n) => {
            let kind = cur.type_str();
            let Value::Array(a) = cur else {
                return Err(format!("`{}` is a {kind}, not an array", here()));
            };
            let len = a.len();
            let Some(slot) = a.get_mut(*n) else {
                return Err(format!(
                    "`{}` has {len} entries, so there is no index {n}",
                    here()
                ));
            };
            if last {
                *slot = ov.value.clone();
                return Ok(());
            }
            set(slot, segs, i + 1, ov)
        }
    }
}

/// Applies every override in order to a document that is thrown away on error: no copy is
/// made, so on error `doc` may hold the earlier overrides and part of the failing one.
pub fn apply_all_in_place(doc: &mut Table, ovs: &[Override]) -> Result<(), OverrideError> {
    let mut root = Value::Table(std::mem::take(doc));
    let r = ovs.iter().try_for_each(|ov| {
        set(&mut root, &ov.key.0, 0, ov).map_err(|reason| OverrideError::Path {
            text: ov.text.clone(),
            reason,
        })
    });
    if let Value::Table(t) = root {
        *doc = t;
    }
    r
}

/// Applies every override in order.
pub fn apply_all(doc: &mut Table, ovs: &[Override]) -> Result<(), OverrideError> {
    for o in ovs {
        apply(doc, o)?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn doc(t: &str) -> Table {
        toml::from_str(t).expect("test document")
    }

    #[test]
    fn key_paths_parse_and_print() {
        let p: KeyPath = "controllers[0].k_e".parse().expect("path");
        assert_eq!(
            p.0,
            vec![
                Segment::Key("controllers".into()),
                Segment::Index(0),
                Segment::Key("k_e".into())
            ]
        );
        assert_eq!(p.to_string(), "controllers[0].k_e");
        for bad in ["", ".a", "a.", "a..b", "[0]", "a[x]", "a[1", "a b"] {
            assert!(bad.parse::<KeyPath>().is_err(), "{bad:?} should not parse");
        }
    }

    #[test]
    fn overrides_set_create_and_refuse() {
        let mut d = doc("[wind]\npeak = 4.5\n[[controllers]]\nkind = \"energy\"\n");
        apply(&mut d, &"wind.peak=9".parse().expect("ov")).expect("apply");
        assert_eq!(d["wind"]["peak"].as_integer(), Some(9));
        apply(&mut d, &"reference.psi.initial=1.5".parse().expect("ov")).expect("create");
        assert_eq!(d["reference"]["psi"]["initial"].as_float(), Some(1.5));
        apply(&mut d, &"controllers[0].k_e=30.0".parse().expect("ov")).expect("index");
        assert_eq!(d["controllers"][0]["k_e"].as_float(), Some(30.0));
        let e = apply(&mut d, &"controllers[3].k_e=1".parse().expect("ov")).unwrap_err();
        assert!(e.to_string().contains("has 1 entries"), "{e}");
        let e = apply(&mut d, &"wind.peak.x=1".parse().expect("ov")).unwrap_err();
        assert!(e.to_string().contains("not a table"), "{e}");
        // The document survives a failed override intact.
        assert_eq!(d["wind"]["peak"].as_integer(), Some(9));
        assert!("wind.peak=rigid body".parse::<Override>().is_err());
        assert!("nokey".parse::<Override>().is_err());
        let o: Override = "v=[0.0, 1.0, 0.0]".parse().expect("array");
        assert_eq!(o.value.as_array().map(Vec::len), Some(3));
    }

    #[test]
    fn in_place_application_is_the_guarded_one_when_it_succeeds() {
        let base = doc("[wind]\npeak = 4.5\n[[controllers]]\nkind = \"energy\"\n");
        let ovs: Vec<Override> = ["wind.peak=9", "controllers[0].k_e=30.0", "a.b.c=1"]
            .iter()
            .map(|t| t.parse().expect("ov"))
            .collect();
        let (mut guarded, mut in_place) = (base.clone(), base.clone());
        apply_all(&mut guarded, &ovs).expect("apply");
        apply_all_in_place(&mut in_place, &ovs).expect("apply");
        assert_eq!(guarded, in_place);
        assert_eq!(in_place["a"]["b"]["c"].as_integer(), Some(1));
        let bad: Override = "controllers[3].k_e=1".parse().expect("ov");
        let e1 = apply_all(&mut guarded, std::slice::from_ref(&bad)).unwrap_err();
        let e2 = apply_all_in_place(&mut in_place, &[bad]).unwrap_err();
        assert_eq!(e1, e2);
    }
}
