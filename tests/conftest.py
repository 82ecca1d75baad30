"""Shared fixtures: the shipped parameter files, loaded once per session; the lockstep SITL's
parameter directory; the in-process offboard's lockstep wait without its poll. The longest test
files collected first (:data:`FIRST`); ``alone`` tests run while no other test does."""

from __future__ import annotations

import fcntl
import shutil
from collections.abc import Generator, Iterator
from contextlib import ExitStack, contextmanager
from pathlib import Path

import pytest
import yaml

from smc_offboard.core import params
from smc_offboard.offboard import session

TESTS = Path(__file__).resolve().parent

#: The longest test files (1-5 minutes each on 2 cores), longest first, collected before the
#: rest: the suite runs on two pytest-xdist workers that take whole files in collection order
#: (pyproject: ``--dist loadfile --no-loadscope-reorder``), and a long file taken last would
#: run on alone while the other worker idles.
FIRST = ("offboard/test_personality_fidelity.py", "offboard/test_personality_fidelity_ardupilot.py",
         "offboard/test_envelope.py", "logs/test_shared_autopilot_logs.py",
         "offboard/test_offboard_loopback.py", "test_batch_conditions.py", "test_campaign_run.py")


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    """:data:`FIRST`'s files first, in its order; the rest as collected."""
    rank = {name: i for i, name in enumerate(FIRST)}
    items.sort(key=lambda item: rank.get(item.path.relative_to(TESTS).as_posix(), len(FIRST)))


@contextmanager
def _flock(path: Path, mode: int) -> Iterator[None]:
    with path.open("a") as f:
        fcntl.flock(f, mode)
        try:
            yield
        finally:
            fcntl.flock(f, fcntl.LOCK_UN)


@pytest.hookimpl(wrapper=True)
def pytest_runtest_protocol(item: pytest.Item) -> Generator[None, object, object]:
    """On a pytest-xdist worker: an ``alone`` test (a real-time bound that the other worker's
    flights would load) holds the run's lock exclusively, every other test shares it (set-up
    and teardown included: a module's flights run in its first test's set-up). A turnstile in
    front keeps the sharing tests from starving the waiting ``alone`` one. The files are in the
    run's base temporary directory (the workers' parent)."""
    if not hasattr(item.config, "workerinput"):
        return (yield)
    run = Path(item.config.option.basetemp).parent
    mode = fcntl.LOCK_EX if item.get_closest_marker("alone") else fcntl.LOCK_SH
    with ExitStack() as held:
        with _flock(run / "suite.turnstile", fcntl.LOCK_EX):
            held.enter_context(_flock(run / "suite.lock", mode))
        return (yield)


@pytest.fixture(scope="session")
def vehicle() -> params.VehicleParams:
    return params.load_vehicle()


@pytest.fixture(scope="session")
def position_loop() -> params.PositionLoopParams:
    return params.load_position_loop()


@pytest.fixture(scope="session")
def gains() -> dict[str, object]:
    return {name: params.load_gains(name) for name in params.GAINS_CLASSES}


def without_lockstep_spin(params_dir: Path) -> Path:
    """``params_dir``'s sitl.yaml with SIM_LS_SPIN 0: the lockstep SITL sleeps in ``select``
    for the next setpoint instead of polling for 2 ms first. Lockstep runs do not depend on
    it (simulated time advances only with setpoints); it is the test machine's CPU: the
    offboard polls too, and two polling processes beside other work on 2 cores starve each
    other (a PX4 1.15 s3 flight: 25 s of CPU with the shipped 2 ms, 10 s with 0)."""
    path = params_dir / "sitl.yaml"
    data = yaml.safe_load(path.read_text())
    data["rates"]["lockstep_spin_us"] = 0.0
    path.write_text(yaml.safe_dump(data))
    return params_dir


@pytest.fixture(scope="session")
def lockstep_params(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A copy of the shipped params/ for lockstep flights (see :func:`without_lockstep_spin`);
    everything else as shipped."""
    d = tmp_path_factory.mktemp("lockstep") / "params"
    shutil.copytree(params.PARAMS_DIR, d)
    return without_lockstep_spin(d)


@pytest.fixture(scope="session", autouse=True)
def offboard_without_lockstep_spin() -> Iterator[None]:
    """The offboard's side of :func:`without_lockstep_spin`: in lockstep on a UDP link it
    polls for 2 ms (``session.LOCKSTEP_SPIN_S``) before it sleeps in ``select``. The
    simulated flight is the same (a PX4 1.15 flight: the same figures to the last digit with
    it or without), its CPU is not: 21 CPU-s for 3 s of s1 with it, 12 without, on this
    suite's 2 cores, where the poll takes the core the SITL needs. A child process:
    ``offboard_child.OFFBOARD``."""
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(session, "LOCKSTEP_SPIN_S", 0.0)
        yield
