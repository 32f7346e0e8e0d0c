//! What a real rig needs of the core: on a fault every motor stops (a
//! motor wired backwards does not run away); a session ends with a goodbye
//! into a safe hold; reels without a position reference refuse motion but
//! small jogs, and are homed here, to a hard stop or to a switch; the
//! parameters are read, written, stored and loaded whole; pressures that do
//! not follow their set points latch a fault; duty 0 is a brake or a coast
//! as each reel's stop mode says; the loop's timing and the link's troubles
//! are counted; a frame that does not decode is refused by its number.

mod common;

use common::*;
use vine_firmware::safety::ALL_HOMED;
use vine_firmware::{BoardConfig, Firmware, ParamsLoaded, StopMode};
use vine_protocol::params::{DeviceParam, ParamKey, ReelParam};
use vine_protocol::{DeviceMsg, DeviceState, Home, HomeMode, HostMsg, Jog, NackReason, Toward, faults};

const MAIN: usize = NT as usize;

fn ready_with(board: BoardConfig) -> Rigged {
    let mut r = Rigged::with_board(board);
    r.session();
    r
}

fn main_to(r: &mut Rigged, main: f32) -> Vec<DeviceMsg> {
    r.send(HostMsg::SetTargets(targets([0.0, 0.0], main, [0.0, 0.0], 20_000.0, 0.0, false)))
}

// ----- item 1: a fault stops every motor ------------------------------

/// A main reel whose motor is wired backwards runs the other way from its
/// loop's duty: the error grows, `TRACKING` latches, and from then on no
/// motor is driven, so the reel stops instead of running away at full duty.
#[test]
fn a_backwards_motor_latches_and_every_motor_stops() {
    let mut r = ready_with(board());
    r.hw.motor_sign[MAIN] = -1.0;
    assert!(is_ack(&main_to(&mut r, 0.3)));
    let mut latched_at = None;
    for ms in 0..5000 {
        if ms % 50 == 49 {
            assert!(is_ack(&r.send(HostMsg::Heartbeat)));
        }
        r.step();
        if latched_at.is_none() && r.fw.state() == DeviceState::Fault {
            latched_at = Some((ms, r.hw.pos[MAIN]));
        }
    }
    let (ms, pos) = latched_at.expect("a fault latched");
    // Running the wrong way it leaves its travel (and its set point).
    assert!(r.fw.faults() & (faults::TRACKING | faults::TRAVEL) != 0, "{:#x}", r.fw.faults());
    assert_eq!(r.fw.faults() & faults::WATCHDOG, 0, "{:#x}", r.fw.faults());
    assert!(ms < 1000, "latched after {ms} ms");
    // Five seconds later the reel is where it was when the fault latched:
    // every motor has duty 0 (braked: this reel's stop mode).
    assert!(r.hw.duty.iter().all(|&d| d == 0.0), "{:?}", r.hw.duty);
    assert!((r.hw.pos[MAIN] - pos).abs() < 1e-6, "ran on from {pos} to {}", r.hw.pos[MAIN]);
    assert!(r.hw.pos[MAIN] > -0.05, "ran away to {}", r.hw.pos[MAIN]);
    assert!(r.hw.brakes[MAIN] > 0);
}

/// Before the change a fault kept the loops running; this is the same
/// check on any fault: the watchdog's.
#[test]
fn a_watchdog_fault_stops_the_motors_too() {
    let mut r = ready_with(board());
    assert!(is_ack(&main_to(&mut r, 0.3)));
    r.live(200);
    r.steps(150); // the host goes quiet
    assert_eq!(r.fw.state(), DeviceState::Fault);
    assert!(r.fw.faults() & faults::WATCHDOG != 0);
    let here = r.hw.pos;
    r.steps(1000);
    assert!(r.hw.duty.iter().all(|&d| d == 0.0));
    assert_eq!(r.hw.pos, here, "a reel moved in the fault");
}

// ----- item 8: duty 0 is a brake or a coast ----------------------------

