//! `collisiongen rescore` on a real small run: a threshold change redoes only what it touches,
//! and any sequence of changes ends where a fresh run with the final settings starts.

mod common;

use std::path::Path;

use common::{current_tables, duckdb, manifest_run, ok, run_with_env, small_run, small_spec};

fn rescore(out: &Path, sets: &[&str]) -> String {
    let mut args = vec!["rescore", out.to_str().unwrap()];
    for set in sets {
        args.extend(["--set", set]);
    }
    ok(&args)
}

fn rescore_stats(out: &Path) -> serde_json::Value {
    let manifest: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("manifest.json")).unwrap()).unwrap();
    manifest["config"]["rescore"].clone()
}

fn ids(out: &Path, query: &str) -> Vec<String> {
    let mut rows = duckdb(out, query);
    rows.sort();
    rows
}

#[test]
fn tightening_flips_exactly_the_scenarios_in_the_band_and_loosening_scores_only_newcomers() {
    let dir = tempfile::tempdir().unwrap();
    let spec = small_spec(dir.path());
    let out = dir.path().join("out");
    small_run(&spec, &out, "2", &[]);
    let passed_at = |version: &str| {
        ids(
            &out,
            &format!("select scenario_id from read_parquet('OUT/{version}step1_verdicts/*/*.parquet') where passed"),
        )
    };
    let passed_3m = passed_at("");

    // Flips recorded in `changes` at the latest version, and the band of worst deviations
    // (lo, hi] among the scenarios that passed before, read from the superseded version.
    let flipped = |version: u32| {
        ids(
            &out,
            &format!(
                "select scenario_id from read_parquet('OUT/changes/*.parquet') where version = {version} \
             and \"table\" = 'step1_verdicts' and old_value = 'passed' and new_value = 'rejected'"
            ),
        )
    };
    let band = |previous: &str, lo: f64, hi: f64| {
        ids(
            &out,
            &format!(
                "select m.scenario_id from read_parquet('OUT/step1_measures/*/*.parquet') m \
             join read_parquet('OUT/versions/{previous}/step1_verdicts/*/*.parquet') v using (scenario_id) where v.passed \
             group by 1 having max(m.max_lane_deviation_m) > {lo} and max(m.max_lane_deviation_m) <= {hi}"
            ),
        )
    };
    let stdout = rescore(&out, &["filter.lane_deviation_m=2"]);
    assert!(stdout.contains("filter.lane_deviation_m: 3.0 → 2.0"), "{stdout}");
    assert_eq!(rescore_stats(&out)["scenarios_simulated"], 0, "tightening simulates nothing");
    let in_band = band("v0", 2.0, 3.0);
    assert_eq!(flipped(1), in_band, "exactly the scenarios whose worst deviation lies in (2, 3] flip");
    assert_eq!(passed_at(""), passed_3m.iter().filter(|id| !in_band.contains(id)).cloned().collect::<Vec<_>>());
    // The lane decoder keeps passing agents well inside 2 m, so (2, 3] may be empty here: a
    // tighter step checks the same on a band that is not.
    let median = duckdb(
        &out,
        "select quantile_disc(d, 0.5) from (select max(m.max_lane_deviation_m) d \
         from read_parquet('OUT/step1_measures/*/*.parquet') m \
         join read_parquet('OUT/step1_verdicts/*/*.parquet') v using (scenario_id) where v.passed group by m.scenario_id)",
    )[0]
    .parse::<f64>()
    .unwrap();
    rescore(&out, &[&format!("filter.lane_deviation_m={median:e}")]);
    assert_eq!(rescore_stats(&out)["scenarios_simulated"], 0);
    let in_band = band("v1", median, 2.0);
    assert!(!in_band.is_empty(), "the band ({median}, 2] holds scenarios on this run");
    assert_eq!(flipped(2), in_band);

    // Loosening to 4 m: the scenarios in (2, 3] have stored rows; only those in (3, 4] are new.
    rescore(&out, &["filter.lane_deviation_m=4"]);
    let passed_4m = passed_at("");
    let newcomers: Vec<&String> = passed_4m.iter().filter(|id| !passed_3m.contains(id)).collect();
    let failed: Vec<String> =
        ids(&out, "select record_key from read_parquet('OUT/errors/*.parquet') where stage = 'step2'");
    let expected = newcomers.iter().filter(|id| !failed.contains(id)).count() as u64;
    assert!(expected > 0, "the band (3, 4] admits scenarios on this run");
    assert_eq!(rescore_stats(&out)["scenarios_simulated"], expected);
    let scored =
        ids(&out, "select scenario_id from read_parquet('OUT/pdm_scores/*/*.parquet') where dataset = 'collision'");
    assert_eq!(scored.len(), passed_4m.len() - newcomers.iter().filter(|id| failed.contains(id)).count());
}

