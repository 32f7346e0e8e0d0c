//! The telemetry log: every command and every device frame, as it happens,
//! in an MCAP file with JSON-schema channels that Foxglove and other MCAP
//! viewers open.
//!
//! Channels (all `json` messages with a `jsonschema` schema):
//!
//! | topic | schema | what |
//! |---|---|---|
//! | `/vine/command` | `vine.Command` | every frame the host sends |
//! | `/vine/telemetry` | `vine.Telemetry` | every telemetry frame, in people's units |
//! | `/vine/device` | `vine.DeviceMessage` | every other device frame (acks, nacks, faults, hello-ack) |
//! | `/vine/shape/predicted` | `foxglove.SceneUpdate` | the plan's body after each step, a line strip |
//! | `/vine/shape/measured` | `foxglove.SceneUpdate` | the body the telemetry implies, a line strip |
//! | `/vine/event` | `vine.Event` | progress and verdicts, one line each |
//!
//! Log time is nanoseconds since the Unix epoch on the host's clock. The
//! writer finishes its chunk at least every second ([`FLUSH_EVERY`]), so a
//! host killed mid-run loses under a second, and a reader that ignores the
//! missing end (`mcap::read::Options::IgnoreEndMagic`) reads the rest.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use serde::Serialize;
use serde_json::json;
use vine_model::{Arc, Pose};
use vine_protocol::{DeviceMsg, Frame, HostMsg, Telemetry};

/// The longest the writer keeps messages in an unfinished chunk.
pub const FLUSH_EVERY: Duration = Duration::from_secs(1);

/// Body points per metre of a drawn shape.
const SHAPE_POINTS_PER_M: f64 = 200.0;

/// Why the log could not be written.
#[derive(Debug, thiserror::Error)]
pub enum LogError {
    /// The file.
    #[error("telemetry log {path}: {source}")]
    Io {
        /// Its path.
        path: PathBuf,
        /// What went wrong.
        source: std::io::Error,
    },
    /// The MCAP writer.
    #[error("telemetry log {path}: {source}")]
    Mcap {
        /// Its path.
        path: PathBuf,
        /// What went wrong.
        source: mcap::McapError,
    },
}

/// Which body a shape message draws.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ShapeKind {
    /// The plan's prediction.
    Predicted,
    /// What the telemetry implies.
    Measured,
}

/// An open telemetry log.
pub struct Recorder {
    path: PathBuf,
    writer: mcap::Writer<BufWriter<File>>,
    command: u16,
    telemetry: u16,
    device: u16,
    predicted: u16,
    measured: u16,
    event: u16,
    sequence: u32,
    last_flush: Instant,
}

/// A permissive JSON schema for a named object.
fn object_schema(title: &str, properties: serde_json::Value) -> Vec<u8> {
    serde_json::to_vec(&json!({ "title": title, "type": "object", "properties": properties })).expect("json")
}

/// The JSON schema of `foxglove.SceneUpdate` for the fields written here
/// (entities of line strips).
fn scene_update_schema() -> Vec<u8> {
    let vec3 = json!({"type": "object", "properties": {"x": {"type": "number"}, "y": {"type": "number"}, "z": {"type": "number"}}});
    let quat = json!({"type": "object", "properties": {"x": {"type": "number"}, "y": {"type": "number"}, "z": {"type": "number"}, "w": {"type": "number"}}});
    let color = json!({"type": "object", "properties": {"r": {"type": "number"}, "g": {"type": "number"}, "b": {"type": "number"}, "a": {"type": "number"}}});
    let time = json!({"type": "object", "properties": {"sec": {"type": "integer"}, "nsec": {"type": "integer"}}});
    let line = json!({
        "type": "object",
        "properties": {
            "type": {"type": "integer", "description": "0 line strip, 1 line loop, 2 line list"},
            "pose": {"type": "object", "properties": {"position": vec3, "orientation": quat}},
            "thickness": {"type": "number"},
            "scale_invariant": {"type": "boolean"},
            "points": {"type": "array", "items": vec3},
            "color": color,
            "colors": {"type": "array", "items": color},
            "indices": {"type": "array", "items": {"type": "integer"}}
        }
    });
    let entity = json!({
        "type": "object",
        "properties": {
            "timestamp": time,
            "frame_id": {"type": "string"},
            "id": {"type": "string"},
            "lifetime": time,
            "frame_locked": {"type": "boolean"},
            "metadata": {"type": "array"},
            "arrows": {"type": "array"}, "cubes": {"type": "array"}, "spheres": {"type": "array"},
            "cylinders": {"type": "array"}, "lines": {"type": "array", "items": line},
            "triangles": {"type": "array"}, "texts": {"type": "array"}, "models": {"type": "array"}
        }
    });
    serde_json::to_vec(&json!({
        "title": "foxglove.SceneUpdate",
        "type": "object",
        "properties": {
            "deletions": {"type": "array"},
            "entities": {"type": "array", "items": entity}
        }
    }))
    .expect("json")
}

