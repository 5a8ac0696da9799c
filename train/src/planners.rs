//! Planners evaluated side by side: the learned planner, PDM-Closed, IDM and constant velocity.
//!
//! Each outputs 40 poses (x, y, heading) at 0.1 … 4.0 s in the ego's rear-axle frame at the
//! scene's start, the format of a NAVSIM agent's trajectory and of a vocabulary entry.

use std::path::Path;

use anyhow::Result;
use burn::tensor::Device;
use operators::pdm_scene::MapContext;
use pdm::pdm_closed::{PdmClosedConfig, idm_planner};
use pdm::scene::{Proposal, Scene, to_proposal};
use pdm::state::idx;

use crate::batch::inputs;
use crate::config::InferenceConfig;
use crate::data::Vocabulary;
use crate::features::{Tokens, tokens};
use crate::model::Planner as Model;
use crate::run::{CheckpointState, load_planner};

/// A scene to plan on, with its map's lanes for the learned planner's tokens.
pub struct PlanningScene<'a> {
    pub scene: &'a Scene,
    pub map: &'a MapContext<'a>,
}

/// What a planner drives.
#[derive(Debug, Clone, PartialEq)]
#[allow(clippy::large_enum_variant)] // one per planner and scene; boxing buys nothing
pub enum Trajectory {
    Poses(Proposal),
    /// PDM-Closed's own trajectory: the evaluation's reference, scored as NAVSIM scores its
    /// reference row (tracked from PDM-Closed's 0.1 s states, not from poses re-derived from them).
    PdmClosedReference,
}

/// A planner's output on one scene.
#[derive(Debug, Clone, PartialEq)]
pub struct Plan {
    pub trajectory: Trajectory,
    /// The vocabulary entry (a learned planner's choice).
    pub vocabulary_entry: Option<u32>,
}

pub trait Planner: Sync {
    /// The `planner` column of `evaluations`.
    fn name(&self) -> String;
    /// Plans every scene (a learned planner batches them).
    fn plan(&self, scenes: &[PlanningScene]) -> Vec<Plan>;
}

pub struct PdmClosed;
pub struct Idm;
pub struct ConstantVelocity;

impl Planner for PdmClosed {
    fn name(&self) -> String {
        "pdm_closed".into()
    }
    fn plan(&self, scenes: &[PlanningScene]) -> Vec<Plan> {
        scenes.iter().map(|_| Plan { trajectory: Trajectory::PdmClosedReference, vocabulary_entry: None }).collect()
    }
}

impl Planner for Idm {
    fn name(&self) -> String {
        "idm".into()
    }
    fn plan(&self, scenes: &[PlanningScene]) -> Vec<Plan> {
        use rayon::prelude::*;
        scenes
            .par_iter()
            .map(|s| {
                let states = idm_planner(s.scene, &PdmClosedConfig::default());
                Plan { trajectory: Trajectory::Poses(to_proposal(&s.scene.ego, &states)), vocabulary_entry: None }
            })
            .collect()
    }
}

impl Planner for ConstantVelocity {
    fn name(&self) -> String {
        "constant_velocity".into()
    }
    /// Straight ahead at the current speed, as NAVSIM's `ConstantVelocityAgent`.
    fn plan(&self, scenes: &[PlanningScene]) -> Vec<Plan> {
        scenes
            .iter()
            .map(|s| {
                let speed = s.scene.ego[idx::VX].hypot(s.scene.ego[idx::VY]);
                let proposal = std::array::from_fn(|t| [speed * 0.1 * (t + 1) as f64, 0.0, 0.0]);
                Plan { trajectory: Trajectory::Poses(proposal), vocabulary_entry: None }
            })
            .collect()
    }
}

/// The trained planner: picks the vocabulary entry with the best weighted log-score.
pub struct Learned {
    pub name: String,
    pub model: Model,
    pub state: CheckpointState,
    pub vocabulary: Vocabulary,
    pub inference: InferenceConfig,
    device: Device,
    vocabulary_features: burn::tensor::Tensor<2>,
}

