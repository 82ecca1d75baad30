"""The collective ArduCopter's mixer applies (MOTB ThrOut through its compensation gain) against
ArduPilot SITL's own truth of the vertical specific force, on the three shared DataFlash logs:
the thrust a DataFlash identification fits (``smc-log identify`` uses it; the commanded RATE
AOut / CTUN ThO is the mixer's input, 0 or 1 all of the smc-offboard rates flight)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from identify_helpers import SHARED_LOGS, file_ratios, shipped

from smc_offboard.logs.dataflash import MIXER_THRUST, _Index, compensation_gain, read_dataflash

BINS = ("arducopter-sitl-smc-offboard-rates-s1.bin", "arducopter-sitl-sosmc_hw-attitude-s1.bin",
        "arducopter-sitl-sosmc_hw-rates-viviani.bin")
#: ISA (1976 standard atmosphere table) density at 584 m AMSL, the SITL's home: 1.1577 kg/m^3
#: (between 1.1673 at 500 m and 1.1559 at 600 m), over 1.225 at sea level.
ISA_RATIO_584_M = 1.1577 / 1.225


def test_the_compensation_gain_is_the_mixers() -> None:
    """GIVEN LiftMax and the baro altitude THEN 1 / (LiftMax x ISA density ratio); outside
    ArduPilot's 0.3..1.5 window of the ratio, 1 / LiftMax alone."""
    gain = compensation_gain(np.array([1.0, 0.98, 0.98]), np.array([584.0, 584.0, 20000.0]))
    assert gain[0] == pytest.approx(1.0 / ISA_RATIO_584_M, rel=1e-3)
    assert gain[1] == pytest.approx(1.0 / (0.98 * ISA_RATIO_584_M), rel=1e-3)
    assert gain[2] == pytest.approx(1.0 / 0.98, rel=1e-9)


def _truth_vertical_force(path: Path, t_us: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(thrust specific force up the body z axis, body z velocity) at ``t_us`` from SIM2's
    true NED velocity (central difference over +-10 ms) and ANG / ATT's attitude."""
    ix = _Index(path, None)
    try:
        s2, ang = ix.decode("SIM2"), ix.decode("ANG") or ix.decode("ATT")
    finally:
        ix.close()
    assert s2 is not None and ang is not None
    t2, t = s2["TimeUS"] * 1e-6, t_us * 1e-6
    vel = np.column_stack([s2[k].astype(float) for k in ("VN", "VE", "VD")])
    acc = np.column_stack([(np.interp(t + 0.01, t2, v) - np.interp(t - 0.01, t2, v)) / 0.02
                           for v in vel.T])
    v = np.column_stack([np.interp(t, t2, c) for c in vel.T])
    ta = ang["TimeUS"] * 1e-6
    r, p, y = (np.interp(t, ta, np.unwrap(np.radians(ang[k].astype(float))))
               for k in ("Roll", "Pitch", "Yaw"))
    z_down = np.column_stack([np.cos(y) * np.sin(p) * np.cos(r) + np.sin(y) * np.sin(r),
                              np.sin(y) * np.sin(p) * np.cos(r) - np.cos(y) * np.sin(r),
                              np.cos(p) * np.cos(r)])
    g = 9.80665
    return -np.sum((acc - [0.0, 0.0, g]) * z_down, axis=1), np.sum(v * z_down, axis=1)


@pytest.mark.parametrize("name", BINS)
def test_the_applied_collective_is_ardupilot_quads_thrust(name: str) -> None:
    """GIVEN a shared ArduCopter SITL log THEN, airborne, the SITL's true specific force along
    the body z axis is K x the applied collective + k v_z with K ardupilot-quad's T_fs / m
    within 2 %, hence its hover fraction (without the compensation gain, 5.7 % off)."""
    path = SHARED_LOGS / name
    if not path.is_file():
        pytest.fail(f"shared log missing: {path}")
    raw = read_dataflash(path)
    s, alt = raw.series[MIXER_THRUST], raw.series["altitude"]
    u = s.cols["thrust"]
    fz, vz = _truth_vertical_force(path, np.round(s.boot_s * 1e6))
    airborne = (np.interp(s.boot_s, alt.boot_s, alt.cols["alt"]) > 0.4) & (u > 0.02)
    x = np.column_stack((u, vz))[airborne]
    k = np.linalg.lstsq(x, fz[airborne], rcond=None)[0][0]
    want = file_ratios(shipped("ardupilot-quad"))
    assert np.count_nonzero(airborne) > 150
    assert k == pytest.approx(want["thrust_eff"], rel=0.02)
    assert 9.80665 / k == pytest.approx(want["hover_fraction"], rel=0.02)
