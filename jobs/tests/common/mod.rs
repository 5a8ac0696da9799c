//! Helpers shared by the binary's end-to-end tests.
#![allow(dead_code)]

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;

pub fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).parent().expect("jobs/ sits in the workspace").to_path_buf()
}

pub fn ok(args: &[&str]) -> String {
    let output = Command::new(env!("CARGO_BIN_EXE_collisiongen"))
        .current_dir(root())
        .args(args)
        .output()
        .expect("the collisiongen binary runs");
    let stdout = String::from_utf8_lossy(&output.stdout).to_string();
    assert!(
        output.status.success(),
        "collisiongen {args:?} failed:\n{stdout}\n{}",
        String::from_utf8_lossy(&output.stderr)
    );
    stdout
}

/// A spec small enough for a test: 240 candidates, 16 trajectories, 24 regular samples.
pub fn small_spec(dir: &Path) -> PathBuf {
    let text = std::fs::read_to_string(root().join("jobs/specs/demo.toml")).unwrap();
    let path = dir.join("small.toml");
    std::fs::write(&path, text).unwrap();
    path
}

pub fn small_run(spec: &Path, out: &Path, workers: &str, extra: &[&str]) -> String {
    let mut args = vec![
        "run",
        spec.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "-w",
        workers,
        "--set",
        "generator.candidates=240",
        "--set",
        "prompts.per_set=40",
        "--set",
        "vocabulary.subset=16",
        "--set",
        "regular.max_samples=24",
        "--set",
        "output.parts=4",
    ];
    args.extend_from_slice(extra);
    ok(&args)
}

/// Every Parquet file below `dir`, sorted.
pub fn parquet_files(dir: &Path) -> Vec<PathBuf> {
    let mut files = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(dir) = stack.pop() {
        for entry in std::fs::read_dir(&dir).unwrap() {
            let path = entry.unwrap().path();
            if path.is_dir() {
                stack.push(path);
            } else if path.extension().is_some_and(|e| e == "parquet") {
                files.push(path);
            }
        }
    }
    files.sort();
    files
}

/// Every Parquet part of an output: relative path → BLAKE3 of its bytes.
pub fn part_digests(out: &Path) -> BTreeMap<String, String> {
    parquet_files(out)
        .into_iter()
        .map(|path| {
            let relative = path.strip_prefix(out).unwrap().to_string_lossy().to_string();
            (relative, blake3::hash(&std::fs::read(&path).unwrap()).to_hex().to_string())
        })
        .collect()
}

pub fn manifest_run(out: &Path) -> serde_json::Value {
    let manifest: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("manifest.json")).unwrap()).unwrap();
    manifest["config"]["run"].clone()
}

/// [`part_digests`] of the current version only (no `versions/`, no `changes`).
pub fn current_tables(out: &Path) -> BTreeMap<String, String> {
    part_digests(out).into_iter().filter(|(k, _)| !k.starts_with("versions/") && !k.starts_with("changes/")).collect()
}

/// Runs the binary with extra environment, success or not.
pub fn run_with_env(args: &[&str], env: &[(&str, &str)]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_collisiongen"))
        .current_dir(root())
        .args(args)
        .envs(env.iter().copied())
        .output()
        .expect("the collisiongen binary runs")
}

/// Rows of a DuckDB query (one line each, columns joined by a tab) over an output.
pub fn duckdb(out: &Path, query: &str) -> Vec<String> {
    let script = "import duckdb, sys\nout, q = sys.argv[1], sys.argv[2]\n\
                  for row in duckdb.connect().execute(q.replace('OUT', out)).fetchall():\n    \
                  print('\\t'.join(str(v) for v in row))\n";
    let output = Command::new("python3").arg("-c").arg(script).arg(out).arg(query).output().expect("python3 runs");
    assert!(output.status.success(), "{query}\n{}", String::from_utf8_lossy(&output.stderr));
    String::from_utf8_lossy(&output.stdout).lines().map(str::to_string).collect()
}
