//! The drivable-area map the scorer tests ego points against (NAVSIM's `PDMDrivableMap`).
//!
//! Queries go through three levels, each exact: a [`raster`] of fine cells over the window a
//! batch of proposals reaches (built by [`DrivableMap::index_window`], with each cell's
//! answers settled once where no polygon boundary matters there, `answers`; most points need
//! no polygon test at all), coarse grids of candidate polygons elsewhere, and the polygons' own
//! point-in-polygon tests.

mod answers;
pub mod raster;

use crate::geometry::{Aabb, Point, point_strictly_inside};
use answers::{CellAnswer, CellAnswers};
use raster::{Entry, Raster};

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
    /// nuPlan's `SemanticMapLayer` names of the layers scoring knows.
    const NAMED: [(&'static str, Layer); 7] = [
        ("LANE", Self::Lane),
        ("LANE_CONNECTOR", Self::LaneConnector),
        ("ROADBLOCK", Self::Roadblock),
        ("ROADBLOCK_CONNECTOR", Self::RoadblockConnector),
        ("INTERSECTION", Self::Intersection),
        ("DRIVABLE_AREA", Self::DrivableArea),
        ("CARPARK_AREA", Self::CarparkArea),
    ];

    pub fn parse(name: &str) -> Self {
        let name = name.to_ascii_uppercase();
        Self::NAMED.iter().find(|(n, _)| *n == name).map_or(Self::Other, |(_, layer)| *layer)
    }

    /// The nuPlan name (`WALKWAYS` for every other layer: one scoring never counts).
    pub fn name(self) -> &'static str {
        Self::NAMED.iter().find(|(_, layer)| *layer == self).map_or("WALKWAYS", |(n, _)| n)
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
    /// For rings with many vertices: the edges crossing each horizontal band of the ring's
    /// y-extent, so a point test looks only at the edges its ray can meet.
    bands: Option<EdgeBands>,
}

/// The edges per horizontal band, each as its two end points (a, b) = (ring[i − 1], ring[i]):
/// a point test reads its band's edges in sequence instead of gathering them from the ring.
#[derive(Debug, Clone, PartialEq)]
struct EdgeBands {
    min_y: f64,
    height: f64,
    edges: Vec<Vec<[Point; 2]>>,
}

/// Rings with more vertices than this get [`EdgeBands`].
const BANDED_RING: usize = 8;

impl MapPolygon {
    pub fn new(token: impl Into<String>, layer: Layer, ring: Vec<Point>) -> Self {
        let aabb = Aabb::of(&ring);
        let bands = (ring.len() > BANDED_RING).then(|| {
            let count = (ring.len() / 4).clamp(8, 256);
            let height = ((aabb.max[1] - aabb.min[1]) / count as f64).max(1e-9);
            let mut edges = vec![Vec::new(); count];
            let n = ring.len();
            for i in 0..n {
                let (a, b) = (ring[i], ring[(i + n - 1) % n]);
                let band = |y: f64| (((y - aabb.min[1]) / height).floor().max(0.0) as usize).min(count - 1);
                for e in &mut edges[band(a[1].min(b[1]))..=band(a[1].max(b[1]))] {
                    e.push([b, a]);
                }
            }
            EdgeBands { min_y: aabb.min[1], height, edges }
        });
        Self { token: token.into(), layer, ring, aabb, bands }
    }

    /// Strict interior, as `shapely.vectorized.contains`.
    #[inline]
    pub fn contains(&self, p: Point) -> bool {
        if !self.aabb.contains_point(p) {
            return false;
        }
        let Some(bands) = &self.bands else { return point_strictly_inside(p, &self.ring) };
        // Only edges whose y-range holds p.y can cross its ray or hold p on the boundary.
        let band = crate::geometry::clamped_cell((p[1] - bands.min_y) / bands.height, bands.edges.len() - 1);
        let mut inside = false;
        for &[a, b] in &bands.edges[band] {
            // As in `point_strictly_inside`: an edge whose y-range misses p.y can neither hold
            // p nor cross its ray (a band holds every edge that reaches into it).
            if (p[1] < a[1] && p[1] < b[1]) || (p[1] > a[1] && p[1] > b[1]) {
                continue;
            }
            match crate::geometry::ray_edge(p, a, b) {
                crate::geometry::RayEdge::Boundary => return false,
                crate::geometry::RayEdge::Crossing => inside = !inside,
                crate::geometry::RayEdge::Miss => {}
            }
        }
        inside
    }
}

/// A uniform grid of polygon indices by bounding box, for point queries.
#[derive(Debug, Clone, PartialEq)]
struct Grid {
    origin: Point,
    cell: f64,
    nx: usize,
    ny: usize,
    cells: Vec<Vec<u32>>,
}

