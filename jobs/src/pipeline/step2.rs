//! Step 2 (paper §III-A, Filtering, Step 2): simulate and PDM-score every vocabulary
//! trajectory on a scenario, and keep the scenario when at least one avoids the collision.
//!
//! A collision candidate is scored from its first frame: the ego (track 0) at step 0 with its
//! box, speed and heading, every other agent's 50 decoded steps as the 2 Hz object tracks, the
//! region's map. The batch is `[PDM-Closed, vocabulary…]` as in Hydra's score targets, so EP is
//! normalised over the vocabulary and the PDM-Closed reference together.

use std::borrow::Cow;
use std::collections::HashMap;

use operators::decode::Role;
use operators::pdm_scene::{MapContext, candidate_scene, scene_at};
use operators::score_totals::{aggregation_of, totals};
use pdm::carry::{Next, VocabularyScorer};
use pdm::scene::Normalisation;
use pdm::scorer::{BatchScores, Formula, ScorerConfig};
use schemas::{CandidateRow, ErrorRow, ExtendedMetrics, Metrics, PdmScoreRow, RegionRow, Step2VerdictRow};
use serde::{Deserialize, Serialize};

use super::prepare::Prepared;
use super::spec::FeasibilityRule;
use crate::generation::Generated;

/// One scenario to score: a candidate slot or a regular sample, with its step-2 bucket.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Serialize, Deserialize)]
pub struct Job {
    pub bucket: u32,
    pub kind: JobKind,
    /// A candidate's [`super::keys::ego_start`] (0 for a regular sample), for the balance.
    pub start: u64,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Serialize, Deserialize)]
pub enum JobKind {
    /// Index into `Prepared::slots`; the candidate is decoded again where it is scored (a
    /// tenth of a millisecond), so only this index crosses workers.
    Collision { slot: u32 },
    /// Index into `Prepared::regular`.
    Regular { sample: u32 },
}

/// A scenario ready to score.
pub struct ScoringScene {
    pub scenario_id: String,
    pub dataset: &'static str,
    /// Prompt set or log source, for the summary and `datasets`.
    pub origin: String,
    pub scene: pdm::scene::Scene,
    /// A decoded candidate's intended impact sector and whether its striker touched it.
    pub intent: Option<(String, bool)>,
}

/// Decodes the candidate of a slot again (the same row step 1 wrote), or says why there is
/// none.
pub fn decode_slot(prepared: &Prepared, slot: u32) -> Result<Generated, String> {
    let slot = prepared.slots.get(slot as usize).ok_or("no such slot")?;
    let entry = &prepared.prompts[slot.prompt as usize];
    let interpretation = entry.interpretation.as_ref().ok_or("the prompt was not interpreted")?;
    let pool: Vec<&RegionRow> = entry.regions.iter().map(|&r| &prepared.world.regions[r as usize]).collect();
    let tries = prepared.spec.generator.region_tries;
    prepared.world.sample_pool(&entry.prompt, interpretation, &pool, entry.key, slot.sample as usize, tries).map_err(
        |reasons| match reasons.as_slice() {
            [one] => one.clone(),
            [first, rest @ ..] => format!("{first} (and {} more regions could not either)", rest.len()),
            [] => String::new(),
        },
    )
}

/// Scores scenarios: map contexts built once per map, a rayon pool of its own (one thread on
/// a timely worker, so that a worker uses one core).
pub struct Scorer<'a> {
    prepared: &'a Prepared,
    contexts: HashMap<&'a str, MapContext<'a>>,
    threads: rayon::ThreadPool,
    config: ScorerConfig,
}

impl<'a> Scorer<'a> {
    pub fn new(prepared: &'a Prepared, config: ScorerConfig) -> Self {
        Self::with_threads(prepared, config, 1)
    }

