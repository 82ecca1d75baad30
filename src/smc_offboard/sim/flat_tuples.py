"""Nested named tuples of floats and bools as the rows of a float64 array, and back.

Why: numba compiles a run-time index into a tuple of N named tuples (``table[k]``) as an N-way
switch that copies the whole structure in each branch. For the compiled loop's tables of the
constants of 1 .. 64 control periods (:mod:`.compiled_laws`) that switch was most of the loop's
cold compile (the paper laws' loop: 89.6 s with 64 periods, 15.5 s with 2). A row of a 2-D array
is indexed at run time as it is, and :func:`unpack` rebuilds the named tuple of the one row used
by straight-line code, generated once per structure: the same classes and leaf types (a float
stays a float, a bool a bool), so the code that takes the tuple is the same as before.

Exact: a float leaf is stored as the float64 it is, a bool as 0.0 or 1.0 (read back as
``bool(x)``); leaves of any other type are refused.
"""

from __future__ import annotations

import functools
import itertools
import linecache
from collections.abc import Callable, Sequence
from typing import Any, TypeVar

import numpy as np
import numpy.typing as npt

T = TypeVar("T")

#: The structure of a value: ``float``, ``bool``, or (tuple class, the structures of its items)
#: where the class is ``tuple`` or a named tuple's.
Structure = Any

Row = npt.NDArray[np.float64]

_serial = itertools.count()  # names the generated sources apart (tracebacks)


def structure(v: Any) -> Structure:
    """The structure of ``v``, a float, a bool or a (named) tuple of them, nested."""
    if isinstance(v, bool):
        return bool
    if isinstance(v, float):
        return float
    if isinstance(v, tuple):
        return (type(v) if hasattr(v, "_fields") else tuple, tuple(structure(e) for e in v))
    raise TypeError(f"not a float, a bool or a tuple of them: {v!r} ({type(v).__name__})")


def leaves(v: Any) -> list[float]:
    """The leaves of ``v`` in order (depth first), bools as 0.0 / 1.0."""
    if isinstance(v, tuple):
        return [x for e in v for x in leaves(e)]
    structure(v)  # a float or a bool, else TypeError
    return [1.0 if v is True else 0.0 if v is False else float(v)]


def pack(values: Sequence[Any]) -> npt.NDArray[np.float64]:
    """``values`` (one structure) as a 2-D float64 array, a row per value."""
    if not values:
        raise ValueError("no values to pack")
    first = structure(values[0])
    for i, v in enumerate(values):
        if structure(v) != first:
            raise TypeError(f"value {i} is not structured as value 0")
    return np.array([leaves(v) for v in values], dtype=np.float64).reshape(len(values), -1)


def unpack(template: T, row: Row) -> T:
    """The value structured as ``template`` whose leaves are ``row`` (a row of :func:`pack`):
    the generated :func:`unpacker` of that structure, in Python and, after
    :func:`register_overloads`, in numba's compiled code (``template`` gives only the type)."""
    s = structure(template)
    if len(row) != width(s):
        raise ValueError(f"a row of {len(row)} leaves for a structure of {width(s)}")
    return unpacker(s)(template, row)  # type: ignore[no-any-return]


unpack._loop = True  # type: ignore[attr-defined]  # numba's own overload (register_overloads)


def width(s: Structure) -> int:
    """The number of leaves of a value of structure ``s``."""
    return 1 if s in (float, bool) else sum(width(p) for p in s[1])


def _expression(s: Structure, first: int, classes: list[type]) -> str:
    """The expression that builds a value of structure ``s`` from ``row[first:]``."""
    if s is float or s is bool:
        return f"{s.__name__}(row[{first}])"
    cls, parts = s
    items = []
    for p in parts:
        items.append(_expression(p, first, classes))
        first += width(p)
    if cls is tuple:
        return "(" + ", ".join(items) + ("," if len(items) == 1 else "") + ")"
    classes.append(cls)
    return f"_{len(classes) - 1}_{cls.__name__}(" + ", ".join(items) + ")"


@functools.cache
def unpacker(s: Structure) -> Callable[[Any, Row], Any]:
    """``unpack(template, row)`` for the structure ``s``: one expression, e.g. for
    ``P(c=(1.0, 2.0), on=True)`` ``return _0_P((float(row[0]), float(row[1])), bool(row[2]))``
    (its source in ``__source__``, and in tracebacks)."""
    classes: list[type] = []
    body = _expression(s, 0, classes)
    name = f"<flat_tuples.unpacker {next(_serial)}>"
    source = f"def unpack(template, row):\n    return {body}\n"
    scope: dict[str, Any] = {f"_{i}_{c.__name__}": c for i, c in enumerate(classes)}
    scope["__name__"] = __name__
    exec(compile(source, name, "exec"), scope)  # noqa: S102 - built here from types only
    linecache.cache[name] = (len(source), None, source.splitlines(True), name)
    fn = scope["unpack"]
    fn.__source__ = source
    return fn  # type: ignore[no-any-return]


def _structure_of_type(t: Any) -> Structure:
    """The structure of a value of numba type ``t`` (None: not a float64, a bool or a tuple of
    them)."""
    from numba.core import types

    if isinstance(t, types.Boolean):
        return bool
    if t == types.float64:
        return float
    if isinstance(t, types.BaseTuple):
        parts = tuple(_structure_of_type(e) for e in t.types)  # type: ignore[attr-defined]
        if any(p is None for p in parts):
            return None
        named = isinstance(t, types.BaseNamedTuple)
        return (t.instance_class if named else tuple, parts)  # type: ignore[attr-defined]
    return None


@functools.cache
def register_overloads() -> None:
    """numba told of :func:`unpack`: the :func:`unpacker` of the template's type (once: the
    loops' registration and a caller's own alike)."""
    from numba.core import types
    from numba.core.errors import TypingError
    from numba.extending import overload

    def typed(template, row):  # type: ignore[no-untyped-def]  # numba: as unannotated as unpacker's
        s = _structure_of_type(template)
        if s is None:
            raise TypingError(f"unpack: not a float64, a bool or a tuple of them: {template}")
        if not (isinstance(row, types.Array) and row.ndim == 1 and row.dtype == types.float64):
            raise TypingError(f"unpack: a row is a 1-D float64 array, not {row}")
        return unpacker(s)

    overload(unpack)(typed)
