//! The terminal's HTTP side against slow and greedy clients: request heads
//! that never finish, connections that say nothing, a head that trickles
//! in, an over-long head, more connections than one address or the
//! terminal may hold. Meanwhile the controller's socket carries on and the
//! robot answers it.
//!
//! The clients come from several loopback addresses (127.0.0.2, ...), as
//! machines on a lab network would; Linux routes all of 127/8 to loopback.

use std::net::SocketAddr;
use std::sync::Arc;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::{Duration, Instant};

use futures_util::stream::SplitStream;
use futures_util::{SinkExt, StreamExt};
use serde_json::{Value, json};
use tokio::io::{AsyncReadExt, AsyncWriteExt};
use tokio::net::{TcpSocket, TcpStream};
use tokio::sync::mpsc;
use tokio::task::JoinHandle;
use tokio_tungstenite::WebSocketStream;
use tokio_tungstenite::tungstenite::Message;
use vine_host::link::DeviceSpec;
use vine_model::{RobotParams, Scene};
use vine_terminal::server::{HEAD_TIMEOUT, MAX_CONNECTIONS, MAX_HEAD, MAX_PER_ADDRESS};
use vine_terminal::{Options, Terminal};

type Ws = WebSocketStream<TcpStream>;

/// How long past [`HEAD_TIMEOUT`] a test waits for a connection to be
/// closed before calling it held (a guard against hangs, not a timing).
const GUARD: Duration = Duration::from_secs(10);

fn options() -> Options {
    Options {
        robot: RobotParams::ucsb2021(),
        scene: Scene::built_in("free").unwrap(),
        scene_name: "free".into(),
        device: DeviceSpec::Sim,
        listen: "127.0.0.1:0".parse().unwrap(),
        token: None,
        allow_watch: false,
        log: None,
        sim_speed: 1.0,
        force: false,
        unhomed: false,
    }
}

/// A TCP connection to the terminal from the loopback address `127.0.0.{host}`.
async fn tcp_from(host: u8, to: SocketAddr) -> TcpStream {
    let s = TcpSocket::new_v4().unwrap();
    s.bind(SocketAddr::from(([127, 0, 0, host], 0))).unwrap();
    s.connect(to).await.unwrap()
}

/// Everything the server sends until it closes the connection (end of
/// stream or a reset).
async fn until_closed(mut s: TcpStream) -> Vec<u8> {
    let mut out = Vec::new();
    let mut buf = [0u8; 4096];
    loop {
        match s.read(&mut buf).await {
            Ok(0) | Err(_) => return out,
            Ok(n) => out.extend_from_slice(&buf[..n]),
        }
    }
}

/// `n` connections from `127.0.0.{host}`, each sending half a request line
/// and then nothing; each task ends when the server closes its connection,
/// and counts it in `closed`.
async fn half_requests(host: u8, to: SocketAddr, n: usize, closed: &Arc<AtomicUsize>) -> Vec<JoinHandle<Vec<u8>>> {
    let mut tasks = Vec::new();
    for _ in 0..n {
        let mut s = tcp_from(host, to).await;
        // A refused connection may already be reset: the write may fail.
        let _ = s.write_all(b"GET / HTT").await;
        let c = closed.clone();
        tasks.push(tokio::spawn(async move {
            let got = until_closed(s).await;
            c.fetch_add(1, Ordering::SeqCst);
            got
        }));
    }
    tasks
}

