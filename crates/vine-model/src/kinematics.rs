//! Piecewise-constant-curvature kinematics from tendon displacements
//! (docs/MODEL.md section 3, the paper's Sec. IV-A with its sign slips fixed).
//!
//! A [`Segment`] is what the hardware sets: an everted material length and
//! two tendon displacements. Its [`Arc`] is what geometry needs: a bend angle
//! and a neutral-axis length. Chains of arcs give the tip [`Pose`] and the
//! body point at any arc length.

use crate::math::{Point2, Pose, sin_cos};

/// Below this |theta| the end point uses its Taylor series (no 0/0).
const SMALL_BEND: f64 = 1e-4;

/// Tendon displacements of one segment (m). Both are <= 0: a tendon can only
/// shorten its side (the fabric cannot stretch past L).
#[derive(Clone, Copy, Debug, PartialEq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct TendonDisplacement {
    /// Tendon A, on the -x side (m, <= 0).
    pub a: f64,
    /// Tendon B, on the +x side (m, <= 0).
    pub b: f64,
}

impl TendonDisplacement {
    /// Both tendons released.
    pub const ZERO: TendonDisplacement = TendonDisplacement { a: 0.0, b: 0.0 };

    /// Displacements of tendons A and B (m).
    pub const fn new(a: f64, b: f64) -> Self {
        TendonDisplacement { a, b }
    }
}

/// One constant-curvature segment as the hardware sets it.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct Segment {
    /// Everted material length L (m, >= 0).
    pub length: f64,
    /// Tendon displacements relative to L.
    pub tendons: TendonDisplacement,
}

impl Segment {
    /// A segment of material length `length` (m) with tendon displacements.
    pub const fn new(length: f64, tendons: TendonDisplacement) -> Self {
        Segment { length, tendons }
    }

    /// A straight segment.
    pub const fn straight(length: f64) -> Self {
        Segment { length, tendons: TendonDisplacement::ZERO }
    }

    /// The segment of docs/MODEL.md section 7's contraction fraction `c` in
    /// [-c_max, c_max]: tendon A shortened by |c| L when c < 0, tendon B when
    /// c > 0.
    pub fn from_contraction(length: f64, c: f64) -> Self {
        let d = -(c.abs() * length);
        let tendons = if c < 0.0 { TendonDisplacement::new(d, 0.0) } else { TendonDisplacement::new(0.0, d) };
        Segment { length, tendons }
    }

    /// The segment with bend `theta` (rad) and neutral length `ell` (m),
    /// shortening only the inner tendon: the inverse of [`Segment::arc`].
    ///
    /// ```
    /// use vine_model::{Arc, Segment};
    /// let r = 0.016;
    /// let s = Segment::from_arc(Arc::new(0.4, 0.2), r);
    /// let a = s.arc(r);
    /// assert!((a.bend - 0.4).abs() < 1e-15 && (a.length - 0.2).abs() < 1e-15);
    /// ```
    pub fn from_arc(arc: Arc, r: f64) -> Self {
        // theta = (dA - dB) / 2r with one of them zero; ell = L + (dA + dB)/2.
        let d = -(2.0 * r * arc.bend.abs());
        let length = arc.length - d / 2.0;
        let tendons = if arc.bend < 0.0 { TendonDisplacement::new(d, 0.0) } else { TendonDisplacement::new(0.0, d) };
        Segment { length, tendons }
    }

    /// Bend angle theta = (dA - dB) / (2r) (rad); dB < 0 bends toward +x.
    #[inline]
    pub fn bend(&self, r: f64) -> f64 {
        (self.tendons.a - self.tendons.b) / (2.0 * r)
    }

    /// Neutral-axis length ell = L + (dA + dB) / 2 (m).
    #[inline]
    pub fn neutral_length(&self) -> f64 {
        self.length + (self.tendons.a + self.tendons.b) / 2.0
    }

    /// Curvature kappa = theta / ell (1/m); 0 for an empty segment.
    #[inline]
    pub fn curvature(&self, r: f64) -> f64 {
        self.arc(r).curvature()
    }

    /// The geometric arc of this segment for tendon offset `r`.
    #[inline]
    pub fn arc(&self, r: f64) -> Arc {
        Arc { bend: self.bend(r), length: self.neutral_length() }
    }

    /// Side arc lengths (L + dA, L + dB) (m).
    #[inline]
    pub fn side_arcs(&self) -> (f64, f64) {
        (self.length + self.tendons.a, self.length + self.tendons.b)
    }
}

/// A constant-curvature arc: bend angle and neutral-axis length.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct Arc {
    /// Bend theta (rad), positive toward +x.
    pub bend: f64,
    /// Neutral-axis length ell (m).
    pub length: f64,
}

impl Arc {
    /// An arc of bend `theta` (rad) and neutral length `ell` (m).
    #[inline]
    pub const fn new(bend: f64, length: f64) -> Self {
        Arc { bend, length }
    }

