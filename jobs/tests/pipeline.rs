//! `collisiongen run` end to end on the shipped data, on a small spec: identical tables for 1
//! and 2 workers, resumption after an interruption, the README's DuckDB queries, `inspect`.

mod common;

use std::path::PathBuf;
use std::process::Command;

use common::{current_tables, manifest_run, ok, part_digests, root, run_with_env, small_run, small_spec};

#[test]
fn one_and_two_workers_write_identical_tables_and_a_rerun_resumes() {
    let dir = tempfile::tempdir().unwrap();
    let spec = small_spec(dir.path());
    let (one, two) = (dir.path().join("w1"), dir.path().join("w2"));
    let stdout = small_run(&spec, &one, "1", &[]);
    assert!(stdout.contains("run demo: 240 slots"), "{stdout}");
    let stdout_two = small_run(&spec, &two, "2", &[]);
    // Both workers got buckets to score (`pipeline::balance`), and the summary says how evenly.
    let busy = manifest_run(&two)["step2_busy_s_by_worker"].as_array().unwrap().clone();
    assert!(busy.len() == 2 && busy.iter().all(|s| s.as_f64().unwrap() > 0.0), "{busy:?}");
    assert!(stdout_two.contains("step 2 busy s by worker: "), "{stdout_two}");
    assert_eq!(manifest_run(&one)["step2_busy_s_by_worker"].as_array().unwrap().len(), 1);
    let digests = part_digests(&one);
    for table in
        ["candidates", "step1_verdicts", "pdm_scores", "step2_verdicts", "datasets", "regular_samples", "generator_fit"]
    {
        assert!(digests.keys().any(|k| k.starts_with(&format!("{table}/"))), "no {table} part: {digests:?}");
    }
    assert_eq!(digests, part_digests(&two), "1 and 2 workers must write the same parts, byte for byte");
    let scored = manifest_run(&one)["scenarios_scored"].as_u64().unwrap();
    assert!(scored > 20, "{scored} scenarios scored");
    // Candidates sharing an ego share a bucket, and all but the first take its ego part
    // (`pdm::carry`); 1 and 2 workers agreeing above includes those rows.
    let carried = manifest_run(&one)["scenarios_carried"].as_u64().unwrap();
    assert!(carried > 0 && carried < scored, "{carried} of {scored} scenarios carried");

    // Interrupt: lose half of the committed score buckets, then run again.
    let buckets: Vec<PathBuf> = std::fs::read_dir(one.join("pdm_scores")).unwrap().map(|e| e.unwrap().path()).collect();
    assert_eq!(buckets.len(), 4);
    for bucket in &buckets[..2] {
        std::fs::remove_dir_all(bucket).unwrap();
    }
    small_run(&spec, &one, "2", &[]);
    let run = manifest_run(&one);
    let (rescored, reused) = (run["scenarios_scored"].as_u64().unwrap(), run["scenarios_reused"].as_u64().unwrap());
    assert!(rescored > 0 && rescored < scored, "re-scored {rescored} of {scored}");
    assert_eq!(rescored + reused, scored);
    assert_eq!(digests, part_digests(&one), "the resumed run must end with the uninterrupted run's parts");

    // A run with nothing missing writes nothing and simulates nothing.
    small_run(&spec, &one, "1", &[]);
    let run = manifest_run(&one);
    assert_eq!(run["parts_written"], 0);
    assert_eq!(run["trajectories_simulated"], 0);

    // A looser D_thres admits a superset: every scenario scored before is reused, only the
    // newly admitted ones are simulated.
    small_run(&spec, &one, "2", &["--set", "filter.lane_deviation_m=4"]);
    let run = manifest_run(&one);
    assert_eq!(run["scenarios_reused"].as_u64().unwrap(), scored);
    assert!(run["scenarios_scored"].as_u64().unwrap() >= 1, "{run}");
}

