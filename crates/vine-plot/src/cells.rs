//! Cells to rectangles: vertically adjacent cells of the same colour merge
//! into one rectangle, so a grid of tens of thousands of cells draws as a few
//! hundred or thousand shapes (and the SVG stays small).

use crate::CellGrid;

/// A rectangle of cells `ix0 .. ix1` x `iy0 .. iy1` (cell indices, end
/// exclusive) that all have the colour key `key`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) struct CellRect<K> {
    pub ix0: i64,
    pub ix1: i64,
    pub iy0: i64,
    pub iy1: i64,
    pub key: K,
}

impl<K> CellRect<K> {
    /// The rectangle in millimetres: ((x0, y0), (x1, y1)).
    pub fn mm(&self, h: f64) -> ((f64, f64), (f64, f64)) {
        let s = h * 1000.0;
        ((self.ix0 as f64 * s, self.iy0 as f64 * s), (self.ix1 as f64 * s, self.iy1 as f64 * s))
    }
}

/// Merge runs of equal cells along columns or along rows, whichever gives
/// fewer rectangles: `key` maps a cell value to its colour key, or `None` for
/// a cell not to draw. Runs end at an undrawn cell or a change of key, so
/// different colours never share a rectangle.
pub(crate) fn merge_runs<K: Copy + PartialEq>(grid: &CellGrid, key: impl Fn(f32) -> Option<K>) -> Vec<CellRect<K>> {
    let columns = runs(grid, &key, true);
    if columns.len() <= 1 {
        return columns;
    }
    let rows = runs(grid, &key, false);
    if rows.len() < columns.len() { rows } else { columns }
}

/// Runs along columns (`along_y`) or rows.
fn runs<K: Copy + PartialEq>(grid: &CellGrid, key: &impl Fn(f32) -> Option<K>, along_y: bool) -> Vec<CellRect<K>> {
    let mut out = Vec::new();
    if grid.values.len() < grid.nx * grid.ny {
        return out;
    }
    let (outer, inner) = if along_y { (grid.nx, grid.ny) } else { (grid.ny, grid.nx) };
    for a in 0..outer {
        let mut open: Option<CellRect<K>> = None;
        for b in 0..inner {
            let (cx, cy) = if along_y { (a, b) } else { (b, a) };
            let (ix, iy) = (grid.ix0 + cx as i64, grid.iy0 + cy as i64);
            match (&mut open, key(grid.values[cx * grid.ny + cy])) {
                (Some(r), Some(k)) if r.key == k => {
                    if along_y {
                        r.iy1 = iy + 1;
                    } else {
                        r.ix1 = ix + 1;
                    }
                }
                (_, k) => {
                    out.extend(open.take());
                    open = k.map(|key| CellRect { ix0: ix, ix1: ix + 1, iy0: iy, iy1: iy + 1, key });
                }
            }
        }
        out.extend(open);
    }
    out
}

/// The occupied cells' bounds in mm, ((x0, y0), (x1, y1)), or `None` when no
/// cell is occupied.
pub(crate) fn occupied_bounds_mm(grid: &CellGrid) -> Option<((f64, f64), (f64, f64))> {
    let rects = merge_runs(grid, |v| CellGrid::is_occupied_value(v).then_some(()));
    let mut it = rects.iter().map(|r| r.mm(grid.h));
    let first = it.next()?;
    Some(it.fold(first, |(lo, hi), (a, b)| ((lo.0.min(a.0), lo.1.min(a.1)), (hi.0.max(b.0), hi.1.max(b.1)))))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn occupied(v: f32) -> Option<()> {
        CellGrid::is_occupied_value(v).then_some(())
    }

    #[test]
    fn adjacent_equal_cells_merge_into_one_rectangle() {
        let mut g = CellGrid::new(0.01, -3, 5, 1, 50);
        for iy in 5..55 {
            assert!(g.set(-3, iy, 1.0));
        }
        let rects = merge_runs(&g, occupied);
        assert_eq!(rects, vec![CellRect { ix0: -3, ix1: -2, iy0: 5, iy1: 55, key: () }]);
        let ((x0, y0), (x1, y1)) = rects[0].mm(g.h);
        assert!((x0 + 30.0).abs() < 1e-9 && (x1 + 20.0).abs() < 1e-9);
        assert!((y0 - 50.0).abs() < 1e-9 && (y1 - 550.0).abs() < 1e-9);
    }

    #[test]
    fn different_colours_and_gaps_stay_separate() {
        // One column: 1 1 2 2 0 2 NaN 1, keyed by value.
        let mut g = CellGrid::new(0.005, 0, 0, 2, 8);
        for (iy, v) in [1.0, 1.0, 2.0, 2.0, 0.0, 2.0, f32::NAN, 1.0].into_iter().enumerate() {
            g.set(0, iy as i64, v);
        }
        // Second column: all 1, must not merge with the first.
        for iy in 0..8 {
            g.set(1, iy, 1.0);
        }
        let rects = merge_runs(&g, |v| CellGrid::is_occupied_value(v).then_some(v as u32));
        let spans: Vec<_> = rects.iter().map(|r| (r.ix0, r.iy0, r.iy1, r.key)).collect();
        assert_eq!(spans, vec![(0, 0, 2, 1), (0, 2, 4, 2), (0, 5, 6, 2), (0, 7, 8, 1), (1, 0, 8, 1)]);
    }

    #[test]
    fn rows_merge_when_that_is_shorter() {
        // A horizontal bar of 30 x 2 cells: 2 row runs beat 30 column runs.
        let mut g = CellGrid::new(0.01, 0, 0, 30, 4);
        for ix in 0..30 {
            g.set(ix, 1, 1.0);
            g.set(ix, 2, 1.0);
        }
        let rects = merge_runs(&g, occupied);
        assert_eq!(rects.len(), 2);
        assert_eq!((rects[0].ix0, rects[0].ix1, rects[0].iy0, rects[0].iy1), (0, 30, 1, 2));
        let total: i64 = rects.iter().map(|r| (r.ix1 - r.ix0) * (r.iy1 - r.iy0)).sum();
        assert_eq!(total, 60);
    }

    #[test]
    fn bounds_of_occupied_cells() {
        let mut g = CellGrid::new(0.01, 10, -2, 5, 5);
        assert_eq!(occupied_bounds_mm(&g), None);
        g.set(11, -2, 1.0);
        g.set(13, 1, 1.0);
        let ((x0, y0), (x1, y1)) = occupied_bounds_mm(&g).unwrap();
        assert!((x0 - 110.0).abs() < 1e-9 && (y0 + 20.0).abs() < 1e-9);
        assert!((x1 - 140.0).abs() < 1e-9 && (y1 - 20.0).abs() < 1e-9);
    }
}
