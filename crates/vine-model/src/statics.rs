//! Statics: wrinkle tension, locking friction, tendon capstan friction and
//! the hold check (docs/MODEL.md section 5; the paper's Sec. IV-B, IV-C and VI).
//!
//! Modelling choices written down here (the paper leaves them open):
//! - A bend is held when the tension along the tendon line, from the tendon
//!   plus the locking body on that (inner, shortened) side, reaches the
//!   wrinkle tension T_w. The hold check assumes the tendon has been released
//!   to steer the free segment, so the locking body alone carries T_w: the
//!   conservative case.
//! - A straight locked segment has no wrinkle and needs no tension; at low
//!   main pressure T_w can fall below zero (the fabric offset K holds the bend
//!   by itself) and the required tension is then zero.
//! - A locked segment's locking body is the one on its inner side; its
//!   contact length is that side arc, L + min(dA, dB), and its curvature is the
//!   bend over that length, matching the Discussion's "span" (bend / span).
//! - Each locked segment must hold by its own friction; friction from
//!   neighbouring segments is not counted (conservative).

use alloc::vec::Vec;

use crate::params::RobotParams;
use crate::state::RobotState;

/// Wrinkle tension T_w = pi r^2 P / 2 - K (N), independent of bend angle.
///
/// ```
/// let t = vine_model::statics::wrinkle_tension(0.016, 28e3, 3.0);
/// assert!((t - 8.26).abs() < 0.005);
/// ```
#[inline]
pub fn wrinkle_tension(r: f64, main_pressure: f64, offset: f64) -> f64 {
    core::f64::consts::PI * r * r * main_pressure / 2.0 - offset
}

/// Contact-loss factor g(kappa) = max(0, 1 - beta |kappa|) (the default
/// ASSUMPTION of docs/MODEL.md section 5).
#[inline]
pub fn curvature_factor(beta: f64, kappa: f64) -> f64 {
    (1.0 - beta * kappa.abs()).max(0.0)
}

/// Contact area A = pi d_l l_c of a locking body of diameter `d_l` over
/// contact length `l_c` (m^2).
#[inline]
pub fn contact_area(d_l: f64, l_c: f64) -> f64 {
    core::f64::consts::PI * d_l * l_c
}

/// Locking friction F_f = (mu P_l + C) A g(kappa) (N) over contact length
/// `l_c` at curvature `kappa`.
#[inline]
pub fn locking_friction(params: &RobotParams, locking_pressure: f64, l_c: f64, kappa: f64) -> f64 {
    (params.friction_mu * locking_pressure + params.friction_c)
        * contact_area(params.locking_body_diameter, l_c)
        * curvature_factor(params.friction_curvature_beta, kappa)
}

/// The lowest locking pressure at which friction over (`l_c`, `kappa`)
/// reaches `tension` (Pa): `Some(0)` when adhesion alone suffices, `None`
/// when no pressure can (g = 0, or mu = 0 and adhesion short).
pub fn min_locking_pressure(params: &RobotParams, tension: f64, l_c: f64, kappa: f64) -> Option<f64> {
    if tension <= 0.0 {
        return Some(0.0);
    }
    let per_pa =
        contact_area(params.locking_body_diameter, l_c) * curvature_factor(params.friction_curvature_beta, kappa);
    if per_pa <= 0.0 {
        return None;
    }
    let need = tension / per_pa - params.friction_c;
    if need <= 0.0 {
        Some(0.0)
    } else if params.friction_mu > 0.0 {
        Some(need / params.friction_mu)
    } else {
        None
    }
}

/// Capstan factor exp(mu_t * turning): base tension per tension needed past
/// `turning` radians of total |bend|.
#[inline]
pub fn capstan_factor(mu_t: f64, turning: f64) -> f64 {
    libm::exp(mu_t * turning.abs())
}

/// One span of locking body over a bend: the Discussion's calculator.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct SpanHold {
    /// Required tension (N): T_w for a bent span, 0 for a straight one.
    pub required_tension: f64,
    /// Wrinkle tension T_w as computed (N, may be below zero).
    pub wrinkle_tension: f64,
    /// Required tension per span length (N/m).
    pub tension_per_length: f64,
    /// Contact length of the span (m).
    pub span: f64,
    /// Span curvature = bend / span (1/m).
    pub curvature: f64,
    /// Friction available at the given locking pressure (N), if given.
    pub available_friction: Option<f64>,
    /// available - required (N), if a locking pressure was given.
    pub margin: Option<f64>,
    /// Lowest locking pressure that holds (Pa); `None` if none can.
    pub min_locking_pressure: Option<f64>,
}

impl SpanHold {
    /// Whether the span holds at the given locking pressure.
    pub fn holds(&self) -> Option<bool> {
        self.margin.map(|m| m >= 0.0)
    }
}

