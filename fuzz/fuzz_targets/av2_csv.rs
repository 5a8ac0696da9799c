//! Fuzz target: the av2_csv parser must never panic, whatever the bytes.
#![no_main]

use libfuzzer_sys::fuzz_target;
use operators::ingest::*;

fuzz_target!(|data: &[u8]| {
    let _ = av2_log::parse_csv(data, "fuzz.csv", "av2_sensor:fuzz", "av2:fuzz");
});
