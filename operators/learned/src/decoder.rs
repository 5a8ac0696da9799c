//! The learned decoder: a trained [`Generator`] behind the pipeline's [`SceneDecoder`] trait.
//!
//! The ego and the intended striker are the lane decoder's (the ego's nominal future on its
//! lanes, the striker by collision intent: a model trained on collision-free logs learns
//! neither); every other row of z is decoded by the network as LCTGen's `PostProcess` does
//! (`docs/spec/lctgen.md` §6): the argmax lane vector, one draw of the position, heading and
//! size mixtures (clipped as LCTGen recommends), the most likely motion mode rotated into the
//! agent's pose and started on the speed heads' velocity, headings from the displacement (kept
//! below 1 m/s). An agent whose padded box meets an agent already placed at any step is left
//! out, as the lane decoder leaves it out.
//! Draws are keyed by (seed, row), so a decode is a function of its inputs.

use std::path::Path;

use anyhow::Result;
use burn::tensor::{Device, Tensor};
use operators::decode::{
    BackgroundPlacer, DecodeError, DecodedAgent, Draws as RowDraws, LaneDecoder, Role, STEPS, Scenario, SceneDecoder,
    overlaps,
};
use operators::interpret::Interpretation;
use schemas::{LaneRow, RegionRow};

use crate::checkpoint::CheckpointState;
use crate::config::ModelConfig;
use crate::examples::{MOTION_STEPS, SceneInputs, VectorFrame};
use crate::model::{Generator, Inputs, Outputs};

/// Below this speed an agent keeps its heading (LCTGen's 1 m/s, as 0.1 m per step).
const HEADING_STEP_M: f64 = 0.1;

/// Over the first second the motion mode is blended into the speed head's constant velocity.
/// LCTGen reads an agent's initial velocity from its speed and velocity-heading heads and its
/// future from the motion mode; our agents carry one trajectory whose first difference is the
/// velocity, and the mode's first 0.1 s steps (centimetres, fitted by an MSE dominated by the
/// metres of the later steps) make a noisy velocity. The blend starts on the heads' velocity
/// and ends on the mode, so both heads are honoured and the trajectory stays one curve.
const VELOCITY_BLEND_STEPS: usize = 10;

pub struct LearnedDecoder {
    generator: Generator,
    model: ModelConfig,
    device: Device,
    /// Places the ego and the striker.
    lane: LaneDecoder,
    pub state: CheckpointState,
}

impl LearnedDecoder {
    /// The generator of `checkpoint` on the CPU, with `lane` for the ego and the striker.
    pub fn load(checkpoint: &Path, lane: LaneDecoder) -> Result<Self> {
        let device = Device::flex();
        let (generator, state) = crate::checkpoint::load(checkpoint, &device)?;
        Ok(Self { generator, model: state.config.model.clone(), device, lane, state })
    }

    /// The decoder placing the ego and the striker.
    pub fn lane_decoder(&self) -> &LaneDecoder {
        &self.lane
    }

    /// The network's outputs for one scene, as plain vectors.
    fn outputs(&self, inputs: &SceneInputs) -> SceneOutputs {
        let batch = Inputs::of(&[inputs], &self.model, &self.device);
        SceneOutputs::of(self.generator.forward(batch), &self.model)
    }
}

/// One scene's head outputs, `[queries, …]` row-major.
struct SceneOutputs {
    lanes: usize,
    lane_logits: Vec<f32>,
    position: Vec<f32>,
    size: Vec<f32>,
    heading: Vec<f32>,
    speed: Vec<f32>,
    velocity_heading: Vec<f32>,
    motion: Vec<f32>,
    motion_logits: Vec<f32>,
    mixtures: usize,
    modes: usize,
}

fn values<const D: usize>(t: Tensor<D>) -> Vec<f32> {
    t.into_data().convert::<f32>().try_to_vec::<f32>().expect("f32 outputs")
}

impl SceneOutputs {
    fn of(outputs: Outputs, model: &ModelConfig) -> Self {
        Self {
            lanes: model.lanes,
            lane_logits: values(outputs.lane_logits),
            position: values(outputs.position),
            size: values(outputs.size),
            heading: values(outputs.heading),
            speed: values(outputs.speed),
            velocity_heading: values(outputs.velocity_heading),
            motion: values(outputs.motion),
            motion_logits: values(outputs.motion_logits),
            mixtures: model.mixtures,
            modes: model.motion_modes,
        }
    }

    fn lane(&self, row: usize, valid: usize) -> usize {
        let logits = &self.lane_logits[row * self.lanes..][..valid.min(self.lanes)];
        argmax(logits)
    }

