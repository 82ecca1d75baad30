"""ArduCopter's parameters as this SITL plays them: the schema of ``params/ardupilot.yaml``
(:class:`ArduCopterParams`), the table PARAM_* reads and writes (:class:`ArduParamTable`, values
as floats of the declared MAV_PARAM_TYPE, no hash) and what they make of the shared loops'
configuration (:func:`sitl_config`)."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from smc_offboard.core.params import PARAMS_DIR, VehicleParams, load, px4_param
from smc_offboard.core.params_check import ParamError
from smc_sitl.config import VEHICLE_PARAM_NAMES, SitlConfig, _set_path, param_entries

# MAV_PARAM_TYPE ArduPilot declares (AP_Int8 / AP_Int16 / AP_Int32 / AP_Float)
INT8, INT16, INT32, REAL32 = 2, 4, 6, 9


def _p(name: str, unit: str, lo: float, hi: float, ptype: int, doc: str = "",
       writable: bool = True) -> Any:
    """A schema field exposed as ArduPilot parameter ``name`` of MAV_PARAM_TYPE ``ptype``."""
    meta = px4_param(name, unit, lo, hi, writable=writable, doc=doc).metadata
    return field(metadata={**meta, "ptype": ptype})


@dataclass(frozen=True)
class Guided:
    options: int = _p("GUID_OPTIONS", "", 0, 65535, INT32, "bit 3 (8): thrust is thrust")
    timeout_s: float = _p("GUID_TIMEOUT", "s", 0.1, 5.0, REAL32)


@dataclass(frozen=True)
class WPNav:
    speed_cm_s: float = _p("WPNAV_SPEED", "cm/s", 10.0, 2000.0, REAL32)
    speed_up_cm_s: float = _p("WPNAV_SPEED_UP", "cm/s", 10.0, 1000.0, REAL32)
    speed_dn_cm_s: float = _p("WPNAV_SPEED_DN", "cm/s", 10.0, 500.0, REAL32)
    radius_cm: float = _p("WPNAV_RADIUS", "cm", 5.0, 1000.0, REAL32)


@dataclass(frozen=True)
class Pilot:
    speed_up_cm_s: int = _p("PILOT_SPEED_UP", "cm/s", 50, 500, INT16)
    speed_dn_cm_s: int = _p("PILOT_SPEED_DN", "cm/s", 0, 500, INT16, "0: PILOT_SPEED_UP")


@dataclass(frozen=True)
class Land:
    speed_cm_s: int = _p("LAND_SPEED", "cm/s", 30, 200, INT16)
    speed_high_cm_s: int = _p("LAND_SPEED_HIGH", "cm/s", 0, 500, INT16, "0: WPNAV_SPEED_DN")
    alt_low_cm: int = _p("LAND_ALT_LOW", "cm", 100, 10000, INT16)


@dataclass(frozen=True)
class Rtl:
    alt_cm: int = _p("RTL_ALT", "cm", 30, 300000, INT32)
    alt_final_cm: int = _p("RTL_ALT_FINAL", "cm", 0, 1000, INT16)
    loit_time_ms: int = _p("RTL_LOIT_TIME", "ms", 0, 60000, INT32)
    speed_cm_s: int = _p("RTL_SPEED", "cm/s", 0, 2000, INT16, "0: WPNAV_SPEED")


@dataclass(frozen=True)
class Arming:
    disarm_delay_s: int = _p("DISARM_DELAY", "s", 0, 127, INT8, "0 off")
    spool_time_s: float = _p("MOT_SPOOL_TIME", "s", 0.0, 2.0, REAL32)


@dataclass(frozen=True)
class Frame:
    angle_max_cdeg: int = _p("ANGLE_MAX", "cdeg", 1000, 8000, INT16)
    frame_class: int = _p("FRAME_CLASS", "", 0, 15, INT8, writable=False)
    frame_type: int = _p("FRAME_TYPE", "", 0, 18, INT8, writable=False)
    sysid: int = _p("MAV_SYSID", "", 1, 255, INT16, writable=False)


@dataclass(frozen=True)
class Ekf:
    boot_s: float = _p("SIM_BOOT_S", "s", 0.0, 60.0, REAL32, writable=False)
    origin_s: float = _p("SIM_EKF_ORIGIN_S", "s", 0.0, 600.0, REAL32)
    warmup_s: float = _p("SIM_EKF_WARMUP_S", "s", 0.0, 600.0, REAL32)


def _hz(name: str) -> Any:
    return _p(name, "Hz", 0, 50, INT16)


@dataclass(frozen=True)
class StreamGroups:
    """One link's stream-group rates (``GCS_MAVLINK_Parameters``), Hz."""

    raw_sens: int = _hz("RAW_SENS")
    ext_stat: int = _hz("EXT_STAT")
    rc_chan: int = _hz("RC_CHAN")
    raw_ctrl: int = _hz("RAW_CTRL")
    position: int = _hz("POSITION")
    extra1: int = _hz("EXTRA1")
    extra2: int = _hz("EXTRA2")
    extra3: int = _hz("EXTRA3")
    params: int = _hz("PARAMS")
    adsb: int = _hz("ADSB")


@dataclass(frozen=True)
class Streams:
    mav1: StreamGroups = field(metadata={"param_prefix": "MAV1_"})
    mav2: StreamGroups = field(metadata={"param_prefix": "MAV2_"})
    mav3: StreamGroups = field(metadata={"param_prefix": "MAV3_"})


