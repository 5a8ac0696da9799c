//! The scorer's spatial indexes and shortcuts give the answers of the exact tests they stand in
//! for: the map's rasters those of the polygons' point-in-polygon tests (on vertices, edges,
//! cell borders and a hair beside them too), a banded ring's test the whole ring's, an ego box's
//! shared corner answer each corner's, the occupancy grid every overlapping box once, the
//! separating-axis pre-test the edge test's answer for boxes apart, overlapping and touching.

use pdm::geometry::{Aabb, Point, convex_intersects, convex_quads_intersect, point_strictly_inside};
use pdm::map::{DrivableMap, FINE_RASTER_CELL_M, Layer, MapPolygon, RASTER_CELL_M};
use pdm::observation::{OccupancyMap, OccupiedBox, box_corners};
use proptest::prelude::*;

/// A star-shaped ring around `centre`: `radii` at evenly spaced angles (concave when they vary).
fn star(centre: Point, radii: &[f64], turn: f64) -> Vec<Point> {
    let n = radii.len();
    radii
        .iter()
        .enumerate()
        .map(|(i, r)| {
            let a = turn + i as f64 * std::f64::consts::TAU / n as f64;
            [centre[0] + r * a.cos(), centre[1] + r * a.sin()]
        })
        .collect()
}

fn polygons() -> impl Strategy<Value = Vec<(usize, Point, Vec<f64>, f64)>> {
    let layer = 0usize..4;
    let centre = (-30.0..30.0f64, -30.0..30.0f64).prop_map(|(x, y)| [x, y]);
    let radii = prop::collection::vec(0.5..25.0f64, 3..40);
    prop::collection::vec((layer, centre, radii, 0.0..6.3f64), 1..24)
}

const LAYERS: [Layer; 4] = [Layer::Lane, Layer::LaneConnector, Layer::Roadblock, Layer::Intersection];

fn map_of(specs: &[(usize, Point, Vec<f64>, f64)]) -> DrivableMap {
    let polygons: Vec<MapPolygon> = specs
        .iter()
        .enumerate()
        .map(|(i, (layer, centre, radii, turn))| {
            MapPolygon::new(format!("p{i}"), LAYERS[*layer], star(*centre, radii, *turn))
        })
        .collect();
    let route: Vec<String> = (0..specs.len()).filter(|i| i % 2 == 0).map(|i| format!("p{i}")).collect();
    DrivableMap::new(polygons, &route)
}

/// Points where a wrong index would show: every vertex, every edge's midpoint and a hair off
/// it on both sides, cell borders of the raster, and a spread of ordinary points.
fn probes(map: &DrivableMap, window: &Aabb, cell_m: f64) -> Vec<Point> {
    let mut points = Vec::new();
    for polygon in &map.polygons {
        let ring = &polygon.ring;
        for i in 0..ring.len() {
            let (a, b) = (ring[i], ring[(i + 1) % ring.len()]);
            let mid = [(a[0] + b[0]) / 2.0, (a[1] + b[1]) / 2.0];
            let (nx, ny) = (b[1] - a[1], a[0] - b[0]);
            let norm = nx.hypot(ny).max(1e-300);
            points.push(a);
            points.push(mid);
            for off in [1e-9, 1e-7, 1e-3] {
                points.push([mid[0] + off * nx / norm, mid[1] + off * ny / norm]);
                points.push([mid[0] - off * nx / norm, mid[1] - off * ny / norm]);
            }
        }
    }
    let steps = 97;
    for i in 0..=steps {
        for j in 0..=steps {
            let x = window.min[0] + (window.max[0] - window.min[0]) * i as f64 / steps as f64;
            let y = window.min[1] + (window.max[1] - window.min[1]) * j as f64 / steps as f64;
            points.push([x, y]);
            // On a cell border of the raster.
            points.push([window.min[0] + (i as f64) * cell_m, y]);
        }
    }
    points.push([f64::NAN, 0.0]);
    points
}

/// The map without and with a raster over a window of part of it (points beyond the window
/// take the polygons' path), and the window.
fn plain_and_indexed(
    specs: &[(usize, Point, Vec<f64>, f64)],
    corner: Point,
    size: f64,
    cell_m: f64,
) -> (DrivableMap, DrivableMap, Aabb) {
    let mut indexed = map_of(specs);
    let window = Aabb { min: corner, max: [corner[0] + size, corner[1] + size * 0.7] };
    indexed.index_window(&window, cell_m);
    (map_of(specs), indexed, window)
}

fn lanes_of(map: &DrivableMap, p: Point) -> Vec<u32> {
    let mut lanes = Vec::new();
    map.for_each_lane_containing(p, |l| lanes.push(l));
    lanes.sort_unstable();
    lanes
}

