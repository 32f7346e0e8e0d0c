//! Self-collision: a fabric body may touch itself but never pass through
//! itself (the model document, section 7a).
//!
//! Over the reference points of a body (every segment's points at
//! s = ell q / Q, in order of arc length s along the neutral axis), the body
//! self-collides when two points with |s_i - s_j| >= s_ex are closer than
//! 2 w, where
//!
//! ```text
//! R_min = (1 + rho) r / (1 - rho)      the tightest bend the tendons allow
//! s_ex  = 2 R_min asin(w / R_min)      the arc length whose chord is 2 w there
//! ```
//!
//! Edges, as for obstacles, so that two correct tools agree: a pair counts
//! when |s_i - s_j| >= s_ex - 1 nm and collides when its distance is below
//! 2 w - 1 nm.
//!
//! Two facts make the rule cheap to apply:
//!
//! - A curve whose curvature never exceeds 1/R_min has every chord of arc
//!   length s in [s_ex, pi R_min] at least as long as the circle's (Schur's
//!   comparison theorem), hence at least 2 w: only pairs further apart than
//!   pi R_min along the body can collide.
//! - A stretch of body whose tangent stays within an angle alpha < pi of one
//!   direction has chord >= length cos(alpha / 2). So a body whose heading
//!   range (max minus min over the body) is below
//!   `alpha_min = 2 acos(2 w / (pi R_min))` never self-collides
//!   ([`SelfRule::may_collide`]).
//!
//! [`chain_self_collides`] is the plain rule (all pairs), the reference every
//! faster test is checked against; [`arc_self_collides`] is the same for one
//! arc (the chord depends only on the index difference); [`SelfScreen`]
//! tests every arc of one curvature from one pose against a fixed earlier
//! body at once, the way [`crate::collision::ArcScreen`] does for obstacles.

use alloc::vec::Vec;

use crate::FieldError;
use crate::kinematics::{Arc, advance, sample_intervals};
use crate::math::{Point2, Pose, sin_cos};
use crate::params::RobotParams;
use crate::units::number_text;

/// The edge tolerance of the rule (1 nm).
pub const EDGE: f64 = 1e-9;

/// The self-collision rule of one robot.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SelfRule {
    /// Tightest bend radius R_min (m).
    pub r_min: f64,
    /// Smallest arc-length separation of a colliding pair, s_ex (m).
    pub s_ex: f64,
    /// Collision distance 2 w (m).
    pub two_w: f64,
    /// Below this heading range (rad) a body cannot self-collide.
    pub alpha_min: f64,
}

impl SelfRule {
    /// The rule for `params`; a robot whose half-width reaches R_min is
    /// refused (its tube would fold into itself at the tightest bend).
    ///
    /// ```
    /// let rule = vine_model::selfcollision::SelfRule::new(&vine_model::RobotParams::ucsb2021()).unwrap();
    /// assert!((rule.r_min - 0.048).abs() < 1e-12);
    /// assert!((rule.s_ex - 0.046836).abs() < 1e-6);
    /// ```
    pub fn new(params: &RobotParams) -> Result<SelfRule, FieldError> {
        let rho = params.min_side_arc_ratio;
        let r_min = (1.0 + rho) * params.tendon_offset / (1.0 - rho);
        let w = params.half_width();
        if w.partial_cmp(&r_min) != Some(core::cmp::Ordering::Less) {
            return Err(FieldError::new(
                "body.half_width",
                alloc::format!("{} mm", number_text(w * 1e3)),
                alloc::format!(
                    "less than the tightest bend radius R_min = (1 + rho) r / (1 - rho) = {} mm, or the body folds \
                     into itself at that bend (a larger tendon_offset or min_side_arc_ratio raises R_min)",
                    number_text(r_min * 1e3)
                ),
            ));
        }
        let s_ex = 2.0 * r_min * libm::asin(w / r_min);
        let cos_half = (2.0 * w / (core::f64::consts::PI * r_min)).min(1.0);
        // A hair below the bound, so rounding can only make the test check
        // more bodies, never fewer.
        let alpha_min = (2.0 * libm::acos(cos_half) - 1e-9).max(0.0);
        Ok(SelfRule { r_min, s_ex, two_w: 2.0 * w, alpha_min })
    }

