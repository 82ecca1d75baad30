"""``smc-sim`` end to end: files written, the metrics JSON contract, one-line errors."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import yaml

from smc_offboard.cli.sim import main
from smc_offboard.core.params import PARAMS_DIR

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


# ----------------------------------------------------------------- rates, conditions, bench
@pytest.mark.parametrize("rate, why", [("0", "must be in (0, 1000] Hz"),
                                       ("-5", "must be in (0, 1000] Hz"),
                                       ("5000", "must be in (0, 1000] Hz"),
                                       ("300", "must divide the plant rate 1000 Hz")])
def test_a_control_rate_the_plant_cannot_hold_is_one_line_and_exit_2(tmp_path, capsys, rate,
                                                                        why):
    rc = main(["--scenario", str(_scenario(tmp_path)), "--rate", rate, "--out",
               str(tmp_path / "r"), "--quiet"])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1 and why in err[0]
    assert not (tmp_path / "r").exists()


def test_unknown_conditions_name_the_known_ones(tmp_path, capsys):
    rc = main(["--scenario", str(_scenario(tmp_path)), "--conditions", "stormy", "--out",
               str(tmp_path / "r"), "--quiet"])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1
    assert "unknown conditions 'stormy'" in err[0] and "windy" in err[0]


def test_version_is_printed(capsys):
    with pytest.raises(SystemExit) as ex:
        main(["--version"])
    assert ex.value.code == 0 and capsys.readouterr().out.startswith("smc-sim ")


def test_run_under_conditions_records_them_and_rounds_for_people(tmp_path, capsys):
    out = tmp_path / "run"
    rc = main(["--scenario", str(_scenario(tmp_path)), "--controller", "px4_cascade",
               "--conditions", "windy", "--seed", "5", "--actuator", "motors", "--rate", "250",
               "--out", str(out), "--json", "--quiet", "--no-figures"])
    captured = capsys.readouterr()
    assert rc == 0, captured.err
    m = json.loads(captured.out.strip().splitlines()[-1])
    assert (m["conditions"], m["seed"], m["control_rate_hz"]) == ("windy", 5, 250.0)
    line = captured.err.strip().splitlines()[-1]
    assert "RMSE x/y/z" in line and "0000000" not in line


@pytest.mark.slow
def test_bench_writes_its_files_and_does_not_depend_on_the_workers(tmp_path, capsys):
    sc = str(_scenario(tmp_path, duration_s=1.0))
    args = ["bench", "--scenarios", sc, "--controllers", "sosmc_hga,px4_cascade",
            "--conditions", "ideal,field", "--seeds", "2", "--quiet"]
    assert main([*args, "--out", str(tmp_path / "a"), "--workers", "1", "--json"]) == 0
    printed = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert main([*args, "--out", str(tmp_path / "b"), "--workers", "2", "--no-figures"]) == 0
    a = json.loads((tmp_path / "a" / "bench.json").read_text())
    b = json.loads((tmp_path / "b" / "bench.json").read_text())
    assert a["runs"] == b["runs"] == 2 * (1 + 2)  # ideal has one seed
    for ca, cb in zip(a["cells"], b["cells"], strict=True):
        assert ca["rmse"] == cb["rmse"] and ca["seeds"] == cb["seeds"]
        for ra, rb in zip(ca["runs"], cb["runs"], strict=True):
            assert {**ra, "wall_s": 0} == {**rb, "wall_s": 0}
    assert {c["controller"] for c in printed["cells"]} == {"sosmc_hga", "px4_cascade"}
    cell = a["cells"][0]
    assert set(cell["p95_abs_error"]) == {"x", "y", "z", "psi"}
    assert set(cell["power_above_20hz"]) == {"thrust", "tau_x", "tau_y", "tau_z"}
    md = (tmp_path / "a" / "bench.md").read_text()
    assert "## ideal" in md and "## field" in md and "px4_cascade" in md
    for name in ("rmse_bars", "command_psd"):
        assert (tmp_path / "a" / f"{name}.png").stat().st_size > 10_000


def test_bench_on_the_batch_engine_writes_the_scalar_engine_s_cells(tmp_path, capsys):
    """GIVEN a small grid (1 s of a scenario, a paper law and sosmc_hw, ideal and field, 2
    seeds) WHEN run with --engine batch and --engine scalar THEN both exit 0 and bench.json's
    runs are the same but their wall times (the laws of this grid are bit for bit:
    tests/test_bench_batch.py)."""
    sc = str(_scenario(tmp_path, duration_s=1.0))
    args = ["bench", "--scenarios", sc, "--controllers", "sosmc,sosmc_hw", "--conditions",
            "ideal,field", "--seeds", "2", "--quiet", "--no-figures", "--workers", "2"]
    cells = {}
    for engine in ("batch", "scalar"):
        assert main([*args, "--engine", engine, "--out", str(tmp_path / engine)]) == 0
        cells[engine] = json.loads((tmp_path / engine / "bench.json").read_text())["cells"]
    capsys.readouterr()
    assert len(cells["batch"]) == len(cells["scalar"]) == 4
    for ca, cb in zip(cells["batch"], cells["scalar"], strict=True):
        assert ca["rmse"] == cb["rmse"] and ca["seeds"] == cb["seeds"]
        for ra, rb in zip(ca["runs"], cb["runs"], strict=True):
            assert {**ra, "wall_s": 0} == {**rb, "wall_s": 0}


@pytest.mark.parametrize("extra, why", [
    (["--controllers", "sosmc,nosuch"], "unknown 'nosuch'"),
    (["--conditions", "ideal,stormy"], "unknown conditions 'stormy'"),
    (["--seeds", "0"], "--seeds and --workers must be >= 1"),
    (["--conditions", "px4-sih@nosuch"], "unknown vehicle 'nosuch'"),
])
def test_bench_bad_input_is_one_line_and_exit_2(tmp_path, capsys, extra, why):
    rc = main(["bench", "--out", str(tmp_path / "b"), "--quiet", *extra])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1 and why in err[0]


def test_vehicle_flag_flies_that_vehicle_file(tmp_path, capsys):
    """GIVEN --vehicle px4-sihsim-quadx (1.0 kg; the Pelican is 1.32 kg) THEN the run records it
    and its mean thrust over the flight is the 1 kg vehicle's weight m g (the net climb is
    small), not the Pelican's."""
    out = tmp_path / "run"
    rc = main(["--scenario", str(_scenario(tmp_path)), "--controller", "sosmc_hw",
               "--vehicle", "px4-sihsim-quadx", "--actuator", "motors", "--rate", "250",
               "--out", str(out), "--json", "--quiet", "--no-figures"])
    captured = capsys.readouterr()
    assert rc == 0, captured.err
    m = json.loads(captured.out.strip().splitlines()[-1])
    assert m["vehicle"] == "px4-sihsim-quadx"
    h = np.load(out / "history.npz")
    assert float(np.mean(h["thrust_n"])) == pytest.approx(1.0 * 9.80665, rel=0.15)


