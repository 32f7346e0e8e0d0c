//! The WebSocket API against the simulated robot, directly (no browser):
//! the token, the roles, bad messages, a silent controller, the log,
//! messages too big to read and frames no library sends (each ends in an
//! error reply or a close frame saying why), and the close frame every
//! client gets when the terminal stops.

use std::net::SocketAddr;
use std::time::{Duration, Instant};

use futures_util::{SinkExt, StreamExt};
use serde_json::{Value, json};
use tokio::net::TcpStream;
use tokio_tungstenite::connect_async;
use tokio_tungstenite::tungstenite::Message;
use vine_terminal::{Options, Terminal};

mod common;
use common::*;

/// An HTTP GET of `path`: the status code.
async fn http_status(addr: SocketAddr, path: &str) -> u16 {
    use tokio::io::{AsyncReadExt, AsyncWriteExt};
    let mut s = TcpStream::connect(("127.0.0.1", addr.port())).await.unwrap();
    s.write_all(format!("GET {path} HTTP/1.1\r\nHost: 127.0.0.1\r\nConnection: close\r\n\r\n").as_bytes())
        .await
        .unwrap();
    let mut out = Vec::new();
    s.read_to_end(&mut out).await.unwrap();
    let text = String::from_utf8_lossy(&out);
    text.split_whitespace().nth(1).and_then(|c| c.parse().ok()).expect("an HTTP status line")
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn off_loopback_nothing_moves_without_the_token() {
    let t = Terminal::start(options("0.0.0.0:0")).await.unwrap();
    let token = t.token.clone();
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

/// An HTTP GET of `path` with `Host: host`: the status and the head.
async fn http_get(addr: SocketAddr, path: &str, host: &str) -> (u16, String) {
    use tokio::io::{AsyncReadExt, AsyncWriteExt};
    let mut s = TcpStream::connect(("127.0.0.1", addr.port())).await.unwrap();
    s.write_all(format!("GET {path} HTTP/1.1\r\nHost: {host}\r\nConnection: close\r\n\r\n").as_bytes()).await.unwrap();
    let mut out = Vec::new();
    s.read_to_end(&mut out).await.unwrap();
    let text = String::from_utf8_lossy(&out).to_string();
    let head = text.split("\r\n\r\n").next().unwrap_or("").to_string();
    (head.split_whitespace().nth(1).and_then(|c| c.parse().ok()).expect("an HTTP status line"), head)
}

/// A WebSocket upgrade of `path` with these headers (beside the
/// upgrade's own): the socket, or the HTTP status it was refused with.
async fn upgrade(addr: SocketAddr, path: &str, headers: &[(&str, &str)]) -> Result<Ws, u16> {
    use tokio_tungstenite::tungstenite::client::IntoClientRequest;
    use tokio_tungstenite::tungstenite::http::{HeaderName, HeaderValue};
    let mut req = format!("ws://127.0.0.1:{}{path}", addr.port()).into_client_request().unwrap();
    for (k, v) in headers {
        req.headers_mut().insert(HeaderName::from_bytes(k.as_bytes()).unwrap(), HeaderValue::from_str(v).unwrap());
    }
    match connect_async(req).await {
        Ok((ws, _)) => Ok(ws),
        Err(tokio_tungstenite::tungstenite::Error::Http(r)) => Err(r.status().as_u16()),
        Err(e) => panic!("the upgrade failed with no HTTP answer: {e}"),
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn no_other_page_and_no_stranger_opens_the_socket_on_loopback() {
    let t = Terminal::start(options("127.0.0.1:0")).await.unwrap();
    let port = t.addr.port();
    let here = format!("127.0.0.1:{port}");
    // The page's load sets the session cookie: HttpOnly (no script reads
    // it), SameSite=Strict (no other site's request carries it), and the
    // page may not be framed.
    let (status, head) = http_get(t.addr, "/", &here).await;
    assert_eq!(status, 200, "{head}");
    let cookie_line = head
        .lines()
        .find_map(|l| l.strip_prefix("set-cookie: ").or_else(|| l.strip_prefix("Set-Cookie: ")))
        .unwrap_or_else(|| panic!("a session cookie: {head}"));
    assert!(cookie_line.contains("HttpOnly") && cookie_line.contains("SameSite=Strict"), "{cookie_line}");
    let cookie = cookie_line.split(';').next().unwrap().to_string();
    assert!(cookie.starts_with(&format!("vine_session_{port}=")) && cookie.len() > 40, "{cookie}");
    assert!(head.to_ascii_lowercase().contains("x-frame-options: deny"), "{head}");
    let own = format!("http://{here}");
    // No token and no cookie (a script, or a page that is not ours): 401.
    assert_eq!(upgrade(t.addr, "/ws", &[]).await.err(), Some(401));
    assert_eq!(upgrade(t.addr, "/ws", &[("Origin", &own)]).await.err(), Some(401));
    let wrong = format!("vine_session_{port}=0123456789abcdef0123456789abcdef");
    assert_eq!(upgrade(t.addr, "/ws", &[("Origin", &own), ("Cookie", &wrong)]).await.err(), Some(401));
    // A page served from another local port, or from localhost (whose
    // requests would carry the cookie: cookies ignore ports): 403, with
    // the cookie and even with the token.
    let with_token = format!("/ws?token={}", t.token);
    for foreign in ["http://127.0.0.1:1", "http://localhost:3000", "null", "http://127.0.0.1"] {
        assert_eq!(
            upgrade(t.addr, "/ws", &[("Origin", foreign), ("Cookie", &cookie)]).await.err(),
            Some(403),
            "{foreign}"
        );
        assert_eq!(upgrade(t.addr, &with_token, &[("Origin", foreign)]).await.err(), Some(403), "{foreign}");
    }
    // A page that made its own name point here (DNS rebinding) gets no
    // page, no cookie and no socket.
    let (status, head) = http_get(t.addr, "/", &format!("attacker.example:{port}")).await;
    assert_eq!(status, 403, "{head}");
    assert!(!head.to_ascii_lowercase().contains("set-cookie"), "{head}");
    let rebound = format!("http://attacker.example:{port}");
    let named = format!("attacker.example:{port}");
    let r = upgrade(t.addr, "/ws", &[("Origin", &rebound), ("Host", &named), ("Cookie", &cookie)]).await;
    assert_eq!(r.err(), Some(403));
    // Nothing of that moved the robot or took control. The page itself
    // (its origin and its cookie) controls and moves it; so does a script
    // with the token.
    let mut ws = upgrade(t.addr, "/ws", &[("Origin", &own), ("Cookie", &cookie)]).await.expect("the page's socket");
    let w = next(&mut ws, "welcome").await;
    assert_eq!(w["can_control"], true, "{w}");
    assert!(w["controller"].is_null(), "nobody took control: {w}");
    take(&mut ws).await;
    let before = main_reel(&mut ws).await;
    assert!(before.abs() < 0.01, "nothing moved: {before} mm");
    for i in 0..5 {
        let r = ask(&mut ws, json!({"type": "jog", "what": "grow"}), 10.0 + i as f64).await;
        assert_eq!(r["type"], "ack", "{r}");
        tokio::time::sleep(Duration::from_millis(80)).await;
    }
    tokio::time::sleep(Duration::from_millis(300)).await;
    assert!(main_reel(&mut ws).await > before + 1.0);
    let mut script = connect(t.addr, Some(&t.token)).await;
    assert_eq!(next(&mut script, "welcome").await["can_control"], true);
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
    assert!(!t.url().contains("token"), "the page on loopback needs no token: {}", t.url());
    let (mut a, mut b) = (connect(t.addr, Some(&t.token)).await, connect(t.addr, Some(&t.token)).await);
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
    assert_eq!(r["pending"], true, "the ack says the request is still open: {r}");
    let req = next(&mut a, "control_request").await;
    let b_id = req["from"].clone();
    assert_ne!(b_id, a_id);
    let r = ask(&mut a, json!({"type": "answer_request", "allow": false}), 21.0).await;
    assert_eq!(r["type"], "ack");
    let refused = next(&mut b, "error").await;
    assert!(refused["message"].as_str().unwrap().contains("refused"), "{refused}");
    assert_eq!(refused["id"], 20.0, "the refusal answers the request: {refused}");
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
    let (mut a, mut b) = (connect(t.addr, Some(&t.token)).await, connect(t.addr, Some(&t.token)).await);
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
    // A value the message check refuses is answered with the message's id.
    for (m, want) in [
        (json!({"type": "set_pressure", "which": "main", "kpa": -3}), "kpa = -3"),
        (json!({"type": "plan", "x_mm": 0, "y_mm": 300, "phi_deg": 0, "max_locks": 7}), "max_locks = 7"),
        (json!({"type": "jog", "what": "up"}), "unknown variant"),
    ] {
        let r = ask(&mut a, m, 41.0).await;
        assert_eq!(r["type"], "error", "{r}");
        assert!(r["message"].as_str().unwrap().contains(want), "{r}");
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
    let (mut a, mut b) = (connect(t.addr, Some(&t.token)).await, connect(t.addr, Some(&t.token)).await);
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
    let log = std::env::temp_dir().join(format!("vine-terminal-reset-{}.mcap", std::process::id()));
    let t = Terminal::start(Options { log: Some(log.clone()), ..options("127.0.0.1:0") }).await.unwrap();
    let mut a = connect(t.addr, Some(&t.token)).await;
    take(&mut a).await;
    for round in 0..2 {
        for i in 0..6 {
            let r = ask(&mut a, json!({"type": "jog", "what": "grow"}), 10.0 + i as f64).await;
            assert_eq!(r["type"], "ack", "{r}");
            tokio::time::sleep(Duration::from_millis(90)).await;
        }
        tokio::time::sleep(Duration::from_millis(400)).await;
        assert!(main_reel(&mut a).await > 1.0);
        let r = ask(&mut a, json!({"type": "reset_sim"}), 30.0 + round as f64).await;
        assert_eq!(r["type"], "ack", "{r}");
        tokio::time::sleep(Duration::from_millis(200)).await;
        let tel = next(&mut a, "telemetry").await;
        assert!(tel["reels_mm"][2].as_f64().unwrap() < 0.01, "{tel}");
        assert!(tel["t_s"].as_f64().unwrap() < 1.0, "the device clock starts again: {tel}");
        assert_ne!(tel["state"], "offline");
    }
    drop(a);
    t.stop().await.unwrap();
    // The log runs on one clock: no message is logged before the one
    // before it, across both resets, and each reset is an event.
    let (msgs, complete) = vine_host::log::read_log(&std::fs::read(&log).unwrap()).unwrap();
    assert!(complete);
    let back = msgs.windows(2).filter(|w| w[1].time_ns < w[0].time_ns).count();
    assert_eq!(back, 0, "log times that step back, of {} messages", msgs.len());
    let resets = msgs
        .iter()
        .filter(|m| m.topic == "/vine/event" && m.json.to_string().contains("the simulated robot was reset"))
        .count();
    assert_eq!(resets, 2, "each reset is an event");
    let _ = std::fs::remove_file(&log);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_serial_device_is_driven_the_same_way() {
    // The simulated robot served on a pseudo-terminal, as `vine sim-device
    // --pty` does: the terminal opens its path as a board's USB port.
    let dev = PtyDevice::start(vine_sim::SimOptions::default());
    let device = dev.spec();
    let t = Terminal::start(Options { device, ..options("127.0.0.1:0") }).await.unwrap();
    let mut a = connect(t.addr, Some(&t.token)).await;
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
    drop(dev);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn control_is_never_handed_to_a_client_that_left() {
    let t = Terminal::start(options("127.0.0.1:0")).await.unwrap();
    let (mut a, mut b) = (connect(t.addr, Some(&t.token)).await, connect(t.addr, Some(&t.token)).await);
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

/// A WebSocket opened by hand, to send frames no library would (a length
/// that lies, text that is not UTF-8).
struct Raw {
    tcp: TcpStream,
    buf: Vec<u8>,
}

async fn raw(addr: SocketAddr, token: &str) -> Raw {
    use tokio::io::{AsyncReadExt, AsyncWriteExt};
    let mut tcp = TcpStream::connect(("127.0.0.1", addr.port())).await.unwrap();
    tcp.write_all(
        format!(
            "GET /ws?token={token} HTTP/1.1\r\nHost: 127.0.0.1:{}\r\nUpgrade: websocket\r\nConnection: Upgrade\r\n\
             Sec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\nSec-WebSocket-Version: 13\r\n\r\n",
            addr.port()
        )
        .as_bytes(),
    )
    .await
    .unwrap();
    let mut buf = Vec::new();
    let head_end = loop {
        if let Some(i) = buf.windows(4).position(|w| w == b"\r\n\r\n") {
            break i + 4;
        }
        let mut b = [0u8; 4096];
        let n = tcp.read(&mut b).await.unwrap();
        assert!(n > 0, "closed during the upgrade");
        buf.extend_from_slice(&b[..n]);
    };
    assert!(buf.starts_with(b"HTTP/1.1 101 "), "{}", String::from_utf8_lossy(&buf));
    Raw { tcp, buf: buf.split_off(head_end) }
}

/// A client frame: `opcode`, final or not, its header saying `len` bytes
/// (whatever `payload` holds), masked with a zero key.
fn frame(fin: bool, opcode: u8, len: u64, payload: &[u8]) -> Vec<u8> {
    let mut f = vec![if fin { 0x80 } else { 0 } | opcode];
    match len {
        0..=125 => f.push(0x80 | len as u8),
        126..=0xffff => {
            f.push(0x80 | 126);
            f.extend_from_slice(&(len as u16).to_be_bytes());
        }
        _ => {
            f.push(0x80 | 127);
            f.extend_from_slice(&len.to_be_bytes());
        }
    }
    f.extend_from_slice(&[0; 4]);
    f.extend_from_slice(payload);
    f
}

impl Raw {
    async fn send(&mut self, bytes: &[u8]) {
        use tokio::io::AsyncWriteExt;
        self.tcp.write_all(bytes).await.expect("the server reads what was sent");
    }

    /// The server's frames until its close frame, within 5 s: the `error`
    /// messages before it, and its code and reason.
    async fn until_close(&mut self) -> (Vec<String>, u16, String) {
        use tokio::io::AsyncReadExt;
        let end = Instant::now() + Duration::from_secs(5);
        let mut errors = Vec::new();
        loop {
            // One whole frame at the front of the buffer (a server's frames
            // are not masked).
            let b = &self.buf;
            let whole = (b.len() >= 2).then(|| {
                let (len, at) = match b[1] & 0x7f {
                    126 if b.len() >= 4 => (u16::from_be_bytes([b[2], b[3]]) as usize, 4),
                    127 if b.len() >= 10 => (u64::from_be_bytes(b[2..10].try_into().unwrap()) as usize, 10),
                    126 | 127 => (usize::MAX, 0),
                    n => (n as usize, 2),
                };
                (len != usize::MAX && b.len() >= at + len).then(|| (b[0] & 0x0f, b[at..at + len].to_vec(), at + len))
            });
            if let Some(Some((opcode, payload, used))) = whole {
                self.buf.drain(..used);
                match opcode {
                    8 => {
                        assert!(payload.len() >= 2, "a close frame with a code");
                        let code = u16::from_be_bytes([payload[0], payload[1]]);
                        return (errors, code, String::from_utf8(payload[2..].to_vec()).expect("a UTF-8 reason"));
                    }
                    1 => {
                        let v: Value = serde_json::from_slice(&payload).expect("JSON");
                        if v["type"] == "error" {
                            errors.push(v["message"].as_str().unwrap().to_string());
                        }
                    }
                    _ => {}
                }
                continue;
            }
            let left = end.saturating_duration_since(Instant::now());
            let mut chunk = [0u8; 65536];
            let n = tokio::time::timeout(left, self.tcp.read(&mut chunk))
                .await
                .expect("a close frame within 5 s")
                .unwrap_or_else(|e| panic!("the connection failed without a close frame: {e}"));
            assert!(n > 0, "the connection ended without a close frame");
            self.buf.extend_from_slice(&chunk[..n]);
        }
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn every_oversized_message_gets_an_error_or_a_close_frame() {
    use tokio_tungstenite::tungstenite::protocol::frame::coding::CloseCode;
    use vine_terminal::protocol::HARD_LIMIT;
    let t = Terminal::start(options("127.0.0.1:0")).await.unwrap();
    let (mut a, mut b) = (connect(t.addr, Some(&t.token)).await, connect(t.addr, Some(&t.token)).await);
    take(&mut a).await;
    let a_id = next(&mut a, "control").await["controller"].clone();
    // At the limit: an error reply, and the socket carries on.
    for m in [Message::Text("x".repeat(HARD_LIMIT).into()), Message::Binary(vec![7u8; HARD_LIMIT].into())] {
        a.send(m).await.unwrap();
        let e = next(&mut a, "error").await;
        let text = e["message"].as_str().unwrap();
        assert!(
            text.contains("1048576 bytes is over the 16384-byte limit")
                || text.contains("a binary message of 1048576 bytes"),
            "{text}"
        );
    }
    let r = ask(&mut a, json!({"type": "jog", "what": "grow"}), 2.0).await;
    assert_eq!(r["type"], "ack", "{r}");
    // One byte over: too big to read. The controller gets an error and a
    // close frame, 1009, saying why; control is freed and the robot told to
    // stop, as when any controller leaves.
    let (mut sink, mut stream) = a.split();
    let sending = tokio::spawn(async move {
        let _ = sink.send(Message::Text("x".repeat(HARD_LIMIT + 1).into())).await;
        sink
    });
    let mut error = None;
    let close = loop {
        let m = tokio::time::timeout(Duration::from_secs(5), stream.next()).await.expect("an answer within 5 s");
        match m.expect("a close frame before the end").expect("a close frame, not a broken connection") {
            Message::Text(t) => {
                let v: Value = serde_json::from_str(t.as_str()).unwrap();
                if v["type"] == "error" {
                    error = Some(v["message"].as_str().unwrap().to_string());
                }
            }
            Message::Close(c) => break c.expect("a code and a reason"),
            _ => {}
        }
    };
    let over = format!("a message of {} bytes is over the {HARD_LIMIT}-byte limit", HARD_LIMIT + 1);
    assert_eq!(close.code, CloseCode::Size);
    assert_eq!(close.reason.as_str(), over);
    assert_eq!(error.as_deref(), Some(format!("{over}; nothing was done, and the socket is closed").as_str()));
    drop(sending);
    loop {
        let c = next(&mut b, "control").await;
        if c["controller"].is_null() {
            break;
        }
        assert_eq!(c["controller"], a_id);
    }
    // Frames no library sends, each on a socket of its own: a message in
    // two fragments that add up to more than the limit, a header that
    // claims 2^62 bytes (answered at once: nothing is buffered for it),
    // text that is not UTF-8.
    let half = vec![b'x'; HARD_LIMIT / 2 + 1];
    let cases: Vec<(Vec<u8>, u16, String)> = vec![
        (
            [frame(false, 1, half.len() as u64, &half), frame(true, 0, half.len() as u64, &half)].concat(),
            1009,
            format!("a message of {} bytes is over the {HARD_LIMIT}-byte limit", 2 * half.len()),
        ),
        (
            frame(true, 1, 1 << 62, &[]),
            1009,
            format!("a message of {} bytes is over the {HARD_LIMIT}-byte limit", 1u64 << 62),
        ),
        (frame(true, 1, 2, &[0xff, 0xfe]), 1007, "a text message that is not UTF-8".into()),
    ];
    for (bytes, want_code, want_reason) in cases {
        let mut r = raw(t.addr, &t.token).await;
        r.send(&bytes).await;
        let (errors, code, reason) = r.until_close().await;
        assert_eq!((code, reason.as_str()), (want_code, want_reason.as_str()));
        assert_eq!(
            errors.last().map(String::as_str),
            Some(format!("{want_reason}; nothing was done, and the socket is closed").as_str())
        );
    }
    // The watcher saw none of it and carries on.
    next(&mut b, "telemetry").await;
    t.stop().await.unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn stopping_the_terminal_sends_every_client_a_close_frame() {
    use tokio_tungstenite::tungstenite::protocol::frame::coding::CloseCode;
    let t = Terminal::start(options("127.0.0.1:0")).await.unwrap();
    let (mut a, mut b) = (connect(t.addr, Some(&t.token)).await, connect(t.addr, Some(&t.token)).await);
    take(&mut a).await;
    next(&mut b, "telemetry").await;
    let stopping = tokio::spawn(t.stop());
    for ws in [&mut a, &mut b] {
        let close = loop {
            let m = tokio::time::timeout(Duration::from_secs(5), ws.next()).await.expect("a close frame within 5 s");
            if let Message::Close(c) = m.expect("a close frame before the end").expect("not a broken connection") {
                break c.expect("a code and a reason");
            }
        };
        assert_eq!(close.code, CloseCode::Away);
        assert_eq!(close.reason.as_str(), "the terminal is stopping");
        // Reading on sends the answer; then the server ends the connection.
        let end = tokio::time::timeout(Duration::from_secs(5), ws.next()).await.expect("the end within 5 s");
        assert!(end.is_none() || end.is_some_and(|e| e.is_err()), "nothing after the close frame");
    }
    tokio::time::timeout(Duration::from_secs(10), stopping).await.expect("stops within 10 s").unwrap().unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn an_unreachable_plan_comes_with_the_nearest_pose_and_its_shape() {
    let t = Terminal::start(options("127.0.0.1:0")).await.unwrap();
    let mut a = connect(t.addr, Some(&t.token)).await;
    next(&mut a, "welcome").await;
    // 700 mm straight up: the robot is 600 mm long.
    send(&mut a, json!({"type": "plan", "x_mm": 0, "y_mm": 700, "phi_deg": 0, "max_locks": 1, "id": 3})).await;
    let p = next(&mut a, "plan").await;
    assert_eq!((p["id"].as_f64(), p["ok"].as_bool()), (Some(3.0), Some(false)), "{p}");
    assert!(p["message"].as_str().unwrap().starts_with("unreachable"), "{p}");
    let n = &p["nearest"];
    let (nx, ny) = (n["x_mm"].as_f64().unwrap(), n["y_mm"].as_f64().unwrap());
    let body = p["body"].as_array().unwrap();
    let pt = |v: &Value| (v[0].as_f64().unwrap(), v[1].as_f64().unwrap());
    assert!(body.len() > 2, "a shape, not the base twice: {p}");
    assert_eq!(pt(&body[0]), (0.0, 0.0), "from the base");
    let (ex, ey) = pt(body.last().unwrap());
    assert!((ex - nx).hypot(ey - ny) < 0.5, "the shape ends at the nearest pose: ({ex}, {ey}) vs ({nx}, {ny})");
    let length: f64 = body.windows(2).map(|w| (pt(&w[1]).0 - pt(&w[0]).0).hypot(pt(&w[1]).1 - pt(&w[0]).1)).sum();
    assert!(length > 500.0 && length <= 600.5, "as long as the robot reaches: {length} mm");
    t.stop().await.unwrap();
}

/// The largest distance between corresponding points of two bodies (mm);
/// infinite when they differ in length.
fn shape_change(a: &[(f64, f64)], b: &[(f64, f64)]) -> f64 {
    if a.len() != b.len() {
        return f64::INFINITY;
    }
    a.iter().zip(b).map(|(p, q)| (p.0 - q.0).hypot(p.1 - q.1)).fold(0.0, f64::max)
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn an_estop_keeps_the_locked_shape_and_draws_it_as_uncertain() {
    let t = Terminal::start(options("127.0.0.1:0")).await.unwrap();
    let mut a = connect(t.addr, Some(&t.token)).await;
    take(&mut a).await;
    jogs(&mut a, "grow", 25, 100.0).await;
    jogs(&mut a, "right", 10, 200.0).await;
    ask(&mut a, json!({"type": "stop"}), 300.0).await;
    let r = ask(&mut a, json!({"type": "lock"}), 301.0).await;
    assert_eq!(r["type"], "ack", "{r}");
    until(&mut a, "the lock held", |t| t["locked_held"] == true && t["certain"] == true).await;
    // The free part grows on from the lock, steered back: the body is no
    // longer one arc, so a redraw from the reels alone would change it.
    jogs(&mut a, "grow", 15, 400.0).await;
    jogs(&mut a, "left", 8, 500.0).await;
    ask(&mut a, json!({"type": "stop"}), 600.0).await;
    tokio::time::sleep(Duration::from_millis(400)).await;
    let held = next(&mut a, "telemetry").await;
    assert_eq!((&held["locked_held"], &held["certain"]), (&json!(true), &json!(true)), "{held}");
    let body = points(&held["body"]);
    let locked = points(&held["locked"]);
    assert!(locked.len() > 2 && body.len() >= locked.len(), "{held}");
    let bent = held["tip"]["phi_deg"].as_f64().unwrap();
    assert!(bent > 2.0, "a bent body, so a redraw from the reels would show: {held}");
    // E-stop: nothing moves, the shape stays; it is drawn as uncertain,
    // and the locked part as not held.
    let r = ask(&mut a, json!({"type": "estop"}), 302.0).await;
    assert_eq!(r["type"], "ack", "{r}");
    let stopped =
        until(&mut a, "e-stopped and vented", |t| t["state"] == "estopped" && t["locking_kpa"].as_f64().unwrap() < 2.0)
            .await;
    // The motors coast once e-stopped, so the pressure left while it vents
    // back-drives the tendons a little (the simulated plant models it:
    // 0.6 mm at the tip here); a body redrawn from the reels alone would
    // differ by centimetres.
    assert!(shape_change(&body, &points(&stopped["body"])) < 2.0, "the drawn body kept its shape: {stopped}");
    assert!(shape_change(&locked, &points(&stopped["locked"])) < 0.5, "the locked part too: {stopped}");
    assert_eq!(stopped["certain"], false, "{stopped}");
    assert_eq!(stopped["locked_held"], false, "{stopped}");
    let why = stopped["uncertain"].to_string();
    assert!(why.contains("e-stopped") && why.contains("lost its hold"), "{why}");
    // Cleared: still the same shape, still in doubt about the lock (it
    // was not held for a while), until unlocked.
    let r = ask(&mut a, json!({"type": "clear_fault"}), 303.0).await;
    assert_eq!(r["type"], "ack", "{r}");
    let cleared = until(&mut a, "cleared", |t| t["state"] != "estopped" && t["state"] != "fault").await;
    assert!(shape_change(&body, &points(&cleared["body"])) < 2.0, "{cleared}");
    assert_eq!(cleared["certain"], false, "{cleared}");
    assert!(cleared["uncertain"].to_string().contains("lost its hold"), "{cleared}");
    let r = ask(&mut a, json!({"type": "unlock"}), 304.0).await;
    assert_eq!(r["type"], "ack", "{r}");
    let free = until(&mut a, "unlocked and certain", |t| t["certain"] == true).await;
    assert!(free["locked"].as_array().unwrap().is_empty(), "{free}");
    t.stop().await.unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_page_that_loads_during_or_after_a_run_learns_of_it() {
    let t = Terminal::start(options("127.0.0.1:0")).await.unwrap();
    let mut a = connect(t.addr, Some(&t.token)).await;
    let w = next(&mut a, "welcome").await;
    assert!(w["run"]["plan"].is_null() && w["run"]["last"].is_null(), "{w}");
    take(&mut a).await;
    send(&mut a, json!({"type": "plan", "x_mm": 100, "y_mm": 350, "phi_deg": 30, "max_locks": 1, "id": 4})).await;
    let p = next(&mut a, "plan").await;
    assert_eq!(p["ok"], true, "{p}");
    send(&mut a, json!({"type": "execute", "id": 5})).await;
    let step = next(&mut a, "run").await;
    assert_eq!(step["event"], "step", "{step}");
    // A page loaded now (a reload) is told of the run and its plan.
    let mut b = connect(t.addr, Some(&t.token)).await;
    let w = next(&mut b, "welcome").await;
    assert_eq!(w["run"]["plan"]["steps"], p["steps"], "{w}");
    assert_eq!(w["run"]["by"], next(&mut a, "telemetry").await["controller"], "{w}");
    drop(b);
    let r = ask(&mut a, json!({"type": "abort"}), 6.0).await;
    assert_eq!(r["type"], "ack", "{r}");
    let end = loop {
        let e = next(&mut a, "run").await;
        if e["event"] != "step" && e["event"] != "reached" {
            break e;
        }
    };
    assert_eq!(end["event"], "aborted", "{end}");
    // Loaded after it: the outcome and its reason, with the step it ended at.
    let mut c = connect(t.addr, Some(&t.token)).await;
    let w = next(&mut c, "welcome").await;
    let last = &w["run"]["last"];
    assert_eq!(last["event"], "aborted", "{w}");
    assert_eq!(last["message"], end["message"], "{w}");
    assert_eq!(last["of"], step["of"], "{w}");
    assert!(last["step"].is_u64() && last["ended_unix_ms"].as_u64().unwrap() > 1_600_000_000_000, "{w}");
    assert!(w["run"]["plan"].is_null(), "no run goes on: {w}");
    t.stop().await.unwrap();
}
