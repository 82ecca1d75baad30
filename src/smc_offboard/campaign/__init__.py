"""Robustness campaigns (issue 12): Monte Carlo over a vehicle's and its world's uncertainty,
run on Dask (an embedded LocalCluster or an existing cluster), written as Parquet chunks, and
reported per (scenario, controller, condition): success rate, error quantiles, worst samples
and the sensitivity of failure to each parameter.

Modules: :mod:`.spec` (the spec and the (seed, index) samples), :mod:`.runner` (Dask, chunks,
resume), :mod:`.report` (summary.json, report.md), :mod:`.answers` (report.md's answers:
per controller and the paired comparison), :mod:`.figures`; :mod:`.targets` (paths into the
parameter objects).
"""

from __future__ import annotations

import json
import shlex
from pathlib import Path
from typing import Any

from smc_offboard.campaign.spec import Plan, load_plan
from smc_offboard.core import params
from smc_offboard.sim.bench import json_safe


def command(spec_path: str | Path, out: Path, workers: int | None, scheduler: str | None,
            params_dir: Path, figures: bool) -> str:
    """The ``smc-sim campaign`` command line of these arguments."""
    words = ["smc-sim", "campaign", str(spec_path), "--out", str(out)]
    if workers is not None:
        words += ["--workers", str(workers)]
    if scheduler is not None:
        words += ["--scheduler", scheduler]
    if Path(params_dir).resolve() != params.PARAMS_DIR.resolve():
        words += ["--params", str(params_dir)]
    if not figures:
        words.append("--no-figures")
    return shlex.join(words)


def run_campaign(spec_path: str | Path, out: Path, workers: int | None = None,
                 scheduler: str | None = None, params_dir: Path = params.PARAMS_DIR,
                 figures: bool = True, quiet: bool = False) -> dict[str, Any]:
    """Load, fly (what is not done yet), report; the summary object."""
    from smc_offboard.campaign import answers, report, runner

    plan = load_plan(spec_path, params_dir)
    info = runner.run(plan, out, workers, scheduler, quiet)
    rows = runner.read_rows(plan, out)
    obj = json_safe(report.summary(plan, rows, info.wall_s, info.workers))
    names: list[str] = []
    if figures:
        from smc_offboard.campaign.figures import campaign_figures
        names = campaign_figures(obj["cells"], rows, out)
    commands = [command(spec_path, out, workers, scheduler, params_dir, figures)]
    if info.resumed_chunks:
        commands.append(f"# {info.resumed_chunks} of {plan.n_chunks} chunks were already in "
                        f"{out}, from an earlier run of the same spec")
    runner.write_text(out / "summary.json", json.dumps(obj, indent=1) + "\n")
    runner.write_text(out / "report.md", report.markdown(
        plan, obj, names, answers.markdown(plan, rows, commands)))
    return obj


__all__ = ["Plan", "load_plan", "run_campaign"]
