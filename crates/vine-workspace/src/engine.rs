//! The fast engine for docs/MODEL.md section 7's enumeration: exact counts, far
//! fewer operations than the reference loop.
//!
//! How it keeps the counts exact while skipping work:
//! - Every segment's end point, bend and curvature are tabulated once per
//!   (length step, fraction); a segment grown from a pose is one rotation
//!   and a translation of a table entry, the same floating-point operations
//!   `vine_model::tip_pose` performs, so tips are bit-identical.
//! - Samples stream into a per-thread bitset over (cell, heading bin); memory
//!   does not grow with the number of samples. Threads take work items
//!   dynamically and their bitsets are OR-ed; the serial path runs the same
//!   items on one thread, so counts are identical.
//! - All arcs of one fraction grown from one pose share a curvature: each is
//!   a prefix of the longest. One [`ArcScreen`] per (pose, fraction) finds
//!   where obstacles are along it, after which each length's sampled
//!   verdict costs a comparison, or a few reference point tests when a
//!   sample point falls near an obstacle (see `vine_model::collision`).
//!   Arcs from the base are screened once for all work items. Self-collision
//!   is a second screen of the same arcs (`SelfScreen`, prepared once per
//!   pose); one iterator, `ClearArcs`, reads both screens for every loop
//!   over lengths, in the enumeration and in the propagation.
//! - Self-collision depends on the body's shape only and the rule is
//!   mirror-symmetric, so at one lock a first segment and its mirror image
//!   are one work item and share every self screen (`Ctx::final_segments`;
//!   taken only when the tables are exact mirror images, checked).
//! - A body that collides makes every longer chain through it collide, so
//!   the depth-first enumeration prunes colliding prefixes.
//! - A segment of length zero is the same for every fraction: it is
//!   enumerated once and counted n_c times (`samples` and `kept` count
//!   duplicates, as docs/MODEL.md asks).
//! - In scenes with a region of interest, an arc whose bounding disk misses
//!   the region is skipped before any tip is computed.

use std::sync::atomic::{AtomicUsize, Ordering};

use vine_model::collision::ArcScreen;
use vine_model::math::{Point2, sin_cos};
use vine_model::scene::{ObstacleIndex, Region, clearance_limit};
use vine_model::selfcollision::{Body, SelfScreen, TurnWindows};
use vine_model::{Arc, Pose};

use crate::kernel::{Isa, KernelBins, KernelPose, padded, tip_indices, tips_into_set};
use crate::poseset::{Metrics, PoseSet};
use crate::problem::Problem;
use crate::spec::CollisionMode;
use crate::witness::{WitnessRule, Witnesses};

/// Receives progress from a run (called from worker threads).
pub trait Progress: Sync {
    /// A phase named `label` with `total` work items starts.
    fn start(&self, label: &str, total: u64);
    /// `n` more items are done.
    fn advance(&self, n: u64);
}

/// How to run.
#[derive(Clone, Copy, Default)]
pub struct RunOptions<'a> {
    /// Use every core (rayon); the serial path gives identical results.
    pub parallel: bool,
    /// Track a representative kept sample (the tip deepest in the region).
    pub representative: bool,
    /// Progress observer.
    pub progress: Option<&'a dyn Progress>,
    /// With `representative`: choose the kept sample nearest this world
    /// pose instead of the deepest in the region (distance plus 1 mm per
    /// degree of heading difference).
    pub target: Option<Pose>,
    /// With `representative`: how many of the best kept samples to keep,
    /// best first (0 counts as 1); distinct tips only.
    pub witnesses: usize,
    /// The most heap the run may hold, all threads together (bytes);
    /// `None` is [`DEFAULT_MEMORY_LIMIT`]. Checked before anything is
    /// allocated.
    pub memory_limit: Option<u64>,
    /// With `representative` and `target`: only the witnesses are wanted.
    /// Propagation then visits its last layer nearest the target first and
    /// skips every state none of whose tips could be kept (farther from
    /// the target, by the length left, than the witnesses already kept), so
    /// the witnesses are exactly those of a full run while the metrics and
    /// the pose set are partial. The planner's nearest-pose search uses it.
    pub nearest_only: bool,
}

/// The default memory limit of a run: 2 GiB.
pub const DEFAULT_MEMORY_LIMIT: u64 = 2 << 30;

impl RunOptions<'_> {
    /// Threads a run uses: every core of the rayon pool when parallel.
    pub fn threads(&self) -> usize {
        if self.parallel { rayon::current_num_threads() } else { 1 }
    }

    /// Refuse `p` when its memory on this run's threads exceeds the limit.
    pub fn check(&self, p: &Problem) -> Result<(), EngineError> {
        p.check_memory(self.threads(), self.memory_limit.unwrap_or(DEFAULT_MEMORY_LIMIT))
            .map(|_| ())
            .map_err(EngineError::Field)
    }
}

/// A kept sample chosen to show: the one whose tip is deepest inside the
/// region of interest (farthest from the base in free space); ties go to
/// the smallest (j, m) sequence, so the choice is deterministic.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Representative {
    /// (length step, fraction index) of each segment, base first.
    pub steps: Vec<(u32, u32)>,
    /// The segments' arcs (robot frame).
    pub arcs: Vec<Arc>,
    /// The tip in the world frame.
    pub tip: Pose,
    /// How deep the tip is inside the region (m).
    pub depth: f64,
}

/// What a run produces.
#[derive(Clone, Debug)]
pub struct Outcome {
    /// docs/MODEL.md section 7's metrics.
    pub metrics: Metrics,
    /// The reached (cell, bin) pairs.
    pub poses: PoseSet,
    /// The representative sample, when asked for.
    pub representative: Option<Representative>,
    /// The best kept samples, best first (`RunOptions::witnesses` of them at
    /// most); the first is the representative.
    pub witnesses: Vec<Representative>,
}

/// Why a run did not happen, or something that should not happen happened.
#[derive(Debug, thiserror::Error)]
pub enum EngineError {
    /// A value that does not fit (the grid is too fine for the memory limit).
    #[error(transparent)]
    Field(vine_model::FieldError),
    /// A counted tip fell outside the cell window (a bug).
    #[error("internal error: counted tips fell outside the cell window ({0})")]
    OutsideWindow(u64),
}

/// Per (length step, fraction) tables of the final-segment arcs.
pub(crate) struct Tables {
    pub(crate) nl1: usize,
    pub(crate) px: Vec<f64>,
    pub(crate) py: Vec<f64>,
    pub(crate) th: Vec<f64>,
    pub(crate) ell: Vec<f64>,
    /// Local point at half the arc's length (bounding-disk centre).
    pub(crate) mx: Vec<f64>,
    pub(crate) my: Vec<f64>,
    pub(crate) kappa: Vec<f64>,
    /// Self-collision on: whether each arc collides with itself (model
    /// section 7a), indexed like `px`; empty when off.
    pub(crate) own: Vec<bool>,
    /// Per row: the first length step whose arc collides with itself
    /// (n_L + 1 if none); every shorter arc of the row is clear of itself.
    pub(crate) own_first: Vec<u32>,
}

impl Tables {
    /// Tabulate every (j, m) arc; `midpoints` also tabulates each arc's
    /// half-length point (for region pruning). Rows are computed in parallel
    /// when `parallel`; the values do not depend on it.
    fn new(p: &Problem, midpoints: bool, parallel: bool) -> Self {
        use rayon::prelude::*;
        let nl = p.spec.nl;
        let nc = p.spec.nc;
        // Rows padded past n_L so a kernel may compute whole vectors; the
        // padding repeats the last entry.
        let nl1 = padded(nl as usize + 1) + crate::kernel::LANES;
        let row = |m: u32| -> Vec<[f64; 6]> {
            let mut out = Vec::with_capacity(nl1);
            for j in 0..=nl {
                let arc = p.grid.arc(j, m);
                let e = arc.end_point();
                let h = if midpoints { arc.point_at(arc.length / 2.0) } else { e };
                out.push([e.x, e.y, arc.bend, arc.length, h.x, h.y]);
            }
            let last = out[nl as usize];
            out.resize(nl1, last);
            out
        };
        let rows: Vec<Vec<[f64; 6]>> =
            if parallel { (0..nc).into_par_iter().map(row).collect() } else { (0..nc).map(row).collect() };
        let column = |k: usize| -> Vec<f64> { rows.iter().flat_map(|r| r.iter().map(move |v| v[k])).collect() };
        let kappa = (0..nc).map(|m| p.grid.arc(nl, m).curvature()).collect();
        let (mx, my) = if midpoints { (column(4), column(5)) } else { (Vec::new(), Vec::new()) };
        let mut t = Tables {
            nl1,
            px: column(0),
            py: column(1),
            th: column(2),
            ell: column(3),
            mx,
            my,
            kappa,
            own: Vec::new(),
            own_first: Vec::new(),
        };
        t.fill_own(p, 0..nc);
        t
    }

    /// The self-collision tables of rows `ms` (the table's rows 0.. in
    /// order), when the problem has a self-collision rule.
    fn fill_own(&mut self, p: &Problem, ms: std::ops::Range<u32>) {
        self.own.clear();
        self.own_first.clear();
        let Some(rule) = p.self_rule else { return };
        let nl = p.spec.nl;
        for m in ms {
            let mut first = nl + 1;
            let windows = TurnWindows::new(&rule, p.grid.arc(nl, m).curvature());
            for jj in 0..self.nl1 {
                let j = (jj as u32).min(nl);
                let hit = j > 0 && windows.arc_collides(&rule, p.grid.arc(j, m), p.spec.spacing);
                if hit && first > nl {
                    first = j;
                }
                self.own.push(hit);
            }
            self.own_first.push(first);
        }
    }

