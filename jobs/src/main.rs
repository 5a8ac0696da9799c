//! `collisiongen`: the command line of the collisiongen framework.
//!
//! Each subcommand is a module of [`commands`]; they read and write the tables of `schemas`
//! through the output locations of `schemas::store`, and run the operators of `operators` on
//! the topologies of `cluster`.

mod commands;
mod cpu;
mod fit_cache;
mod generation;
mod interrupt;
mod llm;
mod pipeline;
mod provenance;
mod rescore;
mod review;
mod summary;

use clap::{Parser, Subcommand};

/// Mass-produce safety-critical driving data from real maps and logs.
///
/// Typical flow on the shipped data:
///
///   collisiongen data data                       what the data folder holds
///   collisiongen run jobs/specs/demo.toml        the whole job: D_C and D_R in out/demo-run
///   collisiongen inspect out/demo-run            what the run wrote
///   collisiongen render out/demo-run --scenario ID --to out/pictures/
///   collisiongen review out/demo-run             accept / reject the kept scenarios in a browser
///
/// Output locations may be a folder, file:///abs/path or s3://bucket/prefix (S3 credentials and
/// endpoint from AWS_ACCESS_KEY_ID, AWS_SECRET_ACCESS_KEY, AWS_REGION, AWS_ENDPOINT).
///
/// Progress: a bar on a terminal, a plain line every 5 s anywhere else (a SLURM log, CI,
/// `| tee`); COLLISIONGEN_PROGRESS=auto|bar|lines|off and COLLISIONGEN_PROGRESS_SECONDS change it.
/// A run stopped by SIGTERM or Ctrl-C says so and keeps its committed parts: the same command
/// resumes.
#[derive(Parser)]
#[command(name = "collisiongen", version, about, long_about, propagate_version = true, verbatim_doc_comment)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    Data(commands::data::DataArgs),
    Ingest(commands::ingest::IngestArgs),
    Regions(commands::regions::RegionsArgs),
    Render(commands::render::RenderArgs),
    Pdm(commands::pdm::PdmArgs),
    Prompt(commands::prompt::PromptArgs),
    Prompts(commands::prompt::PromptsArgs),
    Generate(commands::generate::GenerateArgs),
    Pool(commands::pool::PoolArgs),
    Step1(commands::pool::Step1Args),
    Realism(commands::realism::RealismArgs),
    Run(commands::run::RunArgs),
    Inspect(commands::inspect::InspectArgs),
    Vocab(commands::vocab::VocabArgs),
    Fit(commands::fit::FitArgs),
    Bench(commands::bench::BenchArgs),
    Rescore(rescore::RescoreArgs),
    Review(review::ReviewArgs),
    Cluster(commands::cluster_run::ClusterArgs),
}

fn main() {
    cpu::require_build_features();
    // Piped into `head`, a command should end quietly as Unix tools do, not panic on the
    // broken pipe: restore the default SIGPIPE action that Rust's runtime ignores.
    #[cfg(unix)]
    // SAFETY: called once at start-up, before any thread exists; SIG_DFL is a valid handler.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_env("COLLISIONGEN_LOG").unwrap_or_else(|_| "warn".into()),
        )
        .with_writer(std::io::stderr)
        .init();
    // A process of a multi-process run that loses a peer gets a panic from timely's network
    // thread; say what happened and stop at once rather than wait for a peer that is gone.
    let default_hook = std::panic::take_hook();
    std::panic::set_hook(Box::new(move |info| {
        let payload = info.payload();
        let message = payload
            .downcast_ref::<String>()
            .map(String::as_str)
            .or_else(|| payload.downcast_ref::<&str>().copied())
            .unwrap_or("");
        if message.starts_with("timely communication error") || interrupt::peer_lost() {
            // A peer that vanished was most often stopped by the scheduler that is stopping this
            // process too (scancel signals the tasks one after another): wait for that signal
            // briefly, so that every task of a cancelled job reports the signal, not the peer.
            // Panics of other threads meanwhile are consequences of the same loss: they wait.
            if !interrupt::mark_peer_lost() {
                loop {
                    std::thread::park();
                }
            }
            std::thread::sleep(interrupt::PEER_SIGNAL_GRACE);
            eprintln!(
                "error: lost the connection to another process of this run ({message}); stopping. \
                 Committed parts are kept: run the same command again to finish."
            );
            std::process::exit(3);
        }
        default_hook(info);
    }));
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Data(args) => commands::data::run(args),
        Command::Ingest(args) => commands::ingest::run(args),
        Command::Regions(args) => commands::regions::run(args),
        Command::Render(args) => commands::render::run(args),
        Command::Pdm(args) => commands::pdm::run(args),
        Command::Prompt(args) => commands::prompt::run(args),
        Command::Prompts(args) => commands::prompt::list(args),
        Command::Generate(args) => commands::generate::run(args),
        Command::Pool(args) => commands::pool::pool(args),
        Command::Step1(args) => commands::pool::step1(args),
        Command::Realism(args) => commands::realism::run(args),
        Command::Run(args) => commands::run::run(args),
        Command::Inspect(args) => commands::inspect::run(args),
        Command::Vocab(args) => commands::vocab::run(args),
        Command::Fit(args) => commands::fit::run(args),
        Command::Bench(args) => commands::bench::run(args),
        Command::Rescore(args) => rescore::run(args),
        Command::Review(args) => review::run(args),
        Command::Cluster(args) => commands::cluster_run::run(args),
    };
    if let Err(error) = result {
        eprintln!("error: {error:#}");
        std::process::exit(1);
    }
}
