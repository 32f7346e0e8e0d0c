//! The reels of a robot: how many of each, their order on the wire and
//! their names. The one definition the firmware, the host, the terminal and
//! the command line share.
//!
//! ```
//! use vine_protocol::layout::{Layout, Role};
//!
//! let l = Layout::PLANAR;
//! assert_eq!(l.reels(), 5);
//! assert_eq!(l.name(2), Some("main"));
//! assert_eq!(l.index("locking-b"), Some(4));
//! assert_eq!(l.role(0), Some(Role::Tendon(0)));
//! ```

use crate::msg::{MAX_LOCKING, MAX_TENDONS};

/// A robot's reels, in the order of the protocol's lists: tendons, the
/// main reel, locking reels. The one definition of their names.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Layout {
    /// Tendon reels (at most [`MAX_TENDONS`]).
    pub tendons: u8,
    /// Locking reels (at most [`MAX_LOCKING`]).
    pub locking: u8,
}

/// Names of the tendon reels, in order.
const TENDON_NAMES: [&str; MAX_TENDONS] = ["tendon-a", "tendon-b", "tendon-c", "tendon-d"];
/// Names of the locking reels, in order.
const LOCKING_NAMES: [&str; MAX_LOCKING] = ["locking-a", "locking-b", "locking-c", "locking-d"];

/// What a reel does.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Role {
    /// Tendon `i`: displacement <= 0 shortens it.
    Tendon(u8),
    /// The main body's reel: payout is twice the everted length.
    Main,
    /// Locking body `i`'s reel: payout is twice its length.
    Locking(u8),
}

impl Layout {
    /// The planar robot: two tendons, two locking bodies.
    pub const PLANAR: Layout = Layout { tendons: 2, locking: 2 };

    /// Every reel.
    pub const fn reels(self) -> usize {
        self.tendons as usize + 1 + self.locking as usize
    }

    /// The main reel's index.
    pub const fn main(self) -> usize {
        self.tendons as usize
    }

    /// Whether the counts fit the protocol's lists.
    pub const fn is_valid(self) -> bool {
        self.tendons as usize <= MAX_TENDONS && self.locking as usize <= MAX_LOCKING
    }

    /// The role of reel `i`, if the layout has it.
    pub fn role(self, i: usize) -> Option<Role> {
        let (nt, nl) = (self.tendons as usize, self.locking as usize);
        if !self.is_valid() || i >= nt + 1 + nl {
            None
        } else if i < nt {
            Some(Role::Tendon(i as u8))
        } else if i == nt {
            Some(Role::Main)
        } else {
            Some(Role::Locking((i - nt - 1) as u8))
        }
    }

    /// The name of reel `i` ("tendon-a", "main", "locking-b").
    pub fn name(self, i: usize) -> Option<&'static str> {
        Some(match self.role(i)? {
            Role::Tendon(t) => TENDON_NAMES[t as usize],
            Role::Main => "main",
            Role::Locking(l) => LOCKING_NAMES[l as usize],
        })
    }

    /// The index of the reel called `name`.
    pub fn index(self, name: &str) -> Option<usize> {
        (0..self.reels()).find(|&i| self.name(i) == Some(name))
    }
}
