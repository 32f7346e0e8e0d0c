//! Piecewise-constant-curvature shapes fitted to tracked markers, and a
//! tracked shape compared with a predicted one.
//!
//! # Data
//!
//! Markers are points in the robot's base frame (m; origin at the base, the
//! body leaving it heading +y, x to the right), ordered from the base to the
//! tip. The base itself is not a marker: the body is anchored there, heading
//! +y. The last marker is taken as the tip.
//!
//! # Model
//!
//! A chain of `n` constant-curvature segments from the base, segment k with
//! curvature kappa_k (1/m, positive toward +x) and neutral length ell_k (m):
//! the body point c(s) at arc length s is [`vine_model::body_pose`]'s.
//!
//! # Where each marker is on the body: fitted, not assumed
//!
//! A marker's place along the body is not known (a tracker sees points, not
//! arc lengths), so it is fitted with the shape: each marker but the last
//! sits at its *foot*, the body point nearest to it, and its residual is its
//! signed distance to the body there (the normal part of marker - c(s)).
//! The last marker is the tip, at s = ell_1 + ... + ell_n, with its x and y
//! as two residuals. That is m + 1 residuals for 2n parameters.
//!
//! This is orthogonal distance regression with the marker arc lengths
//! eliminated (variable projection): the same minimum as fitting every
//! marker's s_i as a parameter with x and y residuals (at that minimum each
//! interior residual is normal to the body), and the maximum-likelihood
//! shape for isotropic Gaussian marker noise when the markers' true places
//! are unknown. Each eliminated s_i takes one degree of freedom (the
//! tangential part of its marker's noise): both forms leave m + 1 - 2n.
//!
//! The obvious alternative, giving each marker the cumulative chord length
//! of the marker polyline (scaled so the last is at the fitted length),
//! ties the positions to the noise itself: the chords are lengthened by the
//! noise and the markers' tangential noise is read as a misplacement along
//! the body. On the tests' two-segment body (1 mm noise, markers every
//! 10 mm, 1000 seeds) its standard errors were 0.67-0.73 of the estimates'
//! actual spread and its 95 % intervals covered 81-86 % of the time; this
//! fit's standard errors were 0.98 of the spread and covered 94-95.5 %. The
//! chord length is only used to start (below).
//!
//! The foot is found exactly (point to arc, every segment); the first
//! segment is continued behind the base and the last beyond the tip (by up
//! to a quarter turn), so markers near the ends still have normal feet.
//! The residual then changes smoothly with the shape except where a marker
//! is equally near two separate parts of the body, which a fit of a sane
//! shape does not meet.
//!
//! # Uncertainty
//!
//! sigma^2 = SSR / (m + 1 - 2n); the covariance of (kappa_k, ell_k) is
//! sigma^2 (J^T J)^-1 and the 95 % intervals are Student-t on m + 1 - 2n
//! degrees of freedom ([`crate::stats::nonlinear`]). J is analytic: at a
//! normal foot the derivative of the distance is the normal part of the
//! body point's derivative with the foot held; a change of a segment's
//! curvature bends the body beyond each of its points about that point, a
//! change of its length inserts body at its end. (This J^T J is the Schur
//! complement of the 2m-residual form's, so the two forms give the same
//! intervals.)
//!
//! # Start values
//!
//! The marker polyline from the base is split into n pieces of equal
//! polyline length. Walking from the base (heading 0), each piece's bend is
//! twice the turn from the current heading to the piece's end-to-end chord
//! (for a circular arc the chord heads midway between the end headings), its
//! length is its polyline length, and its curvature the ratio. Breakpoints
//! are where a single start gets trapped in a local optimum, so with two or
//! more segments the fit is also started with every inner boundary moved a
//! third of a piece toward the base and toward the tip, and from the fit of
//! n - 1 segments with each of its segments in turn split in half (so a fit
//! of n segments fits 1, ..., n - 1 first).
//!
//! # Running the starts: screen, then polish
//!
//! Every start is run for a few Levenberg-Marquardt evaluations (at most
//! 5 (2n + 1), or until the SSR falls by less than 1e-8 of itself), and the
//! starts are ranked by the SSR they reached. The best is run on with the
//! tight tests (a relative SSR reduction of 1e-14) for at most 20 (2n + 1)
//! evaluations; if it folds (below), fails or cannot be told apart, the
//! next. Running every start to the tight tests, as this fit once did, cost
//! about 17 times as much: over-parameterised counts (four segments on a
//! two-segment body) crawl along flat valleys for up to 100 (2n + 1)
//! evaluations a start, and a crawl that ran out was thrown away although
//! it was often the best start. On the tests' one-, two- and three-segment
//! bodies (300 seeds each, up to 5 segments: 4500 counts) the ranked starts
//! gave a lower BIC than running them all out in 1340 counts (of the 523
//! that way could not fit at all, all but 13), a higher one in 53, none of
//! them a count the BIC chose; the choice changed in 2 of the 900 frames,
//! each to a better fit of more segments.
//!
//! A best start still crawling after its 20 (2n + 1) evaluations is kept as
//! it stands: its SSR is an upper bound of the one it would reach. Only if
//! its count is the one the BIC chooses (or the count asked for) is it run
//! to convergence (at most 100 (2n + 1) evaluations a start, then the
//! starts behind it), which only lowers its BIC; a count that then fails
//! is set aside for the next. The BIC listed for a count not chosen may
//! therefore be such an upper bound.
//!
//! The foot search and the derivatives take what every marker shares from
//! the chain once per evaluation (each segment's trig, its searched range
//! and end points, its integral and end tangent), skip a segment whose
//! bounding disc is farther than the best foot so far, and the feet found
//! for the residuals are kept for the Jacobian at the same parameters: an
//! evaluation costs about half what it did, with the same feet bit for bit.
//! # Refusals and warnings
//!
//! Too few markers for the segment count (m + 1 <= 2n), more than
//! [`MAX_MARKERS`], a marker that is not finite and markers all at the base
//! are refused ([`FitError`], one line). A fit with a segment length that
//! is not positive, or a segment turning more than a full circle, is no
//! body and is set aside (a chain that doubles back, or loops, can lay its
//! arcs over the markers more closely than the real shape); if every start
//! gives one, that count is refused. The fit warns of a segment with fewer
//! than 2 markers on it, markers that fall beyond the fitted tip or are out
//! of order along the body, and an automatic choice at the largest count
//! tried.
//!
//! # Comparison
//!
//! [`compare`] measures tracked markers against a predicted chain (e.g. a
//! plan's final shape): each marker's exact distance to the nearest point of
//! the body (point-to-arc, no sampling), their RMS and maximum, and the
//! distance from the last marker to the predicted tip.

use nalgebra::DMatrix;
use serde::Serialize;
use vine_model::kinematics::{advance, chord_factors, joint_poses};
use vine_model::math::{rotate_cw, sin_cos};
use vine_model::{Arc, Point2, Pose, body_pose, tip_pose};

