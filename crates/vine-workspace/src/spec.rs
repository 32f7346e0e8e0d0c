//! What to compute: the sampling grid, the metric binning, the collision rule.

use serde::Serialize;
use vine_model::FieldError;
use vine_model::units::number_text;

/// How a body is tested against obstacles.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum CollisionMode {
    /// docs/MODEL.md section 7: points every `spacing` along every segment at
    /// distance >= w from every obstacle. The default; comparable with other
    /// tools.
    #[default]
    Reference,
    /// The continuous body: every point of every arc at distance >= w
    /// (less 1 nm). Stricter than the sampled test, which can step over a
    /// thin obstacle corner.
    Exact,
}

/// How the enumeration is done.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum Method {
    /// Every sample of docs/MODEL.md section 7's grid (exact counts); the cost
    /// grows as (nl nc)^(k+1).
    #[default]
    Enumerate,
    /// Pose-set propagation on a discretised SE(2) grid (see `dp`); cost
    /// grows gently with k; an inner approximation of `Enumerate`.
    Propagate,
}

/// A workspace computation: docs/MODEL.md section 7's grid and metrics.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct WorkspaceSpec {
    /// Lock events k (k + 1 segments).
    pub locks: u32,
    /// Length steps n_L: lengths j L_max / n_L.
    pub nl: u32,
    /// Contraction fractions n_c on [-c_max, c_max].
    pub nc: u32,
    /// Metric cell size h (m).
    pub cell: f64,
    /// Heading bin width delta (degrees); must divide 180.
    pub bin_deg: f64,
    /// Collision sample spacing along each segment (m).
    pub spacing: f64,
    /// Collision rule.
    pub collision: CollisionMode,
    /// Enumeration or propagation.
    pub method: Method,
    /// Propagation: cell size of the intermediate pose grid (m); `None`
    /// sizes it to the robot ([`WorkspaceSpec::dp_cell_for`]).
    pub dp_cell: Option<f64>,
    /// Propagation: heading bin of the intermediate pose grid (degrees).
    pub dp_bin_deg: f64,
    /// Drop samples whose body passes through itself (docs/MODEL.md section 7a);
    /// `false` gives the counts without the rule (vine before 2026-12-16).
    pub self_collision: bool,
}

impl Default for WorkspaceSpec {
    fn default() -> Self {
        WorkspaceSpec {
            locks: 1,
            nl: 120,
            nc: 81,
            cell: 0.005,
            bin_deg: 5.0,
            spacing: 0.005,
            collision: CollisionMode::Reference,
            method: Method::Enumerate,
            dp_cell: None,
            dp_bin_deg: 5.0,
            self_collision: true,
        }
    }
}

/// Largest n_L and n_c (indices are 16-bit in the propagation).
pub const MAX_STEPS: u32 = 65_535;

/// Largest number of locks accepted.
pub const MAX_LOCKS: u32 = 8;

/// Smallest cell, bin and spacing length (m): 1 um.
pub const MIN_SIZE: f64 = 1e-6;

/// Largest cell, bin and spacing length (m): 1 km.
pub const MAX_SIZE: f64 = 1e3;

impl WorkspaceSpec {
    /// Heading bins per turn (360 / delta).
    pub fn bins(&self) -> u32 {
        (360.0 / self.bin_deg).round() as u32
    }

    /// The propagation cell for a robot of length `l_max` (m): the spec's
    /// `dp_cell`, or by default 5 mm, coarsened for long robots so that the
    /// grid spans the reach in at most 400 cells a side (`2 l_max / 400`
    /// rounded up to 0.5 mm): 5 mm up to a 1 m robot, 6 mm at 1.2 m, 15 mm at
    /// 3 m. The pose grid then holds at most about 12 million poses at 5 deg.
    pub fn dp_cell_for(&self, l_max: f64) -> f64 {
        self.dp_cell.unwrap_or_else(|| {
            let fit = (2.0 * l_max / 400.0 / 0.0005).ceil() * 0.0005;
            fit.max(0.005)
        })
    }

