//! The reference-case layout of `tests/pdm_cases/` (NAVSIM's own outputs on small scenes) as one
//! more reader of a [`Scene`], and the comparison of our outputs with the expected ones.

use serde_json::{Map, Value, json};

use crate::extended::{ExtendedInputs, PastPose, RedLights};
use crate::geometry::Point;
use crate::map::{Layer, MapPolygon};
use crate::observation::{AgentTrack, ObjectType};
use crate::scene::{Proposal, Scene, validate_proposal};
use crate::scorer::{BatchScores, ScorerConfig};
use crate::state::{NUM_STATES, STATE_SIZE, State, Vehicle, idx};
use crate::{PdmError, invalid};

/// A parsed reference case.
#[derive(Debug, Clone)]
pub struct Case {
    pub name: String,
    pub navsim_version: String,
    pub config: ScorerConfig,
    pub scene: Scene,
    pub proposal_names: Vec<String>,
    pub proposals: Vec<Proposal>,
    /// The whole document, for its expected outputs.
    pub document: Value,
}

fn field<'a>(v: &'a Value, key: &str, what: &str) -> Result<&'a Value, PdmError> {
    v.get(key).ok_or_else(|| invalid(format!("{what}: missing `{key}`")))
}

fn number(v: &Value, what: &str) -> Result<f64, PdmError> {
    v.as_f64().ok_or_else(|| invalid(format!("{what}: expected a number, found {v}")))
}

fn numbers(v: &Value, what: &str) -> Result<Vec<f64>, PdmError> {
    v.as_array().ok_or_else(|| invalid(format!("{what}: expected a list")))?.iter().map(|x| number(x, what)).collect()
}

fn points(v: &Value, what: &str) -> Result<Vec<Point>, PdmError> {
    v.as_array()
        .ok_or_else(|| invalid(format!("{what}: expected a list of points")))?
        .iter()
        .map(|p| {
            let c = numbers(p, what)?;
            (c.len() >= 2).then(|| [c[0], c[1]]).ok_or_else(|| invalid(format!("{what}: a point needs x and y")))
        })
        .collect()
}

/// The scorer configuration of a case: its `scorer_config` on top of its NAVSIM version's
/// defaults (v1.0 brings the multiplicative DDC and its window quirk).
pub fn config_for(version: &str, scorer_config: Option<&Value>) -> Result<ScorerConfig, PdmError> {
    let mut config = match version {
        "v1.0" => ScorerConfig::navsim_v1_0(),
        "v1.1" | "" => ScorerConfig::navsim_v1_1(),
        v2 if v2.starts_with("v2.") => ScorerConfig::navsim_v2_epdms(),
        other => {
            return Err(invalid(format!("navsim_version `{other}` is not supported; use v1.0, v1.1 or v2.x")));
        }
    };
    if let Some(Value::Object(map)) = scorer_config {
        let get = |k: &str| map.get(k).and_then(Value::as_f64);
        macro_rules! set {
            ($($name:ident),*) => { $( if let Some(v) = get(stringify!($name)) { config.$name = v; } )* };
        }
        set!(
            progress_weight,
            ttc_weight,
            comfortable_weight,
            driving_direction_weight,
            driving_direction_horizon,
            driving_direction_compliance_threshold,
            driving_direction_violation_threshold,
            stopped_speed_threshold,
            progress_distance_threshold,
            lane_keeping_weight,
            history_comfort_weight,
            two_frame_extended_comfort_weight,
            lane_keeping_deviation_limit,
            lane_keeping_horizon_window,
            future_collision_horizon_window
        );
    }
    Ok(config)
}

/// A past pose `{t, x, y, heading, vx, ax}` of the v2 layout.
fn past_pose(v: &Value, what: &str) -> Result<PastPose, PdmError> {
    let get = |key: &str| number(field(v, key, what)?, what);
    Ok(PastPose {
        t_s: get("t")?,
        x: get("x")?,
        y: get("y")?,
        heading: get("heading")?,
        vx: get("vx")?,
        ax: get("ax")?,
    })
}

