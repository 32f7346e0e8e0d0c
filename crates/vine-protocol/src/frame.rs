//! Framing: a [`Frame`] on the wire, and back.
//!
//! A frame on the wire is
//!
//! ```text
//! COBS( postcard(Frame<T>) ++ CRC-32C(postcard(Frame<T>)) as 4 bytes little-endian ) ++ 0x00
//! ```
//!
//! - **postcard** serialises the [`Frame`] (sequence number and message):
//!   integers as varints, `f32` as 4 bytes little-endian, enum variants and
//!   list lengths as one-byte varints.
//! - **CRC-32C** (Castagnoli, the `CRC-32/ISCSI` of the CRC catalogue:
//!   polynomial `0x1EDC6F41` reflected, initial value and final xor
//!   `0xFFFFFFFF`, check value `0xE3069283` for `"123456789"`) of those bytes
//!   is appended little-endian. Castagnoli rather than the Ethernet
//!   polynomial because it keeps a larger Hamming distance at these frame
//!   lengths; either catches every single-bit error and every burst of up to
//!   32 bits.
//! - **COBS** (consistent overhead byte stuffing) removes every `0x00` from
//!   the result at a cost of one byte per 254, so that **`0x00` is the
//!   delimiter** ([`DELIMITER`]) and can end every frame.
//!
//! [`encode`] writes one frame into a buffer ([`MAX_FRAME`] bytes always
//! suffice). [`FrameDecoder`] is fed the received bytes as they come, in any
//! chunks, and yields each frame or a [`FrameError`]. A byte stream never
//! gets the decoder stuck: whatever arrives, it starts afresh after the next
//! delimiter, so one corrupted frame costs that frame only, and garbage
//! followed by a delimiter costs nothing. A sender that cannot know what the
//! line carried before it (a host that just opened the port, a device after
//! reset) sends one `0x00` before its first frame; vine's senders put one
//! before every frame, so that a corrupted delimiter costs the frame it
//! ended and not the next one too. Consecutive delimiters are empty frames
//! and are skipped silently.

use core::fmt;
use core::marker::PhantomData;

use crc::{CRC_32_ISCSI, Crc};
use postcard::ser_flavors::{Cobs, Slice, crc::CrcModifier};
use serde::Serialize;
use serde::de::DeserializeOwned;

use crate::msg::{Frame, MAX_LOCKING, MAX_REELS, MAX_TENDONS};

/// The byte that ends every frame (and occurs nowhere inside one).
pub const DELIMITER: u8 = 0x00;

/// Bytes of the CRC-32C appended to the serialised frame.
pub const CRC_LEN: usize = 4;

/// The frame check: CRC-32C (see the module docs). A `static` so that its
/// 1 KiB table exists once.
static CRC32C: Crc<u32> = Crc::<u32>::new(&CRC_32_ISCSI);

// Largest postcard encodings, in bytes. Varints take 7 bits a byte: u16 at
// most 3, u32 at most 5, u64 at most 10. Enum discriminants and list lengths
// are below 128, one byte each; u8 and bool one byte; f32 four.
const U16: usize = 3;
const U32: usize = 5;
const U64: usize = 10;
const F32: usize = 4;
const TAG: usize = 1;
const LEN: usize = 1;

/// `Limits`: two u8 and ten f32.
const LIMITS: usize = 2 + 10 * F32;
/// `Targets`: two lists of f32, three f32 (one of them between the lists)
/// and a bool.
const TARGETS: usize = (LEN + MAX_TENDONS * F32) + F32 + (LEN + MAX_LOCKING * F32) + 2 * F32 + 1;
/// `Jog`: the actuator (tag and an u8 index) and an f32.
const JOG: usize = TAG + 1 + F32;
/// `HostMsg::Hello`: u16 and two u32.
const HELLO: usize = U16 + 2 * U32;
/// `Home`: the reel (u8), the mode's tag, its direction's tag and an f32.
const HOME: usize = 1 + TAG + TAG + F32;
/// `SetParam` / `DeviceMsg::Param`: u16 and f32.
const PARAM: usize = U16 + F32;
/// `HelloAck`: u16, u32, up to 24 bytes of firmware name, `Limits`.
const HELLO_ACK: usize = U16 + U32 + (LEN + 24) + LIMITS;
/// `Stats`: five u32.
const STATS: usize = 5 * U32;
/// `Telemetry`: u64 time, the reels (two f32 each), two f32, the state tag,
/// u16 faults, u32 last applied, u16 homed and the stats.
const TELEMETRY: usize = U64 + (LEN + MAX_REELS * 2 * F32) + 2 * F32 + TAG + U16 + U32 + U16 + STATS;
/// `DeviceMsg::Nack`: u32 and the reason's tag.
const NACK: usize = U32 + TAG;

