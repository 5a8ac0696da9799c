//! Part names: the digests that name a run's parts, and where each part lives. `run` and
//! `rescore` both write through these, so the same rows always land in the same part.
//!
//! Paths are formatted by [`schemas::store::part_path`] alone (through
//! [`schemas::Output::commit_part`]); this module chooses the partition and the key.

use anyhow::Result;
use schemas::CandidateRow;
use schemas::manifest::InputDigest;
use schemas::store::part_key;

use super::spec::JobSpec;

/// The first 16 hex digits of BLAKE3 over the given strings.
pub fn digest(parts: &[&str]) -> String {
    let mut hasher = blake3::Hasher::new();
    for part in parts {
        hasher.update(part.as_bytes());
        hasher.update(&[0]);
    }
    hasher.finalize().to_hex()[..16].to_string()
}

fn inputs_digest(inputs: &[InputDigest]) -> String {
    inputs.iter().map(|d| d.blake3.as_str()).collect::<Vec<_>>().join(",")
}

/// Digest of everything the candidate pool depends on: inputs, seed, prompts, generator.
pub fn generation_key(spec: &JobSpec, inputs: &[InputDigest]) -> String {
    let generation = serde_json::json!({
        "seed": spec.seed, "prompts": spec.prompts, "generator": spec.generator,
        "schema": schemas::SCHEMA_VERSION, "version": env!("CARGO_PKG_VERSION"),
        // Bumped whenever the decoder draws differently, so old parts are not reused.
        "decoder": "lane-mixtures-motion-modes-3",
    })
    .to_string();
    // A learned run's pool depends on the checkpoint's weights, not on its path.
    let generation = match &spec.generator.checkpoint {
        Some(dir) => {
            let weights = std::fs::read(dir.join("model.bpk")).map(|b| blake3::hash(&b).to_hex().to_string());
            format!("{generation} learned-1 {}", weights.unwrap_or_else(|e| format!("unreadable: {e}")))
        }
        None => generation,
    };
    digest(&[&inputs_digest(inputs), &generation])
}

/// Digest of what a scenario's sub-scores depend on besides the scenario itself: the inputs
/// (maps), the vocabulary, the simulation side of the scorer (not its weights) and the
/// arithmetic of its elementary functions (`pdm::trig::VERSION`: rows scored before the
/// scorer took msun's functions are a few ulps apart, so they are scored again, not reused).
/// Score rows under the same context are reused by scenario id, their totals re-derived.
pub fn score_context(spec: &JobSpec, inputs: &[InputDigest], vocabulary_id: &str) -> Result<String> {
    Ok(digest(&[
        &inputs_digest(inputs),
        vocabulary_id,
        &spec.scorer.simulation_key()?,
        schemas::SCHEMA_VERSION,
        pdm::trig::VERSION,
    ]))
}

/// A well-spread shard or bucket number of a hex id (timely routes by `key % peers`).
pub fn bucket_of(id: &str, buckets: u32) -> u32 {
    (spread(id) % buckets as u64) as u32
}

fn spread(id: &str) -> u64 {
    let hash = blake3::hash(id.as_bytes());
    u64::from_le_bytes(hash.as_bytes()[..8].try_into().expect("8 bytes"))
}

/// The start of a collision candidate's ego, as a number: its region and the bits of the ego's
/// first x, y, heading and velocity. Candidates with the same start share their ego part in
/// step 2 (`pdm::carry`).
pub fn ego_start(candidate: &CandidateRow) -> u64 {
    let start = candidate.tracks.first().map_or([None; 5], |ego| {
        [&ego.x, &ego.y, &ego.heading, &ego.vx, &ego.vy].map(|values| values.first().map(|v| v.to_bits()))
    });
    spread(&format!("{} {start:?}", candidate.region_id))
}

/// The step-2 bucket of a collision candidate: that of its [`ego_start`], so that candidates
/// sharing an ego are scored in one bucket, one after another, each after the first on the
/// ego part of the one before (`pdm::carry`). A regular sample's bucket is its id's
/// ([`bucket_of`]).
pub fn candidate_bucket(candidate: &CandidateRow, buckets: u32) -> u32 {
    (ego_start(candidate) % buckets as u64) as u32
}

pub fn shard_partition(shard: u32) -> String {
    format!("shard={shard:04}")
}

pub fn bucket_partition(bucket: u32) -> String {
    format!("bucket={bucket:04}")
}

/// `candidates` and `step1_measures` of a shard: a function of the pool alone.
pub fn pool_key(generation_key: &str, shard: u32) -> String {
    digest(&[generation_key, &shard_partition(shard)])
}

/// `step1_verdicts` of a shard: the pool and the filter.
pub fn step1_verdict_key(generation_key: &str, shard: u32, spec: &JobSpec) -> String {
    let filter = serde_json::to_string(&spec.filter).expect("serialisable");
    digest(&[&pool_key(generation_key, shard), &filter])
}

/// `pdm_scores` of a bucket: the simulation context (a prefix, so that rows can be found for
/// reuse), the aggregation and the scenarios it holds.
pub fn score_key(score_context: &str, bucket: u32, spec: &JobSpec, ids: &[&str]) -> String {
    let formula = spec.scorer.formula_key().expect("validated spec");
    format!("{score_context}-{}", digest(&[&bucket_partition(bucket), &formula, &ids.join(",")]))
}

/// Whether a `pdm_scores` part path was written under a score context ([`score_key`]).
pub fn is_score_part_of(path: &str, score_context: &str) -> bool {
    part_key(path).is_some_and(|key| key.strip_prefix(score_context).is_some_and(|rest| rest.starts_with('-')))
}

/// `step2_verdicts` of a bucket: its scores and the feasibility rule.
pub fn step2_verdict_key(score_key: &str, spec: &JobSpec) -> String {
    digest(&[score_key, &serde_json::to_string(&spec.feasibility).expect("serialisable")])
}

/// A table written whole (`datasets`, `errors`, a cache's answers): named by its rows.
pub fn content_key<T: std::fmt::Debug>(rows: &[T]) -> String {
    digest(&[&format!("{rows:?}")])
}
