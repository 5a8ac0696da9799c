//! A PDM scoring scene from the canonical tables: a logged scene at one step, seen from one of
//! its vehicles, on its map.
//!
//! NAVSIM's metric cache takes the ego from the log, the 2 Hz boxes of every other object over
//! the next 5 s, the drivable-area and lane polygons around the ego, the lanes of the route and
//! its centerline. From our tables:
//!
//! * the ego's rear axle is its box centre moved back by the Pacifica's rear-axle-to-centre
//!   distance (1.461 m); velocity and acceleration are turned into the body frame;
//! * objects are sampled every 0.5 s from the step (the nearest logged step within 50 ms);
//! * drivable areas become `DRIVABLE_AREA` polygons, lanes `LANE` (or `LANE_CONNECTOR` inside
//!   intersections) polygons from their two boundaries;
//! * the route starts on the vehicle lane nearest the rear axle whose direction is within 45° of
//!   the ego heading, follows the successor nearest the ego's logged future (the straightest one
//!   where the log ends) for at least 120 m, and includes the same-direction neighbours of every
//!   route lane (NAVSIM's route holds every lane of the on-route roadblocks);
//! * the centerline is the route chain's centerlines, resampled every 0.5 m.

use std::collections::{BTreeSet, HashMap};

use pdm::extended::{ExtendedInputs, PastPose, RedLights};
use pdm::map::{Layer, MapPolygon};
use pdm::observation::{AgentTrack, ObjectType};
use pdm::scene::Scene;
use pdm::state::{State, Vehicle, idx};
use schemas::{CandidateRow, DrivableAreaRow, LaneRow, Point2, SceneRow, TrafficLightRow};

use crate::geom::{cumulative_length, point_at, wrap_angle};
use crate::lane_index::LaneIndex;
use crate::regions::is_vehicle_lane;

/// Radius around the ego within which map polygons and objects are kept, metres (NAVSIM's
/// metric cache uses 100 m; objects that far cannot reach a 4 s ego trajectory).
pub const KEEP_RADIUS_M: f64 = 120.0;
/// Route length to follow, metres.
pub const ROUTE_LENGTH_M: f64 = 120.0;

/// The map layers of one map, with a lane index.
pub struct MapContext<'a> {
    pub lanes: &'a [LaneRow],
    pub drivable_areas: &'a [DrivableAreaRow],
    pub index: LaneIndex,
    by_id: HashMap<i64, usize>,
    /// Intersection lane → the lights governing its entry (empty: no signal states).
    lights: HashMap<i64, Vec<&'a TrafficLightRow>>,
}

impl<'a> MapContext<'a> {
    pub fn new(lanes: &'a [LaneRow], drivable_areas: &'a [DrivableAreaRow]) -> Self {
        let index = LaneIndex::build(lanes, is_vehicle_lane);
        let by_id = lanes.iter().enumerate().map(|(i, l)| (l.lane_id, i)).collect();
        Self { lanes, drivable_areas, index, by_id, lights: HashMap::new() }
    }

    /// The map's traffic lights (`traffic_lights` rows of this map), for NAVSIM v2's red lights.
    pub fn with_traffic_lights(mut self, lights: &'a [TrafficLightRow]) -> Self {
        for light in lights {
            self.lights.entry(light.lane_id).or_default().push(light);
        }
        self
    }

    /// Whether the entry of intersection lane `lane_id` is red at `time_s`: when any light
    /// governing it is (a left-turn arrow and a round light both stop a left turn at red).
    fn is_red(&self, lane_id: i64, time_s: f64) -> bool {
        self.lights.get(&lane_id).is_some_and(|lights| lights.iter().any(|l| l.is_red_at(time_s)))
    }

    fn lane(&self, id: i64) -> Option<&'a LaneRow> {
        self.by_id.get(&id).map(|&i| &self.lanes[i])
    }
}

/// A candidate's tracks as a logged scene: step k at k·dt, the ego at track 0.
pub fn candidate_scene(candidate: &CandidateRow) -> SceneRow {
    SceneRow {
        scene_id: candidate.scenario_id.clone(),
        map_id: candidate.map_id.clone(),
        source: "candidate".into(),
        source_file: String::new(),
        dt_s: candidate.dt_s,
        num_steps: candidate.num_steps,
        start_time_s: 0.0,
        step_time_s: (0..candidate.num_steps).map(|k| k as f64 * candidate.dt_s).collect(),
        ego_index: 0,
        tracks: candidate.tracks.clone(),
    }
}

