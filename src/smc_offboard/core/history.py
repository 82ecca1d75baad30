"""Time histories of a flight or simulation: named columns of equal length.

The same columns are filled by the in-process simulator, the offboard process and the log
reader, so that metrics and figures are computed one way for all of them.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

import numpy as np

from smc_offboard.core.types import CHANNELS

STATE_COLUMNS = ("x", "y", "z", "vx", "vy", "vz", "phi", "theta", "psi", "p", "q", "r")
REFERENCE_COLUMNS = ("x_ref", "y_ref", "z_ref", "psi_ref", "phi_ref", "theta_ref")
COMMAND_COLUMNS = ("thrust_n", "tau_x_nm", "tau_y_nm", "tau_z_nm")
INTERNAL_COLUMNS = tuple(f"{k}_{c}" for k in ("sigma", "e", "edot", "ueq", "usw")
                         for c in CHANNELS)
COLUMNS = ("t_s", *STATE_COLUMNS, *REFERENCE_COLUMNS, *COMMAND_COLUMNS, "saturated",
           *INTERNAL_COLUMNS)


class Recorder:
    """Append rows of :data:`COLUMNS` (in that order) and turn them into arrays at the end."""

    def __init__(self, columns: tuple[str, ...] = COLUMNS) -> None:
        self.columns = columns
        self.rows: list[tuple[float, ...]] = []

    def append(self, row: Iterable[float]) -> None:
        self.rows.append(tuple(row))

    def arrays(self) -> dict[str, np.ndarray]:
        width = len(self.columns)
        if any(len(r) != width for r in self.rows):
            raise ValueError(f"every row must have {width} values")
        data = np.array(self.rows, dtype=float).reshape(-1, width)
        return {c: data[:, i] for i, c in enumerate(self.columns)}


def save_npz(path: Path, history: Mapping[str, np.ndarray], **meta: str) -> None:
    arrays: dict[str, Any] = {**history, **{f"meta_{k}": np.array(v) for k, v in meta.items()}}
    np.savez_compressed(path, **arrays)


def load_npz(path: Path) -> dict[str, np.ndarray]:
    with np.load(path) as f:
        return {k: f[k] for k in f.files if not k.startswith("meta_")}
