//! LCTGen's losses (`docs/spec/lctgen.md` §5), query k supervised by z's row k:
//! lane cross-entropy; mixture negative log-likelihoods of position (2-D, full covariance),
//! size (2-D) and lane-relative heading (1-D); speed MSE; velocity-heading L1; and the motion
//! loss, weighted 0.1: winner-take-all over the K′ modes by the error at the agent's last valid
//! step, MSE over its valid steps plus 0.1 × the cross-entropy of the chosen mode.
//!
//! Decision: every term is a mean over the batch's queries that have a target (LCTGen averages
//! per scene first); batches here are small and scenes hold similar agent counts.

use burn::tensor::activation::log_softmax;
use burn::tensor::{Device, Tensor, TensorData};

use learned::config::{ModelConfig, OptimConfig};
use learned::examples::{Example, MOTION_STEPS};
use learned::model::Outputs;

/// Names of the loss terms, in the order of [`Loss::terms`] (the training log's columns).
pub const TERMS: [&str; 7] = ["lane", "position", "size", "heading", "speed", "velocity_heading", "motion"];

pub struct Loss {
    pub total: Tensor<1>,
    pub terms: [Tensor<1>; 7],
}

/// The targets of a batch, padded as [`crate::model::Inputs::of`] pads the inputs.
#[derive(Debug, Clone)]
pub struct Targets {
    /// `[B, N]`: 1 where the query has a target.
    pub present: Tensor<2>,
    /// `[B, N, S]`
    pub lane: Tensor<3>,
    /// `[B, N, 2]`
    pub position: Tensor<3>,
    pub size: Tensor<3>,
    /// `[B, N]`
    pub heading: Tensor<2>,
    pub speed: Tensor<2>,
    pub velocity_heading: Tensor<2>,
    /// `[B, N, 49, 2]`
    pub motion: Tensor<4>,
    /// `[B, N, 49]`: valid steps, and the last valid one.
    pub motion_valid: Tensor<3>,
    pub motion_last: Tensor<3>,
    /// `[B, N]`: present with at least one valid future step.
    pub motion_present: Tensor<2>,
}

impl Targets {
    pub fn of(examples: &[&Example], model: &ModelConfig, device: &Device) -> Self {
        let (b, n, s, t) = (examples.len(), model.queries, model.lanes, MOTION_STEPS);
        let mut present = vec![0f32; b * n];
        let mut lane = vec![0f32; b * n * s];
        let (mut position, mut size) = (vec![0f32; b * n * 2], vec![0f32; b * n * 2]);
        let (mut heading, mut speed, mut velocity_heading) = (vec![0f32; b * n], vec![0f32; b * n], vec![0f32; b * n]);
        let mut motion = vec![0f32; b * n * t * 2];
        let (mut valid, mut last) = (vec![0f32; b * n * t], vec![0f32; b * n * t]);
        let mut motion_present = vec![0f32; b * n];
        for (i, example) in examples.iter().enumerate() {
            for (j, target) in example.targets.iter().take(n).enumerate() {
                let Some(target) = target else { continue };
                if target.lane >= s {
                    continue;
                }
                let q = i * n + j;
                present[q] = 1.0;
                lane[q * s + target.lane] = 1.0;
                position[2 * q..2 * q + 2].copy_from_slice(&target.position);
                size[2 * q..2 * q + 2].copy_from_slice(&target.size);
                heading[q] = target.heading;
                speed[q] = target.speed;
                velocity_heading[q] = target.velocity_heading;
                for (k, (p, &v)) in target.motion.iter().zip(&target.motion_valid).enumerate() {
                    if v {
                        motion[(q * t + k) * 2..][..2].copy_from_slice(p);
                        valid[q * t + k] = 1.0;
                    }
                }
                if let Some(k) = target.motion_valid.iter().rposition(|&v| v) {
                    last[q * t + k] = 1.0;
                    motion_present[q] = 1.0;
                }
            }
        }
        let t2 = |v: Vec<f32>| Tensor::<2>::from_data(TensorData::new(v, [b, n]), device);
        let t3 = |v: Vec<f32>, c: usize| Tensor::<3>::from_data(TensorData::new(v, [b, n, c]), device);
        Self {
            present: t2(present),
            lane: t3(lane, s),
            position: t3(position, 2),
            size: t3(size, 2),
            heading: t2(heading),
            speed: t2(speed),
            velocity_heading: t2(velocity_heading),
            motion: Tensor::from_data(TensorData::new(motion, [b, n, t, 2]), device),
            motion_valid: t3(valid, t),
            motion_last: t3(last, t),
            motion_present: t2(motion_present),
        }
    }
}

