"""Synthetic flights with known errors and the shared tlogs' location, for the log tests."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from smc_offboard.core.history import COLUMNS

#: ``<repo>/../shared/data/logs`` (CI keeps a copy of shared/ beside the repository clone).
SHARED_LOGS = Path(__file__).resolve().parents[2].parent / "shared" / "data" / "logs"
PX4_LOG = "px4-hexa-real-posctl-2022-06-02.tlog"
ARDUPILOT_LOG = "ardupilot-quad-sitl-guided-setpoints-2024-11-05.tlog"

DURATION_S = 10.0
N = 1001
#: Known errors: x a sine of amplitude A_X over whole periods, y a constant C_Y, z a ramp from
#: 0 to B_Z, psi a constant across the +-pi cut.
A_X, C_Y, B_Z = 0.1, 0.02, 0.06
PSI_REF, PSI = 3.1, -3.1
E_PSI = PSI - PSI_REF + 2 * np.pi


def known_history() -> dict[str, np.ndarray]:
    """A flight whose RMSEs are A_X/sqrt(2), C_Y, B_Z/sqrt(3), E_PSI (closed form)."""
    t = np.linspace(0.0, DURATION_S, N)
    h = {c: np.zeros(N) for c in COLUMNS}
    h["t_s"] = t
    h["x_ref"] = np.cos(0.3 * t)
    h["x"] = h["x_ref"] + A_X * np.sin(2 * np.pi * t)
    h["y_ref"] = 0.5 * t
    h["y"] = h["y_ref"] + C_Y
    h["z_ref"] = 1.0 + 0.1 * t
    h["z"] = h["z_ref"] + B_Z * t / DURATION_S
    h["psi_ref"] = np.full(N, PSI_REF)
    h["psi"] = np.full(N, PSI)
    h["phi"] = 0.05 * np.sin(t)
    h["theta"] = -0.04 * np.cos(t)
    h["p"], h["q"], h["r"] = 0.1 * np.cos(t), 0.2 * np.sin(t), np.full(N, -0.3)
    h["vx"], h["vy"], h["vz"] = np.full(N, 0.1), np.full(N, 0.5), np.full(N, 0.1)
    h["thrust_n"] = 10.0 + np.sign(np.sin(5.0 * t))
    h["tau_x_nm"] = 0.01 * np.sin(3.0 * t)
    h["saturated"] = (t > 7.5).astype(float)
    h["sigma_z"] = np.exp(-t)
    h["e_z"] = h["z"] - h["z_ref"]
    return {c: v.astype(np.float32).astype(float) for c, v in h.items()}
