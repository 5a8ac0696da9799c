//! `safefusion train`, `eval` and `report` on a real collisiongen output, and the evaluation
//! checked against the pipeline's own PDM scores.
//!
//! The output comes from the `collisiongen` binary, which `cargo test --workspace` builds beside
//! this test's binary.

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::process::Command;

use collisiongen_train::eval::read_evaluations;
use pdm::scorer::{ScorerConfig, SubScores, totals};
use schemas::{EvaluationRow, PdmScoreRow};
use schemas::{Location, Output};

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).parent().unwrap().to_path_buf()
}

fn collisiongen() -> PathBuf {
    let exe = std::env::current_exe().unwrap();
    let profile_dir = exe.parent().and_then(Path::parent).unwrap();
    let binary = profile_dir.join("collisiongen");
    assert!(
        binary.exists(),
        "{} is missing: build it first (`cargo build --release -p collisiongen-jobs`, or run `cargo test --workspace`)",
        binary.display()
    );
    binary
}

fn run(program: &Path, args: &[&str]) -> String {
    run_showing(program, args, "off").0
}

/// Runs with `COLLISIONGEN_PROGRESS = progress` (a line every 0.2 s in `lines` mode); returns
/// stdout and stderr.
fn run_showing(program: &Path, args: &[&str], progress: &str) -> (String, String) {
    let output = Command::new(program)
        .current_dir(root())
        .env("COLLISIONGEN_PROGRESS", progress)
        .env("COLLISIONGEN_PROGRESS_SECONDS", "0.2")
        .args(args)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&output.stdout).to_string();
    let stderr = String::from_utf8_lossy(&output.stderr).to_string();
    assert!(output.status.success(), "{} {args:?} failed:\n{stdout}\n{stderr}", program.display());
    (stdout, stderr)
}

fn safefusion(args: &[&str]) -> String {
    run(Path::new(env!("CARGO_BIN_EXE_safefusion")), args)
}

/// `collisiongen run` of the demo spec at a test's size into `out`: a 16-entry vocabulary, 24
/// regular samples, and `overrides` (KEY=VALUE) on top.
fn small_pipeline_output(out: &str, overrides: &[&str]) {
    let mut args = vec!["run", "jobs/specs/demo.toml", "--out", out];
    for set in ["vocabulary.subset=16", "regular.max_samples=24"].iter().chain(overrides) {
        args.extend(["--set", set]);
    }
    run(&collisiongen(), &args);
}

const SMALL_MODEL: &[&str] = &[
    "--set",
    "data.vocabulary_size=16",
    "--set",
    "model.d_model=16",
    "--set",
    "model.d_ffn=32",
    "--set",
    "model.heads=2",
    "--set",
    "model.head_hidden=16",
    "--set",
    "optim.epochs=1",
    "--set",
    "optim.batch_size=8",
];

