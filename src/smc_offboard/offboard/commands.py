"""COMMAND_LONG with COMMAND_ACK, retried as MAVSDK does (0.5 s timeout, 3 retries).

Commands go out one at a time, in order, from :meth:`CommandQueue.poll` (so that a command
queued during a control step leaves after that step's setpoint); the flight loop keeps
streaming setpoints while one waits. A refusal (any result but ACCEPTED / IN_PROGRESS) or no
answer after the retries raises :class:`CommandRefused` with the MAV_RESULT name, unless the
command was ``optional`` (e.g. a stream-rate request an autopilot may not support), which is
only reported.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from smc_offboard.wire import link

TIMEOUT_S = 0.5
RETRIES = 3


class CommandRefused(Exception):
    """The autopilot refused a command or never answered it."""

    def __init__(self, reason: str) -> None:
        super().__init__(reason)
        self.exit_code = 1


@dataclass
class _Pending:
    command: int
    params: tuple[float, ...]
    optional: bool
    attempts: int = 0
    deadline: float = 0.0


class CommandQueue:
    """Send commands in order, each once its predecessor is answered."""

    def __init__(self, send: Callable[[Any], None], clock: Callable[[], float]) -> None:
        self._send = send
        self._clock = clock
        self.created = clock()
        self.target: tuple[int, int] = (1, 1)
        self._queue: deque[_Pending] = deque()
        self.warnings: list[str] = []
        self.results: list[tuple[int, int]] = []

    def submit(self, command: int, params: tuple[float, ...], optional: bool = False) -> None:
        """Queue a command; :meth:`poll` sends it once those before it are answered."""
        self._queue.append(_Pending(command, params, optional))

    def send_once(self, command: int, params: tuple[float, ...]) -> None:
        """Fire and forget (used on the way out after a fault)."""
        self._send(link.command_long(self.target, command, params))

    def busy(self) -> bool:
        return bool(self._queue)

    def cancel(self, command: int) -> None:
        """Drop ``command`` wherever it waits (an optional request no longer wanted); an ACK
        that still comes for it is then ignored."""
        self._queue = deque(p for p in self._queue if p.command != command)

    def result_of(self, command: int) -> int | None:
        """The last MAV_RESULT an ACK gave for ``command``, or None."""
        return next((r for c, r in reversed(self.results) if c == command), None)

    def _transmit(self, p: _Pending) -> None:
        self._send(link.command_long(self.target, p.command, p.params, p.attempts))
        p.attempts += 1
        p.deadline = self._clock() + TIMEOUT_S

    def _finish(self, p: _Pending, problem: str | None) -> None:
        self._queue.popleft()
        if problem is not None:
            if not p.optional:
                raise CommandRefused(problem)
            self.warnings.append(problem)

    def on_ack(self, command: int, result: int) -> tuple[float, ...] | None:
        """Match an ACK to the waiting command; its params if it was ACCEPTED, else None."""
        self.results.append((command, result))
        if not self._queue or self._queue[0].command != command or not self._queue[0].attempts:
            return None
        p = self._queue[0]
        if result == link.MAV_RESULT_IN_PROGRESS:
            p.deadline = self._clock() + TIMEOUT_S
            return None
        accepted = result == link.MAV_RESULT_ACCEPTED
        self._finish(p, None if accepted else (
            f"{link.command_name(command)} refused: {link.mav_result_name(result)}"))
        return p.params if accepted else None

    def poll(self) -> None:
        """Send the next command, or retry or give up on the one waiting for its ACK."""
        if not self._queue:
            return
        p = self._queue[0]
        if p.attempts == 0:
            self._transmit(p)
            return
        if self._clock() < p.deadline:
            return
        if p.attempts <= RETRIES:
            self._transmit(p)
        else:
            self._finish(p, f"{link.command_name(p.command)}: no COMMAND_ACK after "
                            f"{p.attempts} attempts")
