//! The decoder's fit, kept between runs on the same logs.
//!
//! Preparing a run fits the lane decoder's attribute mixtures and motion modes on the logs
//! (linfa's EM and k-means, seeded): on `data/` that is about 6 s of the demo's
//! 11 s of preparation, and it gives the same mixtures every time the same logs are fitted by the
//! same binary. So a run keeps what it fitted as `generator_fit` rows (the table every output
//! holds, one Parquet file) under a key of both, and a later run of the same binary on the same
//! logs reads them back instead of fitting again: the same values bit for bit
//! ([`LaneDecoder::from_fit_rows`] inverts [`LaneDecoder::fit_rows`]), so every candidate is
//! the same.
//!
//! The key is BLAKE3 over the digest of every input file and the binary's identity: its path,
//! size and modification time, as ccache's default `compiler_check = mtime` identifies a
//! compiler. A rebuilt binary, whose fitting code may have changed, therefore never reads an
//! older binary's fit. Hashing the binary itself (140 MB) would
//! cost more than a small run's whole preparation.
//!
//! `COLLISIONGEN_CACHE` names the folder (default `$XDG_CACHE_HOME/collisiongen`, else
//! `~/.cache/collisiongen`); `COLLISIONGEN_CACHE=off` turns the cache off. An entry that
//! cannot be read is fitted again and rewritten; one that cannot be written is only a warning.
//! The folder can be deleted at any time.

use std::path::PathBuf;

use operators::decode::LaneDecoder;
use schemas::manifest::InputDigest;
use schemas::store::{IfPresent, PartState, part_path};
use schemas::{GeneratorFitRow, Output, Table};

/// The environment variable that names the cache folder, or turns the cache `off`.
pub const CACHE_ENV: &str = "COLLISIONGEN_CACHE";

/// One fit's place in the cache: a `generator_fit` part of the cache folder, opened as an
/// output ([`Output::commit_part`] names its path and writes it atomically).
pub struct FitCache {
    output: Output,
    key: String,
}

/// Where a run's decoder came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum FitSource {
    /// Fitted on the logs by this run (no cache, or nothing in it for these logs).
    Fitted,
    /// Read from the cache: fitted by an earlier run of this binary on the same logs.
    Cache,
}

impl FitCache {
    /// The entry for a fit on `inputs` by this binary, or `None` where the cache is off or
    /// there is no folder to keep it in.
    pub fn for_inputs(inputs: &[InputDigest]) -> Option<Self> {
        let dir = cache_dir()?;
        let binary = binary_identity()?;
        let mut hasher = blake3::Hasher::new();
        hasher.update(b"collisiongen generator_fit cache 1\0");
        hasher.update(binary.as_bytes());
        for input in inputs {
            for part in [input.path.as_bytes(), &input.bytes.to_le_bytes(), input.blake3.as_bytes()] {
                hasher.update(&(part.len() as u64).to_le_bytes());
                hasher.update(part);
            }
        }
        let key = hasher.finalize().to_hex()[..32].to_string();
        match Output::open(&schemas::Location::Local(dir.clone())) {
            Ok(output) => Some(Self { output, key }),
            Err(e) => {
                tracing::warn!("fit cache {}: {e}; fitting without it", dir.display());
                None
            }
        }
    }

    /// The decoder fitted on these logs before, drawing sizes from `sizes`; `None` where the
    /// entry is missing or not a decoder's rows.
    pub fn load(&self, sizes: Vec<(f64, f64)>) -> Option<LaneDecoder> {
        let path = self.part();
        let refit = |why: &dyn std::fmt::Display| {
            tracing::warn!("fit cache {}: {why}; fitting again", self.describe());
            None
        };
        match self.output.part_state(&path) {
            Ok(PartState::Whole) => {}
            Ok(PartState::Missing) => return None,
            Ok(PartState::Damaged(why)) => return refit(&why),
            Err(e) => return refit(&e),
        }
        match self.output.read_part::<GeneratorFitRow>(&path) {
            Ok(rows) => {
                LaneDecoder::from_fit_rows(sizes, &rows).or_else(|| refit(&"not a decoder's generator_fit rows"))
            }
            Err(e) => refit(&e),
        }
    }

    /// Keeps `decoder`'s fit for the next run, in place of whatever the entry held (a run
    /// beside this one reads either the old part or the new one, never half of one).
    pub fn store(&self, decoder: &LaneDecoder) {
        if let Err(e) = self.output.commit_part(None, &self.key, &decoder.fit_rows(), IfPresent::Replace) {
            tracing::warn!("fit cache {}: {e}; the next run fits again", self.describe());
        }
    }

    /// The entry's place, for messages.
    pub fn describe(&self) -> String {
        format!("{}/{}", self.output.location(), self.part())
    }

    fn part(&self) -> String {
        part_path(GeneratorFitRow::NAME, None, &self.key)
    }
}

/// The cache folder `COLLISIONGEN_CACHE` names, or the user's cache folder; `None` when off.
fn cache_dir() -> Option<PathBuf> {
    match std::env::var_os(CACHE_ENV) {
        Some(value) if value == "off" => None,
        Some(value) if !value.is_empty() => Some(PathBuf::from(value)),
        _ => std::env::var_os("XDG_CACHE_HOME")
            .filter(|v| !v.is_empty())
            .map(PathBuf::from)
            .or_else(|| {
                std::env::var_os("HOME").filter(|v| !v.is_empty()).map(|home| PathBuf::from(home).join(".cache"))
            })
            .map(|dir| dir.join("collisiongen")),
    }
}

/// This binary's path, size and modification time (ns since the epoch).
fn binary_identity() -> Option<String> {
    let exe = std::env::current_exe().ok()?.canonicalize().ok()?;
    let metadata = std::fs::metadata(&exe).ok()?;
    let modified = metadata.modified().ok()?.duration_since(std::time::UNIX_EPOCH).ok()?.as_nanos();
    Some(format!("{}\0{}\0{modified}", exe.display(), metadata.len()))
}