const fn max(a: usize, b: usize) -> usize {
    if a > b { a } else { b }
}

/// Longest postcard encoding of a [`HostMsg`](crate::HostMsg) (its
/// `SetTargets`).
pub const MAX_HOST_MSG: usize = TAG + max(max(max(HELLO, LIMITS), max(TARGETS, JOG)), max(HOME, PARAM));

/// Longest postcard encoding of a [`DeviceMsg`](crate::DeviceMsg) (its
/// `Telemetry` with every reel).
pub const MAX_DEVICE_MSG: usize = TAG + max(max(HELLO_ACK, TELEMETRY), max(max(U32, PARAM), max(NACK, U16)));

/// Bytes on the wire of a frame whose message serialises to at most `msg`
/// bytes: sequence number, message and CRC, COBS overhead (one byte, plus one
/// per 254), and the delimiter.
pub const fn frame_len(msg: usize) -> usize {
    let raw = U32 + msg + CRC_LEN;
    raw + 1 + raw / 254 + 1
}

/// Longest frame of a [`HostMsg`](crate::HostMsg) on the wire, delimiter
/// included: the buffer a device needs to receive ([`FrameDecoder`]) and a
/// host to send ([`encode`]).
pub const MAX_HOST_FRAME: usize = frame_len(MAX_HOST_MSG);

/// Longest frame of a [`DeviceMsg`](crate::DeviceMsg) on the wire, delimiter
/// included.
pub const MAX_DEVICE_FRAME: usize = frame_len(MAX_DEVICE_MSG);

/// Longest frame of either direction on the wire, delimiter included: an
/// [`encode`] buffer of this size never is too small, and a
/// `FrameDecoder<MAX_FRAME>` never overflows on a valid frame.
pub const MAX_FRAME: usize = max(MAX_HOST_FRAME, MAX_DEVICE_FRAME);

/// Why a frame could not be encoded or decoded.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum FrameError {
    /// The frame's CRC does not match its bytes (or it is too short to
    /// carry one): the line corrupted it, or it was cut short.
    Crc,
    /// The bytes between two delimiters are not valid COBS.
    Cobs,
    /// The CRC matches but the bytes are not a frame of the expected
    /// message type (a message of the other direction, trailing bytes, a
    /// list too long, an unknown variant: a sender built from other message
    /// definitions). `seq` is the frame's sequence number when its first
    /// field reads as one, so the receiver can refuse it by number.
    Decode {
        /// The sequence number the frame begins with, if it reads.
        seq: Option<u32>,
    },
    /// More bytes than the decoder holds arrived without a delimiter; they
    /// were discarded up to the next delimiter (reported once per such run).
    Overflow,
    /// The buffer given to [`encode`] is too small for the frame.
    BufferTooSmall,
    /// The serialiser refused the value (a type whose `Serialize` fails or
    /// produces a sequence of unknown length; never for this crate's
    /// messages).
    Encode,
}

impl fmt::Display for FrameError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            FrameError::Crc => "frame CRC mismatch (corrupted or truncated frame)",
            FrameError::Cobs => "invalid COBS encoding in frame",
            FrameError::Decode { .. } => "frame has a valid CRC but is not a message of the expected type",
            FrameError::Overflow => "frame longer than the receive buffer, discarded up to the next delimiter",
            FrameError::BufferTooSmall => "buffer too small for the encoded frame",
            FrameError::Encode => "message could not be serialised",
        })
    }
}