use crate::FitError;
use crate::stats::{Estimate, Model, Solution, Stop, fit_at, solve};
use crate::synth::Noise;
use vine_model::units::number_text;

/// How many segments to fit.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
pub enum Segments {
    /// Exactly this many.
    Count(usize),
    /// The count with the least BIC among 1..=max (fewer if the markers
    /// cannot fit max).
    Auto {
        /// The largest count tried.
        max: usize,
    },
}

/// One fitted segment (SI).
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct SegmentEstimate {
    /// Curvature kappa (1/m), positive toward +x.
    pub curvature: Estimate,
    /// Neutral length (m).
    pub length: Estimate,
}

/// A piecewise-constant-curvature shape fitted to markers.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ShapeFit {
    /// The fitted chain from the base.
    pub arcs: Vec<Arc>,
    /// Each segment's curvature and length with standard errors and 95 %
    /// intervals, from the base.
    pub segments: Vec<SegmentEstimate>,
    /// Per marker, its distance to the fitted body (m).
    pub marker_distances: Vec<f64>,
    /// RMS of `marker_distances` (m).
    pub rms: f64,
    /// Distance from the last marker to the fitted tip (m).
    pub tip_error: f64,
    /// 1 - SSR / SST, SST the markers' squared distances from their
    /// centroid.
    pub r_squared: f64,
    /// (segment count, BIC) for every count tried ([`Segments::Auto`]; an
    /// infinite BIC for a count that failed), or the one count.
    pub criterion: Vec<(usize, f64)>,
    /// Things to look at before trusting the fit.
    pub warnings: Vec<String>,
}

/// Tracked markers against a predicted chain.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Comparison {
    /// Per marker, its distance to the nearest point of the predicted body
    /// (m).
    pub marker_distances: Vec<f64>,
    /// Their RMS (m).
    pub rms: f64,
    /// Their maximum (m).
    pub max: f64,
    /// Distance from the last marker to the predicted tip (m).
    pub tip_error: f64,
}

/// Parameter names for messages (segments are numbered from 1 at the base;
/// beyond 16 segments the names no longer say which).
const KAPPA: [&str; 16] = [
    "kappa_1", "kappa_2", "kappa_3", "kappa_4", "kappa_5", "kappa_6", "kappa_7", "kappa_8", "kappa_9", "kappa_10",
    "kappa_11", "kappa_12", "kappa_13", "kappa_14", "kappa_15", "kappa_16",
];
const LENGTH: [&str; 16] = [
    "length_1",
    "length_2",
    "length_3",
    "length_4",
    "length_5",
    "length_6",
    "length_7",
    "length_8",
    "length_9",
    "length_10",
    "length_11",
    "length_12",
    "length_13",
    "length_14",
    "length_15",
    "length_16",
];

/// Most markers a frame may have: one every 0.1 mm of a 1 m body. A fit's
/// work grows with its markers ([`evaluations`]); past this a frame is
/// refused rather than fitted for minutes.
pub const MAX_MARKERS: usize = 10_000;

/// The residual evaluations a fit of `markers` markers is budgeted before
/// a count is chosen: for every count tried, each start's screen and the
/// best start's polish (the chosen count's run to convergence, when its
/// polish ran out, comes on top and is rarely needed). Each evaluation
/// costs about one foot search per marker, so the work of a fit is about
/// `markers * evaluations(markers, segments)` marker evaluations, a fifth
/// to a third of a microsecond each on a 2021 desktop core.
pub fn evaluations(markers: usize, segments: Segments) -> u64 {
    let top = match segments {
        Segments::Count(n) => n,
        Segments::Auto { max } => max.min(markers / 2),
    };
    (1..=top as u64)
        .map(|n| {
            let starts = if n == 1 { 1 } else { n + 2 };
            let per = 2 * n + 1;
            starts * SCREEN.patience as u64 * per + POLISH.patience as u64 * per
        })
        .sum()
}

/// How each start is run before they are ranked: to a relative reduction
/// of the SSR of 1e-8 (a change of the BIC by N 1e-8), or at most 5 (2n + 1)
/// evaluations.
const SCREEN: Stop = Stop { xtol: 1e-8, ftol: 1e-8, gtol: 1e-10, patience: 5 };

/// How the best start is run on: [`Stop::TIGHT`]'s tests, at most
/// 20 (2n + 1) evaluations.
const POLISH: Stop = Stop { patience: 20, ..Stop::TIGHT };

/// Below this RMS per unit body length, the SSR in the BIC counts as zero.
const RMS_FLOOR: f64 = 1e-9;

/// Fit a piecewise-constant-curvature chain from the base to `markers`
/// (base frame, m, ordered base to tip, the last at the tip). See the module
/// documentation for the method.
pub fn fit_shape(markers: &[Point2], segments: Segments) -> Result<ShapeFit, FitError> {
    if markers.len() > MAX_MARKERS {
        return Err(FitError::TooLarge {
            what: format!("{} markers", markers.len()),
            allowed: format!(
                "a shape fit takes at most {MAX_MARKERS} markers a frame (one every 0.1 mm of a 1 m body): thin them"
            ),
        });
    }
    check_markers(markers)?;
    match segments {
        Segments::Count(n) => {
            check_count(markers.len(), n)?;
            let one = finish(markers, n, ladder(markers, n).pop().expect("one fit per count")?)?;
            let bic = one.bic;
            let mut fit = one.into_fit(markers);
            fit.criterion = vec![(n, bic)];
            Ok(fit)
        }
        Segments::Auto { max } => fit_auto(markers, max),
    }
}

fn fit_auto(markers: &[Point2], max: usize) -> Result<ShapeFit, FitError> {
    if max == 0 {
        return Err(no_segments());
    }
    let m = markers.len();
    // The largest count the markers can fit with an error estimate:
    // m + 1 > 2n.
    let feasible = m / 2;
    if feasible == 0 {
        check_count(m, 1)?;
    }
    let top = max.min(feasible);
    let mut criterion = Vec::new();
    let mut warnings = Vec::new();
    let mut trials: Vec<Option<Trial>> = Vec::new();
    let mut first_error = None;
    for (n, fit) in (1..=top).zip(ladder(markers, top)) {
        match fit {
            Ok(t) => {
                criterion.push((n, t.bic(markers.len())));
                trials.push(Some(t));
            }
            Err(e) => {
                criterion.push((n, f64::INFINITY));
                warnings.push(format!("the {n}-segment fit failed: {e}"));
                first_error.get_or_insert(e);
                trials.push(None);
            }
        }
    }
    // The least BIC; a count whose fit stopped on its budget is run to
    // convergence now (its SSR only falls, so it stays the least), and one
    // that then fails is set aside for the next.
    let best = loop {
        let Some(i) =
            (0..top).filter(|&i| trials[i].is_some()).min_by(|&a, &b| criterion[a].1.total_cmp(&criterion[b].1))
        else {
            return Err(first_error.expect("at least one count was tried"));
        };
        let n = i + 1;
        match finish(markers, n, trials[i].take().expect("filtered")) {
            Ok(f) => {
                criterion[i].1 = f.bic;
                break f;
            }
            Err(e) => {
                criterion[i].1 = f64::INFINITY;
                warnings.push(format!("the {n}-segment fit failed: {e}"));
            }
        }
    };
    let n = best.arcs.len();
    if top < max {
        warnings.push(format!("{m} markers can fit at most {top} segments, not the {max} asked for"));
    }
    if n == top && top > 1 {
        warnings.push(format!(
            "the BIC chose {n} segments, the largest count tried: more segments might fit better{}",
            if top < max { " (more markers would be needed)" } else { " (raise the maximum)" }
        ));
    }
    let mut fit = best.into_fit(markers);
    warnings.append(&mut fit.warnings);
    fit.warnings = warnings;
    fit.criterion = criterion;
    Ok(fit)
}

