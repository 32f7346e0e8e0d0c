//! Starting and stopping a terminal: the device thread, the listener, the
//! server.

use std::net::SocketAddr;
use std::path::PathBuf;
use std::sync::{Arc, mpsc};
use std::time::Duration;

use tokio::sync::{broadcast, watch};
use vine_host::link::{DeviceSpec, SerialLink};
use vine_host::log::Recorder;
use vine_model::{RobotParams, Scene};

use crate::device::{self, Device, Flags, SimRobot, TermLink, View};
use crate::server::{self, App, Config};

/// How to run a terminal.
pub struct Options {
    /// The robot.
    pub robot: RobotParams,
    /// The scene plans are made in (and drawn).
    pub scene: Scene,
    /// Its name.
    pub scene_name: String,
    /// The device.
    pub device: DeviceSpec,
    /// Where to listen.
    pub listen: SocketAddr,
    /// The token scripts give (`?token=`), and the page's off loopback
    /// (generated when `None`).
    pub token: Option<String>,
    /// Clients without the token may watch.
    pub allow_watch: bool,
    /// Record every frame to this MCAP file.
    pub log: Option<PathBuf>,
    /// Replace an existing log file (it stays whole until the new log
    /// replaces it at the end).
    pub force: bool,
    /// The simulated robot's speed (times real time).
    pub sim_speed: f64,
    /// The simulated robot starts (and restarts on `reset_sim`) as a board
    /// boots: no reel has a position reference until it is homed.
    pub unhomed: bool,
}

