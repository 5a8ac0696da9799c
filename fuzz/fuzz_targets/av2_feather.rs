//! Fuzz target: the av2_feather parser must never panic, whatever the bytes.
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
    let poses = std::collections::HashMap::new();
    let _ = av2_log::parse_ego_poses(data, "fuzz.feather");
    let _ = av2_log::parse_feather(data, "fuzz.feather", &poses, "av2_sensor:fuzz", "av2:fuzz");
});
