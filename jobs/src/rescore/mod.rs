//! `collisiongen rescore`: change thresholds or the score formula of a finished run and redo
//! only what the change touches.
//!
//! The stored step-1 measures and step-2 score rows of the output feed the differential
//! dataflow of [`views`]; the run's settings enter at time 0 and each change at a later time,
//! so every view's output at that time is exactly what the change did. Scenarios that newly
//! pass step 1 are simulated only when no score row with their key is stored (in the tables or
//! in an earlier version); everything else is re-derived from stored numbers.
//!
//! The new version replaces the affected tables in place, under the part names a fresh `run`
//! with the same settings would write, and the parts it supersedes move to `versions/v<N>/`
//! (the manifest's `config.rescore` links them); the `changes` table says what moved and why.

pub mod views;
mod write;

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::time::Instant;

use anyhow::{Context, Result, bail};
use clap::Args;
use schemas::{CandidateRow, PdmScoreRow, RegularSampleRow, Step1MeasureRow, Table, VocabularyRow};

use crate::pipeline::keys::{is_score_part_of, score_context};
use crate::pipeline::prepare::Prepared;
use crate::pipeline::spec::JobSpec;
use crate::pipeline::step2::{Job, JobKind, Scorer};
use crate::summary::TextTable;
use views::{Measure, Views, delta_since};

/// Re-derive a run's verdicts, scores and datasets under new thresholds or a new score formula.
///
/// OUT is the output of `collisiongen run`. Keys are the job spec's TOML paths; rescoring
/// accepts the step-1 filter (filter.lane_deviation_m = D_thres, filter.heading_deviation_deg =
/// Θ_thres, filter.involvement), the score aggregation (scorer.progress_weight, ttc_weight,
/// comfort_weight, ddc_weight, ddc_multiplicative, ep_threshold_m, formula between navsim_v1_1
/// and paper; for an EPDMS run lane_keeping_weight, history_comfort_weight, ec_weight), the
/// feasibility rule (feasibility.rule, min_score) and the splits. Nothing is
/// generated or measured again; a trajectory is simulated only for a scenario that newly
/// passes step 1 and has no stored score row. Prints, per prompt set, how many scenarios entered
/// or left each stage; writes the new version of step1_verdicts, pdm_scores, step2_verdicts,
/// datasets and errors, the superseded parts to OUT/versions/v<N>/, and a `changes` table.
///
/// With --watch FILE (a TOML of the same keys, e.g. `[filter]\nlane_deviation_m = 2`) it stays
/// running, holds the dataflow's arrangements in memory, and answers each save of the file
/// with the delta and a new version.
///
/// Examples:
///   collisiongen rescore out/demo-run --set filter.lane_deviation_m=2
///   collisiongen rescore out/demo-run --set scorer.ddc_multiplicative=true --set feasibility.rule=nc
///   collisiongen rescore out/demo-run --watch thresholds.toml
#[derive(Args)]
#[command(verbatim_doc_comment)]
pub struct RescoreArgs {
    pub out: String,
    /// Change a spec key (repeatable), e.g. --set filter.lane_deviation_m=2.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub overrides: Vec<String>,
    /// Take the new settings from a whole job spec instead.
    #[arg(long, conflicts_with = "overrides")]
    pub spec: Option<PathBuf>,
    /// Stay running and apply FILE's settings each time it changes.
    #[arg(long, value_name = "FILE")]
    pub watch: Option<PathBuf>,
    /// With --watch: stop after this many updates (default: run until interrupted).
    #[arg(long, requires = "watch")]
    pub max_updates: Option<usize>,
}

/// Spec sections a rescore may change; every other difference needs a new `run`.
const RESCORABLE: [&str; 4] = ["filter", "scorer", "feasibility", "split"];

