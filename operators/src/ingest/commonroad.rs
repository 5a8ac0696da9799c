//! CommonRoad scenarios (XML, formats 2017a, 2018a, 2018b and 2020a; gzip-compressed files
//! too): the lanelet network as a map, the obstacles as one scene.
//!
//! * Lanelets: left and right bounds in driving direction, predecessors, successors, adjacency
//!   with `drivingDir`, `speedLimit` (2018b) or speed-limit traffic signs (2020a), lanelet types.
//!   Intersection lanes are the successors of an `<intersection>`'s incomings; files without
//!   intersection elements get them inferred from crossing centerlines.
//! * Each vehicle lanelet's polygon is a drivable-area row (the format has no separate layer).
//! * Traffic lights (2020a): the intersection lanes each governs, with its cycle
//!   (`commonroad_signals`).
//! * Obstacles (`<obstacle>` with a `<role>` in 2017a–2018b, `<dynamicObstacle>` /
//!   `<staticObstacle>` in 2020a): rectangle shapes, initial state plus trajectory; velocity is
//!   along the orientation. In 2017a and 2018a a state's `<time>` is in seconds and the
//!   trajectory starts with the initial state (there is no `<initialState>`); later formats count
//!   time in steps.
//! * The scene's ego: CommonRoad's planning problem has no trajectory, so the ego is the
//!   dynamic vehicle with the most observed steps (ties: lowest id). Later stages may take any
//!   vehicle as ego.

use std::collections::{BTreeMap, BTreeSet};

use roxmltree::{Document, Node};
use schemas::{ErrorRow, LaneRow, MapRow, Point2, SceneRow};

use super::lane_graph::{centerline_from_boundaries, finalize};
use super::object_types::{VEHICLE, from_commonroad};
use super::tracks::{Observation, TrackSet};
use super::{MapData, Problems, lanelet_drivable_areas, valid_coordinate};

/// Steps beyond this are treated as corrupt.
const MAX_STEPS: i64 = 100_000;

fn child<'a, 'i>(node: Node<'a, 'i>, name: &str) -> Option<Node<'a, 'i>> {
    node.children().find(|c| c.has_tag_name(name))
}

fn children<'a, 'i: 'a>(node: Node<'a, 'i>, name: &'a str) -> impl Iterator<Item = Node<'a, 'i>> + 'a {
    node.children().filter(move |c| c.has_tag_name(name))
}

fn text_f64(node: Option<Node>) -> Option<f64> {
    node?.text()?.trim().parse().ok()
}

/// A value given as `<exact>` or as an interval (then its midpoint), as CommonRoad allows.
fn value(node: Option<Node>) -> Option<f64> {
    let node = node?;
    if let Some(v) = text_f64(child(node, "exact")) {
        return Some(v);
    }
    match (text_f64(child(node, "intervalStart")), text_f64(child(node, "intervalEnd"))) {
        (Some(a), Some(b)) => Some((a + b) / 2.0),
        _ => text_f64(Some(node)),
    }
}

fn bound(lanelet: Node, name: &str) -> Result<Vec<Point2>, String> {
    let bound = child(lanelet, name).ok_or_else(|| format!("has no <{name}>"))?;
    children(bound, "point")
        .enumerate()
        .map(|(i, p)| {
            let x = text_f64(child(p, "x")).ok_or_else(|| format!("<{name}> point {i} has no numeric <x>"))?;
            let y = text_f64(child(p, "y")).ok_or_else(|| format!("<{name}> point {i} has no numeric <y>"))?;
            if !valid_coordinate(x) || !valid_coordinate(y) {
                return Err(format!("<{name}> point {i} is non-finite or out of range"));
            }
            Ok([x, y])
        })
        .collect()
}

fn reference(node: Node) -> Result<i64, String> {
    node.attribute("ref")
        .and_then(|r| r.trim().parse().ok())
        .ok_or_else(|| format!("<{}> has no integer ref", node.tag_name().name()))
}

fn lane_type(lanelet: Node) -> &'static str {
    let types: Vec<&str> = children(lanelet, "laneletType").filter_map(|t| t.text()).map(str::trim).collect();
    if types.iter().any(|t| *t == "sidewalk" || *t == "crosswalk") {
        "PEDESTRIAN"
    } else if types.contains(&"bicycleLane") {
        "BIKE"
    } else if types.contains(&"busLane") {
        "BUS"
    } else {
        "VEHICLE"
    }
}

