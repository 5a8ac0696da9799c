//! Which worker scores which step-2 bucket.
//!
//! Routing a bucket to worker `bucket % peers` balances the number of buckets, not their cost:
//! a bucket of regular samples (dense logged traffic) costs about three times a bucket of as
//! many generated candidates, and a candidate that shares its ego's start with the one scored
//! before it costs about a quarter (`pdm::carry`). On small pools the worker that drew the
//! costlier half then scores alone at the end. So once step 1 is done everywhere, each worker
//! broadcasts what its buckets hold ([`BucketLoad`]), every worker sums the same loads and
//! computes the same [`assign`]ment (largest expected cost first, each to the least loaded
//! worker), and the jobs travel to their bucket's worker.
//!
//! The assignment only moves work between workers: a bucket is still scored whole by one
//! worker, so its parts, and every row, are the same whatever the topology.

use std::collections::{BTreeMap, BTreeSet};

use serde::{Deserialize, Serialize};

use super::step2::{Job, JobKind};

/// Step 2's expected cost of a candidate scored afresh, in units of a candidate scored on the
/// ego part carried from the one before (`pdm bench`: about 7 against 2 µs per proposal).
const CANDIDATE_AFRESH_COST: u64 = 4;
/// A candidate whose ego's start repeats one already in its bucket.
const CANDIDATE_CARRIED_COST: u64 = 1;
/// A regular sample: a logged scene with all its agents. Estimated, not timed alone: a
/// 600-candidate pool whose 2,526 scenarios were 1,955 regular samples took 17.0 µs of worker
/// time per trajectory, which with its candidates at about 7.5 puts the samples near 20.
const REGULAR_COST: u64 = 11;

/// What one worker holds of a bucket: the jobs and, for the candidates, their egos' starts
/// (all of a start's candidates come from its region's step-1 shard, so from one worker).
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct BucketLoad {
    pub bucket: u32,
    pub candidates: u64,
    pub distinct_starts: u64,
    pub regular: u64,
}

impl BucketLoad {
    /// The expected cost in the units above.
    pub fn cost(&self) -> u64 {
        self.distinct_starts * CANDIDATE_AFRESH_COST
            + (self.candidates - self.distinct_starts) * CANDIDATE_CARRIED_COST
            + self.regular * REGULAR_COST
    }

    fn add(&mut self, other: &BucketLoad) {
        self.candidates += other.candidates;
        self.distinct_starts += other.distinct_starts;
        self.regular += other.regular;
    }
}

/// The loads of the buckets among `jobs` (one worker's), by bucket.
pub fn loads_of<'a>(jobs: impl IntoIterator<Item = &'a Job>) -> Vec<BucketLoad> {
    let mut loads: BTreeMap<u32, (BucketLoad, BTreeSet<u64>)> = BTreeMap::new();
    for job in jobs {
        let (load, starts) = loads.entry(job.bucket).or_default();
        load.bucket = job.bucket;
        match job.kind {
            JobKind::Collision { .. } => {
                load.candidates += 1;
                starts.insert(job.start);
            }
            JobKind::Regular { .. } => load.regular += 1,
        }
    }
    loads
        .into_values()
        .map(|(mut load, starts)| {
            load.distinct_starts = starts.len() as u64;
            load
        })
        .collect()
}

/// The worker of each bucket in `loads` (every worker's, in any order): buckets by expected
/// cost, largest first (ties by number), each to the worker with the least cost so far (ties
/// to the lowest index). The greedy rule's largest load exceeds the smallest by at most one
/// bucket's cost.
pub fn assign(loads: &[BucketLoad], peers: usize) -> BTreeMap<u32, usize> {
    let mut summed: BTreeMap<u32, BucketLoad> = BTreeMap::new();
    for load in loads {
        summed.entry(load.bucket).or_insert_with(|| BucketLoad { bucket: load.bucket, ..Default::default() }).add(load);
    }
    let mut order: Vec<(u64, u32)> = summed.values().map(|load| (load.cost(), load.bucket)).collect();
    order.sort_by(|a, b| b.0.cmp(&a.0).then(a.1.cmp(&b.1)));
    let mut worker_costs = vec![0u64; peers.max(1)];
    let mut owners = BTreeMap::new();
    for (cost, bucket) in order {
        let (worker, _) =
            worker_costs.iter().enumerate().min_by_key(|&(index, &c)| (c, index)).expect("at least one worker");
        worker_costs[worker] += cost;
        owners.insert(bucket, worker);
    }
    owners
}

