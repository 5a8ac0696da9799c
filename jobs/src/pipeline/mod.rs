//! `collisiongen run`: the whole job of a spec, on timely dataflow.
//!
//! * [`spec`]: the TOML job spec and its overrides;
//! * [`prepare`]: inputs ingested, regions cut, prompts interpreted, slots assigned;
//! * [`regular`]: the regular samples of D_R;
//! * [`step2`]: scoring scenes and the feasibility verdict;
//! * [`balance`]: which worker scores which step-2 bucket;
//! * [`dataflow`]: the timely dataflow that wires them;
//! * [`ledger`]: what workers report (parts, errors, counts, progress).

pub mod balance;
pub mod dataflow;
pub mod keys;
pub mod ledger;
pub mod prepare;
pub mod regular;
pub mod spec;
pub mod step2;

use std::collections::BTreeSet;
use std::sync::atomic::AtomicBool;
use std::sync::{Arc, Mutex};
use std::time::Instant;

use anyhow::{Result, bail};
use schemas::VocabularyRow;
use schemas::{
    CrosswalkRow, DrivableAreaRow, ErrorRow, GeneratorFitRow, LaneRow, MapRow, RegionRow, RegularSampleRow, SceneRow,
};
use schemas::{Location, Output};

use keys::digest;
use ledger::{Ledger, Progress, commit};
use prepare::Prepared;
use spec::JobSpec;

/// Tables a run owns: after it, each holds exactly the parts this run committed.
pub const RUN_TABLES: [&str; 18] = [
    "maps",
    "lanes",
    "drivable_areas",
    "crosswalks",
    "traffic_lights",
    "scenes",
    "regions",
    "generator_fit",
    "vocabulary",
    "regular_samples",
    "candidates",
    "step1_measures",
    "step1_verdicts",
    "pdm_scores",
    "step2_verdicts",
    "datasets",
    "errors",
    "changes",
];

/// What a finished run reports.
pub struct RunReport {
    pub ledger: Ledger,
    /// Scenarios simulated and scored in this run, and those whose committed scores were reused.
    pub scored: u64,
    pub reused: u64,
    pub trajectories: u64,
    pub prepare_s: f64,
    pub dataflow_s: f64,
    pub workers: usize,
}

/// Commits the tables every worker reads: the ingested inputs, regions, vocabulary, samples.
fn commit_inputs(output: &Output, ledger: &Mutex<Ledger>, prepared: &Prepared) -> Result<(), schemas::OutputError> {
    let key = &prepared.generation_key;
    let i = &prepared.ingested;
    commit::<MapRow>(output, ledger, None, key, &i.maps)?;
    commit::<LaneRow>(output, ledger, None, key, &i.lanes)?;
    commit::<DrivableAreaRow>(output, ledger, None, key, &i.drivable_areas)?;
    commit::<CrosswalkRow>(output, ledger, None, key, &i.crosswalks)?;
    commit::<schemas::TrafficLightRow>(output, ledger, None, key, &i.traffic_lights)?;
    commit::<SceneRow>(output, ledger, None, key, &i.scenes)?;
    commit::<RegionRow>(output, ledger, None, key, &prepared.world.regions)?;
    let fit = prepared.world.decoder_fit_rows();
    if !fit.is_empty() {
        commit::<GeneratorFitRow>(output, ledger, None, key, &fit)?;
    }
    commit::<VocabularyRow>(output, ledger, None, &prepared.vocabulary_id, &prepared.vocabulary_rows)?;
    let regular = digest(&[key, &serde_json::to_string(&prepared.spec.regular).expect("serialisable")]);
    commit::<RegularSampleRow>(output, ledger, None, &regular, &prepared.regular)?;
    Ok(())
}

/// Deletes the parts of the run's tables that this run did not commit (left by a run with
/// other settings), so that every table holds this run's rows only.
fn sweep(output: &Output, ledger: &Ledger) -> Result<usize> {
    let mut removed = 0;
    for table in RUN_TABLES {
        let keep: BTreeSet<&String> = ledger.tables.get(table).map(|t| t.parts.iter().collect()).unwrap_or_default();
        for part in output.list_parts(table)? {
            if !keep.contains(&part) {
                output.delete(&part)?;
                removed += 1;
            }
        }
    }
    Ok(removed)
}

