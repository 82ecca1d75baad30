"""The flight's link: a pymavlink connection and the ``.tlog`` that records it."""

from __future__ import annotations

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
        self.conn.mav.send(msg)
        if self.tlog is not None:
            self.tlog.write(msg)

    def log_only(self, msg: Any) -> None:
        """Record a message in the log without sending it (controller internals)."""
        if self.tlog is not None:
            self.tlog.write(link.pack(self.packer, msg))

    def receive(self, timeout_s: float, spin_s: float = 0.0) -> list[Any]:
        """Every message that arrives within ``timeout_s`` and all queued after it, logged."""
        msgs = link.receive(self.conn, timeout_s, spin_s)
        if self.tlog is not None:
            for msg in msgs:
                if msg.get_type() != "BAD_DATA":
                    self.tlog.write(msg)
        return msgs


__all__ = ["MavlinkPort"]
