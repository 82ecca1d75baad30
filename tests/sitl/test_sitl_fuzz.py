"""Loopback, real time: hostile input is dropped and counted; the SITL keeps answering and
streaming. Signing: unsigned or wrongly signed commands are refused."""

from __future__ import annotations

import hashlib
import math
import random
import struct
import time
from collections import Counter

import pytest
from sitl_client import SYSID, Client, actuator_sp, attitude_sp, mav

pytestmark = pytest.mark.loopback


def frames_of(client: Client) -> list[bytes]:
    """Valid MAVLink 2 frames of the kinds the SITL handles."""
    m = client.conn.mav
    msgs = [actuator_sp(throttle=0.1), attitude_sp(roll=0.1),
            mav.MAVLink_command_long_message(SYSID, 1, mav.MAV_CMD_DO_SET_MODE, 0, 1, 4, 3,
                                             0, 0, 0, 0),
            mav.MAVLink_param_request_read_message(SYSID, 1, b"COM_OF_LOSS_T", -1),
            mav.MAVLink_heartbeat_message(6, 8, 0, 0, 4, 3)]
    return [bytes(x.pack(m)) for x in msgs]


def hostile(client: Client, rng: random.Random, n: int) -> list[bytes]:
    m = client.conn.mav
    valid = frames_of(client)
    nan, inf = math.nan, math.inf
    bad_valid = [  # well-formed MAVLink, unacceptable content
        actuator_sp(roll=nan, throttle=0.5), actuator_sp(throttle=inf),
        actuator_sp(throttle=1.5), actuator_sp(roll=-3.0, throttle=0.5),
        attitude_sp(thrust=nan), attitude_sp(thrust=2.0),
        mav.MAVLink_set_attitude_target_message(0, SYSID, 1, 0, [0, 0, 0, 0], 0, 0, 0, 0.5),
        mav.MAVLink_set_position_target_local_ned_message(0, SYSID, 1, 1, 0, nan, 0, 0, 0, 0, 0,
                                                          0, 0, 0, 0, 0),
        mav.MAVLink_command_long_message(SYSID + 7, 1, mav.MAV_CMD_COMPONENT_ARM_DISARM, 0,
                                         1, 21196, 0, 0, 0, 0, 0),  # for another vehicle
    ]
    bad_valid_frames = [bytes(x.pack(m)) for x in bad_valid]
    mav1 = bytes(actuator_sp(throttle=0.9).pack(m, force_mavlink1=True))
    out = []
    for i in range(n):
        kind = i % 8
        f = bytearray(rng.choice(valid))
        if kind == 0:  # noise, sometimes with a MAVLink 2 start byte
            noise = bytearray(rng.randbytes(rng.randint(1, 280)))
            if rng.random() < 0.5:
                noise[0] = 0xFD
            out.append(bytes(noise))
        elif kind == 1:  # bit flips: bad CRC or bad header
            for _ in range(rng.randint(1, 4)):
                k = rng.randrange(len(f))
                f[k] ^= 1 << rng.randrange(8)
            out.append(bytes(f))
        elif kind == 2:  # truncated
            out.append(bytes(f[:rng.randrange(1, len(f))]))
        elif kind == 3:  # MAVLink 1
            out.append(mav1)
        elif kind == 4:  # unknown message id
            f[7:10] = bytes((0xEF, 0xCD, 0xAB))
            out.append(bytes(f))
        elif kind == 5:  # unacceptable content
            out.append(rng.choice(bad_valid_frames))
        elif kind == 6:  # a valid frame glued to garbage
            out.append(bytes(f) + rng.randbytes(rng.randint(1, 40)))
        else:  # length field lies
            f[1] = rng.randrange(256)
            out.append(bytes(f))
    return out


def test_fuzz_then_still_answers_and_streams(start_sitl):
    s = start_sitl()
    api = s.api
    addr = next(iter(api.conn.clients))
    datagrams = hostile(api, random.Random(1234), 6000)
    seen_report = False
    att_ms = []
    t0 = time.monotonic()
    for i in range(0, len(datagrams), 50):  # bursts of 50, reading what comes back
        for d in datagrams[i:i + 50]:
            api.conn.port.sendto(d, addr)
        time.sleep(0.003)
        while (m := api.conn.recv_match(blocking=False)) is not None:
            seen_report |= m.get_type() == "STATUSTEXT" and "Dropped" in m.text
            if m.get_type() == "ATTITUDE":
                att_ms.append(m.time_boot_ms)
    wall_s = time.monotonic() - t0
    # the streams ran on during the flood: simulated time kept up with the wall clock and
    # ATTITUDE came at 100 Hz of it, none missing
    span_s = (att_ms[-1] - att_ms[0]) / 1000
    assert span_s > 0.8 * wall_s - 0.05
    assert len(att_ms) == pytest.approx(100 * span_s + 1, rel=0.05)
    # THEN the process is alive, streams at rate, reports the drops, answers, counted them
    assert s.proc.poll() is None
    got = Counter()
    end = time.monotonic() + 1.5
    while time.monotonic() < end:
        if (m := api.conn.recv_match(blocking=True, timeout=0.05)) is not None:
            got[m.get_type()] += 1
            seen_report |= m.get_type() == "STATUSTEXT" and "Dropped" in m.text
    assert got["ATTITUDE"] / 1.5 == pytest.approx(100, rel=0.2)
    assert seen_report
    assert api.recv("HEARTBEAT", 2.0) is not None
    assert api.command(mav.MAV_CMD_REQUEST_MESSAGE, mav.MAVLINK_MSG_ID_HOME_POSITION) == 0
    api.conn.mav.param_request_read_send(SYSID, 1, b"SIM_RX_DROPPED", -1)
    dropped = api.recv("PARAM_VALUE", 2.0, lambda m: m.param_id == "SIM_RX_DROPPED")
    as_int = struct.unpack("<i", struct.pack("<f", dropped.param_value))[0]
    assert as_int > 3000
    # and none of the bad setpoints or foreign commands did anything: on the ground, disarmed
    hb = api.recv("HEARTBEAT", 2.0)
    assert not hb.base_mode & mav.MAV_MODE_FLAG_SAFETY_ARMED
    assert api.recv("LOCAL_POSITION_NED", 1.0).z == 0.0


def test_signing_refuses_unsigned_and_wrongly_signed_commands(start_sitl):
    s = start_sitl("--signing-key", "smc-test")
    api = s.api
    # unsigned: no ACK
    assert api.arm(timeout=1.0) is None
    # signed with another key: no ACK
    api.conn.setup_signing(hashlib.sha256(b"wrong").digest(), sign_outgoing=True)
    assert api.arm(timeout=1.0) is None
    # signed with the right key: ACK, and telemetry is signed
    api.conn.setup_signing(hashlib.sha256(b"smc-test").digest(), sign_outgoing=True)
    assert api.arm() == mav.MAV_RESULT_ACCEPTED
    hb = api.recv("HEARTBEAT", 2.0)
    assert hb._signed and hb.base_mode & mav.MAV_MODE_FLAG_SAFETY_ARMED
