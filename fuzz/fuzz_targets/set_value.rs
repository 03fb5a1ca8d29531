//! Fuzzes the conversion behind Python's `Scenario.set` (`quadctl::scenario::host`): any
//! value graph, cycles and deep nesting included, must convert or give a typed error, never a
//! stack overflow or a panic; a converted value applied as an override to the paper's case 2
//! must give a scenario or a typed error.
#![no_main]

use libfuzzer_sys::fuzz_target;
use quadctl::scenario::host::{HostKind, HostValue, MAX_DEPTH, to_toml};
use quadctl::scenario::{Override, Scenario};

const CASE2: &str = include_str!("../../scenarios/paper-case2-wind-gust.toml");
const KEYS: [&str; 6] = [
    "wind.peak",
    "wind.direction",
    "controllers[0].k_e",
    "weights.q_diag",
    "metrics",
    "vehicle",
];

/// A node of a value graph built from the input bytes: children are indices into the arena,
/// so a list may hold one of its ancestors (a cycle).
enum Node {
    Int(i64),
    Big,
    Float(f64),
    Str(String),
    List(Vec<usize>),
    Table(Vec<(Option<String>, usize)>),
    Other,
}

struct At<'a> {
    arena: &'a [Node],
    i: usize,
}

impl<'a> HostValue for At<'a> {
    type Error = ();
    fn classify(&self) -> Result<HostKind<At<'a>>, ()> {
        let at = |i: usize| At {
            arena: self.arena,
            i: i % self.arena.len(),
        };
        Ok(match &self.arena[self.i] {
            Node::Int(v) => HostKind::Int(Ok(*v)),
            Node::Big => HostKind::Int(Err("2**80".into())),
            Node::Float(f) => HostKind::Float(*f),
            Node::Str(s) => HostKind::Str(s.clone()),
            Node::List(c) => HostKind::List(c.iter().map(|i| at(*i)).collect()),
            Node::Table(c) => HostKind::Table(
                c.iter()
                    .map(|(k, i)| (k.clone().ok_or_else(|| "int".to_string()), at(*i)))
                    .collect(),
            ),
            Node::Other => HostKind::Other("object".into()),
        })
    }
}

fn arena(data: &[u8]) -> Vec<Node> {
    let mut out = Vec::new();
    let mut it = data.chunks(3);
    while let Some(c) = it.next() {
        let (op, a, b) = (c[0], *c.get(1).unwrap_or(&0), *c.get(2).unwrap_or(&0));
        out.push(match op % 8 {
            0 => Node::Int(i64::from(a) - 128),
            1 => Node::Big,
            2 => Node::Float(f64::from(a) / (f64::from(b) + 1.0)),
            3 => Node::Str(String::from_utf8_lossy(&[a, b]).into_owned()),
            4 => Node::List((0..usize::from(a % 5)).map(|k| usize::from(b) + k).collect()),
            5 => Node::Table(
                (0..usize::from(a % 4))
                    .map(|k| (Some(format!("k{}", (usize::from(b) + k) % 7)), usize::from(b) + k))
                    .collect(),
            ),
            6 => Node::Table(vec![(None, usize::from(a))]),
            _ => Node::Other,
        });
        if out.len() >= 4096 {
            break;
        }
    }
    out
}

fuzz_target!(|data: &[u8]| {
    if data.is_empty() {
        return;
    }
    let nodes = arena(&data[1..]);
    if nodes.is_empty() {
        return;
    }
    let v = match to_toml(&At {
        arena: &nodes,
        i: 0,
    }) {
        Ok(v) => v,
        Err(e) => {
            let _ = e.to_string();
            return;
        }
    };
    // A converted value is never deeper than the limit.
    fn depth(v: &toml::Value) -> usize {
        match v {
            toml::Value::Array(a) => 1 + a.iter().map(depth).max().unwrap_or(0),
            toml::Value::Table(t) => 1 + t.values().map(depth).max().unwrap_or(0),
            _ => 0,
        }
    }
    assert!(depth(&v) <= MAX_DEPTH + 1);
    let key = KEYS[usize::from(data[0]) % KEYS.len()];
    if let Ok(o) = Override::new(key, v) {
        let base = Scenario::from_toml(CASE2).expect("case 2 is valid");
        let _ = base.with_overrides(&[o]).map_err(|e| e.to_string());
    }
});
