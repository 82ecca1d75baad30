"""Vehicle identification from a flight log (``smc-log identify``): the ratios normalised
commands make observable (:mod:`.run`, models and least squares in :mod:`.fit`), a vehicle file
from them and a mass (:mod:`.model`), and its outputs (:mod:`.output`)."""
