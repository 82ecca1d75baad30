"""The schema of ``params/conditions/*.yaml``: what a real vehicle meets that the paper's world
does not, as data (conventions: "conditions are data, applied at the edges").

A condition file may start from another with ``base: NAME``: the base file is read first and the
keys given here replace its keys (mapping by mapping). Every number is checked by the one
loader (:func:`smc_offboard.core.params.load`'s rules): a negative sigma or latency, a loss
fraction of 1 or a mismatch that makes the plant impossible (mass factor <= 0) names the file
and the key.
All fields default to zero, so ``ideal.yaml`` is the paper's exact, instantaneous world.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

from smc_offboard.conditions.replay import ReplayError, load_series
from smc_offboard.core.params import PARAMS_DIR, Vec3
from smc_offboard.core.params_check import ParamError, Where, build, num, read_yaml

_ZERO3 = (0.0, 0.0, 0.0)


def _vec(unit: str, hi: float, doc: str = "") -> Any:
    return num(unit, 0.0, hi, default=_ZERO3, doc=doc)


@dataclass(frozen=True)
class ReplayConditions:
    """A recorded flight's estimate error, added to the truth (:mod:`.replay`): ``series`` a
    CSV of ``smc_offboard.logs.estimate_logs.replay_series`` (relative to the conditions file,
    else to the params' or the shipped ``params/conditions``), aligned at the take-off
    (``takeoff``) or the first state (``start``). Empty: no replay."""

    series: str = ""
    align: Literal["takeoff", "start"] = "takeoff"


@dataclass(frozen=True)
class EstimateConditions:
    """The state estimate a controller sees (an EKF2 / EKF3 output): per-axis white noise, a
    bias that random-walks (with ``bias_time_constant_s`` > 0 a first-order Gauss-Markov walk,
    stationary std ``walk * sqrt(tau / 2)``: the slow, correlated error EKF logs show against
    ground truth), a constant offset (the signed mean error of a log, e.g. a velocity that
    disagrees with its own position) and the estimator's own lag (a pure delay of the truth).
    Position and velocity errors are independent, so the estimated velocity is not the
    derivative of the estimated position, as in the real EKFs' logs. ``replay`` adds one
    recorded flight's error on top (the file that asks for it zeroes the random parts)."""

    pos_sigma_m: Vec3 = _vec("m", 10.0, "ENU x, y, z")
    vel_sigma_m_s: Vec3 = _vec("m/s", 10.0, "ENU")
    att_sigma_rad: Vec3 = _vec("rad", 1.0, "roll, pitch, yaw")
    rate_sigma_rad_s: Vec3 = _vec("rad/s", 10.0, "FLU body rates")
    pos_bias_walk_m_sqrt_s: Vec3 = _vec("m/sqrt(s)", 10.0, "bias std grows as walk*sqrt(t)")
    vel_bias_walk_m_s_sqrt_s: Vec3 = _vec("m/s/sqrt(s)", 10.0)
    att_bias_walk_rad_sqrt_s: Vec3 = _vec("rad/sqrt(s)", 1.0)
    rate_bias_walk_rad_s_sqrt_s: Vec3 = _vec("rad/s/sqrt(s)", 1.0)
    bias_time_constant_s: float = num("s", 0.0, 1e4, default=0.0, doc="0: pure random walk")
    bias_order: int = num("", 1, 2, default=1, doc="2: the walk through two first-order "
                          "stages (a smooth error, as an EKF's output predictor gives)")
    pos_offset_m: Vec3 = num("m", -10.0, 10.0, default=_ZERO3, doc="constant, ENU")
    vel_offset_m_s: Vec3 = num("m/s", -5.0, 5.0, default=_ZERO3, doc="constant, ENU")
    att_offset_rad: Vec3 = num("rad", -0.5, 0.5, default=_ZERO3, doc="roll, pitch, yaw")
    lag_s: float = num("s", 0.0, 1.0, default=0.0)
    replay: ReplayConditions = field(default_factory=ReplayConditions)


@dataclass(frozen=True)
class LinkConditions:
    """The MAVLink link between autopilot and companion: one-way latency = fixed + U(0, jitter),
    each message lost with probability ``loss_fraction`` (both directions)."""

    telemetry_latency_s: float = num("s", 0.0, 1.0, default=0.0)
    telemetry_jitter_s: float = num("s", 0.0, 1.0, default=0.0)
    setpoint_latency_s: float = num("s", 0.0, 1.0, default=0.0)
    setpoint_jitter_s: float = num("s", 0.0, 1.0, default=0.0)
    loss_fraction: float = num("", 0.0, 0.5, default=0.0)


@dataclass(frozen=True)
class TurbulenceConditions:
    """Dryden turbulence of MIL-F-8785C, low-altitude form: intensity and scale lengths from
    ``w20_m_s`` (the wind speed at 20 ft that names light / moderate / severe) and the altitude;
    ``none`` leaves the steady wind alone."""

    model: Literal["none", "dryden"] = "none"
    w20_m_s: float = num("m/s", 0.0, 50.0, default=0.0)
    altitude_m: float = num("m", 0.0, 300.0, lo_open=True, default=2.5)


@dataclass(frozen=True)
class WindConditions:
    """Steady wind plus turbulence, acting on the vehicle through rotor (momentum) drag:
    a body-frame specific force ``-k (v_air)`` on the x and y body axes."""

    mean_enu_m_s: Vec3 = num("m/s", -50.0, 50.0, default=_ZERO3)
    turbulence: TurbulenceConditions = field(default_factory=TurbulenceConditions)
    rotor_drag_1_s: float = num("1/s", 0.0, 10.0, default=0.0)


@dataclass(frozen=True)
class MotorConditions:
    """The real motors against the controller's model: a first-order lag (0 keeps the vehicle
    file's), and thrust / drag coefficient errors as fractions (b_real = b (1 + e))."""

    time_constant_s: float = num("s", 0.0, 1.0, default=0.0)
    thrust_coeff_error: float = num("", -0.5, 0.5, default=0.0)
    drag_coeff_error: float = num("", -0.5, 0.5, default=0.0)


@dataclass(frozen=True)
class MismatchConditions:
    """The plant against the controller's model: mass and inertia as fractions (m_real = m (1 +
    e)), and the centre of gravity displaced from the rotor plane's centre (FLU body, m)."""

    mass_fraction: float = num("", -0.9, 5.0, default=0.0)
    inertia_fraction: Vec3 = num("", -0.9, 5.0, default=_ZERO3)
    cog_offset_flu_m: Vec3 = num("m", -0.5, 0.5, default=_ZERO3)


@dataclass(frozen=True)
class BatteryConditions:
    """Thrust (and torque) at a given command scale with the battery: ``start`` at t = 0,
    falling linearly by ``drop_per_min`` (rotor thrust at fixed throttle goes with V^2)."""

    thrust_scale_start: float = num("", 0.0, 1.5, lo_open=True, default=1.0)
    thrust_scale_drop_per_min: float = num("1/min", 0.0, 0.5, default=0.0)


@dataclass(frozen=True)
class Conditions:
    """One named set of realistic conditions (``params/conditions/NAME.yaml``)."""

    name: str
    description: str = ""
    seed: int = num("", 0, 2**32 - 1, default=0)
    estimate: EstimateConditions = field(default_factory=EstimateConditions)
    link: LinkConditions = field(default_factory=LinkConditions)
    wind: WindConditions = field(default_factory=WindConditions)
    motors: MotorConditions = field(default_factory=MotorConditions)
    mismatch: MismatchConditions = field(default_factory=MismatchConditions)
    battery: BatteryConditions = field(default_factory=BatteryConditions)

    @property
    def ideal(self) -> bool:
        """True when nothing differs from the paper's world (every field at its default)."""
        return dataclasses.replace(self, name="", description="", seed=0) == Conditions("")


IDEAL = Conditions("ideal", "the paper's world: exact state, no latency, no wind, exact model")


def conditions_dir(params_dir: Path = PARAMS_DIR) -> Path:
    return params_dir / "conditions"


def known_conditions(params_dir: Path = PARAMS_DIR) -> list[str]:
    return sorted(p.stem for p in conditions_dir(params_dir).glob("*.yaml"))


def condition_path(name_or_path: str, params_dir: Path = PARAMS_DIR) -> Path:
    """``windy`` -> ``params/conditions/windy.yaml``; a path ending in .yaml is taken as is."""
    p = Path(name_or_path)
    if p.suffix in (".yaml", ".yml"):
        return p
    path = conditions_dir(params_dir) / f"{name_or_path}.yaml"
    if not path.is_file():
        known = ", ".join(known_conditions(params_dir)) or "none"
        raise ParamError(f"unknown conditions {name_or_path!r} (known: {known}; or a .yaml "
                         f"path)")
    return path


def _merge(base: dict[str, Any], over: dict[str, Any]) -> dict[str, Any]:
    out = dict(base)
    for k, v in over.items():
        out[k] = _merge(out[k], v) if isinstance(v, dict) and isinstance(out.get(k), dict) else v
    return out


def _raw(path: Path, params_dir: Path, seen: tuple[Path, ...]) -> dict[str, Any]:
    raw = read_yaml(path)
    if raw is None:
        raise ParamError(f"{path}: file is empty")
    if not isinstance(raw, dict):
        raise ParamError(f"{path}: expected a mapping, got {raw!r}")
    base = raw.pop("base", None)
    if base is None:
        return raw
    if not isinstance(base, str):
        raise ParamError(f"{path}: base: expected a condition name, got {base!r}")
    try:
        base_path = condition_path(base, params_dir)
    except ParamError as exc:
        raise ParamError(f"{path}: base: {exc}") from exc
    if base_path.resolve() in seen:
        raise ParamError(f"{path}: base: {base!r} includes itself")
    parent = _raw(base_path, params_dir, (*seen, base_path.resolve()))
    parent.pop("description", None)
    return _merge(parent, raw)


def load_conditions(name_or_path: str, params_dir: Path = PARAMS_DIR) -> Conditions:
    """The validated :class:`Conditions` of a name under ``params/conditions`` or a file."""
    path = condition_path(name_or_path, params_dir)
    raw = _raw(path, params_dir, (path.resolve(),))
    raw.setdefault("name", path.stem)
    c = build(Conditions, raw, Where(str(path)))
    if c.estimate.replay.series:
        replay = dataclasses.replace(c.estimate.replay,
                                     series=_replay_path(c.estimate.replay.series, path,
                                                         params_dir))
        c = dataclasses.replace(c, estimate=dataclasses.replace(c.estimate, replay=replay))
    return c


def _replay_path(series: str, path: Path, params_dir: Path) -> str:
    """The replay series' absolute path, checked readable; a ParamError naming the key."""
    where = Where(str(path)).key("estimate").key("replay").key("series")
    looked = list(dict.fromkeys(d / series for d in (path.parent, conditions_dir(params_dir),
                                                     conditions_dir())))
    found = next((p for p in looked if p.is_file()), None)
    if found is None:
        dirs = ", ".join(str(p.parent) for p in looked)
        raise where.error(f"no such file {series!r} (looked in {dirs})")
    try:
        load_series(str(found.resolve()))
    except ReplayError as exc:
        raise where.error(str(exc)) from exc
    return str(found.resolve())
