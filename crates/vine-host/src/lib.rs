//! The host controller: drives a vine robot, real (serial) or simulated,
//! through a plan, and records every frame to an MCAP log.
//!
//! The binary (`vine run`, `vine jog`, `vine status`, `vine estop`,
//! `vine log`) and the web terminal are thin fronts over this library.

#![warn(missing_docs)]

#[cfg(unix)]
pub mod control;
#[doc(hidden)]
pub mod fuzzing;
pub mod link;
pub mod log;
pub mod plan_file;
pub mod run;
pub mod session;
