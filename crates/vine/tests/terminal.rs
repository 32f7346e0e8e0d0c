//! `vine terminal --device sim` driven in headless Chromium through
//! WebDriver, checked by what a person sees: the pixels of the screenshots.
//!
//! It needs Debian's `chromium` and `chromium-driver` (`.ci/run` installs
//! them). Where they are missing the test says so and passes without
//! running, except under CI (`CI` set), where it fails: CI must run it.
//! Nothing is ever installed or downloaded by the test.
//!
//! What a user does: on a laptop (1280x800), open the printed address,
//! take control, hold Grow with a finger and watch the body lengthen, steer
//! and let go (stop goes out within 100 ms of the release), lock, press the
//! E-STOP button and see the band turn red and the body turn uncertain in
//! place, plan to a target behind the overhead obstacle by touching and
//! dragging on the canvas, execute it, reload during the run (the page
//! warns first; the reloaded page tells that the run was aborted and why),
//! run it again to the end; meanwhile a phone (390x844, touch) watches,
//! reloads during a run and sees it, and takes control with the laptop's
//! consent. The pixels checked: the free body blue and the locked part red
//! where the telemetry puts them, grey (uncertain) after the e-stop, the
//! plan's shape and the target where they belong and not mirrored, the
//! band red while e-stopped. Each check is shown to fail on a page broken
//! on purpose by the test (the canvas's drawing calls made to do nothing, the
//! canvas mirrored, the stop message dropped on its way out); the page
//! itself has no such switch. Screenshots are saved in
//! `target/terminal-screenshots/`.
//!
//! Then as a board boots (`vine terminal --device sim --unhomed`): the
//! unhomed reels named on the band, the readings and the Homing card, Grow
//! refused with the reason on the Drive card, Home here asked first and
//! cancelled, then confirmed reel by reel, and the Link card showing the
//! telemetry's loop timing and counts. Without a browser: `vine estop`
//! reaching a `vine sim-device --pty` board through the terminal that holds
//! it, and Ctrl-C ending the terminal's session with a goodbye.

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use fantoccini::actions::{InputSource, MOUSE_BUTTON_LEFT, MouseActions, PointerAction, TouchActions};
use fantoccini::{Client, ClientBuilder, Locator};
use serde_json::{Value, json};

const CHROMIUM: &str = "/usr/bin/chromium";
const DRIVER: &str = "/usr/bin/chromedriver";

/// Whether Debian's browser and its driver are here: skipped with a
/// message where not, failed under CI.
fn browser_present() -> bool {
    if Path::new(CHROMIUM).exists() && Path::new(DRIVER).exists() {
        return true;
    }
    let msg = format!(
        "the browser test needs Debian's chromium and chromium-driver ({CHROMIUM}, {DRIVER}): \
         apt-get install chromium chromium-driver (.ci/run installs them)"
    );
    assert!(std::env::var_os("CI").is_none(), "{msg}");
    eprintln!("skipping: {msg}");
    false
}

struct Kill(Child);
impl Drop for Kill {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port()
}