/// Runs a spec into its output location on a topology (one process's workers, or one process
/// of several). The process holding worker 0 commits the inputs, the errors and the manifest and
/// returns the report; the others return `None` once their share is done.
pub fn run(spec: JobSpec, topology: &cluster::Topology) -> Result<Option<RunReport>> {
    let started = Instant::now();
    let mut run = crate::provenance::Run::start(serde_json::to_value(&spec).expect("serialisable"));
    let shown = progress::Progress::new("collisiongen run", Some((topology.process, topology.processes)));
    shown.stage("preparing inputs (ingest, regions, prompts, vocabulary)", 0, "");
    let location = Location::parse(&spec.output.location)?;
    let output = Output::open(&location)?;
    let prepared = Arc::new(Prepared::new(spec)?);
    shown.finish();
    run.manifest.inputs = prepared.inputs.clone();
    let inputs_ledger = Mutex::new(Ledger::default());
    if topology.is_leader() {
        commit_inputs(&output, &inputs_ledger, &prepared)?;
    }
    let prepare_s = started.elapsed().as_secs_f64();

    let progress = Arc::new(Progress::default());
    // This process counts the slots of its own workers' shards (timely numbers a process's
    // workers consecutively).
    let peers = topology.peers();
    let own_slots =
        prepared.slots.iter().filter(|s| dataflow::step1_worker(s.shard, peers) / topology.workers == topology.process);
    Progress::add(&progress.slots, own_slots.count() as u64);
    let finished = Arc::new(AtomicBool::new(false));
    let display = {
        let (progress, finished) = (progress.clone(), finished.clone());
        std::thread::spawn(move || ledger::display(&progress, &shown, &finished))
    };
    let dataflow_started = Instant::now();
    let result = dataflow::execute(prepared.clone(), location, topology, progress.clone());
    finished.store(true, std::sync::atomic::Ordering::Relaxed);
    let _ = display.join();
    let Some(merged) = result? else { return Ok(None) };
    let dataflow_s = dataflow_started.elapsed().as_secs_f64();

    let mut ledger = inputs_ledger.into_inner().expect("ledger lock");
    ledger.merge(merged);
    if let Some(fatal) = &ledger.fatal {
        bail!("the run stopped: {fatal}; committed parts are kept, re-run the same spec to finish");
    }
    let mut errors: Vec<ErrorRow> = prepared.errors.iter().cloned().chain(ledger.errors.drain(..)).collect();
    errors.sort();
    let ledger = Mutex::new(ledger);
    commit::<ErrorRow>(&output, &ledger, None, &keys::content_key(&errors), &errors)?;
    let mut ledger = ledger.into_inner().expect("ledger lock");
    ledger.errors = errors;
    let removed = sweep(&output, &ledger)?;
    for (table, summary) in &ledger.tables {
        run.record(table, summary.clone());
    }
    if let serde_json::Value::Object(config) = &mut run.manifest.config {
        config.insert(
            "run".into(),
            serde_json::json!({
                "workers": topology.workers, "processes": topology.processes,
                "parts_written": ledger.parts_written, "parts_reused": ledger.parts_reused,
                "parts_removed": removed, "prepare_s": prepare_s, "dataflow_s": dataflow_s,
                "decoder_fit": prepared.fit_source,
                "scenarios_scored": ledger.scored,
                "scenarios_reused": ledger.reused,
                "scenarios_carried": ledger.carried,
                "trajectories_simulated": ledger.trajectories,
                "step2_busy_s_by_worker": ledger.step2_busy_s_by_worker.values().collect::<Vec<_>>(),
                "busy_s": ledger.stages.iter().map(|(stage, t)| (stage.clone(), serde_json::json!(t.seconds))).collect::<serde_json::Map<_, _>>(),
            }),
        );
    }
    let (scored, reused, trajectories) = (ledger.scored, ledger.reused, ledger.trajectories);
    run.finish(&output)?;
    Ok(Some(RunReport { ledger, scored, reused, trajectories, prepare_s, dataflow_s, workers: topology.peers() }))
}
