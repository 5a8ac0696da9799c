//! The timely dataflow of `collisiongen run`, top to bottom as the data moves:
//!
//! 1. region shards `s` with `s % peers == worker` enter on their worker;
//! 2. `step1_shard` decodes the shard's candidate slots, measures them, joins the thresholds,
//!    commits the shard's `candidates` / `step1_measures` / `step1_verdicts` parts and emits
//!    the survivors as [`Job`]s (regular samples enter beside them);
//! 3. jobs are exchanged by step-2 bucket, each bucket to the worker [`balance_buckets`] gives
//!    it once every worker's step 1 is done, so the expensive stage balances over workers
//!    whatever the regions' sizes and the buckets' contents;
//! 4. the `ScoreBuckets` operator ([`score_bucket`] per bucket) waits for step 1 to finish everywhere, then scores one bucket at a time
//!    (a committed bucket is read back, not scored again), commits `pdm_scores` and
//!    `step2_verdicts`, and emits each scenario's membership;
//! 5. memberships meet on worker 0, which splits D_C and D_R and commits `datasets`.
//!
//! Which worker handles a shard or bucket never changes a row: every part is a function of
//! the spec and its shard or bucket alone.

use std::collections::BTreeMap;
use std::rc::Rc;
use std::sync::{Arc, Mutex};
use std::time::Instant;

use anyhow::{Result, anyhow};
use schemas::{
    CandidateRow, DatasetRow, ErrorRow, PdmScoreRow, Step1MeasureRow, Step1VerdictRow, Step2VerdictRow, Table,
};
use schemas::{Location, Output};
use serde::{Deserialize, Serialize};
use timely::container::CapacityContainerBuilder;
use timely::dataflow::StreamVec;
use timely::dataflow::channels::pact::Pipeline;
use timely::dataflow::operators::vec::{Broadcast, Map, ToStream};
use timely::dataflow::operators::{Concat, Exchange, Operator, Probe};

use super::balance::{BucketLoad, assign, loads_of};
use super::keys::{
    bucket_of, bucket_partition, candidate_bucket, content_key, digest, ego_start, is_score_part_of, pool_key,
    score_key, shard_partition, step1_verdict_key, step2_verdict_key,
};
use super::ledger::{Counts, Ledger, Progress, commit};
use super::prepare::Prepared;
use super::step2::{Job, JobKind, Scorer, ScoringScene, decode_slot, rederive, verdict};
use crate::generation::{measure_rows, verdict_row};

/// A scored scenario's membership, on its way to the split.
#[derive(Debug, Clone, PartialEq, Eq, PartialOrd, Ord, Serialize, Deserialize)]
pub struct Member {
    pub scenario_id: String,
    pub dataset: String,
    pub origin: String,
    pub kept: bool,
}

/// Everything a worker's operators share.
struct WorkerContext {
    prepared: Arc<Prepared>,
    output: Output,
    ledger: Arc<Mutex<Ledger>>,
    progress: Arc<Progress>,
}

impl WorkerContext {
    fn fail(&self, message: String) {
        let mut ledger = self.ledger.lock().expect("ledger lock");
        ledger.fatal.get_or_insert(message);
    }

    fn failed(&self) -> bool {
        self.ledger.lock().expect("ledger lock").fatal.is_some()
    }
}

/// The worker (of `peers` in all) that runs step 1 on region shard `shard`.
pub fn step1_worker(shard: u32, peers: usize) -> usize {
    shard as usize % peers
}

