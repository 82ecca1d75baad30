"""The batch engine: :func:`smc_offboard.sim.loop.simulate` for N samples at once, one numpy
operation per quantity for all of them (state arrays of shape (N,)).

Samples are grouped (:class:`~smc_offboard.batch.group.Group`) by what their plant loop
shares: trajectory, step, duration and the kinds and channels of their disturbances; one plant
state of shape (N,) per group, one RK4 step for all. Inside a group, the samples that share a
controller, an actuator kind and an Euler-rate source form a control class
(:class:`~smc_offboard.batch.sliding_class.SlidingClass`,
:class:`~smc_offboard.batch.cascade_class.CascadeClass`: ``px4_cascade``'s also share the
control rate, :class:`~smc_offboard.batch.hardware_class.HardwareClass`: ``sosmc_hw``'s any
Euler-rate source), which runs on its index subset of the state and scatters its plant input
back; each sample is controlled at its own rate (on a row, the class steps the samples whose control
step it is), so that mixed control rates share one plant step and one control evaluation per
row. Every number may differ per sample: vehicle (mass, inertia, arm length, b, d, rotor
inertia, motor lag, Omega_max) of the controller's model, of the plant (scenario ``plant:``
overrides, condition mismatch) and of the mixer, gains, position loop, initial state,
disturbance amplitudes, frequencies, phases and pulse times.

Each plant step is :func:`smc_offboard.model.integrator.rk4_step` over
:func:`smc_offboard.model.dynamics.derivatives` called with arrays; the controllers are the
paper's three (:class:`smc_offboard.control.sliding.SlidingModeController`) written with the
same operations in the same order (their attitude solve is
:mod:`smc_offboard.control.attitude_solve` itself), and so is ``sosmc_hw``
(:class:`smc_offboard.control.sosmc_hw.HardwareSOSMC`, :mod:`smc_offboard.batch.hardware_law`).
A sample's plant state is therefore the scalar simulator's bit for bit at every row
(``tests/test_batch.py``; its RMSE is summed in another order: equal to rounding);
``px4_cascade`` (:mod:`smc_offboard.batch.cascade`) to within rounding.

Batchable (:func:`batchable`): ``sosmc``, ``fosmc``, ``sosmc_hga``, ``sosmc_hw``,
``px4_cascade``; actuator ``ideal`` or ``motors``; every Euler-rate source; conditions that
change the plant (mass, inertia, thrust / drag coefficient errors, motor lag) and the estimate
(noise, bias walks, offsets, lag: :mod:`smc_offboard.batch.estimate`, each sample's random
stream the scalar one's) and the world (wind and Dryden gusts through rotor and airframe drag,
centre of gravity, battery: :mod:`smc_offboard.batch.world`); for ``px4_cascade`` (onboard)
every link too: the reference it receives over the setpoint link (latency, jitter, loss:
:mod:`smc_offboard.batch.link`, each sample's stream the scalar one's) and holds; for the
offboard laws (``sosmc_hw`` and the paper's three) every link: the estimate over the telemetry
link, the law stepped on each message at its send time over the periods since the last (its
period's numbers per multiple: :mod:`smc_offboard.batch.period_table`), its command over the
setpoint link held by the actuator (:mod:`smc_offboard.batch.offboard_link`).
"""

from __future__ import annotations

from collections.abc import Sequence
from concurrent.futures import ThreadPoolExecutor
from typing import Any

from smc_offboard.batch.group import Group
from smc_offboard.batch.setup import Outcome, SimSetup, run_scalar
from smc_offboard.batch.sliding_class import sliding_law
from smc_offboard.control.sliding import PAPER_CONTROLLERS
from smc_offboard.core.params import PX4CascadeGains, SOSMCHGAGains, SOSMCHWGains
from smc_offboard.sim import compiled as sim_compiled
from smc_offboard.sim.loop import EULER_RATE_SOURCES

