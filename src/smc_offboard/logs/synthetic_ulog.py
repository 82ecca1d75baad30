"""ULog files with known contents (PX4's format: header, F/I/A/D/L messages), for the tests and
``bench/log_speed.py``. :class:`ULogWriter` writes any topic; :func:`write_flight` writes a
PX4 flight with known tracking errors (see its docstring)."""

from __future__ import annotations

import struct
from collections.abc import Mapping
from pathlib import Path
from typing import IO

import numpy as np

from smc_offboard.core import frames

MAGIC = b"ULog\x01\x12\x35"
SYNC = bytes([0x2F, 0x73, 0x13, 0x20, 0x25, 0x0C, 0xBB, 0x12])
_STRUCT = {"uint64_t": "Q", "int64_t": "q", "uint32_t": "I", "int32_t": "i", "uint16_t": "H",
           "int16_t": "h", "uint8_t": "B", "int8_t": "b", "float": "f", "double": "d",
           "bool": "?"}
_NUMPY = {"uint64_t": "<u8", "int64_t": "<i8", "uint32_t": "<u4", "int32_t": "<i4",
          "uint16_t": "<u2", "int16_t": "<i2", "uint8_t": "u1", "int8_t": "i1", "float": "<f4",
          "double": "<f8", "bool": "u1"}

#: PX4 topics as ULog formats: (type, field name, array length or 0).
TOPICS: dict[str, list[tuple[str, str, int]]] = {
    "vehicle_status": [("uint64_t", "timestamp", 0), ("uint8_t", "nav_state", 0),
                       ("uint8_t", "arming_state", 0), ("uint8_t", "system_type", 0),
                       ("uint8_t", "system_id", 0), ("uint8_t", "component_id", 0)],
    "vehicle_attitude": [("uint64_t", "timestamp", 0), ("float", "q", 4)],
    "vehicle_angular_velocity": [("uint64_t", "timestamp", 0), ("float", "xyz", 3)],
    "vehicle_local_position": [("uint64_t", "timestamp", 0), ("float", "x", 0),
                               ("float", "y", 0), ("float", "z", 0), ("float", "vx", 0),
                               ("float", "vy", 0), ("float", "vz", 0)],
    "vehicle_local_position_setpoint": [("uint64_t", "timestamp", 0), ("float", "x", 0),
                                        ("float", "y", 0), ("float", "z", 0),
                                        ("float", "vx", 0), ("float", "vy", 0),
                                        ("float", "vz", 0), ("float", "yaw", 0)],
    "vehicle_attitude_setpoint": [("uint64_t", "timestamp", 0), ("float", "q_d", 4),
                                  ("float", "thrust_body", 3)],
    "vehicle_rates_setpoint": [("uint64_t", "timestamp", 0), ("float", "roll", 0),
                               ("float", "pitch", 0), ("float", "yaw", 0),
                               ("float", "thrust_body", 3)],
    "vehicle_torque_setpoint": [("uint64_t", "timestamp", 0), ("float", "xyz", 3)],
    "vehicle_thrust_setpoint": [("uint64_t", "timestamp", 0), ("float", "xyz", 3)],
    "actuator_motors": [("uint64_t", "timestamp", 0), ("float", "control", 4)],
    "sensor_combined": [("uint64_t", "timestamp", 0), ("float", "gyro_rad", 3),
                        ("float", "accelerometer_m_s2", 3)],
}


