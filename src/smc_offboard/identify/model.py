"""What a log says about its vehicle (ratios of normalised commands), and the vehicle file
those ratios make with a mass (:func:`vehicle_values`).

Observable from normalised commands, per unit command (:class:`Identified`):

* ``thrust_eff``: vertical specific force per unit collective (m/s^2), ``T_fs / m``; the hover
  fraction ``g / thrust_eff`` (or the root of the quadratic thrust curve);
* ``torque_eff`` x, y, z: angular acceleration per unit normalised torque (rad/s^2),
  ``l b Omega_max^2 / I_xx``, ``l b Omega_max^2 / I_yy``, ``2 d Omega_max^2 / I_zz``;
* ``tau``, ``delay``: the actuator's first-order lag and dead time (s);
* ``damping`` x, y, z: ``k_i / I_i`` (1/s); ``drag`` x, y, z: ``k_i / m`` (1/s) and its
  quadratic part ``q_i / m`` (1/m).

With a mass m: ``T_fs = m thrust_eff`` gives ``b = T_fs / (4 Omega_max^2)`` (``Omega_max`` and
the arm ``l`` kept from the base file: only ``b Omega_max^2`` and ``l b`` are physical), then
``I_xx = l b Omega_max^2 / torque_eff_x``, the same for ``I_yy``; ``I_zz`` keeps the base file's
ratio ``I_zz / I_xx`` and gives ``d = torque_eff_z I_zz / (2 Omega_max^2)`` (the yaw drag ratio
``d / b`` follows); drag and damping are the ratios times m and I.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from smc_offboard.core.params import VehicleParams

#: An estimate counts as identified when its standard error is below this share of its value
#: and its fit explains at least this share of the variance (a fit whose model does not hold,
#: e.g. PX4's torque setpoint logged at 50 Hz in the shared px4_cascade ULog, explains 5-16 %;
#: a well excited axis 70-99 %, PX4 SIH's weakly excited yaw 30 %).
MAX_RELATIVE_SE, MIN_R2 = 0.25, 0.25


@dataclass(frozen=True)
class Estimate:
    value: float
    se: float
    segment: str
    source: str
    r2: float = 1.0  # of the fit it came from

    @property
    def identified(self) -> bool:
        return (math.isfinite(self.value) and math.isfinite(self.se)
                and self.se <= MAX_RELATIVE_SE * abs(self.value) and self.r2 >= MIN_R2)

    def text(self, unit: str = "", digits: int = 4) -> str:
        if not math.isfinite(self.value):
            return "not identified"
        se = f" ± {self.se:.{digits}g}" if math.isfinite(self.se) else " (no standard error)"
        return f"{self.value:.{digits}g}{se}{' ' + unit if unit else ''}"


@dataclass
class Identified:
    """Every estimate by name (see the module docstring), what could not be identified and
    why, the fits' data for the figures."""

    estimates: dict[str, Estimate] = field(default_factory=dict)
    missing: dict[str, str] = field(default_factory=dict)
    figures: dict[str, tuple[object, object, object]] = field(default_factory=dict)

    def ok(self, name: str) -> bool:
        e = self.estimates.get(name)
        return e is not None and e.identified


#: The quantities that make a vehicle file (missing one of them: exit 1).
CORE = ("thrust_eff", "torque_eff_x", "torque_eff_y", "torque_eff_z")


def true_ratios(v: VehicleParams) -> dict[str, float]:
    """The same ratios of a vehicle file (what an identification should recover)."""
    w2 = v.omega_max_rad_s ** 2
    t_fs, txy, tz = 4 * v.thrust_coeff_n_s2 * w2, v.arm_length_m * v.thrust_coeff_n_s2 * w2, \
        2 * v.drag_coeff_nm_s2 * w2
    return {"thrust_eff": t_fs / v.mass_kg, "hover_fraction": v.mass_kg * v.gravity_m_s2 / t_fs,
            "torque_eff_x": txy / v.ixx_kg_m2, "torque_eff_y": txy / v.iyy_kg_m2,
            "torque_eff_z": tz / v.izz_kg_m2, "tau": v.motor_time_constant_s,
            **{f"damping_{a}": k / i for a, k, i in zip("xyz", v.damping_nm_s_rad, (
                v.ixx_kg_m2, v.iyy_kg_m2, v.izz_kg_m2), strict=True)},
            **{f"drag_{a}": k / v.mass_kg for a, k in zip("xyz", v.drag_linear_n_s_m,
                                                          strict=True)}}


@dataclass(frozen=True)
class Value:
    """One vehicle-file value and its comment."""

    value: float | list[float]
    comment: str


def _ok(idf: Identified, name: str) -> Estimate | None:
    e = idf.estimates.get(name)
    return e if e is not None and e.identified else None


