//! The paper's experiment end to end (§IV-D): train the regular-only planners, fine-tune
//! SafeFusion and its mixing ablations, evaluate everything with PDM-Closed, IDM and constant
//! velocity, and write the report.
//!
//! ```text
//! OUT/runs/seedS/regular_imitation       (1) D_R, imitation + distillation
//! OUT/runs/seedS/regular_distillation    (2) D_R, distillation only (the paper's Hydra-GT)
//! OUT/runs/seedS/safefusion              (3) (2) fine-tuned on D_R + D_C, random 10:1
//! OUT/runs/seedS/*_matched               (1), (2) continued on D_R for (3)'s number of steps
//! OUT/runs/seedS/ablation_*              (4) random 5:1 and 15:1, concatenate, accumulate
//! OUT/evaluations/                       one part per planner and seed
//! OUT/report/REPORT.md, bars_*.png and bars_*.svg
//! ```
//!
//! A run that already holds a finished checkpoint of the same configuration, data and starting
//! weights is reused, and an interrupted one resumed ([`Existing`]): a stopped experiment, or
//! one given another seed count or more ablations, trains only what it lacks. A fine-tune of a
//! planner trained again is trained again too.

use std::path::{Path, PathBuf};

use anyhow::Result;
use schemas::{Location, Output};

use crate::config::{MixingStrategy, TrainConfig};
use crate::data::{TrainingData, load};
use crate::eval::{evaluate_planners, write_evaluations};
use crate::planners::{ConstantVelocity, Idm, Learned, PdmClosed, Planner};
use crate::report::{ReportOptions, report, write};
use crate::run::{Existing, TrainOptions, TrainSummary, train};

pub struct ExperimentOptions {
    pub data: String,
    pub out: PathBuf,
    /// The regular-only planners' configuration (model, data, inference, their optimiser).
    pub config: TrainConfig,
    /// The fine-tuning's `[optim]` and `[mixing]` (SafeFusion, its ablations and the matched
    /// regular-only continuations); `configs/finetune_cpu.toml` by default.
    pub finetune: TrainConfig,
    /// Seeds: every planner is trained once per seed, starting at `config.seed`.
    pub seeds: usize,
    /// Seeds the mixing ablations are trained with (the first ones).
    pub ablation_seeds: usize,
    /// The mixing ablations to train (none: skip them).
    pub ablations: Vec<Ablation>,
    pub scorer: pdm::scorer::Formula,
    /// Also evaluate with NAVSIM v2's EPDMS.
    pub epdms: bool,
    /// Evaluate at most this many test scenes per dataset.
    pub eval_limit: Option<usize>,
    /// Train every planner again even where `OUT/runs` holds it already.
    pub retrain: bool,
    /// Train the concatenate ablation for exactly this many optimiser steps instead of the
    /// fine-tune's epochs (an epoch of it passes over all of D_C).
    pub concatenate_steps: Option<usize>,
    pub progress: bool,
}

/// One of the paper's mixing ablations (Tables VI and VII), each a fine-tune of Hydra-GT.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Ablation {
    /// Random sampling, 5 regular batches to 1 collision batch.
    #[value(name = "random_5")]
    Random5,
    /// Random sampling, 15:1.
    #[value(name = "random_15")]
    Random15,
    /// One shuffled set of D_R and D_C together (an epoch passes over both, so it takes
    /// |D_R ∪ D_C| / batch steps per epoch: by far the longest).
    Concatenate,
    /// 10 regular batches and 1 collision batch per optimiser step.
    Accumulate,
}

impl Ablation {
    /// Run name, mixing strategy, ratio (`None`: the fine-tune config's) and what the report says.
    fn plan(self) -> (&'static str, MixingStrategy, Option<f64>, &'static str) {
        match self {
            Ablation::Random5 => ("ablation_random_5", MixingStrategy::Random, Some(5.0), "random 5:1"),
            Ablation::Random15 => ("ablation_random_15", MixingStrategy::Random, Some(15.0), "random 15:1"),
            Ablation::Concatenate => ("ablation_concatenate", MixingStrategy::Concatenate, None, "concatenate"),
            Ablation::Accumulate => {
                ("ablation_accumulate", MixingStrategy::Accumulate, None, "accumulate 10 + 1 batches")
            }
        }
    }
}