impl Grid {
    fn new(polygons: &[MapPolygon], members: &[usize]) -> Self {
        let mut min = [f64::INFINITY; 2];
        let mut max = [f64::NEG_INFINITY; 2];
        for &i in members {
            let a = &polygons[i].aabb;
            min = [min[0].min(a.min[0]), min[1].min(a.min[1])];
            max = [max[0].max(a.max[0]), max[1].max(a.max[1])];
        }
        if members.is_empty() {
            return Self { origin: [0.0, 0.0], cell: 1.0, nx: 0, ny: 0, cells: Vec::new() };
        }
        let cell = 10.0f64.max(((max[0] - min[0]).max(max[1] - min[1])) / 256.0);
        let nx = (((max[0] - min[0]) / cell).floor() as usize + 1).max(1);
        let ny = (((max[1] - min[1]) / cell).floor() as usize + 1).max(1);
        let mut cells = vec![Vec::new(); nx * ny];
        for &i in members {
            let a = &polygons[i].aabb;
            let x0 = ((a.min[0] - min[0]) / cell).floor() as usize;
            let x1 = (((a.max[0] - min[0]) / cell).floor() as usize).min(nx - 1);
            let y0 = ((a.min[1] - min[1]) / cell).floor() as usize;
            let y1 = (((a.max[1] - min[1]) / cell).floor() as usize).min(ny - 1);
            for y in y0..=y1 {
                for x in x0..=x1 {
                    cells[y * nx + x].push(i as u32);
                }
            }
        }
        Self { origin: min, cell, nx, ny, cells }
    }

    #[inline]
    fn at(&self, p: Point) -> &[u32] {
        let (fx, fy) = ((p[0] - self.origin[0]) / self.cell, (p[1] - self.origin[1]) / self.cell);
        if !(fx >= 0.0 && fy >= 0.0) || fx as usize >= self.nx || fy as usize >= self.ny {
            return &[];
        }
        &self.cells[fy as usize * self.nx + fx as usize]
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
    lane_grid: Grid,
    route_grid: Grid,
    drivable_grid: Grid,
    intersection_grid: Grid,
    /// Small maps are scanned linearly; the grids pay off from a few dozen polygons on.
    use_grid: bool,
    all_lanes: Vec<u32>,
    /// Per polygon, the layers the scorer asks about that it belongs to ([`layer_bits`]).
    layers: Vec<u8>,
    /// One fine raster of every polygon of those layers over the window of
    /// [`DrivableMap::index_window`], when one was set, with its cells' settled answers. One
    /// raster rather than one per layer: an ego corner asks about lanes and the drivable area,
    /// and one cell answers both (the lookups were the scorer's cache misses).
    window: Option<Box<WindowIndex>>,
}

/// The raster of a window and what each of its cells answers without a polygon test.
#[derive(Debug, Clone, PartialEq)]
struct WindowIndex {
    raster: Raster,
    answers: CellAnswers,
}

/// A point's raster cell inside the window and the cell's settled answer
/// ([`DrivableMap::corner_cells`]).
#[derive(Debug, Clone, Copy)]
pub struct CornerCell {
    cell: usize,
    answer: CellAnswer,
}

/// The layers of [`DrivableMap`]'s queries, as bits of its per-polygon `layers`.
mod layer_bits {
    pub const LANE: u8 = 1;
    pub const ROUTE_LANE: u8 = 2;
    pub const DRIVABLE: u8 = 4;
    pub const INTERSECTION: u8 = 8;
}

/// Cell size of the rasters, metres: small enough that most ego corners fall in cells no lane
/// boundary crosses, large enough that a scene's window builds in about a millisecond.
pub const RASTER_CELL_M: f64 = 0.5;

/// The finer cells of large batches. Measured with callgrind on the AV2 bench scene at k = 8192:
/// halving the cells takes the exact polygon tests from 89 to about 40 per proposal (23,000
/// fewer instructions each, 10 % of scoring) while the raster costs 44 M instructions to build
/// instead of 12 M; the build pays off from about 1,400 proposals.
pub const FINE_RASTER_CELL_M: f64 = 0.25;

/// Batches of at least this many proposals get [`FINE_RASTER_CELL_M`].
pub const FINE_RASTER_FROM_PROPOSALS: usize = 2048;

/// The raster cell size for a batch of `proposals` (the answers are the same at any size; only
/// the cost differs).
pub fn raster_cell_m(proposals: usize) -> f64 {
    if proposals >= FINE_RASTER_FROM_PROPOSALS { FINE_RASTER_CELL_M } else { RASTER_CELL_M }
}

/// Maps with more polygons than this are queried through the grids.
const GRID_FROM_POLYGONS: usize = 32;

impl DrivableMap {
    pub fn new(polygons: Vec<MapPolygon>, route_lane_ids: &[String]) -> Self {
        let pick = |f: &dyn Fn(&MapPolygon) -> bool| {
            polygons.iter().enumerate().filter(|(_, p)| f(p)).map(|(i, _)| i).collect::<Vec<_>>()
        };
        let lanes = pick(&|p| p.layer.is_lane());
        let route_lanes = pick(&|p| p.layer.is_lane() && route_lane_ids.iter().any(|id| id == &p.token));
        let drivable = pick(&|p| p.layer.is_drivable_area());
        let intersections = pick(&|p| p.layer == Layer::Intersection);
        let (lane_grid, route_grid) = (Grid::new(&polygons, &lanes), Grid::new(&polygons, &route_lanes));
        let (drivable_grid, intersection_grid) =
            (Grid::new(&polygons, &drivable), Grid::new(&polygons, &intersections));
        let use_grid = polygons.len() > GRID_FROM_POLYGONS;
        let all_lanes = lanes.iter().map(|&i| i as u32).collect();
        let mut layers = vec![0u8; polygons.len()];
        for (members, bit) in [
            (&lanes, layer_bits::LANE),
            (&route_lanes, layer_bits::ROUTE_LANE),
            (&drivable, layer_bits::DRIVABLE),
            (&intersections, layer_bits::INTERSECTION),
        ] {
            for &i in members {
                layers[i] |= bit;
            }
        }
        Self {
            polygons,
            lanes,
            route_lanes,
            drivable,
            intersections,
            lane_grid,
            route_grid,
            drivable_grid,
            intersection_grid,
            use_grid,
            all_lanes,
            layers,
            window: None,
        }
    }

