//! Source object categories mapped onto nuPlan's tracked-object types, which the PDM scorer
//! distinguishes (agents give NC = 0 on an at-fault hit, static objects 0.5).

pub const VEHICLE: &str = "VEHICLE";
pub const PEDESTRIAN: &str = "PEDESTRIAN";
pub const BICYCLE: &str = "BICYCLE";
pub const EGO: &str = "EGO";
pub const TRAFFIC_CONE: &str = "TRAFFIC_CONE";
pub const BARRIER: &str = "BARRIER";
pub const CZONE_SIGN: &str = "CZONE_SIGN";
pub const GENERIC_OBJECT: &str = "GENERIC_OBJECT";

/// Types nuPlan counts as agents (`AGENT_TYPES`): they move and can be at fault.
pub fn is_agent(object_type: &str) -> bool {
    matches!(object_type, VEHICLE | PEDESTRIAN | BICYCLE | EGO)
}

/// Argoverse 2 sensor-dataset cuboid categories. Motorcycles drive in lanes at vehicle speeds,
/// so they are vehicles here; riders and small wheeled devices are bicycles.
pub fn from_av2_category(category: &str) -> &'static str {
    match category {
        "REGULAR_VEHICLE" | "LARGE_VEHICLE" | "BUS" | "BOX_TRUCK" | "TRUCK" | "TRUCK_CAB" | "VEHICULAR_TRAILER"
        | "SCHOOL_BUS" | "ARTICULATED_BUS" | "MOTORCYCLE" | "RAILED_VEHICLE" => VEHICLE,
        "PEDESTRIAN" | "STROLLER" | "WHEELCHAIR" | "OFFICIAL_SIGNALER" => PEDESTRIAN,
        "BICYCLE" | "BICYCLIST" | "MOTORCYCLIST" | "WHEELED_RIDER" | "WHEELED_DEVICE" => BICYCLE,
        "CONSTRUCTION_CONE" => TRAFFIC_CONE,
        "CONSTRUCTION_BARREL" | "BOLLARD" => BARRIER,
        "SIGN"
        | "STOP_SIGN"
        | "MESSAGE_BOARD_TRAILER"
        | "MOBILE_PEDESTRIAN_CROSSING_SIGN"
        | "TRAFFIC_LIGHT_TRAILER" => CZONE_SIGN,
        "EGO_VEHICLE" => EGO,
        _ => GENERIC_OBJECT,
    }
}

/// Argoverse 2 motion-forecasting object types.
pub fn from_av2_forecasting(object_type: &str) -> &'static str {
    match object_type {
        "vehicle" | "bus" | "motorcyclist" => VEHICLE,
        "pedestrian" => PEDESTRIAN,
        "cyclist" | "riderless_bicycle" => BICYCLE,
        "construction" => BARRIER,
        _ => GENERIC_OBJECT,
    }
}

/// CommonRoad obstacle types.
pub fn from_commonroad(kind: &str) -> &'static str {
    match kind {
        "car" | "truck" | "bus" | "priorityVehicle" | "parkedVehicle" | "motorcycle" | "taxi" | "train" => VEHICLE,
        "bicycle" => BICYCLE,
        "pedestrian" => PEDESTRIAN,
        "constructionZone" | "roadBoundary" | "pillar" | "median_strip" => BARRIER,
        _ => GENERIC_OBJECT,
    }
}

/// A box size (length, width, height) for sources that give none (AV2 forecasting scenarios),
/// typical of the type.
pub fn default_size(object_type: &str) -> (f64, f64, f64) {
    match object_type {
        VEHICLE | EGO => (4.7, 2.0, 1.6),
        PEDESTRIAN => (0.6, 0.6, 1.7),
        BICYCLE => (1.8, 0.7, 1.5),
        _ => (1.0, 1.0, 1.0),
    }
}
