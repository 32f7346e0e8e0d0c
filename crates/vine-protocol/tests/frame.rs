//! Framing: round trips of every message, golden bytes, sizes, corruption,
//! resynchronisation, chunking and over-long frames, and property tests.

mod common;

use common::*;
use proptest::prelude::*;
use serde::Serialize;
use serde::de::DeserializeOwned;
use vine_protocol::*;

/// Every result of feeding `bytes` to a fresh decoder of `N` bytes.
fn decode_all<T: DeserializeOwned, const N: usize>(bytes: &[u8]) -> Vec<Result<Frame<T>, FrameError>> {
    let mut d = FrameDecoder::<N>::new();
    d.push::<T>(bytes).collect()
}

fn round_trip<T, const N: usize>(frames: &[Frame<T>])
where
    T: Serialize + DeserializeOwned + PartialEq + Clone + std::fmt::Debug,
{
    for f in frames {
        let bytes = encoded(f);
        assert!(bytes.len() <= N, "{f:?}: {} bytes", bytes.len());
        assert_eq!(bytes.last(), Some(&DELIMITER));
        assert!(!bytes[..bytes.len() - 1].contains(&DELIMITER), "{f:?}: a 0x00 inside the frame");
        assert_eq!(decode_all::<T, N>(&bytes), [Ok(f.clone())], "{f:?}");
        // The one-shot decode, with and without the delimiter.
        assert_eq!(decode::<T>(&mut bytes.clone()), Ok(f.clone()));
        assert_eq!(decode::<T>(&mut bytes[..bytes.len() - 1].to_vec()), Ok(f.clone()));
    }
}

#[test]
fn every_host_message_round_trips() {
    round_trip::<HostMsg, MAX_HOST_FRAME>(&host_all());
}

#[test]
fn every_device_message_round_trips() {
    round_trip::<DeviceMsg, MAX_DEVICE_FRAME>(&device_all());
}

/// The bytes of one canonical instance of every message (`common`'s
/// `host_canonical` and `device_canonical`), in variant order.
///
/// If this test fails, the bytes on the wire changed: a host and a firmware
/// built before and after the change no longer understand each other. Edit
/// `SCHEMA` in msg.rs to describe the change (so `SCHEMA_HASH` changes and
/// the handshake refuses mismatched builds), bump `PROTOCOL_VERSION` if the
/// meaning changed, then update these constants and `SCHEMA_HASH_LITERAL`.
const GOLDEN_HOST: [&str; 13] = [
    // Hello { version: 2, schema: SCHEMA_HASH, session: 0x12345678 }
    "0201100292e58fba03f8acd19101ba5f29ba00",
    // Configure(limits)
    "050201020201011a3fcdcc4cbd9a99193f9a99193f0ad7233ccdcc4c3d0ad7233c0428204704c4064708409c463c344c0400",
    // SetTargets
    "04030202010101050ad7a3bc010c803e02cdcccc3dcdcccc3d04c0da460950c34601a5efa44d00",
    // Jog(Tendon(1), -0.005)
    "0304030a010ad7a3bb9dec21b700",
    // Stop
    "0705046619d36b00",
    // EStop
    "070605fc325fad00",
    // ClearFault
    "0707067f59adad00",
    // Heartbeat
    "07080781d0bfb800",
    // Goodbye
    "070908d2740ef500",
    // Home { reel: 2, Seek { toward: Negative, position_m: 0 } }
    "050a0902010101010105210b36da00",
    // GetParam { id: 0x0123 }
    "090b0aa302450cabfa00",
    // SetParam { id: 0x0123, value: 150 }
    "050c0ba30201071643144765c000",
    // SaveParams
    "070d0c11821e7c00",
];

