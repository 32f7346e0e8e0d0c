//! What the terminal's tests share: a terminal's options, a WebSocket
//! client and its waits, and the simulated robot served on a
//! pseudo-terminal as a board's serial port.

#![allow(dead_code)]

use std::net::SocketAddr;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use futures_util::{SinkExt, StreamExt};
use serde_json::{Value, json};
use tokio::net::TcpStream;
use tokio_tungstenite::tungstenite::Message;
use tokio_tungstenite::{MaybeTlsStream, WebSocketStream, connect_async};
use vine_host::link::DeviceSpec;
use vine_model::{RobotParams, Scene};
use vine_terminal::Options;

pub type Ws = WebSocketStream<MaybeTlsStream<TcpStream>>;

pub fn options(listen: &str) -> Options {
    Options {
        robot: RobotParams::ucsb2021(),
        scene: Scene::built_in("free").unwrap(),
        scene_name: "free".into(),
        device: DeviceSpec::Sim,
        listen: listen.parse().unwrap(),
        token: None,
        allow_watch: false,
        log: None,
        sim_speed: 1.0,
        force: false,
        unhomed: false,
    }
}

pub fn ws_url(addr: SocketAddr, token: Option<&str>) -> String {
    let q = token.map(|t| format!("?token={t}")).unwrap_or_default();
    format!("ws://127.0.0.1:{}/ws{q}", addr.port())
}

pub async fn connect(addr: SocketAddr, token: Option<&str>) -> Ws {
    let (ws, _) = connect_async(ws_url(addr, token)).await.expect("connects");
    ws
}

pub async fn send(ws: &mut Ws, v: Value) {
    ws.send(Message::Text(v.to_string().into())).await.expect("sends");
}

/// The next message of `kind` (others skipped), within 5 s.
pub async fn next(ws: &mut Ws, kind: &str) -> Value {
    let end = Instant::now() + Duration::from_secs(5);
    loop {
        let left = end.saturating_duration_since(Instant::now());
        let m = tokio::time::timeout(left, ws.next())
            .await
            .unwrap_or_else(|_| panic!("no {kind} message within 5 s"))
            .expect("open")
            .expect("a message");
        if let Message::Text(t) = m {
            let v: Value = serde_json::from_str(t.as_str()).expect("JSON");
            if v["type"] == kind {
                return v;
            }
        }
    }
}

/// The reply (ack or error) to the message with `id`.
pub async fn reply(ws: &mut Ws, id: f64) -> Value {
    let end = Instant::now() + Duration::from_secs(5);
    loop {
        let left = end.saturating_duration_since(Instant::now());
        let m = tokio::time::timeout(left, ws.next()).await.expect("a reply within 5 s").expect("open").expect("msg");
        if let Message::Text(t) = m {
            let v: Value = serde_json::from_str(t.as_str()).unwrap();
            if (v["type"] == "ack" || v["type"] == "error") && v["id"] == json!(id) {
                return v;
            }
        }
    }
}

/// Telemetry until the device reports `state`, within 2 s.
pub async fn until_state(ws: &mut Ws, state: &str) {
    let end = Instant::now() + Duration::from_secs(2);
    while next(ws, "telemetry").await["state"] != state {
        assert!(Instant::now() < end, "the device did not report {state} within 2 s");
    }
}

pub async fn ask(ws: &mut Ws, mut v: Value, id: f64) -> Value {
    v["id"] = json!(id);
    send(ws, v).await;
    reply(ws, id).await
}

pub async fn take(ws: &mut Ws) {
    let r = ask(ws, json!({"type": "take_control"}), 1.0).await;
    assert_eq!(r["type"], "ack", "{r}");
}

/// The main reel (mm) in the next telemetry.
pub async fn main_reel(ws: &mut Ws) -> f64 {
    next(ws, "telemetry").await["reels_mm"][2].as_f64().expect("telemetry with reels")
}

/// Jog `what` `n` times, 100 ms apart, each acked.
pub async fn jogs(ws: &mut Ws, what: &str, n: usize, first_id: f64) {
    for i in 0..n {
        let r = ask(ws, json!({"type": "jog", "what": what}), first_id + i as f64).await;
        assert_eq!(r["type"], "ack", "{r}");
        tokio::time::sleep(Duration::from_millis(90)).await;
    }
}

/// Telemetry until `pred` holds, within 5 s (with heartbeats, as a page
/// sends them, so control stays).
pub async fn until(ws: &mut Ws, what: &str, pred: impl Fn(&Value) -> bool) -> Value {
    let end = Instant::now() + Duration::from_secs(5);
    loop {
        send(ws, json!({"type": "heartbeat", "t": 0})).await;
        let t = next(ws, "telemetry").await;
        if pred(&t) {
            return t;
        }
        assert!(Instant::now() < end, "{what}: not within 5 s ({t})");
    }
}

pub fn points(v: &Value) -> Vec<(f64, f64)> {
    v.as_array().unwrap().iter().map(|p| (p[0].as_f64().unwrap(), p[1].as_f64().unwrap())).collect()
}

/// The simulated robot served on a pseudo-terminal, as `vine sim-device
/// --pty` does: a host opens its path as a board's USB port. Stopped when
/// dropped.
pub struct PtyDevice {
    /// The terminal's path.
    pub path: String,
    stop: Arc<AtomicBool>,
    thread: Option<std::thread::JoinHandle<std::io::Result<()>>>,
}

impl PtyDevice {
    /// A simulated robot on a fresh pseudo-terminal, with `options`.
    pub fn start(options: vine_sim::SimOptions) -> Self {
        let mut pty = vine_sim::pty::Pty::open().unwrap();
        let path = pty.path().to_string();
        let stop = Arc::new(AtomicBool::new(false));
        let flag = stop.clone();
        let thread = std::thread::spawn(move || {
            let robot = RobotParams::ucsb2021();
            let mut dev =
                vine_sim::SimDevice::with_options(&robot, vine_sim::PlantConfig::of(&robot), options).unwrap();
            vine_sim::pty::serve(&mut pty, &mut dev, 1.0, &flag)
        });
        PtyDevice { path, stop, thread: Some(thread) }
    }

    /// The device spec a terminal opens it by.
    pub fn spec(&self) -> DeviceSpec {
        DeviceSpec::Serial { path: self.path.clone(), baud: vine_host::link::DEFAULT_BAUD }
    }
}

impl Drop for PtyDevice {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let r = t.join();
            if !std::thread::panicking() {
                r.unwrap().unwrap();
            }
        }
    }
}