/// Step 1 on one region shard; returns the survivors.
fn step1_shard(cx: &WorkerContext, shard: u32) -> Vec<Job> {
    let started = Instant::now();
    let prepared = &cx.prepared;
    let spec = &prepared.spec;
    let thresholds = spec.filter.thresholds();
    let (mut candidates, mut measures, mut verdicts, mut errors, mut survivors) =
        (Vec::new(), Vec::new(), Vec::new(), Vec::new(), Vec::new());
    let mut counts: BTreeMap<String, Counts> = BTreeMap::new();
    for (index, slot) in prepared.slots.iter().enumerate().filter(|(_, s)| s.shard == shard) {
        let entry = &prepared.prompts[slot.prompt as usize];
        let record = format!("{} sample {}", entry.prompt.prompt_id, slot.sample);
        Progress::add(&cx.progress.generated, 1);
        let generated = match decode_slot(prepared, index as u32) {
            Ok(generated) => generated,
            Err(why) => {
                errors.push(ErrorRow::new("generate", "prompts", record, why));
                counts.entry(entry.prompt.set.name().to_string()).or_default().unrealised += 1;
                continue;
            }
        };
        let id = generated.candidate.scenario_id.clone();
        let verdict = verdict_row(&id, &generated.measures, &thresholds);
        let count = counts.entry(generated.candidate.prompt_set.clone()).or_default();
        count.candidates += 1;
        if verdict.passed {
            count.passed_step1 += 1;
            Progress::add(&cx.progress.passed_step1, 1);
            survivors.push(Job {
                bucket: candidate_bucket(&generated.candidate, spec.output.parts),
                kind: JobKind::Collision { slot: index as u32 },
                start: ego_start(&generated.candidate),
            });
        }
        measures.extend(measure_rows(&id, &generated.measures));
        verdicts.push(verdict);
        candidates.push(generated.candidate);
    }
    let partition = shard_partition(shard);
    let key = pool_key(&prepared.generation_key, shard);
    let verdict_key = step1_verdict_key(&prepared.generation_key, shard, spec);
    let result = commit::<CandidateRow>(&cx.output, &cx.ledger, Some(&partition), &key, &candidates)
        .and_then(|_| commit::<Step1MeasureRow>(&cx.output, &cx.ledger, Some(&partition), &key, &measures))
        .and_then(|_| commit::<Step1VerdictRow>(&cx.output, &cx.ledger, Some(&partition), &verdict_key, &verdicts));
    if let Err(e) = result {
        cx.fail(e.to_string());
    }
    let mut ledger = cx.ledger.lock().expect("ledger lock");
    for (set, counted) in counts {
        ledger.counts("collision", &set).add(&counted);
    }
    ledger.errors.extend(errors);
    ledger.time("step 1", started, candidates.len() as u64);
    if spec.run.scores() { survivors } else { Vec::new() }
}

/// Score rows already committed in a bucket under the same score context (same inputs,
/// vocabulary and formula), by scenario id: an interrupted run, or one whose thresholds let
/// other scenarios through, scores only the scenarios that have none.
fn stored_scores(output: &Output, partition: &str, context: &str) -> BTreeMap<String, PdmScoreRow> {
    let prefix = format!("{}/{partition}", PdmScoreRow::NAME);
    let mut rows = BTreeMap::new();
    for part in output.list_parts(&prefix).unwrap_or_default() {
        if !is_score_part_of(&part, context) {
            continue;
        }
        // An unreadable part is scored again, not trusted.
        if let Ok(found) = output.read_part::<PdmScoreRow>(&part) {
            rows.extend(found.into_iter().map(|r| (r.scenario_id.clone(), r)));
        }
    }
    rows
}

