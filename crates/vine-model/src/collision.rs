//! Arcs against obstacles, exactly.
//!
//! For an arc of constant curvature grown from a start pose, the set of arc
//! lengths s at which the body centre is closer than a radius to some
//! obstacle is a union of intervals. [`forbidden_intervals`] computes it in
//! closed form: the boundary of the forbidden zone (an obstacle grown by the
//! radius) is made of lines offset from the obstacle's edges and circles
//! around its vertices, so the interval ends are among the arc's crossings
//! with those lines and circles; each piece between crossings is classified
//! by its midpoint. A crossing whose point lies off its own part of the
//! boundary (a line crossing beyond the edge's ends, a circle crossing over
//! the edge) changes nothing, and is dropped before the classification.
//!
//! [`ArcScreen`] uses the intervals of one "master" arc (a start pose and a
//! curvature, the longest length of interest) to answer, for every shorter
//! arc of the same curvature, the question of docs/MODEL.md section 7's sampled
//! reference test: are all of its sample points clear? It evaluates the
//! reference predicate only at the few sample points that fall near a
//! forbidden interval, so the answer is exactly the reference test's, at a
//! fraction of the cost. It also gives the exact (continuous) answer: is the
//! whole arc clear?
//!
//! A screen looks only at obstacles that can matter: those within half the
//! arc's length (plus the radius) of its midpoint and within the radius of
//! its circle, taken in order of their distance from the start (a lower
//! bound of the arc length at which the arc can reach them). Once one of
//! them certainly blocks every arc from some length on, the obstacles the
//! arc cannot reach before that length are not looked at: no shorter arc
//! comes near them, and every longer one is blocked anyway.

use alloc::vec::Vec;
use core::f64::consts::PI;

use crate::kinematics::{Arc, sample_intervals};
use crate::math::{Point2, Pose, ceil_to_i64, floor_to_i64, sin_cos};
use crate::scene::{NearQuery, Obstacle, ObstacleIndex, Scene, clearance_limit};

/// Radius margin between the over- and under-approximations (m).
const RADIUS_MARGIN: f64 = 1e-9;
/// Padding of interval ends in arc length (m).
const S_PAD: f64 = 1e-9;

/// The squared distance from `p` to the box `lo`..`hi` (0 inside it).
#[inline]
fn box_gap2((lo, hi): (Point2, Point2), p: Point2) -> f64 {
    let dx = (lo.x - p.x).max(p.x - hi.x).max(0.0);
    let dy = (lo.y - p.y).max(p.y - hi.y).max(0.0);
    dx * dx + dy * dy
}

/// The point at arc length `s` of the arc with curvature `kappa` from
/// `start`, as docs/MODEL.md computes it: the end point of (kappa s, s).
#[inline]
fn point_on(start: &Pose, s_phi: f64, c_phi: f64, kappa: f64, s: f64) -> Point2 {
    start.transform_point_sc(s_phi, c_phi, Arc::new(kappa * s, s).end_point())
}

/// All θ = base + 2πk in [0, theta_max], pushed as arc lengths θ / kappa.
#[inline]
fn push_angles(base: f64, theta_max: f64, kappa: f64, out: &mut Vec<f64>) {
    let k0 = ceil_to_i64(-base / (2.0 * PI)) as f64;
    let mut t = base + 2.0 * PI * k0;
    while t <= theta_max {
        if t >= 0.0 {
            out.push(t / kappa);
        }
        t += 2.0 * PI;
    }
}

/// θ solving cos(θ - beta) = 1 - one_minus, i.e. θ = beta ± g with
/// g = 2 asin(sqrt(one_minus / 2)), each pushed unless `keep` says no to its
/// (cos θ, sin θ). `cs` is (cos beta, sin beta).
#[inline]
#[allow(clippy::too_many_arguments)]
fn push_cos_solutions(
    beta: f64,
    (cb, sb): (f64, f64),
    one_minus: f64,
    theta_max: f64,
    kappa: f64,
    out: &mut Vec<f64>,
    keep: &Keep,
) {
    if !(0.0..=2.0).contains(&one_minus) {
        return;
    }
    // cos g and sin g (g in [0, pi]) without a sine or cosine, so that a
    // pair that is dropped costs no arcsine.
    let (cg, sg) = (1.0 - one_minus, libm::sqrt(one_minus * (2.0 - one_minus)));
    let plus = keep.angle(cb * cg - sb * sg, sb * cg + cb * sg);
    let minus = keep.angle(cb * cg + sb * sg, sb * cg - cb * sg);
    if !(plus || minus) {
        return;
    }
    let g = 2.0 * libm::asin(libm::sqrt(one_minus / 2.0));
    if plus {
        push_angles(beta + g, theta_max, kappa, out);
    }
    if g > 0.0 && minus {
        push_angles(beta - g, theta_max, kappa, out);
    }
}

/// Below this curvature (1/m) every crossing is kept: the crossing points
/// [`Keep`] computes divide by it.
const KEEP_ALL_BELOW: f64 = 1e-3;
/// How far (m) a crossing's projection must lie beyond its part of the
/// boundary to be dropped: far above the error of the projection (under
/// 1e-11 m for arcs under 10 m at curvatures from [`KEEP_ALL_BELOW`]).
const KEEP_TOLERANCE: f64 = 1e-6;

/// Which part of an edge's grown boundary a crossing is with.
#[derive(Clone, Copy, PartialEq, Eq)]
enum Part {
    /// An offset line: the boundary where the point projects onto the edge.
    Line,
    /// The circle around the edge's first end: the boundary on its far side.
    First,
    /// The circle around the edge's second end.
    Second,
}

/// Which crossings of an edge's offset lines and end circles can lie on
/// the boundary of the edge grown by the radius (a stadium), in the arc's
/// local frame (curvature `kappa` >= 0).
///
/// A line crossing whose point projects beyond the edge is farther than the
/// radius from it, and a circle crossing whose point projects onto the edge
/// (past the circle's own end) is nearer: neither is on the stadium's
/// boundary, nor then on the boundary of the obstacle's zone (a union of
/// such stadiums and, for a filled obstacle, its inside: a point strictly
/// inside one of them is inside the union, one strictly outside the edge's
/// boundary is on the union's boundary only through another edge's
/// crossing, which that edge pushes). The zone's indicator does not change
/// there, so dropping them leaves every piece's classification, and only
/// spares its point tests. A crossing is dropped only when it is beyond its
/// part by [`KEEP_TOLERANCE`]; all are kept for a degenerate edge or a
/// nearly straight (not straight) arc.
struct Keep {
    /// Edge start, unit direction and length (local frame); `None` keeps all.
    edge: Option<(Point2, Point2, f64)>,
    part: Part,
    /// 1 / kappa (the radius; infinite on a straight arc, whose crossings
    /// never ask [`Keep::angle`]).
    radius: f64,
}

