//! The generator's configuration: model sizes, optimiser, training windows.
//!
//! Every key has a default (the CPU-sized model); a TOML file overrides any of them and unknown
//! keys are errors that name the key. `configs/lctgen.toml` has LCTGen's own sizes and schedule
//! (`docs/spec/lctgen.md` §0, §4, §5), `configs/cpu.toml` what trains on two cores in minutes.

use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GeneratorConfig {
    pub model: ModelConfig,
    pub optim: OptimConfig,
    pub data: DataConfig,
    /// Seeds initialisation and batch order.
    pub seed: u64,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ModelConfig {
    /// Width of the map encoder's vectors and context (LCTGen: 256); the transformer's width is
    /// twice it (vector feature and context concatenated).
    pub hidden: usize,
    pub heads: usize,
    pub ffn: usize,
    pub decoder_layers: usize,
    /// MCG blocks of the map encoder (LCTGen: 5).
    pub mcg_blocks: usize,
    /// Agent queries, the ego included (LCTGen: 32, z's row count).
    pub queries: usize,
    /// Lane vectors of a region the model reads (LCTGen: 384).
    pub lanes: usize,
    /// Components of each attribute mixture (K = 5).
    pub mixtures: usize,
    /// Motion modes (K′ = 12).
    pub motion_modes: usize,
}

impl Default for ModelConfig {
    fn default() -> Self {
        Self {
            hidden: 64,
            heads: 4,
            ffn: 256,
            decoder_layers: 1,
            mcg_blocks: 3,
            queries: 32,
            lanes: 384,
            mixtures: 5,
            motion_modes: 12,
        }
    }
}

impl ModelConfig {
    /// The transformer's width.
    pub fn d_model(&self) -> usize {
        2 * self.hidden
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct OptimConfig {
    pub learning_rate: f64,
    pub weight_decay: f64,
    pub batch_size: usize,
    pub epochs: usize,
    /// The learning rate falls ×0.1 after these fractions of the epochs (LCTGen: epochs 70 and
    /// 90 of 100).
    pub decay_at: Vec<f64>,
    /// Weight of the motion loss (LCTGen: 0.1) and of its mode cross-entropy inside it (0.1).
    pub motion_weight: f64,
    pub motion_mode_weight: f64,
    /// Write a checkpoint every this many steps (and at the end).
    pub checkpoint_every: usize,
}

impl Default for OptimConfig {
    fn default() -> Self {
        Self {
            learning_rate: 1e-3,
            weight_decay: 4e-4,
            batch_size: 64,
            epochs: 18,
            decay_at: vec![0.7, 0.9],
            motion_weight: 0.1,
            motion_mode_weight: 0.1,
            checkpoint_every: 200,
        }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DataConfig {
    /// A training window starts every this many steps of a log (50: LCTGen's disjoint windows).
    pub stride_steps: usize,
    /// Vehicles each window is seen from (the log's ego first, then vehicles observed
    /// throughout), as `collisiongen realism --viewpoints` does.
    pub viewpoints: usize,
    /// Scenes are dealt into this many folds by a hash of their id (as `realism` deals them);
    /// the windows of `held_out_fold` are left out of training. `None` trains on every scene.
    pub folds: u64,
    pub held_out_fold: Option<u64>,
    /// An agent farther than this from every lane vector's midpoint is no training target
    /// (LCTGen's `THRES`: 5 m).
    pub lane_snap_m: f64,
}

impl Default for DataConfig {
    fn default() -> Self {
        Self { stride_steps: 10, viewpoints: 16, folds: 5, held_out_fold: Some(0), lane_snap_m: 5.0 }
    }
}

impl GeneratorConfig {
    /// The configuration of a TOML file (defaults for what it leaves out).
    pub fn from_toml(text: &str) -> anyhow::Result<Self> {
        let config: Self = toml::from_str(text)?;
        config.validate()?;
        Ok(config)
    }

    pub fn validate(&self) -> anyhow::Result<()> {
        let m = &self.model;
        anyhow::ensure!(m.hidden > 0 && m.ffn > 0 && m.decoder_layers > 0, "model sizes must be positive");
        anyhow::ensure!(
            m.heads > 0 && m.d_model().is_multiple_of(m.heads),
            "model.heads = {} must divide the transformer width 2 × hidden = {}",
            m.heads,
            m.d_model()
        );
        anyhow::ensure!(
            (1..=operators::z::MAX_AGENTS).contains(&m.queries),
            "model.queries = {}: z has at most {} rows",
            m.queries,
            operators::z::MAX_AGENTS
        );
        anyhow::ensure!(
            m.lanes > 0 && m.mixtures > 0 && m.motion_modes > 0,
            "model.lanes, mixtures, motion_modes must be positive"
        );
        let o = &self.optim;
        anyhow::ensure!(o.learning_rate.is_finite() && o.learning_rate > 0.0, "optim.learning_rate must be positive");
        anyhow::ensure!(o.batch_size > 0 && o.epochs > 0, "optim.batch_size and optim.epochs must be positive");
        anyhow::ensure!(
            o.decay_at.iter().all(|f| (0.0..=1.0).contains(f)),
            "optim.decay_at: fractions of the epochs, in [0, 1]"
        );
        let d = &self.data;
        anyhow::ensure!(
            d.stride_steps > 0 && d.viewpoints > 0,
            "data.stride_steps and data.viewpoints must be positive"
        );
        if let Some(fold) = d.held_out_fold {
            anyhow::ensure!(
                fold < d.folds,
                "data.held_out_fold = {fold}: there are {} folds (0 … {})",
                d.folds,
                d.folds.saturating_sub(1)
            );
        }
        Ok(())
    }

    /// The learning rate of an epoch: the peak, ×0.1 after each `decay_at` fraction passed.
    pub fn learning_rate(&self, epoch: usize) -> f64 {
        let passed = self.optim.decay_at.iter().filter(|f| epoch as f64 >= *f * self.optim.epochs as f64).count();
        self.optim.learning_rate * 0.1f64.powi(passed as i32)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_shipped_configs_parse_and_unknown_keys_are_named() {
        for file in ["configs/cpu.toml", "configs/lctgen.toml", "configs/tiny.toml"] {
            let text = std::fs::read_to_string(std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join(file)).unwrap();
            GeneratorConfig::from_toml(&text).unwrap_or_else(|e| panic!("{file}: {e}"));
        }
        let error = GeneratorConfig::from_toml("[model]\nhiden = 3\n").unwrap_err().to_string();
        assert!(error.contains("hiden"), "{error}");
        let error = GeneratorConfig::from_toml("[model]\nhidden = 10\nheads = 3\n").unwrap_err().to_string();
        assert!(error.contains("heads"), "{error}");
    }

    #[test]
    fn the_defaults_are_the_cpu_config() {
        let text =
            std::fs::read_to_string(std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("configs/cpu.toml")).unwrap();
        assert_eq!(GeneratorConfig::from_toml(&text).unwrap(), GeneratorConfig::default());
    }

    #[test]
    fn the_learning_rate_steps_down_as_lctgen_schedules_it() {
        let mut config = GeneratorConfig::default();
        config.optim.epochs = 100;
        config.optim.learning_rate = 3e-4;
        assert_eq!(config.learning_rate(0), 3e-4);
        assert!((config.learning_rate(70) - 3e-5).abs() < 1e-12);
        assert!((config.learning_rate(95) - 3e-6).abs() < 1e-12);
    }
}
