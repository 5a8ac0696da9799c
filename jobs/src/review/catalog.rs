//! What the review app shows: every scored or judged scenario of a run with the facts a
//! reviewer filters on, and, on demand, its animation.

use std::collections::BTreeMap;

use anyhow::{Context, Result};
use operators::render::animation::Animation;
use operators::render::draw::{Frame, Impact, MapLayers, animate_scene};
use schemas::{
    CandidateRow, CrosswalkRow, DatasetRow, DrivableAreaRow, LaneRow, Output, RegionRow, RegularSampleRow, SceneRow,
    Step1MeasureRow, Step1VerdictRow, Step2VerdictRow, VocabularyRow,
};
use serde::Serialize;

use crate::commands::render::trajectory_overlays;

/// Where a scenario ended in the run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Outcome {
    /// A member of D_C or D_R (the `datasets` table).
    InDataset,
    /// A candidate step 1 rejected (its reasons say why).
    Step1Rejected,
    /// Scored in step 2, but no vocabulary trajectory satisfies the feasibility rule.
    NoEscape,
    /// Passed step 1 but has no score row (its scoring scene failed: see `errors`).
    Unscored,
    /// Kept by step 2, then left out of `datasets` by a reviewer's rejection (`rescore`).
    LeftOutByReview,
}

/// One agent's step-1 measures, as the scenario page lists them.
#[derive(Debug, Clone, Serialize)]
pub struct MeasureView {
    pub agent: u32,
    pub role: String,
    pub max_lane_deviation_m: f64,
    pub max_heading_deviation_deg: f64,
    pub first_collision_s: Option<f64>,
    pub impact_side: Option<String>,
    /// The first contact point in the ego's frame at that step, metres.
    pub contact_m: Option<[f64; 2]>,
    pub z_mismatches: Vec<String>,
}

/// One scenario of the gallery.
#[derive(Debug, Clone, Serialize)]
pub struct Entry {
    pub scenario_id: String,
    /// Path of its page relative to the gallery (`s/<slug>/`).
    pub path: String,
    /// `collision` (a generated candidate) or `regular` (a logged scene).
    pub dataset: String,
    /// The prompt set of a candidate, the log source of a regular sample.
    pub origin: String,
    pub outcome: Outcome,
    pub split: Option<String>,
    pub map_id: String,
    pub prompt_text: String,
    pub z_text: String,
    pub intended_side: Option<String>,
    /// The striker's measured impact side (step-1 measures).
    pub measured_side: Option<String>,
    /// Whether the candidate's region holds an intersection (none for regular samples).
    pub intersection: Option<bool>,
    pub feasible_trajectories: Option<u32>,
    pub best: Option<(u32, f64)>,
    pub worst: Option<(u32, f64)>,
    pub step1_reasons: Vec<String>,
    pub measures: Vec<MeasureView>,
}

/// How to draw one scenario.
struct Drawing {
    scene: SceneRow,
    ego: usize,
    start: usize,
    steps: usize,
    impact: Option<Impact>,
}

/// The run's tables the app needs, held in memory.
pub struct Catalog {
    pub location: String,
    pub entries: Vec<Entry>,
    by_slug: BTreeMap<String, usize>,
    candidates: BTreeMap<String, CandidateRow>,
    regular: BTreeMap<String, RegularSampleRow>,
    scenes: BTreeMap<String, SceneRow>,
    verdicts: BTreeMap<String, Step2VerdictRow>,
    vocabulary: Vec<VocabularyRow>,
    lanes: BTreeMap<String, Vec<LaneRow>>,
    areas: BTreeMap<String, Vec<DrivableAreaRow>>,
    crosswalks: BTreeMap<String, Vec<CrosswalkRow>>,
}

/// A URL path segment for a scenario id: the id itself when it is plain, else a digest.
pub fn slug(id: &str) -> String {
    if !id.is_empty() && id.chars().all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-') {
        id.to_string()
    } else {
        format!("x{}", &blake3::hash(id.as_bytes()).to_hex()[..16])
    }
}

fn by_map<T: Clone>(rows: Vec<T>, map_of: fn(&T) -> &str) -> BTreeMap<String, Vec<T>> {
    let mut grouped: BTreeMap<String, Vec<T>> = BTreeMap::new();
    for row in rows {
        grouped.entry(map_of(&row).to_string()).or_default().push(row);
    }
    grouped
}

