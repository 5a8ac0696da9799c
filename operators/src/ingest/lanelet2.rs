//! Lanelet2 maps in OSM XML: nodes in latitude / longitude, ways as line strings, relations of
//! `type=lanelet` with a `left` and a `right` way.
//!
//! * Coordinates are projected onto a local transverse-Mercator plane (WGS84 ellipsoid, scale 1)
//!   centred at the mean of the map's nodes; `local_x` / `local_y` node tags, where a map carries
//!   them, are used as they are instead.
//! * As Lanelet2's loader does, the right bound is reversed when it runs against the left one.
//! * Successors are derived from shared end points: B follows A when A's bounds end at the nodes
//!   where B's bounds start. Neighbours are lanelets sharing a bound way (same direction when the
//!   shared bound runs the same way in both, opposite otherwise).
//! * Lanelet2 has no intersection flag; intersections are inferred from crossing centerlines.
//! * A two-way lanelet (`one_way=no`) becomes one lane in the direction of its left bound.

use std::collections::{BTreeMap, HashMap};

use roxmltree::{Document, Node};
use schemas::{ErrorRow, LaneRow, MapRow, Point2};

use super::lane_graph::{centerline_from_boundaries, finalize};
use super::{MapData, Problems, lanelet_drivable_areas, valid_coordinate};
use crate::geom::dist;

/// WGS84 semi-major axis (m) and flattening.
const WGS84_A: f64 = 6_378_137.0;
const WGS84_F: f64 = 1.0 / 298.257_223_563;

/// A transverse-Mercator projection centred at (`lat0`, `lon0`) with unit scale: x east,
/// y north, metres, (0, 0) at the origin.
#[derive(Debug, Clone, Copy)]
pub struct LocalTransverseMercator {
    pub lat0_deg: f64,
    pub lon0_deg: f64,
    y0: f64,
}

impl LocalTransverseMercator {
    pub fn new(lat0_deg: f64, lon0_deg: f64) -> Self {
        let mut p = Self { lat0_deg, lon0_deg, y0: 0.0 };
        p.y0 = p.raw(lat0_deg, lon0_deg)[1];
        p
    }

    fn meridian_arc(phi: f64) -> f64 {
        let e2 = WGS84_F * (2.0 - WGS84_F);
        let (e4, e6) = (e2 * e2, e2 * e2 * e2);
        WGS84_A
            * ((1.0 - e2 / 4.0 - 3.0 * e4 / 64.0 - 5.0 * e6 / 256.0) * phi
                - (3.0 * e2 / 8.0 + 3.0 * e4 / 32.0 + 45.0 * e6 / 1024.0) * (2.0 * phi).sin()
                + (15.0 * e4 / 256.0 + 45.0 * e6 / 1024.0) * (4.0 * phi).sin()
                - (35.0 * e6 / 3072.0) * (6.0 * phi).sin())
    }

    /// Snyder's series (Map Projections, USGS 1987, eqs. 8-9 and 8-10), accurate to well below a
    /// millimetre within a few kilometres of the central meridian.
    fn raw(&self, lat_deg: f64, lon_deg: f64) -> Point2 {
        let e2 = WGS84_F * (2.0 - WGS84_F);
        let ep2 = e2 / (1.0 - e2);
        let phi = lat_deg.to_radians();
        let (s, c) = phi.sin_cos();
        let n = WGS84_A / (1.0 - e2 * s * s).sqrt();
        let t = (s / c).powi(2);
        let cc = ep2 * c * c;
        let a = (lon_deg - self.lon0_deg).to_radians() * c;
        let m = Self::meridian_arc(phi);
        let x = n
            * (a + (1.0 - t + cc) * a.powi(3) / 6.0
                + (5.0 - 18.0 * t + t * t + 72.0 * cc - 58.0 * ep2) * a.powi(5) / 120.0);
        let y = m + n
            * (s / c)
            * (a * a / 2.0
                + (5.0 - t + 9.0 * cc + 4.0 * cc * cc) * a.powi(4) / 24.0
                + (61.0 - 58.0 * t + t * t + 600.0 * cc - 330.0 * ep2) * a.powi(6) / 720.0);
        [x, y]
    }

