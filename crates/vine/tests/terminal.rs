//! `vine terminal --device sim` driven in headless Chromium through
//! WebDriver (Debian's `chromium` and `chromium-driver`; installed with
//! apt-get when missing and this runs as root, else the test fails saying
//! how to install them; no tool ever downloads a browser).
//!
//! What a user does on a tablet: open the printed address, take control,
//! hold Grow and watch the body lengthen on the canvas, steer, lock, press
//! the e-stop (Space) and see the state change, then plan to a target behind
//! the overhead obstacle by tapping and dragging on the canvas, execute it
//! and see it arrive. Screenshots at 1280x800 and 800x1280 are saved in
//! `target/terminal-screenshots/`.

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use fantoccini::actions::{InputSource, MOUSE_BUTTON_LEFT, MouseActions, PointerAction};
use fantoccini::{Client, ClientBuilder, Locator};
use serde_json::{Value, json};

const CHROMIUM: &str = "/usr/bin/chromium";
const DRIVER: &str = "/usr/bin/chromedriver";

/// Debian's browser and its driver, installed if missing (root only).
fn browser() {
    if Path::new(CHROMIUM).exists() && Path::new(DRIVER).exists() {
        return;
    }
    let root = Command::new("id").arg("-u").output().map(|o| o.stdout == b"0\n").unwrap_or(false);
    assert!(
        root,
        "the browser tests need Debian's chromium and chromium-driver: apt-get install -y chromium chromium-driver"
    );
    let ok = Command::new("sh")
        .arg("-c")
        .arg("apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium chromium-driver")
        .status()
        .map(|s| s.success())
        .unwrap_or(false);
    assert!(ok && Path::new(DRIVER).exists(), "installing chromium and chromium-driver with apt-get failed");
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
    let mut child = Command::new(env!("CARGO_BIN_EXE_vine"))
        .args(["terminal", "--device", "sim", "--scene", "overhead", "--listen", "127.0.0.1:0", "--sim-speed", "2"])
        .arg("--log")
        .arg(log)
        .stdout(Stdio::piped())
        .stderr(Stdio::inherit())
        .spawn()
        .unwrap();
    let mut out = BufReader::new(child.stdout.take().unwrap());
    let mut line = String::new();
    out.read_line(&mut line).unwrap();
    let url = line.split_whitespace().find(|w| w.starts_with("http://")).expect("the terminal prints its address");
    // Keep reading what it prints after, as a terminal window would.
    std::thread::spawn(move || std::io::copy(&mut out, &mut std::io::sink()));
    (Kill(child), url.to_string())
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
            let state = js(c, "return JSON.stringify({s: window.vine && window.vine.state, status: (document.querySelector('#plan-status')||{}).textContent, msgs: (document.querySelector('#messages')||{}).textContent})").await;
            panic!("{what}: not within {secs} s ({state})");
        }
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
}

/// Press and hold `id` for `ms`, then release (the page jogs meanwhile).
async fn hold(c: &Client, id: &str, ms: u64) {
    let el = c.find(Locator::Css(id)).await.unwrap();
    let a = MouseActions::new("mouse".into())
        .then(PointerAction::MoveToElement { element: el, duration: None, x: 0.0, y: 0.0 })
        .then(PointerAction::Down { button: MOUSE_BUTTON_LEFT })
        .then(PointerAction::Pause { duration: Duration::from_millis(ms) })
        .then(PointerAction::Up { button: MOUSE_BUTTON_LEFT });
    c.perform_actions(a).await.unwrap();
}

/// Click `id` once the page enables it.
async fn click(c: &Client, id: &str) {
    until(
        c,
        &format!("{id} enabled"),
        5,
        &format!("const b = document.querySelector('{id}'); return !!b && !b.disabled && !b.hidden"),
    )
    .await;
    c.find(Locator::Css(id)).await.unwrap().click().await.unwrap();
}

async fn length(c: &Client) -> f64 {
    js(c, "return Number(document.querySelector('#body-canvas').dataset.lengthMm || 0)").await.as_f64().unwrap()
}