fn object_type(name: &str) -> ObjectType {
    ObjectType::parse(name).unwrap_or(ObjectType::GenericObject)
}

/// The step whose time is nearest `t` (seconds since step 0), if within 50 ms.
fn step_at(scene: &SceneRow, t: f64) -> Option<usize> {
    let k = scene.step_time_s.partition_point(|&s| s < t);
    [k.checked_sub(1), Some(k)]
        .into_iter()
        .flatten()
        .filter(|&k| k < scene.step_time_s.len())
        .min_by(|&a, &b| (scene.step_time_s[a] - t).abs().total_cmp(&(scene.step_time_s[b] - t).abs()))
        .filter(|&k| (scene.step_time_s[k] - t).abs() <= 0.05)
}

fn lane_polygon(lane: &LaneRow) -> Vec<Point2> {
    lane.left_boundary.iter().chain(lane.right_boundary.iter().rev()).copied().collect()
}

fn near(ring: &[Point2], centre: Point2, radius: f64) -> bool {
    ring.iter().any(|p| (p[0] - centre[0]).abs() <= radius && (p[1] - centre[1]).abs() <= radius)
}

/// The ego's rear-axle state at `step`: the box centre moved back along the heading, velocity
/// and acceleration (a central difference of velocities) in the body frame.
fn ego_state_at(scene: &SceneRow, track: &schemas::TrackRow, step: usize, vehicle: &Vehicle) -> State {
    let heading = track.heading[step];
    let (sin, cos) = heading.sin_cos();
    let r = vehicle.rear_axle_to_center();
    let body = |vx: f64, vy: f64| [vx * cos + vy * sin, -vx * sin + vy * cos];
    let velocity = body(track.vx[step], track.vy[step]);
    let acceleration = match (step.checked_sub(1), step + 1 < track.valid.len()) {
        (Some(p), true) if track.valid[p] && track.valid[step + 1] => {
            let dt = scene.step_time_s[step + 1] - scene.step_time_s[p];
            body((track.vx[step + 1] - track.vx[p]) / dt, (track.vy[step + 1] - track.vy[p]) / dt)
        }
        _ => [0.0, 0.0],
    };
    let mut state: State = [0.0; pdm::state::STATE_SIZE];
    state[idx::X] = track.x[step] - r * cos;
    state[idx::Y] = track.y[step] - r * sin;
    state[idx::HEADING] = heading;
    state[idx::VX] = velocity[0];
    state[idx::VY] = velocity[1];
    state[idx::AX] = acceleration[0];
    state[idx::AY] = acceleration[1];
    state
}

/// Seconds of recorded ego past NAVSIM v2's metric cache keeps (4 frames at 2 Hz).
const EGO_PAST_S: f64 = 1.5;

/// The ego's logged past at 2 Hz up to now (NAVSIM's `past_human_trajectory`, for v2's history
/// comfort) and its pose 0.5 s ago (where the previous frame's plans start, for EC); empty when
/// the log does not reach that far back (a generated candidate starts at its first frame).
fn ego_past(scene: &SceneRow, track: &schemas::TrackRow, step: usize, vehicle: &Vehicle) -> ExtendedInputs {
    let t0 = scene.step_time_s[step];
    let pose_at = |t_s: f64| -> Option<PastPose> {
        let k = step_at(scene, t0 + t_s).filter(|k| track.valid[*k])?;
        let s = ego_state_at(scene, track, k, vehicle);
        Some(PastPose { t_s, x: s[idx::X], y: s[idx::Y], heading: s[idx::HEADING], vx: s[idx::VX], ax: s[idx::AX] })
    };
    let frames = (EGO_PAST_S / 0.5).round() as usize;
    let past: Option<Vec<PastPose>> = (0..=frames).map(|j| pose_at(0.5 * j as f64 - EGO_PAST_S)).collect();
    ExtendedInputs { ego_past: past.unwrap_or_default(), red_lights: Default::default(), previous_ego: pose_at(-0.5) }
}