/// Speed limits (m/s) of the 2020a traffic signs, by sign id. `274` is Germany's, `R2-1` the
/// US MUTCD's speed-limit sign; CommonRoad stores their value in m/s.
fn speed_signs(root: Node) -> BTreeMap<i64, f64> {
    let mut signs = BTreeMap::new();
    for sign in root.descendants().filter(|n| n.has_tag_name("trafficSign")) {
        let Some(id) = sign.attribute("id").and_then(|i| i.parse().ok()) else {
            continue;
        };
        for element in children(sign, "trafficSignElement") {
            let code = child(element, "trafficSignID").and_then(|n| n.text()).map(str::trim);
            if matches!(code, Some("274" | "R2-1" | "274.1"))
                && let Some(v) = text_f64(child(element, "additionalValue"))
            {
                signs.insert(id, v);
            }
        }
    }
    signs
}

fn parse_lanelet(node: Node, map_id: &str, signs: &BTreeMap<i64, f64>) -> Result<LaneRow, String> {
    let lane_id = node.attribute("id").and_then(|i| i.trim().parse().ok()).ok_or("has no integer id")?;
    let left = bound(node, "leftBound")?;
    let right = bound(node, "rightBound")?;
    if left.len() < 2 || right.len() < 2 {
        return Err("a bound has fewer than two points".into());
    }
    let n = left.len().max(right.len()).max(2);
    let centerline = centerline_from_boundaries(&left, &right, n);
    let refs = |name: &str| children(node, name).map(reference).collect::<Result<Vec<_>, _>>();
    let adjacent = |name: &str| -> Result<(Option<i64>, Option<bool>), String> {
        match child(node, name) {
            None => Ok((None, None)),
            Some(a) => Ok((Some(reference(a)?), a.attribute("drivingDir").map(|d| d == "same"))),
        }
    };
    let (left_id, left_same) = adjacent("adjacentLeft")?;
    let (right_id, right_same) = adjacent("adjacentRight")?;
    let speed = text_f64(child(node, "speedLimit")).or_else(|| {
        children(node, "trafficSignRef").filter_map(|r| reference(r).ok()).find_map(|id| signs.get(&id).copied())
    });
    Ok(LaneRow {
        map_id: map_id.to_string(),
        lane_id,
        lane_type: lane_type(node).to_string(),
        is_intersection: false,
        centerline,
        left_boundary: left,
        right_boundary: right,
        successors: refs("successor")?,
        predecessors: refs("predecessor")?,
        left_neighbor_id: left_id,
        left_neighbor_same_direction: left_same,
        right_neighbor_id: right_id,
        right_neighbor_same_direction: right_same,
        speed_limit_mps: speed.filter(|v| v.is_finite() && *v > 0.0),
        length_m: 0.0,
    })
}

/// Lanelets inside intersections: the successors (right, straight, left) of every incoming.
fn intersection_lanelets(root: Node) -> (bool, BTreeSet<i64>) {
    let mut ids = BTreeSet::new();
    let mut any = false;
    for intersection in root.descendants().filter(|n| n.has_tag_name("intersection")) {
        any = true;
        for incoming in children(intersection, "incoming") {
            for name in ["successorsRight", "successorsStraight", "successorsLeft"] {
                ids.extend(children(incoming, name).filter_map(|r| reference(r).ok()));
            }
        }
    }
    (any, ids)
}

struct Obstacle<'a, 'i> {
    node: Node<'a, 'i>,
    id: String,
    kind: String,
    is_static: bool,
}

fn obstacles<'a, 'i>(root: Node<'a, 'i>) -> Vec<Obstacle<'a, 'i>> {
    let mut out = Vec::new();
    for node in root.children().filter(|n| n.is_element()) {
        let name = node.tag_name().name();
        let is_static = match name {
            "obstacle" => child(node, "role").and_then(|r| r.text()).map(str::trim) == Some("static"),
            "dynamicObstacle" => false,
            "staticObstacle" => true,
            _ => continue,
        };
        let id = node.attribute("id").unwrap_or("").to_string();
        let kind = child(node, "type").and_then(|t| t.text()).unwrap_or("unknown").trim().to_string();
        out.push(Obstacle { node, id, kind, is_static });
    }
    out
}

/// How a format writes a state's `<time>`.
#[derive(Debug, Clone, Copy, PartialEq)]
enum TimeUnit {
    /// A step index (2018b, 2020a).
    Steps,
    /// Seconds, on the scenario's time step (2017a, 2018a).
    Seconds(f64),
}

impl TimeUnit {
    fn of(root: Node, dt_s: Option<f64>) -> Self {
        match (root.attribute("commonRoadVersion").map(str::trim), dt_s) {
            (Some("2017a" | "2018a"), Some(dt)) => TimeUnit::Seconds(dt),
            _ => TimeUnit::Steps,
        }
    }

    /// The step a `<time>` value stands for.
    fn step(self, time: f64) -> Result<i64, String> {
        let step = match self {
            TimeUnit::Steps => time,
            TimeUnit::Seconds(dt) => {
                let step = (time / dt).round();
                if (time - step * dt).abs() > 0.01 * dt {
                    return Err(format!("state time {time} s is not on the {dt} s time step"));
                }
                step
            }
        };
        if !(0.0..MAX_STEPS as f64).contains(&step) || step.fract() != 0.0 {
            return Err(format!("state time {time} is not a step index in range"));
        }
        Ok(step as i64)
    }
}