const GOLDEN_DEVICE: [&str; 6] = [
    // HelloAck
    "0201170292e58fba030d76696e652d667720302e312e30020201011a3fcdcc4cbd9a99193f9a99193f0ad7233ccdcc4c3d0ad7233c0428204704c4064708409c46209db80500",
    // Telemetry with five reels
    "0b020187ad4b050ad723bc010101090ad7a3bc6f1283ba010b803e6f12033bcdcccc3d01010105cdcccc3d01010101045cda460528c3460109031f9c03b4010201052b835f2700",
    // Ack { seq: 3 }
    "0803020313a05fbe00",
    // Nack { seq: 4, reason: Unsafe }
    "0904030404844c7b5000",
    // Fault { flags: OVERPRESSURE | TRACKING }
    "08050422eb0af7d400",
    // Param { id: 0x0123, value: 150 }
    "050605a3020107164392d8ed2b00",
];

/// `SCHEMA_HASH` as it is now: an edit of `SCHEMA` fails here, so that the
/// golden bytes above are looked at in the same change.
const SCHEMA_HASH_LITERAL: u32 = 0x3743_f292;

#[test]
fn golden_bytes() {
    assert_eq!(SCHEMA_HASH, SCHEMA_HASH_LITERAL, "SCHEMA changed: review the golden bytes, then update the literal");
    assert_eq!(SCHEMA_HASH, fnv1a(SCHEMA.as_bytes()));
    for (f, want) in host_canonical().iter().zip(GOLDEN_HOST) {
        assert_eq!(hex(&encoded(f)), want, "wire bytes of {:?} changed: SCHEMA in msg.rs must change too", f.msg);
    }
    for (f, want) in device_canonical().iter().zip(GOLDEN_DEVICE) {
        assert_eq!(hex(&encoded(f)), want, "wire bytes of {:?} changed: SCHEMA in msg.rs must change too", f.msg);
    }
}

/// The format, built by hand without postcard's flavours: a bitwise
/// CRC-32C and a plain COBS encoder, against `encode`.
#[test]
fn format_matches_an_independent_encoder() {
    fn crc32c(data: &[u8]) -> u32 {
        let mut crc = !0u32;
        for &b in data {
            crc ^= u32::from(b);
            for _ in 0..8 {
                crc = if crc & 1 == 1 { (crc >> 1) ^ 0x82F6_3B78 } else { crc >> 1 };
            }
        }
        !crc
    }
    fn cobs(data: &[u8]) -> Vec<u8> {
        let mut out = vec![0u8];
        let mut code_at = 0;
        for &b in data {
            if b == 0 || out.len() - code_at == 255 {
                out[code_at] = (out.len() - code_at) as u8;
                code_at = out.len();
                out.push(0);
                if b == 0 {
                    continue;
                }
            }
            out.push(b);
        }
        out[code_at] = (out.len() - code_at) as u8;
        out.push(0);
        out
    }
    assert_eq!(crc32c(b"123456789"), 0xE306_9283);
    fn check<T: Serialize>(f: &Frame<T>) {
        let mut buf = [0u8; 256];
        let mut raw = postcard::to_slice(f, &mut buf).unwrap().to_vec();
        raw.extend_from_slice(&crc32c(&raw).to_le_bytes());
        assert_eq!(hex(&encoded(f)), hex(&cobs(&raw)));
    }
    host_all().iter().for_each(check);
    device_all().iter().for_each(check);
}

