//! The scenes of a collisiongen output, rebuilt from its tables alone.
//!
//! A member of D_C is a row of `candidates`; a member of D_R is a row of `regular_samples` over
//! its logged scene in `scenes`. Both become the PDM scoring scene step 2 scored them on
//! (`operators::pdm_scene`), so the planner sees and is evaluated on exactly what its labels
//! were computed from. Candidates are read part by part and turned into scenes in parallel, so
//! memory holds one part of rows at a time.

use std::collections::HashMap;
use std::sync::Arc;

use anyhow::{Context, Result};
use operators::pdm_scene::{MapContext, candidate_scene, scene_at};
use rayon::prelude::*;
use schemas::Output;
use schemas::{CandidateRow, DatasetRow, DrivableAreaRow, LaneRow, RegularSampleRow, SceneRow, Table};

/// Which dataset a member belongs to.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum DatasetKind {
    Regular,
    Collision,
}

impl DatasetKind {
    pub fn parse(name: &str) -> Option<Self> {
        match name {
            "regular" => Some(Self::Regular),
            "collision" => Some(Self::Collision),
            _ => None,
        }
    }
    pub fn name(self) -> &'static str {
        match self {
            Self::Regular => "regular",
            Self::Collision => "collision",
        }
    }
}

/// A member of D_R or D_C (a `datasets` row).
#[derive(Debug, Clone, PartialEq)]
pub struct Member {
    pub scenario_id: String,
    pub dataset: DatasetKind,
    pub split: String,
    pub origin: String,
}

/// A member's scoring scene, with the logged ego future where it has one (D_R).
pub struct MemberScene<'m> {
    pub member: &'m Member,
    pub scene: pdm::scene::Scene,
    /// The map's lanes, for the planner's map tokens.
    pub map_id: String,
    pub logged_future_xyh: Option<Vec<[f64; 3]>>,
}

/// Reads every part of a table, failing with the table's name.
pub fn read<T: Table>(output: &Output) -> Result<Vec<T>> {
    output.read_table::<T>().with_context(|| format!("reading the `{}` table", T::NAME))
}

/// The members of D_R and D_C, in `datasets` order.
pub fn members(output: &Output) -> Result<Vec<Member>> {
    let rows = read::<DatasetRow>(output)?;
    anyhow::ensure!(
        !rows.is_empty(),
        "the output has no `datasets` table: run `collisiongen run SPEC.toml --out {}` first",
        output.location()
    );
    rows.into_iter()
        .map(|r| {
            let dataset = DatasetKind::parse(&r.dataset).ok_or_else(|| {
                anyhow::anyhow!("datasets: scenario {} has unknown dataset `{}`", r.scenario_id, r.dataset)
            })?;
            Ok(Member { scenario_id: r.scenario_id, dataset, split: r.split, origin: r.origin })
        })
        .collect()
}

/// Lanes, drivable areas and traffic lights by map.
pub struct MapLayers {
    pub lanes: HashMap<String, Vec<LaneRow>>,
    pub drivable_areas: HashMap<String, Vec<DrivableAreaRow>>,
    pub traffic_lights: HashMap<String, Vec<schemas::TrafficLightRow>>,
}

impl MapLayers {
    pub fn load(output: &Output) -> Result<Self> {
        let mut lanes: HashMap<String, Vec<LaneRow>> = HashMap::new();
        for lane in read::<LaneRow>(output)? {
            lanes.entry(lane.map_id.clone()).or_default().push(lane);
        }
        let mut drivable_areas: HashMap<String, Vec<DrivableAreaRow>> = HashMap::new();
        for area in read::<DrivableAreaRow>(output)? {
            drivable_areas.entry(area.map_id.clone()).or_default().push(area);
        }
        let mut traffic_lights: HashMap<String, Vec<schemas::TrafficLightRow>> = HashMap::new();
        for light in read::<schemas::TrafficLightRow>(output)? {
            traffic_lights.entry(light.map_id.clone()).or_default().push(light);
        }
        Ok(Self { lanes, drivable_areas, traffic_lights })
    }