/// `log Σ_k exp(x_k)` over dimension 2 of `[B, N, K]`, stable.
fn log_sum_exp(x: Tensor<3>) -> Tensor<2> {
    let [b, n, _] = x.dims();
    let max = x.clone().max_dim(2).detach();
    (max.clone() + (x - max).exp().sum_dim(2).log()).reshape([b, n])
}

/// Component `c` of mixture parameters `[B, N, K, P]`, as `[B, N, K]`.
fn parameter(p: &Tensor<4>, c: usize) -> Tensor<3> {
    let [b, n, k, _] = p.dims();
    p.clone().slice([0..b, 0..n, 0..k, c..c + 1]).reshape([b, n, k])
}

/// Bounds on log σ and on |ρ| keeping the likelihood finite while the heads are untrained.
const LOG_SIGMA_BOUND: f64 = 7.0;
const RHO_BOUND: f64 = 0.99;

/// Log-likelihood per query of a 2-D full-covariance mixture `[B, N, K, 6]` at `x` `[B, N, 2]`.
pub fn mixture_2d_log_likelihood(p: &Tensor<4>, x: &Tensor<3>) -> Tensor<2> {
    let [b, n, k, _] = p.dims();
    let coordinate = |i: usize| x.clone().slice([0..b, 0..n, i..i + 1]).expand([b, n, k]);
    let log_weight = log_softmax(parameter(p, 0), 2);
    let rho = parameter(p, 3).tanh() * RHO_BOUND;
    let (ls1, ls2) = (
        parameter(p, 4).clamp(-LOG_SIGMA_BOUND, LOG_SIGMA_BOUND),
        parameter(p, 5).clamp(-LOG_SIGMA_BOUND, LOG_SIGMA_BOUND),
    );
    let z1 = (coordinate(0) - parameter(p, 1)) / ls1.clone().exp();
    let z2 = (coordinate(1) - parameter(p, 2)) / ls2.clone().exp();
    let one_minus = rho.clone().square().neg() + 1.0;
    let quadratic = (z1.clone().square() + z2.clone().square() - z1 * z2 * rho * 2.0) / (one_minus.clone() * 2.0);
    let log_normal = ls1.neg() - ls2 - one_minus.log() * 0.5 - quadratic - (2.0 * std::f64::consts::PI).ln();
    log_sum_exp(log_weight + log_normal)
}

/// Log-likelihood per query of a 1-D mixture `[B, N, K, 3]` at `x` `[B, N]`.
pub fn mixture_1d_log_likelihood(p: &Tensor<4>, x: &Tensor<2>) -> Tensor<2> {
    let [b, n, k, _] = p.dims();
    let log_weight = log_softmax(parameter(p, 0), 2);
    let ls = parameter(p, 2).clamp(-LOG_SIGMA_BOUND, LOG_SIGMA_BOUND);
    let z = (x.clone().reshape([b, n, 1]).expand([b, n, k]) - parameter(p, 1)) / ls.clone().exp();
    let log_normal = ls.neg() - z.square() * 0.5 - 0.5 * (2.0 * std::f64::consts::PI).ln();
    log_sum_exp(log_weight + log_normal)
}

/// Mean of `values` `[B, N]` over the queries where `mask` is 1.
fn masked_mean(values: Tensor<2>, mask: &Tensor<2>) -> Tensor<1> {
    (values * mask.clone()).sum() / mask.clone().sum().clamp_min(1.0)
}

/// The motion mode each query is supervised with: the one closest at its last valid step,
/// `[B, N, K′]` one-hot.
pub fn winning_modes(squared_error: &Tensor<4>, last: &Tensor<3>) -> Tensor<3> {
    let [b, n, modes, t] = squared_error.dims();
    let at_last = (squared_error.clone() * last.clone().unsqueeze_dim::<4>(2).expand([b, n, modes, t]))
        .sum_dim(3)
        .reshape([b, n, modes]);
    at_last.detach().argmin(2).reshape([b * n]).one_hot::<2>(modes).float().reshape([b, n, modes])
}

