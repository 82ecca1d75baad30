"""ArduPilot DataFlash (``.bin``) into a :class:`~smc_offboard.logs.reader.RawLog`, through
pymavlink's DFReader.

DFReader indexes the file (the offset of every message, per type, and the FMT table); the
message types used here are then unpacked in one numpy pass per type with DFReader's own struct
formats and multipliers (``tests/logs/test_dataflash.py`` pins the values to DFReader's
``recv_match``). The series (paper frames, SI units):

* attitude, attitude_target: ANG (loop rate) or ATT: Roll, Pitch, Yaw / DesRoll, DesPitch,
  DesYaw (deg, NED);
* body_rates, rate_target, actuator_control: RATE R, P, Y / RDes, PDes, YDes (deg/s, FRD) /
  ROut, POut, YOut, AOut;
* local_position: XKF1 (core 0) PN, PE, PD, VN, VE, VD, else PSCN/PSCE/PSCD; position_target:
  PSCN/PSCE/PSCD TPN, TPE, TPD, TVN, TVE, TVD (only while the position controller runs);
* altitude: CTUN DAlt, Alt, ThO; servo_output, motors: RCOU C1..C8 (us), the motors over
  MOT_PWM_MIN..MAX;
* mixer_thrust (:data:`MIXER_THRUST`, DataFlash only): the collective the mixer applied, MOTB
  ThrOut times ArduPilot's compensation gain (:func:`compensation_gain`).

Modes (MODE ModeNum) and arming (ARM, EV 10/11) become synthetic HEARTBEATs, MSG becomes
STATUSTEXT. Times: ``t`` is TimeUS minus the first TimeUS, ``boot_s`` TimeUS itself.
"""

from __future__ import annotations

import contextlib
import io
import re
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from smc_offboard.logs import frames_np, states
from smc_offboard.logs.reader import (
    MOTOR_COLUMNS,
    SERIES_COLUMNS,
    RawLog,
    Series,
    StatusText,
    mot_pwm_range,
)

HEAD = b"\xa3\x95"
FMT_TYPE = 0x80
MAV_AUTOPILOT_ARDUPILOTMEGA = 3
EV_ARMED, EV_DISARMED = 10, 11
#: ArduCopter FRAME_CLASS -> (MAV_TYPE, motors).
FRAME_CLASSES = {1: (2, 4), 2: (13, 6), 3: (14, 8), 4: (14, 8), 5: (13, 6), 7: (15, 3),
                 11: (3, 2), 12: (2, 2), 13: (4, 2), 14: (29, 12), 15: (4, 4), 16: (35, 10)}
#: MAV_TYPE of the vehicles that are not copters, from the firmware string.
FIRMWARE_TYPES = (("Plane", 1), ("Rover", 10), ("Sub", 12), ("Antenna", 5), ("Blimp", 7))
_NP = {"b": "i1", "B": "u1", "h": "i2", "H": "u2", "i": "i4", "I": "u4", "f": "f4", "d": "f8",
       "q": "i8", "Q": "u8", "e": "f2", "s": "S"}
_TOKEN = re.compile(r"(\d*)([a-zA-Z])")
Progress = Callable[[int], None]


#: The kind of the applied collective (column ``thrust``, total rotor thrust over full thrust;
#: also ``avg_max``, MOTB ThrAvMx, and ``gain``, the compensation gain: the mixer's state).
MIXER_THRUST = "mixer_thrust"
#: ISA troposphere: sea-level temperature (K), lapse rate (K/m) and the density's exponent
#: g / (R L) - 1 (ArduPilot's AP_Baro_atmosphere.cpp, the 1976 standard atmosphere).
ISA_T0_K, ISA_LAPSE_K_M, ISA_DENSITY_EXP = 288.15, 0.0065, 4.25588


class NotDataFlash(Exception):
    """DFReader found no DataFlash message in the file."""