/// The SQL blocks of the README's "Querying the outputs" section, run by DuckDB on a real run
/// with the totals macro loaded; the macro's totals are the Rust derivation's to the bit.
#[test]
fn the_readme_queries_run_on_a_run_and_inspect_reports_it() {
    let dir = tempfile::tempdir().unwrap();
    let spec = small_spec(dir.path());
    let out = dir.path().join("out");
    small_run(&spec, &out, "2", &[]);
    let stdout = the_readme_queries_run(&out, dir.path());
    the_totals_macro_is_the_rust_derivation(&out);

    let kept = stdout.lines().last().unwrap().trim_start_matches("ok ").to_string();
    let picture = dir.path().join("best_worst");
    let drawn = ok(&["render", out.to_str().unwrap(), "--scenario", &kept, "--to", picture.to_str().unwrap()]);
    assert!(drawn.contains("best #") && drawn.contains("worst #"), "{drawn}");
    assert_eq!(&std::fs::read(picture.with_extension("png")).unwrap()[1..4], b"PNG");
    the_animation_has_a_frame_per_step_and_is_deterministic(&out, &kept, dir.path());

    let inspected = ok(&["inspect", out.to_str().unwrap()]);
    for expected in ["pdm_scores", "step 1:", "step 2 (collision)", "collision", "regular", "errors:"] {
        assert!(inspected.contains(expected), "inspect lacks {expected:?}:\n{inspected}");
    }
}

/// `--set scorer.formula=navsim_v2_epdms`: NAVSIM v2's tensors (TLC, LK, HC, EC) are written, the
/// README's queries read the run, the macro's EPDMS is the Rust derivation's to the bit, and
/// `rescore` refuses to turn v2 sub-scores into a v1 formula's totals.
#[test]
fn an_epdms_run_writes_v2_tensors_the_readme_queries_read() {
    let dir = tempfile::tempdir().unwrap();
    let spec = small_spec(dir.path());
    let out = dir.path().join("out");
    small_run(&spec, &out, "2", &["--set", "scorer.formula=navsim_v2_epdms"]);
    the_readme_queries_run(&out, dir.path());
    the_totals_macro_is_the_rust_derivation(&out);
    let rows = schemas::Output::open_text(out.to_str().unwrap()).unwrap().read_table::<schemas::PdmScoreRow>().unwrap();
    let mut zeros = [0usize; 3];
    let (mut with_ec, mut with_past) = (0, 0);
    for row in &rows {
        assert_eq!(row.scorer, "navsim_v2_epdms");
        assert!(row.aggregation.extended);
        let v2 = row.extended.as_ref().expect("v2 tensors in every row");
        for (count, values) in
            zeros.iter_mut().zip([&v2.traffic_light_compliance, &v2.lane_keeping, &v2.history_comfort])
        {
            assert_eq!(values.len(), row.vocabulary_size());
            assert!(values.iter().all(|v| *v == 0.0 || *v == 1.0), "{}", row.scenario_id);
            *count += values.iter().filter(|v| **v == 0.0).count();
        }
        // Logged scenes have an ego past and a previous frame once the log reaches back far
        // enough; generated candidates start at their first frame and have neither.
        let logged = row.dataset == "regular";
        assert!(logged || v2.two_frame_extended_comfort.is_none(), "{}", row.scenario_id);
        with_ec += usize::from(v2.two_frame_extended_comfort.is_some());
        with_past += usize::from(logged && v2.history_comfort.contains(&0.0));
        if !logged {
            assert!(v2.history_comfort.iter().all(|v| *v == 1.0), "{}: no past, HC = 1", row.scenario_id);
            // A generated candidate has no signal phase: no red light.
            assert!(v2.traffic_light_compliance.iter().all(|v| *v == 1.0), "{}: TLC", row.scenario_id);
        }
    }
    assert!(zeros[1] > 0, "some vocabulary trajectories leave their lane for 2 s");
    assert!(with_ec > 0 && with_past > 0, "EC {with_ec}, a failing HC in {with_past} logged scenes");
    let refused = Command::new(env!("CARGO_BIN_EXE_collisiongen"))
        .args(["rescore", out.to_str().unwrap(), "--set", "scorer.formula=navsim_v1_1"])
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&refused.stderr);
    assert!(!refused.status.success() && stderr.contains("differ in simulation"), "{stderr}");
}

