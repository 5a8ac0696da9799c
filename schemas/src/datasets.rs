//! `regular_samples`, `vocabulary`, `datasets`: what step 2 scores and what training reads.
//!
//! A regular sample is a real logged scene at one step seen from one of its vehicles (the
//! regular dataset D_R); the vocabulary is the planning vocabulary the run scored; `datasets`
//! lists the members of D_C and D_R with their train / test split.

use std::sync::Arc;

use arrow::array::{ArrayRef, StringArray, UInt32Array};
use arrow::datatypes::{DataType, Field, Schema, SchemaRef};

use crate::arrays::{Columns, polyline_array, polyline_type};
use crate::{RecordBatch, SchemaError, Table};

/// One real logged scene at one step, seen from one vehicle (`regular_samples`).
#[derive(Debug, Clone, PartialEq)]
pub struct RegularSampleRow {
    /// 16 hex digits of BLAKE3 over scene, track and step; the `scenario_id` of its scores.
    pub sample_id: String,
    pub scene_id: String,
    pub map_id: String,
    pub source: String,
    /// Index into the scene's `tracks` of the vehicle that serves as the ego.
    pub ego_track_index: u32,
    pub ego_track_id: String,
    /// The scene step the sample starts at.
    pub step: u32,
    /// The ego's logged future: rear-axle poses at 0.1 … 4.0 s as (x, y, heading) in the frame
    /// of its rear axle at the start, the layout of a vocabulary entry (imitation target).
    pub logged_future_xyh: Vec<[f64; 3]>,
}

impl Table for RegularSampleRow {
    const NAME: &'static str = "regular_samples";
    fn schema() -> SchemaRef {
        Arc::new(Schema::new(vec![
            Field::new("sample_id", DataType::Utf8, false),
            Field::new("scene_id", DataType::Utf8, false),
            Field::new("map_id", DataType::Utf8, false),
            Field::new("source", DataType::Utf8, false),
            Field::new("ego_track_index", DataType::UInt32, false),
            Field::new("ego_track_id", DataType::Utf8, false),
            Field::new("step", DataType::UInt32, false),
            Field::new("logged_future_xyh", polyline_type(3), false),
        ]))
    }
    fn to_batch(rows: &[Self]) -> Result<RecordBatch, SchemaError> {
        let s = |g: fn(&Self) -> &str| -> ArrayRef { Arc::new(StringArray::from_iter_values(rows.iter().map(g))) };
        let u = |g: fn(&Self) -> u32| -> ArrayRef { Arc::new(UInt32Array::from_iter_values(rows.iter().map(g))) };
        let columns = vec![
            s(|r| &r.sample_id),
            s(|r| &r.scene_id),
            s(|r| &r.map_id),
            s(|r| &r.source),
            u(|r| r.ego_track_index),
            s(|r| &r.ego_track_id),
            u(|r| r.step),
            polyline_array(&rows.iter().map(|r| r.logged_future_xyh.as_slice()).collect::<Vec<_>>()),
        ];
        Ok(RecordBatch::try_new(Self::schema(), columns)?)
    }
    fn from_batch(batch: &RecordBatch) -> Result<Vec<Self>, SchemaError> {
        let c = Columns::new(Self::NAME, batch);
        let (id, scene, map, source) = (c.str("sample_id")?, c.str("scene_id")?, c.str("map_id")?, c.str("source")?);
        let (track, track_id, step) = (c.u32("ego_track_index")?, c.str("ego_track_id")?, c.u32("step")?);
        let futures = c.polylines::<3>("logged_future_xyh")?;
        Ok(futures
            .into_iter()
            .enumerate()
            .map(|(i, logged_future_xyh)| RegularSampleRow {
                sample_id: id.value(i).to_string(),
                scene_id: scene.value(i).to_string(),
                map_id: map.value(i).to_string(),
                source: source.value(i).to_string(),
                ego_track_index: track.value(i),
                ego_track_id: track_id.value(i).to_string(),
                step: step.value(i),
                logged_future_xyh,
            })
            .collect())
    }
}

/// One trajectory of the planning vocabulary a run scored (`vocabulary`).
#[derive(Debug, Clone, PartialEq)]
pub struct VocabularyRow {
    pub vocabulary_id: String,
    /// Position in the run's vocabulary: index i of every `pdm_scores` list.
    pub entry: u32,
    /// Row of the source file (`.npy [n, 40, 3]`) the entry was taken from.
    pub source_index: u32,
    /// 40 poses (x, y, heading) at 0.1 … 4.0 s in the ego's rear-axle frame.
    pub poses_xyh: Vec<[f64; 3]>,
}

