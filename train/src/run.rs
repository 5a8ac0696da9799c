//! A training run: the batch schedule, AdamW with cosine annealing, the training log,
//! checkpoints with the config and data digest beside them, and resume.
//!
//! ```text
//! RUN/
//!   config.toml             the resolved configuration
//!   checkpoint/model.bpk    burnpack: the planner's parameters
//!   checkpoint/optimizer.bpk  AdamW's moments
//!   checkpoint/state.json   step, data digest, vocabulary, where the weights started from
//!   training_log.parquet    one row per optimiser step (`schemas::TrainingLogRow`)
//! ```

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, Result};
use burn::module::Module;
use burn::optim::{AdamWConfig, GradientsAccumulator, GradientsParams};
use burn::tensor::Device;
use schemas::TrainingLogRow;
use serde::{Deserialize, Serialize};

use crate::batch::{batch, vocabulary};
use crate::config::TrainConfig;
use crate::data::{Example, TrainingData};
use crate::loss::loss;
use crate::mixing::Step;
use crate::model::Planner;
use crate::scenes::DatasetKind;

/// What sits beside a checkpoint's weights.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CheckpointState {
    /// Optimiser steps taken.
    pub step: usize,
    pub total_steps: usize,
    pub config: TrainConfig,
    /// The data the run trained on: its location and [`crate::data::data_digest`].
    pub data_location: String,
    pub data_digest: String,
    pub vocabulary_id: String,
    pub vocabulary_entries: Vec<u32>,
    /// The run whose weights this one started from (`--init`), if any.
    pub initialised_from: Option<String>,
    pub train_examples: TrainCounts,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct TrainCounts {
    pub regular: usize,
    pub collision: usize,
}

pub fn checkpoint_dir(run: &Path) -> PathBuf {
    run.join("checkpoint")
}

pub fn read_state(run: &Path) -> Result<CheckpointState> {
    let path = checkpoint_dir(run).join("state.json");
    let text = std::fs::read_to_string(&path)
        .with_context(|| format!("{} has no checkpoint (no {}): train it first", run.display(), path.display()))?;
    serde_json::from_str(&text).with_context(|| format!("{} is not a checkpoint state", path.display()))
}

/// The planner of a run's checkpoint, on `device`.
pub fn load_planner(run: &Path, device: &Device) -> Result<(Planner, CheckpointState)> {
    let state = read_state(run)?;
    let planner = Planner::for_loading(&state.config.model, device)
        .try_load_file(checkpoint_dir(run).join("model.bpk"))
        .map_err(|e| anyhow::anyhow!("{}: {e}", run.display()))?;
    Ok((planner, state))
}

/// The training device: the `cuda` feature selects GPU 0, otherwise burn's `flex` CPU backend.
pub fn device() -> Device {
    #[cfg(feature = "cuda")]
    {
        Device::cuda(0)
    }
    #[cfg(not(feature = "cuda"))]
    {
        Device::flex()
    }
}

pub struct TrainOptions<'a> {
    pub run: &'a Path,
    pub data_location: String,
    /// Start from this run's weights (fine-tuning).
    pub init: Option<&'a Path>,
    pub resume: bool,
    /// Stop after this many steps of this invocation, leaving a checkpoint to resume from.
    pub stop_after: Option<usize>,
    pub progress: bool,
}

/// What a run directory already holds for a configuration: `safefusion experiment` reuses a
/// finished run and resumes an interrupted one instead of training it again.
pub enum Existing {
    /// Nothing usable: no checkpoint, or one of another configuration, data or starting point.
    Nothing,
    /// A checkpoint part-way through this very run: resume it.
    Interrupted { step: usize, total: usize },
    /// This very run, finished; the summary is rebuilt from its training log.
    Finished(TrainSummary),
}

