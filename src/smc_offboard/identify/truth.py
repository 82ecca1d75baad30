"""A tlog's own ground truth (HIL_STATE_QUATERNION, which ``smc-offboard`` asks a simulator for)
against the estimate it flew on (ATTITUDE, LOCAL_POSITION_NED): the estimate / truth pairs of
:mod:`smc_offboard.logs.estimate_error` for velocity, attitude and body rates (the position's
truth needs the home it is relative to: left out). Both on the vehicle's boot clock."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from smc_offboard.logs import estimate_error as ee
from smc_offboard.logs.reader import RawLog
from smc_offboard.wire import link

os.environ.setdefault("MAVLINK20", "1")
from pymavlink import mavutil  # noqa: E402

#: Any home will do: only the truth's velocity, attitude and rates are used.
_HOME: link.Home = ((0.0, 0.0, 0.0), (0.0, 0.0, 0.0))


def tlog_truth(raw: RawLog) -> tuple[dict[str, ee.Pair], tuple[float, float]] | None:
    """(pairs, airborne window on the boot clock), None without HIL_STATE_QUATERNION."""
    if raw.format != "tlog" or not raw.counts.get("HIL_STATE_QUATERNION"):
        return None
    m = mavutil.mavlink_connection(str(Path(raw.path)))
    rows = []
    while (msg := m.recv_match(type="HIL_STATE_QUATERNION")) is not None:
        s = link.hil_state_enu(msg, _HOME)
        if s is not None:
            rows.append((s[0], msg.alt * 1e-3, *s[2], *s[3], *s[4]))
    att, lpos = raw.series.get("attitude"), raw.series.get("local_position")
    if len(rows) < 100 or att is None or lpos is None or len(att) < 100 or len(lpos) < 100:
        return None
    tru = np.array(sorted(rows))
    window = ee.airborne_span(tru[:, 0], tru[:, 1])
    if window is None:
        return None
    t = tru[:, 0]
    pairs = {"vel": (lpos.boot_s, np.column_stack([lpos.cols[c] for c in ("vx", "vy", "vz")]),
                     t, tru[:, 2:5]),
             "att": (att.boot_s, np.column_stack([att.cols[c] for c in ("phi", "theta", "psi")]),
                     t, tru[:, 5:8]),
             "rate": (att.boot_s, np.column_stack([att.cols[c] for c in ("p", "q", "r")]), t,
                      tru[:, 8:11])}
    return pairs, window