    /// Check every field; the message names the field, value and range.
    pub fn validate(&self) -> Result<(), FieldError> {
        let err = |field: &str, value: String, allowed: &str| Err(FieldError::new(field, value, allowed));
        let size = |v: f64| v.is_finite() && (MIN_SIZE..=MAX_SIZE).contains(&v);
        if self.locks > MAX_LOCKS {
            return err("locks", self.locks.to_string(), "0 to 8");
        }
        if self.nl < 1 || self.nl > MAX_STEPS {
            return err("nl", self.nl.to_string(), "1 to 65535");
        }
        if self.nc < 2 || self.nc > MAX_STEPS {
            return err("nc", self.nc.to_string(), "2 to 65535");
        }
        let sizes = "from 0.001 mm (1 um) to 1000000 mm (1 km)";
        if !size(self.cell) {
            return err("h", format!("{} mm", number_text(self.cell * 1e3)), sizes);
        }
        let bins =
            "a bin width of at least 0.01 deg that divides 180 deg (1, 2, 2.5, 3, 4, 5, 6, 9, 10, 12, 15, ... deg)";
        if !divides_180(self.bin_deg) {
            return err("delta", format!("{} deg", number_text(self.bin_deg)), bins);
        }
        if !size(self.spacing) {
            return err("spacing", format!("{} mm", number_text(self.spacing * 1e3)), sizes);
        }
        if let Some(c) = self.dp_cell
            && !size(c)
        {
            return err("dp-cell", format!("{} mm", number_text(c * 1e3)), sizes);
        }
        if !divides_180(self.dp_bin_deg) {
            return err("dp-bin", format!("{} deg", number_text(self.dp_bin_deg)), bins);
        }
        if self.method == Method::Propagate && (self.nl > 1023 || self.nc > 1023) {
            return err("nl/nc", format!("{}/{}", self.nl, self.nc), "at most 1023 each with --method propagate");
        }
        Ok(())
    }

    /// Number of samples the grid enumerates: with lengths summing to 1..=n_L
    /// over k + 1 segments (j >= 1 for k = 0) times n_c^(k+1), duplicates
    /// included (docs/MODEL.md section 7).
    pub fn samples(&self) -> u128 {
        let k = self.locks as u128;
        let nl = self.nl as u128;
        let nc = self.nc as u128;
        // Non-negative (k+1)-tuples with sum <= nl: C(nl + k + 1, k + 1).
        let mut tuples: u128 = 1;
        for i in 1..=k + 1 {
            tuples = tuples * (nl + i) / i;
        }
        (tuples - 1) * nc.pow(self.locks + 1)
    }
}

fn divides_180(d: f64) -> bool {
    if !(d.is_finite() && (0.01..=180.0).contains(&d)) {
        return false;
    }
    let n = 180.0 / d;
    (n - n.round()).abs() < 1e-9 * n
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sample_counts_match_the_issue() {
        let k0 = WorkspaceSpec { locks: 0, nl: 600, nc: 401, ..Default::default() };
        assert_eq!(k0.samples(), 240_600);
        let k1 = WorkspaceSpec { locks: 1, nl: 120, nc: 81, ..Default::default() };
        assert_eq!(k1.samples(), 48_420_180);
    }

    #[test]
    fn validation_names_the_field() {
        let s = WorkspaceSpec { bin_deg: 7.0, ..Default::default() };
        assert_eq!(s.validate().unwrap_err().field, "delta");
        let s = WorkspaceSpec { nc: 1, ..Default::default() };
        assert!(s.validate().unwrap_err().to_string().starts_with("nc: 1 is not allowed"));
        let s = WorkspaceSpec { cell: f64::NAN, ..Default::default() };
        assert_eq!(s.validate().unwrap_err().field, "h");
        let s = WorkspaceSpec { cell: 1e-23, ..Default::default() };
        assert_eq!(s.validate().unwrap_err().field, "h");
        let s = WorkspaceSpec { bin_deg: 1e-300, ..Default::default() };
        assert_eq!(s.validate().unwrap_err().field, "delta");
        let s = WorkspaceSpec { dp_bin_deg: 1.0, dp_cell: Some(1e-23), ..Default::default() };
        assert_eq!(s.validate().unwrap_err().field, "dp-cell");
        assert!(WorkspaceSpec::default().validate().is_ok());
    }

    #[test]
    fn propagation_cell_fits_the_robot() {
        let s = WorkspaceSpec::default();
        assert_eq!(s.dp_cell_for(0.6), 0.005);
        assert!((s.dp_cell_for(1.2) - 0.006).abs() < 1e-12);
        assert!((s.dp_cell_for(3.0) - 0.015).abs() < 1e-12);
        let s = WorkspaceSpec { dp_cell: Some(0.002), ..Default::default() };
        assert_eq!(s.dp_cell_for(3.0), 0.002);
    }
}
