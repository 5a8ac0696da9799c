//! The generator network (`docs/spec/lctgen.md` §4), LCTGen's `DETRAgentQuery`:
//!
//! ```text
//! lane vectors ─ MLP ─ MCG blocks ─ [vector ‖ context] = memory M ──┐
//! z rows ─ sinusoids ─ MLP ─ + learnable query ── queries ──────────┼─ transformer decoder ─ F
//!                                                                   │  (self-attention over the
//!                                                                   │   agents, cross over M)
//! F, M ─ lane logits (q_i · m_s) · mixtures: position, size (2-D), heading (1-D) · speed ·
//!        velocity heading · K′ motion modes (cumulative displacements) and their logits
//! ```
//!
//! Left out of LCTGen's heads: the per-mode future heading and velocity (headings and speeds
//! are derived from the decoded positions, as LCTGen itself does when those heads are off), and
//! the map's type and traffic-light embeddings (our regions hold centerlines only).

use burn::module::{Module, Param};
use burn::nn::transformer::{TransformerDecoder, TransformerDecoderConfig, TransformerDecoderInput};
use burn::nn::{LayerNorm, LayerNormConfig, Linear, LinearConfig};
use burn::tensor::activation::relu;
use burn::tensor::{Bool, Device, Tensor, TensorData};

use crate::config::ModelConfig;
use crate::examples::{LANE_FEATURES, MOTION_STEPS, QUERY_FEATURES, SceneInputs};

/// LCTGen's `MLP(dims)`: Linear layers with LayerNorm and ReLU between them, none after the last.
#[derive(Module, Debug)]
pub struct Mlp {
    layers: Vec<Linear>,
    norms: Vec<LayerNorm>,
}

impl Mlp {
    pub fn new(dims: &[usize], device: &Device) -> Self {
        let layers = dims.windows(2).map(|w| LinearConfig::new(w[0], w[1]).init(device)).collect();
        let norms = dims[1..dims.len() - 1].iter().map(|&d| LayerNormConfig::new(d).init(device)).collect();
        Self { layers, norms }
    }

    pub fn forward<const D: usize>(&self, mut x: Tensor<D>) -> Tensor<D> {
        let last = self.layers.len() - 1;
        for (i, layer) in self.layers.iter().enumerate() {
            x = layer.forward(x);
            if i < last {
                x = relu(self.norms[i].forward(x));
            }
        }
        x
    }
}

/// One MCG block: Linear + LayerNorm + ReLU on every vector, gated by the context.
#[derive(Module, Debug)]
pub struct McgBlock {
    linear: Linear,
    norm: LayerNorm,
}

/// A batch of model inputs, on the device.
#[derive(Debug, Clone)]
pub struct Inputs {
    /// `[B, queries, QUERY_FEATURES]`
    pub queries: Tensor<3>,
    /// `[B, queries]`, true where padding.
    pub query_padding: Tensor<2, Bool>,
    /// `[B, lanes, LANE_FEATURES]`
    pub lanes: Tensor<3>,
    pub lane_padding: Tensor<2, Bool>,
}

impl Inputs {
    /// Scenes' inputs padded to the model's query and lane counts.
    pub fn of(scenes: &[&SceneInputs], model: &ModelConfig, device: &Device) -> Self {
        let (b, n, s) = (scenes.len(), model.queries, model.lanes);
        let mut queries = vec![0f32; b * n * QUERY_FEATURES];
        let mut query_padding = vec![true; b * n];
        let mut lanes = vec![0f32; b * s * LANE_FEATURES];
        let mut lane_padding = vec![true; b * s];
        for (i, scene) in scenes.iter().enumerate() {
            let features = scene.query_features();
            let rows = scene.z_rows.len().min(n);
            queries[i * n * QUERY_FEATURES..][..rows * QUERY_FEATURES]
                .copy_from_slice(&features[..rows * QUERY_FEATURES]);
            query_padding[i * n..][..rows].iter_mut().for_each(|p| *p = false);
            for (j, lane) in scene.lanes.iter().take(s).enumerate() {
                lanes[(i * s + j) * LANE_FEATURES..][..LANE_FEATURES].copy_from_slice(lane);
                lane_padding[i * s + j] = false;
            }
        }
        Self {
            queries: Tensor::from_data(TensorData::new(queries, [b, n, QUERY_FEATURES]), device),
            query_padding: Tensor::from_data(TensorData::new(query_padding, [b, n]), device),
            lanes: Tensor::from_data(TensorData::new(lanes, [b, s, LANE_FEATURES]), device),
            lane_padding: Tensor::from_data(TensorData::new(lane_padding, [b, s]), device),
        }
    }
}

/// What the heads say about every query.
#[derive(Debug, Clone)]
pub struct Outputs {
    /// `[B, queries, lanes]`, padding lanes at −1e9.
    pub lane_logits: Tensor<3>,
    /// `[B, queries, K, 6]`: logit, μ₁, μ₂, raw ρ, log σ₁, log σ₂ of (long, lat).
    pub position: Tensor<4>,
    /// `[B, queries, K, 6]` of (length, width).
    pub size: Tensor<4>,
    /// `[B, queries, K, 3]`: logit, μ, log σ of the lane-relative heading.
    pub heading: Tensor<4>,
    /// `[B, queries]`
    pub speed: Tensor<2>,
    pub velocity_heading: Tensor<2>,
    /// `[B, queries, K′, 49, 2]`: positions in the agent's first-frame frame.
    pub motion: Tensor<5>,
    /// `[B, queries, K′]`
    pub motion_logits: Tensor<3>,
}