    /// A scorer whose batches spread over `threads` cores (for work outside the dataflow).
    pub fn with_threads(prepared: &'a Prepared, config: ScorerConfig, threads: usize) -> Self {
        let contexts = prepared
            .world
            .lanes_by_map
            .iter()
            .map(|(map, lanes)| {
                let areas = prepared.drivable_areas_by_map.get(map).map_or(&[][..], |a| a.as_slice());
                let lights = prepared.traffic_lights_by_map.get(map).map_or(&[][..], |l| l.as_slice());
                (map.as_str(), MapContext::new(lanes, areas).with_traffic_lights(lights))
            })
            .collect();
        let threads = rayon::ThreadPoolBuilder::new().num_threads(threads.max(1)).build().expect("a thread pool");
        Self { prepared, contexts, threads, config }
    }

    /// The scoring scene of a job, or the error row saying why there is none.
    pub fn scene(&self, job: &Job) -> Result<ScoringScene, ErrorRow> {
        match job.kind {
            JobKind::Collision { slot } => {
                let generated = decode_slot(self.prepared, slot).map_err(|why| {
                    ErrorRow::new("step2", "candidates", slot.to_string(), format!("the slot no longer decodes: {why}"))
                })?;
                let striker_sector =
                    generated.measures.iter().find(|m| m.role == Role::Striker).and_then(|m| m.impact_side);
                let mut scene = self.candidate(&generated.candidate)?;
                scene.intent = generated.candidate.intended_side.clone().map(|intended| {
                    let hit = striker_sector.is_some_and(|s| s.name() == intended);
                    (intended, hit)
                });
                Ok(scene)
            }
            JobKind::Regular { sample } => {
                let sample = &self.prepared.regular[sample as usize];
                let logged = self
                    .prepared
                    .scenes()
                    .iter()
                    .find(|s| s.scene_id == sample.scene_id)
                    .expect("regular samples come from the ingested scenes");
                let context = self.contexts.get(sample.map_id.as_str()).ok_or_else(|| {
                    ErrorRow::new("step2", &logged.source_file, &sample.sample_id, "the scene's map has no lanes")
                })?;
                let scene = scene_at(logged, sample.ego_track_index as usize, sample.step as usize, context)
                    .map_err(|e| ErrorRow::new("step2", &logged.source_file, &sample.sample_id, e))?;
                Ok(ScoringScene {
                    scenario_id: sample.sample_id.clone(),
                    dataset: "regular",
                    origin: sample.source.clone(),
                    scene,
                    intent: None,
                })
            }
        }
    }

    /// The scoring scene of a stored candidate.
    pub fn candidate(&self, candidate: &CandidateRow) -> Result<ScoringScene, ErrorRow> {
        let context = self.contexts.get(candidate.map_id.as_str()).ok_or_else(|| {
            ErrorRow::new("step2", "candidates", &candidate.scenario_id, "the candidate's map has no lanes")
        })?;
        let scene = scene_at(&candidate_scene(candidate), 0, 0, context)
            .map_err(|e| ErrorRow::new("step2", "candidates", &candidate.scenario_id, e))?;
        Ok(ScoringScene {
            scenario_id: candidate.scenario_id.clone(),
            dataset: "collision",
            origin: candidate.prompt_set.clone(),
            scene,
            intent: None,
        })
    }

    /// Simulates and scores `[PDM-Closed, vocabulary…]` on every scene, handing each row to
    /// `done` with the scene's index as it is made. Scenes whose egos look alike (the same
    /// initial state, start time and map size) are scored one after another, so that each can
    /// take what the one before decided of the ego alone (`pdm::carry`: the same bits as
    /// scoring it afresh, for a fifth to a third of the time in `pdm bench`). Returns how many
    /// scenes were scored on a carried part.
    pub fn score_each(&self, scenes: &[&ScoringScene], mut done: impl FnMut(usize, PdmScoreRow)) -> u64 {
        let likeness = |i: usize| {
            let scene = &scenes[i].scene;
            (scene.ego.map(f64::to_bits), scene.ego_time_us, scene.map_polygons.len(), scene.centerline_xyh.len())
        };
        let mut order: Vec<usize> = (0..scenes.len()).collect();
        order.sort_by_cached_key(|&i| likeness(i));
        let mut vocabulary = VocabularyScorer::new(&self.prepared.vocabulary, self.config);
        let mut kept_map = None;
        for (k, &i) in order.iter().enumerate() {
            let next = match order.get(k + 1) {
                Some(&j) if likeness(j) == likeness(i) => Next::SameEgo,
                _ => Next::Other,
            };
            done(i, self.score_carrying(scenes[i], &mut vocabulary, &mut kept_map, next));
        }
        vocabulary.scenes_carried()
    }

