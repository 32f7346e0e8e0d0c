//! The terminal on a rig as a board would be: reels without a position
//! reference, a session that ends with a goodbye however the terminal
//! stops, `vine estop` reaching the device through the running terminal,
//! and the loop's timing and the link's counts on the page. The board is
//! the simulated robot served on a pseudo-terminal, opened as a serial
//! port.

use std::time::Duration;

use serde_json::{Value, json};
use vine_host::link::SerialLink;
use vine_host::session::Session;
use vine_protocol::{DeviceState, faults};
use vine_terminal::{Options, Terminal};

mod common;
use common::*;

/// What a new host finds on the device at `path` after `wait`: its state
/// and latched faults (the session it opens ends with a goodbye).
async fn next_host_finds(path: &str, wait: Duration) -> (DeviceState, u16) {
    tokio::time::sleep(wait).await;
    let path = path.to_string();
    tokio::task::spawn_blocking(move || {
        let link = SerialLink::open(&path, vine_host::link::DEFAULT_BAUD).expect("the port is free again");
        let mut s = Session::new(link, None);
        s.hello().expect("the device answers the next host");
        s.poll(Duration::from_millis(100)).unwrap_or(());
        let t = s.telemetry().expect("telemetry").clone();
        let faults = s.faults();
        s.goodbye().unwrap();
        (t.state, faults)
    })
    .await
    .unwrap()
}