    pub fn contexts(&self) -> HashMap<&str, MapContext<'_>> {
        self.lanes
            .iter()
            .map(|(map, lanes)| {
                let areas = self.drivable_areas.get(map).map_or(&[][..], |a| a.as_slice());
                let lights = self.traffic_lights.get(map).map_or(&[][..], |l| l.as_slice());
                (map.as_str(), MapContext::new(lanes, areas).with_traffic_lights(lights))
            })
            .collect()
    }
}

/// Why a member has no scene.
#[derive(Debug, Clone)]
pub struct SceneError {
    pub scenario_id: String,
    pub reason: String,
}

/// Builds the scene of every member `wanted` holds and hands each to `visit`, a part of rows
/// at a time (in parallel within the part). Returns the members that could not be built.
pub fn for_each_scene<F>(
    output: &Output,
    contexts: &HashMap<&str, MapContext<'_>>,
    wanted: &HashMap<&str, &Member>,
    visit: F,
) -> Result<Vec<SceneError>>
where
    F: Fn(MemberScene<'_>) + Sync,
{
    let build = |member: &Member, row: &SceneRow, ego: usize, step: usize, future: Option<Vec<[f64; 3]>>| {
        let context = contexts.get(row.map_id.as_str()).ok_or_else(|| SceneError {
            scenario_id: member.scenario_id.clone(),
            reason: format!("map {} has no lanes", row.map_id),
        })?;
        let scene = scene_at(row, ego, step, context)
            .map_err(|reason| SceneError { scenario_id: member.scenario_id.clone(), reason })?;
        visit(MemberScene { member, scene, map_id: row.map_id.clone(), logged_future_xyh: future });
        Ok(())
    };
    let mut errors = Vec::new();
    let mut found = 0usize;

    let wants_collision = wanted.values().any(|m| m.dataset == DatasetKind::Collision);
    if wants_collision {
        for key in output.list_parts(CandidateRow::NAME)? {
            let rows: Vec<CandidateRow> = output.read_part(&key)?;
            let chosen: Vec<(&Member, &CandidateRow)> = rows
                .iter()
                .filter_map(|r| {
                    wanted.get(r.scenario_id.as_str()).filter(|m| m.dataset == DatasetKind::Collision).map(|m| (*m, r))
                })
                .collect();
            found += chosen.len();
            let failed: Vec<SceneError> = chosen
                .par_iter()
                .filter_map(|(member, candidate)| build(member, &candidate_scene(candidate), 0, 0, None).err())
                .collect();
            errors.extend(failed);
        }
    }

    if wanted.values().any(|m| m.dataset == DatasetKind::Regular) {
        let scenes: HashMap<String, Arc<SceneRow>> =
            read::<SceneRow>(output)?.into_iter().map(|s| (s.scene_id.clone(), Arc::new(s))).collect();
        let samples = read::<RegularSampleRow>(output)?;
        let chosen: Vec<(&Member, &RegularSampleRow)> = samples
            .iter()
            .filter_map(|r| {
                wanted.get(r.sample_id.as_str()).filter(|m| m.dataset == DatasetKind::Regular).map(|m| (*m, r))
            })
            .collect();
        found += chosen.len();
        let failed: Vec<SceneError> = chosen
            .par_iter()
            .filter_map(|(member, sample)| {
                let Some(scene) = scenes.get(&sample.scene_id) else {
                    return Some(SceneError {
                        scenario_id: member.scenario_id.clone(),
                        reason: format!("scene {} is not in the `scenes` table", sample.scene_id),
                    });
                };
                let future = Some(sample.logged_future_xyh.clone());
                build(member, scene, sample.ego_track_index as usize, sample.step as usize, future).err()
            })
            .collect();
        errors.extend(failed);
    }
    if found < wanted.len() {
        errors.push(SceneError {
            scenario_id: String::new(),
            reason: format!("{} members have no row in `candidates` or `regular_samples`", wanted.len() - found),
        });
    }
    Ok(errors)
}