fn brute_lanes(map: &DrivableMap, p: Point) -> Vec<u32> {
    map.lanes.iter().filter(|&&i| map.polygons[i].contains(p)).map(|&i| i as u32).collect()
}

/// The shared answer is there to be used: a box well inside two overlapping lanes gets it
/// (the lanes holding it, drivable or not), one across an edge or outside the window does not.
#[test]
fn a_box_inside_the_lanes_shares_one_answer() {
    let square = |x0: f64, y0: f64, x1: f64, y1: f64| vec![[x0, y0], [x1, y0], [x1, y1], [x0, y1]];
    let polygons = vec![
        MapPolygon::new("a", Layer::Lane, square(0.0, 0.0, 40.0, 10.0)),
        MapPolygon::new("b", Layer::Lane, square(0.0, 0.0, 40.0, 10.0)),
        MapPolygon::new("c", Layer::Lane, square(0.0, 10.0, 40.0, 20.0)),
        MapPolygon::new("d", Layer::Roadblock, square(-1.0, -1.0, 30.0, 21.0)),
    ];
    let mut map = DrivableMap::new(polygons, &[]);
    map.index_window(&Aabb { min: [0.0, 0.0], max: [40.0, 20.0] }, FINE_RASTER_CELL_M);
    let boxed = |x: f64, y: f64| [[x + 2.0, y + 1.0], [x - 2.0, y + 1.0], [x - 2.0, y - 1.0], [x + 2.0, y - 1.0]];
    assert_eq!(map.shared_corner_answer(&boxed(20.0, 5.0)), Some((2, true)));
    assert_eq!(map.shared_corner_answer(&boxed(20.0, 15.0)), Some((1, true)));
    assert_eq!(map.shared_corner_answer(&boxed(35.0, 15.0)), Some((1, false)), "beyond the roadblock");
    assert_eq!(map.shared_corner_answer(&boxed(20.0, 10.0)), None, "across the edge between the lanes");
    assert_eq!(map.shared_corner_answer(&boxed(30.0, 5.0)), None, "across the roadblock's edge");
    assert_eq!(map.shared_corner_answer(&boxed(60.0, 5.0)), None, "outside the window");
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]

    #[test]
    fn the_rasters_answer_as_the_polygons_do(
        specs in polygons(),
        wx in -40.0..0.0f64,
        wy in -40.0..0.0f64,
        size in 5.0..80.0f64,
        cell_m in prop::sample::select(vec![RASTER_CELL_M, FINE_RASTER_CELL_M]),
    ) {
        let (plain, indexed, window) = plain_and_indexed(&specs, [wx, wy], size, cell_m);
        let any = |members: &[usize], p: Point| members.iter().any(|&i| plain.polygons[i].contains(p));
        for p in probes(&plain, &window.expanded(5.0), cell_m) {
            prop_assert_eq!(indexed.in_drivable_area(p), any(&plain.drivable, p), "drivable at {:?}", p);
            prop_assert_eq!(indexed.in_route_lane(p), any(&plain.route_lanes, p), "route at {:?}", p);
            prop_assert_eq!(indexed.in_intersection(p), any(&plain.intersections, p), "intersection at {:?}", p);
            prop_assert_eq!(lanes_of(&indexed, p), brute_lanes(&plain, p), "lanes at {:?}", p);
            // The ego corner's combined query: the same lanes, in the same order, and the same
            // drivable-area answer, with and without the raster.
            for map in [&indexed, &plain] {
                let (mut each, mut combined) = (Vec::new(), Vec::new());
                map.for_each_lane_containing(p, |l| each.push(l));
                let drivable = map.lanes_and_drivable_at(p, |l| combined.push(l));
                prop_assert_eq!(&combined, &each, "combined lanes at {:?}", p);
                prop_assert_eq!(drivable, any(&plain.drivable, p), "combined drivable at {:?}", p);
            }
            prop_assert_eq!(lanes_of(&plain, p), brute_lanes(&plain, p), "lanes (grid) at {:?}", p);
        }
    }

    /// Where one settled answer holds for four corners (small boxes dropped all over the
    /// window, so that some straddle boundaries and cell borders), every lane holds all four
    /// and the drivable area holds them or none, as the polygons say.
    #[test]
    fn a_shared_corner_answer_is_each_corners_answer(
        specs in polygons(),
        wx in -40.0..0.0f64,
        wy in -40.0..0.0f64,
        size in 5.0..80.0f64,
        half in 0.05..3.0f64,
        cell_m in prop::sample::select(vec![RASTER_CELL_M, FINE_RASTER_CELL_M]),
    ) {
        let (plain, indexed, window) = plain_and_indexed(&specs, [wx, wy], size, cell_m);
        let any = |members: &[usize], p: Point| members.iter().any(|&i| plain.polygons[i].contains(p));
        for centre in probes(&plain, &window.expanded(5.0), cell_m) {
            let corners: [Point; 4] = [[1.0, 1.0], [-1.0, 1.0], [-1.0, -1.0], [1.0, -1.0]]
                .map(|[sx, sy]| [centre[0] + sx * half * 2.0, centre[1] + sy * half]);
            prop_assert_eq!(plain.shared_corner_answer(&corners), None, "no raster, no shared answer");
            // Each corner's drivable answer from the cell looked up for all four, shared or not.
            for map in [&indexed, &plain] {
                for (c, cell) in corners.iter().zip(map.corner_cells(&corners)) {
                    prop_assert_eq!(map.in_drivable_area_at(*c, cell), any(&plain.drivable, *c), "drivable at {:?}", c);
                }
            }
            let Some((lanes, drivable)) = indexed.shared_corner_answer(&corners) else { continue };
            let first = brute_lanes(&plain, corners[0]);
            for c in &corners {
                prop_assert_eq!(&brute_lanes(&plain, *c), &first, "lanes at {:?}", c);
                prop_assert_eq!(any(&plain.drivable, *c), drivable, "drivable at {:?}", c);
            }
            prop_assert_eq!(lanes, first.len().min(2) as u8, "lane count at {:?}", centre);
        }
    }

    /// A polygon's containment test, banded by y for rings of more than a few vertices, is
    /// the plain crossing test over the whole ring, on its vertices, edges and beside them.
    #[test]
    fn a_banded_ring_answers_as_the_whole_ring(specs in polygons()) {
        let map = map_of(&specs);
        let window = Aabb::union_of(map.polygons.iter().map(|p| &p.aabb));
        for p in probes(&map, &window, RASTER_CELL_M) {
            for polygon in &map.polygons {
                prop_assert_eq!(polygon.contains(p), point_strictly_inside(p, &polygon.ring), "{:?} at {:?}", polygon.token, p);
            }
        }
    }

    #[test]
    fn the_occupancy_grid_reports_every_overlapping_box_once(
        boxes in prop::collection::vec((-200.0..200.0f64, -60.0..60.0f64, 0.0..6.3f64, 0.3..25.0f64, 0.3..4.0f64), 0..90),
        queries in prop::collection::vec((-220.0..220.0f64, -80.0..80.0f64, 0.1..30.0f64, 0.1..30.0f64), 1..40),
    ) {
        let occupied: Vec<OccupiedBox> = boxes
            .iter()
            .enumerate()
            .map(|(i, (x, y, h, l, w))| OccupiedBox::new(i as u32, box_corners(*x, *y, *h, *l, *w)))
            .collect();
        let map = OccupancyMap::new(occupied.clone());
        for (x, y, w, h) in queries {
            let query = Aabb { min: [x, y], max: [x + w, y + h] };
            let mut found: Vec<u32> = Vec::new();
            map.for_each_candidate(&query, |b| found.push(b.object));
            found.sort_unstable();
            let expected: Vec<u32> = occupied.iter().filter(|b| b.aabb.overlaps(&query)).map(|b| b.object).collect();
            prop_assert_eq!(found, expected);
        }
    }

    #[test]
    fn the_separating_axis_pre_test_answers_as_the_edge_test(
        a in (-50.0..50.0f64, -50.0..50.0f64, -3.2..3.2f64, 0.0..12.0f64, 0.0..4.0f64),
        b in (-50.0..50.0f64, -50.0..50.0f64, -3.2..3.2f64, 0.0..12.0f64, 0.0..4.0f64),
        along in -1.5..1.5f64,
    ) {
        let quad = |(x, y, h, l, w): (f64, f64, f64, f64, f64)| box_corners(x, y, h, l, w);
        let (qa, qb) = (quad(a), quad(b));
        prop_assert_eq!(convex_quads_intersect(&qa, &qb), convex_intersects(&qa, &qb));
        // With B's half of the test made ahead, as an occupied box holds it.
        prop_assert_eq!(OccupiedBox::new(0, qb).meets(&qa), convex_intersects(&qa, &qb));
        // B moved next to A: side by side at A's width (touching up to rounding), a hair
        // apart, a hair overlapping, and sliding along A's side.
        let (x, y, h, l, w) = a;
        for gap in [0.0, 1e-9, -1e-9, 1e-5, -1e-5] {
            let offset = w + gap;
            let beside = box_corners(x - h.sin() * offset + h.cos() * along * l, y + h.cos() * offset + h.sin() * along * l, h, l, w);
            prop_assert_eq!(convex_quads_intersect(&qa, &beside), convex_intersects(&qa, &beside), "gap {}", gap);
            prop_assert_eq!(OccupiedBox::new(0, beside).meets(&qa), convex_intersects(&qa, &beside), "gap {}", gap);
            prop_assert_eq!(OccupiedBox::new(0, qa).meets(&beside), convex_intersects(&beside, &qa), "gap {}", gap);
        }
    }
}
