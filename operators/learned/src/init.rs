//! Seeded parameter initialisation for burn modules (the generator's and SafeFusion's planner's).
//!
//! burn's initialisers draw from a generator the seed does not reach on every backend (and that
//! other threads share), so the same seed gave different models. [`SeededInitialisation`]
//! draws every weight matrix `[fan_in, fan_out]` again from U(−1/√fan_in, 1/√fan_in) (PyTorch's
//! `Linear` default) with a generator of our own and sets every vector (a bias) to zero, except
//! LayerNorm's gains of one. The values are then a function of the seed and of the parameter's
//! place in the module only.

use burn::module::{ModuleMapper, Param};
use burn::tensor::{Tensor, TensorData};
use rand_xoshiro::Xoshiro256PlusPlus;
use rand_xoshiro::rand_core::{RngCore, SeedableRng};

pub struct SeededInitialisation {
    rng: Xoshiro256PlusPlus,
}

impl SeededInitialisation {
    pub fn new(seed: u64) -> Self {
        Self { rng: Xoshiro256PlusPlus::seed_from_u64(seed) }
    }
}

impl ModuleMapper for SeededInitialisation {
    fn map_float<const D: usize>(&mut self, param: Param<Tensor<D>>) -> Param<Tensor<D>> {
        let rng = &mut self.rng;
        param.map(|tensor| {
            let dims = tensor.dims();
            let device = tensor.device();
            let trainable = tensor.is_require_grad();
            let values: Vec<f32> = tensor.to_data().convert::<f32>().try_into_vec::<f32>().expect("f32 parameters");
            // LayerNorm's gains are ones (its biases zeros, which the rule below keeps).
            if D == 1 && values.iter().all(|&v| v == 1.0) {
                return tensor;
            }
            let redrawn: Vec<f32> = if D >= 2 {
                let bound = 1.0 / (dims[0] as f32).sqrt();
                values
                    .iter()
                    .map(|_| {
                        let unit = (rng.next_u64() >> 40) as f32 / (1u64 << 24) as f32;
                        (2.0 * unit - 1.0) * bound
                    })
                    .collect()
            } else {
                vec![0.0; values.len()]
            };
            Tensor::from_data(TensorData::new(redrawn, dims), &device).set_require_grad(trainable)
        })
    }
}