    /// Whether a body whose headings span `range` (rad, max minus min) may
    /// self-collide; `false` is a proof that it does not.
    #[inline]
    pub fn may_collide(&self, range: f64) -> bool {
        range >= self.alpha_min
    }

    /// Whether points at arc lengths `si <= sj` and squared distance `d2`
    /// collide.
    #[inline]
    pub fn pair_collides(&self, si: f64, sj: f64, d2: f64) -> bool {
        let lim = self.two_w - EDGE;
        sj - si >= self.s_ex - EDGE && d2 < lim * lim
    }
}

/// A reference point of a body: its arc length from the base and position.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BodyPoint {
    /// Arc length along the neutral axis from the base (m).
    pub s: f64,
    /// Position (m).
    pub p: Point2,
    /// Tangent heading there (rad).
    pub phi: f64,
}

/// Append the reference points of `arc` from `start` (at arc length `s0`)
/// to `out`.
pub fn push_arc_points(out: &mut Vec<BodyPoint>, start: Pose, s0: f64, arc: Arc, spacing: f64) {
    let q_max = sample_intervals(arc.length, spacing);
    let (s, c) = sin_cos(start.phi);
    for q in 0..=q_max {
        let at = arc.length * q as f64 / q_max as f64;
        out.push(BodyPoint {
            s: s0 + at,
            p: start.transform_point_sc(s, c, arc.point_at(at)),
            phi: start.phi + arc.curvature() * at,
        });
    }
}

/// The reference points of a chain of arcs from the base, with their arc
/// lengths (a segment's first point repeats the previous one's last).
pub fn chain_points(arcs: &[Arc], spacing: f64) -> Vec<BodyPoint> {
    let mut out = Vec::new();
    let mut start = Pose::BASE;
    let mut s0 = 0.0;
    for arc in arcs {
        push_arc_points(&mut out, start, s0, *arc, spacing);
        start = advance(start, arc);
        s0 += arc.length;
    }
    out
}

/// The plain rule over `points`: every pair (the reference).
pub fn points_self_collide(rule: &SelfRule, points: &[BodyPoint]) -> bool {
    for (i, a) in points.iter().enumerate() {
        for b in &points[i + 1..] {
            let (lo, hi) = if a.s <= b.s { (a, b) } else { (b, a) };
            if rule.pair_collides(lo.s, hi.s, lo.p.distance_squared(hi.p)) {
                return true;
            }
        }
    }
    false
}

/// The plain rule over a chain of arcs from the base.
pub fn chain_self_collides(rule: &SelfRule, arcs: &[Arc], spacing: f64) -> bool {
    points_self_collide(rule, &chain_points(arcs, spacing))
}

/// The rule within one arc: its points are equally spaced on one circle, so
/// the distance depends only on the index difference d; the arc collides
/// when some d with d ds >= s_ex - 1 nm has |p_0 - p_d| < 2 w - 1 nm.
///
/// On a circle of radius R the chord of arc length u is 2 R |sin(u / 2R)|,
/// below 2 w only within `s_x = 2 R asin(w / R)` of a whole turn (n 2 pi R,
/// n >= 0), so only the d near those are measured, with the same point
/// arithmetic as the plain rule ([`arc_self_collides_plain`]).
pub fn arc_self_collides(rule: &SelfRule, arc: Arc, spacing: f64) -> bool {
    TurnWindows::new(rule, arc.curvature()).arc_collides(rule, arc, spacing)
}

/// The arc-length windows about whole turns where an arc of one curvature
/// can come back within 2 w of its start: what [`arc_self_collides`]
/// computes once per curvature, so a row of arcs of one curvature and many
/// lengths shares it.
#[derive(Clone, Copy, Debug)]
pub struct TurnWindows {
    /// Half-width of each window, s_x = 2 R asin(w / R) (0 when straight).
    s_x: f64,
    /// One turn, 2 pi R (infinite when straight).
    period: f64,
}

impl TurnWindows {
    /// The windows of curvature `kappa` (1/m, either sign).
    pub fn new(rule: &SelfRule, kappa: f64) -> TurnWindows {
        let kappa = kappa.abs();
        if kappa == 0.0 {
            return TurnWindows { s_x: 0.0, period: f64::INFINITY };
        }
        let r = 1.0 / kappa;
        let s_x = 2.0 * r * libm::asin((rule.two_w / 2.0 / r).min(1.0));
        TurnWindows { s_x, period: 2.0 * core::f64::consts::PI * r }
    }

