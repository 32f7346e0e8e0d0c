//! The shape fit and the shape comparison on synthetic markers from known
//! chains.

use vine_calib::FitError;
use vine_calib::shape::{Segments, ShapeFit, compare, fit_shape, synth_markers};
use vine_model::kinematics::body_pose;
use vine_model::{Arc, Point2, tip_pose};

/// Marker spacing of the tests (m) and the noise (m).
const SPACING: f64 = 0.01;
const SD: f64 = 0.001;

const ONE: [Arc; 1] = [Arc::new(0.5, 0.3)];
const TWO: [Arc; 2] = [Arc::new(0.4, 0.2), Arc::new(-0.6, 0.25)];
/// Unequal lengths, so the start's equal split is not the answer.
const THREE: [Arc; 3] = [Arc::new(0.3, 0.15), Arc::new(-0.8, 0.22), Arc::new(0.6, 0.1)];

fn fit(markers: &[Point2], segments: Segments) -> ShapeFit {
    fit_shape(markers, segments).unwrap_or_else(|e| panic!("{e}"))
}

/// The fitted chain equals `truth` to `rel` relative (curvature relative to
/// the larger of |kappa| and 1 / total length, so a straight segment is
/// judged too).
fn assert_recovers(f: &ShapeFit, truth: &[Arc], rel: f64) {
    assert_eq!(f.arcs.len(), truth.len(), "{:?}", f.arcs);
    let total: f64 = truth.iter().map(|a| a.length).sum();
    for (k, (got, want)) in f.segments.iter().zip(truth).enumerate() {
        let kappa = want.curvature();
        let scale = kappa.abs().max(1.0 / total);
        assert!(
            (got.curvature.value - kappa).abs() <= rel * scale,
            "segment {k}: curvature {} vs {kappa}",
            got.curvature.value
        );
        assert!(
            (got.length.value - want.length).abs() <= rel * want.length,
            "segment {k}: length {} vs {}",
            got.length.value,
            want.length
        );
        // The arcs and the estimates agree.
        assert!((f.arcs[k].length - got.length.value).abs() < 1e-15);
        assert!((f.arcs[k].curvature() - got.curvature.value).abs() < 1e-12);
    }
}

#[test]
fn noise_free_chains_are_recovered() {
    let straight_then_bent = [Arc::new(0.0, 0.2), Arc::new(1.2, 0.2)];
    for truth in [&ONE[..], &TWO[..], &THREE[..], &straight_then_bent[..]] {
        let markers = synth_markers(truth, SPACING, 0.0, 1);
        let f = fit(&markers, Segments::Count(truth.len()));
        assert_recovers(&f, truth, 1e-6);
        assert!(f.rms < 1e-9, "{truth:?}: rms {}", f.rms);
        assert!(f.tip_error < 1e-9, "{truth:?}: tip {}", f.tip_error);
        assert!(f.marker_distances.len() == markers.len());
        assert!(f.r_squared > 1.0 - 1e-12, "{}", f.r_squared);
        assert!(f.warnings.is_empty(), "{truth:?}: {:?}", f.warnings);
        assert_eq!(f.criterion.len(), 1);
        assert_eq!(f.criterion[0].0, truth.len());
    }
}

#[test]
fn synthetic_markers_are_spaced_along_the_body_to_the_tip() {
    // 0.45 m every 10 mm: s = 0.01 .. 0.44 and the tip, 45 markers.
    let markers = synth_markers(&TWO, SPACING, 0.0, 1);
    assert_eq!(markers.len(), 45);
    let first = body_pose(&TWO, 0.01).unwrap();
    assert!(markers[0].distance(first.position()) < 1e-15);
    assert!(markers[44].distance(tip_pose(&TWO).position()) < 1e-12);
    for w in markers.windows(2) {
        // A 10 mm arc of curvature <= 2.4 1/m has a chord 10 mm short by
        // at most s^3 kappa^2 / 24 = 2.4e-7 m.
        assert!((w[0].distance(w[1]) - SPACING).abs() < 3e-7, "{w:?}");
    }
    // Not a multiple: 0.455 m gives s = 0.01 .. 0.45 and the tip.
    assert_eq!(synth_markers(&[Arc::new(0.2, 0.455)], SPACING, 0.0, 1).len(), 46);
    // Seeded noise of the stated size.
    let a = synth_markers(&TWO, SPACING, SD, 5);
    assert_eq!(a, synth_markers(&TWO, SPACING, SD, 5));
    assert_ne!(a, synth_markers(&TWO, SPACING, SD, 6));
    let d: Vec<f64> = a.iter().zip(&markers).flat_map(|(p, q)| [p.x - q.x, p.y - q.y]).collect();
    let sd = (d.iter().map(|v| v * v).sum::<f64>() / d.len() as f64).sqrt();
    // 90 draws: the sample sd is within 25 % of 1 mm (about 3 standard errors).
    assert!((sd - SD).abs() < 0.25 * SD, "{sd}");
}

