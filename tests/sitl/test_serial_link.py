"""The SITL's serial link (``smc-sitl --serial``, issue 24 item 5): a pseudo-terminal or a
device path, the wire's bandwidth (baud / 10 bytes per second each way) in simulated time, a
full transmit buffer dropping whole messages, the default streams scaled to fit."""

from __future__ import annotations

import itertools
import os
import select
import subprocess
import sys
import time

import pytest

os.environ.setdefault("MAVLINK20", "1")
from pymavlink.dialects.v20 import common as mav2  # noqa: E402
from smc_sitl.cli import build_parser, main, make_sitl  # noqa: E402
from smc_sitl.mavlink_serial import (  # noqa: E402
    TX_BUFFER_BYTES,
    ByteWire,
    SerialLink,
    parse_serial,
    scaled_defaults,
)

ATTITUDE_FRAME = 10 + 28 + 2  # header, payload (time_boot_ms + 6 floats), CRC


class Clock:
    """A settable clock (seconds)."""

    def __init__(self) -> None:
        self.t = 0.0

    def __call__(self) -> float:
        return self.t


def _attitude(i: int) -> mav2.MAVLink_attitude_message:
    return mav2.MAVLink_attitude_message(i + 1, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6)


def _read_all(fd: int) -> bytes:
    out = b""
    while select.select([fd], [], [], 0.05)[0]:
        out += os.read(fd, 65536)
    return out


def _parse(data: bytes) -> list:
    mav = mav2.MAVLink(None)
    return [m for m in mav.parse_buffer(data) or [] if m.get_type() != "BAD_DATA"]


def _link(clock: Clock, paced: bool, baud: int = 57600,
          device: str = "pty") -> tuple[SerialLink, int]:
    link = SerialLink("serial", device, baud, 1, 1, clock, paced=paced)
    client = os.open(link.device, os.O_RDWR | os.O_NOCTTY) if device == "pty" else -1
    return link, client


def test_parse_serial():
    assert parse_serial("/dev/ttyUSB0,921600") == ("/dev/ttyUSB0", 921600)
    assert parse_serial("pty") == ("pty", 57600)
    with pytest.raises(ValueError):
        parse_serial("pty,fast")
    with pytest.raises(ValueError):
        parse_serial("pty,0")


def test_the_wire_drains_at_its_byte_rate():
    clock = Clock()
    wire = ByteWire(5760.0, 2048, clock)
    wire.put(2048)
    assert wire.room() == 0
    clock.t = 0.1
    wire.advance()
    assert wire.backlog == pytest.approx(2048 - 576) and wire.room() == 576
    clock.t = 10.0
    wire.advance()
    assert wire.backlog == 0.0 and wire.room() == 2048


def test_a_full_transmit_buffer_drops_whole_messages_and_the_sequence_shows_the_gap():
    """Lockstep (written at once): 2,048 B of buffer take 51 ATTITUDE frames of 40 B at one
    instant, the rest are dropped whole; 0.1 s later 576 B have left the wire: 14 more fit."""
    clock = Clock()
    link, client = _link(clock, paced=False)
    try:
        for i in range(80):
            link.send(_attitude(i))
        link.flush()
        clock.t = 0.1
        for i in range(80, 100):
            link.send(_attitude(i))
        link.flush()
        msgs = _parse(_read_all(client))
    finally:
        link.close()
        os.close(client)
    first = TX_BUFFER_BYTES // ATTITUDE_FRAME
    assert first == 51
    assert len(msgs) == first + 576 // ATTITUDE_FRAME == 65
    assert link.tx_dropped == 100 - 65
    seqs = [m.get_seq() for m in msgs]
    assert seqs[:first] == list(range(first)) and seqs[first] == 80  # 29 lost in between


def test_real_time_writes_are_paced_to_the_baud_rate():
    """Paced: what was queued at t = 0 reaches the device as the wire carries it."""
    clock = Clock()
    link, client = _link(clock, paced=True)
    try:
        for i in range(10):
            link.send(_attitude(i))  # 400 B
        link.flush()
        assert _read_all(client) == b""
        clock.t = 0.05  # 288 B crossed
        link.flush()
        part = _read_all(client)
        clock.t = 1.0
        link.flush()
        rest = _read_all(client)
    finally:
        link.close()
        os.close(client)
    assert len(part) == 288
    assert len(_parse(part + rest)) == 10


