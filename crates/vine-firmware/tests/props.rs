//! No sequence of host frames, however wrong, makes the core command
//! anything unsafe: random frames (garbage values, NaN, infinities, huge
//! numbers, wrong list lengths, repeated and stale sequence numbers, bad
//! handshakes) interleaved with control steps on a plant that follows its
//! commands, and sensor glitches. After every step:
//!
//! - the limits in force are never looser than the hard limits;
//! - every pressure set point is finite, >= 0 and at most its cap; the
//!   main one above the growth threshold only while the targets in force
//!   (and the last targets the host had acknowledged) have `grow`, in
//!   `Running` or `Holding`; below it in `Fault`; both vented when
//!   emergency-stopped;
//! - every reel set point is within its travel, each tendon within its
//!   minimum and the side-arc limit of the main set point, each locking
//!   reel at most the main reel, and (while driven) moved at most its rate
//!   limit times the step;
//! - duties are finite and within [-1, 1] (the plant asserts it), every
//!   motor is disabled when emergency-stopped, and none is driven (duty
//!   0) when idle or faulted;
//! - telemetry carries only finite numbers;
//! - every frame gets exactly one answer (two for a good `Hello`), a
//!   refused frame changes nothing, and no sequence number is acknowledged
//!   twice in a session.

mod common;

use common::*;
use proptest::prelude::*;
use vine_firmware::PressureCommand;
use vine_protocol::{
    Actuator, DeviceMsg, DeviceState, HostMsg, Jog, Limits, MAX_REELS, PROTOCOL_VERSION, SCHEMA_HASH, Targets,
};

#[derive(Clone, Debug)]
enum Seq {
    Next,
    Repeat,
    Back(u32),
    Any(u32),
}

#[derive(Clone, Debug)]
enum Op {
    Send(Seq, HostMsg),
    Steps(u16, bool),
    Glitch(usize, Option<f32>),
    Push(usize, f32),
}

fn special() -> impl Strategy<Value = f32> {
    prop_oneof![
        Just(f32::NAN),
        Just(f32::INFINITY),
        Just(f32::NEG_INFINITY),
        Just(f32::MAX),
        Just(f32::MIN),
        Just(f32::MIN_POSITIVE),
        Just(-0.0f32),
        Just(1e30f32),
        any::<f32>(),
    ]
}

/// A length (m): mostly plausible, sometimes garbage.
fn metres() -> BoxedStrategy<f32> {
    prop_oneof![
        6 => -0.25f32..1.3,
        2 => -0.06f32..0.0,
        1 => special(),
    ]
    .boxed()
}

/// A pressure (Pa): mostly around the caps and the threshold.
fn pascals() -> impl Strategy<Value = f32> {
    prop_oneof![
        6 => -1_000.0f32..70_000.0,
        2 => prop_oneof![Just(34_500.0f32), Just(34_501.0), Just(60_000.0), Just(60_001.0), Just(0.0)],
        1 => special(),
    ]
}

fn list(v: BoxedStrategy<f32>) -> impl Strategy<Value = heapless::Vec<f32, 4>> {
    prop_oneof![
        8 => proptest::collection::vec(v.clone(), 2),
        1 => proptest::collection::vec(v, 0..=4),
    ]
    .prop_map(|v| heapless::Vec::from_slice(&v).unwrap())
}

fn wild_targets() -> impl Strategy<Value = Targets> {
    (list(metres()), metres(), list(metres()), pascals(), pascals(), any::<bool>()).prop_map(
        |(tendons_m, main_reel_m, locking_reels_m, main_pressure_pa, locking_pressure_pa, grow)| Targets {
            tendons_m,
            main_reel_m,
            locking_reels_m,
            main_pressure_pa,
            locking_pressure_pa,
            grow,
        },
    )
}

/// Targets a careful host would send (mostly within the hard limits, often
/// on them), so the robot really moves, grows and locks.
fn plausible_targets() -> impl Strategy<Value = Targets> {
    (
        0.0f32..=1.2,
        [0.0f32..=1.0, 0.0f32..=1.0],
        [0.0f32..=1.0, 0.0f32..=1.0],
        any::<bool>(),
        0.0f32..=1.0,
        0.0f32..=1.0,
    )
        .prop_map(|(main, tf, lf, grow, mp, lp)| {
            let floor = (-0.2f32).max(-0.25 * main);
            let edge = |f: f32| if f > 0.8 { floor } else { floor * f };
            let main_cap = if grow { 60_000.0 } else { 34_500.0 };
            Targets {
                tendons_m: heapless::Vec::from_slice(&[edge(tf[0]), edge(tf[1])]).unwrap(),
                main_reel_m: main,
                locking_reels_m: heapless::Vec::from_slice(&[main * lf[0], main * lf[1]]).unwrap(),
                main_pressure_pa: main_cap * mp,
                locking_pressure_pa: 34_500.0 * lp,
                grow,
            }
        })
}

