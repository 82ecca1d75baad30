"""SITL parameters: the schema of ``params/sitl.yaml`` and the MAVLink parameter table from it.

Fields declared with :func:`~smc_offboard.core.params.px4_param` carry a PX4-style parameter name;
:func:`param_entries` walks the schema and turns exactly those into the PARAM_* table, with the
loader's own bounds, so a PARAM_SET is validated like a YAML key
(:func:`smc_offboard.core.params.replace_checked`). The inner-loop gains (``attitude``: MC_*,
``position``: MPC_*) are the schema of the ``px4_cascade`` controller,
:class:`~smc_offboard.core.params.PX4CascadeGains`, read from ``params/gains/px4_cascade.yaml``.
Vehicle constants are listed read-only (``SIM_*``), from
:class:`~smc_offboard.core.params.VehicleParams`.
"""

from __future__ import annotations

import dataclasses
import math
import zlib
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal, get_type_hints

from smc_offboard.core.params import (
    PARAMS_DIR,
    AttitudeGains,
    PositionGains,
    PX4CascadeGains,
    VehicleParams,
    load,
    load_gains,
    px4_param,
    replace_checked,
)
from smc_offboard.core.params_check import ParamError, spec


@dataclass(frozen=True)
class Rates:
    plant_rate_hz: float = px4_param("SIM_RATE", "Hz", 50.0, 10000.0, writable=False)
    inner_loop_decimation: int = px4_param("SIM_CTRL_DEC", "", 1, 20, writable=False)
    lockstep_steps: int = px4_param("SIM_LS_STEPS", "", 1, 1000,
                                    doc="plant steps per accepted setpoint in lockstep")
    rt_spin_us: float = px4_param("SIM_RT_SPIN", "us", 0.0, 1e5, writable=False,
                                  doc="real time: poll (busy) this long before each deadline")
    lockstep_spin_us: float = px4_param("SIM_LS_SPIN", "us", 0.0, 1e5, writable=False,
                                        doc="lockstep: poll (busy) this long for the next setpoint "
                                            "before sleeping")
    idle_pace_s: float = px4_param("SIM_IDLE_PACE", "s", 0.0, 0.1, writable=False,
                                   doc="real time, disarmed on the ground: sleep, and run the "
                                       "steps due in bursts this far apart")
    lockstep_stall_s: float = px4_param("SIM_LS_STALL_T", "s", 0.0, 600.0, lo_open=True,
                                        doc="lockstep, armed: the stepping client counts as "
                                            "gone (real time, so the failsafes act) after this "
                                            "long without any message from it (wall s)")

    @property
    def dt_s(self) -> float:
        return 1.0 / self.plant_rate_hz

    @property
    def dt_us(self) -> int:
        return int(round(1e6 / self.plant_rate_hz))


@dataclass(frozen=True)
class Offboard:
    loss_timeout_s: float = px4_param("COM_OF_LOSS_T", "s", 0.0, 60.0, lo_open=True)
    loss_action: int = px4_param("COM_OBL_ACT", "", 0, 2, doc="0 land, 1 hold, 2 return")


@dataclass(frozen=True)
class Commander:
    disarm_land_s: float = px4_param("COM_DISARM_LAND", "s", 0.0, 20.0)
    disarm_preflight_s: float = px4_param("COM_DISARM_PRFLT", "s", 0.0, 100.0, doc="0 off")
    takeoff_alt_m: float = px4_param("MIS_TAKEOFF_ALT", "m", 0.0, 100.0, lo_open=True)
    takeoff_speed_m_s: float = px4_param("MPC_TKO_SPEED", "m/s", 0.0, 5.0, lo_open=True)
    land_speed_m_s: float = px4_param("MPC_LAND_SPEED", "m/s", 0.0, 5.0, lo_open=True)
    arm_max_tilt_deg: float = px4_param("COM_ARM_IMU_ANG", "deg", 0.0, 180.0, lo_open=True)


