//! Writing a rescore's version: the affected tables under the part names a fresh `run` with
//! the same settings writes, the superseded parts moved to `versions/v<N>/`, a `changes` part.

use std::collections::{BTreeMap, BTreeSet};

use anyhow::Result;
use schemas::manifest::TableSummary;
use schemas::store::IfPresent;
use schemas::{ChangeRow, DatasetRow, ErrorRow, PdmScoreRow, Step1VerdictRow, Step2VerdictRow, Table, VocabularyRow};
use serde_json::json;

use super::Session;
use super::views::{Views, delta_since, state};
use crate::pipeline::dataflow::{Member, split_datasets};
use crate::pipeline::keys::{
    bucket_of, bucket_partition, candidate_bucket, content_key, generation_key, score_context, score_key,
    shard_partition, step1_verdict_key, step2_verdict_key,
};
use crate::pipeline::spec::JobSpec;
use crate::pipeline::step2::{rederive, verdict};
use crate::provenance::Run;

/// The tables a rescore rewrites.
const VERSIONED: [&str; 5] = ["step1_verdicts", "pdm_scores", "step2_verdicts", "datasets", "errors"];

/// New parts of one version, by table: (relative key, rows, bytes).
#[derive(Default)]
struct Parts {
    by_table: BTreeMap<&'static str, Vec<(String, u64)>>,
    written: usize,
}

impl Parts {
    fn put<T: Table>(
        &mut self,
        output: &schemas::Output,
        partition: Option<&str>,
        key: &str,
        rows: &[T],
    ) -> Result<()> {
        // Fault injection for the resumption test: stop as a crash would, after N new parts.
        if let Some(limit) = std::env::var("COLLISIONGEN_FAULT_AFTER_PARTS").ok().and_then(|v| v.parse().ok())
            && self.written >= limit
        {
            anyhow::bail!(
                "stopped by COLLISIONGEN_FAULT_AFTER_PARTS={limit} before writing {}",
                schemas::store::part_path(T::NAME, partition, key)
            );
        }
        let part = output.commit_part(partition, key, rows, IfPresent::Keep)?;
        if part.written {
            self.written += 1;
        }
        self.by_table.entry(T::NAME).or_default().push((part.path, part.rows));
        Ok(())
    }
}

pub fn shard_of(relative: &str) -> Option<u32> {
    relative.split('/').find_map(|p| p.strip_prefix("shard=")).and_then(|s| s.parse().ok())
}

/// The version number this rescore writes: one more than the output's last.
fn next_version(manifest: &schemas::Manifest) -> u32 {
    manifest.config.get("rescore").and_then(|r| r.get("version")).and_then(|v| v.as_u64()).unwrap_or(0) as u32 + 1
}

