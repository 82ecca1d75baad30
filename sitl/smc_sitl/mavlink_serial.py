"""A MAVLink link on a serial device or a pseudo-terminal (``smc-sitl --serial DEVICE[,BAUD]``),
with the serial line's bandwidth modelled in simulated time.

The wire carries ``BAUD / 10`` bytes per second each way (8N1,
:func:`smc_offboard.wire.link_budget.link_bytes_per_s`), whatever the device does (a
pseudo-terminal ignores its baud rate). What a real link does when more is offered than it
carries, and what is modelled here:

* out (autopilot -> client): the autopilot's UART transmit buffer (:data:`TX_BUFFER_BYTES`)
  drains at the baud rate; PX4's mavlink module checks the free space before each message and
  drops a message that does not fit whole (its ``tx_buffer_overruns``; the sequence number
  was taken, so the receiver sees the gap). Here too: :attr:`SerialLink.tx_dropped`. In real
  time the bytes are written to the device as they leave the modelled wire (a frame takes its
  length / bytes-per-second to cross it); in lockstep at once (simulated time stands still
  between setpoints, so nothing could leave), the drops still counted against the wire (and,
  before the first setpoint, while simulated time has not started, none).
* in (client -> autopilot): the client's kernel queues what it writes and paces it at the baud
  rate; once its buffer is full its writes block (a serial write does not drop). In real time
  this side reads at most what the wire has carried since the bytes were first seen (the rest
  waits in the pseudo-terminal, and the client's writes block when that is full; an idle line
  saves nothing up); in lockstep everything is read at once (the setpoints step the clock: a
  read withheld would stop it).

The link's default streams (the ``api`` profile, PX4's "onboard" mode) are scaled down at once,
as PX4's rate multiplier does for its data rate, to :data:`DEFAULT_STREAMS_SHARE` of the wire;
streams a client asks for with SET_MESSAGE_INTERVAL go at the rate asked, and what does not fit
is dropped as above.
"""

from __future__ import annotations

import math
import os
import select
import termios
import time
import tty
from collections.abc import Callable

from smc_offboard.wire import link_budget as lb
from smc_sitl.mavlink_dialect import Message
from smc_sitl.mavlink_endpoint import read_frames
from smc_sitl.mavlink_link import Link
from smc_sitl.service import MavlinkService
from smc_sitl.streams import StreamSchedule

#: The autopilot's UART transmit buffer (bytes).
TX_BUFFER_BYTES = 2048
#: The share of the wire the link's default streams are scaled down to.
DEFAULT_STREAMS_SHARE = 0.1
DEFAULT_BAUD = 57600


def parse_serial(text: str) -> tuple[str, int]:
    """``DEVICE[,BAUD]`` -> (DEVICE, BAUD); ``pty`` as DEVICE: a new pseudo-terminal pair.
    Raises ValueError on a baud rate that is not a positive integer."""
    device, sep, baud = text.rpartition(",")
    if not sep:
        return text, DEFAULT_BAUD
    if not device or not baud.isdigit() or int(baud) <= 0:
        raise ValueError(f"expected DEVICE[,BAUD] with a positive integer baud, got {text!r}")
    return device, int(baud)


class ByteWire:
    """Bytes in flight on one direction of the line: :attr:`backlog` grows with what is put
    on it and drains at ``bytes_per_s`` of the clock ``now_s`` (seconds); while ``free()``
    the line carries anything at once."""

    def __init__(self, bytes_per_s: float, capacity: int, now_s: Callable[[], float],
                 free: Callable[[], bool] = lambda: False) -> None:
        self.bytes_per_s = bytes_per_s
        self.capacity = capacity
        self.now_s = now_s
        self.free = free
        self.backlog = 0.0
        self._t = now_s()

    def advance(self) -> None:
        """Drain what the line carried since the last call."""
        t = self.now_s()
        if self.free():
            self.backlog = 0.0
        elif t > self._t:
            self.backlog = max(0.0, self.backlog - (t - self._t) * self.bytes_per_s)
        self._t = t

    def room(self) -> int:
        """Bytes that fit in the buffer now."""
        return self.capacity - math.ceil(self.backlog - 1e-9)

    def put(self, n: int) -> None:
        self.backlog += n


class ReadGate:
    """How much of what a client wrote has crossed the line: a burst crosses at
    ``bytes_per_s`` from the time it is first seen; nothing accumulates while the line idles
    (while ``free()``, anything at once)."""

    def __init__(self, bytes_per_s: float, now_s: Callable[[], float],
                 free: Callable[[], bool] = lambda: False) -> None:
        self.bytes_per_s = bytes_per_s
        self.now_s = now_s
        self.free = free
        self.idle = True
        self._t0 = 0.0
        self._read = 0

    def allowance(self) -> int:
        """Bytes that may be read now."""
        if self.free():
            return 1 << 16
        t = self.now_s()
        if self.idle:
            self._t0, self._read, self.idle = t, 0, False
        return int((t - self._t0) * self.bytes_per_s) - self._read

    def took(self, n: int) -> None:
        """``n`` bytes were read."""
        self._read += n


def open_device(device: str) -> tuple[int, str, tuple[int, ...]]:
    """The file descriptor to serve, the device's path and descriptors to keep open: ``pty``
    makes a pair (its other end's path is where a client connects; that end is held open in
    raw mode, so bytes sent before a client comes are not echoed or translated); anything
    else is opened as a serial device in raw mode."""
    if device == "pty":
        master, slave = os.openpty()
        tty.setraw(slave)
        os.set_blocking(master, False)
        return master, os.ttyname(slave), (slave,)
    fd = os.open(device, os.O_RDWR | os.O_NOCTTY | os.O_NONBLOCK)
    try:
        tty.setraw(fd)
    except termios.error:
        pass  # not a terminal (a FIFO, a file): bytes go through as they are
    return fd, device, ()


