"""A built-in SITL child in real time for the offboard tests, and a UDP relay that delays every
datagram (a slow link between the offboard and the SITL)."""

from __future__ import annotations

import heapq
import select
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path


def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def free_tcp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@contextmanager
def px4_sitl(remote_port: int, *args: str) -> Iterator[subprocess.Popen[bytes]]:
    """``smc-sitl`` (PX4, real time) whose API link speaks to 127.0.0.1:``remote_port``."""
    cmd = [sys.executable, "-m", "smc_sitl.cli", "--gcs-port", "0", "--api-port", "0",
           "--api-remote", f"127.0.0.1:{remote_port}", "--quiet", *args]
    child = subprocess.Popen(cmd, stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL)
    try:
        yield child
    finally:
        child.terminate()
        child.wait(10)


@contextmanager
def ardupilot_sitl(tcp_port: int, *args: str) -> Iterator[subprocess.Popen[bytes]]:
    """``smc-sitl --autopilot ardupilot`` (real time) serving TCP ``tcp_port``, once it
    listens."""
    cmd = [sys.executable, "-m", "smc_sitl.cli", "--autopilot", "ardupilot", "--tcp",
           str(tcp_port), "--quiet", *args]
    child = subprocess.Popen(cmd, stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 30.0
        while True:
            try:
                with socket.create_connection(("127.0.0.1", tcp_port), timeout=0.5):
                    break
            except OSError:
                if child.poll() is not None or time.monotonic() > deadline:
                    raise
                time.sleep(0.1)
        yield child
    finally:
        child.terminate()
        child.wait(10)


class DelayRelay(threading.Thread):
    """Binds a UDP port (``port``): datagrams from the SITL go to 127.0.0.1:``client_port``,
    all others back to the SITL, each ``delay_s`` after it came (both ways)."""

    def __init__(self, client_port: int, delay_s: float) -> None:
        super().__init__(daemon=True)
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.port = int(self.sock.getsockname()[1])
        self.client = ("127.0.0.1", client_port)
        self.delay_s = delay_s
        self.sitl: tuple[str, int] | None = None
        self.stop = False

    def run(self) -> None:
        due: list[tuple[float, int, bytes, tuple[str, int]]] = []
        n = 0
        while not self.stop:
            wait = 0.001 if due else 0.05
            if select.select([self.sock], [], [], wait)[0]:
                data, src = self.sock.recvfrom(65536)
                if src != self.client and self.sitl is None:
                    self.sitl = src
                dest = self.client if src == self.sitl else self.sitl
                if dest is not None:
                    n += 1
                    heapq.heappush(due, (time.monotonic() + self.delay_s, n, data, dest))
            now = time.monotonic()
            while due and due[0][0] <= now:
                _, _, data, dest = heapq.heappop(due)
                self.sock.sendto(data, dest)
        self.sock.close()


def tlog_commands(path: Path) -> list[int]:
    """The COMMAND_LONG numbers in a tlog."""
    from smc_offboard.wire import link

    return [m.command for _, m in link.LogStream(path) if m.get_type() == "COMMAND_LONG"]


__all__ = ["DelayRelay", "ardupilot_sitl", "free_tcp_port", "free_udp_port", "px4_sitl",
           "tlog_commands"]
