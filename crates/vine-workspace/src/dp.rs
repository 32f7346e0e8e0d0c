//! k locks by pose-set propagation on a discretised SE(2) grid.
//!
//! Enumerating every k-lock sample costs (n_L n_c)^(k+1). Propagation grows
//! the body one segment at a time and keeps, for each cell of an
//! intermediate pose grid (`dp_cell` x `dp_cell` x `dp_bin` of heading), only
//! the one state that used the least length (ties: the smallest parent,
//! then length step, then fraction, so the choice does not depend on thread
//! order). Each layer is bounded by the grid, so the cost grows about
//! linearly with k:
//!
//! 1. layer 0 is the base; layer i holds the poses reachable with i
//!    segments (an empty segment carries every state of layer i - 1 along);
//! 2. every state of layer i - 1 is extended by every (length step,
//!    fraction) of docs/MODEL.md section 7's grid that fits the remaining length,
//!    each extension checked with the same collision rule as the enumeration
//!    (a prefix that collides is never extended, so the check is the whole
//!    body's);
//! 3. the last segment is enumerated from every state of layer k exactly as
//!    the enumeration does, into the metric bitset.
//!
//! States whose remaining length cannot reach the region of interest are
//! dropped after each layer is merged (they could not add a counted tip).
//!
//! The approximation: two prefixes that end in the same intermediate cell
//! and heading bin are merged into the shorter one, so continuations that
//! only the longer (or slightly differently placed) one has are lost. Every
//! pose it reports is the tip of a real, collision-free configuration on
//! the reference grid, so its pose set is a subset of the enumeration's: an
//! inner approximation. The tests check the subset property at k = 2 and the
//! distance from the enumeration at k = 1 is measured by `vine bench`.

use std::sync::atomic::{AtomicU64, Ordering};

use vine_model::Pose;
use vine_model::math::sin_cos;

use crate::engine::{Ctx, EngineError, Outcome, RunOptions, SelfRow, Worker};
use crate::kernel::{KernelPose, padded};
use crate::problem::{DpGrid, Problem};

/// The pose map of a propagation layer: per key of the grid, the least
/// packed state offered. Slots hold the packed value inverted, so that an
/// empty slot is zero and the minimum is a maximum: the map is allocated
/// zeroed, and the operating system maps zero pages lazily, so a layer
/// that lands in few keys touches few pages. One bit per cache line of
/// slots ([`LINE`] keys) marks the lines something landed in, so the
/// decode reads only those, in key order, and a sparse layer costs its
/// states, not the grid.
pub(crate) struct StateMap {
    /// `keys + 1` slots; the last is the trash of poses outside the grid.
    slots: Box<[AtomicU64]>,
    /// Bit `l % 64` of word `l / 64`: line `l` (slots `l * LINE ..`) holds a state.
    lines: Box<[AtomicU64]>,
    /// Every page of `slots` mapped ([`crate::pages::populate`]).
    populated: bool,
}

/// Slots per line of [`StateMap::lines`]: one 64-byte cache line.
const LINE: usize = 8;

impl StateMap {
    /// Bytes of the map for `keys` keys (for the memory estimate).
    pub(crate) fn bytes(keys: usize) -> u128 {
        let slots = keys as u128 + 1;
        slots * 8 + slots.div_ceil((LINE * 64) as u128) * 8
    }

    fn new(keys: usize) -> Self {
        // Zeroed memory from the allocator (calloc: fresh pages are not
        // written at all), not a loop storing zeros.
        let zeroed = |n: usize| -> Box<[AtomicU64]> {
            let n = n.max(1);
            let layout = std::alloc::Layout::array::<AtomicU64>(n).expect("the memory estimate bounds the map");
            // SAFETY: the layout has a non-zero size (n >= 1: `max(1)` above;
            // `Layout::array` checked the size for overflow). The pointer is
            // checked for null right after the call, is allocated with exactly the layout a
            // Box<[AtomicU64]> of n elements frees with, and all-zero bytes
            // are a valid AtomicU64 (it has the bit validity of a u64; zero
            // is an empty slot and a clear line bit).
            unsafe {
                let ptr = std::alloc::alloc_zeroed(layout).cast::<AtomicU64>();
                if ptr.is_null() {
                    std::alloc::handle_alloc_error(layout);
                }
                Box::from_raw(std::ptr::slice_from_raw_parts_mut(ptr, n))
            }
        };
        let slots = zeroed(keys + 1);
        let lines = zeroed(slots.len().div_ceil(LINE * 64));
        StateMap { slots, lines, populated: false }
    }

    /// Before a layer of at most `offers` offers: when they could touch
    /// most pages of the map, map them all at once
    /// ([`crate::pages::populate`]: a layer's states land all over the grid,
    /// so a sparse layer still touches most pages, and 14 thousand faults were
    /// once half of a two-lock nearest-pose search); a small
    /// layer faults in only the pages it touches.
    fn prepare(&mut self, offers: u128) {
        let pages = (self.slots.len() as u128 * 8).div_ceil(4096);
        if !self.populated && offers > pages {
            crate::pages::populate(&self.slots);
            self.populated = true;
        }
    }

