//! `collisiongen bench pipeline`: throughput per stage of a job spec, 1 worker beside 2.

use std::path::PathBuf;

use anyhow::{Context, Result, bail};
use clap::{Args, Subcommand};

use crate::pipeline::ledger::balance;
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

/// Run a job spec from scratch on each topology and print the throughput per stage.
///
/// A topology is PxW: P processes of W worker threads (1x2 runs in this process; 2x1 starts
/// two processes connected on loopback, as `collisiongen cluster local` does). Each run writes
/// to a fresh temporary folder (nothing is reused), so the times are those of a first run:
/// step 1 in candidates per second, step 2 in trajectories per second of wall time and in
/// microseconds of busy worker time per trajectory (simulation, scoring and the scenario's
/// PDM-Closed, summed over workers: the cost a core pays, whatever the topology), step 2's
/// balance (the workers' mean busy time over the busiest one's: 100 % when none waited for
/// another), and the speed-up over the first topology. Ends with the peak RSS of this process.
///
/// Example: collisiongen bench pipeline jobs/specs/demo.toml --topology 1x1,1x2,2x1
#[derive(Args)]
#[command(verbatim_doc_comment)]
pub struct PipelineArgs {
    pub spec: PathBuf,
    /// Topologies PxW (processes × workers each), comma-separated.
    #[arg(long, value_delimiter = ',', default_value = "1x1,1x2,2x1")]
    pub topology: Vec<String>,
    /// Override a spec key (repeatable), e.g. --set generator.candidates=1000.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub overrides: Vec<String>,
}

fn peak_rss_mb() -> Option<f64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    Some(line.split_whitespace().nth(1)?.parse::<f64>().ok()? / 1024.0)
}

fn parse_topology(text: &str) -> Result<(usize, usize)> {
    let (p, w) = text.split_once('x').with_context(|| format!("--topology {text}: write PxW, e.g. 2x1"))?;
    let (p, w): (usize, usize) = (p.parse()?, w.parse()?);
    if p == 0 || w == 0 {
        bail!("--topology {text}: processes and workers must be at least 1");
    }
    Ok((p, w))
}

/// (wall s, prepare s, dataflow s, candidates, scored, carried, trajectories, step 2 busy
/// core-seconds, step 2 balance) of a run's manifest.
fn manifest_figures(dir: &std::path::Path, wall: f64) -> Result<[f64; 9]> {
    let manifest: serde_json::Value = serde_json::from_slice(&std::fs::read(dir.join("manifest.json"))?)?;
    let run = &manifest["config"]["run"];
    let number = |v: &serde_json::Value| v.as_f64().unwrap_or(0.0);
    Ok([
        wall,
        number(&run["prepare_s"]),
        number(&run["dataflow_s"]),
        number(&manifest["tables"]["candidates"]["rows"]),
        number(&run["scenarios_scored"]),
        number(&run["scenarios_carried"]),
        number(&run["trajectories_simulated"]),
        number(&run["busy_s"]["step 2"]),
        balance(
            run["step2_busy_s_by_worker"]
                .as_array()
                .map(Vec::as_slice)
                .unwrap_or_default()
                .iter()
                .filter_map(|s| s.as_f64()),
        )
        .unwrap_or(0.0),
    ])
}

pub fn run(args: BenchArgs) -> Result<()> {
    let BenchCommand::Pipeline(args) = args.command;
    let topologies: Vec<(usize, usize)> = args.topology.iter().map(|t| parse_topology(t)).collect::<Result<_>>()?;
    let mut table = TextTable::new(&[
        "processes × workers",
        "wall s",
        "prepare s",
        "dataflow s",
        "candidates",
        "scored",
        "carried",
        "trajectories",
        "trajectories / s",
        "step 2 µs / trajectory (core)",
        "step 2 balance",
        "speed-up",
    ]);
    let mut first: Option<f64> = None;
    for (processes, workers) in topologies {
        let dir = tempfile::tempdir()?;
        let started = std::time::Instant::now();
        if processes == 1 {
            let mut overrides = args.overrides.clone();
            overrides.push(format!("output.location={}", toml::Value::String(dir.path().display().to_string())));
            let spec = JobSpec::load(&args.spec, &overrides)?;
            run_pipeline(spec, &cluster::Topology::single(workers)?)?.expect("one process leads");
        } else {
            let mut command = std::process::Command::new(std::env::current_exe()?);
            command.args(["cluster", "local"]).arg(&args.spec);
            command.args(["--processes", &processes.to_string(), "--workers", &workers.to_string(), "--out"]);
            command.arg(dir.path());
            for set in &args.overrides {
                command.args(["--set", set]);
            }
            let output = command.output()?;
            if !output.status.success() {
                bail!("{processes}x{workers}: {}", String::from_utf8_lossy(&output.stderr));
            }
        }
        let wall = started.elapsed().as_secs_f64();
        let [wall, prepare, dataflow, candidates, scored, carried, trajectories, step2_busy, balance] =
            manifest_figures(dir.path(), wall)?;
        let base = *first.get_or_insert(wall);
        table.row(vec![
            format!("{processes} × {workers}"),
            format!("{wall:.2}"),
            format!("{prepare:.2}"),
            format!("{dataflow:.2}"),
            format!("{candidates:.0}"),
            format!("{scored:.0}"),
            format!("{carried:.0}"),
            format!("{trajectories:.0}"),
            format!("{:.0}", trajectories / dataflow.max(1e-9)),
            format!("{:.1}", step2_busy * 1e6 / trajectories.max(1.0)),
            format!("{:.1} %", 100.0 * balance),
            format!("{:.2}×", base / wall),
        ]);
    }
    print!("{}", table.render());
    if let Some(mb) = peak_rss_mb() {
        println!("peak RSS of this process: {mb:.0} MB");
    }
    Ok(())
}
