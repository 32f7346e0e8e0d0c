//! vine's own messages in a log, as the writer writes them and as readers
//! decode them back ([`decode`]): typed, bounded, finite.

use serde::{Deserialize, Serialize};
use vine_protocol::{DeviceState, HostMsg, MAX_REELS, Telemetry};

/// The topic of the frames the host sends.
pub const COMMAND_TOPIC: &str = "/vine/command";
/// The topic of telemetry.
pub const TELEMETRY_TOPIC: &str = "/vine/telemetry";
/// The topic of progress and verdicts.
pub const EVENT_TOPIC: &str = "/vine/event";

/// Largest command, telemetry or event message decoded (bytes): 64 KiB.
/// vine writes them under 1 kB; a larger one is a bad record.
pub const DECODE_LIMIT: usize = 64 << 10;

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
    /// Bit i: reel i has a position reference (an unhomed reel's position
    /// counts from wherever it was at power-up).
    pub homed: u16,
    /// The control step's timing and the link's counts.
    pub stats: StatsRecord,
}

/// [`vine_protocol::Stats`] as the log writes it.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct StatsRecord {
    /// Longest control step in the last telemetry period (us).
    pub step_max_us: u32,
    /// Mean control step in the last telemetry period (us).
    pub step_mean_us: u32,
    /// Late steps since the device started.
    pub late_steps: u32,
    /// Bad frames from the host since the device started.
    pub bad_frames: u32,
    /// Frames the device could not send since it started.
    pub dropped_frames: u32,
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
            homed: t.homed,
            stats: StatsRecord {
                step_max_us: t.stats.step_max_us,
                step_mean_us: t.stats.step_mean_us,
                late_steps: t.stats.late_steps,
                bad_frames: t.stats.bad_frames,
                dropped_frames: t.stats.dropped_frames,
            },
        }
    }

    /// The names of the reels without a position reference, `;`-separated
    /// (empty when every reel is homed).
    pub fn unhomed(&self) -> String {
        let layout = vine_protocol::Layout::PLANAR;
        (0..self.reel_position_mm.len())
            .filter(|&i| self.homed & (1 << i) == 0)
            .map(|i| layout.name(i).unwrap_or("reel"))
            .collect::<Vec<_>>()
            .join(";")
    }

    /// Every number finite and at most [`MAX_REELS`] reels.
    fn is_sound(&self) -> bool {
        self.reel_position_mm.len() <= MAX_REELS
            && self.reel_rate_mm_s.len() <= MAX_REELS
            && [self.device_time_s, self.main_pressure_kpa, self.locking_pressure_kpa]
                .iter()
                .chain(&self.reel_position_mm)
                .chain(&self.reel_rate_mm_s)
                .all(|v| v.is_finite())
    }
}

/// A telemetry message as read: the state must be one the protocol has.
#[derive(Deserialize)]
struct TelemetryIn {
    seq: u32,
    device_time_s: f64,
    state: DeviceState,
    faults: u16,
    last_applied: u32,
    reel_position_mm: Vec<f64>,
    reel_rate_mm_s: Vec<f64>,
    main_pressure_kpa: f64,
    locking_pressure_kpa: f64,
    /// Logs written before protocol 2 have none: every reel was taken as
    /// homed then.
    #[serde(default = "all_homed")]
    homed: u16,
    #[serde(default)]
    stats: StatsRecord,
}

fn all_homed() -> u16 {
    u16::MAX
}

#[derive(Deserialize)]
struct CommandIn {
    seq: u32,
    msg: HostMsg,
}

#[derive(Deserialize)]
struct EventIn {
    text: String,
}

