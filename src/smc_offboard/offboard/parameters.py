"""The PARAM protocol from the offboard side: read parameters by name, set one and see it
confirmed (no I/O: messages go out through ``send``, PARAM_VALUEs come in through
:meth:`ParamClient.on_param_value`).

A read is PARAM_REQUEST_READ by name, retried every :data:`TIMEOUT_S` up to :data:`RETRIES`
times; a name the autopilot does not have is never answered (PX4 and ArduPilot stay silent) and
ends as missing. A set is PARAM_SET, retried the same way, confirmed by a PARAM_VALUE of that
name carrying the new value (the autopilot's echo).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from typing import Any

from smc_offboard.wire import link

TIMEOUT_S = 0.5
RETRIES = 3


@dataclass
class _Wanted:
    value: float | None = None  # for a set: the value to see echoed
    param_type: int = link.MAV_PARAM_TYPE_REAL32
    attempts: int = 0
    deadline: float = -math.inf


class ParamClient:
    """Reads and sets parameters of ``target``; ``bytewise``: PX4's integer encoding."""

    def __init__(self, send: Callable[[Any], None], clock: Callable[[], float],
                 target: tuple[int, int], bytewise: bool) -> None:
        self._send = send
        self._clock = clock
        self.target = target
        self.bytewise = bytewise
        self.values: dict[str, float] = {}
        self.types: dict[str, int] = {}
        self.missing: set[str] = set()
        self.failed_sets: set[str] = set()
        self._reads: dict[str, _Wanted] = {}
        self._sets: dict[str, _Wanted] = {}

    def read(self, names: Iterable[str]) -> None:
        """Ask for ``names`` not yet known (a name found missing is not asked again)."""
        for n in names:
            if n not in self.values and n not in self.missing:
                self._reads[n] = _Wanted()

    def set(self, name: str, value: float, param_type: int | None = None) -> None:
        t = param_type if param_type is not None else self.types.get(
            name, link.MAV_PARAM_TYPE_REAL32)
        self._sets[name] = _Wanted(float(value), t)
        self.failed_sets.discard(name)

    def busy(self) -> bool:
        return bool(self._reads or self._sets)

    def setting(self, name: str) -> bool:
        """A set of ``name`` waits for its confirmation."""
        return name in self._sets

    def on_param_value(self, msg: Any) -> None:
        name, value, ptype = link.param_value(msg, self.bytewise)
        self.values[name] = value
        self.types[name] = ptype
        self.missing.discard(name)
        self._reads.pop(name, None)
        want = self._sets.get(name)
        if want is not None and want.value is not None and math.isclose(
                value, want.value, rel_tol=1e-6, abs_tol=1e-6):
            del self._sets[name]

    def poll(self) -> None:
        """Send what is due: first attempts, retries; give up after the retries."""
        now = self._clock()
        for name, w in list(self._reads.items()):
            if now < w.deadline:
                continue
            if w.attempts > RETRIES:
                del self._reads[name]
                self.missing.add(name)
                continue
            self._send(link.param_request_read(self.target, name))
            w.attempts += 1
            w.deadline = now + TIMEOUT_S
        for name, w in list(self._sets.items()):
            if now < w.deadline:
                continue
            if w.attempts > RETRIES:
                del self._sets[name]
                self.failed_sets.add(name)
                continue
            assert w.value is not None
            self._send(link.param_set(self.target, name, w.value, w.param_type,
                                      self.bytewise))
            w.attempts += 1
            w.deadline = now + TIMEOUT_S


__all__ = ["ParamClient"]