def _dtype(fmt: Any) -> np.dtype:
    """The numpy record of a DFFormat's ``msg_struct`` (little-endian, packed)."""
    fields: list[Any] = []
    tokens = _TOKEN.findall(fmt.msg_struct.lstrip("<"))
    for col, (count, ch) in zip(fmt.columns, tokens):
        if ch == "s":
            fields.append((col, f"S{count}"))
        else:
            base = _NP[ch]
            fields.append((col, f"<{base}" if not count else (f"<{base}", int(count))))
    return np.dtype(fields)


class _Index:
    """DFReader's index of a file and numpy views of its message types."""

    def __init__(self, path: Path, progress: Progress | None) -> None:
        from pymavlink import DFReader

        chatter = io.StringIO()
        cb = None if progress is None else (lambda pct: progress(int(pct)))
        with contextlib.redirect_stdout(chatter), contextlib.redirect_stderr(chatter):
            self.f = DFReader.DFReader_binary(str(path), zero_time_base=True,
                                              progress_callback=cb)
        self.buf = np.frombuffer(self.f.data_map, dtype=np.uint8)
        self.size = int(self.f.data_len)
        self.ids: dict[str, int] = dict(self.f.name_to_id)

    def offsets(self, mtype: int) -> np.ndarray:
        fmt = self.f.formats.get(mtype)
        if fmt is None:
            return np.zeros(0, dtype=np.int64)
        offs = np.asarray(self.f.offsets[mtype], dtype=np.int64)
        return offs[offs + fmt.len <= self.size]

    def decode(self, name: str) -> dict[str, np.ndarray] | None:
        """The columns of message type ``name`` (multipliers applied), None if absent."""
        mtype = self.ids.get(name)
        if mtype is None:
            return None
        fmt = self.f.formats[mtype]
        offs = self.offsets(mtype)
        if not len(offs):
            return None
        dt = _dtype(fmt)
        body = self.buf[offs[:, None] + 3 + np.arange(dt.itemsize)]
        rec = np.ascontiguousarray(body).view(dt).reshape(-1)
        out: dict[str, np.ndarray] = {}
        for i, col in enumerate(fmt.columns):
            v = rec[col]
            mult = fmt.msg_mults[i]
            if v.dtype.kind == "S":
                out[col] = v
            elif mult is not None:
                out[col] = v.astype(float) / (1.0 / mult) if 0.0 < mult < 1.0 else v * mult
            else:
                out[col] = v
        return out

    def close(self) -> None:
        self.buf = np.zeros(0, dtype=np.uint8)  # release the view of DFReader's mmap
        self.f.close()


def _text(b: bytes) -> str:
    return b.split(b"\x00", 1)[0].decode("utf-8", "replace")


def _structure_checks(ix: _Index) -> tuple[str | None, str | None, int]:
    """(stopped, corrupt, end of the last complete message): an incomplete message at the end,
    and stretches of bytes between messages that no message claims."""
    offs, lens = [], []
    for mtype, fmt in ix.f.formats.items():
        o = ix.offsets(mtype)
        offs.append(o)
        lens.append(np.full(len(o), fmt.len))
    o = np.concatenate(offs) if offs else np.zeros(0, dtype=np.int64)
    ln = np.concatenate(lens) if lens else np.zeros(0, dtype=np.int64)
    order = np.argsort(o)
    o, ln = o[order], ln[order]
    if not len(o):
        return None, None, 0
    ends = o + ln
    gaps = o[1:] - ends[:-1]
    bad = np.flatnonzero(gaps > 0)
    corrupt = None
    if o[0] > 0 or len(bad):
        n_bytes = int(o[0] + gaps[bad].sum())
        first = 0 if o[0] > 0 else int(ends[bad[0]])
        corrupt = (f"{len(bad) + (o[0] > 0)} corrupted stretches ({n_bytes:,} bytes) skipped, "
                   f"the first at byte {first:,} of {ix.size:,}")
    end = int(ends[-1])
    stopped = None
    if end < ix.size:
        tail = bytes(ix.buf[end:end + 2])
        what = ("an incomplete message" if HEAD.startswith(tail) or tail == HEAD
                else f"{ix.size - end:,} bytes that are no message")
        stopped = f"truncated: {what} at byte {end:,} of {ix.size:,}"
    return stopped, corrupt, end


