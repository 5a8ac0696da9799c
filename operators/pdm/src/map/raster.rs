//! A fine raster of one polygon set over the window a batch of proposals can reach, so that a
//! point query costs a cell lookup instead of point-in-polygon tests.
//!
//! Each cell lists the polygons that matter for a point inside it: those whose strict interior
//! holds the whole closed cell ([`Entry::Inside`]: a point there is inside, no test needed) and
//! those whose boundary may pass through it ([`Entry::Boundary`]: the exact test decides). A
//! polygon absent from a cell's list holds none of its points. The lists are exact, not
//! approximate: a cell is marked as crossed by an edge whenever the edge comes within
//! [`MARGIN_M`] of it, far above the rounding of the clipping arithmetic, and a run of cells no
//! edge touches is one connected region off the boundary, inside or outside as its first
//! cell's centre is (tested exactly). So every answer equals the polygon tests' answer.

use crate::cells::CellLists;
use crate::geometry::{Aabb, Point};
use crate::map::MapPolygon;

/// How far an edge may pass from a cell and still mark it as crossed, in metres.
const MARGIN_M: f64 = 1e-6;

/// Cells of a raster at most; a larger window gets coarser cells (and cell indices fit a u32).
const MAX_CELLS: usize = 1 << 20;

/// A polygon's relation to one cell.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Entry {
    /// The polygon's strict interior holds the whole cell.
    Inside(u32),
    /// The polygon's boundary may cross the cell: test the point.
    Boundary(u32),
}

impl Entry {
    fn pack(self) -> u32 {
        match self {
            Entry::Inside(p) => p << 1 | 1,
            Entry::Boundary(p) => p << 1,
        }
    }

    #[inline]
    pub fn unpack(packed: u32) -> Self {
        if packed & 1 == 1 { Entry::Inside(packed >> 1) } else { Entry::Boundary(packed >> 1) }
    }
}

/// The cell lists of one polygon set (packed [`Entry`]s, by polygon index).
#[derive(Debug, Clone, PartialEq)]
pub struct Raster {
    origin: Point,
    cell_m: f64,
    /// 1 / cell_m, for the lookups.
    cells_per_m: f64,
    nx: usize,
    ny: usize,
    /// (nx, ny) as floats, for the window test.
    extent: [f64; 2],
    entries: CellLists,
}

impl Raster {
    /// Rasterises `members` of `polygons` over `window` with cells of `cell_m` metres (coarser
    /// when the window would need more than [`MAX_CELLS`]).
    pub fn new(polygons: &[MapPolygon], members: &[usize], window: &Aabb, cell_m: f64) -> Self {
        let width = (window.max[0] - window.min[0]).max(0.0);
        let height = (window.max[1] - window.min[1]).max(0.0);
        // A thin window is held to MAX_CELLS cells along its length too.
        let cell_m = cell_m
            .max((width * height / MAX_CELLS as f64).sqrt() * 1.01)
            .max(width.max(height) / MAX_CELLS as f64 * 1.01)
            .max(1e-3);
        let nx = ((width / cell_m).floor() as usize + 1).max(1);
        let ny = ((height / cell_m).floor() as usize + 1).max(1);
        let extent = [nx as f64, ny as f64];
        let mut raster = Self {
            origin: window.min,
            cell_m,
            cells_per_m: 1.0 / cell_m,
            nx,
            ny,
            extent,
            entries: CellLists::default(),
        };
        let mut cell_entries: Vec<(u32, u32)> = Vec::new();
        let mut crossed: Vec<bool> = Vec::new();
        for &member in members {
            raster.rasterise(&polygons[member], member as u32, &mut crossed, &mut cell_entries);
        }
        raster.entries = CellLists::from_pairs(cell_entries, nx * ny);
        raster
    }

    /// The cell range `[first, last]` along one axis that `[lo, hi]` meets, clipped to the
    /// raster; `None` when it misses.
    fn span(&self, lo: f64, hi: f64, axis: usize) -> Option<(usize, usize)> {
        let cells = if axis == 0 { self.nx } else { self.ny };
        let first = ((lo - self.origin[axis]) / self.cell_m).floor();
        let last = ((hi - self.origin[axis]) / self.cell_m).floor();
        if !(last >= 0.0 && first < cells as f64) {
            return None;
        }
        Some((first.max(0.0) as usize, (last as usize).min(cells - 1)))
    }