@dataclass(frozen=True)
class Home:
    lat_deg: float = px4_param("SIM_HOME_LAT", "deg", -90.0, 90.0, writable=False)
    lon_deg: float = px4_param("SIM_HOME_LON", "deg", -180.0, 180.0, writable=False)
    alt_m: float = px4_param("SIM_HOME_ALT", "m", -500.0, 10000.0, writable=False)
    spawn_yaw_ned_rad: float = px4_param("SIM_SPAWN_YAW", "rad", -math.pi, math.pi, writable=False)


@dataclass(frozen=True)
class Battery:
    voltage_v: float = px4_param("SIM_BAT_V", "V", 0.0, 60.0, lo_open=True)
    capacity_mah: float = px4_param("SIM_BAT_CAP", "mAh", 0.0, 1e6, lo_open=True)
    drain_a_per_n: float = px4_param("SIM_BAT_DRAIN", "A/N", 0.0, 100.0)


@dataclass(frozen=True)
class LinkConfig:
    gcs_port: int = field(metadata=spec("", 0, 65535))
    gcs_remote_port: int = field(metadata=spec("", 1, 65535))
    api_port: int = field(metadata=spec("", 0, 65535))
    api_remote_port: int = field(metadata=spec("", 1, 65535))
    idle_heartbeat_s: float = field(metadata=spec("s", 0.0, 10.0, lo_open=True))
    system_id: int = px4_param("MAV_SYS_ID", "", 1, 255, writable=False)
    component_id: int = px4_param("MAV_COMP_ID", "", 1, 255, writable=False)


@dataclass(frozen=True)
class AutopilotConfig:
    """Which autopilot the SITL is (``--autopilot``, ``--px4-version`` override)."""

    px4_version: int = px4_param("SIM_PX4_VER", "", 113, 115, writable=False,
                                 doc="PX4 release played: 113, 114 or 115 (1.13 ... 1.15)")
    #: The autopilot played (``--autopilot``): px4 or ardupilot (ArduCopter's parameters are
    #: in ``params/ardupilot.yaml``, :mod:`smc_sitl.personalities.ardupilot`).
    name: Literal["px4", "ardupilot"] = field(default="px4", metadata=spec(""))

    @property
    def px4_release(self) -> str:
        return f"{self.px4_version // 100}.{self.px4_version % 100}"


def _hz(suffix: str) -> Any:
    """A stream-rate field; its parameter is the link's prefix + ``suffix`` (SR_GCS_ATT)."""
    return px4_param(suffix, "Hz", 0.0, 10000.0)


@dataclass(frozen=True)
class StreamRates:
    """Default stream rate (Hz, 0 = off) of each telemetry message on one link."""

    attitude: float = _hz("ATT")
    attitude_quaternion: float = _hz("ATT_Q")
    local_position_ned: float = _hz("LPOS")
    attitude_target: float = _hz("ATT_TGT")
    servo_output_raw: float = _hz("SERVO")
    sys_status: float = _hz("SYS_STAT")
    extended_sys_state: float = _hz("EXT_STAT")
    battery_status: float = _hz("BATTERY")
    highres_imu: float = _hz("IMU")
    odometry: float = _hz("ODOM")
    global_position_int: float = _hz("GPOS")
    home_position: float = _hz("HOME")
    system_time: float = _hz("SYS_TIME")
    gps_raw_int: float = _hz("GPS")
    vfr_hud: float = _hz("VFR")
    estimator_status: float = _hz("EST")
    altitude: float = _hz("ALT")
    position_target_local_ned: float = _hz("POS_TGT")
    #: ACTUATOR_CONTROL_TARGET group 0 (PX4 1.13's actuator_controls_0): off unless a client
    #: asks (``smc-offboard --identify``); optional in ``params/sitl.yaml``.
    actuator_control_target: float = field(default=0.0, metadata=_hz("ACT_CTL").metadata)

    def as_dict(self) -> dict[str, float]:
        return {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}