/// Step 2 on one bucket: scores (or reads back) every job, commits the parts, returns members.
fn score_bucket(cx: &WorkerContext, scorer: &Scorer, bucket: u32, mut jobs: Vec<Job>) -> Vec<Member> {
    let started = Instant::now();
    let prepared = &cx.prepared;
    let spec = &prepared.spec;
    jobs.sort();
    let mut errors = Vec::new();
    let mut scenes = Vec::new();
    for job in &jobs {
        match scorer.scene(job) {
            Ok(scene) => scenes.push(scene),
            Err(error) => {
                Progress::add(&cx.progress.failed, 1);
                errors.push(error);
            }
        }
    }
    scenes.sort_by(|a, b| a.scenario_id.cmp(&b.scenario_id));
    let origins: BTreeMap<String, (String, String)> =
        scenes.iter().map(|s| (s.scenario_id.clone(), (s.dataset.to_string(), s.origin.clone()))).collect();
    let intents: BTreeMap<&str, &(String, bool)> =
        scenes.iter().filter_map(|s| Some((s.scenario_id.as_str(), s.intent.as_ref()?))).collect();
    let ids: Vec<&str> = scenes.iter().map(|s| s.scenario_id.as_str()).collect();
    let partition = bucket_partition(bucket);
    let context = &prepared.score_context;
    let key = score_key(context, bucket, spec, &ids);
    let config = spec.scorer.config().expect("validated");
    let mut stored = stored_scores(&cx.output, &partition, context);
    let (mut scored, mut reused, mut trajectories) = (0u64, 0u64, 0u64);
    let mut rows: Vec<Option<PdmScoreRow>> = scenes
        .iter()
        .map(|scene| {
            let mut row = stored.remove(&scene.scenario_id)?;
            Progress::add(&cx.progress.reused, 1);
            reused += 1;
            rederive(&mut row, &config, spec.scorer.formula);
            Some(row)
        })
        .collect();
    let unscored: Vec<usize> = (0..scenes.len()).filter(|&i| rows[i].is_none()).collect();
    let to_score: Vec<&ScoringScene> = unscored.iter().map(|&i| &scenes[i]).collect();
    let carried = scorer.score_each(&to_score, |k, row| {
        Progress::add(&cx.progress.scored, 1);
        Progress::add(&cx.progress.trajectories, row.vocabulary_size() as u64 + 1);
        scored += 1;
        trajectories += row.vocabulary_size() as u64 + 1;
        rows[unscored[k]] = Some(row);
    });
    let rows: Vec<PdmScoreRow> = rows.into_iter().map(|row| row.expect("every scene is scored or reused")).collect();
    let verdicts: Vec<Step2VerdictRow> =
        rows.iter().map(|r| verdict(r, spec.feasibility.rule, spec.feasibility.min_score)).collect();
    let result = commit::<PdmScoreRow>(&cx.output, &cx.ledger, Some(&partition), &key, &rows).and_then(|_| {
        commit::<Step2VerdictRow>(&cx.output, &cx.ledger, Some(&partition), &step2_verdict_key(&key, spec), &verdicts)
    });
    if let Err(e) = result {
        cx.fail(e.to_string());
    }
    let members: Vec<Member> = verdicts
        .iter()
        .map(|v| {
            let (dataset, origin) = origins[&v.scenario_id].clone();
            // A real logged scene has no collision to avoid: every scored one joins D_R.
            let kept = v.kept || dataset == "regular";
            Member { scenario_id: v.scenario_id.clone(), dataset, origin, kept }
        })
        .collect();
    let kept = members.iter().filter(|m| m.kept).count() as u64;
    Progress::add(&cx.progress.kept, kept);
    let mut ledger = cx.ledger.lock().expect("ledger lock");
    for member in &members {
        let c = ledger.counts(&member.dataset, &member.origin);
        c.scored += 1;
        c.kept += u64::from(member.kept);
        if let Some((intended, hit)) = intents.get(member.scenario_id.as_str()).filter(|_| member.kept) {
            let side = ledger.sides.entry(intended.clone()).or_default();
            side.kept += 1;
            side.hit_intended += u64::from(*hit);
        }
    }
    ledger.scored += scored;
    ledger.reused += reused;
    ledger.carried += carried;
    ledger.failed += errors.len() as u64;
    ledger.trajectories += trajectories;
    ledger.errors.extend(errors);
    ledger.time("step 2", started, rows.len() as u64);
    members
}

/// Sends each job to the worker of its bucket: every worker reports the loads of the buckets
/// it holds to every worker, and once all are in, each computes the same [`assign`]ment.
fn balance_buckets<'scope>(jobs: StreamVec<'scope, u64, Job>) -> StreamVec<'scope, u64, Job> {
    let peers = jobs.scope().peers();
    let loads = jobs
        .clone()
        .unary_frontier::<CapacityContainerBuilder<Vec<BucketLoad>>, _, _, _>(Pipeline, "BucketLoads", |cap, _| {
            let mut capability = Some(cap);
            let mut held: Vec<Job> = Vec::new();
            move |(input, frontier), output| {
                input.for_each_stamp(|_, data| {
                    for batch in data {
                        held.append(batch);
                    }
                });
                if frontier.is_empty()
                    && let Some(cap) = capability.take()
                {
                    output.session(&cap).give_iterator(loads_of(&held).into_iter());
                }
            }
        })
        .broadcast();
    jobs.binary_frontier::<_, CapacityContainerBuilder<Vec<(usize, Job)>>, _, _, _, _>(
        loads,
        Pipeline,
        Pipeline,
        "AssignBuckets",
        |cap, _| {
            let mut capability = Some(cap);
            let (mut held, mut reported): (Vec<Job>, Vec<BucketLoad>) = Default::default();
            move |(jobs, jobs_frontier), (loads, loads_frontier), output| {
                jobs.for_each_stamp(|_, data| {
                    for batch in data {
                        held.append(batch);
                    }
                });
                loads.for_each_stamp(|_, data| {
                    for batch in data {
                        reported.append(batch);
                    }
                });
                if jobs_frontier.is_empty()
                    && loads_frontier.is_empty()
                    && let Some(cap) = capability.take()
                {
                    let owners = assign(&reported, peers);
                    output.session(&cap).give_iterator(held.drain(..).map(|job| (owners[&job.bucket], job)));
                }
            }
        },
    )
    .exchange(|(worker, _): &(usize, Job)| *worker as u64)
    .map(|(_, job)| job)
}

