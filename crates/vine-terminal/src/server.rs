//! The HTTP and WebSocket server: the page, the roles, the checks, and the
//! fan-out of telemetry and run events (docs/terminal.md).

use std::collections::HashMap;
use std::net::{IpAddr, SocketAddr};
use std::pin::Pin;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex, mpsc as std_mpsc};
use std::task::{Context, Poll};
use std::time::{Duration, Instant};

use axum::Router;
use axum::extract::ws::{CloseFrame, Message, WebSocket, WebSocketUpgrade, close_code};
use axum::extract::{Query, State};
use axum::http::{HeaderMap, StatusCode, header};
use axum::response::{IntoResponse, Response};
use axum::routing::get;
use futures_util::{SinkExt, StreamExt};
use serde_json::json;
use tokio::io::{AsyncRead, AsyncWrite, ReadBuf};
use tokio::net::{TcpListener, TcpStream};
use tokio::sync::{broadcast, mpsc, oneshot, watch};
use vine_host::log::body_points;
use vine_host::plan_file::{PlanFile, arcs};
use vine_model::{Pose, RobotParams, Scene, Segment, TendonDisplacement};

use crate::device::{DevCmd, Flags, Request, View};
use crate::protocol::{self, ClientMsg, HARD_LIMIT, PoseMm};

/// The page and its assets, in the binary.
const INDEX: &str = include_str!("../assets/index.html");
const APP_JS: &str = include_str!("../assets/app.js");
const STYLE: &str = include_str!("../assets/style.css");

/// Every client sends a heartbeat this often (ms).
pub const HEARTBEAT_MS: u64 = 250;
/// A controller silent this long loses control and the robot stops.
pub const CONTROL_TIMEOUT: Duration = Duration::from_millis(1000);
/// An unanswered request for control lapses (refused) after this.
pub const REQUEST_TIMEOUT: Duration = Duration::from_secs(10);
/// Telemetry goes out this often.
pub const TELEMETRY_EVERY: Duration = Duration::from_millis(50);
/// No telemetry from the device for this long: "offline".
pub const OFFLINE_AFTER: Duration = Duration::from_millis(500);
/// Messages queued for one client before telemetry to it is dropped (a
/// slow client never holds the others up or grows memory).
const QUEUE: usize = 64;

/// A request's head (request line and headers) must arrive complete within
/// this of the connection opening, or of the end of the previous response
/// on a kept-alive connection: a connection that sends half a request, or
/// nothing, or trickles its head in byte by byte, is closed after it.
pub const HEAD_TIMEOUT: Duration = Duration::from_secs(5);
/// The longest request head read (bytes); a longer one gets 431 and the
/// connection is closed. Browsers send well under 2 KiB here.
pub const MAX_HEAD: usize = 16 * 1024;
/// Connections open at once, HTTP and WebSocket alike; one more is answered
/// 503 and closed at once, unread.
pub const MAX_CONNECTIONS: usize = 64;
/// Connections open at once from one address (a browser opens up to six,
/// plus a socket per tab), so one machine cannot take every slot.
pub const MAX_PER_ADDRESS: usize = 16;
/// How long a closing socket waits for its close frame to go out and for
/// the client's answer to it.
const CLOSE_WAIT: Duration = Duration::from_secs(1);

/// What the server needs to know.
pub struct Config {
    /// The robot.
    pub robot: RobotParams,
    /// The scene (obstacles, base) plans are made in.
    pub scene: Scene,
    /// Its name.
    pub scene_name: String,
    /// `sim` or `serial:PATH`.
    pub device: String,
    /// The token a client gives in the address (`?token=`): every
    /// script's way in, and the page's off loopback.
    pub token: String,
    /// Clients without the token (or the page's cookie) may watch.
    pub allow_watch: bool,
    /// The address listened on: a loopback one serves the page without
    /// the token, to clients that name it by a loopback host.
    pub listen: SocketAddr,
    /// The device's reels by name, in the order of `reels_mm`.
    pub reels: Vec<&'static str>,
    /// The largest jog of an unhomed reel (m): the most one press moves it.
    pub unhomed_jog_max: f64,
}

struct Client {
    tx: mpsc::Sender<String>,
    authed: bool,
    last_seen: Instant,
}

#[derive(Default)]
struct Roles {
    clients: HashMap<u64, Client>,
    controller: Option<u64>,
    /// (who asks, since when, the id of its `take_control`).
    request: Option<(u64, Instant, Option<f64>)>,
}

/// What the server remembers of plan runs.
#[derive(Default)]
struct RunMemory {
    /// The plan last executed (its `plan` message) and who ran it.
    plan: Option<serde_json::Value>,
    by: Option<u64>,
    /// The step the run going on is at, of how many.
    step: Option<u64>,
    of: Option<u64>,
    /// How the last run ended: its `run` event (done, failed, aborted)
    /// with the step and client, and when.
    last: Option<serde_json::Value>,
}

/// The server's state.
pub struct App {
    cfg: Config,
    roles: Mutex<Roles>,
    dev: Mutex<std_mpsc::Sender<Request>>,
    flags: Arc<Flags>,
    view: watch::Receiver<Arc<View>>,
    events: broadcast::Sender<String>,
    next_id: AtomicU64,
    /// Each client's last plan: the file a run executes and the `plan`
    /// message it was sent as.
    plans: Mutex<HashMap<u64, (PlanFile, serde_json::Value)>>,
    /// The run going on and the last one's end, for a page that loads
    /// (or reloads) later.
    runs: Mutex<RunMemory>,
    /// Set when the terminal closes: the background duties end.
    pub closed: std::sync::atomic::AtomicBool,
    /// True once the terminal stops: the listener stops accepting, kept-alive
    /// connections close, and every socket gets a close frame.
    closing: watch::Sender<bool>,
    /// The connections open now.
    gate: Arc<Gate>,
    /// The session cookie's value: made at start, set by every page load
    /// the page's rules allow, and never shown to a script (HttpOnly).
    secret: String,
}

