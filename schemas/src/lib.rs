//! Every table collisiongen writes: its Arrow schema, its typed row, and the Parquet encoding.
//!
//! The schema comes first. Each table is a module with a `schema()`, a row struct, and the
//! [`Table`] implementation that turns rows into an Arrow [`RecordBatch`] and back. Columns are
//! documented in `schemas/README.md` (units, frames, value ranges); the doc comment on each row
//! field says the same in short.
//!
//! Parquet files are written zstd-compressed with bounded row groups and carry two key-value
//! metadata entries, [`META_TABLE`] and [`META_SCHEMA_VERSION`], so a reader can tell what a file
//! holds without this crate.
//!
//! [`store`] reads and writes an output's tables where it lives (a folder, `file://`, `s3://`,
//! through `object_store`). This crate knows nothing of dataflow or processes: `cluster` does.

pub mod arrays;
pub mod candidates;
pub mod changes;
pub mod datasets;
pub mod errors;
pub mod fit;
pub mod generator_training;
pub mod llm;
pub mod manifest;
pub mod map;
pub mod parquet_io;
pub mod regions;
pub mod reviews;
pub mod scenes;
pub mod scores;
pub mod signals;
pub mod store;
pub mod training;

pub use arrow::record_batch::RecordBatch;
pub use candidates::{CandidateRow, Step1MeasureRow, Step1VerdictRow};
pub use changes::ChangeRow;
pub use datasets::{DatasetRow, RegularSampleRow, VocabularyRow};
pub use errors::ErrorRow;
pub use fit::GeneratorFitRow;
pub use generator_training::{GENERATOR_LOSS_COLUMNS, GeneratorTrainingLogRow};
pub use llm::LlmAnswerRow;
pub use manifest::Manifest;
pub use map::{CrosswalkRow, DrivableAreaRow, LaneRow, MapRow, lanes_by_map};
pub use parquet_io::{decode_parquet, encode_parquet};
pub use regions::RegionRow;
pub use reviews::{Decision, ReviewRow, latest_decisions};
pub use scenes::{SceneRow, TrackRow};
pub use scores::{Aggregation, ExtendedMetrics, Metrics, PdmScoreRow, Step2VerdictRow};
pub use signals::TrafficLightRow;
pub use store::{Location, LocationError, Output, OutputError};
pub use training::{EPDMS_COLUMNS, EpdmsScores, EvaluationRow, TrainingLogRow};

use arrow::datatypes::SchemaRef;

/// Version of the table layouts below. Bump it whenever a column changes meaning or type.
pub const SCHEMA_VERSION: &str = "5";
/// Parquet key-value metadata key naming the table a file belongs to.
pub const META_TABLE: &str = "collisiongen.table";
/// Parquet key-value metadata key carrying [`SCHEMA_VERSION`].
pub const META_SCHEMA_VERSION: &str = "collisiongen.schema_version";

/// A point in a map's own metric frame (metres), or in a region frame where a column says so.
pub type Point2 = [f64; 2];