/// D_C and D_R with their deterministic train / test split: members ordered by a seeded hash
/// of their id, the first ⌈fraction · n⌉ of each dataset to test.
pub fn split_datasets(members: &[Member], seed: u64, collision_test: f64, regular_test: f64) -> Vec<DatasetRow> {
    let seed = seed.to_string();
    let mut rows = Vec::new();
    for (dataset, fraction) in [("collision", collision_test), ("regular", regular_test)] {
        let mut kept: Vec<&Member> = members.iter().filter(|m| m.kept && m.dataset == dataset).collect();
        kept.sort_by_cached_key(|m| digest(&[&seed, &m.scenario_id]));
        let test = (fraction * kept.len() as f64).ceil() as usize;
        rows.extend(kept.iter().enumerate().map(|(i, m)| DatasetRow {
            scenario_id: m.scenario_id.clone(),
            dataset: dataset.to_string(),
            split: if i < test { "test" } else { "train" }.to_string(),
            origin: m.origin.clone(),
        }));
    }
    rows.sort_by(|a, b| (&a.dataset, &a.scenario_id).cmp(&(&b.dataset, &b.scenario_id)));
    rows
}

/// What leaves the scoring stage for worker 0: memberships, then each worker's ledger.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub enum Outcome {
    Member(Member),
    Report(Box<Ledger>),
}

