//! Fuzzes the study-file parser, its validation and resolution against the paper's case 2, and
//! the error rendering: any input must give a study or a typed error, never a panic.
#![no_main]

use libfuzzer_sys::fuzz_target;
use std::sync::OnceLock;

static BASE: OnceLock<Option<quadctl::scenario::Scenario>> = OnceLock::new();

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else { return };
    let base = BASE.get_or_init(|| {
        quadctl::scenario::Scenario::from_toml(quadctl::reproduce::CASE2_TOML).ok()
    });
    let Some(base) = base else { return };
    match quadctl::study::StudyFile::parse(text) {
        Ok(file) => match file.validate() {
            Ok(()) => {
                let _ = quadctl::study::Study::resolve("fuzz.toml", file, base);
            }
            Err(e) => {
                let _ = quadctl::scenario::diagnostic::render("fuzz.toml", text, &e);
            }
        },
        Err(e) => {
            let _ = quadctl::scenario::diagnostic::render("fuzz.toml", text, &e);
        }
    }
});
