//! Ingest every shipped file and check real facts of it.

use std::collections::{BTreeMap, HashSet};

use collisiongen_tests::{data_dir, shipped};
use operators::geom::{point_in_polygon, point_segment_distance};
use operators::ingest::{IngestOptions, LogFormat, ingest_dir};
use schemas::{LaneRow, Point2, SceneRow};

fn lanes_per_map() -> BTreeMap<String, usize> {
    let mut out = BTreeMap::new();
    for lane in &shipped().lanes {
        *out.entry(lane.map_id.clone()).or_default() += 1;
    }
    out
}

#[test]
fn every_map_lands_with_its_lane_count() {
    let counts = lanes_per_map();
    let expected = [
        // Argoverse 2: the number of lane_segments in each JSON file.
        ("av2:0a1e6f0a-1817-4a98-b02e-db8c9327d151", 71),
        ("av2:3b3570b4-7b0b-3268-a571-b0889dbf40b6____MIA_city_47894", 150),
        ("av2:3bffdcff-c3a7-38b6-a0f2-64196d130958____PIT_city_71109", 211),
        ("av2:7fab2350-7eaf-3b7e-a39d-6937a4c1bede____PIT_city_47896", 183),
        ("av2:adcf7d18-0510-35b0-a2fa-b4cea13a6d76____PIT_city_57819", 199),
        ("av2:dummy_log_map_v2_gs1B8ZCv7DMi8cMt5aN5rSYjQidJXvGP__2020-07-21-Z1F0076", 3),
        // CommonRoad: the number of <lanelet> elements.
        ("commonroad:ARG_Carcarana-4_5_T-1", 368),
        ("commonroad:DEU_A9-3_1_T-1", 32),
        ("commonroad:DEU_Starnberg-1_1_T-1", 91),
        ("commonroad:FRA_Anglet-1_1_T-1", 20),
        ("commonroad:USA_Lanker-1_11_T-1", 95),
        ("commonroad:USA_Lanker-1_1_T-1", 91),
        ("commonroad:USA_Peach-4_8_T-1", 79),
        ("commonroad:USA_US101-3_3_T-1", 12),
        ("commonroad:USA_US101-4_1_T-1", 12),
        ("commonroad:ZAM_test_0-1", 21),
        // Lanelet2: relations of type lanelet with a lane subtype.
        ("lanelet2:TestScenarioForScripts", 2),
        ("lanelet2:mapping_example", 369),
    ];
    for (map, lanes) in expected {
        assert_eq!(counts.get(map).copied(), Some(lanes), "lane count of {map}");
    }
    // Plus one map per gzipped NGSIM scenario, checked in the next test.
    assert_eq!(shipped().maps.len(), expected.len() + NGSIM_SCENARIOS);
}

/// `data/ngsim_commonroad/`: gzipped CommonRoad 2017a / 2018a files, see its NOTICE.md.
const NGSIM_SCENARIOS: usize = 105;

fn gunzip_to_string(path: &std::path::Path) -> String {
    use std::io::Read;
    let mut xml = String::new();
    flate2::read::GzDecoder::new(std::fs::File::open(path).unwrap()).read_to_string(&mut xml).unwrap();
    xml
}

/// The values of `<tag><exact>v</exact></tag>` in an XML text (intervals, as in a planning
/// problem's goal, are left out), read without an XML parser so that the check does not share
/// the ingest's code.
fn exact_values(xml: &str, tag: &str) -> Vec<f64> {
    let (open, close) = (format!("<{tag}>"), format!("</{tag}>"));
    xml.split(open.as_str())
        .skip(1)
        .filter_map(|rest| {
            let element = rest.split(close.as_str()).next()?;
            let value = element.split("<exact>").nth(1)?.split("</exact>").next()?;
            value.trim().parse().ok()
        })
        .collect()
}