    /// Rasterises every layer the scorer asks about over `window` (the area the proposals of a
    /// batch can reach), so that queries inside it mostly need no polygon test. Answers are the
    /// same with or without it; points outside the window are asked of the polygons.
    pub fn index_window(&mut self, window: &Aabb, cell_m: f64) {
        let members: Vec<usize> = (0..self.polygons.len()).filter(|&i| self.layers[i] != 0).collect();
        let raster = Raster::new(&self.polygons, &members, window, cell_m);
        let answers = CellAnswers::new(&raster, &self.layers);
        self.window = Some(Box::new(WindowIndex { raster, answers }));
    }

    /// The raster cell's entries for `p`, when `p` is inside the window.
    #[inline]
    fn cell(&self, p: Point) -> Option<&[u32]> {
        self.window.as_ref().and_then(|w| w.raster.at(p))
    }

    /// The raster cell holding `p` and its settled answer, when `p` is inside the window.
    #[inline]
    fn answer(&self, p: Point) -> Option<(&WindowIndex, usize, CellAnswer)> {
        let window = self.window.as_deref()?;
        let cell = window.raster.cell_of(p)?;
        Some((window, cell, window.answers.get(cell)))
    }

    /// Whether a polygon of `layer` among a raster cell's entries holds `p`: an `Inside` entry
    /// does, a `Boundary` one when its polygon's exact test says so.
    #[inline]
    fn raster_contains(&self, entries: &[u32], layer: u8, p: Point) -> bool {
        entries.iter().any(|&e| match Entry::unpack(e) {
            Entry::Inside(i) => self.layers[i as usize] & layer != 0,
            Entry::Boundary(i) => self.layers[i as usize] & layer != 0 && self.polygons[i as usize].contains(p),
        })
    }

    /// The raster cells of the ego box's four corners and their settled answers (`None` for a
    /// corner outside the window), looked up once for all of a step's corner questions.
    #[inline]
    pub fn corner_cells(&self, corners: &[Point; 4]) -> [Option<CornerCell>; 4] {
        let mut cells = [None; 4];
        let Some(window) = self.window.as_deref() else { return cells };
        for (slot, &p) in cells.iter_mut().zip(corners) {
            if let Some(cell) = window.raster.cell_of(p) {
                *slot = Some(CornerCell { cell, answer: window.answers.get(cell) });
            }
        }
        cells
    }

    /// The ego box's corner questions in one step, where one settled cell answer holds for
    /// all four corners (their cells may differ, as inside one lane): how many lanes hold
    /// them (0, 1, or 2 for several, each then holding all four) and whether the drivable area
    /// does. `None` where a corner lies outside the window or in a cell a boundary crosses, or
    /// the corners' answers differ: the caller then asks corner by corner.
    pub fn shared_corner_answer(&self, corners: &[Point; 4]) -> Option<(u8, bool)> {
        Self::shared_answer_of(&self.corner_cells(corners))
    }

    /// [`Self::shared_corner_answer`] from the corners' [`Self::corner_cells`].
    #[inline]
    pub fn shared_answer_of(cells: &[Option<CornerCell>; 4]) -> Option<(u8, bool)> {
        let first = cells[0]?.answer;
        let part = first.corner_part()?;
        for cell in &cells[1..] {
            if (*cell)?.answer.corner_part() != Some(part) {
                return None;
            }
        }
        Some((first.lane_count(), first.drivable()))
    }

