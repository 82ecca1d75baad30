"""Shadow mode (``smc-offboard --shadow``, issue 24 item 3): the autopilot's own controller flies
the reference (position setpoints, as ``--controller px4_cascade``); the chosen law runs on the
same telemetry at every control step and what it would have sent (the ``rates`` output:
SET_ATTITUDE_TARGET body rates and thrust, scaled and limited as a flight would) is recorded
beside what the autopilot's controller commanded (its ATTITUDE_TARGET, asked for at the control
rate).

Per scored step, history.npz gets the :data:`COLUMNS` (the paper's frames: Euler ENU/FLU, body
rates FLU, thrust as SET_ATTITUDE_TARGET's 0..1); :func:`verdict` makes the go / no-go of
metrics.json ``shadow``: the law's commands finite and inside the envelope (tilt of its attitude
reference, |its body rates|), inside the actuator limits (the share of steps its setpoint was
clipped at most :data:`MAX_SATURATED`), and how far they are from the autopilot's (RMS and max
per axis; roll and pitch within :data:`MAX_ATTITUDE_RMS_RAD`, thrust within
:data:`MAX_THRUST_RMS` RMS). ``smc-log report`` shows the same summary.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from smc_offboard.control.sosmc_hw import HardwareSOSMC
from smc_offboard.core import frames
from smc_offboard.core.params import EnvelopeParams, VehicleParams
from smc_offboard.core.types import Vec3
from smc_offboard.offboard.actions import mode_first
from smc_offboard.offboard.calibration import limits_from_params, params_for, thrust_scale
from smc_offboard.offboard.config import FlightConfig
from smc_offboard.offboard.control_loop import ControlLoop, Step
from smc_offboard.offboard.envelope import CHECKED_PHASES
from smc_offboard.offboard.outputs import AttitudeSetpoint
from smc_offboard.offboard.session import Session
from smc_offboard.wire import link

#: The output whose setpoints the law would send (every autopilot with a companion mode takes it).
SHADOW_OUTPUT = "rates"
#: The law's setpoint clipped on at most this share of the scored steps ...
MAX_SATURATED = 0.05
#: ... its attitude reference within this RMS of the autopilot's (roll, pitch) ...
MAX_ATTITUDE_RMS_RAD = 0.2
#: ... and its thrust within this RMS of the autopilot's (0..1).
MAX_THRUST_RMS = 0.1
#: history.npz columns of a shadow flight: the law's (law_*) and the autopilot's (ap_*).
AXES = ("phi", "theta", "thrust", "p", "q", "r")
COLUMNS = (*(f"law_{a}" for a in AXES), "law_clipped", *(f"ap_{a}" for a in AXES))
_NAN = math.nan
#: The law's altitude integral follows the autopilot's thrust with this time constant (s).
TRACK_S = 0.1
#: MAVLink common.xml ATTITUDE_TARGET.
MSG_ID_ATTITUDE_TARGET = link.MESSAGE_IDS["ATTITUDE_TARGET"]


def autopilot_target(msg: Any) -> tuple[float, ...]:
    """ATTITUDE_TARGET -> (phi, theta (ENU/FLU), thrust, p, q, r (FLU)); NaN when absent or not
    finite."""
    if msg is None:
        return (_NAN,) * 6
    q = (float(msg.q[0]), float(msg.q[1]), float(msg.q[2]), float(msg.q[3]))
    rates = frames.frd_to_flu((msg.body_roll_rate, msg.body_pitch_rate, msg.body_yaw_rate))
    if not all(math.isfinite(v) for v in (*q, *rates, msg.thrust)) or not any(q):
        return (_NAN,) * 6
    phi, theta, _ = frames.euler_from_quat(frames.quat_ned_to_enu(frames.quat_normalise(q)))
    return (phi, theta, float(msg.thrust), *rates)


class Shadow:
    """The law beside the autopilot's cascade in one flight, and its record."""

    def __init__(self, cfg: FlightConfig, session: Session, control: ControlLoop,
                 vehicle: VehicleParams) -> None:
        self.cfg, self.session, self.control, self.vehicle = cfg, session, control, vehicle
        self.rows: list[tuple[float, ...]] = []
        self.t: list[float] = []

    def start(self) -> None:
        """ATTITUDE_TARGET at the control rate; the law's setpoints scaled to the autopilot's
        hover throttle and limits (read with the pre-flight checks'), its rate manifolds kept
        within what the autopilot's rate loop follows, as a flight would."""
        ses = self.session
        ses.commands.submit(link.MAV_CMD_SET_MESSAGE_INTERVAL,
                            (float(MSG_ID_ATTITUDE_TARGET), 1e6 / self.cfg.rate_hz),
                            optional=True)
        if ses.params is None:
            return
        read = {n: ses.params.values[n] for n in params_for(ses.autopilot)
                if n in ses.params.values}
        limits = limits_from_params(ses.autopilot, read)
        scale = thrust_scale(self.vehicle, limits)
        ctl = self.control
        ctl.calibrate(limits, scale, read)
        ctl.limit_tilt(limits.tilt_max_rad)
        if isinstance(ctl.ctrl, HardwareSOSMC) and mode_first(ses.autopilot,
                                                               ses.autopilot_version):
            ctl.ctrl.follow_rate_loop(limits.attitude_gain)
        ses.record.say(f"shadow: {self.cfg.controller} runs beside the autopilot's own "
                       f"controller; its would-be {SHADOW_OUTPUT} setpoints are logged, not sent")

    def step(self, step: Step, phase: str, phase_t0: float, dt: float) -> Step:
        """``step`` (the position setpoint sent) with the law's command on the same state and
        its would-be setpoint (``shadow``); a non-finite command is kept (no setpoint)."""
        ctl = self.control
        if phase not in CHECKED_PHASES or ctl.ctrl is None:
            return step
        s = step.s
        if self.cfg.euler_rates == "differentiated":
            s = s._replace(euler_rates_rad_s=ctl.differentiator.update(s.t_s, s.euler_rad))
        cmd, status = ctl.ctrl.update(step.t_ref, s, step.ref, dt)
        if not all(math.isfinite(v) for v in (cmd.thrust_n, *cmd.torque_flu_nm)):
            return step._replace(cmd=cmd, status=status)
        self._track(cmd.thrust_n, s.euler_rad, dt)
        would = ctl.would_be_setpoint(s, cmd, status, dt, phase, phase_t0, SHADOW_OUTPUT)
        return step._replace(cmd=cmd, status=status, shadow=would)

    def _track(self, thrust_n: float, euler: Vec3, dt: float) -> None:
        """Bumpless, as a standby controller: ``sosmc_hw``'s altitude integral (its z
        super-twisting state) pulled towards the thrust the autopilot applies, with the time
        constant :data:`TRACK_S`; otherwise it integrates an error its thrust is not there to
        remove, and its translational observer, which predicts the acceleration from the law's
        own thrust, takes the difference for a disturbance."""
        ctrl, scale = self.control.ctrl, self.control.scale
        applied = autopilot_target(self.session.attitude_target)[2]
        if not isinstance(ctrl, HardwareSOSMC) or scale is None or not math.isfinite(applied):
            return
        cc = max(math.cos(euler[0]) * math.cos(euler[1]), ctrl.min_tilt_cos)
        sta = ctrl.sta[0]
        gap = (applied * scale.full_scale_n - thrust_n) * cc / self.vehicle.mass_kg
        sta.v = min(max(sta.v + min(dt / TRACK_S, 1.0) * gap, -sta.v_max), sta.v_max)

    def record(self, step: Step) -> None:
        """One scored step: the law's would-be values beside the autopilot's."""
        sp = step.shadow
        if isinstance(sp, AttitudeSetpoint):
            rates: Vec3 = frames.frd_to_flu(sp.body_rates_frd_rad_s)
            law = (*step.status.attitude_ref_rad[:2], sp.thrust, *rates,
                   1.0 if sp.clipped else 0.0)
        else:  # non-finite: no setpoint
            law = (_NAN,) * 7
        self.t.append(step.t_ref)
        self.rows.append((*law, *autopilot_target(self.session.attitude_target)))

    def result(self, envelope: EnvelopeParams | None) -> dict[str, Any]:
        """``columns`` for history.npz and ``summary`` (:func:`verdict`) for metrics.json."""
        arr = np.array(self.rows, dtype=float).reshape(-1, len(COLUMNS))
        cols = {c: arr[:, i] for i, c in enumerate(COLUMNS)}
        summary = verdict(cols, envelope, self.cfg.controller)
        cols["shadow_t_s"] = np.array(self.t, dtype=float)
        return {"columns": cols, "summary": summary}


