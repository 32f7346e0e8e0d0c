//! The core's behaviour: handshake, at-most-once, configuration, every
//! safety rule, the watchdog, the emergency stop, telemetry.

mod common;

use common::*;
use vine_firmware::{BoardConfig, ConfigError, Firmware, PressureCommand, Sign};
use vine_protocol::{
    Actuator, DeviceMsg, DeviceState, HostMsg, Jog, Limits, NackReason, PROTOCOL_VERSION, SCHEMA_HASH, faults,
};

const MAIN: usize = NT as usize;
const L0: usize = NT as usize + 1;

fn ready() -> Rigged {
    let mut r = Rigged::new();
    r.session();
    r
}

fn cmd_main(r: &Rigged) -> f32 {
    match r.fw.pressure_commands()[0] {
        PressureCommand::SetPa(p) => p,
        PressureCommand::Vent => 0.0,
    }
}

// ----- handshake ------------------------------------------------------

#[test]
fn hello_good_answers_hello_ack_and_ack() {
    let mut r = Rigged::new();
    let a = r.send_seq(7, hello());
    match a.as_slice() {
        [DeviceMsg::HelloAck(h), DeviceMsg::Ack { seq: 7 }] => {
            assert_eq!(h.version, PROTOCOL_VERSION);
            assert_eq!(h.schema, SCHEMA_HASH);
            assert_eq!(h.limits, hard_limits());
            assert!(h.firmware.starts_with(b"vine-fw"));
        }
        other => panic!("{other:?}"),
    }
    assert!(r.fw.in_session());
    assert_eq!(r.fw.last_applied(), 7);
    assert!(!r.fw.watchdog_armed(), "Hello alone does not arm the watchdog");
}

#[test]
fn hello_bad_version_is_refused_and_opens_no_session() {
    let mut r = Rigged::new();
    let a = r.send(HostMsg::Hello { version: PROTOCOL_VERSION + 1, schema: SCHEMA_HASH, session: 9 });
    assert_eq!(nack(&a), Some(NackReason::BadVersion));
    assert!(!r.fw.in_session());
    assert_eq!(nack(&r.send(HostMsg::Configure(hard_limits()))), Some(NackReason::NotConfigured));
    assert_eq!(nack(&r.send(HostMsg::Heartbeat)), Some(NackReason::NotConfigured));
}

#[test]
fn hello_bad_schema_is_refused_and_ends_a_session() {
    let mut r = ready();
    let a = r.send(HostMsg::Hello { version: PROTOCOL_VERSION, schema: SCHEMA_HASH ^ 1, session: 9 });
    assert_eq!(nack(&a), Some(NackReason::BadSchema));
    assert!(!r.fw.in_session());
    let t = targets([0.0, 0.0], 0.01, [0.0, 0.0], 0.0, 0.0, false);
    assert_eq!(nack(&r.send(HostMsg::SetTargets(t))), Some(NackReason::NotConfigured));
}

#[test]
fn device_frames_carry_increasing_seq() {
    let mut r = ready();
    r.steps(50);
    r.send(HostMsg::Heartbeat);
    let seqs: Vec<u32> = r.seen.iter().map(|f| f.seq).collect();
    assert!(seqs.len() > 5);
    assert!(seqs.windows(2).all(|w| w[1] == w[0] + 1), "{seqs:?}");
}

// ----- at-most-once ---------------------------------------------------

#[test]
fn repeated_frame_is_not_applied_twice() {
    let mut r = ready();
    let jog = HostMsg::Jog(Jog { actuator: Actuator::Main, delta: 0.01 });
    assert!(is_ack(&r.send_seq(10, jog.clone())));
    assert!((r.fw.goal().reels[MAIN] - 0.01).abs() < 1e-7);
    assert_eq!(nack(&r.send_seq(10, jog.clone())), Some(NackReason::Duplicate));
    assert_eq!(nack(&r.send_seq(9, jog.clone())), Some(NackReason::Duplicate));
    assert!((r.fw.goal().reels[MAIN] - 0.01).abs() < 1e-7, "applied once");
    assert!(is_ack(&r.send_seq(11, jog)));
    assert!((r.fw.goal().reels[MAIN] - 0.02).abs() < 1e-7);
    assert_eq!(r.fw.last_applied(), 11);
}

