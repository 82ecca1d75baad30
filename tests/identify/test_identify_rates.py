"""``smc-offboard --identify``'s contracts that need no flight: its scenario file is the
excitation's own scenario, and the outputs where no law of ours runs are refused."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import pytest

from smc_offboard.cli.offboard import main as offboard_main
from smc_offboard.control import excitation
from smc_offboard.core import params


def test_the_identify_scenario_file_is_the_excitations_own() -> None:
    """GIVEN params/scenarios/identify.yaml and excitation.identification_scenario of the
    default schedule THEN they are the same scenario (the description aside): long enough for
    every burst and its rest, at 2 m; and the schedule's length is that of every output."""
    shipped = params.load_scenario("identify")
    built = excitation.identification_scenario(excitation.schedule())
    assert dataclasses.replace(shipped, description="") == dataclasses.replace(
        built, description="")
    assert shipped.trajectory.pos_enu_m == (0.0, 0.0, 2.0)
    for output in excitation.AMPLITUDES:
        assert excitation.duration_s(excitation.schedule(output)) == shipped.duration_s


@pytest.mark.parametrize("extra", [["--controller", "px4_cascade"], ["--output", "position"],
                                   ["--shadow"]])
def test_identify_is_refused_where_no_law_of_ours_flies(
        extra: list[str], tmp_path: Path,
        capsys: pytest.CaptureFixture[str]) -> None:
    rc = offboard_main(["--sitl", "--identify", "--out", str(tmp_path), *extra])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2
    assert len(err) == 1 and "--identify" in err[0], err