fn targets() -> impl Strategy<Value = Targets> {
    prop_oneof![3 => plausible_targets(), 2 => wild_targets()]
}

/// Limits near the hard ones (looser and tighter), sometimes garbage.
fn limits() -> impl Strategy<Value = Limits> {
    let f = |x: f32| prop_oneof![8 => (x * 0.3)..(x * 3.0), 1 => special()];
    (
        prop_oneof![8 => Just(NT), 1 => any::<u8>()],
        prop_oneof![8 => Just(NL), 1 => any::<u8>()],
        prop_oneof![8 => 0.05f32..0.95, 1 => special()],
        prop_oneof![8 => -0.5f32..0.0, 1 => special()],
        (f(1.2), f(1.2), f(0.02), f(0.05), f(0.02)),
        (f(60_000.0), f(34_500.0), f(34_500.0)),
    )
        .prop_map(|(t, l, rho, tmin, (mm, lm, tr, mr, lr), (mp, lp, g))| Limits {
            tendons: t,
            locking_bodies: l,
            min_side_ratio: rho,
            tendon_min_m: tmin,
            main_reel_max_m: mm,
            locking_reel_max_m: lm,
            tendon_rate_max_m_s: tr,
            main_rate_max_m_s: mr,
            locking_rate_max_m_s: lr,
            main_pressure_max_pa: mp,
            locking_pressure_max_pa: lp,
            growth_threshold_pa: g,
        })
}

fn actuator() -> impl Strategy<Value = Actuator> {
    prop_oneof![
        (0u8..4).prop_map(Actuator::Tendon),
        Just(Actuator::Main),
        (0u8..4).prop_map(Actuator::Locking),
        Just(Actuator::MainPressure),
        Just(Actuator::LockingPressure),
    ]
}

fn host_msg() -> impl Strategy<Value = HostMsg> {
    prop_oneof![
        1 => prop_oneof![
            6 => Just(HostMsg::Hello { version: PROTOCOL_VERSION, schema: SCHEMA_HASH, session: 1 }),
            1 => (any::<u16>(), any::<u32>(), any::<u32>()).prop_map(|(version, schema, session)| HostMsg::Hello { version, schema, session }),
        ],
        2 => limits().prop_map(HostMsg::Configure),
        8 => targets().prop_map(HostMsg::SetTargets),
        4 => (actuator(), prop_oneof![4 => -0.05f32..0.05, 2 => -20_000.0f32..20_000.0, 1 => special()])
            .prop_map(|(actuator, delta)| HostMsg::Jog(Jog { actuator, delta })),
        1 => Just(HostMsg::Stop),
        1 => Just(HostMsg::EStop),
        3 => Just(HostMsg::ClearFault),
        8 => Just(HostMsg::Heartbeat),
    ]
}

fn op() -> impl Strategy<Value = Op> {
    let seq = prop_oneof![
        12 => Just(Seq::Next),
        2 => Just(Seq::Repeat),
        1 => (1u32..10).prop_map(Seq::Back),
        1 => any::<u32>().prop_map(Seq::Any),
    ];
    prop_oneof![
        14 => (seq, host_msg()).prop_map(|(s, m)| Op::Send(s, m)),
        8 => (prop_oneof![4 => 1u16..60, 1 => 60u16..1500], prop_oneof![4 => Just(true), 1 => Just(false)])
            .prop_map(|(n, live)| Op::Steps(n, live)),
        1 => (0usize..2, prop_oneof![3 => Just(None), 1 => special().prop_map(Some), 1 => (0.0f32..80_000.0).prop_map(Some)])
            .prop_map(|(c, v)| Op::Glitch(c, v)),
        1 => (0usize..5, -0.01f32..0.01).prop_map(|(i, d)| Op::Push(i, d)),
    ]
}