struct Trained {
    /// `NAME@seedS`.
    name: String,
    run: PathBuf,
    summary: TrainSummary,
    what: String,
}

/// The names of the planners in the tables, without seeds.
const REGULAR_IMITATION: &str = "regular_imitation";
const REGULAR_DISTILLATION: &str = "regular_distillation";
const SAFEFUSION: &str = "safefusion";
const MATCHED: &str = "_matched";

pub fn run_experiment(options: &ExperimentOptions) -> Result<PathBuf> {
    let location = Location::parse(&options.data)?;
    let output = Output::open(&location)?;
    output.read_manifest().map_err(|e| {
        anyhow::anyhow!(
            "{e}: --data {} is not a collisiongen output; run `collisiongen run SPEC.toml` first",
            options.data
        )
    })?;
    anyhow::ensure!(options.seeds >= 1, "--seeds must be at least 1");
    let data = load(&output, &options.config, &["train"], options.progress)?;
    eprintln!(
        "training data: {} regular and {} collision scenes ({} skipped), {}-entry vocabulary",
        data.indices(crate::scenes::DatasetKind::Regular, "train").len(),
        data.indices(crate::scenes::DatasetKind::Collision, "train").len(),
        data.skipped.len(),
        data.vocabulary.len()
    );
    let mut trained: Vec<Trained> = Vec::new();
    for s in 0..options.seeds {
        let seed = options.config.seed + s as u64;
        let with_ablations = !options.ablations.is_empty() && s < options.ablation_seeds;
        trained.extend(train_seed(options, &data, seed, with_ablations)?);
    }
    evaluate_and_report(&output, &data, &trained, options)
}

/// Trains every planner of one seed under `OUT/runs/seedS/`.
fn train_seed(options: &ExperimentOptions, data: &TrainingData, seed: u64, ablations: bool) -> Result<Vec<Trained>> {
    let runs = options.out.join("runs").join(format!("seed{seed}"));
    let mut trained: Vec<Trained> = Vec::new();
    // Runs trained (not reused) by this invocation: a fine-tune of one of them is trained again too.
    let mut fresh: Vec<PathBuf> = Vec::new();
    let mut fit = |name: &str, config: &TrainConfig, init: Option<&Path>, what: String| -> Result<usize> {
        let run = runs.join(name);
        let base_is_fresh = init.is_some_and(|i| fresh.iter().any(|f| f == i));
        let existing =
            if options.retrain || base_is_fresh { Existing::Nothing } else { Existing::of(&run, config, data, init) };
        let summary = if let Existing::Finished(summary) = existing {
            eprintln!("reusing {name} (seed {seed}): {what}, already trained in {}", run.display());
            summary
        } else {
            let resume = if let Existing::Interrupted { step, total } = existing {
                eprintln!("resuming {name} (seed {seed}) at step {step} of {total}: {what}");
                true
            } else {
                eprintln!("training {name} (seed {seed}): {what}");
                false
            };
            fresh.push(run.clone());
            let options = TrainOptions {
                run: &run,
                data_location: options.data.clone(),
                init,
                resume,
                stop_after: None,
                progress: options.progress,
            };
            train(config, data, &options)?
        };
        eprintln!(
            "  {} steps in {:.1} s ({:.2} steps/s), loss {:.3} → {:.3}",
            summary.steps, summary.seconds, summary.steps_per_second, summary.first_loss, summary.last_loss
        );
        let steps = summary.steps;
        trained.push(Trained { name: crate::report::seeded(name, seed), run, summary, what });
        Ok(steps)
    };

    let regular_only = |imitation: bool| {
        let mut c = options.config.clone();
        c.seed = seed;
        c.model.imitation_head = imitation;
        c.mixing.strategy = MixingStrategy::RegularOnly;
        c
    };
    fit(REGULAR_IMITATION, &regular_only(true), None, "D_R only, imitation + distillation".into())?;
    fit(REGULAR_DISTILLATION, &regular_only(false), None, "D_R only, distillation (Hydra-GT)".into())?;
    // The fine-tunes keep their planner's model and data settings and take the fine-tune
    // configuration's optimiser and mixing.
    let finetune = |base: TrainConfig, strategy: MixingStrategy, ratio: f64, steps: usize| {
        let mut c = base;
        c.optim = options.finetune.optim.clone();
        c.optim.steps = steps;
        c.mixing = options.finetune.mixing.clone();
        c.mixing.strategy = strategy;
        c.mixing.ratio = ratio;
        c
    };
    let (mixing, ratio) = (options.finetune.mixing.strategy, options.finetune.mixing.ratio);
    let base = runs.join(REGULAR_DISTILLATION);
    let epochs = options.finetune.optim.epochs;
    let fused = fit(
        SAFEFUSION,
        &finetune(regular_only(false), mixing, ratio, options.finetune.optim.steps),
        Some(&base),
        format!("(2) fine-tuned on D_R + D_C, {mixing:?} {ratio}:1, {epochs} epochs"),
    )?;
    // Matched baselines: each regular-only planner continued on D_R alone for as many optimiser
    // steps as SafeFusion's fine-tune took, so that a gain cannot come from training longer.
    for (name, imitation) in [(REGULAR_IMITATION, true), (REGULAR_DISTILLATION, false)] {
        fit(
            &format!("{name}{MATCHED}"),
            &finetune(regular_only(imitation), MixingStrategy::RegularOnly, ratio, fused),
            Some(&runs.join(name)),
            format!(
                "({}) continued on D_R only for SafeFusion's {fused} fine-tune steps",
                if imitation { 1 } else { 2 }
            ),
        )?;
    }
    if ablations {
        let steps = options.finetune.optim.steps;
        for ablation in &options.ablations {
            let (name, strategy, ablation_ratio, what) = ablation.plan();
            let (steps, length) = match (ablation, options.concatenate_steps) {
                (Ablation::Concatenate, Some(n)) => (n, format!("{n} steps")),
                _ => (steps, format!("{epochs} epochs")),
            };
            let config = finetune(regular_only(false), strategy, ablation_ratio.unwrap_or(ratio), steps);
            fit(name, &config, Some(&base), format!("{what}, {length}"))?;
        }
    }
    Ok(trained)
}

