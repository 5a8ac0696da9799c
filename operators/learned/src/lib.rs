//! The paper's learned scene generator (§III-A, following LCTGen; `docs/spec/lctgen.md` §4–§6)
//! in burn: its training windows from the real logs, its checkpoints, and its decoder behind the pipeline's
//! [`operators::decode::SceneDecoder`] as `generator.decoder = "learned"`.
//!
//! * [`examples`]: 5 s log windows encoded into z with the realism encoder, their region and
//!   the logged agents as targets, held out by scene in `realism`'s folds;
//! * [`model`]: the MCG map encoder, agent queries from z (sinusoids plus a learnable vector),
//!   the generative transformer and the heads (lane logits, K = 5 mixtures, K′ = 12 modes);
//! * [`checkpoint`]: what `safefusion generator train` writes (the training loop and the losses
//!   live in `train/`, so `jobs` loads a checkpoint without them);
//! * [`decoder`]: [`decoder::LearnedDecoder`], LCTGen's post-processing.
//!
//! Configs: `configs/lctgen.toml` (LCTGen's sizes), `configs/cpu.toml` (what trains here in
//! 30 minutes), `configs/tiny.toml` (the tests'). Test with `cargo test -p collisiongen-learned`
//! (units) and `cargo test -p collisiongen-train --test generator` (training and decoding end to end).

pub mod checkpoint;
pub mod config;
pub mod decoder;
pub mod examples;
pub mod init;
pub mod model;

pub use config::GeneratorConfig;
pub use decoder::LearnedDecoder;