    /// Keep `v` at `key` if it is smaller than what is there: a plain load
    /// first, since most candidates lose, and the atomic maximum (of the
    /// inverted value) only for those that may win, so the result is the
    /// minimum whatever the threads' order. The first state in a slot marks
    /// its line.
    #[inline(always)]
    fn offer(&self, key: usize, v: u64) {
        let (slot, inv) = (&self.slots[key], !v);
        let (line, bit) = (&self.lines[key / LINE / 64], 1u64 << (key / LINE % 64));
        if line.load(Ordering::Relaxed) & bit == 0 {
            // Nothing in this line yet: write without reading first.
            if slot.fetch_max(inv, Ordering::Relaxed) == 0 {
                line.fetch_or(bit, Ordering::Relaxed);
            }
        } else if inv > slot.load(Ordering::Relaxed) && slot.fetch_max(inv, Ordering::Relaxed) == 0 {
            line.fetch_or(bit, Ordering::Relaxed);
        }
    }

    /// Every (key, least state) in key order, the trash slot left out,
    /// leaving the map empty for the next layer. Called with no offer
    /// running (after the workers have joined).
    fn drain(&self, mut f: impl FnMut(u64)) {
        let trash = self.slots.len() - 1;
        for (w, word) in self.lines.iter().enumerate() {
            let mut bits = word.load(Ordering::Relaxed);
            if bits == 0 {
                continue;
            }
            word.store(0, Ordering::Relaxed);
            while bits != 0 {
                let l = (w * 64 + bits.trailing_zeros() as usize) * LINE;
                bits &= bits - 1;
                for key in l..(l + LINE).min(self.slots.len()) {
                    let slot = &self.slots[key];
                    let inv = slot.load(Ordering::Relaxed);
                    if inv != 0 {
                        slot.store(0, Ordering::Relaxed);
                        if key != trash {
                            f(!inv);
                        }
                    }
                }
            }
        }
    }
}

/// used (10 bits) | parent (24 bits) | j (10 bits) | m (10 bits): the
/// minimum is the least length, then the smallest parent, j, m.
#[inline(always)]
fn pack(used: u32, parent: u32, j: u32, m: u32) -> u64 {
    ((used as u64) << 44) | ((parent as u64) << 20) | ((j as u64) << 10) | m as u64
}

#[inline(always)]
fn unpack(v: u64) -> (u32, u32, u32, u32) {
    ((v >> 44) as u32 & 0x3ff, (v >> 20) as u32 & 0xff_ffff, (v >> 10) as u32 & 0x3ff, v as u32 & 0x3ff)
}

/// One propagated state: a pose after some segments and how it got there.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct State {
    /// Pose (robot frame).
    pub pose: Pose,
    /// Length steps used.
    pub used: u32,
    /// Index of the parent state in the previous layer (u32::MAX for the base).
    pub parent: u32,
    /// The segment from the parent: (length step, fraction).
    pub step: (u32, u32),
}

/// A state's way back: its parent in the layer before and the segment
/// from it. Eight bytes, so the layers before the last cost a fifth of a
/// full [`State`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Link {
    /// Index of the parent state in the previous layer (u32::MAX for the base).
    pub parent: u32,
    /// Length step of the segment from the parent.
    pub j: u16,
    /// Fraction of the segment from the parent.
    pub m: u16,
}

impl Link {
    fn of(st: &State) -> Self {
        // The grid has at most 1023 length steps and fractions (spec).
        Link { parent: st.parent, j: st.step.0 as u16, m: st.step.1 as u16 }
    }
}

/// The propagated layers: the last layer's states in full and every layer
/// before it as links (layer 0 is the base). Only the last layer is
/// extended or completed; the paths back to the base need only the links,
/// so memory grows by 8 bytes per state and layer instead of 40.
#[derive(Clone, Debug)]
pub struct Layers {
    /// Layers 0..depth - 1, per state: the link to its parent.
    pub links: Vec<Vec<Link>>,
    /// The states of the last layer (layer `depth`).
    pub last: Vec<State>,
}

impl Layers {
    fn base() -> Self {
        Layers { links: Vec::new(), last: vec![State { pose: Pose::BASE, used: 0, parent: u32::MAX, step: (0, 0) }] }
    }

    /// Segments of every state of the last layer (0: the base alone).
    pub fn depth(&self) -> usize {
        self.links.len()
    }

    /// States per layer.
    pub fn sizes(&self) -> Vec<usize> {
        self.links.iter().map(Vec::len).chain(std::iter::once(self.last.len())).collect()
    }

