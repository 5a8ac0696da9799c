//! The learned generator end to end: `safefusion generator train` on the shipped logs (the tiny
//! config), its loss, determinism and resume, `collisiongen realism --learned`, and a
//! `collisiongen run` decoding with `generator.decoder = "learned"`.
//!
//! The logs come from the `collisiongen` binary, which `cargo test --workspace` builds beside
//! this test's binary.

use std::path::{Path, PathBuf};
use std::process::Command;

use schemas::{CandidateRow, DatasetRow, GeneratorTrainingLogRow, Output, Step1VerdictRow, Table};

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).parent().unwrap().to_path_buf()
}

fn collisiongen() -> PathBuf {
    let exe = std::env::current_exe().unwrap();
    let binary = exe.parent().and_then(Path::parent).unwrap().join("collisiongen");
    assert!(binary.exists(), "{} is missing: run `cargo test --workspace`", binary.display());
    binary
}

fn output(program: &Path, args: &[&str]) -> std::process::Output {
    Command::new(program).current_dir(root()).env("COLLISIONGEN_PROGRESS", "off").args(args).output().unwrap()
}

fn ok(program: &Path, args: &[&str]) -> String {
    let out = output(program, args);
    let stdout = String::from_utf8_lossy(&out.stdout).to_string();
    assert!(out.status.success(), "{args:?} failed:\n{stdout}\n{}", String::from_utf8_lossy(&out.stderr));
    stdout
}

fn train(data: &Path, checkpoint: &Path, extra: &[&str]) -> String {
    let config = root().join("operators/learned/configs/tiny.toml");
    let mut args = vec![
        "generator",
        "train",
        data.to_str().unwrap(),
        "--checkpoint",
        checkpoint.to_str().unwrap(),
        "--config",
        config.to_str().unwrap(),
    ];
    args.extend_from_slice(extra);
    ok(Path::new(env!("CARGO_BIN_EXE_safefusion")), &args)
}

fn log(checkpoint: &Path) -> Vec<(u32, f64)> {
    let bytes = std::fs::read(checkpoint.join("generator_training_log.parquet")).unwrap();
    let rows: Vec<GeneratorTrainingLogRow> = schemas::rows_from_parquet(bytes::Bytes::from(bytes)).unwrap();
    rows.iter().map(|r| (r.step, r.loss)).collect()
}

/// A table's rows, formatted and sorted (parts and row order may differ between runs).
fn rows<T: Table + std::fmt::Debug>(out: &Path) -> Vec<String> {
    let output = Output::open_text(out.to_str().unwrap()).unwrap();
    let mut rows: Vec<String> = output.read_table::<T>().unwrap().iter().map(|r| format!("{r:?}")).collect();
    rows.sort();
    rows
}

fn small_run(out: &Path, workers: &str, extra: &[&str]) -> std::process::Output {
    let mut args = vec![
        "run",
        "jobs/specs/demo.toml",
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
    output(&collisiongen(), &args)
}

#[test]
fn the_generator_trains_resumes_and_decodes_runs_deterministically() {
    let dir = tempfile::tempdir().unwrap();
    let data = dir.path().join("data");
    let cg = collisiongen();
    ok(&cg, &["ingest", root().join("data").to_str().unwrap(), "--out", data.to_str().unwrap(), "--quiet"]);

    // Trained end to end, the loss falls.
    let whole = dir.path().join("whole");
    let stdout = train(&data, &whole, &[]);
    assert!(stdout.contains("trained 75 steps"), "{stdout}");
    let losses = log(&whole);
    assert_eq!(losses.len(), 75);
    let mean = |rows: &[(u32, f64)]| rows.iter().map(|r| r.1).sum::<f64>() / rows.len() as f64;
    let (first, last) = (mean(&losses[..10]), mean(&losses[65..]));
    assert!(last < 0.8 * first, "the loss did not fall: {first:.3} → {last:.3}");

    // Stopped and resumed, it takes the same steps as the uninterrupted run.
    let resumed = dir.path().join("resumed");
    train(&data, &resumed, &["--stop-after", "20"]);
    assert_eq!(log(&resumed).len(), 20);
    train(&data, &resumed, &["--resume"]);
    assert_eq!(log(&resumed), losses);
    let shown = ok(Path::new(env!("CARGO_BIN_EXE_safefusion")), &["generator", "show", whole.to_str().unwrap()]);
    assert!(shown.contains("step 75 of 75") && shown.contains("loss_motion"), "{shown}");

    // Realism compares it with the lane decoder on the fold it held out; the resumed weights
    // decode exactly as the uninterrupted ones (burnpack files differ in their random param ids).
    let realism = ok(&cg, &["realism", data.to_str().unwrap(), "--learned", whole.to_str().unwrap()]);
    assert_eq!(ok(&cg, &["realism", data.to_str().unwrap(), "--learned", resumed.to_str().unwrap()]), realism);
    let row = realism.lines().find(|l| l.starts_with("learned generator")).unwrap_or_else(|| panic!("{realism}"));
    let windows: usize = row.split_whitespace().nth(2).unwrap().parse().unwrap();
    assert!(windows > 10, "{realism}");

    // A run decodes with it: the same rows on one worker and on two.
    let checkpoint = format!("generator.checkpoint={}", whole.display());
    let learned = ["--set", "generator.decoder=learned", "--set", checkpoint.as_str()];
    let (one, two) = (dir.path().join("one"), dir.path().join("two"));
    for (out, workers) in [(&one, "1"), (&two, "2")] {
        let result = small_run(out, workers, &learned);
        assert!(result.status.success(), "{}", String::from_utf8_lossy(&result.stderr));
    }
    assert_eq!(rows::<CandidateRow>(&one), rows::<CandidateRow>(&two));
    assert_eq!(rows::<Step1VerdictRow>(&one), rows::<Step1VerdictRow>(&two));
    assert_eq!(rows::<DatasetRow>(&one), rows::<DatasetRow>(&two));
    let kept = Output::open_text(one.to_str().unwrap()).unwrap().read_table::<DatasetRow>().unwrap();
    assert!(kept.iter().any(|r| r.dataset == "collision"), "no collision scenario kept");
    // The learned decoder placed the background: the lane decoder's pool differs.
    let lane = dir.path().join("lane");
    assert!(small_run(&lane, "2", &[]).status.success());
    assert_ne!(rows::<CandidateRow>(&lane), rows::<CandidateRow>(&one));

    // Without a checkpoint, or with one that is not there, the run says what to do.
    let refused = small_run(&dir.path().join("never"), "1", &["--set", "generator.decoder=learned"]);
    assert!(!refused.status.success());
    assert!(String::from_utf8_lossy(&refused.stderr).contains("generator.checkpoint"));
    let missing = small_run(
        &dir.path().join("never"),
        "1",
        &["--set", "generator.decoder=learned", "--set", "generator.checkpoint=/no/such/checkpoint"],
    );
    assert!(!missing.status.success());
    let stderr = String::from_utf8_lossy(&missing.stderr);
    assert!(stderr.contains("safefusion generator train"), "{stderr}");
}