fn artifacts() -> PathBuf {
    let d = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../target/terminal-screenshots");
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// Start `vine terminal` and read the address it prints.
fn terminal(log: &Path) -> (Kill, String) {
    let (t, url, _) = terminal_with(log, &["--device", "sim", "--scene", "overhead", "--sim-speed", "1"]);
    (t, url)
}

/// Start `vine terminal ARGS` on a free port and read the page's and the
/// scripts' addresses it prints.
fn terminal_with(log: &Path, args: &[&str]) -> (Kill, String, String) {
    let mut child = Command::new(env!("CARGO_BIN_EXE_vine"))
        .arg("terminal")
        .args(args)
        .args(["--listen", "127.0.0.1:0"])
        .arg("--log")
        .arg(log)
        .stdout(Stdio::piped())
        .stderr(Stdio::inherit())
        .spawn()
        .unwrap();
    let mut out = BufReader::new(child.stdout.take().unwrap());
    let mut word = |prefix: &str| {
        let mut line = String::new();
        out.read_line(&mut line).unwrap();
        line.split_whitespace().find(|w| w.starts_with(prefix)).map(str::to_string).unwrap_or_else(|| {
            panic!("the terminal prints an address starting {prefix}: {line:?}");
        })
    };
    let (url, ws) = (word("http://"), word("ws://"));
    // Keep reading what it prints after, as a terminal window would.
    std::thread::spawn(move || std::io::copy(&mut out, &mut std::io::sink()));
    (Kill(child), url, ws)
}

/// A browser session: its own fresh profile, the machine's headless flags;
/// `phone`: a 390x844 touch screen at two device pixels per CSS pixel.
async fn browser(driver_port: u16, profile: &Path, phone: bool) -> Client {
    let mut args = vec![
        "--headless".to_string(),
        "--no-sandbox".into(),
        "--disable-gpu".into(),
        "--disable-quic".into(),
        "--no-first-run".into(),
        "--disable-background-networking".into(),
        "--disable-component-update".into(),
        "--disable-sync".into(),
        "--disable-dev-shm-usage".into(),
        "--hide-scrollbars".into(),
        format!("--user-data-dir={}", profile.display()),
    ];
    if !phone {
        args.push("--window-size=1280,800".into());
    }
    let mut opts = json!({"binary": CHROMIUM, "args": args});
    if phone {
        opts["mobileEmulation"] = json!({
            "deviceMetrics": {"width": 390, "height": 844, "pixelRatio": 2.0, "touch": true},
            "userAgent": "Mozilla/5.0 (Linux; Android 14) AppleWebKit/537.36 (KHTML, like Gecko) Chrome/124 Mobile Safari/537.36"
        });
    }
    let caps = json!({"goog:chromeOptions": opts}).as_object().unwrap().clone();
    let connector = hyper_util::client::legacy::connect::HttpConnector::new();
    let end = Instant::now() + Duration::from_secs(10);
    loop {
        match ClientBuilder::new(connector.clone())
            .capabilities(caps.clone())
            .connect(&format!("http://127.0.0.1:{driver_port}"))
            .await
        {
            Ok(c) => return c,
            Err(e) if Instant::now() > end => panic!("chromedriver did not start a browser: {e}"),
            Err(_) => tokio::time::sleep(Duration::from_millis(100)).await,
        }
    }
}

async fn js(c: &Client, script: &str) -> Value {
    c.execute(script, vec![]).await.unwrap()
}

/// Wait until `script` returns true (polled every 100 ms).
async fn until(c: &Client, what: &str, secs: u64, script: &str) {
    let end = Instant::now() + Duration::from_secs(secs);
    loop {
        if js(c, script).await == json!(true) {
            return;
        }
        if Instant::now() > end {
            let state = js(
                c,
                "return JSON.stringify({s: window.vine && window.vine.state, band: document.querySelector('#band').textContent, \
                 status: document.querySelector('#plan-status').textContent, log: document.querySelector('#log-latest').textContent})",
            )
            .await;
            panic!("{what}: not within {secs} s ({state})");
        }
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
}

/// Centre of the element `css` (CSS px, viewport).
async fn centre(c: &Client, css: &str) -> (f64, f64) {
    let v = js(
        c,
        &format!(
            "const e = document.querySelector('{css}'); e.scrollIntoView({{block: 'nearest'}}); \
             const r = e.getBoundingClientRect(); return [r.left + r.width / 2, r.top + r.height / 2];"
        ),
    )
    .await;
    (v[0].as_f64().unwrap(), v[1].as_f64().unwrap())
}

/// A finger on `css`, held `ms`, lifted.
async fn touch_hold(c: &Client, css: &str, ms: u64) {
    let (x, y) = centre(c, css).await;
    let a = TouchActions::new("finger".into())
        .then(PointerAction::MoveTo { duration: None, x: x.round(), y: y.round() })
        .then(PointerAction::Down { button: MOUSE_BUTTON_LEFT })
        .then(PointerAction::Pause { duration: Duration::from_millis(ms) })
        .then(PointerAction::Up { button: MOUSE_BUTTON_LEFT });
    c.perform_actions(a).await.unwrap();
}

/// A tap of `css` once the page enables it (finger or mouse).
async fn tap(c: &Client, css: &str, finger: bool) {
    until(
        c,
        &format!("{css} enabled"),
        5,
        &format!("const b = document.querySelector('{css}'); return !!b && !b.disabled && !b.hidden"),
    )
    .await;
    if finger {
        touch_hold(c, css, 60).await;
    } else {
        c.find(Locator::Css(css)).await.unwrap().click().await.unwrap();
    }
}

/// A mouse press of `css`, without the page's say (the E-STOP).
async fn press(c: &Client, css: &str) {
    let el = c.find(Locator::Css(css)).await.unwrap();
    let a = MouseActions::new("mouse".into())
        .then(PointerAction::MoveToElement { element: el, duration: None, x: 0.0, y: 0.0 })
        .then(PointerAction::Down { button: MOUSE_BUTTON_LEFT })
        .then(PointerAction::Pause { duration: Duration::from_millis(80) })
        .then(PointerAction::Up { button: MOUSE_BUTTON_LEFT });
    c.perform_actions(a).await.unwrap();
}

async fn text(c: &Client, css: &str) -> String {
    js(c, &format!("return document.querySelector('{css}').textContent")).await.as_str().unwrap().to_string()
}

async fn telemetry(c: &Client) -> Value {
    js(c, "return window.vine.lastTelemetry").await
}

/// A screenshot, saved, with its device pixels per CSS pixel.
struct Shot {
    img: image::RgbaImage,
    dpr: f64,
}

async fn shot(c: &Client, name: &str) -> Shot {
    let png = c.screenshot().await.unwrap();
    std::fs::write(artifacts().join(name), &png).unwrap();
    let img = image::load_from_memory(&png).expect("a PNG screenshot").to_rgba8();
    let w = js(c, "return window.innerWidth").await.as_f64().unwrap();
    Shot { dpr: img.width() as f64 / w, img }
}

impl Shot {
    /// Whether a pixel within `r` CSS px of (x, y) is within `tol` of `rgb`.
    fn near(&self, (x, y): (f64, f64), r: f64, rgb: [u8; 3], tol: f64) -> bool {
        let (cx, cy, rr) = (x * self.dpr, y * self.dpr, (r * self.dpr).ceil() as i64);
        for dy in -rr..=rr {
            for dx in -rr..=rr {
                let (px, py) = (cx.round() as i64 + dx, cy.round() as i64 + dy);
                if px < 0 || py < 0 || px >= self.img.width() as i64 || py >= self.img.height() as i64 {
                    continue;
                }
                let p = self.img.get_pixel(px as u32, py as u32).0;
                let d = (0..3).map(|i| (p[i] as f64 - rgb[i] as f64).powi(2)).sum::<f64>().sqrt();
                if d <= tol {
                    return true;
                }
            }
        }
        false
    }

    fn at(&self, (x, y): (f64, f64)) -> [u8; 3] {
        let p = self.img.get_pixel((x * self.dpr) as u32, (y * self.dpr) as u32).0;
        [p[0], p[1], p[2]]
    }
}

const BLUE: [u8; 3] = [0x2b, 0x7b, 0xd6];
const RED: [u8; 3] = [0xd6, 0x45, 0x2b];
const GREY: [u8; 3] = [0xa9, 0xb4, 0xc0];
const PALE_RED: [u8; 3] = [0xe6, 0xb3, 0xa9];
const MAGENTA: [u8; 3] = [0xc2, 0x18, 0x7a];
/// The plan's dashed centre line (0.95 opaque) and its band (0.22 over
/// the canvas's background).
const PURPLE: [u8; 3] = [0x7a, 0x3f, 0xc4];
const PURPLE_BAND: [u8; 3] = [223, 211, 240];
const BAND_RED: [u8; 3] = [0xd1, 0x1a, 0x1a];

/// The view the page documents, computed here from the canvas's place on
/// the screen, the robot and the scene (not asked of the page): a square
/// of side twice the robot's length, centred on the base's x, from 0.15 of
/// a length below the base; equal mm per pixel on both axes; 10 px margin.
struct View {
    left: f64,
    top: f64,
    w: f64,
    h: f64,
    s: f64,
    cx: f64,
    cy: f64,
}

async fn view(c: &Client) -> View {
    let r = js(c, "const r = document.querySelector('#body-canvas').getBoundingClientRect(); return [r.left, r.top, r.width, r.height]")
        .await;
    let f = |i: usize| r[i].as_f64().unwrap();
    let l = vine_model::RobotParams::ucsb2021().max_length * 1e3;
    let base = vine_model::Scene::built_in("overhead").unwrap().base;
    let (w, h) = (f(2), f(3));
    View {
        left: f(0),
        top: f(1),
        w,
        h,
        s: ((w - 20.0) / (2.0 * l)).min((h - 20.0) / (2.0 * l)),
        cx: base.x * 1e3,
        cy: base.y * 1e3 + 0.85 * l,
    }
}

impl View {
    fn screen(&self, x_mm: f64, y_mm: f64) -> (f64, f64) {
        (self.left + self.w / 2.0 + (x_mm - self.cx) * self.s, self.top + self.h / 2.0 - (y_mm - self.cy) * self.s)
    }
}

fn points(v: &Value) -> Vec<(f64, f64)> {
    v.as_array().map_or(Vec::new(), |a| a.iter().map(|p| (p[0].as_f64().unwrap(), p[1].as_f64().unwrap())).collect())
}

/// The point `f` of the way along a polyline (by length).
fn along(pts: &[(f64, f64)], f: f64) -> (f64, f64) {
    let seg = |w: &[(f64, f64)]| (w[1].0 - w[0].0).hypot(w[1].1 - w[0].1);
    let total: f64 = pts.windows(2).map(seg).sum();
    let mut left = f * total;
    for w in pts.windows(2) {
        let d = seg(w);
        if left <= d && d > 0.0 {
            return (w[0].0 + (w[1].0 - w[0].0) * left / d, w[0].1 + (w[1].1 - w[0].1) * left / d);
        }
        left -= d;
    }
    *pts.last().unwrap()
}

/// The drawn `pts` (mm) are `rgb` at the fractions `at` of their length,
/// and, where their mirror image across the base's vertical is at least
/// `clear_mm` away, the mirror image is not.
fn drawn(
    shot: &Shot,
    v: &View,
    what: &str,
    pts: &[(f64, f64)],
    at: &[f64],
    rgb: [u8; 3],
    clear_mm: f64,
) -> Result<(), String> {
    if pts.len() < 2 {
        return Err(format!("{what}: nothing to look for"));
    }
    for &f in at {
        let (x, y) = along(pts, f);
        let p = v.screen(x, y);
        if !shot.near(p, 2.0, rgb, 40.0) {
            return Err(format!(
                "{what} at {:.0}% ({x:.0}, {y:.0}) mm: no {rgb:?} near {p:?}, found {:?}",
                f * 100.0,
                shot.at(p)
            ));
        }
        let mirror = (2.0 * v.cx - x, y);
        if (mirror.0 - x).abs() >= clear_mm {
            let q = v.screen(mirror.0, mirror.1);
            if shot.near(q, 1.0, rgb, 40.0) {
                return Err(format!(
                    "{what} at {:.0}%: drawn at its mirror image too ({:.0}, {y:.0}) mm",
                    f * 100.0,
                    mirror.0
                ));
            }
        }
    }
    Ok(())
}

/// Records what the page sends on its socket and when a pointer is lifted;
/// `window.__send` is the real send (a test that breaks the page swaps it).
const RECORD: &str = "if (!window.__rec) {
    window.__rec = [];
    const real = WebSocket.prototype.send;
    window.__realSend = real;
    window.__send = function (d) {
      try { const m = JSON.parse(d); window.__rec.push(['send', performance.now(), m.type]); } catch (e) {}
      return real.call(this, d);
    };
    WebSocket.prototype.send = function (d) { return window.__send.call(this, d); };
    for (const t of ['pointerup', 'pointercancel']) window.addEventListener(t, (e) => window.__rec.push([t, e.timeStamp, null]), true);
  }
  window.__rec.length = 0;
  return true;";

/// After a held jog: jogs went out while it was held, a stop within
/// 100 ms of the release, and no jog after the stop (one may leave between
/// the release and the page's handling of it).
async fn stop_on_release(c: &Client) -> Result<(), String> {
    let v = js(
        c,
        "const r = window.__rec; const ups = r.filter((e) => e[0] !== 'send');
         if (!ups.length) return {error: 'no release seen'};
         const up = ups[ups.length - 1][1];
         const stop = r.find((e) => e[0] === 'send' && e[2] === 'stop' && e[1] >= up - 1);
         return {jogs: r.filter((e) => e[0] === 'send' && e[2] === 'jog' && e[1] <= up).length,
                 after: stop ? stop[1] - up : null,
                 late_jogs: stop ? r.filter((e) => e[0] === 'send' && e[2] === 'jog' && e[1] > stop[1]).length : 0};",
    )
    .await;
    if let Some(e) = v["error"].as_str() {
        return Err(e.into());
    }
    if v["jogs"].as_u64().unwrap_or(0) < 3 {
        return Err(format!("too few jogs while held: {v}"));
    }
    match v["after"].as_f64() {
        None => Err(format!("no stop sent after the release: {v}")),
        Some(ms) if ms >= 100.0 => Err(format!("stop sent {ms:.0} ms after the release (at most 100): {v}")),
        Some(_) if v["late_jogs"] != 0 => Err(format!("jogs after the stop: {v}")),
        Some(_) => Ok(()),
    }
}

/// Hold Steer right with a finger for 700 ms and check the release.
async fn steer_and_release(c: &Client) -> Result<(), String> {
    js(c, RECORD).await;
    touch_hold(c, "#btn-right", 700).await;
    tokio::time::sleep(Duration::from_millis(400)).await;
    stop_on_release(c).await
}

/// A breakage the test applies to the page, and its undoing.
const BLANK: &str = "const P = CanvasRenderingContext2D.prototype; window.__draw = [P.stroke, P.fill, P.fillRect, P.fillText];
  P.stroke = P.fill = P.fillText = function () {}; P.fillRect = function () {}; window.dispatchEvent(new Event('resize')); return true;";
const UNBLANK: &str =
    "const P = CanvasRenderingContext2D.prototype; [P.stroke, P.fill, P.fillRect, P.fillText] = window.__draw;
  window.dispatchEvent(new Event('resize')); return true;";
const MIRROR: &str = "document.querySelector('#body-canvas').style.transform = 'scaleX(-1)'; return true;";
const UNMIRROR: &str = "document.querySelector('#body-canvas').style.transform = ''; return true;";
const NO_STOP: &str = "window.__send = function (d) { if (JSON.parse(d).type === 'stop') return;
  window.__rec.push(['send', performance.now(), JSON.parse(d).type]); return window.__realSend.call(this, d); }; return true;";