def vehicle_values(idf: Identified, base: VehicleParams, base_name: str, mass_kg: float,
                   mass_from: str) -> dict[str, Value]:
    """The vehicle file's keys with their values and comments (identified or kept)."""
    keep = f"kept from {base_name} (not identified)"
    w2 = base.omega_max_rad_s ** 2
    out: dict[str, Value] = {"mass_kg": Value(mass_kg, mass_from),
                             "gravity_m_s2": Value(base.gravity_m_s2, f"from {base_name}"),
                             "arm_length_m": Value(base.arm_length_m, f"from {base_name}: only "
                                                   "l b Omega_max^2 / I is observable")}
    te = _ok(idf, "thrust_eff")
    b = base.thrust_coeff_n_s2
    if te is not None:
        b = mass_kg * te.value / (4 * w2)
        out["thrust_coeff_n_s2"] = Value(b, f"m x thrust_eff {te.text('m/s^2')} / (4 Omega_max^2)"
                                            f" [{te.segment}]")
    else:
        out["thrust_coeff_n_s2"] = Value(b, keep)
    txy = base.arm_length_m * b * w2
    inertia: dict[str, float] = {}
    for ax, key, bval in (("x", "ixx_kg_m2", base.ixx_kg_m2), ("y", "iyy_kg_m2", base.iyy_kg_m2)):
        e = _ok(idf, f"torque_eff_{ax}")
        if e is not None:
            inertia[ax] = txy / e.value
            out[key] = Value(inertia[ax], f"l b Omega_max^2 / torque_eff_{ax} "
                                          f"{e.text('rad/s^2')} [{e.segment}]")
        else:
            inertia[ax] = bval
            out[key] = Value(bval, keep)
    izz = base.izz_kg_m2 * inertia["x"] / base.ixx_kg_m2
    out["izz_kg_m2"] = Value(izz, f"{base_name}'s I_zz / I_xx times the I_xx above (I_zz and d "
                                  "are not separable)")
    inertia["z"] = izz
    ez = _ok(idf, "torque_eff_z")
    if ez is not None:
        d = ez.value * izz / (2 * w2)
        out["drag_coeff_nm_s2"] = Value(d, f"torque_eff_z {ez.text('rad/s^2')} I_zz / (2 "
                                           f"Omega_max^2), d/b = {d / b:.4g} [{ez.segment}]")
    else:
        out["drag_coeff_nm_s2"] = Value(base.drag_coeff_nm_s2, keep)
    out["rotor_inertia_kg_m2"] = Value(base.rotor_inertia_kg_m2, f"from {base_name}")
    out["omega_max_rad_s"] = Value(base.omega_max_rad_s, f"from {base_name}: only b "
                                   "Omega_max^2 is observable without rotor speeds")
    tau = idf.estimates.get("tau")
    if tau is not None and math.isfinite(tau.value) and tau.r2 >= MIN_R2:
        out["motor_time_constant_s"] = Value(max(tau.value, 0.0), f"{tau.text('s')}, delay "
                                             f"{idf.estimates['delay'].value:.3g} s "
                                             f"[{tau.segment}]")
    else:
        out["motor_time_constant_s"] = Value(base.motor_time_constant_s, keep)
    _drag_values(out, idf, base, mass_kg, inertia, keep)
    return out


def _drag_values(out: dict[str, Value], idf: Identified, base: VehicleParams, mass_kg: float,
                 inertia: dict[str, float], keep: str) -> None:
    lin: list[float] = []
    damp: list[float] = []
    notes_l: list[str] = []
    notes_d: list[str] = []
    for i, ax in enumerate("xyz"):
        for name, scale, vals, notes, base_v in (
                ("drag", mass_kg, lin, notes_l, base.drag_linear_n_s_m[i]),
                ("damping", inertia[ax], damp, notes_d, base.damping_nm_s_rad[i])):
            e = _ok(idf, f"{name}_{ax}")
            if e is None:
                vals.append(base_v)
                notes.append(f"{ax} kept")
            else:  # a negative one (a loss, not a drag) is the fit's error: 0
                vals.append(max(scale * e.value, 0.0))
                notes.append(f"{ax} {e.text('1/s', 3)} x {'m' if name == 'drag' else 'I'}"
                             + (" (< 0: 0)" if e.value < 0 else ""))
    out["drag_linear_n_s_m"] = Value(lin, "; ".join(notes_l) if any(
        "kept" not in n for n in notes_l) else keep)
    out["drag_quadratic_n_s2_m2"] = Value(list(base.drag_quadratic_n_s2_m2),
                                          f"{keep}: needs faster flight than hover")
    out["damping_nm_s_rad"] = Value(damp, "; ".join(notes_d) if any(
        "kept" not in n for n in notes_d) else keep)