#[test]
fn refused_frame_does_not_use_up_its_number_and_hello_restarts_numbers() {
    let mut r = ready();
    let bad = targets([0.0, 0.0], 0.1, [0.0, 0.0], 99_000.0, 0.0, true);
    assert_eq!(nack(&r.send_seq(20, HostMsg::SetTargets(bad))), Some(NackReason::Unsafe));
    assert_eq!(r.fw.last_applied(), 2);
    assert!(is_ack(&r.send_seq(20, HostMsg::Heartbeat)));
    // A new session numbers from its Hello.
    assert!(r.send_seq(100, hello()).len() == 2);
    assert_eq!(nack(&r.send_seq(50, HostMsg::Heartbeat)), Some(NackReason::Duplicate));
    assert!(r.send_seq(1, hello()).len() == 2);
    assert!(is_ack(&r.send_seq(2, HostMsg::Heartbeat)));
}

#[test]
fn hello_stops_motion_and_drops_configuration() {
    let mut r = ready();
    assert!(is_ack(&r.send(HostMsg::SetTargets(targets([0.0, 0.0], 0.5, [0.0, 0.0], 40_000.0, 0.0, true)))));
    r.steps(100);
    assert_eq!(r.fw.state(), DeviceState::Running);
    r.send(hello());
    assert!(!r.fw.configured());
    r.steps(1);
    assert_eq!(r.fw.state(), DeviceState::Idle);
    assert!(cmd_main(&r) <= hard_limits().growth_threshold_pa);
    assert!(r.hw.duty.iter().all(|&d| d == 0.0));
    let jog = HostMsg::Jog(Jog { actuator: Actuator::Main, delta: 0.01 });
    assert_eq!(nack(&r.send(jog)), Some(NackReason::NotConfigured));
}

// ----- configuration --------------------------------------------------

#[test]
fn motion_before_configure_is_refused() {
    let mut r = Rigged::new();
    r.send(hello());
    let t = targets([0.0, 0.0], 0.01, [0.0, 0.0], 0.0, 0.0, false);
    assert_eq!(nack(&r.send(HostMsg::SetTargets(t))), Some(NackReason::NotConfigured));
    let j = HostMsg::Jog(Jog { actuator: Actuator::Tendon(0), delta: -0.001 });
    assert_eq!(nack(&r.send(j)), Some(NackReason::NotConfigured));
    assert!(is_ack(&r.send(HostMsg::Heartbeat)));
    assert!(is_ack(&r.send(HostMsg::Stop)));
}

#[test]
fn configure_keeps_the_tighter_of_host_and_hard_limits() {
    let hard = hard_limits();
    let loose = Limits {
        min_side_ratio: 0.1,
        tendon_min_m: -5.0,
        main_reel_max_m: 10.0,
        locking_reel_max_m: 10.0,
        tendon_rate_max_m_s: 5.0,
        main_rate_max_m_s: 5.0,
        locking_rate_max_m_s: 5.0,
        main_pressure_max_pa: 1e6,
        locking_pressure_max_pa: 1e6,
        growth_threshold_pa: 1e6,
        ..hard
    };
    let mut r = Rigged::new();
    r.send(hello());
    assert!(is_ack(&r.send(HostMsg::Configure(loose))));
    assert_eq!(*r.fw.limits(), hard, "a host can never loosen the hard limits");

    let tight = Limits {
        min_side_ratio: 0.7,
        tendon_min_m: -0.05,
        main_reel_max_m: 0.8,
        locking_reel_max_m: 0.6,
        tendon_rate_max_m_s: 0.01,
        main_rate_max_m_s: 0.02,
        locking_rate_max_m_s: 0.005,
        main_pressure_max_pa: 45_000.0,
        locking_pressure_max_pa: 30_000.0,
        growth_threshold_pa: 30_000.0,
        ..hard
    };
    assert!(is_ack(&r.send(HostMsg::Configure(tight))));
    assert_eq!(*r.fw.limits(), tight);
    // Later Configures tighten the hard limits again, not the last ones.
    assert!(is_ack(&r.send(HostMsg::Configure(loose))));
    assert_eq!(*r.fw.limits(), hard);
    // Tight limits are enforced.
    r.send(HostMsg::Configure(tight));
    let t = targets([0.0, 0.0], 0.9, [0.0, 0.0], 0.0, 0.0, false);
    assert_eq!(nack(&r.send(HostMsg::SetTargets(t))), Some(NackReason::Unsafe));
}