fn parse_state(state: Node, unit: TimeUnit) -> Result<(i64, f64, f64, f64, Option<f64>), String> {
    let position = child(state, "position").ok_or("state has no <position>")?;
    // An exact <point>, or an uncertainty set (rectangle, circle) whose centre we take.
    let point = child(position, "point")
        .or_else(|| ["rectangle", "circle"].iter().find_map(|shape| child(child(position, shape)?, "center")))
        .ok_or("state position is neither a <point> nor a rectangle or circle with a <center>")?;
    let x = text_f64(child(point, "x")).ok_or("state position has no numeric <x>")?;
    let y = text_f64(child(point, "y")).ok_or("state position has no numeric <y>")?;
    let orientation = value(child(state, "orientation")).ok_or("state has no <orientation>")?;
    let time = value(child(state, "time")).ok_or("state has no <time>")?;
    if !valid_coordinate(x) || !valid_coordinate(y) || !orientation.is_finite() {
        return Err("state pose is non-finite or out of range".into());
    }
    let step = unit.step(time)?;
    let velocity = value(child(state, "velocity")).filter(|v| v.is_finite());
    Ok((step, x, y, orientation, velocity))
}

fn shape_size(node: Node) -> Result<(f64, f64), String> {
    let shape = child(node, "shape").ok_or("has no <shape>")?;
    if let Some(r) = child(shape, "rectangle") {
        let l = text_f64(child(r, "length")).ok_or("rectangle has no numeric <length>")?;
        let w = text_f64(child(r, "width")).ok_or("rectangle has no numeric <width>")?;
        if l > 0.0 && w > 0.0 && l < 100.0 && w < 100.0 {
            return Ok((l, w));
        }
        return Err(format!("rectangle size {l} × {w} is not positive and below 100 m"));
    }
    if let Some(c) = child(shape, "circle") {
        let r = text_f64(child(c, "radius")).filter(|r| *r > 0.0 && *r < 50.0).ok_or("circle has no valid <radius>")?;
        return Ok((2.0 * r, 2.0 * r));
    }
    Err("only rectangle and circle shapes are supported".into())
}

/// Parses a CommonRoad file into its map and (when it has obstacles) one scene.
pub fn parse(bytes: &[u8], source_file: &str) -> Result<(MapData, Option<SceneRow>, Vec<ErrorRow>), ErrorRow> {
    let file_error = |m: String| Problems::file_error(source_file, m);
    let text = std::str::from_utf8(bytes).map_err(|e| file_error(format!("not UTF-8 text: {e}")))?;
    let doc = Document::parse(text).map_err(|e| file_error(format!("not well-formed XML: {e}")))?;
    let root = doc.root_element();
    if root.tag_name().name() != "commonRoad" {
        return Err(file_error(format!(
            "unknown root element <{}>; a CommonRoad file starts with <commonRoad>",
            root.tag_name().name()
        )));
    }
    let name = root.attribute("benchmarkID").map(str::to_string).unwrap_or_else(|| {
        let file = source_file.rsplit('/').next().unwrap_or(source_file);
        file.trim_end_matches(".gz").trim_end_matches(".xml").to_string()
    });
    let map_id = format!("commonroad:{name}");
    let dt_s = root.attribute("timeStepSize").and_then(|v| v.parse::<f64>().ok()).filter(|v| *v > 0.0 && v.is_finite());
    let mut problems = Problems::new(source_file);

    let signs = speed_signs(root);
    let mut lanes = Vec::new();
    for node in
        children(root, "lanelet").chain(child(root, "laneletNetwork").into_iter().flat_map(|n| children(n, "lanelet")))
    {
        let key = format!("lanelet {}", node.attribute("id").unwrap_or("?"));
        match parse_lanelet(node, &map_id, &signs) {
            Ok(lane) => lanes.push(lane),
            Err(message) => problems.report(key, message),
        }
    }
    let (has_intersections, in_intersection) = intersection_lanelets(root);
    for lane in &mut lanes {
        lane.is_intersection = in_intersection.contains(&lane.lane_id);
    }
    let lanes = finalize(lanes, !has_intersections, &mut problems);
    let traffic_lights = super::commonroad_signals::traffic_lights(root, &map_id, dt_s, &lanes, &mut problems);
    let drivable_areas = lanelet_drivable_areas(&lanes);
    let map = MapRow {
        map_id: map_id.clone(),
        source: "commonroad".into(),
        source_file: source_file.to_string(),
        frame: format!("CommonRoad scenario frame of {name} (metres)"),
        origin_lat_deg: None,
        origin_lon_deg: None,
        lane_count: lanes.len() as u32,
        drivable_area_count: drivable_areas.len() as u32,
    };

    let found = obstacles(root);
    let mut scene = None;
    if !found.is_empty() {
        match dt_s {
            None => problems.report("", "the root has no valid timeStepSize; obstacles skipped"),
            Some(dt) => {
                let unit = TimeUnit::of(root, dt_s);
                scene = parse_scene(&found, &name, &map_id, source_file, (dt, unit), &mut problems);
            }
        }
    }
    let data = MapData { map: Some(map), lanes, drivable_areas, crosswalks: Vec::new(), traffic_lights };
    Ok((data, scene, problems.errors))
}

