"""How a unit of the log's normalised torque compares with the vehicle file's (the project's
"+" full scale, :mod:`smc_offboard.autopilots.normalisation`: roll ``l b Omega_max^2``, the
largest roll torque at constant thrust; yaw ``2 d Omega_max^2``, both rotors of one direction).

* PX4's control allocator (``vehicle_torque_setpoint``) normalises its pseudo-inverse mix
  (``ControlAllocationPseudoInverse::updateControlAllocationMatrixScale``): roll and pitch
  columns by ``sqrt(max(|col0|^2, |col1|^2) / (n / 2))``, yaw by its largest element, thrust by
  the rotors' mean. A unit roll torque then drives rotor i by ``m_i``, a torque of
  ``sum |m_i py_i|`` rotor-thrusts times CA length, where the file's unit is ``sum |py_i| / 2``
  (half the rotors at full thrust); for the symmetric quad X (CA_ROTORn_PX/PY +-1) that is
  sqrt(2) for roll and pitch and 2 for yaw (SIH: 2.83 N m, not 2 N m, per unit roll).
* ArduPilot's RATE ROut/POut/YOut (AP_MotorsMatrix factors normalised to 0.5) and the
  project's own SET_ACTUATOR_CONTROL_TARGET: the file's unit (factor 1).
"""

from __future__ import annotations

import numpy as np

from smc_offboard.logs.reader import RawLog


def px4_factors(p: dict[str, float]) -> tuple[float, float, float] | None:
    """Log torque unit / file torque unit per axis from CA_ROTORn_* (None: no geometry)."""
    n = int(p.get("CA_ROTOR_COUNT", 0))
    if n < 2:
        return None
    px = np.array([p.get(f"CA_ROTOR{i}_PX", 0.0) for i in range(n)])
    py = np.array([p.get(f"CA_ROTOR{i}_PY", 0.0) for i in range(n)])
    km = np.array([p.get(f"CA_ROTOR{i}_KM", 0.0) for i in range(n)])
    ct = np.array([p.get(f"CA_ROTOR{i}_CT", 1.0) for i in range(n)])
    b = np.vstack((-py * ct, px * ct, -km * ct, -ct))
    mix = np.linalg.pinv(b)
    s_rp = np.sqrt(max(mix[:, 0] @ mix[:, 0], mix[:, 1] @ mix[:, 1]) / (n / 2.0))
    s_y = float(mix[:, 2].max())
    if s_rp <= 0 or s_y <= 0:
        return None
    m_roll, m_pitch, m_yaw = mix[:, 0] / s_rp, mix[:, 1] / s_rp, mix[:, 2] / s_y
    t = ct / ct.mean()  # each rotor's thrust relative to the mean rotor
    roll = float(np.sum(np.abs(m_roll * py) * t) / (np.sum(np.abs(py) * t) / 2.0))
    pitch = float(np.sum(np.abs(m_pitch * px) * t) / (np.sum(np.abs(px) * t) / 2.0))
    yaw = float(np.sum(np.abs(m_yaw * km) * t) / (np.sum(np.abs(km) * t) / 2.0))
    return roll, pitch, yaw


def torque_factors(raw: RawLog, torque_source: str) -> tuple[tuple[float, float, float], str]:
    """(factors, how): multiply the log's normalised torques by these for the file's unit."""
    if raw.format == "ulog" and "vehicle_torque_setpoint" in torque_source:
        f = px4_factors(raw.params)
        if f is not None:
            return f, (f"PX4's allocation (CA_ROTORn_*): one unit of its torque is "
                       f"{f[0]:.3g} / {f[1]:.3g} / {f[2]:.3g} of the vehicle file's")
    return (1.0, 1.0, 1.0), "the vehicle file's unit"