#[test]
fn configure_refuses_nonsense() {
    let mut r = Rigged::new();
    r.send(hello());
    let h = hard_limits();
    for bad in [
        Limits { min_side_ratio: f32::NAN, ..h },
        Limits { main_pressure_max_pa: f32::INFINITY, ..h },
        Limits { growth_threshold_pa: f32::NEG_INFINITY, ..h },
        Limits { min_side_ratio: 1.0, ..h },
        Limits { tendon_min_m: 0.1, ..h },
        Limits { tendon_rate_max_m_s: 0.0, ..h },
        Limits { main_pressure_max_pa: -1.0, ..h },
        Limits { tendons: 200, ..h },
    ] {
        assert_eq!(nack(&r.send(HostMsg::Configure(bad))), Some(NackReason::Malformed), "{bad:?}");
    }
    assert_eq!(nack(&r.send(HostMsg::Configure(Limits { tendons: 3, ..h }))), Some(NackReason::BadActuator));
    assert!(!r.fw.configured());
}

#[test]
fn configure_while_moving_may_not_make_the_motion_unsafe() {
    let mut r = ready();
    r.send(HostMsg::SetTargets(targets([0.0, 0.0], 0.5, [0.0, 0.0], 30_000.0, 0.0, false)));
    r.steps(10);
    let tighter = Limits { main_pressure_max_pa: 20_000.0, ..hard_limits() };
    assert_eq!(nack(&r.send(HostMsg::Configure(tighter))), Some(NackReason::Unsafe));
    assert_eq!(*r.fw.limits(), hard_limits());
}

#[test]
fn new_refuses_bad_boards_and_limits() {
    let h = hard_limits();
    assert_eq!(Firmware::new(BoardConfig::new(3, 2), h).err(), Some(ConfigError::Counts));
    assert_eq!(Firmware::new(BoardConfig::new(5, 2), Limits { tendons: 5, ..h }).err(), Some(ConfigError::Counts));
    let mut b = board();
    b.main_reel.counts_per_m = 0.0;
    assert_eq!(Firmware::new(b, h).err(), Some(ConfigError::Reel));
    let mut b = board();
    b.tendon_reels[1].gains.kp = f32::NAN;
    assert_eq!(Firmware::new(b, h).err(), Some(ConfigError::Reel));
    let mut b = board();
    b.main_sensor.max_pa = f32::NAN;
    assert_eq!(Firmware::new(b, h).err(), Some(ConfigError::Sensor));
    let mut b = board();
    b.watchdog_timeout_us = 0;
    assert_eq!(Firmware::new(b, h).err(), Some(ConfigError::Timing));
    assert_eq!(Firmware::new(board(), Limits { min_side_ratio: f32::NAN, ..h }).err(), Some(ConfigError::Limits));
}

// ----- targets refused whole ------------------------------------------

fn refused(t: vine_protocol::Targets, why: NackReason) {
    let mut r = ready();
    let ok = targets([-0.01, 0.0], 0.2, [0.05, 0.05], 20_000.0, 10_000.0, false);
    assert!(is_ack(&r.send(HostMsg::SetTargets(ok))));
    let before = *r.fw.goal();
    assert_eq!(nack(&r.send(HostMsg::SetTargets(t.clone()))), Some(why), "{t:?}");
    assert_eq!(*r.fw.goal(), before, "nothing of a refused frame is applied");
}

#[test]
fn pressure_above_cap_is_refused() {
    refused(targets([0.0, 0.0], 0.2, [0.0, 0.0], 60_001.0, 0.0, true), NackReason::Unsafe);
    refused(targets([0.0, 0.0], 0.2, [0.0, 0.0], 0.0, 34_501.0, false), NackReason::Unsafe);
    refused(targets([0.0, 0.0], 0.2, [0.0, 0.0], -1.0, 0.0, false), NackReason::Unsafe);
}

#[test]
fn main_pressure_above_threshold_needs_grow() {
    refused(targets([0.0, 0.0], 0.2, [0.0, 0.0], 34_501.0, 0.0, false), NackReason::Unsafe);
    let mut r = ready();
    assert!(is_ack(&r.send(HostMsg::SetTargets(targets([0.0, 0.0], 0.2, [0.0, 0.0], 41_000.0, 0.0, true)))));
    r.steps(2);
    assert_eq!(cmd_main(&r), 41_000.0);
    // A Jog of the pressure past the threshold without grow is refused.
    r.send(HostMsg::SetTargets(targets([0.0, 0.0], 0.2, [0.0, 0.0], 30_000.0, 0.0, false)));
    let j = HostMsg::Jog(Jog { actuator: Actuator::MainPressure, delta: 5_000.0 });
    assert_eq!(nack(&r.send(j)), Some(NackReason::Unsafe));
}