/// Runs the dataflow on the topology's workers (this process's threads, connected to the other
/// processes when there are several). Returns the run's merged ledger on the process that
/// holds worker 0, `None` on the others.
pub fn execute(
    prepared: Arc<Prepared>,
    location: Location,
    topology: &cluster::Topology,
    progress: Arc<Progress>,
) -> Result<Option<Ledger>> {
    let config = topology.timely_config();
    let guards = timely::execute(config, move |worker| {
        let (index, peers) = (worker.index(), worker.peers());
        let ledger = Arc::new(Mutex::new(Ledger::default()));
        let merged: Rc<std::cell::RefCell<Option<Ledger>>> = Rc::default();
        let output = match Output::open(&location) {
            Ok(output) => output,
            Err(e) => {
                // The dataflow must still be built and run so that the peers finish.
                ledger.lock().expect("ledger lock").fatal.get_or_insert(e.to_string());
                Output::open(&Location::Local(std::env::temp_dir().join("collisiongen-unwritable")))
                    .expect("a temporary folder opens")
            }
        };
        let cx = Rc::new(WorkerContext { prepared: prepared.clone(), output, ledger, progress: progress.clone() });
        let parts = prepared.spec.output.parts;
        let shards: Vec<u32> = (0..parts).filter(|s| step1_worker(*s, peers) == index).collect();
        let regular: Vec<Job> = (0..prepared.regular.len())
            .filter(|i| i % peers == index && prepared.spec.run.scores())
            .map(|i| Job {
                bucket: bucket_of(&prepared.regular[i].sample_id, parts),
                kind: JobKind::Regular { sample: i as u32 },
                start: 0,
            })
            .collect();
        let probe = worker.dataflow::<u64, _, _>(|scope| {
            let step1 = cx.clone();
            let survivors = shards
                .to_stream(scope)
                .flat_map(move |shard| if step1.failed() { Vec::new() } else { step1_shard(&step1, shard) });
            let step2 = cx.clone();
            let split = cx.clone();
            let result = merged.clone();
            balance_buckets(survivors.concat(regular.to_stream(scope)))
                .unary_frontier::<CapacityContainerBuilder<Vec<Outcome>>, _, _, _>(
                    Pipeline,
                    "ScoreBuckets",
                    |cap, _| {
                        let mut capability = Some(cap);
                        let mut buckets: BTreeMap<u32, Vec<Job>> = BTreeMap::new();
                        move |(input, frontier), output| {
                            input.for_each_stamp(|_, data| {
                                for batch in data {
                                    for job in batch.drain(..) {
                                        Progress::add(&step2.progress.queued, 1);
                                        buckets.entry(job.bucket).or_default().push(job);
                                    }
                                }
                            });
                            if frontier.is_empty()
                                && let Some(cap) = capability.take()
                            {
                                // Every worker's step 1 is done: score bucket by bucket, so that
                                // only one bucket's tensors are in memory at a time.
                                let scorer = Scorer::new(
                                    &step2.prepared,
                                    step2.prepared.spec.scorer.config().expect("validated"),
                                );
                                let mut session = output.session(&cap);
                                for (bucket, jobs) in std::mem::take(&mut buckets) {
                                    if step2.failed() {
                                        break;
                                    }
                                    for member in score_bucket(&step2, &scorer, bucket, jobs) {
                                        session.give(Outcome::Member(member));
                                    }
                                }
                                let mut ledger = step2.ledger.lock().expect("ledger lock");
                                let busy = ledger.stages.get("step 2").map_or(0.0, |t| t.seconds);
                                ledger.step2_busy_s_by_worker.insert(index, busy);
                                let report = std::mem::take(&mut *ledger);
                                session.give(Outcome::Report(Box::new(report)));
                            }
                        }
                    },
                )
                .exchange(|_: &Outcome| 0)
                .unary_frontier::<CapacityContainerBuilder<Vec<()>>, _, _, _>(Pipeline, "SplitDatasets", |cap, _| {
                    let mut capability = Some(cap);
                    let mut members = Vec::new();
                    let mut ledger = Ledger::default();
                    move |(input, frontier), _output| {
                        input.for_each_stamp(|_, data| {
                            for batch in data {
                                for outcome in batch.drain(..) {
                                    match outcome {
                                        Outcome::Member(m) => members.push(m),
                                        Outcome::Report(r) => ledger.merge(*r),
                                    }
                                }
                            }
                        });
                        if frontier.is_empty() && capability.take().is_some() && index == 0 {
                            let spec = &split.prepared.spec;
                            let merged_ledger = Mutex::new(std::mem::take(&mut ledger));
                            if merged_ledger.lock().expect("ledger lock").fatal.is_none() && spec.run.scores() {
                                let mut rows = split_datasets(
                                    &members,
                                    spec.seed,
                                    spec.split.collision_test_fraction,
                                    spec.split.regular_test_fraction,
                                );
                                // A run resumed after a review keeps the reviewers' rejections out.
                                match crate::review::decisions::rejected(&split.output) {
                                    Ok(rejected) => rows.retain(|d| !rejected.contains(&d.scenario_id)),
                                    Err(e) => {
                                        merged_ledger.lock().expect("ledger lock").fatal.get_or_insert(e.to_string());
                                    }
                                }
                                if let Err(e) = commit::<DatasetRow>(
                                    &split.output,
                                    &merged_ledger,
                                    None,
                                    &content_key(&rows),
                                    &rows,
                                ) {
                                    merged_ledger.lock().expect("ledger lock").fatal.get_or_insert(e.to_string());
                                }
                            }
                            *result.borrow_mut() = Some(merged_ledger.into_inner().expect("ledger lock"));
                        }
                    }
                })
                .probe()
                .0
        });
        while !probe.done() {
            worker.step();
        }
        merged.borrow_mut().take()
    })
    .map_err(|e| anyhow!("starting the timely workers: {e}"))?;
    let mut leader = None;
    for result in guards.join() {
        if let Some(ledger) = result.map_err(|e| anyhow!("a worker stopped: {e}"))? {
            leader = Some(ledger);
        }
    }
    Ok(leader)
}
