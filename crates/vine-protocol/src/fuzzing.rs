//! The stream decoder's contract, as a check shared by the fuzz target
//! (`fuzz/fuzz_targets/frame_decoder.rs` at the workspace root) and the
//! generated-corpus test (`tests/fuzz_corpus.rs`). Not part of the API.
//!
//! [`frame_decoder`] runs the input through a [`FrameDecoder`] for
//! [`HostMsg`] and for [`DeviceMsg`] (each with a buffer of its direction's
//! [`MAX_HOST_FRAME`] / [`MAX_DEVICE_FRAME`], and once more with a 16-byte
//! buffer so that over-long runs are common) and `assert!`s, byte by byte,
//! exactly what the decoder must yield:
//!
//! - nothing for a byte that is not a delimiter, except `Overflow` for the
//!   byte after `N` in a run, once per run;
//! - at a delimiter: nothing for an empty or discarded run, else what
//!   [`decode`] gives for the run's bytes (never `Overflow` or an encoder
//!   error);
//! - every frame decoded re-encodes, and decodes back to the same bytes;
//! - the same sequence of results when the input is pushed in chunks
//!   (sizes taken from the input) as when it is fed byte by byte;
//! - whatever came before, a delimiter and a valid frame then yield exactly
//!   that frame.
//!
//! A panic (from an assertion or from the decoder) is what a fuzzer
//! reports. Panic messages start `frame_decoder:`.

use core::fmt::Debug;

use serde::Serialize;
use serde::de::DeserializeOwned;

use crate::frame::{DELIMITER, FrameDecoder, FrameError, MAX_DEVICE_FRAME, MAX_FRAME, MAX_HOST_FRAME, decode, encode};
use crate::msg::{DeviceMsg, Frame, HostMsg};

/// Buffer of the small decoder: shorter than most frames.
pub const SMALL: usize = 16;

/// Check the decoder's contract on `data` (see the module docs).
pub fn frame_decoder(data: &[u8]) {
    let host = Frame { seq: 1, msg: HostMsg::Heartbeat };
    let device = Frame { seq: 1, msg: DeviceMsg::Ack { seq: 2 } };
    check::<HostMsg, MAX_HOST_FRAME>(data, &host);
    check::<DeviceMsg, MAX_DEVICE_FRAME>(data, &device);
    check::<HostMsg, SMALL>(data, &host);
    check::<DeviceMsg, SMALL>(data, &device);
}

/// What a run of results looked like: counts and a hash of the sequence.
#[derive(Debug, PartialEq, Eq)]
struct Summary {
    results: usize,
    frames: usize,
    hash: u32,
}

impl Summary {
    const fn new() -> Self {
        Summary { results: 0, frames: 0, hash: 0x811c_9dc5 }
    }

    fn mix(&mut self, bytes: &[u8]) {
        for &b in bytes {
            self.hash ^= u32::from(b);
            self.hash = self.hash.wrapping_mul(0x0100_0193);
        }
    }

    fn add<T: Serialize>(&mut self, result: &Result<Frame<T>, FrameError>) {
        self.results += 1;
        match result {
            Ok(frame) => {
                self.frames += 1;
                let mut buf = [0u8; MAX_FRAME];
                match encode(frame, &mut buf) {
                    Ok(bytes) => self.mix(bytes),
                    Err(e) => panic!("frame_decoder: decoded frame does not re-encode: {e}"),
                }
            }
            Err(e) => {
                let (tag, seq) = match *e {
                    FrameError::Crc => (0, 0),
                    FrameError::Cobs => (1, 0),
                    FrameError::Decode { seq } => (2, seq.map_or(0, |s| s.wrapping_add(1))),
                    FrameError::Overflow => (3, 0),
                    FrameError::BufferTooSmall => (4, 0),
                    FrameError::Encode => (5, 0),
                };
                self.mix(&[0xEE, tag]);
                self.mix(&seq.to_le_bytes());
            }
        }
    }
}