fn parse_scene(
    found: &[Obstacle],
    name: &str,
    map_id: &str,
    source_file: &str,
    (dt, unit): (f64, TimeUnit),
    problems: &mut Problems,
) -> Option<SceneRow> {
    let mut set = TrackSet::default();
    let mut max_step = 0i64;
    let mut statics = Vec::new();
    let mut dynamic_steps: BTreeMap<String, usize> = BTreeMap::new();
    for obstacle in found {
        let key = format!("obstacle {}", obstacle.id);
        if obstacle.id.is_empty() {
            problems.report(key, "has no id");
            continue;
        }
        let size = match shape_size(obstacle.node) {
            Ok(s) => s,
            Err(m) => {
                problems.report(key, m);
                continue;
            }
        };
        let object_type = from_commonroad(&obstacle.kind);
        let mut states = Vec::new();
        // 2017a and 2018a have no initial state apart from the trajectory: it is its first.
        let initial_in_trajectory = matches!(unit, TimeUnit::Seconds(_));
        match child(obstacle.node, "initialState").map(|s| parse_state(s, unit)) {
            Some(Ok(s)) => states.push(s),
            Some(Err(m)) => {
                problems.report(key, format!("initial state: {m}"));
                continue;
            }
            None if initial_in_trajectory => {}
            None => {
                problems.report(key, "has no <initialState>");
                continue;
            }
        }
        if let Some(trajectory) = child(obstacle.node, "trajectory") {
            for (i, state) in children(trajectory, "state").enumerate() {
                match parse_state(state, unit) {
                    Ok(s) => states.push(s),
                    Err(m) => problems.report(format!("{key} state {i}"), m),
                }
            }
        }
        if states.is_empty() {
            problems.report(key, "has no state");
            continue;
        }
        let size3 = (size.0, size.1, 1.5);
        if obstacle.is_static {
            statics.push((obstacle.id.clone(), object_type, obstacle.kind.clone(), size3, states[0]));
            continue;
        }
        if object_type == VEHICLE {
            dynamic_steps.insert(obstacle.id.clone(), states.len());
        }
        for (step, x, y, heading, speed) in states {
            max_step = max_step.max(step);
            let velocity = speed.map(|v| (v * heading.cos(), v * heading.sin()));
            set.observe(
                &obstacle.id,
                object_type,
                &obstacle.kind,
                size3,
                Observation { step: step as usize, x, y, heading, velocity },
            );
        }
    }
    if dynamic_steps.is_empty() {
        problems.report("", "no dynamic vehicle to serve as ego; the scene is skipped");
        return None;
    }
    // Static obstacles stand still for the whole scene.
    for (id, object_type, kind, size, (_, x, y, heading, _)) in statics {
        for step in 0..=max_step as usize {
            set.observe(&id, object_type, &kind, size, Observation { step, x, y, heading, velocity: Some((0.0, 0.0)) });
        }
    }
    let step_time_s: Vec<f64> = (0..=max_step).map(|k| k as f64 * dt).collect();
    let tracks = set.into_tracks(&step_time_s);
    let mut best: Option<(&String, usize)> = None;
    for (id, steps) in &dynamic_steps {
        if best.is_none_or(|(_, s)| *steps > s || (*steps == s && numeric_lt(id, best.unwrap().0))) {
            best = Some((id, *steps));
        }
    }
    let ego_id = best.map(|(id, _)| id.clone())?;
    let ego_index = tracks.iter().position(|t| t.track_id == ego_id)? as i32;
    Some(SceneRow {
        scene_id: format!("commonroad:{name}"),
        map_id: map_id.to_string(),
        source: "commonroad".into(),
        source_file: source_file.to_string(),
        dt_s: dt,
        num_steps: step_time_s.len() as u32,
        start_time_s: 0.0,
        step_time_s,
        ego_index,
        tracks,
    })
}

fn numeric_lt(a: &str, b: &str) -> bool {
    match (a.parse::<i64>(), b.parse::<i64>()) {
        (Ok(x), Ok(y)) => x < y,
        _ => a < b,
    }
}
