"""``smc-offboard``'s safety options (``--check``, ``--signing-key``) and the check of a
``--connect`` string."""

from __future__ import annotations

import argparse
import re

#: pymavlink connection strings that carry HOST:PORT.
NETWORK = re.compile(r"^(udpin|udpout|udp|udpbcast|tcp|tcpin):(?P<host>[^:]*):(?P<port>[^:]+)$")


def add_safety_options(p: argparse.ArgumentParser) -> None:
    """--check, --signing-key."""
    p.add_argument("--check", action="store_true",
                   help="run the pre-flight checks only (telemetry rates, TIMESYNC round trip, "
                        "what the autopilot does if this process dies, the vehicle file "
                        "against the autopilot), arm nothing, exit 0 when all pass, 1 when one "
                        "refused; the log goes to --out/check.tlog")
    p.add_argument("--signing-key", metavar="PASSPHRASE",
                   help="MAVLink 2 signing: key = SHA-256 of the passphrase (as MAVProxy and "
                        "smc-sitl --signing-key); everything sent is signed, only messages "
                        "signed with the same key are taken; with --sitl the SITL gets it too")


def url_problem(url: str) -> str | None:
    """A --connect string pymavlink would misread (one line), or None."""
    m = NETWORK.match(url)
    if m is not None:
        if not m.group("port").isdigit() or not 0 <= int(m.group("port")) <= 65535:
            return f"--connect {url}: the port must be a number within 0..65535"
        return None
    scheme = url.split(":", 1)[0]
    drive = len(scheme) == 1 and url[1:3] in (":\\", ":/")  # a Windows path, C:\...
    if ":" in url and scheme != "mcast" and not drive:
        return (f"--connect {url}: not a connection string (udpin:HOST:PORT, "
                f"udpout:HOST:PORT, tcp:HOST:PORT, tcpin:HOST:PORT or a serial device "
                f"such as /dev/ttyACM0,921600)")
    return None


__all__ = ["NETWORK", "add_safety_options", "url_problem"]
