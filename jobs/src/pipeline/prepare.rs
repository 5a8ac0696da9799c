//! Everything a run reads before its dataflow starts, shared read-only by every worker.
//!
//! The inputs are ingested and cut into regions in memory (well under a second for `data/`);
//! each candidate slot is assigned its prompt, sample and region here, so that which worker
//! decodes a slot never changes what it decodes.

use std::collections::BTreeMap;

use anyhow::{Context, Result, bail};
use operators::interpret::Interpretation;
use operators::prompts::{Prompt, library};
use operators::regions::{RegionParams, enumerate_map_regions};
use pdm::scene::Proposal;
use rayon::prelude::*;
use schemas::manifest::InputDigest;
use schemas::{DrivableAreaRow, ErrorRow, RegionRow, SceneRow, VocabularyRow};

use super::keys::{bucket_of, generation_key, score_context};
use super::regular::regular_samples;
use super::spec::{InterpreterKind, JobSpec};
use crate::fit_cache::{FitCache, FitSource};
use crate::generation::World;
use crate::provenance::{digest_files, files_under};

/// One prompt of the run with its interpretation (none when the interpreter refused it).
pub struct PromptEntry {
    pub prompt: Prompt,
    pub interpretation: Option<Interpretation>,
    /// [`World::prompt_key`]: every draw for the prompt derives from it.
    pub key: u64,
    /// The regions retrieval gave it, in its seeded order (indices into the world's regions).
    pub regions: Vec<u32>,
}

/// One candidate slot: sample `sample` of prompt `prompt`.
#[derive(Debug, Clone, Copy)]
pub struct Slot {
    pub prompt: u32,
    pub sample: u32,
    /// The region shard (step-1 part) the slot belongs to: that of the region the slot is
    /// decoded on first (it may be decoded on the next regions of its prompt's pool).
    pub shard: u32,
}

pub struct Prepared {
    pub spec: JobSpec,
    pub world: World,
    pub ingested: operators::ingest::Ingested,
    pub drivable_areas_by_map: BTreeMap<String, Vec<DrivableAreaRow>>,
    pub traffic_lights_by_map: BTreeMap<String, Vec<schemas::TrafficLightRow>>,
    pub prompts: Vec<PromptEntry>,
    pub slots: Vec<Slot>,
    pub regular: Vec<schemas::RegularSampleRow>,
    /// The vocabulary's proposals, prepared for scoring scene after scene.
    pub vocabulary: pdm::vocab::Vocabulary,
    pub vocabulary_rows: Vec<VocabularyRow>,
    pub vocabulary_id: String,
    pub inputs: Vec<InputDigest>,
    /// Whether the decoder was fitted here or read from the fit cache ([`crate::fit_cache`]).
    pub fit_source: FitSource,
    /// Problems found while preparing (regions, interpretation, regular samples).
    pub errors: Vec<ErrorRow>,
    /// Digest of everything the candidate pool depends on: inputs, seed, prompts, generator.
    pub generation_key: String,
    /// Digest of what a scenario's sub-scores depend on besides the scenario itself: the inputs
    /// (maps), the vocabulary and the simulation side of the scorer (not its weights). Score
    /// rows under the same context are reused by scenario id, their totals re-derived.
    pub score_context: String,
}

