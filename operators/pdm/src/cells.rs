//! Lists of items per grid cell in compressed rows: the storage of the map rasters and of the
//! occupancy grids, one allocation per list set instead of one per cell.

/// Items per cell: cell `i` holds `items[offsets[i]..offsets[i + 1]]`, in increasing order.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct CellLists {
    offsets: Vec<u32>,
    items: Vec<u32>,
}

impl CellLists {
    /// The lists of `cells` cells from `(cell, item)` pairs in any order (cells at or past
    /// `cells` are dropped).
    ///
    /// A counting sort by cell, which keeps the pairs' order within a cell; the builders push
    /// items in increasing order already, so the per-cell sort that follows only confirms it
    /// (a comparison sort of all the pairs was some 40 % of building a small batch's raster).
    pub fn from_pairs(pairs: Vec<(u32, u32)>, cells: usize) -> Self {
        let mut offsets = vec![0u32; cells + 1];
        for &(cell, _) in &pairs {
            if (cell as usize) < cells {
                offsets[cell as usize + 1] += 1;
            }
        }
        for i in 1..offsets.len() {
            offsets[i] += offsets[i - 1];
        }
        let mut next: Vec<u32> = offsets[..cells].to_vec();
        let mut items = vec![0u32; offsets[cells] as usize];
        for (cell, item) in pairs {
            if let Some(slot) = next.get_mut(cell as usize) {
                items[*slot as usize] = item;
                *slot += 1;
            }
        }
        for cell in 0..cells {
            items[offsets[cell] as usize..offsets[cell + 1] as usize].sort_unstable();
        }
        Self { offsets, items }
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

#[cfg(test)]
mod tests {
    use super::*;

    /// Each cell lists its items in increasing order, duplicates kept, whatever order the
    /// pairs came in; pairs past the last cell are dropped.
    #[test]
    fn lists_are_the_sorted_items_of_each_cell() {
        let pairs = vec![(2, 7), (0, 3), (2, 1), (5, 0), (2, 7), (0, 9), (9, 4)];
        let lists = CellLists::from_pairs(pairs, 6);
        assert_eq!(lists.get(0), &[3, 9]);
        assert_eq!(lists.get(1), &[] as &[u32]);
        assert_eq!(lists.get(2), &[1, 7, 7]);
        assert_eq!(lists.get(5), &[0]);
        assert_eq!(lists.get(6), &[] as &[u32]);
        assert_eq!(lists.get(9), &[] as &[u32]);
        assert_eq!(CellLists::from_pairs(Vec::new(), 0).get(0), &[] as &[u32]);
    }
}
