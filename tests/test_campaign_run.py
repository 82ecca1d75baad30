"""``smc-sim campaign`` on Dask: the summary contract, identical rows whatever the workers
(1, 2, a real scheduler with two worker processes), resume after a partial or interrupted run,
a changed spec refused, a scheduler that does not answer."""

from __future__ import annotations

import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pyarrow.parquet as pq
import pytest
import yaml

from smc_offboard.batch import run_batch, run_scalar
from smc_offboard.campaign import run_campaign
from smc_offboard.campaign import runner as campaign_runner
from smc_offboard.campaign.spec import draw, load_plan, setups
from smc_offboard.cli.sim import main
from smc_offboard.core.params_check import ParamError

SPEC = {"name": "tiny", "scenarios": ["s2", "s3"], "controllers": ["sosmc", "sosmc_hga"],
        "conditions": ["ideal", "px4-ekf"], "samples": 8, "seed": 11, "chunk_size": 2,
        "duration_s": 0.3, "tolerance": {"x": 0.02, "y": 0.02, "z": 0.02},
        "parameters": {"plant.mass_kg": {"uniform": "±20 %"},
                       "scenario.disturbances[*].amplitude": {"uniform": "±50 %"},
                       "control_rate_hz": {"choice": [50, 250, 1000]}}}
CHUNKS = 4
TOP_KEYS = {"samples", "vehicle_steps", "wall_s", "workers", "cells"}


def _write_spec(path: Path, **changes) -> Path:
    path.write_text(yaml.safe_dump({**SPEC, **changes}, allow_unicode=True))
    return path


def _tables(out: Path) -> list:
    return [pq.read_table(out / "chunks" / f"chunk-{c:06d}.parquet") for c in range(CHUNKS)]


def _same_rows(a: Path, b: Path) -> None:
    for ta, tb in zip(_tables(a), _tables(b), strict=True):
        assert ta.equals(tb)


def _cells_without_timing(out: Path) -> list:
    return json.loads((out / "summary.json").read_text())["cells"]


@pytest.fixture(scope="module")
def reference(tmp_path_factory) -> tuple[Path, Path]:
    d = tmp_path_factory.mktemp("campaign")
    spec = _write_spec(d / "tiny.yaml")
    run_campaign(spec, d / "ref", workers=1, figures=False, quiet=True)
    return spec, d / "ref"


def test_two_workers_give_the_rows_of_one_and_the_json_contract(reference, tmp_path, capsys):
    spec, ref = reference
    out = tmp_path / "two"
    rc = main(["campaign", str(spec), "--out", str(out), "--workers", "2", "--json"])
    captured = capsys.readouterr()
    assert rc == 0, captured.err
    assert "samples/s" in captured.err and "ETA" in captured.err and "8/8 samples" in captured.err
    printed = json.loads(captured.out.strip().splitlines()[-1])
    assert set(printed) == TOP_KEYS
    assert printed == json.loads((out / "summary.json").read_text())
    assert printed["samples"] == 8 and printed["workers"] == 2
    assert len(printed["cells"]) == 2 * 2 * 2  # scenarios x controllers x conditions
    for c in printed["cells"]:
        assert {"scenario", "controller", "condition", "success_rate", "ci95", "rmse_p50",
                "rmse_p95"} <= set(c)
        assert set(c["rmse_p50"]) == {"x", "y", "z", "phi", "theta", "psi"}
        assert c["flights"] == 4 and 0.0 <= c["ci95"][0] <= c["ci95"][1] <= 1.0
    rows = sum(t.num_rows for t in _tables(out))
    assert rows == 8 * 2 * 2
    assert printed["vehicle_steps"] == sum(sum(t.column("steps").to_pylist())
                                           for t in _tables(out))
    _same_rows(ref, out)
    assert printed["cells"] == _cells_without_timing(ref)
    report = (out / "report.md").read_text()
    assert "## Success rate" in report and "Wilson" in report and "## Worst samples" in report
    assert f"```sh\nsmc-sim campaign {spec} --out {out} --workers 2\n```" in report
    for answer in ("### Success rate per controller and scenario", "### Worst case per "
                   "controller", "### What breaks each controller",
                   "### Paired: sosmc against sosmc_hga on the same draws"):
        assert answer in report
    for f in ("rmse_violins.png", "scatter_ideal.png", "success_s3_px4-ekf.png"):
        assert (out / f).stat().st_size > 0


