//! `generator_fit`: what `collisiongen fit` learned from the real logs for the generator.

use std::sync::Arc;

use arrow::array::{ArrayRef, Float64Array, ListArray, StringArray, UInt32Array, UInt64Array};
use arrow::buffer::OffsetBuffer;
use arrow::datatypes::{DataType, Field, Schema, SchemaRef};

use crate::arrays::{Columns, f64_list_array, item_field, list_type, read_lists};
use crate::{RecordBatch, SchemaError, Table};

/// One mixture component or motion mode (`generator_fit`).
#[derive(Debug, Clone, PartialEq)]
pub struct GeneratorFitRow {
    /// `lane_offset`, `size`, `speed` (Gaussian mixtures) or `motion_mode`.
    pub model: String,
    pub component: u32,
    /// Mixture weight, or the share of the real windows nearest to the motion mode.
    pub weight: f64,
    /// Names of the mean's dimensions (`lateral_residual_m_at_0.5s` … `_at_4.0s` for a mode).
    pub dimensions: Vec<String>,
    pub mean: Vec<f64>,
    /// Row-major covariance (empty for motion modes).
    pub covariance: Vec<f64>,
    /// Samples (or windows) the model was fitted on.
    pub samples: u64,
}

impl Table for GeneratorFitRow {
    const NAME: &'static str = "generator_fit";
    fn schema() -> SchemaRef {
        Arc::new(Schema::new(vec![
            Field::new("model", DataType::Utf8, false),
            Field::new("component", DataType::UInt32, false),
            Field::new("weight", DataType::Float64, false),
            Field::new("dimensions", list_type(DataType::Utf8), false),
            Field::new("mean", list_type(DataType::Float64), false),
            Field::new("covariance", list_type(DataType::Float64), false),
            Field::new("samples", DataType::UInt64, false),
        ]))
    }
    fn to_batch(rows: &[Self]) -> Result<RecordBatch, SchemaError> {
        let dimensions = ListArray::try_new(
            item_field(DataType::Utf8, false),
            OffsetBuffer::from_lengths(rows.iter().map(|r| r.dimensions.len())),
            Arc::new(StringArray::from_iter_values(rows.iter().flat_map(|r| r.dimensions.iter()))),
            None,
        )?;
        let columns: Vec<ArrayRef> = vec![
            Arc::new(StringArray::from_iter_values(rows.iter().map(|r| &r.model))),
            Arc::new(UInt32Array::from_iter_values(rows.iter().map(|r| r.component))),
            Arc::new(Float64Array::from_iter_values(rows.iter().map(|r| r.weight))),
            Arc::new(dimensions),
            f64_list_array(&rows.iter().map(|r| r.mean.as_slice()).collect::<Vec<_>>()),
            f64_list_array(&rows.iter().map(|r| r.covariance.as_slice()).collect::<Vec<_>>()),
            Arc::new(UInt64Array::from_iter_values(rows.iter().map(|r| r.samples))),
        ];
        Ok(RecordBatch::try_new(Self::schema(), columns)?)
    }
    fn from_batch(batch: &RecordBatch) -> Result<Vec<Self>, SchemaError> {
        let c = Columns::new(Self::NAME, batch);
        let bad = |column: &str| SchemaError::Column { table: Self::NAME, column: column.into() };
        let (model, component, weight) = (c.str("model")?, c.u32("component")?, c.f64("weight")?);
        let dimensions = read_lists::<StringArray, String>(c.list("dimensions")?, |a, i| a.value(i).to_string())
            .ok_or_else(|| bad("dimensions"))?;
        let (means, covariances) = (c.f64_lists("mean")?, c.f64_lists("covariance")?);
        let samples = batch
            .column_by_name("samples")
            .and_then(|a| a.as_any().downcast_ref::<UInt64Array>())
            .ok_or_else(|| bad("samples"))?;
        Ok((0..batch.num_rows())
            .map(|i| GeneratorFitRow {
                model: model.value(i).to_string(),
                component: component.value(i),
                weight: weight.value(i),
                dimensions: dimensions[i].clone(),
                mean: means[i].clone(),
                covariance: covariances[i].clone(),
                samples: samples.value(i),
            })
            .collect())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{rows_from_parquet, rows_to_parquet};

    #[test]
    fn fit_rows_round_trip() {
        let rows = vec![GeneratorFitRow {
            model: "size".into(),
            component: 2,
            weight: 0.25,
            dimensions: vec!["length_m".into(), "width_m".into()],
            mean: vec![4.6, 1.9],
            covariance: vec![0.1, 0.0, 0.0, 0.01],
            samples: 1234,
        }];
        assert_eq!(rows_from_parquet::<GeneratorFitRow>(rows_to_parquet(&rows).unwrap()).unwrap(), rows);
    }
}
