"""``smc-sim tune``: CMA-ES on ``sosmc_hw``'s gains (:mod:`.space`) against the robust objective
(:mod:`.objective`) over Monte Carlo draws (:mod:`.draws`), each generation one batch of the
engine (:mod:`.evaluate`), then a before/after on held-out draws (:mod:`.report`).

Why CMA-ES (the ``cma`` package, N. Hansen's reference implementation): the objective is noisy
(each generation meets new draws), non-smooth (divergence, saturation) and has no gradient; CMA-ES
ranks candidates only (so the penalties' scale matters little), adapts the step size and the
gains' correlations (surface slope against reaching gain, observer bandwidth against loop gain),
and is the usual choice for tuning controllers in simulation. ``cma`` is pure Python on numpy.

Each generation flies popsize candidates, the distribution's mean and the starting gains, all on
the same draws (common random numbers: the ranking compares vehicles and noise alike; the mean
and the start give the convergence figure a like-for-like baseline), and each on the nominal
flights, whole (:meth:`.Evaluator.run`'s ``apart``: the compiled scalar loop), so that (O2) sees
what the written gains will be judged by, not the tuning's cut. Draws differ between
generations (the draws g D .. g D + D - 1 of the tuning seed's within the vehicle's authority,
:mod:`.authority`), so the search does not fit a fixed
sample. What is written is chosen on whole flights from the segment between the start and the
distribution's final mean (:mod:`.select`: validation draws of a seed of their own,
:data:`VALIDATION_OFFSET`, and the nominal flights), then scored on draws of another seed
(:data:`HOLDOUT_OFFSET`) on whole flights, flown in the same batch.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import cma
import numpy as np

from smc_offboard.batch import SimSetup
from smc_offboard.conditions import load_conditions
from smc_offboard.core import params
from smc_offboard.core.params import SOSMCHWGains
from smc_offboard.tune.config import TuneConfig
from smc_offboard.tune.draws import Draws, check_scenario, make_draws, nominal_setups
from smc_offboard.tune.evaluate import Evaluator, evaluator
from smc_offboard.tune.objective import (
    FlightArrays,
    Score,
    candidates,
    columns,
    score,
    split_last,
)
from smc_offboard.tune.select import FRACTIONS, Choice, choose, segment
from smc_offboard.tune.space import Space

#: The held-out draws' seed is the tuning seed plus this.
HOLDOUT_OFFSET = 1_000_003
#: The validation draws' seed (:mod:`.select`) is the tuning seed plus this.
VALIDATION_OFFSET = 2_000_006


@dataclass
class Problem:
    """A loaded tuning: the vehicle, conditions, gains, the three sets of draws and the
    nominal flights (per scenario, as long as the held-out ones: whole by default)."""

    cfg: TuneConfig
    vehicle: params.VehicleParams
    hand: SOSMCHWGains
    start: SOSMCHWGains
    space: Space
    tuning: Draws
    holdout: Draws
    validation: Draws
    nominal: list[SimSetup]


def check(cfg: TuneConfig) -> None:
    """Bad flags as one :class:`ParamError` (exit 2) before anything is flown."""
    for name, v, lo in (("--budget", cfg.budget, 1), ("--popsize", cfg.popsize, 2),
                        ("--draws", cfg.draws, 1), ("--holdout-draws", cfg.holdout_draws, 1),
                        ("--workers", cfg.workers, 0)):
        if v < lo:
            raise params.ParamError(f"{name} {v}: must be >= {lo}")
    if not cfg.scenarios:
        raise params.ParamError("--scenarios: give at least one (e.g. s1,s2,s3)")
    if not (cfg.sigma0 > 0 and cfg.rate_hz > 0 and min(cfg.tune_duration_s,
                                                      cfg.holdout_duration_s) >= 0):
        raise params.ParamError("--sigma0 and --rate must be > 0, --tune-duration and "
                                "--holdout-duration >= 0")


def load_problem(cfg: TuneConfig) -> Problem:
    """Every file read and checked (one :class:`ParamError` naming the file and key)."""
    check(cfg)
    vehicle = params.load_vehicle(cfg.params_dir, cfg.vehicle)
    conditions = load_conditions(cfg.conditions, cfg.params_dir)
    for sc in cfg.scenarios:
        check_scenario(sc, cfg.params_dir)
    hand = params.load_gains("sosmc_hw", cfg.params_dir)
    start = hand if cfg.start is None else params.load(cfg.start, SOSMCHWGains)
    space = Space(hand)

    def draws(seed: int, duration: float, count: int) -> Draws:
        return make_draws(cfg.vehicle, conditions, cfg.conditions, cfg.scenarios, seed,
                          cfg.rate_hz, duration, cfg.params_dir, count)

    def nominal(duration: float) -> list[SimSetup]:
        return nominal_setups(cfg.vehicle, cfg.scenarios, cfg.rate_hz, duration, cfg.params_dir)

    tuning = draws(cfg.seed, cfg.tune_duration_s, generations(cfg) * cfg.draws)
    return Problem(cfg, vehicle, hand, start, space, tuning,
                   draws(cfg.seed + HOLDOUT_OFFSET, cfg.holdout_duration_s, cfg.holdout_draws),
                   draws(cfg.seed + VALIDATION_OFFSET, cfg.holdout_duration_s,
                         cfg.holdout_draws),
                   nominal(cfg.holdout_duration_s))


def generations(cfg: TuneConfig) -> int:
    """CMA-ES generations the budget pays for."""
    return math.ceil(cfg.budget / cfg.popsize)


@dataclass
class Generation:
    """One generation's record (tune.json's ``history``)."""

    generation: int
    evaluations: int
    best: float
    median: float
    mean_candidate: float
    start: float
    sigma: float
    feasible: int


@dataclass
class Result:
    problem: Problem
    tuned: SOSMCHWGains
    history: list[Generation]
    holdout: dict[str, Any]
    selection: dict[str, Any]
    wall_s: float
    workers: int
    cma_version: str = cma.__version__


Tick = Callable[[int, int, Generation | None], None]


def search(p: Problem, ev: Evaluator, tick: Tick) -> tuple[np.ndarray, list[Generation]]:
    """CMA-ES until the budget of candidate evaluations is spent; the final mean (unit space)
    and the generations' records."""
    cfg, space = p.cfg, p.space
    x0 = space.to_unit(space.values(p.start))
    opts = {"bounds": [space.lower_u.tolist(), space.upper_u.tolist()],
            "popsize": cfg.popsize, "seed": cfg.seed, "verbose": -9,
            "maxfevals": cfg.budget, "tolfun": 0.0, "tolx": 1e-6}
    es = cma.CMAEvolutionStrategy(x0.tolist(), cfg.sigma0, opts)
    gens = generations(cfg)
    history: list[Generation] = []
    tick(0, gens, None)
    for g in range(gens):
        xs = es.ask()
        cands = [space.gains_at(np.asarray(x), p.start) for x in xs]
        mean = space.gains_at(np.asarray(es.mean), p.start)
        idx = range(g * cfg.draws, (g + 1) * cfg.draws)
        gains = [*cands, mean, p.start]
        base = p.tuning.base_setups(idx)
        flown = ev.run(base, gains, apart=[[nom] for nom in p.nominal])
        d, n = flown[:len(base)], flown[len(base):]
        sc = score(d, cfg.limits, n, ref=len(gains) - 1)
        f = sc.penalised
        es.tell(xs, f[:-2].tolist())
        rec = Generation(g + 1, (g + 1) * len(xs), float(np.min(f[:-2])),
                         float(np.median(f[:-2])), float(f[-2]), float(f[-1]),
                         float(es.sigma), int(np.sum(sc.violation[:-2] == 0.0)))
        history.append(rec)
        tick(g + 1, gens, rec)
    return np.asarray(es.result.xfavorite), history