#[test]
fn max_frame_holds_the_largest_instance_of_every_message() {
    let host: Vec<usize> = host_max().iter().map(|f| encoded(f).len()).collect();
    let device: Vec<usize> = device_max().iter().map(|f| encoded(f).len()).collect();
    assert!(host.iter().all(|&n| n <= MAX_HOST_FRAME), "{host:?} > {MAX_HOST_FRAME}");
    assert!(device.iter().all(|&n| n <= MAX_DEVICE_FRAME), "{device:?} > {MAX_DEVICE_FRAME}");
    // The bounds are exact: the largest SetTargets and Telemetry reach them.
    assert_eq!(host.iter().max(), Some(&MAX_HOST_FRAME));
    assert_eq!(device.iter().max(), Some(&MAX_DEVICE_FRAME));
    assert_eq!(MAX_FRAME, MAX_HOST_FRAME.max(MAX_DEVICE_FRAME));
    assert_eq!((MAX_HOST_FRAME, MAX_DEVICE_FRAME, MAX_FRAME), (59, 140, 140));
    // And the message bounds are the postcard sizes of those messages.
    let mut buf = [0u8; 256];
    let set_targets = host_max().into_iter().find(|f| matches!(f.msg, HostMsg::SetTargets(_))).unwrap();
    assert_eq!(postcard::to_slice(&set_targets.msg, &mut buf).unwrap().len(), MAX_HOST_MSG);
    let telemetry = device_max().into_iter().find(|f| matches!(f.msg, DeviceMsg::Telemetry(_))).unwrap();
    assert_eq!(postcard::to_slice(&telemetry.msg, &mut buf).unwrap().len(), MAX_DEVICE_MSG);
}

#[test]
fn small_buffers_are_refused_not_overrun() {
    let f = device_max().into_iter().find(|f| matches!(f.msg, DeviceMsg::Telemetry(_))).unwrap();
    let mut buf = [0u8; MAX_FRAME];
    for len in 0..MAX_DEVICE_FRAME {
        assert_eq!(encode(&f, &mut buf[..len]), Err(FrameError::BufferTooSmall), "buffer of {len}");
    }
    assert_eq!(encode(&f, &mut buf).map(|b| b.len()), Ok(MAX_DEVICE_FRAME));
}

#[test]
fn encoder_errors_other_than_space_are_encode() {
    /// A value whose serialisation fails (as a user type might).
    struct Refuses;
    impl Serialize for Refuses {
        fn serialize<S: serde::Serializer>(&self, _: S) -> Result<S::Ok, S::Error> {
            Err(serde::ser::Error::custom("no"))
        }
    }
    let mut buf = [0u8; 64];
    assert_eq!(encode(&Frame { seq: 1, msg: Refuses }, &mut buf), Err(FrameError::Encode));
}

/// Every frame of both directions, each bit flipped in turn (delimiter
/// included), is rejected: CRC-32C detects every single-bit error, and a
/// flip that makes or removes a delimiter leaves pieces that fail too. The
/// decoder then takes the next good frame.
#[test]
fn every_single_bit_flip_is_rejected() {
    fn check<T, const N: usize>(frames: &[Frame<T>])
    where
        T: Serialize + DeserializeOwned + PartialEq + Clone + std::fmt::Debug,
    {
        for f in frames {
            let good = encoded(f);
            for i in 0..good.len() {
                for bit in 0..8 {
                    let mut bad = good.clone();
                    bad[i] ^= 1 << bit;
                    let mut d = FrameDecoder::<N>::new();
                    let mut results: Vec<_> = d.push::<T>(&bad).collect();
                    results.extend(d.feed::<T>(DELIMITER));
                    assert!(
                        results.iter().all(Result::is_err),
                        "{f:?}: flip of bit {bit} of byte {i} accepted: {results:?}"
                    );
                    assert!(!results.is_empty(), "{f:?}: flip of bit {bit} of byte {i} not reported");
                    assert_eq!(d.push::<T>(&good).collect::<Vec<_>>(), [Ok(f.clone())]);
                }
            }
        }
    }
    check::<HostMsg, MAX_HOST_FRAME>(&host_all());
    check::<DeviceMsg, MAX_DEVICE_FRAME>(&device_all());
}

#[test]
fn truncated_frames_are_rejected() {
    for f in device_canonical() {
        let good = encoded(&f);
        for cut in 1..good.len() - 1 {
            let mut bytes = good[..cut].to_vec();
            bytes.push(DELIMITER);
            let results = decode_all::<DeviceMsg, MAX_DEVICE_FRAME>(&bytes);
            assert_eq!(results.len(), 1);
            assert!(matches!(results[0], Err(FrameError::Crc | FrameError::Cobs)), "cut at {cut}: {results:?}");
        }
    }
}