/// The red lights of a logged scene over the 4 s horizon: every on-route intersection lane with
/// a light, red at step k when its light is red at the log's time `t0 + 0.1 k` (NAVSIM's
/// `traffic_light_data` per step on the route's lane connectors). A generated candidate has no
/// signal phase of its own: no red light.
fn red_lights(scene: &SceneRow, step: usize, map: &MapContext, route: &BTreeSet<i64>) -> RedLights {
    if scene.source == "candidate" || map.lights.is_empty() {
        return RedLights::default();
    }
    let t0 = scene.step_time_s[step];
    let mut lights = RedLights::default();
    for &lane_id in route.iter().filter(|id| map.lights.contains_key(id)) {
        let Some(lane) = map.lane(lane_id).filter(|l| l.is_intersection) else { continue };
        let index = lights.connectors.len();
        lights.connectors.push((format!("lane_{lane_id}"), lane_polygon(lane)));
        lights.red_at_step.resize(pdm::state::NUM_STATES, Vec::new());
        for (k, red) in lights.red_at_step.iter_mut().enumerate() {
            if map.is_red(lane_id, t0 + k as f64 * pdm::state::DT) {
                red.push(index);
            }
        }
    }
    lights
}

/// The scene with an intersection area for v2's DDC, LK and TTC: each intersection lane's
/// polygon also as an `INTERSECTION` polygon. Argoverse 2 and the other formats mark
/// intersection lanes, not junction polygons; a point is in this area exactly when it is in the
/// union of those lanes. v1 scoring keeps the scene as NAVSIM v1 caches it.
pub fn with_intersection_areas(mut scene: Scene) -> Scene {
    let areas: Vec<MapPolygon> = scene
        .map_polygons
        .iter()
        .filter(|p| p.layer == Layer::LaneConnector)
        .map(|p| MapPolygon::new(format!("intersection_{}", p.token), Layer::Intersection, p.ring.clone()))
        .collect();
    scene.map_polygons.extend(areas);
    scene
}

