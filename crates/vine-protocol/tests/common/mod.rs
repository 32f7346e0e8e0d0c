//! Message instances shared by the tests: one canonical instance of every
//! message (the golden bytes), every variant of every enum, and the largest
//! possible instance of every message.

#![allow(dead_code)] // each test file uses its own part of these

use heapless::Vec;
use vine_protocol::*;

pub fn limits() -> Limits {
    Limits {
        tendons: 2,
        locking_bodies: 2,
        min_side_ratio: 0.5,
        tendon_min_m: -0.05,
        main_reel_max_m: 0.6,
        locking_reel_max_m: 0.6,
        tendon_rate_max_m_s: 0.01,
        main_rate_max_m_s: 0.05,
        locking_rate_max_m_s: 0.01,
        main_pressure_max_pa: 41_000.0,
        locking_pressure_max_pa: 34_500.0,
        growth_threshold_pa: 20_000.0,
    }
}

pub fn vec<T: Copy, const N: usize>(items: &[T]) -> Vec<T, N> {
    Vec::from_slice(items).expect("fits")
}

/// One canonical instance of every host message, in variant order.
pub fn host_canonical() -> [Frame<HostMsg>; 13] {
    [
        Frame { seq: 1, msg: HostMsg::Hello { version: PROTOCOL_VERSION, schema: SCHEMA_HASH, session: 0x1234_5678 } },
        Frame { seq: 2, msg: HostMsg::Configure(limits()) },
        Frame {
            seq: 3,
            msg: HostMsg::SetTargets(Targets {
                tendons_m: vec(&[0.0, -0.02]),
                main_reel_m: 0.25,
                locking_reels_m: vec(&[0.1, 0.1]),
                main_pressure_pa: 28_000.0,
                locking_pressure_pa: 25_000.0,
                grow: true,
            }),
        },
        Frame { seq: 4, msg: HostMsg::Jog(Jog { actuator: Actuator::Tendon(1), delta: -0.005 }) },
        Frame { seq: 5, msg: HostMsg::Stop },
        Frame { seq: 6, msg: HostMsg::EStop },
        Frame { seq: 7, msg: HostMsg::ClearFault },
        Frame { seq: 8, msg: HostMsg::Heartbeat },
        Frame { seq: 9, msg: HostMsg::Goodbye },
        Frame {
            seq: 10,
            msg: HostMsg::Home(Home { reel: 2, mode: HomeMode::Seek { toward: Toward::Negative, position_m: 0.0 } }),
        },
        Frame { seq: 11, msg: HostMsg::GetParam { id: 0x0123 } },
        Frame { seq: 12, msg: HostMsg::SetParam { id: 0x0123, value: 150.0 } },
        Frame { seq: 13, msg: HostMsg::SaveParams },
    ]
}

pub fn telemetry(reels: usize) -> Telemetry {
    let all = [
        Reel { position_m: -0.01, rate_m_s: 0.0 },
        Reel { position_m: -0.02, rate_m_s: -0.001 },
        Reel { position_m: 0.25, rate_m_s: 0.002 },
        Reel { position_m: 0.1, rate_m_s: 0.0 },
        Reel { position_m: 0.1, rate_m_s: 0.0 },
        Reel { position_m: -0.03, rate_m_s: 0.0 },
        Reel { position_m: -0.04, rate_m_s: 0.0 },
        Reel { position_m: 0.2, rate_m_s: 0.0 },
        Reel { position_m: 0.3, rate_m_s: 0.0 },
    ];
    Telemetry {
        time_us: 1_234_567,
        reels: vec(&all[..reels]),
        main_pressure_pa: 27_950.0,
        locking_pressure_pa: 24_980.0,
        state: DeviceState::Running,
        faults: 0,
        last_applied: 3,
        homed: 0b1_1111,
        stats: Stats { step_max_us: 412, step_mean_us: 180, late_steps: 2, bad_frames: 1, dropped_frames: 0 },
    }
}

/// One canonical instance of every device message, in variant order.
pub fn device_canonical() -> [Frame<DeviceMsg>; 6] {
    [
        Frame {
            seq: 1,
            msg: DeviceMsg::HelloAck(HelloAck {
                version: PROTOCOL_VERSION,
                schema: SCHEMA_HASH,
                firmware: vec(b"vine-fw 0.1.0"),
                limits: limits(),
            }),
        },
        Frame { seq: 2, msg: DeviceMsg::Telemetry(telemetry(5)) },
        Frame { seq: 3, msg: DeviceMsg::Ack { seq: 3 } },
        Frame { seq: 4, msg: DeviceMsg::Nack { seq: 4, reason: NackReason::Unsafe } },
        Frame { seq: 5, msg: DeviceMsg::Fault { flags: faults::OVERPRESSURE | faults::TRACKING } },
        Frame { seq: 6, msg: DeviceMsg::Param { id: 0x0123, value: 150.0 } },
    ]
}

pub const ACTUATORS: [Actuator; 5] =
    [Actuator::Tendon(0), Actuator::Main, Actuator::Locking(3), Actuator::MainPressure, Actuator::LockingPressure];

pub const STATES: [DeviceState; 6] = [
    DeviceState::Idle,
    DeviceState::Running,
    DeviceState::Holding,
    DeviceState::Fault,
    DeviceState::EStopped,
    DeviceState::Homing,
];

pub const REASONS: [NackReason; 13] = [
    NackReason::Duplicate,
    NackReason::NotConfigured,
    NackReason::BadVersion,
    NackReason::BadSchema,
    NackReason::Unsafe,
    NackReason::Faulted,
    NackReason::EStopped,
    NackReason::BadActuator,
    NackReason::Malformed,
    NackReason::Unhomed,
    NackReason::BadParam,
    NackReason::Storage,
    NackReason::Busy,
];