#[test]
fn corrupted_payload_is_crc_wrong_message_type_is_decode() {
    // A flipped byte inside the message (a data byte of the first tendon
    // target, not a COBS code byte): Crc.
    let mut bytes = encoded(&host_canonical()[2]);
    assert_eq!(bytes[7], 0x05, "a COBS code byte: four data bytes follow");
    bytes[9] ^= 0x10;
    assert_eq!(decode_all::<HostMsg, MAX_FRAME>(&bytes), [Err(FrameError::Crc)]);
    // A good frame of the other direction: its CRC is right, the message
    // is not a HostMsg.
    for f in device_canonical() {
        let results = decode_all::<HostMsg, MAX_FRAME>(&encoded(&f));
        assert_eq!(results, [Err(FrameError::Decode { seq: Some(f.seq) })], "{:?}", f.msg);
    }
    // A well-formed frame with a variant HostMsg does not have.
    let mut buf = [0u8; 64];
    let mut raw = postcard::to_slice(&(9u32, 100u8), &mut buf).unwrap().to_vec();
    raw.extend_from_slice(&crc::Crc::<u32>::new(&crc::CRC_32_ISCSI).checksum(&raw).to_le_bytes());
    let mut wire = cobs_encode(&raw);
    assert_eq!(decode::<HostMsg>(&mut wire), Err(FrameError::Decode { seq: Some(9) }));
    // Trailing bytes after a message, under a correct CRC: Decode.
    let mut raw = postcard::to_slice(&Frame { seq: 9, msg: HostMsg::Stop }, &mut buf).unwrap().to_vec();
    raw.push(0x55);
    raw.extend_from_slice(&crc::Crc::<u32>::new(&crc::CRC_32_ISCSI).checksum(&raw).to_le_bytes());
    assert_eq!(decode::<HostMsg>(&mut cobs_encode(&raw)), Err(FrameError::Decode { seq: Some(9) }));
    // Too short to hold a CRC: Crc. Not COBS: Cobs.
    assert_eq!(decode_all::<HostMsg, MAX_FRAME>(&[0x02, 0x05, 0x00]), [Err(FrameError::Crc)]);
    assert_eq!(decode_all::<HostMsg, MAX_FRAME>(&[0x09, 0x05, 0x00]), [Err(FrameError::Cobs)]);
    assert_eq!(decode::<HostMsg>(&mut []), Err(FrameError::Cobs));
    assert_eq!(decode::<HostMsg>(&mut [0x00]), Err(FrameError::Cobs));
    assert_eq!(decode::<HostMsg>(&mut [0x01, 0x00, 0x01]), Err(FrameError::Cobs));
}

fn cobs_encode(raw: &[u8]) -> Vec<u8> {
    let mut out = vec![0u8; raw.len() + raw.len() / 254 + 2];
    let n = cobs::encode(raw, &mut out);
    out.truncate(n);
    out.push(DELIMITER);
    out
}

#[test]
fn garbage_then_delimiter_then_frame_resynchronises() {
    let frame = host_canonical()[2].clone();
    let good = encoded(&frame);
    let garbage: [&[u8]; 6] = [
        b"",
        b"\x01",
        b"\xff\xff\xff",
        b"hello, robot",
        &[0x05; 300], // longer than the decoder: one Overflow
        &good[3..],   // the tail of a frame (a reader that started late)
    ];
    for g in garbage {
        let mut bytes = g.to_vec();
        bytes.push(DELIMITER);
        bytes.extend_from_slice(&good);
        let results = decode_all::<HostMsg, MAX_HOST_FRAME>(&bytes);
        assert_eq!(results.last(), Some(&Ok(frame.clone())), "after {g:?}");
        assert!(results[..results.len() - 1].iter().all(Result::is_err), "after {g:?}: {results:?}");
        assert!(results.len() <= 2, "one error at most for one run of garbage: {results:?}");
    }
    // Garbage that runs straight into a frame (no delimiter between) costs
    // that frame, never the next one.
    let mut bytes = b"\x13\x37".to_vec();
    bytes.extend_from_slice(&good);
    bytes.extend_from_slice(&good);
    let results = decode_all::<HostMsg, MAX_HOST_FRAME>(&bytes);
    assert_eq!(results.len(), 2);
    assert!(results[0].is_err());
    assert_eq!(results[1], Ok(frame));
}

