"""Autopilot personalities: what one flight stack does differently from another, chosen once at
start (``smc-sitl --px4-version``). The link, clock, plant, navigator and mission store are
shared and know no autopilot names; a personality tells them the identity on the wire, the mode
table and its HEARTBEAT flags, which setpoints are taken, the extra parameters, how commands and
mission items are understood. PX4 is :mod:`smc_sitl.personalities.px4`, ArduCopter
:mod:`smc_sitl.personalities.ardupilot` (``--autopilot ardupilot``).
"""

from __future__ import annotations


def make_personality(autopilot: str = "px4", version: str | None = None):  # noqa: ANN201
    """The personality object for ``autopilot`` (``px4`` at ``version``, e.g. ``1.13``;
    ``ardupilot``: ArduCopter 4.7.0-dev, the only version played)."""
    if autopilot == "px4":
        from smc_sitl.personalities.px4 import DEFAULT_VERSION, PX4

        return PX4(version or DEFAULT_VERSION)
    if autopilot == "ardupilot":
        from smc_sitl.personalities.ardupilot.personality import ArduCopter

        return ArduCopter()
    raise ValueError(f"unknown autopilot personality {autopilot!r}")