def _layout(plan) -> list[int]:
    """The samples in chunk order as the layout says: by scenario (index mod 2), then by
    control rate fastest first (decimation 1000 / rate), then by index."""
    rate = {i: draw(plan, i)["control_rate_hz"] for i in range(SPEC["samples"])}
    return sorted(rate, key=lambda i: (i % 2, 1000.0 / rate[i], i))


def test_a_chunk_holds_samples_alike_in_scenario_and_rate_and_rows_read_by_sample(reference):
    spec, ref = reference
    plan = load_plan(spec)
    order = _layout(plan)
    assert order != sorted(order)  # the draws do reorder these samples
    keys = {"controller": SPEC["controllers"], "condition": SPEC["conditions"]}
    flights = [(c, d) for c in keys["controller"] for d in keys["condition"]]
    for c, table in enumerate(_tables(ref)):
        got = table.to_pydict()
        mine = sorted(order[2 * c:2 * c + 2])
        assert got["sample"] == [i for i in mine for _ in flights]
        assert list(zip(got["controller"], got["condition"], strict=True)) == flights * 2
    rows = campaign_runner.read_rows(plan, ref)
    assert rows["sample"].tolist() == [i for i in range(8) for _ in flights]
    assert list(zip(rows["controller"], rows["condition"], strict=True)) == flights * 8


def test_no_chunk_spans_two_scenarios_and_none_exceeds_chunk_size(tmp_path):
    # 7 samples on 2 scenarios: 0, 2, 4, 6 fly s2 and 1, 3, 5 s3; 3 at a time within each:
    # chunks of 3 and 1 for s2, of 3 for s3 (index order would mix them: 0-2, 3-5, 6)
    plan = load_plan(_write_spec(tmp_path / "seven.yaml", samples=7, chunk_size=3))
    chunks = [plan.chunk(c) for c in range(plan.n_chunks)]
    assert sorted(len(c) for c in chunks) == [1, 3, 3]
    assert sorted(i for c in chunks for i in c) == list(range(7))
    assert all(len({i % 2 for i in c}) == 1 for c in chunks)


def test_the_costliest_chunks_are_submitted_first(tmp_path):
    # one sample per chunk: s1 flies 20 s, s2 and s3 40 s, so s1's chunk costs half the others
    plan = load_plan(_write_spec(tmp_path / "cost.yaml", scenarios=["s1", "s2", "s3"],
                                 samples=3, chunk_size=1, duration_s=0.0,
                                 parameters={"plant.mass_kg": {"uniform": "±20 %"}}))
    costs = [campaign_runner.chunk_cost(plan, c) for c in range(3)]
    assert [plan.chunk(c) for c in range(3)] == [[0], [1], [2]]
    assert costs[1] == costs[2] == pytest.approx(2 * costs[0], rel=1e-12)
    assert campaign_runner.submission_order(plan, [0, 1, 2]) == [1, 2, 0]
    assert campaign_runner.submission_order(plan, [0, 2]) == [2, 0]


def test_a_directory_of_another_chunk_layout_is_refused(reference, tmp_path, monkeypatch):
    spec, ref = reference
    out = tmp_path / "layout"
    shutil.copytree(ref, out)
    plan = load_plan(spec)
    assert campaign_runner.check_dir(plan, out)
    monkeypatch.setattr(campaign_runner, "CHUNK_LAYOUT", "samples in index order")
    with pytest.raises(ParamError, match="holds another campaign"):
        campaign_runner.check_dir(plan, out)


