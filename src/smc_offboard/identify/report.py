"""``smc-log identify LOG [--mass-kg M] [--vehicle BASE] --out DIR`` as a function: read, identify,
write (:func:`identify_log`)."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from smc_offboard.core import params
from smc_offboard.identify.data import FlightData, NoFlight, flight_data
from smc_offboard.identify.model import CORE, Identified, vehicle_values
from smc_offboard.identify.output import figures, markdown, write_conditions, write_vehicle
from smc_offboard.identify.run import identify
from smc_offboard.logs.evaluate import load

#: Log parameters that give the vehicle's mass (kg).
MASS_PARAMS = ("SIH_MASS",)
EXIT_OK, EXIT_PARTIAL, EXIT_USAGE = 0, 1, 2


@dataclass
class IdentifyResult:
    code: int
    lines: list[str] = field(default_factory=list)
    identified: Identified | None = None
    data: FlightData | None = None


def _mass(raw_params: dict[str, float], mass_kg: float | None,
          base: params.VehicleParams, base_name: str) -> tuple[float, str]:
    if mass_kg is not None:
        return mass_kg, "given (--mass-kg)"
    for name in MASS_PARAMS:
        m = raw_params.get(name)
        if m is not None and m > 0:
            return float(m), f"the log's {name}"
    return base.mass_kg, f"{base_name}'s (no --mass-kg, none in the log): SI values scale with it"


def identify_log(log: Path, out: Path, mass_kg: float | None = None,
                 vehicle: str | None = None) -> IdentifyResult:
    """Identify ``log`` into ``out``; Unreadable / ParamError pass through (exit 2)."""
    if mass_kg is not None and not mass_kg > 0:
        return IdentifyResult(EXIT_USAGE, [f"--mass-kg {mass_kg:g}: the mass must be > 0 kg"])
    base_path = params.vehicle_path(vehicle)
    base = params.load(base_path, params.VehicleParams)
    raw = load(log)
    try:
        d = flight_data(raw)
    except NoFlight as exc:
        return IdentifyResult(EXIT_USAGE, [str(exc)])
    idf = identify(d, base.gravity_m_s2)
    got = [c for c in CORE if idf.ok(c)]
    if not any(c in idf.estimates for c in CORE):
        why = "; ".join(f"{k}: {v}" for k, v in idf.missing.items() if k in CORE)
        return IdentifyResult(EXIT_USAGE, [f"{log}: nothing identified ({why})"], idf, d)
    mass, mass_from = _mass(raw.params, mass_kg, base, base_path.name)
    out.mkdir(parents=True, exist_ok=True)
    values = vehicle_values(idf, base, base_path.name, mass, mass_from)
    write_vehicle(out, values, log)
    _, how = write_conditions(out, raw)
    figures(out, idf, d.dt)
    (out / "identification.md").write_text(markdown(log, idf, values, d.sources,
                                                    d.segment_text(), how))
    lines = [_headline(idf)]
    missing = [c for c in CORE if c not in got]
    if missing:
        lines.append(f"{log}: not identified (standard error over 25 % of the value, r^2 under "
                     f"0.25 or no data): {', '.join(missing)}; kept from {base_path.name}, "
                     f"partial result in {out}")
        return IdentifyResult(EXIT_PARTIAL, lines, idf, d)
    lines.append(f"wrote {out}/vehicle.yaml, conditions.yaml, identification.md, fit figures")
    return IdentifyResult(EXIT_OK, lines, idf, d)


def _headline(idf: Identified) -> str:
    parts = []
    for name, label, unit in (("hover_fraction", "hover", ""), ("torque_eff_x", "roll", "rad/s^2"),
                              ("torque_eff_y", "pitch", "rad/s^2"),
                              ("torque_eff_z", "yaw", "rad/s^2"), ("tau", "tau", "s")):
        e = idf.estimates.get(name)
        if e is not None:
            parts.append(f"{label} {e.text(unit, 3)}")
    return "identified: " + ("; ".join(parts) if parts else "nothing")
