//! The rules interpreter reads free text: whatever it is given (any Unicode, words of its
//! lexicon in any order, cut anywhere), it answers with an interpretation or an error, never a
//! panic. Complements the libFuzzer target `fuzz/fuzz_targets/interpret.rs`, which runs longer.

use operators::interpret::rules::interpret;
use proptest::prelude::*;

/// Pieces of real descriptions, so that the generated text reaches deep into the reading.
const PIECES: [&str; 24] = [
    "a sedan",
    "the ego",
    "V2",
    "Vehicle 1 (V1), a 2016 Nissan Altima,",
    "from the left",
    "from the right",
    "hits",
    "struck the rear of",
    "rear-ends",
    "T-bones",
    "merges",
    "the ego's left front",
    "right side",
    "at an intersection",
    "on the open road",
    "at 28 mph",
    "10 m/s",
    "20 m behind",
    "northbound",
    "westbound",
    "turns left",
    "changes lanes",
    "after 3 seconds",
    ".",
];

fn description() -> impl Strategy<Value = String> {
    let piece = prop_oneof![
        3 => proptest::sample::select(&PIECES[..]).prop_map(str::to_string),
        1 => "\\PC{0,12}",
        1 => "[éüß’“”—°½ ]{1,6}",
    ];
    proptest::collection::vec(piece, 0..24).prop_map(|pieces| pieces.join(" "))
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 2000, ..ProptestConfig::default() })]

    #[test]
    fn never_panics(text in description()) {
        let _ = interpret(&text);
    }

    #[test]
    fn never_panics_on_a_cut_description(text in description(), cut in 0usize..400) {
        let end = (0..=cut.min(text.len())).rev().find(|&i| text.is_char_boundary(i)).unwrap_or(0);
        let _ = interpret(&text[..end]);
    }
}
