//! CommonRoad traffic lights (2020a): each `<trafficLight>`'s cycle, offset, direction and
//! activity, and the intersection lanes it governs (see `schemas::signals`).
//!
//! A lanelet refers to the lights at its end (`<trafficLightRef>`, in the lanelet or its
//! `<stopLine>`); an intersection's `<incoming>` lists its successors to the right, straight and
//! left. A light governs those successors of its lanelet that lie in the directions it shows.
//! A light that cannot be read (no cycle, a non-integer duration) becomes an error row naming
//! it, and the rest of the file is kept.

use std::collections::{BTreeMap, BTreeSet};

use roxmltree::Node;
use schemas::{LaneRow, TrafficLightRow};

use super::Problems;

/// One parsed `<trafficLight>`.
struct Light {
    colors: Vec<String>,
    durations_steps: Vec<i64>,
    offset_steps: i64,
    direction: String,
    active: bool,
}

const COLORS: [&str; 5] = ["red", "redYellow", "green", "yellow", "inactive"];
const DIRECTIONS: [&str; 7] = ["right", "straight", "left", "leftStraight", "straightRight", "leftRight", "all"];

fn text<'a>(node: Option<Node<'a, '_>>) -> Option<&'a str> {
    node.and_then(|n| n.text()).map(str::trim)
}

fn child<'a, 'i>(node: Node<'a, 'i>, name: &str) -> Option<Node<'a, 'i>> {
    node.children().find(|c| c.has_tag_name(name))
}

fn parse_light(node: Node) -> Result<Light, String> {
    let cycle = child(node, "cycle").ok_or("has no <cycle>")?;
    let mut colors = Vec::new();
    let mut durations_steps = Vec::new();
    for element in cycle.children().filter(|c| c.has_tag_name("cycleElement")) {
        let duration: i64 = text(child(element, "duration"))
            .and_then(|d| d.parse().ok())
            .filter(|d| *d > 0 && *d < 1_000_000)
            .ok_or("a cycle element has no positive integer <duration> (time steps)")?;
        let color = text(child(element, "color")).ok_or("a cycle element has no <color>")?;
        if !COLORS.contains(&color) {
            return Err(format!("unknown colour `{color}`: one of {}", COLORS.join(", ")));
        }
        colors.push(color.to_string());
        durations_steps.push(duration);
    }
    if colors.is_empty() {
        return Err("its <cycle> has no <cycleElement>".into());
    }
    let offset_steps = match text(child(cycle, "timeOffset")) {
        None => 0,
        Some(t) => t.parse().map_err(|_| format!("<timeOffset> `{t}` is not an integer number of time steps"))?,
    };
    let direction = text(child(node, "direction")).unwrap_or("all").to_string();
    if !DIRECTIONS.contains(&direction.as_str()) {
        return Err(format!("unknown direction `{direction}`: one of {}", DIRECTIONS.join(", ")));
    }
    let active = text(child(node, "active")).is_none_or(|a| a != "false");
    Ok(Light { colors, durations_steps, offset_steps, direction, active })
}

/// The successor directions a light's direction covers.
fn covers(direction: &str) -> &'static [&'static str] {
    match direction {
        "right" => &["successorsRight"],
        "straight" => &["successorsStraight"],
        "left" => &["successorsLeft"],
        "leftStraight" => &["successorsLeft", "successorsStraight"],
        "straightRight" => &["successorsStraight", "successorsRight"],
        "leftRight" => &["successorsLeft", "successorsRight"],
        _ => &["successorsRight", "successorsStraight", "successorsLeft"],
    }
}

fn reference(node: Node) -> Option<i64> {
    node.attribute("ref").and_then(|r| r.trim().parse().ok())
}

/// The rows of a file's lights: one per (intersection lane, light governing its entry).
pub fn traffic_lights(
    root: Node,
    map_id: &str,
    dt_s: Option<f64>,
    lanes: &[LaneRow],
    problems: &mut Problems,
) -> Vec<TrafficLightRow> {
    let mut lights = BTreeMap::new();
    for node in root.descendants().filter(|n| n.has_tag_name("trafficLight")) {
        let Some(id) = node.attribute("id").and_then(|i| i.trim().parse::<i64>().ok()) else {
            problems.report("trafficLight ?", "has no integer id");
            continue;
        };
        match parse_light(node) {
            Ok(light) => {
                lights.insert(id, light);
            }
            Err(message) => problems.report(format!("trafficLight {id}"), message),
        }
    }
    if lights.is_empty() {
        return Vec::new();
    }
    let Some(dt_s) = dt_s else {
        problems.report("", "the root has no valid timeStepSize: traffic lights skipped");
        return Vec::new();
    };
    // Lanelet → the lights at its stop line.
    let mut at_lanelet: BTreeMap<i64, BTreeSet<i64>> = BTreeMap::new();
    for lanelet in root.descendants().filter(|n| n.has_tag_name("lanelet")) {
        let Some(id) = lanelet.attribute("id").and_then(|i| i.trim().parse::<i64>().ok()) else { continue };
        let refs = lanelet
            .children()
            .chain(child(lanelet, "stopLine").into_iter().flat_map(|s| s.children()))
            .filter(|c| c.has_tag_name("trafficLightRef"))
            .filter_map(reference);
        at_lanelet.entry(id).or_default().extend(refs);
    }
    // Incoming lanelet → its successors by direction.
    let mut directions: BTreeMap<i64, BTreeMap<&str, BTreeSet<i64>>> = BTreeMap::new();
    for incoming in root.descendants().filter(|n| n.has_tag_name("incoming")) {
        let mut sets: BTreeMap<&str, BTreeSet<i64>> = BTreeMap::new();
        for name in ["successorsRight", "successorsStraight", "successorsLeft"] {
            sets.insert(name, incoming.children().filter(|c| c.has_tag_name(name)).filter_map(reference).collect());
        }
        for lanelet in incoming.children().filter(|c| c.has_tag_name("incomingLanelet")).filter_map(reference) {
            directions.insert(lanelet, sets.clone());
        }
    }
    let successors: BTreeMap<i64, &[i64]> = lanes.iter().map(|l| (l.lane_id, l.successors.as_slice())).collect();
    let mut rows = Vec::new();
    for (&stop_lane, light_ids) in &at_lanelet {
        for light_id in light_ids {
            let Some(light) = lights.get(light_id) else {
                problems.report(
                    format!("lanelet {stop_lane}"),
                    format!("refers to traffic light {light_id}, which is not in the file"),
                );
                continue;
            };
            let next = successors.get(&stop_lane).copied().unwrap_or_default();
            let governed: BTreeSet<i64> = match directions.get(&stop_lane) {
                Some(sets) => covers(&light.direction)
                    .iter()
                    .flat_map(|name| sets.get(name).into_iter().flatten())
                    .copied()
                    .filter(|s| next.contains(s))
                    .collect(),
                None => next.iter().copied().collect(),
            };
            rows.extend(governed.into_iter().map(|lane_id| TrafficLightRow {
                map_id: map_id.to_string(),
                lane_id,
                light_id: *light_id,
                stop_lane_id: stop_lane,
                direction: light.direction.clone(),
                cycle_colors: light.colors.clone(),
                cycle_durations_steps: light.durations_steps.clone(),
                time_offset_steps: light.offset_steps,
                dt_s,
                active: light.active,
            }));
        }
    }
    rows
}