#[test]
fn idle_reels_brake_or_coast_as_their_stop_mode_says() {
    let mut b = board();
    b.main_reel.stop = StopMode::Coast;
    let mut r = ready_with(b);
    // The body's pressure pulls the main reel out when it coasts.
    r.hw.backdrive = [0.0; vine_protocol::MAX_REELS];
    r.hw.backdrive[MAIN] = 0.01;
    r.hw.backdrive[0] = 0.01; // tendon A: braked, it holds
    r.steps(1000);
    assert!(r.hw.disables[MAIN] > 0, "the coasting reel is disabled");
    assert!(r.hw.pos[MAIN] > 0.009, "a coasting reel is back-driven: {}", r.hw.pos[MAIN]);
    assert_eq!(r.hw.pos[0], 0.0, "a braked reel holds");
    assert!(r.hw.brakes[0] > 0);
    // The set points follow the reel, so nothing jumps when it is driven.
    assert!((r.fw.setpoints()[MAIN] - r.hw.pos[MAIN]).abs() < 1e-4);
}

// ----- item 2: a session ends with a goodbye --------------------------

#[test]
fn goodbye_disarms_the_watchdog_into_a_safe_hold() {
    let mut r = ready_with(board());
    assert!(is_ack(&r.send(HostMsg::SetTargets(targets([0.0, 0.0], 0.2, [0.1, 0.1], 20_000.0, 15_000.0, false)))));
    r.live(3000);
    assert!(is_ack(&r.send(HostMsg::Goodbye)));
    assert!(!r.fw.in_session() && !r.fw.watchdog_armed());
    assert_eq!(r.fw.state(), DeviceState::Idle);
    r.steps(2000);
    assert_eq!(r.fw.faults(), 0, "a goodbye is not a dead host");
    // Held: motors stopped, main below the threshold, locking kept.
    assert!(r.hw.duty.iter().all(|&d| d == 0.0));
    let [main, locking] = r.fw.pressure_commands();
    assert!(matches!(main, vine_firmware::PressureCommand::SetPa(p) if p < hard_limits().growth_threshold_pa));
    assert_eq!(locking, vine_firmware::PressureCommand::SetPa(15_000.0));
    // Nothing moves without a new session.
    assert_eq!(nack(&main_to(&mut r, 0.3)), Some(NackReason::NotConfigured));
    r.session();
    assert!(is_ack(&main_to(&mut r, 0.3)));
}

#[test]
fn a_goodbye_keeps_a_latched_fault() {
    let mut r = ready_with(board());
    assert!(is_ack(&main_to(&mut r, 0.2)));
    r.steps(150);
    assert_eq!(r.fw.state(), DeviceState::Fault);
    // A later host says goodbye: the fault is still there for the next one.
    let a = r.send(hello());
    assert!(matches!(a.as_slice(), [DeviceMsg::HelloAck(_), DeviceMsg::Ack { .. }]), "{a:?}");
    assert!(is_ack(&r.send(HostMsg::Goodbye)));
    assert_eq!(r.fw.state(), DeviceState::Fault);
    assert!(r.fw.faults() & faults::WATCHDOG != 0);
}

// ----- item 4: homing -------------------------------------------------

#[test]
fn unhomed_reels_refuse_targets_and_large_jogs() {
    let mut r = ready_with(unhomed_board());
    assert_eq!(r.fw.homed(), 0);
    assert_eq!(nack(&main_to(&mut r, 0.1)), Some(NackReason::Unhomed));
    // Small jogs move it (20 mm at most), even below its unknown zero.
    let jog = |d| HostMsg::Jog(Jog { actuator: vine_protocol::Actuator::Main, delta: d });
    assert!(is_ack(&r.send(jog(-0.015))));
    assert_eq!(nack(&r.send(jog(0.021))), Some(NackReason::Unhomed));
    r.live(3000);
    assert!((r.hw.pos[MAIN] + 0.015).abs() < 2e-3, "{}", r.hw.pos[MAIN]);
    assert_eq!(r.fw.faults(), 0, "no travel fault for a reel without a reference");
}

