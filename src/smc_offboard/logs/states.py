"""The vehicle's state in a ULog or DataFlash log as the HEARTBEATs a tlog would hold, so that
:mod:`smc_offboard.logs.segments` finds the same modes, armed intervals and OFFBOARD / GUIDED
segments in every format.

A log records the state as samples (PX4 ``vehicle_status``) or as events (ArduPilot MODE, ARM,
EV); either is held from one record to the next and written out as one HEARTBEAT per second
plus one at each change, from the vehicle's system/component ids, with PX4's or ArduPilot's
``custom_mode`` encoding (:mod:`smc_offboard.wire.flight_modes`).
"""

from __future__ import annotations

import numpy as np

from smc_offboard.logs.reader import Heartbeat
from smc_offboard.wire import flight_modes

MAV_STATE_STANDBY, MAV_STATE_ACTIVE = 3, 4
#: A synthetic HEARTBEAT per second: well inside segments.HEARTBEAT_GAP_S.
RATE_HZ = 1.0


def heartbeats(t: np.ndarray, armed: np.ndarray, custom_mode: np.ndarray, end_s: float, *,
               autopilot: int, mav_type: int, sysid: int = 1, compid: int = 1,
               start_s: float = 0.0) -> list[Heartbeat]:
    """HEARTBEATs from state records (``t`` ascending, log time s): one at each record that
    changes the state and one per second in between, held from the last record, from
    ``max(start_s, t[0])`` to ``end_s``."""
    if not len(t):
        return []
    t = np.maximum(np.asarray(t, dtype=float), start_s)
    key = np.stack([armed.astype(np.int64), custom_mode.astype(np.int64)], axis=1)
    change = np.concatenate([[True], np.any(np.diff(key, axis=0) != 0, axis=1)])
    times = np.union1d(t[change], np.arange(t[0], end_s + 1e-9, 1.0 / RATE_HZ))
    i = np.searchsorted(t, times, side="right") - 1
    i = np.clip(i, 0, len(t) - 1)
    out = []
    for tk, k in zip(times.tolist(), i.tolist()):
        is_armed = bool(armed[k])
        base = flight_modes.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | (
            flight_modes.MAV_MODE_FLAG_SAFETY_ARMED if is_armed else 0)
        out.append(Heartbeat(tk, sysid, compid, mav_type, autopilot, base, int(custom_mode[k]),
                             MAV_STATE_ACTIVE if is_armed else MAV_STATE_STANDBY))
    return out


#: PX4 ``vehicle_status.nav_state`` -> (main mode, sub mode) of the custom_mode PX4 reports
#: over MAVLink for it (commander's ``get_px4_custom_mode``).
PX4_NAV_STATES: dict[int, tuple[int, int]] = {
    0: (1, 0),  # MANUAL
    1: (2, 0),  # ALTCTL
    2: (3, 0),  # POSCTL
    3: (4, 4),  # AUTO_MISSION
    4: (4, 3),  # AUTO_LOITER
    5: (4, 5),  # AUTO_RTL
    6: (3, 1),  # POSITION_SLOW (v1.15; AUTO_RCRECOVER before)
    10: (5, 0),  # ACRO
    12: (4, 6),  # DESCEND: reported as AUTO.LAND
    13: (1, 0),  # TERMINATION: reported as MANUAL
    14: (6, 0),  # OFFBOARD
    15: (7, 0),  # STAB
    17: (4, 2),  # AUTO_TAKEOFF
    18: (4, 6),  # AUTO_LAND
    19: (4, 8),  # AUTO_FOLLOW_TARGET
    20: (4, 9),  # AUTO_PRECLAND
    21: (3, 3),  # ORBIT
    22: (4, 10),  # AUTO_VTOL_TAKEOFF
}


def px4_custom_mode(nav_state: np.ndarray) -> np.ndarray:
    """``custom_mode`` per nav_state; unknown states as main mode 0 (``MODE(0.n)``)."""
    out = np.empty(len(nav_state), dtype=np.int64)
    for k, n in enumerate(nav_state.astype(int).tolist()):
        main, sub = PX4_NAV_STATES.get(n, (0, n))
        out[k] = flight_modes.px4_custom_mode(main, sub)
    return out
