//! The host link: USB CDC-ACM (a virtual serial port) carrying the
//! protocol's framed bytes, decoupled from the control loop by two byte
//! pipes.
//!
//! ```text
//!   host --USB OUT--> rx task --FROM_HOST--> control loop (FrameDecoder, Firmware::handle)
//!   host <--USB IN--- tx task <--TO_HOST---- control loop (encode every outbox frame)
//! ```
//!
//! The control loop never waits on USB: it takes what [`FROM_HOST`] holds
//! and queues whole frames on [`TO_HOST`] only when they fit (a frame that
//! does not fit is dropped whole and counted, so the line never carries a
//! torn frame because of the board). The tasks do the waiting. The baud
//! rate a host sets is ignored (USB full speed either way).
//!
//! When the host raises DTR (opens the port) the bytes queued before are
//! stale: they are dropped and a lone delimiter (`0x00`) is sent first, as
//! the protocol asks of a device whose line the host cannot know, so the
//! host's decoder starts on a frame boundary.

use embassy_futures::select::{Either, select};
use embassy_rp::peripherals::USB;
use embassy_rp::usb::Driver;
use embassy_sync::blocking_mutex::raw::CriticalSectionRawMutex;
use embassy_sync::pipe::Pipe;
use embassy_usb::UsbDevice;
use embassy_usb::class::cdc_acm::{ControlChanged, Receiver, Sender};
use vine_protocol::DELIMITER;

/// The USB driver type.
pub type UsbDriver = Driver<'static, USB>;

/// Full-speed bulk packet size (bytes).
pub const PACKET: usize = 64;

/// Bytes from the host, waiting for the control loop (several of the
/// longest host frames).
pub static FROM_HOST: Pipe<CriticalSectionRawMutex, 1024> = Pipe::new();

/// Encoded device frames, waiting for the host: 2 KiB, about 30 telemetry
/// frames (300 ms at 100 Hz) of slack for a host that reads late.
pub static TO_HOST: Pipe<CriticalSectionRawMutex, 2048> = Pipe::new();

/// Queue `bytes` (one encoded frame) on [`TO_HOST`] whole, or not at all:
/// false when there is no room for all of it. The pipe's `try_write`
/// takes only what fits before the end of its ring, so a frame that
/// straddles the end goes in two writes (one write alone dropped the
/// frame's tail, its delimiter included, about every 2 KiB of output). The
/// control loop is the pipe's only writer and the USB task only takes
/// bytes out, so the room checked first is there for every write.
pub fn queue_whole(bytes: &[u8]) -> bool {
    if TO_HOST.free_capacity() < bytes.len() {
        return false;
    }
    let mut rest = bytes;
    while let Some(n) = (!rest.is_empty()).then(|| TO_HOST.try_write(rest)) {
        match n {
            Ok(n) => rest = &rest[n..],
            // Not reached (the room was checked); the host's decoder would
            // drop the torn frame at the next delimiter.
            Err(_) => return false,
        }
    }
    true
}

/// Runs the USB device (enumeration, control requests) forever.
#[embassy_executor::task]
pub async fn usb_device(mut usb: UsbDevice<'static, UsbDriver>) -> ! {
    usb.run().await
}

/// Moves every packet from the host into [`FROM_HOST`], waiting (and so
/// holding the host off with NAKs) while the pipe is full.
#[embassy_executor::task]
pub async fn usb_rx(mut rx: Receiver<'static, UsbDriver>) -> ! {
    let mut buf = [0u8; PACKET];
    loop {
        rx.wait_connection().await;
        // Until the bus is reset or unplugged.
        while let Ok(n) = rx.read_packet(&mut buf).await {
            FROM_HOST.write_all(&buf[..n]).await;
        }
    }
}

/// Moves [`TO_HOST`] to the host a packet at a time; starts afresh (stale
/// bytes dropped, a lone delimiter sent) on connection and whenever the
/// host raises DTR. A write waits while the host is not reading (port
/// closed); a DTR change ends that wait.
#[embassy_executor::task]
pub async fn usb_tx(mut tx: Sender<'static, UsbDriver>, control: ControlChanged<'static>) -> ! {
    let mut buf = [0u8; PACKET];
    loop {
        tx.wait_connection().await;
        let mut dtr = tx.dtr();
        let mut fresh = true;
        loop {
            let work = async {
                if fresh {
                    TO_HOST.clear();
                    tx.write_packet(&[DELIMITER]).await?;
                }
                let n = TO_HOST.read(&mut buf).await;
                tx.write_packet(&buf[..n]).await?;
                // A full packet leaves the host's read open: end it with a
                // zero-length packet when nothing follows.
                if n == PACKET && TO_HOST.is_empty() {
                    tx.write_packet(&[]).await?;
                }
                Ok::<(), embassy_usb::driver::EndpointError>(())
            };
            match select(work, control.control_changed()).await {
                Either::First(Ok(())) => fresh = false,
                // Disabled: the bus was reset or unplugged.
                Either::First(Err(_)) => break,
                Either::Second(()) => {
                    // A packet cut short here costs the frames in it and
                    // the next (the host's decoder starts afresh at the
                    // next delimiter); a rising DTR starts afresh anyway.
                    let now = control.dtr();
                    fresh |= now && !dtr;
                    dtr = now;
                }
            }
        }
    }
}