/// Markers every `spacing` m of arc length along `arcs` from s = spacing,
/// plus the tip, each with isotropic Gaussian noise of sd `noise_sd` (m)
/// from [`Noise::new`]`(seed)` (x then y per marker). Empty for an empty or
/// zero-length chain.
///
/// # Panics
///
/// If `spacing` is not positive and finite.
pub fn synth_markers(arcs: &[Arc], spacing: f64, noise_sd: f64, seed: u64) -> Vec<Point2> {
    assert!(spacing > 0.0 && spacing.is_finite(), "marker spacing must be positive, not {spacing}");
    let total: f64 = arcs.iter().map(|a| a.length).sum();
    if arcs.is_empty() || total.is_nan() || total <= 0.0 {
        return Vec::new();
    }
    let mut at: Vec<f64> = Vec::new();
    let mut k = 1usize;
    // A marker closer than a millionth of the spacing to the tip is the tip.
    while (k as f64) * spacing < total - 1e-6 * spacing {
        at.push(k as f64 * spacing);
        k += 1;
    }
    at.push(total);
    let mut noise = Noise::new(seed);
    at.into_iter()
        .map(|s| {
            let p = body_pose(arcs, s).expect("the chain is not empty");
            let dx = noise_sd * noise.gauss();
            let dy = noise_sd * noise.gauss();
            Point2::new(p.x + dx, p.y + dy)
        })
        .collect()
}

/// Each marker's exact distance to the body of `arcs` (from the base, no
/// extrapolation past either end), their RMS and maximum, and the distance
/// from the last marker to the chain's tip. All zero for no markers; an
/// empty chain is the base point.
pub fn compare(markers: &[Point2], arcs: &[Arc]) -> Comparison {
    let marker_distances: Vec<f64> = markers.iter().map(|&p| distance_to_chain(p, arcs)).collect();
    let max = marker_distances.iter().copied().fold(0.0, f64::max);
    let tip = tip_pose(arcs).position();
    let tip_error = markers.last().map_or(0.0, |p| p.distance(tip));
    Comparison { rms: crate::stats::rms(&marker_distances), max, tip_error, marker_distances }
}

/// Distance from `p` to the nearest point of the chain's body.
fn distance_to_chain(p: Point2, arcs: &[Arc]) -> f64 {
    if arcs.is_empty() {
        return p.distance(Point2::ORIGIN);
    }
    let poses = joint_poses(arcs);
    arcs.iter()
        .zip(&poses)
        .map(|(arc, start)| {
            let q = start.inverse_transform_point(p);
            nearest_on_arc(q, arc.curvature(), 0.0, arc.length.max(0.0)).1
        })
        .fold(f64::INFINITY, f64::min)
}

/// The point at arc length `v` (either sign) of an arc of curvature `kappa`
/// in its own frame (from the origin heading +y).
fn local_point(kappa: f64, v: f64) -> Point2 {
    let (fx, fy) = chord_factors(kappa * v);
    Point2::new(v * fx, v * fy)
}

/// The arc length in [lo, hi] of the point of an arc of curvature `kappa`
/// (own frame) nearest to `q`, and its distance, exactly: the nearer end, or
/// the circle's point on the line from its centre through `q`, taken on the
/// first turn at or after `lo` that it falls on (every turn gives the same
/// point).
fn nearest_on_arc(q: Point2, kappa: f64, lo: f64, hi: f64) -> (f64, f64) {
    nearest_on_arc_ends(q, kappa, lo, hi, local_point(kappa, lo), local_point(kappa, hi))
}

/// [`nearest_on_arc`] with the local points at `lo` and `hi` given.
fn nearest_on_arc_ends(q: Point2, kappa: f64, lo: f64, hi: f64, p_lo: Point2, p_hi: Point2) -> (f64, f64) {
    use core::f64::consts::TAU;
    let at = |v: f64| q.distance(local_point(kappa, v));
    let (d_lo, d_hi) = (q.distance(p_lo), q.distance(p_hi));
    let mut best = if d_hi < d_lo { (hi, d_hi) } else { (lo, d_lo) };
    let reach = lo.abs().max(hi.abs()).max(q.x.abs()).max(q.y.abs());
    let foot = if (kappa * reach).abs() < 1e-12 {
        // Straight to within rounding: the foot on the line.
        q.y.clamp(lo, hi)
    } else {
        // The centre is at (1/kappa, 0) and the point at v is
        // centre + (-cos kappa v, sin kappa v) / kappa; v grows with the
        // angle kappa v for kappa > 0 and falls with it for kappa < 0.
        let beta = (kappa * q.y).atan2(1.0 - kappa * q.x);
        let from = kappa * lo;
        let turn = if kappa > 0.0 { ((from - beta) / TAU).ceil() } else { ((from - beta) / TAU).floor() };
        let v = (beta + TAU * turn) / kappa;
        if v.is_finite() { v.clamp(lo, hi) } else { lo }
    };
    if foot != best.0 {
        let d = at(foot);
        if d < best.1 {
            best = (foot, d);
        }
    }
    best
}

// ---------------------------------------------------------------------------
// Checks

fn check_markers(markers: &[Point2]) -> Result<(), FitError> {
    if let Some(i) = markers.iter().position(|p| !(p.x.is_finite() && p.y.is_finite())) {
        let p = markers[i];
        return Err(FitError::NotIdentifiable {
            names: "the shape".into(),
            why: format!("marker {} is not finite (x {}, y {})", i + 1, p.x, p.y),
        });
    }
    if !markers.is_empty() && markers.iter().all(|p| p.distance(Point2::ORIGIN) < 1e-9) {
        return Err(FitError::NotIdentifiable {
            names: "the shape".into(),
            why: format!("all {} markers are at the base", markers.len()),
        });
    }
    Ok(())
}

fn no_segments() -> FitError {
    FitError::NotIdentifiable { names: "the shape".into(), why: "a fit needs at least one segment".into() }
}

