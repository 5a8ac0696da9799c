//! The candidate pool: prompts decoded on retrieved regions, measured for step 1.
//!
//! Shared by `collisiongen pool` (one process, rayon) and `collisiongen run` (the timely
//! dataflow). [`World`] holds what decoding needs; [`World::sample`] decodes and measures one
//! (prompt, sample) pair on one region, so any worker can decode any pair and get the same row.

use std::collections::BTreeMap;

use rayon::prelude::*;

use anyhow::{Context, Result};
use operators::consistency::ZField;
use operators::decode::path::LaneGraph;
use operators::decode::scene::to_scene;
use operators::decode::strike::{Affordances, Requirement, lane_needs, manoeuvre_of, region_affordances};
use operators::decode::{LaneDecoder, Role, SceneDecoder};
use operators::geom::Pose2;
use operators::interpret::{ImpactSide, Interpretation};
use operators::lane_index::LaneIndex;
use operators::prompts::{Prompt, StrikeDirection, splitmix};
use operators::regions::is_vehicle_lane;
use operators::retrieval::{rank_regions, region_map_vector};
use operators::step1::{AgentMeasures, Thresholds, measure, verdict};
use operators::z::{MapVector, print_lctgen};
use schemas::{CandidateRow, LaneRow, RegionRow, SceneRow, Step1MeasureRow, Step1VerdictRow};

use crate::fit_cache::{FitCache, FitSource};

/// How a prompt's regions are retrieved.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize, clap::ValueEnum)]
#[serde(rename_all = "snake_case")]
pub enum Retrieval {
    /// LCTGen's map retrieval: the regions whose map vector is nearest the prompt's (weighted
    /// L1), widened to the next nearest until there are enough of them.
    MapVector,
    /// Any region whose intersection flag matches the prompt's.
    IntersectionFlag,
}

impl Retrieval {
    pub fn name(self) -> &'static str {
        match self {
            Retrieval::MapVector => "map_vector",
            Retrieval::IntersectionFlag => "intersection_flag",
        }
    }
}

/// One decoded candidate with its measures, before it becomes rows.
pub struct Generated {
    pub candidate: CandidateRow,
    pub measures: Vec<AgentMeasures>,
    pub direction: StrikeDirection,
}

/// 16 hex digits of BLAKE3 over everything that makes the scenario what it is.
pub fn scenario_id(candidate: &CandidateRow) -> String {
    let mut hasher = blake3::Hasher::new();
    for text in [&candidate.region_id, &candidate.prompt_id, &candidate.z_text] {
        hasher.update(text.as_bytes());
        hasher.update(&[0]);
    }
    hasher.update(&candidate.seed.to_le_bytes());
    for track in &candidate.tracks {
        hasher.update(&track.length_m.to_le_bytes());
        hasher.update(&track.width_m.to_le_bytes());
        for series in [&track.x, &track.y, &track.heading, &track.vx, &track.vy] {
            for value in series {
                hasher.update(&value.to_le_bytes());
            }
        }
    }
    hasher.finalize().to_hex()[..16].to_string()
}

/// Everything `pool` decodes on: lanes and their index per map, the regions, the decoder.
pub struct World {
    pub regions: Vec<RegionRow>,
    map_vectors: Vec<MapVector>,
    affordances: Vec<Affordances>,
    pub lanes_by_map: BTreeMap<String, Vec<LaneRow>>,
    index_by_map: BTreeMap<String, LaneIndex>,
    decoder: Decoder,
}

/// The decoder a world decodes with (`generator.decoder`).
// One per world, never in a collection: the size difference of the variants costs nothing.
#[allow(clippy::large_enum_variant)]
pub enum Decoder {
    /// The data-driven lane decoder, fitted on the logs.
    Lane(LaneDecoder),
    /// A trained generator (`generator.checkpoint`) for every agent besides the ego and the
    /// striker, the fitted lane decoder for those two.
    Learned(Box<learned::LearnedDecoder>),
}

