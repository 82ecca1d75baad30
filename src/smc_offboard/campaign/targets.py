"""Paths into the frozen parameter objects a flight is built from, and setting a drawn value at
them (the targets of a campaign spec's ``parameters``).

A path is dotted field names with ``[i]`` / ``[*]`` list indices (``[*]``: every element, an
element without the field left alone). After a three-vector in ENU (x east, y north, z up) a
path may end in a polar component of its horizontal part: ``.speed`` (its magnitude, >= 0) or
``.from_deg`` (the compass bearing it comes from, as a wind is named: 0 from the north, 90 from
the east; ``[5, 0, 0]`` comes from 270). Setting one keeps the other and z; a zero vector comes
from 270 (so a speed set on it points to +x).
"""

from __future__ import annotations

import dataclasses
import math
import re
from collections.abc import Callable, Mapping
from typing import Any, Protocol, get_args

from smc_offboard.core import params
from smc_offboard.core.params_check import ParamError, Where, convert, spec, type_hints

Token = str | int | None  # field name, index, or None for [*]
Leaf = Callable[[float, Any, Mapping[str, Any], Where], float]
POLAR = ("speed", "from_deg")
_POLAR_META = {"speed": spec("m/s", 0.0), "from_deg": spec("deg")}
_ZERO_FROM_DEG = 270.0


class Target(Protocol):
    """What a setter needs of a parameter: its spec key, path and whether it is a factor."""

    @property
    def name(self) -> str: ...
    @property
    def tokens(self) -> tuple[Token, ...]: ...
    @property
    def relative(self) -> bool: ...


def tokens_of(path: str, where: Where) -> tuple[Token, ...]:
    out: list[Token] = []
    for part in path.split("."):
        m = re.fullmatch(r"([A-Za-z_][A-Za-z0-9_]*)((?:\[(?:\d+|\*)\])*)", part)
        if not m:
            raise where.error(f"not a parameter path ({part!r})")
        out.append(m.group(1))
        for idx in re.findall(r"\[(\d+|\*)\]", m.group(2)):
            out.append(None if idx == "*" else int(idx))
    return tuple(out)


def show(tokens: tuple[Token, ...]) -> str:
    s = ""
    for t in tokens:
        s += f".{t}" if isinstance(t, str) else ("[*]" if t is None else f"[{t}]")
    return s.lstrip(".")


def _is_vec3(obj: Any) -> bool:
    return isinstance(obj, tuple) and len(obj) == 3 and all(
        isinstance(v, int | float) and not isinstance(v, bool) for v in obj)


def _polar(vec: tuple[float, float, float], part: str, leaf: Leaf, tp: Any,
           meta: Mapping[str, Any], where: Where, done: tuple[Token, ...]) -> Any:
    """``vec`` with the speed or the bearing of its horizontal part replaced by ``leaf``."""
    x, y, z = vec
    speed = math.hypot(x, y)
    from_deg = math.degrees(math.atan2(-x, -y)) % 360.0 if speed else _ZERO_FROM_DEG
    if part == "speed":
        speed = leaf(speed, float, _POLAR_META[part], where)
    else:
        from_deg = leaf(from_deg, float, _POLAR_META[part], where)
    r = math.radians(from_deg)
    new = (-speed * math.sin(r), -speed * math.cos(r), z)
    try:
        return convert(tp, new, meta, Where(""))
    except ParamError as exc:
        shown = ", ".join(f"{v:.4g}" for v in new)
        raise where.error(f"{show(done)} = [{shown}]: "
                          f"{str(exc).split(': ', 1)[-1]}") from None


def update(obj: Any, tokens: tuple[Token, ...], leaf: Leaf, tp: Any,
           meta: Mapping[str, Any], where: Where, done: tuple[Token, ...] = (),
           loose: bool = False) -> Any:
    """``obj`` with the leaves at ``tokens`` replaced by ``leaf(old, type, meta, where)``;
    ``loose`` (below a ``[*]``): an element without the field is left alone (a pulse has no
    ``omega_rad_s``)."""
    if not tokens:
        if isinstance(obj, bool) or not isinstance(obj, int | float):
            raise where.error(f"{show(done)} is not a number")
        return leaf(obj, tp, meta, where)
    tok, rest = tokens[0], tokens[1:]
    if tok in POLAR and not rest and _is_vec3(obj):
        return _polar(obj, str(tok), leaf, tp, meta, where, done)
    if isinstance(tok, str):
        if not dataclasses.is_dataclass(obj) or isinstance(obj, type):
            raise where.error(f"{show(done) or 'it'} has no field {tok!r}")
        fields = {f.name: f for f in dataclasses.fields(obj)}
        if tok not in fields and loose:
            return obj
        if tok not in fields:
            kind = getattr(obj, "kind", type(obj).__name__)
            raise where.error(f"{show((*done, tok))} does not exist ({kind}: "
                              f"{', '.join(fields)})")
        f = fields[tok]
        new = update(getattr(obj, tok), rest, leaf, type_hints(type(obj))[tok],
                     f.metadata, where, (*done, tok), loose)
        return dataclasses.replace(obj, **{tok: new})
    if not isinstance(obj, tuple):
        raise where.error(f"{show(done)} is not a list")
    args = get_args(tp)
    items = list(obj)
    if tok is not None and not 0 <= tok < len(items):
        raise where.error(f"{show((*done, tok))} does not exist ({show(done)} has "
                          f"{len(items)} items)")
    for i in range(len(items)) if tok is None else (tok,):
        etp = args[0] if len(args) == 2 and args[1] is Ellipsis else args[i]
        items[i] = update(items[i], rest, leaf, etp, meta, where, (*done, i),
                          loose or tok is None)
    return tuple(items)


def _setter(p: Target, value: float, count: list[int]) -> Leaf:
    def leaf(old: float, tp: Any, meta: Mapping[str, Any], where: Where) -> float:
        count[0] += 1
        new = old * value if p.relative else value
        if tp is int and float(new).is_integer():
            new = int(new)
        try:
            return float(convert(tp, new, meta, Where("")))
        except ParamError as exc:
            raise where.error(f"{new:g} for {p.name}: {str(exc).split(': ', 1)[-1]}") from None
    return leaf


def apply(obj: Any, p: Target, value: float, where: Where) -> tuple[Any, int]:
    """``obj`` with ``p`` set to ``value`` and the number of leaves it set (0: a ``[*]`` over
    an empty list)."""
    count = [0]
    return update(obj, p.tokens, _setter(p, value, count), float, {}, where), count[0]


def apply_plant(sc: params.Scenario, vehicle: params.VehicleParams, p: Target, value: float,
                where: Where) -> params.Scenario:
    """``plant.FIELD``: the scenario's ``plant:`` override, relative to its nominal value."""
    name = str(p.tokens[0])
    nominal = dataclasses.replace(vehicle, **{k: v for k, v in sc.plant.items()})
    new, _ = apply(nominal, p, value, where)
    return dataclasses.replace(sc, plant={**sc.plant, name: getattr(new, name)})