    /// Scores one scene, with `vocabulary`'s part and `kept_map` carried from the scene before
    /// (the map where this scene builds the same), keeping this scene's for the next when
    /// `next` says it looks alike.
    fn score_carrying<'s>(
        &self,
        scoring: &'s ScoringScene,
        vocabulary: &mut VocabularyScorer,
        kept_map: &mut Option<KeptMap<'s>>,
        next: Next,
    ) -> PdmScoreRow {
        // v2 skips intersections in DDC and LK: the scene gets its intersection areas, and
        // PDM-Closed chooses by v2's default totals as NAVSIM v2's planner does (as v1 runs plan
        // with v1.1's: the run's weights are aggregation, re-derivable by `rescore`).
        let (scene, closed_config) = if self.config.extended {
            let scene = operators::pdm_scene::with_intersection_areas(scoring.scene.clone());
            let scorer = ScorerConfig::navsim_v2_epdms();
            (Cow::Owned(scene), pdm::pdm_closed::PdmClosedConfig { scorer, ..Default::default() })
        } else {
            (Cow::Borrowed(&scoring.scene), Default::default())
        };
        // One map, rasters included, for PDM-Closed's proposals and the vocabulary's.
        let map = match kept_map.take() {
            Some(kept) if kept.scene.builds_the_map_of(&scene) => kept.map,
            _ => scene.drivable_map_for_proposals(&self.prepared.vocabulary),
        };
        let closed = pdm::pdm_closed::plan_on(&scene, &closed_config, &map);
        let observation = scene.logged_observation();
        let scores = self
            .threads
            .install(|| vocabulary.score(&map, &scene, &observation, &closed.states_41, Normalisation::Batch, next));
        if next == Next::SameEgo {
            *kept_map = Some(KeptMap { scene, map });
        }
        let (pdm_closed, trajectories) = split_reference(&scores);
        let (pdm_closed_extended, extended) = if self.config.extended { split_extended(&scores) } else { (None, None) };
        PdmScoreRow {
            scenario_id: scoring.scenario_id.clone(),
            dataset: scoring.dataset.to_string(),
            vocabulary_id: self.prepared.vocabulary_id.clone(),
            scorer: self.prepared.spec.scorer.formula.name().to_string(),
            aggregation: aggregation_of(&self.config),
            pdm_closed,
            pdm_closed_score: scores.score[0],
            trajectories,
            pdm_closed_extended,
            extended,
        }
    }
}

/// A scene's map, kept for the next scene when that builds the same
/// ([`pdm::scene::Scene::builds_the_map_of`]): building it (polygons, grids, the rasters over
/// the window the vocabulary reaches) takes about 25 M instructions on a pool's candidate
/// scene, a quarter of what scoring its 8,192 proposals on a carried ego takes (callgrind,
/// `pdm bench --run-choice first-by-id`).
struct KeptMap<'s> {
    scene: Cow<'s, pdm::scene::Scene>,
    map: pdm::map::DrivableMap,
}

/// v2's sub-scores of row 0 and rows 1… of a batch (EC absent where the scene has no
/// previous frame, and always for PDM-Closed).
fn split_extended(scores: &BatchScores) -> (Option<ExtendedMetrics<f64>>, Option<ExtendedMetrics<Vec<f64>>>) {
    let p = &scores.proposals;
    let rest = &p[1..];
    let closed = ExtendedMetrics {
        traffic_light_compliance: p[0].traffic_light_compliance,
        lane_keeping: p[0].lane_keeping,
        history_comfort: p[0].history_comfort,
        two_frame_extended_comfort: p[0].two_frame_extended_comfort,
    };
    let trajectories = ExtendedMetrics {
        traffic_light_compliance: rest.iter().map(|m| m.traffic_light_compliance).collect(),
        lane_keeping: rest.iter().map(|m| m.lane_keeping).collect(),
        history_comfort: rest.iter().map(|m| m.history_comfort).collect(),
        two_frame_extended_comfort: rest.iter().map(|m| m.two_frame_extended_comfort).collect(),
    };
    (Some(closed), Some(trajectories))
}

