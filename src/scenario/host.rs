//! Values of a host language (Python, in the bindings) converted to TOML values for overrides
//! (`Scenario.set`), with the limits a hostile value needs: a nesting depth (which also stops
//! a list or dict that contains itself), 64-bit integers, string table keys, and a total number
//! of values.
//!
//! The host implements [`HostValue`] for its objects; [`to_toml`] does the walk, so the rules
//! are written (and fuzzed, `fuzz/fuzz_targets/set_value.rs`) once.

use thiserror::Error;
use toml::Value;

/// The deepest nesting of lists and tables a value may have (a scenario's deepest, a matrix of
/// weights, is 3).
pub const MAX_DEPTH: usize = 32;

/// The most values (leaves and containers) one converted value may hold.
pub const MAX_VALUES: usize = 1_000_000;

/// What a host value is, one level deep.
pub enum HostKind<V> {
    /// A boolean.
    Bool(bool),
    /// An integer; `None` when it does not fit 64 bits (its text given).
    Int(Result<i64, String>),
    /// A float.
    Float(f64),
    /// A string.
    Str(String),
    /// A sequence (list, tuple, array).
    List(Vec<V>),
    /// A mapping, with each key as a string or, when it is not one, its type's name.
    Table(Vec<(Result<String, String>, V)>),
    /// Anything else, named by its type.
    Other(String),
}

/// A value of the host language.
pub trait HostValue: Sized {
    /// The host's own error (for example a Python exception raised while iterating).
    type Error;
    /// What the value is.
    fn classify(&self) -> Result<HostKind<Self>, Self::Error>;
}

/// Why a host value cannot become a TOML value.
#[derive(Debug, Error)]
pub enum HostError<E> {
    /// Nested deeper than [`MAX_DEPTH`] (or a list or table that contains itself).
    #[error(
        "value at `{path}` is nested deeper than {MAX_DEPTH} levels (a list or dict that contains itself?)"
    )]
    TooDeep {
        /// Where, as `value[0][1]["k"]`.
        path: String,
    },
    /// More than [`MAX_VALUES`] values.
    #[error("the value holds more than {MAX_VALUES} items")]
    TooLarge,
    /// An integer outside 64 bits.
    #[error("integer {text} at `{path}` does not fit a TOML integer (64 bits)")]
    BigInt {
        /// Where.
        path: String,
        /// Its text.
        text: String,
    },
    /// A table key that is not a string.
    #[error("table keys must be str; `{path}` has a key of type {found}")]
    Key {
        /// Where.
        path: String,
        /// The key's type.
        found: String,
    },
    /// A value of a type TOML has no counterpart for.
    #[error(
        "cannot convert a {found} at `{path}` to a TOML value (use bool, int, float, str, list or dict)"
    )]
    Unsupported {
        /// Where.
        path: String,
        /// Its type.
        found: String,
    },
    /// The host failed.
    #[error("the host failed")]
    Host(E),
}

/// Converts `v` to a TOML value, refusing what [`HostError`] lists. The walk is iterative in
/// spirit and bounded: its recursion depth is at most [`MAX_DEPTH`].
pub fn to_toml<V: HostValue>(v: &V) -> Result<Value, HostError<V::Error>> {
    let mut budget = MAX_VALUES;
    walk(v, 0, &mut String::from("value"), &mut budget)
}