fn evaluate_and_report(
    output: &Output,
    data: &TrainingData,
    trained: &[Trained],
    options: &ExperimentOptions,
) -> Result<PathBuf> {
    let learned: Vec<Learned> =
        trained.iter().map(|t| Learned::load(&t.run, &t.name, data.vocabulary.clone())).collect::<Result<_>>()?;
    let mut planners: Vec<&dyn Planner> = learned.iter().map(|l| l as &dyn Planner).collect();
    planners.extend([&PdmClosed as &dyn Planner, &Idm, &ConstantVelocity]);
    eprintln!("evaluating {} planners on the test splits", planners.len());
    let summary = evaluate_planners(
        output,
        &planners,
        &["test"],
        options.scorer.config(),
        options.epdms,
        options.eval_limit,
        options.progress,
    )?;
    eprintln!("  {} scenes in {:.1} s ({} skipped)", summary.scenes, summary.seconds, summary.skipped.len());
    write_evaluations(&options.out, &summary.rows)?;

    let learned_name = |name: &str| format!("learned:{name}");
    let matched = |name: &str| learned_name(&format!("{name}{MATCHED}"));
    let mut main: Vec<String> = vec![
        learned_name(REGULAR_IMITATION),
        matched(REGULAR_IMITATION),
        learned_name(REGULAR_DISTILLATION),
        matched(REGULAR_DISTILLATION),
        learned_name(SAFEFUSION),
    ];
    main.extend(["pdm_closed", "idm", "constant_velocity"].map(String::from));
    let mut ablations: Vec<String> = vec![matched(REGULAR_DISTILLATION), learned_name(SAFEFUSION)];
    for t in trained {
        let planner = crate::report::planner_of(&t.name);
        if planner.starts_with("ablation") && !ablations.contains(&learned_name(planner)) {
            ablations.push(learned_name(planner));
        }
    }
    let run_formula = output
        .read_manifest()?
        .config
        .pointer("/scorer/formula")
        .and_then(|v| v.as_str())
        .unwrap_or("navsim_v1_1")
        .to_string();
    let (c, f) = (&options.config, &options.finetune);
    let mut settings = vec![
        format!(
            "data: `{}` (digest {}); the planners score {} entries of vocabulary {}; the run's `scorer.formula` \
             is `{run_formula}` (the labels are its sub-scores)",
            options.data,
            data.digest,
            data.vocabulary.len(),
            data.vocabulary.vocabulary_id
        ),
        format!(
            "model: d_model {}, FFN {}, {} heads, {} decoder layer(s); {} agents, {} lanes × {} points; DDC's 0.5 \
             level labelled {:?}; selection weights NC {}, DAC {}, DDC {}",
            c.model.d_model,
            c.model.d_ffn,
            c.model.heads,
            c.model.decoder_layers,
            c.data.max_agents,
            c.data.max_polylines,
            c.data.points_per_polyline,
            c.data.ddc_half_level,
            c.inference.w_nc,
            c.inference.w_dac,
            c.inference.w_ddc
        ),
        format!(
            "regular-only training: AdamW lr {} → {} cosine, weight decay {}, batch {}, {} epochs",
            c.optim.learning_rate, c.optim.min_learning_rate, c.optim.weight_decay, c.optim.batch_size, c.optim.epochs
        ),
        format!(
            "fine-tuning: AdamW lr {} → {} cosine, weight decay {}, batch {}, {} epochs, {:?} {}:1; the `_matched` \
             planners continue their regular-only planner on D_R for as many steps as SafeFusion's fine-tune",
            f.optim.learning_rate,
            f.optim.min_learning_rate,
            f.optim.weight_decay,
            f.optim.batch_size,
            f.optim.epochs,
            f.mixing.strategy,
            f.mixing.ratio
        ),
        format!(
            "seeds: {} per planner from {} (ablations: {}); evaluation: {} test scenes, `safefusion eval --scorer {}`, \
             in {:.1} s",
            options.seeds,
            c.seed,
            if options.ablations.is_empty() { 0 } else { options.ablation_seeds.min(options.seeds) },
            summary.scenes,
            options.scorer,
            summary.seconds
        ),
    ];
    for t in trained {
        settings.push(format!(
            "`{}`: {} — {} regular / {} collision training scenes, {} steps in {:.1} s ({:.2} steps/s), loss {:.3} → {:.3}",
            t.name, t.what, t.summary.counts.regular, t.summary.counts.collision, t.summary.steps, t.summary.seconds,
            t.summary.steps_per_second, t.summary.first_loss, t.summary.last_loss
        ));
    }
    let safefusion = learned_name(SAFEFUSION);
    let result = report(
        &summary.rows,
        &ReportOptions {
            planners: main,
            baseline: Some(&matched(REGULAR_DISTILLATION)),
            ablations: if options.ablations.is_empty() { Vec::new() } else { ablations },
            comparisons: vec![
                (safefusion.clone(), matched(REGULAR_DISTILLATION)),
                (safefusion.clone(), learned_name(REGULAR_DISTILLATION)),
                (safefusion, "pdm_closed".to_string()),
            ],
            title: "SafeFusion on collisiongen data".into(),
            settings,
        },
    )?;
    let dir = options.out.join("report");
    write(&dir, &result)?;
    Ok(dir.join("REPORT.md"))
}

#[cfg(test)]
mod tests {
    use clap::ValueEnum;

    use super::*;

    #[test]
    fn ablations_parse_by_their_run_names_and_plan_their_mixing() {
        for &ablation in Ablation::value_variants() {
            let (run_name, strategy, ratio, _) = ablation.plan();
            let parsed = Ablation::from_str(run_name.trim_start_matches("ablation_"), false).unwrap();
            assert_eq!(parsed, ablation);
            match ablation {
                Ablation::Random5 => assert_eq!((strategy, ratio), (MixingStrategy::Random, Some(5.0))),
                Ablation::Random15 => assert_eq!((strategy, ratio), (MixingStrategy::Random, Some(15.0))),
                Ablation::Concatenate => assert_eq!((strategy, ratio), (MixingStrategy::Concatenate, None)),
                Ablation::Accumulate => assert_eq!((strategy, ratio), (MixingStrategy::Accumulate, None)),
            }
        }
        assert!(Ablation::from_str("random_10", false).is_err());
    }
}
