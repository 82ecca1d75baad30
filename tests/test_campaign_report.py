"""Campaign reports: the Wilson interval against its defining equation, and the sensitivity
ranking finding a planted cause of failure."""

from __future__ import annotations

import math

import numpy as np
import pytest
import yaml

from smc_offboard.campaign import answers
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


# --------------------------------------------------------------------------------------------
# report.md's answers, on a synthetic campaign whose answers are known by construction
# --------------------------------------------------------------------------------------------
N = 300
RATES = (50.0, 250.0, 500.0)


def _synthetic(tmp_path):
    """Two controllers paired on N samples (s2 even, s3 odd) under one condition.

    A = sosmc_hw succeeds iff mass <= 1.1 (RMSE x / y / z 0.01 / 0.02 / 0.03, else 0.3 each);
    B = px4_cascade succeeds iff the rate is not 50 Hz (RMSE 0.02 each at 500 Hz, 0.05 / 0.01
    / 0.01 at 250 Hz, else 0.4 each); sample 7 of B and samples 15, 16 of A leave the bound."""
    spec = tmp_path / "syn.yaml"
    spec.write_text(yaml.safe_dump({
        "name": "syn", "scenarios": ["s2", "s3"], "controllers": ["sosmc_hw", "px4_cascade"],
        "samples": N, "seed": 5, "duration_s": 0.1,
        "parameters": {"plant.mass_kg": {"uniform": "±20 %"},
                       "control_rate_hz": {"choice": list(RATES)}}}, allow_unicode=True))
    plan = load_plan(spec)
    mass = [0.8 + 0.4 * ((37 * i) % N) / (N - 1) for i in range(N)]
    rate = [RATES[i % 3] for i in range(N)]
    truth = {}  # (controller, sample) -> (bounded, success, (rmse x, y, z), steps)
    for i in range(N):
        ok = mass[i] <= 1.1
        truth["sosmc_hw", i] = (True, ok, (0.01, 0.02, 0.03) if ok else (0.3, 0.3, 0.3), 100)
        ok = rate[i] != 50.0
        r = {500.0: (0.02, 0.02, 0.02), 250.0: (0.05, 0.01, 0.01)}.get(rate[i], (0.4,) * 3)
        truth["px4_cascade", i] = (True, ok, r, 100)
    for c, i, steps in (("px4_cascade", 7, 33), ("sosmc_hw", 15, 50), ("sosmc_hw", 16, 99)):
        truth[c, i] = (False, False, (math.inf,) * 3, steps)
    assert mass[15] > 1.1 and mass[16] > 1.1  # their failures are the mass's anyway
    keys = sorted(truth, key=lambda k: (k[1], k[0] != "sosmc_hw"))
    rows = {"sample": np.array([i for _, i in keys]),
            "scenario": np.array(["s2" if i % 2 == 0 else "s3" for _, i in keys]),
            "controller": np.array([c for c, _ in keys]),
            "condition": np.full(len(keys), "ideal"),
            "plant.mass_kg": np.array([mass[i] for _, i in keys]),
            "control_rate_hz": np.array([rate[i] for _, i in keys]),
            "bounded": np.array([truth[k][0] for k in keys]),
            "success": np.array([truth[k][1] for k in keys]),
            "steps": np.array([truth[k][3] for k in keys])}
    for j, a in enumerate("xyz"):
        rows[f"rmse_{a}"] = np.array([truth[k][2][j] for k in keys])
    for a in ("phi", "theta", "psi"):
        rows[f"rmse_{a}"] = np.zeros(len(keys))
    return plan, rows, truth, mass, rate


def test_answers_success_per_controller_and_scenario(tmp_path):
    plan, rows, truth, _, _ = _synthetic(tmp_path)
    got = {(s["scenario"], s["controller"]): s for s in answers.success_by_scenario(plan, rows)}
    assert list(got) == [("s2", "sosmc_hw"), ("s2", "px4_cascade"), ("s3", "sosmc_hw"),
                         ("s3", "px4_cascade")]
    for (sc, c), s in got.items():
        mine = [truth[c, i][1] for i in range(N) if (i % 2 == 0) == (sc == "s2")]
        assert s["flights"] == len(mine) == N // 2 and s["successes"] == sum(mine)
        assert s["success_rate"] == sum(mine) / len(mine)
        assert s["ci95"] == list(wilson(sum(mine), len(mine)))


def test_answers_worst_case_per_controller(tmp_path):
    plan, rows, _, mass, rate = _synthetic(tmp_path)
    w = answers.worst_flight(plan, rows, "sosmc_hw")  # two unbounded: the earlier (50 steps)
    assert (w["sample"], w["bounded"], w["steps"], w["scenario"]) == (15, False, 50, "s3")
    assert w["parameters"] == {"plant.mass_kg": mass[15], "control_rate_hz": rate[15]}
    assert answers.worst_flight(plan, rows, "px4_cascade")["sample"] == 7
    rows["bounded"][:] = True  # all bounded: the largest RMSE, one planted at sample 40
    big = (rows["sample"] == 40) & (rows["controller"] == "sosmc_hw")
    for a in "xyz":
        rows[f"rmse_{a}"] = np.where(np.isfinite(rows[f"rmse_{a}"]), rows[f"rmse_{a}"], 0.0)
        rows[f"rmse_{a}"][big] = 0.6
    w = answers.worst_flight(plan, rows, "sosmc_hw")
    assert (w["sample"], w["rmse"]) == (40, {"x": 0.6, "y": 0.6, "z": 0.6})
    assert w["rmse_xyz"] == pytest.approx(0.6 * math.sqrt(3))