#[test]
fn home_here_takes_the_reference_where_the_reel_is() {
    let mut r = ready_with(unhomed_board());
    r.hw.pos[MAIN] = 0.123; // wherever the reel was at power-up
    r.steps(5);
    for i in 0..5u8 {
        let h = Home { reel: i, mode: HomeMode::Here { position_m: 0.0 } };
        assert!(is_ack(&r.send(HostMsg::Home(h))));
    }
    assert_eq!(r.fw.homed(), 0b1_1111);
    r.steps(5);
    assert!(r.fw.measured()[MAIN].abs() < 1e-5, "{}", r.fw.measured()[MAIN]);
    assert!(is_ack(&main_to(&mut r, 0.1)));
    r.live(5000);
    assert!((r.hw.pos[MAIN] - 0.223).abs() < 2e-3, "0.1 from the reference: {}", r.hw.pos[MAIN]);
}

#[test]
fn seek_finds_a_hard_stop_or_a_switch() {
    let mut r = ready_with(unhomed_board());
    r.hw.pos[MAIN] = 0.05;
    r.hw.stop_below[MAIN] = Some(0.03);
    r.steps(5);
    let seek = Home { reel: MAIN as u8, mode: HomeMode::Seek { toward: Toward::Negative, position_m: 0.0 } };
    assert!(is_ack(&r.send(HostMsg::Home(seek))));
    assert_eq!(r.fw.state(), DeviceState::Homing);
    assert_eq!(nack(&main_to(&mut r, 0.1)), Some(NackReason::Busy));
    r.live(10_000);
    assert_eq!(r.fw.state(), DeviceState::Idle, "faults {:#x}", r.fw.faults());
    assert!(r.fw.homed() & (1 << MAIN) != 0);
    assert!(r.fw.measured()[MAIN].abs() < 1e-3, "the stop is 0: {}", r.fw.measured()[MAIN]);
    assert!((r.hw.pos[MAIN] - 0.03).abs() < 1e-4);
    // A switch on tendon A, closed at -0.01.
    r.hw.switch_below[0] = Some(-0.01);
    let seek = Home { reel: 0, mode: HomeMode::Seek { toward: Toward::Negative, position_m: -0.01 } };
    assert!(is_ack(&r.send(HostMsg::Home(seek))));
    r.live(10_000);
    assert!(r.fw.homed() & 1 != 0, "state {:?}", r.fw.state());
    assert!((r.fw.measured()[0] + 0.01).abs() < 1e-3);
}

#[test]
fn a_seek_that_finds_nothing_latches_homing() {
    let mut b = unhomed_board();
    b.homing_travel_m = 0.05;
    let mut r = ready_with(b);
    let seek = Home { reel: MAIN as u8, mode: HomeMode::Seek { toward: Toward::Positive, position_m: 0.0 } };
    assert!(is_ack(&r.send(HostMsg::Home(seek))));
    r.live(20_000);
    assert!(r.fw.faults() & faults::HOMING != 0, "{:?} {:#x}", r.fw.state(), r.fw.faults());
    assert_eq!(r.fw.state(), DeviceState::Fault);
    assert!(r.hw.pos[MAIN] < 0.06, "went on to {}", r.hw.pos[MAIN]);
    assert_eq!(r.fw.homed() & (1 << MAIN), 0);
}

#[test]
fn stop_ends_a_seek_unhomed() {
    let mut r = ready_with(unhomed_board());
    let seek = Home { reel: MAIN as u8, mode: HomeMode::Seek { toward: Toward::Positive, position_m: 0.0 } };
    assert!(is_ack(&r.send(HostMsg::Home(seek))));
    r.live(100);
    assert!(is_ack(&r.send(HostMsg::Stop)));
    r.steps(2);
    assert_eq!(r.fw.state(), DeviceState::Idle);
    assert_eq!(r.fw.homed(), 0);
}

