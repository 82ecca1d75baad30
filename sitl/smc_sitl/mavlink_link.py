"""The SITL's MAVLink links (the ``mavlink_*`` modules are the only SITL code that imports
pymavlink).

* :class:`Link`: one UDP socket with a MAVLink ``common`` parser/packer (pymavlink does all
  packing, CRC -- through ``fastcrc`` -- and parsing; MAVLink 1 frames are read too, as PX4
  reads them, replies are MAVLink 2), PX4's partner rule (speak first to a default remote, then
  to the first peer that sent valid MAVLink, and keep it), optional signing
  (:mod:`smc_sitl.mavlink_endpoint`). :class:`TcpLink`: the same over a TCP server.
"""

from __future__ import annotations

import math
import socket
import sys
import time

from smc_sitl.mavlink_dialect import Message, mav2
from smc_sitl.mavlink_endpoint import RxStats, endpoint, read_frames

#: Linux ``IP_RECVERR`` (not in Python's socket module).
IP_RECVERR = 11


class Link:
    """One UDP MAVLink 2 endpoint of the SITL."""

    MAX_DATAGRAMS_PER_POLL = 256
    #: Frames queued in one step go out together up to this size (Ethernet MTU minus headers).
    MAX_DATAGRAM = 1400

    def __init__(self, name: str, bind: tuple[str, int], remote: tuple[str, int],
                 system_id: int, component_id: int, signing_key: bytes | None = None,
                 link_id: int = 0) -> None:
        self.name = name
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(bind)
        self.sock.setblocking(False)
        if sys.platform.startswith("linux"):
            # report ICMP port unreachable on this unconnected socket: how a partner whose
            # process died is seen at once (Linux queues these errors only when asked)
            try:
                self.sock.setsockopt(socket.IPPROTO_IP, IP_RECVERR, 1)
            except OSError:
                pass
        self.peer = remote
        self._endpoint_state(system_id, component_id, signing_key, link_id)

    def _endpoint_state(self, system_id: int, component_id: int, signing_key: bytes | None,
                        link_id: int) -> None:
        """What every link keeps of its partner and its MAVLink endpoint."""
        #: PX4 keeps the first partner that spoke to the link (``mavlink_receiver``).
        self.partner_set = False
        #: The partner is gone (ICMP port unreachable for what we sent; the TCP client closed).
        self.peer_gone = False
        #: Wall time (monotonic) of the last valid MAVLink message from the partner.
        self.last_rx_s = -math.inf
        self.mav = endpoint(system_id, component_id, signing_key, link_id)
        self.stats = RxStats()
        self._out = bytearray()

    @property
    def port(self) -> int:
        return int(self.sock.getsockname()[1])

    def fileno(self) -> int:
        return self.sock.fileno()

    def close(self) -> None:
        self.sock.close()

    def send(self, msg: Message) -> None:
        """Queue ``msg``; :meth:`flush` sends what is queued as one datagram (as PX4 does)."""
        buf = msg.pack(self.mav)
        self.mav.seq = (self.mav.seq + 1) % 256
        if len(self._out) + len(buf) > self.MAX_DATAGRAM:
            self.flush()
        self._out += buf

    def lose(self) -> None:
        """A message the (simulated) link loses: it takes a sequence number, as one lost in
        transit does, so the receiver sees the gap."""
        self.mav.seq = (self.mav.seq + 1) % 256

    def flush(self) -> None:
        if not self._out:
            return
        try:
            self.sock.sendto(self._out, self.peer)
        except ConnectionRefusedError:
            self._refused()  # an earlier datagram found no one there
        except OSError:
            pass  # buffer full: UDP drops, as PX4's
        self._out = bytearray()

    def _refused(self) -> None:
        """ICMP port unreachable came back: the partner (once there is one) is gone. The
        socket's error queue is emptied (its entries count against the receive buffer)."""
        self.peer_gone = self.partner_set
        for _ in range(1024):
            try:
                self.sock.recvmsg(512, 512, socket.MSG_ERRQUEUE)
            except OSError:
                break

    def poll(self, until: float | None = None) -> list[Message]:
        """Parse pending datagrams (at most MAX_DATAGRAMS_PER_POLL, and, past the first few,
        none after ``perf_counter() > until``: a flood cannot hold up the steps); bad frames
        are counted in :attr:`stats` and dropped."""
        out: list[Message] = []
        for i in range(self.MAX_DATAGRAMS_PER_POLL):
            if until is not None and i and i % 8 == 0 and time.perf_counter() > until:
                break
            try:
                data, addr = self.sock.recvfrom(65535)
            except (BlockingIOError, InterruptedError):
                break
            except ConnectionRefusedError:  # reported for an earlier send: nobody there
                self._refused()
                continue
            except OSError:
                continue
            good = self._parse(data, out)
            if good:
                if not self.partner_set:
                    self.peer, self.partner_set = addr, True
                if addr == self.peer:
                    self.peer_gone = False
                    self.last_rx_s = time.monotonic()
        return out

    def _parse(self, data: bytes, out: list[Message]) -> bool:
        """Parse one datagram (whole frames only: the parser starts afresh after it)."""
        mav = self.mav
        good = read_frames(mav, self.stats, data, out)
        if mav.buf_len() > 0:  # a datagram carries whole frames: the rest is a truncated one
            self.stats.truncated += 1
        mav.buf = bytearray()
        mav.buf_index = 0
        mav.expected_length = mav2.HEADER_LEN_V1 + 2
        mav.have_prefix_error = False
        return good


