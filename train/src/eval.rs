//! NAVSIM-style non-reactive evaluation: every planner outputs a trajectory at the scene's
//! start, the PDM simulator tracks it, and the scorer scores it pairwise with PDM-Closed, so
//! EP is normalised over `[PDM-Closed, planner]` as in NAVSIM's `pdm_score`.
//!
//! NAVSIM has no PDM-Closed agent: its PDM-Closed numbers are the reference row of that pair.
//! So the `pdm_closed` planner is the reference itself, paired with itself; re-deriving poses
//! from its states and tracking them again would drive a slightly different trajectory.
//!
//! With `epdms`, every scene is also scored as NAVSIM v2 evaluates (`EpdmsScores`): the scene
//! with its intersection areas and ego past, PDM-Closed planning under EPDMS as v2's reference,
//! each planner in its pair with it, and on logged scenes v2.2's human-penalty filter with the
//! logged ego future as the human trajectory. A planner has no plan of the previous frame here,
//! so EC is left out of the total (its weight drops, as in navsim's one-stage scoring).

use std::collections::HashMap;
use std::path::Path;
use std::sync::Mutex;

use anyhow::Result;
use pdm::pdm_closed::{PdmClosedConfig, plan};
use pdm::scene::{Normalisation, Proposal, Scene, evaluate_scores};
use pdm::scorer::{ScorerConfig, aggregate};
use rayon::prelude::*;
use schemas::EvaluationRow;
use schemas::Output;

use crate::planners::{Plan, Planner, PlanningScene, Trajectory};
use crate::scenes::{MapLayers, Member, for_each_scene, members};

pub struct EvalSummary {
    pub rows: Vec<EvaluationRow>,
    /// Members without a scene, with the reason.
    pub skipped: Vec<(String, String)>,
    pub scenes: usize,
    pub seconds: f64,
}

