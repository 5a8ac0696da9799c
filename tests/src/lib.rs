//! Shared helpers of the end-to-end tests: where the shipped data is, and the result of
//! ingesting it once per test binary.

use std::path::PathBuf;
use std::sync::OnceLock;

use operators::ingest::{IngestOptions, Ingested, ingest_dir};

/// The workspace root.
pub fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).parent().expect("tests/ sits in the workspace").to_path_buf()
}

/// The shipped real data, `data/`.
pub fn data_dir() -> PathBuf {
    root().join("data")
}

/// The bad-input corpus, `tests/corpus/`.
pub fn corpus_dir() -> PathBuf {
    root().join("tests").join("corpus")
}

/// Everything under `data/`, ingested once.
pub fn shipped() -> &'static Ingested {
    static INGESTED: OnceLock<Ingested> = OnceLock::new();
    INGESTED.get_or_init(|| ingest_dir(&data_dir(), &IngestOptions::default()).expect("data/ is readable"))
}
