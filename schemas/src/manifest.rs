//! `manifest.json`: the provenance every output folder carries.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

/// Digest of one input file.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct InputDigest {
    pub path: String,
    pub bytes: u64,
    /// BLAKE3 of the file's content, hex.
    pub blake3: String,
}

/// What one table of the output holds.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct TableSummary {
    pub rows: u64,
    /// Object keys of the committed parts, relative to the output root.
    pub parts: Vec<String>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Manifest {
    /// The command that wrote this output, as typed.
    pub command_line: Vec<String>,
    /// `collisiongen <version> (<git revision>)`.
    pub code_version: String,
    pub schema_version: String,
    /// When the command started, seconds since the Unix epoch.
    pub started_unix_s: u64,
    pub wall_time_s: f64,
    /// The settings the command ran with (job spec or flags), as JSON.
    pub config: serde_json::Value,
    pub inputs: Vec<InputDigest>,
    pub tables: BTreeMap<String, TableSummary>,
    /// Earlier commands that wrote into the same output, oldest first.
    #[serde(default)]
    pub history: Vec<ManifestStep>,
}

/// One earlier command of an output's history.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ManifestStep {
    pub command_line: Vec<String>,
    pub code_version: String,
    pub started_unix_s: u64,
    pub wall_time_s: f64,
    pub config: serde_json::Value,
    /// Tables the output held after that command.
    pub tables: Vec<String>,
}

impl Manifest {
    /// This manifest as a history entry of a later one.
    pub fn as_step(&self) -> ManifestStep {
        ManifestStep {
            command_line: self.command_line.clone(),
            code_version: self.code_version.clone(),
            started_unix_s: self.started_unix_s,
            wall_time_s: self.wall_time_s,
            config: self.config.clone(),
            tables: self.tables.keys().cloned().collect(),
        }
    }

    /// Digest over all input digests and the config: two outputs with the same value were made
    /// from the same inputs with the same settings.
    pub fn input_digest(&self) -> String {
        let mut hasher = blake3::Hasher::new();
        for input in &self.inputs {
            hasher.update(input.path.as_bytes());
            hasher.update(input.blake3.as_bytes());
        }
        hasher.update(self.config.to_string().as_bytes());
        hasher.finalize().to_hex().to_string()
    }
}
