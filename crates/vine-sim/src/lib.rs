//! The simulated vine robot.
//!
//! [`plant`] is the physics (motors, pressures, growth, locking, slip); the
//! simulated device drives it through the firmware core's hardware traits,
//! so the simulation runs the very logic the microcontroller runs.

#![warn(missing_docs)]

pub mod device;
pub mod plant;
#[cfg(unix)]
pub mod pty;

pub use device::{SimDevice, SimError, SimOptions, Storage, hard_limits};
pub use plant::{Plant, PlantConfig, ReelKind};
pub use vine_firmware::ParamsLoaded;