    /// Append the (j, m) steps from the base to state `i` of the last layer.
    pub fn path_to(&self, i: usize, out: &mut Vec<(u32, u32)>) {
        if self.links.is_empty() {
            return; // the base
        }
        let from = out.len();
        let st = self.last[i];
        out.push(st.step);
        let mut i = st.parent as usize;
        for links in self.links[1..].iter().rev() {
            let link = links[i];
            out.push((link.j as u32, link.m as u32));
            i = link.parent as usize;
        }
        out[from..].reverse();
    }

    /// Make `next` the last layer, the last one links.
    fn push(&mut self, next: Vec<State>) {
        let prev = std::mem::replace(&mut self.last, next);
        self.links.push(prev.iter().map(Link::of).collect());
    }
}

/// What propagation produced besides the metrics.
#[derive(Clone, Debug)]
pub struct Propagation {
    /// The metrics, pose set and representative.
    pub outcome: Outcome,
    /// States per layer (layer 0 is the base).
    pub layer_sizes: Vec<usize>,
    /// Segment candidates evaluated (extensions and last segments).
    pub evaluated: u64,
}

/// The propagated layers 0..=depth (layer i: poses after i segments, each a
/// collision-free configuration of the grid; states that cannot reach the
/// region are dropped). The planner searches lock sequences over them.
pub fn layers(p: &Problem, opts: &RunOptions, depth: u32) -> Result<Layers, EngineError> {
    let grid = grid_of(p)?;
    opts.check(p)?;
    let ctx = Ctx::new(p, opts);
    Ok(build_layers(&ctx, &grid, opts, depth).0)
}

fn build_layers(ctx: &Ctx, grid: &DpGrid, opts: &RunOptions, depth: u32) -> (Layers, u64) {
    build_layers_in(ctx, grid, opts, depth, &mut Merge::new(grid.keys))
}

fn build_layers_in(ctx: &Ctx, grid: &DpGrid, opts: &RunOptions, depth: u32, merge: &mut Merge) -> (Layers, u64) {
    let mut layers = Layers::base();
    let mut evaluated = 0u64;
    for layer in 1..=depth {
        let label = format!("propagating layer {layer}/{depth}");
        let (next, n) = expand(ctx, grid, &layers, merge, opts, &label, None);
        evaluated += n;
        layers.push(next);
    }
    (layers, evaluated)
}

/// Offers (`key << 64 | state`, keys below `keys`) in key order, by a
/// stable radix sort of the key in 11-bit digits: a few linear passes,
/// where a comparison sort of the same tens of thousands of offers cost a
/// tenth of a nearest-pose search.
fn sort_by_key(mut offers: Vec<u128>, keys: usize) -> Vec<u128> {
    const DIGIT: u32 = 11;
    let bits = usize::BITS - keys.leading_zeros();
    let mut other = vec![0u128; offers.len()];
    let mut shift = 0;
    while shift < bits {
        let digit = |o: u128| ((o >> (64 + shift)) as usize) & ((1 << DIGIT) - 1);
        let mut at = vec![0usize; (1 << DIGIT) + 1];
        for &o in &offers {
            at[digit(o) + 1] += 1;
        }
        for d in 1..at.len() {
            at[d] += at[d - 1];
        }
        for &o in &offers {
            let d = digit(o);
            other[at[d]] = o;
            at[d] += 1;
        }
        std::mem::swap(&mut offers, &mut other);
        shift += DIGIT;
    }
    offers
}

/// How a layer's offers are merged into its states: through one
/// [`StateMap`] shared by the workers (made when a layer first needs it,
/// then kept for the next layers), or, for a layer of few offers, by
/// sorting the offers themselves, which touches no page of the map.
struct Merge {
    keys: usize,
    map: Option<StateMap>,
    /// Tests: every layer merged sparsely (`Some(true)`) or through the
    /// map (`Some(false)`), whatever its size.
    force: Option<bool>,
}

/// A layer of at most `keys / SPARSE_BELOW` offers is merged by sorting
/// them ([`sort_by_key`]; 16 bytes each, so with the sort's copy they take
/// 2 bytes per key against the map's 8). Sorting costs the offers; the map
/// costs its pages, and each first touch of a page by a worker stops the
/// other threads to flush their TLBs.
const SPARSE_BELOW: u128 = 16;

impl Merge {
    fn new(keys: usize) -> Self {
        Merge { keys, map: None, force: None }
    }

    /// Whether a layer of at most `most` offers is merged by sorting them.
    fn sparse(&self, most: u128) -> bool {
        self.force.unwrap_or(most <= self.keys as u128 / SPARSE_BELOW)
    }

    /// The shared map, made on first use.
    fn map(&mut self) -> &mut StateMap {
        let keys = self.keys;
        self.map.get_or_insert_with(|| StateMap::new(keys))
    }
}

