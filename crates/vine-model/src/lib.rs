//! # vine-model
//!
//! The pure models of a shape-locking vine robot (Wang et al., UCSB): an
//! everting fabric tube steered by two tendons, with two locking bodies that
//! freeze the curvature of the part they cover. This crate is the contract of
//! `docs/MODEL.md` in code:
//!
//! - [`kinematics`]: piecewise-constant-curvature segments from tendon
//!   displacements, chains, body points, tip pose and approach angle;
//! - [`state`]: everted segments, a locked prefix and one free segment, and
//!   the grow / steer / lock / unlock / retract transitions;
//! - [`statics`]: wrinkle tension, locking friction, capstan friction and the
//!   hold check;
//! - [`growth`]: the threshold growth law and reel kinematics;
//! - [`params`]: robot parameters with the `ucsb2021` preset and validation;
//! - [`scene`]: obstacles, base pose and region of interest, with the
//!   reference point tests; [`collision`]: exact arc-vs-obstacle intervals;
//! - [`units`]: reading "16 mm", "28 kPa", "15 deg" into SI;
//! - [`math`]: the planar types and numeric primitives all engines share.
//!
//! It has no I/O and no threads and builds `no_std` + `alloc`, so the same
//! code runs in the firmware, in the browser and on the host. All angles are
//! radians and all quantities SI inside.
//!
//! ```
//! use vine_model::{RobotParams, RobotState, TendonDisplacement};
//! let params = RobotParams::ucsb2021();
//! let mut robot = RobotState::new();
//! robot.grow(0.20, &params)?;                                   // 200 mm straight
//! robot.steer(TendonDisplacement::new(0.0, -0.02), &params)?;   // bend toward +x
//! robot.lock(&params)?;                                         // freeze it
//! robot.grow(0.15, &params)?;
//! robot.steer(TendonDisplacement::new(-0.03, 0.0), &params)?;   // bend back
//! let tip = robot.tip(params.tendon_offset);
//! assert!(tip.x > 0.0 && tip.phi < 0.0);
//! # Ok::<(), vine_model::StateError>(())
//! ```
#![no_std]
#![deny(missing_docs)]

extern crate alloc;

pub mod collision;
pub mod error;
pub mod growth;
pub mod kinematics;
pub mod math;
pub mod params;
pub mod scene;
pub mod selfcollision;
pub mod state;
pub mod statics;
pub mod units;

pub use error::FieldError;
pub use growth::GrowthLaw;
pub use kinematics::{Arc, Segment, TendonDisplacement, body_pose, tip_pose};
pub use math::{Point2, Pose};
pub use params::RobotParams;
pub use scene::{Obstacle, Region, Scene};
pub use state::{RobotState, Side, StateError};
