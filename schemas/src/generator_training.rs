//! `generator_training_log`: one row per optimiser step of the learned generator's training
//! (`safefusion generator train`), written beside its checkpoint.

use std::sync::Arc;

use arrow::array::{ArrayRef, Float64Array, UInt32Array};
use arrow::datatypes::{DataType, Field, Schema, SchemaRef};

use crate::arrays::Columns;
use crate::{RecordBatch, SchemaError, Table};

/// The loss terms' columns, in the order of [`GeneratorTrainingLogRow::terms`]: lane
/// cross-entropy, the position, size and heading mixture NLLs, speed MSE, velocity-heading L1
/// and the motion loss (unweighted: the total weighs it by `optim.motion_weight`).
pub const GENERATOR_LOSS_COLUMNS: [&str; 7] =
    ["loss_lane", "loss_position", "loss_size", "loss_heading", "loss_speed", "loss_velocity_heading", "loss_motion"];

#[derive(Debug, Clone, PartialEq)]
pub struct GeneratorTrainingLogRow {
    pub step: u32,
    pub epoch: u32,
    pub learning_rate: f64,
    /// The weighted total the step descended.
    pub loss: f64,
    pub terms: [f64; 7],
    /// Seconds since the run (or its resume) started.
    pub elapsed_s: f64,
}

impl Table for GeneratorTrainingLogRow {
    const NAME: &'static str = "generator_training_log";
    fn schema() -> SchemaRef {
        let mut fields = vec![
            Field::new("step", DataType::UInt32, false),
            Field::new("epoch", DataType::UInt32, false),
            Field::new("learning_rate", DataType::Float64, false),
            Field::new("loss", DataType::Float64, false),
        ];
        fields.extend(GENERATOR_LOSS_COLUMNS.iter().map(|m| Field::new(*m, DataType::Float64, false)));
        fields.push(Field::new("elapsed_s", DataType::Float64, false));
        Arc::new(Schema::new(fields))
    }
    fn to_batch(rows: &[Self]) -> Result<RecordBatch, SchemaError> {
        let f = |g: &dyn Fn(&Self) -> f64| -> ArrayRef { Arc::new(Float64Array::from_iter_values(rows.iter().map(g))) };
        let mut columns = vec![
            Arc::new(UInt32Array::from_iter_values(rows.iter().map(|r| r.step))) as ArrayRef,
            Arc::new(UInt32Array::from_iter_values(rows.iter().map(|r| r.epoch))) as ArrayRef,
            f(&|r| r.learning_rate),
            f(&|r| r.loss),
        ];
        columns.extend((0..GENERATOR_LOSS_COLUMNS.len()).map(|h| f(&|r: &Self| r.terms[h])));
        columns.push(f(&|r| r.elapsed_s));
        Ok(RecordBatch::try_new(Self::schema(), columns)?)
    }
    fn from_batch(batch: &RecordBatch) -> Result<Vec<Self>, SchemaError> {
        let c = Columns::new(Self::NAME, batch);
        let (step, epoch) = (c.u32("step")?, c.u32("epoch")?);
        let (lr, loss, elapsed) = (c.f64("learning_rate")?, c.f64("loss")?, c.f64("elapsed_s")?);
        let terms: Vec<&Float64Array> = GENERATOR_LOSS_COLUMNS.iter().map(|m| c.f64(m)).collect::<Result<_, _>>()?;
        Ok((0..batch.num_rows())
            .map(|i| GeneratorTrainingLogRow {
                step: step.value(i),
                epoch: epoch.value(i),
                learning_rate: lr.value(i),
                loss: loss.value(i),
                terms: std::array::from_fn(|h| terms[h].value(i)),
                elapsed_s: elapsed.value(i),
            })
            .collect())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_log_round_trips() {
        let rows = vec![GeneratorTrainingLogRow {
            step: 3,
            epoch: 1,
            learning_rate: 1e-3,
            loss: 4.5,
            terms: [1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0],
            elapsed_s: 0.25,
        }];
        let bytes = crate::rows_to_parquet(&rows).unwrap();
        assert_eq!(crate::rows_from_parquet::<GeneratorTrainingLogRow>(bytes).unwrap(), rows);
    }
}
