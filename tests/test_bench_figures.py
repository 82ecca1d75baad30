"""``smc-sim bench``'s RMSE bars: the bar is the seeds' mean of |(x, y, z)| and its error bar
their range, also for a cell whose seeds err on different axes (the norm of the per-axis means
is then below every seed's norm: the lower error bar was negative and matplotlib refused)."""

from __future__ import annotations

import math

from smc_offboard.analysis.plots import bench_figures


def _run(x: float, y: float) -> dict:
    return {"rmse": {"x": x, "y": y, "z": 0.0, "psi": 0.0}}


def test_a_cell_whose_seeds_err_on_different_axes_gets_its_bars(tmp_path):
    runs = [_run(1.0, 0.0), _run(0.0, 1.0)]  # norms 1 and 1; the per-axis means' norm 0.71
    cell = {"scenario": "s1", "controller": "sosmc_hw", "conditions": "ideal", "runs": runs,
            "rmse": {"x": 0.5, "y": 0.5, "z": 0.0, "psi": 0.0}, "rmse_xyz_range": [1.0, 1.0],
            "seeds": [1, 2], "failed": []}
    assert math.hypot(0.5, 0.5) < 1.0
    bench_figures([cell], [], tmp_path)
    assert (tmp_path / "rmse_bars.png").stat().st_size > 5_000