@dataclass(frozen=True)
class Streams:
    """Per-link defaults: ``gcs`` for the GCS link and ``--out`` links, ``api`` for the API
    link; a PARAM_SET of ``SR_<LINK>_<MSG>`` changes the default and the current rate."""

    gcs: StreamRates = field(metadata={"param_prefix": "SR_GCS_"})
    api: StreamRates = field(metadata={"param_prefix": "SR_API_"})


@dataclass(frozen=True)
class SitlFile:
    """The schema of ``params/sitl.yaml`` itself: :class:`SitlConfig` less the inner-loop
    gains, which live in ``params/gains/px4_cascade.yaml``."""

    rates: Rates
    offboard: Offboard
    commander: Commander
    home: Home
    battery: Battery
    link: LinkConfig
    streams: Streams
    autopilot: AutopilotConfig


@dataclass(frozen=True)
class SitlConfig:
    """Everything the SITL runs on; the field order is the parameter table's order."""

    rates: Rates
    offboard: Offboard
    commander: Commander
    home: Home
    attitude: AttitudeGains
    position: PositionGains
    battery: Battery
    link: LinkConfig
    streams: Streams
    autopilot: AutopilotConfig

    @property
    def cascade(self) -> PX4CascadeGains:
        """The inner-loop gains as the ``px4_cascade`` controller takes them."""
        return PX4CascadeGains(self.attitude, self.position)


def load_sitl(params_dir: Path = PARAMS_DIR) -> SitlConfig:
    """``params_dir/sitl.yaml`` plus ``params_dir/gains/px4_cascade.yaml``, each validated by
    :func:`smc_offboard.core.params.load` (an error names its file and key)."""
    site = load(params_dir / "sitl.yaml", SitlFile)
    gains: PX4CascadeGains = load_gains("px4_cascade", params_dir)
    return SitlConfig(**{f.name: getattr(site, f.name) for f in dataclasses.fields(SitlFile)},
                      attitude=gains.attitude, position=gains.position)


# --------------------------------------------------------------------------------------------
# MAVLink parameter table
# --------------------------------------------------------------------------------------------
#: Vehicle constants shown read-only in the table.
VEHICLE_PARAM_NAMES = {
    "mass_kg": "SIM_MASS", "arm_length_m": "SIM_ARM_L", "thrust_coeff_n_s2": "SIM_KT",
    "drag_coeff_nm_s2": "SIM_KD", "ixx_kg_m2": "SIM_IXX", "iyy_kg_m2": "SIM_IYY",
    "izz_kg_m2": "SIM_IZZ", "omega_max_rad_s": "SIM_OMEGA_MAX",
    "motor_time_constant_s": "SIM_MOTOR_TAU",
}


@dataclass(frozen=True, slots=True)
class ParamEntry:
    """One row of the table: name, where it lives, type and bounds."""

    name: str
    path: tuple[str, ...]
    is_int: bool
    writable: bool
    lo: float | None
    hi: float | None
    lo_open: bool
    unit: str


def param_entries(cls: type = SitlConfig, prefix: tuple[str, ...] = (),
                  name_prefix: str = "") -> list[ParamEntry]:
    """Every field of the schema with a parameter name, depth first, in declaration order."""
    out: list[ParamEntry] = []
    hints = get_type_hints(cls)
    for f in dataclasses.fields(cls):
        tp = hints[f.name]
        if dataclasses.is_dataclass(tp):
            out += param_entries(tp, (*prefix, f.name),  # type: ignore[arg-type]
                                 name_prefix + f.metadata.get("param_prefix", ""))
        elif "param" in f.metadata:
            m = f.metadata
            name = name_prefix + m["param"]
            assert len(name) <= 16, name
            out.append(ParamEntry(name, (*prefix, f.name), tp is int, m["writable"],
                                  m["lo"], m["hi"], m["lo_open"], m["unit"]))
    return out


