//! `safefusion`: train the SafeFusion planner on a collisiongen output, evaluate planners the
//! NAVSIM way, and write the paper's tables.

use std::path::PathBuf;

use anyhow::{Context, Result};
use clap::{Parser, Subcommand};
use collisiongen_train::config::TrainConfig;
use collisiongen_train::data::{Vocabulary, load};
use collisiongen_train::eval::{evaluate_planners, read_evaluations, write_evaluations};
use collisiongen_train::experiment::{Ablation, ExperimentOptions, run_experiment};
use collisiongen_train::planners::{ConstantVelocity, Idm, Learned, PdmClosed, Planner};
use collisiongen_train::report::{ReportOptions, report, write};
use collisiongen_train::run::{TrainOptions, read_state, train};
use pdm::scorer::Formula;
use schemas::{Location, Output};

#[derive(Parser)]
#[command(
    name = "safefusion",
    version,
    about = "Train a Hydra-style planner on collisiongen's PDM score tensors and evaluate it",
    long_about = "Train a Hydra-style planner on collisiongen's PDM score tensors and evaluate it.\n\n\
        A typical session, on the output of `collisiongen run jobs/specs/demo.toml`:\n\n  \
        safefusion experiment --data out/demo-run --out out/safefusion\n\n\
        or step by step:\n\n  \
        safefusion train --data out/demo-run --config train/configs/cpu.toml --run out/runs/regular\n  \
        safefusion train --data out/demo-run --config train/configs/cpu.toml --run out/runs/safefusion \\\n      \
        --init out/runs/regular --set mixing.strategy='\"random\"' --set optim.epochs=4\n  \
        safefusion eval --data out/demo-run --out out/eval --learned out/runs/regular --learned out/runs/safefusion\n  \
        safefusion report out/eval --baseline learned:regular"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Train the learned scene generator on a collisiongen output's logs, or show a checkpoint.
    Generator(collisiongen_train::generator::cli::GeneratorArgs),
    /// Train (or fine-tune, or resume) one planner.
    Train {
        /// The collisiongen output to train on (a folder or an s3:// location).
        #[arg(long)]
        data: String,
        /// TOML configuration (defaults when omitted; see train/configs/).
        #[arg(long)]
        config: Option<PathBuf>,
        /// Run folder: checkpoint, config and training log go here.
        #[arg(long)]
        run: PathBuf,
        /// Override a configuration key, e.g. `--set optim.epochs=2`.
        #[arg(long = "set", value_name = "KEY=VALUE")]
        overrides: Vec<String>,
        /// Start from the weights of another run (fine-tuning).
        #[arg(long, conflicts_with = "resume")]
        init: Option<PathBuf>,
        /// Continue the run from its last checkpoint.
        #[arg(long)]
        resume: bool,
        /// Stop after this many steps (a checkpoint is left to `--resume` from).
        #[arg(long)]
        max_steps: Option<usize>,
    },
    /// Evaluate planners on the test splits: a Parquet part per planner under OUT/evaluations/.
    Eval {
        #[arg(long)]
        data: String,
        #[arg(long)]
        out: PathBuf,
        /// A trained run to evaluate (repeatable); named by its folder, or `NAME=RUN`.
        #[arg(long = "learned", value_name = "[NAME=]RUN")]
        learned: Vec<String>,
        /// Rule-based planners to evaluate beside them. `pdm_closed` is always evaluated: it is
        /// the pair's reference, and the report derives every total from its rows.
        #[arg(long, value_delimiter = ',', default_value = "pdm_closed,idm,constant_velocity")]
        baselines: Vec<String>,
        /// Splits to evaluate.
        #[arg(long, value_delimiter = ',', default_value = "test")]
        splits: Vec<String>,
        /// Scorer formula: navsim_v1_1, navsim_v1_0 or paper.
        #[arg(long, default_value = "navsim_v1_1", value_parser = Formula::parse)]
        scorer: Formula,
        /// Also score every scene as NAVSIM v2 evaluates it (EPDMS with v2's sub-scores and its
        /// human-penalty filter on logged scenes): the `epdms_*` columns and a table in REPORT.md.
        #[arg(long)]
        epdms: bool,
        /// At most this many scenes per dataset.
        #[arg(long)]
        limit: Option<usize>,
    },
    /// Write the paper's tables (Markdown) and a bar chart per column (PNG and SVG).
    Report {
        /// An `eval` output folder.
        eval: PathBuf,
        /// The regular-only planner whose NC = 0 / TTC = 0 scenes make Table V.
        #[arg(long)]
        baseline: Option<String>,
        /// Planners of Tables III–V and the charts, in this order (default: every planner
        /// evaluated, in the order they first appear).
        #[arg(long, value_delimiter = ',')]
        planners: Vec<String>,
        /// Planners of the mixing-ablation tables.
        #[arg(long, value_delimiter = ',')]
        ablations: Vec<String>,
        /// Pairs of planners to compare in the paper's total with a bootstrap 95 % interval.
        #[arg(long = "compare", value_name = "CANDIDATE=BASELINE")]
        compare: Vec<String>,
        /// Where to write REPORT.md and the charts (default: EVAL/report).
        #[arg(long)]
        out: Option<PathBuf>,
    },
    /// The paper's experiment end to end: regular-only planners, SafeFusion, ablations, eval, report.
    Experiment {
        #[arg(long)]
        data: String,
        #[arg(long)]
        out: PathBuf,
        #[arg(long)]
        config: Option<PathBuf>,
        #[arg(long = "set", value_name = "KEY=VALUE")]
        overrides: Vec<String>,
        /// The fine-tuning's [optim] and [mixing] (default: configs/finetune_cpu.toml, built in;
        /// configs/finetune_paper.toml has the paper's).
        #[arg(long)]
        finetune_config: Option<PathBuf>,
        /// Epochs of SafeFusion's fine-tuning and of each ablation (default: the fine-tune config's).
        #[arg(long)]
        finetune_epochs: Option<usize>,
        /// Seeds per planner (config seed, seed + 1, …): the tables give mean ± sd over them.
        #[arg(long, default_value_t = 3)]
        seeds: usize,
        /// How many of the seeds the mixing ablations are trained with.
        #[arg(long, default_value_t = 1)]
        ablation_seeds: usize,
        /// Skip the mixing ablations.
        #[arg(long, conflicts_with = "ablations")]
        no_ablations: bool,
        /// The mixing ablations to train, comma-separated (default: all four). Concatenate
        /// passes over D_C every epoch, so on a large D_C it takes far longer than the rest.
        #[arg(long, value_enum, value_delimiter = ',', value_name = "ABLATION,…")]
        ablations: Option<Vec<Ablation>>,
        /// Train the concatenate ablation for exactly N optimiser steps instead of the fine-tune's
        /// epochs: on the paper-scale D_C its 8 epochs are some 21,800 steps, hours on a CPU, and
        /// N = SafeFusion's steps compares the mixings at equal compute.
        #[arg(long, value_name = "N")]
        concatenate_steps: Option<usize>,
        /// Train every planner again. By default a planner whose run under OUT/runs holds a
        /// finished checkpoint of the same configuration, data and starting weights is reused,
        /// and an interrupted one is resumed, so a stopped experiment continues where it stopped.
        #[arg(long)]
        retrain: bool,
        /// Scorer formula: navsim_v1_1, navsim_v1_0 or paper.
        #[arg(long, default_value = "navsim_v1_1", value_parser = Formula::parse)]
        scorer: Formula,
        /// Also evaluate with NAVSIM v2's EPDMS (see `safefusion eval --epdms`).
        #[arg(long)]
        epdms: bool,
        /// Evaluate at most this many test scenes per dataset.
        #[arg(long)]
        eval_limit: Option<usize>,
    },
}