impl App {
    /// The state for `cfg`, sending device requests to `dev`.
    pub fn new(
        cfg: Config,
        dev: std_mpsc::Sender<Request>,
        flags: Arc<Flags>,
        view: watch::Receiver<Arc<View>>,
        events: broadcast::Sender<String>,
    ) -> Result<Arc<Self>, String> {
        let secret = new_token()?;
        Ok(Arc::new(App {
            cfg,
            roles: Mutex::new(Roles::default()),
            dev: Mutex::new(dev),
            flags,
            view,
            events,
            next_id: AtomicU64::new(1),
            plans: Mutex::new(HashMap::new()),
            runs: Mutex::new(RunMemory::default()),
            closed: std::sync::atomic::AtomicBool::new(false),
            closing: watch::channel(false).0,
            gate: Arc::new(Gate::default()),
            secret,
        }))
    }

    /// Stop: no new connections, the kept-alive ones closed, a close frame
    /// (1001, "the terminal is stopping") to every socket, the background
    /// duties ended; [`App::all_closed`] tells when the connections are gone.
    pub fn close(&self) {
        self.closed.store(true, Ordering::Relaxed);
        self.closing.send_replace(true);
    }

    /// Waits until no connection is open, at most `within`: whether none is.
    pub async fn all_closed(&self, within: Duration) -> bool {
        let mut open = self.gate.open.subscribe();
        tokio::time::timeout(within, open.wait_for(|&n| n == 0)).await.is_ok()
    }

    fn runs(&self) -> std::sync::MutexGuard<'_, RunMemory> {
        self.runs.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// A run event as the run memory keeps it: the last step seen, and the
    /// end (done, failed, aborted) with the step it ended at.
    fn remember_run(&self, text: &str) {
        let Ok(v) = serde_json::from_str::<serde_json::Value>(text) else {
            return;
        };
        let mut runs = self.runs();
        match v["event"].as_str() {
            Some("step") => {
                runs.step = v["step"].as_u64();
                runs.of = v["of"].as_u64();
            }
            Some("done" | "failed" | "aborted") => {
                let mut end = v.clone();
                end["step"] = json!(runs.step);
                end["of"] = json!(runs.of);
                end["by"] = json!(runs.by);
                end["ended_unix_ms"] = json!(
                    std::time::SystemTime::now()
                        .duration_since(std::time::UNIX_EPOCH)
                        .map_or(0, |d| d.as_millis() as u64)
                );
                runs.last = Some(end);
                runs.step = None;
                runs.of = None;
            }
            _ => {}
        }
    }

    fn roles(&self) -> std::sync::MutexGuard<'_, Roles> {
        self.roles.lock().unwrap_or_else(|e| e.into_inner())
    }

    fn token_ok(&self, q: &HashMap<String, String>) -> bool {
        q.get("token").is_some_and(|given| same(given.as_bytes(), self.cfg.token.as_bytes()))
    }

    /// The session cookie's name: one per port, since a browser keeps one
    /// set of cookies per host name whatever the port.
    fn cookie_name(&self) -> String {
        format!("vine_session_{}", self.cfg.listen.port())
    }

    /// Whether the request carries this terminal's session cookie.
    fn cookie_ok(&self, headers: &HeaderMap) -> bool {
        let name = self.cookie_name();
        headers
            .get_all(header::COOKIE)
            .iter()
            .filter_map(|v| v.to_str().ok())
            .flat_map(|v| v.split(';'))
            .filter_map(|c| c.trim().split_once('='))
            .any(|(k, v)| k == name && same(v.as_bytes(), self.secret.as_bytes()))
    }

    /// The `Set-Cookie` value a page load gives.
    fn set_cookie(&self) -> String {
        format!("{}={}; Path=/; HttpOnly; SameSite=Strict", self.cookie_name(), self.secret)
    }

    /// Whether the request's `Host` is one this terminal answers to: any
    /// off loopback (the token guards it there), a loopback name on a
    /// loopback listener, so a page that makes its own name resolve to
    /// this computer (DNS rebinding) gets no page, cookie or socket.
    fn host_ok(&self, headers: &HeaderMap) -> Result<(), String> {
        if needs_token(&self.cfg.listen) {
            return Ok(());
        }
        let host = headers.get(header::HOST).and_then(|h| h.to_str().ok()).unwrap_or("");
        if loopback_host(host) {
            Ok(())
        } else {
            Err(format!(
                "host {}: this terminal listens on {} and answers only to a loopback name (127.0.0.1, localhost, [::1])",
                vine_model::error::Quoted(host),
                self.cfg.listen
            ))
        }
    }

    /// Send `text` to one client (dropped if its queue is full).
    fn send_to(&self, id: u64, text: String) {
        if let Some(c) = self.roles().clients.get(&id) {
            let _ = c.tx.try_send(text);
        }
    }

    fn broadcast(&self, text: &str) {
        for c in self.roles().clients.values() {
            let _ = c.tx.try_send(text.to_string());
        }
    }

    fn broadcast_control(&self) {
        let r = self.roles();
        for (&id, c) in &r.clients {
            let you = if r.controller == Some(id) { "controller" } else { "watcher" };
            let _ = c.tx.try_send(json!({"type": "control", "controller": r.controller, "you": you}).to_string());
        }
    }

    /// Ask the device thread; the answer, or why not.
    async fn ask(&self, client: u64, cmd: DevCmd, id: Option<f64>) -> Result<String, String> {
        let (tx, rx) = oneshot::channel();
        let req = Request { cmd, client, id, reply: Some(tx) };
        self.dev
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .send(req)
            .map_err(|_| "the device thread has stopped".to_string())?;
        rx.await.map_err(|_| "the device thread has stopped".to_string())?
    }

    fn tell(&self, client: u64, cmd: DevCmd) {
        let req = Request { cmd, client, id: None, reply: None };
        let _ = self.dev.lock().unwrap_or_else(|e| e.into_inner()).send(req);
    }

    /// Control is free (the holder left or went quiet): the robot stops.
    fn free_control(&self, holder: u64, why: &str) {
        {
            let mut r = self.roles();
            if r.controller != Some(holder) {
                return;
            }
            r.controller = None;
            r.request = None;
        }
        if self.flags.running.load(Ordering::Relaxed) {
            self.flags.stop_run(format!("client {holder} {why}"));
        }
        self.tell(holder, DevCmd::ControllerLost);
        self.broadcast(&json!({"type": "error", "id": null, "message": format!("client {holder} {why}: control is free and the robot was told to stop")}).to_string());
        self.broadcast_control();
    }
}

