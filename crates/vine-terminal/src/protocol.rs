//! The terminal's WebSocket messages: JSON text, one object per message,
//! told apart by `"type"`. People's units throughout (mm, deg, kPa, ms, s);
//! the server converts to SI at this boundary.
//!
//! ## Client to server ([`ClientMsg`])
//!
//! | type | fields | who | what |
//! |---|---|---|---|
//! | `heartbeat` | `t` (client ms, echoed) | everyone, every 250 ms | proof of life; answered by `heartbeat_ack` |
//! | `take_control` | | authenticated | free: granted now; held by a live client: that client gets `control_request` |
//! | `release_control` | | controller | control is free |
//! | `answer_request` | `allow` (bool) | controller | grant or refuse a pending `control_request` |
//! | `jog` | `what`: `grow`, `retract`, `left`, `right` | controller | one step (0.1 s at the jog rate); repeat every 100 ms while held; 300 ms without one stops the robot |
//! | `stop` | | controller | every reel stops where it is, growth off |
//! | `estop` | | any authenticated client | emergency stop: motors off, pressures vented, latched |
//! | `clear_fault` | | controller | clear a latched fault or e-stop |
//! | `lock` / `unlock` | | controller | lock the body as it stands / release it |
//! | `set_pressure` | `which`: `main` or `locking`, `kpa` | controller | a pressure set point within the limits |
//! | `plan` | `x_mm`, `y_mm`, `phi_deg`, `max_locks` (0..=2) | authenticated | plan to a target (world frame); answered by `plan` to the asker |
//! | `execute` | | controller | run the asker's last plan |
//! | `pause` / `resume` / `abort` | | controller | pause holds after the current step; abort stops now |
//! | `reset_sim` | | controller, `--device sim` | the simulated robot back at the base |
//! | `home` | `reel` (a name: `tendon-a`, `main`, ...), `at_zero`: true | controller | a person confirms the reel is at its zero: its position becomes 0 mm (nothing moves) |
//!
//! Any message may carry `id` (a number); replies to it carry the same.
//!
//! ## Server to client ([`ServerMsg`])
//!
//! | type | when |
//! |---|---|
//! | `welcome` | on connect: the client's id and role, the robot, the scene, the limits, the timing |
//! | `telemetry` | 20 times a second: device state, reels, pressures, the body as drawn, link state, controller, run progress |
//! | `control` | whenever the controller changes (to everyone) |
//! | `control_request` | to the controller: another client asks for control |
//! | `ack` / `error` | the answer to a message: done, or why not (one line) |
//! | `heartbeat_ack` | the answer to a heartbeat (its `t`), for the page's latency |
//! | `plan` | the answer to `plan`: the steps and shapes, or the reason and the nearest reachable pose |
//! | `run` | a plan run's events (to everyone) |

use serde::{Deserialize, Serialize};

/// The largest message the server reads (bytes); longer ones get an error
/// reply and change nothing. Past [`HARD_LIMIT`] the server closes the
/// socket (close code 1009, saying why).
pub const MAX_MESSAGE: usize = 16 * 1024;

/// Past this a message is not even buffered: an error reply and a close
/// frame (1009, message too big), and the rest of it is never read.
pub const HARD_LIMIT: usize = 1 << 20;

