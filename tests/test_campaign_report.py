"""Campaign reports: the Wilson interval against its defining equation, and the sensitivity
ranking finding a planted cause of failure."""

from __future__ import annotations

import math

import numpy as np
import pytest
import yaml

from smc_offboard.campaign.report import Z95, cells, mutual_information, sensitivity, wilson
from smc_offboard.campaign.spec import draw, load_plan


@pytest.mark.parametrize(("k", "n"), [(0, 10), (3, 10), (8, 10), (10, 10), (1, 1), (517, 1000)])
def test_wilson_interval_solves_its_score_equation(k, n):
    """The Wilson bounds are the roots p of (p_hat - p)^2 = z^2 p (1 - p) / n."""
    p_hat = k / n
    a = 1 + Z95 ** 2 / n
    roots = np.sort(np.roots([a, -(2 * p_hat + Z95 ** 2 / n), p_hat ** 2]).real)
    assert wilson(k, n) == pytest.approx(tuple(roots), abs=1e-12)


def test_wilson_closed_forms_at_the_ends():
    z2 = Z95 ** 2
    assert wilson(0, 20)[0] == 0.0 and wilson(0, 20)[1] == pytest.approx(z2 / (20 + z2))
    assert wilson(20, 20)[0] == pytest.approx(20 / (20 + z2)) and wilson(20, 20)[1] == 1.0
    assert wilson(0, 0) == (0.0, 1.0)


def test_mutual_information_of_a_copied_and_an_independent_outcome():
    ok = np.array([True, False] * 50)
    assert mutual_information(ok.astype(int), ok) == pytest.approx(1.0)  # H of a fair coin
    assert mutual_information(np.repeat([0, 1], 50), ok) == pytest.approx(0.0, abs=1e-12)


def test_the_ranking_finds_the_parameter_that_causes_failure(tmp_path):
    """A synthetic campaign: the real draws of a spec, outcomes failing when mass > 1.1 x
    nominal and nothing else."""
    spec = tmp_path / "s.yaml"
    spec.write_text(yaml.safe_dump({
        "name": "planted", "scenarios": ["s2"], "controllers": ["sosmc"], "samples": 2000,
        "seed": 3, "duration_s": 0.1, "parameters": {
            "plant.mass_kg": {"uniform": "±20 %"}, "plant.ixx_kg_m2": {"uniform": "±20 %"},
            "scenario.disturbances[*].amplitude": {"uniform": "±50 %"},
            "control_rate_hz": {"choice": [100, 250, 500, 1000]}}}, allow_unicode=True))
    plan = load_plan(spec)
    d = [draw(plan, i) for i in range(2000)]
    rows = {p.name: np.array([x[p.name] for x in d]) for p in plan.parameters}
    ok = rows["plant.mass_kg"] <= 1.1
    n = len(ok)
    rows.update(sample=np.arange(n), scenario=np.full(n, "s2"), controller=np.full(n, "sosmc"),
                condition=np.full(n, "ideal"), bounded=np.ones(n, bool), success=ok,
                steps=np.full(n, 100))
    for a in ("x", "y", "z", "phi", "theta", "psi"):
        rows[f"rmse_{a}"] = np.where(ok, 0.01, 0.5)
        rows[f"max_abs_{a}"] = np.where(ok, 0.02, 1.0)
    (cell,) = cells(plan, rows)
    ranked = cell["sensitivity"]
    worst = cell["worst"][0]
    assert not worst["success"] and worst["parameters"]["plant.mass_kg"] > 1.1
    assert math.isclose(worst["rmse_xyz"], 0.5 * math.sqrt(3))
    assert ranked[0]["parameter"] == "plant.mass_kg"
    assert ranked[0]["mutual_information_bits"] > 0.5
    assert all(s["mutual_information_bits"] < 0.02 for s in ranked[1:])
    for b in ranked[0]["bins"]:  # binned success: 1 below 1.1, 0 above
        if b["hi"] <= 1.1:
            assert b["success_rate"] == 1.0
        if b["lo"] > 1.1:
            assert b["success_rate"] == 0.0
    assert cell["success_rate"] == pytest.approx(ok.mean())
    assert cell["ci95"] == pytest.approx(list(wilson(int(ok.sum()), n)))
    assert cell["rmse_p50"]["x"] == 0.01 and cell["rmse_p95"]["x"] == 0.5
    # three flights that left the bound come first, the earliest to leave it first
    rows["bounded"][[5, 6, 7]] = False
    rows["steps"][[5, 6, 7]] = [50, 10, 30]
    (cell,) = cells(plan, rows)
    assert [w["sample"] for w in cell["worst"][:3]] == [6, 7, 5]
    assert cell["rmse_p95"]["x"] == 0.5 and cell["bounded_rate"] == pytest.approx(1 - 3 / n)


def test_a_choice_parameter_gets_a_bin_per_value():
    v = np.repeat([50.0, 100.0, 1000.0], 40)
    ok = v > 60
    (s,) = sensitivity({"rate": v}, ok)
    assert [(b["lo"], b["success_rate"]) for b in s["bins"]] == [(50, 0), (100, 1), (1000, 1)]
    assert s["spread"] == 1.0