/// Waits until `closed` reaches `want` (or `within` passes): the count.
async fn count_reaches(closed: &AtomicUsize, want: usize, within: Duration) -> usize {
    let end = Instant::now() + within;
    while closed.load(Ordering::SeqCst) < want && Instant::now() < end {
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
    closed.load(Ordering::SeqCst)
}

/// Every task of `tasks` ends within `within` (the server closed them all).
async fn all_closed(tasks: Vec<JoinHandle<Vec<u8>>>, within: Duration) -> Vec<Vec<u8>> {
    let n = tasks.len();
    let all = futures_util::future::join_all(tasks);
    let got = tokio::time::timeout(within, all)
        .await
        .unwrap_or_else(|_| panic!("{n} connections that never finished a request were still open after {within:?}"));
    got.into_iter().map(|r| r.unwrap()).collect()
}

/// `GET path` from `127.0.0.{host}` with `Connection: close`: the status
/// (0 when the server closed the connection without one) and the body.
async fn get(host: u8, to: SocketAddr, path: &str) -> (u16, String) {
    let mut s = tcp_from(host, to).await;
    let _ =
        s.write_all(format!("GET {path} HTTP/1.1\r\nHost: 127.0.0.1\r\nConnection: close\r\n\r\n").as_bytes()).await;
    let got = tokio::time::timeout(Duration::from_secs(5), until_closed(s)).await.expect("an answer within 5 s");
    let text = String::from_utf8_lossy(&got).to_string();
    let status = text.split_whitespace().nth(1).and_then(|c| c.parse().ok()).unwrap_or(0);
    (status, text)
}

/// A client as the page is one: a socket from `127.0.0.{host}` that sends a
/// heartbeat every 250 ms whatever the test is doing.
struct Page {
    out: mpsc::UnboundedSender<Message>,
    inp: SplitStream<Ws>,
    tasks: [JoinHandle<()>; 2],
}

impl Drop for Page {
    fn drop(&mut self) {
        for t in &self.tasks {
            t.abort();
        }
    }
}

async fn page(host: u8, to: SocketAddr, token: &str) -> Page {
    let tcp = tcp_from(host, to).await;
    let url = format!("ws://127.0.0.1:{}/ws?token={token}", to.port());
    let ws: Ws = tokio_tungstenite::client_async(url, tcp).await.expect("the WebSocket opens").0;
    let (mut sink, inp) = ws.split();
    let (out, mut queue) = mpsc::unbounded_channel::<Message>();
    let writer = tokio::spawn(async move {
        while let Some(m) = queue.recv().await {
            if sink.send(m).await.is_err() {
                break;
            }
        }
    });
    let beat = out.clone();
    let heartbeat = tokio::spawn(async move {
        let mut t = 0.0;
        while beat.send(Message::Text(json!({"type": "heartbeat", "t": t}).to_string().into())).is_ok() {
            tokio::time::sleep(Duration::from_millis(250)).await;
            t += 250.0;
        }
    });
    Page { out, inp, tasks: [writer, heartbeat] }
}

impl Page {
    /// The next message of `kind` (others skipped), within 5 s.
    async fn next(&mut self, kind: &str) -> Value {
        let end = Instant::now() + Duration::from_secs(5);
        loop {
            let left = end.saturating_duration_since(Instant::now());
            let m = tokio::time::timeout(left, self.inp.next())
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

    /// The reply (ack or error) to `v` sent with `id`.
    async fn ask(&mut self, mut v: Value, id: f64) -> Value {
        v["id"] = json!(id);
        self.out.send(Message::Text(v.to_string().into())).expect("sends");
        let end = Instant::now() + Duration::from_secs(5);
        loop {
            let left = end.saturating_duration_since(Instant::now());
            let m = tokio::time::timeout(left, self.inp.next()).await.expect("a reply within 5 s").expect("open");
            if let Message::Text(t) = m.expect("msg") {
                let r: Value = serde_json::from_str(t.as_str()).unwrap();
                if (r["type"] == "ack" || r["type"] == "error") && r["id"] == json!(id) {
                    return r;
                }
            }
        }
    }

    /// This client still commands the robot: jogs are acknowledged, the
    /// main reel pays out, and the telemetry names it as controller.
    async fn still_in_control(&mut self, id: &Value, first_id: f64) {
        let before = self.next("telemetry").await["reels_mm"][2].as_f64().unwrap();
        for i in 0..5 {
            let r = self.ask(json!({"type": "jog", "what": "grow"}), first_id + i as f64).await;
            assert_eq!(r["type"], "ack", "{r}");
            tokio::time::sleep(Duration::from_millis(80)).await;
        }
        tokio::time::sleep(Duration::from_millis(300)).await;
        let tel = self.next("telemetry").await;
        assert_eq!(&tel["controller"], id, "{tel}");
        let after = tel["reels_mm"][2].as_f64().unwrap();
        assert!(after > before + 1.0, "the main reel paid out: {before} -> {after} mm");
    }
}

/// A controller from 127.0.0.1: its page and its client id.
async fn controller(to: SocketAddr, token: &str) -> (Page, Value) {
    let mut p = page(1, to, token).await;
    let id = p.next("welcome").await["client"].clone();
    let r = p.ask(json!({"type": "take_control"}), 1.0).await;
    assert_eq!(r["type"], "ack", "{r}");
    (p, id)
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn half_requests_are_closed_and_one_address_cannot_crowd_out_another() {
    let t = Terminal::start(options()).await.unwrap();
    let (mut ctl, ctl_id) = controller(t.addr, &t.token).await;
    // More half requests from 127.0.0.1 than one address may hold: the
    // controller's socket is one of its connections, the next
    // MAX_PER_ADDRESS - 1 are held (waiting for the rest of their request
    // line), the others closed at once.
    let closed = Arc::new(AtomicUsize::new(0));
    let n = MAX_PER_ADDRESS + 8;
    let opened = Instant::now();
    let tasks = half_requests(1, t.addr, n, &closed).await;
    let refused = n - (MAX_PER_ADDRESS - 1);
    let got = count_reaches(&closed, refused, Duration::from_secs(3)).await;
    assert_eq!(got, refused, "closed at once of {n} ({:?} after opening)", opened.elapsed());
    // Meanwhile: another connection from 127.0.0.1 is refused at once;
    // 127.0.0.2 gets the page and a socket; the controller drives the robot.
    let (status, text) = get(1, t.addr, "/").await;
    assert!(status == 0 || status == 503, "refused: {text}");
    if status == 503 {
        assert!(text.contains(&format!("{MAX_PER_ADDRESS} connections open")), "{text}");
    }
    let (status, body) = get(2, t.addr, "/").await;
    assert_eq!(status, 200, "{body}");
    assert!(body.contains("<canvas"), "the page");
    let mut other = page(2, t.addr, &t.token).await;
    assert_eq!(other.next("welcome").await["controller"], ctl_id);
    other.next("telemetry").await;
    ctl.still_in_control(&ctl_id, 10.0).await;
    assert!(opened.elapsed() < HEAD_TIMEOUT, "the checks above ran while the half requests were held");
    // Every half request is closed by the head timeout; none got a page.
    for got in all_closed(tasks, HEAD_TIMEOUT + GUARD).await {
        assert!(!String::from_utf8_lossy(&got).contains(" 200 "), "{}", String::from_utf8_lossy(&got));
    }
    // Their slots are free again.
    assert_eq!(get(1, t.addr, "/").await.0, 200);
    ctl.still_in_control(&ctl_id, 20.0).await;
    other.next("telemetry").await;
    t.stop().await.unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn connections_over_the_cap_are_refused_at_once_and_the_controller_carries_on() {
    let t = Terminal::start(options()).await.unwrap();
    let (mut ctl, ctl_id) = controller(t.addr, &t.token).await;
    // Half requests from 127.0.0.2, .3, ..., MAX_PER_ADDRESS each, until
    // more than the terminal serves: the controller holds one slot, the
    // first MAX_CONNECTIONS - 1 half requests the rest.
    let closed = Arc::new(AtomicUsize::new(0));
    let hosts = (MAX_CONNECTIONS + 8).div_ceil(MAX_PER_ADDRESS);
    let opened = Instant::now();
    let mut tasks = Vec::new();
    for h in 0..hosts {
        tasks.extend(half_requests(2 + h as u8, t.addr, MAX_PER_ADDRESS, &closed).await);
    }
    let refused = tasks.len() - (MAX_CONNECTIONS - 1);
    let got = count_reaches(&closed, refused, Duration::from_secs(3)).await;
    assert_eq!(got, refused, "closed at once of {} ({:?} after opening)", tasks.len(), opened.elapsed());
    // A newcomer from yet another address is refused at once too, with
    // the reason when it can still read it.
    let newcomer = 2 + hosts as u8;
    let (status, text) = get(newcomer, t.addr, "/").await;
    assert!(status == 0 || status == 503, "refused: {text}");
    if status == 503 {
        assert!(text.contains(&format!("{MAX_CONNECTIONS} connections open")), "{text}");
    }
    // The controller drives the robot meanwhile.
    ctl.still_in_control(&ctl_id, 10.0).await;
    assert!(opened.elapsed() < HEAD_TIMEOUT, "the checks above ran while the half requests were held");
    all_closed(tasks, HEAD_TIMEOUT + GUARD).await;
    assert_eq!(get(newcomer, t.addr, "/").await.0, 200);
    ctl.still_in_control(&ctl_id, 20.0).await;
    t.stop().await.unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn silent_kept_alive_and_trickling_connections_are_closed() {
    let t = Terminal::start(options()).await.unwrap();
    let to = t.addr;
    // One that sends nothing at all.
    let silent = tokio::spawn(until_closed(tcp_from(1, to).await));
    // One that gets the page on a kept-alive connection, then says nothing.
    let mut kept = tcp_from(1, to).await;
    kept.write_all(b"GET / HTTP/1.1\r\nHost: 127.0.0.1\r\n\r\n").await.unwrap();
    let mut head = Vec::new();
    while !head.ends_with(b"\r\n\r\n") {
        let mut b = [0u8; 1];
        assert_eq!(kept.read(&mut b).await.unwrap(), 1, "the response head");
        head.push(b[0]);
    }
    let head = String::from_utf8(head).unwrap();
    assert!(head.starts_with("HTTP/1.1 200 "), "{head}");
    let len: usize = head
        .lines()
        .find_map(|l| l.to_ascii_lowercase().strip_prefix("content-length: ").map(|v| v.trim().parse().unwrap()))
        .expect("a content length");
    let mut body = vec![0u8; len];
    kept.read_exact(&mut body).await.unwrap();
    let kept = tokio::spawn(until_closed(kept));
    // One whose head trickles in, a byte every 200 ms, and never ends: the
    // timeout counts from the start of the head, not from the last byte.
    let trickle = tokio::spawn(async move {
        let mut s = tcp_from(1, to).await;
        s.write_all(b"GET / HTTP/1.1\r\nHost: 127.0.0.1\r\nX-Slow: ").await.unwrap();
        let (mut r, mut w) = s.into_split();
        let writer = tokio::spawn(async move {
            while w.write_all(b"a").await.is_ok() {
                tokio::time::sleep(Duration::from_millis(200)).await;
            }
        });
        let mut buf = [0u8; 1024];
        while let Ok(n) = r.read(&mut buf).await {
            if n == 0 {
                break;
            }
        }
        writer.abort();
        Vec::new()
    });
    let got = all_closed(vec![silent, kept, trickle], HEAD_TIMEOUT + GUARD).await;
    assert!(got[0].is_empty() && got[1].is_empty(), "closed without a response");
    t.stop().await.unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_request_head_over_the_limit_gets_431() {
    let t = Terminal::start(options()).await.unwrap();
    let to = t.addr;
    let ask = |pad: usize| async move {
        let mut s = tcp_from(1, to).await;
        let req =
            format!("GET / HTTP/1.1\r\nHost: 127.0.0.1\r\nX-Pad: {}\r\nConnection: close\r\n\r\n", "a".repeat(pad));
        let _ = s.write_all(req.as_bytes()).await;
        let got = tokio::time::timeout(Duration::from_secs(5), until_closed(s)).await.expect("an answer within 5 s");
        String::from_utf8_lossy(&got).split_whitespace().nth(1).map(str::to_string).unwrap_or_default()
    };
    assert_eq!(ask(MAX_HEAD / 2).await, "200");
    assert_eq!(ask(MAX_HEAD).await, "431");
    t.stop().await.unwrap();
}
