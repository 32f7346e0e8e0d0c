//! Validity of scene polygons in O(n log n): repeated vertices by sorting,
//! and self-intersection by a Shamos–Hoey sweep line.
//!
//! The predicates are plain floating point ([`orient`] is the sign of the
//! rounded cross product). The sweep decides with exactly the tests the
//! quadratic all-pairs check used: it only ever reports a pair of edges that
//! [`segments_meet`] (or the fold-back test) accepts, and when [`orient`] is
//! exact (for instance coordinates on an integer grid below 2^25, however
//! degenerate) it finds such a pair whenever one exists. With rounded
//! coordinates the two can only differ on configurations within rounding of
//! a degenerate one (a vertex within ~1e-16 relative of a non-adjacent
//! edge), where the all-pairs answer is itself an artefact of rounding.

use vine_model::Point2;

/// Whether all vertices lie on one line, up to the rounding of the test.
pub(crate) fn collinear(v: &[Point2]) -> bool {
    let o = v[0];
    let far = v.iter().fold(o, |f, p| if p.distance(o) > f.distance(o) { *p } else { f });
    let (dx, dy) = (far.x - o.x, far.y - o.y);
    v.iter().all(|q| {
        let (qx, qy) = (q.x - o.x, q.y - o.y);
        (dx * qy - dy * qx).abs() <= 8.0 * f64::EPSILON * ((dx * qy).abs() + (dy * qx).abs())
    })
}

/// Whether the polygon's area is zero, up to the rounding of its computation.
pub(crate) fn zero_area(v: &[Point2]) -> bool {
    let o = v[0];
    let (mut sum, mut bound) = (0.0_f64, 0.0_f64);
    for i in 0..v.len() {
        let (p, q) = (v[i], v[(i + 1) % v.len()]);
        let (px, py, qx, qy) = (p.x - o.x, p.y - o.y, q.x - o.x, q.y - o.y);
        sum += px * qy - qx * py;
        bound += (px * qy).abs() + (qx * py).abs();
    }
    sum.abs() <= 4.0 * v.len() as f64 * f64::EPSILON * bound
}

/// Orientation of `c` relative to the line `a`-`b`: 1 left, -1 right, 0 on it.
pub(crate) fn orient(a: Point2, b: Point2, c: Point2) -> i8 {
    let d = (b.x - a.x) * (c.y - a.y) - (b.y - a.y) * (c.x - a.x);
    if d > 0.0 {
        1
    } else if d < 0.0 {
        -1
    } else {
        0
    }
}

/// Whether `c`, collinear with `a`-`b`, lies within its bounding box.
pub(crate) fn on_segment(a: Point2, b: Point2, c: Point2) -> bool {
    c.x >= a.x.min(b.x) && c.x <= a.x.max(b.x) && c.y >= a.y.min(b.y) && c.y <= a.y.max(b.y)
}

/// Whether the closed segments `a`-`b` and `c`-`d` share a point.
pub(crate) fn segments_meet(a: Point2, b: Point2, c: Point2, d: Point2) -> bool {
    let (o1, o2, o3, o4) = (orient(a, b, c), orient(a, b, d), orient(c, d, a), orient(c, d, b));
    (o1 != o2 && o3 != o4)
        || (o1 == 0 && on_segment(a, b, c))
        || (o2 == 0 && on_segment(a, b, d))
        || (o3 == 0 && on_segment(c, d, a))
        || (o4 == 0 && on_segment(c, d, b))
}

/// Whether edge `b`-`c`, following edge `a`-`b`, runs back along it.
fn folds_back(a: Point2, b: Point2, c: Point2) -> bool {
    orient(a, b, c) == 0 && (a.x - b.x) * (c.x - b.x) + (a.y - b.y) * (c.y - b.y) > 0.0
}