impl Keep {
    const ALL: Keep = Keep { edge: None, part: Part::Line, radius: f64::INFINITY };

    /// For the edge from `a` along `d`, of length `l` = |d|, and the arc's
    /// curvature `kappa` and its reciprocal `radius`.
    fn new(a: Point2, d: Point2, l: f64, kappa: f64, radius: f64) -> Keep {
        let usable = l > 0.0 && l.is_finite() && (kappa == 0.0 || kappa >= KEEP_ALL_BELOW);
        Keep { edge: usable.then(|| (a, Point2::new(d.x / l, d.y / l), l)), part: Part::Line, radius }
    }

    fn with(&self, part: Part) -> Keep {
        Keep { part, ..*self }
    }

    /// Whether a crossing at local point `p` may be on the boundary.
    #[inline]
    fn point(&self, p: Point2) -> bool {
        let Some((a, u, l)) = self.edge else { return true };
        let t = (p.x - a.x) * u.x + (p.y - a.y) * u.y;
        match self.part {
            Part::Line => (-KEEP_TOLERANCE..=l + KEEP_TOLERANCE).contains(&t),
            Part::First => t <= KEEP_TOLERANCE,
            Part::Second => t >= l - KEEP_TOLERANCE,
        }
    }

    /// [`Keep::point`] for the curved arc's point at bend θ, from cos θ and
    /// sin θ: ((1 - cos θ) / kappa, sin θ / kappa), taken as products with
    /// the radius (an ulp from the quotients, far inside the tolerance).
    #[inline]
    fn angle(&self, c: f64, s: f64) -> bool {
        self.edge.is_none() || self.point(Point2::new((1.0 - c) * self.radius, s * self.radius))
    }
}

/// Crossings of the local arc (kappa >= 0) with the lines n·P = e0 ± radius
/// (n a unit vector, local frame), for each radius.
#[allow(clippy::too_many_arguments)]
fn line_crossings(n: Point2, e0: f64, kappa: f64, len: f64, radii: &[f64], out: &mut [Vec<f64>], keep: &Keep) {
    if kappa == 0.0 {
        // P(s) = (0, s).
        if n.y != 0.0 {
            for (r, o) in radii.iter().zip(out.iter_mut()) {
                for e in [e0 + r, e0 - r] {
                    let s = e / n.y;
                    if (0.0..=len).contains(&s) && keep.point(Point2::new(0.0, s)) {
                        o.push(s);
                    }
                }
            }
        }
        return;
    }
    // n.x (1 - cos θ) + n.y sin θ = kappa e  <=>  cos(θ - beta) = 1 - one_minus,
    // (A, B) = (-n.x, n.y), beta = atan2(B, A), one_minus = 1 - A - kappa e.
    let one_minus_a = if n.x > -0.5 { 1.0 + n.x } else { n.y * n.y / (1.0 - n.x) };
    let beta = libm::atan2(n.y, -n.x);
    for (r, o) in radii.iter().zip(out.iter_mut()) {
        for e in [e0 + r, e0 - r] {
            push_cos_solutions(beta, (-n.x, n.y), one_minus_a - kappa * e, kappa * len, kappa, o, keep);
        }
    }
}

/// Crossings of the local arc with the circles |P - v| = radius (local
/// frame), for each radius.
fn circle_crossings(v: Point2, kappa: f64, len: f64, radii: &[f64], out: &mut [Vec<f64>], keep: &Keep) {
    let v2 = v.x * v.x + v.y * v.y;
    if kappa == 0.0 {
        for (rho, o) in radii.iter().zip(out.iter_mut()) {
            let d2 = rho * rho - v.x * v.x;
            if d2 >= 0.0 {
                let d = libm::sqrt(d2);
                for s in [v.y - d, v.y + d] {
                    if (0.0..=len).contains(&s) && keep.point(Point2::new(0.0, s)) {
                        o.push(s);
                    }
                }
            }
        }
        return;
    }
    // (1 - k vx)(1 - cos θ) - k vy sin θ + k^2 (|v|^2 - rho^2)/2 = 0
    //   <=> A cos θ + B sin θ = A + E,  A = 1 - k vx, B = k vy.
    let a = 1.0 - kappa * v.x;
    let b = kappa * v.y;
    let r = libm::hypot(a, b);
    if r == 0.0 {
        return;
    }
    let r_minus_a = if a > 0.0 { b * b / (r + a) } else { r - a };
    let beta = libm::atan2(b, a);
    for (rho, o) in radii.iter().zip(out.iter_mut()) {
        if *rho > 0.0 {
            let e = kappa * kappa * (v2 - rho * rho) / 2.0;
            push_cos_solutions(beta, (a / r, b / r), (r_minus_a - e) / r, kappa * len, kappa, o, keep);
        }
    }
}

/// The forbidden intervals of arc length along the arc of curvature `kappa`
/// and length `len` from `start` (world frame): the s where the distance to
/// some obstacle is below `radius`. Sorted, disjoint, within [0, len];
/// written to `out`. `scratch` is reused storage.
pub fn forbidden_intervals(
    start: Pose,
    kappa: f64,
    len: f64,
    obstacles: &[Obstacle],
    radius: f64,
    scratch: &mut Vec<f64>,
    out: &mut Vec<(f64, f64)>,
) {
    let mut s = [core::mem::take(scratch)];
    let mut o = [core::mem::take(out)];
    forbidden_intervals_multi(start, kappa, len, obstacles.iter(), &[radius], &mut s, &mut o, None);
    let [s] = s;
    let [o] = o;
    *scratch = s;
    *out = o;
}

/// An arc's frame for the crossing computations: its start (world) with
/// its sine and cosine, curvature and length.
struct ArcFrame {
    start: Pose,
    s_phi: f64,
    c_phi: f64,
    kappa: f64,
    len: f64,
}

impl ArcFrame {
    fn new(start: Pose, kappa: f64, len: f64) -> Self {
        let (s_phi, c_phi) = sin_cos(start.phi);
        ArcFrame { start, s_phi, c_phi, kappa, len }
    }

    /// A world point in the arc's local frame, mirrored in x when the
    /// curvature is negative (the crossings work with kappa >= 0).
    #[inline]
    fn local(&self, p: Point2) -> Point2 {
        let dx = p.x - self.start.x;
        let dy = p.y - self.start.y;
        let q = Point2::new(self.c_phi * dx - self.s_phi * dy, self.s_phi * dx + self.c_phi * dy);
        if self.kappa < 0.0 { Point2::new(-q.x, q.y) } else { q }
    }