/// Evaluates `planners` on the members of `splits`.
pub fn evaluate_planners(
    output: &Output,
    planners: &[&dyn Planner],
    splits: &[&str],
    scorer: ScorerConfig,
    epdms: bool,
    limit_per_dataset: Option<usize>,
    progress: bool,
) -> Result<EvalSummary> {
    anyhow::ensure!(
        !scorer.extended,
        "the evaluation's --scorer is a v1 formula (its columns are v1's sub-scores); add --epdms for NAVSIM v2's score"
    );
    let started = std::time::Instant::now();
    let all = members(output)?;
    let mut taken: HashMap<crate::scenes::DatasetKind, usize> = HashMap::new();
    let chosen: Vec<&Member> = all
        .iter()
        .filter(|m| splits.contains(&m.split.as_str()))
        .filter(|m| {
            let n = taken.entry(m.dataset).or_default();
            *n += 1;
            limit_per_dataset.is_none_or(|limit| *n <= limit)
        })
        .collect();
    let wanted: HashMap<&str, &Member> = chosen.iter().map(|m| (m.scenario_id.as_str(), *m)).collect();
    let layers = MapLayers::load(output)?;
    let contexts = layers.contexts();
    let bar = progress::Progress::started("safefusion", progress, "building scenes", chosen.len() as u64, "scenes");
    type Built = (Member, String, Scene, Option<Vec<[f64; 3]>>);
    let built: Mutex<Vec<Built>> = Mutex::new(Vec::new());
    let errors = for_each_scene(output, &contexts, &wanted, |s| {
        built.lock().unwrap().push((s.member.clone(), s.map_id.clone(), s.scene, s.logged_future_xyh));
        bar.inc(1);
    })?;
    bar.finish();
    let mut built = built.into_inner().unwrap();
    // Scenes arrive in parallel: order them as `datasets` lists them.
    let order: HashMap<&str, usize> = chosen.iter().enumerate().map(|(i, m)| (m.scenario_id.as_str(), i)).collect();
    built.sort_by_key(|(m, _, _, _)| order[m.scenario_id.as_str()]);

    let planning: Vec<PlanningScene> =
        built.iter().map(|(_, map, scene, _)| PlanningScene { scene, map: &contexts[map.as_str()] }).collect();
    // A learned planner runs its network over every scene: minutes at paper scale, so the bar
    // counts planners as they finish.
    let bar = progress::Progress::started("safefusion", progress, "planning", planners.len() as u64, "planners");
    let plans: Vec<Vec<Plan>> = planners
        .iter()
        .map(|p| {
            let plan = p.plan(&planning);
            bar.inc(1);
            plan
        })
        .collect();
    bar.finish();
    let names: Vec<String> = planners.iter().map(|p| p.name()).collect();

    let bar =
        progress::Progress::started("safefusion", progress, "simulating and scoring", built.len() as u64, "scenes");
    let per_scene: Vec<Vec<EvaluationRow>> = built
        .par_iter()
        .enumerate()
        .map(|(s, (member, _, scene, logged_future))| {
            let reference = plan(scene, &PdmClosedConfig::default());
            // Every distinct trajectory is simulated once, in one batch behind the reference;
            // each planner is then scored in its pair [PDM-Closed, planner] as NAVSIM does.
            let proposals: Vec<Proposal> = plans
                .iter()
                .filter_map(|p| match &p[s].trajectory {
                    Trajectory::Poses(poses) => Some(*poses),
                    Trajectory::PdmClosedReference => None,
                })
                .collect();
            let observation = scene.logged_observation();
            let scores =
                evaluate_scores(scene, &observation, &reference.states_41, &proposals, scorer, Normalisation::Batch);
            let metrics = &scores.proposals;
            let v2 = epdms.then(|| epdms_of_scene(scene, &proposals, logged_future.as_deref()));
            let mut next_proposal = 1;
            let rows = (0..planners.len())
                .map(|p| {
                    let row = match plans[p][s].trajectory {
                        Trajectory::Poses(_) => {
                            next_proposal += 1;
                            next_proposal - 1
                        }
                        Trajectory::PdmClosedReference => 0,
                    };
                    let pair = aggregate(vec![metrics[0].clone(), metrics[row].clone()], &scorer);
                    let own = &pair.proposals[1];
                    EvaluationRow {
                        planner: names[p].clone(),
                        scenario_id: member.scenario_id.clone(),
                        dataset: member.dataset.name().to_string(),
                        split: member.split.clone(),
                        origin: member.origin.clone(),
                        vocabulary_entry: plans[p][s].vocabulary_entry,
                        no_at_fault_collisions: own.no_at_fault_collisions,
                        drivable_area_compliance: own.drivable_area_compliance,
                        driving_direction_compliance: pair.driving_direction_compliance[1],
                        time_to_collision_within_bound: own.time_to_collision_within_bound,
                        ego_progress: pair.ego_progress[1],
                        comfort: own.comfort,
                        score: pair.score[1],
                        progress_m: Some(own.progress_raw_m),
                        epdms: v2.as_ref().map(|v2| v2.of_row(row)),
                    }
                })
                .collect();
            bar.inc(1);
            rows
        })
        .collect();
    bar.finish();
    let mut rows: Vec<EvaluationRow> = Vec::new();
    for p in 0..planners.len() {
        rows.extend(per_scene.iter().map(|r| r[p].clone()));
    }
    Ok(EvalSummary {
        rows,
        skipped: errors.into_iter().map(|e| (e.scenario_id, e.reason)).collect(),
        scenes: built.len(),
        seconds: started.elapsed().as_secs_f64(),
    })
}

/// A scene scored as NAVSIM v2 evaluates it: the batch `[PDM-Closed under EPDMS, proposals…]`
/// and, on a logged scene, the human trajectory's own row.
struct SceneEpdms {
    scores: pdm::scorer::BatchScores,
    human: Option<pdm::extended::Epdms>,
    config: ScorerConfig,
}