/// The v2 layout's ego past, red lights and previous frame (`tests/pdm_cases/README.md`); empty
/// for v1 cases. The previous frame must plan the same proposals: that is what EC compares.
fn extended_inputs(inputs: &Value, proposals: &[Proposal]) -> Result<ExtendedInputs, PdmError> {
    let list = |key: &str| inputs.get(key).and_then(Value::as_array).cloned().unwrap_or_default();
    let ego_past = list("ego_past_2hz")
        .iter()
        .enumerate()
        .map(|(i, p)| past_pose(p, &format!("ego_past_2hz[{i}]")))
        .collect::<Result<_, _>>()?;
    let mut connectors = Vec::new();
    for (i, c) in list("route_lane_connectors").iter().enumerate() {
        let what = format!("route_lane_connectors[{i}]");
        let id = field(c, "id", &what)?.as_str().ok_or_else(|| invalid(format!("{what}: `id` must be a string")))?;
        connectors.push((id.to_string(), points(field(c, "polygon", &what)?, &what)?));
    }
    let mut red_at_step = Vec::new();
    for (t, step) in list("traffic_lights_10hz").iter().enumerate() {
        let ids =
            step.as_array().ok_or_else(|| invalid(format!("traffic_lights_10hz[{t}]: expected a list of ids")))?;
        let mut red = Vec::new();
        for id in ids {
            let id = id.as_str().unwrap_or_default();
            let index = connectors.iter().position(|(c, _)| c == id).ok_or_else(|| {
                invalid(format!("traffic_lights_10hz[{t}]: `{id}` is not one of route_lane_connectors"))
            })?;
            red.push(index);
        }
        red_at_step.push(red);
    }
    let previous_ego = inputs.get("previous_frame_ego").map(|p| past_pose(p, "previous_frame_ego")).transpose()?;
    if let Some(previous) = inputs.get("previous_frame_proposals_local_xyh") {
        let same = previous.as_array().is_some_and(|plans| {
            plans.len() == proposals.len()
                && plans.iter().zip(proposals).all(|(plan, ours)| {
                    plan.as_array().is_some_and(|poses| {
                        poses.len() == ours.len()
                            && poses.iter().zip(ours).all(|(pose, p)| {
                                numbers(pose, "pose")
                                    .is_ok_and(|c| c.len() == 3 && c[0] == p[0] && c[1] == p[1] && c[2] == p[2])
                            })
                    })
                })
        });
        if !same {
            return Err(invalid(
                "previous_frame_proposals_local_xyh differ from proposals_local_xyh: EC compares each plan with \
                 the same plan made 0.5 s earlier",
            ));
        }
    }
    Ok(ExtendedInputs { ego_past, red_lights: RedLights { connectors, red_at_step }, previous_ego })
}

pub fn ego_state(v: &Value) -> Result<(State, i64), PdmError> {
    let mut s = [0.0; STATE_SIZE];
    let names = [
        (idx::X, "x"),
        (idx::Y, "y"),
        (idx::HEADING, "heading"),
        (idx::VX, "vx"),
        (idx::VY, "vy"),
        (idx::AX, "ax"),
        (idx::AY, "ay"),
        (idx::STEERING_ANGLE, "steering_angle"),
        (idx::STEERING_RATE, "steering_rate"),
        (idx::ANGULAR_VELOCITY, "angular_velocity"),
        (idx::ANGULAR_ACCELERATION, "angular_acceleration"),
    ];
    for (i, name) in names {
        s[i] = v.get(name).map(|x| number(x, "ego_initial_state")).transpose()?.unwrap_or(0.0);
    }
    let time_us = v.get("time_us").and_then(Value::as_i64).unwrap_or(0);
    Ok((s, time_us))
}