    /// The point at arc length `s` (world).
    #[inline]
    fn point(&self, s: f64) -> Point2 {
        point_on(&self.start, self.s_phi, self.c_phi, self.kappa, s)
    }

    /// Whether the arc's whole circle (its line, when straight) stays
    /// farther than `radius` from the box `lo`..`hi`, so that no obstacle
    /// inside the box can come within `radius` of the arc.
    fn circle_misses_box(&self, (lo, hi): (Point2, Point2), radius: f64) -> bool {
        let k = self.kappa;
        if k.abs() < 1e-9 {
            // The line x = 0 of the local frame: the box's corners' local x.
            let (mut a, mut b) = (f64::INFINITY, f64::NEG_INFINITY);
            for p in [lo, hi, Point2::new(lo.x, hi.y), Point2::new(hi.x, lo.y)] {
                let x = self.local(p).x;
                a = a.min(x);
                b = b.max(x);
            }
            let margin = radius + 1e-9;
            return a > margin || b < -margin;
        }
        let r = 1.0 / k.abs();
        let c = self.centre();
        let near2 = box_gap2((lo, hi), c);
        let (fx, fy) = ((lo.x - c.x).abs().max((hi.x - c.x).abs()), (lo.y - c.y).abs().max((hi.y - c.y).abs()));
        let far2 = fx * fx + fy * fy;
        // Squared distances, with a relative margin far above their rounding.
        let margin = radius + 1e-9 * (1.0 + r + fx + fy);
        let (outside, inside) = (r + margin, r - margin);
        near2 > outside * outside || (inside > 0.0 && far2 < inside * inside)
    }

    /// The centre of the arc's circle (world; curvature not zero): a
    /// radius to the side it turns to.
    #[inline]
    fn centre(&self) -> Point2 {
        let r = 1.0 / self.kappa;
        // The local point (1 / kappa, 0) in the world.
        Point2::new(self.start.x + self.c_phi * r, self.start.y - self.s_phi * r)
    }

    /// Points on the arc at arc lengths 0, d, ..., n d (n d = its length),
    /// each within 1e-7 m of the exact point: every point of the arc is then
    /// within d / 2 + 1e-7 m of one of them. One sine and cosine for all
    /// (a rotation recurrence), the arc taken as straight when it leaves its
    /// chord by less than 1e-7 m.
    fn samples(&self, n: usize, d: f64) -> impl Iterator<Item = Point2> + '_ {
        let k = self.kappa;
        let straight = k.abs() * self.len * self.len < 2e-7;
        let (sd, cd) = sin_cos(k * d);
        let (mut s, mut c) = (0.0f64, 1.0f64);
        (0..=n).map(move |i| {
            let (qx, qy) = if straight { (0.0, i as f64 * d) } else { ((1.0 - c) / k, s / k) };
            (s, c) = (s * cd + c * sd, c * cd - s * sd);
            Point2::new(
                self.start.x + self.c_phi * qx + self.s_phi * qy,
                self.start.y - self.s_phi * qx + self.c_phi * qy,
            )
        })
    }

    /// Push the arc's crossings with the boundary of `o` grown by each
    /// radius: lines offset from its edges, circles around its vertices.
    fn push_crossings<const FILTER: bool>(&self, o: &Obstacle, radii: &[f64], scratch: &mut [Vec<f64>]) {
        let (k, len) = (self.kappa.abs(), self.len);
        let filled = o.is_filled();
        let radius = 1.0 / k;
        o.for_each_edge(|a, b| {
            let (la, lb) = (self.local(a), self.local(b));
            let d = Point2::new(lb.x - la.x, lb.y - la.y);
            let l = libm::hypot(d.x, d.y);
            let keep = if FILTER { Keep::new(la, d, l, k, radius) } else { Keep::ALL };
            if l > 0.0 {
                let n = Point2::new(-d.y / l, d.x / l);
                let e0 = n.x * la.x + n.y * la.y;
                line_crossings(n, e0, k, len, radii, scratch, &keep);
            }
            // Each vertex once: a closed boundary's edges share them.
            circle_crossings(la, k, len, radii, scratch, &keep.with(Part::First));
            if !filled {
                circle_crossings(lb, k, len, radii, scratch, &keep.with(Part::Second));
            }
        });
    }

    /// Classify the pieces between the crossings `sc` (and the arc's ends)
    /// by whether their midpoint is `forbidden`, appending the forbidden
    /// ones to `out`, consecutive pieces merged (never with what `out` held
    /// before).
    fn classify(&self, sc: &mut Vec<f64>, forbidden: impl Fn(Point2) -> bool, out: &mut Vec<(f64, f64)>) {
        let len = self.len;
        let from = out.len();
        sc.push(0.0);
        sc.push(len);
        sc.sort_unstable_by(f64::total_cmp);
        let mut prev = sc[0];
        for &s in sc.iter().skip(1) {
            if s <= prev {
                continue;
            }
            if forbidden(self.point(0.5 * (prev + s))) {
                match out[from..].last_mut() {
                    Some(last) if last.1 >= prev => last.1 = s,
                    _ => out.push((prev, s)),
                }
            }
            prev = s;
        }
        // A zero-length arc leaves its one point to check.
        if out.len() == from && len == 0.0 && forbidden(self.point(0.0)) {
            out.push((0.0, 0.0));
        }
    }
}

/// [`forbidden_intervals`] for several radii at once, sharing the work that
/// does not depend on the radius, among `obstacles` (all of a scene's, or
/// those an index says may be near). With `points`, an index of all the
/// obstacles padded by at least every radius, the point tests between
/// crossings ask only the obstacles listed at the point (the same answer).
#[allow(clippy::too_many_arguments)]
pub fn forbidden_intervals_multi<'o, const N: usize>(
    start: Pose,
    kappa: f64,
    len: f64,
    obstacles: impl Iterator<Item = &'o Obstacle> + Clone,
    radii: &[f64; N],
    scratch: &mut [Vec<f64>; N],
    out: &mut [Vec<(f64, f64)>; N],
    points: Option<(&ObstacleIndex, &[Obstacle])>,
) {
    for i in 0..N {
        out[i].clear();
        scratch[i].clear();
    }
    if len.is_nan() || len < 0.0 {
        return;
    }
    let frame = ArcFrame::new(start, kappa, len);
    // A disk holding the whole arc: centre at its midpoint, radius len / 2.
    let mid = frame.point(len / 2.0);
    let r_max = radii.iter().fold(0.0f64, |a, &b| a.max(b));
    let reach = len / 2.0 + r_max;
    let reach2 = reach * reach;
    let mut any = false;
    for o in obstacles.clone() {
        if box_gap2(o.bounds(), mid) > reach2 && !(o.is_filled() && o.distance_squared(mid) == 0.0) {
            continue;
        }
        any = true;
        frame.push_crossings::<true>(o, radii, scratch);
    }
    if !any {
        return;
    }
    for i in 0..N {
        let r2 = radii[i] * radii[i];
        let forbidden = |p: Point2| match points {
            Some((ix, all)) => !ix.near_point(p, |j| all[j as usize].distance_squared(p) >= r2),
            None => obstacles.clone().any(|o| o.distance_squared(p) < r2),
        };
        frame.classify(&mut scratch[i], forbidden, &mut out[i]);
    }
}

