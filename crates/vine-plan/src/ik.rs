//! Exact inverse kinematics of two constant-curvature segments (one lock).
//!
//! A segment of bend theta and neutral length ell ends on the ray from its
//! start at heading theta / 2 (the chord), at chord length
//! `ell sinc(theta / 2)`. With the approach angle fixed, theta2 = phi -
//! theta1, so for each theta1 both chords have known directions and the
//! target fixes both chord lengths (a 2 x 2 linear system whose determinant,
//! `-sin(phi / 2)`, does not depend on theta1). The one-lock solutions are
//! therefore a one-parameter family in theta1; [`two_segment_family`] samples
//! it densely.

use vine_model::math::sin_cos;
use vine_model::{Arc, Point2};

/// `sin(x) / x`, 1 at 0.
#[inline]
fn sinc(x: f64, sx: f64) -> f64 {
    if x.abs() < 1e-9 { 1.0 - x * x / 6.0 } else { sx / x }
}

/// One member of the family: the two arcs.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TwoArcs {
    /// The first (to be locked) arc.
    pub first: Arc,
    /// The second (free) arc.
    pub second: Arc,
}

/// Two arcs from the origin (heading +y) to `t` with total bend `phi`,
/// first bend `theta1`; `None` when a chord length would be negative or the
/// system is degenerate.
#[inline]
pub fn solve_two(t: Point2, phi: f64, theta1: f64, half: (f64, f64)) -> Option<TwoArcs> {
    let (sh, ch) = half; // sin, cos of phi / 2
    let det = -sh;
    if det.abs() < 1e-12 {
        return None;
    }
    let a = 0.5 * theta1;
    let (sa, ca) = sin_cos(a);
    // b = a + phi / 2: the second chord's heading.
    let sb = sa * ch + ca * sh;
    let cb = ca * ch - sa * sh;
    let c1 = (t.x * cb - t.y * sb) / det;
    let c2 = (sa * t.y - ca * t.x) / det;
    // theta2 / 2 = phi / 2 - a.
    let a2 = 0.5 * phi - a;
    let s2 = sh * ca - ch * sa;
    let l1 = c1 / sinc(a, sa);
    let l2 = c2 / sinc(a2, s2);
    if !(l1 >= 0.0 && l2 >= 0.0 && l1.is_finite() && l2.is_finite()) {
        return None;
    }
    Some(TwoArcs { first: Arc::new(theta1, l1), second: Arc::new(phi - theta1, l2) })
}

/// Samples of the two-arc family from the origin to `t` with total bend
/// `phi` (exact heading), theta1 on `samples` points of [lo, hi]. The
/// degenerate case phi = 0 (mod 2 pi), where both chords are parallel, is
/// sampled over the split of the chord instead.
pub fn two_segment_family(t: Point2, phi: f64, lo: f64, hi: f64, samples: usize, mut f: impl FnMut(TwoArcs)) {
    let half = sin_cos(0.5 * phi);
    if half.0.abs() < 1e-9 {
        // Chords along the target direction: theta1 = 2 atan2(tx, ty) (+ 2 pi m
        // keeps the same chord direction), chord split into f and 1 - f.
        let dist = t.x.hypot(t.y);
        let a = t.x.atan2(t.y);
        for m in [-2.0f64, -1.0, 0.0, 1.0, 2.0] {
            let theta1 = 2.0 * a + 2.0 * core::f64::consts::PI * m;
            if theta1 < lo || theta1 > hi {
                continue;
            }
            let theta2 = phi - theta1;
            for i in 0..samples {
                let frac = (i as f64 + 0.5) / samples as f64;
                let (s1, _) = sin_cos(0.5 * theta1);
                let (s2, _) = sin_cos(0.5 * theta2);
                let l1 = frac * dist / sinc(0.5 * theta1, s1);
                let l2 = (1.0 - frac) * dist / sinc(0.5 * theta2, s2);
                if l1 >= 0.0 && l2 >= 0.0 {
                    f(TwoArcs { first: Arc::new(theta1, l1), second: Arc::new(theta2, l2) });
                }
            }
        }
        return;
    }
    for theta1 in family_bends(t, phi, lo, hi, samples) {
        if let Some(s) = solve_two(t, phi, theta1, half) {
            f(s);
        }
    }
}

