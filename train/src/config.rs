//! The training configuration: model sizes, optimiser, data mixing, inference weights.
//!
//! Every key has a default; a TOML file overrides any of them and unknown keys are errors that
//! name the key. `configs/cpu.toml` trains on two cores in minutes, `configs/paper.toml` has
//! Hydra-MDP's sizes (`docs/spec/hydra.md` §2, §6).

use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TrainConfig {
    pub model: ModelConfig,
    pub optim: OptimConfig,
    pub mixing: MixingConfig,
    pub data: DataConfig,
    pub inference: InferenceConfig,
    /// Seeds initialisation, batch order and the mixing draws.
    pub seed: u64,
}

impl Default for TrainConfig {
    fn default() -> Self {
        Self {
            model: ModelConfig::default(),
            optim: OptimConfig::default(),
            mixing: MixingConfig::default(),
            data: DataConfig::default(),
            inference: InferenceConfig::default(),
            seed: 7,
        }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ModelConfig {
    pub d_model: usize,
    pub d_ffn: usize,
    pub heads: usize,
    pub decoder_layers: usize,
    /// Self-attention layers over the vocabulary embedding (Hydra: 1).
    pub vocabulary_layers: usize,
    /// Hidden width of each metric head (Hydra: 1024).
    pub head_hidden: usize,
    /// Train an imitation head (the imitation + distillation baseline).
    pub imitation_head: bool,
}

impl Default for ModelConfig {
    fn default() -> Self {
        Self {
            d_model: 64,
            d_ffn: 128,
            heads: 4,
            decoder_layers: 1,
            vocabulary_layers: 1,
            head_hidden: 64,
            imitation_head: false,
        }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct OptimConfig {
    /// Peak learning rate of the cosine schedule.
    pub learning_rate: f64,
    /// The schedule's floor.
    pub min_learning_rate: f64,
    pub weight_decay: f64,
    pub batch_size: usize,
    pub epochs: usize,
    /// BCE weight per head, in the order NC, DAC, DDC, TTC, EP, C (GTRS: 3, 3, 1, 4, 2, and
    /// C from the older table, 1).
    pub metric_weights: [f64; 6],
    pub imitation_weight: f64,
    /// σ of the imitation soft target (`docs/spec/hydra.md` §4: 0.5).
    pub imitation_sigma: f64,
    /// Write a checkpoint every this many steps (and at the end).
    pub checkpoint_every: usize,
    /// Train exactly this many optimiser steps (the schedule's epochs repeated and cut); 0: as
    /// many as `epochs` make. The matched baselines use it to take SafeFusion's step count.
    pub steps: usize,
}

impl Default for OptimConfig {
    fn default() -> Self {
        Self {
            learning_rate: 1e-3,
            min_learning_rate: 1e-5,
            weight_decay: 1e-4,
            batch_size: 16,
            epochs: 8,
            metric_weights: [3.0, 3.0, 1.0, 4.0, 2.0, 1.0],
            imitation_weight: 1.0,
            imitation_sigma: 0.5,
            checkpoint_every: 200,
            steps: 0,
        }
    }
}

/// How regular and collision batches are combined (the paper's algorithm 1 and ablations).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum MixingStrategy {
    /// Each step draws a regular batch with probability p_R = r / (r + 1), else a collision
    /// batch, and weighs its loss by w_R or w_C.
    Random,
    /// One epoch is the two training sets concatenated and shuffled together.
    Concatenate,
    /// Gradients of `ratio` regular batches and one collision batch summed before each step.
    Accumulate,
    /// Regular batches only (the regular-only baselines).
    RegularOnly,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MixingConfig {
    pub strategy: MixingStrategy,
    /// Regular : collision batch ratio r (paper: 10, ablations 5 and 15).
    pub ratio: f64,
    /// Loss weights of regular and collision batches.
    pub regular_weight: f64,
    pub collision_weight: f64,
}

impl Default for MixingConfig {
    fn default() -> Self {
        Self { strategy: MixingStrategy::Random, ratio: 10.0, regular_weight: 1.0, collision_weight: 1.0 }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DataConfig {
    /// Vocabulary entries the planner scores: every ⌊k/n⌋-th entry of the run's vocabulary
    /// (all of them when it has no more).
    pub vocabulary_size: usize,
    /// Agent tokens (nearest first).
    pub max_agents: usize,
    /// Lane polyline tokens (nearest first) and points per polyline.
    pub max_polylines: usize,
    pub points_per_polyline: usize,
    /// Lanes and agents farther than this from the ego are left out, metres.
    pub radius_m: f64,
    /// How DDC's 0.5 level (a little driving in oncoming lanes) is labelled.
    pub ddc_half_level: HalfLevel,
}

/// The label of a sub-score's 0.5 level.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum HalfLevel {
    /// 0.5 stays 0.5, a soft BCE target: the paper's total multiplies by DDC, so a 0.5 halves
    /// the score and σ(DDC) should learn to say so (the default).
    Keep,
    /// 0.5 becomes 0, as Hydra binarises NC and DDC (NAVSIM v1.1's total does not charge DDC).
    Zero,
}

impl Default for DataConfig {
    fn default() -> Self {
        Self {
            vocabulary_size: 256,
            max_agents: 16,
            max_polylines: 32,
            points_per_polyline: 10,
            radius_m: 60.0,
            ddc_half_level: HalfLevel::Keep,
        }
    }
}

/// Weights of the inference-time score (`docs/spec/hydra.md` §5): the planner picks the entry with the
/// largest `w_nc·log σ(NC) + w_dac·log σ(DAC) + w_ddc·log σ(DDC) + w_agg·log(c_ttc·σ(TTC) +
/// c_ep·σ(EP) + c_c·σ(C)) + w_im·log softmax(imitation)`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct InferenceConfig {
    pub w_nc: f64,
    pub w_dac: f64,
    pub w_ddc: f64,
    pub w_agg: f64,
    pub w_imitation: f64,
    pub c_ttc: f64,
    pub c_ep: f64,
    pub c_c: f64,
}

impl Default for InferenceConfig {
    fn default() -> Self {
        // DDC weighs as NC and DAC do: the paper's total multiplies all three, so driving into
        // oncoming lanes costs as much as leaving the road.
        Self { w_nc: 1.0, w_dac: 1.0, w_ddc: 1.0, w_agg: 3.0, w_imitation: 0.1, c_ttc: 5.0, c_ep: 5.0, c_c: 2.0 }
    }
}

impl TrainConfig {
    pub fn from_toml(text: &str, origin: &str) -> anyhow::Result<Self> {
        let config: Self = toml::from_str(text)
            .map_err(|e| anyhow::anyhow!("{origin}: {e}(every key is listed in train/README.md)"))?;
        config.validate().map_err(|e| anyhow::anyhow!("{origin}: {e}"))?;
        Ok(config)
    }

    pub fn load(path: &std::path::Path) -> anyhow::Result<Self> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| anyhow::anyhow!("cannot read the config {}: {e}", path.display()))?;
        Self::from_toml(&text, &path.display().to_string())
    }

    /// Applies `section.key=value` overrides, as in `--set optim.epochs=2`.
    pub fn with_overrides(self, overrides: &[String]) -> anyhow::Result<Self> {
        let mut value = toml::Value::try_from(&self)?;
        for item in overrides {
            let (key, raw) =
                item.split_once('=').ok_or_else(|| anyhow::anyhow!("`--set {item}`: write it as section.key=value"))?;
            let parsed: toml::Value = toml::from_str::<toml::Table>(&format!("v = {raw}"))
                .map(|mut t| t.remove("v").unwrap())
                .unwrap_or_else(|_| toml::Value::String(raw.to_string()));
            let mut slot = &mut value;
            for part in key.split('.') {
                slot = slot
                    .as_table_mut()
                    .and_then(|t| t.get_mut(part))
                    .ok_or_else(|| anyhow::anyhow!("`--set {item}`: there is no key `{key}`"))?;
            }
            *slot = parsed;
        }
        let config: Self = value.try_into().map_err(|e| anyhow::anyhow!("--set: {e}"))?;
        config.validate()?;
        Ok(config)
    }

    pub fn validate(&self) -> anyhow::Result<()> {
        let m = &self.model;
        anyhow::ensure!(m.d_model > 0 && m.heads > 0, "model.d_model and model.heads must be positive");
        anyhow::ensure!(
            m.d_model.is_multiple_of(m.heads),
            "model.d_model ({}) must be a multiple of model.heads ({})",
            m.d_model,
            m.heads
        );
        anyhow::ensure!(self.optim.batch_size > 0, "optim.batch_size must be positive");
        anyhow::ensure!(self.optim.learning_rate > 0.0, "optim.learning_rate must be positive");
        anyhow::ensure!(self.mixing.ratio > 0.0, "mixing.ratio must be positive");
        anyhow::ensure!(self.data.vocabulary_size > 0, "data.vocabulary_size must be positive");
        anyhow::ensure!(self.data.points_per_polyline >= 2, "data.points_per_polyline must be at least 2");
        anyhow::ensure!(self.optim.imitation_sigma > 0.0, "optim.imitation_sigma must be positive");
        Ok(())
    }

    /// Learning rate at `step` of `total`: cosine annealing from the peak to the floor.
    pub fn learning_rate(&self, step: usize, total: usize) -> f64 {
        let progress = if total <= 1 { 0.0 } else { (step as f64 / (total - 1) as f64).min(1.0) };
        let (peak, floor) = (self.optim.learning_rate, self.optim.min_learning_rate);
        floor + 0.5 * (peak - floor) * (1.0 + (std::f64::consts::PI * progress).cos())
    }
}
