"""Vehicle identification from a flight log (``smc-log identify``): the flying runs of any log on
one grid (:mod:`.data`, torque units per autopilot in :mod:`.convention`), the ratios normalised
commands make observable (:mod:`.run`; models, least squares and instrumental variables in
:mod:`.fit`), a vehicle file from them and a mass (:mod:`.model`), the estimate's noise and lag
from a tlog's ground truth (:mod:`.truth`), and the outputs (:mod:`.output`, :mod:`.report`)."""
