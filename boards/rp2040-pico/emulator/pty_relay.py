#!/usr/bin/env python3
"""The pseudo-terminal of the emulated board, for bridge.mjs (Node has no
pseudo-terminal of its own).

Makes a pseudo-terminal pair in raw mode and relays bytes: what arrives on
stdin goes to the host; stdout carries records, each a type byte, a 16-bit
big-endian length and that many bytes, in the order they happened:

- `P` and the terminal's path, first;
- `O` (no bytes) when a host opens the terminal, `C` when the last one
  closes it (the master reports a hang-up while no one has the terminal
  open), which the bridge turns into the USB port's DTR, as a USB host
  sets it on open, before anything the host writes;
- `D` and bytes the host wrote.

While no host has the terminal open, bytes from stdin are dropped (a closed
port); bytes a host does not read are dropped once the terminal's buffer
is full, as a serial line drops them. Ends when stdin ends.

Standard library only.
"""

import errno
import os
import select
import sys
import tty

# How often to look for a host while none has the terminal open (s).
IDLE_POLL_S = 0.002


def record(out, kind, data=b""):
    """One record on `out` (a blocking pipe): type, length, bytes."""
    frame = kind + len(data).to_bytes(2, "big") + data
    while frame:
        frame = frame[os.write(out, frame) :]


def main():
    stdin, stdout = sys.stdin.fileno(), sys.stdout.fileno()
    master, slave = os.openpty()
    tty.setraw(slave)
    path = os.ttyname(slave)
    # Closed here, so that the master reports a hang-up until a host opens it.
    os.close(slave)
    os.set_blocking(master, False)
    record(stdout, b"P", os.fsencode(path))
    master_poll = select.poll()
    master_poll.register(master, select.POLLIN)
    both = select.poll()
    both.register(master, select.POLLIN)
    both.register(stdin, select.POLLIN)
    host_open = False
    while True:
        hung_up = any(ev & select.POLLHUP for _, ev in master_poll.poll(0))
        if hung_up == host_open:
            host_open = not hung_up
            record(stdout, b"O" if host_open else b"C")
        if host_open:
            ready = dict(both.poll())
        else:
            # With no host the master reports the hang-up at once, every
            # time: look again after a while, taking stdin meanwhile.
            r, _, _ = select.select([stdin], [], [], IDLE_POLL_S)
            ready = {stdin: select.POLLIN} if r else {}
        if host_open and ready.get(master, 0) & select.POLLIN:
            try:
                data = os.read(master, 4096)
            except OSError as e:
                if e.errno not in (errno.EIO, errno.EAGAIN):
                    raise
                data = b""
            if data:
                record(stdout, b"D", data)
        if ready.get(stdin):
            data = os.read(stdin, 65536)
            if not data:
                return
            if host_open:
                try:
                    os.write(master, data)
                except OSError as e:
                    if e.errno not in (errno.EIO, errno.EAGAIN):
                        raise

if __name__ == "__main__":
    try:
        main()
    except (BrokenPipeError, KeyboardInterrupt):
        pass