def test_answers_the_parameter_that_breaks_each_controller(tmp_path):
    plan, rows, _, _, _ = _synthetic(tmp_path)
    a = answers.breaking_parameter(plan, rows, "sosmc_hw")
    assert a["parameter"] == "plant.mass_kg" and a["next"] == "control_rate_hz"
    assert a["worst_bin"]["success_rate"] == 0.0 and a["worst_bin"]["lo"] >= 1.1
    assert a["best_bin"]["success_rate"] == 1.0 and a["best_bin"]["hi"] <= 1.1
    b = answers.breaking_parameter(plan, rows, "px4_cascade")
    assert b["parameter"] == "control_rate_hz"
    assert (b["worst_bin"]["lo"], b["worst_bin"]["hi"], b["worst_bin"]["success_rate"]) == (
        50.0, 50.0, 0.0)
    assert b["best_bin"]["lo"] == 500.0 and b["best_bin"]["success_rate"] == 1.0
    rows["success"][rows["controller"] == "px4_cascade"] = True  # nothing breaks it now
    assert answers.breaking_parameter(plan, rows, "px4_cascade") is None


def test_answers_the_paired_difference_per_scenario(tmp_path):
    plan, rows, truth, _, _ = _synthetic(tmp_path)
    got = answers.paired(plan, rows)
    assert [(p["a"], p["b"], p["scenario"]) for p in got] == [
        ("sosmc_hw", "px4_cascade", "s2"), ("sosmc_hw", "px4_cascade", "s3")]
    for p in got:
        samples = [i for i in range(N) if (i % 2 == 0) == (p["scenario"] == "s2")]
        counts = {"a": 0, "b": 0, "tie": 0, "fail": 0}
        diffs = []
        for i in samples:
            (ba, oka, ra, _), (bb, okb, rb, _) = truth["sosmc_hw", i], truth["px4_cascade", i]
            ma, mb = max(ra), max(rb)
            if not oka and not okb:
                counts["fail"] += 1
            elif oka and (not okb or ma < mb):
                counts["a"] += 1
            elif okb and (not oka or mb < ma):
                counts["b"] += 1
            else:
                counts["tie"] += 1
            if ba and bb:
                diffs.append(ma - mb)
        assert (p["pairs"], p["a_wins"], p["b_wins"], p["ties"], p["both_fail"]) == (
            len(samples), counts["a"], counts["b"], counts["tie"], counts["fail"])
        assert counts["a"] and counts["b"] and counts["fail"]  # the construction has each
        diffs.sort()
        assert p["both_bounded"] == len(diffs)
        for q, v in p["diff_quantiles"].items():  # inverted CDF: the ceil(q n)-th smallest
            assert v == diffs[math.ceil(q * len(diffs)) - 1]
        assert p["a_lower_fraction"] == sum(d < 0 for d in diffs) / len(diffs)
    s3 = got[1]  # sample 7 (s3): B unbounded, A bounded; 15: A unbounded; 16 is s2
    assert (s3["only_a_unbounded"], s3["only_b_unbounded"]) == (1, 1)
    assert (got[0]["only_a_unbounded"], got[0]["only_b_unbounded"]) == (1, 0)


def test_answers_section_of_the_report(tmp_path):
    plan, rows, _, mass, rate = _synthetic(tmp_path)
    md = answers.markdown(plan, rows, ["smc-sim campaign syn.yaml --out runs/syn"])
    assert "```sh\nsmc-sim campaign syn.yaml --out runs/syn\n```" in md
    succ = {(s["scenario"], s["controller"]): s for s in answers.success_by_scenario(plan, rows)}
    s2 = succ["s2", "sosmc_hw"]
    assert f"{100 * s2['success_rate']:.1f} %" in md.split("| s2 |")[1].split("\n")[0]
    assert ("- **sosmc_hw**: sample 15 (s3, ideal): unbounded after 50 steps; "
            f"control_rate_hz = {rate[15]:g}, plant.mass_kg = ×{mass[15]:.4g}") in md
    assert "- **sosmc_hw**: `plant.mass_kg`" in md and "- **px4_cascade**: `control_rate_hz`" in md
    assert "### Paired: sosmc_hw against px4_cascade on the same draws" in md
    p = answers.paired(plan, rows)[0]
    line = next(x for x in md.splitlines() if x.startswith("| s2 | ideal |"))
    assert f"| {p['pairs']} | {100 * p['a_wins'] / p['pairs']:.1f} % |" in line