/// Vertex indices sorted by (x, y), ties by index. `-0.0` counts as `0.0`,
/// so points that are `==` are exactly the runs of equal keys.
fn lex_order(v: &[Point2]) -> Vec<usize> {
    let norm = |c: f64| if c == 0.0 { 0.0 } else { c };
    let mut keys: Vec<(f64, f64, usize)> = v.iter().enumerate().map(|(i, p)| (norm(p.x), norm(p.y), i)).collect();
    keys.sort_unstable_by(|a, b| a.0.total_cmp(&b.0).then(a.1.total_cmp(&b.1)).then(a.2.cmp(&b.2)));
    keys.into_iter().map(|k| k.2).collect()
}

/// Runs of `==` vertices in [`lex_order`], each in increasing index order.
fn equal_runs<'a>(v: &'a [Point2], order: &'a [usize]) -> impl Iterator<Item = &'a [usize]> {
    order.chunk_by(move |&a, &b| v[a] == v[b])
}

/// The first vertex that repeats an earlier one: (i, j) with i < j and
/// `v[i] == v[j]`, j as small as possible and then i as small as possible.
/// O(n log n).
pub(crate) fn first_repeat(v: &[Point2]) -> Option<(usize, usize)> {
    let order = lex_order(v);
    // In a run the first two indices are its earliest repeat.
    equal_runs(v, &order).filter(|run| run.len() > 1).map(|run| (run[0], run[1])).min_by_key(|&(_, j)| j)
}

/// How many distinct (`!=`) vertices there are. O(n log n).
pub(crate) fn distinct_count(v: &[Point2]) -> usize {
    equal_runs(v, &lex_order(v)).count()
}

/// A pair of edges that makes the polygon not simple, or `None` if it is
/// simple: non-adjacent edges that meet (cross, touch or overlap), or
/// adjacent edges that fold back over each other. Edge k runs from `v[k]` to
/// `v[k + 1]`, the last one to `v[0]`; edges 0 and n-1 are adjacent through
/// that closing vertex. The vertices must be distinct (otherwise the answer
/// is unspecified, though it does not panic).
///
/// A fold-back is reported as (k, k + 1), or (n-1, 0) at the closing vertex,
/// like the all-pairs check; a meeting as (i, j) with i < j, not necessarily
/// the pair the all-pairs check reports first.
///
/// O(n log n) expected: a sort, then a Shamos–Hoey sweep over the vertices in
/// (x, y) order (a vertical edge is met bottom first, as if the sweep line
/// leaned slightly) with the edges crossing the sweep line kept in a treap
/// ordered bottom to top. Each edge is checked against its neighbours when it
/// is inserted, and the two edges a removal brings together are checked, up
/// to the first offending pair. Adjacent edges share their vertex
/// legitimately and are never checked against each other there: once
/// fold-backs are excluded they meet nowhere else.
pub(crate) fn self_intersection(v: &[Point2]) -> Option<(usize, usize)> {
    let n = v.len();
    let next = |k: usize| if k + 1 == n { 0 } else { k + 1 };
    for i in 0..n {
        if folds_back(v[i], v[next(i)], v[next(next(i))]) {
            return Some((i, next(i)));
        }
    }
    if n < 4 {
        return None; // every two edges are adjacent
    }
    let order = lex_order(v);
    let mut rank = vec![0; n];
    for (r, &k) in order.iter().enumerate() {
        rank[k] = r;
    }
    // Whether edge e runs left to right, i.e. v[e] is its first end in the sweep.
    let forward = |e: usize| rank[e] < rank[next(e)];
    let left_end = |e: usize| if forward(e) { e } else { next(e) };
    let right_end = |e: usize| if forward(e) { next(e) } else { e };
    // The side of `p` relative to edge f directed left to right (1: above),
    // computed along the edge as `segments_meet` computes it.
    let side = |f: usize, p: Point2| {
        let s = orient(v[f], v[next(f)], p);
        if forward(f) { s } else { -s }
    };
    let meet = |e: usize, f: usize| {
        let d = e.abs_diff(f);
        if d == 1 || d == n - 1 {
            return None; // adjacent: they share a vertex by construction
        }
        let (i, j) = (e.min(f), e.max(f));
        segments_meet(v[i], v[next(i)], v[j], v[next(j)]).then_some((i, j))
    };
    let mut status = Status::new(n);
    for &k in &order {
        let incident = [if k == 0 { n - 1 } else { k - 1 }, k];
        // Edges ending at v[k] leave before those starting there arrive.
        for &e in incident.iter().filter(|&&e| right_end(e) == k) {
            let (below, above) = (status.neighbour(e, BELOW), status.neighbour(e, ABOVE));
            status.remove(e);
            if let (Some(b), Some(a)) = (below, above)
                && let hit @ Some(_) = meet(b, a)
            {
                return hit;
            }
        }
        for &e in incident.iter().filter(|&&e| left_end(e) == k) {
            let (p, q) = (v[k], v[right_end(e)]);
            let mut hit = None;
            status.insert(e, |f| match side(f, p) {
                0 => {
                    // p is on f's line: f is the other edge starting at p, or
                    // p touches f (checked at once; the neighbour checks
                    // below would find it too). Order by the far end.
                    hit = hit.or_else(|| meet(e, f));
                    side(f, q) > 0
                }
                s => s > 0,
            });
            if hit.is_some() {
                return hit;
            }
            for f in [status.neighbour(e, BELOW), status.neighbour(e, ABOVE)].into_iter().flatten() {
                if let hit @ Some(_) = meet(e, f) {
                    return hit;
                }
            }
        }
    }
    None
}