fn load_vocabulary(spec: &JobSpec) -> Result<(pdm::vocab::Vocabulary, Vec<VocabularyRow>, String)> {
    let path = &spec.vocabulary.path;
    let all = pdm::vocab::from_npy(path).with_context(|| format!("vocabulary.path = {}", path.display()))?;
    let n = all.len();
    let k = if spec.vocabulary.subset == 0 { n } else { spec.vocabulary.subset };
    if k > n || n == 0 {
        bail!("vocabulary.subset = {k}, but {} holds {n} trajectories", path.display());
    }
    let indices: Vec<usize> = (0..k).map(|i| i * n / k).collect();
    let proposals: Vec<Proposal> = indices.iter().map(|&i| all[i]).collect();
    let mut hasher = blake3::Hasher::new();
    for proposal in &proposals {
        for pose in proposal {
            for value in pose {
                hasher.update(&value.to_le_bytes());
            }
        }
    }
    let vocabulary_id = hasher.finalize().to_hex()[..16].to_string();
    let rows = indices
        .iter()
        .enumerate()
        .map(|(entry, &source)| VocabularyRow {
            vocabulary_id: vocabulary_id.clone(),
            entry: entry as u32,
            source_index: source as u32,
            poses_xyh: all[source].to_vec(),
        })
        .collect();
    Ok((pdm::vocab::Vocabulary::new(proposals), rows, vocabulary_id))
}

fn ingest(spec: &JobSpec) -> Result<(operators::ingest::Ingested, Vec<InputDigest>)> {
    let data = &spec.inputs.data;
    if !data.is_dir() {
        bail!("inputs.data = {}: not a folder of maps and logs (the layout of data/)", data.display());
    }
    let files = files_under(data)?;
    let inputs = digest_files(data, &files)?;
    let ingested = operators::ingest::discover::ingest_files(data, &files, &Default::default())
        .with_context(|| format!("ingesting {}", data.display()))?;
    Ok((ingested, inputs))
}

fn cut_regions(spec: &JobSpec, ingested: &operators::ingest::Ingested) -> Vec<RegionRow> {
    let params = RegionParams {
        half_size_m: spec.generator.region_half_size_m,
        max_vectors: spec.generator.max_vectors,
        ..Default::default()
    };
    let by_map = schemas::lanes_by_map(ingested.lanes.clone());
    let per_map: Vec<Vec<RegionRow>> =
        by_map.par_iter().map(|(map_id, lanes)| enumerate_map_regions(map_id, lanes, &params)).collect();
    per_map.into_iter().flatten().collect()
}

/// Times the stages of preparing, for `COLLISIONGEN_LOG=info`.
struct Stage(std::time::Instant);

impl Stage {
    fn start() -> Self {
        Self(std::time::Instant::now())
    }

    fn done(&mut self, what: &str) {
        tracing::info!("prepare: {what} in {:.2} s", self.0.elapsed().as_secs_f64());
        self.0 = std::time::Instant::now();
    }
}