/// Sort intervals by their start and merge those that overlap or touch.
fn merge_intervals(v: &mut Vec<(f64, f64)>) {
    v.sort_unstable_by(|a, b| a.0.total_cmp(&b.0).then(a.1.total_cmp(&b.1)));
    let mut n = 0;
    for i in 0..v.len() {
        let iv = v[i];
        if n > 0 && iv.0 <= v[n - 1].1 {
            v[n - 1].1 = v[n - 1].1.max(iv.1);
        } else {
            v[n] = iv;
            n += 1;
        }
    }
    v.truncate(n);
}

/// Collision screening of all arcs of one curvature grown from one start
/// pose, up to a longest length: the reference (sampled) verdict and the
/// exact verdict for any of them.
#[derive(Clone, Debug, Default)]
pub struct ArcScreen {
    /// Start pose in the robot (base) frame.
    start: Pose,
    sin_cos: (f64, f64),
    /// Where the forbidden zone might be (radius w + margin, padded): no
    /// sample point outside these can collide.
    maybe: Vec<(f64, f64)>,
    /// Where it certainly is (radius w - margin, shrunk).
    sure: Vec<(f64, f64)>,
    /// From this neutral length on, the sampled test certainly fails.
    blocked_from: f64,
    scratch2: Vec<f64>,
    /// The obstacles whose bounding box is within reach of the master arc:
    /// no other can come within w of any of its points.
    near: Vec<u32>,
    /// Scratch of the index query.
    seen: NearQuery,
    /// Scratch: the near obstacles by how soon the arc can reach them.
    order: Vec<(f64, u32)>,
}

/// Points along the arc whose disks [`ArcScreen::reset_among`] asks the
/// index about at a time, before it looks at whether the obstacles found
/// so far block every longer arc.
const CHUNK_DISKS: usize = 2;

impl ArcScreen {
    /// Screen the arcs of curvature `kappa` from `start` (robot frame) up
    /// to length `max_len`, in `scene`, for half-width `w` and the reference
    /// sample spacing `spacing`.
    pub fn new(scene: &Scene, start: Pose, kappa: f64, max_len: f64, w: f64, spacing: f64) -> Self {
        let mut s = ArcScreen::default();
        let mut scratch = Vec::new();
        s.reset(scene, start, kappa, max_len, w, spacing, &mut scratch);
        s
    }

    /// Reuse this screen's storage for a new master arc.
    #[allow(clippy::too_many_arguments)]
    pub fn reset(
        &mut self,
        scene: &Scene,
        start: Pose,
        kappa: f64,
        max_len: f64,
        w: f64,
        spacing: f64,
        scratch: &mut Vec<f64>,
    ) {
        self.reset_among(scene, None, start, kappa, max_len, w, spacing, scratch);
    }

