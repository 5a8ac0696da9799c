//! Argoverse 2 vector maps (`log_map_archive_*.json`): lane segments, drivable areas and
//! pedestrian crossings, in the AV2 city frame.
//!
//! Maps may carry a `centerline` per lane segment (motion-forecasting maps) or not (sensor
//! dataset maps); without one it is computed from the two boundaries the way the AV2 API does
//! (`compute_midpoint_line` with 10 interpolation points).

use schemas::{CrosswalkRow, DrivableAreaRow, ErrorRow, LaneRow, MapRow, Point2};
use serde_json::Value;

use super::lane_graph::{CENTERLINE_POINTS, centerline_from_boundaries, finalize, polyline_ok};
use super::{MapData, Problems, valid_coordinate};

/// The map id of an AV2 map file: `av2:` and the file stem without `log_map_archive_`.
pub fn map_id_for(file_name: &str) -> String {
    let stem = file_name.strip_suffix(".json").unwrap_or(file_name);
    format!("av2:{}", stem.strip_prefix("log_map_archive_").unwrap_or(stem))
}

fn points(value: &Value) -> Result<Vec<Point2>, String> {
    let list = value.as_array().ok_or("expected a list of {x, y, z} points")?;
    list.iter()
        .enumerate()
        .map(|(i, p)| {
            let coordinate =
                |k: &str| p.get(k).and_then(Value::as_f64).ok_or_else(|| format!("point {i} has no numeric `{k}`"));
            let (x, y) = (coordinate("x")?, coordinate("y")?);
            if !valid_coordinate(x) || !valid_coordinate(y) {
                return Err(format!("point {i} has a non-finite or out-of-range coordinate"));
            }
            Ok([x, y])
        })
        .collect()
}

fn id_of(key: &str, value: &Value) -> Result<i64, String> {
    value
        .get("id")
        .and_then(Value::as_i64)
        .or_else(|| key.parse().ok())
        .ok_or_else(|| "has no integer `id`".to_string())
}

fn ids(value: Option<&Value>) -> Result<Vec<i64>, String> {
    match value {
        None | Some(Value::Null) => Ok(Vec::new()),
        Some(Value::Array(list)) => {
            list.iter().map(|v| v.as_i64().ok_or_else(|| format!("lane reference {v} is not an integer"))).collect()
        }
        Some(other) => Err(format!("expected a list of lane ids, found {other}")),
    }
}

fn optional_id(value: Option<&Value>) -> Result<Option<i64>, String> {
    match value {
        None | Some(Value::Null) => Ok(None),
        Some(v) => v.as_i64().map(Some).ok_or_else(|| format!("neighbour id {v} is not an integer")),
    }
}

/// Items of a layer that may be a JSON object keyed by id (the AV2 layout) or a list.
fn entries<'a>(root: &'a Value, layer: &str) -> Vec<(String, &'a Value)> {
    match root.get(layer) {
        Some(Value::Object(map)) => map.iter().map(|(k, v)| (k.clone(), v)).collect(),
        Some(Value::Array(list)) => list.iter().enumerate().map(|(i, v)| (i.to_string(), v)).collect(),
        _ => Vec::new(),
    }
}