impl Prepared {
    pub fn new(spec: JobSpec) -> Result<Self> {
        let mut stage = Stage::start();
        let (ingested, inputs) = ingest(&spec)?;
        stage.done("inputs ingested");
        let mut errors = ingested.errors.clone();
        let regions = cut_regions(&spec, &ingested);
        if regions.is_empty() {
            bail!("{}: no map with a vehicle lane to cut regions from", spec.inputs.data.display());
        }
        stage.done("regions cut");
        let fit_cache = FitCache::for_inputs(&inputs);
        let (mut world, fit_source) =
            World::with_fit_cache(regions, &ingested.scenes, ingested.lanes.clone(), fit_cache.as_ref());
        if let Some(checkpoint) = &spec.generator.checkpoint {
            world = world.with_learned_decoder(checkpoint)?;
        }
        match (fit_source, &fit_cache) {
            (FitSource::Cache, Some(cache)) => stage.done(&format!(
                "decoder's fit read from {} (an earlier run's on these logs), region affordances found",
                cache.describe()
            )),
            _ => stage.done("decoder fitted, region affordances found"),
        }
        let mut drivable_areas_by_map: BTreeMap<String, Vec<DrivableAreaRow>> = BTreeMap::new();
        for area in &ingested.drivable_areas {
            drivable_areas_by_map.entry(area.map_id.clone()).or_default().push(area.clone());
        }
        let mut traffic_lights_by_map: BTreeMap<String, Vec<schemas::TrafficLightRow>> = BTreeMap::new();
        for light in &ingested.traffic_lights {
            traffic_lights_by_map.entry(light.map_id.clone()).or_default().push(light.clone());
        }

        // Prompts of every set, interpreted once.
        let sets = spec.prompts.sets.clone();
        let interpreter: Box<dyn operators::interpret::Interpreter> = match spec.prompts.interpreter {
            InterpreterKind::Llm => Box::new(crate::llm::LlmInterpreter::from_env()?),
            InterpreterKind::Rules => Box::new(operators::interpret::rules::Rules),
        };
        let mut prompts = Vec::new();
        for set in &sets {
            for prompt in library(*set, spec.prompts.per_set, spec.seed) {
                let interpretation = match interpreter.interpret(&prompt.text) {
                    Ok(i) => Some(i),
                    Err(e) => {
                        errors.push(ErrorRow::new("interpret", "prompts", &prompt.prompt_id, e.to_string()));
                        None
                    }
                };
                let key = World::prompt_key(spec.seed, &prompt);
                prompts.push(PromptEntry { prompt, interpretation, key, regions: Vec::new() });
            }
        }

        stage.done("prompts interpreted and regions retrieved");
        // Slots: the pool split evenly over the sets, the remainder to the first sets.
        let region_index: BTreeMap<&str, u32> =
            world.regions.iter().enumerate().map(|(i, r)| (r.region_id.as_str(), i as u32)).collect();
        let retrieved: Vec<Vec<u32>> = prompts
            .par_iter()
            .map(|entry| match &entry.interpretation {
                Some(interpretation) => world
                    .retrieve(
                        &entry.prompt,
                        interpretation,
                        spec.generator.retrieval,
                        spec.generator.regions_per_prompt,
                        entry.key,
                    )
                    .into_iter()
                    .map(|r| region_index[r.region_id.as_str()])
                    .collect(),
                None => Vec::new(),
            })
            .collect();
        for (entry, regions) in prompts.iter_mut().zip(retrieved) {
            entry.regions = regions;
        }
        let parts = spec.output.parts;
        let mut slots = Vec::with_capacity(spec.generator.candidates);
        let mut first_prompt = 0usize;
        for (s, set) in sets.iter().enumerate() {
            let in_set = prompts[first_prompt..].iter().take_while(|p| p.prompt.set == *set).count();
            let share =
                spec.generator.candidates / sets.len() + usize::from(s < spec.generator.candidates % sets.len());
            for i in 0..share {
                let prompt = first_prompt + i % in_set.max(1);
                let sample = i / in_set.max(1);
                let entry = &prompts[prompt];
                let pool: Vec<&RegionRow> = entry.regions.iter().map(|&r| &world.regions[r as usize]).collect();
                let shard = World::pick(&pool, entry.key, sample).map_or(0, |r| bucket_of(&r.region_id, parts));
                slots.push(Slot { prompt: prompt as u32, sample: sample as u32, shard });
            }
            first_prompt += in_set;
        }

        stage.done("slots assigned");
        let (vocabulary, vocabulary_rows, vocabulary_id) = load_vocabulary(&spec)?;
        stage.done("vocabulary loaded");
        let mut regular = Vec::new();
        if spec.regular.enabled {
            let (samples, problems) = regular_samples(&ingested.scenes, &spec);
            regular = samples;
            errors.extend(problems);
        }
        stage.done("regular samples cut");
        let generation_key = generation_key(&spec, &inputs);
        let score_context = score_context(&spec, &inputs, &vocabulary_id)?;
        errors.sort();
        Ok(Self {
            spec,
            world,
            ingested,
            drivable_areas_by_map,
            traffic_lights_by_map,
            prompts,
            slots,
            regular,
            vocabulary,
            vocabulary_rows,
            vocabulary_id,
            inputs,
            fit_source,
            errors,
            generation_key,
            score_context,
        })
    }

    pub fn scenes(&self) -> &[SceneRow] {
        &self.ingested.scenes
    }
}
