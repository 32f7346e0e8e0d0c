//! Where the persistent parameters live: the last 4 KiB sector of the
//! Pico's 2 MiB flash (`memory.x` keeps it out of the link), holding the
//! core's bytes behind their length and its complement.
//!
//! The core checks what it stores (a versioned blob with its own CRC) and
//! reads it back after every save; this layer only has to give back exactly
//! the bytes it was given, or say that it holds none or that its header is
//! damaged.
//!
//! Sector layout (little-endian): `len: u16`, `!len: u16`, then `len`
//! bytes; the rest of the sector erased (0xFF). An erased sector reads
//! `0xffff, 0xffff`, which is no valid header: nothing stored.

/// The Pico's flash (W25Q16JV).
pub const FLASH_SIZE: usize = 2 * 1024 * 1024;
/// One erase sector.
pub const SECTOR_SIZE: usize = 4096;
/// The parameters' sector, from the flash's start (`memory.x`'s PARAMS).
pub const OFFSET: u32 = (FLASH_SIZE - SECTOR_SIZE) as u32;
/// The header: the length and its complement.
pub const HEADER_SIZE: usize = 4;
/// The most bytes the sector holds.
pub const MAX_BYTES: usize = SECTOR_SIZE - HEADER_SIZE;

/// What a sector's header says.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Header {
    /// Erased: nothing stored.
    Empty,
    /// This many bytes follow.
    Holds(usize),
    /// Neither erased nor a valid length (an interrupted write, a
    /// different use of the sector).
    Damaged,
}

/// Read a sector's header.
pub fn header(bytes: [u8; HEADER_SIZE]) -> Header {
    let len = u16::from_le_bytes([bytes[0], bytes[1]]);
    let check = u16::from_le_bytes([bytes[2], bytes[3]]);
    if len == 0xffff && check == 0xffff {
        Header::Empty
    } else if check == !len && usize::from(len) <= MAX_BYTES {
        Header::Holds(usize::from(len))
    } else {
        Header::Damaged
    }
}

/// The header for `len` bytes; `None` past [`MAX_BYTES`].
pub fn header_for(len: usize) -> Option<[u8; HEADER_SIZE]> {
    if len > MAX_BYTES {
        return None;
    }
    let len = len as u16;
    let [a, b] = len.to_le_bytes();
    let [c, d] = (!len).to_le_bytes();
    Some([a, b, c, d])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_sector_is_the_one_memory_x_keeps_out_of_the_link() {
        let memory = include_str!("../memory.x");
        let line = |name: &str| memory.lines().find(|l| l.trim_start().starts_with(name)).unwrap().to_string();
        assert!(line("PARAMS").contains("ORIGIN = 0x101FF000, LENGTH = 4K"), "{memory}");
        assert!(line("FLASH").contains("LENGTH = 2048K - 0x100 - 4K"), "{memory}");
        assert_eq!(0x1000_0000 + OFFSET, 0x101F_F000);
        assert_eq!(OFFSET as usize % SECTOR_SIZE, 0);
    }

    #[test]
    fn every_length_reads_back_and_an_erased_sector_holds_nothing() {
        assert_eq!(header([0xff; 4]), Header::Empty);
        for len in [0, 1, 255, 256, 1234, MAX_BYTES] {
            assert_eq!(header(header_for(len).unwrap()), Header::Holds(len), "{len}");
        }
        assert_eq!(header_for(MAX_BYTES + 1), None);
        assert_eq!(header_for(usize::MAX), None);
    }

    #[test]
    fn a_header_that_is_not_erased_and_not_a_length_is_damaged() {
        // A length whose complement does not match (one bit flipped, a
        // write cut short after the length).
        let mut h = header_for(100).unwrap();
        h[2] ^= 1;
        assert_eq!(header(h), Header::Damaged);
        assert_eq!(header([100, 0, 0xff, 0xff]), Header::Damaged);
        // A consistent header for more than the sector holds.
        let big = (MAX_BYTES + 1) as u16;
        let [a, b] = big.to_le_bytes();
        let [c, d] = (!big).to_le_bytes();
        assert_eq!(header([a, b, c, d]), Header::Damaged);
        // Zeroed (programmed, not erased).
        assert_eq!(header([0; 4]), Header::Damaged);
    }
}
