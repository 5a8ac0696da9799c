//! `collisiongen pool` and `collisiongen step1`: the candidate pool and its first filter.
//!
//! `pool` decodes every prompt of the library on a few regions, measures each candidate and
//! writes `candidates`, `step1_measures` and `step1_verdicts`. `step1` re-joins the stored
//! measures with new thresholds and rewrites only `step1_verdicts`: nothing is decoded or
//! measured again.

use schemas::store::IfPresent;
use std::collections::BTreeMap;

use anyhow::{Context, Result};
use clap::Args;
use operators::decode::Role;
use operators::interpret::rules::interpret;
use operators::prompts::{Prompt, PromptSet, StrikeDirection, library};
use operators::step1::{
    Alignment, DEFAULT_HEADING_DEVIATION_DEG, DEFAULT_LANE_DEVIATION_M, Involvement, ThresholdField, Thresholds,
    ZConsistency,
};
use rayon::prelude::*;
use schemas::manifest::TableSummary;
use schemas::{CandidateRow, Step1MeasureRow, Table};
use serde_json::json;

use crate::generation::{Generated, Retrieval, World, agent_measures, measure_rows, verdict_row};
use crate::provenance::Run;
use crate::summary::TextTable;

/// Step-1 thresholds on the command line.
#[derive(Args, Debug, Clone)]
pub struct ThresholdArgs {
    /// Lane deviation threshold D_thres, metres.
    #[arg(long, default_value_t = DEFAULT_LANE_DEVIATION_M, allow_negative_numbers = true)]
    pub lane_deviation: f64,
    /// Heading deviation threshold Θ_thres, degrees.
    #[arg(long, default_value_t = DEFAULT_HEADING_DEVIATION_DEG, allow_negative_numbers = true)]
    pub heading_deviation: f64,
    /// Which touch counts: `striker` (the intended striker must touch the ego, the paper's
    /// rule) or `any_agent`.
    #[arg(long, default_value = "striker", value_parser = involvement_arg)]
    pub involvement: Involvement,
    /// Which heading Θ_thres judges: `followed` (the lane the vehicle follows) or `nearest`
    /// (the nearest lane segment, the paper's literal rule).
    #[arg(long, default_value = "followed", value_parser = Alignment::parse)]
    pub alignment: Alignment,
    /// How closely a scene must show its z: off, impact, striker, striker_all, all_agents.
    #[arg(long, default_value = "striker", value_parser = z_consistency_arg)]
    pub z_consistency: ZConsistency,
}

/// `--z-consistency`: the spec's names, or their command-line spelling (`striker-all`).
fn z_consistency_arg(text: &str) -> Result<ZConsistency, String> {
    ZConsistency::parse(&text.replace('-', "_"))
}

/// `--involvement`: the spec's names, or their command-line spelling (`any-agent`).
fn involvement_arg(text: &str) -> Result<Involvement, String> {
    Involvement::parse(&text.replace('-', "_"))
}

impl ThresholdArgs {
    /// The thresholds, refused with the flag's name when one is out of range.
    pub fn thresholds(&self) -> anyhow::Result<Thresholds> {
        let thresholds = Thresholds {
            lane_deviation_m: self.lane_deviation,
            heading_deviation_deg: self.heading_deviation,
            involvement: self.involvement,
            alignment: self.alignment,
            z_consistency: self.z_consistency,
        };
        if let Some(bad) = thresholds.out_of_range() {
            let flag = match bad.field {
                ThresholdField::LaneDeviation => "--lane-deviation",
                ThresholdField::HeadingDeviation => "--heading-deviation",
            };
            anyhow::bail!("{flag} {}: {}", bad.value, bad.allowed);
        }
        Ok(thresholds)
    }
}

/// Decode a pool of candidates from the prompt library, measure them and apply step 1.
///
/// Reads the tables of OUT (an ingest output with `regions`). For each prompt set (crash
/// reports, concise, ours) takes --prompts prompts, decodes each on --regions-per-prompt
/// regions retrieved for it (by default LCTGen's map-vector retrieval; seeded by the job
/// seed, prompt and sample), measures every agent and judges the candidate at the thresholds. Writes
/// `candidates`, `step1_measures` and `step1_verdicts` to OUT (unless --no-write) and prints,
/// per set, how many pass step 1 and, per strike direction, how often the striker hits the
/// ego from the intended side.
///
/// Example: collisiongen pool out/demo --prompts 120 --regions-per-prompt 5
#[derive(Args)]
#[command(verbatim_doc_comment)]
pub struct PoolArgs {
    pub out: String,
    /// Prompts per prompt set.
    #[arg(long, default_value_t = 120)]
    pub prompts: usize,
    /// Regions (samples) per prompt.
    #[arg(long, default_value_t = 5)]
    pub regions_per_prompt: usize,
    #[arg(long, default_value_t = 7)]
    pub seed: u64,
    #[arg(long, value_enum, default_value = "map-vector")]
    pub retrieval: Retrieval,
    #[command(flatten)]
    pub thresholds: ThresholdArgs,
    /// Print the tables only; write nothing.
    #[arg(long)]
    pub no_write: bool,
}

