"""The Monte Carlo draws a tuning is scored on: campaign plans (:mod:`smc_offboard.campaign.spec`)
of the vehicle, one per scenario, whose samples perturb the vehicle and the conditions.

Draw ``i`` of seed ``s`` is campaign sample ``i`` of a spec with seed ``s``: the same values in
every scenario's plan (a parameter's stream is keyed by (seed, index, name) only), and its
conditions' noise seed ``SeedSequence([s, i])`` (estimate noise, gusts, link jitter and loss).
What is drawn (:func:`draw_parameters`), as ``params/campaigns/field.yaml`` draws it, from what
the conditions file has:

* the real vehicle's mass and each principal inertia U(±20 %) (always);
* the steady wind's speed U(0, 2 |w|) from a bearing U(0, 360 deg), if the file has a wind w;
* the Dryden intensity W20 U(×0.5-×1.5) of the file's (field's 15.4 m/s: light to severe);
* each link latency log-U(×0.5-×3) of the file's, if not zero.

The control rate is fixed (``--rate``, the rate the gains will fly at).

Only the draws within the vehicle's authority are flown (:mod:`.authority`: the steady drag at
the draw's wind plus a gust margin against the position loop's tilt limit, from the vehicle file
and the draw alone): :func:`make_draws` scans the seed's indices in order and keeps the first
``count`` of them that every scenario's plant can hold, counting those it skipped.

Beside the draws, :func:`nominal_setups`: each scenario flown once on the vehicle file itself
under ``ideal`` conditions (the nominal flight of :mod:`.objective`'s constraint (O2)).
"""

from __future__ import annotations

import dataclasses
import math
import tempfile
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

from smc_offboard.batch import SimSetup
from smc_offboard.campaign.spec import Plan, load_plan, setups
from smc_offboard.conditions import Conditions
from smc_offboard.core import params
from smc_offboard.tune.authority import authority

#: The scan gives up after this many indices per draw asked for (conditions no vehicle holds).
SCAN_PER_DRAW = 200


def draw_parameters(cond: Conditions) -> dict[str, Any]:
    """The spec ``parameters`` of the draws under ``cond`` (module docstring)."""
    out: dict[str, Any] = {f"plant.{k}": {"uniform": "±20 %"}
                           for k in ("mass_kg", "ixx_kg_m2", "iyy_kg_m2", "izz_kg_m2")}
    w = cond.wind.mean_enu_m_s
    speed = math.hypot(w[0], w[1])
    if speed > 0.0:
        out["conditions.wind.mean_enu_m_s.speed"] = {"uniform": [0.0, min(2.0 * speed, 50.0)]}
        out["conditions.wind.mean_enu_m_s.from_deg"] = {"uniform": [0.0, 360.0]}
    turb = cond.wind.turbulence
    if turb.model == "dryden" and turb.w20_m_s > 0.0:
        out["conditions.wind.turbulence.w20_m_s"] = {"uniform": "×0.5-×1.5"}
    for key in ("telemetry_latency_s", "setpoint_latency_s"):
        if getattr(cond.link, key) > 0.0:
            out[f"conditions.link.{key}"] = {"log_uniform": "×0.5-×3"}
    return out


def _spec_ref(name_or_file: str) -> str:
    """A name the spec can hold: a file as its absolute path, a known name as it is."""
    p = Path(name_or_file)
    if p.suffix in (".yaml", ".yml") or p.is_file():
        return str(p.resolve())
    return name_or_file


@dataclass(frozen=True)
class Draws:
    """One campaign plan per scenario (``plans[k]`` flies ``scenarios[k]``); ``indices``: the
    campaign samples within authority, in order; ``excluded``: those skipped to find them."""

    scenarios: tuple[str, ...]
    plans: tuple[Plan, ...]
    indices: tuple[int, ...]
    excluded: int

    def base_setups(self, positions: Sequence[int]) -> list[list[SimSetup]]:
        """Per scenario, the hand-gain setup of each draw (``positions`` into :attr:`indices`;
        gains replaced later)."""
        return [[setups(plan, self.indices[k])[0].setup for k in positions]
                for plan in self.plans]