def fly(ev: Evaluator, draws: Draws, nominal: list[SimSetup], positions: range,
        gains: list[SOSMCHWGains]) -> tuple[list[FlightArrays], list[FlightArrays]]:
    """``gains`` on the draws at ``positions`` and on each scenario's nominal flight, in one
    batch: per scenario the draws' flights and the nominal flight's."""
    base = [[*row, nom] for row, nom in zip(draws.base_setups(positions), nominal, strict=True)]
    parts = [split_last(f) for f in ev.run(base, gains)]
    return [d for d, _ in parts], [n for _, n in parts]


def _side(one: Score, f: FlightArrays, c: int) -> dict[str, Any]:
    ok = f.bounded[c]
    rmse = f.rmse_xyz[c][ok]
    nominal = one.nominal_rmse
    return {"robust_m": float(one.objective[c]),
            "rmse_mean_m": {a: float(np.mean(rmse[:, i])) if len(rmse) else None
                            for i, a in enumerate("xyz")},
            "unbounded": int(np.sum(~ok)),
            "saturated_fraction": float(one.saturation[c]),
            "thrust_tv_1_s": float(one.thrust_tv[c]),
            "nominal_rmse_m": None if nominal is None else dict(zip(
                "xyz", nominal[0, c].tolist(), strict=True))}


