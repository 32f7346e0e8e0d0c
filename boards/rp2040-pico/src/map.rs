//! The reels and pressure channels this board has, as flat indices into
//! its arrays (the core's telemetry order: tendons, main, locking).

use vine_firmware::{Channel, HwError, ReelId};

use crate::calib;

/// Reels fitted, in the core's flat order.
pub const REELS: usize = (calib::TENDONS + 1 + calib::LOCKING_BODIES) as usize;

/// The flat index (tendons, main, locking) of a reel this board has;
/// [`HwError::NoSuchDevice`] for one it has not.
pub fn reel_index(reel: ReelId) -> Result<usize, HwError> {
    let (nt, nl) = (calib::TENDONS, calib::LOCKING_BODIES);
    match reel {
        ReelId::Tendon(i) if i < nt => Ok(i as usize),
        ReelId::Main => Ok(nt as usize),
        ReelId::Locking(i) if i < nl => Ok((nt + 1 + i) as usize),
        _ => Err(HwError::NoSuchDevice),
    }
}

/// Index of a pressure channel in the board's arrays: main 0, locking 1.
pub fn channel_index(channel: Channel) -> usize {
    match channel {
        Channel::Main => 0,
        Channel::Locking => 1,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_reel_the_core_asks_for_has_its_own_index_in_telemetry_order() {
        let nt = calib::TENDONS as usize;
        let order: Vec<ReelId> = (0..REELS).map(|i| ReelId::from_index(i, nt)).collect();
        assert_eq!(order, [ReelId::Tendon(0), ReelId::Tendon(1), ReelId::Main, ReelId::Locking(0), ReelId::Locking(1)]);
        for (i, &r) in order.iter().enumerate() {
            assert_eq!(reel_index(r), Ok(i), "{r:?}");
        }
        for r in [ReelId::Tendon(2), ReelId::Locking(2), ReelId::Tendon(255), ReelId::Locking(255)] {
            assert_eq!(reel_index(r), Err(HwError::NoSuchDevice), "{r:?}");
        }
        assert_eq!((channel_index(Channel::Main), channel_index(Channel::Locking)), (0, 1));
    }
}
