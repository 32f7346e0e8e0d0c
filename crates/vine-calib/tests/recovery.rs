//! Fits recover known parameters from synthetic data, and their 95 %
//! intervals cover the truth as often as 95 % intervals should.
//!
//! Each coverage test fits [`SEEDS`] synthetic data sets (vine data synth
//! with seeds 1..=200) and counts how often the interval covers the true
//! value. If the intervals are right, the count is Binomial(200, 0.95):
//! mean 190, sd 3.08. The tests accept 179..=198, so a correct method fails
//! with probability under 0.1 % (P(X <= 178) = 3e-4, P(X >= 199) = 4e-4),
//! while intervals too narrow by a fifth (coverage about 89 %, mean 178) or
//! too wide by a third (about 99 %) fail most of the time. The seeds are
//! fixed, so every run checks the same data.

use vine_calib::synth;
use vine_calib::{friction, growth, wrinkle};
use vine_model::RobotParams;

const SEEDS: u64 = 200;
const LOW: usize = 179;
const HIGH: usize = 198;

fn assert_coverage(name: &str, covered: usize) {
    println!("{name}: covered in {covered} of {SEEDS}");
    assert!(
        (LOW..=HIGH).contains(&covered),
        "{name}: the 95 % interval covered the truth in {covered} of {SEEDS} data sets; a correct interval gives {LOW}..={HIGH}"
    );
}

fn table(s: &synth::Synth) -> vine_calib::data::Table {
    vine_calib::data::parse(&s.csv(), "synth.csv", s.kind).unwrap()
}

#[test]
fn wrinkle_intervals_cover_k_and_r() {
    let p = RobotParams::ucsb2021();
    let (mut k_known_r, mut k_fit_r, mut r_fit) = (0, 0, 0);
    for seed in 1..=SEEDS {
        let pts = wrinkle::points(&table(&synth::wrinkle(&p, seed)));
        let f = wrinkle::fit(&pts, p.tendon_offset, false).unwrap();
        k_known_r += f.offset.covers(p.wrinkle_offset) as usize;
        let g = wrinkle::fit(&pts, p.tendon_offset, true).unwrap();
        k_fit_r += g.offset.covers(p.wrinkle_offset) as usize;
        r_fit += g.tendon_offset.unwrap().covers(p.tendon_offset) as usize;
    }
    assert_coverage("K (r known)", k_known_r);
    assert_coverage("K (r fitted)", k_fit_r);
    assert_coverage("r", r_fit);
}

#[test]
fn wrinkle_angle_test_rejects_at_its_level() {
    // Synthetic tension does not depend on angle, so the 5 % test rejects
    // in about 5 % of data sets: Binomial(200, 0.05), mean 10, sd 3.08;
    // accept 2..=21 (each tail under 0.1 %).
    let p = RobotParams::ucsb2021();
    let rejected = (1..=SEEDS)
        .filter(|seed| {
            let pts = wrinkle::points(&table(&synth::wrinkle(&p, *seed)));
            !wrinkle::fit(&pts, p.tendon_offset, false).unwrap().angle_test.unwrap().independent
        })
        .count();
    assert!((2..=21).contains(&rejected), "rejected {rejected} of {SEEDS}");
}

#[test]
fn wrinkle_angle_test_sees_a_real_dependence() {
    // Tension rising 0.05 N per degree is found in every data set.
    let p = RobotParams::ucsb2021();
    for seed in 1..=20 {
        let mut s = synth::wrinkle(&p, seed);
        for r in &mut s.rows {
            r[2] += 0.05 * r[1].to_degrees();
        }
        let t = wrinkle::fit(&wrinkle::points(&table(&s)), p.tendon_offset, false).unwrap().angle_test.unwrap();
        assert!(!t.independent && t.p_value < 1e-6, "seed {seed}: {t:?}");
    }
}

#[test]
fn friction_intervals_cover_mu_c_and_beta() {
    let p = RobotParams::ucsb2021();
    let (mut mu, mut c, mut beta, mut linear_preferred) = (0, 0, 0, 0);
    for seed in 1..=SEEDS {
        let f = friction::fit(&friction::points(&table(&synth::friction(&p, seed))), p.locking_body_diameter).unwrap();
        mu += f.mu.covers(p.friction_mu) as usize;
        c += f.c.covers(p.friction_c) as usize;
        beta += f.linear().unwrap().beta.covers(p.friction_curvature_beta) as usize;
        linear_preferred += (f.preferred == Some(friction::Form::Linear)) as usize;
    }
    assert_coverage("mu", mu);
    assert_coverage("C", c);
    assert_coverage("beta", beta);
    // Data from the linear form mostly prefer it (not always: the forms
    // differ little at these curvatures).
    assert!(linear_preferred > SEEDS as usize / 2, "linear preferred in {linear_preferred} of {SEEDS}");
}