/// A message from the page.
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(tag = "type", rename_all = "snake_case", deny_unknown_fields)]
pub enum ClientMsg {
    /// Proof of life.
    Heartbeat {
        /// The client's clock (ms), echoed.
        #[serde(default)]
        t: f64,
        /// Reply id.
        #[serde(default)]
        id: Option<f64>,
    },
    /// Ask for control.
    TakeControl {
        /// Reply id.
        #[serde(default)]
        id: Option<f64>,
    },
    /// Give control up.
    ReleaseControl {
        /// Reply id.
        #[serde(default)]
        id: Option<f64>,
    },
    /// The holder's answer to a request.
    AnswerRequest {
        /// Grant (true) or refuse.
        allow: bool,
        /// Reply id.
        #[serde(default)]
        id: Option<f64>,
    },
    /// One jog step.
    Jog {
        /// What to jog.
        what: JogWhat,
        /// Reply id.
        #[serde(default)]
        id: Option<f64>,
    },
    /// Stop every reel.
    Stop {
        /// Reply id.
        #[serde(default)]
        id: Option<f64>,
    },
    /// Emergency stop.
    Estop {
        /// Reply id.
        #[serde(default)]
        id: Option<f64>,
    },
    /// Clear a latched fault.
    ClearFault {
        /// Reply id.
        #[serde(default)]
        id: Option<f64>,
    },
    /// Lock the body as it stands.
    Lock {
        /// Reply id.
        #[serde(default)]
        id: Option<f64>,
    },
    /// Release the lock.
    Unlock {
        /// Reply id.
        #[serde(default)]
        id: Option<f64>,
    },
    /// A pressure set point.
    SetPressure {
        /// Which pressure.
        which: Which,
        /// The set point (kPa).
        kpa: f64,
        /// Reply id.
        #[serde(default)]
        id: Option<f64>,
    },
    /// Plan to a target (world frame).
    Plan {
        /// Target x (mm).
        x_mm: f64,
        /// Target y (mm).
        y_mm: f64,
        /// Approach angle (deg, clockwise from +y).
        phi_deg: f64,
        /// Most lock events (0..=2).
        #[serde(default = "default_locks")]
        max_locks: u32,
        /// Reply id.
        #[serde(default)]
        id: Option<f64>,
    },
    /// Run the last plan.
    Execute {
        /// Reply id.
        #[serde(default)]
        id: Option<f64>,
    },
    /// Hold after the current step.
    Pause {
        /// Reply id.
        #[serde(default)]
        id: Option<f64>,
    },
    /// Go on after a pause.
    Resume {
        /// Reply id.
        #[serde(default)]
        id: Option<f64>,
    },
    /// Stop the run now.
    Abort {
        /// Reply id.
        #[serde(default)]
        id: Option<f64>,
    },
    /// The simulated robot back at the base.
    ResetSim {
        /// Reply id.
        #[serde(default)]
        id: Option<f64>,
    },
    /// Reel `reel` is at its zero (a person says so): its position
    /// reference from here. Nothing moves.
    Home {
        /// The reel's name (`tendon-a`, `main`, `locking-b`, ...).
        reel: String,
        /// The person's confirmation: must be true.
        at_zero: bool,
        /// Reply id.
        #[serde(default)]
        id: Option<f64>,
    },
}

fn default_locks() -> u32 {
    1
}

/// What a jog moves.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum JogWhat {
    /// Pay the main reel out at the grow pressure.
    Grow,
    /// Take the main reel in below the growth threshold.
    Retract,
    /// Bend toward -x (pull tendon A, or release B).
    Left,
    /// Bend toward +x (pull tendon B, or release A).
    Right,
}

/// Which pressure.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Which {
    /// The main body's.
    Main,
    /// The locking bodies'.
    Locking,
}

impl ClientMsg {
    /// The reply id, if any.
    pub fn id(&self) -> Option<f64> {
        use ClientMsg::*;
        match self {
            Heartbeat { id, .. }
            | TakeControl { id }
            | ReleaseControl { id }
            | AnswerRequest { id, .. }
            | Jog { id, .. }
            | Stop { id }
            | Estop { id }
            | ClearFault { id }
            | Lock { id }
            | Unlock { id }
            | SetPressure { id, .. }
            | Plan { id, .. }
            | Execute { id }
            | Pause { id }
            | Resume { id }
            | Abort { id }
            | ResetSim { id }
            | Home { id, .. } => *id,
        }
    }

