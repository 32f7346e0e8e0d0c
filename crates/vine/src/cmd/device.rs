//! `vine run`, `vine sim-device`, `vine status`, `vine jog`, `vine estop`,
//! `vine log`: thin fronts over `vine_host` and `vine_sim`.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use anyhow::{Context, Result, bail};
use vine_host::link::{DeviceSpec, Link, SerialLink, SimLink};
use vine_host::log::{Recorder, read_log};
use vine_host::plan_file::PlanFile;
use vine_host::run::{Progress, Tolerance, run_plan};
use vine_host::session::Session;
use vine_model::RobotParams;
use vine_model::units::{Dimension, parse_quantity};
use vine_protocol::{Actuator, HostMsg, Jog};
use vine_sim::SimDevice;

use crate::args::{DeviceArgs, EstopArgs, JogArgs, LogCommand, RunArgs, SimDeviceArgs};

/// Set by Ctrl-C: motion stops before vine exits.
pub(crate) static STOP: AtomicBool = AtomicBool::new(false);

extern "C" fn on_interrupt(_: libc::c_int) {
    STOP.store(true, Ordering::Relaxed);
}

/// Make Ctrl-C (SIGINT) and SIGTERM set [`STOP`] instead of killing vine.
pub(crate) fn catch_interrupts() {
    // SAFETY: the handler only stores to an atomic, which is
    // async-signal-safe; `signal` with a valid function pointer has no
    // other precondition.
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

/// `runs/<UTC date and time>.mcap`.
pub(crate) fn default_log_path() -> PathBuf {
    let (y, m, d, hh, mm, ss) = super::utc_now();
    PathBuf::from(format!("runs/{y:04}{m:02}{d:02}-{hh:02}{mm:02}{ss:02}Z.mcap"))
}

pub fn run(a: RunArgs) -> Result<()> {
    catch_interrupts();
    let (robot, _) = super::load_robot(&a.device.robot)?;
    let plan = PlanFile::read(&a.plan)?;
    crate::output::note_input(&a.plan);
    let scene_name = a.scene.clone().unwrap_or_else(|| plan.scene.clone());
    let base = super::load_scene(&scene_name).map(|(s, _)| s.base).unwrap_or(vine_model::Pose::BASE);
    if plan.robot != robot.name {
        super::warn(&format!(
            "the plan was made for robot {:?} and runs with robot {:?}: its limits configure the device",
            plan.robot, robot.name
        ));
    }
    let log_path = a.log.clone().unwrap_or_else(default_log_path);
    let recorder = Recorder::create(&log_path)?;
    let link = open_link(&a.device.device, &robot)?;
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
    let result = run_plan(&mut session, &plan, &robot, base, &Tolerance::default(), &STOP, &mut progress);
    let at = session.log_time();
    if let Some(r) = session.recorder() {
        let verdict = match &result {
            Ok(_) => "run finished".to_string(),
            Err(e) => format!("run stopped: {e}"),
        };
        r.event(at, &verdict)?;
    }
    session.finish()?;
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
    let mut device = SimDevice::new(&robot)?;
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

pub fn status(d: DeviceArgs) -> Result<()> {
    let (mut s, _) = session_for(&d)?;
    let hello = s.hello()?;
    s.poll(Duration::from_millis(50))?;
    let l = hello.limits;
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
            let reels: Vec<String> = t.reels.iter().map(|r| format!("{:.2}", r.position_m * 1e3)).collect();
            println!(
                "state: {:?}; faults: {}; reels (mm): {}; main pressure {:.1} kPa, locking {:.1} kPa",
                t.state,
                if t.faults == 0 { "none".into() } else { vine_host::session::fault_text(t.faults) },
                reels.join(", "),
                t.main_pressure_pa / 1e3,
                t.locking_pressure_pa / 1e3
            );
        }
        None => println!("state: no telemetry within 50 ms"),
    }
    Ok(())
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
            "actuator {other:?}: allowed tendon-a, tendon-b, main, locking-a, locking-b, main-pressure, locking-pressure"
        ),
    })
}