#[test]
fn tendon_past_side_arc_or_min_is_refused() {
    // L = 0.1 m: -(1 - 0.5) * 0.1 = -0.05 m is the limit.
    let mut r = ready();
    assert!(is_ack(&r.send(HostMsg::SetTargets(targets([-0.05, 0.0], 0.2, [0.0, 0.0], 0.0, 0.0, false)))));
    refused(targets([-0.051, 0.0], 0.2, [0.0, 0.0], 0.0, 0.0, false), NackReason::Unsafe);
    refused(targets([0.0, 0.001], 0.2, [0.0, 0.0], 0.0, 0.0, false), NackReason::Unsafe);
    // The tendon minimum (-0.2 m) binds at long lengths.
    refused(targets([-0.25, 0.0], 1.2, [0.0, 0.0], 0.0, 0.0, false), NackReason::Unsafe);
}

#[test]
fn reels_past_travel_are_refused() {
    refused(targets([0.0, 0.0], 1.21, [0.0, 0.0], 0.0, 0.0, false), NackReason::Unsafe);
    refused(targets([0.0, 0.0], -0.01, [0.0, 0.0], 0.0, 0.0, false), NackReason::Unsafe);
    refused(targets([0.0, 0.0], 0.2, [-0.01, 0.0], 0.0, 0.0, false), NackReason::Unsafe);
    // A locking body never passes the tip.
    refused(targets([0.0, 0.0], 0.2, [0.0, 0.21], 0.0, 0.0, false), NackReason::Unsafe);
}

#[test]
fn non_finite_and_wrong_lengths_are_malformed() {
    for bad in [f32::NAN, f32::INFINITY, f32::NEG_INFINITY] {
        refused(targets([bad, 0.0], 0.2, [0.0, 0.0], 0.0, 0.0, false), NackReason::Malformed);
        refused(targets([0.0, 0.0], bad, [0.0, 0.0], 0.0, 0.0, false), NackReason::Malformed);
        refused(targets([0.0, 0.0], 0.2, [0.0, bad], 0.0, 0.0, false), NackReason::Malformed);
        refused(targets([0.0, 0.0], 0.2, [0.0, 0.0], bad, 0.0, true), NackReason::Malformed);
        refused(targets([0.0, 0.0], 0.2, [0.0, 0.0], 0.0, bad, false), NackReason::Malformed);
    }
    let mut t = targets([0.0, 0.0], 0.2, [0.0, 0.0], 0.0, 0.0, false);
    t.tendons_m.pop();
    refused(t.clone(), NackReason::Malformed);
    t.tendons_m.extend_from_slice(&[0.0, 0.0, 0.0]).unwrap();
    refused(t, NackReason::Malformed);
    let mut t = targets([0.0, 0.0], 0.2, [0.0, 0.0], 0.0, 0.0, false);
    t.locking_reels_m.clear();
    refused(t, NackReason::Malformed);
}

#[test]
fn jog_is_checked_like_targets() {
    let mut r = ready();
    let jog = |a, d| HostMsg::Jog(Jog { actuator: a, delta: d });
    assert_eq!(nack(&r.send(jog(Actuator::Tendon(2), -0.001))), Some(NackReason::BadActuator));
    assert_eq!(nack(&r.send(jog(Actuator::Locking(7), 0.001))), Some(NackReason::BadActuator));
    assert_eq!(nack(&r.send(jog(Actuator::Main, f32::NAN))), Some(NackReason::Malformed));
    assert_eq!(nack(&r.send(jog(Actuator::Tendon(0), -0.001))), Some(NackReason::Unsafe), "no length yet");
    assert!(is_ack(&r.send(jog(Actuator::Main, 0.1))));
    assert!(is_ack(&r.send(jog(Actuator::Tendon(0), -0.025))));
    assert_eq!(nack(&r.send(jog(Actuator::Tendon(0), -0.001))), Some(NackReason::Unsafe));
    assert_eq!(nack(&r.send(jog(Actuator::Main, f32::MAX))), Some(NackReason::Unsafe));
    assert_eq!(nack(&r.send(jog(Actuator::LockingPressure, 1e9))), Some(NackReason::Unsafe));
}

// ----- trajectories ----------------------------------------------------

#[test]
fn set_points_are_rate_limited_and_reach_holding() {
    let mut r = ready();
    let h = hard_limits();
    r.send(HostMsg::SetTargets(targets([0.0, 0.0], 0.1, [0.0, 0.0], 20_000.0, 0.0, false)));
    let mut prev = r.fw.setpoints().to_vec();
    let mut max_rate: f32 = 0.0;
    for k in 0..3000 {
        if k % 50 == 0 {
            r.send(HostMsg::Heartbeat);
        }
        r.step();
        let sp = r.fw.setpoints();
        max_rate = max_rate.max((sp[MAIN] - prev[MAIN]).abs() / 1e-3);
        prev = sp.to_vec();
    }
    assert!(max_rate <= h.main_rate_max_m_s * 1.0001, "{max_rate}");
    assert!(max_rate >= h.main_rate_max_m_s * 0.99, "moves at its limit: {max_rate}");
    assert_eq!(r.fw.state(), DeviceState::Holding);
    assert!((r.hw.pos[MAIN] - 0.1).abs() < 1e-3);
}