    /// [`Self::in_drivable_area`] for a corner whose cell [`Self::corner_cells`] looked up.
    /// The two stay separate on purpose: `in_drivable_area` written as a call of this one
    /// cost the streamed path 3.5 % more instructions (callgrind, 4,094 M → 4,239 M; the
    /// cause was not looked into).
    #[inline]
    pub fn in_drivable_area_at(&self, p: Point, cell: Option<CornerCell>) -> bool {
        match (cell, self.window.as_deref()) {
            (Some(CornerCell { cell, answer }), Some(window)) => answer
                .drivable_area()
                .unwrap_or_else(|| self.raster_contains(window.raster.entries(cell), layer_bits::DRIVABLE, p)),
            _ => self.in_drivable_area(p),
        }
    }

    /// An ego corner's two questions from one cell: calls `on_lane` as
    /// [`DrivableMap::for_each_lane_containing`] does and returns
    /// [`DrivableMap::in_drivable_area`]'s answer.
    #[inline]
    pub fn lanes_and_drivable_at(&self, p: Point, mut on_lane: impl FnMut(u32)) -> bool {
        let Some((window, cell, answer)) = self.answer(p) else {
            self.for_each_lane_containing(p, on_lane);
            return self.in_drivable_area(p);
        };
        if answer.corner_known() {
            window.answers.for_each_lane(answer, on_lane);
            return answer.drivable();
        }
        let entries = window.raster.entries(cell);
        let mut drivable = false;
        for &e in entries {
            let (i, inside) = match Entry::unpack(e) {
                Entry::Inside(i) => (i, true),
                Entry::Boundary(i) => (i, false),
            };
            let layers = self.layers[i as usize];
            let is_lane = layers & layer_bits::LANE != 0;
            let is_drivable = layers & layer_bits::DRIVABLE != 0;
            if !(is_lane || (is_drivable && !drivable)) {
                continue;
            }
            if inside || self.polygons[i as usize].contains(p) {
                if is_lane {
                    on_lane(i);
                }
                drivable |= is_drivable;
            }
        }
        drivable
    }

    /// Calls `f` with every lane polygon (index into `polygons`) whose strict interior holds
    /// `p`, each once, in increasing index order inside the raster and grid order outside it.
    #[inline]
    pub fn for_each_lane_containing(&self, p: Point, mut f: impl FnMut(u32)) {
        if let Some(entries) = self.cell(p) {
            for &e in entries {
                match Entry::unpack(e) {
                    Entry::Inside(i) if self.layers[i as usize] & layer_bits::LANE != 0 => f(i),
                    Entry::Boundary(i)
                        if self.layers[i as usize] & layer_bits::LANE != 0 && self.polygons[i as usize].contains(p) =>
                    {
                        f(i)
                    }
                    _ => {}
                }
            }
            return;
        }
        for &i in self.lanes_near(p) {
            if self.polygons[i as usize].contains(p) {
                f(i);
            }
        }
    }

    fn any_contains(&self, grid: &Grid, members: &[usize], p: Point) -> bool {
        if self.use_grid {
            grid.at(p).iter().any(|&i| self.polygons[i as usize].contains(p))
        } else {
            members.iter().any(|&i| self.polygons[i].contains(p))
        }
    }

    /// Lane polygons that may contain `p` (a superset; test with `contains`).
    #[inline]
    pub fn lanes_near(&self, p: Point) -> &[u32] {
        if self.use_grid { self.lane_grid.at(p) } else { &self.all_lanes }
    }

    #[inline]
    pub fn in_route_lane(&self, p: Point) -> bool {
        match self.answer(p) {
            Some((window, cell, answer)) => answer
                .route_lane()
                .unwrap_or_else(|| self.raster_contains(window.raster.entries(cell), layer_bits::ROUTE_LANE, p)),
            None => self.any_contains(&self.route_grid, &self.route_lanes, p),
        }
    }

    #[inline]
    pub fn in_drivable_area(&self, p: Point) -> bool {
        match self.answer(p) {
            Some((window, cell, answer)) => answer
                .drivable_area()
                .unwrap_or_else(|| self.raster_contains(window.raster.entries(cell), layer_bits::DRIVABLE, p)),
            None => self.any_contains(&self.drivable_grid, &self.drivable, p),
        }
    }

    #[inline]
    pub fn in_intersection(&self, p: Point) -> bool {
        match self.answer(p) {
            Some((window, cell, answer)) => answer
                .intersection()
                .unwrap_or_else(|| self.raster_contains(window.raster.entries(cell), layer_bits::INTERSECTION, p)),
            None => self.any_contains(&self.intersection_grid, &self.intersections, p),
        }
    }
}