def _set_path(obj: Any, path: tuple[str, ...], value: float | int, source: str) -> Any:
    if len(path) == 1:
        return replace_checked(obj, {path[0]: value}, source)
    sub = _set_path(getattr(obj, path[0]), path[1:], value, source)
    return dataclasses.replace(obj, **{path[0]: sub})


class ParamTable:
    """The PARAM_* view of a :class:`SitlConfig`, read-only vehicle constants, the
    personality's extra parameters (``extras``, values held here) and counters.

    ``config`` is replaced (never mutated) by a successful :meth:`set`; ``hidden`` names of the
    schema are not shown (a release that has no such parameter).
    """

    def __init__(self, config: SitlConfig, vehicle: VehicleParams,
                 counters: dict[str, int] | None = None, extras: Sequence[Any] = (),
                 hidden: frozenset[str] = frozenset()) -> None:
        self.config = config
        self._vehicle = vehicle
        self.counters = counters if counters is not None else {}
        self._entries = [e for e in param_entries() if e.name not in hidden]
        self._by_name = {e.name: e for e in self._entries}
        self._extras = {x.name: x for x in extras}
        self.extra_values: dict[str, float | int] = {
            x.name: (int(x.default) if x.is_int else float(x.default)) for x in extras}
        self._names: list[str] = ([e.name for e in self._entries]
                                  + list(VEHICLE_PARAM_NAMES.values()) + list(self._extras)
                                  + list(self.counters))

    def names(self) -> list[str]:
        return self._names

    def is_int(self, name: str) -> bool:
        e = self._by_name.get(name)
        x = self._extras.get(name)
        return name in self.counters or (e is not None and e.is_int) or (
            x is not None and x.is_int)

    def get(self, name: str) -> float | int | None:
        """The value of ``name``, None if there is no such parameter."""
        e = self._by_name.get(name)
        if e is not None:
            obj: Any = self.config
            for k in e.path:
                obj = getattr(obj, k)
            return obj  # type: ignore[no-any-return]
        if name in self.extra_values:
            return self.extra_values[name]
        for fname, pname in VEHICLE_PARAM_NAMES.items():
            if pname == name:
                return getattr(self._vehicle, fname)  # type: ignore[no-any-return]
        return self.counters.get(name)

    def set(self, name: str, value: float) -> str | None:
        """Apply ``name = value``; returns None on success, else why it was refused."""
        x = self._extras.get(name)
        if x is not None:
            return self._set_extra(x, value)
        e = self._by_name.get(name)
        if e is None:
            return f"{name}: unknown or read-only parameter"
        if not e.writable:
            return f"{name}: read-only parameter"
        if not math.isfinite(value):
            return f"{name}: value must be finite"
        new: float | int = value
        if e.is_int:
            if value != int(value):
                return f"{name}: value must be an integer"
            new = int(value)
        try:
            self.config = _set_path(self.config, e.path, new, f"PARAM_SET {name}")
        except ParamError as exc:
            return str(exc)
        return None

    def _set_extra(self, x: Any, value: float) -> str | None:
        if not x.writable:
            return f"{x.name}: read-only parameter"
        if not math.isfinite(value):
            return f"{x.name}: value must be finite"
        if x.is_int and value != int(value):
            return f"{x.name}: value must be an integer"
        if (x.lo is not None and value < x.lo) or (x.hi is not None and value > x.hi):
            return f"{x.name}: {value:g} outside [{x.lo:g}, {x.hi:g}]"
        self.extra_values[x.name] = int(value) if x.is_int else float(value)
        return None

    def hash(self) -> int:
        """A CRC-32 of every name and value (PX4's ``param_hash_check``: what QGC compares
        with its cache to skip the download)."""
        crc = 0
        for name in self._names:
            if name in self.counters:
                continue  # counters change by themselves; they are not configuration
            v = self.get(name)
            crc = zlib.crc32(f"{name}={v!r};".encode(), crc)
        return crc