    /// [`arc_self_collides`] for an arc of this curvature.
    pub fn arc_collides(&self, rule: &SelfRule, arc: Arc, spacing: f64) -> bool {
        if !rule.may_collide(arc.bend.abs()) || self.period == f64::INFINITY {
            return false; // straight: every chord is its arc length
        }
        // No pair collides in the window about n = 0: the chord
        // 2 R sin(u / 2R) of u in [s_ex - 1 nm, 2 pi R - s_x] on a circle of
        // R >= R_min is at least 2 R_min sin((s_ex - 1 nm) / 2 R_min)
        // > 2 w - 0.9 nm, clear of the rule's 2 w - 1 nm by far more than
        // rounding (~1e-16 m). So every colliding point lies within s_x of
        // a whole turn n >= 1, and arcs shorter than the first window are
        // clear without a point computed.
        let (s_x, period) = (self.s_x, self.period);
        // (ds <= 2 spacing, so this implies the loop's first exit below.)
        if period - s_x > arc.length + 2.0 * spacing {
            return false;
        }
        let q_max = sample_intervals(arc.length, spacing);
        let ds = arc.length / q_max as f64;
        if ds <= 0.0 {
            return false;
        }
        let test = |q: u32| with_start_collides(rule, arc, q, q_max);
        let mut n = 1.0;
        loop {
            let centre = n * period;
            if centre - s_x > arc.length + ds {
                return false;
            }
            // Two steps of slack on each side: rounding never hides a
            // candidate.
            let lo = libm::floor((centre - s_x) / ds - 2.0).max(1.0);
            let hi = libm::ceil((centre + s_x) / ds + 2.0).min(q_max as f64);
            // The point nearest the whole turn first: it is the one most
            // likely to collide (the verdict is the same in any order).
            let near = libm::round(centre / ds);
            if near >= lo && near <= hi && test(near as u32) {
                return true;
            }
            let mut q = lo;
            while q <= hi {
                if test(q as u32) {
                    return true;
                }
                q += 1.0;
            }
            n += 1.0;
        }
    }
}

/// [`arc_self_collides`] by every index difference (the plain rule on one
/// arc's points: p_i to p_j depends only on j - i up to rounding, so the
/// pairs from p_0 stand for all).
pub fn arc_self_collides_plain(rule: &SelfRule, arc: Arc, spacing: f64) -> bool {
    let q_max = sample_intervals(arc.length, spacing);
    (1..=q_max).any(|q| with_start_collides(rule, arc, q, q_max))
}

/// Whether sample point `q` of `q_max` intervals of `arc` collides with its
/// first point (the rule's edges included).
#[inline]
fn with_start_collides(rule: &SelfRule, arc: Arc, q: u32, q_max: u32) -> bool {
    let s = arc.length * q as f64 / q_max as f64;
    let lim = rule.two_w - EDGE;
    s >= rule.s_ex - EDGE && arc.point_at(s).distance_squared(arc.point_at(0.0)) < lim * lim
}

/// The part of an earlier body that can touch the next arc, and the
/// forbidden stretches of arc length along that arc: every arc of one
/// curvature from one pose is then tested against the earlier body by a
/// look at a few intervals.
#[derive(Clone, Debug, Default)]
pub struct SelfScreen {
    /// Forbidden open intervals (lo, hi) of arc length t along the new arc,
    /// one per nearby earlier point and turn, unsorted.
    intervals: Vec<(f64, f64)>,
    /// The smallest `lo`: arcs shorter than this are clear.
    clear_below: f64,
}

