//! Scoring a vocabulary scene after scene, carrying to the next scene what the ego alone
//! decided on this one.
//!
//! A proposal's simulation, its ego areas, DAC, DDC, EP's progress, comfort and v2's ego
//! metrics read the ego's initial state, the map, the route, the centerline and v2's inputs,
//! never the objects. Generated pools have many scenes that share all of them and differ only
//! in their agents (the paper-scale pool: 47,759 scored candidates, 28,381 distinct egos): for
//! such a scene only NC and TTC are left to compute: on `pdm bench`'s candidate scenes 1.4–2.2
//! µs per proposal instead of 7.1–7.7.
//!
//! [`VocabularyScorer`] keeps one scene's [`Carried`] part when its caller says the next scene
//! shares the ego ([`Next::SameEgo`]), and uses it when the next scene's [`EgoKey`] (every
//! word those metrics read, compared bit for bit) is the same; otherwise it scores afresh. The
//! scores are the same bits either way (`tests/carry.rs`): the carried metrics are the ones
//! the scene would compute, and NC and TTC are computed of the same simulated states.

use rayon::prelude::*;

use crate::map::DrivableMap;
use crate::observation::Observation;
use crate::scene::{BatchInputs, Normalisation, Scene, assemble, evaluate_recording};
use crate::scorer::{BatchScores, ProposalMetrics, ScorerConfig, rescore_objects, score_proposal};
use crate::simulate::{Simulated, SimulatorConfig, simulate};
use crate::state::{NUM_STATES, State, left_sin_cos_of_states};
use crate::vocab::Vocabulary;

/// What the caller knows of the scene it scores after this one.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Next {
    /// The next scene has (it believes) the same ego, map and route: keep this scene's
    /// carried part, about 40 MB at k = 8192.
    SameEgo,
    /// Another ego, or no next scene: keep nothing.
    Other,
}

/// Scores one vocabulary under one configuration on scene after scene ([`Self::score`]).
pub struct VocabularyScorer<'v> {
    vocabulary: &'v Vocabulary,
    config: ScorerConfig,
    carried: Option<Carried>,
    scenes_carried: u64,
}

impl<'v> VocabularyScorer<'v> {
    pub fn new(vocabulary: &'v Vocabulary, config: ScorerConfig) -> Self {
        Self { vocabulary, config, carried: None, scenes_carried: 0 }
    }

    /// [`crate::scene::evaluate_vocabulary_on`]'s scores, bit for bit: from the carried part
    /// of the scene before when it had the same [`EgoKey`], afresh otherwise. `next` says
    /// whether to keep this scene's part for the next one.
    pub fn score(
        &mut self,
        map: &DrivableMap,
        scene: &Scene,
        observation: &Observation,
        reference: &[State; NUM_STATES],
        mode: Normalisation,
        next: Next,
    ) -> BatchScores {
        // Without a part held or one to keep, the key would answer nothing.
        let key = (self.carried.is_some() || next == Next::SameEgo).then(|| EgoKey::new(scene, map));
        let mut carried = self.carried.take().filter(|c| Some(&c.key) == key.as_ref());
        let scores = match &carried {
            Some(part) => {
                self.scenes_carried += 1;
                evaluate_carried(map, scene, observation, reference, part, self.config, mode)
            }
            None => {
                let (scores, recorded) = evaluate_recording(
                    map,
                    scene,
                    observation,
                    reference,
                    self.vocabulary,
                    self.config,
                    mode,
                    next == Next::SameEgo,
                );
                carried = recorded.zip(key).map(|(r, key)| Carried::new(key, r));
                scores
            }
        };
        if next == Next::SameEgo {
            self.carried = carried;
        }
        scores
    }

    /// Whether a carried part is held (for the next scene).
    pub fn carries(&self) -> bool {
        self.carried.is_some()
    }

    /// How many scenes were scored from the scene before's carried part.
    pub fn scenes_carried(&self) -> u64 {
        self.scenes_carried
    }
}

/// What one scene's proposals gave of the ego alone, in the order they were visited, chunk by
/// chunk as they were scored.
pub struct Carried {
    key: EgoKey,
    order: Vec<u32>,
    simulated: Vec<Vec<Simulated>>,
    /// Every sub-score but NC and TTC (those of the scene it was made on are overwritten).
    metrics: Vec<Vec<ProposalMetrics>>,
    /// Every state's [`crate::state::left_sin_cos`], which the ego boxes are made with: kept, the next
    /// scene's boxes cost no libm call.
    left_sin_cos: Vec<Vec<[(f64, f64); NUM_STATES]>>,
}