/// Run the propagation (any k; k = 0 is the plain enumeration).
pub fn run(p: &Problem, opts: &RunOptions) -> Result<Propagation, EngineError> {
    let grid = grid_of(p)?;
    opts.check(p)?;
    let ctx = Ctx::new(p, opts);
    let spec = p.spec;
    if ctx.nearest
        && spec.locks >= 2
        && let Some(done) = nearest_bounded(&ctx, &grid, opts)
    {
        return done;
    }
    let (layers, evaluated) = build_layers(&ctx, &grid, opts, spec.locks);
    let acc = complete(&ctx, &layers, opts, f64::INFINITY);
    finish(&ctx, &layers, acc, evaluated)
}

/// Nearest only, k >= 2: the same witnesses for a fraction of the work.
///
/// 1. Layers 1..k-1 as always, and their (k-1)-segment shapes completed
///    (the last segment from layer k - 1): the `keep`-th nearest of those
///    scores `bar` (distance plus 1 mm per degree).
/// 2. Layer k, extending only the states of layer k - 1 that could still
///    grow a tip scoring at most `bar + margin` ([`Bound`]); the last
///    segments only from states that could score at most `bar`.
/// 3. If `keep` witnesses scoring at most `bar` came out, they are the
///    full run's: every sample scoring at most `bar` is the same in both
///    runs. A state skipped in step 2 leaves its cells of layer k to other
///    states, which the full run merged away; each of those shares a cell
///    (within a cell diagonal and a heading bin) with a child of the skipped
///    state and has no more length left, so its bound is at least the
///    skipped state's minus the margin, over `bar`: the samples the pruning
///    adds or removes all score over `bar`. Else `None`: the caller runs in
///    full.
fn nearest_bounded(ctx: &Ctx, grid: &DpGrid, opts: &RunOptions) -> Option<Result<Propagation, EngineError>> {
    let spec = ctx.p.spec;
    let keep = opts.witnesses.max(1);
    let mut merge = Merge::new(grid.keys);
    let (mut layers, mut evaluated) = build_layers_in(ctx, grid, opts, spec.locks - 1, &mut merge);
    let shorter = complete(ctx, &layers, opts, f64::INFINITY);
    let best = &shorter.witnesses.as_ref()?.best;
    if best.len() < keep {
        return None;
    }
    let bar = -best[keep - 1].0;
    let bound = Bound::new(ctx, opts)?;
    let margin = std::f64::consts::SQRT_2 * grid.cell + 1e-3 * spec.dp_bin_deg + 1e-9 * (1.0 + bar);
    let label = format!("propagating layer {}/{} (near the target)", spec.locks, spec.locks);
    let (next, n) = expand(ctx, grid, &layers, &mut merge, opts, &label, Some((&bound, bar + margin)));
    evaluated += n;
    layers.push(next);
    let acc = complete(ctx, &layers, opts, bar);
    let full = acc.witnesses.as_ref().is_some_and(|w| w.best.len() >= keep && -w.best[keep - 1].0 <= bar);
    full.then(|| finish(ctx, &layers, acc, evaluated))
}

/// The material length left after `used` of `nl` steps of `step` (m),
/// rounded up by a part in 1e9 so a test against it never refuses what an
/// exact one would keep.
fn reach_left(nl: u32, used: u32, step: f64) -> f64 {
    (nl - used) as f64 * step * (1.0 + 1e-9) + 1e-9
}

/// Nearest only: a lower bound of the score (distance plus 1 mm per degree
/// of heading difference) of every tip grown from a state. A tip is within
/// the material length left of the state's position and turned from its
/// heading by at most the largest curvature times that length (neutral
/// length never exceeds material length).
///
/// (A bound of the progress toward the target a body of bounded curvature
/// can make, tighter for states that point away from it, was tried: it
/// pruned 15 % more states of a far target's search and cost more than
/// it saved.)
struct Bound {
    /// The target in the robot frame (states' poses are in it).
    goal: Pose,
    step: f64,
    nl: u32,
    kappa: f64,
}

impl Bound {
    fn new(ctx: &Ctx, opts: &RunOptions) -> Option<Self> {
        let p = ctx.p;
        let target = opts.target?;
        let at = ctx.frame.robot(target.position());
        Some(Bound {
            goal: Pose::new(at.x, at.y, target.phi - p.scene.base.phi),
            step: p.params.max_length / p.spec.nl as f64,
            nl: p.spec.nl,
            kappa: p.params.max_curvature(),
        })
    }

    /// The bound for a state. The target is brought into the robot frame
    /// once, rather than every state out to the world; the rounding of
    /// either way is far below the part in 1e9 the distance gives up.
    #[inline]
    fn of(&self, st: &State) -> f64 {
        let reach = reach_left(self.nl, st.used, self.step);
        let (dx, dy) = (st.pose.x - self.goal.x, st.pose.y - self.goal.y);
        let d = (dx * dx + dy * dy).sqrt();
        let distance = (d - reach - 1e-9 * (1.0 + d)).max(0.0);
        let turn = vine_model::math::wrap_radians(st.pose.phi - self.goal.phi).abs() - self.kappa * reach - 1e-9;
        distance + 1e-3 * turn.max(0.0).to_degrees()
    }