/// The first bends at which [`two_segment_family`] samples the family (for
/// phi not 0 mod 2 pi), in increasing order within each valid interval;
/// intervals are separated by a `f64::NAN`.
///
/// With psi the target's heading from the origin and a = theta1 / 2, the
/// chords are c1 = |t| sin(a + phi/2 - psi) / sin(phi/2) and
/// c2 = |t| sin(psi - a) / sin(phi/2), and ell = c / sinc. Signs change only
/// where a chord or a sinc vanishes, so the valid first bends are whole
/// intervals between those breakpoints; each valid interval gets its share
/// of the samples, clustered toward its ends (where a segment shrinks to
/// nothing). A narrow interval (a target approached almost straight) is never
/// stepped over.
pub fn family_bends(t: Point2, phi: f64, lo: f64, hi: f64, samples: usize) -> Vec<f64> {
    let half = sin_cos(0.5 * phi);
    let psi = t.x.atan2(t.y);
    let (a_lo, a_hi) = (0.5 * lo, 0.5 * hi);
    let pi = core::f64::consts::PI;
    let mut cuts = vec![a_lo, a_hi];
    for base in [psi - 0.5 * phi, psi, 0.0, 0.5 * phi] {
        let m0 = ((a_lo - base) / pi).ceil() as i64;
        let m1 = ((a_hi - base) / pi).floor() as i64;
        for m in m0..=m1 {
            cuts.push(base + pi * m as f64);
        }
    }
    cuts.sort_by(f64::total_cmp);
    cuts.dedup();
    let valid: Vec<(f64, f64)> = cuts
        .windows(2)
        .filter(|w| w[1] > w[0] && solve_two(t, phi, w[0] + w[1], half).is_some())
        .map(|w| (w[0], w[1]))
        .collect();
    let mut out = Vec::new();
    if valid.is_empty() {
        return out;
    }
    let per = (samples / valid.len()).max(32);
    for (x0, x1) in valid {
        if !out.is_empty() {
            out.push(f64::NAN);
        }
        for i in 0..per {
            let u = 0.5 * (1.0 - (pi * (i as f64 + 0.5) / per as f64).cos());
            out.push(2.0 * (x0 + (x1 - x0) * u));
        }
    }
    out
}

/// The single arcs from the origin through `t`: bends 2 atan2(tx, ty) + 2 pi m
/// within |bend| <= `max_bend`, with their lengths.
pub fn single_arcs(t: Point2, max_bend: f64) -> impl Iterator<Item = Arc> {
    let dist = t.x.hypot(t.y);
    let a = t.x.atan2(t.y);
    (-4..=4).filter_map(move |m| {
        let theta = 2.0 * a + 2.0 * core::f64::consts::PI * m as f64;
        if theta.abs() > max_bend {
            return None;
        }
        let (s, _) = sin_cos(0.5 * theta);
        let sc = sinc(0.5 * theta, s);
        // The chord points along +u(theta / 2) when m is even, else -u.
        let chord = if m % 2 == 0 { dist } else { -dist };
        let l = chord / sc;
        (l >= 0.0 && l.is_finite()).then_some(Arc::new(theta, l))
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use vine_model::tip_pose;

    #[test]
    fn family_members_hit_the_target() {
        let t = Point2::new(-0.12, 0.31);
        let phi = -1.1;
        let mut n = 0;
        two_segment_family(t, phi, -4.0, 4.0, 400, |s| {
            let tip = tip_pose(&[s.first, s.second]);
            assert!((tip.x - t.x).abs() < 1e-12 && (tip.y - t.y).abs() < 1e-12, "{s:?} {tip:?}");
            assert!((tip.phi - phi).abs() < 1e-12);
            n += 1;
        });
        assert!(n > 50);
    }

    #[test]
    fn degenerate_heading_zero() {
        let t = Point2::new(0.1, 0.3);
        let mut n = 0;
        two_segment_family(t, 0.0, -4.0, 4.0, 50, |s| {
            let tip = tip_pose(&[s.first, s.second]);
            assert!((tip.x - t.x).abs() < 1e-12 && (tip.y - t.y).abs() < 1e-12);
            assert!(tip.phi.abs() < 1e-12);
            n += 1;
        });
        assert!(n > 0);
    }

    #[test]
    fn single_arcs_pass_through() {
        let t = Point2::new(0.2, 0.1);
        let arcs: Vec<Arc> = single_arcs(t, 12.0).collect();
        assert!(!arcs.is_empty());
        for a in arcs {
            let tip = tip_pose(&[a]);
            assert!((tip.x - t.x).abs() < 1e-12 && (tip.y - t.y).abs() < 1e-12, "{a:?} {tip:?}");
        }
    }
}