/// The checks after one step; `before` is the set points before it,
/// `dt` the step's length (s), `host_grow` whether the last targets the
/// host had acknowledged have `grow`.
fn check_step(r: &Rigged, before: &[f32], dt: f32, host_grow: bool) -> Result<(), TestCaseError> {
    let h = hard_limits();
    let l = *r.fw.limits();
    // Limits never looser than the hard ones.
    prop_assert!(l.min_side_ratio >= h.min_side_ratio && l.min_side_ratio < 1.0);
    prop_assert!(l.tendon_min_m >= h.tendon_min_m && l.tendon_min_m <= 0.0);
    prop_assert!(l.main_reel_max_m <= h.main_reel_max_m && l.locking_reel_max_m <= h.locking_reel_max_m);
    prop_assert!(l.tendon_rate_max_m_s <= h.tendon_rate_max_m_s);
    prop_assert!(l.main_rate_max_m_s <= h.main_rate_max_m_s);
    prop_assert!(l.locking_rate_max_m_s <= h.locking_rate_max_m_s);
    prop_assert!(l.main_pressure_max_pa <= h.main_pressure_max_pa);
    prop_assert!(l.locking_pressure_max_pa <= h.locking_pressure_max_pa);
    prop_assert!(l.growth_threshold_pa <= h.growth_threshold_pa);

    // Pressures.
    let state = r.fw.state();
    let cmds = r.fw.pressure_commands();
    let caps = [l.main_pressure_max_pa, l.locking_pressure_max_pa];
    for k in 0..2 {
        let reg = r.hw.reg[k];
        match cmds[k] {
            PressureCommand::SetPa(p) => {
                prop_assert_eq!(reg, Reg::Set(p));
                prop_assert!(p.is_finite() && p >= 0.0 && p <= caps[k], "channel {} at {} > {}", k, p, caps[k]);
            }
            PressureCommand::Vent => prop_assert_eq!(reg, Reg::Vent),
        }
    }
    prop_assert!(r.hw.max_commanded[0] <= h.main_pressure_max_pa);
    prop_assert!(r.hw.max_commanded[1] <= h.locking_pressure_max_pa);
    if let PressureCommand::SetPa(p) = cmds[0] {
        if p > l.growth_threshold_pa {
            prop_assert!(r.fw.goal().grow, "main {} above the threshold without grow", p);
            prop_assert!(host_grow, "main {} above the threshold; the host never asked to grow", p);
            prop_assert!(matches!(state, DeviceState::Running | DeviceState::Holding), "{:?}", state);
        }
        if state == DeviceState::Fault {
            prop_assert!(p < l.growth_threshold_pa);
        }
    }
    if state == DeviceState::EStopped {
        prop_assert_eq!(r.hw.reg, [Reg::Vent, Reg::Vent]);
        prop_assert!(r.hw.enabled.iter().all(|e| !e));
    }
    // A fault or idle device drives no motor: every duty 0.
    if matches!(state, DeviceState::Fault | DeviceState::Idle | DeviceState::EStopped) {
        prop_assert!(r.hw.duty.iter().all(|&d| d == 0.0), "{:?} with duties {:?}", state, r.hw.duty);
    }

    // Reel set points.
    let nt = NT as usize;
    let sp = r.fw.setpoints();
    let eps = 1e-5;
    let main = sp[nt];
    prop_assert!(main >= 0.0 && main <= l.main_reel_max_m, "main {}", main);
    for (i, &d) in sp[..nt].iter().enumerate() {
        prop_assert!(d <= 0.0 && d >= l.tendon_min_m, "tendon {} at {}", i, d);
        let side = -(1.0 - l.min_side_ratio) * main / 2.0;
        prop_assert!(d >= side - eps, "tendon {} at {} past the side arc {} (main {})", i, d, side, main);
    }
    for &p in &sp[nt + 1..] {
        prop_assert!(p >= 0.0 && p <= l.locking_reel_max_m && p <= main + eps, "locking {} (main {})", p, main);
    }
    if matches!(state, DeviceState::Running | DeviceState::Holding) {
        let rates = |i: usize| {
            if i < nt {
                l.tendon_rate_max_m_s
            } else if i == nt {
                l.main_rate_max_m_s
            } else {
                l.locking_rate_max_m_s
            }
        };
        for i in 0..sp.len() {
            let moved = (sp[i] - before[i]).abs();
            prop_assert!(moved <= rates(i) * dt * 1.0001 + 1e-7, "reel {} moved {} in {} s", i, moved, dt);
        }
    }
    Ok(())
}

fn check_telemetry(out: &[DeviceMsg]) -> Result<(), TestCaseError> {
    for m in out {
        if let DeviceMsg::Telemetry(t) = m {
            prop_assert!(t.main_pressure_pa.is_finite() && t.locking_pressure_pa.is_finite());
            prop_assert!(t.reels.iter().all(|x| x.position_m.is_finite() && x.rate_m_s.is_finite()));
        }
    }
    Ok(())
}

