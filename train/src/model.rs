//! The Hydra-style planner over post-perception tokens (`docs/spec/hydra.md` §2).
//!
//! ```text
//! agents ─ MLP ──────────┐
//! lanes ── PointNet ─────┼─ scene encoder ─ memory ─┐
//! ego status ─ Linear ───┘                          │ cross-attention
//! vocabulary ─ MLP ─ self-attention ─ queries ── decoder ─ + ego ─ heads NC DAC DDC TTC EP C (+ imitation)
//! ```
//!
//! The vocabulary embedding is computed once per forward and broadcast over the batch.

use burn::module::Module;
use burn::nn::transformer::{
    TransformerDecoder, TransformerDecoderConfig, TransformerDecoderInput, TransformerEncoder,
    TransformerEncoderConfig, TransformerEncoderInput,
};
use burn::nn::{Linear, LinearConfig};
use burn::tensor::activation::relu;
use burn::tensor::{Bool, Device, Tensor};

use crate::config::ModelConfig;
use crate::features::{AGENT_FEATURES, EGO_FEATURES, POINT_FEATURES, VOCABULARY_FEATURES};

/// Linear → ReLU → Linear.
#[derive(Module, Debug)]
pub struct Mlp {
    first: Linear,
    second: Linear,
}

impl Mlp {
    pub fn new(input: usize, hidden: usize, output: usize, device: &Device) -> Self {
        Self {
            first: LinearConfig::new(input, hidden).init(device),
            second: LinearConfig::new(hidden, output).init(device),
        }
    }
    pub fn forward<const D: usize>(&self, x: Tensor<D>) -> Tensor<D> {
        self.second.forward(relu(self.first.forward(x)))
    }
}

/// A batch of model inputs, already on the device.
#[derive(Debug, Clone)]
pub struct Inputs {
    /// `[B, agents, AGENT_FEATURES]`
    pub agents: Tensor<3>,
    /// `[B, agents]`, true where padding
    pub agent_padding: Tensor<2, Bool>,
    /// `[B, polylines, points, POINT_FEATURES]`
    pub lanes: Tensor<4>,
    pub lane_padding: Tensor<2, Bool>,
    /// `[B, EGO_FEATURES]`
    pub ego: Tensor<2>,
}

/// Logits per head and entry.
#[derive(Debug, Clone)]
pub struct Outputs {
    /// `[B, 6, k]` for NC, DAC, DDC, TTC, EP, C.
    pub metric_logits: Tensor<3>,
    /// `[B, k]` when the imitation head is on.
    pub imitation_logits: Option<Tensor<2>>,
}

#[derive(Module, Debug)]
pub struct Planner {
    agent_encoder: Mlp,
    point_encoder: Mlp,
    lane_projection: Linear,
    ego_token: Linear,
    ego_status: Linear,
    scene_encoder: TransformerEncoder,
    vocabulary_embedding: Mlp,
    vocabulary_attention: TransformerEncoder,
    decoder: TransformerDecoder,
    metric_heads: Vec<Mlp>,
    imitation_head: Option<Mlp>,
}

impl Planner {
    /// A planner whose parameters are a function of `seed` alone.
    pub fn new(config: &ModelConfig, device: &Device, seed: u64) -> Self {
        let planner = Self::initialise(config, device);
        planner.map(&mut learned::init::SeededInitialisation::new(seed))
    }

    /// A planner whose parameters are about to be loaded from a checkpoint: burn's
    /// initialisation only, since every value is overwritten.
    pub fn for_loading(config: &ModelConfig, device: &Device) -> Self {
        Self::initialise(config, device)
    }

    fn initialise(config: &ModelConfig, device: &Device) -> Self {
        let d = config.d_model;
        let encoder = |layers: usize| {
            TransformerEncoderConfig::new(d, config.d_ffn, config.heads, layers.max(1)).with_dropout(0.0).init(device)
        };
        Self {
            agent_encoder: Mlp::new(AGENT_FEATURES, d, d, device),
            point_encoder: Mlp::new(POINT_FEATURES, d, d, device),
            lane_projection: LinearConfig::new(d, d).init(device),
            ego_token: LinearConfig::new(EGO_FEATURES, d).init(device),
            ego_status: LinearConfig::new(EGO_FEATURES, d).init(device),
            scene_encoder: encoder(1),
            vocabulary_embedding: Mlp::new(VOCABULARY_FEATURES, config.d_ffn, d, device),
            vocabulary_attention: encoder(config.vocabulary_layers),
            decoder: TransformerDecoderConfig::new(d, config.d_ffn, config.heads, config.decoder_layers.max(1))
                .with_dropout(0.0)
                .init(device),
            metric_heads: (0..6).map(|_| Mlp::new(d, config.head_hidden, 1, device)).collect(),
            imitation_head: config.imitation_head.then(|| Mlp::new(d, config.head_hidden, 1, device)),
        }
    }

    /// `vocabulary`: `[k, VOCABULARY_FEATURES]`.
    pub fn forward(&self, inputs: Inputs, vocabulary: Tensor<2>) -> Outputs {
        let [batch, polylines, points, _] = inputs.lanes.dims();
        let agents = self.agent_encoder.forward(inputs.agents);
        let d = agents.dims()[2];
        // PointNet: a shared MLP per point, max-pooled over the polyline's points.
        let lanes = self
            .point_encoder
            .forward(inputs.lanes.reshape([batch * polylines, points, POINT_FEATURES]))
            .max_dim(1)
            .reshape([batch, polylines, d]);
        let lanes = self.lane_projection.forward(lanes);
        let ego_token = self.ego_token.forward(inputs.ego.clone()).unsqueeze_dim::<3>(1);
        let memory = Tensor::cat(vec![ego_token, agents, lanes], 1);
        let device = memory.device();
        let ego_never_padded = Tensor::<2, Bool>::full([batch, 1], false, &device);
        let padding = Tensor::cat(vec![ego_never_padded, inputs.agent_padding, inputs.lane_padding], 1);
        let memory = self.scene_encoder.forward(TransformerEncoderInput::new(memory).mask_pad(padding.clone()));

        let k = vocabulary.dims()[0];
        let queries = self.vocabulary_embedding.forward(vocabulary).unsqueeze_dim::<3>(0);
        let queries = self.vocabulary_attention.forward(TransformerEncoderInput::new(queries));
        let queries = queries.expand([batch, k, d]);
        let decoded = self.decoder.forward(TransformerDecoderInput::new(queries, memory).memory_mask_pad(padding));
        let hidden = decoded + self.ego_status.forward(inputs.ego).unsqueeze_dim::<3>(1);

        let metric_logits = Tensor::cat(
            self.metric_heads.iter().map(|head| head.forward(hidden.clone()).reshape([batch, 1, k])).collect(),
            1,
        );
        let imitation_logits = self.imitation_head.as_ref().map(|head| head.forward(hidden).reshape([batch, k]));
        Outputs { metric_logits, imitation_logits }
    }
}
