//! Fuzz target: the av2_map parser must never panic, whatever the bytes.
#![no_main]

use libfuzzer_sys::fuzz_target;
use operators::ingest::*;

fuzz_target!(|data: &[u8]| {
    let _ = av2_map::parse(data, "fuzz.json", "av2:fuzz");
});