/// Row 0 of a batch (PDM-Closed) and rows 1… (the vocabulary) as table sub-scores.
fn split_reference(scores: &BatchScores) -> (Metrics<f64>, Metrics<Vec<f64>>) {
    let column = |value: &dyn Fn(usize) -> f64| -> (f64, Vec<f64>) {
        (value(0), (1..scores.proposals.len()).map(value).collect())
    };
    let p = &scores.proposals;
    let (nc, nc_all) = column(&|i| p[i].no_at_fault_collisions);
    let (dac, dac_all) = column(&|i| p[i].drivable_area_compliance);
    let (ddc, ddc_all) = column(&|i| scores.driving_direction_compliance[i]);
    let (ttc, ttc_all) = column(&|i| p[i].time_to_collision_within_bound);
    let (comfort, comfort_all) = column(&|i| p[i].comfort);
    let (progress, progress_all) = column(&|i| p[i].progress_raw_m);
    (
        Metrics {
            no_at_fault_collisions: nc,
            drivable_area_compliance: dac,
            driving_direction_compliance: ddc,
            time_to_collision_within_bound: ttc,
            comfort,
            progress_raw_m: progress,
        },
        Metrics {
            no_at_fault_collisions: nc_all,
            drivable_area_compliance: dac_all,
            driving_direction_compliance: ddc_all,
            time_to_collision_within_bound: ttc_all,
            comfort: comfort_all,
            progress_raw_m: progress_all,
        },
    )
}

/// Gives a stored row another aggregation: its totals are derived from the sub-scores (the
/// batch `[PDM-Closed, vocabulary…]` as scored), so only the aggregation, the formula's name
/// and the stored PDM-Closed total change.
pub fn rederive(row: &mut PdmScoreRow, config: &ScorerConfig, formula: Formula) {
    row.aggregation = aggregation_of(config);
    row.scorer = formula.name().to_string();
    // The one stored total follows the aggregation (derived as a fresh scoring computes it).
    row.pdm_closed_score = totals(row).score[0];
}

/// Whether trajectory values satisfy a feasibility rule (see `feasibility.rule`).
fn feasible(rule: FeasibilityRule, min_score: f64, nc: f64, dac: f64, ddc: f64, score: f64) -> bool {
    rule.avoids(nc, dac, ddc) && score >= min_score
}

/// The step-2 verdict of a score row under a rule.
pub fn verdict(row: &PdmScoreRow, rule: FeasibilityRule, min_score: f64) -> Step2VerdictRow {
    let t = &row.trajectories;
    let totals = totals(row);
    let (closed_score, scores) = (totals.score[0], &totals.score[1..]);
    let feasible_trajectories = (0..row.vocabulary_size())
        .filter(|&i| {
            feasible(
                rule,
                min_score,
                t.no_at_fault_collisions[i],
                t.drivable_area_compliance[i],
                t.driving_direction_compliance[i],
                scores[i],
            )
        })
        .count() as u32;
    let mut best = 0;
    let mut worst = 0;
    for (i, &s) in scores.iter().enumerate() {
        if s > scores[best] {
            best = i;
        }
        if s < scores[worst] {
            worst = i;
        }
    }
    let c = &row.pdm_closed;
    Step2VerdictRow {
        scenario_id: row.scenario_id.clone(),
        dataset: row.dataset.clone(),
        rule: rule.name().to_string(),
        feasible_trajectories,
        best_index: best as u32,
        best_score: scores.get(best).copied().unwrap_or(0.0),
        worst_index: worst as u32,
        worst_score: scores.get(worst).copied().unwrap_or(0.0),
        pdm_closed_feasible: feasible(
            rule,
            min_score,
            c.no_at_fault_collisions,
            c.drivable_area_compliance,
            c.driving_direction_compliance,
            closed_score,
        ),
        kept: feasible_trajectories > 0,
    }
}