def within_authority(plans: Sequence[Plan], count: int, source: str) -> tuple[list[int], int]:
    """The first ``count`` sample indices every plan's plant can hold, and how many were
    skipped; one :class:`ParamError` if the scan finds none within ``SCAN_PER_DRAW`` each."""
    kept: list[int] = []
    i = 0
    while len(kept) < count:
        if i >= SCAN_PER_DRAW * count:
            raise params.ParamError(
                f"{source}: {len(kept)} of {i} draws within the vehicle's authority (its drag "
                "at the drawn wind beyond the position loop's tilt limit); need "
                f"{count}: give calmer --conditions")
        if all(authority(setups(plan, i)[0].setup).within for plan in plans):
            kept.append(i)
        i += 1
    return kept, i - len(kept)


def _plans(vehicle: str, conditions_ref: str, scenarios: Sequence[str], seed: int,
           rate_hz: float, duration_s: float, params_dir: Path,
           parameters: dict[str, Any]) -> list[Plan]:
    """One campaign plan per scenario of ``sosmc_hw`` on ``vehicle`` under ``conditions_ref``,
    its samples drawn by ``parameters``; flights cut to ``duration_s`` (0: whole)."""
    plans: list[Plan] = []
    with tempfile.TemporaryDirectory(prefix="smc-tune-") as tmp:
        for sc in scenarios:
            spec = {"name": f"tune-{Path(sc).stem}", "scenarios": [_spec_ref(sc)],
                    "controllers": ["sosmc_hw"], "conditions": [conditions_ref],
                    "samples": 1, "seed": seed, "actuator": "motors",
                    "euler_rates": "differentiated", "control_rate_hz": rate_hz,
                    "duration_s": duration_s, "vehicle": vehicle, "parameters": parameters}
            path = Path(tmp) / f"draws-{len(plans)}.yaml"
            path.write_text(yaml.safe_dump(spec, sort_keys=False, allow_unicode=True))
            plans.append(load_plan(path, params_dir))
    return plans


def make_draws(vehicle: str, conditions: Conditions, conditions_ref: str,
               scenarios: Sequence[str], seed: int, rate_hz: float, duration_s: float,
               params_dir: Path, count: int) -> Draws:
    """The plans of the first ``count`` draws of ``seed`` within authority; flights cut to
    ``duration_s`` (0: whole)."""
    plans = [dataclasses.replace(plan, spec=dataclasses.replace(plan.spec, samples=10_000_000))
             # any number of samples: the draws are indexed past the spec's one
             for plan in _plans(vehicle, conditions_ref, scenarios, seed, rate_hz, duration_s,
                                params_dir, draw_parameters(conditions))]
    kept, excluded = within_authority(plans, count, f"--conditions {conditions_ref}")
    return Draws(tuple(scenarios), tuple(plans), tuple(kept), excluded)


def nominal_setups(vehicle: str, scenarios: Sequence[str], rate_hz: float, duration_s: float,
                   params_dir: Path) -> list[SimSetup]:
    """Per scenario, the nominal flight of constraint (O2) of :mod:`.objective`: the vehicle
    file as the plant (nothing drawn), ``ideal`` conditions, flown as the draws are (the same
    rate, actuator and cut, so in the same batch group)."""
    return [setups(plan, 0)[0].setup for plan in _plans(
        vehicle, "ideal", scenarios, 0, rate_hz, duration_s, params_dir, {})]


def check_scenario(name: str, params_dir: Path) -> str:
    """The scenario's name, or one :class:`ParamError` naming it."""
    try:
        return params.load_scenario(name, params_dir).name
    except params.ParamError as exc:
        raise params.ParamError(f"--scenarios {name}: {exc}") from None