/// Constant-time equality of two byte strings (a token check that does not
/// say how much of a guess was right by how long it took).
fn same(a: &[u8], b: &[u8]) -> bool {
    if a.len() != b.len() {
        return false;
    }
    a.iter().zip(b).fold(0u8, |acc, (x, y)| acc | (x ^ y)) == 0
}

/// A fresh token: 128 random bits, hex.
pub fn new_token() -> Result<String, String> {
    let mut b = [0u8; 16];
    getrandom::fill(&mut b).map_err(|e| format!("no randomness for a token: {e}"))?;
    Ok(b.iter().map(|x| format!("{x:02x}")).collect())
}

/// The routes.
pub fn router(app: Arc<App>) -> Router {
    Router::new()
        .route("/", get(index))
        .route("/app.js", get(|| async { ([(header::CONTENT_TYPE, "text/javascript; charset=utf-8")], APP_JS) }))
        .route("/style.css", get(|| async { ([(header::CONTENT_TYPE, "text/css; charset=utf-8")], STYLE) }))
        .route("/ws", get(ws))
        .with_state(app)
}

async fn index(State(app): State<Arc<App>>, Query(q): Query<HashMap<String, String>>, headers: HeaderMap) -> Response {
    if let Err(why) = app.host_ok(&headers) {
        return (StatusCode::FORBIDDEN, format!("{why}\n")).into_response();
    }
    // On loopback anyone at this computer may load the page; elsewhere
    // only with the token (or, with --allow-watch, to watch, cookieless).
    let trusted = !needs_token(&app.cfg.listen) || app.token_ok(&q);
    if !trusted && !app.cfg.allow_watch {
        return (
            StatusCode::UNAUTHORIZED,
            "token required: open the address vine terminal printed (it ends in ?token=...)\n",
        )
            .into_response();
    }
    let mut r = (
        [
            (header::CONTENT_TYPE, "text/html; charset=utf-8"),
            (header::CACHE_CONTROL, "no-store"),
            // No other page may frame this one (and have a person click
            // its buttons through a disguise), nor learn the token from
            // a referrer.
            (header::X_FRAME_OPTIONS, "DENY"),
            (header::CONTENT_SECURITY_POLICY, "frame-ancestors 'none'"),
            (header::REFERRER_POLICY, "no-referrer"),
        ],
        INDEX,
    )
        .into_response();
    if trusted && let Ok(v) = axum::http::HeaderValue::from_str(&app.set_cookie()) {
        r.headers_mut().insert(header::SET_COOKIE, v);
    }
    r
}

/// Whether `host` (a `Host` header: name and port) names this computer's
/// loopback interface.
fn loopback_host(host: &str) -> bool {
    let name = match host.strip_prefix('[') {
        Some(rest) => rest.split_once(']').map_or("", |(n, _)| n),
        None => host.rsplit_once(':').map_or(host, |(n, _)| n),
    };
    name.eq_ignore_ascii_case("localhost") || name.parse::<IpAddr>().is_ok_and(|ip| ip.is_loopback())
}

/// Whether a WebSocket's `Origin` is the page's own: the scheme http or
/// https and the very host and port the request was sent to. A missing
/// Origin is a client that is not a browser (a script): no other page
/// can be behind it.
fn origin_ok(headers: &HeaderMap) -> Result<(), String> {
    let Some(origin) = headers.get(header::ORIGIN) else {
        return Ok(());
    };
    let origin = origin.to_str().unwrap_or("");
    let host = headers.get(header::HOST).and_then(|h| h.to_str().ok()).unwrap_or("");
    let page = origin.strip_prefix("http://").or_else(|| origin.strip_prefix("https://"));
    if page.is_some_and(|p| !host.is_empty() && p.eq_ignore_ascii_case(host)) {
        Ok(())
    } else {
        Err(format!(
            "origin {}: the socket opens only from this terminal's own page (http://{}); nothing was done",
            vine_model::error::Quoted(origin),
            vine_model::error::Clean(host)
        ))
    }
}

async fn ws(
    State(app): State<Arc<App>>,
    Query(q): Query<HashMap<String, String>>,
    headers: HeaderMap,
    up: WebSocketUpgrade,
) -> Response {
    if let Err(why) = app.host_ok(&headers).and_then(|()| origin_ok(&headers)) {
        return (StatusCode::FORBIDDEN, format!("{why}\n")).into_response();
    }
    let authed = app.token_ok(&q) || app.cookie_ok(&headers);
    if !authed && !app.cfg.allow_watch {
        return (
            StatusCode::UNAUTHORIZED,
            "token required: give ?token=TOKEN (vine terminal prints it), or open the socket from the page, \
             which holds the session cookie\n",
        )
            .into_response();
    }
    up.max_message_size(HARD_LIMIT)
        .max_frame_size(HARD_LIMIT)
        .on_upgrade(move |s| client(app, s, authed))
        .into_response()
}

