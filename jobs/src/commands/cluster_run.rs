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
    /// The job spec.
    pub spec: PathBuf,
    /// Processes to start on this machine.
    #[arg(long, default_value_t = 2)]
    pub processes: usize,
    /// Worker threads per process.
    #[arg(long, short = 'w', default_value_t = 1)]
    pub workers: usize,
    /// Output location (the spec's output.location when absent).
    #[arg(long)]
    pub out: Option<String>,
    /// Override a spec key, as for `collisiongen run`.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub overrides: Vec<String>,
}

/// Write an sbatch script that runs a spec on N nodes of a SLURM allocation.
///
/// One task per node: the script builds the hostfile from the allocation's node list
/// (scontrol show hostnames) and srun starts `collisiongen run` on each node with its task
/// rank (SLURM_PROCID) as the process index. The output should be shared by all nodes
/// (s3://… or a shared file system). Submit it from the folder the spec path is relative to,
/// with collisiongen on PATH or named by COLLISIONGEN. The log (collisiongen-NAME-JOBID.log)
/// gets a progress line from every process every few seconds. `scancel JOBID` stops every task
/// with a line saying so; submitting the script again resumes from the committed parts and
/// ends with the rows of an uninterrupted run. tests/slurm/local-cluster.sh starts a private
/// SLURM on this host to try it.
///
/// Example: collisiongen cluster slurm jobs/specs/collision2k.toml --nodes 8 --workers 32 --out s3://bucket/c2k --to c2k.sbatch
#[derive(Args)]
#[command(verbatim_doc_comment)]
pub struct SlurmArgs {
    /// The job spec (its path as the nodes see it).
    pub spec: PathBuf,
    /// Nodes to allocate: one collisiongen process on each.
    #[arg(long)]
    pub nodes: usize,
    /// Worker threads per process (also the CPUs asked per task).
    #[arg(long, short = 'w', default_value_t = 1)]
    pub workers: usize,
    /// Output location every node can reach: s3://bucket/prefix or a shared folder.
    #[arg(long)]
    pub out: String,
    /// The allocation's time limit (SLURM's --time).
    #[arg(long, default_value = "04:00:00")]
    pub time: String,
    /// The partition to submit to (the cluster's default when absent).
    #[arg(long)]
    pub partition: Option<String>,
    /// The port each process listens on for its peers.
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
    /// The job spec; its text goes into the ConfigMap.
    pub spec: PathBuf,
    /// Pods: one collisiongen process in each.
    #[arg(long)]
    pub replicas: usize,
    /// Worker threads per pod (also its CPU request).
    #[arg(long, short = 'w', default_value_t = 1)]
    pub workers: usize,
    /// A container image with collisiongen on its PATH.
    #[arg(long)]
    pub image: String,
    /// Output location every pod can reach, usually s3://bucket/prefix (keys from the
    /// collisiongen-s3 Secret).
    #[arg(long)]
    pub out: String,
    /// The port each pod listens on for its peers.
    #[arg(long, default_value_t = 2101)]
    pub port: u16,
    /// Where to write the manifests (default: stdout).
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