#[test]
fn every_gzipped_ngsim_scenario_lands_whole() {
    let folder = data_dir().join("ngsim_commonroad");
    let mut files: Vec<_> = std::fs::read_dir(&folder)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.to_string_lossy().ends_with(".xml.gz"))
        .collect();
    files.sort();
    assert_eq!(files.len(), NGSIM_SCENARIOS);
    let lanes = lanes_per_map();
    let scenes: BTreeMap<&str, &SceneRow> = shipped().scenes.iter().map(|s| (s.scene_id.as_str(), s)).collect();
    for file in &files {
        let xml = gunzip_to_string(file);
        let id = xml.split("benchmarkID=\"").nth(1).and_then(|r| r.split('"').next()).unwrap();
        let version = xml.split("commonRoadVersion=\"").nth(1).and_then(|r| r.split('"').next()).unwrap();
        assert!(matches!(version, "2017a" | "2018a"), "{id}: version {version}");
        let map_id = format!("commonroad:{id}");
        assert_eq!(lanes.get(&map_id).copied(), Some(xml.matches("<lanelet id=").count()), "lanes of {id}");
        let scene = scenes.get(map_id.as_str()).unwrap_or_else(|| panic!("scene {id} missing"));
        assert_eq!(scene.tracks.len(), xml.matches("<obstacle id=").count(), "tracks of {id}");
        assert!((scene.dt_s - 0.1).abs() < 1e-12, "{id}: dt {}", scene.dt_s);
        // Times are in seconds in these formats: the last state at t s is step round(t / 0.1).
        let last_time = exact_values(&xml, "time").into_iter().fold(0.0, f64::max);
        assert_eq!(scene.num_steps as i64, (last_time / 0.1).round() as i64 + 1, "steps of {id}");
        // Every state of an obstacle (not of the planning problem's goal) lands as one valid
        // observation.
        let obstacle_states: usize = xml
            .split("<obstacle id=")
            .skip(1)
            .map(|rest| rest.split("</obstacle>").next().unwrap().matches("<state>").count())
            .sum();
        let observed: usize = scene.tracks.iter().map(|t| t.valid.iter().filter(|v| **v).count()).sum();
        assert_eq!(observed, obstacle_states, "observations of {id}");
    }
}

#[test]
fn every_log_lands_with_its_tracks() {
    let scenes: BTreeMap<&str, &SceneRow> = shipped().scenes.iter().map(|s| (s.scene_id.as_str(), s)).collect();
    // (scene, tracks including the ego, steps): AV2 counts are distinct track uuids of the
    // annotation file plus the ego; CommonRoad counts are obstacles.
    let expected = [
        ("av2_forecasting:0a1e6f0a-1817-4a98-b02e-db8c9327d151", 58, 110),
        ("av2_sensor:3b3570b4-7b0b-3268-a571-b0889dbf40b6", 120, 157),
        ("av2_sensor:3bffdcff-c3a7-38b6-a0f2-64196d130958", 116, 156),
        ("av2_sensor:7fab2350-7eaf-3b7e-a39d-6937a4c1bede", 115, 156),
        ("av2_sensor:adcf7d18-0510-35b0-a2fa-b4cea13a6d76", 147, 156),
        ("commonroad:USA_Lanker-1_1_T-1", 24, 41),
        ("commonroad:USA_US101-4_1_T-1", 22, 101),
        ("commonroad:USA_US101-3_3_T-1", 12, 32),
        ("commonroad:DEU_A9-3_1_T-1", 9, 31),
    ];
    for (id, tracks, steps) in expected {
        let scene = scenes.get(id).unwrap_or_else(|| panic!("scene {id} missing"));
        assert_eq!(scene.tracks.len(), tracks, "tracks of {id}");
        assert_eq!(scene.num_steps, steps, "steps of {id}");
        assert!(scene.tracks.iter().all(|t| t.x.len() == steps as usize && t.valid.len() == steps as usize));
        let ego = &scene.tracks[scene.ego_index as usize];
        assert!(
            ego.valid.iter().filter(|v| **v).count() > steps as usize / 2,
            "{id}: the ego is observed most of the time"
        );
    }
    for scene in shipped().scenes.iter().filter(|s| s.source.starts_with("av2")) {
        assert_eq!(scene.tracks[scene.ego_index as usize].object_type, "EGO");
        assert!((scene.dt_s - 0.1).abs() < 1e-9);
    }
}