class ULogWriter:
    """Writes a ULog: the definitions (:meth:`info`, :meth:`topic`), then the subscriptions
    (written by the first :meth:`data` / :meth:`interleaved`: a ULog's definitions section ends
    at its first A message), then data."""

    def __init__(self, path: str | Path, start_us: int = 0) -> None:
        self.f: IO[bytes] = open(path, "wb")  # noqa: SIM115
        self.f.write(MAGIC + b"\x01" + struct.pack("<Q", start_us))
        self.ids: dict[str, int] = {}
        self.formats: dict[str, list[tuple[str, str, int]]] = {}
        self._subscribed = False

    def _msg(self, kind: bytes, payload: bytes) -> None:
        self.f.write(struct.pack("<HB", len(payload), kind[0]) + payload)

    def info(self, key: str, value: str) -> None:
        k = f"char[{len(value)}] {key}".encode()
        self._msg(b"I", bytes([len(k)]) + k + value.encode())

    def topic(self, name: str, fields: list[tuple[str, str, int]] | None = None) -> None:
        fields = fields or TOPICS[name]
        spec = ";".join(f"{t}[{n}] {f}" if n else f"{t} {f}" for t, f, n in fields) + ";"
        self._msg(b"F", f"{name}:{spec}".encode())
        self.formats[name] = fields
        self.ids[name] = len(self.ids)

    def _subscribe(self) -> None:
        if self._subscribed:
            return
        self._subscribed = True
        for name, i in self.ids.items():
            self._msg(b"A", struct.pack("<BH", 0, i) + name.encode())

    def dtype(self, name: str) -> np.dtype:
        return np.dtype([(f, _NUMPY[t], (n,)) if n else (f, _NUMPY[t])
                         for t, f, n in self.formats[name]])

    def data(self, name: str, rows: np.ndarray) -> None:
        """Write the records ``rows`` (of :meth:`dtype`) of one topic, one D message each."""
        self._subscribe()
        head = struct.pack("<HBH", rows.dtype.itemsize + 2, ord("D"), self.ids[name])
        raw = rows.tobytes()
        n = rows.dtype.itemsize
        self.f.write(b"".join(head + raw[i * n:(i + 1) * n] for i in range(len(rows))))

    def interleaved(self, topics: Mapping[str, np.ndarray]) -> None:
        """All topics' records, ordered by timestamp (as PX4's logger writes them)."""
        self._subscribe()
        items = [(int(r["timestamp"]), name, r) for name, rows in topics.items()
                 for r in rows]
        items.sort(key=lambda x: x[0])
        out = []
        for _, name, r in items:
            out.append(struct.pack("<HBH", r.dtype.itemsize + 2, ord("D"), self.ids[name])
                       + r.tobytes())
        self.f.write(b"".join(out))

    def log(self, t_us: int, text: str, level: int = 6) -> None:
        self._subscribe()
        self._msg(b"L", struct.pack("<BQ", 48 + level, t_us) + text.encode())

    def sync(self) -> None:
        self._msg(b"S", SYNC)

    def close(self) -> None:
        self.f.close()


#: The synthetic flight (times in s): disarmed in AUTO.LOITER, armed at ARM_S, OFFBOARD from
#: OFFBOARD_S to LAND_S, AUTO.LAND, disarmed at DISARM_S; the position setpoint is published
#: only in OFFBOARD (as PX4's position controller does).
ARM_S, OFFBOARD_S, LAND_S, DISARM_S, END_S = 2.0, 4.0, 14.0, 16.0, 18.0
RATE_HZ = 100.0
#: Known errors (estimate - setpoint), constant: position ENU (m), roll/pitch/yaw (rad), body
#: rates FLU (rad/s).
E_POS = (0.05, -0.02, 0.1)
E_ATT = (0.02, -0.03, 0.04)
E_RATE = (0.1, 0.2, -0.05)
MOTOR_HZ, MOTOR_AMPLITUDE = 30.0, 0.05
STEP_AT_S, STEP_M, TAU_S = 8.0, 1.0, 0.3
#: The vehicle's boot time (us) at the log's start and first record.
START_US = 1_000_000