/// Why a batch could not be turned into rows, or rows into a batch.
#[derive(Debug, thiserror::Error)]
pub enum SchemaError {
    // No `#[from]`: it would make the inner error a `source` as well, printed twice in a chain.
    #[error("arrow: {0}")]
    Arrow(arrow::error::ArrowError),
    #[error("not a readable Parquet file: {0}")]
    Parquet(parquet::errors::ParquetError),
    #[error("table {table}: column `{column}` is missing or has an unexpected type")]
    Column { table: &'static str, column: String },
    #[error("table {table}: {message}")]
    Shape { table: &'static str, message: String },
    #[error("table {table}: the file says it holds table `{found}`")]
    WrongTable { table: &'static str, found: String },
    #[error(
        "table {table}: schema version {found} is not the supported version {SCHEMA_VERSION}; re-run the job that wrote it with this build"
    )]
    Version { table: &'static str, found: String },
}

impl From<arrow::error::ArrowError> for SchemaError {
    fn from(error: arrow::error::ArrowError) -> Self {
        SchemaError::Arrow(error)
    }
}

impl From<parquet::errors::ParquetError> for SchemaError {
    fn from(error: parquet::errors::ParquetError) -> Self {
        SchemaError::Parquet(error)
    }
}

/// A table with a fixed Arrow schema and a typed row.
pub trait Table: Sized {
    /// Folder name of the table in an output location, and the value of [`META_TABLE`].
    const NAME: &'static str;
    /// Rows per Parquet row group: small enough to stream, large enough to compress well.
    const ROW_GROUP_ROWS: usize = 8192;
    fn schema() -> SchemaRef;
    /// Per-column Parquet settings beyond the defaults (zstd, dictionary where it pays).
    fn tune_writer(
        builder: parquet::file::properties::WriterPropertiesBuilder,
    ) -> parquet::file::properties::WriterPropertiesBuilder {
        builder
    }
    fn to_batch(rows: &[Self]) -> Result<RecordBatch, SchemaError>;
    fn from_batch(batch: &RecordBatch) -> Result<Vec<Self>, SchemaError>;
}

/// Encodes rows of one table as a zstd Parquet file.
pub fn rows_to_parquet<T: Table>(rows: &[T]) -> Result<bytes::Bytes, SchemaError> {
    let mut batches = Vec::new();
    for chunk in rows.chunks(T::ROW_GROUP_ROWS.max(1)) {
        batches.push(T::to_batch(chunk)?);
    }
    if batches.is_empty() {
        batches.push(T::to_batch(&[])?);
    }
    encode_parquet::<T>(&batches)
}

/// Decodes a Parquet file of one table back into rows, checking its table name and version.
pub fn rows_from_parquet<T: Table>(bytes: bytes::Bytes) -> Result<Vec<T>, SchemaError> {
    let mut rows = Vec::new();
    for batch in decode_parquet::<T>(bytes)? {
        rows.extend(T::from_batch(&batch)?);
    }
    Ok(rows)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn track(id: &str, steps: usize) -> TrackRow {
        TrackRow {
            track_id: id.into(),
            object_type: "VEHICLE".into(),
            source_category: "car".into(),
            length_m: 4.5,
            width_m: 1.9,
            height_m: 1.5,
            x: (0..steps).map(|k| k as f64).collect(),
            y: vec![0.5; steps],
            heading: vec![0.1; steps],
            vx: vec![10.0; steps],
            vy: vec![0.0; steps],
            valid: (0..steps).map(|k| k % 3 != 0).collect(),
        }
    }

    #[test]
    fn every_table_round_trips_through_parquet() {
        let scenes = vec![
            SceneRow {
                scene_id: "s1".into(),
                map_id: "m".into(),
                source: "test".into(),
                source_file: "a".into(),
                dt_s: 0.1,
                num_steps: 4,
                start_time_s: 12.5,
                step_time_s: vec![0.0, 0.1, 0.2, 0.3],
                ego_index: 1,
                tracks: vec![track("a", 4), track("ego", 4)],
            },
            SceneRow {
                scene_id: "s2".into(),
                map_id: "m".into(),
                source: "test".into(),
                source_file: "b".into(),
                dt_s: 0.2,
                num_steps: 2,
                start_time_s: 0.0,
                step_time_s: vec![0.0, 0.2],
                ego_index: 0,
                tracks: vec![track("ego", 2)],
            },
        ];
        let bytes = rows_to_parquet(&scenes).unwrap();
        assert_eq!(rows_from_parquet::<SceneRow>(bytes.clone()).unwrap(), scenes);
        // A file of one table is refused as another.
        assert!(matches!(rows_from_parquet::<ErrorRow>(bytes), Err(SchemaError::WrongTable { .. })));

        let lanes = vec![LaneRow {
            map_id: "m".into(),
            lane_id: 7,
            lane_type: "VEHICLE".into(),
            is_intersection: true,
            centerline: vec![[0.0, 0.0], [1.0, 0.0]],
            left_boundary: vec![[0.0, 1.0], [1.0, 1.0]],
            right_boundary: vec![[0.0, -1.0], [1.0, -1.0]],
            successors: vec![8, 9],
            predecessors: vec![],
            left_neighbor_id: Some(3),
            left_neighbor_same_direction: Some(false),
            right_neighbor_id: None,
            right_neighbor_same_direction: None,
            speed_limit_mps: Some(13.4),
            length_m: 1.0,
        }];
        assert_eq!(rows_from_parquet::<LaneRow>(rows_to_parquet(&lanes).unwrap()).unwrap(), lanes);

        let regions = vec![RegionRow {
            region_id: "0123456789abcdef".into(),
            map_id: "m".into(),
            center_x: 1.0,
            center_y: 2.0,
            center_heading: 0.3,
            center_lane_id: 7,
            half_size_m: 50.0,
            vector_length_m: 5.0,
            has_intersection: false,
            lane_vectors: vec![[0.0, 0.0, 5.0, 0.0]],
            lane_vector_lane_ids: vec![7],
            lane_vector_in_intersection: vec![false],
        }];
        assert_eq!(rows_from_parquet::<RegionRow>(rows_to_parquet(&regions).unwrap()).unwrap(), regions);
        let maps = vec![MapRow {
            map_id: "m".into(),
            source: "s".into(),
            source_file: "f".into(),
            frame: "local".into(),
            origin_lat_deg: Some(49.0),
            origin_lon_deg: None,
            lane_count: 1,
            drivable_area_count: 0,
        }];
        assert_eq!(rows_from_parquet::<MapRow>(rows_to_parquet(&maps).unwrap()).unwrap(), maps);
        let empty: Vec<DrivableAreaRow> = Vec::new();
        assert!(rows_from_parquet::<DrivableAreaRow>(rows_to_parquet(&empty).unwrap()).unwrap().is_empty());
    }

    #[test]
    fn row_groups_are_bounded() {
        let errors: Vec<ErrorRow> = (0..20_000).map(|i| ErrorRow::new("s", "f", i.to_string(), "m")).collect();
        let bytes = rows_to_parquet(&errors).unwrap();
        let reader = parquet::file::reader::SerializedFileReader::new(bytes).unwrap();
        use parquet::file::reader::FileReader;
        assert_eq!(reader.metadata().num_row_groups(), 3);
        let codec = reader.metadata().row_group(0).column(0).compression();
        assert!(matches!(codec, parquet::basic::Compression::ZSTD(_)));
    }
}