#[test]
fn train_eval_and_report_on_a_pipeline_output() {
    let dir = tempfile::tempdir().unwrap();
    let data = dir.path().join("data");
    let data_arg = data.to_str().unwrap();
    small_pipeline_output(data_arg, &["generator.candidates=240", "prompts.per_set=40", "output.parts=4"]);

    let run_dir = dir.path().join("regular");
    let mut args =
        vec!["train", "--data", data_arg, "--config", "train/configs/cpu.toml", "--run", run_dir.to_str().unwrap()];
    args.extend_from_slice(SMALL_MODEL);
    let stdout = safefusion(&args);
    assert!(stdout.contains("trained"), "{stdout}");
    for file in [
        "config.toml",
        "training_log.parquet",
        "checkpoint/model.bpk",
        "checkpoint/optimizer.bpk",
        "checkpoint/state.json",
    ] {
        assert!(run_dir.join(file).exists(), "{file} is missing");
    }

    // Fine-tuning on both datasets from the regular-only weights.
    let tuned = dir.path().join("safefusion");
    let mut args = vec![
        "train",
        "--data",
        data_arg,
        "--config",
        "train/configs/cpu.toml",
        "--run",
        tuned.to_str().unwrap(),
        "--init",
        run_dir.to_str().unwrap(),
        "--set",
        "mixing.strategy=\"random\"",
        "--set",
        "mixing.ratio=2.0",
    ];
    args.extend_from_slice(SMALL_MODEL);
    // In a log (stderr not a terminal), progress comes as plain lines: stage, counts, rate.
    let (_, stderr) = run_showing(Path::new(env!("CARGO_BIN_EXE_safefusion")), &args, "lines");
    assert!(stderr.lines().any(|l| l.starts_with("safefusion training: 0/") && l.contains(" steps (")), "{stderr}");
    assert!(stderr.lines().any(|l| l.starts_with("safefusion training: done, ")), "{stderr}");
    assert!(!stderr.contains('\r'), "no bar drawing in a log: {stderr:?}");

    let eval = dir.path().join("eval");
    safefusion(&[
        "eval",
        "--data",
        data_arg,
        "--out",
        eval.to_str().unwrap(),
        "--learned",
        run_dir.to_str().unwrap(),
        "--learned",
        &format!("tuned={}", tuned.display()),
        "--splits",
        "train,test",
        "--epdms",
    ]);
    let rows = read_evaluations(&eval).unwrap();
    // NAVSIM v2's columns: every row has them, and EPDMS is NC·DAC·DDC·TLC·(5·EP + 5·TTC +
    // 2·LK + 2·HC)/14 of the row's own v2 sub-scores (EC has no plan of the previous frame).
    for row in &rows {
        let e = row.epdms.unwrap_or_else(|| panic!("{} on {}: no EPDMS", row.planner, row.scenario_id));
        let product = e.no_at_fault_collisions
            * e.drivable_area_compliance
            * e.driving_direction_compliance
            * e.traffic_light_compliance;
        let weighted = 5.0 * e.ego_progress
            + 5.0 * e.time_to_collision_within_bound
            + 2.0 * e.lane_keeping
            + 2.0 * e.history_comfort;
        assert_eq!(e.score, product * (weighted / 14.0), "{} on {}", row.planner, row.scenario_id);
    }
    assert!(rows.iter().any(|r| r.epdms.unwrap().lane_keeping == 0.0), "some planner leaves its lane for 2 s");
    let planners: std::collections::BTreeSet<&str> = rows.iter().map(|r| r.planner.as_str()).collect();
    assert_eq!(
        planners.into_iter().collect::<Vec<_>>(),
        ["constant_velocity", "idm", "learned:regular", "learned:tuned", "pdm_closed"]
    );

    let output = Output::open(&Location::parse(data_arg).unwrap()).unwrap();
    let scores: HashMap<String, PdmScoreRow> =
        output.read_table::<PdmScoreRow>().unwrap().into_iter().map(|r| (r.scenario_id.clone(), r)).collect();
    let learned: Vec<&EvaluationRow> = rows.iter().filter(|r| r.planner == "learned:regular").collect();
    assert!(learned.len() >= 20, "only {} scenes evaluated", learned.len());
    assert!(learned.iter().any(|r| r.dataset == "collision") && learned.iter().any(|r| r.dataset == "regular"));
    let config = ScorerConfig::navsim_v1_1();
    for row in &learned {
        // The chosen entry, re-simulated on the scene rebuilt from the tables, scores what the
        // pipeline's step 2 stored for it; the pair with PDM-Closed re-derives EP and the total.
        let stored = &scores[&row.scenario_id];
        let e = row.vocabulary_entry.unwrap() as usize;
        let t = &stored.trajectories;
        let c = &stored.pdm_closed;
        let context = format!("{} entry {e}", row.scenario_id);
        assert_eq!(row.no_at_fault_collisions, t.no_at_fault_collisions[e], "{context}: NC");
        assert_eq!(row.drivable_area_compliance, t.drivable_area_compliance[e], "{context}: DAC");
        assert_eq!(row.driving_direction_compliance, t.driving_direction_compliance[e], "{context}: DDC");
        assert_eq!(row.time_to_collision_within_bound, t.time_to_collision_within_bound[e], "{context}: TTC");
        assert_eq!(row.comfort, t.comfort[e], "{context}: C");
        let pair = |closed: f64, entry: f64| [closed, entry];
        let derived = totals(
            &SubScores {
                no_at_fault_collisions: &pair(c.no_at_fault_collisions, t.no_at_fault_collisions[e]),
                drivable_area_compliance: &pair(c.drivable_area_compliance, t.drivable_area_compliance[e]),
                driving_direction_compliance: &pair(c.driving_direction_compliance, t.driving_direction_compliance[e]),
                time_to_collision_within_bound: &pair(
                    c.time_to_collision_within_bound,
                    t.time_to_collision_within_bound[e],
                ),
                comfort: &pair(c.comfort, t.comfort[e]),
                progress_raw_m: &pair(c.progress_raw_m, t.progress_raw_m[e]),
                extended: None,
            },
            &config,
        );
        assert!(
            (row.ego_progress - derived.ego_progress[1]).abs() < 1e-9,
            "{context}: EP {} vs {}",
            row.ego_progress,
            derived.ego_progress[1]
        );
        assert!((row.score - derived.score[1]).abs() < 1e-9, "{context}: score {} vs {}", row.score, derived.score[1]);
    }

    // PDM-Closed: the evaluation's numbers are the reference row step 2 stored, paired with itself.
    for row in rows.iter().filter(|r| r.planner == "pdm_closed") {
        let c = &scores[&row.scenario_id].pdm_closed;
        let id = &row.scenario_id;
        assert_eq!(row.no_at_fault_collisions, c.no_at_fault_collisions, "{id}: NC");
        assert_eq!(row.drivable_area_compliance, c.drivable_area_compliance, "{id}: DAC");
        assert_eq!(row.driving_direction_compliance, c.driving_direction_compliance, "{id}: DDC");
        assert_eq!(row.time_to_collision_within_bound, c.time_to_collision_within_bound, "{id}: TTC");
        assert_eq!(row.comfort, c.comfort, "{id}: C");
        let same = |v: f64| [v, v];
        let derived = totals(
            &SubScores {
                no_at_fault_collisions: &same(c.no_at_fault_collisions),
                drivable_area_compliance: &same(c.drivable_area_compliance),
                driving_direction_compliance: &same(c.driving_direction_compliance),
                time_to_collision_within_bound: &same(c.time_to_collision_within_bound),
                comfort: &same(c.comfort),
                progress_raw_m: &same(c.progress_raw_m),
                extended: None,
            },
            &config,
        );
        assert!((row.ego_progress - derived.ego_progress[1]).abs() < 1e-9, "{id}: EP");
        assert!((row.score - derived.score[1]).abs() < 1e-9, "{id}: score {} vs {}", row.score, derived.score[1]);
    }

    let stdout = safefusion(&[
        "report",
        eval.to_str().unwrap(),
        "--baseline",
        "learned:regular",
        "--ablations",
        "learned:regular,learned:tuned",
    ]);
    for title in [
        "Collision test (Table III)",
        "Regular test (Table IV)",
        "Hard regular samples (Table V)",
        "(Table VI)",
        "(Table VII)",
    ] {
        assert!(stdout.contains(title), "the report lacks {title}:\n{stdout}");
    }
    assert!(stdout.contains("| pdm_closed |"), "{stdout}");
    assert!(stdout.contains("## NAVSIM v2's extended score (EPDMS)") && stdout.contains("### EPDMS, regular test"));
    let report = eval.join("report");
    assert!(report.join("REPORT.md").exists());
    for metric in ["nc", "dac", "ddc", "ttc", "ep", "c", "total_paper", "total_navsim_v1_1"] {
        let png = std::fs::read(report.join(format!("bars_{metric}.png"))).unwrap();
        assert_eq!(&png[1..4], b"PNG");
        let svg = std::fs::read_to_string(report.join(format!("bars_{metric}.svg"))).unwrap();
        assert!(svg.starts_with("<svg") && svg.contains("pdm_closed"), "bars_{metric}.svg names the planners");
    }

    // The headline column is the paper's total, NC·DAC·DDC·(5·TTC + 2·C + 5·EP)/12, with EP
    // normalised over the pair [PDM-Closed, planner] under that formula: recomputed here from the
    // evaluations table alone, it is what the report prints for every planner on both splits.
    let closed: HashMap<&str, &EvaluationRow> =
        rows.iter().filter(|r| r.planner == "pdm_closed").map(|r| (r.scenario_id.as_str(), r)).collect();
    let paper_total = |r: &EvaluationRow| {
        let c = closed[r.scenario_id.as_str()];
        let product =
            |r: &EvaluationRow| r.no_at_fault_collisions * r.drivable_area_compliance * r.driving_direction_compliance;
        let (own, reference) = (r.progress_m.unwrap() * product(r), c.progress_m.unwrap() * product(c));
        let best = own.max(reference);
        let ep = if best > 5.0 {
            own / best
        } else if product(r) == 0.0 {
            0.0
        } else {
            1.0
        };
        product(r) * (5.0 * r.time_to_collision_within_bound + 2.0 * r.comfort + 5.0 * ep) / 12.0
    };
    let markdown = std::fs::read_to_string(report.join("REPORT.md")).unwrap();
    for (dataset, title) in [("collision", "## Collision test (Table III)"), ("regular", "## Regular test (Table IV)")]
    {
        let section = markdown.split(title).nth(1).unwrap().split("\n## ").next().unwrap();
        for planner in ["learned:regular", "learned:tuned", "pdm_closed", "idm", "constant_velocity"] {
            let chosen: Vec<&EvaluationRow> =
                rows.iter().filter(|r| r.planner == planner && r.dataset == dataset && r.split == "test").collect();
            let mean = chosen.iter().map(|r| paper_total(r)).sum::<f64>() / chosen.len() as f64;
            let line = section.lines().find(|l| l.starts_with(&format!("| {planner} |"))).unwrap();
            let cells: Vec<&str> = line.split('|').map(str::trim).collect();
            // | planner | seeds | scenes | NC | DAC | DDC | TTC | EP | C | **paper** | v1.1 |
            assert_eq!(cells[3], chosen.len().to_string(), "{line}");
            assert_eq!(cells[10], format!("**{mean:.3}**"), "{dataset} {planner}: {line}");
        }
    }
}

