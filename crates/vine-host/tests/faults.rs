//! Faults, in-process against the simulated device in lockstep: a lossy,
//! corrupting link; a host that goes silent; a device that restarts; a
//! lock that cannot hold; a host and a firmware of different schemas.

use std::io;
use std::sync::atomic::AtomicBool;
use std::time::Duration;

use vine_host::link::{Link, SimLink};
use vine_host::plan_file::PlanFile;
use vine_host::run::{Tolerance, limits_of, run_plan};
use vine_host::session::{HostError, Session};
use vine_model::{Pose, RobotParams, Scene};
use vine_protocol::frame::{FrameDecoder, MAX_FRAME, encode};
use vine_protocol::{
    Actuator, DeviceMsg, DeviceState, Frame, HelloAck, HostMsg, Jog, NackReason, PROTOCOL_VERSION, SCHEMA_HASH, faults,
};
use vine_sim::SimDevice;

fn robot() -> RobotParams {
    RobotParams::ucsb2021()
}

fn plan_for(scene: &str, x: f64, y: f64, phi_deg: f64, locks: u32) -> (PlanFile, Scene) {
    let scene = Scene::built_in(scene).unwrap();
    let req = vine_plan::PlanRequest {
        target: Pose::new(x, y, phi_deg.to_radians()),
        tol_position: 0.002,
        tol_heading: 2f64.to_radians(),
        max_locks: locks,
    };
    let p = vine_plan::plan(&robot(), &scene, &req, &vine_plan::PlanOptions::default()).unwrap();
    assert!(p.reachable);
    (PlanFile::parse(&serde_json::to_string(&p).unwrap(), "plan").unwrap(), scene)
}