/// m markers give m + 1 independent residuals; n segments have 2n
/// parameters.
fn check_count(m: usize, n: usize) -> Result<(), FitError> {
    if n == 0 {
        return Err(no_segments());
    }
    let points = if m == 0 { 0 } else { m + 1 };
    if points <= 2 * n {
        let names: Vec<&str> = (0..n).flat_map(|k| [kappa_name(k), length_name(k)]).collect();
        return Err(FitError::TooFewPoints {
            points,
            parameters: 2 * n,
            names: format!(
                "{}; {m} markers give {points} residuals, one distance each and two at the tip",
                names.join(", ")
            ),
        });
    }
    Ok(())
}

fn kappa_name(k: usize) -> &'static str {
    KAPPA.get(k).copied().unwrap_or("kappa_n")
}

fn length_name(k: usize) -> &'static str {
    LENGTH.get(k).copied().unwrap_or("length_n")
}

// ---------------------------------------------------------------------------
// One segment count

/// A fit of one count, before the report.
struct OneFit {
    arcs: Vec<Arc>,
    segments: Vec<SegmentEstimate>,
    /// Fitted arc length of every marker (the last is the total length).
    s: Vec<f64>,
    ssr: f64,
    bic: f64,
    /// The fitted parameters [kappa_1, ell_1, ...].
    coef: Vec<f64>,
}

impl OneFit {
    fn into_fit(self, markers: &[Point2]) -> ShapeFit {
        let c = compare(markers, &self.arcs);
        let centroid = {
            let m = markers.len() as f64;
            Point2::new(markers.iter().map(|p| p.x).sum::<f64>() / m, markers.iter().map(|p| p.y).sum::<f64>() / m)
        };
        let sst: f64 = markers.iter().map(|p| p.distance_squared(centroid)).sum();
        let r_squared = if sst > 0.0 { 1.0 - self.ssr / sst } else { 1.0 };
        let warnings = self.warnings();
        ShapeFit {
            arcs: self.arcs,
            segments: self.segments,
            marker_distances: c.marker_distances,
            rms: c.rms,
            tip_error: c.tip_error,
            r_squared,
            criterion: Vec::new(),
            warnings,
        }
    }

    fn warnings(&self) -> Vec<String> {
        let mut out = Vec::new();
        let total: f64 = self.arcs.iter().map(|a| a.length).sum();
        let interior = &self.s[..self.s.len() - 1];
        // The tolerance for "on the body": a millionth of its length.
        let tol = 1e-6 * total;
        let beyond = interior.iter().filter(|&&s| s > total + tol).count();
        if beyond > 0 {
            out.push(format!(
                "{} before the last fall{} beyond the fitted tip: is the last marker the tip?",
                markers_text(beyond),
                if beyond == 1 { "s" } else { "" }
            ));
        }
        let before = interior.iter().filter(|&&s| s < -tol).count();
        if before > 0 {
            out.push(format!(
                "{} fall{} behind the base on the fitted body",
                markers_text(before),
                if before == 1 { "s" } else { "" }
            ));
        }
        if let Some(i) = self.s.windows(2).position(|w| w[1] < w[0] - tol) {
            out.push(format!("markers {} and {} are out of order along the fitted body", i + 1, i + 2));
        }
        let mut start = 0.0;
        for (k, arc) in self.arcs.iter().enumerate() {
            let end = start + arc.length;
            let last = k + 1 == self.arcs.len();
            // A marker within the tolerance of a joint is the earlier
            // segment's (as one exactly at it is).
            let on = self
                .s
                .iter()
                .filter(|&&s| (if k == 0 { s >= -tol } else { s > start + tol }) && (last || s <= end + tol))
                .count();
            if on < 2 {
                out.push(format!(
                    "segment {} ({} mm long) has {} on it: its curvature rests on the markers beyond it",
                    k + 1,
                    number_text((arc.length * 1e4).round() / 10.0),
                    markers_text(on)
                ));
            }
            start = end;
        }
        out
    }
}

/// "1 marker", "2 markers".
fn markers_text(n: usize) -> String {
    format!("{n} marker{}", if n == 1 { "" } else { "s" })
}

/// Fits of 1, 2, ..., `top` segments, each count also started from the
/// one before with each of its segments split in two.
fn ladder(markers: &[Point2], top: usize) -> Vec<Result<Trial, FitError>> {
    let mut out = Vec::with_capacity(top);
    let mut prev: Option<Vec<f64>> = None;
    for n in 1..=top {
        let fit = fit_count(markers, n, prev.as_deref());
        prev = fit.as_ref().ok().map(|f| f.best().p.clone());
        out.push(fit);
    }
    out
}

/// A count's fit before its report: the best start run to convergence
/// with its estimates, or run to its evaluation budget (its SSR an upper
/// bound of the converged one's) with the other starts behind it.
enum Trial {
    Done(OneFit),
    Stopped { best: Solution, rest: Vec<Solution>, folded: Option<FitError> },
}

impl Trial {
    fn best(&self) -> Solution {
        match self {
            Trial::Done(f) => {
                Solution { p: f.coef.clone(), ssr: f.ssr, converged: true, evaluations: 0, why: String::new() }
            }
            Trial::Stopped { best, .. } => best.clone(),
        }
    }

    fn bic(&self, m: usize) -> f64 {
        match self {
            Trial::Done(f) => f.bic,
            Trial::Stopped { best, .. } => bic(m, best.p.len() / 2, &best.p, best.ssr),
        }
    }
}

/// The BIC of a fit of `n` segments (parameters `p`, sum of squares
/// `ssr`) to `m` markers, N = m + 1, the SSR floored at N (1e-9 L)^2.
fn bic(m: usize, n: usize, p: &[f64], ssr: f64) -> f64 {
    let total: f64 = (0..n).map(|k| p[2 * k + 1]).sum();
    let big_n = (m + 1) as f64;
    let floor = big_n * (RMS_FLOOR * total) * (RMS_FLOOR * total);
    big_n * (ssr.max(floor).max(f64::MIN_POSITIVE) / big_n).ln() + (2 * n) as f64 * big_n.ln()
}

