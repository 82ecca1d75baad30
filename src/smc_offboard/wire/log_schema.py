"""What ``smc-offboard`` writes into its ``.tlog`` besides the MAVLink traffic (a contract).

* One ``DEBUG_FLOAT_ARRAY`` per control step, ``name = "SMC"``, ``array_id = 1``,
  ``time_usec`` = the autopilot's time of the state used (us), ``data`` = :data:`SMC_FIELDS` in
  this order (paper frames ENU/FLU, SI units; unused tail entries are 0). MAVExplorer plots them
  as ``DEBUG_FLOAT_ARRAY.data[i]``.
* A ``STATUSTEXT`` (severity INFO) at the start of the scored phase:
  ``SMC start scenario=<name> controller=<name> output=<mode> rate_hz=<hz>`` and one at its end,
  ``SMC end`` only when the scored phase completed; a phase cut short ends with
  ``SMC aborted: <reason> at t=<s> s`` instead.
* Messages the offboard process writes only to its log carry its own system/component ids.
"""

from __future__ import annotations

from smc_offboard.core.history import COMMAND_COLUMNS, INTERNAL_COLUMNS

SMC_ARRAY_NAME = "SMC"
SMC_ARRAY_ID = 1
START_PREFIX = "SMC start"
END_TEXT = "SMC end"
ABORT_PREFIX = "SMC aborted:"

#: Phase codes in the ``phase`` field; -1 before the take-off (pre-stream, arming, mode switch).
PHASES = {"takeoff": 0.0, "scenario": 1.0, "landing": 2.0}
PHASE_BEFORE_TAKEOFF = -1.0

SMC_FIELDS: tuple[str, ...] = (
    "t_s",  # scenario time (s), 0 at the start of the scored phase
    "phase",
    "x", "y", "z", "vx", "vy", "vz", "phi", "theta", "psi", "p", "q", "r",  # controller's view
    "x_ref", "y_ref", "z_ref", "psi_ref", "phi_ref", "theta_ref",
    *COMMAND_COLUMNS,  # thrust_n, tau_x_nm, tau_y_nm, tau_z_nm (before normalisation)
    "saturated",  # 1 if the normalisation clipped the command
    *INTERNAL_COLUMNS,  # sigma_*, e_*, edot_*, ueq_*, usw_* for z, phi, theta, psi
)
