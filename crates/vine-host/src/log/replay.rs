//! Replay: a log's commands sent to the simulated robot at their logged
//! times, its telemetry compared with the logged telemetry.
//!
//! Time: the simulated device is advanced by the time between consecutive
//! messages (in file order; a step back of the host's clock counts as no
//! time), in slices of at most 10 ms whose output is decoded at once, so
//! memory stays that of one slice. A gap of more than [`GAP_CAP`] between
//! two messages (vine logs telemetry every 10 ms, so such a gap means the
//! host was stopped or its clock stepped) is shortened to `GAP_CAP`: the
//! simulated robot is advanced one second across it, ten times its
//! watchdog's 100 ms, so a real pause still latches the watchdog fault it
//! latched on the robot. The shortened gaps are counted in the report. The
//! device time replayed is therefore at most the log's span and at most one
//! second per message; [`span`] computes it beforehand, and a replay of more
//! than [`REPLAY_LIMIT`] of device time is refused.

use std::io::{Read, Seek};
use std::time::Duration;

use serde::Serialize;
use vine_protocol::frame::{FrameDecoder, MAX_FRAME, encode};
use vine_protocol::{DeviceMsg, Frame, Telemetry};
use vine_sim::SimDevice;

use super::records::{VineRecord, decode};
use super::{BadRecords, LogError, LogReader};

/// The longest gap between two messages replayed as it is.
pub const GAP_CAP: Duration = Duration::from_secs(1);

/// The most device time a replay simulates: 24 h (about a minute of replay
/// at the 1 300 times real time the simulated robot runs here).
pub const REPLAY_LIMIT: Duration = Duration::from_secs(24 * 3600);

/// The longest single advance of the simulated device (us).
const SLICE_US: u64 = 10_000;

/// Log time to replay time: consecutive differences, each at most
/// [`GAP_CAP`].
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct ReplayClock {
    prev: Option<u64>,
    device_ns: u64,
    /// Gaps shortened to [`GAP_CAP`].
    pub gaps: u64,
    /// The time they lost (ns).
    pub removed_ns: u128,
}

impl ReplayClock {
    /// The replay time (ns from the first message) of a message logged at
    /// `log_time`, the messages before it given in file order.
    pub fn at(&mut self, log_time: u64) -> u64 {
        let cap = GAP_CAP.as_nanos() as u64;
        let mut d = self.prev.map_or(0, |p| log_time.saturating_sub(p));
        self.prev = Some(log_time);
        if d > cap {
            self.gaps += 1;
            self.removed_ns += (d - cap) as u128;
            d = cap;
        }
        self.device_ns = self.device_ns.saturating_add(d);
        self.device_ns
    }

    /// The replay time so far (ns).
    pub fn device_ns(&self) -> u64 {
        self.device_ns
    }
}

/// The replay clock over a whole log (reading it through), to know before
/// a replay how much device time it simulates.
pub fn span<R: Read + Seek>(reader: &mut LogReader<R>) -> Result<ReplayClock, LogError> {
    let mut clock = ReplayClock::default();
    while let Some(m) = reader.next()? {
        clock.at(m.log_time);
    }
    Ok(clock)
}

/// What a replay found.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ReplayReport {
    /// Commands sent to the simulated robot.
    pub commands: u64,
    /// Logged telemetry frames compared with the simulated robot's.
    pub compared: u64,
    /// The largest difference of a reel position (mm).
    pub worst_reel_mm: f64,
    /// The largest difference of the main pressure (kPa).
    pub worst_main_kpa: f64,
    /// Device time simulated (s).
    pub device_s: f64,
    /// Gaps over [`GAP_CAP`] shortened to it.
    pub gaps: u64,
    /// The time they lost (s).
    pub removed_s: f64,
    /// Messages of vine's topics that did not decode (left out).
    pub bad: BadRecords,
    /// Whether the log ended properly.
    pub complete: bool,
}

fn drain(dev: &mut SimDevice, decoder: &mut FrameDecoder<MAX_FRAME>, last: &mut Option<Telemetry>) {
    for frame in decoder.push::<DeviceMsg>(&dev.take_output()).flatten() {
        if let DeviceMsg::Telemetry(t) = frame.msg {
            *last = Some(t);
        }
    }
}

/// Replay the log `reader` reads on `dev`, refusing (before anything is
/// simulated past it) more than `limit` of device time. `progress` is told
/// the replay time reached (ns) after each message.
pub fn replay<R: Read + Seek>(
    reader: &mut LogReader<R>,
    dev: &mut SimDevice,
    limit: Duration,
    progress: &mut dyn FnMut(u64),
) -> Result<ReplayReport, LogError> {
    let limit_ns = u64::try_from(limit.as_nanos()).unwrap_or(u64::MAX);
    let mut clock = ReplayClock::default();
    let mut decoder = FrameDecoder::<MAX_FRAME>::default();
    let mut last: Option<Telemetry> = None;
    let mut buf = [0u8; MAX_FRAME];
    let mut report = ReplayReport {
        commands: 0,
        compared: 0,
        worst_reel_mm: 0.0,
        worst_main_kpa: 0.0,
        device_s: 0.0,
        gaps: 0,
        removed_s: 0.0,
        bad: BadRecords::default(),
        complete: reader.complete(),
    };
    let path = reader.path().to_string();
    let start_us = dev.time_us();
    while let Some(m) = reader.next()? {
        let at_ns = clock.at(m.log_time);
        if at_ns > limit_ns {
            return Err(LogError::Replay {
                path,
                why: format!(
                    "replaying it would simulate more than {} h of device time (the limit)",
                    limit.as_secs() / 3600
                ),
            });
        }
        let target_us = start_us + at_ns / 1000;
        while dev.time_us() < target_us {
            let before = dev.time_us();
            dev.advance((target_us - before).min(SLICE_US));
            drain(dev, &mut decoder, &mut last);
            if dev.time_us() == before {
                // Less than one device step to go: it is taken with the
                // next message.
                break;
            }
        }
        match decode(m.topic, m.data) {
            VineRecord::Command { seq, msg } => {
                if let Ok(bytes) = encode(&Frame { seq, msg }, &mut buf) {
                    dev.receive(bytes);
                    report.commands += 1;
                } else {
                    report.bad.commands += 1;
                }
                drain(dev, &mut decoder, &mut last);
            }
            VineRecord::Telemetry(r) => {
                if let Some(t) = &last {
                    for (logged, sim) in r.reel_position_mm.iter().zip(t.reels.iter()) {
                        let d = (logged - sim.position_m as f64 * 1e3).abs();
                        report.worst_reel_mm = report.worst_reel_mm.max(d.min(f64::MAX));
                    }
                    let d = (r.main_pressure_kpa - t.main_pressure_pa as f64 * 1e-3).abs();
                    report.worst_main_kpa = report.worst_main_kpa.max(d.min(f64::MAX));
                    report.compared += 1;
                }
            }
            VineRecord::Bad(topic) => report.bad.count(topic),
            VineRecord::Event(_) | VineRecord::Other => {}
        }
        progress(at_ns);
    }
    report.device_s = (dev.time_us() - start_us) as f64 * 1e-6;
    report.gaps = clock.gaps;
    report.removed_s = clock.removed_ns as f64 * 1e-9;
    Ok(report)
}
