"""``smc-offboard`` as a test's child process, its lockstep wait without the 2 ms poll (the
in-process flights' ``conftest.offboard_without_lockstep_spin``): the same flight, about half
the CPU on a UDP link (PX4's; ArduCopter's TCP link never polls). The CLI's arguments follow
:data:`OFFBOARD`."""

from __future__ import annotations

import sys

OFFBOARD = (sys.executable, "-c",
            "import sys; from smc_offboard.offboard import session; "
            "session.LOCKSTEP_SPIN_S = 0.0; from smc_offboard.cli.offboard import main; "
            "sys.exit(main(sys.argv[1:]))")

__all__ = ["OFFBOARD"]