#[test]
fn tendon_follows_the_length_while_growing() {
    let mut r = ready();
    // Grow from 0 to L = 0.1 m at the tightest curvature: legal at the
    // target, not at the start; the tendon waits for the length.
    assert!(is_ack(&r.send(HostMsg::SetTargets(targets([-0.05, 0.0], 0.2, [0.0, 0.0], 41_000.0, 0.0, true)))));
    let l = hard_limits();
    for k in 0..6000 {
        if k % 50 == 0 {
            r.send(HostMsg::Heartbeat);
        }
        r.step();
        let sp = r.fw.setpoints();
        let floor = -(1.0 - l.min_side_ratio) * sp[MAIN] / 2.0;
        assert!(sp[0] >= floor - 1e-6, "tendon {} past {floor}", sp[0]);
        let measured_floor = -(1.0 - l.min_side_ratio) * r.hw.pos[MAIN].max(0.0) / 2.0;
        assert!(sp[0] >= measured_floor - 1e-6);
    }
    assert!((r.fw.setpoints()[0] + 0.05).abs() < 1e-5, "{}", r.fw.setpoints()[0]);
    assert_eq!(r.fw.state(), DeviceState::Holding);
}

#[test]
fn main_reel_waits_for_tendons_and_locks_when_retracting() {
    let mut r = ready();
    r.send(HostMsg::SetTargets(targets([-0.05, 0.0], 0.2, [0.1, 0.0], 0.0, 10_000.0, false)));
    r.live(12_000);
    assert_eq!(r.fw.state(), DeviceState::Holding);
    // Retract everything at once: the main reel must not pass below what
    // the tendon and the locking reel still need.
    r.send(HostMsg::SetTargets(targets([0.0, 0.0], 0.0, [0.0, 0.0], 0.0, 10_000.0, false)));
    let l = hard_limits();
    for k in 0..12_000 {
        if k % 50 == 0 {
            r.send(HostMsg::Heartbeat);
        }
        r.step();
        let sp = r.fw.setpoints();
        assert!(sp[0] >= -(1.0 - l.min_side_ratio) * sp[MAIN] / 2.0 - 1e-6);
        assert!(sp[L0] <= sp[MAIN] + 1e-6);
    }
    assert!(r.fw.setpoints().iter().all(|x| x.abs() < 1e-4), "{:?}", r.fw.setpoints());
}

#[test]
fn calibration_signs_and_counts_are_applied() {
    // The main reel's encoder counts down as it pays out and its motor
    // runs backwards: the board says so, and the reel still goes where
    // it is told.
    let mut b = board();
    b.main_reel.encoder_sign = Sign::Negative;
    b.main_reel.motor_sign = Sign::Negative;
    b.main_reel.counts_per_m = 50_000.0;
    let mut r = Rigged::new();
    r.fw = Firmware::new(b, hard_limits()).unwrap();
    r.hw.encoder_sign[MAIN] = -1.0;
    r.hw.motor_sign[MAIN] = -1.0;
    r.hw.counts_per_m = 50_000.0;
    r.session();
    r.send(HostMsg::SetTargets(targets([0.0, 0.0], 0.05, [0.0, 0.0], 0.0, 0.0, false)));
    r.live(3000);
    assert!((r.hw.pos[MAIN] - 0.05).abs() < 1e-3, "{}", r.hw.pos[MAIN]);
    assert!((r.fw.measured()[MAIN] - 0.05).abs() < 1e-3);
    assert_eq!(r.fw.state(), DeviceState::Holding);
    assert_eq!(r.fw.faults(), 0);
}

// ----- measured faults ------------------------------------------------

