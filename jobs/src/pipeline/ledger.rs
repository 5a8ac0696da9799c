//! What the workers of a run report: committed parts, errors, counts, and live progress.
//!
//! [`Progress`] is lock-free counters read by the display thread; [`Ledger`] is the rest,
//! behind a mutex, touched once per part.

use std::collections::BTreeMap;
use std::sync::Mutex;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::{Duration, Instant};

use schemas::manifest::TableSummary;
use schemas::store::{CommittedPart, IfPresent};
use schemas::{ErrorRow, Table};
use schemas::{Output, OutputError};

/// Live counters, aggregated over the workers of this process.
#[derive(Default)]
pub struct Progress {
    pub slots: AtomicU64,
    pub generated: AtomicU64,
    pub passed_step1: AtomicU64,
    /// Scenarios handed to step 2 (survivors and regular samples).
    pub queued: AtomicU64,
    /// Scenarios scored in this run, and those whose scores were found already committed.
    pub scored: AtomicU64,
    pub reused: AtomicU64,
    /// Scenarios with no scoring scene (an `errors` row each).
    pub failed: AtomicU64,
    pub kept: AtomicU64,
    pub trajectories: AtomicU64,
}

impl Progress {
    pub fn add(counter: &AtomicU64, n: u64) {
        counter.fetch_add(n, Ordering::Relaxed);
    }

    pub fn get(counter: &AtomicU64) -> u64 {
        counter.load(Ordering::Relaxed)
    }
}

/// Counts per dataset and origin (prompt set or log source).
#[derive(Debug, Default, Clone, Copy, serde::Serialize, serde::Deserialize)]
pub struct Counts {
    /// Slots whose striker the decoder could not realise on any region (an `errors` row each).
    pub unrealised: u64,
    pub candidates: u64,
    pub passed_step1: u64,
    pub scored: u64,
    pub kept: u64,
}

impl Counts {
    pub fn add(&mut self, other: &Counts) {
        self.unrealised += other.unrealised;
        self.candidates += other.candidates;
        self.passed_step1 += other.passed_step1;
        self.scored += other.scored;
        self.kept += other.kept;
    }
}

/// Kept collision scenarios of one intended impact sector, and how many of them the striker
/// touched there.
#[derive(Debug, Default, Clone, Copy, serde::Serialize, serde::Deserialize)]
pub struct SideCounts {
    pub kept: u64,
    pub hit_intended: u64,
}

/// Busy seconds and items of one stage, summed over workers.
#[derive(Debug, Default, Clone, Copy, serde::Serialize, serde::Deserialize)]
pub struct StageTime {
    pub seconds: f64,
    pub items: u64,
}

/// What one worker did; the workers' ledgers meet on worker 0 (across processes too, through
/// the dataflow), which merges them into the run's.
#[derive(Debug, Default, Clone, serde::Serialize, serde::Deserialize)]
pub struct Ledger {
    pub tables: BTreeMap<String, TableSummary>,
    pub parts_written: u64,
    pub parts_reused: u64,
    pub errors: Vec<ErrorRow>,
    pub counts: BTreeMap<(String, String), Counts>,
    /// Kept collision scenarios by intended sector.
    pub sides: BTreeMap<String, SideCounts>,
    pub stages: BTreeMap<String, StageTime>,
    /// Each worker's busy seconds in step 2, by worker index: how evenly the buckets spread.
    pub step2_busy_s_by_worker: BTreeMap<usize, f64>,
    /// Scenarios simulated, reused from stored rows, without a scoring scene; trajectories.
    pub scored: u64,
    pub reused: u64,
    /// Of the scenarios scored, those that took the ego's part (simulation and every sub-score
    /// but NC and TTC) from the scenario before with the same ego (`pdm::carry`).
    pub carried: u64,
    pub failed: u64,
    pub trajectories: u64,
    /// The first failure that stops the run (an output that cannot be written).
    pub fatal: Option<String>,
}

impl Ledger {
    pub fn counts(&mut self, dataset: &str, origin: &str) -> &mut Counts {
        self.counts.entry((dataset.to_string(), origin.to_string())).or_default()
    }

    pub fn time(&mut self, stage: &str, started: Instant, items: u64) {
        let entry = self.stages.entry(stage.to_string()).or_default();
        entry.seconds += started.elapsed().as_secs_f64();
        entry.items += items;
    }

