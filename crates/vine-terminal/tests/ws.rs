//! The WebSocket API against the simulated robot, directly (no browser):
//! the token, the roles, bad messages, a silent controller, the log.

use std::net::SocketAddr;
use std::time::{Duration, Instant};

use futures_util::{SinkExt, StreamExt};
use serde_json::{Value, json};
use tokio::net::TcpStream;
use tokio_tungstenite::tungstenite::Message;
use tokio_tungstenite::{MaybeTlsStream, WebSocketStream, connect_async};
use vine_host::link::DeviceSpec;
use vine_model::{RobotParams, Scene};
use vine_terminal::{Options, Terminal};

type Ws = WebSocketStream<MaybeTlsStream<TcpStream>>;

fn options(listen: &str) -> Options {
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
    }
}

fn ws_url(addr: SocketAddr, token: Option<&str>) -> String {
    let q = token.map(|t| format!("?token={t}")).unwrap_or_default();
    format!("ws://127.0.0.1:{}/ws{q}", addr.port())
}

async fn connect(addr: SocketAddr, token: Option<&str>) -> Ws {
    let (ws, _) = connect_async(ws_url(addr, token)).await.expect("connects");
    ws
}

async fn send(ws: &mut Ws, v: Value) {
    ws.send(Message::Text(v.to_string().into())).await.expect("sends");
}