#: Samples stepped together at most: numpy's arrays stay in cache (fastest near 2-4 thousand).
CHUNK = 4096


def batchable(setup: SimSetup) -> bool:
    """Whether :func:`run_batch` vectorises ``setup`` (else it runs :func:`run_scalar`)."""
    s = setup
    if not (s.controller in (*PAPER_CONTROLLERS, "px4_cascade", "sosmc_hw")
            and s.actuator in ("ideal", "motors") and s.euler_rates in EULER_RATE_SOURCES
            and isinstance(s.decimation, int) and s.decimation >= 1):
        return False
    if s.controller == "px4_cascade":  # onboard: the reference over the link, held
        return isinstance(s.gains, PX4CascadeGains)
    if s.controller == "sosmc_hw":  # offboard: estimate and command over the links
        return isinstance(s.gains, SOSMCHWGains)
    if s.controller == "sosmc_hga" and not isinstance(s.gains, SOSMCHGAGains):
        return False  # make_sliding builds plain SOSMC from such gains: rare, left to the scalar
    return sliding_law(s) is not None


def group_key(s: SimSetup) -> tuple[Any, ...]:
    """What the samples of one group share: trajectory, step, duration, disturbance kinds and
    channels."""
    sc = s.scenario
    return (sc.trajectory, sc.ts_s, sc.duration_s,
            tuple((type(d).__name__, d.channels) for d in sc.disturbances))


def batch_groups(setups: Sequence[SimSetup]) -> list[list[int]]:
    """The indices of ``setups`` by :func:`group_key`, for a hook that needs every flight in
    the batch engine (the scalar simulator has no hooks): ValueError naming the first setup
    that is not :func:`batchable`."""
    groups: dict[tuple[Any, ...], list[int]] = {}
    for i, s in enumerate(setups):
        if not batchable(s):
            raise ValueError(f"flight {i} ({s.controller}, {s.actuator}) is not batchable")
        groups.setdefault(group_key(s), []).append(i)
    return list(groups.values())


def run_batch(setups: Sequence[SimSetup], threads: int = 1) -> list[Outcome]:
    """The :class:`Outcome` of every setup, in order: batchable ones stepped together (group by
    group, see the module docstring, in chunks of at most :data:`CHUNK`), the others through
    :func:`run_scalar`. ``threads`` > 1 runs the chunks on that many threads (numpy releases
    the GIL inside its loops); the outcomes do not depend on it."""
    out: list[Outcome | None] = [None] * len(setups)
    groups: dict[tuple[Any, ...], list[int]] = {}
    for i, s in enumerate(setups):
        if batchable(s):
            groups.setdefault(group_key(s), []).append(i)
        else:
            out[i] = run_scalar(s)
    chunks = []
    for idx in groups.values():
        size = min(CHUNK, -(-len(idx) // max(1, threads)))
        chunks += [idx[lo:lo + size] for lo in range(0, len(idx), size)]
    jobs = [Group([setups[i] for i in part]) for part in chunks]
    if threads > 1 and len(jobs) > 1:
        with ThreadPoolExecutor(threads) as pool:
            results = list(pool.map(Group.run, jobs))
    else:
        results = [g.run() for g in jobs]
    for part, res in zip(chunks, results, strict=True):
        for i, o in zip(part, res, strict=True):
            out[i] = o
    return [o for o in out if o is not None]


def run_apart(setups: Sequence[SimSetup]) -> list[Outcome]:
    """The :class:`Outcome` of flights that share little (few per batch group, many rows each,
    as a tuning's whole nominal flights): each through :func:`run_scalar`, whose compiled loop
    flies a lone flight several times faster than the engine steps a small group, where numba
    is there; else :func:`run_batch`. The same outcomes either way, the RMSE to rounding (summed in
    another order; ``tests/test_batch.py``)."""
    if sim_compiled.available():
        return [run_scalar(s) for s in setups]
    return run_batch(setups)