def test_real_time_reads_no_more_than_the_wire_carried():
    """A client that writes 4,000 B at once: seen at t = 0, nothing of it has crossed yet;
    576 B by t = 0.1 s and 1,152 B by t = 0.2 s (57,600 baud); the rest waits in the device.
    Once it is all read the line idles: a later burst starts from nothing again."""
    clock = Clock()
    link, client = _link(clock, paced=True)
    hb = mav2.MAVLink(None, 255, 190)
    frame = mav2.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3).pack(hb)
    try:
        os.write(client, frame * (4000 // len(frame)))
        counts = [len(link.poll())]
        for t in (0.1, 0.2, 10.0):
            clock.t = t
            counts.append(len(link.poll()))
        os.write(client, frame)
        clock.t = 20.0
        later = len(link.poll())  # first seen now: nothing crossed yet
        clock.t = 20.01  # 57 B crossed
        later_after = len(link.poll())
    finally:
        link.close()
        os.close(client)
    assert list(itertools.accumulate(counts)) == [0, 576 // len(frame), 1152 // len(frame),
                                                  4000 // len(frame)]
    assert (later, later_after) == (0, 1)
    assert link.partner_set


def test_a_device_path_the_test_opened_as_a_pty_pair():
    """The test makes the pair: the link opens its named end, the test speaks on the other."""
    master, slave = os.openpty()
    path = os.ttyname(slave)
    clock = Clock()
    link, _ = _link(clock, paced=False, baud=921600, device=path)
    gcs = mav2.MAVLink(None, 255, 190)
    try:
        os.write(master, mav2.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3).pack(gcs))
        deadline = time.monotonic() + 2.0
        got: list = []
        while not got and time.monotonic() < deadline:
            select.select([link], [], [], 0.1)
            got = link.poll()
        link.send(_attitude(0))
        link.flush()
        back = _parse(_read_all(master))
    finally:
        link.close()
        os.close(master)
        os.close(slave)
    assert [m.get_type() for m in got] == ["HEARTBEAT"]
    assert [m.get_type() for m in back] == ["ATTITUDE"]


def test_default_streams_are_scaled_to_fit():
    """Two streams of 40 B frames at 100 Hz (8,000 B/s) into 800 B/s: ten times slower."""
    att, lpos = mav2.MAVLINK_MSG_ID_ATTITUDE, mav2.MAVLINK_MSG_ID_LOCAL_POSITION_NED
    assert scaled_defaults({att: 10_000, lpos: 10_000, 0: 0}, 800.0) == {
        att: 100_000, lpos: 100_000, 0: 0}
    assert scaled_defaults({att: 10_000}, 1e6) == {att: 10_000}


def test_streams_over_the_budget_are_dropped_on_the_wire(lockstep_params):
    """GIVEN ``--serial pty,57600`` (not lockstep: writes paced) and a client asking for
    ATTITUDE, LOCAL_POSITION_NED and HIL_STATE_QUATERNION at 250 Hz (156 B a step, 39 kB/s)
    WHEN 2 s of simulated time pass THEN no more than 2 s of the wire (11,520 B) plus the
    2,048 B buffer reach the client, ATTITUDE at far less than 250 Hz with sequence gaps, and
    the link counts what it dropped."""
    sitl = make_sitl(build_parser().parse_args(
        ["--params", str(lockstep_params), "--serial", "pty,57600", "--gcs-port", "0",
         "--api-port", "0", "--api-remote", "127.0.0.1:9"]))
    link = sitl.links[-1]
    assert isinstance(link, SerialLink)
    client = os.open(link.device, os.O_RDWR | os.O_NOCTTY)
    gcs = mav2.MAVLink(None, 255, 190)
    try:
        for mid in (mav2.MAVLINK_MSG_ID_ATTITUDE, mav2.MAVLINK_MSG_ID_LOCAL_POSITION_NED,
                    mav2.MAVLINK_MSG_ID_HIL_STATE_QUATERNION):
            os.write(client, gcs.command_long_encode(
                1, 1, mav2.MAV_CMD_SET_MESSAGE_INTERVAL, 0, mid, 4000, 0, 0, 0, 0, 0).pack(gcs))
        received = b""
        for i in range(2000):  # 2 s of 1 ms plant steps; the requests take 23 ms to cross
            if select.select([link], [], [], 0.0)[0]:
                sitl.service.serve(link)
            sitl.step()
            if i % 10 == 0:
                received += _read_all_now(client)
        received += _read_all_now(client)
    finally:
        sitl.close()
        os.close(client)
    assert len(received) <= 2 * 5760 + TX_BUFFER_BYTES
    msgs = _parse(received)
    att = [m for m in msgs if m.get_type() == "ATTITUDE"]
    assert 0 < len(att) < 0.5 * 500
    seqs = [m.get_seq() for m in msgs]
    assert any((b - a) % 256 != 1 for a, b in zip(seqs, seqs[1:]))
    assert link.tx_dropped > 500


def _read_all_now(fd: int) -> bytes:
    out = b""
    while select.select([fd], [], [], 0.0)[0]:
        out += os.read(fd, 65536)
    return out


def test_cli_serves_a_pty_and_prints_its_path(tmp_path):
    """``smc-sitl --serial pty,921600``: ``serial:/dev/pts/N`` on stdout, HEARTBEATs there."""
    proc = subprocess.Popen([sys.executable, "-m", "smc_sitl.cli", "--serial", "pty,921600",
                             "--gcs-port", "0", "--api-port", "0", "--quiet", "--duration",
                             "30"], stdout=subprocess.PIPE, stdin=subprocess.DEVNULL)
    try:
        assert proc.stdout is not None
        line = proc.stdout.readline().decode().strip()
        assert line.startswith("serial:/dev/pts/"), line
        fd = os.open(line[len("serial:"):], os.O_RDWR | os.O_NOCTTY)
        try:
            deadline, msgs = time.monotonic() + 10.0, []
            while time.monotonic() < deadline and not any(
                    m.get_type() == "HEARTBEAT" for m in msgs):
                if select.select([fd], [], [], 0.2)[0]:
                    msgs += _parse(os.read(fd, 4096))
        finally:
            os.close(fd)
    finally:
        proc.terminate()
        proc.wait(10)
    assert any(m.get_type() == "HEARTBEAT" and m.autopilot == 12 for m in msgs)


@pytest.mark.parametrize("argv", [["--serial", "pty,fast"],
                                  ["--autopilot", "ardupilot", "--serial", "pty",
                                   "--out", "udp:127.0.0.1:1", "--out", "udp:127.0.0.1:2"]])
def test_bad_serial_options_exit_2(capsys, argv):
    try:
        rc = main(argv)
    except SystemExit as exc:  # argparse
        rc = int(exc.code or 0)
    assert rc == 2
    assert "--serial" in capsys.readouterr().err
