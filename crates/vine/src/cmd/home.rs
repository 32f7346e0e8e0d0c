//! `vine home`: give reels their position reference, here or by seeking
//! their hard stop or switch.

use std::io::{BufRead, IsTerminal, Write};
use std::time::Duration;

use anyhow::{Result, bail};
use vine_model::error::Quoted;
use vine_model::units::{Dimension, parse_quantity};
use vine_protocol::params::{DeviceParam, ParamKey};
use vine_protocol::{DeviceState, HomeMode, Layout, Toward};

use super::device::{STOP, reels_text, with_session};
use crate::args::HomeArgs;

pub fn run(a: HomeArgs) -> Result<()> {
    let at = parse_quantity(&a.at, Dimension::Length).map_err(|e| anyhow::anyhow!("--at: {e}"))?;
    let toward = match a.seek.as_deref() {
        None => None,
        Some("negative") => Some(Toward::Negative),
        Some("positive") => Some(Toward::Positive),
        Some(other) => bail!("--seek {}: allowed negative or positive (the end to seek)", Quoted(other)),
    };
    if !a.here && toward.is_none() {
        bail!("home: give --here (the reel's present position is --at) or --seek negative|positive");
    }
    with_session(&a.device, |s, robot, hello| {
        let layout = Layout { tendons: hello.limits.tendons, locking: hello.limits.locking_bodies };
        let reels: Vec<usize> = if a.reel == "all" {
            (0..layout.reels()).collect()
        } else {
            vec![layout.index(&a.reel).ok_or_else(|| {
                let names: Vec<&str> = (0..layout.reels()).filter_map(|i| layout.name(i)).collect();
                anyhow::anyhow!("reel {}: allowed {} or all", Quoted(&a.reel), names.join(", "))
            })?]
        };
        if toward.is_some() && reels.len() > 1 {
            bail!("--seek homes one reel at a time; name the reel");
        }
        s.configure(vine_host::run::limits_of(robot))?;
        if a.here {
            let names: Vec<&str> = reels.iter().filter_map(|&i| layout.name(i)).collect();
            if !a.yes {
                confirm(&format!(
                    "take the present position of {} as {} mm? nothing moves; the travel limits count from there [y/N] ",
                    names.join(", "),
                    at * 1e3
                ))?;
            }
            for &i in &reels {
                s.home(i as u8, HomeMode::Here { position_m: at as f32 })?;
            }
            s.poll(Duration::from_millis(30))?;
            if let Some(t) = s.telemetry() {
                println!("homed {} here as {} mm; reels (mm): {}", names.join(", "), at * 1e3, reels_text(t, layout));
            }
            return Ok(());
        }
        let i = reels[0];
        let name = layout.name(i).unwrap_or("reel");
        // Bounded by the device's own homing travel at its homing rate.
        let travel = s.get_param(ParamKey::Device(DeviceParam::HomingTravel).id())?;
        let rate = s.get_param(ParamKey::Device(DeviceParam::HomingRate).id())?;
        let limit = Duration::from_secs_f64((f64::from(travel) / f64::from(rate)).min(3600.0) + 5.0);
        s.home(i as u8, HomeMode::Seek { toward: toward.unwrap_or(Toward::Negative), position_m: at as f32 })?;
        eprintln!("seeking {name}'s stop at {:.1} mm/s (at most {:.0} mm); Ctrl-C stops it", rate * 1e3, travel * 1e3);
        let start = s.now();
        loop {
            if STOP.load(std::sync::atomic::Ordering::Relaxed) {
                s.command(vine_protocol::HostMsg::Stop)?;
                bail!("stopped by the user (Ctrl-C): {name} is not homed");
            }
            s.poll(Duration::from_millis(20))?;
            s.check_healthy()?;
            let Some(t) = s.telemetry() else { continue };
            if t.state != DeviceState::Homing && s.now() > start + Duration::from_millis(50) {
                if t.homed & (1 << i) == 0 {
                    bail!("{name} stopped seeking without a reference (state {:?})", t.state);
                }
                println!("homed {name} at its stop as {} mm; reels (mm): {}", at * 1e3, reels_text(t, layout));
                return Ok(());
            }
            if s.now() > start + limit {
                s.command(vine_protocol::HostMsg::Stop)?;
                bail!("{name} found no stop within {:.0} s; stopped", limit.as_secs_f64());
            }
        }
    })
}

/// Ask on the terminal; anything but y or yes refuses. Without a terminal,
/// `--yes` is required.
fn confirm(question: &str) -> Result<()> {
    if !std::io::stdin().is_terminal() {
        bail!("--here takes a reel's reference from where it is: confirm with --yes (no terminal to ask on)");
    }
    eprint!("{question}");
    std::io::stderr().flush()?;
    let mut line = String::new();
    std::io::stdin().lock().read_line(&mut line)?;
    if matches!(line.trim().to_ascii_lowercase().as_str(), "y" | "yes") {
        Ok(())
    } else {
        bail!("not homed: not confirmed")
    }
}
