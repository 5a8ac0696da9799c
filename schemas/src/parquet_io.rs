//! Parquet encoding of a table's batches: zstd, bounded row groups, table name and schema
//! version in the key-value metadata.

use bytes::Bytes;
use parquet::arrow::ArrowWriter;
use parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder;
use parquet::basic::{Compression, ZstdLevel};
use parquet::file::metadata::KeyValue;
use parquet::file::properties::WriterProperties;

use crate::{META_SCHEMA_VERSION, META_TABLE, RecordBatch, SCHEMA_VERSION, SchemaError, Table};

fn writer_properties<T: Table>() -> WriterProperties {
    let builder = WriterProperties::builder()
        // Level 3 is zstd's default: most of the ratio of higher levels at a fraction of the time.
        .set_compression(Compression::ZSTD(ZstdLevel::try_new(3).expect("3 is a valid zstd level")))
        .set_max_row_group_row_count(Some(T::ROW_GROUP_ROWS.max(1)))
        .set_key_value_metadata(Some(vec![
            KeyValue::new(META_TABLE.to_string(), T::NAME.to_string()),
            KeyValue::new(META_SCHEMA_VERSION.to_string(), SCHEMA_VERSION.to_string()),
        ]));
    T::tune_writer(builder).build()
}

/// Encodes batches (all of one schema: `T::schema()` or, for a parameterised table, the first
/// batch's) into one Parquet file held in memory.
pub fn encode_parquet<T: Table>(batches: &[RecordBatch]) -> Result<Bytes, SchemaError> {
    let mut buffer = Vec::new();
    let schema = batches.first().map_or_else(T::schema, |b| b.schema());
    let mut writer = ArrowWriter::try_new(&mut buffer, schema, Some(writer_properties::<T>()))?;
    for batch in batches {
        writer.write(batch)?;
    }
    writer.close()?;
    Ok(Bytes::from(buffer))
}

/// Decodes a Parquet file written for table `T`, refusing files of another table or version.
pub fn decode_parquet<T: Table>(bytes: Bytes) -> Result<Vec<RecordBatch>, SchemaError> {
    let builder = ParquetRecordBatchReaderBuilder::try_new(bytes)?;
    let metadata = builder.metadata().file_metadata().key_value_metadata().cloned().unwrap_or_default();
    let value = |key: &str| metadata.iter().find(|kv| kv.key == key).and_then(|kv| kv.value.clone());
    if let Some(found) = value(META_TABLE)
        && found != T::NAME
    {
        return Err(SchemaError::WrongTable { table: T::NAME, found });
    }
    if let Some(found) = value(META_SCHEMA_VERSION)
        && found != SCHEMA_VERSION
    {
        return Err(SchemaError::Version { table: T::NAME, found });
    }
    let reader = builder.with_batch_size(T::ROW_GROUP_ROWS.max(1)).build()?;
    Ok(reader.collect::<Result<Vec<_>, _>>()?)
}