/// The fine-tuning settings `experiment` uses when given none.
const FINETUNE_CPU: &str = include_str!("../configs/finetune_cpu.toml");

fn config(path: &Option<PathBuf>, overrides: &[String]) -> Result<TrainConfig> {
    let base = match path {
        Some(p) => TrainConfig::load(p)?,
        None => TrainConfig::default(),
    };
    base.with_overrides(overrides)
}

fn open(data: &str) -> Result<Output> {
    let location = Location::parse(data).with_context(|| format!("--data {data}"))?;
    let output = Output::open(&location)?;
    output.read_manifest().with_context(|| {
        format!("--data {data} is not a collisiongen output: run `collisiongen run SPEC.toml --out {data}` first")
    })?;
    Ok(output)
}

fn main() {
    // Piped into `head`, `safefusion report` or `generator show` should end quietly as Unix
    // tools do, not panic on the broken pipe: restore the SIGPIPE default Rust's runtime ignores.
    #[cfg(unix)]
    // SAFETY: called once at start-up, before any thread exists; SIG_DFL is a valid handler.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
    if let Err(error) = run(Cli::parse()) {
        eprintln!("error: {error:#}");
        std::process::exit(1);
    }
}

fn run(cli: Cli) -> Result<()> {
    // Shown as COLLISIONGEN_PROGRESS asks: a bar on a terminal, plain lines in a log, or off.
    let progress = true;
    match cli.command {
        Command::Generator(args) => collisiongen_train::generator::cli::run(args)?,
        Command::Train { data, config: path, run, overrides, init, resume, max_steps } => {
            let config = if resume && path.is_none() && overrides.is_empty() {
                read_state(&run)?.config
            } else {
                config(&path, &overrides)?
            };
            let output = open(&data)?;
            let examples = load(&output, &config, &["train"], progress)?;
            for (id, reason) in examples.skipped.iter().take(5) {
                eprintln!("skipped {id}: {reason}");
            }
            let summary = train(
                &config,
                &examples,
                &TrainOptions {
                    run: &run,
                    data_location: data.clone(),
                    init: init.as_deref(),
                    resume,
                    stop_after: max_steps,
                    progress,
                },
            )?;
            println!(
                "trained {}: {} regular + {} collision scenes, {} steps in {:.1} s ({:.2} steps/s), loss {:.3} → {:.3}",
                run.display(),
                summary.counts.regular,
                summary.counts.collision,
                summary.steps,
                summary.seconds,
                summary.steps_per_second,
                summary.first_loss,
                summary.last_loss
            );
        }
        Command::Eval { data, out, learned, baselines, splits, scorer, epdms, limit } => {
            let output = open(&data)?;
            let mut models = Vec::new();
            for spec in &learned {
                let (name, run) = match spec.split_once('=') {
                    Some((n, r)) => (n.to_string(), PathBuf::from(r)),
                    None => {
                        let run = PathBuf::from(spec);
                        let name = run.file_name().map_or("learned".into(), |n| n.to_string_lossy().to_string());
                        (name, run)
                    }
                };
                let state = read_state(&run)?;
                let vocabulary = Vocabulary::load(&output, state.config.data.vocabulary_size)?;
                models.push(Learned::load(&run, &name, vocabulary)?);
            }
            let mut planners: Vec<&dyn Planner> = models.iter().map(|m| m as &dyn Planner).collect();
            for name in &baselines {
                planners.push(match name.as_str() {
                    "pdm_closed" => &PdmClosed,
                    "idm" => &Idm,
                    "constant_velocity" => &ConstantVelocity,
                    "" | "none" => continue,
                    other => anyhow::bail!("unknown baseline `{other}`: pdm_closed, idm or constant_velocity"),
                });
            }
            if !baselines.iter().any(|b| b == "pdm_closed") {
                planners.push(&PdmClosed);
            }
            let splits: Vec<&str> = splits.iter().map(String::as_str).collect();
            let summary = evaluate_planners(&output, &planners, &splits, scorer.config(), epdms, limit, progress)?;
            let files = write_evaluations(&out, &summary.rows)?;
            println!(
                "evaluated {} planners on {} scenes in {:.1} s ({} skipped); wrote {}",
                planners.len(),
                summary.scenes,
                summary.seconds,
                summary.skipped.len(),
                files.iter().map(|f| f.display().to_string()).collect::<Vec<_>>().join(", ")
            );
        }
        Command::Report { eval, baseline, planners, ablations, compare, out } => {
            let rows = read_evaluations(&eval)?;
            let comparisons = compare
                .iter()
                .map(|pair| {
                    pair.split_once('=')
                        .map(|(a, b)| (a.to_string(), b.to_string()))
                        .ok_or_else(|| anyhow::anyhow!("--compare {pair}: write it as CANDIDATE=BASELINE"))
                })
                .collect::<Result<Vec<_>>>()?;
            let result = report(
                &rows,
                &ReportOptions {
                    planners,
                    baseline: baseline.as_deref(),
                    ablations,
                    comparisons,
                    title: format!("Evaluation of {}", eval.display()),
                    settings: Vec::new(),
                },
            )?;
            let dir = out.unwrap_or_else(|| eval.join("report"));
            write(&dir, &result)?;
            print!("{}", result.markdown);
            eprintln!("wrote {}", dir.display());
        }
        Command::Experiment {
            data,
            out,
            config: path,
            overrides,
            finetune_config,
            finetune_epochs,
            seeds,
            ablation_seeds,
            no_ablations,
            ablations,
            concatenate_steps,
            retrain,
            scorer,
            epdms,
            eval_limit,
        } => {
            let config = config(&path, &overrides)?;
            let mut finetune = match &finetune_config {
                Some(path) => TrainConfig::load(path)?,
                None => TrainConfig::from_toml(FINETUNE_CPU, "configs/finetune_cpu.toml")?,
            };
            if let Some(epochs) = finetune_epochs {
                finetune.optim.epochs = epochs;
            }
            let report = run_experiment(&ExperimentOptions {
                data,
                out,
                config,
                finetune,
                seeds,
                ablation_seeds,
                ablations: match (no_ablations, ablations) {
                    (true, _) => Vec::new(),
                    (false, Some(chosen)) => chosen,
                    (false, None) => <Ablation as clap::ValueEnum>::value_variants().to_vec(),
                },
                scorer,
                epdms,
                eval_limit,
                retrain,
                concatenate_steps,
                progress,
            })?;
            print!("{}", std::fs::read_to_string(&report)?);
            eprintln!("wrote {}", report.display());
        }
    }
    Ok(())
}
