//! The planner's training mechanics on synthetic examples: gradient coverage, a falling loss,
//! checkpoints that round-trip, and resume.

use std::collections::HashSet;

use burn::module::{Module, ModuleVisitor, Param, ParamId};
use burn::optim::{AdamWConfig, GradientsParams};
use burn::tensor::{Device, Tensor};
use collisiongen_train::batch::{batch, vocabulary};
use collisiongen_train::config::{MixingStrategy, TrainConfig};
use collisiongen_train::data::{Example, TrainingData, Vocabulary};
use collisiongen_train::features::{AGENT_FEATURES, POINT_FEATURES, Tokens};
use collisiongen_train::loss::loss;
use collisiongen_train::model::Planner;
use collisiongen_train::planners::Learned;
use collisiongen_train::run::{Existing, TrainOptions, load_planner, read_log, train};
use collisiongen_train::scenes::{DatasetKind, Member};

const K: usize = 12;

fn small_config() -> TrainConfig {
    let mut c = TrainConfig::default();
    c.model.d_model = 16;
    c.model.d_ffn = 32;
    c.model.heads = 2;
    c.model.head_hidden = 16;
    c.model.imitation_head = true;
    c.data.vocabulary_size = K;
    c.data.max_agents = 4;
    c.data.max_polylines = 3;
    c.data.points_per_polyline = 4;
    c.optim.batch_size = 4;
    c.optim.epochs = 2;
    c.optim.checkpoint_every = 3;
    c.mixing.strategy = MixingStrategy::Random;
    c.mixing.ratio = 2.0;
    c
}

/// Deterministic pseudo-random examples whose labels depend on the inputs.
fn examples(config: &TrainConfig, n: usize) -> Vec<Example> {
    let mut state = 12345u64;
    let mut next = move || {
        state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        ((state >> 33) as f64 / (1u64 << 31) as f64) as f32
    };
    let d = &config.data;
    (0..n)
        .map(|i| {
            let dataset = if i % 3 == 2 { DatasetKind::Collision } else { DatasetKind::Regular };
            let agents: Vec<f32> = (0..d.max_agents * AGENT_FEATURES).map(|_| next() * 2.0 - 1.0).collect();
            let lanes: Vec<f32> =
                (0..d.max_polylines * d.points_per_polyline * POINT_FEATURES).map(|_| next()).collect();
            let mut ego = [0.0f32; 8];
            ego[0] = next();
            ego[5] = 1.0;
            let labels: Vec<f32> = (0..6 * K)
                .map(|j| if (j % K) as f32 / K as f32 > agents[0] * 0.5 + 0.25 { 1.0 } else { 0.0 })
                .collect();
            let mut imitation = vec![0.0f32; K];
            imitation[i % K] = 1.0;
            Example {
                member: Member {
                    scenario_id: format!("{i:04}"),
                    dataset,
                    split: "train".into(),
                    origin: "synthetic".into(),
                },
                tokens: Tokens {
                    agents,
                    agent_padding: (0..d.max_agents).map(|a| a == d.max_agents - 1).collect(),
                    lanes,
                    lane_padding: (0..d.max_polylines).map(|_| false).collect(),
                    ego,
                },
                labels,
                imitation: (dataset == DatasetKind::Regular).then_some(imitation),
            }
        })
        .collect()
}

fn synthetic_vocabulary() -> Vocabulary {
    Vocabulary {
        vocabulary_id: "synthetic".into(),
        entries: (0..K as u32).collect(),
        poses: (0..K)
            .map(|e| std::array::from_fn(|t| [0.5 * (t + 1) as f64, 0.05 * e as f64 * t as f64, 0.01 * e as f64]))
            .collect(),
    }
}

fn data(config: &TrainConfig, n: usize) -> TrainingData {
    TrainingData {
        vocabulary: synthetic_vocabulary(),
        examples: examples(config, n),
        skipped: Vec::new(),
        digest: "d".into(),
    }
}

struct ParamIds(Vec<ParamId>);

impl ModuleVisitor for ParamIds {
    fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<D>>) {
        self.0.push(param.id);
    }
}