impl SelfScreen {
    /// Screen the arc of curvature `kappa` and neutral length up to `len`
    /// starting at `pose` (the end of `body`) against `body`.
    pub fn reset(&mut self, rule: &SelfRule, body: &Body, pose: Pose, kappa: f64, len: f64) {
        self.intervals.clear();
        self.clear_below = f64::INFINITY;
        let turn = kappa * len;
        let (h_lo, h_hi) = body.headings;
        let lo = h_lo.min(pose.phi).min(pose.phi + turn);
        let hi = h_hi.max(pose.phi).max(pose.phi + turn);
        if !rule.may_collide(hi - lo) {
            return;
        }
        let lim = rule.two_w - EDGE;
        let reach = len + lim;
        let (s, c) = sin_cos(pose.phi);
        // Pairs closer than pi R_min along the body never collide (Schur;
        // the chord there is at least 2 w, and the rule needs 2 w - 1 nm),
        // so that, not s_ex, is where a point becomes active.
        let apart = (core::f64::consts::PI * rule.r_min - EDGE).max(rule.s_ex - EDGE);
        let [bx0, bx1, by0, by1] = arc_bounds(kappa, len);
        let (bx0, bx1, by0, by1) = (bx0 - lim, bx1 + lim, by0 - lim, by1 + lim);
        for (bp, &(slo, shi)) in body.points.iter().zip(&body.suffix) {
            let mut t0 = (bp.s + apart - body.s_end).max(0.0);
            // The body must also turn through alpha_min between the two
            // points; the new arc's headings run monotonically from pose.phi.
            if shi - slo < rule.alpha_min {
                let need = if kappa > 0.0 {
                    (slo + rule.alpha_min - pose.phi) / kappa
                } else if kappa < 0.0 {
                    (pose.phi - (shi - rule.alpha_min)) / -kappa
                } else {
                    f64::INFINITY
                };
                t0 = t0.max(need);
            }
            if t0 > len {
                continue;
            }
            let d = Point2::new(bp.p.x - pose.x, bp.p.y - pose.y);
            if d.x * d.x + d.y * d.y >= reach * reach {
                continue;
            }
            // In the arc's own frame: it starts at the origin heading +y and
            // curves toward +x for kappa > 0 (the frame of `Arc::point_at`).
            let local = Point2::new(c * d.x - s * d.y, s * d.x + c * d.y);
            if local.x < bx0 || local.x > bx1 || local.y < by0 || local.y > by1 {
                continue; // farther than lim from the arc's bounding box
            }
            self.push_point(local, kappa, lim, t0, len);
        }
        self.clear_below = self.intervals.iter().map(|iv| iv.0).fold(f64::INFINITY, f64::min);
    }

    /// The open t-intervals in [t0, len] where the arc is within `lim` of `q`.
    fn push_point(&mut self, q: Point2, kappa: f64, lim: f64, t0: f64, len: f64) {
        // Clip the low end only: a point at t = len is a sample point, and
        // clipping the open interval there would drop it.
        let mut push = |a: f64, b: f64| {
            let a = a.max(t0);
            if a < b && a <= len {
                self.intervals.push((a, b));
            }
        };
        if kappa == 0.0 {
            // Straight: the line x = 0.
            let h2 = q.x * q.x;
            if h2 < lim * lim {
                let half = libm::sqrt(lim * lim - h2);
                push(q.y - half, q.y + half);
            }
            return;
        }
        // Circle of radius R about (R, 0) (kappa > 0; mirrored for kappa < 0).
        // The point at t is at angle a = |kappa| t from the start, seen from
        // the centre, and |p(a) - q|^2 = (R - D)^2 + 4 R D sin^2((a - aq)/2)
        // with D = |q - centre| and aq the angle of q. Written so that nothing
        // cancels when R is huge (nearly straight arcs).
        let r = 1.0 / kappa.abs();
        let qx = if kappa > 0.0 { q.x } else { -q.x };
        let qy = q.y;
        let (ex, ey) = (r - qx, qy); // q relative to the centre, x negated
        let dist = libm::sqrt(ex * ex + ey * ey);
        let r_minus_d = (qx * (2.0 * r - qx) - qy * qy) / (r + dist);
        let inside = lim * lim - r_minus_d * r_minus_d;
        if inside <= 0.0 {
            return;
        }
        let sin2 = inside / (4.0 * r * dist);
        if sin2 >= 1.0 {
            push(t0, len);
            return;
        }
        let half = 2.0 * libm::asin(libm::sqrt(sin2)) * r;
        let aq = libm::atan2(ey, ex); // 0 at the start point, increasing with t
        let centre = if aq < 0.0 { aq + 2.0 * core::f64::consts::PI } else { aq } * r;
        let period = 2.0 * core::f64::consts::PI * r;
        // Every turn whose window can meet [t0, len].
        let mut m = libm::floor((t0 - centre - half) / period);
        loop {
            let mid = centre + m * period;
            if mid - half > len {
                break;
            }
            push(mid - half, mid + half);
            m += 1.0;
        }
    }

