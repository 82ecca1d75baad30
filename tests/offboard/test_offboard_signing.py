"""Issue 24 item 6: MAVLink 2 signing on the offboard side (``--signing-key``, the key the
SHA-256 of the passphrase as ``smc-sitl --signing-key`` makes it).

A SITL with a key refuses unsigned and wrongly signed commands and setpoints (no ACK, counted in
SIM_RX_BADSIG) and takes those signed with :func:`smc_offboard.wire.link.signing_key`'s key;
the offboard flies it signed (every setpoint and command it sent carries a signature), and an
offboard without the key gets nothing armed."""

from __future__ import annotations

import time

import pytest
from offboard_helpers import main, mavutil, short_scenario
from realtime_sitl import free_udp_port, px4_sitl

from smc_offboard.wire import link

KEY = "correct horse battery staple"
REQUEST_MESSAGE, AUTOPILOT_VERSION, ARM = 512, 148, 400


def _param(conn, name: str) -> float:
    """A SITL parameter by name (PARAM_REQUEST_READ needs no signature; PX4's bytewise ints)."""
    for _ in range(10):
        conn.mav.param_request_read_send(1, 1, name.encode(), -1)
        m = conn.recv_match(type="PARAM_VALUE", blocking=True, timeout=0.5)
        if m is not None and m.param_id == name:
            return link.param_value(m, bytewise=True)[1]
    raise AssertionError(f"no {name}")


def _signed_with(frames: list[bytes], key: bytes) -> bool:
    """Every frame carries a signature that checks with ``key`` (read in order, as the
    receiver does: timestamps must grow per stream)."""
    mav = link.mavlink.MAVLink(None)
    mav.signing.secret_key = key
    mav.robust_parsing = True
    msgs = mav.parse_buffer(b"".join(frames)) or []
    good = [m for m in msgs if m.get_type() != "BAD_DATA"]
    return len(good) == len(frames) == mav.signing.goodsig_count


def _send(conn, key: bytes | None) -> None:
    """A COMMAND_LONG (REQUEST_MESSAGE AUTOPILOT_VERSION) and a SET_ATTITUDE_TARGET, signed
    with ``key`` (None: unsigned); receiving stays unsigned-tolerant."""
    s = conn.mav.signing
    if key is not None:
        conn.setup_signing(key, sign_outgoing=True, link_id=0)
    conn.mav.command_long_send(1, 1, REQUEST_MESSAGE, 0, AUTOPILOT_VERSION, 0, 0, 0, 0, 0, 0)
    conn.mav.set_attitude_target_send(0, 1, 1, 0b111, [1.0, 0.0, 0.0, 0.0], 0, 0, 0, 0.5)
    s.secret_key, s.sign_outgoing = None, False


def _acked(conn, command: int, wait_s: float) -> bool:
    """A COMMAND_ACK for ``command`` within ``wait_s`` (returns at the first: only its absence
    needs the whole wait)."""
    end = time.monotonic() + wait_s
    while time.monotonic() < end:
        m = conn.recv_match(type="COMMAND_ACK", blocking=True, timeout=0.1)
        if m is not None and m.command == command:
            return True
    return False


@pytest.mark.loopback
def test_a_sitl_with_a_key_refuses_unsigned_and_wrongly_signed_and_takes_signed(tmp_path):
    """GIVEN a SITL with a key WHEN a client sends a command and a setpoint unsigned, then
    signed with a wrong key, then with the offboard's key for the passphrase THEN the first
    four get no ACK and are counted as bad signatures; the signed command is acknowledged."""
    port = free_udp_port()
    conn = mavutil.mavlink_connection(f"udpin:127.0.0.1:{port}", source_system=1,
                                      source_component=191)
    try:
        with px4_sitl(port, "--signing-key", KEY):
            assert conn.wait_heartbeat(timeout=15) is not None
            before = _param(conn, "SIM_RX_BADSIG")
            _send(conn, None)
            _send(conn, link.signing_key("wrong horse"))
            assert not _acked(conn, REQUEST_MESSAGE, 1.5)
            assert _param(conn, "SIM_RX_BADSIG") - before >= 4
            _send(conn, link.signing_key(KEY))
            assert _acked(conn, REQUEST_MESSAGE, 1.5)
    finally:
        conn.close()


