//! `safefusion generator`: train the paper's learned scene generator (LCTGen) on the real logs.

use std::path::PathBuf;

use anyhow::{Context, Result};
use clap::{Args, Subcommand};
use learned::GeneratorConfig;
use learned::examples::{Split, window_set};
use schemas::{LaneRow, SceneRow, lanes_by_map};

/// The learned scene generator: train it on real log windows, show a checkpoint.
///
/// The generator is LCTGen's network in burn (an MCG map encoder over the region's lane
/// vectors, agent queries from z, a generative transformer, lane / mixture / motion heads).
/// Trained here, it decodes a collisiongen run's background agents with
///   collisiongen run SPEC --set generator.decoder=learned --set generator.checkpoint=DIR
/// (the ego and the intended striker stay the lane decoder's), and
///   collisiongen realism OUT --learned DIR
/// compares it with the lane decoder and a naive baseline on the windows it never saw.
#[derive(Args)]
#[command(verbatim_doc_comment)]
pub struct GeneratorArgs {
    #[command(subcommand)]
    pub command: GeneratorCommand,
}

#[derive(Subcommand)]
pub enum GeneratorCommand {
    Train(TrainArgs),
    Show(ShowArgs),
}

/// Train the generator on the 5 s windows of OUT's logged scenes.
///
/// Reads `scenes` and `lanes` of OUT (any run or ingest output). Every 10 Hz scene is cut into
/// 5 s windows every data.stride_steps steps, each seen from up to data.viewpoints vehicles
/// observed throughout it, encoded into z as `realism` encodes them and paired with the region
/// around its ego; the logged vehicles are the targets. Scenes of data.held_out_fold (of
/// data.folds, the folds `realism` deals) are left out. Training is deterministic for a seed,
/// checkpoints every optim.checkpoint_every steps and resumes with --resume; each step is a row
/// of DIR/generator_training_log.parquet.
///
/// Configs: operators/learned/configs/cpu.toml (the default: trains on two cores within 30
/// minutes), operators/learned/configs/lctgen.toml (LCTGen's sizes, for a GPU: build with
/// --features cuda), operators/learned/configs/tiny.toml (seconds).
///
/// Example: safefusion generator train out/demo-run --checkpoint out/generator
#[derive(Args)]
#[command(verbatim_doc_comment)]
pub struct TrainArgs {
    pub out: String,
    /// Where the checkpoint goes (created).
    #[arg(long)]
    pub checkpoint: PathBuf,
    /// A generator config (TOML); every key it leaves out takes the default of cpu.toml.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Continue the checkpoint's run from its last saved step (same config and windows).
    #[arg(long)]
    pub resume: bool,
    /// Stop after this many steps, leaving a checkpoint to resume from.
    #[arg(long)]
    pub stop_after: Option<usize>,
}

/// Print a checkpoint's configuration, progress and last losses.
#[derive(Args)]
pub struct ShowArgs {
    pub checkpoint: PathBuf,
}

pub fn run(args: GeneratorArgs) -> Result<()> {
    match args.command {
        GeneratorCommand::Train(args) => train(args),
        GeneratorCommand::Show(args) => show(args),
    }
}

fn config_of(path: Option<&PathBuf>) -> Result<GeneratorConfig> {
    match path {
        Some(path) => {
            let text = std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
            GeneratorConfig::from_toml(&text).with_context(|| format!("{}", path.display()))
        }
        None => Ok(GeneratorConfig::default()),
    }
}

fn train(args: TrainArgs) -> Result<()> {
    let config = config_of(args.config.as_ref())?;
    let output = schemas::Output::open_text(&args.out)?;
    let scenes = output.read_table::<SceneRow>().context("reading scenes (run `collisiongen ingest` first)")?;
    let lanes = lanes_by_map(output.read_table::<LaneRow>()?);
    let started = std::time::Instant::now();
    let set = window_set(&scenes, &lanes, &config.data, &config.model, Split::Train);
    let held_out = window_set(&scenes, &lanes, &config.data, &config.model, Split::HeldOut);
    let agents: usize = set.examples.iter().map(|e| e.targets.iter().flatten().count()).sum();
    eprintln!(
        "{} training windows ({} agent targets) from {} scenes, {} held-out windows (fold {} of {}); {} windows had no region; cut in {:.1}s",
        set.examples.len(),
        agents,
        scenes.len(),
        held_out.examples.len(),
        config.data.held_out_fold.map_or("none".to_string(), |f| f.to_string()),
        config.data.folds,
        set.windows_without_region,
        started.elapsed().as_secs_f64()
    );
    let options = super::train::TrainOptions {
        checkpoint: &args.checkpoint,
        data_location: args.out.clone(),
        data_digest: set.digest.clone(),
        resume: args.resume,
        stop_after: args.stop_after,
        progress: true,
    };
    let summary = super::train::train(&config, &set.examples, &options)?;
    println!(
        "trained {} steps in {:.1}s ({:.2} steps/s): loss {:.3} → {:.3}; checkpoint {}",
        summary.steps,
        summary.seconds,
        summary.steps as f64 / summary.seconds.max(1e-9),
        summary.first_loss,
        summary.last_loss,
        args.checkpoint.display()
    );
    Ok(())
}

fn show(args: ShowArgs) -> Result<()> {
    let state = learned::checkpoint::read_state(&args.checkpoint)?;
    let log = super::train::read_log(&args.checkpoint)?;
    println!("checkpoint {}: step {} of {}", args.checkpoint.display(), state.step, state.total_steps);
    println!("trained on {} windows of {} (digest {})", state.train_windows, state.data_location, state.data_digest);
    println!("{}", toml::to_string_pretty(&state.config)?);
    let columns: Vec<&str> = ["epoch", "steps", "loss"].into_iter().chain(schemas::GENERATOR_LOSS_COLUMNS).collect();
    println!("{}", columns.join("  "));
    let epochs = log.iter().map(|r| r.epoch).max().map_or(0, |e| e + 1);
    for epoch in 0..epochs {
        let rows: Vec<_> = log.iter().filter(|r| r.epoch == epoch).collect();
        let n = rows.len().max(1) as f64;
        let mut row = vec![(epoch + 1).to_string(), rows.len().to_string()];
        row.push(format!("{:.3}", rows.iter().map(|r| r.loss).sum::<f64>() / n));
        for t in 0..schemas::GENERATOR_LOSS_COLUMNS.len() {
            row.push(format!("{:.3}", rows.iter().map(|r| r.terms[t]).sum::<f64>() / n));
        }
        let cells: Vec<String> = row.iter().zip(&columns).map(|(v, c)| format!("{v:>w$}", w = c.len())).collect();
        println!("{}", cells.join("  "));
    }
    Ok(())
}