/// The largest possible instance of every host message: every varint at
/// its widest, every list full.
pub fn host_max() -> std::vec::Vec<Frame<HostMsg>> {
    let seq = u32::MAX;
    let full = Targets {
        tendons_m: vec(&[f32::MAX; MAX_TENDONS]),
        main_reel_m: f32::MAX,
        locking_reels_m: vec(&[f32::MAX; MAX_LOCKING]),
        main_pressure_pa: f32::MAX,
        locking_pressure_pa: f32::MAX,
        grow: true,
    };
    let mut out = vec![
        Frame { seq, msg: HostMsg::Hello { version: u16::MAX, schema: u32::MAX, session: u32::MAX } },
        Frame { seq, msg: HostMsg::Configure(limits()) },
        Frame { seq, msg: HostMsg::SetTargets(full) },
        Frame { seq, msg: HostMsg::Stop },
        Frame { seq, msg: HostMsg::EStop },
        Frame { seq, msg: HostMsg::ClearFault },
        Frame { seq, msg: HostMsg::Heartbeat },
        Frame { seq, msg: HostMsg::Goodbye },
        Frame { seq, msg: HostMsg::GetParam { id: u16::MAX } },
        Frame { seq, msg: HostMsg::SetParam { id: u16::MAX, value: f32::MAX } },
        Frame { seq, msg: HostMsg::SaveParams },
    ];
    for toward in [Toward::Negative, Toward::Positive] {
        let mode = HomeMode::Seek { toward, position_m: f32::MAX };
        out.push(Frame { seq, msg: HostMsg::Home(Home { reel: u8::MAX, mode }) });
    }
    out.push(Frame { seq, msg: HostMsg::Home(Home { reel: u8::MAX, mode: HomeMode::Here { position_m: f32::MIN } }) });
    for actuator in [Actuator::Tendon(u8::MAX), Actuator::Locking(u8::MAX)].into_iter().chain(ACTUATORS) {
        out.push(Frame { seq, msg: HostMsg::Jog(Jog { actuator, delta: f32::MIN }) });
    }
    out
}

/// The largest possible instance of every device message.
pub fn device_max() -> std::vec::Vec<Frame<DeviceMsg>> {
    let seq = u32::MAX;
    let mut telemetry = telemetry(MAX_REELS);
    telemetry.time_us = u64::MAX;
    telemetry.faults = u16::MAX;
    telemetry.last_applied = u32::MAX;
    telemetry.state = DeviceState::Homing;
    telemetry.homed = u16::MAX;
    telemetry.stats = Stats {
        step_max_us: u32::MAX,
        step_mean_us: u32::MAX,
        late_steps: u32::MAX,
        bad_frames: u32::MAX,
        dropped_frames: u32::MAX,
    };
    let mut out = vec![
        Frame {
            seq,
            msg: DeviceMsg::HelloAck(HelloAck {
                version: u16::MAX,
                schema: u32::MAX,
                firmware: vec(&[0xFF; 24]),
                limits: limits(),
            }),
        },
        Frame { seq, msg: DeviceMsg::Telemetry(telemetry) },
        Frame { seq, msg: DeviceMsg::Ack { seq: u32::MAX } },
        Frame { seq, msg: DeviceMsg::Fault { flags: u16::MAX } },
        Frame { seq, msg: DeviceMsg::Param { id: u16::MAX, value: f32::MIN } },
    ];
    for reason in REASONS {
        out.push(Frame { seq, msg: DeviceMsg::Nack { seq: u32::MAX, reason } });
    }
    out
}

/// Every variant of every host enum (and empty and full lists).
pub fn host_all() -> std::vec::Vec<Frame<HostMsg>> {
    let mut out: std::vec::Vec<_> = host_canonical().into_iter().chain(host_max()).collect();
    for (i, actuator) in ACTUATORS.into_iter().enumerate() {
        out.push(Frame { seq: 100 + i as u32, msg: HostMsg::Jog(Jog { actuator, delta: 0.001 }) });
    }
    out.push(Frame {
        seq: 0,
        msg: HostMsg::SetTargets(Targets {
            tendons_m: Vec::new(),
            main_reel_m: 0.0,
            locking_reels_m: Vec::new(),
            main_pressure_pa: 0.0,
            locking_pressure_pa: 0.0,
            grow: false,
        }),
    });
    out
}

/// Every variant of every device enum (and empty and full lists).
pub fn device_all() -> std::vec::Vec<Frame<DeviceMsg>> {
    let mut out: std::vec::Vec<_> = device_canonical().into_iter().chain(device_max()).collect();
    for (i, state) in STATES.into_iter().enumerate() {
        let mut t = telemetry(i);
        t.state = state;
        out.push(Frame { seq: 200 + i as u32, msg: DeviceMsg::Telemetry(t) });
    }
    for (i, reason) in REASONS.into_iter().enumerate() {
        out.push(Frame { seq: 300 + i as u32, msg: DeviceMsg::Nack { seq: i as u32, reason } });
    }
    out.push(Frame {
        seq: 0,
        msg: DeviceMsg::HelloAck(HelloAck { version: 0, schema: 0, firmware: Vec::new(), limits: limits() }),
    });
    out
}

/// `frame` encoded, as an owned vector.
pub fn encoded<T: serde::Serialize>(frame: &Frame<T>) -> std::vec::Vec<u8> {
    let mut buf = [0u8; MAX_FRAME];
    encode(frame, &mut buf).expect("encodes").to_vec()
}

pub fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}