/// Grow a little over the serial line, so the device's watchdog is armed
/// and something moved.
async fn drive_a_little(t: &Terminal) {
    let mut a = connect(t.addr, Some(&t.token)).await;
    take(&mut a).await;
    jogs(&mut a, "grow", 4, 10.0).await;
    let r = ask(&mut a, json!({"type": "stop"}), 20.0).await;
    assert_eq!(r["type"], "ack", "{r}");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn stopping_the_terminal_ends_the_session_with_a_goodbye() {
    let dev = PtyDevice::start(vine_sim::SimOptions::default());
    let t = Terminal::start(Options { device: dev.spec(), ..options("127.0.0.1:0") }).await.unwrap();
    drive_a_little(&t).await;
    t.stop().await.unwrap();
    // Past the device's 100 ms watchdog: a session left without a goodbye
    // would have latched it.
    let (state, faults) = next_host_finds(&dev.path, Duration::from_millis(200)).await;
    assert_eq!(faults & faults::WATCHDOG, 0, "the watchdog latched: state {state:?}, faults {faults:#x}");
    assert_eq!(faults, 0, "{state:?}");
    assert_ne!(state, DeviceState::Fault);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_terminal_dropped_without_stop_ends_its_session_too() {
    let dev = PtyDevice::start(vine_sim::SimOptions::default());
    let t = Terminal::start(Options { device: dev.spec(), ..options("127.0.0.1:0") }).await.unwrap();
    drive_a_little(&t).await;
    // A front that fails after the start drops its terminal: the device
    // thread still stops the robot, says goodbye and lets the port go.
    drop(t);
    let (state, faults) = next_host_finds(&dev.path, Duration::from_millis(1000)).await;
    assert_eq!(faults & faults::WATCHDOG, 0, "the watchdog latched: state {state:?}, faults {faults:#x}");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn vine_estop_reaches_a_device_the_terminal_holds() {
    let dev = PtyDevice::start(vine_sim::SimOptions::default());
    let t = Terminal::start(Options { device: dev.spec(), ..options("127.0.0.1:0") }).await.unwrap();
    let mut a = connect(t.addr, Some(&t.token)).await;
    take(&mut a).await;
    let estop = |path: String| async move {
        tokio::task::spawn_blocking(move || vine_host::control::request_estop(&path)).await.unwrap()
    };
    // Outside a run: `vine estop --device serial:PATH` asks the terminal,
    // which sends the emergency stop; the page shows it like any other,
    // and says where it came from.
    assert!(estop(dev.path.clone()).await.expect("the terminal answers"), "no terminal listened");
    let said = next(&mut a, "error").await;
    assert!(said["message"].as_str().unwrap().starts_with("emergency stop from `vine estop`"), "{said}");
    until(&mut a, "e-stopped", |t| t["state"] == "estopped").await;
    let r = ask(&mut a, json!({"type": "clear_fault"}), 2.0).await;
    assert_eq!(r["type"], "ack", "{r}");
    until(&mut a, "cleared", |t| t["state"] != "estopped").await;
    // During a plan run: the run ends at once, saying why.
    send(&mut a, json!({"type": "plan", "x_mm": 100, "y_mm": 350, "phi_deg": 30, "max_locks": 1, "id": 3})).await;
    assert_eq!(next(&mut a, "plan").await["ok"], true);
    send(&mut a, json!({"type": "execute", "id": 4})).await;
    assert_eq!(next(&mut a, "run").await["event"], "step");
    tokio::time::sleep(Duration::from_millis(300)).await;
    assert!(estop(dev.path.clone()).await.unwrap());
    let end = loop {
        let e = next(&mut a, "run").await;
        if !matches!(e["event"].as_str(), Some("step" | "reached")) {
            break e;
        }
    };
    assert_eq!(end["event"], "failed", "{end}");
    let why = end["message"].as_str().unwrap();
    assert!(why.contains("`vine estop`") && why.contains("Clear fault"), "{end}");
    until(&mut a, "e-stopped in the run", |t| t["state"] == "estopped" && t["run"].is_null()).await;
    drop(a);
    t.stop().await.unwrap();
    // The terminal gone, nobody listens there.
    assert!(!estop(dev.path.clone()).await.unwrap(), "the control socket outlived the terminal");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_loop_timing_and_the_link_counts_reach_the_page() {
    let dev = PtyDevice::start(vine_sim::SimOptions::default());
    let t = Terminal::start(Options { device: dev.spec(), ..options("127.0.0.1:0") }).await.unwrap();
    let mut a = connect(t.addr, Some(&t.token)).await;
    let tel = next(&mut a, "telemetry").await;
    let tel = if tel["state"] == "offline" { next(&mut a, "telemetry").await } else { tel };
    let s = &tel["stats"];
    let n = |k: &str| s[k].as_u64().unwrap_or_else(|| panic!("stats.{k} in {tel}"));
    assert!(n("step_mean_us") <= n("step_max_us"), "{s}");
    // A pseudo-terminal loses nothing and corrupts nothing.
    assert_eq!((n("bad_frames"), n("dropped_frames")), (0, 0), "{s}");
    let _ = n("late_steps");
    drop(a);
    t.stop().await.unwrap();
}

/// The names of an `unhomed` list.
fn names(v: &Value) -> Vec<String> {
    v.as_array().unwrap_or_else(|| panic!("a list: {v}")).iter().map(|n| n.as_str().unwrap().to_string()).collect()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn an_unhomed_board_is_shown_and_driven_within_what_it_allows() {
    let dev = PtyDevice::start(vine_sim::SimOptions { unhomed: true, ..Default::default() });
    let t = Terminal::start(Options { device: dev.spec(), ..options("127.0.0.1:0") }).await.unwrap();
    let mut a = connect(t.addr, Some(&t.token)).await;
    let w = next(&mut a, "welcome").await;
    let all = ["tendon-a", "tendon-b", "main", "locking-a", "locking-b"];
    assert_eq!(names(&w["reels"]), all, "{w}");
    let tel = until(&mut a, "telemetry", |t| t["state"] != "offline").await;
    assert_eq!(names(&tel["unhomed"]), all, "{tel}");
    assert_eq!(tel["certain"], false, "{tel}");
    let why = tel["uncertain"].to_string();
    assert!(why.contains("not homed") && why.contains("tendon-a, tendon-b, main"), "{why}");
    take(&mut a).await;
    // Growing needs targets, which an unhomed device refuses: said in words,
    // naming the reels, with the terminal's way out.
    let r = ask(&mut a, json!({"type": "jog", "what": "grow"}), 2.0).await;
    assert_eq!(r["type"], "error", "{r}");
    let m = r["message"].as_str().unwrap();
    assert!(m.starts_with("jog grow: ") && m.contains("not homed") && m.contains("Home here"), "{m}");
    assert!(!m.contains("Unhomed;"), "the device's wording for the command line: {m}");
    let r = ask(&mut a, json!({"type": "set_pressure", "which": "main", "kpa": 10}), 3.0).await;
    assert!(r["message"].as_str().unwrap().contains("not homed"), "{r}");
    // Small jogs are the device's to allow: steering moves; one press
    // moves an unhomed reel at most the device's unhomed jog (20 mm).
    let mut refused = None;
    for i in 0..40 {
        let r = ask(&mut a, json!({"type": "jog", "what": "left"}), 100.0 + i as f64).await;
        if r["type"] == "error" {
            refused = Some((i, r));
            break;
        }
        tokio::time::sleep(Duration::from_millis(90)).await;
    }
    let (i, r) = refused.expect("a press of an unhomed reel ends at its unhomed jog");
    assert!(i > 5, "steering moved before it was refused: {r}");
    assert!(r["message"].as_str().unwrap().contains("20 mm"), "{r}");
    let r = ask(&mut a, json!({"type": "stop"}), 200.0).await;
    assert_eq!(r["type"], "ack", "{r}");
    let tel = until(&mut a, "held", |t| t["state"] == "holding" || t["state"] == "idle").await;
    let pulled = tel["reels_mm"][0].as_f64().unwrap();
    assert!((-20.5..-5.0).contains(&pulled), "tendon A pulled, at most 20 mm: {tel}");
    // Given back, near its zero (steering right releases A first).
    for i in 0..60 {
        let r = ask(&mut a, json!({"type": "jog", "what": "right"}), 300.0 + i as f64).await;
        if r["message"].as_str().is_some_and(|m| m.contains("press again")) {
            ask(&mut a, json!({"type": "stop"}), 390.0).await;
            continue;
        }
        assert_eq!(r["type"], "ack", "{r}");
        tokio::time::sleep(Duration::from_millis(90)).await;
        // Near its zero, and not past it: a jog more would pull tendon B,
        // which a body of no length cannot take once the reels are homed.
        if next(&mut a, "telemetry").await["reels_mm"][0].as_f64().unwrap() > -1.5 {
            break;
        }
    }
    ask(&mut a, json!({"type": "stop"}), 400.0).await;
    // Homing: the controller's, confirmed, by a reel's name.
    let mut b = connect(t.addr, Some(&t.token)).await;
    let r = ask(&mut b, json!({"type": "home", "reel": "main", "at_zero": true}), 5.0).await;
    assert!(r["message"].as_str().unwrap().contains("only the controller"), "{r}");
    let r = ask(&mut a, json!({"type": "home", "reel": "main", "at_zero": false}), 6.0).await;
    assert_eq!(r["type"], "error", "{r}");
    assert!(r["message"].as_str().unwrap().starts_with("at_zero = false: expected true"), "{r}");
    let r = ask(&mut a, json!({"type": "home", "reel": "elbow\u{1b}", "at_zero": true}), 7.0).await;
    let m = r["message"].as_str().unwrap();
    assert!(m.contains(r#""elbow\u{1b}""#) && m.contains("tendon-a, tendon-b, main, locking-a, locking-b"), "{m}");
    for (i, reel) in all.iter().enumerate() {
        let r = ask(&mut a, json!({"type": "home", "reel": reel, "at_zero": true}), 10.0 + i as f64).await;
        assert_eq!(r["type"], "ack", "{reel}: {r}");
        let left = until(&mut a, "homed", |t| !names(&t["unhomed"]).contains(&reel.to_string())).await;
        assert_eq!(names(&left["unhomed"]), all[i + 1..], "{left}");
    }
    let tel = until(&mut a, "certain", |t| t["certain"] == true).await;
    assert!(tel["uncertain"].as_array().unwrap().is_empty(), "{tel}");
    // Homed, it grows.
    jogs(&mut a, "grow", 5, 500.0).await;
    ask(&mut a, json!({"type": "stop"}), 600.0).await;
    tokio::time::sleep(Duration::from_millis(300)).await;
    assert!(main_reel(&mut a).await > 1.0, "grown once homed");
    drop((a, b));
    t.stop().await.unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_simulated_robot_starts_unhomed_on_request_and_again_after_a_reset() {
    let t = Terminal::start(Options { unhomed: true, ..options("127.0.0.1:0") }).await.unwrap();
    let mut a = connect(t.addr, Some(&t.token)).await;
    let all = ["tendon-a", "tendon-b", "main", "locking-a", "locking-b"];
    let tel = until(&mut a, "telemetry", |t| t["state"] != "offline").await;
    assert_eq!(names(&tel["unhomed"]), all, "{tel}");
    take(&mut a).await;
    // A plan needs every reel homed: said before anything moves.
    send(&mut a, json!({"type": "plan", "x_mm": 100, "y_mm": 350, "phi_deg": 30, "max_locks": 1, "id": 3})).await;
    assert_eq!(next(&mut a, "plan").await["ok"], true);
    let r = ask(&mut a, json!({"type": "execute"}), 4.0).await;
    let m = r["message"].as_str().unwrap();
    assert!(
        m.starts_with("execute: tendon-a, tendon-b, main, locking-a and locking-b are not homed: a plan needs"),
        "{m}"
    );
    for (i, reel) in all.iter().enumerate() {
        let r = ask(&mut a, json!({"type": "home", "reel": reel, "at_zero": true}), 10.0 + i as f64).await;
        assert_eq!(r["type"], "ack", "{r}");
    }
    until(&mut a, "homed", |t| names(&t["unhomed"]).is_empty() && t["certain"] == true).await;
    // Reset: a board just powered on again, so not homed again.
    let r = ask(&mut a, json!({"type": "reset_sim"}), 20.0).await;
    assert!(r["what"].as_str().unwrap().contains("not homed"), "{r}");
    let tel = until(&mut a, "unhomed again", |t| names(&t["unhomed"]).len() == 5).await;
    assert_eq!(tel["certain"], false, "{tel}");
    drop(a);
    t.stop().await.unwrap();
}