pub fn loss(outputs: &Outputs, targets: &Targets, optim: &OptimConfig) -> Loss {
    let present = &targets.present;
    let lane = masked_mean(
        (log_softmax(outputs.lane_logits.clone(), 2) * targets.lane.clone()).sum_dim(2).squeeze_dim(2).neg(),
        present,
    );
    let position = masked_mean(mixture_2d_log_likelihood(&outputs.position, &targets.position).neg(), present);
    let size = masked_mean(mixture_2d_log_likelihood(&outputs.size, &targets.size).neg(), present);
    let heading = masked_mean(mixture_1d_log_likelihood(&outputs.heading, &targets.heading).neg(), present);
    let speed = masked_mean((outputs.speed.clone() - targets.speed.clone()).square(), present);
    let velocity_heading =
        masked_mean((outputs.velocity_heading.clone() - targets.velocity_heading.clone()).abs(), present);

    let [b, n, modes, t, _] = outputs.motion.dims();
    let target_motion = targets.motion.clone().unsqueeze_dim::<5>(2).expand([b, n, modes, t, 2]);
    let squared_error = (outputs.motion.clone() - target_motion).square().sum_dim(4).reshape([b, n, modes, t]);
    let winners = winning_modes(&squared_error, &targets.motion_last);
    let valid = targets.motion_valid.clone().unsqueeze_dim::<4>(2).expand([b, n, modes, t]);
    let steps = targets.motion_valid.clone().sum_dim(2).clamp_min(1.0).expand([b, n, modes]);
    let mse_per_mode = (squared_error * valid).sum_dim(3).reshape([b, n, modes]) / steps;
    let mode_mse = (mse_per_mode * winners.clone()).sum_dim(2).squeeze_dim(2);
    let mode_cross_entropy = (log_softmax(outputs.motion_logits.clone(), 2) * winners).sum_dim(2).squeeze_dim(2).neg();
    let motion = masked_mean(mode_mse + mode_cross_entropy * optim.motion_mode_weight, &targets.motion_present);

    let total = lane.clone()
        + position.clone()
        + size.clone()
        + heading.clone()
        + speed.clone()
        + velocity_heading.clone()
        + motion.clone() * optim.motion_weight;
    Loss { total, terms: [lane, position, size, heading, speed, velocity_heading, motion] }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn device() -> Device {
        Device::flex()
    }

    #[test]
    fn a_one_component_mixture_is_the_normal_density() {
        let d = device();
        // μ = (1, −2), σ = (e^0.5, e^−0.3), ρ = tanh(0.4)·0.99, one component.
        let p = Tensor::<4>::from_data(TensorData::new(vec![0.0f32, 1.0, -2.0, 0.4, 0.5, -0.3], [1, 1, 1, 6]), &d);
        let x = Tensor::<3>::from_data(TensorData::new(vec![1.5f32, -1.0], [1, 1, 2]), &d);
        let got = mixture_2d_log_likelihood(&p, &x).into_scalar::<f32>() as f64;
        let (s1, s2, rho) = (0.5f64.exp(), (-0.3f64).exp(), 0.4f64.tanh() * 0.99);
        let (z1, z2) = ((1.5 - 1.0) / s1, (-1.0 + 2.0) / s2);
        let expected = -(2.0 * std::f64::consts::PI * s1 * s2 * (1.0 - rho * rho).sqrt()).ln()
            - (z1 * z1 + z2 * z2 - 2.0 * rho * z1 * z2) / (2.0 * (1.0 - rho * rho));
        assert!((got - expected).abs() < 1e-5, "{got} vs {expected}");
        let p1 = Tensor::<4>::from_data(TensorData::new(vec![0.0f32, 0.5, 0.2], [1, 1, 1, 3]), &d);
        let x1 = Tensor::<2>::from_data(TensorData::new(vec![1.0f32], [1, 1]), &d);
        let got = mixture_1d_log_likelihood(&p1, &x1).into_scalar::<f32>() as f64;
        let s = 0.2f64.exp();
        let expected = -(s * (2.0 * std::f64::consts::PI).sqrt()).ln() - 0.5 * ((1.0 - 0.5) / s).powi(2);
        assert!((got - expected).abs() < 1e-5, "{got} vs {expected}");
    }

    #[test]
    fn the_winning_mode_is_the_closest_at_the_last_valid_step() {
        let d = device();
        // Two modes, three steps: mode 0 is closer overall, mode 1 at step 1 (the last valid).
        let error = Tensor::<4>::from_data(TensorData::new(vec![0.0f32, 5.0, 9.0, 4.0, 1.0, 0.0], [1, 1, 2, 3]), &d);
        let last = Tensor::<3>::from_data(TensorData::new(vec![0.0f32, 1.0, 0.0], [1, 1, 3]), &d);
        let winners: Vec<f32> = winning_modes(&error, &last).into_data().try_to_vec::<f32>().unwrap();
        assert_eq!(winners, vec![0.0, 1.0]);
    }
}