pub fn jog(a: JogArgs) -> Result<()> {
    let (act, dim) = actuator(&a.actuator)?;
    let delta = parse_quantity(&a.delta, dim).map_err(|e| anyhow::anyhow!("delta: {e}"))?;
    let (mut s, robot) = session_for(&a.device)?;
    s.hello()?;
    s.configure(vine_host::run::limits_of(&robot))?;
    s.command(HostMsg::Jog(Jog { actuator: act, delta: delta as f32 }))?;
    // Let it move, with heartbeats, then report where it is.
    s.poll(Duration::from_millis(500))?;
    s.check_healthy()?;
    if let Some(t) = s.telemetry() {
        let reels: Vec<String> = t.reels.iter().map(|r| format!("{:.2}", r.position_m * 1e3)).collect();
        println!("jogged {} by {}; reels (mm): {}", a.actuator, a.delta, reels.join(", "));
    }
    Ok(())
}

pub fn estop(a: EstopArgs) -> Result<()> {
    let (mut s, _) = session_for(&a.device)?;
    s.hello()?;
    if a.clear {
        s.command(HostMsg::ClearFault)?;
        println!("cleared: the device is idle");
    } else {
        s.command(HostMsg::EStop)?;
        println!("emergency stop: every motor off, both pressures vented (clear with `vine estop --clear`)");
    }
    Ok(())
}

pub fn log(c: LogCommand) -> Result<()> {
    match c {
        LogCommand::Info { file } => {
            let bytes = read_file(&file)?;
            let i = vine_host::log::info(&bytes).with_context(|| format!("telemetry log {}", file.display()))?;
            println!(
                "{}: {}",
                file.display(),
                if i.complete { "complete" } else { "cut short (read up to its last chunk)" }
            );
            if let Some((a, b)) = i.span_ns {
                println!("  span: {:.3} s", (b - a) as f64 * 1e-9);
            }
            for (topic, n) in &i.topics {
                println!("  {topic}: {n} messages");
            }
            Ok(())
        }
        LogCommand::Export { file, csv } => export(&file, &csv),
        LogCommand::Replay { file, device, robot } => replay(&file, &device, &robot),
    }
}

fn read_file(path: &Path) -> Result<Vec<u8>> {
    crate::output::note_input(path);
    std::fs::read(path).with_context(|| format!("telemetry log {}", path.display()))
}

fn csv_field(s: &str) -> String {
    if s.contains([',', '"', '\n']) { format!("\"{}\"", s.replace('"', "\"\"")) } else { s.to_string() }
}

fn export(file: &Path, dir: &Path) -> Result<()> {
    let bytes = read_file(file)?;
    let (messages, _) = read_log(&bytes).with_context(|| format!("telemetry log {}", file.display()))?;
    std::fs::create_dir_all(dir).with_context(|| format!("folder {}", dir.display()))?;
    let mut telemetry = String::from(
        "time_s,seq,device_time_s,state,faults,last_applied,reel_positions_mm,main_pressure_kpa,locking_pressure_kpa\n",
    );
    let mut commands = String::from("time_s,seq,message\n");
    let mut events = String::from("time_s,text\n");
    let t0 = messages.first().map_or(0, |m| m.time_ns);
    for m in &messages {
        let t = (m.time_ns.saturating_sub(t0)) as f64 * 1e-9;
        let j = &m.json;
        match m.topic.as_str() {
            "/vine/telemetry" => {
                let reels: Vec<String> = j["reel_position_mm"]
                    .as_array()
                    .map(|a| a.iter().map(|v| v.as_f64().unwrap_or(f64::NAN).to_string()).collect())
                    .unwrap_or_default();
                telemetry.push_str(&format!(
                    "{t:.6},{},{},{},{},{},{},{},{}\n",
                    j["seq"],
                    j["device_time_s"],
                    j["state"].as_str().unwrap_or(""),
                    j["faults"],
                    j["last_applied"],
                    csv_field(&reels.join(";")),
                    j["main_pressure_kpa"],
                    j["locking_pressure_kpa"]
                ));
            }
            "/vine/command" => {
                commands.push_str(&format!("{t:.6},{},{}\n", j["seq"], csv_field(&j["msg"].to_string())));
            }
            "/vine/event" => events.push_str(&format!("{t:.6},{}\n", csv_field(j["text"].as_str().unwrap_or("")))),
            _ => {}
        }
    }
    for (name, text) in [("telemetry.csv", telemetry), ("commands.csv", commands), ("events.csv", events)] {
        let path = dir.join(name);
        std::fs::write(&path, text).with_context(|| format!("writing {}", path.display()))?;
    }
    println!("wrote telemetry.csv, commands.csv and events.csv into {}", dir.display());
    Ok(())
}

