//! `vine log info|export|replay`: reading a run's MCAP log back.

use std::path::Path;

use anyhow::{Context, Result, bail};
use vine_host::log::read_log;
use vine_protocol::HostMsg;
use vine_sim::SimDevice;

use crate::args::LogCommand;

pub fn run(c: LogCommand) -> Result<()> {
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
