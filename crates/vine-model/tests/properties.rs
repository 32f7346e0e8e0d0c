//! Invariants of the kinematics and the state machine (proptest).

use proptest::prelude::*;
use vine_model::kinematics::{body_pose, chain_length};
use vine_model::{Arc, RobotParams, RobotState, TendonDisplacement, tip_pose};

fn arc() -> impl Strategy<Value = Arc> {
    (-9.5f64..9.5, 0.0f64..0.6).prop_map(|(bend, length)| Arc::new(bend, length))
}

/// Arcs of positive length: a zero-length arc with a bend is a kink, whose
/// heading at the junction is ambiguous (the body has no such shape).
fn body_arc() -> impl Strategy<Value = Arc> {
    (-9.5f64..9.5, 1e-3f64..0.6).prop_map(|(bend, length)| Arc::new(bend, length))
}

proptest! {
    #[test]
    fn splitting_a_segment_keeps_tip_and_heading(a in arc(), f in 0.0f64..1.0, prefix in prop::collection::vec(arc(), 0..3)) {
        let mut whole = prefix.clone();
        whole.push(a);
        let mut split = prefix.clone();
        split.push(Arc::new(a.bend * f, a.length * f));
        split.push(Arc::new(a.bend * (1.0 - f), a.length * (1.0 - f)));
        let t1 = tip_pose(&whole);
        let t2 = tip_pose(&split);
        prop_assert!((t1.x - t2.x).abs() < 1e-12 && (t1.y - t2.y).abs() < 1e-12, "{t1:?} {t2:?}");
        prop_assert!((t1.phi - t2.phi).abs() < 1e-12);
    }

    #[test]
    fn approach_angle_is_the_sum_of_bends(arcs in prop::collection::vec(arc(), 1..6)) {
        let sum: f64 = arcs.iter().map(|a| a.bend).sum();
        prop_assert!((tip_pose(&arcs).phi - sum).abs() < 1e-12);
    }

    #[test]
    fn body_points_are_continuous_and_end_at_the_tip(arcs in prop::collection::vec(body_arc(), 1..5)) {
        let total = chain_length(&arcs);
        let n = 400;
        let ds = total / n as f64;
        let mut prev = body_pose(&arcs, 0.0).unwrap();
        prop_assert!(prev.x.abs() < 1e-15 && prev.y.abs() < 1e-15);
        for i in 1..=n {
            let p = body_pose(&arcs, ds * i as f64).unwrap();
            let step = ((p.x - prev.x).powi(2) + (p.y - prev.y).powi(2)).sqrt();
            // A curve of arc length ds moves at most ds.
            prop_assert!(step <= ds * (1.0 + 1e-9) + 1e-15, "step {step} > ds {ds}");
            prev = p;
        }
        let tip = tip_pose(&arcs);
        prop_assert!((prev.x - tip.x).abs() < 1e-12 && (prev.y - tip.y).abs() < 1e-12);
        prop_assert!((prev.phi - tip.phi).abs() < 1e-12);
    }
}

#[derive(Clone, Debug)]
enum Op {
    Grow(f64),
    Retract(f64),
    Steer(f64, f64),
    SteerLocked(usize),
    Lock,
    LockTo(f64),
    Unlock,
}

fn op() -> impl Strategy<Value = Op> {
    prop_oneof![
        (-0.1f64..0.4).prop_map(Op::Grow),
        (-0.1f64..0.3).prop_map(Op::Retract),
        (-0.2f64..0.01, -0.2f64..0.01).prop_map(|(a, b)| Op::Steer(a, b)),
        (0usize..4).prop_map(Op::SteerLocked),
        Just(Op::Lock),
        (0.0f64..0.7).prop_map(Op::LockTo),
        Just(Op::Unlock),
    ]
}

proptest! {
    #[test]
    fn transitions_never_break_a_limit(ops in prop::collection::vec(op(), 1..40), pitch in prop::option::of(0.01f64..0.1)) {
        let mut params = RobotParams::ucsb2021();
        params.lock_pitch = pitch;
        let mut s = RobotState::new();
        for op in ops {
            let before = s.clone();
            let result = match op {
                Op::Grow(d) => s.grow(d, &params),
                Op::Retract(d) => s.retract(d, &params),
                Op::Steer(a, b) => s.steer(TendonDisplacement::new(a, b), &params),
                Op::SteerLocked(i) => s.steer_segment(i, TendonDisplacement::ZERO, &params),
                Op::Lock => s.lock(&params),
                Op::LockTo(l) => s.lock_to(l, &params),
                Op::Unlock => s.unlock(&params),
            };
            if result.is_err() {
                prop_assert_eq!(&s, &before, "a refused transition changed the state");
            }
            prop_assert!(s.check(&params).is_ok(), "{:?} after {:?}", s.check(&params), s);
            prop_assert!(s.everted_length() <= params.max_length * (1.0 + 1e-9));
        }
    }
}