/// Hold a bend of `bend` (rad) spanned by `span` (m) of locking body at
/// main pressure `main_pressure`, with an optional locking pressure (Pa).
///
/// ```
/// use vine_model::{RobotParams, statics::span_hold};
/// let h = span_hold(&RobotParams::ucsb2021(), 28e3, 15f64.to_radians(), 0.02, None);
/// assert!((h.required_tension - 8.26).abs() < 0.01);
/// assert!((h.curvature - 13.09).abs() < 0.01);
/// assert!((h.min_locking_pressure.unwrap() / 1e3 - 20.9).abs() < 0.05);
/// ```
pub fn span_hold(
    params: &RobotParams,
    main_pressure: f64,
    bend: f64,
    span: f64,
    locking_pressure: Option<f64>,
) -> SpanHold {
    let tw = wrinkle_tension(params.tendon_offset, main_pressure, params.wrinkle_offset);
    let required = if bend == 0.0 { 0.0 } else { tw.max(0.0) };
    let curvature = if span > 0.0 { bend.abs() / span } else { 0.0 };
    let available = locking_pressure.map(|pl| locking_friction(params, pl, span, curvature));
    SpanHold {
        required_tension: required,
        wrinkle_tension: tw,
        tension_per_length: if span > 0.0 { required / span } else { 0.0 },
        span,
        curvature,
        available_friction: available,
        margin: available.map(|f| f - required),
        min_locking_pressure: min_locking_pressure(params, required, span, curvature),
    }
}

/// The hold check of a robot state at a main and a locking pressure.
#[derive(Clone, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct HoldCheck {
    /// One entry per locked segment, base first.
    pub segments: Vec<SpanHold>,
    /// Tendon tension at the reel to hold the free segment's bend (N):
    /// T_w times the capstan factor over the locked turning.
    pub free_tendon_tension: f64,
    /// The highest of the segments' minimum locking pressures (Pa); `None`
    /// when some segment cannot hold at any pressure.
    pub min_locking_pressure: Option<f64>,
}

impl HoldCheck {
    /// Every locked segment holds at the given locking pressure.
    pub fn holds(&self) -> bool {
        self.segments.iter().all(|s| s.margin.is_none_or(|m| m >= 0.0))
    }

    /// The smallest margin over the locked segments (N); `None` when nothing
    /// is locked.
    pub fn min_margin(&self) -> Option<f64> {
        self.segments.iter().filter_map(|s| s.margin).reduce(f64::min)
    }
}

/// For each locked segment: required tension, available friction and margin
/// at `main_pressure` and `locking_pressure` (Pa).
pub fn hold_check(params: &RobotParams, state: &RobotState, main_pressure: f64, locking_pressure: f64) -> HoldCheck {
    let r = params.tendon_offset;
    let segments: Vec<SpanHold> = state
        .locked()
        .iter()
        .map(|seg| {
            let (a, b) = seg.side_arcs();
            span_hold(params, main_pressure, seg.bend(r), a.min(b), Some(locking_pressure))
        })
        .collect();
    let turning: f64 = state.locked().iter().map(|s| s.bend(r).abs()).sum();
    let tw = wrinkle_tension(r, main_pressure, params.wrinkle_offset).max(0.0);
    let min_locking_pressure = segments.iter().try_fold(0.0f64, |acc, s| s.min_locking_pressure.map(|p| acc.max(p)));
    HoldCheck {
        segments,
        free_tendon_tension: tw * capstan_factor(params.tendon_friction_mu, turning),
        min_locking_pressure,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::kinematics::TendonDisplacement;

    #[test]
    fn wrinkle_known_answer() {
        let t = wrinkle_tension(0.016, 28e3, 3.0);
        assert!((t - 8.259).abs() < 1e-3, "{t}");
    }

    #[test]
    fn discussion_example() {
        let p = RobotParams::ucsb2021();
        let h = span_hold(&p, 28e3, 15f64.to_radians(), 0.02, Some(20.9e3));
        assert!((h.tension_per_length / 100.0 - 4.13).abs() < 0.01);
        assert!((h.curvature - 13.09).abs() < 0.01);
        let pl = h.min_locking_pressure.unwrap();
        assert!((pl - 20.88e3).abs() < 50.0, "{pl}");
        // At exactly the minimum pressure the margin is zero.
        let at_min = span_hold(&p, 28e3, 15f64.to_radians(), 0.02, Some(pl));
        assert!(at_min.margin.unwrap().abs() < 1e-9);
        assert!(span_hold(&p, 28e3, 15f64.to_radians(), 0.02, Some(pl - 100.0)).holds() == Some(false));
    }

    #[test]
    fn straight_and_low_pressure_need_nothing() {
        let p = RobotParams::ucsb2021();
        assert_eq!(span_hold(&p, 28e3, 0.0, 0.02, None).min_locking_pressure, Some(0.0));
        assert_eq!(span_hold(&p, 5e3, 0.3, 0.02, None).required_tension, 0.0);
    }

    #[test]
    fn hold_check_of_a_state() {
        let p = RobotParams::ucsb2021();
        let mut s = RobotState::new();
        s.grow(0.03, &p).unwrap();
        s.steer(TendonDisplacement::new(0.0, -0.01), &p).unwrap();
        s.lock(&p).unwrap();
        s.grow(0.1, &p).unwrap();
        let h = hold_check(&p, &s, 28e3, 30e3);
        assert_eq!(h.segments.len(), 1);
        assert!((h.segments[0].span - 0.02).abs() < 1e-15);
        assert!(h.min_locking_pressure.unwrap() > 0.0);
        assert!(h.holds());
        let need = h.min_locking_pressure.unwrap();
        assert!(!hold_check(&p, &s, 28e3, need * 0.9).holds());
        assert!(h.free_tendon_tension > wrinkle_tension(0.016, 28e3, 3.0));
    }
}