def test_a_row_is_reproduced_by_flying_its_sample_alone(reference):
    spec, ref = reference
    plan = load_plan(spec)
    rows = pq.read_table(ref / "chunks" / "chunk-000002.parquet").to_pylist()
    row = next(r for r in rows if r["condition"] == "px4-ekf" and r["controller"] == "sosmc")
    i = row["sample"]
    assert i in _layout(plan)[4:6]
    assert {k: row[k] for k in draw(plan, i)} == draw(plan, i)
    flight = next(f for f in setups(plan, i)
                  if f.controller == "sosmc" and f.condition == "px4-ekf")
    (o,) = run_batch([flight.setup])  # alone, not in its chunk of 8 flights
    assert row["bounded"] == o.bounded and row["steps"] == o.steps
    assert {a: row[f"rmse_{a}"] for a in o.rmse} == o.rmse  # exactly
    assert {a: row[f"max_abs_{a}"] for a in o.max_abs} == o.max_abs
    ref = run_scalar(flight.setup)  # and the scalar simulator agrees
    assert ref.bounded == o.bounded
    for a in o.rmse:
        assert o.rmse[a] == pytest.approx(ref.rmse[a], rel=1e-9, abs=1e-12)


def test_a_partial_directory_is_resumed_flying_only_what_is_missing(reference, tmp_path,
                                                                    capsys):
    spec, ref = reference
    out = tmp_path / "partial"
    shutil.copytree(ref, out)
    chunks = out / "chunks"
    kept = chunks / "chunk-000000.parquet"
    kept_mtime = kept.stat().st_mtime_ns
    (chunks / "chunk-000001.parquet").unlink()
    (chunks / "chunk-000003.parquet").unlink()
    damaged = chunks / "chunk-000002.parquet"
    damaged.write_bytes(damaged.read_bytes()[:100])  # a torn file is not done
    (chunks / ".chunk-000001.parquet.999.tmp").write_bytes(b"half")  # an interrupted write
    (out / "summary.json").unlink()
    rc = main(["campaign", str(spec), "--out", str(out), "--workers", "1", "--no-figures"])
    err = capsys.readouterr().err
    assert rc == 0, err
    assert "resuming: 1 of 4 chunks" in err
    assert kept.stat().st_mtime_ns == kept_mtime
    assert (f"smc-sim campaign {spec} --out {out} --workers 1 --no-figures\n# 1 of 4 chunks "
            "were already in") in (out / "report.md").read_text()
    _same_rows(ref, out)
    assert _cells_without_timing(out) == _cells_without_timing(ref)


