//! The writer: [`Recorder`].

use std::collections::BTreeMap;
use std::fs::File;
use std::io::{self, Write};
use std::path::Path;
use std::sync::Mutex;
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use mcap::write::NoSeek;

use serde_json::json;
use vine_model::{Arc, Pose};
use vine_protocol::{DeviceMsg, Frame, HostMsg};

use super::newfile::{LOG, NewFile, TempName};
use super::tail::{self, Appender, Storage};
use super::{LogError, TelemetryRecord};

/// The longest the writer keeps messages in an unfinished chunk: a chunk
/// is finished, and reaches the file whole, when a message comes this long
/// after the last one was.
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

/// What the MCAP writer has written that the file does not have yet: the
/// writer buffers each chunk whole and hands it over with its message
/// indexes when it is finished, and [`Recorder`] moves it to the file.
#[derive(Clone, Default)]
struct Pending(std::sync::Arc<Mutex<Vec<u8>>>);

impl Pending {
    fn bytes(&self) -> std::sync::MutexGuard<'_, Vec<u8>> {
        // A panic while the lock was held leaves whole writes behind it.
        self.0.lock().unwrap_or_else(|e| e.into_inner())
    }
}

impl Write for Pending {
    fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
        self.bytes().extend_from_slice(buf);
        Ok(buf.len())
    }

    fn flush(&mut self) -> io::Result<()> {
        Ok(())
    }
}

/// An open telemetry log, written as `NAME.partial` until [`finish`]
/// renames it to its name (see the module's documentation). Dropped
/// without `finish` (an error path, a panic), it finishes the file and
/// renames it as `finish` does, if it can; killed, it leaves
/// `NAME.partial`, an MCAP file without a summary holding every chunk
/// finished before the kill.
///
/// [`finish`]: Recorder::finish
pub struct Recorder {
    file: NewFile,
    /// `None` once closed.
    stream: Option<Stream<File>>,
    channels: Channels,
    last_flush: Instant,
}

/// The channel ids of a vine log.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Channels {
    pub command: u16,
    pub telemetry: u16,
    pub device: u16,
    pub predicted: u16,
    pub measured: u16,
    pub event: u16,
}

/// Why a [`Stream`] failed.
#[derive(Debug)]
pub(crate) enum Fail {
    Mcap(mcap::McapError),
    Io(io::Error),
}

/// A vine log's MCAP stream into its storage: the MCAP writer, which
/// buffers each chunk whole, and the [`Appender`], which moves finished
/// chunks to the file behind its tail.
pub(crate) struct Stream<S> {
    writer: mcap::Writer<NoSeek<Pending>>,
    pending: Pending,
    out: Appender<S>,
    /// The records being moved to the file (a buffer kept between moves).
    moving: Vec<u8>,
    pub channels: Channels,
    sequence: u32,
}

impl<S: Storage> Stream<S> {
    /// Start a log in the empty `storage`: the header, the schemas and the
    /// channels, on the file at once, so that a run killed before its first
    /// message still leaves a readable (empty) log.
    pub fn start(storage: S) -> Result<Self, Fail> {
        let pending = Pending::default();
        // Chunks are buffered whole (no seeking back to patch a header in
        // the file) and reach the file only when finished.
        let mut writer = mcap::WriteOptions::new()
            .compression(None)
            .profile("")
            .library(concat!("vine ", env!("CARGO_PKG_VERSION")))
            .disable_seeking(true)
            .create(NoSeek::new(pending.clone()))
            .map_err(Fail::Mcap)?;
        let channels = add_channels(&mut writer).map_err(Fail::Mcap)?;
        writer.flush().map_err(Fail::Mcap)?;
        pad(&mut writer, 0, &pending).map_err(Fail::Mcap)?;
        let first = std::mem::take(&mut *pending.bytes());
        let out = Appender::start(storage, &first).map_err(Fail::Io)?;
        Ok(Stream { writer, pending, out, moving: Vec::new(), channels, sequence: 0 })
    }

    /// Add a message to the open chunk.
    pub fn message(&mut self, channel: u16, time_ns: u64, data: &[u8]) -> Result<(), Fail> {
        self.sequence = self.sequence.wrapping_add(1);
        let header = mcap::records::MessageHeader {
            channel_id: channel,
            sequence: self.sequence,
            log_time: time_ns,
            publish_time: time_ns,
        };
        self.writer.write_to_known_channel(&header, data).map_err(Fail::Mcap)
    }

    /// Finish the open chunk and move every finished chunk to the file.
    pub fn flush(&mut self) -> Result<(), Fail> {
        self.writer.flush().map_err(Fail::Mcap)?;
        pad(&mut self.writer, self.out.end(), &self.pending).map_err(Fail::Mcap)?;
        std::mem::swap(&mut self.moving, &mut *self.pending.bytes());
        let moved = if self.moving.is_empty() { Ok(()) } else { self.out.append(&self.moving) };
        self.moving.clear();
        moved.map_err(Fail::Io)
    }

