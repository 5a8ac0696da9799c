//! The batch schedule of a training run: which dataset each batch comes from, its examples and
//! its loss weight (the paper's algorithm 1 and its ablations).
//!
//! Decision (`docs/spec/hydra.md` §9.4): "batch ratio 10:1" is read as sampling probabilities for `random`
//! (p_R = r/(r+1), p_C = 1/(r+1)) and as batch counts for `accumulate` (r regular batches and
//! one collision batch per optimiser step). An epoch is one pass over the regular training set
//! (both sets for `concatenate`); a dataset that runs out is reshuffled and drawn again.
//!
//! The schedule is a pure function of the configuration, the set sizes and the seed, so a
//! resumed run skips the steps it has done and continues with the same batches.

use rand_xoshiro::Xoshiro256PlusPlus;
use rand_xoshiro::rand_core::{RngCore, SeedableRng};

use crate::config::{MixingConfig, MixingStrategy};
use crate::scenes::DatasetKind;

/// One batch of a step.
#[derive(Debug, Clone, PartialEq)]
pub struct ScheduledBatch {
    pub source: Source,
    /// Indices into the examples.
    pub examples: Vec<usize>,
    /// The loss weight w_R or w_C (1 for a concatenated batch).
    pub weight: f64,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Source {
    Dataset(DatasetKind),
    /// `concatenate`: a batch drawn from both sets together.
    Both,
}

impl Source {
    pub fn name(self) -> &'static str {
        match self {
            Source::Dataset(d) => d.name(),
            Source::Both => "mixed",
        }
    }
}

/// The batches whose gradients make one optimiser step.
#[derive(Debug, Clone, PartialEq)]
pub struct Step {
    pub epoch: usize,
    pub batches: Vec<ScheduledBatch>,
}

/// Draws indices without replacement, reshuffling when a pass ends.
struct Cycle {
    items: Vec<usize>,
    order: Vec<usize>,
    at: usize,
}

impl Cycle {
    fn new(items: Vec<usize>) -> Self {
        Self { order: items.clone(), items, at: usize::MAX }
    }
    fn take(&mut self, n: usize, rng: &mut Xoshiro256PlusPlus) -> Vec<usize> {
        let mut out = Vec::with_capacity(n);
        while out.len() < n && !self.items.is_empty() {
            if self.at >= self.order.len() {
                self.order = self.items.clone();
                shuffle(&mut self.order, rng);
                self.at = 0;
            }
            out.push(self.order[self.at]);
            self.at += 1;
        }
        out
    }
}

/// Fisher–Yates with the run's generator.
fn shuffle(items: &mut [usize], rng: &mut Xoshiro256PlusPlus) {
    for i in (1..items.len()).rev() {
        let j = (rng.next_u64() % (i as u64 + 1)) as usize;
        items.swap(i, j);
    }
}

fn unit(rng: &mut Xoshiro256PlusPlus) -> f64 {
    (rng.next_u64() >> 11) as f64 / (1u64 << 53) as f64
}

/// Every step of a run.
pub fn schedule(
    mixing: &MixingConfig,
    regular: &[usize],
    collision: &[usize],
    batch_size: usize,
    epochs: usize,
    seed: u64,
) -> anyhow::Result<Vec<Step>> {
    anyhow::ensure!(!regular.is_empty(), "the regular training set is empty: nothing to train on");
    let needs_collision = mixing.strategy != MixingStrategy::RegularOnly;
    anyhow::ensure!(
        !needs_collision || !collision.is_empty(),
        "mixing.strategy = {:?} needs collision training scenes, and D_C has none",
        mixing.strategy
    );
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed ^ 0x5afe_f051_0000_0000);
    let mut regular_cycle = Cycle::new(regular.to_vec());
    let mut collision_cycle = Cycle::new(collision.to_vec());
    let regular_batches = regular.len().div_ceil(batch_size);
    let dataset = |kind: DatasetKind, examples: Vec<usize>| ScheduledBatch {
        source: Source::Dataset(kind),
        weight: match kind {
            DatasetKind::Regular => mixing.regular_weight,
            DatasetKind::Collision => mixing.collision_weight,
        },
        examples,
    };
    let mut steps = Vec::new();
    for epoch in 0..epochs {
        match mixing.strategy {
            MixingStrategy::RegularOnly => {
                for _ in 0..regular_batches {
                    let b = dataset(DatasetKind::Regular, regular_cycle.take(batch_size, &mut rng));
                    steps.push(Step { epoch, batches: vec![b] });
                }
            }
            MixingStrategy::Random => {
                let p_regular = mixing.ratio / (mixing.ratio + 1.0);
                let total = (regular_batches as f64 / p_regular).round() as usize;
                for _ in 0..total {
                    let b = if unit(&mut rng) < p_regular {
                        dataset(DatasetKind::Regular, regular_cycle.take(batch_size, &mut rng))
                    } else {
                        dataset(DatasetKind::Collision, collision_cycle.take(batch_size, &mut rng))
                    };
                    steps.push(Step { epoch, batches: vec![b] });
                }
            }
            MixingStrategy::Concatenate => {
                let mut both: Vec<usize> = regular.iter().chain(collision).copied().collect();
                shuffle(&mut both, &mut rng);
                for chunk in both.chunks(batch_size) {
                    let b = ScheduledBatch { source: Source::Both, examples: chunk.to_vec(), weight: 1.0 };
                    steps.push(Step { epoch, batches: vec![b] });
                }
            }
            MixingStrategy::Accumulate => {
                let per_step = mixing.ratio.round().max(1.0) as usize;
                for _ in 0..regular_batches.div_ceil(per_step) {
                    let mut batches: Vec<ScheduledBatch> = (0..per_step)
                        .map(|_| dataset(DatasetKind::Regular, regular_cycle.take(batch_size, &mut rng)))
                        .collect();
                    batches.push(dataset(DatasetKind::Collision, collision_cycle.take(batch_size, &mut rng)));
                    steps.push(Step { epoch, batches });
                }
            }
        }
    }
    Ok(steps)
}