def _armed_records(ix: _Index, t_of: Callable[[np.ndarray], np.ndarray]) -> tuple[
        np.ndarray, np.ndarray]:
    """(t, armed) at each arming event (ARM ArmState, EV 10/11)."""
    ts, vals = [], []
    arm = ix.decode("ARM")
    if arm is not None:
        ts.append(t_of(arm["TimeUS"]))
        vals.append(arm["ArmState"].astype(bool))
    ev = ix.decode("EV")
    if ev is not None:
        m = np.isin(ev["Id"], (EV_ARMED, EV_DISARMED))
        ts.append(t_of(ev["TimeUS"][m]))
        vals.append(ev["Id"][m] == EV_ARMED)
    if not ts:
        return np.zeros(0), np.zeros(0, dtype=bool)
    t, a = np.concatenate(ts), np.concatenate(vals)
    order = np.argsort(t, kind="stable")
    return t[order], a[order]


def _vehicle_type(firmware: str | None, params: dict[str, float]) -> tuple[int, int]:
    for word, mav_type in FIRMWARE_TYPES:
        if firmware and word in firmware:
            return mav_type, 0
    return FRAME_CLASSES.get(int(params.get("FRAME_CLASS", 1)), (2, 4))


def _heartbeats(raw: RawLog, ix: _Index, t_of: Callable[[np.ndarray], np.ndarray],
                mav_type: int) -> None:
    mode = ix.decode("MODE")
    t_arm, armed = _armed_records(ix, t_of)
    t_mode = t_of(mode["TimeUS"]) if mode is not None else np.zeros(0)
    modes = mode["ModeNum"].astype(np.int64) if mode is not None else np.zeros(0, np.int64)
    if not len(t_mode) and not len(t_arm):
        return
    t = np.union1d(np.union1d(t_mode, t_arm), [0.0])
    armed0 = bool(not armed[0]) if len(armed) else False  # the first event changes the state
    ia = np.searchsorted(t_arm, t, side="right") - 1
    a = np.where(ia >= 0, armed[np.clip(ia, 0, None)] if len(armed) else armed0, armed0)
    im = np.searchsorted(t_mode, t, side="right") - 1
    m = modes[np.clip(im, 0, None)] if len(modes) else np.zeros(len(t), np.int64)
    raw.heartbeats = states.heartbeats(t, a.astype(bool), m, raw.duration_s,
                                       autopilot=MAV_AUTOPILOT_ARDUPILOTMEGA, mav_type=mav_type)


def _put(series: dict[str, Series], kind: str, time_us: np.ndarray, t0_us: int,
         cols: dict[str, np.ndarray]) -> None:
    boot = time_us.astype(np.int64) * 1e-6
    full = {c: np.asarray(cols.get(c, np.full(len(boot), np.nan)), dtype=float)
            for c in SERIES_COLUMNS[kind]}
    series[kind] = Series(boot - t0_us * 1e-6, np.full(len(boot), 257), boot, full)


