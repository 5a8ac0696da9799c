//! Fuzz target: the av2_forecasting parser must never panic, whatever the bytes.
#![no_main]

use libfuzzer_sys::fuzz_target;
use operators::ingest::*;

static QUIET_HOOK: std::sync::Once = std::sync::Once::new();

fuzz_target!(|data: &[u8]| {
    // The parser catches panics of the Arrow / Parquet decoders and turns them into errors
    // rows; libfuzzer-sys's hook would abort on those caught panics, so replace it (once, on the
    // first input, after libfuzzer-sys installed it). A panic that escapes the parser still
    // unwinds into libfuzzer-sys, which aborts and reports it.
    QUIET_HOOK.call_once(|| std::panic::set_hook(Box::new(|_| {})));
    let _ = av2_forecasting::parse(data, "fuzz.parquet", "av2:fuzz");
});
