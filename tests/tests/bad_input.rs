//! The bad-input corpus: every broken file yields a clear message and an `errors` row, the valid
//! rest of the input still lands, and nothing panics.

use collisiongen_tests::{corpus_dir, data_dir};
use operators::ingest::{IngestOptions, Ingested, ingest_dir};

fn corpus() -> Ingested {
    ingest_dir(&corpus_dir(), &IngestOptions::default()).expect("the corpus folder is readable")
}

fn errors_of<'a>(ingested: &'a Ingested, file: &str) -> Vec<&'a schemas::ErrorRow> {
    ingested.errors.iter().filter(|e| e.source_file == file).collect()
}

fn assert_error(ingested: &Ingested, file: &str, needle: &str) {
    let errors = errors_of(ingested, file);
    assert!(
        errors.iter().any(|e| e.message.contains(needle) || e.record_key.contains(needle)),
        "{file}: expected an error mentioning `{needle}`, got {errors:#?}"
    );
    assert!(errors.iter().all(|e| e.stage == "ingest" && !e.message.is_empty()));
}

fn lanes_of(ingested: &Ingested, map_id: &str) -> Vec<i64> {
    ingested.lanes.iter().filter(|l| l.map_id == map_id).map(|l| l.lane_id).collect()
}

#[test]
fn every_broken_file_is_reported_and_the_rest_lands() {
    let c = corpus();
    // Files refused as a whole.
    assert_error(&c, "log_map_archive_truncated.json", "not valid JSON");
    assert_error(&c, "log_map_archive_empty.json", "the file is empty");
    assert_error(&c, "log_map_archive_not_a_map.json", "not an Argoverse 2 map");
    assert_error(&c, "commonroad_unknown_root.xml", "unknown root element <scenario>");
    assert_error(&c, "commonroad_truncated.xml", "not well-formed XML");
    assert_error(&c, "lanelet2_wrong_root.osm", "unknown root element <map>");
    assert_error(&c, "lanelet2_empty.osm", "the file is empty");
    assert_error(&c, "sensor_log_missing_column/tracks_city_10hz.csv", "missing column `x_m`");
    assert_error(&c, "sensor_log_no_map", "no log_map_archive_*.json");
    assert_error(&c, "forecasting_garbage/scenario_garbage.parquet", "not a readable Parquet file");
    assert_error(&c, "sensor_log_bad_feather/annotations.feather", "not an Arrow IPC");
    // A file that once made arrow-ipc's reader panic (found by the av2_feather fuzz target).
    assert_error(&c, "sensor_log_fuzz_crash/annotations.feather", "Arrow IPC");
    // A compressed buffer whose length prefix claims 83 PB: refused before arrow-ipc allocates.
    assert_error(&c, "sensor_log_fuzz_alloc/annotations.feather", "claims 83357427355778368 bytes uncompressed");

    // Files with bad records: the record is reported, the rest lands.
    assert_error(&c, "log_map_archive_wrong_types.json", "lane_segments[3]");
    assert_error(&c, "log_map_archive_wrong_types.json", "lane_segments[4]");
    assert_eq!(lanes_of(&c, "av2:wrong_types"), vec![1, 2]);

    assert_error(&c, "log_map_archive_missing_successor.json", "successor 424242 is not a lane");
    assert_error(&c, "log_map_archive_missing_successor.json", "left neighbour 777");
    let lane5 = c.lanes.iter().find(|l| l.map_id == "av2:missing_successor" && l.lane_id == 5).unwrap();
    assert!(lane5.successors.is_empty() && lane5.left_neighbor_id.is_none() && lane5.right_neighbor_id == Some(1));

    assert_error(&c, "log_map_archive_huge_coordinates.json", "lane_segments[6]");
    assert_error(&c, "log_map_archive_huge_coordinates.json", "lane_segments[8]");
    assert_error(&c, "log_map_archive_huge_coordinates.json", "drivable_areas[9]");
    assert_error(&c, "log_map_archive_huge_coordinates.json", "pedestrian_crossings[3]");
    assert_eq!(lanes_of(&c, "av2:huge_coordinates"), vec![1]);

    assert_error(&c, "log_map_archive_unknown_lane_type.json", "unknown lane_type `HOVERCRAFT`");
    assert_error(&c, "log_map_archive_unknown_lane_type.json", "lane_segments[12]");
    assert_eq!(lanes_of(&c, "av2:unknown_lane_type"), vec![1]);

    let cr = "commonroad_bad_records.xml";
    assert_error(&c, cr, "successor 99 is not a lane");
    assert_error(&c, cr, "lanelet 3");
    assert_error(&c, cr, "has no <rightBound>");
    assert_error(&c, cr, "lanelet five");
    assert_error(&c, cr, "obstacle 100 state 1");
    assert_error(&c, cr, "obstacle 100 state 2");
    assert_error(&c, cr, "obstacle 101");
    assert_error(&c, cr, "obstacle 102");
    // Traffic lights: a non-integer duration, an unknown colour and a reference to a light the
    // file lacks are error rows naming the light or lanelet; the map and scene stand.
    assert_error(&c, cr, "trafficLight 9");
    assert_error(&c, cr, "no positive integer <duration>");
    assert_error(&c, cr, "unknown colour `purple`");
    assert_error(&c, cr, "refers to traffic light 8, which is not in the file");
    assert_eq!(lanes_of(&c, "commonroad:ZAM_BadRecords-1_1_T-1"), vec![1, 2]);
    let scene = c.scenes.iter().find(|s| s.scene_id == "commonroad:ZAM_BadRecords-1_1_T-1").unwrap();
    assert_eq!(scene.tracks.len(), 1);
    assert_eq!(scene.tracks[0].valid, vec![true, true]);

    // 2018a counts time in seconds: a state between two steps is refused, the rest lands.
    let cr = "commonroad_2018a_off_step.xml";
    assert_error(&c, cr, "not on the 0.1 s time step");
    assert_error(&c, cr, "obstacle 7 state 2");
    assert_error(&c, cr, "obstacle 8");
    let scene = c.scenes.iter().find(|s| s.scene_id == "commonroad:ZAM_OffStep-1_1_T-1").unwrap();
    assert_eq!(scene.tracks.len(), 1);
    assert_eq!(scene.tracks[0].valid, vec![true, true, false, true]);
    assert_eq!(scene.tracks[0].x, vec![5.0, 6.0, 0.0, 8.0]);

    assert_error(&c, "commonroad_corrupt.xml.gz", "not a readable gzip file");
    // One benchmark id, two lanelet networks: the first file's map stands, the second is refused
    // whole rather than merged into it.
    assert_error(&c, "commonroad_same_id_b.xml", "also comes from commonroad_same_id_a.xml");
    assert_eq!(lanes_of(&c, "commonroad:ZAM_SameId-1_1_T-1"), vec![1]);

    let osm = "lanelet2_one_node_way.osm";
    assert_error(&c, osm, "way 12");
    assert_error(&c, osm, "has 1 node reference(s)");
    assert_error(&c, osm, "node 5");
    assert_error(&c, osm, "lanelet 22");
    assert_eq!(lanes_of(&c, "lanelet2:lanelet2_one_node_way"), vec![20]);

    let csv = "sensor_log_bad_rows/tracks_city_10hz.csv";
    for line in [5, 7, 8, 10, 11, 12, 13] {
        assert_error(&c, csv, &format!("line {line}"));
    }
    let scene = c.scenes.iter().find(|s| s.scene_id == "av2_sensor:sensor_log_bad_rows").unwrap();
    let car = scene.tracks.iter().find(|t| t.track_id == "car1").unwrap();
    assert_eq!(car.valid, vec![true, false, false, false]);
    assert_eq!(scene.tracks[scene.ego_index as usize].valid, vec![true; 4]);

    // Every file of the corpus produced at least one error row: nothing bad passes silently.
    let mut files = Vec::new();
    for entry in walk(&corpus_dir()) {
        let rel = entry.strip_prefix(corpus_dir()).unwrap().to_string_lossy().to_string();
        if rel.starts_with("specs/") || rel.starts_with("outputs/") {
            continue; // bad input for the binary (jobs/tests/bad_input.rs), not for ingest
        }
        if rel.contains("/map/")
            || rel.ends_with("city_SE3_egovehicle.feather")
            || rel.starts_with("forecasting_garbage/log_map")
            || rel == "commonroad_same_id_a.xml"
        {
            continue; // valid companions of a broken log
        }
        files.push(rel);
    }
    assert!(files.len() >= 15, "the corpus has {} broken inputs", files.len());
    for file in &files {
        let dir = file.split('/').next().unwrap();
        assert!(
            c.errors.iter().any(|e| &e.source_file == file
                || e.source_file == dir
                || e.source_file.starts_with(&format!("{dir}/"))),
            "{file} produced no error row"
        );
    }
}

fn walk(dir: &std::path::Path) -> Vec<std::path::PathBuf> {
    let mut out = Vec::new();
    for entry in std::fs::read_dir(dir).unwrap() {
        let path = entry.unwrap().path();
        if path.is_dir() {
            out.extend(walk(&path));
        } else {
            out.push(path);
        }
    }
    out.sort();
    out
}

#[test]
fn a_missing_input_folder_is_an_io_error_not_a_panic() {
    assert!(ingest_dir(&data_dir().join("no/such/folder"), &IngestOptions::default()).is_err());
}