fn welcome(app: &App, id: u64, authed: bool) -> String {
    let c = &app.cfg;
    let p = &c.robot;
    let l = vine_host::run::limits_of(p);
    // Polylines in mm: a segment's two ends, a closed outline otherwise.
    let obstacles: Vec<Vec<[f64; 2]>> = c
        .scene
        .obstacles
        .iter()
        .map(|o| {
            let edges = o.edges();
            let mut pts: Vec<[f64; 2]> = edges.iter().map(|(a, _)| [a.x * 1e3, a.y * 1e3]).collect();
            if let Some((_, b)) = edges.last() {
                pts.push([b.x * 1e3, b.y * 1e3]);
            }
            pts
        })
        .collect();
    let run = {
        let runs = app.runs();
        let running = app.flags.running.load(Ordering::Relaxed);
        json!({"plan": if running { runs.plan.clone() } else { None }, "by": if running { runs.by } else { None },
               "last": runs.last})
    };
    let r = app.roles();
    json!({
        "type": "welcome", "client": id, "run": run,
        "role": if r.controller == Some(id) { "controller" } else { "watcher" },
        "can_control": authed, "controller": r.controller, "device": c.device,
        "robot": {"name": p.name, "max_length_mm": p.max_length * 1e3, "diameter_mm": p.body_diameter * 1e3},
        "reels": c.reels,
        "scene": {"name": c.scene_name, "base": PoseMm::of(c.scene.base), "obstacles": obstacles},
        "limits": {
            "main_max_kpa": l.main_pressure_max_pa as f64 / 1e3,
            "locking_max_kpa": l.locking_pressure_max_pa as f64 / 1e3,
            "growth_threshold_kpa": l.growth_threshold_pa as f64 / 1e3,
            "grow_kpa": p.grow_pressure / 1e3, "hold_kpa": p.hold_pressure / 1e3,
            "locking_kpa": p.max_locking_pressure / 1e3,
            "unhomed_jog_mm": c.unhomed_jog_max * 1e3,
        },
        "heartbeat_ms": HEARTBEAT_MS, "control_timeout_ms": CONTROL_TIMEOUT.as_millis() as u64,
        "jog_ms": (crate::device::JOG_S * 1e3) as u64,
    })
    .to_string()
}

/// How a socket ends: a last message and a close frame for the client, or
/// nothing (it went away, or closed itself and the library answers).
#[derive(Default)]
struct Ending {
    /// An `error` message sent just before the close frame.
    error: Option<String>,
    /// Our close frame.
    frame: Option<CloseFrame>,
    /// Read on until the client answers the close frame (not after a
    /// message too big to read: its rest is never read).
    await_answer: bool,
}

impl Ending {
    /// `reason` (one line) as a last `error` and in the close frame.
    fn close(code: u16, reason: String) -> Self {
        let message = format!("{reason}; nothing was done, and the socket is closed");
        let error = json!({"type": "error", "id": null, "message": message}).to_string();
        let reason = cut(&reason, 123);
        Ending { error: Some(error), frame: Some(CloseFrame { code, reason: reason.into() }), await_answer: false }
    }
}

/// At most `max` bytes of `text`, cut at a character boundary (a close
/// frame's reason has room for 123).
fn cut(text: &str, max: usize) -> String {
    let mut end = text.len().min(max);
    while !text.is_char_boundary(end) {
        end -= 1;
    }
    text[..end].to_string()
}

/// How a socket that could not be read further ends: a close frame saying
/// why (1009 for a message over [`HARD_LIMIT`], 1007 for text that is not
/// UTF-8, 1002 for a broken frame), or nothing when the client has gone.
fn ending_of(e: &axum::Error) -> Ending {
    use tungstenite::error::{CapacityError, Error as WsError, ProtocolError};
    let Some(ws) = std::error::Error::source(e).and_then(|s| s.downcast_ref::<WsError>()) else {
        return Ending::close(
            close_code::ERROR,
            format!("the socket failed: {}", vine_model::error::Clean(&e.to_string())),
        );
    };
    match ws {
        WsError::Capacity(CapacityError::MessageTooLong { size, max_size }) => {
            Ending::close(close_code::SIZE, format!("a message of {size} bytes is over the {max_size}-byte limit"))
        }
        WsError::Utf8(_) => Ending::close(close_code::INVALID, "a text message that is not UTF-8".into()),
        WsError::Protocol(ProtocolError::ResetWithoutClosingHandshake)
        | WsError::ConnectionClosed
        | WsError::AlreadyClosed
        | WsError::Io(_) => Ending::default(),
        WsError::Protocol(p) => Ending::close(close_code::PROTOCOL, format!("a broken WebSocket frame: {p}")),
        other => Ending::close(close_code::ERROR, format!("the socket failed: {other}")),
    }
}

