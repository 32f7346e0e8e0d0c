//! The witness sink: the best kept samples a worker has seen, when a run is
//! asked for representatives (`RunOptions::representative`). A run without
//! it carries no such state (`Worker::witnesses` is `None`), so the counting
//! loops test one `Option` rather than a mode flag.

use vine_model::math::wrap_radians;
use vine_model::scene::Region;
use vine_model::{Pose, Scene};

/// A kept sample: its score, its (length step, fraction) path, its tip
/// (world).
pub(crate) type Witness = (f64, Vec<(u32, u32)>, Pose);

/// What to keep and how to score it.
#[derive(Clone, Copy, Debug)]
pub(crate) struct WitnessRule {
    /// How many of the best to keep (at least 1).
    pub(crate) keep: usize,
    /// Score by closeness to this world pose (distance plus 1 mm per
    /// degree of heading difference) instead of depth in the region.
    pub(crate) target: Option<Pose>,
}

/// One worker's best kept samples, best first: higher score, then the
/// smaller step sequence (so the choice does not depend on thread order),
/// distinct tips, at most `rule.keep` of them.
#[derive(Clone, Debug)]
pub(crate) struct Witnesses {
    rule: WitnessRule,
    pub(crate) best: Vec<Witness>,
}

impl Witnesses {
    pub(crate) fn new(rule: WitnessRule) -> Self {
        Witnesses { rule, best: Vec::new() }
    }

    /// The score of a kept tip (world): closeness to the target, else depth
    /// in the region, else distance from the base in free space.
    fn score(&self, scene: &Scene, tip: Pose) -> f64 {
        match (self.rule.target, &scene.region) {
            (Some(t), _) => {
                let dphi = wrap_radians(tip.phi - t.phi).abs();
                -(tip.position().distance(t.position()) + 1e-3 * dphi.to_degrees())
            }
            (None, Region::All) => tip.position().distance(scene.base.position()),
            (None, r) => r.depth(tip.position()),
        }
    }

    /// The score a sample must reach to be kept, once the list is full.
    #[inline]
    fn bar(&self) -> Option<f64> {
        if self.best.len() >= self.rule.keep { self.best.last().map(|w| w.0) } else { None }
    }

    /// With a target and a full list: the distance from the target past
    /// which no tip can be kept (a tip's score is at most minus its
    /// distance). Conservative by a part in 1e9, so a sample refused by it
    /// could never have been kept.
    #[inline]
    pub(crate) fn far(&self) -> Option<(Pose, f64)> {
        let (target, bar) = (self.rule.target?, self.bar()?);
        Some((target, -bar + 1e-9 * (1.0 + bar.abs())))
    }

    /// Whether a tip at least `distance` (m) from the target can still be
    /// kept.
    #[inline]
    pub(crate) fn may_keep_at(&self, distance: f64) -> bool {
        self.far().is_none_or(|(_, far)| distance <= far)
    }

    /// Offer the kept sample of steps `path` with tip `tip` (world).
    pub(crate) fn consider(&mut self, scene: &Scene, path: &[(u32, u32)], tip: Pose) {
        if let Some((t, far)) = self.far() {
            // No square root or heading needed to refuse most samples.
            let (dx, dy) = (tip.x - t.x, tip.y - t.y);
            if dx * dx + dy * dy > far * far {
                return;
            }
        }
        let depth = self.score(scene, tip);
        let worth = self.best.len() < self.rule.keep
            || self.best.last().is_some_and(|(d, p, _)| depth > *d || (depth == *d && path < p.as_slice()));
        if worth {
            self.offer((depth, path.to_vec(), tip));
        }
    }

    /// Offer a scored sample.
    pub(crate) fn offer(&mut self, w: Witness) {
        let beats = |a: &Witness, b: &Witness| a.0 > b.0 || (a.0 == b.0 && a.1 < b.1);
        let best = &mut self.best;
        if best.len() >= self.rule.keep && best.last().is_some_and(|worst| !beats(&w, worst)) {
            return;
        }
        if let Some(same) = best.iter().position(|b| b.2 == w.2) {
            if !beats(&w, &best[same]) {
                return;
            }
            best.remove(same);
        }
        let at = best.iter().position(|b| beats(&w, b)).unwrap_or(best.len());
        best.insert(at, w);
        best.truncate(self.rule.keep);
    }

    /// Take in another worker's best.
    pub(crate) fn merge(&mut self, other: Witnesses) {
        for w in other.best {
            self.offer(w);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keeps_the_best_distinct_tips_in_order() {
        let scene = Scene::built_in("free").unwrap();
        let mut w = Witnesses::new(WitnessRule { keep: 2, target: None });
        let tip = |y: f64| Pose::new(0.0, y, 0.0);
        w.consider(&scene, &[(3, 1)], tip(0.1));
        w.consider(&scene, &[(5, 1)], tip(0.3));
        w.consider(&scene, &[(4, 0)], tip(0.3)); // same tip, smaller path: replaces
        w.consider(&scene, &[(1, 1)], tip(0.05)); // worse than both kept
        let kept: Vec<_> = w.best.iter().map(|b| (b.1.clone(), b.2.y)).collect();
        assert_eq!(kept, vec![(vec![(4, 0)], 0.3), (vec![(3, 1)], 0.1)]);
        let mut other = Witnesses::new(WitnessRule { keep: 2, target: None });
        other.consider(&scene, &[(9, 9)], tip(0.5));
        w.merge(other);
        assert_eq!(w.best.iter().map(|b| b.2.y).collect::<Vec<_>>(), vec![0.5, 0.3]);
    }
}