/// One of vine's messages, decoded.
#[derive(Clone, Debug, PartialEq)]
pub enum VineRecord {
    /// A frame the host sent.
    Command {
        /// Its sequence number.
        seq: u32,
        /// The message (every number finite).
        msg: HostMsg,
    },
    /// A telemetry frame (every number finite).
    Telemetry(TelemetryRecord),
    /// A line of progress or a verdict.
    Event(String),
    /// A topic decoded by no one (device messages, shapes, other tools').
    Other,
    /// A message on one of the three topics above that is not what vine
    /// writes there: over [`DECODE_LIMIT`], not its JSON, a number missing,
    /// not a number or out of range (so, once converted, not finite). Which
    /// topic it was on.
    Bad(&'static str),
}

/// Whether every number of a host message is finite (a JSON number beyond
/// the f32 range reads as an infinity).
fn host_msg_is_finite(m: &HostMsg) -> bool {
    match m {
        HostMsg::Configure(l) => [
            l.min_side_ratio,
            l.tendon_min_m,
            l.main_reel_max_m,
            l.locking_reel_max_m,
            l.tendon_rate_max_m_s,
            l.main_rate_max_m_s,
            l.locking_rate_max_m_s,
            l.main_pressure_max_pa,
            l.locking_pressure_max_pa,
            l.growth_threshold_pa,
        ]
        .iter()
        .all(|v| v.is_finite()),
        HostMsg::SetTargets(t) => [t.main_reel_m, t.main_pressure_pa, t.locking_pressure_pa]
            .iter()
            .chain(&t.tendons_m)
            .chain(&t.locking_reels_m)
            .all(|v| v.is_finite()),
        HostMsg::Jog(j) => j.delta.is_finite(),
        HostMsg::Home(h) => match h.mode {
            vine_protocol::HomeMode::Here { position_m } | vine_protocol::HomeMode::Seek { position_m, .. } => {
                position_m.is_finite()
            }
        },
        HostMsg::SetParam { value, .. } => value.is_finite(),
        HostMsg::Hello { .. }
        | HostMsg::Stop
        | HostMsg::EStop
        | HostMsg::ClearFault
        | HostMsg::Heartbeat
        | HostMsg::Goodbye
        | HostMsg::GetParam { .. }
        | HostMsg::SaveParams => true,
    }
}

/// Decode a message of `topic` (JSON `data`), as [`VineRecord`].
pub fn decode(topic: &str, data: &[u8]) -> VineRecord {
    let topic: &'static str = match topic {
        COMMAND_TOPIC => COMMAND_TOPIC,
        TELEMETRY_TOPIC => TELEMETRY_TOPIC,
        EVENT_TOPIC => EVENT_TOPIC,
        _ => return VineRecord::Other,
    };
    if data.len() > DECODE_LIMIT {
        return VineRecord::Bad(topic);
    }
    let decoded = match topic {
        COMMAND_TOPIC => serde_json::from_slice::<CommandIn>(data)
            .ok()
            .filter(|c| host_msg_is_finite(&c.msg))
            .map(|c| VineRecord::Command { seq: c.seq, msg: c.msg }),
        TELEMETRY_TOPIC => serde_json::from_slice::<TelemetryIn>(data)
            .ok()
            .map(|t| TelemetryRecord {
                seq: t.seq,
                device_time_s: t.device_time_s,
                state: format!("{:?}", t.state),
                faults: t.faults,
                last_applied: t.last_applied,
                reel_position_mm: t.reel_position_mm,
                reel_rate_mm_s: t.reel_rate_mm_s,
                main_pressure_kpa: t.main_pressure_kpa,
                locking_pressure_kpa: t.locking_pressure_kpa,
                homed: t.homed,
                stats: t.stats,
            })
            .filter(TelemetryRecord::is_sound)
            .map(VineRecord::Telemetry),
        _ => serde_json::from_slice::<EventIn>(data).ok().map(|e| VineRecord::Event(e.text)),
    };
    decoded.unwrap_or(VineRecord::Bad(topic))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The log says which reels had no position reference; a log of the
    /// first protocol (no `homed`) reads as every reel homed.
    #[test]
    fn telemetry_records_carry_the_reels_references() {
        let mut reels = heapless::Vec::new();
        for _ in 0..5 {
            reels.push(vine_protocol::Reel { position_m: 0.0, rate_m_s: 0.0 }).unwrap();
        }
        let t = Telemetry {
            time_us: 10_000,
            reels,
            main_pressure_pa: 0.0,
            locking_pressure_pa: 0.0,
            state: DeviceState::Homing,
            faults: 0,
            last_applied: 1,
            homed: 0b1_1011,
            stats: vine_protocol::Stats { step_max_us: 7, ..Default::default() },
        };
        let r = TelemetryRecord::of(3, &t);
        assert_eq!(r.unhomed(), "main");
        let json = serde_json::to_vec(&r).unwrap();
        let VineRecord::Telemetry(back) = decode(TELEMETRY_TOPIC, &json) else { panic!("not read back") };
        assert_eq!((back.homed, back.stats, back.unhomed()), (r.homed, r.stats, r.unhomed()));
        let old = br#"{"seq":1,"device_time_s":0.01,"state":"Idle","faults":0,"last_applied":1,"reel_position_mm":[0,0,0,0,0],"reel_rate_mm_s":[0,0,0,0,0],"main_pressure_kpa":0,"locking_pressure_kpa":0}"#;
        let VineRecord::Telemetry(old) = decode(TELEMETRY_TOPIC, old) else { panic!("an old record") };
        assert_eq!(old.unhomed(), "");
    }
}