impl core::error::Error for FrameError {}

/// Encode `frame` into `buf`: postcard, CRC-32C, COBS and the delimiter
/// (see the module docs). Returns the part of `buf` that holds the frame,
/// delimiter included, ready to be written to the line.
///
/// A buffer of [`MAX_FRAME`] bytes (or [`MAX_HOST_FRAME`] /
/// [`MAX_DEVICE_FRAME`] for one direction) is always large enough for this
/// crate's messages; a smaller one may give [`FrameError::BufferTooSmall`]
/// (`buf` then holds a partial frame, which must not be sent).
///
/// ```
/// use vine_protocol::{Frame, FrameDecoder, HostMsg, MAX_FRAME, encode};
///
/// let mut buf = [0u8; MAX_FRAME];
/// let bytes = encode(&Frame { seq: 7, msg: HostMsg::Heartbeat }, &mut buf).unwrap();
/// assert_eq!(bytes.last(), Some(&0x00));
///
/// let mut decoder = FrameDecoder::<MAX_FRAME>::new();
/// let frames: Vec<_> = decoder.push::<HostMsg>(bytes).collect();
/// assert_eq!(frames, [Ok(Frame { seq: 7, msg: HostMsg::Heartbeat })]);
/// ```
pub fn encode<'a, T: Serialize>(frame: &Frame<T>, buf: &'a mut [u8]) -> Result<&'a mut [u8], FrameError> {
    let cobs = Cobs::try_new(Slice::new(buf)).map_err(encode_error)?;
    postcard::serialize_with_flavor(frame, CrcModifier::new(cobs, CRC32C.digest())).map_err(encode_error)
}

fn encode_error(e: postcard::Error) -> FrameError {
    match e {
        postcard::Error::SerializeBufferFull => FrameError::BufferTooSmall,
        _ => FrameError::Encode,
    }
}

/// Decode one complete frame held in `bytes` (COBS-encoded, with or without
/// its final delimiter), in place: `bytes` is overwritten. For a frame that
/// arrived whole (a datagram, a DMA transfer ended by the delimiter); a byte
/// stream goes through [`FrameDecoder`].
///
/// An empty frame, or a delimiter anywhere but at the end, is
/// [`FrameError::Cobs`].
pub fn decode<T: DeserializeOwned>(bytes: &mut [u8]) -> Result<Frame<T>, FrameError> {
    let body = match bytes.split_last_mut() {
        Some((&mut DELIMITER, body)) => body,
        _ => bytes,
    };
    if body.is_empty() || body.contains(&DELIMITER) {
        return Err(FrameError::Cobs);
    }
    decode_body(body)
}

/// Decode the bytes between two delimiters (non-empty, no `0x00`), in place.
fn decode_body<T: DeserializeOwned>(body: &mut [u8]) -> Result<Frame<T>, FrameError> {
    let n = cobs::decode_in_place(body).map_err(|_| FrameError::Cobs)?;
    let payload = body.get(..n).ok_or(FrameError::Cobs)?;
    match postcard::take_from_bytes_crc32::<Frame<T>>(payload, CRC32C.digest()) {
        Ok((frame, [])) => Ok(frame),
        // Bytes left over, or a failure before (or at) the CRC: tell line
        // noise from a message of the wrong shape by the CRC over the whole.
        _ if crc_matches(payload) => {
            let seq = postcard::take_from_bytes::<u32>(payload).ok().map(|(seq, _)| seq);
            Err(FrameError::Decode { seq })
        }
        _ => Err(FrameError::Crc),
    }
}

/// The CRC-32C of `bytes` (the frame check; also what a device's stored
/// parameters carry).
pub fn crc32c(bytes: &[u8]) -> u32 {
    CRC32C.checksum(bytes)
}

/// Whether `payload` ends in the CRC-32C of the rest of it.
fn crc_matches(payload: &[u8]) -> bool {
    let Some(split) = payload.len().checked_sub(CRC_LEN) else {
        return false;
    };
    let (data, crc) = payload.split_at(split);
    let mut le = [0u8; CRC_LEN];
    le.copy_from_slice(crc);
    CRC32C.checksum(data) == u32::from_le_bytes(le)
}