/// The keys (`section.key: old → new`) that differ between two specs; an error when one of
/// them needs the pool regenerated or trajectories simulated.
fn changed_keys(old: &JobSpec, new: &JobSpec) -> Result<Vec<String>> {
    let (a, b) = (serde_json::to_value(old)?, serde_json::to_value(new)?);
    let mut changed = Vec::new();
    for (section, value) in a.as_object().expect("a spec is an object") {
        let other = &b[section];
        if value == other {
            continue;
        }
        if !RESCORABLE.contains(&section.as_str()) && section != "output" && section != "name" {
            bail!("{section} changed: that changes the candidate pool; run `collisiongen run` with the new spec");
        }
        match (value, other) {
            (serde_json::Value::Object(x), serde_json::Value::Object(y)) => {
                for (key, v) in x {
                    if &y[key] != v {
                        changed.push(format!("{section}.{key}: {v} → {}", y[key]));
                    }
                }
            }
            _ => changed.push(format!("{section}: {value} → {other}")),
        }
    }
    if old.scorer.simulation_key()? != new.scorer.simulation_key()? {
        bail!(
            "scorer.formula {} → {}: the sub-scores differ in simulation (NAVSIM v1.0's DDC; v2's DDC, TTC and its extended metrics), not only in aggregation; run `collisiongen run` with the new formula to simulate with it",
            old.scorer.formula,
            new.scorer.formula
        );
    }
    Ok(changed)
}

/// What a rescore session holds besides the dataflow.
struct Session {
    output: schemas::Output,
    manifest: schemas::Manifest,
    /// The settings the output's current version was written with.
    current: JobSpec,
    candidates: BTreeMap<String, CandidateRow>,
    /// Candidate ids of each region shard, in the order of its parts (the order of every
    /// step-1 part of that shard).
    shards: BTreeMap<u32, Vec<String>>,
    regular: Vec<RegularSampleRow>,
    /// Survivors that have no scoring scene (with their error), never tried again.
    failed: BTreeMap<String, schemas::ErrorRow>,
    /// Built on first need: the scorer for newly admitted scenarios.
    prepared: Option<Prepared>,
    simulated: u64,
    /// Progress of the long stages (loading, simulating newcomers): a bar or log lines.
    shown: progress::Progress,
}

/// Every stored score row under the run's simulation context, in the tables and in earlier
/// versions, by scenario id.
fn stored_scores(output: &schemas::Output, context: &str) -> Result<Vec<PdmScoreRow>> {
    let mut parts = output.list_parts(PdmScoreRow::NAME)?;
    parts.extend(output.list_parts("versions")?.into_iter().filter(|p| p.contains("/pdm_scores/")));
    let mut rows: BTreeMap<String, PdmScoreRow> = BTreeMap::new();
    for part in parts {
        if !is_score_part_of(&part, context) {
            continue;
        }
        for row in output.read_part::<PdmScoreRow>(&part)? {
            rows.entry(row.scenario_id.clone()).or_insert(row);
        }
    }
    Ok(rows.into_values().collect())
}

impl Session {
    fn open(out: &str) -> Result<(Self, Vec<Step1MeasureRow>, Vec<PdmScoreRow>)> {
        let shown = progress::Progress::new("collisiongen rescore", None);
        shown.stage("loading the run's tables", 0, "");
        let output = schemas::Output::open_text(out)?;
        let manifest = output.read_manifest()?;
        let current = JobSpec::from_manifest(&manifest.config)?;
        let measures = output.read_table::<Step1MeasureRow>().context("reading step1_measures")?;
        let mut candidates = BTreeMap::new();
        let mut shards: BTreeMap<u32, Vec<String>> = BTreeMap::new();
        for part in output.list_parts(CandidateRow::NAME)? {
            let shard = write::shard_of(&part).with_context(|| format!("{part}: not in a shard=NNNN folder"))?;
            shards.entry(shard).or_default();
            for candidate in output.read_part::<CandidateRow>(&part)? {
                shards.entry(shard).or_default().push(candidate.scenario_id.clone());
                candidates.insert(candidate.scenario_id.clone(), candidate);
            }
        }
        let regular = output.read_table::<RegularSampleRow>()?;
        let vocabulary_id = output
            .read_table::<VocabularyRow>()?
            .first()
            .map(|v| v.vocabulary_id.clone())
            .context("the output has no vocabulary table")?;
        let context = score_context(&current, &manifest.inputs, &vocabulary_id)?;
        let scores = stored_scores(&output, &context)?;
        let failed = output
            .read_table::<schemas::ErrorRow>()?
            .into_iter()
            .filter(|e| e.stage == "step2")
            .map(|e| (e.record_key.clone(), e))
            .collect();
        shown.finish();
        let session = Self {
            output,
            manifest,
            current,
            candidates,
            shards,
            regular,
            failed,
            prepared: None,
            simulated: 0,
            shown,
        };
        Ok((session, measures, scores))
    }