    /// Whether row n_c - 1 - m is the mirror image of row m (x and the
    /// bend negated, y and the length equal, the same own-arc verdicts),
    /// bit for bit, for every m: true of the reference grid, whose
    /// fractions are exactly odd in m - (n_c - 1) / 2, when the arithmetic
    /// is sign-symmetric, and checked here rather than assumed.
    fn mirrored(&self, nc: u32) -> bool {
        let rows = self.kappa.len() == nc as usize && self.px.len() == nc as usize * self.nl1;
        rows && (0..nc).all(|m| {
            let (a, b) = (self.row(m), self.row(nc - 1 - m));
            self.kappa[m as usize] == -self.kappa[(nc - 1 - m) as usize]
                && (0..self.nl1).all(|j| {
                    self.px[a + j] == -self.px[b + j]
                        && self.py[a + j] == self.py[b + j]
                        && self.th[a + j] == -self.th[b + j]
                        && self.ell[a + j] == self.ell[b + j]
                        && self.own.get(a + j) == self.own.get(b + j)
                })
        })
    }

    /// Whether arc (row `trow`, step `j`) collides with itself.
    #[inline(always)]
    pub(crate) fn own(&self, trow: u32, j: u32) -> bool {
        !self.own.is_empty() && self.own[self.row(trow) + j as usize]
    }

    /// No rows (k = 0 computes its rows on the fly, each used once).
    fn empty(p: &Problem) -> Self {
        Tables {
            nl1: padded(p.spec.nl as usize + 1) + crate::kernel::LANES,
            px: Vec::new(),
            py: Vec::new(),
            th: Vec::new(),
            ell: Vec::new(),
            mx: Vec::new(),
            my: Vec::new(),
            kappa: Vec::new(),
            own: Vec::new(),
            own_first: Vec::new(),
        }
    }

    /// Make this a one-row table of fraction `m` (reusing its storage).
    fn fill_row(&mut self, p: &Problem, m: u32, midpoints: bool) {
        let nl = p.spec.nl;
        let n = self.nl1;
        for v in [&mut self.px, &mut self.py, &mut self.th, &mut self.ell, &mut self.mx, &mut self.my] {
            v.resize(n, 0.0);
        }
        for jj in 0..n {
            let j = (jj as u32).min(nl);
            if j < jj as u32 {
                let last = nl as usize;
                (self.px[jj], self.py[jj], self.th[jj], self.ell[jj]) =
                    (self.px[last], self.py[last], self.th[last], self.ell[last]);
                (self.mx[jj], self.my[jj]) = (self.mx[last], self.my[last]);
                continue;
            }
            let arc = p.grid.arc(j, m);
            let e = arc.end_point();
            (self.px[jj], self.py[jj], self.th[jj], self.ell[jj]) = (e.x, e.y, arc.bend, arc.length);
            if midpoints {
                let h = arc.point_at(arc.length / 2.0);
                (self.mx[jj], self.my[jj]) = (h.x, h.y);
            }
        }
        self.kappa.clear();
        self.kappa.push(p.grid.arc(nl, m).curvature());
        self.fill_own(p, m..m + 1);
    }

    #[inline(always)]
    pub(crate) fn row(&self, m: u32) -> usize {
        m as usize * self.nl1
    }
}

/// The scene's base pose with its trig computed once.
#[derive(Clone, Copy, Debug)]
pub(crate) struct BaseFrame {
    pose: Pose,
    s: f64,
    c: f64,
    /// The base is the robot frame (world poses are robot poses).
    identity: bool,
}

impl BaseFrame {
    fn new(pose: Pose) -> Self {
        let (s, c) = sin_cos(pose.phi);
        BaseFrame { pose, s, c, identity: pose == Pose::BASE }
    }

    /// The world pose of a robot-frame pose: `base.compose(p)`,
    /// bit-identical.
    #[inline(always)]
    pub(crate) fn world(&self, p: Pose) -> Pose {
        if self.identity {
            return p;
        }
        let q = self.pose.transform_point_sc(self.s, self.c, p.position());
        Pose::new(q.x, q.y, self.pose.phi + p.phi)
    }

    /// The robot-frame position of a world point (the inverse of
    /// [`BaseFrame::world`], up to rounding).
    #[inline]
    pub(crate) fn robot(&self, q: Point2) -> Point2 {
        if self.identity {
            return q;
        }
        let (dx, dy) = (q.x - self.pose.x, q.y - self.pose.y);
        Point2::new(self.c * dx - self.s * dy, self.s * dx + self.c * dy)
    }

    /// The base as the kernel takes it (`None` when it is the identity).
    #[inline(always)]
    fn kernel(&self) -> Option<(Pose, f64, f64)> {
        (!self.identity).then_some((self.pose, self.s, self.c))
    }
}

/// The scene's region of interest as the loops test it.
#[derive(Clone, Copy, Debug)]
pub(crate) struct RegionTest {
    /// Its bounding box, tested in the kernel (`None`: every pose counts).
    pub(crate) bbox: Option<[f64; 4]>,
    /// A polygon (a kernel's box test is then not the whole test).
    polygon: bool,
}

impl RegionTest {
    fn new(region: &Region) -> Self {
        let (lo, hi) = region.bounds();
        RegionTest {
            bbox: (*region != Region::All).then_some([lo.x, hi.x, lo.y, hi.y]),
            polygon: matches!(region, Region::Polygon { .. }),
        }
    }

    /// Whether the disk about `c` (world) of radius `r` misses the box.
    #[inline]
    fn misses(&self, c: Point2, r: f64) -> bool {
        self.bbox.is_some_and(|[x0, x1, y0, y1]| c.x + r <= x0 || c.x - r >= x1 || c.y + r <= y0 || c.y - r >= y1)
    }

    /// How far `q` (world) lies outside the box along x and along y (zeros
    /// inside it); `None` without a box.
    #[inline]
    fn offset(&self, q: Point2) -> Option<(f64, f64)> {
        self.bbox.map(|[x0, x1, y0, y1]| ((x0 - q.x).max(q.x - x1).max(0.0), (y0 - q.y).max(q.y - y1).max(0.0)))
    }

    /// The distance from `q` (world) to the box (0 inside it, or without
    /// one).
    #[inline]
    fn gap(&self, q: Point2) -> f64 {
        self.offset(q).map_or(0.0, |(dx, dy)| dx.hypot(dy))
    }

    /// Whether a point `reach` from `q` (world) can be in the box.
    #[inline]
    pub(crate) fn within_reach(&self, q: Point2, reach: f64) -> bool {
        self.offset(q).is_none_or(|(dx, dy)| dx * dx + dy * dy <= reach * reach)
    }
}

/// Nearest only: the test of one row of last segments from a pose against
/// the witnesses' bar ([`Ctx::row_bound`]).
struct RowBound {
    /// The target position in the pose's frame.
    goal: Point2,
    /// The pose's heading (world) minus the target's, in [0, 2 pi).
    turn: f64,
    /// The witnesses' bar: a tip scoring over it is not kept.
    far: f64,
}

/// What [`RowBound`] needs of one row of last segments (fraction m,
/// lengths 1..=jmax), from the tables ([`RowShape::of`]).
#[derive(Clone, Copy)]
struct RowShape {
    /// The smaller of the bends of lengths 1 and jmax, in [0, 2 pi).
    lo: f64,
    /// The difference of those bends.
    span: f64,
    /// The midpoint of the longest arc (local), and that arc's length.
    mx: f64,
    my: f64,
    ell: f64,
    /// The circle's centre (1 / kappa, 0) and radius; radius -inf for a
    /// straight row (no circle term).
    cx: f64,
    radius: f64,
}

impl RowShape {
    #[inline]
    fn of(t: &Tables, trow: u32, jmax: usize) -> Self {
        let (row, kappa) = (t.row(trow), t.kappa[trow as usize]);
        let i = row + jmax;
        let (a, b) = (t.th[row + 1], t.th[i]);
        let curved = kappa.abs() > 1e-6;
        RowShape {
            lo: a.min(b).rem_euclid(core::f64::consts::TAU),
            span: (b - a).abs(),
            mx: t.mx[i],
            my: t.my[i],
            ell: t.ell[i],
            cx: if curved { 1.0 / kappa } else { 0.0 },
            radius: if curved { 1.0 / kappa.abs() } else { f64::NEG_INFINITY },
        }
    }
}

impl RowBound {
    /// Whether a tip of a row may score within the bar: its score is at
    /// least a lower bound of its distance from the target (the arc lies
    /// within half its length of its midpoint, and on its circle) plus one
    /// of its heading difference (the row's headings run between its two
    /// end bends). Branch-free, so the rows from one pose vectorise
    /// ([`NearRows::wanted`]); the heading is wrapped from its parts, each
    /// in [0, 2 pi), so one subtraction does it.
    #[inline(always)]
    fn admits(&self, r: RowShape) -> bool {
        let tau = core::f64::consts::TAU;
        let g = self.goal;
        let u = self.turn + r.lo;
        let u = if u >= tau { u - tau } else { u };
        let off = if u + r.span >= tau { 0.0 } else { u.min(tau - u - r.span).max(0.0) };
        let heading = 1e-3 * (off.to_degrees() - 1e-9);
        let to_mid = ((r.mx - g.x) * (r.mx - g.x) + (r.my - g.y) * (r.my - g.y)).sqrt();
        let by_mid = to_mid - r.ell / 2.0 - 1e-9 * (1.0 + to_mid + r.ell);
        let to_centre = ((r.cx - g.x) * (r.cx - g.x) + g.y * g.y).sqrt();
        let by_circle = (to_centre - r.radius).abs() - 1e-9 * (1.0 + to_centre + r.radius);
        let by_circle = if r.radius > 0.0 { by_circle } else { f64::NEG_INFINITY };
        by_mid.max(by_circle).max(0.0) + heading <= self.far
    }

