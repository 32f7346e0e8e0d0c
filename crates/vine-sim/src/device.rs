//! The simulated device: the firmware core driving the [`Plant`] through
//! the same hardware traits a board implements, and bytes in and out in
//! the protocol's framing, so a host cannot tell it from a board.
//!
//! [`SimDevice`] is stepped explicitly (device time is its own), so it runs
//! as fast as the machine allows in-process, in lockstep with a host, or in
//! real time behind a pseudo-terminal ([`crate::pty`]).

use vine_firmware::{BoardConfig, Channel, Firmware, Hardware, HwError, ParamsLoaded, ReelId};
use vine_model::RobotParams;
use vine_protocol::frame::{FrameDecoder, FrameError, MAX_FRAME, encode};
use vine_protocol::{HostMsg, Limits};

use crate::plant::{Plant, PlantConfig};

/// The control period (us): the firmware steps at 1 kHz.
pub const STEP_US: u64 = 1_000;

/// Where the simulated device keeps its parameters (a board's flash).
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub enum Storage {
    /// None: `SaveParams` is refused `Storage`.
    None,
    /// In memory, for the device's lifetime (the in-process simulator).
    #[default]
    Memory,
    /// A file, written atomically (`vine sim-device --params FILE`).
    File(std::path::PathBuf),
}

/// The simulated hardware: the plant, its encoders as the firmware reads
/// them, and the parameter storage.
struct SimHw<'a> {
    plant: &'a mut Plant,
    /// Counts at the firmware's start: incremental encoders count from
    /// there (0 for a device made with its plant).
    zero: &'a [i32; 5],
    storage: &'a Storage,
    memory: &'a mut Vec<u8>,
}

impl Hardware for SimHw<'_> {
    fn read_encoder(&mut self, reel: ReelId) -> Result<i32, HwError> {
        let i = reel_index(reel).ok_or(HwError::NoSuchDevice)?;
        Ok(self.plant.encoder(i).wrapping_sub(self.zero[i]))
    }

    fn drive_motor(&mut self, reel: ReelId, duty: f32) -> Result<(), HwError> {
        let i = reel_index(reel).ok_or(HwError::NoSuchDevice)?;
        let r = self.plant.reel_mut(i).ok_or(HwError::NoSuchDevice)?;
        r.duty = f64::from(duty).clamp(-1.0, 1.0);
        r.enabled = true;
        Ok(())
    }

    fn disable_motor(&mut self, reel: ReelId) -> Result<(), HwError> {
        let i = reel_index(reel).ok_or(HwError::NoSuchDevice)?;
        let r = self.plant.reel_mut(i).ok_or(HwError::NoSuchDevice)?;
        r.duty = 0.0;
        r.enabled = false;
        Ok(())
    }

    fn brake_motor(&mut self, reel: ReelId) -> Result<(), HwError> {
        // The driver on at duty 0: the plant brakes an enabled reel at 0.
        self.drive_motor(reel, 0.0)
    }

    fn home_switch(&mut self, reel: ReelId) -> Option<bool> {
        self.plant.home_switch(reel_index(reel)?)
    }

    fn read_pressure(&mut self, channel: Channel) -> Result<f32, HwError> {
        Ok(match channel {
            Channel::Main => self.plant.main.value,
            Channel::Locking => self.plant.locking.value,
        } as f32)
    }

    fn set_pressure(&mut self, channel: Channel, pa: f32) -> Result<(), HwError> {
        let gain = self.plant.regulator_gain(channel);
        let p = match channel {
            Channel::Main => &mut self.plant.main,
            Channel::Locking => &mut self.plant.locking,
        };
        p.set_point = f64::from(pa) * gain;
        Ok(())
    }

    fn vent(&mut self, channel: Channel) -> Result<(), HwError> {
        match channel {
            Channel::Main => self.plant.main.set_point = 0.0,
            Channel::Locking => self.plant.locking.set_point = 0.0,
        }
        Ok(())
    }

    fn load_params(&mut self, buf: &mut [u8]) -> Result<usize, HwError> {
        let bytes = match self.storage {
            Storage::None => return Err(HwError::NoSuchDevice),
            Storage::Memory => self.memory.clone(),
            Storage::File(path) => match std::fs::read(path) {
                Ok(b) => b,
                Err(e) if e.kind() == std::io::ErrorKind::NotFound => Vec::new(),
                Err(_) => return Err(HwError::Device),
            },
        };
        let n = bytes.len().min(buf.len());
        buf[..n].copy_from_slice(&bytes[..n]);
        Ok(n)
    }

    fn store_params(&mut self, bytes: &[u8]) -> Result<(), HwError> {
        match self.storage {
            Storage::None => Err(HwError::NoSuchDevice),
            Storage::Memory => {
                *self.memory = bytes.to_vec();
                Ok(())
            }
            Storage::File(path) => vine_config::write_atomic(path, bytes).map_err(|_| HwError::Device),
        }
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
    storage: Storage,
    memory: Vec<u8>,
    zero: [i32; 5],
    /// What the parameter storage held at start.
    pub loaded: ParamsLoaded,
}