// ----- item 5: parameters ---------------------------------------------

fn key(p: DeviceParam) -> ParamKey {
    ParamKey::Device(p)
}

#[test]
fn parameters_read_write_and_refuse_what_they_must() {
    let mut r = ready_with(board());
    let kp = ParamKey::Reel { reel: MAIN as u8, param: ReelParam::Kp };
    let get = |r: &mut Rigged, k: ParamKey| match r.send(HostMsg::GetParam { id: k.id() }).as_slice() {
        [DeviceMsg::Param { id, value }, DeviceMsg::Ack { .. }] if *id == k.id() => Some(*value),
        _ => None,
    };
    assert_eq!(get(&mut r, kp), Some(200.0));
    assert!(is_ack(&r.send(HostMsg::SetParam { id: kp.id(), value: 150.0 })));
    assert_eq!(get(&mut r, kp), Some(150.0));
    // Out of range, an unknown id, a reel the board lacks, a loosened hard
    // limit: BadParam.
    assert_eq!(nack(&r.send(HostMsg::SetParam { id: kp.id(), value: -1.0 })), Some(NackReason::BadParam));
    assert_eq!(nack(&r.send(HostMsg::SetParam { id: 0x00ff, value: 1.0 })), Some(NackReason::BadParam));
    let absent = ParamKey::Reel { reel: 7, param: ReelParam::Kp };
    assert_eq!(nack(&r.send(HostMsg::GetParam { id: absent.id() })), Some(NackReason::BadParam));
    let cap = key(DeviceParam::MainPressureMax);
    let over = hard_limits().main_pressure_max_pa + 1.0;
    assert_eq!(nack(&r.send(HostMsg::SetParam { id: cap.id(), value: over })), Some(NackReason::BadParam));
    // A tighter ceiling: the limits in force follow, and the next session's.
    assert!(is_ack(&r.send(HostMsg::SetParam { id: cap.id(), value: 30_000.0 })));
    assert_eq!(r.fw.limits().main_pressure_max_pa, 30_000.0);
    r.session();
    assert_eq!(r.fw.limits().main_pressure_max_pa, 30_000.0, "Configure cannot loosen the ceiling");
    // Busy while anything moves.
    assert!(is_ack(&main_to(&mut r, 0.2)));
    assert_eq!(nack(&r.send(HostMsg::SetParam { id: kp.id(), value: 120.0 })), Some(NackReason::Busy));
}

#[test]
fn changing_a_calibration_takes_the_reference_away() {
    let mut r = ready_with(board());
    assert_eq!(r.fw.homed(), 0b1_1111);
    let counts = ParamKey::Reel { reel: MAIN as u8, param: ReelParam::CountsPerM };
    assert!(is_ack(&r.send(HostMsg::SetParam { id: counts.id(), value: 50_000.0 })));
    assert_eq!(r.fw.homed(), 0b1_1111 & !(1 << MAIN));
    assert_eq!(nack(&main_to(&mut r, 0.1)), Some(NackReason::Unhomed));
}