impl Catalog {
    /// Reads a `collisiongen run` output.
    pub fn load(output: &Output) -> Result<Catalog> {
        let hint = || format!("reading {} (the output of `collisiongen run`)", output.location());
        let step1: Vec<Step1VerdictRow> = output.read_table().with_context(hint)?;
        let step2: BTreeMap<String, Step2VerdictRow> =
            output.read_table::<Step2VerdictRow>()?.into_iter().map(|v| (v.scenario_id.clone(), v)).collect();
        if step1.is_empty() && step2.is_empty() {
            anyhow::bail!(
                "{} has no step-1 or step-2 verdicts: is it the output of `collisiongen run`?",
                output.location()
            );
        }
        let members: BTreeMap<String, DatasetRow> =
            output.read_table::<DatasetRow>()?.into_iter().map(|d| (d.scenario_id.clone(), d)).collect();
        let candidates: BTreeMap<String, CandidateRow> =
            output.read_table::<CandidateRow>()?.into_iter().map(|c| (c.scenario_id.clone(), c)).collect();
        let regions: BTreeMap<String, bool> =
            output.read_table::<RegionRow>()?.into_iter().map(|r| (r.region_id, r.has_intersection)).collect();
        let mut measures: BTreeMap<String, Vec<Step1MeasureRow>> = BTreeMap::new();
        for m in output.read_table::<Step1MeasureRow>()? {
            measures.entry(m.scenario_id.clone()).or_default().push(m);
        }
        let regular: BTreeMap<String, RegularSampleRow> =
            output.read_table::<RegularSampleRow>()?.into_iter().map(|s| (s.sample_id.clone(), s)).collect();
        let scenes: BTreeMap<String, SceneRow> =
            output.read_table::<SceneRow>()?.into_iter().map(|s| (s.scene_id.clone(), s)).collect();

        let mut entries = Vec::new();
        for verdict in &step1 {
            let Some(candidate) = candidates.get(&verdict.scenario_id) else { continue };
            let scored = step2.get(&verdict.scenario_id);
            let outcome = match (verdict.passed, scored) {
                (false, _) => Outcome::Step1Rejected,
                (true, None) => Outcome::Unscored,
                (true, Some(_)) if members.contains_key(&verdict.scenario_id) => Outcome::InDataset,
                (true, Some(v)) if v.kept => Outcome::LeftOutByReview,
                (true, Some(_)) => Outcome::NoEscape,
            };
            let own = measures.get(&verdict.scenario_id).map(Vec::as_slice).unwrap_or_default();
            entries.push(Entry {
                scenario_id: verdict.scenario_id.clone(),
                path: format!("s/{}/", slug(&verdict.scenario_id)),
                dataset: "collision".into(),
                origin: candidate.prompt_set.clone(),
                outcome,
                split: members.get(&verdict.scenario_id).map(|m| m.split.clone()),
                map_id: candidate.map_id.clone(),
                prompt_text: candidate.prompt_text.clone(),
                z_text: candidate.z_text.clone(),
                intended_side: candidate.intended_side.clone(),
                measured_side: own.iter().find(|m| m.role == "striker").and_then(|m| m.impact_side.clone()),
                intersection: regions.get(&candidate.region_id).copied(),
                feasible_trajectories: scored.map(|v| v.feasible_trajectories),
                best: scored.map(|v| (v.best_index, v.best_score)),
                worst: scored.map(|v| (v.worst_index, v.worst_score)),
                step1_reasons: verdict.reasons.clone(),
                measures: own
                    .iter()
                    .map(|m| MeasureView {
                        agent: m.agent_index,
                        role: m.role.clone(),
                        max_lane_deviation_m: m.max_lane_deviation_m,
                        max_heading_deviation_deg: m.max_heading_deviation_deg,
                        first_collision_s: m.first_collision_step.map(|s| s as f64 * candidate.dt_s),
                        impact_side: m.impact_side.clone(),
                        contact_m: m.contact_x_m.zip(m.contact_y_m).map(|(x, y)| [x, y]),
                        z_mismatches: m.z_mismatches.clone(),
                    })
                    .collect(),
            });
        }
        for (id, sample) in &regular {
            let Some(scored) = step2.get(id) else { continue };
            let map_id = scenes.get(&sample.scene_id).map(|s| s.map_id.clone()).unwrap_or_default();
            entries.push(Entry {
                scenario_id: id.clone(),
                path: format!("s/{}/", slug(id)),
                dataset: "regular".into(),
                origin: sample.source.clone(),
                outcome: match (members.contains_key(id), scored.kept) {
                    (true, _) => Outcome::InDataset,
                    (false, true) => Outcome::LeftOutByReview,
                    (false, false) => Outcome::NoEscape,
                },
                split: members.get(id).map(|m| m.split.clone()),
                map_id,
                prompt_text: format!("logged scene {} at step {}", sample.scene_id, sample.step),
                z_text: String::new(),
                intended_side: None,
                measured_side: None,
                intersection: None,
                feasible_trajectories: Some(scored.feasible_trajectories),
                best: Some((scored.best_index, scored.best_score)),
                worst: Some((scored.worst_index, scored.worst_score)),
                step1_reasons: Vec::new(),
                measures: Vec::new(),
            });
        }
        entries.sort_by(|a, b| (&a.dataset, &a.scenario_id).cmp(&(&b.dataset, &b.scenario_id)));
        let by_slug = entries.iter().enumerate().map(|(i, e)| (slug(&e.scenario_id), i)).collect();
        Ok(Catalog {
            location: output.location().to_string(),
            entries,
            by_slug,
            candidates,
            regular,
            scenes,
            verdicts: step2,
            vocabulary: output.read_table()?,
            lanes: by_map(output.read_table()?, |l: &LaneRow| l.map_id.as_str()),
            areas: by_map(output.read_table()?, |a: &DrivableAreaRow| a.map_id.as_str()),
            crosswalks: by_map(output.read_table()?, |c: &CrosswalkRow| c.map_id.as_str()),
        })
    }