    pub fn project(&self, lat_deg: f64, lon_deg: f64) -> Point2 {
        let [x, y] = self.raw(lat_deg, lon_deg);
        [x, y - self.y0]
    }
}

/// Mean signed offset of `probe`'s points to the left of `line` (positive: on its left), from
/// the cross product with the line's overall direction.
fn left_of(line: &[Point2], probe: &[Point2]) -> f64 {
    let (a, b) = (line[0], line[line.len() - 1]);
    let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
    let norm = dx.hypot(dy).max(1e-9);
    probe.iter().map(|p| (dx * (p[1] - a[1]) - dy * (p[0] - a[0])) / norm).sum::<f64>() / probe.len().max(1) as f64
}

fn tag<'a>(node: Node<'a, '_>, key: &str) -> Option<&'a str> {
    node.children()
        .filter(|c| c.has_tag_name("tag"))
        .find(|t| t.attribute("k") == Some(key))
        .and_then(|t| t.attribute("v"))
}

fn lane_type(subtype: Option<&str>) -> Option<&'static str> {
    match subtype.unwrap_or("road") {
        "road" | "highway" | "play_street" | "emergency_lane" | "exit" => Some("VEHICLE"),
        "bus_lane" => Some("BUS"),
        "bicycle_lane" => Some("BIKE"),
        "walkway" | "crosswalk" | "stairs" => Some("PEDESTRIAN"),
        _ => None,
    }
}

struct Lanelet {
    id: i64,
    left: Vec<i64>,
    right: Vec<i64>,
    left_way: i64,
    right_way: i64,
    right_reversed: bool,
    lane_type: &'static str,
    speed_limit_mps: Option<f64>,
}

