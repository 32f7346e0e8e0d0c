//! `vine run`, `vine sim-device`, `vine status`, `vine jog`, `vine estop`:
//! thin fronts over `vine_host` and `vine_sim`.

use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use anyhow::{Context, Result, bail};
use vine_host::link::{DeviceSpec, Link, SerialLink, SimLink};
use vine_host::log::Recorder;
use vine_host::plan_file::PlanFile;
use vine_host::run::{Control, EstopSource, Progress, Tolerance, run_plan_with};
use vine_host::session::Session;
use vine_model::RobotParams;
use vine_model::error::{Clean, Quoted};
use vine_model::units::{Dimension, parse_quantity};
use vine_protocol::{Actuator, HostMsg, Jog, Layout};
use vine_sim::SimDevice;

use crate::args::{DeviceArgs, EstopArgs, JogArgs, RunArgs, SimDeviceArgs};

/// Set by Ctrl-C: motion stops before vine exits.
pub(crate) static STOP: AtomicBool = AtomicBool::new(false);

extern "C" fn on_interrupt(_: libc::c_int) {
    if STOP.swap(true, Ordering::Relaxed) {
        // A second signal while the first is being handled: whatever vine
        // is waiting for, it ends now (the device's watchdog stops the
        // robot within 100 ms of the last frame).
        const MSG: &[u8] = b"\nvine: second interrupt; exiting now (the device's watchdog stops the robot)\n";
        // SAFETY: write(2) and _exit(2) are async-signal-safe; MSG is a
        // valid buffer of its length.
        unsafe {
            libc::write(2, MSG.as_ptr().cast(), MSG.len());
            libc::_exit(130);
        }
    }
}

/// Make Ctrl-C (SIGINT) and SIGTERM set [`STOP`] instead of killing vine:
/// the first one stops the robot and ends the session cleanly; a second one
/// ends the process at once, so a signal always ends vine.
pub(crate) fn catch_interrupts() {
    // SAFETY: the handler only uses an atomic and async-signal-safe calls;
    // `signal` with a valid function pointer has no other precondition.
    unsafe {
        libc::signal(libc::SIGINT, on_interrupt as *const () as libc::sighandler_t);
        libc::signal(libc::SIGTERM, on_interrupt as *const () as libc::sighandler_t);
    }
}

/// The link to the device of `device` (`sim` or `serial:PATH[@BAUD]`).
fn open_link(device: &str, robot: &RobotParams) -> Result<Box<dyn Link>> {
    let spec: DeviceSpec = device.parse().map_err(anyhow::Error::msg)?;
    Ok(match spec {
        DeviceSpec::Sim => Box::new(SimLink::new(SimDevice::new(robot)?)),
        DeviceSpec::Serial { path, baud } => Box::new(SerialLink::open(&path, baud)?),
    })
}

/// `runs/<UTC date and time>.mcap`, or `...-2.mcap`, `-3`, ... when a run
/// of the same second has taken it (or its `.partial`): a name the user did
/// not choose never collides with an earlier log.
pub(crate) fn default_log_path() -> PathBuf {
    let (y, m, d, hh, mm, ss) = super::utc_now();
    let stem = format!("runs/{y:04}{m:02}{d:02}-{hh:02}{mm:02}{ss:02}Z");
    let taken = |p: &PathBuf| {
        p.symlink_metadata().is_ok() || PathBuf::from(format!("{}.partial", p.display())).symlink_metadata().is_ok()
    };
    (1..)
        .map(|n| PathBuf::from(if n == 1 { format!("{stem}.mcap") } else { format!("{stem}-{n}.mcap") }))
        .find(|p| !taken(p))
        .unwrap_or_else(|| PathBuf::from(format!("{stem}.mcap")))
}

