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
use crate::math::{Point2, Pose, floor_to_i64, sin_cos};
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

/// The rule over a chain of arcs from the base, by the screens the engines
/// use: every arc against itself ([`arc_self_collides`]) and against the
/// body before it ([`SelfScreen`]). The same verdict as
/// [`chain_self_collides`] (the tests compare them), in time about linear
/// in the number of points rather than quadratic, so the planner checks
/// its 1 mm bodies with it.
pub fn chain_self_collides_screened(rule: &SelfRule, arcs: &[Arc], spacing: f64) -> bool {
    let mut body = Body::new();
    let mut screen = SelfScreen::default();
    let mut pose = Pose::BASE;
    for arc in arcs {
        if arc_self_collides(rule, *arc, spacing) {
            return true;
        }
        if !body.points.is_empty() {
            screen.reset(rule, &body, pose, arc.curvature(), arc.length, spacing);
            if !screen.clear(arc.length, spacing) {
                return true;
            }
        }
        body.push(pose, *arc, spacing);
        pose = advance(pose, arc);
    }
    false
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
///
/// Work is split in two: [`SelfScreen::prepare`] does everything that does
/// not depend on the new arc's curvature once per pose (the body points in
/// the pose's frame, their distance and arc-length activation, and a filter
/// by the longest arc and largest turn to come), and [`SelfScreen::screen`]
/// then finds the intervals for one curvature from the few points left.
/// [`SelfScreen::reset`] is the two in one.
#[derive(Clone, Debug, Default)]
pub struct SelfScreen {
    /// Forbidden open intervals (lo, hi) of arc length t along the new arc,
    /// one per nearby earlier point and turn, unsorted.
    intervals: Vec<(f64, f64)>,
    /// The smallest `lo`: arcs shorter than this are clear.
    clear_below: f64,
    /// Arcs at least this long have a sample point in a forbidden interval.
    blocked_from: f64,
    /// The prepared body points that some arc of the block may reach, in
    /// body order.
    near: Vec<Near>,
    /// With rows ([`SelfScreen::prepare_rows`]): the blocks of
    /// [`BLOCK_ROWS`] rows, and for each the indices into `near` of the
    /// points some arc of its rows may reach, in body order (`members`).
    blocks: Vec<Block>,
    members: Vec<u32>,
    /// The body's heading range and the pose's heading.
    headings: (f64, f64),
    phi: f64,
    /// The sample spacing of the new arcs.
    spacing: f64,
    /// The longest arc `prepare` was told of (a debugging check).
    max_len: f64,
    /// Scratch of `screen`: the points that pass the cheap tests (position
    /// in the arc's frame, mirrored to kappa > 0, and t0), then their circle
    /// quantities.
    cand: Vec<(f64, f64, f64)>,
    circ: Vec<Circ>,
    /// Scratch of `push_circle`: stretches known to lie inside forbidden
    /// intervals.
    inner: Vec<(f64, f64)>,
}

/// A candidate point against the new arc's circle (see
/// `SelfScreen::push_circle`): q relative to the centre (x negated), the
/// squared-distance margin, sin^2 of the half window, and its approximate
/// window.
#[derive(Clone, Copy, Debug, Default)]
struct Circ {
    ex: f64,
    ey: f64,
    inside: f64,
    sin2: f64,
    /// Half the approximate window's length, 2 r asin(sqrt(sin2)) to
    /// within 2e-7 r.
    half: f64,
    /// The approximate middle of the window of the first turn that can
    /// meet [t0, len].
    mid: f64,
    /// Where its first approximate window starts (infinite without one).
    first: f64,
}

/// What the circle quantities of every candidate of one screen share:
/// the circle's radius r and turn 2 pi r (with its reciprocal), lim, and
/// the bound on the approximate windows' error.
#[derive(Clone, Copy, Debug)]
struct CircK {
    r: f64,
    lim: f64,
    period: f64,
    inv_p: f64,
    err: f64,
}

/// A body point as [`SelfScreen::screen`] needs it: everything about it
/// that does not depend on the new arc's curvature.
#[derive(Clone, Copy, Debug)]
struct Near {
    /// Position in the new arc's frame (start at the origin heading +y).
    local: Point2,
    /// Squared distance from the pose, and the distance plus lim as the
    /// chord test takes it.
    d2: f64,
    gap: Gap,
    /// Arc-length activation: the new arc's points closer than this along
    /// it are less than pi R_min from this point along the body.
    t0: f64,
    /// The smallest `t0` of this and every later point.
    t0_rest: f64,
    /// The curvatures whose circle from the pose passes within lim of the
    /// point lie in (k_lo, k_hi), slightly widened (every curvature when
    /// the point is within lim of the pose).
    k_lo: f64,
    k_hi: f64,
    /// Whether the body from here to its end already turns through
    /// alpha_min (then no turn of the new arc is needed).
    wide: bool,
    /// The turn the new arc needs to reach alpha_min: kappa t >= need_pos
    /// for kappa > 0, -kappa t >= need_neg for kappa < 0.
    need_pos: f64,
    need_neg: f64,
}

/// Rows per block of a screen prepared with rows
/// ([`SelfScreen::prepare_rows`]): the points that no arc of a block's rows
/// can reach are dropped once per pose, not once per row. Eight rows span
/// 0.1 of the curvature range at the default 81 fractions, narrow against
/// the curvature window of most points. (Measured on the one-lock free-space
/// run, medians of 11 alternating pairs: 4 rows per block 1 % slower,
/// 16 rows 4 % slower.)
pub const BLOCK_ROWS: usize = 8;

/// What a block of rows of a prepared screen spans.
#[derive(Clone, Copy, Debug)]
struct Block {
    /// The smallest and largest curvature of its rows.
    k_min: f64,
    k_max: f64,
    /// Its longest arc (neutral length).
    len: f64,
    /// The largest turn kappa len of its rows with kappa > 0, and of
    /// -kappa len of those with kappa < 0 (0 if none).
    pos_turn: f64,
    neg_turn: f64,
    /// Its members, `members[start..end]`.
    start: u32,
    end: u32,
}

/// Pairs closer than pi R_min along the body never collide (Schur; the
/// chord there is at least 2 w, and the rule needs 2 w - 1 nm), so that, not
/// s_ex, is where a point becomes active.
#[inline]
fn apart(rule: &SelfRule) -> f64 {
    (core::f64::consts::PI * rule.r_min - EDGE).max(rule.s_ex - EDGE)
}

impl SelfScreen {
    /// Screen the arc of curvature `kappa` and neutral length up to `len`
    /// starting at `pose` (the end of `body`) against `body`, for arcs
    /// sampled every `spacing` ([`SelfScreen::prepare`] then
    /// [`SelfScreen::screen`]).
    pub fn reset(&mut self, rule: &SelfRule, body: &Body, pose: Pose, kappa: f64, len: f64, spacing: f64) {
        self.prepare(rule, body, pose, len, f64::INFINITY, spacing);
        self.screen(rule, kappa, len);
    }

    /// Prepare to screen arcs from `pose` (the end of `body`) against
    /// `body`: every later [`SelfScreen::screen`] must have a neutral length
    /// at most `max_len` and a turn |kappa len| at most `max_turn`, and its
    /// arcs are sampled every `spacing`.
    pub fn prepare(&mut self, rule: &SelfRule, body: &Body, pose: Pose, max_len: f64, max_turn: f64, spacing: f64) {
        self.near.clear();
        self.headings = body.headings;
        self.phi = pose.phi;
        self.spacing = spacing;
        self.max_len = max_len;
        let lim = rule.two_w - EDGE;
        let reach = max_len + lim;
        let apart = apart(rule);
        // A hair of slack: `screen` compares need / kappa with len, this
        // compares need with kappa len.
        let turn = max_turn * (1.0 + 1e-9) + 1e-12;
        let (s, c) = sin_cos(pose.phi);
        for (bp, &(slo, shi)) in body.points.iter().zip(&body.suffix) {
            let t0 = (bp.s + apart - body.s_end).max(0.0);
            if t0 > max_len {
                // Arc lengths do not decrease along the body: nor does t0
                // (up to a rounding at a segment's end, so go on).
                continue;
            }
            let wide = shi - slo >= rule.alpha_min;
            let need_pos = slo + rule.alpha_min - pose.phi;
            let need_neg = pose.phi - (shi - rule.alpha_min);
            if !wide && need_pos.min(need_neg) > turn {
                continue; // no arc of the block turns enough
            }
            let d = Point2::new(bp.p.x - pose.x, bp.p.y - pose.y);
            let d2 = d.x * d.x + d.y * d.y;
            // An arc is no shorter than its chord: a point this far is never
            // within lim of an arc of at most max_len.
            if d2 >= reach * reach {
                continue;
            }
            // In the arc's own frame: it starts at the origin heading +y and
            // curves toward +x for kappa > 0 (the frame of `Arc::point_at`).
            let local = Point2::new(c * d.x - s * d.y, s * d.x + c * d.y);
            let (k_lo, k_hi) = ring(local, d2, lim);
            self.near.push(Near {
                local,
                d2,
                gap: Gap::new(libm::sqrt(d2) + lim),
                t0,
                t0_rest: t0,
                k_lo,
                k_hi,
                wide,
                need_pos,
                need_neg,
            });
        }
        let mut rest = f64::INFINITY;
        for n in self.near.iter_mut().rev() {
            rest = rest.min(n.t0);
            n.t0_rest = rest;
        }
    }

    /// Prepare to screen the arcs of `rows` from `pose` (the end of `body`)
    /// against `body`: row r has curvature `rows[r].0` and arcs of neutral
    /// length at most `rows[r].1`, sampled every `spacing`. Then
    /// [`SelfScreen::screen_row`] screens a row with only the points some
    /// arc of its block of [`BLOCK_ROWS`] rows may reach, found here once
    /// by the tests `screen` makes per point (distance, arc-length
    /// activation, turn, curvature window and chord) taken over the
    /// block's curvature range and longest arc; every test is monotone in
    /// those, so a point dropped for the block is dropped for each of its
    /// rows, and the intervals are the ones `screen` finds.
    pub fn prepare_rows<I>(&mut self, rule: &SelfRule, body: &Body, pose: Pose, rows: I, spacing: f64)
    where
        I: Iterator<Item = (f64, f64)> + Clone,
    {
        let (mut max_len, mut max_turn) = (0.0f64, 0.0f64);
        for (kappa, len) in rows.clone() {
            max_len = max_len.max(len);
            max_turn = max_turn.max((kappa * len).abs());
        }
        self.prepare(rule, body, pose, max_len, max_turn, spacing);
        self.blocks.clear();
        self.members.clear();
        let mut rows = rows.peekable();
        while rows.peek().is_some() {
            let mut b = Block {
                k_min: f64::INFINITY,
                k_max: f64::NEG_INFINITY,
                len: 0.0,
                pos_turn: 0.0,
                neg_turn: 0.0,
                start: self.members.len() as u32,
                end: 0,
            };
            for (kappa, len) in rows.by_ref().take(BLOCK_ROWS) {
                b.k_min = b.k_min.min(kappa);
                b.k_max = b.k_max.max(kappa);
                b.len = b.len.max(len);
                if kappa > 0.0 {
                    b.pos_turn = b.pos_turn.max(kappa * len);
                } else if kappa < 0.0 {
                    b.neg_turn = b.neg_turn.max(-kappa * len);
                }
            }
            self.fill_block(rule, &b);
            b.end = self.members.len() as u32;
            self.blocks.push(b);
        }
    }

    /// Push the points some arc of block `b` may reach onto `members`.
    fn fill_block(&mut self, rule: &SelfRule, b: &Block) {
        // The bounds `screen` uses, at their loosest over the block: each
        // grows with len and |kappa| (the chord's a with |kappa|, its
        // turn - a shrinks), so a point dropped here is dropped for every
        // row of the block.
        let lim = rule.two_w - EDGE;
        let k_abs = b.k_max.abs().max(b.k_min.abs());
        let ring_ok = k_abs * lim < 1.0 - 1e-9;
        let (pos_hi, neg_hi) = (b.pos_turn * (1.0 + 1e-12), b.neg_turn * (1.0 + 1e-12));
        let reach = b.len + lim;
        let far = Chord::new(k_abs);
        // A row's t0 is at least need / |kappa| (`screen` multiplies by
        // 1 / |kappa|, and the rounded product only grows with it): at
        // least need_pos / k_max over the rows with kappa > 0, and
        // need_neg / -k_min over those with kappa < 0; straight rows take
        // no point that is not wide.
        let inv_pos = if b.k_max > 0.0 { 1.0 / b.k_max } else { f64::NAN };
        let inv_neg = if b.k_min < 0.0 { 1.0 / -b.k_min } else { f64::NAN };
        for (i, n) in self.near.iter().enumerate() {
            // As in `screen`: t0 and need only grow along the body.
            if n.t0_rest > b.len || (!n.wide && n.need_pos > pos_hi && n.need_neg > neg_hi) {
                break;
            }
            // (f64::min ignores the NaN of a sign no row has.)
            let t0 = if n.wide { n.t0 } else { n.t0.max((n.need_pos * inv_pos).min(n.need_neg * inv_neg)) };
            let missed = ring_ok && !(b.k_max > n.k_lo && b.k_min < n.k_hi);
            if missed || t0 > b.len || n.d2 >= reach * reach || far.keeps_away(n.gap, t0, b.len) {
                continue;
            }
            self.members.push(i as u32);
        }
    }

    /// Screen the arc of curvature `kappa` and neutral length up to `len`
    /// (within the bounds given to [`SelfScreen::prepare`]).
    pub fn screen(&mut self, rule: &SelfRule, kappa: f64, len: f64) {
        debug_assert!(len <= self.max_len);
        let near = core::mem::take(&mut self.near);
        self.screen_points(rule, kappa, len, near.iter());
        self.near = near;
    }

    /// Screen the arcs of row `row` of those given to
    /// [`SelfScreen::prepare_rows`], of curvature `kappa` (the row's) and
    /// neutral length up to `len` (at most the row's): the same intervals
    /// as [`SelfScreen::screen`], from the points of the row's block.
    pub fn screen_row(&mut self, rule: &SelfRule, row: usize, kappa: f64, len: f64) {
        let b = self.blocks[row / BLOCK_ROWS];
        debug_assert!(len <= b.len && kappa >= b.k_min && kappa <= b.k_max);
        let near = core::mem::take(&mut self.near);
        let members = core::mem::take(&mut self.members);
        let points = members[b.start as usize..b.end as usize].iter().map(|&i| &near[i as usize]);
        self.screen_points(rule, kappa, len, points);
        self.near = near;
        self.members = members;
    }

    /// [`SelfScreen::screen`] over `points` (prepared points, in body
    /// order, that include every one some arc of the screen may reach).
    #[inline(always)]
    fn screen_points<'n>(&mut self, rule: &SelfRule, kappa: f64, len: f64, points: impl Iterator<Item = &'n Near>) {
        let mut points = points.peekable();
        self.intervals.clear();
        self.clear_below = f64::INFINITY;
        self.blocked_from = f64::INFINITY;
        let turn = kappa * len;
        let (h_lo, h_hi) = self.headings;
        let phi = self.phi;
        let lo = h_lo.min(phi).min(phi + turn);
        let hi = h_hi.max(phi).max(phi + turn);
        if points.peek().is_none() || !rule.may_collide(hi - lo) {
            return;
        }
        let lim = rule.two_w - EDGE;
        let reach = len + lim;
        let mut bounds = None;
        let far = Chord::new(kappa);
        // The ring test holds for circles of radius above lim only.
        let ring_ok = kappa.abs() * lim < 1.0 - 1e-9;
        // need / kappa > len for every need above this (rounding included).
        let turn_hi = kappa.abs() * len * (1.0 + 1e-12);
        let inv_k = 1.0 / kappa.abs();
        for n in points {
            // The body must also turn through alpha_min between the two
            // points; the new arc's headings run monotonically from phi.
            // Along the body the heading range from a point to the end only
            // shrinks, so `need` only grows: once it or every later t0 is past
            // len, no later point is active either.
            let need_hi = !n.wide
                && (kappa == 0.0 || (kappa > 0.0 && n.need_pos > turn_hi) || (kappa < 0.0 && n.need_neg > turn_hi));
            if n.t0_rest > len || need_hi {
                break;
            }
            if ring_ok && !(kappa > n.k_lo && kappa < n.k_hi) {
                continue; // the whole circle stays farther than lim
            }
            // (By a product, not a quotient: t0 only needs to be a lower
            // bound, and pairs this close to it are 1e-9 rad short of
            // alpha_min, far from colliding.)
            let need = if n.wide {
                f64::NEG_INFINITY
            } else if kappa > 0.0 {
                n.need_pos * inv_k
            } else if kappa < 0.0 {
                n.need_neg * inv_k
            } else {
                f64::INFINITY
            };
            let t0 = n.t0.max(need);
            if t0 > len || n.d2 >= reach * reach {
                continue;
            }
            let local = n.local;
            let [bx0, bx1, by0, by1] = *bounds.get_or_insert_with(|| {
                let [bx0, bx1, by0, by1] = arc_bounds(kappa, len);
                [bx0 - lim, bx1 + lim, by0 - lim, by1 + lim]
            });
            if local.x < bx0 || local.x > bx1 || local.y < by0 || local.y > by1 {
                continue; // farther than lim from the arc's bounding box
            }
            if far.keeps_away(n.gap, t0, len) {
                continue;
            }
            if kappa == 0.0 {
                self.push_line(local, lim, t0, len);
            } else {
                self.cand.push((if kappa > 0.0 { local.x } else { -local.x }, local.y, t0));
            }
        }
        let mut blocked = f64::INFINITY;
        if !self.cand.is_empty() {
            blocked = self.push_circle(kappa, lim, len);
        }
        let mut below = f64::INFINITY;
        // An open interval wider than the sample step inside [0, ell] holds a
        // sample point of every arc of neutral length ell: every arc reaching
        // past its end collides.
        let wide = self.wide();
        for &(a, b) in &self.intervals {
            below = below.min(a);
            if b - a > wide {
                blocked = blocked.min(a + wide);
            }
        }
        self.clear_below = below;
        self.blocked_from = blocked;
    }

    /// Push the open interval (a, b) clipped to start at t0, if it meets
    /// [t0, len]. Clip the low end only: a point at t = len is a sample
    /// point, and clipping the open interval there would drop it.
    #[inline]
    fn push(&mut self, a: f64, b: f64, t0: f64, len: f64) {
        let a = a.max(t0);
        if a < b && a <= len {
            self.intervals.push((a, b));
        }
    }

    /// The open t-intervals in [t0, len] where the straight arc (the line
    /// x = 0) is within `lim` of `q`.
    fn push_line(&mut self, q: Point2, lim: f64, t0: f64, len: f64) {
        let h2 = q.x * q.x;
        if h2 < lim * lim {
            let half = libm::sqrt(lim * lim - h2);
            self.push(q.y - half, q.y + half, t0, len);
        }
    }

    /// The open t-intervals in [t0, len] where the arc of curvature `kappa`
    /// (not 0) is within `lim` of each candidate point, emptying the
    /// candidates; returns an upper bound of where the arcs are blocked (see
    /// [`SelfScreen::blocked_from`]), from the approximate windows.
    ///
    /// Circle of radius R about (R, 0) (kappa > 0; mirrored for kappa < 0).
    /// The point at t is at angle a = |kappa| t from the start, seen from the
    /// centre, and |p(a) - q|^2 = (R - D)^2 + 4 R D sin^2((a - aq)/2) with
    /// D = |q - centre| and aq the angle of q. Written so that nothing
    /// cancels when R is huge (nearly straight arcs).
    ///
    /// Three passes: the arithmetic of every candidate, in a loop without
    /// branches so the square roots and divisions of different points
    /// overlap; the windows of each, from an approximate angle and half
    /// width with a bound on their error (no `asin`, no `atan2`); and the
    /// exact windows of only the candidates whose approximate windows start
    /// before the arcs are blocked anyway ([`covered_from`] on the stretches
    /// the approximate windows surely cover). A window that starts at or
    /// after that point can only hold sample points of arcs that reach past
    /// it, which are blocked, so dropping it changes no verdict
    /// ([`SelfScreen::clear`] says so first), nor the smallest start.
    fn push_circle(&mut self, kappa: f64, lim: f64, len: f64) -> f64 {
        use core::f64::consts::PI;
        let r = 1.0 / kappa.abs();
        let period = 2.0 * PI * r;
        // The approximate angles are within 1e-7 rad (3e-7 for centre plus
        // twice the half angle); the rest is rounding.
        let k = CircK { r, lim, period, inv_p: 1.0 / period, err: r * 1e-6 + 1e-11 * (1.0 + len + period) };
        let err = k.err;
        let mut circ = core::mem::take(&mut self.circ);
        circ.clear();
        circ_into(&k, &self.cand, &mut circ);
        let wide = self.wide();
        let mut inner = core::mem::take(&mut self.inner);
        inner.clear();
        let cand = core::mem::take(&mut self.cand);
        for (&(_, _, t0), c) in cand.iter().zip(circ.iter_mut()) {
            if c.inside <= 0.0 {
                continue;
            }
            if c.sin2 >= 1.0 {
                self.push(t0, len, t0, len);
                inner.push((t0, len));
                continue;
            }
            let (half, mut mid) = (c.half, c.mid);
            if !(half.is_finite() && mid.is_finite() && err.is_finite()) {
                c.first = f64::NEG_INFINITY; // no bound: exact
                continue;
            }
            // Every turn whose window can meet [t0, len], from `mid`'s (see
            // `circ_one`), one turn after another (the sums' rounding is far
            // below err).
            if mid - half - err > len {
                continue;
            }
            c.first = (mid - half - err).max(t0);
            loop {
                // The exact window holds (lo, hi), and is kept if lo is
                // before the point where the arcs are blocked. (A window
                // ending before t0 has hi < t0 <= lo.)
                let (lo, hi) = ((mid - half + err).max(t0), mid + half - err);
                if lo <= len && lo < hi {
                    inner.push((lo, hi));
                }
                mid += period;
                if mid - half - err > len {
                    break;
                }
            }
        }
        let blocked = covered_from(&mut inner, wide);
        self.inner = inner;
        for (&(_, _, t0), c) in cand.iter().zip(&circ) {
            if c.first >= blocked {
                continue;
            }
            let half = 2.0 * libm::asin(libm::sqrt(c.sin2.clamp(0.0, 1.0))) * r;
            let aq = libm::atan2(c.ey, c.ex); // 0 at the start point, increasing with t
            let centre = if aq < 0.0 { aq + 2.0 * PI } else { aq } * r;
            // Every turn whose window can meet [t0, len].
            let mut m = floor_to_i64((t0 - centre - half) / period) as f64;
            loop {
                let mid = centre + m * period;
                if mid - half > len {
                    break;
                }
                self.push(mid - half, mid + half, t0, len);
                m += 1.0;
            }
        }
        self.cand = cand;
        self.cand.clear();
        self.circ = circ;
        blocked
    }

    /// A forbidden open interval (a, b) with b - a above this holds a
    /// sample point of every arc of neutral length at least a + this: the
    /// stretch (a, a + spacing (1 + 1e-6)) is then inside the arc and wider
    /// than its sample step (at most `spacing`, up to a rounding far below
    /// the 1e-6 and the 2 pm).
    #[inline]
    fn wide(&self) -> f64 {
        self.spacing * (1.0 + 1e-6) + 2e-12
    }

    /// Arcs of this screen shorter than this neutral length are clear.
    #[inline]
    pub fn clear_below(&self) -> f64 {
        self.clear_below
    }

    /// Arcs of this screen at least this long (neutral length) are not
    /// clear: a forbidden interval wider than the sample step lies inside
    /// them.
    #[inline]
    pub fn blocked_from(&self) -> f64 {
        self.blocked_from
    }

    /// Whether the arc of neutral length `ell` (sampled at
    /// `t = ell q / Q`, Q = [`sample_intervals`]) keeps every sample point
    /// out of the forbidden intervals.
    pub fn clear(&self, ell: f64, spacing: f64) -> bool {
        if ell <= self.clear_below {
            // Every sample point has t <= ell <= every interval's open lo.
            return true;
        }
        if ell >= self.blocked_from {
            // (Forbidden intervals that start past this are not kept.)
            return false;
        }
        let q_max = sample_intervals(ell, spacing) as f64;
        let step = ell / q_max;
        self.intervals.iter().all(|&(a, b)| {
            // Is there an integer q in [0, Q] with a < ell q / Q < b?
            // Candidates next to a; confirm with the same arithmetic as the
            // sample points.
            let first = (floor_to_i64(a / step) as f64).max(0.0);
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

/// The circle quantities of the candidate `(qx, qy, t0)` (mirrored to
/// kappa > 0) against the circle of radius `k.r` about (r, 0) (see
/// `SelfScreen::push_circle`).
///
/// `mid` is the middle of the approximate window of the turn after the
/// floor's: the turn m of the floor has m p <= t0 - centre - half - err up
/// to the rounding of the floor's argument (a few ulps of a turn), so its
/// window, err included, ends before t0 but for those ulps, and its exact
/// window, within the approximate one widened by the angles' error
/// (3e-7 r), far less than err, ends before t0: it holds no point of
/// [t0, len], and every earlier turn ends sooner. The argument is clamped
/// to 1e9 turns either way (a turn is at least 2 pi R_min, and t0 is at
/// most the robot's length), so that two-lane arithmetic can take its floor
/// in 32 bits.
#[inline(always)]
fn circ_one(k: &CircK, (qx, qy, t0): (f64, f64, f64)) -> Circ {
    use core::f64::consts::PI;
    let (r, lim) = (k.r, k.lim);
    let (ex, ey) = (r - qx, qy); // q relative to the centre, x negated
    let dist = libm::sqrt(ex * ex + ey * ey);
    let r_minus_d = (qx * (2.0 * r - qx) - qy * qy) / (r + dist);
    let inside = lim * lim - r_minus_d * r_minus_d;
    let sin2 = inside / (4.0 * r * dist);
    let aq = atan2_approx(ey, ex);
    let half = 2.0 * asin_sqrt_approx(sin2) * r;
    let centre = if aq < 0.0 { aq + 2.0 * PI } else { aq } * r;
    let turns = ((t0 - centre - half - k.err) * k.inv_p).clamp(-1e9, 1e9);
    let mid = centre + (floor_to_i64(turns) as f64 + 1.0) * k.period;
    Circ { ex, ey, inside, sin2, half, mid, first: f64::INFINITY }
}

/// [`circ_one`] of every candidate, appended to `out`.
#[cfg(not(all(target_arch = "x86_64", target_feature = "sse2")))]
fn circ_into(k: &CircK, cand: &[(f64, f64, f64)], out: &mut Vec<Circ>) {
    out.extend(cand.iter().map(|&c| circ_one(k, c)));
}

/// [`circ_one`] of every candidate, appended to `out`, two at a time in
/// the two lanes of SSE2 registers: every operation is the scalar one's
/// (IEEE, correctly rounded, in the same order; min and max differ from
/// `f64::min` and `max` only for NaN, which the operands here are not, and
/// the clamp keeps a NaN a NaN; the floor of a value within 1e9 is exact in
/// 32 bits as in 64), so the results are the same bits (tested).
#[cfg(all(target_arch = "x86_64", target_feature = "sse2"))]
fn circ_into(k: &CircK, cand: &[(f64, f64, f64)], out: &mut Vec<Circ>) {
    // SAFETY: the intrinsics need SSE2, which the cfg above requires of the
    // target this is compiled for; the only memory they touch is `out`'s,
    // through `Vec::push`.
    unsafe { sse2::circ_into(k, cand, out) }
}

#[cfg(all(target_arch = "x86_64", target_feature = "sse2"))]
mod sse2 {
    use super::{ATAN_UNIT, Circ, CircK};
    use alloc::vec::Vec;
    use core::arch::x86_64::*;
    use core::f64::consts::{FRAC_PI_2, PI};

    /// Lane `i` of `v`.
    #[target_feature(enable = "sse2")]
    fn lane(v: __m128d, i: usize) -> f64 {
        _mm_cvtsd_f64(if i == 0 { v } else { _mm_unpackhi_pd(v, v) })
    }

    /// `if mask { t } else { f }` lane by lane.
    #[target_feature(enable = "sse2")]
    fn select(mask: __m128d, t: __m128d, f: __m128d) -> __m128d {
        _mm_or_pd(_mm_and_pd(mask, t), _mm_andnot_pd(mask, f))
    }

    /// `atan_unit` lane by lane (the same coefficients, the same order).
    #[target_feature(enable = "sse2")]
    fn atan_unit(a: __m128d) -> __m128d {
        let z = _mm_mul_pd(a, a);
        let mut p = _mm_set1_pd(ATAN_UNIT[0]);
        for &k in &ATAN_UNIT[1..] {
            p = _mm_add_pd(_mm_set1_pd(k), _mm_mul_pd(z, p));
        }
        _mm_mul_pd(a, p)
    }

    #[target_feature(enable = "sse2")]
    pub(super) fn circ_into(k: &CircK, cand: &[(f64, f64, f64)], out: &mut Vec<Circ>) {
        out.reserve(cand.len());
        let mut pairs = cand.chunks_exact(2);
        for p in &mut pairs {
            let [a, b] = circ_pair(k, p[0], p[1]);
            out.push(a);
            out.push(b);
        }
        out.extend(pairs.remainder().iter().map(|&c| super::circ_one(k, c)));
    }

    /// Two candidates in the two lanes.
    #[target_feature(enable = "sse2")]
    #[inline]
    fn circ_pair(k: &CircK, a: (f64, f64, f64), b: (f64, f64, f64)) -> [Circ; 2] {
        let (qx, qy, t0) = (_mm_set_pd(b.0, a.0), _mm_set_pd(b.1, a.1), _mm_set_pd(b.2, a.2));
        let (r, lim) = (k.r, k.lim);
        let rv = _mm_set1_pd(r);
        let (zero, one) = (_mm_setzero_pd(), _mm_set1_pd(1.0));
        let sign = _mm_set1_pd(-0.0);
        let ex = _mm_sub_pd(rv, qx);
        let ey = qy;
        let dist = _mm_sqrt_pd(_mm_add_pd(_mm_mul_pd(ex, ex), _mm_mul_pd(ey, ey)));
        let num = _mm_sub_pd(_mm_mul_pd(qx, _mm_sub_pd(_mm_set1_pd(2.0 * r), qx)), _mm_mul_pd(qy, qy));
        let r_minus_d = _mm_div_pd(num, _mm_add_pd(rv, dist));
        let inside = _mm_sub_pd(_mm_set1_pd(lim * lim), _mm_mul_pd(r_minus_d, r_minus_d));
        let sin2 = _mm_div_pd(inside, _mm_mul_pd(_mm_set1_pd(4.0 * r), dist));
        // atan2_approx(ey, ex)
        let (ax, ay) = (_mm_andnot_pd(sign, ex), _mm_andnot_pd(sign, ey));
        let mut aq = atan_unit(_mm_div_pd(_mm_min_pd(ax, ay), _mm_max_pd(ax, ay)));
        aq = select(_mm_cmpgt_pd(ay, ax), _mm_sub_pd(_mm_set1_pd(FRAC_PI_2), aq), aq);
        aq = select(_mm_cmplt_pd(ex, zero), _mm_sub_pd(_mm_set1_pd(PI), aq), aq);
        aq = _mm_xor_pd(aq, _mm_and_pd(_mm_cmplt_pd(ey, zero), sign));
        // asin_sqrt_approx(sin2): the clamp with the operand order that
        // returns a NaN operand (the second).
        let s = _mm_max_pd(zero, _mm_min_pd(one, sin2));
        let c = _mm_sub_pd(one, s);
        let p = atan_unit(_mm_sqrt_pd(_mm_div_pd(_mm_min_pd(s, c), _mm_max_pd(s, c))));
        let hq = select(_mm_cmpgt_pd(s, c), _mm_sub_pd(_mm_set1_pd(FRAC_PI_2), p), p);
        let half = _mm_mul_pd(_mm_mul_pd(_mm_set1_pd(2.0), hq), rv);
        let wrapped = select(_mm_cmplt_pd(aq, zero), _mm_add_pd(aq, _mm_set1_pd(2.0 * PI)), aq);
        let centre = _mm_mul_pd(wrapped, rv);
        let err = _mm_set1_pd(k.err);
        let turns = _mm_mul_pd(_mm_sub_pd(_mm_sub_pd(_mm_sub_pd(t0, centre), half), err), _mm_set1_pd(k.inv_p));
        let turns = _mm_max_pd(_mm_set1_pd(-1e9), _mm_min_pd(_mm_set1_pd(1e9), turns));
        // floor: truncate, then one less where that rounded up.
        let trunc = _mm_cvtepi32_pd(_mm_cvttpd_epi32(turns));
        let floor = _mm_sub_pd(trunc, _mm_and_pd(_mm_cmplt_pd(turns, trunc), one));
        let mid = _mm_add_pd(centre, _mm_mul_pd(_mm_add_pd(floor, one), _mm_set1_pd(k.period)));
        let at = |i| Circ {
            ex: lane(ex, i),
            ey: lane(ey, i),
            inside: lane(inside, i),
            sin2: lane(sin2, i),
            half: lane(half, i),
            mid: lane(mid, i),
            first: f64::INFINITY,
        };
        [at(0), at(1)]
    }
}

/// Where arcs are blocked by `spans` (each inside a forbidden interval that
/// is kept): the union of overlapping open spans is an open stretch of
/// forbidden arc length, and a stretch (A, E) with E - A > `wide` blocks
/// every arc of neutral length at least A + `wide` (see
/// [`SelfScreen::wide`]). Infinite when none does.
fn covered_from(spans: &mut [(f64, f64)], wide: f64) -> f64 {
    spans.sort_unstable_by(|a, b| a.0.total_cmp(&b.0));
    let mut iter = spans.iter();
    let Some(&(mut a, mut e)) = iter.next() else { return f64::INFINITY };
    for &(lo, hi) in iter {
        if e - a > wide {
            break;
        }
        if lo < e {
            e = e.max(hi);
        } else {
            (a, e) = (lo, hi);
        }
    }
    if e - a > wide { a + wide } else { f64::INFINITY }
}

/// The curvatures kappa whose circle from the pose (through the origin,
/// tangent to +y) passes within `lim` of `q` (at squared distance `d2`
/// from the pose), as an open interval widened by a relative 1e-9.
///
/// For a circle of radius R > lim about (R, 0), |D - R| < lim with
/// D^2 = d2 - 2 R q.x + R^2 is (R - lim)^2 < D^2 < (R + lim)^2, that is
/// kappa (d2 - lim^2) within 2 (q.x -+ lim); kappa < 0 mirrors to the same
/// bounds and kappa = 0 (the line x = 0) is their limit, |q.x| < lim.
fn ring(q: Point2, d2: f64, lim: f64) -> (f64, f64) {
    let den = d2 - lim * lim;
    if den <= 1e-9 * lim * lim {
        return (f64::NEG_INFINITY, f64::INFINITY);
    }
    let lo = 2.0 * (q.x - lim) / den;
    let hi = 2.0 * (q.x + lim) / den;
    let pad = 1e-9 * (lo.abs() + hi.abs()) + 1e-12;
    (lo - pad, hi + pad)
}

/// The chord of the new arc from its start: `2 R sin(t / 2 R)` on a circle
/// of radius R, `t` on a straight line.
#[derive(Clone, Copy)]
struct Chord {
    /// kappa^2.
    k2: f64,
    /// One turn 2 pi R (infinite when straight).
    turn: f64,
}

/// A distance a [`Chord`] must reach, `gap` (plus 1 nm), with what its
/// test needs of it that does not depend on the curvature.
#[derive(Clone, Copy, Debug)]
struct Gap {
    /// gap + 1 nm, and (pi/2 - 1) / 4 of its cube.
    g: f64,
    cubic: f64,
}

impl Gap {
    fn new(gap: f64) -> Gap {
        let g = gap + 1e-9;
        Gap { g, cubic: (core::f64::consts::FRAC_PI_2 - 1.0) / 4.0 * g * g * g }
    }
}

impl Chord {
    fn new(kappa: f64) -> Chord {
        let k = kappa.abs();
        Chord { k2: k * k, turn: if k == 0.0 { f64::INFINITY } else { 2.0 * core::f64::consts::PI / k } }
    }

    /// Whether the chord is at least `gap` (plus 1 nm) for every t in
    /// `[t0, len]`: then a point at distance `gap - lim` from the start is
    /// farther than `lim` (by the 1 nm, far more than any rounding of the
    /// windows) from the arc there, by the triangle inequality.
    #[inline(always)]
    fn keeps_away(&self, gap: Gap, t0: f64, len: f64) -> bool {
        // With x = g / 2 R, 2 R sin(t / 2 R) >= g for t / 2 R in
        // [asin x, pi - asin x], and asin x <= x + (pi/2 - 1) x^3:
        // asin x - x = sum of c_k x^(2k+1), c_k > 0, so (asin x - x) / x^3
        // grows on [0, 1] to pi/2 - 1 at 1. So t >= a with
        // a = 2 R (x + (pi/2 - 1) x^3) = g + (pi/2 - 1) g^3 kappa^2 / 4
        // suffices (the relative 1e-12 and the 1 pm cover the rounding);
        // straight, a is g (plus the same pad) and `turn` infinite.
        let a = (gap.g + gap.cubic * self.k2) * (1.0 + 1e-12) + 1e-12;
        // No test of x >= 1 (a gap no chord reaches) is needed: then a
        // exceeds pi R, half a turn, so a <= t0 <= len <= turn - a cannot
        // hold, and for t0 > len the stretch is empty and the answer true
        // either way. (The test was a branch the points mispredicted: the
        // screen ran 1-3 % faster without it.)
        t0 >= a && len <= self.turn - a
    }
}

/// `atan2(y, x)` to within 1e-7 rad (Abramowitz and Stegun 4.4.49 on
/// [0, 1], error at most 2e-8, folded to the other octants); NaN when both
/// are zero.
#[inline(always)]
fn atan2_approx(y: f64, x: f64) -> f64 {
    use core::f64::consts::{FRAC_PI_2, PI};
    let (ax, ay) = (x.abs(), y.abs());
    let mut p = atan_unit(ax.min(ay) / ax.max(ay));
    if ay > ax {
        p = FRAC_PI_2 - p;
    }
    if x < 0.0 {
        p = PI - p;
    }
    if y < 0.0 { -p } else { p }
}

/// `asin(sqrt(s))` for `s` in [0, 1] (clamped there) to within 1e-7 rad,
/// as `atan(sqrt(s / (1 - s)))` by [`atan_unit`] folded at s = 1/2: one
/// square root and one division (`atan2_approx(sqrt s, sqrt(1 - s))` took
/// two roots); NaN for NaN.
#[inline(always)]
fn asin_sqrt_approx(s: f64) -> f64 {
    let s = s.clamp(0.0, 1.0);
    let c = 1.0 - s;
    let p = atan_unit(libm::sqrt(s.min(c) / s.max(c)));
    if s > c { core::f64::consts::FRAC_PI_2 - p } else { p }
}

/// The coefficients of [`atan_unit`]'s polynomial in a^2, highest power
/// first (Abramowitz and Stegun 4.4.49).
const ATAN_UNIT: [f64; 9] = [
    0.002_866_225_7,
    -0.016_165_736_7,
    0.042_909_613_8,
    -0.075_289_640_0,
    0.106_562_639_3,
    -0.142_088_994_4,
    0.199_935_508_5,
    -0.333_331_452_8,
    1.0,
];

/// `atan(a)` for `a` in [0, 1] to within 2e-8 rad: a times the polynomial
/// [`ATAN_UNIT`] in a^2, by Horner's rule.
#[inline(always)]
fn atan_unit(a: f64) -> f64 {
    let z = a * a;
    let mut p = ATAN_UNIT[0];
    for &k in &ATAN_UNIT[1..] {
        p = k + z * p;
    }
    a * p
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
        let mut rnd = rng(0x9e37_79b9_7f4a_7c15);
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
            screen.reset(&r, &body, pose, k2, l2, 0.005);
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

    #[test]
    fn screened_chains_agree_with_the_plain_rule() {
        let r = rule();
        let kmax = RobotParams::ucsb2021().max_curvature();
        let mut rnd = rng(0x51f1_5eed_0bad_cafe);
        let (mut collided, mut disagreements) = (0u32, 0u32);
        for i in 0..3000 {
            let n = 1 + i % 4;
            let mut left = 0.6;
            let arcs: Vec<Arc> = (0..n)
                .map(|_| {
                    let l = left * rnd();
                    left -= l;
                    // Some arcs empty, some straight, as plans have them.
                    let k = match (rnd() * 8.0) as u32 {
                        0 => 0.0,
                        1 => return Arc { bend: 0.0, length: 0.0 },
                        _ => kmax * (2.0 * rnd() - 1.0),
                    };
                    Arc { bend: k * l, length: l }
                })
                .collect();
            let spacing = if i % 3 == 0 { 0.001 } else { 0.005 };
            let plain = chain_self_collides(&r, &arcs, spacing);
            collided += plain as u32;
            disagreements += (plain != chain_self_collides_screened(&r, &arcs, spacing)) as u32;
        }
        assert!(collided > 100, "too few collisions to test: {collided}");
        assert_eq!(disagreements, 0);
    }

    use crate::math::xorshift_unit as rng;

    /// The plain rule on the pairs of a body point and a point of `arc`
    /// from `pose` (the body's end).
    fn cross_plain(r: &SelfRule, body: &Body, pose: Pose, arc: Arc) -> bool {
        let mut pts = Vec::new();
        push_arc_points(&mut pts, pose, body.s_end, arc, 0.005);
        body.points.iter().any(|a| pts.iter().any(|b| r.pair_collides(a.s, b.s, a.p.distance_squared(b.p))))
    }

    /// One preparation per pose, then many curvatures and lengths: every
    /// verdict, the clear-below length and the blocked-from length agree
    /// with the plain rule, for random bodies of one to three arcs.
    #[test]
    fn prepared_screens_agree_with_the_plain_rule() {
        let r = rule();
        let kmax = RobotParams::ucsb2021().max_curvature();
        let mut rnd = rng(0x2545_f491_4f6c_dd1d);
        let (mut checked, mut collided, mut blocked_hits) = (0u32, 0u32, 0u32);
        for _ in 0..1500 {
            let n_arcs = 1 + (rnd() * 3.0) as usize;
            let mut body = Body::new();
            let mut pose = Pose::BASE;
            let mut arcs = Vec::new();
            let mut used = 0.0;
            for _ in 0..n_arcs {
                // Often the same curvature as before (the body continues on
                // one circle), else a random one.
                let k = if !arcs.is_empty() && rnd() < 0.3 {
                    arcs.last().map(Arc::curvature).unwrap()
                } else {
                    kmax * (2.0 * rnd() - 1.0)
                };
                let l = (0.6 - used) * rnd() * 0.7;
                used += l;
                let a = Arc { bend: k * l, length: l };
                arcs.push(a);
                body.push(pose, a, 0.005);
                pose = advance(pose, &a);
            }
            if chain_self_collides(&r, &arcs, 0.005) {
                continue;
            }
            let max_len = 0.6 - used;
            let mut screen = SelfScreen::default();
            screen.prepare(&r, &body, pose, max_len, kmax * max_len, 0.005);
            for _ in 0..12 {
                let k = if rnd() < 0.2 { 0.0 } else { kmax * (2.0 * rnd() - 1.0) };
                let len = max_len * (0.3 + 0.7 * rnd());
                screen.screen(&r, k, len);
                for i in 1..=24 {
                    let ell = len * i as f64 / 24.0;
                    let plain = cross_plain(&r, &body, pose, Arc { bend: k * ell, length: ell });
                    assert_eq!(!screen.clear(ell, 0.005), plain, "k {k} ell {ell} arcs {arcs:?}");
                    if ell <= screen.clear_below() {
                        assert!(!plain);
                    }
                    if ell >= screen.blocked_from() {
                        assert!(plain, "blocked from {} but clear at {ell}", screen.blocked_from());
                        blocked_hits += 1;
                    }
                    checked += 1;
                    collided += plain as u32;
                }
            }
        }
        assert!(checked > 100_000 && collided > 5_000 && blocked_hits > 2_000, "{checked} {collided} {blocked_hits}");
    }

    /// The approximate angle is within its stated 1e-7 rad, in every octant.
    #[test]
    fn atan2_approx_is_within_its_bound() {
        let mut worst = 0.0f64;
        for i in 0..=200_000 {
            let a = -core::f64::consts::PI + 2.0 * core::f64::consts::PI * i as f64 / 200_000.0;
            for rad in [1e-9, 0.05, 3.0, 1e6] {
                let (y, x) = (rad * libm::sin(a), rad * libm::cos(a));
                let e = (atan2_approx(y, x) - libm::atan2(y, x)).abs();
                // The branch cut: -pi and pi are the same angle.
                let e = e.min((e - 2.0 * core::f64::consts::PI).abs());
                worst = worst.max(e);
            }
        }
        assert!(worst < 3e-8, "{worst}");
        // The half-window angle asin(sqrt(sin2)) as the screen computes it,
        // evenly in sin2 and in the angle, ends and the fold at 1/2
        // included; out of range clamps, NaN stays NaN.
        for i in 0..=100_000 {
            let even = i as f64 / 100_000.0;
            let a = core::f64::consts::FRAC_PI_2 * even;
            for s2 in [even, libm::sin(a) * libm::sin(a), 0.5 + (even - 0.5) * 1e-9] {
                let want = libm::asin(libm::sqrt(s2));
                assert!((asin_sqrt_approx(s2) - want).abs() < 3e-8, "{s2}");
            }
        }
        assert_eq!(asin_sqrt_approx(-0.1), 0.0);
        assert_eq!(asin_sqrt_approx(1.5), core::f64::consts::FRAC_PI_2);
        assert!(asin_sqrt_approx(f64::NAN).is_nan());
    }

    /// Points the ring test or the chord test drops are farther than lim
    /// from the arc (dense sampling), and the ring test keeps every point
    /// that is within lim of the whole circle.
    #[test]
    fn ring_and_chord_tests_only_drop_far_points() {
        let r = rule();
        let lim = r.two_w - EDGE;
        let kmax = RobotParams::ucsb2021().max_curvature();
        let mut rnd = rng(0x9e37_79b9_7f4a_7c15);
        let (mut ring_drops, mut chord_drops) = (0u32, 0u32);
        for _ in 0..20_000 {
            let q = Point2::new(0.4 * rnd() - 0.2, 0.4 * rnd() - 0.2);
            let d2 = q.x * q.x + q.y * q.y;
            let k = if rnd() < 0.1 { 0.0 } else { kmax * (2.0 * rnd() - 1.0) };
            let len = 0.6 * rnd();
            let t0 = len * rnd();
            let arc_min = |from: f64, to: f64, turns: bool| {
                let n = 2000;
                (0..=n)
                    .map(|i| {
                        let t = from + (to - from) * i as f64 / n as f64;
                        let p = if turns { Arc { bend: k * t, length: t } } else { Arc { bend: 0.0, length: 0.0 } };
                        p.end_point().distance(q)
                    })
                    .fold(f64::INFINITY, f64::min)
            };
            let (lo, hi) = ring(q, d2, lim);
            if !(k > lo && k < hi) {
                // The whole circle (or line) stays farther than lim.
                let full = if k == 0.0 { 1.0 } else { 2.0 * core::f64::consts::PI / k.abs() };
                let far = if k == 0.0 { q.x.abs() } else { arc_min(0.0, full, true) };
                assert!(far >= lim - 1e-6, "ring dropped q {q:?} k {k}: {far}");
                ring_drops += 1;
            }
            if Chord::new(k).keeps_away(Gap::new(libm::sqrt(d2) + lim), t0, len) {
                assert!(arc_min(t0, len, true) >= lim, "chord dropped q {q:?} k {k} t0 {t0} len {len}");
                chord_drops += 1;
            }
        }
        assert!(ring_drops > 1000 && chord_drops > 1000, "{ring_drops} {chord_drops}");
    }

    /// A screen prepared with rows gives each row the very intervals (and
    /// clear-below and blocked-from lengths) of a screen prepared for the
    /// same bounds that looks at every point, for random bodies and random
    /// rows: sorted curvatures as the workspace has them, a straight row
    /// among them, and shuffled ones.
    #[test]
    fn row_blocks_keep_every_interval() {
        let r = rule();
        let kmax = RobotParams::ucsb2021().max_curvature();
        let mut rnd = rng(0x0123_4567_89ab_cdef);
        let (mut screens, mut with_intervals, mut blocked) = (0u32, 0u32, 0u32);
        for case in 0..6000 {
            let n_arcs = 1 + (rnd() * 3.0) as usize;
            let (mut body, mut pose, mut arcs, mut used) = (Body::new(), Pose::BASE, Vec::new(), 0.0);
            // Every fourth body turns through less than alpha_min, so only
            // arcs that turn enough can touch it (the `need` bounds).
            let gentle = case % 4 == 3;
            for _ in 0..n_arcs {
                let l = (0.6 - used) * rnd() * 0.7;
                let k =
                    if gentle { (2.0 * rnd() - 1.0) * 1.5 / (0.6 * n_arcs as f64) } else { kmax * (2.0 * rnd() - 1.0) };
                used += l;
                let a = Arc { bend: k * l, length: l };
                arcs.push(a);
                body.push(pose, a, 0.005);
                pose = advance(pose, &a);
            }
            let n_rows = 1 + (rnd() * 40.0) as usize;
            let max_len = 0.6 - used;
            let mut rows: Vec<(f64, f64)> = (0..n_rows)
                .map(|i| {
                    let k = match case % 3 {
                        0 => kmax * (2.0 * i as f64 / n_rows as f64 - 1.0),
                        1 if i == n_rows / 2 => 0.0,
                        _ => kmax * (2.0 * rnd() - 1.0),
                    };
                    (k, max_len * (0.2 + 0.8 * rnd()))
                })
                .collect();
            if case % 3 == 1 {
                rows.sort_by(|a, b| a.0.total_cmp(&b.0));
            }
            let (mut len_max, mut turn_max) = (0.0f64, 0.0f64);
            for &(k, l) in &rows {
                len_max = len_max.max(l);
                turn_max = turn_max.max((k * l).abs());
            }
            let mut blocks = SelfScreen::default();
            blocks.prepare_rows(&r, &body, pose, rows.iter().copied(), 0.005);
            let mut all = SelfScreen::default();
            all.prepare(&r, &body, pose, len_max, turn_max, 0.005);
            for (i, &(k, l)) in rows.iter().enumerate() {
                let len = l * (0.5 + 0.5 * rnd());
                blocks.screen_row(&r, i, k, len);
                all.screen(&r, k, len);
                assert_eq!(blocks.intervals, all.intervals, "row {i} of {rows:?}, arcs {arcs:?}");
                assert_eq!(blocks.clear_below.to_bits(), all.clear_below.to_bits());
                assert_eq!(blocks.blocked_from.to_bits(), all.blocked_from.to_bits());
                screens += 1;
                with_intervals += !all.intervals.is_empty() as u32;
                blocked += all.blocked_from.is_finite() as u32;
            }
        }
        assert!(screens > 10_000 && with_intervals > 1_000 && blocked > 500, "{screens} {with_intervals} {blocked}");
    }

    /// Two candidates at once (and an odd one out) give the bits of one at
    /// a time, for radii
    /// from the tightest bend to nearly straight and points anywhere near,
    /// at the centre and at the start included.
    #[test]
    fn paired_circles_equal_single_ones() {
        let lim = rule().two_w - EDGE;
        let mut rnd = rng(0x7f4a_7c15_9e37_79b9);
        let same = |a: f64, b: f64| a == b || a.to_bits() == b.to_bits() || (a.is_nan() && b.is_nan());
        let mut windows = 0u32;
        for i in 0..200_000 {
            let r = 0.05 * libm::pow(2.0, 15.0 * rnd());
            let period = 2.0 * core::f64::consts::PI * r;
            let len = 0.6 * rnd();
            let k = CircK { r, lim, period, inv_p: 1.0 / period, err: r * 1e-6 + 1e-11 * (1.0 + len + period) };
            let mut q = [(0.0, 0.0, 0.0); 2];
            for p in &mut q {
                let t0 = len * rnd();
                *p = match i % 97 {
                    0 => (r, 0.0, t0),
                    1 => (0.0, 0.0, t0),
                    _ => (1.4 * rnd() - 0.7, 1.4 * rnd() - 0.7, t0),
                };
            }
            let mut out = Vec::new();
            let n = 1 + i % 2; // a pair, or one alone (the remainder)
            circ_into(&k, &q[..n], &mut out);
            assert_eq!(out.len(), n);
            for (c, &p) in out.iter().zip(&q) {
                let one = circ_one(&k, p);
                let fields =
                    [(c.ex, one.ex), (c.ey, one.ey), (c.inside, one.inside), (c.sin2, one.sin2), (c.half, one.half)];
                for (a, b) in fields {
                    assert!(same(a, b), "r {r} q {p:?}: {a} against {b}");
                }
                // (Where half is NaN the candidate goes to the exact windows
                // and mid is not looked at.)
                if !one.half.is_nan() {
                    assert!(same(c.mid, one.mid), "r {r} q {p:?}: mid {} against {}", c.mid, one.mid);
                    windows += (one.inside > 0.0 && one.mid.is_finite()) as u32;
                }
            }
        }
        assert!(windows > 10_000, "{windows}");
    }
}