def _stats(d: np.ndarray) -> dict[str, float | None]:
    ok = d[np.isfinite(d)]
    if ok.size == 0:
        return {"rms": None, "max": None}
    return {"rms": float(np.sqrt(np.mean(ok**2))), "max": float(np.max(np.abs(ok)))}


def verdict(cols: dict[str, np.ndarray], envelope: EnvelopeParams | None,
            law: str) -> dict[str, Any]:
    """The go / no-go of a shadow flight from its :data:`COLUMNS` (the first reason that
    fails, in the order: finite, envelope, actuator limits, distance to the autopilot)."""
    n = len(cols["law_thrust"])
    finite = np.isfinite(cols["law_thrust"])
    diff = {a: _stats(cols[f"law_{a}"] - cols[f"ap_{a}"]) for a in AXES}
    tilt = np.degrees(np.arccos(np.clip(np.cos(cols["law_phi"]) * np.cos(cols["law_theta"]),
                                        -1.0, 1.0)))
    rate = np.degrees(np.sqrt(cols["law_p"]**2 + cols["law_q"]**2 + cols["law_r"]**2))
    saturated = float(np.mean(cols["law_clipped"][finite])) if finite.any() else 1.0
    out: dict[str, Any] = {
        "law": law, "output": SHADOW_OUTPUT, "steps": n,
        "non_finite_steps": int(n - finite.sum()), "saturated_fraction": saturated,
        "max_tilt_deg": float(np.max(tilt[finite])) if finite.any() else None,
        "max_body_rate_deg_s": float(np.max(rate[finite])) if finite.any() else None,
        "difference": diff,
        "autopilot_steps": int(np.isfinite(cols["ap_thrust"]).sum())}
    reasons = []
    if n == 0 or not finite.all():
        reasons.append(f"the law's command was non-finite on {n - int(finite.sum())} of {n} "
                       "steps")
    if envelope is not None and finite.any():
        if out["max_tilt_deg"] > envelope.max_tilt_deg:
            reasons.append(f"its attitude reference tilts {out['max_tilt_deg']:.1f} deg, beyond "
                           f"the envelope's {envelope.max_tilt_deg:g} deg")
        if out["max_body_rate_deg_s"] > envelope.max_body_rate_deg_s:
            reasons.append(f"its body rates reach {out['max_body_rate_deg_s']:.0f} deg/s, "
                           f"beyond the envelope's {envelope.max_body_rate_deg_s:g} deg/s")
    if saturated > MAX_SATURATED:
        reasons.append(f"its setpoint was clipped (thrust or rate limits) on "
                       f"{100 * saturated:.1f} % of the steps (at most "
                       f"{100 * MAX_SATURATED:g} %)")
    if out["autopilot_steps"] == 0:
        reasons.append("no ATTITUDE_TARGET from the autopilot to compare with")
    for axis, bound in (("phi", MAX_ATTITUDE_RMS_RAD), ("theta", MAX_ATTITUDE_RMS_RAD),
                        ("thrust", MAX_THRUST_RMS)):
        rms = diff[axis]["rms"]
        if rms is not None and rms > bound:
            reasons.append(f"its {axis} differs from the autopilot's by {rms:.3f} RMS "
                           f"(at most {bound:g})")
    out["go"] = not reasons
    out["reason"] = "; ".join(reasons) if reasons else (
        f"{law}'s commands finite, inside the envelope and the actuator limits, within "
        f"{MAX_ATTITUDE_RMS_RAD:g} rad / {MAX_THRUST_RMS:g} of the autopilot's")
    out["line"] = f"shadow {law}: {'GO' if out['go'] else 'NO-GO'}: {out['reason']}"
    return out


__all__ = ["AXES", "COLUMNS", "MAX_ATTITUDE_RMS_RAD", "MAX_SATURATED", "MAX_THRUST_RMS",
           "SHADOW_OUTPUT", "Shadow", "autopilot_target", "verdict"]
