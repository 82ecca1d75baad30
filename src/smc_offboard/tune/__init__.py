"""``smc-sim tune``: sosmc_hw's gains for a vehicle by CMA-ES on a robust objective over Monte
Carlo draws, each generation one batch of the batch engine (:mod:`.run`; flags and
constraints: :mod:`.config`)."""