/// Builds the scoring scene of `scene` at `step`, with track `ego` as the ego.
pub fn scene_at(scene: &SceneRow, ego: usize, step: usize, map: &MapContext) -> Result<Scene, String> {
    let track = scene.tracks.get(ego).ok_or_else(|| format!("{}: no track {ego}", scene.scene_id))?;
    if !track.valid.get(step).copied().unwrap_or(false) {
        return Err(format!("{}: track {} is not observed at step {step}", scene.scene_id, track.track_id));
    }
    let vehicle = Vehicle::PACIFICA;
    let ego_state = ego_state_at(scene, track, step, &vehicle);
    let rear_axle = [ego_state[idx::X], ego_state[idx::Y]];
    let heading = ego_state[idx::HEADING];

    // Objects at 2 Hz over the next 5 s.
    let t0 = scene.step_time_s[step];
    let centre = [track.x[step], track.y[step]];
    let samples: Vec<(f64, usize)> =
        (0..=10).filter_map(|j| step_at(scene, t0 + 0.5 * j as f64).map(|k| (0.5 * j as f64, k))).collect();
    let mut agents = Vec::new();
    for (i, other) in scene.tracks.iter().enumerate() {
        if i == ego {
            continue;
        }
        let states: Vec<[f64; 6]> = samples
            .iter()
            .filter(|(_, k)| other.valid[*k])
            .map(|(t, k)| [*t, other.x[*k], other.y[*k], other.heading[*k], other.vx[*k], other.vy[*k]])
            .collect();
        if states.is_empty() || !states.iter().any(|s| (s[1] - centre[0]).hypot(s[2] - centre[1]) <= KEEP_RADIUS_M) {
            continue;
        }
        // The recording vehicle is an ordinary vehicle when another one is the ego.
        let kind = if other.object_type == "EGO" { ObjectType::Vehicle } else { object_type(&other.object_type) };
        agents.push(AgentTrack {
            token: other.track_id.clone(),
            object_type: kind,
            length: other.length_m,
            width: other.width_m,
            height: other.height_m,
            states,
        });
    }

    // Map polygons around the ego.
    let mut map_polygons = Vec::new();
    for area in map.drivable_areas.iter().filter(|a| near(&a.polygon, centre, KEEP_RADIUS_M * 2.0)) {
        map_polygons.push(MapPolygon::new(format!("area_{}", area.area_id), Layer::DrivableArea, area.polygon.clone()));
    }
    for lane in map.lanes.iter().filter(|l| is_vehicle_lane(l) && near(&lane_polygon(l), centre, KEEP_RADIUS_M)) {
        let layer = if lane.is_intersection { Layer::LaneConnector } else { Layer::Lane };
        map_polygons.push(MapPolygon::new(format!("lane_{}", lane.lane_id), layer, lane_polygon(lane)));
    }

    // Route: the start lane, then successors along the logged future.
    let start = map
        .index
        .within(rear_axle, 5.0)
        .into_iter()
        .find(|n| wrap_angle(n.segment.heading() - heading).abs() < std::f64::consts::FRAC_PI_4)
        .ok_or_else(|| {
            format!("{}: no vehicle lane within 5 m of the ego heading its way at step {step}", scene.scene_id)
        })?;
    let future: Vec<Point2> =
        (step..track.valid.len()).filter(|k| track.valid[*k]).map(|k| [track.x[k], track.y[k]]).collect();
    let mut chain = vec![map.lanes[start.segment.tag.lane].lane_id];
    let mut length = map.lanes[start.segment.tag.lane].length_m;
    while length < ROUTE_LENGTH_M && chain.len() < 64 {
        let current = map.lane(*chain.last().expect("non-empty")).expect("indexed lane");
        let end_heading =
            crate::geom::overall_heading(&current.centerline[current.centerline.len().saturating_sub(2)..])
                .unwrap_or(heading);
        let next = current
            .successors
            .iter()
            .filter_map(|id| map.lane(*id))
            .filter(|l| !chain.contains(&l.lane_id))
            .min_by(|a, b| {
                let score = |l: &LaneRow| {
                    let nearest_future = future
                        .iter()
                        .map(|p| {
                            l.centerline.iter().map(|c| (c[0] - p[0]).hypot(c[1] - p[1])).fold(f64::INFINITY, f64::min)
                        })
                        .fold(f64::INFINITY, f64::min);
                    let turn =
                        crate::geom::overall_heading(&l.centerline).map_or(0.0, |h| wrap_angle(h - end_heading).abs());
                    if future.len() > 5 { nearest_future } else { turn }
                };
                score(a).total_cmp(&score(b))
            });
        let Some(next) = next else { break };
        length += next.length_m;
        chain.push(next.lane_id);
    }
    let mut route: BTreeSet<i64> = chain.iter().copied().collect();
    let mut frontier: Vec<i64> = chain.clone();
    while let Some(id) = frontier.pop() {
        let Some(lane) = map.lane(id) else { continue };
        for (neighbor, same) in [
            (lane.left_neighbor_id, lane.left_neighbor_same_direction),
            (lane.right_neighbor_id, lane.right_neighbor_same_direction),
        ] {
            if let (Some(n), Some(true)) = (neighbor, same)
                && route.insert(n)
            {
                frontier.push(n);
            }
        }
    }
    let route_lane_ids = route.iter().map(|id| format!("lane_{id}")).collect();
    let red_lights = red_lights(scene, step, map, &route);
    let mut points: Vec<Point2> = Vec::new();
    for id in &chain {
        let lane = map.lane(*id).expect("route lane");
        for p in &lane.centerline {
            if points.last().is_none_or(|q| (q[0] - p[0]).hypot(q[1] - p[1]) > 1e-6) {
                points.push(*p);
            }
        }
    }
    let cumulative = cumulative_length(&points);
    let total = *cumulative.last().unwrap_or(&0.0);
    let count = (total / 0.5).floor() as usize + 1;
    let centerline_xyh: Vec<[f64; 3]> = (0..count)
        .map(|i| {
            let (p, h) = point_at(&points, &cumulative, i as f64 * 0.5);
            [p[0], p[1], h]
        })
        .collect();
    let speed_limit_mps = map.lanes[start.segment.tag.lane].speed_limit_mps;
    let scoring = Scene {
        ego: ego_state,
        ego_time_us: 0,
        map_polygons,
        route_lane_ids,
        centerline_xyh,
        speed_limit_mps,
        agents,
        vehicle,
        extended: ExtendedInputs { red_lights, ..ego_past(scene, track, step, &vehicle) },
    };
    scoring.validate().map_err(|e| format!("{} seen from `{}` at step {step}: {e}", scene.scene_id, track.track_id))?;
    Ok(scoring)
}
