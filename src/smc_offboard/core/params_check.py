"""Field metadata and validation of the parameter files (:mod:`smc_offboard.core.params`).

:func:`spec` and :func:`num` declare a field's unit and bounds; :func:`build` turns a YAML
mapping into a frozen dataclass, checking every key (known, present, typed, in bounds) and
raising one :class:`ParamError` that names the file and the key path (:class:`Where`).
"""

from __future__ import annotations

import dataclasses
import functools
import math
import types
import typing
from dataclasses import field
from pathlib import Path
from typing import Any, Literal, TypeVar, Union, get_args, get_origin, get_type_hints

import yaml

T = TypeVar("T")


class ParamError(ValueError):
    """A parameter file is malformed; the message names the file and the key path."""


def spec(unit: str, lo: float | None = None, hi: float | None = None, *, lo_open: bool = False,
         doc: str = "") -> dict[str, Any]:
    """Field metadata: unit, inclusive bounds (``lo_open`` makes the lower bound strict)."""
    return {"unit": unit, "lo": lo, "hi": hi, "lo_open": lo_open, "doc": doc}


def num(unit: str, lo: float | None = None, hi: float | None = None, *, lo_open: bool = False,
        doc: str = "", default: Any = dataclasses.MISSING) -> Any:
    """A dataclass field with :func:`spec` metadata."""
    return field(default=default, metadata=spec(unit, lo, hi, lo_open=lo_open, doc=doc))


def _type_name(tp: Any) -> str:
    if tp is float:
        return "a number"
    if tp is int:
        return "an integer"
    if tp is bool:
        return "true or false"
    if tp is str:
        return "a string"
    return getattr(tp, "__name__", str(tp))


class Where:
    """A file and a key path inside it, for error messages."""

    def __init__(self, file: str, path: str = "") -> None:
        self.file, self.path = file, path

    def key(self, name: str) -> Where:
        return Where(self.file, f"{self.path}.{name}" if self.path else name)

    def item(self, i: int) -> Where:
        return Where(self.file, f"{self.path}[{i}]")

    def error(self, msg: str) -> ParamError:
        where = f"{self.file}: {self.path}" if self.path else self.file
        return ParamError(f"{where}: {msg}")


def type_hints(cls: type) -> dict[str, Any]:
    """``typing.get_type_hints(cls)``, evaluated once per class (a campaign asks per sample and
    field; read-only)."""
    return _type_hints(cls)


@functools.cache
def _type_hints(cls: Any) -> dict[str, Any]:
    return get_type_hints(cls)


def _kind(cls: Any) -> str:
    return str(get_args(type_hints(cls)["kind"])[0])


def _check_bounds(value: float, meta: typing.Mapping[str, Any], where: Where) -> None:
    lo, hi = meta.get("lo"), meta.get("hi")
    if lo is not None:
        if meta.get("lo_open") and not value > lo:
            raise where.error(f"must be > {lo}, got {value}")
        if not meta.get("lo_open") and not value >= lo:
            raise where.error(f"must be >= {lo}, got {value}")
    if hi is not None and not value <= hi:
        raise where.error(f"must be <= {hi}, got {value}")


def convert(tp: Any, raw: Any, meta: typing.Mapping[str, Any], where: Where) -> Any:
    origin = get_origin(tp)
    if origin in (Union, types.UnionType):  # tagged union of dataclasses, tag "kind"
        members = get_args(tp)
        kinds = ", ".join(_kind(m) for m in members)
        if not isinstance(raw, dict) or "kind" not in raw:
            raise where.error(f"expected a mapping with 'kind' (one of {kinds})")
        for m in members:
            if raw["kind"] == _kind(m):
                return build(m, raw, where)
        raise where.key("kind").error(f"unknown kind {raw['kind']!r} (one of {kinds})")
    if origin is Literal:
        if raw not in get_args(tp):
            raise where.error(f"must be one of {get_args(tp)}, got {raw!r}")
        return raw
    if origin is tuple:
        args = get_args(tp)
        if not isinstance(raw, list | tuple):
            raise where.error(f"expected a list, got {raw!r}")
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(convert(args[0], r, meta, where.item(i)) for i, r in enumerate(raw))
        if len(raw) != len(args):
            raise where.error(f"expected a list of {len(args)}, got {len(raw)} items")
        return tuple(convert(a, r, meta, where.item(i))
                     for i, (a, r) in enumerate(zip(args, raw, strict=True)))
    if origin is dict:
        if not isinstance(raw, dict):
            raise where.error(f"expected a mapping, got {raw!r}")
        return dict(raw)
    if dataclasses.is_dataclass(tp):
        return build(tp, raw, where)  # type: ignore[arg-type]
    if tp is bool:
        if not isinstance(raw, bool):
            raise where.error(f"expected true or false, got {raw!r}")
        return raw
    if tp in (float, int):
        if isinstance(raw, bool) or not isinstance(raw, int | float) or (
                tp is int and not isinstance(raw, int)):
            raise where.error(f"expected {_type_name(tp)}, got {raw!r}")
        value = tp(raw)
        if not math.isfinite(value):
            raise where.error(f"must be finite, got {raw!r}")
        _check_bounds(value, meta, where)
        return value
    if tp is str:
        if not isinstance(raw, str):
            raise where.error(f"expected a string, got {raw!r}")
        return raw
    raise TypeError(f"unsupported parameter type {tp}")


def build(cls: type[T], raw: Any, where: Where) -> T:
    if not isinstance(raw, dict):
        raise where.error(f"expected a mapping, got {raw!r}")
    hints = type_hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls)}  # type: ignore[arg-type]
    unknown = sorted(str(k) for k in set(raw) - set(fields))
    if unknown:
        raise where.key(unknown[0]).error(f"unknown key (known: {', '.join(fields)})")
    values: dict[str, Any] = {}
    for name, f in fields.items():
        if name not in raw:
            if f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING:
                raise where.key(name).error("missing key")
            continue
        values[name] = convert(hints[name], raw[name], f.metadata, where.key(name))
    return cls(**values)


def read_yaml(path: Path) -> Any:
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise ParamError(f"{path}: cannot read: {exc.strerror}") from exc
    try:
        return yaml.safe_load(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        at = f" (line {mark.line + 1}, column {mark.column + 1})" if mark else ""
        raise ParamError(f"{path}: not valid YAML{at}: {getattr(exc, 'problem', exc)}") from exc


def check_overrides(cls: type, overrides: dict[str, Any], where: Where) -> dict[str, Any]:
    """Validate a partial mapping of ``cls`` fields (type and bounds of each key)."""
    hints = type_hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls)}
    out = {}
    for key, raw in overrides.items():
        if key not in fields:
            raise where.key(str(key)).error(f"unknown key (known: {', '.join(fields)})")
        out[key] = convert(hints[key], raw, fields[key].metadata, where.key(key))
    return out
