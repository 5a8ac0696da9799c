//! The learned generator end to end: `collisiongen generator train` on the shipped logs (the
//! tiny config), its loss, determinism and resume, `realism --learned`, and a run decoding with
//! `generator.decoder = "learned"`.

mod common;

use std::path::Path;

use common::{current_tables, duckdb, ok, root, run_with_env, small_run, small_spec};

fn train(out: &Path, checkpoint: &Path, extra: &[&str]) -> String {
    let config = root().join("learned/configs/tiny.toml");
    let mut args = vec![
        "generator",
        "train",
        out.to_str().unwrap(),
        "--checkpoint",
        checkpoint.to_str().unwrap(),
        "--config",
        config.to_str().unwrap(),
    ];
    args.extend_from_slice(extra);
    ok(&args)
}

/// (step, loss) of a checkpoint's training log.
fn losses(checkpoint: &Path) -> Vec<(u32, f64)> {
    duckdb(checkpoint, "SELECT step, loss FROM 'OUT/generator_training_log.parquet' ORDER BY step")
        .iter()
        .map(|line| {
            let (step, loss) = line.split_once('\t').unwrap();
            (step.parse().unwrap(), loss.parse().unwrap())
        })
        .collect()
}

#[test]
fn the_generator_trains_resumes_and_decodes_runs_deterministically() {
    let dir = tempfile::tempdir().unwrap();
    let data = dir.path().join("data");
    ok(&["ingest", root().join("data").to_str().unwrap(), "--out", data.to_str().unwrap(), "--quiet"]);

    // Trained end to end, the loss falls.
    let whole = dir.path().join("whole");
    let stdout = train(&data, &whole, &[]);
    assert!(stdout.contains("trained 75 steps"), "{stdout}");
    let log = losses(&whole);
    assert_eq!(log.len(), 75);
    let mean = |rows: &[(u32, f64)]| rows.iter().map(|r| r.1).sum::<f64>() / rows.len() as f64;
    let (first, last) = (mean(&log[..10]), mean(&log[65..]));
    assert!(last < 0.8 * first, "the loss did not fall: {first:.3} → {last:.3}");

    // Stopped and resumed, it ends where the uninterrupted run ends, weight for weight.
    let resumed = dir.path().join("resumed");
    train(&data, &resumed, &["--stop-after", "20"]);
    assert_eq!(losses(&resumed).len(), 20);
    train(&data, &resumed, &["--resume"]);
    assert_eq!(losses(&resumed), log);
    let shown = ok(&["generator", "show", whole.to_str().unwrap()]);
    assert!(shown.contains("step 75 of 75") && shown.contains("loss_motion"), "{shown}");

    // Realism compares it with the lane decoder on the fold it held out; the resumed weights
    // decode exactly as the uninterrupted ones (burnpack files differ in their random param ids).
    let realism = ok(&["realism", data.to_str().unwrap(), "--learned", whole.to_str().unwrap()]);
    assert_eq!(ok(&["realism", data.to_str().unwrap(), "--learned", resumed.to_str().unwrap()]), realism);
    let row = realism.lines().find(|l| l.starts_with("learned generator")).unwrap_or_else(|| panic!("{realism}"));
    let windows: usize = row.split_whitespace().nth(2).unwrap().parse().unwrap();
    assert!(windows > 10, "{realism}");

    // A run decodes with it, the same rows on one worker and on two.
    let spec = small_spec(dir.path());
    let learned = ["--set", "generator.decoder=learned", "--set"];
    let checkpoint = format!("generator.checkpoint={}", whole.display());
    let extra: Vec<&str> = learned.iter().copied().chain([checkpoint.as_str()]).collect();
    let (one, two) = (dir.path().join("one"), dir.path().join("two"));
    small_run(&spec, &one, "1", &extra);
    small_run(&spec, &two, "2", &extra);
    assert_eq!(current_tables(&one).len(), current_tables(&two).len());
    for table in ["candidates", "step1_verdicts", "datasets"] {
        let query = format!("SELECT * FROM 'OUT/{table}/**/*.parquet' ORDER BY ALL");
        assert_eq!(duckdb(&one, &query), duckdb(&two, &query), "{table}");
    }
    let kept = duckdb(&one, "SELECT count(*) FROM 'OUT/datasets/**/*.parquet' WHERE dataset = 'collision'");
    assert!(kept[0].parse::<usize>().unwrap() > 0, "no collision scenario kept");

    // Without a checkpoint, or with one that is not there, the run says what to do.
    let refused = run_with_env(&["run", spec.to_str().unwrap(), "--set", "generator.decoder=learned"], &[]);
    assert!(!refused.status.success());
    assert!(String::from_utf8_lossy(&refused.stderr).contains("generator.checkpoint"));
    let missing = run_with_env(
        &[
            "run",
            spec.to_str().unwrap(),
            "--out",
            dir.path().join("never").to_str().unwrap(),
            "--set",
            "generator.decoder=learned",
            "--set",
            "generator.checkpoint=/no/such/checkpoint",
        ],
        &[],
    );
    assert!(!missing.status.success());
    let stderr = String::from_utf8_lossy(&missing.stderr);
    assert!(stderr.contains("generator train"), "{stderr}");
}