    fn motion(&self, row: usize) -> &[f32] {
        let logits = &self.motion_logits[row * self.modes..][..self.modes];
        let mode = argmax(logits);
        &self.motion[(row * self.modes + mode) * MOTION_STEPS * 2..][..MOTION_STEPS * 2]
    }
}

fn argmax(values: &[f32]) -> usize {
    values.iter().enumerate().fold(0, |best, (i, v)| if *v > values[best] { i } else { best })
}

/// The row's seeded draws ([`RowDraws`], salted so they differ from the lane decoder's) and the
/// mixtures drawn from them.
struct Draws(RowDraws);

impl Draws {
    fn of(seed: u64, row: usize) -> Self {
        Self(RowDraws::new(seed ^ 0x1ea7_2ed0_0000_0000, row as u64))
    }

    fn unit(&mut self) -> f64 {
        self.0.unit()
    }

    /// A standard normal (Box–Muller).
    fn normal(&mut self) -> f64 {
        let u = self.unit().max(1e-300);
        (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * self.unit()).cos()
    }

    /// A component of mixture logits.
    fn component(&mut self, logits: &[f32]) -> usize {
        let max = logits.iter().copied().fold(f32::NEG_INFINITY, f32::max) as f64;
        let weights: Vec<f64> = logits.iter().map(|&l| (l as f64 - max).exp()).collect();
        let mut u = self.unit() * weights.iter().sum::<f64>();
        for (i, w) in weights.iter().enumerate() {
            if u < *w {
                return i;
            }
            u -= w;
        }
        weights.len() - 1
    }

    /// One draw of a 2-D mixture's parameters `[K, 6]`.
    fn mixture_2d(&mut self, p: &[f32], k: usize) -> [f64; 2] {
        let logits: Vec<f32> = (0..k).map(|c| p[6 * c]).collect();
        let c = &p[6 * self.component(&logits)..][..6];
        let rho = (c[3] as f64).tanh() * 0.99;
        let (s1, s2) = ((c[4] as f64).clamp(-7.0, 7.0).exp(), (c[5] as f64).clamp(-7.0, 7.0).exp());
        let (n1, n2) = (self.normal(), self.normal());
        [c[1] as f64 + s1 * n1, c[2] as f64 + s2 * (rho * n1 + (1.0 - rho * rho).sqrt() * n2)]
    }

    /// One draw of a 1-D mixture's parameters `[K, 3]`.
    fn mixture_1d(&mut self, p: &[f32], k: usize) -> f64 {
        let logits: Vec<f32> = (0..k).map(|c| p[3 * c]).collect();
        let c = &p[3 * self.component(&logits)..][..3];
        c[1] as f64 + (c[2] as f64).clamp(-7.0, 7.0).exp() * self.normal()
    }
}

impl SceneOutputs {
    /// Row `row` of z decoded as LCTGen's post-processing does.
    fn agent(&self, row: usize, inputs: &SceneInputs, seed: u64) -> Option<DecodedAgent> {
        if inputs.lane_vectors.is_empty() {
            return None;
        }
        let k = self.mixtures;
        let mut draws = Draws::of(seed, row);
        let lane = self.lane(row, inputs.lane_vectors.len());
        let frame = VectorFrame::of(&inputs.lane_vectors[lane]);
        let [long, lat] = draws.mixture_2d(&self.position[row * k * 6..][..k * 6], k);
        let start = frame.position(long.clamp(-0.5, 0.5), lat.clamp(-0.5, 0.5));
        let relative_heading = draws.mixture_1d(&self.heading[row * k * 3..][..k * 3], k);
        let heading0 =
            frame.heading + relative_heading.clamp(-std::f64::consts::FRAC_PI_2, std::f64::consts::FRAC_PI_2);
        let [length, width] = draws.mixture_2d(&self.size[row * k * 6..][..k * 6], k);
        let motion = self.motion(row);
        let speed = (self.speed[row] as f64).max(0.0);
        let velocity_heading = (self.velocity_heading[row] as f64).clamp(-std::f64::consts::PI, std::f64::consts::PI);
        let (c, s) = (heading0.cos(), heading0.sin());
        let mut x = vec![start[0]];
        let mut y = vec![start[1]];
        for step in 0..MOTION_STEPS {
            let (mut mx, mut my) = (motion[2 * step] as f64, motion[2 * step + 1] as f64);
            if step < VELOCITY_BLEND_STEPS {
                // Weight 1 on the heads' velocity at the first step, falling smoothly to 0.
                let w = (std::f64::consts::FRAC_PI_2 * step as f64 / VELOCITY_BLEND_STEPS as f64).cos().powi(2);
                let travelled = speed * operators::decode::DT_S * (step + 1) as f64;
                mx = (1.0 - w) * mx + w * travelled * velocity_heading.cos();
                my = (1.0 - w) * my + w * travelled * velocity_heading.sin();
            }
            x.push(start[0] + c * mx - s * my);
            y.push(start[1] + s * mx + c * my);
        }
        let mut heading = vec![heading0; STEPS];
        for step in 1..STEPS {
            let (dx, dy) = (x[step] - x[step - 1], y[step] - y[step - 1]);
            heading[step] = if dx.hypot(dy) >= HEADING_STEP_M { dy.atan2(dx) } else { heading[step - 1] };
        }
        Some(operators::decode::motion::agent(
            Role::Other,
            (length.max(0.1), width.max(0.1)),
            (x, y, heading),
            None,
            Some(row),
        ))
    }
}

