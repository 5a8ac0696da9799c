//! The `reviews` table of an output: every decision appended as its own part, the latest per
//! scenario counting, and the rejections `rescore` and `run` take out of `datasets`.

use std::collections::{BTreeMap, BTreeSet};

use anyhow::{Context, Result};
use schemas::store::IfPresent;
use schemas::{Decision, Output, ReviewRow, Table, latest_decisions};

/// The ids whose latest review is a rejection (empty when the run was never reviewed).
pub fn rejected(output: &Output) -> Result<BTreeSet<String>> {
    let rows = read(output)?;
    Ok(latest_decisions(&rows)
        .into_iter()
        .filter(|(_, row)| row.decision == Decision::Reject)
        .map(|(id, _)| id)
        .collect())
}

/// Every decision, in part order (parts are keyed by time, so this is the order they were made).
pub fn read(output: &Output) -> Result<Vec<ReviewRow>> {
    let mut rows = Vec::new();
    for part in output.list_parts(ReviewRow::NAME)? {
        rows.extend(output.read_part::<ReviewRow>(&part).with_context(|| format!("reading {part}"))?);
    }
    Ok(rows)
}

/// The decisions of a review session: what the table held at start and what was added since.
pub struct Decisions {
    rows: Vec<ReviewRow>,
}

impl Decisions {
    pub fn load(output: &Output) -> Result<Self> {
        Ok(Self { rows: read(output)? })
    }

    /// Appends one decision as a new part: a crash or a second reviewer never loses or
    /// overwrites one. The key begins with the time, so parts list in the order they were made.
    pub fn append(&mut self, output: &Output, row: ReviewRow) -> Result<()> {
        let digest = blake3::hash(format!("{}\0{}\0{}", row.scenario_id, row.reviewer, row.reason).as_bytes());
        let key = format!("{:013}-{}", row.decided_at_ms, &digest.to_hex()[..12]);
        output
            .commit_part(None, &key, std::slice::from_ref(&row), IfPresent::Replace)
            .with_context(|| format!("writing the decision on {}", row.scenario_id))?;
        self.rows.push(row);
        Ok(())
    }

    /// The latest decision per scenario.
    pub fn latest(&self) -> BTreeMap<String, &ReviewRow> {
        latest_decisions(&self.rows)
    }
}