    /// The message's name, as in `"type"`.
    pub fn name(&self) -> &'static str {
        use ClientMsg::*;
        match self {
            Heartbeat { .. } => "heartbeat",
            TakeControl { .. } => "take_control",
            ReleaseControl { .. } => "release_control",
            AnswerRequest { .. } => "answer_request",
            Jog { .. } => "jog",
            Stop { .. } => "stop",
            Estop { .. } => "estop",
            ClearFault { .. } => "clear_fault",
            Lock { .. } => "lock",
            Unlock { .. } => "unlock",
            SetPressure { .. } => "set_pressure",
            Plan { .. } => "plan",
            Execute { .. } => "execute",
            Pause { .. } => "pause",
            Resume { .. } => "resume",
            Abort { .. } => "abort",
            ResetSim { .. } => "reset_sim",
            Home { .. } => "home",
        }
    }

    /// Whether only the controller may send it.
    pub fn needs_control(&self) -> bool {
        use ClientMsg::*;
        matches!(
            self,
            Jog { .. }
                | Stop { .. }
                | ClearFault { .. }
                | Lock { .. }
                | Unlock { .. }
                | SetPressure { .. }
                | Execute { .. }
                | Pause { .. }
                | Resume { .. }
                | Abort { .. }
                | ResetSim { .. }
                | Home { .. }
                | ReleaseControl { .. }
                | AnswerRequest { .. }
        )
    }
}

/// Parse one message: the value, or a one-line reason naming the field.
pub fn parse(text: &str) -> Result<ClientMsg, String> {
    if text.len() > MAX_MESSAGE {
        return Err(format!("message of {} bytes is over the {MAX_MESSAGE}-byte limit; nothing was done", text.len()));
    }
    let msg: ClientMsg = serde_json::from_str(text).map_err(|e| {
        let what = e.to_string();
        let what = what.rsplit_once(" at line").map_or(what.as_str(), |(w, _)| w);
        format!("malformed message: {}; nothing was done", tame(what))
    })?;
    check(&msg)?;
    Ok(msg)
}

/// The `id` of a message [`parse`] refused, when it is JSON with a finite
/// number there: its error reply carries it, as any reply does.
pub fn id_of(text: &str) -> Option<f64> {
    if text.len() > MAX_MESSAGE {
        return None;
    }
    #[derive(Deserialize)]
    struct Id {
        id: Option<serde_json::Value>,
    }
    let v: Id = serde_json::from_str(text).ok()?;
    v.id?.as_f64().filter(|x| x.is_finite())
}

/// The longest reason [`tame`] gives (characters).
const MOST_SAID: usize = 400;

/// serde's reason, which quotes the client's text (an unknown type or
/// field between backticks, a string value in double quotes), with every
/// quoted piece escaped and cut short as every echo is
/// ([`vine_model::error::Clean`]), control characters outside them escaped
/// too, and the whole at most [`MOST_SAID`] characters: one short line.
fn tame(what: &str) -> String {
    use core::fmt::Write;
    use vine_model::error::Clean;
    let mut out = String::new();
    // The quote that opened the piece being read, the piece, and whether
    // the last character was a backslash (inside double quotes).
    let mut piece: Option<(char, String, bool)> = None;
    for c in what.chars() {
        match &mut piece {
            Some((q, text, after_backslash)) => {
                if c == *q && !*after_backslash {
                    let _ = write!(out, "{}{c}", Clean(text));
                    piece = None;
                } else {
                    *after_backslash = *q == '"' && c == '\\' && !*after_backslash;
                    text.push(c);
                }
            }
            None => {
                let _ = write!(out, "{}", Clean(c.encode_utf8(&mut [0; 4])));
                if c == '`' || c == '"' {
                    piece = Some((c, String::new(), false));
                }
            }
        }
    }
    if let Some((_, text, _)) = piece {
        let _ = write!(out, "{}", Clean(&text));
    }
    match out.char_indices().nth(MOST_SAID) {
        Some((end, _)) => format!("{}...", &out[..end]),
        None => out,
    }
}