impl BackgroundPlacer for LearnedDecoder {
    fn place(
        &self,
        interpretation: &Interpretation,
        rows: &[usize],
        region: &RegionRow,
        placed: &[DecodedAgent],
        seed: u64,
    ) -> Vec<DecodedAgent> {
        let inputs = SceneInputs::of(&interpretation.z, region, &self.model);
        let outputs = self.outputs(&inputs);
        let mut agents: Vec<DecodedAgent> = Vec::new();
        for &row in rows.iter().filter(|&&r| r < inputs.z_rows.len()) {
            let Some(agent) = outputs.agent(row, &inputs, seed) else { continue };
            if placed.iter().chain(&agents).all(|other| !overlaps(&agent, other)) {
                agents.push(agent);
            }
        }
        agents
    }
}

impl SceneDecoder for LearnedDecoder {
    fn decode(
        &self,
        interpretation: &Interpretation,
        region: &RegionRow,
        lanes: &[LaneRow],
        seed: u64,
    ) -> Result<Scenario, DecodeError> {
        self.lane.decode_with(interpretation, region, lanes, seed, Some(self))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// One query, one lane vector along x, one mixture component and one motion mode: a
    /// straight mode at 5 m/s whose first step (2 m/s) disagrees with the speed head's 8 m/s.
    fn outputs() -> SceneOutputs {
        let sharp = -7.0;
        let motion = (0..MOTION_STEPS).flat_map(|k| [if k == 0 { 0.2 } else { 0.5 * (k + 1) as f32 }, 0.0]).collect();
        SceneOutputs {
            lanes: 1,
            lane_logits: vec![0.0],
            position: vec![0.0, 0.0, 0.0, 0.0, sharp, sharp],
            size: vec![0.0, 4.5, 1.9, 0.0, sharp, sharp],
            heading: vec![0.0, 0.0, sharp],
            speed: vec![8.0],
            velocity_heading: vec![0.0],
            motion,
            motion_logits: vec![0.0],
            mixtures: 1,
            modes: 1,
        }
    }

    #[test]
    fn a_trajectory_starts_on_the_speed_head_and_ends_on_the_motion_mode() {
        let inputs = SceneInputs { z_rows: vec![], lanes: vec![], lane_vectors: vec![[0.0, 0.0, 10.0, 0.0]] };
        let agent = outputs().agent(0, &inputs, 3).unwrap();
        assert!((agent.vx[0].hypot(agent.vy[0]) - 8.0).abs() < 1e-9, "{} {}", agent.vx[0], agent.vy[0]);
        let from_start = |k: usize| (agent.x[k] - agent.x[0]).hypot(agent.y[k] - agent.y[0]);
        for k in VELOCITY_BLEND_STEPS + 1..STEPS {
            assert!((from_start(k) - 0.5 * k as f64).abs() < 1e-5, "step {k}: {}", from_start(k));
        }
        // The blend moves forward at every step: no step back where the mode and the head meet.
        assert!((1..=VELOCITY_BLEND_STEPS + 1).all(|k| from_start(k) > from_start(k - 1)));
        assert!((agent.length_m - 4.5).abs() < 0.01 && (agent.width_m - 1.9).abs() < 0.01);
    }

    #[test]
    fn a_decode_is_a_function_of_seed_and_row() {
        let inputs = SceneInputs { z_rows: vec![], lanes: vec![], lane_vectors: vec![[0.0, 0.0, 10.0, 0.0]] };
        let mut loose = outputs();
        loose.position = vec![0.0, 0.0, 0.0, 0.0, -1.0, -1.0];
        let (a, b, c) = (loose.agent(0, &inputs, 3), loose.agent(0, &inputs, 3), loose.agent(0, &inputs, 4));
        let start = |agent: &Option<DecodedAgent>| agent.as_ref().map(|a| (a.x[0], a.y[0]));
        assert_eq!(start(&a), start(&b));
        assert_ne!(start(&a), start(&c));
    }
}
