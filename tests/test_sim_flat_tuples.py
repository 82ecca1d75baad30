"""Nested named tuples as rows of a float64 array and back (:mod:`smc_offboard.sim.flat_tuples`),
in Python and in numba's compiled code: the same classes, the same leaf types (a float a float, a
bool a bool) and the same bits, which is what lets the compiled loop table its laws' constants
as an array (:mod:`smc_offboard.sim.compiled_laws`)."""

from __future__ import annotations

import math
import struct
from typing import Any, NamedTuple

import numpy as np
import pytest

from smc_offboard.sim import flat_tuples as ft


class Gains(NamedTuple):
    k: tuple[float, float, float]
    periodic: tuple[bool, bool]


class Law(NamedTuple):
    c: float
    on: bool
    gains: Gains
    rows: tuple[tuple[float, float], tuple[float, float]]
    one: tuple[float]


A = Law(1.5, True, Gains((-0.0, math.inf, 5e-324), (False, True)), ((1e308, -2.25), (0.1, 3.0)),
        (math.nan,))
B = Law(-7.0, False, Gains((0.3, -math.inf, 1.0), (True, False)), ((0.0, 1e-300), (2.0, -0.5)),
        (6.02e23,))
#: A and B's leaves in order, written out (bools as 0.0 / 1.0)
ROW_A = [1.5, 1.0, -0.0, math.inf, 5e-324, 0.0, 1.0, 1e308, -2.25, 0.1, 3.0, math.nan]
ROW_B = [-7.0, 0.0, 0.3, -math.inf, 1.0, 1.0, 0.0, 0.0, 1e-300, 2.0, -0.5, 6.02e23]


def same(a: Any, b: Any) -> bool:
    """``a`` and ``b`` of the same classes throughout, their floats of the same bits."""
    if type(a) is not type(b):
        return False
    if isinstance(a, tuple):
        return len(a) == len(b) and all(same(x, y) for x, y in zip(a, b, strict=True))
    if isinstance(a, float):
        return struct.pack("<d", a) == struct.pack("<d", b)
    return bool(a is b)


def bits(row: Any) -> list[bytes]:
    return [struct.pack("<d", float(x)) for x in row]


def test_the_comparison_tells_types_and_bits_apart() -> None:
    assert same(A, A) and not same(A, B)
    assert not same(A, A._replace(c=1.5000000000000002))
    assert not same(A, A._replace(on=1.0))  # type: ignore[arg-type]  # a bool is not a float
    assert not same(A, A._replace(gains=Gains((0.0, math.inf, 5e-324), (False, True))))  # -0.0
    assert not same(A, A._replace(rows=[(1e308, -2.25), (0.1, 3.0)]))  # type: ignore[arg-type]  # a list is no tuple


def test_pack_puts_the_leaves_in_order_a_row_a_value() -> None:
    table = ft.pack([A, B])
    assert table.dtype == np.float64 and table.shape == (2, 12)
    assert bits(table[0]) == bits(ROW_A)
    assert bits(table[1]) == bits(ROW_B)


def test_unpack_rebuilds_each_value_in_python() -> None:
    table = ft.pack([A, B])
    assert same(ft.unpack(A, table[0]), A)
    assert same(ft.unpack(A, table[1]), B)  # the template gives the structure, the row the values
    assert same(ft.unpack(B, np.array(ROW_A)), A)


def test_unpack_rebuilds_each_value_compiled_by_numba() -> None:
    import numba

    ft.register_overloads()

    @numba.njit
    def row_of(template: Law, table: Any, k: int) -> Law:
        return ft.unpack(template, table[k])  # type: ignore[no-any-return]

    @numba.njit
    def reads(template: Law, table: Any, k: int) -> tuple[float, bool, bool, float]:
        v = ft.unpack(template, table[k])
        return v.gains.k[2], v.on, v.gains.periodic[1], v.rows[1][0]

    table = ft.pack([A, B])
    for k in (0, 1, 0):  # the row chosen at run time
        assert same(row_of(A, table, k), (A, B)[k])
    assert reads(A, table, 1) == (1.0, False, False, 2.0)
    assert type(reads(A, table, 0)[1]) is bool


def test_what_is_not_floats_bools_and_tuples_is_refused() -> None:
    with pytest.raises(TypeError):
        ft.pack([A._replace(c=1)])  # an int would come back a float
    with pytest.raises(TypeError):
        ft.pack([A._replace(one=(None,))])  # type: ignore[arg-type]
    with pytest.raises(TypeError):
        ft.pack([A, A._replace(one=(1.0, 2.0))])  # type: ignore[arg-type]  # two structures in one table
    with pytest.raises(ValueError):
        ft.unpack(A, np.zeros(11))
    with pytest.raises(ValueError):
        ft.pack([])


def test_the_loop_laws_tables_are_the_constants_of_each_period() -> None:
    """The compiled loop's tables of ``sosmc_hw`` and ``sosmc``: row s - 1 is the constants of s
    control periods, as the controller gives them."""
    from smc_offboard.control import make_controller
    from smc_offboard.control.sliding import SlidingModeController
    from smc_offboard.control.sosmc_hw import HardwareSOSMC
    from smc_offboard.core import params
    from smc_offboard.sim import compiled as base
    from smc_offboard.sim.compiled_laws import floats, loop_law

    vehicle, loop = params.load_vehicle(), params.load_position_loop()
    dt, periods = 0.004, 5
    hw = make_controller("sosmc_hw", params.load_gains("sosmc_hw"), vehicle, loop)
    assert isinstance(hw, HardwareSOSMC)
    lc = loop_law(hw, dt, "measured", periods)
    assert lc.table.shape[0] == periods
    for s in range(1, periods + 1):
        assert same(ft.unpack(lc.template, lc.table[s - 1]), floats(hw.period(dt * s)))
    paper = make_controller("sosmc", params.load_gains("sosmc"), vehicle, loop)
    assert isinstance(paper, SlidingModeController)
    lc = loop_law(paper, dt, "differentiated", periods)
    v = base._fields_of(base._Vehicle, vehicle)
    assert lc.differentiated is True and lc.table.shape[0] == periods
    for s in range(1, periods + 1):
        assert same(ft.unpack(lc.template, lc.table[s - 1]),
                    base._numba_law(paper.law_for(dt * s), v))