/// The header and the E-STOP's place (CSS px), to see that nothing moves.
async fn header_box(c: &Client) -> Value {
    js(
        c,
        "const h = document.querySelector('#topbar').getBoundingClientRect(), e = document.querySelector('#btn-estop').getBoundingClientRect(),
         t = document.querySelector('#btn-take').getBoundingClientRect(), b = document.querySelector('#band').getBoundingClientRect();
         return [h.height, e.left, e.top, e.width, e.height, t.left, t.width, b.top, b.height];",
    )
    .await
}

/// The canvas is to be tapped where the point (mm) is, and dragged 60 px
/// toward 45 degrees (up and to the right), with a finger.
async fn plan_by_touch(c: &Client, v: &View, x_mm: f64, y_mm: f64) {
    let (x, y) = v.screen(x_mm, y_mm);
    let a = TouchActions::new("finger".into())
        .then(PointerAction::MoveTo { duration: None, x: x.round(), y: y.round() })
        .then(PointerAction::Down { button: MOUSE_BUTTON_LEFT })
        .then(PointerAction::MoveTo {
            duration: Some(Duration::from_millis(200)),
            x: (x + 60.0).round(),
            y: (y - 60.0).round(),
        })
        .then(PointerAction::Up { button: MOUSE_BUTTON_LEFT });
    c.perform_actions(a).await.unwrap();
}