class TcpLink(Link):
    """A MAVLink TCP server, as ArduPilot SITL's SERIAL0 (``tcp:5760``): it listens, takes one
    client at a time (a new one once the last has gone), reads the byte stream with one
    parser and writes without blocking (what the client does not take is dropped beyond
    :attr:`MAX_BACKLOG`, as a full UART buffer drops). ``peer_gone`` is set when the client
    closes its end; :attr:`port` is the listening port (``--tcp 0`` = any free one)."""

    MAX_BACKLOG = 1 << 20

    def __init__(self, name: str, bind: tuple[str, int], system_id: int, component_id: int,
                 signing_key: bytes | None = None, link_id: int = 0) -> None:
        self.name = name
        self.server = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        self.server.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        self.server.bind(bind)
        self.server.listen(1)
        self.server.setblocking(False)
        self.client: socket.socket | None = None
        self.sock = self.server
        self.peer: tuple[str, int] = ("", 0)
        self._endpoint_state(system_id, component_id, signing_key, link_id)
        self._backlog = bytearray()

    @property
    def port(self) -> int:
        return int(self.server.getsockname()[1])

    def fileno(self) -> int:
        return (self.client or self.server).fileno()

    def close(self) -> None:
        self._drop_client()
        self.server.close()

    def _drop_client(self) -> None:
        if self.client is not None:
            try:
                self.client.close()
            except OSError:
                pass
            self.client = None
            self.peer_gone = self.partner_set
            self._backlog = bytearray()
            self.mav.buf = bytearray()
            self.mav.buf_index = 0

    def _accept(self) -> bool:
        try:
            conn, addr = self.server.accept()
        except (BlockingIOError, InterruptedError, OSError):
            return False
        conn.setblocking(False)
        conn.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        self.client, self.peer = conn, addr
        self.partner_set, self.peer_gone = True, False
        return True

    def flush(self) -> None:
        if self.client is None:
            if not self._accept():
                self._out = bytearray()
                return
        self._backlog += self._out
        self._out = bytearray()
        if len(self._backlog) > self.MAX_BACKLOG:
            self._backlog = self._backlog[-self.MAX_BACKLOG:]
        try:
            n = self.client.send(self._backlog) if self.client is not None else 0
        except (BlockingIOError, InterruptedError):
            return
        except OSError:
            self._drop_client()
            return
        del self._backlog[:n]

    def poll(self, until: float | None = None) -> list[Message]:
        out: list[Message] = []
        if self.client is None and not self._accept():
            return out
        for i in range(self.MAX_DATAGRAMS_PER_POLL):
            if until is not None and i and i % 8 == 0 and time.perf_counter() > until:
                break
            try:
                data = self.client.recv(65536) if self.client is not None else b""
            except (BlockingIOError, InterruptedError):
                break
            except OSError:
                data = b""
            if not data:
                self._drop_client()
                break
            if self._parse_stream(data, out):
                self.last_rx_s = time.monotonic()
        return out

    def _parse_stream(self, data: bytes, out: list[Message]) -> bool:
        """Parse a chunk of the byte stream (frames may span chunks: the parser keeps the
        rest); bad frames are counted and skipped."""
        return read_frames(self.mav, self.stats, data, out)
