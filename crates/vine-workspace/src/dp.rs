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

const EMPTY: u64 = u64::MAX;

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
    let mut layers = Layers::base();
    let mut evaluated = 0u64;
    // One map for every thread and layer (emptied by each decode).
    let map: Vec<AtomicU64> = (0..=grid.keys).map(|_| AtomicU64::new(EMPTY)).collect();
    for layer in 1..=depth {
        let (next, n) = expand(ctx, grid, &layers, &map, opts, &format!("propagating layer {layer}/{depth}"));
        evaluated += n;
        layers.push(next);
    }
    (layers, evaluated)
}

/// Run the propagation (any k; k = 0 is the plain enumeration).
pub fn run(p: &Problem, opts: &RunOptions) -> Result<Propagation, EngineError> {
    let grid = grid_of(p)?;
    opts.check(p)?;
    let ctx = Ctx::new(p, opts);
    let spec = p.spec;
    let (layers, mut evaluated) = build_layers(&ctx, &grid, opts, spec.locks);
    let last = &layers.last;
    // Nearest only: the states in order of how near the target any of their
    // tips can be (a tip is within the material length left of the state's
    // pose), each skipped when that cannot beat the witnesses kept.
    let step = p.params.max_length / spec.nl as f64;
    let bound = |st: &State| -> f64 {
        let target = opts.target.expect("nearest_only has a target");
        let reach = (spec.nl - st.used) as f64 * step * (1.0 + 1e-9) + 1e-9;
        (ctx.world(st.pose).position().distance(target.position()) - reach).max(0.0)
    };
    let prune = opts.nearest_only && opts.representative && opts.target.is_some();
    let order: Vec<(f64, usize)> = if prune {
        let mut o: Vec<(f64, usize)> = last.iter().enumerate().map(|(i, st)| (bound(st), i)).collect();
        o.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        o
    } else {
        Vec::new()
    };
    let acc = ctx.drive("last segment", last.len(), opts, |wk: &mut Worker, i| {
        let i = if prune {
            let (near, i) = order[i];
            if wk.witnesses.as_ref().is_some_and(|w| !w.may_keep_at(near)) {
                return;
            }
            i
        } else {
            i
        };
        let st = last[i];
        if prune && ctx.nothing_to_keep(wk, st.pose, st.used) {
            return;
        }
        if wk.witnesses.is_some() {
            wk.path.clear();
            layers.path_to(i, &mut wk.path);
        }
        load_body(&ctx, wk, &layers, i, (spec.nl - st.used) as usize);
        ctx.final_segment(wk, st.pose, st.used, 1);
    });
    // The last segments, counted as `final_segment` counts what it keeps:
    // every (j, m) left, and the empty segment n_c times (its duplicates, as
    // docs/MODEL.md counts them), so `kept <= samples` always.
    evaluated += last.iter().map(|s| ((spec.nl - s.used) as u64 + (s.used > 0) as u64) * spec.nc as u64).sum::<u64>();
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

/// Keep `v` at `slot` if it is smaller: a plain load first, since most
/// candidates lose to what is there, and the atomic minimum only for those
/// that may win (the result is the minimum whatever the threads' order).
#[inline(always)]
fn offer(slot: &AtomicU64, v: u64) {
    if v < slot.load(Ordering::Relaxed) {
        slot.fetch_min(v, Ordering::Relaxed);
    }
}

/// Extend every state of the last layer by one segment into a new layer,
/// through `map` (every slot empty on entry, and again on return): each
/// pose cell keeps its least state, whichever thread offers it.
fn expand(
    ctx: &Ctx,
    grid: &DpGrid,
    layers: &Layers,
    map: &[AtomicU64],
    opts: &RunOptions,
    label: &str,
) -> (Vec<State>, u64) {
    let prev = &layers.last;
    let p = ctx.p;
    let spec = p.spec;
    let nl = spec.nl;
    let chunk = 16usize;
    let items = prev.len().div_ceil(chunk);
    // One map shared by the workers: memory does not grow with threads.
    let acc = ctx.drive(label, items, opts, |wk: &mut Worker, item| {
        let mut idx = std::mem::take(&mut wk.idx);
        let mut n = 0u64;
        let from = item * chunk;
        for (si, &st) in prev.iter().enumerate().skip(from).take(chunk) {
            // The empty segment carries the state along.
            let at0 = KernelPose { start: st.pose, s: 0.0, c: 1.0, base: None, region: None };
            ctx.row_tips(&grid.bins, &at0, &ctx.t, 0, 0, 1, &mut idx);
            offer(&map[idx[0] as usize], pack(st.used, si as u32, 0, 0));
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
                ctx.row_tips(&grid.bins, &at, &ctx.t, m, 1, padded(jmax), &mut idx);
                n += jmax as u64;
                let len = ctx.t.ell[ctx.t.row(m) + jmax];
                let mut screen = std::mem::take(&mut wk.screen);
                ctx.screen_fraction(&mut screen, &mut wk.scratch, &mut sscreen, &ctx.t, m, st.pose, len);
                let obstacles = ctx.obstacles(&screen);
                let mut srow = SelfRow::ready(&mut sscreen);
                for j in ctx.clear_arcs(&ctx.t, m, m, (0, jmax as u32), obstacles, &mut srow, 0, |_| true) {
                    offer(&map[idx[j as usize - 1] as usize], pack(st.used + j, si as u32, j, m));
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
        let reach = (nl - used) as f64 * step * (1.0 + 1e-9) + 1e-9;
        ctx.region.within_reach(ctx.world(pose).position(), reach)
    };
    // Decode in key order (deterministic), emptying the map for the next
    // layer; the last slot is the trash of poses outside the grid.
    let mut next = Vec::new();
    map[grid.keys].store(EMPTY, Ordering::Relaxed);
    for slot in &map[..grid.keys] {
        let v = slot.swap(EMPTY, Ordering::Relaxed);
        if v == EMPTY {
            continue;
        }
        let (used, parent, j, m) = unpack(v);
        let from = prev[parent as usize];
        let (s, c) = if j == 0 { (0.0, 1.0) } else { sin_cos(from.pose.phi) };
        let pose = ctx.child(from.pose, s, c, ctx.t.row(m) + j as usize);
        if can_reach(pose, used) {
            next.push(State { pose, used, parent, step: (j, m) });
        }
    }
    (next, evaluated)
}