def test_the_key_is_the_sha256_of_the_passphrase():
    """The same key as smc-sitl's and MAVProxy's ``signing setup``."""
    import hashlib

    assert link.signing_key(KEY) == hashlib.sha256(KEY.encode()).digest()
    assert len(link.signing_key("x")) == 32


#: the personalities the issue names, beside the default SITL (PX4 1.13)
AUTOPILOTS = {"px4-1.13": [],
              "px4-1.15": ["--px4-version", "1.15", "--vehicle", "px4-sihsim-quadx"],
              "arducopter": ["--autopilot", "ardupilot", "--vehicle", "ardupilot-quad",
                             "--set-guid-options"]}


@pytest.mark.loopback
@pytest.mark.parametrize("autopilot", sorted(AUTOPILOTS))
def test_the_offboard_flies_a_signed_sitl_signed(autopilot, tmp_path, capsys, lockstep_params):
    """GIVEN ``--sitl --signing-key`` (the SITL child gets the key), on PX4 1.13, PX4 1.15 and
    ArduCopter WHEN s1 (5 s) is flown THEN exit 0, and every setpoint and command in the log
    that the offboard sent is signed, as is every HEARTBEAT of the autopilot's. On
    ``lockstep_params`` (the SITL's 2 ms poll per setpoint off: the same flight, a third of
    the CPU)."""
    out = tmp_path / "out"
    rc = main(["--sitl", "--signing-key", KEY, "--quiet", "--no-figures", "--out", str(out),
               "--params", str(lockstep_params), *AUTOPILOTS[autopilot],
               "--scenario", str(short_scenario(tmp_path, "s1", 5.0))])
    assert rc == 0, capsys.readouterr().err
    ours, theirs = [], []
    for _, m in link.LogStream(out / "flight.tlog"):
        kind = m.get_type()
        if m.get_srcComponent() == link.OFFBOARD_COMPID and (
                kind.startswith("SET_") or kind == "COMMAND_LONG"):
            ours.append(bytes(m.get_msgbuf()))
        elif m.get_srcComponent() == 1 and kind == "HEARTBEAT":
            theirs.append(bytes(m.get_msgbuf()))
    key = link.signing_key(KEY)
    assert len(ours) > 1000 and _signed_with(ours, key)
    assert theirs and _signed_with(theirs, key)
    assert not _signed_with(ours[:10], link.signing_key("wrong horse"))


@pytest.mark.loopback
def test_without_the_key_nothing_is_armed_and_with_a_wrong_one_nothing_is_heard(tmp_path,
                                                                                capsys):
    """GIVEN a SITL with a key WHEN the offboard has no key THEN its commands go unanswered:
    the stream requests too, so the pre-flight check refuses the default rates (exit 1), and
    the SITL never armed; WHEN it has a wrong key THEN it takes none of the SITL's messages:
    no heartbeat (exit 3)."""
    port = free_udp_port()
    with px4_sitl(port, "--signing-key", KEY):
        rc = main(["--connect", f"udpin:127.0.0.1:{port}", "--quiet", "--no-figures",
                   "--out", str(tmp_path / "unsigned")])
    err = capsys.readouterr().err
    assert rc == 1 and "check REFUSED: telemetry ATTITUDE: 100 Hz" in err, err
    log = link.LogStream(tmp_path / "unsigned" / "flight.tlog")
    assert not any(m.get_type() == "COMMAND_ACK" for _, m in log)
    armed = [m.base_mode & 128 for _, m in link.LogStream(tmp_path / "unsigned" / "flight.tlog")
             if m.get_type() == "HEARTBEAT" and m.get_srcComponent() == 1]
    assert armed and not any(armed)
    port = free_udp_port()
    with px4_sitl(port, "--signing-key", KEY):
        rc = main(["--connect", f"udpin:127.0.0.1:{port}", "--quiet", "--no-figures",
                   "--signing-key", "wrong horse", "--heartbeat-timeout", "3", "--out",
                   str(tmp_path / "wrong")])
    assert rc == 3 and "no autopilot heartbeat" in capsys.readouterr().err