#[test]
fn empty_frames_are_skipped() {
    let f = host_canonical()[4].clone();
    let mut bytes = vec![0, 0, 0];
    bytes.extend(encoded(&f));
    bytes.extend([0, 0]);
    bytes.extend(encoded(&f));
    assert_eq!(decode_all::<HostMsg, MAX_HOST_FRAME>(&bytes), [Ok(f.clone()), Ok(f)]);
}

#[test]
fn frames_split_at_any_chunk_boundaries() {
    let frames = host_all();
    let stream: Vec<u8> = frames.iter().flat_map(encoded).collect();
    let expected: Vec<_> = frames.iter().cloned().map(Ok).collect();
    for size in 1..=stream.len() {
        let mut d = FrameDecoder::<MAX_HOST_FRAME>::new();
        let got: Vec<_> = stream.chunks(size).flat_map(|c| d.push::<HostMsg>(c).collect::<Vec<_>>()).collect();
        assert_eq!(got, expected, "chunks of {size}");
    }
    // Irregular chunks, from a fixed-seed generator.
    let mut state = 0x9E37_79B9_7F4A_7C15u64;
    for _ in 0..200 {
        let mut d = FrameDecoder::<MAX_HOST_FRAME>::new();
        let mut got = Vec::new();
        let mut rest = &stream[..];
        while !rest.is_empty() {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            let (chunk, tail) = rest.split_at((state % 40) as usize % rest.len() + 1);
            got.extend(d.push::<HostMsg>(chunk));
            rest = tail;
        }
        assert_eq!(got, expected);
    }
    // Byte by byte through `feed`, mixed with `push`.
    let mut d = FrameDecoder::<MAX_HOST_FRAME>::new();
    let (a, b) = stream.split_at(stream.len() / 2);
    let mut got: Vec<_> = a.iter().filter_map(|&x| d.feed::<HostMsg>(x)).collect();
    got.extend(d.push::<HostMsg>(b));
    assert_eq!(got, expected);
}

#[test]
fn push_feeds_only_what_the_iterator_reached() {
    let f = host_canonical()[4].clone();
    let mut stream = encoded(&f);
    stream.extend(encoded(&f));
    let mut d = FrameDecoder::<MAX_HOST_FRAME>::new();
    let rest = {
        let mut it = d.push::<HostMsg>(&stream);
        assert_eq!(it.next(), Some(Ok(f.clone())));
        it.remainder()
    };
    assert_eq!(rest, &stream[stream.len() / 2..]);
    assert_eq!(d.buffered(), 0);
    assert_eq!(d.push::<HostMsg>(rest).collect::<Vec<_>>(), [Ok(f)]);
}

#[test]
fn over_long_frames_are_reported_once_and_discarded() {
    let telemetry = encoded(&device_canonical()[1]);
    let ack = device_canonical()[2].clone();
    // A decoder too small for telemetry: one Overflow, then the next frame.
    let mut bytes = telemetry.clone();
    bytes.extend(encoded(&ack));
    let results = decode_all::<DeviceMsg, 32>(&bytes);
    assert_eq!(results, [Err(FrameError::Overflow), Ok(ack.clone())]);
    // A long run of non-zero bytes: still once.
    let mut bytes = vec![0x42u8; 10 * MAX_FRAME];
    bytes.push(DELIMITER);
    bytes.extend(encoded(&ack));
    let mut d = FrameDecoder::<MAX_DEVICE_FRAME>::new();
    let results: Vec<_> = d.push::<DeviceMsg>(&bytes[..MAX_DEVICE_FRAME]).collect();
    assert!(results.is_empty());
    assert_eq!(d.buffered(), MAX_DEVICE_FRAME);
    let results: Vec<_> = d.push::<DeviceMsg>(&bytes[MAX_DEVICE_FRAME..]).collect();
    assert_eq!(results, [Err(FrameError::Overflow), Ok(ack)]);
}

