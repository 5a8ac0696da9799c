//! Fuzz target: the av2_forecasting parser must never panic, whatever the bytes.
#![no_main]

use libfuzzer_sys::fuzz_target;
use operators::ingest::*;

fuzz_target!(|data: &[u8]| {
    let _ = av2_forecasting::parse(data, "fuzz.parquet", "av2:fuzz");
});