    /// docs/MODEL.md section 7's reference arc of material length `l` and
    /// contraction fraction `c`: theta = c L / (2r), ell = L (1 - |c| / 2).
    /// The reference engines use exactly these operations.
    #[inline]
    pub fn from_contraction(l: f64, c: f64, r: f64) -> Self {
        Arc { bend: c * l / (2.0 * r), length: l * (1.0 - c.abs() / 2.0) }
    }

    /// Curvature theta / ell (1/m); 0 for an empty arc.
    #[inline]
    pub fn curvature(&self) -> f64 {
        if self.length > 0.0 { self.bend / self.length } else { 0.0 }
    }

    /// End point in the arc's own frame (starts at the origin heading +y):
    /// `ell [(1 - cos theta)/theta, sin theta / theta]`, evaluated stably near
    /// theta = 0.
    ///
    /// ```
    /// use core::f64::consts::{FRAC_PI_2, PI};
    /// let p = vine_model::Arc::new(FRAC_PI_2, 1.0).end_point();
    /// assert!((p.x - 2.0 / PI).abs() < 1e-15 && (p.y - 2.0 / PI).abs() < 1e-15);
    /// ```
    #[inline]
    pub fn end_point(&self) -> Point2 {
        let (fx, fy) = chord_factors(self.bend);
        Point2 { x: self.length * fx, y: self.length * fy }
    }

    /// End pose in the arc's own frame (heading = bend).
    #[inline]
    pub fn end_pose(&self) -> Pose {
        let p = self.end_point();
        Pose { x: p.x, y: p.y, phi: self.bend }
    }

    /// The point at arc length `s` in [0, ell], own frame: the end-point
    /// formula with (theta, ell) replaced by (kappa s, s).
    #[inline]
    pub fn point_at(&self, s: f64) -> Point2 {
        Arc { bend: self.curvature() * s, length: s }.end_point()
    }

    /// The pose (point and tangent heading) at arc length `s`, own frame.
    #[inline]
    pub fn pose_at(&self, s: f64) -> Pose {
        Arc { bend: self.curvature() * s, length: s }.end_pose()
    }
}

/// `((1 - cos t)/t, sin t / t)`, with its Taylor series for |t| < 1e-4.
///
/// Away from zero both come from one `sincos(t/2)`: `(1 - cos t)/t =
/// 2 sin^2(t/2)/t` has no cancellation, and `sin t = 2 sin(t/2) cos(t/2)`.
#[inline]
pub fn chord_factors(t: f64) -> (f64, f64) {
    if t.abs() < SMALL_BEND {
        let t2 = t * t;
        (t * (0.5 - t2 / 24.0), 1.0 - t2 / 6.0 * (1.0 - t2 / 20.0))
    } else {
        let (sh, ch) = sin_cos(0.5 * t);
        let k = 2.0 * sh / t;
        (k * sh, k * ch)
    }
}

/// Tip pose of a chain of arcs from the base: p_tip = sum Rcw(Phi_{i-1}) p_i,
/// phi = Phi_N (docs/MODEL.md section 3). Accumulates left to right, the order
/// every vine engine uses.
///
/// ```
/// use core::f64::consts::FRAC_PI_2;
/// use vine_model::{Arc, tip_pose};
/// let tip = tip_pose(&[Arc::new(FRAC_PI_2, 1.0), Arc::new(0.0, 1.0)]);
/// assert!((tip.x - (2.0 / core::f64::consts::PI + 1.0)).abs() < 1e-15);
/// assert_eq!(tip.phi, FRAC_PI_2);
/// ```
pub fn tip_pose(arcs: &[Arc]) -> Pose {
    arcs.iter().fold(Pose::BASE, advance)
}

/// The pose at the end of `arc` grown from `start`: the chain step.
#[inline]
pub fn advance(start: Pose, arc: &Arc) -> Pose {
    let p = start.transform_point(arc.end_point());
    Pose { x: p.x, y: p.y, phi: start.phi + arc.bend }
}

/// Start pose of every arc plus the tip: `N + 1` poses, the first the base.
pub fn joint_poses(arcs: &[Arc]) -> alloc::vec::Vec<Pose> {
    let mut out = alloc::vec::Vec::with_capacity(arcs.len() + 1);
    let mut pose = Pose::BASE;
    out.push(pose);
    for arc in arcs {
        pose = advance(pose, arc);
        out.push(pose);
    }
    out
}

/// Total neutral length of a chain (m).
pub fn chain_length(arcs: &[Arc]) -> f64 {
    arcs.iter().map(|a| a.length).sum()
}

/// The pose on the body at arc length `s` from the base (clamped into
/// [0, total length]; `None` for an empty chain).
///
/// ```
/// use vine_model::{Arc, body_pose, tip_pose};
/// let arcs = [Arc::new(0.5, 0.2), Arc::new(-0.3, 0.1)];
/// let end = body_pose(&arcs, 0.3).unwrap();
/// let tip = tip_pose(&arcs);
/// assert!((end.x - tip.x).abs() < 1e-12 && (end.y - tip.y).abs() < 1e-12);
/// ```
pub fn body_pose(arcs: &[Arc], s: f64) -> Option<Pose> {
    let mut start = Pose::BASE;
    let mut rest = s.max(0.0);
    let last = arcs.len().checked_sub(1)?;
    for (i, arc) in arcs.iter().enumerate() {
        if rest <= arc.length || i == last {
            let local = arc.pose_at(rest.min(arc.length));
            let p = start.transform_point(local.position());
            return Some(Pose { x: p.x, y: p.y, phi: start.phi + local.phi });
        }
        start = advance(start, arc);
        rest -= arc.length;
    }
    None
}