#[test]
fn decoder_capacity_boundary() {
    // Telemetry with five reels is 70 bytes before its delimiter.
    let f = device_canonical()[1].clone();
    let bytes = encoded(&f);
    assert_eq!(bytes.len() - 1, 70);
    assert_eq!(decode_all::<DeviceMsg, 70>(&bytes), [Ok(f)]);
    assert_eq!(decode_all::<DeviceMsg, 69>(&bytes), [Err(FrameError::Overflow)]);
}

#[test]
fn reset_drops_the_partial_frame() {
    let f = host_canonical()[0].clone();
    let good = encoded(&f);
    let mut d = FrameDecoder::<MAX_HOST_FRAME>::new();
    assert!(d.push::<HostMsg>(&good[..5]).next().is_none());
    assert_eq!(d.buffered(), 5);
    d.reset();
    assert_eq!(d.buffered(), 0);
    assert_eq!(d.push::<HostMsg>(&good).collect::<Vec<_>>(), [Ok(f)]);
    let mut d = FrameDecoder::<4>::new();
    assert_eq!(d.push::<HostMsg>(&[1; 5]).collect::<Vec<_>>(), [Err(FrameError::Overflow)]);
    assert!(d.is_discarding());
    d.reset();
    assert!(!d.is_discarding());
}

#[test]
fn errors_display_one_line() {
    use FrameError::*;
    let all = [Crc, Cobs, Decode { seq: None }, Overflow, BufferTooSmall, Encode];
    let texts: Vec<String> = all.iter().map(ToString::to_string).collect();
    for t in &texts {
        assert!(!t.is_empty() && !t.contains('\n'), "{t:?}");
    }
    let unique: std::collections::BTreeSet<_> = texts.iter().collect();
    assert_eq!(unique.len(), all.len());
    let _: &dyn std::error::Error = &Crc;
}

// ---------------------------------------------------------------------------
// Property tests.

fn any_f32() -> impl Strategy<Value = f32> {
    // Every bit pattern, NaNs included: frames are compared as bytes.
    any::<u32>().prop_map(f32::from_bits)
}

fn any_limits() -> impl Strategy<Value = Limits> {
    (any::<(u8, u8)>(), proptest::array::uniform10(any_f32())).prop_map(|((tendons, locking_bodies), v)| Limits {
        tendons,
        locking_bodies,
        min_side_ratio: v[0],
        tendon_min_m: v[1],
        main_reel_max_m: v[2],
        locking_reel_max_m: v[3],
        tendon_rate_max_m_s: v[4],
        main_rate_max_m_s: v[5],
        locking_rate_max_m_s: v[6],
        main_pressure_max_pa: v[7],
        locking_pressure_max_pa: v[8],
        growth_threshold_pa: v[9],
    })
}

fn any_actuator() -> impl Strategy<Value = Actuator> {
    prop_oneof![
        any::<u8>().prop_map(Actuator::Tendon),
        Just(Actuator::Main),
        any::<u8>().prop_map(Actuator::Locking),
        Just(Actuator::MainPressure),
        Just(Actuator::LockingPressure),
    ]
}