#[test]
fn a_missing_output_is_a_clear_error() {
    let dir = tempfile::tempdir().unwrap();
    let output = Command::new(env!("CARGO_BIN_EXE_safefusion"))
        .args(["train", "--data", dir.path().to_str().unwrap(), "--run", dir.path().join("r").to_str().unwrap()])
        .output()
        .unwrap();
    assert!(!output.status.success());
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(stderr.contains("is not a collisiongen output") && stderr.contains("collisiongen run"), "{stderr}");
}

/// `safefusion experiment` trains what `OUT/runs` lacks: run again with a second seed, it reuses
/// every planner of the first and trains only the second seed's.
#[test]
fn an_experiment_reuses_the_planners_it_has_trained() {
    let dir = tempfile::tempdir().unwrap();
    let data = dir.path().join("data");
    let data_arg = data.to_str().unwrap();
    small_pipeline_output(data_arg, &["generator.candidates=160", "prompts.per_set=24"]);
    let out = dir.path().join("experiment");
    let experiment = |seeds: &str| {
        let mut args = vec![
            "experiment",
            "--data",
            data_arg,
            "--out",
            out.to_str().unwrap(),
            "--config",
            "train/configs/cpu.toml",
            "--seeds",
            seeds,
            "--ablations",
            "concatenate",
            "--concatenate-steps",
            "3",
            "--eval-limit",
            "6",
        ];
        args.extend_from_slice(SMALL_MODEL);
        run_showing(Path::new(env!("CARGO_BIN_EXE_safefusion")), &args, "off")
    };
    let (first_report, first) = experiment("1");
    let planners = [
        "regular_imitation",
        "regular_distillation",
        "safefusion",
        "regular_imitation_matched",
        "regular_distillation_matched",
        "ablation_concatenate",
    ];
    for planner in planners {
        assert!(first.contains(&format!("training {planner} (seed 7)")), "{first}");
    }
    let concatenate = out.join("runs/seed7/ablation_concatenate");
    assert_eq!(collisiongen_train::run::read_log(&concatenate).unwrap().len(), 3, "--concatenate-steps 3");
    let modified = |run: &str| {
        std::fs::metadata(out.join("runs").join(run).join("checkpoint/model.bpk")).unwrap().modified().unwrap()
    };
    let before = modified("seed7/safefusion");

    // The first seed's rows, to compare with the second experiment's.
    let rows = |dir: &Path| -> Vec<String> {
        let mut rows: Vec<String> = read_evaluations(dir)
            .unwrap()
            .iter()
            .filter(|r| r.planner.ends_with("@seed7"))
            .map(|r| format!("{r:?}"))
            .collect();
        rows.sort();
        rows
    };
    let first_rows = rows(&out);
    assert!(!first_rows.is_empty());

    let (second_report, second) = experiment("2");
    for planner in planners {
        assert!(second.contains(&format!("reusing {planner} (seed 7)")), "{second}");
        // The ablations train with the first seed only (`--ablation-seeds 1`).
        let trained = second.contains(&format!("training {planner} (seed 8)"));
        assert_eq!(trained, !planner.starts_with("ablation"), "{planner}: {second}");
    }
    assert_eq!(modified("seed7/safefusion"), before, "a reused planner is not written again");

    // A planner trained again takes its fine-tunes with it (training is not bit-reproducible
    // across runs, so their starting weights changed); the others stay.
    std::fs::remove_dir_all(out.join("runs/seed8/regular_distillation")).unwrap();
    let (_, third) = experiment("2");
    for planner in planners.iter().filter(|p| !p.starts_with("ablation")) {
        let retrained = ["regular_distillation", "safefusion", "regular_distillation_matched"].contains(planner);
        let verb = if retrained { "training" } else { "reusing" };
        assert!(third.contains(&format!("{verb} {planner} (seed 8)")), "{planner}: {third}");
    }
    assert_eq!(rows(&out), first_rows, "the reused planners evaluate as before");
    // | planner | seeds | scenes | …: the report of the second counts both seeds.
    let seeds = |report: &str| -> Vec<String> {
        report
            .lines()
            .filter(|l| l.starts_with("| learned:safefusion |"))
            .map(|l| l.split('|').map(str::trim).nth(2).unwrap().to_string())
            .collect()
    };
    assert!(!seeds(&first_report).is_empty() && seeds(&first_report).iter().all(|s| s == "1"), "{first_report}");
    assert!(seeds(&second_report).iter().all(|s| s == "2"), "{second_report}");
}
