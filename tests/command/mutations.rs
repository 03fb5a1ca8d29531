//! Random mutations of the shipped scenario files never panic the parser and validator: the
//! result is always a scenario or a typed error, and an error renders with its place.

use crate::common::{CASE1, CASE2};
use proptest::prelude::*;
use quadctl::scenario::Scenario;

const FILES: [&str; 2] = [CASE1, CASE2];

#[derive(Debug, Clone)]
enum Mutation {
    DeleteLine(usize),
    DuplicateLine(usize),
    ReplaceValue(usize, String),
    InsertBytes(usize, Vec<u8>),
    Truncate(usize),
}

fn mutation() -> impl Strategy<Value = Mutation> {
    let values = prop_oneof![
        Just("nan".to_string()),
        Just("-inf".to_string()),
        Just("0".to_string()),
        Just("-1.0".to_string()),
        Just("1e308".to_string()),
        Just("\"text\"".to_string()),
        Just("true".to_string()),
        Just("[]".to_string()),
        Just("[1.0, [2.0]]".to_string()),
        Just("{ a = 1 }".to_string()),
        Just("1979-05-27".to_string()),
        Just("18446744073709551615".to_string()),
        Just("-5".to_string()),
        (-1e6f64..1e6).prop_map(|v| format!("{v}")),
    ];
    prop_oneof![
        (0usize..200).prop_map(Mutation::DeleteLine),
        (0usize..200).prop_map(Mutation::DuplicateLine),
        (0usize..200, values).prop_map(|(l, v)| Mutation::ReplaceValue(l, v)),
        (0usize..10_000, proptest::collection::vec(any::<u8>(), 1..8))
            .prop_map(|(at, b)| Mutation::InsertBytes(at, b)),
        (0usize..10_000).prop_map(Mutation::Truncate),
    ]
}

fn apply(text: &str, m: &Mutation) -> String {
    let lines: Vec<&str> = text.lines().collect();
    let n = lines.len().max(1);
    match m {
        Mutation::DeleteLine(l) => lines
            .iter()
            .enumerate()
            .filter(|(i, _)| *i != l % n)
            .map(|(_, s)| *s)
            .collect::<Vec<_>>()
            .join("\n"),
        Mutation::DuplicateLine(l) => {
            let mut v: Vec<&str> = lines.clone();
            if let Some(line) = lines.get(l % n) {
                v.insert(l % n, line);
            }
            v.join("\n")
        }
        Mutation::ReplaceValue(l, val) => lines
            .iter()
            .enumerate()
            .map(|(i, s)| match (i == l % n, s.find('=')) {
                (true, Some(eq)) => format!("{} {val}", &s[..=eq]),
                _ => s.to_string(),
            })
            .collect::<Vec<_>>()
            .join("\n"),
        Mutation::InsertBytes(at, b) => {
            let mut bytes = text.as_bytes().to_vec();
            let at = at % (bytes.len() + 1);
            bytes.splice(at..at, b.iter().copied());
            String::from_utf8_lossy(&bytes).into_owned()
        }
        Mutation::Truncate(at) => {
            let bytes = text.as_bytes();
            String::from_utf8_lossy(&bytes[..at % (bytes.len() + 1)]).into_owned()
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(2000))]
    #[test]
    fn mutated_scenarios_parse_or_fail_cleanly(which in 0usize..2, muts in proptest::collection::vec(mutation(), 1..4)) {
        let mut text = FILES[which].to_string();
        for m in &muts {
            text = apply(&text, m);
        }
        match Scenario::from_toml(&text) {
            Ok(s) => {
                // A valid scenario has designed every controller it lists.
                prop_assert_eq!(s.designs().len(), s.controllers().len());
                prop_assert!(!s.designs().is_empty());
            }
            Err(e) => {
                let rendered = quadctl::scenario::diagnostic::render("mutated.toml", &text, &e);
                prop_assert!(rendered.contains("mutated.toml:"), "{rendered}");
            }
        }
    }
}

/// Every input the fuzzer ever crashed on (committed under `tests/fuzz-crashes/`) now parses
/// or fails with a typed error.
#[test]
fn fuzz_crash_inputs_are_handled() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fuzz-crashes");
    // The folder is part of the repository (its README explains it): a missing folder is a
    // broken checkout, not a pass.
    let entries = std::fs::read_dir(&dir).expect("tests/fuzz-crashes exists");
    let mut replayed = 0usize;
    let mut seen_readme = false;
    for entry in entries.flatten() {
        let path = entry.path();
        if path.extension().is_some_and(|e| e == "md") {
            seen_readme = true;
            continue;
        }
        replayed += 1;
        let bytes = std::fs::read(&path).unwrap();
        let text = String::from_utf8_lossy(&bytes);
        if let Err(e) = Scenario::from_toml(&text) {
            let r = quadctl::scenario::diagnostic::render("crash.toml", &text, &e);
            assert!(r.contains("crash.toml"), "{r}");
        }
    }
    assert!(seen_readme, "tests/fuzz-crashes/README.md is missing");
    eprintln!("replayed {replayed} fuzz crash inputs");
}