async fn client(app: Arc<App>, socket: WebSocket, authed: bool) {
    let id = app.next_id.fetch_add(1, Ordering::Relaxed);
    let (tx, mut rx) = mpsc::channel::<String>(QUEUE);
    app.roles().clients.insert(id, Client { tx: tx.clone(), authed, last_seen: Instant::now() });
    let _ = tx.try_send(welcome(&app, id, authed));
    let (mut sink, mut stream) = socket.split();
    let (end_tx, mut end_rx) = oneshot::channel::<Ending>();
    let mut writer = tokio::spawn(async move {
        let end = loop {
            tokio::select! {
                biased;
                end = &mut end_rx => break end.unwrap_or_default(),
                text = rx.recv() => match text {
                    Some(text) => {
                        if sink.send(Message::Text(text.into())).await.is_err() {
                            return;
                        }
                    }
                    None => break Ending::default(),
                },
            }
        };
        // The last word and the close frame (or the answer to the client's),
        // bounded: a client that reads nothing gets nothing more.
        let _ = tokio::time::timeout(CLOSE_WAIT, async {
            if let Some(text) = end.error {
                sink.send(Message::Text(text.into())).await?;
            }
            if let Some(frame) = end.frame {
                sink.send(Message::Close(Some(frame))).await?;
            }
            sink.close().await
        })
        .await;
    });
    let mut closing = app.closing.subscribe();
    let end = loop {
        let next = tokio::select! {
            next = stream.next() => next,
            _ = stopping(&mut closing) => break Ending {
                error: None,
                frame: Some(CloseFrame { code: close_code::AWAY, reason: "the terminal is stopping".into() }),
                await_answer: true,
            },
        };
        let msg = match next {
            None => break Ending::default(),
            Some(Err(e)) => break ending_of(&e),
            Some(Ok(msg)) => msg,
        };
        if let Some(c) = app.roles().clients.get_mut(&id) {
            c.last_seen = Instant::now();
        }
        match msg {
            Message::Text(t) => on_text(&app, id, authed, t.as_str()).await,
            Message::Binary(b) => app.send_to(
                id,
                json!({"type": "error", "id": null, "message": format!("a binary message of {} bytes: this API takes JSON text; nothing was done", b.len())}).to_string(),
            ),
            Message::Close(_) => break Ending::default(),
            Message::Ping(_) | Message::Pong(_) => {}
        }
    };
    app.roles().clients.remove(&id);
    app.free_control(id, "disconnected");
    let await_answer = end.await_answer;
    let _ = end_tx.send(end);
    if await_answer {
        let _ = tokio::time::timeout(CLOSE_WAIT, async { while let Some(Ok(_)) = stream.next().await {} }).await;
    }
    if tokio::time::timeout(CLOSE_WAIT, &mut writer).await.is_err() {
        writer.abort();
    }
}

fn reply(app: &App, id: u64, mid: Option<f64>, r: Result<String, String>) {
    let text = match r {
        Ok(what) => json!({"type": "ack", "id": mid, "what": what}),
        Err(message) => json!({"type": "error", "id": mid, "message": message}),
    };
    app.send_to(id, text.to_string());
}

async fn on_text(app: &Arc<App>, id: u64, authed: bool, text: &str) {
    let msg = match protocol::parse(text) {
        Ok(m) => m,
        Err(e) => return reply(app, id, protocol::id_of(text), Err(e)),
    };
    let mid = msg.id();
    let name = msg.name();
    if !authed && !matches!(msg, ClientMsg::Heartbeat { .. }) {
        return reply(app, id, mid, Err(format!("{name}: this connection has no token, so it may only watch")));
    }
    if msg.needs_control() && app.roles().controller != Some(id) {
        return reply(
            app,
            id,
            mid,
            Err(format!("{name}: only the controller may command the robot; take control first")),
        );
    }
    let running = app.flags.running.load(Ordering::Relaxed);
    let busy = || Err(format!("{name}: a plan is running; pause or abort it first"));
    let r: Result<String, String> = match msg {
        ClientMsg::Heartbeat { t, .. } => {
            return app.send_to(id, json!({"type": "heartbeat_ack", "t": t}).to_string());
        }
        ClientMsg::TakeControl { .. } => return take_control(app, id, mid),
        ClientMsg::ReleaseControl { .. } => {
            app.free_control(id, "released control");
            Ok("released".into())
        }
        ClientMsg::AnswerRequest { allow, .. } => answer(app, id, allow),
        ClientMsg::Estop { .. } => {
            // Anyone may stop the robot; a run ends first.
            if running {
                app.flags.stop_run(format!("e-stop from client {id}"));
            }
            app.ask(id, DevCmd::EStop, mid).await
        }
        ClientMsg::Stop { .. } if running => {
            app.flags.stop_run(format!("stop from client {id}"));
            Ok("the run is stopping".into())
        }
        ClientMsg::Jog { .. }
        | ClientMsg::ClearFault { .. }
        | ClientMsg::Lock { .. }
        | ClientMsg::Unlock { .. }
        | ClientMsg::SetPressure { .. }
        | ClientMsg::ResetSim { .. }
        | ClientMsg::Home { .. }
        | ClientMsg::Execute { .. }
            if running =>
        {
            busy()
        }
        ClientMsg::Jog { what, .. } => app.ask(id, DevCmd::Jog(what), mid).await,
        ClientMsg::Stop { .. } => app.ask(id, DevCmd::Stop, mid).await,
        ClientMsg::ClearFault { .. } => app.ask(id, DevCmd::ClearFault, mid).await,
        ClientMsg::Lock { .. } => app.ask(id, DevCmd::Lock, mid).await,
        ClientMsg::Unlock { .. } => app.ask(id, DevCmd::Unlock, mid).await,
        ClientMsg::SetPressure { which, kpa, .. } => app.ask(id, DevCmd::SetPressure(which, kpa * 1e3), mid).await,
        ClientMsg::Home { reel, .. } => match app.cfg.reels.iter().position(|n| *n == reel) {
            Some(i) => app.ask(id, DevCmd::Home(i), mid).await,
            None => Err(format!(
                "home: reel {}: expected one of {}; nothing was done",
                vine_model::error::Quoted(&reel),
                app.cfg.reels.join(", ")
            )),
        },
        ClientMsg::ResetSim { .. } => {
            if app.cfg.device != "sim" {
                Err("reset_sim: the device is not the simulated robot".into())
            } else {
                app.ask(id, DevCmd::ResetSim, mid).await
            }
        }
        ClientMsg::Plan { x_mm, y_mm, phi_deg, max_locks, .. } => {
            let app2 = app.clone();
            let target = Pose::new(x_mm * 1e-3, y_mm * 1e-3, phi_deg.to_radians());
            let out = tokio::task::spawn_blocking(move || plan(&app2, id, target, max_locks)).await;
            let mut v =
                out.unwrap_or_else(|e| json!({"type": "error", "message": format!("plan: the planner failed: {e}")}));
            v["id"] = json!(mid);
            return app.send_to(id, v.to_string());
        }
        ClientMsg::Execute { .. } => {
            let Some((file, shown)) = app.plans.lock().unwrap_or_else(|e| e.into_inner()).get(&id).cloned() else {
                return reply(app, id, mid, Err("execute: no plan to run; plan to a target first".into()));
            };
            {
                let mut runs = app.runs();
                runs.plan = Some(shown);
                runs.by = Some(id);
            }
            // The answer comes when the run ends; the socket stays free for
            // pause and abort meanwhile.
            let app2 = app.clone();
            app.flags.running.store(true, Ordering::Relaxed);
            tokio::spawn(async move {
                let r = app2.ask(id, DevCmd::Execute(Box::new(file)), mid).await;
                app2.flags.running.store(false, Ordering::Relaxed);
                reply(&app2, id, mid, r);
            });
            return;
        }
        ClientMsg::Pause { .. } | ClientMsg::Resume { .. } | ClientMsg::Abort { .. } if !running => {
            Err(format!("{name}: no plan is running"))
        }
        ClientMsg::Pause { .. } => {
            app.flags.pause.store(true, Ordering::Relaxed);
            Ok("pausing after the current step".into())
        }
        ClientMsg::Resume { .. } => {
            app.flags.pause.store(false, Ordering::Relaxed);
            Ok("resuming".into())
        }
        ClientMsg::Abort { .. } => {
            app.flags.stop_run(format!("abort from client {id}"));
            Ok("aborting: the robot is told to stop".into())
        }
    };
    reply(app, id, mid, r);
}

