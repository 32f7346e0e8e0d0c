//! From workspace results to figure inputs: pose sets to cell grids and
//! heading points, arcs to body polylines.

use vine_model::kinematics::body_pose;
use vine_model::{Arc, Pose};
use vine_workspace::PoseSet;

use crate::{Body, CellGrid, HeadingPoint};

/// The cells of a pose set, each valued by its heading span in degrees
/// (distinct bins times the bin width); empty cells are 0.
pub fn span_grid(poses: &PoseSet, h: f64, bin_deg: f64) -> CellGrid {
    let w = poses.window;
    CellGrid {
        h,
        ix0: w.ix0,
        iy0: w.iy0,
        nx: w.nx,
        ny: w.ny,
        values: poses.bins_per_cell().into_iter().map(|n| (n as f64 * bin_deg) as f32).collect(),
    }
}

/// Every (cell, heading bin) of a pose set as a point at the cell centre and
/// the bin centre (degrees in [-180, 180)).
pub fn heading_points(poses: &PoseSet, h: f64, bin_deg: f64) -> Vec<HeadingPoint> {
    poses
        .iter()
        .map(|(ix, iy, b)| HeadingPoint {
            x: (ix as f64 + 0.5) * h,
            y: (iy as f64 + 0.5) * h,
            phi_deg: -180.0 + (b as f64 + 0.5) * bin_deg,
        })
        .collect()
}

/// A chain of arcs (robot frame) as a body in the world frame of `base`:
/// its centreline a point every `step` metres and at both ends, its
/// half-width `half_width` (m), and a lock at the end of every segment but
/// the last (a chain of k + 1 segments is a k-lock body).
pub fn body(label: &str, arcs: &[Arc], base: Pose, step: f64, half_width: f64) -> Body {
    let total: f64 = arcs.iter().map(|a| a.length).sum();
    let n = (total / step).ceil().max(1.0) as usize;
    let points = (0..=n)
        .filter_map(|i| body_pose(arcs, (step * i as f64).min(total)))
        .map(|p| base.compose(p).position())
        .collect();
    let mut lock_ends = Vec::new();
    let mut s = 0.0;
    for a in arcs.iter().take(arcs.len().saturating_sub(1)) {
        s += a.length;
        if let Some(p) = body_pose(arcs, s.min(total)) {
            lock_ends.push(base.compose(p).position());
        }
    }
    Body { label: label.to_string(), points, half_width, lock_ends, locking: arcs.len() > 1 }
}

#[cfg(test)]
mod tests {
    use super::*;
    use vine_workspace::CellWindow;

    #[test]
    fn grids_and_points_follow_the_set() {
        let mut s = PoseSet::new(CellWindow { ix0: -2, iy0: 0, nx: 4, ny: 3 }, 72);
        s.insert(-1, 2, 0);
        s.insert(-1, 2, 71);
        s.insert(1, 0, 36);
        let g = span_grid(&s, 0.005, 5.0);
        assert_eq!(g.get(-1, 2), Some(10.0));
        assert_eq!(g.get(1, 0), Some(5.0));
        assert_eq!(g.occupied_count(), 2);
        let mut pts = heading_points(&s, 0.005, 5.0);
        pts.sort_by(|a, b| a.phi_deg.total_cmp(&b.phi_deg));
        assert_eq!(pts[0].phi_deg, -177.5);
        assert_eq!(pts[1].phi_deg, 2.5);
        assert!((pts[1].x - 0.0075).abs() < 1e-15);
        let b = body("b", &[Arc::new(0.0, 0.1)], Pose::BASE, 0.03, 0.0);
        assert_eq!(b.points.len(), 5);
        assert!((b.points.last().unwrap().y - 0.1).abs() < 1e-15);
    }
}