const NIL: usize = usize::MAX;
const BELOW: usize = 0;
const ABOVE: usize = 1;

#[derive(Clone, Copy)]
struct Node {
    parent: usize,
    /// `[below, above]`.
    child: [usize; 2],
}

/// The sweep status: the edges crossing the sweep line, bottom to top, as a
/// treap (a binary search tree kept heap-ordered by pseudo-random priorities,
/// hence of expected depth O(log n)) whose node k is edge k. Its operations
/// are structural: an inconsistent order (rounding) gives a wrong order,
/// never a panic or a loop.
struct Status {
    root: usize,
    nodes: Vec<Node>,
}

impl Status {
    fn new(n: usize) -> Self {
        Status { root: NIL, nodes: vec![Node { parent: NIL, child: [NIL, NIL] }; n] }
    }

    /// A fixed pseudo-random priority (splitmix64 of the index).
    fn priority(e: usize) -> u64 {
        let mut z = (e as u64).wrapping_add(0x9e37_79b9_7f4a_7c15);
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }

    /// Inserts `e` where the descent leads: above each node for which
    /// `goes_above` says so, below the others.
    fn insert(&mut self, e: usize, mut goes_above: impl FnMut(usize) -> bool) {
        let (mut parent, mut dir, mut cur) = (NIL, BELOW, self.root);
        while cur != NIL {
            dir = if goes_above(cur) { ABOVE } else { BELOW };
            parent = cur;
            cur = self.nodes[cur].child[dir];
        }
        self.nodes[e] = Node { parent, child: [NIL, NIL] };
        if parent == NIL {
            self.root = e;
        } else {
            self.nodes[parent].child[dir] = e;
        }
        while self.nodes[e].parent != NIL && Self::priority(self.nodes[e].parent) < Self::priority(e) {
            self.rotate_up(e);
        }
    }

    fn remove(&mut self, e: usize) {
        loop {
            let [b, a] = self.nodes[e].child;
            let c = match (b != NIL, a != NIL) {
                (false, false) => break,
                (true, false) => b,
                (false, true) => a,
                (true, true) => {
                    if Self::priority(b) > Self::priority(a) {
                        b
                    } else {
                        a
                    }
                }
            };
            self.rotate_up(c);
        }
        let p = self.nodes[e].parent;
        if p == NIL {
            self.root = NIL;
        } else {
            let d = self.side_of(p, e);
            self.nodes[p].child[d] = NIL;
        }
    }

    /// Which child of `p` `x` is.
    fn side_of(&self, p: usize, x: usize) -> usize {
        if self.nodes[p].child[ABOVE] == x { ABOVE } else { BELOW }
    }