/// A stream decoder: fed the received bytes in any chunks, it yields every
/// frame or error (see the module docs for the format).
///
/// `N` is the most bytes one frame may have before its delimiter;
/// [`MAX_FRAME`] (or [`MAX_HOST_FRAME`] on a device, [`MAX_DEVICE_FRAME`] on
/// a host) holds every valid frame. The decoder is `N` bytes and two words,
/// never allocates and never panics.
///
/// Two ways to feed it, which may be mixed:
///
/// - [`feed`](Self::feed) one byte: `None` while a frame is incomplete (or
///   is being discarded, or the byte is a delimiter ending nothing), else
///   the frame or the error the byte completed.
/// - [`push`](Self::push) a chunk: an iterator over everything the chunk
///   completes, in order. It feeds the bytes as it is advanced; bytes it has
///   not reached when dropped are not fed ([`Frames::remainder`]).
///
/// What it yields, per run of bytes up to a delimiter: the frame; or
/// [`FrameError::Cobs`], [`FrameError::Crc`] or [`FrameError::Decode`] for a
/// run that is not a valid frame of `T`; or, for a run longer than `N`
/// bytes, [`FrameError::Overflow`] once, as soon as byte `N + 1` arrives,
/// and nothing more until the delimiter. Empty runs (consecutive
/// delimiters) yield nothing. Either way the next byte after the delimiter
/// starts a new frame: that is the resynchronisation.
///
/// The message type is chosen per call, so one decoder may serve either
/// direction, but a frame must be decoded as the type it was sent as (the
/// other gives `Decode`, or rarely a wrong message of valid shape).
///
/// ```
/// use vine_protocol::{Frame, FrameDecoder, FrameError, DeviceMsg, MAX_DEVICE_FRAME, encode};
///
/// let mut buf = [0u8; MAX_DEVICE_FRAME];
/// let frame = Frame { seq: 3, msg: DeviceMsg::Ack { seq: 41 } };
/// let bytes = encode(&frame, &mut buf).unwrap();
///
/// let mut decoder = FrameDecoder::<MAX_DEVICE_FRAME>::new();
/// // Line noise, then the frame split across two reads.
/// assert_eq!(decoder.push::<DeviceMsg>(&[0x13, 0x37, 0x00]).next(), Some(Err(FrameError::Cobs)));
/// let (a, b) = bytes.split_at(2);
/// assert_eq!(decoder.push::<DeviceMsg>(a).next(), None);
/// assert_eq!(decoder.push::<DeviceMsg>(b).next(), Some(Ok(frame)));
/// ```
#[derive(Clone, Debug)]
pub struct FrameDecoder<const N: usize> {
    buf: [u8; N],
    len: usize,
    discarding: bool,
}

impl<const N: usize> Default for FrameDecoder<N> {
    fn default() -> Self {
        Self::new()
    }
}

impl<const N: usize> FrameDecoder<N> {
    /// An empty decoder, at the start of a frame.
    pub const fn new() -> Self {
        FrameDecoder { buf: [0; N], len: 0, discarding: false }
    }

    /// Feed one received byte; the frame or error it completes, if any.
    pub fn feed<T: DeserializeOwned>(&mut self, byte: u8) -> Option<Result<Frame<T>, FrameError>> {
        if byte == DELIMITER {
            let len = core::mem::take(&mut self.len);
            if core::mem::take(&mut self.discarding) || len == 0 {
                return None;
            }
            return Some(match self.buf.get_mut(..len) {
                Some(body) => decode_body(body),
                None => Err(FrameError::Overflow),
            });
        }
        if self.discarding {
            return None;
        }
        match self.buf.get_mut(self.len) {
            Some(slot) => {
                *slot = byte;
                self.len += 1;
                None
            }
            None => {
                self.len = 0;
                self.discarding = true;
                Some(Err(FrameError::Overflow))
            }
        }
    }