impl Decoder {
    fn as_scene_decoder(&self) -> &dyn SceneDecoder {
        match self {
            Decoder::Lane(lane) => lane,
            Decoder::Learned(learned) => learned.as_ref(),
        }
    }
}

impl World {
    /// Reads regions, scenes and lanes from an output that holds them.
    pub fn load(output: &schemas::Output) -> Result<Self> {
        let regions = output.read_table::<RegionRow>().context("reading regions (run `collisiongen regions` first)")?;
        Ok(Self::new(regions, &output.read_table::<SceneRow>()?, output.read_table::<LaneRow>()?))
    }

    /// The decoder draws from the attribute mixtures and motion modes fitted on these logs
    /// (logged sizes, uniform draws and no drift only where they are too few to fit).
    pub fn new(regions: Vec<RegionRow>, scenes: &[SceneRow], lanes: Vec<LaneRow>) -> Self {
        Self::with_fit_cache(regions, scenes, lanes, None).0
    }

    /// [`World::new`], the decoder's fit read from `cache` where it holds one for these logs
    /// and kept there where it does not: the same world either way, and where it came from.
    pub fn with_fit_cache(
        regions: Vec<RegionRow>,
        scenes: &[SceneRow],
        lanes: Vec<LaneRow>,
        cache: Option<&FitCache>,
    ) -> (Self, FitSource) {
        let lanes_by_map = schemas::lanes_by_map(lanes);
        let fit = || match cache.and_then(|cache| cache.load(operators::decode::real_vehicle_sizes(scenes))) {
            Some(decoder) => (decoder, FitSource::Cache),
            None => {
                let decoder = LaneDecoder::fitted_on(scenes, &lanes_by_map);
                if let Some(cache) = cache {
                    cache.store(&decoder);
                }
                (decoder, FitSource::Fitted)
            }
        };
        // The decoder's fit and the regions' affordances share no state: computed side by side
        // (the fit's threads and the regions' work-stealing fill the cores between them).
        let ((decoder, fit_source), affordances) = rayon::join(fit, || {
            regions
                .par_iter()
                .map(|region| {
                    let lanes = lanes_by_map.get(&region.map_id).map_or(&[][..], |l| l.as_slice());
                    let frame = Pose2::new(region.center_x, region.center_y, region.center_heading);
                    region_affordances(&LaneGraph::new(lanes, frame), region)
                })
                .collect()
        });
        let index_by_map =
            lanes_by_map.iter().map(|(m, l)| (m.clone(), LaneIndex::build(l, is_vehicle_lane))).collect();
        let map_vectors = regions.iter().map(region_map_vector).collect();
        let world =
            Self { regions, map_vectors, affordances, lanes_by_map, index_by_map, decoder: Decoder::Lane(decoder) };
        (world, fit_source)
    }

    /// The same world decoding with the generator of `checkpoint` (the fitted lane decoder
    /// still places the ego and the striker).
    pub fn with_learned_decoder(mut self, checkpoint: &std::path::Path) -> Result<Self> {
        if let Decoder::Lane(lane) = self.decoder {
            let learned = learned::LearnedDecoder::load(checkpoint, lane)
                .with_context(|| format!("generator.checkpoint = {}", checkpoint.display()))?;
            self.decoder = Decoder::Learned(Box::new(learned));
        }
        Ok(self)
    }

    /// The mixtures and motion modes the decoder draws from, as `generator_fit` rows (empty
    /// where the logs were too few to fit them).
    pub fn decoder_fit_rows(&self) -> Vec<schemas::GeneratorFitRow> {
        match &self.decoder {
            Decoder::Lane(lane) => lane.fit_rows(),
            Decoder::Learned(learned) => learned.lane_decoder().fit_rows(),
        }
    }

    /// The key every draw for a prompt derives from.
    pub fn prompt_key(seed: u64, prompt: &Prompt) -> u64 {
        splitmix(seed, prompt.prompt_id.bytes().fold(0u64, |h, b| h.wrapping_mul(31).wrapping_add(b as u64)))
    }

