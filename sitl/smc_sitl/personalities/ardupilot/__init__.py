"""ArduCopter (``smc-sitl --autopilot ardupilot``): the personality (:mod:`.personality`), its
parameters (:mod:`.params`), commander (:mod:`.commander`), flight modes (:mod:`.flight`),
MAVLink service (:mod:`.service`) and the SITL composed of them (:mod:`.sitl`)."""