#[test]
fn parameters_are_stored_verified_and_loaded_whole() {
    let mut r = ready_with(board());
    r.hw.storage = Some(Vec::new());
    let kp = ParamKey::Reel { reel: 0, param: ReelParam::Kp };
    let coast = ParamKey::Reel { reel: MAIN as u8, param: ReelParam::StopMode };
    assert!(is_ack(&r.send(HostMsg::SetParam { id: kp.id(), value: 99.0 })));
    assert!(is_ack(&r.send(HostMsg::SetParam { id: coast.id(), value: 0.0 })));
    // The save is answered by the next step, which writes and reads back.
    assert_eq!(r.send(HostMsg::SaveParams), []);
    let out = r.step();
    assert!(out.iter().any(|m| matches!(m, DeviceMsg::Ack { .. })), "{out:?}");
    let stored = r.hw.storage.clone().unwrap();
    // A new core on the same hardware loads them.
    let mut fresh = Firmware::new(board(), hard_limits()).unwrap();
    assert_eq!(fresh.param(kp), Some(200.0));
    assert!(matches!(fresh.load_params(&mut r.hw), ParamsLoaded::Loaded(_)));
    assert_eq!(fresh.param(kp), Some(99.0));
    assert_eq!(fresh.param(coast), Some(0.0));
    // A damaged copy is refused whole: the defaults stay.
    let mut bad = stored.clone();
    bad[10] ^= 1;
    r.hw.storage = Some(bad);
    let mut fresh = Firmware::new(board(), hard_limits()).unwrap();
    assert_eq!(fresh.load_params(&mut r.hw), ParamsLoaded::Refused);
    assert_eq!(fresh.param(kp), Some(200.0));
    // A storage that fails to write answers Storage.
    r.hw.storage_fails = true;
    assert_eq!(r.send(HostMsg::SaveParams), []);
    let out = r.step();
    assert!(out.iter().any(|m| matches!(m, DeviceMsg::Nack { reason: NackReason::Storage, .. })), "{out:?}");
    // No storage at all: nothing to load.
    r.hw.storage = None;
    let mut fresh = Firmware::new(board(), hard_limits()).unwrap();
    assert_eq!(fresh.load_params(&mut r.hw), ParamsLoaded::Nothing);
}

// ----- item 7: pressure tracking --------------------------------------

#[test]
fn a_stuck_regulator_latches_pressure_tracking_and_vents_the_main() {
    let mut r = ready_with(board());
    assert!(is_ack(&main_to(&mut r, 0.05)));
    r.live(500);
    // The regulator sticks at 45 kPa, over the growth threshold.
    r.hw.pressure_follows = false;
    r.hw.pressure[0] = 45_000.0;
    r.live(1900);
    assert_eq!(r.fw.faults() & faults::PRESSURE_TRACKING, 0, "not before the tracking time");
    r.live(200);
    assert!(r.fw.faults() & faults::PRESSURE_TRACKING != 0, "{:#x}", r.fw.faults());
    assert_eq!(r.fw.pressure_commands()[0], vine_firmware::PressureCommand::Vent);
}

#[test]
fn a_leak_latches_pressure_tracking() {
    let mut r = ready_with(board());
    assert!(is_ack(&r.send(HostMsg::SetTargets(targets([0.0, 0.0], 0.2, [0.1, 0.1], 20_000.0, 25_000.0, false)))));
    r.live(500);
    r.hw.pressure_follows = false;
    r.hw.pressure[1] = 12_000.0; // it cannot hold its set point
    r.live(2500);
    assert!(r.fw.faults() & faults::PRESSURE_TRACKING != 0);
    // A leak is not vented: what is locked keeps what pressure it has.
    assert_eq!(r.fw.pressure_commands()[1], vine_firmware::PressureCommand::SetPa(25_000.0));
}

// ----- items 9 and 10: counters and undecodable frames ----------------

#[test]
fn timing_and_link_troubles_are_counted_in_telemetry() {
    let mut r = ready_with(board());
    r.fw.note_step_time(300);
    r.fw.note_step_time(500);
    r.fw.note_bad_frame();
    r.fw.note_dropped_frame();
    r.clock.us += 5_000; // a late step
    let t = r
        .steps(20)
        .into_iter()
        .find_map(|m| if let DeviceMsg::Telemetry(t) = m { Some(t) } else { None })
        .expect("telemetry");
    assert_eq!(t.stats.step_max_us, 500);
    assert_eq!(t.stats.step_mean_us, 400);
    assert_eq!(t.stats.late_steps, 1);
    assert_eq!((t.stats.bad_frames, t.stats.dropped_frames), (1, 1));
    assert_eq!(t.homed, 0b1_1111);
}