/// How a simulated device starts.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct SimOptions {
    /// Where its parameters are kept.
    pub storage: Storage,
    /// Start as a board does, no reel homed (a plant starts at every reel's
    /// zero, so by default it is homed).
    pub unhomed: bool,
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
    /// two-tendon, two-lock board, the plant of [`PlantConfig::of`], every
    /// reel homed, parameters kept in memory.
    pub fn new(params: &RobotParams) -> Result<Self, SimError> {
        Self::with_plant(params, PlantConfig::of(params))
    }

    /// With a given plant.
    pub fn with_plant(params: &RobotParams, config: PlantConfig) -> Result<Self, SimError> {
        Self::with_options(params, config, SimOptions::default())
    }

    /// With a given plant and options; the stored parameters (if any) are
    /// loaded as a board loads its flash ([`SimDevice::loaded`] says how
    /// that went).
    pub fn with_options(params: &RobotParams, config: PlantConfig, options: SimOptions) -> Result<Self, SimError> {
        let mut board = BoardConfig::new(2, 2);
        for r in board.tendon_reels.iter_mut().chain(board.locking_reels.iter_mut()) {
            r.counts_per_m = config.counts_per_m as f32;
        }
        board.main_reel.counts_per_m = config.counts_per_m as f32;
        board.homed_at_start = !options.unhomed;
        let firmware = Firmware::new(board, hard_limits(params)).map_err(SimError::Config)?;
        let mut d = SimDevice {
            firmware,
            plant: Plant::new(config),
            decoder: FrameDecoder::default(),
            time_us: 0,
            out: Vec::new(),
            storage: options.storage,
            memory: Vec::new(),
            zero: [0; 5],
            loaded: ParamsLoaded::Nothing,
        };
        d.load();
        Ok(d)
    }

    fn hw(&mut self) -> SimHw<'_> {
        SimHw { plant: &mut self.plant, zero: &self.zero, storage: &self.storage, memory: &mut self.memory }
    }

    fn load(&mut self) {
        let mut fw = self.firmware.clone();
        self.loaded = fw.load_params(&mut self.hw());
        self.firmware = fw;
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

    /// Bytes from the host: each frame handled; a frame whose CRC is good
    /// but which does not decode refused by its number; line noise counted.
    pub fn receive(&mut self, bytes: &[u8]) {
        let frames: Vec<_> = self.decoder.push::<HostMsg>(bytes).collect();
        for f in frames {
            let out = match f {
                Ok(frame) => self.firmware.handle(frame, self.time_us),
                Err(FrameError::Decode { seq }) => self.firmware.undecodable(seq),
                Err(_) => {
                    self.firmware.note_bad_frame();
                    continue;
                }
            };
            self.emit(out.iter());
        }
    }

    /// Each frame after a lone delimiter, as the board sends them (a
    /// corrupted delimiter then costs one frame, not two).
    fn emit<'a>(&mut self, frames: impl Iterator<Item = &'a vine_protocol::Frame<vine_protocol::DeviceMsg>>) {
        let mut buf = [0u8; MAX_FRAME];
        for f in frames {
            if let Ok(bytes) = encode(f, &mut buf) {
                self.out.push(vine_protocol::frame::DELIMITER);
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
            let mut hw =
                SimHw { plant: &mut self.plant, zero: &self.zero, storage: &self.storage, memory: &mut self.memory };
            // The step timed on this computer, as a board times it.
            let t0 = std::time::Instant::now();
            let out = self.firmware.step(&mut hw, self.time_us);
            let us = t0.elapsed().as_micros().min(u128::from(u32::MAX)) as u32;
            self.firmware.note_step_time(us);
            self.emit(out.iter());
        }
    }

    /// `frames` of its output could not be sent (a full link): counted in
    /// its telemetry's `dropped_frames`.
    pub fn note_dropped(&mut self, frames: u32) {
        for _ in 0..frames {
            self.firmware.note_dropped_frame();
        }
    }

    /// The bytes for the host since the last call.
    pub fn take_output(&mut self) -> Vec<u8> {
        std::mem::take(&mut self.out)
    }

    /// Restart the device: the firmware starts over (its session, faults,
    /// clock and references: a restarted board's reels are unhomed, unless
    /// the plant is back at its zero, [`SimDevice::new`]), its stored
    /// parameters are loaded again, the plant keeps its physical state.
    pub fn reset(&mut self, params: &RobotParams) -> Result<(), SimError> {
        let config = self.plant.config().clone();
        let plant = std::mem::replace(&mut self.plant, Plant::new(config.clone()));
        let zero: [i32; 5] = core::array::from_fn(|i| plant.encoder(i));
        let options = SimOptions { storage: self.storage.clone(), unhomed: zero != [0; 5] };
        let memory = std::mem::take(&mut self.memory);
        *self = Self::with_options(params, config, options)?;
        (self.plant, self.memory, self.zero) = (plant, memory, zero);
        self.load();
        Ok(())
    }
}