pub fn parse(bytes: &[u8], source_file: &str) -> Result<(MapData, Vec<ErrorRow>), ErrorRow> {
    let file_error = |m: String| Problems::file_error(source_file, m);
    let text = std::str::from_utf8(bytes).map_err(|e| file_error(format!("not UTF-8 text: {e}")))?;
    let doc = Document::parse(text).map_err(|e| file_error(format!("not well-formed XML: {e}")))?;
    let root = doc.root_element();
    if root.tag_name().name() != "osm" {
        return Err(file_error(format!(
            "unknown root element <{}>; a Lanelet2 map is an OSM file with root <osm>",
            root.tag_name().name()
        )));
    }
    let name = source_file.rsplit('/').next().unwrap_or(source_file).trim_end_matches(".osm").to_string();
    let map_id = format!("lanelet2:{name}");
    let mut problems = Problems::new(source_file);

    // Nodes: (lat, lon) or local metric coordinates.
    let mut geographic: BTreeMap<i64, (f64, f64)> = BTreeMap::new();
    let mut local: HashMap<i64, Point2> = HashMap::new();
    for node in root.children().filter(|n| n.has_tag_name("node")) {
        let key = format!("node {}", node.attribute("id").unwrap_or("?"));
        let Some(id) = node.attribute("id").and_then(|v| v.parse::<i64>().ok()) else {
            problems.report(key, "has no integer id");
            continue;
        };
        let local_xy =
            tag(node, "local_x").zip(tag(node, "local_y")).and_then(|(x, y)| Some([x.parse().ok()?, y.parse().ok()?]));
        if let Some(p) = local_xy.filter(|p: &Point2| valid_coordinate(p[0]) && valid_coordinate(p[1])) {
            local.insert(id, p);
            continue;
        }
        let lat = node.attribute("lat").and_then(|v| v.parse::<f64>().ok());
        let lon = node.attribute("lon").and_then(|v| v.parse::<f64>().ok());
        match (lat, lon) {
            (Some(lat), Some(lon)) if (-90.0..=90.0).contains(&lat) && (-180.0..=180.0).contains(&lon) => {
                geographic.insert(id, (lat, lon));
            }
            _ => problems.report(key, "has no valid lat / lon (or local_x / local_y)"),
        }
    }
    let origin = (!geographic.is_empty()).then(|| {
        let n = geographic.len() as f64;
        let (la, lo) = geographic.values().fold((0.0, 0.0), |(a, b), (la, lo)| (a + la, b + lo));
        (la / n, lo / n)
    });
    let mut position: HashMap<i64, Point2> = local;
    if let Some((lat0, lon0)) = origin {
        let projection = LocalTransverseMercator::new(lat0, lon0);
        for (id, (lat, lon)) in &geographic {
            position.insert(*id, projection.project(*lat, *lon));
        }
    }

    let mut ways: HashMap<i64, Vec<i64>> = HashMap::new();
    for way in root.children().filter(|n| n.has_tag_name("way")) {
        let key = format!("way {}", way.attribute("id").unwrap_or("?"));
        let Some(id) = way.attribute("id").and_then(|v| v.parse::<i64>().ok()) else {
            problems.report(key, "has no integer id");
            continue;
        };
        let refs: Vec<i64> =
            way.children().filter(|c| c.has_tag_name("nd")).filter_map(|n| n.attribute("ref")?.parse().ok()).collect();
        if refs.len() < 2 {
            problems.report(key, format!("has {} node reference(s); a line string needs at least two", refs.len()));
            continue;
        }
        if let Some(missing) = refs.iter().find(|r| !position.contains_key(r)) {
            problems.report(key, format!("references node {missing}, which is missing or invalid"));
            continue;
        }
        ways.insert(id, refs);
    }

    let mut lanelets = Vec::new();
    for relation in root.children().filter(|n| n.has_tag_name("relation")) {
        if tag(relation, "type") != Some("lanelet") {
            continue;
        }
        let key = format!("lanelet {}", relation.attribute("id").unwrap_or("?"));
        let Some(id) = relation.attribute("id").and_then(|v| v.parse::<i64>().ok()) else {
            problems.report(key, "has no integer id");
            continue;
        };
        let Some(lane_type) = lane_type(tag(relation, "subtype")) else {
            continue; // not a lane (e.g. a parking lot or building outline tagged as lanelet)
        };
        let member = |role: &str| {
            relation
                .children()
                .filter(|c| c.has_tag_name("member"))
                .find(|m| m.attribute("role") == Some(role) && m.attribute("type") == Some("way"))
                .and_then(|m| m.attribute("ref")?.parse::<i64>().ok())
        };
        let (Some(left_way), Some(right_way)) = (member("left"), member("right")) else {
            problems.report(key, "needs one `left` and one `right` way member");
            continue;
        };
        let (Some(left), Some(right)) = (ways.get(&left_way), ways.get(&right_way)) else {
            problems.report(key, format!("bound way {left_way} or {right_way} is missing or invalid"));
            continue;
        };
        let p = |id: &i64| position[id];
        // Lanelet2 flips the right bound when it starts nearer the left bound's end.
        let right_reversed = dist(p(&left[0]), p(&right[0])) > dist(p(&left[0]), p(right.last().unwrap()));
        let mut left = left.clone();
        let mut right = right.clone();
        if right_reversed {
            right.reverse();
        }
        // With both bounds aligned, the left one must lie on the left of travel. A lanelet whose
        // left way runs against its driving direction (a way shared with an oncoming lanelet)
        // drives the other way: reverse both.
        let points = |ids: &[i64]| ids.iter().map(|i| position[i]).collect::<Vec<Point2>>();
        if left_of(&points(&right), &points(&left)) < 0.0 {
            left.reverse();
            right.reverse();
        }
        let speed_limit_mps = tag(relation, "speed_limit")
            .and_then(|v| v.trim_end_matches("km/h").trim().parse::<f64>().ok())
            .map(|kmh| kmh / 3.6);
        lanelets.push(Lanelet {
            id,
            left: left.clone(),
            right,
            left_way,
            right_way,
            right_reversed,
            lane_type,
            speed_limit_mps,
        });
    }

    // Successors through shared end nodes.
    let mut starting_at: HashMap<(i64, i64), Vec<i64>> = HashMap::new();
    for l in &lanelets {
        starting_at.entry((l.left[0], l.right[0])).or_default().push(l.id);
    }
    let mut by_way: HashMap<i64, Vec<(i64, &str)>> = HashMap::new();
    for l in &lanelets {
        by_way.entry(l.left_way).or_default().push((l.id, "left"));
        by_way.entry(l.right_way).or_default().push((l.id, "right"));
    }
    let direction: HashMap<i64, (bool, &Lanelet)> = lanelets.iter().map(|l| (l.id, (l.right_reversed, l))).collect();
    let mut lanes = Vec::with_capacity(lanelets.len());
    for l in &lanelets {
        let line = |ids: &[i64]| ids.iter().map(|i| position[i]).collect::<Vec<Point2>>();
        let (left, right) = (line(&l.left), line(&l.right));
        let centerline = centerline_from_boundaries(&left, &right, left.len().max(right.len()).max(2));
        let end = (*l.left.last().unwrap(), *l.right.last().unwrap());
        let successors: Vec<i64> =
            starting_at.get(&end).cloned().unwrap_or_default().into_iter().filter(|s| *s != l.id).collect();
        // A neighbour shares one of this lanelet's bound ways. It drives the same way when the
        // shared bound, oriented as each lanelet uses it, starts at the same node in both.
        let neighbour = |way: i64, mine: &[i64]| -> (Option<i64>, Option<bool>) {
            by_way
                .get(&way)
                .into_iter()
                .flatten()
                .filter(|(other, _)| *other != l.id)
                .find_map(|(other, role)| {
                    let (_, o) = direction.get(other)?;
                    let theirs = if *role == "left" { &o.left } else { &o.right };
                    Some((Some(*other), Some(theirs.first() == mine.first())))
                })
                .unwrap_or((None, None))
        };
        let (left_neighbor_id, left_neighbor_same_direction) = neighbour(l.left_way, &l.left);
        let (right_neighbor_id, right_neighbor_same_direction) = neighbour(l.right_way, &l.right);
        lanes.push(LaneRow {
            map_id: map_id.clone(),
            lane_id: l.id,
            lane_type: l.lane_type.to_string(),
            is_intersection: false,
            centerline,
            left_boundary: left,
            right_boundary: right,
            successors,
            predecessors: Vec::new(),
            left_neighbor_id,
            left_neighbor_same_direction,
            right_neighbor_id,
            right_neighbor_same_direction,
            speed_limit_mps: l.speed_limit_mps,
            length_m: 0.0,
        });
    }
    let mut predecessors: HashMap<i64, Vec<i64>> = HashMap::new();
    for lane in &lanes {
        for s in &lane.successors {
            predecessors.entry(*s).or_default().push(lane.lane_id);
        }
    }
    for lane in &mut lanes {
        lane.predecessors = predecessors.remove(&lane.lane_id).unwrap_or_default();
    }
    lanes.sort_by_key(|l| l.lane_id);
    let lanes = finalize(lanes, true, &mut problems);
    let drivable_areas = lanelet_drivable_areas(&lanes);
    let map = MapRow {
        map_id,
        source: "lanelet2".into(),
        source_file: source_file.to_string(),
        frame: match origin {
            Some((lat, lon)) => format!(
                "local transverse Mercator (WGS84, scale 1) centred at lat {lat:.9}, lon {lon:.9}; metres, x east, y north"
            ),
            None => "the map's own local_x / local_y frame (metres)".into(),
        },
        origin_lat_deg: origin.map(|o| o.0),
        origin_lon_deg: origin.map(|o| o.1),
        lane_count: lanes.len() as u32,
        drivable_area_count: drivable_areas.len() as u32,
    };
    Ok((
        MapData { map: Some(map), lanes, drivable_areas, crosswalks: Vec::new(), traffic_lights: Vec::new() },
        problems.errors,
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn projection_is_metric_near_the_origin() {
        let p = LocalTransverseMercator::new(49.0, 8.4);
        let origin = p.project(49.0, 8.4);
        assert!(origin[0].abs() < 1e-9 && origin[1].abs() < 1e-9);
        // One arc-second of latitude is about 30.9 m at 49°N; of longitude, 20.3 m.
        let north = p.project(49.0 + 1.0 / 3600.0, 8.4);
        let east = p.project(49.0, 8.4 + 1.0 / 3600.0);
        assert!((north[1] - 30.89).abs() < 0.05, "{north:?}");
        assert!((east[0] - 20.29).abs() < 0.05, "{east:?}");
    }
}