/// Settings sequences; each ends in a state a fresh run must reproduce byte for byte.
const SEQUENCES: [&[&str]; 3] = [
    &[
        "filter.lane_deviation_m=2",
        "scorer.ttc_weight=2",
        "feasibility.rule=nc",
        "filter.heading_deviation_deg=15",
        "filter.lane_deviation_m=3.5",
    ],
    &[
        "scorer.ddc_multiplicative=true",
        "filter.involvement=any_agent",
        "split.collision_test_fraction=0.3",
        "scorer.ep_threshold_m=1",
        "feasibility.min_score=0.2",
        "filter.involvement=striker",
    ],
    &["filter.alignment=nearest", "filter.z_consistency=all_agents", "filter.alignment=followed"],
];

#[test]
fn the_alignment_and_the_z_consistency_rule_are_late_bound() {
    let dir = tempfile::tempdir().unwrap();
    let spec = small_spec(dir.path());
    let out = dir.path().join("out");
    small_run(&spec, &out, "2", &[]);
    let flipped = |version: u32| {
        ids(
            &out,
            &format!(
                "select scenario_id from read_parquet('OUT/changes/*.parquet') where version = {version} \
             and \"table\" = 'step1_verdicts' and old_value = 'passed' and new_value = 'rejected'"
            ),
        )
    };
    // Judged against the nearest lane segment, exactly the scenarios that passed with an agent
    // more than 10° off the nearest segment (though within 10° of the lane it follows) fail:
    // among them the head-ons, which cross the centre line.
    rescore(&out, &["filter.alignment=nearest"]);
    let off_nearest = ids(
        &out,
        "select m.scenario_id from read_parquet('OUT/step1_measures/*/*.parquet') m \
         join read_parquet('OUT/versions/v0/step1_verdicts/*/*.parquet') v using (scenario_id) where v.passed \
         group by 1 having max(m.max_heading_deviation_deg) > 10",
    );
    assert!(!off_nearest.is_empty(), "some kept scenarios follow a lane that is not the nearest");
    assert_eq!(flipped(1), off_nearest);
    let head_ons = ids(
        &out,
        "select distinct c.scenario_id from read_parquet('OUT/candidates/*/*.parquet') c \
         join read_parquet('OUT/versions/v0/step1_verdicts/*/*.parquet') v using (scenario_id) \
         where v.passed and c.prompt_text ilike '%head-on%'",
    );
    assert!(!head_ons.is_empty() && head_ons.iter().all(|id| off_nearest.contains(id)), "head-ons need `followed`");
    // Back to `followed` and every agent's first frame checked against z: exactly the scenarios
    // with a background agent that starts elsewhere, heads elsewhere or drives at another speed
    // than its row of z fail.
    rescore(&out, &["filter.alignment=followed", "filter.z_consistency=all_agents"]);
    let background_off = ids(
        &out,
        "select distinct m.scenario_id from read_parquet('OUT/step1_measures/*/*.parquet') m \
         join read_parquet('OUT/versions/v0/step1_verdicts/*/*.parquet') v using (scenario_id) where v.passed \
         and m.role = 'other' and list_has_any(m.z_mismatches, ['quadrant', 'direction', 'speed_bin'])",
    );
    let rejected_now =
        ids(&out, "select scenario_id from read_parquet('OUT/step1_verdicts/*/*.parquet') where not passed");
    let passed_before =
        ids(&out, "select scenario_id from read_parquet('OUT/versions/v0/step1_verdicts/*/*.parquet') where passed");
    let newly: Vec<String> = rejected_now.into_iter().filter(|id| passed_before.contains(id)).collect();
    assert_eq!(newly, background_off);
    let reasons = ids(&out, "select unnest(reasons) from read_parquet('OUT/step1_verdicts/*/*.parquet')");
    assert!(newly.is_empty() || reasons.iter().any(|r| r.contains("disagrees with z")), "{reasons:?}");
}

#[test]
fn any_sequence_of_changes_ends_where_a_fresh_run_with_the_final_settings_does() {
    let dir = tempfile::tempdir().unwrap();
    let spec = small_spec(dir.path());
    for (n, sequence) in SEQUENCES.iter().enumerate() {
        let out = dir.path().join(format!("rescored{n}"));
        small_run(&spec, &out, "1", &[]);
        for change in *sequence {
            rescore(&out, &[change]);
        }
        let fresh = dir.path().join(format!("fresh{n}"));
        let mut extra = Vec::new();
        for change in *sequence {
            extra.extend(["--set", change]);
        }
        small_run(&spec, &fresh, "2", &extra);
        assert_eq!(current_tables(&out), current_tables(&fresh), "sequence {sequence:?}");
        assert!(manifest_run(&fresh)["trajectories_simulated"].as_u64().unwrap() > 0);
    }
}

