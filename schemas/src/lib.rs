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
//! This crate knows nothing of object stores or dataflow; `cluster` moves the bytes.

pub mod arrays;
pub mod errors;
pub mod manifest;
pub mod map;
pub mod parquet_io;
pub mod regions;
pub mod scenes;

pub use arrow::record_batch::RecordBatch;
pub use errors::ErrorRow;
pub use manifest::Manifest;
pub use map::{CrosswalkRow, DrivableAreaRow, LaneRow, MapRow};
pub use parquet_io::{decode_parquet, encode_parquet};
pub use regions::RegionRow;
pub use scenes::{SceneRow, TrackRow};

use arrow::datatypes::SchemaRef;

/// Version of the table layouts below. Bump it whenever a column changes meaning or type.
pub const SCHEMA_VERSION: &str = "1";
/// Parquet key-value metadata key naming the table a file belongs to.
pub const META_TABLE: &str = "collisiongen.table";
/// Parquet key-value metadata key carrying [`SCHEMA_VERSION`].
pub const META_SCHEMA_VERSION: &str = "collisiongen.schema_version";

/// A point in a map's own metric frame (metres), or in a region frame where a column says so.
pub type Point2 = [f64; 2];

/// Why a batch could not be turned into rows, or rows into a batch.
#[derive(Debug, thiserror::Error)]
pub enum SchemaError {
    #[error("arrow: {0}")]
    Arrow(#[from] arrow::error::ArrowError),
    #[error("parquet: {0}")]
    Parquet(#[from] parquet::errors::ParquetError),
    #[error("table {table}: column `{column}` is missing or has an unexpected type")]
    Column { table: &'static str, column: String },
    #[error("table {table}: the file says it holds table `{found}`")]
    WrongTable { table: &'static str, found: String },
    #[error(
        "table {table}: schema version {found} is not the supported version {SCHEMA_VERSION}; re-run the job that wrote it with this build"
    )]
    Version { table: &'static str, found: String },
}

/// A table with a fixed Arrow schema and a typed row.
pub trait Table: Sized {
    /// Folder name of the table in an output location, and the value of [`META_TABLE`].
    const NAME: &'static str;
    /// Rows per Parquet row group: small enough to stream, large enough to compress well.
    const ROW_GROUP_ROWS: usize = 8192;
    fn schema() -> SchemaRef;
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