    /// Simulates and scores the scenarios the views say are missing (and not known to fail).
    fn score_missing(&mut self, missing: &[String], spec: &JobSpec) -> Result<Vec<PdmScoreRow>> {
        let todo: Vec<&String> = missing.iter().filter(|id| !self.failed.contains_key(*id)).collect();
        if todo.is_empty() {
            return Ok(Vec::new());
        }
        if self.prepared.is_none() {
            // The maps and the vocabulary, as the run prepared them.
            self.shown.stage("preparing the run's inputs to score new survivors", 0, "");
            self.prepared =
                Some(Prepared::new(spec.clone()).context("preparing the run's inputs to score new survivors")?);
            self.shown.finish();
        }
        let prepared = self.prepared.as_ref().expect("just built");
        let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
        let scorer = Scorer::with_threads(prepared, spec.scorer.config()?, cores);
        self.shown.stage("simulating newly admitted scenarios", todo.len() as u64, "scenarios");
        let mut scenes = Vec::new();
        for id in todo {
            let scene = match self.candidates.get(id.as_str()) {
                Some(candidate) => scorer.candidate(candidate),
                None => match prepared.regular.iter().position(|s| &s.sample_id == id) {
                    Some(i) => scorer.scene(&Job { bucket: 0, kind: JobKind::Regular { sample: i as u32 }, start: 0 }),
                    None => bail!("scenario {id} passes step 1 but is neither a candidate nor a regular sample"),
                },
            };
            match scene {
                Ok(scene) => scenes.push(scene),
                Err(error) => {
                    self.failed.insert(id.clone(), error);
                    self.shown.inc(1);
                }
            }
        }
        let mut rows: Vec<Option<PdmScoreRow>> = vec![None; scenes.len()];
        scorer.score_each(&scenes.iter().collect::<Vec<_>>(), |i, row| {
            rows[i] = Some(row);
            self.simulated += 1;
            self.shown.inc(1);
        });
        self.shown.finish();
        Ok(rows.into_iter().map(|row| row.expect("every scene is scored")).collect())
    }

    fn origin(&self, id: &str) -> String {
        match self.candidates.get(id) {
            Some(c) => c.prompt_set.clone(),
            None => self.regular.iter().find(|s| s.sample_id == id).map_or("regular".into(), |s| s.source.clone()),
        }
    }
}

/// Per prompt set (or log source): scenarios that entered and left each stage at `time`.
fn print_delta(session: &Session, views: &Views, time: u64) {
    let changes = views.changes.borrow();
    let mut table = TextTable::new(&["origin", "step 1 +", "step 1 −", "kept +", "kept −", "datasets +", "datasets −"]);
    let mut rows: BTreeMap<String, [isize; 6]> = BTreeMap::new();
    for ((id, (passed, _)), diff) in delta_since(&changes.step1, time) {
        if passed {
            rows.entry(session.origin(&id)).or_default()[if diff > 0 { 0 } else { 1 }] += diff.abs();
        }
    }
    for ((id, step2), diff) in delta_since(&changes.step2, time) {
        if step2.kept {
            rows.entry(session.origin(&id)).or_default()[if diff > 0 { 2 } else { 3 }] += diff.abs();
        }
    }
    for ((id, _), diff) in delta_since(&changes.members, time) {
        rows.entry(session.origin(&id)).or_default()[if diff > 0 { 4 } else { 5 }] += diff.abs();
    }
    for (origin, counts) in &rows {
        let mut row = vec![origin.clone()];
        row.extend(counts.iter().map(|c| c.to_string()));
        table.row(row);
    }
    if rows.is_empty() {
        println!("no scenario entered or left any stage");
    } else {
        print!("{}", table.render());
    }
}