    /// Rotates `x` above its parent, keeping the in-order sequence.
    fn rotate_up(&mut self, x: usize) {
        let p = self.nodes[x].parent;
        let g = self.nodes[p].parent;
        let d = self.side_of(p, x);
        let inner = self.nodes[x].child[1 - d];
        self.nodes[p].child[d] = inner;
        if inner != NIL {
            self.nodes[inner].parent = p;
        }
        self.nodes[x].child[1 - d] = p;
        self.nodes[p].parent = x;
        self.nodes[x].parent = g;
        if g == NIL {
            self.root = x;
        } else {
            let gd = self.side_of(g, p);
            self.nodes[g].child[gd] = x;
        }
    }

    /// The next edge below (`BELOW`) or above (`ABOVE`) `x` in the status.
    fn neighbour(&self, x: usize, d: usize) -> Option<usize> {
        let c = self.nodes[x].child[d];
        if c != NIL {
            let mut y = c;
            while self.nodes[y].child[1 - d] != NIL {
                y = self.nodes[y].child[1 - d];
            }
            return Some(y);
        }
        let mut y = x;
        loop {
            let p = self.nodes[y].parent;
            if p == NIL {
                return None;
            }
            if self.nodes[p].child[1 - d] == y {
                return Some(p);
            }
            y = p;
        }
    }
}

