//! `collisiongen run SPEC.toml`: the whole pipeline of a job spec.

use std::path::PathBuf;

use anyhow::Result;
use clap::Args;

use crate::pipeline::spec::JobSpec;
use crate::pipeline::{RunReport, run as run_pipeline};
use crate::summary::TextTable;

/// Run a job spec: generate the candidate pool, filter it (step 1), score every vocabulary
/// trajectory of the survivors and of real logged samples (step 2), and write D_C and D_R.
///
/// The spec (TOML) names the inputs, prompt sets, pool size, thresholds, vocabulary, scorer,
/// feasibility rule, splits and output location; every key has a default (the paper's where
/// it gives one): see jobs/specs/demo.toml. Tables written to the output, each as zstd
/// Parquet parts (Hive folders shard=NNNN / bucket=NNNN):
///   maps lanes drivable_areas crosswalks traffic_lights    the ingested inputs
///   scenes regions
///   vocabulary regular_samples                            what step 2 scores
///   candidates step1_measures step1_verdicts              the pool and step 1
///   pdm_scores step2_verdicts                             step 2 (score tensors, verdicts)
///   datasets errors                                       D_C / D_R splits, bad records
/// The summary counts per prompt set the slots whose striker no region could realise
/// ("unrealised", an `errors` row each with the reason), the candidates, step 1 and step 2,
/// and per intended impact sector the kept collision scenarios and the share whose striker
/// touched that sector.
/// Re-running a spec into the same output reuses every committed part whose inputs did not
/// change (an interrupted run resumes; a changed threshold re-scores nothing already scored)
/// and removes parts the new settings no longer produce. The decoder's fit on the logs (about
/// half of preparing the demo) is kept in a cache folder and read back by the next run of the
/// same binary on the same inputs, with the same results: COLLISIONGEN_CACHE names the folder
/// (default ~/.cache/collisiongen), COLLISIONGEN_CACHE=off turns it off.
///
/// Examples:
///   collisiongen run jobs/specs/demo.toml
///   collisiongen run jobs/specs/demo.toml -w 2 --out out/trial --set filter.lane_deviation_m=2
#[derive(Args)]
#[command(verbatim_doc_comment)]
pub struct RunArgs {
    /// The job spec (TOML).
    pub spec: PathBuf,
    /// Output location (overrides output.location): a folder, file:///… or s3://bucket/prefix.
    #[arg(long)]
    pub out: Option<String>,
    /// timely worker threads (overrides run.workers).
    #[arg(short = 'w', long)]
    pub workers: Option<usize>,
    /// Override a spec key, e.g. --set filter.lane_deviation_m=2 (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub overrides: Vec<String>,
    /// This process's index in a multi-process run (0-based; see `collisiongen cluster`).
    #[arg(long, default_value_t = 0, requires = "processes")]
    pub process: usize,
    /// Processes of a multi-process run; each runs this command with its own --process.
    #[arg(long, default_value_t = 1)]
    pub processes: usize,
    /// `host:port` of every process, one per line, process i on line i.
    #[arg(long)]
    pub hostfile: Option<PathBuf>,
}

pub fn run(args: RunArgs) -> Result<()> {
    let mut overrides = args.overrides.clone();
    if let Some(out) = &args.out {
        overrides.push(format!("output.location={}", toml::Value::String(out.clone())));
    }
    let spec = JobSpec::load(&args.spec, &overrides)?;
    let workers = args.workers.unwrap_or(spec.run.workers);
    let topology = cluster::Topology::cluster(workers, args.process, args.processes, args.hostfile.as_deref())?;
    crate::interrupt::report_termination(&progress::who("collisiongen run", Some((args.process, args.processes))));
    let name = spec.name.clone();
    let location = spec.output.location.clone();
    match run_pipeline(spec, &topology)? {
        Some(report) => print_summary(&name, &location, &report),
        None => println!("process {} of {}: done; process 0 writes the summary", args.process, args.processes),
    }
    Ok(())
}

fn share(part: u64, whole: u64) -> String {
    format!("{:.1} %", 100.0 * part as f64 / whole.max(1) as f64)
}

pub fn print_summary(name: &str, location: &str, report: &RunReport) {
    let ledger = &report.ledger;
    let mut table = TextTable::new(&[
        "dataset",
        "origin",
        "unrealised",
        "candidates",
        "pass step 1",
        "share",
        "scored",
        "kept",
        "kept share",
    ]);
    for ((dataset, origin), c) in &ledger.counts {
        let unrealised = if dataset == "collision" { c.unrealised.to_string() } else { "-".into() };
        let candidates = if dataset == "collision" { c.candidates.to_string() } else { "-".into() };
        let passed = if dataset == "collision" { c.passed_step1.to_string() } else { "-".into() };
        let passed_share = if dataset == "collision" { share(c.passed_step1, c.candidates) } else { "-".into() };
        table.row(vec![
            dataset.clone(),
            origin.clone(),
            unrealised,
            candidates,
            passed,
            passed_share,
            c.scored.to_string(),
            c.kept.to_string(),
            share(c.kept, c.scored),
        ]);
    }
    print!("{}", table.render());
    println!();
    if !ledger.sides.is_empty() {
        let mut sides = TextTable::new(&["intended impact", "kept", "striker touched it", "share"]);
        for (side, c) in &ledger.sides {
            sides.row(vec![
                side.clone(),
                c.kept.to_string(),
                c.hit_intended.to_string(),
                share(c.hit_intended, c.kept),
            ]);
        }
        print!("{}", sides.render());
        println!();
    }
    let mut stages = TextTable::new(&["stage", "items", "busy s (all workers)", "items / busy s"]);
    for (stage, time) in &ledger.stages {
        stages.row(vec![
            stage.to_string(),
            time.items.to_string(),
            format!("{:.2}", time.seconds),
            format!("{:.1}", time.items as f64 / time.seconds.max(1e-9)),
        ]);
    }
    print!("{}", stages.render());
    if let Some(balance) = ledger.step2_balance().filter(|_| ledger.step2_busy_s_by_worker.len() > 1) {
        let busy: Vec<String> = ledger.step2_busy_s_by_worker.values().map(|s| format!("{s:.2}")).collect();
        println!("step 2 busy s by worker: {} (balance {:.1} %)", busy.join(", "), 100.0 * balance);
    }
    let rows = |t: &str| ledger.tables.get(t).map_or(0, |s| s.rows);
    let unrealised: u64 = ledger.counts.values().map(|c| c.unrealised).sum();
    println!(
        "\nrun {name}: {} slots: {} candidates ({unrealised} unrealised), {} scenarios scored ({} collision + {} regular kept in datasets), {} errors",
        rows("candidates") + unrealised,
        rows("candidates"),
        rows("pdm_scores"),
        ledger.counts.iter().filter(|((d, _), _)| d == "collision").map(|(_, c)| c.kept).sum::<u64>(),
        ledger.counts.iter().filter(|((d, _), _)| d == "regular").map(|(_, c)| c.kept).sum::<u64>(),
        rows("errors"),
    );
    println!(
        "step 2: {} scenarios simulated and scored ({} trajectories; {} of them on the ego part of a scenario with the same ego), {} reused from committed parts",
        report.scored, report.trajectories, report.ledger.carried, report.reused
    );
    println!(
        "{} workers; prepare {:.2} s, dataflow {:.2} s; parts: {} written, {} reused; output {location}",
        report.workers, report.prepare_s, report.dataflow_s, ledger.parts_written, ledger.parts_reused
    );
}
