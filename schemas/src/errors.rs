//! `errors`: bad input is data. Each row names where a record came from and why it was refused;
//! the rest of the job goes on.

use std::sync::Arc;

use arrow::array::{ArrayRef, StringArray};
use arrow::datatypes::{DataType, Field, Schema, SchemaRef};

use crate::arrays::Columns;
use crate::{RecordBatch, SchemaError, Table};

#[derive(Debug, Clone, PartialEq, Eq, PartialOrd, Ord, Hash, serde::Serialize, serde::Deserialize)]
pub struct ErrorRow {
    /// The job stage that refused the record, e.g. `ingest`, `regions`.
    pub stage: String,
    /// The input file, relative to the input root where there is one.
    pub source_file: String,
    /// What identifies the record inside the file: a lane id, `line 12`, `obstacle 31`, or
    /// empty when the whole file was refused.
    pub record_key: String,
    /// What was wrong, in words a user can act on.
    pub message: String,
}

impl ErrorRow {
    pub fn new(
        stage: impl Into<String>,
        source_file: impl Into<String>,
        record_key: impl Into<String>,
        message: impl Into<String>,
    ) -> Self {
        Self {
            stage: stage.into(),
            source_file: source_file.into(),
            record_key: record_key.into(),
            message: message.into(),
        }
    }
}

impl std::fmt::Display for ErrorRow {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        if self.record_key.is_empty() {
            write!(f, "[{}] {}: {}", self.stage, self.source_file, self.message)
        } else {
            write!(f, "[{}] {} ({}): {}", self.stage, self.source_file, self.record_key, self.message)
        }
    }
}

impl Table for ErrorRow {
    const NAME: &'static str = "errors";
    fn schema() -> SchemaRef {
        Arc::new(Schema::new(vec![
            Field::new("stage", DataType::Utf8, false),
            Field::new("source_file", DataType::Utf8, false),
            Field::new("record_key", DataType::Utf8, false),
            Field::new("message", DataType::Utf8, false),
        ]))
    }
    fn to_batch(rows: &[Self]) -> Result<RecordBatch, SchemaError> {
        let col =
            |f: fn(&ErrorRow) -> &String| -> ArrayRef { Arc::new(StringArray::from_iter_values(rows.iter().map(f))) };
        let columns = vec![col(|r| &r.stage), col(|r| &r.source_file), col(|r| &r.record_key), col(|r| &r.message)];
        Ok(RecordBatch::try_new(Self::schema(), columns)?)
    }
    fn from_batch(batch: &RecordBatch) -> Result<Vec<Self>, SchemaError> {
        let c = Columns::new(Self::NAME, batch);
        let (s, f, k, m) = (c.str("stage")?, c.str("source_file")?, c.str("record_key")?, c.str("message")?);
        Ok((0..batch.num_rows()).map(|i| ErrorRow::new(s.value(i), f.value(i), k.value(i), m.value(i))).collect())
    }
}
