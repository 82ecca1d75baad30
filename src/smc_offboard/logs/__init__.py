"""Post-processing of MAVLink ``.tlog`` files (``smc-log``): ``reader`` (one pass into time
series), ``segments`` (vehicle, modes, armed intervals, OFFBOARD segments, scored phase),
``tracks`` (time histories with :mod:`smc_offboard.history` columns), ``summary`` (counts,
rates, link loss), ``evaluate`` (metrics and what could not be computed), ``figures`` (the
report's files) and ``synthetic`` (logs with known contents for tests and benchmarks)."""
