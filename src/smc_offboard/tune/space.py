"""The gains ``smc-sim tune`` searches: which of ``sosmc_hw``'s (:class:`SOSMCHWGains`), in log
space, within bounds around the project's hand gains.

Tuned (:data:`KNOBS`; roll and pitch share one value, a quadrotor's two tilt axes):

* surfaces ``c`` of z and of phi/theta (H1-H2: the deceleration on the manifold, which must fit
  the vehicle's thrust and torque authority);
* super-twisting ``lipschitz`` of z and phi/theta (H4-H5: k1 = 1.5 sqrt L, k2 = 1.1 L, so one
  number per channel scales both; the factors 1.5 / 1.1 stay, the stability proof's) and its
  integral bounds ``v_max`` (H6: the largest disturbance held);
* the x-y loop ``xy_kp_1_s2``, ``xy_kd_1_s`` (H16);
* the translational observer's bandwidths (position, velocity x-y and z, velocity bias:
  H13-H15b), its disturbance bound ``obs_dist_max_m_s2`` (H13-H15: the most wind it feeds
  forward; up to the schema's 20 m/s^2) and the Euler-rate differentiator's
  ``observer_lipschitz_rad_s3`` (H9-H11);
* ``delay_margin`` (H12: the delay floor of every near-zero linear gain, the robustness knob
  against latency).

Not tuned: yaw's ``c`` and ``lipschitz`` (yaw is not in the objective, x-y-z RMSE, so they would
drift freely), the safety envelope (thrust fractions, yaw reserve), ``k1_factor`` /
``k2_factor``, the regularisations (set by the delay floor), ``loop_delay_s`` (a fact of the
link, not a gain) and the switches (``drag_model``, ``dist_feedforward``).

Every gain is a positive scale, so the search runs on u = ln(g / g_ref) / ln(:data:`SPAN`):
u = 0 is the hand gain, u = ±1 a factor :data:`SPAN` either way (the bounds, narrowed where the
schema bounds the key, e.g. ``delay_margin`` <= 1). CMA-ES then sees every gain on the same
scale, and a step of the same size multiplies any gain by the same factor.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from smc_offboard.core.params import SOSMCHWGains
from smc_offboard.core.params_check import ParamError, Where, build

#: The bounds: the hand gain divided or multiplied by this.
SPAN = 5.0
Path_ = tuple[str | int, ...]


@dataclass(frozen=True)
class Knob:
    """One tuned number: its name and the gain-file paths it sets (tied values: several)."""

    name: str
    paths: tuple[Path_, ...]
    upper: float = math.inf  # the schema's bound on the key, if finite


KNOBS: tuple[Knob, ...] = (
    Knob("c.z", (("c", "z"),)),
    Knob("c.phi_theta", (("c", "phi"), ("c", "theta"))),
    Knob("lipschitz.z", (("lipschitz", "z"),)),
    Knob("lipschitz.phi_theta", (("lipschitz", "phi"), ("lipschitz", "theta"))),
    Knob("v_max.z", (("v_max", "z"),)),
    Knob("v_max.phi_theta", (("v_max", "phi"), ("v_max", "theta"))),
    Knob("xy_kp_1_s2", (("xy_kp_1_s2",),)),
    Knob("xy_kd_1_s", (("xy_kd_1_s",),)),
    Knob("obs_pos_bw_rad_s", (("obs_pos_bw_rad_s",),)),
    Knob("obs_vel_bw_rad_s.xy", (("obs_vel_bw_rad_s", 0), ("obs_vel_bw_rad_s", 1))),
    Knob("obs_vel_bw_rad_s.z", (("obs_vel_bw_rad_s", 2),)),
    Knob("obs_vel_bias_bw_rad_s", (("obs_vel_bias_bw_rad_s",),)),
    Knob("obs_dist_max_m_s2", (("obs_dist_max_m_s2",),), upper=20.0),
    Knob("observer_lipschitz_rad_s3", (("observer_lipschitz_rad_s3",),)),
    Knob("delay_margin", (("delay_margin",),), upper=1.0),
)


def gains_dict(g: SOSMCHWGains) -> dict[str, Any]:
    """The gains as a gain file's mapping (tuples as lists), in the dataclass's key order."""
    def plain(v: Any) -> Any:
        if isinstance(v, dict):
            return {k: plain(x) for k, x in v.items()}
        if isinstance(v, tuple | list):
            return [plain(x) for x in v]
        return v

    return {k: plain(v) for k, v in dataclasses.asdict(g).items()}


def _get(d: dict[str, Any], path: Path_) -> float:
    v: Any = d
    for key in path:
        v = v[key]
    return float(v)


def _set(d: dict[str, Any], path: Path_, value: float) -> None:
    v: Any = d
    for key in path[:-1]:
        v = v[key]
    v[path[-1]] = value


class Space:
    """The log-space box around the reference gains ``ref`` (the project's hand gains)."""

    def __init__(self, ref: SOSMCHWGains, knobs: tuple[Knob, ...] = KNOBS,
                 span: float = SPAN) -> None:
        self.ref, self.knobs = ref, knobs
        d = gains_dict(ref)
        values = np.array([_get(d, k.paths[0]) for k in knobs])
        bad = [k.name for k, v in zip(knobs, values, strict=True) if not v > 0.0]
        if bad:
            raise ParamError(f"sosmc_hw gains: {bad[0]} must be > 0 to be tuned in log space")
        self.log_ref = np.log(values)
        self.scale = math.log(span)
        upper = np.array([min(v * span, k.upper) for k, v in zip(knobs, values, strict=True)])
        self.lower_u = np.full(len(knobs), -1.0)
        self.upper_u = np.log(upper / values) / self.scale

    @property
    def names(self) -> list[str]:
        return [k.name for k in self.knobs]

    def values(self, g: SOSMCHWGains) -> np.ndarray:
        """The tuned numbers of ``g`` (each knob's first path)."""
        d = gains_dict(g)
        return np.array([_get(d, k.paths[0]) for k in self.knobs])

    def to_unit(self, values: np.ndarray) -> np.ndarray:
        """u = ln(v / ref) / ln(SPAN), clipped to the bounds."""
        u = (np.log(np.asarray(values, dtype=float)) - self.log_ref) / self.scale
        return np.clip(u, self.lower_u, self.upper_u)

    def from_unit(self, u: np.ndarray) -> np.ndarray:
        """The gains' values at ``u`` (clipped to the bounds first)."""
        u = np.clip(np.asarray(u, dtype=float), self.lower_u, self.upper_u)
        return np.exp(self.log_ref + u * self.scale)

    def gains(self, values: np.ndarray, base: SOSMCHWGains | None = None) -> SOSMCHWGains:
        """``base`` (default the reference) with the tuned numbers set to ``values``, checked by
        the gains loader's own validation (as if read from a file)."""
        d = gains_dict(self.ref if base is None else base)
        for k, v in zip(self.knobs, values, strict=True):
            for path in k.paths:
                _set(d, path, float(v))
        return build(SOSMCHWGains, d, Where("smc-sim tune (sosmc_hw gains)"))

    def gains_at(self, u: np.ndarray, base: SOSMCHWGains | None = None) -> SOSMCHWGains:
        return self.gains(self.from_unit(u), base)