    /// Arcs of this screen shorter than this neutral length are clear.
    #[inline]
    pub fn clear_below(&self) -> f64 {
        self.clear_below
    }

    /// Whether the arc of neutral length `ell` (sampled at
    /// `t = ell q / Q`, Q = [`sample_intervals`]) keeps every sample point
    /// out of the forbidden intervals.
    pub fn clear(&self, ell: f64, spacing: f64) -> bool {
        if ell <= self.clear_below {
            // Every sample point has t <= ell <= every interval's open lo.
            return true;
        }
        let q_max = sample_intervals(ell, spacing) as f64;
        let step = ell / q_max;
        self.intervals.iter().all(|&(a, b)| {
            // Is there an integer q in [0, Q] with a < ell q / Q < b?
            // Candidates next to a; confirm with the same arithmetic as the
            // sample points.
            let first = libm::floor(a / step).max(0.0);
            let mut q = first;
            while q <= q_max {
                let t = ell * q / q_max;
                if t >= b {
                    return true;
                }
                if t > a {
                    return false;
                }
                q += 1.0;
            }
            true
        })
    }
}

/// The bounding box `[x_min, x_max, y_min, y_max]` of the arc of curvature
/// `kappa` and length `len` in its own frame (start at the origin heading
/// +y, turning toward +x for kappa > 0), slightly enlarged for rounding.
fn arc_bounds(kappa: f64, len: f64) -> [f64; 4] {
    use core::f64::consts::{FRAC_PI_2, PI};
    let pad = 1e-12 + 1e-12 * len;
    if kappa == 0.0 {
        return [-pad, pad, -pad, len + pad];
    }
    let r = 1.0 / kappa.abs();
    let a = kappa.abs() * len;
    let x_max = if a >= PI { 2.0 * r } else { r * (1.0 - libm::cos(a)) };
    let y_max = if a >= FRAC_PI_2 { r } else { r * libm::sin(a) };
    let y_min = if a >= 1.5 * PI { -r } else { (r * libm::sin(a)).min(0.0) };
    let (x0, x1) = if kappa > 0.0 { (0.0, x_max) } else { (-x_max, 0.0) };
    let pad = pad + 1e-12 * r;
    [x0 - pad, x1 + pad, y_min - pad, y_max + pad]
}

/// The earlier body a [`SelfScreen`] tests against, grown arc by arc: its
/// points, its end (pose and arc length) and its heading range.
#[derive(Clone, Debug, Default)]
pub struct Body {
    /// Reference points with arc lengths.
    pub points: Vec<BodyPoint>,
    /// Heading range (min, max) over the body, rad.
    pub headings: (f64, f64),
    /// Arc length at the end.
    pub s_end: f64,
    /// For each point, the heading range from it to the end.
    pub suffix: Vec<(f64, f64)>,
    /// Number of points of each arc pushed, for `pop`.
    counts: Vec<(usize, (f64, f64), f64)>,
}

impl Body {
    /// An empty body at the base.
    pub fn new() -> Body {
        Body { points: Vec::new(), headings: (0.0, 0.0), s_end: 0.0, suffix: Vec::new(), counts: Vec::new() }
    }

    /// Append `arc` from `start` (the body's end).
    pub fn push(&mut self, start: Pose, arc: Arc, spacing: f64) {
        self.counts.push((self.points.len(), self.headings, self.s_end));
        push_arc_points(&mut self.points, start, self.s_end, arc, spacing);
        let end = start.phi + arc.bend;
        self.headings = (self.headings.0.min(start.phi).min(end), self.headings.1.max(start.phi).max(end));
        self.s_end += arc.length;
        self.fill_suffix();
    }

    fn fill_suffix(&mut self) {
        self.suffix.clear();
        self.suffix.resize(self.points.len(), (0.0, 0.0));
        let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
        for (i, p) in self.points.iter().enumerate().rev() {
            lo = lo.min(p.phi);
            hi = hi.max(p.phi);
            self.suffix[i] = (lo, hi);
        }
    }

    /// Empty it (back to the base), keeping its storage.
    pub fn clear(&mut self) {
        self.points.clear();
        self.suffix.clear();
        self.counts.clear();
        self.headings = (0.0, 0.0);
        self.s_end = 0.0;
    }