/// Nanoseconds since the Unix epoch, now.
pub fn now_ns() -> u64 {
    SystemTime::now().duration_since(UNIX_EPOCH).map_or(0, |d| d.as_nanos() as u64)
}

/// Telemetry in people's units, as the log writes it.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct TelemetryRecord {
    /// The device's frame sequence number.
    pub seq: u32,
    /// Device time (s).
    pub device_time_s: f64,
    /// State machine.
    pub state: String,
    /// Fault flags.
    pub faults: u16,
    /// Last host frame applied.
    pub last_applied: u32,
    /// Reel positions (mm): tendons, main, locking.
    pub reel_position_mm: Vec<f64>,
    /// Reel rates (mm/s).
    pub reel_rate_mm_s: Vec<f64>,
    /// Main-body pressure (kPa).
    pub main_pressure_kpa: f64,
    /// Locking pressure (kPa).
    pub locking_pressure_kpa: f64,
}

impl TelemetryRecord {
    /// Of a telemetry frame.
    pub fn of(seq: u32, t: &Telemetry) -> Self {
        TelemetryRecord {
            seq,
            device_time_s: t.time_us as f64 * 1e-6,
            state: format!("{:?}", t.state),
            faults: t.faults,
            last_applied: t.last_applied,
            reel_position_mm: t.reels.iter().map(|r| r.position_m as f64 * 1e3).collect(),
            reel_rate_mm_s: t.reels.iter().map(|r| r.rate_m_s as f64 * 1e3).collect(),
            main_pressure_kpa: t.main_pressure_pa as f64 * 1e-3,
            locking_pressure_kpa: t.locking_pressure_pa as f64 * 1e-3,
        }
    }
}

/// Points along a body (world frame), about [`SHAPE_POINTS_PER_M`] per
/// metre, base first.
pub fn body_points(base: Pose, arcs: &[Arc]) -> Vec<(f64, f64)> {
    let total: f64 = arcs.iter().map(|a| a.length).sum();
    let n = ((total * SHAPE_POINTS_PER_M).ceil() as usize).clamp(1, 100_000);
    (0..=n)
        .filter_map(|i| {
            let s = total * i as f64 / n as f64;
            let p = if arcs.is_empty() { Some(Pose::BASE) } else { vine_model::body_pose(arcs, s) };
            p.map(|p| {
                let w = base.compose(p);
                (w.x, w.y)
            })
        })
        .collect()
}

