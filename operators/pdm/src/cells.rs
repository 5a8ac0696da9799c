//! Lists of items per grid cell in compressed rows: the storage of the map rasters and of the
//! occupancy grids, one allocation per list set instead of one per cell.

/// Items per cell: cell `i` holds `items[offsets[i]..offsets[i + 1]]`, in increasing order.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct CellLists {
    offsets: Vec<u32>,
    items: Vec<u32>,
}

impl CellLists {
    /// The lists of `cells` cells from `(cell, item)` pairs in any order.
    pub fn from_pairs(mut pairs: Vec<(u32, u32)>, cells: usize) -> Self {
        pairs.sort_unstable();
        let mut offsets = Vec::with_capacity(cells + 1);
        let mut next = 0;
        for cell in 0..cells as u32 {
            offsets.push(next as u32);
            while next < pairs.len() && pairs[next].0 == cell {
                next += 1;
            }
        }
        offsets.push(next as u32);
        Self { offsets, items: pairs.into_iter().map(|(_, item)| item).collect() }
    }

    /// The items of `cell` (empty for a cell the lists do not have).
    #[inline]
    pub fn get(&self, cell: usize) -> &[u32] {
        match self.offsets.get(cell..cell + 2) {
            Some(&[start, end]) => self.items.get(start as usize..end as usize).unwrap_or(&[]),
            _ => &[],
        }
    }
}