fn any_host() -> impl Strategy<Value = Frame<HostMsg>> {
    let msg = prop_oneof![
        any::<(u16, u32, u32)>().prop_map(|(version, schema, session)| HostMsg::Hello { version, schema, session }),
        any_limits().prop_map(HostMsg::Configure),
        (
            proptest::collection::vec(any_f32(), 0..=MAX_TENDONS),
            any_f32(),
            proptest::collection::vec(any_f32(), 0..=MAX_LOCKING),
            any_f32(),
            any_f32(),
            any::<bool>()
        )
            .prop_map(|(t, main_reel_m, l, main_pressure_pa, locking_pressure_pa, grow)| HostMsg::SetTargets(
                Targets {
                    tendons_m: vec(&t),
                    main_reel_m,
                    locking_reels_m: vec(&l),
                    main_pressure_pa,
                    locking_pressure_pa,
                    grow
                }
            )),
        (any_actuator(), any_f32()).prop_map(|(actuator, delta)| HostMsg::Jog(Jog { actuator, delta })),
        Just(HostMsg::Stop),
        Just(HostMsg::EStop),
        Just(HostMsg::ClearFault),
        Just(HostMsg::Heartbeat),
        Just(HostMsg::Goodbye),
        (any::<u8>(), any::<bool>(), any::<bool>(), any_f32()).prop_map(|(reel, seek, neg, position_m)| {
            let toward = if neg { Toward::Negative } else { Toward::Positive };
            let mode = if seek { HomeMode::Seek { toward, position_m } } else { HomeMode::Here { position_m } };
            HostMsg::Home(Home { reel, mode })
        }),
        any::<u16>().prop_map(|id| HostMsg::GetParam { id }),
        (any::<u16>(), any_f32()).prop_map(|(id, value)| HostMsg::SetParam { id, value }),
        Just(HostMsg::SaveParams),
    ];
    (any::<u32>(), msg).prop_map(|(seq, msg)| Frame { seq, msg })
}

fn any_device() -> impl Strategy<Value = Frame<DeviceMsg>> {
    let state = proptest::sample::select(STATES.to_vec());
    let reason = proptest::sample::select(REASONS.to_vec());
    let reel = (any_f32(), any_f32()).prop_map(|(position_m, rate_m_s)| Reel { position_m, rate_m_s });
    let msg = prop_oneof![
        (any::<(u16, u32)>(), proptest::collection::vec(any::<u8>(), 0..=24), any_limits()).prop_map(
            |((version, schema), firmware, limits)| DeviceMsg::HelloAck(HelloAck {
                version,
                schema,
                firmware: vec(&firmware),
                limits
            })
        ),
        (
            any::<u64>(),
            proptest::collection::vec(reel, 0..=MAX_REELS),
            any_f32(),
            any_f32(),
            state,
            any::<(u16, u32, u16)>(),
            any::<(u32, u32, u32, u32, u32)>()
        )
            .prop_map(
                |(time_us, reels, main_pressure_pa, locking_pressure_pa, state, (faults, last_applied, homed), st)| {
                    DeviceMsg::Telemetry(Telemetry {
                        time_us,
                        reels: vec(&reels),
                        main_pressure_pa,
                        locking_pressure_pa,
                        state,
                        faults,
                        last_applied,
                        homed,
                        stats: Stats {
                            step_max_us: st.0,
                            step_mean_us: st.1,
                            late_steps: st.2,
                            bad_frames: st.3,
                            dropped_frames: st.4,
                        },
                    })
                }
            ),
        any::<u32>().prop_map(|seq| DeviceMsg::Ack { seq }),
        (any::<u32>(), reason).prop_map(|(seq, reason)| DeviceMsg::Nack { seq, reason }),
        any::<u16>().prop_map(|flags| DeviceMsg::Fault { flags }),
        (any::<u16>(), any_f32()).prop_map(|(id, value)| DeviceMsg::Param { id, value }),
    ];
    (any::<u32>(), msg).prop_map(|(seq, msg)| Frame { seq, msg })
}