#[derive(Module, Debug)]
pub struct Generator {
    line_encoder: Mlp,
    mcg: Vec<McgBlock>,
    query_encoder: Mlp,
    learned_query: Param<Tensor<2>>,
    decoder: TransformerDecoder,
    lane_query: Mlp,
    lane_memory: Mlp,
    position_head: Mlp,
    size_head: Mlp,
    heading_head: Mlp,
    speed_head: Mlp,
    velocity_heading_head: Mlp,
    motion_head: Mlp,
    motion_probability_head: Mlp,
    mixtures: usize,
    motion_modes: usize,
}

impl Generator {
    /// A generator whose parameters are a function of `seed` alone.
    pub fn new(config: &ModelConfig, device: &Device, seed: u64) -> Self {
        Self::initialise(config, device).map(&mut crate::init::SeededInitialisation::new(seed))
    }

    /// A generator about to be loaded from a checkpoint: burn's initialisation only.
    pub fn for_loading(config: &ModelConfig, device: &Device) -> Self {
        Self::initialise(config, device)
    }

    fn initialise(config: &ModelConfig, device: &Device) -> Self {
        let (h, d) = (config.hidden, config.d_model());
        let (k, modes) = (config.mixtures, config.motion_modes);
        Self {
            line_encoder: Mlp::new(&[LANE_FEATURES, h, d, h], device),
            mcg: (0..config.mcg_blocks)
                .map(|_| McgBlock {
                    linear: LinearConfig::new(h, h).init(device),
                    norm: LayerNormConfig::new(h).init(device),
                })
                .collect(),
            query_encoder: Mlp::new(&[QUERY_FEATURES, d, d], device),
            learned_query: Param::from_tensor(Tensor::zeros([config.queries, d], device)),
            decoder: TransformerDecoderConfig::new(d, config.ffn, config.heads, config.decoder_layers)
                .with_dropout(0.0)
                .init(device),
            lane_query: Mlp::new(&[d, 2 * d, d], device),
            lane_memory: Mlp::new(&[d, 2 * d, d], device),
            position_head: Mlp::new(&[d, d, k * 6], device),
            size_head: Mlp::new(&[d, d, k * 6], device),
            heading_head: Mlp::new(&[d, d, k * 3], device),
            speed_head: Mlp::new(&[d, d, 1], device),
            velocity_heading_head: Mlp::new(&[d, d, 1], device),
            motion_head: Mlp::new(&[d, d, h, modes * MOTION_STEPS * 2], device),
            motion_probability_head: Mlp::new(&[d, d, h, modes], device),
            mixtures: k,
            motion_modes: modes,
        }
    }

    /// The map encoder: memory `[B, lanes, 2·hidden]`.
    fn encode_map(&self, lanes: Tensor<3>, padding: Tensor<2, Bool>) -> Tensor<3> {
        let [b, s, _] = lanes.dims();
        let mut vectors = self.line_encoder.forward(lanes);
        let h = vectors.dims()[2];
        let device = vectors.device();
        let mut context = Tensor::<2>::ones([b, h], &device);
        let pad = padding.unsqueeze_dim::<3>(2).expand([b, s, h]);
        // Running means of the blocks' outputs, block k weighted k:1 against the mean so far.
        for (k, block) in self.mcg.iter().enumerate() {
            let gated = relu(block.norm.forward(block.linear.forward(vectors.clone())))
                * context.clone().unsqueeze_dim::<3>(1).expand([b, s, h]);
            let new_context = gated.clone().mask_fill(pad.clone(), -1e9).max_dim(1).reshape([b, h]);
            let weight = (k + 1) as f64;
            vectors = (vectors * (weight - 1.0) + gated) / weight;
            context = (context * (weight - 1.0) + new_context) / weight;
        }
        Tensor::cat(vec![vectors, context.unsqueeze_dim::<3>(1).expand([b, s, h])], 2)
    }

    pub fn forward(&self, inputs: Inputs) -> Outputs {
        let [b, n, _] = inputs.queries.dims();
        let s = inputs.lanes.dims()[1];
        let memory = self.encode_map(inputs.lanes, inputs.lane_padding.clone());
        let d = memory.dims()[2];
        let queries = self.query_encoder.forward(inputs.queries)
            + self.learned_query.val().slice([0..n, 0..d]).unsqueeze_dim::<3>(0).expand([b, n, d]);
        let features = self.decoder.forward(
            TransformerDecoderInput::new(queries, memory.clone())
                .target_mask_pad(inputs.query_padding)
                .memory_mask_pad(inputs.lane_padding.clone()),
        );
        let q = self.lane_query.forward(features.clone());
        let m = self.lane_memory.forward(memory);
        let lane_logits =
            q.matmul(m.swap_dims(1, 2)).mask_fill(inputs.lane_padding.unsqueeze_dim::<3>(1).expand([b, n, s]), -1e9);
        let k = self.mixtures;
        let modes = self.motion_modes;
        let motion = self.motion_head.forward(features.clone()).reshape([b, n, modes, MOTION_STEPS, 2]).cumsum(3);
        Outputs {
            lane_logits,
            position: self.position_head.forward(features.clone()).reshape([b, n, k, 6]),
            size: self.size_head.forward(features.clone()).reshape([b, n, k, 6]),
            heading: self.heading_head.forward(features.clone()).reshape([b, n, k, 3]),
            speed: self.speed_head.forward(features.clone()).reshape([b, n]),
            velocity_heading: self.velocity_heading_head.forward(features.clone()).reshape([b, n]),
            motion,
            motion_logits: self.motion_probability_head.forward(features).reshape([b, n, modes]),
        }
    }
}