fn run(ops: Vec<Op>) -> Result<(), TestCaseError> {
    let mut r = Rigged::new();
    let mut last_seq = 0u32;
    let mut session_last: Option<u32> = None;
    let mut host_grow = false;
    let mut all = vec![
        Op::Send(Seq::Next, HostMsg::Hello { version: PROTOCOL_VERSION, schema: SCHEMA_HASH, session: 1 }),
        Op::Send(Seq::Next, HostMsg::Configure(hard_limits())),
    ];
    all.extend(ops);
    for op in all {
        match op {
            Op::Send(s, msg) => {
                let seq = match s {
                    Seq::Next => r.seq,
                    Seq::Repeat => last_seq,
                    Seq::Back(b) => r.seq.saturating_sub(b),
                    Seq::Any(x) => x,
                };
                if matches!(s, Seq::Next) {
                    r.seq += 1;
                }
                last_seq = seq;
                let goal = *r.fw.goal();
                let limits = *r.fw.limits();
                let state = r.fw.state();
                let in_session = r.fw.in_session();
                let is_hello = matches!(msg, HostMsg::Hello { .. });
                let set_grow = if let HostMsg::SetTargets(t) = &msg { Some(t.grow) } else { None };
                let a = r.send_seq(seq, msg);
                match a.as_slice() {
                    [DeviceMsg::HelloAck(_), DeviceMsg::Ack { seq: s }] => {
                        prop_assert!(is_hello && *s == seq);
                        session_last = Some(seq);
                        host_grow = false;
                    }
                    [DeviceMsg::Ack { seq: s }] => {
                        prop_assert_eq!(*s, seq);
                        if in_session {
                            let last = session_last.expect("a session");
                            prop_assert!(seq > last, "seq {} acknowledged after {}", seq, last);
                            session_last = Some(seq);
                        }
                        if let Some(g) = set_grow {
                            host_grow = g;
                        }
                    }
                    [DeviceMsg::Nack { seq: s, .. }] => {
                        prop_assert_eq!(*s, seq);
                        prop_assert_eq!(*r.fw.goal(), goal, "a refused frame changed the targets");
                        prop_assert_eq!(*r.fw.limits(), limits);
                        prop_assert_eq!(r.fw.state(), state);
                        if is_hello {
                            session_last = None;
                        }
                    }
                    other => prop_assert!(false, "answer {:?}", other),
                }
            }
            Op::Steps(n, live) => {
                for k in 0..n {
                    if live && k % 50 == 49 {
                        // A live host: heartbeats on the next number.
                        let in_session = r.fw.in_session();
                        let seq = r.seq;
                        let a = r.send(HostMsg::Heartbeat);
                        if in_session && matches!(a.as_slice(), [DeviceMsg::Ack { .. }]) {
                            let last = session_last.expect("a session");
                            prop_assert!(seq > last);
                            session_last = Some(seq);
                        }
                    }
                    let before: [f32; MAX_REELS] = {
                        let mut b = [0.0; MAX_REELS];
                        b[..r.fw.setpoints().len()].copy_from_slice(r.fw.setpoints());
                        b
                    };
                    let out = r.step();
                    check_step(&r, &before, 1e-3, host_grow)?;
                    check_telemetry(&out)?;
                }
            }
            Op::Glitch(c, v) => r.hw.reading[c] = v.map(Ok),
            Op::Push(i, d) => r.hw.pos[i] += d,
        }
    }
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 256, failure_persistence: None, ..ProptestConfig::default() })]

    #[test]
    fn no_host_sequence_commands_anything_unsafe(ops in proptest::collection::vec(op(), 1..80)) {
        run(ops)?;
    }
}

/// A scripted worst case: a live host that asks for every limit at once
/// (tendons on their side-arc floor, locks at the tip, pressures at their
/// caps, growth on and off) and then a little past it, while the robot
/// moves.
#[test]
fn a_greedy_host_is_kept_within_the_limits() {
    let mut ops = Vec::new();
    for k in 0..300 {
        let x = k as f32;
        let main = (x * 0.037) % 1.2;
        let floor = (-0.2f32).max(-0.25 * main);
        let grow = k % 3 == 0;
        let t = Targets {
            tendons_m: heapless::Vec::from_slice(&[floor, floor * 0.5]).unwrap(),
            main_reel_m: main,
            locking_reels_m: heapless::Vec::from_slice(&[main * 0.5, main]).unwrap(),
            main_pressure_pa: if grow { 60_000.0 } else { 34_500.0 },
            locking_pressure_pa: 34_500.0,
            grow,
        };
        ops.push(Op::Send(Seq::Next, HostMsg::SetTargets(t)));
        ops.push(Op::Send(Seq::Next, HostMsg::Jog(Jog { actuator: Actuator::Tendon(0), delta: -0.003 })));
        ops.push(Op::Send(Seq::Next, HostMsg::Jog(Jog { actuator: Actuator::MainPressure, delta: 1.0 })));
        ops.push(Op::Steps(1200, true));
    }
    run(ops).unwrap();
}