fn take_control(app: &App, id: u64, mid: Option<f64>) {
    let granted = {
        let mut r = app.roles();
        if !r.clients.get(&id).is_some_and(|c| c.authed) {
            None
        } else {
            match r.controller {
                Some(h) if h == id => Some(true),
                None => {
                    r.controller = Some(id);
                    r.request = None;
                    Some(true)
                }
                Some(h) => {
                    if let Some(c) = r.clients.get(&h) {
                        let _ = c.tx.try_send(json!({"type": "control_request", "from": id}).to_string());
                    }
                    r.request = Some((id, Instant::now(), mid));
                    Some(false)
                }
            }
        }
    };
    match granted {
        None => reply(app, id, mid, Err("take_control: this connection has no token, so it may only watch".into())),
        Some(true) => {
            reply(app, id, mid, Ok("you have control".into()));
            app.broadcast_control();
        }
        // Still waiting: the ack says so, and `control` or `error` ends it.
        Some(false) => app.send_to(
            id,
            json!({"type": "ack", "id": mid, "what": "asked the controller; waiting for its answer", "pending": true})
                .to_string(),
        ),
    }
}

fn answer(app: &App, id: u64, allow: bool) -> Result<String, String> {
    let from = {
        let mut r = app.roles();
        let Some((from, _, asked)) = r.request.take() else {
            return Err("answer_request: nobody is asking for control".into());
        };
        if !r.clients.contains_key(&from) {
            return Err(format!("answer_request: client {from} has gone; you keep control"));
        }
        if allow {
            r.controller = Some(from);
        }
        (from, asked)
    };
    let (from, asked) = from;
    if allow {
        app.tell(id, DevCmd::Stop);
        app.broadcast_control();
        Ok(format!("control handed to client {from}"))
    } else {
        app.send_to(
            from,
            json!({"type": "error", "id": asked, "message": format!("take_control: client {id} keeps control (refused)")})
                .to_string(),
        );
        Ok("refused".into())
    }
}

/// The planner's answer, as the page draws it.
fn plan(app: &App, id: u64, target: Pose, max_locks: u32) -> serde_json::Value {
    let c = &app.cfg;
    let req = vine_plan::PlanRequest { target, tol_position: 0.002, tol_heading: 2f64.to_radians(), max_locks };
    let p = match vine_plan::plan(&c.robot, &c.scene, &req, &vine_plan::PlanOptions::default()) {
        Ok(p) => p,
        Err(e) => return json!({"type": "error", "message": format!("plan: {e}")}),
    };
    let (base, r) = (c.scene.base, c.robot.tendon_offset);
    let draw = |segs: &[Segment]| -> Vec<[f64; 2]> {
        body_points(base, &arcs(segs, r)).into_iter().map(|(x, y)| [x * 1e3, y * 1e3]).collect()
    };
    let segs: Vec<Segment> = p
        .segments
        .iter()
        .map(|s| Segment::new(s.material_length_m, TendonDisplacement { a: s.tendon_a_m, b: s.tendon_b_m }))
        .collect();
    if let Some(f) = &p.failure {
        app.plans.lock().unwrap_or_else(|e| e.into_inner()).remove(&id);
        return json!({
            "type": "plan", "ok": false, "message": f.message, "target": PoseMm::of(target),
            "nearest": f.nearest.map(|n| json!({"x_mm": n.pose.x_m * 1e3, "y_mm": n.pose.y_m * 1e3, "phi_deg": n.pose.phi_deg})),
            // The nearest pose's shape (none without a nearest pose).
            "body": if f.nearest_segments.is_empty() { Vec::new() } else { draw(&f.nearest_segments) },
        });
    }
    let text = match serde_json::to_string(&p) {
        Ok(t) => t,
        Err(e) => return json!({"type": "error", "message": format!("plan: {e}")}),
    };
    let file = match PlanFile::parse(&text, "the terminal's plan") {
        Ok(f) => f,
        Err(e) => return json!({"type": "error", "message": e.to_string()}),
    };
    let steps: Vec<serde_json::Value> = file
        .steps
        .iter()
        .map(|s| {
            json!({"index": s.index, "action": s.action, "note": s.note, "duration_s": s.duration_s,
                   "body": draw(&s.segments())})
        })
        .collect();
    let tip = p.tip.map(|t| json!({"x_mm": t.x_m * 1e3, "y_mm": t.y_m * 1e3, "phi_deg": t.phi_deg}));
    let err = p.tip_error.map(|e| e.position_m * 1e3);
    let message = format!(
        "planned: {} steps, {} lock(s), {:.1} s, tip error {:.2} mm",
        steps.len(),
        p.locks,
        p.total_time_s,
        err.unwrap_or(0.0)
    );
    let shown = json!({"type": "plan", "ok": true, "message": message, "target": PoseMm::of(target), "tip": tip,
           "tip_error_mm": err, "steps": steps, "body": draw(&segs)});
    app.plans.lock().unwrap_or_else(|e| e.into_inner()).insert(id, (file, shown.clone()));
    shown
}

