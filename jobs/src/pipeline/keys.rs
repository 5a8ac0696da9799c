//! Part names: where each part of a run lives and the digest that names it. `run` and
//! `rescore` both write through these, so the same rows always land in the same part.

use super::prepare::digest;
use super::spec::JobSpec;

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

/// `step2_verdicts` of a bucket: its scores and the feasibility rule.
pub fn step2_verdict_key(score_key: &str, spec: &JobSpec) -> String {
    digest(&[score_key, &serde_json::to_string(&spec.feasibility).expect("serialisable")])
}

/// A table written whole (`datasets`, `errors`): named by its rows.
pub fn content_key<T: std::fmt::Debug>(rows: &[T]) -> String {
    digest(&[&format!("{rows:?}")])
}