def flight_rows(w: ULogWriter, start_us: int = 1_000_000) -> dict[str, np.ndarray]:
    """The records of :func:`write_flight`'s topics."""
    t = np.arange(0.0, END_S, 1.0 / RATE_HZ)
    us = (start_us + np.round(t * 1e6)).astype(np.uint64)
    n = len(t)
    out: dict[str, np.ndarray] = {}

    def rec(name: str, k: int | None = None) -> np.ndarray:
        return np.zeros(n if k is None else k, dtype=w.dtype(name))

    st_t = np.arange(0.0, END_S, 0.5)
    s = rec("vehicle_status", len(st_t))
    s["timestamp"] = (start_us + st_t * 1e6).astype(np.uint64)
    armed = (st_t >= ARM_S) & (st_t < DISARM_S)
    s["arming_state"] = np.where(armed, 2, 1)
    s["nav_state"] = np.where((st_t >= OFFBOARD_S) & (st_t < LAND_S), 14,
                              np.where(st_t >= LAND_S, 18, 4))
    s["system_type"], s["system_id"], s["component_id"] = 2, 1, 1
    out["vehicle_status"] = s
    # the reference (ENU): a slow circle, and a first-order step in z at STEP_AT_S
    ref = np.stack([np.cos(0.2 * t), np.sin(0.2 * t), 2.0 + STEP_M * (t >= STEP_AT_S)], 1)
    resp = np.where(t >= STEP_AT_S, -STEP_M * np.exp(-(t - STEP_AT_S) / TAU_S) * (
        t >= STEP_AT_S), 0.0)
    est = ref + np.asarray(E_POS)
    est[:, 2] += resp  # z lags the step: a first-order response with time constant TAU_S
    lp = rec("vehicle_local_position")
    lp["timestamp"] = us
    for k, c in enumerate("xyz"):
        lp[c] = [frames.enu_to_ned(tuple(p))[k] for p in est]  # type: ignore[arg-type]
    out["vehicle_local_position"] = lp
    sp = rec("vehicle_local_position_setpoint")
    sp["timestamp"] = us
    for k, c in enumerate("xyz"):
        sp[c] = [frames.enu_to_ned(tuple(p))[k] for p in ref]  # type: ignore[arg-type]
    sp["vx"] = sp["vy"] = sp["vz"] = np.nan
    sp["yaw"] = np.nan
    out["vehicle_local_position_setpoint"] = sp[(t >= OFFBOARD_S) & (t < LAND_S)]
    att_ref = np.stack([0.1 * np.sin(t), 0.05 * np.cos(t), 0.3 + 0.0 * t], 1)
    att = att_ref + np.asarray(E_ATT)
    a = rec("vehicle_attitude")
    a["timestamp"] = us
    a["q"] = [frames.quat_enu_to_ned(frames.quat_from_euler(tuple(e))) for e in att]
    out["vehicle_attitude"] = a
    asp = rec("vehicle_attitude_setpoint")
    asp["timestamp"] = us
    asp["q_d"] = [frames.quat_enu_to_ned(frames.quat_from_euler(tuple(e))) for e in att_ref]
    asp["thrust_body"] = [(0.0, 0.0, -0.5)] * n
    out["vehicle_attitude_setpoint"] = asp
    w_ref = np.stack([0.3 * np.sin(2 * t), -0.2 * np.cos(t), 0.1 + 0.0 * t], 1)
    w_est = w_ref + np.asarray(E_RATE)
    av = rec("vehicle_angular_velocity")
    av["timestamp"] = us
    av["xyz"] = [frames.flu_to_frd(tuple(v)) for v in w_est]
    out["vehicle_angular_velocity"] = av
    rs = rec("vehicle_rates_setpoint")
    rs["timestamp"] = us
    frd = np.asarray([frames.flu_to_frd(tuple(v)) for v in w_ref])
    rs["roll"], rs["pitch"], rs["yaw"] = frd[:, 0], frd[:, 1], frd[:, 2]
    rs["thrust_body"] = [(0.0, 0.0, -0.5)] * n
    out["vehicle_rates_setpoint"] = rs
    tq = rec("vehicle_torque_setpoint")
    tq["timestamp"] = us
    tq["xyz"] = np.stack([0.01 * np.sin(2 * np.pi * 1.0 * t)] * 3, 1)
    out["vehicle_torque_setpoint"] = tq
    th = rec("vehicle_thrust_setpoint")
    th["timestamp"] = us
    th["xyz"] = [(0.0, 0.0, -0.5)] * n
    out["vehicle_thrust_setpoint"] = th
    m = rec("actuator_motors")
    m["timestamp"] = us
    m["control"] = np.stack([0.5 + MOTOR_AMPLITUDE * np.sin(2 * np.pi * MOTOR_HZ * t)] * 3
                            + [np.full(n, 1.0)], 1)  # motor 4 at its upper limit throughout
    out["actuator_motors"] = m
    return out


def write_flight(path: str | Path, extra_topics: bool = False) -> dict[str, np.ndarray]:
    """A PX4 flight at :data:`RATE_HZ`: the reference is a slow circle with a 1 m step in z at
    :data:`STEP_AT_S` (z follows it as a first-order lag of :data:`TAU_S`), every estimate is the
    setpoint plus the constants :data:`E_POS`, :data:`E_ATT`, :data:`E_RATE`; motors 1-3 carry
    a :data:`MOTOR_HZ` sine of :data:`MOTOR_AMPLITUDE`, motor 4 sits at 1.0. Returns the rows."""
    w = ULogWriter(path, START_US)
    w.info("sys_name", "PX4")
    w.info("ver_hw", "SYNTHETIC")
    for name in TOPICS:
        if name != "sensor_combined" or extra_topics:
            w.topic(name)
    rows = flight_rows(w, START_US)
    w.log(START_US + int(ARM_S * 1e6), "[commander] Armed by external command")
    w.interleaved(rows)
    w.close()
    return rows