    /// Feed a chunk of received bytes: an iterator over the frames and errors
    /// they complete, in order (see the type's docs).
    pub fn push<'d, 'b, T: DeserializeOwned>(&'d mut self, bytes: &'b [u8]) -> Frames<'d, 'b, T, N> {
        Frames { decoder: self, bytes: bytes.iter(), _msg: PhantomData }
    }

    /// Drop the frame in progress (after a line break or a port reopen): the
    /// next byte starts a new frame.
    pub fn reset(&mut self) {
        self.len = 0;
        self.discarding = false;
    }

    /// Bytes of the frame in progress held so far (0 between frames and
    /// while an over-long run is being discarded).
    pub fn buffered(&self) -> usize {
        self.len
    }

    /// Whether an over-long run is being discarded up to the next delimiter.
    pub fn is_discarding(&self) -> bool {
        self.discarding
    }
}

/// The iterator of [`FrameDecoder::push`]: the frames and errors a chunk of
/// bytes completes.
#[derive(Debug)]
pub struct Frames<'d, 'b, T, const N: usize> {
    decoder: &'d mut FrameDecoder<N>,
    bytes: core::slice::Iter<'b, u8>,
    _msg: PhantomData<fn() -> T>,
}

impl<'b, T, const N: usize> Frames<'_, 'b, T, N> {
    /// The bytes of the chunk not fed yet.
    pub fn remainder(&self) -> &'b [u8] {
        self.bytes.as_slice()
    }
}

impl<T: DeserializeOwned, const N: usize> Iterator for Frames<'_, '_, T, N> {
    type Item = Result<Frame<T>, FrameError>;

    fn next(&mut self) -> Option<Self::Item> {
        for &byte in self.bytes.by_ref() {
            if let Some(result) = self.decoder.feed(byte) {
                return Some(result);
            }
        }
        None
    }

    fn size_hint(&self) -> (usize, Option<usize>) {
        // At most one item per byte (a delimiter, or the byte that overflows).
        (0, Some(self.bytes.len()))
    }
}

impl<T: DeserializeOwned, const N: usize> core::iter::FusedIterator for Frames<'_, '_, T, N> {}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn crc_is_crc32c() {
        // The catalogue's check value of CRC-32/ISCSI.
        assert_eq!(CRC32C.checksum(b"123456789"), 0xE306_9283);
    }

    #[test]
    fn crc_matches_needs_four_bytes() {
        assert!(!crc_matches(&[]));
        assert!(!crc_matches(&[1, 2, 3]));
        let mut payload = [0x42, 0, 0, 0, 0];
        payload[1..].copy_from_slice(&CRC32C.checksum(&[0x42]).to_le_bytes());
        assert!(crc_matches(&payload));
        payload[0] ^= 1;
        assert!(!crc_matches(&payload));
    }

    #[test]
    fn frame_len_bounds_cobs_overhead() {
        use postcard::ser_flavors::Flavor;
        // The worst case for COBS is no zero at all; check the bound
        // (sequence number, message and CRC, COBS, delimiter) against
        // postcard's encoder for every length up to three blocks, and that it
        // is exact below one block.
        let mut buf = [0u8; 1024];
        for raw in 0usize..=3 * 254 + 2 {
            for fill in [0x01, 0x00] {
                let mut f = Cobs::try_new(Slice::new(&mut buf)).unwrap();
                for _ in 0..raw {
                    f.try_push(fill).unwrap();
                }
                let len = f.finalize().unwrap().len();
                let msg = raw.saturating_sub(U32 + CRC_LEN);
                if raw >= U32 + CRC_LEN {
                    assert!(len <= frame_len(msg), "raw {raw}: {len} > {}", frame_len(msg));
                    if raw < 254 {
                        assert_eq!(len, frame_len(msg), "raw {raw}");
                    }
                }
            }
        }
    }

    #[test]
    fn zero_capacity_decoder_overflows_on_every_run() {
        let mut d = FrameDecoder::<0>::new();
        assert_eq!(d.feed::<u8>(1), Some(Err(FrameError::Overflow)));
        assert_eq!(d.feed::<u8>(1), None);
        assert_eq!(d.feed::<u8>(0), None);
        assert_eq!(d.feed::<u8>(1), Some(Err(FrameError::Overflow)));
    }
}
