//! The drivable-area map the scorer tests ego points against (NAVSIM's `PDMDrivableMap`).

use crate::geometry::{Aabb, Point, point_strictly_inside};

/// nuPlan semantic map layers that take part in scoring.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Layer {
    Lane,
    LaneConnector,
    Roadblock,
    RoadblockConnector,
    Intersection,
    DrivableArea,
    CarparkArea,
    /// Any other layer (crosswalks, walkways, …): kept but never counted.
    Other,
}

impl Layer {
    pub fn parse(name: &str) -> Self {
        match name.to_ascii_uppercase().as_str() {
            "LANE" => Self::Lane,
            "LANE_CONNECTOR" => Self::LaneConnector,
            "ROADBLOCK" => Self::Roadblock,
            "ROADBLOCK_CONNECTOR" => Self::RoadblockConnector,
            "INTERSECTION" => Self::Intersection,
            "DRIVABLE_AREA" => Self::DrivableArea,
            "CARPARK_AREA" => Self::CarparkArea,
            _ => Self::Other,
        }
    }

    /// Layers whose union is the drivable area for DAC.
    pub fn is_drivable_area(self) -> bool {
        matches!(self, Self::Roadblock | Self::Intersection | Self::DrivableArea | Self::CarparkArea)
    }

    pub fn is_lane(self) -> bool {
        matches!(self, Self::Lane | Self::LaneConnector)
    }
}

#[derive(Debug, Clone, PartialEq)]
pub struct MapPolygon {
    pub token: String,
    pub layer: Layer,
    /// Exterior ring without a repeated first point.
    pub ring: Vec<Point>,
    pub aabb: Aabb,
}

impl MapPolygon {
    pub fn new(token: impl Into<String>, layer: Layer, ring: Vec<Point>) -> Self {
        let aabb = Aabb::of(&ring);
        Self { token: token.into(), layer, ring, aabb }
    }

    /// Strict interior, as `shapely.vectorized.contains`.
    #[inline]
    pub fn contains(&self, p: Point) -> bool {
        self.aabb.contains_point(p) && point_strictly_inside(p, &self.ring)
    }
}

/// The map polygons with the index sets the ego-area rules use.
#[derive(Debug, Clone, PartialEq)]
pub struct DrivableMap {
    pub polygons: Vec<MapPolygon>,
    /// LANE and LANE_CONNECTOR polygons.
    pub lanes: Vec<usize>,
    /// Lanes whose token is on the route (for the oncoming-traffic area).
    pub route_lanes: Vec<usize>,
    /// ROADBLOCK, INTERSECTION, DRIVABLE_AREA and CARPARK_AREA polygons.
    pub drivable: Vec<usize>,
    pub intersections: Vec<usize>,
}

impl DrivableMap {
    pub fn new(polygons: Vec<MapPolygon>, route_lane_ids: &[String]) -> Self {
        let pick = |f: &dyn Fn(&MapPolygon) -> bool| {
            polygons.iter().enumerate().filter(|(_, p)| f(p)).map(|(i, _)| i).collect::<Vec<_>>()
        };
        let lanes = pick(&|p| p.layer.is_lane());
        let route_lanes = pick(&|p| p.layer.is_lane() && route_lane_ids.iter().any(|id| id == &p.token));
        let drivable = pick(&|p| p.layer.is_drivable_area());
        let intersections = pick(&|p| p.layer == Layer::Intersection);
        Self { polygons, lanes, route_lanes, drivable, intersections }
    }

    pub fn in_intersection(&self, p: Point) -> bool {
        self.intersections.iter().any(|&i| self.polygons[i].contains(p))
    }
}