def _attitude_and_rates(ix: _Index, series: dict[str, Series], t0: int,
                        names: dict[str, str]) -> None:
    ang, att = ix.decode("ANG"), ix.decode("ATT")
    src_name = "ANG" if ang is not None and (att is None or len(ang["TimeUS"]) >= len(
        att["TimeUS"])) else "ATT"
    a = ang if src_name == "ANG" else att
    rate = ix.decode("RATE")
    if a is not None:
        n = len(a["TimeUS"])
        deg = {k: np.radians(a[k].astype(float)) for k in ("Roll", "Pitch", "Yaw", "DesRoll",
                                                           "DesPitch", "DesYaw")}
        phi, theta, psi = frames_np.euler_ned_to_enu(deg["Roll"], deg["Pitch"], deg["Yaw"])
        p = q = r = np.full(n, np.nan)
        if rate is not None:
            tr, ta = rate["TimeUS"].astype(float), a["TimeUS"].astype(float)
            frd = [np.interp(ta, tr, np.radians(rate[k].astype(float))) for k in "RPY"]
            p, q, r = frames_np.frd_to_flu(*frd)
        _put(series, "attitude", a["TimeUS"], t0, {"phi": phi, "theta": theta, "psi": psi,
                                                    "p": p, "q": q, "r": r})
        dphi, dtheta, dpsi = frames_np.euler_ned_to_enu(deg["DesRoll"], deg["DesPitch"],
                                                        deg["DesYaw"])
        _put(series, "attitude_target", a["TimeUS"], t0, {"phi": dphi, "theta": dtheta,
                                                           "psi": dpsi})
        names["attitude"] = src_name
        names["attitude_target"] = f"{src_name} DesRoll/DesPitch/DesYaw"
    if rate is not None:
        rad = {k: np.radians(rate[k].astype(float)) for k in ("R", "P", "Y", "RDes", "PDes",
                                                             "YDes")}
        p, q, r = frames_np.frd_to_flu(rad["R"], rad["P"], rad["Y"])
        _put(series, "body_rates", rate["TimeUS"], t0, {"p": p, "q": q, "r": r})
        p, q, r = frames_np.frd_to_flu(rad["RDes"], rad["PDes"], rad["YDes"])
        _put(series, "rate_target", rate["TimeUS"], t0, {"p": p, "q": q, "r": r})
        roll, pitch, yaw = frames_np.frd_to_flu(*(rate[k].astype(float) for k in (
            "ROut", "POut", "YOut")))
        thr = rate["AOut"].astype(float) if "AOut" in rate else None
        _put(series, "actuator_control", rate["TimeUS"], t0,
             {"roll": roll, "pitch": pitch, "yaw": yaw,
              **({"throttle": thr} if thr is not None else {})})
        names.update(rate_target="RATE RDes/PDes/YDes", body_rates="RATE R/P/Y",
                     actuator_control="RATE ROut/POut/YOut/AOut")


def _psc(ix: _Index) -> dict[str, np.ndarray] | None:
    """PSCN, PSCE, PSCD joined on TimeUS (NED)."""
    parts = [ix.decode(n) for n in ("PSCN", "PSCE", "PSCD")]
    if any(p is None for p in parts):
        return None
    tn, te, td = (p["TimeUS"] for p in parts)  # type: ignore[index]
    common = np.intersect1d(np.intersect1d(tn, te), td)
    out: dict[str, np.ndarray] = {"TimeUS": common}
    for p, ax in zip(parts, "NED"):
        assert p is not None
        idx = np.searchsorted(p["TimeUS"], common)
        for k in (f"TP{ax}", f"P{ax}", f"TV{ax}", f"V{ax}"):
            if k in p:
                out[k] = p[k].astype(float)[idx]
    return out


def _position(ix: _Index, series: dict[str, Series], t0: int, names: dict[str, str]) -> None:
    psc = _psc(ix)
    ekf = ix.decode("XKF1") or ix.decode("NKF1")
    if ekf is not None:
        core0 = ekf["C"] == 0 if "C" in ekf else np.ones(len(ekf["TimeUS"]), bool)
        e = {k: ekf[k][core0].astype(float) for k in ("PN", "PE", "PD", "VN", "VE", "VD")}
        x, y, z = frames_np.ned_to_enu(e["PN"], e["PE"], e["PD"])
        vx, vy, vz = frames_np.ned_to_enu(e["VN"], e["VE"], e["VD"])
        _put(series, "local_position", ekf["TimeUS"][core0], t0,
             {"x": x, "y": y, "z": z, "vx": vx, "vy": vy, "vz": vz})
        names["local_position"] = "XKF1" if "XKF1" in ix.ids else "NKF1"
    elif psc is not None:
        x, y, z = frames_np.ned_to_enu(psc["PN"], psc["PE"], psc["PD"])
        vx, vy, vz = frames_np.ned_to_enu(psc["VN"], psc["VE"], psc["VD"])
        _put(series, "local_position", psc["TimeUS"], t0,
             {"x": x, "y": y, "z": z, "vx": vx, "vy": vy, "vz": vz})
        names["local_position"] = "PSCN/PSCE/PSCD"
    if psc is not None:
        x, y, z = frames_np.ned_to_enu(psc["TPN"], psc["TPE"], psc["TPD"])
        vx, vy, vz = frames_np.ned_to_enu(psc["TVN"], psc["TVE"], psc["TVD"])
        _put(series, "position_target", psc["TimeUS"], t0,
             {"x_ref": x, "y_ref": y, "z_ref": z, "vx_ref": vx, "vy_ref": vy, "vz_ref": vz})
        names["position_target"] = "PSCN/PSCE/PSCD"
    ctun = ix.decode("CTUN")
    if ctun is not None:
        _put(series, "altitude", ctun["TimeUS"], t0, {
            "alt_ref": ctun["DAlt"].astype(float), "alt": ctun["Alt"].astype(float),
            "thrust": ctun["ThO"].astype(float)})