/// Parses a case document (its `inputs` alone define the scene).
pub fn parse(document: Value) -> Result<Case, PdmError> {
    let inputs = field(&document, "inputs", "case")?;
    let version = document.get("navsim_version").and_then(Value::as_str).unwrap_or("v1.1").to_string();
    let config = config_for(&version, document.get("scorer_config"))?;
    let (ego, ego_time_us) = ego_state(field(inputs, "ego_initial_state", "inputs")?)?;
    let mut map_polygons = Vec::new();
    for (i, p) in field(inputs, "map_polygons", "inputs")?
        .as_array()
        .ok_or_else(|| invalid("map_polygons: expected a list"))?
        .iter()
        .enumerate()
    {
        let what = format!("map_polygons[{i}]");
        let token = p.get("token").and_then(Value::as_str).unwrap_or("").to_string();
        let layer = Layer::parse(p.get("type").and_then(Value::as_str).unwrap_or(""));
        map_polygons.push(MapPolygon::new(token, layer, points(field(p, "polygon", &what)?, &what)?));
    }
    let route_lane_ids = field(inputs, "route_lane_ids", "inputs")?
        .as_array()
        .ok_or_else(|| invalid("route_lane_ids: expected a list"))?
        .iter()
        .map(|t| t.as_str().map(str::to_string).ok_or_else(|| invalid("route_lane_ids: expected strings")))
        .collect::<Result<_, _>>()?;
    let centerline_xyh = field(inputs, "centerline_xyh", "inputs")?
        .as_array()
        .ok_or_else(|| invalid("centerline_xyh: expected a list"))?
        .iter()
        .map(|p| {
            let c = numbers(p, "centerline_xyh")?;
            (c.len() == 3)
                .then(|| [c[0], c[1], c[2]])
                .ok_or_else(|| invalid("centerline_xyh: points are [x, y, heading]"))
        })
        .collect::<Result<_, _>>()?;
    let speed_limit_mps = inputs.get("speed_limit_mps").and_then(Value::as_f64);
    let mut agents = Vec::new();
    for (i, a) in inputs.get("agents_2hz").and_then(Value::as_array).cloned().unwrap_or_default().iter().enumerate() {
        let what = format!("agents_2hz[{i}]");
        let type_name = a.get("type").and_then(Value::as_str).unwrap_or("");
        let object_type =
            ObjectType::parse(type_name).ok_or_else(|| invalid(format!("{what}: unknown type `{type_name}`")))?;
        let states = field(a, "states", &what)?
            .as_array()
            .ok_or_else(|| invalid(format!("{what}: states must be a list")))?
            .iter()
            .map(|s| {
                let c = numbers(s, &what)?;
                (c.len() == 6)
                    .then(|| [c[0], c[1], c[2], c[3], c[4], c[5]])
                    .ok_or_else(|| invalid(format!("{what}: a state is [t, x, y, heading, vx, vy]")))
            })
            .collect::<Result<_, _>>()?;
        agents.push(AgentTrack {
            token: a.get("token").and_then(Value::as_str).unwrap_or("").to_string(),
            object_type,
            length: number(field(a, "length", &what)?, &what)?,
            width: number(field(a, "width", &what)?, &what)?,
            height: a.get("height").and_then(Value::as_f64).unwrap_or(1.5),
            states,
        });
    }
    let mut proposals = Vec::new();
    for (i, p) in
        inputs.get("proposals_local_xyh").and_then(Value::as_array).cloned().unwrap_or_default().iter().enumerate()
    {
        let poses: Vec<[f64; 3]> = p
            .as_array()
            .ok_or_else(|| invalid(format!("proposal {i}: expected a list of poses")))?
            .iter()
            .map(|q| {
                let c = numbers(q, "proposal pose")?;
                (c.len() == 3)
                    .then(|| [c[0], c[1], c[2]])
                    .ok_or_else(|| invalid(format!("proposal {i}: poses are [x, y, heading]")))
            })
            .collect::<Result<_, _>>()?;
        validate_proposal(i, &poses)?;
        proposals.push(std::array::from_fn(|t| poses[t]));
    }
    let proposal_names = inputs
        .get("proposal_names")
        .and_then(Value::as_array)
        .map(|names| names.iter().map(|n| n.as_str().unwrap_or("").to_string()).collect())
        .unwrap_or_else(|| (0..proposals.len()).map(|i| format!("proposal_{i}")).collect());
    let vehicle = Vehicle::PACIFICA;
    let extended = extended_inputs(inputs, &proposals)?;
    let scene = Scene {
        ego,
        ego_time_us,
        map_polygons,
        route_lane_ids,
        centerline_xyh,
        speed_limit_mps,
        agents,
        vehicle,
        extended,
    };
    scene.validate()?;
    Ok(Case {
        name: document.get("name").and_then(Value::as_str).unwrap_or("case").to_string(),
        navsim_version: version,
        config,
        scene,
        proposal_names,
        proposals,
        document,
    })
}

