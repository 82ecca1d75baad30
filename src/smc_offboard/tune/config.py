"""What a tuning depends on: the flags of ``smc-sim tune`` (:class:`TuneConfig`) and the
objective's constraints (:class:`Limits`); light to import (the CLI's parser reads the
defaults)."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from smc_offboard.core import params


@dataclass(frozen=True)
class Limits:
    saturation_max: float = 0.01
    """Mean share of the law's commands the mixer had to change."""
    thrust_tv_max_1_s: float = 10.0
    """Mean thrust total variation / (m g), per second."""
    scenario_max: float = 1.0
    """Each scenario's robust error over the start gains' on the same draws (O1)."""
    nominal_max: float = 1.1
    """Each scenario's and axis's nominal RMSE over the start gains' (O2)."""
    nominal_floor_m: float = 0.001
    """(O2)'s reference RMSE is at least this (m): a sub-mm axis may grow to 1 mm."""


@dataclass(frozen=True)
class TuneConfig:
    """Everything a tuning depends on (the CLI's flags)."""

    vehicle: str
    out: Path
    conditions: str = "field"
    scenarios: tuple[str, ...] = ("s1", "s2", "s3")
    budget: int = 240
    popsize: int = 30
    draws: int = 24
    holdout_draws: int = 24
    seed: int = 1
    rate_hz: float = 250.0
    tune_duration_s: float = 8.0
    holdout_duration_s: float = 0.0
    sigma0: float = 0.2
    workers: int = 3
    scheduler: str | None = None
    params_dir: Path = params.PARAMS_DIR
    start: Path | None = None
    limits: Limits = field(default_factory=Limits)
