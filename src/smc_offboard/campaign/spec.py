"""The campaign spec (``params/campaigns/*.yaml``): what to fly, over which uncertainty.

A spec names scenarios, controllers, a condition set, ``samples``, a ``seed``, the success
``tolerance`` and ``parameters``: a distribution per target. A target is a path into one of
the objects a flight is built from:

* ``plant.FIELD``: the real vehicle only (the scenario's ``plant:`` overrides; the controller
  keeps the nominal model): mass, inertia, arm length, b, d, motor lag, ...
* ``vehicle.FIELD``: the vehicle file itself (the controller's model and the plant);
* ``scenario.PATH``: e.g. ``scenario.initial.pos_offset_enu_m[2]``,
  ``scenario.disturbances[*].amplitude`` (``[*]``: every element, none if empty);
* ``conditions.PATH``: e.g. ``conditions.wind.mean_enu_m_s[0]``, ``conditions.link.loss_fraction``;
  a three-vector in ENU also takes the polar components of its horizontal part,
  ``conditions.wind.mean_enu_m_s.speed`` and ``.from_deg`` (the compass bearing the wind comes
  from; :mod:`.targets`): a speed and a direction drawn, z kept;
* ``gains.CONTROLLER.PATH``, ``position_loop.FIELD``;
* ``control_rate_hz``: snapped to the nearest divisor of the plant rate, 1 / (Ts round(r Ts)).

Distributions (one key each): ``uniform: [low, high]``, ``normal: [mean, sigma]`` (redrawn
until the value is within the target's bounds), ``log_uniform: [low, high]`` (0 < low),
``choice: [v, ...]``. ``uniform: "±20 %"``, ``normal: "±20 %"``, ``uniform: "×0.5-×3"`` and
``log_uniform: "×0.5-×3"`` are relative: the drawn number is a factor of each target's nominal
value (U(0.8, 1.2), N(1, 0.2), U(0.5, 3), log-U(0.5, 3); ``x`` for ``×``, ``..`` for ``-``).
A bearing (``.from_deg``) takes an absolute distribution only.

A sample is fully determined by (seed, index): parameter ``p`` is drawn from numpy's Philox
keyed by ``SeedSequence([seed, index, crc32(p)])``, the conditions' noise seed from
``SeedSequence([seed, index])``. Sample ``i`` flies scenario ``scenarios[i % len]``, with every
controller under every condition on the same draw (paired, so controllers meet the same
vehicles and the same noise).
"""

from __future__ import annotations

import dataclasses
import functools
import itertools
import math
import re
import zlib
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np

from smc_offboard.campaign.targets import Token, apply, apply_plant, show, tokens_of
from smc_offboard.conditions import Conditions, load_conditions
from smc_offboard.control import CONTROLLERS
from smc_offboard.core import params
from smc_offboard.core.params_check import ParamError, Where, build, num, read_yaml
from smc_offboard.sim.loop import EULER_RATE_SOURCES, decimation_for

DISTRIBUTIONS = ("uniform", "normal", "log_uniform", "choice")
ROOTS = ("plant", "vehicle", "scenario", "conditions", "gains", "position_loop",
         "control_rate_hz")
CAMPAIGNS_DIR = params.PARAMS_DIR / "campaigns"
#: Which samples share a chunk (part of a campaign directory's fingerprint): the samples sorted
#: by scenario and control rate (:func:`chunk_key`), ``chunk_size`` at a time within each
#: scenario, so that a chunk is one batch group (a chunk across two scenarios steps two) with
#: few, large control classes. A row depends on its sample only, so the layout changes no row.
CHUNK_LAYOUT = ("samples sorted by (scenario, control decimation, index), chunk_size at a time "
                "within each scenario")
_NUMBER = r"(\d+(?:\.\d*)?|\.\d+)"
_PERCENT = re.compile(rf"^\s*(?:±|\+-|\+/-)\s*{_NUMBER}\s*%\s*$")
_FACTORS = re.compile(rf"^\s*[×x]\s*{_NUMBER}\s*(?:-|–|\.\.)\s*[×x]\s*{_NUMBER}\s*$")


def _tol(unit: str) -> Any:
    return num(unit, 0.0, 1e6, lo_open=True, default=math.inf)