    /// A lower bound of the score of every tip one more arc (constant
    /// curvature, any length left, or none) grows from a state: tighter
    /// than [`Bound::of`] for the last segment, since an arc cannot turn
    /// without leaving its line. docs/MODEL.md section 10.
    ///
    /// An arc of bend theta ends on the line through its start at heading
    /// phi + theta / 2 (its chord, at a signed distance of at most its
    /// length), with heading phi + theta. With beta = theta / 2, gamma the
    /// target's bearing off the state's heading and x the angle between
    /// beta and gamma modulo pi (0..=pi/2), the tip is at least d sin x from
    /// the target (its distance from that line) and at least d - r (r the
    /// length left), and its heading is off the target's by at least
    /// A - 2x, A the heading error of a tip at beta = gamma. So its score is
    /// at least F(x) = max(d - r, d sin x) + 1 mm/deg max(0, A - 2x). F is
    /// concave between its breaks (where d sin x passes d - r, and
    /// x = A / 2), so its least value over x >= x_min (the least angle the
    /// curvature limit allows) is at one of them or at an end.
    fn last_arc(&self, st: &State) -> f64 {
        use core::f64::consts::{FRAC_PI_2, PI};
        use vine_model::math::wrap_radians;
        let r = reach_left(self.nl, st.used, self.step);
        let (dx, dy) = (self.goal.x - st.pose.x, self.goal.y - st.pose.y);
        let d = (dx * dx + dy * dy).sqrt();
        if d <= 1e-9 {
            return 0.0;
        }
        // Headings are measured from +y toward +x.
        let gamma = wrap_radians(dx.atan2(dy) - st.pose.phi);
        let a = wrap_radians(st.pose.phi - self.goal.phi + 2.0 * gamma).abs();
        // The least x: beta within the curvature limit, |beta| <= kappa r / 2.
        let beta_max = self.kappa * r / 2.0;
        let x_min = if beta_max >= FRAC_PI_2 {
            0.0
        } else {
            // gamma modulo pi into [-pi/2, pi/2], and its distance from the
            // interval [-beta_max, beta_max] (or the images a turn over).
            let g = gamma - PI * (gamma / PI).round();
            let inside = (g.abs() - beta_max).max(0.0);
            inside.min(PI - g.abs() - beta_max).max(0.0)
        };
        let w = 1e-3 * 180.0 / PI;
        let f = |x: f64| (d - r).max(d * x.sin()) + w * (a - 2.0 * x).max(0.0);
        let x0 = if d > r { ((d - r) / d).asin() } else { 0.0 };
        let least = [x_min, x0, a / 2.0, FRAC_PI_2]
            .into_iter()
            .filter(|&x| x >= x_min && x <= FRAC_PI_2)
            .map(f)
            .fold(f64::INFINITY, f64::min);
        // Rounding of the frame change, the tables and the trig: parts in
        // 1e9, far above it.
        (least - 1e-9 * (1.0 + d + r) - 1e-9 * w).max(0.0)
    }
}

/// The last segment from every state of the last layer, into the workers'
/// sets (and witnesses). Nearest only: the states nearest the target
/// first ([`Bound`]), each skipped when it cannot score at most `limit` or
/// beat the witnesses kept.
fn complete(ctx: &Ctx, layers: &Layers, opts: &RunOptions, limit: f64) -> Worker {
    let spec = ctx.p.spec;
    let last = &layers.last;
    let bound = if ctx.nearest { Bound::new(ctx, opts) } else { None };
    let order: Vec<(f64, usize)> = match &bound {
        Some(b) => {
            // States that cannot score within the limit are left out.
            let mut o: Vec<(f64, usize)> =
                last.iter().enumerate().map(|(i, st)| (b.of(st), i)).filter(|&(near, _)| near <= limit).collect();
            // The indices are distinct, so the order is total and the
            // unstable sort deterministic. Bounds are never negative, and
            // the bits of non-negative floats order as the floats do.
            o.sort_unstable_by_key(|&(near, i)| (near.to_bits(), i));
            o
        }
        None => Vec::new(),
    };
    let prune = bound.is_some();
    let n = if prune { order.len() } else { last.len() };
    ctx.drive("last segment", n, opts, |wk: &mut Worker, i| {
        let i = if prune {
            let (near, i) = order[i];
            if near > limit || wk.witnesses.as_ref().is_some_and(|w| !w.may_keep_at(near)) {
                return;
            }
            i
        } else {
            i
        };
        let st = last[i];
        if let Some(b) = &bound
            && let Some((_, far)) = wk.witnesses.as_ref().and_then(crate::witness::Witnesses::far)
            && b.last_arc(&st) > far
        {
            return;
        }
        if prune && ctx.nothing_to_keep(wk, st.pose, st.used) {
            return;
        }
        if wk.witnesses.is_some() {
            wk.path.clear();
            layers.path_to(i, &mut wk.path);
        }
        load_body(ctx, wk, layers, i, (spec.nl - st.used) as usize);
        ctx.final_segment(wk, st.pose, st.used, 1);
    })
}

