//! The simulated device: the firmware core driving the [`Plant`] through
//! the same hardware traits a board implements, and bytes in and out in
//! the protocol's framing, so a host cannot tell it from a board.
//!
//! [`SimDevice`] is stepped explicitly (device time is its own), so it runs
//! as fast as the machine allows in-process, in lockstep with a host, or in
//! real time behind a pseudo-terminal ([`crate::pty`]).

use vine_firmware::{BoardConfig, Channel, Firmware, Hardware, HwError, ReelId};
use vine_model::RobotParams;
use vine_protocol::frame::{FrameDecoder, MAX_FRAME, encode};
use vine_protocol::{HostMsg, Limits};

use crate::plant::{Plant, PlantConfig};

/// The control period (us): the firmware steps at 1 kHz.
pub const STEP_US: u64 = 1_000;

impl Hardware for Plant {
    fn read_encoder(&mut self, reel: ReelId) -> Result<i32, HwError> {
        let i = reel_index(reel).ok_or(HwError::NoSuchDevice)?;
        Ok(self.encoder(i))
    }

    fn drive_motor(&mut self, reel: ReelId, duty: f32) -> Result<(), HwError> {
        let i = reel_index(reel).ok_or(HwError::NoSuchDevice)?;
        let r = self.reel_mut(i).ok_or(HwError::NoSuchDevice)?;
        r.duty = f64::from(duty).clamp(-1.0, 1.0);
        r.enabled = true;
        Ok(())
    }

    fn disable_motor(&mut self, reel: ReelId) -> Result<(), HwError> {
        let i = reel_index(reel).ok_or(HwError::NoSuchDevice)?;
        let r = self.reel_mut(i).ok_or(HwError::NoSuchDevice)?;
        r.duty = 0.0;
        r.enabled = false;
        Ok(())
    }

    fn read_pressure(&mut self, channel: Channel) -> Result<f32, HwError> {
        Ok(match channel {
            Channel::Main => self.main.value,
            Channel::Locking => self.locking.value,
        } as f32)
    }

    fn set_pressure(&mut self, channel: Channel, pa: f32) -> Result<(), HwError> {
        let gain = self.regulator_gain(channel);
        let p = match channel {
            Channel::Main => &mut self.main,
            Channel::Locking => &mut self.locking,
        };
        p.set_point = f64::from(pa) * gain;
        Ok(())
    }

    fn vent(&mut self, channel: Channel) -> Result<(), HwError> {
        match channel {
            Channel::Main => self.main.set_point = 0.0,
            Channel::Locking => self.locking.set_point = 0.0,
        }
        Ok(())
    }
}

/// The plant's reel of a firmware reel (2 tendons, main, 2 locking).
fn reel_index(reel: ReelId) -> Option<usize> {
    match reel {
        ReelId::Tendon(i) if i < 2 => Some(i as usize),
        ReelId::Main => Some(2),
        ReelId::Locking(i) if i < 2 => Some(3 + i as usize),
        _ => None,
    }
}

/// The firmware's compiled-in hard limits for the simulated robot: the
/// robot's geometry, pressures up to 1.5 times its grow pressure and its
/// locking maximum, reels up to four times its planning speeds.
pub fn hard_limits(params: &RobotParams) -> Limits {
    Limits {
        tendons: 2,
        locking_bodies: 2,
        min_side_ratio: params.min_side_arc_ratio as f32,
        tendon_min_m: (-(1.0 - params.min_side_arc_ratio) * params.max_length) as f32,
        main_reel_max_m: (2.0 * params.max_length) as f32,
        locking_reel_max_m: (2.0 * params.max_length) as f32,
        tendon_rate_max_m_s: (4.0 * params.tendon_speed) as f32,
        main_rate_max_m_s: (8.0 * params.growth_rate * (params.grow_pressure - params.growth_threshold).max(1.0))
            as f32,
        locking_rate_max_m_s: (8.0 * params.locking_speed) as f32,
        main_pressure_max_pa: (1.5 * params.grow_pressure) as f32,
        locking_pressure_max_pa: params.max_locking_pressure as f32,
        growth_threshold_pa: params.growth_threshold as f32,
    }
}