def _outputs(ix: _Index, series: dict[str, Series], t0: int, names: dict[str, str],
             params: dict[str, float], n_motors: int) -> None:
    rcou = ix.decode("RCOU")
    if rcou is None:
        return
    us = {f"servo{i}_us": rcou[f"C{i}"].astype(float) if f"C{i}" in rcou else None
          for i in range(1, 9)}
    _put(series, "servo_output", rcou["TimeUS"], t0, {k: v for k, v in us.items()
                                                       if v is not None})
    lo, hi = mot_pwm_range(params)
    motors = {}
    for i, c in enumerate(MOTOR_COLUMNS[:n_motors], start=1):
        v = us.get(f"servo{i}_us")
        if v is not None:
            motors[c] = (v - lo) / (hi - lo)
    _put(series, "motors", rcou["TimeUS"], t0, motors)
    names.update(servo_output="RCOU", motors=f"RCOU C1..C{n_motors} over MOT_PWM "
                                             f"{lo:g}..{hi:g} us")


def compensation_gain(lift_max: np.ndarray, alt_amsl_m: np.ndarray | None) -> np.ndarray:
    """AP_MotorsMulticopter::get_compensation_gain: 1 / lift_max (battery sag), times 1 / the
    air density ratio rho / rho_0 when it is within 0.3..1.5 (clamped to 0.5..1.25), rho / rho_0
    = (1 - L h / T_0)^4.256 at the baro's altitude h AMSL (ISA). The mixer's output ThrOut
    times this gain is each motor's mean thrust over its full thrust (output_armed_stabilizing:
    thrust_rpyt_out = throttle_thrust_best_rpy + thr_adj + rpy terms that sum to zero)."""
    gain = np.where(lift_max > 0.0, 1.0 / np.where(lift_max > 0.0, lift_max, 1.0), 1.0)
    if alt_amsl_m is None:
        return gain
    ratio = (1.0 - ISA_LAPSE_K_M * alt_amsl_m / ISA_T0_K) ** ISA_DENSITY_EXP
    ok = (ratio > 0.3) & (ratio < 1.5)
    return np.where(ok, gain / np.clip(ratio, 0.5, 1.25), gain)


def _mixer_thrust(ix: _Index, series: dict[str, Series], t0: int,
                  names: dict[str, str]) -> None:
    motb, baro = ix.decode("MOTB"), ix.decode("BARO")
    if motb is None or "ThrOut" not in motb or "LiftMax" not in motb:
        return
    tm = motb["TimeUS"].astype(np.int64)
    alt = None
    if baro is not None and "AltAMSL" in baro:
        own = baro["I"] == 0 if "I" in baro else np.ones(len(baro["TimeUS"]), bool)
        tb = baro["TimeUS"][own].astype(float)
        if len(tb) >= 2:
            alt = np.interp(tm.astype(float), tb, baro["AltAMSL"][own].astype(float))
    gain = compensation_gain(motb["LiftMax"].astype(float), alt)
    boot = tm * 1e-6
    series[MIXER_THRUST] = Series(boot - t0 * 1e-6, np.full(len(boot), 257), boot,
                                  {"thrust": motb["ThrOut"].astype(float) * gain, "gain": gain,
                                   "avg_max": motb["ThrAvMx"].astype(float) if "ThrAvMx" in
                                   motb else np.full(len(boot), np.nan)})
    names[MIXER_THRUST] = ("MOTB ThrOut x compensation gain (1 / LiftMax" + (
        ", 1 / ISA density ratio at BARO AltAMSL)" if alt is not None else ")"))