/// The starts are run with [`SCREEN`] and ranked by their SSR; the best is
/// run on with [`POLISH`] (and, if it folds, fails or cannot be told
/// apart, the next). A best that runs out of [`POLISH`]'s evaluations is
/// a [`Trial::Stopped`], finished by [`finish`] only if its count is the
/// one chosen.
fn fit_count(markers: &[Point2], n: usize, prev: Option<&[f64]>) -> Result<Trial, FitError> {
    let model = ChainModel::new(markers, n);
    let mut first_error = None;
    let mut starts: Vec<Vec<f64>> = splits(n).iter().map(|split| start_values(markers, split)).collect();
    if let Some(prev) = prev.filter(|p| p.len() + 2 == 2 * n) {
        for k in 0..n - 1 {
            let mut p = prev.to_vec();
            let (kappa, len) = (p[2 * k], p[2 * k + 1]);
            p[2 * k + 1] = len / 2.0;
            p.splice(2 * k + 2..2 * k + 2, [kappa, len / 2.0]);
            starts.push(p);
        }
    }
    let mut folded: Option<FitError> = None;
    let mut candidates = Vec::with_capacity(starts.len());
    for p0 in &starts {
        match solve(&model, p0, SCREEN) {
            Ok(sol) if fold(n, &sol.p, &mut folded) => {}
            Ok(sol) => candidates.push(sol),
            Err(e) => {
                first_error.get_or_insert(e);
            }
        }
    }
    // Stable: of equal SSRs the earlier start.
    candidates.sort_by(|a, b| a.ssr.total_cmp(&b.ssr));
    let mut rest = candidates.into_iter();
    while let Some(c) = rest.next() {
        match solve(&model, &c.p, POLISH) {
            Ok(sol) if fold(n, &sol.p, &mut folded) => {}
            Ok(sol) if sol.converged => match one_fit(markers, n, &model, sol) {
                Ok(f) => return Ok(Trial::Done(f)),
                Err(e) => {
                    first_error.get_or_insert(e);
                }
            },
            Ok(sol) => return Ok(Trial::Stopped { best: sol, rest: rest.collect(), folded }),
            Err(e) => {
                first_error.get_or_insert(e);
            }
        }
    }
    Err(folded.or(first_error).expect("at least one start was tried"))
}

/// Whether the fit `p` is no body: a segment of non-positive length (a
/// chain that doubles back can wrap its arcs over the markers and beat the
/// real shape's SSR), or one turning more than a full circle (a loop is a
/// closed curve whose points are near the markers in any order: on 10 000
/// markers 0.055 mm apart with 1 mm noise, four loops of 1.4 km each beat
/// the real one-arc body's RMS of 1 mm with 0.46 mm). Such fits are set
/// aside, and the first is reported only if no start gives a real one.
fn fold(n: usize, p: &[f64], folded: &mut Option<FitError>) -> bool {
    if let Some(k) = (0..n).find(|&k| p[2 * k + 1].is_nan() || p[2 * k + 1] <= 0.0) {
        folded.get_or_insert_with(|| FitError::NotIdentifiable {
            names: length_name(k).into(),
            why: format!(
                "its fitted value {} mm is not positive; fit fewer segments",
                number_text((p[2 * k + 1] * 1e6).round() / 1e3)
            ),
        });
        return true;
    }
    if let Some(k) = (0..n).find(|&k| {
        let bend = (p[2 * k] * p[2 * k + 1]).abs();
        bend.is_nan() || bend > core::f64::consts::TAU
    }) {
        folded.get_or_insert_with(|| FitError::NotIdentifiable {
            names: format!("{} and {}", kappa_name(k), length_name(k)),
            why: format!(
                "the segment would turn {} degrees, more than a full circle (a loop, near the markers in any order); fit fewer segments",
                number_text((p[2 * k] * p[2 * k + 1]).to_degrees().round())
            ),
        });
        return true;
    }
    false
}

/// A count's fit, run to convergence: a [`Trial::Stopped`]'s best and then
/// the starts behind it are run with [`Stop::TIGHT`] until one converges
/// to a body whose parameters can be told apart.
fn finish(markers: &[Point2], n: usize, trial: Trial) -> Result<OneFit, FitError> {
    let (best, rest, mut folded) = match trial {
        Trial::Done(f) => return Ok(f),
        Trial::Stopped { best, rest, folded } => (best, rest, folded),
    };
    let model = ChainModel::new(markers, n);
    let mut first_error = None;
    for c in core::iter::once(best).chain(rest) {
        match solve(&model, &c.p, Stop::TIGHT) {
            Ok(sol) if fold(n, &sol.p, &mut folded) => {}
            Ok(sol) if sol.converged => match one_fit(markers, n, &model, sol) {
                Ok(f) => return Ok(f),
                Err(e) => {
                    first_error.get_or_insert(e);
                }
            },
            Ok(sol) => {
                first_error.get_or_insert(FitError::NoConvergence { names: model.names().join(", "), why: sol.why });
            }
            Err(e) => {
                first_error.get_or_insert(e);
            }
        }
    }
    Err(folded.or(first_error).expect("at least one start was tried"))
}

/// The estimates and the fitted arc lengths of a converged solution.
fn one_fit(markers: &[Point2], n: usize, model: &ChainModel, sol: Solution) -> Result<OneFit, FitError> {
    let m = markers.len();
    let fit = fit_at(model, sol.p)?;
    let chain = Chain::new(&fit.coef, n);
    let arcs: Vec<Arc> = (0..n).map(|k| Arc::new(chain.kappa[k] * chain.len[k], chain.len[k])).collect();
    let segments: Vec<SegmentEstimate> =
        (0..n).map(|k| SegmentEstimate { curvature: fit.estimate(2 * k), length: fit.estimate(2 * k + 1) }).collect();
    let total = chain.total();
    let s: Vec<f64> = markers
        .iter()
        .enumerate()
        .map(|(i, &p)| {
            if i + 1 == m {
                total
            } else {
                let (j, v) = chain.foot(p);
                chain.from[j] + v
            }
        })
        .collect();
    let ssr = ssr(&fit.residuals);
    let bic = bic(m, n, &fit.coef, ssr);
    Ok(OneFit { arcs, segments, s, ssr, bic, coef: fit.coef })
}

fn ssr(r: &[f64]) -> f64 {
    r.iter().map(|v| v * v).sum()
}

/// Inner boundaries of the starts, as fractions of the polyline length:
/// equal pieces, then every inner boundary moved a third of a piece toward
/// the base, then toward the tip.
fn splits(n: usize) -> Vec<Vec<f64>> {
    let equal: Vec<f64> = (1..n).map(|k| k as f64 / n as f64).collect();
    if n < 2 {
        return vec![equal];
    }
    let shift = 1.0 / (3.0 * n as f64);
    let toward = |d: f64| equal.iter().map(|b| b + d).collect::<Vec<f64>>();
    vec![equal.clone(), toward(-shift), toward(shift)]
}