fn parse_lane(key: &str, value: &Value, map_id: &str) -> Result<LaneRow, String> {
    let lane_id = id_of(key, value)?;
    let left = points(value.get("left_lane_boundary").ok_or("has no `left_lane_boundary`")?)
        .map_err(|e| format!("left_lane_boundary: {e}"))?;
    let right = points(value.get("right_lane_boundary").ok_or("has no `right_lane_boundary`")?)
        .map_err(|e| format!("right_lane_boundary: {e}"))?;
    if left.len() < 2 || right.len() < 2 {
        return Err("a boundary has fewer than two points".into());
    }
    let centerline = match value.get("centerline") {
        Some(c) => points(c).map_err(|e| format!("centerline: {e}"))?,
        None => centerline_from_boundaries(&left, &right, CENTERLINE_POINTS),
    };
    let lane_type = match value.get("lane_type").and_then(Value::as_str) {
        Some(t @ ("VEHICLE" | "BUS" | "BIKE" | "PEDESTRIAN")) => t.to_string(),
        Some(other) => return Err(format!("unknown lane_type `{other}`")),
        None => "VEHICLE".to_string(),
    };
    let is_intersection = match value.get("is_intersection") {
        None | Some(Value::Null) => false,
        Some(v) => v.as_bool().ok_or("`is_intersection` is not a boolean")?,
    };
    Ok(LaneRow {
        map_id: map_id.to_string(),
        lane_id,
        lane_type,
        is_intersection,
        centerline,
        left_boundary: left,
        right_boundary: right,
        successors: ids(value.get("successors"))?,
        predecessors: ids(value.get("predecessors"))?,
        left_neighbor_id: optional_id(value.get("left_neighbor_id"))?,
        left_neighbor_same_direction: None,
        right_neighbor_id: optional_id(value.get("right_neighbor_id"))?,
        right_neighbor_same_direction: None,
        speed_limit_mps: None,
        length_m: 0.0,
    })
}

/// Parses one AV2 map file. `Err` means the file as a whole is unusable.
pub fn parse(bytes: &[u8], source_file: &str, map_id: &str) -> Result<(MapData, Vec<ErrorRow>), ErrorRow> {
    let root: Value =
        serde_json::from_slice(bytes).map_err(|e| Problems::file_error(source_file, format!("not valid JSON: {e}")))?;
    if !root.is_object() || root.get("lane_segments").is_none() {
        return Err(Problems::file_error(
            source_file,
            "not an Argoverse 2 map: expected a JSON object with `lane_segments`",
        ));
    }
    let mut problems = Problems::new(source_file);
    let mut lanes = Vec::new();
    for (key, value) in entries(&root, "lane_segments") {
        match parse_lane(&key, value, map_id) {
            Ok(lane) => lanes.push(lane),
            Err(message) => problems.report(format!("lane_segments[{key}]"), message),
        }
    }
    let lanes = finalize(lanes, false, &mut problems);

    let mut drivable_areas = Vec::new();
    for (key, value) in entries(&root, "drivable_areas") {
        let parsed = id_of(&key, value).and_then(|id| {
            let ring = points(value.get("area_boundary").ok_or("has no `area_boundary`")?)?;
            if ring.len() < 3 {
                return Err("area_boundary has fewer than three points".to_string());
            }
            Ok(DrivableAreaRow {
                map_id: map_id.to_string(),
                area_id: id,
                kind: "av2_drivable_area".into(),
                polygon: ring,
            })
        });
        match parsed {
            Ok(area) => drivable_areas.push(area),
            Err(message) => problems.report(format!("drivable_areas[{key}]"), message),
        }
    }

    let mut crosswalks = Vec::new();
    for (key, value) in entries(&root, "pedestrian_crossings") {
        let parsed = id_of(&key, value).and_then(|id| {
            let e1 = points(value.get("edge1").ok_or("has no `edge1`")?)?;
            let e2 = points(value.get("edge2").ok_or("has no `edge2`")?)?;
            // The two edges run side by side; the crossing is the quadrilateral between them.
            let ring: Vec<Point2> = e1.iter().copied().chain(e2.iter().rev().copied()).collect();
            if ring.len() < 3 || !polyline_ok(&ring) {
                return Err("edges do not form a polygon".to_string());
            }
            Ok(CrosswalkRow { map_id: map_id.to_string(), crosswalk_id: id, polygon: ring })
        });
        match parsed {
            Ok(c) => crosswalks.push(c),
            Err(message) => problems.report(format!("pedestrian_crossings[{key}]"), message),
        }
    }
    let map = MapRow {
        map_id: map_id.to_string(),
        source: "av2".into(),
        source_file: source_file.to_string(),
        frame: "Argoverse 2 city frame (metres, x east, y north) of the log's city".into(),
        origin_lat_deg: None,
        origin_lon_deg: None,
        lane_count: lanes.len() as u32,
        drivable_area_count: drivable_areas.len() as u32,
    };
    Ok((MapData { map: Some(map), lanes, drivable_areas, crosswalks, traffic_lights: Vec::new() }, problems.errors))
}