#[test]
fn measured_overpressure_latches_and_vents_that_channel() {
    let mut r = ready();
    r.send(HostMsg::SetTargets(targets([0.0, 0.0], 0.1, [0.0, 0.0], 30_000.0, 20_000.0, false)));
    r.steps(10);
    r.hw.reading[0] = Some(Ok(63_000.0));
    let out = r.steps(1);
    assert!(out.iter().any(|m| matches!(m, DeviceMsg::Fault { flags } if flags & faults::OVERPRESSURE != 0)));
    assert_eq!(r.fw.state(), DeviceState::Fault);
    assert_eq!(r.hw.reg[0], Reg::Vent);
    assert_eq!(r.hw.reg[1], Reg::Set(20_000.0), "the locking pressure is kept");
    r.hw.reading[0] = None;
    r.steps(50);
    assert_eq!(r.hw.reg[0], Reg::Vent, "latched");
    assert!(is_ack(&r.send(HostMsg::Heartbeat)));
    assert!(is_ack(&r.send(HostMsg::ClearFault)));
    r.steps(2);
    assert_eq!(r.fw.state(), DeviceState::Idle);
    assert!(matches!(r.hw.reg[0], Reg::Set(_)));
}

#[test]
fn locking_overpressure_vents_locking_only() {
    let mut r = ready();
    r.send(HostMsg::SetTargets(targets([0.0, 0.0], 0.1, [0.0, 0.0], 30_000.0, 20_000.0, false)));
    r.steps(10);
    r.hw.reading[1] = Some(Ok(40_000.0));
    r.steps(1);
    assert_eq!(r.fw.faults() & faults::OVERPRESSURE, faults::OVERPRESSURE);
    assert_eq!(r.hw.reg[1], Reg::Vent);
    assert!(matches!(r.hw.reg[0], Reg::Set(p) if p < hard_limits().growth_threshold_pa));
}

#[test]
fn nan_or_out_of_range_reading_latches_sensor_and_is_not_reported() {
    for bad in [Ok(f32::NAN), Ok(f32::INFINITY), Ok(-50_000.0), Ok(900_000.0), Err(vine_firmware::HwError::Device)] {
        let mut r = ready();
        r.send(HostMsg::SetTargets(targets([0.0, 0.0], 0.1, [0.0, 0.0], 20_000.0, 0.0, false)));
        r.steps(20);
        r.hw.reading[1] = Some(bad);
        let out = r.steps(30);
        assert_eq!(r.fw.faults() & faults::SENSOR, faults::SENSOR, "{bad:?}");
        assert_eq!(r.fw.state(), DeviceState::Fault);
        for m in &out {
            if let DeviceMsg::Telemetry(t) = m {
                assert!(t.main_pressure_pa.is_finite() && t.locking_pressure_pa.is_finite());
                assert!((-5_000.0..=500_000.0).contains(&t.locking_pressure_pa));
            }
        }
    }
}

#[test]
fn encoder_failure_latches_sensor_and_stops_that_motor() {
    let mut r = ready();
    r.send(HostMsg::SetTargets(targets([0.0, 0.0], 0.1, [0.0, 0.0], 0.0, 0.0, false)));
    r.steps(100);
    r.hw.encoder_fail[MAIN] = true;
    r.steps(1);
    assert_eq!(r.fw.faults() & faults::SENSOR, faults::SENSOR);
    assert_eq!(r.hw.duty[MAIN], 0.0);
}

#[test]
fn measured_travel_and_side_arc_latch() {
    let mut r = ready();
    r.hw.pos[L0] = -0.01;
    r.steps(1);
    assert_eq!(r.fw.faults() & faults::TRAVEL, faults::TRAVEL);

    let mut r = ready();
    r.hw.pos[0] = -0.01; // a tendon shortened with no length everted
    r.steps(1);
    assert_eq!(r.fw.faults() & faults::SIDE_ARC, faults::SIDE_ARC);
}

#[test]
fn a_reel_that_does_not_follow_latches_tracking() {
    let mut r = ready();
    r.send(HostMsg::SetTargets(targets([0.0, 0.0], 0.3, [0.0, 0.0], 0.0, 0.0, false)));
    r.hw.vmax = 0.0; // stalled
    r.live(1000);
    assert_eq!(r.fw.faults(), faults::TRACKING);
    assert_eq!(r.fw.state(), DeviceState::Fault);
}

// ----- watchdog -------------------------------------------------------