impl Carried {
    fn new(key: EgoKey, recording: Recording) -> Self {
        let left_sin_cos = recording
            .simulated
            .par_iter()
            .map(|chunk| chunk.iter().map(|(states, _)| left_sin_cos_of_states(states)).collect())
            .collect();
        let Recording { order, simulated, metrics } = recording;
        Self { key, order, simulated, metrics, left_sin_cos }
    }
}

/// What [`evaluate_recording`] kept of a scene, in visiting order, chunk by chunk.
pub(crate) struct Recording {
    pub order: Vec<u32>,
    pub simulated: Vec<Vec<Simulated>>,
    pub metrics: Vec<Vec<ProposalMetrics>>,
}

/// The carried part's metrics with this scene's NC and TTC, the reference scored afresh.
// Never inlined: its name is what `--toggle-collect` counts the carried path by.
#[inline(never)]
fn evaluate_carried(
    map: &DrivableMap,
    scene: &Scene,
    observation: &Observation,
    reference: &[State; NUM_STATES],
    part: &Carried,
    config: ScorerConfig,
    mode: Normalisation,
) -> BatchScores {
    let simulator = SimulatorConfig::default();
    let inputs = BatchInputs::new(scene, observation, &config);
    let ctx = inputs.context(scene, map, observation, config);
    let reference_metrics = score_proposal(&ctx, &simulate(&scene.ego, reference, &scene.vehicle, &simulator));
    let visited: Vec<ProposalMetrics> = (part.simulated.par_iter().zip(&part.metrics).zip(&part.left_sin_cos))
        .flat_map_iter(|((simulated, metrics), left)| {
            simulated.iter().zip(metrics).zip(left).map(|(((states, heading_sin_cos), carried), left_sin_cos)| {
                let mut metrics = carried.clone();
                rescore_objects(&ctx, states, heading_sin_cos, left_sin_cos, &mut metrics);
                metrics
            })
        })
        .collect();
    assemble(reference_metrics, &part.order, &visited, &config, mode)
}

/// Every word the ego part of scoring reads besides the vocabulary and the configuration:
/// the ego's initial state, start time and vehicle, the centerline, the map's polygons (layer
/// and ring) and route lanes, and v2's inputs (ego past, red lights, previous frame). Floats
/// are compared by their bits, so that -0.0 and 0.0 are different keys.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct EgoKey(Vec<u64>);

impl EgoKey {
    pub fn new(scene: &Scene, map: &DrivableMap) -> Self {
        let mut words = Words(Vec::new());
        words.floats(&scene.ego);
        words.int(scene.ego_time_us as u64);
        let v = &scene.vehicle;
        words.floats(&[v.width, v.front_length, v.rear_length, v.length, v.wheel_base]);
        words.int(scene.centerline_xyh.len() as u64);
        scene.centerline_xyh.iter().for_each(|p| words.floats(p));
        words.floats(&[scene.speed_limit_mps.unwrap_or(f64::NAN)]);
        words.int(scene.speed_limit_mps.is_some().into());

        words.int(map.polygons.len() as u64);
        for polygon in &map.polygons {
            words.int(polygon.layer as u64);
            words.int(polygon.ring.len() as u64);
            polygon.ring.iter().for_each(|p| words.floats(p));
        }
        words.int(map.route_lanes.len() as u64);
        map.route_lanes.iter().for_each(|&i| words.int(i as u64));

        let extended = &scene.extended;
        words.int(extended.ego_past.len() as u64);
        for pose in extended.ego_past.iter().chain(&extended.previous_ego) {
            words.floats(&[pose.t_s, pose.x, pose.y, pose.heading, pose.vx, pose.ax]);
        }
        words.int(extended.previous_ego.is_some().into());
        let lights = &extended.red_lights;
        words.int(lights.connectors.len() as u64);
        for (id, ring) in &lights.connectors {
            words.text(id);
            words.int(ring.len() as u64);
            ring.iter().for_each(|p| words.floats(p));
        }
        words.int(lights.red_at_step.len() as u64);
        for red in &lights.red_at_step {
            words.int(red.len() as u64);
            red.iter().for_each(|&i| words.int(i as u64));
        }
        Self(words.0)
    }
}

struct Words(Vec<u64>);

impl Words {
    fn int(&mut self, value: u64) {
        self.0.push(value);
    }

    fn floats(&mut self, values: &[f64]) {
        self.0.extend(values.iter().map(|v| v.to_bits()));
    }

    fn text(&mut self, text: &str) {
        self.int(text.len() as u64);
        self.0.extend(text.as_bytes().chunks(8).map(|c| c.iter().fold(0u64, |w, &b| (w << 8) | u64::from(b))));
    }
}