async fn shot(c: &Client, name: &str) {
    let png = c.screenshot().await.unwrap();
    assert!(png.starts_with(b"\x89PNG"), "a PNG screenshot");
    std::fs::write(artifacts().join(name), png).unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_terminal_drives_the_simulated_robot_in_a_browser() {
    browser();
    let log = std::env::temp_dir().join(format!("vine-terminal-browser-{}.mcap", std::process::id()));
    let (_term, url) = terminal(&log);
    let port = free_port();
    let _driver = Kill(
        Command::new(DRIVER).arg(format!("--port={port}")).stdout(Stdio::null()).stderr(Stdio::null()).spawn().unwrap(),
    );
    let caps = json!({
        "goog:chromeOptions": {
            "binary": CHROMIUM,
            "args": ["--headless=new", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
                     "--disable-dev-shm-usage", "--window-size=1280,800", "--hide-scrollbars"]
        }
    });
    let caps = caps.as_object().unwrap().clone();
    let connector = hyper_util::client::legacy::connect::HttpConnector::new();
    let mut c = None;
    for _ in 0..50 {
        match ClientBuilder::new(connector.clone())
            .capabilities(caps.clone())
            .connect(&format!("http://127.0.0.1:{port}"))
            .await
        {
            Ok(client) => {
                c = Some(client);
                break;
            }
            Err(_) => tokio::time::sleep(Duration::from_millis(100)).await,
        }
    }
    let c = c.expect("chromedriver answers");
    c.set_window_size(1280, 800).await.unwrap();
    c.goto(&url).await.unwrap();
    until(
        &c,
        "telemetry on the page",
        10,
        "return !!(window.vine && window.vine.lastTelemetry && window.vine.state !== 'offline')",
    )
    .await;
    click(&c, "#btn-take").await;
    until(&c, "control", 5, "return window.vine.role === 'controller'").await;

    // Hold Grow: the body on the canvas lengthens.
    let l0 = length(&c).await;
    hold(&c, "#btn-grow", 3000).await;
    until(&c, "the grown body drawn", 5, "return Number(document.querySelector('#body-canvas').dataset.lengthMm) > 15")
        .await;
    let l1 = length(&c).await;
    assert!(l1 > l0 + 15.0, "Grow lengthened the drawn body: {l0} -> {l1} mm");
    // Released: it stops growing.
    tokio::time::sleep(Duration::from_millis(800)).await;
    let l2 = length(&c).await;
    tokio::time::sleep(Duration::from_millis(600)).await;
    assert!((length(&c).await - l2).abs() < 0.5, "released, the body stops");

    // Steer right: tendon B is pulled and the tip turns toward +x.
    hold(&c, "#btn-right", 1500).await;
    until(
        &c,
        "steered",
        5,
        "return window.vine.lastTelemetry.reels_mm[1] < -0.5 && window.vine.lastTelemetry.tip.phi_deg > 1",
    )
    .await;
    // Lock: the locked part is drawn.
    click(&c, "#btn-lock").await;
    until(&c, "locked", 5, "return window.vine.lastTelemetry.locked.length > 1").await;
    tokio::time::sleep(Duration::from_millis(500)).await;
    shot(&c, "landscape-1280x800-locked.png").await;

    // E-stop from the keyboard (Space): the state changes at once.
    let body = c.find(Locator::Css("body")).await.unwrap();
    body.send_keys(" ").await.unwrap();
    until(
        &c,
        "e-stopped",
        3,
        "return window.vine.state === 'estopped' && document.querySelector('#state').textContent.includes('estopped')",
    )
    .await;
    shot(&c, "landscape-1280x800-estopped.png").await;
    click(&c, "#btn-clear").await;
    until(&c, "cleared", 5, "return window.vine.state !== 'estopped' && window.vine.state !== 'fault'").await;
    click(&c, "#btn-reset").await;
    until(&c, "back at the base", 5, "return window.vine.lastTelemetry.reels_mm[2] < 0.5").await;

    // Plan mode: tap the target behind the overhead obstacle and drag
    // toward the approach angle (45 deg: up and to the right).
    click(&c, "#btn-plan-mode").await;
    let p = js(&c, "const r = document.querySelector('#body-canvas').getBoundingClientRect(); const q = window.vine.toCanvas(151, 272); return [r.left + q.x, r.top + q.y];").await;
    let (x, y) = (p[0].as_f64().unwrap(), p[1].as_f64().unwrap());
    let a = MouseActions::new("mouse".into())
        .then(PointerAction::MoveTo { duration: None, x: x.round(), y: y.round() })
        .then(PointerAction::Down { button: MOUSE_BUTTON_LEFT })
        .then(PointerAction::MoveTo {
            duration: Some(Duration::from_millis(200)),
            x: (x + 60.0).round(),
            y: (y - 60.0).round(),
        })
        .then(PointerAction::Up { button: MOUSE_BUTTON_LEFT });
    c.perform_actions(a).await.unwrap();
    until(&c, "a plan", 20, "return !!(window.vine.lastPlan && window.vine.lastPlan.ok)").await;
    let plan = js(&c, "return window.vine.lastPlan").await;
    let t = &plan["target"];
    assert!(
        (t["x_mm"].as_f64().unwrap() - 151.0).abs() < 4.0 && (t["y_mm"].as_f64().unwrap() - 272.0).abs() < 4.0,
        "{t}"
    );
    assert!((t["phi_deg"].as_f64().unwrap() - 45.0).abs() < 3.0, "{t}");
    assert!(plan["steps"].as_array().unwrap().len() >= 3, "{plan}");
    shot(&c, "landscape-1280x800-planned.png").await;
    click(&c, "#btn-execute").await;
    until(&c, "the run started", 10, "return !!window.vine.lastTelemetry.run").await;
    c.set_window_size(800, 1280).await.unwrap();
    tokio::time::sleep(Duration::from_millis(1500)).await;
    shot(&c, "portrait-800x1280-running.png").await;
    until(&c, "the run done", 120, "return document.querySelector('#plan-status').textContent.startsWith('done')")
        .await;
    let tel = js(&c, "return window.vine.lastTelemetry").await;
    let tip = &tel["tip"];
    let want = &plan["tip"];
    let d = (tip["x_mm"].as_f64().unwrap() - want["x_mm"].as_f64().unwrap())
        .hypot(tip["y_mm"].as_f64().unwrap() - want["y_mm"].as_f64().unwrap());
    assert!(d < 5.0, "the tip the telemetry implies is {d:.2} mm from the plan's (tolerance 5 mm)");
    tokio::time::sleep(Duration::from_millis(300)).await;
    shot(&c, "portrait-800x1280-done.png").await;
    c.close().await.unwrap();
    let _ = std::fs::remove_file(&log);
}
