"""What ``smc-sim tune`` writes: one of the gains on the segment from the start to CMA-ES's final
mean, chosen on whole flights (numbers only: no flight).

The search scores candidates on draws cut to ``tune_duration_s`` (the nominal flights it flies
whole); a gain set that wins the first seconds of the draws may lose later, and the final mean
m was never flown itself. So m is not written as it is: the points
u(a) = u_start + a (m - u_start) for a in :data:`FRACTIONS` (unit space, :mod:`.space`) fly whole
flights of every scenario: the validation draws (a seed of their own, neither the tuning's nor
the held-out's) and the nominal flight. Admissible: a point with no constraint of
:func:`.objective.score` broken against the start (a = 0), the search's rules on whole flights:
no validation scenario's robust error above the start's (O1), no whole nominal axis above
``Limits.nominal_max`` x max(the start's, ``nominal_floor_m``) (O2), saturation and thrust
variation within their limits. Chosen: the admissible point with the lowest validation
objective J; the start when no other is admissible (then the start is written). The held-out
draws take no part in the choice.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from smc_offboard.tune.config import Limits
from smc_offboard.tune.objective import FlightArrays, score

#: The segment's points flown whole, the start (0) last.
FRACTIONS: tuple[float, ...] = (1.0, 0.75, 0.5, 0.25, 0.0)


def segment(u_start: np.ndarray, u_mean: np.ndarray,
            fractions: tuple[float, ...] = FRACTIONS) -> list[np.ndarray]:
    """u_start + a (u_mean - u_start) for each a (unit space)."""
    s, m = np.asarray(u_start, dtype=float), np.asarray(u_mean, dtype=float)
    return [s + a * (m - s) for a in fractions]


@dataclass(frozen=True)
class Choice:
    """Per point of the segment: admissible or not, its validation J and constraint excess;
    ``index``: the chosen point."""

    index: int
    admissible: np.ndarray
    objective: np.ndarray
    violation: np.ndarray
    nominal_rmse: np.ndarray
    """(scenarios, points, 3): whole nominal flights' RMSE per axis (m)."""


def choose(validation: list[FlightArrays], nominal: list[FlightArrays], limits: Limits,
           ref: int) -> Choice:
    """The admissible point (module docstring) of lowest validation J; ``ref``: the start's
    index, chosen when no other is admissible."""
    sc = score(validation, limits, nominal, ref=ref)
    ok = sc.violation == 0.0
    ok[ref] = True
    index = int(np.argmin(np.where(ok, sc.objective, np.inf)))
    assert sc.nominal_rmse is not None
    return Choice(index, ok, sc.objective, sc.violation, sc.nominal_rmse)