    /// The region sample `j` of a prompt is decoded on first, from its retrieved pool.
    pub fn pick<'a>(pool: &[&'a RegionRow], key: u64, j: usize) -> Option<&'a RegionRow> {
        pool.get(Self::pick_index(pool.len(), key, j)).copied()
    }

    fn pick_index(len: usize, key: u64, j: usize) -> usize {
        (splitmix(key, j as u64) % len.max(1) as u64) as usize
    }

    /// Decodes sample `j` of a prompt on the region [`World::pick`] gives, or when the decoder
    /// cannot realise z there, on the next regions of the pool in turn (at most `tries`): the
    /// first that realises it, or every region's reason.
    pub fn sample_pool(
        &self,
        prompt: &Prompt,
        interpretation: &Interpretation,
        pool: &[&RegionRow],
        key: u64,
        j: usize,
        tries: usize,
    ) -> Result<Generated, Vec<String>> {
        if pool.is_empty() {
            return Err(vec!["no region offers what the prompt's striker needs on a road like z's".to_string()]);
        }
        let start = Self::pick_index(pool.len(), key, j);
        let mut reasons = Vec::new();
        for i in 0..tries.clamp(1, pool.len()) {
            match self.sample(prompt, interpretation, pool[(start + i) % pool.len()], key, j) {
                Ok(generated) => return Ok(generated),
                Err(why) => reasons.push(why),
            }
        }
        Err(reasons)
    }

    /// The regions a prompt may be decoded on, in a seeded order; empty when none fits. Only
    /// regions that offer what the striker's manoeuvre needs and whose road (intersection ahead
    /// or open road) is z's are ranked.
    pub fn retrieve(
        &self,
        prompt: &Prompt,
        interpretation: &Interpretation,
        retrieval: Retrieval,
        wanted: usize,
        key: u64,
    ) -> Vec<&RegionRow> {
        let requirement = match manoeuvre_of(interpretation) {
            Some(Ok((manoeuvre, _))) => manoeuvre.requirement(),
            // No striker, or none can realise it: the decoder says why on any region.
            _ => Requirement::EgoLane,
        };
        let at_intersection = interpretation.z.map.has_intersection();
        let needs = lane_needs(interpretation);
        let mut order: Vec<usize> = (0..self.regions.len())
            .filter(|&i| {
                self.affordances[i].meets_all(requirement, needs)
                    && self.map_vectors[i].has_intersection() == at_intersection
            })
            .collect();
        // Shuffle first (seeded) so that ties in the ranking are broken fairly and reproducibly.
        order.sort_by_key(|&i| splitmix(key, i as u64));
        match retrieval {
            Retrieval::IntersectionFlag => order
                .into_iter()
                .map(|i| &self.regions[i])
                .filter(|r| r.has_intersection == prompt.intersection)
                .collect(),
            Retrieval::MapVector => {
                let library: Vec<(&RegionRow, MapVector)> =
                    order.iter().map(|&i| (&self.regions[i], self.map_vectors[i])).collect();
                let ranked = rank_regions(&interpretation.z.map, &library);
                let cutoff = ranked.get(wanted.saturating_sub(1)).map(|(_, d)| *d).unwrap_or(i32::MAX);
                ranked.into_iter().take_while(|(_, d)| *d <= cutoff).map(|(r, _)| r).collect()
            }
        }
    }

    /// Decodes and measures sample `j` of a prompt on a region, or says why it cannot.
    pub fn sample(
        &self,
        prompt: &Prompt,
        interpretation: &Interpretation,
        region: &RegionRow,
        key: u64,
        j: usize,
    ) -> Result<Generated, String> {
        let no_lanes = || format!("region {}: its map {} has no lanes", region.region_id, region.map_id);
        let lanes = self.lanes_by_map.get(&region.map_id).ok_or_else(no_lanes)?;
        let index = self.index_by_map.get(&region.map_id).ok_or_else(no_lanes)?;
        let seed = splitmix(key, 1000 + j as u64);
        let scenario = self
            .decoder
            .as_scene_decoder()
            .decode(interpretation, region, lanes, seed)
            .map_err(|e| format!("region {}: {e}", region.region_id))?;
        let frame = Pose2::new(region.center_x, region.center_y, region.center_heading);
        let measures = measure(&scenario, &interpretation.z, &frame, index);
        let explanation = interpretation.explanation.join("\n");
        let scene = to_scene(&scenario, &frame, "", &region.map_id);
        let mut candidate = CandidateRow {
            scenario_id: String::new(),
            region_id: region.region_id.clone(),
            map_id: region.map_id.clone(),
            prompt_set: prompt.set.name().to_string(),
            prompt_id: prompt.prompt_id.clone(),
            prompt_text: prompt.text.clone(),
            sample_index: j as u32,
            seed,
            z_text: print_lctgen(&interpretation.summary, &explanation, &interpretation.z),
            striker_index: scenario.striker.map(|s| s as i32),
            intended_side: scenario.intended_side.map(|s| s.name().to_string()),
            impact_time_s: scenario.impact_time_s,
            dt_s: scene.dt_s,
            num_steps: scene.num_steps,
            tracks: scene.tracks,
        };
        candidate.scenario_id = scenario_id(&candidate);
        Ok(Generated { candidate, measures, direction: prompt.direction })
    }
}

