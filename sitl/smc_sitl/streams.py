"""Where a link goes and what it streams: :class:`LinkSpec` and the per-link schedule of the
telemetry streams in simulated time."""

from __future__ import annotations

from dataclasses import dataclass, field


@dataclass
class LinkSpec:
    """Where a link binds and whom it speaks to first; ``profile`` names its default stream
    rates in the config (``gcs`` or ``api``)."""

    name: str
    bind: tuple[str, int]
    remote: tuple[str, int]
    profile: str


@dataclass
class StreamSchedule:
    """Per-link stream schedule in simulated microseconds (interval 0 = off)."""

    default_us: dict[int, int]
    interval_us: dict[int, int] = field(default_factory=dict)
    due_us: dict[int, int] = field(default_factory=dict)
    next_us: int = 0

    def __post_init__(self) -> None:
        for mid, iv in self.default_us.items():
            self.set(mid, iv, 0)

    def set(self, mid: int, interval_us: int, now_us: int) -> None:
        """Stream ``mid`` every ``interval_us`` from the next multiple of it (0: off)."""
        self.interval_us[mid] = interval_us
        if interval_us > 0:
            self.due_us[mid] = -(-now_us // interval_us) * interval_us
        else:
            self.due_us.pop(mid, None)
        self.next_us = min(self.due_us.values(), default=1 << 62)

    def due(self, now_us: int) -> list[int]:
        """The streams due at ``now_us``. Each is due at the multiples of its interval on the
        simulated clock, so that streams of one rate leave together, in one loop iteration,
        as PX4's and ArduPilot's do (ATTITUDE and LOCAL_POSITION_NED within 6 us of each
        other in the shared real-SITL tlogs), whenever each was asked for."""
        if now_us < self.next_us:
            return []
        out = []
        for mid, d in self.due_us.items():
            if now_us >= d:
                out.append(mid)
                iv = self.interval_us[mid]
                self.due_us[mid] = (now_us // iv + 1) * iv
        self.next_us = min(self.due_us.values())
        return out


def hz_to_us(hz: float) -> int:
    """A stream rate as its interval (0 Hz: 0, off)."""
    return int(round(1e6 / hz)) if hz > 0.0 else 0