/// Re-judge the stored step-1 measures with new thresholds; rewrites `step1_verdicts` only.
///
/// Reads `step1_measures` and `candidates` of OUT (written by `collisiongen pool`), joins the
/// measures with the thresholds, writes `step1_verdicts` and prints the pass share per prompt
/// set and the most common rejection reasons. Nothing is decoded or measured again.
///
/// Example: collisiongen step1 out/demo --lane-deviation 2 --heading-deviation 15
#[derive(Args)]
#[command(verbatim_doc_comment)]
pub struct Step1Args {
    pub out: String,
    #[command(flatten)]
    pub thresholds: ThresholdArgs,
}

/// Decodes and measures every sample of a prompt: the samples the decoder realised, and how
/// many it could not on any region (left out).
fn samples(world: &World, prompt: &Prompt, args: &PoolArgs) -> (Vec<Generated>, usize) {
    let Ok(interpretation) = interpret(&prompt.text) else { return (Vec::new(), args.regions_per_prompt) };
    let key = World::prompt_key(args.seed, prompt);
    let pool = world.retrieve(prompt, &interpretation, args.retrieval, args.regions_per_prompt, key);
    let decoded: Vec<Generated> = (0..args.regions_per_prompt)
        .filter_map(|j| world.sample_pool(prompt, &interpretation, &pool, key, j, REGION_TRIES).ok())
        .collect();
    let unrealised = args.regions_per_prompt - decoded.len();
    (decoded, unrealised)
}

/// Regions a sample is tried on before it is left out (the job spec's default).
const REGION_TRIES: usize = 8;

pub fn pool(args: PoolArgs) -> Result<()> {
    let thresholds = args.thresholds.thresholds()?;
    let output = schemas::Output::open_text(&args.out)?;
    let world = World::load(&output)?;
    let started = std::time::Instant::now();
    let mut summary = TextTable::new(&[
        "prompt set",
        "unrealised",
        "candidates",
        "pass step 1",
        "share",
        "striker hits ego",
        "from intended side",
    ]);
    let mut unrealised_total = 0;
    let mut directions = TextTable::new(&["prompt set", "direction", "candidates", "hit from intended side", "rate"]);
    let (mut candidates, mut measures, mut verdicts) = (Vec::new(), Vec::new(), Vec::new());
    for set in PromptSet::ALL {
        let prompts = library(set, args.prompts, args.seed);
        let sampled: Vec<(Vec<Generated>, usize)> =
            prompts.par_iter().map(|prompt| samples(&world, prompt, &args)).collect();
        let unrealised: usize = sampled.iter().map(|(_, u)| u).sum();
        unrealised_total += unrealised;
        let generated: Vec<Generated> = sampled.into_iter().flat_map(|(g, _)| g).collect();
        let striker_of = |g: &Generated| g.measures.iter().find(|m| m.role == Role::Striker).cloned();
        let hits_intended =
            |g: &Generated| striker_of(g).and_then(|m| m.impact_side).is_some_and(|side| g.direction.accepts(side));
        let n = generated.len();
        let mut passed = 0;
        for g in &generated {
            let verdict = verdict_row(&g.candidate.scenario_id, &g.measures, &thresholds);
            passed += usize::from(verdict.passed);
            verdicts.push(verdict);
            measures.extend(measure_rows(&g.candidate.scenario_id, &g.measures));
        }
        let hits = generated.iter().filter(|g| striker_of(g).is_some_and(|m| m.first_collision_step.is_some())).count();
        let intended = generated.iter().filter(|g| hits_intended(g)).count();
        summary.row(vec![
            set.name().into(),
            unrealised.to_string(),
            n.to_string(),
            passed.to_string(),
            format!("{:.1} %", 100.0 * passed as f64 / n.max(1) as f64),
            hits.to_string(),
            intended.to_string(),
        ]);
        for d in StrikeDirection::ALL {
            let of: Vec<&Generated> = generated.iter().filter(|g| g.direction == d).collect();
            let ok = of.iter().filter(|g| hits_intended(g)).count();
            directions.row(vec![
                set.name().into(),
                d.name().into(),
                of.len().to_string(),
                ok.to_string(),
                format!("{:.2}", ok as f64 / of.len().max(1) as f64),
            ]);
        }
        candidates.extend(generated.into_iter().map(|g| g.candidate));
    }
    let decoded_s = started.elapsed().as_secs_f64();
    print!("{}", summary.render());
    println!();
    print!("{}", directions.render());
    println!(
        "{} candidates decoded and measured in {decoded_s:.2} s; {unrealised_total} samples no region realised",
        candidates.len()
    );
    if args.no_write {
        return Ok(());
    }
    let mut run = Run::extend(
        &output,
        json!({ "pool": { "prompts": args.prompts, "regions_per_prompt": args.regions_per_prompt, "seed": args.seed,
            "retrieval": args.retrieval.name(),
            "lane_deviation_m": thresholds.lane_deviation_m, "heading_deviation_deg": thresholds.heading_deviation_deg,
            "involvement": thresholds.involvement.name() } }),
    )?;
    run.record("candidates", output.commit_part(None, "00000", &candidates, IfPresent::Replace)?.summary());
    run.record("step1_measures", output.commit_part(None, "00000", &measures, IfPresent::Replace)?.summary());
    run.record("step1_verdicts", output.commit_part(None, "00000", &verdicts, IfPresent::Replace)?.summary());
    run.finish(&output)?;
    println!(
        "wrote {} candidates, {} measures and {} verdicts to {}",
        candidates.len(),
        measures.len(),
        verdicts.len(),
        output.location()
    );
    Ok(())
}