    /// Whether no tip of row `trow` of `t` (lengths 1..=jmax, jmax >= 1)
    /// can score within the bar ([`Ctx::row_cannot_improve`]).
    #[inline]
    fn refuses(&self, t: &Tables, trow: u32, jmax: usize) -> bool {
        !self.admits(RowShape::of(t, trow, jmax))
    }
}

/// Nearest only: the [`RowShape`]s of the tables laid out by length,
/// `(jmax - 1) * n_c + m` (lengths 1..=n_L, every fraction), each field in
/// its own array, so that the rows from one pose are tested in one loop
/// the compiler vectorises ([`NearRows::wanted`]).
pub(crate) struct NearRows {
    nc: usize,
    lo: Vec<f64>,
    span: Vec<f64>,
    mx: Vec<f64>,
    my: Vec<f64>,
    ell: Vec<f64>,
    cx: Vec<f64>,
    radius: Vec<f64>,
}

impl NearRows {
    fn new(t: &Tables, nl: u32, nc: u32) -> Self {
        let n = nl as usize * nc as usize;
        let mut r = NearRows {
            nc: nc as usize,
            lo: Vec::with_capacity(n),
            span: Vec::with_capacity(n),
            mx: Vec::with_capacity(n),
            my: Vec::with_capacity(n),
            ell: Vec::with_capacity(n),
            cx: Vec::with_capacity(n),
            radius: Vec::with_capacity(n),
        };
        for jmax in 1..=nl as usize {
            for m in 0..nc {
                let s = RowShape::of(t, m, jmax);
                r.lo.push(s.lo);
                r.span.push(s.span);
                r.mx.push(s.mx);
                r.my.push(s.my);
                r.ell.push(s.ell);
                r.cx.push(s.cx);
                r.radius.push(s.radius);
            }
        }
        r
    }

    /// `wanted[m]`: whether a tip of row m (lengths 1..=jmax) may score
    /// within `rb`'s bar ([`RowBound::admits`]), every row at once.
    #[inline]
    fn wanted(&self, rb: &RowBound, jmax: usize, wanted: &mut [bool]) {
        let at = (jmax - 1) * self.nc..jmax * self.nc;
        let rows = self.lo[at.clone()]
            .iter()
            .zip(&self.span[at.clone()])
            .zip(self.mx[at.clone()].iter().zip(&self.my[at.clone()]))
            .zip(self.ell[at.clone()].iter().zip(self.cx[at.clone()].iter().zip(&self.radius[at])));
        for (w, (((&lo, &span), (&mx, &my)), (&ell, (&cx, &radius)))) in wanted.iter_mut().zip(rows) {
            *w = rb.admits(RowShape { lo, span, mx, my, ell, cx, radius });
        }
    }
}

pub(crate) struct Ctx<'a> {
    pub(crate) p: &'a Problem<'a>,
    pub(crate) t: Tables,
    /// Obstacle screens of the arcs from the base, per fraction (one lock
    /// or more, with obstacles).
    pub(crate) top: Vec<ArcScreen>,
    pub(crate) obstacles: bool,
    /// No region, no witnesses: the lengths of a row below its first
    /// possible block (obstacles and self-collision) go to the kernel.
    pub(crate) kernel_rows: bool,
    pub(crate) exact: bool,
    pub(crate) isa: Isa,
    pub(crate) bins: KernelBins,
    pub(crate) frame: BaseFrame,
    pub(crate) region: RegionTest,
    /// Witnesses wanted: each worker then carries a [`Witnesses`] sink.
    pub(crate) witness: Option<WitnessRule>,
    /// Self-collision verdicts of a body serve its mirror image too: one
    /// lock, self-collision on, and rows n_c - 1 - m the exact mirror images
    /// of rows m ([`Tables::mirrored`]). See [`Ctx::final_segments`].
    pub(crate) mirror: bool,
    /// A grid of the obstacles for scenes with many (see [`INDEX_FROM`]).
    pub(crate) index: Option<ObstacleIndex>,
    /// Only the witnesses nearest a target are wanted
    /// (`RunOptions::nearest_only`): rows none of whose tips could be kept
    /// are skipped ([`Ctx::row_cannot_improve`]).
    pub(crate) nearest: bool,
    /// Nearest only, with tables: their rows as [`NearRows`].
    pub(crate) near_rows: Option<NearRows>,
    /// The run uses every core (`RunOptions::parallel`).
    pub(crate) parallel: bool,
}

/// Scenes with at least this many obstacles are screened through an
/// [`ObstacleIndex`] (cells of 2 w): with fewer, looking at all of them is
/// as fast.
pub(crate) const INDEX_FROM: usize = 8;

enum Item {
    /// The first segment empty (one enumeration for n_c fractions).
    Empty,
    /// The first segment (j, m).
    Seg(u32, u32),
    /// The first segments (j, m) and its mirror image (j, n_c - 1 - m),
    /// m < n_c - 1 - m ([`Ctx::mirror`]).
    Pair(u32, u32),
}

pub(crate) struct Worker {
    pub(crate) set: PoseSet,
    pub(crate) kept: u64,
    pub(crate) outside: u64,
    pub(crate) screen: ArcScreen,
    pub(crate) scratch: Vec<f64>,
    pub(crate) path: Vec<(u32, u32)>,
    /// The witness sink, when witnesses are wanted.
    pub(crate) witnesses: Option<Witnesses>,
    pub(crate) idx: Vec<i64>,
    /// The body so far (self-collision), and per depth the screen of the
    /// next arcs against it (index k for the last segment).
    pub(crate) body: Body,
    pub(crate) sscreens: Vec<SelfScreen>,
    /// Propagation: the steps of the state being extended.
    pub(crate) steps: Vec<(u32, u32)>,
    /// k = 0: the row of the fraction being enumerated.
    row: Option<Tables>,
    /// Nearest only: per fraction, whether a tip of the last segment from
    /// `rows_for` (pose, lengths 1..=jmax) may be kept
    /// ([`Ctx::wanted_rows`]); made once per pose.
    rows: Vec<bool>,
    rows_for: Option<(Pose, usize)>,
    /// Propagation of a sparse layer: the offers made, each `key << 64 |
    /// packed state` (merged after the workers join).
    pub(crate) offers: Vec<u128>,
    /// How often the obstacle screens of recent last-segment rows found a
    /// certain block within the row's first [`PREFIX`]: a running mean of
    /// 0 and 1 (see [`Ctx::screen_row`]).
    pub(crate) prefix_hits: f64,
    /// Rows whose screen of the prefix alone answered (a count for the
    /// tests: that the path runs).
    pub(crate) prefix_screens: u64,
}

/// The share of a row's length an obstacle screen first looks at when
/// recent rows were mostly blocked within it ([`Ctx::screen_row`]).
const PREFIX: f64 = 1.0 / 3.0;

/// Screen the prefix first when the running share of rows blocked within
/// it is above this: a screen's cost grows with the length it looks at,
/// so the prefix costs about a third of the row's screen and pays when
/// more than about a third of the rows need no more. (Measured: clutter 10,
/// where few rows are blocked early, no slower than screening whole rows.)
const PREFIX_FROM: f64 = 0.3;

/// Weight of the newest row in the running share.
const PREFIX_WEIGHT: f64 = 1.0 / 32.0;

/// Run the enumeration.
pub fn run(p: &Problem, opts: &RunOptions) -> Result<Outcome, EngineError> {
    run_counting(p, opts).map(|(out, _)| out)
}

/// [`run`], with the number of last-segment rows its obstacle screens
/// answered from a prefix ([`Ctx::screen_row`]).
fn run_counting(p: &Problem, opts: &RunOptions) -> Result<(Outcome, u64), EngineError> {
    opts.check(p)?;
    let spec = p.spec;
    let ctx = Ctx::new(p, opts);
    let items: Vec<Item> = if spec.locks == 0 {
        (0..spec.nc).map(|m| Item::Seg(0, m)).collect()
    } else {
        let mut v = vec![Item::Empty];
        for j in 1..=spec.nl {
            for m in 0..spec.nc {
                let image = spec.nc - 1 - m;
                if !ctx.mirror {
                    v.push(Item::Seg(j, m));
                } else if m < image {
                    v.push(Item::Pair(j, m));
                } else if m == image {
                    v.push(Item::Seg(j, m));
                }
            }
        }
        v
    };
    let acc = ctx.drive("enumerating", items.len(), opts, |wk, i| ctx.item(wk, &items[i]));
    let samples = u64::try_from(spec.samples()).unwrap_or(u64::MAX);
    let prefixes = acc.prefix_screens;
    Ok((ctx.finish(acc, samples)?, prefixes))
}