impl SceneEpdms {
    /// Row `row` of the batch in its pair with PDM-Closed, filtered by the human row.
    fn of_row(&self, row: usize) -> schemas::EpdmsScores {
        let pair = aggregate(vec![self.scores.proposals[0].clone(), self.scores.proposals[row].clone()], &self.config);
        let mut own = pdm::extended::Epdms::of(&pair, 1);
        if let Some(human) = &self.human {
            own = own.forgiving(human, &self.config);
        }
        schemas::EpdmsScores {
            no_at_fault_collisions: own.no_at_fault_collisions,
            drivable_area_compliance: own.drivable_area_compliance,
            driving_direction_compliance: own.driving_direction_compliance,
            traffic_light_compliance: own.traffic_light_compliance,
            ego_progress: own.ego_progress,
            time_to_collision_within_bound: own.time_to_collision_within_bound,
            lane_keeping: own.lane_keeping,
            history_comfort: own.history_comfort,
            score: own.score,
        }
    }
}

fn epdms_of_scene(scene: &Scene, proposals: &[Proposal], logged_future: Option<&[[f64; 3]]>) -> SceneEpdms {
    let config = ScorerConfig::navsim_v2_epdms();
    let mut scene = operators::pdm_scene::with_intersection_areas(scene.clone());
    // A planner's plan of the previous frame is not made here: no EC.
    scene.extended.previous_ego = None;
    let reference = plan(&scene, &PdmClosedConfig { scorer: config, ..Default::default() });
    let observation = scene.logged_observation();
    let scores = evaluate_scores(&scene, &observation, &reference.states_41, proposals, config, Normalisation::Batch);
    // navsim scores the human alone and without the ego past (so HC is never forgiven).
    let human = logged_future.filter(|f| f.len() == pdm::state::NUM_POSES).map(|future| {
        let poses: Proposal = std::array::from_fn(|t| future[t]);
        let states = pdm::trajectory::proposal_states(&scene.ego, scene.ego_time_us, &poses);
        let mut alone = scene.clone();
        alone.extended.ego_past.clear();
        let own = evaluate_scores(&alone, &observation, &states, &[], config, Normalisation::Batch);
        pdm::extended::Epdms::of(&own, 0)
    });
    SceneEpdms { scores, human, config }
}

/// Writes one part per planner under `DIR/evaluations/`, replacing that planner's earlier part.
pub fn write_evaluations(dir: &Path, rows: &[EvaluationRow]) -> Result<Vec<std::path::PathBuf>> {
    let folder = dir.join("evaluations");
    std::fs::create_dir_all(&folder)?;
    let mut names: Vec<&str> = rows.iter().map(|r| r.planner.as_str()).collect();
    names.dedup();
    let mut written = Vec::new();
    for name in names {
        let part: Vec<EvaluationRow> = rows.iter().filter(|r| r.planner == name).cloned().collect();
        let file = folder.join(format!("{}.parquet", slug(name)));
        let tmp = file.with_extension("parquet.tmp");
        std::fs::write(&tmp, schemas::rows_to_parquet(&part)?)?;
        std::fs::rename(&tmp, &file)?;
        written.push(file);
    }
    Ok(written)
}

/// Reads every part under `DIR/evaluations/`.
pub fn read_evaluations(dir: &Path) -> Result<Vec<EvaluationRow>> {
    let folder = dir.join("evaluations");
    let mut files: Vec<_> = std::fs::read_dir(&folder)
        .map_err(|e| anyhow::anyhow!("{}: {e}; run `safefusion eval --out {}` first", folder.display(), dir.display()))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "parquet"))
        .collect();
    files.sort();
    let mut rows = Vec::new();
    for file in files {
        let bytes = std::fs::read(&file)?;
        rows.extend(
            schemas::rows_from_parquet::<EvaluationRow>(bytes::Bytes::from(bytes))
                .map_err(|e| anyhow::anyhow!("{}: {e}", file.display()))?,
        );
    }
    Ok(rows)
}

fn slug(name: &str) -> String {
    name.chars().map(|c| if c.is_ascii_alphanumeric() || c == '-' || c == '_' { c } else { '_' }).collect()
}