/// The background duties: telemetry to everyone, run events to everyone,
/// control freed from a silent holder, requests that lapse.
pub fn spawn_duties(app: Arc<App>) {
    let a = app.clone();
    tokio::spawn(async move {
        let mut tick = tokio::time::interval(TELEMETRY_EVERY);
        tick.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Skip);
        let mut view = a.view.clone();
        let mut sent_applied = None;
        while !a.closed.load(Ordering::Relaxed) {
            // Every 50 ms, and at once when the device has applied another
            // command, so a press shows its effect without waiting a tick.
            let ticked = tokio::select! {
                _ = tick.tick() => true,
                changed = view.changed() => {
                    if changed.is_err() {
                        break;
                    }
                    false
                }
            };
            let v = view.borrow_and_update().clone();
            if !ticked && v.applied == sent_applied {
                continue;
            }
            sent_applied = v.applied;
            let age = v.at.map(|t| t.elapsed());
            let mut j = serde_json::to_value(&*v).unwrap_or_else(|_| json!({}));
            j["type"] = json!("telemetry");
            j["age_ms"] = json!(age.map(|d| d.as_millis() as u64));
            if age.is_none_or(|d| d > OFFLINE_AFTER) {
                j["state"] = json!("offline");
                j["certain"] = json!(false);
                let why = match age {
                    Some(d) => {
                        format!("offline: no telemetry for {} ms; the body is drawn as last reported", d.as_millis())
                    }
                    None => "offline: no telemetry from the device yet".to_string(),
                };
                if let Some(list) = j["uncertain"].as_array_mut() {
                    list.retain(|r| !r.as_str().is_some_and(|r| r.starts_with("offline")));
                    list.insert(0, json!(why));
                }
            }
            j["link"] = json!(if age.is_some_and(|d| d <= OFFLINE_AFTER) { "ok" } else { "no telemetry" });
            j["controller"] = json!(a.roles().controller);
            a.broadcast(&j.to_string());
            // Control freed from a silent holder; a request that lapsed.
            let (silent, lapsed) = {
                let r = a.roles();
                let silent =
                    r.controller.filter(|h| r.clients.get(h).is_none_or(|c| c.last_seen.elapsed() > CONTROL_TIMEOUT));
                let lapsed =
                    r.request.filter(|(_, since, _)| since.elapsed() > REQUEST_TIMEOUT).map(|(f, _, asked)| (f, asked));
                (silent, lapsed)
            };
            if let Some(h) = silent {
                a.free_control(h, "sent no heartbeat for a second");
            }
            if let Some((f, asked)) = lapsed {
                a.roles().request = None;
                a.send_to(
                    f,
                    json!({"type": "error", "id": asked, "message": "take_control: the controller did not answer within 10 s (refused)"})
                        .to_string(),
                );
            }
        }
    });
    let mut events = app.events.subscribe();
    tokio::spawn(async move {
        let mut tick = tokio::time::interval(Duration::from_millis(100));
        while !app.closed.load(Ordering::Relaxed) {
            tokio::select! {
                e = events.recv() => match e {
                    Ok(text) => {
                        app.remember_run(&text);
                        app.broadcast(&text);
                    }
                    Err(broadcast::error::RecvError::Lagged(_)) => continue,
                    Err(broadcast::error::RecvError::Closed) => break,
                },
                _ = tick.tick() => {}
            }
        }
    });
}

/// Whether the page on `addr` needs the token: on any address but
/// loopback (the socket always needs the token or the page's cookie).
pub fn needs_token(addr: &SocketAddr) -> bool {
    !addr.ip().is_loopback()
}

/// The connections open now, in all and by address, against
/// [`MAX_CONNECTIONS`] and [`MAX_PER_ADDRESS`].
#[derive(Default)]
struct Gate {
    by_address: Mutex<HashMap<IpAddr, usize>>,
    /// How many are open (watched by [`App::all_closed`]).
    open: watch::Sender<usize>,
}

/// One admitted connection's place; given back when dropped.
struct Slot {
    gate: Arc<Gate>,
    address: IpAddr,
}