impl Learned {
    /// The planner of a run, checked against the vocabulary of the data it plans on.
    pub fn load(run: &Path, name: &str, vocabulary: Vocabulary) -> Result<Self> {
        let device = crate::run::device();
        let (model, state) = load_planner(run, &device)?;
        anyhow::ensure!(
            state.vocabulary_id == vocabulary.vocabulary_id && state.vocabulary_entries == vocabulary.entries,
            "{} was trained on vocabulary {} ({} entries); this output's is {} ({} entries)",
            run.display(),
            state.vocabulary_id,
            state.vocabulary_entries.len(),
            vocabulary.vocabulary_id,
            vocabulary.len()
        );
        let inference = state.config.inference.clone();
        Ok(Self::new(name, model, state, vocabulary, inference, device))
    }

    pub fn new(
        name: &str,
        model: Model,
        state: CheckpointState,
        vocabulary: Vocabulary,
        inference: InferenceConfig,
        device: Device,
    ) -> Self {
        let vocabulary_features = crate::batch::vocabulary(&vocabulary.poses, &device);
        Self { name: name.to_string(), model, state, vocabulary, inference, device, vocabulary_features }
    }

    /// Raw logits for scenes' tokens: `[B × 6 × k]` and the imitation logits `[B × k]` if any.
    pub fn logits(&self, tokens: &[&Tokens]) -> (Vec<f32>, Option<Vec<f32>>) {
        let batch = inputs(tokens, &self.state.config.data, &self.device);
        let outputs = self.model.forward(batch, self.vocabulary_features.clone());
        let metric = outputs.metric_logits.into_data().try_to_vec::<f32>().expect("f32 logits");
        let imitation = outputs.imitation_logits.map(|t| t.into_data().try_to_vec::<f32>().expect("f32 logits"));
        (metric, imitation)
    }

    /// The entry index (into this planner's vocabulary) with the best inference score.
    pub fn select(&self, metric: &[f32], imitation: Option<&[f32]>) -> usize {
        let k = self.vocabulary.len();
        let w = &self.inference;
        let log_sigmoid = |x: f32| -> f64 {
            let x = x as f64;
            -((-x.abs()).exp().ln_1p()) + x.min(0.0)
        };
        let sigmoid = |x: f32| 1.0 / (1.0 + (-(x as f64)).exp());
        let log_softmax: Option<Vec<f64>> = imitation.map(|o| {
            let max = o.iter().copied().fold(f32::NEG_INFINITY, f32::max) as f64;
            let total: f64 = o.iter().map(|&v| (v as f64 - max).exp()).sum();
            o.iter().map(|&v| v as f64 - max - total.ln()).collect()
        });
        let head = |m: usize, i: usize| metric[m * k + i];
        let score = |i: usize| {
            let weighted = w.c_ttc * sigmoid(head(3, i)) + w.c_ep * sigmoid(head(4, i)) + w.c_c * sigmoid(head(5, i));
            w.w_nc * log_sigmoid(head(0, i))
                + w.w_dac * log_sigmoid(head(1, i))
                + w.w_ddc * log_sigmoid(head(2, i))
                + w.w_agg * weighted.max(1e-12).ln()
                + log_softmax.as_ref().map_or(0.0, |l| w.w_imitation * l[i])
        };
        (0..k).max_by(|&a, &b| score(a).total_cmp(&score(b)).then(b.cmp(&a))).unwrap_or(0)
    }
}

impl Planner for Learned {
    fn name(&self) -> String {
        format!("learned:{}", self.name)
    }
    fn plan(&self, scenes: &[PlanningScene]) -> Vec<Plan> {
        let scene_tokens: Vec<Tokens> =
            scenes.iter().map(|s| tokens(s.scene, s.map, &self.state.config.data)).collect();
        let k = self.vocabulary.len();
        let mut plans = Vec::with_capacity(scenes.len());
        for chunk in scene_tokens.chunks(32) {
            let refs: Vec<&Tokens> = chunk.iter().collect();
            let (metric, imitation) = self.logits(&refs);
            for b in 0..chunk.len() {
                let m = &metric[b * 6 * k..(b + 1) * 6 * k];
                let o = imitation.as_ref().map(|o| &o[b * k..(b + 1) * k]);
                let choice = self.select(m, o);
                plans.push(Plan {
                    trajectory: Trajectory::Poses(self.vocabulary.poses[choice]),
                    vocabulary_entry: Some(self.vocabulary.entries[choice]),
                });
            }
        }
        plans
    }
}