#[test]
fn watchdog_holds_within_100_ms_and_latches() {
    let mut r = ready();
    let l = hard_limits();
    assert!(is_ack(&r.send(HostMsg::SetTargets(targets([0.0, 0.0], 0.5, [0.0, 0.0], 41_000.0, 20_000.0, true)))));
    let last_frame = r.clock.us;
    // Keep moving for 99 ms: no fault.
    while r.clock.us < last_frame + 99_000 {
        assert!(r.step().iter().all(|m| !matches!(m, DeviceMsg::Fault { .. })));
        assert_eq!(r.fw.state(), DeviceState::Running);
    }
    assert_eq!(cmd_main(&r), 41_000.0);
    // By 100 ms after the last valid frame: Fault{WATCHDOG}.
    let mut fault_at = None;
    while r.clock.us <= last_frame + 100_000 {
        let now = r.clock.us;
        if r.step().iter().any(|m| matches!(m, DeviceMsg::Fault { flags } if flags & faults::WATCHDOG != 0)) {
            fault_at = Some(now);
        }
    }
    let at = fault_at.expect("watchdog fired");
    assert!(at - last_frame <= 100_000, "fired {} us after the last frame", at - last_frame);
    assert_eq!(r.fw.state(), DeviceState::Fault);
    // Reels held, main pressure below the threshold, locking kept.
    let held = r.fw.setpoints().to_vec();
    r.steps(500);
    assert_eq!(r.fw.setpoints(), held.as_slice());
    assert!(cmd_main(&r) < l.growth_threshold_pa);
    assert_eq!(r.hw.reg[1], Reg::Set(20_000.0));
    assert!((r.hw.pos[MAIN] - held[MAIN]).abs() < 2e-3, "the reel holds");
    // Latched: heartbeats do not clear it, motion is refused.
    assert!(is_ack(&r.send(HostMsg::Heartbeat)));
    r.steps(10);
    assert_eq!(r.fw.state(), DeviceState::Fault);
    let t = targets([0.0, 0.0], 0.5, [0.0, 0.0], 41_000.0, 20_000.0, true);
    assert_eq!(nack(&r.send(HostMsg::SetTargets(t))), Some(NackReason::Faulted));
    assert!(is_ack(&r.send(HostMsg::ClearFault)));
    r.steps(1);
    assert_eq!(r.fw.state(), DeviceState::Idle);
    assert_eq!(r.fw.faults(), 0);
}

#[test]
fn watchdog_is_fed_by_frames_and_not_armed_by_hello() {
    let mut r = Rigged::new();
    r.send(hello());
    r.steps(500);
    assert_eq!(r.fw.faults(), 0, "Hello alone does not arm it");
    r.send(HostMsg::Configure(hard_limits()));
    for _ in 0..20 {
        r.steps(90);
        assert!(is_ack(&r.send(HostMsg::Heartbeat)));
    }
    assert_eq!(r.fw.faults(), 0, "heartbeats every 90 ms keep it quiet");
    r.steps(101);
    assert_eq!(r.fw.faults(), faults::WATCHDOG);
}

#[test]
fn stale_frames_do_not_feed_the_watchdog() {
    let mut r = ready();
    for _ in 0..3 {
        r.steps(40);
        r.send_seq(1, HostMsg::Heartbeat); // duplicate
    }
    assert_eq!(r.fw.faults() & faults::WATCHDOG, faults::WATCHDOG);
}

/// Fresh frames that are refused feed it (a controller whose jogs are all
/// refused is alive), and so do the host's resends of its latest frame (its
/// answer was lost), up to the protocol's resends: a link that replays a
/// frame forever still trips it.
#[test]
fn fresh_refused_frames_and_a_hosts_resends_feed_the_watchdog_and_replays_do_not() {
    let mut r = ready();
    let out_of_travel = HostMsg::Jog(Jog { actuator: Actuator::Tendon(0), delta: 0.01 });
    for _ in 0..20 {
        r.steps(60);
        assert_eq!(nack(&r.send(out_of_travel.clone())), Some(NackReason::Unsafe));
    }
    assert_eq!(r.fw.faults(), 0, "refused fresh frames every 60 ms keep it quiet");
    let seq = r.seq - 1; // the last one sent
    for _ in 0..vine_protocol::MAX_RESENDS {
        r.steps(40);
        assert!(nack(&r.send_seq(seq, out_of_travel.clone())).is_some());
    }
    assert_eq!(r.fw.faults(), 0, "a host's resends (40 ms apart) keep it quiet");
    for _ in 0..3 {
        r.steps(40);
        assert!(nack(&r.send_seq(seq, out_of_travel.clone())).is_some());
    }
    r.steps(1);
    assert_eq!(r.fw.faults() & faults::WATCHDOG, faults::WATCHDOG, "a replayed frame fed it");
}

// ----- e-stop ---------------------------------------------------------