/// A seeded xorshift in [0, 1).
fn rng(seed: u64) -> impl FnMut() -> f64 {
    let mut s = seed | 1;
    move || {
        s ^= s << 13;
        s ^= s >> 7;
        s ^= s << 17;
        (s >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// A link that flips bits of the host's bytes and drops whole chunks of the
/// device's.
struct Lossy<R: FnMut() -> f64 + Send> {
    inner: SimLink,
    rnd: R,
    flip: f64,
    drop: f64,
}

impl<R: FnMut() -> f64 + Send> Link for Lossy<R> {
    fn send(&mut self, bytes: &[u8]) -> io::Result<()> {
        let mut b = bytes.to_vec();
        for v in &mut b {
            if (self.rnd)() < self.flip {
                *v ^= 1 << (((self.rnd)() * 8.0) as u32 % 8);
            }
        }
        self.inner.send(&b)
    }

    fn recv(&mut self, buf: &mut [u8], timeout: Duration) -> io::Result<usize> {
        let n = self.inner.recv(buf, timeout)?;
        if n > 0 && (self.rnd)() < self.drop {
            return Ok(0);
        }
        Ok(n)
    }

    fn now(&self) -> Duration {
        self.inner.now()
    }
}

#[test]
fn a_lossy_link_recovers_and_no_command_runs_twice() {
    let r = robot();
    let link = Lossy { inner: SimLink::new(SimDevice::new(&r).unwrap()), rnd: rng(7), flip: 0.002, drop: 0.05 };
    let mut s = Session::new(link, None);
    s.hello().unwrap();
    s.configure(limits_of(&r)).unwrap();
    // Twenty jogs of +5 mm on the main reel: a jog applied twice would
    // leave the reel past 100 mm.
    for _ in 0..20 {
        s.command(HostMsg::Jog(Jog { actuator: Actuator::Main, delta: 0.005 })).unwrap();
    }
    s.poll(Duration::from_secs(5)).unwrap();
    let dev = s.link().inner.device();
    let main = dev.plant().reels()[2].position;
    assert!((main - 0.100).abs() < 1.5e-3, "main reel at {:.2} mm, not 100 mm", main * 1e3);
    assert!(dev.firmware().stats().bad_frames > 0, "the link corrupted nothing: the test tests nothing");
}

#[test]
fn a_plan_runs_through_a_lossy_link() {
    let (file, scene) = plan_for("free", 0.10, 0.35, 60.0, 1);
    let r = robot();
    let link = Lossy { inner: SimLink::new(SimDevice::new(&r).unwrap()), rnd: rng(11), flip: 0.001, drop: 0.03 };
    let mut s = Session::new(link, None);
    let stop = AtomicBool::new(false);
    // (Seed 11 corrupts a frame's delimiter, which once joined it to the
    // next frame and lost both: the watchdog latched.)
    let report = run_plan(&mut s, &file, &r, scene.base, &Tolerance::default(), &stop, &mut |_| {}).unwrap();
    let plant = s.link().inner.device().plant();
    let tip = scene.base.compose(vine_model::tip_pose(&plant.arcs()));
    assert!(tip.position().distance(report.planned_tip.position()) < 0.005, "{tip:?}");
}

#[test]
fn a_silent_host_leaves_the_robot_holding_within_100_ms() {
    let r = robot();
    let mut s = Session::new(SimLink::new(SimDevice::new(&r).unwrap()), None);
    s.hello().unwrap();
    s.configure(limits_of(&r)).unwrap();
    // Growing: main pressure above the threshold, reel paying out.
    let mut t = vine_protocol::Targets {
        tendons_m: heapless::Vec::from_slice(&[0.0, 0.0]).unwrap(),
        main_reel_m: 0.3,
        locking_reels_m: heapless::Vec::from_slice(&[0.0, 0.0]).unwrap(),
        main_pressure_pa: (r.grow_pressure) as f32,
        locking_pressure_pa: 10_000.0,
        grow: true,
    };
    s.command(HostMsg::SetTargets(t.clone())).unwrap();
    s.poll(Duration::from_secs(2)).unwrap();
    t.grow = false;
    let dev = s.link_mut().device_mut();
    assert_eq!(dev.firmware().state(), DeviceState::Running);
    // The host stops talking (killed). 100 ms later, plus one control step:
    let silent_from = dev.time_us();
    dev.advance(101_000);
    let fw = dev.firmware();
    assert_eq!(fw.state(), DeviceState::Fault, "{} us after the last frame", dev.time_us() - silent_from);
    assert!(fw.faults() & faults::WATCHDOG != 0);
    // The main pressure is brought below the growth threshold (its set
    // point at once, the pressure itself soon after), the locking pressure
    // kept, every reel holding.
    let plant = dev.plant();
    assert!(plant.main.set_point < r.growth_threshold, "{}", plant.main.set_point);
    assert!((plant.locking.set_point - 10_000.0).abs() < 1.0, "{}", plant.locking.set_point);
    let everted = plant.everted();
    dev.advance(2_000_000);
    assert!(dev.plant().main.value < r.growth_threshold);
    assert!(
        dev.plant().everted() - everted < 0.002,
        "grew {} mm after the watchdog",
        (dev.plant().everted() - everted) * 1e3
    );
    let main_reel = dev.plant().reels()[2].position;
    dev.advance(1_000_000);
    assert!((dev.plant().reels()[2].position - main_reel).abs() < 1e-4, "the main reel still moves");
    // Latched until the host clears it.
    assert_eq!(dev.firmware().state(), DeviceState::Fault);
}

/// A link whose device restarts after `at_us` of device time.
struct Restarting {
    inner: SimLink,
    at_us: u64,
    done: bool,
}

impl Link for Restarting {
    fn send(&mut self, bytes: &[u8]) -> io::Result<()> {
        self.inner.send(bytes)
    }
    fn recv(&mut self, buf: &mut [u8], timeout: Duration) -> io::Result<usize> {
        if !self.done && self.inner.device().time_us() >= self.at_us {
            self.done = true;
            self.inner.device_mut().reset(&robot()).unwrap();
        }
        self.inner.recv(buf, timeout)
    }
    fn now(&self) -> Duration {
        self.inner.now()
    }
}

#[test]
fn the_host_notices_a_device_restart_and_stops() {
    let (file, scene) = plan_for("free", 0.10, 0.35, 60.0, 1);
    let r = robot();
    let link = Restarting { inner: SimLink::new(SimDevice::new(&r).unwrap()), at_us: 5_000_000, done: false };
    let mut s = Session::new(link, None);
    let stop = AtomicBool::new(false);
    let e = run_plan(&mut s, &file, &r, scene.base, &Tolerance::default(), &stop, &mut |_| {}).unwrap_err();
    assert!(matches!(e, HostError::Reset { .. }), "{e}");
    assert!(e.to_string().contains("restarted"), "{e}");
}

#[test]
fn a_lock_that_cannot_hold_slips_and_the_host_says_so() {
    let (file, scene) = plan_for("overhead", 0.151, 0.272, 45.0, 1);
    let r = robot();
    let mut dev = SimDevice::new(&r).unwrap();
    // The locking regulator leaks: no locking pressure at all.
    dev.plant_mut().regulators.1 = 0.0;
    let mut s = Session::new(SimLink::new(dev), None);
    // With its default parameters the device itself latches the leak.
    let stop = AtomicBool::new(false);
    let e = run_plan(&mut s, &file, &r, scene.base, &Tolerance::default(), &stop, &mut |_| {}).unwrap_err();
    assert!(e.to_string().contains("a pressure not following its set point"), "{e}");
    // With the device's pressure tracking made as loose as it goes, the
    // host's own check at the measured pressures says the lock slips.
    let mut dev = SimDevice::new(&r).unwrap();
    dev.plant_mut().regulators.1 = 0.0;
    let mut s = Session::new(SimLink::new(dev), None);
    s.hello().unwrap();
    let err = vine_protocol::params::ParamKey::Device(vine_protocol::params::DeviceParam::PressureTrackingError);
    s.set_param(err.id(), 100e3).unwrap();
    let e = run_plan(&mut s, &file, &r, scene.base, &Tolerance::default(), &stop, &mut |_| {}).unwrap_err();
    let text = e.to_string();
    assert!(text.contains("slipping") || text.contains("locking pressure"), "{text}");
    // And the simulated lock does slip once it carries the load of the next
    // grow (the plant alone, at the grow pressure the plan would apply).
    let plant = s.link_mut().device_mut().plant_mut();
    assert!(plant.locked_length() > 0.05, "{}", plant.locked_length());
    let bend = plant.arcs()[0].bend;
    (plant.main.set_point, plant.main.value) = (r.grow_pressure, r.grow_pressure);
    let mut slipped = false;
    for _ in 0..1000 {
        plant.step(1e-3);
        slipped |= plant.slipping();
    }
    assert!(slipped, "the simulated lock held at no locking pressure");
    assert!(plant.arcs()[0].bend.abs() < 0.5 * bend.abs(), "{} from {bend}", plant.arcs()[0].bend);
}

/// A fake device that answers a Hello with another schema.
struct OtherSchema {
    out: Vec<u8>,
    t: Duration,
}

impl Link for OtherSchema {
    fn send(&mut self, bytes: &[u8]) -> io::Result<()> {
        let mut d = FrameDecoder::<MAX_FRAME>::default();
        for f in d.push::<HostMsg>(bytes).flatten() {
            if let HostMsg::Hello { .. } = f.msg {
                let ack = HelloAck {
                    version: PROTOCOL_VERSION,
                    schema: SCHEMA_HASH ^ 0x5a5a,
                    firmware: heapless::Vec::from_slice(b"other").unwrap(),
                    limits: vine_sim::hard_limits(&robot()),
                };
                let mut buf = [0u8; MAX_FRAME];
                let b = encode(&Frame { seq: 1, msg: DeviceMsg::HelloAck(ack) }, &mut buf).unwrap();
                self.out.extend_from_slice(b);
            }
        }
        Ok(())
    }
    fn recv(&mut self, buf: &mut [u8], timeout: Duration) -> io::Result<usize> {
        self.t += timeout;
        let n = self.out.len().min(buf.len());
        buf[..n].copy_from_slice(&self.out[..n]);
        self.out.drain(..n);
        Ok(n)
    }
    fn now(&self) -> Duration {
        self.t
    }
}

#[test]
fn a_host_and_a_firmware_of_different_schemas_refuse_each_other() {
    // The host refuses a device of another schema.
    let mut s = Session::new(OtherSchema { out: Vec::new(), t: Duration::ZERO }, None);
    let e = s.hello().unwrap_err();
    assert!(matches!(e, HostError::Mismatch { .. }), "{e}");
    assert!(e.to_string().contains("same vine"), "{e}");
    // The firmware refuses a host of another schema.
    let mut dev = SimDevice::new(&robot()).unwrap();
    let mut buf = [0u8; MAX_FRAME];
    let hello =
        Frame { seq: 1, msg: HostMsg::Hello { version: PROTOCOL_VERSION, schema: SCHEMA_HASH ^ 1, session: 5 } };
    dev.receive(encode(&hello, &mut buf).unwrap());
    let out = dev.take_output();
    let mut d = FrameDecoder::<MAX_FRAME>::default();
    let answers: Vec<DeviceMsg> = d.push::<DeviceMsg>(&out).flatten().map(|f| f.msg).collect();
    assert_eq!(answers, vec![DeviceMsg::Nack { seq: 1, reason: NackReason::BadSchema }]);
    assert!(!dev.firmware().in_session());
}

/// A flood of refused commands is a host that is alive: the watchdog is fed
/// by every frame the device reads in a session, applied or refused, so a
/// controller whose jogs are all refused (a reel at its travel) never
/// latches a watchdog fault however long it streams them.
#[test]
fn a_flood_of_refused_commands_keeps_the_link_alive() {
    let robot = robot();
    let mut link = SimLink::new(SimDevice::new(&robot).unwrap());
    // Each answer comes back 3 ms after its command: 300 refused jogs take
    // about a second of device time with no applied frame.
    link.latency_us = 3_000;
    let mut s = Session::new(link, None);
    s.hello().unwrap();
    s.configure(limits_of(&robot)).unwrap();
    let start = s.now();
    let mut refused = 0;
    while s.now() < start + Duration::from_millis(1000) {
        // A tendon lengthened past 0: outside its travel, refused.
        match s.command(HostMsg::Jog(Jog { actuator: Actuator::Tendon(0), delta: 0.01 })) {
            Err(HostError::Refused { reason: NackReason::Unsafe, .. }) => refused += 1,
            other => panic!("after {refused} refusals: {other:?}"),
        }
    }
    assert!(refused > 100, "{refused}");
    s.poll(Duration::from_millis(20)).unwrap();
    assert_eq!(
        s.faults() & faults::WATCHDOG,
        0,
        "the watchdog latched: {}",
        vine_host::session::fault_text(s.faults())
    );
    assert!(s.check_healthy().is_ok());
}

/// A host that opens a serial port sends a lone delimiter first, so that
/// whatever a host that died mid-frame left on the line ends there and the
/// first frame decodes.
#[cfg(unix)]
#[test]
fn a_serial_link_opens_with_a_lone_delimiter() {
    let mut pty = vine_sim::pty::Pty::open().unwrap();
    let link = vine_host::link::SerialLink::open(pty.path(), 115_200).unwrap();
    let mut buf = [0u8; 16];
    let start = std::time::Instant::now();
    let mut n = 0;
    while n == 0 && start.elapsed() < Duration::from_secs(5) {
        n = pty.read_from_host(&mut buf).unwrap();
    }
    assert_eq!(&buf[..n], &[0x00], "the port was opened with {:?}", &buf[..n]);
    drop(link);
}