pub fn run(a: RunArgs) -> Result<()> {
    catch_interrupts();
    let (robot, _) = super::load_robot(&a.device.robot)?;
    crate::output::note_input(&a.plan);
    let plan = PlanFile::read(&a.plan)?;
    if plan.robot != robot.name && !a.other_robot {
        bail!(
            "plan {}: made for robot {}, and this run's robot (--robot) is {}; give the robot it was made for, \
             or --other-robot to run it within this robot's limits",
            Clean(&plan.origin),
            Quoted(&plan.robot),
            Quoted(&robot.name)
        );
    }
    // Checked whole against this robot's limits before anything opens; the
    // run checks it again against the device's limits before it moves.
    plan.check(&vine_host::run::limits_of(&robot))?;
    let base = match &a.scene {
        Some(scene) => super::load_scene(scene)?.0.base,
        None => match super::load_scene(&plan.scene) {
            Ok((scene, _)) => scene.base,
            Err(_) => {
                super::warn(&format!(
                    "the plan's scene {} is not a built-in scene: its base is taken at the origin (give --scene FILE \
                     for a scene file)",
                    Quoted(&plan.scene)
                ));
                vine_model::Pose::BASE
            }
        },
    };
    let log_path = a.log.clone().unwrap_or_else(default_log_path);
    crate::output::check_output(&log_path)?;
    let recorder = Recorder::create_with(&log_path, a.force)?;
    let link = open_link(&a.device.device, &robot)?;
    // A serial port is held exclusively: `vine estop` reaches this run
    // through its control socket instead.
    let socket = control_socket(&a.device.device)?;
    let mut session = Session::new(link, Some(recorder));
    let quiet = a.quiet;
    let mut progress = |p: &Progress| {
        if quiet {
            return;
        }
        match p {
            Progress::Step { index, of, note } => eprintln!("step {}/{}: {note}", index + 1, of),
            Progress::Reached { tip_error_m, heading_error_rad, seconds, .. } => eprintln!(
                "  reached in {seconds:.1} s; the body the telemetry implies ends {:.2} mm and {:.2} deg from the plan's tip",
                tip_error_m * 1e3,
                heading_error_rad.to_degrees()
            ),
            Progress::Paused { .. } | Progress::Resumed { .. } => {}
        }
    };
    let tol = Tolerance { from_here: a.from_here, ..Tolerance::default() };
    let ctl = Control { stop: &STOP, pause: None, estop: socket.as_ref().map(|s| s as &dyn EstopSource) };
    let result = run_plan_with(&mut session, &plan, &robot, base, &tol, &ctl, &mut progress);
    // However the run ended (Ctrl-C included), the session ends with a
    // goodbye, so the device holds safely and the next host finds it
    // unlatched; a device that stopped answering is said so.
    let bye = session.goodbye();
    let at = session.log_time();
    if let Some(r) = session.recorder() {
        let verdict = match &result {
            Ok(_) => "run finished".to_string(),
            Err(e) => format!("run stopped: {e}"),
        };
        r.event(at, &verdict)?;
    }
    session.finish()?;
    if let (Ok(_), Err(e)) = (&result, bye) {
        bail!("the run finished, but the device did not take the session's end ({e}): its watchdog will latch");
    }
    let report = result?;
    println!(
        "ran {} steps in {:.1} s ({} telemetry frames); final tip x = {:.1} mm, y = {:.1} mm, phi = {:.1} deg \
         (planned {:.1} mm, {:.1} mm, {:.1} deg); log: {}",
        report.steps,
        report.seconds,
        report.telemetry_frames,
        report.final_tip.x * 1e3,
        report.final_tip.y * 1e3,
        report.final_tip.phi.to_degrees(),
        report.planned_tip.x * 1e3,
        report.planned_tip.y * 1e3,
        report.planned_tip.phi.to_degrees(),
        log_path.display()
    );
    Ok(())
}

pub fn sim_device(a: SimDeviceArgs) -> Result<()> {
    if !a.pty {
        bail!("sim-device: --pty is the only transport");
    }
    if !(a.speed.is_finite() && (0.01..=2.0).contains(&a.speed)) {
        bail!("--speed {}: allowed 0.01 to 2 (device time per wall time)", a.speed);
    }
    catch_interrupts();
    let (robot, _) = super::load_robot(&a.robot)?;
    let storage = match &a.params {
        Some(p) => {
            crate::output::check_output(p)?;
            vine_sim::Storage::File(p.clone())
        }
        None => vine_sim::Storage::Memory,
    };
    let options = vine_sim::SimOptions { storage, unhomed: a.unhomed };
    let mut device = SimDevice::with_options(&robot, vine_sim::PlantConfig::of(&robot), options)?;
    if device.loaded == vine_sim::ParamsLoaded::Refused {
        super::warn("the parameters file is damaged or of another version: the device starts on its defaults");
    }
    let mut pty = vine_sim::pty::Pty::open().context("opening a pseudo-terminal")?;
    // The path alone on stdout, so a script can read it.
    println!("{}", pty.path());
    use std::io::Write;
    std::io::stdout().flush()?;
    eprintln!(
        "vine sim-device: the simulated {} on {} at {}x real time; run `vine run PLAN.json --device serial:{}`; Ctrl-C stops",
        robot.name,
        pty.path(),
        a.speed,
        pty.path()
    );
    vine_sim::pty::serve(&mut pty, &mut device, a.speed, &STOP)?;
    let tip = vine_model::tip_pose(&device.plant().arcs());
    eprintln!(
        "vine sim-device: stopped after {:.1} s of device time; the simulated body's tip (robot frame): \
         x = {:.2} mm, y = {:.2} mm, phi = {:.2} deg",
        device.time_us() as f64 * 1e-6,
        tip.x * 1e3,
        tip.y * 1e3,
        tip.phi.to_degrees()
    );
    Ok(())
}