#[test]
fn gradients_reach_every_parameter() {
    let config = small_config();
    let device = Device::flex().autodiff();
    let model = Planner::new(&config.model, &device, config.seed);
    let data = data(&config, 8);
    let refs: Vec<&Example> = data.examples.iter().collect();
    let batch = batch(&refs, K, &config.data, &device);
    let outputs = model.forward(batch.inputs.clone(), vocabulary(&data.vocabulary.poses, &device));
    let loss = loss(&outputs, &batch, &config.optim, 1.0);
    let grads = GradientsParams::from_grads(loss.total.backward(), &model);
    let mut ids = ParamIds(Vec::new());
    model.visit(&mut ids);
    assert!(ids.0.len() > 40, "the planner has {} parameter tensors", ids.0.len());
    let unique: HashSet<ParamId> = ids.0.iter().copied().collect();
    assert_eq!(unique.len(), ids.0.len());
    assert_eq!(grads.len(), ids.0.len(), "some parameters got no gradient");
}

#[test]
fn the_loss_falls_on_a_fixed_batch() {
    let config = small_config();
    let device = Device::flex().autodiff();
    let mut model = Planner::new(&config.model, &device, config.seed);
    let mut optimiser = AdamWConfig::new().init();
    let data = data(&config, 8);
    let refs: Vec<&Example> = data.examples.iter().collect();
    let batch = batch(&refs, K, &config.data, &device);
    let vocab = vocabulary(&data.vocabulary.poses, &device);
    let mut losses = Vec::new();
    for _ in 0..40 {
        let outputs = model.forward(batch.inputs.clone(), vocab.clone());
        let l = loss(&outputs, &batch, &config.optim, 1.0);
        losses.push(l.total.clone().into_scalar::<f32>());
        let grads = GradientsParams::from_grads(l.total.backward(), &model);
        model = optimiser.step(3e-3, model, grads);
    }
    assert!(losses.iter().all(|l| l.is_finite()));
    assert!(losses[39] < 0.6 * losses[0], "loss {} → {}", losses[0], losses[39]);
}

fn predictions(planner: &Learned, data: &TrainingData) -> Vec<f32> {
    let refs: Vec<&Tokens> = data.examples.iter().take(4).map(|e| &e.tokens).collect();
    let (metric, imitation) = planner.logits(&refs);
    metric.into_iter().chain(imitation.unwrap_or_default()).collect()
}

#[test]
fn a_checkpoint_round_trips_to_identical_predictions() {
    let dir = tempfile::tempdir().unwrap();
    let config = small_config();
    let data = data(&config, 12);
    let device = Device::flex();
    let model = Planner::new(&config.model, &device, config.seed);
    let path = dir.path().join("model.bpk");
    model.clone().save_file(&path).unwrap();
    let loaded = Planner::new(&config.model, &device, config.seed).load_file(&path);
    let vocab = vocabulary(&data.vocabulary.poses, &device);
    let refs: Vec<&Tokens> = data.examples.iter().take(4).map(|e| &e.tokens).collect();
    let inputs = collisiongen_train::batch::inputs(&refs, &config.data, &device);
    let a = model.forward(inputs.clone(), vocab.clone()).metric_logits.into_data().try_to_vec::<f32>().unwrap();
    let b = loaded.forward(inputs, vocab).metric_logits.into_data().try_to_vec::<f32>().unwrap();
    assert_eq!(a, b);

    // Through a training run: the checkpoint it leaves predicts what its own model predicted.
    let run = dir.path().join("run");
    let options = TrainOptions {
        run: &run,
        data_location: "synthetic".into(),
        init: None,
        resume: false,
        stop_after: None,
        progress: false,
    };
    let summary = train(&config, &data, &options).unwrap();
    assert!(summary.steps > 3);
    let (first, state) = load_planner(&run, &device).unwrap();
    let (second, _) = load_planner(&run, &device).unwrap();
    let p1 = Learned::new("a", first, state.clone(), data.vocabulary.clone(), config.inference.clone(), device.clone());
    let p2 = Learned::new("b", second, state, data.vocabulary.clone(), config.inference.clone(), device.clone());
    assert_eq!(predictions(&p1, &data), predictions(&p2, &data));
}