    /// [`ArcScreen::reset`] looking only at the obstacles `index` (built
    /// for `scene` with a padding of at least w + 1 um) lists near the
    /// master arc's bounding disk or near points along it. Along the arc it
    /// asks a stretch of [`CHUNK_DISKS`] points at a time and stops once the
    /// obstacles found block every arc that reaches past the stretches
    /// asked: the verdicts, and the intervals below where the arcs are
    /// blocked, are the full screen's.
    #[allow(clippy::too_many_arguments)]
    pub fn reset_among(
        &mut self,
        scene: &Scene,
        index: Option<&ObstacleIndex>,
        start: Pose,
        kappa: f64,
        max_len: f64,
        w: f64,
        spacing: f64,
        scratch: &mut Vec<f64>,
    ) {
        self.start = start;
        let world = scene.base.compose(start);
        let frame = ArcFrame::new(world, kappa, max_len);
        self.sin_cos =
            if world.phi.to_bits() == start.phi.to_bits() { (frame.s_phi, frame.c_phi) } else { sin_cos(start.phi) };
        let inner = (w - RADIUS_MARGIN).max(0.0);
        let outer = w + RADIUS_MARGIN;
        // The obstacles whose box is within len / 2 + outer of the arc's
        // midpoint (every point of the arc is within len / 2 of it) and
        // within outer of its circle.
        let mid = frame.point(max_len / 2.0);
        let reach = max_len / 2.0 + outer;
        let mut near = core::mem::take(&mut self.near);
        near.clear();
        // Where the index is asked along the arc: (n, d), disks around the
        // points d apart, in stretches of CHUNK_DISKS (see below).
        let mut along = None;
        match index {
            Some(ix) => {
                // The index lists an obstacle in every cell its box grown by
                // the padding (>= outer) overlaps, so the cells within d / 2
                // of points d apart along the arc hold every obstacle that
                // comes within outer of it.
                debug_assert!(ix.pad() >= outer);
                // Where obstacles are sparse, one disk around the whole arc
                // looks at fewer listings.
                let n = if max_len > 0.0 { libm::ceil(max_len / ix.cell()).clamp(1.0, 4096.0) as usize } else { 0 };
                if ix.listings_near(reach) <= 8.0 * (n + 1) as f64 {
                    ix.near_disk(mid, reach, &mut near, &mut self.seen);
                } else {
                    along = Some((n, max_len / n as f64));
                }
            }
            None => near.extend(0..scene.obstacles.len() as u32),
        }
        let bounds = |i: u32| index.map_or_else(|| scene.obstacles[i as usize].bounds(), |ix| ix.bounds(i));
        let keep = |i: u32| {
            let o = &scene.obstacles[i as usize];
            let b = bounds(i);
            (box_gap2(b, mid) <= reach * reach || (o.is_filled() && o.distance_squared(mid) == 0.0))
                && !frame.circle_misses_box(b, outer)
        };
        // The obstacles nearest the start first: one whose bounding box is
        // d from the start point cannot come within `outer` of the arc
        // before arc length d - outer (a chord is never longer than its
        // arc). Once some obstacle certainly blocks every length from
        // `stop` on, the ones that cannot reach the arc before `stop` can
        // change no verdict: shorter arcs never come near them, and the
        // screen answers "blocked" from `stop` on without them.
        let from = world.position();
        let mut order = core::mem::take(&mut self.order);
        let (mut maybe, mut sure) = (core::mem::take(&mut self.maybe), core::mem::take(&mut self.sure));
        maybe.clear();
        sure.clear();
        let mut sc = [core::mem::take(scratch), core::mem::take(&mut self.scratch2)];
        // An interval longer than the largest sample gap, lying inside an
        // arc, always holds one of its sample points.
        let gap = spacing * (1.0 + 1e-6);
        let mut stop = f64::INFINITY;
        let (outer2, inner2) = (outer * outer, inner * inner);
        // The intervals of the obstacles near[from_ix..] that pass `keep`
        // (the others are dropped from `near`), nearest first, up to `stop`.
        let mut screen_new = |near: &mut Vec<u32>, from_ix: usize, stop: &mut f64| {
            let mut kept = from_ix;
            for k in from_ix..near.len() {
                let i = near[k];
                if keep(i) {
                    near[kept] = i;
                    kept += 1;
                }
            }
            near.truncate(kept);
            if max_len.is_nan() || max_len < 0.0 {
                return;
            }
            order.clear();
            order
                .extend(near[from_ix..].iter().map(|&i| ((libm::sqrt(box_gap2(bounds(i), from)) - outer).max(0.0), i)));
            order.sort_unstable_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
            for &(lb, i) in order.iter() {
                if lb >= *stop {
                    break;
                }
                let o = &scene.obstacles[i as usize];
                sc[0].clear();
                sc[1].clear();
                frame.push_crossings::<true>(o, &[outer, inner], &mut sc);
                frame.classify(&mut sc[0], |p| o.distance_squared(p) < outer2, &mut maybe);
                let first = sure.len();
                frame.classify(&mut sc[1], |p| o.distance_squared(p) < inner2, &mut sure);
                for &(a, b) in &sure[first..] {
                    if (b - S_PAD) - (a + S_PAD) > gap {
                        *stop = stop.min(b - S_PAD);
                    }
                }
            }
        };
        match (along, index) {
            (Some((n, d)), Some(ix)) => {
                // Along the arc a stretch at a time: the obstacles first
                // listed by the disks of points past i d come within outer
                // of no point of the arc before i d (each point is within
                // d / 2 of one of the points from 0 to its own), so once
                // `stop` is at most i d they can change no verdict and are
                // not looked at (the arcs blocked early in clutter).
                // (The points are made as they are asked about: none past
                // the stop.)
                let mut points = frame.samples(n, d);
                let r = d / 2.0 + 1e-6;
                let mut asked = 0;
                loop {
                    let from_ix = near.len();
                    let stretch = points.by_ref().take(CHUNK_DISKS);
                    if asked == 0 {
                        ix.near_disks(stretch, r, &mut near, &mut self.seen);
                    } else {
                        ix.near_disks_more(stretch, r, &mut near, &mut self.seen);
                    }
                    asked = (asked + CHUNK_DISKS).min(n + 1);
                    screen_new(&mut near, from_ix, &mut stop);
                    // Points 0 ..= asked - 1 have been asked about.
                    if asked == n + 1 || stop <= (asked - 1) as f64 * d {
                        break;
                    }
                }
            }
            _ => screen_new(&mut near, 0, &mut stop),
        }
        self.near = near;
        self.order = order;
        merge_intervals(&mut maybe);
        merge_intervals(&mut sure);
        let [s0, s1] = sc;
        *scratch = s0;
        self.scratch2 = s1;
        self.maybe = maybe;
        self.sure = sure;
        for iv in &mut self.maybe {
            iv.0 = (iv.0 - S_PAD).max(0.0);
            iv.1 += S_PAD;
        }
        self.sure.retain_mut(|iv| {
            iv.0 += S_PAD;
            iv.1 -= S_PAD;
            iv.1 > iv.0
        });
        self.blocked_from = self.sure.iter().filter(|(a, b)| b - a > gap).map(|&(_, b)| b).fold(stop, f64::min);
    }

    /// Nothing within this length can collide.
    #[inline]
    pub fn clear_below(&self) -> f64 {
        self.maybe.first().map_or(f64::INFINITY, |iv| iv.0)
    }

    /// From this length on, the sampled test certainly fails.
    #[inline]
    pub fn blocked_from(&self) -> f64 {
        self.blocked_from
    }

    /// The exact (continuous) verdict: the arc of neutral length `ell` stays
    /// at least w (less 1 nm) from every obstacle.
    #[inline]
    pub fn exact_clear(&self, ell: f64) -> bool {
        self.sure.first().is_none_or(|iv| iv.0 > ell)
    }

    /// The reference verdict (docs/MODEL.md section 7) of `arc`, which must have
    /// this screen's curvature and a length within its longest: every sample
    /// point s = ell q / Q is clear of every obstacle by `w`. Exactly the
    /// answer of [`Scene::chain_clear`] for this segment.
    pub fn sampled_clear(&self, scene: &Scene, arc: &Arc, w: f64, spacing: f64) -> bool {
        self.sampled_clear_among(scene, None, arc, w, spacing)
    }

