//! `llm_answers`: the cache of the `llm` interpreter, so that a run is reproducible and works
//! offline once its prompts have been answered.

use std::sync::Arc;

use arrow::array::{ArrayRef, StringArray, UInt64Array};
use arrow::datatypes::{DataType, Field, Schema, SchemaRef};

use crate::arrays::Columns;
use crate::{RecordBatch, SchemaError, Table};

/// One answer of a chat-completions endpoint (`llm_answers`).
#[derive(Debug, Clone, PartialEq, Eq, PartialOrd, Ord)]
pub struct LlmAnswerRow {
    pub model: String,
    /// 16 hex digits of BLAKE3 over the whole request (system prompt, examples, prompt).
    pub prompt_hash: String,
    pub prompt: String,
    /// The answer's text, in LCTGen's interpreter format.
    pub answer: String,
    pub answered_unix_s: u64,
}

impl Table for LlmAnswerRow {
    const NAME: &'static str = "llm_answers";
    fn schema() -> SchemaRef {
        Arc::new(Schema::new(vec![
            Field::new("model", DataType::Utf8, false),
            Field::new("prompt_hash", DataType::Utf8, false),
            Field::new("prompt", DataType::Utf8, false),
            Field::new("answer", DataType::Utf8, false),
            Field::new("answered_unix_s", DataType::UInt64, false),
        ]))
    }
    fn to_batch(rows: &[Self]) -> Result<RecordBatch, SchemaError> {
        let s = |g: fn(&Self) -> &str| -> ArrayRef { Arc::new(StringArray::from_iter_values(rows.iter().map(g))) };
        let columns = vec![
            s(|r| &r.model),
            s(|r| &r.prompt_hash),
            s(|r| &r.prompt),
            s(|r| &r.answer),
            Arc::new(UInt64Array::from_iter_values(rows.iter().map(|r| r.answered_unix_s))) as ArrayRef,
        ];
        Ok(RecordBatch::try_new(Self::schema(), columns)?)
    }
    fn from_batch(batch: &RecordBatch) -> Result<Vec<Self>, SchemaError> {
        let c = Columns::new(Self::NAME, batch);
        let (model, hash, prompt, answer) =
            (c.str("model")?, c.str("prompt_hash")?, c.str("prompt")?, c.str("answer")?);
        let at = batch
            .column_by_name("answered_unix_s")
            .and_then(|a| a.as_any().downcast_ref::<UInt64Array>())
            .ok_or_else(|| SchemaError::Column { table: Self::NAME, column: "answered_unix_s".into() })?;
        Ok((0..batch.num_rows())
            .map(|i| LlmAnswerRow {
                model: model.value(i).to_string(),
                prompt_hash: hash.value(i).to_string(),
                prompt: prompt.value(i).to_string(),
                answer: answer.value(i).to_string(),
                answered_unix_s: at.value(i),
            })
            .collect())
    }
}