    /// Adds another worker's ledger to this one.
    pub fn merge(&mut self, other: Ledger) {
        for (table, summary) in other.tables {
            let entry = self.tables.entry(table).or_insert_with(|| TableSummary { rows: 0, parts: Vec::new() });
            entry.rows += summary.rows;
            entry.parts.extend(summary.parts);
            entry.parts.sort();
        }
        self.parts_written += other.parts_written;
        self.parts_reused += other.parts_reused;
        self.errors.extend(other.errors);
        for (key, c) in other.counts {
            self.counts.entry(key).or_default().add(&c);
        }
        for (side, c) in other.sides {
            let entry = self.sides.entry(side).or_default();
            entry.kept += c.kept;
            entry.hit_intended += c.hit_intended;
        }
        for (stage, t) in other.stages {
            let entry = self.stages.entry(stage).or_default();
            entry.seconds += t.seconds;
            entry.items += t.items;
        }
        self.step2_busy_s_by_worker.extend(other.step2_busy_s_by_worker);
        self.scored += other.scored;
        self.reused += other.reused;
        self.carried += other.carried;
        self.failed += other.failed;
        self.trajectories += other.trajectories;
        if self.fatal.is_none() {
            self.fatal = other.fatal;
        }
    }

    /// Step 2's [`balance`] over the workers.
    pub fn step2_balance(&self) -> Option<f64> {
        balance(self.step2_busy_s_by_worker.values().copied())
    }

    fn record(&mut self, table: &str, key: String, rows: u64) {
        let summary =
            self.tables.entry(table.to_string()).or_insert_with(|| TableSummary { rows: 0, parts: Vec::new() });
        summary.rows += rows;
        summary.parts.push(key);
        summary.parts.sort();
    }
}

/// The workers' mean busy time over the busiest one's: 1 when every worker was busy alike, 1/W
/// when one of W workers did everything; `None` when none was busy.
pub fn balance(busy_s: impl IntoIterator<Item = f64>) -> Option<f64> {
    let busy: Vec<f64> = busy_s.into_iter().collect();
    let busiest = busy.iter().copied().fold(0.0, f64::max);
    (busiest > 0.0).then(|| busy.iter().sum::<f64>() / busy.len() as f64 / busiest)
}

/// Commits rows as part `key` of their table unless that part is already there (its key is a
/// digest of everything its rows depend on, so an existing one holds the same rows), and records
/// it in the ledger.
pub fn commit<T: Table>(
    output: &Output,
    ledger: &Mutex<Ledger>,
    partition: Option<&str>,
    key: &str,
    rows: &[T],
) -> Result<CommittedPart, OutputError> {
    let part = output.commit_part(partition, key, rows, IfPresent::Keep)?;
    let mut ledger = ledger.lock().expect("ledger lock");
    if part.written {
        ledger.parts_written += 1;
    } else {
        ledger.parts_reused += 1;
    }
    ledger.record(T::NAME, part.path.clone(), part.rows);
    Ok(part)
}

/// Shows the run's progress (a bar on a terminal, plain lines in a log) until `finished` is set:
/// step 1 over this process's slots, then step 2 over the scenarios handed to it.
pub fn display(progress: &Progress, shown: &progress::Progress, finished: &std::sync::atomic::AtomicBool) {
    let g = |c: &AtomicU64| Progress::get(c);
    shown.stage("step 1", g(&progress.slots), "slots");
    let mut in_step2 = false;
    loop {
        // Read `finished` first: the counts read after it are final when it is set.
        let last = finished.load(Ordering::Relaxed);
        let (slots, generated) = (g(&progress.slots), g(&progress.generated));
        let (queued, done) = (g(&progress.queued), g(&progress.scored) + g(&progress.reused) + g(&progress.failed));
        if !in_step2 {
            shown.note(format!("{} passed step 1", g(&progress.passed_step1)));
            shown.set(generated);
            if generated >= slots && (queued > 0 || last) {
                shown.finish();
                shown.stage("step 2", queued, "scenarios");
                in_step2 = true;
            }
        }
        if in_step2 {
            shown.set_total(queued);
            shown.note(format!("{} trajectories scored, {} kept", g(&progress.trajectories), g(&progress.kept)));
            shown.set(done);
        }
        if last {
            break;
        }
        std::thread::sleep(Duration::from_millis(200));
    }
    shown.finish();
}
