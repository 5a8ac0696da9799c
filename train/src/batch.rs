//! Examples to tensors.

use burn::tensor::{Bool, Device, Tensor, TensorData};

use crate::config::DataConfig;
use crate::data::Example;
use crate::features::{AGENT_FEATURES, EGO_FEATURES, POINT_FEATURES, Tokens, VOCABULARY_FEATURES};
use crate::model::Inputs;

/// A batch's inputs and targets.
#[derive(Debug, Clone)]
pub struct Batch {
    pub inputs: Inputs,
    /// `[B, 6, k]`
    pub labels: Tensor<3>,
    /// `[B, k]`: the soft target, zeros where there is none.
    pub imitation: Tensor<2>,
    /// `[B]`: 1 where the example has an imitation target.
    pub imitation_present: Tensor<1>,
    pub has_imitation: bool,
}

/// The model inputs of scenes' tokens.
pub fn inputs(tokens: &[&Tokens], data: &DataConfig, device: &Device) -> Inputs {
    let b = tokens.len();
    let (a, m, p) = (data.max_agents, data.max_polylines, data.points_per_polyline);
    let cat = |f: &dyn Fn(&Tokens) -> &[f32]| tokens.iter().flat_map(|t| f(t).iter().copied()).collect::<Vec<f32>>();
    let cat_bool =
        |f: &dyn Fn(&Tokens) -> &[bool]| tokens.iter().flat_map(|t| f(t).iter().copied()).collect::<Vec<bool>>();
    Inputs {
        agents: Tensor::from_data(TensorData::new(cat(&|e| &e.agents), [b, a, AGENT_FEATURES]), device),
        agent_padding: Tensor::<2, Bool>::from_data(TensorData::new(cat_bool(&|e| &e.agent_padding), [b, a]), device),
        lanes: Tensor::from_data(TensorData::new(cat(&|e| &e.lanes), [b, m, p, POINT_FEATURES]), device),
        lane_padding: Tensor::<2, Bool>::from_data(TensorData::new(cat_bool(&|e| &e.lane_padding), [b, m]), device),
        ego: Tensor::from_data(TensorData::new(cat(&|e| &e.ego), [b, EGO_FEATURES]), device),
    }
}

pub fn batch(examples: &[&Example], k: usize, data: &DataConfig, device: &Device) -> Batch {
    let b = examples.len();
    let labels: Vec<f32> = examples.iter().flat_map(|e| e.labels.iter().copied()).collect();
    let imitation: Vec<f32> =
        examples.iter().flat_map(|e| e.imitation.clone().unwrap_or_else(|| vec![0.0; k])).collect();
    let present: Vec<f32> = examples.iter().map(|e| f32::from(u8::from(e.imitation.is_some()))).collect();
    Batch {
        inputs: inputs(&examples.iter().map(|e| &e.tokens).collect::<Vec<_>>(), data, device),
        labels: Tensor::from_data(TensorData::new(labels, [b, 6, k]), device),
        imitation: Tensor::from_data(TensorData::new(imitation, [b, k]), device),
        has_imitation: present.iter().any(|&v| v > 0.0),
        imitation_present: Tensor::from_data(TensorData::new(present, [b]), device),
    }
}

/// The vocabulary's features, `[k, VOCABULARY_FEATURES]`.
pub fn vocabulary(poses: &[[[f64; 3]; 40]], device: &Device) -> Tensor<2> {
    let values: Vec<f32> = poses.iter().flat_map(|p| crate::features::vocabulary_features(p)).collect();
    Tensor::from_data(TensorData::new(values, [poses.len(), VOCABULARY_FEATURES]), device)
}