@dataclass(frozen=True)
class Tolerance:
    """Success: the flight stays bounded and each given RMSE is at most its limit."""

    x: float = _tol("m")
    y: float = _tol("m")
    z: float = _tol("m")
    phi: float = _tol("rad")
    theta: float = _tol("rad")
    psi: float = _tol("rad")

    def limits(self) -> dict[str, float]:
        return {k: v for k, v in dataclasses.asdict(self).items() if math.isfinite(v)}


@dataclass(frozen=True)
class CampaignSpec:
    """``params/campaigns/NAME.yaml`` as written (before the parameters are parsed)."""

    name: str
    scenarios: tuple[str, ...]
    controllers: tuple[str, ...]
    samples: int = num("", 1, 10_000_000)
    seed: int = num("", 0, 2**32 - 1)
    description: str = ""
    conditions: tuple[str, ...] = ("ideal",)
    tolerance: Tolerance = field(default_factory=Tolerance)
    actuator: Literal["ideal", "motors"] = "ideal"
    euler_rates: Literal["measured", "differentiated", "rebuilt"] = "measured"
    control_rate_hz: float = num("Hz", 0.0, 1e6, default=0.0, doc="0: the plant rate 1/Ts")
    duration_s: float = num("s", 0.0, 1e5, default=0.0, doc="fly only this long; 0: all")
    vehicle: str = ""  # a params/vehicles name or a file; "": params/vehicle.yaml
    chunk_size: int = num("", 1, 100_000, default=50, doc="samples per task and Parquet file")
    parameters: dict[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class Param:
    """One sampled parameter: its spec key, where it goes and how it is drawn."""

    name: str
    root: str
    controller: str
    tokens: tuple[Token, ...]
    dist: str
    args: tuple[float, ...]
    relative: bool = False

    def draw(self, rng: np.random.Generator) -> float:
        a = self.args
        if self.dist == "uniform":
            return float(rng.uniform(a[0], a[1]))
        if self.dist == "normal":
            return float(rng.normal(a[0], a[1]))
        if self.dist == "log_uniform":
            return float(math.exp(rng.uniform(math.log(a[0]), math.log(a[1]))))
        return float(a[int(rng.integers(len(a)))])

    def extremes(self) -> tuple[float, ...]:
        """Values that bound the support (checked against the targets at load)."""
        if self.dist == "choice":
            return self.args
        if self.dist == "normal":
            return (self.args[0],)
        return self.args[:2]


@dataclass(frozen=True)
class Plan:
    """A loaded, checked campaign: the nominal objects and the parsed parameters. Everything a
    worker needs (no file access there)."""

    spec: CampaignSpec
    source: str
    scenarios: tuple[params.Scenario, ...]
    vehicle: params.VehicleParams
    position_loop: params.PositionLoopParams
    gains: tuple[tuple[str, Any], ...]
    conditions: tuple[Conditions, ...]
    parameters: tuple[Param, ...]

    @property
    def n_chunks(self) -> int:
        return len(self.chunks)

    @functools.cached_property
    def chunks(self) -> tuple[tuple[int, ...], ...]:
        """Every chunk's samples, ascending (:data:`CHUNK_LAYOUT`): the samples sorted by
        :func:`chunk_key` (then index), cut every ``chunk_size`` and where the scenario
        changes."""
        size = self.spec.chunk_size
        keys = [chunk_key(self, i) for i in range(self.spec.samples)]
        order = sorted(range(self.spec.samples), key=lambda i: keys[i])
        out: list[tuple[int, ...]] = []
        for _, alike in itertools.groupby(order, key=lambda i: keys[i][0]):
            mine = list(alike)
            out += [tuple(sorted(mine[j:j + size])) for j in range(0, len(mine), size)]
        return tuple(out)

    def chunk(self, c: int) -> list[int]:
        """The samples of chunk ``c`` (:data:`CHUNK_LAYOUT`), ascending."""
        return list(self.chunks[c])


# --------------------------------------------------------------------------------------------
# Parsing
# --------------------------------------------------------------------------------------------
def _numbers(raw: Any, where: Where) -> tuple[float, ...]:
    if not isinstance(raw, list) or not raw or not all(
            isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)
            for v in raw):
        raise where.error(f"expected a list of numbers, got {raw!r}")
    return tuple(float(v) for v in raw)