/// A scene as a case document with its `inputs` only (NAVSIM v1.1, no outputs): the reverse of
/// [`parse`], so that a scene of ours — a logged scene, a generated candidate — can be given to
/// NAVSIM's own code (`tests/pdm_speed/navsim_timing.py`). `reference` is the PDM-Closed row
/// every batch starts with (`pdm_closed.interpolated_states_41`, as in the bench scenes), so
/// NAVSIM scores the same batch without running PDM-Closed. Numbers are written in their
/// shortest round-trip form: parsing the document gives the scene back bit for bit.
pub fn scene_document(name: &str, scene: &Scene, reference: &[State; NUM_STATES]) -> Value {
    let ego = &scene.ego;
    let polygons: Vec<Value> = scene
        .map_polygons
        .iter()
        .map(|p| json!({"token": p.token, "type": p.layer.name(), "polygon": p.ring}))
        .collect();
    let agents: Vec<Value> = scene
        .agents
        .iter()
        .map(|a| {
            json!({"token": a.token, "type": a.object_type.name(), "length": a.length, "width": a.width,
                   "height": a.height, "states": a.states})
        })
        .collect();
    json!({
        "name": name,
        "navsim_version": "v1.1",
        "inputs": {
            "ego_initial_state": {
                "x": ego[idx::X], "y": ego[idx::Y], "heading": ego[idx::HEADING],
                "vx": ego[idx::VX], "vy": ego[idx::VY], "ax": ego[idx::AX], "ay": ego[idx::AY],
                "steering_angle": ego[idx::STEERING_ANGLE], "steering_rate": ego[idx::STEERING_RATE],
                "angular_velocity": ego[idx::ANGULAR_VELOCITY],
                "angular_acceleration": ego[idx::ANGULAR_ACCELERATION], "time_us": scene.ego_time_us,
            },
            "map_polygons": polygons,
            "route_lane_ids": scene.route_lane_ids,
            "centerline_xyh": scene.centerline_xyh,
            "speed_limit_mps": scene.speed_limit_mps,
            "agents_2hz": agents,
        },
        "pdm_closed": {"interpolated_states_41": states_json(std::slice::from_ref(reference))[0]},
    })
}

/// [`scene_document`] in NAVSIM v2's layout (`navsim_version` v2.2): with the scene's ego past,
/// previous frame and red lights, for `tests/pdm_cases/navsim_v2_cases.py` to score with navsim
/// v2's own code. `reference` is PDM-Closed's row under v2.
pub fn scene_document_v2(name: &str, scene: &Scene, reference: &[State; NUM_STATES]) -> Value {
    let mut document = scene_document(name, scene, reference);
    document["navsim_version"] = json!("v2.2");
    let pose = |p: &PastPose| json!({"t": p.t_s, "x": p.x, "y": p.y, "heading": p.heading, "vx": p.vx, "ax": p.ax});
    let extended = &scene.extended;
    let inputs = &mut document["inputs"];
    inputs["ego_past_2hz"] = Value::Array(extended.ego_past.iter().map(pose).collect());
    if let Some(previous) = &extended.previous_ego {
        inputs["previous_frame_ego"] = pose(previous);
    }
    let lights = &extended.red_lights;
    inputs["route_lane_connectors"] =
        Value::Array(lights.connectors.iter().map(|(id, ring)| json!({"id": id, "polygon": ring})).collect());
    inputs["traffic_lights_10hz"] = Value::Array(
        (0..NUM_STATES)
            .map(|t| {
                let red = lights.red_at_step.get(t).map(Vec::as_slice).unwrap_or_default();
                json!(red.iter().map(|&i| &lights.connectors[i].0).collect::<Vec<_>>())
            })
            .collect(),
    );
    document
}

pub fn read(path: &std::path::Path) -> Result<Case, PdmError> {
    let text = std::fs::read(path).map_err(|source| PdmError::Io { path: path.display().to_string(), source })?;
    let document: Value =
        serde_json::from_slice(&text).map_err(|source| PdmError::Json { path: path.display().to_string(), source })?;
    parse(document)
}

fn optional_index(i: Option<usize>) -> Value {
    i.map_or(Value::Null, |v| json!(v))
}

fn mask(m: &[bool; NUM_STATES]) -> Value {
    Value::Array(m.iter().map(|b| json!(*b as u8)).collect())
}

/// A several-lanes mask as [`mask`] writes it, an open step (left by streamed scoring) as null.
fn multiple_lanes_mask(m: &crate::scorer::MultipleLanes) -> Value {
    Value::Array((0..NUM_STATES).map(|t| m.at(t).map_or(Value::Null, |b| json!(b as u8))).collect())
}

