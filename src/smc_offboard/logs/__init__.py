"""Post-processing of MAVLink ``.tlog`` files: ``reader`` (one pass into time series),
``segments`` (vehicle, modes, armed intervals, OFFBOARD segments, scored phase), ``tracks``
(time histories with :mod:`smc_offboard.history` columns), ``summary`` (counts, rates, link loss)
and ``evaluate`` (metrics, figures, what could not be computed)."""