def _relative(dist: str, arg: str, w: Where) -> tuple[float, ...]:
    """The factor distribution's arguments of a relative form: '±P %' or '×LOW-×HIGH'."""
    pct, rng = _PERCENT.match(arg), _FACTORS.match(arg)
    if pct and dist in ("uniform", "normal"):
        p = float(pct.group(1)) / 100.0
        if not 0.0 < p < 1.0 and dist == "uniform":
            raise w.error(f"±{100 * p:g} %: must be in (0, 100) %")
        return (1.0 - p, 1.0 + p) if dist == "uniform" else (1.0, p)
    if rng and dist in ("uniform", "log_uniform"):
        lo, hi = float(rng.group(1)), float(rng.group(2))
        if lo > hi:
            raise w.error(f"×{lo:g} > ×{hi:g}")
        if dist == "log_uniform" and lo <= 0:
            raise w.error(f"×{lo:g}: a log-uniform factor must be > 0")
        return (lo, hi)
    raise w.error(f"a relative form is '±P %' for uniform or normal, or '×LOW-×HIGH' for "
                  f"uniform or log_uniform, got {arg!r}")


def _distribution(raw: Any, where: Where) -> tuple[str, tuple[float, ...], bool]:
    if not isinstance(raw, dict) or len(raw) != 1 or next(iter(raw)) not in DISTRIBUTIONS:
        raise where.error(f"expected one of {', '.join(DISTRIBUTIONS)} (e.g. {{uniform: [0.8, "
                          f"1.2]}} or {{uniform: '±20 %'}}), got {raw!r}")
    dist, arg = next(iter(raw.items()))
    w = where.key(dist)
    if isinstance(arg, str):
        return dist, _relative(dist, arg, w), True
    args = _numbers(arg, w)
    if dist == "choice":
        return dist, args, False
    if len(args) != 2:
        raise w.error(f"expected [{'mean, sigma' if dist == 'normal' else 'low, high'}], "
                      f"got {arg!r}")
    if dist == "normal":
        if args[1] < 0:
            raise w.error(f"sigma must be >= 0, got {args[1]:g}")
    elif args[0] > args[1]:
        raise w.error(f"low {args[0]:g} > high {args[1]:g}")
    elif dist == "log_uniform" and args[0] <= 0:
        raise w.error(f"low must be > 0 for a log-uniform, got {args[0]:g}")
    return dist, args, False


def _param(name: str, raw: Any, spec: CampaignSpec, where: Where) -> Param:
    dist, args, relative = _distribution(raw, where)
    tokens = tokens_of(name, where)
    root, rest = str(tokens[0]), tokens[1:]
    if root not in ROOTS:
        raise where.error(f"unknown target {root!r} (one of {', '.join(ROOTS)})")
    controller = ""
    if root == "gains":
        if not rest or not isinstance(rest[0], str) or rest[0] not in spec.controllers:
            raise where.error("gains.CONTROLLER.PATH with a controller of the spec ("
                              f"{', '.join(spec.controllers)})")
        controller, rest = rest[0], rest[1:]
    if root == "control_rate_hz":
        if rest or relative:
            raise where.error("control_rate_hz takes an absolute distribution, no path")
    elif not rest:
        raise where.error(f"{root}: which field? ({root}.FIELD)")
    if root == "plant" and len(rest) != 1:
        raise where.error("plant.FIELD with a vehicle field (no index)")
    if rest and rest[-1] == "from_deg" and relative:
        raise where.error("a bearing (.from_deg) takes an absolute distribution")
    return Param(name, root, controller, rest, dist, args, relative)


def _plant_hz(sc: params.Scenario) -> float:
    return 1.0 / sc.ts_s


def snapped_decimation(sc: params.Scenario, rate_hz: float) -> int:
    """The decimation whose control rate is nearest ``rate_hz`` (``control_rate_hz`` draws)."""
    return max(1, round(_plant_hz(sc) / rate_hz))