def _empty_series() -> dict[str, Series]:
    e = np.zeros(0)
    return {k: Series(e, e.astype(int), e, {c: e for c in cols})
            for k, cols in SERIES_COLUMNS.items()}


def read_dataflash(path: str | Path, progress: Progress | None = None) -> RawLog:
    """Read a DataFlash log; raises :class:`NotDataFlash` when DFReader finds no message."""
    path = Path(path)
    raw = RawLog(path, path.stat().st_size, format="dataflash")
    try:
        ix = _Index(path, progress)
    except Exception as exc:  # DFReader raises plain Exceptions on a bad FMT table
        raise NotDataFlash(f"not a readable DataFlash log ({type(exc).__name__}: {exc})") from exc
    try:
        return _fill(raw, ix)
    finally:
        ix.close()


def _fill(raw: RawLog, ix: _Index) -> RawLog:
    stopped, corrupt, _ = _structure_checks(ix)
    times: dict[str, np.ndarray] = {}
    t_min = None
    for name, mtype in ix.ids.items():
        fmt = ix.f.formats[mtype]
        offs = ix.offsets(mtype)
        raw.counts[name] = len(offs)
        if len(offs) and fmt.columns and fmt.columns[0] == "TimeUS":
            us = ix.buf[offs[:, None] + 3 + np.arange(8)]
            tus = np.ascontiguousarray(us).view("<u8").reshape(-1).astype(np.int64)
            times[name] = tus
            t_min = int(tus.min()) if t_min is None else min(t_min, int(tus.min()))
    raw.counts = {k: v for k, v in raw.counts.items() if v}
    if not raw.counts or t_min is None:
        raise NotDataFlash("no DataFlash message with a TimeUS found")
    t0 = t_min
    raw.msg_times = {k: (v - t0) * 1e-6 for k, v in times.items()}
    raw.duration_s = max(float(v.max()) for v in raw.msg_times.values())

    def t_of(us: np.ndarray) -> np.ndarray:
        return (us.astype(np.int64) - t0) * 1e-6

    parm = ix.decode("PARM")
    if parm is not None:
        raw.params = {_text(n): float(v) for n, v in zip(parm["Name"], parm["Value"])}
    msg = ix.decode("MSG")
    texts = [] if msg is None else [_text(m) for m in msg["Message"]]
    ver = ix.decode("VER")
    fws = _text(ver["FWS"][0]) if ver is not None and "FWS" in ver else None
    raw.firmware = fws or next((x for x in texts if x.startswith("Ardu")), None)
    if msg is not None:
        raw.statustexts = [StatusText(float(t), 1, 1, 6, x) for t, x in zip(
            t_of(msg["TimeUS"]), texts)]
    mav_type, n_motors = _vehicle_type(raw.firmware, raw.params)
    _heartbeats(raw, ix, t_of, mav_type)
    series: dict[str, Series] = {}
    names = {"heartbeat": "MODE / ARM", "attitude": "ATT", "local_position": "XKF1"}
    _attitude_and_rates(ix, series, t0, names)
    _position(ix, series, t0, names)
    _outputs(ix, series, t0, names, raw.params, n_motors or 4)
    _mixer_thrust(ix, series, t0, names)
    raw.series = {**_empty_series(), **series}
    raw.names = names
    raw.corrupt = corrupt
    if stopped is not None:
        raw.stopped = f"{stopped}, after t = {raw.duration_s:.1f} s"
    return raw