/// Start parameters [kappa_1, ell_1, ..., kappa_n, ell_n] for pieces of
/// the marker polyline split at the fractions `inner` of its length.
fn start_values(markers: &[Point2], inner: &[f64]) -> Vec<f64> {
    let n = inner.len() + 1;
    // Cumulative chord length from the base.
    let mut u = Vec::with_capacity(markers.len());
    let mut prev = Point2::ORIGIN;
    let mut acc = 0.0;
    for &p in markers {
        acc += p.distance(prev);
        u.push(acc);
        prev = p;
    }
    let total = acc;
    let at = |s: f64| -> Point2 {
        // The polyline point at chord length s.
        let mut a = Point2::ORIGIN;
        let mut ua = 0.0;
        for (i, &b) in markers.iter().enumerate() {
            let ub = u[i];
            if s <= ub {
                let f = if ub > ua { (s - ua) / (ub - ua) } else { 0.0 };
                return Point2::new(a.x + f * (b.x - a.x), a.y + f * (b.y - a.y));
            }
            a = b;
            ua = ub;
        }
        a
    };
    let bounds: Vec<f64> = core::iter::once(0.0).chain(inner.iter().map(|f| f * total)).chain([total]).collect();
    let mut p = Vec::with_capacity(2 * n);
    let mut heading = 0.0;
    for k in 0..n {
        let (a, b) = (at(bounds[k]), at(bounds[k + 1]));
        let len = bounds[k + 1] - bounds[k];
        let chord = (b.x - a.x).atan2(b.y - a.y);
        let turn = wrap(chord - heading);
        let bend = 2.0 * turn;
        let kappa = if len > 0.0 { bend / len } else { 0.0 };
        p.push(kappa);
        p.push(len);
        heading += bend;
    }
    p
}

/// An angle in (-pi, pi].
fn wrap(a: f64) -> f64 {
    use core::f64::consts::{PI, TAU};
    let w = a - TAU * ((a + PI) / TAU).floor();
    if w <= -PI { w + TAU } else { w }
}

// ---------------------------------------------------------------------------
// The chain and its derivatives

/// A chain of n arcs from the parameter vector [kappa_1, ell_1, ...]. Its
/// point and derivatives are defined past both ends too (the end segments
/// continued with their curvatures), where markers beyond the tip or behind
/// the base find their feet.
///
/// What every marker's foot and gradient need of a segment is computed once
/// per chain, not once per marker: the trig of its start heading, the range
/// searched for feet with its end points, a disc holding that range (for
/// skipping the segments a marker is certainly farther from than its best
/// foot so far), the integral of the body point over the whole segment and
/// the tangent at its end. Every value is the one the per-marker
/// computation gave, bit for bit.
struct Chain {
    kappa: Vec<f64>,
    len: Vec<f64>,
    /// Arc length at each segment's start.
    from: Vec<f64>,
    /// Start pose of each segment, then the tip.
    poses: Vec<Pose>,
    /// Per segment: (sin, cos) of its start heading.
    sc: Vec<(f64, f64)>,
    /// Per segment: the local arc lengths searched for feet, and the local
    /// points at both ends.
    range: Vec<(f64, f64, Point2, Point2)>,
    /// Per segment: a disc (centre in the base frame, radius) holding the
    /// body over its range.
    disc: Vec<(Point2, f64)>,
    /// Per segment: the integral of the body point over its length.
    full: Vec<Point2>,
    /// Per segment: the tangent at its end.
    end_tangent: Vec<Point2>,
}

fn tangent(phi: f64) -> Point2 {
    let (sn, cs) = sin_cos(phi);
    Point2::new(sn, cs)
}

impl Chain {
    fn new(p: &[f64], n: usize) -> Self {
        let kappa: Vec<f64> = (0..n).map(|k| p[2 * k]).collect();
        let len: Vec<f64> = (0..n).map(|k| p[2 * k + 1]).collect();
        let mut from = Vec::with_capacity(n);
        let mut poses = Vec::with_capacity(n + 1);
        let mut pose = Pose::BASE;
        let mut s = 0.0;
        for k in 0..n {
            from.push(s);
            poses.push(pose);
            pose = advance(pose, &Arc::new(kappa[k] * len[k], len[k]));
            s += len[k];
        }
        poses.push(pose);
        let sc: Vec<(f64, f64)> = poses[..n].iter().map(|q| sin_cos(q.phi)).collect();
        let total: f64 = len.iter().sum::<f64>().abs();
        let reach =
            |kappa: f64| if kappa == 0.0 { total } else { total.min(core::f64::consts::FRAC_PI_2 / kappa.abs()) };
        let mut range = Vec::with_capacity(n);
        let mut disc = Vec::with_capacity(n);
        for j in 0..n {
            let (mut lo, mut hi) = (len[j].min(0.0), len[j].max(0.0));
            if j == 0 {
                lo -= reach(kappa[0]);
            }
            if j + 1 == n {
                hi += reach(kappa[j]);
            }
            range.push((lo, hi, local_point(kappa[j], lo), local_point(kappa[j], hi)));
            // Every body point within the range is within half its arc
            // length of the middle point (a chord is no longer than its
            // arc); the radius is padded far beyond any rounding.
            let (s, c) = sc[j];
            let mid = poses[j].transform_point_sc(s, c, local_point(kappa[j], 0.5 * (lo + hi)));
            let r = 0.5 * (hi - lo);
            disc.push((mid, r + 1e-12 * (r + mid.x.abs() + mid.y.abs())));
        }
        let mut chain = Chain { kappa, len, from, poses, sc, range, disc, full: Vec::new(), end_tangent: Vec::new() };
        chain.full = (0..n).map(|k| chain.integral(k, chain.len[k])).collect();
        chain.end_tangent = (0..n).map(|k| tangent(chain.poses[k + 1].phi)).collect();
        chain
    }

    fn total(&self) -> f64 {
        self.len.iter().sum()
    }

    /// `p` in segment j's own frame.
    fn local(&self, j: usize, p: Point2) -> Point2 {
        let (s, c) = self.sc[j];
        let pose = self.poses[j];
        let dx = p.x - pose.x;
        let dy = p.y - pose.y;
        Point2 { x: c * dx - s * dy, y: s * dx + c * dy }
    }

    /// The foot of `p`: the segment and local arc length of the body point
    /// nearest to it, the first segment continued behind the base and the
    /// last beyond the tip by up to a quarter turn (at most the body's
    /// length), so that the foot of a marker near either end is still a
    /// normal foot. Of equally near segments the first is taken.
    ///
    /// The segment whose disc is nearest is tried first; a segment whose
    /// disc is farther than the best distance so far cannot hold a nearer
    /// point and is skipped, so the answer is the one trying every segment
    /// gives.
    fn foot(&self, p: Point2) -> (usize, f64) {
        let n = self.len.len();
        let bound = |j: usize| {
            let (c, r) = self.disc[j];
            p.distance(c) - r
        };
        let at = |j: usize| {
            let (lo, hi, p_lo, p_hi) = self.range[j];
            nearest_on_arc_ends(self.local(j, p), self.kappa[j], lo, hi, p_lo, p_hi)
        };
        let first = (0..n).min_by(|&a, &b| bound(a).total_cmp(&bound(b))).unwrap_or(0);
        let (v, d) = at(first);
        let mut best = (first, v, d);
        for j in 0..n {
            if j == first || bound(j) > best.2 * (1.0 + 1e-12) {
                continue;
            }
            let (v, d) = at(j);
            if d < best.2 || (d == best.2 && j < best.0) {
                best = (j, v, d);
            }
        }
        (best.0, best.1)
    }