#[test]
fn noisy_two_segment_fit_is_within_its_standard_errors() {
    let markers = synth_markers(&TWO, SPACING, SD, 11);
    let f = fit(&markers, Segments::Count(2));
    for (k, (got, want)) in f.segments.iter().zip(&TWO).enumerate() {
        let zk = (got.curvature.value - want.curvature()) / got.curvature.stderr;
        let zl = (got.length.value - want.length) / got.length.stderr;
        assert!(zk.abs() < 4.0 && zl.abs() < 4.0, "segment {k}: z {zk} {zl}: {got:?}");
        // The intervals are t intervals on m + 1 - 2n = 42 degrees of
        // freedom: 2.018 standard errors either side.
        let half = (got.curvature.ci95[1] - got.curvature.ci95[0]) / 2.0;
        assert!((half / got.curvature.stderr - 2.018).abs() < 1e-3, "{half}");
        // 1 mm noise on 45 markers cannot pin a curvature to better than a
        // few hundredths of 1/m, nor leave it worse than a few tenths.
        assert!(got.curvature.stderr > 0.01 && got.curvature.stderr < 0.5, "{got:?}");
    }
    // The distances to the body are the normal parts of the noise: RMS
    // about 1 mm (42 degrees of freedom: within about 3 standard errors).
    assert!(f.rms > 0.65 * SD && f.rms < 1.35 * SD, "rms {}", f.rms);
    assert!(f.tip_error < 4.0 * SD, "tip {}", f.tip_error);
    assert!(f.r_squared > 0.9999 && f.r_squared < 1.0, "{}", f.r_squared);
}

/// Over 100 noise seeds each parameter's 95 % interval covers the truth at a
/// rate consistent with 95 % (a count below 86 has binomial(100, 0.95)
/// probability 1.4e-4), and the stated standard errors match the estimates'
/// spread over the seeds. Assigning markers their chord lengths instead
/// fails both: standard errors about 0.7 of the spread, coverage 81-86 %.
#[test]
fn intervals_cover_the_truth_at_95_percent() {
    let seeds = 100;
    let params = 2 * TWO.len();
    let mut covered = vec![0usize; params];
    let mut values = vec![Vec::new(); params];
    let mut stderrs = vec![Vec::new(); params];
    for seed in 0..seeds {
        let markers = synth_markers(&TWO, SPACING, SD, 1000 + seed);
        let f = fit(&markers, Segments::Count(2));
        for (k, (got, want)) in f.segments.iter().zip(&TWO).enumerate() {
            for (c, (e, truth)) in
                [(got.curvature, want.curvature()), (got.length, want.length)].into_iter().enumerate()
            {
                let i = 2 * k + c;
                covered[i] += usize::from(e.covers(truth));
                values[i].push(e.value);
                stderrs[i].push(e.stderr);
            }
        }
    }
    let names = ["kappa_1", "length_1", "kappa_2", "length_2"];
    for i in 0..params {
        let n = values[i].len() as f64;
        let mean = values[i].iter().sum::<f64>() / n;
        let spread = (values[i].iter().map(|v| (v - mean) * (v - mean)).sum::<f64>() / (n - 1.0)).sqrt();
        let stated = stderrs[i].iter().sum::<f64>() / n;
        // 100 seeds: the sample spread has a relative standard error of
        // about 7 %; 0.75 and 1.33 are about 4 of them.
        let ratio = stated / spread;
        assert!(
            (0.75..1.33).contains(&ratio),
            "{}: stated stderr {stated} vs spread {spread} over the seeds",
            names[i]
        );
        assert!(covered[i] >= 86, "{}: 95 % intervals covered the truth {} times in {seeds}", names[i], covered[i]);
    }
}

