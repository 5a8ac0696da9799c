//! `collisiongen bench pipeline`: throughput per stage of a job spec, 1 worker beside 2.

use std::path::PathBuf;

use anyhow::{Result, bail};
use clap::{Args, Subcommand};

use crate::pipeline::run as run_pipeline;
use crate::pipeline::spec::JobSpec;
use crate::summary::TextTable;

/// Benchmarks that print tables (timings live here, never in tests).
#[derive(Args)]
pub struct BenchArgs {
    #[command(subcommand)]
    pub command: BenchCommand,
}

#[derive(Subcommand)]
pub enum BenchCommand {
    Pipeline(PipelineArgs),
}

/// Run a job spec from scratch with each worker count and print the throughput per stage.
///
/// Each run writes to a fresh temporary folder (nothing is reused), so the times are those of a
/// first run: step 1 in candidates per second, step 2 in scenarios and trajectories per second
/// of wall time, and the speed-up over the first worker count. Ends with the peak RSS of this
/// process (the largest run's).
///
/// Example: collisiongen bench pipeline jobs/specs/demo.toml --workers 1,2
#[derive(Args)]
#[command(verbatim_doc_comment)]
pub struct PipelineArgs {
    pub spec: PathBuf,
    #[arg(long, value_delimiter = ',', default_value = "1,2")]
    pub workers: Vec<usize>,
    /// Override a spec key (repeatable), e.g. --set generator.candidates=1000.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub overrides: Vec<String>,
}

fn peak_rss_mb() -> Option<f64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    Some(line.split_whitespace().nth(1)?.parse::<f64>().ok()? / 1024.0)
}

pub fn run(args: BenchArgs) -> Result<()> {
    let BenchCommand::Pipeline(args) = args.command;
    if args.workers.is_empty() || args.workers.contains(&0) {
        bail!("--workers: a list of worker counts ≥ 1, e.g. 1,2");
    }
    let mut table = TextTable::new(&[
        "workers",
        "wall s",
        "prepare s",
        "dataflow s",
        "candidates",
        "scored",
        "trajectories",
        "trajectories / s",
        "speed-up",
    ]);
    let mut first: Option<f64> = None;
    for &workers in &args.workers {
        let dir = tempfile::tempdir()?;
        let mut overrides = args.overrides.clone();
        overrides.push(format!("output.location={}", toml::Value::String(dir.path().display().to_string())));
        let spec = JobSpec::load(&args.spec, &overrides)?;
        let started = std::time::Instant::now();
        let report = run_pipeline(spec, &cluster::Topology::single(workers)?)?.expect("one process leads");
        let wall = started.elapsed().as_secs_f64();
        let base = *first.get_or_insert(wall);
        let candidates = report.ledger.tables.get("candidates").map_or(0, |t| t.rows);
        table.row(vec![
            workers.to_string(),
            format!("{wall:.2}"),
            format!("{:.2}", report.prepare_s),
            format!("{:.2}", report.dataflow_s),
            candidates.to_string(),
            report.scored.to_string(),
            report.trajectories.to_string(),
            format!("{:.0}", report.trajectories as f64 / report.dataflow_s.max(1e-9)),
            format!("{:.2}×", base / wall),
        ]);
        let mut stages = TextTable::new(&["  stage", "items", "busy s", "items / busy s (one worker)"]);
        for (stage, time) in &report.ledger.stages {
            stages.row(vec![
                format!("  {stage}"),
                time.items.to_string(),
                format!("{:.2}", time.seconds),
                format!("{:.1}", time.items as f64 / time.seconds.max(1e-9)),
            ]);
        }
        println!("{workers} worker(s):");
        print!("{}", stages.render());
    }
    println!();
    print!("{}", table.render());
    if let Some(mb) = peak_rss_mb() {
        println!("peak RSS of this process: {mb:.0} MB");
    }
    Ok(())
}