/// Garbage biased toward what a serial line produces: zeros, 0xFF, COBS
/// code bytes and pieces of real frames.
fn garbage() -> impl Strategy<Value = Vec<u8>> {
    let byte = prop_oneof![4 => any::<u8>(), 1 => Just(0u8), 1 => Just(0xFFu8), 1 => 1u8..8];
    prop_oneof![
        3 => proptest::collection::vec(byte, 0..400),
        1 => (any_host(), any::<prop::sample::Index>()).prop_map(|(f, i)| {
            let b = encoded(&f);
            b[..i.index(b.len())].to_vec()
        }),
    ]
}

/// The last result of decoding `frame` after `prefix` and a delimiter.
fn last_after<T: DeserializeOwned, const N: usize>(
    prefix: &[u8],
    frame: &[u8],
) -> Option<Result<Frame<T>, FrameError>> {
    let mut d = FrameDecoder::<N>::new();
    d.push::<T>(prefix).for_each(drop);
    let _ = d.feed::<T>(DELIMITER);
    d.push::<T>(frame).last()
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 512, ..ProptestConfig::default() })]

    /// Any byte stream: no panic, and the decoder's whole contract holds
    /// (the checker the fuzz target runs).
    #[test]
    fn any_stream_never_panics(bytes in proptest::collection::vec(any::<u8>(), 0..1024)) {
        vine_protocol::fuzzing::frame_decoder(&bytes);
    }

    /// The same on line-like garbage.
    #[test]
    fn line_garbage_never_panics(bytes in garbage()) {
        vine_protocol::fuzzing::frame_decoder(&bytes);
    }

    /// Any host frame after any garbage and a delimiter is recovered, whole.
    #[test]
    fn host_frame_after_garbage_is_recovered(g in garbage(), f in any_host()) {
        let bytes = encoded(&f);
        let got = last_after::<HostMsg, MAX_HOST_FRAME>(&g, &bytes);
        let got = got.expect("a result").expect("the frame");
        prop_assert_eq!(hex(&encoded(&got)), hex(&bytes));
    }

    /// Any device frame after any garbage and a delimiter is recovered, whole.
    #[test]
    fn device_frame_after_garbage_is_recovered(g in garbage(), f in any_device()) {
        let bytes = encoded(&f);
        let got = last_after::<DeviceMsg, MAX_DEVICE_FRAME>(&g, &bytes);
        let got = got.expect("a result").expect("the frame");
        prop_assert_eq!(hex(&encoded(&got)), hex(&bytes));
    }

    /// Every frame fits its bound and round trips (as bytes: NaN-safe).
    #[test]
    fn any_frame_fits_and_round_trips(h in any_host(), d in any_device()) {
        let hb = encoded(&h);
        let db = encoded(&d);
        prop_assert!(hb.len() <= MAX_HOST_FRAME);
        prop_assert!(db.len() <= MAX_DEVICE_FRAME);
        let h2 = decode::<HostMsg>(&mut hb.clone()).expect("host frame");
        let d2 = decode::<DeviceMsg>(&mut db.clone()).expect("device frame");
        prop_assert_eq!(hex(&encoded(&h2)), hex(&hb));
        prop_assert_eq!(hex(&encoded(&d2)), hex(&db));
    }

    /// A stream of frames in arbitrary chunks gives the frames in order.
    #[test]
    fn chunked_streams_give_every_frame(frames in proptest::collection::vec(any_host(), 0..8), cuts in proptest::collection::vec(any::<prop::sample::Index>(), 0..12)) {
        let stream: Vec<u8> = frames.iter().flat_map(encoded).collect();
        let mut at: Vec<usize> = cuts.iter().map(|i| i.index(stream.len() + 1)).collect();
        at.push(0);
        at.push(stream.len());
        at.sort_unstable();
        let mut d = FrameDecoder::<MAX_HOST_FRAME>::new();
        let mut got = Vec::new();
        for w in at.windows(2) {
            for r in d.push::<HostMsg>(&stream[w[0]..w[1]]) {
                got.push(hex(&encoded(&r.expect("a frame"))));
            }
        }
        let want: Vec<String> = frames.iter().map(|f| hex(&encoded(f))).collect();
        prop_assert_eq!(got, want);
    }
}