fn session_for(d: &DeviceArgs) -> Result<(Session<Box<dyn Link>>, RobotParams)> {
    let (robot, _) = super::load_robot(&d.robot)?;
    let link = open_link(&d.device, &robot)?;
    Ok((Session::new(link, None), robot))
}

/// The control socket of a serial device (none for the in-process
/// simulator, which no other process can reach).
fn control_socket(device: &str) -> Result<Option<vine_host::control::ControlSocket>> {
    match device.parse::<DeviceSpec>().map_err(anyhow::Error::msg)? {
        DeviceSpec::Sim => Ok(None),
        DeviceSpec::Serial { path, .. } => Ok(Some(vine_host::control::ControlSocket::bind(&path)?)),
    }
}

/// Open a session to `d`'s device, shake hands, run `f`, and end the
/// session with a goodbye whatever `f` returned (so the device holds safely
/// and is not left latched for the next host). A failed goodbye after a
/// success is an error: the device's watchdog will latch.
pub(crate) fn with_session<T>(
    d: &DeviceArgs,
    f: impl FnOnce(&mut Session<Box<dyn Link>>, &RobotParams, &vine_protocol::HelloAck) -> Result<T>,
) -> Result<T> {
    catch_interrupts();
    let (mut s, robot) = session_for(d)?;
    let hello = s.hello()?;
    let result = f(&mut s, &robot, &hello);
    let bye = s.goodbye();
    match (result, bye) {
        (Ok(v), Ok(())) => Ok(v),
        (Ok(_), Err(e)) => {
            Err(anyhow::anyhow!("the device did not take the session's end ({e}): its watchdog will latch"))
        }
        (Err(e), _) => Err(e),
    }
}

/// The reels' names and positions (mm) of a telemetry frame, with the
/// unhomed ones marked.
pub(crate) fn reels_text(t: &vine_protocol::Telemetry, layout: Layout) -> String {
    t.reels
        .iter()
        .enumerate()
        .map(|(i, r)| {
            let name = layout.name(i).unwrap_or("reel");
            let mark = if t.homed & (1 << i) == 0 { " (unhomed)" } else { "" };
            format!("{name} {:.2}{mark}", r.position_m * 1e3)
        })
        .collect::<Vec<_>>()
        .join(", ")
}

pub fn status(d: DeviceArgs) -> Result<()> {
    with_session(&d, |s, _, hello| {
        s.poll(Duration::from_millis(50))?;
        let l = hello.limits;
        let layout = Layout { tendons: l.tendons, locking: l.locking_bodies };
        println!("firmware: {}", String::from_utf8_lossy(&hello.firmware));
        println!(
            "limits in force: {} tendons, {} locking bodies; main pressure <= {:.1} kPa, locking <= {:.1} kPa, growth threshold {:.1} kPa; \
             main reel 0..{:.0} mm at <= {:.1} mm/s, tendons >= {:.1} mm at <= {:.1} mm/s, side arcs >= {} x length",
            l.tendons,
            l.locking_bodies,
            l.main_pressure_max_pa / 1e3,
            l.locking_pressure_max_pa / 1e3,
            l.growth_threshold_pa / 1e3,
            l.main_reel_max_m * 1e3,
            l.main_rate_max_m_s * 1e3,
            l.tendon_min_m * 1e3,
            l.tendon_rate_max_m_s * 1e3,
            l.min_side_ratio
        );
        match s.telemetry() {
            Some(t) => {
                let all = (1u16 << t.reels.len()) - 1;
                let homed = if t.homed & all == all {
                    "every reel homed".to_string()
                } else {
                    "NOT HOMED: positions of the unhomed reels count from where they were at power-up; \
                     home them with `vine home`"
                        .to_string()
                };
                println!(
                    "state: {:?}; faults: {}; {homed}",
                    t.state,
                    if t.faults == 0 { "none".into() } else { vine_host::session::fault_text(t.faults) },
                );
                println!(
                    "reels (mm): {}; main pressure {:.1} kPa, locking {:.1} kPa",
                    reels_text(t, layout),
                    t.main_pressure_pa / 1e3,
                    t.locking_pressure_pa / 1e3
                );
                let st = t.stats;
                println!(
                    "control step: {} us longest, {} us mean (last telemetry period); {} late steps; \
                     {} bad and {} dropped frames since the device started",
                    st.step_max_us, st.step_mean_us, st.late_steps, st.bad_frames, st.dropped_frames
                );
            }
            None => println!("state: no telemetry within 50 ms"),
        }
        Ok(())
    })
}