/// Runs the SQL blocks of the README's "Querying the outputs" section on `out` with the totals
/// macro loaded; returns the script's output, whose last line names a kept collision scenario.
fn the_readme_queries_run(out: &std::path::Path, dir: &std::path::Path) -> String {
    let readme = std::fs::read_to_string(root().join("README.md")).unwrap();
    let section = readme.split("## Querying the outputs").nth(1).expect("README has a query section");
    let queries: Vec<&str> =
        section.split("```sql").skip(1).map(|block| block.split("```").next().unwrap().trim()).collect();
    assert_eq!(queries.len(), 3, "three queries in the README");
    let script = dir.join("queries.py");
    std::fs::write(
        &script,
        "import duckdb, json, sys\nout, queries, macros = sys.argv[1], json.loads(sys.argv[2]), sys.argv[3]\n\
         con = duckdb.connect()\ncon.execute(open(macros).read())\n\
         for q in queries:\n    rows = con.execute(q.replace('out/demo-run', out)).fetchall()\n    \
         assert rows, q\n    print(len(rows), rows[0])\n\
         (kept,) = con.execute(f\"select scenario_id from read_parquet('{out}/step2_verdicts/*/*.parquet') \\\n         where dataset = 'collision' and kept order by scenario_id limit 1\").fetchone()\n\
         print('ok', kept)\n",
    )
    .unwrap();
    let output = Command::new("python3")
        .arg(&script)
        .arg(out)
        .arg(serde_json::to_string(&queries).unwrap())
        .arg(root().join("docs/sql/pdm_totals.sql"))
        .output()
        .expect("python3 runs");
    let stdout = String::from_utf8_lossy(&output.stdout).to_string();
    assert!(output.status.success() && stdout.contains("ok"), "{stdout}\n{}", String::from_utf8_lossy(&output.stderr));
    stdout
}

/// `render --animate`: an APNG with one frame per step of the scenario (its `num_steps`), the
/// same bytes when drawn twice, and an HTML player holding the same frames.
fn the_animation_has_a_frame_per_step_and_is_deterministic(out: &std::path::Path, id: &str, dir: &std::path::Path) {
    let output = schemas::Output::open_text(out.to_str().unwrap()).unwrap();
    let candidate = output.read_table::<schemas::CandidateRow>().unwrap().into_iter().find(|c| c.scenario_id == id);
    let steps = candidate.expect("a kept collision candidate").num_steps as usize;
    let draw = |name: &str| {
        let path = dir.join(name);
        let printed =
            ok(&["render", out.to_str().unwrap(), "--scenario", id, "--animate", "--to", path.to_str().unwrap()]);
        assert!(printed.contains(&format!("({steps} frames, first contact at frame")), "{printed}");
        (
            std::fs::read(path.with_extension("png")).unwrap(),
            std::fs::read_to_string(path.with_extension("html")).unwrap(),
        )
    };
    let (apng, html) = draw("animated");
    // Walk the PNG chunks: acTL says how many frames, each frame has its fcTL.
    let (mut at, mut frame_controls, mut declared) = (8, 0, None);
    while at + 8 <= apng.len() {
        let length = u32::from_be_bytes(apng[at..at + 4].try_into().unwrap()) as usize;
        let kind = &apng[at + 4..at + 8];
        if kind == b"acTL" {
            declared = Some(u32::from_be_bytes(apng[at + 8..at + 12].try_into().unwrap()) as usize);
        }
        frame_controls += usize::from(kind == b"fcTL");
        at += 12 + length;
    }
    assert_eq!((declared, frame_controls), (Some(steps), steps), "one APNG frame per step");
    assert_eq!(html.matches("<svg xmlns").count(), steps + 1, "the player: a background and a frame per step");
    assert_eq!(draw("again"), (apng, html), "drawing is deterministic");
}