/// Values a message's fields must take (beyond their types).
fn check(msg: &ClientMsg) -> Result<(), String> {
    let finite = |field: &str, v: f64, allowed: &str, ok: bool| {
        if v.is_finite() && ok {
            Ok(())
        } else {
            Err(format!("{field} = {}: expected {allowed}; nothing was done", vine_model::units::number_text(v)))
        }
    };
    match *msg {
        ClientMsg::SetPressure { kpa, .. } => finite("kpa", kpa, "a pressure from 0 kPa to the cap", kpa >= 0.0),
        ClientMsg::Plan { x_mm, y_mm, phi_deg, max_locks, .. } => {
            finite("x_mm", x_mm, "a coordinate within 1 km (in mm)", x_mm.abs() <= 1e6)?;
            finite("y_mm", y_mm, "a coordinate within 1 km (in mm)", y_mm.abs() <= 1e6)?;
            finite("phi_deg", phi_deg, "an angle within +-3600 deg", phi_deg.abs() <= 3600.0)?;
            if max_locks > 2 {
                return Err(format!("max_locks = {max_locks}: expected 0, 1 or 2; nothing was done"));
            }
            Ok(())
        }
        ClientMsg::Heartbeat { t, .. } => finite("t", t, "a finite number (ms)", true),
        ClientMsg::Home { at_zero: false, .. } => Err("at_zero = false: expected true (a person confirms the reel is \
             at its zero: its position becomes 0 mm; nothing moves); nothing was done"
            .into()),
        _ => Ok(()),
    }
}

/// A point of a drawn body (mm, world frame).
pub type PointMm = [f64; 2];

/// A pose in people's units.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct PoseMm {
    /// x (mm).
    pub x_mm: f64,
    /// y (mm).
    pub y_mm: f64,
    /// Heading (deg, clockwise from +y).
    pub phi_deg: f64,
}

impl PoseMm {
    /// From SI.
    pub fn of(p: vine_model::Pose) -> Self {
        PoseMm { x_mm: p.x * 1e3, y_mm: p.y * 1e3, phi_deg: p.phi.to_degrees() }
    }
}