/// The metrics of a completed propagation.
fn finish(ctx: &Ctx, layers: &Layers, acc: Worker, mut evaluated: u64) -> Result<Propagation, EngineError> {
    let spec = ctx.p.spec;
    // The last segments, counted as `final_segment` counts what it keeps:
    // every (j, m) left, and the empty segment n_c times (its duplicates, as
    // docs/MODEL.md counts them), so `kept <= samples` always.
    evaluated +=
        layers.last.iter().map(|s| ((spec.nl - s.used) as u64 + (s.used > 0) as u64) * spec.nc as u64).sum::<u64>();
    let layer_sizes = layers.sizes();
    let outcome = ctx.finish(acc, evaluated)?;
    Ok(Propagation { outcome, layer_sizes, evaluated })
}

/// The propagation grid of a problem built for propagation.
fn grid_of(p: &Problem) -> Result<DpGrid, EngineError> {
    p.dp.ok_or_else(|| {
        EngineError::Field(vine_model::FieldError::new(
            "method",
            "enumerate",
            "propagate (the problem was built for enumeration)",
        ))
    })
}

/// Self-collision: make `wk.body` the body of state `i` of the last layer, or
/// leave it empty when no arc of at most `jmax` steps can make it collide
/// (its heading range plus the largest turn left stays below the rule's
/// bound). Own-arc collisions are tested from the tables either way.
fn load_body(ctx: &Ctx, wk: &mut Worker, layers: &Layers, i: usize, jmax: usize) {
    let Some(rule) = &ctx.p.self_rule else { return };
    wk.body.clear();
    let mut steps = std::mem::take(&mut wk.steps);
    steps.clear();
    layers.path_to(i, &mut steps);
    // Heading range of the prefix, from the tables' bends.
    let (mut phi, mut lo, mut hi) = (0.0f64, 0.0f64, 0.0f64);
    for &(j, m) in &steps {
        phi += ctx.bend(j, m);
        lo = lo.min(phi);
        hi = hi.max(phi);
    }
    // Neutral length never exceeds material length.
    let max_turn = ctx.p.params.max_curvature() * jmax as f64 * ctx.p.params.max_length / ctx.p.spec.nl as f64;
    if rule.may_collide(hi - lo + max_turn) {
        let mut pose = Pose::BASE;
        for &(j, m) in &steps {
            if j == 0 {
                continue;
            }
            let arc = ctx.p.grid.arc(j, m);
            wk.body.push(pose, arc, ctx.p.spec.spacing);
            pose = vine_model::kinematics::advance(pose, &arc);
        }
    }
    wk.steps = steps;
}