pub fn measure_rows(scenario_id: &str, measures: &[AgentMeasures]) -> Vec<Step1MeasureRow> {
    measures
        .iter()
        .map(|m| Step1MeasureRow {
            scenario_id: scenario_id.to_string(),
            agent_index: m.agent as u32,
            role: m.role.name().to_string(),
            max_lane_deviation_m: m.max_lane_deviation_m,
            max_heading_deviation_deg: m.max_heading_deviation_deg,
            max_heading_deviation_followed_deg: m.max_heading_deviation_followed_deg,
            first_collision_step: m.first_collision_step.map(|k| k as u32),
            impact_side: m.impact_side.map(|s| s.name().to_string()),
            contact_x_m: m.contact_point.map(|p| p[0]),
            contact_y_m: m.contact_point.map(|p| p[1]),
            z_row: m.z_row.map(|r| r as u32),
            z_mismatches: m.z_mismatches.iter().map(|f| f.name().to_string()).collect(),
        })
        .collect()
}

pub fn verdict_row(scenario_id: &str, measures: &[AgentMeasures], thresholds: &Thresholds) -> Step1VerdictRow {
    let v = verdict(measures, thresholds);
    Step1VerdictRow {
        scenario_id: scenario_id.to_string(),
        lane_deviation_threshold_m: thresholds.lane_deviation_m,
        heading_deviation_threshold_deg: thresholds.heading_deviation_deg,
        involvement: thresholds.involvement.name().to_string(),
        alignment: thresholds.alignment.name().to_string(),
        z_consistency: thresholds.z_consistency.name().to_string(),
        passed: v.passed,
        reasons: v.reasons,
    }
}

/// The stored measures back as the operator's type (the role, sector and field names are
/// ours; a name this build does not know is dropped).
pub fn agent_measures(rows: &[Step1MeasureRow]) -> Vec<AgentMeasures> {
    rows.iter()
        .map(|r| AgentMeasures {
            agent: r.agent_index as usize,
            role: Role::from_name(&r.role),
            max_lane_deviation_m: r.max_lane_deviation_m,
            max_heading_deviation_deg: r.max_heading_deviation_deg,
            max_heading_deviation_followed_deg: r.max_heading_deviation_followed_deg,
            first_collision_step: r.first_collision_step.map(|k| k as usize),
            impact_side: r.impact_side.as_deref().and_then(ImpactSide::from_name),
            contact_point: r.contact_x_m.zip(r.contact_y_m).map(|(x, y)| [x, y]),
            z_row: r.z_row.map(|k| k as usize),
            z_mismatches: r.z_mismatches.iter().filter_map(|f| ZField::from_name(f)).collect(),
        })
        .collect()
}