    /// The entry a page path names, if any.
    pub fn by_slug(&self, slug: &str) -> Option<&Entry> {
        self.by_slug.get(slug).map(|i| &self.entries[*i])
    }

    fn drawing(&self, entry: &Entry) -> Option<Drawing> {
        if let Some(candidate) = self.candidates.get(&entry.scenario_id) {
            let scene = operators::pdm_scene::candidate_scene(candidate);
            let striker = candidate.striker_index.map(|s| s as u32);
            let contact = entry.measures.iter().find(|m| Some(m.agent) == striker);
            let impact = contact.and_then(|m| {
                let step = (m.first_collision_s? / candidate.dt_s).round() as usize;
                let label = format!(
                    "contact: {}, intended {}",
                    m.impact_side.as_deref().unwrap_or("?"),
                    candidate.intended_side.as_deref().unwrap_or("none")
                );
                Impact::in_ego_frame(&candidate.tracks[0], step, m.contact_m?, label)
            });
            let steps = scene.num_steps as usize;
            return Some(Drawing { scene, ego: 0, start: 0, steps, impact });
        }
        let sample = self.regular.get(&entry.scenario_id)?;
        let mut scene = self.scenes.get(&sample.scene_id)?.clone();
        scene.ego_index = sample.ego_track_index as i32;
        Some(Drawing {
            scene,
            ego: sample.ego_track_index as usize,
            start: sample.step as usize,
            steps: 51,
            impact: None,
        })
    }

    /// The scenario's 5 s as an animation, the best and worst vocabulary trajectories drawn.
    pub fn animation(&self, entry: &Entry, size_px: u32) -> Option<Animation> {
        let drawing = self.drawing(entry)?;
        let map = drawing.scene.map_id.clone();
        let empty = (Vec::new(), Vec::new(), Vec::new());
        let layers = MapLayers {
            lanes: self.lanes.get(&map).unwrap_or(&empty.0),
            drivable_areas: self.areas.get(&map).unwrap_or(&empty.1),
            crosswalks: self.crosswalks.get(&map).unwrap_or(&empty.2),
        };
        let overlays = self
            .verdicts
            .get(&entry.scenario_id)
            .map(|v| trajectory_overlays(&drawing.scene, drawing.ego, drawing.start, v, &self.vocabulary))
            .unwrap_or_default();
        Some(animate_scene(
            &drawing.scene,
            &layers,
            drawing.start,
            drawing.steps,
            Frame { size_px, half_extent_m: 30.0 },
            &overlays,
            drawing.impact.as_ref(),
        ))
    }
}
