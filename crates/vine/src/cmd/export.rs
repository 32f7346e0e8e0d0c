//! `vine workspace --export`: the reached map as CSV, for people's own tools.
//!
//! - cells: `x_mm,y_mm,heading_bins,heading_min_deg,heading_max_deg`, one
//!   row per reached cell: its centre (world frame), how many heading bins
//!   it holds, the lower edge of its lowest bin and the upper edge of its
//!   highest (headings in [-180, 180) deg; a cell whose headings straddle
//!   +-180 deg shows the whole range).
//! - poses: `x_mm,y_mm,heading_min_deg,heading_max_deg`, one row per
//!   reached (cell, heading bin): the cell centre and the bin's edges.
//!
//! Rows are in the pose set's cell order, bins increasing within a cell;
//! numbers are rounded to 1e-9 of their unit (`number_text`), which is exact
//! for every cell centre and bin edge of a grid in whole micrometres.

use std::fmt::Write as _;
use std::path::PathBuf;

use anyhow::{Result, bail};
use vine_model::units::number_text;
use vine_workspace::PoseSet;

/// What an export file holds.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ExportKind {
    /// One row per cell.
    Cells,
    /// One row per (cell, heading bin).
    Poses,
}

/// One `--export` value: `cells:PATH`, `poses:PATH`, or a PATH whose file
/// stem ends in `cells` or `poses` (`cells.csv`, `wall_poses.csv`).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Export {
    /// What it holds.
    pub kind: ExportKind,
    /// Where it goes.
    pub path: PathBuf,
}

impl std::str::FromStr for Export {
    type Err = String;

    fn from_str(v: &str) -> Result<Export, String> {
        let kind_of = |s: &str| match s {
            "cells" => Some(ExportKind::Cells),
            "poses" => Some(ExportKind::Poses),
            _ => None,
        };
        if let Some((k, p)) = v.split_once(':')
            && let Some(kind) = kind_of(k)
        {
            if p.is_empty() {
                return Err(format!("{v}: no file after '{k}:'"));
            }
            return Ok(Export { kind, path: PathBuf::from(p) });
        }
        let path = PathBuf::from(v);
        if path.extension().and_then(|e| e.to_str()) != Some("csv") {
            return Err(format!("{v}: the file name must end in .csv"));
        }
        let stem = path.file_stem().and_then(|s| s.to_str()).unwrap_or("");
        let kind = if stem.ends_with("cells") {
            ExportKind::Cells
        } else if stem.ends_with("poses") {
            ExportKind::Poses
        } else {
            return Err(format!(
                "{v}: say what to export: a name ending in cells.csv or poses.csv, or cells:FILE / poses:FILE"
            ));
        };
        Ok(Export { kind, path })
    }
}

/// Cell centre (mm) of cell index `i` of size `h` (m).
fn centre_mm(i: i64, h: f64) -> String {
    number_text((i as f64 + 0.5) * h * 1e3)
}

/// Lower edge (deg) of heading bin `b` of width `bin_deg`.
fn edge_deg(b: i64, bin_deg: f64) -> String {
    number_text(-180.0 + b as f64 * bin_deg)
}

/// The cells CSV of `set` (cell size `h` m, heading bin `bin_deg`).
pub fn cells_csv(set: &PoseSet, h: f64, bin_deg: f64) -> String {
    let mut out = String::from("x_mm,y_mm,heading_bins,heading_min_deg,heading_max_deg\n");
    let mut row = |(ix, iy): (i64, i64), n: u32, lo: i64, hi: i64| {
        let _ = writeln!(
            out,
            "{},{},{n},{},{}",
            centre_mm(ix, h),
            centre_mm(iy, h),
            edge_deg(lo, bin_deg),
            edge_deg(hi + 1, bin_deg)
        );
    };
    // Bins of a cell come consecutively, in increasing order.
    let mut current: Option<((i64, i64), u32, i64, i64)> = None;
    for (ix, iy, b) in set.iter() {
        match &mut current {
            Some((cell, n, _, hi)) if *cell == (ix, iy) => {
                *n += 1;
                *hi = b;
            }
            _ => {
                if let Some((cell, n, lo, hi)) = current.replace(((ix, iy), 1, b, b)) {
                    row(cell, n, lo, hi);
                }
            }
        }
    }
    if let Some((cell, n, lo, hi)) = current {
        row(cell, n, lo, hi);
    }
    out
}

/// The poses CSV of `set`.
pub fn poses_csv(set: &PoseSet, h: f64, bin_deg: f64) -> String {
    let mut out = String::from("x_mm,y_mm,heading_min_deg,heading_max_deg\n");
    for (ix, iy, b) in set.iter() {
        let _ = writeln!(
            out,
            "{},{},{},{}",
            centre_mm(ix, h),
            centre_mm(iy, h),
            edge_deg(b, bin_deg),
            edge_deg(b + 1, bin_deg)
        );
    }
    out
}

/// Refuse two exports to one file, or an export onto an input, before
/// computing.
pub fn check(exports: &[Export]) -> Result<()> {
    for (i, e) in exports.iter().enumerate() {
        if exports[..i].iter().any(|o| o.path == e.path) {
            bail!("--export {}: given twice", e.path.display());
        }
        crate::output::check_output(&e.path)?;
    }
    Ok(())
}

/// Write every export of `set`.
pub fn write(exports: &[Export], set: &PoseSet, h: f64, bin_deg: f64) -> Result<()> {
    for e in exports {
        let text = match e.kind {
            ExportKind::Cells => cells_csv(set, h, bin_deg),
            ExportKind::Poses => poses_csv(set, h, bin_deg),
        };
        crate::output::write_file(&e.path, text.as_bytes())?;
        eprintln!("wrote {}", e.path.display());
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use vine_workspace::CellWindow;

    #[test]
    fn rows_follow_the_set() {
        let mut s = PoseSet::new(CellWindow { ix0: -2, iy0: 0, nx: 4, ny: 3 }, 72);
        s.insert(-1, 0, 0);
        s.insert(-1, 0, 71);
        s.insert(1, 2, 36);
        assert_eq!(
            cells_csv(&s, 0.005, 5.0),
            "x_mm,y_mm,heading_bins,heading_min_deg,heading_max_deg\n-2.5,2.5,2,-180,180\n7.5,12.5,1,0,5\n"
        );
        assert_eq!(
            poses_csv(&s, 0.005, 5.0),
            "x_mm,y_mm,heading_min_deg,heading_max_deg\n-2.5,2.5,-180,-175\n-2.5,2.5,175,180\n7.5,12.5,0,5\n"
        );
    }

    #[test]
    fn kinds_by_name() {
        let k = |v: &str| v.parse::<Export>().map(|e| e.kind);
        assert_eq!(k("cells.csv"), Ok(ExportKind::Cells));
        assert_eq!(k("out/wall_poses.csv"), Ok(ExportKind::Poses));
        assert_eq!(k("poses:map.txt"), Ok(ExportKind::Poses));
        assert!(k("map.csv").unwrap_err().contains("cells.csv or poses.csv"));
        assert!(k("cells.txt").unwrap_err().contains(".csv"));
        assert!(k("cells:").is_err());
    }
}