    /// [`ArcScreen::sampled_clear`], each sample point tested against the
    /// obstacles `index` (built for `scene` with a padding of at least w)
    /// lists at that point; the same verdict.
    pub fn sampled_clear_among(
        &self,
        scene: &Scene,
        index: Option<&ObstacleIndex>,
        arc: &Arc,
        w: f64,
        spacing: f64,
    ) -> bool {
        let ell = arc.length;
        if ell < self.clear_below() {
            return true;
        }
        if ell >= self.blocked_from {
            return false;
        }
        let q_max = sample_intervals(ell, spacing);
        let qf = q_max as f64;
        let lim = clearance_limit(w);
        let (s, c) = self.sin_cos;
        // Sample q sits at ell q / Q. Which q an interval holds is found
        // with the reciprocals `per` and `step`, each an ulp from the
        // quotients, so a position or a q differs from the reference's by
        // a few ulps (below 1e-15 m on arcs under 10 m), far inside the
        // margin S_PAD that padded and shrank the intervals.
        let (per, step) = if ell > 0.0 { (qf / ell, ell / qf) } else { (0.0, 0.0) };
        // A sample point strictly inside a certain interval collides: the
        // reference's own rounding moves it far less than the margin.
        if ell > 0.0 {
            for &(a, b) in &self.sure {
                if a >= ell {
                    break;
                }
                let q = (ceil_to_i64(a * per) as f64).max(0.0);
                for q in [q - 1.0, q, q + 1.0] {
                    let at = q * step;
                    if q >= 0.0 && q <= qf && at > a && at < b {
                        return false;
                    }
                }
            }
        }
        for &(a, b) in &self.maybe {
            if a > ell {
                break;
            }
            // The q whose points may be in the padded interval; each point
            // itself is placed exactly as the reference places it.
            let (lo, hi) = if ell > 0.0 {
                ((ceil_to_i64(a * per) as f64).max(0.0), (floor_to_i64(b * per) as f64).min(qf))
            } else {
                (0.0, qf)
            };
            let mut q = lo;
            while q <= hi {
                let at = ell * q / qf;
                let p = scene.base.transform_point(self.start.transform_point_sc(s, c, arc.point_at(at)));
                // Only obstacles near the master arc can be near its points,
                // and of those only the ones listed where the point is.
                let clear = |i: u32| scene.obstacles[i as usize].distance_squared(p) >= lim;
                let ok = match index {
                    Some(ix) => ix.near_point(p, clear),
                    None => self.near.iter().all(|&i| clear(i)),
                };
                if !ok {
                    return false;
                }
                q += 1.0;
            }
        }
        true
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn the_arc_frame_centre_is_a_radius_from_every_point() {
        for (phi, kappa) in [(0.3, 2.0), (-1.2, -5.0), (2.9, 0.7), (0.0, -1.0)] {
            let f = super::ArcFrame::new(super::Pose::new(0.1, -0.2, phi), kappa, 3.0);
            let c = f.centre();
            for s in [0.0, 0.4, 1.1, 2.9] {
                let p = f.point(s);
                assert!(((p.x - c.x).hypot(p.y - c.y) - 1.0 / f64::abs(kappa)).abs() < 1e-12, "{phi} {kappa} {s}");
            }
        }
    }

    use super::*;
    use crate::kinematics::arc_sample_points;

    fn brute_intervals(start: Pose, kappa: f64, len: f64, obstacles: &[Obstacle], radius: f64) -> Vec<bool> {
        let n = 4000;
        let (s, c) = sin_cos(start.phi);
        (0..=n)
            .map(|i| {
                let at = len * i as f64 / n as f64;
                let p = point_on(&start, s, c, kappa, at);
                obstacles.iter().any(|o| o.distance_squared(p) < radius * radius)
            })
            .collect()
    }

    fn inside(iv: &[(f64, f64)], s: f64) -> bool {
        iv.iter().any(|&(a, b)| s >= a - 1e-9 && s <= b + 1e-9)
    }

    /// One obstacle's forbidden intervals for one radius, with or without
    /// dropping the crossings that cannot be on its boundary, and how many
    /// crossings were pushed.
    fn one_obstacle<const FILTER: bool>(
        start: Pose,
        kappa: f64,
        len: f64,
        o: &Obstacle,
        r: f64,
    ) -> (Vec<(f64, f64)>, usize) {
        let frame = ArcFrame::new(start, kappa, len);
        let mut sc = [Vec::new()];
        frame.push_crossings::<FILTER>(o, &[r], &mut sc);
        let pushed = sc[0].len();
        let mut out = Vec::new();
        frame.classify(&mut sc[0], |p| o.distance_squared(p) < r * r, &mut out);
        (out, pushed)
    }

    #[test]
    fn dropping_crossings_off_the_boundary_keeps_every_interval() {
        let mut rnd = crate::math::xorshift_unit(0x9e37_79b9_7f4a_7c15);
        let (mut pushed_all, mut pushed_kept) = (0, 0);
        for case in 0..4000 {
            let p = |rnd: &mut dyn FnMut() -> f64| Point2::new(0.6 * rnd() - 0.3, 0.6 * rnd() - 0.1);
            let a = p(&mut rnd);
            let o = match case % 5 {
                // Short segments (the clutter scenes'), long ones, a point.
                0 | 1 => {
                    let (s, c) = sin_cos(PI * rnd());
                    let h = if case % 5 == 0 { 0.01 } else { 0.2 * rnd() };
                    Obstacle::Segment { a, b: Point2::new(a.x + h * c, a.y + h * s) }
                }
                2 => Obstacle::Segment { a, b: a },
                3 => Obstacle::Rectangle { min: a, max: Point2::new(a.x + 0.1 * rnd(), a.y + 0.1 * rnd()) },
                _ => Obstacle::Polygon {
                    vertices: alloc::vec![a, Point2::new(a.x + 0.1, a.y + 0.02 * rnd()), p(&mut rnd)],
                },
            };
            // Straight, nearly straight (all kept), at the threshold, curved.
            let kappa = match case % 7 {
                0 => 0.0,
                1 => 1e-7,
                2 => KEEP_ALL_BELOW,
                _ => 40.0 * rnd() - 20.0,
            };
            let start = Pose::new(0.05 * rnd(), 0.05 * rnd(), 2.0 * PI * rnd() - PI);
            let len = 0.7 * rnd();
            for r in [0.0, 0.0225, 0.0225 + 1e-9, 0.1 * rnd()] {
                let (all, n_all) = one_obstacle::<false>(start, kappa, len, &o, r);
                let (kept, n_kept) = one_obstacle::<true>(start, kappa, len, &o, r);
                assert_eq!(kept, all, "case {case}: {o:?} kappa {kappa} len {len} r {r}");
                assert!(n_kept <= n_all);
                pushed_all += n_all;
                pushed_kept += n_kept;
            }
        }
        // The filter has something to do: most crossings are off the boundary.
        assert!(2 * pushed_kept < pushed_all, "{pushed_kept} of {pushed_all} kept");
    }

    #[test]
    fn intervals_match_dense_sampling() {
        let obstacles = [
            Obstacle::Segment { a: Point2::new(-0.15, -0.1), b: Point2::new(-0.15, 0.2) },
            Obstacle::Segment { a: Point2::new(-0.15, 0.3), b: Point2::new(-0.15, 0.8) },
            Obstacle::Rectangle { min: Point2::new(0.1, 0.3), max: Point2::new(0.2, 0.35) },
            Obstacle::Polygon {
                vertices: alloc::vec![Point2::new(0.0, 0.5), Point2::new(0.1, 0.55), Point2::new(-0.05, 0.6)],
            },
        ];
        let mut scratch = Vec::new();
        let mut out = Vec::new();
        let n = 4000;
        for (start, kappa, len) in [
            (Pose::BASE, 0.0, 0.6),
            (Pose::BASE, -3.0, 0.6),
            (Pose::BASE, 5.0, 0.6),
            (Pose::new(0.02, 0.1, -0.4), -12.0, 0.5),
            (Pose::new(-0.05, 0.2, -1.2), 20.0, 0.6),
            (Pose::new(0.0, 0.25, 0.3), 1e-7, 0.5),
        ] {
            for radius in [0.0, 0.0225, 0.05] {
                forbidden_intervals(start, kappa, len, &obstacles, radius, &mut scratch, &mut out);
                let brute = brute_intervals(start, kappa, len, &obstacles, radius);
                for (i, &f) in brute.iter().enumerate() {
                    let s = len * i as f64 / n as f64;
                    if f {
                        assert!(inside(&out, s), "k={kappa} r={radius} s={s} missing from {out:?}");
                    } else {
                        let strict = out.iter().any(|&(a, b)| s > a + 1e-6 && s < b - 1e-6);
                        assert!(!strict, "k={kappa} r={radius} s={s} wrongly in {out:?}");
                    }
                }
            }
        }
    }

    #[test]
    fn screen_reproduces_the_sampled_test() {
        let scene = Scene::built_in("wall_gap").unwrap();
        let w = 0.0225;
        let spacing = 0.005;
        for &phi in &[-0.8, -0.3, 0.0] {
            for &c in &[-0.5, -0.3, -0.1, 0.0, 0.2] {
                let r = 0.016;
                let start = Pose::new(-0.05, 0.1, phi);
                let kappa = Arc::from_contraction(0.5, c, r).curvature();
                let screen = ArcScreen::new(&scene, start, kappa, 0.5 * (1.0 - f64::abs(c) / 2.0), w, spacing);
                for j in 0..=100 {
                    let arc = Arc::from_contraction(0.005 * j as f64, c, r);
                    let brute = arc_sample_points(start, arc, spacing)
                        .all(|p| scene.point_clear(scene.base.transform_point(p), w));
                    assert_eq!(screen.sampled_clear(&scene, &arc, w, spacing), brute, "phi={phi} c={c} j={j}");
                }
            }
        }
    }

    /// In dense clutter the indexed screen goes along the arc a stretch at a
    /// time and stops once the obstacles found block every longer arc: its
    /// sampled verdicts are still the reference's at every length, and its
    /// exact ones those of the screen that looks at every obstacle, below
    /// where it says the arcs are blocked (and it is blocked from there on).
    #[test]
    fn indexed_screens_stop_early_and_keep_every_verdict() {
        let (w, spacing) = (0.0125, 0.005);
        let mut rnd = crate::math::xorshift_unit(0x5eed_c1a5);
        let (mut stopped, mut arcs) = (0, 0);
        for (n, seed) in [(400, 3), (1000, 8)] {
            let scene = crate::scene::clutter(n, seed);
            let ix = ObstacleIndex::new(&scene.obstacles, w + 1e-6, 2.0 * w);
            let (mut screen, mut scratch) = (ArcScreen::default(), Vec::new());
            for round in 0..3000 {
                let start = Pose::new(0.3 * rnd() - 0.15, 0.3 * rnd() - 0.1, 3.0 * rnd() - 1.5);
                let kappa = 12.0 * rnd() - 6.0;
                let len = 0.1 + 0.5 * rnd();
                let all = ArcScreen::new(&scene, start, kappa, len, w, spacing);
                screen.reset_among(&scene, Some(&ix), start, kappa, len, w, spacing, &mut scratch);
                arcs += 1;
                stopped += usize::from(screen.near.len() < all.near.len());
                let from = screen.blocked_from();
                // Below that point, the very intervals of the full screen.
                let below = |v: &[(f64, f64)]| -> Vec<(f64, f64)> {
                    v.iter().filter(|iv| iv.0 < from).map(|&(a, b)| (a, b.min(from))).collect()
                };
                assert_eq!(below(&screen.maybe), below(&all.maybe), "maybe: n={n} kappa={kappa} len={len}");
                assert_eq!(below(&screen.sure), below(&all.sure), "sure: n={n} kappa={kappa} len={len}");
                if round % 20 != 0 {
                    continue;
                }
                for j in 0..=60 {
                    let ell = len * j as f64 / 60.0;
                    let arc = Arc::new(kappa * ell, ell);
                    let brute = arc_sample_points(start, arc, spacing)
                        .all(|p| scene.point_clear(scene.base.transform_point(p), w));
                    let got = screen.sampled_clear_among(&scene, Some(&ix), &arc, w, spacing);
                    assert_eq!(got, brute, "n={n} start={start:?} kappa={kappa} len={len} ell={ell}");
                    if ell < from {
                        assert_eq!(screen.exact_clear(ell), all.exact_clear(ell), "exact, ell={ell}");
                        assert_eq!(ell < screen.clear_below(), ell < all.clear_below(), "clear below, ell={ell}");
                    } else {
                        assert!(!brute, "blocked from {from}, clear at {ell}");
                    }
                }
            }
        }
        // The early stop is taken (the stretches past it are not listed).
        assert!(stopped * 4 > arcs, "stopped early in {stopped} of {arcs} screens");
    }
}

/// Below this |bend| an arc's distance is computed as a straight segment's
/// (the sagitta, ell |theta| / 8, is then below 0.1 um for arcs under 1 m).
const STRAIGHT_BEND: f64 = 1e-6;

/// An arc in its own local frame, mirrored so its curvature is positive:
/// centre (r, 0), points at polar angles pi - t for t in [0, theta].
struct LocalArc {
    start: Pose,
    s_phi: f64,
    c_phi: f64,
    flip: bool,
    /// Radius (m); infinite for a straight arc.
    r: f64,
    theta: f64,
    p0: Point2,
    p1: Point2,
}

impl LocalArc {
    fn new(start: Pose, arc: &Arc) -> Self {
        let (s_phi, c_phi) = sin_cos(start.phi);
        let flip = arc.bend < 0.0;
        let theta = arc.bend.abs();
        let end = arc.end_point();
        let p1 = Point2::new(if flip { -end.x } else { end.x }, end.y);
        let r = if theta < STRAIGHT_BEND || arc.length <= 0.0 { f64::INFINITY } else { arc.length / theta };
        LocalArc { start, s_phi, c_phi, flip, r, theta, p0: Point2::ORIGIN, p1 }
    }

