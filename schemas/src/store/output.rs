//! Writing and reading the tables of one output location.

use crate::{Manifest, SchemaError, Table};
use bytes::Bytes;
use futures::TryStreamExt;
use object_store::path::Path as ObjectPath;
use object_store::{ObjectStore, ObjectStoreExt, PutPayload};
use std::sync::Arc;

use super::location::{Location, LocationError};

/// Name of the provenance file at the root of every output.
pub const MANIFEST_FILE: &str = "manifest.json";

#[derive(Debug, thiserror::Error)]
pub enum OutputError {
    #[error(transparent)]
    Location(#[from] LocationError),
    // Underlying errors are fields named `error`, not `source`: the message says them, and a
    // `source` would print twice in an error chain.
    #[error("{location}: {}", super::causes::with_causes(.error))]
    Store { location: String, error: object_store::Error },
    #[error("{key}: {error}")]
    Table { key: String, error: SchemaError },
    #[error("{location}: no {MANIFEST_FILE}; is this the output folder of a finished collisiongen run?")]
    NoManifest { location: String },
    #[error("{location}/{MANIFEST_FILE}: not a readable manifest: {error}")]
    Manifest { location: String, error: serde_json::Error },
    #[error(
        "{location}/{MANIFEST_FILE}: written with table schema version {found}; this collisiongen reads version \
         {}. Read it with the collisiongen that wrote it ({code}), or run the job again into a new output location",
        crate::SCHEMA_VERSION
    )]
    ManifestVersion { location: String, found: String, code: String },
    #[error("cannot start the I/O runtime: {0}")]
    Runtime(std::io::Error),
}

/// What a part looks like on the store.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum PartState {
    Whole,
    Missing,
    /// Present but not a whole Parquet file, and why.
    Damaged(String),
}

/// One output location, opened. Blocking API over `object_store`'s async one.
pub struct Output {
    location: Location,
    store: Arc<dyn ObjectStore>,
    prefix: ObjectPath,
    runtime: tokio::runtime::Runtime,
}

impl Output {
    pub fn open(location: &Location) -> Result<Self, OutputError> {
        let (store, prefix) = location.open()?;
        let runtime =
            tokio::runtime::Builder::new_current_thread().enable_all().build().map_err(OutputError::Runtime)?;
        Ok(Self { location: location.clone(), store, prefix, runtime })
    }

    /// Opens an output location named as a user writes it (a path, `file://…` or `s3://…`).
    pub fn open_text(text: &str) -> Result<Self, OutputError> {
        Self::open(&Location::parse(text)?)
    }

    pub fn location(&self) -> &Location {
        &self.location
    }

    fn key(&self, relative: &str) -> ObjectPath {
        let mut key = self.prefix.clone();
        for part in relative.split('/').filter(|p| !p.is_empty()) {
            key = key.join(part);
        }
        key
    }

    fn relative(&self, key: &ObjectPath) -> String {
        let prefix = self.prefix.as_ref();
        let full = key.as_ref();
        full.strip_prefix(prefix).unwrap_or(full).trim_start_matches('/').to_string()
    }

    fn store_error(&self, error: object_store::Error) -> OutputError {
        OutputError::Store { location: self.location.to_string(), error }
    }

    /// Puts one object, atomically: a reader sees all of it or nothing.
    pub fn put(&self, relative: &str, bytes: Bytes) -> Result<(), OutputError> {
        let key = self.key(relative);
        self.runtime.block_on(self.store.put(&key, PutPayload::from_bytes(bytes))).map_err(|e| self.store_error(e))?;
        Ok(())
    }

    pub fn get(&self, relative: &str) -> Result<Bytes, OutputError> {
        let key = self.key(relative);
        self.runtime.block_on(async { self.store.get(&key).await?.bytes().await }).map_err(|e| self.store_error(e))
    }

    pub fn exists(&self, relative: &str) -> Result<bool, OutputError> {
        let key = self.key(relative);
        match self.runtime.block_on(self.store.head(&key)) {
            Ok(_) => Ok(true),
            Err(object_store::Error::NotFound { .. }) => Ok(false),
            Err(e) => Err(self.store_error(e)),
        }
    }

    /// The state of a committed part, from two 4-byte reads (never its rows): a part put
    /// atomically and then truncated or overwritten by something else lacks Parquet's magic
    /// number at one of its ends.
    pub fn part_state(&self, relative: &str) -> Result<PartState, OutputError> {
        let key = self.key(relative);
        let size = match self.runtime.block_on(self.store.head(&key)) {
            Ok(meta) => meta.size,
            Err(object_store::Error::NotFound { .. }) => return Ok(PartState::Missing),
            Err(e) => return Err(self.store_error(e)),
        };
        const MAGIC: &[u8] = b"PAR1";
        // Header magic, footer length (4 bytes) and footer magic at the least.
        if size < 12 {
            return Ok(PartState::Damaged(format!("{size} bytes, too short for a Parquet file")));
        }
        let ends = self.runtime.block_on(self.store.get_ranges(&key, &[0..4, size - 4..size]));
        let ends = ends.map_err(|e| self.store_error(e))?;
        if ends[0].as_ref() != MAGIC || ends[1].as_ref() != MAGIC {
            return Ok(PartState::Damaged(format!("{size} bytes without Parquet's magic number at both ends")));
        }
        Ok(PartState::Whole)
    }