pub fn step1(args: Step1Args) -> Result<()> {
    let thresholds = args.thresholds.thresholds()?;
    let output = schemas::Output::open_text(&args.out)?;
    if output.list_parts(Step1MeasureRow::NAME)?.is_empty() {
        anyhow::bail!(
            "{}: no step1_measures; run `collisiongen pool` (or `collisiongen run`) first",
            output.location()
        );
    }
    let measures = output.read_table::<Step1MeasureRow>()?;
    let candidates = output.read_table::<CandidateRow>().context("reading candidates")?;
    let mut run = Run::extend(
        &output,
        json!({ "step1": { "lane_deviation_m": thresholds.lane_deviation_m,
            "heading_deviation_deg": thresholds.heading_deviation_deg,
            "involvement": thresholds.involvement.name() } }),
    )?;
    let mut by_scenario: BTreeMap<&str, Vec<Step1MeasureRow>> = BTreeMap::new();
    for row in &measures {
        by_scenario.entry(row.scenario_id.as_str()).or_default().push(row.clone());
    }
    let mut per_set: BTreeMap<&str, (usize, usize)> = BTreeMap::new();
    let mut reasons: BTreeMap<String, usize> = BTreeMap::new();
    let mut verdicts = Vec::with_capacity(candidates.len());
    for candidate in &candidates {
        let rows = by_scenario.get(candidate.scenario_id.as_str()).with_context(|| {
            format!("candidate {} has no step1_measures; re-run `collisiongen pool`", candidate.scenario_id)
        })?;
        let verdict = verdict_row(&candidate.scenario_id, &agent_measures(rows), &thresholds);
        let entry = per_set.entry(candidate.prompt_set.as_str()).or_default();
        entry.0 += 1;
        entry.1 += usize::from(verdict.passed);
        for reason in &verdict.reasons {
            // Group by kind of reason, not by the agent and value each one names.
            let kind = if reason.contains(" strays ") {
                "an agent strays from its lane"
            } else if reason.contains(" heads ") {
                "an agent heads off its lane"
            } else {
                "no collision with the ego"
            };
            *reasons.entry(kind.to_string()).or_default() += 1;
        }
        verdicts.push(verdict);
    }
    let summary: TableSummary = output.commit_part(None, "00000", &verdicts, IfPresent::Replace)?.summary();
    run.record("step1_verdicts", summary);
    run.finish(&output)?;
    let mut table = TextTable::new(&["prompt set", "candidates", "pass step 1", "share"]);
    for (set, (n, passed)) in &per_set {
        table.row(vec![
            set.to_string(),
            n.to_string(),
            passed.to_string(),
            format!("{:.1} %", 100.0 * *passed as f64 / (*n).max(1) as f64),
        ]);
    }
    print!("{}", table.render());
    let mut kinds = TextTable::new(&["rejection", "candidates"]);
    for (kind, count) in &reasons {
        kinds.row(vec![kind.clone(), count.to_string()]);
    }
    print!("{}", kinds.render());
    println!(
        "{} verdicts at D_thres = {} m, Θ_thres = {}°, involvement {} written to {}",
        verdicts.len(),
        thresholds.lane_deviation_m,
        thresholds.heading_deviation_deg,
        thresholds.involvement.name(),
        output.location()
    );
    Ok(())
}
