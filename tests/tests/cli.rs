//! The `collisiongen` binary as a user runs it: ingest, regions and render on the shipped data,
//! the written tables read back by DuckDB, and clear errors for wrong input.

use std::process::Command;

use collisiongen_tests::{collisiongen, data_dir, root};

fn run(args: &[&str]) -> std::process::Output {
    Command::new(collisiongen()).args(args).output().expect("the collisiongen binary runs")
}

fn ok(args: &[&str]) -> String {
    let output = run(args);
    let stdout = String::from_utf8_lossy(&output.stdout).to_string();
    assert!(
        output.status.success(),
        "collisiongen {args:?} failed:\n{stdout}\n{}",
        String::from_utf8_lossy(&output.stderr)
    );
    stdout
}

#[test]
fn ingest_regions_render_and_duckdb_read_back() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let out = out.to_str().unwrap();
    let stdout = ok(&["ingest", data_dir().to_str().unwrap(), "--out", out]);
    assert!(stdout.contains("18 maps, 2009 lanes, 13 scenes"), "{stdout}");
    let stdout = ok(&["regions", out]);
    assert!(stdout.contains("regions ("), "{stdout}");
    let manifest: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.path().join("out/manifest.json")).unwrap()).unwrap();
    assert_eq!(manifest["tables"]["lanes"]["rows"], 2009);
    assert!(manifest["tables"]["regions"]["rows"].as_u64().unwrap() > 1000);
    assert_eq!(manifest["history"].as_array().unwrap().len(), 1, "regions keeps the ingest step in the history");
    assert!(manifest["inputs"].as_array().unwrap().len() >= 39);
    assert!(manifest["code_version"].as_str().unwrap().starts_with("collisiongen "));

    let pictures = dir.path().join("pictures");
    ok(&["render", out, "--all", "--to", pictures.to_str().unwrap(), "--size", "300"]);
    let png = std::fs::read(pictures.join("scene_av2_sensor_3b3570b4-7b0b-3268-a571-b0889dbf40b6.png")).unwrap();
    assert_eq!(&png[1..4], b"PNG");
    let svg =
        std::fs::read_to_string(pictures.join("scene_av2_sensor_3b3570b4-7b0b-3268-a571-b0889dbf40b6.svg")).unwrap();
    assert!(svg.contains("<polygon") && svg.contains("m</text>"));

    let script = root().join("tests/client/check_ingest.py");
    let python = Command::new("python3").arg(&script).arg(out).output().expect("python3 runs");
    assert!(
        python.status.success(),
        "DuckDB could not read the tables (install the clients with `pip install -r tests/requirements.txt`):\n{}\n{}",
        String::from_utf8_lossy(&python.stdout),
        String::from_utf8_lossy(&python.stderr)
    );
    assert!(String::from_utf8_lossy(&python.stdout).contains("ok"));
}

#[test]
fn every_subcommand_help_teaches() {
    for command in ["ingest", "regions", "render"] {
        let help = ok(&[command, "--help"]);
        assert!(help.contains("Example"), "`collisiongen {command} --help` has no example:\n{help}");
        assert!(help.contains("Writes") || help.contains("written"), "`{command} --help` does not say what it writes");
    }
}

#[test]
fn wrong_input_gives_a_clear_error() {
    let output = run(&["ingest", "/no/such/folder", "--out", "/tmp/never"]);
    assert!(!output.status.success());
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(stderr.contains("does not exist"), "{stderr}");

    let dir = tempfile::tempdir().unwrap();
    let output = run(&["regions", dir.path().to_str().unwrap()]);
    assert!(!output.status.success());
    assert!(String::from_utf8_lossy(&output.stderr).contains("manifest.json"));

    let output = run(&["ingest", data_dir().to_str().unwrap(), "--out", "gs://bucket/x"]);
    assert!(String::from_utf8_lossy(&output.stderr).contains("unsupported scheme"));
}
