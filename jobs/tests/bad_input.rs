//! Bad input given to the binary: every job spec of `tests/corpus/specs/` and every damaged
//! output of `tests/corpus/outputs/` fails at once with a message naming the key or file, exit
//! status 1 and no panic; values no run can mean are refused by `run`, `rescore`, `step1` and
//! `pool` alike.

mod common;

use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::time::{Duration, Instant};

use common::{root, small_run, small_spec};

fn corpus(folder: &str) -> PathBuf {
    root().join("tests/corpus").join(folder)
}

/// `# key: value` header lines of a corpus spec.
fn headers<'a>(text: &'a str, key: &str) -> Vec<&'a str> {
    let prefix = format!("# {key}: ");
    text.lines().filter_map(|l| l.strip_prefix(prefix.as_str())).collect()
}

/// Asserts a refusal: exit status 1 (not a panic's 101), the expected words (in the error or in
/// what was printed before it), no backtrace.
fn assert_refused(output: &Output, expect: &str, what: &str) {
    let stderr = format!("{}{}", String::from_utf8_lossy(&output.stdout), String::from_utf8_lossy(&output.stderr));
    assert_eq!(output.status.code(), Some(1), "{what}: exit status {:?}\n{stderr}", output.status);
    assert!(stderr.contains(expect), "{what}: expected {expect:?} in\n{stderr}");
    assert!(!stderr.contains("panicked") && !stderr.contains("RUST_BACKTRACE"), "{what}: {stderr}");
}

fn collisiongen(args: &[&str], cwd: &Path, env: &[(String, String)]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_collisiongen"))
        .current_dir(cwd)
        .args(args)
        .env("COLLISIONGEN_PROGRESS", "off")
        .env_remove("AWS_ACCESS_KEY_ID")
        .env_remove("AWS_SECRET_ACCESS_KEY")
        .env_remove("AWS_ENDPOINT")
        .env_remove("AWS_ENDPOINT_URL")
        .envs(env.iter().map(|(k, v)| (k.as_str(), v.as_str())))
        .output()
        .expect("the collisiongen binary runs")
}

#[test]
fn every_corpus_spec_is_refused_before_any_work() {
    let mut specs: Vec<PathBuf> = std::fs::read_dir(corpus("specs")).unwrap().map(|e| e.unwrap().path()).collect();
    specs.sort();
    assert!(specs.len() >= 20, "the spec corpus holds {} files", specs.len());
    for spec in specs {
        let text = std::fs::read_to_string(&spec).unwrap();
        let expect = headers(&text, "expect");
        assert_eq!(expect.len(), 1, "{}: one `# expect:` line", spec.display());
        let env: Vec<(String, String)> = headers(&text, "env")
            .into_iter()
            .map(|kv| kv.split_once('=').map(|(k, v)| (k.to_string(), v.to_string())).unwrap())
            .collect();
        // In an empty folder, without --out: a refused spec must not create its output.
        let cwd = tempfile::tempdir().unwrap();
        let started = Instant::now();
        let output = collisiongen(&["run", spec.to_str().unwrap()], cwd.path(), &env);
        let name = spec.file_name().unwrap().to_string_lossy().to_string();
        assert_refused(&output, expect[0], &name);
        assert!(started.elapsed() < Duration::from_secs(20), "{name}: refused after {:?}", started.elapsed());
        let left: Vec<_> = std::fs::read_dir(cwd.path()).unwrap().collect();
        assert!(left.is_empty(), "{name}: a refused spec wrote {left:?}");
    }
}

/// What a damaged-output case of `tests/corpus/outputs/cases.toml` does.
#[derive(serde::Deserialize)]
struct Case {
    file: String,
    replaces: String,
    command: Vec<String>,
    expect: String,
}

#[derive(serde::Deserialize)]
struct Cases {
    case: Vec<Case>,
}

/// Copies a folder tree.
fn copy_tree(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for entry in std::fs::read_dir(from).unwrap() {
        let entry = entry.unwrap();
        let target = to.join(entry.file_name());
        if entry.file_type().unwrap().is_dir() {
            copy_tree(&entry.path(), &target);
        } else {
            std::fs::copy(entry.path(), &target).unwrap();
        }
    }
}