impl Table for VocabularyRow {
    const NAME: &'static str = "vocabulary";
    fn schema() -> SchemaRef {
        Arc::new(Schema::new(vec![
            Field::new("vocabulary_id", DataType::Utf8, false),
            Field::new("entry", DataType::UInt32, false),
            Field::new("source_index", DataType::UInt32, false),
            Field::new("poses_xyh", polyline_type(3), false),
        ]))
    }
    fn to_batch(rows: &[Self]) -> Result<RecordBatch, SchemaError> {
        let columns: Vec<ArrayRef> = vec![
            Arc::new(StringArray::from_iter_values(rows.iter().map(|r| &r.vocabulary_id))),
            Arc::new(UInt32Array::from_iter_values(rows.iter().map(|r| r.entry))),
            Arc::new(UInt32Array::from_iter_values(rows.iter().map(|r| r.source_index))),
            polyline_array(&rows.iter().map(|r| r.poses_xyh.as_slice()).collect::<Vec<_>>()),
        ];
        Ok(RecordBatch::try_new(Self::schema(), columns)?)
    }
    fn from_batch(batch: &RecordBatch) -> Result<Vec<Self>, SchemaError> {
        let c = Columns::new(Self::NAME, batch);
        let (id, entry, source) = (c.str("vocabulary_id")?, c.u32("entry")?, c.u32("source_index")?);
        Ok(c.polylines::<3>("poses_xyh")?
            .into_iter()
            .enumerate()
            .map(|(i, poses_xyh)| VocabularyRow {
                vocabulary_id: id.value(i).to_string(),
                entry: entry.value(i),
                source_index: source.value(i),
                poses_xyh,
            })
            .collect())
    }
}

/// Membership of one scenario in D_C or D_R (`datasets`).
#[derive(Debug, Clone, PartialEq)]
pub struct DatasetRow {
    pub scenario_id: String,
    /// `collision` (D_C: candidates kept by step 2) or `regular` (D_R: real logged samples).
    pub dataset: String,
    /// `train` or `test`.
    pub split: String,
    /// The candidate's prompt set, or the regular sample's source.
    pub origin: String,
}

impl Table for DatasetRow {
    const NAME: &'static str = "datasets";
    fn schema() -> SchemaRef {
        Arc::new(Schema::new(vec![
            Field::new("scenario_id", DataType::Utf8, false),
            Field::new("dataset", DataType::Utf8, false),
            Field::new("split", DataType::Utf8, false),
            Field::new("origin", DataType::Utf8, false),
        ]))
    }
    fn to_batch(rows: &[Self]) -> Result<RecordBatch, SchemaError> {
        let s = |g: fn(&Self) -> &str| -> ArrayRef { Arc::new(StringArray::from_iter_values(rows.iter().map(g))) };
        let columns = vec![s(|r| &r.scenario_id), s(|r| &r.dataset), s(|r| &r.split), s(|r| &r.origin)];
        Ok(RecordBatch::try_new(Self::schema(), columns)?)
    }
    fn from_batch(batch: &RecordBatch) -> Result<Vec<Self>, SchemaError> {
        let c = Columns::new(Self::NAME, batch);
        let (id, dataset, split, origin) =
            (c.str("scenario_id")?, c.str("dataset")?, c.str("split")?, c.str("origin")?);
        Ok((0..batch.num_rows())
            .map(|i| DatasetRow {
                scenario_id: id.value(i).to_string(),
                dataset: dataset.value(i).to_string(),
                split: split.value(i).to_string(),
                origin: origin.value(i).to_string(),
            })
            .collect())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{rows_from_parquet, rows_to_parquet};

    #[test]
    fn dataset_tables_round_trip() {
        let future: Vec<[f64; 3]> = (1..=40).map(|i| [i as f64 * 0.8, 0.01 * i as f64, 0.002 * i as f64]).collect();
        let samples = vec![RegularSampleRow {
            sample_id: "00aa".into(),
            scene_id: "av2_sensor:x".into(),
            map_id: "m".into(),
            source: "av2_sensor_feather".into(),
            ego_track_index: 3,
            ego_track_id: "t3".into(),
            step: 20,
            logged_future_xyh: future.clone(),
        }];
        assert_eq!(rows_from_parquet::<RegularSampleRow>(rows_to_parquet(&samples).unwrap()).unwrap(), samples);
        let vocabulary =
            vec![VocabularyRow { vocabulary_id: "v".into(), entry: 0, source_index: 32, poses_xyh: future }];
        assert_eq!(rows_from_parquet::<VocabularyRow>(rows_to_parquet(&vocabulary).unwrap()).unwrap(), vocabulary);
        let members = vec![DatasetRow {
            scenario_id: "a".into(),
            dataset: "collision".into(),
            split: "test".into(),
            origin: "ours".into(),
        }];
        assert_eq!(rows_from_parquet::<DatasetRow>(rows_to_parquet(&members).unwrap()).unwrap(), members);
    }
}