/// Successor references in the raw AV2 JSON, to check each is resolved or reported.
#[test]
fn every_successor_reference_is_resolved_or_reported() {
    let ingested = shipped();
    let known: HashSet<(&str, i64)> = ingested.lanes.iter().map(|l| (l.map_id.as_str(), l.lane_id)).collect();
    for lane in &ingested.lanes {
        for s in lane.successors.iter().chain(&lane.predecessors) {
            assert!(
                known.contains(&(lane.map_id.as_str(), *s)),
                "{} lane {} refers to missing {s}",
                lane.map_id,
                lane.lane_id
            );
        }
    }
    let mut checked = 0;
    for map in ingested.maps.iter().filter(|m| m.source == "av2") {
        let raw: serde_json::Value =
            serde_json::from_slice(&std::fs::read(data_dir().join(&map.source_file)).unwrap()).unwrap();
        for (_, lane) in raw["lane_segments"].as_object().unwrap() {
            let id = lane["id"].as_i64().unwrap();
            for succ in lane["successors"].as_array().unwrap() {
                let succ = succ.as_i64().unwrap();
                checked += 1;
                if known.contains(&(map.map_id.as_str(), succ)) {
                    let row = ingested.lanes.iter().find(|l| l.map_id == map.map_id && l.lane_id == id).unwrap();
                    assert!(row.successors.contains(&succ));
                } else {
                    let reported = ingested.errors.iter().any(|e| {
                        e.source_file == map.source_file
                            && e.record_key == format!("lane {id}")
                            && e.message.contains(&format!("successor {succ} "))
                    });
                    assert!(reported, "dangling successor {succ} of lane {id} in {} is not reported", map.map_id);
                }
            }
        }
    }
    assert!(checked > 500, "checked {checked} successor references");
}

/// Signed distance of `p` to the left of the polyline (positive on its left).
fn side(p: Point2, line: &[Point2]) -> f64 {
    let mut best = (f64::MAX, 0.0);
    for w in line.windows(2) {
        let (d, _) = point_segment_distance(p, w[0], w[1]);
        if d < best.0 {
            let cross = (w[1][0] - w[0][0]) * (p[1] - w[0][1]) - (w[1][1] - w[0][1]) * (p[0] - w[0][0]);
            best = (d, cross.signum() * d);
        }
    }
    best.1
}

#[test]
fn centerlines_lie_between_their_boundaries() {
    let mut total = 0usize;
    let mut between = 0usize;
    let mut worst: BTreeMap<String, f64> = BTreeMap::new();
    for lane in &shipped().lanes {
        for p in &lane.centerline {
            total += 1;
            // Right of the left boundary and left of the right boundary, within 5 cm.
            if side(*p, &lane.left_boundary) <= 0.05 && side(*p, &lane.right_boundary) >= -0.05 {
                between += 1;
            } else {
                *worst.entry(lane.map_id.clone()).or_default() += 1.0;
            }
        }
    }
    let share = between as f64 / total as f64;
    println!(
        "centerline points between their boundaries: {between} / {total} = {share:.4}; outside per map: {worst:?}"
    );
    assert!(share > 0.99, "only {share:.4} of centerline points lie between the boundaries");
}