/// NAVSIM v2's weights are aggregation too: an EPDMS run rescored with other LK, HC and EC
/// weights and a score floor ends where a fresh EPDMS run with them does.
#[test]
fn an_epdms_run_rescored_with_other_v2_weights_ends_where_a_fresh_run_does() {
    let dir = tempfile::tempdir().unwrap();
    let spec = small_spec(dir.path());
    let v2 = ["--set", "scorer.formula=navsim_v2_epdms"];
    let changes = ["scorer.lane_keeping_weight=0", "scorer.history_comfort_weight=4", "feasibility.min_score=0.5"];
    let out = dir.path().join("rescored");
    small_run(&spec, &out, "1", &v2);
    for change in changes {
        rescore(&out, &[change]);
    }
    let fresh = dir.path().join("fresh");
    let mut extra = v2.to_vec();
    for change in changes {
        extra.extend(["--set", change]);
    }
    small_run(&spec, &fresh, "2", &extra);
    assert_eq!(current_tables(&out), current_tables(&fresh));
    let rows = schemas::Output::open_text(out.to_str().unwrap()).unwrap().read_table::<schemas::PdmScoreRow>().unwrap();
    assert!(rows.iter().all(|r| r.aggregation.extended && r.aggregation.lane_keeping_weight == 0.0));
}

#[test]
fn an_interrupted_rescore_finishes_when_run_again() {
    let dir = tempfile::tempdir().unwrap();
    let spec = small_spec(dir.path());
    let (interrupted, whole) = (dir.path().join("interrupted"), dir.path().join("whole"));
    small_run(&spec, &interrupted, "1", &[]);
    small_run(&spec, &whole, "1", &[]);
    let change = "filter.lane_deviation_m=4";
    let args = ["rescore", interrupted.to_str().unwrap(), "--set", change];
    let stopped = run_with_env(&args, &[("COLLISIONGEN_FAULT_AFTER_PARTS", "3")]);
    assert!(!stopped.status.success(), "the fault stops the first attempt");
    assert!(String::from_utf8_lossy(&stopped.stderr).contains("COLLISIONGEN_FAULT_AFTER_PARTS"));
    ok(&args);
    rescore(&whole, &[change]);
    assert_eq!(current_tables(&interrupted), current_tables(&whole));
}

#[test]
fn watch_mode_answers_each_save_and_refuses_what_needs_a_new_run() {
    let dir = tempfile::tempdir().unwrap();
    let spec = small_spec(dir.path());
    let out = dir.path().join("out");
    small_run(&spec, &out, "2", &[]);
    let thresholds = dir.path().join("thresholds.toml");
    std::fs::write(&thresholds, "[filter]\nlane_deviation_m = 2.5\n").unwrap();
    let mut child = std::process::Command::new(env!("CARGO_BIN_EXE_collisiongen"))
        .current_dir(common::root())
        .args(["rescore", out.to_str().unwrap(), "--watch", thresholds.to_str().unwrap(), "--max-updates", "3"])
        .env("COLLISIONGEN_PROGRESS", "off")
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    // stdout and stderr on one channel, line by line.
    let (lines_tx, lines) = std::sync::mpsc::channel();
    let forward = |stream: Box<dyn std::io::Read + Send>, tx: std::sync::mpsc::Sender<String>| {
        std::thread::spawn(move || {
            use std::io::BufRead;
            for line in std::io::BufReader::new(stream).lines() {
                let _ = tx.send(line.unwrap());
            }
        });
    };
    forward(Box::new(child.stdout.take().unwrap()), lines_tx.clone());
    forward(Box::new(child.stderr.take().unwrap()), lines_tx);
    let wait_for = |needle: &str| -> Vec<String> {
        let mut seen = Vec::new();
        while let Ok(line) = lines.recv_timeout(std::time::Duration::from_secs(60)) {
            let done = line.contains(needle);
            seen.push(line);
            if done {
                return seen;
            }
        }
        panic!("no line with {needle:?} in {seen:#?}");
    };
    wait_for("version 1:");
    // A later modification time than the first read, on any file system's clock resolution.
    std::thread::sleep(std::time::Duration::from_millis(1100));
    // A value no run can mean is refused with its key and range; the watch goes on.
    std::fs::write(&thresholds, "[filter]\nlane_deviation_m = -2.5\n").unwrap();
    let refusal = wait_for("error: ");
    assert!(refusal.last().unwrap().contains("filter.lane_deviation_m = -2.5: a finite distance"), "{refusal:#?}");
    std::thread::sleep(std::time::Duration::from_millis(1100));
    std::fs::write(&thresholds, "[filter]\nlane_deviation_m = 2.5\nheading_deviation_deg = 20\n").unwrap();
    let answer = wait_for("version 2:");
    assert!(answer.iter().any(|l| l.contains("filter.heading_deviation_deg: 10.0 → 20.0")), "{answer:#?}");
    assert!(child.wait().unwrap().success());
    assert_eq!(rescore_stats(&out)["version"], 2, "the refused file wrote no version");

    let refused = run_with_env(&["rescore", out.to_str().unwrap(), "--set", "generator.candidates=10"], &[]);
    assert!(!refused.status.success());
    assert!(String::from_utf8_lossy(&refused.stderr).contains("collisiongen run"), "{refused:?}");
}
