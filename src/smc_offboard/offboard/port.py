"""The flight's link: a pymavlink connection and the ``.tlog`` that records it."""

from __future__ import annotations

from collections.abc import Container, Sequence
from typing import Any

from smc_offboard.wire import link


class MavlinkPort:
    """A pymavlink connection and the ``.tlog`` that records everything crossing it."""

    def __init__(self, conn: Any, tlog: link.TlogWriter | None, address: str,
                 link_baud: int | None = None) -> None:
        """``link_baud``: the baud rate of a serial radio somewhere behind a network
        connection (a UDP bridge), for the pre-flight link budget."""
        self.conn = conn
        self.tlog = tlog
        self.address = address
        self.link_baud = link_baud
        self.packer = link.packer()

    @property
    def serial_baud(self) -> int | None:
        """The baud rate the link is limited by: ``link_baud`` if given, else a serial
        connection's own (pymavlink's ``mavserial`` keeps it); None for a network one."""
        if self.link_baud is not None:
            return self.link_baud
        baud = getattr(self.conn, "baud", None)
        try:
            return None if baud is None else int(baud)
        except (TypeError, ValueError):
            return None

    @property
    def signed(self) -> bool:
        """Everything sent is signed (MAVLink 2 signing set up on the connection)."""
        signing = getattr(getattr(self.conn, "mav", None), "signing", None)
        return bool(getattr(signing, "sign_outgoing", False))

    def send(self, msg: Any) -> None:
        buf = link.send(self.conn, msg)
        if self.tlog is not None and buf:
            self.tlog.write_frame(buf)

    def log_only(self, msg: Any) -> None:
        """Record a message in the log without sending it (controller internals)."""
        if self.tlog is not None:
            self.tlog.write(link.pack(self.packer, msg))

    def log_smc(self, time_usec: int, data: Sequence[float]) -> None:
        """The controller's internals into the log only: ``link.smc_array``'s frame."""
        if self.tlog is not None:
            self.tlog.write_frame(link.smc_frame(self.packer, time_usec, data))

    def receive(self, timeout_s: float, spin_s: float = 0.0,
                decoded: Container[int] | None = None) -> list[Any]:
        """Every message that arrives within ``timeout_s`` and all queued after it, logged;
        ``decoded``: the message ids decoded at once (None: all; the others' fields are
        decoded when first read, :class:`~smc_offboard.wire.framing.Frame`)."""
        msgs = link.receive(self.conn, timeout_s, spin_s, decoded)
        if self.tlog is not None and msgs:
            self.tlog.write_many([m for m in msgs if m.get_type() != "BAD_DATA"])
        return msgs


__all__ = ["MavlinkPort"]