def _check_param(plan: Plan, p: Param, value: float, where: Where) -> None:
    """Apply ``value`` to every nominal target of ``p``: the path exists, the value is valid."""
    if p.root == "control_rate_hz":
        for sc in plan.scenarios:
            if not 0.0 < value <= _plant_hz(sc):
                raise where.error(f"{value:g} Hz: must be in (0, {_plant_hz(sc):g}] (the plant "
                                  f"rate of {sc.name})")
        return
    if p.root == "plant":
        for sc in plan.scenarios:
            apply_plant(sc, plan.vehicle, p, value, where)
        return
    by_root: dict[str, list[Any]] = {
        "vehicle": [plan.vehicle], "scenario": list(plan.scenarios),
        "conditions": list(plan.conditions), "position_loop": [plan.position_loop],
        "gains": [g for c, g in plan.gains if c == p.controller]}
    targets = by_root[p.root]
    set_ = 0
    for t in targets:
        label = getattr(t, "name", "") if p.root in ("scenario", "conditions") else ""
        w = Where(where.file, where.path + (f" ({p.root} {label})" if label else ""))
        set_ += apply(t, p, value, w)[1]
    if not set_:
        raise where.error(f"sets nothing: {show(p.tokens)} is empty in every {p.root}")


def load_plan(path: str | Path, params_dir: Path = params.PARAMS_DIR) -> Plan:
    """Read, validate and resolve a campaign spec; every error is one :class:`ParamError`
    naming the file and the key."""
    p = Path(path)
    if not p.suffix and not p.exists() and (CAMPAIGNS_DIR / f"{p}.yaml").is_file():
        p = CAMPAIGNS_DIR / f"{p}.yaml"
    raw = read_yaml(p)
    if raw is None:
        raise ParamError(f"{p}: file is empty")
    where = Where(str(p))
    spec = build(CampaignSpec, raw, where)
    for key, values in (("scenarios", spec.scenarios), ("controllers", spec.controllers),
                        ("conditions", spec.conditions)):
        if not values:
            raise where.key(key).error("must not be empty")
        if len(set(values)) != len(values):
            raise where.key(key).error(f"listed twice: {values!r}")
    for i, c in enumerate(spec.controllers):
        if c not in CONTROLLERS:
            raise where.key("controllers").item(i).error(
                f"unknown controller {c!r} (one of {', '.join(CONTROLLERS)})")
    if spec.euler_rates not in EULER_RATE_SOURCES:  # pragma: no cover - the Literal checks
        raise where.key("euler_rates").error("unknown source")

    def loaded(key: str, fn: Callable[..., Any], *args: Any) -> Any:
        try:
            return fn(*args)
        except ParamError as exc:
            raise where.key(key).error(str(exc)) from None

    scenarios = tuple(loaded("scenarios", params.load_scenario, s, params_dir)
                      for s in spec.scenarios)
    vehicle = loaded("vehicle", params.load_vehicle, params_dir, spec.vehicle or None)
    for sc in scenarios:
        loaded("scenarios", params.plant_params, vehicle, sc)
    if spec.duration_s:
        scenarios = tuple(dataclasses.replace(sc, duration_s=min(sc.duration_s, spec.duration_s))
                          for sc in scenarios)
    plan = Plan(spec, str(p), scenarios, vehicle, params.load_position_loop(params_dir),
                tuple((c, params.load_gains(c, params_dir)) for c in spec.controllers),
                tuple(loaded("conditions", load_conditions, c, params_dir)
                      for c in spec.conditions), ())
    if spec.control_rate_hz:
        for sc in scenarios:
            loaded("control_rate_hz", decimation_for, sc, spec.control_rate_hz)
    parsed = []
    for name, dist in spec.parameters.items():
        w = where.key("parameters").key(str(name))
        prm = _param(str(name), dist, spec, w)
        for v in prm.extremes():
            _check_param(plan, prm, v, w)
        parsed.append(prm)
    plan = dataclasses.replace(plan, parameters=tuple(parsed))
    setups(plan, 0)  # cross-field checks (scenario, plant, mismatch) on a real sample
    return plan


# --------------------------------------------------------------------------------------------
# Samples
# --------------------------------------------------------------------------------------------
def _rng(*key: int) -> np.random.Generator:
    return np.random.Generator(np.random.Philox(np.random.SeedSequence(list(key))))


def conditions_seed(plan: Plan, index: int) -> int:
    """The noise seed of sample ``index`` (shared by its controllers and conditions)."""
    return int(np.random.SeedSequence([plan.spec.seed, index]).generate_state(1)[0])