    fn point(&self, j: usize, v: f64) -> Point2 {
        let (fx, fy) = chord_factors(self.kappa[j] * v);
        let (s, c) = self.sc[j];
        self.poses[j].transform_point_sc(s, c, Point2::new(v * fx, v * fy))
    }

    fn heading(&self, j: usize, v: f64) -> f64 {
        self.poses[j].phi + self.kappa[j] * v
    }

    /// Integral of the body point over segment j's first `w` of arc length.
    fn integral(&self, j: usize, w: f64) -> Point2 {
        let t = self.kappa[j] * w;
        let (gx, gy) = if t.abs() < 1e-2 {
            let t2 = t * t;
            (t * (1.0 / 6.0 - t2 * (1.0 / 120.0 - t2 / 5040.0)), 0.5 - t2 * (1.0 / 24.0 - t2 / 720.0))
        } else {
            let h = (0.5 * t).sin();
            ((t - t.sin()) / (t * t), 2.0 * h * h / (t * t))
        };
        let pose = self.poses[j];
        let (sn, cs) = self.sc[j];
        let r = rotate_cw(sn, cs, Point2::new(w * w * gx, w * w * gy));
        Point2::new(w * pose.x + r.x, w * pose.y + r.y)
    }

    /// d c / d (kappa_k, ell_k) for every k, at local arc length v of
    /// segment j, with s held fixed (or, for the tip, s = total).
    fn gradient(&self, j: usize, v: f64, tip: bool, out: &mut [Point2]) {
        let c = self.point(j, v);
        // The heading derivative of a vector: a -> (a_y, -a_x).
        let perp = |a: Point2| Point2::new(a.y, -a.x);
        let t_here = tangent(self.heading(j, v));
        for k in 0..self.len.len() {
            let (dk, dl) = if k < j {
                let ell = self.len[k];
                let i = self.full[k];
                let dk = perp(Point2::new(ell * c.x - i.x, ell * c.y - i.y));
                let end = self.poses[k + 1];
                let t_end = self.end_tangent[k];
                let kappa = self.kappa[k];
                let r = perp(Point2::new(c.x - end.x, c.y - end.y));
                let mut dl = Point2::new(kappa * r.x + t_end.x - t_here.x, kappa * r.y + t_end.y - t_here.y);
                if tip {
                    dl = Point2::new(dl.x + t_here.x, dl.y + t_here.y);
                }
                (dk, dl)
            } else if k == j {
                let i = self.integral(k, v);
                let dk = perp(Point2::new(v * c.x - i.x, v * c.y - i.y));
                let dl = if tip { t_here } else { Point2::ORIGIN };
                (dk, dl)
            } else {
                (Point2::ORIGIN, Point2::ORIGIN)
            };
            out[2 * k] = dk;
            out[2 * k + 1] = dl;
        }
    }
}

/// Parameters, and the foot (segment, local arc length) of every interior
/// marker on their chain.
type Feet = (Vec<f64>, Vec<(usize, f64)>);

/// The least-squares model: parameters [kappa_1, ell_1, ..., kappa_n,
/// ell_n]; per marker but the last, its signed distance to the body at its
/// foot (observed 0, so the residual is n . (marker - foot), n the body's
/// normal to the right), then the last marker's x and y against the tip.
///
/// The solver asks for the Jacobian at the parameters whose residuals it
/// has just taken, so the feet found for the residuals are kept for it
/// (recomputed for any other parameters).
struct ChainModel<'a> {
    n: usize,
    markers: &'a [Point2],
    observed: Vec<f64>,
    /// The parameters of the last residuals and the feet found for them.
    feet: std::cell::RefCell<Feet>,
}

impl<'a> ChainModel<'a> {
    fn new(markers: &'a [Point2], n: usize) -> Self {
        let tip = markers.last().copied().unwrap_or(Point2::ORIGIN);
        let mut observed = vec![0.0; markers.len().saturating_sub(1)];
        observed.extend([tip.x, tip.y]);
        ChainModel { n, markers, observed, feet: std::cell::RefCell::new((Vec::new(), Vec::new())) }
    }

    fn interior(&self) -> &'a [Point2] {
        &self.markers[..self.markers.len() - 1]
    }

    /// The feet of the interior markers on `chain` (of parameters `p`).
    fn feet_on(&self, p: &[f64], chain: &Chain) -> std::cell::Ref<'_, Vec<(usize, f64)>> {
        {
            let mut cache = self.feet.borrow_mut();
            if cache.0 != p || cache.1.len() != self.interior().len() {
                cache.0.clear();
                cache.0.extend_from_slice(p);
                cache.1.clear();
                cache.1.extend(self.interior().iter().map(|&m| chain.foot(m)));
            }
        }
        std::cell::Ref::map(self.feet.borrow(), |c| &c.1)
    }
}

/// The body's unit normal to the right at heading `phi`.
fn normal(phi: f64) -> Point2 {
    let (sn, cs) = sin_cos(phi);
    Point2::new(cs, -sn)
}