def test_bench_flies_a_condition_on_the_vehicle_it_names(tmp_path, capsys):
    """GIVEN --conditions ideal,ideal@px4-sihsim-quadx on a hover (s2 cut to 0.5 s) THEN the
    plain cell flies the Pelican (hover thrust m g = 1.32 g = 12.9 N) and the other SIH's
    1 kg quad (9.8 N): each range holds its own weight, and SIH's stays below the Pelican's."""
    rc = main(["bench", "--scenarios", str(_scenario(tmp_path)), "--controllers", "px4_cascade",
               "--conditions", "ideal,ideal@px4-sihsim-quadx", "--quiet", "--no-figures",
               "--workers", "1", "--out", str(tmp_path / "b"), "--json"])
    assert rc == 0
    cells = {c["conditions"]: c for c in json.loads(
        capsys.readouterr().out.strip().splitlines()[-1])["cells"]}
    for name, mass in (("ideal", 1.32), ("ideal@px4-sihsim-quadx", 1.0)):
        t = cells[name]["thrust_n"]
        assert t["min"] <= mass * 9.80665 <= t["max"], (name, t)
    assert cells["ideal@px4-sihsim-quadx"]["thrust_n"]["max"] < 1.2 * 9.80665


@pytest.mark.parametrize("cmd", [[], ["bench"]])
def test_an_out_that_is_a_file_is_one_line_and_exit_2(tmp_path, capsys, cmd):
    f = tmp_path / "taken"
    f.write_text("mine\n")
    rc = main([*cmd, "--scenario" if not cmd else "--scenarios", "s2", "--out", str(f),
               "--quiet", "--no-figures"])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1 and "exists and is not a directory" in err[0]
    assert f.read_text() == "mine\n"