/// The next message of `kind` (others skipped), within 5 s.
async fn next(ws: &mut Ws, kind: &str) -> Value {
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
async fn reply(ws: &mut Ws, id: f64) -> Value {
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
async fn until_state(ws: &mut Ws, state: &str) {
    let end = Instant::now() + Duration::from_secs(2);
    while next(ws, "telemetry").await["state"] != state {
        assert!(Instant::now() < end, "the device did not report {state} within 2 s");
    }
}

async fn ask(ws: &mut Ws, mut v: Value, id: f64) -> Value {
    v["id"] = json!(id);
    send(ws, v).await;
    reply(ws, id).await
}

async fn take(ws: &mut Ws) {
    let r = ask(ws, json!({"type": "take_control"}), 1.0).await;
    assert_eq!(r["type"], "ack", "{r}");
}

/// The main reel (mm) in the next telemetry.
async fn main_reel(ws: &mut Ws) -> f64 {
    next(ws, "telemetry").await["reels_mm"][2].as_f64().expect("telemetry with reels")
}

/// An HTTP GET of `path`: the status code.
async fn http_status(addr: SocketAddr, path: &str) -> u16 {
    use tokio::io::{AsyncReadExt, AsyncWriteExt};
    let mut s = TcpStream::connect(("127.0.0.1", addr.port())).await.unwrap();
    s.write_all(format!("GET {path} HTTP/1.1\r\nHost: x\r\nConnection: close\r\n\r\n").as_bytes()).await.unwrap();
    let mut out = Vec::new();
    s.read_to_end(&mut out).await.unwrap();
    let text = String::from_utf8_lossy(&out);
    text.split_whitespace().nth(1).and_then(|c| c.parse().ok()).expect("an HTTP status line")
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn off_loopback_nothing_moves_without_the_token() {
    let t = Terminal::start(options("0.0.0.0:0")).await.unwrap();
    let token = t.token.clone().expect("a token off loopback");
    assert_eq!(token.len(), 32);
    assert!(t.url().ends_with(&format!("/?token={token}")), "{}", t.url());
    // The page and the socket, without the token or with a wrong one: 401.
    assert_eq!(http_status(t.addr, "/").await, 401);
    assert_eq!(http_status(t.addr, "/?token=0123456789abcdef0123456789abcdef").await, 401);
    assert_eq!(http_status(t.addr, &format!("/?token={token}")).await, 200);
    for bad in [None, Some("0123456789abcdef0123456789abcdef")] {
        let e = connect_async(ws_url(t.addr, bad)).await.expect_err("refused");
        assert!(e.to_string().contains("401"), "{e}");
    }
    // With it: control, and a jog that moves the robot.
    let mut ws = connect(t.addr, Some(&token)).await;
    let w = next(&mut ws, "welcome").await;
    assert_eq!(w["can_control"], true);
    take(&mut ws).await;
    let before = main_reel(&mut ws).await;
    for i in 0..5 {
        let r = ask(&mut ws, json!({"type": "jog", "what": "grow"}), 10.0 + i as f64).await;
        assert_eq!(r["type"], "ack", "{r}");
        tokio::time::sleep(Duration::from_millis(80)).await;
    }
    tokio::time::sleep(Duration::from_millis(300)).await;
    let after = main_reel(&mut ws).await;
    assert!(after > before + 1.0, "the main reel paid out: {before} -> {after} mm");
    t.stop().await.unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn watchers_without_the_token_only_watch() {
    let t = Terminal::start(Options { allow_watch: true, ..options("0.0.0.0:0") }).await.unwrap();
    assert_eq!(http_status(t.addr, "/").await, 200);
    let mut ws = connect(t.addr, None).await;
    let w = next(&mut ws, "welcome").await;
    assert_eq!(w["can_control"], false, "{w}");
    let tel = next(&mut ws, "telemetry").await;
    assert!(tel["state"].is_string());
    for (i, m) in [
        json!({"type": "take_control"}),
        json!({"type": "jog", "what": "grow"}),
        json!({"type": "estop"}),
        json!({"type": "plan", "x_mm": 0, "y_mm": 300, "phi_deg": 0}),
    ]
    .into_iter()
    .enumerate()
    {
        let r = ask(&mut ws, m.clone(), i as f64).await;
        assert_eq!(r["type"], "error", "{m} -> {r}");
        assert!(r["message"].as_str().unwrap().contains("no token"), "{r}");
    }
    t.stop().await.unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_watcher_cannot_command_and_control_is_never_taken_silently() {
    let t = Terminal::start(options("127.0.0.1:0")).await.unwrap();
    assert!(t.token.is_none(), "loopback needs no token");
    let (mut a, mut b) = (connect(t.addr, None).await, connect(t.addr, None).await);
    take(&mut a).await;
    let ca = next(&mut a, "control").await;
    let a_id = ca["controller"].clone();
    // B watches: every command is refused and nothing moves.
    let before = main_reel(&mut b).await;
    for (i, m) in [
        json!({"type": "jog", "what": "grow"}),
        json!({"type": "set_pressure", "which": "main", "kpa": 20}),
        json!({"type": "lock"}),
        json!({"type": "execute"}),
    ]
    .into_iter()
    .enumerate()
    {
        let r = ask(&mut b, m.clone(), i as f64).await;
        assert_eq!(r["type"], "error", "{m} -> {r}");
        assert!(r["message"].as_str().unwrap().contains("only the controller"), "{r}");
    }
    tokio::time::sleep(Duration::from_millis(200)).await;
    assert!((main_reel(&mut b).await - before).abs() < 0.01);
    // B asks; A sees the request and refuses; A keeps control.
    let r = ask(&mut b, json!({"type": "take_control"}), 20.0).await;
    assert_eq!(r["type"], "ack");
    assert!(r["what"].as_str().unwrap().contains("waiting"), "{r}");
    let req = next(&mut a, "control_request").await;
    let b_id = req["from"].clone();
    assert_ne!(b_id, a_id);
    let r = ask(&mut a, json!({"type": "answer_request", "allow": false}), 21.0).await;
    assert_eq!(r["type"], "ack");
    let refused = next(&mut b, "error").await;
    assert!(refused["message"].as_str().unwrap().contains("refused"), "{refused}");
    assert_eq!(next(&mut a, "telemetry").await["controller"], a_id);
    // Asked again and allowed: B controls, and both are told.
    ask(&mut b, json!({"type": "take_control"}), 22.0).await;
    next(&mut a, "control_request").await;
    ask(&mut a, json!({"type": "answer_request", "allow": true}), 23.0).await;
    let cb = next(&mut b, "control").await;
    assert_eq!(cb["controller"], b_id);
    assert_eq!(cb["you"], "controller");
    let ca = next(&mut a, "control").await;
    assert_eq!(ca["you"], "watcher");
    let r = ask(&mut a, json!({"type": "jog", "what": "left"}), 24.0).await;
    assert_eq!(r["type"], "error");
    // E-stop is everyone's: A, now watching, stops the robot.
    let r = ask(&mut a, json!({"type": "estop"}), 25.0).await;
    assert_eq!(r["type"], "ack", "{r}");
    until_state(&mut a, "estopped").await;
    t.stop().await.unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn malformed_and_oversized_messages_get_an_error_and_change_nothing() {
    let t = Terminal::start(options("127.0.0.1:0")).await.unwrap();
    let (mut a, mut b) = (connect(t.addr, None).await, connect(t.addr, None).await);
    take(&mut a).await;
    let before = main_reel(&mut a).await;
    let big = format!("{{\"type\":\"heartbeat\",\"pad\":\"{}\"}}", "x".repeat(20_000));
    let cases: Vec<(Message, &str)> = vec![
        (Message::Text("not json".into()), "malformed"),
        (Message::Text("{\"type\":\"fly\"}".into()), "unknown variant"),
        (Message::Text("{\"type\":\"jog\",\"what\":\"up\"}".into()), "unknown variant"),
        (Message::Text("{\"type\":\"jog\",\"what\":\"grow\",\"speed\":9}".into()), "unknown field"),
        (Message::Text("{\"type\":\"plan\",\"x_mm\":1e400,\"y_mm\":0,\"phi_deg\":0}".into()), "malformed"),
        (
            Message::Text("{\"type\":\"plan\",\"x_mm\":0,\"y_mm\":300,\"phi_deg\":0,\"max_locks\":7}".into()),
            "max_locks",
        ),
        (Message::Text(big.into()), "over the 16384-byte limit"),
        (Message::Binary(vec![1, 2, 3].into()), "JSON text"),
    ];
    // From the watcher B and from the controller A: an error each, nothing
    // else happens, and A keeps control.
    for ws in [&mut b, &mut a] {
        for (m, want) in &cases {
            ws.send(m.clone()).await.unwrap();
            let e = next(ws, "error").await;
            let text = e["message"].as_str().unwrap();
            assert!(text.contains(want), "{want:?} in {text:?}");
            assert!(!text.contains('\n'), "one line: {text:?}");
        }
    }
    let r = ask(&mut a, json!({"type": "set_pressure", "which": "main", "kpa": 900}), 5.0).await;
    assert_eq!(r["type"], "error");
    assert!(r["message"].as_str().unwrap().contains("900.0 kPa: expected 0 to"), "{r}");
    let tel = next(&mut a, "telemetry").await;
    assert!(tel["controller"].is_number());
    assert!((tel["reels_mm"][2].as_f64().unwrap() - before).abs() < 0.01, "nothing moved");
    let r = ask(&mut a, json!({"type": "jog", "what": "grow"}), 6.0).await;
    assert_eq!(r["type"], "ack", "the controller still commands: {r}");
    // Steering a body of no length is the device's to refuse (its side-arc
    // limit), in one line.
    let r = ask(&mut a, json!({"type": "jog", "what": "right"}), 7.0).await;
    assert!(r["message"].as_str().unwrap().contains("refused it as unsafe"), "{r}");
    t.stop().await.unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_controller_that_goes_quiet_loses_control_and_the_robot_stops() {
    let log = std::env::temp_dir().join(format!("vine-terminal-quiet-{}.mcap", std::process::id()));
    let t = Terminal::start(Options { log: Some(log.clone()), ..options("127.0.0.1:0") }).await.unwrap();
    let (mut a, mut b) = (connect(t.addr, None).await, connect(t.addr, None).await);
    take(&mut a).await;
    // Grow with heartbeats for a while, then go quiet (the socket stays
    // open: a frozen tab).
    let t0 = Instant::now();
    let mut i = 0.0;
    while t0.elapsed() < Duration::from_millis(600) {
        send(&mut a, json!({"type": "jog", "what": "grow", "id": i})).await;
        send(&mut a, json!({"type": "heartbeat", "t": i})).await;
        i += 1.0;
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
    let quiet = Instant::now();
    loop {
        let c = next(&mut b, "control").await;
        if c["controller"].is_null() {
            break;
        }
    }
    let waited = quiet.elapsed();
    assert!(waited >= Duration::from_millis(900) && waited < Duration::from_millis(2500), "{waited:?}");
    // Stopped: the main reel no longer moves.
    tokio::time::sleep(Duration::from_millis(300)).await;
    let x = main_reel(&mut b).await;
    tokio::time::sleep(Duration::from_millis(400)).await;
    let y = main_reel(&mut b).await;
    assert!(x > 1.0, "it had grown: {x} mm");
    assert!((y - x).abs() < 0.05, "stopped: {x} -> {y} mm");
    // B may now take control at once.
    take(&mut b).await;
    drop((a, b));
    t.stop().await.unwrap();
    // Every command and frame went to the log, as with `vine run`.
    let bytes = std::fs::read(&log).unwrap();
    let info = vine_host::log::info(&bytes).unwrap();
    assert!(info.complete);
    let count = |topic: &str| info.topics.get(topic).copied().unwrap_or(0);
    assert!(count("/vine/command") >= 6, "{:?}", info.topics);
    assert!(count("/vine/telemetry") >= 100, "{:?}", info.topics);
    let (msgs, _) = vine_host::log::read_log(&bytes).unwrap();
    let events: Vec<String> = msgs.iter().filter(|m| m.topic == "/vine/event").map(|m| m.json.to_string()).collect();
    assert!(events.iter().any(|e| e.contains("Jog")), "{events:?}");
    assert!(events.iter().any(|e| e.contains("ControllerLost")), "{events:?}");
    let _ = std::fs::remove_file(&log);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn reset_sim_puts_the_simulated_robot_back_at_the_base() {
    let t = Terminal::start(options("127.0.0.1:0")).await.unwrap();
    let mut a = connect(t.addr, None).await;
    take(&mut a).await;
    for i in 0..6 {
        let r = ask(&mut a, json!({"type": "jog", "what": "grow"}), 10.0 + i as f64).await;
        assert_eq!(r["type"], "ack", "{r}");
        tokio::time::sleep(Duration::from_millis(90)).await;
    }
    tokio::time::sleep(Duration::from_millis(400)).await;
    assert!(main_reel(&mut a).await > 1.0);
    let r = ask(&mut a, json!({"type": "reset_sim"}), 30.0).await;
    assert_eq!(r["type"], "ack", "{r}");
    tokio::time::sleep(Duration::from_millis(200)).await;
    let tel = next(&mut a, "telemetry").await;
    assert!(tel["reels_mm"][2].as_f64().unwrap() < 0.01, "{tel}");
    assert!(tel["t_s"].as_f64().unwrap() < 1.0, "the device clock starts again: {tel}");
    assert_ne!(tel["state"], "offline");
    t.stop().await.unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_serial_device_is_driven_the_same_way() {
    // The simulated robot served on a pseudo-terminal, as `vine sim-device
    // --pty` does: the terminal opens its path as a board's USB port.
    use std::sync::Arc;
    use std::sync::atomic::{AtomicBool, Ordering};
    let mut pty = vine_sim::pty::Pty::open().unwrap();
    let path = pty.path().to_string();
    let stop = Arc::new(AtomicBool::new(false));
    let flag = stop.clone();
    let server = std::thread::spawn(move || {
        let mut dev = vine_sim::SimDevice::new(&RobotParams::ucsb2021()).unwrap();
        vine_sim::pty::serve(&mut pty, &mut dev, 1.0, &flag)
    });
    let device = DeviceSpec::Serial { path, baud: vine_host::link::DEFAULT_BAUD };
    let t = Terminal::start(Options { device, ..options("127.0.0.1:0") }).await.unwrap();
    let mut a = connect(t.addr, None).await;
    assert_eq!(next(&mut a, "welcome").await["device"].as_str().unwrap().split(':').next(), Some("serial"));
    take(&mut a).await;
    let before = main_reel(&mut a).await;
    for i in 0..6 {
        let r = ask(&mut a, json!({"type": "jog", "what": "grow"}), 10.0 + i as f64).await;
        assert_eq!(r["type"], "ack", "{r}");
        tokio::time::sleep(Duration::from_millis(90)).await;
    }
    tokio::time::sleep(Duration::from_millis(400)).await;
    let after = main_reel(&mut a).await;
    assert!(after > before + 1.0, "the main reel paid out over the serial line: {before} -> {after} mm");
    let r = ask(&mut a, json!({"type": "reset_sim"}), 20.0).await;
    assert!(r["message"].as_str().unwrap().contains("not the simulated robot"), "{r}");
    let r = ask(&mut a, json!({"type": "estop"}), 21.0).await;
    assert_eq!(r["type"], "ack", "{r}");
    until_state(&mut a, "estopped").await;
    drop(a);
    t.stop().await.unwrap();
    stop.store(true, Ordering::Relaxed);
    server.join().unwrap().unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn control_is_never_handed_to_a_client_that_left() {
    let t = Terminal::start(options("127.0.0.1:0")).await.unwrap();
    let (mut a, mut b) = (connect(t.addr, None).await, connect(t.addr, None).await);
    take(&mut a).await;
    ask(&mut b, json!({"type": "take_control"}), 2.0).await;
    next(&mut a, "control_request").await;
    drop(b);
    tokio::time::sleep(Duration::from_millis(200)).await;
    let r = ask(&mut a, json!({"type": "answer_request", "allow": true}), 3.0).await;
    assert_eq!(r["type"], "error", "{r}");
    assert!(r["message"].as_str().unwrap().contains("has gone; you keep control"), "{r}");
    let r = ask(&mut a, json!({"type": "jog", "what": "grow"}), 4.0).await;
    assert_eq!(r["type"], "ack", "{r}");
    t.stop().await.unwrap();
}