impl Model for ChainModel<'_> {
    fn names(&self) -> Vec<&'static str> {
        (0..self.n).flat_map(|k| [kappa_name(k), length_name(k)]).collect()
    }

    fn observed(&self) -> &[f64] {
        &self.observed
    }

    fn predict(&self, p: &[f64]) -> Vec<f64> {
        let chain = Chain::new(p, self.n);
        let feet = self.feet_on(p, &chain);
        let mut out: Vec<f64> = Vec::with_capacity(self.observed.len());
        out.extend(self.interior().iter().zip(feet.iter()).map(|(&m, &(j, v))| {
            let c = chain.point(j, v);
            let nrm = normal(chain.heading(j, v));
            nrm.x * (c.x - m.x) + nrm.y * (c.y - m.y)
        }));
        let tip = chain.poses[self.n];
        out.extend([tip.x, tip.y]);
        out
    }

    /// At a normal foot the derivative of the distance is the normal part
    /// of the body point's derivative at the fixed foot (the foot's own
    /// motion is along the body, and the normal turns perpendicular to
    /// itself).
    fn jacobian(&self, p: &[f64]) -> DMatrix<f64> {
        let chain = Chain::new(p, self.n);
        let interior = self.interior();
        let feet = self.feet_on(p, &chain);
        let mut jac = DMatrix::zeros(interior.len() + 2, 2 * self.n);
        let mut g = vec![Point2::ORIGIN; 2 * self.n];
        for (i, &(j, v)) in feet.iter().enumerate() {
            chain.gradient(j, v, false, &mut g);
            let nrm = normal(chain.heading(j, v));
            for (c, d) in g.iter().enumerate() {
                jac[(i, c)] = nrm.x * d.x + nrm.y * d.y;
            }
        }
        let last = self.n - 1;
        chain.gradient(last, chain.len[last], true, &mut g);
        let row = interior.len();
        for (c, d) in g.iter().enumerate() {
            jac[(row, c)] = d.x;
            jac[(row + 1, c)] = d.y;
        }
        jac
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The analytic Jacobian against central differences, away from the
    /// solution, with markers along, behind and beyond the chain.
    #[test]
    fn jacobian_matches_differences() {
        for n in 1..=3 {
            let p: Vec<f64> = (0..n).flat_map(|k| [2.0 - 1.7 * k as f64, 0.1 + 0.03 * k as f64]).collect();
            // Markers 4 mm either side of a different chain (the truth),
            // from 20 mm behind the base to 20 mm beyond the tip.
            let truth = Chain::new(&p.iter().map(|v| v * 1.1).collect::<Vec<f64>>(), n);
            let total = truth.total();
            let markers: Vec<Point2> = (0..12)
                .map(|i| {
                    let s = -0.02 + (total + 0.04) * i as f64 / 11.0;
                    let j = (0..n).find(|&j| s <= truth.from[j] + truth.len[j]).unwrap_or(n - 1);
                    let v = s - truth.from[j];
                    let c = truth.point(j, v);
                    let off = if i % 2 == 0 { 0.004 } else { -0.004 };
                    let nrm = normal(truth.heading(j, v));
                    Point2::new(c.x + off * nrm.x, c.y + off * nrm.y)
                })
                .collect();
            let model = ChainModel::new(&markers, n);
            let jac = model.jacobian(&p);
            for c in 0..p.len() {
                let h = 1e-6;
                let mut hi = p.clone();
                let mut lo = p.clone();
                hi[c] += h;
                lo[c] -= h;
                let (a, b) = (model.predict(&hi), model.predict(&lo));
                for r in 0..a.len() {
                    let fd = (a[r] - b[r]) / (2.0 * h);
                    assert!((fd - jac[(r, c)]).abs() < 1e-7, "n {n} row {r} col {c}: {fd} vs {}", jac[(r, c)]);
                }
            }
        }
    }

    /// The pruned foot search against the plain one (every segment, its
    /// range and nearest point found afresh): the same segment and arc
    /// length, bit for bit, on random chains and markers near and far.
    #[test]
    fn the_pruned_foot_is_the_plain_one() {
        fn plain(chain: &Chain, p: Point2) -> (usize, f64) {
            let n = chain.len.len();
            let total = chain.total().abs();
            let reach =
                |kappa: f64| if kappa == 0.0 { total } else { total.min(core::f64::consts::FRAC_PI_2 / kappa.abs()) };
            let mut best = (0, 0.0, f64::INFINITY);
            for j in 0..n {
                let q = chain.poses[j].inverse_transform_point(p);
                let (mut lo, mut hi) = (chain.len[j].min(0.0), chain.len[j].max(0.0));
                if j == 0 {
                    lo -= reach(chain.kappa[0]);
                }
                if j + 1 == n {
                    hi += reach(chain.kappa[j]);
                }
                let (v, d) = nearest_on_arc(q, chain.kappa[j], lo, hi);
                if d < best.2 {
                    best = (j, v, d);
                }
            }
            (best.0, best.1)
        }
        let mut rng = vine_model::math::xorshift_unit(0xf007);
        let mut tried = 0;
        for _ in 0..300 {
            let n = 1 + (rng() * 6.0) as usize;
            let p: Vec<f64> = (0..n).flat_map(|_| [(rng() - 0.5) * 20.0, 0.01 + rng() * 0.3]).collect();
            let chain = Chain::new(&p, n);
            for _ in 0..50 {
                let scale = [0.05, 0.5, 5.0][(rng() * 3.0) as usize];
                let q = Point2::new((rng() - 0.5) * scale, (rng() - 0.2) * scale);
                assert_eq!(chain.foot(q), plain(&chain, q), "{p:?} {q:?}");
                tried += 1;
            }
            // Markers on the body (feet at joints and ends included).
            for (j, &len) in chain.len.iter().enumerate() {
                for v in [0.0, 0.5 * len, len] {
                    let q = chain.point(j, v);
                    assert_eq!(chain.foot(q), plain(&chain, q), "{p:?} {q:?}");
                }
            }
        }
        assert_eq!(tried, 15_000);
    }

    #[test]
    fn arc_distance_is_exact() {
        let distance_to_arc = |p: Point2, _: Pose, arc: Arc| distance_to_chain(p, &[arc]);
        let arc = Arc::new(core::f64::consts::PI, 1.0);
        // A half circle of radius 1/pi, centre (1/pi, 0): the centre is
        // 1/pi from every point, a point beyond it on the x axis is at the
        // start's distance.
        let r = 1.0 / core::f64::consts::PI;
        assert!((distance_to_arc(Point2::new(r, 0.0), Pose::BASE, arc) - r).abs() < 1e-15);
        assert!((distance_to_arc(Point2::new(r, 0.5), Pose::BASE, arc) - (0.5 - r)).abs() < 1e-15);
        assert!((distance_to_arc(Point2::new(-0.1, 0.0), Pose::BASE, arc) - 0.1).abs() < 1e-15);
        // Straight: the foot on the line, and past its end.
        let line = Arc::new(0.0, 1.0);
        assert!((distance_to_arc(Point2::new(0.3, 0.5), Pose::BASE, line) - 0.3).abs() < 1e-15);
        assert!((distance_to_arc(Point2::new(0.0, 1.5), Pose::BASE, line) - 0.5).abs() < 1e-15);
    }

    /// The nearest point on arcs of either sign up to one and a half turns
    /// long, and on ranges starting behind the origin, against sampling.
    #[test]
    fn nearest_on_arc_matches_sampling() {
        for kappa in [-7.0, -0.5, 1e-13, 3.0, 12.0] {
            for (lo, hi) in [(0.0, 0.3), (-0.2, 0.1), (0.0, 3.0 * core::f64::consts::PI / 12.0)] {
                for q in
                    [Point2::new(0.05, 0.1), Point2::new(-0.2, 0.02), Point2::new(0.3, -0.1), Point2::new(0.01, 0.4)]
                {
                    let (v, d) = nearest_on_arc(q, kappa, lo, hi);
                    assert!((lo..=hi).contains(&v) && (q.distance(local_point(kappa, v)) - d).abs() < 1e-15);
                    let brute = (0..=100_000)
                        .map(|i| q.distance(local_point(kappa, lo + (hi - lo) * i as f64 / 100_000.0)))
                        .fold(f64::INFINITY, f64::min);
                    assert!(d <= brute + 1e-12 && brute - d < 1e-8, "kappa {kappa} [{lo}, {hi}] {q:?}: {d} vs {brute}");
                }
            }
        }
    }

    #[test]
    fn wrap_is_in_range() {
        for a in [-7.0, -3.2, -1.0, 0.0, 1.0, 3.2, 7.0, core::f64::consts::PI] {
            let w = wrap(a);
            assert!(w > -core::f64::consts::PI && w <= core::f64::consts::PI, "{a} -> {w}");
            assert!(((a - w) / core::f64::consts::TAU - ((a - w) / core::f64::consts::TAU).round()).abs() < 1e-12);
        }
    }
}