fn actuator(name: &str) -> Result<(Actuator, Dimension)> {
    Ok(match name {
        "tendon-a" => (Actuator::Tendon(0), Dimension::Length),
        "tendon-b" => (Actuator::Tendon(1), Dimension::Length),
        "main" => (Actuator::Main, Dimension::Length),
        "locking-a" => (Actuator::Locking(0), Dimension::Length),
        "locking-b" => (Actuator::Locking(1), Dimension::Length),
        "main-pressure" => (Actuator::MainPressure, Dimension::Pressure),
        "locking-pressure" => (Actuator::LockingPressure, Dimension::Pressure),
        other => bail!(
            "actuator {}: allowed tendon-a, tendon-b, main, locking-a, locking-b, main-pressure, locking-pressure",
            Quoted(other)
        ),
    })
}

pub fn jog(a: JogArgs) -> Result<()> {
    let (act, dim) = actuator(&a.actuator)?;
    let delta = parse_quantity(&a.delta, dim).map_err(|e| anyhow::anyhow!("delta: {e}"))?;
    // The device takes the delta as an f32 in m or Pa: a delta it cannot
    // tell from 0 would be reported done and move nothing.
    let (least, unit, scale) = match dim {
        Dimension::Pressure => (1.0, "kPa", 1e-3),
        _ => (1e-6, "mm", 1e3),
    };
    if delta.abs() < least {
        bail!(
            "delta {}: {} {unit} is too small to move anything; allowed at least {} {unit} either way",
            Quoted(&a.delta),
            vine_model::units::number_text(delta * scale),
            vine_model::units::number_text(least * scale)
        );
    }
    with_session(&a.device, |s, robot, hello| {
        s.configure(vine_host::run::limits_of(robot))?;
        s.command(HostMsg::Jog(Jog { actuator: act, delta: delta as f32 }))?;
        // Wait until the device holds the jogged target (at its rate limit,
        // plus a second), with heartbeats, then report where it is: the
        // goodbye that follows stops whatever still moves.
        let l = hello.limits;
        let rate = match act {
            Actuator::Tendon(_) => l.tendon_rate_max_m_s,
            Actuator::Main => l.main_rate_max_m_s,
            Actuator::Locking(_) => l.locking_rate_max_m_s,
            Actuator::MainPressure | Actuator::LockingPressure => f32::INFINITY,
        };
        let limit = Duration::from_secs_f64((delta.abs() / f64::from(rate)).min(600.0) + 1.0);
        let start = s.now();
        s.poll(Duration::from_millis(20))?;
        while s.now() < start + limit {
            s.poll(Duration::from_millis(20))?;
            s.check_healthy()?;
            if s.telemetry().is_some_and(|t| t.state == vine_protocol::DeviceState::Holding) {
                break;
            }
        }
        s.check_healthy()?;
        let layout = Layout { tendons: l.tendons, locking: l.locking_bodies };
        let held = s.telemetry().is_some_and(|t| t.state == vine_protocol::DeviceState::Holding);
        if let Some(t) = s.telemetry() {
            println!(
                "jogged {} by {}{}; reels (mm): {}",
                Clean(&a.actuator),
                Clean(&a.delta),
                if held { "" } else { " (not all the way within the wait: stopped there)" },
                reels_text(t, layout)
            );
        }
        Ok(())
    })
}

pub fn estop(a: EstopArgs) -> Result<()> {
    // A device that a running host holds is reached through its control
    // socket: that host sends the emergency stop.
    #[cfg(unix)]
    if !a.clear
        && let Ok(DeviceSpec::Serial { path, .. }) = a.device.device.parse::<DeviceSpec>()
        && vine_host::control::request_estop(&path)?
    {
        println!(
            "emergency stop sent by the host holding serial:{} (a run or a terminal): every motor off, both pressures \
             vented (clear it on the terminal's page, or with `vine estop --clear` once that host has ended)",
            Clean(&path)
        );
        return Ok(());
    }
    let clear = a.clear;
    let opened = with_session(&a.device, |s, _, _| {
        if clear {
            s.command(HostMsg::ClearFault)?;
            println!("cleared: the device is idle");
        } else {
            s.command(HostMsg::EStop)?;
            println!("emergency stop: every motor off, both pressures vented (clear with `vine estop --clear`)");
        }
        Ok(())
    });
    opened.map_err(|e| {
        if e.to_string().contains("serial port") && !clear {
            e.context(
                "the port is held by another process that is not a vine run or terminal (no control socket answered): \
                 stop that process, or cut the rig's power",
            )
        } else {
            e
        }
    })
}