/// Why a terminal did not start or stop cleanly (one line each).
#[derive(Debug, thiserror::Error)]
pub enum TermError {
    /// The device.
    #[error(transparent)]
    Host(#[from] vine_host::session::HostError),
    /// The log.
    #[error(transparent)]
    Log(#[from] vine_host::log::LogError),
    /// The session did not end cleanly.
    #[error("the device did not take the session's end ({0}): its watchdog will latch")]
    Goodbye(vine_host::session::HostError),
    /// The listener.
    #[error("listen {addr}: {source}")]
    Listen {
        /// The address.
        addr: SocketAddr,
        /// Why.
        source: std::io::Error,
    },
    /// Anything else, said once.
    #[error("{0}")]
    Other(String),
}

/// A running terminal.
pub struct Terminal {
    /// Where it listens.
    pub addr: SocketAddr,
    /// The token: every script's way in (`ws://ADDR/ws?token=TOKEN`); the
    /// page on a loopback listener needs it only in a script, since the
    /// page's load gives it a session cookie.
    pub token: String,
    server: tokio::task::JoinHandle<()>,
    app: Arc<App>,
    dev: mpsc::Sender<device::Request>,
    device: Option<std::thread::JoinHandle<Result<(), TermError>>>,
}

impl Terminal {
    /// Open the device (handshake and limits), start its thread, bind the
    /// listener and serve. Call within a tokio runtime.
    pub async fn start(o: Options) -> Result<Self, TermError> {
        let link = match &o.device {
            DeviceSpec::Sim => {
                TermLink::Sim(Box::new(SimRobot::new(&o.robot, o.sim_speed, o.unhomed).map_err(TermError::Other)?))
            }
            DeviceSpec::Serial { path, baud } => TermLink::Serial(
                SerialLink::open(path, *baud).map_err(|e| TermError::Other(format!("device serial:{path}: {e}")))?,
            ),
        };
        // A serial port is held exclusively: `vine estop` reaches the device
        // through this terminal, on the port's control socket.
        let estop = match &o.device {
            #[cfg(unix)]
            DeviceSpec::Serial { path, .. } => {
                Some(vine_host::control::ControlSocket::bind(path).map_err(|e| TermError::Other(e.to_string()))?)
            }
            _ => None,
        };
        let device_name = match &o.device {
            DeviceSpec::Sim => "sim".to_string(),
            DeviceSpec::Serial { path, .. } => format!("serial:{path}"),
        };
        let log = match &o.log {
            Some(p) => Some(Recorder::create_with(p, o.force)?),
            None => None,
        };
        let flags = Arc::new(Flags::default());
        let (events, _) = broadcast::channel(256);
        let (view_tx, view_rx) = watch::channel(Arc::new(View::offline()));
        let (base, robot) = (o.scene.base, o.robot.clone());
        let (dev_tx, dev_rx) = mpsc::channel();
        let (f2, e2) = (flags.clone(), events.clone());
        // The handshake blocks for a few milliseconds (a serial board: up to
        // a second): off the runtime's threads.
        let device = tokio::task::spawn_blocking(move || Device::open(link, robot, base, log, f2, e2, view_tx))
            .await
            .map_err(|e| TermError::Other(format!("the device thread failed: {e}")))??;
        let device = match estop {
            Some(s) => device.with_estop(Box::new(s)),
            None => device,
        };
        let (reels, unhomed_jog_max) = {
            let l = device.layout();
            ((0..l.reels()).filter_map(|i| l.name(i)).collect(), device.unhomed_jog_max())
        };
        let device = std::thread::Builder::new()
            .name("vine-device".into())
            .spawn(move || device.serve(dev_rx))
            .map_err(|e| TermError::Other(format!("starting the device thread: {e}")))?;
        let listener = tokio::net::TcpListener::bind(o.listen)
            .await
            .map_err(|source| TermError::Listen { addr: o.listen, source })?;
        let addr = listener.local_addr().map_err(|source| TermError::Listen { addr: o.listen, source })?;
        let token = match o.token {
            Some(t) => t,
            None => server::new_token().map_err(TermError::Other)?,
        };
        let cfg = Config {
            robot: o.robot,
            scene: o.scene,
            scene_name: o.scene_name,
            device: device_name,
            token: token.clone(),
            allow_watch: o.allow_watch,
            listen: addr,
            reels,
            unhomed_jog_max,
        };
        let app = App::new(cfg, dev_tx.clone(), flags, view_rx, events).map_err(TermError::Other)?;
        server::spawn_duties(app.clone());
        let router = server::router(app.clone());
        let server = tokio::spawn(server::serve(app.clone(), listener, router));
        Ok(Terminal { addr, token, server, app, dev: dev_tx, device: Some(device) })
    }

    /// Where this computer reaches the listener. An unspecified address
    /// listens everywhere: this computer reaches it on loopback.
    /// SocketAddr's display brackets an IPv6 address.
    fn here(&self) -> SocketAddr {
        let mut at = self.addr;
        if at.ip().is_unspecified() {
            at.set_ip(std::net::Ipv4Addr::LOCALHOST.into());
        }
        at
    }

    /// The page's address (with the token off loopback).
    pub fn url(&self) -> String {
        let at = self.here();
        if server::needs_token(&self.addr) {
            format!("http://{at}/?token={}", self.token)
        } else {
            format!("http://{at}/")
        }
    }

    /// The WebSocket's address for a script, with the token.
    pub fn ws_url(&self) -> String {
        format!("ws://{}/ws?token={}", self.here(), self.token)
    }

    /// Stop serving (every socket gets a close frame, 1001 "the terminal
    /// is stopping"), stop the robot, end the session with a goodbye (the
    /// device disarms its watchdog and holds safely, so the next host finds
    /// it unlatched), finish the log.
    pub async fn stop(mut self) -> Result<(), TermError> {
        self.app.close();
        // A socket's close takes at most about 2 s (its frame out, the
        // answer in, each bounded); after 3 s the HTTP connections left are
        // dropped and the sockets left end on those bounds.
        let _ = self.app.all_closed(Duration::from_secs(3)).await;
        if tokio::time::timeout(Duration::from_millis(100), &mut self.server).await.is_err() {
            self.server.abort();
        }
        let _ = self.dev.send(device::Request { cmd: device::DevCmd::Shutdown, client: 0, id: None, reply: None });
        let dev = self.device.take();
        let r = tokio::task::spawn_blocking(move || dev.map(|d| d.join()))
            .await
            .map_err(|e| TermError::Other(format!("the device thread failed: {e}")))?;
        match r {
            Some(Ok(r)) => r,
            Some(Err(_)) => Err(TermError::Other("the device thread panicked".into())),
            None => Ok(()),
        }
    }
}

/// A terminal dropped without [`Terminal::stop`] (its front failed) still
/// ends: the sockets are closed and the device thread stops the robot,
/// says goodbye, finishes the log and lets the port go, on its own.
impl Drop for Terminal {
    fn drop(&mut self) {
        if self.device.is_some() {
            self.app.close();
            let _ = self.dev.send(device::Request { cmd: device::DevCmd::Shutdown, client: 0, id: None, reply: None });
        }
    }
}
