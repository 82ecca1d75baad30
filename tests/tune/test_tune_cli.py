"""``smc-sim tune``: bad input is one line and exit 2, nothing written; a small tune run (in
this process) improves a deliberately bad start, writes a point of the segment from the start to
CMA-ES's mean no worse on the whole nominal flights, and its gains file, read by the project's
loader, gives the reported objective again on re-evaluation."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import yaml

from smc_offboard.cli.sim import main
from smc_offboard.core import params
from smc_offboard.tune.config import TuneConfig
from smc_offboard.tune.evaluate import Evaluator
from smc_offboard.tune.objective import score
from smc_offboard.tune.run import evaluate_holdout, load_problem

SMALL = ["--scenarios", "s1", "--conditions", "ideal", "--tune-duration", "2",
         "--holdout-duration", "2", "--popsize", "6", "--draws", "2", "--holdout-draws", "3",
         "--budget", "48", "--sigma0", "0.5", "--workers", "0", "--no-figures", "--quiet"]


def _bad(argv: list[str], capsys: pytest.CaptureFixture[str], out: Path) -> str:
    assert main(["tune", *argv, "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1
    assert not out.exists()
    return err


def test_bad_input_is_one_line_and_exit_2(tmp_path: Path,
                                          capsys: pytest.CaptureFixture[str]) -> None:
    raw = yaml.safe_load((params.PARAMS_DIR / "vehicle.yaml").read_text())
    bad = tmp_path / "bad.yaml"
    bad.write_text(yaml.safe_dump({**raw, "arm_lenght_m": 0.2}))
    out = tmp_path / "out"
    err = _bad(["--vehicle", str(bad)], capsys, out)
    assert str(bad) in err and "arm_lenght_m" in err
    for budget in ("0", "-3"):
        assert "--budget" in _bad(["--vehicle", "ardupilot-quad", "--budget", budget], capsys,
                                  out)
    assert "s9" in _bad(["--vehicle", "ardupilot-quad", "--scenarios", "s1,s9"], capsys, out)


def test_a_small_tune_improves_a_bad_start_and_its_file_reproduces(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    hand = yaml.safe_load((params.PARAMS_DIR / "gains" / "sosmc_hw.yaml").read_text())
    # sluggish: the altitude surface and the x-y loop at a quarter of the hand gains
    hand["c"]["z"], hand["xy_kp_1_s2"], hand["xy_kd_1_s"] = 0.5, 2.25, 1.5
    start = tmp_path / "bad_gains.yaml"
    start.write_text(yaml.safe_dump(hand))
    out = tmp_path / "tuned"
    assert main(["tune", "--vehicle", "ardupilot-quad", "--start", str(start), "--out",
                 str(out), *SMALL]) == 0
    obj = json.loads((out / "tune.json").read_text())
    h = obj["holdout"]
    assert h["objective_after"] < 0.8 * h["objective_before"]
    md = (out / "tune.md").read_text()
    assert md.count("| s1 |") == 1
    # the nominal flight (the file's vehicle, ideal) is scored beside the draws, both sides
    row = h["scenarios"][0]
    assert row["after"]["nominal_rmse_m"]["z"] < row["before"]["nominal_rmse_m"]["z"]
    assert isinstance(h["better_everywhere"], bool) and "Better on every criterion" in md
    # what is written is a point of the segment start -> final mean, no nominal axis of the
    # whole flights worse than (O2) allows: 1.1 x max(the start's, 1 mm)
    sel = obj["selection"]
    assert sel["fractions"][-1] == 0.0 and sel["chosen_fraction"] in sel["fractions"]
    assert obj["best"] == sel["values"][sel["fractions"].index(sel["chosen_fraction"])]
    assert sel["seed"] not in (1, h["seed"]) and len(sel["indices"]) == 3
    for axis in "xyz":
        assert row["after"]["nominal_rmse_m"][axis] <= 1.1 * max(
            row["before"]["nominal_rmse_m"][axis], 0.001)
    assert "| a | validation objective" in md
    text = (out / "gains" / "sosmc_hw.yaml").read_text()
    assert "# vehicle: ardupilot-quad" in text and "# cma_version:" in text
    loaded = params.load_gains("sosmc_hw", out)
    # DIR is a parameter directory: the tuned vehicle as its vehicle.yaml, the rest copied
    assert params.load_vehicle(out) == params.load_vehicle(vehicle="ardupilot-quad")
    assert params.load_position_loop(out) == params.load_position_loop()
    cfg = TuneConfig("ardupilot-quad", out, "ideal", ("s1",), 48, 6, 2, 3,
                     tune_duration_s=2.0, holdout_duration_s=2.0, workers=0,
                     start=start)
    p = load_problem(cfg)
    draws, nominal = evaluate_holdout(p, Evaluator(), [p.start, loaded])
    again = score(draws, cfg.limits, nominal, ref=0)
    assert again.objective[1] == pytest.approx(h["objective_after"], rel=1e-12)
    assert again.objective[0] == pytest.approx(h["objective_before"], rel=1e-12)
    assert again.penalised[1] == pytest.approx(h["penalised_after"], rel=1e-12)
    assert again.nominal_rmse is not None
    assert again.nominal_rmse[0, 1, 2] == pytest.approx(row["after"]["nominal_rmse_m"]["z"],
                                                        rel=1e-12)