impl Existing {
    /// What `run` holds for `config` on `data`, started from `init`'s weights.
    ///
    /// "This very run" means the same resolved configuration (seed and step count included), the
    /// same data digest and the same `--init` path; the schedule is a pure function of those, so
    /// the finished checkpoint is what training again would write.
    pub fn of(run: &Path, config: &TrainConfig, data: &TrainingData, init: Option<&Path>) -> Existing {
        let Ok(state) = read_state(run) else { return Existing::Nothing };
        let same = state.config == *config
            && state.data_digest == data.digest
            && state.vocabulary_entries == data.vocabulary.entries
            && state.initialised_from == init.map(|p| p.display().to_string());
        if !same || state.step > state.total_steps {
            return Existing::Nothing;
        }
        if state.step < state.total_steps {
            return Existing::Interrupted { step: state.step, total: state.total_steps };
        }
        let Ok(log) = read_log(run) else { return Existing::Nothing };
        if log.len() != state.total_steps {
            return Existing::Nothing;
        }
        // A resumed run's elapsed time restarts at each resume: sum the pieces.
        let mut seconds = 0.0;
        let mut last = 0.0;
        for row in &log {
            if row.elapsed_s < last {
                seconds += last;
            }
            last = row.elapsed_s;
        }
        seconds += last;
        Existing::Finished(TrainSummary {
            steps: log.len(),
            seconds,
            steps_per_second: log.len() as f64 / seconds.max(1e-9),
            first_loss: log.first().map_or(f64::NAN, |r| r.loss),
            last_loss: log.last().map_or(f64::NAN, |r| r.loss),
            counts: state.train_examples,
        })
    }
}

pub struct TrainSummary {
    pub steps: usize,
    pub seconds: f64,
    pub steps_per_second: f64,
    pub first_loss: f64,
    pub last_loss: f64,
    pub counts: TrainCounts,
}

pub fn train(config: &TrainConfig, data: &TrainingData, options: &TrainOptions) -> Result<TrainSummary> {
    let regular = data.indices(DatasetKind::Regular, "train");
    let collision = data.indices(DatasetKind::Collision, "train");
    let counts = TrainCounts { regular: regular.len(), collision: collision.len() };
    let steps = crate::mixing::run_schedule(config, &regular, &collision)?;
    let total = steps.len();
    let device = device().autodiff();

    std::fs::create_dir_all(checkpoint_dir(options.run))?;
    let mut model = Planner::new(&config.model, &device, config.seed);
    let mut optimiser = AdamWConfig::new().with_weight_decay(config.optim.weight_decay as f32).init();
    let mut start = 0usize;
    let mut log: Vec<TrainingLogRow> = Vec::new();
    let mut initialised_from = options.init.map(|p| p.display().to_string());
    if options.resume {
        let state = read_state(options.run)?;
        anyhow::ensure!(
            state.config == *config,
            "{}: the checkpoint was trained with another configuration; resume with the same one (see {}/config.toml)",
            options.run.display(),
            options.run.display()
        );
        anyhow::ensure!(
            state.data_digest == data.digest,
            "{}: the data changed since the checkpoint (digest {} → {}); start a new run",
            options.run.display(),
            state.data_digest,
            data.digest
        );
        let dir = checkpoint_dir(options.run);
        model = model.try_load_file(dir.join("model.bpk")).map_err(|e| anyhow::anyhow!("{e}"))?;
        optimiser = optimiser.load(dir.join("optimizer.bpk")).map_err(|e| anyhow::anyhow!("{e}"))?;
        start = state.step;
        initialised_from = state.initialised_from;
        log = read_log(options.run)?.into_iter().filter(|r| (r.step as usize) < start).collect();
    } else if let Some(init) = options.init {
        let state = read_state(init)?;
        anyhow::ensure!(
            state.config.model == config.model,
            "--init {}: its model sizes differ from this config's [model]",
            init.display()
        );
        anyhow::ensure!(
            state.vocabulary_entries == data.vocabulary.entries,
            "--init {}: it was trained on another vocabulary subset",
            init.display()
        );
        model = model
            .try_load_file(checkpoint_dir(init).join("model.bpk"))
            .map_err(|e| anyhow::anyhow!("--init {}: {e}", init.display()))?;
    }
    std::fs::write(options.run.join("config.toml"), toml::to_string_pretty(config)?)?;

    let vocabulary = vocabulary(&data.vocabulary.poses, &device);
    let k = data.vocabulary.len();
    let bar = if options.progress { progress::Progress::new("safefusion", None) } else { progress::Progress::off() };
    bar.stage_from("training", start as u64, total as u64, "steps");
    let started = Instant::now();
    let save = |model: &Planner, optimiser: &burn::optim::ModuleOptimizer, step: usize| -> Result<()> {
        let dir = checkpoint_dir(options.run);
        model.clone().save_file(dir.join("model.bpk")).map_err(|e| anyhow::anyhow!("saving the model: {e}"))?;
        optimiser.save(dir.join("optimizer.bpk")).map_err(|e| anyhow::anyhow!("saving the optimiser: {e}"))?;
        let state = CheckpointState {
            step,
            total_steps: total,
            config: config.clone(),
            data_location: options.data_location.clone(),
            data_digest: data.digest.clone(),
            vocabulary_id: data.vocabulary.vocabulary_id.clone(),
            vocabulary_entries: data.vocabulary.entries.clone(),
            initialised_from: initialised_from.clone(),
            train_examples: counts,
        };
        // The state is written last: a checkpoint without it is an interrupted save.
        let tmp = dir.join("state.json.tmp");
        std::fs::write(&tmp, serde_json::to_vec_pretty(&state)?)?;
        std::fs::rename(tmp, dir.join("state.json"))?;
        Ok(())
    };

    let end = options.stop_after.map_or(total, |n| (start + n).min(total));
    for (index, step) in steps.iter().enumerate().take(end).skip(start) {
        let learning_rate = config.learning_rate(index, total);
        let (next, row) = train_step(model, &mut optimiser, step, data, &vocabulary, k, config, learning_rate, &device);
        model = next;
        let row = TrainingLogRow { step: index as u32, elapsed_s: started.elapsed().as_secs_f64(), ..row };
        bar.note(format!("loss {:.3}", row.loss));
        bar.inc(1);
        log.push(row);
        if (index + 1) % config.optim.checkpoint_every.max(1) == 0 && index + 1 < end {
            save(&model, &optimiser, index + 1)?;
            write_log(options.run, &log)?;
        }
    }
    bar.finish();
    save(&model, &optimiser, end)?;
    write_log(options.run, &log)?;
    let seconds = started.elapsed().as_secs_f64();
    let done = end - start;
    Ok(TrainSummary {
        steps: done,
        seconds,
        steps_per_second: done as f64 / seconds.max(1e-9),
        first_loss: log.first().map_or(f64::NAN, |r| r.loss),
        last_loss: log.last().map_or(f64::NAN, |r| r.loss),
        counts,
    })
}