impl Recorder {
    /// Create the log at `path` (its directory is created too).
    pub fn create(path: &Path) -> Result<Self, LogError> {
        let io = |source| LogError::Io { path: path.to_path_buf(), source };
        let mc = |source| LogError::Mcap { path: path.to_path_buf(), source };
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).map_err(io)?;
        }
        let file = File::create(path).map_err(io)?;
        let mut writer = mcap::WriteOptions::new()
            .compression(None)
            .profile("")
            .library(concat!("vine ", env!("CARGO_PKG_VERSION")))
            .create(BufWriter::new(file))
            .map_err(mc)?;
        let meta = BTreeMap::new();
        let mut channel = |topic: &str, schema: &str, data: Vec<u8>| -> Result<u16, LogError> {
            let id = writer.add_schema(schema, "jsonschema", &data).map_err(mc)?;
            writer.add_channel(id, topic, "json", &meta).map_err(mc)
        };
        let any = json!({});
        let command = channel(
            "/vine/command",
            "vine.Command",
            object_schema("vine.Command", json!({"seq": {"type": "integer"}, "msg": {"type": "object"}})),
        )?;
        let telemetry = channel(
            "/vine/telemetry",
            "vine.Telemetry",
            object_schema(
                "vine.Telemetry",
                json!({
                    "seq": {"type": "integer"},
                    "device_time_s": {"type": "number"},
                    "state": {"type": "string"},
                    "faults": {"type": "integer"},
                    "last_applied": {"type": "integer"},
                    "reel_position_mm": {"type": "array", "items": {"type": "number"}},
                    "reel_rate_mm_s": {"type": "array", "items": {"type": "number"}},
                    "main_pressure_kpa": {"type": "number"},
                    "locking_pressure_kpa": {"type": "number"}
                }),
            ),
        )?;
        let device = channel(
            "/vine/device",
            "vine.DeviceMessage",
            object_schema("vine.DeviceMessage", json!({"seq": {"type": "integer"}, "msg": any})),
        )?;
        let predicted = channel("/vine/shape/predicted", "foxglove.SceneUpdate", scene_update_schema())?;
        let measured = channel("/vine/shape/measured", "foxglove.SceneUpdate", scene_update_schema())?;
        let event =
            channel("/vine/event", "vine.Event", object_schema("vine.Event", json!({"text": {"type": "string"}})))?;
        Ok(Recorder {
            path: path.to_path_buf(),
            writer,
            command,
            telemetry,
            device,
            predicted,
            measured,
            event,
            sequence: 0,
            last_flush: Instant::now(),
        })
    }

    /// Where it writes.
    pub fn path(&self) -> &Path {
        &self.path
    }

    fn write(&mut self, channel: u16, time_ns: u64, data: &[u8]) -> Result<(), LogError> {
        self.sequence = self.sequence.wrapping_add(1);
        let header = mcap::records::MessageHeader {
            channel_id: channel,
            sequence: self.sequence,
            log_time: time_ns,
            publish_time: time_ns,
        };
        let path = &self.path;
        self.writer
            .write_to_known_channel(&header, data)
            .map_err(|source| LogError::Mcap { path: path.clone(), source })?;
        if self.last_flush.elapsed() >= FLUSH_EVERY {
            self.flush()?;
        }
        Ok(())
    }

    /// Finish the current chunk and flush it to the file.
    pub fn flush(&mut self) -> Result<(), LogError> {
        self.last_flush = Instant::now();
        let path = &self.path;
        self.writer.flush().map_err(|source| LogError::Mcap { path: path.clone(), source })
    }

    /// Record a frame the host sent.
    pub fn command(&mut self, time_ns: u64, frame: &Frame<HostMsg>) -> Result<(), LogError> {
        let data = serde_json::to_vec(&json!({"seq": frame.seq, "msg": frame.msg})).expect("json");
        self.write(self.command, time_ns, &data)
    }

    /// Record a frame the device sent (telemetry on its own channel).
    pub fn device(&mut self, time_ns: u64, frame: &Frame<DeviceMsg>) -> Result<(), LogError> {
        match &frame.msg {
            DeviceMsg::Telemetry(t) => {
                let data = serde_json::to_vec(&TelemetryRecord::of(frame.seq, t)).expect("json");
                self.write(self.telemetry, time_ns, &data)
            }
            other => {
                let data = serde_json::to_vec(&json!({"seq": frame.seq, "msg": other})).expect("json");
                self.write(self.device, time_ns, &data)
            }
        }
    }

    /// Record a body as a `foxglove.SceneUpdate` line strip in the frame
    /// `base` (z = 0; the robot's plane is x-y).
    pub fn shape(
        &mut self,
        time_ns: u64,
        kind: ShapeKind,
        base: Pose,
        arcs: &[Arc],
        width_m: f64,
    ) -> Result<(), LogError> {
        let (id, color, channel) = match kind {
            ShapeKind::Predicted => ("predicted", json!({"r": 0.2, "g": 0.5, "b": 1.0, "a": 0.5}), self.predicted),
            ShapeKind::Measured => ("measured", json!({"r": 1.0, "g": 0.45, "b": 0.1, "a": 1.0}), self.measured),
        };
        let points: Vec<_> =
            body_points(base, arcs).into_iter().map(|(x, y)| json!({"x": x, "y": y, "z": 0.0})).collect();
        let stamp = json!({"sec": time_ns / 1_000_000_000, "nsec": time_ns % 1_000_000_000});
        let update = json!({
            "deletions": [],
            "entities": [{
                "timestamp": stamp,
                "frame_id": "base",
                "id": id,
                "lifetime": {"sec": 0, "nsec": 0},
                "frame_locked": false,
                "metadata": [],
                "arrows": [], "cubes": [], "spheres": [], "cylinders": [],
                "lines": [{
                    "type": 0,
                    "pose": {"position": {"x": 0.0, "y": 0.0, "z": 0.0}, "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}},
                    "thickness": width_m,
                    "scale_invariant": false,
                    "points": points,
                    "color": color,
                    "colors": [],
                    "indices": []
                }],
                "triangles": [], "texts": [], "models": []
            }]
        });
        let data = serde_json::to_vec(&update).expect("json");
        self.write(channel, time_ns, &data)
    }

    /// Record one line of progress or a verdict.
    pub fn event(&mut self, time_ns: u64, text: &str) -> Result<(), LogError> {
        let data = serde_json::to_vec(&json!({"text": text})).expect("json");
        self.write(self.event, time_ns, &data)
    }

    /// Write the summary and close the file.
    pub fn finish(mut self) -> Result<(), LogError> {
        let path = self.path.clone();
        self.writer.finish().map(|_| ()).map_err(|source| LogError::Mcap { path, source })
    }
}