/// Every total `pdm_totals` derives in DuckDB, as IEEE bits, against `operators::score_totals`
/// on the same stored rows.
fn the_totals_macro_is_the_rust_derivation(out: &std::path::Path) {
    let script = r#"
import duckdb, struct, sys
con = duckdb.connect()
con.execute(open(sys.argv[2]).read())
bits = lambda x: str(struct.unpack('<Q', struct.pack('<d', x))[0])
query = f"""select scenario_id, [pdm_closed_multiplicative_product] || multiplicative_product,
    [pdm_closed_ego_progress] || ego_progress, [pdm_closed_score] || score from pdm_totals('{sys.argv[1]}')"""
for row in con.execute(query).fetchall():
    print(row[0], *(' '.join(map(bits, column)) for column in row[1:]), sep='|')
"#;
    let output = Command::new("python3")
        .args(["-c", script])
        .arg(out)
        .arg(root().join("docs/sql/pdm_totals.sql"))
        .output()
        .expect("python3 runs");
    assert!(output.status.success(), "{}", String::from_utf8_lossy(&output.stderr));
    let from_duckdb: std::collections::BTreeMap<String, [Vec<u64>; 3]> = String::from_utf8(output.stdout)
        .unwrap()
        .lines()
        .map(|line| {
            let fields: Vec<&str> = line.split('|').collect();
            let column = |i: usize| fields[i].split(' ').map(|b| b.parse::<u64>().unwrap()).collect::<Vec<_>>();
            (fields[0].to_string(), [column(1), column(2), column(3)])
        })
        .collect();
    let rows = schemas::Output::open_text(out.to_str().unwrap()).unwrap().read_table::<schemas::PdmScoreRow>().unwrap();
    assert!(!rows.is_empty());
    assert_eq!(rows.len(), from_duckdb.len());
    let bits = |values: &[f64]| values.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
    for row in &rows {
        let totals = operators::score_totals::totals(row);
        let sql = &from_duckdb[&row.scenario_id];
        assert_eq!(sql[0], bits(&totals.multiplicative), "{}: multiplicative product", row.scenario_id);
        assert_eq!(sql[1], bits(&totals.ego_progress), "{}: EP", row.scenario_id);
        assert_eq!(sql[2], bits(&totals.score), "{}: score", row.scenario_id);
        // The one stored total is the scorer's own, which the derivation reproduces.
        assert_eq!(row.pdm_closed_score.to_bits(), totals.score[0].to_bits(), "{}: PDM-Closed", row.scenario_id);
    }
}

/// `collisiongen vocab` clusters the real logs, reports coverage beside the Hydra vocabulary,
/// and its `.npy` serves a run as its vocabulary.
#[test]
fn a_kmeans_vocabulary_covers_held_out_windows_and_drives_a_run() {
    let dir = tempfile::tempdir().unwrap();
    let vocab = dir.path().join("vocab");
    let stdout = ok(&["vocab", vocab.to_str().unwrap(), "--k", "24", "--max-iterations", "50"]);
    assert!(stdout.contains("k-means (") && stdout.contains("hydra_8192.npy"), "{stdout}");
    let coverage: Vec<f64> = stdout
        .lines()
        .filter(|l| l.starts_with("k-means (") || l.contains("hydra_8192"))
        .map(|l| l.split_whitespace().nth_back(1).unwrap().parse().unwrap())
        .collect();
    // Mean coverage in metres of the held-out windows: 24 centroids fit on these very logs
    // and Hydra's 8192 (built for nuPlan's ego distribution) both stay within a car length.
    // Which is better depends on the logs: on the NGSIM highway windows, most of the pool,
    // 24 centroids already beat Hydra's mean (0.64 m against 0.74 m).
    assert_eq!(coverage.len(), 2, "{stdout}");
    assert!(coverage.iter().all(|c| c.is_finite() && *c > 0.0 && *c < 3.0), "{coverage:?}");
    let npy = vocab.join("vocabulary.npy");
    let spec = small_spec(dir.path());
    let out = dir.path().join("out");
    let path = format!("vocabulary.path={}", toml_string(npy.to_str().unwrap()));
    small_run(&spec, &out, "2", &["--set", &path, "--set", "vocabulary.subset=0"]);
    let inspected = ok(&["inspect", out.to_str().unwrap()]);
    let line = inspected.lines().find(|l| l.starts_with("vocabulary ")).unwrap().to_string();
    assert_eq!(line.split_whitespace().nth(1), Some("24"), "{inspected}");
}