def holdout_table(p: Problem, arrays: list[FlightArrays],
                  nominal: list[FlightArrays]) -> dict[str, Any]:
    """Before (start, candidate 0) / after (tuned, 1) on the held-out draws and the nominal
    flights: per scenario and overall; ``better_everywhere``: the overall objective and every
    scenario's robust error lower, and no whole nominal axis worse than (O2) allows."""
    lim = p.cfg.limits
    sc = score(arrays, lim, nominal, ref=0)
    rows = []
    for k, name in enumerate(p.cfg.scenarios):
        one = score([arrays[k]], lim, [nominal[k]], ref=0)
        rows.append({"scenario": name, "before": _side(one, arrays[k], 0),
                     "after": _side(one, arrays[k], 1)})
    rob = sc.robust_by_scenario
    assert sc.nominal_rmse is not None
    nom_ok = bool(np.all(sc.nominal_rmse[:, 1] <= lim.nominal_max * np.maximum(
        sc.nominal_rmse[:, 0], lim.nominal_floor_m)))
    return {"draws": p.cfg.holdout_draws, "seed": p.cfg.seed + HOLDOUT_OFFSET,
            "indices": list(p.holdout.indices), "excluded": p.holdout.excluded,
            "tuning_excluded": p.tuning.excluded,
            "objective_before": float(sc.objective[0]), "objective_after": float(sc.objective[1]),
            "penalised_before": float(sc.penalised[0]), "penalised_after": float(sc.penalised[1]),
            "better_everywhere": bool(sc.objective[1] < sc.objective[0]
                                      and np.all(rob[:, 1] < rob[:, 0]) and nom_ok),
            "scenarios": rows}


def evaluate_holdout(p: Problem, ev: Evaluator, gains: list[SOSMCHWGains]
                     ) -> tuple[list[FlightArrays], list[FlightArrays]]:
    """``gains`` on the held-out draws and the whole nominal flights."""
    return fly(ev, p.holdout, p.nominal, range(p.cfg.holdout_draws), gains)


def select_and_hold_out(p: Problem, ev: Evaluator, u_mean: np.ndarray
                        ) -> tuple[SOSMCHWGains, dict[str, Any], dict[str, Any]]:
    """The segment's points (:mod:`.select`, the start last) on the validation draws, the
    held-out draws and the whole nominal flights, one batch per scenario; the chosen gains,
    the held-out table of the start against them and the choice's record."""
    space, n = p.space, p.cfg.holdout_draws
    points = segment(space.to_unit(space.values(p.start)), u_mean)
    gains = [*(space.gains_at(u, p.start) for u in points[:-1]), p.start]
    base = [[*v, *h, nom] for v, h, nom in zip(
        p.validation.base_setups(range(n)), p.holdout.base_setups(range(n)),
        p.nominal, strict=True)]
    flights = ev.run(base, gains)
    nominal = [columns(f, slice(-1, None)) for f in flights]
    ref = len(gains) - 1
    ch = choose([columns(f, slice(0, n)) for f in flights], nominal, p.cfg.limits, ref)
    pick = [ref, ch.index]
    hold = holdout_table(p, [candidates(columns(f, slice(n, 2 * n)), pick) for f in flights],
                         [candidates(f, pick) for f in nominal])
    return gains[ch.index], hold, selection_record(p, ch, gains)


def selection_record(p: Problem, ch: Choice, gains: list[SOSMCHWGains]) -> dict[str, Any]:
    """tune.json's ``selection``: per point of the segment, its tuned values, validation J,
    excess and whole nominal RMSE; the chosen fraction."""
    values = [dict(zip(p.space.names, p.space.values(g).tolist(), strict=True)) for g in gains]
    return {"seed": p.cfg.seed + VALIDATION_OFFSET, "draws": p.cfg.holdout_draws,
            "values": values,
            "indices": list(p.validation.indices), "fractions": list(FRACTIONS),
            "chosen_fraction": FRACTIONS[ch.index],
            "nominal_max": p.cfg.limits.nominal_max,
            "objective_m": ch.objective.tolist(), "violation": ch.violation.tolist(),
            "admissible": ch.admissible.tolist(),
            "nominal_rmse_m": {sc: ch.nominal_rmse[k].tolist()
                               for k, sc in enumerate(p.cfg.scenarios)}}


def tune(cfg: TuneConfig, tick: Tick, stage: Callable[[str], None]) -> Result:
    """Load, search, choose on whole flights, score on held-out draws; nothing written (see
    :mod:`.report`)."""
    started = time.perf_counter()
    p = load_problem(cfg)
    with evaluator(cfg.workers, cfg.scheduler) as ev:
        u, history = search(p, ev, tick)
        stage(f"choosing between the start and the final mean on {cfg.holdout_draws} "
              f"validation draws and the nominal flights, and scoring on {cfg.holdout_draws} "
              "held-out draws (whole flights)")
        tuned, hold, sel = select_and_hold_out(p, ev, u)
        workers = ev.workers
    return Result(p, tuned, history, hold, sel, time.perf_counter() - started, workers)