    fn local(&self, p: Point2) -> Point2 {
        let dx = p.x - self.start.x;
        let dy = p.y - self.start.y;
        let q = Point2::new(self.c_phi * dx - self.s_phi * dy, self.s_phi * dx + self.c_phi * dy);
        if self.flip { Point2::new(-q.x, q.y) } else { q }
    }

    /// Whether the polar angle of `v` (relative to the centre) is on the arc.
    fn on_arc(&self, v: Point2) -> bool {
        if self.theta >= 2.0 * PI {
            return true;
        }
        // Arc angles are pi - t, t in [0, theta]: measure t = pi - angle in [0, 2 pi).
        let ang = libm::atan2(v.y, v.x);
        let mut t = PI - ang;
        if t < 0.0 {
            t += 2.0 * PI;
        }
        if t >= 2.0 * PI {
            t -= 2.0 * PI;
        }
        t <= self.theta
    }

    /// Distance from a local point to the arc.
    fn point_distance(&self, q: Point2) -> f64 {
        if self.r.is_infinite() {
            return libm::sqrt(crate::scene::segment_distance_squared(q, self.p0, self.p1));
        }
        let v = Point2::new(q.x - self.r, q.y);
        let d = libm::hypot(v.x, v.y);
        if self.on_arc(v) { (d - self.r).abs() } else { q.distance(self.p0).min(q.distance(self.p1)) }
    }