/// Number of sampling intervals docs/MODEL.md section 7 uses for an arc of neutral
/// length `ell`: Q = max(1, ceil(ell / spacing - 1e-9)). The sampled points
/// are s = ell q / Q for q = 0..=Q.
#[inline]
pub fn sample_intervals(ell: f64, spacing: f64) -> u32 {
    let x = ell / spacing - 1e-9;
    // (No libm call: baseline x86-64 has no rounding instruction. A NaN
    // length gives 0, as `NaN as u32` does.)
    if x.is_nan() {
        return 0;
    }
    let q = crate::math::ceil_to_i64(x);
    if q < 1 { 1 } else { q.min(u32::MAX as i64) as u32 }
}

/// The reference sample points of one arc starting at `start`, in the
/// parent frame: s = ell q / Q, q = 0..=Q.
pub fn arc_sample_points(start: Pose, arc: Arc, spacing: f64) -> impl Iterator<Item = Point2> {
    let q_max = sample_intervals(arc.length, spacing);
    let (s, c) = sin_cos(start.phi);
    (0..=q_max).map(move |q| {
        let at = arc.length * q as f64 / q_max as f64;
        start.transform_point_sc(s, c, arc.point_at(at))
    })
}

/// Reference sample points of a whole chain, segment by segment (each
/// segment's end appears again as the next one's start, as docs/MODEL.md samples
/// them).
pub fn body_sample_points(arcs: &[Arc], spacing: f64) -> impl Iterator<Item = Point2> + '_ {
    let mut start = Pose::BASE;
    arcs.iter().flat_map(move |arc| {
        let from = start;
        start = advance(start, arc);
        arc_sample_points(from, *arc, spacing)
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use core::f64::consts::{FRAC_PI_2, PI};

    #[test]
    fn quarter_circle_known_answer() {
        let tip = tip_pose(&[Arc::new(FRAC_PI_2, 1.0)]);
        assert!((tip.x - 2.0 / PI).abs() < 1e-15);
        assert!((tip.y - 2.0 / PI).abs() < 1e-15);
        assert_eq!(tip.phi, FRAC_PI_2);
        let tip2 = tip_pose(&[Arc::new(FRAC_PI_2, 1.0), Arc::new(0.0, 1.0)]);
        assert!((tip2.x - tip.x - 1.0).abs() < 1e-15);
        assert!((tip2.y - tip.y).abs() < 1e-15);
    }

    #[test]
    fn tendon_sign_convention() {
        let r = 0.016;
        // Shortening tendon B (+x side) bends toward +x.
        let s = Segment::new(0.1, TendonDisplacement::new(0.0, -0.01));
        assert!(s.bend(r) > 0.0);
        assert!(s.arc(r).end_point().x > 0.0);
        assert!((s.neutral_length() - 0.095).abs() < 1e-15);
        // The reference contraction fraction gives the same arc.
        let c = 0.1;
        let a = Arc::from_contraction(0.1, c, r);
        let b = Segment::from_contraction(0.1, c).arc(r);
        assert!((a.bend - b.bend).abs() < 1e-15 && (a.length - b.length).abs() < 1e-15);
        let a = Arc::from_contraction(0.1, -c, r);
        let b = Segment::from_contraction(0.1, -c).arc(r);
        assert!((a.bend - b.bend).abs() < 1e-15 && (a.length - b.length).abs() < 1e-15);
    }

    #[test]
    fn small_bend_is_continuous() {
        for &t in &[1e-3, 2e-4, 1.0001e-4, 0.9999e-4, 1e-6, 0.0, -1e-6, -0.9999e-4, -1.0001e-4] {
            let p = Arc::new(t, 1.0).end_point();
            // Exact: ell*(1-cos t)/t and ell*sin t / t, in long double-free form.
            let ex = if t == 0.0 { 0.0 } else { 2.0 * libm::sin(t / 2.0).powi(2) / t };
            let ey = if t == 0.0 { 1.0 } else { libm::sin(t) / t };
            assert!((p.x - ex).abs() < 4e-16 && (p.y - ey).abs() < 4e-16, "{t}: {p:?}");
        }
    }

    #[test]
    fn sample_intervals_edges() {
        assert_eq!(sample_intervals(0.0, 0.005), 1);
        assert_eq!(sample_intervals(0.005, 0.005), 1);
        assert_eq!(sample_intervals(0.0050001, 0.005), 2);
        assert_eq!(sample_intervals(0.6, 0.005), 120);
        assert_eq!(body_sample_points(&[Arc::new(0.2, 0.01)], 0.005).count(), 3);
    }
}