@dataclass(frozen=True)
class ArduCopterParams:
    """The schema of ``params/ardupilot.yaml``: ArduCopter's parameters this SITL implements."""

    guided: Guided
    wpnav: WPNav
    pilot: Pilot
    land: Land
    rtl: Rtl
    arming: Arming
    frame: Frame
    ekf: Ekf
    streams: Streams


def load_ardupilot(params_dir: Path = PARAMS_DIR) -> ArduCopterParams:
    """``params_dir/ardupilot.yaml`` through the validated loader."""
    return load(params_dir / "ardupilot.yaml", ArduCopterParams)


#: The attitude controller's switches ArduPilot declares AP_Int8.
ATC_INT8 = frozenset({"ATC_RATE_FF_ENAB", "ATC_ANGLE_BOOST"})


class ArduParamTable:
    """ArduCopter's parameter table: ``params/ardupilot.yaml`` (:class:`ArduCopterParams`),
    the attitude controller's ATC_* / MOT_* (when its gains carry parameter names), the
    vehicle constants ``SIM_*`` (read-only) and the counters. Values go out as floats of the
    declared type (:func:`smc_sitl.mavlink_encode.encode_param_value_cast`)."""

    def __init__(self, ap: ArduCopterParams, vehicle: VehicleParams, counters: dict[str, int],
                 atc_gains: Any = None) -> None:
        self.ap = ap
        self.atc_gains = atc_gains
        self._vehicle = vehicle
        self.counters = counters
        self._entries = {e.name: e for e in param_entries(ArduCopterParams)}
        self._types = {e.name: _ptype(ArduCopterParams, e.path) for e in self._entries.values()}
        self._atc = ({} if atc_gains is None or not dataclasses.is_dataclass(atc_gains) else
                     {e.name: e for e in param_entries(type(atc_gains))
                      if e.name not in self._entries})
        self._names = (list(self._entries) + list(self._atc) + list(VEHICLE_PARAM_NAMES.values())
                       + list(counters))

    def names(self) -> list[str]:
        return self._names

    def is_int(self, name: str) -> bool:
        return self.param_type(name) != REAL32

    def param_type(self, name: str) -> int:
        if name in self._types:
            return self._types[name]
        e = self._atc.get(name)
        if e is not None:
            return INT8 if name in ATC_INT8 else INT32 if e.is_int else REAL32
        return INT32 if name in self.counters else REAL32

    def get(self, name: str) -> float | int | None:
        e = self._entries.get(name)
        if e is not None:
            return _walk(self.ap, e.path)  # type: ignore[no-any-return]
        e = self._atc.get(name)
        if e is not None:
            return _walk(self.atc_gains, e.path)  # type: ignore[no-any-return]
        for fname, pname in VEHICLE_PARAM_NAMES.items():
            if pname == name:
                return getattr(self._vehicle, fname)  # type: ignore[no-any-return]
        return self.counters.get(name)

    def set(self, name: str, value: float) -> str | None:
        """Apply ``name = value`` (an integer type takes the rounded value, as ArduPilot casts
        it); None on success, else why not (read-only, not finite, outside the loader's
        bounds)."""
        table, obj = ((self._entries, "ap") if name in self._entries else
                      (self._atc, "atc_gains") if name in self._atc else (None, ""))
        if table is None:
            return f"{name}: unknown or read-only parameter"
        e = table[name]
        if not e.writable:
            return f"{name}: read-only parameter"
        if not math.isfinite(value):
            return f"{name}: value must be finite"
        new: float | int = int(round(value)) if e.is_int else float(value)
        try:
            setattr(self, obj, _set_path(getattr(self, obj), e.path, new, f"PARAM_SET {name}"))
        except ParamError as exc:
            return str(exc)
        return None


def _walk(obj: Any, path: Sequence[str]) -> Any:
    for k in path:
        obj = getattr(obj, k)
    return obj


def _ptype(cls: type, path: Sequence[str]) -> int:
    for k in path[:-1]:
        cls = {f.name: f.type for f in dataclasses.fields(cls)}[k]  # type: ignore[assignment]
        if isinstance(cls, str):
            cls = globals()[cls]
    f = {f.name: f for f in dataclasses.fields(cls)}[path[-1]]
    return int(f.metadata.get("ptype", REAL32))


def sitl_config(cfg: SitlConfig, ap: ArduCopterParams) -> SitlConfig:
    """The shared loops' configuration with ArduCopter's values: climb / descent limits
    WPNAV_SPEED_UP / DN, horizontal WPNAV_SPEED, lean ANGLE_MAX, take-off climb WPNAV_SPEED_UP,
    LAND_SPEED, the auto-disarm DISARM_DELAY (after landing and after arming alike), the
    system id MAV_SYSID."""
    pos = dataclasses.replace(cfg.position, z_vel_max_up_m_s=ap.wpnav.speed_up_cm_s / 100.0,
                              z_vel_max_dn_m_s=ap.wpnav.speed_dn_cm_s / 100.0,
                              xy_vel_max_m_s=ap.wpnav.speed_cm_s / 100.0,
                              tilt_max_deg=ap.frame.angle_max_cdeg / 100.0)
    delay = float(ap.arming.disarm_delay_s)
    com = dataclasses.replace(cfg.commander, disarm_land_s=delay, disarm_preflight_s=delay,
                              takeoff_speed_m_s=ap.wpnav.speed_up_cm_s / 100.0,
                              land_speed_m_s=ap.land.speed_cm_s / 100.0)
    link = dataclasses.replace(cfg.link, system_id=ap.frame.sysid)
    return dataclasses.replace(cfg, position=pos, commander=com, link=link)
