//! docs/MODEL.md section 7's sampling grid and metric binning, as the shared
//! arithmetic every engine uses (so that they agree exactly).

use vine_model::math::{bin_floor, to_deg, wrap_degrees};
use vine_model::{Arc, RobotParams};

/// Lengths j L_max / n_L and contraction fractions
/// c_m = c_max (2m - (n_c - 1)) / (n_c - 1).
#[derive(Clone, Debug)]
pub struct SampleGrid {
    /// n_L.
    pub nl: u32,
    /// n_c.
    pub nc: u32,
    /// Tendon offset r (m).
    pub r: f64,
    lengths: Vec<f64>,
    fractions: Vec<f64>,
}

impl SampleGrid {
    /// The grid of a robot.
    pub fn new(params: &RobotParams, nl: u32, nc: u32) -> Self {
        let l_max = params.max_length;
        let c_max = params.max_contraction();
        let lengths = (0..=nl).map(|j| j as f64 * l_max / nl as f64).collect();
        let d = (nc - 1) as f64;
        let fractions = (0..nc).map(|m| c_max * (2.0 * m as f64 - d) / d).collect();
        SampleGrid { nl, nc, r: params.tendon_offset, lengths, fractions }
    }

    /// Material length of step j (m).
    #[inline]
    pub fn length(&self, j: u32) -> f64 {
        self.lengths[j as usize]
    }

    /// Contraction fraction m.
    #[inline]
    pub fn fraction(&self, m: u32) -> f64 {
        self.fractions[m as usize]
    }

    /// The arc of (j, m).
    #[inline]
    pub fn arc(&self, j: u32, m: u32) -> Arc {
        Arc::from_contraction(self.length(j), self.fraction(m), self.r)
    }
}

/// Cell and heading-bin arithmetic of docs/MODEL.md section 7.
///
/// cell = floor(x / h + 1e-10), computed as `x * (1/h)`; bin =
/// floor(wrap(phi) / delta + 1e-10) with wrap into [-180, 180) degrees, the
/// bin index taken modulo the number of bins (a heading that rounds up to
/// 180 deg is -180 deg in exact arithmetic). Multiplying by the reciprocal
/// instead of dividing can only differ when x/h lies within one rounding of
/// 1e-10 below an integer, which no grid value does.
#[derive(Clone, Copy, Debug)]
pub struct Binner {
    inv_h: f64,
    inv_delta: f64,
    /// Heading bins per turn.
    pub nb: i64,
    half: i64,
}

impl Binner {
    /// For cell size `h` (m) and bin width `delta_deg` (deg, dividing 180).
    pub fn new(h: f64, delta_deg: f64) -> Self {
        let nb = (360.0 / delta_deg).round() as i64;
        Binner { inv_h: 1.0 / h, inv_delta: 1.0 / delta_deg, nb, half: nb / 2 }
    }

    /// Cell index of a coordinate (m).
    #[inline(always)]
    pub fn cell(&self, v: f64) -> i64 {
        bin_floor(v * self.inv_h)
    }

    /// Heading bin in 0..nb of a heading (rad), bin 0 starting at -180 deg.
    #[inline(always)]
    pub fn bin(&self, phi: f64) -> i64 {
        let b = bin_floor(wrap_degrees(to_deg(phi)) * self.inv_delta) + self.half;
        // Wrapped headings lie in [-180, 180] up to rounding: one correction.
        if b >= self.nb {
            b - self.nb
        } else if b < 0 {
            b + self.nb
        } else {
            b
        }
    }
}