/// The phone's layout: nothing wider than the screen, the E-STOP and the
/// band in view and on top, the canvas large enough, every drive button
/// reachable and not covered.
async fn phone_layout(c: &Client) -> Result<(), String> {
    let v = js(
        c,
        "const W = window.innerWidth, H = window.innerHeight, out = {W, H, wide: document.documentElement.scrollWidth};
         const on = (sel) => { const e = document.querySelector(sel); e.scrollIntoView({block: 'nearest'}); const r = e.getBoundingClientRect();
           const hit = document.elementFromPoint(r.left + r.width / 2, r.top + r.height / 2);
           return {l: r.left, t: r.top, w: r.width, h: r.height, top: !!hit && (hit === e || e.contains(hit))}; };
         out.estop = on('#btn-estop'); out.band = on('#band'); out.canvas = on('#body-canvas');
         out.buttons = ['#btn-grow', '#btn-retract', '#btn-left', '#btn-right', '#btn-stop', '#btn-take'].map(on);
         window.scrollTo(0, 0); document.querySelector('#panel').scrollTop = 0;
         return out;",
    )
    .await;
    let (w, h) = (v["W"].as_f64().unwrap(), v["H"].as_f64().unwrap());
    let inside = |b: &Value| {
        let f = |k: &str| b[k].as_f64().unwrap();
        f("l") >= 0.0 && f("t") >= 0.0 && f("l") + f("w") <= w + 0.5 && f("t") + f("h") <= h + 0.5 && b["top"] == true
    };
    if v["wide"].as_f64().unwrap() > w + 0.5 {
        return Err(format!("the page is wider than the screen: {v}"));
    }
    if !inside(&v["estop"]) || v["estop"]["w"].as_f64().unwrap() < 100.0 || v["estop"]["h"].as_f64().unwrap() < 56.0 {
        return Err(format!("the E-STOP is not large, in view and on top: {v}"));
    }
    if !inside(&v["band"]) {
        return Err(format!("the status band is not in view: {v}"));
    }
    if v["canvas"]["h"].as_f64().unwrap() < 200.0 || v["canvas"]["w"].as_f64().unwrap() < 300.0 {
        return Err(format!("the view is too small: {v}"));
    }
    for b in v["buttons"].as_array().unwrap() {
        if !inside(b) || b["h"].as_f64().unwrap() < 44.0 {
            return Err(format!("a button is out of reach, covered or too small: {b} in {v}"));
        }
    }
    Ok(())
}