#[test]
fn friction_prefers_the_exponential_form_on_its_data() {
    // Data made with g = exp(-beta kappa), beta = 0.05 m (g(20.1) = 0.37,
    // where the linear form would give zero beyond 20 1/m): the criterion
    // picks the exponential form and recovers its beta.
    let p = RobotParams::ucsb2021();
    for seed in 1..=20 {
        let mut s = synth::friction(&p, seed);
        for r in &mut s.rows {
            let straight = core::f64::consts::PI * p.locking_body_diameter * (p.friction_mu * r[0] + p.friction_c);
            let noise = r[2] - straight * friction::Form::Linear.g(p.friction_curvature_beta, r[1]);
            r[2] = straight * friction::Form::Exponential.g(0.05, r[1]) + noise;
        }
        let f = friction::fit(&friction::points(&table(&s)), p.locking_body_diameter).unwrap();
        assert_eq!(f.preferred, Some(friction::Form::Exponential), "seed {seed}");
        let e = f.curvature.iter().find(|c| c.form == friction::Form::Exponential).unwrap();
        assert!((e.beta.value - 0.05).abs() < 4.0 * e.beta.stderr, "seed {seed}: {:?}", e.beta);
    }
}

#[test]
fn growth_intervals_cover_the_threshold_and_gain() {
    let p = RobotParams::ucsb2021();
    let (mut pg, mut g) = (0, 0);
    for seed in 1..=SEEDS {
        let f = growth::fit(&growth::points(&table(&synth::growth(&p, seed)))).unwrap();
        pg += f.threshold.covers(p.growth_threshold) as usize;
        g += f.gain.covers(p.growth_rate) as usize;
    }
    assert_coverage("P_g", pg);
    assert_coverage("G", g);
}

#[test]
fn noise_free_synthetic_data_give_the_truth_exactly() {
    // A robot file's values, not the preset's: the fits follow the data.
    let mut p = RobotParams::ucsb2021();
    p.wrinkle_offset = 2.2;
    p.friction_mu = 0.7;
    p.friction_c = 3000.0;
    p.friction_curvature_beta = 0.03;
    p.growth_threshold = 30e3;
    p.growth_rate = 3e-6;
    let clean = |mut s: synth::Synth, f: &dyn Fn(&[f64]) -> f64, col: usize| {
        for r in &mut s.rows {
            r[col] = f(r);
        }
        s
    };
    let w = clean(synth::wrinkle(&p, 1), &|r| vine_model::statics::wrinkle_tension(0.016, r[0], 2.2), 2);
    let f = wrinkle::fit(&wrinkle::points(&table(&w)), 0.016, true).unwrap();
    assert!((f.offset.value - 2.2).abs() < 1e-4 && (f.tendon_offset.unwrap().value - 0.016).abs() < 1e-8, "{f:?}");
    let fr = clean(
        synth::friction(&p, 1),
        &|r| core::f64::consts::PI * 0.011 * (0.7 * r[0] + 3000.0) * vine_model::statics::curvature_factor(0.03, r[1]),
        2,
    );
    let f = friction::fit(&friction::points(&table(&fr)), 0.011).unwrap();
    // The CSV keeps 6 decimals of N/cm (about 2e-7 of the values), so
    // agreement is to that.
    assert!((f.mu.value - 0.7).abs() < 1e-6 && (f.c.value - 3000.0).abs() < 1e-2, "{:?} {:?}", f.mu, f.c);
    assert!((f.linear().unwrap().beta.value - 0.03).abs() < 1e-8);
    let g = clean(synth::growth(&p, 1), &|r| 3e-6 * (r[0] - 30e3).max(0.0), 1);
    let f = growth::fit(&growth::points(&table(&g))).unwrap();
    assert!((f.threshold.value - 30e3).abs() < 1e-3 && (f.gain.value - 3e-6).abs() < 1e-12, "{f:?}");
}
