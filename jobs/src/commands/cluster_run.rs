//! `collisiongen cluster`: a run over several processes — on this machine, or launch files for
//! SLURM and Kubernetes.

use std::path::PathBuf;

use anyhow::{Context, Result, bail};
use clap::{Args, Subcommand};
use cluster::scripts::{Launch, kubernetes, slurm};

use crate::pipeline::spec::JobSpec;

/// Run a job over several processes (timely's networking between them).
#[derive(Args)]
pub struct ClusterArgs {
    #[command(subcommand)]
    pub command: ClusterCommand,
}

#[derive(Subcommand)]
pub enum ClusterCommand {
    Local(LocalArgs),
    Slurm(SlurmArgs),
    K8s(K8sArgs),
}

/// Start P processes of `collisiongen run` on this machine, connected on loopback, and wait.
///
/// Writes a hostfile of free loopback ports, starts process i as
/// `collisiongen run SPEC --process i --processes P --hostfile FILE -w W`, shows process 0's
/// progress and summary (the others' output prefixed), and exits with one status: 0 when every
/// process succeeded. When one process dies, the others stop within seconds (they lose their
/// peer) or are killed; committed parts stay, and running the same command again finishes
/// only what is missing. The rows are those of a single process with P × W workers.
///
/// Example: collisiongen cluster local jobs/specs/demo.toml --processes 2 --workers 1
#[derive(Args)]
#[command(verbatim_doc_comment)]
pub struct LocalArgs {
    pub spec: PathBuf,
    #[arg(long, default_value_t = 2)]
    pub processes: usize,
    /// Worker threads per process.
    #[arg(long, short = 'w', default_value_t = 1)]
    pub workers: usize,
    #[arg(long)]
    pub out: Option<String>,
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub overrides: Vec<String>,
}

/// Write an sbatch script that runs a spec on N nodes of a SLURM allocation.
///
/// One task per node: the script builds the hostfile from the allocation's node list
/// (scontrol show hostnames) and srun starts `collisiongen run` on each node with its task
/// rank (SLURM_PROCID) as the process index. The output should be shared by all nodes
/// (s3://… or a shared file system).
///
/// Example: collisiongen cluster slurm jobs/specs/collision2k.toml --nodes 8 --workers 32 --out s3://bucket/c2k --to c2k.sbatch
#[derive(Args)]
#[command(verbatim_doc_comment)]
pub struct SlurmArgs {
    pub spec: PathBuf,
    #[arg(long)]
    pub nodes: usize,
    #[arg(long, short = 'w', default_value_t = 1)]
    pub workers: usize,
    #[arg(long)]
    pub out: String,
    #[arg(long, default_value = "04:00:00")]
    pub time: String,
    #[arg(long)]
    pub partition: Option<String>,
    #[arg(long, default_value_t = 2101)]
    pub port: u16,
    /// Where to write the script (default: stdout).
    #[arg(long)]
    pub to: Option<PathBuf>,
}

/// Write Kubernetes manifests that run a spec on N pods: a headless Service, the spec as a
/// ConfigMap, a StatefulSet whose pod ordinal is the process index.
///
/// Example: collisiongen cluster k8s jobs/specs/collision2k.toml --replicas 8 --workers 16 --image registry/collisiongen:0.1 --out s3://bucket/c2k --to c2k.yaml
#[derive(Args)]
#[command(verbatim_doc_comment)]
pub struct K8sArgs {
    pub spec: PathBuf,
    #[arg(long)]
    pub replicas: usize,
    #[arg(long, short = 'w', default_value_t = 1)]
    pub workers: usize,
    #[arg(long)]
    pub image: String,
    #[arg(long)]
    pub out: String,
    #[arg(long, default_value_t = 2101)]
    pub port: u16,
    #[arg(long)]
    pub to: Option<PathBuf>,
}

fn emit(text: &str, to: &Option<PathBuf>) -> Result<()> {
    match to {
        Some(path) => {
            std::fs::write(path, text).with_context(|| format!("writing {}", path.display()))?;
            println!("wrote {}", path.display());
        }
        None => print!("{text}"),
    }
    Ok(())
}

pub fn run(args: ClusterArgs) -> Result<()> {
    match args.command {
        ClusterCommand::Local(args) => local(args),
        ClusterCommand::Slurm(args) => {
            let spec = JobSpec::load(&args.spec, &[])?;
            let launch = Launch {
                name: &spec.name,
                spec: &args.spec.display().to_string(),
                out: &args.out,
                processes: args.nodes,
                workers: args.workers,
                port: args.port,
            };
            emit(&slurm(&launch, &args.time, args.partition.as_deref()), &args.to)
        }
        ClusterCommand::K8s(args) => {
            let spec = JobSpec::load(&args.spec, &[])?;
            let text = std::fs::read_to_string(&args.spec)?;
            let launch = Launch {
                name: &spec.name,
                spec: "/etc/collisiongen/spec.toml",
                out: &args.out,
                processes: args.replicas,
                workers: args.workers,
                port: args.port,
            };
            emit(&kubernetes(&launch, &args.image, &text), &args.to)
        }
    }
}

fn local(args: LocalArgs) -> Result<()> {
    if args.processes == 0 || args.workers == 0 {
        bail!("--processes and --workers must be at least 1");
    }
    // Check the spec here, once, rather than in P processes.
    JobSpec::load(&args.spec, &args.overrides)?;
    let dir = tempfile::tempdir()?;
    let hostfile = dir.path().join("hosts.txt");
    std::fs::write(&hostfile, cluster::loopback_addresses(args.processes)?.join("\n") + "\n")?;
    let exe = std::env::current_exe().context("finding the collisiongen binary")?;
    let argv: Vec<Vec<String>> = (0..args.processes)
        .map(|i| {
            let mut a = vec!["run".to_string(), args.spec.display().to_string()];
            if let Some(out) = &args.out {
                a.extend(["--out".into(), out.clone()]);
            }
            for set in &args.overrides {
                a.extend(["--set".into(), set.clone()]);
            }
            a.extend([
                "-w".into(),
                args.workers.to_string(),
                "--process".into(),
                i.to_string(),
                "--processes".into(),
                args.processes.to_string(),
                "--hostfile".into(),
                hostfile.display().to_string(),
            ]);
            a
        })
        .collect();
    let outcome = cluster::launch::run_local(&exe, &argv, &[])?;
    match outcome.first_failure {
        None => {
            println!(
                "{} processes × {} workers finished in {:.2} s",
                args.processes,
                args.workers,
                outcome.wall.as_secs_f64()
            );
            Ok(())
        }
        Some(i) => bail!(
            "process {i} failed ({}); committed parts are kept: run the same command again to finish",
            outcome.statuses[i]
        ),
    }
}