/// A laptop's browser (1280x800 CSS px) on the page at `url`, once the
/// page shows telemetry.
async fn laptop(driver_port: u16, profile: &Path, url: &str) -> Client {
    let a = browser(driver_port, profile, false).await;
    a.goto(url).await.unwrap();
    // The window's size is the viewport's plus whatever the browser adds.
    let inner = js(&a, "return [window.innerWidth, window.innerHeight]").await;
    let (iw, ih) = (inner[0].as_f64().unwrap() as u32, inner[1].as_f64().unwrap() as u32);
    let (ow, oh) = a.get_window_size().await.unwrap();
    a.set_window_size(1280 + ow as u32 - iw, 800 + oh as u32 - ih).await.unwrap();
    assert_eq!(js(&a, "return [window.innerWidth, window.innerHeight]").await, json!([1280, 800]));
    until(
        &a,
        "telemetry on the page",
        10,
        "return !!(window.vine && window.vine.lastTelemetry && window.vine.state !== 'offline')",
    )
    .await;
    a
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_terminal_drives_the_simulated_robot_in_a_browser() {
    if !browser_present() {
        return;
    }
    let tmp = std::env::temp_dir().join(format!("vine-terminal-browser-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&tmp);
    std::fs::create_dir_all(&tmp).unwrap();
    let (_term, url) = terminal(&tmp.join("log.mcap"));
    let port = free_port();
    let _driver = Kill(
        Command::new(DRIVER).arg(format!("--port={port}")).stdout(Stdio::null()).stderr(Stdio::null()).spawn().unwrap(),
    );
    let a = laptop(port, &tmp.join("laptop"), &url).await;
    tap(&a, "#btn-take", false).await;
    until(&a, "control", 5, "return window.vine.role === 'controller'").await;

    // A finger on Grow: the body lengthens; lifted, it stops.
    let l0 = telemetry(&a).await["length_mm"].as_f64().unwrap();
    touch_hold(&a, "#btn-grow", 7000).await;
    until(&a, "the grown body", 5, "return window.vine.lastTelemetry.length_mm > 60").await;
    let l1 = telemetry(&a).await["length_mm"].as_f64().unwrap();
    assert!(l1 > l0 + 60.0, "Grow lengthened the body: {l0} -> {l1} mm");
    tokio::time::sleep(Duration::from_millis(800)).await;
    let l2 = telemetry(&a).await["length_mm"].as_f64().unwrap();
    tokio::time::sleep(Duration::from_millis(600)).await;
    assert!((telemetry(&a).await["length_mm"].as_f64().unwrap() - l2).abs() < 0.5, "released, the body stops");

    // Lock the straight body; grow on from the lock.
    tap(&a, "#btn-lock", false).await;
    until(
        &a,
        "locked and held",
        8,
        "const t = window.vine.lastTelemetry; return t.locked.length > 1 && t.locked_held && t.certain",
    )
    .await;
    touch_hold(&a, "#btn-grow", 6000).await;
    // Steer right, let go: stop within 100 ms. The same on a page whose
    // stop never leaves fails.
    steer_and_release(&a).await.unwrap();
    js(&a, NO_STOP).await;
    let broken = steer_and_release(&a).await;
    assert!(broken.is_err(), "the release check passed on a page that never sends stop");
    js(&a, "window.__send = function (d) { try { window.__rec.push(['send', performance.now(), JSON.parse(d).type]); } catch (e) {} return window.__realSend.call(this, d); }; return true;").await;
    tap(&a, "#btn-stop", false).await;
    until(&a, "steered", 5, "const t = window.vine.lastTelemetry; return t.reels_mm[1] < -0.5 && t.tip.phi_deg > 1")
        .await;

    // The locked part red, the free part blue, where the telemetry says;
    // the tip readout shows the tip.
    tokio::time::sleep(Duration::from_millis(800)).await;
    let v = view(&a).await;
    let tel = telemetry(&a).await;
    let s = shot(&a, "landscape-1280x800-locked.png").await;
    let (body, locked) = (points(&tel["body"]), points(&tel["locked"]));
    let locked_len: f64 = locked.windows(2).map(|w| (w[1].0 - w[0].0).hypot(w[1].1 - w[0].1)).sum();
    let body_len: f64 = body.windows(2).map(|w| (w[1].0 - w[0].0).hypot(w[1].1 - w[0].1)).sum();
    assert!(body_len > locked_len + 10.0, "the body grew past the lock: {body_len} vs {locked_len} mm");
    drawn(&s, &v, "the locked part", &locked, &[0.5, 0.8], RED, f64::INFINITY).unwrap();
    let free_at = (locked_len + 0.6 * (body_len - locked_len)) / body_len;
    drawn(&s, &v, "the free part", &body, &[free_at], BLUE, f64::INFINITY).unwrap();
    let tip = &tel["tip"];
    for (id, key, unit) in [("#tip-x", "x_mm", " mm"), ("#tip-y", "y_mm", " mm"), ("#tip-phi", "phi_deg", " deg")] {
        let shown = text(&a, id).await;
        let n: f64 = shown.strip_suffix(unit).and_then(|n| n.parse().ok()).unwrap_or_else(|| panic!("{id}: {shown:?}"));
        assert!((n - tip[key].as_f64().unwrap()).abs() < 0.5, "{id} shows {shown:?}; the tip is {tip}");
    }
    // A blank canvas fails the same check.
    js(&a, BLANK).await;
    tokio::time::sleep(Duration::from_millis(300)).await;
    let blank = shot(&a, "broken-blank.png").await;
    assert!(
        drawn(&blank, &v, "the locked part", &locked, &[0.5, 0.8], RED, f64::INFINITY).is_err(),
        "passed on a blank canvas"
    );
    js(&a, UNBLANK).await;

    // The E-STOP button: e-stopped at once, the band red and saying what
    // to press, the body drawn in place as uncertain, nothing in the
    // header moved.
    let before = header_box(&a).await;
    press(&a, "#btn-estop").await;
    until(
        &a,
        "e-stopped",
        3,
        "return window.vine.state === 'estopped' && document.querySelector('#state').textContent === 'estopped'",
    )
    .await;
    until(&a, "vented", 5, "return window.vine.lastTelemetry.locking_kpa < 2").await;
    tokio::time::sleep(Duration::from_millis(400)).await;
    assert_eq!(header_box(&a).await, before, "the header and its buttons stay put");
    let band = text(&a, "#band-state").await;
    assert!(band.starts_with("E-STOPPED") && band.contains("Press Clear fault"), "{band}");
    let s = shot(&a, "landscape-1280x800-estopped.png").await;
    let bb =
        js(&a, "const r = document.querySelector('#band').getBoundingClientRect(); return [r.left + 4, r.top + 4]")
            .await;
    assert!(s.near((bb[0].as_f64().unwrap(), bb[1].as_f64().unwrap()), 1.0, BAND_RED, 30.0), "the band is red");
    let after = telemetry(&a).await;
    assert_eq!(points(&after["body"]).len(), body.len(), "the same body: {after}");
    drawn(&s, &v, "the e-stopped locked part", &locked, &[0.5, 0.8], PALE_RED, f64::INFINITY).unwrap();
    drawn(&s, &v, "the e-stopped free part", &body, &[free_at], GREY, f64::INFINITY).unwrap();
    tap(&a, "#btn-clear", false).await;
    until(&a, "cleared", 5, "return window.vine.state !== 'estopped' && window.vine.state !== 'fault'").await;
    until(
        &a,
        "the band says the shape is uncertain",
        3,
        "return document.querySelector('#band-state').textContent.startsWith('SHAPE UNCERTAIN')",
    )
    .await;
    tap(&a, "#btn-unlock", false).await;
    tap(&a, "#btn-reset", false).await;
    until(
        &a,
        "back at the base",
        5,
        "return window.vine.lastTelemetry.reels_mm[2] < 0.5 && window.vine.lastTelemetry.certain",
    )
    .await;

    // The phone watches.
    let b = browser(port, &tmp.join("phone"), true).await;
    b.goto(&url).await.unwrap();
    until(
        &b,
        "telemetry on the phone",
        10,
        "return !!(window.vine && window.vine.lastTelemetry && window.vine.state !== 'offline')",
    )
    .await;
    assert!(text(&b, "#band-state").await.contains("has control"), "{}", text(&b, "#band-state").await);
    phone_layout(&b).await.unwrap();

    // Plan mode, by touch: the target behind the overhead obstacle, the
    // approach angle dragged. The plan's shape and the target are drawn
    // where they belong, and not mirrored.
    tap(&a, "#btn-plan-mode", false).await;
    plan_by_touch(&a, &v, 151.0, 272.0).await;
    until(&a, "a plan", 30, "return !!(window.vine.lastPlan && window.vine.lastPlan.ok)").await;
    let plan = js(&a, "return window.vine.lastPlan").await;
    let t = &plan["target"];
    assert!(
        (t["x_mm"].as_f64().unwrap() - 151.0).abs() < 4.0 && (t["y_mm"].as_f64().unwrap() - 272.0).abs() < 4.0,
        "{t}"
    );
    assert!((t["phi_deg"].as_f64().unwrap() - 45.0).abs() < 3.0, "{t}");
    let steps = plan["steps"].as_array().unwrap().len();
    assert!(steps >= 3, "{plan}");
    tap(&a, "#btn-plan-mode", false).await;
    tokio::time::sleep(Duration::from_millis(300)).await;
    let planned = points(&plan["body"]);
    let check_plan = |s: &Shot| -> Result<(), String> {
        drawn(s, &v, "the plan's centre line or band", &planned, &[0.75, 0.9], PURPLE_BAND, 40.0)
            .or_else(|_| drawn(s, &v, "the plan's centre line", &planned, &[0.75, 0.9], PURPLE, 40.0))?;
        let target = v.screen(t["x_mm"].as_f64().unwrap(), t["y_mm"].as_f64().unwrap());
        if !s.near(target, 2.0, MAGENTA, 40.0) {
            return Err(format!("no target marker at {target:?}"));
        }
        let mirror = v.screen(2.0 * v.cx - t["x_mm"].as_f64().unwrap(), t["y_mm"].as_f64().unwrap());
        if s.near(mirror, 2.0, MAGENTA, 40.0) {
            return Err("the target marker is mirrored".into());
        }
        Ok(())
    };
    let s = shot(&a, "landscape-1280x800-planned.png").await;
    check_plan(&s).unwrap();
    js(&a, MIRROR).await;
    let mirrored = shot(&a, "broken-mirrored.png").await;
    assert!(check_plan(&mirrored).is_err(), "the plan check passed on a mirrored view");
    js(&a, UNMIRROR).await;
    js(&a, BLANK).await;
    let blank = shot(&a, "broken-blank-plan.png").await;
    assert!(check_plan(&blank).is_err(), "the plan check passed on a blank canvas");
    js(&a, UNBLANK).await;

    // Execute, and reload the laptop during the run: the page asks before
    // it goes; the run stops with its controller; the reloaded page says
    // so and why, and so does the phone.
    tap(&a, "#btn-execute", false).await;
    until(&a, "the run started", 10, "return !!window.vine.lastTelemetry.run").await;
    let warned = js(
        &a,
        "const e = new Event('beforeunload', {cancelable: true}); window.dispatchEvent(e); return e.defaultPrevented",
    )
    .await;
    assert_eq!(warned, json!(true), "leaving during a run asks first");
    until(
        &b,
        "the phone sees the run",
        5,
        "return document.querySelector('#band-state').textContent.startsWith('RUNNING')",
    )
    .await;
    a.refresh().await.unwrap();
    until(&a, "the reloaded page", 10, "return !!(window.vine && window.vine.lastTelemetry)").await;
    until(
        &a,
        "the last run's end after the reload",
        10,
        "return document.querySelector('#plan-status').textContent.startsWith('last run aborted')",
    )
    .await;
    let status = text(&a, "#plan-status").await;
    assert!(status.contains("at step") && status.contains("disconnected"), "{status}");
    until(
        &b,
        "the phone sees the end",
        5,
        "return /^(last run )?aborted/.test(document.querySelector('#plan-status').textContent)",
    )
    .await;
    let warned = js(
        &a,
        "const e = new Event('beforeunload', {cancelable: true}); window.dispatchEvent(e); return e.defaultPrevented",
    )
    .await;
    assert_eq!(warned, json!(false), "no run, no question");

    // Again, to the end; the phone reloads during the run and still shows
    // it, its plan listed.
    tap(&a, "#btn-take", false).await;
    until(&a, "control again", 5, "return window.vine.role === 'controller'").await;
    tap(&a, "#btn-reset", false).await;
    until(&a, "back at the base", 5, "return window.vine.lastTelemetry.reels_mm[2] < 0.5").await;
    tap(&a, "#btn-plan-mode", false).await;
    plan_by_touch(&a, &v, 151.0, 272.0).await;
    until(&a, "a plan", 30, "return !!(window.vine.lastPlan && window.vine.lastPlan.ok)").await;
    tap(&a, "#btn-plan-mode", false).await;
    let plan = js(&a, "return window.vine.lastPlan").await;
    tap(&a, "#btn-execute", false).await;
    until(&a, "the run started", 10, "return !!window.vine.lastTelemetry.run").await;
    b.refresh().await.unwrap();
    until(
        &b,
        "the reloaded phone sees the run",
        10,
        "return document.querySelector('#band-state').textContent.startsWith('RUNNING')",
    )
    .await;
    let listed = js(&b, "return document.querySelectorAll('#plan-steps li').length").await;
    assert_eq!(listed, json!(plan["steps"].as_array().unwrap().len()), "the reloaded phone lists the running plan");
    let sb = shot(&b, "phone-390x844-running.png").await;
    let vb = view(&b).await;
    let (tx, ty) = (plan["target"]["x_mm"].as_f64().unwrap(), plan["target"]["y_mm"].as_f64().unwrap());
    assert!(sb.near(vb.screen(tx, ty), 2.0, MAGENTA, 40.0), "the target on the phone");
    assert!(!sb.near(vb.screen(2.0 * vb.cx - tx, ty), 2.0, MAGENTA, 40.0), "the phone's target not mirrored");
    until(&a, "the run done", 120, "return document.querySelector('#plan-status').textContent.startsWith('done')")
        .await;
    let tel = telemetry(&a).await;
    let (tip, want) = (&tel["tip"], &plan["tip"]);
    let d = (tip["x_mm"].as_f64().unwrap() - want["x_mm"].as_f64().unwrap())
        .hypot(tip["y_mm"].as_f64().unwrap() - want["y_mm"].as_f64().unwrap());
    assert!(d < 5.0, "the tip the telemetry implies is {d:.2} mm from the plan's (tolerance 5 mm)");
    // The body drawn at the target, not at its mirror image (the body
    // reaches 151 mm to the right of the base).
    tokio::time::sleep(Duration::from_millis(300)).await;
    let s = shot(&a, "landscape-1280x800-done.png").await;
    let body = points(&tel["body"]);
    let colour = if tel["locked"].as_array().unwrap().len() > 1 { [BLUE, RED] } else { [BLUE, BLUE] };
    drawn(&s, &v, "the body at the target", &body, &[0.8], colour[0], 40.0)
        .or_else(|_| drawn(&s, &v, "the body at the target", &body, &[0.8], colour[1], 40.0))
        .unwrap();
    js(&a, MIRROR).await;
    let mirrored = shot(&a, "broken-mirrored-done.png").await;
    assert!(drawn(&mirrored, &v, "the body at the target", &body, &[0.8], BLUE, 40.0).is_err(), "passed mirrored");
    js(&a, UNMIRROR).await;

    // The phone takes control with the laptop's consent: while asking, its
    // button waits; the laptop allows; the phone drives, by touch.
    let before = header_box(&b).await;
    tap(&b, "#btn-take", true).await;
    until(
        &b,
        "asking",
        3,
        "const b = document.querySelector('#btn-take'); return b.disabled && b.textContent === 'Asking…'",
    )
    .await;
    until(&a, "the request on the laptop", 3, "return !document.querySelector('#request-dialog').hidden").await;
    tokio::time::sleep(Duration::from_millis(500)).await;
    assert_eq!(js(&b, "return document.querySelector('#btn-take').disabled").await, json!(true), "still waiting");
    tap(&a, "#btn-allow", false).await;
    until(&b, "the phone in control", 3, "return window.vine.role === 'controller'").await;
    until(
        &a,
        "the laptop watching",
        3,
        "return window.vine.role === 'watcher' && document.querySelector('#btn-grow').disabled",
    )
    .await;
    let l0 = telemetry(&b).await["length_mm"].as_f64().unwrap();
    touch_hold(&b, "#btn-grow", 1500).await;
    until(&b, "grown from the phone", 5, &format!("return window.vine.lastTelemetry.length_mm > {}", l0 + 2.0)).await;
    assert_eq!(header_box(&b).await, before, "the phone's header stays put");
    shot(&b, "phone-390x844-controller.png").await;
    phone_layout(&b).await.unwrap();
    // The phone's E-STOP, by touch.
    touch_hold(&b, "#btn-estop", 60).await;
    until(&a, "e-stopped from the phone", 3, "return window.vine.state === 'estopped'").await;
    shot(&b, "phone-390x844-estopped.png").await;
    b.close().await.unwrap();
    a.close().await.unwrap();
    let _ = std::fs::remove_dir_all(&tmp);
}

/// Whether the element `css` is shown, inside `within` and wholly on the
/// screen (scrolled to where a person would scroll).
async fn shown_in(c: &Client, css: &str, within: &str) -> bool {
    js(
        c,
        &format!(
            "const e = document.querySelector('{css}'); if (!e || e.hidden || !e.closest('{within}')) return false;
             e.scrollIntoView({{block: 'nearest'}}); const r = e.getBoundingClientRect();
             return r.width > 0 && r.height > 0 && r.top >= 0 && r.bottom <= window.innerHeight && r.left >= 0 &&
               r.right <= window.innerWidth;"
        ),
    )
    .await
        == json!(true)
}

/// `vine terminal --device sim --unhomed`, as a board boots: the page says
/// which reels are not homed (by the device's names) on the band, the
/// readings and the Homing card; Grow is refused and the Drive card says
/// why; Home here asks first (Cancel homes nothing); homed one by one, the
/// marks go and the robot grows. The Link card shows the device's loop
/// timing and counts as the telemetry has them.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn an_unhomed_robot_is_homed_on_the_page() {
    if !browser_present() {
        return;
    }
    let tmp = std::env::temp_dir().join(format!("vine-terminal-home-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&tmp);
    std::fs::create_dir_all(&tmp).unwrap();
    let (_term, url, _) = terminal_with(&tmp.join("log.mcap"), &["--device", "sim", "--unhomed"]);
    let port = free_port();
    let _driver = Kill(
        Command::new(DRIVER).arg(format!("--port={port}")).stdout(Stdio::null()).stderr(Stdio::null()).spawn().unwrap(),
    );
    let a = laptop(port, &tmp.join("laptop"), &url).await;
    let all = ["tendon-a", "tendon-b", "main", "locking-a", "locking-b"];
    let reels = "return [...document.querySelectorAll('#reels > div')].map((d) => [d.querySelector('dt').textContent, d.classList.contains('unhomed')])";
    until(&a, "the reels marked", 5, "return document.querySelectorAll('#reels > div.unhomed').length === 5").await;
    assert_eq!(js(&a, reels).await, json!(all.map(|n| json!([n, true]))));
    let band = text(&a, "#band-state").await;
    assert!(band.starts_with("NOT HOMED: tendon-a, tendon-b, main, locking-a, locking-b: "), "{band}");
    assert!(shown_in(&a, "#card-home h2", "#card-home").await, "the Homing card");
    let rows = js(&a, "return [...document.querySelectorAll('#home-list li')].map((l) => l.dataset.reel)").await;
    assert_eq!(rows, json!(all));
    assert_eq!(telemetry(&a).await["certain"], false);
    shot(&a, "unhomed-1280x800.png").await;
    tap(&a, "#btn-take", false).await;
    until(&a, "control", 5, "return window.vine.role === 'controller'").await;

    // Grow: refused, and the Drive card says why (in the terminal's words).
    touch_hold(&a, "#btn-grow", 600).await;
    until(
        &a,
        "the Drive card's reason",
        5,
        "return document.querySelector('#drive-why').classList.contains('refused')",
    )
    .await;
    let why = text(&a, "#drive-why").await;
    assert!(why.starts_with("jog grow: the device refused it: ") && why.contains("not homed"), "{why}");
    assert!(why.contains("Home here") && !why.contains("vine home"), "{why}");
    assert!(shown_in(&a, "#drive-why", "#card-drive").await, "the reason on the Drive card, in view");
    assert!(telemetry(&a).await["length_mm"].as_f64().unwrap() < 0.5, "nothing grew");
    shot(&a, "unhomed-grow-refused.png").await;

    // Home here asks first; Cancel homes nothing.
    tap(&a, "#home-list button[data-reel=\"main\"]", false).await;
    until(&a, "the question", 3, "return !document.querySelector('#home-dialog').hidden").await;
    assert_eq!(text(&a, "#home-text").await, "Is main at its zero?");
    assert!(text(&a, "#home-detail").await.contains("wound in, the body fully retracted"));
    shot(&a, "home-confirm.png").await;
    tap(&a, "#btn-home-no", false).await;
    until(&a, "no question", 3, "return document.querySelector('#home-dialog').hidden").await;
    tokio::time::sleep(Duration::from_millis(400)).await;
    assert!(telemetry(&a).await["unhomed"].to_string().contains("\"main\""), "cancelled, main is still not homed");
    // Confirmed, one by one.
    for reel in all {
        tap(&a, &format!("#home-list button[data-reel=\"{reel}\"]"), false).await;
        until(&a, "the question", 3, "return !document.querySelector('#home-dialog').hidden").await;
        tap(&a, "#btn-home-yes", false).await;
        until(
            &a,
            &format!("{reel} homed"),
            5,
            &format!(
                "return !window.vine.lastTelemetry.unhomed.includes('{reel}') && !document.querySelector(\"#home-list li[data-reel='{reel}']\")"
            ),
        )
        .await;
    }
    until(&a, "the Homing card gone", 3, "return document.querySelector('#card-home').hidden").await;
    assert_eq!(js(&a, reels).await, json!(all.map(|n| json!([n, false]))));
    until(&a, "the band", 3, "return !document.querySelector('#band-state').textContent.startsWith('NOT HOMED')").await;
    assert!(js(&a, "return document.querySelector('#drive-why').hidden").await == json!(true), "no reason left");
    assert_eq!(telemetry(&a).await["certain"], true);

    // Homed, it grows.
    touch_hold(&a, "#btn-grow", 2500).await;
    until(&a, "grown", 5, "return window.vine.lastTelemetry.length_mm > 10").await;

    // The Link card: the device's step timing and counts, as telemetry has
    // them at that moment.
    let v = js(
        &a,
        "const s = window.vine.lastTelemetry.stats, t = (id) => document.querySelector(id).textContent;
         return [[s.step_max_us + ' µs', s.step_mean_us + ' µs', String(s.late_steps), String(s.bad_frames), String(s.dropped_frames)],
                 [t('#ls-step-max'), t('#ls-step-mean'), t('#ls-late'), t('#ls-bad'), t('#ls-dropped')]];",
    )
    .await;
    assert_eq!(v[0], v[1], "the Link card shows the telemetry's stats");
    assert_eq!(v[1][3], "0", "no bad frames in the simulated link: {v}");
    assert!(shown_in(&a, "#ls-dropped", "#card-link").await, "the Link card in view");
    shot(&a, "homed-link-1280x800.png").await;
    a.close().await.unwrap();
    let _ = std::fs::remove_dir_all(&tmp);
}

type Socket = tokio_tungstenite::WebSocketStream<tokio_tungstenite::MaybeTlsStream<tokio::net::TcpStream>>;

/// The next message on `sock` for which `pred` holds, within 5 s.
async fn seen(sock: &mut Socket, what: &str, pred: impl Fn(&Value) -> bool) -> Value {
    use futures_util::StreamExt;
    let end = Instant::now() + Duration::from_secs(5);
    loop {
        let left = end.saturating_duration_since(Instant::now());
        let m = tokio::time::timeout(left, sock.next()).await.unwrap_or_else(|_| panic!("{what}: not within 5 s"));
        match m {
            Some(Ok(tokio_tungstenite::tungstenite::Message::Text(t))) => {
                let v: Value = serde_json::from_str(t.as_str()).unwrap();
                if pred(&v) {
                    return v;
                }
            }
            Some(Ok(_)) => {}
            other => panic!("{what}: the socket ended ({other:?})"),
        }
    }
}

/// A line from `child`'s stdout.
fn first_line(child: &mut Child) -> String {
    let mut line = String::new();
    BufReader::new(child.stdout.as_mut().unwrap()).read_line(&mut line).unwrap();
    line.trim().to_string()
}

fn vine(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_vine")).args(args).output().unwrap()
}

/// As on a rig: the board (`vine sim-device --pty`) held by `vine terminal`,
/// `vine estop --device serial:PATH` e-stops it through the terminal and
/// every page sees it; Ctrl-C ends the terminal's session with a goodbye,
/// so the next command finds the device e-stopped but not latched by its
/// watchdog. No browser needed.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn vine_estop_reaches_a_board_the_terminal_holds_and_ctrl_c_says_goodbye() {
    let tmp = std::env::temp_dir().join(format!("vine-terminal-estop-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&tmp);
    std::fs::create_dir_all(&tmp).unwrap();
    let mut board = Kill(
        Command::new(env!("CARGO_BIN_EXE_vine"))
            .args(["sim-device", "--pty"])
            .stdout(Stdio::piped())
            .stderr(Stdio::null())
            .spawn()
            .unwrap(),
    );
    let pty = first_line(&mut board.0);
    let device = format!("serial:{pty}");
    let (mut term, _, ws) = terminal_with(&tmp.join("log.mcap"), &["--device", &device]);
    let (mut sock, _) = tokio_tungstenite::connect_async(&ws).await.unwrap();
    seen(&mut sock, "telemetry", |v| v["type"] == "telemetry" && v["state"] != "offline").await;
    let o = vine(&["estop", "--device", &device]);
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(
        o.status.success() && out.starts_with("emergency stop sent by"),
        "{out} {}",
        String::from_utf8_lossy(&o.stderr)
    );
    let said = seen(&mut sock, "the page told", |v| v["type"] == "error").await;
    assert!(said["message"].as_str().unwrap().starts_with("emergency stop from `vine estop`"), "{said}");
    seen(&mut sock, "e-stopped", |v| v["type"] == "telemetry" && v["state"] == "estopped").await;
    drop(sock);
    // Ctrl-C: the terminal stops the robot, says goodbye and exits 0.
    let pid = term.0.id().to_string();
    assert!(Command::new("kill").args(["-INT", &pid]).status().unwrap().success());
    let end = Instant::now() + Duration::from_secs(10);
    let status = loop {
        if let Some(s) = term.0.try_wait().unwrap() {
            break s;
        }
        assert!(Instant::now() < end, "the terminal did not exit within 10 s of Ctrl-C");
        std::thread::sleep(Duration::from_millis(50));
    };
    assert!(status.success(), "{status}");
    std::thread::sleep(Duration::from_millis(300));
    let o = vine(&["status", "--device", &device]);
    let s = String::from_utf8_lossy(&o.stdout);
    assert!(
        o.status.success() && s.contains("state: EStopped; faults: none"),
        "{s} {}",
        String::from_utf8_lossy(&o.stderr)
    );
    assert!(vine(&["estop", "--clear", "--device", &device]).status.success());
    let s = String::from_utf8_lossy(&vine(&["status", "--device", &device]).stdout).to_string();
    assert!(s.contains("state: Idle; faults: none"), "{s}");
    let _ = std::fs::remove_dir_all(&tmp);
}

#[test]
fn unhomed_is_asked_of_the_simulated_robot_only() {
    let o = vine(&["terminal", "--device", "serial:/dev/vine-none", "--unhomed", "--listen", "127.0.0.1:0"]);
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success() && e.contains("unhomed: only the simulated robot (--device sim)"), "{e}");
    assert_eq!(e.trim().lines().count(), 1, "one line: {e}");
}