fn walk<V: HostValue>(
    v: &V,
    depth: usize,
    path: &mut String,
    budget: &mut usize,
) -> Result<Value, HostError<V::Error>> {
    if *budget == 0 {
        return Err(HostError::TooLarge);
    }
    *budget -= 1;
    match v.classify().map_err(HostError::Host)? {
        HostKind::Bool(b) => Ok(Value::Boolean(b)),
        HostKind::Int(Ok(i)) => Ok(Value::Integer(i)),
        HostKind::Int(Err(text)) => Err(HostError::BigInt {
            path: path.clone(),
            text,
        }),
        HostKind::Float(f) => Ok(Value::Float(f)),
        HostKind::Str(s) => Ok(Value::String(s)),
        HostKind::Other(found) => Err(HostError::Unsupported {
            path: path.clone(),
            found,
        }),
        HostKind::List(items) => {
            if depth >= MAX_DEPTH {
                return Err(HostError::TooDeep { path: path.clone() });
            }
            let mut out = Vec::with_capacity(items.len().min(*budget));
            for (i, item) in items.iter().enumerate() {
                let len = path.len();
                path.push_str(&format!("[{i}]"));
                let r = walk(item, depth + 1, path, budget);
                path.truncate(len);
                out.push(r?);
            }
            Ok(Value::Array(out))
        }
        HostKind::Table(entries) => {
            if depth >= MAX_DEPTH {
                return Err(HostError::TooDeep { path: path.clone() });
            }
            let mut t = toml::Table::new();
            for (k, item) in &entries {
                let key = k.as_ref().map_err(|found| HostError::Key {
                    path: path.clone(),
                    found: found.clone(),
                })?;
                let len = path.len();
                path.push_str(&format!("[{key:?}]"));
                let r = walk(item, depth + 1, path, budget);
                path.truncate(len);
                t.insert(key.clone(), r?);
            }
            Ok(Value::Table(t))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::rc::Rc;

    /// A host value tree, possibly cyclic through `Rc` (a list that holds itself).
    #[derive(Clone)]
    enum T {
        I(i64),
        Big,
        S(&'static str),
        L(Rc<std::cell::RefCell<Vec<T>>>),
        D(Vec<(Result<String, String>, T)>),
        Fn,
    }

    impl HostValue for T {
        type Error = ();
        fn classify(&self) -> Result<HostKind<T>, ()> {
            Ok(match self {
                T::I(i) => HostKind::Int(Ok(*i)),
                T::Big => HostKind::Int(Err("2**70".into())),
                T::S(s) => HostKind::Str(s.to_string()),
                T::L(l) => HostKind::List(l.borrow().clone()),
                T::D(d) => HostKind::Table(d.clone()),
                T::Fn => HostKind::Other("function".into()),
            })
        }
    }

    fn list(v: Vec<T>) -> T {
        T::L(Rc::new(std::cell::RefCell::new(v)))
    }

    #[test]
    fn plain_values_convert() {
        let v = list(vec![
            T::I(1),
            T::S("a"),
            T::D(vec![(Ok("k".into()), T::I(2))]),
        ]);
        let t = to_toml(&v).unwrap();
        assert_eq!(t.to_string(), r#"[1, "a", { k = 2 }]"#);
    }

    #[test]
    fn a_list_that_holds_itself_is_refused_not_a_stack_overflow() {
        let v = list(vec![T::I(1)]);
        if let T::L(inner) = &v {
            inner.borrow_mut().push(v.clone());
        }
        let e = to_toml(&v).unwrap_err();
        assert!(matches!(e, HostError::TooDeep { .. }), "{e}");
        // Break the cycle so the test does not leak.
        if let T::L(inner) = &v {
            inner.borrow_mut().clear();
        }
    }

    #[test]
    fn deep_nesting_stops_at_the_limit() {
        let mut v = T::I(0);
        for _ in 0..MAX_DEPTH {
            v = list(vec![v]);
        }
        assert!(to_toml(&v).is_ok(), "{MAX_DEPTH} levels are allowed");
        let mut deep = T::I(0);
        for _ in 0..20_000 {
            deep = list(vec![deep]);
        }
        let e = to_toml(&deep).unwrap_err();
        assert!(e.to_string().contains("deeper than 32"), "{e}");
    }

    #[test]
    fn bad_leaves_name_their_place() {
        let v = list(vec![T::I(1), T::D(vec![(Ok("a".into()), T::Big)])]);
        let e = to_toml(&v).unwrap_err().to_string();
        assert!(e.contains(r#"value[1]["a"]"#) && e.contains("2**70"), "{e}");
        let v = T::D(vec![(Err("int".into()), T::I(1))]);
        assert!(to_toml(&v).unwrap_err().to_string().contains("type int"));
        let v = list(vec![T::Fn]);
        assert!(
            to_toml(&v)
                .unwrap_err()
                .to_string()
                .contains("function at `value[0]`")
        );
    }
}