/// The decoded `frame` re-encodes, and that decodes to the same bytes
/// (compared as bytes, not values: a NaN is not equal to itself).
fn round_trip<T: Serialize + DeserializeOwned>(frame: &Frame<T>) {
    let mut first = [0u8; MAX_FRAME];
    let mut second = [0u8; MAX_FRAME];
    let bytes = match encode(frame, &mut first) {
        Ok(bytes) => &*bytes,
        Err(e) => panic!("frame_decoder: decoded frame does not re-encode: {e}"),
    };
    let copy = &mut second[..bytes.len()];
    copy.copy_from_slice(bytes);
    let back: Frame<T> = match decode(copy) {
        Ok(back) => back,
        Err(e) => panic!("frame_decoder: re-encoded frame does not decode: {e}"),
    };
    match encode(&back, &mut second) {
        Ok(again) => assert!(&*again == bytes, "frame_decoder: round trip changed the frame's bytes"),
        Err(e) => panic!("frame_decoder: round-tripped frame does not re-encode: {e}"),
    }
}

fn check<T, const N: usize>(data: &[u8], probe: &Frame<T>)
where
    T: Serialize + DeserializeOwned + PartialEq + Clone + Debug,
{
    // Byte by byte, against the rule.
    let mut decoder = FrameDecoder::<N>::new();
    let mut shadow = [0u8; N];
    let mut run = 0usize;
    let mut overflowed = false;
    let mut by_byte = Summary::new();
    for &byte in data {
        let result = decoder.feed::<T>(byte);
        if byte == DELIMITER {
            if overflowed || run == 0 {
                assert!(result.is_none(), "frame_decoder: a result for an empty or discarded run: {result:?}");
            } else {
                let Some(result) = result else {
                    panic!("frame_decoder: no result at the delimiter after {run} bytes");
                };
                let expected = match shadow.get_mut(..run) {
                    Some(body) => decode::<T>(body),
                    None => panic!("frame_decoder: run of {run} bytes kept by a decoder of {N}"),
                };
                assert!(
                    !matches!(result, Err(FrameError::Overflow | FrameError::BufferTooSmall | FrameError::Encode)),
                    "frame_decoder: wrong kind of error at a delimiter: {result:?}"
                );
                assert_eq!(result, expected, "frame_decoder: stream decoder and one-shot decode disagree");
                if let Ok(frame) = &result {
                    round_trip(frame);
                }
                by_byte.add(&result);
            }
            run = 0;
            overflowed = false;
        } else {
            if run == N && !overflowed {
                assert_eq!(result, Some(Err(FrameError::Overflow)), "frame_decoder: byte {} of a run", N + 1);
                by_byte.add(&Err::<Frame<T>, _>(FrameError::Overflow));
                overflowed = true;
            } else {
                assert!(result.is_none(), "frame_decoder: a result for byte {} of a run: {result:?}", run + 1);
            }
            if let Some(slot) = shadow.get_mut(run) {
                *slot = byte;
            }
            run = run.saturating_add(1);
        }
        assert!(decoder.is_discarding() == overflowed, "frame_decoder: discarding state is wrong");
        assert!(decoder.buffered() == if overflowed { 0 } else { run }, "frame_decoder: buffered count is wrong");
    }

    // In chunks whose sizes come from the input itself.
    let mut chunked = FrameDecoder::<N>::new();
    let mut by_chunk = Summary::new();
    let mut rest = data;
    let mut k = 0usize;
    while !rest.is_empty() {
        let size = data.get(k % data.len()).map_or(1, |&b| usize::from(b % 23) + 1).min(rest.len());
        let (chunk, tail) = rest.split_at(size);
        for result in chunked.push::<T>(chunk) {
            by_chunk.add(&result);
        }
        rest = tail;
        k += 1;
    }
    assert_eq!(by_byte, by_chunk, "frame_decoder: chunked and byte-wise feeding disagree");

    // Resynchronisation: a delimiter and a valid frame are always decoded.
    let mut buf = [0u8; MAX_FRAME];
    let frame = match encode(probe, &mut buf) {
        Ok(bytes) => bytes,
        Err(e) => panic!("frame_decoder: probe does not encode: {e}"),
    };
    for d in [&mut decoder, &mut chunked] {
        // Whatever the delimiter ends is the input's business.
        let _ = d.feed::<T>(DELIMITER);
        let mut got = d.push::<T>(frame);
        let first = got.next();
        assert!(first == Some(Ok(probe.clone())), "frame_decoder: no resync: {first:?}");
        let second = got.next();
        assert!(second.is_none(), "frame_decoder: more than the frame after a resync: {second:?}");
    }
}