    /// Adds one polygon's entries: marks the cells its edges cross, then classifies each run of
    /// unmarked cells of a row by one exact test of the run's first centre.
    fn rasterise(&self, polygon: &MapPolygon, index: u32, crossed: &mut Vec<bool>, out: &mut Vec<(u32, u32)>) {
        let aabb = polygon.aabb.expanded(MARGIN_M);
        let (Some((x0, x1)), Some((y0, y1))) =
            (self.span(aabb.min[0], aabb.max[0], 0), self.span(aabb.min[1], aabb.max[1], 1))
        else {
            return;
        };
        let w = x1 - x0 + 1;
        crossed.clear();
        crossed.resize(w * (y1 - y0 + 1), false);
        let ring = &polygon.ring;
        for i in 0..ring.len() {
            let (a, b) = (ring[i], ring[(i + 1) % ring.len()]);
            let Some((r0, r1)) = self.span(a[1].min(b[1]) - MARGIN_M, a[1].max(b[1]) + MARGIN_M, 1) else { continue };
            for row in r0.max(y0)..=r1.min(y1) {
                let row_lo = self.origin[1] + row as f64 * self.cell_m - MARGIN_M;
                let row_hi = self.origin[1] + (row + 1) as f64 * self.cell_m + MARGIN_M;
                let Some((lo, hi)) = x_range_within(a, b, row_lo, row_hi) else { continue };
                let Some((c0, c1)) = self.span(lo - MARGIN_M, hi + MARGIN_M, 0) else { continue };
                let row_cells = &mut crossed[(row - y0) * w..(row - y0 + 1) * w];
                for c in c0.max(x0)..=c1.min(x1) {
                    row_cells[c - x0] = true;
                }
            }
        }
        for row in y0..=y1 {
            let row_cells = &crossed[(row - y0) * w..(row - y0 + 1) * w];
            let mut run_inside = None;
            for (k, &is_crossed) in row_cells.iter().enumerate() {
                let cell = (row * self.nx + x0 + k) as u32;
                if is_crossed {
                    run_inside = None;
                    out.push((cell, Entry::Boundary(index).pack()));
                    continue;
                }
                let inside = *run_inside.get_or_insert_with(|| {
                    let centre = [
                        self.origin[0] + (x0 + k) as f64 * self.cell_m + self.cell_m / 2.0,
                        self.origin[1] + row as f64 * self.cell_m + self.cell_m / 2.0,
                    ];
                    polygon.contains(centre)
                });
                if inside {
                    out.push((cell, Entry::Inside(index).pack()));
                }
            }
        }
    }

    /// The cell holding `p`, or `None` when `p` is outside the window (or not finite): the
    /// caller then asks the polygons.
    ///
    /// The cell is found by a multiplication with the inverse cell size rather than a
    /// division: a point on a cell border may then land in the cell on either side of it, and
    /// both answer alike, as no polygon edge passes within [`MARGIN_M`] of a cell whose
    /// entries say it needs no test.
    #[inline]
    pub fn cell_of(&self, p: Point) -> Option<usize> {
        let fx = (p[0] - self.origin[0]) * self.cells_per_m;
        let fy = (p[1] - self.origin[1]) * self.cells_per_m;
        if !(fx >= 0.0 && fy >= 0.0 && fx < self.extent[0] && fy < self.extent[1]) {
            return None;
        }
        // SAFETY: both are in [0, extent) (so not NaN), and the extents are cell counts
        // below 2³²: their truncations are u32s.
        let (column, row) = unsafe { (fx.to_int_unchecked::<u32>() as usize, fy.to_int_unchecked::<u32>() as usize) };
        Some(row * self.nx + column)
    }

    /// The entries of the cell holding `p` ([`Raster::cell_of`]).
    #[inline]
    pub fn at(&self, p: Point) -> Option<&[u32]> {
        self.cell_of(p).map(|cell| self.entries(cell))
    }

    /// The entries of one cell (packed [`Entry`]s in increasing polygon order).
    #[inline]
    pub fn entries(&self, cell: usize) -> &[u32] {
        self.entries.get(cell)
    }

    /// Cells of the raster, numbered row by row from the window's lower-left corner.
    pub fn cell_count(&self) -> usize {
        self.nx * self.ny
    }
}

/// The x-range of segment a–b where its y lies in `[lo, hi]`, or `None` when it never does.
fn x_range_within(a: Point, b: Point, lo: f64, hi: f64) -> Option<(f64, f64)> {
    let dy = b[1] - a[1];
    let (t0, t1) = if dy == 0.0 {
        if a[1] < lo || a[1] > hi {
            return None;
        }
        (0.0, 1.0)
    } else {
        let (ta, tb) = ((lo - a[1]) / dy, (hi - a[1]) / dy);
        (ta.min(tb).max(0.0), ta.max(tb).min(1.0))
    };
    if t0 > t1 {
        return None;
    }
    let (xa, xb) = (a[0] + t0 * (b[0] - a[0]), a[0] + t1 * (b[0] - a[0]));
    Some((xa.min(xb), xa.max(xb)))
}
