//! `vine terminal`: a thin front over `vine_terminal`.

use std::net::SocketAddr;
use std::sync::atomic::Ordering;
use std::time::Duration;

use anyhow::{Result, bail};
use vine_host::link::DeviceSpec;
use vine_terminal::{Options, Terminal};

use super::device::{STOP, catch_interrupts, default_log_path};
use crate::args::TerminalArgs;

/// The fastest the terminal runs the simulated robot: the host thread must
/// poll within a quarter of the 100 ms watchdog of device time even when
/// the machine is busy.
const MAX_SIM_SPEED: f64 = vine_host::link::MAX_PACED_SPEED;

pub fn run(a: TerminalArgs) -> Result<()> {
    let (robot, _) = super::load_robot(&a.device.robot)?;
    let (scene, _) = super::load_scene(&a.scene)?;
    let device: DeviceSpec = a.device.device.parse().map_err(anyhow::Error::msg)?;
    let listen: SocketAddr = a.listen.parse().map_err(|_| {
        anyhow::anyhow!(
            "listen {}: expected IP:PORT, e.g. 127.0.0.1:8080 (this computer only) or 0.0.0.0:8080 (the network)",
            vine_model::error::Quoted(&a.listen)
        )
    })?;
    if let Some(t) = &a.token
        && !(16..=128).contains(&t.len()) | !t.bytes().all(|b| b.is_ascii_alphanumeric() || b == b'-' || b == b'_')
    {
        bail!("token: {} characters; expected 16 to 128 of A-Z a-z 0-9 - _ (it goes into the page's address)", t.len());
    }
    if !(a.sim_speed > 0.0 && a.sim_speed <= MAX_SIM_SPEED) {
        bail!("sim-speed {}: expected more than 0 and at most {MAX_SIM_SPEED} (times real time)", a.sim_speed);
    }
    if a.sim_speed != 1.0 && device != DeviceSpec::Sim {
        bail!("sim-speed {}: only the simulated robot (--device sim) runs at another speed", a.sim_speed);
    }
    if a.unhomed && device != DeviceSpec::Sim {
        bail!(
            "unhomed: only the simulated robot (--device sim) starts unhomed on request; a board starts so by itself"
        );
    }
    let log = a.log.clone().unwrap_or_else(default_log_path);
    crate::output::check_output(&log)?;
    let opts = Options {
        robot,
        scene,
        scene_name: a.scene.clone(),
        device: device.clone(),
        listen,
        token: a.token.clone(),
        allow_watch: a.allow_watch,
        log: Some(log.clone()),
        force: a.force,
        sim_speed: a.sim_speed,
        unhomed: a.unhomed,
    };
    catch_interrupts();
    let rt = tokio::runtime::Builder::new_multi_thread().worker_threads(2).enable_all().build()?;
    rt.block_on(async move {
        let t = Terminal::start(opts).await?;
        let open = if t.addr.ip().is_unspecified() {
            format!("{} on this computer; from a tablet, the same with this computer's network address", t.url())
        } else {
            t.url()
        };
        say(format_args!("vine terminal: open {open}"));
        say(format_args!("  scripts: {} (the WebSocket API, docs/terminal.md)", t.ws_url()));
        say(format_args!(
            "  device {}, robot {}, scene {}; every frame logged to {}",
            a.device.device,
            a.device.robot,
            a.scene,
            log.display()
        ));
        if let DeviceSpec::Serial { path, .. } = &device {
            say(format_args!(
                "  `vine estop --device serial:{}` e-stops the robot through this terminal",
                vine_model::error::Clean(path)
            ));
        }
        say(format_args!("  Ctrl-C stops the robot, ends the session (the device holds safely, unlatched) and exits"));
        while !STOP.load(Ordering::Relaxed) {
            tokio::time::sleep(Duration::from_millis(100)).await;
        }
        t.stop().await?;
        say(format_args!("vine terminal: stopped; log {}", log.display()));
        Ok(())
    })
}

/// A line on stdout. A server keeps serving (and the robot keeps its
/// safety) when whoever started it stops reading: a closed stdout is not an
/// error here.
fn say(line: std::fmt::Arguments) {
    use std::io::Write;
    let _ = writeln!(std::io::stdout(), "{line}");
}
