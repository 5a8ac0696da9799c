//! NAVSIM-style non-reactive evaluation: every planner outputs a trajectory at the scene's
//! start, the PDM simulator tracks it, and the scorer scores it pairwise with PDM-Closed, so
//! EP is normalised over `[PDM-Closed, planner]` as in NAVSIM's `pdm_score`.
//!
//! NAVSIM has no PDM-Closed agent: its PDM-Closed numbers are the reference row of that pair.
//! So the `pdm_closed` planner is the reference itself, paired with itself; re-deriving poses
//! from its states and tracking them again would drive a slightly different trajectory.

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
    limit_per_dataset: Option<usize>,
    progress: bool,
) -> Result<EvalSummary> {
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
    let built: Mutex<Vec<(Member, String, Scene)>> = Mutex::new(Vec::new());
    let errors = for_each_scene(output, &contexts, &wanted, |s| {
        built.lock().unwrap().push((s.member.clone(), s.map_id.clone(), s.scene));
        bar.inc(1);
    })?;
    bar.finish();
    let mut built = built.into_inner().unwrap();
    // Scenes arrive in parallel: order them as `datasets` lists them.
    let order: HashMap<&str, usize> = chosen.iter().enumerate().map(|(i, m)| (m.scenario_id.as_str(), i)).collect();
    built.sort_by_key(|(m, _, _)| order[m.scenario_id.as_str()]);

    let planning: Vec<PlanningScene> =
        built.iter().map(|(_, map, scene)| PlanningScene { scene, map: &contexts[map.as_str()] }).collect();
    let plans: Vec<Vec<Plan>> = planners.iter().map(|p| p.plan(&planning)).collect();
    let names: Vec<String> = planners.iter().map(|p| p.name()).collect();

    let bar =
        progress::Progress::started("safefusion", progress, "simulating and scoring", built.len() as u64, "scenes");
    let per_scene: Vec<Vec<EvaluationRow>> = built
        .par_iter()
        .enumerate()
        .map(|(s, (member, _, scene))| {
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
