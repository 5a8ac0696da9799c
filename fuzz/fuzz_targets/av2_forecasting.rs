//! Fuzz target: the av2_forecasting parser must never panic, whatever the bytes.
#![no_main]

use libfuzzer_sys::fuzz_target;
use operators::ingest::*;

fuzz_target!(init: {
    // The parser catches panics of the Arrow / Parquet decoders and turns them into errors
    // rows; libfuzzer-sys's hook would abort on the caught ones, so keep the default hook.
    // A panic that escapes the parser still aborts the run and is reported.
    let _ = std::panic::take_hook();
}, |data: &[u8]| {
    let _ = av2_forecasting::parse(data, "fuzz.parquet", "av2:fuzz");
});
