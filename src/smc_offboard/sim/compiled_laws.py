"""The laws the compiled loop of :mod:`.compiled_hw` flies, each behind a step of one signature
(:func:`law_step_at`, chosen by numba from the type of the law's constants):

* ``sosmc_hw``: :func:`~smc_offboard.control.sosmc_hw.hw_step` with the constants of the
  periods since the last sample (1 .. ``periods`` tabled);
* the paper's laws (``sosmc``, ``fosmc``, ``sosmc_hga``): the backward difference of the
  attitude when the Euler rates are ``differentiated``
  (:func:`~smc_offboard.sim.estimation.difference_step`, else the rates are rebuilt from the body
  rates), then :func:`~smc_offboard.control.sliding.law_step` with the
  :class:`~smc_offboard.control.sliding.SlidingLaw` of those periods, as
  :meth:`SlidingModeController.update` does;
* ``px4_cascade`` (onboard, stepped at the control period):
  :func:`~smc_offboard.control.px4_cascade.cascade_step`.

Each is what the controller's ``update`` runs, on the state its parts hold (``state()``).

The constants of 1 .. ``periods`` periods are a 2-D float64 array, a row each
(:func:`~.flat_tuples.pack`), and the step rebuilds the named tuple of the row it uses
(:func:`~.flat_tuples.unpack`, after the first period's, ``template``): numba compiles a run-time
index into a tuple of 64 named tuples as a 64-way switch copying the whole structure, most of the
loop's cold compile; the round trip through float64 is exact, so the step is the same bit for
bit.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import numpy as np
import numpy.typing as npt

from smc_offboard.control.px4_cascade import CascadeLaw, PX4Cascade, cascade_step
from smc_offboard.control.sliding import LawState, SlidingLaw, SlidingModeController, law_step
from smc_offboard.control.sosmc_hw import HardwareSOSMC, HWLaw, HWPeriod, hw_step
from smc_offboard.core.types import Command, ControlStatus, Reference, VehicleState
from smc_offboard.sim import compiled as base
from smc_offboard.sim.estimation import DifferenceState, difference_step
from smc_offboard.sim.flat_tuples import pack, unpack

Controller = HardwareSOSMC | SlidingModeController | PX4Cascade


class HWLoopLaw(NamedTuple):
    law: HWLaw
    table: npt.NDArray[np.float64]  # the HWPeriod of 1, 2, ... control periods, a row each
    template: HWPeriod  # what a row is unpacked as (the first period's)


class PaperLoopLaw(NamedTuple):
    table: npt.NDArray[np.float64]  # the SlidingLaw of 1, 2, ... control periods, a row each
    template: SlidingLaw  # what a row is unpacked as (the first period's)
    differentiated: bool  # the Euler rates by backward difference, else rebuilt (W omega)


Step = tuple[Command, ControlStatus, Any]


def _hw(lc: HWLoopLaw, st: Any, s: VehicleState, r: Reference, steps: int,
        period: float) -> Step:
    return hw_step(lc.law, unpack(lc.template, lc.table[steps - 1]), st, s, r, period * steps)


def _paper(lc: PaperLoopLaw, st: tuple[LawState, DifferenceState], s: VehicleState,
           r: Reference, steps: int, period: float) -> Step:
    law = unpack(lc.template, lc.table[steps - 1])
    lst, dst = st
    if lc.differentiated:
        ok, rates, dst = difference_step(dst, s.t_s, s.euler_rad)
        if ok:
            cmd, status, lst = law_step(law, lst, VehicleState(
                s.t_s, s.pos_enu_m, s.vel_enu_m_s, s.euler_rad, s.rates_flu_rad_s, rates), r)
            return cmd, status, (lst, dst)
    cmd, status, lst = law_step(law, lst, s, r)  # s has no Euler rates: rebuilt
    return cmd, status, (lst, dst)


def _cascade(lc: CascadeLaw, st: Any, s: VehicleState, r: Reference, steps: int,
             period: float) -> Step:
    return cascade_step(lc, st, s, r, period)


#: The step of each kind of law constants.
STEPS: dict[type, Any] = {HWLoopLaw: _hw, PaperLoopLaw: _paper, CascadeLaw: _cascade}


def law_step_at(lc: Any, st: Any, s: VehicleState, r: Reference, steps: int,
                period: float) -> Step:
    """The law's step on sample ``s`` taken ``steps`` control periods after the last one."""
    return STEPS[type(lc)](lc, st, s, r, steps, period)  # type: ignore[no-any-return]


law_step_at._loop = True  # type: ignore[attr-defined]  # numba's: register_overloads


def register_overloads() -> None:
    """numba told of :func:`law_step_at`: the step of the constants' type
    (:func:`~.flat_tuples.unpack`'s own ``register_overloads`` runs as a loop module's)."""
    from numba.extending import overload

    def impl(lc: Any) -> Any:  # typing and implementation alike unannotated (numba)
        step = STEPS[lc.instance_class]
        return lambda lc, st, s, r, steps, period: step(lc, st, s, r, steps, period)
    overload(law_step_at)(lambda lc, st, s, r, steps, period: impl(lc))


register_overloads._loop = True  # type: ignore[attr-defined]


def floats(v: Any) -> Any:
    """Every number of ``v`` (nested tuples) a float, bools kept: one numba type per field."""
    if isinstance(v, bool):
        return v
    if isinstance(v, tuple):
        return type(v)(*(floats(e) for e in v)) if hasattr(v, "_fields") else tuple(
            floats(e) for e in v)
    return float(v) if isinstance(v, int | float) else v


def loop_law(ctrl: Controller, period: float, euler_rates: str, periods: int) -> Any:
    """The constants of ``ctrl``'s step at the control period ``period`` (those of 1 ..
    ``periods`` periods tabled for an offboard law)."""
    if isinstance(ctrl, HardwareSOSMC):
        law = floats(ctrl.law._replace(vehicle=base._fields_of(base._Vehicle, ctrl.vehicle),
                                       loop=base._fields_of(base._Loop, ctrl.loop.p)))
        table = [floats(ctrl.period(period * s)) for s in range(1, periods + 1)]
        return HWLoopLaw(law, pack(table), table[0])
    if isinstance(ctrl, SlidingModeController):
        v = base._fields_of(base._Vehicle, ctrl.vehicle)
        laws = [base._numba_law(ctrl.law_for(period * s), v) for s in range(1, periods + 1)]
        return PaperLoopLaw(pack(laws), laws[0], euler_rates == "differentiated")
    return floats(ctrl.law)


def initial_state(ctrl: Controller) -> Any:
    """The state ``ctrl``'s step takes first, as its parts hold it."""
    if isinstance(ctrl, SlidingModeController):
        return floats(ctrl.state), DifferenceState(False, 0.0, (0.0, 0.0, 0.0))
    return floats(ctrl.state())