#[test]
fn estop_disables_motors_vents_and_latches() {
    let mut r = ready();
    r.send(HostMsg::SetTargets(targets([0.0, 0.0], 0.5, [0.0, 0.0], 41_000.0, 20_000.0, true)));
    r.steps(100);
    assert!(is_ack(&r.send(HostMsg::EStop)));
    r.steps(1);
    assert_eq!(r.fw.state(), DeviceState::EStopped);
    assert!(r.hw.enabled.iter().all(|e| !e));
    assert!(r.hw.duty.iter().all(|&d| d == 0.0));
    assert_eq!(r.hw.reg, [Reg::Vent, Reg::Vent]);
    let t = targets([0.0, 0.0], 0.1, [0.0, 0.0], 0.0, 0.0, false);
    assert_eq!(nack(&r.send(HostMsg::SetTargets(t))), Some(NackReason::EStopped));
    assert_eq!(nack(&r.send(HostMsg::Stop)), Some(NackReason::EStopped));
    r.steps(300); // the watchdog may fire; the state stays EStopped
    assert_eq!(r.fw.state(), DeviceState::EStopped);
    assert_eq!(r.hw.reg, [Reg::Vent, Reg::Vent]);
    assert!(is_ack(&r.send(HostMsg::ClearFault)));
    r.steps(1);
    assert_eq!(r.fw.state(), DeviceState::Idle);
    assert_eq!(r.hw.reg, [Reg::Set(0.0), Reg::Set(0.0)]);
}

#[test]
fn estop_is_taken_without_a_session() {
    let mut r = Rigged::new();
    assert!(is_ack(&r.send(HostMsg::EStop)));
    r.steps(1);
    assert_eq!(r.fw.state(), DeviceState::EStopped);
    assert!(r.hw.disables.iter().take(5).all(|&n| n > 0));
}

#[test]
fn estop_overrides_a_fault() {
    let mut r = ready();
    r.hw.reading[0] = Some(Ok(f32::NAN));
    r.steps(1);
    assert_eq!(r.fw.state(), DeviceState::Fault);
    assert!(is_ack(&r.send(HostMsg::EStop)));
    r.steps(1);
    assert_eq!(r.fw.state(), DeviceState::EStopped);
}

// ----- state machine and telemetry -------------------------------------

#[test]
fn stop_holds_where_it_is() {
    let mut r = ready();
    r.send(HostMsg::SetTargets(targets([0.0, 0.0], 0.5, [0.0, 0.0], 0.0, 0.0, false)));
    r.live(200);
    assert!(is_ack(&r.send(HostMsg::Stop)));
    let sp = r.fw.setpoints().to_vec();
    r.live(300);
    assert_eq!(r.fw.setpoints(), sp.as_slice());
    assert_eq!(r.fw.state(), DeviceState::Holding);
}

#[test]
fn idle_motors_are_off_and_follow_the_robot() {
    let mut r = ready();
    r.hw.pos[MAIN] = 0.3;
    r.steps(2);
    assert_eq!(r.fw.state(), DeviceState::Idle);
    assert!(r.hw.duty.iter().all(|&d| d == 0.0));
    assert!((r.fw.setpoints()[MAIN] - 0.3).abs() < 1e-5);
    // A jog starts from where the reel is.
    assert!(is_ack(&r.send(HostMsg::Jog(Jog { actuator: Actuator::Main, delta: 0.01 }))));
    assert!((r.fw.goal().reels[MAIN] - 0.31).abs() < 1e-5);
}

#[test]
fn telemetry_at_100_hz_from_1_khz_steps() {
    let mut r = ready();
    let before = r.seen.len();
    let out = r.steps(1000);
    let tel: Vec<_> = out.iter().filter_map(|m| if let DeviceMsg::Telemetry(t) = m { Some(t) } else { None }).collect();
    assert_eq!(tel.len(), 100);
    let times: Vec<u64> = tel.iter().map(|t| t.time_us).collect();
    assert!(times.windows(2).all(|w| w[1] - w[0] == 10_000), "{times:?}");
    let t = tel[0];
    assert_eq!(t.reels.len(), 5);
    assert_eq!(t.last_applied, 2);
    assert!(r.seen.len() > before);
}

#[test]
fn late_steps_do_not_jump_and_time_going_back_is_harmless() {
    let mut r = ready();
    r.send(HostMsg::SetTargets(targets([0.0, 0.0], 0.5, [0.0, 0.0], 0.0, 0.0, false)));
    r.steps(10);
    let before = r.fw.setpoints()[MAIN];
    r.clock.us += 1_000_000; // a second lost
    r.send(HostMsg::Heartbeat);
    r.step();
    let moved = r.fw.setpoints()[MAIN] - before;
    assert!(moved <= hard_limits().main_rate_max_m_s * 0.010 + 1e-6, "{moved}");
    r.clock.us -= 500_000;
    r.step();
    r.step();
    assert!(r.fw.setpoints()[MAIN].is_finite());
}
