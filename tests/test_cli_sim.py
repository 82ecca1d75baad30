"""``smc-sim`` end to end: files written, the metrics JSON contract, one-line errors."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import yaml

from smc_offboard.cli.sim import main
from smc_offboard.params import PARAMS_DIR

KEYS = {"scenario", "controller", "duration_s", "rmse", "iae", "settle_s", "chattering",
        "thrust_n", "saturated_fraction", "wall_s"}
FIGURES = ("trajectory_3d", "sliding", "errors", "error_rates", "controls")


def _scenario(tmp_path: Path, duration_s: float = 0.5, **changes) -> Path:
    d = yaml.safe_load((PARAMS_DIR / "scenarios" / "s2.yaml").read_text())
    d.update(duration_s=duration_s, **changes)
    p = tmp_path / "short.yaml"
    p.write_text(yaml.safe_dump(d))
    return p


def test_run_writes_history_metrics_figures_and_prints_the_json_last(tmp_path, capsys):
    out = tmp_path / "run"
    rc = main(["--scenario", str(_scenario(tmp_path)), "--controller", "sosmc_hga", "--out",
               str(out), "--json", "--quiet"])
    captured = capsys.readouterr()
    assert rc == 0, captured.err
    printed = json.loads(captured.out.strip().splitlines()[-1])
    assert KEYS <= set(printed)
    assert set(printed["rmse"]) == {"x", "y", "z", "psi"}
    assert set(printed["chattering"]) == {"thrust", "tau_x", "tau_y", "tau_z"}
    assert (printed["scenario"], printed["controller"]) == ("s2", "sosmc_hga")
    assert printed["duration_s"] == pytest.approx(0.5)
    assert json.loads((out / "metrics.json").read_text())["rmse"] == printed["rmse"]
    assert (out / "history.npz").stat().st_size > 0
    for name in FIGURES:
        assert (out / f"{name}.png").stat().st_size > 10_000


def test_compare_overlays_the_controllers_and_writes_one_table(tmp_path, capsys):
    out = tmp_path / "cmp"
    rc = main(["compare", "--scenario", str(_scenario(tmp_path)), "--controllers", "sosmc",
               "fosmc", "--out", str(out), "--quiet", "--actuator", "motors"])
    assert rc == 0, capsys.readouterr().err
    rows = [r for r in (out / "table.md").read_text().splitlines() if r.startswith("| s2")]
    assert [r.split("|")[2].strip() for r in rows] == ["sosmc", "fosmc"]
    assert all("motors" in r for r in rows)
    for sub in ("sosmc", "fosmc", "."):
        assert (out / sub / "errors.png").stat().st_size > 10_000


def test_table_is_one_markdown_row_per_scenario_and_controller(tmp_path, capsys):
    sc = _scenario(tmp_path)
    rc = main(["table", "--scenarios", str(sc), "--controllers", "sosmc", "sosmc_hga",
               "--out", str(tmp_path / "t"), "--quiet", "--no-figures"])
    printed = capsys.readouterr().out
    assert rc == 0
    assert printed.count("| s2 |") == 2
    assert len(json.loads((tmp_path / "t" / "metrics.json").read_text())) == 2


@pytest.mark.parametrize(("changes", "key"), [
    ({"ts_s": -1.0}, "ts_s"),
    ({"trajectory": {"kind": "spiral"}}, "trajectory.kind"),
    ({"bogus": 1}, "bogus"),
])
def test_a_bad_scenario_file_is_one_line_and_exit_2(tmp_path, capsys, changes, key):
    sc = _scenario(tmp_path, **changes)
    rc = main(["--scenario", str(sc), "--out", str(tmp_path / "x"), "--quiet"])
    err = capsys.readouterr().err.strip()
    assert rc == 2
    assert len(err.splitlines()) == 1 and "Traceback" not in err
    assert str(sc) in err and key in err
    assert not (tmp_path / "x" / "metrics.json").exists()