#[test]
fn auto_picks_two_segments_for_two_segment_data() {
    // A superfluous segment passes the BIC's penalty of 2 ln 46 = 7.7 about
    // 4 % of the time (measured over 300 other seeds): 3 or more wrong picks
    // in 20 seeds have probability about 4 %. These 20 seeds give 20 right.
    let mut right = 0;
    for seed in 0..20 {
        let f = fit(&synth_markers(&TWO, SPACING, SD, 200 + seed), Segments::Auto { max: 3 });
        let counts: Vec<usize> = f.criterion.iter().map(|c| c.0).collect();
        assert_eq!(counts, [1, 2, 3]);
        let best = f.criterion.iter().min_by(|a, b| a.1.total_cmp(&b.1)).unwrap().0;
        assert_eq!(best, f.arcs.len());
        right += usize::from(f.arcs.len() == 2);
        // One arc cannot follow two: the 1-segment BIC is far above.
        assert!(f.criterion[0].1 > f.criterion[1].1 + 100.0, "{:?}", f.criterion);
    }
    assert!(right >= 18, "2 segments picked {right} times in 20");
}

#[test]
fn auto_picks_one_segment_for_a_single_arc() {
    // As above: a second segment is chosen wrongly about 3 % of the time;
    // these 20 seeds give 20 right.
    let mut right = 0;
    for seed in 0..20 {
        let f = fit(&synth_markers(&ONE, SPACING, SD, 300 + seed), Segments::Auto { max: 3 });
        assert_eq!(f.criterion.len(), 3);
        right += usize::from(f.arcs.len() == 1);
    }
    assert!(right >= 18, "1 segment picked {right} times in 20");
    // Noise-free: the fewest segments that reproduce the markers.
    for truth in [&ONE[..], &TWO[..], &THREE[..]] {
        let f = fit(&synth_markers(truth, SPACING, 0.0, 1), Segments::Auto { max: 4 });
        assert_eq!(f.arcs.len(), truth.len(), "{truth:?}: {:?}", f.criterion);
        assert_recovers(&f, truth, 1e-6);
    }
}

#[test]
fn auto_at_its_maximum_warns() {
    let f = fit(&synth_markers(&THREE, SPACING, SD, 3), Segments::Auto { max: 2 });
    assert_eq!(f.arcs.len(), 2);
    assert!(f.warnings.iter().any(|w| w.contains("largest count tried")), "{:?}", f.warnings);
    // Five markers can fit at most 2 segments (5 + 1 > 4, not > 6).
    let five = &synth_markers(&TWO, 0.09, 0.0, 1);
    assert_eq!(five.len(), 5);
    let f = fit(five, Segments::Auto { max: 5 });
    assert_eq!(f.criterion.len(), 2, "{:?}", f.criterion);
    assert!(f.warnings.iter().any(|w| w.contains("at most 2 segments")), "{:?}", f.warnings);
}

#[test]
fn a_segment_with_too_few_markers_is_flagged() {
    // The middle segment is 25 mm long with markers every 20 mm: one marker
    // on it (at s = 220 mm). Noise-free, the fit still finds it.
    let truth = [Arc::new(0.3, 0.2), Arc::new(0.3, 0.025), Arc::new(-0.4, 0.2)];
    let markers = synth_markers(&truth, 0.02, 0.0, 1);
    let f = fit(&markers, Segments::Count(3));
    assert_recovers(&f, &truth, 1e-6);
    assert!(f.warnings.iter().any(|w| w.starts_with("segment 2 ")), "{:?}", f.warnings);
    assert!(!f.warnings.iter().any(|w| w.starts_with("segment 1 ") || w.starts_with("segment 3 ")));
}

#[test]
fn compare_with_the_generating_chain_is_zero() {
    for truth in [&ONE[..], &TWO[..], &THREE[..]] {
        let markers = synth_markers(truth, SPACING, 0.0, 1);
        let c = compare(&markers, truth);
        assert_eq!(c.marker_distances.len(), markers.len());
        assert!(c.max < 1e-12 && c.rms < 1e-12 && c.tip_error < 1e-12, "{c:?}");
    }
}