    /// Distance from a local segment a-b to the arc.
    fn segment_distance(&self, a: Point2, b: Point2) -> f64 {
        let seg = |p: Point2| libm::sqrt(crate::scene::segment_distance_squared(p, a, b));
        let mut best = self.point_distance(a).min(self.point_distance(b)).min(seg(self.p0)).min(seg(self.p1));
        if best == 0.0 {
            return 0.0;
        }
        let ab = Point2::new(b.x - a.x, b.y - a.y);
        let len2 = ab.x * ab.x + ab.y * ab.y;
        if len2 == 0.0 {
            return best;
        }
        if self.r.is_infinite() {
            // Two segments: they cross when each straddles the other.
            let cross = |o: Point2, p: Point2, q: Point2| (p.x - o.x) * (q.y - o.y) - (p.y - o.y) * (q.x - o.x);
            let (d1, d2) = (cross(a, b, self.p0), cross(a, b, self.p1));
            let (d3, d4) = (cross(self.p0, self.p1, a), cross(self.p0, self.p1, b));
            if d1 * d2 < 0.0 && d3 * d4 < 0.0 {
                return 0.0;
            }
            return best;
        }
        // Foot of the perpendicular from the centre on the line.
        let c = Point2::new(self.r, 0.0);
        let t = ((c.x - a.x) * ab.x + (c.y - a.y) * ab.y) / len2;
        let f = Point2::new(a.x + t * ab.x, a.y + t * ab.y);
        let h = c.distance(f);
        // Line-circle crossings.
        if h <= self.r {
            let half = libm::sqrt((self.r * self.r - h * h).max(0.0) / len2);
            for tt in [t - half, t + half] {
                if (0.0..=1.0).contains(&tt) {
                    let x = Point2::new(a.x + tt * ab.x - c.x, a.y + tt * ab.y - c.y);
                    if self.on_arc(x) {
                        return 0.0;
                    }
                }
            }
        }
        // Interior critical points: circle points on the perpendicular.
        if (0.0..=1.0).contains(&t) && h > 0.0 {
            let u = Point2::new((f.x - c.x) / h, (f.y - c.y) / h);
            for sgn in [1.0, -1.0] {
                let v = Point2::new(sgn * self.r * u.x, sgn * self.r * u.y);
                if self.on_arc(v) {
                    best = best.min(seg(Point2::new(c.x + v.x, c.y + v.y)));
                }
            }
        }
        best
    }
}

/// Exact distance from the arc grown from `start` (world frame) to an
/// obstacle: 0 when they touch or the arc is inside a filled obstacle.
///
/// ```
/// use vine_model::collision::arc_distance;
/// use vine_model::{Arc, Obstacle, Point2, Pose};
/// let bar = Obstacle::Segment { a: Point2::new(-0.1, 0.25), b: Point2::new(0.1, 0.25) };
/// let d = arc_distance(Pose::BASE, &Arc::new(0.0, 0.2), &bar);
/// assert!((d - 0.05).abs() < 1e-12);
/// ```
pub fn arc_distance(start: Pose, arc: &Arc, obstacle: &Obstacle) -> f64 {
    let la = LocalArc::new(start, arc);
    let mut best = f64::INFINITY;
    obstacle.for_each_edge(|a, b| {
        if best > 0.0 {
            best = best.min(la.segment_distance(la.local(a), la.local(b)));
        }
    });
    if best > 0.0 && obstacle.is_filled() && obstacle.distance_squared(start.position()) == 0.0 {
        return 0.0;
    }
    best
}

/// The clearance of a body (arcs from the base, robot frame) in a scene: the
/// smallest distance from its centreline to any obstacle, less the half-width
/// w (m). Negative when the body is closer than w; infinite with no
/// obstacles.
pub fn body_clearance(scene: &Scene, arcs: &[Arc], w: f64) -> f64 {
    let mut start = Pose::BASE;
    let mut best = f64::INFINITY;
    for arc in arcs {
        let world = scene.base.compose(start);
        for o in &scene.obstacles {
            best = best.min(arc_distance(world, arc, o));
        }
        start = crate::kinematics::advance(start, arc);
    }
    best - w
}

#[cfg(test)]
mod distance_tests {
    use super::*;

    fn dense(start: Pose, arc: &Arc, o: &Obstacle) -> f64 {
        let n = 20_000;
        (0..=n)
            .map(|i| {
                let p = start.transform_point(arc.point_at(arc.length * i as f64 / n as f64));
                o.distance(p)
            })
            .fold(f64::INFINITY, f64::min)
    }

    #[test]
    fn matches_dense_sampling() {
        let obstacles = [
            Obstacle::Segment { a: Point2::new(-0.1, 0.25), b: Point2::new(0.1, 0.25) },
            Obstacle::Segment { a: Point2::new(-0.15, -0.1), b: Point2::new(-0.15, 0.2) },
            Obstacle::Rectangle { min: Point2::new(0.1, 0.3), max: Point2::new(0.2, 0.35) },
            Obstacle::Polygon {
                vertices: alloc::vec![Point2::new(0.0, 0.5), Point2::new(0.1, 0.55), Point2::new(-0.05, 0.6)],
            },
        ];
        let mut rnd = crate::math::xorshift_unit(12345);
        for _ in 0..400 {
            let start = Pose::new(rnd() * 0.4 - 0.2, rnd() * 0.4, rnd() * 6.0 - 3.0);
            let arc = Arc::new(rnd() * 16.0 - 8.0, rnd() * 0.6);
            let arc = if rnd() < 0.1 { Arc::new(0.0, arc.length) } else { arc };
            for o in &obstacles {
                let exact = arc_distance(start, &arc, o);
                let approx = dense(start, &arc, o);
                // Dense sampling over-estimates by at most half a step.
                let step = arc.length / 20_000.0;
                assert!(exact <= approx + 1e-12, "{start:?} {arc:?} {o:?}: {exact} > {approx}");
                assert!(approx - exact <= step + 1e-9, "{start:?} {arc:?} {o:?}: {exact} vs {approx}");
            }
        }
    }
}