/// The simulated device.
pub struct SimDevice {
    firmware: Firmware,
    plant: Plant,
    decoder: FrameDecoder<MAX_FRAME>,
    time_us: u64,
    out: Vec<u8>,
    /// Frames that failed to decode (corrupted on the link).
    pub bad_frames: u64,
}

/// Why a simulated device cannot be made.
#[derive(Debug, thiserror::Error)]
pub enum SimError {
    /// The firmware refused the board or the limits.
    #[error("simulated device: the firmware refused its configuration: {0:?}")]
    Config(vine_firmware::ConfigError),
}

impl SimDevice {
    /// A device at rest for `params`: the firmware with [`hard_limits`] on a
    /// two-tendon, two-lock board, the plant of [`PlantConfig::of`].
    pub fn new(params: &RobotParams) -> Result<Self, SimError> {
        Self::with_plant(params, PlantConfig::of(params))
    }

    /// With a given plant.
    pub fn with_plant(params: &RobotParams, config: PlantConfig) -> Result<Self, SimError> {
        let mut board = BoardConfig::new(2, 2);
        for r in board.tendon_reels.iter_mut().chain(board.locking_reels.iter_mut()) {
            r.counts_per_m = config.counts_per_m as f32;
        }
        board.main_reel.counts_per_m = config.counts_per_m as f32;
        let firmware = Firmware::new(board, hard_limits(params)).map_err(SimError::Config)?;
        Ok(SimDevice {
            firmware,
            plant: Plant::new(config),
            decoder: FrameDecoder::default(),
            time_us: 0,
            out: Vec::new(),
            bad_frames: 0,
        })
    }

    /// The plant.
    pub fn plant(&self) -> &Plant {
        &self.plant
    }

    /// The plant, to disturb it (a leak, a stuck reel).
    pub fn plant_mut(&mut self) -> &mut Plant {
        &mut self.plant
    }

    /// The firmware.
    pub fn firmware(&self) -> &Firmware {
        &self.firmware
    }

    /// Device time (us).
    pub fn time_us(&self) -> u64 {
        self.time_us
    }

    /// Bytes from the host.
    pub fn receive(&mut self, bytes: &[u8]) {
        let frames: Vec<_> = self.decoder.push::<HostMsg>(bytes).collect();
        for f in frames {
            match f {
                Ok(frame) => {
                    let out = self.firmware.handle(frame, self.time_us);
                    self.emit(out.iter());
                }
                Err(_) => self.bad_frames += 1,
            }
        }
    }

    fn emit<'a>(&mut self, frames: impl Iterator<Item = &'a vine_protocol::Frame<vine_protocol::DeviceMsg>>) {
        let mut buf = [0u8; MAX_FRAME];
        for f in frames {
            if let Ok(bytes) = encode(f, &mut buf) {
                self.out.extend_from_slice(bytes);
            }
        }
    }

    /// Advance device time by `us`, stepping the plant and the firmware at
    /// 1 kHz (a remainder below a step is kept for the next call).
    pub fn advance(&mut self, us: u64) {
        let end = self.time_us + us;
        while self.time_us + STEP_US <= end {
            self.plant.step(STEP_US as f64 * 1e-6);
            self.time_us += STEP_US;
            let out = self.firmware.step(&mut self.plant, self.time_us);
            self.emit(out.iter());
        }
    }

    /// The bytes for the host since the last call.
    pub fn take_output(&mut self) -> Vec<u8> {
        std::mem::take(&mut self.out)
    }

    /// Restart the device: the firmware starts over (its session, faults
    /// and clock), the plant keeps its physical state.
    pub fn reset(&mut self, params: &RobotParams) -> Result<(), SimError> {
        let config = self.plant.config().clone();
        let plant = std::mem::replace(&mut self.plant, Plant::new(config.clone()));
        *self = Self::with_plant(params, config)?;
        self.plant = plant;
        Ok(())
    }
}