/// What a log holds: messages per topic and the time span.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct LogInfo {
    /// Messages per topic.
    pub topics: BTreeMap<String, u64>,
    /// First and last log time (ns since the epoch).
    pub span_ns: Option<(u64, u64)>,
    /// Whether the file ended properly (false: the writer was killed; the
    /// messages up to its last finished chunk are still read).
    pub complete: bool,
}

/// One message read back from a log.
#[derive(Clone, Debug, PartialEq)]
pub struct LoggedMessage {
    /// Its topic.
    pub topic: String,
    /// Log time (ns since the epoch).
    pub time_ns: u64,
    /// Its JSON.
    pub json: serde_json::Value,
}

/// Read every message of a log, in file order, tolerating a missing end (a
/// writer killed mid-run).
pub fn read_log(bytes: &[u8]) -> Result<(Vec<LoggedMessage>, bool), mcap::McapError> {
    let complete = mcap::read::footer(bytes).is_ok();
    let stream = mcap::MessageStream::new_with_options(bytes, mcap::read::Options::IgnoreEndMagic.into())?;
    let mut out = Vec::new();
    for m in stream {
        let m = match m {
            Ok(m) => m,
            // A chunk cut short by a kill: everything before it is read.
            Err(_) if !complete => break,
            Err(e) => return Err(e),
        };
        let json = serde_json::from_slice(&m.data).unwrap_or(serde_json::Value::Null);
        out.push(LoggedMessage { topic: m.channel.topic.clone(), time_ns: m.log_time, json });
    }
    Ok((out, complete))
}