impl Gate {
    /// A place for a connection from `address`, or the one-line reason
    /// there is none.
    fn admit(self: &Arc<Self>, address: IpAddr) -> Result<Slot, String> {
        let mut by = self.by_address.lock().unwrap_or_else(|e| e.into_inner());
        let total = *self.open.borrow();
        if total >= MAX_CONNECTIONS {
            return Err(format!(
                "the terminal has {MAX_CONNECTIONS} connections open, the most it serves at once; try again shortly"
            ));
        }
        let mine = by.entry(address).or_insert(0);
        if *mine >= MAX_PER_ADDRESS {
            return Err(format!(
                "{address} has {MAX_PER_ADDRESS} connections open to the terminal, the most one address may; \
                 close some and try again"
            ));
        }
        *mine += 1;
        self.open.send_replace(total + 1);
        Ok(Slot { gate: self.clone(), address })
    }
}

impl Drop for Slot {
    fn drop(&mut self) {
        let mut by = self.gate.by_address.lock().unwrap_or_else(|e| e.into_inner());
        if let Some(n) = by.get_mut(&self.address) {
            *n -= 1;
            if *n == 0 {
                by.remove(&self.address);
            }
        }
        self.gate.open.send_modify(|n| *n -= 1);
    }
}

/// An admitted TCP connection: its slot goes with it, through the HTTP
/// requests and into the WebSocket it may become, and is given back when
/// the connection is dropped.
struct Counted {
    tcp: TcpStream,
    _slot: Slot,
}

impl AsyncRead for Counted {
    fn poll_read(mut self: Pin<&mut Self>, cx: &mut Context<'_>, buf: &mut ReadBuf<'_>) -> Poll<std::io::Result<()>> {
        Pin::new(&mut self.tcp).poll_read(cx, buf)
    }
}

impl AsyncWrite for Counted {
    fn poll_write(mut self: Pin<&mut Self>, cx: &mut Context<'_>, buf: &[u8]) -> Poll<std::io::Result<usize>> {
        Pin::new(&mut self.tcp).poll_write(cx, buf)
    }

    fn poll_write_vectored(
        mut self: Pin<&mut Self>,
        cx: &mut Context<'_>,
        bufs: &[std::io::IoSlice<'_>],
    ) -> Poll<std::io::Result<usize>> {
        Pin::new(&mut self.tcp).poll_write_vectored(cx, bufs)
    }

    fn is_write_vectored(&self) -> bool {
        self.tcp.is_write_vectored()
    }

    fn poll_flush(mut self: Pin<&mut Self>, cx: &mut Context<'_>) -> Poll<std::io::Result<()>> {
        Pin::new(&mut self.tcp).poll_flush(cx)
    }

    fn poll_shutdown(mut self: Pin<&mut Self>, cx: &mut Context<'_>) -> Poll<std::io::Result<()>> {
        Pin::new(&mut self.tcp).poll_shutdown(cx)
    }
}

/// Serve `router` on `listener` until [`App::close`]: each connection
/// admitted against the caps (or answered 503 and closed), its request
/// heads bounded in time ([`HEAD_TIMEOUT`], which also closes a kept-alive
/// connection that sends nothing more) and size ([`MAX_HEAD`]). Returns once
/// every HTTP connection has ended (upgraded sockets close on their own).
pub async fn serve(app: Arc<App>, listener: TcpListener, router: Router) {
    let mut closing = app.closing.subscribe();
    let mut conns = tokio::task::JoinSet::new();
    loop {
        while conns.try_join_next().is_some() {}
        let (tcp, peer) = tokio::select! {
            r = listener.accept() => match r {
                Ok(x) => x,
                Err(e) => {
                    // A connection that failed before it was accepted is
                    // not the listener's problem; anything else (out of
                    // file descriptors) is retried after a pause, not spun on.
                    if !matches!(
                        e.kind(),
                        std::io::ErrorKind::ConnectionAborted | std::io::ErrorKind::ConnectionReset
                    ) {
                        tokio::time::sleep(Duration::from_millis(100)).await;
                    }
                    continue;
                }
            },
            _ = stopping(&mut closing) => break,
        };
        let slot = match app.gate.admit(peer.ip().to_canonical()) {
            Ok(s) => s,
            Err(why) => {
                refuse(&tcp, &why);
                continue;
            }
        };
        // No Nagle: a telemetry frame right after an ack would otherwise
        // wait for the page's delayed ACK (40 ms on Linux).
        let _ = tcp.set_nodelay(true);
        let io = hyper_util::rt::TokioIo::new(Counted { tcp, _slot: slot });
        let service = hyper_util::service::TowerToHyperService::new(router.clone());
        let mut closing = app.closing.subscribe();
        conns.spawn(async move {
            let conn = hyper::server::conn::http1::Builder::new()
                .timer(hyper_util::rt::TokioTimer::new())
                .header_read_timeout(HEAD_TIMEOUT)
                .max_buf_size(MAX_HEAD)
                .serve_connection(io, service)
                .with_upgrades();
            tokio::pin!(conn);
            tokio::select! {
                _ = conn.as_mut() => return,
                _ = stopping(&mut closing) => conn.as_mut().graceful_shutdown(),
            }
            // A response under way is finished; an idle connection ends now.
            let _ = conn.await;
        });
    }
    drop(listener);
    while conns.join_next().await.is_some() {}
}

/// Resolves once the terminal stops.
async fn stopping(closing: &mut watch::Receiver<bool>) {
    let _ = closing.wait_for(|&c| c).await;
}

/// Turn a connection away without reading it: a 503 with the reason if the
/// socket takes it at once (it always has room for so little), then closed.
fn refuse(tcp: &TcpStream, why: &str) {
    let body = format!("{why}\n");
    let text = format!(
        "HTTP/1.1 503 Service Unavailable\r\ncontent-type: text/plain; charset=utf-8\r\ncontent-length: {}\r\n\
         retry-after: 5\r\nconnection: close\r\n\r\n{body}",
        body.len()
    );
    let _ = tcp.try_write(text.as_bytes());
}