/// A run's steps: `optim.epochs` of the schedule, or exactly `optim.steps` of it (the epochs
/// repeated as the schedule draws them, then cut; the matched baselines take SafeFusion's
/// step count this way).
pub fn run_schedule(
    config: &crate::config::TrainConfig,
    regular: &[usize],
    collision: &[usize],
) -> anyhow::Result<Vec<Step>> {
    let of = |epochs: usize| schedule(&config.mixing, regular, collision, config.optim.batch_size, epochs, config.seed);
    match config.optim.steps {
        0 => of(config.optim.epochs),
        wanted => {
            let per_epoch = of(1)?.len().max(1);
            let mut steps = of(wanted.div_ceil(per_epoch))?;
            steps.truncate(wanted);
            Ok(steps)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn count(steps: &[Step], kind: DatasetKind) -> usize {
        steps.iter().flat_map(|s| &s.batches).filter(|b| b.source == Source::Dataset(kind)).count()
    }

    fn config(strategy: MixingStrategy, ratio: f64) -> MixingConfig {
        MixingConfig { strategy, ratio, regular_weight: 1.0, collision_weight: 2.0 }
    }

    #[test]
    fn random_mixing_draws_the_configured_proportions() {
        let regular: Vec<usize> = (0..3200).collect();
        let collision: Vec<usize> = (3200..3600).collect();
        for ratio in [5.0, 10.0, 15.0] {
            let steps = schedule(&config(MixingStrategy::Random, ratio), &regular, &collision, 8, 10, 1).unwrap();
            let (r, c) = (count(&steps, DatasetKind::Regular), count(&steps, DatasetKind::Collision));
            let share = c as f64 / (r + c) as f64;
            let expected = 1.0 / (ratio + 1.0);
            // 4000+ draws: three standard deviations is under 1.5 points.
            assert!((share - expected).abs() < 0.015, "ratio {ratio}: collision share {share}, expected {expected}");
            assert!(steps.iter().flat_map(|s| &s.batches).all(|b| match b.source {
                Source::Dataset(DatasetKind::Collision) => b.weight == 2.0 && b.examples.iter().all(|&i| i >= 3200),
                _ => b.weight == 1.0 && b.examples.iter().all(|&i| i < 3200),
            }));
        }
    }

    #[test]
    fn accumulation_steps_hold_ratio_regular_batches_and_one_collision_batch() {
        let regular: Vec<usize> = (0..400).collect();
        let collision: Vec<usize> = (400..450).collect();
        let steps = schedule(&config(MixingStrategy::Accumulate, 10.0), &regular, &collision, 4, 2, 3).unwrap();
        assert_eq!(steps.len(), 20);
        for step in &steps {
            assert_eq!(step.batches.len(), 11);
            let collision_batches =
                step.batches.iter().filter(|b| b.source == Source::Dataset(DatasetKind::Collision)).count();
            assert_eq!(collision_batches, 1);
        }
    }

    #[test]
    fn concatenation_visits_every_example_once_per_epoch() {
        let regular: Vec<usize> = (0..37).collect();
        let collision: Vec<usize> = (37..50).collect();
        let steps = schedule(&config(MixingStrategy::Concatenate, 10.0), &regular, &collision, 8, 1, 3).unwrap();
        let mut seen: Vec<usize> = steps.iter().flat_map(|s| &s.batches).flat_map(|b| b.examples.clone()).collect();
        seen.sort();
        assert_eq!(seen, (0..50).collect::<Vec<_>>());
    }

    #[test]
    fn regular_only_never_draws_a_collision_scene_and_schedules_are_seeded() {
        let regular: Vec<usize> = (0..30).collect();
        let steps = schedule(&config(MixingStrategy::RegularOnly, 10.0), &regular, &[], 8, 3, 5).unwrap();
        assert_eq!(steps.len(), 12);
        assert_eq!(count(&steps, DatasetKind::Collision), 0);
        let again = schedule(&config(MixingStrategy::RegularOnly, 10.0), &regular, &[], 8, 3, 5).unwrap();
        assert_eq!(steps, again);
        let other = schedule(&config(MixingStrategy::RegularOnly, 10.0), &regular, &[], 8, 3, 6).unwrap();
        assert_ne!(steps, other);
        assert!(schedule(&config(MixingStrategy::Random, 10.0), &regular, &[], 8, 1, 5).is_err());
    }

    #[test]
    fn a_step_count_takes_exactly_that_many_steps_of_the_epoch_schedule() {
        let mut config = crate::config::TrainConfig::default();
        config.mixing = self::config(MixingStrategy::RegularOnly, 10.0);
        config.optim.batch_size = 4;
        let regular: Vec<usize> = (0..10).collect();
        let by_epochs = run_schedule(&config, &regular, &[]).unwrap();
        assert_eq!(by_epochs.len(), 3 * config.optim.epochs, "10 scenes in batches of 4: 3 steps an epoch");
        config.optim.steps = 40;
        let by_steps = run_schedule(&config, &regular, &[]).unwrap();
        assert_eq!(by_steps.len(), 40);
        assert_eq!(by_steps[..by_epochs.len()], by_epochs[..], "the same batches, continued");
    }
}
