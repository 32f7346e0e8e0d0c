//! The embedded-hal motor adapter and the `Rig` bundle, on mock pins: the
//! core drives a robot built from parts exactly as it drives the plant.

use core::convert::Infallible;
use embedded_hal::digital::{self, OutputPin};
use embedded_hal::pwm::{self, SetDutyCycle};
use std::cell::Cell;
use std::rc::Rc;
use vine_firmware::{
    BoardConfig, Encoder, Firmware, HBridge, Hardware, HwError, Motor, PressureHw, PressureRegulator, PressureSensor,
    ReelHw, ReelId, Rig,
};
use vine_protocol::{DeviceState, Frame, HostMsg, Limits, PROTOCOL_VERSION, SCHEMA_HASH};

#[derive(Default)]
struct Pwm {
    duty: u16,
}
impl pwm::ErrorType for Pwm {
    type Error = Infallible;
}
impl SetDutyCycle for Pwm {
    fn max_duty_cycle(&self) -> u16 {
        1000
    }
    fn set_duty_cycle(&mut self, duty: u16) -> Result<(), Infallible> {
        self.duty = duty;
        Ok(())
    }
}

#[derive(Default)]
struct Pin {
    high: bool,
    broken: bool,
}
#[derive(Debug)]
struct PinError;
impl digital::Error for PinError {
    fn kind(&self) -> digital::ErrorKind {
        digital::ErrorKind::Other
    }
}
impl digital::ErrorType for Pin {
    type Error = PinError;
}
impl OutputPin for Pin {
    fn set_low(&mut self) -> Result<(), PinError> {
        if self.broken {
            return Err(PinError);
        }
        self.high = false;
        Ok(())
    }
    fn set_high(&mut self) -> Result<(), PinError> {
        if self.broken {
            return Err(PinError);
        }
        self.high = true;
        Ok(())
    }
}

#[test]
fn hbridge_sets_duty_direction_and_enable() {
    let mut m = HBridge::new(Pwm::default(), Pin::default(), Pin::default());
    m.drive(0.25).unwrap();
    assert_eq!((m.pwm.duty, m.dir.high, m.enable.high), (250, true, true));
    m.drive(-0.5).unwrap();
    assert_eq!((m.pwm.duty, m.dir.high, m.enable.high), (500, false, true));
    m.drive(7.0).unwrap();
    assert_eq!(m.pwm.duty, 1000, "clamped to full duty");
    m.drive(f32::NAN).unwrap();
    assert_eq!(m.pwm.duty, 0, "NaN drives nothing");
    m.drive(0.9).unwrap();
    m.disable().unwrap();
    assert_eq!((m.pwm.duty, m.enable.high), (0, false));
}

#[test]
fn hbridge_reports_pin_errors() {
    let mut m = HBridge::new(Pwm::default(), Pin { broken: true, ..Pin::default() }, Pin::default());
    assert_eq!(m.drive(0.5), Err(HwError::Device));
    let mut m = HBridge::new(Pwm { duty: 300 }, Pin::default(), Pin { broken: true, ..Pin::default() });
    assert_eq!(m.disable(), Err(HwError::Device));
    assert_eq!(m.pwm.duty, 0, "the duty is cut even when the enable pin fails");
}

/// An encoder reading a shared counter, a sensor reading a shared value.
struct Counter(Rc<Cell<i32>>);
impl Encoder for Counter {
    fn count(&mut self) -> Result<i32, HwError> {
        Ok(self.0.get())
    }
}
struct Gauge(Rc<Cell<f32>>);
impl PressureSensor for Gauge {
    fn read_pa(&mut self) -> Result<f32, HwError> {
        Ok(self.0.get())
    }
}
struct Valve(Rc<Cell<f32>>);
impl PressureRegulator for Valve {
    fn set_pa(&mut self, pa: f32) -> Result<(), HwError> {
        self.0.set(pa);
        Ok(())
    }
    fn vent(&mut self) -> Result<(), HwError> {
        self.0.set(-1.0);
        Ok(())
    }
}

type Bridge = HBridge<Pwm, Pin, Pin>;

fn reel(count: &Rc<Cell<i32>>) -> ReelHw<Bridge, Counter> {
    ReelHw { motor: HBridge::new(Pwm::default(), Pin::default(), Pin::default()), encoder: Counter(count.clone()) }
}

#[test]
fn rig_bundles_parts_and_the_core_drives_it() {
    let counts: Vec<Rc<Cell<i32>>> = (0..3).map(|_| Rc::new(Cell::new(0))).collect();
    let (p, v) = (Rc::new(Cell::new(0.0f32)), Rc::new(Cell::new(0.0f32)));
    let mut rig: Rig<Bridge, Counter, Gauge, Valve, 1, 1> = Rig {
        tendons: [reel(&counts[0])],
        main: reel(&counts[1]),
        locking: [reel(&counts[2])],
        main_pressure: PressureHw { sensor: Gauge(p.clone()), regulator: Valve(v.clone()) },
        locking_pressure: PressureHw { sensor: Gauge(p.clone()), regulator: Valve(Rc::new(Cell::new(0.0))) },
    };
    assert_eq!(rig.read_encoder(ReelId::Tendon(1)), Err(HwError::NoSuchDevice));
    assert_eq!(rig.read_encoder(ReelId::Locking(3)), Err(HwError::NoSuchDevice));

    let hard = Limits {
        tendons: 1,
        locking_bodies: 1,
        min_side_ratio: 0.5,
        tendon_min_m: -0.1,
        main_reel_max_m: 1.0,
        locking_reel_max_m: 1.0,
        tendon_rate_max_m_s: 0.01,
        main_rate_max_m_s: 0.05,
        locking_rate_max_m_s: 0.01,
        main_pressure_max_pa: 50_000.0,
        locking_pressure_max_pa: 30_000.0,
        growth_threshold_pa: 34_500.0,
    };
    let board = BoardConfig { homed_at_start: true, ..BoardConfig::new(1, 1) };
    let mut fw = Firmware::new(board, hard).unwrap();
    fw.handle(Frame { seq: 1, msg: HostMsg::Hello { version: PROTOCOL_VERSION, schema: SCHEMA_HASH, session: 1 } }, 0);
    fw.handle(Frame { seq: 2, msg: HostMsg::Configure(hard) }, 0);
    let t = vine_protocol::Targets {
        tendons_m: heapless::Vec::from_slice(&[0.0]).unwrap(),
        main_reel_m: 0.1,
        locking_reels_m: heapless::Vec::from_slice(&[0.0]).unwrap(),
        main_pressure_pa: 20_000.0,
        locking_pressure_pa: 0.0,
        grow: false,
    };
    fw.handle(Frame { seq: 3, msg: HostMsg::SetTargets(t) }, 0);
    fw.step(&mut rig, 0);
    fw.step(&mut rig, 1000);
    assert_eq!(fw.state(), DeviceState::Running);
    // The main reel's bridge is driven forward, the regulator set.
    assert!(rig.main.motor.pwm.duty > 0 && rig.main.motor.dir.high && rig.main.motor.enable.high);
    assert_eq!(v.get(), 20_000.0);
    fw.handle(Frame { seq: 4, msg: HostMsg::EStop }, 1500);
    fw.step(&mut rig, 2000);
    assert!(!rig.main.motor.enable.high && rig.main.motor.pwm.duty == 0);
    assert!(!rig.tendons[0].motor.enable.high && !rig.locking[0].motor.enable.high);
    assert_eq!(v.get(), -1.0, "vented");
}