impl<'a> Ctx<'a> {
    /// Tables, screens from the base and kernel constants for `p`.
    pub(crate) fn new(p: &'a Problem<'a>, opts: &RunOptions) -> Self {
        let nearest = opts.nearest_only && opts.representative && opts.target.is_some();
        let midpoints = p.scene.region != Region::All || nearest;
        // The enumeration of k = 0 uses each row once and builds it on the
        // fly; everything else reuses the tables.
        let on_the_fly = p.spec.locks == 0 && p.spec.method == crate::spec::Method::Enumerate;
        let t = if on_the_fly { Tables::empty(p) } else { Tables::new(p, midpoints, opts.parallel) };
        let near_rows = (nearest && !on_the_fly).then(|| NearRows::new(&t, p.spec.nl, p.spec.nc));
        let obstacles = p.has_obstacles();
        let spec = p.spec;
        let base = p.scene.base;
        let top: Vec<ArcScreen> = if obstacles && spec.locks >= 1 {
            (0..spec.nc)
                .map(|m| {
                    let len = t.ell[t.row(m) + spec.nl as usize];
                    ArcScreen::new(&p.scene, Pose::BASE, t.kappa[m as usize], len, p.w, spec.spacing)
                })
                .collect()
        } else {
            Vec::new()
        };
        let mirror = p.self_rule.is_some()
            && spec.locks == 1
            && spec.method == crate::spec::Method::Enumerate
            && t.mirrored(spec.nc);
        Ctx {
            p,
            t,
            top,
            obstacles,
            kernel_rows: p.scene.region == Region::All && !opts.representative,
            exact: spec.collision == CollisionMode::Exact,
            isa: Isa::detect(),
            bins: p.bins,
            frame: BaseFrame::new(base),
            region: RegionTest::new(&p.scene.region),
            witness: opts.representative.then_some(WitnessRule { keep: opts.witnesses.max(1), target: opts.target }),
            mirror,
            index: (p.scene.obstacles.len() >= INDEX_FROM)
                .then(|| ObstacleIndex::new(&p.scene.obstacles, p.w + 1e-6, 2.0 * p.w)),
            near_rows,
            parallel: opts.parallel,
            nearest,
        }
    }

    /// A worker's empty state.
    pub(crate) fn worker(&self) -> Worker {
        let spec = self.p.spec;
        let set = self.p.pose_set();
        assert!(self.bins.indexes(&set), "kernel constants and pose set disagree");
        Worker {
            set,
            kept: 0,
            outside: 0,
            screen: ArcScreen::default(),
            scratch: Vec::new(),
            path: Vec::with_capacity(spec.locks as usize + 1),
            witnesses: self.witness.map(Witnesses::new),
            idx: vec![0; padded(spec.nl as usize).max(crate::kernel::LANES)],
            body: Body::new(),
            sscreens: vec![SelfScreen::default(); spec.locks as usize + 1],
            steps: Vec::new(),
            row: None,
            rows: vec![false; spec.nc as usize],
            rows_for: None,
            offers: Vec::new(),
            prefix_hits: 0.0,
            prefix_screens: 0,
        }
    }

    /// Run `f` on items 0..n, taken dynamically by every core (or one), and
    /// merge the workers.
    pub(crate) fn drive(
        &self,
        label: &str,
        n: usize,
        opts: &RunOptions,
        f: impl Fn(&mut Worker, usize) + Sync,
    ) -> Worker {
        if let Some(pr) = opts.progress {
            pr.start(label, n as u64);
        }
        // Items are claimed in chunks, small enough (about 256 per thread)
        // that the threads finish together, so that claiming and progress
        // cost nothing beside the cheapest items.
        let chunk = (n / (256 * opts.threads())).clamp(1, 64);
        let next = AtomicUsize::new(0);
        let work = || {
            let mut wk = self.worker();
            loop {
                let from = next.fetch_add(chunk, Ordering::Relaxed);
                if from >= n {
                    break;
                }
                let to = (from + chunk).min(n);
                for i in from..to {
                    f(&mut wk, i);
                }
                if let Some(pr) = opts.progress {
                    pr.advance((to - from) as u64);
                }
            }
            wk
        };
        let workers: Vec<Worker> = if opts.parallel { rayon::broadcast(|_| work()) } else { vec![work()] };
        let mut iter = workers.into_iter();
        let mut acc = iter.next().expect("at least one worker");
        for mut w in iter {
            acc.set.union_with(&w.set);
            acc.offers.append(&mut w.offers);
            acc.kept += w.kept;
            acc.outside += w.outside;
            acc.prefix_screens += w.prefix_screens;
            if let (Some(a), Some(b)) = (&mut acc.witnesses, w.witnesses) {
                a.merge(b);
            }
        }
        acc
    }

    /// Metrics and representative of merged workers.
    pub(crate) fn finish(&self, mut acc: Worker, samples: u64) -> Result<Outcome, EngineError> {
        let p = self.p;
        if acc.set.trash_hits() {
            acc.outside += 1;
        }
        if acc.outside > 0 {
            return Err(EngineError::OutsideWindow(acc.outside));
        }
        let metrics = Metrics::of_on(&acc.set, samples, acc.kept, p.spec.cell, p.spec.bin_deg, self.parallel);
        let witnesses: Vec<Representative> = acc
            .witnesses
            .map(|w| w.best)
            .unwrap_or_default()
            .into_iter()
            .map(|(depth, steps, tip)| Representative {
                arcs: steps.iter().map(|&(j, m)| p.grid.arc(j, m)).collect(),
                steps,
                tip,
                depth,
            })
            .collect();
        Ok(Outcome { metrics, poses: acc.set, representative: witnesses.first().cloned(), witnesses })
    }
}

/// The obstacle screen a [`ClearArcs`] tests with: made already, or made
/// on the first verdict it needs (so a fraction whose every tip is filtered
/// out first never pays for it).
pub(crate) enum Obstacles<'c> {
    /// The scene has no obstacles.
    None,
    /// A screen made for the pose and fraction.
    Ready(&'c ArcScreen),
    /// Reset `screen` for the arc of curvature `kappa` and length `len`
    /// from `pose` when first needed.
    Lazy { screen: &'c mut ArcScreen, scratch: &'c mut Vec<f64>, pose: Pose, kappa: f64, len: f64, ready: bool },
}

/// The self screen a [`ClearArcs`] tests with: a screen prepared for the
/// pose (or any screen, self-collision off), screened for the row already
/// or to be screened for curvature and length `todo` on the first verdict
/// that needs it (so a row whose every tip is filtered out or blocked by an
/// obstacle first never pays for it). The two ends of a mirror pair share
/// one.
pub(crate) struct SelfRow<'s> {
    screen: &'s mut SelfScreen,
    /// The row, its curvature and length.
    todo: Option<(u32, f64, f64)>,
}

impl<'s> SelfRow<'s> {
    /// A screen already screened for the row.
    pub(crate) fn ready(screen: &'s mut SelfScreen) -> Self {
        SelfRow { screen, todo: None }
    }

    /// A prepared screen to screen for row `trow` of `t` up to neutral
    /// length `len` when first needed.
    fn lazy(screen: &'s mut SelfScreen, t: &Tables, trow: u32, len: f64) -> Self {
        SelfRow { screen, todo: Some((trow, t.kappa[trow as usize], len)) }
    }

    /// The screen, screened now if it was not.
    #[inline]
    fn get(&mut self, ctx: &Ctx) -> &SelfScreen {
        if let (Some((trow, kappa, len)), Some(rule)) = (self.todo.take(), &ctx.p.self_rule) {
            self.screen.screen_row(rule, trow as usize, kappa, len);
        }
        self.screen
    }

    /// The screen if it has been screened.
    #[inline]
    fn peek(&self) -> Option<&SelfScreen> {
        self.todo.is_none().then_some(&*self.screen)
    }
}

/// The lengths j of the arcs of one fraction from one pose that are clear
/// of obstacles and of the body so far, in increasing order: the one
/// screen / verdict / blocked-from loop of the enumeration and the
/// propagation ([`Ctx::clear_arcs`]). A length the `keep` filter refuses is
/// skipped before any screen is looked at (so the filter must be a plain
/// test, asked once per length). It ends early where a screen proves every
/// longer arc blocked.
pub(crate) struct ClearArcs<'c, 'a, 's, F> {
    ctx: &'c Ctx<'a>,
    t: &'c Tables,
    trow: u32,
    m: u32,
    /// The last length tried, and the longest.
    j: u32,
    jmax: u32,
    obstacles: Obstacles<'c>,
    sscreen: &'c mut SelfRow<'s>,
    self_from: u32,
    keep: F,
}