/// The reader's contract, for the fuzz target (`fuzz/fuzz_targets/terminal_message.rs`)
/// and the corpus test: any text gives a message whose numbers are finite
/// and in range, or a one-line error that says nothing was done; never a
/// panic.
pub fn fuzz_check(text: &str) {
    // The id an error reply carries is a finite number or none.
    assert!(id_of(text).is_none_or(f64::is_finite));
    match parse(text) {
        Ok(m) => {
            if let ClientMsg::SetPressure { kpa, .. } = m {
                assert!(kpa.is_finite() && kpa >= 0.0);
            }
            if let ClientMsg::Plan { x_mm, y_mm, phi_deg, max_locks, .. } = m {
                assert!(x_mm.is_finite() && y_mm.is_finite() && phi_deg.is_finite() && max_locks <= 2);
            }
            if let ClientMsg::Home { at_zero, .. } = &m {
                assert!(*at_zero, "homing only as confirmed");
            }
            assert!(!m.name().is_empty());
        }
        Err(e) => {
            assert!(!e.is_empty() && !e.chars().any(char::is_control), "one line, escaped: {e:?}");
            assert!(e.chars().count() <= MOST_SAID + 100, "short: {e:?}");
            assert!(e.contains("nothing was done"), "{e:?}");
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_message_of_the_api_document_parses() {
        let doc = include_str!("../../../docs/terminal.md");
        let block = doc.split("## Client to server").nth(1).and_then(|s| s.split("```json").nth(1)).unwrap();
        let block = block.split("```").next().unwrap();
        let mut n = 0;
        for line in block.lines().filter(|l| l.starts_with('{')) {
            let m = parse(line).unwrap_or_else(|e| panic!("{line}: {e}"));
            assert!(line.contains(&format!("\"{}\"", m.name())), "{line}");
            n += 1;
        }
        assert_eq!(n, 18, "every client message type is shown once");
    }

    #[test]
    fn bad_values_are_named_with_what_is_allowed() {
        let e = parse(r#"{"type":"set_pressure","which":"main","kpa":-3}"#).unwrap_err();
        assert_eq!(e, "kpa = -3: expected a pressure from 0 kPa to the cap; nothing was done");
        let e = parse(r#"{"type":"plan","x_mm":0,"y_mm":0,"phi_deg":0,"max_locks":3}"#).unwrap_err();
        assert_eq!(e, "max_locks = 3: expected 0, 1 or 2; nothing was done");
        let e = parse(r#"{"type":"jog"}"#).unwrap_err();
        assert!(e.starts_with("malformed message: missing field `what`"), "{e}");
        assert!(parse(&" ".repeat(MAX_MESSAGE + 1)).unwrap_err().contains("over the 16384-byte limit"));
        let e = parse(r#"{"type":"set_pressure","which":"main","kpa":-1e300}"#).unwrap_err();
        assert_eq!(e, "kpa = -1e300: expected a pressure from 0 kPa to the cap; nothing was done");
        let e = parse(r#"{"type":"home","reel":"main","at_zero":false}"#).unwrap_err();
        assert!(e.starts_with("at_zero = false: expected true (a person confirms"), "{e}");
        let e = parse(r#"{"type":"home","reel":"main"}"#).unwrap_err();
        assert!(e.starts_with("malformed message: missing field `at_zero`"), "{e}");
    }

    #[test]
    fn a_refused_message_names_its_id() {
        assert_eq!(id_of(r#"{"type":"set_pressure","which":"main","kpa":-3,"id":7}"#), Some(7.0));
        assert_eq!(id_of(r#"{"type":"fly","id":8.5}"#), Some(8.5));
        assert_eq!(id_of(r#"{"type":"jog","what":"up","id":"x"}"#), None);
        assert_eq!(id_of(r#"{"type":"jog""#), None);
        assert_eq!(id_of("[1,2]"), None);
    }

    #[test]
    fn the_client_text_an_error_quotes_is_escaped_and_cut_short() {
        // serde quotes an unknown type or field raw, between backticks.
        let e = parse("{\"type\":\"a\\nb\\u001b[31m\"}").unwrap_err();
        assert!(
            e.starts_with("malformed message: unknown variant `a\\nb\\u{1b}[31m`, expected one of `heartbeat`"),
            "{e}"
        );
        assert!(e.ends_with("`reset_sim`, `home`; nothing was done"), "{e}");
        let e = parse(r#"{"type":"jog","what":"grow","\u0007x":1}"#).unwrap_err();
        assert_eq!(e, "malformed message: unknown field `\\u{7}x`, expected `what` or `id`; nothing was done");
        // A long one: 60 characters of it, then "...".
        let e = parse(&format!(r#"{{"type":"{}"}}"#, "y".repeat(5000))).unwrap_err();
        assert!(e.starts_with(&format!("malformed message: unknown variant `{}...`, expected", "y".repeat(60))), "{e}");
        assert!(e.chars().count() < 400, "{e}");
        // A string value in double quotes (serde escapes it), cut short; a
        // quote inside it does not end it early.
        let e = parse(&format!(r#"{{"type":"heartbeat","t":"\"{}"}}"#, "z".repeat(5000))).unwrap_err();
        assert!(
            e.starts_with(&format!(
                r#"malformed message: invalid type: string "\"{}...", expected f64"#,
                "z".repeat(58)
            )),
            "{e}"
        );
        // Backticks and quotes without end never make a long message.
        for text in ["`".repeat(8000), "\\\"`".repeat(3000), "x`".repeat(5000)] {
            let e = parse(&format!(r#"{{"type":"{text}"}}"#)).unwrap_err();
            assert!(e.chars().count() <= MOST_SAID + 40 && !e.chars().any(char::is_control), "{e}");
        }
    }
}