#[cfg(test)]
mod tests {
    use super::*;

    fn candidate(bucket: u32, slot: u32, start: u64) -> Job {
        Job { bucket, kind: JobKind::Collision { slot }, start }
    }

    fn regular(bucket: u32, sample: u32) -> Job {
        Job { bucket, kind: JobKind::Regular { sample }, start: 0 }
    }

    #[test]
    fn loads_count_repeated_starts_as_carried() {
        let jobs = [candidate(3, 0, 7), candidate(3, 1, 7), candidate(3, 2, 9), regular(3, 0), regular(5, 1)];
        let loads = loads_of(&jobs);
        assert_eq!(loads.len(), 2);
        assert_eq!(loads[0], BucketLoad { bucket: 3, candidates: 3, distinct_starts: 2, regular: 1 });
        assert_eq!(loads[0].cost(), 2 * CANDIDATE_AFRESH_COST + CANDIDATE_CARRIED_COST + REGULAR_COST);
        assert_eq!(loads[1].cost(), REGULAR_COST);
    }

    #[test]
    fn assignment_balances_cost_not_bucket_numbers() {
        // Modulo routing would give worker 0 buckets 0 and 2 (two regular samples each) and
        // worker 1 buckets 1 and 3 (one candidate each).
        let jobs = [regular(0, 0), regular(0, 1), candidate(1, 0, 1), regular(2, 2), regular(2, 3), candidate(3, 1, 2)];
        let owners = assign(&loads_of(&jobs), 2);
        let cost_of = |worker: usize| -> u64 {
            loads_of(&jobs).iter().filter(|l| owners[&l.bucket] == worker).map(BucketLoad::cost).sum()
        };
        assert_eq!(owners.len(), 4);
        assert_ne!(owners[&0], owners[&2]);
        assert_eq!(cost_of(0), cost_of(1));
    }

    #[test]
    fn assignment_is_the_same_from_every_worker_and_bounded_by_one_bucket() {
        let jobs: Vec<Job> = (0..400u32)
            .map(|i| {
                let bucket = (i.wrapping_mul(2_654_435_761) >> 26) % 64;
                if i % 5 == 0 { regular(bucket, i) } else { candidate(bucket, i, u64::from(i / 3)) }
            })
            .collect();
        // Two workers hold the jobs of different starts (a start's candidates come from one
        // step-1 shard) and report partial loads of the same buckets; each receives both
        // reports, in either order.
        let held_by = |worker: u64| loads_of(jobs.iter().filter(move |j| j.start % 2 == worker));
        let first_then_second: Vec<BucketLoad> = held_by(0).into_iter().chain(held_by(1)).collect();
        let second_then_first: Vec<BucketLoad> = held_by(1).into_iter().chain(held_by(0)).collect();
        let whole = loads_of(&jobs);
        for peers in [1, 2, 3, 16] {
            let owners = assign(&whole, peers);
            assert_eq!(owners.len(), whole.len());
            let mut costs = vec![0u64; peers];
            for load in &whole {
                costs[owners[&load.bucket]] += load.cost();
            }
            let largest_bucket = whole.iter().map(BucketLoad::cost).max().unwrap();
            let (lo, hi) = (*costs.iter().min().unwrap(), *costs.iter().max().unwrap());
            assert!(hi - lo <= largest_bucket, "{peers} workers: {costs:?}");
            assert_eq!(assign(&first_then_second, peers), owners, "{peers} workers");
            assert_eq!(assign(&second_then_first, peers), owners, "{peers} workers");
        }
        assert_eq!(assign(&whole, 2), assign(&whole.iter().rev().cloned().collect::<Vec<_>>(), 2));
    }
}
