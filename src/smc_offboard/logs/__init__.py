"""Post-processing of flight logs (``smc-log``).

Reading: ``formats`` (which reader, from the first bytes), ``reader`` (tlog, one pymavlink
message at a time), ``tlog_batch`` (a clean tlog in batch, pinned to ``reader``), ``ulog``
(PX4, through pyulog), ``dataflash`` (ArduPilot, through DFReader), ``states`` (their modes and
arming as HEARTBEATs), ``frames_np`` (frames.py on numpy columns), ``progress`` (stderr).
Analysis: ``segments`` (vehicle, modes, armed intervals, OFFBOARD segments, scored phase),
``tracks`` (time histories with :mod:`smc_offboard.core.history` columns), ``summary`` (counts,
rates, link loss), ``evaluate`` (metrics and what could not be computed), ``loops``
(setpoint against estimate per control loop), ``quality`` (RMSE / p95, spectra, saturation),
``steps`` (step responses), ``linkstats`` (rates, gaps, TIMESYNC), ``compare`` (the quality
table). Output: ``figures``, ``quality_figures``, ``html``. Test data: ``synthetic`` (tlogs),
``synthetic_ulog``, ``synthetic_dataflash``."""