/// The metrics of a batch under the keys of the case layout.
pub fn metrics_json(scores: &BatchScores) -> Value {
    let p = &scores.proposals;
    let mut m = Map::new();
    let list = |f: &dyn Fn(usize) -> Value| Value::Array((0..p.len()).map(f).collect());
    m.insert("no_at_fault_collisions".into(), list(&|i| json!(p[i].no_at_fault_collisions)));
    m.insert("drivable_area_compliance".into(), list(&|i| json!(p[i].drivable_area_compliance)));
    m.insert("driving_direction_compliance".into(), list(&|i| json!(scores.driving_direction_compliance[i])));
    m.insert("ego_progress".into(), list(&|i| json!(scores.ego_progress[i])));
    m.insert("progress_raw_m".into(), list(&|i| json!(p[i].progress_raw_m)));
    m.insert("time_to_collision_within_bound".into(), list(&|i| json!(p[i].time_to_collision_within_bound)));
    m.insert("comfort".into(), list(&|i| json!(p[i].comfort)));
    m.insert("traffic_light_compliance".into(), list(&|i| json!(p[i].traffic_light_compliance)));
    m.insert("lane_keeping".into(), list(&|i| json!(p[i].lane_keeping)));
    m.insert("history_comfort".into(), list(&|i| json!(p[i].history_comfort)));
    m.insert("multiplicative_product".into(), list(&|i| json!(scores.multiplicative_product[i])));
    m.insert("score".into(), list(&|i| json!(scores.score[i])));
    m.insert("collision_time_idx".into(), list(&|i| optional_index(p[i].collision_time_idx)));
    m.insert("ttc_time_idx".into(), list(&|i| optional_index(p[i].ttc_time_idx)));
    m.insert("ego_area_multiple_lanes".into(), list(&|i| multiple_lanes_mask(&p[i].ego_area_multiple_lanes)));
    m.insert("ego_area_non_drivable".into(), list(&|i| mask(&p[i].ego_area_non_drivable)));
    m.insert("ego_area_oncoming".into(), list(&|i| mask(&p[i].ego_area_oncoming)));
    Value::Object(m)
}

pub fn states_json(states: &[[State; NUM_STATES]]) -> Value {
    json!(states.iter().map(|s| s.to_vec()).collect::<Vec<_>>())
}

/// Keys whose values are discrete: they must match exactly.
pub const DISCRETE_KEYS: [&str; 15] = [
    "traffic_light_compliance",
    "lane_keeping",
    "history_comfort",
    "two_frame_extended_comfort",
    "no_at_fault_collisions",
    "drivable_area_compliance",
    "driving_direction_compliance",
    "time_to_collision_within_bound",
    "comfort",
    "multiplicative_product",
    "collision_time_idx",
    "ttc_time_idx",
    "ego_area_multiple_lanes",
    "ego_area_non_drivable",
    "ego_area_oncoming",
];

/// The largest difference between two JSON values of the same shape, or `None` when their
/// shapes differ (lengths, null vs number).
pub fn max_difference(expected: &Value, actual: &Value) -> Option<f64> {
    match (expected, actual) {
        (Value::Null, Value::Null) => Some(0.0),
        (Value::Number(a), Value::Number(b)) => Some((a.as_f64()? - b.as_f64()?).abs()),
        (Value::Bool(a), Value::Bool(b)) => Some(if a == b { 0.0 } else { 1.0 }),
        (Value::Array(a), Value::Array(b)) if a.len() == b.len() => {
            a.iter().zip(b).try_fold(0.0f64, |m, (x, y)| Some(m.max(max_difference(x, y)?)))
        }
        (Value::Object(a), Value::Object(b)) => {
            a.iter().try_fold(0.0f64, |m, (k, x)| Some(m.max(max_difference(x, b.get(k)?)?)))
        }
        _ => None,
    }
}

/// One compared key.
#[derive(Debug, Clone, PartialEq)]
pub struct Difference {
    pub key: String,
    /// `None` when the shapes differ.
    pub max_abs: Option<f64>,
    pub tolerance: f64,
}

impl Difference {
    pub fn ok(&self) -> bool {
        self.max_abs.is_some_and(|d| d <= self.tolerance)
    }
}

/// Compares our metrics with a case's expected ones (`prefix` names the block).
pub fn compare_metrics(prefix: &str, expected: &Value, actual: &Value, tolerance: f64) -> Vec<Difference> {
    let Some(expected) = expected.as_object() else { return Vec::new() };
    expected
        .iter()
        .map(|(key, value)| {
            let tol = if DISCRETE_KEYS.contains(&key.as_str()) { 0.0 } else { tolerance };
            // A key we do not compute fails the comparison rather than passing unseen.
            let max_abs = actual.get(key).and_then(|ours| max_difference(value, ours));
            Difference { key: format!("{prefix}.{key}"), max_abs, tolerance: tol }
        })
        .collect()
}