/// Writes the new version and returns how many parts it wrote.
pub fn version(
    session: &mut Session,
    views: &Views,
    spec: &JobSpec,
    cause: &[String],
    since: u64,
    simulated: u64,
) -> Result<usize> {
    let output = &session.output;
    let inputs = &session.manifest.inputs;
    let changes = views.changes.borrow();
    let store = views.store.borrow();
    let mut parts = Parts::default();
    let generation = generation_key(spec, inputs);

    // step1_verdicts: each shard's rows in the run's order, judged under the new filter.
    let step1: BTreeMap<String, (bool, Vec<String>)> = state(&changes.step1).into_iter().collect();
    let thresholds = spec.filter.thresholds();
    for (shard, ids) in &session.shards {
        let rows: Vec<Step1VerdictRow> = ids
            .iter()
            .map(|id| {
                let (passed, reasons) = step1.get(id).cloned().unwrap_or((false, Vec::new()));
                Step1VerdictRow {
                    scenario_id: id.clone(),
                    lane_deviation_threshold_m: thresholds.lane_deviation_m,
                    heading_deviation_threshold_deg: thresholds.heading_deviation_deg,
                    involvement: thresholds.involvement.name().to_string(),
                    alignment: thresholds.alignment.name().to_string(),
                    z_consistency: thresholds.z_consistency.name().to_string(),
                    passed,
                    reasons,
                }
            })
            .collect();
        let key = step1_verdict_key(&generation, *shard, spec);
        parts.put(output, Some(&shard_partition(*shard)), &key, &rows)?;
    }

    // pdm_scores and step2_verdicts: every survivor's bucket, its stored rows re-derived.
    let survivors: BTreeSet<&str> = step1
        .iter()
        .filter(|(_, (passed, _))| *passed)
        .map(|(id, _)| id.as_str())
        .chain(session.regular.iter().map(|s| s.sample_id.as_str()))
        .collect();
    let vocabulary_id =
        output.read_table::<VocabularyRow>()?.first().map(|v| v.vocabulary_id.clone()).unwrap_or_default();
    let context = score_context(spec, inputs, &vocabulary_id)?;
    let config = spec.scorer.config()?;
    let mut buckets: BTreeMap<u32, Vec<&str>> = BTreeMap::new();
    for id in &survivors {
        let bucket = match session.candidates.get(*id) {
            Some(candidate) => candidate_bucket(candidate, spec.output.parts),
            None => bucket_of(id, spec.output.parts),
        };
        buckets.entry(bucket).or_default().push(id);
    }
    for (bucket, ids) in buckets {
        let ids: Vec<&str> = ids.into_iter().filter(|id| store.contains_key(*id)).collect();
        let rows: Vec<PdmScoreRow> = ids
            .iter()
            .map(|id| {
                let mut row = store[*id].clone();
                rederive(&mut row, &config, spec.scorer.formula);
                row
            })
            .collect();
        let verdicts: Vec<Step2VerdictRow> =
            rows.iter().map(|r| verdict(r, spec.feasibility.rule, spec.feasibility.min_score)).collect();
        let key = score_key(&context, bucket, spec, &ids);
        let partition = bucket_partition(bucket);
        parts.put(output, Some(&partition), &key, &rows)?;
        parts.put(output, Some(&partition), &step2_verdict_key(&key, spec), &verdicts)?;
    }

    // datasets: the maintained membership, split as the run splits it.
    let members: Vec<Member> = state(&changes.members)
        .into_iter()
        .map(|(scenario_id, (dataset, origin))| Member { scenario_id, dataset, origin, kept: true })
        .collect();
    let mut datasets =
        split_datasets(&members, spec.seed, spec.split.collision_test_fraction, spec.split.regular_test_fraction);
    // Reviewers' rejections leave after the split, so that every other member keeps its split.
    let rejected = crate::review::decisions::rejected(output)?;
    let before = datasets.len();
    datasets.retain(|d| !rejected.contains(&d.scenario_id));
    if before > datasets.len() {
        let left_out = before - datasets.len();
        println!(
            "reviews: {left_out} rejected {} left out of datasets",
            if left_out == 1 { "member" } else { "members" }
        );
    }
    let old_datasets: BTreeMap<String, String> =
        output.read_table::<DatasetRow>()?.into_iter().map(|d| (d.scenario_id, d.split)).collect();
    parts.put(output, None, &content_key(&datasets), &datasets)?;

    // errors: everything but step-2 failures of scenarios that no longer survive.
    let mut errors: Vec<ErrorRow> = output
        .read_table::<ErrorRow>()?
        .into_iter()
        .filter(|e| e.stage != "step2")
        .chain(session.failed.iter().filter(|(id, _)| survivors.contains(id.as_str())).map(|(_, e)| e.clone()))
        .collect();
    errors.sort();
    errors.dedup();
    parts.put(output, None, &content_key(&errors), &errors)?;

    // Superseded parts move next to the new version.
    let version = next_version(&session.manifest);
    let archive = format!("versions/v{}", version - 1);
    let mut moved = 0;
    for table in VERSIONED {
        let keep: BTreeSet<&str> =
            parts.by_table.get(table).map(|p| p.iter().map(|(k, _)| k.as_str()).collect()).unwrap_or_default();
        for relative in output.list_parts(table)? {
            if !keep.contains(relative.as_str()) {
                output.put(&format!("{archive}/{relative}"), output.get(&relative)?)?;
                output.delete(&relative)?;
                moved += 1;
            }
        }
    }

    // changes: what entered or left, and why.
    let cause_text = cause.join("; ");
    let mut change_rows = Vec::new();
    let mut transitions = |table: &str, entries: Vec<(String, bool, isize)>, yes: &str, no: &str| {
        let mut by_id: BTreeMap<String, (Option<bool>, Option<bool>)> = BTreeMap::new();
        for (id, value, diff) in entries {
            let entry = by_id.entry(id).or_default();
            if diff < 0 { entry.0 = Some(value) } else { entry.1 = Some(value) }
        }
        for (id, (old, new)) in by_id {
            let name = |v: Option<bool>| v.map_or("absent", |v| if v { yes } else { no }).to_string();
            if old != new {
                change_rows.push(ChangeRow {
                    version,
                    scenario_id: id,
                    table: table.to_string(),
                    old_value: name(old),
                    new_value: name(new),
                    cause: cause_text.clone(),
                });
            }
        }
    };
    transitions(
        "step1_verdicts",
        delta_since(&changes.step1, since).into_iter().map(|((id, (passed, _)), d)| (id, passed, d)).collect(),
        "passed",
        "rejected",
    );
    transitions(
        "step2_verdicts",
        delta_since(&changes.step2, since).into_iter().map(|((id, s), d)| (id, s.kept, d)).collect(),
        "kept",
        "dropped",
    );
    let new_splits: BTreeMap<&str, &str> =
        datasets.iter().map(|d| (d.scenario_id.as_str(), d.split.as_str())).collect();
    let ids: BTreeSet<&str> = new_splits.keys().copied().chain(old_datasets.keys().map(String::as_str)).collect();
    for id in ids {
        let (old, new) =
            (old_datasets.get(id).map_or("absent", String::as_str), new_splits.get(id).copied().unwrap_or("absent"));
        if old != new {
            change_rows.push(ChangeRow {
                version,
                scenario_id: id.to_string(),
                table: "datasets".into(),
                old_value: old.into(),
                new_value: new.into(),
                cause: cause_text.clone(),
            });
        }
    }
    change_rows.sort();
    output.commit_part(None, &format!("v{version:04}"), &change_rows, IfPresent::Replace)?;

    // The manifest: the new settings, the link to the superseded version, reuse counts.
    let mut config = serde_json::to_value(spec)?;
    config["rescore"] = json!({
        "version": version,
        "superseded_parts": archive,
        "parts_moved": moved,
        "changed": cause,
        "scenarios_rejudged": step1.len(),
        "score_rows_rederived": store.len(),
        "scenarios_simulated": simulated,
        "changes": change_rows.len(),
    });
    let mut run = Run::extend(output, config)?;
    for (table, list) in &parts.by_table {
        run.record(
            table,
            TableSummary {
                rows: list.iter().map(|(_, r)| r).sum(),
                parts: list.iter().map(|(k, _)| k.clone()).collect(),
            },
        );
    }
    let change_parts = output.list_parts("changes")?;
    let previous = run.manifest.tables.get("changes").map_or(0, |t| t.rows);
    run.record("changes", TableSummary { rows: previous + change_rows.len() as u64, parts: change_parts });
    session.manifest = run.finish(output)?;
    println!("version {version}: {} changes; superseded parts in {}/{archive}", change_rows.len(), output.location());
    Ok(parts.written + 1)
}