class SerialLink(Link):
    """One MAVLink serial endpoint of the SITL (see the module's docstring)."""

    def __init__(self, name: str, device: str, baud: int, system_id: int, component_id: int,
                 now_s: Callable[[], float], paced: bool, signing_key: bytes | None = None,
                 link_id: int = 0, free: Callable[[], bool] = lambda: False) -> None:
        self.name = name
        self.fd, self.device, self._keep = open_device(device)
        self.baud = baud
        self.peer = (self.device, baud)
        self._endpoint_state(system_id, component_id, signing_key, link_id)
        self.paced = paced
        rate = lb.link_bytes_per_s(baud)
        self.tx = ByteWire(rate, TX_BUFFER_BYTES, now_s, free)
        self.rx = ReadGate(rate, now_s, free)
        #: Messages dropped whole because the transmit buffer had no room for them.
        self.tx_dropped = 0

    @property
    def port(self) -> int:
        return 0

    def fileno(self) -> int:
        return self.fd

    def close(self) -> None:
        for fd in (self.fd, *self._keep):
            try:
                os.close(fd)
            except OSError:
                pass

    def send(self, msg: Message) -> None:
        """Queue ``msg`` if the transmit buffer has room for all of it, else drop it."""
        buf = msg.pack(self.mav)
        self.mav.seq = (self.mav.seq + 1) % 256
        self.tx.advance()
        if len(buf) > self.tx.capacity - max(math.ceil(self.tx.backlog), len(self._out)):
            self.tx_dropped += 1
            return
        self.tx.put(len(buf))
        self._out += buf

    def flush(self) -> None:
        """Write what has crossed the wire (lockstep: all that is queued)."""
        if not self._out:
            return
        self.tx.advance()
        n = len(self._out) if not self.paced else len(self._out) - math.ceil(self.tx.backlog)
        if n <= 0:
            return
        try:
            written = os.write(self.fd, bytes(self._out[:n]))
        except (BlockingIOError, InterruptedError):
            return  # the device's buffer is full: the bytes wait (and fill the model's)
        except OSError:
            self.peer_gone = self.partner_set
            self._out = bytearray()
            return
        del self._out[:written]

    def poll(self, until: float | None = None) -> list[Message]:
        """Parse what has arrived (in real time no more than the wire carried)."""
        out: list[Message] = []
        for i in range(self.MAX_DATAGRAMS_PER_POLL):
            if until is not None and i and i % 8 == 0 and time.perf_counter() > until:
                break
            n = self.rx.allowance() if self.paced else 1 << 16
            if n <= 0:
                if not select.select([self.fd], [], [], 0.0)[0]:
                    self.rx.idle = True  # nothing is waiting: the line idles
                break
            try:
                data = os.read(self.fd, n)
            except (BlockingIOError, InterruptedError):
                self.rx.idle = True  # nothing is waiting: the line idles
                break
            except OSError:  # the device went away
                self.peer_gone = self.partner_set
                break
            self.rx.took(len(data))
            if not data:
                break
            if read_frames(self.mav, self.stats, data, out):
                self.partner_set, self.peer_gone = True, False
                self.last_rx_s = time.monotonic()
        return out


def scaled_defaults(defaults: dict[int, int], bytes_per_s: float) -> dict[int, int]:
    """Default stream intervals (us) stretched by one factor so that their frames take at
    most ``bytes_per_s`` (as PX4's rate multiplier does; unchanged if they fit)."""
    load = sum((lb.HEADER_BYTES + lb.payload_bytes(mid) + lb.CRC_BYTES) * 1e6 / iv
               for mid, iv in defaults.items() if iv > 0)
    stretch = max(1.0, load / bytes_per_s)
    return {mid: int(round(iv * stretch)) for mid, iv in defaults.items()}


def attach_serial(service: MavlinkService, spec: tuple[str, int], *, lockstep: bool,
                  signing_key: bytes | None = None, profile: str = "api") -> SerialLink:
    """A serial link added to ``service``'s links, with ``profile``'s default streams scaled
    to :data:`DEFAULT_STREAMS_SHARE` of its wire; its clock the vehicle's simulated time (in
    lockstep, which stands still until the first setpoint, the wire is free until then)."""
    clock = service.vehicle.clock
    cfg = service.vehicle.cfg.link
    link = SerialLink(f"serial{len(service.links)}", spec[0], spec[1], cfg.system_id,
                      cfg.component_id, lambda: clock.t_us * 1e-6, paced=not lockstep,
                      signing_key=signing_key, link_id=len(service.links),
                      free=(lambda: service.setpoints_received == 0) if lockstep
                      else (lambda: False))
    share = DEFAULT_STREAMS_SHARE * lb.link_bytes_per_s(spec[1])
    service.links.append(link)
    service.profiles.append(profile)
    service.streams.append(StreamSchedule(scaled_defaults(service.defaults(profile), share)))
    return link


__all__ = ["DEFAULT_STREAMS_SHARE", "TX_BUFFER_BYTES", "ByteWire", "ReadGate", "SerialLink",
           "attach_serial", "open_device", "parse_serial", "scaled_defaults"]
