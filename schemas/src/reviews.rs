//! `reviews`: a person's verdict on a scenario, from `collisiongen review`.
//!
//! The table is append-only: every decision is one more row in one more part (written
//! atomically), never an edit, so that several reviewers and restarts lose nothing. The decision
//! that counts for a scenario is its latest ([`latest_decisions`]); `rescore` drops a rejected
//! member from `datasets` and leaves every other member's split as it was.

use std::collections::BTreeMap;
use std::sync::Arc;

use arrow::array::{ArrayRef, Int64Array, StringArray};
use arrow::datatypes::{DataType, Field, Schema, SchemaRef};
use serde::{Deserialize, Serialize};

use crate::arrays::Columns;
use crate::{RecordBatch, SchemaError, Table};

/// What a reviewer decided.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Decision {
    /// The scenario shows what its prompt asked for: it stays in its dataset.
    Accept,
    /// It does not: `rescore` removes it from `datasets`.
    Reject,
}

impl Decision {
    pub fn name(self) -> &'static str {
        match self {
            Decision::Accept => "accept",
            Decision::Reject => "reject",
        }
    }

    pub fn parse(name: &str) -> Option<Self> {
        [Decision::Accept, Decision::Reject].into_iter().find(|d| d.name() == name)
    }
}

/// One decision (`reviews`).
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct ReviewRow {
    /// The scenario decided on: a candidate's `scenario_id` or a regular sample's `sample_id`.
    pub scenario_id: String,
    pub decision: Decision,
    /// Why, in the reviewer's words (empty when none was given).
    pub reason: String,
    /// Who decided, as they named themselves.
    pub reviewer: String,
    /// When, in milliseconds since the Unix epoch (UTC).
    pub decided_at_ms: i64,
}

/// The decision that counts for each scenario: the latest; at the same millisecond the later
/// row in `rows` order (parts are read in key order, and a part's key begins with its time).
pub fn latest_decisions(rows: &[ReviewRow]) -> BTreeMap<String, &ReviewRow> {
    let mut latest: BTreeMap<String, &ReviewRow> = BTreeMap::new();
    for row in rows {
        match latest.get(&row.scenario_id) {
            Some(kept) if kept.decided_at_ms > row.decided_at_ms => {}
            _ => {
                latest.insert(row.scenario_id.clone(), row);
            }
        }
    }
    latest
}

impl Table for ReviewRow {
    const NAME: &'static str = "reviews";
    fn schema() -> SchemaRef {
        Arc::new(Schema::new(vec![
            Field::new("scenario_id", DataType::Utf8, false),
            Field::new("decision", DataType::Utf8, false),
            Field::new("reason", DataType::Utf8, false),
            Field::new("reviewer", DataType::Utf8, false),
            Field::new("decided_at_ms", DataType::Int64, false),
        ]))
    }
    fn to_batch(rows: &[Self]) -> Result<RecordBatch, SchemaError> {
        let s = |f: fn(&ReviewRow) -> &str| -> ArrayRef { Arc::new(StringArray::from_iter_values(rows.iter().map(f))) };
        let columns = vec![
            s(|r| &r.scenario_id),
            s(|r| r.decision.name()),
            s(|r| &r.reason),
            s(|r| &r.reviewer),
            Arc::new(Int64Array::from_iter_values(rows.iter().map(|r| r.decided_at_ms))) as ArrayRef,
        ];
        Ok(RecordBatch::try_new(Self::schema(), columns)?)
    }
    fn from_batch(batch: &RecordBatch) -> Result<Vec<Self>, SchemaError> {
        let c = Columns::new(Self::NAME, batch);
        let (id, decision, reason, reviewer) =
            (c.str("scenario_id")?, c.str("decision")?, c.str("reason")?, c.str("reviewer")?);
        let at = c.i64("decided_at_ms")?;
        (0..batch.num_rows())
            .map(|i| {
                Ok(ReviewRow {
                    scenario_id: id.value(i).to_string(),
                    decision: Decision::parse(decision.value(i))
                        .ok_or_else(|| SchemaError::Column { table: Self::NAME, column: "decision".into() })?,
                    reason: reason.value(i).to_string(),
                    reviewer: reviewer.value(i).to_string(),
                    decided_at_ms: at.value(i),
                })
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{rows_from_parquet, rows_to_parquet};

    fn row(id: &str, decision: Decision, at: i64, reviewer: &str) -> ReviewRow {
        ReviewRow {
            scenario_id: id.into(),
            decision,
            reason: String::new(),
            reviewer: reviewer.into(),
            decided_at_ms: at,
        }
    }

    #[test]
    fn reviews_round_trip_and_the_latest_decision_counts() {
        let rows = vec![
            row("a", Decision::Reject, 10, "ana"),
            row("b", Decision::Accept, 11, "ana"),
            row("a", Decision::Accept, 12, "ben"),
            row("b", Decision::Reject, 11, "ben"),
        ];
        assert_eq!(rows_from_parquet::<ReviewRow>(rows_to_parquet(&rows).unwrap()).unwrap(), rows);
        let latest = latest_decisions(&rows);
        assert_eq!(latest["a"].decision, Decision::Accept, "ben accepted a after ana rejected it");
        assert_eq!((latest["b"].decision, latest["b"].reviewer.as_str()), (Decision::Reject, "ben"));
    }
}