#[test]
fn compare_with_a_shifted_chain_gives_the_shift() {
    // A straight body against markers 5 mm to its right: 5 mm everywhere.
    let straight = [Arc::new(0.0, 0.3)];
    let markers: Vec<Point2> =
        synth_markers(&straight, SPACING, 0.0, 1).iter().map(|p| Point2::new(p.x + 0.005, p.y)).collect();
    let c = compare(&markers, &straight);
    assert!(c.marker_distances.iter().all(|d| (d - 0.005).abs() < 1e-12), "{c:?}");
    assert!((c.rms - 0.005).abs() < 1e-12 && (c.max - 0.005).abs() < 1e-12 && (c.tip_error - 0.005).abs() < 1e-12);
    // Two segments, markers 3 mm off the body along its normal (well inside
    // the radii, 0.5 m and 0.42 m): 3 mm from the body and from the tip.
    let d = 0.003;
    let markers: Vec<Point2> = (1..=45)
        .map(|i| {
            let p = body_pose(&TWO, i as f64 * SPACING).unwrap();
            Point2::new(p.x + d * p.phi.cos(), p.y - d * p.phi.sin())
        })
        .collect();
    let c = compare(&markers, &TWO);
    assert!(c.marker_distances.iter().all(|x| (x - d).abs() < 1e-12), "{c:?}");
    assert!((c.tip_error - d).abs() < 1e-12, "{c:?}");
    // The same markers against the chain they came from, grown 10 mm
    // further: the distances stay, the tip error is the 10 mm (and the 3 mm).
    let longer = [TWO[0], Arc::new(TWO[1].curvature() * 0.26, 0.26)];
    let c = compare(&markers, &longer);
    assert!(c.marker_distances.iter().all(|x| (x - d).abs() < 1e-12), "{c:?}");
    let tip = tip_pose(&longer).position();
    assert!((c.tip_error - markers[44].distance(tip)).abs() < 1e-15 && c.tip_error > 0.0099, "{c:?}");
}

/// The exact point-to-arc distance against the body sampled every 1 um.
#[test]
fn compare_distances_match_dense_sampling() {
    let total: f64 = THREE.iter().map(|a| a.length).sum();
    let samples: Vec<Point2> =
        (0..=470_000).map(|i| body_pose(&THREE, total * i as f64 / 470_000.0).unwrap().position()).collect();
    let mut state = 0x1234_5678_u64;
    let mut uniform = move || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        (state >> 11) as f64 / (1u64 << 53) as f64
    };
    let points: Vec<Point2> = (0..40).map(|_| Point2::new(0.4 * uniform() - 0.2, 0.5 * uniform() - 0.05)).collect();
    let c = compare(&points, &THREE);
    for (p, d) in points.iter().zip(&c.marker_distances) {
        let brute = samples.iter().map(|q| p.distance(*q)).fold(f64::INFINITY, f64::min);
        // Sampling every 1 um overestimates by at most 0.5 um.
        assert!(*d <= brute + 1e-12 && brute - d < 5e-7, "{p:?}: {d} vs {brute}");
    }
}

#[test]
fn too_few_markers_are_refused() {
    let markers = synth_markers(&TWO, 0.1, 0.0, 1);
    assert_eq!(markers.len(), 5);
    // 5 markers: 6 residuals fit 2 segments (4 parameters), not 3 (6).
    assert!(fit_shape(&markers, Segments::Count(2)).is_ok());
    let e = fit_shape(&markers, Segments::Count(3)).unwrap_err();
    assert!(matches!(e, FitError::TooFewPoints { points: 6, parameters: 6, .. }), "{e:?}");
    let text = e.to_string();
    assert!(!text.contains('\n') && text.contains("kappa_3") && text.contains("at least 7"), "{text}");
    // One marker cannot fit even one segment, automatically or not.
    let e = fit_shape(&markers[..1], Segments::Auto { max: 3 }).unwrap_err();
    assert!(matches!(e, FitError::TooFewPoints { points: 2, parameters: 2, .. }), "{e:?}");
    assert!(matches!(fit_shape(&[], Segments::Count(1)), Err(FitError::TooFewPoints { points: 0, .. })));
    let e = fit_shape(&markers, Segments::Count(0)).unwrap_err();
    assert!(e.to_string().contains("at least one segment"), "{e}");
}

#[test]
fn markers_that_are_not_finite_or_all_at_the_base_are_refused() {
    let mut markers = synth_markers(&TWO, SPACING, 0.0, 1);
    markers[7].y = f64::NAN;
    let e = fit_shape(&markers, Segments::Count(2)).unwrap_err();
    let text = e.to_string();
    assert!(matches!(e, FitError::NotIdentifiable { .. }), "{e:?}");
    assert!(!text.contains('\n') && text.contains("marker 8 is not finite"), "{text}");
    markers[7].y = f64::INFINITY;
    assert!(fit_shape(&markers, Segments::Auto { max: 3 }).is_err());

    let e = fit_shape(&[Point2::ORIGIN; 6], Segments::Count(1)).unwrap_err();
    let text = e.to_string();
    assert!(matches!(e, FitError::NotIdentifiable { .. }), "{e:?}");
    assert!(!text.contains('\n') && text.contains("at the base"), "{text}");
}
