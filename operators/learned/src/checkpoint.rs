//! A generator checkpoint as `safefusion generator train` writes it, and loading it.
//!
//! ```text
//! CHECKPOINT/
//!   config.toml                      the resolved configuration
//!   model.bpk                        burnpack: the generator's parameters
//!   optimizer.bpk                    AdamW's moments (for resuming)
//!   state.json                       steps, data digest, windows ([`CheckpointState`])
//!   generator_training_log.parquet   one row per optimiser step (`schemas::GeneratorTrainingLogRow`)
//! ```

use std::path::Path;

use anyhow::{Context, Result};
use burn::module::Module;
use burn::tensor::Device;
use serde::{Deserialize, Serialize};

use crate::config::GeneratorConfig;
use crate::model::Generator;

/// What sits beside a checkpoint's weights.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CheckpointState {
    /// Optimiser steps taken, and planned.
    pub step: usize,
    pub total_steps: usize,
    pub config: GeneratorConfig,
    /// Where the windows came from and their digest ([`crate::examples::window_set`]).
    pub data_location: String,
    pub data_digest: String,
    pub train_windows: usize,
}

pub fn read_state(checkpoint: &Path) -> Result<CheckpointState> {
    let path = checkpoint.join("state.json");
    let text = std::fs::read_to_string(&path).with_context(|| {
        format!(
            "{} is no generator checkpoint (no {}): train one with `safefusion generator train`",
            checkpoint.display(),
            path.display()
        )
    })?;
    serde_json::from_str(&text).with_context(|| format!("{} is not a generator checkpoint state", path.display()))
}

/// The generator of a checkpoint, on `device`.
pub fn load(checkpoint: &Path, device: &Device) -> Result<(Generator, CheckpointState)> {
    let state = read_state(checkpoint)?;
    let generator = Generator::for_loading(&state.config.model, device)
        .try_load_file(checkpoint.join("model.bpk"))
        .map_err(|e| anyhow::anyhow!("{}: {e}", checkpoint.display()))?;
    Ok((generator, state))
}