impl<F: FnMut(u32) -> bool> Iterator for ClearArcs<'_, '_, '_, F> {
    type Item = u32;

    #[inline]
    fn next(&mut self) -> Option<u32> {
        let ctx = self.ctx;
        let row = self.t.row(self.trow);
        while self.j < self.jmax {
            self.j += 1;
            let j = self.j;
            // The filter first: most tips of a region's rows fall outside
            // it. Skipping one before the break below changes nothing, as
            // the next kept length is longer and breaks as well.
            if !(self.keep)(j) {
                continue;
            }
            let ell = self.t.ell[row + j as usize];
            let test_self = j > self.self_from && ctx.p.self_rule.is_some();
            if test_self && self.sscreen.peek().is_some_and(|s| ell >= s.blocked_from()) {
                break; // this and every longer arc collide with the body
            }
            let screen: Option<&ArcScreen> = match &mut self.obstacles {
                Obstacles::None => None,
                Obstacles::Ready(screen) => Some(*screen),
                Obstacles::Lazy { screen, scratch, pose, kappa, len, ready } => {
                    if !*ready {
                        let p = ctx.p;
                        let ix = ctx.index.as_ref();
                        screen.reset_among(&p.scene, ix, *pose, *kappa, *len, p.w, p.spec.spacing, scratch);
                        *ready = true;
                    }
                    Some(&**screen)
                }
            };
            if let Some(screen) = screen {
                let arc = ctx.p.grid.arc(j, self.m);
                if !ctx.verdict(screen, &arc) {
                    if arc.length >= screen.blocked_from() {
                        break;
                    }
                    continue;
                }
            }
            if test_self {
                let sscreen = self.sscreen.get(ctx);
                if ell >= sscreen.blocked_from() {
                    break;
                }
                if !ctx.self_clear(self.t, sscreen, self.trow, j, ell) {
                    continue;
                }
            }
            return Some(j);
        }
        self.j = self.jmax;
        None
    }
}

impl<'a> Ctx<'a> {
    /// The world pose of a robot-frame pose: `base.compose(p)` with the
    /// base's trig computed once (bit-identical).
    #[inline(always)]
    pub(crate) fn world(&self, p: Pose) -> Pose {
        self.frame.world(p)
    }

    #[inline(always)]
    pub(crate) fn start_clear(&self, pose: Pose) -> bool {
        if !self.obstacles {
            return true;
        }
        let q = self.world(pose).position();
        match &self.index {
            None => self.p.scene.point_clear(q, self.p.w),
            Some(ix) => {
                let lim = clearance_limit(self.p.w);
                ix.near_point(q, |i| self.p.scene.obstacles[i as usize].distance_squared(q) >= lim)
            }
        }
    }

    #[inline(always)]
    pub(crate) fn verdict(&self, screen: &ArcScreen, arc: &Arc) -> bool {
        if self.exact {
            screen.exact_clear(arc.length)
        } else {
            screen.sampled_clear_among(&self.p.scene, self.index.as_ref(), arc, self.p.w, self.p.spec.spacing)
        }
    }

    /// Kernel indices on `bins` of the tips of `n` arcs of row `trow` of
    /// `t`, length steps `first ..`, grown from `at` (rows are padded past
    /// n_L by a whole vector, so a padded `n` fits).
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    pub(crate) fn row_tips(
        &self,
        bins: &KernelBins,
        at: &KernelPose,
        t: &Tables,
        trow: u32,
        first: usize,
        n: usize,
        idx: &mut [i64],
    ) {
        let r = t.row(trow) + first..t.row(trow) + first + n;
        tip_indices(self.isa, bins, at, &t.px[r.clone()], &t.py[r.clone()], &t.th[r], &mut idx[..n]);
    }

    /// The bend of arc (j, m) of the tables.
    #[inline(always)]
    pub(crate) fn bend(&self, j: u32, m: u32) -> f64 {
        self.t.th[self.t.row(m) + j as usize]
    }

    #[inline(always)]
    pub(crate) fn child(&self, pose: Pose, s: f64, c: f64, i: usize) -> Pose {
        let q = pose.transform_point_sc(s, c, Point2::new(self.t.px[i], self.t.py[i]));
        Pose::new(q.x, q.y, pose.phi + self.t.th[i])
    }

    fn item(&self, wk: &mut Worker, item: &Item) {
        let spec = self.p.spec;
        if spec.locks == 0 {
            if let Item::Seg(_, m) = *item
                && self.start_clear(Pose::BASE)
            {
                let mut row = wk.row.take().unwrap_or_else(|| Tables::empty(self.p));
                row.fill_row(self.p, m, self.region.bbox.is_some() || self.nearest);
                // The body is empty: the screen finds nothing, own arcs only.
                let mut sscreen = std::mem::take(&mut wk.sscreens[0]);
                let nl = spec.nl as usize;
                if !self.row_misses_region(&row, 0, Pose::BASE, (0.0, 1.0), nl)
                    && !self.row_cannot_improve(wk, &row, 0, Pose::BASE, (0.0, 1.0), nl)
                {
                    self.self_prepare(&mut sscreen, &wk.body, &row, Pose::BASE, spec.nl as usize);
                    let mut srow = SelfRow::lazy(&mut sscreen, &row, 0, row.ell[spec.nl as usize]);
                    self.final_fraction(wk, &row, 0, Pose::BASE, 0, 1, m, Some((0.0, 1.0)), &mut srow);
                }
                wk.sscreens[0] = sscreen;
                wk.row = Some(row);
            }
            return;
        }
        if !self.start_clear(Pose::BASE) {
            return;
        }
        match *item {
            Item::Empty => {
                let child = self.child(Pose::BASE, 0.0, 1.0, self.t.row(0));
                wk.path.push((0, 0));
                self.visit(wk, 1, child, 0, spec.nc as u64);
                wk.path.pop();
            }
            Item::Seg(j, m) => {
                let arc = self.p.grid.arc(j, m);
                if self.obstacles && !self.verdict(&self.top[m as usize], &arc) {
                    return;
                }
                if self.t.own(m, j) {
                    return;
                }
                let child = self.child(Pose::BASE, 0.0, 1.0, self.t.row(m) + j as usize);
                wk.path.push((j, m));
                self.push_body(wk, Pose::BASE, arc);
                self.visit(wk, 1, child, j, 1);
                self.pop_body(wk);
                wk.path.pop();
            }
            Item::Pair(j, m) => {
                // One lock: the first segment and its mirror image, each
                // counted only if clear of the obstacles; the body pushed is
                // the first one's whether or not it is.
                let image = spec.nc - 1 - m;
                if self.t.own(m, j) {
                    return; // and so does the image (`Tables::mirrored`)
                }
                let clear = |m: u32| !self.obstacles || self.verdict(&self.top[m as usize], &self.p.grid.arc(j, m));
                let end = |m: u32| self.child(Pose::BASE, 0.0, 1.0, self.t.row(m) + j as usize);
                let (live, second) = (clear(m), clear(image).then(|| end(image)));
                if !live && second.is_none() {
                    return;
                }
                wk.path.push((j, m));
                self.push_body(wk, Pose::BASE, self.p.grid.arc(j, m));
                self.final_segments(wk, (end(m), live), second, j, 1);
                self.pop_body(wk);
                wk.path.pop();
            }
        }
    }

    /// Segments `depth + 1 ..` from `pose` with `used` length steps spent;
    /// `weight` identical enumerations stand behind this prefix.
    fn visit(&self, wk: &mut Worker, depth: u32, pose: Pose, used: u32, weight: u64) {
        let spec = self.p.spec;
        if depth == spec.locks {
            self.final_segment(wk, pose, used, weight);
            return;
        }
        if !self.start_clear(pose) {
            return;
        }
        let (s, c) = sin_cos(pose.phi);
        // The empty segment, once for all fractions.
        let child = self.child(pose, s, c, self.t.row(0));
        wk.path.push((0, 0));
        self.visit(wk, depth + 1, child, used, weight * spec.nc as u64);
        wk.path.pop();
        let jmax = spec.nl - used;
        let mut sscreen = std::mem::take(&mut wk.sscreens[depth as usize]);
        self.self_prepare(&mut sscreen, &wk.body, &self.t, pose, jmax as usize);
        for m in 0..spec.nc {
            let row = self.t.row(m);
            let len = self.t.ell[row + jmax as usize];
            // The recursion reuses wk.screen; this level keeps its own.
            let mut screen = std::mem::take(&mut wk.screen);
            self.screen_fraction(&mut screen, &mut wk.scratch, &mut sscreen, &self.t, m, pose, len);
            let obstacles = self.obstacles(&screen);
            let mut srow = SelfRow::ready(&mut sscreen);
            for j in self.clear_arcs(&self.t, m, m, (0, jmax), obstacles, &mut srow, 0, |_| true) {
                let child = self.child(pose, s, c, row + j as usize);
                wk.path.push((j, m));
                self.push_body(wk, pose, self.p.grid.arc(j, m));
                self.visit(wk, depth + 1, child, used + j, weight);
                self.pop_body(wk);
                wk.path.pop();
            }
            wk.screen = screen;
        }
        wk.sscreens[depth as usize] = sscreen;
    }

    /// Screen the arcs of row `trow` of `t` up to neutral length `len` from
    /// `pose`: against obstacles into `screen` (when the scene has any) and
    /// against the body so far into `sscreen` (prepared for `pose`).
    #[allow(clippy::too_many_arguments)]
    #[inline]
    pub(crate) fn screen_fraction(
        &self,
        screen: &mut ArcScreen,
        scratch: &mut Vec<f64>,
        sscreen: &mut SelfScreen,
        t: &Tables,
        trow: u32,
        pose: Pose,
        len: f64,
    ) {
        if self.obstacles {
            let kappa = t.kappa[trow as usize];
            screen.reset_among(
                &self.p.scene,
                self.index.as_ref(),
                pose,
                kappa,
                len,
                self.p.w,
                self.p.spec.spacing,
                scratch,
            );
        }
        self.self_screen(sscreen, t, trow, len);
    }

