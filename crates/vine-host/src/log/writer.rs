//! The writer: [`Recorder`].

use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::Path;
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use serde_json::json;
use vine_model::{Arc, Pose};
use vine_protocol::{DeviceMsg, Frame, HostMsg};

use super::newfile::{LOG, NewFile, TempName};
use super::{LogError, TelemetryRecord};

/// The longest the writer keeps messages in an unfinished chunk.
pub const FLUSH_EVERY: Duration = Duration::from_secs(1);

/// What the name of a log being written ends with, after the log's own
/// name (`run.mcap.partial`); renamed to the log's name by
/// [`Recorder::finish`].
pub const PARTIAL_SUFFIX: &str = ".partial";

/// Body points per metre of a drawn shape.
const SHAPE_POINTS_PER_M: f64 = 200.0;

/// Which body a shape message draws.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ShapeKind {
    /// The plan's prediction.
    Predicted,
    /// What the telemetry implies.
    Measured,
}

/// An open telemetry log, written as `NAME.partial` until [`finish`]
/// renames it to its name (see the module's documentation). Dropped
/// without `finish` (an error path, a panic), it finishes the file and
/// renames it as `finish` does, if it can; killed, it leaves
/// `NAME.partial`, readable up to its last finished chunk.
///
/// [`finish`]: Recorder::finish
pub struct Recorder {
    file: NewFile,
    /// `None` once closed.
    writer: Option<mcap::Writer<BufWriter<File>>>,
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

/// Points along a body (world frame), about `SHAPE_POINTS_PER_M` (200) per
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
    /// Create the log for `path` (its folder is created too), refusing an
    /// existing `path` or `path.partial` ([`Recorder::create_with`] with
    /// `overwrite` false).
    pub fn create(path: &Path) -> Result<Self, LogError> {
        Self::create_with(path, false)
    }

    /// Create the log for `path`, written as `path.partial` until
    /// [`finish`](Recorder::finish). An existing `path` or `path.partial`
    /// is refused unless `overwrite` (the message says to pass `--force`);
    /// with it, an existing regular file is replaced, `path` only by the
    /// rename at the end. A directory, link, device or FIFO is refused
    /// either way.
    pub fn create_with(path: &Path, overwrite: bool) -> Result<Self, LogError> {
        let (file, handle) = NewFile::create(path, TempName::Visible, overwrite, LOG)?;
        let shown = file.target().display().to_string();
        let mc = |error| LogError::Write { path: shown.clone(), error };
        let mut writer = mcap::WriteOptions::new()
            .compression(None)
            .profile("")
            .library(concat!("vine ", env!("CARGO_PKG_VERSION")))
            .create(BufWriter::new(handle))
            .map_err(mc)?;
        let meta = BTreeMap::new();
        let mut channel = |topic: &str, schema: &str, data: Vec<u8>| -> Result<u16, LogError> {
            let id = writer.add_schema(schema, "jsonschema", &data).map_err(mc)?;
            writer.add_channel(id, topic, "json", &meta).map_err(mc)
        };
        let any = json!({});
        let command = channel(
            super::COMMAND_TOPIC,
            "vine.Command",
            object_schema("vine.Command", json!({"seq": {"type": "integer"}, "msg": {"type": "object"}})),
        )?;
        let telemetry = channel(
            super::TELEMETRY_TOPIC,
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
        let event = channel(
            super::EVENT_TOPIC,
            "vine.Event",
            object_schema("vine.Event", json!({"text": {"type": "string"}})),
        )?;
        // The header, schemas and channels on disk at once: a run killed
        // before its first message still leaves a readable (empty) log.
        writer.flush().map_err(mc)?;
        Ok(Recorder {
            file,
            writer: Some(writer),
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

    /// The log's name (where it is once finished).
    pub fn path(&self) -> &Path {
        self.file.target()
    }

    /// Where it is written until it is finished (`NAME.partial`).
    pub fn partial_path(&self) -> &Path {
        self.file.temp()
    }

    fn write_error(&self, error: mcap::McapError) -> LogError {
        LogError::Write { path: self.file.target().display().to_string(), error }
    }

    fn writer(&mut self) -> Result<&mut mcap::Writer<BufWriter<File>>, LogError> {
        match self.writer.as_mut() {
            Some(w) => Ok(w),
            None => Err(LogError::Write {
                path: self.file.target().display().to_string(),
                error: mcap::McapError::AttemptedWriteAfterFailure,
            }),
        }
    }

    fn write(&mut self, channel: u16, time_ns: u64, data: &[u8]) -> Result<(), LogError> {
        self.sequence = self.sequence.wrapping_add(1);
        let header = mcap::records::MessageHeader {
            channel_id: channel,
            sequence: self.sequence,
            log_time: time_ns,
            publish_time: time_ns,
        };
        if let Err(e) = self.writer()?.write_to_known_channel(&header, data) {
            return Err(self.write_error(e));
        }
        if self.last_flush.elapsed() >= FLUSH_EVERY {
            self.flush()?;
        }
        Ok(())
    }

    /// Finish the current chunk and flush it to the file.
    pub fn flush(&mut self) -> Result<(), LogError> {
        self.last_flush = Instant::now();
        self.writer()?.flush().map_err(|e| self.write_error(e))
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

    /// Write the summary, flush the file to disk and rename it from
    /// `NAME.partial` to its name. On an error the partial file is kept
    /// (the message names it).
    pub fn finish(mut self) -> Result<(), LogError> {
        self.close()
    }

    fn close(&mut self) -> Result<(), LogError> {
        let Some(mut writer) = self.writer.take() else { return Ok(()) };
        writer.finish().map_err(|e| self.write_error(e))?;
        let file = writer.into_inner().into_inner().map_err(|e| LogError::Io {
            kind: LOG.noun,
            path: self.file.target().display().to_string(),
            what: "cannot write",
            error: e.into_error(),
        })?;
        self.file.commit(file)
    }
}

impl Drop for Recorder {
    fn drop(&mut self) {
        let _ = self.close();
    }
}
