//! `goal_breach` names the rule `check_goal` refuses by: over random goals
//! (garbage, special values, values at and around every limit), its verdict
//! equals a plain restatement of the rules, and the value it names is the
//! goal's and lies outside the range it gives.

use proptest::prelude::*;
use vine_firmware::safety::{Goal, GoalItem, Rule, SIDE_ARC_SLACK_M, check_goal, goal_breach, tendon_floor};
use vine_protocol::{Limits, MAX_REELS, NackReason};

fn limits() -> Limits {
    Limits {
        tendons: 2,
        locking_bodies: 2,
        min_side_ratio: 0.5,
        tendon_min_m: -0.2,
        main_reel_max_m: 1.2,
        locking_reel_max_m: 1.0,
        tendon_rate_max_m_s: 0.02,
        main_rate_max_m_s: 0.05,
        locking_rate_max_m_s: 0.02,
        main_pressure_max_pa: 60e3,
        locking_pressure_max_pa: 34.5e3,
        growth_threshold_pa: 34.5e3,
    }
}

/// The rules as the firmware's documentation lists them, one by one.
fn plain(g: &Goal, l: &Limits) -> Result<(), NackReason> {
    let (nt, nl) = (l.tendons as usize, l.locking_bodies as usize);
    let n = nt + 1 + nl;
    if g.reels.iter().chain([&g.main_pa, &g.locking_pa]).any(|x| !x.is_finite())
        || g.reels[n..].iter().any(|&x| x != 0.0)
    {
        return Err(NackReason::Malformed);
    }
    let main = g.reels[nt];
    let mut ok = main >= 0.0 && main <= l.main_reel_max_m;
    for i in nt + 1..n {
        ok &= g.reels[i] >= 0.0 && g.reels[i] <= l.locking_reel_max_m && g.reels[i] <= main;
    }
    let floor = (-(1.0 - l.min_side_ratio) * main.max(0.0) * 0.5).max(l.tendon_min_m);
    for i in 0..nt {
        ok &= g.reels[i] <= 0.0 && g.reels[i] >= l.tendon_min_m && g.reels[i] >= floor - SIDE_ARC_SLACK_M;
    }
    ok &= g.main_pa >= 0.0 && g.main_pa <= l.main_pressure_max_pa;
    ok &= g.locking_pa >= 0.0 && g.locking_pa <= l.locking_pressure_max_pa;
    ok &= g.grow || g.main_pa <= l.growth_threshold_pa;
    if ok { Ok(()) } else { Err(NackReason::Unsafe) }
}

fn value() -> impl Strategy<Value = f32> {
    prop_oneof![
        4 => -0.3f32..1.5,
        2 => -70e3f32..70e3,
        1 => Just(f32::NAN),
        1 => Just(f32::INFINITY),
        1 => Just(0.0f32),
        1 => Just(-0.0f32),
        1 => Just(1.2f32),
        1 => Just(-0.2f32),
        1 => Just(34.5e3f32),
        1 => any::<f32>(),
    ]
}

fn goal() -> impl Strategy<Value = Goal> {
    (proptest::array::uniform5(value()), prop::bool::weighted(0.1), value(), value(), any::<bool>()).prop_map(
        |(five, spill, main_pa, locking_pa, grow)| {
            let mut reels = [0.0f32; MAX_REELS];
            reels[..5].copy_from_slice(&five);
            if spill && MAX_REELS > 5 {
                reels[5] = 0.01;
            }
            Goal { reels, main_pa, locking_pa, grow }
        },
    )
}

/// A goal that passes, so small changes around the limits are tried too.
fn near_limits() -> impl Strategy<Value = Goal> {
    (0.0f32..1.2, 0.0f32..1.0, 0.0f32..1.0, -1e-5f32..1e-5, 0.0f32..70e3, any::<bool>()).prop_map(
        |(main, a, b, eps, p, grow)| {
            let l = limits();
            let floor = tendon_floor(&l, main);
            let mut reels = [0.0f32; MAX_REELS];
            reels[0] = floor + eps;
            reels[1] = eps;
            reels[2] = main;
            reels[3] = a * main;
            reels[4] = (b * main).min(l.locking_reel_max_m) + eps;
            Goal { reels, main_pa: p, locking_pa: p * 0.5, grow }
        },
    )
}

fn check(g: &Goal) -> Result<(), TestCaseError> {
    let l = limits();
    let want = plain(g, &l);
    prop_assert_eq!(check_goal(g, &l), want);
    match goal_breach(g, &l) {
        None => prop_assert!(want.is_ok()),
        Some(b) => {
            prop_assert_eq!(Err(b.rule.nack()), want);
            let named = match b.at {
                GoalItem::Reel(i) => g.reels[i],
                GoalItem::MainPressure => g.main_pa,
                GoalItem::LockingPressure => g.locking_pa,
            };
            prop_assert!(named.to_bits() == b.value.to_bits(), "{b:?} names {named}");
            if b.rule != Rule::NotFinite {
                let slack = if b.rule == Rule::SideArc { SIDE_ARC_SLACK_M } else { 0.0 };
                prop_assert!(b.value < b.min - slack || b.value > b.max || b.rule == Rule::Unfitted, "{b:?}");
            }
        }
    }
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(4000))]
    #[test]
    fn breach_agrees_with_the_rules(g in goal()) {
        check(&g)?;
    }

    #[test]
    fn breach_agrees_near_the_limits(g in near_limits()) {
        check(&g)?;
    }
}

#[test]
fn each_rule_is_named() {
    let l = limits();
    let mut reels = [0.0; MAX_REELS];
    reels[..5].copy_from_slice(&[-0.01, 0.0, 0.4, 0.2, 0.2]);
    let ok = Goal { reels, main_pa: 28e3, locking_pa: 20e3, grow: false };
    assert_eq!(goal_breach(&ok, &l), None);
    let with = |f: &dyn Fn(&mut Goal)| {
        let mut g = ok;
        f(&mut g);
        goal_breach(&g, &l).map(|b| (b.rule, b.at))
    };
    assert_eq!(with(&|g| g.reels[3] = -5.0), Some((Rule::Travel, GoalItem::Reel(3))));
    assert_eq!(with(&|g| g.reels[4] = 0.5), Some((Rule::PastTip, GoalItem::Reel(4))));
    assert_eq!(with(&|g| g.reels[1] = -0.15), Some((Rule::SideArc, GoalItem::Reel(1))));
    assert_eq!(with(&|g| g.reels[0] = 0.01), Some((Rule::Travel, GoalItem::Reel(0))));
    assert_eq!(with(&|g| g.main_pa = 40e3), Some((Rule::GrowthThreshold, GoalItem::MainPressure)));
    assert_eq!(with(&|g| g.locking_pa = 40e3), Some((Rule::PressureCap, GoalItem::LockingPressure)));
    assert_eq!(with(&|g| g.reels[2] = f32::NAN), Some((Rule::NotFinite, GoalItem::Reel(2))));
    assert_eq!(with(&|g| g.reels[5] = 1.0), Some((Rule::Unfitted, GoalItem::Reel(5))));
}