/// One optimiser step: every batch's gradient summed, then AdamW.
#[allow(clippy::too_many_arguments)]
fn train_step(
    model: Planner,
    optimiser: &mut burn::optim::ModuleOptimizer,
    step: &Step,
    data: &TrainingData,
    vocabulary: &burn::tensor::Tensor<2>,
    k: usize,
    config: &TrainConfig,
    learning_rate: f64,
    device: &Device,
) -> (Planner, TrainingLogRow) {
    let mut accumulator = GradientsAccumulator::new();
    let (mut total_loss, mut heads) = (0.0f64, [0.0f64; 7]);
    for scheduled in &step.batches {
        let examples: Vec<&Example> = scheduled.examples.iter().map(|&i| &data.examples[i]).collect();
        let batch = batch(&examples, k, &config.data, device);
        let outputs = model.forward(batch.inputs.clone(), vocabulary.clone());
        let loss = loss(&outputs, &batch, &config.optim, scheduled.weight);
        total_loss += loss.total.clone().into_scalar::<f32>() as f64 / step.batches.len() as f64;
        for (h, value) in loss.heads.iter().enumerate() {
            heads[h] += value.clone().into_scalar::<f32>() as f64 / step.batches.len() as f64;
        }
        let grads = GradientsParams::from_grads(loss.total.backward(), &model);
        accumulator.accumulate(&model, grads);
    }
    let model = optimiser.step(learning_rate, model, accumulator.grads());
    let source = match step.batches.as_slice() {
        [only] => only.source.name().to_string(),
        _ => "mixed".to_string(),
    };
    let row = TrainingLogRow {
        step: 0,
        epoch: step.epoch as u32,
        batch_source: source,
        learning_rate,
        loss: total_loss,
        loss_heads: heads,
        elapsed_s: 0.0,
    };
    (model, row)
}

pub fn write_log(run: &Path, rows: &[TrainingLogRow]) -> Result<()> {
    let bytes = schemas::rows_to_parquet(rows)?;
    let tmp = run.join("training_log.parquet.tmp");
    std::fs::write(&tmp, &bytes)?;
    std::fs::rename(tmp, run.join("training_log.parquet"))?;
    Ok(())
}

pub fn read_log(run: &Path) -> Result<Vec<TrainingLogRow>> {
    let path = run.join("training_log.parquet");
    if !path.exists() {
        return Ok(Vec::new());
    }
    let bytes = std::fs::read(&path)?;
    Ok(schemas::rows_from_parquet(bytes::Bytes::from(bytes))?)
}