@pytest.mark.slow  # two CLI processes with a LocalCluster each: about 25 s on 2 busy cores
def test_an_interrupted_campaign_resumes_with_the_same_command(reference, tmp_path):
    n = 12  # one-sample chunks: the interrupt (50 ms after the first) finds 11 still to fly
    spec = _write_spec(tmp_path / "longer.yaml", samples=n, chunk_size=1, conditions=["ideal"])
    out = tmp_path / "interrupted"
    cmd = [str(Path(sys.executable).with_name("smc-sim")), "campaign", str(spec), "--out",
           str(out), "--workers", "1", "--no-figures"]
    # SIGINT as a terminal's Ctrl-C: a pytest-xdist worker ignores it, and a child would inherit
    # that (Python then installs no KeyboardInterrupt handler)
    proc = subprocess.Popen([*cmd], stderr=subprocess.PIPE, text=True,
                            cwd=Path(__file__).parents[1],
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and not list((out / "chunks").glob("chunk-*.parquet")):
        time.sleep(0.05)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    done = sorted((out / "chunks").glob("chunk-*.parquet"))
    assert 1 <= len(done) < n
    assert not (out / "summary.json").exists()
    again = subprocess.run(cmd, capture_output=True, text=True, timeout=300,
                           cwd=Path(__file__).parents[1])
    assert again.returncode == 0, again.stderr
    assert f"resuming: {len(done)} of {n} chunks" in again.stderr
    plan = load_plan(spec)
    for c in range(n):  # every chunk as flown in one piece here, without Dask
        expected = campaign_runner._table(plan, campaign_runner.run_chunk(plan, c))
        assert pq.read_table(out / "chunks" / f"chunk-{c:06d}.parquet").equals(expected)


def test_a_changed_spec_under_an_existing_directory_is_refused(reference, tmp_path, capsys):
    spec, ref = reference
    out = tmp_path / "changed"
    shutil.copytree(ref, out)
    before = {p.name: p.read_bytes() for p in (out / "chunks").iterdir()}
    changed = _write_spec(tmp_path / "changed.yaml", seed=12)
    rc = main(["campaign", str(changed), "--out", str(out), "--workers", "1"])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and len(err.splitlines()) == 1 and "holds another campaign" in err, err
    assert {p.name: p.read_bytes() for p in (out / "chunks").iterdir()} == before


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def test_a_real_dask_cluster_gives_the_rows_of_the_local_run(reference, tmp_path, capsys):
    """``dask scheduler`` and two ``dask worker`` processes on loopback, as a cluster of many
    machines would run them."""
    from dask.distributed import Client

    spec, ref = reference
    addr = f"tcp://127.0.0.1:{_free_port()}"
    common = ["--no-dashboard"]
    procs = [subprocess.Popen([sys.executable, "-m", "distributed.cli.dask_scheduler",
                               "--host", "127.0.0.1", "--port", addr.rsplit(":", 1)[1],
                               *common], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)]
    try:
        for i in range(2):
            procs.append(subprocess.Popen(
                [sys.executable, "-m", "distributed.cli.dask_worker", addr, "--nthreads", "1",
                 "--no-nanny", "--host", "127.0.0.1", "--local-directory",
                 str(tmp_path / f"w{i}"),
                 *common], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
        with Client(addr, timeout="60s") as client:
            client.wait_for_workers(2, timeout=120)
        out = tmp_path / "cluster"
        rc = main(["campaign", str(spec), "--out", str(out), "--scheduler", addr, "--json",
                   "--no-figures"])
        captured = capsys.readouterr()
        assert rc == 0, captured.err
        printed = json.loads(captured.out.strip().splitlines()[-1])
        assert printed["workers"] == 2
        _same_rows(ref, out)
        assert printed["cells"] == _cells_without_timing(ref)
    finally:
        for p in reversed(procs):
            p.terminate()
        for p in procs:
            try:
                p.wait(timeout=30)
            except subprocess.TimeoutExpired:
                p.kill()


def test_a_scheduler_that_does_not_answer_is_one_line_and_exit_2(reference, tmp_path, capsys,
                                                                 monkeypatch):
    spec, _ = reference
    monkeypatch.setattr(campaign_runner, "CONNECT_TIMEOUT_S", 2.0)
    with socket.socket() as silent:  # accepts connections (backlog) and never speaks
        silent.bind(("127.0.0.1", 0))
        silent.listen(8)
        addr = f"tcp://127.0.0.1:{silent.getsockname()[1]}"
        out = tmp_path / "nowhere"
        started = time.monotonic()
        rc = main(["campaign", str(spec), "--out", str(out), "--scheduler", addr])
        elapsed = time.monotonic() - started
    err = capsys.readouterr().err.strip()
    assert rc == 2 and len(err.splitlines()) == 1, err
    assert addr in err and "no Dask scheduler answered" in err
    assert elapsed < 60  # bounded: the connect timeout, not forever
    assert not out.exists()


def test_the_cli_refuses_workers_below_one_and_workers_with_a_scheduler(reference, capsys,
                                                                         tmp_path):
    spec, _ = reference
    assert main(["campaign", str(spec), "--out", str(tmp_path / "a"), "--workers", "0"]) == 2
    assert main(["campaign", str(spec), "--out", str(tmp_path / "b"), "--workers", "2",
                 "--scheduler", "tcp://127.0.0.1:1"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 2 and all(line.startswith("smc-sim: --workers") for line in err)
    assert os.listdir(tmp_path) == []
