"""The identification excitation on a hover law (pure): per axis in turn, back to the law's
own command between axes, only in the scenario's clock, in each output's unit."""

from __future__ import annotations

import pytest

from smc_offboard.control import excitation as ex
from smc_offboard.core import params
from smc_offboard.core.types import Command, ControlStatus, Reference, VehicleState

STATE = VehicleState(0.0, (0.0, 0.0, 2.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
REF = Reference((0.0, 0.0, 2.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
HOVER = Command(12.9, (0.01, -0.02, 0.003))
STATUS = ControlStatus((0.0,) * 4, (0.0,) * 4, (0.0,) * 4, (0.0,) * 4, (0.0,) * 4,
                       (0.05, -0.04, 0.1), (0.2, -0.1, 0.3))


class Hover:
    """A law that always commands the same (what the wrapper adds is all that changes)."""

    name, onboard = "hover", False
    resets = 0

    def reset(self) -> None:
        self.resets += 1

    def update(self, t, s, r, dt):  # type: ignore[no-untyped-def]
        return HOVER, STATUS


def test_the_schedule_takes_each_axis_in_turn_with_hover_between() -> None:
    bursts = ex.schedule("rates")
    assert [b.axis for b in bursts] == ["roll", "pitch", "yaw", "thrust"]
    for a, b in zip(bursts, bursts[1:]):
        assert b.start_s >= a.start_s + a.duration_s + 1.5
    doublet = bursts[0]
    # +1 for 0.2 s, -1 for 0.2 s, rest 0.6 s, then the 0.12 s doublet
    assert [doublet.value(doublet.start_s + t) for t in (0.1, 0.3, 0.5, 1.05, 1.15, 1.3)] == [
        1.0, -1.0, 0.0, 1.0, -1.0, 0.0]
    assert doublet.value(doublet.start_s - 0.01) == 0.0
    sweep = ex.schedule("rates", kind="sweep")[1]
    values = [sweep.value(sweep.start_s + k * 0.01) for k in range(600)]
    assert max(values) == pytest.approx(1.0, abs=1e-3) and min(values) == pytest.approx(
        -1.0, abs=1e-3)
    scenario = ex.identification_scenario(bursts)
    assert scenario.duration_s == pytest.approx(bursts[-1].start_s + bursts[-1].duration_s + 1.5)


@pytest.mark.parametrize("output", ["actuator", "rates", "attitude"])
def test_the_excitation_runs_only_in_the_scenario_clock_and_in_the_outputs_unit(
        output: str) -> None:
    """GIVEN the offboard's phase clocks (take-off 0..5 s, scenario from 0, landing at 0) THEN
    roll is excited only in the scenario's roll burst, by its amplitude in the output's unit;
    thrust by m x amplitude in its burst."""
    v = params.load_vehicle()
    law = ex.IdentificationExcitation(Hover(), v, output)
    law.reset()
    roll, thrust = law.bursts[0], law.bursts[3]
    t_in = roll.start_s + 0.1
    for t in (0.0, t_in, 5.0):  # the take-off clock passes the burst's time: nothing added
        assert law.update(t, STATE, REF, 0.004) == (HOVER, STATUS)
    cmd, st = law.update(t_in, STATE, REF, 0.004)  # the scenario's clock restarted
    a = roll.amplitude
    if output == "actuator":
        assert cmd.torque_flu_nm[0] == pytest.approx(0.01 + v.ixx_kg_m2 * a)
        assert cmd.torque_flu_nm[1:] == HOVER.torque_flu_nm[1:] and st == STATUS
    elif output == "rates":
        assert st.body_rate_des_flu_rad_s == pytest.approx((0.2 + a, -0.1, 0.3))
        assert cmd == HOVER
    else:
        assert st.attitude_ref_rad == pytest.approx((0.05 + a, -0.04, 0.1))
    cmd, _ = law.update(thrust.start_s + 0.1, STATE, REF, 0.004)
    assert cmd.thrust_n == pytest.approx(HOVER.thrust_n + v.mass_kg * thrust.amplitude)
    assert law.update(thrust.start_s + thrust.duration_s + 0.1, STATE, REF, 0.004) == (
        HOVER, STATUS)
    assert law.update(0.0, STATE, REF, 0.004) == (HOVER, STATUS)  # landing: a third clock
    law.reset()
    assert law.update(t_in, STATE, REF, 0.004) == (HOVER, STATUS)


def test_the_output_may_be_chosen_after_the_law_is_made() -> None:
    """GIVEN the output as a function (the offboard picks it once the autopilot answered) THEN
    nothing is added while it is None or ``position``, the rates excitation once it is rates."""
    chosen: list[str | None] = [None]
    law = ex.IdentificationExcitation(Hover(), params.load_vehicle(), lambda: chosen[0],
                                      segment=0)
    t = ex.schedule("rates")[0].start_s + 0.1
    assert law.update(t, STATE, REF, 0.004) == (HOVER, STATUS)
    chosen[0] = "position"
    assert law.update(t, STATE, REF, 0.004) == (HOVER, STATUS)
    chosen[0] = "rates"
    _, st = law.update(t, STATE, REF, 0.004)
    assert st.body_rate_des_flu_rad_s[0] == pytest.approx(0.2 + ex.AMPLITUDES["rates"][0])


def test_the_excitation_stops_for_good_beyond_15_degrees_of_tilt() -> None:
    law = ex.IdentificationExcitation(Hover(), params.load_vehicle(), "rates", segment=0)
    t = ex.schedule("rates")[0].start_s + 0.1
    tilted = STATE._replace(euler_rad=(0.2, 0.2, 0.0))  # 16.1 deg
    assert law.update(t, tilted, REF, 0.004) == (HOVER, STATUS)
    assert law.stopped_at == pytest.approx(t)
    assert law.update(t + 0.01, STATE, REF, 0.004) == (HOVER, STATUS)  # level again: still off
    law.reset()
    assert law.update(t, STATE._replace(euler_rad=(0.18, 0.18, 0.0)), REF, 0.004) != (
        HOVER, STATUS)  # 14.5 deg: excited


def test_an_output_without_an_excitation_is_refused() -> None:
    with pytest.raises(ValueError, match="position"):
        ex.IdentificationExcitation(Hover(), params.load_vehicle(), "position")
