//! Fuzz target: the lanelet2 parser must never panic, whatever the bytes.
#![no_main]

use libfuzzer_sys::fuzz_target;
use operators::ingest::*;

fuzz_target!(|data: &[u8]| {
    let _ = lanelet2::parse(data, "fuzz.osm");
});