fn toml_string(text: &str) -> String {
    format!("\"{}\"", text.replace('\\', "\\\\").replace('"', "\\\""))
}

#[test]
fn a_run_logs_plain_progress_lines_when_stderr_is_not_a_terminal() {
    let dir = tempfile::tempdir().unwrap();
    let spec = small_spec(dir.path());
    let out = dir.path().join("out");
    let output = std::process::Command::new(env!("CARGO_BIN_EXE_collisiongen"))
        .current_dir(root())
        .args(["run", spec.to_str().unwrap(), "--out", out.to_str().unwrap(), "-w", "2"])
        .args(["--set", "generator.candidates=240", "--set", "prompts.per_set=40", "--set", "vocabulary.subset=256"])
        .env("COLLISIONGEN_PROGRESS_SECONDS", "0.2")
        .env_remove("COLLISIONGEN_PROGRESS")
        .output()
        .unwrap();
    assert!(output.status.success(), "{}", String::from_utf8_lossy(&output.stderr));
    let stderr = String::from_utf8_lossy(&output.stderr);
    let lines: Vec<&str> = stderr.lines().filter(|l| l.starts_with("collisiongen run ")).collect();
    assert!(lines.iter().any(|l| l.contains("preparing inputs")), "{stderr}");
    assert!(lines.iter().any(|l| l.starts_with("collisiongen run step 1: 0/240 slots")), "{stderr}");
    assert!(lines.iter().any(|l| l.starts_with("collisiongen run step 1: done, 240 slots in")), "{stderr}");
    // Step 2 in the middle: counts, a rate and an ETA, then its end.
    let middle = lines.iter().find(|l| l.starts_with("collisiongen run step 2:") && l.contains("ETA"));
    assert!(middle.is_some_and(|l| l.contains("/s") && l.contains("trajectories scored")), "{stderr}");
    assert!(lines.last().is_some_and(|l| l.starts_with("collisiongen run step 2: done")), "{stderr}");
    assert!(!stderr.contains('\r') && !stderr.contains('\u{1b}'), "no bar drawing in a log: {stderr:?}");
}

#[test]
fn pdm_bench_times_a_runs_candidates_and_the_manifest_gives_step_2_busy_time() {
    let dir = tempfile::tempdir().unwrap();
    let spec = small_spec(dir.path());
    let out = dir.path().join("out");
    small_run(&spec, &out, "1", &[]);
    let busy = manifest_run(&out)["busy_s"]["step 2"].as_f64();
    assert!(busy.is_some_and(|s| s > 0.0), "busy_s of step 2 in {}", manifest_run(&out));

    let bench = |more: &[&str]| {
        let mut args =
            vec!["pdm", "bench", "--real-only", "--from-run", out.to_str().unwrap(), "--k", "16", "--repeat", "1"];
        args.extend_from_slice(more);
        ok(&args)
    };
    let printed = bench(&["--run-scenes", "2", "--export", dir.path().join("scenes").to_str().unwrap()]);
    let rows: Vec<&str> = printed.lines().filter(|l| l.starts_with("cand ")).collect();
    assert_eq!(rows.len(), 2, "two of the run's candidates timed:\n{printed}");
    // Most lane polygons first.
    let lanes =
        |row: &str| row.split('(').nth(1).and_then(|r| r.split(' ').next()).and_then(|n| n.parse::<usize>().ok());
    assert!(lanes(rows[0]) >= lanes(rows[1]) && lanes(rows[1]).is_some(), "{printed}");
    assert!(printed.lines().any(|l| l.starts_with("av2 ")), "{printed}");
    assert!(!printed.contains("bench_a0"), "--real-only skips the synthetic scenes:\n{printed}");
    // One regular sample per log source, the one with the most agents.
    let regular: Vec<&str> = printed.lines().filter(|l| l.starts_with("reg ")).collect();
    assert!(!regular.is_empty(), "the run's regular samples timed:\n{printed}");
    let sources: std::collections::BTreeSet<&str> = regular.iter().filter_map(|r| r.split(' ').nth(1)).collect();
    assert_eq!(sources.len(), regular.len(), "one per source:\n{printed}");
    // The exported scenes are case documents `pdm check`'s reader takes, with their PDM-Closed row.
    let mut exported: Vec<PathBuf> =
        std::fs::read_dir(dir.path().join("scenes")).unwrap().map(|e| e.unwrap().path()).collect();
    exported.sort();
    assert_eq!(exported.len(), 3 + regular.len(), "the AV2 scene, two candidates, the regular samples: {exported:?}");
    for path in &exported {
        assert!(path.to_string_lossy().ends_with(".inputs.json"), "{}", path.display());
        let case = pdm::case::read(path).unwrap();
        assert!(case.scene.map_polygons.len() > 10, "{}", path.display());
        let document: serde_json::Value = serde_json::from_slice(&std::fs::read(path).unwrap()).unwrap();
        assert_eq!(document["pdm_closed"]["interpolated_states_41"].as_array().map(Vec::len), Some(41));
    }

    // The first candidates by id instead: a sample of the pool, in id order.
    let printed = bench(&["--run-scenes", "3", "--run-choice", "first-by-id", "--run-regular", "0"]);
    let ids: Vec<&str> =
        printed.lines().filter(|l| l.starts_with("cand ")).filter_map(|l| l.split(' ').nth(1)).collect();
    assert_eq!(ids.len(), 3, "{printed}");
    assert!(ids.windows(2).all(|w| w[0] <= w[1]), "in id order:\n{printed}");
    assert!(!printed.lines().any(|l| l.starts_with("reg ")), "--run-regular 0 times none:\n{printed}");
}

