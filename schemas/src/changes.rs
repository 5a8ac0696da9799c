//! `changes`: what a `collisiongen rescore` changed, one row per scenario and table.

use std::sync::Arc;

use arrow::array::{ArrayRef, StringArray, UInt32Array};
use arrow::datatypes::{DataType, Field, Schema, SchemaRef};

use crate::arrays::Columns;
use crate::{RecordBatch, SchemaError, Table};

/// One changed value (`changes`).
#[derive(Debug, Clone, PartialEq, Eq, PartialOrd, Ord)]
pub struct ChangeRow {
    /// The version the change produced (`versions/v<N-1>` holds what it replaced).
    pub version: u32,
    pub scenario_id: String,
    /// `step1_verdicts`, `step2_verdicts` or `datasets`.
    pub table: String,
    /// The value before and after: `passed` / `rejected`, `kept` / `dropped`, `train` /
    /// `test`, or `absent` when the scenario had no row.
    pub old_value: String,
    pub new_value: String,
    /// The settings that changed, e.g. `filter.lane_deviation_m: 3 → 2`.
    pub cause: String,
}

impl Table for ChangeRow {
    const NAME: &'static str = "changes";
    fn schema() -> SchemaRef {
        Arc::new(Schema::new(vec![
            Field::new("version", DataType::UInt32, false),
            Field::new("scenario_id", DataType::Utf8, false),
            Field::new("table", DataType::Utf8, false),
            Field::new("old_value", DataType::Utf8, false),
            Field::new("new_value", DataType::Utf8, false),
            Field::new("cause", DataType::Utf8, false),
        ]))
    }
    fn to_batch(rows: &[Self]) -> Result<RecordBatch, SchemaError> {
        let s = |g: fn(&Self) -> &str| -> ArrayRef { Arc::new(StringArray::from_iter_values(rows.iter().map(g))) };
        let columns = vec![
            Arc::new(UInt32Array::from_iter_values(rows.iter().map(|r| r.version))) as ArrayRef,
            s(|r| &r.scenario_id),
            s(|r| &r.table),
            s(|r| &r.old_value),
            s(|r| &r.new_value),
            s(|r| &r.cause),
        ];
        Ok(RecordBatch::try_new(Self::schema(), columns)?)
    }
    fn from_batch(batch: &RecordBatch) -> Result<Vec<Self>, SchemaError> {
        let c = Columns::new(Self::NAME, batch);
        let (version, id, table) = (c.u32("version")?, c.str("scenario_id")?, c.str("table")?);
        let (old, new, cause) = (c.str("old_value")?, c.str("new_value")?, c.str("cause")?);
        Ok((0..batch.num_rows())
            .map(|i| ChangeRow {
                version: version.value(i),
                scenario_id: id.value(i).to_string(),
                table: table.value(i).to_string(),
                old_value: old.value(i).to_string(),
                new_value: new.value(i).to_string(),
                cause: cause.value(i).to_string(),
            })
            .collect())
    }
}