/// Messages per topic and the span of a log.
pub fn info(bytes: &[u8]) -> Result<LogInfo, mcap::McapError> {
    let (messages, complete) = read_log(bytes)?;
    let mut topics = BTreeMap::new();
    let mut span: Option<(u64, u64)> = None;
    for m in &messages {
        *topics.entry(m.topic.clone()).or_insert(0) += 1;
        span = Some(span.map_or((m.time_ns, m.time_ns), |(a, b)| (a.min(m.time_ns), b.max(m.time_ns))));
    }
    Ok(LogInfo { topics, span_ns: span, complete })
}

#[cfg(test)]
mod tests {
    use super::*;
    use vine_protocol::{DeviceState, Reel};

    fn telemetry(seq: u32) -> Frame<DeviceMsg> {
        let mut reels = heapless::Vec::new();
        for i in 0..5 {
            reels.push(Reel { position_m: i as f32 * 0.01, rate_m_s: 0.0 }).unwrap();
        }
        Frame {
            seq,
            msg: DeviceMsg::Telemetry(Telemetry {
                time_us: seq as u64 * 10_000,
                reels,
                main_pressure_pa: 28_000.0,
                locking_pressure_pa: 0.0,
                state: DeviceState::Holding,
                faults: 0,
                last_applied: 3,
            }),
        }
    }

    #[test]
    fn a_log_reads_back_every_message_and_its_info() {
        let dir = std::env::temp_dir().join(format!("vine-log-test-{}", std::process::id()));
        let path = dir.join("a.mcap");
        let mut r = Recorder::create(&path).unwrap();
        r.command(1, &Frame { seq: 1, msg: HostMsg::Heartbeat }).unwrap();
        for s in 0..10 {
            r.device(10 + s as u64, &telemetry(s)).unwrap();
        }
        r.device(30, &Frame { seq: 11, msg: DeviceMsg::Ack { seq: 1 } }).unwrap();
        r.shape(40, ShapeKind::Measured, Pose::BASE, &[Arc::new(0.5, 0.2)], 0.023).unwrap();
        r.event(50, "done").unwrap();
        r.finish().unwrap();
        let bytes = std::fs::read(&path).unwrap();
        let i = info(&bytes).unwrap();
        assert!(i.complete);
        assert_eq!(i.topics["/vine/telemetry"], 10);
        assert_eq!(i.topics["/vine/command"], 1);
        assert_eq!(i.topics["/vine/device"], 1);
        assert_eq!(i.topics["/vine/shape/measured"], 1);
        assert_eq!(i.span_ns, Some((1, 50)));
        let (msgs, _) = read_log(&bytes).unwrap();
        let t = msgs.iter().find(|m| m.topic == "/vine/telemetry").unwrap();
        assert_eq!(t.json["main_pressure_kpa"], 28.0);
        let shape = msgs.iter().find(|m| m.topic == "/vine/shape/measured").unwrap();
        let pts = shape.json["entities"][0]["lines"][0]["points"].as_array().unwrap();
        // 0.2 m at 200 points per metre: 41 points; the last is the tip.
        assert_eq!(pts.len(), 41);
        let tip = vine_model::tip_pose(&[Arc::new(0.5, 0.2)]);
        assert!((pts[40]["x"].as_f64().unwrap() - tip.x).abs() < 1e-12);
        std::fs::remove_dir_all(&dir).ok();
    }

    #[test]
    fn a_log_cut_short_reads_up_to_its_last_flushed_chunk() {
        let dir = std::env::temp_dir().join(format!("vine-log-cut-{}", std::process::id()));
        let path = dir.join("b.mcap");
        let mut r = Recorder::create(&path).unwrap();
        for s in 0..5 {
            r.device(s as u64, &telemetry(s)).unwrap();
        }
        r.flush().unwrap();
        for s in 5..8 {
            r.device(s as u64, &telemetry(s)).unwrap();
        }
        // Killed: the writer is dropped without finishing (no summary, and
        // the last chunk never written).
        std::mem::forget(r);
        let bytes = std::fs::read(&path).unwrap();
        let i = info(&bytes).unwrap();
        assert!(!i.complete);
        assert_eq!(i.topics["/vine/telemetry"], 5);
        std::fs::remove_dir_all(&dir).ok();
    }
}