fn replay(file: &Path, device: &str, robot: &str) -> Result<()> {
    if device != "sim" {
        bail!("replay device {device:?}: only `sim` (the simulated robot) replays a log");
    }
    let (robot, _) = super::load_robot(robot)?;
    let bytes = read_file(file)?;
    let (messages, _) = read_log(&bytes).with_context(|| format!("telemetry log {}", file.display()))?;
    let t0 = messages.first().map_or(0, |m| m.time_ns);
    let mut dev = SimDevice::new(&robot)?;
    let mut decoder = vine_protocol::frame::FrameDecoder::<{ vine_protocol::frame::MAX_FRAME }>::default();
    let mut sent = 0usize;
    let mut compared = 0usize;
    let (mut worst_mm, mut worst_kpa) = (0.0f64, 0.0f64);
    let mut last_replayed: Option<vine_protocol::Telemetry> = None;
    let mut buf = [0u8; vine_protocol::frame::MAX_FRAME];
    for m in &messages {
        let at_us = m.time_ns.saturating_sub(t0) / 1000;
        if at_us > dev.time_us() {
            dev.advance(at_us - dev.time_us());
        }
        for f in decoder.push::<vine_protocol::DeviceMsg>(&dev.take_output()).flatten() {
            if let vine_protocol::DeviceMsg::Telemetry(t) = f.msg {
                last_replayed = Some(t);
            }
        }
        match m.topic.as_str() {
            "/vine/command" => {
                let Ok(msg) = serde_json::from_value::<HostMsg>(m.json["msg"].clone()) else { continue };
                let seq = m.json["seq"].as_u64().unwrap_or(0) as u32;
                let frame = vine_protocol::Frame { seq, msg };
                if let Ok(b) = vine_protocol::frame::encode(&frame, &mut buf) {
                    dev.receive(b);
                    sent += 1;
                }
            }
            "/vine/telemetry" => {
                if let Some(t) = &last_replayed {
                    let recorded: Vec<f64> = m.json["reel_position_mm"]
                        .as_array()
                        .map(|a| a.iter().filter_map(|v| v.as_f64()).collect())
                        .unwrap_or_default();
                    for (r, s) in recorded.iter().zip(t.reels.iter()) {
                        worst_mm = worst_mm.max((r - s.position_m as f64 * 1e3).abs());
                    }
                    let main = m.json["main_pressure_kpa"].as_f64().unwrap_or(0.0);
                    worst_kpa = worst_kpa.max((main - t.main_pressure_pa as f64 / 1e3).abs());
                    compared += 1;
                }
            }
            _ => {}
        }
    }
    println!(
        "replayed {sent} commands on the simulated robot; {compared} telemetry frames compared: reels differ by at most {worst_mm:.2} mm, \
         the main pressure by at most {worst_kpa:.2} kPa"
    );
    Ok(())
}