#[test]
fn computed_av2_centerlines_match_the_given_ones() {
    // The forecasting map gives centerlines; computing them from the boundaries the AV2 way
    // must land close to the given ones.
    let file = data_dir().join("av2/forecasting/0a1e6f0a-1817-4a98-b02e-db8c9327d151/log_map_archive_0a1e6f0a-1817-4a98-b02e-db8c9327d151.json");
    let raw: serde_json::Value = serde_json::from_slice(&std::fs::read(&file).unwrap()).unwrap();
    let lanes: Vec<&LaneRow> =
        shipped().lanes.iter().filter(|l| l.map_id == "av2:0a1e6f0a-1817-4a98-b02e-db8c9327d151").collect();
    let mut worst: f64 = 0.0;
    for lane in lanes {
        assert!(raw["lane_segments"][lane.lane_id.to_string()]["centerline"].is_array());
        let computed =
            operators::ingest::lane_graph::centerline_from_boundaries(&lane.left_boundary, &lane.right_boundary, 10);
        for p in &computed {
            worst = worst.max(side(*p, &lane.centerline).abs());
        }
    }
    println!("largest distance of a computed centerline point to the given centerline: {worst:.3} m");
    assert!(worst < 0.5, "computed centerlines stray {worst} m from the given ones");
}

/// Share of vehicle centres inside the drivable area, counting the observations that lie within
/// the mapped extent (the bounding box of the map's drivable areas): AV2 maps are crops around
/// the ego's route, and a vehicle beyond the crop cannot be on a mapped area.
fn inside_share(scene: &SceneRow) -> (f64, usize) {
    let areas: Vec<&Vec<Point2>> =
        shipped().drivable_areas.iter().filter(|a| a.map_id == scene.map_id).map(|a| &a.polygon).collect();
    let (mut lo, mut hi) = ([f64::MAX; 2], [f64::MIN; 2]);
    for p in areas.iter().flat_map(|r| r.iter()) {
        lo = [lo[0].min(p[0]), lo[1].min(p[1])];
        hi = [hi[0].max(p[0]), hi[1].max(p[1])];
    }
    let (mut inside, mut total) = (0usize, 0usize);
    for track in scene.tracks.iter().filter(|t| t.object_type == "VEHICLE" || t.object_type == "EGO") {
        for k in (0..track.valid.len()).filter(|k| track.valid[*k]) {
            let p = [track.x[k], track.y[k]];
            if p[0] < lo[0] || p[0] > hi[0] || p[1] < lo[1] || p[1] > hi[1] {
                continue;
            }
            total += 1;
            inside += areas.iter().any(|ring| point_in_polygon(p, ring)) as usize;
        }
    }
    (inside as f64 / total.max(1) as f64, total)
}

#[test]
fn most_logged_vehicle_centres_are_on_drivable_area() {
    let (mut inside, mut total) = (0.0, 0usize);
    for scene in &shipped().scenes {
        let (share, n) = inside_share(scene);
        println!("{}: {share:.3} of {n} vehicle centres inside the drivable area", scene.scene_id);
        assert!(n > 100, "{}: too few observations ({n}) to judge", scene.scene_id);
        // Logs include cars parked at the kerb, in driveways and in parking lots (the Pittsburgh
        // log 3bffdcff passes two lots: 0.79), hence "most" rather than all.
        assert!(share >= 0.75, "{}: only {share:.3} of vehicle centres are inside the drivable area", scene.scene_id);
        inside += share * n as f64;
        total += n;
    }
    let pooled = inside / total as f64;
    println!("pooled over all scenes: {pooled:.3} of {total}");
    assert!(pooled >= 0.8, "only {pooled:.3} of all vehicle centres are inside the drivable area");
}

