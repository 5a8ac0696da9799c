//! Fuzz target: the commonroad parser must never panic, whatever the bytes.
#![no_main]

use libfuzzer_sys::fuzz_target;
use operators::ingest::*;

fuzz_target!(|data: &[u8]| {
    let _ = commonroad::parse(data, "fuzz.xml");
});