/// The quadratic all-pairs check [`self_intersection`] replaces: the first
/// offending pair by start index.
#[cfg(test)]
fn self_intersection_brute(v: &[Point2]) -> Option<(usize, usize)> {
    let n = v.len();
    let edge = |i: usize| (v[i], v[(i + 1) % n]);
    for i in 0..n {
        let (a, b) = edge(i);
        // Adjacent edge i+1 starts at b: it folds back if it runs along a-b.
        if folds_back(a, b, v[(i + 2) % n]) {
            return Some((i, (i + 1) % n));
        }
        for j in i + 2..n {
            if i == 0 && j == n - 1 {
                continue; // adjacent through the closing vertex
            }
            let (c, d) = edge(j);
            if segments_meet(a, b, c, d) {
                return Some((i, j));
            }
        }
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn p(x: f64, y: f64) -> Point2 {
        Point2::new(x, y)
    }

    /// Both checks, which must agree on whether there is an offending pair;
    /// the fast one's pair must be one the predicates accept.
    fn check(v: &[Point2]) -> Option<(usize, usize)> {
        let fast = self_intersection(v);
        let brute = self_intersection_brute(v);
        assert_eq!(fast.is_some(), brute.is_some(), "fast {fast:?}, brute {brute:?} on {v:?}");
        if let Some((i, j)) = fast {
            let n = v.len();
            let ok = if (i + 1) % n == j {
                folds_back(v[i], v[j], v[(j + 1) % n])
            } else {
                i < j && !(i == 0 && j == n - 1) && segments_meet(v[i], v[i + 1], v[j], v[(j + 1) % n])
            };
            assert!(ok, "reported pair {fast:?} does not offend on {v:?}");
        }
        fast
    }

    fn circle(n: usize) -> Vec<Point2> {
        (0..n)
            .map(|k| {
                let t = core::f64::consts::TAU * k as f64 / n as f64;
                p(t.cos(), t.sin())
            })
            .collect()
    }

    /// A comb: `teeth` teeth of width 1 and height 10 on a spine of height 1,
    /// closed along the bottom. Turned a quarter (teeth pointing in x) when
    /// `sideways`, so that a vertical line crosses every tooth.
    fn comb(teeth: usize, sideways: bool) -> Vec<Point2> {
        let mut v = vec![p(0.0, 0.0)];
        for t in 0..teeth {
            let x = 2.0 * t as f64;
            v.extend([p(x, 10.0), p(x + 1.0, 10.0), p(x + 1.0, 1.0), p(x + 2.0, 1.0)]);
        }
        v.push(p(2.0 * teeth as f64, 0.0));
        if sideways { v.into_iter().map(|q| p(q.y, q.x)).collect() } else { v }
    }

    #[test]
    fn simple_polygons() {
        let square = [p(0.0, 0.0), p(1.0, 0.0), p(1.0, 1.0), p(0.0, 1.0)];
        assert_eq!(check(&square), None);
        let bowtie = [p(0.0, 0.0), p(1.0, 1.0), p(1.0, 0.0), p(0.0, 1.0)];
        assert_eq!(check(&bowtie), Some((0, 2)));
        assert_eq!(self_intersection_brute(&bowtie), Some((0, 2)));
        // A vertex touching a non-adjacent edge.
        let touch = [p(0.0, 0.0), p(2.0, 0.0), p(2.0, 2.0), p(1.0, 0.0), p(0.0, 2.0)];
        assert!(check(&touch).is_some());
        // Folding back along the previous edge.
        let fold = [p(0.0, 0.0), p(2.0, 0.0), p(1.0, 0.0), p(1.0, 1.0)];
        assert!(check(&fold).is_some());
        assert!(zero_area(&[p(0.1, 0.1), p(0.2, 0.2), p(0.3, 0.3)]));
        assert!(collinear(&[p(0.1, 0.1), p(0.2, 0.2), p(0.3, 0.3)]));
        assert!(collinear(&[p(0.01, 0.03), p(0.02, 0.06), p(0.07, 0.21)]));
        assert!(!zero_area(&square));
        assert!(!collinear(&square));
        assert!(!collinear(&bowtie) && zero_area(&bowtie));
    }

    #[test]
    fn degenerate_polygons() {
        // Fold-back through the closing vertex, both ways round.
        assert_eq!(check(&[p(1.0, 0.0), p(3.0, 0.0), p(2.0, 2.0), p(2.0, 0.0)]), Some((3, 0)));
        assert_eq!(self_intersection_brute(&[p(1.0, 0.0), p(3.0, 0.0), p(2.0, 2.0), p(2.0, 0.0)]), Some((0, 2)));
        assert_eq!(check(&[p(0.0, 0.0), p(1.0, 0.0), p(1.0, 1.0), p(0.5, 0.0)]), Some((3, 0)));
        // Vertical edges: a vertex touching one, overlapping ones, and a simple
        // polygon with vertical edges sharing x.
        assert!(check(&[p(0.0, 0.0), p(0.0, 4.0), p(2.0, 4.0), p(0.0, 2.0), p(2.0, 0.0)]).is_some());
        assert!(check(&[p(0.0, 0.0), p(0.0, 3.0), p(1.0, 3.0), p(1.0, 1.0), p(0.0, 1.0), p(-1.0, 0.0)]).is_some());
        assert_eq!(check(&[p(0.0, 0.0), p(1.0, 0.0), p(1.0, 1.0), p(1.0, 2.0), p(0.0, 2.0), p(0.0, 1.0)]), None);
        // Collinear overlapping non-adjacent edges.
        assert!(
            check(&[p(0.0, 0.0), p(3.0, 0.0), p(3.0, 1.0), p(2.0, 1.0), p(2.0, 0.0), p(1.0, 0.0), p(1.0, 2.0)])
                .is_some()
        );
        // A vertex touching a vertical edge: its edges both end there, both
        // start there (the sweep meets it first), one of each.
        let right_spike = [p(0.0, 0.0), p(4.0, 0.0), p(4.0, 4.0), p(0.0, 4.0), p(0.0, 3.0), p(4.0, 2.0), p(0.0, 1.0)];
        assert!(check(&right_spike).is_some());
        let left_spike = [p(0.0, 0.0), p(4.0, 0.0), p(4.0, 1.0), p(0.0, 2.0), p(4.0, 3.0), p(4.0, 4.0), p(0.0, 4.0)];
        assert!(check(&left_spike).is_some());
        assert!(check(&[p(0.0, 0.0), p(0.0, 4.0), p(4.0, 4.0), p(0.0, 2.0), p(-1.0, 1.0)]).is_some());
        // The same spikes a little short of the edge are simple.
        let mut short = right_spike;
        short[5].x = 3.5;
        assert_eq!(check(&short), None);
        let mut short = left_spike;
        short[3].x = 0.5;
        assert_eq!(check(&short), None);
        // Two edges starting at one vertex, one of them touched further on.
        assert!(check(&[p(0.0, 0.0), p(4.0, 4.0), p(4.0, 0.0), p(2.0, 2.0), p(3.0, 1.0)]).is_some());
        // Triangles and an L.
        assert_eq!(check(&[p(0.0, 0.0), p(1.0, 0.0), p(0.0, 1.0)]), None);
        assert_eq!(check(&[p(0.0, 0.0), p(2.0, 0.0), p(2.0, 1.0), p(1.0, 1.0), p(1.0, 2.0), p(0.0, 2.0)]), None);
        // Negative zero sorts as zero: vertical edges at x = ±0.
        assert_eq!(check(&[p(-0.0, 0.0), p(1.0, 0.0), p(1.0, 1.0), p(0.0, 1.0)]), None);
        assert!(check(&[p(-0.0, 2.0), p(0.0, 0.0), p(2.0, 0.0), p(0.0, 1.0), p(2.0, 2.0)]).is_some());
        assert!(check(&[p(0.0, 2.0), p(-0.0, 0.0), p(2.0, 0.0), p(-0.0, 1.0), p(2.0, 2.0)]).is_some());
    }

    #[test]
    fn repeats() {
        assert_eq!(first_repeat(&[]), None);
        assert_eq!(distinct_count(&[]), 0);
        let v = [p(0.0, 0.0), p(10.0, 0.0), p(5.0, 5.0), p(10.0, 0.0), p(0.0, 10.0), p(5.0, 5.0), p(0.0, 0.0)];
        assert_eq!(first_repeat(&v), Some((1, 3)));
        assert_eq!(distinct_count(&v), 4);
        // The smallest j wins, not the smallest point.
        let v = [p(9.0, 9.0), p(0.0, 0.0), p(9.0, 9.0), p(0.0, 0.0), p(0.0, 0.0)];
        assert_eq!(first_repeat(&v), Some((0, 2)));
        assert_eq!(distinct_count(&v), 2);
        assert_eq!(first_repeat(&[p(0.0, -0.0), p(1.0, 1.0), p(-0.0, 0.0)]), Some((0, 2)));
        assert_eq!(distinct_count(&[p(0.0, -0.0), p(1.0, 1.0), p(-0.0, 0.0)]), 2);
        assert_eq!(first_repeat(&circle(1000)), None);
        assert_eq!(distinct_count(&circle(1000)), 1000);
    }

    #[test]
    fn large_polygons() {
        let mut v = circle(200_000);
        assert_eq!(first_repeat(&v), None);
        assert_eq!(self_intersection(&v), None);
        v.swap(1000, 1001);
        assert!(self_intersection(&v).is_some());
        v.swap(1000, 1001);
        v.swap(7, 150_000);
        assert!(self_intersection(&v).is_some());
        for sideways in [false, true] {
            let c = comb(50_000, sideways);
            assert_eq!(first_repeat(&c), None);
            assert_eq!(self_intersection(&c), None, "sideways {sideways}");
            let small = comb(20, sideways);
            assert_eq!(check(&small), None);
            // Bend one tooth into its neighbour.
            let mut bent = small.clone();
            bent[6] = if sideways { p(10.0, 4.5) } else { p(4.5, 10.0) };
            assert!(check(&bent).is_some());
        }
    }

    /// Distinct vertices of a `size` x `size` integer grid, in random order.
    fn grid_polygon(size: i32) -> impl Strategy<Value = Vec<Point2>> {
        let all: Vec<Point2> = (0..size * size).map(|k| p(f64::from(k % size), f64::from(k / size))).collect();
        let most = all.len().min(40);
        proptest::sample::subsequence(all, 3..=most).prop_shuffle()
    }

    fn distinct(v: &[Point2]) -> bool {
        v.iter().enumerate().all(|(j, q)| v[..j].iter().all(|r| r != q))
    }

    /// Distinct points of a `size` x `size` grid joined in angular order about
    /// grid point `centre` (ties nearest first): star-shaped, so often simple,
    /// with collinear spikes that touch or overlap; then vertex `moved.0`
    /// (mod n) moved to grid point `moved.1` unless that repeats a vertex.
    fn star(size: i32, points: Vec<(i32, i32)>, centre: (i32, i32), moved: Option<(usize, (i32, i32))>) -> Vec<Point2> {
        let mut d: Vec<(i64, i64)> = points
            .into_iter()
            .filter(|&q| q != centre)
            .map(|(x, y)| (i64::from(x - centre.0), i64::from(y - centre.1)))
            .collect();
        let half = |(x, y): (i64, i64)| y < 0 || (y == 0 && x < 0);
        d.sort_by(|&a, &b| {
            half(a)
                .cmp(&half(b))
                .then((b.0 * a.1).cmp(&(a.0 * b.1)))
                .then((a.0.abs() + a.1.abs()).cmp(&(b.0.abs() + b.1.abs())))
        });
        let mut v: Vec<Point2> =
            d.into_iter().map(|(x, y)| p((x + i64::from(centre.0)) as f64, (y + i64::from(centre.1)) as f64)).collect();
        if let Some((k, (x, y))) = moved
            && !v.is_empty()
        {
            let q = p(f64::from(x.rem_euclid(size)), f64::from(y.rem_euclid(size)));
            if !v.contains(&q) {
                let k = k % v.len();
                v[k] = q;
            }
        }
        v
    }

    fn star_polygon(size: i32) -> impl Strategy<Value = Vec<Point2>> {
        let all: Vec<(i32, i32)> = (0..size * size).map(|k| (k % size, k / size)).collect();
        let most = all.len().min(40);
        (
            proptest::sample::subsequence(all, 4..=most),
            (0..size, 0..size),
            proptest::option::of((0..40usize, (0..size, 0..size))),
        )
            .prop_map(move |(points, centre, moved)| star(size, points, centre, moved))
            .prop_filter("a polygon", |v| v.len() >= 3)
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(4000))]

        #[test]
        fn sweep_agrees_on_small_grids(v in (2..=7i32).prop_flat_map(grid_polygon)) {
            check(&v);
        }

        #[test]
        fn sweep_agrees_on_larger_grids(v in (8..=40i32).prop_flat_map(grid_polygon)) {
            check(&v);
        }

        #[test]
        fn sweep_agrees_on_grid_stars(v in (3..=12i32).prop_flat_map(star_polygon)) {
            check(&v);
        }

        #[test]
        fn sweep_agrees_on_float_stars(
            v in proptest::collection::vec((-1.0..1.0f64, -1.0..1.0f64), 3..40),
            moved in proptest::option::of((0..40usize, -1.0..1.0f64, -1.0..1.0f64)),
        ) {
            let mut v: Vec<Point2> = v.into_iter().map(|(x, y)| p(x, y)).collect();
            v.sort_by(|a, b| a.y.atan2(a.x).total_cmp(&b.y.atan2(b.x)));
            if let Some((k, x, y)) = moved {
                let k = k % v.len();
                v[k] = p(x, y);
            }
            prop_assume!(distinct(&v));
            check(&v);
        }

        #[test]
        fn sweep_agrees_on_floats(v in proptest::collection::vec((-1.0..1.0f64, -1.0..1.0f64), 3..40)) {
            let v: Vec<Point2> = v.into_iter().map(|(x, y)| p(x, y)).collect();
            prop_assume!(distinct(&v));
            check(&v);
        }

        #[test]
        fn first_repeat_matches_scan(v in proptest::collection::vec((0..4i32, 0..4i32), 0..20)) {
            let v: Vec<Point2> = v.into_iter().map(|(x, y)| p(f64::from(x), f64::from(y))).collect();
            let scan = (1..v.len()).find_map(|j| v[..j].iter().position(|q| *q == v[j]).map(|i| (i, j)));
            prop_assert_eq!(first_repeat(&v), scan);
            let mut seen: Vec<Point2> = Vec::new();
            for q in &v {
                if !seen.contains(q) {
                    seen.push(*q);
                }
            }
            prop_assert_eq!(distinct_count(&v), seen.len());
            // Repeated vertices are out of contract but must not panic.
            let _ = self_intersection(&v);
        }
    }
}