    /// The clear arcs of fraction `m` (row `trow` of `t`) among lengths
    /// `from + 1 ..= jmax` that `keep` accepts, from the pose `sscreen` (and
    /// the obstacle screen) were made for ([`Ctx::screen_fraction`]);
    /// self-collision is tested past `self_from` only (shorter arcs are
    /// known to be clear of it).
    #[allow(clippy::too_many_arguments)]
    #[inline]
    pub(crate) fn clear_arcs<'c, 's, F: FnMut(u32) -> bool>(
        &'c self,
        t: &'c Tables,
        trow: u32,
        m: u32,
        (from, jmax): (u32, u32),
        obstacles: Obstacles<'c>,
        sscreen: &'c mut SelfRow<'s>,
        self_from: u32,
        keep: F,
    ) -> ClearArcs<'c, 'a, 's, F> {
        ClearArcs { ctx: self, t, trow, m, j: from, jmax, obstacles, sscreen, self_from, keep }
    }

    /// The obstacle screen `screen` as a [`ClearArcs`] takes it.
    #[inline]
    pub(crate) fn obstacles<'c>(&self, screen: &'c ArcScreen) -> Obstacles<'c> {
        if self.obstacles { Obstacles::Ready(screen) } else { Obstacles::None }
    }

    /// Self-collision: prepare `sscreen` for the arcs of every row of `t`
    /// of at most `jmax` steps from `pose` against `body` (the body so far).
    #[inline]
    pub(crate) fn self_prepare(&self, sscreen: &mut SelfScreen, body: &Body, t: &Tables, pose: Pose, jmax: usize) {
        if let Some(rule) = &self.p.self_rule {
            let rows = (0..t.kappa.len() as u32).map(|m| (t.kappa[m as usize], t.ell[t.row(m) + jmax]));
            sscreen.prepare_rows(rule, body, pose, rows, self.p.spec.spacing);
        }
    }

    /// Self-collision: screen the arcs of row `trow` of `t` up to neutral
    /// length `len` (a prepared screen's).
    #[inline]
    pub(crate) fn self_screen(&self, sscreen: &mut SelfScreen, t: &Tables, trow: u32, len: f64) {
        if let Some(rule) = &self.p.self_rule {
            sscreen.screen_row(rule, trow as usize, t.kappa[trow as usize], len);
        }
    }

    /// Whether arc (j, m) of neutral length `ell` is clear of itself and
    /// of the body so far (always, with self-collision off).
    #[inline(always)]
    pub(crate) fn self_clear(&self, t: &Tables, sscreen: &SelfScreen, trow: u32, j: u32, ell: f64) -> bool {
        self.p.self_rule.is_none() || (!t.own(trow, j) && sscreen.clear(ell, self.p.spec.spacing))
    }

    #[inline(always)]
    pub(crate) fn push_body(&self, wk: &mut Worker, start: Pose, arc: Arc) {
        if self.p.self_rule.is_some() {
            wk.body.push(start, arc, self.p.spec.spacing);
        }
    }

    #[inline(always)]
    pub(crate) fn pop_body(&self, wk: &mut Worker) {
        if self.p.self_rule.is_some() {
            wk.body.pop();
        }
    }

    /// The last segment from `pose`: every (j, m) left, into the pose set.
    pub(crate) fn final_segment(&self, wk: &mut Worker, pose: Pose, used: u32, weight: u64) {
        self.final_segments(wk, (pose, true), None, used, weight);
    }

    /// The last segment from `end`, the end of the body so far (`wk.body`,
    /// path `wk.path`), counted when `live` (false when its prefix is
    /// blocked by an obstacle, the body still screening for its image), and
    /// from `image`, the end of that body's mirror image ([`Ctx::mirror`]),
    /// when given.
    ///
    /// Self-collision depends on the body's shape alone, and the rule is
    /// exactly mirror-symmetric (distances of mirrored points are equal bit
    /// for bit when the rows are exact mirror images and sine is odd), so
    /// the arc of fraction m from `pose` and the arc of fraction
    /// n_c - 1 - m from `image` get the same verdicts: one self screen
    /// serves both. Obstacles, region and tips are each end's own.
    pub(crate) fn final_segments(
        &self,
        wk: &mut Worker,
        (end, live): (Pose, bool),
        image: Option<Pose>,
        used: u32,
        weight: u64,
    ) {
        let spec = self.p.spec;
        let pose = Some(end).filter(|&q| live && self.start_clear(q));
        let image = image.filter(|&q| self.start_clear(q));
        if pose.is_none() && image.is_none() {
            return;
        }
        if used >= 1 {
            // The empty last segment: the tip is the prefix's end.
            wk.path.push((0, 0));
            if let Some(q) = pose {
                self.count(wk, q, weight * spec.nc as u64);
            }
            if let Some(q) = image {
                self.mirror_path(wk);
                self.count(wk, q, weight * spec.nc as u64);
                self.mirror_path(wk);
            }
            wk.path.pop();
        }
        if used == spec.nl {
            return;
        }
        let jmax = (spec.nl - used) as usize;
        let sc = pose.map(|q| sin_cos(q.phi));
        let sc_image = image.map(|q| sin_cos(q.phi));
        if self.nearest {
            let mine = pose.zip(sc).is_some_and(|(q, sc)| self.wanted_rows(wk, q, sc, jmax));
            let theirs = image.zip(sc_image).is_some_and(|(q, sc)| !self.rows_cannot_improve(wk, q, sc, jmax));
            if !mine && !theirs {
                return; // not worth preparing the self screen
            }
        }
        let last = spec.locks as usize;
        let mut sscreen = std::mem::take(&mut wk.sscreens[last]);
        // The screen is made from the body's own end.
        self.self_prepare(&mut sscreen, &wk.body, &self.t, end, jmax);
        for m in 0..spec.nc {
            let mi = spec.nc - 1 - m;
            // Rows that cannot reach the region are not screened at all.
            // Nor are rows none of whose tips could be kept as witnesses.
            let first = pose.zip(sc).filter(|&(q, sc)| {
                !self.row_misses_region(&self.t, m, q, sc, jmax) && (!self.nearest || wk.rows[m as usize])
            });
            let second = image.zip(sc_image).filter(|&(q, sc)| {
                !self.row_misses_region(&self.t, mi, q, sc, jmax)
                    && !self.row_cannot_improve(wk, &self.t, mi, q, sc, jmax)
            });
            if first.is_none() && second.is_none() {
                continue;
            }
            let mut srow = SelfRow::lazy(&mut sscreen, &self.t, m, self.t.ell[self.t.row(m) + jmax]);
            if let Some((q, sc)) = first {
                self.final_fraction(wk, &self.t, m, q, used, weight, m, Some(sc), &mut srow);
            }
            if let Some((q, sc)) = second {
                self.mirror_path(wk);
                self.final_fraction(wk, &self.t, mi, q, used, weight, mi, Some(sc), &mut srow);
                self.mirror_path(wk);
            }
        }
        wk.sscreens[last] = sscreen;
    }

    /// Mirror the fractions of `wk.path` (its own inverse), when witnesses
    /// are kept.
    #[inline]
    fn mirror_path(&self, wk: &mut Worker) {
        if wk.witnesses.is_some() {
            let nc = self.p.spec.nc;
            for step in wk.path.iter_mut().filter(|s| s.0 > 0) {
                step.1 = nc - 1 - step.1;
            }
        }
    }

    /// Count a kept tip (robot frame) `weight` times.
    #[inline(always)]
    fn count(&self, wk: &mut Worker, tip: Pose, weight: u64) {
        let tip = self.world(tip);
        if !self.p.scene.region.contains(tip.position()) {
            return;
        }
        wk.kept += weight;
        let b = &self.p.binner;
        if !wk.set.insert(b.cell(tip.x), b.cell(tip.y), b.bin(tip.phi)) {
            wk.outside += 1;
        }
        if let Some(w) = &mut wk.witnesses {
            w.consider(&self.p.scene, &wk.path, tip);
        }
    }

    /// Reset `screen` for the last-segment row of curvature `kappa` from
    /// `pose`, whose longest arc is `len`, for every verdict the row needs.
    ///
    /// Where most rows are blocked early in a scene of many obstacles
    /// (dense clutter, looked up through the obstacle index), the first
    /// [`PREFIX`] of the row is screened first, and when that finds a
    /// certain block the row is answered without looking further. This is
    /// exact: the row's arcs share their start and curvature, so each is
    /// the first part of every longer one. Lengths below the block are
    /// within the prefix the screen covers, and a forbidden interval wider
    /// than the sample step that lies inside the prefix lies inside every
    /// arc reaching past it, which `ArcScreen::blocked_from` reports as
    /// blocked whatever the screened length. Otherwise the whole row is
    /// screened. Whether the prefix would have answered is known after
    /// either screen, so the running share needs no trial.
    fn screen_row(&self, wk: &mut Worker, screen: &mut ArcScreen, pose: Pose, kappa: f64, len: f64) {
        let p = self.p;
        let prefix = len * PREFIX;
        // Without an index every screen looks at every obstacle, whatever
        // the length: a prefix would save nothing.
        let first = self.index.is_some() && wk.prefix_hits > PREFIX_FROM;
        let index = self.index.as_ref();
        let scratch = &mut wk.scratch;
        let mut reset = |screen: &mut ArcScreen, l: f64| {
            screen.reset_among(&p.scene, index, pose, kappa, l, p.w, p.spec.spacing, scratch)
        };
        reset(screen, if first { prefix } else { len });
        let hit = screen.blocked_from() <= prefix;
        if first && !hit {
            reset(screen, len);
        }
        wk.prefix_screens += u64::from(first && hit);
        wk.prefix_hits += (if hit { 1.0 } else { 0.0 } - wk.prefix_hits) * PREFIX_WEIGHT;
    }

    /// Final segments of fraction `m`, lengths 1..=nl-used, from `pose`;
    /// their arcs are row `trow` of `t`; `sscreen` is prepared for `pose`.
    #[allow(clippy::too_many_arguments)]
    fn final_fraction(
        &self,
        wk: &mut Worker,
        t: &Tables,
        trow: u32,
        pose: Pose,
        used: u32,
        weight: u64,
        m: u32,
        sc: Option<(f64, f64)>,
        srow: &mut SelfRow,
    ) {
        let spec = self.p.spec;
        let jmax = (spec.nl - used) as usize;
        if jmax == 0 {
            return;
        }
        let (s, c) = sc.unwrap_or_else(|| sin_cos(pose.phi));
        let row = t.row(trow);
        if !self.kernel_rows {
            // One by one, the self screen made when a verdict first needs it.
            self.final_each(wk, t, trow, pose, (s, c), weight, m, (0, 0, jmax), srow, false);
            return;
        }
        // Obstacles (the screen of this row up to jmax): lengths below its
        // first possible block are clear of them, and from its certain
        // block on none is (`ArcScreen::clear_below`, `blocked_from`).
        let (j_obstacles, j_end) = if self.obstacles {
            let mut screen = std::mem::take(&mut wk.screen);
            self.screen_row(wk, &mut screen, pose, t.kappa[trow as usize], t.ell[row + jmax]);
            let ells = &t.ell[row + 1..=row + jmax];
            let (below, from) = (screen.clear_below(), screen.blocked_from());
            wk.screen = screen;
            (lengths_while(ells, below, |ell| ell < below), lengths_while(ells, from, |ell| ell < from))
        } else {
            (jmax, jmax)
        };
        if j_obstacles == 0 {
            // Blocked at once: one by one, the self screen when first needed.
            self.final_each(wk, t, trow, pose, (s, c), weight, m, (0, 0, j_end), srow, self.obstacles);
            return;
        }
        // Self-collision (the screen of this row up to jmax): lengths
        // 1..=j_clear are clear of themselves and of the body so far; only
        // the longer ones are tested one by one.
        let j_clear = if self.p.self_rule.is_some() {
            let sscreen = srow.get(self);
            let own = t.own_first[trow as usize].saturating_sub(1) as usize;
            let below = sscreen.clear_below();
            // Neutral lengths grow with j along a row.
            let screen = lengths_while(&t.ell[row + 1..=row + jmax], below, |ell| ell <= below);
            own.min(screen).min(j_obstacles)
        } else {
            j_obstacles
        };
        wk.kept += weight * j_clear as u64;
        let r = row + 1..row + t.nl1;
        let at = KernelPose { start: pose, s, c, base: self.frame.kernel(), region: None };
        tips_into_set(
            self.isa,
            &mut wk.set,
            &self.bins,
            &at,
            &t.px[r.clone()],
            &t.py[r.clone()],
            &t.th[r],
            j_clear,
            &mut wk.idx,
        );
        if j_clear < j_end {
            self.final_each(wk, t, trow, pose, (s, c), weight, m, (j_clear, j_clear, j_end), srow, self.obstacles);
        }
    }

    /// Whether every arc of row `trow` of `t` up to `jmax` steps from `pose`
    /// (trig `sc`) misses the region: an arc lies within half its length of
    /// its midpoint, so when that disk misses the region's bounds no tip of
    /// the row can count. Asked before a row is screened.
    #[inline]
    fn row_misses_region(&self, t: &Tables, trow: u32, pose: Pose, (s, c): (f64, f64), jmax: usize) -> bool {
        if self.region.bbox.is_none() || jmax == 0 {
            return false;
        }
        let i = t.row(trow) + jmax;
        let mid = pose.transform_point_sc(s, c, Point2::new(t.mx[i], t.my[i]));
        let mid = self.world(Pose::new(mid.x, mid.y, 0.0)).position();
        self.region.misses(mid, t.ell[i] / 2.0 + 1e-9)
    }

    /// Nearest only ([`Ctx::nearest`]): whether no tip of row `trow` from
    /// `pose`, lengths 1..=jmax, can be kept by the worker's witnesses. Its
    /// score is at least a lower bound of its distance from the target (the
    /// arc lies within half its length of its midpoint, and on its circle)
    /// plus one of its heading difference (the row's headings run between
    /// the bends of lengths 1 and jmax); past the witnesses' bar, none is
    /// kept, so skipping the row changes no witness.
    fn row_cannot_improve(&self, wk: &Worker, t: &Tables, trow: u32, pose: Pose, sc: (f64, f64), jmax: usize) -> bool {
        self.row_bound(wk, pose, sc, jmax).is_some_and(|rb| rb.refuses(t, trow, jmax))
    }

    /// Nearest only: the part of [`Ctx::row_cannot_improve`]'s test that
    /// depends on the pose alone (the target in the pose's own frame, and
    /// the heading difference), made once for all the rows from it. `None`
    /// when every row may be kept: not nearest only, no length left, or no
    /// bar set yet.
    #[inline]
    fn row_bound(&self, wk: &Worker, pose: Pose, (s, c): (f64, f64), jmax: usize) -> Option<RowBound> {
        if !self.nearest || jmax == 0 {
            return None;
        }
        let (target, far) = wk.witnesses.as_ref().and_then(Witnesses::far)?;
        // Rigid motions keep distances: the target brought into the pose's
        // frame (robot frame first), rather than every point tested taken
        // out to the world. The rounding of either way is far below the
        // test's 1e-9 slack.
        let robot = self.frame.robot(target.position());
        let (dx, dy) = (robot.x - pose.x, robot.y - pose.y);
        let goal = Point2::new(c * dx - s * dy, s * dx + c * dy);
        // Wrapped to [0, 2 pi) by floor (a remainder is a slow call here).
        let tau = core::f64::consts::TAU;
        let turn = self.world(pose).phi - target.phi;
        let turn = (turn - tau * (turn / tau).floor()).clamp(0.0, tau.next_down());
        Some(RowBound { goal, turn, far })
    }

    /// Nearest only: whether no last segment from `pose` (lengths 1..=jmax,
    /// any fraction) can be kept by the worker's witnesses.
    fn rows_cannot_improve(&self, wk: &Worker, pose: Pose, sc: (f64, f64), jmax: usize) -> bool {
        let Some(rb) = self.row_bound(wk, pose, sc, jmax) else { return false };
        (0..self.p.spec.nc).all(|m| rb.refuses(&self.t, m, jmax))
    }

    /// Nearest only: mark in `wk.rows` the fractions of the last segment
    /// from `pose` (lengths 1..=jmax) a tip of which the worker's witnesses
    /// may keep, once per pose (the marks stand while the witnesses only
    /// get better: a row refused stays refused); whether any is marked.
    fn wanted_rows(&self, wk: &mut Worker, pose: Pose, sc: (f64, f64), jmax: usize) -> bool {
        if wk.rows_for != Some((pose, jmax)) {
            match (self.row_bound(wk, pose, sc, jmax), &self.near_rows) {
                (Some(rb), Some(near)) => near.wanted(&rb, jmax, &mut wk.rows),
                (rb, _) => {
                    for (m, r) in wk.rows.iter_mut().enumerate() {
                        *r = rb.as_ref().is_none_or(|rb| !rb.refuses(&self.t, m as u32, jmax));
                    }
                }
            }
            wk.rows_for = Some((pose, jmax));
        }
        wk.rows.iter().any(|&r| r)
    }

    /// Nearest only: whether nothing grown from `pose` after `used` length
    /// steps (the empty last segment or any other) can be kept by the
    /// worker's witnesses, so the state need not even load its body.
    pub(crate) fn nothing_to_keep(&self, wk: &mut Worker, pose: Pose, used: u32) -> bool {
        if !self.nearest {
            return false;
        }
        let Some((target, far)) = wk.witnesses.as_ref().and_then(Witnesses::far) else { return false };
        if used >= 1 {
            let tip = self.world(pose);
            let heading = vine_model::math::wrap_radians(tip.phi - target.phi).abs();
            // Nearer than the bar by more than rounding: may be kept (a
            // square root, not hypot; the part in 1e9 covers its rounding).
            let d = tip.position().distance_squared(target.position()).sqrt();
            if d * (1.0 + 1e-9) + 1e-9 + 1e-3 * heading.to_degrees() <= far {
                return false;
            }
        }
        let jmax = (self.p.spec.nl - used) as usize;
        jmax == 0 || !self.wanted_rows(wk, pose, sin_cos(pose.phi), jmax)
    }

    /// Final segments of fraction `m` from `pose`, lengths `j_from + 1
    /// ..= jmax`, one by one (the row does not miss the region): region,
    /// obstacles and, past `j_clear`, self-collision. With `screened`,
    /// `wk.screen` is this row's obstacle screen already.
    #[allow(clippy::too_many_arguments)]
    fn final_each(
        &self,
        wk: &mut Worker,
        t: &Tables,
        trow: u32,
        pose: Pose,
        (s, c): (f64, f64),
        weight: u64,
        m: u32,
        (j_from, j_clear, jmax): (usize, usize, usize),
        srow: &mut SelfRow,
        screened: bool,
    ) {
        let row = t.row(trow);
        let len = t.ell[row + jmax];
        // A tip is no farther from the pose than its arc is long (a chord is
        // never longer), so the lengths shorter than the pose's distance
        // from the region's box, less a margin far above the rounding of
        // both, leave every tip outside it: they would all be dropped below.
        let j_from = match self.region.bbox {
            Some(_) => {
                let gap = self.region.gap(self.world(pose).position());
                let ells = &t.ell[row + 1 + j_from..=row + jmax];
                let x = gap - 1e-9 * (1.0 + gap);
                j_from + lengths_while(ells, x, |ell| ell < x)
            }
            None => j_from,
        };
        if j_from >= jmax {
            return;
        }
        let at = KernelPose { start: pose, s, c, base: self.frame.kernel(), region: self.region.bbox };
        // Tips of lengths j_from + 1 ..= jmax only (rows are padded past n_L
        // by a whole vector, so the slice fits).
        let n = padded(jmax - j_from);
        let mut idx = std::mem::take(&mut wk.idx);
        self.row_tips(&self.bins, &at, t, trow, 1 + j_from, n, &mut idx);
        let trash = self.bins.trash() as i64;
        let mut screen = std::mem::take(&mut wk.screen);
        let mut scratch = std::mem::take(&mut wk.scratch);
        let obstacles = if self.obstacles {
            let kappa = t.kappa[trow as usize];
            Obstacles::Lazy { screen: &mut screen, scratch: &mut scratch, pose, kappa, len, ready: screened }
        } else {
            Obstacles::None
        };
        let tip = |j: usize| {
            let q = pose.transform_point_sc(s, c, Point2::new(t.px[row + j], t.py[row + j]));
            Pose::new(q.x, q.y, pose.phi + t.th[row + j])
        };
        // Tips outside the window and the region are dropped first.
        let keep = |j: u32| {
            idx[j as usize - 1 - j_from] != trash
                && (!self.region.polygon || self.p.scene.region.contains(self.world(tip(j as usize)).position()))
        };
        let (from, clear) = (j_from as u32, j_clear as u32);
        for j in self.clear_arcs(t, trow, m, (from, jmax as u32), obstacles, srow, clear, keep) {
            let bit = idx[j as usize - 1 - j_from];
            wk.kept += weight;
            // SAFETY: `bit` is a kernel index other than the trash bit (the
            // `keep` filter), so a bit of the window of `self.bins` (see
            // `KernelBins`); the worker's set was made over that same window
            // (`Ctx::new` takes the bins from the problem, `Ctx::worker` the
            // set and asserts `KernelBins::indexes` on the pair).
            unsafe { wk.set.set_unchecked(bit as usize) };
            if let Some(w) = &mut wk.witnesses {
                wk.path.push((j, m));
                w.consider(&self.p.scene, &wk.path, self.world(tip(j as usize)));
                wk.path.pop();
            }
        }
        wk.idx = idx;
        wk.screen = screen;
        wk.scratch = scratch;
    }
}