    /// Finish the log: the last chunk, the data end, the summary, the
    /// footer and the end magic, in place of the tail.
    pub fn finish(mut self) -> Result<S, Fail> {
        self.writer.finish().map_err(Fail::Mcap)?;
        let last = std::mem::take(&mut *self.pending.bytes());
        self.out.finish(&last).map_err(Fail::Io)?;
        Ok(self.out.into_inner())
    }
}

/// After the writer's last finished chunk (`pending`, to go at `end` in
/// the file), a padding record if one is needed ([`tail::padding`]).
fn pad(writer: &mut mcap::Writer<NoSeek<Pending>>, end: u64, pending: &Pending) -> Result<(), mcap::McapError> {
    let len = pending.bytes().len();
    if len == 0 && end > 0 {
        return Ok(());
    }
    match tail::padding(end, len) {
        0 => Ok(()),
        p => writer.write_private_record(tail::PAD, &vec![0; p - 9], Default::default()),
    }
}

/// The schemas and channels of a vine log.
fn add_channels(writer: &mut mcap::Writer<NoSeek<Pending>>) -> Result<Channels, mcap::McapError> {
    let meta = BTreeMap::new();
    let mut channel = |topic: &str, schema: &str, data: Vec<u8>| -> Result<u16, mcap::McapError> {
        let id = writer.add_schema(schema, "jsonschema", &data)?;
        writer.add_channel(id, topic, "json", &meta)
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
    let event =
        channel(super::EVENT_TOPIC, "vine.Event", object_schema("vine.Event", json!({"text": {"type": "string"}})))?;
    Ok(Channels { command, telemetry, device, predicted, measured, event })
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
        let stream = Stream::start(handle).map_err(|e| fail(&file, e))?;
        Ok(Recorder { file, channels: stream.channels, stream: Some(stream), last_flush: Instant::now() })
    }

    /// The log's name (where it is once finished).
    pub fn path(&self) -> &Path {
        self.file.target()
    }

    /// Where it is written until it is finished (`NAME.partial`).
    pub fn partial_path(&self) -> &Path {
        self.file.temp()
    }

    fn stream(&mut self) -> Result<&mut Stream<File>, LogError> {
        match self.stream.as_mut() {
            Some(w) => Ok(w),
            None => Err(fail(&self.file, Fail::Mcap(mcap::McapError::AttemptedWriteAfterFailure))),
        }
    }

    fn write(&mut self, channel: u16, time_ns: u64, data: &[u8]) -> Result<(), LogError> {
        let written = self.stream()?.message(channel, time_ns, data);
        written.map_err(|e| fail(&self.file, e))?;
        if self.last_flush.elapsed() >= FLUSH_EVERY {
            self.flush()?;
        }
        Ok(())
    }

    /// Finish the current chunk and put it in the file, whole, with its
    /// message indexes (see the module's documentation).
    pub fn flush(&mut self) -> Result<(), LogError> {
        self.last_flush = Instant::now();
        let flushed = self.stream()?.flush();
        flushed.map_err(|e| fail(&self.file, e))
    }

    /// Record a frame the host sent.
    pub fn command(&mut self, time_ns: u64, frame: &Frame<HostMsg>) -> Result<(), LogError> {
        let data = serde_json::to_vec(&json!({"seq": frame.seq, "msg": frame.msg})).expect("json");
        self.write(self.channels.command, time_ns, &data)
    }

    /// Record a frame the device sent (telemetry on its own channel).
    pub fn device(&mut self, time_ns: u64, frame: &Frame<DeviceMsg>) -> Result<(), LogError> {
        match &frame.msg {
            DeviceMsg::Telemetry(t) => {
                let data = serde_json::to_vec(&TelemetryRecord::of(frame.seq, t)).expect("json");
                self.write(self.channels.telemetry, time_ns, &data)
            }
            other => {
                let data = serde_json::to_vec(&json!({"seq": frame.seq, "msg": other})).expect("json");
                self.write(self.channels.device, time_ns, &data)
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
            ShapeKind::Predicted => {
                ("predicted", json!({"r": 0.2, "g": 0.5, "b": 1.0, "a": 0.5}), self.channels.predicted)
            }
            ShapeKind::Measured => {
                ("measured", json!({"r": 1.0, "g": 0.45, "b": 0.1, "a": 1.0}), self.channels.measured)
            }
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
        self.write(self.channels.event, time_ns, &data)
    }

    /// Write the summary, flush the file to disk and rename it from
    /// `NAME.partial` to its name. On an error the partial file is kept
    /// (the message names it).
    pub fn finish(mut self) -> Result<(), LogError> {
        self.close()
    }

    fn close(&mut self) -> Result<(), LogError> {
        let Some(stream) = self.stream.take() else { return Ok(()) };
        let file = stream.finish().map_err(|e| fail(&self.file, e))?;
        self.file.commit(file)
    }
}

/// A failed write, naming the file.
fn fail(file: &NewFile, e: Fail) -> LogError {
    match e {
        Fail::Mcap(error) => LogError::Write { path: file.target().display().to_string(), error },
        Fail::Io(error) => {
            LogError::Io { kind: LOG.noun, path: file.temp().display().to_string(), what: "cannot write", error }
        }
    }
}

impl Drop for Recorder {
    fn drop(&mut self) {
        let _ = self.close();
    }
}