    /// Remove the last arc pushed.
    pub fn pop(&mut self) {
        if let Some((n, h, s)) = self.counts.pop() {
            self.points.truncate(n);
            self.headings = h;
            self.s_end = s;
            self.fill_suffix();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rule() -> SelfRule {
        SelfRule::new(&RobotParams::ucsb2021()).unwrap()
    }

    #[test]
    fn ucsb2021_constants() {
        let r = rule();
        assert!((r.r_min - 0.048).abs() < 1e-12);
        // 2 R_min asin(w / R_min) = 96 mm x asin(0.46875) = 46.836 mm.
        assert!((r.s_ex - 0.046_836).abs() < 1e-6, "{}", r.s_ex);
        assert!((r.alpha_min.to_degrees() - 145.3).abs() < 0.1, "{}", r.alpha_min.to_degrees());
    }

    #[test]
    fn one_arc_fast_equals_plain() {
        let r = rule();
        let kmax = RobotParams::ucsb2021().max_curvature();
        let mut hits = 0;
        for i in 0..=400 {
            for j in 1..=120 {
                let k = kmax * (i as f64 / 200.0 - 1.0);
                let l = 0.6 * j as f64 / 120.0;
                let a = Arc { bend: k * l, length: l };
                let plain = arc_self_collides_plain(&r, a, 0.005);
                assert_eq!(arc_self_collides(&r, a, 0.005), plain, "k {k} l {l}");
                hits += plain as u32;
            }
        }
        assert!(hits > 1000, "{hits}");
    }

    #[test]
    fn wide_bodies_are_refused() {
        let mut p = RobotParams::ucsb2021();
        p.half_width = Some(0.049);
        assert_eq!(SelfRule::new(&p).unwrap_err().field, "body.half_width");
    }

    #[test]
    fn a_coil_collides_a_hook_does_not() {
        let r = rule();
        let kappa = 1.0 / 0.05;
        // Three quarters of a turn: the ends are 70 mm apart, more than 2 w.
        let hook = Arc { bend: 1.5 * core::f64::consts::PI, length: 1.5 * core::f64::consts::PI / kappa };
        assert!(!arc_self_collides(&r, hook, 0.005));
        assert!(!chain_self_collides(&r, &[hook], 0.005));
        // A full turn and a bit: the end comes back to the start.
        let coil = Arc { bend: 2.1 * core::f64::consts::PI, length: 2.1 * core::f64::consts::PI / kappa };
        assert!(arc_self_collides(&r, coil, 0.005));
        assert!(chain_self_collides(&r, &[coil], 0.005));
    }

    /// The screen's verdict equals the plain rule on the cross pairs for
    /// random two-arc bodies.
    #[test]
    fn screen_agrees_with_the_plain_rule() {
        let r = rule();
        let kmax = RobotParams::ucsb2021().max_curvature();
        let mut seed = 0x9e37_79b9_7f4a_7c15u64;
        let mut rnd = || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            (seed >> 11) as f64 / (1u64 << 53) as f64
        };
        let mut disagreements = 0;
        let mut collided = 0;
        for _ in 0..20000 {
            let k1 = kmax * (2.0 * rnd() - 1.0);
            let l1 = 0.6 * rnd();
            let k2 = kmax * (2.0 * rnd() - 1.0);
            let l2 = (0.6 - l1) * rnd();
            let a1 = Arc { bend: k1 * l1, length: l1 };
            let a2 = Arc { bend: k2 * l2, length: l2 };
            if arc_self_collides(&r, a1, 0.005) {
                continue; // rejected before any second arc is tried
            }
            let mut body = Body::new();
            body.push(Pose::BASE, a1, 0.005);
            let pose = advance(Pose::BASE, &a1);
            let mut screen = SelfScreen::default();
            screen.reset(&r, &body, pose, k2, l2);
            let fast = !screen.clear(l2, 0.005);
            // Plain: cross pairs only (each arc on its own is tested apart;
            // the second arc's first point is the first arc's last).
            let pts = chain_points(&[a1, a2], 0.005);
            let n1 = body.points.len();
            let plain = pts[..n1]
                .iter()
                .any(|a| pts[n1..].iter().any(|b| r.pair_collides(a.s, b.s, a.p.distance_squared(b.p))));
            collided += plain as u32;
            disagreements += (fast != plain) as u32;
        }
        assert!(collided > 100, "too few collisions to test: {collided}");
        assert_eq!(disagreements, 0);
    }
}