/// How many leading lengths of `ells` satisfy `keep`, a test true on a
/// prefix of them and false after it (`ells.partition_point(keep)`), where
/// `x` is the threshold `keep` compares with. A row's neutral lengths grow
/// nearly linearly with their step, so the place is guessed by linear
/// interpolation and reached by a short walk: a load or two where a binary
/// search over a row took a chain of seven dependent ones.
#[inline]
fn lengths_while(ells: &[f64], x: f64, keep: impl Fn(f64) -> bool) -> usize {
    let n = ells.len();
    match (ells.first(), ells.last()) {
        (Some(&first), Some(&last)) if keep(first) && !keep(last) => {
            // Now 1 <= answer <= n - 1: ells[0] is kept, ells[n - 1] is not.
            let guess = (x - first) / (last - first) * (n - 1) as f64;
            // A non-finite guess (NaN, or a quotient that overflows) starts
            // from the middle; `as` saturates, the clamp puts it in range.
            let mut p = if guess.is_finite() { guess as usize + 1 } else { n / 2 };
            p = p.clamp(1, n - 1);
            while keep(ells[p]) {
                p += 1; // ends at n - 1 at the latest
            }
            while !keep(ells[p - 1]) {
                p -= 1; // ends at 1 at the latest
            }
            p
        }
        // Every length kept, or none.
        (Some(&first), Some(_)) if keep(first) => n,
        _ => 0,
    }
}

