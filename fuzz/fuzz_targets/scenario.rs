//! Fuzzes the scenario parser and validator, and the error rendering: any input must give a
//! scenario or a typed error, never a panic.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else { return };
    match quadctl::scenario::Scenario::from_toml(text) {
        Ok(s) => {
            assert_eq!(s.designs().len(), s.controllers().len());
        }
        Err(e) => {
            let _ = quadctl::scenario::diagnostic::render("fuzz.toml", text, &e);
        }
    }
});