#[test]
fn feather_and_csv_give_the_same_tracks() {
    let csv = ingest_dir(&data_dir().join("av2/sensor_logs"), &IngestOptions { log_format: LogFormat::Csv }).unwrap();
    let feather =
        ingest_dir(&data_dir().join("av2/sensor_logs"), &IngestOptions { log_format: LogFormat::Feather }).unwrap();
    assert_eq!(csv.scenes.len(), 4);
    for (c, f) in csv.scenes.iter().zip(&feather.scenes) {
        assert_eq!((c.source.as_str(), f.source.as_str()), ("av2_sensor_csv", "av2_sensor_feather"));
        assert_eq!(c.scene_id, f.scene_id);
        assert_eq!(c.step_time_s, f.step_time_s);
        assert_eq!(c.tracks.len(), f.tracks.len(), "{}", c.scene_id);
        assert_eq!(c.ego_index, f.ego_index);
        for (a, b) in c.tracks.iter().zip(&f.tracks) {
            assert_eq!((&a.track_id, &a.object_type, &a.valid), (&b.track_id, &b.object_type, &b.valid));
            // The CSV is rounded to 1 mm and 1e-5 rad.
            for k in (0..a.valid.len()).filter(|k| a.valid[*k]) {
                assert!((a.x[k] - b.x[k]).abs() <= 6e-4 && (a.y[k] - b.y[k]).abs() <= 6e-4, "{} {k}", a.track_id);
                let dh = operators::geom::wrap_angle(a.heading[k] - b.heading[k]).abs();
                assert!(dh <= 1e-5 + 1e-9, "{} step {k}: heading differs by {dh}", a.track_id);
            }
            assert!((a.length_m - b.length_m).abs() <= 6e-4);
        }
    }
}

#[test]
fn neighbour_directions_are_set() {
    let lanes = &shipped().lanes;
    let with_neighbor = lanes.iter().filter(|l| l.left_neighbor_id.is_some()).count();
    let flagged =
        lanes.iter().filter(|l| l.left_neighbor_id.is_some() && l.left_neighbor_same_direction.is_some()).count();
    assert!(with_neighbor > 300);
    assert_eq!(with_neighbor, flagged);
    // CommonRoad gives drivingDir; the opposite-direction neighbours of a two-way street exist.
    assert!(lanes.iter().any(|l| l.map_id.starts_with("commonroad:") && l.left_neighbor_same_direction == Some(false)));
    assert!(lanes.iter().any(|l| l.map_id.starts_with("lanelet2:") && l.left_neighbor_same_direction == Some(false)));
}

/// CommonRoad's signal programs: on USA_Lanker-1_11 (NGSIM Lankershim), lanelet 3440's stop
/// line holds light 11114 (straightRight) and light 11115 (left); its left successor 3667 is
/// governed by 11115 alone, with 11115's cycle (green 170, yellow 30, red 800 steps from step
/// 430, 0.1 s steps). Every row names an intersection lane that follows its stop lane.
#[test]
fn commonroad_traffic_lights_govern_the_successors_in_their_direction() {
    let ingested = shipped();
    let map = "commonroad:USA_Lanker-1_11_T-1";
    let lights: Vec<_> = ingested.traffic_lights.iter().filter(|l| l.map_id == map).collect();
    assert!(lights.len() > 20, "{} rows", lights.len());
    let lanes: std::collections::HashMap<i64, &LaneRow> =
        ingested.lanes.iter().filter(|l| l.map_id == map).map(|l| (l.lane_id, l)).collect();
    for light in &lights {
        assert!(lanes[&light.lane_id].is_intersection, "{light:?}");
        assert!(lanes[&light.stop_lane_id].successors.contains(&light.lane_id), "{light:?}");
    }
    let governing: Vec<_> = lights.iter().filter(|l| l.lane_id == 3667 && l.stop_lane_id == 3440).collect();
    assert_eq!(governing.len(), 1, "{governing:?}");
    let left = governing[0];
    assert_eq!((left.light_id, left.direction.as_str()), (11115, "left"));
    assert_eq!(left.cycle_colors, ["green", "yellow", "red"]);
    assert_eq!((left.cycle_durations_steps.clone(), left.time_offset_steps, left.dt_s), (vec![170, 30, 800], 430, 0.1));
    assert!(!left.is_red_at(43.0) && !left.is_red_at(62.9) && left.is_red_at(63.0) && left.is_red_at(142.9));
    assert!(!left.is_red_at(143.0), "the cycle starts again after 1000 steps");
    // Argoverse 2 records no signal states.
    assert!(ingested.traffic_lights.iter().all(|l| l.map_id.starts_with("commonroad:")));
}