    /// Removes one object; removing one that is not there is not an error.
    pub fn delete(&self, relative: &str) -> Result<(), OutputError> {
        let key = self.key(relative);
        match self.runtime.block_on(self.store.delete(&key)) {
            Ok(()) | Err(object_store::Error::NotFound { .. }) => Ok(()),
            Err(e) => Err(self.store_error(e)),
        }
    }

    /// Keys (relative to the output root) of every Parquet part of a table, sorted, including
    /// those in Hive-style partition folders below it.
    pub fn list_parts(&self, table: &str) -> Result<Vec<String>, OutputError> {
        Ok(self.list_part_sizes(table)?.into_iter().map(|(key, _)| key).collect())
    }

    /// [`Output::list_parts`] with each part's size in bytes.
    pub fn list_part_sizes(&self, table: &str) -> Result<Vec<(String, u64)>, OutputError> {
        let prefix = self.key(table);
        let mut keys: Vec<(String, u64)> = self
            .runtime
            .block_on(self.store.list(Some(&prefix)).try_collect::<Vec<_>>())
            .map_err(|e| self.store_error(e))?
            .into_iter()
            .map(|meta| (self.relative(&meta.location), meta.size))
            .filter(|(k, _)| k.ends_with(".parquet"))
            .collect();
        keys.sort();
        Ok(keys)
    }

    /// Reads every part of a table, in key order.
    pub fn read_table<T: Table>(&self) -> Result<Vec<T>, OutputError> {
        let mut rows = Vec::new();
        for key in self.list_parts(T::NAME)? {
            rows.extend(self.read_part::<T>(&key)?);
        }
        Ok(rows)
    }

    /// Reads the rows of one part of table `T`; a damaged part is an error naming its key.
    pub fn read_part<T: Table>(&self, key: &str) -> Result<Vec<T>, OutputError> {
        let bytes = self.get(key)?;
        crate::rows_from_parquet::<T>(bytes).map_err(|error| OutputError::Table { key: key.to_string(), error })
    }

    /// Decodes one part of table `T` into record batches; a damaged part is an error naming its key.
    pub fn read_part_batches<T: Table>(&self, key: &str) -> Result<Vec<crate::RecordBatch>, OutputError> {
        let bytes = self.get(key)?;
        crate::decode_parquet::<T>(bytes).map_err(|error| OutputError::Table { key: key.to_string(), error })
    }

    pub fn write_manifest(&self, manifest: &Manifest) -> Result<(), OutputError> {
        let text = serde_json::to_vec_pretty(manifest)
            .map_err(|error| OutputError::Manifest { location: self.location.to_string(), error })?;
        self.put(MANIFEST_FILE, Bytes::from(text))
    }

    pub fn read_manifest(&self) -> Result<Manifest, OutputError> {
        if !self.exists(MANIFEST_FILE)? {
            return Err(OutputError::NoManifest { location: self.location.to_string() });
        }
        let bytes = self.get(MANIFEST_FILE)?;
        let location = || self.location.to_string();
        let value: serde_json::Value =
            serde_json::from_slice(&bytes).map_err(|error| OutputError::Manifest { location: location(), error })?;
        // The version first: another version's manifest may not even parse as this one's.
        let field = |name: &str| value.get(name).and_then(|v| v.as_str()).map(str::to_string);
        if let Some(found) = field("schema_version")
            && found != crate::SCHEMA_VERSION
        {
            let code = field("code_version").unwrap_or_else(|| "version unknown".into());
            return Err(OutputError::ManifestVersion { location: location(), found, code });
        }
        serde_json::from_value(value).map_err(|error| OutputError::Manifest { location: location(), error })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ErrorRow;

    #[test]
    fn parts_round_trip_on_the_local_store() {
        let dir = tempfile::tempdir().unwrap();
        let output = Output::open(&Location::Local(dir.path().join("run"))).unwrap();
        let rows = vec![
            ErrorRow::new("ingest", "a.json", "lane 1", "bad"),
            ErrorRow::new("ingest", "b.xml", "", "empty file"),
        ];
        let summary = output.commit_part(None, "00000", &rows, crate::store::IfPresent::Keep).unwrap().summary();
        assert_eq!(summary.parts, vec!["errors/part-00000.parquet".to_string()]);
        assert_eq!(output.list_parts("errors").unwrap(), summary.parts);
        assert_eq!(output.read_table::<ErrorRow>().unwrap(), rows);
        // No staging file is left behind next to the committed part.
        let names: Vec<_> = std::fs::read_dir(dir.path().join("run/errors"))
            .unwrap()
            .map(|e| e.unwrap().file_name().into_string().unwrap())
            .collect();
        assert_eq!(names, vec!["part-00000.parquet".to_string()]);
        assert!(matches!(output.read_manifest(), Err(OutputError::NoManifest { .. })));
    }
}