/// `table/*`: the table's first part (sorted); anything else: that path.
fn target_of(out: &Path, replaces: &str) -> PathBuf {
    let Some(table) = replaces.strip_suffix("/*") else { return out.join(replaces) };
    let parts = common::parquet_files(&out.join(table));
    parts.into_iter().next().unwrap_or_else(|| panic!("{replaces}: no part in the test run"))
}

/// Small outputs, values out of range and damaged tables share one real run.
#[test]
fn values_out_of_range_and_damaged_outputs_are_refused_by_every_command() {
    let dir = tempfile::tempdir().unwrap();
    let spec = small_spec(dir.path());
    let run = dir.path().join("run");
    small_run(&spec, &run, "2", &[]);
    let run_text = run.to_str().unwrap();
    let here = root();

    // The same bad values through every door.
    for (set, expect) in [
        ("filter.lane_deviation_m=-1", "filter.lane_deviation_m = -1: a finite distance in metres, > 0"),
        ("filter.heading_deviation_deg=nan", "filter.heading_deviation_deg = NaN: an angle in degrees"),
        ("scorer.progress_weight=inf", "scorer.progress_weight = inf: a finite number ≥ 0"),
        ("split.collision_test_fraction=-0.5", "split.collision_test_fraction = -0.5: a share between 0 and 1"),
        ("feasibility.min_score=nan", "feasibility.min_score = NaN"),
        ("generator.candidates=100000000000", "at most 10000000 slots in one run"),
    ] {
        let fresh = dir.path().join("never");
        let output =
            collisiongen(&["run", spec.to_str().unwrap(), "--out", fresh.to_str().unwrap(), "--set", set], &here, &[]);
        assert_refused(&output, expect, &format!("run --set {set}"));
        assert!(!fresh.exists(), "run --set {set} created its output");
        if !set.starts_with("generator.") {
            let output = collisiongen(&["rescore", run_text, "--set", set], &here, &[]);
            assert_refused(&output, expect, &format!("rescore --set {set}"));
        }
    }
    let changes = dir.path().join("changes.toml");
    std::fs::write(&changes, "[filter]\nheading_deviation_deg = 400.0\n").unwrap();
    let output = collisiongen(&["rescore", run_text, "--spec", changes.to_str().unwrap()], &here, &[]);
    assert_refused(&output, "filter.heading_deviation_deg = 400", "rescore --spec");
    for (command, flag, value, expect) in [
        ("step1", "--lane-deviation", "-1", "--lane-deviation -1: a finite distance in metres, > 0"),
        ("step1", "--heading-deviation", "nan", "--heading-deviation NaN: an angle in degrees"),
        ("pool", "--lane-deviation", "inf", "--lane-deviation inf: a finite distance"),
    ] {
        let mut args = vec![command, run_text, flag, value];
        if command == "pool" {
            args.push("--no-write");
        }
        let output = collisiongen(&args, &here, &[]);
        assert_refused(&output, expect, &format!("{command} {flag} {value}"));
    }
    assert_eq!(
        collisiongen(&["inspect", run_text], &here, &[]).status.code(),
        Some(0),
        "the run itself is whole after the refusals"
    );

    // Damaged copies of the run.
    let cases: Cases = toml::from_str(&std::fs::read_to_string(corpus("outputs").join("cases.toml")).unwrap()).unwrap();
    assert!(cases.case.len() >= 10);
    for (i, case) in cases.case.iter().enumerate() {
        let copy = dir.path().join(format!("damaged-{i}"));
        copy_tree(&run, &copy);
        std::fs::copy(corpus("outputs").join(&case.file), target_of(&copy, &case.replaces)).unwrap();
        let copy_text = copy.to_str().unwrap();
        let mut args: Vec<&str> = vec![case.command[0].as_str(), copy_text];
        args.extend(case.command[1..].iter().map(String::as_str));
        let output = collisiongen(&args, &here, &[]);
        assert_refused(
            &output,
            &case.expect,
            &format!("{} on {} in place of {}", case.command[0], case.file, case.replaces),
        );
    }
}