def _value(plan: Plan, p: Param, index: int) -> float:
    """Parameter ``p`` of sample ``index`` (see :func:`draw`)."""
    rng = _rng(plan.spec.seed, index, zlib.crc32(p.name.encode()))
    for _ in range(1000):
        v = p.draw(rng)
        try:
            _check_param(plan, p, v, Where(plan.source, p.name))
            break
        except ParamError:
            if p.dist != "normal":
                raise
    else:
        raise ParamError(f"{plan.source}: parameters.{p.name}: 1000 draws outside the "
                         "target's bounds")
    if p.root == "control_rate_hz":
        sc = scenario_of(plan, index)
        v = _plant_hz(sc) / snapped_decimation(sc, v)
    return v


def draw(plan: Plan, index: int) -> dict[str, float]:
    """The parameter values of sample ``index`` (factors for relative forms; the effective
    rate for ``control_rate_hz``)."""
    return {p.name: _value(plan, p, index) for p in plan.parameters}


def chunk_key(plan: Plan, index: int) -> tuple[int, int]:
    """(scenario, control decimation of the nominal scenario) of sample ``index``: samples
    alike share a batch group and a control class (:data:`CHUNK_LAYOUT`)."""
    sc = scenario_of(plan, index)
    dec = (decimation_for(sc, plan.spec.control_rate_hz) if plan.spec.control_rate_hz else 1)
    for p in plan.parameters:
        if p.root == "control_rate_hz":
            dec = snapped_decimation(sc, _value(plan, p, index))
    return index % len(plan.scenarios), dec


def scenario_of(plan: Plan, index: int) -> params.Scenario:
    return plan.scenarios[index % len(plan.scenarios)]


@dataclass(frozen=True)
class Flight:
    """One row of a campaign: a sample flown by one controller under one condition."""

    sample: int
    scenario: str
    controller: str
    condition: str
    values: dict[str, float]
    setup: Any  # smc_offboard.batch.SimSetup


def setups(plan: Plan, index: int) -> list[Flight]:
    """Every flight of sample ``index``: its scenario x each controller x each condition."""
    from smc_offboard.batch import SimSetup

    values = draw(plan, index)
    sc = scenario_of(plan, index)
    vehicle, loop = plan.vehicle, plan.position_loop
    w = Where(plan.source, "parameters")
    dec = (decimation_for(sc, plan.spec.control_rate_hz) if plan.spec.control_rate_hz else 1)
    by_root: dict[str, list[tuple[Param, float]]] = {}
    for p in sorted(plan.parameters, key=lambda p: p.tokens[-1:] == ("from_deg",)):
        by_root.setdefault(p.root, []).append((p, values[p.name]))
    for p, v in by_root.get("scenario", []):
        sc, n = apply(sc, p, v, w.key(p.name))
        if not n:  # e.g. disturbances[*] of a scenario without any: not a parameter here
            values = {**values, p.name: math.nan}
    for p, v in by_root.get("plant", []):
        sc = apply_plant(sc, plan.vehicle, p, v, w.key(p.name))
    for p, v in by_root.get("vehicle", []):
        vehicle = apply(vehicle, p, v, w.key(p.name))[0]
    for p, v in by_root.get("position_loop", []):
        loop = apply(loop, p, v, w.key(p.name))[0]
    for _p, v in by_root.get("control_rate_hz", []):
        dec = snapped_decimation(sc, v)
    params._check_scenario(sc, Where(plan.source, f"sample {index}"))
    params.plant_params(vehicle, sc, f"{plan.source}: sample {index}")
    seed = conditions_seed(plan, index)
    out = []
    for controller, gains in plan.gains:
        for p, v in by_root.get("gains", []):
            if p.controller == controller:
                gains = apply(gains, p, v, w.key(p.name))[0]
        for cond in plan.conditions:
            for p, v in by_root.get("conditions", []):
                cond = apply(cond, p, v, w.key(p.name))[0]
            setup = SimSetup(sc, controller, gains, vehicle, loop, plan.spec.actuator, dec,
                             plan.spec.euler_rates, cond, seed)
            out.append(Flight(index, sc.name, controller, cond.name, values, setup))
    return out
