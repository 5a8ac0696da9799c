//! Fuzz target: the rules interpreter must never panic, whatever the text (any UTF-8; the
//! other bytes cannot reach it, as prompts are read as strings).
#![no_main]

use libfuzzer_sys::fuzz_target;
use operators::interpret::rules::interpret;

fuzz_target!(|data: &[u8]| {
    if let Ok(text) = std::str::from_utf8(data) {
        let _ = interpret(text);
    }
});
