//! Adapters from real driving-data formats into the canonical tables, one module per format.
//!
//! Every parser takes the file's bytes (so fuzzers and tests need no files), never panics, and
//! splits its findings in two: what parsed becomes rows, each record it had to refuse becomes an
//! [`ErrorRow`] naming the file, the record and the reason. Only a file that cannot be read at all
//! (not JSON, unknown XML root, …) is refused whole, and that too is one `errors` row.
//!
//! [`ingest_dir`] discovers the files of a data folder and runs the right adapter on each.

pub mod av2_forecasting;
pub mod av2_log;
pub mod av2_map;
pub mod commonroad;
pub mod commonroad_signals;
pub mod discover;
pub mod lane_graph;
pub mod lanelet2;
pub mod object_types;
pub mod tracks;

use schemas::{CrosswalkRow, DrivableAreaRow, ErrorRow, LaneRow, MapRow, SceneRow, TrafficLightRow};

pub use discover::{IngestOptions, LogFormat, ingest_dir};

/// The stage name ingest errors carry.
pub const STAGE: &str = "ingest";

/// Coordinates beyond this magnitude (metres) are treated as corrupt: no real map frame in
/// our sources comes near it, and squaring them would lose all precision.
pub const MAX_COORDINATE_M: f64 = 1.0e7;

/// Collects the per-record problems of one source file.
#[derive(Debug)]
pub struct Problems {
    pub source_file: String,
    pub errors: Vec<ErrorRow>,
}

impl Problems {
    pub fn new(source_file: impl Into<String>) -> Self {
        Self { source_file: source_file.into(), errors: Vec::new() }
    }

    pub fn report(&mut self, record_key: impl Into<String>, message: impl Into<String>) {
        self.errors.push(ErrorRow::new(STAGE, self.source_file.clone(), record_key, message));
    }

    /// The error row for a file refused as a whole.
    pub fn file_error(source_file: &str, message: impl Into<String>) -> ErrorRow {
        ErrorRow::new(STAGE, source_file, "", message)
    }
}

/// Checks that a coordinate is finite and of sane magnitude.
pub fn valid_coordinate(v: f64) -> bool {
    v.is_finite() && v.abs() <= MAX_COORDINATE_M
}

/// The drivable area of a format without a drivable-area layer (CommonRoad, Lanelet2): one
/// polygon per vehicle lanelet (left bound, then the right bound reversed), whose union is the
/// drivable area.
pub fn lanelet_drivable_areas(lanes: &[LaneRow]) -> Vec<DrivableAreaRow> {
    lanes
        .iter()
        .filter(|l| l.lane_type != "PEDESTRIAN")
        .map(|l| DrivableAreaRow {
            map_id: l.map_id.clone(),
            area_id: l.lane_id,
            kind: "lanelet".into(),
            polygon: l.left_boundary.iter().chain(l.right_boundary.iter().rev()).copied().collect(),
        })
        .collect()
}

/// One map and its layers.
#[derive(Debug, Clone, Default)]
pub struct MapData {
    pub map: Option<MapRow>,
    pub lanes: Vec<LaneRow>,
    pub drivable_areas: Vec<DrivableAreaRow>,
    pub crosswalks: Vec<CrosswalkRow>,
    /// Signal programs, where the format records them (CommonRoad).
    pub traffic_lights: Vec<TrafficLightRow>,
}

/// Everything an ingest run produced, in deterministic order.
#[derive(Debug, Clone, Default)]
pub struct Ingested {
    pub maps: Vec<MapRow>,
    pub lanes: Vec<LaneRow>,
    pub drivable_areas: Vec<DrivableAreaRow>,
    pub crosswalks: Vec<CrosswalkRow>,
    pub traffic_lights: Vec<TrafficLightRow>,
    pub scenes: Vec<SceneRow>,
    pub errors: Vec<ErrorRow>,
}

impl Ingested {
    pub fn add_map(&mut self, data: MapData) {
        if let Some(map) = data.map {
            self.maps.push(map);
        }
        self.lanes.extend(data.lanes);
        self.drivable_areas.extend(data.drivable_areas);
        self.crosswalks.extend(data.crosswalks);
        self.traffic_lights.extend(data.traffic_lights);
    }

    /// Sorts every table by its key so that the output does not depend on the order files were
    /// read in.
    pub fn sort(&mut self) {
        self.maps.sort_by(|a, b| a.map_id.cmp(&b.map_id));
        self.lanes.sort_by(|a, b| (&a.map_id, a.lane_id).cmp(&(&b.map_id, b.lane_id)));
        self.drivable_areas.sort_by(|a, b| (&a.map_id, a.area_id).cmp(&(&b.map_id, b.area_id)));
        self.crosswalks.sort_by(|a, b| (&a.map_id, a.crosswalk_id).cmp(&(&b.map_id, b.crosswalk_id)));
        self.lanes.dedup_by(|a, b| a.map_id == b.map_id && a.lane_id == b.lane_id);
        self.drivable_areas.dedup_by(|a, b| a.map_id == b.map_id && a.area_id == b.area_id);
        self.crosswalks.dedup_by(|a, b| a.map_id == b.map_id && a.crosswalk_id == b.crosswalk_id);
        let light_key = |l: &TrafficLightRow| (l.map_id.clone(), l.lane_id, l.light_id, l.stop_lane_id);
        self.traffic_lights.sort_by_key(light_key);
        self.traffic_lights.dedup_by(|a, b| light_key(a) == light_key(b));
        self.scenes.sort_by(|a, b| a.scene_id.cmp(&b.scene_id));
        self.errors.sort();
    }

    pub fn lanes_of<'a>(&'a self, map_id: &'a str) -> impl Iterator<Item = &'a LaneRow> + 'a {
        self.lanes.iter().filter(move |l| l.map_id == map_id)
    }
}