#[test]
fn a_frame_that_does_not_decode_is_refused_by_its_number() {
    let mut r = ready_with(board());
    let out = r.fw.undecodable(Some(77));
    assert!(matches!(out.as_slice(), [f] if f.msg == DeviceMsg::Nack { seq: 77, reason: NackReason::Malformed }));
    assert!(r.fw.undecodable(None).is_empty());
    assert_eq!(r.fw.stats().bad_frames, 2);
    // Nothing applied: number 77 is still free.
    assert!(is_ack(&r.send_seq(77, HostMsg::Heartbeat)));
}

#[test]
fn all_homed_is_every_bit() {
    assert_eq!(ALL_HOMED, u16::MAX);
}

// ----- review findings ------------------------------------------------

/// A Hello resent before its answer arrived (a slow link) used to start the
/// session over, dropping the configuration the host had sent since.
#[test]
fn a_copy_of_the_sessions_hello_is_answered_without_starting_over() {
    let mut r = Rigged::new();
    let hello = vine_protocol::HostMsg::Hello {
        version: vine_protocol::PROTOCOL_VERSION,
        schema: vine_protocol::SCHEMA_HASH,
        session: 4242,
    };
    let a = r.send_seq(1, hello.clone());
    assert!(matches!(a.as_slice(), [DeviceMsg::HelloAck(_), DeviceMsg::Ack { seq: 1 }]), "{a:?}");
    r.seq = 2;
    assert!(is_ack(&r.send(HostMsg::Configure(hard_limits()))));
    // The copy: answered again, the session (and its configuration) kept.
    let a = r.send_seq(1, hello);
    assert!(matches!(a.as_slice(), [DeviceMsg::HelloAck(_), DeviceMsg::Ack { seq: 1 }]), "{a:?}");
    assert!(r.fw.configured(), "the copy started the session over");
    assert!(is_ack(&main_to(&mut r, 0.1)));
    // A new host's Hello (another session number) starts a new session.
    let other = vine_protocol::HostMsg::Hello {
        version: vine_protocol::PROTOCOL_VERSION,
        schema: vine_protocol::SCHEMA_HASH,
        session: 7,
    };
    r.send_seq(1, other);
    assert!(!r.fw.configured());
}

/// A read whose answer was lost is answered again, not refused Duplicate.
#[test]
fn a_copy_of_a_parameter_read_is_answered_again() {
    let mut r = ready_with(board());
    let kp = ParamKey::Reel { reel: 0, param: ReelParam::Kp };
    let seq = r.seq;
    let first = r.send_seq(seq, HostMsg::GetParam { id: kp.id() });
    let again = r.send_seq(seq, HostMsg::GetParam { id: kp.id() });
    assert_eq!(first, again);
    assert!(matches!(again.as_slice(), [DeviceMsg::Param { value, .. }, DeviceMsg::Ack { .. }] if *value == 200.0));
}

/// Holding means the reel is at its target: the two 1 mm tolerances (set
/// point to target, reel to set point) stacked, so a lagging reel was
/// reported held up to 2 mm short (a 5 mm jog on the emulated board was
/// held at 3.69 mm).
#[test]
fn holding_means_the_reel_is_at_its_target() {
    use vine_firmware::control::held;
    let tol = 1e-3;
    assert!(!held(0.005, 0.0041, 0.0037, tol), "3.7 mm of a 5 mm jog is not held");
    assert!(held(0.005, 0.005, 0.0041, tol));
    assert!(!held(0.005, 0.0035, 0.005, tol), "a set point 1.5 mm short is not there yet");
}

/// A board that cannot coast refuses stop mode coast.
#[test]
fn a_board_that_cannot_coast_refuses_coasting() {
    let mut r = ready_with(BoardConfig { can_coast: false, ..board() });
    let mode = ParamKey::Reel { reel: MAIN as u8, param: ReelParam::StopMode };
    assert_eq!(nack(&r.send(HostMsg::SetParam { id: mode.id(), value: 0.0 })), Some(NackReason::BadParam));
    assert!(is_ack(&r.send(HostMsg::SetParam { id: mode.id(), value: 1.0 })));
}