/// Applies `spec`, settles the views (scoring what is missing), prints the delta and writes the
/// version. Returns the wall time.
fn apply(worker: &mut timely::worker::Worker, session: &mut Session, views: &mut Views, spec: JobSpec) -> Result<f64> {
    let started = Instant::now();
    let cause = changed_keys(&session.current, &spec)?;
    views.set(&spec);
    let first = views.settle(worker);
    println!("{}", if cause.is_empty() { "no setting changed".to_string() } else { cause.join("; ") });
    // Newly admitted scenarios without stored scores: simulate them and feed their rows in.
    let missing: Vec<String> = views::state(&views.changes.borrow().missing)
        .into_iter()
        .filter(|id| !session.failed.contains_key(id))
        .collect();
    if !missing.is_empty() {
        // Say at once what the settings did; only the newcomers' scores are still to come.
        println!(
            "{:.2} s: the views have settled; {} newly admitted scenarios to simulate",
            started.elapsed().as_secs_f64(),
            missing.len()
        );
        print_delta(session, views, first);
    }
    let before = session.simulated;
    let rows = session.score_missing(&missing, &spec)?;
    views.add_scores(rows);
    views.settle(worker);
    let simulated = session.simulated - before;
    print_delta(session, views, first);
    let written = write::version(session, views, &spec, &cause, first, simulated)?;
    session.current = spec;
    let wall = started.elapsed().as_secs_f64();
    println!(
        "{} scenarios re-judged from stored measures, {} score rows re-derived, {simulated} simulated; {written} parts written in {wall:.2} s",
        views::state(&views.changes.borrow().step1).len(),
        views::state(&views.changes.borrow().step2).len(),
    );
    Ok(wall)
}

fn spec_from_file(current: &JobSpec, path: &std::path::Path) -> Result<JobSpec> {
    let text = std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    let changes: toml::Table = toml::from_str(&text).with_context(|| format!("parsing {}", path.display()))?;
    let mut overrides = Vec::new();
    for (section, value) in &changes {
        let table = value.as_table().with_context(|| format!("{}: {section} is not a [section]", path.display()))?;
        for (key, v) in table {
            overrides.push(format!("{section}.{key}={v}"));
        }
    }
    current.with_overrides(&overrides)
}

pub fn run(args: RescoreArgs) -> Result<()> {
    let started = Instant::now();
    let (session, measures, scores) = Session::open(&args.out)?;
    let target = match (&args.spec, &args.watch) {
        (Some(path), _) => {
            let mut spec = JobSpec::load(path, &[])?;
            spec.output = session.current.output.clone();
            Some(spec)
        }
        (None, None) => Some(session.current.with_overrides(&args.overrides)?),
        (None, Some(_)) => None,
    };
    let stored = scores.len();
    timely::execute_directly(move |worker| -> Result<()> {
        let mut session = session;
        let mut views = Views::build(worker, &session.current);
        views.measures.advance_to(0);
        for row in &measures {
            views.measures.insert(Measure::from_row(row));
        }
        let survivors_meta: Vec<(String, (String, String))> = session
            .candidates
            .values()
            .map(|c| (c.scenario_id.clone(), ("collision".to_string(), c.prompt_set.clone())))
            .chain(session.regular.iter().map(|s| (s.sample_id.clone(), ("regular".to_string(), s.source.clone()))))
            .collect();
        for (id, meta) in survivors_meta {
            views.meta.insert((id, meta));
        }
        for sample in &session.regular {
            views.regular.insert(sample.sample_id.clone());
        }
        views.add_scores(scores);
        views.start();
        views.settle(worker);
        println!(
            "{}: {} measures of {} candidates, {stored} stored score rows loaded in {:.2} s",
            session.output.location(),
            measures.len(),
            session.candidates.len(),
            started.elapsed().as_secs_f64()
        );
        if let Some(spec) = target {
            apply(worker, &mut session, &mut views, spec)?;
            return Ok(());
        }
        let path = args.watch.clone().expect("watch mode");
        let mut seen = std::fs::metadata(&path).and_then(|m| m.modified()).ok();
        let mut updates = 0;
        println!("watching {} (save it to apply its settings; Ctrl-C stops)", path.display());
        if seen.is_some() {
            let spec = spec_from_file(&session.current, &path)?;
            apply(worker, &mut session, &mut views, spec)?;
            updates += 1;
        }
        while args.max_updates.is_none_or(|max| updates < max) {
            std::thread::sleep(std::time::Duration::from_millis(100));
            let modified = std::fs::metadata(&path).and_then(|m| m.modified()).ok();
            if modified.is_none() || modified == seen {
                continue;
            }
            seen = modified;
            match spec_from_file(&session.current, &path) {
                Ok(spec) => {
                    if let Err(e) = apply(worker, &mut session, &mut views, spec) {
                        eprintln!("error: {e:#}");
                    }
                }
                Err(e) => eprintln!("error: {e:#} (the file is read again when it changes)"),
            }
            updates += 1;
        }
        Ok(())
    })
}