#[cfg(test)]
mod tests {
    use vine_model::{RobotParams, Scene};

    use super::*;
    use crate::spec::{Method, WorkspaceSpec};

    /// `lengths_while` is `partition_point`: rows of growing lengths (real
    /// rows, and rows with repeats, jumps and offsets), thresholds at,
    /// between and beyond their values, infinities and NaN.
    #[test]
    fn lengths_while_is_partition_point() {
        let robot = RobotParams::ucsb2021();
        let scene = Scene::built_in("free").unwrap();
        let s = WorkspaceSpec { locks: 1, nl: 40, nc: 9, ..Default::default() };
        let p = Problem::new(&robot, &scene, &s).unwrap();
        let t = Tables::new(&p, false, false);
        let mut rows: Vec<Vec<f64>> = (0..9).map(|m| t.ell[t.row(m) + 1..=t.row(m) + 40].to_vec()).collect();
        let mut rnd = vine_model::math::xorshift_unit(0x2545_f491_4f6c_dd1d);
        for _ in 0..300 {
            let n = 1 + (rnd() * 30.0) as usize;
            let mut v = 0.5 * rnd();
            let row: Vec<f64> = (0..n)
                .map(|_| {
                    // Repeats, small steps and the odd large jump.
                    let r = rnd();
                    v += if r < 0.2 {
                        0.0
                    } else if r < 0.9 {
                        0.01 * rnd()
                    } else {
                        rnd()
                    };
                    v
                })
                .collect();
            rows.push(row);
        }
        rows.push(Vec::new());
        rows.push(vec![0.0; 5]);
        let mut checked = 0;
        for row in &rows {
            let mut xs = vec![f64::NEG_INFINITY, f64::INFINITY, f64::NAN, -1.0, 1e300];
            for &e in row {
                xs.extend([e, e * (1.0 + 1e-15), e * (1.0 - 1e-15), e + 1e-3, e - 1e-3]);
            }
            for _ in 0..20 {
                xs.push(rnd() * 2.0);
            }
            for &x in &xs {
                assert_eq!(lengths_while(row, x, |e| e <= x), row.partition_point(|&e| e <= x), "<= {x} in {row:?}");
                assert_eq!(lengths_while(row, x, |e| e < x), row.partition_point(|&e| e < x), "< {x} in {row:?}");
                checked += 1;
            }
        }
        assert!(checked > 10_000);
    }

    /// In dense clutter most rows are answered by a screen of their first
    /// third, and the counts are still the plain loop's; in sparse clutter,
    /// where few rows are blocked early, the running share stays low and
    /// the prefix is never tried.
    #[test]
    fn screening_a_prefix_first_keeps_the_counts() {
        let robot = RobotParams::ucsb2021();
        for (n, nl, nc, dense) in [(1000, 16, 9, true), (300, 16, 9, true), (10, 16, 9, false)] {
            let scene = vine_model::scene::clutter(n, 1);
            let spec = WorkspaceSpec { locks: 1, nl, nc, ..Default::default() };
            let p = Problem::new(&robot, &scene, &spec).unwrap();
            let want = crate::reference::reference_metrics(&p);
            for parallel in [false, true] {
                let (out, prefixes) = run_counting(&p, &RunOptions { parallel, ..Default::default() }).unwrap();
                assert_eq!(out.metrics, want, "clutter {n}, parallel {parallel}");
                if dense {
                    assert!(prefixes > 0, "clutter {n}: no row was answered by its prefix");
                } else if !parallel {
                    // One worker sees the rows in a fixed order.
                    assert_eq!(prefixes, 0, "clutter {n}: the prefix was tried in sparse clutter");
                }
            }
        }
    }

    #[test]
    fn reference_grids_take_the_mirror_path() {
        let robot = RobotParams::ucsb2021();
        let scene = Scene::built_in("wall_gap").unwrap();
        let mirror = |locks: u32, nl: u32, nc: u32, self_collision: bool, method: Method| {
            let s = WorkspaceSpec { locks, nl, nc, self_collision, method, ..Default::default() };
            let p = Problem::new(&robot, &scene, &s).unwrap();
            Ctx::new(&p, &RunOptions::default()).mirror
        };
        for (nl, nc) in [(120, 81), (60, 41), (16, 9), (12, 8), (480, 321)] {
            assert!(mirror(1, nl, nc, true, Method::Enumerate), "n_L {nl}, n_c {nc}");
        }
        assert!(!mirror(1, 120, 81, false, Method::Enumerate));
        assert!(!mirror(2, 12, 9, true, Method::Enumerate));
        assert!(!mirror(1, 60, 41, true, Method::Propagate));
    }

    #[test]
    fn an_asymmetric_row_turns_the_mirror_path_off() {
        let robot = RobotParams::ucsb2021();
        let scene = Scene::built_in("free").unwrap();
        let s = WorkspaceSpec { locks: 1, nl: 16, nc: 9, ..Default::default() };
        let p = Problem::new(&robot, &scene, &s).unwrap();
        let mut t = Tables::new(&p, false, false);
        assert!(t.mirrored(9));
        let i = t.row(2) + 5;
        t.px[i] = f64::from_bits(t.px[i].to_bits() + 1);
        assert!(!t.mirrored(9));
    }
}
