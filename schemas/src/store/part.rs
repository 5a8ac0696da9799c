//! Table parts: the one place that names a part's path and commits its rows.
//!
//! A part lives at `<table>/<partition>/part-<key>.parquet` (or `<table>/part-<key>.parquet`
//! for an unpartitioned table). Every writer of every crate commits through
//! [`Output::commit_part`], so the layout and the "write unless present" rule have one owner.

use crate::Table;
use crate::manifest::TableSummary;

use super::output::{Output, OutputError, PartState};

/// Where part `key` of table `table` lives, relative to the output root.
pub fn part_path(table: &str, partition: Option<&str>, key: &str) -> String {
    match partition {
        Some(partition) => format!("{table}/{partition}/part-{key}.parquet"),
        None => format!("{table}/part-{key}.parquet"),
    }
}

/// The key of a part path written by [`part_path`] (`part-<key>.parquet` → `key`).
pub fn part_key(path: &str) -> Option<&str> {
    path.rsplit('/').next()?.strip_prefix("part-")?.strip_suffix(".parquet")
}

/// What to do when a part of the same path is already committed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum IfPresent {
    /// Keep it: its key is a digest of everything its rows depend on, so it holds these rows
    /// (resumable runs, rescore versions, caches).
    Keep,
    /// Put the new rows in its place (commands that rewrite a table under a fixed key).
    Replace,
}

/// One committed part.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct CommittedPart {
    /// Relative path of the part.
    pub path: String,
    pub rows: u64,
    /// Whether this call wrote it (false: an identical part was already there).
    pub written: bool,
}

impl CommittedPart {
    /// The part as a table summary of one part.
    pub fn summary(&self) -> TableSummary {
        TableSummary { rows: self.rows, parts: vec![self.path.clone()] }
    }
}

impl Output {
    /// Encodes rows as one Parquet part and puts it atomically (see [`Output::put`]), unless
    /// `if_present` keeps a part already at that path.
    pub fn commit_part<T: Table>(
        &self,
        partition: Option<&str>,
        key: &str,
        rows: &[T],
        if_present: IfPresent,
    ) -> Result<CommittedPart, OutputError> {
        let path = part_path(T::NAME, partition, key);
        // A damaged part (truncated by hand, a full disk outside an atomic put) is written
        // again rather than kept, so that re-running the job repairs it.
        let present = if_present == IfPresent::Keep && self.part_state(&path)? == PartState::Whole;
        if !present {
            let bytes =
                crate::rows_to_parquet(rows).map_err(|error| OutputError::Table { key: path.clone(), error })?;
            self.put(&path, bytes)?;
        }
        Ok(CommittedPart { path, rows: rows.len() as u64, written: !present })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{ErrorRow, Location};

    #[test]
    fn paths_and_keys_round_trip() {
        assert_eq!(part_path("pdm_scores", Some("bucket=0003"), "ab-cd"), "pdm_scores/bucket=0003/part-ab-cd.parquet");
        assert_eq!(part_path("errors", None, "00000"), "errors/part-00000.parquet");
        assert_eq!(part_key("pdm_scores/bucket=0003/part-ab-cd.parquet"), Some("ab-cd"));
        assert_eq!(part_key("errors/ingest.parquet"), None);
    }

    #[test]
    fn keep_leaves_a_present_part_and_replace_rewrites_it() {
        let dir = tempfile::tempdir().unwrap();
        let output = Output::open(&Location::Local(dir.path().join("run"))).unwrap();
        let first = vec![ErrorRow::new("ingest", "a.json", "lane 1", "bad")];
        let second = vec![ErrorRow::new("ingest", "b.json", "lane 2", "worse")];
        let written = output.commit_part(None, "k", &first, IfPresent::Keep).unwrap();
        assert!(written.written);
        assert_eq!(written.path, "errors/part-k.parquet");
        let kept = output.commit_part(None, "k", &second, IfPresent::Keep).unwrap();
        assert!(!kept.written);
        assert_eq!(output.read_table::<ErrorRow>().unwrap(), first, "a present part is kept");
        output.commit_part(None, "k", &second, IfPresent::Replace).unwrap();
        assert_eq!(output.read_table::<ErrorRow>().unwrap(), second, "replace rewrites it");
    }
}