/// The decoder's fit is kept between runs on the same logs (`COLLISIONGEN_CACHE`): the first
/// run fits and keeps it, the next reads it back and writes the same tables byte for byte, as
/// does a run with the cache off; an entry that is not a decoder's is fitted again and
/// rewritten.
#[test]
fn a_rerun_reads_the_decoder_fit_from_the_cache_and_writes_the_same_tables() {
    let dir = tempfile::tempdir().unwrap();
    let spec = small_spec(dir.path());
    let cache = dir.path().join("cache");
    let cache_text = cache.to_str().unwrap().to_string();
    let run = |name: &str, cache: &str| {
        let out = dir.path().join(name);
        let mut args = vec!["run", spec.to_str().unwrap(), "--out", out.to_str().unwrap(), "-w", "2"];
        args.extend(["--set", "generator.candidates=60", "--set", "prompts.per_set=20"]);
        args.extend(["--set", "vocabulary.subset=16", "--set", "regular.max_samples=6"]);
        let output = run_with_env(&args, &[("COLLISIONGEN_CACHE", cache), ("COLLISIONGEN_LOG", "warn")]);
        assert!(output.status.success(), "{}", String::from_utf8_lossy(&output.stderr));
        let source = manifest_run(&out)["decoder_fit"].as_str().unwrap().to_string();
        (current_tables(&out), source, String::from_utf8_lossy(&output.stderr).to_string())
    };

    let (fitted, source, _) = run("fitted", &cache_text);
    assert_eq!(source, "fitted");
    let entries: Vec<_> = std::fs::read_dir(cache.join("generator_fit")).unwrap().map(|e| e.unwrap().path()).collect();
    assert_eq!(entries.len(), 1, "one entry, no temporary file left: {entries:?}");
    let (cached, source, _) = run("cached", &cache_text);
    assert_eq!(source, "cache");
    assert_eq!(cached, fitted, "a run on the cached fit writes the same tables");
    let (off, source, _) = run("off", "off");
    assert_eq!(source, "fitted");
    assert_eq!(off, fitted);

    std::fs::write(&entries[0], b"not parquet").unwrap();
    let (refitted, source, stderr) = run("refitted", &cache_text);
    assert_eq!(source, "fitted");
    assert!(stderr.contains("too short for a Parquet file; fitting again"), "the warning says why: {stderr}");
    assert_eq!(refitted, fitted);
    assert_eq!(run("again", &cache_text).1, "cache", "the spoiled entry was rewritten");
}
