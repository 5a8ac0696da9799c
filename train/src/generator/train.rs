//! Training the generator: epochs of shuffled windows, AdamW with LCTGen's step schedule,
//! checkpoints with the config and data digest beside them (`learned::checkpoint`), resume,
//! and the training log.

use std::path::Path;
use std::time::Instant;

use anyhow::{Context, Result};
use burn::module::Module;
use burn::optim::{AdamWConfig, GradientsParams};
use rand_xoshiro::Xoshiro256PlusPlus;
use rand_xoshiro::rand_core::{RngCore, SeedableRng};
use schemas::GeneratorTrainingLogRow;

use learned::GeneratorConfig;
use learned::checkpoint::{CheckpointState, read_state};
use learned::examples::Example;
use learned::model::{Generator, Inputs};

use super::loss::{Targets, loss};

pub struct TrainOptions<'a> {
    pub checkpoint: &'a Path,
    pub data_location: String,
    pub data_digest: String,
    pub resume: bool,
    /// Stop after this many steps of this invocation, leaving a checkpoint to resume from.
    pub stop_after: Option<usize>,
    pub progress: bool,
}

pub struct TrainSummary {
    pub steps: usize,
    pub seconds: f64,
    pub first_loss: f64,
    pub last_loss: f64,
}

/// The batches of every epoch: the windows shuffled by a generator seeded by (seed, epoch).
pub fn schedule(config: &GeneratorConfig, windows: usize) -> Vec<(usize, Vec<usize>)> {
    let mut batches = Vec::new();
    for epoch in 0..config.optim.epochs {
        let mut order: Vec<usize> = (0..windows).collect();
        let mut rng =
            Xoshiro256PlusPlus::seed_from_u64(config.seed ^ (epoch as u64).wrapping_mul(0x9e37_79b9_7f4a_7c15));
        for i in (1..order.len()).rev() {
            order.swap(i, (rng.next_u64() % (i as u64 + 1)) as usize);
        }
        batches.extend(order.chunks(config.optim.batch_size).map(|c| (epoch, c.to_vec())));
    }
    batches
}

pub fn train(config: &GeneratorConfig, examples: &[Example], options: &TrainOptions) -> Result<TrainSummary> {
    anyhow::ensure!(!examples.is_empty(), "no training windows: the logs hold no 5 s window at 10 Hz with a region");
    let batches = schedule(config, examples.len());
    let total = batches.len();
    let device = crate::run::device().autodiff();
    let dir = options.checkpoint;
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    let mut model = Generator::new(&config.model, &device, config.seed);
    let mut optimiser =
        AdamWConfig::new().with_weight_decay(config.optim.weight_decay as f32).with_epsilon(1e-9).init();
    let mut start = 0usize;
    let mut log: Vec<GeneratorTrainingLogRow> = Vec::new();
    if options.resume {
        let state = read_state(dir)?;
        anyhow::ensure!(
            state.config == *config,
            "{}: the checkpoint was trained with another configuration; resume with the same one (see {}/config.toml)",
            dir.display(),
            dir.display()
        );
        anyhow::ensure!(
            state.data_digest == options.data_digest,
            "{}: the training windows changed since the checkpoint (digest {} → {}); start a new checkpoint",
            dir.display(),
            state.data_digest,
            options.data_digest
        );
        model = model.try_load_file(dir.join("model.bpk")).map_err(|e| anyhow::anyhow!("{e}"))?;
        optimiser = optimiser.load(dir.join("optimizer.bpk")).map_err(|e| anyhow::anyhow!("{e}"))?;
        start = state.step;
        log = read_log(dir)?.into_iter().filter(|r| (r.step as usize) < start).collect();
    }
    std::fs::write(dir.join("config.toml"), toml::to_string_pretty(config)?)?;

    let bar = if options.progress {
        progress::Progress::new("safefusion generator", None)
    } else {
        progress::Progress::off()
    };
    bar.stage_from("training", start as u64, total as u64, "steps");
    let started = Instant::now();
    let save = |model: &Generator, optimiser: &burn::optim::ModuleOptimizer, step: usize| -> Result<()> {
        model.clone().save_file(dir.join("model.bpk")).map_err(|e| anyhow::anyhow!("saving the model: {e}"))?;
        optimiser.save(dir.join("optimizer.bpk")).map_err(|e| anyhow::anyhow!("saving the optimiser: {e}"))?;
        let state = CheckpointState {
            step,
            total_steps: total,
            config: config.clone(),
            data_location: options.data_location.clone(),
            data_digest: options.data_digest.clone(),
            train_windows: examples.len(),
        };
        // The state is written last: a checkpoint without it is an interrupted save.
        let tmp = dir.join("state.json.tmp");
        std::fs::write(&tmp, serde_json::to_vec_pretty(&state)?)?;
        std::fs::rename(tmp, dir.join("state.json"))?;
        Ok(())
    };

    let end = options.stop_after.map_or(total, |n| (start + n).min(total));
    for (index, (epoch, batch)) in batches.iter().enumerate().take(end).skip(start) {
        let learning_rate = config.learning_rate(*epoch);
        let chosen: Vec<&Example> = batch.iter().map(|&i| &examples[i]).collect();
        let inputs = Inputs::of(&chosen.iter().map(|e| &e.inputs).collect::<Vec<_>>(), &config.model, &device);
        let targets = Targets::of(&chosen, &config.model, &device);
        let outputs = model.forward(inputs);
        let loss = loss(&outputs, &targets, &config.optim);
        let value = loss.total.clone().into_scalar::<f32>() as f64;
        anyhow::ensure!(value.is_finite(), "step {index}: the loss is {value}; lower optim.learning_rate");
        let terms: [f64; 7] = std::array::from_fn(|t| loss.terms[t].clone().into_scalar::<f32>() as f64);
        let grads = GradientsParams::from_grads(loss.total.backward(), &model);
        model = optimiser.step(learning_rate, model, grads);
        log.push(GeneratorTrainingLogRow {
            step: index as u32,
            epoch: *epoch as u32,
            learning_rate,
            loss: value,
            terms,
            elapsed_s: started.elapsed().as_secs_f64(),
        });
        bar.note(format!("epoch {} loss {value:.3}", epoch + 1));
        bar.inc(1);
        if (index + 1) % config.optim.checkpoint_every.max(1) == 0 && index + 1 < end {
            save(&model, &optimiser, index + 1)?;
            write_log(dir, &log)?;
        }
    }
    bar.finish();
    save(&model, &optimiser, end)?;
    write_log(dir, &log)?;
    Ok(TrainSummary {
        steps: end - start,
        seconds: started.elapsed().as_secs_f64(),
        first_loss: log.first().map_or(f64::NAN, |r| r.loss),
        last_loss: log.last().map_or(f64::NAN, |r| r.loss),
    })
}

const LOG_FILE: &str = "generator_training_log.parquet";

pub fn write_log(dir: &Path, rows: &[GeneratorTrainingLogRow]) -> Result<()> {
    let bytes = schemas::rows_to_parquet(rows)?;
    let tmp = dir.join(format!("{LOG_FILE}.tmp"));
    std::fs::write(&tmp, &bytes)?;
    std::fs::rename(tmp, dir.join(LOG_FILE))?;
    Ok(())
}

pub fn read_log(dir: &Path) -> Result<Vec<GeneratorTrainingLogRow>> {
    let path = dir.join(LOG_FILE);
    if !path.exists() {
        return Ok(Vec::new());
    }
    let bytes = std::fs::read(&path)?;
    Ok(schemas::rows_from_parquet(bytes::Bytes::from(bytes))?)
}