#[test]
fn a_resumed_run_continues_where_it_stopped() {
    let dir = tempfile::tempdir().unwrap();
    let config = small_config();
    let data = data(&config, 12);
    let options = |run| TrainOptions {
        run,
        data_location: "synthetic".into(),
        init: None,
        resume: false,
        stop_after: None,
        progress: false,
    };

    let straight = dir.path().join("straight");
    let full = train(&config, &data, &options(&straight)).unwrap();

    let cut = dir.path().join("cut");
    let first = train(&config, &data, &TrainOptions { stop_after: Some(4), ..options(&cut) }).unwrap();
    assert_eq!(first.steps, 4);
    assert_eq!(collisiongen_train::run::read_state(&cut).unwrap().step, 4);
    // What `safefusion experiment` finds there: this run, interrupted at step 4.
    assert!(matches!(
        Existing::of(&cut, &config, &data, None),
        Existing::Interrupted { step: 4, total } if total == full.steps
    ));
    let resumed = train(&config, &data, &TrainOptions { resume: true, ..options(&cut) }).unwrap();
    assert_eq!(resumed.steps, full.steps - 4);
    match Existing::of(&cut, &config, &data, None) {
        Existing::Finished(summary) => {
            assert_eq!((summary.steps, summary.counts), (full.steps, full.counts));
            assert!(summary.seconds > 0.0 && summary.last_loss == read_log(&cut).unwrap().last().unwrap().loss);
        }
        _ => panic!("a finished run is reusable"),
    }
    // Not this run: another seed, other starting weights, other data.
    let reseeded = TrainConfig { seed: config.seed + 1, ..config.clone() };
    assert!(matches!(Existing::of(&cut, &reseeded, &data, None), Existing::Nothing));
    assert!(matches!(Existing::of(&cut, &config, &data, Some(&straight)), Existing::Nothing));
    let other_data = TrainingData {
        vocabulary: data.vocabulary.clone(),
        examples: data.examples.clone(),
        skipped: Vec::new(),
        digest: "another".into(),
    };
    assert!(matches!(Existing::of(&cut, &config, &other_data, None), Existing::Nothing));
    assert!(matches!(Existing::of(&dir.path().join("none"), &config, &data, None), Existing::Nothing));

    let log = read_log(&cut).unwrap();
    let straight_log = read_log(&straight).unwrap();
    assert_eq!(log.len(), full.steps);
    assert_eq!(log.iter().map(|r| r.step as usize).collect::<Vec<_>>(), (0..full.steps).collect::<Vec<_>>());
    // The resumed steps see the same batches, learning rates and (up to float reassociation in
    // the parallel kernels) the same losses as the uninterrupted run.
    for (a, b) in log.iter().zip(&straight_log) {
        assert_eq!((a.epoch, &a.batch_source, a.learning_rate), (b.epoch, &b.batch_source, b.learning_rate));
        assert!((a.loss - b.loss).abs() < 1e-3 * b.loss.abs().max(1.0), "step {}: {} vs {}", a.step, a.loss, b.loss);
    }
    let device = Device::flex();
    let (m1, state) = load_planner(&cut, &device).unwrap();
    let (m2, _) = load_planner(&straight, &device).unwrap();
    let p1 = Learned::new("a", m1, state.clone(), data.vocabulary.clone(), config.inference.clone(), device.clone());
    let p2 = Learned::new("b", m2, state, data.vocabulary.clone(), config.inference.clone(), device.clone());
    for (a, b) in predictions(&p1, &data).iter().zip(predictions(&p2, &data)) {
        assert!((a - b).abs() < 1e-3, "{a} vs {b}");
    }
}

#[test]
fn a_seeded_planner_is_the_same_whatever_runs_beside_it() {
    let config = small_config();
    let device = Device::flex();
    let data = data(&config, 4);
    let vocab = vocabulary(&data.vocabulary.poses, &device);
    let refs: Vec<&Tokens> = data.examples.iter().map(|e| &e.tokens).collect();
    let inputs = collisiongen_train::batch::inputs(&refs, &config.data, &device);
    let logits = |seed: u64| {
        let model = Planner::new(&config.model, &device, seed);
        model.forward(inputs.clone(), vocab.clone()).metric_logits.into_data().try_to_vec::<f32>().unwrap()
    };
    // Other threads initialise planners meanwhile; the seeded draws must not interleave with theirs.
    let noise = std::thread::spawn(move || {
        for seed in 0..20 {
            Planner::new(&small_config().model, &Device::flex(), seed);
        }
    });
    let first = logits(7);
    let again = logits(7);
    noise.join().unwrap();
    assert_eq!(first, again);
    assert_ne!(first, logits(8));
}