/// Extend every state of the last layer by one segment into a new layer,
/// through `merge` (its map, when used, empty on entry and again on
/// return): each pose cell keeps its least state, whichever thread offers
/// it.
fn expand(
    ctx: &Ctx,
    grid: &DpGrid,
    layers: &Layers,
    merge: &mut Merge,
    opts: &RunOptions,
    label: &str,
    limit: Option<(&Bound, f64)>,
) -> (Vec<State>, u64) {
    let prev = &layers.last;
    let p = ctx.p;
    let spec = p.spec;
    let nl = spec.nl;
    let chunk = 16usize;
    let items = prev.len().div_ceil(chunk);
    // With a limit, only the states that could grow a tip scoring within it
    // are extended, and along each arc only the children that still could
    // (a child's bound is at least its parent's, so the lengths of one
    // fraction that may are the first few: found by bisection).
    let skip = |st: &State| limit.is_some_and(|(b, lim)| b.of(st) > lim);
    let cut = |st: &State, s: f64, c: f64, m: u32, jmax: u32| -> u32 {
        let Some((b, lim)) = limit else { return jmax };
        let within = |j: u32| {
            let pose = ctx.child(st.pose, s, c, ctx.t.row(m) + j as usize);
            b.of(&State { pose, used: st.used + j, parent: 0, step: (j, m) }) <= lim
        };
        // The answer is in lo..=hi; lo = 0 is the state itself.
        let (mut lo, mut hi) = (0u32, jmax);
        while lo < hi {
            let mid = (lo + hi).div_ceil(2);
            if within(mid) {
                lo = mid;
            } else {
                hi = mid - 1;
            }
        }
        lo
    };
    // Offers at most: the empty segment and every (j, m) left, from every
    // state extended.
    let most: u128 = prev.iter().filter(|st| !skip(st)).map(|st| 1 + (nl - st.used) as u128 * spec.nc as u128).sum();
    let sparse = merge.sparse(most);
    let map = if sparse {
        None
    } else {
        let map = merge.map();
        // A bounded layer extends few arcs past their first lengths: its
        // pages fault in as touched.
        if limit.is_none() {
            map.prepare(most);
        }
        Some(&*map)
    };
    let trash = grid.keys;
    // One map shared by the workers: memory does not grow with threads.
    let offer = |offers: &mut Vec<u128>, key: usize, v: u64| match map {
        Some(map) => map.offer(key, v),
        None if key != trash => offers.push((key as u128) << 64 | v as u128),
        None => {}
    };
    let acc = ctx.drive(label, items, opts, |wk: &mut Worker, item| {
        let mut idx = std::mem::take(&mut wk.idx);
        let mut n = 0u64;
        let from = item * chunk;
        for (si, &st) in prev.iter().enumerate().skip(from).take(chunk) {
            if skip(&st) {
                continue;
            }
            // The empty segment carries the state along.
            let at0 = KernelPose { start: st.pose, s: 0.0, c: 1.0, base: None, region: None };
            ctx.row_tips(&grid.bins, &at0, &ctx.t, 0, 0, 1, &mut idx);
            offer(&mut wk.offers, idx[0] as usize, pack(st.used, si as u32, 0, 0));
            if st.used == nl || !ctx.start_clear(st.pose) {
                continue;
            }
            let jmax = (nl - st.used) as usize;
            let (s, c) = sin_cos(st.pose.phi);
            let at = KernelPose { start: st.pose, s, c, base: None, region: None };
            load_body(ctx, wk, layers, si, jmax);
            let mut sscreen = std::mem::take(&mut wk.sscreens[0]);
            ctx.self_prepare(&mut sscreen, &wk.body, &ctx.t, st.pose, jmax);
            for m in 0..spec.nc {
                let jcut = cut(&st, s, c, m, jmax as u32);
                if jcut == 0 {
                    continue;
                }
                // Tips and screens up to the cut only: no longer arc is offered.
                let jc = jcut as usize;
                ctx.row_tips(&grid.bins, &at, &ctx.t, m, 1, padded(jc), &mut idx);
                n += jmax as u64;
                let len = ctx.t.ell[ctx.t.row(m) + jc];
                let mut screen = std::mem::take(&mut wk.screen);
                ctx.screen_fraction(&mut screen, &mut wk.scratch, &mut sscreen, &ctx.t, m, st.pose, len);
                let obstacles = ctx.obstacles(&screen);
                let mut srow = SelfRow::ready(&mut sscreen);
                for j in ctx.clear_arcs(&ctx.t, m, m, (0, jcut), obstacles, &mut srow, 0, |_| true) {
                    offer(&mut wk.offers, idx[j as usize - 1] as usize, pack(st.used + j, si as u32, j, m));
                }
                wk.screen = screen;
            }
            wk.sscreens[0] = sscreen;
        }
        // The worker's `kept` counts evaluated candidates here.
        wk.kept += n;
        wk.idx = idx;
    });
    let evaluated = acc.kept;
    // A state whose remaining length cannot reach the region of interest
    // adds nothing: drop it (exact pruning, after the merge, so dominance is
    // decided among all states).
    let step = p.params.max_length / nl as f64;
    let can_reach = |pose: Pose, used: u32| {
        let reach = reach_left(nl, used, step);
        ctx.region.within_reach(ctx.world(pose).position(), reach)
    };
    // Decode in key order (deterministic), emptying the map for the next
    // layer; the last slot is the trash of poses outside the grid.
    let mut next = Vec::new();
    // The parents' trig, once each rather than once per child.
    let trig: Vec<(f64, f64)> = prev.iter().map(|st| sin_cos(st.pose.phi)).collect();
    let mut decode = |v: u64| {
        let (used, parent, j, m) = unpack(v);
        let from = prev[parent as usize];
        let (s, c) = if j == 0 { (0.0, 1.0) } else { trig[parent as usize] };
        let pose = ctx.child(from.pose, s, c, ctx.t.row(m) + j as usize);
        if can_reach(pose, used) {
            next.push(State { pose, used, parent, step: (j, m) });
        }
    };
    match map {
        Some(map) => map.drain(decode),
        None => {
            // Key order, and per key the least state.
            let offers = sort_by_key(acc.offers, grid.keys);
            let mut run: Option<(u64, u64)> = None;
            for o in offers {
                let (key, v) = ((o >> 64) as u64, o as u64);
                match run {
                    Some((k, least)) if k == key => run = Some((k, least.min(v))),
                    _ => {
                        if let Some((_, least)) = run {
                            decode(least);
                        }
                        run = Some((key, v));
                    }
                }
            }
            if let Some((_, least)) = run {
                decode(least);
            }
        }
    }
    (next, evaluated)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::spec::{Method, WorkspaceSpec};
    use vine_model::{Pose, RobotParams, Scene};

    /// A small generator of test values (no dependency for a few numbers).
    fn lcg(x: &mut u64) -> u64 {
        *x = x.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        *x >> 11
    }

    #[test]
    fn sort_by_key_is_a_stable_sort_by_key() {
        let mut x = 7;
        for keys in [1usize, 2, 2047, 2048, 2049, 4_194_304 + 5, 1 << 30] {
            for n in [0usize, 1, 2, 100, 5000] {
                let offers: Vec<u128> = (0..n)
                    .map(|_| {
                        // Few distinct keys as well as many: runs of equal keys.
                        let key = (lcg(&mut x) as usize % keys.min(if n > 100 { 97 } else { usize::MAX })) as u128;
                        key << 64 | lcg(&mut x) as u128
                    })
                    .collect();
                let mut expected = offers.clone();
                expected.sort_by_key(|o| o >> 64); // stable
                assert_eq!(sort_by_key(offers, keys), expected, "{keys} keys, {n} offers");
            }
        }
    }

    /// The last arc's bound is never above the score of a tip the arc
    /// tables grow from the state (lengths 0..=left, every fraction), for
    /// random states and targets, with a base that is not the origin.
    #[test]
    fn last_arc_bound_is_below_every_tip() {
        use vine_model::math::{sin_cos, wrap_radians};
        let robot = RobotParams::ucsb2021();
        let scene = Scene { base: Pose::new(0.1, -0.2, 0.3), ..Scene::built_in("free").unwrap() };
        let spec = WorkspaceSpec { locks: 2, nl: 20, nc: 15, method: Method::Propagate, ..Default::default() };
        let p = Problem::new(&robot, &scene, &spec).unwrap();
        let mut x = 11;
        let mut unit = || lcg(&mut x) as f64 / (1u64 << 53) as f64;
        let (mut refused, mut tested) = (0, 0);
        for _ in 0..400 {
            let target = Pose::new(1.6 * unit() - 0.8, 1.6 * unit() - 0.8, 7.0 * unit() - 3.5);
            let opts =
                RunOptions { representative: true, target: Some(target), nearest_only: true, ..Default::default() };
            let ctx = Ctx::new(&p, &opts);
            let bound = Bound::new(&ctx, &opts).unwrap();
            let pose = Pose::new(0.8 * unit() - 0.4, 0.8 * unit() - 0.4, 9.0 * unit() - 4.5);
            let used = (unit() * 21.0) as u32 % 21;
            let st = State { pose, used, parent: 0, step: (0, 0) };
            let low = bound.last_arc(&st);
            let score = |tip: Pose| {
                let w = scene.base.compose(tip);
                w.position().distance(target.position()) + 1e-3 * wrap_radians(w.phi - target.phi).abs().to_degrees()
            };
            let mut best = score(pose);
            let (s, c) = sin_cos(pose.phi);
            for m in 0..spec.nc {
                for j in 1..=(spec.nl - used) as usize {
                    best = best.min(score(ctx.child(pose, s, c, ctx.t.row(m) + j)));
                }
            }
            assert!(low <= best, "{st:?} {target:?}: bound {low} over the best tip {best}");
            tested += 1;
            refused += (low > bound.of(&st) + 0.01) as u32;
        }
        // And it is tighter than the state bound for many states.
        assert!(refused * 10 > tested, "{refused} of {tested}");
    }

    #[test]
    fn sparse_and_dense_merges_build_the_same_layers() {
        let robot = RobotParams::ucsb2021();
        for name in Scene::BUILT_IN {
            let scene = Scene::built_in(name).unwrap();
            let spec = WorkspaceSpec { locks: 3, nl: 12, nc: 9, method: Method::Propagate, ..Default::default() };
            let p = Problem::new(&robot, &scene, &spec).unwrap();
            let opts = RunOptions { parallel: true, ..Default::default() };
            let ctx = Ctx::new(&p, &opts);
            let grid = grid_of(&p).unwrap();
            let build = |force| {
                let mut merge = Merge { force: Some(force), ..Merge::new(grid.keys) };
                build_layers_in(&ctx, &grid, &opts, 3, &mut merge)
            };
            let ((sparse, ns), (dense, nd)) = (build(true), build(false));
            assert!(sparse.last.len() > 100, "{name}: {:?}", sparse.sizes());
            assert_eq!(sparse.links, dense.links, "{name}");
            assert_eq!(sparse.last, dense.last, "{name}");
            assert_eq!(ns, nd, "{name}");
            // And by size, as a run chooses.
            let (auto, _) = build_layers(&ctx, &grid, &opts, 3);
            assert_eq!(auto.last, dense.last, "{name}");
        }
    }
}
